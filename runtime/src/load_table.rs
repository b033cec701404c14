//! `player load`: where a scene's load time and memory go, one table per scene.
//!
//! For every scene it
//!
//! 1. cooks the `.dae` cold (`cooker build DAE --out TMP --force --timings-json FILE`, into a
//!    temporary folder, with the `cooker` executable [`cook::find_cooker`] finds) and reads the
//!    cooker's per-phase timings; a pack given directly has no cook (the columns stay empty,
//!    with a note);
//! 2. measures the player's load of the pack in a fresh child process, the current executable
//!    re-run as `player PACK --measure-load --json` once per technique, so that each peak
//!    resident memory is that pack's alone;
//! 3. prints a table: the cook phases (hash … write, total), the load steps (map, the content
//!    hash — "skipped" with `--no-verify-hash`, which the children are given too — validate,
//!    upload, pipelines, rest of the first frame, total) and the memory (peak RSS, RSS before
//!    the pack was opened, pack size, RSS above that baseline ÷ pack size);
//!
//! and writes every row to `OUT/load.csv` and `OUT/load.json`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context as _};

use crate::cook;
use crate::memory::mib;
use crate::renderer::Technique;

/// The cook phases, in the cooker's order (`cooker build --timings-json`).
pub const COOK_PHASES: [&str; 7] = [
    "hash",
    "parse",
    "lower",
    "consolidate",
    "textures",
    "encode",
    "write",
];

/// `player load PATH... [--size WxH] [--renderer NAME|all] [--out DIR] [--json]`.
#[derive(Debug, Clone, clap::Args)]
pub struct LoadArgs {
    /// Packs, .dae files or folders (a folder's .dae files, or its packs when it has none).
    #[arg(required = true, value_name = "PATH")]
    pub paths: Vec<PathBuf>,
    /// Frame size of the first frame, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x360", value_name = "WxH")]
    pub size: String,
    /// Technique to load with, or `all` (one child process each).
    #[arg(long, default_value = "forward", value_name = "NAME|all")]
    pub renderer: String,
    /// Folder for load.csv and load.json.
    #[arg(long, default_value = "bench", value_name = "DIR")]
    pub out: PathBuf,
    /// Print the JSON document instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Passed on to each measuring child process.
    #[command(flatten)]
    pub gpu: crate::gpu::GpuOptions,
}

/// One scene to measure.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Input {
    /// A `.dae`: cooked cold first.
    Dae(PathBuf),
    /// A pack given as it is: no cook.
    Pack(PathBuf),
}

/// The scenes of `paths`, in order: a pack or a `.dae` as it is; a folder's `.dae` files
/// (recursively), or its packs when it has no `.dae`.
pub fn inputs(paths: &[PathBuf]) -> anyhow::Result<Vec<Input>> {
    let mut out = Vec::new();
    for p in paths {
        if !p.exists() {
            bail!("{}: no such file or folder", p.display());
        }
        if p.is_file() {
            if cook::is_pack(p) {
                out.push(Input::Pack(p.clone()));
            } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("dae")) {
                out.push(Input::Dae(p.clone()));
            } else {
                bail!("{}: neither a pack nor a .dae file", p.display());
            }
            continue;
        }
        let daes = cook::find_dae(p)?;
        if !daes.is_empty() {
            out.extend(daes.into_iter().map(Input::Dae));
            continue;
        }
        let mut packs: Vec<PathBuf> = std::fs::read_dir(p)
            .with_context(|| format!("{}: cannot list the folder", p.display()))?
            .flatten()
            .map(|e| e.path())
            .filter(|f| f.is_file() && cook::is_pack(f))
            .collect();
        packs.sort();
        if packs.is_empty() {
            bail!("{}: no .dae files or packs found", p.display());
        }
        out.extend(packs.into_iter().map(Input::Pack));
    }
    Ok(out)
}

/// The cooker's timings of one cold cook, in milliseconds.
#[derive(Debug, Clone, PartialEq)]
pub struct CookTimings {
    /// (phase, ms) in [`COOK_PHASES`] order.
    pub phases: Vec<(String, f64)>,
    /// The build's wall time.
    pub wall_ms: f64,
}

