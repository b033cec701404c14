//! Issue 12: only the effects a scene calls for are simulated, and `player info` says which.
//!
//! - `player info`'s passes and shader variants per technique are exactly those the renderer
//!   records and compiles when it draws the scene from a view that sees all of it (the
//!   session's shader library starts empty for each render and lists what it compiled);
//! - a scene without normal maps cooks no tangents (and no UVs without textures) and compiles
//!   no normal-mapping variant; a scene without spot lights compiles no spot-light code (so no
//!   spot-light pipeline can exist);
//! - removing a feature (transparency, the spot light, vertex colours, the alpha test) removes
//!   its variants and passes, and adding it back gives the same pack and the same image, byte
//!   for byte (tolerance: none; actual, expected and difference images are written on failure);
//! - vertex colours (a `COLOR` input) render as the float64 reference says in every technique
//!   (forward shading's bounds, mean ≤ 1 and p99 ≤ 2 steps, for the exact techniques; mean ≤
//!   0.5, p99 ≤ 3 for inferred lighting), and a scene without them has no colour stream and no
//!   `VERTEX_COLOR` variant;
//! - a cutout diffuse texture is alpha-tested: the pack marks `alpha_test`, every technique
//!   draws it in its opaque passes with holes where the reference has them (the same bounds,
//!   on the pixels that are not next to a hole's edge), never blended.
//!
//! Small generated scenes (the analytic floors of `shadelab_testkit::reference`, cooked with
//! the cooker library), lavapipe, 320 × 180.

use std::path::{Path, PathBuf};

use shadelab_format::{self as format, features, LightKind};
use shadelab_runtime::cli::CameraChoice;
use shadelab_runtime::headless::{Headless, HeadlessOptions, RenderReport};
use shadelab_runtime::info::{self, InfoOptions};
use shadelab_runtime::{PackFile, Technique};
use shadelab_testkit::reference::{CUTOUT_FILE, NORMAL_MAP_FILE};
use shadelab_testkit::{write_failure_images, FlatScene};

const W: u32 = 320;
const H: u32 = 180;

/// Cooks the scene with the cooker library (its normal map written beside the document).
fn cook(dir: &Path, name: &str, scene: &FlatScene) -> format::Pack {
    let dae = dir.join(format!("{name}.dae"));
    std::fs::write(&dae, scene.to_dae()).unwrap();
    if let Some(img) = scene.normal_map_image() {
        img.save_png(&dir.join(NORMAL_MAP_FILE)).unwrap();
    }
    if let Some(img) = scene.cutout_image() {
        img.save_png(&dir.join(CUTOUT_FILE)).unwrap();
    }
    shadelab_cooker::build::cook_file(&dae, &shadelab_cooker::settings::Settings::default())
        .unwrap_or_else(|e| panic!("{}: {e}", dae.display()))
}

fn write(dir: &Path, name: &str, pack: &format::Pack) -> PathBuf {
    let path = dir.join(format!("{name}.pack"));
    std::fs::write(&path, format::to_bytes(pack).unwrap()).unwrap();
    path
}

/// The floor with a second, half-transparent floor 0.5 m above it (a copy of the floor's
/// instance with a glass material).
fn with_glass(mut p: format::Pack) -> format::Pack {
    let mut glass = p.materials[0].clone();
    glass.name = "glass".into();
    glass.opacity = 0.5;
    glass.features = glass.slot_features();
    p.materials.push(glass);
    let mut inst = p.mesh_instances[0].clone();
    let mut node = p.nodes[inst.node as usize].clone();
    node.name = "glass".into();
    node.parent = format::NONE;
    node.ops
        .insert(0, format::TransformOp::Translate([0.0, 0.5, 0.0]));
    p.nodes.push(node);
    inst.node = p.nodes.len() as u32 - 1;
    inst.materials = vec![p.materials.len() as u32 - 1];
    inst.world_aabb.min[1] += 0.5;
    inst.world_aabb.max[1] += 0.5;
    p.world_aabb = p.world_aabb.union(&inst.world_aabb);
    p.mesh_instances.push(inst);
    p.features |= features::TRANSPARENCY;
    p
}

/// Sets the glass's opacity: 1 removes the transparency feature, below 1 adds it back.
fn glass_opacity(mut p: format::Pack, opacity: f32) -> format::Pack {
    let glass = p.materials.iter_mut().find(|m| m.name == "glass").unwrap();
    glass.opacity = opacity;
    glass.features = glass.slot_features();
    if opacity < 1.0 {
        p.features |= features::TRANSPARENCY;
    } else {
        p.features &= !features::TRANSPARENCY;
    }
    p
}

