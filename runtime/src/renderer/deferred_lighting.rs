//! Deferred lighting (light pre-pass): a thin G-buffer, lights summed into two HDR buffers,
//! then a second geometry pass applies the materials.
//!
//! # Passes
//!
//! 1. **gbuffer** — the opaque draws write the shading normal (normal maps applied), the
//!    exponent s and depth ([`super::light_prepass`], shared with inferred lighting).
//! 2. **lights** — every light draws its volume ([`super::light_volumes`], the same draws as
//!    deferred shading) and adds, per covered pixel, docs/SHADING.md's two sums
//!    `D = Σ spot·att·col·max(N·L, 0)` and `S = Σ spot·att·col·[N·L > 0]·max(N·H, 0)^s` to two
//!    light buffers (additive blending), reading the G-buffer depth as a read-only attachment.
//! 3. **material** — the opaque draws again, depth-tested (`GreaterEqual`, no writes) against
//!    the G-buffer's depth so that only the visible surface shades; each fragment evaluates its
//!    material and writes `e + c_amb·m_d + m_d·D + m_s·S` (`shade` of the lighting include).
//!    The sum is separable, so this is exact, not an approximation (docs/SHADING.md).
//! 4. **transparent** — forward shading's pipelines, back to front, when there are any
//!    ([`super::passes::TransparentPass`]).
//! 5. **resolve** — HDR → 8-bit sRGB.
//!
//! # Render targets (output size)
//!
//! | target | format | bytes per pixel |
//! |---|---|---|
//! | normal | by [`NormalEncoding`](super::settings::NormalEncoding): `R32Uint` octahedral 2×16 (default), `Rgba8Unorm`, `Rgba16Float` | 4, 4 or 8 |
//! | exponent s | `R16Float` | 2 |
//! | diffuse light D | by [`LightFormat`](super::settings::LightFormat): `Rgba16Float` (default), `Rgba32Float`, `Rg11b10Float` | 8, 16 or 4 |
//! | specular light S | the same | 8, 16 or 4 |
//! | colour (HDR) | `Rgba16Float` | 8 |
//! | depth | `Depth32Float`, reversed Z | 4 |
//!
//! 34 bytes per pixel by default. Colour attachments per pass (wgpu's count, limit 32):
//! G-buffer 6, lights 16 (32 with `Rgba32Float`), material 8.
//!
//! # Costs and limits
//!
//! The geometry is drawn twice (G-buffer and material passes), but each pass is thin: the
//! G-buffer pass writes 6 bytes per pixel and a light reads 10 and writes 16 per covered pixel,
//! against deferred shading's 28 and 24 + 8. The material pass can use any material model
//! that consumes D and S, and textures are sampled once per pixel, not per light.
//! `Rgba16Float` keeps 11 significant bits over a range up to 65504 (the original engine's
//! 8 bits over 0–2 lost highlights and dark gradients); `Rg11b10Float` has 6–7 bits of
//! mantissa and no sign: it shows banding in dim gradients. Transparent objects are
//! forward-shaded after the opaque image.
//!
//! Measured (lavapipe, 320 × 180, `tests/render_techniques.rs`): against the float64
//! reference on the analytic floors mean 0.004–0.08 steps of 8 bits, p99 1 (held to forward's
//! mean ≤ 1, p99 ≤ 2); 1 024 lights against forward: mean 0.04, max 1; the showroom against
//! forward: PSNR 65 dB, SSIM 1.0000. Light buffers `Rgba32Float`: mean 0.02;
//! `Rg11b10Float`: mean 1.0, p99 4. `Rgba8` normals: mean 0.34, p99 1.

use crate::gpu::GpuContext;
use crate::renderer::gbuffer::{DeferredUniform, GpuDeferredFrame};
use crate::renderer::gpu_scene::GpuScene;
use crate::renderer::light_prepass::{LightPrepass, MaterialPass};
use crate::renderer::light_volumes::LightPlan;
use crate::renderer::passes::{self, entry, TransparentPass};
use crate::renderer::plan::{self, FramePlan};
use crate::renderer::settings::GBufferSettings;
use crate::renderer::targets::{self, RenderTarget, ResolvePass};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{FrameInputs, PassTiming, RenderError, Renderer, Technique, TechniqueInfo};
use crate::shaders::{ShaderKey, ShaderLibrary};

/// The row of [`Technique::info`].
pub const INFO: TechniqueInfo = TechniqueInfo {
    name: "deferred-lighting",
    exact: true,
    build: |ctx, scene, width, height, settings| {
        Box::new(DeferredLighting::new(ctx, scene, width, height, settings))
    },
    shader_keys: DeferredLighting::shader_keys,
};

const LABEL: &str = "deferred lighting";
/// The material pass's program.
pub const MATERIAL_FILE: &str = "deferred_material.wgsl";

