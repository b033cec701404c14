//! Progress of long work on stderr (`shadelab --headless`, `player render`): a bar with the
//! current step when stderr is a terminal (indicatif, ticking while the GPU works), one plain
//! line per step when it is not (a log, a pipe, CI):
//!
//! ```text
//! render 1/2: light_sweep: open and upload
//! render 1/2: light_sweep: frame 8192x8192, forward
//! render 1/2: light_sweep: read back
//! render 1/2: light_sweep: write PNG
//! ```

use std::fmt::Display;
use std::io::IsTerminal as _;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressMode {
    /// A bar on the terminal.
    Bar,
    /// One line per step on stderr.
    Lines,
    /// Nothing.
    Hidden,
}

impl ProgressMode {
    /// `Bar` when stderr is a terminal, else `Lines`.
    pub fn auto() -> ProgressMode {
        if std::io::stderr().is_terminal() {
            ProgressMode::Bar
        } else {
            ProgressMode::Lines
        }
    }
}

/// Progress over `total` items (scenes, or scenes × techniques), each in steps.
pub struct Progress {
    mode: ProgressMode,
    bar: Option<ProgressBar>,
    label: String,
    total: u64,
    /// Items started so far (the one in progress is `started`).
    started: AtomicU64,
}

impl Progress {
    /// Progress of `label` ("render", "shots") over `total` items, shown as `mode` says.
    pub fn new(label: &str, total: u64, mode: ProgressMode) -> Progress {
        let bar = (mode == ProgressMode::Bar).then(|| {
            let bar = ProgressBar::new(total);
            if let Ok(style) =
                ProgressStyle::with_template("{spinner} {prefix} {pos}/{len} [{elapsed}] {msg}")
            {
                bar.set_style(style);
            }
            bar.set_prefix(label.to_string());
            bar.enable_steady_tick(Duration::from_millis(120));
            bar
        });
        Progress {
            mode,
            bar,
            label: label.to_string(),
            total,
            started: AtomicU64::new(0),
        }
    }

    /// [`Progress::new`] in [`ProgressMode::auto`].
    pub fn auto(label: &str, total: u64) -> Progress {
        Progress::new(label, total, ProgressMode::auto())
    }

    /// Shows nothing.
    pub fn hidden() -> Progress {
        Progress::new("", 0, ProgressMode::Hidden)
    }

    /// The next item begins (its steps follow).
    pub fn item(&self) {
        let i = self.started.fetch_add(1, Ordering::Relaxed);
        if let Some(bar) = &self.bar {
            bar.set_position(i);
        }
    }

    /// A step of the current item begins.
    pub fn step(&self, what: impl Display) {
        match (&self.bar, self.mode) {
            (Some(bar), _) => bar.set_message(what.to_string()),
            (None, ProgressMode::Lines) => eprintln!(
                "{} {}/{}: {what}",
                self.label,
                self.started.load(Ordering::Relaxed).max(1),
                self.total
            ),
            _ => {}
        }
    }

    /// A line for the user (a warning), above the bar when there is one.
    pub fn println(&self, line: impl Display) {
        match &self.bar {
            Some(bar) => bar.suspend(|| eprintln!("{line}")),
            None => eprintln!("{line}"),
        }
    }

    /// Runs `f` (which prints to stdout) with the bar hidden.
    pub fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        match &self.bar {
            Some(bar) => bar.suspend(f),
            None => f(),
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}
