//! The light pre-pass deferred lighting and inferred lighting share: a thin G-buffer, then
//! every light summed into two light buffers.
//!
//! 1. **gbuffer** — the opaque draws write the shading normal (normal maps applied), the
//!    exponent s and depth; with an id target (inferred lighting) also the draw index and the
//!    octahedral vertex normal.
//! 2. **lights** — every light draws its volume ([`super::light_volumes`]) and adds, per
//!    covered pixel, docs/SHADING.md's two sums `D = Σ spot·att·col·max(N·L, 0)` and
//!    `S = Σ spot·att·col·[N·L > 0]·max(N·H, 0)^s` to the two light buffers (additive
//!    blending), reading the G-buffer depth as a read-only attachment.
//!
//! All of [`LightTargets`] have one size: the output's for deferred lighting, the scaled size
//! for inferred lighting. The techniques then differ in their [`MaterialPass`]: its WGSL file,
//! what it reads (group 2) and its depth attachment.

use crate::gpu::GpuContext;
use crate::renderer::gbuffer::DeferredUniform;
use crate::renderer::gpu_scene::GpuScene;
use crate::renderer::light_volumes::{self, LightPlan, LightVolumes};
use crate::renderer::passes::{self, entry, profiled_pass, SurfacePass};
use crate::renderer::plan::SurfaceSpec;
use crate::renderer::settings::{GBufferSettings, NormalEncoding};
use crate::renderer::targets::{self, RenderTarget};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::FrameInputs;
use crate::shaders::{ShaderError, ShaderKey, ShaderLibrary, SurfaceVariant};

/// The thin G-buffer's exponent s.
pub const EXPONENT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R16Float;
/// Inferred lighting's object id: (draw index, octahedral vertex normal packed 2×16 bits).
pub const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rg32Uint;
/// The id of texels no object covers.
pub const ID_CLEAR: u32 = u32::MAX;
/// Variant bits of a material pass: the colour slots, alpha test and vertex colours (normals
/// come from the light buffers).
pub const COLOUR_BITS: u32 = SurfaceVariant::DIFFUSE_TEXTURE
    | SurfaceVariant::SPECULAR_TEXTURE
    | SurfaceVariant::EMISSION_TEXTURE
    | SurfaceVariant::ALPHA_TEST
    | SurfaceVariant::VERTEX_COLOR;
/// Variant bits of the thin G-buffer pass: normal maps, and the alpha test (its holes must
/// not reach the depth and normal targets).
pub const THIN_GBUFFER_BITS: u32 = SurfaceVariant::NORMAL_MAP | SurfaceVariant::ALPHA_TEST;

/// Thin G-buffer (normal, exponent, depth, and the id when asked) and the two light buffers,
/// all at one size.
pub struct LightTargets {
    pub normal: RenderTarget,
    pub exponent: RenderTarget,
    pub id: Option<RenderTarget>,
    pub depth: RenderTarget,
    pub diffuse: RenderTarget,
    pub specular: RenderTarget,
}

impl LightTargets {
    fn new(
        device: &wgpu::Device,
        label: &str,
        settings: &GBufferSettings,
        with_id: bool,
        (width, height): (u32, u32),
    ) -> LightTargets {
        let t = |name: &str, format| {
            RenderTarget::new(device, &format!("{label} {name}"), width, height, format)
        };
        let light = settings.light_format.format();
        LightTargets {
            normal: t("normal", settings.normal_encoding.format()),
            exponent: t("exponent", EXPONENT_FORMAT),
            id: with_id.then(|| t("id", ID_FORMAT)),
            depth: t("depth", targets::DEPTH_FORMAT),
            diffuse: t("diffuse light", light),
            specular: t("specular light", light),
        }
    }

    pub fn bytes(&self) -> u64 {
        [
            Some(&self.normal),
            Some(&self.exponent),
            self.id.as_ref(),
            Some(&self.depth),
            Some(&self.diffuse),
            Some(&self.specular),
        ]
        .iter()
        .flatten()
        .map(|t| t.bytes())
        .sum()
    }

    pub fn size(&self) -> (u32, u32) {
        (self.depth.width, self.depth.height)
    }
}

/// The G-buffer defines of the pre-pass (`GBUFFER_ID` with the id target).
fn gbuffer_defines(normals: NormalEncoding, with_id: bool) -> Vec<&'static str> {
    let mut d = vec!["GBUFFER_THIN"];
    if with_id {
        d.push("GBUFFER_ID");
    }
    d.push(normals.define());
    d
}

