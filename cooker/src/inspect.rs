//! `cooker inspect`: what a pack holds, as a human summary or one JSON object.
//!
//! The pack is read with [`format::read_aligned`], its archive hash checked
//! ([`format::verify_hash`], so damaged bulk data is caught too, not only a broken structure)
//! and validated ([`format::access`]). The JSON object ([`summary`]) has these keys:
//!
//! | key | value |
//! |---|---|
//! | `format_version`, `cooker_version`, `source_name` | from the header and the pack |
//! | `cache_key` | the cache key the pack was cooked under (its file name's 16 digits are its start), 64 hex digits |
//! | `file_bytes` | size of the pack file |
//! | `meshes` | `[{name, vertices, triangles, submeshes, index_format, streams, aabb: {min, max}}]` |
//! | `vertices_total`, `triangles_total` | over all meshes (stored, after consolidation) |
//! | `materials` | count |
//! | `material_list` | `[{name, model}]`: each material by its COLLADA id (`default`: the cooker's fallback), model `constant`, `lambert`, `phong` or `blinn` |
//! | `textures` | `[{name, uri, width, height, format, mips, placeholder, bytes}]` |
//! | `lights` | `{point, spot, directional, ambient}`: instantiated lights per kind |
//! | `light_list` | `[{name, kind}]`: each instantiated light by its COLLADA id |
//! | `cameras`, `nodes`, `mesh_instances`, `animation_channels` | counts |
//! | `camera_list` | `[{name, projection}]`: each instantiated camera by its COLLADA id, `perspective` or `orthographic` |
//! | `world_aabb` | `{min, max}`, metres, Y up (null coordinates when empty) |
//! | `features` | names of the feature bits ([`format::features::NAMES`]) |
//! | `bytes` | `{vertex, index, texture}`: bulk data the GPU receives |
//! | `warnings` | the cooker's warnings |
//! | `warning_kinds` | `{kind: count}`: the warnings counted by kind ([`crate::warnings`]) |
//! | `nothing_to_draw` | true when the pack has no mesh instance |

use crate::warnings::Tally;
use serde_json::{json, Value};
use shadelab_format::{self as format, ArchivedLightKind, ArchivedPack, ArchivedTextureFormat};
use std::path::{Path, PathBuf};

/// Why a pack cannot be inspected.
#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    // The cause is part of the message (not a `source`), so that error chains print it once.
    #[error("{}: cannot read: {error}", path.display())]
    Read {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{}: {error}", path.display())]
    Pack {
        path: PathBuf,
        error: format::PackError,
    },
}

/// The file name of a texture format in reports.
pub fn format_name(f: &ArchivedTextureFormat) -> &'static str {
    match f {
        ArchivedTextureFormat::Bc7Srgb => "bc7_srgb",
        ArchivedTextureFormat::Bc5Unorm => "bc5_unorm",
        ArchivedTextureFormat::Rgba8Srgb => "rgba8_srgb",
        ArchivedTextureFormat::Rgba8Unorm => "rgba8_unorm",
    }
}

fn aabb_json(b: format::Aabb) -> Value {
    json!({ "min": b.min, "max": b.max })
}

