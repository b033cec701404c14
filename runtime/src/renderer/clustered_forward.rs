//! Clustered forward shading (Olsson, Billeter and Assarsson 2012): forward shading whose
//! fragments read the lights of their cluster — a screen tile × an exponential depth slice —
//! from lists a compute pass builds on the GPU each frame, instead of per-object lists.
//!
//! # Passes
//!
//! Before the passes, the CPU bins the frame's local lights to the cluster tiles
//! ([`light_grid::tile_bins`], as tiled deferred does: each light's view-space bounding sphere
//! projected to a conservative rectangle of tiles), so that a tile's assignment looks only at
//! the lights whose rectangle holds it, not at every light of the frame.
//!
//! 1. **cluster assign** — one compute workgroup per screen tile
//!    (`shaders/cluster_assign.wgsl`, `cs_assign`): the lights of the tile's bin are culled
//!    against the tile's side planes and the slices' depth range, and each light that passes
//!    is marked in the bit mask (workgroup memory) of every group of 8 slices its depth
//!    interval reaches (a light touches a contiguous range of slices); then one thread per
//!    slice walks its group's mask, tests those lights against its cluster's view-space box
//!    (point lights as spheres, spot lights as their cone clipped to the radius;
//!    [`super::light_grid`]) and writes the cluster's count and list (16-bit indices, in the
//!    frame's light order) to storage buffers. The program is compiled without the cone test
//!    when the frame has no spot light ([`assign_key`]).
//! 2. **depth prepass** (with [`GridSettings::depth_prepass`], the default) — the opaque
//!    draws, depth only, so that the forward pass shades each visible pixel once.
//! 3. **clustered forward** — forward shading's geometry pass (opaque front to back
//!    ([`front_to_back`]), then transparent back to front) with
//!    `shaders/clustered_forward.wgsl`: each fragment finds its cluster from its pixel and
//!    view distance and sums the global list (directional lights and lights without a finite
//!    radius) and its cluster's list with `light_terms` of the shared lighting include.
//!    Transparent surfaces read the same clusters, so they get every light that reaches them.
//! 4. **light count** (with the depth pre-pass) — a compute pass over the depth buffer
//!    (`cs_count` in `shaders/cluster_assign.wgsl`, one workgroup per 16 × 16 pixels): for every
//!    pixel with an opaque surface, the lights of its cluster (found from the depth: the
//!    pixel's view distance) and the global ones, summed into the frame's counters. The
//!    forward pass counts nothing itself then, since its storage writes would turn the early
//!    depth test off. Without the pre-pass the forward pass counts every fragment it shades.
//!    Skipped, like the assignment, when no point or spot light reaches the view (the frame's
//!    evaluations are then not counted).
//! 5. **resolve** — HDR → clamped [0, 1] → 8-bit sRGB ([`super::targets::ResolvePass`]).
//!
//! # The grid and its defaults
//!
//! - Tiles of [`GridSettings::tile_size`] pixels, 16 by default: the size tiled deferred
//!   shading uses too, small enough that a tile of 1 024 small lights holds a few of them,
//!   large enough that the assignment's workgroups stay few (on lavapipe, 8-pixel tiles made
//!   the assignment about 4 times as slow, more than their shorter lists saved in the forward
//!   pass; docs/BENCHMARKS.md).
//! - [`GridSettings::slices`] exponential depth slices, 64 by default (as Olsson's), from
//!   the near plane to the farthest visible box ([`FrameData::depth_range`]): slice k starts
//!   at `near · (far / near)^(k / slices)`, so every cluster is about as deep as it is wide
//!   relative to its distance (for near 0.1 m and far 100 m, each slice is 1.11 times as deep
//!   as the one before). The fragments pay for the lights of their cluster: on the box field
//!   at 1 024 lights, 16 slices gave 9.5 light evaluations per fragment, 32 gave 7.5 and 64
//!   gave 5.0, and the forward pass's time fell with them; the assignment, which works per
//!   group of 8 slices, grew less than that saved.
//! - A budget of [`GridSettings::cluster_budget`] lights per cluster, 64 by default (two
//!   16-bit indices per word: 128 bytes a cluster; 1080p at the defaults: 522 240 clusters,
//!   64 MiB, within the 128 MiB storage binding every adapter offers). A 64-slice cluster is a
//!   quarter as deep as a 16-slice one, so 64 lights in it are as dense as 256 in those; the box
//!   field's fullest cluster holds 18 at 1 024 lights. A cluster reached by more lights keeps
//!   the first `budget` of them in the frame's order and the rest are counted as overflow in
//!   the frame's [`GridCounters`]: any overflow changes the picture, so the image tests fail
//!   on it. When the lists would not fit the adapter's largest storage binding, the tiles
//!   grow (a fallback the renderer reports).
//! - At most [`MAX_FRAME_LIGHTS`](super::light_grid::MAX_FRAME_LIGHTS) lights per frame reach
//!   the clusters (the masks); the rest are counted as overflow.
//! - The depth pre-pass is on by default. Without it the forward pass shades every fragment
//!   that passes the depth test when it is drawn, and the box field's overdraw (1.8 fragments
//!   per pixel) multiplies the cost of the light loop, which is most of the frame; the
//!   pre-pass costs one more depth-only draw of the opaque geometry (about 2 % of the frame on
//!   the box field) and the light count pass (about 3 %). The opaque draws go front to back
//!   either way, so that without the pre-pass the depth test rejects what it can.
//!
//! # Render targets
//!
//! | target | format | bytes per pixel |
//! |---|---|---|
//! | colour | `Rgba16Float` (linear HDR) | 8 |
//! | depth | `Depth32Float`, reversed Z | 4 |
//!
//! 12 bytes per pixel, as forward shading, plus the cluster buffers (clusters × (4 + budget ×
//! 2) bytes) and the tile bins.
//!
//! # Costs and limits
//!
//! The geometry is drawn twice (once without the pre-pass); each visible fragment pays for
//! the lights of its cluster (each fragment that passes the depth test, without the pre-pass).
//! The counters' light evaluations are the cluster's list and the global list per counted
//! fragment: with the pre-pass one fragment per pixel with an opaque surface, from the depth
//! buffer (transparent fragments are not counted); without it every fragment shaded, counted
//! with atomics on one word, a storage write that turns the early depth test off. The
//! assignment costs a plane test per light of each tile's bin plus, per slice, a box test per
//! light of its slice group, on the GPU, and a screen rectangle per local light on the CPU;
//! nothing per object. Matches forward shading up to the order of the sum. Measured
//! (lavapipe, 320 × 180, `tests/render_techniques.rs`): held to the exact techniques' bounds
//! against the float64 reference, and on 1 024 small lights within 1 step of forward shading
//! at every pixel. On the box field at 1 024 lights (640 × 360, docs/BENCHMARKS.md, which
//! lists what each change was worth) it is faster than deferred shading with light volumes
//! in the same run.

