//! The build driver behind `cooker build`: finds the scenes, decides per scene whether to cook
//! (the cache), runs the pipeline of the crate doc on those that need it, and reports.
//!
//! [`build`] is a library function, so the `cooker` binary, the top-level crate (the player's
//! cook-on-demand) and tests all drive the same code. Scenes cook in parallel in a rayon pool
//! of `jobs` threads, which the work inside a scene (geometries, textures) shares. A scene
//! that fails does not stop the others; a scene that panics is caught ([`std::panic::catch_unwind`],
//! the last line of defence) and reported as an internal error naming its file.

use crate::cache::{self, Decision};
use crate::error::{CookError, Result};
use crate::settings::Settings;
use crate::timings::Timings;
use crate::{collada, consolidate, encode, textures};
use rayon::prelude::*;
use shadelab_format as format;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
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
}

impl Default for Options {
    fn default() -> Options {
        Options {
            out_dir: PathBuf::from("cache"),
            force: false,
            jobs: 0,
            settings: Settings::default(),
        }
    }
}

/// What happened to one scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Cooked,
    /// Up to date: nothing was written.
    Skipped,
    Failed,
}

/// The outcome of one scene, for the log.
#[derive(Debug, Clone)]
pub struct SceneReport {
    pub source: PathBuf,
    pub status: Status,
    /// The pack (written or found); None when the scene failed before its key was known.
    pub pack: Option<PathBuf>,
    /// Why it was cooked or skipped (see [`cache::decide`]); the error for failures.
    pub reason: String,
    /// More lines for `--why`.
    pub details: Vec<String>,
    /// The pack's warnings (cooked scenes only).
    pub warnings: Vec<String>,
    pub seconds: f64,
}

/// The outcome of a build.
#[derive(Debug, Default)]
pub struct Report {
    /// In the order of [`find_scenes`].
    pub scenes: Vec<SceneReport>,
    pub timings: Timings,
}

impl Report {
    pub fn count(&self, status: Status) -> usize {
        self.scenes.iter().filter(|s| s.status == status).count()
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
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs)
        .thread_name(|i| format!("cooker-{i}"))
        .build()
        .map_err(|e| BuildError::Pool {
            jobs: options.jobs,
            message: e.to_string(),
        })?;
    let timings = Timings::new();
    let reports = pool.install(|| {
        scenes
            .par_iter()
            .map(|s| {
                let r = cook_scene_guarded(s, options, &timings);
                on_scene(&r);
                r
            })
            .collect()
    });
    Ok(Report {
        scenes: reports,
        timings,
    })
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
                seconds: start.elapsed().as_secs_f64(),
            }
        }
    }
}