/// Reads, verifies and summarises a pack file.
pub fn inspect(path: &Path) -> Result<Value, InspectError> {
    let bytes = format::read_aligned(path).map_err(|error| InspectError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    let pack_err = |error| InspectError::Pack {
        path: path.to_path_buf(),
        error,
    };
    format::verify_hash(&bytes).map_err(pack_err)?;
    let pack = format::access(&bytes).map_err(pack_err)?;
    let header = format::Header::read(&bytes).map_err(pack_err)?;
    Ok(summary(pack, header.version, bytes.len() as u64))
}

/// The JSON summary of a validated pack (keys in the module doc).
pub fn summary(pack: &ArchivedPack, format_version: u32, file_bytes: u64) -> Value {
    let mut vertex_bytes = 0u64;
    let mut index_bytes = 0u64;
    let meshes: Vec<Value> = pack
        .meshes
        .iter()
        .map(|m| {
            let mut streams = vec!["positions", "normals"];
            vertex_bytes += (m.positions.len.to_native() + m.normals.len.to_native()) as u64;
            if let Some(t) = m.tangents.as_ref() {
                streams.push("tangents");
                vertex_bytes += t.len.to_native() as u64;
            }
            if let Some(u) = m.uvs.as_ref() {
                streams.push("uvs");
                vertex_bytes += u.len.to_native() as u64;
            }
            if let Some(c) = m.colors.as_ref() {
                streams.push("colors");
                vertex_bytes += c.len.to_native() as u64;
            }
            index_bytes += m.indices.len.to_native() as u64;
            json!({
                "name": m.name.as_str(),
                "vertices": m.vertex_count.to_native(),
                "triangles": m.index_count.to_native() / 3,
                "submeshes": m.submeshes.len(),
                "index_format": if m.index_format == format::ArchivedIndexFormat::U16 { "u16" } else { "u32" },
                "streams": streams,
                "aabb": aabb_json(m.aabb.get()),
            })
        })
        .collect();
    let mut texture_bytes = 0u64;
    let textures: Vec<Value> = pack
        .textures
        .iter()
        .map(|t| {
            let bytes: u64 = t.mips.iter().map(|m| m.data.len.to_native() as u64).sum();
            texture_bytes += bytes;
            json!({
                "name": t.name.as_str(),
                "uri": t.uri.as_str(),
                "width": t.width.to_native(),
                "height": t.height.to_native(),
                "format": format_name(&t.format),
                "mips": t.mips.len(),
                "placeholder": t.placeholder,
                "bytes": bytes,
            })
        })
        .collect();
    let count = |kind: ArchivedLightKind| pack.lights.iter().filter(|l| l.kind == kind).count();
    let bits = pack.features.to_native();
    let features: Vec<&str> = format::features::NAMES
        .iter()
        .enumerate()
        .filter(|(i, _)| bits & (1 << i) != 0)
        .map(|(_, n)| *n)
        .collect();
    json!({
        "format_version": format_version,
        "cooker_version": pack.cooker_version.as_str(),
        "source_name": pack.source_name.as_str(),
        "cache_key": crate::cache::hex(&pack.source_hash),
        "file_bytes": file_bytes,
        "vertices_total": pack.meshes.iter().map(|m| m.vertex_count.to_native() as u64).sum::<u64>(),
        "triangles_total": pack.meshes.iter().map(|m| (m.index_count.to_native() / 3) as u64).sum::<u64>(),
        "meshes": meshes,
        "materials": pack.materials.len(),
        "material_list": pack.materials.iter().map(|m| json!({
            "name": m.name.as_str(),
            "model": match m.model {
                format::ArchivedShadingModel::Constant => "constant",
                format::ArchivedShadingModel::Lambert => "lambert",
                format::ArchivedShadingModel::Phong => "phong",
                format::ArchivedShadingModel::Blinn => "blinn",
            },
        })).collect::<Vec<_>>(),
        "textures": textures,
        "lights": {
            "point": count(ArchivedLightKind::Point),
            "spot": count(ArchivedLightKind::Spot),
            "directional": count(ArchivedLightKind::Directional),
            "ambient": count(ArchivedLightKind::Ambient),
        },
        "light_list": pack.lights.iter().map(|l| json!({
            "name": l.name.as_str(),
            "kind": match l.kind {
                ArchivedLightKind::Point => "point",
                ArchivedLightKind::Spot => "spot",
                ArchivedLightKind::Directional => "directional",
                ArchivedLightKind::Ambient => "ambient",
            },
        })).collect::<Vec<_>>(),
        "cameras": pack.cameras.len(),
        "camera_list": pack.cameras.iter().map(|c| json!({
            "name": c.name.as_str(),
            "projection": match c.projection {
                format::ArchivedProjection::Perspective { .. } => "perspective",
                format::ArchivedProjection::Orthographic { .. } => "orthographic",
            },
        })).collect::<Vec<_>>(),
        "nodes": pack.nodes.len(),
        "mesh_instances": pack.mesh_instances.len(),
        "animation_channels": pack.animations.len(),
        "world_aabb": aabb_json(pack.world_aabb.get()),
        "features": features,
        "bytes": { "vertex": vertex_bytes, "index": index_bytes, "texture": texture_bytes },
        "warnings": pack.warnings.iter().map(|w| w.as_str()).collect::<Vec<_>>(),
        "warning_kinds": Tally::of(pack.warnings.iter().map(|w| w.as_str())).to_json(),
        "nothing_to_draw": pack.mesh_instances.is_empty(),
    })
}

fn size(b: u64) -> String {
    shadelab_format::size(b)
}

/// `f` with three decimals, never "-0.000" (a tiny negative rounds to 0.000).
fn fixed3(f: f64) -> String {
    let s = format!("{f:.3}");
    if s == "-0.000" {
        "0.000".into()
    } else {
        s
    }
}

fn vec3(v: &Value) -> String {
    match v.as_array() {
        Some(a) => {
            let parts: Vec<String> = a
                .iter()
                .map(|x| x.as_f64().map_or("-".into(), fixed3))
                .collect();
            format!("({})", parts.join(", "))
        }
        None => "-".into(),
    }
}

/// The strings of a JSON array, joined by `separator` (empty for anything else).
fn joined(v: &Value, separator: &str) -> String {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(Value::as_str)
                .collect::<Vec<_>>()
                .join(separator)
        })
        .unwrap_or_default()
}

/// One mesh of [`summary`]'s `meshes`, as [`human`] lists it.
fn mesh_line(m: &Value) -> String {
    format!(
        "{}: {} vertices, {} triangles, {} submesh{}, {}, {}",
        m["name"].as_str().unwrap_or(""),
        m["vertices"],
        m["triangles"],
        m["submeshes"],
        if m["submeshes"].as_u64() == Some(1) {
            ""
        } else {
            "es"
        },
        m["index_format"].as_str().unwrap_or(""),
        joined(&m["streams"], "+")
    )
}

