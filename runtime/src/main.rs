//! `player`: open cooked packs in a window, or render them headless.
//!
//! ```text
//! player [PATH] [--renderer NAME] [--camera N|NAME|frame] [--verbose]   window
//! player PACK --measure-load [--size WxH] [--json]   open + validate, upload, first frame, memory
//! player render [PATH...] --out FILE.png [--renderer NAME] [--camera N|NAME|frame] [--size WxH]
//!               [--time T] [--cache DIR] [--json] [--verbose]   one PNG per scene
//! player bench [PATH...] [--renderers all|NAME,...] [--lights LIST|A..B[:STEP]] [--radius R|auto]
//!              [--size WxH] [--frames N] [--warmup N] [--camera N|NAME|frame] [--jitter]
//!              [--animate] [--keep-lights] [--out DIR] [--accuracy] [--quick] [--compare OLD.json]
//! player load PATH... [--size WxH] [--renderer NAME|all] [--out DIR] [--json]   cook + load table
//! player info [PATH...] [--json] [--camera N|NAME|frame] [--size WxH] [--all-features]
//!             features, and per technique the passes and shader variants (no GPU)
//!
//! PATH: packs, .dae files or folders (cooked into --cache first); none: the default scenes
//! (assets/ here, else the build's, `cook::default_scenes`). Each also takes the precision
//! settings: [--inferred-scale S] [--gbuffer-normals ENC] [--light-buffers FORMAT] (a warning
//! when none of the chosen techniques uses one), and what renders: [--backend vulkan|gl]
//! [--adapter NAME]; and [--no-verify-hash] opens packs without checking their content hash.
//! The README's option tables agree with `--help` (tests/readme_options.rs).
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{CommandFactory as _, FromArgMatches as _, Parser, Subcommand};
use shadelab_runtime::bench;
use shadelab_runtime::cli::{self as shared, CameraChoice};
use shadelab_runtime::headless::{self, Headless, HeadlessOptions, RenderReport};
use shadelab_runtime::progress::Progress;
use shadelab_runtime::renderer::settings::SettingsArgs;
use shadelab_runtime::renderer::Technique;
use shadelab_runtime::GpuOptions;

#[derive(Parser)]
#[command(
    name = "player",
    version,
    about = "shadelab's player: renders cooked packs with four shading techniques",
    args_conflicts_with_subcommands = true,
    after_help = shadelab_runtime::app::WINDOW_KEYS
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// A pack, a .dae or a folder of them (cooked into --cache first); default: assets/ of
    /// the current folder, else the bundled scenes of the build.
    path: Option<PathBuf>,
    #[arg(long, default_value = "forward", value_name = "NAME", help = technique_help())]
    renderer: Technique,
    /// Print the load timings of PATH instead of opening a window (a .dae or a folder is
    /// cooked into --cache first; the cook is not timed, `player load` times it).
    #[arg(long)]
    measure_load: bool,
    /// With --measure-load: print one JSON object instead of the text.
    #[arg(long, requires = "measure_load")]
    json: bool,
    #[arg(long, value_name = "N|NAME|frame", help = CAMERA_HELP)]
    camera: Option<CameraChoice>,
    /// Frame size for --measure-load, WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720", value_name = "WxH")]
    size: String,
    /// Folder for cooked packs.
    #[arg(long, default_value = "cache", value_name = "DIR")]
    cache: PathBuf,
    /// Also list every optional GPU feature of the adapter (otherwise only the missing ones).
    #[arg(short, long)]
    verbose: bool,
    /// Open packs without checking their content hash (measures the zero-copy path alone;
    /// the range checks still run). Every command takes it.
    #[arg(long, global = true)]
    no_verify_hash: bool,
    /// The window's F11 light sweep: generated light counts, a list (1,4,16) or a range
    /// `A..B[:STEP]`; default 1..256:x4, as `player bench`.
    #[arg(long, value_name = "LIST|A..B[:STEP]", value_parser = bench::parse_lights)]
    sweep_lights: Option<LightCounts>,
    /// The window's F11 light sweep: measured frames per row (after warm-up).
    #[arg(long, default_value_t = 10, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    sweep_frames: u32,
    /// The window's F11 light sweep: frame size, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x360", value_name = "WxH")]
    sweep_size: String,
    /// The window's F11 light sweep: the folder of its CSV, JSON and chart files.
    #[arg(long, default_value = "bench", value_name = "DIR")]
    sweep_out: PathBuf,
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
    /// Render one frame headless and write it as an 8-bit sRGB PNG; several scenes write one
    /// image per scene, OUT with the scene name inserted (shot.png: shot-SCENE.png).
    Render(RenderArgs),
    /// Cook each scene cold and measure its load in a fresh process: one table per scene
    /// (cook phases, load steps, peak memory), written to OUT/load.csv and OUT/load.json.
    Load(shadelab_runtime::load_table::LoadArgs),
    /// Print each scene's features and, per technique, the passes it would record and the
    /// shader variants it would compile for a view that sees the whole scene, with each
    /// mesh's vertex layout (no GPU needed; docs/FEATURES.md).
    Info(InfoArgs),
}