fn options(technique: Technique) -> HeadlessOptions {
    HeadlessOptions {
        technique,
        camera: CameraChoice::Frame,
        width: W,
        height: H,
        ..HeadlessOptions::default()
    }
}

fn render(session: &Headless, pack: &Path, technique: Technique) -> RenderReport {
    session
        .render(pack, &options(technique))
        .unwrap_or_else(|e| panic!("{}: {technique}: {e}", pack.display()))
}

/// `player info` of the pack for a 320 × 180 framing view.
fn info_of(pack: &Path) -> serde_json::Value {
    info_at(pack, CameraChoice::Frame)
}

/// `player info` of the pack for a 320 × 180 view from `camera`.
fn info_at(pack: &Path, camera: CameraChoice) -> serde_json::Value {
    let file = PackFile::open(pack).unwrap();
    info::info(
        pack,
        file.pack(),
        &InfoOptions {
            width: W,
            height: H,
            camera,
            ..InfoOptions::default()
        },
    )
    .unwrap()
}

/// A render from the scene's camera (the reference's view).
fn render_camera(session: &Headless, pack: &Path, technique: Technique) -> RenderReport {
    session
        .render(
            pack,
            &HeadlessOptions {
                camera: CameraChoice::Default,
                ..options(technique)
            },
        )
        .unwrap_or_else(|e| panic!("{}: {technique}: {e}", pack.display()))
}

fn strings(v: &serde_json::Value) -> Vec<String> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect()
}

fn any_define(variants: &[String], define: &str) -> bool {
    variants.iter().any(|k| {
        k.split_once('[')
            .is_some_and(|(_, d)| d.trim_end_matches(']').split(',').any(|x| x == define))
    })
}

/// The images are identical, byte for byte; otherwise the three images are written.
fn assert_same_image(name: &str, actual: &RenderReport, expected: &RenderReport) {
    if actual.image.rgba != expected.image.rgba {
        let at = write_failure_images(name, &actual.image, &expected.image);
        panic!("{name}: the images differ (tolerance: none); {at}");
    }
}

#[test]
fn player_info_lists_exactly_the_passes_and_variants_each_technique_records_and_compiles() {
    let dir = tempfile::tempdir().unwrap();
    let mapped = write(
        dir.path(),
        "mapped_glass",
        &with_glass(cook(
            dir.path(),
            "mapped",
            &FlatScene::analytic_normal_mapped(),
        )),
    );
    let spot = write(
        dir.path(),
        "spot",
        &cook(dir.path(), "spot", &FlatScene::analytic_spot_directional()),
    );
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    for pack in [&mapped, &spot] {
        let info = info_of(pack);
        let techniques = info["techniques"].as_object().unwrap();
        assert_eq!(techniques.len(), Technique::ALL.len(), "{info}");
        for t in Technique::ALL {
            let planned = &info["techniques"][t.name()];
            let r = render(&session, pack, t);
            let variants = strings(&planned["variants"]);
            assert_eq!(
                r.shader_variants,
                variants,
                "{}: {t}: compiled (left) and listed by player info (right)",
                pack.display()
            );
            assert_eq!(
                r.passes_recorded,
                strings(&planned["passes"]),
                "{}: {t}",
                pack.display()
            );
            // The profiler timed the passes the plan recorded (lavapipe has timestamps).
            if !r.passes.is_empty() {
                let timed: Vec<&str> = r.passes.iter().map(|p| p.name).collect();
                assert_eq!(timed, r.passes_recorded, "{}: {t}", pack.display());
            }
        }
        let names = strings(&info["features"]);
        if pack == &mapped {
            for f in ["normal_map", "transparency", "point_lights"] {
                assert!(names.contains(&f.to_string()), "{names:?}");
            }
            assert!(!names.contains(&"spot_lights".to_string()), "{names:?}");
            let fwd = strings(&info["techniques"]["forward"]["variants"]);
            assert!(any_define(&fwd, "NORMAL_MAP"), "{fwd:?}");
            assert!(any_define(&fwd, "ALPHA_BLEND"), "{fwd:?}");
            let ds = &info["techniques"]["deferred-shading"];
            assert!(strings(&ds["passes"]).contains(&"transparent".to_string()));
            // The floor's mesh has UVs and tangents for its normal map.
            assert_eq!(info["meshes"][0]["bytes_per_vertex"], 48, "{info}");
            // Each material's record in the pack.
            let m = &info["materials"];
            assert_eq!(strings(&m[0]["features"]), ["normal_map"], "{m}");
            assert_eq!(
                strings(&m[1]["features"]),
                ["normal_map", "transparency"],
                "{m}"
            );
        } else {
            for f in ["spot_lights", "directional_lights"] {
                assert!(names.contains(&f.to_string()), "{names:?}");
            }
            let ds = strings(&info["techniques"]["deferred-shading"]["variants"]);
            assert!(any_define(&ds, "SPOT_LIGHTS"), "{ds:?}");
            assert!(!any_define(&ds, "POINT_LIGHTS"), "{ds:?}");
            let skipped = &info["techniques"]["deferred-shading"]["skipped"];
            assert_eq!(skipped[0]["pass"], "transparent", "{skipped}");
        }
    }
}

