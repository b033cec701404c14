//! Tiled deferred shading (Andersson 2009; Lauritzen 2010): deferred shading's G-buffer, then
//! one compute pass that culls the lights per screen tile and shades every pixel of the tile
//! with its list, instead of one draw per light volume.
//!
//! # Passes
//!
//! 1. **gbuffer** — deferred shading's G-buffer pass ([`super::deferred_shading`]: the same
//!    program and targets), its first target receiving `e + c_amb·m_d`.
//! 2. **tiled lights** — one compute workgroup per 16 × 16 pixel tile
//!    (`shaders/tiled_deferred.wgsl`; 8 × 8 threads of 2 × 2 pixels each, since lavapipe runs
//!    64-thread workgroups 2.5 times faster per thread than 256-thread ones): the tile's depth
//!    range from the G-buffer depth (pixels without a surface left out); the local lights of
//!    the tile's bin (below) culled against the tile's four side planes and its view-space box
//!    between that depth range ([`super::light_grid`]: bounding spheres first, then spot cones
//!    clipped to their radius) into a bit mask in workgroup memory; the mask walked into the
//!    tile's list (at most `--tile-budget` lights, in the frame's order) and its first
//!    [`TILE_CACHED`] lights copied to workgroup memory; then every pixel shaded with the
//!    global list and the tile's lights by `light_terms` of the shared lighting include,
//!    written to the HDR target. Each thread reads a light once for its four pixels, and a
//!    pixel farther from a light than its radius skips it (the window is exactly 0 there, so
//!    no bit of the sum changes).
//! 3. **transparent** — transparent draws, back to front, with forward shading's pipelines
//!    ([`super::passes::TransparentPass`]), as in deferred shading.
//! 4. **resolve** — HDR → clamped [0, 1] → 8-bit sRGB ([`super::targets::ResolvePass`]).
//!
//! Before the passes, the CPU bins the frame's local lights to tiles
//! ([`light_grid::tile_bins`]): each light's view-space bounding sphere is projected to a
//! conservative rectangle of tiles ([`light_grid::sphere_tiles`]), and a tile's workgroup
//! loops over its bin only, instead of over every light of the frame. The program is compiled
//! for the light kinds the frame has ([`light_kinds`]): lavapipe executes every case of
//! `light_terms`'s switch for every light, whatever the light's kind.
//!
//! # Render targets (output size)
//!
//! | target | format | bytes per pixel |
//! |---|---|---|
//! | colour (HDR, written by the compute pass) | `Rgba16Float` | 8 |
//! | emission + ambient | `Rgba16Float` | 8 |
//! | albedo m_d | `Rgba16Float` | 8 |
//! | specular m_s, exponent s | `Rgba16Float` | 8 |
//! | normal | by [`NormalEncoding`] (default octahedral 2×16 in `R32Uint`) | 4, 4 or 8 |
//! | depth | `Depth32Float`, reversed Z | 4 |
//!
//! 40 bytes per pixel by default: deferred shading's 32 and a second HDR target, because a
//! compute pass cannot read and write one `Rgba16Float` texture (read-write storage is only
//! for 32-bit single-channel formats), so the G-buffer pass's emission + ambient is read from
//! one and the lit colour written to the other.
//!
//! # Costs and limits
//!
//! The G-buffer is written once and read once per pixel, whatever the number of lights (light
//! volumes read it once per light per covered pixel); each pixel pays for the lights of its
//! tile, so a tile spanning a depth discontinuity (a box edge against the floor far behind)
//! gets the lights of the whole range. Culling costs a sphere test per light of each tile's
//! bin; the CPU's binning, a rectangle per local light and an entry per tile it covers.
//! At most [`MAX_FRAME_LIGHTS`](super::light_grid::MAX_FRAME_LIGHTS) lights per frame
//! reach the tiles (bits of workgroup memory) and
//! [`GridSettings::tile_budget`](crate::renderer::settings::GridSettings::tile_budget) per tile
//! (`--tile-budget`, 1 to [`TILE_LIST`], default 1 024: the room of the list in workgroup
//! memory); lights past either are counted as overflow in the frame's [`GridCounters`] and
//! shown magenta by the heat map. The counters' light evaluations are the tile's list per
//! pixel with a surface, the pixels that skip a light beyond its radius included. Lights are
//! evaluated in the frame's order: the image is deterministic. The heat map
//! ([`DebugView::LightHeatmap`](light_grid::DebugView::LightHeatmap)) shows lights per tile. On lavapipe, at 1 024 lights on the box
//! field, the pass makes tiled deferred about 1.5 times faster than deferred shading with light
//! volumes (docs/BENCHMARKS.md, which also lists what each change above was worth there: most
//! of all, reading a light once for a thread's four pixels, and the CPU binning). The binning
//! costs the CPU about 0.25 ms a frame at 1 024 lights.
//!
//! Matches deferred shading's G-buffer precision; the sum over a pixel's lights is kept in
//! f32 (light volumes add in the f16 target light by light). Measured (lavapipe, 320 × 180,
//! `tests/render_techniques.rs`): held to the exact techniques' bounds against the float64
//! reference, and on 1 024 small lights within 1 step of forward shading at every pixel.

