//! The `cooker` command line: `cooker build` (the [`shadelab_cooker::build`] driver),
//! `cooker inspect` ([`shadelab_cooker::inspect`]) and `cooker textures`
//! ([`shadelab_cooker::texture_report`]).

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use shadelab_cooker::build::{self, Options, SceneReport, Status};
use shadelab_cooker::cache::CacheLimit;
use shadelab_cooker::settings::{Settings, TextureEncoding, TextureQuality, VertexCache};
use shadelab_cooker::warnings;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "cooker",
    version,
    about = "Cooks COLLADA scenes into shadelab packs"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Cook .dae files (or folders of them, searched recursively) into packs.
    Build(BuildArgs),
    /// Print what packs hold: meshes, materials, textures, lights and cameras by name, warnings
    /// by kind.
    Inspect(InspectArgs),
    /// Measure BC7/BC5 encode time and PSNR at every quality level on the scenes' textures
    ///
    /// For every texture the scenes' materials reference (each file and usage
    /// once), the mip chain is built as the cook builds it and compressed at each quality level
    /// (fast, balanced, best): the seconds to compress the chain (fastest of up to 10 runs, repeated
    /// while under 0.25 s in all), megapixels per second (texels of the whole chain) and the PSNR
    /// in dB of level 0 decoded against the texels compressed (RGB for colour, X and Y for
    /// normal maps; BC5 has no quality knob). A texture that cannot be read is an error
    /// (--skip-missing: a warning, and the texture is left out).
    ///
    /// JSON (--json FILE), schema version 1:
    /// {"schema_version": 1, "textures": [{"file": "...", "width": W, "height": H, "mips": N,
    /// "kind": "colour"|"normal", "levels": [{"quality": "fast"|"balanced"|"best", "seconds": S,
    /// "megapixels_per_second": M, "psnr_db": P (null when exact)}, ...]}, ...]}
    #[command(verbatim_doc_comment)]
    Textures(TexturesArgs),
    /// Remove from the cache what no current scene needs: the packs of scenes that changed or
    /// vanished, their manifest records, and the texture cache entries no current pack was
    /// cooked from. The current scenes are SCENES (files or folders), else every recorded scene
    /// that still exists.
    Clean(CleanArgs),
    /// Bound a remote cache's size: remove the least recently used packs (by their record's
    /// last-modified time, which each hit renews) until the store holds at most --max-size.
    RemoteClean(RemoteCleanArgs),
}

#[derive(clap::Args)]
struct CleanArgs {
    /// .dae files or folders: the current scenes (default: every recorded scene that still
    /// exists).
    #[arg(value_name = "SCENES")]
    scenes: Vec<PathBuf>,
    /// The cache folder (default `cache`).
    #[arg(long, value_name = "DIR", default_value = "cache")]
    out: PathBuf,
}