use crate::gpu::GpuContext;
use crate::renderer::gpu_scene::{DrawItem, FrameData, GpuScene};
use crate::renderer::light_grid::{self, ComputeProgram, GridCounters, GridFrame, GrowBuffer};
use crate::renderer::passes::{self, profiled_pass, SurfacePass};
use crate::renderer::plan::{self, FramePlan, SurfaceSpec};
use crate::renderer::settings::{GBufferSettings, GridSettings};
use crate::renderer::targets::{HdrTargets, ResolvePass};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{FrameInputs, PassTiming, RenderError, Renderer, Technique, TechniqueInfo};
use crate::shaders::{ShaderKey, ShaderLibrary, SurfaceVariant};

/// The row of [`Technique::info`].
pub const INFO: TechniqueInfo = TechniqueInfo {
    name: "clustered-forward",
    exact: true,
    build: |ctx, scene, width, height, settings| {
        Box::new(ClusteredForward::new(ctx, scene, width, height, settings))
    },
    shader_keys: ClusteredForward::shader_keys,
};

const LABEL: &str = "clustered forward";
const FILE: &str = "clustered_forward.wgsl";

/// The forward pass's fixed defines: fragments and light evaluations are counted unless the
/// depth pre-pass is on (the counters are storage writes, which turn the early depth test off,
/// and without it the pre-pass would save nothing).
pub fn pass_defines(depth_prepass: bool) -> Vec<&'static str> {
    if depth_prepass {
        Vec::new()
    } else {
        vec!["COUNT_FRAGMENTS"]
    }
}

