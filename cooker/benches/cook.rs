//! The cooker's speed benchmark (issues 2 and 14): one run reports cold cook time and MB/s,
//! peak memory, no-op re-cook time, `assimp info` on the same file as the peer, and the
//! single-threaded parse floor as the baseline.
//!
//! ```text
//! cargo bench -p shadelab-cooker --bench cook
//! BENCH_SCALING=1 cargo bench -p shadelab-cooker --bench cook
//! ```
//!
//! It generates `target/bench-data/grid-N.dae` once (`cooker/examples/gen_grid.rs`, N = 1000 by
//! default: about 100 MB), then spawns the real `cooker` binary:
//!
//! 1. **cold**: `cooker build FILE --out DIR --timings` into an empty DIR, `BENCH_COLD_REPS`
//!    rounds (default 5); the phase table of the median run is printed;
//! 2. **peer**: `assimp info FILE` (Debian's assimp-utils), in the first `BENCH_ASSIMP_REPS`
//!    rounds (default 5), each right after the round's cold cook so that both see the same load
//!    on a shared machine; skipped with a note when assimp is not installed;
//! 3. **floor**: this benchmark's own binary, run again as a child with `COOK_BENCH_FLOOR=FILE`:
//!    on one thread, it reads the file, builds roxmltree's DOM with the cooker's options and parses
//!    every number list (`<float_array>`, `<int_array>`, `<p>`, `<vcount>`, `<h>`) with the
//!    cooker's parsers, and lowers nothing: what any cook of the file must at least do; one per
//!    round, after the peer;
//! 4. **no-op**: the cook command again with the pack in place, median of `BENCH_NOOP_REPS`
//!    (default 5).
//!
//! Ratios are taken per round (the cook and the runs beside it) and their median is reported, so
//! that a burst of load on a shared machine falls on both sides of a ratio.
//!
//! Peak memory is the maximum resident set size of each child, from `wait4(2)`. The input file
//! is in the OS page cache for every run (it was just written or read), for the cooker and for
//! assimp alike. The report is printed as markdown and written to
//! `target/bench-data/cook-report.md`; `docs/BENCHMARKS.md` records the figures.
//!
//! Environment: `GRID_N` (grid size), `BENCH_COLD_REPS`, `BENCH_NOOP_REPS`, `BENCH_ASSIMP_REPS`.
//! Targets (issue 14): cold cook at least 6× faster than assimp and at most 2× the floor, peak
//! memory (mapped input pages included: the maximum resident set) at most 2× the file size, no-op
//! at most 2 % of the cold cook. The benchmark reports; it asserts nothing.
//!
//! **Scaling** (`BENCH_SCALING=1`): cold cook and floor of grids of `BENCH_SIZES` (grid N,
//! default `316,1000,3162`: about 10 MB, 100 MB and 1 GB), `BENCH_SCALING_REPS` rounds each
//! (default 3; one for files over 500 MB), time and peak memory against size; then the corpus
//! folder (`BENCH_CORPUS`, default `../shared/corpus` beside the workspace) cooked with `--force`
//! at each of `BENCH_THREADS` (default `1,2`) worker threads, `BENCH_SCALING_REPS` interleaved
//! rounds. Charts go to `BENCH_CHART_DIR` (default `target/bench-data`) as SVG and PNG:
//! `cooker_scaling` (time and peak against size, log–log) and `cooker_corpus_threads`. Grids over
//! 500 MB are deleted afterwards unless `BENCH_KEEP_DATA=1`.

#[path = "cook/floor.rs"]
mod floor;

#[path = "../examples/gen_grid.rs"]
#[allow(
    dead_code,
    reason = "the example's main and command-line parsing are not used by the benchmark"
)]
mod gen_grid;

use std::fmt::Write as _;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A child that runs longer than this is killed and reported as failed.
const CHILD_TIMEOUT: Duration = Duration::from_secs(900);

/// What one child run cost.
#[derive(Debug, Clone, Copy)]
struct Run {
    wall: Duration,
    /// User + system CPU time of the child (less sensitive to other load than `wall`).
    cpu: Duration,
    /// Peak resident set size in bytes.
    max_rss: u64,
    ok: bool,
}

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|v| *v > 0)
        .unwrap_or(default)
}

/// `target/` of this build: the bench runs as `target/<profile>/deps/cook-<hash>`.
fn target_dir() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.ancestors().nth(3).map(Path::to_path_buf))
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target"))
}

