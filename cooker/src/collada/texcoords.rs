//! Texture-coordinate bindings: which `TEXCOORD` set of a geometry its parts are cooked with,
//! from the `<bind_vertex_input>`s of the instances that draw it ([`uv_sets`], a pre-pass that
//! runs before [`super::geometry::lower`], which keeps that set).

use super::dom::{child, children, tag, Ctx};
use super::material;
use super::nodes::{visual_scene, MAX_CONTROLLER_CHAIN};
use roxmltree::{Node, NodeId};
use std::collections::HashMap;

/// Geometry id → material symbol → the `TEXCOORD` set its parts are cooked with, where an
/// `<instance_material>` chooses one with `<bind_vertex_input>` (see [`uv_sets`]).
pub type UvSets = HashMap<String, HashMap<String, u64>>;

/// Warnings [`uv_sets`] reports one by one; the rest are counted.
const MAX_UV_SET_WARNINGS: usize = 32;

/// A pre-pass for [`super::geometry::lower`]: the `TEXCOORD` set that the instances of each
/// geometry select, per material symbol, with `<bind_vertex_input>` (see [`super::nodes`]'s doc).
///
/// The instance_materials of the visual scene that [`super::nodes::lower`] lowers, then of
/// `<library_nodes>`, are read in document order. For each, the `texcoord` semantics of its
/// target material's textures ([`material::texcoords`], diffuse first) are looked up
/// among its `<bind_vertex_input input_semantic="TEXCOORD">`s; the first one bound gives the
/// set (`input_set`, 0 when absent). The first instance that selects a set for a geometry's
/// symbol decides it: the geometry is cooked once, so a later instance that selects another
/// set gets a warning. So does a material whose textures are bound to different sets (the pack
/// keeps one set per vertex: the first texture's). Instances without a binding select nothing.
/// Quiet about everything else: [`super::nodes::lower`] reports broken urls and targets.
pub fn uv_sets(ctx: &Ctx) -> UvSets {
    let mut out = UvSets::new();
    let root = ctx.doc.root_element();
    let scopes = visual_scene(ctx, false)
        .ok()
        .flatten()
        .into_iter()
        .chain(children(root, "library_nodes"));
    // Material element → the texcoord semantics of its textures.
    let mut texcoords: HashMap<NodeId, Vec<&str>> = HashMap::new();
    let mut warnings = 0usize;
    let mut warn = |n: Node, message: String| {
        if warnings < MAX_UV_SET_WARNINGS {
            ctx.warn(n, message);
        }
        warnings += 1;
    };
    for scope in scopes {
        let materials = scope
            .descendants()
            .filter(|d| d.is_element() && tag(d) == "instance_material");
        for im in materials {
            let mut binds = children(im, "bind_vertex_input")
                .filter(|b| b.attribute("input_semantic").map(str::trim) == Some("TEXCOORD"))
                .peekable();
            if binds.peek().is_none() {
                continue;
            }
            let binds: Vec<Node> = binds.collect();
            let (Some(symbol), Some(geometry), Some(material)) = (
                im.attribute("symbol"),
                instanced_geometry(ctx, im),
                im.attribute("target")
                    .and_then(|t| ctx.element(t))
                    .filter(|m| tag(m) == "material"),
            ) else {
                continue;
            };
            let semantics = texcoords
                .entry(material.id())
                .or_insert_with(|| material::texcoords(ctx, material));
            // (semantic, set) of each texture whose semantic the instance binds.
            let mut bound: Vec<(&str, u64)> = Vec::new();
            for &semantic in semantics.iter() {
                let Some(b) = binds
                    .iter()
                    .find(|b| b.attribute("semantic").map(str::trim) == Some(semantic))
                else {
                    continue;
                };
                match b.attribute("input_set").map(|s| s.trim().parse::<u64>()) {
                    None => bound.push((semantic, 0)),
                    Some(Ok(set)) => bound.push((semantic, set)),
                    Some(Err(_)) => warn(
                        *b,
                        format!(
                            "input_set=\"{}\" is not a whole number: binding ignored",
                            b.attribute("input_set").unwrap_or("")
                        ),
                    ),
                }
            }
            let Some(&(semantic, set)) = bound.first() else {
                continue;
            };
            if let Some(&(other, other_set)) = bound.iter().find(|(_, s)| *s != set) {
                warn(
                    im,
                    format!(
                        "textures of material \"{}\" use TEXCOORD sets {set} (\"{semantic}\") and \
                         {other_set} (\"{other}\"); the pack keeps one set per vertex: {set}",
                        material.attribute("id").unwrap_or("")
                    ),
                );
            }
            let id = geometry.attribute("id").unwrap_or("");
            let symbols = out.entry(id.to_string()).or_default();
            match symbols.get(symbol) {
                None => {
                    symbols.insert(symbol.to_string(), set);
                }
                Some(&first) if first != set => warn(
                    im,
                    format!(
                        "binds symbol \"{symbol}\" of geometry \"{id}\" to TEXCOORD set {set}, but \
                         an earlier instance binds set {first}; the geometry is cooked once, with \
                         set {first}"
                    ),
                ),
                Some(_) => {}
            }
        }
    }
    if warnings > MAX_UV_SET_WARNINGS {
        ctx.warn(
            root,
            format!(
                "{} more bind_vertex_input warnings not shown",
                warnings - MAX_UV_SET_WARNINGS
            ),
        );
    }
    out
}

