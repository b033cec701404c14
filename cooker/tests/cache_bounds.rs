//! The texture cache and the bounded caches, as a user runs them: a texture shared by scenes is
//! encoded once, an edited scene re-cooks without encoding its textures again, a damaged entry
//! is never used; `cooker clean`, `build --prune` and the size limits remove what no current
//! scene needs, least recently used first.

mod common;

use common::{build, cooker, cube_dae, packs, stdout, write, Look};
use std::path::{Path, PathBuf};

/// A 16×16 PNG whose texels vary (so BC7 has work), seeded by `seed`.
fn texture(path: &Path, seed: u8) {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).unwrap();
    }
    image::RgbaImage::from_fn(16, 16, |x, y| {
        image::Rgba([
            (x * 16) as u8 ^ seed,
            (y * 16) as u8,
            seed.wrapping_mul(7),
            255,
        ])
    })
    .save(path)
    .unwrap();
}

/// A textured cube scene using `texture` (its URI), with or without normals (another geometry).
fn scene(dir: &Path, name: &str, texture: &str, normals: bool) -> PathBuf {
    let look = Look {
        diffuse: Some(texture),
        normal_map: None,
    };
    write(&dir.join(name), &cube_dae(normals, true, look))
}

/// The texture cache entries of a pack folder.
fn entries(out: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(out.join("textures"))
        .map(|r| r.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    v.retain(|p| p.extension().is_some_and(|e| e == "tex"));
    v.sort();
    v
}

/// The `textures: …` summary line.
fn textures_line(log: &str) -> &str {
    log.lines()
        .find(|l| l.starts_with("textures: "))
        .unwrap_or_else(|| panic!("no textures line in:\n{log}"))
}

#[test]
fn two_scenes_sharing_a_texture_encode_it_once() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    texture(&src.join("maps/shared.png"), 1);
    scene(&src, "a.dae", "maps/shared.png", true);
    scene(&src, "b.dae", "maps/shared.png", true);
    let o = build(&[&src], &out, &["--why", "--texture-quality", "fast"], true);
    let log = stdout(&o);
    assert_eq!(
        textures_line(&log),
        "textures: 1 encoded, 1 from the texture cache",
        "{log}"
    );
    assert_eq!(
        log.matches("texture maps/shared.png (colour): encoded, stored in the texture cache")
            .count(),
        1,
        "{log}"
    );
    assert_eq!(
        log.matches("encoded once in this build for another scene")
            .count(),
        1,
        "{log}"
    );
    assert_eq!(entries(&out).len(), 1);
    // Both packs hold the same texture bytes.
    let p = packs(&out);
    let a = common::inspect(&p[0]);
    let b = common::inspect(&p[1]);
    assert_eq!(a["textures"], b["textures"]);
}

#[test]
fn an_edited_scene_recooks_without_encoding_its_textures_and_quality_reencodes() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    texture(&src.join("t.png"), 2);
    scene(&src, "a.dae", "t.png", true);
    let first = build(&[&src], &out, &["--texture-quality", "fast"], true);
    assert_eq!(textures_line(&stdout(&first)), "textures: 1 encoded");
    let before = std::fs::read(&packs(&out)[0]).unwrap();
    // Another geometry (no normals: the cooker generates them), the same texture.
    scene(&src, "a.dae", "t.png", false);
    let o = build(&[&src], &out, &["--why", "--texture-quality", "fast"], true);
    let log = stdout(&o);
    assert!(log.contains("1 cooked"), "{log}");
    assert_eq!(
        textures_line(&log),
        "textures: 0 encoded, 1 from the texture cache",
        "{log}"
    );
    assert!(
        log.contains("why: texture t.png (colour): from the texture cache (")
            && log.contains("), not encoded"),
        "{log}"
    );
    assert_ne!(std::fs::read(&packs(&out)[0]).unwrap(), before);
    // Another quality: encoded again, a second entry.
    let o = build(&[&src], &out, &["--texture-quality", "best"], true);
    assert_eq!(textures_line(&stdout(&o)), "textures: 1 encoded");
    assert_eq!(entries(&out).len(), 2);
}

