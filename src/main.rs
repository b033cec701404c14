//! `shadelab`: the one-command demo of the whole pipeline.
//!
//! 1. Cooks the PATHs given, else the default scenes (`assets/` in the current folder, else
//!    the bundled scenes of the build: [`shadelab_runtime::cook::default_scenes`]), into
//!    `cache/`, through the cooker library and its cache (an unchanged scene only hashes).
//! 2. With a display, opens them in the player's window (F5 / Shift+F5 switch technique, E/Q
//!    switch scene, F7 next camera, Esc quits).
//! 3. Without one (or with `--headless`), renders every scene with every technique from scene
//!    camera 0 into `shots/<scene>-<technique>.png`, prints a table of GPU pass timings and
//!    counters, and writes it as `shots/timings.csv`;
//! 4. then runs the comparison in short: `player bench --quick` over the same scenes (1, 16
//!    and 64 generated lights, 320 × 180, steady state), printing its table and writing its
//!    CSV, JSON and charts into `shots/` beside the images (`--no-bench` skips it; `player
//!    bench` runs the full one).
//!
//! The deferred techniques take the player's precision options (`--inferred-scale`,
//! `--gbuffer-normals`, `--light-buffers`) in both modes, and `--backend vulkan|gl` and
//! `--adapter NAME` choose what renders, as they do for the player.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context as _, Result};
use clap::Parser;
use shadelab_cooker::build::{SceneReport, Status};
use shadelab_runtime::bench::{self, BenchOptions, BenchScene};
use shadelab_runtime::headless::{self, Headless, HeadlessOptions, RenderReport};
use shadelab_runtime::progress::Progress;
use shadelab_runtime::renderer::settings::SettingsArgs;
use shadelab_runtime::renderer::{GBufferSettings, Technique};
use shadelab_runtime::{GpuContext, GpuOptions};

#[derive(Parser)]
#[command(
    name = "shadelab",
    version,
    about = "Cook the bundled scenes and show them with every shading technique"
)]
struct Cli {
    /// Scenes to cook and show (`.dae` files or folders); default: assets/ of the current
    /// folder, else the bundled scenes of the build.
    #[arg(value_name = "PATH")]
    paths: Vec<PathBuf>,
    /// Render images and print timings even when a display is available.
    #[arg(long)]
    headless: bool,
    /// Image size of the headless renders, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x360", value_name = "WxH")]
    size: String,
    /// Folder of the headless renders, the timing CSV and the comparison's files.
    #[arg(long, default_value = "shots", value_name = "DIR")]
    out: PathBuf,
    /// Folder for cooked packs.
    #[arg(long, default_value = "cache", value_name = "DIR")]
    cache: PathBuf,
    /// Skip the short light sweep after the headless renders.
    #[arg(long)]
    no_bench: bool,
    /// Open the packs without checking their content hash (as `player --no-verify-hash`).
    #[arg(long)]
    no_verify_hash: bool,
    #[command(flatten)]
    settings: SettingsArgs,
    #[command(flatten)]
    gpu: GpuOptions,
}