/// The program of the forward pass (the frame plan's, [`super::plan`]).
pub fn pass_spec(depth_prepass: bool) -> SurfaceSpec {
    SurfaceSpec {
        file: FILE,
        defines: pass_defines(depth_prepass),
        mask: u32::MAX,
    }
}

/// The program of the depth pre-pass: forward shading's vertex stage at variant 0, and for
/// alpha-tested draws its fragment stage too (which discards the holes), at `ALPHA_TEST`.
pub fn prepass_spec() -> SurfaceSpec {
    SurfaceSpec {
        file: "forward.wgsl",
        defines: Vec::new(),
        mask: SurfaceVariant::ALPHA_TEST,
    }
}

/// Pixels per side of the light count's workgroups (`cs_count` in
/// `shaders/cluster_assign.wgsl`: 8 × 8 threads of 2 × 2 pixels).
pub const COUNT_GROUP: u32 = 16;

/// The assignment pass's program for the light kinds of the frame (the light-kind bits of
/// `kinds`, [`super::tiled_deferred::light_kinds`]): without spot lights the cone test is left out.
pub fn assign_key(kinds: SurfaceVariant) -> ShaderKey {
    let spots = SurfaceVariant(kinds.0 & SurfaceVariant::SPOT_LIGHTS);
    ShaderKey::new("cluster_assign.wgsl", &spots.defines())
}

/// The cluster grid of an output size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClusterGrid {
    pub tile_size: u32,
    pub tiles_x: u32,
    pub tiles_y: u32,
    pub slices: u32,
    pub budget: u32,
}

impl ClusterGrid {
    /// The grid of `settings` (clamped) for `width` × `height`, its tiles grown until the
    /// lists fit `max_binding` bytes. The second value says why the tile grew.
    pub fn new(
        settings: &GridSettings,
        width: u32,
        height: u32,
        max_binding: u64,
    ) -> (ClusterGrid, Option<String>) {
        let s = settings.clamped();
        let mut grid = ClusterGrid::with_tile(s.tile_size, s, width, height);
        let asked = grid.tile_size;
        while grid.list_bytes() > max_binding && grid.tile_size < 4096 {
            grid = ClusterGrid::with_tile(grid.tile_size * 2, s, width, height);
        }
        let why = (grid.tile_size != asked).then(|| {
            format!(
                "{LABEL}: {}-pixel tiles at {width}x{height} need {} of cluster lists, more \
                 than the adapter's largest storage binding: using {}-pixel tiles",
                asked,
                shadelab_format::size(ClusterGrid::with_tile(asked, s, width, height).list_bytes()),
                grid.tile_size
            )
        });
        (grid, why)
    }

    fn with_tile(tile: u32, s: GridSettings, width: u32, height: u32) -> ClusterGrid {
        ClusterGrid {
            tile_size: tile,
            tiles_x: width.max(1).div_ceil(tile),
            tiles_y: height.max(1).div_ceil(tile),
            slices: s.slices,
            budget: s.cluster_budget,
        }
    }

    pub fn clusters(&self) -> u32 {
        self.tiles_x * self.tiles_y * self.slices
    }

    /// Bytes of the per-cluster lists (two 16-bit indices per word).
    pub fn list_bytes(&self) -> u64 {
        self.clusters() as u64 * self.budget as u64 * 2
    }

    /// `tiles` of the grid uniform.
    pub fn uniform_tiles(&self) -> [u32; 4] {
        [self.tile_size, self.tiles_x, self.tiles_y, self.slices]
    }
}

