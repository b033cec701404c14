//! Deferred lighting (light pre-pass): a thin G-buffer, lights summed into two HDR buffers,
//! then a second geometry pass applies the materials.
//!
//! # Passes
//!
//! 1. **gbuffer** — the opaque draws write the shading normal (normal maps applied), the
//!    exponent s and depth.
//! 2. **lights** — every light draws its volume ([`super::light_volumes`], the same draws as
//!    deferred shading) and adds, per covered pixel, SHADING.md's two sums
//!    `D = Σ spot·att·col·max(N·L, 0)` and `S = Σ spot·att·col·[N·L > 0]·max(N·H, 0)^s` to two
//!    light buffers (additive blending), reading the G-buffer depth as a read-only attachment.
//! 3. **material** — the opaque draws again, depth-tested (`GreaterEqual`, no writes) against
//!    the G-buffer's depth so that only the visible surface shades; each fragment evaluates its
//!    material and writes `e + c_amb·m_d + m_d·D + m_s·S` (`shade` of the lighting include).
//!    The sum is separable, so this is exact, not an approximation (SHADING.md).
//! 4. **transparent** — forward shading's pipelines, back to front, when there are any.
//! 5. **resolve** — HDR → 8-bit sRGB.
//!
//! # Render targets (output size)
//!
//! | target | format | bytes per pixel |
//! |---|---|---|
//! | normal | by [`NormalEncoding`]: `R32Uint` octahedral 2×16 (default), `Rgba8Unorm`, `Rgba16Float` | 4, 4 or 8 |
//! | exponent s | `R16Float` | 2 |
//! | diffuse light D | by [`LightFormat`]: `Rgba16Float` (default), `Rgba32Float`, `Rg11b10Float` | 8, 16 or 4 |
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
use crate::renderer::forward::Forward;
use crate::renderer::gbuffer::{
    self, entry, DeferredUniform, GBufferSettings, GpuDeferredFrame, LightFormat, NormalEncoding,
    SurfacePass,
};
use crate::renderer::gpu_scene::GpuScene;
use crate::renderer::light_volumes::{self, LightVolumes};
use crate::renderer::targets::{self, RenderTarget, ResolvePass};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{FrameInputs, PassTiming, RenderError, Renderer, Technique};
use crate::shaders::{ShaderKey, ShaderLibrary, SurfaceVariant};

/// This technique's WGSL (the includes and `forward.wgsl` for transparent objects included).
pub const SHADERS: &[(&str, &str)] = gbuffer::SHADERS;

/// Thin G-buffer (normal, exponent, depth) and the two light buffers, all at one size (the
/// output's for deferred lighting, the scaled size for inferred lighting).
pub(crate) struct LightTargets {
    pub normal: RenderTarget,
    pub exponent: RenderTarget,
    pub depth: RenderTarget,
    pub diffuse: RenderTarget,
    pub specular: RenderTarget,
}

impl LightTargets {
    pub fn new(
        device: &wgpu::Device,
        label: &str,
        settings: &GBufferSettings,
        width: u32,
        height: u32,
    ) -> LightTargets {
        let t = |name: &str, format| {
            RenderTarget::new(device, &format!("{label} {name}"), width, height, format)
        };
        let light = settings.light_format.format();
        LightTargets {
            normal: t("normal", settings.normal_encoding.format()),
            exponent: t("exponent", gbuffer::EXPONENT_FORMAT),
            depth: t("depth", targets::DEPTH_FORMAT),
            diffuse: t("diffuse light", light),
            specular: t("specular light", light),
        }
    }

    pub fn bytes(&self) -> u64 {
        [
            &self.normal,
            &self.exponent,
            &self.depth,
            &self.diffuse,
            &self.specular,
        ]
        .iter()
        .map(|t| t.bytes())
        .sum()
    }

    pub fn size(&self) -> (u32, u32) {
        (self.depth.width, self.depth.height)
    }
}

/// The light pass's group 2 of deferred and inferred lighting.
pub(crate) fn light_layout(
    device: &wgpu::Device,
    label: &str,
    normals: NormalEncoding,
) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(&format!("{label} light bind group layout")),
        entries: &[
            entry::uniform(0),
            entry::storage(1),
            entry::depth(2),
            entry::texture(3, normals.sample_type()),
            entry::float(4),
        ],
    })
}

