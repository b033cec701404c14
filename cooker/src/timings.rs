//! Per-phase timings (`--timings`), like the original engine's profiler table.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The phases of a cook, in pipeline order (the order the table prints them in).
pub const PHASES: [&str; 7] = [
    "hash",
    "parse",
    "lower",
    "consolidate",
    "textures",
    "encode",
    "write",
];

/// Accumulated wall time and call count per named phase. Shared between rayon workers, so
/// times of parallel work add up (the table says so).
#[derive(Default, Debug)]
pub struct Timings {
    phases: Mutex<BTreeMap<&'static str, (Duration, u64)>>,
}

impl Timings {
    pub fn new() -> Timings {
        Timings::default()
    }

    /// Runs `f`, adding its wall time to `phase`.
    pub fn time<T>(&self, phase: &'static str, f: impl FnOnce() -> T) -> T {
        let start = Instant::now();
        let out = f();
        self.add(phase, start.elapsed());
        out
    }

    pub fn add(&self, phase: &'static str, d: Duration) {
        let mut m = self.phases.lock().unwrap();
        let e = m.entry(phase).or_default();
        e.0 += d;
        e.1 += 1;
    }

    /// (phase, total time, count), pipeline phases first, then any others by name.
    pub fn rows(&self) -> Vec<(&'static str, Duration, u64)> {
        let m = self.phases.lock().unwrap();
        let mut rows: Vec<_> = PHASES
            .iter()
            .filter_map(|p| m.get(p).map(|(d, n)| (*p, *d, *n)))
            .collect();
        rows.extend(
            m.iter()
                .filter(|(k, _)| !PHASES.contains(k))
                .map(|(k, (d, n))| (*k, *d, *n)),
        );
        rows
    }

    /// The table as text.
    pub fn table(&self) -> String {
        let mut out = format!("{:<14} {:>12} {:>8}\n", "phase", "time (ms)", "count");
        for (name, d, n) in self.rows() {
            out += &format!("{:<14} {:>12.2} {:>8}\n", name, d.as_secs_f64() * 1e3, n);
        }
        out += "(times of phases run in parallel are summed over threads)\n";
        out
    }
}
