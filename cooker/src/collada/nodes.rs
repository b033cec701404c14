//! Lowering, the visual scene: the node hierarchy, each node's transform stack, and what the
//! nodes instantiate (geometry, controllers, library nodes, lights, cameras).
//!
//! # Which scene
//!
//! The visual scene named by `<scene><instance_visual_scene url>`; without one, the first
//! `<visual_scene>` of the document, with a warning; with none at all, an empty scene (also a
//! warning). A dangling `url` is an error; `url="#"`, which FBX COLLADA writes for a visual
//! scene with an empty id, picks that scene (or the first), with a warning.
//!
//! # Nodes
//!
//! Nodes are appended to [`Scene::nodes`] in document order, depth first, so a parent always
//! comes before its children. Each node keeps its transform stack in the *source* frame
//! ([`TransformOp`], outermost first): `<matrix>` (row-major in the file, stored column-major),
//! `<translate>`, `<rotate>`, `<scale>`, `<lookat>`, `<skew>`. A transform with the wrong number
//! of values or with NaN or infinity is an error. Every op with a `sid` is recorded in
//! [`Targets`] so that [`super::animation`] can find the `(node, op)` pairs a channel drives.
//!
//! # Instances
//!
//! - `<instance_geometry url>` → an [`Instance`] of the lowered geometry with that id. Its
//!   `<bind_material><technique_common><instance_material symbol target>` pairs bind symbols
//!   to materials by the material's id. A target that names nothing or something other than a
//!   `<material>` is a warning and leaves the symbol unbound: unlike a dangling instance url it
//!   has a defined outcome (the encoder gives unbound symbols the default material). A geometry that lowering
//!   did not keep (no triangles) is a warning and no instance. An instance_material's
//!   `<bind_vertex_input semantic input_semantic="TEXCOORD" input_set>` maps the `texcoord`
//!   semantic of its material's textures to a `TEXCOORD` set of the geometry; since a geometry
//!   is cooked once, the first instance that selects a set for a symbol decides which set its
//!   parts keep ([`super::texcoords::uv_sets`], a pre-pass that runs before geometry is lowered).
//! - `<instance_controller url>` → an instance of the controller's source geometry, following
//!   `<skin source>` and `<morph source>` through at most [`MAX_CONTROLLER_CHAIN`] controllers.
//!   Skinning and morphing are not supported: the mesh is cooked in its bind pose (warning).
//!   A skin's `<bind_shape_matrix>`, when it is not the identity, becomes an extra child node
//!   (`<node>#bind_shape`) holding that matrix, so that the mesh sits where its bind pose puts it.
//! - `<instance_node url>` → a copy of the referenced node's subtree as a child of the current
//!   node. A node that instantiates one of its own ancestors (a cycle) is a warning and is
//!   skipped; nesting deeper than [`MAX_DEPTH`] or an expansion to more than [`MAX_NODES`] nodes
//!   is an error, so a self-referencing file can neither hang the cooker nor exhaust memory.
//! - `<instance_light url>` → one [`Light`] per instance, at the instancing node. COLLADA's
//!   attenuation (kc, kl, kq) is per file unit; the pack's is per metre: `kl / unit` and
//!   `kq / unit²`. `falloff_angle` defaults to 180°, `falloff_exponent` to 0. The radius follows
//!   docs/SHADING.md (see [`light_radius`]). The direction is the source −Z in the pack frame.
//! - `<instance_camera url>` → one [`Camera`] per instance: perspective (`xfov`, `yfov`,
//!   `aspect_ratio` kept as written; the player derives the missing angle) or orthographic
//!   (`xmag`, `ymag` in metres); `znear`/`zfar` in metres; forward and up are the source −Z and
//!   +Y in the pack frame.
//!
//! Where a `<light>` or `<camera>` id is duplicated and the first element is empty (some
//! exporters write `<light id="x"/>` before the real one), the first one with data is used.
//!
//! Urls into other documents (`other.dae#id`) are not supported: a warning, and the instance
//! is skipped. Light and camera positions come from node world transforms at run time, so only
//! node indices are stored here.

use super::dom::{child, children, tag, Ctx};
use crate::error::Result;
use crate::scene::{Instance, Scene};
use roxmltree::{Node, NodeId};
use shadelab_format::{Camera, Light, LightKind, Projection, TransformOp, NONE};
use std::collections::HashMap;

/// Deepest node nesting accepted (instance_node copies included).
pub const MAX_DEPTH: usize = 256;
/// Most nodes a scene may expand to (instance_node copies included).
pub const MAX_NODES: usize = 1 << 20;
/// Longest chain of controllers (a skin on a morph on …) followed to the base geometry.
pub const MAX_CONTROLLER_CHAIN: usize = 8;
/// Radius given to a light whose attenuation is below 1/256 of its colour even at distance 0
/// (it lights nothing visible); the same 1 cm floor docs/SHADING.md puts under distances.
pub const MIN_LIGHT_RADIUS: f32 = 0.01;

/// Where animation channels land: every transform element that has a `sid`, keyed by the XML
/// element, with the `(node index, op index)` of each scene node it became (a node instantiated
/// twice through `<instance_node>` has two).
#[derive(Debug, Default)]
pub struct Targets {
    ops: HashMap<NodeId, Vec<(u32, u32)>>,
}

impl Targets {
    /// The `(node, op)` pairs a transform element became; empty when the element is not a
    /// transform of a node of the visual scene.
    pub fn ops_of(&self, element: NodeId) -> &[(u32, u32)] {
        self.ops.get(&element).map_or(&[], |v| v.as_slice())
    }
}

/// Lowers the visual scene into `scene.nodes`, `instances`, `lights` and `cameras`. Needs
/// `scene.geometries` and `scene.materials` already lowered. Returns the animation targets.
pub fn lower(ctx: &Ctx, scene: &mut Scene) -> Result<Targets> {
    let Some(vs) = visual_scene(ctx, true)? else {
        return Ok(Targets::default());
    };
    let mut geometries = HashMap::new();
    for (i, g) in scene.geometries.iter().enumerate() {
        geometries.entry(g.id.clone()).or_insert(i);
    }
    let mut materials = HashMap::new();
    for (i, m) in scene.materials.iter().enumerate() {
        materials.entry(m.id.clone()).or_insert(i);
    }
    let mut walker = Walker {
        ctx,
        scene,
        geometries,
        materials,
        targets: Targets::default(),
        path: Vec::new(),
        with_data: None,
    };
    for n in children(vs, "node") {
        walker.node(n, NONE, 0)?;
    }
    Ok(walker.targets)
}

