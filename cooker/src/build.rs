//! The build driver behind `cooker build`: finds the scenes, decides per scene whether to cook
//! (the cache), runs the pipeline of the crate doc on those that need it, and reports.
//!
//! [`build`] is a library function, so the `cooker` binary, the top-level crate (the player's
//! cook-on-demand) and tests all drive the same code. Scenes cook in parallel in a rayon pool
//! of `jobs` threads, which the work inside a scene (geometries, textures) shares. A scene
//! that fails does not stop the others; a scene that panics is caught ([`std::panic::catch_unwind`],
//! the last line of defence) and reported as an internal error naming its file.

use crate::cache::{self, CacheLimit, Entry};
use crate::consolidate::{self, Consolidated};
use crate::error::{CookError, Result};
use crate::remote::{Fetch, Remote};
use crate::scene::Scene;
use crate::settings::Settings;
use crate::texcache::{self, TextureCache};
use crate::timings::{Stage, Timings};
use crate::warnings::Tally;
use crate::{collada, encode, prune, textures};
use rayon::prelude::*;
use shadelab_format as format;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Options of one build.
#[derive(Debug, Clone)]
pub struct Options {
    /// Where packs go (`cache/` by default on the command line).
    pub out_dir: PathBuf,
    /// Cook even when an up-to-date pack exists.
    pub force: bool,
    /// Worker threads; 0 means one per core.
    pub jobs: usize,
    pub settings: Settings,
    /// Rehash every input and check every pack instead of trusting the recorded stats
    /// (`--verify`, see [`cache::Entry::open_with`]).
    pub verify: bool,
    /// Encode textures through the texture cache in `out_dir/textures` ([`crate::texcache`]);
    /// off, each key is still encoded once per build, and nothing is stored.
    pub texture_cache: bool,
    /// After the build, remove what none of its scenes needs (`--prune`, [`prune::clean`]).
    pub prune: bool,
    /// Size limit of the packs in `out_dir` (`--cache-limit`, [`prune::evict`]).
    pub pack_limit: CacheLimit,
    /// Size limit of the texture cache (`--texture-cache-limit`).
    pub texture_limit: CacheLimit,
    /// The remote cache behind the local one (`--remote-cache`, [`crate::remote`]): a scene to
    /// cook is looked up there first, and a scene cooked here is uploaded.
    pub remote: Option<Arc<Remote>>,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            out_dir: PathBuf::from("cache"),
            force: false,
            jobs: 0,
            settings: Settings::default(),
            verify: false,
            texture_cache: true,
            prune: false,
            pack_limit: prune::DEFAULT_PACK_LIMIT,
            texture_limit: prune::DEFAULT_TEXTURE_LIMIT,
            remote: None,
        }
    }
}

/// What happened to one scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Cooked,
    /// Up to date: nothing was written.
    Skipped,
    /// Not cooked here: a verified pack from the remote cache was written.
    Fetched,
    Failed,
}

impl Status {
    /// The word every log uses for the status: "cooked", "up to date" (never "skipped" or
    /// "cached": one word for an up-to-date pack in every binary), "failed".
    pub fn word(self) -> &'static str {
        match self {
            Status::Cooked => "cooked",
            Status::Skipped => "up to date",
            Status::Fetched => "fetched",
            Status::Failed => "failed",
        }
    }
}

/// The outcome of one scene, for the log.
#[derive(Debug, Clone)]
pub struct SceneReport {
    pub source: PathBuf,
    pub status: Status,
    /// The pack (written or found); None when the scene failed before its key was known.
    pub pack: Option<PathBuf>,
    /// Why it was cooked or skipped (see [`cache::Entry::decide`]); the error for failures.
    pub reason: String,
    /// More lines for `--why`.
    pub details: Vec<String>,
    /// The pack's warnings (cooked scenes only).
    pub warnings: Vec<String>,
    /// The cooked pack has no mesh instance: nothing would be drawn (cooked scenes only; the
    /// log says so, with the kinds of the warnings that explain it).
    pub nothing_to_draw: bool,
    /// What the remote cache did for this scene (None without one, or when the local pack was
    /// up to date): "fetched from remote …", or why the scene cooked here, and the upload.
    pub remote: Option<String>,
    pub seconds: f64,
}

