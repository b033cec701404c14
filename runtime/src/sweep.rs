//! The window's F11: the comparison's light sweep (`player bench`) on the scene shown, run on
//! a thread of its own with a headless device of its own, while the window shows its progress.
//!
//! It writes the files `player bench` writes (CSV, JSON, charts) into [`SweepOptions::out`],
//! with the bench's options: every technique, the light counts, frame size and measured frames
//! of [`SweepOptions`] (the window's `--sweep-*` options), the window's precision settings and
//! its current scene camera. While it runs the window stops drawing the scene (the two would
//! share the CPU rasteriser and the sweep's timings would measure both) and shows the sweep's
//! progress instead, a few times a second.

use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::Instant;

use crate::bench::{self, BenchOptions, BenchScene};
use crate::cli::CameraChoice;
use crate::gpu::{GpuContext, GpuOptions};
use crate::renderer::GBufferSettings;

/// What F11 measures (`--sweep-lights`, `--sweep-frames`, `--sweep-size`, `--sweep-out`).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOptions {
    /// Generated light counts.
    pub lights: Vec<u32>,
    /// Measured frames per row, after the warm-up.
    pub frames: u32,
    pub width: u32,
    pub height: u32,
    /// The folder the files go into.
    pub out: PathBuf,
}

impl Default for SweepOptions {
    /// `player bench`'s defaults: 1, 4, 16, 64 and 256 lights, 10 frames at 640 × 360, into
    /// `bench/`.
    fn default() -> Self {
        let b = BenchOptions::default();
        SweepOptions {
            lights: b.lights,
            frames: b.frames,
            width: b.width,
            height: b.height,
            out: PathBuf::from("bench"),
        }
    }
}

/// A sweep in progress.
pub struct Sweep {
    progress: indicatif::ProgressBar,
    thread: Option<JoinHandle<Result<SweepOutcome, String>>>,
    pub out: PathBuf,
    pub started: Instant,
    /// The last step printed (the window prints each step once).
    printed: u64,
}

/// How a sweep ended.
pub struct SweepDone {
    pub result: Result<SweepOutcome, String>,
    pub seconds: f64,
}

/// What a finished sweep wrote.
pub struct SweepOutcome {
    pub files: Vec<PathBuf>,
    /// Rows measured.
    pub rows: usize,
}

impl Sweep {
    /// Starts the sweep of `pack` on a thread.
    pub fn start(
        pack: &Path,
        options: &SweepOptions,
        gpu: &GpuOptions,
        settings: GBufferSettings,
        camera: CameraChoice,
    ) -> Sweep {
        let progress =
            indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::hidden());
        let job = bench::Job {
            paths: vec![pack.to_path_buf()],
            cache: PathBuf::from("cache"),
            options: BenchOptions {
                lights: options.lights.clone(),
                frames: options.frames,
                width: options.width,
                height: options.height,
                camera,
                settings,
                ..BenchOptions::default()
            },
            out: options.out.clone(),
            accuracy: false,
            compare: None,
            charts: bench::charts::ChartOptions::default(),
            progress: false,
        };
        let scene = BenchScene {
            pack: pack.to_path_buf(),
            source: None,
        };
        let (bar, gpu) = (progress.clone(), gpu.clone());
        let thread = std::thread::Builder::new()
            .name("light sweep".into())
            .spawn(move || {
                let ctx = GpuContext::headless_with(&gpu).map_err(|e| e.to_string())?;
                let outcome = bench::run_scenes_observed(&ctx, &[scene], &job, bar)
                    .map_err(|e| e.to_string())?;
                Ok(SweepOutcome {
                    rows: outcome.report.rows.len(),
                    files: outcome.files,
                })
            })
            .ok();
        Sweep {
            progress,
            thread,
            out: options.out.clone(),
            started: Instant::now(),
            printed: 0,
        }
    }

    /// Steps done, steps in all (0 until the sweep has counted them) and the current step.
    pub fn progress(&self) -> (u64, u64, String) {
        (
            self.progress.position(),
            self.progress.length().unwrap_or(0),
            self.progress.message(),
        )
    }

    /// The progress line of the step running, when it was not printed yet (`light sweep
    /// 3/30: forward · 4 lights`; the window asks a few times a second, so a short step
    /// may go unprinted).
    pub fn new_step_line(&mut self) -> Option<String> {
        let (done, all, msg) = self.progress();
        let step = (done + 1).min(all);
        if all == 0 || msg.is_empty() || step <= self.printed {
            return None;
        }
        self.printed = step;
        Some(format!("light sweep {step}/{all}: {msg}"))
    }

    /// The outcome once the thread has finished (`None` while it runs).
    pub fn finished(&mut self) -> Option<SweepDone> {
        if self.thread.as_ref().is_some_and(|t| !t.is_finished()) {
            return None;
        }
        let seconds = self.started.elapsed().as_secs_f64();
        let result = match self.thread.take().map(JoinHandle::join) {
            None => Err("the light sweep's thread could not be started".to_string()),
            Some(Err(_)) => Err("the light sweep's thread panicked".to_string()),
            Some(Ok(outcome)) => outcome,
        };
        Some(SweepDone { result, seconds })
    }
}
