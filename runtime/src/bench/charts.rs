//! Charts drawn from a [`BenchReport`], each written twice: as SVG (`NAME.svg`, text left to the
//! viewer's sans-serif font) and as PNG (`NAME.png`, text drawn with the embedded DejaVu Sans).
//! Every figure's subtitle names the adapter that was measured.
//!
//! [`draw`] writes, for every scene of the report (file names keep `[A-Za-z0-9._-]` of the
//! scene's name and replace the rest with `_`, see [`file_stem`]):
//!
//! - `frame_time_<scene>`: the frame's GPU time ([`Row::gpu_ms`]'s median) against the light
//!   count, one line with markers per technique and a shaded band from the 5th to the 95th
//!   percentile (an error bar where a technique has one light count only). The light axis is
//!   logarithmic when the counts span more than 16×, the time axis when the medians span more
//!   than 20×.
//! - `passes_<scene>`: one stacked bar per technique of its passes' median GPU times
//!   ([`Row::passes`]) at one light count ([`ChartOptions::bar_lights`], else the largest count
//!   of the scene; a technique without that count shows its nearest, named under its bar), with
//!   a black tick at the frame's median GPU time (a median of sums, so it need not sit on top of
//!   the stack). A pass keeps its colour across techniques. Not written when no bar would have a
//!   pass with a positive time.
//! - `fragments_<scene>`: fragment shader invocations per frame ([`Row::fragments_shaded`])
//!   against the light count per technique, or one bar per technique when the scene has a single
//!   light count. Not written when no row of the scene has the figure (no pipeline statistics).
//! - `accuracy_<scene>`, when the report has [`AccuracyRow`]s for the scene: error against the
//!   reference ([`ChartOptions::error`], mean FLIP by default) against GPU time, one point per
//!   technique × setting, labelled `technique setting` and coloured per technique, with the
//!   Pareto front (the settings no other is both faster than and more accurate than) drawn as a
//!   step line. Drawn by [`pareto_chart`]'s machinery, which the cooker's texture-quality chart
//!   can reuse (there higher PSNR is better: [`Better::Higher`]).
//!
//! A technique keeps one colour and marker in every chart of a report. A chart without a single
//! finite value to plot is not written; [`draw`] returns the files it wrote.

use std::collections::{BTreeSet, HashMap, HashSet};
use std::error::Error;
use std::ffi::OsString;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use shadelab_format::count;

