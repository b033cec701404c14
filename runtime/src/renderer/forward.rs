//! Forward shading: every object is lit where it is drawn.
//!
//! # Passes
//!
//! 1. **forward** — one geometry pass ([`SurfacePass::forward`](super::passes::SurfacePass::forward))
//!    over the culled draw list into the HDR target: opaque
//!    draws (grouped by pipeline and material), then transparent ones back to front with
//!    alpha blending and no depth writes. Each fragment evaluates docs/SHADING.md's equation with
//!    `shaders/lighting.inc.wgsl` over its draw's light list: every directional light and
//!    every point light whose sphere, and spot light whose cone clipped to its radius, touches
//!    the instance's world box, read from a
//!    storage buffer (no limit on lights per object).
//! 2. **resolve** — HDR → clamped [0, 1] → 8-bit sRGB output ([`super::targets::ResolvePass`]).
//!
//! # Render targets
//!
//! | target | format | bytes per pixel |
//! |---|---|---|
//! | colour | `Rgba16Float` (linear HDR) | 8 |
//! | depth | `Depth32Float`, reversed Z | 4 |
//!
//! 12 bytes per pixel in all (the output image is not counted).
//!
//! # Costs and limits
//!
//! Cost grows with (shaded fragments × lights per object): a large object touched by many
//! small lights pays for all of them at every pixel, overdraw included — the weakness deferred
//! techniques address. Light lists are per object, built on the CPU each frame: the lights
//! are culled against the frustum once (spot lights as cones clipped to their radius), binned
//! in a uniform grid, and each visible object tests only the lights of the cells its box
//! overlaps ([`crate::cull::LightBins`]). One pipeline per shader variant (material textures present,
//! normal map, transparency, the scene's light kinds) × culling state, compiled on first use.
//! Transparency is sorted per object, not per triangle: intersecting transparent objects can
//! blend in the wrong order.

use crate::gpu::GpuContext;
use crate::renderer::gpu_scene::GpuScene;
use crate::renderer::passes::{self, profiled_pass, SurfacePass};
use crate::renderer::plan::{self, FramePlan};
use crate::renderer::targets::{HdrTargets, ResolvePass};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{FrameInputs, PassTiming, RenderError, Renderer, Technique, TechniqueInfo};
use crate::shaders::{ShaderKey, ShaderLibrary, SurfaceVariant};

/// The row of [`Technique::info`].
pub const INFO: TechniqueInfo = TechniqueInfo {
    name: "forward",
    exact: true,
    build: |ctx, scene, width, height, _settings| Box::new(Forward::new(ctx, scene, width, height)),
    shader_keys: Forward::shader_keys,
};

pub struct Forward {
    targets: HdrTargets,
    pass: SurfacePass,
    resolve: ResolvePass,
    profiler: GpuProfiler,
    plan: Option<FramePlan>,
}

impl Forward {
    pub fn new(ctx: &GpuContext, scene: &GpuScene, width: u32, height: u32) -> Forward {
        Forward {
            targets: HdrTargets::new(&ctx.device, "forward", width, height),
            pass: SurfacePass::forward(ctx, scene, "forward", true),
            resolve: ResolvePass::new(&ctx.device),
            profiler: GpuProfiler::new(ctx, "forward"),
            plan: None,
        }
    }

    /// Every variant of `forward.wgsl`.
    pub fn shader_keys() -> Vec<ShaderKey> {
        SurfaceVariant::all()
            .map(SurfacePass::forward_key)
            .collect()
    }
}

impl Renderer for Forward {
    fn technique(&self) -> Technique {
        Technique::Forward
    }

    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        if (self.targets.color.width, self.targets.color.height) != (width.max(1), height.max(1)) {
            self.targets = HdrTargets::new(&ctx.device, "forward", width, height);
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
        self.plan = Some(plan::plan(
            Technique::Forward,
            &Default::default(),
            frame,
            inputs.output_format,
        ));
        self.pass.prepare(ctx, shaders, &frame.items)?;
        let mut encoder = passes::begin_frame(ctx, &mut self.profiler, "forward");
        let t = &self.targets;
        profiled_pass(
            &mut encoder,
            &mut self.profiler,
            "forward",
            "forward pass",
            &[passes::color_attachment(
                &t.color.view,
                Some(wgpu::Color::BLACK),
            )],
            passes::depth_clear(&t.depth.view),
            |pass| {
                pass.set_bind_group(0, inputs.scene.frame_bind_group(), &[]);
                self.pass.draw(pass, inputs.scene, &frame.items);
            },
        );
        self.resolve.finish_frame(
            ctx,
            shaders,
            encoder,
            &mut self.profiler,
            &t.color.view,
            inputs,
        )
    }

    fn target_bytes(&self) -> u64 {
        self.targets.bytes()
    }

    fn profiler(&self) -> &GpuProfiler {
        &self.profiler
    }

    fn hdr_color(&self) -> Option<&wgpu::Texture> {
        Some(&self.targets.color.texture)
    }

    fn debug_targets(&self) -> crate::renderer::debug::DebugTargets<'_> {
        crate::renderer::debug::DebugTargets {
            depth: Some(&self.targets.depth),
            ..Default::default()
        }
    }

    fn last_plan(&self) -> Option<&FramePlan> {
        self.plan.as_ref()
    }
}
