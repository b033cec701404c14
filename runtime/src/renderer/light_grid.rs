//! What the tiled and clustered techniques share ([`super::tiled_deferred`],
//! [`super::clustered_forward`]): the light grid's uniform ([`GpuLightGrid`], WGSL
//! `shaders/light_grid.inc.wgsl`), the frame's global light list, the counters the GPU passes
//! fill ([`GridCounters`]) and read back, and the layout helpers of their compute passes.
//!
//! # Conventions
//!
//! - A *local* light is a point or spot light with a finite radius (`radius > 0` in
//!   [`GpuLight`]); only local lights are culled into tiles or clusters. Directional lights and
//!   lights without a finite radius (`radius == 0`: window 1, they reach everything) go in one
//!   **global list** that every pixel evaluates first.
//! - Point lights are tested as spheres. Spot lights are tested as their cone clipped to their
//!   radius (the intersection of the cone and the sphere, not the sphere: a 179° cone is
//!   wider than its sphere), with two necessary conditions against a view-space box: the cone
//!   is not outside one of the box's face planes, and it touches the box's bounding sphere.
//!   Every test is conservative, with a relative slack of 10⁻³ of the radius, so a light is
//!   never dropped from a pixel it reaches.
//! - The order of every list is the order of the frame's lights, whatever the GPU's
//!   scheduling: per tile a bit mask in workgroup memory (at most [`MAX_FRAME_LIGHTS`] lights
//!   per frame; lights past it are counted as overflow), so a frame's image is deterministic.

use glam::Mat4;

use crate::gpu::GpuContext;
use crate::renderer::gpu_scene::FrameData;
use crate::renderer::targets::ResolvePass;
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{FrameInputs, PassTiming, RenderError};
use crate::scene::{GpuLight, LightKind};
use crate::shaders::ShaderLibrary;

/// Lights a frame may have for the tile masks (`GRID_MAX_LIGHTS` in the WGSL include): one
/// bit each in the workgroup memory of a tile (1 KiB).
pub const MAX_FRAME_LIGHTS: u32 = 8192;

/// The debug views (`--debug-view`); the light grid draws [`DebugView::LightHeatmap`]
/// itself (lights per tile or cluster, black for none, blue → green → yellow → red up to
/// [`HEATMAP_FULL`] lights, magenta where a budget overflowed), [`super::debug`] the rest.
pub use super::debug::DebugView;

/// Lights at which the heat map reaches red.
pub const HEATMAP_FULL: u32 = 32;

/// `LightGrid` in `shaders/light_grid.inc.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuLightGrid {
    /// Clip → view space (the view's rotation after the inverse view-projection).
    pub view_from_clip: [f32; 16],
    /// Eye-relative world → view (the view's rotation).
    pub view: [f32; 16],
    /// Output width, height, 1/width, 1/height.
    pub size: [f32; 4],
    /// Tile size in pixels, tiles across, tiles down, depth slices.
    pub tiles: [u32; 4],
    /// Near distance of the first slice, far distance of the last, ln(far/near), unused.
    pub slicing: [f32; 4],
    /// The frame's light count, the per-cluster budget, the debug view, the global count.
    pub params: [u32; 4],
}
const _: () = assert!(size_of::<GpuLightGrid>() == 192);

/// `GridCounters` in `shaders/light_grid.inc.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuGridCounters {
    pub assigned: u32,
    pub max_assigned: u32,
    pub overflow: u32,
    pub evaluations: u32,
    pub fragments: u32,
    pub occupied: u32,
    pub pad: [u32; 2],
}
const _: () = assert!(size_of::<GpuGridCounters>() == 32);

/// One frame's light-grid counters, as read back from the GPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GridCounters {
    /// What a cell is: `"tile"` or `"cluster"`.
    pub cell: &'static str,
    /// Cells of the grid.
    pub cells: u32,
    /// Σ lights kept per cell (after the budget).
    pub assigned: u32,
    /// Most lights that reached one cell (before the budget).
    pub max_assigned: u32,
    /// Lights dropped because a cell's budget (or the frame's [`MAX_FRAME_LIGHTS`]) was full.
    /// Any overflow changes the picture.
    pub overflow: u32,
    /// Cells with at least one light.
    pub occupied: u32,
    /// Σ lights evaluated per shaded fragment (global lights included).
    pub evaluations: u32,
    /// Fragments shaded (0: not counted, as with clustered forward's depth pre-pass).
    pub fragments: u32,
    /// Lights in the global list.
    pub global: u32,
    /// The per-cell budget.
    pub budget: u32,
}

