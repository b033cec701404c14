//! `player`: open cooked packs in a window, or render them headless.
//!
//! ```text
//! player [PATH] [--renderer NAME]            window; PATH = pack, .dae or folder (default: assets/)
//! player PACK --measure-load [--size WxH]    open + validate, upload, first frame, separately
//! player render PACK --renderer NAME [--camera N] [--size WxH] [--time T] --out FILE.png
//!               [--inferred-scale S] [--gbuffer-normals ENC] [--light-buffers FORMAT]
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use shadelab_runtime::render::{self, RenderOptions};
use shadelab_runtime::renderer::gbuffer::{LightFormat, NormalEncoding};
use shadelab_runtime::renderer::{GBufferSettings, Technique};

#[derive(Parser)]
#[command(
    name = "player",
    version,
    about = "shadelab's player: renders cooked packs with four shading techniques",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// A pack, a .dae or a folder of them (cooked into cache/ first); default: the bundled
    /// scenes of assets/.
    path: Option<PathBuf>,
    /// Technique to start with.
    #[arg(long, default_value = "forward")]
    renderer: Technique,
    /// Print the load timings of PATH (a pack) instead of opening a window.
    #[arg(long)]
    measure_load: bool,
    /// Frame size for --measure-load.
    #[arg(long, default_value = "1280x720")]
    size: String,
    /// Folder for cooked packs.
    #[arg(long, default_value = "cache")]
    cache: PathBuf,
}

#[derive(Subcommand)]
enum Cmd {
    /// Render one frame headless and write it as an 8-bit sRGB PNG.
    Render {
        pack: PathBuf,
        /// forward, deferred-shading, deferred-lighting or inferred-lighting.
        #[arg(long, default_value = "forward")]
        renderer: Technique,
        /// Scene camera, counted from 0 in document order (default: 0, or a view framing the
        /// scene when it has none).
        #[arg(long)]
        camera: Option<usize>,
        #[arg(long, default_value = "1280x720")]
        size: String,
        /// Animation time in seconds.
        #[arg(long, default_value_t = 0.0)]
        time: f64,
        #[arg(long)]
        out: PathBuf,
        /// Inferred lighting's G-buffer and light-buffer resolution per axis (0.1–1).
        #[arg(long, default_value_t = GBufferSettings::DEFAULT_INFERRED_SCALE)]
        inferred_scale: f32,
        /// G-buffer normals of the deferred techniques: octahedral16, rgba8 or rgba16f.
        #[arg(long, default_value = "octahedral16")]
        gbuffer_normals: NormalEncoding,
        /// Light buffers of deferred and inferred lighting: rgba16f, rgba32f or rg11b10f.
        #[arg(long, default_value = "rgba16f")]
        light_buffers: LightFormat,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Some(Cmd::Render {
            pack,
            renderer,
            camera,
            size,
            time,
            out,
            inferred_scale,
            gbuffer_normals,
            light_buffers,
        }) => {
            let (width, height) = render::parse_size(&size)?;
            let options = RenderOptions {
                technique: renderer,
                camera,
                width,
                height,
                time,
                check_finite: false,
            };
            let settings = GBufferSettings {
                normal_encoding: gbuffer_normals,
                light_format: light_buffers,
                inferred_scale,
            };
            let report = render::render_to_file_with(&pack, &options, &settings, &out)?;
            print!("{}", report.text());
            if renderer != Technique::Forward {
                println!("deferred settings: {}", settings.line());
            }
            println!("wrote {}", out.display());
            Ok(())
        }
        None if cli.measure_load => {
            let pack = cli
                .path
                .context("--measure-load needs a pack: player PACK --measure-load")?;
            let (width, height) = render::parse_size(&cli.size)?;
            let options = RenderOptions {
                technique: cli.renderer,
                width,
                height,
                ..RenderOptions::default()
            };
            print!("{}", render::measure_load(&pack, &options)?);
            Ok(())
        }
        None => {
            if !shadelab_runtime::app::has_display() {
                // Say so before cooking anything.
                anyhow::bail!("{}", shadelab_runtime::app::NO_DISPLAY);
            }
            let packs = shadelab_runtime::cook::packs_for(cli.path.as_deref(), &cli.cache)?;
            shadelab_runtime::app::run(packs, cli.renderer)?;
            Ok(())
        }
    }
}
