//! The [`Encode`](crate::Stage::Encode) stage: the scene, its consolidated meshes and its cooked
//! textures become one [`format::Pack`].
//!
//! 1. **materials** ([`Consolidated::materials`]): the scene's materials that an instance binds to a
//!    symbol its geometry uses, in document order; a submesh whose symbol no instance binds
//!    gets the grey fallback material ([`Material::fallback`]), appended once at the end when
//!    needed. Texture references become indices into the pack's textures. Each material's
//!    features are its slots' ([`format::Material::slot_features`]), plus vertex colour when
//!    it is bound to primitives with a `COLOR` input
//!    ([`crate::consolidate::vertex_color_materials`]) and alpha test when it is opaque and
//!    its diffuse texture is a cutout ([`crate::alpha`]).
//! 2. **nodes**: copied in document order (parents before children; a parent that breaks that
//!    order is dropped with a warning, so world matrices can be computed in one pass).
//! 3. **mesh instances**: one per `<instance_geometry>` whose mesh has triangles, with one
//!    material per submesh and world-space bounds: the node's world matrix (the product of
//!    [`shadelab_format::local_matrix`] along the parent chain, with the pack's axis) applied to
//!    the mesh box by Arvo's method, which gives the exact bounds of the transformed box.
//! 4. **scene bounds, lights**: `world_aabb` is the union of the instance bounds; a point or
//!    spot light without falloff keeps radius 0, the pack's word for "no finite radius"
//!    (docs/SHADING.md: window 1, never culled, however far it stands from the scene).
//! 5. **features**: the [`format::features`] bits the materials and lights call for.
//!
//! Everything here is sequential and ordered by the scene, so the pack is deterministic.

use crate::consolidate::Consolidated;
use crate::scene::{Material, Scene, Slot};
use crate::textures::{Cooked, Usage};
use glam::{Mat4, Vec4};
use shadelab_format::{self as format, features, Aabb, LightKind, ShadingModel, NONE};

/// Bounds of `b` transformed by the affine matrix `m` (Arvo 1990): per output axis, the
/// translation plus, per input axis, the smaller and larger of the two products. Exact for the
/// transformed box, so it contains every transformed vertex.
pub fn transform_aabb(m: &Mat4, b: &Aabb) -> Aabb {
    if b.is_empty() {
        return Aabb::EMPTY;
    }
    let t = m.w_axis;
    let mut out = Aabb {
        min: [t.x, t.y, t.z],
        max: [t.x, t.y, t.z],
    };
    let cols = [m.x_axis, m.y_axis, m.z_axis];
    for i in 0..3 {
        for (j, col) in cols.iter().enumerate() {
            let a = col[i];
            let (e, f) = (a * b.min[j], a * b.max[j]);
            out.min[i] += e.min(f);
            out.max[i] += e.max(f);
        }
    }
    // -0.0 + 0.0 is 0.0: one spelling of zero in the pack.
    for v in out.min.iter_mut().chain(out.max.iter_mut()) {
        *v += 0.0;
    }
    out
}

fn slot(s: &Slot, textures: &Cooked) -> format::Slot {
    format::Slot {
        color: s.color,
        texture: s
            .texture
            .and_then(|t| textures.index.get(&(t.image, Usage::Color)).copied())
            .unwrap_or(NONE),
    }
}

/// A pack material; `vertex_color`: it draws with its meshes' vertex colours.
fn material(m: &Material, textures: &Cooked, vertex_color: bool) -> format::Material {
    let mut out = format::Material {
        name: m.id.clone(),
        model: m.model,
        emission: slot(&m.emission, textures),
        diffuse: slot(&m.diffuse, textures),
        specular: slot(&m.specular, textures),
        shininess: m.shininess,
        normal_map: m
            .normal_map
            .and_then(|t| textures.index.get(&(t.image, Usage::Normal)).copied())
            .unwrap_or(NONE),
        opacity: m.opacity,
        double_sided: m.double_sided,
        features: 0,
    };
    out.features = out.slot_features();
    if vertex_color {
        out.features |= format::material_features::VERTEX_COLOR;
    }
    let cutout = textures
        .textures
        .get(out.diffuse.texture as usize)
        .is_some_and(|t| crate::alpha::of_texture(t) == crate::alpha::AlphaKind::Cutout);
    if out.opacity >= 1.0 && cutout {
        out.features |= format::material_features::ALPHA_TEST;
    }
    out
}