impl CookTimings {
    /// Reads `cooker build --timings-json` output.
    pub fn from_json(v: &serde_json::Value) -> Option<CookTimings> {
        let phases = v["phases"]
            .as_array()?
            .iter()
            .map(|p| Some((p["phase"].as_str()?.to_string(), p["ms"].as_f64()?)))
            .collect::<Option<Vec<_>>>()?;
        Some(CookTimings {
            phases,
            wall_ms: v["wall_ms"].as_f64()?,
        })
    }

    /// The time of `phase` (0 when it did not run).
    pub fn phase(&self, phase: &str) -> f64 {
        self.phases
            .iter()
            .find(|(n, _)| n == phase)
            .map_or(0.0, |(_, ms)| *ms)
    }
}

/// One scene's cook and loads.
#[derive(Debug, Clone)]
pub struct SceneLoad {
    pub scene: String,
    /// The `.dae`, when the scene was cooked.
    pub source: Option<PathBuf>,
    /// `None` for a pack given directly.
    pub cook: Option<CookTimings>,
    /// Why the cook columns are empty, when they are.
    pub note: Option<String>,
    pub pack_bytes: u64,
    /// `player PACK --measure-load --json` of each technique.
    pub loads: Vec<serde_json::Value>,
}

/// Cooks `dae` cold into `dir` and returns the pack and the cooker's timings.
pub fn cook_cold(dae: &Path, dir: &Path) -> anyhow::Result<(PathBuf, CookTimings)> {
    let cooker = cook::find_cooker().with_context(|| {
        format!(
            "{}: cannot find the `cooker` executable next to the player or on PATH; build it with `cargo build --release -p shadelab-cooker`",
            dae.display()
        )
    })?;
    let timings = dir.join("timings.json");
    let o = Command::new(&cooker)
        .arg("build")
        .arg(dae)
        .arg("--out")
        .arg(dir)
        .args(["--force", "--quiet", "--timings-json"])
        .arg(&timings)
        .output()
        .with_context(|| format!("{}: running {}", dae.display(), cooker.display()))?;
    if !o.status.success() {
        bail!(
            "{}: the cook failed ({}): {}",
            dae.display(),
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        );
    }
    let text = std::fs::read_to_string(&timings)
        .with_context(|| format!("{}: the cooker wrote no timings", timings.display()))?;
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: the cooker's timings are not JSON", timings.display()))?;
    let cook = CookTimings::from_json(&json)
        .with_context(|| format!("{}: unexpected timings layout", timings.display()))?;
    let pack = cook::pack_for(dae, dir)
        .with_context(|| format!("{}: the cooker wrote no pack", dae.display()))?;
    Ok((pack, cook))
}

/// Runs `exe PACK --measure-load --json --size SIZE --renderer NAME [--backend API]
/// [--adapter NAME] [--no-verify-hash]` in a child process (the last when this process was
/// given it).
pub fn measure_in_child(
    exe: &Path,
    pack: &Path,
    size: &str,
    technique: Technique,
    gpu: &crate::gpu::GpuOptions,
) -> anyhow::Result<serde_json::Value> {
    let o = Command::new(exe)
        .arg(pack)
        .args(["--measure-load", "--json", "--size", size, "--renderer"])
        .arg(technique.name())
        .args(gpu.to_args())
        .args(
            (!crate::pack::OpenOptions::process_default().verify_hash)
                .then_some("--no-verify-hash"),
        )
        .output()
        .with_context(|| format!("{}: running {}", pack.display(), exe.display()))?;
    if !o.status.success() {
        bail!(
            "{}: measuring the load with {technique} failed ({}): {}",
            pack.display(),
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        );
    }
    serde_json::from_slice(&o.stdout).with_context(|| {
        format!(
            "{}: `--measure-load --json` printed no JSON object",
            pack.display()
        )
    })
}

