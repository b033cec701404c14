//! `cooker build` and `cooker inspect` as a user runs them: the cache, the log, exit status.

mod common;

use common::{
    backdate, build, cooker, cube_dae, inspect, listing, packs, png, stderr, stdout, temporaries,
    write, Look,
};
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
    // Inputs older than the cache's 2 s of doubt: their recorded stats are trusted, so a no-op
    // has nothing to record, whatever the time between the builds.
    for f in ["t.png", "a.dae", "b.dae"] {
        backdate(&src.join(f), 3600);
    }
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
    // One word for an up-to-date pack (issue 9): "up to date", never "skipped".
    assert_eq!(
        log.lines().filter(|l| l.starts_with("up to date ")).count(),
        2,
        "{log}"
    );
    assert!(!log.contains("skipped"), "{log}");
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

// Issue 9: a scene without textures does not re-cook when a texture option changes; a scene
// with textures does.
#[test]
fn texture_options_recook_only_textured_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    let out = dir.path().join("out");
    png(&src.join("t.png"), 8, 8, [1, 2, 3, 255]);
    textured(&src, "a.dae", "t.png");
    write(&src.join("b.dae"), &cube_dae(true, false, Look::default()));
    build(&[&src], &out, &["--texture-quality", "fast"], true);
    for extra in [
        &["--texture-quality", "best"][..],
        &["--texture-format", "rgba8"][..],
    ] {
        let o = build(&[&src], &out, extra, true);
        let log = stdout(&o);
        assert!(log.contains("1 cooked, 1 up to date"), "{extra:?}: {log}");
        let up = log.lines().find(|l| l.contains("b.dae")).unwrap();
        assert!(up.starts_with("up to date "), "{extra:?}: {up}");
        let cooked = log.lines().find(|l| l.contains("a.dae")).unwrap();
        assert!(
            cooked.starts_with("cooked ") && cooked.contains("cook settings"),
            "{extra:?}: {cooked}"
        );
    }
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

#[path = "../examples/gen_grid.rs"]
#[allow(dead_code, reason = "only `write_grid` is used here")]
mod gen_grid;

