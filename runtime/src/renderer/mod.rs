//! The shading techniques behind one small interface.
//!
//! [`Technique`] names the techniques; its [`info`](Technique::info) is the one table of
//! what they differ in ([`TechniqueInfo`]: name, exactness, how it is built, the shaders it
//! needs), and tests, the benchmark, the CLIs and the window iterate [`Technique::ALL`]. A
//! technique is one short module that opens with its passes, render-target formats and bytes
//! per pixel, costs and limits, and composes what they share:
//!
//! - [`gpu_scene`]: meshes, textures, materials, the per-frame buffers and the culled draw list
//!   (one bind-group layout every surface shader uses);
//! - [`plan`]: the one function that decides which passes a frame records and which shader
//!   variants they compile (the renderers and `player info` call it);
//! - [`passes`]: the surface pass (pipelines per shader variant), the transparent pass, one
//!   profiled render pass and the attachment and bind-group helpers;
//! - [`light_prepass`]: the thin G-buffer, the light pass and the light buffers deferred and
//!   inferred lighting share; [`light_volumes`]: the lights' volumes;
//! - [`gbuffer`]: the uniform of the G-buffer passes and the attachment-size rule;
//! - [`light_grid`]: what tiled deferred and clustered forward share: the grid uniform, the
//!   global light list, the per-frame counters read back from the GPU, their heat-map view;
//! - [`debug`]: the debug views of every technique (wireframe, boxes, light volumes, vertex
//!   properties, the G-buffer and light buffers, lights per pixel), drawn after the
//!   technique's frame from the targets it lends ([`Renderer::debug_targets`]);
//! - [`settings`]: the precision settings ([`GBufferSettings`]);
//! - [`targets`]: the HDR colour and reversed-Z depth targets and the final sRGB resolve pass;
//! - [`timing`]: per-pass GPU timings and pipeline statistics;
//! - `shaders/lighting.inc.wgsl` and `shaders/scene.inc.wgsl`: one lighting include, one
//!   material evaluation, so the techniques differ only in where lighting is evaluated.
//!
//! Adding a technique: a module here with a type implementing [`Renderer`] and its `INFO`
//! row, a variant of [`Technique`] (and of [`Technique::ALL`]) whose arm in
//! [`Technique::info`] returns that row, and its WGSL files in the one table of embedded
//! shaders, [`crate::shaders::EMBEDDED`].

pub mod clustered_forward;
pub mod debug;
pub mod deferred_lighting;
pub mod deferred_shading;
pub mod forward;
pub mod gbuffer;
pub mod gpu_scene;
pub mod inferred_lighting;
pub mod light_grid;
pub mod light_prepass;
pub mod light_volumes;
pub mod passes;
pub mod plan;
pub mod settings;
pub mod targets;
pub mod tiled_deferred;
pub mod timing;

use std::fmt;
use std::str::FromStr;

use crate::gpu::GpuContext;
use crate::shaders::{ShaderError, ShaderKey, ShaderLibrary};
pub use gpu_scene::{DrawItem, FrameData, GpuScene, PipelineKey};
pub use settings::GBufferSettings;
pub use timing::{GpuProfiler, PassTiming, PipelineStats};

/// The shading techniques of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Technique {
    Forward,
    DeferredShading,
    DeferredLighting,
    InferredLighting,
    ClusteredForward,
    TiledDeferred,
}

/// What a technique differs in: its name, how it is built and the shaders it needs. Each
/// technique module defines one (`INFO`); [`Technique::info`] is the table.
pub struct TechniqueInfo {
    /// The name on the command line (`--renderer NAME`) and in reports.
    pub name: &'static str,
    /// True when it evaluates docs/SHADING.md's sum at every output pixel; see
    /// [`Technique::is_exact`].
    pub exact: bool,
    /// Builds the renderer for an output of `width` × `height` with the precision settings
    /// (techniques without G-buffers ignore them).
    pub build: fn(&GpuContext, &GpuScene, u32, u32, &GBufferSettings) -> Box<dyn Renderer>,
    /// Every shader program it can compile (all variants), for validation.
    pub shader_keys: fn() -> Vec<ShaderKey>,
}

impl Technique {
    /// Every technique, in the order of the comparison.
    pub const ALL: [Technique; 6] = [
        Technique::Forward,
        Technique::DeferredShading,
        Technique::DeferredLighting,
        Technique::InferredLighting,
        Technique::ClusteredForward,
        Technique::TiledDeferred,
    ];