#[test]
fn a_scene_without_normal_maps_or_spot_lights_cooks_and_compiles_neither() {
    let dir = tempfile::tempdir().unwrap();
    let scene = FlatScene::analytic();
    assert!(scene.normal_map.is_none());
    assert!(scene.lights.iter().all(|l| l.kind != LightKind::Spot));
    let cooked = cook(dir.path(), "plain", &scene);
    // No tangents without a normal map, no UVs without a texture.
    for m in &cooked.meshes {
        assert!(m.tangents.is_none(), "{}: tangents cooked", m.name);
        assert!(m.uvs.is_none(), "{}: UVs cooked", m.name);
    }
    assert_eq!(cooked.features & features::NORMAL_MAP, 0);
    for m in &cooked.materials {
        assert_eq!(m.features, m.slot_features(), "{}", m.name);
        assert_eq!(m.features & format::material_features::NORMAL_MAP, 0);
    }
    let mapped = cook(dir.path(), "mapped", &FlatScene::analytic_normal_mapped());
    assert_eq!(
        mapped.materials[0].features,
        format::material_features::NORMAL_MAP
    );
    assert_eq!(cooked.features & features::SPOT_LIGHT, 0);
    let pack = write(dir.path(), "plain", &cooked);
    assert_eq!(info_of(&pack)["meshes"][0]["bytes_per_vertex"], 24);
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    for t in Technique::ALL {
        let r = render(&session, &pack, t);
        assert!(!r.shader_variants.is_empty(), "{t}");
        for define in ["NORMAL_MAP", "HAS_UV"] {
            assert!(
                !any_define(&r.shader_variants, define),
                "{t}: a {define} variant was compiled: {:?}",
                r.shader_variants
            );
        }
        // Tiled deferred's one light program handles every kind; every other spot-light
        // code (forward variants, light volumes, clustered forward) is left out.
        if t != Technique::TiledDeferred {
            assert!(
                !any_define(&r.shader_variants, "SPOT_LIGHTS"),
                "{t}: spot-light code was compiled: {:?}",
                r.shader_variants
            );
        }
    }
}

