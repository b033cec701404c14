//! What the three deferred techniques share: the precision settings ([`GBufferSettings`]), the
//! G-buffer formats, the per-frame uniform of their own passes ([`GpuDeferredFrame`], WGSL
//! `shaders/gbuffer.inc.wgsl`), a pipeline cache for passes that draw the scene's geometry
//! ([`SurfacePass`]: G-buffer, material and transparent passes) and small bind-group helpers.
//!
//! # Precision settings and their defaults
//!
//! | setting | values | default | what it changes |
//! |---|---|---|---|
//! | [`NormalEncoding`] | `Octahedral16`, `Rgba8`, `Rgba16Float` | `Octahedral16` | the G-buffer normal: 4, 4 or 8 bytes per pixel |
//! | [`LightFormat`] | `Rgba16Float`, `Rgba32Float`, `Rg11b10Float` | `Rgba16Float` | each light buffer of deferred and inferred lighting: 8, 16 or 4 bytes per pixel |
//! | `inferred_scale` | 0.1 ..= 1.0 per axis | 0.7 | inferred lighting's G-buffer and light-buffer resolution |
//!
//! - `Octahedral16` maps the unit normal to the octahedron's square and stores two 16-bit unorm
//!   values packed into an `R32Uint` texel (`pack2x16unorm`): the bits of `Rg16Unorm`, which
//!   needs the optional `TEXTURE_FORMAT_16BIT_NORM` feature, on every adapter. Angular error
//!   below 1e-4 rad.
//! - `Rgba8` stores `n·½ + ½` in `Rgba8Unorm`, the classic layout (angular error up to about
//!   0.5°, visible in tight highlights); `Rgba16Float` stores `n` as it is.
//! - `Rgba32Float` light buffers need `FLOAT32_BLENDABLE` (lights add by blending) and
//!   `Rg11b10Float` needs `RG11B10UFLOAT_RENDERABLE`. Without the feature the renderer falls
//!   back to `Rgba16Float` and prints a warning ([`GBufferSettings::resolved`]).
//!
//! Every default layout stays within wgpu's default 32 bytes per sample of colour attachments
//! (counted by wgpu's table, where `Rgba8*` costs 8; see [`attachment_cost`]); so do all the
//! settings' combinations.

use std::collections::HashMap;
use std::fmt;
use std::str::FromStr;

use glam::Mat4;

use crate::gpu::{Capabilities, GpuContext};
use crate::renderer::gpu_scene::{vertex_layouts, DrawItem, FrameData, GpuScene, PipelineKey};
use crate::renderer::targets;
use crate::shaders::{ShaderError, ShaderKey, ShaderLibrary, SurfaceVariant};

/// The WGSL files of the deferred techniques (each technique registers all of them, plus
/// `forward.wgsl` for its transparent objects).
pub const SHADERS: &[(&str, &str)] = &[
    (
        "gbuffer.inc.wgsl",
        include_str!("../../../shaders/gbuffer.inc.wgsl"),
    ),
    (
        "gbuffer.wgsl",
        include_str!("../../../shaders/gbuffer.wgsl"),
    ),
    (
        "light_volume.wgsl",
        include_str!("../../../shaders/light_volume.wgsl"),
    ),
    (
        "deferred_material.wgsl",
        include_str!("../../../shaders/deferred_material.wgsl"),
    ),
    (
        "inferred_material.wgsl",
        include_str!("../../../shaders/inferred_material.wgsl"),
    ),
    (
        "forward.wgsl",
        include_str!("../../../shaders/forward.wgsl"),
    ),
];

/// Deferred shading's albedo target: m_d (alpha unused). A float target so that material
/// colours are kept as forward shading uses them (8-bit sRGB would add up to half a step).
pub const ALBEDO_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// Deferred shading's specular target: m_s and the exponent s.
pub const SPECULAR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// The thin G-buffer's exponent s.
pub const EXPONENT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R16Float;
/// Inferred lighting's object id: (draw index, octahedral vertex normal packed 2×16 bits).
pub const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rg32Uint;
/// The id of texels no object covers.
pub const ID_CLEAR: u32 = u32::MAX;

