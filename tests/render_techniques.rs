//! Issue 4: every technique of `Technique::ALL` computes docs/SHADING.md's picture.
//!
//! - The analytic floor (shadelab_testkit::reference) with point, spot, directional and ambient light,
//!   at the origin, 100 km away and with a light 1 mm above the floor, against the float64
//!   reference: forward, deferred shading and deferred lighting within mean ≤ 1 and p99 ≤ 2
//!   steps of 8 bits; inferred lighting within the bounds its module doc states.
//! - 1 024 small point lights (more than any fixed-size array would hold) against forward
//!   shading, forward against the reference; no pixel of deferred shading, deferred lighting or
//!   full-scale inferred lighting more than 2 steps off (a light left out would show), and no
//!   pixel of clustered forward or tiled deferred more than 1 step off.
//! - The bundled textured, normal-mapped showroom against forward shading: PSNR and SSIM
//!   (8 × 8 windows on luma), with thresholds per technique.
//! - Every precision setting renders, within its own bounds; resizing keeps a renderer exact.
//!
//! On failure the actual, expected and difference images are written under
//! target/test-output/. GPU tests: lavapipe, 320 × 180.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use glam::DVec3;
use shadelab_format::{self as format, LightKind};
use shadelab_runtime::headless::{count_nonfinite_f16, select_view, Offscreen, OUTPUT_FORMAT};
use shadelab_runtime::image::{compare, psnr, ssim, Image};
use shadelab_runtime::renderer::light_volumes::{LightPlan, VolumeDraw};
use shadelab_runtime::renderer::settings::{LightFormat, NormalEncoding};
use shadelab_runtime::renderer::{FrameInputs, GBufferSettings, GpuScene, Technique};
use shadelab_runtime::scene::Scene;
use shadelab_runtime::shaders::ShaderLibrary;
use shadelab_runtime::{GpuContext, PackFile};
use shadelab_testkit::{write_failure_images, FlatScene, RefLight};

const W: u32 = 320;
const H: u32 = 180;

/// Bounds against the float64 reference (mean steps, p99 steps) per technique on the analytic
/// floors. Inferred lighting's are measured (its module doc: mean ≤ 0.12, p99 ≤ 2 there).
fn reference_bounds(t: Technique) -> (f64, u8) {
    if t.is_exact() {
        (1.0, 2)
    } else {
        (0.5, 3)
    }
}

/// Inferred lighting against forward shading on 1 024 lights, whose pools at the far end of
/// the floor are a few scaled texels wide (measured: mean 0.59, p99 9).
const MANY_LIGHTS_INFERRED: (f64, u8) = (1.0, 10);

/// One GPU context for the whole file (tests run in parallel threads; wgpu serialises).
fn ctx() -> &'static GpuContext {
    static CTX: OnceLock<GpuContext> = OnceLock::new();
    CTX.get_or_init(|| GpuContext::headless().expect("a GPU adapter (lavapipe in CI)"))
}

struct Rendered {
    image: Image,
    nonfinite: usize,
    target_bytes: u64,
    passes: Vec<&'static str>,
}

