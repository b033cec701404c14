//! The scene as the player animates it: nodes with world transforms, mesh instances, materials,
//! lights and cameras, read once from a validated pack (the cost follows the object count; bulk
//! data stays in the map).
//!
//! Each frame [`Scene::update`] samples the animation channels at a time (linear or step between
//! keys, looping over the longest channel), rebuilds the local matrix of every animated node from
//! its transform stack (`shadelab_format::local_matrix`, source frame converted by the pack's
//! axis), and composes world matrices parent first in **f64**, so positions 100 km from the
//! origin keep millimetres. Instance boxes and lights follow in world space.
//!
//! The GPU view of materials and lights ([`GpuMaterial`], [`GpuLight`]) is defined here, next
//! to the data it comes from; its WGSL twin is `shaders/scene.inc.wgsl` and
//! `shaders/lighting.inc.wgsl`.

use glam::{DMat4, DVec3, Mat4, Vec3};
use shadelab_format::material_features;
use shadelab_format::{
    self as format, ArchivedLightKind, ArchivedPack, ArchivedProjection, ArchivedShadingModel,
    ArchivedTransformOp, TransformOp, NONE,
};

use crate::camera::{self, Lens, View};
use crate::cull::Bounds;

/// Light kinds, with the numbers the shaders use (`LIGHT_*` constants generated from these).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum LightKind {
    Ambient = 0,
    Directional = 1,
    Point = 2,
    Spot = 3,
}

/// A light as the pack describes it (node-local direction).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneLight {
    pub name: String,
    pub node: Option<usize>,
    pub kind: LightKind,
    pub color: Vec3,
    pub kc: f32,
    pub kl: f32,
    pub kq: f32,
    /// Full cone angle θ, degrees.
    pub falloff_angle: f32,
    pub falloff_exponent: f32,
    /// Radius of the light's volume in metres; 0 means unbounded (no window, never culled).
    pub radius: f32,
    pub local_direction: Vec3,
    /// Position in its node's frame (the world's without a node). A pack's lights sit at
    /// their node's origin; generated lights (`player bench`) have no node and a position.
    pub position: DVec3,
}

/// A light placed in the world this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldLight {
    pub kind: LightKind,
    pub position: DVec3,
    /// Unit direction the light shines in (spot and directional).
    pub direction: DVec3,
    pub color: Vec3,
    pub kc: f32,
    pub kl: f32,
    pub kq: f32,
    /// 0 = unbounded.
    pub radius: f32,
    /// cos(θ/2) and cos(0.9·θ/2) (docs/SHADING.md).
    pub cos_outer: f32,
    pub cos_inner: f32,
    /// 1 − cos(θ/2) and 1 − cos(0.9·θ/2), from half-angle sines (2·sin²(θ/4)) in f64, so that
    /// the narrowest cones keep their edges in f32.
    pub vers_outer: f32,
    pub vers_inner: f32,
    pub falloff_exponent: f32,
}

/// A camera of the pack.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneCamera {
    pub name: String,
    pub node: Option<usize>,
    pub projection: format::Projection,
    pub znear: f32,
    pub zfar: f32,
    pub forward: Vec3,
    pub up: Vec3,
}

/// A range of a mesh's indices drawn with one material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneSubmesh {
    pub first_index: u32,
    pub index_count: u32,
}

/// What the player needs to know of a mesh on the CPU.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMesh {
    pub name: String,
    pub vertex_count: u32,
    pub index_count: u32,
    pub has_uvs: bool,
    pub has_tangents: bool,
    /// The mesh has a vertex-colour stream.
    pub has_colors: bool,
    pub submeshes: Vec<SceneSubmesh>,
    pub bounds: Bounds,
}

/// A mesh placed by a node.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneInstance {
    pub node: usize,
    pub mesh: usize,
    /// Material per submesh.
    pub materials: Vec<u32>,
    /// World bounds this frame.
    pub bounds: Bounds,
}

/// A material slot: linear colour or texture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneSlot {
    pub color: [f32; 4],
    pub texture: Option<u32>,
}

/// A material resolved to docs/SHADING.md's terms (constant and lambert already zero the terms their
/// model does not have).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMaterial {
    pub name: String,
    pub diffuse: SceneSlot,
    pub specular: SceneSlot,
    pub emission: SceneSlot,
    pub shininess: f32,
    pub normal_map: Option<u32>,
    pub opacity: f32,
    pub double_sided: bool,
    /// Multiplies m_d (and, when transparent, the opacity) by the mesh's vertex colours
    /// (`material_features::VERTEX_COLOR`).
    pub vertex_color: bool,
    /// Discards fragments whose diffuse-texture alpha is below `ALPHA_CUTOFF`
    /// (`material_features::ALPHA_TEST`; only with a diffuse texture, never when
    /// transparent).
    pub alpha_test: bool,
}