/// The visual scene to lower (see the module doc); `report` says whether to warn about how it
/// was chosen.
pub(super) fn visual_scene<'a, 'i>(
    ctx: &Ctx<'a, 'i>,
    report: bool,
) -> Result<Option<Node<'a, 'i>>> {
    let warn = |n: Node, message: String| {
        if report {
            ctx.warn(n, message);
        }
    };
    let root = ctx.doc.root_element();
    if let Some(inst) = child(root, "scene").and_then(|s| child(s, "instance_visual_scene")) {
        let url = ctx.attr(inst, "url")?;
        if url.trim_start_matches('#').trim().is_empty() {
            // FBX COLLADA writes url="#" for a visual scene with id="".
            let unnamed = children(root, "library_visual_scenes")
                .flat_map(|l| children(l, "visual_scene"))
                .find(|v| v.attribute("id").unwrap_or("").is_empty());
            if let Some(vs) = unnamed.or_else(|| first_visual_scene(ctx)) {
                warn(
                    inst,
                    format!("url \"{url}\" names no id: using the visual scene without an id, or the first one"),
                );
                return Ok(Some(vs));
            }
        }
        let vs = ctx.lookup(inst, url)?;
        if tag(&vs) != "visual_scene" {
            return Err(ctx.err(
                inst,
                format!("url \"{url}\" names a <{}>, not a <visual_scene>", tag(&vs)),
            ));
        }
        return Ok(Some(vs));
    }
    match first_visual_scene(ctx) {
        Some(vs) => {
            warn(
                vs,
                "no <scene><instance_visual_scene>: using the document's first visual scene".into(),
            );
            Ok(Some(vs))
        }
        None => {
            warn(
                root,
                "the document has no visual scene: nothing is instantiated".into(),
            );
            Ok(None)
        }
    }
}

fn first_visual_scene<'a, 'i>(ctx: &Ctx<'a, 'i>) -> Option<Node<'a, 'i>> {
    children(ctx.doc.root_element(), "library_visual_scenes")
        .flat_map(|l| children(l, "visual_scene"))
        .next()
}

struct Walker<'c, 'a, 'i> {
    ctx: &'c Ctx<'a, 'i>,
    scene: &'c mut Scene,
    /// `<geometry>` id → index into `scene.geometries`.
    geometries: HashMap<String, usize>,
    /// `<material>` id → index into `scene.materials`.
    materials: HashMap<String, usize>,
    targets: Targets,
    /// The `<node>` elements being walked, outermost first (for cycle detection).
    path: Vec<NodeId>,
    /// (tag, id) → the first `<light>` with a `<technique_common>` and the first `<camera>`
    /// with `<optics>`, built on first need (see [`Walker::with_data`]).
    with_data: Option<HashMap<(&'a str, &'a str), Node<'a, 'i>>>,
}

