//! `player bench --accuracy`: what each precision setting costs in time and in error.
//!
//! For each scene, at one light count (the largest of `--lights`), with lights of a radius of
//! four grid spacings (or `--radius`) so that surfaces are lit (a light of the contract's
//! falloff is brighter than 1/16 of its colour only within a quarter of its radius):
//!
//! 1. the **reference**: forward shading at full precision with uncompressed textures (the
//!    scene cooked again with `cooker build --texture-format rgba8` into `cache/rgba8/`; a
//!    pack given without its `.dae` uses its own textures and says so). Its row is a second,
//!    independent render of the same configuration, so its error states how repeatable the
//!    renders are (zero on every adapter tried);
//! 2. every technique with its default settings, then with one setting changed at a time
//!    (the deferred techniques' G-buffer normal encoding; deferred and inferred lighting's
//!    light-buffer format; inferred lighting's scale from 0.25 to 1.0), all on the
//!    uncompressed-texture pack;
//! 3. every technique with its default settings on the pack as cooked (BC7 and BC5
//!    textures), when the scene has textures.
//!
//! Each row is measured in steady state as the sweep measures (`SceneRun::measure`) and its
//! last frame is compared with the reference: PSNR, mean and 99th-percentile absolute error in
//! 8-bit steps, and mean FLIP. The depth format is not a setting: every technique uses one
//! reversed-Z `Depth32Float` target (the run notes it).

use std::path::{Path, PathBuf};

use super::results::{AccuracyRow, TextureQualityRow};
use super::run::{BenchError, BenchOptions, BenchScene, Measured, SceneRun};
use crate::cook;
use crate::gpu::GpuContext;
use crate::image::{self, Image};
use crate::renderer::settings::{GridSettings, LightFormat, NormalEncoding};
use crate::renderer::{GBufferSettings, Technique};
use crate::shaders::ShaderLibrary;

/// The generated lights' radius for `--accuracy`, in largest grid spacings.
pub const ACCURACY_RADIUS_PER_SPACING: f64 = 4.0;

/// One configuration to measure: a technique, its settings, and which pack's textures.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    pub technique: Technique,
    /// `name=value` of what differs from the defaults (`default` when nothing does).
    pub setting: String,
    pub settings: GBufferSettings,
    /// Drawn from the pack as cooked (BC textures) instead of the uncompressed one.
    pub compressed_textures: bool,
}

/// The settings `technique` offers, each changed alone from the defaults.
pub fn variants(technique: Technique) -> Vec<Variant> {
    let base = GBufferSettings::default();
    let mut out = vec![Variant {
        technique,
        setting: "default".into(),
        settings: base,
        compressed_textures: false,
    }];
    let mut push = |setting: String, settings: GBufferSettings| {
        out.push(Variant {
            technique,
            setting,
            settings,
            compressed_textures: false,
        })
    };
    let (normals, lights, scale) = match technique {
        Technique::Forward | Technique::ClusteredForward => (false, false, false),
        Technique::DeferredShading | Technique::TiledDeferred => (true, false, false),
        Technique::DeferredLighting => (true, true, false),
        Technique::InferredLighting => (true, true, true),
    };
    if technique == Technique::ClusteredForward {
        let g = base.grid;
        let grid = |grid| GBufferSettings { grid, ..base };
        push(
            "depth-prepass=off".into(),
            grid(GridSettings {
                depth_prepass: false,
                ..g
            }),
        );
        for slices in [16, 32] {
            push(
                format!("cluster-slices={slices}"),
                grid(GridSettings { slices, ..g }),
            );
        }
        push(
            "cluster-tile=32".into(),
            grid(GridSettings { tile_size: 32, ..g }),
        );
    }
    if normals {
        for n in NormalEncoding::ALL
            .into_iter()
            .filter(|n| *n != base.normal_encoding)
        {
            push(
                format!("gbuffer-normals={n}"),
                GBufferSettings {
                    normal_encoding: n,
                    ..base
                },
            );
        }
    }
    if lights {
        for f in LightFormat::ALL
            .into_iter()
            .filter(|f| *f != base.light_format)
        {
            push(
                format!("light-buffers={f}"),
                GBufferSettings {
                    light_format: f,
                    ..base
                },
            );
        }
    }
    if scale {
        for s in [0.25f32, 0.5, 0.75, 1.0] {
            if (s - base.inferred_scale).abs() > 1e-6 {
                push(
                    format!("inferred-scale={s}"),
                    GBufferSettings {
                        inferred_scale: s,
                        ..base
                    },
                );
            }
        }
    }
    out
}

