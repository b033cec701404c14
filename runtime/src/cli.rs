//! What the command lines of `player` and `shadelab` share beyond the settings and the GPU
//! options: the `--camera` value ([`CameraChoice`]), the check of an image path before
//! anything renders ([`check_png_out`]), and which precision settings a technique uses
//! ([`SettingsUse`]), so that reports show only those and an option that does not apply is a
//! warning ([`inapplicable`]).

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::camera::View;
use crate::renderer::{GBufferSettings, Technique};
use crate::scene::Scene;

/// `--camera`: which view renders.
///
/// | value | view |
/// |---|---|
/// | (none) | camera 0, or the framing camera when the scene has none |
/// | `N` | scene camera N, counted from 0 in document order |
/// | `frame` | the framing camera: a view of the scene's bounds, whatever cameras it has |
/// | any other text | the scene camera of that name (exactly, else ignoring case) |
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum CameraChoice {
    #[default]
    Default,
    Index(usize),
    Name(String),
    Frame,
}

/// Why `--camera` names no camera of a scene.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{path}: {what}; {available}")]
pub struct NoSuchCamera {
    pub path: PathBuf,
    /// "camera 5 does not exist (cameras count from 0)", "no camera is named \"top\"".
    pub what: String,
    /// The cameras the scene has, or that it has none, and the other choices.
    pub available: String,
}

impl FromStr for CameraChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<CameraChoice, String> {
        let s = s.trim();
        if s.is_empty() {
            return Err("empty; expected an index, a camera's name or `frame`".into());
        }
        if s.eq_ignore_ascii_case("frame") {
            return Ok(CameraChoice::Frame);
        }
        if s.bytes().all(|b| b.is_ascii_digit()) {
            return s
                .parse()
                .map(CameraChoice::Index)
                .map_err(|_| format!("{s} is not a camera index"));
        }
        Ok(CameraChoice::Name(s.to_string()))
    }
}

impl fmt::Display for CameraChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CameraChoice::Default => f.write_str("default"),
            CameraChoice::Index(i) => write!(f, "{i}"),
            CameraChoice::Name(n) => f.write_str(n),
            CameraChoice::Frame => f.write_str("frame"),
        }
    }
}

impl From<Option<usize>> for CameraChoice {
    fn from(index: Option<usize>) -> CameraChoice {
        index.map_or(CameraChoice::Default, CameraChoice::Index)
    }
}

impl CameraChoice {
    /// The scene camera this choice names in `scene` (`None` for the framing camera, and for
    /// the default when the scene has no camera).
    pub fn index(&self, path: &Path, scene: &Scene) -> Result<Option<usize>, NoSuchCamera> {
        let names: Vec<&str> = scene.cameras.iter().map(|c| c.name.as_str()).collect();
        match self {
            CameraChoice::Default => Ok((!names.is_empty()).then_some(0)),
            CameraChoice::Frame => Ok(None),
            CameraChoice::Index(i) if *i < names.len() => Ok(Some(*i)),
            CameraChoice::Index(i) => Err(NoSuchCamera {
                path: path.to_path_buf(),
                what: format!("camera {i} does not exist (cameras count from 0)"),
                available: available(&names),
            }),
            CameraChoice::Name(n) => names
                .iter()
                .position(|c| c == n)
                .or_else(|| {
                    let mut same = names
                        .iter()
                        .enumerate()
                        .filter(|(_, c)| c.eq_ignore_ascii_case(n));
                    match (same.next(), same.next()) {
                        (Some((i, _)), None) => Some(i),
                        _ => None,
                    }
                })
                .map(Some)
                .ok_or_else(|| NoSuchCamera {
                    path: path.to_path_buf(),
                    what: format!("no camera is named {n:?}"),
                    available: available(&names),
                }),
        }
    }

    /// The view this choice gives of `scene` for a viewport of `aspect`.
    pub fn view(&self, path: &Path, scene: &Scene, aspect: f32) -> Result<View, NoSuchCamera> {
        Ok(match self.index(path, scene)? {
            Some(i) => scene.view_or_default(i, aspect),
            None => scene.framing_view(aspect),
        })
    }

    /// The choice as JSON: the index, the name, `"frame"`, or `null` for the default.
    pub fn to_json(&self) -> serde_json::Value {
        match self {
            CameraChoice::Default => serde_json::Value::Null,
            CameraChoice::Index(i) => (*i).into(),
            CameraChoice::Name(n) => n.as_str().into(),
            CameraChoice::Frame => "frame".into(),
        }
    }
}

/// "cameras: 0 \"main\", 1 \"top\" (or `frame`: a view framing the scene)".
fn available(names: &[&str]) -> String {
    if names.is_empty() {
        return "the scene has no cameras: use `--camera frame`, or leave --camera out".into();
    }
    let list: Vec<String> = names
        .iter()
        .enumerate()
        .map(|(i, n)| format!("{i} {n:?}"))
        .collect();
    format!(
        "cameras: {} (or `frame`: a view framing the scene)",
        list.join(", ")
    )
}