impl SceneReport {
    /// The scene's warnings counted by kind ([`crate::warnings`]).
    pub fn tally(&self) -> Tally {
        Tally::of(self.warnings.iter().map(String::as_str))
    }
}

/// The outcome of a build.
#[derive(Debug, Default)]
pub struct Report {
    /// In the order of [`find_scenes`].
    pub scenes: Vec<SceneReport>,
    pub timings: Timings,
    /// Temporary files of interrupted cooks removed from the output folder before cooking
    /// ([`cache::remove_orphans`]).
    pub orphans: cache::Orphans,
    /// Textures encoded, read from the texture cache, and shared between scenes.
    pub textures: texcache::Counts,
    /// What `--prune` removed (None without it).
    pub pruned: Option<prune::Cleaned>,
    /// What the size limits evicted.
    pub evicted: prune::Evicted,
}

impl Report {
    pub fn count(&self, status: Status) -> usize {
        self.scenes.iter().filter(|s| s.status == status).count()
    }

    /// The warnings of every scene cooked, counted by kind.
    pub fn tally(&self) -> Tally {
        Tally::of(
            self.scenes
                .iter()
                .flat_map(|s| s.warnings.iter().map(String::as_str)),
        )
    }

    /// The scenes cooked into a pack with nothing to draw.
    pub fn nothing_to_draw(&self) -> impl Iterator<Item = &SceneReport> {
        self.scenes.iter().filter(|s| s.nothing_to_draw)
    }

    /// True when no scene failed.
    pub fn success(&self) -> bool {
        self.count(Status::Failed) == 0
    }
}

/// Errors of the build as a whole (bad arguments), before any scene cooks.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    // The cause is part of the message (not a `source`), so that error chains print it once.
    #[error("{}: {error}", path.display())]
    Path {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{}: not a .dae file", .0.display())]
    NotDae(PathBuf),
    #[error("no .dae files under {}", .0.display())]
    NoScenes(PathBuf),
    #[error("cannot start {jobs} worker threads: {message}")]
    Pool { jobs: usize, message: String },
    /// `--out` names something that exists and is not a folder.
    #[error("{}: --out must be a folder for the packs, but this is not a directory", .0.display())]
    OutNotDir(PathBuf),
}

/// Checks that the output folder can be one: missing (it is created on the first write) or a
/// folder. Anything else (a file, a link to one) is refused before any scene cooks.
pub fn check_out_dir(out: &Path) -> std::result::Result<(), BuildError> {
    match std::fs::metadata(out) {
        Ok(meta) if !meta.is_dir() => Err(BuildError::OutNotDir(out.to_path_buf())),
        _ => Ok(()),
    }
}

fn is_dae(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("dae"))
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::result::Result<(), BuildError> {
    let err = |error| BuildError::Path {
        path: dir.to_path_buf(),
        error,
    };
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .map_err(err)?
        .collect::<std::io::Result<Vec<_>>>()
        .map_err(err)?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let path = e.path();
        // Symbolic links to folders are not followed (no cycles); links to files are.
        let Ok(kind) = e.file_type() else { continue };
        if kind.is_dir() {
            walk(&path, out)?;
        } else if is_dae(&path) && path.is_file() {
            out.push(path);
        }
    }
    Ok(())
}

