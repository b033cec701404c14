//! `cooker build` and `cooker inspect` as a user runs them: the cache, the log, exit status.

mod common;

use common::{build, cooker, cube_dae, inspect, listing, packs, png, stderr, stdout, write, Look};
use std::path::Path;

fn textured(dir: &Path, name: &str, texture: &str) -> std::path::PathBuf {
    let look = Look {
        diffuse: Some(texture),
        normal_map: None,
    };
    write(&dir.join(name), &cube_dae(true, true, look))
}

#[test]
fn second_build_skips_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    let out = dir.path().join("out");
    png(&src.join("t.png"), 8, 8, [1, 2, 3, 255]);
    textured(&src, "a.dae", "t.png");
    write(&src.join("b.dae"), &cube_dae(false, false, Look::default()));
    let first = build(&[&src], &out, &[], true);
    assert!(
        stdout(&first).contains("2 scenes: 2 cooked, 0 up to date, 0 failed"),
        "{}",
        stdout(&first)
    );
    assert!(stdout(&first).contains("first cook"));
    assert_eq!(packs(&out).len(), 2);
    let before = listing(&out);
    let second = build(&[&src], &out, &["--why"], true);
    let log = stdout(&second);
    assert!(log.contains("0 cooked, 2 up to date"), "{log}");
    assert_eq!(log.matches("skipped ").count(), 2, "{log}");
    assert!(
        log.contains("up to date") && log.contains("why: key "),
        "{log}"
    );
    assert_eq!(
        listing(&out),
        before,
        "a no-op build must not touch the cache"
    );
}

#[test]
fn a_changed_texture_alone_recooks_its_scene() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    let out = dir.path().join("out");
    png(&src.join("maps/t.png"), 8, 8, [1, 2, 3, 255]);
    textured(&src, "a.dae", "maps/t.png");
    write(&src.join("b.dae"), &cube_dae(true, false, Look::default()));
    build(&[&src], &out, &[], true);
    let old = packs(&out);
    png(&src.join("maps/t.png"), 8, 8, [200, 2, 3, 255]);
    let o = build(&[&src], &out, &["--why"], true);
    let log = stdout(&o);
    assert!(log.contains("1 cooked, 1 up to date"), "{log}");
    let line = log.lines().find(|l| l.starts_with("cooked ")).unwrap();
    assert!(
        line.contains("a.dae") && line.contains("inputs changed: maps/t.png (was key "),
        "{line}"
    );
    assert!(log.contains("why: maps/t.png: "), "{log}");
    // The replaced pack of a.dae is gone, b.dae's is untouched; still two packs.
    let new = packs(&out);
    assert_eq!(new.len(), 2);
    let b_pack = old
        .iter()
        .find(|p| p.file_name().unwrap().to_string_lossy().starts_with("b-"))
        .unwrap();
    assert!(new.contains(b_pack));
    assert!(new
        .iter()
        .all(|p| !p.file_name().unwrap().to_string_lossy().starts_with("a-") || !old.contains(p)));
}

#[test]
fn force_recooks_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let scene = write(
        &dir.path().join("Scene.DAE"),
        &cube_dae(true, false, Look::default()),
    );
    build(&[&scene], &out, &["--jobs", "1"], true);
    let pack = packs(&out).pop().unwrap();
    let first = std::fs::read(&pack).unwrap();
    let o = build(&[&scene], &out, &["--force", "--jobs", "2"], true);
    assert!(
        stdout(&o).contains("1 cooked") && stdout(&o).contains("--force"),
        "{}",
        stdout(&o)
    );
    // One scene is "1 scene", not "1 scenes".
    assert!(stdout(&o).contains("\n1 scene: "), "{}", stdout(&o));
    assert_eq!(std::fs::read(&pack).unwrap(), first, "deterministic");
    assert!(pack
        .file_name()
        .unwrap()
        .to_string_lossy()
        .starts_with("Scene-"));
}

#[test]
fn no_temporary_files_are_left_behind() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    for i in 0..4u32 {
        write(
            &dir.path().join(format!("s{i}.dae")),
            &cube_dae(i.is_multiple_of(2), false, Look::default()),
        );
    }
    build(&[dir.path()], &out, &[], true);
    build(&[dir.path()], &out, &["--force"], true);
    let names: Vec<String> = listing(&out).into_iter().map(|(n, _, _)| n).collect();
    assert_eq!(names.len(), 8, "{names:?}"); // 4 packs and 4 manifests
    assert!(
        names
            .iter()
            .all(|n| n.ends_with(".pack") || n.ends_with(".manifest.json")),
        "{names:?}"
    );
}