pub(crate) fn light_bind_group(
    device: &wgpu::Device,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    uniform: &DeferredUniform,
    lights: &LightVolumes,
    t: &LightTargets,
) -> wgpu::BindGroup {
    gbuffer::bind_group(
        device,
        &format!("{label} light bind group"),
        layout,
        &[
            uniform.buffer.as_entire_binding(),
            lights.list().as_entire_binding(),
            wgpu::BindingResource::TextureView(&t.depth.view),
            wgpu::BindingResource::TextureView(&t.normal.view),
            wgpu::BindingResource::TextureView(&t.exponent.view),
        ],
    )
}

/// Records the thin G-buffer pass and the light pass into `t`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn record_gbuffer_and_lights(
    encoder: &mut wgpu::CommandEncoder,
    profiler: &mut GpuProfiler,
    label: &str,
    inputs: &FrameInputs<'_>,
    gbuffer_pass: &SurfacePass,
    id: Option<&RenderTarget>,
    lights: &LightVolumes,
    light_group: &wgpu::BindGroup,
    t: &LightTargets,
) {
    let scene = inputs.scene;
    let frame = inputs.frame;
    let zero = Some(wgpu::Color::TRANSPARENT);
    {
        let slot = profiler.pass("gbuffer");
        let mut colors = vec![
            gbuffer::color_attachment(&t.normal.view, zero),
            gbuffer::color_attachment(&t.exponent.view, zero),
        ];
        if let Some(id) = id {
            let c = gbuffer::ID_CLEAR as f64;
            colors.push(gbuffer::color_attachment(
                &id.view,
                Some(wgpu::Color {
                    r: c,
                    g: c,
                    b: c,
                    a: c,
                }),
            ));
        }
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(&format!("{label} gbuffer pass")),
            color_attachments: &colors,
            depth_stencil_attachment: gbuffer::depth_clear(&t.depth.view),
            timestamp_writes: profiler.timestamp_writes(slot),
            occlusion_query_set: None,
            multiview_mask: None,
        });
        profiler.begin_stats(&mut pass, slot);
        pass.set_bind_group(0, scene.frame_bind_group(), &[]);
        gbuffer_pass.draw(&mut pass, scene, frame.opaque());
        profiler.end_stats(&mut pass, slot);
    }
    {
        let slot = profiler.pass("lights");
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(&format!("{label} light pass")),
            color_attachments: &[
                gbuffer::color_attachment(&t.diffuse.view, zero),
                gbuffer::color_attachment(&t.specular.view, zero),
            ],
            depth_stencil_attachment: gbuffer::depth_read_only(&t.depth.view),
            timestamp_writes: profiler.timestamp_writes(slot),
            occlusion_query_set: None,
            multiview_mask: None,
        });
        profiler.begin_stats(&mut pass, slot);
        pass.set_bind_group(0, scene.frame_bind_group(), &[]);
        pass.set_bind_group(1, &scene.empty_material_bind_group, &[]);
        pass.set_bind_group(2, light_group, &[]);
        lights.record(&mut pass);
        profiler.end_stats(&mut pass, slot);
    }
}

/// Records the transparent pass (when there are transparent draws) into `hdr` with `depth`.
pub(crate) fn record_transparent(
    encoder: &mut wgpu::CommandEncoder,
    profiler: &mut GpuProfiler,
    label: &str,
    inputs: &FrameInputs<'_>,
    transparent: &SurfacePass,
    hdr: &RenderTarget,
    depth: &RenderTarget,
) {
    let frame = inputs.frame;
    if frame.transparent().is_empty() {
        return;
    }
    let slot = profiler.pass("transparent");
    let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(&format!("{label} transparent pass")),
        color_attachments: &[gbuffer::color_attachment(&hdr.view, None)],
        depth_stencil_attachment: gbuffer::depth_read_only(&depth.view),
        timestamp_writes: profiler.timestamp_writes(slot),
        occlusion_query_set: None,
        multiview_mask: None,
    });
    profiler.begin_stats(&mut pass, slot);
    pass.set_bind_group(0, inputs.scene.frame_bind_group(), &[]);
    transparent.draw(&mut pass, inputs.scene, frame.transparent());
    profiler.end_stats(&mut pass, slot);
}