/// The feature bits of a pack's materials, lights and animations.
pub fn feature_bits(pack: &format::Pack) -> u32 {
    let mut bits = 0;
    let lit = |c: [f32; 4]| c[..3].iter().any(|&v| v > 0.0);
    for m in &pack.materials {
        let mut set = |cond: bool, bit: u32| {
            if cond {
                bits |= bit;
            }
        };
        set(m.diffuse.texture != NONE, features::DIFFUSE_TEXTURE);
        set(m.specular.texture != NONE, features::SPECULAR_TEXTURE);
        set(m.emission.texture != NONE, features::EMISSION_TEXTURE);
        set(m.normal_map != NONE, features::NORMAL_MAP);
        set(
            matches!(m.model, ShadingModel::Phong | ShadingModel::Blinn)
                && (m.specular.texture != NONE || lit(m.specular.color)),
            features::SPECULAR,
        );
        set(
            m.emission.texture != NONE || lit(m.emission.color),
            features::EMISSION,
        );
        set(m.opacity < 1.0, features::TRANSPARENCY);
        set(
            m.features & format::material_features::VERTEX_COLOR != 0,
            features::VERTEX_COLOR,
        );
        set(
            m.features & format::material_features::ALPHA_TEST != 0,
            features::ALPHA_TEST,
        );
    }
    for l in &pack.lights {
        bits |= match l.kind {
            LightKind::Ambient => features::AMBIENT_LIGHT,
            LightKind::Directional => features::DIRECTIONAL_LIGHT,
            LightKind::Point => features::POINT_LIGHT,
            LightKind::Spot => features::SPOT_LIGHT,
        };
    }
    if !pack.animations.is_empty() {
        bits |= features::ANIMATION;
    }
    bits
}

/// Assembles the pack, in the steps of the module doc. `consolidated` holds the meshes
/// (`meshes[i]` is geometry `i`) and the materials the pack holds; `textures` was cooked for
/// those materials. `source_hash` is the cache key.
pub fn encode(
    scene: &Scene,
    consolidated: Consolidated,
    textures: Cooked,
    source_hash: [u8; 32],
) -> format::Pack {
    // The pack says only the file's name, so that its bytes do not depend on how the command
    // line spelled the path or where the project lives.
    let name = scene
        .source
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut warnings = Warnings {
        file: &name,
        list: renamed_warnings(scene, &textures, &name),
    };
    for w in &consolidated.warnings {
        warnings.push(w);
    }
    let meshes = consolidated.meshes;
    let mut materials = Materials::new(
        scene,
        &consolidated.materials,
        &consolidated.vertex_color_materials,
        &textures,
    );
    let (nodes, world) = nodes(scene, &mut warnings);
    let mesh_instances = mesh_instances(scene, &meshes, &world, &mut materials, &mut warnings);
    let world_aabb = mesh_instances
        .iter()
        .fold(Aabb::EMPTY, |b, i| b.union(&i.world_aabb));
    let lights = lights(scene, nodes.len(), &mut warnings);
    let cameras = cameras(scene, nodes.len(), &mut warnings);
    let animations = animations(scene, &nodes, &mut warnings);
    let mut pack = format::Pack {
        source_name: name.clone(),
        source_hash,
        cooker_version: env!("CARGO_PKG_VERSION").to_string(),
        axis: scene.axis,
        meshes,
        materials: materials.list,
        textures: textures.textures,
        nodes,
        mesh_instances,
        lights,
        cameras,
        animations,
        world_aabb,
        features: 0,
        warnings: warnings.list,
    };
    // 5. Features.
    pack.features = feature_bits(&pack);
    pack
}