#[test]
fn failures_are_reported_and_the_others_still_cook() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    write(
        &dir.path().join("good.dae"),
        &cube_dae(true, false, Look::default()),
    );
    write(
        &dir.path().join("broken.dae"),
        "<COLLADA>\n<library_geometries>\n</COLLADA>\n",
    );
    let dangling =
        cube_dae(true, false, Look::default()).replace("url=\"#cube\"", "url=\"#nothing\"");
    write(&dir.path().join("sub/dangling.dae"), &dangling);
    let o = build(&[dir.path()], &out, &[], false);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("broken.dae:"), "{err}");
    assert!(
        err.contains("dangling.dae:") && err.contains("#nothing"),
        "{err}"
    );
    assert!(
        stdout(&o).contains("1 cooked, 0 up to date, 2 failed"),
        "{}",
        stdout(&o)
    );
    let made = packs(&out);
    assert_eq!(made.len(), 1);
    assert!(made[0]
        .file_name()
        .unwrap()
        .to_string_lossy()
        .starts_with("good-"));
}

#[test]
fn bad_arguments_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let o = cooker(&["build", &dir.path().join("nope.dae").display().to_string()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("nope.dae"), "{}", stderr(&o));
    let o = cooker(&["build", "x.dae", "--texture-quality", "ultra"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("ultra"));
}

// Issue 9: `cooker build --out FILE` says it is not a directory, before cooking anything.
#[test]
fn out_that_is_a_file_is_refused_before_cooking() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write(
        &dir.path().join("s.dae"),
        &cube_dae(true, false, Look::default()),
    );
    let file = dir.path().join("packs.txt");
    std::fs::write(&file, b"not a folder").unwrap();
    let o = cooker(&[
        "build",
        &scene.display().to_string(),
        "--out",
        &file.display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains(&file.display().to_string()) && err.contains("not a directory"),
        "{err}"
    );
    assert!(!stdout(&o).contains("cooked"), "{}", stdout(&o));
    assert_eq!(std::fs::read(&file).unwrap(), b"not a folder");
}

#[test]
fn inspect_json_has_the_promised_keys() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    png(&dir.path().join("t.png"), 13, 7, [9, 9, 9, 255]);
    let scene = textured(dir.path(), "s.dae", "t.png");
    build(
        &[&scene],
        &out,
        &["--texture-quality", "fast", "--quiet"],
        true,
    );
    let v = inspect(&packs(&out)[0]);
    for key in [
        "format_version",
        "source_hash",
        "meshes",
        "triangles_total",
        "materials",
        "textures",
        "lights",
        "cameras",
        "nodes",
        "mesh_instances",
        "animation_channels",
        "world_aabb",
        "features",
        "warnings",
        "bytes",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["format_version"], shadelab_format::FORMAT_VERSION);
    assert_eq!(v["source_hash"].as_str().unwrap().len(), 64);
    let m = &v["meshes"][0];
    assert_eq!(m["name"], "cube");
    assert_eq!(
        (
            m["vertices"].as_u64(),
            m["triangles"].as_u64(),
            m["submeshes"].as_u64()
        ),
        (Some(24), Some(12), Some(1))
    );
    assert_eq!(m["aabb"]["min"], serde_json::json!([0.0, 0.0, 0.0]));
    assert_eq!(m["aabb"]["max"], serde_json::json!([1.0, 1.0, 1.0]));
    assert_eq!(v["triangles_total"], 12);
    assert_eq!(v["materials"], 1);
    let t = &v["textures"][0];
    // 13×7 is not block aligned: stored as RGBA8, with the full chain.
    assert_eq!(
        (
            t["width"].as_u64(),
            t["height"].as_u64(),
            t["mips"].as_u64()
        ),
        (Some(13), Some(7), Some(4))
    );
    assert_eq!(t["format"], "rgba8_srgb");
    assert_eq!(
        v["lights"],
        serde_json::json!({"point": 0, "spot": 0, "directional": 0, "ambient": 0})
    );
    assert_eq!(
        (
            v["cameras"].as_u64(),
            v["nodes"].as_u64(),
            v["mesh_instances"].as_u64()
        ),
        (Some(0), Some(1), Some(1))
    );
    assert_eq!(v["animation_channels"], 0);
    assert_eq!(v["world_aabb"]["min"], serde_json::json!([2.0, 0.0, 0.0]));
    assert_eq!(v["world_aabb"]["max"], serde_json::json!([3.0, 1.0, 1.0]));
    // The human summary works too.
    let o = cooker(&["inspect", &packs(&out)[0].display().to_string()]);
    assert!(o.status.success());
    assert!(
        stdout(&o).contains("cube: 24 vertices, 12 triangles"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn inspect_refuses_damaged_packs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let scene = write(
        &dir.path().join("s.dae"),
        &cube_dae(true, false, Look::default()),
    );
    build(&[&scene], &out, &[], true);
    let good = std::fs::read(&packs(&out)[0]).unwrap();
    let cases: [(&str, Vec<u8>, &str); 4] = [
        (
            "flipped.pack",
            {
                let mut b = good.clone();
                let n = b.len();
                b[n - 9] ^= 0x40;
                b
            },
            "damaged",
        ),
        ("short.pack", good[..good.len() - 3].to_vec(), "truncated"),
        (
            "foreign.pack",
            b"PK\x03\x04 this is a zip file, not a pack at all, honestly it is not one".to_vec(),
            "not a shadelab pack",
        ),
        ("tiny.pack", b"SHDL".to_vec(), "shorter than"),
    ];
    for (name, bytes, expect) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let o = cooker(&["inspect", &path.display().to_string(), "--json"]);
        assert_eq!(o.status.code(), Some(1), "{name}");
        let err = stderr(&o);
        assert!(err.contains(name) && err.contains(expect), "{name}: {err}");
        assert!(stdout(&o).is_empty());
    }
    let o = cooker(&[
        "inspect",
        &dir.path().join("absent.pack").display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    // A damaged pack in the cache is re-cooked, not trusted.
    std::fs::write(&packs(&out)[0], &good[..100]).unwrap();
    let o = build(&[&scene], &out, &[], true);
    assert!(stdout(&o).contains("damaged"), "{}", stdout(&o));
    assert_eq!(std::fs::read(&packs(&out)[0]).unwrap(), good);
}

// Issue 9/10: every refusal names the file and says what is wrong in words; bytecheck's failures
// never read "failed without error information"; the reserved header bytes are checked.
#[test]
fn inspect_describes_structural_damage_and_reserved_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let scene = write(
        &dir.path().join("s.dae"),
        &cube_dae(true, false, Look::default()),
    );
    build(&[&scene], &out, &[], true);
    let good = std::fs::read(&packs(&out)[0]).unwrap();
    let header = shadelab_format::HEADER_LEN;
    // A pack whose hash is right but whose structure is not: flip bytes of the archive's
    // object graph and write the matching hash, so that only bytecheck can refuse it.
    let with_hash = |mut b: Vec<u8>| {
        let hash = *blake3::hash(&b[header..]).as_bytes();
        b[24..56].copy_from_slice(&hash);
        b
    };
    let mut refused = 0;
    for at in (good.len() - 64..good.len()).step_by(4) {
        let mut b = good.clone();
        b[at] ^= 0xff;
        let path = dir.path().join("structure.pack");
        std::fs::write(&path, with_hash(b)).unwrap();
        let o = cooker(&["inspect", &path.display().to_string()]);
        let err = stderr(&o);
        assert!(!err.contains("without error information"), "{err}");
        if !o.status.success() {
            assert!(
                err.contains("structure.pack") && err.contains("damaged"),
                "{err}"
            );
            refused += 1;
        }
    }
    assert!(
        refused > 0,
        "flipping the archive's tail must break its structure"
    );
    let mut truncated = good[..good.len() / 2].to_vec();
    let len = (truncated.len() - header) as u64;
    truncated[16..24].copy_from_slice(&len.to_le_bytes());
    let reserved = {
        let mut b = good.clone();
        b[60] = 7;
        b
    };
    for (name, bytes, expect) in [
        ("cut.pack", with_hash(truncated), "damaged pack"),
        ("reserved.pack", reserved, "reserved bytes 56..64"),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let o = cooker(&["inspect", &path.display().to_string()]);
        assert_eq!(o.status.code(), Some(1), "{name}");
        let err = stderr(&o);
        assert!(err.contains(name) && err.contains(expect), "{name}: {err}");
        assert!(!err.contains("without error information"), "{err}");
    }
    // A pack in the cache with a changed reserved byte is damaged: re-cooked, not trusted.
    std::fs::write(&packs(&out)[0], {
        let mut b = good.clone();
        b[13] = 1;
        b
    })
    .unwrap();
    let o = build(&[&scene], &out, &[], true);
    assert!(stdout(&o).contains("damaged"), "{}", stdout(&o));
    assert_eq!(std::fs::read(&packs(&out)[0]).unwrap(), good);
}

#[test]
fn timings_table_lists_the_phases() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write(
        &dir.path().join("s.dae"),
        &cube_dae(true, false, Look::default()),
    );
    let o = build(
        &[&scene],
        &dir.path().join("out"),
        &["--timings", "--quiet"],
        true,
    );
    let log = stdout(&o);
    for phase in [
        "hash",
        "parse",
        "lower",
        "consolidate",
        "textures",
        "encode",
        "write",
    ] {
        assert!(
            log.lines().any(|l| l.starts_with(phase)),
            "{phase} missing:\n{log}"
        );
    }
    assert!(
        !log.contains("cooked  "),
        "--quiet hides the per-scene lines:\n{log}"
    );
}

#[test]
fn timings_json_lists_every_phase_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write(
        &dir.path().join("s.dae"),
        &cube_dae(true, false, Look::default()),
    );
    let json = dir.path().join("timings.json");
    let o = build(
        &[&scene],
        &dir.path().join("out"),
        &["--timings-json", &json.display().to_string(), "--quiet"],
        true,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let names: Vec<&str> = v["phases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["phase"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "hash",
            "parse",
            "lower",
            "consolidate",
            "textures",
            "encode",
            "write"
        ]
    );
    for p in v["phases"].as_array().unwrap() {
        let ms = p["ms"].as_f64().unwrap();
        assert!(ms.is_finite() && ms >= 0.0, "{p}");
        assert_eq!(p["count"].as_u64(), Some(1), "{p}");
    }
    let wall = v["wall_ms"].as_f64().unwrap();
    assert!(wall.is_finite() && wall > 0.0);
    assert!(v["phase_sum_ms"].as_f64().unwrap().is_finite());
}
