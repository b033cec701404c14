//! Small COLLADA documents written by the tests, and helpers to run the `cooker` binary.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// What the cube's material looks like.
#[derive(Clone, Copy, Default)]
pub struct Look<'a> {
    /// Diffuse texture file (URI as written), else a plain colour.
    pub diffuse: Option<&'a str>,
    /// Normal map file, as an FCOLLADA `<bump>` extra.
    pub normal_map: Option<&'a str>,
}

/// A unit cube ([0, 1]³) as a `<polylist>` of 6 quads over 8 shared positions, with per-face
/// normals and per-face UVs when asked, bound to one material.
pub fn cube_dae(normals: bool, uvs: bool, look: Look) -> String {
    const FACES: [([usize; 4], usize); 6] = [
        ([0, 3, 2, 1], 0),
        ([4, 5, 6, 7], 1),
        ([0, 1, 5, 4], 2),
        ([3, 7, 6, 2], 3),
        ([0, 4, 7, 3], 4),
        ([1, 2, 6, 5], 5),
    ];
    let mut p = String::new();
    for (corners, n) in FACES {
        for (k, c) in corners.iter().enumerate() {
            p += &format!("{c} ");
            if normals {
                p += &format!("{n} ");
            }
            if uvs {
                p += &format!("{k} ");
            }
        }
    }
    let mut inputs =
        String::from(r##"<input semantic="VERTEX" source="#cube-verts" offset="0"/>"##);
    let mut offset = 1;
    if normals {
        inputs += &format!(r##"<input semantic="NORMAL" source="#cube-nrm" offset="{offset}"/>"##);
        offset += 1;
    }
    if uvs {
        inputs += &format!(
            r##"<input semantic="TEXCOORD" source="#cube-uv" offset="{offset}" set="0"/>"##
        );
    }
    let source = |id: &str, values: &str, count: usize, params: &[&str]| {
        let n = values.split_whitespace().count();
        let params: String = params
            .iter()
            .map(|p| format!(r#"<param name="{p}" type="float"/>"#))
            .collect();
        format!(
            r##"<source id="{id}"><float_array id="{id}-a" count="{n}">{values}</float_array><technique_common><accessor source="#{id}-a" count="{count}" stride="{}">{params}</accessor></technique_common></source>"##,
            n / count
        )
    };
    let mut sources = source(
        "cube-pos",
        "0 0 0 1 0 0 1 1 0 0 1 0 0 0 1 1 0 1 1 1 1 0 1 1",
        8,
        &["X", "Y", "Z"],
    );
    if normals {
        sources += &source(
            "cube-nrm",
            "0 0 -1 0 0 1 0 -1 0 0 1 0 -1 0 0 1 0 0",
            6,
            &["X", "Y", "Z"],
        );
    }
    if uvs {
        sources += &source("cube-uv", "0 0 1 0 1 1 0 1", 4, &["S", "T"]);
    }
    let mut images = String::new();
    let mut params = String::new();
    let mut sampler = |id: &str, file: &str| {
        images += &format!(r#"<image id="{id}"><init_from>{file}</init_from></image>"#);
        params += &format!(
            r#"<newparam sid="{id}-surface"><surface type="2D"><init_from>{id}</init_from></surface></newparam><newparam sid="{id}-sampler"><sampler2D><source>{id}-surface</source></sampler2D></newparam>"#
        );
    };
    let diffuse = match look.diffuse {
        Some(file) => {
            sampler("diffuse_img", file);
            r#"<texture texture="diffuse_img-sampler" texcoord="UV0"/>"#.to_string()
        }
        None => "<color>0.8 0.2 0.2 1</color>".to_string(),
    };
    let extra = match look.normal_map {
        Some(file) => {
            sampler("normal_img", file);
            r#"<extra><technique profile="FCOLLADA"><bump><texture texture="normal_img-sampler" texcoord="UV0"/></bump></technique></extra>"#.to_string()
        }
        None => String::new(),
    };
    format!(
        r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>Y_UP</up_axis></asset>
  <library_images>{images}</library_images>
  <library_effects><effect id="fx"><profile_COMMON>{params}<technique sid="common"><phong><diffuse>{diffuse}</diffuse><specular><color>0.5 0.5 0.5 1</color></specular><shininess><float>20</float></shininess></phong>{extra}</technique></profile_COMMON></effect></library_effects>
  <library_materials><material id="mat"><instance_effect url="#fx"/></material></library_materials>
  <library_geometries><geometry id="cube"><mesh>
    {sources}
    <vertices id="cube-verts"><input semantic="POSITION" source="#cube-pos"/></vertices>
    <polylist material="m" count="6">{inputs}<vcount>4 4 4 4 4 4</vcount><p>{p}</p></polylist>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="scene"><node id="box">
    <translate>2 0 0</translate>
    <instance_geometry url="#cube"><bind_material><technique_common><instance_material symbol="m" target="#mat"><bind_vertex_input semantic="UV0" input_semantic="TEXCOORD" input_set="0"/></instance_material></technique_common></bind_material></instance_geometry>
  </node></visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"##
    )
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