impl<'a, 'i> Walker<'_, 'a, 'i> {
    /// `element` (a `<light>` or `<camera>`), or when it lacks its `data` child, the first
    /// element of the same kind and id that has it: some exporters write an empty
    /// `<light id="x"/>` before the real one, and the document's id index keeps the first. The
    /// index of such elements is built once, so many instances cost one scan of the document.
    fn with_data(&mut self, element: Node<'a, 'i>, data: &str) -> Node<'a, 'i> {
        if child(element, data).is_some() {
            return element;
        }
        let doc = self.ctx.doc;
        let index = self.with_data.get_or_insert_with(|| {
            let mut index = HashMap::new();
            for n in doc.descendants().filter(|n| n.is_element()) {
                let wanted = match tag(&n) {
                    "light" => "technique_common",
                    "camera" => "optics",
                    _ => continue,
                };
                if let (Some(id), Some(_)) = (n.attribute("id"), child(n, wanted)) {
                    index.entry((tag(&n), id)).or_insert(n);
                }
            }
            index
        });
        let key = (tag(&element), element.attribute("id").unwrap_or(""));
        index.get(&key).copied().unwrap_or(element)
    }

    fn push_node(
        &mut self,
        at: Node,
        name: String,
        parent: u32,
        ops: Vec<TransformOp>,
    ) -> Result<u32> {
        if self.scene.nodes.len() >= MAX_NODES {
            return Err(self.ctx.err(
                at,
                format!("the scene expands to more than {MAX_NODES} nodes (instance_node copies included)"),
            ));
        }
        let index = self.scene.nodes.len() as u32;
        self.scene
            .nodes
            .push(shadelab_format::Node { name, parent, ops });
        Ok(index)
    }

    /// Lowers `<node>` `n` and its subtree as a child of `parent`.
    fn node(&mut self, n: Node<'a, 'i>, parent: u32, depth: usize) -> Result<()> {
        let ctx = self.ctx;
        if depth >= MAX_DEPTH {
            return Err(ctx.err(n, format!("nodes are nested deeper than {MAX_DEPTH} levels (instance_node copies included)")));
        }
        let index = self.scene.nodes.len() as u32;
        let mut ops = Vec::new();
        let mut sids = Vec::new();
        for c in n.children().filter(|c| c.is_element()) {
            if let Some(op) = transform_op(ctx, c)? {
                if c.attribute("sid").is_some() {
                    sids.push((c.id(), ops.len() as u32));
                }
                ops.push(op);
            }
        }
        let name = n
            .attribute("id")
            .or_else(|| n.attribute("name"))
            .or_else(|| n.attribute("sid"))
            .unwrap_or("");
        self.push_node(n, name.to_string(), parent, ops)?;
        for (element, op) in sids {
            self.targets
                .ops
                .entry(element)
                .or_default()
                .push((index, op));
        }
        self.path.push(n.id());
        for c in n.children().filter(|c| c.is_element()) {
            match tag(&c) {
                "node" => self.node(c, index, depth + 1)?,
                "instance_node" => self.instance_node(c, index, depth)?,
                "instance_geometry" => self.instance_geometry(c, index)?,
                "instance_controller" => self.instance_controller(c, index)?,
                "instance_light" => self.instance_light(c, index)?,
                "instance_camera" => self.instance_camera(c, index)?,
                _ => {}
            }
        }
        self.path.pop();
        Ok(())
    }

    /// The element an instance's `url` names, or None (with a warning) for external urls.
    fn target(&self, inst: Node<'a, 'i>, want: &str) -> Result<Option<Node<'a, 'i>>> {
        let ctx = self.ctx;
        let url = ctx.attr(inst, "url")?;
        if ctx.external(url) {
            ctx.warn(
                inst,
                format!("url \"{url}\" refers to another document (not supported); skipped"),
            );
            return Ok(None);
        }
        let target = ctx.lookup(inst, url)?;
        if tag(&target) != want {
            return Err(ctx.err(
                inst,
                format!("url \"{url}\" names a <{}>, not a <{want}>", tag(&target)),
            ));
        }
        Ok(Some(target))
    }

    fn instance_node(&mut self, inst: Node<'a, 'i>, parent: u32, depth: usize) -> Result<()> {
        let Some(target) = self.target(inst, "node")? else {
            return Ok(());
        };
        if self.path.contains(&target.id()) {
            self.ctx.warn(
                inst,
                format!(
                    "instance_node of \"{}\", which contains this instance (a cycle): skipped",
                    target.attribute("id").unwrap_or("")
                ),
            );
            return Ok(());
        }
        self.node(target, parent, depth + 1)
    }

    fn instance_geometry(&mut self, inst: Node<'a, 'i>, node: u32) -> Result<()> {
        match self.target(inst, "geometry")? {
            Some(geometry) => self.instance(inst, geometry, node),
            None => Ok(()),
        }
    }

    /// An [`Instance`] of `geometry` at `node` with the bindings of `inst`'s `<bind_material>`.
    fn instance(&mut self, inst: Node<'a, 'i>, geometry: Node<'a, 'i>, node: u32) -> Result<()> {
        let id = geometry.attribute("id").unwrap_or("");
        let Some(&g) = self.geometries.get(id) else {
            self.ctx.warn(inst, format!("geometry \"{id}\" has nothing to draw (see its own warnings): instance skipped"));
            return Ok(());
        };
        let bindings = self.bindings(inst)?;
        self.scene.instances.push(Instance {
            node,
            geometry: g,
            bindings,
        });
        Ok(())
    }

    fn bindings(&self, inst: Node<'a, 'i>) -> Result<Vec<(String, usize)>> {
        let ctx = self.ctx;
        let mut out = Vec::new();
        let techniques =
            children(inst, "bind_material").flat_map(|b| children(b, "technique_common"));
        for im in techniques.flat_map(|t| children(t, "instance_material")) {
            let (Some(symbol), Some(target)) = (im.attribute("symbol"), im.attribute("target"))
            else {
                ctx.warn(im, "instance_material without symbol or target: ignored");
                continue;
            };
            if ctx.external(target) {
                ctx.warn(im, format!("material \"{target}\" is in another document (not supported): symbol \"{symbol}\" unbound"));
                continue;
            }
            // Unlike a dangling instance url, a dangling binding has a defined outcome (the
            // default material), so it is a warning.
            let Ok(element) = ctx.lookup(im, target) else {
                ctx.warn(
                    im,
                    format!("target \"{target}\" names nothing: symbol \"{symbol}\" unbound"),
                );
                continue;
            };
            let index = element
                .attribute("id")
                .and_then(|id| self.materials.get(id));
            match (tag(&element), index) {
                ("material", Some(&m)) => out.push((symbol.to_string(), m)),
                (other, _) => ctx.warn(
                    im,
                    format!("target \"{target}\" names a <{other}>, not a lowered <material>: symbol \"{symbol}\" unbound"),
                ),
            }
        }
        Ok(out)
    }

    fn instance_controller(&mut self, inst: Node<'a, 'i>, node: u32) -> Result<()> {
        let ctx = self.ctx;
        let Some(mut current) = self.target(inst, "controller")? else {
            return Ok(());
        };
        let mut bind_shape = None;
        let mut chain = 0;
        while tag(&current) != "geometry" {
            chain += 1;
            if tag(&current) != "controller" || chain > MAX_CONTROLLER_CHAIN {
                return Err(ctx.err(
                    inst,
                    format!(
                        "controller sources do not lead to a <geometry> within {MAX_CONTROLLER_CHAIN} controllers (a cycle, or a <{}>)",
                        tag(&current)
                    ),
                ));
            }
            let (element, message) = if let Some(skin) = child(current, "skin") {
                if bind_shape.is_none() {
                    if let Some(m) = child(skin, "bind_shape_matrix") {
                        bind_shape = Some(ctx.exact::<16>(m)?);
                    }
                }
                (
                    skin,
                    "skinning is not supported: the mesh is cooked in its bind pose",
                )
            } else if let Some(morph) = child(current, "morph") {
                (
                    morph,
                    "morph targets are not supported: the base mesh is cooked",
                )
            } else {
                ctx.warn(
                    current,
                    "controller has neither <skin> nor <morph>: instance skipped",
                );
                return Ok(());
            };
            ctx.warn(element, message);
            let source = ctx.attr(element, "source")?;
            if ctx.external(source) {
                ctx.warn(element, format!("source \"{source}\" is in another document (not supported): instance skipped"));
                return Ok(());
            }
            current = ctx.lookup(element, source)?;
        }
        let mut at = node;
        if let Some(m) = bind_shape.filter(|m| *m != shadelab_format::IDENTITY) {
            let name = format!(
                "{}#bind_shape",
                self.scene
                    .nodes
                    .get(node as usize)
                    .map_or("", |n| n.name.as_str())
            );
            at = self.push_node(inst, name, node, vec![TransformOp::Matrix(transpose(&m))])?;
        }
        self.instance(inst, current, at)
    }

    fn instance_light(&mut self, inst: Node<'a, 'i>, node: u32) -> Result<()> {
        let ctx = self.ctx;
        let Some(light) = self.target(inst, "light")? else {
            return Ok(());
        };
        let light = self.with_data(light, "technique_common");
        let kinds = [
            ("ambient", LightKind::Ambient),
            ("directional", LightKind::Directional),
            ("point", LightKind::Point),
            ("spot", LightKind::Spot),
        ];
        let found = child(light, "technique_common").and_then(|t| {
            t.children().filter(|c| c.is_element()).find_map(|c| {
                kinds
                    .iter()
                    .find(|(name, _)| *name == tag(&c))
                    .map(|(_, k)| (c, *k))
            })
        });
        let Some((params, kind)) = found else {
            ctx.warn(
                light,
                "light has no ambient, directional, point or spot <technique_common>: skipped",
            );
            return Ok(());
        };
        let color = match child(params, "color") {
            Some(c) => {
                let v = ctx.floats(c)?;
                if v.len() < 3 {
                    return Err(ctx.err(c, format!("expected 3 numbers, found {}", v.len())));
                }
                let mut rgb = [v[0], v[1], v[2]];
                ctx.clean_channels(c, "light colour", &mut rgb, 1e9);
                rgb
            }
            None => {
                ctx.warn(params, "light without <color>: white");
                [1.0; 3]
            }
        };
        let positional = matches!(kind, LightKind::Point | LightKind::Spot);
        let (mut kc, mut kl, mut kq) = (1.0, 0.0, 0.0);
        if positional {
            kc = scalar(ctx, params, "constant_attenuation", 1.0)?;
            kl = scalar(ctx, params, "linear_attenuation", 0.0)?;
            kq = scalar(ctx, params, "quadratic_attenuation", 0.0)?;
            for (k, default, name) in [
                (&mut kc, 1.0, "constant"),
                (&mut kl, 0.0, "linear"),
                (&mut kq, 0.0, "quadratic"),
            ] {
                if !k.is_finite() || *k < 0.0 {
                    ctx.warn(
                        params,
                        format!(
                            "{name}_attenuation {k} is not a non-negative number: using {default}"
                        ),
                    );
                    *k = default;
                }
            }
            if kc == 0.0 && kl == 0.0 && kq == 0.0 {
                ctx.warn(params, "all attenuation coefficients are 0 (infinite light): using constant_attenuation 1");
                kc = 1.0;
            }
            // Per metre, in f64: in f32, `unit²` underflows to 0 below 1e-19 m (0/0 = NaN).
            let unit = f64::from(ctx.unit);
            kl = finite_f32(f64::from(kl) / unit);
            kq = finite_f32(f64::from(kq) / (unit * unit));
        }
        let (mut falloff_angle, mut falloff_exponent) = (180.0, 0.0);
        if kind == LightKind::Spot {
            falloff_angle = scalar(ctx, params, "falloff_angle", 180.0)?;
            falloff_exponent = scalar(ctx, params, "falloff_exponent", 0.0)?;
            if !falloff_angle.is_finite() || falloff_angle <= 0.0 {
                ctx.warn(
                    params,
                    format!("falloff_angle {falloff_angle} is not a positive angle: using 180"),
                );
                falloff_angle = 180.0;
            } else if falloff_angle > 360.0 {
                // Past a full turn the cone's inner edge passes its outer one (cos(0.9·θ/2) <
                // cos(θ/2)): no cone is wider than the whole sphere.
                ctx.warn(
                    params,
                    format!("falloff_angle {falloff_angle} is more than 360°: using 360"),
                );
                falloff_angle = 360.0;
            }
            if !falloff_exponent.is_finite() || falloff_exponent < 0.0 {
                ctx.warn(
                    params,
                    format!(
                        "falloff_exponent {falloff_exponent} is not a non-negative number: using 0"
                    ),
                );
                falloff_exponent = 0.0;
            }
        }
        let radius = if positional {
            light_radius(color, kc, kl, kq)
        } else {
            0.0
        };
        self.scene.lights.push(Light {
            name: id_or_name(light),
            node,
            kind,
            color,
            constant_attenuation: kc,
            linear_attenuation: kl,
            quadratic_attenuation: kq,
            falloff_angle,
            falloff_exponent,
            radius,
            direction: unit_vector(ctx.vector([0.0, 0.0, -1.0])),
        });
        Ok(())
    }

    fn instance_camera(&mut self, inst: Node<'a, 'i>, node: u32) -> Result<()> {
        let ctx = self.ctx;
        let Some(camera) = self.target(inst, "camera")? else {
            return Ok(());
        };
        let camera = self.with_data(camera, "optics");
        let Some(tc) = child(camera, "optics").and_then(|o| child(o, "technique_common")) else {
            ctx.warn(camera, "camera has no <optics><technique_common>: skipped");
            return Ok(());
        };
        let (params, perspective) = match (child(tc, "perspective"), child(tc, "orthographic")) {
            (Some(p), _) => (p, true),
            (None, Some(o)) => (o, false),
            (None, None) => {
                ctx.warn(
                    tc,
                    "camera is neither perspective nor orthographic: skipped",
                );
                return Ok(());
            }
        };
        let optional = |name: &str, valid: &dyn Fn(f32) -> bool| -> Result<Option<f32>> {
            let Some(e) = child(params, name) else {
                return Ok(None);
            };
            let v = ctx.exact::<1>(e)?[0];
            if valid(v) {
                Ok(Some(v))
            } else {
                ctx.warn(e, format!("{name} {v} is out of range: ignored"));
                Ok(None)
            }
        };
        let positive = |v: f32| v > 0.0;
        let angle = |v: f32| v > 0.0 && v < 180.0;
        let aspect = optional("aspect_ratio", &positive)?;
        let projection = if perspective {
            let (xfov, mut yfov) = (optional("xfov", &angle)?, optional("yfov", &angle)?);
            if xfov.is_none() && yfov.is_none() {
                ctx.warn(
                    params,
                    "perspective camera without a valid xfov or yfov: yfov 45",
                );
                yfov = Some(45.0);
            }
            Projection::Perspective { yfov, xfov, aspect }
        } else {
            let xmag = optional("xmag", &|v: f32| v != 0.0)?.map(|v| metres(ctx, v.abs()));
            let mut ymag = optional("ymag", &|v: f32| v != 0.0)?.map(|v| metres(ctx, v.abs()));
            if xmag.is_none() && ymag.is_none() {
                ctx.warn(
                    params,
                    "orthographic camera without a valid xmag or ymag: ymag 1 m",
                );
                ymag = Some(1.0);
            }
            Projection::Orthographic { xmag, ymag, aspect }
        };
        let mut znear = match optional("znear", &|_| true)? {
            Some(v) => metres(ctx, v),
            None => {
                ctx.warn(params, "camera without znear: 0.1 m");
                0.1
            }
        };
        if perspective && znear <= 0.0 {
            ctx.warn(
                params,
                format!("perspective znear {znear} is not positive: 0.01 m"),
            );
            znear = 0.01;
        }
        let mut zfar = optional("zfar", &|_| true)?.map_or(f32::NAN, |v| metres(ctx, v));
        if zfar.is_nan() || zfar <= znear {
            let fixed = if znear > 0.0 {
                finite_f32(f64::from(znear) * 1e5)
            } else {
                1e4
            };
            ctx.warn(
                params,
                format!("zfar is missing or not beyond znear: {fixed} m"),
            );
            zfar = fixed;
        }
        self.scene.cameras.push(Camera {
            name: id_or_name(camera),
            node,
            projection,
            znear,
            zfar,
            forward: unit_vector(ctx.vector([0.0, 0.0, -1.0])),
            up: unit_vector(ctx.vector([0.0, 1.0, 0.0])),
        });
        Ok(())
    }
}

