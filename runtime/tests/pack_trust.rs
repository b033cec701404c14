//! The player does not trust a pack it should not (issue 10, "The player trusts packs it
//! should not"):
//!
//! - of 100+ damaged variants of a small pack (truncations, bit flips in the archive and its
//!   hash, zeroed ranges, appended bytes) none opens with the hash verified, and each error
//!   names the file, while without the hash bytecheck lets some of them through;
//! - a pack with one float set to NaN, ±∞ or 1e38 in a node transform, a light colour, a
//!   camera, a material factor or the unit / up-axis matrix, written with a correct hash (so
//!   only the range checks can catch it), is refused with a message naming the element, and
//!   the values the contract allows (radius 0 and +∞, a scene 10 000 km from the origin) open;
//! - `--no-verify-hash` opens a pack whose vertex position was changed after cooking (which
//!   bytecheck accepts) while the default refuses it, and `--measure-load` reports the hash
//!   step (its time, or "skipped").

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::DVec3;
use shadelab_format::{self as format, Pack, TransformOp};
use shadelab_runtime::pack::{OpenOptions, PackFile, PackOpenError};
use shadelab_testkit::FlatScene;

const PLAYER: &str = env!("CARGO_BIN_EXE_player");

const SKIP_HASH: OpenOptions = OpenOptions { verify_hash: false };

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn analytic() -> Pack {
    FlatScene::analytic().to_pack()
}

/// The damaged variants of `good`: (name, bytes).
fn damaged_variants(good: &[u8]) -> Vec<(String, Vec<u8>)> {
    let n = good.len();
    let body = format::HEADER_LEN..n;
    let mut out = Vec::new();
    // Truncations: inside the header, at its end, and all through the archive.
    for k in 0..30 {
        let len = match k {
            0 => 0,
            1 => 10,
            2 => format::HEADER_LEN - 1,
            3 => format::HEADER_LEN,
            _ => format::HEADER_LEN + (n - format::HEADER_LEN) * (k - 3) / 27,
        }
        .min(n - 1);
        out.push((format!("truncated-{len}"), good[..len].to_vec()));
    }
    // Single bit flips spread over the archive (object graph and bulk data alike).
    for k in 0..50 {
        let at = body.start + (body.len() - 1) * k / 49;
        let mut b = good.to_vec();
        b[at] ^= 1 << (k % 8);
        out.push((format!("bitflip-{at}"), b));
    }
    // Bit flips in the header's hash field (bytes 24..56).
    for at in [24, 31, 40, 55] {
        let mut b = good.to_vec();
        b[at] ^= 0x10;
        out.push((format!("hashflip-{at}"), b));
    }
    // Zeroed ranges of 4, 64 and 1 024 bytes.
    for k in 0..20 {
        let len = [4, 64, 1024][k % 3];
        let start = body.start + (body.len() - len) * k / 19;
        let mut b = good.to_vec();
        b[start..start + len].fill(0);
        if b == good {
            // The range was zero already: damage it the other way.
            b[start] = 0xFF;
        }
        out.push((format!("zeroed-{start}-{len}"), b));
    }
    // Appended bytes.
    for extra in [1, 3, 16, 64, 4096] {
        let mut b = good.to_vec();
        b.extend(std::iter::repeat_n(0xAB, extra));
        out.push((format!("appended-{extra}"), b));
    }
    out
}

#[test]
fn no_damaged_variant_opens_with_the_hash_verified() {
    let dir = tempfile::tempdir().unwrap();
    let good = format::to_bytes(&analytic()).unwrap();
    let variants = damaged_variants(&good);
    assert!(variants.len() >= 100, "{} variants", variants.len());
    let mut accepted_without_hash = Vec::new();
    for (name, bytes) in &variants {
        assert_ne!(bytes, &good, "{name} is not damaged");
        let file = format!("{name}.pack");
        let p = write(dir.path(), &file, bytes);
        match PackFile::open(&p) {
            Ok(_) => panic!("{file}: a damaged pack opened with the hash verified"),
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains(&file), "{file}: the error does not name it: {e}");
            }
        }
        if PackFile::open_with(&p, SKIP_HASH).is_ok() {
            accepted_without_hash.push(name.clone());
        }
    }
    // The hash is what refuses them: bytecheck and the range checks alone accept some (a
    // changed vertex, texel or name).
    assert!(
        !accepted_without_hash.is_empty(),
        "every variant was refused without the hash too"
    );
    eprintln!(
        "{} of {} damaged variants open without the hash: {accepted_without_hash:?}",
        accepted_without_hash.len(),
        variants.len()
    );
    // The good pack itself opens, with the hash step timed.
    let p = write(dir.path(), "good.pack", &good);
    assert!(PackFile::open(&p).unwrap().timings.hash.is_some());
    assert!(PackFile::open_with(&p, SKIP_HASH)
        .unwrap()
        .timings
        .hash
        .is_none());
}

