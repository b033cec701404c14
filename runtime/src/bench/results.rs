//! What `player bench` measures, as data: one [`Row`] per scene × technique × light count, one
//! [`AccuracyRow`] per scene × technique × precision setting, and the run's [`Context`]. The
//! CSV and JSON files ([`super::output`]) and the charts ([`super::charts`]) are drawn from a
//! [`BenchReport`]; `--compare` reads an earlier `bench.json` back into one.

use serde::{Deserialize, Serialize};

/// Version of `bench.json`'s layout; bumped when a field changes meaning or is removed.
pub const SCHEMA_VERSION: u32 = 1;

/// Median and 5th / 95th percentiles of a per-frame quantity (milliseconds).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub median: f64,
    pub p5: f64,
    pub p95: f64,
}

/// One pass's GPU time over the measured frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PassSummary {
    /// The pass's name as the renderer times it (`surface`, `gbuffer`, `lights`, `resolve`…).
    pub name: String,
    pub gpu_ms: Summary,
    /// Vertex shader invocations per frame (pipeline statistics; `None` without them).
    pub vertex_invocations: Option<u64>,
    /// Fragment shader invocations per frame (pipeline statistics; `None` without them).
    pub fragment_invocations: Option<u64>,
}

/// One scene × technique × light count, measured in steady state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub scene: String,
    pub technique: String,
    /// Lights in the scene for this row (generated, plus the scene's own when kept).
    pub lights: u32,
    /// Radius of the generated lights, metres (0 when the row uses only the scene's lights).
    pub radius_m: f64,
    /// Frames measured (after warm-up).
    pub frames: u32,
    /// Warm-up frames rendered before measuring, and whether the frame time settled within
    /// the cap (median of the last five within 5 % of the five before).
    pub warmup_frames: u32,
    pub settled: bool,
    /// GPU time of the frame: the sum of its passes' timestamp intervals.
    pub gpu_ms: Summary,
    /// CPU time of the frame: culling, light lists, uploads, recording and submission (not
    /// waiting for the GPU).
    pub cpu_ms: Summary,
    /// Wall time of the frame, submission to finished GPU work included (one frame in flight).
    pub frame_ms: Summary,
    /// Per pass, in the order the technique records them.
    pub passes: Vec<PassSummary>,
    /// Shader module and pipeline creation (CPU), timed apart from every frame.
    pub pipeline_ms: f64,
    /// First frame's wall time minus the median: what compiling at first draw costs on
    /// drivers that do (lavapipe does).
    pub first_frame_extra_ms: f64,
    pub instances_visible: u32,
    pub instances_total: u32,
    pub draw_calls: u32,
    pub triangles: u64,
    pub vertices: u64,
    pub lights_in_view: u32,
    /// Fragment shader invocations of the frame, all passes (`None` without pipeline
    /// statistics).
    pub fragments_shaded: Option<u64>,
    /// Vertex shader invocations of the frame, all passes.
    pub vertex_invocations: Option<u64>,
    /// The light grid's counters of the last frame (tiled and clustered techniques).
    #[serde(default)]
    pub light_grid: Option<GridRow>,
    /// Bytes of the technique's render targets (output not counted).
    pub target_bytes: u64,
    /// Bytes of the scene's GPU buffers (meshes, per-frame buffers) and textures.
    pub buffer_bytes: u64,
    pub texture_bytes: u64,
}

/// The light grid's counters of a row's last frame
/// ([`GridCounters`](crate::renderer::light_grid::GridCounters)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridRow {
    /// Mean and most lights per tile or cluster.
    pub lights_per_cell_mean: f64,
    pub lights_per_cell_max: u32,
    /// Lights dropped by full tiles or clusters.
    pub overflow: u32,
    /// Lights evaluated per shaded fragment.
    pub evaluations_per_fragment: f64,
}