/// Variant bits a G-buffer pass with material colours needs (no light kinds, no blending).
pub const MATERIAL_BITS: u32 = SurfaceVariant::DIFFUSE_TEXTURE
    | SurfaceVariant::SPECULAR_TEXTURE
    | SurfaceVariant::EMISSION_TEXTURE
    | SurfaceVariant::NORMAL_MAP;
/// Variant bits of a material pass: the colour slots (normals come from the light buffers).
pub const COLOUR_BITS: u32 = SurfaceVariant::DIFFUSE_TEXTURE
    | SurfaceVariant::SPECULAR_TEXTURE
    | SurfaceVariant::EMISSION_TEXTURE;

/// How the G-buffer stores normals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum NormalEncoding {
    /// Octahedral, 2 × 16-bit unorm packed in `R32Uint` (4 bytes per pixel).
    #[default]
    Octahedral16,
    /// `n·½ + ½` in `Rgba8Unorm` (4 bytes per pixel; 8 in wgpu's attachment table).
    Rgba8,
    /// `n` in `Rgba16Float` (8 bytes per pixel).
    Rgba16Float,
}

impl NormalEncoding {
    pub const ALL: [NormalEncoding; 3] = [
        NormalEncoding::Octahedral16,
        NormalEncoding::Rgba8,
        NormalEncoding::Rgba16Float,
    ];

    pub fn format(self) -> wgpu::TextureFormat {
        match self {
            NormalEncoding::Octahedral16 => wgpu::TextureFormat::R32Uint,
            NormalEncoding::Rgba8 => wgpu::TextureFormat::Rgba8Unorm,
            NormalEncoding::Rgba16Float => wgpu::TextureFormat::Rgba16Float,
        }
    }

    /// The WGSL define that selects the encoding (`shaders/gbuffer.inc.wgsl`).
    pub fn define(self) -> &'static str {
        match self {
            NormalEncoding::Octahedral16 => "NORMAL_OCT16",
            NormalEncoding::Rgba8 => "NORMAL_RGBA8",
            NormalEncoding::Rgba16Float => "NORMAL_RGBA16F",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            NormalEncoding::Octahedral16 => "octahedral16",
            NormalEncoding::Rgba8 => "rgba8",
            NormalEncoding::Rgba16Float => "rgba16f",
        }
    }

    /// The sample type the shaders read it with.
    pub fn sample_type(self) -> wgpu::TextureSampleType {
        match self {
            NormalEncoding::Octahedral16 => wgpu::TextureSampleType::Uint,
            _ => wgpu::TextureSampleType::Float { filterable: false },
        }
    }
}

/// The format of deferred and inferred lighting's two light buffers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum LightFormat {
    #[default]
    Rgba16Float,
    /// Needs `FLOAT32_BLENDABLE`.
    Rgba32Float,
    /// Needs `RG11B10UFLOAT_RENDERABLE`.
    Rg11b10Float,
}

impl LightFormat {
    pub const ALL: [LightFormat; 3] = [
        LightFormat::Rgba16Float,
        LightFormat::Rgba32Float,
        LightFormat::Rg11b10Float,
    ];

    pub fn format(self) -> wgpu::TextureFormat {
        match self {
            LightFormat::Rgba16Float => wgpu::TextureFormat::Rgba16Float,
            LightFormat::Rgba32Float => wgpu::TextureFormat::Rgba32Float,
            LightFormat::Rg11b10Float => wgpu::TextureFormat::Rg11b10Ufloat,
        }
    }

    /// The optional feature this format needs as an additively blended target.
    pub fn required_feature(self) -> Option<(wgpu::Features, &'static str)> {
        match self {
            LightFormat::Rgba16Float => None,
            LightFormat::Rgba32Float => {
                Some((wgpu::Features::FLOAT32_BLENDABLE, "FLOAT32_BLENDABLE"))
            }
            LightFormat::Rg11b10Float => Some((
                wgpu::Features::RG11B10UFLOAT_RENDERABLE,
                "RG11B10UFLOAT_RENDERABLE",
            )),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            LightFormat::Rgba16Float => "rgba16f",
            LightFormat::Rgba32Float => "rgba32f",
            LightFormat::Rg11b10Float => "rg11b10f",
        }
    }
}