#[derive(clap::Args)]
struct BuildArgs {
    /// .dae files or folders.
    #[arg(required = true, value_name = "PATH")]
    paths: Vec<PathBuf>,
    /// Output folder for the packs (created when missing; an existing file is refused).
    #[arg(long, value_name = "DIR", default_value = "cache")]
    out: PathBuf,
    /// Cook even the scenes whose pack is up to date.
    #[arg(long)]
    force: bool,
    /// Rehash every input and check every pack (content hash, structure, ranges) instead of
    /// trusting the size, modification time and inode recorded when they were last read or
    /// written; a pack that fails is cooked again.
    #[arg(long)]
    verify: bool,
    /// Worker threads (default: one per core).
    #[arg(long, short = 'j', value_name = "N")]
    jobs: Option<usize>,
    /// BC7 encoder effort: fast (the default: balanced takes 2.1-3.8x its time for under 1 dB
    /// on average, see docs/BENCHMARKS.md), balanced or best. Part of the cache key of scenes
    /// with images only: a scene without any is not re-cooked when it changes.
    #[arg(long, value_name = "QUALITY", default_value = "fast", value_parser = parse_quality)]
    texture_quality: TextureQuality,
    /// Texture storage: `bc` (BC7 colour, BC5 normal maps) or `rgba8` (uncompressed). The packs
    /// of the two live side by side in the cache; a scene without images has one pack for both.
    #[arg(long, value_name = "FORMAT", default_value = "bc", value_parser = parse_texture_format)]
    texture_format: TextureEncoding,
    /// Triangle order: `fifo` (the default, meshoptimizer's FIFO optimiser) or `table` (its
    /// table-scored one: about twice the time of that step, within 3 % on vertex shading by
    /// meshoptimizer's cache models; docs/BENCHMARKS.md). Part of every scene's key.
    #[arg(long, value_name = "OPTIMISER", default_value = "fifo", value_parser = parse_vertex_cache)]
    vertex_cache: VertexCache,
    /// Print the per-phase timing table at the end.
    #[arg(long)]
    timings: bool,
    /// Also write the per-phase timings as JSON to FILE (every phase, in ms, and the wall
    /// time of the build).
    #[arg(long, value_name = "FILE")]
    timings_json: Option<PathBuf>,
    /// Explain each decision in detail (keys, which inputs changed, and where each texture
    /// came from: encoded, or the texture cache).
    #[arg(long)]
    why: bool,
    /// After the build, remove from DIR what none of the scenes of this build needs (as
    /// `cooker clean PATH...`).
    #[arg(long)]
    prune: bool,
    /// Size limit of the packs in DIR (e.g. 500M, 10G, 1.5GiB, none): after the build, the
    /// least recently used packs are removed until they fit, never one this build needs.
    #[arg(long, value_name = "SIZE", default_value = "10G")]
    cache_limit: CacheLimit,
    /// Size limit of the texture cache (DIR/textures), evicted the same way.
    #[arg(long, value_name = "SIZE", default_value = "5G")]
    texture_cache_limit: CacheLimit,
    /// Print only failures and the summary (which still counts the warnings by kind and names
    /// the packs with nothing to draw).
    #[arg(long, short = 'q')]
    quiet: bool,
    /// List each scene's warnings (otherwise the scene's line counts them, and the summary
    /// counts them by kind).
    #[arg(long, short = 'v')]
    verbose: bool,
    /// A remote cache behind the local one: a scene to cook is looked up there by its key
    /// first (a pack is used only if its hash matches the key's record and it passes the
    /// player's checks), a scene cooked here is uploaded. file:///PATH or a folder, s3://,
    /// az://, gs://, https://, with credentials from the environment (docs/REMOTE_CACHE.md).
    /// A missing, slow or failing remote never fails a cook: it cooks here and says so.
    #[arg(long, value_name = "URL")]
    remote_cache: Option<String>,
    /// Seconds the remote may take to answer a request (or to send the next piece of a
    /// download) before it counts as failed (then the scene cooks here, and the remote is off
    /// for the rest of the build).
    #[arg(long, value_name = "SECONDS", default_value = "5", value_parser = parse_timeout)]
    remote_timeout: std::time::Duration,
    /// Use the remote cache for lookups only: upload nothing (for machines that may read the
    /// team's store but not write it).
    #[arg(long)]
    remote_read_only: bool,
}

#[derive(clap::Args)]
struct RemoteCleanArgs {
    /// The remote cache, as for `cooker build --remote-cache`.
    #[arg(value_name = "URL")]
    url: String,
    /// The size to bring the store down to: bytes, or with a unit (500M, 20G, 1.5TiB).
    #[arg(long, value_name = "SIZE", value_parser = parse_size)]
    max_size: u64,
    /// Say what would be removed, remove nothing.
    #[arg(long)]
    dry_run: bool,
    /// Seconds the remote may take to answer each request.
    #[arg(long, value_name = "SECONDS", default_value = "5", value_parser = parse_timeout)]
    remote_timeout: std::time::Duration,
}