impl SceneMaterial {
    pub fn is_transparent(&self) -> bool {
        self.opacity < 1.0
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Channel {
    node: usize,
    op: usize,
    element: Option<usize>,
    times: Vec<f32>,
    values: Vec<f32>,
    stride: usize,
    step: bool,
}

#[derive(Debug, Clone, PartialEq)]
struct SceneNode {
    parent: Option<usize>,
    ops: Vec<TransformOp>,
    /// Local matrix of the rest pose (pack frame).
    rest: DMat4,
    animated: bool,
}

/// The scene of one pack.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub name: String,
    axis: [f32; 16],
    nodes: Vec<SceneNode>,
    /// World matrix of each node this frame.
    pub world: Vec<DMat4>,
    channels: Vec<Channel>,
    /// Length of the animation loop in seconds (0 without animation).
    pub duration: f32,
    pub meshes: Vec<SceneMesh>,
    pub instances: Vec<SceneInstance>,
    pub materials: Vec<SceneMaterial>,
    pub lights: Vec<SceneLight>,
    /// Lights in world space this frame (same order as `lights`).
    pub world_lights: Vec<WorldLight>,
    pub cameras: Vec<SceneCamera>,
    /// Σ of the ambient lights' colours.
    pub ambient: Vec3,
    /// Bounds of the pack (rest pose).
    pub bounds: Bounds,
    /// `shadelab_format::features` bits.
    pub features: u32,
    /// Whether a scene without point, spot or directional light gets docs/SHADING.md's
    /// headlight (on by default; `--no-headlight` turns it off). See [`Scene::has_headlight`].
    pub headlight: bool,
}

/// The headlight's ambient when the scene's own is black (docs/SHADING.md).
pub const HEADLIGHT_AMBIENT: f32 = 0.1;

fn f3(a: &[rkyv::rend::f32_le; 3]) -> [f32; 3] {
    a.map(|v| v.to_native())
}

/// The owned op of an archived one.
pub fn op_from_archived(op: &ArchivedTransformOp) -> TransformOp {
    match op {
        ArchivedTransformOp::Translate(v) => TransformOp::Translate(f3(v)),
        ArchivedTransformOp::Rotate(v) => TransformOp::Rotate(v.map(|x| x.to_native())),
        ArchivedTransformOp::Scale(v) => TransformOp::Scale(f3(v)),
        ArchivedTransformOp::Matrix(v) => TransformOp::Matrix(v.map(|x| x.to_native())),
        ArchivedTransformOp::Lookat(v) => TransformOp::Lookat(v.map(|x| x.to_native())),
        ArchivedTransformOp::Skew(v) => TransformOp::Skew(v.map(|x| x.to_native())),
    }
}

fn op_values(op: &mut TransformOp) -> &mut [f32] {
    match op {
        TransformOp::Translate(v) | TransformOp::Scale(v) => v,
        TransformOp::Rotate(v) => v,
        TransformOp::Matrix(v) => v,
        TransformOp::Lookat(v) => v,
        TransformOp::Skew(v) => v,
    }
}

fn node_index(i: u32, len: usize) -> Option<usize> {
    (i != NONE && (i as usize) < len).then_some(i as usize)
}

fn slot(s: &format::ArchivedSlot, enabled: bool) -> SceneSlot {
    let color = s.color.map(|v| v.to_native());
    let texture = s.texture.to_native();
    if enabled {
        SceneSlot {
            color,
            texture: (texture != NONE).then_some(texture),
        }
    } else {
        SceneSlot {
            color: [0.0, 0.0, 0.0, color[3]],
            texture: None,
        }
    }
}

fn finite_or(v: f32, d: f32) -> f32 {
    if v.is_finite() {
        v
    } else {
        d
    }
}

/// A matrix with every element finite (non-finite input becomes the identity).
fn finite_matrix(m: Mat4) -> DMat4 {
    if m.is_finite() {
        m.as_dmat4()
    } else {
        DMat4::IDENTITY
    }
}

/// Step 1 of [`Scene::from_pack`]: nodes (a parent must come earlier) and their rest pose.
fn read_nodes(pack: &ArchivedPack, axis: &[f32; 16]) -> Vec<SceneNode> {
    let n_nodes = pack.nodes.len();
    pack.nodes
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let ops: Vec<TransformOp> = n.ops.iter().map(op_from_archived).collect();
            SceneNode {
                parent: node_index(n.parent.to_native(), i.min(n_nodes)),
                rest: finite_matrix(format::local_matrix(axis, &ops)),
                ops,
                animated: false,
            }
        })
        .collect()
}