impl fmt::Display for NormalEncoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for LightFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown setting value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {value:?}; known: {known}")]
pub struct UnknownSetting {
    pub what: &'static str,
    pub value: String,
    pub known: &'static str,
}

impl FromStr for NormalEncoding {
    type Err = UnknownSetting;
    fn from_str(s: &str) -> Result<Self, UnknownSetting> {
        NormalEncoding::ALL
            .into_iter()
            .find(|e| e.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownSetting {
                what: "normal encoding",
                value: s.to_string(),
                known: "octahedral16, rgba8, rgba16f",
            })
    }
}

impl FromStr for LightFormat {
    type Err = UnknownSetting;
    fn from_str(s: &str) -> Result<Self, UnknownSetting> {
        LightFormat::ALL
            .into_iter()
            .find(|e| e.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownSetting {
                what: "light-buffer format",
                value: s.to_string(),
                known: "rgba16f, rgba32f, rg11b10f",
            })
    }
}

/// The precision knobs of the deferred techniques (forward shading ignores them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GBufferSettings {
    pub normal_encoding: NormalEncoding,
    pub light_format: LightFormat,
    /// Inferred lighting's resolution per axis, as a fraction of the output; clamped to
    /// [`MIN_INFERRED_SCALE`](Self::MIN_INFERRED_SCALE)..=1 (anything not finite: the default).
    pub inferred_scale: f32,
}

impl Default for GBufferSettings {
    fn default() -> Self {
        GBufferSettings {
            normal_encoding: NormalEncoding::default(),
            light_format: LightFormat::default(),
            inferred_scale: Self::DEFAULT_INFERRED_SCALE,
        }
    }
}

impl GBufferSettings {
    pub const DEFAULT_INFERRED_SCALE: f32 = 0.7;
    pub const MIN_INFERRED_SCALE: f32 = 0.1;

    /// The inferred scale actually used.
    pub fn inferred_scale(&self) -> f32 {
        if self.inferred_scale.is_finite() {
            self.inferred_scale.clamp(Self::MIN_INFERRED_SCALE, 1.0)
        } else {
            Self::DEFAULT_INFERRED_SCALE
        }
    }

    /// The size of inferred lighting's buffers for an output of `width` × `height` (each axis
    /// scaled and rounded, at least 1).
    pub fn scaled_size(&self, width: u32, height: u32) -> (u32, u32) {
        let s = self.inferred_scale() as f64;
        let f = |v: u32| ((v.max(1) as f64 * s).round() as u32).clamp(1, v.max(1));
        (f(width), f(height))
    }

    /// The settings this device can run: a light format whose feature is missing falls back
    /// to `Rgba16Float`, and the reason is returned (and should be shown).
    pub fn resolved(&self, caps: &Capabilities) -> (GBufferSettings, Vec<String>) {
        let mut out = *self;
        let mut warnings = Vec::new();
        if let Some((feature, name)) = self.light_format.required_feature() {
            if !caps.features.contains(feature) {
                warnings.push(format!(
                    "light-buffer format {} needs the {name} feature, which this adapter lacks: \
                     using {} instead",
                    self.light_format,
                    LightFormat::Rgba16Float
                ));
                out.light_format = LightFormat::Rgba16Float;
            }
        }
        out.inferred_scale = self.inferred_scale();
        (out, warnings)
    }

    /// [`resolved`](Self::resolved), printing each fallback as a warning of `technique`.
    pub fn resolved_for(&self, caps: &Capabilities, technique: &str) -> GBufferSettings {
        let (settings, warnings) = self.resolved(caps);
        for w in warnings {
            eprintln!("warning: {technique}: {w}");
        }
        settings
    }

    /// One line for reports.
    pub fn line(&self) -> String {
        format!(
            "normals {}, light buffers {}, inferred scale {}",
            self.normal_encoding,
            self.light_format,
            self.inferred_scale()
        )
    }
}