/// Renders one frame of `pack` from `camera` with a technique and settings, at each size of
/// `sizes` in turn with the same renderer (so the last size exercises `resize`); returns the
/// last frame.
fn render_sizes(
    pack: &PackFile,
    technique: Technique,
    settings: &GBufferSettings,
    camera: usize,
    time: f64,
    sizes: &[(u32, u32)],
) -> Rendered {
    let ctx = ctx();
    let mut scene = Scene::from_pack(pack.pack());
    scene.update(time);
    let mut gpu = GpuScene::new(ctx, pack.pack(), &scene);
    let mut shaders = ShaderLibrary::new();
    let (w0, h0) = sizes[0];
    let mut renderer = technique.build(ctx, &gpu, w0, h0, settings);
    let mut last = None;
    for &(w, h) in sizes {
        let view = select_view(pack.path(), &scene, Some(camera), w as f32 / h as f32).unwrap();
        let frame = gpu.prepare(ctx, &scene, &view, w, h, time as f32);
        let out = Offscreen::new(ctx, w, h);
        let timings = renderer
            .render(
                ctx,
                &mut shaders,
                &FrameInputs {
                    scene: &gpu,
                    frame: &frame,
                    output: &out.view,
                    output_format: OUTPUT_FORMAT,
                    wait_for_timings: true,
                },
            )
            .unwrap_or_else(|e| panic!("{technique}: {e}"));
        let image = out.read(ctx).unwrap_or_else(|e| panic!("{technique}: {e}"));
        let hdr = renderer
            .hdr_color()
            .expect("every technique exposes its HDR target");
        last = Some(Rendered {
            image,
            nonfinite: count_nonfinite_f16(ctx, hdr).unwrap(),
            target_bytes: renderer.target_bytes(),
            passes: timings.iter().map(|p| p.name).collect(),
        });
    }
    last.expect("at least one size")
}

fn render(
    pack: &PackFile,
    technique: Technique,
    settings: &GBufferSettings,
    camera: usize,
    time: f64,
) -> Rendered {
    render_sizes(pack, technique, settings, camera, time, &[(W, H)])
}

/// Writes a pack to `dir` and opens it.
fn open(dir: &Path, name: &str, pack: &format::Pack) -> PackFile {
    let path = dir.join(format!("{name}.pack"));
    std::fs::write(&path, format::to_bytes(pack).unwrap()).unwrap();
    PackFile::open(&path).unwrap()
}

/// Panics (writing the three images) when `actual` is not within the bounds of `expected`.
fn assert_within(name: &str, actual: &Image, expected: &Image, bounds: (f64, u8)) {
    let c = compare(actual, expected);
    println!("{name}: {c}");
    if c.mean > bounds.0 || c.p99 > bounds.1 {
        let where_ = write_failure_images(name, actual, expected);
        panic!(
            "{name}: {c} (allowed: mean {}, p99 {}); {where_}",
            bounds.0, bounds.1
        );
    }
}

/// A light of radius `r` by docs/SHADING.md's rule for generated lights (kc = 1, kl = 0).
fn generated(position: DVec3, color: [f64; 3], r: f64) -> RefLight {
    let max = color.iter().cloned().fold(0.0, f64::max);
    RefLight {
        radius: Some(r),
        ..RefLight::point(position, color, 1.0, 0.0, (256.0 * max - 1.0) / (r * r))
    }
}

/// The analytic floor with every light kind and every way of drawing a light volume
/// ([`VolumeDraw`]): the issue 3 scene (the camera inside most volumes: back faces), a narrow
/// spot around the camera (cone, back faces) and a small one far off (cone, front faces), a
/// wide spot (sphere), a small point light far off (sphere, front faces), a light whose
/// volume holds the camera and crosses the near plane, a dim one 1.5 km wide, and a dim
/// directional light (full screen).
fn mixed_lights() -> FlatScene {
    let mut s = FlatScene::analytic();
    let spot = |l: RefLight, direction: DVec3, angle, exponent| RefLight {
        kind: LightKind::Spot,
        direction,
        falloff_angle: angle,
        falloff_exponent: exponent,
        ..l
    };
    let down = DVec3::new(0.3, -1.0, -0.2);
    s.lights.extend([
        spot(
            RefLight::point(DVec3::new(2.0, 2.5, -6.0), [1.6, 1.3, 0.9], 1.0, 0.0, 0.4),
            down,
            50.0,
            2.0,
        ),
        spot(
            generated(DVec3::new(-2.0, 0.5, -10.0), [2.0, 0.8, 0.4], 3.0),
            down,
            40.0,
            1.0,
        ),
        spot(
            RefLight::point(DVec3::new(-3.0, 1.0, -2.0), [0.5, 0.9, 0.6], 1.0, 0.0, 0.4),
            DVec3::new(0.2, -1.0, 0.1),
            140.0,
            0.0,
        ),
        generated(DVec3::new(3.0, 0.2, -8.0), [0.4, 1.2, 1.6], 1.5),
        generated(DVec3::new(0.0, 1.5, 0.5), [0.4, 0.3, 0.2], 3.0),
        generated(DVec3::new(5.0, 20.0, -40.0), [0.05, 0.05, 0.05], 1500.0),
        RefLight {
            kind: LightKind::Directional,
            direction: DVec3::new(-0.4, -1.0, -0.3),
            ..RefLight::point(DVec3::ZERO, [0.04, 0.04, 0.05], 1.0, 0.0, 0.0)
        },
    ]);
    s
}

