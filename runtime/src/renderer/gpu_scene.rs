//! The scene on the GPU, shared by every technique: the pack's meshes and textures (uploaded
//! once, straight from the map), the materials, the per-frame buffers (frame constants, draws,
//! lights, per-draw light lists) and the culled, sorted draw list.
//!
//! # Bind groups (WGSL: `shaders/scene.inc.wgsl`)
//!
//! | group | binding | what | rebuilt |
//! |---|---|---|---|
//! | 0 | 0 | `Frame` uniform: eye-relative view-projection, ambient, viewport | per frame (contents) |
//! | 0 | 1 | `array<Draw>`: model (eye-relative), normal matrix, material, light range | per frame |
//! | 0 | 2 | `array<Light>`: the lights reaching the view, eye-relative | per frame |
//! | 0 | 3 | `array<u32>`: per-draw light lists (indices into 2) | per frame |
//! | 0 | 4 | `array<Material>` | once |
//! | 1 | 0–4 | a material's diffuse, specular, emission and normal textures, sampler | once per material |
//!
//! Storage buffers grow (by doubling) when a frame needs more; there is no fixed limit on
//! draws, lights, or lights per draw.
//!
//! # The frame ([`GpuScene::prepare`])
//!
//! 1. frustum-cull instances by their world boxes, point lights by their spheres and spot
//!    lights by their cones clipped to their radius ([`Cone`]);
//! 2. for each visible instance, its light list: every directional light, every point light
//!    whose sphere and every spot light whose clipped cone touches the instance's box, tested
//!    only against the visible lights near the box ([`LightBins`]: a uniform grid built once
//!    per frame, so the lists cost about objects × nearby lights, not objects × lights);
//! 3. one draw per (instance, submesh), its model matrix made eye-relative in f64;
//! 4. opaque draws first, grouped by pipeline and material; transparent ones after, back to
//!    front by the distance of their box centre along the view;
//! 5. upload the four per-frame buffers.

use glam::{DMat3, DMat4, Mat4};
use shadelab_format::ArchivedPack;

use crate::camera::View;
use crate::cull::{Cone, Counters, Frustum, LightBins};
use crate::gpu::GpuContext;
use crate::pack::{self, GpuMesh, GpuTexture, PackFile};
use crate::scene::{GpuLight, GpuMaterial, LightKind, Scene, SceneInstance, SceneMesh, WorldLight};
use crate::shaders::{SurfaceVariant, DRAW_NEGATIVE_DETERMINANT};

/// `Frame` in scene.inc.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuFrame {
    pub view_proj: [f32; 16],
    pub ambient: [f32; 4],
    pub viewport: [f32; 4],
    pub light_count: u32,
    pub draw_count: u32,
    pub time: f32,
    pub flags: u32,
}
const _: () = assert!(size_of::<GpuFrame>() == 112);

/// `Draw` in scene.inc.wgsl (std430: mat3x3 columns padded to 16 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuDraw {
    pub model: [f32; 16],
    pub normal_matrix: [[f32; 4]; 3],
    pub material: u32,
    pub light_offset: u32,
    pub light_count: u32,
    pub flags: u32,
}
const _: () = assert!(size_of::<GpuDraw>() == 128);

/// One draw of the frame's list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawItem {
    /// Index into the draw buffer; drawn as instance `draw..draw + 1`.
    pub draw: u32,
    pub mesh: u32,
    pub first_index: u32,
    pub index_count: u32,
    pub material: u32,
    /// Shader variant: material features (limited to what the mesh has) + the scene's light
    /// kinds.
    pub variant: SurfaceVariant,
    pub double_sided: bool,
    /// The world matrix mirrors (negative determinant): front faces wind clockwise.
    pub mirrored: bool,
    pub transparent: bool,
    /// Distance of the instance's box centre along the view direction.
    pub depth: f32,
}

impl DrawItem {
    /// What a pipeline depends on besides the technique.
    pub fn pipeline_key(&self) -> PipelineKey {
        PipelineKey {
            variant: self.variant,
            double_sided: self.double_sided,
            mirrored: self.mirrored,
        }
    }
}

/// The state a surface pipeline is built for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PipelineKey {
    pub variant: SurfaceVariant,
    pub double_sided: bool,
    pub mirrored: bool,
}

impl PipelineKey {
    pub fn primitive(&self) -> wgpu::PrimitiveState {
        wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            strip_index_format: None,
            front_face: if self.mirrored {
                wgpu::FrontFace::Cw
            } else {
                wgpu::FrontFace::Ccw
            },
            cull_mode: if self.double_sided {
                None
            } else {
                Some(wgpu::Face::Back)
            },
            unclipped_depth: false,
            polygon_mode: wgpu::PolygonMode::Fill,
            conservative: false,
        }
    }
}

const POSITION: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x3];
const NORMAL: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![1 => Float32x3];
const UV: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![2 => Float32x2];
const TANGENT: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![3 => Float32x4];
const COLOR: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![5 => Float32x4];

/// The vertex buffer layouts of a variant, in slot order (see [`GpuScene::draw`]).
pub fn vertex_layouts(variant: SurfaceVariant) -> Vec<wgpu::VertexBufferLayout<'static>> {
    let layout = |stride, attributes: &'static [wgpu::VertexAttribute]| wgpu::VertexBufferLayout {
        array_stride: stride,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes,
    };
    let mut v = vec![layout(12, &POSITION), layout(12, &NORMAL)];
    if variant.uses_uvs() {
        v.push(layout(8, &UV));
    }
    if variant.has(SurfaceVariant::NORMAL_MAP) {
        v.push(layout(16, &TANGENT));
    }
    if variant.has(SurfaceVariant::VERTEX_COLOR) {
        v.push(layout(16, &COLOR));
    }
    v
}