/// Every program of deferred or inferred lighting (they differ in their G-buffer defines and
/// material pass), for every normal encoding.
pub(crate) fn lighting_shader_keys(
    gbuffer_defines: &dyn Fn(NormalEncoding) -> Vec<&'static str>,
    material_file: &'static str,
) -> Vec<ShaderKey> {
    let mut keys = Vec::new();
    for n in NormalEncoding::ALL {
        keys.extend(gbuffer::keys_over(
            "gbuffer.wgsl",
            SurfaceVariant::NORMAL_MAP,
            &gbuffer_defines(n),
        ));
        keys.push(light_volumes::shader_key(false, n));
    }
    keys.extend(gbuffer::keys_over(material_file, gbuffer::COLOUR_BITS, &[]));
    keys
}

/// The keys of deferred and inferred lighting for draws of `variant`, every encoding.
pub(crate) fn lighting_variant_keys(
    variant: SurfaceVariant,
    gbuffer_defines: &dyn Fn(NormalEncoding) -> Vec<&'static str>,
    material_file: &'static str,
) -> Vec<ShaderKey> {
    let mut keys = Vec::new();
    if variant.has(SurfaceVariant::ALPHA_BLEND) {
        keys.push(Forward::shader_key(variant));
    } else {
        keys.push(SurfacePass::shader_key_of(
            material_file,
            &[],
            SurfaceVariant(variant.0 & gbuffer::COLOUR_BITS),
        ));
        for n in NormalEncoding::ALL {
            keys.push(SurfacePass::shader_key_of(
                "gbuffer.wgsl",
                &gbuffer_defines(n),
                SurfaceVariant(variant.0 & SurfaceVariant::NORMAL_MAP),
            ));
        }
    }
    for n in NormalEncoding::ALL {
        keys.push(light_volumes::shader_key(false, n));
    }
    keys
}

fn gbuffer_defines(normals: NormalEncoding) -> Vec<&'static str> {
    vec!["GBUFFER_THIN", normals.define()]
}

pub struct DeferredLighting {
    settings: GBufferSettings,
    targets: LightTargets,
    hdr: RenderTarget,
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

impl DeferredLighting {
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        shaders: &mut ShaderLibrary,
        width: u32,
        height: u32,
        settings: &GBufferSettings,
    ) -> DeferredLighting {
        shaders.register_all(SHADERS);
        let settings = settings.resolved_for(&ctx.caps, "deferred lighting");
        let label = "deferred lighting";
        let normals = settings.normal_encoding;
        let gbuffer = SurfacePass::new(
            ctx,
            scene,
            "deferred lighting gbuffer",
            "gbuffer.wgsl",
            gbuffer_defines(normals),
            SurfaceVariant::NORMAL_MAP,
            None,
            vec![
                gbuffer::target(normals.format()),
                gbuffer::target(gbuffer::EXPONENT_FORMAT),
            ],
            gbuffer::depth_state(true, targets::DEPTH_COMPARE),
        );
        let material_layout =
            ctx.device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("deferred lighting material bind group layout"),
                    entries: &[entry::float(0), entry::float(1)],
                });
        let material = SurfacePass::new(
            ctx,
            scene,
            "deferred lighting material",
            "deferred_material.wgsl",
            Vec::new(),
            gbuffer::COLOUR_BITS,
            Some(&material_layout),
            vec![gbuffer::target(targets::HDR_FORMAT)],
            gbuffer::depth_state(false, targets::DEPTH_COMPARE),
        );
        let light_layout = light_layout(&ctx.device, label, normals);
        let lights = LightVolumes::new(
            ctx,
            scene,
            label,
            &light_layout,
            light_volumes::shader_key(false, normals),
            &[
                settings.light_format.format(),
                settings.light_format.format(),
            ],
        );
        DeferredLighting {
            targets: LightTargets::new(&ctx.device, label, &settings, width, height),
            hdr: RenderTarget::new(
                &ctx.device,
                "deferred lighting hdr colour",
                width,
                height,
                targets::HDR_FORMAT,
            ),
            settings,
            gbuffer,
            material,
            material_layout,
            transparent: SurfacePass::transparent(ctx, scene, "deferred lighting transparent"),
            light_layout,
            lights,
            uniform: DeferredUniform::new(&ctx.device, label),
            resolve: ResolvePass::new(&ctx.device),
            profiler: GpuProfiler::new(ctx, label),
        }
    }

    /// Every program of the technique, for every normal encoding.
    pub fn shader_keys() -> Vec<ShaderKey> {
        lighting_shader_keys(&gbuffer_defines, "deferred_material.wgsl")
    }

    /// The programs draws of `variant` use (for every normal encoding), and the light pass.
    pub fn variant_keys(variant: SurfaceVariant) -> Vec<ShaderKey> {
        lighting_variant_keys(variant, &gbuffer_defines, "deferred_material.wgsl")
    }

    /// The settings in use (after falling back for missing features).
    pub fn settings(&self) -> &GBufferSettings {
        &self.settings
    }

    /// The light draws of the last frame.
    pub fn light_plan(&self) -> &light_volumes::LightPlan {
        self.lights.plan()
    }

    /// The light format in use.
    pub fn light_format(&self) -> LightFormat {
        self.settings.light_format
    }
}

