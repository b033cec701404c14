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
//!    `D` and `S` summed into two light buffers.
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
//! 4. **transparent** — forward shading's pipelines at the output size (inferred lighting's
//!    stippled transparency is not implemented).
//! 5. **resolve** — HDR → 8-bit sRGB.
//!
//! # Render targets
//!
//! | target | size | format | bytes per pixel |
//! |---|---|---|---|
//! | normal | scaled | by [`NormalEncoding`]: `R32Uint` octahedral 2×16 (default), `Rgba8Unorm`, `Rgba16Float` | 4, 4 or 8 |
//! | exponent s | scaled | `R16Float` | 2 |
//! | id: draw, vertex normal | scaled | `Rg32Uint` | 8 |
//! | depth | scaled | `Depth32Float`, reversed Z | 4 |
//! | diffuse light D | scaled | by [`LightFormat`](gbuffer::LightFormat): `Rgba16Float` (default), `Rgba32Float`, `Rg11b10Float` | 8, 16 or 4 |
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
use crate::renderer::deferred_lighting::{self, LightTargets};
use crate::renderer::gbuffer::{
    self, entry, DeferredUniform, GBufferSettings, GpuDeferredFrame, NormalEncoding, SurfacePass,
};
use crate::renderer::gpu_scene::GpuScene;
use crate::renderer::light_volumes::{self, LightVolumes};
use crate::renderer::targets::{self, RenderTarget, ResolvePass};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{FrameInputs, PassTiming, RenderError, Renderer, Technique};
use crate::shaders::{ShaderKey, ShaderLibrary, SurfaceVariant};

/// This technique's WGSL (the includes and `forward.wgsl` for transparent objects included).
pub const SHADERS: &[(&str, &str)] = gbuffer::SHADERS;

/// Largest distance of a texel from the fragment's tangent plane, as a fraction of the
/// fragment's distance from the eye.
pub const PLANE_TOLERANCE: f32 = 0.01;
/// Added to the plane tolerance, metres.
pub const PLANE_TOLERANCE_M: f32 = 0.002;
/// Smallest cosine between a texel's vertex normal and the fragment's.
pub const NORMAL_COS: f32 = 0.8;

fn gbuffer_defines(normals: NormalEncoding) -> Vec<&'static str> {
    vec!["GBUFFER_THIN", "GBUFFER_ID", normals.define()]
}

/// The output-size targets.
struct OutputTargets {
    hdr: RenderTarget,
    depth: RenderTarget,
}

impl OutputTargets {
    fn new(device: &wgpu::Device, width: u32, height: u32) -> OutputTargets {
        OutputTargets {
            hdr: RenderTarget::new(
                device,
                "inferred lighting hdr colour",
                width,
                height,
                targets::HDR_FORMAT,
            ),
            depth: RenderTarget::new(
                device,
                "inferred lighting depth",
                width,
                height,
                targets::DEPTH_FORMAT,
            ),
        }
    }
}

pub struct InferredLighting {
    settings: GBufferSettings,
    scaled: LightTargets,
    id: RenderTarget,
    output: OutputTargets,
    gbuffer: SurfacePass,
    material: SurfacePass,
    material_layout: wgpu::BindGroupLayout,
    transparent: SurfacePass,
    light_layout: wgpu::BindGroupLayout,
    lights: LightVolumes,
    uniform: DeferredUniform,
    resolve: ResolvePass,
    profiler: GpuProfiler,
}

const LABEL: &str = "inferred lighting";

impl InferredLighting {
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        shaders: &mut ShaderLibrary,
        width: u32,
        height: u32,
        settings: &GBufferSettings,
    ) -> InferredLighting {
        shaders.register_all(SHADERS);
        let settings = settings.resolved_for(&ctx.caps, "inferred lighting");
        let normals = settings.normal_encoding;
        let gbuffer = SurfacePass::new(
            ctx,
            scene,
            "inferred lighting gbuffer",
            "gbuffer.wgsl",
            gbuffer_defines(normals),
            SurfaceVariant::NORMAL_MAP,
            None,
            vec![
                gbuffer::target(normals.format()),
                gbuffer::target(gbuffer::EXPONENT_FORMAT),
                gbuffer::target(gbuffer::ID_FORMAT),
            ],
            gbuffer::depth_state(true, targets::DEPTH_COMPARE),
        );
        let material_layout =
            ctx.device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("inferred lighting material bind group layout"),
                    entries: &[
                        entry::uniform(0),
                        entry::depth(1),
                        entry::texture(2, wgpu::TextureSampleType::Uint),
                        entry::float(3),
                        entry::float(4),
                    ],
                });
        let material = SurfacePass::new(
            ctx,
            scene,
            "inferred lighting material",
            "inferred_material.wgsl",
            Vec::new(),
            gbuffer::COLOUR_BITS,
            Some(&material_layout),
            vec![gbuffer::target(targets::HDR_FORMAT)],
            gbuffer::depth_state(true, targets::DEPTH_COMPARE),
        );
        let light_layout = deferred_lighting::light_layout(&ctx.device, LABEL, normals);
        let lights = LightVolumes::new(
            ctx,
            scene,
            LABEL,
            &light_layout,
            light_volumes::shader_key(false, normals),
            &[
                settings.light_format.format(),
                settings.light_format.format(),
            ],
        );
        let (sw, sh) = settings.scaled_size(width, height);
        InferredLighting {
            scaled: LightTargets::new(&ctx.device, LABEL, &settings, sw, sh),
            id: RenderTarget::new(
                &ctx.device,
                "inferred lighting id",
                sw,
                sh,
                gbuffer::ID_FORMAT,
            ),
            output: OutputTargets::new(&ctx.device, width, height),
            settings,
            gbuffer,
            material,
            material_layout,
            transparent: SurfacePass::transparent(ctx, scene, "inferred lighting transparent"),
            light_layout,
            lights,
            uniform: DeferredUniform::new(&ctx.device, LABEL),
            resolve: ResolvePass::new(&ctx.device),
            profiler: GpuProfiler::new(ctx, LABEL),
        }
    }

    /// Every program of the technique, for every normal encoding.
    pub fn shader_keys() -> Vec<ShaderKey> {
        deferred_lighting::lighting_shader_keys(&gbuffer_defines, "inferred_material.wgsl")
    }

    /// The programs draws of `variant` use (for every normal encoding), and the light pass.
    pub fn variant_keys(variant: SurfaceVariant) -> Vec<ShaderKey> {
        deferred_lighting::lighting_variant_keys(
            variant,
            &gbuffer_defines,
            "inferred_material.wgsl",
        )
    }

    /// The settings in use (after falling back for missing features; the scale clamped).
    pub fn settings(&self) -> &GBufferSettings {
        &self.settings
    }

    /// The size of the G-buffer and light buffers.
    pub fn scaled_size(&self) -> (u32, u32) {
        self.scaled.size()
    }

    /// The light draws of the last frame.
    pub fn light_plan(&self) -> &light_volumes::LightPlan {
        self.lights.plan()
    }
}

