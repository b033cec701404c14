//! The building blocks every technique composes its frame from:
//!
//! - [`SurfacePass`]: the pipelines of a pass that draws the scene's geometry (forward
//!   shading's pass, the G-buffer, material and transparent passes), one per
//!   [`PipelineKey`], built on first use;
//! - [`TransparentPass`]: the transparent draws, back to front, with forward shading's
//!   pipelines into a finished HDR image (every deferred technique ends with it);
//! - [`begin_frame`] and [`profiled_pass`]: a frame's encoder, and one render pass timed and
//!   counted by the [`GpuProfiler`];
//! - attachment, target, depth-state and bind-group helpers ([`entry`], [`bind_group`]).

use std::collections::HashMap;

use crate::gpu::GpuContext;
use crate::renderer::gpu_scene::{vertex_layouts, DrawItem, GpuScene, PipelineKey};
use crate::renderer::targets::{self, RenderTarget};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::FrameInputs;
use crate::shaders::{ShaderError, ShaderKey, ShaderLibrary, SurfaceVariant};

/// Bind-group layout entries of the deferred passes (group 2).
pub mod entry {
    /// A buffer entry of any kind, visible to `visibility` (the light grid's compute passes
    /// use it too).
    pub fn buffer(
        binding: u32,
        visibility: wgpu::ShaderStages,
        ty: wgpu::BufferBindingType,
    ) -> wgpu::BindGroupLayoutEntry {
        wgpu::BindGroupLayoutEntry {
            binding,
            visibility,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }
    }

