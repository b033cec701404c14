//! The light pass of the deferred techniques: every light of the frame draws its bounding
//! volume, and the pixels it covers evaluate the light from the G-buffer
//! (`shaders/light_volume.wgsl`, with `light_terms` of the shared lighting include).
//!
//! # Volumes
//!
//! - **Point lights**: an icosphere (80 faces) scaled so that its faces circumscribe the sphere
//!   of the light's radius r (vertex distance [`sphere_bound`] · r).
//! - **Spot lights** with a half angle below 60°: a 16-sided cone from the light along its
//!   direction, height r, base radius r·tan(θ/2) scaled to circumscribe the circle. It
//!   contains the part of the sphere inside the cone (a point at distance d ≤ r at angle
//!   α ≤ θ/2 from the axis lies at axial distance d·cos α ≤ r, within the base radius at that
//!   height). Wider spots use the sphere.
//! - **Directional lights**, lights without a finite radius, and the rare bounded light
//!   whose volume crosses both the near and the far plane: a full-screen triangle.
//!
//! Ambient light and emission are not lights here: the G-buffer or material pass adds them.
//!
//! # Near plane and camera inside a volume
//!
//! Each bounded light is classified on the CPU by its bounding sphere in view space:
//!
//! - entirely beyond the near plane → **front faces**, depth test `GreaterEqual` (reversed Z:
//!   the face is nearer than the stored surface), so pixels whose surface is in front of the
//!   volume are skipped;
//! - reaching the near plane (this includes the camera inside the volume) → **back faces**,
//!   depth test `LessEqual` (the face is farther than the surface): no front face is needed,
//!   so near-plane clipping cannot drop pixels, and pixels whose surface lies beyond the
//!   volume are skipped;
//! - reaching the near plane and, with a finite far plane, beyond the far plane (the back
//!   faces could be clipped) → full-screen triangle.
//!
//! Every pixel a draw reaches reconstructs its position; pixels with no surface (depth at the
//! far plane), beyond the light's radius or outside its cone are discarded before the light
//! is evaluated (where `light_terms` would add exactly 0), so each pixel is shaded only by the
//! lights whose volume holds its surface, and the meshes' slack costs rasterisation, never
//! light. Lights of one kind of draw
//! are instanced: one draw call per (volume, side) holds all its lights, read through a list of
//! light indices.
//!
//! Cost: per light, the pixels its volume covers on screen (the sphere's projection, depth
//! tested), plus the vertex work of 80 or 32 triangles; full-screen lights pay for every pixel.

use std::collections::HashMap;

use glam::Vec3;

use crate::camera::{Lens, View};
use crate::gpu::GpuContext;
use crate::renderer::gpu_scene::{FrameData, GpuScene};
use crate::renderer::targets;
use crate::scene::{GpuLight, LightKind};
use crate::shaders::{ShaderError, ShaderKey, ShaderLibrary, SurfaceVariant};

/// Segments around the cone.
pub const CONE_SEGMENTS: u32 = 16;
/// Spots whose cos(θ/2) is at most this use the sphere.
pub const CONE_MIN_COS: f32 = 0.5;

/// How a light's volume is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum VolumeDraw {
    SphereFront,
    SphereBack,
    ConeFront,
    ConeBack,
    FullScreen,
}

impl VolumeDraw {
    pub const ALL: [VolumeDraw; 5] = [
        VolumeDraw::SphereFront,
        VolumeDraw::SphereBack,
        VolumeDraw::ConeFront,
        VolumeDraw::ConeBack,
        VolumeDraw::FullScreen,
    ];

    fn index(self) -> usize {
        self as usize
    }

    fn entry_point(self) -> &'static str {
        match self {
            VolumeDraw::SphereFront | VolumeDraw::SphereBack => "vs_sphere",
            VolumeDraw::ConeFront | VolumeDraw::ConeBack => "vs_cone",
            VolumeDraw::FullScreen => "vs_fullscreen",
        }
    }

    fn cull_and_compare(self) -> (Option<wgpu::Face>, wgpu::CompareFunction) {
        match self {
            VolumeDraw::SphereFront | VolumeDraw::ConeFront => {
                (Some(wgpu::Face::Back), targets::DEPTH_COMPARE)
            }
            VolumeDraw::SphereBack | VolumeDraw::ConeBack => {
                (Some(wgpu::Face::Front), wgpu::CompareFunction::LessEqual)
            }
            VolumeDraw::FullScreen => (None, wgpu::CompareFunction::Always),
        }
    }
}