#[derive(clap::Args)]
struct InspectArgs {
    /// .pack files: one section each, in order. A pack that cannot be read or is damaged is an
    /// error naming its file; the others still print, and the exit status is 1.
    #[arg(required = true, value_name = "PACK")]
    packs: Vec<PathBuf>,
    /// Print JSON instead of the summary: one object for one PACK, an array of them (in order,
    /// without those that failed) for several. Each has a "file" key, the PACK as given.
    #[arg(long)]
    json: bool,
}

/// The options of `cooker textures` (the command's help is on [`Command::Textures`]).
#[derive(clap::Args)]
struct TexturesArgs {
    /// .dae files or folders.
    #[arg(required = true, value_name = "PATH")]
    paths: Vec<PathBuf>,
    /// Also write the report as JSON to FILE (see above).
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Leave out (with a warning) the textures that cannot be read, instead of failing.
    #[arg(long)]
    skip_missing: bool,
}

fn parse_quality(s: &str) -> Result<TextureQuality, String> {
    s.parse()
}

fn parse_texture_format(s: &str) -> Result<TextureEncoding, String> {
    s.parse()
}

fn parse_vertex_cache(s: &str) -> Result<VertexCache, String> {
    s.parse()
}

fn parse_timeout(s: &str) -> Result<std::time::Duration, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() && v <= 86_400.0 => {
            Ok(std::time::Duration::from_secs_f64(v))
        }
        _ => Err(format!("{s:?} is not a number of seconds in (0, 86400]")),
    }
}

fn parse_size(s: &str) -> Result<u64, String> {
    shadelab_cooker::remote::parse_size(s)
}