impl Renderer for InferredLighting {
    fn technique(&self) -> Technique {
        Technique::InferredLighting
    }

    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        if (self.output.hdr.width, self.output.hdr.height) == (width.max(1), height.max(1)) {
            return;
        }
        let (sw, sh) = self.settings.scaled_size(width, height);
        self.scaled = LightTargets::new(&ctx.device, LABEL, &self.settings, sw, sh);
        self.id = RenderTarget::new(
            &ctx.device,
            "inferred lighting id",
            sw,
            sh,
            gbuffer::ID_FORMAT,
        );
        self.output = OutputTargets::new(&ctx.device, width, height);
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
        self.gbuffer.prepare(ctx, shaders, frame.opaque())?;
        self.material.prepare(ctx, shaders, frame.opaque())?;
        self.transparent
            .prepare(ctx, shaders, frame.transparent())?;
        self.lights.prepare(ctx, shaders, frame)?;
        let t = &self.scaled;
        self.uniform.write(
            ctx,
            &GpuDeferredFrame::new(
                frame,
                t.size(),
                [PLANE_TOLERANCE, NORMAL_COS, PLANE_TOLERANCE_M, 0.0],
            ),
        );
        let light_group = deferred_lighting::light_bind_group(
            &ctx.device,
            LABEL,
            &self.light_layout,
            &self.uniform,
            &self.lights,
            t,
        );
        let material_group = gbuffer::bind_group(
            &ctx.device,
            "inferred lighting material bind group",
            &self.material_layout,
            &[
                self.uniform.buffer.as_entire_binding(),
                wgpu::BindingResource::TextureView(&t.depth.view),
                wgpu::BindingResource::TextureView(&self.id.view),
                wgpu::BindingResource::TextureView(&t.diffuse.view),
                wgpu::BindingResource::TextureView(&t.specular.view),
            ],
        );
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("inferred lighting frame"),
            });
        self.profiler.begin_frame();
        deferred_lighting::record_gbuffer_and_lights(
            &mut encoder,
            &mut self.profiler,
            LABEL,
            inputs,
            &self.gbuffer,
            Some(&self.id),
            &self.lights,
            &light_group,
            t,
        );
        let out = &self.output;
        {
            let slot = self.profiler.pass("material");
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("inferred lighting material pass"),
                color_attachments: &[gbuffer::color_attachment(
                    &out.hdr.view,
                    Some(wgpu::Color::BLACK),
                )],
                depth_stencil_attachment: gbuffer::depth_clear(&out.depth.view),
                timestamp_writes: self.profiler.timestamp_writes(slot),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            self.profiler.begin_stats(&mut pass, slot);
            pass.set_bind_group(0, scene.frame_bind_group(), &[]);
            pass.set_bind_group(2, &material_group, &[]);
            self.material.draw(&mut pass, scene, frame.opaque());
            self.profiler.end_stats(&mut pass, slot);
        }
        deferred_lighting::record_transparent(
            &mut encoder,
            &mut self.profiler,
            LABEL,
            inputs,
            &self.transparent,
            &out.hdr,
            &out.depth,
        );
        self.resolve.finish_frame(
            ctx,
            shaders,
            encoder,
            &mut self.profiler,
            &out.hdr.view,
            inputs,
        )
    }

    fn target_bytes(&self) -> u64 {
        self.scaled.bytes() + self.id.bytes() + self.output.hdr.bytes() + self.output.depth.bytes()
    }

    fn hdr_color(&self) -> Option<&wgpu::Texture> {
        Some(&self.output.hdr.texture)
    }
}