/// Step 2 of [`Scene::from_pack`]: the channels that target an existing op with consistent
/// keys (others are dropped), marking their nodes animated, and the loop's length.
fn read_channels(pack: &ArchivedPack, nodes: &mut [SceneNode]) -> (Vec<Channel>, f32) {
    let mut channels = Vec::new();
    let mut duration = 0.0f32;
    for a in pack.animations.iter() {
        let Some(node) = node_index(a.node.to_native(), nodes.len()) else {
            continue;
        };
        let op = a.op.to_native() as usize;
        if op >= nodes[node].ops.len() || a.times.is_empty() {
            continue;
        }
        let stride = a.stride.to_native() as usize;
        if stride == 0 || a.values.len() != a.times.len() * stride {
            continue;
        }
        let times: Vec<f32> = a
            .times
            .iter()
            .map(|t| finite_or(t.to_native(), 0.0))
            .collect();
        let element = a.element.to_native();
        duration = duration.max(times.last().copied().unwrap_or(0.0));
        nodes[node].animated = true;
        channels.push(Channel {
            node,
            op,
            element: (element != NONE).then_some(element as usize),
            times,
            values: a
                .values
                .iter()
                .map(|v| finite_or(v.to_native(), 0.0))
                .collect(),
            stride,
            step: a.step,
        });
    }
    (channels, duration)
}

/// Step 3 of [`Scene::from_pack`]: a mesh's streams, submeshes and bounds.
fn read_mesh(m: &format::ArchivedMesh) -> SceneMesh {
    SceneMesh {
        name: m.name.as_str().to_string(),
        vertex_count: m.vertex_count.to_native(),
        index_count: m.index_count.to_native(),
        has_uvs: m.uvs.is_some(),
        has_tangents: m.tangents.is_some(),
        has_colors: m.colors.is_some(),
        submeshes: m
            .submeshes
            .iter()
            .map(|s| SceneSubmesh {
                first_index: s.first_index.to_native(),
                index_count: s.index_count.to_native(),
            })
            .collect(),
        bounds: Bounds::from_f32(
            m.aabb.min.map(|v| v.to_native()),
            m.aabb.max.map(|v| v.to_native()),
        ),
    }
}

/// Step 3 of [`Scene::from_pack`]: the instances whose node and mesh exist.
fn read_instances(pack: &ArchivedPack, nodes: usize, meshes: usize) -> Vec<SceneInstance> {
    pack.mesh_instances
        .iter()
        .filter_map(|inst| {
            let (Some(node), Some(mesh)) = (
                node_index(inst.node.to_native(), nodes),
                node_index(inst.mesh.to_native(), meshes),
            ) else {
                return None;
            };
            Some(SceneInstance {
                node,
                mesh,
                materials: inst.materials.iter().map(|m| m.to_native()).collect(),
                bounds: Bounds::EMPTY,
            })
        })
        .collect()
}

/// Step 4 of [`Scene::from_pack`]: a material, with the slots its shading model has.
fn read_material(m: &format::ArchivedMaterial) -> SceneMaterial {
    let (diffuse, specular) = match m.model {
        ArchivedShadingModel::Constant => (false, false),
        ArchivedShadingModel::Lambert => (true, false),
        ArchivedShadingModel::Phong | ArchivedShadingModel::Blinn => (true, true),
    };
    let normal_map = m.normal_map.to_native();
    let features = m.features.to_native();
    let diffuse_slot = slot(&m.diffuse, diffuse);
    let opacity = finite_or(m.opacity.to_native(), 1.0).clamp(0.0, 1.0);
    SceneMaterial {
        name: m.name.as_str().to_string(),
        diffuse: diffuse_slot,
        specular: slot(&m.specular, specular),
        emission: slot(&m.emission, true),
        shininess: finite_or(m.shininess.to_native(), 0.0),
        normal_map: (normal_map != NONE && diffuse).then_some(normal_map),
        opacity,
        double_sided: m.double_sided,
        vertex_color: diffuse && features & material_features::VERTEX_COLOR != 0,
        alpha_test: features & material_features::ALPHA_TEST != 0
            && diffuse_slot.texture.is_some()
            && opacity >= 1.0,
    }
}