/// Bytes per sample of a set of colour attachments as wgpu counts them against
/// `max_color_attachment_bytes_per_sample` (each attachment aligned to its component size,
/// `Rgba8*` costing 8).
pub fn attachment_cost(formats: &[wgpu::TextureFormat]) -> u32 {
    let mut total = 0u32;
    for f in formats {
        let align = f.target_component_alignment().unwrap_or(1).max(1);
        total = total.next_multiple_of(align) + f.target_pixel_byte_cost().unwrap_or(0);
    }
    total
}

/// `DeferredFrame` in `shaders/gbuffer.inc.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuDeferredFrame {
    /// Clip → eye-relative world (inverse of the frame's view-projection).
    pub inv_view_proj: [f32; 16],
    /// Width, height, 1/width, 1/height of the G-buffer and light buffers.
    pub gbuffer_size: [f32; 4],
    /// The same for the output.
    pub output_size: [f32; 4],
    /// Inferred lighting's filter: relative plane tolerance, cosine of the largest normal
    /// difference, absolute plane tolerance (metres), unused.
    pub filter: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<GpuDeferredFrame>() == 112);

impl GpuDeferredFrame {
    pub fn new(frame: &FrameData, gbuffer: (u32, u32), filter: [f32; 4]) -> GpuDeferredFrame {
        let inv = frame.view_proj.as_dmat4().inverse();
        let inv = if inv.is_finite() {
            inv.as_mat4()
        } else {
            Mat4::IDENTITY
        };
        let size = |w: u32, h: u32| {
            let (w, h) = (w.max(1) as f32, h.max(1) as f32);
            [w, h, 1.0 / w, 1.0 / h]
        };
        GpuDeferredFrame {
            inv_view_proj: inv.to_cols_array(),
            gbuffer_size: size(gbuffer.0, gbuffer.1),
            output_size: size(frame.width, frame.height),
            filter,
        }
    }
}

/// A uniform buffer holding one [`GpuDeferredFrame`].
pub struct DeferredUniform {
    pub buffer: wgpu::Buffer,
}

impl DeferredUniform {
    pub fn new(device: &wgpu::Device, label: &str) -> DeferredUniform {
        DeferredUniform {
            buffer: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("{label} deferred frame uniform")),
                size: std::mem::size_of::<GpuDeferredFrame>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        }
    }

    pub fn write(&self, ctx: &GpuContext, value: &GpuDeferredFrame) {
        ctx.queue
            .write_buffer(&self.buffer, 0, bytemuck::bytes_of(value));
    }
}

/// Bind-group layout entries of the deferred passes (group 2).
pub mod entry {
    pub fn uniform(binding: u32) -> wgpu::BindGroupLayoutEntry {
        wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }
    }

    pub fn storage(binding: u32) -> wgpu::BindGroupLayoutEntry {
        wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }
    }

    pub fn texture(
        binding: u32,
        sample_type: wgpu::TextureSampleType,
    ) -> wgpu::BindGroupLayoutEntry {
        wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type,
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        }
    }

    /// An unfilterable float texture (read with `textureLoad`).
    pub fn float(binding: u32) -> wgpu::BindGroupLayoutEntry {
        texture(
            binding,
            wgpu::TextureSampleType::Float { filterable: false },
        )
    }

    pub fn depth(binding: u32) -> wgpu::BindGroupLayoutEntry {
        texture(binding, wgpu::TextureSampleType::Depth)
    }
}

/// A bind group whose entries are `resources` at bindings 0, 1, 2…
pub fn bind_group(
    device: &wgpu::Device,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    resources: &[wgpu::BindingResource<'_>],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry<'_>> = resources
        .iter()
        .enumerate()
        .map(|(i, r)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: r.clone(),
        })
        .collect();
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// A colour attachment that clears to `clear` (or loads when `None`) and stores.
pub fn color_attachment(
    view: &wgpu::TextureView,
    clear: Option<wgpu::Color>,
) -> Option<wgpu::RenderPassColorAttachment<'_>> {
    Some(wgpu::RenderPassColorAttachment {
        view,
        depth_slice: None,
        resolve_target: None,
        ops: wgpu::Operations {
            load: match clear {
                Some(c) => wgpu::LoadOp::Clear(c),
                None => wgpu::LoadOp::Load,
            },
            store: wgpu::StoreOp::Store,
        },
    })
}

