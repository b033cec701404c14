//! `cooker textures`: what each BC7 quality level costs and buys, measured with the cooker's own
//! texture code on the textures real scenes use.
//!
//! For every texture the given scenes' materials reference (deduplicated by file and usage), the
//! report builds the mip chain exactly as the cook does ([`textures::mips`]: colour in linear
//! light, normal maps as renormalised vectors), then, for each [`TextureQuality`], compresses
//! the whole chain with [`textures::compress`] (BC7 for colour, BC5 for normal maps) and
//! measures:
//!
//! - **seconds**: wall-clock time to compress the whole chain (the mips themselves are built
//!   once, untimed). The chain is compressed again while the runs so far took less than
//!   [`MIN_SECONDS`] in all, at most [`MAX_RUNS`] times, and the fastest run is reported, so
//!   small textures are not measured by one noisy run.
//! - **megapixels per second**: the texels of the whole chain (every level) over `seconds`.
//! - **PSNR** (dB): level 0 decoded again ([`textures::decompress`], the `bcdec_rs` decoder)
//!   against the level-0 texels that were compressed, over 8-bit values: R, G and B for colour
//!   (alpha is not counted), the two stored channels (X and Y) for normal maps, whose level 0
//!   is the renormalised source. Infinite (JSON `null`) when the decoded level is exact.
//!
//! BC5 has no quality knob: a normal map's three levels compress to the same bytes, and their
//! times differ by noise only.
//!
//! # JSON (`--json FILE`, schema version 1)
//!
//! ```json
//! {
//!   "schema_version": 1,
//!   "textures": [
//!     {
//!       "file": "assets/textures/bricks_diffuse.png",
//!       "width": 256, "height": 256, "mips": 9,
//!       "kind": "colour",
//!       "levels": [
//!         { "quality": "fast", "seconds": 0.044, "megapixels_per_second": 1.98, "psnr_db": 58.48 },
//!         { "quality": "balanced", "seconds": 0.142, "megapixels_per_second": 0.61, "psnr_db": 60.79 },
//!         { "quality": "best", "seconds": 0.644, "megapixels_per_second": 0.14, "psnr_db": 64.56 }
//!       ]
//!     }
//!   ]
//! }
//! ```
//!
//! `file` is the texture's path as the scene resolves it (relative when the scene path given
//! was); `kind` is `"colour"` (BC7) or `"normal"` (BC5); `levels` lists `fast`, `balanced`,
//! `best` in that order; `psnr_db` is `null` for an exact result. Fields may be added in a
//! later version of the same schema; a change of meaning bumps `schema_version`.

use crate::scene::Image;
use crate::settings::TextureQuality;
use crate::textures::{self, Level, Usage};
use crate::timings::Timings;
use shadelab_format::TextureFormat;
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};
use std::time::Instant;

/// Version of the JSON layout (see the module doc).
pub const SCHEMA_VERSION: u32 = 1;

/// A chain is compressed again while the runs so far took less than this, in seconds.
pub const MIN_SECONDS: f64 = 0.25;

/// At most this many runs per texture and level.
pub const MAX_RUNS: usize = 10;

/// One texture to measure: decoded, with its mip chain built.
#[derive(Debug, Clone)]
pub struct Source {
    /// The image file, lexically cleaned (`a/./b.png` → `a/b.png`).
    pub file: PathBuf,
    pub usage: Usage,
    /// The chain as the cook builds it, level 0 first.
    pub levels: Vec<Level>,
    /// Whether any texel is not opaque (BC7's alpha profiles, as in the cook).
    pub alpha: bool,
}

/// The measurement of one texture at one quality level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelResult {
    pub quality: TextureQuality,
    pub seconds: f64,
    pub megapixels_per_second: f64,
    /// Infinite when the decoded level 0 is exact.
    pub psnr_db: f64,
}

/// Every quality level of one texture.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureResult {
    pub file: PathBuf,
    pub width: u32,
    pub height: u32,
    pub mips: u32,
    pub usage: Usage,
    /// In the order of [`TextureQuality::ALL`].
    pub levels: Vec<LevelResult>,
}