#[test]
fn a_large_grid_cooks_the_same_bytes_on_one_and_two_threads() {
    // 200 × 200 quads, about 4 MB: the input is memory-mapped and its number lists are parsed
    // in parallel chunks, its polylist is de-indexed and welded in parallel (160 000 corners),
    // and meshopt runs on chunks. One thread (RAYON_NUM_THREADS=1, the default pool), two
    // (--jobs 2), and the library's cook of the bytes read into memory must give one pack.
    let dir = tempfile::tempdir().unwrap();
    let dae = dir.path().join("grid.dae");
    let size = gen_grid::write_grid(&dae, 200).unwrap();
    assert!(size > 3_000_000, "{size}");
    let cook = |out: &str, threads: Option<&str>, extra: &[&str]| {
        let out = dir.path().join(out);
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_cooker"));
        c.arg("build").arg(&dae).arg("--out").arg(&out).args(extra);
        if let Some(t) = threads {
            c.env("RAYON_NUM_THREADS", t);
        }
        let o = c.output().unwrap();
        assert!(
            o.status.success() && stdout(&o).contains("1 cooked"),
            "{}",
            stdout(&o)
        );
        std::fs::read(packs(&out).pop().unwrap()).unwrap()
    };
    let one = cook("one", Some("1"), &[]);
    let two = cook("two", None, &["--jobs", "2"]);
    assert!(one == two, "the pack depends on the thread count");
    let bytes = std::fs::read(&dae).unwrap();
    let settings = shadelab_cooker::settings::Settings::default();
    let key = shadelab_cooker::cache::key(&dae, &bytes, &settings);
    let (lib, _) = shadelab_cooker::build::cook_bytes(
        &dae,
        bytes,
        key.hash,
        &settings,
        &shadelab_cooker::timings::Timings::new(),
    )
    .unwrap();
    assert!(
        lib == one,
        "the mapped cook differs from the cook of bytes read"
    );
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
        "cache_key",
        "material_list",
        "light_list",
        "camera_list",
        "warning_kinds",
        "nothing_to_draw",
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
    assert_eq!(v["cache_key"].as_str().unwrap().len(), 64);
    assert_eq!(
        v["material_list"],
        serde_json::json!([{"name": "mat", "model": "phong"}])
    );
    assert_eq!(v["nothing_to_draw"], false);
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

/// A document whose geometries are `geometries` (each a `<geometry>` element's inside, with id
/// `g0`, `g1`…), each instantiated once in the visual scene, and `lights` (inside
/// `<library_lights>`), written by hand for the warnings they give.
fn document(geometries: &[&str], lights: &str) -> String {
    let positions = "<source id=\"gI-p\"><float_array id=\"gI-pa\" count=\"9\">0 0 0 1 0 0 0 1 0</float_array>\
        <technique_common><accessor source=\"#gI-pa\" count=\"3\" stride=\"3\">\
        <param name=\"X\" type=\"float\"/><param name=\"Y\" type=\"float\"/><param name=\"Z\" type=\"float\"/>\
        </accessor></technique_common></source><vertices id=\"gI-v\"><input semantic=\"POSITION\" source=\"#gI-p\"/></vertices>";
    let mut lib = String::new();
    let mut nodes = String::new();
    for (i, g) in geometries.iter().enumerate() {
        let g = g
            .replace("POSITIONS", positions)
            .replace("#v\"", "#gI-v\"")
            .replace("gI-", &format!("g{i}-"));
        lib += &format!("<geometry id=\"g{i}\">{g}</geometry>\n");
        nodes += &format!("<node id=\"n{i}\"><instance_geometry url=\"#g{i}\"/></node>\n");
    }
    if !lights.is_empty() {
        let id = lights.split('"').nth(1).unwrap_or("l");
        nodes += &format!("<node id=\"lamp\"><instance_light url=\"#{id}\"/></node>\n");
    }
    format!(
        "<?xml version=\"1.0\"?>\n<COLLADA xmlns=\"http://www.collada.org/2005/11/COLLADASchema\" version=\"1.4.1\">\n\
         <asset><unit meter=\"1\"/><up_axis>Y_UP</up_axis></asset>\n\
         <library_lights>{lights}</library_lights>\n\
         <library_geometries>\n{lib}</library_geometries>\n\
         <library_visual_scenes><visual_scene id=\"s\">\n{nodes}</visual_scene></library_visual_scenes>\n\
         <scene><instance_visual_scene url=\"#s\"/></scene>\n</COLLADA>\n"
    )
}

const LINES: &str = "<mesh>POSITIONS<lines count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1</p></lines></mesh>";
const BREP: &str = "<brep/>";
/// One good triangle and one with a repeated corner.
const TRIANGLES: &str = "<mesh>POSITIONS<triangles count=\"2\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2 0 0 1</p></triangles></mesh>";
const BAD_LIGHT: &str = "<light id=\"l\"><technique_common><point><color>1 1 1</color>\
    <constant_attenuation>1</constant_attenuation><linear_attenuation>-1</linear_attenuation>\
    </point></technique_common></light>";

// Issue 9: a cook that produces nothing drawable says so in the scene's line and the summary,
// and the summary counts the warnings by kind.
#[test]
fn nothing_to_draw_is_said_and_warnings_are_summarised_by_kind() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let empty = write(&dir.path().join("empty.dae"), &document(&[LINES, BREP], ""));
    let o = build(&[&empty], &out, &[], true);
    let log = stdout(&o);
    let line = log.lines().find(|l| l.contains("empty.dae")).unwrap();
    assert!(
        line.starts_with("cooked ")
            && line.ends_with("; nothing to draw: 1 skipped <brep>, 1 skipped <lines>"),
        "{log}"
    );
    let summary = log.lines().last().unwrap();
    assert!(
        summary.starts_with("1 scene: 1 cooked")
            && summary.contains("; nothing to draw: 1 skipped <brep>, 1 skipped <lines>"),
        "{summary}"
    );
    // --quiet keeps the summary, which says it too; --verbose lists the warnings themselves.
    let o = build(&[&empty], &out, &["--force", "--quiet"], true);
    assert_eq!(stdout(&o).lines().count(), 1, "{}", stdout(&o));
    assert!(stdout(&o).contains("nothing to draw: "), "{}", stdout(&o));
    let o = build(&[&empty], &out, &["--force", "--verbose"], true);
    assert!(
        stdout(&o).contains("    warning: empty.dae:") && stdout(&o).contains("<lines> skipped"),
        "{}",
        stdout(&o)
    );

    // A scene that draws, with warnings of several kinds, beside another with nothing to draw.
    let src = dir.path().join("src");
    write(
        &src.join("a.dae"),
        &document(&[TRIANGLES, LINES, LINES], BAD_LIGHT),
    );
    write(&src.join("b.dae"), &document(&[], ""));
    let o = build(&[&src], &out, &[], true);
    let log = stdout(&o);
    let a = log.lines().find(|l| l.contains("a.dae")).unwrap();
    assert!(!a.contains("nothing to draw"), "{a}");
    let b = log.lines().find(|l| l.contains("b.dae")).unwrap();
    assert!(
        b.ends_with("; nothing to draw: no geometry is instantiated"),
        "{b}"
    );
    let summary = log.lines().last().unwrap();
    assert!(
        summary.contains(
            "; 6 warnings: 2 skipped <lines>, 2 skipped instances, \
             1 geometry with degenerate triangles, 1 invalid attenuation"
        ),
        "{summary}"
    );
    assert!(
        summary.contains("; nothing to draw in 1 scene: ")
            && summary.contains("b.dae (no geometry is instantiated)"),
        "{summary}"
    );
}