/// The pack's warnings as they are collected: the scene's and the textures' first, then those
/// of the steps, each starting with the file's name.
struct Warnings<'n> {
    file: &'n str,
    list: Vec<String>,
}

impl Warnings<'_> {
    fn push(&mut self, message: impl std::fmt::Display) {
        self.list.push(format!("{}: {message}", self.file));
    }
}

/// The scene's and the textures' warnings, which start with the file as the command line
/// spelled it, with that spelling replaced by the file's `name`.
fn renamed_warnings(scene: &Scene, textures: &Cooked, name: &str) -> Vec<String> {
    let full = scene.source.display().to_string();
    scene
        .warnings
        .iter()
        .chain(&textures.warnings)
        .map(|w| match w.strip_prefix(&full) {
            Some(rest) if !full.is_empty() => format!("{name}{rest}"),
            _ => w.clone(),
        })
        .collect()
}

/// Step 1 of the module doc: the pack's materials: the used ones first, in scene order, then the
/// fallback once, when a submesh needs it ([`Materials::for_symbol`]).
struct Materials<'t> {
    list: Vec<format::Material>,
    /// Scene material → pack material (NONE for those the pack does not hold).
    pack_index: Vec<u32>,
    /// The fallback's index, once it is appended.
    fallback: u32,
    textures: &'t Cooked,
}

impl<'t> Materials<'t> {
    fn new(
        scene: &Scene,
        used: &[usize],
        vertex_color: &[usize],
        textures: &'t Cooked,
    ) -> Materials<'t> {
        let mut pack_index = vec![NONE; scene.materials.len()];
        let mut list: Vec<format::Material> = Vec::with_capacity(used.len() + 1);
        for &m in used {
            pack_index[m] = list.len() as u32;
            let colored = vertex_color.binary_search(&m).is_ok();
            list.push(material(&scene.materials[m], textures, colored));
        }
        Materials {
            list,
            pack_index,
            fallback: NONE,
            textures,
        }
    }

    /// The pack material of a submesh with `symbol` in an instance with `bindings`: the bound
    /// one, or the fallback, which uses vertex colours when a mesh that falls back to it has
    /// them (`colored`).
    fn for_symbol(&mut self, bindings: &[(String, usize)], symbol: &str, colored: bool) -> u32 {
        let bound = bindings
            .iter()
            .find(|(s, _)| *s == symbol)
            .and_then(|(_, m)| self.pack_index.get(*m).copied())
            .filter(|&m| m != NONE);
        bound.unwrap_or_else(|| {
            if self.fallback == NONE {
                self.fallback = self.list.len() as u32;
                self.list
                    .push(material(&Material::fallback(), self.textures, false));
            }
            if colored {
                self.list[self.fallback as usize].features |=
                    format::material_features::VERTEX_COLOR;
            }
            self.fallback
        })
    }
}

/// Step 2 of the module doc: the nodes, in document order, and their world matrices; a node that
/// comes before its parent is made a root.
fn nodes(scene: &Scene, warnings: &mut Warnings) -> (Vec<format::Node>, Vec<Mat4>) {
    let mut nodes = scene.nodes.clone();
    let mut world: Vec<Mat4> = Vec::with_capacity(nodes.len());
    for (i, node) in nodes.iter_mut().enumerate() {
        if node.parent != NONE && node.parent as usize >= i {
            warnings.push(format_args!(
                "node \"{}\" comes before its parent {}; it is made a root",
                node.name, node.parent
            ));
            node.parent = NONE;
        }
        let local = format::local_matrix(&scene.axis, &node.ops);
        world.push(match node.parent {
            NONE => local,
            p => world[p as usize] * local,
        });
    }
    (nodes, world)
}

