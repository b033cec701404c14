//! Writes a large COLLADA scene for benchmarks: an N × N quad grid (default 1000 × 1000, about
//! 100 MB) with positions, normals and UVs.
//!
//! ```text
//! cargo run --release -p shadelab-cooker --example gen_grid -- OUT.dae [N]
//! ```
//!
//! The document is written the way exporters write large meshes: Z_UP, one `<polylist>` with a
//! `<vcount>` of 4s and a separate index stream per input (VERTEX at offset 0, NORMAL at 1,
//! TEXCOORD at 2). The surface is a gentle wave along x, `z = 0.25 sin(2π x / 10 m)`, on a
//! 0.1 m grid, so normals depend on the column only and are deduplicated as exporters do
//! (N + 1 normals), while positions and UVs are one per grid vertex ((N + 1)² each).
//!
//! After welding, a cook keeps (N + 1)² vertices and 2 N² triangles.
//!
//! The file is streamed through the test kit's COLLADA writer into a `BufWriter` (memory stays
//! flat whatever N is; the big arrays are written number by number) and its bytes are
//! deterministic. `cooker/benches/cook.rs` includes this file as a module to call
//! [`write_grid`].

use std::io::{self, BufWriter, Write};
use std::path::Path;

use shadelab_testkit::collada::{
    inline, Asset, Binding, Document, Effect, FloatStyle, Input, Value, Xml,
};

fn main() {
    let mut args = std::env::args_os().skip(1);
    let Some(out) = args.next() else {
        eprintln!("usage: gen_grid OUT.dae [N]");
        std::process::exit(2);
    };
    let n = match args.next().map(|a| a.to_string_lossy().parse::<usize>()) {
        None => 1000,
        Some(Ok(n)) if (1..=20_000).contains(&n) => n,
        Some(_) => {
            eprintln!("gen_grid: N must be an integer in 1..=20000");
            std::process::exit(2);
        }
    };
    match write_grid(Path::new(&out), n) {
        Ok(bytes) => println!(
            "wrote {} ({n} x {n} quads, {bytes} bytes, {:.1} MB)",
            Path::new(&out).display(),
            bytes as f64 / 1e6
        ),
        Err(e) => {
            eprintln!("gen_grid: {}: {e}", Path::new(&out).display());
            std::process::exit(1);
        }
    }
}

/// Grid spacing in metres.
const SPACING: f64 = 0.1;

/// Height of the wave at `x` metres.
fn height(x: f64) -> f64 {
    0.25 * (std::f64::consts::TAU * x / 10.0).sin()
}

/// Writes the `n × n` grid scene to `path` and returns the number of bytes written.
pub fn write_grid(path: &Path, n: usize) -> io::Result<u64> {
    let file = std::fs::File::create(path)?;
    let mut d = Document::begin(
        BufWriter::with_capacity(1 << 20, file),
        FloatStyle::Exporter,
        &Asset {
            author: None,
            authoring_tool: Some("shadelab gen_grid (cooker/examples/gen_grid.rs)"),
            comments: Some(&format!("{n} x {n} quad grid")),
            date: Some("2024-01-01T00:00:00Z"),
            ..Asset::metres("Z_UP")
        },
    );
    material(&mut d);
    geometry(&mut d, n);
    lights(&mut d);
    visual_scene(&mut d);
    let (mut out, bytes) = d.finish()?;
    out.flush()?;
    Ok(bytes)
}

/// The ground's lambert effect and material.
fn material<W: Write>(d: &mut Document<W>) {
    let mut ground = Effect::new("Ground-fx", "lambert");
    ground.diffuse = Some(Value::Color([0.55, 0.6, 0.5, 1.0]));
    d.library("library_effects").effect(&ground).end();
    d.library("library_materials")
        .material("Ground", "Ground-fx")
        .end();
}

