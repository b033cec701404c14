//! `player`: open cooked packs in a window, or render them headless.
//!
//! ```text
//! player [PATH] [--renderer NAME]            window; PATH = pack, .dae or folder (default: assets/)
//! player PACK --measure-load [--size WxH] [--json]   open (map, hash, validate), upload, first
//!               frame, memory
//! player render PATH [--renderer NAME] [--camera N] [--size WxH] [--time T] --out FILE.png
//!               [--cache DIR]   PATH = pack, .dae or folder (one image per scene)
//! player bench PATH... [--renderers all|NAME,...] [--lights LIST|A..B[:STEP]] [--radius R|auto]
//!              [--size WxH] [--frames N] [--warmup N] [--camera N] [--jitter] [--animate]
//!              [--keep-lights] [--out DIR] [--accuracy] [--quick] [--compare OLD.json]
//! player load PATH... [--size WxH] [--renderer NAME|all] [--out DIR] [--json]   cook + load table
//!
//! each also takes the precision settings: [--inferred-scale S] [--gbuffer-normals ENC]
//! [--light-buffers FORMAT], and what renders: [--backend vulkan|gl] [--adapter NAME];
//! and [--no-verify-hash] opens packs without checking their content hash
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use shadelab_runtime::bench;
use shadelab_runtime::headless::{self, Headless, HeadlessOptions, RenderReport};
use shadelab_runtime::renderer::settings::SettingsArgs;
use shadelab_runtime::renderer::Technique;
use shadelab_runtime::GpuOptions;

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
    /// Open packs without checking their content hash (measures the zero-copy path alone;
    /// the range checks still run). Every command takes it.
    #[arg(long, global = true)]
    no_verify_hash: bool,
    #[command(flatten)]
    settings: SettingsArgs,
    #[command(flatten)]
    gpu: GpuOptions,
}

#[derive(Subcommand)]
enum Cmd {
    /// Measure every technique in steady state over a sweep of generated light counts; write
    /// CSV, JSON and charts (see docs/BENCHMARKS.md).
    Bench(BenchArgs),
    /// Render one frame headless and write it as an 8-bit sRGB PNG; a folder of several scenes
    /// writes one image per scene, OUT with the scene name inserted (shot.png: shot-SCENE.png).
    Render {
        /// A pack, a .dae or a folder of them (.dae files are cooked into --cache first).
        path: PathBuf,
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
        /// Folder for cooked packs.
        #[arg(long, default_value = "cache")]
        cache: PathBuf,
        #[command(flatten)]
        settings: SettingsArgs,
        #[command(flatten)]
        gpu: GpuOptions,
    },
    /// Cook each scene cold and measure its load in a fresh process: one table per scene
    /// (cook phases, load steps, peak memory), written to OUT/load.csv and OUT/load.json.
    Load(shadelab_runtime::load_table::LoadArgs),
}

// One value each (a list in one argument): clap's derive would read a `Vec` field as many.
type Techniques = Vec<Technique>;
type LightCounts = Vec<u32>;
/// `None`: `auto`.
type Radius = Option<f64>;

#[derive(clap::Args)]
struct BenchArgs {
    /// Packs, .dae files or folders (.dae input is cooked into --cache first).
    #[arg(required = true)]
    paths: Vec<PathBuf>,
    /// `all` or a comma-separated list of techniques.
    #[arg(long, default_value = "all", value_parser = bench::parse_renderers)]
    renderers: Techniques,
    /// Light counts: a list (1,4,16,64) or a range `A..B[:STEP]` (`:x2` doubles, `:4` adds 4);
    /// default 1..256:x4 (1,4,8 with --quick).
    #[arg(long, value_parser = bench::parse_lights)]
    lights: Option<LightCounts>,
    /// Radius of the generated lights in metres, or `auto` (half the grid's largest spacing).
    #[arg(long, default_value = "auto", value_parser = bench::parse_radius)]
    radius: Radius,
    /// Frame size (default 640x360; 320x180 with --quick).
    #[arg(long)]
    size: Option<String>,
    /// Measured frames per row (after warm-up).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    frames: u32,
    /// Warm-up frames at least, then until the frame time settles (at most 30 frames or 20 s).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(0..=30))]
    warmup: u32,
    /// Scene camera, counted from 0 (default: 0, or a view framing the scene).
    #[arg(long)]
    camera: Option<usize>,
    /// Move each generated light within its grid cell.
    #[arg(long)]
    jitter: bool,
    /// Move the generated lights between frames.
    #[arg(long)]
    animate: bool,
    /// Keep the scene's own lights beside the generated ones (default: replace them).
    #[arg(long)]
    keep_lights: bool,
    /// Output folder of the CSV, JSON and chart files.
    #[arg(long, default_value = "bench")]
    out: PathBuf,
    /// Also measure every precision setting's time and error against the reference.
    #[arg(long)]
    accuracy: bool,
    /// A short run: 3 frames, short warm-up, 320x180 and 1,4,8 lights unless given.
    #[arg(long)]
    quick: bool,
    /// An earlier bench.json: print each figure beside it, as ratios.
    #[arg(long, value_name = "OLD.json")]
    compare: Option<PathBuf>,
    /// Light count of the per-pass bar chart (default: the largest swept).
    #[arg(long)]
    bar_lights: Option<u32>,
    /// Folder for cooked packs.
    #[arg(long, default_value = "cache")]
    cache: PathBuf,
    #[command(flatten)]
    settings: SettingsArgs,
    #[command(flatten)]
    gpu: GpuOptions,
}