/// Runs `cmd` with stdout and stderr going to `log`, and measures its wall time and peak RSS
/// with `wait4`, so each child's peak is its own (RUSAGE_CHILDREN would give the maximum over all
/// children so far).
fn run(cmd: &mut Command, log: &Path) -> std::io::Result<Run> {
    let out = File::create(log)?;
    let err = out.try_clone()?;
    let start = Instant::now();
    let child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::from(out))
        .stderr(Stdio::from(err))
        .spawn()?;
    let pid = child.id() as libc::pid_t;
    loop {
        let mut status: libc::c_int = 0;
        // SAFETY: an all-zero rusage is a valid value of the plain C struct.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: `pid` is our own child, not yet reaped (std's `Child` never waited on it);
        // `status` and `usage` are valid for writes.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            let wall = start.elapsed();
            let ok = libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
            let tv = |t: libc::timeval| {
                Duration::from_secs(t.tv_sec.max(0) as u64)
                    + Duration::from_micros(t.tv_usec.max(0) as u64)
            };
            return Ok(Run {
                wall,
                cpu: tv(usage.ru_utime) + tv(usage.ru_stime),
                max_rss: usage.ru_maxrss.max(0) as u64 * 1024,
                ok,
            });
        }
        if r < 0 {
            return Err(std::io::Error::last_os_error());
        }
        if start.elapsed() > CHILD_TIMEOUT {
            // SAFETY: plain syscall on our own child's pid, which is not reaped yet.
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn secs(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 1.0 {
        format!("{:.0} ms", s * 1e3)
    } else {
        format!("{s:.2} s")
    }
}

fn mb(bytes: u64) -> f64 {
    bytes as f64 / 1e6
}

fn median(runs: &[Run]) -> Option<Run> {
    let mut ok: Vec<Run> = runs.iter().copied().filter(|r| r.ok).collect();
    ok.sort_by_key(|r| r.wall);
    ok.get(ok.len() / 2).copied()
}

/// The median of some numbers (the upper one of an even count); NaN for none.
fn median_f64(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// `/proc/loadavg`'s three load averages, for the report.
fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|| "unknown".into())
}

/// Runs the floor on `dae` in a child (this binary with `COOK_BENCH_FLOOR`).
fn run_floor(dae: &Path, log: &Path) -> std::io::Result<Run> {
    let exe = std::env::current_exe()?;
    let mut c = Command::new(exe);
    c.env("COOK_BENCH_FLOOR", dae).env_remove("BENCH_SCALING");
    run(&mut c, log)
}

/// Writes `target/bench-data/grid-N.dae` once; its path.
fn grid(data: &Path, n: usize) -> Result<PathBuf, Box<dyn std::error::Error>> {
    let dae = data.join(format!("grid-{n}.dae"));
    if !dae.exists() {
        let start = Instant::now();
        let tmp = data.join(format!("grid-{n}.dae.tmp"));
        let bytes = gen_grid::write_grid(&tmp, n)?;
        std::fs::rename(&tmp, &dae)?;
        eprintln!(
            "generated {} ({:.1} MB) in {}",
            dae.display(),
            mb(bytes),
            secs(start.elapsed())
        );
    }
    Ok(dae)
}

fn packs_in(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "pack"))
                .collect()
        })
        .unwrap_or_default()
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!("{cpu}, {cores} cores available")
}

fn main() {
    if let Some(dae) = std::env::var_os("COOK_BENCH_FLOOR") {
        match floor::run(Path::new(&dae)) {
            Ok(values) => println!("floor: {values} numbers parsed"),
            Err(e) => {
                eprintln!("floor: {e}");
                std::process::exit(1);
            }
        }
        return;
    }
    let result = if std::env::var_os("BENCH_SCALING").is_some() {
        scaling::run_all()
    } else {
        bench()
    };
    if let Err(e) = result {
        eprintln!("cook bench: {e}");
        std::process::exit(1);
    }
}

#[path = "cook/scaling.rs"]
mod scaling;