fn id_or_name(n: Node) -> String {
    n.attribute("id")
        .or_else(|| n.attribute("name"))
        .unwrap_or("")
        .to_string()
}

/// `v` as an f32, clamped to the finite range (a unit conversion of a finite value must stay
/// finite).
fn finite_f32(v: f64) -> f32 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(-f64::from(f32::MAX), f64::from(f32::MAX)) as f32
    }
}

/// `v` times the unit (metres), clamped to the finite range.
fn metres(ctx: &Ctx, v: f32) -> f32 {
    finite_f32(f64::from(v) * f64::from(ctx.unit))
}

fn unit_vector(v: [f32; 3]) -> [f32; 3] {
    glam::Vec3::from(v).normalize_or_zero().into()
}

/// The radius of a point or spot light (docs/SHADING.md): the positive root of
/// `kq·r² + kl·r + kc = 256·max(col)`, with `kl` per metre and `kq` per square metre, so the
/// result is in metres. 0 when `kl = kq = 0` (no finite radius: window 1, never culled), and
/// also when the root is too large for an f32. [`MIN_LIGHT_RADIUS`] when the
/// light is below the threshold everywhere (`kc ≥ 256·max(col)`).
pub fn light_radius(color: [f32; 3], kc: f32, kl: f32, kq: f32) -> f32 {
    let (kc, kl, kq) = (kc as f64, kl.max(0.0) as f64, kq.max(0.0) as f64);
    if kl == 0.0 && kq == 0.0 {
        return 0.0;
    }
    let excess = 256.0 * color.iter().fold(0.0f32, |m, &c| m.max(c)) as f64 - kc;
    if excess <= 0.0 {
        return MIN_LIGHT_RADIUS;
    }
    // The root of kq·r² + kl·r − excess = 0 in the form that stays accurate when kq is small
    // (and is the linear root when kq = 0).
    let r = 2.0 * excess / (kl + (kl * kl + 4.0 * kq * excess).sqrt());
    let r = r as f32;
    if r.is_finite() {
        r
    } else {
        0.0
    }
}

