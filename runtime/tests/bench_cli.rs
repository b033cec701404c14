//! `player bench` end to end on a small scene (`--quick`, 64 × 36): the files it promises
//! (one CSV per technique with the promised columns and one row per light count, in the order
//! swept; the combined CSV; JSON that parses with its schema version, settings and context;
//! the charts, non-empty and decodable), `--accuracy`'s reference row with zero error against
//! an independent render of itself, and `--compare` against the run's own JSON. Timings are
//! not asserted.

use std::path::{Path, PathBuf};
use std::process::Command;

use shadelab_runtime::Technique;
use shadelab_testkit::FlatScene;

const PLAYER: &str = env!("CARGO_BIN_EXE_player");

fn analytic_pack(dir: &Path) -> PathBuf {
    let p = dir.join("analytic.pack");
    std::fs::write(
        &p,
        shadelab_format::to_bytes(&FlatScene::analytic().to_pack()).unwrap(),
    )
    .unwrap();
    p
}

fn run(args: &[&std::ffi::OsStr]) -> String {
    let o = Command::new(PLAYER)
        .arg("bench")
        .args(args)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

/// The fields of one CSV line (RFC 4180 quoting; no field here spans lines).
fn fields(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted, mut chars) =
        (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = fields(lines.next().unwrap());
    (header, lines.map(fields).collect())
}

fn column<'a>(header: &[String], row: &'a [String], name: &str) -> &'a str {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    &row[i]
}

#[test]
fn bench_writes_csv_json_and_charts_and_accuracy_has_a_zero_error_reference() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let out = dir.path().join("bench");
    let stdout = run(&[
        pack.as_os_str(),
        "--quick".as_ref(),
        "--size".as_ref(),
        "64x36".as_ref(),
        "--lights".as_ref(),
        "1..4:x2".as_ref(),
        "--accuracy".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(stdout.contains("GPU ms per frame"), "{stdout}");
    assert!(stdout.contains("scene lights: replaced"), "{stdout}");
    // The pack came without its .dae: the texture rows are skipped, and it says so.
    assert!(stdout.contains("is not at hand"), "{stdout}");

    // JSON.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bench.json")).unwrap()).unwrap();
    assert_eq!(json["schema_version"], 1);
    assert!(!json["context"]["adapter"].as_str().unwrap().is_empty());
    assert!(json["context"]["cpu_threads"].as_u64().unwrap() >= 1);
    assert_eq!(json["settings"]["size"], "64x36");
    assert_eq!(json["settings"]["lights"], serde_json::json!([1, 2, 4]));
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), Technique::ALL.len() * 3);
    let scene = rows[0]["scene"].as_str().unwrap().to_string();

    // One CSV per technique and scene: the promised columns, one row per light count in
    // increasing order, a radius, and a per-pass column.
    for t in Technique::ALL {
        let (header, rows) = csv(&out.join(format!("{t}_{scene}.csv")));
        for c in [
            "scene",
            "technique",
            "lights",
            "radius_m",
            "frames",
            "gpu_ms_median",
            "gpu_ms_p5",
            "gpu_ms_p95",
            "cpu_ms_median",
            "fragments_shaded",
            "adapter",
        ] {
            assert!(header.iter().any(|h| h == c), "{t}: no column {c}");
        }
        assert!(
            header
                .iter()
                .any(|h| h.ends_with("_gpu_ms_median") && h != "gpu_ms_median"),
            "{t}: no per-pass column in {header:?}"
        );
        assert_eq!(rows.len(), 3, "{t}: one row per light count");
        let lights: Vec<u32> = rows
            .iter()
            .map(|r| column(&header, r, "lights").parse().unwrap())
            .collect();
        assert_eq!(lights, [1, 2, 4], "{t}");
        for r in &rows {
            assert_eq!(r.len(), header.len(), "{t}: ragged row");
            assert_eq!(column(&header, r, "technique"), t.name());
            assert!(column(&header, r, "radius_m").parse::<f64>().unwrap() > 0.0);
            assert_eq!(column(&header, r, "frames"), "3");
            let gpu: f64 = column(&header, r, "gpu_ms_median").parse().unwrap();
            assert!(gpu.is_finite() && gpu >= 0.0);
        }
    }
    let (_, all) = csv(&out.join("bench.csv"));
    assert_eq!(all.len(), Technique::ALL.len() * 3);

    // Charts: SVG and PNG, non-empty; the PNGs decode.
    for chart in ["frame_time", "passes", "accuracy"] {
        for ext in ["svg", "png"] {
            let p = out.join(format!("{chart}_{scene}.{ext}"));
            let len = std::fs::metadata(&p)
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
                .len();
            assert!(len > 1000, "{} is {len} bytes", p.display());
        }
        let png = image::open(out.join(format!("{chart}_{scene}.png"))).unwrap();
        assert!(png.width() >= 320 && png.height() >= 200);
    }
    let svg = std::fs::read_to_string(out.join(format!("frame_time_{scene}.svg"))).unwrap();
    for t in Technique::ALL {
        assert!(svg.contains(t.name()), "{t} not in the frame-time chart");
    }

    // Accuracy: the reference against an independent render of itself is exact; every
    // technique has its default row, and the CSV has them all.
    let acc = json["accuracy"].as_array().unwrap();
    let reference = acc
        .iter()
        .find(|r| r["setting"] == "reference")
        .expect("a reference row");
    assert_eq!(reference["mean_abs"], 0.0);
    assert_eq!(reference["p99_abs"], 0.0);
    assert_eq!(reference["flip_mean"], 0.0);
    assert!(reference["psnr_db"].is_null(), "identical: infinite PSNR");
    for t in Technique::ALL {
        assert!(
            acc.iter()
                .any(|r| r["technique"] == t.name() && r["setting"] == "default"),
            "{t}: no default accuracy row"
        );
    }
    // Inferred lighting at a quarter of the resolution is measurably off the reference.
    let quarter = acc
        .iter()
        .find(|r| r["setting"] == "inferred-scale=0.25")
        .expect("inferred lighting's scale is varied");
    assert!(quarter["mean_abs"].as_f64().unwrap() > 0.0, "{quarter}");
    let (header, arows) = csv(&out.join("accuracy.csv"));
    assert_eq!(arows.len(), acc.len());
    assert!(header.iter().any(|h| h == "flip_mean"));

    // --compare against the run's own JSON: every row matches, each ratio is printed.
    let again = dir.path().join("again");
    let stdout = run(&[
        pack.as_os_str(),
        "--quick".as_ref(),
        "--size".as_ref(),
        "64x36".as_ref(),
        "--lights".as_ref(),
        "1,2,4".as_ref(),
        "--renderers".as_ref(),
        "forward".as_ref(),
        "--out".as_ref(),
        again.as_os_str(),
        "--compare".as_ref(),
        out.join("bench.json").as_os_str(),
    ]);
    assert!(stdout.contains("compared with"), "{stdout}");
    let compared = stdout
        .lines()
        .filter(|l| l.starts_with(&scene) && l.contains(" forward "))
        .count();
    assert_eq!(compared, 3, "{stdout}");
}