/// Hashes one scene, and cooks and writes it when the cache says so.
pub fn cook_scene(path: &Path, options: &Options, timings: &Timings) -> SceneReport {
    let start = Instant::now();
    let mut report = SceneReport {
        source: path.to_path_buf(),
        status: Status::Failed,
        pack: None,
        reason: String::new(),
        details: Vec::new(),
        warnings: Vec::new(),
        seconds: 0.0,
    };
    let finish = |mut r: SceneReport| {
        r.seconds = start.elapsed().as_secs_f64();
        r
    };
    // 1. hash: from a memory map, so an up-to-date scene is never read into memory; a scene
    // to cook is then read, and its bytes checked against the key.
    let hashed = timings.time("hash", || -> Result<_> {
        let key =
            cache::key_of_file(path, &options.settings).map_err(|e| CookError::io(path, e))?;
        let pack = cache::pack_path(&options.out_dir, path, &key);
        let previous = match cache::pack_state(&pack) {
            cache::PackState::Valid if !options.force => None, // skipped: no need to read it
            _ => cache::previous(&options.out_dir, path),
        };
        let decision = cache::decide(&pack, &key, previous.as_ref(), options.force);
        if !decision.cook {
            return Ok((key, pack, decision, Vec::new()));
        }
        let bytes = cache::read_file(path).map_err(|e| CookError::io(path, e))?;
        if key.inputs.first().and_then(|i| i.hash) == Some(*blake3::hash(&bytes).as_bytes()) {
            return Ok((key, pack, decision, bytes));
        }
        // The file changed since it was hashed: the pack is named after what it holds.
        let key = cache::key(path, &bytes, &options.settings);
        let pack = cache::pack_path(&options.out_dir, path, &key);
        Ok((key, pack, decision, bytes))
    });
    let (
        key,
        pack,
        Decision {
            cook,
            reason,
            details,
        },
        bytes,
    ) = match hashed {
        Ok(h) => h,
        Err(e) => {
            report.reason = e.to_string();
            return finish(report);
        }
    };
    report.pack = Some(pack.clone());
    report.reason = reason;
    report.details = details;
    if !cook {
        report.status = Status::Skipped;
        return finish(report);
    }
    // 2–5. parse, lower, consolidate, textures, encode
    let cooked = cook_bytes(path, bytes, key.hash, &options.settings, timings);
    let (packed, warnings) = match cooked {
        Ok(c) => c,
        Err(e) => {
            report.reason = e.to_string();
            return finish(report);
        }
    };
    report.warnings = warnings;
    // 6. write
    let written = timings.time("write", || {
        cache::write_atomic(&pack, &packed).map_err(|e| CookError::Write {
            file: pack.clone(),
            message: e.to_string(),
        })?;
        // The manifest only improves the log; failing to update it is a warning.
        if let Err(e) = cache::record(&options.out_dir, path, &key, &pack) {
            return Ok(Some(format!(
                "{}: cannot update the cache manifest: {e}",
                options.out_dir.display()
            )));
        }
        Ok::<_, CookError>(None)
    });
    match written {
        Ok(warning) => {
            report.warnings.extend(warning);
            report.status = Status::Cooked;
        }
        Err(e) => report.reason = e.to_string(),
    }
    finish(report)
}

/// Stages 2–4: parse and lower, consolidate, textures. The document's bytes are freed as soon
/// as the scene is lowered, so they do not add to the peak memory of the later stages.
fn front(
    path: &Path,
    bytes: Vec<u8>,
    settings: &Settings,
    timings: &Timings,
) -> Result<(crate::scene::Scene, Vec<format::Mesh>, textures::Cooked)> {
    let mut scene = collada::load_bytes(path, &bytes, timings)?;
    drop(bytes);
    let meshes = timings.time("consolidate", || consolidate::consolidate(&scene))?;
    // The lowered vertex arrays are in the meshes now; only the parts' symbols are still read
    // (by the material binding of the later stages).
    for part in scene.geometries.iter_mut().flat_map(|g| g.parts.iter_mut()) {
        part.positions = Vec::new();
        part.normals = None;
        part.uvs = None;
        part.indices = Vec::new();
    }
    let cooked = timings.time("textures", || {
        textures::cook(
            &scene,
            &encode::used_materials(&scene),
            settings.texture_quality,
        )
    });
    Ok((scene, meshes, cooked))
}

/// Stages 2–5 on a `.dae` already read: the serialised pack and its warnings.
pub fn cook_bytes(
    path: &Path,
    bytes: Vec<u8>,
    source_hash: [u8; 32],
    settings: &Settings,
    timings: &Timings,
) -> Result<(Vec<u8>, Vec<String>)> {
    let (scene, meshes, cooked) = front(path, bytes, settings, timings)?;
    timings.time("encode", || {
        let pack = encode::encode(&scene, meshes, cooked, source_hash);
        drop(scene);
        let bytes = format::to_bytes(&pack).map_err(|e| CookError::Write {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok((bytes, pack.warnings))
    })
}

/// Stages 2–5 up to the [`format::Pack`] value, unserialised (for tests and tools).
pub fn cook_pack(
    path: &Path,
    bytes: Vec<u8>,
    source_hash: [u8; 32],
    settings: &Settings,
    timings: &Timings,
) -> Result<format::Pack> {
    let (scene, meshes, cooked) = front(path, bytes, settings, timings)?;
    Ok(timings.time("encode", || {
        encode::encode(&scene, meshes, cooked, source_hash)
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
            seconds: 0.0,
        });
        assert_eq!(fine.status, Status::Skipped);
    }
}