/// Step 5 of [`Scene::from_pack`]: a light, non-finite values replaced by their defaults.
fn read_light(l: &format::ArchivedLight, nodes: usize) -> SceneLight {
    let kind = match l.kind {
        ArchivedLightKind::Ambient => LightKind::Ambient,
        ArchivedLightKind::Directional => LightKind::Directional,
        ArchivedLightKind::Point => LightKind::Point,
        ArchivedLightKind::Spot => LightKind::Spot,
    };
    let color = Vec3::from(f3(&l.color));
    let color = if color.is_finite() { color } else { Vec3::ZERO };
    // docs/SHADING.md: a light without falloff (kl = kq = 0) has no finite radius; the pack
    // writes 0 for it (+∞ is read the same way). 0 leaves it unbounded: window 1, never culled.
    let radius = l.radius.to_native();
    let radius = if radius.is_finite() && radius > 0.0 {
        radius
    } else {
        0.0
    };
    SceneLight {
        name: l.name.as_str().to_string(),
        node: node_index(l.node.to_native(), nodes),
        kind,
        color,
        kc: finite_or(l.constant_attenuation.to_native(), 1.0),
        kl: finite_or(l.linear_attenuation.to_native(), 0.0),
        kq: finite_or(l.quadratic_attenuation.to_native(), 0.0),
        falloff_angle: finite_or(l.falloff_angle.to_native(), 180.0),
        falloff_exponent: finite_or(l.falloff_exponent.to_native(), 0.0),
        radius,
        local_direction: Vec3::from(f3(&l.direction)),
        position: DVec3::ZERO,
    }
}

/// Step 6 of [`Scene::from_pack`]: a camera.
fn read_camera(c: &format::ArchivedCamera, nodes: usize) -> SceneCamera {
    SceneCamera {
        name: c.name.as_str().to_string(),
        node: node_index(c.node.to_native(), nodes),
        projection: match &c.projection {
            ArchivedProjection::Perspective { yfov, xfov, aspect } => {
                format::Projection::Perspective {
                    yfov: yfov.as_ref().map(|v| v.to_native()),
                    xfov: xfov.as_ref().map(|v| v.to_native()),
                    aspect: aspect.as_ref().map(|v| v.to_native()),
                }
            }
            ArchivedProjection::Orthographic { xmag, ymag, aspect } => {
                format::Projection::Orthographic {
                    xmag: xmag.as_ref().map(|v| v.to_native()),
                    ymag: ymag.as_ref().map(|v| v.to_native()),
                    aspect: aspect.as_ref().map(|v| v.to_native()),
                }
            }
        },
        znear: c.znear.to_native(),
        zfar: c.zfar.to_native(),
        forward: Vec3::from(f3(&c.forward)),
        up: Vec3::from(f3(&c.up)),
    }
}

impl Scene {
    /// Reads the scene of a pack that `crate::pack::check_references` accepted (indices out of
    /// range are ignored here rather than trusted, so this never panics either way), in order:
    ///
    /// 1. the nodes and their rest pose;
    /// 2. the animation channels (marking their nodes animated) and the loop's length;
    /// 3. the meshes, then their instances;
    /// 4. the materials;
    /// 5. the lights (docs/SHADING.md's radius rule) and the ambient sum;
    /// 6. the cameras;
    ///
    /// then poses it at time 0.
    pub fn from_pack(pack: &ArchivedPack) -> Scene {
        let axis = pack.axis.map(|v| v.to_native());
        let mut nodes = read_nodes(pack, &axis);
        let (channels, duration) = read_channels(pack, &mut nodes);
        let meshes: Vec<SceneMesh> = pack.meshes.iter().map(read_mesh).collect();
        let instances = read_instances(pack, nodes.len(), meshes.len());
        let materials = pack.materials.iter().map(read_material).collect();
        let bounds = Bounds::from_f32(
            pack.world_aabb.min.map(|v| v.to_native()),
            pack.world_aabb.max.map(|v| v.to_native()),
        );
        let lights: Vec<SceneLight> = pack
            .lights
            .iter()
            .map(|l| read_light(l, nodes.len()))
            .collect();
        let ambient = lights
            .iter()
            .filter(|l| l.kind == LightKind::Ambient)
            .fold(Vec3::ZERO, |sum, l| sum + l.color);
        let cameras = pack
            .cameras
            .iter()
            .map(|c| read_camera(c, nodes.len()))
            .collect();
        let mut scene = Scene {
            name: pack.source_name.as_str().to_string(),
            axis,
            world: vec![DMat4::IDENTITY; nodes.len()],
            nodes,
            channels,
            duration,
            meshes,
            instances,
            materials,
            lights,
            world_lights: Vec::new(),
            cameras,
            ambient,
            bounds,
            features: pack.features.to_native(),
            headlight: true,
        };
        scene.update(0.0);
        scene
    }