impl Renderer for DeferredLighting {
    fn technique(&self) -> Technique {
        Technique::DeferredLighting
    }

    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        if (self.hdr.width, self.hdr.height) != (width.max(1), height.max(1)) {
            self.targets = LightTargets::new(
                &ctx.device,
                "deferred lighting",
                &self.settings,
                width,
                height,
            );
            self.hdr = RenderTarget::new(
                &ctx.device,
                "deferred lighting hdr colour",
                width,
                height,
                targets::HDR_FORMAT,
            );
        }
    }

    fn render(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        inputs: &FrameInputs<'_>,
    ) -> Result<Vec<PassTiming>, RenderError> {
        let label = "deferred lighting";
        let frame = inputs.frame;
        let scene = inputs.scene;
        self.resize(ctx, frame.width, frame.height);
        self.gbuffer.prepare(ctx, shaders, frame.opaque())?;
        self.material.prepare(ctx, shaders, frame.opaque())?;
        self.transparent
            .prepare(ctx, shaders, frame.transparent())?;
        self.lights.prepare(ctx, shaders, frame)?;
        let t = &self.targets;
        self.uniform
            .write(ctx, &GpuDeferredFrame::new(frame, t.size(), [0.0; 4]));
        let light_group = light_bind_group(
            &ctx.device,
            label,
            &self.light_layout,
            &self.uniform,
            &self.lights,
            t,
        );
        let material_group = gbuffer::bind_group(
            &ctx.device,
            "deferred lighting material bind group",
            &self.material_layout,
            &[
                wgpu::BindingResource::TextureView(&t.diffuse.view),
                wgpu::BindingResource::TextureView(&t.specular.view),
            ],
        );
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("deferred lighting frame"),
            });
        self.profiler.begin_frame();
        record_gbuffer_and_lights(
            &mut encoder,
            &mut self.profiler,
            label,
            inputs,
            &self.gbuffer,
            None,
            &self.lights,
            &light_group,
            t,
        );
        {
            let slot = self.profiler.pass("material");
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("deferred lighting material pass"),
                color_attachments: &[gbuffer::color_attachment(
                    &self.hdr.view,
                    Some(wgpu::Color::BLACK),
                )],
                depth_stencil_attachment: gbuffer::depth_read_only(&t.depth.view),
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
        record_transparent(
            &mut encoder,
            &mut self.profiler,
            label,
            inputs,
            &self.transparent,
            &self.hdr,
            &t.depth,
        );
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
        self.targets.bytes() + self.hdr.bytes()
    }

    fn hdr_color(&self) -> Option<&wgpu::Texture> {
        Some(&self.hdr.texture)
    }
}