    /// The technique's row of the table.
    pub fn info(self) -> &'static TechniqueInfo {
        match self {
            Technique::Forward => &forward::INFO,
            Technique::DeferredShading => &deferred_shading::INFO,
            Technique::DeferredLighting => &deferred_lighting::INFO,
            Technique::InferredLighting => &inferred_lighting::INFO,
            Technique::ClusteredForward => &clustered_forward::INFO,
            Technique::TiledDeferred => &tiled_deferred::INFO,
        }
    }

    /// The name on the command line (`--renderer NAME`) and in reports.
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// Every name, in [`ALL`](Self::ALL) order, joined by `sep`.
    pub fn names(sep: &str) -> String {
        Self::ALL.map(Technique::name).join(sep)
    }

    /// True for techniques that evaluate docs/SHADING.md's sum at every output pixel (forward,
    /// deferred shading, deferred lighting, clustered forward, tiled deferred), which the image tests hold to the reference's
    /// strict bounds (mean ≤ 1, p99 ≤ 2 steps). Inferred lighting evaluates lighting at a
    /// fraction of the resolution and is held to the bounds its module doc states.
    pub fn is_exact(self) -> bool {
        self.info().exact
    }

    /// Builds the renderer for an output of `width` × `height` with the deferred techniques'
    /// precision settings (forward shading ignores them), showing the settings' debug view
    /// ([`debug::wrap`]). What it runs with after clamping and fallbacks:
    /// [`Renderer::settings_used`] and [`Renderer::fallbacks`].
    pub fn build(
        self,
        ctx: &GpuContext,
        scene: &GpuScene,
        width: u32,
        height: u32,
        settings: &GBufferSettings,
    ) -> Box<dyn Renderer> {
        debug::wrap(
            ctx,
            scene,
            (self.info().build)(ctx, scene, width, height, settings),
            settings.grid.debug_view,
            debug::WireMode::Auto,
        )
    }

    /// Every shader program this technique can compile (all variants), for validation.
    pub fn shader_keys(self) -> Vec<ShaderKey> {
        (self.info().shader_keys)()
    }

    /// The next technique in `ALL` order (`step` +1 or −1), wrapping.
    pub fn cycle(self, step: i32) -> Technique {
        let all = Self::ALL;
        let i = all.iter().position(|t| *t == self).unwrap_or(0) as i32;
        all[(i + step).rem_euclid(all.len() as i32) as usize]
    }
}

impl fmt::Display for Technique {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown technique name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown renderer {0:?}; known: {known}", known = Technique::names(", "))]
pub struct UnknownTechnique(pub String);

impl FromStr for Technique {
    type Err = UnknownTechnique;
    fn from_str(s: &str) -> Result<Technique, UnknownTechnique> {
        Technique::ALL
            .into_iter()
            .find(|t| t.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownTechnique(s.to_string()))
    }
}

/// Why a frame could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Shader(#[from] ShaderError),
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
}

/// What a renderer needs for one frame.
pub struct FrameInputs<'a> {
    pub scene: &'a GpuScene,
    /// The frame prepared by [`GpuScene::prepare`].
    pub frame: &'a FrameData,
    /// Where the final image goes, and its format.
    pub output: &'a wgpu::TextureView,
    pub output_format: wgpu::TextureFormat,
    /// Wait for this frame's GPU timings (headless); otherwise the newest finished frame's
    /// are returned and the CPU never stalls.
    pub wait_for_timings: bool,
}

/// A shading technique.
pub trait Renderer {
    fn technique(&self) -> Technique;

