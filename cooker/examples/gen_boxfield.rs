//! Writes the benchmark's box field: N × N untextured boxes (default 8 × 8 = 64) on a floor,
//! the scene the comparison in docs/BENCHMARKS.md sweeps lights over.
//!
//! ```text
//! cargo run --release -p shadelab-cooker --example gen_boxfield -- OUT.dae [N]
//! ```
//!
//! Y_UP, metres. The boxes are 1 m cubes on a 2.5 m grid, heights varying from 0.5 m to 2 m
//! (scaled in y), in four Blinn–Phong colours; the floor is one quad 2.5 m wider than the
//! field on every side. One camera looks down on the field at about 35° from a corner, so
//! every box is in view; one dim directional light keeps the scene lit when opened in the
//! player (`player bench` replaces it with its grid unless `--keep-lights`). Deterministic
//! bytes.

use std::path::Path;

use shadelab_testkit::collada::{
    Asset, Binding, Camera, Document, Effect, FloatStyle, Fov, Input, LightKind, Value,
};

const XYZ: &[&str] = &["X", "Y", "Z"];
const SPACING: f32 = 2.5;
const COLOURS: [[f32; 4]; 4] = [
    [0.8, 0.3, 0.25, 1.0],
    [0.3, 0.7, 0.35, 1.0],
    [0.3, 0.45, 0.85, 1.0],
    [0.85, 0.8, 0.35, 1.0],
];

fn main() {
    let mut args = std::env::args_os().skip(1);
    let Some(out) = args.next() else {
        eprintln!("usage: gen_boxfield OUT.dae [N]");
        std::process::exit(2);
    };
    let n = match args.next().map(|a| a.to_string_lossy().parse::<usize>()) {
        None => 8,
        Some(Ok(n)) if (1..=1000).contains(&n) => n,
        Some(_) => {
            eprintln!("gen_boxfield: N must be an integer in 1..=1000");
            std::process::exit(2);
        }
    };
    let text = boxfield(n);
    if let Err(e) = std::fs::write(&out, &text) {
        eprintln!("gen_boxfield: {}: {e}", Path::new(&out).display());
        std::process::exit(1);
    }
    println!(
        "wrote {} ({} boxes on a floor, {} bytes)",
        Path::new(&out).display(),
        n * n,
        text.len()
    );
}

/// A unit cube centred on (0, ½, 0): 24 positions and normals (flat faces), 12 triangles.
fn cube() -> (Vec<f32>, Vec<f32>, Vec<usize>) {
    let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]),
        ([-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]),
        ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
        ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]),
    ];
    let (mut p, mut nrm, mut idx) = (Vec::new(), Vec::new(), Vec::new());
    for (f, (n, up, right)) in faces.iter().enumerate() {
        for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            for k in 0..3 {
                let v = 0.5 * n[k] + 0.5 * su * right[k] + 0.5 * sv * up[k];
                p.push(if k == 1 { v + 0.5 } else { v });
            }
            nrm.extend_from_slice(n);
        }
        let b = 4 * f;
        // Counter-clockwise seen from outside: right × up = n.
        idx.extend_from_slice(&[b, b, b + 1, b + 1, b + 2, b + 2]);
        idx.extend_from_slice(&[b, b, b + 2, b + 2, b + 3, b + 3]);
    }
    (p, nrm, idx)
}

fn boxfield(n: usize) -> String {
    let mut d = Document::in_memory(FloatStyle::Exporter, &Asset::metres("Y_UP"));
    d.library("library_effects");
    let mut effects = vec![("floor".to_string(), [0.55, 0.55, 0.55, 1.0])];
    effects.extend(
        COLOURS
            .iter()
            .enumerate()
            .map(|(i, c)| (format!("box{i}"), *c)),
    );
    for (id, c) in &effects {
        let fx = format!("{id}-fx");
        let mut e = Effect::new(&fx, "blinn");
        e.diffuse = Some(Value::Color(*c));
        e.specular = Some(Value::Color([0.4, 0.4, 0.4, 1.0]));
        e.shininess = Some(32.0);
        d.effect(&e);
    }
    d.end().library("library_materials");
    for (id, _) in &effects {
        d.material(id, &format!("{id}-fx"));
    }
    d.end().library("library_geometries");
    let (p, nrm, idx) = cube();
    d.geometry("box-mesh", "box")
        .source("box-positions", &p, XYZ)
        .source("box-normals", &nrm, XYZ)
        .vertices("box-vertices", "box-positions")
        .primitive(
            "triangles",
            "surface",
            12,
            &[
                Input::new("VERTEX", "box-vertices", 0),
                Input::new("NORMAL", "box-normals", 1),
            ],
        )
        .indices("p", &idx)
        .end()
        .end_geometry();
    let half = 0.5 * SPACING * n as f32 + SPACING;
    let floor = [
        -half, 0.0, half, half, 0.0, half, half, 0.0, -half, -half, 0.0, -half,
    ];
    d.geometry("floor-mesh", "floor")
        .source("floor-positions", &floor, XYZ)
        .source("floor-normals", &[0.0, 1.0, 0.0], XYZ)
        .vertices("floor-vertices", "floor-positions")
        .primitive(
            "triangles",
            "surface",
            2,
            &[
                Input::new("VERTEX", "floor-vertices", 0),
                Input::new("NORMAL", "floor-normals", 1),
            ],
        )
        .indices("p", [0, 0, 1, 0, 2, 0, 0, 0, 2, 0, 3, 0])
        .end()
        .end_geometry();
    d.end().library("library_lights");
    d.light("sun", LightKind::Directional, [0.3, 0.3, 0.3]);
    d.end().library("library_cameras");
    d.camera(&Camera {
        id: "overview",
        fov: Fov::Y(50.0),
        aspect: None,
        znear: 0.1,
        zfar: 1000.0,
    });
    d.end().visual_scene("field");
    d.node("floor_node").instance_geometry(
        "floor-mesh",
        &[Binding {
            symbol: "surface",
            target: "floor",
            texcoord: None,
        }],
    );
    d.end();
    let start = -0.5 * SPACING * (n as f32 - 1.0);
    for i in 0..n {
        for k in 0..n {
            let id = format!("box_{i}_{k}");
            let h = 0.5 + 1.5 * (((i * 7 + k * 3) % 5) as f32 / 4.0);
            d.node(&id)
                .translate(
                    None,
                    [start + SPACING * i as f32, 0.0, start + SPACING * k as f32],
                )
                .scale(None, [1.0, h, 1.0])
                .instance_geometry(
                    "box-mesh",
                    &[Binding {
                        symbol: "surface",
                        target: &format!("box{}", (i + k) % COLOURS.len()),
                        texcoord: None,
                    }],
                );
            d.end();
        }
    }
    let eye = 1.2 * half;
    d.node("sun_node")
        .rotate(None, [1.0, 0.0, 0.0], -50.0)
        .instance_light("sun")
        .end();
    d.node("camera")
        .lookat(
            None,
            [eye, 0.9 * half, eye],
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        )
        .instance_camera("overview")
        .end();
    d.end_visual_scene().scene("field");
    d.into_string()
}