/// A depth attachment cleared to the far plane and stored.
pub fn depth_clear(view: &wgpu::TextureView) -> Option<wgpu::RenderPassDepthStencilAttachment<'_>> {
    Some(wgpu::RenderPassDepthStencilAttachment {
        view,
        depth_ops: Some(wgpu::Operations {
            load: wgpu::LoadOp::Clear(targets::DEPTH_CLEAR),
            store: wgpu::StoreOp::Store,
        }),
        stencil_ops: None,
    })
}

/// A read-only depth attachment (it may be sampled in the same pass).
pub fn depth_read_only(
    view: &wgpu::TextureView,
) -> Option<wgpu::RenderPassDepthStencilAttachment<'_>> {
    Some(wgpu::RenderPassDepthStencilAttachment {
        view,
        depth_ops: None,
        stencil_ops: None,
    })
}

/// Additive blending (light accumulation).
pub const ADDITIVE: wgpu::BlendState = wgpu::BlendState {
    color: wgpu::BlendComponent {
        src_factor: wgpu::BlendFactor::One,
        dst_factor: wgpu::BlendFactor::One,
        operation: wgpu::BlendOperation::Add,
    },
    alpha: wgpu::BlendComponent {
        src_factor: wgpu::BlendFactor::One,
        dst_factor: wgpu::BlendFactor::One,
        operation: wgpu::BlendOperation::Add,
    },
};

/// A colour target without blending.
pub fn target(format: wgpu::TextureFormat) -> Option<wgpu::ColorTargetState> {
    Some(wgpu::ColorTargetState {
        format,
        blend: None,
        write_mask: wgpu::ColorWrites::ALL,
    })
}

/// Depth state of a pass over the scene's geometry.
pub fn depth_state(write: bool, compare: wgpu::CompareFunction) -> wgpu::DepthStencilState {
    wgpu::DepthStencilState {
        format: targets::DEPTH_FORMAT,
        depth_write_enabled: Some(write),
        depth_compare: Some(compare),
        stencil: wgpu::StencilState::default(),
        bias: wgpu::DepthBiasState::default(),
    }
}

/// The pipelines of one pass that draws the scene's geometry (a G-buffer, material or
/// transparent pass), built per [`PipelineKey`] on first use from one WGSL file compiled with
/// the draw's variant (limited to `mask`) plus fixed `defines`.
pub struct SurfacePass {
    label: &'static str,
    file: &'static str,
    defines: Vec<&'static str>,
    mask: u32,
    layout: wgpu::PipelineLayout,
    targets: Vec<Option<wgpu::ColorTargetState>>,
    /// The targets' blend comes from the variant (alpha blending for transparent draws).
    variant_blend: bool,
    depth: wgpu::DepthStencilState,
    pipelines: HashMap<PipelineKey, wgpu::RenderPipeline>,
    generation: u64,
}

