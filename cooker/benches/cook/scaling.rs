//! `BENCH_SCALING=1`: cold-cook time and peak memory against input size, and the corpus against
//! the thread count, with charts (see the benchmark's module doc).

use super::{
    env_usize, grid, load, machine, mb, median, median_f64, run, run_floor, secs, target_dir, Run,
};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// One input size's figures.
struct Size {
    n: usize,
    bytes: u64,
    cook: Run,
    floor: Option<Run>,
    /// The median of the rounds' cook / floor ratios (as the main report takes its ratios: a
    /// drift of the machine's speed then falls on both sides of each).
    ratio: Option<f64>,
    /// Peak over the cold cooks.
    peak: u64,
    rounds: usize,
}

fn list(name: &str, default: &str) -> Vec<usize> {
    std::env::var(name)
        .unwrap_or_else(|_| default.into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .filter(|&n| n > 0)
        .collect()
}

pub fn run_all() -> Result<(), Box<dyn std::error::Error>> {
    let reps = env_usize("BENCH_SCALING_REPS", 3);
    let data = target_dir().join("bench-data");
    std::fs::create_dir_all(&data)?;
    let charts = std::env::var_os("BENCH_CHART_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| data.clone());
    std::fs::create_dir_all(&charts)?;
    let cooker = env!("CARGO_BIN_EXE_cooker");
    let keep = std::env::var_os("BENCH_KEEP_DATA").is_some();
    let load_before = load();
    let mut sizes = Vec::new();
    for n in list("BENCH_SIZES", "316,1000,3162") {
        let dae = grid(&data, n)?;
        let bytes = std::fs::metadata(&dae)?.len();
        let rounds = if bytes > 500_000_000 { 1 } else { reps };
        let out = data.join(format!("scaling-out-{n}"));
        let (mut cooks, mut floors) = (Vec::new(), Vec::new());
        for i in 0..rounds {
            let _ = std::fs::remove_dir_all(&out);
            let mut c = Command::new(cooker);
            c.arg("build").arg(&dae).arg("--out").arg(&out).arg("-q");
            let r = run(&mut c, &data.join(format!("scaling-{n}-{i}.log")))?;
            eprintln!(
                "grid {n} ({:.0} MB) cook {}: {} wall, {} CPU, peak {:.0} MB{}",
                mb(bytes),
                i + 1,
                secs(r.wall),
                secs(r.cpu),
                mb(r.max_rss),
                if r.ok { "" } else { " FAILED" }
            );
            cooks.push(r);
            let f = run_floor(&dae, &data.join(format!("scaling-floor-{n}-{i}.log")))?;
            eprintln!(
                "grid {n} floor {}: {} wall, peak {:.0} MB",
                i + 1,
                secs(f.wall),
                mb(f.max_rss)
            );
            floors.push(f);
        }
        let _ = std::fs::remove_dir_all(&out);
        if bytes > 500_000_000 && !keep {
            let _ = std::fs::remove_file(&dae);
        }
        let Some(cook) = median(&cooks) else {
            return Err(format!("every cook of {} failed", dae.display()).into());
        };
        let peak = cooks
            .iter()
            .filter(|r| r.ok)
            .map(|r| r.max_rss)
            .max()
            .unwrap_or(0);
        let ratios: Vec<f64> = cooks
            .iter()
            .zip(&floors)
            .filter(|(c, f)| c.ok && f.ok)
            .map(|(c, f)| c.wall.as_secs_f64() / f.wall.as_secs_f64())
            .collect();
        sizes.push(Size {
            n,
            bytes,
            cook,
            floor: median(&floors),
            ratio: (!ratios.is_empty()).then(|| median_f64(&ratios)),
            peak,
            rounds,
        });
    }

    // The corpus against the thread count, rounds interleaved.
    let corpus = std::env::var_os("BENCH_CORPUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/corpus"));
    let corpus = corpus.canonicalize().unwrap_or(corpus);
    let threads = list("BENCH_THREADS", "1,2");
    let mut corpus_runs: Vec<Vec<Run>> = vec![Vec::new(); threads.len()];
    let mut summary = String::new();
    if corpus.is_dir() {
        for i in 0..reps {
            for (k, &t) in threads.iter().enumerate() {
                let out = data.join(format!("corpus-out-{t}"));
                let log = data.join(format!("corpus-{t}-{i}.log"));
                let mut c = Command::new(cooker);
                c.arg("build")
                    .arg(&corpus)
                    .arg("--out")
                    .arg(&out)
                    .arg("--force")
                    .arg("-q")
                    .arg("--jobs")
                    .arg(t.to_string());
                let mut r = run(&mut c, &log)?;
                // Scenes of the corpus fail on purpose (the exit status says so): the run
                // counts when the build got to its summary.
                let text = std::fs::read_to_string(&log).unwrap_or_default();
                if let Some(line) = text.lines().rev().find(|l| l.contains(" cooked, ")) {
                    r.ok = true;
                    summary = line.split(';').next().unwrap_or(line).to_string();
                }
                eprintln!(
                    "corpus, {t} thread(s), round {}: {} wall, {} CPU, peak {:.0} MB",
                    i + 1,
                    secs(r.wall),
                    secs(r.cpu),
                    mb(r.max_rss)
                );
                corpus_runs[k].push(r);
            }
        }
        for &t in &threads {
            let _ = std::fs::remove_dir_all(data.join(format!("corpus-out-{t}")));
        }
    }

    // The report.
    let mut md = String::new();
    let _ = writeln!(md, "Machine: {}.", machine());
    let _ = writeln!(
        md,
        "Load average (1, 5, 15 min): {load_before} before, {} after.\n",
        load()
    );
    let _ = writeln!(
        md,
        "| grid N | file | rounds | cold cook (median) | MB/s | CPU | floor, 1 thread (median) | cook / floor (median of the rounds' ratios) | peak RSS | peak / file |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    for s in &sizes {
        let _ = writeln!(
            md,
            "| {} | {:.1} MB | {} | {} | {:.1} | {} | {} | {} | {:.0} MB | {:.2}× |",
            s.n,
            mb(s.bytes),
            s.rounds,
            secs(s.cook.wall),
            mb(s.bytes) / s.cook.wall.as_secs_f64(),
            secs(s.cook.cpu),
            s.floor.map_or("failed".into(), |f| secs(f.wall)),
            s.ratio.map_or("".into(), |r| format!("{r:.2}×")),
            mb(s.peak),
            s.peak as f64 / s.bytes as f64
        );
    }
    if !corpus_runs.iter().all(Vec::is_empty) {
        let _ = writeln!(
            md,
            "\nCorpus `{}` (`cooker build --force --jobs T`, median of {reps} interleaved rounds; {summary}):\n",
            corpus.display()
        );
        let _ = writeln!(md, "| threads | wall | CPU | speed-up | peak RSS |");
        let _ = writeln!(md, "|---|---|---|---|---|");
        let base = median(&corpus_runs[0]).map(|r| r.wall.as_secs_f64());
        for (&t, runs) in threads.iter().zip(&corpus_runs) {
            if let Some(r) = median(runs) {
                let _ = writeln!(
                    md,
                    "| {t} | {} | {} | {:.2}× | {:.0} MB |",
                    secs(r.wall),
                    secs(r.cpu),
                    base.map_or(f64::NAN, |b| b / r.wall.as_secs_f64()),
                    mb(r.max_rss)
                );
            }
        }
    }
    println!("{md}");
    std::fs::write(data.join("scaling-report.md"), &md)?;
    draw_sizes(&charts.join("cooker_scaling"), &sizes)?;
    let corpus_points: Vec<(usize, f64)> = threads
        .iter()
        .zip(&corpus_runs)
        .filter_map(|(&t, runs)| median(runs).map(|r| (t, r.wall.as_secs_f64())))
        .collect();
    if !corpus_points.is_empty() {
        draw_threads(&charts.join("cooker_corpus_threads"), &corpus_points)?;
    }
    eprintln!(
        "report written to {}; charts in {}",
        data.join("scaling-report.md").display(),
        charts.display()
    );
    Ok(())
}

static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

type Draw = Result<(), Box<dyn std::error::Error>>;

fn register_font() {
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
}

macro_rules! both {
    ($stem:expr, $size:expr, |$root:ident| $body:block) => {{
        register_font();
        let mut svg = String::new();
        {
            let $root = SVGBackend::with_string(&mut svg, $size).into_drawing_area();
            $body
            $root.present()?;
        }
        std::fs::write($stem.with_extension("svg"), svg)?;
        let mut pixels = vec![0u8; ($size.0 * $size.1 * 3) as usize];
        {
            let $root = BitMapBackend::with_buffer(&mut pixels, $size).into_drawing_area();
            $body
            $root.present()?;
        }
        image::RgbImage::from_raw($size.0, $size.1, pixels)
            .ok_or("pixel buffer of the wrong size")?
            .save_with_format($stem.with_extension("png"), image::ImageFormat::Png)?;
    }};
}

/// Cold cook and floor time, and peak memory, against file size (log–log).
fn draw_sizes(stem: &Path, sizes: &[Size]) -> Draw {
    if sizes.is_empty() {
        return Ok(());
    }
    let x_max = sizes.iter().map(|s| mb(s.bytes)).fold(1.0, f64::max) * 1.5;
    let x_min = sizes.iter().map(|s| mb(s.bytes)).fold(f64::MAX, f64::min) / 1.5;
    let t_max = sizes
        .iter()
        .map(|s| s.cook.wall.as_secs_f64())
        .fold(0.01, f64::max)
        * 2.0;
    let t_min = sizes
        .iter()
        .filter_map(|s| s.floor.map(|f| f.wall.as_secs_f64()))
        .fold(f64::MAX, f64::min)
        .min(t_max)
        / 2.0;
    let m_max = sizes
        .iter()
        .map(|s| mb(s.peak).max(2.0 * mb(s.bytes)))
        .fold(1.0, f64::max)
        * 1.5;
    let m_min = x_min;
    let cook: Vec<(f64, f64)> = sizes
        .iter()
        .map(|s| (mb(s.bytes), s.cook.wall.as_secs_f64()))
        .collect();
    let floor: Vec<(f64, f64)> = sizes
        .iter()
        .filter_map(|s| s.floor.map(|f| (mb(s.bytes), f.wall.as_secs_f64())))
        .collect();
    let peak: Vec<(f64, f64)> = sizes.iter().map(|s| (mb(s.bytes), mb(s.peak))).collect();
    let size = (960u32, 400u32);
    both!(stem, size, |root| {
        root.fill(&WHITE)?;
        let (left, right) = root.split_horizontally(480);
        let mut c = ChartBuilder::on(&left)
            .caption("cold cook against input size", ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d((x_min..x_max).log_scale(), (t_min..t_max).log_scale())?;
        c.configure_mesh()
            .x_desc("input (MB)")
            .y_desc("wall time (s)")
            .label_style(("sans-serif", 12))
            .draw()?;
        c.draw_series(LineSeries::new(cook.clone(), BLUE.stroke_width(2)))?
            .label("cooker (both cores)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
        c.draw_series(cook.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))?;
        c.draw_series(LineSeries::new(floor.clone(), RED.stroke_width(2)))?
            .label("floor (1 thread)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RED.stroke_width(2)));
        c.draw_series(floor.iter().map(|&p| Circle::new(p, 4, RED.filled())))?;
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()?;
        let mut c = ChartBuilder::on(&right)
            .caption("peak memory against input size", ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d((x_min..x_max).log_scale(), (m_min..m_max).log_scale())?;
        c.configure_mesh()
            .x_desc("input (MB)")
            .y_desc("peak resident set (MB)")
            .label_style(("sans-serif", 12))
            .draw()?;
        let line = |k: f64| vec![(x_min, k * x_min), (x_max, k * x_max)];
        c.draw_series(LineSeries::new(line(2.0), BLACK.mix(0.5).stroke_width(1)))?
            .label("2 × file (target)")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], BLACK.mix(0.5).stroke_width(1))
            });
        c.draw_series(LineSeries::new(line(1.0), BLACK.mix(0.25).stroke_width(1)))?
            .label("1 × file")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], BLACK.mix(0.25).stroke_width(1))
            });
        c.draw_series(LineSeries::new(peak.clone(), BLUE.stroke_width(2)))?
            .label("cooker peak RSS")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
        c.draw_series(peak.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))?;
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()?;
    });
    Ok(())
}

/// The corpus's wall time against the thread count.
fn draw_threads(stem: &Path, points: &[(usize, f64)]) -> Draw {
    let t_max = points.iter().map(|p| p.1).fold(0.01, f64::max) * 1.2;
    let n_max = points.iter().map(|p| p.0).max().unwrap_or(1) as f64 + 0.5;
    let xs: Vec<(f64, f64)> = points.iter().map(|&(t, s)| (t as f64, s)).collect();
    let size = (480u32, 360u32);
    both!(stem, size, |root| {
        root.fill(&WHITE)?;
        let mut c = ChartBuilder::on(&root)
            .caption("corpus cook against threads", ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(0.5f64..n_max, 0f64..t_max)?;
        c.configure_mesh()
            .x_desc("worker threads (--jobs)")
            .y_desc("wall time (s)")
            .x_labels(points.len().max(2))
            .label_style(("sans-serif", 12))
            .draw()?;
        c.draw_series(LineSeries::new(xs.clone(), BLUE.stroke_width(2)))?;
        c.draw_series(xs.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))?;
    });
    Ok(())
}
