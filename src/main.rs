//! `shadelab`: the one-command demo of the whole pipeline.
//!
//! 1. Cooks the scenes under `assets/` (or the PATHs given) into `cache/`, through the cooker
//!    library and its cache (an unchanged scene only hashes).
//! 2. With a display, opens them in the player's window (F5 / Shift+F5 switch technique, E/Q
//!    switch scene, F7 next camera, Esc quits).
//! 3. Without one (or with `--headless`), renders every scene with every implemented technique
//!    from scene camera 0 into `shots/<scene>-<technique>.png`, prints a table of GPU pass
//!    timings and counters, and writes it as `shots/timings.csv`.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context as _, Result};
use clap::Parser;
use shadelab_runtime::render::{self, RenderOptions};
use shadelab_runtime::renderer::Technique;

#[derive(Parser)]
#[command(
    name = "shadelab",
    version,
    about = "Cook the bundled scenes and show them with every shading technique"
)]
struct Cli {
    /// Scenes to cook and show (`.dae` files or folders); default: assets/.
    paths: Vec<PathBuf>,
    /// Render images and print timings even when a display is available.
    #[arg(long)]
    headless: bool,
    /// Image size of the headless renders.
    #[arg(long, default_value = "640x360")]
    size: String,
    /// Folder of the headless renders and the timing CSV.
    #[arg(long, default_value = "shots")]
    out: PathBuf,
    /// Folder for cooked packs.
    #[arg(long, default_value = "cache")]
    cache: PathBuf,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("shadelab: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    let paths = if cli.paths.is_empty() {
        vec![PathBuf::from("assets")]
    } else {
        cli.paths.clone()
    };
    let options = shadelab_cooker::build::Options {
        out_dir: cli.cache.clone(),
        ..Default::default()
    };
    let log = |scene: &shadelab_cooker::build::SceneReport| {
        let what = match scene.status {
            shadelab_cooker::build::Status::Cooked => "cooked",
            shadelab_cooker::build::Status::Skipped => "cached",
            shadelab_cooker::build::Status::Failed => "FAILED",
        };
        eprintln!(
            "{what} {} ({}, {:.2} s)",
            scene.source.display(),
            scene.reason,
            scene.seconds
        );
    };
    let report = shadelab_cooker::build::build(&paths, &options, &log).context("cooking the scenes")?;
    let mut packs = Vec::new();
    for scene in &report.scenes {
        if let Some(pack) = &scene.pack {
            if scene.status != shadelab_cooker::build::Status::Failed {
                packs.push(pack.clone());
            }
        }
    }
    if packs.is_empty() {
        anyhow::bail!("no scene cooked");
    }
    let failed = !report.success();

    if !cli.headless && shadelab_runtime::app::has_display() {
        shadelab_runtime::app::run(packs, Technique::Forward).context("running the player window")?;
        return Ok(if failed {
            ExitCode::FAILURE
        } else {
            ExitCode::SUCCESS
        });
    }
    if !cli.headless {
        eprintln!(
            "no display ($DISPLAY and $WAYLAND_DISPLAY are unset): rendering headless into {}",
            cli.out.display()
        );
    }

    let (width, height) = render::parse_size(&cli.size)?;
    std::fs::create_dir_all(&cli.out).with_context(|| format!("creating {}", cli.out.display()))?;
    let ctx = shadelab_runtime::gpu::GpuContext::headless().context("opening a GPU adapter")?;
    eprintln!("adapter: {}", ctx.describe());

    let mut csv = String::from(
        "scene,technique,pass,gpu_ms,draw_calls,triangles,lights_in_view,target_bytes\n",
    );
    let mut table = String::new();
    let _ = writeln!(
        table,
        "{:<20} {:<18} {:>10} {:>7} {:>10} {:>7} {:>9}  passes (ms)",
        "scene", "technique", "gpu ms", "draws", "triangles", "lights", "targets"
    );
    for pack in &packs {
        let scene = pack
            .file_stem()
            .and_then(|s| s.to_str())
            .map(|s| s.rsplit_once('-').map_or(s, |(stem, _)| stem))
            .unwrap_or("scene")
            .to_string();
        for technique in Technique::implemented() {
            let options = RenderOptions {
                technique,
                width,
                height,
                ..Default::default()
            };
            let report = match render::render_pack_with(&ctx, pack, &options) {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("{scene} {technique}: {e}");
                    continue;
                }
            };
            let out = cli.out.join(format!("{scene}-{technique}.png"));
            report
                .image
                .save_png(&out)
                .with_context(|| format!("writing {}", out.display()))?;
            let total: f64 = report.passes.iter().map(|p| p.gpu_ms).sum();
            let c = &report.counters;
            let passes: Vec<String> = report
                .passes
                .iter()
                .map(|p| format!("{} {:.2}", p.name, p.gpu_ms))
                .collect();
            let _ = writeln!(
                table,
                "{:<20} {:<18} {:>10.3} {:>7} {:>10} {:>7} {:>8.1}M  {}",
                scene,
                technique.name(),
                total,
                c.draw_calls,
                c.triangles,
                c.lights_in_view,
                report.target_bytes as f64 / (1 << 20) as f64,
                passes.join(", ")
            );
            for p in &report.passes {
                let _ = writeln!(
                    csv,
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
    println!("{table}");
    let csv_path = cli.out.join("timings.csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    println!(
        "images and {} written to {}/ (GPU times on a software rasteriser say little about real GPUs)",
        csv_path.file_name().unwrap_or_default().to_string_lossy(),
        cli.out.display()
    );
    Ok(if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
