//! `cooker build --texture-format bc|rgba8` and `cooker textures`, as a user runs them.

mod common;

use common::{build, cooker, cube_dae, inspect, listing, packs, stderr, stdout, write, Look};
use std::path::{Path, PathBuf};

/// A 64 × 32 smooth colour gradient and a gently rippled normal map (both PNG), and a cube that
/// uses them as its diffuse texture and normal map.
fn gradient_scene(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let colour = image::RgbaImage::from_fn(64, 32, |x, y| {
        image::Rgba([(x * 4) as u8, (y * 8) as u8, (255 - x * 2) as u8, 255])
    });
    colour.save(dir.join("gradient.png")).unwrap();
    let normal = image::RgbaImage::from_fn(32, 32, |x, y| {
        let (nx, ny) = (0.3 * (x as f32 * 0.37).sin(), y as f32 / 31.0 * 0.6 - 0.3);
        let nz = (1.0 - nx * nx - ny * ny).sqrt();
        let c = |v: f32| ((v * 0.5 + 0.5) * 255.0 + 0.5) as u8;
        image::Rgba([c(nx), c(ny), c(nz), 255])
    });
    normal.save(dir.join("normal.png")).unwrap();
    let look = Look {
        diffuse: Some("gradient.png"),
        normal_map: Some("normal.png"),
    };
    write(&dir.join("cube.dae"), &cube_dae(true, true, look))
}

fn formats(pack: &Path) -> Vec<(String, u64)> {
    inspect(pack)["textures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["format"].as_str().unwrap().to_string(),
                t["mips"].as_u64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn bc_and_rgba8_packs_coexist_and_stay_up_to_date() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    let out = dir.path().join("out");
    gradient_scene(&src);
    build(&[&src], &out, &[], true);
    let bc = packs(&out);
    assert_eq!(bc.len(), 1);
    let o = build(&[&src], &out, &["--texture-format", "rgba8", "--why"], true);
    assert!(stdout(&o).contains("1 cooked"), "{}", stdout(&o));
    assert!(stdout(&o).contains("cook settings"), "{}", stdout(&o));
    let both = packs(&out);
    assert_eq!(both.len(), 2, "the bc pack must stay beside the rgba8 one");
    let rgba8 = both.iter().find(|p| **p != bc[0]).unwrap();

    let (bc_formats, rgba8_formats) = (formats(&bc[0]), formats(rgba8));
    assert_eq!(
        bc_formats,
        vec![("bc7_srgb".to_string(), 7), ("bc5_unorm".to_string(), 6)]
    );
    assert_eq!(
        rgba8_formats,
        vec![
            ("rgba8_srgb".to_string(), 7),
            ("rgba8_unorm".to_string(), 6)
        ]
    );

    // Each format's re-cook is up to date and writes nothing.
    let before = listing(&out);
    for extra in [
        &["--texture-format", "rgba8"][..],
        &["--texture-format", "bc"],
        &[],
    ] {
        let o = build(&[&src], &out, extra, true);
        assert!(
            stdout(&o).contains("0 cooked, 1 up to date"),
            "{extra:?}: {}",
            stdout(&o)
        );
    }
    assert_eq!(listing(&out), before);
}

#[test]
fn bad_texture_format_fails_clearly() {
    let o = cooker(&["build", "x.dae", "--texture-format", "bc1"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unknown texture format \"bc1\""),
        "{}",
        stderr(&o)
    );
}

#[test]
fn texture_report_measures_every_level() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    gradient_scene(&src);
    // The scene twice (a copy in a subfolder naming the same files): textures once each.
    let sub = src.join("again");
    let text = cube_dae(
        true,
        true,
        Look {
            diffuse: Some("../gradient.png"),
            normal_map: None,
        },
    );
    write(&sub.join("again.dae"), &text);
    let json_path = dir.path().join("report.json");
    let o = cooker(&[
        "textures",
        &src.display().to_string(),
        "--json",
        &json_path.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = stdout(&o);
    assert!(
        table.contains("gradient.png") && table.contains("total (2 textures)"),
        "{table}"
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json_path).unwrap()).unwrap();
    assert_eq!(v["schema_version"], 1);
    let textures = v["textures"].as_array().unwrap();
    assert_eq!(textures.len(), 2, "{v:#}");
    let kinds: Vec<&str> = textures
        .iter()
        .map(|t| t["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["colour", "normal"]);
    for t in textures {
        let file = t["file"].as_str().unwrap();
        assert!(
            file.ends_with("gradient.png") || file.ends_with("normal.png"),
            "{file}"
        );
        assert!(t["width"].as_u64().unwrap() > 0 && t["height"].as_u64().unwrap() > 0);
        let levels = t["levels"].as_array().unwrap();
        let names: Vec<&str> = levels
            .iter()
            .map(|l| l["quality"].as_str().unwrap())
            .collect();
        assert_eq!(names, ["fast", "balanced", "best"], "{file}");
        // The colour gradient is never exact in BC7; BC5 may store a smooth normal map exactly
        // (`null`, infinite PSNR).
        let colour = t["kind"] == "colour";
        let psnr: Vec<f64> = levels
            .iter()
            .map(|l| {
                assert!(l["seconds"].as_f64().unwrap() > 0.0, "{l}");
                assert!(l["megapixels_per_second"].as_f64().unwrap() > 0.0, "{l}");
                match l["psnr_db"].as_f64() {
                    Some(p) => p,
                    None if !colour => f64::INFINITY,
                    None => panic!("{file}: PSNR not finite: {l}"),
                }
            })
            .collect();
        for p in &psnr {
            assert!(*p > 20.0, "{file}: {psnr:?}");
            assert!(p.is_finite() || !colour, "{file}: {psnr:?}");
        }
        assert!(
            psnr[2] >= psnr[0] - 0.5,
            "{file}: best below fast: {psnr:?}"
        );
    }
}

#[test]
fn texture_report_names_a_missing_texture() {
    let dir = tempfile::tempdir().unwrap();
    let look = Look {
        diffuse: Some("textures/gone.png"),
        normal_map: None,
    };
    let dae = write(&dir.path().join("lost.dae"), &cube_dae(true, true, look));
    let o = cooker(&["textures", &dae.display().to_string()]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("gone.png") && err.contains("file not found") && !err.contains("panicked"),
        "{err}"
    );
    // --skip-missing: a warning naming it, and a report without it.
    let o = cooker(&["textures", &dae.display().to_string(), "--skip-missing"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("gone.png") && stderr(&o).contains("left out"));
    assert!(stdout(&o).contains("total (0 textures)"), "{}", stdout(&o));
}