/// The scenes named by the command line's PATHs: `.dae` files (extension in any case) as
/// given, folders searched recursively. Sorted, duplicates removed, so the order (and the log)
/// is deterministic.
pub fn find_scenes(paths: &[PathBuf]) -> std::result::Result<Vec<PathBuf>, BuildError> {
    let mut out = Vec::new();
    for p in paths {
        let meta = std::fs::metadata(p).map_err(|error| BuildError::Path {
            path: p.clone(),
            error,
        })?;
        if meta.is_dir() {
            let before = out.len();
            walk(p, &mut out)?;
            if out.len() == before {
                return Err(BuildError::NoScenes(p.clone()));
            }
        } else if is_dae(p) {
            out.push(p.clone());
        } else {
            return Err(BuildError::NotDae(p.clone()));
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// Cooks every scene under `paths`. `on_scene` is called (from worker threads) as each scene
/// finishes, for progress and the log; the returned report lists all in order.
pub fn build(
    paths: &[PathBuf],
    options: &Options,
    on_scene: &(dyn Fn(&SceneReport) + Sync),
) -> std::result::Result<Report, BuildError> {
    let scenes = find_scenes(paths)?;
    build_scenes(&scenes, options, on_scene)
}

/// As [`build`], for a list of `.dae` files.
pub fn build_scenes(
    scenes: &[PathBuf],
    options: &Options,
    on_scene: &(dyn Fn(&SceneReport) + Sync),
) -> std::result::Result<Report, BuildError> {
    check_out_dir(&options.out_dir)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs)
        .thread_name(|i| format!("cooker-{i}"))
        .build()
        .map_err(|e| BuildError::Pool {
            jobs: options.jobs,
            message: e.to_string(),
        })?;
    // Temporary files whose writer was killed: nothing else would ever remove them.
    let mut orphans = cache::remove_orphans(&options.out_dir);
    let tex_dir = texcache::dir_of(&options.out_dir);
    let o = cache::remove_orphans(&tex_dir);
    orphans.files += o.files;
    orphans.bytes += o.bytes;
    let textures = texture_cache(options);
    let timings = Timings::new();
    let reports: Vec<SceneReport> = pool.install(|| {
        scenes
            .par_iter()
            .map(|s| {
                let r = guarded(s, || cook_scene_with(s, options, &timings, &textures));
                on_scene(&r);
                r
            })
            .collect()
    });
    // What this build produced or used: never removed by --prune or the limits.
    let packs: Vec<PathBuf> = reports
        .iter()
        .filter(|r| r.status != Status::Failed)
        .filter_map(|r| r.pack.clone())
        .collect();
    let used = textures.used();
    let pruned = options
        .prune
        .then(|| prune::clean(&options.out_dir, Some(scenes), &packs, &used));
    let evicted = prune::evict(
        &options.out_dir,
        options.pack_limit,
        options.texture_limit,
        &packs,
        &used,
    );
    Ok(Report {
        scenes: reports,
        timings,
        orphans,
        textures: textures.counts(),
        pruned,
        evicted,
    })
}

/// The texture cache of a build with these options.
fn texture_cache(options: &Options) -> Arc<TextureCache> {
    let dir = options
        .texture_cache
        .then(|| texcache::dir_of(&options.out_dir));
    Arc::new(TextureCache::new(dir, options.jobs))
}

/// [`cook_scene`], with a panic turned into a failed report.
pub fn cook_scene_guarded(path: &Path, options: &Options, timings: &Timings) -> SceneReport {
    guarded(path, || cook_scene(path, options, timings))
}

/// Runs `f`; a panic becomes a failed report that names the file (the last line of defence:
/// no input should panic the cooker, but if one does, the other scenes still cook).
fn guarded(path: &Path, f: impl FnOnce() -> SceneReport) -> SceneReport {
    let start = Instant::now();
    match std::panic::catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            SceneReport {
                source: path.to_path_buf(),
                status: Status::Failed,
                pack: None,
                reason: format!(
                    "{}: internal error (a bug in the cooker, please report it): {message}",
                    path.display()
                ),
                details: Vec::new(),
                warnings: Vec::new(),
                nothing_to_draw: false,
                remote: None,
                seconds: start.elapsed().as_secs_f64(),
            }
        }
    }
}

/// Cooks one scene through the stages of the crate doc, in their order: [`Stage::Hash`]
/// decides through the scene's [`cache::Entry`] whether to cook at all, parse to encode build
/// the pack value (as [`cook_pack`] does), and [`Stage::Write`] serialises it into its file and
/// commits it ([`shadelab_format::write_pack`], [`cache::Entry::commit_with`]). Its textures go through the texture
/// cache of `options.out_dir` (a build shares one between its scenes: [`build_scenes`]).
pub fn cook_scene(path: &Path, options: &Options, timings: &Timings) -> SceneReport {
    cook_scene_with(path, options, timings, &texture_cache(options))
}

