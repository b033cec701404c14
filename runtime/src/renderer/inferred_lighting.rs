//! Inferred lighting (Kircher & Lawrance 2009): deferred lighting with the G-buffer and the
//! light buffers at a fraction of the output's resolution, and a full-resolution material pass
//! that upsamples the light with a discontinuity-sensitive filter.
//!
//! # Passes
//!
//! 1. **gbuffer** (scaled size, [`GBufferSettings::inferred_scale`] per axis, 0.7 by default:
//!    about half the pixels) — the opaque draws write the shading normal, the exponent, depth,
//!    and an id texel: the draw index (object id; one per instance and submesh) and the
//!    interpolated vertex normal (octahedral 2×16 bits), which stands in for a normal-group id.
//! 2. **lights** (scaled size) — deferred lighting's light pass ([`super::light_volumes`]):
//!    `D` and `S` summed into two light buffers. Passes 1 and 2 are the light pre-pass
//!    deferred lighting runs too ([`super::light_prepass`]).
//! 3. **material** (output size) — the opaque draws again, with a depth buffer of their own
//!    (cleared, written). Each fragment takes the 2 × 2 low-resolution texels around it with
//!    their bilinear weights and drops each texel that
//!    - holds another draw (object id),
//!    - lies off the fragment's tangent plane by more than
//!      [`PLANE_TOLERANCE`] · distance + [`PLANE_TOLERANCE_M`] (a depth discontinuity inside an
//!      object), or
//!    - has a vertex normal whose cosine with the fragment's is below [`NORMAL_COS`] (a crease);
//!
//!    the kept weights are renormalised. **Fallback** when all four are dropped: the texel of the
//!    same draw nearest to the fragment in the 3 × 3 block around the texel under it, else the
//!    texel under it. Then `e + c_amb·m_d + m_d·D + m_s·S`.
//! 4. **transparent** — forward shading's pipelines at the output size
//!    ([`super::passes::TransparentPass`]; inferred lighting's stippled transparency is not
//!    implemented).
//! 5. **resolve** — HDR → 8-bit sRGB.
//!
//! # Render targets
//!
//! | target | size | format | bytes per pixel |
//! |---|---|---|---|
//! | normal | scaled | by [`NormalEncoding`](super::settings::NormalEncoding): `R32Uint` octahedral 2×16 (default), `Rgba8Unorm`, `Rgba16Float` | 4, 4 or 8 |
//! | exponent s | scaled | `R16Float` | 2 |
//! | id: draw, vertex normal | scaled | `Rg32Uint` | 8 |
//! | depth | scaled | `Depth32Float`, reversed Z | 4 |
//! | diffuse light D | scaled | by [`LightFormat`](super::settings::LightFormat): `Rgba16Float` (default), `Rgba32Float`, `Rg11b10Float` | 8, 16 or 4 |
//! | specular light S | scaled | the same | 8, 16 or 4 |
//! | colour (HDR) | output | `Rgba16Float` | 8 |
//! | depth | output | `Depth32Float` | 4 |
//!
//! 34 bytes per scaled texel + 12 per output pixel by default: at 0.7, 28.7 bytes per output
//! pixel. Colour attachments per pass (wgpu's count, limit 32): G-buffer 16, lights 16,
//! material 8.
//!
//! # Costs and limits
//!
//! The G-buffer and lights work on about half the pixels; the material pass is full size and
//! pays for the filter (four id, depth and light fetches per fragment, nine more in the
//! fallback) and for its overdraw, since it has no depth from an earlier pass at its size.
//! What it cannot show: lighting detail finer than the scaled texels. Normal-mapped specular
//! is lit with normals sampled at the lower resolution, so bumps smear; highlights smaller
//! than a texel spread over it; at silhouettes a pixel takes the light of the nearest texel of
//! its own object.
//!
//! # Measured error (lavapipe, 320 × 180, default settings; `tests/render_techniques.rs`)
//!
//! | scene | against | measured | held to |
//! |---|---|---|---|
//! | analytic floors: point, spot, directional, 100 km, 1 mm light, constant normal map | float64 reference | mean 0.08–0.12 steps, p99 1–2 steps | mean ≤ 0.5, p99 ≤ 3 |
//! | 1 024 point lights (r = 1.5 m) on the floor | forward | mean 0.59, p99 9, max 21 | mean ≤ 1, p99 ≤ 10 |
//! | the same at scale 1 | forward | mean 0.04, max 1 (identical to deferred lighting) | max ≤ 2 |
//! | showroom (textures, normal maps), both cameras | forward | PSNR 41.0–41.3 dB, SSIM 0.990–0.993 | ≥ 38 dB, ≥ 0.985 |
//! | analytic floor at scale 0.5 | float64 reference | mean 0.16, p99 3 | mean ≤ 1.5, p99 ≤ 4 |
//!
//! The largest single errors (11–85 steps on a few hundred pixels) are at the sharp rim of
//! spot cones and at the far edge of the floor; on the 1 024 lights they are the far pools,
//! a few scaled texels wide, which the scaled buffers undersample. On the showroom the
//! difference is mostly the normal-mapped grout of the tiles and bricks, lit at the scaled
//! resolution.