/// Step 3 of the module doc: one mesh instance per scene instance whose mesh has triangles, with a
/// material per submesh and world-space bounds.
fn mesh_instances(
    scene: &Scene,
    meshes: &[format::Mesh],
    world: &[Mat4],
    materials: &mut Materials,
    warnings: &mut Warnings,
) -> Vec<format::MeshInstance> {
    let mut out = Vec::with_capacity(scene.instances.len());
    let mut empty_warned = vec![false; meshes.len()];
    for inst in &scene.instances {
        let (Some(mesh), Some(w)) = (meshes.get(inst.geometry), world.get(inst.node as usize))
        else {
            warnings.push(format_args!(
                "an instance names geometry {} at node {}, which do not exist; skipped",
                inst.geometry, inst.node
            ));
            continue;
        };
        if mesh.submeshes.is_empty() {
            if !std::mem::replace(&mut empty_warned[inst.geometry], true) {
                warnings.push(format_args!(
                    "geometry \"{}\" has no triangles left after consolidation; its instances are skipped",
                    mesh.name
                ));
            }
            continue;
        }
        let submesh_materials = mesh
            .submeshes
            .iter()
            .map(|s| {
                materials.for_symbol(&inst.bindings, &s.material_symbol, mesh.colors.is_some())
            })
            .collect();
        out.push(format::MeshInstance {
            node: inst.node,
            mesh: inst.geometry as u32,
            materials: submesh_materials,
            world_aabb: transform_aabb(w, &mesh.aabb),
        });
    }
    out
}

/// Whether node `n` exists; a warning that skips the `what` named `name` when it does not.
fn node_ok(n: u32, nodes: usize, what: &str, name: &str, warnings: &mut Warnings) -> bool {
    let ok = (n as usize) < nodes;
    if !ok {
        warnings.push(format_args!(
            "{what} \"{name}\" names node {n}, which does not exist; skipped"
        ));
    }
    ok
}

/// Step 4 of the module doc: the lights at existing nodes; a radius that is not finite and
/// positive becomes 0 (no finite radius).
fn lights(scene: &Scene, nodes: usize, warnings: &mut Warnings) -> Vec<format::Light> {
    let mut out = Vec::with_capacity(scene.lights.len());
    for l in &scene.lights {
        if !node_ok(l.node, nodes, "light", &l.name, warnings) {
            continue;
        }
        let mut l = l.clone();
        if !(l.radius.is_finite() && l.radius > 0.0) {
            l.radius = 0.0;
        }
        out.push(l);
    }
    out
}

/// The cameras at existing nodes.
fn cameras(scene: &Scene, nodes: usize, warnings: &mut Warnings) -> Vec<format::Camera> {
    let mut out = Vec::with_capacity(scene.cameras.len());
    for c in &scene.cameras {
        if node_ok(c.node, nodes, "camera", &c.name, warnings) {
            out.push(c.clone());
        }
    }
    out
}

/// The animation channels whose op exists.
fn animations(
    scene: &Scene,
    nodes: &[format::Node],
    warnings: &mut Warnings,
) -> Vec<format::AnimationChannel> {
    let mut out = Vec::with_capacity(scene.animations.len());
    for a in &scene.animations {
        let op_ok = nodes
            .get(a.node as usize)
            .is_some_and(|n| (a.op as usize) < n.ops.len());
        if op_ok {
            out.push(a.clone());
        } else {
            warnings.push(format_args!(
                "an animation channel targets op {} of node {}, which does not exist; skipped",
                a.op, a.node
            ));
        }
    }
    out
}

/// The world matrix of every node of a pack (rest pose), for tests and tools.
pub fn world_matrices(pack: &format::Pack) -> Vec<Mat4> {
    let mut out: Vec<Mat4> = Vec::with_capacity(pack.nodes.len());
    for n in &pack.nodes {
        let local = format::local_matrix(&pack.axis, &n.ops);
        let parent = out
            .get(n.parent as usize)
            .copied()
            .unwrap_or(Mat4::IDENTITY);
        out.push(parent * local);
    }
    out
}