/// The scene name of a `.dae` or a pack (`<stem>` of `<stem>-<key>.pack`).
pub fn scene_name(input: &Input) -> String {
    match input {
        Input::Dae(p) => p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        Input::Pack(p) => {
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            match stem.rsplit_once('-') {
                Some((name, key))
                    if !key.is_empty() && key.chars().all(|c| c.is_ascii_hexdigit()) =>
                {
                    name.to_string()
                }
                _ => stem,
            }
        }
    }
}

/// Cooks (when it is a `.dae`) and measures one scene.
pub fn measure_scene(
    exe: &Path,
    input: &Input,
    size: &str,
    techniques: &[Technique],
    gpu: &crate::gpu::GpuOptions,
) -> anyhow::Result<SceneLoad> {
    let scene = scene_name(input);
    // The cooked pack lives in `_tmp` until the scene is measured.
    let (_tmp, pack, cook, source, note) = match input {
        Input::Dae(dae) => {
            let tmp = tempfile::Builder::new()
                .prefix("shadelab-load-")
                .tempdir()
                .with_context(|| format!("{}: cannot make a temporary folder", dae.display()))?;
            let (pack, cook) = cook_cold(dae, tmp.path())?;
            (Some(tmp), pack, Some(cook), Some(dae.clone()), None)
        }
        Input::Pack(p) => (
            None,
            p.clone(),
            None,
            None,
            Some("pack given directly: not cooked".to_string()),
        ),
    };
    let pack_bytes = std::fs::metadata(&pack)
        .with_context(|| format!("{}: cannot read the pack", pack.display()))?
        .len();
    let loads = techniques
        .iter()
        .map(|&t| measure_in_child(exe, &pack, size, t, gpu))
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(SceneLoad {
        scene,
        source,
        cook,
        note,
        pack_bytes,
        loads,
    })
}

fn f(v: &serde_json::Value, key: &str) -> Option<f64> {
    v[key].as_f64()
}

/// "53.4 MiB", "24.6 KiB".
fn size_text(bytes: u64) -> String {
    shadelab_format::size(bytes)
}

/// The text table of one scene.
pub fn table(s: &SceneLoad) -> String {
    let mut out = String::new();
    let what = match &s.source {
        Some(src) => format!("{} → {} pack", src.display(), size_text(s.pack_bytes)),
        None => format!("{} pack", size_text(s.pack_bytes)),
    };
    let _ = writeln!(out, "scene {} ({what})", s.scene);
    if let Some(first) = s.loads.first() {
        let _ = writeln!(
            out,
            "  adapter {}, {}×{}",
            first["adapter"].as_str().unwrap_or("?"),
            first["width"],
            first["height"]
        );
    }
    let w = 34;
    let _ = writeln!(out, "  {:<w$} {:>12}", "cook (cold, --force)", "ms");
    match &s.cook {
        Some(c) => {
            for p in COOK_PHASES {
                let _ = writeln!(out, "    {:<32} {:>12.2}", p, c.phase(p));
            }
            let _ = writeln!(out, "    {:<32} {:>12.2}", "total (wall)", c.wall_ms);
        }
        None => {
            let _ = writeln!(out, "    ({})", s.note.as_deref().unwrap_or("no cook"));
        }
    }
    let mut header = format!("  {:<w$}", "load");
    for l in &s.loads {
        let _ = write!(header, " {:>17}", l["renderer"].as_str().unwrap_or("?"));
    }
    let _ = writeln!(out, "{header}");
    let row = |out: &mut String, label: &str, cell: &dyn Fn(&serde_json::Value) -> String| {
        let mut line = format!("    {label:<32}");
        for l in &s.loads {
            let _ = write!(line, " {:>17}", cell(l));
        }
        let _ = writeln!(out, "{line}");
    };
    let ms = |key: &'static str| {
        move |l: &serde_json::Value| f(l, key).map_or("–".into(), |v| format!("{v:.2} ms"))
    };
    let mb = |key: &'static str| {
        move |l: &serde_json::Value| {
            l[key]
                .as_u64()
                .map_or("–".into(), |v| format!("{:.1} MiB", mib(v)))
        }
    };
    row(&mut out, "map", &ms("map_ms"));
    row(&mut out, "hash", &|l| {
        if l["hash_verified"].as_bool() == Some(false) {
            "skipped".into()
        } else {
            ms("hash_ms")(l)
        }
    });
    row(&mut out, "validate", &ms("validate_ms"));
    row(&mut out, "upload", &ms("upload_ms"));
    row(&mut out, "pipeline creation", &ms("pipelines_ms"));
    row(&mut out, "first frame (rest)", &ms("frame_ms"));
    row(&mut out, "total", &ms("total_ms"));
    let _ = writeln!(out, "  memory");
    row(&mut out, "peak RSS", &mb("peak_rss_bytes"));
    row(
        &mut out,
        "RSS before the pack (baseline)",
        &mb("baseline_rss_bytes"),
    );
    row(&mut out, "pack", &|_| size_text(s.pack_bytes));
    row(&mut out, "(peak − baseline) ÷ pack", &|l| {
        f(l, "rss_above_baseline_per_pack_byte").map_or("–".into(), |v| format!("{v:.2}×"))
    });
    out
}