impl GridCounters {
    /// Mean lights per cell.
    pub fn mean_assigned(&self) -> f64 {
        self.assigned as f64 / self.cells.max(1) as f64
    }

    /// Mean lights evaluated per shaded fragment.
    pub fn evaluations_per_fragment(&self) -> f64 {
        self.evaluations as f64 / self.fragments.max(1) as f64
    }

    /// One line for reports.
    pub fn line(&self) -> String {
        let evaluations = if self.fragments == 0 {
            "light evaluations not counted".to_string()
        } else {
            format!(
                "{:.2} light evaluations per fragment ({} fragments)",
                self.evaluations_per_fragment(),
                self.fragments
            )
        };
        format!(
            "{cells} {cell}s, lights per {cell} mean {:.2} max {} ({} occupied, budget {}), \
             overflow {}, {} global, {evaluations}",
            self.mean_assigned(),
            self.max_assigned,
            self.occupied,
            self.budget,
            self.overflow,
            self.global,
            cells = self.cells,
            cell = self.cell,
        )
    }
}

/// True when `l` goes in the global list: directional, or without a finite radius.
pub fn is_global(l: &GpuLight) -> bool {
    l.kind == LightKind::Directional as u32 || l.radius <= 0.0 || !l.radius.is_finite()
}

/// The frame's global list: indices of the lights every pixel evaluates.
pub fn global_list(lights: &[GpuLight]) -> Vec<u32> {
    lights
        .iter()
        .enumerate()
        .filter(|(_, l)| is_global(l))
        .map(|(i, _)| i as u32)
        .collect()
}

/// The view-space bounding sphere of every light of the frame (xyz centre, w radius; w = 0 for
/// a global light), what the grid's passes test first: a spot light's is the sphere around
/// its cone clipped to the radius ([`crate::cull::Cone::bounding_sphere`]), often much
/// smaller than its radius.
pub fn light_bounds(lights: &[GpuLight], rotation: glam::DMat3) -> Vec<[f32; 4]> {
    lights
        .iter()
        .map(|l| {
            if is_global(l) {
                return [0.0; 4];
            }
            let p = glam::Vec3::from(l.position).as_dvec3();
            let (c, r) = if l.kind == LightKind::Spot as u32 {
                crate::cull::Cone {
                    apex: p,
                    axis: glam::Vec3::from(l.direction).as_dvec3().normalize_or_zero(),
                    cos_half: l.spot[0] as f64,
                    radius: l.radius as f64,
                }
                .bounding_sphere()
            } else {
                (p, l.radius as f64)
            };
            let v = (rotation * c).as_vec3();
            [v.x, v.y, v.z, r as f32]
        })
        .collect()
}

/// The screen bins of tiled deferred's light pass and of clustered forward's assignment
/// (`bins` in `shaders/tiled_deferred.wgsl` and `shaders/cluster_assign.wgsl`): for each of the
/// `tiles` (row by row) the local lights whose bounding sphere (`bounds`, as [`light_bounds`])
/// can cover it by [`sphere_tiles`], in the frame's order. Laid out as `tiles + 1` offsets
/// (tile t's lights are entries `offsets[t] .. offsets[t + 1]`), then the entries (light
/// indices). A coarse, conservative screen-space binning on the CPU: the tiled pass still
/// culls each binned light against its tile's frustum and depth range (the assignment against
/// its clusters); a tile only no longer loops over the lights that cannot reach it.
pub fn tile_bins(
    bounds: &[[f32; 4]],
    clip_from_view: glam::DMat4,
    size: (u32, u32),
    tile: u32,
    tiles: (u32, u32),
) -> Vec<u32> {
    let (tx, ty) = (tiles.0.max(1) as usize, tiles.1.max(1) as usize);
    let rects: Vec<(u32, [u32; 4])> = bounds
        .iter()
        .enumerate()
        .filter(|(_, b)| b[3] > 0.0)
        .filter_map(|(i, b)| {
            Some((
                i as u32,
                sphere_tiles(*b, clip_from_view, size, tile, tiles)?,
            ))
        })
        .collect();
    let mut counts = vec![0u32; tx * ty + 1];
    for (_, [x0, y0, x1, y1]) in &rects {
        for y in *y0 as usize..=*y1 as usize {
            for x in *x0 as usize..=*x1 as usize {
                counts[y * tx + x + 1] += 1;
            }
        }
    }
    for t in 1..counts.len() {
        counts[t] += counts[t - 1];
    }
    let total = counts[tx * ty] as usize;
    let mut out = counts.clone();
    out.resize(counts.len() + total, 0);
    let mut next = counts;
    let base = tx * ty + 1;
    for (i, [x0, y0, x1, y1]) in &rects {
        for y in *y0 as usize..=*y1 as usize {
            for x in *x0 as usize..=*x1 as usize {
                let t = y * tx + x;
                out[base + next[t] as usize] = *i;
                next[t] += 1;
            }
        }
    }
    out
}