use super::results::{AccuracyRow, BenchReport, Context, Row};

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/LICENSE-DejaVu.txt`): the PNGs' text.
static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// The font family every text style names (registered with plotters once, see [`font_ready`]).
const FAMILY: &str = "sans-serif";

/// Light counts spanning more than this ratio get a logarithmic axis.
const LOG_LIGHTS_SPAN: f64 = 16.0;
/// Times (or errors, fragment counts) spanning more than this ratio get a logarithmic axis.
const LOG_VALUES_SPAN: f64 = 20.0;

/// What the charts show beyond the report itself.
#[derive(Debug, Clone)]
pub struct ChartOptions {
    /// Light count of the stacked per-pass bar chart; `None`: the largest count swept.
    pub bar_lights: Option<u32>,
    /// Error measure on the accuracy chart's vertical axis.
    pub error: ErrorMeasure,
    /// Width and height of every chart: pixels of the PNG, user units of the SVG.
    pub size: (u32, u32),
}

impl Default for ChartOptions {
    fn default() -> Self {
        ChartOptions {
            bar_lights: None,
            error: ErrorMeasure::FlipMean,
            size: DEFAULT_SIZE,
        }
    }
}

/// Size of a chart unless [`ChartOptions::size`] says otherwise.
pub const DEFAULT_SIZE: (u32, u32) = (1024, 640);

/// Which error against the reference the accuracy chart plots.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ErrorMeasure {
    /// [`AccuracyRow::flip_mean`]: mean FLIP, 0 = identical.
    #[default]
    FlipMean,
    /// [`AccuracyRow::mean_abs`]: mean absolute error, 8-bit steps.
    MeanAbs,
    /// [`AccuracyRow::p99_abs`]: 99th-percentile absolute error, 8-bit steps.
    P99Abs,
}

impl ErrorMeasure {
    /// The measure of one row.
    pub fn of(self, row: &AccuracyRow) -> f64 {
        match self {
            ErrorMeasure::FlipMean => row.flip_mean,
            ErrorMeasure::MeanAbs => row.mean_abs,
            ErrorMeasure::P99Abs => row.p99_abs,
        }
    }

    /// Axis label, units included.
    pub fn label(self) -> &'static str {
        match self {
            ErrorMeasure::FlipMean => "mean FLIP error (0 = identical)",
            ErrorMeasure::MeanAbs => "mean absolute error (8-bit steps)",
            ErrorMeasure::P99Abs => "99th-percentile absolute error (8-bit steps)",
        }
    }
}

/// Why a chart could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot draw the chart: {cause}")]
pub struct ChartError {
    pub path: PathBuf,
    pub cause: String,
}

impl ChartError {
    fn new(path: &Path, cause: impl ToString) -> ChartError {
        ChartError {
            path: path.to_path_buf(),
            cause: cause.to_string(),
        }
    }
}

/// Which way a Pareto chart's vertical axis improves (its horizontal axis, a cost such as time,
/// is always better lower).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Better {
    /// Errors: lower is better.
    Lower,
    /// Quality figures such as PSNR: higher is better.
    Higher,
}

/// One point of a [`pareto_chart`]: `x` a cost (lower is better), `y` a quality or error.
#[derive(Debug, Clone, PartialEq)]
pub struct ParetoPoint {
    /// Written next to the point (small text).
    pub label: String,
    /// Points of one group share a colour and marker and one legend entry.
    pub group: String,
    pub x: f64,
    pub y: f64,
}

/// Draws every chart of `report` into `dir` (created if missing); returns the files written.
pub fn draw(
    report: &BenchReport,
    dir: &Path,
    options: &ChartOptions,
) -> Result<Vec<PathBuf>, ChartError> {
    std::fs::create_dir_all(dir).map_err(|e| ChartError::new(dir, e))?;
    let styles = Styles::of(report);
    let subtitle = adapter_line(&report.context);
    let mut written = Vec::new();
    let mut stems = HashSet::new();
    for scene in scenes(report) {
        let stem = unique(file_stem(scene), &mut stems);
        let rows: Vec<&Row> = report.rows.iter().filter(|r| r.scene == scene).collect();
        let accuracy: Vec<&AccuracyRow> = report
            .accuracy
            .iter()
            .filter(|r| r.scene == scene)
            .collect();
        let figures = [
            (
                "frame_time",
                frame_time_figure(scene, &subtitle, &rows, &styles),
            ),
            (
                "passes",
                passes_figure(scene, &subtitle, &rows, &styles, options.bar_lights),
            ),
            (
                "fragments",
                fragments_figure(scene, &subtitle, &rows, &styles),
            ),
            (
                "accuracy",
                accuracy_figure(scene, &subtitle, &accuracy, &styles, options.error),
            ),
        ];
        for (kind, figure) in figures {
            if let Some(figure) = figure {
                let path = dir.join(format!("{kind}_{stem}"));
                written.extend(write_figure(&path, options.size, &figure)?);
            }
        }
        // The cooker's texture quality levels: encode time against PSNR (higher is better).
        let points: Vec<ParetoPoint> = report
            .texture_quality
            .iter()
            .filter(|t| t.scene == scene && t.seconds.is_finite() && t.psnr_db_mean.is_finite())
            .map(|t| ParetoPoint {
                label: t.quality.clone(),
                group: format!("{} (BC7 / BC5)", count(t.textures, "texture", "textures")),
                x: t.seconds,
                y: t.psnr_db_mean,
            })
            .collect();
        if !points.is_empty() {
            written.extend(pareto_chart(
                &dir.join(format!("texture_quality_{stem}")),
                &format!(
                    "Texture encoding: quality level against encode time — {scene}\n{}",
                    cpu_line(&report.context)
                ),
                "encode time of every texture's mip chain, s",
                "mean PSNR against the source, dB",
                &points,
                Better::Higher,
            )?);
        }
    }
    Ok(written)
}

/// "cooker on N CPU threads" (the texture chart's machine line: encoding runs on the CPU).
fn cpu_line(c: &Context) -> String {
    format!(
        "cooker on {} CPU threads (intel_tex_2 / ISPC)",
        c.cpu_threads
    )
}

/// Draws `points` as an error-or-quality (`y`) against cost (`x`) scatter with its Pareto front
/// ([`pareto_front`]) as a step line, into `path_stem` + `.svg` and `.png` (the extensions are
/// appended, so a stem may contain dots). `title`'s first line is the title, further lines
/// (`\n`) small subtitles: name the adapter or machine there. Points of one
/// [`ParetoPoint::group`] share a colour and a legend entry. Returns the two files.
pub fn pareto_chart(
    path_stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    points: &[ParetoPoint],
    y_better: Better,
) -> Result<Vec<PathBuf>, ChartError> {
    let mut styles = Styles::default();
    for p in points {
        styles.technique(&p.group);
    }
    let lines: Vec<String> = title.lines().map(str::to_owned).collect();
    let figure = pareto_figure(lines, x_label, y_label, points, y_better, &styles)
        .ok_or_else(|| ChartError::new(path_stem, "no point with a finite x and y"))?;
    write_figure(path_stem, DEFAULT_SIZE, &figure)
}

/// Indices of the points of `points` no other point dominates, in increasing `x` (ties: the
/// better `y` first). A point dominates another when its `x` is no larger and its `y` no worse
/// (by `y_better`), one of them strictly; equal points do not dominate each other, so both are
/// kept. Points with a non-finite coordinate are never on the front and dominate nothing.
pub fn pareto_front(points: &[ParetoPoint], y_better: Better) -> Vec<usize> {
    let better = |a: f64, b: f64| match y_better {
        Better::Lower => a < b,
        Better::Higher => a > b,
    };
    let finite = |p: &ParetoPoint| p.x.is_finite() && p.y.is_finite();
    let dominates = |q: &ParetoPoint, p: &ParetoPoint| {
        q.x <= p.x && !better(p.y, q.y) && (q.x < p.x || better(q.y, p.y))
    };
    let mut front: Vec<usize> = (0..points.len())
        .filter(|&i| finite(&points[i]))
        .filter(|&i| !points.iter().any(|q| finite(q) && dominates(q, &points[i])))
        .collect();
    front.sort_by(|&a, &b| {
        let (p, q) = (&points[a], &points[b]);
        p.x.total_cmp(&q.x).then_with(|| match y_better {
            Better::Lower => p.y.total_cmp(&q.y),
            Better::Higher => q.y.total_cmp(&p.y),
        })
    });
    front
}

/// `name` with every character outside `[A-Za-z0-9._-]` replaced by `_` (`_` when empty).
pub fn file_stem(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "_".to_owned()
    } else {
        s
    }
}

/// `stem`, or `stem-2`, `stem-3`… when two scenes' names sanitise alike.
fn unique(stem: String, taken: &mut HashSet<String>) -> String {
    let mut candidate = stem.clone();
    let mut n = 2;
    while !taken.insert(candidate.clone()) {
        candidate = format!("{stem}-{n}");
        n += 1;
    }
    candidate
}

/// Scenes in the order the report first names them (rows, then accuracy rows).
fn scenes(report: &BenchReport) -> Vec<&str> {
    let mut seen = HashSet::new();
    report
        .rows
        .iter()
        .map(|r| r.scene.as_str())
        .chain(report.accuracy.iter().map(|r| r.scene.as_str()))
        .filter(|s| seen.insert(*s))
        .collect()
}

/// The subtitle every chart of a report carries: adapter, backend, driver, commit.
fn adapter_line(context: &Context) -> String {
    let adapter = if context.adapter.trim().is_empty() {
        "unknown adapter"
    } else {
        context.adapter.trim()
    };
    let mut line = format!("Adapter: {adapter}");
    for part in [&context.backend, &context.driver, &context.driver_info] {
        if !part.trim().is_empty() {
            line.push_str(", ");
            line.push_str(part.trim());
        }
    }
    if let Some(commit) = context.commit.as_deref().filter(|c| !c.is_empty()) {
        line.push_str(", commit ");
        line.push_str(commit);
    }
    line
}

// ---------------------------------------------------------------------------------------------
// Colours and markers

/// Marker shapes, cycled through per technique so lines stay apart in grey print.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Marker {
    Circle,
    Triangle,
    Square,
    Diamond,
    Cross,
}

const MARKERS: [Marker; 5] = [
    Marker::Circle,
    Marker::Triangle,
    Marker::Square,
    Marker::Diamond,
    Marker::Cross,
];

/// Techniques: Tableau 10.
const TECHNIQUE_COLOURS: [RGBColor; 10] = [
    RGBColor(0x4e, 0x79, 0xa7),
    RGBColor(0xf2, 0x8e, 0x2b),
    RGBColor(0xe1, 0x57, 0x59),
    RGBColor(0x59, 0xa1, 0x4f),
    RGBColor(0xb0, 0x7a, 0xa1),
    RGBColor(0x76, 0xb7, 0xb2),
    RGBColor(0xed, 0xc9, 0x48),
    RGBColor(0xff, 0x9d, 0xa7),
    RGBColor(0x9c, 0x75, 0x5f),
    RGBColor(0xba, 0xb0, 0xac),
];

/// Passes: ColorBrewer Set2 then Dark2, apart from the technique colours.
const PASS_COLOURS: [RGBColor; 12] = [
    RGBColor(0x66, 0xc2, 0xa5),
    RGBColor(0xfc, 0x8d, 0x62),
    RGBColor(0x8d, 0xa0, 0xcb),
    RGBColor(0xe7, 0x8a, 0xc3),
    RGBColor(0xa6, 0xd8, 0x54),
    RGBColor(0xff, 0xd9, 0x2f),
    RGBColor(0xe5, 0xc4, 0x94),
    RGBColor(0x1b, 0x9e, 0x77),
    RGBColor(0xd9, 0x5f, 0x02),
    RGBColor(0x75, 0x70, 0xb3),
    RGBColor(0x66, 0xa6, 0x1e),
    RGBColor(0xa6, 0x76, 0x1d),
];

/// A colour for index `i` of `palette`, and past its end evenly spread hues.
fn colour(palette: &[RGBColor], i: usize) -> RGBColor {
    if let Some(&c) = palette.get(i) {
        return c;
    }
    let hue = (i as f64 * 0.618_033_988_75).fract();
    let (r, g, b) = HSLColor(hue, 0.55, 0.45).rgb();
    RGBColor(r, g, b)
}

/// The colour and marker of each technique and the colour of each pass, fixed per report.
#[derive(Debug, Default)]
struct Styles {
    techniques: HashMap<String, (RGBColor, Marker)>,
    passes: HashMap<String, RGBColor>,
}

impl Styles {
    fn of(report: &BenchReport) -> Styles {
        let mut styles = Styles::default();
        let names = report.rows.iter().map(|r| &r.technique);
        for t in names.chain(report.accuracy.iter().map(|r| &r.technique)) {
            styles.technique(t);
        }
        for p in report.rows.iter().flat_map(|r| &r.passes) {
            let n = styles.passes.len();
            styles
                .passes
                .entry(p.name.clone())
                .or_insert_with(|| colour(&PASS_COLOURS, n));
        }
        styles
    }

    /// The style of `name`, assigned on first sight.
    fn technique(&mut self, name: &str) -> (RGBColor, Marker) {
        let n = self.techniques.len();
        *self
            .techniques
            .entry(name.to_owned())
            .or_insert_with(|| (colour(&TECHNIQUE_COLOURS, n), MARKERS[n % MARKERS.len()]))
    }

    fn get(&self, name: &str) -> (RGBColor, Marker) {
        self.techniques
            .get(name)
            .copied()
            .unwrap_or((RGBColor(0x55, 0x55, 0x55), Marker::Circle))
    }

    fn pass(&self, name: &str) -> RGBColor {
        self.passes
            .get(name)
            .copied()
            .unwrap_or(RGBColor(0x99, 0x99, 0x99))
    }
}

/// Technique names in first-seen order.
fn techniques<'a>(names: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut seen = HashSet::new();
    names.filter(|n| seen.insert(*n)).collect()
}

// ---------------------------------------------------------------------------------------------
// Axes

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scale {
    Linear,
    /// Plotted as log₂ (light counts).
    Log2,
    /// Plotted as log₁₀.
    Log10,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum TickFormat {
    /// `0.25`, `12`, `1500`.
    Plain,
    /// `1.5k`, `2M`.
    Si,
}

/// One axis in plotted space (logarithms for a log scale): range, ticks and their labels.
#[derive(Debug, Clone)]
struct Axis {
    scale: Scale,
    lo: f64,
    hi: f64,
    major: Vec<f64>,
    minor: Vec<f64>,
    format: TickFormat,
    /// Tick labels of a categorical axis (tick `i` at `i`).
    categories: Vec<String>,
}

/// How an axis is fitted to its values.
#[derive(Debug, Clone, Copy)]
struct Fit {
    /// Log scale (of this base) when all values are positive and span more than `log_span`×.
    log_base: f64,
    log_span: f64,
    /// A linear axis starts at zero.
    include_zero: bool,
    /// Ticks at the values themselves when there are at most this many distinct ones.
    ticks_at_values: usize,
    format: TickFormat,
}

impl Fit {
    const LIGHTS: Fit = Fit {
        log_base: 2.0,
        log_span: LOG_LIGHTS_SPAN,
        include_zero: false,
        ticks_at_values: 12,
        format: TickFormat::Plain,
    };
    const TIME: Fit = Fit {
        log_base: 10.0,
        log_span: LOG_VALUES_SPAN,
        include_zero: true,
        ticks_at_values: 0,
        format: TickFormat::Plain,
    };
}

impl Axis {
    /// An axis for `values` (non-finite ones ignored); `decide` are the values whose span
    /// chooses the scale (medians, not their percentiles).
    fn fit(values: &[f64], decide: &[f64], fit: Fit) -> Axis {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let decide: Vec<f64> = decide.iter().copied().filter(|v| v.is_finite()).collect();
        let (dmin, dmax) = min_max(&decide);
        let log = !decide.is_empty() && dmin > 0.0 && dmax / dmin > fit.log_span;
        if log {
            let positive: Vec<f64> = finite.iter().copied().filter(|&v| v > 0.0).collect();
            Axis::log(&positive, fit)
        } else {
            Axis::linear(&finite, fit)
        }
    }

    fn linear(values: &[f64], fit: Fit) -> Axis {
        let (mut lo, mut hi) = if values.is_empty() {
            (0.0, 1.0)
        } else {
            min_max(values)
        };
        if fit.include_zero {
            lo = lo.min(0.0);
            hi = hi.max(0.0);
        }
        if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
            let pad = if hi == 0.0 { 1.0 } else { hi.abs() * 0.25 };
            if fit.include_zero && lo == 0.0 {
                hi += pad;
            } else {
                lo -= pad;
                hi += pad;
            }
        }
        let pad = 0.06 * (hi - lo);
        if !(fit.include_zero && lo == 0.0) {
            lo -= pad;
        }
        hi += pad;
        let major = match distinct_ticks(values, fit.ticks_at_values) {
            Some(ticks) => ticks,
            None => {
                let step = nice_step((hi - lo) / 7.0);
                let first = (lo / step).ceil() as i64;
                let last = (hi / step).floor() as i64;
                (first..=last.max(first))
                    .map(|k| k as f64 * step)
                    .filter(|v| *v >= lo && *v <= hi)
                    .collect()
            }
        };
        Axis {
            scale: Scale::Linear,
            lo,
            hi,
            major,
            minor: Vec::new(),
            format: fit.format,
            categories: Vec::new(),
        }
    }

    fn log(values: &[f64], fit: Fit) -> Axis {
        let (scale, base) = if fit.log_base == 2.0 {
            (Scale::Log2, 2.0_f64)
        } else {
            (Scale::Log10, 10.0_f64)
        };
        let (min, max) = min_max(values);
        let (tlo, thi) = (min.log(base), max.log(base));
        let pad = 0.05 * (thi - tlo).max(0.5);
        let (lo, hi) = (tlo - pad, thi + pad);
        let mut major = Vec::new();
        let mut minor = Vec::new();
        if let Some(ticks) = distinct_ticks(values, fit.ticks_at_values) {
            major = ticks.iter().map(|v| v.log(base)).collect();
        } else if scale == Scale::Log2 {
            let (first, last) = (lo.ceil() as i64, hi.floor() as i64);
            let step = ((last - first) / 12 + 1).max(1) as usize;
            major = (first..=last).step_by(step).map(|k| k as f64).collect();
        } else {
            let few_decades = thi - tlo < 2.5;
            for k in (lo.floor() as i64)..=(hi.ceil() as i64) {
                for m in 1..=9 {
                    let t = (f64::from(m) * 10f64.powi(k as i32)).log10();
                    if t < lo || t > hi {
                        continue;
                    }
                    if m == 1 || (few_decades && (m == 2 || m == 5)) {
                        major.push(t);
                    } else {
                        minor.push(t);
                    }
                }
            }
        }
        Axis {
            scale,
            lo,
            hi,
            major,
            minor,
            format: fit.format,
            categories: Vec::new(),
        }
    }

    /// A categorical axis: `names[i]` at `i`.
    fn categories(names: Vec<String>) -> Axis {
        Axis {
            scale: Scale::Linear,
            lo: -0.5,
            hi: names.len().max(1) as f64 - 0.5,
            major: (0..names.len()).map(|i| i as f64).collect(),
            minor: Vec::new(),
            format: TickFormat::Plain,
            categories: names,
        }
    }

    /// `v` in plotted space; `None` when it cannot be plotted (non-finite, or ≤ 0 on a log axis).
    fn to_plot(&self, v: f64) -> Option<f64> {
        let t = match self.scale {
            Scale::Linear => v,
            _ if v <= 0.0 => return None,
            Scale::Log2 => v.log2(),
            Scale::Log10 => v.log10(),
        };
        t.is_finite().then_some(t)
    }

    /// As [`Axis::to_plot`], but values off a log axis's bottom go to its bottom.
    fn to_plot_clamped(&self, v: f64) -> Option<f64> {
        if !v.is_finite() {
            return None;
        }
        Some(self.to_plot(v).unwrap_or(self.lo).max(self.lo))
    }

    fn value_at(&self, t: f64) -> f64 {
        match self.scale {
            Scale::Linear => t,
            Scale::Log2 => t.exp2(),
            Scale::Log10 => 10f64.powf(t),
        }
    }

    fn label(&self, t: f64) -> String {
        if !self.categories.is_empty() {
            let i = t.round();
            return if i >= 0.0 && (i as usize) < self.categories.len() {
                self.categories[i as usize].clone()
            } else {
                String::new()
            };
        }
        let v = self.value_at(t);
        match self.format {
            TickFormat::Plain => number(v),
            TickFormat::Si => si(v),
        }
    }

    fn is_log(&self) -> bool {
        self.scale != Scale::Linear
    }

    fn range(&self) -> Ticked {
        Ticked {
            lo: self.lo,
            hi: self.hi,
            major: self.major.clone(),
            minor: self.minor.clone(),
        }
    }
}

/// A linear plotters coordinate with the [`Axis`]'s own ticks (bold grid lines and labels at
/// `major`, light grid lines at `minor`).
#[derive(Debug, Clone)]
struct Ticked {
    lo: f64,
    hi: f64,
    major: Vec<f64>,
    minor: Vec<f64>,
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let span = self.hi - self.lo;
        let t = (*value - self.lo) / span;
        if span <= 0.0 || !t.is_finite() {
            return (limit.0 + limit.1) / 2;
        }
        // Far off-range values are clamped so pixel arithmetic cannot overflow.
        let t = t.clamp(-4.0, 5.0);
        limit.0 + (f64::from(limit.1 - limit.0) * t + 1e-3).floor() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

fn min_max(values: &[f64]) -> (f64, f64) {
    values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        })
}

/// The distinct values themselves as ticks, when there are 1..=`max` of them.
fn distinct_ticks(values: &[f64], max: usize) -> Option<Vec<f64>> {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(f64::total_cmp);
    v.dedup();
    (!v.is_empty() && v.len() <= max).then_some(v)
}

/// 1, 2 or 5 × 10ᵏ, at least `raw`.
fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let magnitude = 10f64.powf(raw.log10().floor());
    let m = raw / magnitude;
    let nice = if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * magnitude
}

/// Three significant digits, trailing zeros dropped: `0.05`, `12.5`, `1500`.
fn number(v: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    if v.abs() < 1e-12 {
        return "0".to_owned();
    }
    let magnitude = v.abs().log10().floor() as i32;
    let decimals = (2 - magnitude).clamp(0, 12) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// [`number`] with k, M, G suffixes.
fn si(v: f64) -> String {
    let a = v.abs();
    if a >= 1e9 {
        format!("{}G", number(v / 1e9))
    } else if a >= 1e6 {
        format!("{}M", number(v / 1e6))
    } else if a >= 1e3 {
        format!("{}k", number(v / 1e3))
    } else {
        number(v)
    }
}

/// An axis description with "(log scale)" appended when it is one.
fn describe(desc: &str, axis: &Axis) -> String {
    if axis.is_log() {
        format!("{desc}, log scale")
    } else {
        desc.to_owned()
    }
}

// ---------------------------------------------------------------------------------------------
// Figures as data

/// What the legend shows next to an entry's label.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Glyph {
    /// A line with a marker (a technique's series).
    Line(Marker),
    /// A marker alone (a scatter group).
    Point(Marker),
    /// A filled square (a bar segment).
    Swatch,
    /// A thick short line (a median tick, a front).
    Stroke,
}

#[derive(Debug, Clone)]
struct LegendEntry {
    label: String,
    colour: RGBColor,
    glyph: Glyph,
}

/// Something drawn in the plot, in plotted coordinates.
#[derive(Debug, Clone)]
enum Layer {
    /// Filled between `upper` (left to right) and `lower` (left to right).
    Band {
        colour: RGBColor,
        upper: Vec<(f64, f64)>,
        lower: Vec<(f64, f64)>,
    },
    Line {
        colour: RGBColor,
        points: Vec<(f64, f64)>,
        width: u32,
    },
    Markers {
        colour: RGBColor,
        marker: Marker,
        points: Vec<(f64, f64)>,
    },
    /// Unfilled rings around points (the Pareto front's members).
    Rings {
        colour: RGBColor,
        points: Vec<(f64, f64)>,
    },
    /// Vertical error bars: (x, low, middle, high).
    ErrorBars {
        colour: RGBColor,
        bars: Vec<(f64, f64, f64, f64)>,
    },
    /// Filled rectangles with a white outline: (corner, opposite corner).
    Rects {
        colour: RGBColor,
        rects: Vec<((f64, f64), (f64, f64))>,
    },
    /// Text at a point, `dx`/`dy` pixels off it, anchored by `pos`.
    Labels {
        texts: Vec<((f64, f64), String)>,
        size: f64,
        offset: (i32, i32),
        anchor: Anchor,
    },
}

/// Where a label sits against its point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Anchor {
    /// Centred above it.
    Above,
    /// Up and to the right.
    AboveRight,
}

impl Anchor {
    fn pos(self) -> Pos {
        match self {
            Anchor::Above => Pos::new(HPos::Center, VPos::Bottom),
            Anchor::AboveRight => Pos::new(HPos::Left, VPos::Bottom),
        }
    }
}

/// One chart, ready to draw on any backend.
#[derive(Debug, Clone)]
struct Figure {
    /// Title, then subtitles.
    title: Vec<String>,
    x: Axis,
    y: Axis,
    x_desc: String,
    y_desc: String,
    layers: Vec<Layer>,
    legend: Vec<LegendEntry>,
}

/// One technique's points: (lights, median, p5, p95) in data space, sorted by lights.
type Series = Vec<(f64, f64, f64, f64)>;

/// `frame_time_<scene>`; `None` when no row has a finite light count and median.
fn frame_time_figure(
    scene: &str,
    subtitle: &str,
    rows: &[&Row],
    styles: &Styles,
) -> Option<Figure> {
    let names = techniques(rows.iter().map(|r| r.technique.as_str()));
    let series: Vec<(&str, Series)> = names
        .iter()
        .map(|&t| {
            let mut s: Series = rows
                .iter()
                .filter(|r| r.technique == t)
                .map(|r| {
                    let g = r.gpu_ms;
                    (f64::from(r.lights), g.median, g.p5, g.p95)
                })
                .filter(|p| p.1.is_finite())
                .collect();
            s.sort_by(|a, b| a.0.total_cmp(&b.0));
            (t, s)
        })
        .filter(|(_, s)| !s.is_empty())
        .collect();
    if series.is_empty() {
        return None;
    }
    let all = || series.iter().flat_map(|(_, s)| s.iter());
    let lights: Vec<f64> = all().map(|p| p.0).collect();
    let medians: Vec<f64> = all().map(|p| p.1).collect();
    let extent: Vec<f64> = all().flat_map(|p| [p.1, p.2, p.3]).collect();
    let x = Axis::fit(&lights, &lights, Fit::LIGHTS);
    let y = Axis::fit(&extent, &medians, Fit::TIME);
    let mut layers = Vec::new();
    let mut legend = Vec::new();
    for (t, s) in &series {
        let (colour, marker) = styles.get(t);
        let points: Vec<(f64, f64)> = s
            .iter()
            .filter_map(|p| Some((x.to_plot(p.0)?, y.to_plot(p.1)?)))
            .collect();
        let spread: Vec<(f64, f64, f64, f64)> = s
            .iter()
            .filter(|p| p.2.is_finite() && p.3.is_finite())
            .filter_map(|p| {
                Some((
                    x.to_plot(p.0)?,
                    y.to_plot_clamped(p.2.min(p.1))?,
                    y.to_plot(p.1)?,
                    y.to_plot_clamped(p.3.max(p.1))?,
                ))
            })
            .collect();
        if spread.len() >= 2 {
            layers.insert(
                0,
                Layer::Band {
                    colour,
                    upper: spread.iter().map(|b| (b.0, b.3)).collect(),
                    lower: spread.iter().map(|b| (b.0, b.1)).collect(),
                },
            );
        } else if !spread.is_empty() {
            layers.push(Layer::ErrorBars {
                colour,
                bars: spread,
            });
        }
        layers.push(Layer::Line {
            colour,
            points: points.clone(),
            width: 2,
        });
        layers.push(Layer::Markers {
            colour,
            marker,
            points,
        });
        legend.push(LegendEntry {
            label: (*t).to_owned(),
            colour,
            glyph: Glyph::Line(marker),
        });
    }
    Some(Figure {
        title: vec![format!("GPU frame time — {scene}"), subtitle.to_owned()],
        x_desc: describe("lights", &x),
        y_desc: describe("GPU time per frame, ms (median; band: p5–p95)", &y),
        x,
        y,
        layers,
        legend,
    })
}

/// The row of each technique closest to `lights` (equal distance: the larger count).
fn rows_at<'a>(rows: &[&'a Row], lights: u32) -> Vec<&'a Row> {
    let names = techniques(rows.iter().map(|r| r.technique.as_str()));
    names
        .iter()
        .filter_map(|&t| {
            rows.iter()
                .filter(|r| r.technique == t)
                .min_by_key(|r| (r.lights.abs_diff(lights), std::cmp::Reverse(r.lights)))
                .copied()
        })
        .collect()
}

/// The bar charts' light count: `requested`, else the largest count of `rows`.
fn bar_count(rows: &[&Row], requested: Option<u32>) -> Option<u32> {
    requested.or_else(|| rows.iter().map(|r| r.lights).max())
}

/// A technique's bar label, naming its light count when it is not the chart's.
fn bar_label(row: &Row, lights: u32) -> String {
    if row.lights == lights {
        row.technique.clone()
    } else {
        format!(
            "{} ({})",
            row.technique,
            count(row.lights, "light", "lights")
        )
    }
}

/// `passes_<scene>`; `None` when no chosen row has a pass with a positive time.
fn passes_figure(
    scene: &str,
    subtitle: &str,
    rows: &[&Row],
    styles: &Styles,
    requested: Option<u32>,
) -> Option<Figure> {
    let lights = bar_count(rows, requested)?;
    let chosen = rows_at(rows, lights);
    let timed = |r: &Row| r.passes.iter().any(|p| p.gpu_ms.median > 0.0);
    if !chosen.iter().any(|r| timed(r)) {
        return None;
    }
    // (pass name, technique index, bottom, top) and each bar's total.
    let mut segments: Vec<(&str, f64, f64, f64)> = Vec::new();
    let mut totals = Vec::new();
    let mut frame = Vec::new();
    for (i, r) in chosen.iter().enumerate() {
        let mut top = 0.0;
        for p in &r.passes {
            let ms = p.gpu_ms.median;
            if ms.is_finite() && ms > 0.0 {
                segments.push((&p.name, i as f64, top, top + ms));
                top += ms;
            }
        }
        totals.push((i as f64, top));
        frame.push((i as f64, r.gpu_ms.median));
    }
    let values: Vec<f64> = totals
        .iter()
        .chain(&frame)
        .map(|t| t.1)
        .chain([0.0])
        .collect();
    let y = Axis::linear(
        &values
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .collect::<Vec<_>>(),
        Fit::TIME,
    );
    let x = Axis::categories(chosen.iter().map(|r| bar_label(r, lights)).collect());
    let mut pass_names: Vec<&str> = Vec::new();
    for s in &segments {
        if !pass_names.contains(&s.0) {
            pass_names.push(s.0);
        }
    }
    let half = 0.3;
    let mut layers = Vec::new();
    let mut legend = Vec::new();
    for name in &pass_names {
        let colour = styles.pass(name);
        layers.push(Layer::Rects {
            colour,
            rects: segments
                .iter()
                .filter(|s| s.0 == *name)
                .map(|s| ((s.1 - half, s.2), (s.1 + half, s.3)))
                .collect(),
        });
        legend.push(LegendEntry {
            label: (*name).to_owned(),
            colour,
            glyph: Glyph::Swatch,
        });
    }
    let ink = RGBColor(0x22, 0x22, 0x22);
    let ticks: Vec<_> = frame.iter().filter(|f| f.1.is_finite()).collect();
    for f in &ticks {
        layers.push(Layer::Line {
            colour: ink,
            points: vec![(f.0 - half - 0.05, f.1), (f.0 + half + 0.05, f.1)],
            width: 3,
        });
    }
    if !ticks.is_empty() {
        legend.push(LegendEntry {
            label: "frame (median)".to_owned(),
            colour: ink,
            glyph: Glyph::Stroke,
        });
    }
    layers.push(Layer::Labels {
        // Above the bar, or above the frame's tick where that is higher.
        texts: totals
            .iter()
            .zip(&frame)
            .filter(|(t, _)| t.1 > 0.0)
            .map(|(t, f)| ((t.0, t.1.max(f.1)), format!("{} ms", number(t.1))))
            .collect(),
        size: 14.0,
        offset: (0, -6),
        anchor: Anchor::Above,
    });
    Some(Figure {
        title: vec![
            format!(
                "GPU time per pass at {} — {scene}",
                count(lights, "light", "lights")
            ),
            subtitle.to_owned(),
        ],
        x_desc: "technique".to_owned(),
        y_desc: "GPU time per frame, ms (median per pass)".to_owned(),
        x,
        y,
        layers,
        legend,
    })
}

/// `fragments_<scene>`; `None` when no row has a fragment count.
fn fragments_figure(scene: &str, subtitle: &str, rows: &[&Row], styles: &Styles) -> Option<Figure> {
    let counted: Vec<&Row> = rows
        .iter()
        .copied()
        .filter(|r| r.fragments_shaded.is_some())
        .collect();
    if counted.is_empty() {
        return None;
    }
    let names = techniques(counted.iter().map(|r| r.technique.as_str()));
    let fragments = |r: &Row| r.fragments_shaded.unwrap_or(0) as f64;
    let fit = Fit {
        format: TickFormat::Si,
        ..Fit::TIME
    };
    let distinct: BTreeSet<u32> = counted.iter().map(|r| r.lights).collect();
    let mut layers = Vec::new();
    let mut legend = Vec::new();
    if distinct.len() == 1 {
        let lights = counted[0].lights;
        let chosen = rows_at(&counted, lights);
        let values: Vec<f64> = chosen.iter().map(|r| fragments(r)).collect();
        let y = Axis::linear(&values, fit);
        let x = Axis::categories(chosen.iter().map(|r| r.technique.clone()).collect());
        for (i, r) in chosen.iter().enumerate() {
            let (colour, _) = styles.get(&r.technique);
            let i = i as f64;
            layers.push(Layer::Rects {
                colour,
                rects: vec![((i - 0.3, 0.0), (i + 0.3, fragments(r)))],
            });
        }
        layers.push(Layer::Labels {
            texts: chosen
                .iter()
                .enumerate()
                .map(|(i, r)| ((i as f64, fragments(r)), si(fragments(r))))
                .collect(),
            size: 14.0,
            offset: (0, -6),
            anchor: Anchor::Above,
        });
        return Some(Figure {
            title: vec![
                format!(
                    "Fragments shaded at {} — {scene}",
                    count(lights, "light", "lights")
                ),
                subtitle.to_owned(),
            ],
            x_desc: "technique".to_owned(),
            y_desc: "fragment shader invocations per frame".to_owned(),
            x,
            y,
            layers,
            legend,
        });
    }
    let lights: Vec<f64> = counted.iter().map(|r| f64::from(r.lights)).collect();
    let values: Vec<f64> = counted.iter().map(|r| fragments(r)).collect();
    let x = Axis::fit(&lights, &lights, Fit::LIGHTS);
    let y = Axis::fit(&values, &values, fit);
    for t in &names {
        let (colour, marker) = styles.get(t);
        let mut points: Vec<(f64, f64)> = counted
            .iter()
            .filter(|r| r.technique == *t)
            .filter_map(|r| Some((x.to_plot(f64::from(r.lights))?, y.to_plot(fragments(r))?)))
            .collect();
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        layers.push(Layer::Line {
            colour,
            points: points.clone(),
            width: 2,
        });
        layers.push(Layer::Markers {
            colour,
            marker,
            points,
        });
        legend.push(LegendEntry {
            label: (*t).to_owned(),
            colour,
            glyph: Glyph::Line(marker),
        });
    }
    Some(Figure {
        title: vec![format!("Fragments shaded — {scene}"), subtitle.to_owned()],
        x_desc: describe("lights", &x),
        y_desc: describe("fragment shader invocations per frame", &y),
        x,
        y,
        layers,
        legend,
    })
}

/// `accuracy_<scene>`; `None` without a row with a finite time and error.
fn accuracy_figure(
    scene: &str,
    subtitle: &str,
    rows: &[&AccuracyRow],
    styles: &Styles,
    measure: ErrorMeasure,
) -> Option<Figure> {
    let points: Vec<ParetoPoint> = rows
        .iter()
        .map(|r| ParetoPoint {
            label: format!("{} {}", r.technique, r.setting),
            group: r.technique.clone(),
            x: r.gpu_ms.median,
            y: measure.of(r),
        })
        .collect();
    let counts: BTreeSet<u32> = rows.iter().map(|r| r.lights).collect();
    let at = match (counts.len(), counts.first()) {
        (1, Some(&n)) => format!(" at {}", count(n, "light", "lights")),
        _ => String::new(),
    };
    pareto_figure(
        vec![
            format!("Error against GPU time{at} — {scene}"),
            subtitle.to_owned(),
        ],
        "GPU time per frame, ms (median)",
        measure.label(),
        &points,
        Better::Lower,
        styles,
    )
}

/// The figure of [`pareto_chart`]; `None` when no point has a finite x and y.
fn pareto_figure(
    title: Vec<String>,
    x_label: &str,
    y_label: &str,
    points: &[ParetoPoint],
    y_better: Better,
    styles: &Styles,
) -> Option<Figure> {
    let finite: Vec<&ParetoPoint> = points
        .iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
        .collect();
    if finite.is_empty() {
        return None;
    }
    let xs: Vec<f64> = finite.iter().map(|p| p.x).collect();
    let ys: Vec<f64> = finite.iter().map(|p| p.y).collect();
    let scatter = Fit {
        include_zero: false,
        ..Fit::TIME
    };
    let x = Axis::fit(&xs, &xs, scatter);
    let y = Axis::fit(&ys, &ys, scatter);
    let plot = |p: &ParetoPoint| Some((x.to_plot(p.x)?, y.to_plot(p.y)?));
    let mut layers = Vec::new();
    let mut legend = Vec::new();
    let ink = RGBColor(0x33, 0x33, 0x33);
    let front = pareto_front(points, y_better);
    let front_points: Vec<(f64, f64)> = front.iter().filter_map(|&i| plot(&points[i])).collect();
    let mut step = Vec::new();
    for (i, &(px, py)) in front_points.iter().enumerate() {
        if i > 0 {
            step.push((px, front_points[i - 1].1));
        }
        step.push((px, py));
    }
    if step.len() >= 2 {
        layers.push(Layer::Line {
            colour: ink,
            points: step,
            width: 2,
        });
    }
    for g in techniques(points.iter().map(|p| p.group.as_str())) {
        let (colour, marker) = styles.get(g);
        let mine: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.group == g)
            .filter_map(plot)
            .collect();
        if mine.is_empty() {
            continue;
        }
        layers.push(Layer::Markers {
            colour,
            marker,
            points: mine,
        });
        legend.push(LegendEntry {
            label: g.to_owned(),
            colour,
            glyph: Glyph::Point(marker),
        });
    }
    layers.push(Layer::Rings {
        colour: ink,
        points: front_points,
    });
    legend.push(LegendEntry {
        label: match y_better {
            Better::Lower => "Pareto front (lower is better)",
            Better::Higher => "Pareto front (higher is better)",
        }
        .to_owned(),
        colour: ink,
        glyph: Glyph::Stroke,
    });
    layers.push(Layer::Labels {
        texts: points
            .iter()
            .filter_map(|p| Some((plot(p)?, p.label.clone())))
            .collect(),
        size: 12.0,
        offset: (8, -4),
        anchor: Anchor::AboveRight,
    });
    Some(Figure {
        title,
        x_desc: describe(x_label, &x),
        y_desc: describe(y_label, &y),
        x,
        y,
        layers,
        legend,
    })
}

// ---------------------------------------------------------------------------------------------
// Drawing

type DrawResult = Result<(), Box<dyn Error>>;

/// Registers the embedded font with plotters, once; whether it could.
fn font_ready() -> bool {
    static READY: OnceLock<bool> = OnceLock::new();
    *READY.get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok())
}

/// `stem` with `.ext` appended (not replacing anything after a dot in the stem).
fn with_extension(stem: &Path, ext: &str) -> PathBuf {
    let mut s = OsString::from(stem.as_os_str());
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Writes `figure` as `stem.svg` and `stem.png`; returns both paths.
fn write_figure(
    stem: &Path,
    size: (u32, u32),
    figure: &Figure,
) -> Result<Vec<PathBuf>, ChartError> {
    let svg = with_extension(stem, "svg");
    let png = with_extension(stem, "png");
    if size.0 < 320 || size.1 < 200 || size.0 > 16384 || size.1 > 16384 {
        return Err(ChartError::new(
            &svg,
            format!("size {}×{} outside 320×200..16384²", size.0, size.1),
        ));
    }
    if !font_ready() {
        return Err(ChartError::new(&svg, "the embedded font cannot be read"));
    }

    let mut text = String::new();
    guarded(&svg, || {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        render(&root, figure)?;
        root.present()?;
        Ok(())
    })?;
    std::fs::write(&svg, text).map_err(|e| ChartError::new(&svg, e))?;

    let mut pixels = vec![0u8; size.0 as usize * size.1 as usize * 3];
    guarded(&png, || {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        render(&root, figure)?;
        root.present()?;
        Ok(())
    })?;
    let image = image::RgbImage::from_raw(size.0, size.1, pixels)
        .ok_or_else(|| ChartError::new(&png, "pixel buffer of the wrong size"))?;
    image
        .save_with_format(&png, image::ImageFormat::Png)
        .map_err(|e| ChartError::new(&png, e))?;
    Ok(vec![svg, png])
}

/// Runs `f`, turning its error, or a panic inside plotters, into a [`ChartError`] for `path`.
fn guarded(path: &Path, f: impl FnOnce() -> DrawResult) -> Result<(), ChartError> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(ChartError::new(path, e)),
        Err(panic) => {
            let why = panic
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown cause".to_owned());
            Err(ChartError::new(path, format!("panicked: {why}")))
        }
    }
}

const INK: RGBColor = RGBColor(0x22, 0x22, 0x22);
const MUTED: RGBColor = RGBColor(0x55, 0x55, 0x55);

fn font(size: f64) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&INK)
}

/// `text` cut short with `…` to fit `width` pixels in `style`.
fn fit_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    style: &TextStyle<'_>,
    width: u32,
) -> String {
    let fits = |s: &str| {
        area.estimate_text_size(s, style)
            .map(|(w, _)| w <= width)
            .unwrap_or(true)
    };
    if fits(text) {
        return text.to_owned();
    }
    let chars: Vec<char> = text.chars().collect();
    let (mut lo, mut hi) = (0, chars.len());
    while lo < hi {
        let mid = (lo + hi).div_ceil(2);
        let candidate: String = chars[..mid].iter().collect::<String>() + "…";
        if fits(&candidate) {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    chars[..lo].iter().collect::<String>() + "…"
}

/// Markers `size` pixels across at `points` of `area` (a chart's plotting area, or a plain area
/// in pixels).
fn draw_markers<DB: DrawingBackend, CT: CoordTranslate>(
    area: &DrawingArea<DB, CT>,
    marker: Marker,
    points: &[CT::From],
    colour: RGBColor,
    size: i32,
) -> DrawResult
where
    DB::ErrorType: 'static,
    CT::From: Clone + 'static,
{
    let r = size / 2;
    let fill = colour.filled();
    let edge = WHITE.stroke_width(1);
    for p in points {
        let at = || EmptyElement::at(p.clone());
        match marker {
            Marker::Circle => {
                area.draw(&(at() + Circle::new((0, 0), r, fill)))?;
                area.draw(&(at() + Circle::new((0, 0), r, edge)))?;
            }
            Marker::Triangle => area.draw(&(at() + TriangleMarker::new((0, 0), r + 1, fill)))?,
            Marker::Square => {
                let corners = [(-r + 1, -r + 1), (r - 1, r - 1)];
                area.draw(&(at() + Rectangle::new(corners, fill)))?;
                area.draw(&(at() + Rectangle::new(corners, edge)))?;
            }
            Marker::Diamond => {
                let q = r + 1;
                let outline = vec![(0, -q), (q, 0), (0, q), (-q, 0)];
                area.draw(&(at() + Polygon::new(outline, fill)))?;
            }
            Marker::Cross => {
                area.draw(&(at() + Cross::new((0, 0), r, colour.stroke_width(3))))?;
            }
        }
    }
    Ok(())
}

/// Draws `figure` on `root`: title, plot, and the legend in a strip on the right.
fn render<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, figure: &Figure) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (width, height) = root.dim_in_pixel();

    // Title and subtitles.
    let mut y = 14;
    for (i, line) in figure.title.iter().enumerate() {
        let style = if i == 0 {
            font(22.0)
        } else {
            font(15.0).color(&MUTED)
        };
        let line = fit_text(root, line, &style, width.saturating_sub(48));
        root.draw(&Text::new(line, (24, y), style))?;
        y += if i == 0 { 32 } else { 22 };
    }
    let (_, body) = root.split_vertically(y + 4);

    // The legend's strip, as wide as its longest label needs (within limits).
    let legend_style = font(15.0);
    let label_width = figure
        .legend
        .iter()
        .filter_map(|e| body.estimate_text_size(&e.label, &legend_style).ok())
        .map(|(w, _)| w)
        .max()
        .unwrap_or(0);
    let legend_width = if figure.legend.is_empty() {
        0
    } else {
        (label_width + 64).clamp(150, width / 3)
    };
    let (plot, legend) = body.split_horizontally(width - legend_width);

    let mut chart = ChartBuilder::on(&plot)
        .margin_top(8)
        .margin_bottom(12)
        .margin_left(16)
        .margin_right(20)
        .x_label_area_size(56)
        .y_label_area_size(84)
        .build_cartesian_2d(figure.x.range(), figure.y.range())?;
    let x_fmt = |v: &f64| figure.x.label(*v);
    let y_fmt = |v: &f64| figure.y.label(*v);
    let mut mesh = chart.configure_mesh();
    mesh.bold_line_style(RGBColor(0xd8, 0xd8, 0xd8))
        .light_line_style(RGBColor(0xee, 0xee, 0xee))
        .axis_style(MUTED)
        .label_style(font(14.0))
        .axis_desc_style(font(16.0))
        .x_desc(figure.x_desc.as_str())
        .y_desc(figure.y_desc.as_str())
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt);
    if !figure.x.categories.is_empty() {
        // No vertical grid lines through bars.
        mesh.disable_x_mesh();
    }
    mesh.draw()?;

    for layer in &figure.layers {
        match layer {
            Layer::Band {
                colour,
                upper,
                lower,
            } => {
                let outline: Vec<(f64, f64)> =
                    upper.iter().chain(lower.iter().rev()).copied().collect();
                chart.draw_series(std::iter::once(Polygon::new(
                    outline,
                    colour.mix(0.18).filled(),
                )))?;
            }
            Layer::Line {
                colour,
                points,
                width,
            } => {
                if points.len() >= 2 {
                    chart.draw_series(LineSeries::new(
                        points.iter().copied(),
                        colour.stroke_width(*width),
                    ))?;
                }
            }
            Layer::Markers {
                colour,
                marker,
                points,
            } => {
                draw_markers(chart.plotting_area(), *marker, points, *colour, 11)?;
            }
            Layer::Rings { colour, points } => {
                chart.draw_series(points.iter().map(|&p| {
                    EmptyElement::at(p) + Circle::new((0, 0), 9, colour.stroke_width(2))
                }))?;
            }
            Layer::ErrorBars { colour, bars } => {
                chart.draw_series(bars.iter().map(|&(x, lo, mid, hi)| {
                    ErrorBar::new_vertical(x, lo, mid, hi, colour.stroke_width(2), 12)
                }))?;
            }
            Layer::Rects { colour, rects } => {
                chart.draw_series(
                    rects
                        .iter()
                        .map(|&(a, b)| Rectangle::new([a, b], colour.filled())),
                )?;
                chart.draw_series(
                    rects
                        .iter()
                        .map(|&(a, b)| Rectangle::new([a, b], WHITE.stroke_width(1))),
                )?;
            }
            Layer::Labels {
                texts,
                size,
                offset,
                anchor,
            } => {
                let style = font(*size).pos(anchor.pos());
                chart.draw_series(texts.iter().map(|(p, s)| {
                    EmptyElement::at(*p) + Text::new(s.clone(), *offset, style.clone())
                }))?;
            }
        }
    }

    // Legend.
    if !figure.legend.is_empty() {
        let mut y = 16;
        let row = 26;
        let text_width = legend_width.saturating_sub(60);
        for entry in &figure.legend {
            if y + row > height as i32 {
                break;
            }
            let (x0, x1, xm) = (8, 40, 24);
            match entry.glyph {
                Glyph::Line(m) => {
                    legend.draw(&PathElement::new(
                        vec![(x0, y), (x1, y)],
                        entry.colour.stroke_width(2),
                    ))?;
                    draw_markers(&legend, m, &[(xm, y)], entry.colour, 11)?;
                }
                Glyph::Point(m) => {
                    draw_markers(&legend, m, &[(xm, y)], entry.colour, 11)?;
                }
                Glyph::Swatch => {
                    legend.draw(&Rectangle::new(
                        [(xm - 8, y - 8), (xm + 8, y + 8)],
                        entry.colour.filled(),
                    ))?;
                }
                Glyph::Stroke => {
                    legend.draw(&PathElement::new(
                        vec![(x0, y), (x1, y)],
                        entry.colour.stroke_width(3),
                    ))?;
                }
            }
            let label = fit_text(&legend, &entry.label, &legend_style, text_width);
            legend.draw(&Text::new(
                label,
                (48, y),
                legend_style.pos(Pos::new(HPos::Left, VPos::Center)),
            ))?;
            y += row;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::results::{PassSummary, Summary, SCHEMA_VERSION};

    const TECHNIQUES: [&str; 3] = ["forward", "deferred", "inferred"];
    const ADAPTER: &str = "Test Adapter 9000";

    fn summary(median: f64) -> Summary {
        Summary {
            median,
            p5: median * 0.9,
            p95: median * 1.2,
        }
    }

    fn row(scene: &str, technique: &str, lights: u32, passes: &[(&str, f64)]) -> Row {
        let total: f64 = passes.iter().map(|p| p.1).sum();
        Row {
            scene: scene.to_owned(),
            technique: technique.to_owned(),
            lights,
            radius_m: 2.0,
            frames: 100,
            warmup_frames: 20,
            settled: true,
            gpu_ms: summary(total * 1.02),
            cpu_ms: summary(0.3),
            frame_ms: summary(total + 0.5),
            passes: passes
                .iter()
                .map(|&(name, ms)| PassSummary {
                    name: name.to_owned(),
                    gpu_ms: summary(ms),
                    vertex_invocations: None,
                    fragment_invocations: None,
                })
                .collect(),
            pipeline_ms: 12.0,
            first_frame_extra_ms: 3.0,
            instances_visible: 10,
            instances_total: 12,
            draw_calls: 20,
            triangles: 1300,
            vertices: 3000,
            lights_in_view: lights,
            fragments_shaded: None,
            vertex_invocations: None,
            light_grid: None,
            target_bytes: 1 << 20,
            buffer_bytes: 1 << 16,
            texture_bytes: 1 << 22,
        }
    }

    fn accuracy(scene: &str, technique: &str, setting: &str, ms: f64, flip: f64) -> AccuracyRow {
        AccuracyRow {
            scene: scene.to_owned(),
            technique: technique.to_owned(),
            setting: setting.to_owned(),
            lights: 64,
            gpu_ms: summary(ms),
            frame_ms: summary(ms + 0.5),
            psnr_db: (flip > 0.0).then(|| -10.0 * flip.log10()),
            mean_abs: flip * 40.0,
            p99_abs: flip * 200.0,
            flip_mean: flip,
        }
    }

    fn report(rows: Vec<Row>, accuracy: Vec<AccuracyRow>) -> BenchReport {
        BenchReport {
            schema_version: SCHEMA_VERSION,
            context: Context {
                adapter: ADAPTER.to_owned(),
                backend: "Vulkan".to_owned(),
                driver: "testdriver".to_owned(),
                ..Context::default()
            },
            settings: serde_json::Value::Null,
            rows,
            accuracy,
            texture_quality: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// Two scenes × three techniques × 1, 2, 4 … 64 lights; fragment counts in the first
    /// scene only; accuracy rows for the first scene only.
    fn synthetic() -> BenchReport {
        let mut rows = Vec::new();
        for (scene, per_light) in [("showroom", 0.25), ("light sweep/big", 0.01)] {
            for k in 0..=6 {
                let n = 1u32 << k;
                let l = f64::from(n);
                let passes: [Vec<(&str, f64)>; 3] = [
                    vec![("depth", 0.1), ("surface", 0.2 + per_light * l)],
                    vec![
                        ("gbuffer", 0.6),
                        ("lights", 0.1 + per_light * 0.2 * l),
                        ("resolve", 0.2),
                    ],
                    vec![
                        ("gbuffer", 0.5),
                        ("lights", 0.05 + per_light * 0.1 * l),
                        ("material", 0.4),
                    ],
                ];
                for (i, (t, p)) in TECHNIQUES.iter().zip(&passes).enumerate() {
                    let mut r = row(scene, t, n, p);
                    if scene == "showroom" {
                        let per_light = [20_000, 2_000, 1_000][i];
                        r.fragments_shaded = Some(300_000 + per_light * u64::from(n));
                    }
                    rows.push(r);
                }
            }
        }
        let accuracy = vec![
            accuracy("showroom", "forward", "reference", 2.0, 0.0),
            accuracy("showroom", "deferred", "normals=oct16", 1.5, 0.01),
            accuracy("showroom", "deferred", "normals=oct8", 1.3, 0.05),
            accuracy("showroom", "deferred", "depth=f16", 1.6, 0.02),
            accuracy("showroom", "inferred", "scale=0.5", 1.0, 0.08),
            accuracy("showroom", "inferred", "scale=0.75", 1.4, 0.03),
        ];
        report(rows, accuracy)
    }

    fn names(files: &[PathBuf]) -> BTreeSet<String> {
        files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect()
    }

    fn expect(stems: &[&str]) -> BTreeSet<String> {
        stems
            .iter()
            .flat_map(|s| [format!("{s}.svg"), format!("{s}.png")])
            .collect()
    }

    /// The PNG decodes to `size` and is not one flat colour.
    fn check_png(path: &Path, size: (u32, u32)) {
        let img = image::open(path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .to_rgb8();
        assert_eq!(img.dimensions(), size, "{}", path.display());
        let colours: HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
        assert!(
            colours.len() > 16,
            "{}: {} colours",
            path.display(),
            colours.len()
        );
        // Mostly background, some ink: neither blank nor flooded.
        let white = img.pixels().filter(|p| p.0 == [255, 255, 255]).count();
        let share = white as f64 / f64::from(size.0 * size.1);
        assert!(share > 0.4 && share < 0.995, "{}: {share}", path.display());
    }

    fn svg(path: &Path) -> String {
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    /// Where the charts go; `SHADELAB_CHARTS_KEEP=DIR` keeps them there for looking at.
    fn out_dir(tmp: &tempfile::TempDir, name: &str) -> PathBuf {
        match std::env::var_os("SHADELAB_CHARTS_KEEP") {
            Some(dir) => PathBuf::from(dir).join(name),
            None => tmp.path().join(name),
        }
    }

    #[test]
    fn draws_every_chart_of_a_report() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = out_dir(&tmp, "full");
        let files = draw(&synthetic(), &dir, &ChartOptions::default()).unwrap();
        // The second scene has no fragment counts and no accuracy rows; its name is sanitised.
        assert_eq!(
            names(&files),
            expect(&[
                "frame_time_showroom",
                "passes_showroom",
                "fragments_showroom",
                "accuracy_showroom",
                "frame_time_light_sweep_big",
                "passes_light_sweep_big",
            ])
        );
        for f in &files {
            assert!(f.starts_with(&dir), "{}", f.display());
            assert!(
                std::fs::metadata(f).unwrap().len() > 1000,
                "{}",
                f.display()
            );
            match f.extension().unwrap().to_str().unwrap() {
                "png" => check_png(f, DEFAULT_SIZE),
                "svg" => {
                    let text = svg(f);
                    assert!(text.starts_with("<svg"), "{}", f.display());
                    assert!(text.contains(ADAPTER), "{}: no adapter", f.display());
                    for t in TECHNIQUES {
                        assert!(text.contains(t), "{}: no {t}", f.display());
                    }
                }
                other => panic!("unexpected extension {other}"),
            }
        }
        let passes = svg(&dir.join("passes_showroom.svg"));
        for pass in [
            "depth", "surface", "gbuffer", "lights", "resolve", "material",
        ] {
            assert!(passes.contains(pass), "passes chart lacks {pass}");
        }
        assert!(passes.contains("at 64 lights"));
        let accuracy = svg(&dir.join("accuracy_showroom.svg"));
        assert!(accuracy.contains("deferred normals=oct8"));
        assert!(accuracy.contains("Pareto front"));
    }

    #[test]
    fn axes_turn_logarithmic_when_the_range_asks() {
        let report = synthetic();
        let styles = Styles::of(&report);
        let rows = |scene: &str| -> Vec<&Row> {
            report.rows.iter().filter(|r| r.scene == scene).collect()
        };
        // Forward shading goes from ≈0.56 to ≈16.6 ms over 1…64 lights: both axes log.
        let steep = frame_time_figure("showroom", "", &rows("showroom"), &styles).unwrap();
        assert_eq!(steep.x.scale, Scale::Log2);
        assert_eq!(steep.y.scale, Scale::Log10);
        let ticks: Vec<String> = steep.x.major.iter().map(|&t| steep.x.label(t)).collect();
        assert_eq!(ticks, ["1", "2", "4", "8", "16", "32", "64"]);
        assert!(steep.y_desc.contains("log scale") && steep.y_desc.contains("ms"));
        // Under 20× apart: a linear time axis from zero.
        let flat = frame_time_figure("b", "", &rows("light sweep/big"), &styles).unwrap();
        assert_eq!(flat.x.scale, Scale::Log2);
        assert_eq!(flat.y.scale, Scale::Linear);
        assert_eq!(flat.y.lo, 0.0);
        // 1…16 lights is only 16×: linear.
        let few: Vec<&Row> = rows("showroom")
            .into_iter()
            .filter(|r| r.lights <= 16)
            .collect();
        let few = frame_time_figure("s", "", &few, &styles).unwrap();
        assert_eq!(few.x.scale, Scale::Linear);
        // One band per technique (p5–p95), one legend entry per technique.
        let bands = steep
            .layers
            .iter()
            .filter(|l| matches!(l, Layer::Band { .. }))
            .count();
        assert_eq!(bands, 3);
        let legend: Vec<&str> = steep.legend.iter().map(|e| e.label.as_str()).collect();
        assert_eq!(legend, TECHNIQUES);
    }

    #[test]
    fn techniques_and_passes_keep_their_colours() {
        let report = synthetic();
        let styles = Styles::of(&report);
        let colours: HashSet<_> = TECHNIQUES.iter().map(|t| styles.get(t).0).collect();
        assert_eq!(colours.len(), 3);
        let rows: Vec<&Row> = report.rows.iter().collect();
        let fig = passes_figure("showroom", "", &rows, &styles, None).unwrap();
        // "gbuffer" is one legend entry with one colour, used by two techniques' bars.
        let gbuffer: Vec<&LegendEntry> =
            fig.legend.iter().filter(|e| e.label == "gbuffer").collect();
        assert_eq!(gbuffer.len(), 1);
        assert_eq!(gbuffer[0].colour, styles.pass("gbuffer"));
        let rects = fig.layers.iter().find_map(|l| match l {
            Layer::Rects { colour, rects } if *colour == styles.pass("gbuffer") => Some(rects),
            _ => None,
        });
        assert_eq!(rects.map(Vec::len), Some(2));
        let pass_colours: HashSet<_> = styles.passes.values().collect();
        assert_eq!(pass_colours.len(), styles.passes.len());
    }

    #[test]
    fn bars_use_the_nearest_light_count() {
        let mut report = synthetic();
        // Inferred lacks 64 lights in the second scene.
        report.rows.retain(|r| {
            !(r.scene == "light sweep/big" && r.technique == "inferred" && r.lights == 64)
        });
        let rows: Vec<&Row> = report
            .rows
            .iter()
            .filter(|r| r.scene == "light sweep/big")
            .collect();
        let at: Vec<(&str, u32)> = rows_at(&rows, 64)
            .iter()
            .map(|r| (r.technique.as_str(), r.lights))
            .collect();
        assert_eq!(at, [("forward", 64), ("deferred", 64), ("inferred", 32)]);
        let at: Vec<u32> = rows_at(&rows, 10).iter().map(|r| r.lights).collect();
        assert_eq!(at, [8, 8, 8]);
        // Equally far: the larger count.
        let at: Vec<u32> = rows_at(&rows, 12).iter().map(|r| r.lights).collect();
        assert_eq!(at, [16, 16, 16]);
        let styles = Styles::of(&report);
        let fig = passes_figure("s", "", &rows, &styles, None).unwrap();
        assert_eq!(
            fig.x.categories,
            ["forward", "deferred", "inferred (32 lights)"]
        );
        let fig = passes_figure("s", "", &rows, &styles, Some(4)).unwrap();
        assert_eq!(fig.x.categories, TECHNIQUES);
        assert!(fig.title[0].contains("at 4 lights"));

        let tmp = tempfile::tempdir().unwrap();
        let options = ChartOptions {
            bar_lights: Some(8),
            ..ChartOptions::default()
        };
        let files = draw(&report, &out_dir(&tmp, "bars"), &options).unwrap();
        let passes = files
            .iter()
            .find(|f| f.ends_with("passes_showroom.svg"))
            .unwrap();
        assert!(svg(passes).contains("at 8 lights"));
    }

    fn point(label: &str, x: f64, y: f64) -> ParetoPoint {
        ParetoPoint {
            label: label.to_owned(),
            group: "g".to_owned(),
            x,
            y,
        }
    }

    #[test]
    fn the_pareto_front_is_exactly_the_non_dominated_points() {
        let points = [
            point("a", 1.0, 0.08),     // 0: fastest: front
            point("b", 1.3, 0.05),     // 1: front
            point("c", 1.6, 0.02),     // 2: dominated by e (faster and better)
            point("d", 1.4, 0.03),     // 3: front
            point("e", 1.5, 0.01),     // 4: front
            point("f", 2.0, 0.0),      // 5: exact: front
            point("g", 2.5, 0.0),      // 6: as good as f but slower: dominated
            point("h", 1.3, 0.06),     // 7: as fast as b but worse: dominated
            point("i", f64::NAN, 0.0), // 8: not finite: never on it
            point("j", 0.5, f64::NAN), // 9: not finite, and dominates nothing
            point("k", 1.5, 0.01),     // 10: equal to e: kept with it
            point("l", 3.0, 0.5),      // 11: dominated by everything finite
        ];
        assert_eq!(pareto_front(&points, Better::Lower), [0, 1, 3, 4, 10, 5]);
        // Higher is better (PSNR): the slow exact points lose, and the front climbs.
        assert_eq!(pareto_front(&points, Better::Higher), [0, 11]);
        let psnr = [
            point("fast", 1.0, 30.0),
            point("mid", 2.0, 38.0),
            point("worse", 2.5, 35.0),
            point("best", 4.0, 44.0),
        ];
        assert_eq!(pareto_front(&psnr, Better::Higher), [0, 1, 3]);
        assert_eq!(pareto_front(&psnr, Better::Lower), [0]);
        assert!(pareto_front(&[], Better::Lower).is_empty());
        assert_eq!(pareto_front(&[point("one", 1.0, 1.0)], Better::Lower), [0]);
    }

    #[test]
    fn the_accuracy_chart_steps_along_its_front() {
        let report = synthetic();
        let styles = Styles::of(&report);
        let rows: Vec<&AccuracyRow> = report.accuracy.iter().collect();
        let fig = accuracy_figure("showroom", "", &rows, &styles, ErrorMeasure::FlipMean).unwrap();
        // The reference's error is 0: linear error axis.
        assert_eq!(fig.y.scale, Scale::Linear);
        let step = fig
            .layers
            .iter()
            .find_map(|l| match l {
                Layer::Line { points, .. } => Some(points.clone()),
                _ => None,
            })
            .unwrap();
        // Front (time, error): (1.0, .08) (1.3, .05) (1.4, .03) (1.5, .01) (2.0, 0): a point and
        // a corner per step.
        let expected = [
            (1.0, 0.08),
            (1.3, 0.08),
            (1.3, 0.05),
            (1.4, 0.05),
            (1.4, 0.03),
            (1.5, 0.03),
            (1.5, 0.01),
            (2.0, 0.01),
            (2.0, 0.0),
        ];
        assert_eq!(step, expected);
        let measured =
            accuracy_figure("showroom", "", &rows, &styles, ErrorMeasure::P99Abs).unwrap();
        assert!(measured.y_desc.contains("99th-percentile"));
        assert!(fig.title[0].contains("at 64 lights"));
    }

    #[test]
    fn pareto_chart_writes_both_files_for_higher_is_better() {
        let tmp = tempfile::tempdir().unwrap();
        let stem = out_dir(&tmp, "pareto").join("texture_quality.bc7");
        std::fs::create_dir_all(stem.parent().unwrap()).unwrap();
        let points: Vec<ParetoPoint> = [
            ("bc1 fast", "bc1", 0.2, 31.0),
            ("bc1 slow", "bc1", 0.9, 32.5),
            ("bc7 fast", "bc7", 1.5, 38.0),
            ("bc7 slow", "bc7", 12.0, 41.0),
            ("bc7 mid", "bc7", 4.0, 37.0),
        ]
        .iter()
        .map(|&(label, group, x, y)| ParetoPoint {
            label: label.to_owned(),
            group: group.to_owned(),
            x,
            y,
        })
        .collect();
        let files = pareto_chart(
            &stem,
            "Texture quality\nIntel test CPU",
            "encode time, s",
            "PSNR, dB",
            &points,
            Better::Higher,
        )
        .unwrap();
        assert_eq!(
            names(&files),
            expect(&["texture_quality.bc7"]),
            "the extension is appended, not substituted"
        );
        check_png(&files[1], DEFAULT_SIZE);
        let text = svg(&files[0]);
        assert!(text.contains("higher is better") && text.contains("Intel test CPU"));
        assert!(text.contains("bc7 mid"));
        let err = pareto_chart(
            &stem,
            "t",
            "x",
            "y",
            &[point("nan", f64::NAN, 1.0)],
            Better::Lower,
        )
        .unwrap_err();
        assert_eq!(err.path, stem);
    }

    #[test]
    fn degenerate_reports_draw_without_panicking() {
        let tmp = tempfile::tempdir().unwrap();
        // One row.
        let one = report(
            vec![row("s", "forward", 8, &[("surface", 1.0)])],
            Vec::new(),
        );
        let files = draw(&one, &out_dir(&tmp, "one"), &ChartOptions::default()).unwrap();
        assert_eq!(names(&files), expect(&["frame_time_s", "passes_s"]));
        for f in files.iter().filter(|f| f.extension().unwrap() == "png") {
            check_png(f, DEFAULT_SIZE);
        }

        // Zero times, NaN times, a scene with only NaNs, a pass-less row, one accuracy row, an
        // empty scene name and an empty adapter name.
        let mut zero = row("zero", "forward", 1, &[("surface", 0.0)]);
        zero.gpu_ms = Summary::default();
        let mut nan = row("zero", "deferred", 4, &[("gbuffer", f64::NAN)]);
        nan.gpu_ms = summary(f64::NAN);
        let mut all_nan = row("nan", "forward", 4, &[]);
        all_nan.gpu_ms = summary(f64::NAN);
        let mut odd = report(
            vec![
                zero,
                nan,
                all_nan,
                row("", "forward", 2, &[]),
                row("zero", "forward", 2, &[("surface", 0.0)]),
            ],
            vec![accuracy("zero", "forward", "reference", 1.0, 0.0)],
        );
        odd.context.adapter.clear();
        let dir = out_dir(&tmp, "odd");
        let files = draw(&odd, &dir, &ChartOptions::default()).unwrap();
        assert_eq!(
            names(&files),
            expect(&["frame_time_zero", "accuracy_zero", "frame_time__"])
        );
        for f in &files {
            assert!(
                std::fs::metadata(f).unwrap().len() > 1000,
                "{}",
                f.display()
            );
        }
        assert!(svg(&dir.join("frame_time_zero.svg")).contains("unknown adapter"));

        // An empty report writes nothing.
        let empty = report(Vec::new(), Vec::new());
        assert!(
            draw(&empty, &tmp.path().join("empty"), &ChartOptions::default())
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn no_fragment_counts_means_no_fragments_chart() {
        let mut report = synthetic();
        for r in &mut report.rows {
            r.fragments_shaded = None;
        }
        report.accuracy.clear();
        let tmp = tempfile::tempdir().unwrap();
        let files = draw(&report, tmp.path(), &ChartOptions::default()).unwrap();
        assert!(files.iter().all(|f| !f
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("fragments")));
        assert!(!tmp.path().join("fragments_showroom.svg").exists());
        assert_eq!(files.len(), 8);
    }

    #[test]
    fn one_light_count_draws_fragments_as_bars() {
        let mut report = synthetic();
        report.rows.retain(|r| r.lights == 16);
        let styles = Styles::of(&report);
        let rows: Vec<&Row> = report
            .rows
            .iter()
            .filter(|r| r.scene == "showroom")
            .collect();
        let fig = fragments_figure("showroom", "", &rows, &styles).unwrap();
        assert_eq!(fig.x.categories, TECHNIQUES);
        let bars = fig
            .layers
            .iter()
            .filter(|l| matches!(l, Layer::Rects { .. }))
            .count();
        assert_eq!(bars, 3);
        let tmp = tempfile::tempdir().unwrap();
        let files = draw(&report, &out_dir(&tmp, "single"), &ChartOptions::default()).unwrap();
        let png = files
            .iter()
            .find(|f| f.ends_with("fragments_showroom.png"))
            .unwrap();
        check_png(png, DEFAULT_SIZE);
    }

    #[test]
    fn chart_size_is_an_option() {
        let tmp = tempfile::tempdir().unwrap();
        let options = ChartOptions {
            size: (800, 500),
            ..ChartOptions::default()
        };
        let files = draw(&synthetic(), tmp.path(), &options).unwrap();
        check_png(&files[1], (800, 500));
        let tiny = ChartOptions {
            size: (10, 10),
            ..ChartOptions::default()
        };
        let err = draw(&synthetic(), tmp.path(), &tiny).unwrap_err();
        assert_eq!(err.path, tmp.path().join("frame_time_showroom.svg"));
    }

    #[test]
    fn errors_name_the_file() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("not_a_dir");
        std::fs::write(&file, b"x").unwrap();
        let err = draw(&synthetic(), &file, &ChartOptions::default()).unwrap_err();
        assert_eq!(err.path, file);
        assert!(err.to_string().starts_with(&file.display().to_string()));
    }

    #[test]
    fn names_and_numbers() {
        assert_eq!(file_stem("light sweep/big"), "light_sweep_big");
        assert_eq!(file_stem("a.b-c_d9"), "a.b-c_d9");
        assert_eq!(file_stem("é"), "_");
        assert_eq!(file_stem(""), "_");
        let mut taken = HashSet::new();
        assert_eq!(unique("a_b".to_owned(), &mut taken), "a_b");
        assert_eq!(unique("a_b".to_owned(), &mut taken), "a_b-2");
        assert_eq!(unique("a_b".to_owned(), &mut taken), "a_b-3");
        assert_eq!(number(0.05), "0.05");
        assert_eq!(number(12.5), "12.5");
        assert_eq!(number(1500.0), "1500");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(0.3333333), "0.333");
        assert_eq!(si(1.5e6), "1.5M");
        assert_eq!(si(320_000.0), "320k");
        assert_eq!(nice_step(0.13), 0.2);
        assert_eq!(nice_step(7.0), 10.0);
        let fit = Fit::TIME;
        let log = Axis::fit(&[0.5, 30.0], &[0.5, 30.0], fit);
        assert_eq!(log.scale, Scale::Log10);
        let labels: Vec<String> = log.major.iter().map(|&t| log.label(t)).collect();
        assert_eq!(labels, ["0.5", "1", "2", "5", "10", "20"]);
        // Zero or negative values on a log axis are dropped, or clamped for bands.
        assert_eq!(log.to_plot(0.0), None);
        assert_eq!(log.to_plot_clamped(0.0), Some(log.lo));
        // A single value gets a range around it.
        let one = Axis::fit(&[3.0], &[3.0], fit);
        assert!(one.lo == 0.0 && one.hi > 3.0);
        let none = Axis::fit(&[], &[], fit);
        assert!(none.lo < none.hi);
    }
}