/// The CSV columns of `load.csv`, one row per scene and technique.
pub fn csv_header() -> String {
    let mut cols = vec![
        "scene",
        "source",
        "pack_bytes",
        "renderer",
        "width",
        "height",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    cols.extend(COOK_PHASES.iter().map(|p| format!("cook_{p}_ms")));
    cols.push("cook_total_ms".into());
    for c in [
        "map_ms",
        "hash_ms",
        "validate_ms",
        "upload_ms",
        "pipelines_ms",
        "frame_ms",
        "first_frame_ms",
        "load_total_ms",
        "peak_rss_bytes",
        "baseline_rss_bytes",
        "rss_above_baseline_per_pack_byte",
        "adapter",
        "note",
    ] {
        cols.push(c.into());
    }
    cols.join(",")
}

/// A CSV field: quoted when it holds a comma, a quote or a line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The rows of one scene (one per technique).
pub fn csv_rows(s: &SceneLoad) -> Vec<String> {
    let num = |v: Option<f64>| v.map(|v| format!("{v:.4}")).unwrap_or_default();
    let int = |v: Option<u64>| v.map(|v| v.to_string()).unwrap_or_default();
    s.loads
        .iter()
        .map(|l| {
            let mut cells = vec![
                csv_field(&s.scene),
                csv_field(
                    &s.source
                        .as_ref()
                        .map(|p| p.display().to_string())
                        .unwrap_or_default(),
                ),
                s.pack_bytes.to_string(),
                csv_field(l["renderer"].as_str().unwrap_or("")),
                int(l["width"].as_u64()),
                int(l["height"].as_u64()),
            ];
            for p in COOK_PHASES {
                cells.push(num(s.cook.as_ref().map(|c| c.phase(p))));
            }
            cells.push(num(s.cook.as_ref().map(|c| c.wall_ms)));
            for k in [
                "map_ms",
                "hash_ms",
                "validate_ms",
                "upload_ms",
                "pipelines_ms",
                "frame_ms",
                "first_frame_ms",
                "total_ms",
            ] {
                cells.push(num(f(l, k)));
            }
            cells.push(int(l["peak_rss_bytes"].as_u64()));
            cells.push(int(l["baseline_rss_bytes"].as_u64()));
            cells.push(num(f(l, "rss_above_baseline_per_pack_byte")));
            cells.push(csv_field(l["adapter"].as_str().unwrap_or("")));
            cells.push(csv_field(s.note.as_deref().unwrap_or("")));
            cells.join(",")
        })
        .collect()
}

/// The JSON document of `load.json`.
pub fn json(scenes: &[SceneLoad], size: &str) -> serde_json::Value {
    let scenes: Vec<serde_json::Value> = scenes
        .iter()
        .map(|s| {
            serde_json::json!({
                "scene": s.scene,
                "source": s.source.as_ref().map(|p| p.display().to_string()),
                "pack_bytes": s.pack_bytes,
                "cook": s.cook.as_ref().map(|c| {
                    let mut phases = serde_json::Map::new();
                    for (n, ms) in &c.phases {
                        phases.insert(format!("{n}_ms"), serde_json::json!(ms));
                    }
                    phases.insert("total_ms".into(), serde_json::json!(c.wall_ms));
                    serde_json::Value::Object(phases)
                }),
                "note": s.note,
                "loads": s.loads,
            })
        })
        .collect();
    serde_json::json!({ "size": size, "scenes": scenes })
}

/// `player load`: measures every scene, prints the tables (or the JSON), writes
/// `OUT/load.csv` and `OUT/load.json`. A scene that fails is reported and the others are still
/// measured; the result is an error when any failed.
pub fn run(args: &LoadArgs) -> anyhow::Result<()> {
    crate::headless::parse_size(&args.size)?;
    let techniques: Vec<Technique> = if args.renderer.eq_ignore_ascii_case("all") {
        Technique::ALL.to_vec()
    } else {
        vec![args.renderer.parse::<Technique>()?]
    };
    let inputs = inputs(&args.paths)?;
    let exe = std::env::current_exe().context("cannot find the player's own executable")?;
    let mut scenes = Vec::new();
    let mut failed = 0;
    for input in &inputs {
        match measure_scene(&exe, input, &args.size, &techniques, &args.gpu) {
            Ok(s) => {
                if !args.json {
                    println!("{}", table(&s));
                }
                scenes.push(s);
            }
            Err(e) => {
                eprintln!("error: {e:#}");
                failed += 1;
            }
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create the folder", args.out.display()))?;
    let mut csv = csv_header() + "\n";
    for s in &scenes {
        for r in csv_rows(s) {
            csv += &r;
            csv.push('\n');
        }
    }
    let csv_path = args.out.join("load.csv");
    std::fs::write(&csv_path, csv)
        .with_context(|| format!("{}: cannot write", csv_path.display()))?;
    let doc = json(&scenes, &args.size);
    let json_path = args.out.join("load.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&doc)? + "\n")
        .with_context(|| format!("{}: cannot write", json_path.display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!("wrote {} and {}", csv_path.display(), json_path.display());
    }
    if failed > 0 {
        bail!("{failed} of {} scenes failed; see above", inputs.len());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_names_and_inputs() {
        assert_eq!(
            scene_name(&Input::Pack("c/grid-1080-81979073bb6f67a3.pack".into())),
            "grid-1080"
        );
        assert_eq!(scene_name(&Input::Pack("c/x.pack".into())), "x");
        assert_eq!(
            scene_name(&Input::Dae("a/light_sweep.dae".into())),
            "light_sweep"
        );
        let e = inputs(&["/nonexistent/a.dae".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/a.dae"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let txt = dir.path().join("notes.txt");
        std::fs::write(&txt, "").unwrap();
        let e = inputs(std::slice::from_ref(&txt)).unwrap_err().to_string();
        assert!(e.contains("notes.txt") && e.contains("neither"), "{e}");
        let e = inputs(&[dir.path().to_path_buf()]).unwrap_err().to_string();
        assert!(e.contains("no .dae files or packs"), "{e}");
        std::fs::write(dir.path().join("b-00ff.pack"), "").unwrap();
        assert_eq!(
            inputs(&[dir.path().to_path_buf()]).unwrap(),
            vec![Input::Pack(dir.path().join("b-00ff.pack"))]
        );
    }

    #[test]
    fn csv_has_one_column_per_header_field() {
        let s = SceneLoad {
            scene: "a,b".into(),
            source: None,
            cook: None,
            note: Some("pack given directly: not cooked".into()),
            pack_bytes: 10,
            loads: vec![
                serde_json::json!({"renderer": "forward", "width": 4, "height": 2,
                "map_ms": 1.0, "peak_rss_bytes": 5, "adapter": "x"}),
            ],
        };
        let rows = csv_rows(&s);
        assert_eq!(rows.len(), 1);
        let count = |l: &str| {
            let mut n = 1;
            let mut quoted = false;
            for c in l.chars() {
                match c {
                    '"' => quoted = !quoted,
                    ',' if !quoted => n += 1,
                    _ => {}
                }
            }
            n
        };
        assert_eq!(count(&rows[0]), count(&csv_header()));
        assert!(rows[0].starts_with("\"a,b\","));
    }
}