/// A storage buffer that grows.
struct Growable {
    buffer: wgpu::Buffer,
    label: &'static str,
    usage: wgpu::BufferUsages,
}

impl Growable {
    fn new(device: &wgpu::Device, label: &'static str, usage: wgpu::BufferUsages) -> Growable {
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: 256,
            usage: usage | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Growable {
            buffer,
            label,
            usage,
        }
    }

    /// Writes `bytes`, growing first when needed. Returns true when the buffer was replaced.
    fn write(&mut self, ctx: &GpuContext, bytes: &[u8]) -> bool {
        let need = (bytes.len() as u64)
            .max(4)
            .next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT);
        let mut grew = false;
        if need > self.buffer.size() {
            let size = need
                .next_power_of_two()
                .min(ctx.caps.limits.max_storage_buffer_binding_size)
                .max(need);
            self.buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(self.label),
                size,
                usage: self.usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            grew = true;
        }
        if !bytes.is_empty() {
            let padded = !(bytes.len() as u64).is_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT);
            if padded {
                let mut v = bytes.to_vec();
                v.resize(need as usize, 0);
                ctx.queue.write_buffer(&self.buffer, 0, &v);
            } else {
                ctx.queue.write_buffer(&self.buffer, 0, bytes);
            }
        }
        grew
    }
}

/// What one frame draws, prepared on the CPU and uploaded.
#[derive(Debug, Clone)]
pub struct FrameData {
    pub view: View,
    pub width: u32,
    pub height: u32,
    /// Eye-relative view-projection.
    pub view_proj: Mat4,
    /// Opaque draws first, then transparent ones (back to front).
    pub items: Vec<DrawItem>,
    pub opaque_count: usize,
    pub counters: Counters,
    /// The lights uploaded this frame (those reaching the view), eye-relative, in buffer
    /// order; deferred techniques draw their volumes.
    pub lights: Vec<GpuLight>,
    /// Light-kind bits of the scene (every draw's variant includes them).
    pub light_variant: SurfaceVariant,
    /// Every feature forced on (`--all-features`): the renderers skip no pass.
    pub all_features: bool,
    /// The nearest and farthest view distance of the visible instances' boxes (corners along
    /// the view direction; `[0, 0]` when nothing is visible): clustered shading's depth slices
    /// end there.
    pub depth_range: [f32; 2],
    /// Every instance's world box, eye-relative, and what culling made of it (the bounding
    /// boxes debug view, [`super::debug`]).
    pub boxes: Vec<InstanceBox>,
}

/// What the frame's culling made of an instance ([`FrameData::boxes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxState {
    /// Inside the frustum and drawn.
    Drawn,
    /// Outside the view frustum.
    Culled,
    /// Inside the frustum, but its mesh has nothing to draw.
    NoMesh,
}

/// An instance's world box, eye-relative, and its [`BoxState`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InstanceBox {
    pub min: [f32; 3],
    pub max: [f32; 3],
    pub state: BoxState,
}

impl FrameData {
    pub fn opaque(&self) -> &[DrawItem] {
        &self.items[..self.opaque_count.min(self.items.len())]
    }
    pub fn transparent(&self) -> &[DrawItem] {
        &self.items[self.opaque_count.min(self.items.len())..]
    }
}

/// The scene's GPU resources.
pub struct GpuScene {
    pub meshes: Vec<Option<GpuMesh>>,
    pub textures: Vec<GpuTexture>,
    pub materials: Vec<GpuMaterial>,
    pub frame_layout: wgpu::BindGroupLayout,
    pub material_layout: wgpu::BindGroupLayout,
    pub material_bind_groups: Vec<wgpu::BindGroup>,
    /// A bind group for group 1 with the placeholder textures (for passes that bind no
    /// material).
    pub empty_material_bind_group: wgpu::BindGroup,
    frame_buffer: wgpu::Buffer,
    draws: Growable,
    lights: Growable,
    light_indices: Growable,
    material_buffer: wgpu::Buffer,
    frame_bind_group: wgpu::BindGroup,
    /// Bytes of vertex, index and texture data uploaded from the pack.
    pub uploaded_bytes: u64,
    /// Things that were degraded (refused textures…), already printed.
    pub warnings: Vec<String>,
    /// Light-kind bits of the scene.
    pub light_variant: SurfaceVariant,
    /// Every feature forced on (`--all-features`, docs/FEATURES.md): every draw's variant
    /// has every material and light bit its mesh's streams allow, and no pass is skipped.
    pub all_features: bool,
}

fn solid_texture(
    ctx: &GpuContext,
    label: &str,
    format: wgpu::TextureFormat,
    rgba: [u8; 4],
) -> GpuTexture {
    let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width: 1,
            height: 1,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    ctx.queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture: &texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        &rgba,
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(4),
            rows_per_image: Some(1),
        },
        wgpu::Extent3d {
            width: 1,
            height: 1,
            depth_or_array_layers: 1,
        },
    );
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    GpuTexture {
        texture,
        view,
        bytes: 4,
    }
}

fn storage_entry(binding: u32, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn texture_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    }
}

/// Texture bytes written to wgpu's staging before the upload submits them (see
/// `upload_textures`).
const STAGING_FLUSH: u64 = 32 << 20;

