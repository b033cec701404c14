//! Issue 3's analytic image tests, end to end: the scene is written as COLLADA, cooked by the
//! cooker library, rendered by the player's headless path (what `player render` runs) with
//! every implemented exact technique (`Technique::is_exact`; inferred lighting's own bounds
//! are tested in tests/render_techniques.rs), and compared with the float64 evaluation of docs/SHADING.md
//! (`shadelab_testkit::reference`): mean absolute error at most 1 step of 8 bits, 99th percentile at
//! most 2 steps. On failure, `<name>.actual.png`, `.expected.png` and `.difference.png` are
//! written under target/test-output/.
//!
//! GPU tests: they run on lavapipe (320 × 180, a few frames in all).

use std::path::{Path, PathBuf};

use glam::DVec3;
use shadelab_format as format;
use shadelab_runtime::headless::{Headless, HeadlessOptions};
use shadelab_runtime::{PackFile, Technique};
use shadelab_testkit::reference::{shading_radius, NORMAL_MAP_FILE};
use shadelab_testkit::{assert_close, FlatScene, RefLight};

const W: u32 = 320;
const H: u32 = 180;

/// Writes the scene as `<name>.dae`, cooks it with the cooker library, writes the pack.
fn cook(dir: &Path, name: &str, scene: &FlatScene) -> PathBuf {
    let dae = dir.join(format!("{name}.dae"));
    std::fs::write(&dae, scene.to_dae()).unwrap();
    if let Some(img) = scene.normal_map_image() {
        img.save_png(&dir.join(NORMAL_MAP_FILE)).unwrap();
    }
    let pack =
        shadelab_cooker::build::cook_file(&dae, &shadelab_cooker::settings::Settings::default())
            .unwrap_or_else(|e| panic!("{}: {e}", dae.display()));
    let path = dir.join(format!("{name}.pack"));
    std::fs::write(&path, format::to_bytes(&pack).unwrap()).unwrap();
    path
}

/// Renders every implemented technique and compares each with the reference.
fn check(name: &str, scene: &FlatScene) {
    let dir = tempfile::tempdir().unwrap();
    let pack = cook(dir.path(), name, scene);
    {
        // The cooked pack holds what the document says, with docs/SHADING.md's radii.
        let pf = PackFile::open(&pack).unwrap();
        let p = pf.pack();
        assert_eq!(p.meshes.len(), 1);
        assert_eq!(p.meshes[0].tangents.is_some(), scene.normal_map.is_some());
        assert_eq!(p.textures.len(), usize::from(scene.normal_map.is_some()));
        assert_eq!(p.mesh_instances.len(), 1);
        assert_eq!(p.cameras.len(), 1);
        assert_eq!(p.lights.len(), scene.lights.len());
        let floor_cells = scene.floor_cells as usize;
        assert_eq!(
            p.meshes[0].vertex_count.to_native() as usize,
            (floor_cells + 1) * (floor_cells + 1)
        );
        let rounded = scene.rounded();
        for (cooked, l) in p.lights.iter().zip(&rounded.lights) {
            // Radii matter for point and spot lights only.
            if matches!(
                l.kind,
                format::LightKind::Ambient | format::LightKind::Directional
            ) {
                continue;
            }
            let expected = shading_radius(l.color, l.kc, l.kl, l.kq);
            let r = cooked.radius.to_native() as f64;
            if expected.is_infinite() {
                // No falloff: the pack's word for "no finite radius" is 0.
                assert_eq!(
                    r,
                    0.0,
                    "{name}: light {:?} has no falloff",
                    cooked.name.as_str()
                );
                continue;
            }
            assert!(
                (r - expected).abs() <= 1e-4 * expected.max(1.0),
                "{name}: light {:?} radius {r}, docs/SHADING.md gives {expected}",
                cooked.name.as_str()
            );
        }
    }
    let expected = scene.render(W, H);
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    for technique in Technique::ALL.into_iter().filter(|t| t.is_exact()) {
        let out = dir.path().join(format!("{name}-{technique}.png"));
        let options = HeadlessOptions {
            technique,
            camera: Some(0).into(),
            width: W,
            height: H,
            time: 0.0,
            check_finite: true,
            headlight: scene.headlight,
            ..HeadlessOptions::default()
        };
        let report = session
            .render_to_file(&pack, &options, &out)
            .unwrap_or_else(|e| panic!("{name} {technique}: {e}"));
        assert!(out.is_file());
        assert_eq!(
            report.nonfinite,
            Some(0),
            "{name} {technique}: NaN or infinity in the HDR target"
        );
        assert_eq!(
            report.headlight,
            scene.has_headlight(),
            "{name} {technique}: the headlight shines exactly when the scene has no light"
        );
        if let Some(g) = &report.grid {
            // A full tile or cluster changes the picture: none may overflow here.
            assert_eq!(g.overflow, 0, "{name} {technique}: {}", g.line());
        }
        assert_eq!(report.counters.instances_visible, 1);
        assert_eq!(report.counters.draw_calls, 1);
        assert_eq!(
            report.counters.triangles,
            (2 * scene.floor_cells * scene.floor_cells) as u64
        );
        assert_close(
            &format!("{name}_{technique}"),
            &report.image,
            &expected,
            1.0,
            2,
        );
    }
}