#[test]
fn bad_bench_arguments_are_errors_that_say_what() {
    for (args, needle) in [
        (vec!["bench", "x.pack", "--lights", "8..1"], "above its end"),
        (
            vec!["bench", "x.pack", "--lights", "many"],
            "not a light count",
        ),
        (
            vec!["bench", "x.pack", "--renderers", "forward,plus"],
            "plus",
        ),
        (vec!["bench", "x.pack", "--radius", "0"], "not a radius"),
        (vec!["bench", "x.pack", "--frames", "0"], "frames"),
        (vec!["bench", "missing.pack"], "missing.pack"),
    ] {
        let o = Command::new(PLAYER).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(
            stderr.contains(needle),
            "{args:?}: {needle:?} not in {stderr}"
        );
    }
}

/// Issue 9, "Long work shows progress": with stderr not a terminal (here a pipe), the sweep
/// prints one line per measured row, `bench N/M: SCENE · TECHNIQUE · K lights`.
#[test]
fn a_piped_bench_prints_a_progress_line_per_row() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let o = Command::new(PLAYER)
        .arg("bench")
        .arg(&pack)
        .args([
            "--quick",
            "--renderers",
            "forward,deferred-shading",
            "--lights",
            "1,2",
        ])
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("bench ")).collect();
    assert_eq!(
        lines.len(),
        4,
        "one line per row (2 techniques × 2 counts):\n{stderr}"
    );
    assert!(
        lines[0].starts_with("bench 1/4: ") && lines[0].ends_with("forward · 1 light"),
        "one light is singular:\n{stderr}"
    );
    assert!(
        lines[3].starts_with("bench 4/4: ") && lines[3].contains("deferred-shading · 2 lights"),
        "{stderr}"
    );
}