/// The error of `test` against `reference`: (PSNR dB or `None` when identical, mean steps,
/// p99 steps, mean FLIP).
pub fn errors(test: &Image, reference: &Image) -> (Option<f64>, f64, f64, f64) {
    let c = image::compare(test, reference);
    let psnr = image::psnr(test, reference);
    (
        psnr.is_finite().then_some(psnr),
        c.mean,
        c.p99 as f64,
        image::flip_mean(test, reference),
    )
}

/// The uncompressed-texture pack of a scene: cooked from its source into `cache/rgba8/`.
fn rgba8_pack(scene: &BenchScene, cache: &Path) -> Result<PathBuf, String> {
    let Some(dae) = &scene.source else {
        return Err(format!(
            "{}: its .dae is not at hand, so the reference keeps the pack's own textures and the texture rows are skipped",
            scene.pack.display()
        ));
    };
    let out = cache.join("rgba8");
    cook::cook_with(dae, &out, &["--texture-format", "rgba8", "--quiet"])
        .map_err(|e| format!("{}: cooking with uncompressed textures failed ({e}); the reference keeps the pack's own textures and the texture rows are skipped", dae.display()))?;
    cook::pack_for(dae, &out).ok_or_else(|| {
        format!(
            "{}: the cooker wrote no uncompressed-texture pack into {}",
            dae.display(),
            out.display()
        )
    })
}

/// Measures `variant` on `run` and compares its last frame with `reference`.
fn measure_variant(
    ctx: &GpuContext,
    run: &mut SceneRun,
    variant: &Variant,
    options: &BenchOptions,
    lights: u32,
    reference: Option<&Image>,
) -> Result<(AccuracyRow, Image), BenchError> {
    let mut shaders = ShaderLibrary::new();
    let mut renderer = variant.technique.build(
        ctx,
        &run.gpu,
        options.width,
        options.height,
        &variant.settings,
    );
    let m: Measured = run.measure(ctx, renderer.as_mut(), &mut shaders, options, true)?;
    let image = m
        .image
        .clone()
        .ok_or_else(|| BenchError::Invalid("the frame was not read back".into()))?;
    let (psnr_db, mean_abs, p99_abs, flip_mean) = match reference {
        Some(r) => errors(&image, r),
        None => (None, 0.0, 0.0, 0.0),
    };
    Ok((
        AccuracyRow {
            scene: run.name.clone(),
            technique: variant.technique.name().to_string(),
            setting: variant.setting.clone(),
            lights,
            gpu_ms: m.summary(|s| s.gpu_ms),
            frame_ms: m.summary(|s| s.wall_ms),
            psnr_db,
            mean_abs,
            p99_abs,
            flip_mean,
        },
        image,
    ))
}

/// Steps of [`run`] for one scene (for the progress bar).
pub fn steps(options: &BenchOptions) -> u64 {
    2 + options
        .techniques
        .iter()
        .map(|t| variants(*t).len() as u64 + 1)
        .sum::<u64>()
}

/// What [`run`] measured for one scene.
#[derive(Debug, Clone, Default)]
pub struct SceneAccuracy {
    pub rows: Vec<AccuracyRow>,
    pub texture_quality: Vec<TextureQualityRow>,
    /// The reference frame (`reference_<scene>.png` in the output).
    pub reference: Option<Image>,
    /// What was skipped, and why.
    pub notes: Vec<String>,
}

