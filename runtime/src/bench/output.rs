//! The files `player bench` writes and the tables it prints.
//!
//! In the output folder (default `bench/`):
//!
//! - `<technique>_<scene>.csv`: one row per light count, as the original engine wrote them;
//! - `bench.csv`: every row of every scene and technique;
//! - `accuracy.csv` (with `--accuracy`): one row per technique and precision setting;
//! - `texture_quality.csv` (with `--accuracy`, for scenes cooked from a `.dae` at hand): the
//!   cooker's texture quality levels, encode time against PSNR;
//! - `bench.json`: the [`BenchReport`] (schema version, settings, context, rows, accuracy
//!   rows, notes), which `--compare` reads back.
//!
//! The CSV columns: `scene, technique, lights, radius_m, frames, warmup_frames, settled`, then
//! median, p5 and p95 of `gpu_ms`, `cpu_ms` and `frame_ms`, then `pipeline_ms,
//! first_frame_extra_ms`, the counters (`instances_visible, instances_total, draw_calls,
//! triangles, vertices, lights_in_view, fragments_shaded, vertex_invocations`), the light
//! grid's (`lights_per_cell_mean, lights_per_cell_max, light_overflow,
//! light_evaluations_per_fragment`, empty for techniques without one), the memory
//! (`target_bytes, buffer_bytes, texture_bytes`), the adapter (`adapter, driver, device_type`)
//! and one `<pass>_gpu_ms_median` per pass (in a combined file, the union of the passes, empty
//! where a technique has no such pass).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::charts::file_stem;
use super::results::{AccuracyRow, BenchReport, Context, Row};
use super::run::BenchError;

/// The fixed columns of a row (before the per-pass ones).
pub const COLUMNS: [&str; 39] = [
    "scene",
    "technique",
    "lights",
    "radius_m",
    "frames",
    "warmup_frames",
    "settled",
    "gpu_ms_median",
    "gpu_ms_p5",
    "gpu_ms_p95",
    "cpu_ms_median",
    "cpu_ms_p5",
    "cpu_ms_p95",
    "frame_ms_median",
    "frame_ms_p5",
    "frame_ms_p95",
    "pipeline_ms",
    "first_frame_extra_ms",
    "instances_visible",
    "instances_total",
    "draw_calls",
    "triangles",
    "vertices",
    "lights_in_view",
    "fragments_shaded",
    "vertex_invocations",
    "lights_per_cell_mean",
    "lights_per_cell_max",
    "light_overflow",
    "light_evaluations_per_fragment",
    "target_bytes",
    "buffer_bytes",
    "texture_bytes",
    "adapter",
    "driver",
    "device_type",
    "backend",
    "commit",
    "cpu_threads",
];

/// The columns of `accuracy.csv`.
pub const ACCURACY_COLUMNS: [&str; 14] = [
    "scene",
    "technique",
    "setting",
    "lights",
    "gpu_ms_median",
    "gpu_ms_p5",
    "gpu_ms_p95",
    "frame_ms_median",
    "psnr_db",
    "mean_abs",
    "p99_abs",
    "flip_mean",
    "adapter",
    "driver",
];

/// A CSV field, quoted when it needs to be.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        String::new()
    }
}

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// Pass names of `rows` in first-seen order.
pub fn pass_names<'a>(rows: impl IntoIterator<Item = &'a Row>) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for r in rows {
        for p in &r.passes {
            if !names.contains(&p.name) {
                names.push(p.name.clone());
            }
        }
    }
    names
}