/// The whole report.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    pub textures: Vec<TextureResult>,
}

/// Why a report could not be made: one line per problem, each naming its file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", .0.join("\n"))]
pub struct ReportError(pub Vec<String>);

/// The JSON `kind` of a usage: `"colour"` or `"normal"`.
pub fn kind_name(usage: Usage) -> &'static str {
    match usage {
        Usage::Color => "colour",
        Usage::Normal => "normal",
    }
}

/// The compressed format of a usage: BC7 (sRGB) for colour, BC5 for normal maps.
pub fn compressed_format(usage: Usage) -> TextureFormat {
    match usage {
        Usage::Color => TextureFormat::Bc7Srgb,
        Usage::Normal => TextureFormat::Bc5Unorm,
    }
}

/// `a/./b/c.png` → `a/b/c.png` (lexical: `..` is kept).
fn clean(path: &Path) -> PathBuf {
    let mut out: PathBuf = path
        .components()
        .filter(|c| !matches!(c, Component::CurDir))
        .collect();
    if out.as_os_str().is_empty() {
        out = PathBuf::from(".");
    }
    out
}

/// The textures that the materials of the scenes under `paths` (`.dae` files or folders,
/// searched as `cooker build` does) reference, each (file, usage) once, decoded and with their
/// mip chains, in order of first use. Every scene that cannot be loaded and every texture that
/// cannot be read or decoded is an error line naming the file (the cook would use a
/// placeholder; a report about nothing would mislead). With `skip_missing`, textures that cannot
/// be read or decoded are left out instead, and their lines come back beside the sources
/// (scenes that cannot be loaded are still errors).
pub fn sources(
    paths: &[PathBuf],
    skip_missing: bool,
) -> Result<(Vec<Source>, Vec<String>), ReportError> {
    let scenes = crate::build::find_scenes(paths).map_err(|e| ReportError(vec![e.to_string()]))?;
    let mut errors = Vec::new();
    let mut wanted: Vec<(PathBuf, Usage, Image, PathBuf)> = Vec::new();
    let mut seen = BTreeSet::new();
    for dae in &scenes {
        let scene = match crate::collada::load(dae, &Timings::new()) {
            Ok(s) => s,
            Err(e) => {
                errors.push(e.to_string());
                continue;
            }
        };
        let all: Vec<usize> = (0..scene.materials.len()).collect();
        for (image, usage) in textures::requests(&scene, &all) {
            let image = &scene.images[image];
            let Some(path) = &image.path else {
                errors.push(format!(
                    "{}: image \"{}\" ({}): the URI does not name a local file",
                    dae.display(),
                    image.id,
                    image.uri
                ));
                continue;
            };
            let file = clean(path);
            let id = std::fs::canonicalize(&file).unwrap_or_else(|_| file.clone());
            if seen.insert((id, usage)) {
                let dir = dae.parent().unwrap_or(Path::new("")).to_path_buf();
                wanted.push((file, usage, image.clone(), dir));
            }
        }
        // The scene (its geometry) is dropped here, before the next one loads.
    }
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    for (file, usage, image, dir) in wanted {
        match textures::decode(&image, &dir) {
            Ok(rgba) => {
                let (w, h) = rgba.dimensions();
                let alpha = textures::has_alpha(rgba.as_raw());
                out.push(Source {
                    file,
                    usage,
                    levels: textures::mips(rgba.as_raw(), w, h, usage),
                    alpha,
                });
            }
            Err(reason) => {
                let line = format!(
                    "{}: image \"{}\" ({}): {reason}",
                    file.display(),
                    image.id,
                    image.uri
                );
                if skip_missing {
                    skipped.push(line);
                } else {
                    errors.push(line);
                }
            }
        }
    }
    if errors.is_empty() {
        Ok((out, skipped))
    } else {
        Err(ReportError(errors))
    }
}