/// The accuracy rows of one scene, its texture quality levels, and the notes on what was
/// skipped.
pub fn run(
    ctx: &GpuContext,
    scene: &BenchScene,
    cache: &Path,
    options: &BenchOptions,
    progress: &indicatif::ProgressBar,
) -> Result<SceneAccuracy, BenchError> {
    let mut notes = Vec::new();
    let lights = options.lights.iter().copied().max().unwrap_or(0);
    // Lit enough to compare: with the contract's falloff a generated light is brighter than
    // 1/16 of its colour only within a quarter of its radius, so the sweep's radius (half a
    // spacing) leaves most surfaces near black and every error near zero.
    let options = &BenchOptions {
        radius_per_spacing: ACCURACY_RADIUS_PER_SPACING,
        ..options.clone()
    };
    if options.radius.is_none() {
        notes.push(format!(
            "{}: accuracy lights have a radius of {ACCURACY_RADIUS_PER_SPACING} grid spacings (the sweep's ½ leaves most surfaces near black); --radius sets it",
            scene.pack.display()
        ));
    }
    let (uncompressed, separate) = match rgba8_pack(scene, cache) {
        Ok(p) => (p, true),
        Err(note) => {
            notes.push(note);
            (scene.pack.clone(), false)
        }
    };
    let mut run = SceneRun::open(
        ctx,
        &uncompressed,
        &options.camera,
        options.width,
        options.height,
    )?;
    let has_textures = run.gpu.memory_bytes().1 > 0;
    let lights = run.set_lights(lights, options);
    let reference_variant = Variant {
        technique: Technique::Forward,
        setting: "reference".into(),
        settings: GBufferSettings::default(),
        compressed_textures: false,
    };
    super::step(progress, format!("{} · accuracy · reference", run.name));
    let (_, reference) = measure_variant(ctx, &mut run, &reference_variant, options, lights, None)?;
    progress.inc(1);
    let mut rows = Vec::new();
    // The reference again: its error is the renders' repeatability.
    let (row, _) = measure_variant(
        ctx,
        &mut run,
        &reference_variant,
        options,
        lights,
        Some(&reference),
    )?;
    rows.push(row);
    progress.inc(1);
    for &t in &options.techniques {
        for v in variants(t) {
            super::step(
                progress,
                format!("{} · accuracy · {t} {}", run.name, v.setting),
            );
            let (row, _) = measure_variant(ctx, &mut run, &v, options, lights, Some(&reference))?;
            rows.push(row);
            progress.inc(1);
        }
    }
    if separate && has_textures {
        let mut compressed = SceneRun::open(
            ctx,
            &scene.pack,
            &options.camera,
            options.width,
            options.height,
        )?;
        compressed.set_lights(options.lights.iter().copied().max().unwrap_or(0), options);
        for &t in &options.techniques {
            super::step(
                progress,
                format!("{} · accuracy · {t} BC textures", run.name),
            );
            let v = Variant {
                technique: t,
                setting: "textures=bc".into(),
                settings: GBufferSettings::default(),
                compressed_textures: true,
            };
            let (mut row, _) =
                measure_variant(ctx, &mut compressed, &v, options, lights, Some(&reference))?;
            row.scene = run.name.clone();
            rows.push(row);
            progress.inc(1);
        }
    } else {
        if separate {
            notes.push(format!(
                "{}: no textures, so BC against uncompressed textures is not measured",
                run.name
            ));
        }
        progress.inc(options.techniques.len() as u64);
    }
    notes.push(format!(
        "{}: the depth format is not a setting (every technique renders reversed-Z Depth32Float)",
        run.name
    ));
    super::step(
        progress,
        format!("{} · texture quality levels (cooker)", run.name),
    );
    let texture_quality = match texture_quality(scene, &run.name) {
        Ok(t) => t,
        Err(note) => {
            notes.push(note);
            Vec::new()
        }
    };
    Ok(SceneAccuracy {
        rows,
        texture_quality,
        reference: Some(reference),
        notes,
    })
}