    fn name(&self) -> &'static str {
        self.technique().name()
    }

    /// Reallocates the render targets for a new output size.
    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32);

    /// Records and submits the frame's passes, ending with the final image in
    /// `inputs.output`. Returns per-pass GPU timings (see [`FrameInputs::wait_for_timings`]).
    fn render(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        inputs: &FrameInputs<'_>,
    ) -> Result<Vec<PassTiming>, RenderError>;

    /// Bytes of the render targets this renderer holds (not counting the output).
    fn target_bytes(&self) -> u64;

    /// The renderer's pass timer (when the last frame was submitted, among others).
    fn profiler(&self) -> &GpuProfiler;

    /// The precision settings this renderer runs with, after clamping and fallbacks for
    /// missing features (`None` for a technique that has none).
    fn settings_used(&self) -> Option<&GBufferSettings> {
        None
    }

    /// Why [`settings_used`](Self::settings_used) differs from the settings asked for, one
    /// line per fallback, each starting with the technique (the caller shows them).
    fn fallbacks(&self) -> &[String] {
        &[]
    }

    /// The `Rgba16Float` target holding the lit image before the resolve pass, for checks
    /// (finite values) and debug views.
    fn hdr_color(&self) -> Option<&wgpu::Texture> {
        None
    }

    /// The light grid's counters of the last frame that waited for its timings
    /// ([`FrameInputs::wait_for_timings`]): tiled and clustered techniques only.
    fn grid_counters(&self) -> Option<light_grid::GridCounters> {
        None
    }

    /// The debug views ([`GBufferSettings::grid`]'s `debug_view`) this technique draws:
    /// [`debug::views_of`], the one table.
    fn debug_views(&self) -> &'static [debug::DebugView] {
        debug::views_of(self.technique())
    }

    /// The targets the debug views read (none by default: a view that needs one the
    /// technique lacks is not in its [`debug_views`](Self::debug_views)).
    fn debug_targets(&self) -> debug::DebugTargets<'_> {
        debug::DebugTargets::default()
    }

    /// What the debug view shown is (for the window to print), `None` without one.
    fn debug_line(&self) -> Option<String> {
        None
    }

    /// The [`plan`](plan::plan) of the last frame rendered: the passes recorded and those
    /// skipped (`None` before the first frame).
    fn last_plan(&self) -> Option<&plan::FramePlan>;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shaders;

    #[test]
    fn names_round_trip_and_unknown_names_are_refused() {
        for t in Technique::ALL {
            assert_eq!(t.name().parse::<Technique>().unwrap(), t);
        }
        let e = "forward-plus".parse::<Technique>().unwrap_err().to_string();
        assert!(
            e.contains("forward-plus") && e.contains("deferred-shading"),
            "{e}"
        );
    }

    #[test]
    fn cycling_visits_every_technique_and_wraps() {
        let mut t = Technique::ALL[0];
        for expected in Technique::ALL
            .iter()
            .cycle()
            .skip(1)
            .take(Technique::ALL.len())
        {
            t = t.cycle(1);
            assert_eq!(t, *expected);
        }
        assert_eq!(t, Technique::ALL[0]);
        assert_eq!(
            Technique::Forward.cycle(-1),
            Technique::ALL[Technique::ALL.len() - 1]
        );
        assert_eq!(Technique::Forward.cycle(-1).cycle(1), Technique::Forward);
    }

    /// Every variant of every program of every technique, and the resolve pass, expands and
    /// validates with naga (CPU only, embedded sources).
    #[test]
    fn every_shader_variant_validates_with_naga() {
        let mut keys = vec![
            targets::ResolvePass::shader_key(wgpu::TextureFormat::Rgba8Unorm),
            targets::ResolvePass::shader_key(wgpu::TextureFormat::Bgra8UnormSrgb),
        ];
        for t in Technique::ALL {
            let k = t.shader_keys();
            assert!(!k.is_empty(), "{t} lists no shaders");
            keys.extend(k);
        }
        let debug_keys = debug::shader_keys();
        let debug_count = debug_keys.len();
        keys.extend(debug_keys);
        // In parallel: thousands of programs (a panic in a thread fails the scope).
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let validated = std::sync::atomic::AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for part in keys.chunks(keys.len().div_ceil(threads).max(1)) {
                let validated = &validated;
                scope.spawn(move || {
                    // One library per thread (it is not `Sync`).
                    let lib = ShaderLibrary::with_dir(None);
                    for key in part {
                        let src = lib.expand(key).unwrap_or_else(|e| panic!("{key}: {e}"));
                        if let Err(e) = shaders::validate(&key.to_string(), &src) {
                            panic!("{e}");
                        }
                        validated.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    }
                });
            }
        });
        let validated = validated.into_inner();
        // Surface variants: 1024 less the 256 that alpha-test and blend at once
        // (`SurfaceVariant::is_valid`). forward: 768 variants; resolve: 2; deferred shading: 3
        // normal encodings × (64 G-buffer variants + 8 light passes, one per set of light
        // kinds); deferred and inferred lighting: 3 × (4 G-buffer variants + 8 light passes) +
        // 32 material variants each. Clustered forward: 2 × 768 variants (with and without the
        // fragment counters) + the assignment with and without spot lights + the two depth
        // pre-pass programs (with and without the alpha test); tiled deferred: 3 × (64 G-buffer variants + 8 light passes,
        // one per set of light kinds). The debug views: 2 output kinds × 15 programs + 8
        // light-count programs.
        assert_eq!(debug_count, 2 * 15 + 8);
        assert_eq!(
            validated,
            768 + 2 + 216 + 68 + 68 + 1540 + 216 + debug_count
        );
    }
}