/// Where one float is set in a pack, and the element the refusal must name.
type Corruption = (&'static str, fn(&mut Pack, f32), &'static str);

fn node_translation(p: &mut Pack, v: f32) {
    match &mut p.nodes[0].ops[0] {
        TransformOp::Translate(t) => t[1] = v,
        other => panic!("the floor node's first op is {other:?}"),
    }
}

fn light_color(p: &mut Pack, v: f32) {
    p.lights[0].color[1] = v;
}

fn camera_znear(p: &mut Pack, v: f32) {
    p.cameras[0].znear = v;
}

fn camera_forward(p: &mut Pack, v: f32) {
    p.cameras[0].forward[0] = v;
}

fn material_diffuse(p: &mut Pack, v: f32) {
    p.materials[0].diffuse.color[0] = v;
}

fn material_shininess(p: &mut Pack, v: f32) {
    p.materials[0].shininess = v;
}

fn axis(p: &mut Pack, v: f32) {
    p.axis[5] = v;
}

#[test]
fn a_pack_with_one_bad_float_is_refused_naming_the_element() {
    let dir = tempfile::tempdir().unwrap();
    let base = analytic();
    let floor = format!("node 0 {:?}", base.nodes[0].name);
    let light = format!("light 0 {:?}", base.lights[0].name);
    let camera = format!("camera 0 {:?}", base.cameras[0].name);
    let material = format!("material 0 {:?}", base.materials[0].name);
    let cases: [Corruption; 7] = [
        ("node", node_translation, "op 0 (translate)[1]"),
        ("light", light_color, "color[1]"),
        ("camera-znear", camera_znear, "znear"),
        ("camera-forward", camera_forward, "forward[0]"),
        ("material-diffuse", material_diffuse, "diffuse color[0]"),
        ("material-shininess", material_shininess, "shininess"),
        ("axis", axis, "axis[5]"),
    ];
    let element = |case: &str| match case {
        "node" => floor.clone(),
        "light" => light.clone(),
        c if c.starts_with("camera") => camera.clone(),
        c if c.starts_with("material") => material.clone(),
        _ => String::new(),
    };
    for (case, set, field) in cases {
        for (label, v) in [
            ("nan", f32::NAN),
            ("inf", f32::INFINITY),
            ("-inf", f32::NEG_INFINITY),
            ("1e38", 1e38),
        ] {
            let mut pack = base.clone();
            set(&mut pack, v);
            let file = format!("{case}-{label}.pack");
            let bytes = format::to_bytes(&pack).unwrap();
            // The hash is right: only the range checks can refuse it.
            format::verify_hash(&format::read_aligned(&write(dir.path(), &file, &bytes)).unwrap())
                .unwrap();
            let p = dir.path().join(&file);
            let err = PackFile::open(&p).unwrap_err();
            assert!(
                matches!(err, PackOpenError::OutOfRange { .. }),
                "{file}: {err}"
            );
            let msg = err.to_string();
            let who = element(case);
            assert!(
                msg.contains(&file) && msg.contains(&who) && msg.contains(field),
                "{file}: expected {who:?} and {field:?} in {msg}"
            );
            // Whatever the options say.
            assert!(PackFile::open_with(&p, SKIP_HASH).is_err(), "{file}");
        }
    }
}

#[test]
fn values_the_contract_allows_open() {
    let dir = tempfile::tempdir().unwrap();
    let open = |name: &str, pack: &Pack| {
        let p = write(dir.path(), name, &format::to_bytes(pack).unwrap());
        PackFile::open(&p).unwrap_or_else(|e| panic!("{e}"));
    };
    open("analytic.pack", &analytic());
    // A light without falloff: radius 0, and +∞ read the same way (docs/SHADING.md).
    for (name, radius) in [("radius-0.pack", 0.0), ("radius-inf.pack", f32::INFINITY)] {
        let mut pack = analytic();
        pack.lights[0].radius = radius;
        open(name, &pack);
    }
    // The scene 100 km and 10 000 km from the origin.
    for (name, d) in [("far-100km.pack", 1e5), ("far-10000km.pack", 1e7)] {
        let pack = FlatScene::analytic()
            .moved(DVec3::new(d, 0.0, -d))
            .to_pack();
        open(name, &pack);
    }
    // Past ±1e8 m it is refused, naming the node.
    let pack = FlatScene::analytic()
        .moved(DVec3::new(2e8, 0.0, 0.0))
        .to_pack();
    let p = write(
        dir.path(),
        "far-200000km.pack",
        &format::to_bytes(&pack).unwrap(),
    );
    let err = PackFile::open(&p).unwrap_err().to_string();
    assert!(
        err.contains("far-200000km.pack") && err.contains("node 0") && err.contains("2e8"),
        "{err}"
    );
    // A light colour or radius that is negative is not.
    let mut pack = analytic();
    pack.lights[0].radius = -1.0;
    let p = write(
        dir.path(),
        "radius-neg.pack",
        &format::to_bytes(&pack).unwrap(),
    );
    let err = PackFile::open(&p).unwrap_err().to_string();
    assert!(err.contains("radius is -1"), "{err}");
}

