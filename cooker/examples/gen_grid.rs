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
//! The file is streamed through a `BufWriter` (memory stays flat whatever N is) and its bytes are
//! deterministic. `cooker/benches/cook.rs` includes this file as a module to call
//! [`write_grid`].

use std::io::{self, BufWriter, Write};
use std::path::Path;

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
    let mut w = Counter {
        inner: BufWriter::with_capacity(1 << 20, file),
        bytes: 0,
    };
    write_document(&mut w, n)?;
    w.inner.flush()?;
    Ok(w.bytes)
}

/// A writer that counts bytes.
struct Counter<W> {
    inner: W,
    bytes: u64,
}

impl<W: Write> Write for Counter<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let k = self.inner.write(buf)?;
        self.bytes += k as u64;
        Ok(k)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// Writes `v` with at most 4 decimals, trailing zeros removed ("-0" as "0").
fn fixed(w: &mut impl Write, v: f64) -> io::Result<()> {
    let k = (v * 10_000.0).round() as i64;
    let mut buf = [0u8; 32];
    let mut at = buf.len();
    let neg = k < 0;
    let mut a = k.unsigned_abs();
    let mut frac = a % 10_000;
    a /= 10_000;
    let mut digits = 4;
    while digits > 0 && frac.is_multiple_of(10) {
        frac /= 10;
        digits -= 1;
    }
    if digits > 0 {
        for _ in 0..digits {
            at -= 1;
            buf[at] = b'0' + (frac % 10) as u8;
            frac /= 10;
        }
        at -= 1;
        buf[at] = b'.';
    }
    loop {
        at -= 1;
        buf[at] = b'0' + (a % 10) as u8;
        a /= 10;
        if a == 0 {
            break;
        }
    }
    if neg && k != 0 {
        at -= 1;
        buf[at] = b'-';
    }
    w.write_all(&buf[at..])
}