/// [`cook_scene`] with the build's texture cache.
fn cook_scene_with(
    path: &Path,
    options: &Options,
    timings: &Timings,
    textures: &Arc<TextureCache>,
) -> SceneReport {
    let start = Instant::now();
    let mut report = SceneReport {
        source: path.to_path_buf(),
        status: Status::Failed,
        pack: None,
        reason: String::new(),
        details: Vec::new(),
        warnings: Vec::new(),
        nothing_to_draw: false,
        remote: None,
        seconds: 0.0,
    };
    let finish = |mut r: SceneReport| {
        r.seconds = start.elapsed().as_secs_f64();
        r
    };
    let io = |e| CookError::io(path, e);
    // Hash: an up-to-date scene is never read into memory; a scene to cook is then mapped (or
    // read, when small), and its bytes checked against the key unless they were just hashed.
    let hashed = timings.time(Stage::Hash, || -> Result<_> {
        let mut entry = Entry::open_with(&options.out_dir, path, &options.settings, options.verify)
            .map_err(io)?;
        let decision = entry.decide(options.force);
        let mut details = entry.details(&decision);
        // A no-op that rehashed or verified something records the stats it found, so the
        // next one trusts them.
        if !decision.cook() && entry.needs_record() {
            if let Err(e) = entry.record_stats() {
                details.push(format!("cannot update the cache manifest: {e}"));
            }
        }
        Ok((entry, decision, details))
    });
    let (mut entry, decision, details) = match hashed {
        Ok(h) => h,
        Err(e) => {
            report.reason = e.to_string();
            return finish(report);
        }
    };
    report.pack = Some(entry.pack().to_path_buf());
    report.reason = decision.to_string();
    report.details = details;
    if !decision.cook() {
        report.status = Status::Skipped;
        return finish(report);
    }
    // The remote cache, before anything is read: a verified pack from it is written as a
    // cooked one would be (`--force` cooks here).
    let remote = options.remote.as_deref().filter(|_| !options.force);
    if let Some(remote) = remote {
        match remote.fetch(entry.key()) {
            Fetch::Hit(hit) => {
                report.warnings = hit.warnings;
                report.nothing_to_draw = !hit.drawable;
                let line = format!(
                    "fetched from remote ({}, {:.2} s, hash verified)",
                    crate::remote::size(hit.bytes.len() as u64),
                    hit.seconds
                );
                // The line says where the pack came from; `--why` why it was not here.
                report
                    .details
                    .push(format!("not up to date here: {}", report.reason));
                report.reason = line.clone();
                report.remote = Some(line);
                match timings.time(Stage::Write, || entry.commit(&hit.bytes)) {
                    Ok(warning) => {
                        report.warnings.extend(warning);
                        report.status = Status::Fetched;
                    }
                    Err(e) => report.reason = e.to_string(),
                }
                return finish(report);
            }
            Fetch::Miss => report.remote = Some("not in the remote cache".into()),
            Fetch::Rejected(why) => {
                report.remote = Some(format!("remote pack not used ({why}), cooked here"))
            }
            Fetch::Failed(why) => {
                report.remote = Some(format!(
                    "remote failed ({why}), cooked here; remote off for the rest of this build"
                ))
            }
            Fetch::Off => report.remote = Some("remote off (see below), cooked here".into()),
        }
    }
    // The bytes to cook (part of the hash stage: they are checked against the key).
    let read_start = Instant::now();
    let bytes = entry.input();
    timings.extend(Stage::Hash, read_start.elapsed());
    let bytes = match bytes {
        Ok(b) => b,
        Err(e) => {
            report.reason = io(e).to_string();
            return finish(report);
        }
    };
    report.pack = Some(entry.pack().to_path_buf());
    // Parse, lower, consolidate, textures, and the pack value.
    let assembled = match assembled(
        path,
        bytes,
        entry.key().hash,
        &options.settings,
        timings,
        Some(textures),
    ) {
        Ok(c) => c,
        Err(e) => {
            report.reason = e.to_string();
            return finish(report);
        }
    };
    report.details.extend(assembled.texture_why);
    entry.set_textures(&assembled.texture_keys);
    // A mapped input that changed while it was cooked may have given bytes that are not the
    // keyed ones: nothing is written under that key.
    if let Some(what) = entry.input_changed() {
        report.reason = format!(
            "{}: the file changed while it was cooked ({what}), so no pack was written; cook it \
             again",
            path.display()
        );
        return finish(report);
    }
    report.warnings = assembled.warnings;
    report.nothing_to_draw = !assembled.drawable;
    let pack = assembled.pack;
    // Serialised straight into the pack's temporary file, checked there, then renamed.
    let written = timings.time(Stage::Write, || {
        entry.commit_with(|file| write_checked(path, entry.pack(), &pack, file))
    });
    drop(pack);
    match written {
        Ok((warning, bytes)) => {
            report.warnings.extend(warning);
            report.status = Status::Cooked;
            if let Some(remote) = options.remote.as_deref() {
                let upload = match remote.upload(entry.key(), &bytes) {
                    Ok(true) => "uploaded".to_string(),
                    Ok(false) => String::new(),
                    Err(why) => format!("upload failed ({why}); uploads off for this build"),
                };
                if !upload.is_empty() {
                    report.remote = Some(match report.remote.take() {
                        Some(r) => format!("{r}; {upload}"),
                        None => upload,
                    });
                }
            }
        }
        Err(e) => report.reason = e.to_string(),
    }
    finish(report)
}