/// The analytic pack with its first vertex position moved after cooking: bytecheck accepts it,
/// the hash does not.
fn edited_pack(dir: &Path) -> (PathBuf, PathBuf) {
    let good = format::to_bytes(&analytic()).unwrap();
    let good_path = write(dir, "good.pack", &good);
    let aligned = format::read_aligned(&good_path).unwrap();
    let pack = format::access(&aligned).unwrap();
    let positions = pack.meshes[0].positions.as_bytes();
    let at = positions.as_ptr() as usize - aligned.as_ptr() as usize + 4; // vertex 0, y
    let mut edited = good.clone();
    let y = f32::from_le_bytes(edited[at..at + 4].try_into().unwrap());
    edited[at..at + 4].copy_from_slice(&(y + 0.5).to_le_bytes());
    (good_path, write(dir, "edited.pack", &edited))
}

fn measure_load(pack: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(PLAYER)
        .arg(pack)
        .args(["--measure-load", "--size", "64x36"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn no_verify_hash_opens_a_pack_edited_after_cooking_and_the_default_refuses_it() {
    let dir = tempfile::tempdir().unwrap();
    let (good, edited) = edited_pack(dir.path());
    // The library: refused by default, opened without the hash.
    let err = PackFile::open(&edited).unwrap_err();
    assert!(matches!(err, PackOpenError::HashMismatch { .. }), "{err}");
    assert!(err.to_string().contains("edited.pack"), "{err}");
    PackFile::open_with(&edited, SKIP_HASH).unwrap();

    // The player: `--measure-load` refuses it, naming the file and the option.
    let o = measure_load(&edited, &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "the edited pack loaded");
    assert!(
        stderr.contains("edited.pack")
            && stderr.contains("content hash does not match")
            && stderr.contains("--no-verify-hash"),
        "{stderr}"
    );
    // With `--no-verify-hash` it loads, and the report says the hash was skipped.
    let o = measure_load(&edited, &["--no-verify-hash", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["hash_verified"], false, "{v}");
    assert!(v["hash_ms"].is_null(), "{v}");
    let o = measure_load(&edited, &["--no-verify-hash"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("hash skipped: --no-verify-hash"), "{text}");

    // The good pack: the hash step is timed, in the JSON and the text.
    let o = measure_load(&good, &["--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["hash_verified"], true, "{v}");
    let hash = v["hash_ms"].as_f64().expect("hash_ms");
    assert!(hash.is_finite() && hash >= 0.0, "{v}");
    let total = v["total_ms"].as_f64().unwrap();
    assert!(total >= hash, "{v}");
    let o = measure_load(&good, &[]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("map ") && text.contains(", hash "), "{text}");

    // The flag is taken by the subcommands too.
    let out = dir.path().join("edited.png");
    let render = |extra: &[&str]| {
        Command::new(PLAYER)
            .arg("render")
            .arg(&edited)
            .args(["--size", "32x18", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    let o = render(&[]);
    assert!(
        !o.status.success() && !out.exists(),
        "rendered a pack that fails its hash"
    );
    let o = render(&["--no-verify-hash"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.is_file());
}

#[test]
fn load_table_shows_the_hash_step_and_passes_no_verify_hash_on() {
    let dir = tempfile::tempdir().unwrap();
    let (good, edited) = edited_pack(dir.path());
    let load = |pack: &Path, extra: &[&str]| {
        Command::new(PLAYER)
            .arg("load")
            .arg(pack)
            .args(["--size", "32x18", "--out"])
            .arg(dir.path().join("bench"))
            .args(extra)
            .output()
            .unwrap()
    };
    let hash_row = |stdout: &str| {
        stdout
            .lines()
            .find(|l| l.trim_start().starts_with("hash "))
            .map(str::to_string)
    };
    let o = load(&good, &[]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let row = hash_row(&stdout).unwrap_or_else(|| panic!("no hash row in:\n{stdout}"));
    assert!(row.ends_with(" ms"), "{row}");
    let csv = std::fs::read_to_string(dir.path().join("bench/load.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains(",hash_ms,"), "{csv}");
    // The edited pack: refused in the child by default, loaded with the flag passed on.
    let o = load(&edited, &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "the edited pack loaded");
    assert!(
        stderr.contains("edited.pack") && stderr.contains("content hash"),
        "{stderr}"
    );
    let o = load(&edited, &["--no-verify-hash"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let row = hash_row(&stdout).unwrap_or_else(|| panic!("no hash row in:\n{stdout}"));
    assert!(row.ends_with("skipped"), "{row}");
}
