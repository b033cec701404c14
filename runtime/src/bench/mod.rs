//! `player bench`: steady-state per-pass timings over light sweeps, with CSV, JSON and charts.
//!
//! ```text
//! player bench PATH... [--renderers all|NAME,...] [--lights LIST|A..B[:STEP]] [--radius R|auto]
//!                      [--size WxH] [--frames N] [--warmup N] [--camera N] [--jitter] [--animate]
//!                      [--keep-lights] [--out DIR] [--accuracy] [--quick] [--compare OLD.json]
//! ```
//!
//! | module | role |
//! |---|---|
//! | [`lights`] | the original automatic test's light grid |
//! | [`run`] | the sweep: warm-up until settled, measured frames, rows |
//! | [`accuracy`] | `--accuracy`: every precision setting's time beside its error |
//! | [`results`] | the data: rows, accuracy rows, context, the report |
//! | [`output`] | CSV and JSON files, the printed table, `--compare` |
//! | [`charts`] | SVG and PNG charts |

pub mod accuracy;
pub mod charts;
pub mod features;
pub mod lights;
pub mod output;
pub mod results;
pub mod run;

use std::path::PathBuf;

use crate::gpu::GpuContext;
use crate::renderer::Technique;
pub use results::BenchReport;
pub use run::{BenchError, BenchOptions, BenchScene};

/// A whole `player bench` invocation.
#[derive(Debug, Clone)]
pub struct Job {
    /// Packs, `.dae` files or folders.
    pub paths: Vec<PathBuf>,
    /// Where `.dae` input is cooked.
    pub cache: PathBuf,
    pub options: BenchOptions,
    /// Where the CSV, JSON and chart files go.
    pub out: PathBuf,
    pub accuracy: bool,
    /// An earlier `bench.json` to compare with.
    pub compare: Option<PathBuf>,
    pub charts: charts::ChartOptions,
    /// Draw a progress bar on stderr (indicatif hides it when stderr is not a terminal).
    pub progress: bool,
}

/// What a [`Job`] produced.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub report: BenchReport,
    /// Every file written, CSV and JSON first, then the charts.
    pub files: Vec<PathBuf>,
    /// `--compare`'s table.
    pub comparison: Option<String>,
}

/// True while a shown run's progress goes to stderr as lines (stderr is not a terminal).
static PROGRESS_LINES: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// The progress bar of a run of `steps` steps: a bar on a terminal; when stderr is not one (a
/// log, a pipe, CI), hidden, and [`step`] prints each step as a line instead.
fn progress_bar(steps: u64, show: bool) -> indicatif::ProgressBar {
    use std::io::IsTerminal as _;
    let lines = show && !std::io::stderr().is_terminal();
    PROGRESS_LINES.store(lines, std::sync::atomic::Ordering::Relaxed);
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    if lines {
        // Hidden, but counting: `step` prints position and length.
        return indicatif::ProgressBar::with_draw_target(
            Some(steps),
            indicatif::ProgressDrawTarget::hidden(),
        );
    }
    let bar = indicatif::ProgressBar::new(steps);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{bar:30} {pos}/{len} [{elapsed_precise}, ~{eta} left] {msg}",
    ) {
        bar.set_style(style);
    }
    bar
}

/// Shows the step `msg` of the run: the bar's message, or a line `bench N/M: msg` on stderr
/// when stderr is not a terminal.
pub(crate) fn step(bar: &indicatif::ProgressBar, msg: String) {
    if PROGRESS_LINES.load(std::sync::atomic::Ordering::Relaxed) {
        eprintln!(
            "bench {}/{}: {msg}",
            bar.position() + 1,
            bar.length().unwrap_or(0)
        );
    }
    bar.set_message(msg);
}

/// Runs `job`: cooks what needs it, sweeps, measures accuracy when asked, writes the files
/// and charts into `job.out`, and compares with an earlier run when asked.
pub fn run_job(ctx: &GpuContext, job: &Job) -> Result<Outcome, BenchError> {
    // Read the earlier run first: a bad path fails before minutes of cooking and measuring.
    let old = read_old(job)?;
    let scenes = run::scenes_for(&job.paths, &job.cache)?;
    run_with(ctx, &scenes, job, old, None)
}