use crate::gpu::GpuContext;
use crate::renderer::gbuffer::{DeferredUniform, GpuDeferredFrame};
use crate::renderer::gpu_scene::GpuScene;
use crate::renderer::light_prepass::{LightPrepass, MaterialPass};
use crate::renderer::light_volumes::LightPlan;
use crate::renderer::passes::{self, entry, TransparentPass};
use crate::renderer::plan::{self, FramePlan};
use crate::renderer::settings::GBufferSettings;
use crate::renderer::targets::{HdrTargets, ResolvePass};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{FrameInputs, PassTiming, RenderError, Renderer, Technique, TechniqueInfo};
use crate::shaders::{ShaderKey, ShaderLibrary};

/// The row of [`Technique::info`].
pub const INFO: TechniqueInfo = TechniqueInfo {
    name: "inferred-lighting",
    exact: false,
    build: |ctx, scene, width, height, settings| {
        Box::new(InferredLighting::new(ctx, scene, width, height, settings))
    },
    shader_keys: InferredLighting::shader_keys,
};

/// Largest distance of a texel from the fragment's tangent plane, as a fraction of the
/// fragment's distance from the eye.
pub const PLANE_TOLERANCE: f32 = 0.01;
/// Added to the plane tolerance, metres.
pub const PLANE_TOLERANCE_M: f32 = 0.002;
/// Smallest cosine between a texel's vertex normal and the fragment's.
pub const NORMAL_COS: f32 = 0.8;

pub struct InferredLighting {
    settings: GBufferSettings,
    fallbacks: Vec<String>,
    prepass: LightPrepass,
    output: HdrTargets,
    material: MaterialPass,
    transparent: TransparentPass,
    uniform: DeferredUniform,
    resolve: ResolvePass,
    profiler: GpuProfiler,
    plan: Option<FramePlan>,
}

const LABEL: &str = "inferred lighting";
/// The material pass's program.
pub const MATERIAL_FILE: &str = "inferred_material.wgsl";