/// The `<geometry>` that the instance owning `<instance_material>` `im` draws: through
/// `bind_material/technique_common`, an `<instance_geometry>`'s url, or an
/// `<instance_controller>`'s, followed through at most [`MAX_CONTROLLER_CHAIN`] skins and
/// morphs. None for anything else (quiet).
fn instanced_geometry<'a, 'i>(ctx: &Ctx<'a, 'i>, im: Node<'a, 'i>) -> Option<Node<'a, 'i>> {
    let technique = im.parent().filter(|p| tag(p) == "technique_common")?;
    let bind = technique.parent().filter(|p| tag(p) == "bind_material")?;
    let inst = bind.parent()?;
    let find = |url: &str| {
        if ctx.external(url) {
            return None;
        }
        ctx.element(url)
    };
    let mut current = match tag(&inst) {
        "instance_geometry" | "instance_controller" => find(inst.attribute("url")?)?,
        _ => return None,
    };
    for _ in 0..=MAX_CONTROLLER_CHAIN {
        match tag(&current) {
            "geometry" => return Some(current),
            "controller" => {
                let element = child(current, "skin").or_else(|| child(current, "morph"))?;
                current = find(element.attribute("source")?)?;
            }
            _ => return None,
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use crate::error::Result;
    use crate::scene::Scene;
    use std::path::Path;

    /// A quad `g` with two TEXCOORD sets (Max's shape: `S T P` accessors, separate offsets):
    /// set 0 `uv0` and set `set1` `uv1`, whose indices are the position's plus one (mod 4).
    /// Primitives use symbol `sym`; `effect` is the lambert body of effect `fx`; `visual` the
    /// visual scene's nodes.
    fn two_uv_doc(set1: u32, sym: &str, effect: &str, visual: &str) -> String {
        let uv = |id: &str, v: &str| {
            format!(
                r##"<source id="{id}"><float_array id="{id}-a" count="12">{v}</float_array>
                <technique_common><accessor source="#{id}-a" count="4" stride="3">
                <param name="S" type="float"/><param name="T" type="float"/><param name="P" type="float"/>
                </accessor></technique_common></source>"##
            )
        };
        format!(
            r##"<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1"><asset/>
            <library_images><image id="img"><init_from>missing.png</init_from></image></library_images>
            <library_effects><effect id="fx"><profile_COMMON><technique sid="t"><lambert>{effect}</lambert></technique></profile_COMMON></effect></library_effects>
            <library_materials><material id="m"><instance_effect url="#fx"/></material></library_materials>
            <library_geometries><geometry id="g"><mesh>
              <source id="pos"><float_array id="pos-a" count="12">0 0 0  1 0 0  1 1 0  0 1 0</float_array>
              <technique_common><accessor source="#pos-a" count="4" stride="3"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
              {}{}
              <vertices id="v"><input semantic="POSITION" source="#pos"/></vertices>
              <triangles material="{sym}" count="2">
                <input semantic="VERTEX" source="#v" offset="0"/>
                <input semantic="TEXCOORD" source="#uv0" offset="1" set="0"/>
                <input semantic="TEXCOORD" source="#uv1" offset="2" set="{set1}"/>
                <p>0 0 1  1 1 2  2 2 3  0 0 1  2 2 3  3 3 0</p>
              </triangles>
            </mesh></geometry>
            <geometry id="other"><mesh>
              <source id="opos"><float_array id="opos-a" count="9">0 0 0  1 0 0  0 1 0</float_array>
              <technique_common><accessor source="#opos-a" count="3" stride="3"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
              <vertices id="ov"><input semantic="POSITION" source="#opos"/></vertices>
              <triangles material="{sym}" count="1"><input semantic="VERTEX" source="#ov" offset="0"/><p>0 1 2</p></triangles>
            </mesh></geometry></library_geometries>
            <library_controllers><controller id="skin"><skin source="#g"/></controller></library_controllers>
            <library_visual_scenes><visual_scene id="vs">{visual}</visual_scene></library_visual_scenes>
            <scene><instance_visual_scene url="#vs"/></scene></COLLADA>"##,
            uv("uv0", "0 0 0  1 0 0  1 1 0  0 1 0"),
            uv("uv1", "0.1 0.2 0  0.3 0.4 0  0.5 0.6 0  0.7 0.8 0"),
        )
    }

    /// `<instance_geometry>` (or `controller`) of `url` binding `sym` to `m` with `binds`.
    fn bound(kind: &str, url: &str, sym: &str, binds: &str) -> String {
        format!(
            r##"<node><instance_{kind} url="#{url}"><bind_material><technique_common>
            <instance_material symbol="{sym}" target="#m">{binds}</instance_material>
            </technique_common></bind_material></instance_{kind}></node>"##
        )
    }

    const DIFFUSE_UVSET0: &str =
        r##"<diffuse><texture texture="img" texcoord="UVSET0"/></diffuse>"##;

    fn lower_bytes(xml: &str) -> Result<Scene> {
        super::super::load_bytes(
            Path::new("t.dae"),
            xml.as_bytes(),
            &crate::timings::Timings::new(),
        )
    }

    /// Set 1's coordinates (V flipped) for corners whose position index is `i`.
    fn set1(i: usize) -> [f32; 2] {
        let uv1 = [[0.1, 0.2], [0.3, 0.4], [0.5, 0.6], [0.7, 0.8]];
        let [u, v] = uv1[(i + 1) % 4];
        [u, 1.0 - v]
    }

    #[test]
    fn bind_vertex_input_selects_the_texcoord_set() {
        let binds =
            r##"<bind_vertex_input semantic="UVSET0" input_semantic="TEXCOORD" input_set="1"/>"##;
        let xml = two_uv_doc(
            1,
            "sym",
            DIFFUSE_UVSET0,
            &bound("geometry", "g", "sym", binds),
        );
        let scene = lower_bytes(&xml).unwrap();
        let part = &scene.geometries[0].parts[0];
        assert_eq!(part.positions.len(), 4);
        let uvs = part.uvs.as_ref().unwrap();
        assert_eq!(uvs.len(), 4);
        for (p, uv) in part.positions.iter().zip(uvs) {
            let i = [[0., 0.], [1., 0.], [1., 1.], [0., 1.]]
                .iter()
                .position(|q| q[0] == p[0] && q[1] == p[1])
                .unwrap();
            assert_eq!(*uv, set1(i), "vertex at {p:?}");
        }
        assert!(
            scene.warnings.iter().all(|w| !w.contains("TEXCOORD")),
            "{:?}",
            scene.warnings
        );

        // Through the whole cook: the pack's UVs are set 1's.
        let pack = crate::build::cook_pack(
            Path::new("t.dae"),
            xml.into_bytes(),
            [0; 32],
            &crate::settings::Settings::default(),
            &crate::timings::Timings::new(),
        )
        .unwrap();
        let mesh = pack.meshes.iter().find(|m| m.name == "g").unwrap();
        assert_eq!(mesh.vertex_count, 4);
        let positions: Vec<f32> = mesh
            .positions
            .to_bytes()
            .chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        let uvs: Vec<f32> = mesh
            .uvs
            .as_ref()
            .expect("a textured mesh keeps its UVs")
            .to_bytes()
            .chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        for (p, uv) in positions.chunks(3).zip(uvs.chunks(2)) {
            let i = [[0., 0.], [1., 0.], [1., 1.], [0., 1.]]
                .iter()
                .position(|q| q[0] == p[0] && q[1] == p[1])
                .unwrap();
            assert_eq!(uv, set1(i), "cooked vertex at {p:?}");
        }

        // Without a binding, the lowest set (0) is used.
        let xml = two_uv_doc(1, "sym", DIFFUSE_UVSET0, &bound("geometry", "g", "sym", ""));
        let scene = lower_bytes(&xml).unwrap();
        let uvs = scene.geometries[0].parts[0].uvs.clone().unwrap();
        assert_eq!(uvs, [[0., 1.], [1., 1.], [1., 0.], [0., 0.]]);
    }

    #[test]
    fn bind_vertex_input_through_a_controller_without_input_set_and_by_semantic() {
        // Set "2" only (Max numbers channels from 1); the binding of the other semantic is
        // not the texture's and is not used.
        let binds = r##"<bind_vertex_input semantic="OTHER" input_semantic="TEXCOORD" input_set="0"/>
            <bind_vertex_input semantic="UVSET0" input_semantic="TEXCOORD" input_set="2"/>"##;
        let xml = two_uv_doc(
            2,
            "sym",
            DIFFUSE_UVSET0,
            &bound("controller", "skin", "sym", binds),
        );
        let scene = lower_bytes(&xml).unwrap();
        let uvs = scene.geometries[0].parts[0].uvs.clone().unwrap();
        assert_eq!(uvs, [set1(0), set1(1), set1(2), set1(3)]);
        // input_set absent means set 0.
        let binds = r##"<bind_vertex_input semantic="UVSET0" input_semantic="TEXCOORD"/>"##;
        let xml = two_uv_doc(
            1,
            "sym",
            DIFFUSE_UVSET0,
            &bound("geometry", "g", "sym", binds),
        );
        let scene = lower_bytes(&xml).unwrap();
        let uvs = scene.geometries[0].parts[0].uvs.clone().unwrap();
        assert_eq!(uvs, [[0., 1.], [1., 1.], [1., 0.], [0., 0.]]);
    }

    #[test]
    fn bind_vertex_input_disagreements_are_warnings() {
        let to = |set: u32| {
            format!(
                r##"<bind_vertex_input semantic="UVSET0" input_semantic="TEXCOORD" input_set="{set}"/>"##
            )
        };
        // Two instances disagree: the first decides.
        let visual = format!(
            "{}{}{}",
            bound("geometry", "g", "sym", ""),
            bound("geometry", "g", "sym", &to(1)),
            bound("geometry", "g", "sym", &to(0))
        );
        let scene = lower_bytes(&two_uv_doc(1, "sym", DIFFUSE_UVSET0, &visual)).unwrap();
        let uvs = scene.geometries[0].parts[0].uvs.clone().unwrap();
        assert_eq!(uvs, [set1(0), set1(1), set1(2), set1(3)]);
        let w: Vec<&String> = scene
            .warnings
            .iter()
            .filter(|w| w.contains("TEXCOORD"))
            .collect();
        assert_eq!(w.len(), 1, "{:?}", scene.warnings);
        assert!(
            w[0].contains("binds symbol \"sym\" of geometry \"g\" to TEXCOORD set 0, but an earlier instance binds set 1"),
            "{}",
            w[0]
        );
        assert!(w[0].starts_with("t.dae:"), "{}", w[0]);

        // A selected set the primitive lacks: its lowest set, with a warning.
        let scene = lower_bytes(&two_uv_doc(
            1,
            "sym",
            DIFFUSE_UVSET0,
            &bound("geometry", "g", "sym", &to(7)),
        ))
        .unwrap();
        let uvs = scene.geometries[0].parts[0].uvs.clone().unwrap();
        assert_eq!(uvs, [[0., 1.], [1., 1.], [1., 0.], [0., 0.]]);
        assert!(
            scene.warnings.iter().any(|w| w.contains(
                "bind_vertex_input selects TEXCOORD set 7, which the primitive does not have; using its lowest set, 0"
            )),
            "{:?}",
            scene.warnings
        );

        // The material's textures bound to two sets: the diffuse texture's set wins.
        let effect = r##"<emission><texture texture="img" texcoord="UVSET1"/></emission>
            <diffuse><texture texture="img" texcoord="UVSET0"/></diffuse>"##;
        let binds = r##"<bind_vertex_input semantic="UVSET1" input_semantic="TEXCOORD" input_set="0"/>
            <bind_vertex_input semantic="UVSET0" input_semantic="TEXCOORD" input_set="1"/>"##;
        let scene = lower_bytes(&two_uv_doc(
            1,
            "sym",
            effect,
            &bound("geometry", "g", "sym", binds),
        ))
        .unwrap();
        let uvs = scene.geometries[0].parts[0].uvs.clone().unwrap();
        assert_eq!(uvs, [set1(0), set1(1), set1(2), set1(3)]);
        assert!(
            scene.warnings.iter().any(|w| w.contains(
                "textures of material \"m\" use TEXCOORD sets 1 (\"UVSET0\") and 0 (\"UVSET1\"); the pack keeps one set per vertex: 1"
            )),
            "{:?}",
            scene.warnings
        );

        // A bad input_set is a warning and the binding is ignored.
        let scene = lower_bytes(&two_uv_doc(
            1,
            "sym",
            DIFFUSE_UVSET0,
            &bound(
                "geometry",
                "g",
                "sym",
                r##"<bind_vertex_input semantic="UVSET0" input_semantic="TEXCOORD" input_set="-1"/>"##,
            ),
        ))
        .unwrap();
        let uvs = scene.geometries[0].parts[0].uvs.clone().unwrap();
        assert_eq!(uvs, [[0., 1.], [1., 1.], [1., 0.], [0., 0.]]);
        assert!(
            scene
                .warnings
                .iter()
                .any(|w| w.contains("input_set=\"-1\" is not a whole number")),
            "{:?}",
            scene.warnings
        );
    }

    #[test]
    fn corpus_two_binds_takes_the_diffuse_textures_set() {
        // COLLADA-CTS 2binds.dae: emission on TEX1 (set 1), diffuse on TEX0 (set 0).
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(
            "../../shared/corpus/COLLADA-CTS/StandardDataSets/collada/library_visual_scenes/visual_scene/node/instance_geometry/bind_material/instance_material/bind_vertex_input/2binds/2binds.dae",
        );
        let Ok(bytes) = std::fs::read(&path) else {
            eprintln!("corpus not found at {}: skipped", path.display());
            return;
        };
        let scene =
            super::super::load_bytes(&path, &bytes, &crate::timings::Timings::new()).unwrap();
        let uv_warnings = scene
            .warnings
            .iter()
            .filter(|w| w.contains("use TEXCOORD sets 0 (\"TEX0\") and 1 (\"TEX1\")"))
            .count();
        assert_eq!(uv_warnings, 1, "{:?}", scene.warnings);
        assert!(scene.geometries[0].parts[0].uvs.is_some());
    }
}
