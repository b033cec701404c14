//! The corpus test (issue 2, "Bad input"): every `.dae` of `../shared/corpus` (about 120 real
//! files from other people's exporters and test suites, broken ones included) either cooks to a
//! pack that opens with [`shadelab_format::access`], or is refused with a clear error that names
//! the file, within 10 s, and never panics.
//!
//! On top of that rule, `INVENTORY.tsv` classifies the files ([`classify`]):
//!
//! - **deliberately broken** (malformed XML, empty, a Git LFS pointer, gzip-compressed, and
//!   [`DELIBERATELY_BROKEN`]) must be refused;
//! - **well-formed files from real exporters** (an authoring tool that is not a hand-written test,
//!   a `<scene>`, no external references; the UTF-16 file included) must cook, except the few in
//!   [`EXPECTED_REFUSALS`], each with its reason;
//! - the rest (hand-written conformance files, files without a `<scene>`, external references)
//!   may do either, as long as the rule above holds.
//!
//! Each file cooks on its own thread through the library driver ([`shadelab_cooker::build::cook_scene`])
//! under `catch_unwind`, watched for 10 s; files cook in parallel (a rayon pool of its own, so
//! that the cooker's inner parallelism keeps the global pool). Packs go to temporary folders;
//! the test checks that the corpus itself is left untouched. The table of outcomes is printed
//! (`cargo test --release --test corpus -- --nocapture`); docs/CORPUS.md records it.

use rayon::prelude::*;
use shadelab_cooker::build::{cook_scene, Options, Status};
use shadelab_cooker::timings::Timings;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime};

/// A file that takes longer than this is a failure (a hang).
const WATCHDOG: Duration = Duration::from_secs(10);

/// Files the inventory does not flag but that are broken on purpose: they must be refused.
const DELIBERATELY_BROKEN: &[(&str, &str)] = &[(
    // From assimp's test/models/invalid/ (regression for assimp issue 4286): the positions'
    // float_array says count="3" but holds 24 values.
    "assimp/test/models/invalid/box_nested_animation_4286.dae",
    "float_array count disagrees with its data",
)];

/// Well-formed files from real exporters that are nevertheless refused, with the reason. Only
/// files that are genuinely unusable belong here; a refusal that is the cooker's fault is a bug
/// to fix, not an entry.
const EXPECTED_REFUSALS: &[(&str, &str)] = &[];

/// What the inventory says a file should do.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Expect {
    /// Broken on purpose; must be refused. The string says why.
    Refuse(String),
    /// Well-formed, from a real exporter; must cook.
    Cook,
    /// Either outcome is acceptable (pack or clear error).
    Either,
}

#[derive(Debug)]
enum Outcome {
    /// The pack, checked with `shadelab_format::access`.
    Cooked {
        meshes: usize,
        triangles: u64,
        warnings: usize,
    },
    Refused(String),
    /// A pack was written but does not open: always a failure.
    BadPack(String),
    Panicked(String),
    TimedOut,
}

struct Row {
    rel: String,
    expect: Expect,
    outcome: Outcome,
    elapsed: Duration,
}

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/corpus")
}

/// One inventory row: (path relative to the corpus, authoring tool, notes).
fn inventory(corpus: &Path) -> BTreeMap<String, (String, String)> {
    let path = corpus.join("INVENTORY.tsv");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: cannot read the inventory: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split('\t').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("{}: no column {name}", path.display()))
    };
    let (c_path, c_tool, c_notes) = (col("path"), col("authoring_tool"), col("notes"));
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            let get = |i: usize| f.get(i).copied().unwrap_or("").to_string();
            (get(c_path), (get(c_tool), get(c_notes)))
        })
        .collect()
}

/// The expectation for a file from its inventory row (see the module doc).
fn classify(rel: &str, tool: &str, notes: &str) -> Expect {
    for (marker, why) in [
        ("MALFORMED XML", "malformed XML"),
        ("EMPTY file", "empty file"),
        ("Git LFS pointer", "Git LFS pointer"),
        ("gzip-compressed", "gzip-compressed"),
    ] {
        if notes.contains(marker) {
            return Expect::Refuse(why.into());
        }
    }
    if let Some((_, why)) = DELIBERATELY_BROKEN.iter().find(|(p, _)| *p == rel) {
        return Expect::Refuse((*why).into());
    }
    let tool_l = tool.to_ascii_lowercase();
    let hand_written = tool.trim().is_empty()
        || ["hand", "ultra edit", "u edit"]
            .iter()
            .any(|h| tool_l.contains(h));
    if !hand_written && !notes.contains("no <scene>") && !notes.contains("EXTERNAL refs") {
        return Expect::Cook;
    }
    Expect::Either
}

fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or("")
}