#[test]
fn the_mixed_scene_draws_every_kind_of_light_volume() {
    let scene = mixed_lights();
    let dir = tempfile::tempdir().unwrap();
    let pack = open(dir.path(), "volumes", &scene.to_pack());
    let ctx = ctx();
    let s = Scene::from_pack(pack.pack());
    let mut gpu = GpuScene::new(ctx, pack.pack(), &s);
    let view = select_view(pack.path(), &s, Some(0), W as f32 / H as f32).unwrap();
    let frame = gpu.prepare(ctx, &s, &view, W, H, 0.0);
    assert_eq!(
        frame.lights.len(),
        scene.lights.len() - 1,
        "every light but the ambient"
    );
    let plan = LightPlan::new(&frame.lights, &frame.view);
    assert_eq!(plan.count(), frame.lights.len());
    let counts: Vec<u32> = VolumeDraw::ALL.iter().map(|d| plan.count_of(*d)).collect();
    // Sphere front: the small point light; sphere back: three issue 3 lights, the wide
    // spot, the light around the camera and the 1.5 km one (scene cameras have an infinite
    // far plane, so no bounded light needs the full-screen fallback here; see the unit tests
    // of light_volumes::classify); cone front and back: the two narrow spots; full screen:
    // the directional light and issue 3's light without falloff (no finite radius).
    assert_eq!(counts, [1, 6, 1, 1, 2], "{:?}", VolumeDraw::ALL);
}

/// Every technique on `scene` against the float64 reference, with the technique's bounds.
fn check_against_reference(dir: &Path, name: &str, scene: &FlatScene) {
    let pack = open(dir, name, &scene.to_pack());
    let expected = scene.render(W, H);
    for t in Technique::ALL {
        let r = render(&pack, t, &GBufferSettings::default(), 0, 0.0);
        assert_eq!(
            r.nonfinite, 0,
            "{name} {t}: NaN or infinity in the HDR target"
        );
        assert_within(
            &format!("techniques_{name}_{t}"),
            &r.image,
            &expected,
            reference_bounds(t),
        );
    }
}

#[test]
fn every_technique_matches_the_reference_on_the_analytic_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let offset = DVec3::new(100_000.0, 0.0, -100_000.0);
    let mut touching = mixed_lights();
    touching.lights.push(RefLight::point(
        DVec3::new(1.0, 0.001, -3.0),
        [1.0, 1.0, 1.0],
        1.0,
        0.0,
        4.0,
    ));
    for (name, scene) in [
        ("analytic", FlatScene::analytic()),
        ("spot_directional", FlatScene::analytic_spot_directional()),
        ("mixed", mixed_lights()),
        ("mixed_100km", mixed_lights().moved(offset)),
        ("mixed_1mm", touching),
        ("far_lights", FlatScene::analytic_far_lights()),
        ("headlight", FlatScene::analytic_unlit()),
    ] {
        check_against_reference(dir.path(), name, &scene);
    }
}