impl SurfacePass {
    /// A pass whose pipeline layout is the scene's groups 0 and 1, then `extra` (group 2).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        label: &'static str,
        file: &'static str,
        defines: Vec<&'static str>,
        mask: u32,
        extra: Option<&wgpu::BindGroupLayout>,
        targets: Vec<Option<wgpu::ColorTargetState>>,
        depth: wgpu::DepthStencilState,
    ) -> SurfacePass {
        let mut groups = vec![Some(&scene.frame_layout), Some(&scene.material_layout)];
        if let Some(e) = extra {
            groups.push(Some(e));
        }
        let layout = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(&format!("{label} pipeline layout")),
                bind_group_layouts: &groups,
                immediate_size: 0,
            });
        SurfacePass {
            label,
            file,
            defines,
            mask,
            layout,
            targets,
            variant_blend: false,
            depth,
            pipelines: HashMap::new(),
            generation: 0,
        }
    }

    /// Forward shading's pipelines for transparent draws (alpha blending, depth test without
    /// writes) into the HDR target: what every deferred technique draws its transparent
    /// objects with, after the opaque image is complete.
    pub fn transparent(ctx: &GpuContext, scene: &GpuScene, label: &'static str) -> SurfacePass {
        let mut p = SurfacePass::new(
            ctx,
            scene,
            label,
            "forward.wgsl",
            Vec::new(),
            u32::MAX,
            None,
            vec![target(targets::HDR_FORMAT)],
            depth_state(false, targets::DEPTH_COMPARE),
        );
        p.variant_blend = true;
        p
    }

    /// The shader key of `variant` (already masked) in this pass.
    pub fn shader_key_of(
        file: &'static str,
        defines: &[&'static str],
        variant: SurfaceVariant,
    ) -> ShaderKey {
        let mut d = variant.defines();
        d.extend_from_slice(defines);
        ShaderKey::new(file, &d)
    }

    /// The key a draw uses in this pass.
    pub fn key(&self, item: &DrawItem) -> PipelineKey {
        PipelineKey {
            variant: SurfaceVariant(item.variant.0 & self.mask),
            ..item.pipeline_key()
        }
    }

    /// Builds the pipelines `items` need (dropping all of them first after a shader reload).
    pub fn prepare(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        items: &[DrawItem],
    ) -> Result<(), ShaderError> {
        if self.generation != shaders.generation() {
            self.pipelines.clear();
            self.generation = shaders.generation();
        }
        for item in items {
            let key = self.key(item);
            if self.pipelines.contains_key(&key) {
                continue;
            }
            let shader = Self::shader_key_of(self.file, &self.defines, key.variant);
            let module = shaders.module(&ctx.device, &shader)?;
            let buffers: Vec<Option<wgpu::VertexBufferLayout<'_>>> =
                vertex_layouts(key.variant).into_iter().map(Some).collect();
            let mut targets = self.targets.clone();
            if self.variant_blend {
                let blend = key
                    .variant
                    .has(SurfaceVariant::ALPHA_BLEND)
                    .then_some(wgpu::BlendState::ALPHA_BLENDING);
                for t in targets.iter_mut().flatten() {
                    t.blend = blend;
                }
            }
            let pipeline = ctx
                .device
                .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                    label: Some(&format!("{} pipeline {key:?}", self.label)),
                    layout: Some(&self.layout),
                    vertex: wgpu::VertexState {
                        module,
                        entry_point: Some("vs_main"),
                        compilation_options: Default::default(),
                        buffers: &buffers,
                    },
                    primitive: key.primitive(),
                    depth_stencil: Some(self.depth.clone()),
                    multisample: wgpu::MultisampleState::default(),
                    fragment: Some(wgpu::FragmentState {
                        module,
                        entry_point: Some("fs_main"),
                        compilation_options: Default::default(),
                        targets: &targets,
                    }),
                    multiview_mask: None,
                    cache: None,
                });
            self.pipelines.insert(key, pipeline);
        }
        Ok(())
    }

    /// Draws `items` (group 0 and any group 2 already bound; binds group 1 per material).
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, scene: &GpuScene, items: &[DrawItem]) {
        let mut bound_pipeline = None;
        let mut bound_material = None;
        for item in items {
            let key = self.key(item);
            if bound_pipeline != Some(key) {
                let Some(p) = self.pipelines.get(&key) else {
                    continue;
                };
                pass.set_pipeline(p);
                bound_pipeline = Some(key);
            }
            if bound_material != Some(item.material) {
                let group = scene
                    .material_bind_groups
                    .get(item.material as usize)
                    .unwrap_or(&scene.empty_material_bind_group);
                pass.set_bind_group(1, group, &[]);
                bound_material = Some(item.material);
            }
            scene.draw(
                pass,
                &DrawItem {
                    variant: key.variant,
                    ..*item
                },
            );
        }
    }
}