/// Step 2 of [`GpuScene::new`]: the pack's textures, a magenta placeholder (and a printed
/// warning) for each one the adapter refuses.
fn upload_textures(
    ctx: &GpuContext,
    pack: &ArchivedPack,
    file: Option<&PackFile>,
    warnings: &mut Vec<String>,
) -> Vec<GpuTexture> {
    let mut textures = Vec::with_capacity(pack.textures.len());
    let mut staged = 0;
    for (i, t) in pack.textures.iter().enumerate() {
        // `write_texture` stages every mip until the next submission; submitting every
        // STAGING_FLUSH bytes lets wgpu free the staging of what the GPU has copied, so the
        // staging never holds more than about that much.
        if staged > STAGING_FLUSH {
            ctx.queue.submit([]);
            ctx.wait();
            staged = 0;
        }
        match pack::upload_texture(&ctx.device, &ctx.queue, i, t, ctx.caps.bc(), file) {
            Ok(t) => {
                staged += t.bytes;
                textures.push(t);
            }
            Err(e) => {
                let msg = format!("{e}: drawn with a magenta placeholder");
                eprintln!("warning: {msg}");
                warnings.push(msg);
                textures.push(solid_texture(
                    ctx,
                    &format!("placeholder for texture {i}"),
                    wgpu::TextureFormat::Rgba8UnormSrgb,
                    [255, 0, 255, 255],
                ));
            }
        }
    }
    textures
}

/// Group 0: the frame uniform and the draw, light, light-list and material buffers.
fn frame_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let vf = wgpu::ShaderStages::VERTEX_FRAGMENT;
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("scene frame bind group layout"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: vf,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: wgpu::BufferSize::new(size_of::<GpuFrame>() as u64),
                },
                count: None,
            },
            storage_entry(1, vf),
            storage_entry(2, vf),
            storage_entry(3, vf),
            storage_entry(4, vf),
        ],
    })
}

/// Group 1: a material's four textures and the sampler.
fn material_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("scene material bind group layout"),
        entries: &[
            texture_entry(0),
            texture_entry(1),
            texture_entry(2),
            texture_entry(3),
            wgpu::BindGroupLayoutEntry {
                binding: 4,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
        ],
    })
}

/// Step 4 of [`GpuScene::new`]: streams a material needs and its mesh lacks; such draws go
/// without that texture. Each (mesh, material) pair is printed once and returned.
fn missing_stream_warnings(scene: &Scene) -> Vec<String> {
    let mut warnings = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for inst in &scene.instances {
        for &m in &inst.materials {
            let (Some(mat), Some(mesh)) =
                (scene.materials.get(m as usize), scene.meshes.get(inst.mesh))
            else {
                continue;
            };
            let textured = mat.diffuse.texture.is_some()
                || mat.specular.texture.is_some()
                || mat.emission.texture.is_some()
                || mat.normal_map.is_some();
            let missing = if textured && !mesh.has_uvs {
                "UVs"
            } else if mat.normal_map.is_some() && !mesh.has_tangents {
                "tangents"
            } else {
                continue;
            };
            if seen.insert((inst.mesh, m)) {
                let msg = format!(
                    "mesh {:?} has no {missing} for the textures of material {:?}: drawn without them",
                    mesh.name, mat.name
                );
                eprintln!("warning: {msg}");
                warnings.push(msg);
            }
        }
    }
    warnings
}

/// Step 5 of [`GpuScene::new`]: group 1 of every material (white or flat-normal placeholders
/// for the slots without a texture), and the group of placeholders only.
fn material_bind_groups(
    ctx: &GpuContext,
    layout: &wgpu::BindGroupLayout,
    scene: &Scene,
    textures: &[GpuTexture],
) -> (Vec<wgpu::BindGroup>, wgpu::BindGroup) {
    let device = &ctx.device;
    let white = solid_texture(
        ctx,
        "placeholder white",
        wgpu::TextureFormat::Rgba8UnormSrgb,
        [255; 4],
    );
    let flat = solid_texture(
        ctx,
        "placeholder flat normal",
        wgpu::TextureFormat::Rgba8Unorm,
        [128, 128, 255, 255],
    );
    let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("material sampler"),
        address_mode_u: wgpu::AddressMode::Repeat,
        address_mode_v: wgpu::AddressMode::Repeat,
        address_mode_w: wgpu::AddressMode::Repeat,
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        mipmap_filter: wgpu::MipmapFilterMode::Linear,
        anisotropy_clamp: 8,
        ..Default::default()
    });
    let tex = |t: Option<u32>, fallback: &GpuTexture| -> wgpu::TextureView {
        t.and_then(|i| textures.get(i as usize))
            .map(|t| t.view.clone())
            .unwrap_or_else(|| fallback.view.clone())
    };
    let group = |label: &str, views: [wgpu::TextureView; 4]| {
        let mut entries: Vec<wgpu::BindGroupEntry<'_>> = views
            .iter()
            .enumerate()
            .map(|(i, v)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: wgpu::BindingResource::TextureView(v),
            })
            .collect();
        entries.push(wgpu::BindGroupEntry {
            binding: 4,
            resource: wgpu::BindingResource::Sampler(&sampler),
        });
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout,
            entries: &entries,
        })
    };
    let groups = scene
        .materials
        .iter()
        .enumerate()
        .map(|(i, m)| {
            group(
                &format!("material {i} {} bind group", m.name),
                [
                    tex(m.diffuse.texture, &white),
                    tex(m.specular.texture, &white),
                    tex(m.emission.texture, &white),
                    tex(m.normal_map, &flat),
                ],
            )
        })
        .collect();
    let empty = group(
        "empty material bind group",
        [
            white.view.clone(),
            white.view.clone(),
            white.view.clone(),
            flat.view.clone(),
        ],
    );
    (groups, empty)
}

