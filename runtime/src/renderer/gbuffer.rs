//! What the G-buffer passes of the deferred techniques share: the per-frame uniform of their
//! own passes ([`GpuDeferredFrame`], WGSL `shaders/gbuffer.inc.wgsl`) and the count of
//! colour-attachment bytes that every G-buffer layout must keep within wgpu's default limit
//! ([`attachment_cost`]). The targets themselves live with the techniques (deferred shading's
//! full G-buffer) and the light pre-pass ([`super::light_prepass`]: the thin G-buffer of
//! deferred and inferred lighting).

use glam::Mat4;

use crate::gpu::GpuContext;
use crate::renderer::gpu_scene::FrameData;

/// Bytes per sample of a set of colour attachments as wgpu counts them against
/// `max_color_attachment_bytes_per_sample` (each attachment aligned to its component size,
/// `Rgba8*` costing 8).
pub fn attachment_cost(formats: &[wgpu::TextureFormat]) -> u32 {
    let mut total = 0u32;
    for f in formats {
        let align = f.target_component_alignment().unwrap_or(1).max(1);
        total = total.next_multiple_of(align) + f.target_pixel_byte_cost().unwrap_or(0);
    }
    total
}

/// `DeferredFrame` in `shaders/gbuffer.inc.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuDeferredFrame {
    /// Clip → eye-relative world (inverse of the frame's view-projection).
    pub inv_view_proj: [f32; 16],
    /// Width, height, 1/width, 1/height of the G-buffer and light buffers.
    pub gbuffer_size: [f32; 4],
    /// The same for the output.
    pub output_size: [f32; 4],
    /// Inferred lighting's filter: relative plane tolerance, cosine of the largest normal
    /// difference, absolute plane tolerance (metres), unused.
    pub filter: [f32; 4],
}
const _: () = assert!(size_of::<GpuDeferredFrame>() == 112);

impl GpuDeferredFrame {
    pub fn new(frame: &FrameData, gbuffer: (u32, u32), filter: [f32; 4]) -> GpuDeferredFrame {
        let inv = frame.view_proj.as_dmat4().inverse();
        let inv = if inv.is_finite() {
            inv.as_mat4()
        } else {
            Mat4::IDENTITY
        };
        let size = |w: u32, h: u32| {
            let (w, h) = (w.max(1) as f32, h.max(1) as f32);
            [w, h, 1.0 / w, 1.0 / h]
        };
        GpuDeferredFrame {
            inv_view_proj: inv.to_cols_array(),
            gbuffer_size: size(gbuffer.0, gbuffer.1),
            output_size: size(frame.width, frame.height),
            filter,
        }
    }
}

/// A uniform buffer holding one [`GpuDeferredFrame`].
pub struct DeferredUniform {
    pub buffer: wgpu::Buffer,
}

impl DeferredUniform {
    pub fn new(device: &wgpu::Device, label: &str) -> DeferredUniform {
        DeferredUniform {
            buffer: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("{label} deferred frame uniform")),
                size: size_of::<GpuDeferredFrame>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        }
    }

    pub fn write(&self, ctx: &GpuContext, value: &GpuDeferredFrame) {
        ctx.queue
            .write_buffer(&self.buffer, 0, bytemuck::bytes_of(value));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::renderer::deferred_shading::{ALBEDO_FORMAT, SPECULAR_FORMAT};
    use crate::renderer::light_prepass::{EXPONENT_FORMAT, ID_FORMAT};
    use crate::renderer::settings::{GBufferSettings, LightFormat, NormalEncoding};
    use crate::renderer::targets;

    #[test]
    fn default_layouts_fit_the_default_attachment_limit() {
        let limit = wgpu::Limits::default().max_color_attachment_bytes_per_sample;
        assert_eq!(limit, 32);
        for n in NormalEncoding::ALL {
            // Deferred shading's G-buffer pass: HDR, albedo, specular, normal.
            let full = [
                targets::HDR_FORMAT,
                ALBEDO_FORMAT,
                SPECULAR_FORMAT,
                n.format(),
            ];
            assert!(
                attachment_cost(&full) <= limit,
                "{n}: {}",
                attachment_cost(&full)
            );
            // Inferred lighting's G-buffer pass: normal, exponent, id.
            let thin = [n.format(), EXPONENT_FORMAT, ID_FORMAT];
            assert!(attachment_cost(&thin) <= limit);
        }
        for l in LightFormat::ALL {
            assert!(attachment_cost(&[l.format(), l.format()]) <= limit, "{l}");
        }
        let d = GBufferSettings::default();
        // The doc tables' counts: inferred lighting's and deferred lighting's G-buffer passes.
        let n = d.normal_encoding.format();
        assert_eq!(attachment_cost(&[n, EXPONENT_FORMAT, ID_FORMAT]), 16);
        assert_eq!(attachment_cost(&[n, EXPONENT_FORMAT]), 6);
        assert_eq!(
            attachment_cost(&[
                targets::HDR_FORMAT,
                ALBEDO_FORMAT,
                SPECULAR_FORMAT,
                d.normal_encoding.format()
            ]),
            28
        );
    }
}