#[test]
fn a_damaged_entry_is_found_and_encoded_again_never_used() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    texture(&src.join("t.png"), 3);
    scene(&src, "a.dae", "t.png", true);
    build(&[&src], &out, &["--texture-quality", "fast"], true);
    let pack = packs(&out)[0].clone();
    let good = std::fs::read(&pack).unwrap();
    let entry = entries(&out)[0].clone();
    let mut bytes = std::fs::read(&entry).unwrap();
    // A texel of the last level: the structure still parses, only the hash can tell.
    let last = bytes.len() - 1;
    bytes[last] ^= 0x40;
    std::fs::write(&entry, &bytes).unwrap();
    let o = build(
        &[&src],
        &out,
        &["--force", "--why", "--texture-quality", "fast"],
        true,
    );
    let log = stdout(&o);
    assert_eq!(
        textures_line(&log),
        "textures: 1 encoded (1 damaged entry, encoded again)",
        "{log}"
    );
    assert!(
        log.contains("is damaged (its hash does not match its content): not used, encoded again"),
        "{log}"
    );
    // The pack is the one a clean cache gives, and the entry was rewritten whole.
    assert_eq!(std::fs::read(&pack).unwrap(), good);
    let o = build(
        &[&src],
        &out,
        &["--force", "--texture-quality", "fast"],
        true,
    );
    assert_eq!(
        textures_line(&stdout(&o)),
        "textures: 0 encoded, 1 from the texture cache"
    );
}

#[test]
fn clean_removes_what_no_current_scene_needs() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    texture(&src.join("a.png"), 4);
    texture(&src.join("b.png"), 5);
    texture(&src.join("c.png"), 6);
    let a = scene(&src, "a.dae", "a.png", true);
    let b = scene(&src, "b.dae", "b.png", true);
    let c = scene(&src, "c.dae", "c.png", true);
    build(&[&src], &out, &["--texture-quality", "fast"], true);
    assert_eq!((packs(&out).len(), entries(&out).len()), (3, 3));
    // b vanishes; c changes (not re-cooked yet: its pack is stale).
    std::fs::remove_file(&b).unwrap();
    scene(&src, "c.dae", "c.png", false);
    let o = cooker(&["clean", "--out", &out.display().to_string()]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let log = stdout(&o);
    assert!(
        log.contains("what no current scene needs: 2 packs (")
            && log.contains("2 texture cache entries (")
            && log.contains("2 manifest records"),
        "{log}"
    );
    let left = packs(&out);
    assert_eq!(left.len(), 1);
    assert!(left[0]
        .file_name()
        .unwrap()
        .to_string_lossy()
        .starts_with("a-"));
    assert_eq!(entries(&out).len(), 1);
    assert!(!out.join("b.manifest.json").exists());
    // a is still up to date, and cleaning again removes nothing.
    let o = build(&[&a], &out, &["--texture-quality", "fast"], true);
    assert!(stdout(&o).contains("0 cooked, 1 up to date"));
    let o = cooker(&["clean", "--out", &out.display().to_string()]);
    assert!(
        stdout(&o).contains("0 packs (0 B), 0 texture cache entries (0 B), 0 manifest records"),
        "{}",
        stdout(&o)
    );
    // Naming the current scenes: c (re-cooked) stays, a goes.
    build(&[&c], &out, &["--texture-quality", "fast"], true);
    let o = cooker(&[
        "clean",
        &c.display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    assert!(stdout(&o).contains(": 1 pack ("), "{}", stdout(&o));
    let left = packs(&out);
    assert_eq!(left.len(), 1);
    assert!(left[0]
        .file_name()
        .unwrap()
        .to_string_lossy()
        .starts_with("c-"));
}

#[test]
fn build_prune_keeps_only_what_the_build_needs() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    texture(&src.join("a.png"), 7);
    texture(&src.join("b.png"), 8);
    let a = scene(&src, "a.dae", "a.png", true);
    scene(&src, "b.dae", "b.png", true);
    build(&[&src], &out, &["--texture-quality", "fast"], true);
    // An unrecorded pack-like file of another scene goes too; other files stay.
    std::fs::write(out.join("old-0123456789abcdef.pack"), b"stale").unwrap();
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    let o = build(&[&a], &out, &["--prune", "--texture-quality", "fast"], true);
    let log = stdout(&o);
    assert!(
        log.contains("what no current scene needs: 2 packs (")
            && log.contains("1 texture cache entry (")
            && log.contains("1 manifest record"),
        "{log}"
    );
    let left = packs(&out);
    assert_eq!(left.len(), 1, "{left:?}");
    assert!(left[0]
        .file_name()
        .unwrap()
        .to_string_lossy()
        .starts_with("a-"));
    assert_eq!(entries(&out).len(), 1);
    assert!(out.join("notes.txt").exists());
}

/// Sets the recorded last use of every record in a manifest `hours` into the past.
fn age_record(manifest: &Path, hours: i64) {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(manifest).unwrap()).unwrap();
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as i64;
    for (_, r) in v["scenes"].as_object_mut().unwrap() {
        r["last_used_ns"] = serde_json::json!(now - hours * 3_600_000_000_000);
    }
    std::fs::write(manifest, serde_json::to_string(&v).unwrap()).unwrap();
}

