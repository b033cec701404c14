//! Per-phase timings (`--timings`), like the original engine's profiler table.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The stages of a cook, in the order they run: the one numbering of the pipeline, which the
/// crate doc describes, the build follows and the timings table prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stage {
    /// 1. The cache key; an up-to-date pack ends the cook here ([`crate::cache`]).
    Hash,
    /// 2. Bytes to text, the DOCTYPE check, the DOM ([`crate::collada`]).
    Parse,
    /// 3. The DOM to the scene IR ([`crate::collada`]).
    Lower,
    /// 4. Geometries to meshes ([`crate::consolidate`]).
    Consolidate,
    /// 5. Images to GPU textures ([`crate::textures`]).
    Textures,
    /// 6. The pack value and its bytes ([`crate::encode`]).
    Encode,
    /// 7. The pack file and the manifest ([`crate::cache`]).
    Write,
}

impl Stage {
    /// Every stage, in pipeline order.
    pub const ALL: [Stage; 7] = [
        Stage::Hash,
        Stage::Parse,
        Stage::Lower,
        Stage::Consolidate,
        Stage::Textures,
        Stage::Encode,
        Stage::Write,
    ];

    /// The stage's name in the timings table.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Hash => "hash",
            Stage::Parse => "parse",
            Stage::Lower => "lower",
            Stage::Consolidate => "consolidate",
            Stage::Textures => "textures",
            Stage::Encode => "encode",
            Stage::Write => "write",
        }
    }
}

/// Accumulated wall time and call count per stage. Shared between rayon workers, so
/// times of parallel work add up (the table says so).
#[derive(Default, Debug)]
pub struct Timings {
    phases: Mutex<BTreeMap<Stage, (Duration, u64)>>,
}

impl Timings {
    pub fn new() -> Timings {
        Timings::default()
    }

    /// Runs `f`, adding its wall time to `stage`.
    pub fn time<T>(&self, stage: Stage, f: impl FnOnce() -> T) -> T {
        let start = Instant::now();
        let out = f();
        self.add(stage, start.elapsed());
        out
    }

    /// Adds `d` to `stage` without counting another call (more of a call already counted).
    pub fn extend(&self, stage: Stage, d: Duration) {
        self.phases.lock().unwrap().entry(stage).or_default().0 += d;
    }

    pub fn add(&self, stage: Stage, d: Duration) {
        let mut m = self.phases.lock().unwrap();
        let e = m.entry(stage).or_default();
        e.0 += d;
        e.1 += 1;
    }

    /// (stage name, total time, count) of the stages that ran, in pipeline order.
    pub fn rows(&self) -> Vec<(&'static str, Duration, u64)> {
        let m = self.phases.lock().unwrap();
        m.iter().map(|(s, (d, n))| (s.name(), *d, *n)).collect()
    }

    /// The timings as JSON (`cooker build --timings-json`): every stage in pipeline order,
    /// those that did not run with 0 ms and count 0, and `wall_ms`, the build's wall time.
    ///
    /// ```json
    /// {"wall_ms": 12.5, "phase_sum_ms": 11.9,
    ///  "phases": [{"phase": "hash", "ms": 0.4, "count": 1}, ...]}
    /// ```
    pub fn json(&self, wall: Duration) -> serde_json::Value {
        let m = self.phases.lock().unwrap();
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let phases: Vec<serde_json::Value> = Stage::ALL
            .iter()
            .map(|s| {
                let (d, n) = m.get(s).copied().unwrap_or_default();
                serde_json::json!({"phase": s.name(), "ms": ms(d), "count": n})
            })
            .collect();
        let sum: Duration = m.values().map(|(d, _)| *d).sum();
        serde_json::json!({
            "wall_ms": ms(wall),
            "phase_sum_ms": ms(sum),
            "phases": phases,
        })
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