/// Compresses `source`'s chain at `quality` (timed as the module doc says) and measures level
/// 0's PSNR.
pub fn measure(source: &Source, quality: TextureQuality) -> LevelResult {
    let format = compressed_format(source.usage);
    let mut best = f64::INFINITY;
    let mut total = 0.0;
    let mut level0 = Vec::new();
    for _ in 0..MAX_RUNS {
        let start = Instant::now();
        // As the cook compresses: every level's strips in one parallel loop.
        let chain = textures::compress_chain(&source.levels, format, quality, source.alpha);
        let seconds = start.elapsed().as_secs_f64();
        best = best.min(seconds);
        total += seconds;
        level0 = chain.into_iter().next().unwrap_or_default();
        if total >= MIN_SECONDS {
            break;
        }
    }
    let l0 = &source.levels[0];
    let decoded = textures::decompress(&level0, l0.width, l0.height, format);
    let channels = match source.usage {
        Usage::Color => 3,
        Usage::Normal => 2,
    };
    let texels: u64 = source
        .levels
        .iter()
        .map(|l| l.width as u64 * l.height as u64)
        .sum();
    LevelResult {
        quality,
        seconds: best,
        megapixels_per_second: texels as f64 / 1e6 / best.max(1e-9),
        psnr_db: shadelab_format::psnr_rgba8(&l0.rgba, &decoded, channels),
    }
}

/// Measures every source at every quality level. `on_start(done, file, quality)` is called
/// before each measurement, `done` counting those finished (for a progress bar). Sources are
/// measured one after the other, each compression using the whole rayon pool, so measurements
/// do not share cores with each other.
pub fn report(sources: &[Source], on_start: &dyn Fn(usize, &Path, TextureQuality)) -> Report {
    let mut done = 0;
    let mut textures = Vec::with_capacity(sources.len());
    for s in sources {
        let mut levels = Vec::with_capacity(TextureQuality::ALL.len());
        for q in TextureQuality::ALL {
            on_start(done, &s.file, q);
            levels.push(measure(s, q));
            done += 1;
        }
        textures.push(TextureResult {
            file: s.file.clone(),
            width: s.levels[0].width,
            height: s.levels[0].height,
            mips: s.levels.len() as u32,
            usage: s.usage,
            levels,
        });
    }
    Report { textures }
}

fn finite_or_null(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}

impl Report {
    /// The JSON object of the module doc.
    pub fn to_json(&self) -> serde_json::Value {
        let textures: Vec<serde_json::Value> = self
            .textures
            .iter()
            .map(|t| {
                let levels: Vec<serde_json::Value> = t
                    .levels
                    .iter()
                    .map(|l| {
                        serde_json::json!({
                            "quality": l.quality.name(),
                            "seconds": l.seconds,
                            "megapixels_per_second": finite_or_null(l.megapixels_per_second),
                            "psnr_db": finite_or_null(l.psnr_db),
                        })
                    })
                    .collect();
                serde_json::json!({
                    "file": t.file.display().to_string(),
                    "width": t.width,
                    "height": t.height,
                    "mips": t.mips,
                    "kind": kind_name(t.usage),
                    "levels": levels,
                })
            })
            .collect();
        serde_json::json!({ "schema_version": SCHEMA_VERSION, "textures": textures })
    }