/// Restores the default `SIGPIPE` disposition, so that a closed output pipe (`cooker inspect
/// PACK | head -1`) ends the process quietly instead of a panic in `print!`.
#[cfg(unix)]
fn restore_default_sigpipe() {
    // SAFETY: `SIG_DFL` installs no handler; called first in `main`, before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn restore_default_sigpipe() {}

/// Gives freed memory of large allocations back to the system at once: glibc's malloc raises
/// its mmap threshold after each large block is freed (up to 32 MiB), after which blocks of the
/// cook's big arrays come from per-thread heaps that keep their pages when freed, so the resident
/// set of a large cook counts arrays long dropped (on the 100 MB benchmark grid, a peak of 206 MB
/// against 165 MB with the threshold fixed). Setting it fixes it at 1 MiB (docs/BENCHMARKS.md,
/// "Cooker").
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn fix_mmap_threshold() {
    // SAFETY: mallopt only changes the allocator's settings; it is called first thing in main,
    // before any other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 20);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn fix_mmap_threshold() {}

fn main() -> ExitCode {
    fix_mmap_threshold();
    restore_default_sigpipe();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Build(args) => run_build(args),
        Command::Inspect(args) => run_inspect(args),
        Command::Textures(args) => run_textures(args),
        Command::Clean(args) => run_clean(args),
        Command::RemoteClean(args) => run_remote_clean(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The width of the status word at the start of a scene's line ("up to date"), so that the
/// files line up.
const STATUS_WIDTH: usize = 10;

/// The summary's account of what was cooked: the warnings by kind, and the packs with
/// nothing to draw ("" when there are neither).
fn findings(report: &build::Report) -> String {
    let mut out = String::new();
    let tally = report.tally();
    if tally.total() > 0 {
        out += &format!("; {}", tally.summary());
    }
    let empty: Vec<&SceneReport> = report.nothing_to_draw().collect();
    match empty.as_slice() {
        [] => {}
        [only] if report.scenes.len() == 1 => {
            out += &format!("; {}", warnings::nothing_to_draw(&only.tally()));
        }
        _ => {
            const LISTED: usize = 5;
            let mut names: Vec<String> = empty
                .iter()
                .take(LISTED)
                .map(|r| {
                    let why = warnings::nothing_to_draw(&r.tally());
                    let why = why.strip_prefix("nothing to draw: ").unwrap_or(&why);
                    format!("{} ({why})", r.source.display())
                })
                .collect();
            if empty.len() > LISTED {
                names.push(format!("and {} more", empty.len() - LISTED));
            }
            out += &format!(
                "; nothing to draw in {}: {}",
                shadelab_format::count(empty.len() as u64, "scene", "scenes"),
                names.join(", ")
            );
        }
    }
    out
}

fn log_line(r: &SceneReport, args: &BuildArgs) -> Option<String> {
    let pack = r
        .pack
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_default();
    let mut out = match r.status {
        Status::Failed => return None, // printed to stderr by the caller
        _ if args.quiet => return None,
        Status::Cooked | Status::Fetched => {
            let warnings = match r.warnings.len() {
                0 => String::new(),
                1 => ", 1 warning".into(),
                n => format!(", {n} warnings"),
            };
            let empty = if r.nothing_to_draw {
                format!("; {}", warnings::nothing_to_draw(&r.tally()))
            } else {
                String::new()
            };
            // A fetched pack's reason is the local cache's (why it was not up to date); the
            // remote's part says where the pack came from.
            let remote = r
                .remote
                .as_ref()
                .filter(|_| r.status != Status::Fetched)
                .map(|m| format!("; {m}"))
                .unwrap_or_default();
            format!(
                "{:<STATUS_WIDTH$} {} → {pack} ({:.2} s{warnings}): {}{remote}{empty}",
                r.status.word(),
                r.source.display(),
                r.seconds,
                r.reason
            )
        }
        // The reason of an up-to-date scene is "up to date": said once, as its status.
        Status::Skipped => format!(
            "{:<STATUS_WIDTH$} {} → {pack} ({:.2} s)",
            r.status.word(),
            r.source.display(),
            r.seconds
        ),
    };
    if args.why {
        for d in &r.details {
            out += &format!("\n    why: {d}");
        }
    }
    if args.verbose {
        for w in &r.warnings {
            out += &format!("\n    warning: {w}");
        }
    }
    Some(out)
}

fn run_build(args: BuildArgs) -> anyhow::Result<ExitCode> {
    let start = Instant::now();
    // The remote's runtime is started only when there is one: a plain cook pays nothing.
    let remote = match &args.remote_cache {
        Some(url) => Some(std::sync::Arc::new(shadelab_cooker::remote::Remote::open(
            url,
            args.remote_timeout,
            args.remote_read_only,
        )?)),
        None => None,
    };
    let options = Options {
        out_dir: args.out.clone(),
        force: args.force,
        verify: args.verify,
        jobs: args.jobs.unwrap_or(0),
        settings: Settings {
            texture_quality: args.texture_quality,
            texture_format: args.texture_format,
            vertex_cache: args.vertex_cache,
        },
        prune: args.prune,
        pack_limit: args.cache_limit,
        texture_limit: args.texture_cache_limit,
        remote: remote.clone(),
        ..Options::default()
    };
    build::check_out_dir(&args.out)?;
    let scenes = build::find_scenes(&args.paths)?;
    let bar = ProgressBar::with_draw_target(
        Some(scenes.len() as u64),
        if std::io::stderr().is_terminal() && !args.quiet {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    if let Ok(style) =
        ProgressStyle::with_template("{bar:30} {pos}/{len} scenes {elapsed} {wide_msg}")
    {
        bar.set_style(style);
    }
    // The clock moves while a long scene cooks, not only when one finishes. (A hidden bar, off a
    // terminal, draws nothing: there the log is the plain lines, one per finished scene.)
    if !bar.is_hidden() {
        bar.enable_steady_tick(std::time::Duration::from_millis(250));
    }
    let on_scene = |r: &SceneReport| {
        bar.suspend(|| {
            if r.status == Status::Failed {
                eprintln!("error: {}", r.reason);
            } else if let Some(line) = log_line(r, &args) {
                out(&format!("{line}\n"));
            }
        });
        bar.set_message(r.source.display().to_string());
        bar.inc(1);
    };
    let report = build::build_scenes(&scenes, &options, &on_scene)?;
    bar.finish_and_clear();
    if report.orphans.files > 0 {
        out(&format!(
            "removed {} of interrupted cooks from {} ({})\n",
            shadelab_format::count(
                report.orphans.files,
                "orphaned temporary file",
                "orphaned temporary files"
            ),
            args.out.display(),
            bytes(report.orphans.bytes)
        ));
    }
    let t = report.textures;
    if t.encoded + t.cached + t.shared > 0 {
        let mut parts = vec![format!("{} encoded", t.encoded)];
        if t.cached + t.shared > 0 {
            parts.push(format!("{} from the texture cache", t.cached + t.shared));
        }
        let damaged = if t.damaged > 0 {
            format!(
                " ({}, encoded again)",
                shadelab_format::count(t.damaged, "damaged entry", "damaged entries")
            )
        } else {
            String::new()
        };
        out(&format!("textures: {}{damaged}\n", parts.join(", ")));
    }
    if let Some(p) = &report.pruned {
        out(&format!("{}\n", cleaned_line(p, &args.out)));
    }
    let e = report.evicted;
    if e.packs.files > 0 {
        out(&format!(
            "evicted {} ({}), least recently used: the packs in {} take {} of their {} limit\n",
            shadelab_format::count(e.packs.files, "pack", "packs"),
            bytes(e.packs.bytes),
            args.out.display(),
            bytes(e.pack_bytes),
            args.cache_limit
        ));
    }
    if e.textures.files > 0 {
        out(&format!(
            "evicted {} ({}), least recently used: the texture cache takes {} of its {} limit\n",
            shadelab_format::count(
                e.textures.files,
                "texture cache entry",
                "texture cache entries"
            ),
            bytes(e.textures.bytes),
            bytes(e.texture_bytes),
            args.texture_cache_limit
        ));
    }
    let (cooked, skipped, failed) = (
        report.count(Status::Cooked),
        report.count(Status::Skipped),
        report.count(Status::Failed),
    );
    // With a remote, the summary counts the fetched scenes too, and the remote has a line.
    let fetched = match &remote {
        Some(_) => format!(", {} fetched", report.count(Status::Fetched)),
        None => String::new(),
    };
    if let Some(remote) = &remote {
        out(&format!("{}\n", remote.summary()));
    }
    out(&format!(
        "{}: {cooked} cooked{fetched}, {skipped} up to date, {failed} failed ({:.2} s){}\n",
        shadelab_format::count(report.scenes.len() as u64, "scene", "scenes"),
        start.elapsed().as_secs_f64(),
        findings(&report)
    ));
    if args.timings {
        out(&report.timings.table());
    }
    if let Some(path) = &args.timings_json {
        let json = report.timings.json(start.elapsed());
        std::fs::write(path, format!("{}\n", serde_json::to_string_pretty(&json)?))
            .with_context(|| format!("{}: cannot write the timings", path.display()))?;
    }
    Ok(if report.success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn run_inspect(args: InspectArgs) -> anyhow::Result<ExitCode> {
    use shadelab_cooker::inspect;
    let mut failed = false;
    let mut objects = Vec::new();
    for pack in &args.packs {
        let mut summary = match inspect::inspect(pack) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
                continue;
            }
        };
        let name = pack.display().to_string();
        if args.json {
            summary["file"] = name.into();
        } else {
            // One section per pack, a blank line between them.
            let gap = if objects.is_empty() { "" } else { "\n" };
            out(&format!("{gap}{}", inspect::human(&summary, &name)));
        }
        objects.push(summary);
    }
    if args.json && !objects.is_empty() {
        let value = match objects.pop() {
            Some(one) if args.packs.len() == 1 => one,
            last => serde_json::Value::Array(objects.into_iter().chain(last).collect()),
        };
        out(&format!("{}\n", serde_json::to_string_pretty(&value)?));
    }
    Ok(if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

fn run_textures(args: TexturesArgs) -> anyhow::Result<ExitCode> {
    use shadelab_cooker::texture_report;
    let sources = match texture_report::sources(&args.paths, args.skip_missing) {
        Ok((sources, skipped)) => {
            for line in &skipped {
                eprintln!("warning: {line}: left out");
            }
            sources
        }
        Err(e) => {
            for line in &e.0 {
                eprintln!("error: {line}");
            }
            return Ok(ExitCode::FAILURE);
        }
    };
    let levels = TextureQuality::ALL.len() as u64;
    let bar = ProgressBar::with_draw_target(
        Some(sources.len() as u64 * levels),
        if std::io::stderr().is_terminal() {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    if let Ok(style) =
        ProgressStyle::with_template("{bar:30} {pos}/{len} encodes {elapsed} {wide_msg}")
    {
        bar.set_style(style);
    }
    let report = texture_report::report(&sources, &|done, file, quality| {
        bar.set_position(done as u64);
        bar.set_message(format!("{} {quality}", file.display()));
    });
    bar.finish_and_clear();
    out(&report.table());
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report.to_json())? + "\n";
        std::fs::write(path, text).map_err(|e| {
            anyhow::anyhow!("{}: cannot write the JSON report: {e}", path.display())
        })?;
    }
    Ok(ExitCode::SUCCESS)
}

fn run_remote_clean(args: RemoteCleanArgs) -> anyhow::Result<ExitCode> {
    use shadelab_cooker::remote::{size, Remote};
    let remote = Remote::open(&args.url, args.remote_timeout, false)?;
    let pruned = remote
        .prune(args.max_size, args.dry_run)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let verb = if args.dry_run {
        "would remove"
    } else {
        "removed"
    };
    for s in &pruned.removed {
        out(&format!(
            "{verb} {} ({}, last used {} s before now)\n",
            s.key,
            size(s.bytes),
            now_s().saturating_sub(s.last_used)
        ));
    }
    out(&format!(
        "remote cache {}: {} in {}; {verb} {} ({}); limit {}\n",
        remote.name(),
        shadelab_format::count(pruned.keys as u64, "pack", "packs"),
        size(pruned.bytes),
        shadelab_format::count(pruned.removed.len() as u64, "pack", "packs"),
        size(pruned.removed_bytes),
        size(args.max_size)
    ));
    Ok(ExitCode::SUCCESS)
}

/// Seconds since the epoch.
fn now_s() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0)
}

/// A byte count for the log: `512 B`, `12.3 kB`, `132.0 MB`.
fn bytes(n: u64) -> String {
    shadelab_cooker::cache::size_text(n)
}

/// What `clean` or `--prune` removed, in one line.
fn cleaned_line(c: &shadelab_cooker::prune::Cleaned, dir: &std::path::Path) -> String {
    let mut parts = vec![
        format!(
            "{} ({})",
            shadelab_format::count(c.packs.files, "pack", "packs"),
            bytes(c.packs.bytes)
        ),
        format!(
            "{} ({})",
            shadelab_format::count(
                c.textures.files,
                "texture cache entry",
                "texture cache entries"
            ),
            bytes(c.textures.bytes)
        ),
        shadelab_format::count(c.records, "manifest record", "manifest records"),
    ];
    if c.orphans.files > 0 {
        parts.push(format!(
            "{} ({})",
            shadelab_format::count(
                c.orphans.files,
                "orphaned temporary file",
                "orphaned temporary files"
            ),
            bytes(c.orphans.bytes)
        ));
    }
    format!(
        "removed from {} what no current scene needs: {}",
        dir.display(),
        parts.join(", ")
    )
}

fn run_clean(args: CleanArgs) -> anyhow::Result<ExitCode> {
    build::check_out_dir(&args.out)?;
    if !args.out.is_dir() {
        anyhow::bail!("{}: no such cache folder", args.out.display());
    }
    let scenes = if args.scenes.is_empty() {
        None
    } else {
        Some(build::find_scenes(&args.scenes)?)
    };
    let cleaned = shadelab_cooker::prune::clean(&args.out, scenes.as_deref(), &[], &[]);
    out(&format!("{}\n", cleaned_line(&cleaned, &args.out)));
    Ok(ExitCode::SUCCESS)
}

/// Writes to stdout; a closed pipe (`cooker inspect --json | head`) ends the program quietly
/// instead of panicking the way `println!` does.
fn out(text: &str) {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: writing to stdout: {e}");
        std::process::exit(1);
    }
}