/// Issue 10, "Numerically stable at the extremes": spot cones from 0.001° to 179.9°
/// ([`FlatScene::spot_cone`]), each framed so that its edge covers thousands of pixels. Every
/// technique within its bounds against the float64 reference over the whole image, and the
/// exact ones also at every pixel the spot lights: at most [`CONE_MAX_STEPS`] off (before the
/// shaders evaluated the cone on 1 − cos, 0.02° drew a square in forward shading and nothing
/// in the deferred techniques).
#[test]
fn spot_cones_from_0_001_to_179_9_degrees_match_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    for angle in [0.001, 0.02, 0.05, 1.0, 35.0, 120.0, 179.9] {
        let scene = FlatScene::spot_cone(angle);
        let name = format!("spot_cone_{angle}");
        let pack = open(dir.path(), &name, &scene.to_pack());
        let expected = scene.render(W, H);
        let mut dark = scene.clone();
        dark.lights.truncate(1);
        dark.headlight = false;
        let ambient_only = dark.render(W, H);
        // The pixels the spot lights (differs from the ambient alone by more than 2 steps).
        let region: Vec<usize> = (0..(W * H) as usize)
            .filter(|&i| {
                (0..3).any(|k| expected.rgba[4 * i + k].abs_diff(ambient_only.rgba[4 * i + k]) > 2)
            })
            .collect();
        assert!(
            region.len() >= 2000 && region.len() < (W * H) as usize,
            "{name}: the spot lights {} pixels; the framing is off",
            region.len()
        );
        for t in Technique::ALL {
            let r = render(&pack, t, &GBufferSettings::default(), 0, 0.0);
            assert_eq!(r.nonfinite, 0, "{name} {t}: NaN or infinity");
            let label = format!("techniques_{name}_{t}");
            let bounds = if t.is_exact() {
                reference_bounds(t)
            } else {
                INFERRED_CONE
            };
            assert_within(&label, &r.image, &expected, bounds);
            if t.is_exact() {
                let worst = region
                    .iter()
                    .flat_map(|&i| (0..3).map(move |k| 4 * i + k))
                    .map(|j| r.image.rgba[j].abs_diff(expected.rgba[j]))
                    .max()
                    .unwrap_or(0);
                if worst > CONE_MAX_STEPS {
                    let where_ = write_failure_images(&label, &r.image, &expected);
                    panic!(
                        "{name} {t}: {worst} steps off inside the cone (allowed {CONE_MAX_STEPS}); {where_}"
                    );
                }
            }
        }
    }
}

/// Issue 10: a bright light on the floor, 1 µm and 1 mm above it
/// ([`FlatScene::light_on_floor`]): near-zero N·L times a large attenuation must not amplify
/// rounding. Every technique within its bounds over the whole image, and the exact ones at most
/// [`ON_SURFACE_MAX_STEPS`] off at every pixel within the light's neighbourhood (the pixels a
/// copy of it 0.3 m up lights).
#[test]
fn a_light_on_the_floor_and_just_above_it_matches_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let probe = FlatScene::light_on_floor(0.3).render(W, H);
    let mut dark = FlatScene::light_on_floor(0.3);
    dark.lights.truncate(1);
    dark.headlight = false;
    let ambient_only = dark.render(W, H);
    let region: Vec<usize> = (0..(W * H) as usize)
        .filter(|&i| {
            (0..3).any(|k| probe.rgba[4 * i + k].abs_diff(ambient_only.rgba[4 * i + k]) > 8)
        })
        .collect();
    assert!(
        region.len() >= 2000,
        "the light's neighbourhood is {} pixels",
        region.len()
    );
    for height in [0.0, 1e-6, 1e-3] {
        let scene = FlatScene::light_on_floor(height);
        let name = format!("light_on_floor_{height}");
        let pack = open(dir.path(), &name, &scene.to_pack());
        let expected = scene.render(W, H);
        for t in Technique::ALL {
            let r = render(&pack, t, &GBufferSettings::default(), 0, 0.0);
            assert_eq!(r.nonfinite, 0, "{name} {t}: NaN or infinity");
            let label = format!("techniques_{name}_{t}");
            assert_within(&label, &r.image, &expected, reference_bounds(t));
            let worst = region
                .iter()
                .flat_map(|&i| (0..3).map(move |k| 4 * i + k))
                .map(|j| r.image.rgba[j].abs_diff(expected.rgba[j]))
                .max()
                .unwrap_or(0);
            println!("{label}: worst {worst} steps in the light's neighbourhood");
            if t.is_exact() && worst > ON_SURFACE_MAX_STEPS {
                let where_ = write_failure_images(&label, &r.image, &expected);
                panic!(
                    "{name} {t}: {worst} steps off near the light (allowed {ON_SURFACE_MAX_STEPS}); {where_}"
                );
            }
        }
    }
}

