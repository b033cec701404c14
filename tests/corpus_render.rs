//! The corpus sweep (issue 9, "Real files must not render black"): every `.dae` of
//! `../shared/corpus` that cooks is rendered with forward shading from camera 0 (the framing
//! camera when it has none) at 160 × 90, and the image must not be all one colour, unless the
//! pack has nothing to draw (no instance with a triangle: only `<lines>`, only `<brep>`, no
//! `<instance_geometry>`). A scene with no light of its own is lit by the headlight
//! (docs/SHADING.md), and a light without falloff reaches it however far it stands, so
//! nothing that cooks renders black.
//!
//! Files that do not cook are tests/corpus.rs's business (refused with a clear error). The
//! table of outcomes is printed (`cargo test --release --test corpus_render -- --nocapture`);
//! the images of failures are written under target/test-output/corpus_render/.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use shadelab_cooker::build::{cook_scene, Options, Status};
use shadelab_cooker::timings::Timings;
use shadelab_runtime::headless::{Headless, HeadlessOptions};
use shadelab_runtime::{PackFile, Technique};

const W: u32 = 160;
const H: u32 = 90;

/// Files that cook and draw but render all one colour from camera 0 for a reason in the file,
/// each with that reason. The test fails when one of them starts to render something, so the
/// list cannot go stale.
const ONE_COLOUR_EXPECTED: &[(&str, &str)] = &[(
    "pycollada/collada/tests/data/trifans.dae",
    "its only polygon (a fan in z = 0, normal +z) winds clockwise seen from +z, so from the \
     framing camera in front of it it is a back face, culled as docs/SHADING.md says (front \
     faces wind counter-clockwise) and as the file's own normal contradicts",
)];

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/corpus")
}

fn find_dae(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            find_dae(&p, out);
        } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("dae")) {
            out.push(p);
        }
    }
}

/// What one file came to.
enum Outcome {
    /// Not cooked (tests/corpus.rs checks the refusal).
    Refused,
    /// Cooked, but the pack has no instance with a triangle.
    NothingToDraw,
    /// Rendered: the number of distinct colours in the image, and whether the headlight lit it.
    Rendered { colours: usize, headlight: bool },
    /// Cooked and drawable, but the render failed.
    RenderError(String),
}

/// True when some instance of the pack draws at least one triangle.
fn has_something_to_draw(pack: &Path) -> bool {
    let Ok(file) = PackFile::open(pack) else {
        return false;
    };
    let p = file.pack();
    p.mesh_instances.iter().any(|i| {
        p.meshes
            .get(i.mesh.to_native() as usize)
            .is_some_and(|m| m.index_count.to_native() >= 3)
    })
}

#[test]
fn every_corpus_file_that_cooks_renders_something() {
    let corpus = corpus_dir();
    assert!(
        corpus.is_dir(),
        "the COLLADA corpus is missing: expected it at {} (../shared/corpus beside the checkout)",
        corpus.display()
    );
    let mut files = Vec::new();
    find_dae(&corpus, &mut files);
    files.sort();
    assert!(files.len() >= 100, "only {} .dae files found", files.len());
    let out = tempfile::tempdir().unwrap();

    // Cook in parallel (a pool of our own; the cooker's inner parallelism keeps the global one).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let cooked: Vec<Option<PathBuf>> = pool.install(|| {
        files
            .par_iter()
            .map(|f| {
                let options = Options {
                    out_dir: out.path().to_path_buf(),
                    force: true,
                    jobs: 1,
                    ..Options::default()
                };
                let r = std::panic::catch_unwind(|| cook_scene(f, &options, &Timings::new()));
                match r {
                    Ok(r) if r.status != Status::Failed => r.pack,
                    _ => None,
                }
            })
            .collect()
    });

    // Render one at a time on one GPU session.
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    let options = HeadlessOptions {
        technique: Technique::Forward,
        camera: shadelab_runtime::cli::CameraChoice::Default,
        width: W,
        height: H,
        ..HeadlessOptions::default()
    };
    let failures_dir = shadelab_testkit::test_output_dir().join("corpus_render");
    let mut failures = Vec::new();
    let (mut rendered, mut nothing, mut refused, mut headlit) = (0, 0, 0, 0);
    for (file, pack) in files.iter().zip(&cooked) {
        let rel = file.strip_prefix(&corpus).unwrap_or(file).display();
        let outcome = match pack {
            None => Outcome::Refused,
            Some(p) if !has_something_to_draw(p) => Outcome::NothingToDraw,
            Some(p) => match session.render(p, &options) {
                Ok(report) => {
                    let mut colours: Vec<[u8; 4]> = report
                        .image
                        .rgba
                        .chunks_exact(4)
                        .map(|c| [c[0], c[1], c[2], c[3]])
                        .collect();
                    colours.sort_unstable();
                    colours.dedup();
                    if colours.len() < 2 {
                        std::fs::create_dir_all(&failures_dir).unwrap();
                        let name = rel.to_string().replace(['/', '\\'], "_");
                        let _ = report
                            .image
                            .save_png(&failures_dir.join(format!("{name}.actual.png")));
                    }
                    Outcome::Rendered {
                        colours: colours.len(),
                        headlight: report.headlight,
                    }
                }
                Err(e) => Outcome::RenderError(e.to_string()),
            },
        };
        let line = match &outcome {
            Outcome::Refused => {
                refused += 1;
                "not cooked".to_string()
            }
            Outcome::NothingToDraw => {
                nothing += 1;
                "nothing to draw".to_string()
            }
            Outcome::Rendered { colours, headlight } => {
                rendered += 1;
                headlit += usize::from(*headlight);
                let key = rel.to_string().replace('\\', "/");
                let expected = ONE_COLOUR_EXPECTED.iter().find(|(f, _)| *f == key);
                match (expected, *colours < 2) {
                    (None, true) => failures.push(format!("{rel}: rendered all one colour")),
                    (Some(_), false) => failures.push(format!(
                        "{rel}: renders {colours} colours now; remove it from ONE_COLOUR_EXPECTED"
                    )),
                    _ => {}
                }
                format!(
                    "{colours} colours{}",
                    if *headlight { ", headlight" } else { "" }
                )
            }
            Outcome::RenderError(e) => {
                failures.push(format!("{rel}: cooked, but the render failed: {e}"));
                format!("render error: {e}")
            }
        };
        println!("{rel:<90} {line}");
    }
    println!(
        "{} files: {rendered} rendered ({headlit} by the headlight), {nothing} with nothing to \
         draw, {refused} not cooked",
        files.len()
    );
    assert!(
        rendered >= 60,
        "only {rendered} corpus files rendered; the sweep covers too little"
    );
    assert!(
        failures.is_empty(),
        "{} corpus files render wrong (images in {}):\n{}",
        failures.len(),
        failures_dir.display(),
        failures.join("\n")
    );
}