/// The scene's materials as a storage buffer (one zeroed material when there are none).
fn material_buffer(device: &wgpu::Device, materials: &[GpuMaterial]) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    let bytes: Vec<u8> = if materials.is_empty() {
        vec![0; size_of::<GpuMaterial>()]
    } else {
        bytemuck::cast_slice(materials).to_vec()
    };
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("scene materials"),
        contents: &bytes,
        usage: wgpu::BufferUsages::STORAGE,
    })
}

/// The light-kind bits of the scene's lights (directional for the headlight).
pub fn light_variant(scene: &Scene) -> SurfaceVariant {
    let mut bits = if scene.has_headlight() {
        SurfaceVariant::DIRECTIONAL_LIGHTS
    } else {
        0
    };
    for l in &scene.lights {
        bits |= match l.kind {
            LightKind::Ambient => 0,
            LightKind::Directional => SurfaceVariant::DIRECTIONAL_LIGHTS,
            LightKind::Point => SurfaceVariant::POINT_LIGHTS,
            LightKind::Spot => SurfaceVariant::SPOT_LIGHTS,
        };
    }
    SurfaceVariant(bits)
}

/// The draws of a frame as [`GpuScene::prepare`] builds them.
#[derive(Default)]
pub struct DrawList {
    draws: Vec<GpuDraw>,
    /// Per-draw light lists: indices into the frame's lights.
    indices: Vec<u32>,
    items: Vec<DrawItem>,
}

impl DrawList {
    /// Step 2: the instance's light list, appended to `indices`: every directional light and
    /// every point light whose sphere, or spot light whose cone clipped to its radius, touches
    /// the instance's box — tested only for the lights `bins` finds near the box. Returns its
    /// (offset, count).
    fn light_list(
        &mut self,
        inst: &SceneInstance,
        light_world: &[&WorldLight],
        bins: &LightBins,
        candidates: &mut Vec<u32>,
    ) -> (u32, u32) {
        let offset = self.indices.len() as u32;
        bins.candidates(&inst.bounds, candidates);
        for &i in candidates.iter() {
            let l = light_world[i as usize];
            let touches = match l.kind {
                LightKind::Directional => true,
                LightKind::Spot => inst.bounds.touches_cone(&spot_cone(l)),
                _ => inst.bounds.touches_sphere(l.position, l.radius as f64),
            };
            if touches {
                self.indices.push(i);
            }
        }
        (offset, self.indices.len() as u32 - offset)
    }
}

/// A spot light's cone clipped to its radius.
fn spot_cone(l: &WorldLight) -> Cone {
    Cone {
        apex: l.position,
        axis: l.direction,
        cos_half: l.cos_outer as f64,
        radius: l.radius as f64,
    }
}

/// The frame's lights binned by their spheres (directional lights everywhere).
fn light_bins(light_world: &[&WorldLight]) -> LightBins {
    let spheres: Vec<(glam::DVec3, f64)> = light_world
        .iter()
        .map(|l| match l.kind {
            LightKind::Directional => (l.position, 0.0),
            LightKind::Spot => spot_cone(l).bounding_sphere(),
            _ => (l.position, l.radius as f64),
        })
        .collect();
    LightBins::new(&spheres)
}

/// Step 1 for lights: those that reach the view (counted), in upload order, as the GPU sees
/// them and as the world has them (ambient light is counted but not uploaded), then the
/// scene's headlight for this view when it has one (`headlight`, counted as a light).
fn cull_lights<'a>(
    scene: &'a Scene,
    view: &View,
    frustum: &Frustum,
    headlight: Option<&'a WorldLight>,
    counters: &mut Counters,
) -> (Vec<GpuLight>, Vec<&'a WorldLight>) {
    let mut lights = Vec::new();
    let mut light_world = Vec::new();
    for l in scene.world_lights.iter().chain(headlight) {
        let reaches = match l.kind {
            LightKind::Ambient | LightKind::Directional => true,
            LightKind::Point => frustum.intersects_sphere(l.position, l.radius as f64),
            LightKind::Spot => frustum.intersects_cone(&spot_cone(l)),
        };
        if reaches {
            counters.lights_in_view += 1;
            if l.kind != LightKind::Ambient {
                lights.push(GpuLight::new(l, view));
                light_world.push(l);
            }
        }
    }
    (lights, light_world)
}

/// `range` widened by the view distances of `bounds`' corners (clamped at 0).
fn widen_depth_range(range: [f32; 2], bounds: &crate::cull::Bounds, view: &View) -> [f32; 2] {
    let f = view.forward();
    let (mut lo, mut hi) = (range[0] as f64, range[1] as f64);
    for i in 0..8 {
        let c = glam::DVec3::new(
            if i & 1 == 0 {
                bounds.min.x
            } else {
                bounds.max.x
            },
            if i & 2 == 0 {
                bounds.min.y
            } else {
                bounds.max.y
            },
            if i & 4 == 0 {
                bounds.min.z
            } else {
                bounds.max.z
            },
        );
        let d = (c - view.eye).dot(f).max(0.0);
        lo = lo.min(d);
        hi = hi.max(d);
    }
    [lo as f32, hi as f32]
}

