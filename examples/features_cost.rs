//! What simulating only a scene's own features saves (docs/FEATURES.md, issue 12), from one
//! command:
//!
//! ```sh
//! cargo run --release --example features_cost -- assets/showroom.dae [--size 640x360] [--frames 20]
//! ```
//!
//! Cooks the scene with the cooker library, then builds its everything-on copy: every mesh
//! given the UV, tangent and colour streams it lacks (zeros, +X tangents and white) and every
//! feature bit set,
//! drawn with the player's `--all-features` (every material and light variant the streams
//! allow, placeholder textures, no pass skipped). Prints, for both builds, the pack size and
//! vertex bytes, and per technique the shader variants compiled, the passes recorded, the
//! shader and pipeline creation time and the steady-state frame time (wall and GPU medians,
//! measured as `player bench` measures a row), with the ratio everything-on ÷ own.

use std::path::PathBuf;

use anyhow::Context as _;
use shadelab_format as format;
use shadelab_runtime::bench::features::{self, FeatureCost};
use shadelab_runtime::bench::run::BenchOptions;
use shadelab_runtime::info::{self, InfoOptions};
use shadelab_runtime::PackFile;

/// The everything-on build of `pack`: every stream on every mesh, every feature bit.
fn everything_on(mut pack: format::Pack) -> format::Pack {
    for m in &mut pack.meshes {
        let n = m.vertex_count as usize;
        if m.uvs.is_none() {
            m.uvs = Some(format::Blob::from_f32s(&vec![0.0; n * 2]));
        }
        if m.tangents.is_none() {
            m.tangents = Some(format::Blob::from_f32s(&[1.0, 0.0, 0.0, 1.0].repeat(n)));
        }
        if m.colors.is_none() {
            m.colors = Some(format::Blob::from_f32s(&vec![1.0; n * 4]));
        }
    }
    pack.features = (1 << format::features::NAMES.len()) - 1;
    pack
}

fn vertex_bytes(path: &std::path::Path) -> anyhow::Result<u64> {
    let file = PackFile::open(path)?;
    let v = info::info(path, file.pack(), &InfoOptions::default())?;
    Ok(v["vertex_bytes"].as_u64().unwrap_or(0))
}

fn main() -> anyhow::Result<()> {
    shadelab_runtime::startup::init();
    let mut args = std::env::args().skip(1);
    let mut dae = PathBuf::from("assets/showroom.dae");
    let mut options = BenchOptions {
        frames: 20,
        ..BenchOptions::default()
    };
    while let Some(a) = args.next() {
        match a.as_str() {
            "--size" => {
                let s = args.next().context("--size needs WxH")?;
                (options.width, options.height) = shadelab_runtime::headless::parse_size(&s)?;
            }
            "--frames" => {
                options.frames = args.next().context("--frames needs N")?.parse()?;
            }
            _ => dae = PathBuf::from(a),
        }
    }
    let own =
        shadelab_cooker::build::cook_file(&dae, &shadelab_cooker::settings::Settings::default())
            .with_context(|| format!("cooking {}", dae.display()))?;
    let all = everything_on(own.clone());
    let dir = tempfile::tempdir()?;
    let own_path = dir.path().join("own.pack");
    let all_path = dir.path().join("all.pack");
    std::fs::write(&own_path, format::to_bytes(&own)?)?;
    std::fs::write(&all_path, format::to_bytes(&all)?)?;
    let ctx = shadelab_runtime::GpuContext::headless()?;
    println!("scene: {}", dae.display());
    println!("adapter: {}", ctx.describe());
    println!(
        "size {}x{}, {} measured frames after the warm-up, the scene's own lights and camera",
        options.width, options.height, options.frames
    );
    let own_size = std::fs::metadata(&own_path)?.len();
    let all_size = std::fs::metadata(&all_path)?.len();
    let (own_vb, all_vb) = (vertex_bytes(&own_path)?, vertex_bytes(&all_path)?);
    println!();
    println!("| | own features | everything on | ratio |");
    println!("|---|---|---|---|");
    println!(
        "| pack bytes | {own_size} | {all_size} | {:.2} |",
        all_size as f64 / own_size as f64
    );
    println!(
        "| vertex bytes | {own_vb} | {all_vb} | {:.2} |",
        all_vb as f64 / own_vb.max(1) as f64
    );
    let own_cost = features::measure(&ctx, &own_path, false, &options)?;
    let all_cost = features::measure(&ctx, &all_path, true, &options)?;
    println!();
    println!(
        "| technique | variants own / all | passes own / all | pipelines ms own / all | frame ms own / all (ratio) | GPU ms own / all (ratio) |"
    );
    println!("|---|---|---|---|---|---|");
    for (o, a) in own_cost.iter().zip(&all_cost) {
        let ratio = |a: f64, o: f64| if o > 0.0 { a / o } else { f64::NAN };
        let FeatureCost { technique, .. } = o;
        println!(
            "| {technique} | {} / {} | {} / {} | {:.1} / {:.1} | {:.2} / {:.2} ({:.2}) | {:.2} / {:.2} ({:.2}) |",
            o.variants,
            a.variants,
            o.passes,
            a.passes,
            o.pipeline_ms,
            a.pipeline_ms,
            o.frame_ms.median,
            a.frame_ms.median,
            ratio(a.frame_ms.median, o.frame_ms.median),
            o.gpu_ms.median,
            a.gpu_ms.median,
            ratio(a.gpu_ms.median, o.gpu_ms.median),
        );
    }
    Ok(())
}