#[test]
fn removing_a_feature_drops_its_variants_and_passes_and_adding_it_back_restores_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");

    // Transparency.
    let with = with_glass(cook(dir.path(), "floor", &FlatScene::analytic()));
    let without = glass_opacity(with.clone(), 1.0);
    let back = glass_opacity(without.clone(), 0.5);
    assert_eq!(
        format::to_bytes(&back).unwrap(),
        format::to_bytes(&with).unwrap()
    );
    let packs = [
        write(dir.path(), "glass", &with),
        write(dir.path(), "no_glass", &without),
        write(dir.path(), "glass_back", &back),
    ];
    for t in [Technique::Forward, Technique::DeferredShading] {
        let [a, b, c] = packs.each_ref().map(|p| render(&session, p, t));
        assert!(any_define(&a.shader_variants, "ALPHA_BLEND"), "{t}");
        assert!(!any_define(&b.shader_variants, "ALPHA_BLEND"), "{t}");
        assert!(
            b.shader_variants.len() < a.shader_variants.len(),
            "{t}: {:?} vs {:?}",
            b.shader_variants,
            a.shader_variants
        );
        if t == Technique::DeferredShading {
            assert!(a.passes_recorded.contains(&"transparent"));
            assert!(!b.passes_recorded.contains(&"transparent"));
            assert!(b.skipped.iter().any(|s| s.pass == "transparent"));
        }
        assert_ne!(a.image.rgba, b.image.rgba, "{t}: the glass shows");
        assert_eq!(c.shader_variants, a.shader_variants, "{t}");
        assert_eq!(c.passes_recorded, a.passes_recorded, "{t}");
        assert_same_image(&format!("features_glass_back_{t}"), &c, &a);
    }

    // The spot light (the scene keeps its directional light).
    let with = cook(dir.path(), "spot", &FlatScene::analytic_spot_directional());
    let spot = with
        .lights
        .iter()
        .position(|l| l.kind == LightKind::Spot)
        .unwrap();
    let mut without = with.clone();
    let light = without.lights.remove(spot);
    without.features &= !features::SPOT_LIGHT;
    let mut back = without.clone();
    back.lights.insert(spot, light);
    back.features |= features::SPOT_LIGHT;
    assert_eq!(
        format::to_bytes(&back).unwrap(),
        format::to_bytes(&with).unwrap()
    );
    let packs = [
        write(dir.path(), "spot", &with),
        write(dir.path(), "no_spot", &without),
        write(dir.path(), "spot_back", &back),
    ];
    for t in [Technique::DeferredShading, Technique::ClusteredForward] {
        let [a, b, c] = packs.each_ref().map(|p| render(&session, p, t));
        assert!(any_define(&a.shader_variants, "SPOT_LIGHTS"), "{t}");
        assert!(!any_define(&b.shader_variants, "SPOT_LIGHTS"), "{t}");
        if t == Technique::ClusteredForward {
            // Without point or spot lights no light is assigned to clusters.
            assert!(a.passes_recorded.contains(&"cluster assign"));
            assert!(!b.passes_recorded.contains(&"cluster assign"));
            assert!(b.shader_variants.len() < a.shader_variants.len());
        }
        assert_ne!(a.image.rgba, b.image.rgba, "{t}: the spot light shows");
        assert_eq!(c.shader_variants, a.shader_variants, "{t}");
        assert_eq!(c.passes_recorded, a.passes_recorded, "{t}");
        assert_same_image(&format!("features_spot_back_{t}"), &c, &a);
    }
}

#[test]
fn a_view_without_lights_skips_the_light_passes_and_matches_forward_shading() {
    // Ambient light only, no headlight: c = c_amb·m_d everywhere.
    let dir = tempfile::tempdir().unwrap();
    let mut scene = FlatScene::analytic();
    scene.lights = vec![shadelab_testkit::RefLight::ambient([0.2, 0.25, 0.3])];
    scene.headlight = false;
    let pack = write(dir.path(), "ambient", &cook(dir.path(), "ambient", &scene));
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    let render = |t: Technique| {
        session
            .render(
                &pack,
                &HeadlessOptions {
                    headlight: false,
                    ..options(t)
                },
            )
            .unwrap_or_else(|e| panic!("{t}: {e}"))
    };
    let forward = render(Technique::Forward);
    assert!(!forward.headlight);
    assert!(
        forward.image.rgba.iter().any(|&v| v > 0),
        "the ambient shows"
    );
    for (t, skipped) in [
        (Technique::DeferredShading, "lights"),
        (Technique::DeferredLighting, "lights"),
        (Technique::InferredLighting, "lights"),
        (Technique::ClusteredForward, "cluster assign"),
    ] {
        let r = render(t);
        assert!(
            r.skipped.iter().any(|s| s.pass == skipped),
            "{t}: {:?}",
            r.skipped
        );
        assert!(!r.passes_recorded.contains(&skipped), "{t}");
        assert!(
            !r.shader_variants
                .iter()
                .any(|k| k.starts_with("light_volume") || k.starts_with("cluster_assign")),
            "{t}: {:?}",
            r.shader_variants
        );
        // Forward shading's bounds for the exact techniques (mean ≤ 1, p99 ≤ 2 steps); the
        // same for inferred lighting here, whose light buffers hold nothing to upsample.
        shadelab_testkit::assert_close(
            &format!("features_no_lights_{t}"),
            &r.image,
            &forward.image,
            1.0,
            2,
        );
    }
}

/// Bounds against the float64 reference, as tests/render_techniques.rs holds them.
fn reference_bounds(t: Technique) -> (f64, u8) {
    if t.is_exact() {
        (1.0, 2)
    } else {
        (0.5, 3)
    }
}