#[derive(clap::Args)]
struct InfoArgs {
    /// Packs, .dae files or folders of them (.dae files are cooked into --cache first);
    /// default: assets/ of the current folder, else the bundled scenes of the build.
    #[arg(value_name = "PATH")]
    paths: Vec<PathBuf>,
    /// Print one JSON object (an array of them for several scenes) instead of the text.
    #[arg(long)]
    json: bool,
    /// The view planned for (default: `frame`, a view framing the whole scene).
    #[arg(long, value_name = "N|NAME|frame")]
    camera: Option<CameraChoice>,
    /// The frame size planned for, WIDTHxHEIGHT (the view's aspect).
    #[arg(long, default_value = "1280x720", value_name = "WxH")]
    size: String,
    /// Plan with every feature forced on (every material and light variant the meshes'
    /// streams allow, no pass skipped), as `player render --all-features` draws.
    #[arg(long)]
    all_features: bool,
    /// Folder for cooked packs.
    #[arg(long, default_value = "cache", value_name = "DIR")]
    cache: PathBuf,
    #[command(flatten)]
    settings: SettingsArgs,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Packs, .dae files or folders of them (.dae files are cooked into --cache first);
    /// default: assets/ of the current folder, else the bundled scenes of the build.
    #[arg(value_name = "PATH")]
    paths: Vec<PathBuf>,
    #[arg(long, default_value = "forward", value_name = "NAME", help = technique_help())]
    renderer: Technique,
    #[arg(long, value_name = "N|NAME|frame", help = CAMERA_HELP)]
    camera: Option<CameraChoice>,
    /// Image size, WIDTHxHEIGHT, each 1..=16384.
    #[arg(long, default_value = "1280x720", value_name = "WxH")]
    size: String,
    /// Animation time in seconds.
    #[arg(long, default_value_t = 0.0, value_name = "SECONDS")]
    time: f64,
    /// The PNG to write (its folder is created; checked before anything renders).
    #[arg(long, value_name = "FILE.png")]
    out: PathBuf,
    /// Folder for cooked packs.
    #[arg(long, default_value = "cache", value_name = "DIR")]
    cache: PathBuf,
    /// Print the report as one JSON object per scene on stdout instead of the text.
    #[arg(long)]
    json: bool,
    /// Also list every optional GPU feature of the adapter (otherwise only the missing ones).
    #[arg(short, long)]
    verbose: bool,
    /// Force every feature on: every material and light variant the meshes' streams allow,
    /// no pass skipped (the everything-on build of docs/FEATURES.md).
    #[arg(long)]
    all_features: bool,
    #[command(flatten)]
    settings: SettingsArgs,
    #[command(flatten)]
    gpu: GpuOptions,
}

/// `--camera`'s help, the same on every command that takes it.
const CAMERA_HELP: &str = "Scene camera: its index (from 0, in document order), its name, or \
`frame` for a view framing the scene's bounds (default: camera 0, or the framing view when the \
scene has none); an unknown name is an error listing the scene's cameras";

// One value each (a list in one argument): clap's derive would read a `Vec` field as many.
type Techniques = Vec<Technique>;
type LightCounts = Vec<u32>;
/// `None`: `auto`.
type Radius = Option<f64>;