/// Why an image cannot be written where `--out` says.
#[derive(Debug, thiserror::Error)]
pub enum OutError {
    #[error("--out {0}: is a folder; --out names the image file to write, a PNG (the only format written), e.g. {1}")]
    IsFolder(PathBuf, PathBuf),
    #[error("--out {0}: images are written as PNG only; name it {1}")]
    NotPng(PathBuf, PathBuf),
    #[error("--out {path}: cannot create the folder {folder}: {cause}")]
    NoFolder {
        path: PathBuf,
        folder: PathBuf,
        cause: std::io::Error,
    },
    #[error("--out {path}: cannot write into {folder}: {cause}")]
    NotWritable {
        path: PathBuf,
        folder: PathBuf,
        cause: std::io::Error,
    },
}

/// Checks, before anything renders, that a PNG can be written at `out`: it names a file
/// ending in `.png` (any case), not a folder; its folder exists or is created; and a file
/// can be created there (an existing `out` must be writable). Nothing is left behind but
/// the folders created.
pub fn check_png_out(out: &Path) -> Result<(), OutError> {
    let with_png = |p: &Path| {
        let mut name = p
            .file_name()
            .map(|n| n.to_os_string())
            .unwrap_or_else(|| "frame".into());
        if p.extension().is_some() {
            name = p.file_stem().map(|s| s.to_os_string()).unwrap_or(name);
        }
        name.push(".png");
        p.with_file_name(name)
    };
    if out.is_dir() {
        return Err(OutError::IsFolder(out.to_path_buf(), out.join("frame.png")));
    }
    let is_png = out
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        return Err(OutError::NotPng(out.to_path_buf(), with_png(out)));
    }
    let folder = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&folder).map_err(|cause| OutError::NoFolder {
        path: out.to_path_buf(),
        folder: folder.clone(),
        cause,
    })?;
    let not_writable = |cause| OutError::NotWritable {
        path: out.to_path_buf(),
        folder: folder.clone(),
        cause,
    };
    if out.exists() {
        // Opened for writing without truncating: the old image stays until the new one.
        std::fs::OpenOptions::new()
            .write(true)
            .open(out)
            .map_err(not_writable)?;
    } else {
        tempfile::NamedTempFile::new_in(&folder).map_err(not_writable)?;
    }
    Ok(())
}

/// Which precision settings a technique's output depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SettingsUse {
    /// `--gbuffer-normals`: the techniques with a G-buffer (tiled deferred's is deferred
    /// shading's).
    pub normals: bool,
    /// `--light-buffers`: the light pre-pass techniques (deferred and inferred lighting).
    pub light_buffers: bool,
    /// `--inferred-scale`: inferred lighting.
    pub inferred_scale: bool,
}

impl SettingsUse {
    /// The settings `technique` uses. (A new technique with a G-buffer or light buffers adds
    /// itself here.)
    pub fn of(technique: Technique) -> SettingsUse {
        SettingsUse {
            normals: matches!(
                technique,
                Technique::DeferredShading
                    | Technique::DeferredLighting
                    | Technique::InferredLighting
                    | Technique::TiledDeferred
            ),
            light_buffers: matches!(
                technique,
                Technique::DeferredLighting | Technique::InferredLighting
            ),
            inferred_scale: technique == Technique::InferredLighting,
        }
    }

    /// True when the technique uses none of the settings.
    pub fn none(self) -> bool {
        !(self.normals || self.light_buffers || self.inferred_scale)
    }

    /// The settings used, one line for reports ("normals octahedral16, light buffers
    /// rgba16f"); `None` when the technique uses none.
    pub fn line(self, s: &GBufferSettings) -> Option<String> {
        let parts = self.pairs(s);
        (!parts.is_empty()).then(|| {
            parts
                .iter()
                .map(|(k, v)| format!("{} {v}", k.replace('_', " ")))
                .collect::<Vec<_>>()
                .join(", ")
        })
    }

    /// The settings used as JSON: `gbuffer_normals`, `light_buffers`, `inferred_scale`, each
    /// only when the technique uses it.
    pub fn to_json(self, s: &GBufferSettings) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        if self.normals {
            m.insert("gbuffer_normals".into(), s.normal_encoding.name().into());
        }
        if self.light_buffers {
            m.insert("light_buffers".into(), s.light_format.name().into());
        }
        if self.inferred_scale {
            // As printed (0.7, not the f32's 0.699999988…).
            let scale: f64 = s.inferred_scale().to_string().parse().unwrap_or(f64::NAN);
            m.insert("inferred_scale".into(), scale.into());
        }
        serde_json::Value::Object(m)
    }

    fn pairs(self, s: &GBufferSettings) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        if self.normals {
            out.push(("normals", s.normal_encoding.to_string()));
        }
        if self.light_buffers {
            out.push(("light_buffers", s.light_format.to_string()));
        }
        if self.inferred_scale {
            out.push(("inferred_scale", s.inferred_scale().to_string()));
        }
        out
    }
}

