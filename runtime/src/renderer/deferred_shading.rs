//! Deferred shading: the scene's materials are stored per pixel, then every light draws its
//! volume and adds its term from the G-buffer.
//!
//! # Passes
//!
//! 1. **gbuffer** — the opaque draws, materials evaluated as forward shading does
//!    (`scene_surface`), into four colour targets and depth. The HDR target receives
//!    `e + c_amb·m_d` here (emission and ambient need no light volume, and this saves an
//!    emission target).
//! 2. **lights** — every light of the frame draws its volume ([`super::light_volumes`]: an
//!    icosphere for point lights, a cone for spot lights, a full-screen triangle for
//!    directional lights) with the G-buffer depth as a read-only depth attachment; each
//!    covered pixel rebuilds its eye-relative position from depth with the inverse
//!    view-projection, evaluates `light_terms` of the shared lighting include and adds
//!    `m_d·D + m_s·S` to the HDR target (additive blending).
//! 3. **transparent** — transparent draws, back to front, with forward shading's pipelines
//!    (alpha blending, depth test without writes), when there are any
//!    ([`super::passes::TransparentPass`]).
//! 4. **resolve** — HDR → clamped [0, 1] → 8-bit sRGB ([`super::targets::ResolvePass`]).
//!
//! # Render targets (output size)
//!
//! | target | format | bytes per pixel |
//! |---|---|---|
//! | colour (HDR) | `Rgba16Float` | 8 |
//! | albedo m_d | `Rgba16Float` | 8 |
//! | specular m_s, exponent s | `Rgba16Float` | 8 |
//! | normal | by [`NormalEncoding`]: `R32Uint` octahedral 2×16 (default), `Rgba8Unorm` or `Rgba16Float` | 4, 4 or 8 |
//! | depth | `Depth32Float`, reversed Z | 4 |
//!
//! 32 bytes per pixel by default (28 of colour attachments in the G-buffer pass as wgpu counts
//! them, within its default limit of 32; 32 with `Rgba8` or `Rgba16Float` normals).
//!
//! # Costs and limits
//!
//! The geometry is drawn once, whatever the number of lights; each light costs the pixels its
//! volume covers (after the depth test), so many small lights are cheap and a few large ones
//! cost full-screen passes. The G-buffer pass writes 28 bytes per pixel and every light reads
//! 24 of them back per covered pixel: bandwidth is the price. One material model (Blinn–Phong,
//! docs/SHADING.md) for everything. Transparent objects are forward-shaded after the opaque image.
//!
//! Matches forward shading up to the f16 rounding of the stored material terms and the
//! octahedral normal. Measured (lavapipe, 320 × 180, `tests/render_techniques.rs`): against
//! the float64 reference on the analytic floors mean 0.01–0.08 steps of 8 bits, p99 1 (held
//! to forward's mean ≤ 1, p99 ≤ 2); 1 024 lights against forward: mean 0.06, max 1; the
//! showroom against forward: PSNR 64 dB, SSIM 1.0000. With `Rgba8` normals mean 0.34, p99 1.

use crate::gpu::GpuContext;
use crate::renderer::gbuffer::{DeferredUniform, GpuDeferredFrame};
use crate::renderer::gpu_scene::GpuScene;
use crate::renderer::light_volumes::{self, LightVolumes};
use crate::renderer::passes::{self, entry, profiled_pass, SurfacePass, TransparentPass};
use crate::renderer::plan::{self, FramePlan, SurfaceSpec};
use crate::renderer::settings::{GBufferSettings, NormalEncoding};
use crate::renderer::targets::{self, RenderTarget, ResolvePass};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{FrameInputs, PassTiming, RenderError, Renderer, Technique, TechniqueInfo};
use crate::shaders::{ShaderKey, ShaderLibrary, SurfaceVariant};

/// The row of [`Technique::info`].
pub const INFO: TechniqueInfo = TechniqueInfo {
    name: "deferred-shading",
    exact: true,
    build: |ctx, scene, width, height, settings| {
        Box::new(DeferredShading::new(ctx, scene, width, height, settings))
    },
    shader_keys: DeferredShading::shader_keys,
};

const LABEL: &str = "deferred shading";

/// The albedo target: m_d (alpha unused). A float target so that material colours are kept
/// as forward shading uses them (8-bit sRGB would add up to half a step).
pub const ALBEDO_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// The specular target: m_s and the exponent s.
pub const SPECULAR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// Variant bits the G-buffer pass needs: material colours, normal maps, alpha test and vertex
/// colours (no light kinds, no blending).
pub const MATERIAL_BITS: u32 = SurfaceVariant::DIFFUSE_TEXTURE
    | SurfaceVariant::SPECULAR_TEXTURE
    | SurfaceVariant::EMISSION_TEXTURE
    | SurfaceVariant::NORMAL_MAP
    | SurfaceVariant::ALPHA_TEST
    | SurfaceVariant::VERTEX_COLOR;

