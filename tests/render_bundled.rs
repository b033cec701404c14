//! The bundled scene through the whole pipeline: `assets/showroom.dae` (textures, normal maps,
//! every light kind, two cameras, animation, transparency) cooked by the cooker library and
//! rendered headless by every technique from both of its cameras: no NaN or
//! infinite value in the HDR target, and a non-trivial image. A damaged copy of its pack is
//! refused with an error that names the file.
//!
//! GPU test: runs on lavapipe at 320 × 180.

use std::path::{Path, PathBuf};

use shadelab_format as format;
use shadelab_runtime::headless::{Headless, HeadlessOptions};
use shadelab_runtime::{PackFile, Technique};

fn cook_showroom(dir: &Path) -> PathBuf {
    let dae = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/showroom.dae");
    let pack =
        shadelab_cooker::build::cook_file(&dae, &shadelab_cooker::settings::Settings::default())
            .unwrap_or_else(|e| panic!("{}: {e}", dae.display()));
    let path = dir.join("showroom.pack");
    std::fs::write(&path, format::to_bytes(&pack).unwrap()).unwrap();
    path
}

#[test]
fn bundled_scene_renders_finite_and_non_trivial_images() {
    let dir = tempfile::tempdir().unwrap();
    let pack = cook_showroom(dir.path());
    let cameras = PackFile::open(&pack).unwrap().pack().cameras.len();
    assert_eq!(cameras, 2, "showroom.dae has two cameras");
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    for technique in Technique::ALL {
        for camera in 0..cameras {
            let options = HeadlessOptions {
                technique,
                camera: Some(camera).into(),
                width: 320,
                height: 180,
                time: 0.75,
                check_finite: true,
                ..HeadlessOptions::default()
            };
            let r = session
                .render(&pack, &options)
                .unwrap_or_else(|e| panic!("{technique} camera {camera}: {e}"));
            let what = format!("{technique} camera {camera}");
            assert_eq!(
                r.nonfinite,
                Some(0),
                "{what}: NaN or infinity in the HDR target"
            );
            assert!(r.warnings.is_empty(), "{what}: {:?}", r.warnings);
            assert!(
                r.counters.instances_visible > 0 && r.counters.draw_calls > 0,
                "{what}: {:?}",
                r.counters
            );
            // Non-trivial: many distinct colours, a spread of brightness, not black.
            let mut colours: Vec<[u8; 3]> = r
                .image
                .rgba
                .chunks_exact(4)
                .map(|p| [p[0], p[1], p[2]])
                .collect();
            let luma: Vec<f64> = colours
                .iter()
                .map(|c| 0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64)
                .collect();
            let mean = luma.iter().sum::<f64>() / luma.len() as f64;
            let sd =
                (luma.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / luma.len() as f64).sqrt();
            colours.sort_unstable();
            colours.dedup();
            if colours.len() < 500 || mean < 10.0 || sd < 8.0 {
                let p = shadelab_testkit::test_output_dir()
                    .join(format!("showroom_{technique}_{camera}.actual.png"));
                let _ = std::fs::create_dir_all(p.parent().unwrap());
                let _ = r.image.save_png(&p);
                panic!("{what}: trivial image ({} colours, mean luma {mean:.1}, sd {sd:.1}); written to {}", colours.len(), p.display());
            }
        }
    }
}

#[test]
fn a_damaged_pack_is_refused_with_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let pack = cook_showroom(dir.path());
    let mut bytes = std::fs::read(&pack).unwrap();
    let damaged = dir.path().join("damaged-showroom.pack");
    let truncated = dir.path().join("truncated-showroom.pack");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    // Garble the archive's root object (the end of an rkyv archive).
    let n = bytes.len();
    for b in &mut bytes[n - 24..] {
        *b ^= 0x5A;
    }
    std::fs::write(&damaged, &bytes).unwrap();
    // By default the content hash refuses the damage first; without it, bytecheck does.
    let unverified = shadelab_runtime::pack::OpenOptions { verify_hash: false };
    for (path, verify, needle) in [
        (&damaged, true, "content hash does not match"),
        (&damaged, false, "invalid"),
        (&truncated, true, "truncated"),
    ] {
        let opened = if verify {
            PackFile::open(path)
        } else {
            PackFile::open_with(path, unverified)
        };
        let err = match opened {
            Ok(_) => panic!("{} was accepted", path.display()),
            Err(e) => e.to_string(),
        };
        let name = path.file_name().unwrap().to_str().unwrap();
        assert!(err.contains(name) && err.contains(needle), "{err}");
        assert!(!err.contains("without error information"), "{err}");
    }
}