/// Step 4: opaque draws first, grouped by pipeline and material; transparent ones after, back
/// to front. Returns the number of opaque draws.
fn sort_items(items: &mut [DrawItem]) -> usize {
    items.sort_by(|a, b| {
        a.transparent.cmp(&b.transparent).then_with(|| {
            if a.transparent {
                b.depth.total_cmp(&a.depth)
            } else {
                (a.pipeline_key(), a.material, a.draw).cmp(&(b.pipeline_key(), b.material, b.draw))
            }
        })
    });
    items.iter().take_while(|i| !i.transparent).count()
}

/// What the frame's shader variants are chosen from: the scene's light kinds, and whether
/// every feature is forced on (`--all-features`, the everything-on build of
/// docs/FEATURES.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameFeatures {
    pub light_variant: SurfaceVariant,
    pub all_features: bool,
}

/// Every material bit of [`SurfaceVariant`] that needs UVs (textures and normal map; not
/// blending, alpha test or vertex colour).
pub const ALL_MATERIAL_BITS: u32 = SurfaceVariant::DIFFUSE_TEXTURE
    | SurfaceVariant::SPECULAR_TEXTURE
    | SurfaceVariant::EMISSION_TEXTURE
    | SurfaceVariant::NORMAL_MAP;
/// Every light-kind bit of [`SurfaceVariant`].
pub const ALL_LIGHT_BITS: u32 =
    SurfaceVariant::POINT_LIGHTS | SurfaceVariant::SPOT_LIGHTS | SurfaceVariant::DIRECTIONAL_LIGHTS;

/// The variant a submesh of `mesh` with `material` draws with: the material's features
/// limited to the streams the mesh has, plus the scene's light kinds `light_variant`. With
/// `all_features`, every material and light bit the mesh's streams allow (the placeholders
/// stand in for missing textures).
pub fn surface_variant(
    scene: &Scene,
    light_variant: SurfaceVariant,
    all_features: bool,
    mesh: usize,
    material: u32,
) -> SurfaceVariant {
    let (uvs, tangents, colors) = scene
        .meshes
        .get(mesh)
        .map(|m| (m.has_uvs, m.has_tangents, m.has_colors))
        .unwrap_or((false, false, false));
    let Some(m) = scene.materials.get(material as usize) else {
        return light_variant;
    };
    let mut v = light_variant.0;
    if all_features {
        v |= ALL_LIGHT_BITS;
        if uvs {
            v |= ALL_MATERIAL_BITS & !SurfaceVariant::NORMAL_MAP;
            if tangents {
                v |= SurfaceVariant::NORMAL_MAP;
            }
            if !m.is_transparent() {
                v |= SurfaceVariant::ALPHA_TEST;
            }
        }
        if colors {
            v |= SurfaceVariant::VERTEX_COLOR;
        }
    }
    if uvs {
        if m.diffuse.texture.is_some() {
            v |= SurfaceVariant::DIFFUSE_TEXTURE;
        }
        if m.specular.texture.is_some() {
            v |= SurfaceVariant::SPECULAR_TEXTURE;
        }
        if m.emission.texture.is_some() {
            v |= SurfaceVariant::EMISSION_TEXTURE;
        }
        if m.normal_map.is_some() && tangents {
            v |= SurfaceVariant::NORMAL_MAP;
        }
        if m.alpha_test && m.diffuse.texture.is_some() && !m.is_transparent() {
            v |= SurfaceVariant::ALPHA_TEST;
        }
    }
    if m.vertex_color && colors {
        v |= SurfaceVariant::VERTEX_COLOR;
    }
    if m.is_transparent() {
        v |= SurfaceVariant::ALPHA_BLEND;
    }
    SurfaceVariant(v)
}