/// Every shader key of `file` over the variants of `bits` (every subset), with `defines`.
pub fn keys_over(file: &'static str, bits: u32, defines: &[&'static str]) -> Vec<ShaderKey> {
    (0..1u32 << SurfaceVariant::BITS)
        .filter(|v| v & !bits == 0)
        .map(|v| SurfacePass::shader_key_of(file, defines, SurfaceVariant(v)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_layouts_fit_the_default_attachment_limit() {
        let limit = wgpu::Limits::default().max_color_attachment_bytes_per_sample;
        assert_eq!(limit, 32);
        for n in NormalEncoding::ALL {
            // Deferred shading's G-buffer pass: HDR, albedo, specular, normal.
            let full = [
                targets::HDR_FORMAT,
                ALBEDO_FORMAT,
                SPECULAR_FORMAT,
                n.format(),
            ];
            assert!(
                attachment_cost(&full) <= limit,
                "{n}: {}",
                attachment_cost(&full)
            );
            // Inferred lighting's G-buffer pass: normal, exponent, id.
            let thin = [n.format(), EXPONENT_FORMAT, ID_FORMAT];
            assert!(attachment_cost(&thin) <= limit);
        }
        for l in LightFormat::ALL {
            assert!(attachment_cost(&[l.format(), l.format()]) <= limit, "{l}");
        }
        let d = GBufferSettings::default();
        // The doc tables' counts: inferred lighting's and deferred lighting's G-buffer passes.
        let n = d.normal_encoding.format();
        assert_eq!(attachment_cost(&[n, EXPONENT_FORMAT, ID_FORMAT]), 16);
        assert_eq!(attachment_cost(&[n, EXPONENT_FORMAT]), 6);
        assert_eq!(
            attachment_cost(&[
                targets::HDR_FORMAT,
                ALBEDO_FORMAT,
                SPECULAR_FORMAT,
                d.normal_encoding.format()
            ]),
            28
        );
    }

    #[test]
    fn settings_parse_and_clamp() {
        assert_eq!(
            "OCTAHEDRAL16".parse::<NormalEncoding>().unwrap(),
            NormalEncoding::Octahedral16
        );
        assert_eq!(
            "rg11b10f".parse::<LightFormat>().unwrap(),
            LightFormat::Rg11b10Float
        );
        let e = "rgb8".parse::<LightFormat>().unwrap_err().to_string();
        assert!(e.contains("rgb8") && e.contains("rgba16f"), "{e}");
        let mut s = GBufferSettings::default();
        assert_eq!(s.scaled_size(320, 180), (224, 126));
        s.inferred_scale = f32::NAN;
        assert_eq!(s.inferred_scale(), 0.7);
        s.inferred_scale = 5.0;
        assert_eq!(s.scaled_size(320, 180), (320, 180));
        s.inferred_scale = 0.0;
        assert_eq!(s.scaled_size(320, 180), (32, 18));
        assert_eq!(s.scaled_size(1, 1), (1, 1));
    }

    #[test]
    fn missing_features_fall_back_to_rgba16f_with_a_warning() {
        let caps = |features| Capabilities {
            features,
            missing: wgpu::Features::empty(),
            timestamp_period_ns: 1.0,
            limits: wgpu::Limits::default(),
        };
        for l in [LightFormat::Rgba32Float, LightFormat::Rg11b10Float] {
            let s = GBufferSettings {
                light_format: l,
                inferred_scale: 9.0,
                ..GBufferSettings::default()
            };
            let (r, w) = s.resolved(&caps(wgpu::Features::empty()));
            assert_eq!(r.light_format, LightFormat::Rgba16Float);
            assert_eq!(r.inferred_scale, 1.0);
            assert_eq!(w.len(), 1);
            assert!(
                w[0].contains(l.name()) && w[0].contains("rgba16f"),
                "{}",
                w[0]
            );
            let (feature, _) = l.required_feature().unwrap();
            let (r, w) = s.resolved(&caps(feature));
            assert_eq!((r.light_format, w.len()), (l, 0));
        }
    }

    #[test]
    fn keys_over_counts_subsets() {
        assert_eq!(keys_over("gbuffer.wgsl", MATERIAL_BITS, &[]).len(), 16);
        assert_eq!(
            keys_over("gbuffer.wgsl", SurfaceVariant::NORMAL_MAP, &[]).len(),
            2
        );
    }

    #[test]
    fn disk_files_match_the_embedded_ones() {
        let Some(dir) = crate::shaders::find_shader_dir() else {
            return;
        };
        for (name, embedded) in SHADERS {
            let disk = std::fs::read_to_string(dir.join(name)).unwrap();
            assert_eq!(
                &disk, embedded,
                "{name} on disk differs from the embedded copy"
            );
        }
    }
}