/// The G-buffer at the output's size.
struct Targets {
    hdr: RenderTarget,
    albedo: RenderTarget,
    specular: RenderTarget,
    normal: RenderTarget,
    depth: RenderTarget,
}

impl Targets {
    fn new(device: &wgpu::Device, normals: NormalEncoding, width: u32, height: u32) -> Targets {
        let t = |label: &str, format| {
            RenderTarget::new(device, &format!("{LABEL} {label}"), width, height, format)
        };
        Targets {
            hdr: t("hdr colour", targets::HDR_FORMAT),
            albedo: t("albedo", ALBEDO_FORMAT),
            specular: t("specular", SPECULAR_FORMAT),
            normal: t("normal", normals.format()),
            depth: t("depth", targets::DEPTH_FORMAT),
        }
    }

    fn bytes(&self) -> u64 {
        [
            &self.hdr,
            &self.albedo,
            &self.specular,
            &self.normal,
            &self.depth,
        ]
        .iter()
        .map(|t| t.bytes())
        .sum()
    }
}

pub struct DeferredShading {
    settings: GBufferSettings,
    fallbacks: Vec<String>,
    targets: Targets,
    gbuffer: SurfacePass,
    transparent: TransparentPass,
    light_layout: wgpu::BindGroupLayout,
    lights: LightVolumes,
    uniform: DeferredUniform,
    resolve: ResolvePass,
    profiler: GpuProfiler,
    plan: Option<FramePlan>,
}

fn gbuffer_defines(normals: NormalEncoding) -> Vec<&'static str> {
    vec!["GBUFFER_FULL", normals.define()]
}

/// The program of [`gbuffer_pass`] (the frame plan's, [`super::plan`]).
pub fn gbuffer_spec(normals: NormalEncoding) -> SurfaceSpec {
    SurfaceSpec {
        file: "gbuffer.wgsl",
        defines: gbuffer_defines(normals),
        mask: MATERIAL_BITS,
    }
}

/// The G-buffer pass (`gbuffer.wgsl` with `GBUFFER_FULL`): HDR (e + c_amb·m_d), albedo,
/// specular and normal targets and depth. Tiled deferred shading draws the same one.
pub fn gbuffer_pass(
    ctx: &GpuContext,
    scene: &GpuScene,
    label: &str,
    normals: NormalEncoding,
) -> SurfacePass {
    let spec = gbuffer_spec(normals);
    SurfacePass::new(
        ctx,
        scene,
        label,
        spec.file,
        spec.defines,
        spec.mask,
        None,
        vec![
            passes::target(targets::HDR_FORMAT),
            passes::target(ALBEDO_FORMAT),
            passes::target(SPECULAR_FORMAT),
            passes::target(normals.format()),
        ],
        passes::depth_state(true, targets::DEPTH_COMPARE),
    )
}

/// Every program of [`gbuffer_pass`] for a normal encoding.
pub fn gbuffer_keys(normals: NormalEncoding) -> Vec<ShaderKey> {
    passes::keys_over("gbuffer.wgsl", MATERIAL_BITS, &gbuffer_defines(normals))
}

impl DeferredShading {
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        width: u32,
        height: u32,
        settings: &GBufferSettings,
    ) -> DeferredShading {
        let (settings, fallbacks) = settings.resolved(&ctx.caps);
        let normals = settings.normal_encoding;
        let gbuffer = gbuffer_pass(ctx, scene, "deferred shading gbuffer", normals);
        let light_layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("deferred shading light bind group layout"),
                entries: &[
                    entry::uniform(0),
                    entry::storage(1),
                    entry::depth(2),
                    entry::texture(3, normals.sample_type()),
                    entry::float(4),
                    entry::float(5),
                ],
            });
        let lights = LightVolumes::new(ctx, scene, LABEL, &light_layout, &[targets::HDR_FORMAT]);
        DeferredShading {
            settings,
            fallbacks: fallbacks.iter().map(|w| format!("{LABEL}: {w}")).collect(),
            targets: Targets::new(&ctx.device, normals, width, height),
            gbuffer,
            transparent: TransparentPass::new(ctx, scene, "deferred shading transparent"),
            light_layout,
            lights,
            uniform: DeferredUniform::new(&ctx.device, LABEL),
            resolve: ResolvePass::new(&ctx.device),
            profiler: GpuProfiler::new(ctx, LABEL),
            plan: None,
        }
    }

    /// Every program of the technique, for every normal encoding.
    pub fn shader_keys() -> Vec<ShaderKey> {
        let mut keys = Vec::new();
        for n in NormalEncoding::ALL {
            keys.extend(gbuffer_keys(n));
            keys.extend(light_volumes::shader_keys(true, n));
        }
        keys
    }

    /// The light draws of the last frame.
    pub fn light_plan(&self) -> &light_volumes::LightPlan {
        self.lights.plan()
    }
}