/// Writes an unsigned integer followed by a space.
fn int(w: &mut impl Write, mut v: u64) -> io::Result<()> {
    let mut buf = [0u8; 24];
    let mut at = buf.len() - 1;
    buf[at] = b' ';
    loop {
        at -= 1;
        buf[at] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    w.write_all(&buf[at..])
}

fn write_document(w: &mut impl Write, n: usize) -> io::Result<()> {
    let side = n + 1;
    let verts = side * side;
    let half = n as f64 * SPACING / 2.0;
    let x_at = |i: usize| i as f64 * SPACING - half;
    write!(
        w,
        r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset>
    <contributor>
      <authoring_tool>shadelab gen_grid (cooker/examples/gen_grid.rs)</authoring_tool>
      <comments>{n} x {n} quad grid</comments>
    </contributor>
    <created>2024-01-01T00:00:00Z</created>
    <modified>2024-01-01T00:00:00Z</modified>
    <unit name="meter" meter="1"/>
    <up_axis>Z_UP</up_axis>
  </asset>
  <library_effects>
    <effect id="Ground-fx">
      <profile_COMMON>
        <technique sid="common">
          <lambert>
            <diffuse><color>0.55 0.6 0.5 1</color></diffuse>
          </lambert>
        </technique>
      </profile_COMMON>
    </effect>
  </library_effects>
  <library_materials>
    <material id="Ground" name="Ground">
      <instance_effect url="#Ground-fx"/>
    </material>
  </library_materials>
  <library_geometries>
    <geometry id="Grid-mesh" name="Grid">
      <mesh>
        <source id="Grid-mesh-positions">
          <float_array id="Grid-mesh-positions-array" count="{}">"##,
        verts * 3
    )?;
    for j in 0..side {
        let y = x_at(j);
        for i in 0..side {
            let x = x_at(i);
            fixed(w, x)?;
            w.write_all(b" ")?;
            fixed(w, y)?;
            w.write_all(b" ")?;
            fixed(w, height(x))?;
            w.write_all(if i + 1 < side { b" " } else { b"\n" })?;
        }
    }
    write!(
        w,
        r##"</float_array>
          <technique_common>
            <accessor source="#Grid-mesh-positions-array" count="{verts}" stride="3">
              <param name="X" type="float"/>
              <param name="Y" type="float"/>
              <param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <source id="Grid-mesh-normals">
          <float_array id="Grid-mesh-normals-array" count="{}">"##,
        side * 3
    )?;
    for i in 0..side {
        // Normal of z = h(x): (−h'(x), 0, 1), normalised.
        let x = x_at(i);
        let slope = 0.25 * std::f64::consts::TAU / 10.0 * (std::f64::consts::TAU * x / 10.0).cos();
        let len = (slope * slope + 1.0).sqrt();
        fixed(w, -slope / len)?;
        w.write_all(b" 0 ")?;
        fixed(w, 1.0 / len)?;
        w.write_all(b" ")?;
    }
    write!(
        w,
        r##"</float_array>
          <technique_common>
            <accessor source="#Grid-mesh-normals-array" count="{side}" stride="3">
              <param name="X" type="float"/>
              <param name="Y" type="float"/>
              <param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <source id="Grid-mesh-map-0">
          <float_array id="Grid-mesh-map-0-array" count="{}">"##,
        verts * 2
    )?;
    for j in 0..side {
        for i in 0..side {
            fixed(w, i as f64 / n as f64)?;
            w.write_all(b" ")?;
            fixed(w, j as f64 / n as f64)?;
            w.write_all(if i + 1 < side { b" " } else { b"\n" })?;
        }
    }
    write!(
        w,
        r##"</float_array>
          <technique_common>
            <accessor source="#Grid-mesh-map-0-array" count="{verts}" stride="2">
              <param name="S" type="float"/>
              <param name="T" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <vertices id="Grid-mesh-vertices">
          <input semantic="POSITION" source="#Grid-mesh-positions"/>
        </vertices>
        <polylist material="GroundSG" count="{}">
          <input semantic="VERTEX" source="#Grid-mesh-vertices" offset="0"/>
          <input semantic="NORMAL" source="#Grid-mesh-normals" offset="1"/>
          <input semantic="TEXCOORD" source="#Grid-mesh-map-0" offset="2" set="0"/>
          <vcount>"##,
        n * n
    )?;
    let row = b"4 ".repeat(n);
    for _ in 0..n {
        w.write_all(&row)?;
    }
    w.write_all(b"</vcount>\n          <p>")?;
    for j in 0..n {
        for i in 0..n {
            // Counter-clockwise seen from +Z (above): (i, j), (i+1, j), (i+1, j+1), (i, j+1).
            for (ci, cj) in [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)] {
                let v = (cj * side + ci) as u64;
                int(w, v)?;
                int(w, ci as u64)?;
                int(w, v)?;
            }
        }
        w.write_all(b"\n")?;
    }
    write!(
        w,
        r##"</p>
        </polylist>
      </mesh>
    </geometry>
  </library_geometries>
  <library_lights>
    <light id="Sun" name="Sun">
      <technique_common>
        <directional><color>0.9 0.88 0.8</color></directional>
      </technique_common>
    </light>
    <light id="Sky" name="Sky">
      <technique_common>
        <ambient><color>0.1 0.11 0.13</color></ambient>
      </technique_common>
    </light>
  </library_lights>
  <library_visual_scenes>
    <visual_scene id="Scene" name="Scene">
      <node id="Grid" name="Grid" type="NODE">
        <instance_geometry url="#Grid-mesh">
          <bind_material>
            <technique_common>
              <instance_material symbol="GroundSG" target="#Ground"/>
            </technique_common>
          </bind_material>
        </instance_geometry>
      </node>
      <node id="SunNode" name="SunNode" type="NODE">
        <rotate sid="rotationX">1 0 0 40</rotate>
        <instance_light url="#Sun"/>
      </node>
      <node id="SkyNode" name="SkyNode" type="NODE">
        <instance_light url="#Sky"/>
      </node>
    </visual_scene>
  </library_visual_scenes>
  <scene>
    <instance_visual_scene url="#Scene"/>
  </scene>
</COLLADA>
"##
    )?;
    Ok(())
}
