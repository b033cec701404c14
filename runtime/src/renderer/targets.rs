//! Render targets shared by the techniques, and the final pass that turns the HDR colour into
//! the output image.
//!
//! - HDR colour: `Rgba16Float`, 8 bytes per pixel, linear, cleared to black.
//! - Depth: `Depth32Float`, 4 bytes per pixel, reversed Z (cleared to 0, `GreaterEqual`).
//! - [`ResolvePass`]: one full-screen triangle reading the HDR colour with `textureLoad`,
//!   clamping to [0, 1] and writing the output; for a non-sRGB output format (the headless
//!   `Rgba8Unorm` image, a `Bgra8Unorm` swap chain) the shader encodes sRGB itself, for an
//!   `*Srgb` format the hardware does (SHADING.md: no tone mapping).

use std::collections::HashMap;

use crate::gpu::GpuContext;
use crate::renderer::timing::{GpuProfiler, PassSlot};
use crate::renderer::{FrameInputs, PassTiming, RenderError};
use crate::shaders::{ShaderError, ShaderKey, ShaderLibrary};

pub const HDR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The depth value of the far plane (reversed Z), which targets are cleared to.
pub const DEPTH_CLEAR: f32 = 0.0;
pub const DEPTH_COMPARE: wgpu::CompareFunction = wgpu::CompareFunction::GreaterEqual;

/// A texture used as a render target.
#[derive(Debug)]
pub struct RenderTarget {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    pub format: wgpu::TextureFormat,
    pub width: u32,
    pub height: u32,
}

impl RenderTarget {
    /// A 2D target of `width` × `height` (at least 1 × 1) that can also be sampled and copied.
    pub fn new(
        device: &wgpu::Device,
        label: &str,
        width: u32,
        height: u32,
        format: wgpu::TextureFormat,
    ) -> RenderTarget {
        Self::with_usage(
            device,
            label,
            width,
            height,
            format,
            wgpu::TextureUsages::empty(),
        )
    }

    /// [`new`](Self::new) with `extra` usages (a compute pass's storage texture).
    pub fn with_usage(
        device: &wgpu::Device,
        label: &str,
        width: u32,
        height: u32,
        format: wgpu::TextureFormat,
        extra: wgpu::TextureUsages,
    ) -> RenderTarget {
        let (width, height) = (width.max(1), height.max(1));
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC
                | extra,
            view_formats: &[],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        RenderTarget {
            texture,
            view,
            format,
            width,
            height,
        }
    }

    /// Bytes the target holds.
    pub fn bytes(&self) -> u64 {
        let bpp = self
            .format
            .block_copy_size(Some(wgpu::TextureAspect::All))
            .or_else(|| {
                self.format
                    .block_copy_size(Some(wgpu::TextureAspect::DepthOnly))
            })
            .unwrap_or(4) as u64;
        self.width as u64 * self.height as u64 * bpp
    }
}

/// HDR colour and depth, the pair every technique renders its final lit image into.
#[derive(Debug)]
pub struct HdrTargets {
    pub color: RenderTarget,
    pub depth: RenderTarget,
}

impl HdrTargets {
    pub fn new(device: &wgpu::Device, label: &str, width: u32, height: u32) -> HdrTargets {
        HdrTargets {
            color: RenderTarget::new(
                device,
                &format!("{label} hdr colour"),
                width,
                height,
                HDR_FORMAT,
            ),
            depth: RenderTarget::new(
                device,
                &format!("{label} depth"),
                width,
                height,
                DEPTH_FORMAT,
            ),
        }
    }

    pub fn bytes(&self) -> u64 {
        self.color.bytes() + self.depth.bytes()
    }
}

/// The final pass: HDR → clamped → (s)RGB output.
pub struct ResolvePass {
    layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    pipelines: HashMap<wgpu::TextureFormat, wgpu::RenderPipeline>,
    generation: u64,
}