/// A closed triangle mesh, counter-clockwise seen from outside.
#[derive(Debug, Clone, PartialEq)]
pub struct VolumeMesh {
    pub positions: Vec<Vec3>,
    pub indices: Vec<u16>,
}

impl VolumeMesh {
    /// Reorders each triangle so that it winds counter-clockwise seen from outside, taking
    /// `inside` as a point inside the (convex) mesh.
    fn orient(&mut self, inside: Vec3) {
        for t in self.indices.chunks_exact_mut(3) {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| self.positions[i as usize]);
            let n = (b - a).cross(c - a);
            if n.dot((a + b + c) / 3.0 - inside) < 0.0 {
                t.swap(1, 2);
            }
        }
    }

    /// Smallest distance from `p` to the planes of the faces.
    fn inradius(&self, p: Vec3) -> f32 {
        self.indices
            .chunks_exact(3)
            .map(|t| {
                let [a, b, c] = [t[0], t[1], t[2]].map(|i| self.positions[i as usize]);
                let n = (b - a).cross(c - a).normalize();
                n.dot(a - p).abs()
            })
            .fold(f32::INFINITY, f32::min)
    }
}

/// The unit icosphere (one subdivision), scaled so that its faces lie outside the unit sphere.
pub fn icosphere() -> VolumeMesh {
    let phi = (1.0 + 5f32.sqrt()) * 0.5;
    let mut positions: Vec<Vec3> = [
        (-1.0, phi, 0.0),
        (1.0, phi, 0.0),
        (-1.0, -phi, 0.0),
        (1.0, -phi, 0.0),
        (0.0, -1.0, phi),
        (0.0, 1.0, phi),
        (0.0, -1.0, -phi),
        (0.0, 1.0, -phi),
        (phi, 0.0, -1.0),
        (phi, 0.0, 1.0),
        (-phi, 0.0, -1.0),
        (-phi, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let faces: [[u16; 3]; 20] = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut midpoints: HashMap<(u16, u16), u16> = HashMap::new();
    let mut mid = |a: u16, b: u16, positions: &mut Vec<Vec3>| -> u16 {
        let key = (a.min(b), a.max(b));
        *midpoints.entry(key).or_insert_with(|| {
            let p = (positions[a as usize] + positions[b as usize]).normalize();
            positions.push(p);
            (positions.len() - 1) as u16
        })
    };
    let mut indices = Vec::with_capacity(80 * 3);
    for [a, b, c] in faces {
        let ab = mid(a, b, &mut positions);
        let bc = mid(b, c, &mut positions);
        let ca = mid(c, a, &mut positions);
        indices.extend_from_slice(&[a, ab, ca, b, bc, ab, c, ca, bc, ab, bc, ca]);
    }
    let mut mesh = VolumeMesh { positions, indices };
    mesh.orient(Vec3::ZERO);
    // Faces tangent-or-outside the unit sphere, with a little slack for rounding.
    let scale = 1.0 / mesh.inradius(Vec3::ZERO) * 1.001;
    for p in &mut mesh.positions {
        *p *= scale;
    }
    mesh
}

/// The unit cone: apex at the origin, axis +Z, base at z = 1 whose polygon circumscribes the
/// unit circle. The vertex shader scales x, y by r·tan(θ/2) and z by r.
pub fn cone() -> VolumeMesh {
    let n = CONE_SEGMENTS;
    let k = 1.0 / (std::f32::consts::PI / n as f32).cos() * 1.001;
    let mut positions = vec![Vec3::ZERO];
    for i in 0..n {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        positions.push(Vec3::new(a.cos() * k, a.sin() * k, 1.0));
    }
    positions.push(Vec3::new(0.0, 0.0, 1.0));
    let centre = (n + 1) as u16;
    let mut indices = Vec::new();
    for i in 0..n {
        let a = (1 + i) as u16;
        let b = (1 + (i + 1) % n) as u16;
        indices.extend_from_slice(&[0, a, b, centre, b, a]);
    }
    let mut mesh = VolumeMesh { positions, indices };
    mesh.orient(Vec3::new(0.0, 0.0, 0.75));
    mesh
}

/// Vertex distance of [`icosphere`] over the unit sphere.
pub fn sphere_bound() -> f32 {
    icosphere()
        .positions
        .iter()
        .map(|p| p.length())
        .fold(0.0, f32::max)
}

/// Bounding-sphere radius (centred on the light) of the cone of a spot of radius 1.
pub fn cone_bound(cos_outer: f32) -> f32 {
    let c = cos_outer.clamp(1e-3, 1.0);
    let tan = (1.0 - c * c).max(0.0).sqrt() / c;
    let k = 1.0 / (std::f32::consts::PI / CONE_SEGMENTS as f32).cos() * 1.001;
    (1.0 + (tan * k) * (tan * k)).sqrt()
}

/// The near plane and (finite) far plane the projection of `view` uses.
pub fn depth_range(view: &View) -> (f64, Option<f64>) {
    let n = if view.near.is_finite() && view.near > 0.0 {
        view.near
    } else {
        0.01
    };
    let far = view.far.filter(|f| f.is_finite() && *f > n);
    let far = match view.lens {
        Lens::Perspective { .. } => far,
        Lens::Orthographic { .. } => Some(far.unwrap_or(n * 1e6)),
    };
    (n as f64, far.map(|f| f as f64))
}

/// How one light is drawn (`None`: not drawn, ambient).
pub fn classify(light: &GpuLight, view: &View, sphere: f32) -> Option<VolumeDraw> {
    let kind = light.kind;
    if kind == LightKind::Ambient as u32 {
        return None;
    }
    if kind == LightKind::Directional as u32 {
        return Some(VolumeDraw::FullScreen);
    }
    if kind != LightKind::Point as u32 && kind != LightKind::Spot as u32 {
        return None;
    }
    let r = light.radius;
    let position = Vec3::from(light.position);
    if !(r.is_finite() && r > 0.0 && position.is_finite()) {
        return Some(VolumeDraw::FullScreen);
    }
    let cos_outer = light.spot[0];
    let is_cone =
        kind == LightKind::Spot as u32 && cos_outer.is_finite() && cos_outer > CONE_MIN_COS;
    let bound = r as f64
        * if is_cone {
            cone_bound(cos_outer)
        } else {
            sphere
        } as f64
        * 1.01;
    let z = (view.rotation * position.as_dvec3()).z;
    let (near, far) = depth_range(view);
    let reaches_near = z + bound >= -near * (1.0 - 1e-6);
    let beyond_far = far.is_some_and(|f| z - bound <= -f);
    Some(match (reaches_near, beyond_far, is_cone) {
        (false, _, false) => VolumeDraw::SphereFront,
        (false, _, true) => VolumeDraw::ConeFront,
        (true, false, false) => VolumeDraw::SphereBack,
        (true, false, true) => VolumeDraw::ConeBack,
        (true, true, _) => VolumeDraw::FullScreen,
    })
}

/// The frame's light draws: light indices grouped by [`VolumeDraw`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LightPlan {
    /// Indices into the frame's light buffer, in [`VolumeDraw::ALL`] order.
    pub indices: Vec<u32>,
    /// (first, count) into `indices` per [`VolumeDraw`].
    pub ranges: [(u32, u32); 5],
}

impl LightPlan {
    pub fn new(lights: &[GpuLight], view: &View) -> LightPlan {
        let sphere = sphere_bound();
        let mut groups: [Vec<u32>; 5] = Default::default();
        for (i, l) in lights.iter().enumerate() {
            if let Some(d) = classify(l, view, sphere) {
                groups[d.index()].push(i as u32);
            }
        }
        let mut plan = LightPlan::default();
        for (g, list) in groups.iter().enumerate() {
            plan.ranges[g] = (plan.indices.len() as u32, list.len() as u32);
            plan.indices.extend_from_slice(list);
        }
        plan
    }

    /// Lights drawn.
    pub fn count(&self) -> usize {
        self.indices.len()
    }

    pub fn count_of(&self, d: VolumeDraw) -> u32 {
        self.ranges[d.index()].1
    }
}

struct GpuVolumeMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
}