#[derive(clap::Args)]
struct BenchArgs {
    /// Packs, .dae files or folders (.dae input is cooked into --cache first); default:
    /// assets/ of the current folder, else the bundled scenes of the build.
    #[arg(value_name = "PATH")]
    paths: Vec<PathBuf>,
    /// `all` or a comma-separated list of techniques (forward, deferred-shading, …).
    #[arg(long, default_value = "all", value_name = "all|NAME,...", value_parser = bench::parse_renderers)]
    renderers: Techniques,
    /// Light counts: a list (1,4,16,64) or a range `A..B[:STEP]` (`:x2` doubles, `:4` adds 4);
    /// default 1..256:x4 (1,4,8 with --quick).
    #[arg(long, value_name = "LIST|A..B[:STEP]", value_parser = bench::parse_lights)]
    lights: Option<LightCounts>,
    /// Radius of the generated lights in metres, or `auto` (half the grid's largest spacing).
    #[arg(long, default_value = "auto", value_name = "R|auto", value_parser = bench::parse_radius)]
    radius: Radius,
    /// Frame size, WIDTHxHEIGHT (default 640x360; 320x180 with --quick).
    #[arg(long, value_name = "WxH")]
    size: Option<String>,
    /// Measured frames per row (after warm-up).
    #[arg(long, default_value_t = 10, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    frames: u32,
    /// Warm-up frames at least, then until the frame time settles (at most 30 frames or 20 s).
    #[arg(long, default_value_t = 3, value_name = "N", value_parser = clap::value_parser!(u32).range(0..=30))]
    warmup: u32,
    #[arg(long, value_name = "N|NAME|frame", help = CAMERA_HELP)]
    camera: Option<CameraChoice>,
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
    #[arg(long, default_value = "bench", value_name = "DIR")]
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
    #[arg(long, value_name = "N")]
    bar_lights: Option<u32>,
    /// Folder for cooked packs.
    #[arg(long, default_value = "cache", value_name = "DIR")]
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
            camera: self.camera.unwrap_or_default(),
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
            paths: shadelab_runtime::cook::scene_paths(&self.paths)?,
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

/// "Technique: forward, deferred-shading, … or inferred-lighting", from [`Technique::ALL`].
fn technique_help() -> String {
    let names = Technique::ALL.map(Technique::name);
    let list = match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => names.join(""),
    };
    format!("Technique: {list}")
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
    let matches = Cli::command().get_matches();
    // The precision options given on the command line (a warning when none of the chosen
    // techniques uses one).
    let given = match matches.subcommand() {
        Some((_, sub)) => shared::given_settings(sub),
        None => shared::given_settings(&matches),
    };
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    match run(cli, &given) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Prints a warning for each precision option in `given` that none of `techniques` uses.
fn warn_inapplicable(given: &[&str], techniques: &[Technique]) {
    for w in shared::inapplicable(given, techniques) {
        eprintln!("warning: {w}");
    }
}

/// The packs of every path, in order, each once.
fn packs_of(paths: &[PathBuf], cache: &std::path::Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut packs: Vec<PathBuf> = Vec::new();
    for p in paths {
        for pack in shadelab_runtime::cook::packs_for(Some(p), cache)? {
            if !packs.contains(&pack) {
                packs.push(pack);
            }
        }
    }
    Ok(packs)
}

/// `player render`: checks every output path, then renders each scene and prints its report.
fn run_render(args: RenderArgs, given: &[&str]) -> anyhow::Result<()> {
    let (width, height) = headless::parse_size(&args.size)?;
    warn_inapplicable(given, &[args.renderer]);
    let options = HeadlessOptions {
        technique: args.renderer,
        camera: args.camera.unwrap_or_default(),
        width,
        height,
        time: args.time,
        check_finite: false,
        settings: args.settings.settings(),
        headlight: args.settings.headlight(),
        all_features: args.all_features,
    };
    // Before cooking or rendering anything: can the images be written?
    shared::check_png_out(&args.out)?;
    let paths = shadelab_runtime::cook::scene_paths(&args.paths)?;
    let packs = packs_of(&paths, &args.cache)?;
    let several = packs.len() > 1;
    let outs: Vec<PathBuf> = packs
        .iter()
        .map(|pack| {
            if several {
                shadelab_runtime::cook::out_for_scene(&args.out, pack)
            } else {
                args.out.clone()
            }
        })
        .collect();
    for out in &outs {
        shared::check_png_out(out)?;
    }
    let session = Headless::new_with(&args.gpu)?;
    let progress = Progress::auto("render", packs.len() as u64);
    for (pack, out) in packs.iter().zip(&outs) {
        let scene = shadelab_runtime::cook::scene_name(pack);
        progress.item();
        let step = |what: &str| progress.step(format!("{scene}: {what}"));
        let report = session.render_to_file_steps(pack, &options, out, &step)?;
        for w in &report.fallbacks {
            progress.println(format!("warning: {w}"));
        }
        let text = if args.json {
            let json = report.to_json(pack, Some(out), &options);
            format!("{}\n", serde_json::to_string(&json)?)
        } else {
            let scene_line = if several {
                format!("scene {scene}\n")
            } else {
                String::new()
            };
            format!(
                "{scene_line}{}wrote {} (PNG)\n",
                report.text(args.verbose),
                out.display()
            )
        };
        progress.suspend(|| print!("{text}"));
    }
    progress.finish();
    Ok(())
}

/// `player info`: each scene's features, and per technique its passes and shader variants.
fn run_info(args: InfoArgs) -> anyhow::Result<()> {
    let (width, height) = headless::parse_size(&args.size)?;
    let options = shadelab_runtime::info::InfoOptions {
        camera: args.camera.unwrap_or(CameraChoice::Frame),
        width,
        height,
        settings: args.settings.settings(),
        headlight: args.settings.headlight(),
        all_features: args.all_features,
    };
    let paths = shadelab_runtime::cook::scene_paths(&args.paths)?;
    let packs = packs_of(&paths, &args.cache)?;
    let mut objects = Vec::new();
    for path in &packs {
        let pack = shadelab_runtime::pack::PackFile::open(path)?;
        let v = shadelab_runtime::info::info(path, pack.pack(), &options)?;
        if args.json {
            objects.push(v);
        } else {
            print!("{}", shadelab_runtime::info::text(&v));
        }
    }
    if args.json {
        let value = match objects.len() {
            1 => objects.remove(0),
            _ => serde_json::Value::Array(objects),
        };
        println!("{}", serde_json::to_string_pretty(&value)?);
    }
    Ok(())
}

fn run(cli: Cli, given: &[&str]) -> anyhow::Result<()> {
    shadelab_runtime::pack::set_verify_hash_default(!cli.no_verify_hash);
    match cli.command {
        Some(Cmd::Bench(args)) => {
            warn_inapplicable(given, &args.renderers);
            run_bench(args)
        }
        Some(Cmd::Render(args)) => run_render(args, given),
        Some(Cmd::Load(args)) => shadelab_runtime::load_table::run(&args),
        Some(Cmd::Info(args)) => run_info(args),
        None if cli.measure_load => {
            let path = cli.path.context(
                "--measure-load needs a pack, a .dae or a folder: player PATH --measure-load",
            )?;
            warn_inapplicable(given, &[cli.renderer]);
            let (width, height) = headless::parse_size(&cli.size)?;
            let options = HeadlessOptions {
                technique: cli.renderer,
                camera: cli.camera.clone().unwrap_or_default(),
                width,
                height,
                settings: cli.settings.settings(),
                headlight: cli.settings.headlight(),
                ..HeadlessOptions::default()
            };
            // A .dae or a folder is cooked through the cache first, as the window does; the
            // cook is not part of the load measured (`player load` measures it).
            let packs = packs_of(std::slice::from_ref(&path), &cli.cache)?;
            let session = Headless::new_with(&cli.gpu)?;
            let mut objects = Vec::new();
            for pack in &packs {
                let report = session.render(pack, &options)?;
                print_fallbacks(&report);
                if cli.json {
                    objects.push(report.load_json(pack));
                } else {
                    print!("{}", report.load_text(pack));
                }
            }
            if cli.json {
                // One pack: its object; several: an array of them.
                let value = match objects.len() {
                    1 => objects.remove(0),
                    _ => serde_json::Value::Array(objects),
                };
                println!("{}", serde_json::to_string_pretty(&value)?);
            }
            Ok(())
        }
        None => {
            if !shadelab_runtime::app::has_display() {
                // Say so before cooking anything.
                anyhow::bail!("{}", shadelab_runtime::app::NO_DISPLAY);
            }
            let (width, height) = headless::parse_size(&cli.sweep_size)?;
            let sweep = shadelab_runtime::sweep::SweepOptions {
                lights: cli
                    .sweep_lights
                    .unwrap_or_else(|| bench::BenchOptions::default().lights),
                frames: cli.sweep_frames,
                width,
                height,
                out: cli.sweep_out.clone(),
            };
            let packs = shadelab_runtime::cook::packs_for(cli.path.as_deref(), &cli.cache)?;
            shadelab_runtime::app::run(
                packs,
                shadelab_runtime::app::WindowOptions {
                    technique: cli.renderer,
                    camera: cli.camera.unwrap_or_default(),
                    settings: cli.settings.settings(),
                    gpu: cli.gpu,
                    verbose: cli.verbose,
                    headlight: cli.settings.headlight(),
                    cache: cli.cache.clone(),
                    sweep,
                },
            )?;
            Ok(())
        }
    }
}