// Issues 9 and 10: degenerate triangles dropped by consolidation are counted and reported, in
// the cook's warnings and in `cooker inspect` (text and JSON).
#[test]
fn dropped_degenerate_triangles_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let scene = write(&dir.path().join("t.dae"), &document(&[TRIANGLES], ""));
    let o = build(&[&scene], &out, &["--verbose"], true);
    let log = stdout(&o);
    assert!(
        log.contains(
            "library_geometries/geometry[@id=g0]/mesh/triangles: \
             1 degenerate triangle dropped (a repeated position or zero area)"
        ),
        "{log}"
    );
    assert!(
        log.contains("; 1 warning: 1 geometry with degenerate triangles"),
        "{log}"
    );
    let pack = packs(&out).pop().unwrap();
    let v = inspect(&pack);
    assert_eq!(v["triangles_total"], 1);
    assert_eq!(
        v["warning_kinds"]["geometries with degenerate triangles"],
        1
    );
    let o = cooker(&["inspect", &pack.display().to_string()]);
    let text = stdout(&o);
    assert!(
        text.contains("1 degenerate triangle dropped") && text.contains("1 triangle"),
        "{text}"
    );
}

// Issue 9: `cooker inspect` names cameras, lights and materials, and takes several packs: one
// section each; a damaged one is an error naming its file, the others still print, exit 1.
#[test]
fn inspect_names_things_and_takes_several_packs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let light = "<light id=\"sun\"><technique_common><directional><color>1 1 1</color>\
                 </directional></technique_common></light>";
    let scene = write(&dir.path().join("lit.dae"), &document(&[TRIANGLES], light));
    write(
        &dir.path().join("cube.dae"),
        &cube_dae(true, false, Look::default()),
    );
    build(&[dir.path()], &out, &[], true);
    let mut all = packs(&out);
    all.sort();
    assert_eq!(all.len(), 2);
    let bad = dir.path().join("bad.pack");
    std::fs::write(&bad, b"SHDLPACK but not much else").unwrap();
    let names: Vec<String> = [&all[0], &bad, &all[1]]
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let args: Vec<&str> = std::iter::once("inspect")
        .chain(names.iter().map(String::as_str))
        .collect();
    let o = cooker(&args);
    assert_eq!(o.status.code(), Some(1));
    let text = stdout(&o);
    assert_eq!(
        text.matches("\npack ").count() + usize::from(text.starts_with("pack ")),
        2,
        "{text}"
    );
    assert!(
        text.contains(&names[0]) && text.contains(&names[2]),
        "{text}"
    );
    assert!(text.contains("mat: phong"), "materials by name: {text}");
    assert!(text.contains("sun: directional"), "lights by name: {text}");
    assert!(text.contains("default: lambert"), "{text}");
    assert!(stderr(&o).contains("bad.pack"), "{}", stderr(&o));
    // JSON: an array, in order, of the packs that opened, each with its file.
    let mut json_args = args.clone();
    json_args.push("--json");
    let o = cooker(&json_args);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let files: Vec<&str> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["file"].as_str().unwrap())
        .collect();
    assert_eq!(files, [names[0].as_str(), names[2].as_str()]);
    let _ = scene;
}