fn upload(device: &wgpu::Device, label: &str, m: &VolumeMesh) -> GpuVolumeMesh {
    use wgpu::util::DeviceExt;
    let mut idx = m.indices.clone();
    if idx.len() % 2 == 1 {
        idx.push(0); // COPY_BUFFER_ALIGNMENT; not drawn
    }
    GpuVolumeMesh {
        vertices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(&format!("{label} vertices")),
            contents: bytemuck::cast_slice(&m.positions),
            usage: wgpu::BufferUsages::VERTEX,
        }),
        indices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(&format!("{label} indices")),
            contents: bytemuck::cast_slice(&idx),
            usage: wgpu::BufferUsages::INDEX,
        }),
        index_count: m.indices.len() as u32,
    }
}

const VOLUME_ATTRIBUTES: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x3];

/// The light pass of one technique: volume meshes, the per-frame light list, one pipeline
/// per [`VolumeDraw`].
pub struct LightVolumes {
    label: &'static str,
    sphere: GpuVolumeMesh,
    cone: GpuVolumeMesh,
    list: wgpu::Buffer,
    layout: wgpu::PipelineLayout,
    targets: Vec<Option<wgpu::ColorTargetState>>,
    /// Per (program, draw): the program follows the scene's light kinds.
    pipelines: HashMap<(ShaderKey, VolumeDraw), wgpu::RenderPipeline>,
    /// The program of the current frame.
    shader: Option<ShaderKey>,
    generation: u64,
    plan: LightPlan,
}