impl ResolvePass {
    pub fn new(device: &wgpu::Device) -> ResolvePass {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("resolve bind group layout"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("resolve pipeline layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        ResolvePass {
            layout,
            pipeline_layout,
            pipelines: HashMap::new(),
            generation: 0,
        }
    }

    /// The shader key for an output format.
    pub fn shader_key(format: wgpu::TextureFormat) -> ShaderKey {
        if format.is_srgb() {
            ShaderKey::new("resolve.wgsl", &[])
        } else {
            ShaderKey::new("resolve.wgsl", &["ENCODE_SRGB"])
        }
    }

    fn pipeline(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        format: wgpu::TextureFormat,
    ) -> Result<&wgpu::RenderPipeline, ShaderError> {
        if self.generation != shaders.generation() {
            self.pipelines.clear();
            self.generation = shaders.generation();
        }
        if !self.pipelines.contains_key(&format) {
            // A clone (a handle), so that `shaders.timed` can borrow the library below.
            let module = &shaders
                .module(&ctx.device, &Self::shader_key(format))?
                .clone();
            let p = shaders.timed(|| {
                ctx.device
                    .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                        label: Some("resolve pipeline"),
                        layout: Some(&self.pipeline_layout),
                        vertex: wgpu::VertexState {
                            module,
                            entry_point: Some("vs_main"),
                            compilation_options: Default::default(),
                            buffers: &[],
                        },
                        primitive: wgpu::PrimitiveState::default(),
                        depth_stencil: None,
                        multisample: wgpu::MultisampleState::default(),
                        fragment: Some(wgpu::FragmentState {
                            module,
                            entry_point: Some("fs_main"),
                            compilation_options: Default::default(),
                            targets: &[Some(wgpu::ColorTargetState {
                                format,
                                blend: None,
                                write_mask: wgpu::ColorWrites::ALL,
                            })],
                        }),
                        multiview_mask: None,
                        cache: None,
                    })
            });
            self.pipelines.insert(format, p);
        }
        self.pipelines
            .get(&format)
            .ok_or_else(|| ShaderError::Missing {
                file: "resolve.wgsl".into(),
            })
    }
    /// The end of every technique's frame: the resolve pass from `hdr` into `inputs.output`,
    /// then the profiler's end of frame, the submission and the pass timings.
    pub fn finish_frame(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        mut encoder: wgpu::CommandEncoder,
        profiler: &mut GpuProfiler,
        hdr: &wgpu::TextureView,
        inputs: &FrameInputs<'_>,
    ) -> Result<Vec<PassTiming>, RenderError> {
        self.record(
            ctx,
            shaders,
            &mut encoder,
            profiler,
            hdr,
            inputs.output,
            inputs.output_format,
        )?;
        profiler.end_frame(&mut encoder);
        ctx.queue.submit([encoder.finish()]);
        profiler.after_submit();
        Ok(profiler.collect(ctx, inputs.wait_for_timings))
    }

    /// Records the pass from `hdr` into `output` (of `format`).
    #[allow(
        clippy::too_many_arguments,
        reason = "the resolve needs the GPU, the shaders, the encoder, its input, its output and the profiler; bundling them would only move the list"
    )]
    pub fn record(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        encoder: &mut wgpu::CommandEncoder,
        profiler: &mut GpuProfiler,
        hdr: &wgpu::TextureView,
        output: &wgpu::TextureView,
        format: wgpu::TextureFormat,
    ) -> Result<(), ShaderError> {
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("resolve bind group"),
            layout: &self.layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(hdr),
            }],
        });
        let slot: Option<PassSlot> = profiler.pass("resolve");
        let pipeline = self.pipeline(ctx, shaders, format)?;
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("resolve pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: output,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: profiler.timestamp_writes(slot),
            occlusion_query_set: None,
            multiview_mask: None,
        });
        profiler.begin_stats(&mut pass, slot);
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.draw(0..3, 0..1);
        profiler.end_stats(&mut pass, slot);
        Ok(())
    }
}