#[test]
fn vertex_colours_render_as_the_reference_says_and_only_where_a_scene_has_them() {
    let dir = tempfile::tempdir().unwrap();
    let scene = FlatScene::analytic_vertex_colored();
    let cooked = cook(dir.path(), "colored", &scene);
    let mesh = &cooked.meshes[0];
    let colors = mesh.colors.as_ref().expect("a colour stream");
    assert_eq!(colors.len, mesh.vertex_count * 16);
    // No texture: no UVs, however many attributes the vertices have.
    assert!(mesh.uvs.is_none() && mesh.tangents.is_none());
    assert_eq!(
        cooked.materials[0].features,
        format::material_features::VERTEX_COLOR
    );
    assert_ne!(cooked.features & features::VERTEX_COLOR, 0);
    let pack = write(dir.path(), "colored", &cooked);
    let info = info_at(&pack, CameraChoice::Default);
    assert!(strings(&info["features"]).contains(&"vertex_colors".to_string()));
    assert_eq!(strings(&info["materials"][0]["features"]), ["vertex_color"]);
    assert_eq!(info["meshes"][0]["bytes_per_vertex"], 40, "{info}");
    let expected = scene.render(W, H);
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    for t in Technique::ALL {
        let planned = strings(&info["techniques"][t.name()]["variants"]);
        assert!(any_define(&planned, "VERTEX_COLOR"), "{t}: {planned:?}");
        let r = render_camera(&session, &pack, t);
        assert_eq!(r.shader_variants, planned, "{t}");
        let (mean, p99) = reference_bounds(t);
        shadelab_testkit::assert_close(
            &format!("features_vertex_colors_{t}"),
            &r.image,
            &expected,
            mean,
            p99,
        );
    }

    // Without: no stream, no variant, and the plain floor's image; adding the stream and the
    // bit back gives the same pack and the same image.
    let plain = cook(dir.path(), "plain", &FlatScene::analytic());
    assert!(plain.meshes.iter().all(|m| m.colors.is_none()));
    assert_eq!(plain.features & features::VERTEX_COLOR, 0);
    let mut without = cooked.clone();
    without.meshes[0].colors = None;
    without.materials[0].features &= !format::material_features::VERTEX_COLOR;
    without.features &= !features::VERTEX_COLOR;
    let mut back = without.clone();
    back.meshes[0].colors = cooked.meshes[0].colors.clone();
    back.materials[0].features |= format::material_features::VERTEX_COLOR;
    back.features |= features::VERTEX_COLOR;
    assert_eq!(
        format::to_bytes(&back).unwrap(),
        format::to_bytes(&cooked).unwrap()
    );
    let packs = [
        pack.clone(),
        write(dir.path(), "no_colors", &without),
        write(dir.path(), "colors_back", &back),
    ];
    assert_eq!(info_of(&packs[1])["meshes"][0]["bytes_per_vertex"], 24);
    for t in [Technique::Forward, Technique::DeferredLighting] {
        let [a, b, c] = packs.each_ref().map(|p| render(&session, p, t));
        assert!(!any_define(&b.shader_variants, "VERTEX_COLOR"), "{t}");
        assert_ne!(a.image.rgba, b.image.rgba, "{t}: the colours show");
        assert_eq!(c.shader_variants, a.shader_variants, "{t}");
        assert_same_image(&format!("features_colors_back_{t}"), &c, &a);
    }
}

/// Pixels next to the edge of a hole (a 3 × 3 neighbourhood in the reference holding both
/// black and lit pixels) take the reference's value in `actual`: where the edge falls inside
/// a pixel depends on the rasteriser's and the sampler's rounding, not on the rule.
fn masked_edges(
    actual: &shadelab_runtime::image::Image,
    expected: &shadelab_runtime::image::Image,
) -> (shadelab_runtime::image::Image, usize) {
    let (w, h) = (expected.width as i64, expected.height as i64);
    let black = |x: i64, y: i64| {
        let i = ((y.clamp(0, h - 1) * w + x.clamp(0, w - 1)) * 4) as usize;
        expected.rgba[i..i + 3] == [0, 0, 0]
    };
    let mut out = actual.clone();
    let mut masked = 0;
    for y in 0..h {
        for x in 0..w {
            let mut kinds = [false; 2];
            for (dx, dy) in (-1..=1).flat_map(|dx| (-1..=1).map(move |dy| (dx, dy))) {
                kinds[usize::from(black(x + dx, y + dy))] = true;
            }
            if kinds[0] && kinds[1] {
                let i = ((y * w + x) * 4) as usize;
                out.rgba[i..i + 4].copy_from_slice(&expected.rgba[i..i + 4]);
                masked += 1;
            }
        }
    }
    (out, masked)
}