pub struct ClusteredForward {
    settings: GBufferSettings,
    fallbacks: Vec<String>,
    grid_size: ClusterGrid,
    targets: HdrTargets,
    prepass: SurfacePass,
    pass: SurfacePass,
    assign_layout: wgpu::BindGroupLayout,
    shade_layout: wgpu::BindGroupLayout,
    count_layout: wgpu::BindGroupLayout,
    program: ComputeProgram,
    count_program: ComputeProgram,
    counts: GrowBuffer,
    lists: GrowBuffer,
    /// The frame's [`light_grid::tile_bins`] at the cluster tiles.
    bins: GrowBuffer,
    grid: GridFrame,
    resolve: ResolvePass,
    profiler: GpuProfiler,
    plan: Option<FramePlan>,
}

impl ClusteredForward {
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        width: u32,
        height: u32,
        settings: &GBufferSettings,
    ) -> ClusteredForward {
        let (settings, fallbacks) = settings.resolved(&ctx.caps);
        let mut fallbacks: Vec<String> =
            fallbacks.iter().map(|w| format!("{LABEL}: {w}")).collect();
        let (grid_size, why) = ClusterGrid::new(
            &settings.grid,
            width,
            height,
            ctx.caps.limits.max_storage_buffer_binding_size,
        );
        fallbacks.extend(why);
        use light_grid::entry;
        let c = wgpu::ShaderStages::COMPUTE;
        let assign_layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("clustered forward assign bind group layout"),
                entries: &[
                    entry::uniform(1, c),
                    entry::storage(2, c, true),
                    entry::storage(3, c, false),
                    entry::storage(4, c, false),
                    entry::storage(5, c, false),
                    entry::storage(6, c, true),
                    entry::storage(7, c, true),
                ],
            });
        let f = wgpu::ShaderStages::FRAGMENT;
        let shade_layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("clustered forward bind group layout"),
                entries: &[
                    entry::uniform(1, f),
                    entry::storage(2, f, true),
                    entry::storage(3, f, true),
                    entry::storage(4, f, true),
                    entry::storage(5, f, false),
                ],
            });
        let count_layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("clustered forward light count bind group layout"),
                entries: &[
                    entry::uniform(1, c),
                    entry::storage(3, c, false),
                    entry::storage(5, c, false),
                    entry::texture(8, wgpu::TextureSampleType::Depth),
                ],
            });
        let storage = wgpu::BufferUsages::STORAGE;
        ClusteredForward {
            settings,
            fallbacks,
            grid_size,
            targets: HdrTargets::new(&ctx.device, "clustered forward", width, height),
            prepass: SurfacePass::depth_only(
                ctx,
                scene,
                "clustered forward depth prepass",
                prepass_spec().file,
            ),
            pass: SurfacePass::forward_like(
                ctx,
                scene,
                LABEL,
                FILE,
                pass_spec(settings.grid.depth_prepass).defines,
                &shade_layout,
            ),
            program: ComputeProgram::new(ctx, "clustered forward assign", &assign_layout),
            count_program: ComputeProgram::new(ctx, "clustered forward light count", &count_layout),
            assign_layout,
            shade_layout,
            count_layout,
            counts: GrowBuffer::new(&ctx.device, "clustered forward cluster counts", storage),
            lists: GrowBuffer::new(&ctx.device, "clustered forward cluster lists", storage),
            bins: GrowBuffer::new(&ctx.device, "clustered forward light bins", storage),
            grid: GridFrame::new(&ctx.device, LABEL),
            resolve: ResolvePass::new(&ctx.device),
            profiler: GpuProfiler::new(ctx, LABEL),
            plan: None,
        }
    }

    /// Every variant of `clustered_forward.wgsl`, the assignment and the depth pre-pass.
    pub fn shader_keys() -> Vec<ShaderKey> {
        let mut keys = Vec::new();
        for prepass in [false, true] {
            keys.extend(
                SurfaceVariant::all()
                    .map(|v| SurfacePass::shader_key_of(FILE, &pass_defines(prepass), v)),
            );
        }
        keys.push(assign_key(SurfaceVariant(0)));
        keys.push(assign_key(SurfaceVariant(SurfaceVariant::SPOT_LIGHTS)));
        keys.push(SurfacePass::forward_key(SurfaceVariant(0)));
        keys.push(SurfacePass::forward_key(SurfaceVariant(
            SurfaceVariant::ALPHA_TEST,
        )));
        keys
    }

    /// The grid of the current size.
    pub fn grid(&self) -> ClusterGrid {
        self.grid_size
    }

    fn bind_groups(
        &self,
        ctx: &GpuContext,
        scene: &GpuScene,
    ) -> (wgpu::BindGroup, wgpu::BindGroup) {
        let assign = passes::bind_group_at(
            &ctx.device,
            "clustered forward assign bind group",
            &self.assign_layout,
            1,
            &[
                self.grid.uniform.as_entire_binding(),
                scene.lights_buffer().as_entire_binding(),
                self.counts.buffer.as_entire_binding(),
                self.lists.buffer.as_entire_binding(),
                self.grid.counters.as_entire_binding(),
                self.grid.bounds.buffer.as_entire_binding(),
                self.bins.buffer.as_entire_binding(),
            ],
        );
        let shade = passes::bind_group_at(
            &ctx.device,
            "clustered forward bind group",
            &self.shade_layout,
            1,
            &[
                self.grid.uniform.as_entire_binding(),
                self.counts.buffer.as_entire_binding(),
                self.lists.buffer.as_entire_binding(),
                self.grid.global.buffer.as_entire_binding(),
                self.grid.counters.as_entire_binding(),
            ],
        );
        (assign, shade)
    }

    fn write_grid(&mut self, ctx: &GpuContext, frame: &FrameData) {
        let g = self.grid_size;
        self.counts.reserve(ctx, g.clusters() as u64 * 4);
        self.lists.reserve(ctx, g.list_bytes());
        self.grid.write(
            ctx,
            frame,
            "cluster",
            g.uniform_tiles(),
            g.budget,
            self.settings.grid.debug_view,
        );
        let bins = light_grid::tile_bins(
            &self.grid.frame_bounds,
            light_grid::clip_from_view(frame),
            (frame.width.max(1), frame.height.max(1)),
            g.tile_size,
            (g.tiles_x, g.tiles_y),
        );
        self.bins.write(ctx, &bins);
    }
}