/// Parse, lower, consolidate and textures on a `.dae` already read or mapped: what the encoder
/// takes. The pages of a mapped document's big number lists are given back as they are parsed
/// ([`collada::load_mapped`]), the document's bytes are freed as soon as the scene is lowered,
/// and its vertex arrays once consolidated, so they do not add to the peak memory of the later
/// stages.
fn front(
    path: &Path,
    bytes: cache::Bytes,
    settings: &Settings,
    timings: &Timings,
    cache: Option<&Arc<TextureCache>>,
) -> Result<(Scene, Consolidated, textures::Cooked)> {
    let mut scene = collada::load_mapped(path, &bytes, bytes.map(), timings)?;
    drop(bytes);
    let consolidated = timings.time(Stage::Consolidate, || {
        consolidate::consolidate(&mut scene, settings.vertex_cache)
    })?;
    let textures = timings.time(Stage::Textures, || match cache {
        Some(c) => textures::cook_cached(&scene, &consolidated.materials, settings, c),
        None => textures::cook(&scene, &consolidated.materials, settings),
    });
    Ok((scene, consolidated, textures))
}

/// A cooked pack, not yet serialised, and what the log says of it.
struct Assembled {
    pack: format::Pack,
    warnings: Vec<String>,
    /// It has at least one mesh instance.
    drawable: bool,
    /// Where each texture came from (`--why`), and the texture cache keys used.
    texture_why: Vec<String>,
    texture_keys: Vec<[u8; 32]>,
}

/// Parse to the pack value on a `.dae` already read.
fn assembled(
    path: &Path,
    bytes: cache::Bytes,
    source_hash: [u8; 32],
    settings: &Settings,
    timings: &Timings,
    cache: Option<&Arc<TextureCache>>,
) -> Result<Assembled> {
    let (scene, consolidated, mut textures) = front(path, bytes, settings, timings, cache)?;
    let texture_why = std::mem::take(&mut textures.why);
    let texture_keys = std::mem::take(&mut textures.cache_keys);
    Ok(timings.time(Stage::Encode, || {
        let pack = encode::encode(&scene, consolidated, textures, source_hash);
        drop(scene);
        Assembled {
            drawable: !pack.mesh_instances.is_empty(),
            warnings: pack.warnings.clone(),
            pack,
            texture_why,
            texture_keys,
        }
    }))
}

/// Serialises `pack` into `file` (the temporary file of `pack_path`, [`format::write_pack`]),
/// its writeback started piece by piece, and runs the player's checks on the bytes written
/// (mapped back, not copied): a pack the player would refuse is an error, never renamed into
/// place. Returns the map of the bytes written.
fn write_checked(
    dae: &Path,
    pack_path: &Path,
    pack: &format::Pack,
    file: &mut std::fs::File,
) -> Result<memmap2::Mmap> {
    let failed = |message: String| CookError::Write {
        file: pack_path.to_path_buf(),
        message,
    };
    use std::io::Write;
    let mut out = cache::Writeback::new(file);
    format::write_pack(pack, &mut out).map_err(|e| failed(e.to_string()))?;
    out.flush().map_err(|e| failed(e.to_string()))?;
    // SAFETY: a read-only map of the temporary file this build created, still holds open and
    // locked, and has just written; nothing else writes it (other writers use files of their
    // own, and the orphan sweep leaves locked files alone).
    let map = unsafe { memmap2::Mmap::map(&*file) }.map_err(|e| failed(e.to_string()))?;
    format::check_pack_bytes(&map).map_err(|what| CookError::Unplayable {
        file: dae.to_path_buf(),
        what,
    })?;
    Ok(map)
}