/// The precision options given on the command line (`--gbuffer-normals`, `--light-buffers`,
/// `--inferred-scale`): the `id`s of [`SettingsArgs`](crate::renderer::settings::SettingsArgs)
/// whose value came from the command line, from clap's matches.
pub fn given_settings(matches: &clap::ArgMatches) -> Vec<&'static str> {
    ["gbuffer_normals", "light_buffers", "inferred_scale"]
        .into_iter()
        // Only ids the matches hold (asking for an unknown one panics in debug builds:
        // `player load` has no settings).
        .filter(|id| {
            matches.ids().any(|i| i.as_str() == *id)
                && matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine)
        })
        .collect()
}

/// One warning per option in `given` (ids as [`given_settings`] returns them) that none of
/// `techniques` uses: "--light-buffers does not apply to forward (only to deferred-lighting,
/// inferred-lighting); ignored".
pub fn inapplicable(given: &[&str], techniques: &[Technique]) -> Vec<String> {
    let mut out = Vec::new();
    for &id in given {
        let uses = |t: Technique| {
            let u = SettingsUse::of(t);
            match id {
                "gbuffer_normals" => u.normals,
                "light_buffers" => u.light_buffers,
                _ => u.inferred_scale,
            }
        };
        if techniques.iter().any(|&t| uses(t)) {
            continue;
        }
        let users: Vec<&str> = Technique::ALL
            .into_iter()
            .filter(|&t| uses(t))
            .map(Technique::name)
            .collect();
        let chosen: Vec<&str> = techniques.iter().map(|t| t.name()).collect();
        out.push(format!(
            "--{} does not apply to {} (only to {}); ignored",
            id.replace('_', "-"),
            chosen.join(", "),
            users.join(", ")
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::renderer::settings::{LightFormat, NormalEncoding};

    #[test]
    fn camera_values_parse() {
        assert_eq!("2".parse(), Ok(CameraChoice::Index(2)));
        assert_eq!("FRAME".parse(), Ok(CameraChoice::Frame));
        assert_eq!("top".parse(), Ok(CameraChoice::Name("top".into())));
        assert!("".parse::<CameraChoice>().is_err());
        assert_eq!(CameraChoice::from(None), CameraChoice::Default);
    }

    #[test]
    fn settings_are_shown_for_the_techniques_that_use_them() {
        let s = GBufferSettings {
            normal_encoding: NormalEncoding::Rgba8,
            light_format: LightFormat::Rg11b10Float,
            inferred_scale: 0.5,
            ..GBufferSettings::default()
        };
        assert_eq!(SettingsUse::of(Technique::Forward).line(&s), None);
        assert_eq!(
            SettingsUse::of(Technique::DeferredShading)
                .line(&s)
                .unwrap(),
            "normals rgba8"
        );
        assert_eq!(
            SettingsUse::of(Technique::DeferredLighting)
                .line(&s)
                .unwrap(),
            "normals rgba8, light buffers rg11b10f"
        );
        assert_eq!(
            SettingsUse::of(Technique::InferredLighting).to_json(&s),
            serde_json::json!({"gbuffer_normals": "rgba8", "light_buffers": "rg11b10f",
                               "inferred_scale": 0.5})
        );
        let w = inapplicable(&["light_buffers"], &[Technique::Forward]);
        assert_eq!(w.len(), 1);
        assert!(
            w[0].contains("--light-buffers does not apply to forward")
                && w[0].contains("deferred-lighting"),
            "{}",
            w[0]
        );
        assert!(inapplicable(&["light_buffers"], &Technique::ALL).is_empty());
        assert_eq!(
            inapplicable(&["inferred_scale"], &[Technique::DeferredShading]).len(),
            1
        );
    }

    #[test]
    fn given_settings_are_those_on_the_command_line() {
        use clap::{Args as _, Command};
        let cmd = crate::renderer::settings::SettingsArgs::augment_args(Command::new("t"));
        let m = cmd
            .clone()
            .try_get_matches_from(["t", "--light-buffers", "rgba32f"])
            .unwrap();
        assert_eq!(given_settings(&m), ["light_buffers"]);
        let m = cmd.try_get_matches_from(["t"]).unwrap();
        assert!(given_settings(&m).is_empty());
        // A command without the settings (`player load`).
        let m = Command::new("u").try_get_matches_from(["u"]).unwrap();
        assert!(given_settings(&m).is_empty());
    }

    #[test]
    fn out_paths_are_checked_before_rendering() {
        let dir = tempfile::tempdir().unwrap();
        let e = check_png_out(dir.path()).unwrap_err().to_string();
        assert!(e.contains("is a folder") && e.contains("PNG"), "{e}");
        let e = check_png_out(&dir.path().join("x.jpg"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("PNG only") && e.contains("x.png"), "{e}");
        // A missing folder is created.
        let deep = dir.path().join("a/b/x.png");
        check_png_out(&deep).unwrap();
        assert!(dir.path().join("a/b").is_dir() && !deep.exists());
        // A folder that cannot be created: its parent is a file.
        let file = dir.path().join("file");
        std::fs::write(&file, "").unwrap();
        let e = check_png_out(&file.join("sub/x.png"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("cannot create the folder") && e.contains("file"),
            "{e}"
        );
    }
}
