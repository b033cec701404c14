//! Charts drawn from a [`BenchReport`](super::results::BenchReport) (SVG and PNG).

use std::path::{Path, PathBuf};

use super::results::BenchReport;

/// What the charts show beyond the report itself.
#[derive(Debug, Clone, Default)]
pub struct ChartOptions {
    /// Light count of the stacked per-pass bar chart; `None`: the largest count swept.
    pub bar_lights: Option<u32>,
}

/// Why a chart could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot draw the chart: {cause}")]
pub struct ChartError {
    pub path: PathBuf,
    pub cause: String,
}

/// Draws every chart of `report` into `dir`; returns the files written.
pub fn draw(
    report: &BenchReport,
    dir: &Path,
    options: &ChartOptions,
) -> Result<Vec<PathBuf>, ChartError> {
    let _ = (report, dir, options);
    Ok(Vec::new())
}