    /// A 2D, single-sampled texture entry visible to `visibility`.
    pub fn texture_in(
        binding: u32,
        visibility: wgpu::ShaderStages,
        sample_type: wgpu::TextureSampleType,
    ) -> wgpu::BindGroupLayoutEntry {
        wgpu::BindGroupLayoutEntry {
            binding,
            visibility,
            ty: wgpu::BindingType::Texture {
                sample_type,
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        }
    }

    pub fn uniform(binding: u32) -> wgpu::BindGroupLayoutEntry {
        buffer(
            binding,
            wgpu::ShaderStages::VERTEX_FRAGMENT,
            wgpu::BufferBindingType::Uniform,
        )
    }

    pub fn storage(binding: u32) -> wgpu::BindGroupLayoutEntry {
        buffer(
            binding,
            wgpu::ShaderStages::VERTEX_FRAGMENT,
            wgpu::BufferBindingType::Storage { read_only: true },
        )
    }

    pub fn texture(
        binding: u32,
        sample_type: wgpu::TextureSampleType,
    ) -> wgpu::BindGroupLayoutEntry {
        texture_in(binding, wgpu::ShaderStages::FRAGMENT, sample_type)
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

/// A bind group whose entries are `resources` at bindings `first`, `first` + 1…
pub fn bind_group_at(
    device: &wgpu::Device,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    first: u32,
    resources: &[wgpu::BindingResource<'_>],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry<'_>> = resources
        .iter()
        .enumerate()
        .map(|(i, r)| wgpu::BindGroupEntry {
            binding: first + i as u32,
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

/// A depth attachment that keeps what an earlier pass wrote (after a depth pre-pass).
pub fn depth_load(view: &wgpu::TextureView) -> Option<wgpu::RenderPassDepthStencilAttachment<'_>> {
    Some(wgpu::RenderPassDepthStencilAttachment {
        view,
        depth_ops: Some(wgpu::Operations {
            load: wgpu::LoadOp::Load,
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
    label: String,
    file: &'static str,
    defines: Vec<&'static str>,
    mask: u32,
    layout: wgpu::PipelineLayout,
    targets: Vec<Option<wgpu::ColorTargetState>>,
    /// Transparent variants (`ALPHA_BLEND`) alpha-blend and write no depth (forward shading's
    /// rule); otherwise every variant uses `targets` and `depth` as they are.
    variant_blend: bool,
    /// No fragment stage (a depth pre-pass).
    depth_only: bool,
    depth: wgpu::DepthStencilState,
    pipelines: HashMap<PipelineKey, wgpu::RenderPipeline>,
    generation: u64,
}

impl SurfacePass {
    /// A pass whose pipeline layout is the scene's groups 0 and 1, then `extra` (group 2).
    #[allow(
        clippy::too_many_arguments,
        reason = "each argument is one independent part of a surface pipeline (shader, targets, depth, layout)"
    )]
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        label: &str,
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
            label: label.to_string(),
            file,
            defines,
            mask,
            layout,
            targets,
            variant_blend: false,
            depth_only: false,
            depth,
            pipelines: HashMap::new(),
            generation: 0,
        }
    }

    /// Forward shading's pipelines (`forward.wgsl`, every variant) into the HDR target:
    /// opaque draws write depth, transparent ones alpha-blend without depth writes. With
    /// `depth_writes` false no draw writes depth (a transparent pass over a finished image).
    pub fn forward(
        ctx: &GpuContext,
        scene: &GpuScene,
        label: &str,
        depth_writes: bool,
    ) -> SurfacePass {
        let mut p = SurfacePass::new(
            ctx,
            scene,
            label,
            "forward.wgsl",
            Vec::new(),
            u32::MAX,
            None,
            vec![target(targets::HDR_FORMAT)],
            depth_state(depth_writes, targets::DEPTH_COMPARE),
        );
        p.variant_blend = true;
        p
    }

    /// A pass like [`forward`](Self::forward) (every variant, transparent variants blended)
    /// from another program `file` with fixed `defines` and `extra` as group 2: clustered
    /// forward's pass.
    pub fn forward_like(
        ctx: &GpuContext,
        scene: &GpuScene,
        label: &str,
        file: &'static str,
        defines: Vec<&'static str>,
        extra: &wgpu::BindGroupLayout,
    ) -> SurfacePass {
        let depth = depth_state(true, targets::DEPTH_COMPARE);
        let mut p = SurfacePass::new(
            ctx,
            scene,
            label,
            file,
            defines,
            u32::MAX,
            Some(extra),
            vec![target(targets::HDR_FORMAT)],
            depth,
        );
        p.variant_blend = true;
        p
    }

    /// A depth-only pass (no fragment stage) over the opaque draws with `file`'s `vs_main`
    /// at variant 0 (positions and normals only): a depth pre-pass. Alpha-tested draws keep
    /// `ALPHA_TEST` and run `fs_main` without a colour target, so their holes write no depth.
    pub fn depth_only(
        ctx: &GpuContext,
        scene: &GpuScene,
        label: &str,
        file: &'static str,
    ) -> SurfacePass {
        let mut p = SurfacePass::new(
            ctx,
            scene,
            label,
            file,
            Vec::new(),
            SurfaceVariant::ALPHA_TEST,
            None,
            Vec::new(),
            depth_state(true, targets::DEPTH_COMPARE),
        );
        p.depth_only = true;
        p
    }

    /// The key of `variant` in forward shading's pass.
    pub fn forward_key(variant: SurfaceVariant) -> ShaderKey {
        ShaderKey::new("forward.wgsl", &variant.defines())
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
            // A clone (a handle), so that `shaders.timed` can borrow the library below.
            let module = &shaders.module(&ctx.device, &shader)?.clone();
            let buffers: Vec<Option<wgpu::VertexBufferLayout<'_>>> =
                vertex_layouts(key.variant).into_iter().map(Some).collect();
            let mut targets = self.targets.clone();
            let mut depth = self.depth.clone();
            if self.variant_blend {
                let blended = key.variant.has(SurfaceVariant::ALPHA_BLEND);
                for t in targets.iter_mut().flatten() {
                    t.blend = blended.then_some(wgpu::BlendState::ALPHA_BLENDING);
                }
                if blended {
                    depth.depth_write_enabled = Some(false);
                }
            }
            let pipeline = shaders.timed(|| {
                ctx.device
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
                        depth_stencil: Some(depth),
                        multisample: wgpu::MultisampleState::default(),
                        // A depth-only pass runs the fragment stage (with no colour
                        // target) only to discard an alpha-tested draw's holes.
                        fragment: (!self.depth_only || key.variant.has(SurfaceVariant::ALPHA_TEST))
                            .then_some(wgpu::FragmentState {
                                module,
                                entry_point: Some("fs_main"),
                                compilation_options: Default::default(),
                                targets: &targets,
                            }),
                        multiview_mask: None,
                        cache: None,
                    })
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
    SurfaceVariant::all()
        .filter(|v| v.0 & !bits == 0)
        .map(|v| SurfacePass::shader_key_of(file, defines, v))
        .collect()
}

/// A frame's command encoder (`"{label} frame"`), with the profiler's frame begun.
pub fn begin_frame(
    ctx: &GpuContext,
    profiler: &mut GpuProfiler,
    label: &str,
) -> wgpu::CommandEncoder {
    let encoder = ctx
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some(&format!("{label} frame")),
        });
    profiler.begin_frame();
    encoder
}

/// One render pass, timed and counted as `name` by `profiler`: begins the pass with the
/// attachments, brackets `record`'s commands with the statistics query and ends it.
pub fn profiled_pass(
    encoder: &mut wgpu::CommandEncoder,
    profiler: &mut GpuProfiler,
    name: &'static str,
    label: &str,
    color_attachments: &[Option<wgpu::RenderPassColorAttachment<'_>>],
    depth_stencil_attachment: Option<wgpu::RenderPassDepthStencilAttachment<'_>>,
    record: impl FnOnce(&mut wgpu::RenderPass<'_>),
) {
    let slot = profiler.pass(name);
    let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments,
        depth_stencil_attachment,
        timestamp_writes: profiler.timestamp_writes(slot),
        occlusion_query_set: None,
        multiview_mask: None,
    });
    profiler.begin_stats(&mut pass, slot);
    record(&mut pass);
    profiler.end_stats(&mut pass, slot);
}

/// The targets of the deferred techniques' G-buffer pass ([`record_gbuffer`]).
pub struct GBufferTargets<'a> {
    /// The first colour target: `e + c_amb·m_d`, cleared to black.
    pub first: &'a wgpu::TextureView,
    pub albedo: &'a wgpu::TextureView,
    pub specular: &'a wgpu::TextureView,
    pub normal: &'a wgpu::TextureView,
    pub depth: &'a wgpu::TextureView,
}

/// Deferred shading's G-buffer pass (shared by deferred shading and tiled deferred), timed as
/// `gbuffer`: clears the targets (the first to black, the others to zero, depth to the far
/// plane) and draws `items` with `gbuffer`.
pub fn record_gbuffer(
    encoder: &mut wgpu::CommandEncoder,
    profiler: &mut GpuProfiler,
    label: &str,
    gbuffer: &SurfacePass,
    targets: GBufferTargets<'_>,
    scene: &GpuScene,
    items: &[DrawItem],
) {
    let black = Some(wgpu::Color::BLACK);
    let zero = Some(wgpu::Color::TRANSPARENT);
    profiled_pass(
        encoder,
        profiler,
        "gbuffer",
        label,
        &[
            color_attachment(targets.first, black),
            color_attachment(targets.albedo, zero),
            color_attachment(targets.specular, zero),
            color_attachment(targets.normal, zero),
        ],
        depth_clear(targets.depth),
        |pass| {
            pass.set_bind_group(0, scene.frame_bind_group(), &[]);
            gbuffer.draw(pass, scene, items);
        },
    );
}

/// One compute pass, timed as `name` by `profiler` (compute passes have no pipeline
/// statistics here: their `stats` read 0).
pub fn profiled_compute_pass(
    encoder: &mut wgpu::CommandEncoder,
    profiler: &mut GpuProfiler,
    name: &'static str,
    label: &str,
    record: impl FnOnce(&mut wgpu::ComputePass<'_>),
) {
    let slot = profiler.pass(name);
    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some(label),
        timestamp_writes: profiler.compute_timestamp_writes(slot),
    });
    record(&mut pass);
}

/// The last pass of every deferred technique: transparent draws, back to front, with forward
/// shading's pipelines (alpha blending, depth test without writes) into the finished HDR
/// image, when there are any.
pub struct TransparentPass {
    label: &'static str,
    pass: SurfacePass,
}

impl TransparentPass {
    pub fn new(ctx: &GpuContext, scene: &GpuScene, label: &'static str) -> TransparentPass {
        TransparentPass {
            label,
            pass: SurfacePass::forward(ctx, scene, label, false),
        }
    }

    /// Builds the pipelines of the frame's transparent draws.
    pub fn prepare(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        inputs: &FrameInputs<'_>,
    ) -> Result<(), ShaderError> {
        self.pass.prepare(ctx, shaders, inputs.frame.transparent())
    }

    /// Records the pass into `hdr`, depth-tested against `depth` (read only).
    pub fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        profiler: &mut GpuProfiler,
        inputs: &FrameInputs<'_>,
        hdr: &RenderTarget,
        depth: &RenderTarget,
    ) {
        let items = inputs.frame.transparent();
        if items.is_empty() {
            return;
        }
        profiled_pass(
            encoder,
            profiler,
            "transparent",
            &format!("{} pass", self.label),
            &[color_attachment(&hdr.view, None)],
            depth_read_only(&depth.view),
            |pass| {
                pass.set_bind_group(0, inputs.scene.frame_bind_group(), &[]);
                self.pass.draw(pass, inputs.scene, items);
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::renderer::deferred_shading::MATERIAL_BITS;

    #[test]
    fn keys_over_counts_subsets() {
        assert_eq!(keys_over("gbuffer.wgsl", MATERIAL_BITS, &[]).len(), 64);
        assert_eq!(
            keys_over("gbuffer.wgsl", SurfaceVariant::NORMAL_MAP, &[]).len(),
            2
        );
        // ALPHA_TEST with ALPHA_BLEND is not a variant.
        let both = SurfaceVariant::ALPHA_TEST | SurfaceVariant::ALPHA_BLEND;
        assert_eq!(keys_over("forward.wgsl", both, &[]).len(), 3);
    }
}