// Issue 9: long work shows progress on a terminal (indicatif, on stderr), and plain lines, one
// per finished scene, when the output is not one.
#[test]
fn progress_on_a_terminal_plain_lines_otherwise() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["a.dae", "b.dae"] {
        write(
            &dir.path().join("src").join(name),
            &cube_dae(true, false, Look::default()),
        );
    }
    let src = dir.path().join("src");
    let out = dir.path().join("out");
    let o = build(&[&src], &out, &[], true);
    assert!(
        !stderr(&o).contains("scenes"),
        "no bar off a terminal: {}",
        stderr(&o)
    );
    let log = stdout(&o);
    let lines: Vec<&str> = log.lines().collect();
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert!(
        lines[..2].iter().all(|l| l.starts_with("cooked ")),
        "{lines:?}"
    );
    // A terminal, through util-linux `script` where the machine has it.
    let command = format!(
        "{} build {} --out {} --force",
        env!("CARGO_BIN_EXE_cooker"),
        src.display(),
        out.display()
    );
    let Ok(o) = std::process::Command::new("script")
        .args(["-qec", &command, "/dev/null"])
        .output()
    else {
        eprintln!("`script` is not available: the terminal half is not run");
        return;
    };
    let tty = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{tty}");
    assert!(
        tty.contains("/2 scenes"),
        "a progress bar on a terminal: {tty}"
    );
    assert!(tty.contains("2 scenes: 2 cooked"), "{tty}");
}

/// One triangle with a material whose diffuse is `diffuse`, on a node with the transform
/// elements `transform`, and one light (`light`, a `<light id="l">` element) above it.
fn hostile(transform: &str, diffuse: &str, light: &str) -> String {
    let positions = "<source id=\"g-p\"><float_array id=\"g-pa\" count=\"9\">0 0 0 1 0 0 0 1 0</float_array>\
        <technique_common><accessor source=\"#g-pa\" count=\"3\" stride=\"3\">\
        <param name=\"X\" type=\"float\"/><param name=\"Y\" type=\"float\"/><param name=\"Z\" type=\"float\"/>\
        </accessor></technique_common></source><vertices id=\"g-v\"><input semantic=\"POSITION\" source=\"#g-p\"/></vertices>";
    format!(
        "<?xml version=\"1.0\"?>\n<COLLADA xmlns=\"http://www.collada.org/2005/11/COLLADASchema\" version=\"1.4.1\">\n\
         <asset><unit meter=\"1\"/><up_axis>Y_UP</up_axis></asset>\n\
         <library_effects><effect id=\"fx\"><profile_COMMON><technique sid=\"t\"><phong>\
         <diffuse><color>{diffuse}</color></diffuse></phong></technique></profile_COMMON></effect></library_effects>\n\
         <library_materials><material id=\"m\"><instance_effect url=\"#fx\"/></material></library_materials>\n\
         <library_lights>{light}</library_lights>\n\
         <library_geometries><geometry id=\"g\"><mesh>{positions}<triangles count=\"1\" material=\"m\">\
         <input semantic=\"VERTEX\" source=\"#g-v\" offset=\"0\"/><p>0 1 2</p></triangles></mesh></geometry></library_geometries>\n\
         <library_visual_scenes><visual_scene id=\"s\">\n\
         <node id=\"tri\">{transform}<instance_geometry url=\"#g\"><bind_material><technique_common>\
         <instance_material symbol=\"m\" target=\"#m\"/></technique_common></bind_material></instance_geometry></node>\n\
         <node id=\"lamp\"><translate>0 1 0</translate><instance_light url=\"#l\"/></node>\n\
         </visual_scene></library_visual_scenes>\n\
         <scene><instance_visual_scene url=\"#s\"/></scene>\n</COLLADA>\n"
    )
}