    /// True when the headlight is on: [`headlight`](Self::headlight) is allowed and the scene
    /// has no point, spot or directional light of its own (docs/SHADING.md, "The headlight").
    pub fn has_headlight(&self) -> bool {
        self.headlight && !self.lights.iter().any(|l| l.kind != LightKind::Ambient)
    }

    /// The ambient the shaders use: the scene's, or [`HEADLIGHT_AMBIENT`] in every channel when
    /// the headlight is on and the scene's ambient is black.
    pub fn shading_ambient(&self) -> Vec3 {
        if self.has_headlight() && self.ambient.max_element() <= 0.0 {
            Vec3::splat(HEADLIGHT_AMBIENT)
        } else {
            self.ambient
        }
    }

    /// The headlight of `view` when it is on: a white directional light shining along the
    /// view direction.
    pub fn headlight_for(&self, view: &View) -> Option<WorldLight> {
        self.has_headlight().then(|| WorldLight {
            kind: LightKind::Directional,
            position: view.eye,
            direction: view.forward(),
            color: Vec3::ONE,
            kc: 1.0,
            kl: 0.0,
            kq: 0.0,
            radius: 0.0,
            cos_outer: -1.0,
            cos_inner: -1.0,
            vers_outer: 2.0,
            vers_inner: 2.0,
            falloff_exponent: 0.0,
        })
    }

    /// True when the scene has animation channels.
    pub fn is_animated(&self) -> bool {
        !self.channels.is_empty()
    }

    /// Samples the animation at `time` seconds (looping) and recomputes world transforms,
    /// instance bounds and world lights.
    pub fn update(&mut self, time: f64) {
        let t = if self.duration > 0.0 && time.is_finite() {
            time.rem_euclid(self.duration as f64) as f32
        } else {
            0.0
        };
        // Animated nodes: start from the rest stack, apply every channel, rebuild the matrix.
        let mut locals: Vec<DMat4> = self.nodes.iter().map(|n| n.rest).collect();
        if !self.channels.is_empty() {
            let mut stacks: Vec<Option<Vec<TransformOp>>> = self
                .nodes
                .iter()
                .map(|n| n.animated.then(|| n.ops.clone()))
                .collect();
            for c in &self.channels {
                let Some(Some(ops)) = stacks.get_mut(c.node) else {
                    continue;
                };
                let Some(op) = ops.get_mut(c.op) else {
                    continue;
                };
                let target = op_values(op);
                let mut value = [0f32; 16];
                let n = c.stride.min(16);
                sample(c, t, &mut value[..n]);
                match c.element {
                    Some(e) => {
                        if let Some(dst) = target.get_mut(e) {
                            *dst = value[0];
                        }
                    }
                    None => {
                        for (dst, v) in target.iter_mut().zip(&value[..n]) {
                            *dst = *v;
                        }
                    }
                }
            }
            for (i, ops) in stacks.iter().enumerate() {
                if let (Some(ops), Some(l)) = (ops, locals.get_mut(i)) {
                    *l = finite_matrix(format::local_matrix(&self.axis, ops));
                }
            }
        }
        // Parents come before children (checked), so one pass in order composes them all.
        for (i, (node, local)) in self.nodes.iter().zip(locals).enumerate() {
            let parent = node.parent.filter(|p| *p < i).map(|p| self.world[p]);
            self.world[i] = match parent {
                Some(pw) => pw * local,
                None => local,
            };
        }
        for inst in &mut self.instances {
            let mesh = &self.meshes[inst.mesh];
            inst.bounds = mesh.bounds.transformed(&self.world[inst.node]);
        }
        self.place_lights();
    }

    /// Recomputes [`world_lights`](Self::world_lights) from the lights and the nodes' world
    /// transforms of the last [`update`](Self::update) (lights moved by the caller between
    /// updates, as `player bench --animate` moves them, need only this).
    pub fn place_lights(&mut self) {
        self.world_lights = self
            .lights
            .iter()
            .map(|l| {
                let m = l.node.map(|n| self.world[n]).unwrap_or(DMat4::IDENTITY);
                let direction = m
                    .transform_vector3(l.local_direction.as_dvec3())
                    .try_normalize()
                    .unwrap_or(DVec3::NEG_Z);
                let half = (0.5 * l.falloff_angle.clamp(0.0, 360.0) as f64).to_radians();
                let vers = |a: f64| (2.0 * (0.5 * a).sin().powi(2)) as f32;
                WorldLight {
                    kind: l.kind,
                    position: m.transform_point3(l.position),
                    direction,
                    color: l.color,
                    kc: l.kc,
                    kl: l.kl,
                    kq: l.kq,
                    radius: l.radius,
                    cos_outer: half.cos() as f32,
                    cos_inner: (0.9 * half).cos() as f32,
                    vers_outer: vers(half),
                    vers_inner: vers(0.9 * half),
                    falloff_exponent: l.falloff_exponent,
                }
            })
            .collect();
    }