#[test]
fn a_cutout_texture_is_alpha_tested_with_holes_in_every_technique() {
    let dir = tempfile::tempdir().unwrap();
    let scene = FlatScene::analytic_cutout();
    let cooked = cook(dir.path(), "cutout", &scene);
    let m = &cooked.materials[0];
    assert_eq!(m.opacity, 1.0, "opaque: drawn in the opaque passes");
    assert_eq!(
        m.features,
        format::material_features::DIFFUSE_TEXTURE | format::material_features::ALPHA_TEST
    );
    assert_ne!(cooked.features & features::ALPHA_TEST, 0);
    assert_eq!(cooked.features & features::TRANSPARENCY, 0);
    let pack = write(dir.path(), "cutout", &cooked);
    let info = info_at(&pack, CameraChoice::Default);
    assert!(strings(&info["features"]).contains(&"alpha_test".to_string()));
    assert_eq!(
        strings(&info["materials"][0]["features"]),
        ["diffuse_map", "alpha_test"]
    );
    let expected = scene.render(W, H);
    let holes = expected
        .rgba
        .chunks_exact(4)
        .filter(|p| p[..3] == [0, 0, 0])
        .count();
    assert!(
        holes > (W * H / 4) as usize,
        "the reference has holes: {holes}"
    );
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    for t in Technique::ALL {
        let planned = &info["techniques"][t.name()];
        let variants = strings(&planned["variants"]);
        assert!(any_define(&variants, "ALPHA_TEST"), "{t}: {variants:?}");
        assert!(!any_define(&variants, "ALPHA_BLEND"), "{t}: {variants:?}");
        // Drawn in the opaque passes: nothing transparent to record.
        assert!(
            !strings(&planned["passes"]).contains(&"transparent".to_string()),
            "{t}"
        );
        let r = render_camera(&session, &pack, t);
        assert_eq!(r.shader_variants, variants, "{t}");
        let (masked, edges) = masked_edges(&r.image, &expected);
        assert!(edges < (W * H / 10) as usize, "{t}: {edges} edge pixels");
        let (mean, p99) = reference_bounds(t);
        shadelab_testkit::assert_close(
            &format!("features_cutout_{t}"),
            &masked,
            &expected,
            mean,
            p99,
        );
    }
    // Clustered forward's depth pre-pass discards the holes too.
    let r = session
        .render(
            &pack,
            &HeadlessOptions {
                settings: shadelab_runtime::renderer::GBufferSettings {
                    grid: shadelab_runtime::renderer::settings::GridSettings {
                        depth_prepass: true,
                        ..Default::default()
                    },
                    ..Default::default()
                },
                camera: CameraChoice::Default,
                ..options(Technique::ClusteredForward)
            },
        )
        .unwrap();
    assert!(
        r.shader_variants
            .iter()
            .any(|k| k == "forward.wgsl[ALPHA_TEST,HAS_UV]"),
        "{:?}",
        r.shader_variants
    );
    let (masked, _) = masked_edges(&r.image, &expected);
    shadelab_testkit::assert_close("features_cutout_prepass", &masked, &expected, 1.0, 2);

    // Without the alpha test the floor is whole; with it back, the same pack and image.
    let mut without = cooked.clone();
    without.materials[0].features &= !format::material_features::ALPHA_TEST;
    without.features &= !features::ALPHA_TEST;
    let mut back = without.clone();
    back.materials[0].features |= format::material_features::ALPHA_TEST;
    back.features |= features::ALPHA_TEST;
    assert_eq!(
        format::to_bytes(&back).unwrap(),
        format::to_bytes(&cooked).unwrap()
    );
    let packs = [
        pack.clone(),
        write(dir.path(), "no_cutout", &without),
        write(dir.path(), "cutout_back", &back),
    ];
    for t in [Technique::Forward, Technique::DeferredShading] {
        let [a, b, c] = packs.each_ref().map(|p| render_camera(&session, p, t));
        assert!(!any_define(&b.shader_variants, "ALPHA_TEST"), "{t}");
        let black = |r: &RenderReport| {
            r.image
                .rgba
                .chunks_exact(4)
                .filter(|p| p[..3] == [0, 0, 0])
                .count()
        };
        assert!(black(&b) < holes / 10, "{t}: no holes without the test");
        assert_eq!(c.shader_variants, a.shader_variants, "{t}");
        assert_same_image(&format!("features_cutout_back_{t}"), &c, &a);
    }
}