const POINT: &str = "<light id=\"l\"><technique_common><point><color>1 1 1</color></point></technique_common></light>";

// Issue 10: the cooker never writes a pack that the player refuses. A hostile value is either
// repaired with a counted warning (a NaN colour, a cone wider than a full turn), or an error that
// names the file and the element (a node scaled by 1e30), with no pack written.
#[test]
fn the_cooker_writes_no_pack_the_player_refuses() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let grey = "0.8 0.8 0.8 1";
    let cases: [(&str, String, &str); 4] = [
        (
            "nan_light.dae",
            hostile(
                "",
                grey,
                "<light id=\"l\"><technique_common><point><color>NaN 1 inf</color></point></technique_common></light>",
            ),
            "1 non-finite value",
        ),
        ("nan_material.dae", hostile("", "NaN 0.5 0.5 1", POINT), "1 non-finite value"),
        (
            "wide_cone.dae",
            hostile(
                "",
                grey,
                "<light id=\"l\"><technique_common><spot><color>1 1 1</color>\
                 <falloff_angle>400</falloff_angle></spot></technique_common></light>",
            ),
            "1 invalid spot cone",
        ),
        ("clamped.dae", hostile("", "2e5 0.5 -1 1", POINT), "1 clamped value"),
    ];
    for (name, doc, kind) in &cases {
        let scene = write(&dir.path().join(name), doc);
        let o = build(&[&scene], &out, &["--verbose"], true);
        let log = stdout(&o);
        assert!(
            log.contains(&format!("; 1 warning: {kind}")),
            "{name}: {log}"
        );
        let pack = packs(&out)
            .into_iter()
            .find(|p| {
                p.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with(&name[..name.len() - 4])
            })
            .unwrap();
        // What the player checks on open: the content hash, then structure and ranges.
        let bytes = std::fs::read(&pack).unwrap();
        shadelab_format::verify_hash(&bytes).unwrap();
        shadelab_format::check_pack_bytes(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let o = build(
        &[&dir.path().join("wide_cone.dae")],
        &out,
        &["--verbose", "--force"],
        true,
    );
    assert!(
        stdout(&o).contains("falloff_angle 400 is more than 360°: using 360"),
        "{}",
        stdout(&o)
    );

    // Out of the player's range and not repairable: an error naming the file and the node.
    for (name, transform, what) in [
        (
            "huge_scale.dae",
            "<scale>1e30 1e30 1e30</scale>",
            "node 0 \"tri\": op 0 (scale)[0] is 1e30",
        ),
        (
            "far.dae",
            "<translate>0 2e8 0</translate>",
            "node 0 \"tri\": op 0 (translate)[1] is 2e8",
        ),
    ] {
        let scene = write(&dir.path().join(name), &hostile(transform, grey, POINT));
        let before = packs(&out).len();
        let o = build(&[&scene], &out, &[], false);
        let err = stderr(&o);
        assert!(
            err.contains(&format!("{}: {what}", scene.display()))
                && err.contains("the player would refuse this pack, so none was written"),
            "{name}: {err}"
        );
        assert_eq!(packs(&out).len(), before, "{name}: no pack written");
        assert!(
            stdout(&o).contains("0 cooked, 0 up to date, 1 failed"),
            "{}",
            stdout(&o)
        );
    }
}

/// Flips one byte of a file's body in place (same size, same inode), then sets its
/// modification time to `mtime` when given (as a careful vandal would).
fn edit_in_place(path: &Path, mtime: Option<std::time::SystemTime>) {
    use std::io::{Read, Seek, SeekFrom, Write};
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .unwrap();
    let len = f.metadata().unwrap().len();
    let at = len - 16;
    let mut b = [0u8; 1];
    f.seek(SeekFrom::Start(at)).unwrap();
    f.read_exact(&mut b).unwrap();
    f.seek(SeekFrom::Start(at)).unwrap();
    f.write_all(&[b[0] ^ 0x5a]).unwrap();
    if let Some(t) = mtime {
        f.set_modified(t).unwrap();
    }
    drop(f);
    assert_eq!(std::fs::metadata(path).unwrap().len(), len);
}

fn mtime(path: &Path) -> std::time::SystemTime {
    std::fs::metadata(path).unwrap().modified().unwrap()
}

fn pack_is_intact(pack: &Path) {
    let bytes = std::fs::read(pack).unwrap();
    shadelab_format::verify_hash(&bytes).unwrap();
    shadelab_format::check_pack_bytes(&bytes).unwrap();
}

// Issue 10: a pack whose body was edited in place (size kept) is cooked again by the next build,
// whose line says why; with its mtime put back, a plain build trusts the recorded stat and
// `--verify` catches it.
#[test]
fn a_pack_edited_in_place_is_recooked_and_the_line_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let scene = write(
        &dir.path().join("s.dae"),
        &cube_dae(true, false, Look::default()),
    );
    backdate(&scene, 3600);
    build(&[&scene], &out, &[], true);
    let pack = packs(&out).pop().unwrap();
    let original = std::fs::read(&pack).unwrap();
    let name = pack.file_name().unwrap().to_string_lossy().into_owned();

    // Edited in place: the mtime moves, so the stat says so.
    edit_in_place(&pack, None);
    let o = build(&[&scene], &out, &[], true);
    let line = stdout(&o).lines().next().unwrap().to_string();
    assert!(
        line.starts_with("cooked ")
            && line.contains(&format!("pack {name} changed since it was written (mtime"))
            && line.contains("fails its check: pack archive hash does not match its header"),
        "{line}"
    );
    assert_eq!(std::fs::read(&pack).unwrap(), original, "healed");

    // Edited in place with the mtime put back: size, mtime and inode are as recorded, so a plain
    // build trusts them (the cost of not reading the pack); --verify reads it and re-cooks it.
    let written = mtime(&pack);
    edit_in_place(&pack, Some(written));
    assert_eq!(mtime(&pack), written);
    let o = build(&[&scene], &out, &[], true);
    assert!(stdout(&o).starts_with("up to date "), "{}", stdout(&o));
    let o = build(&[&scene], &out, &["--verify", "--why"], true);
    let log = stdout(&o);
    let line = log.lines().next().unwrap();
    assert!(
        line.starts_with("cooked ")
            && line.contains(&format!(
                "pack {name} was checked by --verify (its size, mtime and inode are as written), \
                 and fails its check: pack archive hash does not match its header"
            )),
        "{log}"
    );
    assert!(
        log.contains("why: s.dae: rehashed (--verify): content unchanged"),
        "{log}"
    );
    pack_is_intact(&pack);
    assert_eq!(std::fs::read(&pack).unwrap(), original);
    // An intact pack passes --verify, and the plain build after it trusts the stats again.
    let o = build(&[&scene], &out, &["--verify", "--why"], true);
    assert!(
        stdout(&o).starts_with("up to date ")
            && stdout(&o).contains("checked by --verify (its size, mtime and inode are as written): verified, it is intact"),
        "{}",
        stdout(&o)
    );
    let o = build(&[&scene], &out, &["--why"], true);
    assert!(
        stdout(&o).starts_with("up to date ") && !stdout(&o).contains("rehashed"),
        "{}",
        stdout(&o)
    );
    // A pack no record describes (the manifest lost) is verified once, then trusted.
    std::fs::remove_file(out.join("s.manifest.json")).unwrap();
    edit_in_place(&pack, Some(written));
    let o = build(&[&scene], &out, &[], true);
    assert!(
        stdout(&o).contains("has no record of its writing, and fails its check"),
        "{}",
        stdout(&o)
    );
    pack_is_intact(&pack);
}

