//! The `player` executable: `player render` writes an image and prints the adapter, counters
//! and pass timings; a damaged pack is an error naming it; without a display the window says
//! so and points to `player render`; on an X server (Xvfb, as in `.ci/run`) the window opens,
//! renders, takes F5 / F7 / F4 / F9 / Space / H / O, opens a scene sent to it as a dropped file
//! is, saves screenshots that differ where the view differs, and quits on Esc.
//!
//! The window test needs `Xvfb` and `xdotool`. Outside CI it is skipped (with a message) when
//! they are missing; under CI (`CI` set) their absence is a failure.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use shadelab_testkit::FlatScene;

const PLAYER: &str = env!("CARGO_BIN_EXE_player");

fn analytic_pack(dir: &Path) -> PathBuf {
    let p = dir.join("analytic.pack");
    std::fs::write(
        &p,
        shadelab_format::to_bytes(&FlatScene::analytic().to_pack()).unwrap(),
    )
    .unwrap();
    p
}

#[test]
fn render_writes_the_image_and_prints_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let out = dir.path().join("frame.png");
    let o = Command::new(PLAYER)
        .args(["render"])
        .arg(&pack)
        .args([
            "--renderer",
            "forward",
            "--camera",
            "0",
            "--size",
            "160x90",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for needle in [
        "adapter:",
        "counters: instances 1/1 visible",
        "GPU pass timings",
        "wrote",
    ] {
        assert!(stdout.contains(needle), "missing {needle:?} in:\n{stdout}");
    }
    let img = image::open(&out).unwrap();
    assert_eq!((img.width(), img.height()), (160, 90));
}

#[test]
fn damaged_packs_and_bad_arguments_are_errors_that_say_what() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let mut bytes = std::fs::read(&pack).unwrap();
    bytes.truncate(bytes.len() - 100);
    let bad = dir.path().join("cut.pack");
    std::fs::write(&bad, &bytes).unwrap();
    let out = dir.path().join("x.png");
    let run = |args: &[&std::ffi::OsStr]| {
        let o = Command::new(PLAYER).args(args).output().unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let (ok, err) = run(&[
        "render".as_ref(),
        bad.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(
        !ok && err.contains("cut.pack") && err.contains("truncated"),
        "{err}"
    );
    let (ok, err) = run(&[
        "render".as_ref(),
        pack.as_os_str(),
        "--camera".as_ref(),
        "5".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(!ok && err.contains("camera 5 does not exist"), "{err}");
    let (ok, err) = run(&[
        "render".as_ref(),
        pack.as_os_str(),
        "--renderer".as_ref(),
        "forward-plus".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(!ok && err.contains("forward-plus"), "{err}");
}

#[test]
fn without_a_display_the_window_points_to_player_render() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let o = Command::new(PLAYER)
        .arg(&pack)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("no display") && err.contains("player render"),
        "{err}"
    );
}

#[test]
fn measure_load_reports_the_three_steps() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let o = Command::new(PLAYER)
        .arg(&pack)
        .args(["--measure-load", "--size", "64x36"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for needle in ["open + validate", "upload", "first frame"] {
        assert!(out.contains(needle), "missing {needle:?} in:\n{out}");
    }
}

fn positive(v: &serde_json::Value, key: &str) -> f64 {
    let x = v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing or not a number in {v}"));
    assert!(x.is_finite() && x > 0.0, "{key} = {x} in {v}");
    x
}

#[test]
fn measure_load_json_has_the_timings_and_the_memory() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let o = Command::new(PLAYER)
        .arg(&pack)
        .args(["--measure-load", "--json", "--size", "64x36"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "map_ms",
        "validate_ms",
        "upload_ms",
        "pipelines_ms",
        "first_frame_ms",
        "total_ms",
        "pack_bytes",
    ] {
        positive(&v, key);
    }
    let frame = v["frame_ms"].as_f64().unwrap();
    assert!(frame.is_finite() && frame >= 0.0);
    assert_eq!(v["renderer"], "forward");
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(64), Some(36))
    );
    assert!(v["adapter"].as_str().is_some_and(|a| !a.is_empty()));
    if cfg!(target_os = "linux") {
        let peak = positive(&v, "peak_rss_bytes");
        let base = positive(&v, "baseline_rss_bytes");
        assert!(peak >= base, "{v}");
        positive(&v, "rss_above_baseline_per_pack_byte");
        positive(&v["memory_after_frame"], "peak");
    }
}

#[test]
fn load_cooks_measures_and_writes_the_table_csv_and_json() {
    // The player finds the cooker beside itself; `cargo test --workspace` builds it, a
    // `cargo test -p shadelab-runtime` alone may not have.
    let cooker =
        Path::new(PLAYER).with_file_name(format!("cooker{}", std::env::consts::EXE_SUFFIX));
    if !cooker.is_file() {
        assert!(
            std::env::var_os("CI").is_none(),
            "{} is missing; CI builds the workspace",
            cooker.display()
        );
        eprintln!(
            "skipped: no {} (cargo build --release -p shadelab-cooker)",
            cooker.display()
        );
        return;
    }
    let dae = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/light_sweep.dae");
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let out = dir.path().join("bench");
    let o = Command::new(PLAYER)
        .arg("load")
        .arg(&dae)
        .arg(&pack)
        .args(["--size", "64x36", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for needle in [
        "scene light_sweep",
        "scene analytic",
        "consolidate",
        "pipeline creation",
        "peak RSS",
        "pack given directly",
    ] {
        assert!(stdout.contains(needle), "missing {needle:?} in:\n{stdout}");
    }
    // CSV: the header and one row per scene (one technique), as many fields as the header.
    let csv = std::fs::read_to_string(out.join("load.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "{csv}");
    let header: Vec<&str> = lines[0].split(',').collect();
    for col in [
        "scene",
        "cook_hash_ms",
        "cook_write_ms",
        "cook_total_ms",
        "map_ms",
        "upload_ms",
        "pipelines_ms",
        "load_total_ms",
        "peak_rss_bytes",
        "baseline_rss_bytes",
        "rss_above_baseline_per_pack_byte",
    ] {
        assert!(header.contains(&col), "{col} missing from {}", lines[0]);
    }
    assert!(lines[1].starts_with("light_sweep,") && lines[2].starts_with("analytic,"));
    // JSON: the cooked scene has every phase and a positive total; the pack has no cook.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("load.json")).unwrap()).unwrap();
    let scenes = v["scenes"].as_array().unwrap();
    assert_eq!(scenes.len(), 2);
    let cook = &scenes[0]["cook"];
    for phase in [
        "hash",
        "parse",
        "lower",
        "consolidate",
        "textures",
        "encode",
        "write",
    ] {
        let ms = cook[format!("{phase}_ms")].as_f64().unwrap();
        assert!(ms.is_finite() && ms >= 0.0, "{phase}: {cook}");
    }
    positive(cook, "total_ms");
    assert!(scenes[1]["cook"].is_null() && scenes[1]["note"].is_string());
    for s in scenes {
        let load = &s["loads"][0];
        positive(load, "total_ms");
        if cfg!(target_os = "linux") {
            positive(load, "peak_rss_bytes");
            positive(load, "baseline_rss_bytes");
        }
    }
}

/// Kills a child process when dropped (also when the test panics).
struct Killed(Child);

impl Drop for Killed {
    /// SIGTERM first, so that an X server removes its socket and lock file (SIGKILL leaves
    /// them behind, and later runs would find the display numbers taken), then SIGKILL.
    fn drop(&mut self) {
        if let Ok(pid) = i32::try_from(self.0.id()) {
            // SAFETY: kill(2) on the child's own pid, which it cannot reuse before wait.
            unsafe {
                libc::kill(pid, libc::SIGTERM);
            }
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(5) {
                if let Ok(Some(_)) = self.0.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn have(cmd: &str) -> bool {
    Command::new("sh")
        .arg("-c")
        .arg(format!("command -v {cmd} >/dev/null"))
        .status()
        .is_ok_and(|s| s.success())
}

fn xdotool(display: &str, args: &[&str]) -> Option<String> {
    let o = Command::new("xdotool")
        .args(args)
        .env("DISPLAY", display)
        .stderr(Stdio::null())
        .output()
        .ok()?;
    o.status
        .success()
        .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn wait_for<T>(limit: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Some(v) = f() {
            return Some(v);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    None
}

#[test]
fn window_opens_renders_switches_and_quits_on_escape() {
    if !have("Xvfb") || !have("xdotool") {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: Xvfb and xdotool are required (.ci/run installs xvfb and xdotool)"
        );
        eprintln!("skipped: Xvfb or xdotool not installed");
        return;
    }
    let display = free_display(90..115);
    let _xvfb = start_xvfb(&display, "640x480x24");
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    // A second scene, as a .dae the window cooks when it is "dropped" (`open PATH` on stdin,
    // the event the drop handler receives).
    let dae = dir.path().join("second.dae");
    std::fs::write(&dae, SECOND_DAE).unwrap();
    let log = dir.path().join("player.log");
    let log_file = std::fs::File::create(&log).unwrap();
    let player = Command::new(PLAYER)
        .arg(&pack)
        // The first view by name, in another case (issue 9).
        .args(["--camera", "CAMERA"])
        .arg("--cache")
        .arg(dir.path().join("cache"))
        // F9 writes into shots/ of the current folder.
        .current_dir(dir.path())
        .env("DISPLAY", &display)
        .env_remove("WAYLAND_DISPLAY")
        .stdin(Stdio::piped())
        .stdout(log_file.try_clone().unwrap())
        .stderr(log_file)
        .spawn()
        .unwrap();
    let mut player = Killed(player);
    let mut stdin = player.0.stdin.take().unwrap();
    let output = || std::fs::read_to_string(&log).unwrap_or_default();
    // The title shows frame times once frames have been rendered and presented.
    let window = wait_for(Duration::from_secs(90), || {
        let id = xdotool(&display, &["search", "--name", "analytic"])?;
        let id = id.lines().next()?.to_string();
        let title = xdotool(&display, &["getwindowname", &id])?;
        title.contains("ms/frame").then_some(id)
    })
    .unwrap_or_else(|| panic!("no rendered window; player output:\n{}", output()));
    let key = |k: &str| {
        let _ = xdotool(&display, &["windowfocus", &window]);
        let _ = xdotool(&display, &["key", k]);
        std::thread::sleep(Duration::from_millis(700));
    };
    let shots = dir.path().join("shots");
    let shot_files = || -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(&shots)
            .map(|d| {
                d.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|e| e == "png"))
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    };
    // F9 and wait for the file (renamed into place whole) rather than sleeping.
    let shoot = |n: usize| -> PathBuf {
        key("F9");
        wait_for(Duration::from_secs(60), || {
            let files = shot_files();
            (files.len() >= n).then_some(files)
        })
        .unwrap_or_else(|| panic!("F9 wrote no screenshot {n}:\n{}", output()));
        // The newest by the log's order: names sort by time, ties broken by technique.
        let line = output()
            .lines()
            .filter_map(|l| l.strip_prefix("saved "))
            .nth(n - 1)
            .map(str::to_owned)
            .unwrap_or_else(|| panic!("no 'saved' line {n}:\n{}", output()));
        dir.path().join(line)
    };
    let shot_forward = shoot(1);
    key("F5");
    let shot_deferred = shoot(2);
    // The HUD: F9 saves what is shown, so the shot with it differs where it is drawn.
    key("Tab");
    let shot_hud = shoot(3);
    key("Tab");
    key("F7");
    key("F4");
    key("space");
    key("h");
    key("o");
    // F1 turns the wireframe on, F1 again off (the later shots are of the lit picture).
    key("F1");
    key("F1");
    // Open the second scene, then a path that does not exist: the second scene stays.
    use std::io::Write as _;
    writeln!(stdin, "open {}", dae.display()).unwrap();
    let opened = wait_for(Duration::from_secs(120), || {
        output().contains("scene: second").then_some(())
    });
    assert!(
        opened.is_some(),
        "open did not show the dropped scene:\n{}",
        output()
    );
    writeln!(stdin, "open {}", dir.path().join("missing.dae").display()).unwrap();
    let refused = wait_for(Duration::from_secs(30), || {
        output().contains("cannot open").then_some(())
    });
    assert!(
        refused.is_some(),
        "a missing path was not refused:\n{}",
        output()
    );
    let shot_second = shoot(4);
    // The second scene's camera is not its framing view.
    key("F7");
    let shot_framing = shoot(5);
    key("Escape");
    let status = wait_for(Duration::from_secs(30), || {
        player.0.try_wait().ok().flatten()
    });
    let out = output();
    let status = status.unwrap_or_else(|| panic!("the player did not quit on Escape:\n{out}"));
    assert!(status.success(), "{status}\n{out}");
    assert!(out.contains("adapter:"), "{out}");
    assert!(out.contains("camera: 0 \"camera\""), "{out}");
    // One camera: the first F7 leaves it for the framing view.
    assert!(
        out.contains("camera: framing the scene"),
        "F7 did not move on to the framing view:\n{out}"
    );
    assert!(
        out.contains("shaders reloaded"),
        "F4 did not reload:\n{out}"
    );
    assert!(out.contains("animation paused"), "Space:\n{out}");
    assert!(out.contains("Window keys:"), "H:\n{out}");
    assert!(out.contains("orbiting the scene's centre"), "O:\n{out}");
    assert!(
        out.contains("debug view wireframe: triangle edges")
            && out.contains("debug view none: the lit picture"),
        "F1 said nothing:\n{out}"
    );
    assert!(
        out.contains("HUD shown") && out.contains("HUD hidden"),
        "Tab:\n{out}"
    );
    // The screenshots: named for scene and technique, not blank, and different where the
    // view differs.
    let name = |p: &Path| p.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name(&shot_forward).contains("-forward-"),
        "{shot_forward:?}"
    );
    assert!(
        name(&shot_deferred).contains("-deferred-shading-"),
        "{shot_deferred:?}"
    );
    assert!(name(&shot_second).starts_with("second-"), "{shot_second:?}");
    let pixels = |p: &Path| image::open(p).unwrap().to_rgba8();
    let colours = |p: &Path| {
        let mut c: Vec<[u8; 4]> = pixels(p).pixels().map(|px| px.0).collect();
        c.sort_unstable();
        c.dedup();
        c.len()
    };
    for shot in [
        &shot_forward,
        &shot_deferred,
        &shot_hud,
        &shot_framing,
        &shot_second,
    ] {
        assert!(colours(shot) > 10, "{} is nearly blank", shot.display());
    }
    let differing = |a: &Path, b: &Path| {
        let (a, b) = (pixels(a), pixels(b));
        assert_eq!(a.dimensions(), b.dimensions());
        a.pixels()
            .zip(b.pixels())
            .filter(|(x, y)| x.0.iter().zip(y.0).any(|(p, q)| p.abs_diff(q) > 8))
            .count() as f64
            / (a.width() * a.height()) as f64
    };
    // Two techniques, one picture (the contract's): under 1 % of pixels apart by more than 8
    // steps. Another view, or another scene: more than 5 %.
    let same = differing(&shot_forward, &shot_deferred);
    assert!(
        same < 0.01,
        "forward and deferred differ at {:.1} %",
        same * 100.0
    );
    let hud = differing(&shot_deferred, &shot_hud);
    assert!(
        hud > 0.03,
        "the HUD is not in the shot ({:.1} % differ)",
        hud * 100.0
    );
    let other = differing(&shot_deferred, &shot_second);
    assert!(
        other > 0.05,
        "the dropped scene looks like the first ({:.1} %)",
        other * 100.0
    );
    let moved = differing(&shot_second, &shot_framing);
    assert!(
        moved > 0.05,
        "the framing view looks like camera 0 ({:.1} %)",
        moved * 100.0
    );
}

/// A small scene for the window's open test: a grey floor under a point light, a camera.
const SECOND_DAE: &str = r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>Y_UP</up_axis></asset>
  <library_cameras><camera id="cam"><optics><technique_common><perspective>
    <yfov>60</yfov><aspect_ratio>1.777</aspect_ratio><znear>0.1</znear><zfar>100</zfar>
  </perspective></technique_common></optics></camera></library_cameras>
  <library_lights><light id="lamp"><technique_common><point>
    <color>1 0.6 0.3</color><constant_attenuation>1</constant_attenuation>
    <linear_attenuation>0</linear_attenuation><quadratic_attenuation>0.05</quadratic_attenuation>
  </point></technique_common></light></library_lights>
  <library_effects><effect id="grey"><profile_COMMON><technique sid="t"><lambert>
    <diffuse><color>0.8 0.8 0.8 1</color></diffuse>
  </lambert></technique></profile_COMMON></effect></library_effects>
  <library_materials><material id="m"><instance_effect url="#grey"/></material></library_materials>
  <library_geometries><geometry id="floor"><mesh>
    <source id="p"><float_array id="pa" count="12">-5 0 -5  5 0 -5  5 0 5  -5 0 5</float_array>
      <technique_common><accessor source="#pa" count="4" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <source id="n"><float_array id="na" count="3">0 1 0</float_array>
      <technique_common><accessor source="#na" count="1" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
    <triangles material="m" count="2">
      <input semantic="VERTEX" source="#v" offset="0"/><input semantic="NORMAL" source="#n" offset="1"/>
      <p>0 0 3 0 2 0  0 0 2 0 1 0</p>
    </triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="s">
    <node id="floor_node"><instance_geometry url="#floor">
      <bind_material><technique_common><instance_material symbol="m" target="#m"/></technique_common></bind_material>
    </instance_geometry></node>
    <node id="lamp_node"><translate>1 1.5 0</translate><instance_light url="#lamp"/></node>
    <node id="cam_node"><translate>0 4 8</translate><rotate>1 0 0 -25</rotate><instance_camera url="#cam"/></node>
  </visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"##;

/// The `cooker` beside the player, or `None` (with a message) outside CI when it is not built.
fn cooker_beside_player() -> Option<PathBuf> {
    let cooker =
        Path::new(PLAYER).with_file_name(format!("cooker{}", std::env::consts::EXE_SUFFIX));
    if cooker.is_file() {
        return Some(cooker);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{} is missing; CI builds the workspace",
        cooker.display()
    );
    eprintln!(
        "skipped: no {} (cargo build --release -p shadelab-cooker)",
        cooker.display()
    );
    None
}

#[test]
fn render_without_xdg_runtime_dir_prints_no_wsi_warning() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let out = dir.path().join("frame.png");
    let not_a_dir = dir.path().join("not-a-dir");
    std::fs::write(&not_a_dir, "").unwrap();
    for runtime_dir in [None, Some(not_a_dir.as_os_str())] {
        let mut cmd = Command::new(PLAYER);
        cmd.arg("render")
            .arg(&pack)
            .args(["--size", "32x18", "--out"])
            .arg(&out);
        match runtime_dir {
            None => cmd.env_remove("XDG_RUNTIME_DIR"),
            Some(d) => cmd.env("XDG_RUNTIME_DIR", d),
        };
        let o = cmd.output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{stderr}");
        assert!(
            !stderr.contains("XDG_RUNTIME_DIR"),
            "{runtime_dir:?}:\n{stderr}"
        );
        assert!(image::open(&out).is_ok());
    }
}

#[test]
fn render_into_a_closed_pipe_ends_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let out = dir.path().join("frame.png");
    let mut child = Command::new(PLAYER)
        .arg("render")
        .arg(&pack)
        .args(["--size", "32x18", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the read end before the player prints anything (`player render … | head -0`).
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_ne!(o.status.code(), Some(101), "{stderr}");
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt as _;
        // Killed by SIGPIPE (13) at the first write, like other Unix tools.
        assert_eq!(o.status.signal(), Some(13), "{:?}: {stderr}", o.status);
    }
}

#[test]
fn render_takes_a_dae_and_cooks_it_through_the_cache() {
    if cooker_beside_player().is_none() {
        return;
    }
    let dae = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/light_sweep.dae");
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let out = dir.path().join("sweep.png");
    let o = Command::new(PLAYER)
        .arg("render")
        .arg(&dae)
        .args(["--size", "64x36", "--cache"])
        .arg(&cache)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let img = image::open(&out).unwrap();
    assert_eq!((img.width(), img.height()), (64, 36));
    assert!(
        std::fs::read_dir(&cache)
            .unwrap()
            .flatten()
            .any(|e| e.file_name().to_string_lossy().starts_with("light_sweep-")),
        "no light_sweep pack in {}",
        cache.display()
    );
}

#[test]
fn render_of_a_folder_writes_one_image_per_scene() {
    if cooker_beside_player().is_none() {
        return;
    }
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let src = tempfile::tempdir().unwrap();
    for scene in ["light_sweep.dae", "showroom.dae"] {
        std::fs::copy(assets.join(scene), src.path().join(scene)).unwrap();
    }
    // showroom's textures, where its .dae references them.
    let textures = assets.join("textures");
    if textures.is_dir() {
        let to = src.path().join("textures");
        std::fs::create_dir(&to).unwrap();
        for e in std::fs::read_dir(&textures).unwrap().flatten() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("shot.png");
    let o = Command::new(PLAYER)
        .arg("render")
        .arg(src.path())
        .args(["--size", "32x18", "--cache"])
        .arg(dir.path().join("cache"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    for scene in ["light_sweep", "showroom"] {
        let img = image::open(dir.path().join(format!("shot-{scene}.png"))).unwrap();
        assert_eq!((img.width(), img.height()), (32, 18), "{scene}");
    }
    assert!(!out.exists());
}

#[test]
fn out_of_range_settings_are_errors_naming_the_option_and_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let out = dir.path().join("x.png");
    for bad in ["5", "nan", "0.01"] {
        let o = Command::new(PLAYER)
            .arg("render")
            .arg(&pack)
            .args(["--inferred-scale", bad, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{bad} was accepted");
        assert!(
            stderr.contains("--inferred-scale") && stderr.contains("0.1..=1"),
            "{bad}: {stderr}"
        );
        assert!(!out.exists(), "{bad}: an image was written");
    }
    let help = Command::new(PLAYER)
        .args(["render", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    for listed in ["octahedral16", "rgba8", "rgba16f", "rgba32f", "rg11b10f"] {
        assert!(help.contains(listed), "{listed} not in:\n{help}");
    }
    let o = Command::new(PLAYER)
        .arg("render")
        .arg(&pack)
        .args(["--light-buffers", "rgb8", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("--light-buffers") && stderr.contains("rg11b10f"),
        "{stderr}"
    );
}

/// `player render PACK --size 96x54 --out OUT ARGS...`: (success, stdout, stderr).
fn render_with(args: &[&str]) -> (bool, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let out = dir.path().join("frame.png");
    let o = Command::new(PLAYER)
        .arg("render")
        .arg(&pack)
        .args(["--size", "96x54", "--out"])
        .arg(&out)
        .args(args)
        .output()
        .unwrap();
    let ok = o.status.success();
    if ok {
        assert!(out.is_file(), "no image written");
    }
    (
        ok,
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

#[test]
fn backend_vulkan_renders_and_the_report_names_it() {
    let (ok, stdout, stderr) = render_with(&["--backend", "vulkan"]);
    assert!(ok, "{stdout}\n{stderr}");
    let adapter = stdout.lines().find(|l| l.starts_with("adapter:")).unwrap();
    assert!(adapter.contains("(Vulkan, "), "{adapter}");
}

/// The GL backend works headless here (EGL on llvmpipe, no display needed): it renders, and
/// the report names the GL adapter.
#[test]
fn backend_gl_renders_headless_and_the_report_names_it() {
    let (ok, stdout, stderr) = render_with(&["--backend", "gl"]);
    assert!(ok, "{stdout}\n{stderr}");
    let adapter = stdout.lines().find(|l| l.starts_with("adapter:")).unwrap();
    assert!(adapter.contains("(Gl, "), "{adapter}");
}

#[test]
fn adapter_picks_by_a_part_of_the_name_and_an_unknown_one_lists_the_adapters() {
    // Part of the name, in another case: the adapter lavapipe and llvmpipe GL share.
    let (ok, stdout, stderr) = render_with(&["--backend", "vulkan", "--adapter", "LLVMPIPE"]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("adapter: llvmpipe"), "{stdout}");
    let (ok, _, stderr) = render_with(&["--adapter", "no-such-gpu"]);
    assert!(!ok, "{stderr}");
    assert!(
        stderr.contains("--adapter \"no-such-gpu\" matches no adapter")
            && stderr.contains("adapters found: ")
            && stderr.contains("(Vulkan, Cpu)"),
        "{stderr}"
    );
    let o = Command::new(PLAYER)
        .args(["render", "x.pack", "--backend", "metal", "--out", "x.png"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("--backend") && stderr.contains("metal"),
        "{stderr}"
    );
}

/// `--backend` / `--adapter` reach `--measure-load`, `bench` and `load`'s child processes.
#[test]
fn measure_load_bench_and_load_take_the_gpu_options() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let o = Command::new(PLAYER)
        .arg(&pack)
        .args(["--measure-load", "--size", "64x36", "--backend", "vulkan"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && stdout.contains("(Vulkan, "),
        "{stdout}"
    );
    let bench_out = dir.path().join("bench");
    let o = Command::new(PLAYER)
        .arg("bench")
        .arg(&pack)
        .args([
            "--quick",
            "--lights",
            "1",
            "--renderers",
            "forward",
            "--frames",
            "1",
        ])
        .args(["--warmup", "0", "--adapter", "no-such-gpu", "--out"])
        .arg(&bench_out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("adapters found: "),
        "{stderr}"
    );
    let o = Command::new(PLAYER)
        .arg("load")
        .arg(&pack)
        .args(["--size", "64x36", "--adapter", "no-such-gpu", "--out"])
        .arg(dir.path().join("load"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("adapters found: "),
        "{stderr}"
    );
}

/// docs/SHADING.md's headlight, from the command line: a scene without point, spot or
/// directional light is lit and says so; `--no-headlight` leaves it dark and silent.
#[test]
fn render_announces_the_headlight_and_no_headlight_turns_it_off() {
    let dir = tempfile::tempdir().unwrap();
    let pack = dir.path().join("unlit.pack");
    std::fs::write(
        &pack,
        shadelab_format::to_bytes(&FlatScene::analytic_unlit().to_pack()).unwrap(),
    )
    .unwrap();
    let render = |extra: &[&str], out: &Path| {
        let o = Command::new(PLAYER)
            .arg("render")
            .arg(&pack)
            .args(["--size", "64x36", "--out"])
            .arg(out)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let img = image::open(out).unwrap().to_rgba8();
        let mean = img.as_raw().iter().map(|&v| v as f64).sum::<f64>() / img.as_raw().len() as f64;
        (text, mean)
    };
    let (lit_text, lit) = render(&[], &dir.path().join("lit.png"));
    assert!(
        lit_text.contains("lighting:") && lit_text.contains("headlight"),
        "{lit_text}"
    );
    let (dark_text, dark) = render(&["--no-headlight"], &dir.path().join("dark.png"));
    assert!(!dark_text.contains("headlight"), "{dark_text}");
    // Black ambient and no light: only the (alpha 255) background and black floor remain.
    assert!(lit > dark + 30.0, "lit mean {lit}, unlit mean {dark}");
    // A scene with lights of its own gets none.
    let own = analytic_pack(dir.path());
    let o = Command::new(PLAYER)
        .arg("render")
        .arg(&own)
        .args(["--size", "64x36", "--out"])
        .arg(dir.path().join("own.png"))
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(!String::from_utf8_lossy(&o.stdout).contains("headlight"));
}

/// `player render ARGS...` (no pack added): (success, stdout, stderr).
fn player(args: &[&std::ffi::OsStr]) -> (bool, String, String) {
    let o = Command::new(PLAYER).args(args).output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

/// Issue 9: `--camera` takes an index, a camera's name (any case) or `frame`, on `render`
/// and `--measure-load`; an unknown name lists the scene's cameras.
#[test]
fn camera_takes_an_index_a_name_or_frame() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let image = |camera: &str| {
        let out = dir.path().join(format!("cam-{camera}.png"));
        let (ok, stdout, stderr) = player(&[
            "render".as_ref(),
            pack.as_os_str(),
            "--size".as_ref(),
            "64x36".as_ref(),
            "--camera".as_ref(),
            camera.as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(ok, "--camera {camera}: {stderr}");
        (std::fs::read(&out).unwrap(), stdout)
    };
    let (by_index, stdout) = image("0");
    assert!(stdout.contains("camera: 0 \"camera\""), "{stdout}");
    let (by_name, _) = image("CAMERA");
    assert_eq!(by_index, by_name, "camera 0 is the one named \"camera\"");
    let (framing, stdout) = image("frame");
    assert!(stdout.contains("camera: framing the scene"), "{stdout}");
    assert_ne!(by_index, framing, "the framing view is another view");
    let (ok, _, stderr) = player(&[
        "render".as_ref(),
        pack.as_os_str(),
        "--camera".as_ref(),
        "top".as_ref(),
        "--out".as_ref(),
        dir.path().join("x.png").as_os_str(),
    ]);
    assert!(
        !ok && stderr.contains("no camera is named \"top\"")
            && stderr.contains("cameras: 0 \"camera\"")
            && stderr.contains("frame"),
        "{stderr}"
    );
    let (ok, stdout, stderr) = player(&[
        pack.as_os_str(),
        "--measure-load".as_ref(),
        "--size".as_ref(),
        "32x18".as_ref(),
        "--camera".as_ref(),
        "frame".as_ref(),
    ]);
    assert!(ok && stdout.contains("first frame"), "{stderr}");
}

/// Issue 9: `player render` takes several packs in one call, one image per scene.
#[test]
fn render_takes_several_packs() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let other = dir.path().join("other.pack");
    std::fs::copy(&pack, &other).unwrap();
    let out = dir.path().join("shots/shot.png");
    let (ok, stdout, stderr) = player(&[
        "render".as_ref(),
        pack.as_os_str(),
        other.as_os_str(),
        "--size".as_ref(),
        "32x18".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(ok, "{stderr}");
    for scene in ["analytic", "other"] {
        assert!(stdout.contains(&format!("scene {scene}")), "{stdout}");
        let img = image::open(dir.path().join(format!("shots/shot-{scene}.png"))).unwrap();
        assert_eq!((img.width(), img.height()), (32, 18));
    }
    assert!(!out.exists());
}

/// Issue 9: `player render --json` prints one JSON object: adapter, features, counters,
/// passes with GPU times, the settings the technique used (only those), image and scene.
#[test]
fn render_json_is_one_object_with_the_report() {
    for (technique, settings) in [
        ("forward", &[][..]),
        ("deferred-shading", &["gbuffer_normals"][..]),
        (
            "inferred-lighting",
            &["gbuffer_normals", "light_buffers", "inferred_scale"][..],
        ),
    ] {
        let (ok, stdout, stderr) = render_with(&["--json", "--renderer", technique]);
        assert!(ok, "{stderr}");
        let v: serde_json::Value = serde_json::from_str(&stdout)
            .unwrap_or_else(|e| panic!("{technique}: not one JSON object ({e}):\n{stdout}"));
        for key in ["name", "backend", "device_type", "driver"] {
            assert!(v["adapter"][key].is_string(), "adapter.{key}: {v}");
        }
        let features = v["features"].as_array().unwrap();
        assert!(
            features
                .iter()
                .any(|f| f["name"] == "TIMESTAMP_QUERY" && f["available"].is_boolean()),
            "{v}"
        );
        assert_eq!(v["counters"]["instances_total"], 1, "{v}");
        assert!(v["counters"]["triangles"].as_u64().unwrap() > 0);
        let passes = v["passes"].as_array().unwrap();
        assert!(!passes.is_empty(), "{v}");
        for p in passes {
            assert!(
                p["name"].is_string() && p["gpu_ms"].as_f64().is_some(),
                "{p}"
            );
        }
        assert_eq!(v["renderer"], technique);
        let mut keys: Vec<&str> = v["settings"]
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        keys.sort_unstable();
        let mut want = settings.to_vec();
        want.sort_unstable();
        assert_eq!(keys, want, "{technique}: {}", v["settings"]);
        if technique == "inferred-lighting" {
            assert_eq!(v["settings"]["inferred_scale"], 0.7);
        }
        assert!(v["image"].as_str().unwrap().ends_with("frame.png"), "{v}");
        assert_eq!(v["scene"], "analytic");
        assert_eq!(v["cache_key"].as_str().map(str::len), Some(64), "{v}");
        assert_eq!(
            (v["width"].as_u64(), v["height"].as_u64()),
            (Some(96), Some(54))
        );
    }
}

/// Issue 9: an `--out` that cannot be written is an error naming it before anything
/// renders (no adapter line), and says that images are PNG.
#[test]
fn unwritable_out_is_an_error_before_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let pack = analytic_pack(dir.path());
    let file = dir.path().join("a-file");
    std::fs::write(&file, "").unwrap();
    let mut cases = vec![
        (dir.path().to_path_buf(), "is a folder"),
        (dir.path().join("x.jpg"), "PNG only"),
        (file.join("sub/x.png"), "cannot create the folder"),
    ];
    // Not writable even by root.
    if cfg!(target_os = "linux") {
        cases.push(("/proc/shadelab-test.png".into(), "cannot write into /proc"));
    }
    for (out, needle) in cases {
        let (ok, stdout, stderr) = player(&[
            "render".as_ref(),
            pack.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(!ok, "{}: accepted", out.display());
        assert!(
            stderr.contains(needle) && stderr.contains(&*out.to_string_lossy()),
            "{}: {stderr}",
            out.display()
        );
        assert!(
            !stdout.contains("adapter:"),
            "{}: rendered first:\n{stdout}",
            out.display()
        );
    }
    let (_, _, stderr) = player(&[
        "render".as_ref(),
        pack.as_os_str(),
        "--out".as_ref(),
        dir.path().as_os_str(),
    ]);
    assert!(stderr.contains("PNG"), "{stderr}");
    // A missing folder is created.
    let (ok, stdout, stderr) = player(&[
        "render".as_ref(),
        pack.as_os_str(),
        "--size".as_ref(),
        "16x9".as_ref(),
        "--out".as_ref(),
        dir.path().join("new/deeper/x.png").as_os_str(),
    ]);
    assert!(ok && stdout.contains("(PNG)"), "{stderr}");
    assert!(dir.path().join("new/deeper/x.png").is_file());
}

/// Issue 9: settings are printed only for the techniques that use them; an option no chosen
/// technique uses is a warning; the feature list only with `--verbose`.
#[test]
fn reports_show_only_what_applies() {
    let (ok, stdout, stderr) = render_with(&["--light-buffers", "rgba32f"]);
    assert!(ok, "{stderr}");
    assert!(
        !stdout.contains("settings:"),
        "forward has no settings:\n{stdout}"
    );
    assert!(
        stderr.contains("warning: --light-buffers does not apply to forward"),
        "{stderr}"
    );
    assert!(!stdout.contains("feature TIMESTAMP_QUERY "), "{stdout}");
    let (ok, stdout, _) = render_with(&["--verbose"]);
    assert!(
        ok && stdout.contains("feature TIMESTAMP_QUERY "),
        "{stdout}"
    );
    let (ok, stdout, stderr) = render_with(&["--renderer", "deferred-shading"]);
    assert!(ok, "{stderr}");
    let line = stdout.lines().find(|l| l.starts_with("settings:")).unwrap();
    assert_eq!(line, "settings: normals octahedral16");
    let (ok, stdout, stderr) =
        render_with(&["--renderer", "deferred-lighting", "--inferred-scale", "0.5"]);
    assert!(ok, "{stderr}");
    let line = stdout.lines().find(|l| l.starts_with("settings:")).unwrap();
    assert_eq!(
        line,
        "settings: normals octahedral16, light buffers rgba16f"
    );
    assert!(
        stderr.contains("--inferred-scale does not apply to deferred-lighting"),
        "{stderr}"
    );
    let (ok, stdout, _) = render_with(&["--renderer", "inferred-lighting"]);
    assert!(ok && stdout.contains("inferred scale 0.7"), "{stdout}");
}

/// Issue 9: without a PATH, `player render` takes `assets/` of the current folder, else the
/// bundled scenes of the build, and says which; piped, its stderr has a line per step.
#[test]
fn render_without_a_path_takes_the_default_scenes_and_shows_progress() {
    if cooker_beside_player().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let run = |cwd: &Path| {
        let o = Command::new(PLAYER)
            .args(["render", "--size", "16x9", "--out", "shot.png"])
            .current_dir(cwd)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{stderr}");
        stderr
    };
    let stderr = run(dir.path());
    assert!(
        stderr
            .lines()
            .any(|l| l.starts_with("scenes: ") && l.ends_with("(the bundled scenes of the build)")),
        "{stderr}"
    );
    for line in [
        "render 1/2: light_sweep: open and upload",
        "render 1/2: light_sweep: frame 16x9, forward",
        "render 2/2: showroom: read back",
        "render 2/2: showroom: write PNG",
    ] {
        assert!(
            stderr.lines().any(|l| l == line),
            "no {line:?} in:\n{stderr}"
        );
    }
    for scene in ["light_sweep", "showroom"] {
        assert!(dir.path().join(format!("shot-{scene}.png")).is_file());
    }
    // assets/ of the current folder comes first.
    let here = tempfile::tempdir().unwrap();
    std::fs::create_dir(here.path().join("assets")).unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/light_sweep.dae"),
        here.path().join("assets/light_sweep.dae"),
    )
    .unwrap();
    let stderr = run(here.path());
    assert!(
        stderr
            .lines()
            .any(|l| l == "scenes: assets (assets/ of the current folder)"),
        "{stderr}"
    );
    assert!(
        here.path().join("shot.png").is_file(),
        "one scene: --out itself"
    );
}

/// Issue 9: `--measure-load` takes what the window takes: a `.dae` is cooked through the
/// cache first, then its pack is measured; a folder of several scenes gives a JSON array.
#[test]
fn measure_load_takes_a_dae_and_a_folder() {
    if cooker_beside_player().is_none() {
        return;
    }
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let measure = |path: &Path| {
        let o = Command::new(PLAYER)
            .arg(path)
            .args(["--measure-load", "--json", "--size", "64x36", "--cache"])
            .arg(&cache)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{}: {stderr}", path.display());
        serde_json::from_slice::<serde_json::Value>(&o.stdout)
            .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)))
    };
    let one = measure(&assets.join("light_sweep.dae"));
    assert!(one.is_object(), "{one}");
    let all = measure(&assets);
    let all = all.as_array().expect("a folder of scenes: an array");
    assert!(all.len() >= 2, "{all:?}");
}

/// A free X display number in `range` (no socket, no lock file); each window test searches a
/// range of its own, so that tests running at once do not pick the same number.
fn free_display(range: std::ops::Range<u32>) -> String {
    let n = range
        .clone()
        .find(|n| {
            !Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
                && !Path::new(&format!("/tmp/.X{n}-lock")).exists()
        })
        .unwrap_or_else(|| panic!("no free X display number in {range:?}"));
    format!(":{n}")
}

/// Starts Xvfb on `display` with one screen of `geometry` (`WxHxDEPTH`) and waits for its
/// socket.
fn start_xvfb(display: &str, geometry: &str) -> Killed {
    let xvfb = Killed(
        Command::new("Xvfb")
            .args([display, "-screen", "0", geometry, "-nolisten", "tcp"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let socket = PathBuf::from(format!("/tmp/.X11-unix/X{}", &display[1..]));
    assert!(
        wait_for(Duration::from_secs(20), || socket.exists().then_some(())).is_some(),
        "Xvfb did not start on {display}"
    );
    xvfb
}

/// Width and height of a PNG.
fn png_size(p: &Path) -> (u32, u32) {
    image::image_dimensions(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

// Issue 13: under a small window manager (openbox, which .ci/run installs), the window
// resizes, minimises and goes full screen for every technique; saving a shader reloads it
// (a broken one is refused and the last good one stays); F11 runs a tiny light sweep and
// writes the bench's files. Every wait is for a file or a line, not a fixed time.
#[test]
fn window_resizes_goes_full_screen_reloads_saved_shaders_and_sweeps_under_a_window_manager() {
    if !have("Xvfb") || !have("xdotool") || !have("openbox") {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: Xvfb, xdotool and openbox are required (.ci/run installs them)"
        );
        eprintln!("skipped: Xvfb, xdotool or openbox not installed");
        return;
    }
    let display = free_display(115..140);
    let _xvfb = start_xvfb(&display, "800x600x24");
    let dir = tempfile::tempdir().unwrap();
    let _wm = Killed(
        Command::new("openbox")
            .env("DISPLAY", &display)
            .env("HOME", dir.path())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    // No wait for openbox: it manages windows mapped before it started too.
    // A private copy of the shaders, to edit.
    let shaders = dir.path().join("shaders");
    std::fs::create_dir_all(&shaders).unwrap();
    let repo_shaders = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shaders");
    for e in std::fs::read_dir(&repo_shaders).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, shaders.join(p.file_name().unwrap())).unwrap();
    }
    let pack = analytic_pack(dir.path());
    let sweep_out = dir.path().join("sweep");
    let log = dir.path().join("player.log");
    let log_file = std::fs::File::create(&log).unwrap();
    let mut player = Killed(
        Command::new(PLAYER)
            .arg(&pack)
            .args(["--sweep-lights", "1,2", "--sweep-frames", "1"])
            .args(["--sweep-size", "64x36", "--sweep-out"])
            .arg(&sweep_out)
            .current_dir(dir.path())
            .env("DISPLAY", &display)
            .env("SHADELAB_SHADERS", &shaders)
            .env_remove("WAYLAND_DISPLAY")
            .stdin(Stdio::null())
            .stdout(log_file.try_clone().unwrap())
            .stderr(log_file)
            .spawn()
            .unwrap(),
    );
    let output = || std::fs::read_to_string(&log).unwrap_or_default();
    let window = wait_for(Duration::from_secs(90), || {
        let id = xdotool(&display, &["search", "--name", "analytic"])?;
        let id = id.lines().next()?.to_string();
        let title = xdotool(&display, &["getwindowname", &id])?;
        title.contains("ms/frame").then_some(id)
    })
    .unwrap_or_else(|| panic!("no rendered window; player output:\n{}", output()));
    let key = |k: &str| {
        let _ = xdotool(&display, &["windowactivate", "--sync", &window]);
        let _ = xdotool(&display, &["windowfocus", "--sync", &window]);
        let _ = xdotool(&display, &["key", k]);
        std::thread::sleep(Duration::from_millis(300));
    };
    let wait_line = |what: &str, limit: u64| {
        wait_for(Duration::from_secs(limit), || {
            output().contains(what).then_some(())
        })
        .unwrap_or_else(|| panic!("no {what:?} in the output:\n{}", output()));
    };
    // F9, then wait for the n-th saved shot.
    let shoot = |n: usize| -> PathBuf {
        key("F9");
        let line = wait_for(Duration::from_secs(60), || {
            output()
                .lines()
                .filter_map(|l| l.strip_prefix("saved "))
                .nth(n - 1)
                .map(str::to_owned)
        })
        .unwrap_or_else(|| panic!("F9 wrote no screenshot {n}:\n{}", output()));
        dir.path().join(line)
    };
    let colours = |p: &Path| {
        let mut c: Vec<[u8; 4]> = image::open(p)
            .unwrap()
            .to_rgba8()
            .pixels()
            .map(|px| px.0)
            .collect();
        c.sort_unstable();
        c.dedup();
        c.len()
    };
    let differing = |a: &Path, b: &Path| {
        let (a, b) = (
            image::open(a).unwrap().to_rgba8(),
            image::open(b).unwrap().to_rgba8(),
        );
        assert_eq!(a.dimensions(), b.dimensions());
        a.pixels()
            .zip(b.pixels())
            .filter(|(x, y)| x.0.iter().zip(y.0).any(|(p, q)| p.abs_diff(q) > 8))
            .count() as f64
            / (a.width() * a.height()) as f64
    };
    let mut shots = 0;
    // Resized by the window manager's client request: every technique draws at the new size,
    // and every debug view it has draws there too (each view's shot differs from the lit one).
    let _ = xdotool(&display, &["windowsize", "--sync", &window, "400", "240"]);
    // The framing view: the floor's edges, and so its box, are in the picture.
    key("F7");
    let mut lit_forward = None;
    for technique in 0..6 {
        shots += 1;
        let shot = wait_for(Duration::from_secs(30), || {
            // The resize reaches the window asynchronously: shoot until the size is right.
            let s = shoot(shots);
            if png_size(&s) == (400, 240) {
                Some(s)
            } else {
                shots += 1;
                None
            }
        });
        let shot = shot.unwrap_or_else(|| {
            panic!(
                "technique {technique}: no shot at 400x240 after the resize:\n{}",
                output()
            )
        });
        assert!(colours(&shot) > 10, "{} is nearly blank", shot.display());
        if technique == 0 {
            lit_forward = Some(shot.clone());
        }
        // The overlays (F1 wireframe, F2 boxes, F3 light volumes), the first vertex property
        // (F6: normals) and the first buffer view (F8), each on and off again; every
        // technique has the first four, and the buffer views where it has targets.
        for (on, off, what) in [
            ("F1", "F1", "wireframe"),
            ("F2", "F2", "bounding boxes"),
            ("F3", "F3", "light volumes"),
            ("F6", "F6 F6 F6", "vertex normals"),
            ("F8", "shift+F8", "first buffer view"),
        ] {
            key(on);
            shots += 1;
            let view = shoot(shots);
            assert_eq!(png_size(&view), (400, 240), "{what}");
            let d = differing(&shot, &view);
            assert!(
                d > 0.001,
                "technique {technique}: the {what} looks like the lit picture ({:.2} % differ)",
                d * 100.0
            );
            for k in off.split(' ') {
                key(k);
            }
        }
        key("F5");
    }
    // Back at forward after six F5: with every view off, the lit picture again.
    shots += 1;
    let again = shoot(shots);
    let lit_forward = lit_forward.unwrap();
    let d = differing(&lit_forward, &again);
    assert!(
        d < 0.01,
        "forward after the views is not the lit picture ({:.2} % differ)",
        d * 100.0
    );
    // Minimised and restored: it still renders.
    let _ = xdotool(&display, &["windowminimize", "--sync", &window]);
    let _ = xdotool(&display, &["windowactivate", "--sync", &window]);
    shots += 1;
    let restored = shoot(shots);
    assert_eq!(png_size(&restored), (400, 240));
    assert!(
        colours(&restored) > 10,
        "{} is nearly blank",
        restored.display()
    );
    // Full screen: the whole 800 x 600 screen, then back.
    key("alt+Return");
    wait_line("full screen", 30);
    let full = wait_for(Duration::from_secs(30), || {
        shots += 1;
        let s = shoot(shots);
        (png_size(&s) == (800, 600)).then_some(s)
    })
    .unwrap_or_else(|| panic!("no full-screen shot at 800x600:\n{}", output()));
    assert!(colours(&full) > 10, "{} is nearly blank", full.display());
    key("alt+Return");
    wait_line("windowed", 30);
    // A saved shader that does not compile is refused, and the last good one stays; saving
    // it fixed reloads it.
    let forward = shaders.join("forward.wgsl");
    let good = std::fs::read_to_string(&forward).unwrap();
    std::fs::write(&forward, format!("{good}\nthis is not WGSL;\n")).unwrap();
    wait_line("shaders not reloaded", 60);
    std::fs::write(&forward, &good).unwrap();
    wait_line("shaders reloaded", 60);
    // F11: the tiny sweep's files, one CSV row per technique and light count.
    key("F11");
    wait_line("light sweep done", 300);
    let csv = std::fs::read_to_string(sweep_out.join("bench.csv"))
        .unwrap_or_else(|e| panic!("no bench.csv ({e}):\n{}", output()));
    let rows = csv.lines().filter(|l| !l.starts_with('#')).count();
    assert_eq!(rows, 1 + 6 * 2, "header and 12 rows:\n{csv}");
    assert!(sweep_out.join("bench.json").is_file());
    assert!(
        output().contains("/12: analytic · "),
        "no progress lines:\n{}",
        output()
    );
    // The window draws the scene again afterwards.
    shots += 1;
    let after = shoot(shots);
    assert!(colours(&after) > 10, "{} is nearly blank", after.display());
    key("Escape");
    let status = wait_for(Duration::from_secs(30), || {
        player.0.try_wait().ok().flatten()
    })
    .unwrap_or_else(|| panic!("the player did not quit on Escape:\n{}", output()));
    assert!(status.success(), "{status}\n{}", output());
}