/// The tiles `[x0, y0, x1, y1]` (inclusive) that the view-space sphere `b` (xyz centre, w
/// radius, as [`light_bounds`]) can cover on a `size` output cut into `tiles` of `tile`
/// pixels, or `None` when it covers none. Conservative: the corners of the sphere's view-space
/// box (radius grown by the grid's slack) are projected by `clip_from_view`, the rectangle is
/// grown by a pixel; a box reaching behind the eye covers every tile, one wholly behind it
/// none.
pub fn sphere_tiles(
    b: [f32; 4],
    clip_from_view: glam::DMat4,
    size: (u32, u32),
    tile: u32,
    tiles: (u32, u32),
) -> Option<[u32; 4]> {
    let (tx, ty) = (tiles.0.max(1), tiles.1.max(1));
    let all = Some([0, 0, tx - 1, ty - 1]);
    let c = glam::Vec3::new(b[0], b[1], b[2]).as_dvec3();
    let r = b[3] as f64 * (1.0 + 2e-3) + 1e-6 * c.length();
    if !(c.is_finite() && r.is_finite()) {
        return all;
    }
    let (w, h) = (size.0.max(1) as f64, size.1.max(1) as f64);
    let (mut lo, mut hi) = (
        glam::DVec2::splat(f64::INFINITY),
        glam::DVec2::splat(-f64::INFINITY),
    );
    let mut behind = 0;
    for k in 0..8 {
        let corner = c + glam::DVec3::new(
            if k & 1 == 0 { -r } else { r },
            if k & 2 == 0 { -r } else { r },
            if k & 4 == 0 { -r } else { r },
        );
        let p = clip_from_view * corner.extend(1.0);
        if !p.is_finite() {
            return all;
        }
        if p.w <= 1e-9 * (1.0 + p.w.abs()) {
            // At or behind the eye: w is affine, so a box with every corner there has no
            // visible point; one with some corners in front reaches every tile.
            behind += 1;
            continue;
        }
        let ndc = glam::DVec2::new(p.x / p.w, p.y / p.w);
        let px = glam::DVec2::new((ndc.x + 1.0) * 0.5 * w, (1.0 - ndc.y) * 0.5 * h);
        lo = lo.min(px);
        hi = hi.max(px);
    }
    match behind {
        0 => {}
        8 => return None,
        _ => return all,
    }
    let (lo, hi) = (lo - 1.0, hi + 1.0);
    if hi.x < 0.0 || hi.y < 0.0 || lo.x > w || lo.y > h {
        return None;
    }
    let t = tile.max(1) as f64;
    let cell = |v: f64, n: u32| ((v / t).floor().max(0.0) as u64).min(n as u64 - 1) as u32;
    Some([
        cell(lo.x, tx),
        cell(lo.y, ty),
        cell(hi.x, tx),
        cell(hi.y, ty),
    ])
}

/// Clip space from view space: the frame's eye-relative view-projection after the inverse of
/// the view's rotation.
pub fn clip_from_view(frame: &FrameData) -> glam::DMat4 {
    frame.view_proj.as_dmat4() * glam::DMat4::from_mat3(frame.view.rotation.inverse())
}