impl LightVolumes {
    /// `group2` is the technique's light-pass layout; its binding 1 must be the light list
    /// ([`list`](Self::list)). Every target blends additively.
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        label: &'static str,
        group2: &wgpu::BindGroupLayout,
        formats: &[wgpu::TextureFormat],
    ) -> LightVolumes {
        let device = &ctx.device;
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(&format!("{label} light pipeline layout")),
            bind_group_layouts: &[
                Some(&scene.frame_layout),
                Some(&scene.material_layout),
                Some(group2),
            ],
            immediate_size: 0,
        });
        LightVolumes {
            label,
            sphere: upload(device, &format!("{label} light sphere"), &icosphere()),
            cone: upload(device, &format!("{label} light cone"), &cone()),
            list: Self::list_buffer(device, label, 256),
            layout,
            shader: None,
            targets: formats
                .iter()
                .map(|&format| {
                    Some(wgpu::ColorTargetState {
                        format,
                        blend: Some(super::passes::ADDITIVE),
                        write_mask: wgpu::ColorWrites::ALL,
                    })
                })
                .collect(),
            pipelines: HashMap::new(),
            generation: 0,
            plan: LightPlan::default(),
        }
    }

    fn list_buffer(device: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(&format!("{label} light list")),
            size,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// The light list of the current frame (group 2, binding 1).
    pub fn list(&self) -> &wgpu::Buffer {
        &self.list
    }

    /// The current frame's plan.
    pub fn plan(&self) -> &LightPlan {
        &self.plan
    }

    /// Plans the frame's light draws, uploads the list and builds the missing pipelines of
    /// program `shader` (the frame plan's, [`super::plan::Work::Lights`]).
    pub fn prepare(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        frame: &FrameData,
        shader: &ShaderKey,
    ) -> Result<(), ShaderError> {
        self.plan = LightPlan::new(&frame.lights, &frame.view);
        self.shader = Some(shader.clone());
        let bytes: &[u8] = bytemuck::cast_slice(&self.plan.indices);
        let need = (bytes.len() as u64).max(16);
        if need > self.list.size() {
            let size = need
                .next_power_of_two()
                .min(ctx.caps.limits.max_storage_buffer_binding_size)
                .max(need);
            self.list = Self::list_buffer(&ctx.device, self.label, size);
        }
        if !bytes.is_empty() {
            ctx.queue.write_buffer(&self.list, 0, bytes);
        }
        if self.generation != shaders.generation() {
            self.pipelines.clear();
            self.generation = shaders.generation();
        }
        for d in VolumeDraw::ALL {
            let key = (shader.clone(), d);
            if self.plan.count_of(d) == 0 || self.pipelines.contains_key(&key) {
                continue;
            }
            // A clone (a handle), so that `shaders.timed` can borrow the library below.
            let module = &shaders.module(&ctx.device, shader)?.clone();
            let (cull, compare) = d.cull_and_compare();
            let buffers = [Some(wgpu::VertexBufferLayout {
                array_stride: 12,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &VOLUME_ATTRIBUTES,
            })];
            let p = shaders.timed(|| {
                ctx.device
                    .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                        label: Some(&format!("{} light pipeline {d:?}", self.label)),
                        layout: Some(&self.layout),
                        vertex: wgpu::VertexState {
                            module,
                            entry_point: Some(d.entry_point()),
                            compilation_options: Default::default(),
                            buffers: if d == VolumeDraw::FullScreen {
                                &[]
                            } else {
                                &buffers
                            },
                        },
                        primitive: wgpu::PrimitiveState {
                            cull_mode: cull,
                            ..wgpu::PrimitiveState::default()
                        },
                        depth_stencil: Some(super::passes::depth_state(false, compare)),
                        multisample: wgpu::MultisampleState::default(),
                        fragment: Some(wgpu::FragmentState {
                            module,
                            entry_point: Some("fs_light"),
                            compilation_options: Default::default(),
                            targets: &self.targets,
                        }),
                        multiview_mask: None,
                        cache: None,
                    })
            });
            self.pipelines.insert(key, p);
        }
        Ok(())
    }

    /// Draws the planned volumes (groups 0, 1 and 2 already bound).
    pub fn record(&self, pass: &mut wgpu::RenderPass<'_>) {
        let Some(shader) = &self.shader else {
            return;
        };
        for d in VolumeDraw::ALL {
            let (first, count) = self.plan.ranges[d.index()];
            if count == 0 {
                continue;
            }
            let Some(p) = self.pipelines.get(&(shader.clone(), d)) else {
                continue;
            };
            pass.set_pipeline(p);
            let instances = first..first + count;
            let mesh = match d {
                VolumeDraw::SphereFront | VolumeDraw::SphereBack => &self.sphere,
                VolumeDraw::ConeFront | VolumeDraw::ConeBack => &self.cone,
                VolumeDraw::FullScreen => {
                    pass.draw(0..3, instances);
                    continue;
                }
            };
            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
            pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint16);
            pass.draw_indexed(0..mesh.index_count, 0, instances);
        }
    }
}