/// The grid: positions, normals and UVs streamed, then the polylist of quads.
fn geometry<W: Write>(d: &mut Document<W>, n: usize) {
    let side = n + 1;
    let verts = side * side;
    let half = n as f64 * SPACING / 2.0;
    let x_at = |i: usize| i as f64 * SPACING - half;
    d.library("library_geometries")
        .geometry("Grid-mesh", "Grid");
    d.source_with("Grid-mesh-positions", verts * 3, &["X", "Y", "Z"], |w| {
        for j in 0..side {
            let y = x_at(j);
            for i in 0..side {
                let x = x_at(i);
                w.fixed4(x).raw(b" ").fixed4(y).raw(b" ").fixed4(height(x));
                w.raw(if i + 1 < side { b" " } else { b"\n" });
            }
        }
    });
    d.source_with("Grid-mesh-normals", side * 3, &["X", "Y", "Z"], |w| {
        for i in 0..side {
            // Normal of z = h(x): (−h'(x), 0, 1), normalised.
            let x = x_at(i);
            let slope =
                0.25 * std::f64::consts::TAU / 10.0 * (std::f64::consts::TAU * x / 10.0).cos();
            let len = (slope * slope + 1.0).sqrt();
            w.fixed4(-slope / len)
                .raw(b" 0 ")
                .fixed4(1.0 / len)
                .raw(b" ");
        }
    });
    d.source_with("Grid-mesh-map-0", verts * 2, &["S", "T"], |w| {
        for j in 0..side {
            for i in 0..side {
                w.fixed4(i as f64 / n as f64)
                    .raw(b" ")
                    .fixed4(j as f64 / n as f64);
                w.raw(if i + 1 < side { b" " } else { b"\n" });
            }
        }
    });
    d.vertices("Grid-mesh-vertices", "Grid-mesh-positions")
        .primitive(
            "polylist",
            "GroundSG",
            n * n,
            &[
                Input::new("VERTEX", "Grid-mesh-vertices", 0),
                Input::new("NORMAL", "Grid-mesh-normals", 1),
                Input::new("TEXCOORD", "Grid-mesh-map-0", 2).set(0),
            ],
        );
    quads(&mut d.xml, n);
    d.end().end_geometry().end();
}

/// `<vcount>` of 4s and `<p>`, one grid row per line.
fn quads<W: Write>(w: &mut Xml<W>, n: usize) {
    let side = n + 1;
    let row = b"4 ".repeat(n);
    w.start_text("vcount", &[]);
    for _ in 0..n {
        w.raw(&row);
    }
    w.end_text().start_text("p", &[]);
    for j in 0..n {
        for i in 0..n {
            // Counter-clockwise seen from +Z (above): (i, j), (i+1, j), (i+1, j+1), (i, j+1).
            for (ci, cj) in [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)] {
                let v = (cj * side + ci) as u64;
                w.uint(v).uint(ci as u64).uint(v);
            }
        }
        w.raw(b"\n");
    }
    w.end_text();
}

/// A sun and a sky light, their colours on one line as exporters of large scenes write them.
fn lights<W: Write>(d: &mut Document<W>) {
    d.library("library_lights");
    for (id, kind, color) in [
        ("Sun", "directional", "0.9 0.88 0.8"),
        ("Sky", "ambient", "0.1 0.11 0.13"),
    ] {
        d.xml
            .open("light", &[("id", id), ("name", id)])
            .open("technique_common", &[])
            .line(&inline(kind, &[], &inline("color", &[], color)))
            .close()
            .close();
    }
    d.end();
}

fn visual_scene<W: Write>(d: &mut Document<W>) {
    d.visual_scene("Scene")
        .node("Grid")
        .instance_geometry(
            "Grid-mesh",
            &[Binding {
                symbol: "GroundSG",
                target: "Ground",
                texcoord: None,
            }],
        )
        .end()
        .node("SunNode")
        .rotate(Some("rotationX"), [1.0, 0.0, 0.0], 40.0)
        .instance_light("Sun")
        .end()
        .node("SkyNode")
        .instance_light("Sky")
        .end()
        .end_visual_scene()
        .scene("Scene");
}