/// The view distances `(near, far)` the depth slices span: from the near plane to the farthest
/// visible box (at least twice the near plane).
pub fn slice_range(frame: &FrameData) -> (f32, f32) {
    let near = if frame.view.near.is_finite() && frame.view.near > 0.0 {
        frame.view.near
    } else {
        0.01
    };
    let far = frame.depth_range[1] * 1.01;
    let far = if far.is_finite() { far } else { near * 2.0 };
    let far = match frame.view.far {
        Some(f) if f.is_finite() && f > near => far.min(f),
        _ => far,
    };
    (near, far.max(near * 2.0))
}

/// The grid uniform of a frame with `tiles` (tile size, across, down, slices), the cluster
/// `budget`, the debug view and the global light count.
pub fn grid_uniform(
    frame: &FrameData,
    tiles: [u32; 4],
    budget: u32,
    debug: DebugView,
    global: u32,
) -> GpuLightGrid {
    let rotation = glam::DMat4::from_mat3(frame.view.rotation);
    let inv = rotation * frame.view_proj.as_dmat4().inverse();
    let inv = if inv.is_finite() {
        inv.as_mat4()
    } else {
        Mat4::IDENTITY
    };
    let (w, h) = (frame.width.max(1) as f32, frame.height.max(1) as f32);
    let (near, far) = slice_range(frame);
    GpuLightGrid {
        view_from_clip: inv.to_cols_array(),
        view: rotation.as_mat4().to_cols_array(),
        size: [w, h, 1.0 / w, 1.0 / h],
        tiles,
        slicing: [near, far, (far / near).ln(), 0.0],
        params: [frame.lights.len() as u32, budget, debug.code(), global],
    }
}

/// Layout entries of the grid's passes (group 2), visible to `visibility`.
pub mod entry {
    use crate::renderer::passes::entry::{buffer, texture_in};

    pub fn uniform(binding: u32, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
        buffer(binding, visibility, wgpu::BufferBindingType::Uniform)
    }

    pub fn storage(
        binding: u32,
        visibility: wgpu::ShaderStages,
        read_only: bool,
    ) -> wgpu::BindGroupLayoutEntry {
        buffer(
            binding,
            visibility,
            wgpu::BufferBindingType::Storage { read_only },
        )
    }

    pub fn texture(
        binding: u32,
        sample_type: wgpu::TextureSampleType,
    ) -> wgpu::BindGroupLayoutEntry {
        texture_in(binding, wgpu::ShaderStages::COMPUTE, sample_type)
    }

    pub fn storage_texture(
        binding: u32,
        format: wgpu::TextureFormat,
    ) -> wgpu::BindGroupLayoutEntry {
        wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::StorageTexture {
                access: wgpu::StorageTextureAccess::WriteOnly,
                format,
                view_dimension: wgpu::TextureViewDimension::D2,
            },
            count: None,
        }
    }
}

/// A storage buffer that grows by doubling (at least 256 bytes).
pub struct GrowBuffer {
    pub buffer: wgpu::Buffer,
    label: String,
    usage: wgpu::BufferUsages,
}

impl GrowBuffer {
    pub fn new(device: &wgpu::Device, label: &str, usage: wgpu::BufferUsages) -> GrowBuffer {
        GrowBuffer {
            buffer: Self::create(device, label, usage, 256),
            label: label.to_string(),
            usage,
        }
    }

    fn create(
        device: &wgpu::Device,
        label: &str,
        usage: wgpu::BufferUsages,
        size: u64,
    ) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: usage | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// Makes room for `bytes` (contents lost when it grows). True when the buffer was replaced.
    pub fn reserve(&mut self, ctx: &GpuContext, bytes: u64) -> bool {
        let need = bytes.max(16).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT);
        if need <= self.buffer.size() {
            return false;
        }
        let size = need
            .next_power_of_two()
            .min(ctx.caps.limits.max_storage_buffer_binding_size)
            .max(need);
        self.buffer = Self::create(&ctx.device, &self.label, self.usage, size);
        true
    }

    /// Writes `data` from offset 0, growing first when needed.
    pub fn write(&mut self, ctx: &GpuContext, data: &[u32]) {
        self.reserve(ctx, data.len() as u64 * 4);
        if !data.is_empty() {
            ctx.queue
                .write_buffer(&self.buffer, 0, bytemuck::cast_slice(data));
        }
    }
}

