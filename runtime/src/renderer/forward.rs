//! Forward shading: every object is lit where it is drawn.
//!
//! # Passes
//!
//! 1. **forward** — one geometry pass over the culled draw list into the HDR target: opaque
//!    draws (grouped by pipeline and material), then transparent ones back to front with
//!    alpha blending and no depth writes. Each fragment evaluates SHADING.md's equation with
//!    `shaders/lighting.inc.wgsl` over its draw's light list: every directional light and
//!    every point or spot light whose sphere touches the instance's world box, read from a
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
//! techniques address. Light lists are per object, built on the CPU each frame
//! (objects × lights tests). One pipeline per shader variant (material textures present,
//! normal map, transparency, the scene's light kinds) × culling state, compiled on first use.
//! Transparency is sorted per object, not per triangle: intersecting transparent objects can
//! blend in the wrong order.

use std::collections::HashMap;

use crate::gpu::GpuContext;
use crate::renderer::gpu_scene::{vertex_layouts, GpuScene, PipelineKey};
use crate::renderer::targets::{self, HdrTargets, ResolvePass};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{FrameInputs, PassTiming, RenderError, Renderer, Technique};
use crate::shaders::{ShaderError, ShaderKey, ShaderLibrary, SurfaceVariant};

/// This technique's own WGSL (the includes are shared).
pub const SHADERS: &[(&str, &str)] = &[(
    "forward.wgsl",
    include_str!("../../../shaders/forward.wgsl"),
)];

pub struct Forward {
    targets: HdrTargets,
    layout: wgpu::PipelineLayout,
    pipelines: HashMap<PipelineKey, wgpu::RenderPipeline>,
    generation: u64,
    resolve: ResolvePass,
    profiler: GpuProfiler,
}

impl Forward {
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        shaders: &mut ShaderLibrary,
        width: u32,
        height: u32,
    ) -> Forward {
        shaders.register_all(SHADERS);
        let layout = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("forward pipeline layout"),
                bind_group_layouts: &[Some(&scene.frame_layout), Some(&scene.material_layout)],
                immediate_size: 0,
            });
        Forward {
            targets: HdrTargets::new(&ctx.device, "forward", width, height),
            layout,
            pipelines: HashMap::new(),
            generation: shaders.generation(),
            resolve: ResolvePass::new(&ctx.device),
            profiler: GpuProfiler::new(ctx, "forward"),
        }
    }

    pub fn shader_key(variant: SurfaceVariant) -> ShaderKey {
        ShaderKey::new("forward.wgsl", &variant.defines())
    }

    /// Every variant of `forward.wgsl`.
    pub fn shader_keys() -> Vec<ShaderKey> {
        SurfaceVariant::all().map(Self::shader_key).collect()
    }

    fn ensure_pipeline(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        key: PipelineKey,
    ) -> Result<(), ShaderError> {
        if self.pipelines.contains_key(&key) {
            return Ok(());
        }
        let module = shaders.module(&ctx.device, &Self::shader_key(key.variant))?;
        let blend = key.variant.has(SurfaceVariant::ALPHA_BLEND);
        let buffers: Vec<Option<wgpu::VertexBufferLayout<'_>>> =
            vertex_layouts(key.variant).into_iter().map(Some).collect();
        let pipeline = ctx
            .device
            .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(&format!("forward pipeline {key:?}")),
                layout: Some(&self.layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &buffers,
                },
                primitive: key.primitive(),
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: targets::DEPTH_FORMAT,
                    depth_write_enabled: Some(!blend),
                    depth_compare: Some(targets::DEPTH_COMPARE),
                    stencil: wgpu::StencilState::default(),
                    bias: wgpu::DepthBiasState::default(),
                }),
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: targets::HDR_FORMAT,
                        blend: blend.then_some(wgpu::BlendState::ALPHA_BLENDING),
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            });
        self.pipelines.insert(key, pipeline);
        Ok(())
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
        if self.generation != shaders.generation() {
            self.pipelines.clear();
            self.generation = shaders.generation();
        }
        let frame = inputs.frame;
        self.resize(ctx, frame.width, frame.height);
        for item in &frame.items {
            self.ensure_pipeline(ctx, shaders, item.pipeline_key())?;
        }
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("forward frame"),
            });
        self.profiler.begin_frame();
        {
            let slot = self.profiler.pass("forward");
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("forward pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &self.targets.color.view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.targets.depth.view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(targets::DEPTH_CLEAR),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: self.profiler.timestamp_writes(slot),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            self.profiler.begin_stats(&mut pass, slot);
            pass.set_bind_group(0, inputs.scene.frame_bind_group(), &[]);
            let mut bound_pipeline = None;
            let mut bound_material = None;
            for item in &frame.items {
                let key = item.pipeline_key();
                if bound_pipeline != Some(key) {
                    let Some(p) = self.pipelines.get(&key) else {
                        continue;
                    };
                    pass.set_pipeline(p);
                    bound_pipeline = Some(key);
                }
                if bound_material != Some(item.material) {
                    let group = inputs
                        .scene
                        .material_bind_groups
                        .get(item.material as usize)
                        .unwrap_or(&inputs.scene.empty_material_bind_group);
                    pass.set_bind_group(1, group, &[]);
                    bound_material = Some(item.material);
                }
                inputs.scene.draw(&mut pass, item);
            }
            self.profiler.end_stats(&mut pass, slot);
        }
        self.resolve.finish_frame(
            ctx,
            shaders,
            encoder,
            &mut self.profiler,
            &self.targets.color.view,
            inputs,
        )
    }

    fn target_bytes(&self) -> u64 {
        self.targets.bytes()
    }

    fn hdr_color(&self) -> Option<&wgpu::Texture> {
        Some(&self.targets.color.texture)
    }
}
