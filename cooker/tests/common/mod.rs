//! Small COLLADA documents written by the tests (with `shadelab_testkit::collada`), and helpers
//! to run the `cooker` binary.
#![allow(
    dead_code,
    reason = "each test file uses a different part of this module"
)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use shadelab_testkit::collada::{Asset, Binding, Bump, Document, Effect, FloatStyle, Input, Value};

/// What the cube's material looks like.
#[derive(Clone, Copy, Default)]
pub struct Look<'a> {
    /// Diffuse texture file (URI as written), else a plain colour.
    pub diffuse: Option<&'a str>,
    /// Normal map file, as an FCOLLADA `<bump>` extra.
    pub normal_map: Option<&'a str>,
}

/// A unit cube ([0, 1]³) as a `<polylist>` of 6 quads over 8 shared positions, with per-face
/// normals and per-face UVs when asked, bound to one material, written with the test kit's
/// COLLADA writer.
pub fn cube_dae(normals: bool, uvs: bool, look: Look) -> String {
    const FACES: [([usize; 4], usize); 6] = [
        ([0, 3, 2, 1], 0),
        ([4, 5, 6, 7], 1),
        ([0, 1, 5, 4], 2),
        ([3, 7, 6, 2], 3),
        ([0, 4, 7, 3], 4),
        ([1, 2, 6, 5], 5),
    ];
    let mut p = Vec::new();
    for (corners, n) in FACES {
        for (k, c) in corners.iter().enumerate() {
            p.push(*c);
            if normals {
                p.push(n);
            }
            if uvs {
                p.push(k);
            }
        }
    }
    let mut inputs = vec![Input::new("VERTEX", "cube-verts", 0)];
    let mut offset = 1;
    if normals {
        inputs.push(Input::new("NORMAL", "cube-nrm", offset));
        offset += 1;
    }
    if uvs {
        inputs.push(Input::new("TEXCOORD", "cube-uv", offset).set(0));
    }
    let mut d = Document::in_memory(FloatStyle::Exporter, &Asset::metres("Y_UP"));
    let images: Vec<(&str, &str)> = [
        ("diffuse_img", look.diffuse),
        ("normal_img", look.normal_map),
    ]
    .into_iter()
    .filter_map(|(id, file)| Some((id, file?)))
    .collect();
    if !images.is_empty() {
        d.library("library_images");
        for (id, file) in &images {
            d.image(id, file);
        }
        d.end();
    }
    let mut fx = Effect::new("fx", "phong");
    fx.samplers = images.iter().map(|(id, _)| *id).collect();
    fx.diffuse = Some(match look.diffuse {
        Some(_) => Value::Texture {
            image: "diffuse_img",
            texcoord: "UV0",
        },
        None => Value::Color([0.8, 0.2, 0.2, 1.0]),
    });
    fx.specular = Some(Value::Color([0.5, 0.5, 0.5, 1.0]));
    fx.shininess = Some(20.0);
    if look.normal_map.is_some() {
        fx.bump = Bump::Fcollada {
            image: "normal_img",
            texcoord: "UV0",
        };
    }
    d.library("library_effects").effect(&fx).end();
    d.library("library_materials").material("mat", "fx").end();
    d.library("library_geometries")
        .geometry("cube", "cube")
        .source(
            "cube-pos",
            &[
                0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0., 0., 0., 1., 1., 0., 1., 1., 1., 1.,
                0., 1., 1.,
            ],
            &["X", "Y", "Z"],
        );
    if normals {
        d.source(
            "cube-nrm",
            &[
                0., 0., -1., 0., 0., 1., 0., -1., 0., 0., 1., 0., -1., 0., 0., 1., 0., 0.,
            ],
            &["X", "Y", "Z"],
        );
    }
    if uvs {
        d.source("cube-uv", &[0., 0., 1., 0., 1., 1., 0., 1.], &["S", "T"]);
    }
    d.vertices("cube-verts", "cube-pos")
        .primitive("polylist", "m", 6, &inputs)
        .indices("vcount", [4; 6])
        .indices("p", &p)
        .end()
        .end_geometry()
        .end();
    d.visual_scene("scene")
        .node("box")
        .translate(None, [2.0, 0.0, 0.0])
        .instance_geometry(
            "cube",
            &[Binding {
                symbol: "m",
                target: "mat",
                texcoord: Some("UV0"),
            }],
        )
        .end()
        .end_visual_scene()
        .scene("scene");
    d.into_string()
}

/// Writes a `w × h` PNG of one colour.
pub fn png(path: &Path, w: u32, h: u32, rgba: [u8; 4]) {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).unwrap();
    }
    image::RgbaImage::from_pixel(w, h, image::Rgba(rgba))
        .save(path)
        .unwrap();
}

pub fn write(path: &Path, text: &str) -> PathBuf {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).unwrap();
    }
    std::fs::write(path, text).unwrap();
    path.to_path_buf()
}

/// Runs the `cooker` binary.
pub fn cooker(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cooker"))
        .args(args)
        .output()
        .expect("run cooker")
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `cooker build ARGS... --out OUT`, asserting the exit status.
pub fn build(paths: &[&Path], out: &Path, extra: &[&str], success: bool) -> Output {
    let mut args: Vec<String> = vec!["build".into()];
    args.extend(paths.iter().map(|p| p.display().to_string()));
    args.push("--out".into());
    args.push(out.display().to_string());
    args.extend(extra.iter().map(|s| s.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = cooker(&refs);
    assert_eq!(
        o.status.success(),
        success,
        "cooker {args:?}\nstdout:\n{}\nstderr:\n{}",
        stdout(&o),
        stderr(&o)
    );
    o
}

/// Files of a folder: (name, length, modification time), sorted.
pub fn listing(dir: &Path) -> Vec<(String, u64, std::time::SystemTime)> {
    let mut out: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let m = e.metadata().unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                m.len(),
                m.modified().unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

/// The `.pack` files of a folder.
pub fn packs(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "pack"))
        .collect();
    out.sort();
    out
}

/// `cooker inspect --json` of a pack.
pub fn inspect(pack: &Path) -> serde_json::Value {
    let o = cooker(&["inspect", &pack.display().to_string(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Sets a file's modification time `seconds` into the past, so that the cache trusts its stat
/// (a file modified within 2 s of being hashed is rehashed every time: `cache::RACY_NS`).
pub fn backdate(path: &Path, seconds: u64) {
    let f = std::fs::OpenOptions::new().write(true).open(path).unwrap();
    f.set_modified(std::time::SystemTime::now() - std::time::Duration::from_secs(seconds))
        .unwrap();
}

/// Hidden temporary files of the cooker's writes in a folder (`.NAME.PID-N-NANOS.tmp`).
pub fn temporaries(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|r| r.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    out.retain(|p| {
        p.file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with('.') && n.ends_with(".tmp"))
    });
    out.sort();
    out
}