/// Steps 1 to 4 of the module doc, on the CPU: the frame's culled, sorted draw list, light
/// lists and constants for `view`, without touching the GPU. `drawable(i)` says whether mesh
/// `i` is on the GPU (meshes without vertices or indices are not uploaded).
/// [`GpuScene::prepare`] uploads what this returns; `player info` plans from it.
pub fn build_frame(
    scene: &Scene,
    view: &View,
    width: u32,
    height: u32,
    time: f32,
    features: FrameFeatures,
    drawable: &dyn Fn(usize) -> bool,
) -> (FrameData, DrawList, GpuFrame) {
    let (width, height) = (width.max(1), height.max(1));
    let aspect = width as f32 / height as f32;
    let view_proj = view.view_projection(aspect);
    let frustum = Frustum::of_view(view, aspect);
    let headlight = scene.headlight_for(view);
    let mut counters = Counters {
        instances_total: scene.instances.len() as u32,
        lights_total: scene.lights.len() as u32 + u32::from(headlight.is_some()),
        ..Default::default()
    };
    let (lights, light_world) =
        cull_lights(scene, view, &frustum, headlight.as_ref(), &mut counters);
    let mut list = DrawList::default();
    let mut depth_range = [f32::INFINITY, 0.0f32];
    let bins = light_bins(&light_world);
    let mut candidates = Vec::new();
    let mut boxes = Vec::with_capacity(scene.instances.len());
    for inst in &scene.instances {
        let mut boxed = |state| {
            if inst.bounds.min.cmple(inst.bounds.max).all() {
                boxes.push(InstanceBox {
                    min: (inst.bounds.min - view.eye).as_vec3().to_array(),
                    max: (inst.bounds.max - view.eye).as_vec3().to_array(),
                    state,
                });
            }
        };
        // Step 1: instances outside the frustum (or without a mesh) are skipped.
        if !frustum.intersects_box(&inst.bounds) {
            boxed(BoxState::Culled);
            continue;
        }
        let scene_mesh = match scene.meshes.get(inst.mesh) {
            Some(m) if drawable(inst.mesh) => m,
            _ => {
                boxed(BoxState::NoMesh);
                continue;
            }
        };
        boxed(BoxState::Drawn);
        counters.instances_visible += 1;
        counters.vertices += scene_mesh.vertex_count as u64;
        depth_range = widen_depth_range(depth_range, &inst.bounds, view);
        let lights = list.light_list(inst, &light_world, &bins, &mut candidates);
        push_draws(
            features,
            &mut list,
            &mut counters,
            scene,
            view,
            inst,
            scene_mesh,
            lights,
        );
    }
    let opaque_count = sort_items(&mut list.items);
    let light_variant = if features.all_features {
        SurfaceVariant(features.light_variant.0 | ALL_LIGHT_BITS)
    } else {
        features.light_variant
    };
    let gpu_frame = GpuFrame {
        view_proj: view_proj.to_cols_array(),
        ambient: scene.shading_ambient().extend(0.0).to_array(),
        viewport: [
            width as f32,
            height as f32,
            1.0 / width as f32,
            1.0 / height as f32,
        ],
        light_count: lights.len() as u32,
        draw_count: list.draws.len() as u32,
        time,
        flags: 0,
    };
    let frame = FrameData {
        view: *view,
        width,
        height,
        view_proj,
        items: std::mem::take(&mut list.items),
        opaque_count,
        counters,
        lights,
        light_variant,
        all_features: features.all_features,
        depth_range: if depth_range[0] <= depth_range[1] {
            depth_range
        } else {
            [0.0, 0.0]
        },
        boxes,
    };
    (frame, list, gpu_frame)
}

/// Step 3: one draw per submesh of a visible instance, its model matrix made eye-relative
/// in f64, sharing the instance's light list `(offset, count)`.
#[allow(
    clippy::too_many_arguments,
    reason = "the frame's accumulators, then the instance and what it is drawn from"
)]
fn push_draws(
    features: FrameFeatures,
    list: &mut DrawList,
    counters: &mut Counters,
    scene: &Scene,
    view: &View,
    inst: &SceneInstance,
    scene_mesh: &SceneMesh,
    (light_offset, light_count): (u32, u32),
) {
    let world: DMat4 = scene.world[inst.node];
    let model = view.relative_matrix(&world);
    let m3 = DMat3::from_mat4(world);
    let det = m3.determinant();
    let normal = if det.abs() > 1e-300 && det.is_finite() {
        m3.inverse().transpose()
    } else {
        DMat3::IDENTITY
    }
    .as_mat3();
    let mirrored = det < 0.0;
    let depth = (inst.bounds.center() - view.eye).dot(view.forward()) as f32;
    for (s, sub) in scene_mesh.submeshes.iter().enumerate() {
        if sub.index_count == 0 {
            continue;
        }
        let material = inst.materials.get(s).copied().unwrap_or(0);
        let draw = list.draws.len() as u32;
        list.draws.push(GpuDraw {
            model: model.to_cols_array(),
            normal_matrix: [
                normal.x_axis.extend(0.0).to_array(),
                normal.y_axis.extend(0.0).to_array(),
                normal.z_axis.extend(0.0).to_array(),
            ],
            material,
            light_offset,
            light_count,
            flags: if mirrored {
                DRAW_NEGATIVE_DETERMINANT
            } else {
                0
            },
        });
        let m = scene.materials.get(material as usize);
        list.items.push(DrawItem {
            draw,
            mesh: inst.mesh as u32,
            first_index: sub.first_index,
            index_count: sub.index_count,
            material,
            variant: surface_variant(
                scene,
                features.light_variant,
                features.all_features,
                inst.mesh,
                material,
            ),
            double_sided: m.is_some_and(|m| m.double_sided),
            mirrored,
            transparent: m.is_some_and(|m| m.is_transparent()),
            depth,
        });
        counters.draw_calls += 1;
        counters.triangles += sub.index_count as u64 / 3;
    }
}

impl GpuScene {
    /// Uploads the pack and builds what every frame binds, in order:
    ///
    /// 1. the meshes, straight from the map;
    /// 2. the textures; those the adapter cannot take (BC without the feature, odd sizes) are
    ///    replaced by magenta placeholders, each with a printed warning;
    /// 3. the bind-group layouts of groups 0 and 1;
    /// 4. a warning for each material whose textures need streams its mesh lacks;
    /// 5. a group 1 per material (and one of placeholders for passes that bind none);
    /// 6. the material buffer and the growable per-frame buffers, and group 0 over them.
    ///
    /// Ends by submitting the upload (no command buffer: wgpu's pending copies), so that a
    /// caller that waits for the GPU has the scene on it and wgpu's staging freed.
    pub fn new(ctx: &GpuContext, pack: &ArchivedPack, scene: &Scene) -> GpuScene {
        Self::upload(ctx, pack, None, scene)
    }

    /// [`new`](Self::new) for the pack of `file`, releasing the mapped pages of every blob
    /// from this process once they are copied ([`PackFile::release`]): what the player does.
    pub fn from_file(ctx: &GpuContext, file: &PackFile, scene: &Scene) -> GpuScene {
        Self::upload(ctx, file.pack(), Some(file), scene)
    }