/// `rows` as CSV text with the per-pass columns of `passes`.
pub fn csv(rows: &[&Row], context: &Context) -> String {
    let passes = pass_names(rows.iter().copied());
    let mut s = COLUMNS.join(",");
    for p in &passes {
        let _ = write!(s, ",{}", field(&format!("{p}_gpu_ms_median")));
    }
    s.push('\n');
    for r in rows {
        let cells = [
            field(&r.scene),
            field(&r.technique),
            r.lights.to_string(),
            num(r.radius_m),
            r.frames.to_string(),
            r.warmup_frames.to_string(),
            r.settled.to_string(),
            num(r.gpu_ms.median),
            num(r.gpu_ms.p5),
            num(r.gpu_ms.p95),
            num(r.cpu_ms.median),
            num(r.cpu_ms.p5),
            num(r.cpu_ms.p95),
            num(r.frame_ms.median),
            num(r.frame_ms.p5),
            num(r.frame_ms.p95),
            num(r.pipeline_ms),
            num(r.first_frame_extra_ms),
            r.instances_visible.to_string(),
            r.instances_total.to_string(),
            r.draw_calls.to_string(),
            r.triangles.to_string(),
            r.vertices.to_string(),
            r.lights_in_view.to_string(),
            opt(r.fragments_shaded),
            opt(r.vertex_invocations),
            r.light_grid
                .map(|g| num(g.lights_per_cell_mean))
                .unwrap_or_default(),
            opt(r.light_grid.map(|g| g.lights_per_cell_max)),
            opt(r.light_grid.map(|g| g.overflow)),
            r.light_grid
                .map(|g| num(g.evaluations_per_fragment))
                .unwrap_or_default(),
            r.target_bytes.to_string(),
            r.buffer_bytes.to_string(),
            r.texture_bytes.to_string(),
            field(&context.adapter),
            field(&context.driver),
            field(&context.device_type),
            field(&context.backend),
            field(context.commit.as_deref().unwrap_or("")),
            context.cpu_threads.to_string(),
        ];
        s += &cells.join(",");
        for p in &passes {
            s.push(',');
            if let Some(ps) = r.passes.iter().find(|x| &x.name == p) {
                s += &num(ps.gpu_ms.median);
            }
        }
        s.push('\n');
    }
    s
}

/// The accuracy rows as CSV text.
pub fn accuracy_csv(rows: &[AccuracyRow], context: &Context) -> String {
    let mut s = ACCURACY_COLUMNS.join(",");
    s.push('\n');
    for r in rows {
        let cells = [
            field(&r.scene),
            field(&r.technique),
            field(&r.setting),
            r.lights.to_string(),
            num(r.gpu_ms.median),
            num(r.gpu_ms.p5),
            num(r.gpu_ms.p95),
            num(r.frame_ms.median),
            r.psnr_db.map(num).unwrap_or_else(|| "inf".into()),
            num(r.mean_abs),
            num(r.p99_abs),
            num(r.flip_mean),
            field(&context.adapter),
            field(&context.driver),
        ];
        s += &cells.join(",");
        s.push('\n');
    }
    s
}

fn write(path: &Path, text: &str) -> Result<PathBuf, BenchError> {
    // Written whole to a temporary name, then renamed: never half a file under the name.
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|cause| BenchError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
    Ok(path.to_path_buf())
}

/// Writes the CSV and JSON files of `report` into `dir` (created); returns them.
pub fn write_files(report: &BenchReport, dir: &Path) -> Result<Vec<PathBuf>, BenchError> {
    std::fs::create_dir_all(dir).map_err(|cause| BenchError::Io {
        path: dir.to_path_buf(),
        cause,
    })?;
    let mut written = Vec::new();
    let mut keys: Vec<(&str, &str)> = Vec::new();
    for r in &report.rows {
        if !keys.contains(&(r.technique.as_str(), r.scene.as_str())) {
            keys.push((r.technique.as_str(), r.scene.as_str()));
        }
    }
    for (technique, scene) in keys {
        let rows: Vec<&Row> = report
            .rows
            .iter()
            .filter(|r| r.technique == technique && r.scene == scene)
            .collect();
        let name = format!("{}_{}.csv", file_stem(technique), file_stem(scene));
        written.push(write(&dir.join(name), &csv(&rows, &report.context))?);
    }
    let all: Vec<&Row> = report.rows.iter().collect();
    written.push(write(&dir.join("bench.csv"), &csv(&all, &report.context))?);
    if !report.accuracy.is_empty() {
        written.push(write(
            &dir.join("accuracy.csv"),
            &accuracy_csv(&report.accuracy, &report.context),
        )?);
    }
    if !report.texture_quality.is_empty() {
        let mut s = String::from(
            "scene,quality,textures,seconds,megapixels_per_second,psnr_db_mean,psnr_db_min\n",
        );
        for t in &report.texture_quality {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{}",
                field(&t.scene),
                field(&t.quality),
                t.textures,
                num(t.seconds),
                num(t.megapixels_per_second),
                num(t.psnr_db_mean),
                num(t.psnr_db_min)
            );
        }
        written.push(write(&dir.join("texture_quality.csv"), &s)?);
    }
    let json = serde_json::to_string_pretty(report)
        .map_err(|e| BenchError::Invalid(format!("bench.json: {e}")))?;
    written.push(write(&dir.join("bench.json"), &json)?);
    Ok(written)
}

/// Reads a `bench.json` written by an earlier run.
pub fn read_report(path: &Path) -> Result<BenchReport, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|cause| BenchError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let report: BenchReport = serde_json::from_str(&text)
        .map_err(|e| BenchError::Invalid(format!("{}: not a bench.json: {e}", path.display())))?;
    if report.schema_version > super::results::SCHEMA_VERSION {
        return Err(BenchError::Invalid(format!(
            "{}: schema version {} is newer than this player's {}",
            path.display(),
            report.schema_version,
            super::results::SCHEMA_VERSION
        )));
    }
    Ok(report)
}

