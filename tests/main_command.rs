//! The README's main command (`cargo run --release`, the `shadelab` binary) without a display:
//! it cooks the scenes, renders every technique into the output folder, prints the timing
//! table, then runs the short light sweep and writes its table, CSV, JSON and charts beside the
//! images, saying where they are. Run on the bundled light_sweep scene only (the showroom's BC7
//! textures make lavapipe slow); timings are not asserted.

use std::process::Command;

use shadelab_runtime::Technique;

#[test]
fn headless_main_command_writes_shots_and_the_comparison() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("shots");
    let dae = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/light_sweep.dae");
    let o = Command::new(env!("CARGO_BIN_EXE_shadelab"))
        .arg(&dae)
        .args(["--headless", "--size", "64x36", "--out"])
        .arg(&out)
        .arg("--cache")
        .arg(dir.path().join("cache"))
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for t in Technique::ALL {
        let shot = out.join(format!("light_sweep-{t}.png"));
        let img = image::open(&shot).unwrap_or_else(|e| panic!("{}: {e}", shot.display()));
        assert_eq!((img.width(), img.height()), (64, 36));
        assert!(
            std::fs::metadata(out.join(format!("{t}_light_sweep.csv"))).is_ok(),
            "{t}: no sweep CSV"
        );
    }
    // The sweep: 1, 16 and 64 lights per technique, in the combined CSV and the JSON.
    let csv = std::fs::read_to_string(out.join("bench.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + Technique::ALL.len() * 3, "{csv}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bench.json")).unwrap()).unwrap();
    assert_eq!(
        json["settings"]["lights"],
        serde_json::json!([1, 16, 64]),
        "{}",
        json["settings"]
    );
    for chart in ["frame_time_light_sweep.png", "passes_light_sweep.png"] {
        assert!(
            std::fs::metadata(out.join(chart))
                .map(|m| m.len())
                .unwrap_or(0)
                > 1000,
            "{chart} missing or empty"
        );
    }
    for needle in ["timings.csv", "GPU ms per frame", "comparison written to"] {
        assert!(stdout.contains(needle), "missing {needle:?} in:\n{stdout}");
    }
}

/// Issue 9: run from another folder, `shadelab` finds the bundled scenes of the build (the
/// same resolver as the player's) and says which it took; with stderr not a terminal, it
/// shows a plain progress line per scene and technique.
#[test]
fn from_another_folder_it_finds_the_bundled_scenes_and_shows_progress() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_shadelab"))
        .args(["--headless", "--no-bench", "--size", "16x9"])
        .current_dir(dir.path())
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let scenes = stderr
        .lines()
        .find(|l| l.starts_with("scenes: "))
        .unwrap_or_else(|| panic!("no scenes line:\n{stderr}"));
    assert!(
        scenes.ends_with("(the bundled scenes of the build)"),
        "{scenes}"
    );
    let bundled = std::fs::canonicalize(concat!(env!("CARGO_MANIFEST_DIR"), "/assets")).unwrap();
    assert!(scenes.contains(&*bundled.to_string_lossy()), "{scenes}");
    let shots: Vec<&str> = stderr.lines().filter(|l| l.starts_with("shots ")).collect();
    let n = 2 * Technique::ALL.len();
    assert_eq!(shots.len(), n, "{stderr}");
    assert_eq!(shots[0], format!("shots 1/{n}: light_sweep forward"));
    for t in Technique::ALL {
        assert!(dir.path().join(format!("shots/showroom-{t}.png")).is_file());
    }
    // A second run: both packs are up to date, in the cooker's words.
    let o = Command::new(env!("CARGO_BIN_EXE_shadelab"))
        .args(["--headless", "--no-bench", "--size", "16x9"])
        .current_dir(dir.path())
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        stderr
            .lines()
            .filter(|l| l.starts_with("up to date "))
            .count(),
        2,
        "{stderr}"
    );
}