impl BenchArgs {
    fn job(self) -> anyhow::Result<bench::Job> {
        let size = self
            .size
            .unwrap_or_else(|| if self.quick { "320x180" } else { "640x360" }.to_string());
        let (width, height) = headless::parse_size(&size)?;
        let lights = self.lights.unwrap_or_else(|| {
            if self.quick {
                vec![1, 4, 8]
            } else {
                vec![1, 4, 16, 64, 256]
            }
        });
        let mut options = bench::BenchOptions {
            techniques: self.renderers,
            lights,
            radius: self.radius,
            width,
            height,
            frames: self.frames,
            warmup: self.warmup,
            camera: self.camera,
            jitter: self.jitter,
            animate: self.animate,
            keep_scene_lights: self.keep_lights,
            settings: self.settings.settings(),
            ..bench::BenchOptions::default()
        };
        if self.quick {
            options = options.quick();
        }
        Ok(bench::Job {
            paths: self.paths,
            cache: self.cache,
            options,
            out: self.out,
            accuracy: self.accuracy,
            compare: self.compare,
            charts: bench::charts::ChartOptions {
                bar_lights: self.bar_lights,
                ..bench::charts::ChartOptions::default()
            },
            progress: true,
        })
    }
}

/// `player bench`: runs the job and prints the table, the notes and the files.
fn run_bench(args: BenchArgs) -> anyhow::Result<()> {
    let gpu = args.gpu.clone();
    let job = args.job()?;
    let ctx = shadelab_runtime::GpuContext::headless_with(&gpu)?;
    eprintln!("adapter: {}", ctx.describe());
    let outcome = bench::run_job(&ctx, &job)?;
    print!("{}", bench::output::table(&outcome.report));
    for note in &outcome.report.notes {
        println!("note: {note}");
    }
    if let Some(c) = &outcome.comparison {
        print!("{c}");
    }
    println!(
        "wrote {} into {}",
        shadelab_format::count(outcome.files.len() as u64, "file", "files"),
        job.out.display()
    );
    Ok(())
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
    // First, while single-threaded: default SIGPIPE, a private XDG_RUNTIME_DIR when unset.
    shadelab_runtime::startup::init();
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
    shadelab_runtime::pack::set_verify_hash_default(!cli.no_verify_hash);
    match cli.command {
        Some(Cmd::Bench(args)) => run_bench(args),
        Some(Cmd::Render {
            path,
            renderer,
            camera,
            size,
            time,
            out,
            cache,
            settings,
            gpu,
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
                headlight: settings.headlight(),
            };
            let packs = shadelab_runtime::cook::packs_for(Some(&path), &cache)?;
            let several = packs.len() > 1;
            let session = Headless::new_with(&gpu)?;
            for pack in &packs {
                let out = if several {
                    shadelab_runtime::cook::out_for_scene(&out, pack)
                } else {
                    out.clone()
                };
                if several {
                    println!("scene {}", shadelab_runtime::cook::scene_name(pack));
                }
                let report = session.render_to_file(pack, &options, &out)?;
                print_fallbacks(&report);
                print!("{}", report.text());
                if let Some(used) = &report.settings_used {
                    println!("deferred settings: {}", used.line());
                }
                println!("wrote {}", out.display());
            }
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
                headlight: cli.settings.headlight(),
                ..HeadlessOptions::default()
            };
            let report = Headless::new_with(&cli.gpu)?.render(&pack, &options)?;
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
            shadelab_runtime::app::run(
                packs,
                cli.renderer,
                cli.settings.settings(),
                cli.settings.headlight(),
                cli.gpu,
            )?;
            Ok(())
        }
    }
}