    /// The table: one row per texture and level, then one total row per level (seconds summed,
    /// megapixels per second over the sum, PSNR averaged over the textures in dB, exact ones
    /// left out).
    pub fn table(&self) -> String {
        let name_w = self
            .textures
            .iter()
            .map(|t| t.file.display().to_string().chars().count())
            .chain([7])
            .max()
            .unwrap_or(7);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<name_w$}  {:>11}  {:<6}  {:<8}  {:>9}  {:>8}  {:>9}",
            "texture", "size", "kind", "level", "seconds", "MP/s", "PSNR dB"
        );
        let psnr_text = |p: f64| {
            if p.is_finite() {
                format!("{p:.2}")
            } else {
                "exact".to_string()
            }
        };
        for t in &self.textures {
            for l in &t.levels {
                let _ = writeln!(
                    out,
                    "{:<name_w$}  {:>11}  {:<6}  {:<8}  {:>9.4}  {:>8.2}  {:>9}",
                    t.file.display().to_string(),
                    format!("{}×{}", t.width, t.height),
                    kind_name(t.usage),
                    l.quality.name(),
                    l.seconds,
                    l.megapixels_per_second,
                    psnr_text(l.psnr_db)
                );
            }
        }
        for (i, q) in TextureQuality::ALL.iter().enumerate() {
            let rows: Vec<(&TextureResult, &LevelResult)> = self
                .textures
                .iter()
                .filter_map(|t| t.levels.get(i).map(|l| (t, l)))
                .collect();
            let seconds: f64 = rows.iter().map(|(_, l)| l.seconds).sum();
            let megapixels: f64 = rows
                .iter()
                .map(|(_, l)| l.seconds * l.megapixels_per_second)
                .sum();
            let finite: Vec<f64> = rows
                .iter()
                .map(|(_, l)| l.psnr_db)
                .filter(|p| p.is_finite())
                .collect();
            let mean = if finite.is_empty() {
                f64::INFINITY
            } else {
                finite.iter().sum::<f64>() / finite.len() as f64
            };
            let _ = writeln!(
                out,
                "{:<name_w$}  {:>11}  {:<6}  {:<8}  {:>9.4}  {:>8.2}  {:>9}",
                format!(
                    "total ({})",
                    shadelab_format::count(rows.len() as u64, "texture", "textures")
                ),
                "",
                "",
                q.name(),
                seconds,
                megapixels / seconds.max(1e-9),
                psnr_text(mean)
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn psnr_of_known_errors() {
        let a = [10u8, 20, 30, 255, 40, 50, 60, 255];
        assert!(shadelab_format::psnr_rgba8(&a, &a, 3).is_infinite());
        let mut b = a;
        b[0] = 11; // one step on one of six samples: MSE 1/6
        let expected = 10.0 * (255.0f64 * 255.0 * 6.0).log10();
        assert!((shadelab_format::psnr_rgba8(&a, &b, 3) - expected).abs() < 1e-9);
        // Channels past `channels` do not count.
        b[0] = 10;
        b[2] = 99;
        assert!(shadelab_format::psnr_rgba8(&a, &b, 2).is_infinite());
    }

    #[test]
    fn paths_are_cleaned_lexically() {
        assert_eq!(
            clean(Path::new("assets/./textures/a.png")),
            PathBuf::from("assets/textures/a.png")
        );
        assert_eq!(clean(Path::new("./a.png")), PathBuf::from("a.png"));
    }

    #[test]
    fn a_gradient_measures_at_every_level() {
        let (w, h) = (32u32, 16u32);
        let mut rgba = Vec::new();
        for y in 0..h {
            for x in 0..w {
                rgba.extend_from_slice(&[(x * 8) as u8, (y * 16) as u8, 128, 255]);
            }
        }
        let source = Source {
            file: "g.png".into(),
            usage: Usage::Color,
            levels: textures::mips(&rgba, w, h, Usage::Color),
            alpha: false,
        };
        let r = report(&[source], &|_, _, _| {});
        let t = &r.textures[0];
        assert_eq!((t.width, t.height, t.mips), (32, 16, 6));
        assert_eq!(t.levels.len(), 3);
        for l in &t.levels {
            assert!(l.psnr_db.is_finite() && l.psnr_db > 30.0, "{l:?}");
            assert!(l.seconds > 0.0 && l.megapixels_per_second > 0.0, "{l:?}");
        }
        let json = r.to_json();
        assert_eq!(json["schema_version"], 1);
        assert_eq!(json["textures"][0]["kind"], "colour");
        assert_eq!(json["textures"][0]["levels"][2]["quality"], "best");
        let table = r.table();
        assert!(
            table.contains("g.png") && table.contains("total (1 texture)"),
            "{table}"
        );
    }
}