/// The program of the thin G-buffer pass (the frame plan's, [`super::plan`]).
pub fn gbuffer_spec(normals: NormalEncoding, with_id: bool) -> SurfaceSpec {
    SurfaceSpec {
        file: "gbuffer.wgsl",
        defines: gbuffer_defines(normals, with_id),
        mask: THIN_GBUFFER_BITS,
    }
}

/// The program of a [`MaterialPass`] drawing with `file`.
pub fn material_spec(file: &'static str) -> SurfaceSpec {
    SurfaceSpec {
        file,
        defines: Vec::new(),
        mask: COLOUR_BITS,
    }
}

/// The thin G-buffer pass, the light pass and their targets.
pub struct LightPrepass {
    label: &'static str,
    settings: GBufferSettings,
    with_id: bool,
    targets: LightTargets,
    gbuffer: SurfacePass,
    layout: wgpu::BindGroupLayout,
    lights: LightVolumes,
}

impl LightPrepass {
    /// The pre-pass of technique `label` with `settings` (already resolved), its targets of
    /// `size`; `with_id` adds inferred lighting's id target.
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        label: &'static str,
        settings: &GBufferSettings,
        with_id: bool,
        size: (u32, u32),
    ) -> LightPrepass {
        let normals = settings.normal_encoding;
        let mut colour = vec![
            passes::target(normals.format()),
            passes::target(EXPONENT_FORMAT),
        ];
        if with_id {
            colour.push(passes::target(ID_FORMAT));
        }
        let spec = gbuffer_spec(normals, with_id);
        let gbuffer = SurfacePass::new(
            ctx,
            scene,
            &format!("{label} gbuffer"),
            spec.file,
            spec.defines,
            spec.mask,
            None,
            colour,
            passes::depth_state(true, targets::DEPTH_COMPARE),
        );
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(&format!("{label} light bind group layout")),
                entries: &[
                    entry::uniform(0),
                    entry::storage(1),
                    entry::depth(2),
                    entry::texture(3, normals.sample_type()),
                    entry::float(4),
                ],
            });
        let light = settings.light_format.format();
        let lights = LightVolumes::new(ctx, scene, label, &layout, &[light, light]);
        LightPrepass {
            label,
            settings: *settings,
            with_id,
            targets: LightTargets::new(&ctx.device, label, settings, with_id, size),
            gbuffer,
            layout,
            lights,
        }
    }

    /// Every program of the pre-pass, for every normal encoding.
    pub fn shader_keys(with_id: bool) -> Vec<ShaderKey> {
        let mut keys = Vec::new();
        for n in NormalEncoding::ALL {
            keys.extend(passes::keys_over(
                "gbuffer.wgsl",
                THIN_GBUFFER_BITS,
                &gbuffer_defines(n, with_id),
            ));
            keys.extend(light_volumes::shader_keys(false, n));
        }
        keys
    }

    /// Reallocates the targets at `size`.
    pub fn resize(&mut self, device: &wgpu::Device, size: (u32, u32)) {
        self.targets = LightTargets::new(device, self.label, &self.settings, self.with_id, size);
    }

    pub fn targets(&self) -> &LightTargets {
        &self.targets
    }

    /// The light draws of the last frame.
    pub fn plan(&self) -> &LightPlan {
        self.lights.plan()
    }

    /// Builds the pipelines of the frame's opaque draws and, when the frame plan has a light
    /// pass (`light_shader`, its program), of its lights, and uploads the light lists.
    pub fn prepare(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        inputs: &FrameInputs<'_>,
        light_shader: Option<&ShaderKey>,
    ) -> Result<(), ShaderError> {
        self.gbuffer.prepare(ctx, shaders, inputs.frame.opaque())?;
        match light_shader {
            Some(key) => self.lights.prepare(ctx, shaders, inputs.frame, key),
            None => Ok(()),
        }
    }

    /// Records the G-buffer pass and, with `lights`, the light pass (without, the light
    /// buffers are only cleared, in an unprofiled pass that draws nothing); `uniform` holds
    /// this frame's [`GpuDeferredFrame`](super::gbuffer::GpuDeferredFrame).
    pub fn record(
        &self,
        ctx: &GpuContext,
        encoder: &mut wgpu::CommandEncoder,
        profiler: &mut GpuProfiler,
        inputs: &FrameInputs<'_>,
        uniform: &DeferredUniform,
        lights: bool,
    ) {
        let (scene, t, label) = (inputs.scene, &self.targets, self.label);
        let light_group = passes::bind_group(
            &ctx.device,
            &format!("{label} light bind group"),
            &self.layout,
            &[
                uniform.buffer.as_entire_binding(),
                self.lights.list().as_entire_binding(),
                wgpu::BindingResource::TextureView(&t.depth.view),
                wgpu::BindingResource::TextureView(&t.normal.view),
                wgpu::BindingResource::TextureView(&t.exponent.view),
            ],
        );
        let zero = Some(wgpu::Color::TRANSPARENT);
        let mut colour = vec![
            passes::color_attachment(&t.normal.view, zero),
            passes::color_attachment(&t.exponent.view, zero),
        ];
        if let Some(id) = &t.id {
            let c = ID_CLEAR as f64;
            let clear = wgpu::Color {
                r: c,
                g: c,
                b: c,
                a: c,
            };
            colour.push(passes::color_attachment(&id.view, Some(clear)));
        }
        profiled_pass(
            encoder,
            profiler,
            "gbuffer",
            &format!("{label} gbuffer pass"),
            &colour,
            passes::depth_clear(&t.depth.view),
            |pass| {
                pass.set_bind_group(0, scene.frame_bind_group(), &[]);
                self.gbuffer.draw(pass, scene, inputs.frame.opaque());
            },
        );
        let light_targets = [
            passes::color_attachment(&t.diffuse.view, zero),
            passes::color_attachment(&t.specular.view, zero),
        ];
        if !lights {
            // Nothing to light: the material pass reads zero light.
            encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some(&format!("{label} light buffers clear")),
                color_attachments: &light_targets,
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            return;
        }
        profiled_pass(
            encoder,
            profiler,
            "lights",
            &format!("{label} light pass"),
            &light_targets,
            passes::depth_read_only(&t.depth.view),
            |pass| {
                pass.set_bind_group(0, scene.frame_bind_group(), &[]);
                pass.set_bind_group(1, &scene.empty_material_bind_group, &[]);
                pass.set_bind_group(2, &light_group, &[]);
                self.lights.record(pass);
            },
        );
    }
}