// Issue 10: an input whose stat changed but not its content is rehashed, not cooked again, and
// its new stat recorded; one whose content changed behind a restored stat is trusted by a plain
// build and caught by --verify.
#[test]
fn an_input_with_a_new_stat_and_the_same_content_is_rehashed_not_recooked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let texture = dir.path().join("t.png");
    png(&texture, 8, 8, [1, 2, 3, 255]);
    let scene = textured(dir.path(), "a.dae", "t.png");
    backdate(&texture, 7200);
    backdate(&scene, 7200);
    build(&[&scene], &out, &[], true);
    let o = build(&[&scene], &out, &["--why"], true);
    assert!(
        stdout(&o).starts_with("up to date ") && !stdout(&o).contains("rehashed"),
        "the stats are trusted: {}",
        stdout(&o)
    );
    let before = listing(&out);

    // Same bytes written again: a new mtime.
    let bytes = std::fs::read(&texture).unwrap();
    std::fs::write(&texture, &bytes).unwrap();
    backdate(&texture, 3600);
    let o = build(&[&scene], &out, &["--why"], true);
    let log = stdout(&o);
    assert!(log.starts_with("up to date "), "{log}");
    assert!(
        log.contains("why: t.png: rehashed (mtime changed): content unchanged"),
        "{log}"
    );
    let after = listing(&out);
    let packs_of = |l: &[(String, u64, std::time::SystemTime)]| -> Vec<_> {
        l.iter()
            .filter(|(n, _, _)| n.ends_with(".pack"))
            .cloned()
            .collect()
    };
    assert_eq!(packs_of(&after), packs_of(&before), "not cooked again");
    // The new stat was recorded: the next build trusts it.
    let o = build(&[&scene], &out, &["--why"], true);
    assert!(!stdout(&o).contains("rehashed"), "{}", stdout(&o));

    // Other content behind the same size and mtime: a plain build trusts the stat, --verify
    // rehashes and cooks.
    let was = mtime(&texture);
    png(&texture, 8, 8, [9, 2, 3, 255]);
    assert_eq!(std::fs::read(&texture).unwrap().len(), bytes.len());
    std::fs::File::options()
        .write(true)
        .open(&texture)
        .unwrap()
        .set_modified(was)
        .unwrap();
    let o = build(&[&scene], &out, &[], true);
    assert!(stdout(&o).starts_with("up to date "), "{}", stdout(&o));
    let o = build(&[&scene], &out, &["--verify"], true);
    let line = stdout(&o).lines().next().unwrap().to_string();
    assert!(
        line.starts_with("cooked ") && line.contains("inputs changed: t.png (was key "),
        "{line}"
    );
}