/// Cooks one file into `out` and opens the pack.
fn cook(file: &Path, out: &Path) -> Outcome {
    let options = Options {
        out_dir: out.to_path_buf(),
        force: true,
        jobs: 1,
        ..Options::default()
    };
    let report = cook_scene(file, &options, &Timings::new());
    match report.status {
        Status::Cooked | Status::Skipped | Status::Fetched => {
            let Some(pack) = report.pack else {
                return Outcome::BadPack("status is cooked but no pack path".into());
            };
            let bytes = match shadelab_format::read_aligned(&pack) {
                Ok(b) => b,
                Err(e) => return Outcome::BadPack(format!("{}: {e}", pack.display())),
            };
            if let Err(e) = shadelab_format::verify_hash(&bytes) {
                return Outcome::BadPack(format!("{}: {e}", pack.display()));
            }
            match shadelab_format::access(&bytes) {
                Ok(p) => Outcome::Cooked {
                    meshes: p.meshes.len(),
                    triangles: p
                        .meshes
                        .iter()
                        .map(|m| u64::from(m.index_count.to_native()) / 3)
                        .sum(),
                    warnings: p.warnings.len(),
                },
                Err(e) => Outcome::BadPack(format!("{}: {e}", pack.display())),
            }
        }
        Status::Failed if report.reason.contains("internal error") => {
            Outcome::Panicked(report.reason)
        }
        Status::Failed => Outcome::Refused(report.reason),
    }
}

/// [`cook`] on its own thread, under `catch_unwind`, with the watchdog.
fn cook_watched(file: PathBuf) -> (Outcome, Duration) {
    let start = Instant::now();
    let (tx, rx) = mpsc::channel();
    let spawned = std::thread::Builder::new()
        .name(format!("corpus {}", file.display()))
        .spawn(move || {
            let out = match tempfile::tempdir() {
                Ok(d) => d,
                Err(e) => {
                    let _ = tx.send(Outcome::BadPack(format!(
                        "cannot make a temporary dir: {e}"
                    )));
                    return;
                }
            };
            let result = std::panic::catch_unwind(|| cook(&file, out.path()));
            let outcome = match result {
                Ok(o) => o,
                Err(payload) => Outcome::Panicked(
                    payload
                        .downcast_ref::<&str>()
                        .map(|s| s.to_string())
                        .or_else(|| payload.downcast_ref::<String>().cloned())
                        .unwrap_or_else(|| "(non-string panic payload)".into()),
                ),
            };
            let _ = tx.send(outcome);
        });
    if let Err(e) = spawned {
        return (
            Outcome::Panicked(format!("cannot spawn a thread: {e}")),
            start.elapsed(),
        );
    }
    // A hung cook's thread is left behind (threads cannot be killed); the test fails anyway.
    match rx.recv_timeout(WATCHDOG) {
        Ok(o) => (o, start.elapsed()),
        Err(mpsc::RecvTimeoutError::Timeout) => (Outcome::TimedOut, start.elapsed()),
        Err(mpsc::RecvTimeoutError::Disconnected) => (
            Outcome::Panicked("the cook thread ended without a result".into()),
            start.elapsed(),
        ),
    }
}

fn find_dae(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            find_dae(&p, out);
        } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("dae")) {
            out.push(p);
        }
    }
}

/// Every file under `dir` with its size and modification time, to check nothing is written.
fn snapshot(dir: &Path, out: &mut BTreeMap<PathBuf, (u64, Option<SystemTime>)>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            snapshot(&p, out);
        } else if let Ok(m) = e.metadata() {
            out.insert(p, (m.len(), m.modified().ok()));
        }
    }
}