/// The table printed after a run: per scene, GPU and wall median per technique and light
/// count, and each technique's time as a ratio of the fastest at that count.
pub fn table(report: &BenchReport) -> String {
    let mut s = format!(
        "adapter: {} ({}, {} {}), {} CPU threads\n",
        report.context.adapter,
        report.context.device_type,
        report.context.driver,
        report.context.driver_info,
        report.context.cpu_threads
    );
    let mut scenes: Vec<&str> = Vec::new();
    for r in &report.rows {
        if !scenes.contains(&r.scene.as_str()) {
            scenes.push(&r.scene);
        }
    }
    for scene in scenes {
        let rows: Vec<&Row> = report.rows.iter().filter(|r| r.scene == scene).collect();
        let mut techniques: Vec<&str> = Vec::new();
        let mut lights: Vec<u32> = Vec::new();
        for r in &rows {
            if !techniques.contains(&r.technique.as_str()) {
                techniques.push(&r.technique);
            }
            if !lights.contains(&r.lights) {
                lights.push(r.lights);
            }
        }
        let _ = writeln!(
            s,
            "\n{scene}: GPU ms per frame, median (× the fastest at that light count)"
        );
        let _ = write!(s, "{:>7}", "lights");
        for t in &techniques {
            let _ = write!(s, " {t:>24}");
        }
        s.push('\n');
        for n in lights {
            let _ = write!(s, "{n:>7}");
            let at: Vec<Option<&Row>> = techniques
                .iter()
                .map(|t| {
                    rows.iter()
                        .copied()
                        .find(|r| r.technique == *t && r.lights == n)
                })
                .collect();
            let time = |r: &Row| {
                if r.gpu_ms.median > 0.0 {
                    r.gpu_ms.median
                } else {
                    r.frame_ms.median
                }
            };
            let best = at
                .iter()
                .flatten()
                .map(|r| time(r))
                .fold(f64::INFINITY, f64::min);
            for r in &at {
                match r {
                    Some(r) => {
                        let cell = format!(
                            "{:.2} (×{:.2}){}",
                            time(r),
                            time(r) / best,
                            if r.settled { "" } else { "*" }
                        );
                        let _ = write!(s, " {cell:>24}");
                    }
                    None => {
                        let _ = write!(s, " {:>24}", "-");
                    }
                }
            }
            s.push('\n');
        }
    }
    if report.rows.iter().any(|r| !r.settled) {
        s += "* the frame time did not settle within the warm-up cap\n";
    }
    s
}