impl Renderer for ClusteredForward {
    fn technique(&self) -> Technique {
        Technique::ClusteredForward
    }

    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        if (self.targets.color.width, self.targets.color.height) != (width.max(1), height.max(1)) {
            self.targets = HdrTargets::new(&ctx.device, "clustered forward", width, height);
            let (g, why) = ClusterGrid::new(
                &self.settings.grid,
                width,
                height,
                ctx.caps.limits.max_storage_buffer_binding_size,
            );
            self.grid_size = g;
            self.fallbacks.retain(|f| !f.contains("storage binding"));
            self.fallbacks.extend(why);
        }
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
        let plan = plan::plan(
            Technique::ClusteredForward,
            &self.settings,
            frame,
            inputs.output_format,
        );
        // The assignment program the plan chose (the one `player info` lists).
        let assign = plan.compute_shader("cluster assign").cloned();
        let count = plan.compute_shader("light count").cloned();
        self.plan = Some(plan);
        let prepass = self.settings.grid.depth_prepass;
        if prepass {
            self.prepass.prepare(ctx, shaders, frame.opaque())?;
        }
        self.pass.prepare(ctx, shaders, &frame.items)?;
        let items = front_to_back(frame);
        let opaque = &items[..frame.opaque().len()];
        let pipeline = match &assign {
            Some(key) => Some(self.program.get(ctx, shaders, key, "cs_assign")?.clone()),
            None => None,
        };
        let count = match &count {
            Some(key) => Some(
                self.count_program
                    .get(ctx, shaders, key, "cs_count")?
                    .clone(),
            ),
            None => None,
        };
        self.write_grid(ctx, frame);
        let (assign_group, shade_group) = self.bind_groups(ctx, scene);
        let g = self.grid_size;
        let mut encoder = passes::begin_frame(ctx, &mut self.profiler, LABEL);
        self.grid.clear(&mut encoder);
        let t = &self.targets;
        if let Some(pipeline) = &pipeline {
            passes::profiled_compute_pass(
                &mut encoder,
                &mut self.profiler,
                "cluster assign",
                "clustered forward assign pass",
                |pass| {
                    pass.set_pipeline(pipeline);
                    pass.set_bind_group(2, &assign_group, &[]);
                    pass.dispatch_workgroups(g.tiles_x, g.tiles_y, 1);
                },
            );
        } else {
            // No point or spot light in view: every cluster is empty.
            encoder.clear_buffer(&self.counts.buffer, 0, None);
        }
        if prepass {
            profiled_pass(
                &mut encoder,
                &mut self.profiler,
                "depth prepass",
                "clustered forward depth prepass",
                &[],
                passes::depth_clear(&t.depth.view),
                |pass| {
                    pass.set_bind_group(0, scene.frame_bind_group(), &[]);
                    self.prepass.draw(pass, scene, opaque);
                },
            );
        }
        let depth = if prepass {
            passes::depth_load(&t.depth.view)
        } else {
            passes::depth_clear(&t.depth.view)
        };
        profiled_pass(
            &mut encoder,
            &mut self.profiler,
            "clustered forward",
            "clustered forward pass",
            &[passes::color_attachment(
                &t.color.view,
                Some(wgpu::Color::BLACK),
            )],
            depth,
            |pass| {
                pass.set_bind_group(0, scene.frame_bind_group(), &[]);
                pass.set_bind_group(2, &shade_group, &[]);
                self.pass.draw(pass, scene, &items);
            },
        );
        if let Some(count) = &count {
            let group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("clustered forward light count bind group"),
                layout: &self.count_layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: self.grid.uniform.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: self.counts.buffer.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 5,
                        resource: self.grid.counters.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 8,
                        resource: wgpu::BindingResource::TextureView(&t.depth.view),
                    },
                ],
            });
            passes::profiled_compute_pass(
                &mut encoder,
                &mut self.profiler,
                "light count",
                "clustered forward light count pass",
                |pass| {
                    pass.set_pipeline(count);
                    pass.set_bind_group(2, &group, &[]);
                    pass.dispatch_workgroups(
                        t.depth.width.div_ceil(COUNT_GROUP),
                        t.depth.height.div_ceil(COUNT_GROUP),
                        1,
                    );
                },
            );
        }
        self.grid.finish_frame(
            ctx,
            shaders,
            encoder,
            &mut self.profiler,
            &mut self.resolve,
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

    fn settings_used(&self) -> Option<&GBufferSettings> {
        Some(&self.settings)
    }

    fn fallbacks(&self) -> &[String] {
        &self.fallbacks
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

    fn grid_counters(&self) -> Option<GridCounters> {
        self.grid.last()
    }
}

/// The frame's draws with the opaque ones front to back (by the distance of their box's
/// centre along the view; ties keep the frame's order, which groups pipelines and
/// materials), then the transparent ones back to front as the frame has them: the depth test
/// then rejects most occluded fragments before they are shaded.
pub fn front_to_back(frame: &FrameData) -> Vec<DrawItem> {
    let mut items = frame.items.clone();
    let opaque = frame.opaque().len();
    items[..opaque].sort_by(|a, b| a.depth.total_cmp(&b.depth));
    items
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_covers_the_output_and_grows_its_tiles_to_fit_the_binding() {
        let s = GridSettings::DEFAULT;
        let (g, why) = ClusterGrid::new(&s, 320, 180, 128 << 20);
        assert_eq!((g.tiles_x, g.tiles_y, g.slices), (20, 12, 64));
        assert!(why.is_none());
        assert_eq!(g.list_bytes(), 20 * 12 * 64 * 64 * 2);
        let (g, why) = ClusterGrid::new(&s, 1920, 1080, 128 << 20);
        assert_eq!(g.tile_size, 16);
        assert!(why.is_none(), "{why:?}");
        let (g, why) = ClusterGrid::new(&s, 7680, 4320, 128 << 20);
        assert!(g.tile_size > 16 && g.list_bytes() <= 128 << 20, "{g:?}");
        assert!(why.unwrap().contains("storage binding"));
    }
}
