//! `player`: open cooked packs in a window, or render them headless.
//!
//! ```text
//! player [PATH] [--renderer NAME]            window; PATH = pack, .dae or folder (default: assets/)
//! player PACK --measure-load [--size WxH] [--json]   open + validate, upload, first frame, memory
//! player render PACK --renderer NAME [--camera N] [--size WxH] [--time T] --out FILE.png
//! player load PATH... [--size WxH] [--renderer NAME|all] [--out DIR] [--json]   cook + load table
//!
//! each also takes the precision settings: [--inferred-scale S] [--gbuffer-normals ENC]
//! [--light-buffers FORMAT]
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use shadelab_runtime::headless::{self, Headless, HeadlessOptions, RenderReport};
use shadelab_runtime::renderer::settings::SettingsArgs;
use shadelab_runtime::renderer::Technique;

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
    /// With --measure-load: print one JSON object instead of the text.
    #[arg(long, requires = "measure_load")]
    json: bool,
    /// Frame size for --measure-load.
    #[arg(long, default_value = "1280x720")]
    size: String,
    /// Folder for cooked packs.
    #[arg(long, default_value = "cache")]
    cache: PathBuf,
    #[command(flatten)]
    settings: SettingsArgs,
}

#[derive(Subcommand)]
enum Cmd {
    /// Render one frame headless and write it as an 8-bit sRGB PNG.
    Render {
        pack: PathBuf,
        #[arg(long, default_value = "forward", help = technique_list())]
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
        #[command(flatten)]
        settings: SettingsArgs,
    },
    /// Cook each scene cold and measure its load in a fresh process: one table per scene
    /// (cook phases, load steps, peak memory), written to OUT/load.csv and OUT/load.json.
    Load(shadelab_runtime::load_table::LoadArgs),
}

/// "forward, deferred-shading, … or inferred-lighting", from [`Technique::ALL`].
fn technique_list() -> String {
    let names = Technique::ALL.map(Technique::name);
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => names.join(""),
    }
}

/// Prints the fallbacks the renderer made (to stderr, as warnings).
fn print_fallbacks(report: &RenderReport) {
    for w in &report.fallbacks {
        eprintln!("warning: {w}");
    }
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
            settings,
        }) => {
            let (width, height) = headless::parse_size(&size)?;
            let options = HeadlessOptions {
                technique: renderer,
                camera,
                width,
                height,
                time,
                check_finite: false,
                settings: settings.settings(),
            };
            let report = Headless::new()?.render_to_file(&pack, &options, &out)?;
            print_fallbacks(&report);
            print!("{}", report.text());
            if let Some(used) = &report.settings_used {
                println!("deferred settings: {}", used.line());
            }
            println!("wrote {}", out.display());
            Ok(())
        }
        Some(Cmd::Load(args)) => shadelab_runtime::load_table::run(&args),
        None if cli.measure_load => {
            let pack = cli
                .path
                .context("--measure-load needs a pack: player PACK --measure-load")?;
            let (width, height) = headless::parse_size(&cli.size)?;
            let options = HeadlessOptions {
                technique: cli.renderer,
                width,
                height,
                settings: cli.settings.settings(),
                ..HeadlessOptions::default()
            };
            let report = Headless::new()?.render(&pack, &options)?;
            print_fallbacks(&report);
            if cli.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&report.load_json(&pack))?
                );
            } else {
                print!("{}", report.load_text(&pack));
            }
            Ok(())
        }
        None => {
            if !shadelab_runtime::app::has_display() {
                // Say so before cooking anything.
                anyhow::bail!("{}", shadelab_runtime::app::NO_DISPLAY);
            }
            let packs = shadelab_runtime::cook::packs_for(cli.path.as_deref(), &cli.cache)?;
            shadelab_runtime::app::run(packs, cli.renderer, cli.settings.settings())?;
            Ok(())
        }
    }
}