/// The per-frame state of a light grid: its uniform, the global list and the counters with
/// their read-back.
pub struct GridFrame {
    pub uniform: wgpu::Buffer,
    pub global: GrowBuffer,
    /// [`light_bounds`] of the frame's lights.
    pub bounds: GrowBuffer,
    /// The frame's [`light_bounds`] as written to `bounds`.
    pub frame_bounds: Vec<[f32; 4]>,
    pub counters: wgpu::Buffer,
    readback: wgpu::Buffer,
    /// The last frame's counters read back (headless frames wait for them).
    last: Option<GridCounters>,
    /// What the current frame's counters are of: (cell name, cells, global, budget).
    pending: (&'static str, u32, u32, u32),
}

impl GridFrame {
    pub fn new(device: &wgpu::Device, label: &str) -> GridFrame {
        let counters_size = size_of::<GpuGridCounters>() as u64;
        GridFrame {
            uniform: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("{label} light grid uniform")),
                size: size_of::<GpuLightGrid>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            global: GrowBuffer::new(
                device,
                &format!("{label} global lights"),
                wgpu::BufferUsages::STORAGE,
            ),
            bounds: GrowBuffer::new(
                device,
                &format!("{label} light bounds"),
                wgpu::BufferUsages::STORAGE,
            ),
            frame_bounds: Vec::new(),
            counters: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("{label} light grid counters")),
                size: counters_size,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            readback: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("{label} light grid counters readback")),
                size: counters_size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            last: None,
            pending: ("cell", 0, 0, 0),
        }
    }

    /// Writes the frame's uniform and global list; `cell` names the grid's cells, `cells`
    /// counts them. Returns the global list's length.
    pub fn write(
        &mut self,
        ctx: &GpuContext,
        frame: &FrameData,
        cell: &'static str,
        tiles: [u32; 4],
        budget: u32,
        debug: DebugView,
    ) -> u32 {
        let global = global_list(&frame.lights);
        self.global.write(ctx, &global);
        self.frame_bounds = light_bounds(&frame.lights, frame.view.rotation);
        self.bounds
            .write(ctx, bytemuck::cast_slice(&self.frame_bounds));
        let n = global.len() as u32;
        let u = grid_uniform(frame, tiles, budget, debug, n);
        ctx.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&u));
        self.pending = (cell, tiles[1] * tiles[2] * tiles[3].max(1), n, budget);
        n
    }

    /// Clears the counters (first command of the frame).
    pub fn clear(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.clear_buffer(&self.counters, 0, None);
    }

    /// Copies the counters to the read-back buffer (last command before the submission).
    pub fn copy_out(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.copy_buffer_to_buffer(&self.counters, 0, &self.readback, 0, None);
    }

    /// Ends a grid technique's frame: copies the counters out, resolves `hdr` into the output
    /// and submits ([`ResolvePass::finish_frame`]), then reads the counters back.
    #[allow(
        clippy::too_many_arguments,
        reason = "the resolve's arguments (ResolvePass::finish_frame) and the resolve itself"
    )]
    pub fn finish_frame(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        mut encoder: wgpu::CommandEncoder,
        profiler: &mut GpuProfiler,
        resolve: &mut ResolvePass,
        hdr: &wgpu::TextureView,
        inputs: &FrameInputs<'_>,
    ) -> Result<Vec<PassTiming>, RenderError> {
        self.copy_out(&mut encoder);
        let timings = resolve.finish_frame(ctx, shaders, encoder, profiler, hdr, inputs)?;
        self.read(ctx, inputs.wait_for_timings);
        Ok(timings)
    }

    /// After the submission: when `wait`, maps the read-back and keeps the frame's counters
    /// (the window does not wait and keeps none).
    pub fn read(&mut self, ctx: &GpuContext, wait: bool) {
        if !wait {
            return;
        }
        let slice = self.readback.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        let _ = ctx.device.poll(wgpu::PollType::wait_indefinitely());
        let c: GpuGridCounters = match self.readback.get_mapped_range(..) {
            Ok(view) => bytemuck::pod_read_unaligned(&view[..size_of::<GpuGridCounters>()]),
            Err(_) => {
                self.readback.unmap();
                return;
            }
        };
        self.readback.unmap();
        let (cell, cells, global, budget) = self.pending;
        self.last = Some(GridCounters {
            cell,
            cells,
            assigned: c.assigned,
            max_assigned: c.max_assigned,
            overflow: c.overflow,
            occupied: c.occupied,
            evaluations: c.evaluations,
            fragments: c.fragments,
            global,
            budget,
        });
    }

    pub fn last(&self) -> Option<GridCounters> {
        self.last
    }
}