// Issue 10: a cooker killed (SIGKILL) in the middle of writing a pack leaves a temporary file;
// a cook running beside a live writer keeps that writer's file (it is locked), and the next
// cook after the kill removes the orphan and says so.
#[cfg(unix)]
#[test]
fn a_cooker_killed_mid_write_leaves_no_temporary_file_after_the_next_cook() {
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let scene = write(
        &dir.path().join("k.dae"),
        &cube_dae(true, true, Look::default()),
    );
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_cooker"))
        .args(["build", &scene.display().to_string(), "--out"])
        .arg(&out)
        .env("SHADELAB_COOKER_WRITE_STALL_MS", "60000")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait for its half-written, locked temporary file.
    let deadline = Instant::now() + Duration::from_secs(60);
    let temp = loop {
        if let Some(t) = temporaries(&out).pop() {
            break t;
        }
        assert!(Instant::now() < deadline, "no temporary file appeared");
        std::thread::sleep(Duration::from_millis(5));
    };
    // A cook beside the live writer keeps its file.
    let o = build(&[&scene], &out, &[], true);
    assert!(!stdout(&o).contains("orphaned"), "{}", stdout(&o));
    assert_eq!(
        temporaries(&out),
        vec![temp.clone()],
        "the live writer's file is kept"
    );
    let size = std::fs::metadata(&temp).unwrap().len();
    assert!(size > 0, "half written");

    // SIGKILL: no handler runs, the file stays behind, unlocked.
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(temp.exists());
    let o = build(&[&scene], &out, &[], true);
    let log = stdout(&o);
    let shown = if size < 1000 {
        format!("{size} B")
    } else {
        format!("{:.1} kB", size as f64 / 1e3)
    };
    assert!(
        log.contains(&format!(
            "removed 1 orphaned temporary file of interrupted cooks from {} ({shown})",
            out.display()
        )),
        "{log}"
    );
    assert!(temporaries(&out).is_empty(), "{:?}", temporaries(&out));
    assert!(log.contains("1 up to date"), "{log}");
    pack_is_intact(&packs(&out).pop().unwrap());
}