    /// Scene camera `index` (document order) as a view for a viewport of `aspect`; `None` when
    /// there is no such camera.
    pub fn camera_view(&self, index: usize, aspect: f32) -> Option<View> {
        let c = self.cameras.get(index)?;
        let m = c.node.map(|n| self.world[n]).unwrap_or(DMat4::IDENTITY);
        let eye = m.transform_point3(DVec3::ZERO);
        let forward = m.transform_vector3(c.forward.as_dvec3());
        let up = m.transform_vector3(c.up.as_dvec3());
        let lens = match c.projection {
            format::Projection::Perspective {
                yfov,
                xfov,
                aspect: a,
            } => Lens::Perspective {
                yfov: camera::collada_yfov(yfov, xfov, a, aspect),
            },
            format::Projection::Orthographic {
                xmag,
                ymag,
                aspect: a,
            } => Lens::Orthographic {
                half_height: camera::collada_half_height(xmag, ymag, a, aspect),
            },
        };
        let near = if c.znear.is_finite() && c.znear > 0.0 {
            c.znear
        } else {
            0.01
        };
        let far = (c.zfar.is_finite() && c.zfar > near).then_some(c.zfar);
        Some(View {
            eye,
            rotation: camera::look_rotation(forward, up),
            lens,
            near,
            // Perspective views use an infinite far plane (reversed Z keeps the precision);
            // orthographic ones need the file's far plane.
            far: match lens {
                Lens::Perspective { .. } => None,
                Lens::Orthographic { .. } => far,
            },
        })
    }

    /// Camera `index` when the pack has it, else camera 0, else a view framing the bounds.
    pub fn view_or_default(&self, index: usize, aspect: f32) -> View {
        self.camera_view(index, aspect)
            .or_else(|| self.camera_view(0, aspect))
            .unwrap_or_else(|| self.framing_view(aspect))
    }

    /// A view framing the scene's bounds (the pack's, else the instances' this frame).
    pub fn framing_view(&self, aspect: f32) -> View {
        let mut b = self.bounds;
        if b.is_empty() {
            b = self
                .instances
                .iter()
                .fold(Bounds::EMPTY, |acc, i| acc.union(&i.bounds));
        }
        View::framing(b.min, b.max, aspect)
    }

    /// Current bounds of all instances.
    pub fn instance_bounds(&self) -> Bounds {
        self.instances
            .iter()
            .fold(Bounds::EMPTY, |acc, i| acc.union(&i.bounds))
    }
}

/// Samples a channel at `t` into `out` (`stride` values): linear between keys, or the previous
/// key for step channels; clamped to the first and last key.
fn sample(c: &Channel, t: f32, out: &mut [f32]) {
    let n = out.len();
    let key = |k: usize, j: usize| c.values.get(k * c.stride + j).copied().unwrap_or(0.0);
    let last = c.times.len().saturating_sub(1);
    // First key whose time is > t.
    let hi = c.times.partition_point(|&k| k <= t);
    if hi == 0 || last == 0 {
        let k = if hi == 0 { 0 } else { last };
        for (j, o) in out.iter_mut().enumerate().take(n) {
            *o = key(k, j);
        }
        return;
    }
    if hi > last {
        for (j, o) in out.iter_mut().enumerate() {
            *o = key(last, j);
        }
        return;
    }
    let lo = hi - 1;
    let (t0, t1) = (c.times[lo], c.times[hi]);
    let f = if c.step || t1 <= t0 {
        0.0
    } else {
        ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
    };
    for (j, o) in out.iter_mut().enumerate() {
        let (a, b) = (key(lo, j), key(hi, j));
        *o = a + (b - a) * f;
    }
}

// ---------------------------------------------------------------------------------------------
// GPU data (std430 storage layouts; WGSL twins in shaders/scene.inc.wgsl, lighting.inc.wgsl).