/// `p` transformed by `m` as a point.
pub fn transform_point(m: &Mat4, p: [f32; 3]) -> [f32; 3] {
    let v = *m * Vec4::new(p[0], p[1], p[2], 1.0);
    [v.x, v.y, v.z]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::consolidate::consolidate;
    use crate::scene::{Geometry, Instance, Part, TextureRef};
    use shadelab_format::{Light, Node, TransformOp};

    fn quad(symbol: &str) -> Part {
        Part {
            material_symbol: symbol.into(),
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            normals: Some(vec![[0.0, 0.0, 1.0]; 4]),
            uvs: None,
            colors: None,
            indices: vec![0, 1, 2, 0, 2, 3],
        }
    }

    fn node(name: &str, parent: u32, ops: Vec<TransformOp>) -> Node {
        Node {
            name: name.into(),
            parent,
            ops,
        }
    }

    fn light(kind: LightKind, radius: f32) -> Light {
        Light {
            name: "l".into(),
            node: 0,
            kind,
            color: [1.0; 3],
            constant_attenuation: 1.0,
            linear_attenuation: 0.0,
            quadratic_attenuation: 0.0,
            falloff_angle: 45.0,
            falloff_exponent: 0.0,
            radius,
            direction: [0.0, 0.0, -1.0],
        }
    }

    fn scene() -> Scene {
        let red = Material {
            id: "red".into(),
            model: ShadingModel::Phong,
            specular: Slot {
                color: [0.5, 0.5, 0.5, 1.0],
                texture: None,
            },
            ..Material::fallback()
        };
        let unused = Material {
            id: "unused".into(),
            diffuse: Slot {
                color: [1.0; 4],
                texture: Some(TextureRef { image: 0 }),
            },
            ..Material::fallback()
        };
        Scene {
            source: "dir/s.dae".into(),
            axis: format::IDENTITY,
            unit: 1.0,
            geometries: vec![Geometry {
                id: "two".into(),
                parts: vec![quad("a"), quad("b")],
            }],
            materials: vec![unused, red],
            nodes: vec![
                node("root", NONE, vec![TransformOp::Translate([10.0, 0.0, 0.0])]),
                node("child", 0, vec![TransformOp::Rotate([0.0, 0.0, 1.0, 90.0])]),
            ],
            instances: vec![
                Instance {
                    node: 1,
                    geometry: 0,
                    bindings: vec![("a".into(), 1)],
                },
                Instance {
                    node: 0,
                    geometry: 0,
                    bindings: vec![],
                },
            ],
            lights: vec![
                light(LightKind::Point, 0.0),
                light(LightKind::Spot, 3.0),
                light(LightKind::Ambient, 0.0),
            ],
            ..Scene::default()
        }
    }

    fn pack_of(scene: &Scene) -> format::Pack {
        let mut scene = scene.clone();
        let consolidated = consolidate(&mut scene, Default::default()).unwrap();
        encode(&scene, consolidated, Cooked::default(), [1; 32])
    }

    #[test]
    fn materials_bound_and_default_appended_once() {
        let p = pack_of(&scene());
        // Only "red" is bound; "unused" is left out; the default comes once, at the end.
        let names: Vec<&str> = p.materials.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, vec!["red", "default"]);
        assert_eq!(p.mesh_instances.len(), 2);
        assert_eq!(p.mesh_instances[0].materials, vec![0, 1]);
        assert_eq!(p.mesh_instances[1].materials, vec![1, 1]);
        assert_eq!(p.source_name, "s.dae");
        assert_eq!(p.source_hash, [1; 32]);
    }

    #[test]
    fn instance_bounds_follow_the_parent_chain() {
        let p = pack_of(&scene());
        // child: translate(10,0,0) · rotZ(90°): the unit quad [0,1]² goes to x ∈ [9, 10], y ∈ [0, 1].
        let b = p.mesh_instances[0].world_aabb;
        for (got, want) in b.min.iter().zip([9.0, 0.0, 0.0]) {
            assert!((got - want).abs() < 1e-6, "{b:?}");
        }
        for (got, want) in b.max.iter().zip([10.0, 1.0, 0.0]) {
            assert!((got - want).abs() < 1e-6, "{b:?}");
        }
        assert_eq!(
            p.mesh_instances[1].world_aabb,
            Aabb {
                min: [10.0, 0.0, 0.0],
                max: [11.0, 1.0, 0.0]
            }
        );
        let w = p.world_aabb;
        assert!((w.min[0] - 9.0).abs() < 1e-6 && w.max[0] == 11.0 && w.max[1] == 1.0);
    }

    #[test]
    fn axis_conversion_applies_to_node_transforms() {
        // Z_UP at 0.01 m per unit: the translation (0, 0, 100) in the file is 1 m up (+Y).
        let mut s = scene();
        s.axis = [
            1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ]
        .map(|v| v * 0.01);
        s.axis[15] = 1.0;
        s.nodes[0].ops = vec![TransformOp::Translate([0.0, 0.0, 100.0])];
        s.instances.truncate(0);
        s.instances.push(Instance {
            node: 0,
            geometry: 0,
            bindings: vec![],
        });
        let p = pack_of(&s);
        let b = p.mesh_instances[0].world_aabb;
        assert!(
            (b.min[1] - 1.0).abs() < 1e-6 && (b.max[1] - 2.0).abs() < 1e-6,
            "{b:?}"
        );
    }

    #[test]
    fn arvo_contains_every_transformed_corner() {
        let m = Mat4::from_scale_rotation_translation(
            glam::Vec3::new(2.0, -1.0, 0.5),
            glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0),
            glam::Vec3::new(5.0, -3.0, 7.0),
        );
        let b = Aabb {
            min: [-1.0, 0.0, 2.0],
            max: [3.0, 4.0, 2.5],
        };
        let t = transform_aabb(&m, &b);
        let mut exact = Aabb::EMPTY;
        for k in 0..8 {
            let c = [
                if k & 1 == 0 { b.min[0] } else { b.max[0] },
                if k & 2 == 0 { b.min[1] } else { b.max[1] },
                if k & 4 == 0 { b.min[2] } else { b.max[2] },
            ];
            exact.extend(transform_point(&m, c));
        }
        for i in 0..3 {
            assert!(
                (t.min[i] - exact.min[i]).abs() < 1e-5 && (t.max[i] - exact.max[i]).abs() < 1e-5
            );
        }
        assert!(transform_aabb(&m, &Aabb::EMPTY).is_empty());
    }

    #[test]
    fn lights_without_falloff_keep_no_finite_radius() {
        let p = pack_of(&scene());
        assert!(p.world_aabb.diagonal() > 2.0);
        assert_eq!(
            p.lights[0].radius, 0.0,
            "no falloff: no finite radius, not the diagonal"
        );
        assert_eq!(p.lights[1].radius, 3.0);
        assert_eq!(p.lights[2].radius, 0.0, "ambient lights have no volume");
        // A radius that is not finite is written as 0 too.
        let mut s = scene();
        s.lights[1].radius = f32::INFINITY;
        assert_eq!(pack_of(&s).lights[1].radius, 0.0);
    }

    #[test]
    fn features_and_node_order() {
        let p = pack_of(&scene());
        assert_eq!(
            p.features,
            features::SPECULAR
                | features::POINT_LIGHT
                | features::SPOT_LIGHT
                | features::AMBIENT_LIGHT
        );
        let mut s = scene();
        s.nodes[0].parent = 1; // a parent after its child
        let p = pack_of(&s);
        assert_eq!(p.nodes[0].parent, NONE);
        assert!(p.warnings.iter().any(|w| w.contains("before its parent")));
        for (i, n) in p.nodes.iter().enumerate() {
            assert!(n.parent == NONE || (n.parent as usize) < i);
        }
    }

    #[test]
    fn deterministic() {
        let a = format::to_bytes(&pack_of(&scene())).unwrap();
        let b = format::to_bytes(&pack_of(&scene())).unwrap();
        assert_eq!(a, b);
    }
}
