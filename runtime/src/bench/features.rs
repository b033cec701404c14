//! What a scene's own feature set saves against an everything-on build of it
//! (docs/FEATURES.md): per technique, the shader variants and passes a frame compiles and
//! records, the time spent creating shader modules and pipelines, and the steady-state frame
//! time, measured as `player bench` measures a row (warm-up until settled, then the frames),
//! from the pack's own camera 0 (or the framing view) with the scene's own lights.
//! `examples/features_cost.rs` runs it on both builds of a scene and prints the table.

use std::path::Path;

use crate::bench::results::Summary;
use crate::bench::run::{BenchError, BenchOptions, SceneRun};
use crate::gpu::GpuContext;
use crate::renderer::Technique;
use crate::shaders::ShaderLibrary;

/// One technique on one build of a scene.
#[derive(Debug, Clone)]
pub struct FeatureCost {
    pub technique: Technique,
    /// Shader modules compiled (a fresh library per technique).
    pub variants: usize,
    /// Passes the frame records.
    pub passes: usize,
    /// Shader module and pipeline creation during the warm-up, ms.
    pub pipeline_ms: f64,
    /// Wall time of the measured frames (prepare, record, submit, wait), ms.
    pub frame_ms: Summary,
    /// GPU time of the measured frames (sum of the passes' timestamps), ms; 0 without
    /// timestamps.
    pub gpu_ms: Summary,
}

/// Measures every technique of `options.techniques` on the pack at `path`, with every
/// feature forced on when `all_features` (the player's `--all-features`).
pub fn measure(
    ctx: &GpuContext,
    path: &Path,
    all_features: bool,
    options: &BenchOptions,
) -> Result<Vec<FeatureCost>, BenchError> {
    let mut run = SceneRun::open(ctx, path, &options.camera, options.width, options.height)?;
    run.gpu.all_features = all_features;
    let mut out = Vec::new();
    for &technique in &options.techniques {
        let mut shaders = ShaderLibrary::new();
        let mut renderer = technique.build(
            ctx,
            &run.gpu,
            options.width,
            options.height,
            &options.settings,
        );
        let m = run.measure(ctx, renderer.as_mut(), &mut shaders, options, false)?;
        out.push(FeatureCost {
            technique,
            variants: shaders.compiled(),
            passes: renderer.last_plan().map_or(0, |p| p.passes.len()),
            pipeline_ms: m.pipeline_ms,
            frame_ms: m.summary(|s| s.wall_ms),
            gpu_ms: m.summary(|s| s.gpu_ms),
        });
    }
    Ok(out)
}