/// A material as the shaders read it (`Material` in scene.inc.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuMaterial {
    /// Linear RGB diffuse m_d (or the multiplier of its texture: 1), alpha unused.
    pub diffuse: [f32; 4],
    /// Linear RGB specular m_s; w = exponent s.
    pub specular: [f32; 4],
    /// Linear RGB emission e; w = opacity.
    pub emission: [f32; 4],
    /// Bits of [`material_flags`].
    pub flags: u32,
    pub _pad: [u32; 3],
}
const _: () = assert!(size_of::<GpuMaterial>() == 64);

/// `GpuMaterial::flags` bits.
pub mod material_flags {
    pub const DIFFUSE_TEXTURE: u32 = 1 << 0;
    pub const SPECULAR_TEXTURE: u32 = 1 << 1;
    pub const EMISSION_TEXTURE: u32 = 1 << 2;
    pub const NORMAL_MAP: u32 = 1 << 3;
    pub const TRANSPARENT: u32 = 1 << 4;
    pub const DOUBLE_SIDED: u32 = 1 << 5;
}

impl GpuMaterial {
    pub fn new(m: &SceneMaterial) -> GpuMaterial {
        use material_flags as f;
        let mut flags = 0;
        // A texture stands for the colour: the colour becomes a white multiplier.
        let colour = |s: &SceneSlot, bit: u32, flags: &mut u32| -> [f32; 3] {
            if s.texture.is_some() {
                *flags |= bit;
                [1.0; 3]
            } else {
                [s.color[0], s.color[1], s.color[2]]
            }
        };
        let d = colour(&m.diffuse, f::DIFFUSE_TEXTURE, &mut flags);
        let s = colour(&m.specular, f::SPECULAR_TEXTURE, &mut flags);
        let e = colour(&m.emission, f::EMISSION_TEXTURE, &mut flags);
        if m.normal_map.is_some() {
            flags |= f::NORMAL_MAP;
        }
        if m.is_transparent() {
            flags |= f::TRANSPARENT;
        }
        if m.double_sided {
            flags |= f::DOUBLE_SIDED;
        }
        GpuMaterial {
            diffuse: [d[0], d[1], d[2], 1.0],
            specular: [s[0], s[1], s[2], m.shininess],
            emission: [e[0], e[1], e[2], m.opacity],
            flags,
            _pad: [0; 3],
        }
    }
}

/// A light as the shaders read it (`Light` in lighting.inc.wgsl), positions eye-relative.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuLight {
    /// Eye-relative position, metres.
    pub position: [f32; 3],
    /// [`LightKind`] as u32.
    pub kind: u32,
    /// Unit direction the light shines in.
    pub direction: [f32; 3],
    /// Radius of the light's volume (0 = unbounded).
    pub radius: f32,
    /// Linear RGB colour.
    pub color: [f32; 3],
    pub falloff_exponent: f32,
    /// kc, kl, kq, unused.
    pub attenuation: [f32; 4],
    /// cos_outer, cos_inner, 1 − cos_outer, 1 − cos_inner.
    pub spot: [f32; 4],
}
const _: () = assert!(size_of::<GpuLight>() == 80);