#[test]
fn limits_evict_the_least_recently_used_never_what_the_build_needs() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("out"));
    for (i, n) in ["a", "b", "c"].iter().enumerate() {
        texture(&src.join(format!("{n}.png")), 10 + i as u8);
        scene(&src, &format!("{n}.dae"), &format!("{n}.png"), true);
    }
    build(&[&src], &out, &["--texture-quality", "fast"], true);
    let sizes: Vec<u64> = packs(&out)
        .iter()
        .map(|p| std::fs::metadata(p).unwrap().len())
        .collect();
    // a was last needed three hours ago, b two: a goes first.
    age_record(&out.join("a.manifest.json"), 3);
    age_record(&out.join("b.manifest.json"), 2);
    let limit = (sizes[1] + sizes[2]).to_string();
    let c = src.join("c.dae");
    let o = build(
        &[&c],
        &out,
        &["--cache-limit", &limit, "--texture-quality", "fast"],
        true,
    );
    let log = stdout(&o);
    assert!(
        log.contains("evicted 1 pack (") && log.contains("least recently used"),
        "{log}"
    );
    let names: Vec<String> = packs(&out)
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert!(
        names.len() == 2 && names[0].starts_with("b-") && names[1].starts_with("c-"),
        "{names:?}"
    );
    // a's record went with its pack: the next build of a is a first cook.
    let o = build(
        &[&src.join("a.dae")],
        &out,
        &["--texture-quality", "fast", "--cache-limit", "none"],
        true,
    );
    assert!(stdout(&o).contains("first cook"), "{}", stdout(&o));
    // A limit of 0 keeps only what the build needs, the build's own pack and entry included.
    let o = build(
        &[&c],
        &out,
        &[
            "--cache-limit",
            "0",
            "--texture-cache-limit",
            "0",
            "--texture-quality",
            "fast",
        ],
        true,
    );
    let log = stdout(&o);
    assert!(log.contains("evicted 2 packs ("), "{log}");
    assert!(log.contains("evicted 2 texture cache entries ("), "{log}");
    assert!(log.contains("0 cooked, 1 up to date"), "{log}");
    assert_eq!(packs(&out).len(), 1);
    // c was up to date and read no entry; the one its pack was cooked from is kept.
    assert_eq!(entries(&out).len(), 1);
    let o = build(&[&c], &out, &["--force", "--texture-quality", "fast"], true);
    assert_eq!(
        textures_line(&stdout(&o)),
        "textures: 0 encoded, 1 from the texture cache"
    );
}

#[test]
fn bad_sizes_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    texture(&src.join("t.png"), 1);
    scene(&src, "a.dae", "t.png", true);
    let o = cooker(&[
        "build",
        &src.display().to_string(),
        "--cache-limit",
        "ten gigs",
    ]);
    assert!(!o.status.success());
    let err = common::stderr(&o);
    assert!(err.contains("invalid size \"ten gigs\""), "{err}");
}