impl InferredLighting {
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        width: u32,
        height: u32,
        settings: &GBufferSettings,
    ) -> InferredLighting {
        let (settings, fallbacks) = settings.resolved(&ctx.caps);
        // Reads the scaled depth, ids and light buffers; a depth buffer of its own.
        let material = MaterialPass::new(
            ctx,
            scene,
            LABEL,
            MATERIAL_FILE,
            &[
                entry::uniform(0),
                entry::depth(1),
                entry::texture(2, wgpu::TextureSampleType::Uint),
                entry::float(3),
                entry::float(4),
            ],
            true,
        );
        let scaled = settings.scaled_size(width, height);
        InferredLighting {
            prepass: LightPrepass::new(ctx, scene, LABEL, &settings, true, scaled),
            output: HdrTargets::new(&ctx.device, LABEL, width, height),
            settings,
            fallbacks: fallbacks.iter().map(|w| format!("{LABEL}: {w}")).collect(),
            material,
            transparent: TransparentPass::new(ctx, scene, "inferred lighting transparent"),
            uniform: DeferredUniform::new(&ctx.device, LABEL),
            resolve: ResolvePass::new(&ctx.device),
            profiler: GpuProfiler::new(ctx, LABEL),
            plan: None,
        }
    }

    /// Every program of the technique, for every normal encoding.
    pub fn shader_keys() -> Vec<ShaderKey> {
        let mut keys = LightPrepass::shader_keys(true);
        keys.extend(MaterialPass::shader_keys(MATERIAL_FILE));
        keys
    }

    /// The size of the G-buffer and light buffers.
    pub fn scaled_size(&self) -> (u32, u32) {
        self.prepass.targets().size()
    }

    /// The light draws of the last frame.
    pub fn light_plan(&self) -> &LightPlan {
        self.prepass.plan()
    }
}

impl Renderer for InferredLighting {
    fn technique(&self) -> Technique {
        Technique::InferredLighting
    }

    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        let out = &self.output.color;
        if (out.width, out.height) == (width.max(1), height.max(1)) {
            return;
        }
        let scaled = self.settings.scaled_size(width, height);
        self.prepass.resize(&ctx.device, scaled);
        self.output = HdrTargets::new(&ctx.device, LABEL, width, height);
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
            Technique::InferredLighting,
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
        let id =
            t.id.as_ref()
                .expect("inferred lighting's pre-pass has an id target");
        self.uniform.write(
            ctx,
            &GpuDeferredFrame::new(
                frame,
                t.size(),
                [PLANE_TOLERANCE, NORMAL_COS, PLANE_TOLERANCE_M, 0.0],
            ),
        );
        let mut encoder = passes::begin_frame(ctx, &mut self.profiler, "inferred lighting");
        self.prepass.record(
            ctx,
            &mut encoder,
            &mut self.profiler,
            inputs,
            &self.uniform,
            lights.is_some(),
        );
        let out = &self.output;
        self.material.record(
            ctx,
            &mut encoder,
            &mut self.profiler,
            inputs,
            &[
                self.uniform.buffer.as_entire_binding(),
                wgpu::BindingResource::TextureView(&t.depth.view),
                wgpu::BindingResource::TextureView(&id.view),
                wgpu::BindingResource::TextureView(&t.diffuse.view),
                wgpu::BindingResource::TextureView(&t.specular.view),
            ],
            &out.color,
            passes::depth_clear(&out.depth.view),
        );
        if transparent {
            self.transparent.record(
                &mut encoder,
                &mut self.profiler,
                inputs,
                &out.color,
                &out.depth,
            );
        }
        self.resolve.finish_frame(
            ctx,
            shaders,
            encoder,
            &mut self.profiler,
            &out.color.view,
            inputs,
        )
    }

    fn target_bytes(&self) -> u64 {
        self.prepass.targets().bytes() + self.output.bytes()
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
        Some(&self.output.color.texture)
    }

    fn debug_targets(&self) -> crate::renderer::debug::DebugTargets<'_> {
        let t = self.prepass.targets();
        crate::renderer::debug::DebugTargets {
            depth: Some(&self.output.depth),
            gbuffer_depth: Some(&t.depth),
            exponent: Some(&t.exponent),
            normal: Some((&t.normal, self.settings.normal_encoding)),
            light_diffuse: Some(&t.diffuse),
            light_specular: Some(&t.specular),
            id: t.id.as_ref(),
            filter: [NORMAL_COS, PLANE_TOLERANCE, PLANE_TOLERANCE_M],
            ..Default::default()
        }
    }
}