use crate::gpu::GpuContext;
use crate::renderer::gbuffer::{DeferredUniform, GpuDeferredFrame};
use crate::renderer::gpu_scene::GpuScene;
use crate::renderer::light_grid::{self, ComputeProgram, GridCounters, GridFrame};
use crate::renderer::passes::{self, SurfacePass, TransparentPass};
use crate::renderer::plan::{self, FramePlan};
use crate::renderer::settings::{GBufferSettings, NormalEncoding};
use crate::renderer::targets::{self, RenderTarget, ResolvePass};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{
    deferred_shading, FrameInputs, PassTiming, RenderError, Renderer, Technique, TechniqueInfo,
};
use crate::scene::{GpuLight, LightKind};
use crate::shaders::{ShaderKey, ShaderLibrary, SurfaceVariant};

/// The row of [`Technique::info`].
pub const INFO: TechniqueInfo = TechniqueInfo {
    name: "tiled-deferred",
    exact: true,
    build: |ctx, scene, width, height, settings| {
        Box::new(TiledDeferred::new(ctx, scene, width, height, settings))
    },
    shader_keys: TiledDeferred::shader_keys,
};

const LABEL: &str = "tiled deferred";

/// Pixels per tile side: the compute pass's workgroup is one tile (`TILE` in the WGSL).
pub const TILE: u32 = 16;
/// Room for lights in one tile's list (`TILE_LIST` in the WGSL): the most
/// [`GridSettings::tile_budget`](crate::renderer::settings::GridSettings::tile_budget) may ask.
pub const TILE_LIST: u32 = 1024;
/// Lights of a tile's list read from workgroup memory while shading (`TILE_CACHED` in the
/// WGSL); the rest are read from the frame's light buffer.
pub const TILE_CACHED: u32 = 96;

struct Targets {
    hdr: RenderTarget,
    emissive: RenderTarget,
    albedo: RenderTarget,
    specular: RenderTarget,
    normal: RenderTarget,
    depth: RenderTarget,
}

impl Targets {
    fn new(device: &wgpu::Device, normals: NormalEncoding, width: u32, height: u32) -> Targets {
        let t = |label: &str, format| {
            RenderTarget::new(device, &format!("{LABEL} {label}"), width, height, format)
        };
        Targets {
            hdr: RenderTarget::with_usage(
                device,
                &format!("{LABEL} hdr colour"),
                width,
                height,
                targets::HDR_FORMAT,
                wgpu::TextureUsages::STORAGE_BINDING,
            ),
            emissive: t("emission and ambient", targets::HDR_FORMAT),
            albedo: t("albedo", deferred_shading::ALBEDO_FORMAT),
            specular: t("specular", deferred_shading::SPECULAR_FORMAT),
            normal: t("normal", normals.format()),
            depth: t("depth", targets::DEPTH_FORMAT),
        }
    }

    fn bytes(&self) -> u64 {
        [
            &self.hdr,
            &self.emissive,
            &self.albedo,
            &self.specular,
            &self.normal,
            &self.depth,
        ]
        .iter()
        .map(|t| t.bytes())
        .sum()
    }
}

pub struct TiledDeferred {
    settings: GBufferSettings,
    fallbacks: Vec<String>,
    targets: Targets,
    gbuffer: SurfacePass,
    transparent: TransparentPass,
    layout: wgpu::BindGroupLayout,
    program: ComputeProgram,
    uniform: DeferredUniform,
    grid: GridFrame,
    /// The frame's [`light_grid::tile_bins`].
    bins: light_grid::GrowBuffer,
    resolve: ResolvePass,
    profiler: GpuProfiler,
    plan: Option<FramePlan>,
}