/// `--compare`: each row's GPU and wall median beside the same row of `old`, as new / old.
pub fn compare(new: &BenchReport, old: &BenchReport) -> String {
    let mut s = format!(
        "compared with {} ({} on {})\n{:<24} {:<20} {:>6} {:>10} {:>10} {:>7} {:>10} {:>10} {:>7}\n",
        old.context.commit.as_deref().unwrap_or("an earlier run"),
        old.context.adapter,
        old.context.driver,
        "scene",
        "technique",
        "lights",
        "gpu old",
        "gpu new",
        "ratio",
        "frame old",
        "frame new",
        "ratio"
    );
    let ratio = |n: f64, o: f64| {
        if o > 0.0 && n.is_finite() {
            format!("{:.3}", n / o)
        } else {
            "-".into()
        }
    };
    let mut matched = 0;
    for r in &new.rows {
        let Some(o) = old
            .rows
            .iter()
            .find(|o| o.scene == r.scene && o.technique == r.technique && o.lights == r.lights)
        else {
            continue;
        };
        matched += 1;
        let _ = writeln!(
            s,
            "{:<24} {:<20} {:>6} {:>10.3} {:>10.3} {:>7} {:>10.3} {:>10.3} {:>7}",
            r.scene,
            r.technique,
            r.lights,
            o.gpu_ms.median,
            r.gpu_ms.median,
            ratio(r.gpu_ms.median, o.gpu_ms.median),
            o.frame_ms.median,
            r.frame_ms.median,
            ratio(r.frame_ms.median, o.frame_ms.median),
        );
    }
    for r in &new.accuracy {
        if let Some(o) = old
            .accuracy
            .iter()
            .find(|o| o.scene == r.scene && o.technique == r.technique && o.setting == r.setting)
        {
            matched += 1;
            let _ = writeln!(
                s,
                "{:<24} {:<20} {:>6} {:>10.3} {:>10.3} {:>7}   accuracy {}: FLIP {:.4} → {:.4}",
                r.scene,
                r.technique,
                r.lights,
                o.gpu_ms.median,
                r.gpu_ms.median,
                ratio(r.gpu_ms.median, o.gpu_ms.median),
                r.setting,
                o.flip_mean,
                r.flip_mean
            );
        }
    }
    if matched == 0 {
        s += "no row of this run matches a row of the earlier one (scene, technique, lights)\n";
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::results::{PassSummary, Summary};

    fn row(technique: &str, lights: u32, passes: &[(&str, f64)]) -> Row {
        Row {
            scene: "box, field".into(),
            technique: technique.into(),
            lights,
            radius_m: 1.5,
            frames: 3,
            warmup_frames: 4,
            settled: true,
            gpu_ms: Summary {
                median: passes.iter().map(|p| p.1).sum(),
                p5: 0.0,
                p95: 9.0,
            },
            cpu_ms: Summary::default(),
            frame_ms: Summary {
                median: 10.0,
                p5: 9.0,
                p95: 11.0,
            },
            passes: passes
                .iter()
                .map(|(n, t)| PassSummary {
                    name: n.to_string(),
                    gpu_ms: Summary {
                        median: *t,
                        p5: *t,
                        p95: *t,
                    },
                    vertex_invocations: Some(3),
                    fragment_invocations: Some(100),
                })
                .collect(),
            pipeline_ms: 0.0,
            first_frame_extra_ms: 0.0,
            instances_visible: 1,
            instances_total: 2,
            draw_calls: 1,
            triangles: 12,
            vertices: 24,
            lights_in_view: lights,
            fragments_shaded: Some(100 * passes.len() as u64),
            vertex_invocations: Some(3),
            light_grid: None,
            target_bytes: 1,
            buffer_bytes: 2,
            texture_bytes: 3,
        }
    }

    #[test]
    fn csv_has_the_promised_columns_and_the_union_of_passes() {
        let a = row("forward", 1, &[("surface", 1.0), ("resolve", 0.5)]);
        let b = row(
            "deferred-shading",
            1,
            &[("gbuffer", 2.0), ("resolve", 0.25)],
        );
        let ctx = Context {
            adapter: "llvmpipe".into(),
            ..Context::default()
        };
        let text = csv(&[&a, &b], &ctx);
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        for c in [
            "scene",
            "technique",
            "lights",
            "radius_m",
            "frames",
            "gpu_ms_median",
            "gpu_ms_p5",
            "gpu_ms_p95",
            "cpu_ms_median",
        ] {
            assert!(header.contains(&c), "{c} missing");
        }
        assert_eq!(
            &header[COLUMNS.len()..],
            [
                "surface_gpu_ms_median",
                "resolve_gpu_ms_median",
                "gbuffer_gpu_ms_median"
            ]
        );
        let first = lines.next().unwrap();
        // The scene name has a comma: quoted.
        assert!(
            first.starts_with("\"box, field\",forward,1,1.5000,"),
            "{first}"
        );
        assert!(first.ends_with(",1.0000,0.5000,"), "{first}");
        assert!(lines.next().unwrap().ends_with(",,0.2500,2.0000"));
        assert!(lines.next().is_none());
    }

    #[test]
    fn files_round_trip_and_compare_as_ratios() {
        let dir = tempfile::tempdir().unwrap();
        let report = BenchReport {
            schema_version: super::super::results::SCHEMA_VERSION,
            context: Context::default(),
            settings: serde_json::json!({"frames": 3}),
            rows: vec![
                row("forward", 1, &[("surface", 1.0)]),
                row("forward", 4, &[("surface", 2.0)]),
            ],
            accuracy: vec![],
            texture_quality: vec![],
            notes: vec!["note".into()],
        };
        let files = write_files(&report, dir.path()).unwrap();
        let names: Vec<String> = files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["forward_box__field.csv", "bench.csv", "bench.json"]);
        let back = read_report(&dir.path().join("bench.json")).unwrap();
        assert_eq!(back, report);
        let mut faster = report.clone();
        faster.rows[1].gpu_ms.median = 1.0;
        let text = compare(&faster, &report);
        assert!(text.contains(" 0.500 "), "{text}");
        assert!(text.contains(" 1.000 "), "{text}");
        let e = read_report(&dir.path().join("forward_box__field.csv")).unwrap_err();
        assert!(e.to_string().contains("not a bench.json"), "{e}");
        let t = table(&report);
        assert!(t.contains("box, field"), "{t}");
    }
}