/// Parse to encode on a `.dae` already read, into memory: the serialised pack and its warnings
/// (for tests and tools; the build streams its packs into their files instead, [`cook_scene`]).
pub fn cook_bytes(
    path: &Path,
    bytes: Vec<u8>,
    source_hash: [u8; 32],
    settings: &Settings,
    timings: &Timings,
) -> Result<(Vec<u8>, Vec<String>)> {
    let bytes = cache::Bytes::Owned(bytes);
    let Assembled { pack, warnings, .. } =
        assembled(path, bytes, source_hash, settings, timings, None)?;
    timings.time(Stage::Encode, || {
        let bytes = format::to_aligned_bytes(&pack).map_err(|e| CookError::Write {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        drop(pack);
        // Never give out a pack the player refuses: its checks, on the bytes.
        format::check_pack_bytes(&bytes).map_err(|what| CookError::Unplayable {
            file: path.to_path_buf(),
            what,
        })?;
        Ok((bytes.to_vec(), warnings))
    })
}

/// Parse to encode up to the [`format::Pack`] value, unserialised (for tests and tools).
pub fn cook_pack(
    path: &Path,
    bytes: Vec<u8>,
    source_hash: [u8; 32],
    settings: &Settings,
    timings: &Timings,
) -> Result<format::Pack> {
    let (scene, consolidated, textures) =
        front(path, cache::Bytes::Owned(bytes), settings, timings, None)?;
    Ok(timings.time(Stage::Encode, || {
        encode::encode(&scene, consolidated, textures, source_hash)
    }))
}

/// Reads and cooks one `.dae` without the cache (key computed, nothing written).
pub fn cook_file(path: &Path, settings: &Settings) -> Result<format::Pack> {
    let bytes = std::fs::read(path).map_err(|e| CookError::io(path, e))?;
    let key = cache::key(path, &bytes, settings);
    cook_pack(path, bytes, key.hash, settings, &Timings::new())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_dae_files_recursively_sorted() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir_all(d.join("b/deeper")).unwrap();
        for f in [
            "z.dae",
            "a.DAE",
            "b/deeper/c.Dae",
            "b/notes.txt",
            "b/x.dae.bak",
        ] {
            std::fs::write(d.join(f), b"").unwrap();
        }
        let found = find_scenes(&[d.to_path_buf(), d.join("z.dae")]).unwrap();
        let rel: Vec<String> = found
            .iter()
            .map(|p| {
                p.strip_prefix(d)
                    .unwrap()
                    .to_string_lossy()
                    .replace('\\', "/")
            })
            .collect();
        assert_eq!(rel, vec!["a.DAE", "b/deeper/c.Dae", "z.dae"]);
        assert!(matches!(
            find_scenes(&[d.join("nope")]),
            Err(BuildError::Path { .. })
        ));
        assert!(matches!(
            find_scenes(&[d.join("b/notes.txt")]),
            Err(BuildError::NotDae(_))
        ));
        std::fs::create_dir(d.join("empty")).unwrap();
        assert!(matches!(
            find_scenes(&[d.join("empty")]),
            Err(BuildError::NoScenes(_))
        ));
    }

    #[test]
    fn a_panic_becomes_a_failed_report_naming_the_file() {
        let r = guarded(Path::new("dir/evil.dae"), || panic!("index out of bounds"));
        assert_eq!(r.status, Status::Failed);
        assert!(
            r.reason.starts_with("dir/evil.dae: internal error"),
            "{}",
            r.reason
        );
        assert!(r.reason.contains("index out of bounds"));
        let fine = guarded(Path::new("a.dae"), || SceneReport {
            source: "a.dae".into(),
            status: Status::Skipped,
            pack: None,
            reason: "up to date".into(),
            details: vec![],
            warnings: vec![],
            nothing_to_draw: false,
            remote: None,
            seconds: 0.0,
        });
        assert_eq!(fine.status, Status::Skipped);
    }
}