/// Largest 8-bit error of an exact technique near the light in
/// [`a_light_on_the_floor_and_just_above_it_matches_the_reference`].
const ON_SURFACE_MAX_STEPS: u8 = 3;

/// Inferred lighting on the cone scenes: its light buffer (0.7 scale) softens the cone's edge,
/// a ring a few pixels wide, so the whole-image p99 goes past its analytic-floor bound there.
const INFERRED_CONE: (f64, u8) = (0.5, 8);

/// Largest 8-bit error of an exact technique at a pixel lit by a spot light in
/// [`spot_cones_from_0_001_to_179_9_degrees_match_the_reference`].
const CONE_MAX_STEPS: u8 = 3;

#[test]
fn every_technique_matches_the_reference_with_a_normal_map() {
    let dir = tempfile::tempdir().unwrap();
    check_against_reference(
        dir.path(),
        "normal_mapped",
        &FlatScene::analytic_normal_mapped(),
    );
}

#[test]
fn a_thousand_small_lights_match_forward_shading() {
    let scene = FlatScene::analytic_many_lights(32);
    assert_eq!(scene.lights.len(), 1 + 1024);
    let dir = tempfile::tempdir().unwrap();
    let pack = open(dir.path(), "many_lights", &scene.to_pack());
    assert_eq!(pack.pack().lights.len(), 1025);
    let d = GBufferSettings::default();
    let forward = render(&pack, Technique::Forward, &d, 0, 0.0);
    // Forward shading has every light: it matches the float64 reference.
    assert_within(
        "techniques_many_lights_forward_vs_reference",
        &forward.image,
        &scene.render(W, H),
        reference_bounds(Technique::Forward),
    );
    // Inferred lighting at full scale runs the same light pass at every pixel; a light left
    // out would show as a pool many steps off.
    let full = GBufferSettings {
        inferred_scale: 1.0,
        ..d
    };
    for (name, t, settings, bounds, max) in [
        (
            "deferred-shading",
            Technique::DeferredShading,
            d,
            (1.0, 2),
            2,
        ),
        (
            "deferred-lighting",
            Technique::DeferredLighting,
            d,
            (1.0, 2),
            2,
        ),
        // The light grid's techniques evaluate every light that reaches a pixel, in f32.
        (
            "clustered-forward",
            Technique::ClusteredForward,
            d,
            (1.0, 1),
            1,
        ),
        ("tiled-deferred", Technique::TiledDeferred, d, (1.0, 1), 1),
        (
            "inferred-lighting_scale_1",
            Technique::InferredLighting,
            full,
            (1.0, 2),
            2,
        ),
        (
            "inferred-lighting",
            Technique::InferredLighting,
            d,
            MANY_LIGHTS_INFERRED,
            255,
        ),
    ] {
        let r = render(&pack, t, &settings, 0, 0.0);
        assert_eq!(r.nonfinite, 0, "{name}");
        let label = format!("techniques_many_lights_{name}_vs_forward");
        assert_within(&label, &r.image, &forward.image, bounds);
        let c = compare(&r.image, &forward.image);
        if c.max > max {
            let where_ = write_failure_images(&label, &r.image, &forward.image);
            panic!("{label}: {c}: a pixel is more than {max} steps off; {where_}");
        }
    }
}