#[test]
fn corpus_cooks_or_refuses_every_file_clearly() {
    let corpus = corpus_dir();
    assert!(
        corpus.is_dir(),
        "the COLLADA corpus is missing: expected it at {} (../shared/corpus beside the \
         checkout; CI has it)",
        corpus.display()
    );
    let inventory = inventory(&corpus);
    let mut files = Vec::new();
    find_dae(&corpus, &mut files);
    files.sort();
    assert!(
        files.len() >= 100,
        "{}: only {} .dae files found",
        corpus.display(),
        files.len()
    );
    let mut before = BTreeMap::new();
    snapshot(&corpus, &mut before);

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .expect("a rayon pool");
    let rows: Vec<Row> = pool.install(|| {
        files
            .par_iter()
            .map(|f| {
                let rel = f
                    .strip_prefix(&corpus)
                    .unwrap_or(f)
                    .to_string_lossy()
                    .replace('\\', "/");
                let expect = match inventory.get(&rel) {
                    Some((tool, notes)) => classify(&rel, tool, notes),
                    None => Expect::Either,
                };
                let (outcome, elapsed) = cook_watched(f.clone());
                Row {
                    rel,
                    expect,
                    outcome,
                    elapsed,
                }
            })
            .collect()
    });

    let mut after = BTreeMap::new();
    snapshot(&corpus, &mut after);

    // The table.
    let mut failures = Vec::new();
    println!(
        "\n| result | expected | ms | file | meshes / triangles / warnings, or the error's first line |"
    );
    println!("|---|---|---|---|---|");
    for r in &rows {
        let name = Path::new(&r.rel)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let expected = match &r.expect {
            Expect::Refuse(why) => format!("refuse ({why})"),
            Expect::Cook => "cook".into(),
            Expect::Either => "either".into(),
        };
        let expected_refusal = EXPECTED_REFUSALS.iter().find(|(p, _)| *p == r.rel);
        let (result, detail) = match &r.outcome {
            Outcome::Cooked {
                meshes,
                triangles,
                warnings,
            } => {
                if let Expect::Refuse(why) = &r.expect {
                    failures.push(format!(
                        "{}: cooked, but it is broken on purpose ({why})",
                        r.rel
                    ));
                }
                if expected_refusal.is_some() {
                    failures.push(format!(
                        "{}: now cooks; remove it from EXPECTED_REFUSALS",
                        r.rel
                    ));
                }
                ("cooked", format!("{meshes} / {triangles} / {warnings}"))
            }
            Outcome::Refused(e) => {
                if !e.contains(&name) {
                    failures.push(format!("{}: error does not name the file: {e}", r.rel));
                }
                if r.expect == Expect::Cook && expected_refusal.is_none() {
                    failures.push(format!(
                        "{}: well-formed file from a real exporter refused: {}",
                        r.rel,
                        first_line(e)
                    ));
                }
                (
                    "refused",
                    first_line(e).replace(&corpus.to_string_lossy().to_string(), ""),
                )
            }
            Outcome::BadPack(e) => {
                failures.push(format!("{}: pack does not open: {e}", r.rel));
                ("BAD PACK", e.clone())
            }
            Outcome::Panicked(e) => {
                failures.push(format!("{}: panicked: {e}", r.rel));
                ("PANIC", e.clone())
            }
            Outcome::TimedOut => {
                failures.push(format!("{}: no result within {:?} (hang)", r.rel, WATCHDOG));
                ("TIMEOUT", String::new())
            }
        };
        println!(
            "| {result} | {expected} | {} | {} | {} |",
            r.elapsed.as_millis(),
            r.rel,
            detail.replace('|', "\\|")
        );
    }
    let count = |f: &dyn Fn(&Row) -> bool| rows.iter().filter(|r| f(r)).count();
    let cooked = count(&|r| matches!(r.outcome, Outcome::Cooked { .. }));
    let refused = count(&|r| matches!(r.outcome, Outcome::Refused(_)));
    println!(
        "\n{} files: {cooked} cooked, {refused} refused, {} failed the rule",
        rows.len(),
        rows.len() - cooked - refused
    );
    println!(
        "expected to cook: {} (cooked {}), expected to be refused: {} (refused {})",
        count(&|r| r.expect == Expect::Cook),
        count(&|r| r.expect == Expect::Cook && matches!(r.outcome, Outcome::Cooked { .. })),
        count(&|r| matches!(r.expect, Expect::Refuse(_))),
        count(
            &|r| matches!(r.expect, Expect::Refuse(_)) && matches!(r.outcome, Outcome::Refused(_))
        ),
    );

    for (p, _) in DELIBERATELY_BROKEN.iter().chain(EXPECTED_REFUSALS) {
        if !rows.iter().any(|r| r.rel == *p) {
            failures.push(format!("{p}: listed in the test but not in the corpus"));
        }
    }
    if before != after {
        let changed: Vec<_> = after
            .iter()
            .filter(|(p, m)| before.get(*p) != Some(m))
            .map(|(p, _)| p.display().to_string())
            .chain(
                before
                    .keys()
                    .filter(|p| !after.contains_key(*p))
                    .map(|p| p.display().to_string()),
            )
            .collect();
        failures.push(format!("the corpus was modified: {changed:?}"));
    }
    assert!(
        failures.is_empty(),
        "{} corpus failures:\n  {}",
        failures.len(),
        failures.join("\n  ")
    );
}

#[test]
fn classification_follows_the_inventory() {
    assert_eq!(
        classify("a.dae", "", "MALFORMED XML (mismatched tag)"),
        Expect::Refuse("malformed XML".into())
    );
    assert_eq!(
        classify("a.dae", "Maya 8.0", "UTF-16 BOM; unit 0.01"),
        Expect::Cook
    );
    assert_eq!(classify("a.dae", "Handwritten", ""), Expect::Either);
    assert_eq!(
        classify("a.dae", "Blender 2.8", "no <scene>"),
        Expect::Either
    );
    assert_eq!(
        classify(DELIBERATELY_BROKEN[0].0, "Blender 2.80", "Z_UP"),
        Expect::Refuse(DELIBERATELY_BROKEN[0].1.into())
    );
}
