//! Cook on demand: what `player PATH` does with a `.dae` or a folder.
//!
//! The runtime never parses COLLADA and does not link the cooker. It runs the workspace's
//! `cooker` executable — the one next to the player's own executable (`cargo build` puts both
//! in `target/release/`), else the first on `PATH` — as `cooker build PATH --out cache/`, then
//! opens the packs it wrote: for each `.dae` under PATH, the newest `cache/<stem>-*.pack`.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Why input could not be turned into packs.
#[derive(Debug, thiserror::Error)]
pub enum CookError {
    #[error("{0}: no such file or folder")]
    Missing(PathBuf),
    #[error("cannot find the `cooker` executable next to {exe} or on PATH; build it with `cargo build --release -p shadelab-cooker`, or cook by hand: cooker build {input} --out cache/")]
    NoCooker { exe: String, input: String },
    #[error("running {cooker}: {cause}")]
    Run {
        cooker: PathBuf,
        cause: std::io::Error,
    },
    #[error("`{cooker} build {input} --out {out}` failed ({status}); its messages are above")]
    Failed {
        cooker: PathBuf,
        input: String,
        out: String,
        status: std::process::ExitStatus,
    },
    #[error("no scenes given, and neither assets/ in the current folder nor the bundled {built} exists; name a pack, a .dae or a folder")]
    NoDefaultScenes { built: PathBuf },
    #[error("{0}: no .dae files found")]
    NothingToCook(PathBuf),
    #[error("the cooker wrote no pack for {dae} in {out}")]
    NoPack { dae: PathBuf, out: PathBuf },
    #[error("{path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
}

fn has_ext(p: &Path, ext: &str) -> bool {
    p.extension()
        .and_then(OsStr::to_str)
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

/// True for a path named `*.pack`.
pub fn is_pack(p: &Path) -> bool {
    has_ext(p, "pack")
}

/// Every `.dae` under `path` (itself when it is one), sorted, extension case-insensitive.
pub fn find_dae(path: &Path) -> Result<Vec<PathBuf>, CookError> {
    if path.is_file() {
        return Ok(if has_ext(path, "dae") {
            vec![path.to_path_buf()]
        } else {
            vec![]
        });
    }
    let mut out = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let entries = std::fs::read_dir(&dir).map_err(|cause| CookError::Io {
            path: dir.clone(),
            cause,
        })?;
        for e in entries.flatten() {
            let p = e.path();
            match e.file_type() {
                Ok(t) if t.is_dir() => stack.push(p),
                Ok(_) if has_ext(&p, "dae") => out.push(p),
                _ => {}
            }
        }
    }
    out.sort();
    Ok(out)
}

/// The `cooker` executable: next to this executable, else on `PATH`.
pub fn find_cooker() -> Option<PathBuf> {
    let name = format!("cooker{}", std::env::consts::EXE_SUFFIX);
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        // Tests run from target/release/deps/; the binaries are one level up.
        for d in [dir.clone(), dir.join("..")] {
            let c = d.join(&name);
            if c.is_file() {
                return Some(c);
            }
        }
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join(&name))
            .find(|c| c.is_file())
    })
}

/// The newest `out/<stem>-*.pack` for a `.dae`.
pub fn pack_for(dae: &Path, out: &Path) -> Option<PathBuf> {
    let stem = dae.file_stem()?.to_str()?.to_string();
    let prefix = format!("{stem}-");
    std::fs::read_dir(out)
        .ok()?
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            let name = p.file_name()?.to_str()?.to_string();
            let rest = name.strip_prefix(&prefix)?;
            // The key is hex; a stem that merely starts like ours ("a" vs "a-b") is not ours.
            let key = rest.strip_suffix(".pack")?;
            if key.is_empty() || !key.chars().all(|c| c.is_ascii_hexdigit()) {
                return None;
            }
            let modified = e.metadata().and_then(|m| m.modified()).ok()?;
            Some((modified, p))
        })
        .max()
        .map(|(_, p)| p)
}