/// Least PSNR (dB) and SSIM against forward shading on the normal-mapped showroom.
fn showroom_bounds(t: Technique) -> (f64, f64) {
    if t == Technique::Forward {
        (f64::INFINITY, 1.0)
    } else if t.is_exact() {
        // Measured: 64–65 dB, SSIM 1.0000 (f16 G-buffer rounding only).
        (55.0, 0.999)
    } else {
        // Measured (inferred lighting): 41.0–41.3 dB, SSIM 0.990–0.993 (normal-mapped detail
        // at 0.7 scale).
        (38.0, 0.985)
    }
}

fn showroom() -> &'static (tempfile::TempDir, PathBuf) {
    static PACK: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    PACK.get_or_init(|| {
        let dae = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/showroom.dae");
        let pack = shadelab_cooker::build::cook_file(
            &dae,
            &shadelab_cooker::settings::Settings::default(),
        )
        .unwrap_or_else(|e| panic!("{}: {e}", dae.display()));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("showroom.pack");
        std::fs::write(&path, format::to_bytes(&pack).unwrap()).unwrap();
        (dir, path)
    })
}

#[test]
fn the_showroom_matches_forward_shading() {
    let pack = PackFile::open(&showroom().1).unwrap();
    let p = pack.pack();
    assert!(
        p.textures.len() >= 5,
        "the showroom has textures and normal maps"
    );
    assert!(p
        .lights
        .iter()
        .any(|l| matches!(l.kind, format::ArchivedLightKind::Spot)));
    assert!(
        p.materials.iter().any(|m| m.opacity.to_native() < 1.0),
        "and a transparent pane"
    );
    for camera in 0..2 {
        let forward = render(
            &pack,
            Technique::Forward,
            &GBufferSettings::default(),
            camera,
            0.75,
        );
        for t in Technique::ALL {
            let r = render(&pack, t, &GBufferSettings::default(), camera, 0.75);
            assert_eq!(r.nonfinite, 0, "{t}");
            assert!(
                r.passes.is_empty() || r.passes.contains(&"resolve"),
                "{t}: {:?}",
                r.passes
            );
            let (p, s) = (
                psnr(&r.image, &forward.image),
                ssim(&r.image, &forward.image),
            );
            let (min_p, min_s) = showroom_bounds(t);
            println!(
                "showroom camera {camera} {t}: PSNR {p:.2} dB, SSIM {s:.4}, {} bytes of targets",
                r.target_bytes
            );
            if p < min_p || s < min_s {
                let name = format!("techniques_showroom_cam{camera}_{t}");
                let where_ = write_failure_images(&name, &r.image, &forward.image);
                panic!("{name}: PSNR {p:.2} dB (≥ {min_p}), SSIM {s:.4} (≥ {min_s}); {where_}");
            }
        }
    }
}