/// The tiled light pass's program for a normal encoding and the light kinds of the frame
/// (the light-kind bits of `kinds`): lavapipe runs every case of `light_terms`'s switch for
/// every light, so the kinds a frame lacks are left out.
pub fn shader_key(normals: NormalEncoding, kinds: SurfaceVariant) -> ShaderKey {
    let mut defines = vec![normals.define()];
    defines.extend(kinds.lights().defines());
    ShaderKey::new("tiled_deferred.wgsl", &defines)
}

/// The light-kind bits of a frame's lights.
pub fn light_kinds(lights: &[GpuLight]) -> SurfaceVariant {
    let mut bits = 0;
    for l in lights {
        bits |= match l.kind {
            k if k == LightKind::Point as u32 => SurfaceVariant::POINT_LIGHTS,
            k if k == LightKind::Spot as u32 => SurfaceVariant::SPOT_LIGHTS,
            k if k == LightKind::Directional as u32 => SurfaceVariant::DIRECTIONAL_LIGHTS,
            _ => 0,
        };
    }
    SurfaceVariant(bits)
}

impl TiledDeferred {
    pub fn new(
        ctx: &GpuContext,
        scene: &GpuScene,
        width: u32,
        height: u32,
        settings: &GBufferSettings,
    ) -> TiledDeferred {
        let (settings, fallbacks) = settings.resolved(&ctx.caps);
        let normals = settings.normal_encoding;
        let gbuffer = deferred_shading::gbuffer_pass(ctx, scene, "tiled deferred gbuffer", normals);
        let c = wgpu::ShaderStages::COMPUTE;
        use light_grid::entry;
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("tiled deferred light bind group layout"),
                entries: &[
                    entry::uniform(0, c),
                    entry::uniform(1, c),
                    entry::texture(2, wgpu::TextureSampleType::Depth),
                    entry::texture(3, normals.sample_type()),
                    entry::texture(4, wgpu::TextureSampleType::Float { filterable: false }),
                    entry::texture(5, wgpu::TextureSampleType::Float { filterable: false }),
                    entry::texture(6, wgpu::TextureSampleType::Float { filterable: false }),
                    entry::storage(7, c, true),
                    entry::storage(8, c, true),
                    entry::storage(9, c, false),
                    entry::storage_texture(10, targets::HDR_FORMAT),
                    entry::storage(11, c, true),
                    entry::storage(12, c, true),
                ],
            });
        TiledDeferred {
            settings,
            fallbacks: fallbacks.iter().map(|w| format!("{LABEL}: {w}")).collect(),
            targets: Targets::new(&ctx.device, normals, width, height),
            gbuffer,
            transparent: TransparentPass::new(ctx, scene, "tiled deferred transparent"),
            program: ComputeProgram::new(ctx, "tiled deferred lights", &layout),
            layout,
            uniform: DeferredUniform::new(&ctx.device, LABEL),
            grid: GridFrame::new(&ctx.device, LABEL),
            bins: light_grid::GrowBuffer::new(
                &ctx.device,
                "tiled deferred light bins",
                wgpu::BufferUsages::STORAGE,
            ),
            resolve: ResolvePass::new(&ctx.device),
            profiler: GpuProfiler::new(ctx, LABEL),
            plan: None,
        }
    }

    /// Every program of the technique, for every normal encoding.
    pub fn shader_keys() -> Vec<ShaderKey> {
        let mut keys = Vec::new();
        for n in NormalEncoding::ALL {
            keys.extend(deferred_shading::gbuffer_keys(n));
            let kinds = [
                SurfaceVariant::POINT_LIGHTS,
                SurfaceVariant::SPOT_LIGHTS,
                SurfaceVariant::DIRECTIONAL_LIGHTS,
            ];
            for mask in 0..1u32 << kinds.len() {
                let bits = (0..kinds.len())
                    .filter(|k| mask & (1 << k) != 0)
                    .fold(0, |b, k| b | kinds[k]);
                keys.push(shader_key(n, SurfaceVariant(bits)));
            }
        }
        keys
    }

    /// Tiles across and down for the current size.
    pub fn tiles(&self) -> (u32, u32) {
        (
            self.targets.hdr.width.div_ceil(TILE),
            self.targets.hdr.height.div_ceil(TILE),
        )
    }
}