/// `job.compare`'s report, when given.
fn read_old(job: &Job) -> Result<Option<BenchReport>, BenchError> {
    job.compare.as_deref().map(output::read_report).transpose()
}

/// [`run_job`] on scenes already cooked (`job.paths` is not read).
pub fn run_scenes(
    ctx: &GpuContext,
    scenes: &[BenchScene],
    job: &Job,
) -> Result<Outcome, BenchError> {
    run_with(ctx, scenes, job, read_old(job)?, None)
}

/// [`run_scenes`] reporting its progress to `observer` (its length is set to the run's steps,
/// its position and message follow them; the window's F11 shows them in its HUD).
pub fn run_scenes_observed(
    ctx: &GpuContext,
    scenes: &[BenchScene],
    job: &Job,
    observer: indicatif::ProgressBar,
) -> Result<Outcome, BenchError> {
    run_with(ctx, scenes, job, read_old(job)?, Some(observer))
}

fn run_with(
    ctx: &GpuContext,
    scenes: &[BenchScene],
    job: &Job,
    old: Option<BenchReport>,
    observer: Option<indicatif::ProgressBar>,
) -> Result<Outcome, BenchError> {
    if scenes.is_empty() {
        return Err(BenchError::Invalid(format!(
            "no scene to measure in {}",
            job.paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let steps = run::Bench::steps(&job.options, scenes.len())
        + if job.accuracy {
            scenes.len() as u64 * accuracy::steps(&job.options)
        } else {
            0
        };
    let bench = run::Bench {
        ctx,
        options: &job.options,
        progress: match observer {
            Some(bar) => {
                bar.set_length(steps);
                bar
            }
            None => progress_bar(steps, job.progress),
        },
    };
    let mut report = bench.run(scenes)?;
    let mut references = Vec::new();
    if job.accuracy {
        for s in scenes {
            let a = accuracy::run(ctx, s, &job.cache, &job.options, &bench.progress)?;
            if let (Some(image), Some(row)) = (&a.reference, a.rows.first()) {
                references.push((row.scene.clone(), image.clone()));
            }
            report.accuracy.extend(a.rows);
            report.texture_quality.extend(a.texture_quality);
            report.notes.extend(a.notes);
        }
        report.context.load_average_end = run::load_average();
    }
    bench.progress.finish_and_clear();
    let mut files = output::write_files(&report, &job.out)?;
    for (scene, image) in references {
        let path = job
            .out
            .join(format!("reference_{}.png", charts::file_stem(&scene)));
        image
            .save_png(&path)
            .map_err(|e| BenchError::Invalid(format!("{}: {e}", path.display())))?;
        files.push(path);
    }
    files.extend(
        charts::draw(&report, &job.out, &job.charts)
            .map_err(|e| BenchError::Invalid(e.to_string()))?,
    );
    let comparison = old.as_ref().map(|o| output::compare(&report, o));
    Ok(Outcome {
        report,
        files,
        comparison,
    })
}

/// `--radius`: `auto` (half the grid's largest spacing) or metres.
pub fn parse_radius(s: &str) -> Result<Option<f64>, String> {
    if s.trim().eq_ignore_ascii_case("auto") {
        return Ok(None);
    }
    match s.trim().parse::<f64>() {
        Ok(r) if r.is_finite() && r > 0.0 && r <= 1e8 => Ok(Some(r)),
        _ => Err(format!(
            "{s:?} is not a radius: `auto` or metres, more than 0 and at most 1e8"
        )),
    }
}

/// Parses `--lights`: a comma-separated list (`1,4,16,64`) or a range `A..B` with a step
/// (`1..1024:x2` multiplies by 2, `1..64:4` adds 4; no step doubles). Counts are kept in the
/// order given, duplicates dropped; at most 4 096 steps and 1 048 576 lights.
pub fn parse_lights(s: &str) -> Result<Vec<u32>, String> {
    const MAX_LIGHTS: u64 = 1 << 20;
    const MAX_STEPS: usize = 4096;
    let s = s.trim();
    let number = |t: &str| -> Result<u64, String> {
        t.trim()
            .parse::<u64>()
            .map_err(|_| format!("{t:?} is not a light count (a whole number ≥ 0)"))
            .and_then(|n| {
                if n > MAX_LIGHTS {
                    Err(format!("{n} lights is more than the limit of {MAX_LIGHTS}"))
                } else {
                    Ok(n)
                }
            })
    };
    let mut out: Vec<u32> = Vec::new();
    let push = |n: u64, out: &mut Vec<u32>| -> Result<(), String> {
        if out.len() >= MAX_STEPS {
            return Err(format!("more than {MAX_STEPS} light counts"));
        }
        if !out.contains(&(n as u32)) {
            out.push(n as u32);
        }
        Ok(())
    };
    if let Some((a, rest)) = s.split_once("..") {
        let (b, step) = match rest.split_once(':') {
            Some((b, step)) => (b, Some(step.trim())),
            None => (rest, None),
        };
        let (a, b) = (number(a)?, number(b)?);
        if a > b {
            return Err(format!("{s:?}: the range's start {a} is above its end {b}"));
        }
        let (multiply, k) = match step {
            None => (true, 2),
            Some(st) => match st.strip_prefix(['x', 'X', '*']) {
                Some(f) => (true, number(f)?),
                None => (false, number(st)?),
            },
        };
        if k == 0 || (multiply && (k < 2 || a == 0)) {
            return Err(format!(
                "{s:?}: the step must add at least 1 or multiply by at least 2 (from a start of 1 or more)"
            ));
        }
        let mut n = a;
        while n <= b {
            push(n, &mut out)?;
            n = if multiply { n * k } else { n + k };
        }
        if out.last().is_some_and(|l| (*l as u64) < b) && multiply {
            // `1..1000:x2` ends at 512; the end itself is what the user asked to reach.
            push(b, &mut out)?;
        }
    } else {
        for part in s.split(',') {
            push(number(part)?, &mut out)?;
        }
    }
    if out.is_empty() {
        return Err("no light counts".into());
    }
    Ok(out)
}

/// Parses `--renderers`: `all` or a comma-separated list of technique names.
pub fn parse_renderers(s: &str) -> Result<Vec<Technique>, String> {
    if s.trim().eq_ignore_ascii_case("all") {
        return Ok(Technique::ALL.to_vec());
    }
    let mut out = Vec::new();
    for name in s.split(',') {
        let t: Technique = name
            .parse()
            .map_err(|e: crate::renderer::UnknownTechnique| e.to_string())?;
        if !out.contains(&t) {
            out.push(t);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn light_lists_and_ranges_parse() {
        assert_eq!(parse_lights("1,4,16,64").unwrap(), [1, 4, 16, 64]);
        assert_eq!(parse_lights("0, 8").unwrap(), [0, 8]);
        assert_eq!(
            parse_lights("1..1024:x2").unwrap(),
            [1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024]
        );
        assert_eq!(
            parse_lights("1..1000:x4").unwrap(),
            [1, 4, 16, 64, 256, 1000]
        );
        assert_eq!(parse_lights("1..64:4").unwrap()[..4], [1, 5, 9, 13]);
        assert_eq!(parse_lights("1..8").unwrap(), [1, 2, 4, 8]);
        assert_eq!(parse_lights("4,4,1").unwrap(), [4, 1]);
        for bad in [
            "",
            "a",
            "8..1",
            "1..8:0",
            "1..8:x1",
            "0..8:x2",
            "-1",
            "1..2000000",
        ] {
            assert!(parse_lights(bad).is_err(), "{bad:?} parsed");
        }
        assert!(parse_lights("0..100000:1")
            .unwrap_err()
            .contains("more than"));
    }

    #[test]
    fn renderer_lists_parse() {
        assert_eq!(parse_renderers("all").unwrap(), Technique::ALL);
        assert_eq!(
            parse_renderers("forward,inferred-lighting").unwrap(),
            [Technique::Forward, Technique::InferredLighting]
        );
        assert!(parse_renderers("forward,plus")
            .unwrap_err()
            .contains("plus"));
    }
}