impl Renderer for DeferredShading {
    fn technique(&self) -> Technique {
        Technique::DeferredShading
    }

    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        if (self.targets.hdr.width, self.targets.hdr.height) != (width.max(1), height.max(1)) {
            self.targets = Targets::new(&ctx.device, self.settings.normal_encoding, width, height);
        }
    }

    fn render(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        inputs: &FrameInputs<'_>,
    ) -> Result<Vec<PassTiming>, RenderError> {
        let frame = inputs.frame;
        let scene = inputs.scene;
        self.resize(ctx, frame.width, frame.height);
        let plan = plan::plan(
            Technique::DeferredShading,
            &self.settings,
            frame,
            inputs.output_format,
        );
        self.gbuffer.prepare(ctx, shaders, frame.opaque())?;
        if plan.records("transparent") {
            self.transparent.prepare(ctx, shaders, inputs)?;
        }
        let light_shader = plan.light_shader().cloned();
        if let Some(key) = &light_shader {
            self.lights.prepare(ctx, shaders, frame, key)?;
        }
        let t = &self.targets;
        self.uniform.write(
            ctx,
            &GpuDeferredFrame::new(frame, (t.hdr.width, t.hdr.height), [0.0; 4]),
        );
        let light_group = passes::bind_group(
            &ctx.device,
            "deferred shading light bind group",
            &self.light_layout,
            &[
                self.uniform.buffer.as_entire_binding(),
                self.lights.list().as_entire_binding(),
                wgpu::BindingResource::TextureView(&t.depth.view),
                wgpu::BindingResource::TextureView(&t.normal.view),
                wgpu::BindingResource::TextureView(&t.albedo.view),
                wgpu::BindingResource::TextureView(&t.specular.view),
            ],
        );
        let mut encoder = passes::begin_frame(ctx, &mut self.profiler, "deferred shading");
        passes::record_gbuffer(
            &mut encoder,
            &mut self.profiler,
            "deferred shading gbuffer pass",
            &self.gbuffer,
            passes::GBufferTargets {
                first: &t.hdr.view,
                albedo: &t.albedo.view,
                specular: &t.specular.view,
                normal: &t.normal.view,
                depth: &t.depth.view,
            },
            scene,
            frame.opaque(),
        );
        if light_shader.is_some() {
            profiled_pass(
                &mut encoder,
                &mut self.profiler,
                "lights",
                "deferred shading light pass",
                &[passes::color_attachment(&t.hdr.view, None)],
                passes::depth_read_only(&t.depth.view),
                |pass| {
                    pass.set_bind_group(0, scene.frame_bind_group(), &[]);
                    pass.set_bind_group(1, &scene.empty_material_bind_group, &[]);
                    pass.set_bind_group(2, &light_group, &[]);
                    self.lights.record(pass);
                },
            );
        }
        if plan.records("transparent") {
            self.transparent
                .record(&mut encoder, &mut self.profiler, inputs, &t.hdr, &t.depth);
        }
        self.plan = Some(plan);
        self.resolve.finish_frame(
            ctx,
            shaders,
            encoder,
            &mut self.profiler,
            &t.hdr.view,
            inputs,
        )
    }

    fn target_bytes(&self) -> u64 {
        self.targets.bytes()
    }

    fn profiler(&self) -> &GpuProfiler {
        &self.profiler
    }

    fn settings_used(&self) -> Option<&GBufferSettings> {
        Some(&self.settings)
    }

    fn fallbacks(&self) -> &[String] {
        &self.fallbacks
    }

    fn hdr_color(&self) -> Option<&wgpu::Texture> {
        Some(&self.targets.hdr.texture)
    }

    fn debug_targets(&self) -> crate::renderer::debug::DebugTargets<'_> {
        let t = &self.targets;
        crate::renderer::debug::DebugTargets {
            depth: Some(&t.depth),
            gbuffer_depth: Some(&t.depth),
            albedo: Some(&t.albedo),
            specular: Some(&t.specular),
            normal: Some((&t.normal, self.settings.normal_encoding)),
            ..Default::default()
        }
    }

    fn last_plan(&self) -> Option<&FramePlan> {
        self.plan.as_ref()
    }
}