impl GpuLight {
    pub fn new(l: &WorldLight, view: &View) -> GpuLight {
        GpuLight {
            position: view.relative(l.position).to_array(),
            kind: l.kind as u32,
            direction: l.direction.as_vec3().to_array(),
            radius: l.radius,
            color: l.color.to_array(),
            falloff_exponent: l.falloff_exponent,
            attenuation: [l.kc, l.kl, l.kq, 0.0],
            spot: [l.cos_outer, l.cos_inner, l.vers_outer, l.vers_inner],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shadelab_format::{AnimationChannel, Camera, Node, Projection};

    fn archived(pack: &format::Pack) -> rkyv::util::AlignedVec<16> {
        let bytes = format::to_bytes(pack).unwrap();
        let mut v = rkyv::util::AlignedVec::<16>::new();
        v.extend_from_slice(&bytes);
        v
    }

    fn animated_pack() -> format::Pack {
        let mut p = crate::testing::triangle_pack();
        p.nodes = vec![
            Node {
                name: "parent".into(),
                parent: NONE,
                ops: vec![TransformOp::Translate([0.0, 0.0, 0.0])],
            },
            Node {
                name: "child".into(),
                parent: 0,
                ops: vec![
                    TransformOp::Translate([1.0, 0.0, 0.0]),
                    TransformOp::Rotate([0.0, 1.0, 0.0, 0.0]),
                ],
            },
        ];
        p.mesh_instances[0].node = 1;
        p.lights[0].node = 1;
        p.animations = vec![
            // parent.translate.X: 0 → 10 over 2 s, linear
            AnimationChannel {
                node: 0,
                op: 0,
                element: 0,
                times: vec![0.0, 2.0],
                values: vec![0.0, 10.0],
                stride: 1,
                step: false,
            },
            // child rotate angle: step 0 → 90 at 1 s
            AnimationChannel {
                node: 1,
                op: 1,
                element: 3,
                times: vec![0.0, 1.0, 2.0],
                values: vec![0.0, 90.0, 90.0],
                stride: 1,
                step: true,
            },
        ];
        p.cameras = vec![Camera {
            name: "cam".into(),
            node: 1,
            projection: Projection::Perspective {
                yfov: None,
                xfov: Some(90.0),
                aspect: Some(2.0),
            },
            znear: 0.1,
            zfar: 100.0,
            forward: [0.0, 0.0, -1.0],
            up: [0.0, 1.0, 0.0],
        }];
        p
    }

    #[test]
    fn animation_is_sampled_linear_and_step_and_loops() {
        let bytes = archived(&animated_pack());
        let mut s = Scene::from_pack(format::access(&bytes).unwrap());
        assert_eq!(s.duration, 2.0);
        let pos = |s: &Scene| s.world[1].transform_point3(DVec3::ZERO);
        assert!((pos(&s) - DVec3::new(1.0, 0.0, 0.0)).length() < 1e-6);
        s.update(0.5);
        assert!(
            (pos(&s) - DVec3::new(3.5, 0.0, 0.0)).length() < 1e-6,
            "{}",
            pos(&s)
        );
        // Step: still unrotated just before 1 s, rotated 90° about Y after.
        let fwd = |s: &Scene| s.world[1].transform_vector3(DVec3::NEG_Z);
        s.update(0.99);
        assert!((fwd(&s) - DVec3::NEG_Z).length() < 1e-6);
        s.update(1.5);
        assert!((fwd(&s) - DVec3::NEG_X).length() < 1e-6, "{}", fwd(&s));
        // Loops: 2.5 s is 0.5 s.
        s.update(2.5);
        assert!((pos(&s) - DVec3::new(3.5, 0.0, 0.0)).length() < 1e-6);
        // Lights and cameras follow their nodes.
        assert!((s.world_lights[0].position - DVec3::new(3.5, 0.0, 0.0)).length() < 1e-6);
        let v = s.camera_view(0, 1.0).unwrap();
        assert!((v.eye - DVec3::new(3.5, 0.0, 0.0)).length() < 1e-6);
        // xfov 90° with the camera's aspect 2 → yfov = 2·atan(0.5).
        match v.lens {
            Lens::Perspective { yfov } => assert!((yfov - 2.0 * 0.5f32.atan()).abs() < 1e-6),
            _ => panic!("perspective expected"),
        }
        // Instance bounds follow too: the triangle spans x ∈ [0, 1] in mesh space.
        s.update(0.0);
        assert!((s.instances[0].bounds.min.x - 1.0).abs() < 1e-6);
        assert!((s.instances[0].bounds.max.x - 2.0).abs() < 1e-6);
    }

    #[test]
    fn default_camera_frames_the_bounds_when_there_is_none() {
        let bytes = archived(&crate::testing::triangle_pack());
        let s = Scene::from_pack(format::access(&bytes).unwrap());
        assert!(s.camera_view(0, 1.0).is_none());
        let v = s.view_or_default(0, 1.0);
        let c = DVec3::new(0.5, 0.5, 0.0);
        let to_centre = (c - v.eye).normalize();
        assert!((v.forward() - to_centre).length() < 1e-6);
    }

    #[test]
    fn materials_follow_the_model_table() {
        let mut p = crate::testing::triangle_pack();
        let mut m = p.materials[0].clone();
        m.model = format::ShadingModel::Constant;
        m.emission.color = [0.2, 0.3, 0.4, 1.0];
        m.specular.color = [1.0; 4];
        p.materials.push(m);
        let bytes = archived(&p);
        let s = Scene::from_pack(format::access(&bytes).unwrap());
        let lambert = GpuMaterial::new(&s.materials[0]);
        assert_eq!(lambert.diffuse, [0.5, 0.5, 0.5, 1.0]);
        assert_eq!(lambert.specular, [0.0; 4]);
        let constant = GpuMaterial::new(&s.materials[1]);
        assert_eq!(constant.diffuse[..3], [0.0; 3]);
        assert_eq!(constant.specular[..3], [0.0; 3]);
        assert_eq!(constant.emission, [0.2, 0.3, 0.4, 1.0]);
    }
}