#[test]
fn every_precision_setting_renders_within_its_bounds() {
    let scene = mixed_lights();
    let dir = tempfile::tempdir().unwrap();
    let pack = open(dir.path(), "settings", &scene.to_pack());
    let expected = scene.render(W, H);
    for t in [
        Technique::DeferredShading,
        Technique::DeferredLighting,
        Technique::InferredLighting,
    ] {
        for normal_encoding in NormalEncoding::ALL {
            for light_format in LightFormat::ALL {
                if t == Technique::DeferredShading && light_format != LightFormat::Rgba16Float {
                    continue; // deferred shading has no light buffers
                }
                let settings = GBufferSettings {
                    normal_encoding,
                    light_format,
                    ..GBufferSettings::default()
                };
                let r = render(&pack, t, &settings, 0, 0.0);
                assert_eq!(r.nonfinite, 0);
                let mut bounds = reference_bounds(t);
                if normal_encoding == NormalEncoding::Rgba8 {
                    bounds = (bounds.0 + 0.5, bounds.1 + 3);
                }
                if light_format == LightFormat::Rg11b10Float {
                    bounds = (bounds.0 + 1.0, bounds.1 + 4);
                }
                assert_within(
                    &format!("techniques_settings_{t}_{normal_encoding}_{light_format}"),
                    &r.image,
                    &expected,
                    bounds,
                );
            }
        }
    }
    // Inferred lighting at full scale is deferred lighting, up to rounding.
    let full = GBufferSettings {
        inferred_scale: 1.0,
        ..GBufferSettings::default()
    };
    let a = render(&pack, Technique::InferredLighting, &full, 0, 0.0);
    let b = render(&pack, Technique::DeferredLighting, &full, 0, 0.0);
    assert_within("techniques_inferred_scale_1", &a.image, &b.image, (0.05, 1));
    assert!(a.target_bytes > b.target_bytes);
    let half = GBufferSettings {
        inferred_scale: 0.5,
        ..GBufferSettings::default()
    };
    let c = render(&pack, Technique::InferredLighting, &half, 0, 0.0);
    assert!(c.target_bytes < a.target_bytes);
    assert_within(
        "techniques_inferred_scale_0.5",
        &c.image,
        &expected,
        (1.5, 4),
    );
}

#[test]
fn resizing_gives_the_image_of_a_fresh_renderer() {
    let scene = mixed_lights();
    let dir = tempfile::tempdir().unwrap();
    let pack = open(dir.path(), "resize", &scene.to_pack());
    let d = GBufferSettings::default();
    for t in Technique::ALL {
        let fresh = render_sizes(&pack, t, &d, 0, 0.0, &[(W, H)]);
        let resized = render_sizes(&pack, t, &d, 0, 0.0, &[(160, 90), (W, H)]);
        assert_eq!(fresh.target_bytes, resized.target_bytes, "{t}");
        let c = compare(&resized.image, &fresh.image);
        assert_eq!(c.max, 0, "{t}: {c}");
    }
}

/// Issue 10: the hard cases that held before it, kept as named scenes generated here, each
/// against the float64 reference within the technique's bounds: a near plane of 1e-4 m with the
/// far plane at 1e6 m, the camera exactly on a point light (distance 0: the light's volume holds
/// the camera and crosses the near plane), light radii of 1e-4 m (0.05 mm above the floor) and
/// 1e5 m, and the scene 10 000 km from the origin (every coordinate an integer there, so exact in
/// f32; 100 km is in [`every_technique_matches_the_reference_on_the_analytic_scenes`]). The
/// camera inside a light's volume is in [`mixed_lights`].
#[test]
fn the_hard_cases_that_held_before_issue_10_still_hold() {
    let dir = tempfile::tempdir().unwrap();
    let mut near_far = FlatScene::analytic();
    near_far.znear = 1e-4;
    near_far.zfar = 1e6;
    let mut on_light = FlatScene::analytic();
    on_light.eye = on_light.lights[1].position;
    on_light.target = on_light.eye + DVec3::new(0.0, -1.5, -3.0);
    let mut radii = FlatScene::analytic();
    radii.lights.push(generated(
        DVec3::new(0.5, 5e-5, -4.0),
        [1.0, 1.0, 1.0],
        1e-4,
    ));
    radii.lights.push(generated(
        DVec3::new(0.0, 40.0, -10.0),
        [0.02, 0.02, 0.02],
        1e5,
    ));
    let far = FlatScene::analytic().moved(DVec3::new(1e7, 0.0, -1e7));
    for (name, scene) in [
        ("near_1e-4_far_1e6", near_far),
        ("camera_on_a_light", on_light),
        ("radii_1e-4_and_1e5", radii),
        ("analytic_10000km", far),
    ] {
        check_against_reference(dir.path(), name, &scene);
    }
}