/// An optional scalar child (`<constant_attenuation>`, `<xfov>`…) or its default.
fn scalar(ctx: &Ctx, parent: Node, name: &str, default: f32) -> Result<f32> {
    match child(parent, name) {
        Some(e) => Ok(ctx.exact::<1>(e)?[0]),
        None => Ok(default),
    }
}

/// Row-major (as COLLADA writes matrices) to column-major (as the pack stores them).
pub(crate) fn transpose(m: &[f32; 16]) -> [f32; 16] {
    std::array::from_fn(|i| m[(i % 4) * 4 + i / 4])
}

/// The transform op of element `e`, or None when `e` is not a transform element.
fn transform_op(ctx: &Ctx, e: Node) -> Result<Option<TransformOp>> {
    Ok(Some(match tag(&e) {
        "translate" => TransformOp::Translate(ctx.exact(e)?),
        "rotate" => TransformOp::Rotate(ctx.exact(e)?),
        "scale" => TransformOp::Scale(ctx.exact(e)?),
        "matrix" => TransformOp::Matrix(transpose(&ctx.exact(e)?)),
        "lookat" => TransformOp::Lookat(ctx.exact(e)?),
        "skew" => TransformOp::Skew(ctx.exact(e)?),
        _ => return Ok(None),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Geometry;
    use glam::{Mat4, Vec3};
    use shadelab_format::math::stack_matrix;
    use std::path::Path;

    struct Lowered {
        scene: Scene,
        warnings: Vec<String>,
    }

    impl Lowered {
        /// (name, parent) of every node, in order.
        fn hierarchy(&self) -> Vec<(&str, u32)> {
            self.scene
                .nodes
                .iter()
                .map(|n| (n.name.as_str(), n.parent))
                .collect()
        }
    }

    /// Lowers materials and the visual scene of a document with `asset` and `body`; the
    /// geometries are stand-ins named by the ids of the document's `<geometry>` elements.
    fn lower_doc(asset: &str, body: &str) -> Result<Lowered> {
        let xml = format!(
            r##"<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1"><asset>{asset}</asset>{body}</COLLADA>"##
        );
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let ctx = Ctx::new(Path::new("t.dae"), &doc)?;
        let geometries = doc
            .descendants()
            .filter(|n| tag(n) == "geometry")
            .filter_map(|g| g.attribute("id"))
            .map(|id| Geometry {
                id: id.into(),
                parts: vec![],
            })
            .collect();
        let (images, materials) = super::super::material::lower(&ctx)?;
        let mut scene = Scene {
            geometries,
            images,
            materials,
            ..Scene::default()
        };
        lower(&ctx, &mut scene)?;
        Ok(Lowered {
            scene,
            warnings: ctx.warnings.into_inner().unwrap(),
        })
    }

    fn scene(nodes: &str) -> String {
        format!(
            r##"<library_visual_scenes><visual_scene id="vs">{nodes}</visual_scene></library_visual_scenes>
            <scene><instance_visual_scene url="#vs"/></scene>"##
        )
    }

    fn assert_close(a: Mat4, b: Mat4) {
        assert!(a.abs_diff_eq(b, 1e-5), "\n{a}\n!=\n{b}");
    }

    #[test]
    fn hierarchy_in_document_order_with_each_transform_kind() {
        let nodes = r##"
            <node id="root"><matrix sid="m">1 0 0 5  0 1 0 6  0 0 1 7  0 0 0 1</matrix>
              <node id="a"><translate sid="t">1 2 3</translate><rotate sid="r">0 0 1 90</rotate><scale sid="s">2 2 2</scale>
                <node id="a1"><lookat>0 0 5  0 0 0  0 1 0</lookat></node>
              </node>
              <node name="b"><skew>45  0 1 0  1 0 0</skew></node>
            </node>
            <node id="second"/>"##;
        let out = lower_doc("", &scene(nodes)).unwrap();
        let n = &out.scene.nodes;
        let names: Vec<(&str, u32)> = n.iter().map(|n| (n.name.as_str(), n.parent)).collect();
        assert_eq!(
            names,
            [
                ("root", NONE),
                ("a", 0),
                ("a1", 1),
                ("b", 0),
                ("second", NONE)
            ]
        );
        // <matrix> is row-major in the file: the translation is its last column.
        assert_eq!(
            n[0].ops,
            [TransformOp::Matrix([
                1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 5., 6., 7., 1.
            ])]
        );
        assert_close(
            stack_matrix(&n[0].ops),
            Mat4::from_translation(Vec3::new(5.0, 6.0, 7.0)),
        );
        let expected = Mat4::from_translation(Vec3::new(1.0, 2.0, 3.0))
            * Mat4::from_rotation_z(90f32.to_radians())
            * Mat4::from_scale(Vec3::splat(2.0));
        assert_close(stack_matrix(&n[1].ops), expected);
        assert_eq!(
            n[2].ops,
            [TransformOp::Lookat([0., 0., 5., 0., 0., 0., 0., 1., 0.])]
        );
        assert_close(
            stack_matrix(&n[2].ops),
            Mat4::from_translation(Vec3::new(0.0, 0.0, 5.0)),
        );
        // Skew of 45° along X by Y: (x, y, z) → (x + y, y, z).
        assert_eq!(n[3].ops, [TransformOp::Skew([45., 0., 1., 0., 1., 0., 0.])]);
        let p = stack_matrix(&n[3].ops).transform_point3(Vec3::new(0.0, 1.0, 0.0));
        assert!((p - Vec3::new(1.0, 1.0, 0.0)).length() < 1e-5, "{p}");
        assert!(n[4].ops.is_empty());
        assert!(out.warnings.is_empty(), "{:?}", out.warnings);
    }

    #[test]
    fn bad_transforms_are_errors_with_their_place() {
        let err = lower_doc(
            "",
            &scene("<node id=\"n\">\n<translate>1 2</translate></node>"),
        )
        .err()
        .unwrap()
        .to_string();
        assert!(
            err.contains(
                "t.dae:2: library_visual_scenes/visual_scene[@id=vs]/node[@id=n]/translate"
            ),
            "{err}"
        );
        assert!(err.contains("expected 3 numbers, found 2"), "{err}");
        let err = lower_doc("", &scene("<node><scale>1 NaN 1</scale></node>"))
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("NaN is not a finite number"), "{err}");
        let err = lower_doc(
            "",
            &scene(r##"<node><instance_geometry url="#gone"/></node>"##),
        )
        .err()
        .unwrap()
        .to_string();
        assert!(err.contains("dangling url \"#gone\""), "{err}");
    }

    const MATERIALS: &str = r##"<library_effects><effect id="fx"><profile_COMMON><technique sid="t"><lambert/></technique></profile_COMMON></effect></library_effects>
        <library_materials><material id="red"><instance_effect url="#fx"/></material><material id="blue"><instance_effect url="#fx"/></material></library_materials>
        <library_geometries><geometry id="box"/><geometry id="ball"/></library_geometries>"##;

    #[test]
    fn instance_geometry_binds_material_symbols() {
        let nodes = r##"<node id="n"><instance_geometry url="#ball"><bind_material><technique_common>
            <instance_material symbol="skin" target="#blue"/><instance_material symbol="eyes" target="#red"/>
            </technique_common></bind_material></instance_geometry>
            <instance_geometry url="#box"/></node>"##;
        let out = lower_doc("", &format!("{MATERIALS}{}", scene(nodes))).unwrap();
        assert_eq!(
            out.scene.instances,
            [
                Instance {
                    node: 0,
                    geometry: 1,
                    bindings: vec![("skin".into(), 1), ("eyes".into(), 0)]
                },
                Instance {
                    node: 0,
                    geometry: 0,
                    bindings: vec![]
                },
            ]
        );
        // A target that is not a material, or names nothing, leaves the symbol unbound, with a
        // warning.
        let nodes = r##"<node><instance_geometry url="#box"><bind_material><technique_common>
            <instance_material symbol="s" target="#fx"/><instance_material symbol="t" target="#gone"/>
            <instance_material symbol="u" target="#red"/>
            </technique_common></bind_material></instance_geometry></node>"##;
        let out = lower_doc("", &format!("{MATERIALS}{}", scene(nodes))).unwrap();
        assert_eq!(out.scene.instances[0].bindings, [("u".to_string(), 0)]);
        assert_eq!(out.warnings.len(), 2, "{:?}", out.warnings);
        assert!(
            out.warnings[1].contains("target \"#gone\" names nothing"),
            "{}",
            out.warnings[1]
        );
    }

    #[test]
    fn controllers_cook_their_base_geometry_in_bind_pose() {
        let body = format!(
            r##"{MATERIALS}<library_controllers>
            <controller id="morph"><morph source="#ball" method="NORMALIZED"/></controller>
            <controller id="skin"><skin source="#morph"><bind_shape_matrix>1 0 0 4  0 1 0 0  0 0 1 0  0 0 0 1</bind_shape_matrix></skin></controller>
            <controller id="plain"><skin source="#box"><bind_shape_matrix>1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1</bind_shape_matrix></skin></controller>
            <controller id="loop"><skin source="#loop"/></controller>
            </library_controllers>{}"##,
            scene(
                r##"<node id="rig"><instance_controller url="#skin"/><instance_controller url="#plain"/></node>"##
            )
        );
        let out = lower_doc("", &body).unwrap();
        let nodes = out.hierarchy();
        assert_eq!(nodes, [("rig", NONE), ("rig#bind_shape", 0)]);
        assert_close(
            stack_matrix(&out.scene.nodes[1].ops),
            Mat4::from_translation(Vec3::new(4.0, 0.0, 0.0)),
        );
        let placed: Vec<(u32, usize)> = out
            .scene
            .instances
            .iter()
            .map(|i| (i.node, i.geometry))
            .collect();
        assert_eq!(placed, [(1, 1), (0, 0)]);
        assert_eq!(
            out.warnings
                .iter()
                .filter(|w| w.contains("skinning is not supported"))
                .count(),
            2
        );
        assert_eq!(
            out.warnings
                .iter()
                .filter(|w| w.contains("morph targets are not supported"))
                .count(),
            1
        );

        let body = body.replace(
            r##"<instance_controller url="#plain"/>"##,
            r##"<instance_controller url="#loop"/>"##,
        );
        let err = lower_doc("", &body).err().unwrap().to_string();
        assert!(err.contains("do not lead to a <geometry>"), "{err}");
    }

    #[test]
    fn instance_node_copies_a_library_subtree() {
        let body = format!(
            r##"{MATERIALS}<library_nodes><node id="wheel"><translate sid="t">1 0 0</translate><instance_geometry url="#ball"/>
                <node id="hub"><instance_geometry url="#box"/></node></node></library_nodes>{}"##,
            scene(
                r##"<node id="car"><instance_node url="#wheel"/><instance_node url="#wheel"/></node>"##
            )
        );
        let out = lower_doc("", &body).unwrap();
        let nodes = out.hierarchy();
        assert_eq!(
            nodes,
            [
                ("car", NONE),
                ("wheel", 0),
                ("hub", 1),
                ("wheel", 0),
                ("hub", 3)
            ]
        );
        let placed: Vec<(u32, usize)> = out
            .scene
            .instances
            .iter()
            .map(|i| (i.node, i.geometry))
            .collect();
        assert_eq!(placed, [(1, 1), (2, 0), (3, 1), (4, 0)]);
    }

    #[test]
    fn cyclic_instance_node_is_a_warning_and_bounded() {
        // A library node that instantiates itself, and a scene node that instantiates its parent.
        let body = format!(
            r##"<library_nodes><node id="fractal"><instance_node url="#fractal"/></node></library_nodes>{}"##,
            scene(
                r##"<node id="top"><node id="below"><instance_node url="#top"/></node><instance_node url="#fractal"/></node>"##
            )
        );
        let out = lower_doc("", &body).unwrap();
        let nodes = out.hierarchy();
        assert_eq!(nodes, [("top", NONE), ("below", 0), ("fractal", 0)]);
        assert_eq!(out.warnings.len(), 2, "{:?}", out.warnings);
        assert!(
            out.warnings
                .iter()
                .all(|w| w.contains("(a cycle): skipped")),
            "{:?}",
            out.warnings
        );
    }

    #[test]
    fn exponential_instance_node_is_an_error_not_a_hang() {
        // Each level instantiates the next twice: 2^30 nodes if nothing stopped it.
        let mut library = String::new();
        for level in 0..30 {
            library += &format!(
                r##"<node id="l{level}"><instance_node url="#l{next}"/><instance_node url="#l{next}"/></node>"##,
                next = level + 1
            );
        }
        library += r##"<node id="l30"/>"##;
        let body = format!(
            r##"<library_nodes>{library}</library_nodes>{}"##,
            scene(r##"<instance_node url="#l0"/><node><instance_node url="#l0"/></node>"##)
        );
        let err = lower_doc("", &body).err().unwrap().to_string();
        assert!(
            err.contains(&format!("more than {MAX_NODES} nodes")),
            "{err}"
        );

        // A chain deeper than MAX_DEPTH.
        let mut library = String::new();
        for level in 0..MAX_DEPTH + 4 {
            library += &format!(
                r##"<node id="d{level}"><instance_node url="#d{}"/></node>"##,
                level + 1
            );
        }
        let body = format!(
            r##"<library_nodes>{library}</library_nodes>{}"##,
            scene(r##"<node><instance_node url="#d0"/></node>"##)
        );
        let err = lower_doc("", &body).err().unwrap().to_string();
        assert!(
            err.contains(&format!("deeper than {MAX_DEPTH} levels")),
            "{err}"
        );
    }

    #[test]
    fn lights_with_attenuation_in_a_centimetre_file() {
        let body = format!(
            r##"<library_lights>
            <light id="bulb"><technique_common><point><color>0.5 1 0.25</color>
              <constant_attenuation>1</constant_attenuation><linear_attenuation>0.1</linear_attenuation>
              <quadratic_attenuation>0.01</quadratic_attenuation></point></technique_common></light>
            <light id="lamp"><technique_common><spot><color>2 2 2</color><linear_attenuation>0.5</linear_attenuation>
              <falloff_angle>40</falloff_angle><falloff_exponent>2</falloff_exponent></spot></technique_common></light>
            <light id="flat"><technique_common><point><color>1 1 1</color></point></technique_common></light>
            <light id="sun"><technique_common><directional><color>1 0.9 0.8</color></directional></technique_common></light>
            <light id="sky"><technique_common><ambient><color>0.1 0.1 0.2</color></ambient></technique_common></light>
            </library_lights>{}"##,
            scene(
                r##"<node id="a"><instance_light url="#bulb"/><instance_light url="#sun"/></node>
                <node id="b"><instance_light url="#lamp"/><instance_light url="#flat"/><instance_light url="#sky"/><instance_light url="#bulb"/></node>"##
            )
        );
        let out = lower_doc(
            r#"<unit meter="0.01" name="centimeter"/><up_axis>Z_UP</up_axis>"#,
            &body,
        )
        .unwrap();
        let l = &out.scene.lights;
        let kinds: Vec<(&str, u32, LightKind)> = l
            .iter()
            .map(|l| (l.name.as_str(), l.node, l.kind))
            .collect();
        use LightKind::*;
        assert_eq!(
            kinds,
            [
                ("bulb", 0, Point),
                ("sun", 0, Directional),
                ("lamp", 1, Spot),
                ("flat", 1, Point),
                ("sky", 1, Ambient),
                ("bulb", 1, Point)
            ]
        );
        // Per centimetre → per metre: kl / 0.01 and kq / 0.0001.
        let bulb = &l[0];
        assert_eq!(bulb.color, [0.5, 1.0, 0.25]);
        assert_eq!(bulb.constant_attenuation, 1.0);
        assert!(
            (bulb.linear_attenuation - 10.0).abs() < 1e-4,
            "{}",
            bulb.linear_attenuation
        );
        assert!(
            (bulb.quadratic_attenuation - 100.0).abs() < 1e-3,
            "{}",
            bulb.quadratic_attenuation
        );
        // 100 r² + 10 r + 1 = 256: r = (−10 + √(100 + 400·255)) / 200.
        let r = (-10.0 + (100.0f64 + 400.0 * 255.0).sqrt()) / 200.0;
        assert!(
            (bulb.radius as f64 - r).abs() < 1e-6,
            "{} vs {r}",
            bulb.radius
        );
        assert!((bulb.radius - 1.547_655_5).abs() < 1e-5, "{}", bulb.radius);
        assert_eq!((bulb.falloff_angle, bulb.falloff_exponent), (180.0, 0.0));
        // Spot: linear only, 50 per metre: 50 r + 1 = 512 → r = 10.22 m.
        let lamp = &l[2];
        assert!((lamp.linear_attenuation - 50.0).abs() < 1e-4);
        assert!((lamp.radius - 10.22).abs() < 1e-5, "{}", lamp.radius);
        assert_eq!((lamp.falloff_angle, lamp.falloff_exponent), (40.0, 2.0));
        // No distance attenuation: no finite radius (0 in the pack).
        assert_eq!(l[3].radius, 0.0);
        // Z_UP: the source −Z is the pack's −Y.
        for light in l {
            assert_eq!(light.direction, [0.0, -1.0, 0.0], "{}", light.name);
        }
        assert!(out.warnings.is_empty(), "{:?}", out.warnings);
    }

    #[test]
    fn light_radius_edge_cases() {
        assert_eq!(light_radius([1.0; 3], 1.0, 0.0, 0.0), 0.0);
        assert_eq!(light_radius([1.0; 3], 300.0, 1.0, 0.0), MIN_LIGHT_RADIUS);
        assert_eq!(light_radius([0.0; 3], 1.0, 0.0, 1.0), MIN_LIGHT_RADIUS);
        // Read backwards from the player's rule kq = (256·max(col) − 1)/r².
        let r = 3.0f32;
        let kq = (256.0 * 0.8 - 1.0) / (r * r);
        assert!((light_radius([0.8, 0.2, 0.1], 1.0, 0.0, kq) - r).abs() < 1e-5);
        assert_eq!(
            light_radius([1.0; 3], 1.0, 1e-45, 0.0),
            0.0,
            "root beyond f32"
        );
    }

    #[test]
    fn cameras_perspective_xfov_only_and_orthographic() {
        let body = format!(
            r##"<library_cameras>
            <camera id="wide"><optics><technique_common><perspective><xfov>60</xfov><aspect_ratio>1.5</aspect_ratio>
              <znear>10</znear><zfar>10000</zfar></perspective></technique_common></optics></camera>
            <camera id="plan"><optics><technique_common><orthographic><xmag>200</xmag><ymag>100</ymag>
              <znear>-50</znear><zfar>50</zfar></orthographic></technique_common></optics></camera>
            <camera id="odd"><optics><technique_common><perspective><yfov>200</yfov><znear>0</znear></perspective></technique_common></optics></camera>
            </library_cameras>{}"##,
            scene(
                r##"<node id="c"><instance_camera url="#wide"/><instance_camera url="#plan"/></node><node id="d"><instance_camera url="#odd"/></node>"##
            )
        );
        let out = lower_doc(r#"<unit meter="0.01"/><up_axis>Z_UP</up_axis>"#, &body).unwrap();
        let c = &out.scene.cameras;
        assert_eq!(c.len(), 3);
        assert_eq!(c[0].name, "wide");
        assert_eq!(c[0].node, 0);
        assert_eq!(
            c[0].projection,
            Projection::Perspective {
                yfov: None,
                xfov: Some(60.0),
                aspect: Some(1.5)
            }
        );
        assert!(
            (c[0].znear - 0.1).abs() < 1e-6 && (c[0].zfar - 100.0).abs() < 1e-4,
            "{} {}",
            c[0].znear,
            c[0].zfar
        );
        // Z_UP: −Z → (0, −1, 0), +Y → (0, 0, −1).
        assert_eq!(c[0].forward, [0.0, -1.0, 0.0]);
        assert_eq!(c[0].up, [0.0, 0.0, -1.0]);
        assert_eq!(
            c[1].projection,
            Projection::Orthographic {
                xmag: Some(2.0),
                ymag: Some(1.0),
                aspect: None
            }
        );
        assert!((c[1].znear + 0.5).abs() < 1e-6 && (c[1].zfar - 0.5).abs() < 1e-6);
        // Out-of-range values are replaced, with warnings.
        assert_eq!(c[2].node, 1);
        assert_eq!(
            c[2].projection,
            Projection::Perspective {
                yfov: Some(45.0),
                xfov: None,
                aspect: None
            }
        );
        assert_eq!((c[2].znear, c[2].zfar), (0.01, 1000.0));
        assert_eq!(out.warnings.len(), 4, "{:?}", out.warnings);
    }

    #[test]
    fn without_scene_element_the_first_visual_scene_is_used() {
        let body = r##"<library_visual_scenes><visual_scene id="one"><node id="x"/></visual_scene>
            <visual_scene id="two"><node id="y"/></visual_scene></library_visual_scenes>"##;
        let out = lower_doc("", body).unwrap();
        assert_eq!(out.scene.nodes.len(), 1);
        assert_eq!(out.scene.nodes[0].name, "x");
        assert_eq!(out.warnings.len(), 1);
        assert!(
            out.warnings[0].contains("first visual scene"),
            "{}",
            out.warnings[0]
        );

        // FBX COLLADA's url="#" for a visual scene whose id is "".
        let body = r##"<library_visual_scenes><visual_scene id="one"><node id="x"/></visual_scene>
            <visual_scene id=""><node id="y"/></visual_scene></library_visual_scenes>
            <scene><instance_visual_scene url="#"/></scene>"##;
        let out = lower_doc("", body).unwrap();
        assert_eq!(out.scene.nodes[0].name, "y");
        assert_eq!(out.warnings.len(), 1, "{:?}", out.warnings);

        let out = lower_doc("", "").unwrap();
        assert!(out.scene.nodes.is_empty());
        assert!(
            out.warnings[0].contains("no visual scene"),
            "{}",
            out.warnings[0]
        );
    }

    #[test]
    fn an_empty_duplicate_light_gives_way_to_the_real_one() {
        let body = format!(
            r##"<library_lights><light id="l"/><light id="l"><technique_common><point><color>1 1 1</color>
            </point></technique_common></light></library_lights>{}"##,
            scene(r##"<node><instance_light url="#l"/></node>"##)
        );
        let out = lower_doc("", &body).unwrap();
        assert_eq!(out.scene.lights.len(), 1);
        assert_eq!(out.scene.lights[0].kind, LightKind::Point);
    }

    #[test]
    fn external_references_are_skipped_with_a_warning() {
        let out = lower_doc("", &scene(r##"<node id="n"><instance_node url="lib.dae#wheel"/><instance_geometry url="other.dae#g"/></node>"##)).unwrap();
        assert_eq!(out.scene.nodes.len(), 1);
        assert!(out.scene.instances.is_empty());
        assert_eq!(out.warnings.len(), 2, "{:?}", out.warnings);
    }

    #[test]
    fn targets_map_sids_to_every_copy() {
        let xml = format!(
            r##"<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1"><asset/>
            <library_nodes><node id="w"><scale>1 1 1</scale><rotate sid="spin">0 1 0 0</rotate></node></library_nodes>{}</COLLADA>"##,
            scene(
                r##"<node id="a"><translate sid="t">0 0 0</translate><instance_node url="#w"/><instance_node url="#w"/></node>"##
            )
        );
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let ctx = Ctx::new(Path::new("t.dae"), &doc).unwrap();
        let mut scene = Scene::default();
        let targets = lower(&ctx, &mut scene).unwrap();
        let spin = doc
            .descendants()
            .find(|n| n.attribute("sid") == Some("spin"))
            .unwrap();
        assert_eq!(targets.ops_of(spin.id()), [(1, 1), (2, 1)]);
        let t = doc
            .descendants()
            .find(|n| n.attribute("sid") == Some("t"))
            .unwrap();
        assert_eq!(targets.ops_of(t.id()), [(0, 0)]);
        assert!(targets.ops_of(doc.root_element().id()).is_empty());
    }
}