impl Renderer for TiledDeferred {
    fn technique(&self) -> Technique {
        Technique::TiledDeferred
    }

    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        if (self.targets.hdr.width, self.targets.hdr.height) != (width.max(1), height.max(1)) {
            self.targets = Targets::new(&ctx.device, self.settings.normal_encoding, width, height);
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
            Technique::TiledDeferred,
            &self.settings,
            frame,
            inputs.output_format,
        );
        let transparent = plan.records("transparent");
        // The light program the plan chose (the one `player info` lists), not a second choice.
        let key = plan
            .compute_shader("tiled lights")
            .cloned()
            .expect("the tiled plan always records its light pass");
        self.plan = Some(plan);
        self.gbuffer.prepare(ctx, shaders, frame.opaque())?;
        if transparent {
            self.transparent.prepare(ctx, shaders, inputs)?;
        }
        let pipeline = self.program.get(ctx, shaders, &key, "cs_main")?.clone();
        let (tx, ty) = self.tiles();
        let t = &self.targets;
        self.uniform.write(
            ctx,
            &GpuDeferredFrame::new(frame, (t.hdr.width, t.hdr.height), [0.0; 4]),
        );
        self.grid.write(
            ctx,
            frame,
            "tile",
            [TILE, tx, ty, 1],
            self.settings.grid.tile_budget.min(TILE_LIST),
            self.settings.grid.debug_view,
        );
        let bins = light_grid::tile_bins(
            &self.grid.frame_bounds,
            light_grid::clip_from_view(frame),
            (t.hdr.width, t.hdr.height),
            TILE,
            (tx, ty),
        );
        self.bins.write(ctx, &bins);
        let light_group = passes::bind_group(
            &ctx.device,
            "tiled deferred light bind group",
            &self.layout,
            &[
                self.uniform.buffer.as_entire_binding(),
                self.grid.uniform.as_entire_binding(),
                wgpu::BindingResource::TextureView(&t.depth.view),
                wgpu::BindingResource::TextureView(&t.normal.view),
                wgpu::BindingResource::TextureView(&t.albedo.view),
                wgpu::BindingResource::TextureView(&t.specular.view),
                wgpu::BindingResource::TextureView(&t.emissive.view),
                scene.lights_buffer().as_entire_binding(),
                self.grid.global.buffer.as_entire_binding(),
                self.grid.counters.as_entire_binding(),
                wgpu::BindingResource::TextureView(&t.hdr.view),
                self.grid.bounds.buffer.as_entire_binding(),
                self.bins.buffer.as_entire_binding(),
            ],
        );
        let mut encoder = passes::begin_frame(ctx, &mut self.profiler, LABEL);
        self.grid.clear(&mut encoder);
        passes::record_gbuffer(
            &mut encoder,
            &mut self.profiler,
            "tiled deferred gbuffer pass",
            &self.gbuffer,
            passes::GBufferTargets {
                first: &t.emissive.view,
                albedo: &t.albedo.view,
                specular: &t.specular.view,
                normal: &t.normal.view,
                depth: &t.depth.view,
            },
            scene,
            frame.opaque(),
        );
        passes::profiled_compute_pass(
            &mut encoder,
            &mut self.profiler,
            "tiled lights",
            "tiled deferred light pass",
            |pass| {
                pass.set_pipeline(&pipeline);
                pass.set_bind_group(2, &light_group, &[]);
                pass.dispatch_workgroups(tx, ty, 1);
            },
        );
        if transparent {
            self.transparent
                .record(&mut encoder, &mut self.profiler, inputs, &t.hdr, &t.depth);
        }
        self.grid.finish_frame(
            ctx,
            shaders,
            encoder,
            &mut self.profiler,
            &mut self.resolve,
            &t.hdr.view,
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
        Some(&self.targets.hdr.texture)
    }

    fn debug_targets(&self) -> crate::renderer::debug::DebugTargets<'_> {
        let t = &self.targets;
        crate::renderer::debug::DebugTargets {
            depth: Some(&t.depth),
            gbuffer_depth: Some(&t.depth),
            albedo: Some(&t.albedo),
            specular: Some(&t.specular),
            normal: Some((&t.normal, self.settings.normal_encoding)),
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