/// A compute pipeline of one program, rebuilt after a shader reload.
pub struct ComputeProgram {
    label: String,
    layout: wgpu::PipelineLayout,
    pipeline: Option<(crate::shaders::ShaderKey, wgpu::ComputePipeline)>,
    generation: u64,
}

impl ComputeProgram {
    /// A program whose group 2 is `group2` (groups 0 and 1 unused).
    pub fn new(ctx: &GpuContext, label: &str, group2: &wgpu::BindGroupLayout) -> ComputeProgram {
        let layout = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(&format!("{label} pipeline layout")),
                bind_group_layouts: &[None, None, Some(group2)],
                immediate_size: 0,
            });
        ComputeProgram {
            label: label.to_string(),
            layout,
            pipeline: None,
            generation: u64::MAX,
        }
    }

    /// The pipeline of `key` (built on first use, and again after a reload or a new key).
    pub fn get(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        key: &crate::shaders::ShaderKey,
        entry_point: &str,
    ) -> Result<&wgpu::ComputePipeline, crate::shaders::ShaderError> {
        let stale = self.generation != shaders.generation()
            || self.pipeline.as_ref().is_none_or(|(k, _)| k != key);
        if stale {
            let module = &shaders.module(&ctx.device, key)?.clone();
            let pipeline = shaders.timed(|| {
                ctx.device
                    .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                        label: Some(&format!("{} pipeline", self.label)),
                        layout: Some(&self.layout),
                        module,
                        entry_point: Some(entry_point),
                        compilation_options: Default::default(),
                        cache: None,
                    })
            });
            self.pipeline = Some((key.clone(), pipeline));
            self.generation = shaders.generation();
        }
        Ok(&self.pipeline.as_ref().expect("built above").1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn light(kind: LightKind, radius: f32) -> GpuLight {
        GpuLight {
            position: [0.0; 3],
            kind: kind as u32,
            direction: [0.0, 0.0, -1.0],
            radius,
            color: [1.0; 3],
            falloff_exponent: 0.0,
            attenuation: [1.0, 0.0, 0.0, 0.0],
            spot: [0.5, 0.6, 0.0, 0.0],
        }
    }

    #[test]
    fn directional_and_unbounded_lights_go_in_the_global_list() {
        let lights = [
            light(LightKind::Point, 2.0),
            light(LightKind::Directional, 0.0),
            light(LightKind::Point, 0.0),
            light(LightKind::Spot, 3.0),
            light(LightKind::Spot, 0.0),
        ];
        assert_eq!(global_list(&lights), vec![1, 2, 4]);
    }

    const SIZE: (u32, u32) = (320, 180);
    const TILES: (u32, u32) = (20, 12);

    fn camera() -> glam::DMat4 {
        glam::DMat4::perspective_rh(1.0, 320.0 / 180.0, 0.1, 100.0)
    }

    /// The tile of a view-space point, when it is in front of the eye and on the screen.
    fn tile_of(clip_from_view: glam::DMat4, p: glam::DVec3) -> Option<(u32, u32)> {
        let c = clip_from_view * p.extend(1.0);
        if c.w <= 0.0 {
            return None;
        }
        let x = (c.x / c.w + 1.0) * 0.5 * SIZE.0 as f64;
        let y = (1.0 - c.y / c.w) * 0.5 * SIZE.1 as f64;
        let inside = (0.0..SIZE.0 as f64).contains(&x) && (0.0..SIZE.1 as f64).contains(&y);
        inside.then(|| ((x / 16.0) as u32, (y / 16.0) as u32))
    }

    #[test]
    fn a_sphere_s_tiles_hold_every_point_of_it_on_the_screen() {
        let m = camera();
        // A deterministic spread of spheres: near and far, centred and off the screen's edges,
        // small and large, some through the eye plane.
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut checked = 0;
        for _ in 0..400 {
            let c = glam::DVec3::new(
                next() * 16.0 - 8.0,
                next() * 10.0 - 5.0,
                -next() * 20.0 + 1.0,
            );
            let r = 0.05 + next() * 3.0;
            let b = [c.x as f32, c.y as f32, c.z as f32, r as f32];
            let rect = sphere_tiles(b, m, SIZE, 16, TILES);
            for k in 0..200 {
                // Points on the sphere's surface and inside it.
                let (u, v, s) = (next() * 2.0 - 1.0, next() * std::f64::consts::TAU, next());
                let d = glam::DVec3::new(
                    (1.0 - u * u).sqrt() * v.cos(),
                    (1.0 - u * u).sqrt() * v.sin(),
                    u,
                );
                let p = c + d * r * if k % 2 == 0 { 1.0 } else { s };
                if let Some((x, y)) = tile_of(m, p) {
                    let [x0, y0, x1, y1] = rect.unwrap_or_else(|| {
                        panic!("{b:?} covers no tile, but {p} is on tile {x}, {y}")
                    });
                    assert!(
                        (x0..=x1).contains(&x) && (y0..=y1).contains(&y),
                        "{b:?}: {p} on tile {x}, {y} outside {:?}",
                        [x0, y0, x1, y1]
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 10_000, "{checked} points on the screen");
        // Behind the eye: no tile; around the eye: every tile; far to the side: none.
        assert_eq!(sphere_tiles([0.0, 0.0, 5.0, 1.0], m, SIZE, 16, TILES), None);
        assert_eq!(
            sphere_tiles([0.0, 0.0, 0.5, 1.0], m, SIZE, 16, TILES),
            Some([0, 0, 19, 11])
        );
        assert_eq!(
            sphere_tiles([100.0, 0.0, -5.0, 1.0], m, SIZE, 16, TILES),
            None
        );
        // A small sphere straight ahead covers a few tiles at the centre.
        let [x0, y0, x1, y1] = sphere_tiles([0.0, 0.0, -10.0, 0.1], m, SIZE, 16, TILES).unwrap();
        assert!(
            x0 >= 8 && x1 <= 11 && y0 >= 4 && y1 <= 7,
            "{:?}",
            [x0, y0, x1, y1]
        );
    }

    #[test]
    fn tile_bins_list_each_tile_s_lights_in_the_frame_s_order() {
        let m = camera();
        let bounds = [
            [0.0, 0.0, -10.0, 0.1],  // centre
            [0.0, 0.0, 0.0, 0.0],    // global: never binned
            [0.0, 0.0, 5.0, 1.0],    // behind the eye
            [0.0, 0.0, -10.0, 20.0], // everywhere
            [0.0, 0.0, -10.0, 0.2],  // centre again
        ];
        let bins = tile_bins(&bounds, m, SIZE, 16, TILES);
        let tiles = (TILES.0 * TILES.1) as usize;
        assert_eq!(bins[0], 0);
        let lights =
            |t: usize| &bins[tiles + 1 + bins[t] as usize..tiles + 1 + bins[t + 1] as usize];
        assert_eq!(bins.len(), tiles + 1 + bins[tiles] as usize);
        let centre = 5 * TILES.0 as usize + 10;
        assert_eq!(lights(centre), &[0, 3, 4]);
        assert_eq!(lights(0), &[3]);
        for t in 0..tiles {
            assert!(
                lights(t).windows(2).all(|w| w[0] < w[1]),
                "tile {t}: {:?}",
                lights(t)
            );
            assert!(lights(t).contains(&3), "tile {t}");
        }
    }

    #[test]
    fn counters_line_names_the_cells_and_the_overflow() {
        let c = GridCounters {
            cell: "cluster",
            cells: 10,
            assigned: 25,
            max_assigned: 7,
            overflow: 3,
            occupied: 5,
            evaluations: 300,
            fragments: 100,
            global: 1,
            budget: 6,
        };
        assert_eq!(c.mean_assigned(), 2.5);
        assert_eq!(c.evaluations_per_fragment(), 3.0);
        let l = c.line();
        assert!(l.contains("10 clusters") && l.contains("overflow 3"), "{l}");
    }
}
