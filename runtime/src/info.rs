//! `player info`: what a scene calls for, and what each technique would record and compile to
//! draw it, without a GPU.
//!
//! The frame is built on the CPU by the code [`GpuScene::prepare`](crate::renderer::GpuScene)
//! runs ([`build_frame`]) for a view that sees the whole scene (the framing view unless
//! `--camera` says otherwise; the headlight included when the scene has no light of its own),
//! and each technique's passes and shader variants come from [`plan::plan`], the function the
//! renderers call. The variants are those of `player render` (its `Rgba8Unorm` output; a
//! window's resolve pass differs by its swap-chain format). Settings are as given, before the
//! fallbacks an adapter may need.

use std::path::Path;

use shadelab_format::{features, ArchivedPack};

use crate::cli::{CameraChoice, NoSuchCamera};
use crate::headless::OUTPUT_FORMAT;
use crate::renderer::gpu_scene::{build_frame, light_variant, FrameFeatures};
use crate::renderer::{plan, GBufferSettings, Technique};
use crate::scene::Scene;

/// The feature names of `player info` and docs/FEATURES.md, per bit of
/// [`shadelab_format::features`], in bit order.
pub const FEATURE_NAMES: [(u32, &str); 14] = [
    (features::DIFFUSE_TEXTURE, "diffuse_map"),
    (features::SPECULAR_TEXTURE, "specular_map"),
    (features::EMISSION_TEXTURE, "emission_map"),
    (features::NORMAL_MAP, "normal_map"),
    (features::SPECULAR, "specular"),
    (features::EMISSION, "emission"),
    (features::TRANSPARENCY, "transparency"),
    (features::AMBIENT_LIGHT, "ambient_light"),
    (features::DIRECTIONAL_LIGHT, "directional_lights"),
    (features::POINT_LIGHT, "point_lights"),
    (features::SPOT_LIGHT, "spot_lights"),
    (features::ANIMATION, "animation"),
    (features::VERTEX_COLOR, "vertex_colors"),
    (features::ALPHA_TEST, "alpha_test"),
];

/// The names of the bits set in `bits`.
pub fn feature_names(bits: u32) -> Vec<&'static str> {
    FEATURE_NAMES
        .iter()
        .filter(|(b, _)| bits & b != 0)
        .map(|(_, n)| *n)
        .collect()
}

/// The names of the [`shadelab_format::material_features`] bits set in `bits` (a material's
/// record in the pack).
pub fn material_feature_names(bits: u32) -> Vec<&'static str> {
    shadelab_format::material_features::NAMES
        .iter()
        .enumerate()
        .filter(|(i, _)| bits & (1 << i) != 0)
        .map(|(_, n)| *n)
        .collect()
}

/// What `player info` plans for.
#[derive(Debug, Clone, PartialEq)]
pub struct InfoOptions {
    pub camera: CameraChoice,
    pub width: u32,
    pub height: u32,
    pub settings: GBufferSettings,
    pub headlight: bool,
    pub all_features: bool,
}

impl Default for InfoOptions {
    fn default() -> Self {
        InfoOptions {
            camera: CameraChoice::Frame,
            width: 1280,
            height: 720,
            settings: GBufferSettings::default(),
            headlight: true,
            all_features: false,
        }
    }
}

/// One vertex stream of a mesh: (attribute, format, bytes per vertex).
fn layout(mesh: &shadelab_format::ArchivedMesh) -> Vec<(&'static str, &'static str, u32)> {
    let mut v = vec![("position", "float32x3", 12), ("normal", "float32x3", 12)];
    if mesh.uvs.is_some() {
        v.push(("uv", "float32x2", 8));
    }
    if mesh.tangents.is_some() {
        v.push(("tangent", "float32x4", 16));
    }
    if mesh.colors.is_some() {
        v.push(("color", "float32x4", 16));
    }
    v
}