/// The material pass of deferred and inferred lighting: the opaque draws again, each fragment
/// evaluating its material (variant bits [`COLOUR_BITS`]) and applying the light buffers it
/// reads through group 2, into the HDR target.
pub struct MaterialPass {
    label: &'static str,
    layout: wgpu::BindGroupLayout,
    pass: SurfacePass,
}

impl MaterialPass {
    /// The pass of technique `label` drawing with `file`, whose group 2 has `entries`;
    /// `depth_writes` when it has a depth buffer of its own.
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        label: &'static str,
        file: &'static str,
        entries: &[wgpu::BindGroupLayoutEntry],
        depth_writes: bool,
    ) -> MaterialPass {
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(&format!("{label} material bind group layout")),
                entries,
            });
        let pass = SurfacePass::new(
            ctx,
            scene,
            &format!("{label} material"),
            file,
            Vec::new(),
            COLOUR_BITS,
            Some(&layout),
            vec![passes::target(targets::HDR_FORMAT)],
            passes::depth_state(depth_writes, targets::DEPTH_COMPARE),
        );
        MaterialPass {
            label,
            layout,
            pass,
        }
    }

    /// Every variant of `file` the pass can compile.
    pub fn shader_keys(file: &'static str) -> Vec<ShaderKey> {
        passes::keys_over(file, COLOUR_BITS, &[])
    }

    /// Builds the pipelines of the frame's opaque draws.
    pub fn prepare(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        inputs: &FrameInputs<'_>,
    ) -> Result<(), ShaderError> {
        self.pass.prepare(ctx, shaders, inputs.frame.opaque())
    }

    /// Records the pass into `hdr` (cleared to black) with `depth`, group 2 holding
    /// `resources` at bindings 0, 1, 2…
    #[allow(
        clippy::too_many_arguments,
        reason = "the frame's encoder and profiler, then what this pass reads and writes"
    )]
    pub fn record(
        &self,
        ctx: &GpuContext,
        encoder: &mut wgpu::CommandEncoder,
        profiler: &mut GpuProfiler,
        inputs: &FrameInputs<'_>,
        resources: &[wgpu::BindingResource<'_>],
        hdr: &RenderTarget,
        depth: Option<wgpu::RenderPassDepthStencilAttachment<'_>>,
    ) {
        let label = self.label;
        let group = passes::bind_group(
            &ctx.device,
            &format!("{label} material bind group"),
            &self.layout,
            resources,
        );
        profiled_pass(
            encoder,
            profiler,
            "material",
            &format!("{label} material pass"),
            &[passes::color_attachment(
                &hdr.view,
                Some(wgpu::Color::BLACK),
            )],
            depth,
            |pass| {
                pass.set_bind_group(0, inputs.scene.frame_bind_group(), &[]);
                pass.set_bind_group(2, &group, &[]);
                self.pass.draw(pass, inputs.scene, inputs.frame.opaque());
            },
        );
    }
}