/// The cooker's texture quality levels for a scene's textures: runs `cooker textures DAE
/// --json FILE` and sums each level over the textures. `Err` is a note on why there are none.
pub fn texture_quality(scene: &BenchScene, name: &str) -> Result<Vec<TextureQualityRow>, String> {
    let Some(dae) = &scene.source else {
        return Err(format!(
            "{name}: its .dae is not at hand, so the cooker's texture quality levels are not measured"
        ));
    };
    let cooker = cook::find_cooker().ok_or_else(|| {
        format!("{name}: no cooker executable, so texture quality is not measured")
    })?;
    let dir = tempfile::tempdir().map_err(|e| format!("{name}: a temporary folder: {e}"))?;
    let json = dir.path().join("textures.json");
    let out = std::process::Command::new(&cooker)
        .arg("textures")
        .arg(dae)
        .arg("--json")
        .arg(&json)
        .output()
        .map_err(|e| format!("running {}: {e}", cooker.display()))?;
    if !out.status.success() {
        return Err(format!(
            "{name}: `cooker textures` failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    let text = std::fs::read_to_string(&json).map_err(|e| format!("{}: {e}", json.display()))?;
    parse_texture_report(&text, name)
}

/// Sums `cooker textures --json` output per quality level.
pub fn parse_texture_report(text: &str, name: &str) -> Result<Vec<TextureQualityRow>, String> {
    let v: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| format!("{name}: `cooker textures --json` wrote no JSON: {e}"))?;
    let textures = v["textures"].as_array().cloned().unwrap_or_default();
    if textures.is_empty() {
        return Err(format!(
            "{name}: no textures, so texture quality is not measured"
        ));
    }
    let mut rows: Vec<TextureQualityRow> = Vec::new();
    let mut megapixels: Vec<f64> = Vec::new();
    // PSNR over the textures with an error (`null`: decoded exactly, infinite PSNR).
    let mut psnr_sum: Vec<(f64, u32)> = Vec::new();
    for t in &textures {
        for level in t["levels"].as_array().into_iter().flatten() {
            let quality = level["quality"].as_str().unwrap_or("?").to_string();
            let seconds = level["seconds"].as_f64().unwrap_or(0.0);
            let mps = level["megapixels_per_second"].as_f64().unwrap_or(0.0);
            let psnr = level["psnr_db"].as_f64().unwrap_or(f64::NAN);
            let i = match rows.iter().position(|r| r.quality == quality) {
                Some(i) => i,
                None => {
                    rows.push(TextureQualityRow {
                        scene: name.to_string(),
                        quality,
                        textures: 0,
                        seconds: 0.0,
                        megapixels_per_second: 0.0,
                        psnr_db_mean: 0.0,
                        psnr_db_min: f64::INFINITY,
                    });
                    megapixels.push(0.0);
                    psnr_sum.push((0.0, 0));
                    rows.len() - 1
                }
            };
            let r = &mut rows[i];
            r.textures += 1;
            r.seconds += seconds;
            megapixels[i] += mps * seconds;
            if psnr.is_finite() {
                psnr_sum[i].0 += psnr;
                psnr_sum[i].1 += 1;
                r.psnr_db_min = r.psnr_db_min.min(psnr);
            }
        }
    }
    for (i, r) in rows.iter_mut().enumerate() {
        r.megapixels_per_second = if r.seconds > 0.0 {
            megapixels[i] / r.seconds
        } else {
            0.0
        };
        r.psnr_db_mean = psnr_sum[i].0 / psnr_sum[i].1.max(1) as f64;
        if !r.psnr_db_min.is_finite() {
            r.psnr_db_min = r.psnr_db_mean;
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_setting_is_varied_alone_from_the_defaults() {
        assert_eq!(variants(Technique::Forward).len(), 1);
        assert_eq!(variants(Technique::DeferredShading).len(), 3);
        assert_eq!(variants(Technique::DeferredLighting).len(), 5);
        // Default, 2 normal encodings, 2 light formats, 4 scales (0.7 is the default).
        assert_eq!(variants(Technique::InferredLighting).len(), 9);
        // Default, the depth pre-pass, 8 and 32 slices, 32-pixel tiles.
        assert_eq!(variants(Technique::ClusteredForward).len(), 5);
        assert_eq!(variants(Technique::TiledDeferred).len(), 3);
        let base = GBufferSettings::default();
        for t in Technique::ALL {
            let v = variants(t);
            assert_eq!(v[0].setting, "default");
            for x in &v[1..] {
                let changed = (x.settings.normal_encoding != base.normal_encoding) as u32
                    + (x.settings.light_format != base.light_format) as u32
                    + ((x.settings.inferred_scale - base.inferred_scale).abs() > 1e-6) as u32
                    + (x.settings.grid.depth_prepass != base.grid.depth_prepass) as u32
                    + (x.settings.grid.slices != base.grid.slices) as u32
                    + (x.settings.grid.tile_size != base.grid.tile_size) as u32;
                assert_eq!(changed, 1, "{t} {}", x.setting);
            }
        }
    }

    #[test]
    fn texture_reports_sum_per_level() {
        let text = r#"{"schema_version": 1, "textures": [
            {"file": "a.png", "width": 4, "height": 4, "kind": "colour", "levels": [
                {"quality": "fast", "seconds": 1.0, "megapixels_per_second": 2.0, "psnr_db": 40.0},
                {"quality": "best", "seconds": 3.0, "megapixels_per_second": 1.0, "psnr_db": 44.0}]},
            {"file": "b.png", "width": 4, "height": 4, "kind": "normal", "levels": [
                {"quality": "fast", "seconds": 3.0, "megapixels_per_second": 4.0, "psnr_db": 30.0},
                {"quality": "best", "seconds": 1.0, "megapixels_per_second": 1.0, "psnr_db": 36.0}]},
            {"file": "c.png", "width": 4, "height": 4, "kind": "colour", "levels": [
                {"quality": "fast", "seconds": 0.0, "megapixels_per_second": 0.0, "psnr_db": null}]}]}"#;
        let rows = parse_texture_report(text, "s").unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].quality, "fast");
        // c.png decoded exactly: counted, but not in the mean PSNR.
        assert_eq!(rows[0].textures, 3);
        assert_eq!(rows[0].seconds, 4.0);
        // (2·1 + 4·3) megapixels over 4 s.
        assert_eq!(rows[0].megapixels_per_second, 3.5);
        assert_eq!(rows[0].psnr_db_mean, 35.0);
        assert_eq!(rows[0].psnr_db_min, 30.0);
        assert_eq!(rows[1].psnr_db_mean, 40.0);
        assert!(parse_texture_report(r#"{"textures": []}"#, "s")
            .unwrap_err()
            .contains("no textures"));
        assert!(parse_texture_report("nope", "s").is_err());
    }
}