/// The scene a pack holds, from its name: `showroom` for `showroom-0123abcd.pack` (the
/// cooker's `<stem>-<key>.pack`), the file stem otherwise.
pub fn scene_name(pack: &Path) -> String {
    let stem = pack
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    match stem.rsplit_once('-') {
        Some((scene, key))
            if !scene.is_empty()
                && !key.is_empty()
                && key.chars().all(|c| c.is_ascii_hexdigit()) =>
        {
            scene.to_string()
        }
        _ => stem,
    }
}

/// `out` with the scene of `pack` inserted before the extension: `shot.png` and
/// `showroom-0123abcd.pack` give `shot-showroom.png` (`player render` of several scenes).
pub fn out_for_scene(out: &Path, pack: &Path) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match out.extension() {
        Some(ext) => format!("{stem}-{}.{}", scene_name(pack), ext.to_string_lossy()),
        None => format!("{stem}-{}", scene_name(pack)),
    };
    out.with_file_name(name)
}

/// Cooks `input` (a `.dae` or a folder) into `out` with the cooker executable and returns
/// the packs, one per `.dae`, in path order.
pub fn cook(input: &Path, out: &Path) -> Result<Vec<PathBuf>, CookError> {
    cook_with(input, out, &[])
}

/// [`cook`] with more options for `cooker build` (`--texture-format rgba8`, say).
pub fn cook_with(input: &Path, out: &Path, options: &[&str]) -> Result<Vec<PathBuf>, CookError> {
    if !input.exists() {
        return Err(CookError::Missing(input.to_path_buf()));
    }
    let daes = find_dae(input)?;
    if daes.is_empty() {
        return Err(CookError::NothingToCook(input.to_path_buf()));
    }
    let cooker = find_cooker().ok_or_else(|| CookError::NoCooker {
        exe: std::env::current_exe()
            .map(|e| e.display().to_string())
            .unwrap_or_else(|_| "the player".into()),
        input: input.display().to_string(),
    })?;
    eprintln!(
        "cooking {} with {} into {}",
        input.display(),
        cooker.display(),
        out.display()
    );
    let status = Command::new(&cooker)
        .arg("build")
        .arg(input)
        .arg("--out")
        .arg(out)
        .args(options)
        // The cooker's report is progress here: stderr, so that stdout holds only the
        // player's own output (`player render --json`).
        .stdout(std::io::stderr())
        .status()
        .map_err(|cause| CookError::Run {
            cooker: cooker.clone(),
            cause,
        })?;
    let packs: Vec<PathBuf> = daes.iter().filter_map(|d| pack_for(d, out)).collect();
    if !status.success() && packs.is_empty() {
        return Err(CookError::Failed {
            cooker,
            input: input.display().to_string(),
            out: out.display().to_string(),
            status,
        });
    }
    if packs.is_empty() {
        return Err(CookError::NoPack {
            dae: daes[0].clone(),
            out: out.to_path_buf(),
        });
    }
    Ok(packs)
}

/// The bundled scenes of the build: the workspace's `assets/` folder, where this crate was
/// compiled (the last choice of [`default_scenes`]).
pub const BUILD_ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets");

/// The scenes every binary opens when given none (`player`, `player render`, `player bench`,
/// `shadelab`), and why: `assets/` in the current folder when there is one, else the bundled
/// scenes of the build ([`BUILD_ASSETS`]).
pub fn default_scenes() -> Result<(PathBuf, &'static str), CookError> {
    let here = Path::new("assets");
    if here.is_dir() {
        return Ok((here.to_path_buf(), "assets/ of the current folder"));
    }
    let built = Path::new(BUILD_ASSETS);
    if built.is_dir() {
        let shown = std::fs::canonicalize(built).unwrap_or_else(|_| built.to_path_buf());
        return Ok((shown, "the bundled scenes of the build"));
    }
    Err(CookError::NoDefaultScenes {
        built: built.to_path_buf(),
    })
}