    fn upload(
        ctx: &GpuContext,
        pack: &ArchivedPack,
        file: Option<&PackFile>,
        scene: &Scene,
    ) -> GpuScene {
        let device = &ctx.device;
        let mut warnings = Vec::new();
        let meshes: Vec<Option<GpuMesh>> = pack
            .meshes
            .iter()
            .enumerate()
            .map(|(i, m)| pack::upload_mesh(device, i, m, file))
            .collect();
        let textures = upload_textures(ctx, pack, file, &mut warnings);
        let uploaded_bytes = meshes.iter().flatten().map(|m| m.bytes).sum::<u64>()
            + textures.iter().map(|t| t.bytes).sum::<u64>();
        let frame_layout = frame_layout(device);
        let material_layout = material_layout(device);
        warnings.extend(missing_stream_warnings(scene));
        let (material_bind_groups, empty_material_bind_group) =
            material_bind_groups(ctx, &material_layout, scene, &textures);
        let materials: Vec<GpuMaterial> = scene.materials.iter().map(GpuMaterial::new).collect();
        let material_buffer = material_buffer(device, &materials);
        let frame_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("scene frame constants"),
            size: size_of::<GpuFrame>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let storage = wgpu::BufferUsages::STORAGE;
        let draws = Growable::new(device, "scene draws", storage);
        let lights = Growable::new(device, "scene lights", storage);
        let light_indices = Growable::new(device, "scene light lists", storage);
        let frame_bind_group = Self::make_frame_bind_group(
            device,
            &frame_layout,
            &frame_buffer,
            &draws.buffer,
            &lights.buffer,
            &light_indices.buffer,
            &material_buffer,
        );
        ctx.queue.submit([]);
        GpuScene {
            meshes,
            textures,
            materials,
            frame_layout,
            material_layout,
            material_bind_groups,
            empty_material_bind_group,
            frame_buffer,
            draws,
            lights,
            light_indices,
            material_buffer,
            frame_bind_group,
            uploaded_bytes,
            warnings,
            light_variant: light_variant(scene),
            all_features: false,
        }
    }