pub struct DeferredLighting {
    settings: GBufferSettings,
    fallbacks: Vec<String>,
    prepass: LightPrepass,
    hdr: RenderTarget,
    material: MaterialPass,
    transparent: TransparentPass,
    uniform: DeferredUniform,
    resolve: ResolvePass,
    profiler: GpuProfiler,
    plan: Option<FramePlan>,
}

fn hdr_target(device: &wgpu::Device, width: u32, height: u32) -> RenderTarget {
    RenderTarget::new(
        device,
        "deferred lighting hdr colour",
        width,
        height,
        targets::HDR_FORMAT,
    )
}

impl DeferredLighting {
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        width: u32,
        height: u32,
        settings: &GBufferSettings,
    ) -> DeferredLighting {
        let (settings, fallbacks) = settings.resolved(&ctx.caps);
        // Reads D and S; depth-tested against the G-buffer's depth, without writes.
        let material = MaterialPass::new(
            ctx,
            scene,
            LABEL,
            MATERIAL_FILE,
            &[entry::float(0), entry::float(1)],
            false,
        );
        DeferredLighting {
            prepass: LightPrepass::new(ctx, scene, LABEL, &settings, false, (width, height)),
            hdr: hdr_target(&ctx.device, width, height),
            settings,
            fallbacks: fallbacks.iter().map(|w| format!("{LABEL}: {w}")).collect(),
            material,
            transparent: TransparentPass::new(ctx, scene, "deferred lighting transparent"),
            uniform: DeferredUniform::new(&ctx.device, LABEL),
            resolve: ResolvePass::new(&ctx.device),
            profiler: GpuProfiler::new(ctx, LABEL),
            plan: None,
        }
    }

    /// Every program of the technique, for every normal encoding.
    pub fn shader_keys() -> Vec<ShaderKey> {
        let mut keys = LightPrepass::shader_keys(false);
        keys.extend(MaterialPass::shader_keys(MATERIAL_FILE));
        keys
    }

    /// The light draws of the last frame.
    pub fn light_plan(&self) -> &LightPlan {
        self.prepass.plan()
    }
}

impl Renderer for DeferredLighting {
    fn technique(&self) -> Technique {
        Technique::DeferredLighting
    }

    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        if (self.hdr.width, self.hdr.height) != (width.max(1), height.max(1)) {
            self.prepass.resize(&ctx.device, (width, height));
            self.hdr = hdr_target(&ctx.device, width, height);
        }
    }

    fn render(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        inputs: &FrameInputs<'_>,
    ) -> Result<Vec<PassTiming>, RenderError> {
        let frame = inputs.frame;
        self.resize(ctx, frame.width, frame.height);
        let plan = plan::plan(
            Technique::DeferredLighting,
            &self.settings,
            frame,
            inputs.output_format,
        );
        let lights = plan.light_shader().cloned();
        let transparent = plan.records("transparent");
        self.plan = Some(plan);
        self.prepass
            .prepare(ctx, shaders, inputs, lights.as_ref())?;
        self.material.prepare(ctx, shaders, inputs)?;
        if transparent {
            self.transparent.prepare(ctx, shaders, inputs)?;
        }
        let t = self.prepass.targets();
        self.uniform
            .write(ctx, &GpuDeferredFrame::new(frame, t.size(), [0.0; 4]));
        let mut encoder = passes::begin_frame(ctx, &mut self.profiler, "deferred lighting");
        self.prepass.record(
            ctx,
            &mut encoder,
            &mut self.profiler,
            inputs,
            &self.uniform,
            lights.is_some(),
        );
        self.material.record(
            ctx,
            &mut encoder,
            &mut self.profiler,
            inputs,
            &[
                wgpu::BindingResource::TextureView(&t.diffuse.view),
                wgpu::BindingResource::TextureView(&t.specular.view),
            ],
            &self.hdr,
            passes::depth_read_only(&t.depth.view),
        );
        if transparent {
            self.transparent.record(
                &mut encoder,
                &mut self.profiler,
                inputs,
                &self.hdr,
                &t.depth,
            );
        }
        self.resolve.finish_frame(
            ctx,
            shaders,
            encoder,
            &mut self.profiler,
            &self.hdr.view,
            inputs,
        )
    }

    fn target_bytes(&self) -> u64 {
        self.prepass.targets().bytes() + self.hdr.bytes()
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

    fn last_plan(&self) -> Option<&FramePlan> {
        self.plan.as_ref()
    }

    fn hdr_color(&self) -> Option<&wgpu::Texture> {
        Some(&self.hdr.texture)
    }

    fn debug_targets(&self) -> crate::renderer::debug::DebugTargets<'_> {
        let t = self.prepass.targets();
        crate::renderer::debug::DebugTargets {
            depth: Some(&t.depth),
            gbuffer_depth: Some(&t.depth),
            exponent: Some(&t.exponent),
            normal: Some((&t.normal, self.settings.normal_encoding)),
            light_diffuse: Some(&t.diffuse),
            light_specular: Some(&t.specular),
            ..Default::default()
        }
    }
}