fn bench() -> Result<(), Box<dyn std::error::Error>> {
    let n = env_usize("GRID_N", 1000);
    let cold_reps = env_usize("BENCH_COLD_REPS", 5);
    let noop_reps = env_usize("BENCH_NOOP_REPS", 5);
    let assimp_reps = env_usize("BENCH_ASSIMP_REPS", 5);
    let data = target_dir().join("bench-data");
    std::fs::create_dir_all(&data)?;
    let dae = grid(&data, n)?;
    let size = std::fs::metadata(&dae)?.len();
    let cooker = env!("CARGO_BIN_EXE_cooker");
    let out = data.join("cook-out");
    let build = || {
        let mut c = Command::new(cooker);
        c.arg("build")
            .arg(&dae)
            .arg("--out")
            .arg(&out)
            .arg("--timings");
        c
    };
    let load_before = load();

    // 1. Rounds: a cold cook (into an empty output folder), the peer, the floor, so that the
    //    runs of one round see about the same load on a shared machine.
    let have_assimp = Command::new("assimp")
        .arg("version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok();
    let mut cold = Vec::new();
    let mut assimp = Vec::new();
    let mut floors = Vec::new();
    let mut logs = Vec::new();
    let (mut vs_assimp, mut vs_floor) = (Vec::new(), Vec::new());
    let show = |what: &str, i: usize, r: &Run| {
        eprintln!(
            "{what} {}: {} wall, {} CPU ({}), peak {:.0} MB",
            i + 1,
            secs(r.wall),
            secs(r.cpu),
            if r.ok { "ok" } else { "FAILED" },
            mb(r.max_rss)
        );
    };
    for i in 0..cold_reps.max(assimp_reps) {
        let mut cook = None;
        if i < cold_reps {
            let _ = std::fs::remove_dir_all(&out);
            let log = data.join(format!("cold-{i}.log"));
            let r = run(&mut build(), &log)?;
            let text = std::fs::read_to_string(&log).unwrap_or_default();
            show("cold cook", i, &r);
            if !r.ok {
                eprintln!("{text}");
            }
            logs.push(text);
            cold.push(r);
            cook = Some(r).filter(|r| r.ok);
        }
        if have_assimp && i < assimp_reps {
            let mut c = Command::new("assimp");
            c.arg("info").arg(&dae);
            let r = run(&mut c, &data.join(format!("assimp-{i}.log")))?;
            show("assimp info", i, &r);
            if let (Some(c), true) = (cook, r.ok) {
                vs_assimp.push(r.wall.as_secs_f64() / c.wall.as_secs_f64());
            }
            assimp.push(r);
        }
        if i < cold_reps {
            let r = run_floor(&dae, &data.join(format!("floor-{i}.log")))?;
            show("floor", i, &r);
            if let (Some(c), true) = (cook, r.ok) {
                vs_floor.push(c.wall.as_secs_f64() / r.wall.as_secs_f64());
            }
            floors.push(r);
        }
    }
    // The last cold cook left its pack in place (even when a later assimp run followed).
    if cold.last().is_some_and(|r| !r.ok) {
        let _ = std::fs::remove_dir_all(&out);
        run(&mut build(), &data.join("cold-last.log"))?;
    }
    let packs = packs_in(&out);
    let Some(cold_med) = median(&cold) else {
        return Err(format!("every cold cook failed; see {}", data.display()).into());
    };
    if packs.len() != 1 {
        return Err(format!(
            "expected one pack in {}, found {}",
            out.display(),
            packs.len()
        )
        .into());
    }
    let median_log = cold
        .iter()
        .zip(&logs)
        .find(|(r, _)| r.ok && r.wall == cold_med.wall)
        .map(|(_, l)| l.clone())
        .unwrap_or_default();
    let pack_size = std::fs::metadata(&packs[0])?.len();
    let cold_peak = cold
        .iter()
        .filter(|r| r.ok)
        .map(|r| r.max_rss)
        .max()
        .unwrap_or(0);

    // 2. No-op re-cooks: the pack is in place, nothing may change.
    let before = std::fs::metadata(&packs[0])?.modified()?;
    let mut noop = Vec::new();
    for i in 0..noop_reps {
        let r = run(&mut build(), &data.join(format!("noop-{i}.log")))?;
        noop.push(r);
    }
    let noop_med = median(&noop).ok_or("every no-op re-cook failed")?;
    let untouched =
        packs_in(&out).len() == 1 && std::fs::metadata(&packs[0])?.modified()? == before;

    let assimp_med = median(&assimp);
    let floor_med = median(&floors);

    // The report.
    let cold_s = cold_med.wall.as_secs_f64();
    let yes = |b: bool| if b { "yes" } else { "**no**" };
    let mut md = String::new();
    let _ = writeln!(md, "Machine: {}.", machine());
    let _ = writeln!(
        md,
        "Load average (1, 5, 15 min): {load_before} before, {} after.",
        load()
    );
    let _ = writeln!(
        md,
        "Input: `{}`, {n} × {n} quads, {:.1} MB; pack {:.1} MB.\n",
        dae.file_name().unwrap_or_default().to_string_lossy(),
        mb(size),
        mb(pack_size)
    );
    let _ = writeln!(md, "| measure | value | target | met |");
    let _ = writeln!(md, "|---|---|---|---|");
    let _ = writeln!(
        md,
        "| cold cook (median of {}) | {} = {:.1} MB/s ({} CPU) | | |",
        cold.iter().filter(|r| r.ok).count(),
        secs(cold_med.wall),
        mb(size) / cold_s,
        secs(cold_med.cpu)
    );
    match assimp_med {
        Some(a) => {
            let ratio = median_f64(&vs_assimp);
            let _ = writeln!(
                md,
                "| `assimp info` (median of {}) | {} = {:.1} MB/s ({} CPU) | | |",
                assimp.iter().filter(|r| r.ok).count(),
                secs(a.wall),
                mb(size) / a.wall.as_secs_f64(),
                secs(a.cpu)
            );
            let _ = writeln!(
                md,
                "| assimp / cooker, wall time (median of {} rounds) | {ratio:.2}× | ≥ 6× | {} |",
                vs_assimp.len(),
                yes(ratio >= 6.0)
            );
            let _ = writeln!(
                md,
                "| assimp / cooker, CPU time (for reference) | {:.2}× | | |",
                a.cpu.as_secs_f64() / cold_med.cpu.as_secs_f64().max(1e-9)
            );
        }
        None => {
            let why = if have_assimp {
                "failed"
            } else {
                "not installed"
            };
            let _ = writeln!(md, "| `assimp info` | {why} | | |");
        }
    }
    if let Some(f) = floor_med {
        let ratio = median_f64(&vs_floor);
        let _ = writeln!(
            md,
            "| floor, 1 thread: read, DOM, every number (median of {}) | {} = {:.1} MB/s ({} CPU), peak {:.0} MB | | |",
            floors.iter().filter(|r| r.ok).count(),
            secs(f.wall),
            mb(size) / f.wall.as_secs_f64(),
            secs(f.cpu),
            mb(f.max_rss)
        );
        let _ = writeln!(
            md,
            "| cooker / floor, wall time (median of {} rounds) | {ratio:.2}× | ≤ 2× | {} |",
            vs_floor.len(),
            yes(ratio <= 2.0)
        );
    }
    let peak_ratio = cold_peak as f64 / size as f64;
    let _ = writeln!(
        md,
        "| cooker peak RSS (max over cold cooks, mapped input included) | {:.0} MB = {:.2}× file | ≤ 2× | {} |",
        mb(cold_peak),
        peak_ratio,
        yes(peak_ratio <= 2.0)
    );
    if let Some(a) = assimp_med {
        let _ = writeln!(
            md,
            "| assimp peak RSS | {:.0} MB = {:.2}× file | | |",
            mb(a.max_rss),
            a.max_rss as f64 / size as f64
        );
    }
    let noop_ratio = noop_med.wall.as_secs_f64() / cold_s;
    let _ = writeln!(
        md,
        "| no-op re-cook (median of {}) | {} = {:.2} % of cold{} | ≤ 2 % | {} |",
        noop_reps,
        secs(noop_med.wall),
        noop_ratio * 100.0,
        if untouched {
            ""
        } else {
            " (**pack was rewritten**)"
        },
        yes(noop_ratio <= 0.02 && untouched)
    );
    let _ = writeln!(
        md,
        "| no-op peak RSS | {:.0} MB | | |",
        mb(noop_med.max_rss)
    );
    let _ = writeln!(md, "\n`cooker build --timings` of the median cold cook:\n");
    let _ = writeln!(md, "```text\n{}\n```", median_log.trim_end());
    println!("{md}");
    let report = data.join("cook-report.md");
    std::fs::write(&report, &md)?;
    eprintln!("report written to {}", report.display());
    Ok(())
}