fn main() -> ExitCode {
    // First, while single-threaded: default SIGPIPE, a private XDG_RUNTIME_DIR when unset.
    shadelab_runtime::startup::init();
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("shadelab: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The three steps of the crate doc; fails (after showing what cooked) when a scene failed.
fn run(cli: Cli) -> Result<ExitCode> {
    shadelab_runtime::pack::set_verify_hash_default(!cli.no_verify_hash);
    let (scenes, failed) = cook(&cli)?;
    let packs: Vec<PathBuf> = scenes.iter().map(|s| s.pack.clone()).collect();
    let settings = cli.settings.settings();
    if !cli.headless && shadelab_runtime::app::has_display() {
        shadelab_runtime::app::run(
            packs,
            shadelab_runtime::app::WindowOptions {
                technique: Technique::Forward,
                settings,
                gpu: cli.gpu.clone(),
                headlight: cli.settings.headlight(),
                cache: cli.cache.clone(),
                ..Default::default()
            },
        )
        .context("running the player window")?;
    } else {
        if !cli.headless {
            eprintln!(
                "no display ($DISPLAY and $WAYLAND_DISPLAY are unset): rendering headless into {}",
                cli.out.display()
            );
        }
        let session = render_shots(&cli, &packs, &settings)?;
        if !cli.no_bench {
            short_sweep(&cli, session.context(), &scenes, &settings)?;
        }
    }
    Ok(if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

/// Step 1: cooks the PATHs (default `assets/`) into the cache, logging each scene; returns
/// the scenes that cooked (pack and source) and whether any scene failed.
fn cook(cli: &Cli) -> Result<(Vec<BenchScene>, bool)> {
    // The same default as the player's: assets/ here, else the bundled scenes of the build.
    let paths = shadelab_runtime::cook::scene_paths(&cli.paths)?;
    let options = shadelab_cooker::build::Options {
        out_dir: cli.cache.clone(),
        ..Default::default()
    };
    eprintln!(
        "cooking {} into {}",
        paths
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        cli.cache.display()
    );
    // "up to date", as the cooker says.
    let log = |scene: &SceneReport| match scene.status {
        Status::Skipped => eprintln!("up to date {}", scene.source.display()),
        Status::Cooked | Status::Fetched | Status::Failed => eprintln!(
            "{} {} ({}, {:.2} s)",
            if scene.status == Status::Cooked {
                "cooked"
            } else {
                "FAILED"
            },
            scene.source.display(),
            scene.reason,
            scene.seconds
        ),
    };
    let report =
        shadelab_cooker::build::build(&paths, &options, &log).context("cooking the scenes")?;
    if report.orphans.files > 0 {
        eprintln!(
            "removed {} of interrupted cooks from {} ({} bytes)",
            shadelab_format::count(
                report.orphans.files,
                "orphaned temporary file",
                "orphaned temporary files"
            ),
            cli.cache.display(),
            report.orphans.bytes
        );
    }
    let packs: Vec<BenchScene> = report
        .scenes
        .iter()
        .filter(|scene| scene.status != Status::Failed)
        .filter_map(|scene| {
            scene.pack.clone().map(|pack| BenchScene {
                pack,
                source: Some(scene.source.clone()),
            })
        })
        .collect();
    if packs.is_empty() {
        anyhow::bail!("no scene cooked");
    }
    Ok((packs, !report.success()))
}

/// The scene's name in file names and the table: the pack's stem without its hash.
fn scene_name(pack: &Path) -> String {
    pack.file_stem()
        .and_then(|s| s.to_str())
        .map(|s| s.rsplit_once('-').map_or(s, |(stem, _)| stem))
        .unwrap_or("scene")
        .to_string()
}

/// The timing table printed at the end and its CSV twin.
struct Timings {
    table: String,
    csv: String,
}

impl Timings {
    fn new() -> Timings {
        let mut table = String::new();
        let _ = writeln!(
            table,
            "{:<20} {:<18} {:>10} {:>7} {:>10} {:>7} {:>9}  passes (ms)",
            "scene", "technique", "gpu ms", "draws", "triangles", "lights", "targets"
        );
        Timings {
            table,
            csv: String::from(
                "scene,technique,pass,gpu_ms,draw_calls,triangles,lights_in_view,target_bytes\n",
            ),
        }
    }

    /// One table row and one CSV line per pass of a frame.
    fn add(&mut self, scene: &str, technique: Technique, report: &RenderReport) {
        let total: f64 = report.passes.iter().map(|p| p.gpu_ms).sum();
        let c = &report.counters;
        let passes: Vec<String> = report
            .passes
            .iter()
            .map(|p| format!("{} {:.2}", p.name, p.gpu_ms))
            .collect();
        let _ = writeln!(
            self.table,
            "{:<20} {:<18} {:>10.3} {:>7} {:>10} {:>7} {:>9}  {}",
            scene,
            technique.name(),
            total,
            c.draw_calls,
            c.triangles,
            c.lights_in_view,
            shadelab_format::size(report.target_bytes),
            passes.join(", ")
        );
        for p in &report.passes {
            let _ = writeln!(
                self.csv,
                "{scene},{},{},{:.4},{},{},{},{}",
                technique.name(),
                p.name,
                p.gpu_ms,
                c.draw_calls,
                c.triangles,
                c.lights_in_view,
                report.target_bytes
            );
        }
    }
}

/// Step 3: every scene with every technique into `--out`, then the table and the CSV; returns
/// the session for step 4.
fn render_shots(cli: &Cli, packs: &[PathBuf], settings: &GBufferSettings) -> Result<Headless> {
    let (width, height) = headless::parse_size(&cli.size)?;
    std::fs::create_dir_all(&cli.out).with_context(|| format!("creating {}", cli.out.display()))?;
    let session = Headless::new_with(&cli.gpu).context("opening a GPU adapter")?;
    eprintln!("adapter: {}", session.context().describe());
    let mut timings = Timings::new();
    let progress = Progress::auto("shots", (packs.len() * Technique::ALL.len()) as u64);
    for pack in packs {
        let scene = scene_name(pack);
        for technique in Technique::ALL {
            progress.item();
            progress.step(format!("{scene} {technique}"));
            let options = HeadlessOptions {
                technique,
                width,
                height,
                settings: *settings,
                headlight: cli.settings.headlight(),
                ..Default::default()
            };
            let report = match session.render(pack, &options) {
                Ok(r) => r,
                Err(e) => {
                    progress.println(format!("{scene} {technique}: {e}"));
                    continue;
                }
            };
            for w in &report.fallbacks {
                progress.println(format!("warning: {w}"));
            }
            let out = cli.out.join(format!("{scene}-{technique}.png"));
            report
                .image
                .save_png(&out)
                .with_context(|| format!("writing {}", out.display()))?;
            timings.add(&scene, technique, &report);
        }
    }
    progress.finish();
    println!("{}", timings.table);
    let csv_path = cli.out.join("timings.csv");
    std::fs::write(&csv_path, timings.csv)
        .with_context(|| format!("writing {}", csv_path.display()))?;
    println!(
        "images and {} written to {}/ (GPU times on a software rasteriser say little about real GPUs)",
        csv_path.file_name().unwrap_or_default().to_string_lossy(),
        cli.out.display()
    );
    Ok(session)
}

/// Step 4: the comparison in short, into `--out`.
fn short_sweep(
    cli: &Cli,
    ctx: &GpuContext,
    scenes: &[BenchScene],
    settings: &GBufferSettings,
) -> Result<()> {
    let options = BenchOptions {
        lights: vec![1, 16, 64],
        width: 320,
        height: 180,
        settings: *settings,
        ..BenchOptions::default()
    }
    .quick();
    // About a minute on a 2-core CPU rasteriser: warm-up capped at 2 s per row.
    let options = BenchOptions {
        max_warmup_time: std::time::Duration::from_secs(2),
        ..options
    };
    let job = bench::Job {
        paths: Vec::new(),
        cache: cli.cache.clone(),
        options,
        out: cli.out.clone(),
        accuracy: false,
        compare: None,
        charts: bench::charts::ChartOptions::default(),
        progress: true,
    };
    eprintln!(
        "comparison: a short light sweep (1, 16, 64 lights at 320x180, steady state; `player bench` runs the full one)"
    );
    let outcome = bench::run_scenes(ctx, scenes, &job).context("the light sweep")?;
    print!("{}", bench::output::table(&outcome.report));
    let charts: Vec<String> = outcome
        .files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "png"))
        .map(|f| f.display().to_string())
        .collect();
    println!(
        "comparison written to {}/: bench.csv, bench.json, one CSV per technique and scene, and the charts {}",
        cli.out.display(),
        charts.join(", ")
    );
    Ok(())
}
