//! `player bench --accuracy`: what each precision setting costs in time and in error.
//!
//! For each scene, at one light count (the largest of `--lights`):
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
//! Each row is measured in steady state as the sweep measures ([`SceneRun::measure`]) and its
//! last frame is compared with the reference: PSNR, mean and 99th-percentile absolute error in
//! 8-bit steps, and mean FLIP. The depth format is not a setting: every technique uses one
//! reversed-Z `Depth32Float` target (the run notes it).

use std::path::{Path, PathBuf};

use super::results::{AccuracyRow, Summary};
use super::run::{BenchError, BenchOptions, BenchScene, Measured, SceneRun};
use crate::cook;
use crate::gpu::GpuContext;
use crate::image::{self, Image};
use crate::renderer::settings::{LightFormat, NormalEncoding};
use crate::renderer::{GBufferSettings, Technique};
use crate::shaders::ShaderLibrary;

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
        Technique::Forward => (false, false, false),
        Technique::DeferredShading => (true, false, false),
        Technique::DeferredLighting => (true, true, false),
        Technique::InferredLighting => (true, true, true),
    };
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
    let summary = |f: fn(&super::run::Sample) -> f64| {
        Summary::of(&m.samples.iter().map(f).collect::<Vec<_>>())
    };
    Ok((
        AccuracyRow {
            scene: run.name.clone(),
            technique: variant.technique.name().to_string(),
            setting: variant.setting.clone(),
            lights,
            gpu_ms: summary(|s| s.gpu_ms),
            frame_ms: summary(|s| s.wall_ms),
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

/// The accuracy rows of one scene, and the notes on what was skipped.
pub fn run(
    ctx: &GpuContext,
    scene: &BenchScene,
    cache: &Path,
    options: &BenchOptions,
    progress: &indicatif::ProgressBar,
) -> Result<(Vec<AccuracyRow>, Vec<String>), BenchError> {
    let mut notes = Vec::new();
    let lights = options.lights.iter().copied().max().unwrap_or(0);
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
        options.camera,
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
    progress.set_message(format!("{} · accuracy · reference", run.name));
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
            progress.set_message(format!("{} · accuracy · {t} {}", run.name, v.setting));
            let (row, _) = measure_variant(ctx, &mut run, &v, options, lights, Some(&reference))?;
            rows.push(row);
            progress.inc(1);
        }
    }
    if separate && has_textures {
        let mut compressed = SceneRun::open(
            ctx,
            &scene.pack,
            options.camera,
            options.width,
            options.height,
        )?;
        compressed.set_lights(options.lights.iter().copied().max().unwrap_or(0), options);
        for &t in &options.techniques {
            progress.set_message(format!("{} · accuracy · {t} BC textures", run.name));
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
    Ok((rows, notes))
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
        let base = GBufferSettings::default();
        for t in Technique::ALL {
            let v = variants(t);
            assert_eq!(v[0].setting, "default");
            for x in &v[1..] {
                let changed = (x.settings.normal_encoding != base.normal_encoding) as u32
                    + (x.settings.light_format != base.light_format) as u32
                    + ((x.settings.inferred_scale - base.inferred_scale).abs() > 1e-6) as u32;
                assert_eq!(changed, 1, "{t} {}", x.setting);
            }
        }
    }
}