/// The light-pass shader key (`LIGHT_FULL` for deferred shading, `LIGHT_SPLIT` otherwise),
/// compiled for the light kinds of `lights` only (the scene's: [`FrameData::light_variant`]),
/// so a scene without spot lights compiles no spot-light code.
pub fn shader_key(
    full: bool,
    normals: super::settings::NormalEncoding,
    lights: SurfaceVariant,
) -> ShaderKey {
    let mut defines = vec![
        if full { "LIGHT_FULL" } else { "LIGHT_SPLIT" },
        normals.define(),
    ];
    defines.extend(lights.lights().defines());
    ShaderKey::new("light_volume.wgsl", &defines)
}

/// Every light-pass key of one kind (`full`) and normal encoding: one per set of light kinds.
pub fn shader_keys(full: bool, normals: super::settings::NormalEncoding) -> Vec<ShaderKey> {
    let bits = SurfaceVariant::POINT_LIGHTS
        | SurfaceVariant::SPOT_LIGHTS
        | SurfaceVariant::DIRECTIONAL_LIGHTS;
    SurfaceVariant::all()
        .filter(|v| v.0 & !bits == 0)
        .map(|v| shader_key(full, normals, v))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::View;
    use glam::DVec3;

    fn closed_and_outward(m: &VolumeMesh, inside: Vec3) {
        // Every edge is shared by exactly two triangles, in opposite directions.
        let mut edges: HashMap<(u16, u16), i32> = HashMap::new();
        for t in m.indices.chunks_exact(3) {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                *edges.entry((a, b)).or_default() += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge {a}-{b} used {n} times in one direction");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}-{b} is open");
        }
        for t in m.indices.chunks_exact(3) {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| m.positions[i as usize]);
            assert!((b - a).cross(c - a).dot((a + b + c) / 3.0 - inside) > 0.0);
        }
    }

    #[test]
    fn icosphere_is_closed_outward_and_contains_the_unit_sphere() {
        let m = icosphere();
        assert_eq!(m.indices.len(), 80 * 3);
        assert_eq!(m.positions.len(), 42);
        closed_and_outward(&m, Vec3::ZERO);
        assert!(m.inradius(Vec3::ZERO) >= 1.0);
        let b = sphere_bound();
        assert!(b > 1.0 && b < 1.25, "{b}");
    }

    #[test]
    fn cone_is_closed_outward_and_contains_its_circle() {
        let m = cone();
        assert_eq!(m.indices.len() as u32, CONE_SEGMENTS * 2 * 3);
        closed_and_outward(&m, Vec3::new(0.0, 0.0, 0.75));
        // The side planes stay outside the ideal cone x² + y² = z².
        let side_in = (0..CONE_SEGMENTS as usize)
            .map(|i| {
                let t = &m.indices[i * 6..i * 6 + 3];
                let [a, b, c] = [t[0], t[1], t[2]].map(|i| m.positions[i as usize]);
                let n = (b - a).cross(c - a).normalize();
                // Distance of the ideal base circle's nearest point to the face plane.
                let dir = ((b + c) * 0.5).truncate().normalize();
                n.dot(dir.extend(1.0) - a)
            })
            .fold(f32::INFINITY, f32::min);
        assert!(side_in <= 0.0, "{side_in}");
    }

    fn light(kind: LightKind, position: [f32; 3], radius: f32, cos_outer: f32) -> GpuLight {
        GpuLight {
            position,
            kind: kind as u32,
            direction: [0.0, 0.0, -1.0],
            radius,
            color: [1.0; 3],
            falloff_exponent: 0.0,
            attenuation: [1.0, 0.0, 1.0, 0.0],
            spot: [cos_outer, 1.0, 1.0 - cos_outer, 0.0],
        }
    }

    #[test]
    fn lights_are_classified_by_where_their_volume_lies() {
        let mut view = View::looking(DVec3::ZERO, DVec3::NEG_Z, DVec3::Y, 60.0, 0.1);
        let s = sphere_bound();
        let c = |l: GpuLight, v: &View| classify(&l, v, s);
        use VolumeDraw::*;
        assert_eq!(
            c(light(LightKind::Point, [0.0, 0.0, -10.0], 1.0, 0.0), &view),
            Some(SphereFront)
        );
        // The camera inside the volume.
        assert_eq!(
            c(light(LightKind::Point, [0.0, 0.0, -0.5], 1.0, 0.0), &view),
            Some(SphereBack)
        );
        // Crossing the near plane from beside the camera, and behind it.
        assert_eq!(
            c(light(LightKind::Point, [3.0, 0.0, -0.5], 1.0, 0.0), &view),
            Some(SphereBack)
        );
        assert_eq!(
            c(light(LightKind::Point, [0.0, 0.0, 0.9], 1.0, 0.0), &view),
            Some(SphereBack)
        );
        assert_eq!(
            c(light(LightKind::Spot, [0.0, 0.0, -10.0], 1.0, 0.9), &view),
            Some(ConeFront)
        );
        assert_eq!(
            c(light(LightKind::Spot, [0.0, 0.0, -10.0], 1.0, 0.3), &view),
            Some(SphereFront)
        );
        assert_eq!(
            c(light(LightKind::Spot, [0.0, 0.0, 0.0], 1.0, 0.9), &view),
            Some(ConeBack)
        );
        assert_eq!(
            c(light(LightKind::Directional, [0.0; 3], 0.0, 0.0), &view),
            Some(FullScreen)
        );
        assert_eq!(
            c(light(LightKind::Point, [0.0; 3], 0.0, 0.0), &view),
            Some(FullScreen)
        );
        assert_eq!(
            c(light(LightKind::Point, [0.0; 3], f32::NAN, 0.0), &view),
            Some(FullScreen)
        );
        assert_eq!(
            c(light(LightKind::Ambient, [0.0; 3], 1.0, 0.0), &view),
            None
        );
        // A finite far plane: a volume around the camera that also reaches beyond it.
        view.far = Some(5.0);
        assert_eq!(
            c(light(LightKind::Point, [0.0, 0.0, -2.0], 4.0, 0.0), &view),
            Some(FullScreen)
        );
        assert_eq!(
            c(light(LightKind::Point, [0.0, 0.0, -2.0], 1.95, 0.0), &view),
            Some(SphereBack)
        );
        // Entirely beyond the near plane, crossing far: front faces are enough.
        assert_eq!(
            c(light(LightKind::Point, [0.0, 0.0, -5.0], 1.0, 0.0), &view),
            Some(SphereFront)
        );
    }

    #[test]
    fn plans_group_every_light_once() {
        let view = View::looking(DVec3::ZERO, DVec3::NEG_Z, DVec3::Y, 60.0, 0.1);
        let lights: Vec<GpuLight> = (0..1000)
            .map(|i| light(LightKind::Point, [0.0, 0.0, -(i as f32) * 0.01], 0.5, 0.0))
            .collect();
        let plan = LightPlan::new(&lights, &view);
        assert_eq!(plan.count(), 1000);
        let mut seen = plan.indices.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..1000).collect::<Vec<u32>>());
        let front = plan.count_of(VolumeDraw::SphereFront);
        let back = plan.count_of(VolumeDraw::SphereBack);
        assert_eq!(front + back, 1000);
        // z + 0.5·bound ≥ −0.1 for the first lights only.
        assert!(back > 0 && back < 100, "{back}");
    }
}