impl From<crate::renderer::light_grid::GridCounters> for GridRow {
    fn from(c: crate::renderer::light_grid::GridCounters) -> GridRow {
        GridRow {
            lights_per_cell_mean: c.mean_assigned(),
            lights_per_cell_max: c.max_assigned,
            overflow: c.overflow,
            evaluations_per_fragment: c.evaluations_per_fragment(),
        }
    }
}

/// One precision setting of one technique against the reference image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AccuracyRow {
    pub scene: String,
    pub technique: String,
    /// `name=value` of the setting varied (`reference` for the reference itself).
    pub setting: String,
    pub lights: u32,
    /// Steady-state frame time (GPU, as [`Row::gpu_ms`]) and wall time.
    pub gpu_ms: Summary,
    pub frame_ms: Summary,
    /// Error against the reference (forward shading at full precision, uncompressed
    /// textures): PSNR in dB (infinite when identical, written as `null` in JSON), mean and
    /// 99th-percentile absolute error in 8-bit steps, and mean FLIP (0 = identical).
    pub psnr_db: Option<f64>,
    pub mean_abs: f64,
    pub p99_abs: f64,
    pub flip_mean: f64,
}

/// One texture quality level of the cooker's encoder over a scene's textures (`cooker
/// textures --json`, run by `--accuracy` when the scene's `.dae` is at hand).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TextureQualityRow {
    pub scene: String,
    /// `fast`, `balanced` or `best`.
    pub quality: String,
    pub textures: u32,
    /// Encode time of every texture's mip chain at this level, summed.
    pub seconds: f64,
    pub megapixels_per_second: f64,
    /// Mean PSNR of the decoded textures against their sources (dB), over those not decoded
    /// exactly.
    pub psnr_db_mean: f64,
    /// The worst texture's PSNR (dB).
    pub psnr_db_min: f64,
}

/// Where and how the run was made.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Context {
    /// `git describe --always --dirty` of the checkout, when run from one.
    pub commit: Option<String>,
    pub adapter: String,
    pub driver: String,
    pub driver_info: String,
    pub device_type: String,
    pub backend: String,
    pub cpu_threads: usize,
    /// /proc/loadavg's 1-minute figure at the start and the end of the run.
    pub load_average_start: Option<f64>,
    pub load_average_end: Option<f64>,
    /// Seconds since the Unix epoch at the start.
    pub started_unix: u64,
    pub command_line: Vec<String>,
}

/// A whole run: what `bench.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchReport {
    pub schema_version: u32,
    pub context: Context,
    /// The options the run used (frames, warm-up, size, light counts…), as given.
    pub settings: serde_json::Value,
    pub rows: Vec<Row>,
    #[serde(default)]
    pub accuracy: Vec<AccuracyRow>,
    /// The cooker's texture quality levels, encode time against PSNR (`--accuracy`).
    #[serde(default)]
    pub texture_quality: Vec<TextureQualityRow>,
    /// What the run decided on the user's behalf (lights kept or replaced, rows skipped).
    #[serde(default)]
    pub notes: Vec<String>,
}

impl Summary {
    /// The median and 5th / 95th percentiles of `values` (nearest rank); all zero when empty.
    pub fn of(values: &[f64]) -> Summary {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return Summary::default();
        }
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
        Summary {
            median: median_sorted(&v),
            p5: at(0.05),
            p95: at(0.95),
        }
    }
}

/// The median of sorted values (mean of the middle two for an even count).
pub fn median_sorted(v: &[f64]) -> f64 {
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The median of unsorted values.
pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    median_sorted(&v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summaries_use_nearest_rank_percentiles() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = Summary::of(&v);
        assert_eq!(s.median, 50.5);
        assert_eq!(s.p5, 6.0);
        assert_eq!(s.p95, 95.0);
        assert_eq!(Summary::of(&[]), Summary::default());
        assert_eq!(Summary::of(&[3.0, f64::NAN, 1.0, 2.0]).median, 2.0);
    }
}