/// The scenes to open: `given` when not empty, else [`default_scenes`], said on stderr
/// ("scenes: /src/shadelab/assets (the bundled scenes of the build)").
pub fn scene_paths(given: &[PathBuf]) -> Result<Vec<PathBuf>, CookError> {
    if !given.is_empty() {
        return Ok(given.to_vec());
    }
    let (path, why) = default_scenes()?;
    eprintln!("scenes: {} ({why})", path.display());
    Ok(vec![path])
}

/// The packs `player [PATH]` opens: PATH itself when it is a pack, the cooked packs of a
/// `.dae` or folder, or those of the [`default_scenes`] without PATH.
pub fn packs_for(path: Option<&Path>, cache: &Path) -> Result<Vec<PathBuf>, CookError> {
    match path {
        Some(p) if is_pack(p) => {
            if p.is_file() {
                Ok(vec![p.to_path_buf()])
            } else {
                Err(CookError::Missing(p.to_path_buf()))
            }
        }
        Some(p) => cook(p, cache),
        None => {
            let mut packs = Vec::new();
            for p in scene_paths(&[])? {
                packs.extend(packs_for(Some(&p), cache)?);
            }
            Ok(packs)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_dae_files_case_insensitively_and_their_packs() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        for f in ["a.dae", "b.txt"] {
            std::fs::write(dir.path().join(f), "").unwrap();
        }
        std::fs::write(sub.join("C.DAE"), "").unwrap();
        let found = find_dae(dir.path()).unwrap();
        assert_eq!(found.len(), 2);
        let out = dir.path().join("cache");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("a-0123abcd.pack"), "").unwrap();
        std::fs::write(out.join("a-b-0123abcd.pack"), "").unwrap();
        std::fs::write(out.join("a-notes.pack"), "").unwrap();
        assert_eq!(
            pack_for(&dir.path().join("a.dae"), &out).unwrap(),
            out.join("a-0123abcd.pack")
        );
        assert!(pack_for(&sub.join("C.DAE"), &out).is_none());
    }

    #[test]
    fn scene_names_and_their_images() {
        assert_eq!(
            scene_name(Path::new("c/show-room-0123abcd.pack")),
            "show-room"
        );
        assert_eq!(scene_name(Path::new("c/analytic.pack")), "analytic");
        assert_eq!(
            out_for_scene(Path::new("shots/x.png"), Path::new("c/a-b-0123.pack")),
            Path::new("shots/x-a-b.png")
        );
        assert_eq!(
            out_for_scene(Path::new("x"), Path::new("c/a-01.pack")),
            Path::new("x-a")
        );
    }

    #[test]
    fn missing_input_is_named() {
        let e = packs_for(
            Some(Path::new("/nonexistent/scene.dae")),
            Path::new("cache"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("/nonexistent/scene.dae"), "{e}");
        let e = packs_for(Some(Path::new("/nonexistent/x.pack")), Path::new("cache"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.pack"), "{e}");
    }

    /// `player x.dae` without a `cooker` beside it or on PATH says which command builds one,
    /// naming the package as the workspace spells it.
    #[test]
    fn a_missing_cooker_names_the_command_that_builds_it() {
        let e = CookError::NoCooker {
            exe: "/opt/shadelab/player".into(),
            input: "scene.dae".into(),
        }
        .to_string();
        let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../cooker/Cargo.toml");
        let manifest = std::fs::read_to_string(manifest).unwrap();
        let package = manifest
            .lines()
            .find_map(|l| l.strip_prefix("name = \""))
            .and_then(|l| l.strip_suffix('"'))
            .unwrap();
        assert_eq!(package, "shadelab-cooker");
        assert!(
            e.contains(&format!("cargo build --release -p {package}")),
            "{e}"
        );
        assert!(e.contains("/opt/shadelab/player") && e.contains("cooker build scene.dae"));
    }
}