/// One texture of [`summary`]'s `textures`, as [`human`] lists it.
fn texture_line(t: &Value) -> String {
    format!(
        "{}: {}×{} {}, {} mips{}",
        t["name"].as_str().unwrap_or(""),
        t["width"],
        t["height"],
        t["format"].as_str().unwrap_or(""),
        t["mips"],
        if t["placeholder"].as_bool() == Some(true) {
            " (placeholder)"
        } else {
            ""
        }
    )
}

/// "name: what" for an entry of `material_list`, `light_list` or `camera_list`.
fn named(v: &Value, what: &str) -> String {
    format!(
        "{}: {}",
        v["name"].as_str().unwrap_or(""),
        v[what].as_str().unwrap_or("")
    )
}

/// The [`named`] lines of a list, each once, in order of first appearance, with "(×N)" for
/// an entry that appears N > 1 times (a light instantiated at many nodes).
fn grouped(list: &Value, what: &str) -> Vec<String> {
    let mut out: Vec<(String, usize)> = Vec::new();
    for v in list.as_array().into_iter().flatten() {
        let text = named(v, what);
        match out.iter_mut().find(|(t, _)| *t == text) {
            Some((_, n)) => *n += 1,
            None => out.push((text, 1)),
        }
    }
    out.into_iter()
        .map(|(t, n)| if n > 1 { format!("{t} (×{n})") } else { t })
        .collect()
}

fn warnings_nothing(tally: &Tally) -> String {
    crate::warnings::nothing_to_draw(tally)
}

/// The human summary of [`summary`]'s object.
pub fn human(s: &Value, name: &str) -> String {
    let n = |k: &str| s[k].as_u64().unwrap_or(0);
    let mut out = String::new();
    let mut line = |k: &str, v: String| out.push_str(&format!("{k:<14}{v}\n"));
    line(
        "pack",
        format!(
            "{name}: format {}, cooked from {} by cooker {}",
            n("format_version"),
            s["source_name"].as_str().unwrap_or(""),
            s["cooker_version"].as_str().unwrap_or("")
        ),
    );
    line(
        "cache key",
        s["cache_key"].as_str().unwrap_or("").to_string(),
    );
    line(
        "world bounds",
        format!(
            "{} .. {} m",
            vec3(&s["world_aabb"]["min"]),
            vec3(&s["world_aabb"]["max"])
        ),
    );
    let meshes = s["meshes"].as_array().cloned().unwrap_or_default();
    line(
        "meshes",
        format!(
            "{} ({} vertices, {} triangles)",
            meshes.len(),
            n("vertices_total"),
            n("triangles_total")
        ),
    );
    for m in &meshes {
        line("", mesh_line(m));
    }
    line("materials", n("materials").to_string());
    for m in grouped(&s["material_list"], "model") {
        line("", m);
    }
    let textures = s["textures"].as_array().cloned().unwrap_or_default();
    line("textures", textures.len().to_string());
    for t in &textures {
        line("", texture_line(t));
    }
    let l = &s["lights"];
    line(
        "lights",
        format!(
            "point {}, spot {}, directional {}, ambient {}",
            l["point"], l["spot"], l["directional"], l["ambient"]
        ),
    );
    for l in grouped(&s["light_list"], "kind") {
        line("", l);
    }
    line("cameras", n("cameras").to_string());
    for c in grouped(&s["camera_list"], "projection") {
        line("", c);
    }
    line("nodes", n("nodes").to_string());
    line("instances", n("mesh_instances").to_string());
    line(
        "animation",
        shadelab_format::count(n("animation_channels"), "channel", "channels"),
    );
    let features = joined(&s["features"], ", ");
    line(
        "features",
        if features.is_empty() {
            "none".into()
        } else {
            features
        },
    );
    let b = &s["bytes"];
    line(
        "data",
        format!(
            "vertex {}, index {}, texture {}; file {}",
            size(b["vertex"].as_u64().unwrap_or(0)),
            size(b["index"].as_u64().unwrap_or(0)),
            size(b["texture"].as_u64().unwrap_or(0)),
            size(n("file_bytes"))
        ),
    );
    let warnings = s["warnings"].as_array().cloned().unwrap_or_default();
    let tally = Tally::of(warnings.iter().filter_map(Value::as_str));
    line(
        "warnings",
        match tally.total() {
            0 => "0".into(),
            _ => tally.summary(),
        },
    );
    if s["nothing_to_draw"].as_bool() == Some(true) {
        line("", warnings_nothing(&tally));
    }
    for w in &warnings {
        line("", format!("- {}", w.as_str().unwrap_or("")));
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn no_negative_zero_in_the_text() {
        assert_eq!(super::fixed3(-0.0), "0.000");
        assert_eq!(super::fixed3(-0.0001), "0.000");
        assert_eq!(super::fixed3(-0.25), "-0.250");
    }
}