    fn make_frame_bind_group(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        frame: &wgpu::Buffer,
        draws: &wgpu::Buffer,
        lights: &wgpu::Buffer,
        light_indices: &wgpu::Buffer,
        materials: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("scene frame bind group"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: frame.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: draws.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: lights.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: light_indices.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: materials.as_entire_binding(),
                },
            ],
        })
    }

    /// Takes the light kinds of `scene` again after its lights were replaced (`player bench`
    /// generates point lights for scenes that have none): the shader variants follow them.
    pub fn refresh_light_kinds(&mut self, scene: &Scene) {
        self.light_variant = light_variant(scene);
    }

    /// Bytes held on the GPU: (buffers: meshes, materials and the per-frame buffers at their
    /// current size; textures).
    pub fn memory_bytes(&self) -> (u64, u64) {
        let meshes: u64 = self.meshes.iter().flatten().map(|m| m.bytes).sum();
        let frame = self.frame_buffer.size()
            + self.draws.buffer.size()
            + self.lights.buffer.size()
            + self.light_indices.buffer.size()
            + self.material_buffer.size();
        let textures = self.textures.iter().map(|t| t.bytes).sum();
        (meshes + frame, textures)
    }

    /// Group 0 for this frame.
    pub fn frame_bind_group(&self) -> &wgpu::BindGroup {
        &self.frame_bind_group
    }

    /// The variant a submesh of `mesh` with `material` draws with ([`surface_variant`] with
    /// the scene's light kinds).
    pub fn variant(&self, scene: &Scene, mesh: usize, material: u32) -> SurfaceVariant {
        surface_variant(scene, self.light_variant, self.all_features, mesh, material)
    }

    /// Culls, builds the draw list and light lists ([`build_frame`], on the CPU), and uploads
    /// the frame. `time` is passed to the shaders.
    pub fn prepare(
        &mut self,
        ctx: &GpuContext,
        scene: &Scene,
        view: &View,
        width: u32,
        height: u32,
        time: f32,
    ) -> FrameData {
        let meshes = &self.meshes;
        let (frame, list, gpu_frame) = build_frame(
            scene,
            view,
            width,
            height,
            time,
            FrameFeatures {
                light_variant: self.light_variant,
                all_features: self.all_features,
            },
            &|i| matches!(meshes.get(i), Some(Some(_))),
        );
        self.upload_frame(ctx, &gpu_frame, &list, &frame.lights);
        frame
    }

    /// The frame's light buffer (group 0, binding 2), for passes that bind it themselves (the
    /// light grid's compute passes).
    pub fn lights_buffer(&self) -> &wgpu::Buffer {
        &self.lights.buffer
    }

    /// Step 5: writes the frame's buffers (rebuilding group 0 when one grew).
    fn upload_frame(
        &mut self,
        ctx: &GpuContext,
        frame: &GpuFrame,
        list: &DrawList,
        lights: &[GpuLight],
    ) {
        ctx.queue
            .write_buffer(&self.frame_buffer, 0, bytemuck::bytes_of(frame));
        let mut grew = self.draws.write(ctx, bytemuck::cast_slice(&list.draws));
        grew |= self.lights.write(ctx, bytemuck::cast_slice(lights));
        grew |= self
            .light_indices
            .write(ctx, bytemuck::cast_slice(&list.indices));
        if grew {
            self.frame_bind_group = Self::make_frame_bind_group(
                &ctx.device,
                &self.frame_layout,
                &self.frame_buffer,
                &self.draws.buffer,
                &self.lights.buffer,
                &self.light_indices.buffer,
                &self.material_buffer,
            );
        }
    }

    /// Binds the item's vertex and index buffers (in [`vertex_layouts`] order) and draws it.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, item: &DrawItem) {
        let Some(Some(mesh)) = self.meshes.get(item.mesh as usize) else {
            return;
        };
        let mut slot = 0;
        let mut bind = |pass: &mut wgpu::RenderPass<'_>, b: &wgpu::Buffer| {
            pass.set_vertex_buffer(slot, b.slice(..));
            slot += 1;
        };
        bind(pass, &mesh.positions);
        bind(pass, &mesh.normals);
        if item.variant.uses_uvs() {
            match &mesh.uvs {
                Some(b) => bind(pass, b),
                None => return,
            }
        }
        if item.variant.has(SurfaceVariant::NORMAL_MAP) {
            match &mesh.tangents {
                Some(b) => bind(pass, b),
                None => return,
            }
        }
        if item.variant.has(SurfaceVariant::VERTEX_COLOR) {
            match &mesh.colors {
                Some(b) => bind(pass, b),
                None => return,
            }
        }
        pass.set_index_buffer(mesh.indices.slice(..), mesh.index_format);
        let end = item
            .first_index
            .saturating_add(item.index_count)
            .min(mesh.index_count);
        pass.draw_indexed(item.first_index.min(end)..end, 0, item.draw..item.draw + 1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;
    use glam::DVec3;
    use shadelab_format::{self as format, Node, TransformOp, NONE};

    /// Three instances of the test triangle (x, y ∈ [0, 1], z = 0) in front of, behind and
    /// across the view of a camera at z = 5 looking down −Z; two transparent ones at
    /// different depths; a light near the first and one far behind the camera.
    fn pack() -> format::Pack {
        let mut p = testing::triangle_pack();
        let node = |name: &str, t: [f32; 3], s: [f32; 3]| Node {
            name: name.into(),
            parent: NONE,
            ops: vec![TransformOp::Translate(t), TransformOp::Scale(s)],
        };
        p.nodes = vec![
            node("front", [0.0, 0.0, 0.0], [1.0; 3]),
            node("behind", [0.0, 0.0, 10.0], [1.0; 3]),
            // Spans the view from far left to far right, no corner inside.
            node("across", [-500.0, -0.5, -5.0], [1000.0, 1.0, 1.0]),
            node("glass near", [0.0, 0.0, 2.0], [1.0; 3]),
            node("glass far", [0.0, 0.0, -2.0], [1.0; 3]),
            node("lamp near", [0.5, 0.5, 1.0], [1.0; 3]),
            node("lamp behind", [0.0, 0.0, 50.0], [1.0; 3]),
        ];
        let mut glass = testing::grey_material();
        glass.opacity = 0.5;
        p.materials.push(glass);
        let inst = |node: u32, material: u32| format::MeshInstance {
            node,
            mesh: 0,
            materials: vec![material],
            world_aabb: p.mesh_instances[0].world_aabb,
        };
        p.mesh_instances = vec![inst(0, 0), inst(1, 0), inst(2, 0), inst(3, 1), inst(4, 1)];
        let mut near = p.lights[0].clone();
        near.node = 5;
        near.radius = 1.0;
        let mut behind = near.clone();
        behind.node = 6;
        p.lights = vec![near, behind];
        p
    }

    #[test]
    fn culls_counts_builds_light_lists_and_sorts_transparent_back_to_front() {
        let ctx = GpuContext::headless().expect("a GPU adapter (lavapipe in CI)");
        let bytes = format::to_bytes(&pack()).unwrap();
        let mut aligned = rkyv::util::AlignedVec::<16>::new();
        aligned.extend_from_slice(&bytes);
        let archived = format::access(&aligned).unwrap();
        let scene = Scene::from_pack(archived);
        let mut gpu = GpuScene::new(&ctx, archived, &scene);
        let view = View::looking(DVec3::new(0.5, 0.5, 5.0), DVec3::NEG_Z, DVec3::Y, 60.0, 0.1);
        let f = gpu.prepare(&ctx, &scene, &view, 320, 180, 0.0);
        let c = f.counters;
        assert_eq!(c.instances_total, 5);
        assert_eq!(c.instances_visible, 4, "{c:?}"); // all but "behind"
        assert_eq!(c.draw_calls, 4);
        assert_eq!(c.triangles, 4);
        assert_eq!(c.vertices, 12);
        assert_eq!(c.lights_total, 2);
        assert_eq!(c.lights_in_view, 1);
        assert_eq!(f.lights.len(), 1);
        // Opaque first, then the transparent ones far to near.
        assert_eq!(f.opaque_count, 2);
        let t = f.transparent();
        assert_eq!(t.len(), 2);
        assert!(t[0].depth > t[1].depth, "{t:?}");
        assert!(t.iter().all(|i| i.variant.has(SurfaceVariant::ALPHA_BLEND)));
        // Eye-relative lights: the near lamp sits 4 m in front of the eye.
        let p = glam::Vec3::from(f.lights[0].position);
        assert!((p - glam::Vec3::new(0.0, 0.0, -4.0)).length() < 1e-6, "{p}");
        assert!(ctx.take_errors().is_empty());
    }
}