#[test]
fn analytic_scene_matches_the_float64_reference() {
    check("analytic", &FlatScene::analytic());
}

#[test]
fn the_same_scene_100_km_from_the_origin_matches_too() {
    let far = FlatScene::analytic().moved(DVec3::new(100_000.0, 0.0, -100_000.0));
    check("analytic_100km", &far);
}

#[test]
fn spot_and_directional_lights_match_the_float64_reference() {
    check(
        "analytic_spot_directional",
        &FlatScene::analytic_spot_directional(),
    );
}

#[test]
fn a_light_1_mm_above_the_floor_stays_finite_and_within_bounds() {
    let mut s = FlatScene::analytic();
    s.lights.push(RefLight::point(
        DVec3::new(1.0, 0.001, -3.0),
        [1.0, 1.0, 1.0],
        1.0,
        0.0,
        4.0,
    ));
    check("analytic_1mm", &s);
}

/// A constant normal map tilting the floor's normal: the cooker's UVs (v flipped) and
/// MikkTSpace tangents, BC5 (or RGBA8) decoding and the +Y-green convention, against the
/// reference's tangent frame (T = +u, B = +v).
#[test]
fn a_normal_mapped_floor_matches_the_float64_reference() {
    check(
        "analytic_normal_mapped",
        &FlatScene::analytic_normal_mapped(),
    );
}

/// docs/SHADING.md's headlight: a scene with no point, spot or directional light is lit by a
/// white directional light along the view, with an ambient of 0.1 when its own is black.
#[test]
fn a_scene_without_lights_gets_the_headlight() {
    let mut s = FlatScene::analytic();
    s.lights.clear();
    assert!(s.has_headlight());
    check("headlight_no_lights", &s);
    // A black ambient is replaced by 0.1; a coloured one is kept.
    check("headlight_black_ambient", &FlatScene::analytic_unlit());
    s.lights = vec![RefLight::ambient([0.05, 0.02, 0.01])];
    check("headlight_own_ambient", &s);
    // The reference differs: the headlight is really part of the picture.
    let lit = s.render(W, H);
    let mut off = s.clone();
    off.headlight = false;
    let unlit = off.render(W, H);
    assert_ne!(lit.rgba, unlit.rgba);
}

/// `--no-headlight`: the scene keeps only its own ambient (no headlight, no extra ambient).
#[test]
fn the_headlight_can_be_turned_off() {
    let mut s = FlatScene::analytic();
    s.lights = vec![RefLight::ambient([0.2, 0.15, 0.1])];
    s.headlight = false;
    assert!(!s.has_headlight());
    check("headlight_off", &s);
}

/// docs/SHADING.md: a light without falloff has no finite radius: it lights the scene fully
/// however far it stands, never culled, in every technique
/// ([`FlatScene::analytic_far_lights`]).
#[test]
fn lights_far_from_the_scene_light_it_by_their_kind() {
    let s = FlatScene::analytic_far_lights();
    let far = s.lights[1..3].iter().map(|l| l.position.length());
    assert!(far.into_iter().all(|d| d > 3.0 * s.diagonal()));
    check("far_lights", &s);
    // The far lights really light it: brighter than with the ambient alone.
    let lit = s.render(W, H);
    let mut dark = s.clone();
    dark.lights.truncate(1);
    dark.headlight = false;
    let dark = dark.render(W, H);
    let mean = |img: &shadelab_runtime::image::Image| {
        img.rgba.iter().map(|&v| v as f64).sum::<f64>() / img.rgba.len() as f64
    };
    assert!(
        mean(&lit) > mean(&dark) + 40.0,
        "{} vs {}",
        mean(&lit),
        mean(&dark)
    );
}