/// `player info` of the pack at `path` as one JSON object: `scene`, `pack`, `features` (names
/// of [`FEATURE_NAMES`]), `headlight`, `view`, `materials` (`name`, `features`), `meshes` (`name`, `vertices`, `triangles`,
/// `layout` of `attribute`, `format`, `bytes`, and `bytes_per_vertex`), `vertex_bytes`, and
/// `techniques`: for each technique of [`Technique::ALL`], `passes`, `skipped` (`pass`, `why`)
/// and `variants` (`file[DEFINE,…]`).
pub fn info(
    path: &Path,
    pack: &ArchivedPack,
    options: &InfoOptions,
) -> Result<serde_json::Value, NoSuchCamera> {
    let mut scene = Scene::from_pack(pack);
    scene.headlight = options.headlight;
    scene.update(0.0);
    let (w, h) = (options.width.max(1), options.height.max(1));
    let view = options.camera.view(path, &scene, w as f32 / h as f32)?;
    let camera = match options.camera.index(path, &scene)? {
        Some(i) => serde_json::json!({ "index": i, "name": scene.cameras[i].name }),
        None => serde_json::json!("frame"),
    };
    let drawable = |i: usize| {
        scene
            .meshes
            .get(i)
            .is_some_and(|m| m.vertex_count > 0 && m.index_count > 0)
    };
    let (frame, _, _) = build_frame(
        &scene,
        &view,
        w,
        h,
        0.0,
        FrameFeatures {
            light_variant: light_variant(&scene),
            all_features: options.all_features,
        },
        &drawable,
    );
    let mut techniques = serde_json::Map::new();
    for t in Technique::ALL {
        let p = plan::plan(t, &options.settings, &frame, OUTPUT_FORMAT);
        techniques.insert(
            t.name().to_string(),
            serde_json::json!({
                "passes": p.pass_names(),
                "skipped": p.skipped.iter().map(|k| serde_json::json!({
                    "pass": k.pass,
                    "why": k.why,
                })).collect::<Vec<_>>(),
                "variants": p.shader_keys(&frame).iter().map(|k| k.to_string()).collect::<Vec<_>>(),
            }),
        );
    }
    let mut vertex_bytes = 0u64;
    let meshes: Vec<serde_json::Value> = pack
        .meshes
        .iter()
        .map(|m| {
            let l = layout(m);
            let per: u32 = l.iter().map(|a| a.2).sum();
            let n = m.vertex_count.to_native();
            vertex_bytes += per as u64 * n as u64;
            serde_json::json!({
                "name": m.name.as_str(),
                "vertices": n,
                "triangles": m.index_count.to_native() / 3,
                "layout": l.iter().map(|(a, f, b)| serde_json::json!({
                    "attribute": a, "format": f, "bytes": b,
                })).collect::<Vec<_>>(),
                "bytes_per_vertex": per,
            })
        })
        .collect();
    Ok(serde_json::json!({
        "scene": crate::cook::scene_name(path),
        "pack": path.display().to_string(),
        "features": feature_names(pack.features.to_native()),
        "headlight": scene.has_headlight(),
        "all_features": options.all_features,
        "view": {
            "camera": camera,
            "width": w,
            "height": h,
            "instances_visible": frame.counters.instances_visible,
            "instances_total": frame.counters.instances_total,
            "lights_in_view": frame.counters.lights_in_view,
            "lights_total": frame.counters.lights_total,
        },
        "materials": pack.materials.iter().map(|m| serde_json::json!({
            "name": m.name.as_str(),
            "features": material_feature_names(m.features.to_native()),
        })).collect::<Vec<_>>(),
        "meshes": meshes,
        "vertex_bytes": vertex_bytes,
        "techniques": techniques,
    }))
}

/// The text `player info` prints for one object of [`info`].
pub fn text(v: &serde_json::Value) -> String {
    let strs = |v: &serde_json::Value| -> Vec<String> {
        v.as_array()
            .map(|a| {
                a.iter()
                    .map(|s| {
                        s.as_str()
                            .map(str::to_string)
                            .unwrap_or_else(|| s.to_string())
                    })
                    .collect()
            })
            .unwrap_or_default()
    };
    let features = strs(&v["features"]);
    let mut s = format!(
        "scene: {} ({})\n",
        v["scene"].as_str().unwrap_or(""),
        v["pack"].as_str().unwrap_or("")
    );
    s += &format!(
        "features: {}\n",
        if features.is_empty() {
            "none".to_string()
        } else {
            features.join(", ")
        }
    );
    if v["headlight"].as_bool() == Some(true) {
        s += &format!("lighting: {}\n", crate::headless::HEADLIGHT_NOTE);
    }
    if v["all_features"].as_bool() == Some(true) {
        s += "all features forced on (--all-features)\n";
    }
    let view = &v["view"];
    s += &format!(
        "view: {}, {}x{}: {} of {} instances, {} of {} lights\n",
        match view["camera"].as_str() {
            Some(f) => f.to_string(),
            None => format!(
                "camera {} {}",
                view["camera"]["index"], view["camera"]["name"]
            ),
        },
        view["width"],
        view["height"],
        view["instances_visible"],
        view["instances_total"],
        view["lights_in_view"],
        view["lights_total"],
    );
    s += "materials:\n";
    for m in v["materials"].as_array().into_iter().flatten() {
        let f = strs(&m["features"]);
        s += &format!(
            "  {:<24} {}\n",
            m["name"].as_str().unwrap_or(""),
            if f.is_empty() {
                "colours only".to_string()
            } else {
                f.join(", ")
            }
        );
    }
    s += "meshes:\n";
    for m in v["meshes"].as_array().into_iter().flatten() {
        let layout: Vec<String> = m["layout"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|a| {
                format!(
                    "{} {}",
                    a["attribute"].as_str().unwrap_or(""),
                    a["format"].as_str().unwrap_or("")
                )
            })
            .collect();
        s += &format!(
            "  {:<24} {:>8} vertices {:>8} triangles  {} B/vertex: {}\n",
            m["name"].as_str().unwrap_or(""),
            m["vertices"],
            m["triangles"],
            m["bytes_per_vertex"],
            layout.join(", ")
        );
    }
    s += &format!(
        "vertex data: {}\n",
        shadelab_format::size(v["vertex_bytes"].as_u64().unwrap_or(0))
    );
    for t in Technique::ALL {
        let tv = &v["techniques"][t.name()];
        let variants = strs(&tv["variants"]);
        s += &format!(
            "{}:\n  passes: {}\n",
            t.name(),
            strs(&tv["passes"]).join(", ")
        );
        for k in tv["skipped"].as_array().into_iter().flatten() {
            s += &format!(
                "  skipped: {} ({})\n",
                k["pass"].as_str().unwrap_or(""),
                k["why"].as_str().unwrap_or("")
            );
        }
        s += &format!(
            "  {}:\n",
            shadelab_format::count(variants.len() as u64, "shader variant", "shader variants")
        );
        for k in variants {
            s += &format!("    {k}\n");
        }
    }
    s
}
