//! Writes the bundled sample scenes into `assets/` (or the folder given as the first argument),
//! with their textures, generated procedurally.
//!
//! ```text
//! cargo run --release -p shadelab-cooker --example make_assets [-- OUT_DIR]
//! ```
//!
//! The output is deterministic (no clock, no randomness): running it again gives the same bytes,
//! so the committed files in `assets/` can be checked against it. `assets/README.md` describes
//! the scenes.
//!
//! The documents are written the way real exporters write COLLADA 1.4.1 (FCollada, OpenCOLLADA,
//! Blender): `library_images` with relative URIs, effects with `newparam` surface/sampler2D,
//! `polylist` with `vcount` and one index stream per input, inputs sharing an offset,
//! `bind_material` with `bind_vertex_input`, normal maps in FCOLLADA and OpenCOLLADA `<extra>`
//! `<bump>` elements, `<lookat>` and transform stacks on nodes, and LINEAR animation samplers
//! targeting `node/sid.ANGLE` and `node/sid.Z`.
//!
//! - `showroom.dae` (Z_UP, so the cooker's axis conversion is exercised): a tiled floor and two
//!   brick walls with diffuse, specular and normal maps; a pedestal with a spinning star (concave
//!   caps); a bobbing glossy sphere on a disc (32-gon caps); a glass pane; ambient, directional,
//!   two point and one spot light; two cameras; two animation channels.
//! - `light_sweep.dae` (Y_UP): 49 instances of one box over a floor, two materials bound per
//!   instance, 64 small coloured point lights on a rig that rotates; two cameras.

use image::{Rgb, RgbImage};
use std::f32::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() {
    let out = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets"));
    if let Err(e) = run(&out) {
        eprintln!("make_assets: {e}");
        std::process::exit(1);
    }
}

/// Writes every texture and scene into `out` (also called by `tests/assets.rs`).
pub fn run(out: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let tex = out.join("textures");
    std::fs::create_dir_all(&tex)?;
    let textures: [(&str, RgbImage); 5] = [
        ("tiles_diffuse.png", tiles_diffuse()),
        ("tiles_normal.png", normal_map(256, 256, tiles_height)),
        ("tiles_specular.png", tiles_specular()),
        ("bricks_diffuse.png", bricks_diffuse()),
        ("bricks_normal.png", normal_map(256, 256, bricks_height)),
    ];
    for (name, img) in &textures {
        let path = tex.join(name);
        img.save(&path)?;
        println!(
            "wrote {} ({} bytes)",
            path.display(),
            std::fs::metadata(&path)?.len()
        );
    }
    for (name, text) in [
        ("showroom.dae", showroom()),
        ("light_sweep.dae", light_sweep()),
    ] {
        let path = out.join(name);
        std::fs::write(&path, text)?;
        println!(
            "wrote {} ({} bytes)",
            path.display(),
            std::fs::metadata(&path)?.len()
        );
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Textures
// ---------------------------------------------------------------------------------------------

/// A small integer hash (deterministic stand-in for randomness).
fn hash(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Hash to [0, 1).
fn unit(x: u32) -> f32 {
    (hash(x) >> 8) as f32 / (1u32 << 24) as f32
}

fn lerp3(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn rgb(c: [f32; 3]) -> Rgb<u8> {
    Rgb(c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
}

/// Tiles: 4 × 4 per texture of 256 px, 8 px grout. Distance (px) from the nearest grout line
/// centre, and the tile's index.
fn tile_at(x: u32, y: u32) -> (f32, u32) {
    let (tx, ty) = (x / 64, y / 64);
    let (fx, fy) = ((x % 64) as f32 + 0.5, (y % 64) as f32 + 0.5);
    let edge = fx.min(64.0 - fx).min(fy).min(64.0 - fy);
    (edge, ty * 4 + tx)
}

/// Height of the tile surface (1 on a tile, 0 in the grout, with a 6 px bevel).
fn tiles_height(x: u32, y: u32) -> f32 {
    let (edge, _) = tile_at(x % 256, y % 256);
    ((edge - 4.0) / 6.0).clamp(0.0, 1.0)
}

/// 512 px: twice the resolution of the normal and specular maps, same layout.
fn tiles_diffuse() -> RgbImage {
    let cream = [0.86, 0.80, 0.68];
    let terracotta = [0.66, 0.32, 0.20];
    let grout = [0.55, 0.54, 0.50];
    RgbImage::from_fn(512, 512, |x, y| {
        let (edge, tile) = tile_at(x / 2, y / 2);
        if edge < 4.0 {
            return rgb(grout);
        }
        let checker = (tile / 4 + tile % 4) % 2 == 0;
        let base = if checker { cream } else { terracotta };
        // Per-tile tint and a gentle diagonal streak, in blocks of 4 px so the PNG stays small.
        let tint = 0.9 + 0.1 * unit(tile + 17);
        let streak = 0.96 + 0.04 * (((x / 4 + y / 4) % 16) as f32 / 15.0);
        rgb(base.map(|c| c * tint * streak))
    })
}

fn tiles_specular() -> RgbImage {
    RgbImage::from_fn(256, 256, |x, y| {
        let (edge, tile) = tile_at(x, y);
        let v = if edge < 4.0 {
            0.04
        } else {
            0.45 + 0.2 * unit(tile + 91)
        };
        rgb([v; 3])
    })
}

/// Bricks: 64 × 32 px in running bond, 4 px mortar. Distance (px) to the mortar line, the
/// brick's index and the x (px) inside the brick.
fn brick_at(x: u32, y: u32) -> (f32, u32, f32) {
    let row = y / 32;
    let shift = if row % 2 == 1 { 32 } else { 0 };
    let xs = (x + shift) % 256;
    let col = xs / 64;
    let (fx, fy) = ((xs % 64) as f32 + 0.5, (y % 32) as f32 + 0.5);
    let edge = fx.min(64.0 - fx).min(fy).min(32.0 - fy);
    (edge, row * 8 + col, fx)
}

fn bricks_height(x: u32, y: u32) -> f32 {
    let (edge, brick, fx) = brick_at(x % 256, y % 256);
    // A slight per-brick tilt makes the normal map read as uneven bricks, not a flat grid.
    let tilt = (unit(brick + 5) - 0.5) * 0.02 * (fx - 32.0);
    ((edge - 2.0) / 4.0).clamp(0.0, 1.0) * (1.0 + tilt)
}

fn bricks_diffuse() -> RgbImage {
    let red = [0.55, 0.20, 0.13];
    let dark = [0.36, 0.14, 0.10];
    let mortar = [0.62, 0.60, 0.56];
    RgbImage::from_fn(256, 256, |x, y| {
        let (edge, brick, _) = brick_at(x, y);
        if edge < 2.0 {
            return rgb(mortar);
        }
        let base = lerp3(red, dark, unit(brick));
        let speck = if hash(x / 2 * 977 + y / 2 * 131).is_multiple_of(11) {
            0.85
        } else {
            1.0
        };
        rgb(base.map(|c| c * speck))
    })
}

/// A tangent-space normal map (OpenGL convention: +X right, +Y up in the image, i.e. towards
/// row 0) from a height function in pixels.
fn normal_map(w: u32, h: u32, height: fn(u32, u32) -> f32) -> RgbImage {
    let strength = 3.0;
    RgbImage::from_fn(w, h, |x, y| {
        let hl = height((x + w - 1) % w, y);
        let hr = height((x + 1) % w, y);
        let hu = height(x, (y + h - 1) % h);
        let hd = height(x, (y + 1) % h);
        let dx = (hr - hl) * 0.5 * strength;
        // Image rows grow downwards, tangent-space +Y grows upwards.
        let dy = (hu - hd) * 0.5 * strength;
        let n = [-dx, -dy, 1.0];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        rgb(n.map(|c| c / len * 0.5 + 0.5))
    })
}

// ---------------------------------------------------------------------------------------------
// Geometry
// ---------------------------------------------------------------------------------------------

type V3 = [f32; 3];

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn mul(a: V3, s: f32) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn normalize(a: V3) -> V3 {
    let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    mul(a, 1.0 / l)
}

/// A mesh as exporters hold it: separate position, normal and UV arrays, and polygons whose
/// corners index each array separately.
#[derive(Default)]
struct Mesh {
    positions: Vec<V3>,
    normals: Vec<V3>,
    uvs: Vec<[f32; 2]>,
    /// Corners: (position, normal, uv) indices. Counter-clockwise seen from the front.
    polygons: Vec<Vec<(usize, usize, usize)>>,
}

impl Mesh {
    fn pos(&mut self, p: V3) -> usize {
        self.positions.push(p);
        self.positions.len() - 1
    }
    fn nrm(&mut self, n: V3) -> usize {
        // Exporters deduplicate normals; so do we (exact match).
        if let Some(i) = self.normals.iter().position(|m| *m == n) {
            return i;
        }
        self.normals.push(n);
        self.normals.len() - 1
    }
    fn uv(&mut self, uv: [f32; 2]) -> usize {
        if let Some(i) = self.uvs.iter().position(|m| *m == uv) {
            return i;
        }
        self.uvs.push(uv);
        self.uvs.len() - 1
    }

    /// A grid of `nu × nv` quads spanning `du` and `dv` from `origin`; the front face is on the
    /// side of `du × dv`. UVs are `uv0 + (s, t) * uv_size` over the grid.
    fn grid(&mut self, origin: V3, du: V3, dv: V3, nu: usize, nv: usize, uv_size: [f32; 2]) {
        let n = self.nrm(normalize(cross(du, dv)));
        let base = self.positions.len();
        let mut uv_index = Vec::new();
        for j in 0..=nv {
            for i in 0..=nu {
                let (s, t) = (i as f32 / nu as f32, j as f32 / nv as f32);
                self.pos(add(origin, add(mul(du, s), mul(dv, t))));
                uv_index.push(self.uv([s * uv_size[0], t * uv_size[1]]));
            }
        }
        let at = |i: usize, j: usize| (base + j * (nu + 1) + i, n, uv_index[j * (nu + 1) + i]);
        for j in 0..nv {
            for i in 0..nu {
                self.polygons
                    .push(vec![at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
    }

    /// A box centred at `c` with half-extents `h`, one normal per face, UVs 0–1 per face.
    fn cuboid(&mut self, c: V3, h: V3) {
        let x = [h[0], 0.0, 0.0];
        let y = [0.0, h[1], 0.0];
        let z = [0.0, 0.0, h[2]];
        let neg = |v: V3| mul(v, -1.0);
        // (face centre offset, du, dv) with du × dv pointing outwards.
        let faces = [
            (x, y, z),
            (neg(x), neg(y), z),
            (y, neg(x), z),
            (neg(y), x, z),
            (z, x, y),
            (neg(z), neg(x), y),
        ];
        for (off, du, dv) in faces {
            let centre = add(c, off);
            let origin = sub(sub(centre, du), dv);
            self.grid(origin, mul(du, 2.0), mul(dv, 2.0), 1, 1, [1.0, 1.0]);
        }
    }

    /// A prism along `axis` (unit, through `c`) of the closed outline `outline` (2D points in
    /// the plane spanned by `e1`, `e2`, counter-clockwise about `e1 × e2 = axis`), `depth` long.
    /// Caps are single polygons (convex or concave, as the outline is); sides are quads.
    fn prism(&mut self, c: V3, e1: V3, e2: V3, outline: &[[f32; 2]], depth: f32) {
        let axis = normalize(cross(e1, e2));
        let at = |p: [f32; 2], side: f32| {
            add(
                add(c, add(mul(e1, p[0]), mul(e2, p[1]))),
                mul(axis, side * depth * 0.5),
            )
        };
        let n = outline.len();
        let (lo, hi) = outline.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| {
            (lo.min(p[0]).min(p[1]), hi.max(p[0]).max(p[1]))
        });
        let to_uv = |p: [f32; 2]| [(p[0] - lo) / (hi - lo), (p[1] - lo) / (hi - lo)];
        // Front cap (+axis), counter-clockwise; back cap reversed.
        let front: Vec<usize> = outline.iter().map(|p| self.pos(at(*p, 1.0))).collect();
        let back: Vec<usize> = outline.iter().map(|p| self.pos(at(*p, -1.0))).collect();
        let nf = self.nrm(axis);
        let nb = self.nrm(mul(axis, -1.0));
        let cap_f: Vec<_> = (0..n)
            .map(|i| (front[i], nf, self.uv(to_uv(outline[i]))))
            .collect();
        let cap_b: Vec<_> = (0..n)
            .rev()
            .map(|i| (back[i], nb, self.uv(to_uv(outline[i]))))
            .collect();
        self.polygons.push(cap_f);
        self.polygons.push(cap_b);
        let mut along = 0.0;
        let perimeter: f32 = (0..n)
            .map(|i| {
                let (a, b) = (outline[i], outline[(i + 1) % n]);
                ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
            })
            .sum();
        for i in 0..n {
            let j = (i + 1) % n;
            let (a, b) = (outline[i], outline[j]);
            let edge = sub(at(b, 1.0), at(a, 1.0));
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            // Outward normal of the side: edge × axis (outline is counter-clockwise).
            let ns = self.nrm(normalize(cross(edge, axis)));
            let (u0, u1) = (along / perimeter, (along + len) / perimeter);
            along += len;
            let uvs = [
                self.uv([u0, 0.0]),
                self.uv([u1, 0.0]),
                self.uv([u1, 1.0]),
                self.uv([u0, 1.0]),
            ];
            self.polygons.push(vec![
                (back[i], ns, uvs[0]),
                (back[j], ns, uvs[1]),
                (front[j], ns, uvs[2]),
                (front[i], ns, uvs[3]),
            ]);
        }
    }
}

/// A UV sphere as triangles with smooth normals: one index per corner (position and normal share
/// the index, as exporters write inputs that share an offset).
struct Sphere {
    positions: Vec<V3>,
    normals: Vec<V3>,
    triangles: Vec<[usize; 3]>,
}

/// A sphere of radius `r` around the origin with `seg` segments around the pole axis `up`
/// (+Z here) and `rings` rings.
fn sphere(r: f32, seg: usize, rings: usize) -> Sphere {
    let mut s = Sphere {
        positions: Vec::new(),
        normals: Vec::new(),
        triangles: Vec::new(),
    };
    // Poles are single vertices.
    s.positions.push([0.0, 0.0, r]);
    s.normals.push([0.0, 0.0, 1.0]);
    for ring in 1..rings {
        let theta = PI * ring as f32 / rings as f32;
        for k in 0..seg {
            let phi = 2.0 * PI * k as f32 / seg as f32;
            let n = [
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ];
            s.positions.push(mul(n, r));
            s.normals.push(n);
        }
    }
    s.positions.push([0.0, 0.0, -r]);
    s.normals.push([0.0, 0.0, -1.0]);
    let south = s.positions.len() - 1;
    let ring_at = |ring: usize, k: usize| 1 + (ring - 1) * seg + k % seg;
    for k in 0..seg {
        s.triangles.push([0, ring_at(1, k), ring_at(1, k + 1)]);
    }
    for ring in 1..rings - 1 {
        for k in 0..seg {
            let (a, b) = (ring_at(ring, k), ring_at(ring, k + 1));
            let (c, d) = (ring_at(ring + 1, k), ring_at(ring + 1, k + 1));
            s.triangles.push([a, c, d]);
            s.triangles.push([a, d, b]);
        }
    }
    for k in 0..seg {
        s.triangles
            .push([south, ring_at(rings - 1, k + 1), ring_at(rings - 1, k)]);
    }
    s
}

fn star_outline(points: usize, outer: f32, inner: f32) -> Vec<[f32; 2]> {
    (0..points * 2)
        .map(|i| {
            let a = PI / 2.0 + PI * i as f32 / points as f32;
            let r = if i % 2 == 0 { outer } else { inner };
            [r * a.cos(), r * a.sin()]
        })
        .collect()
}

fn circle_outline(n: usize, r: f32) -> Vec<[f32; 2]> {
    (0..n)
        .map(|i| {
            let a = 2.0 * PI * i as f32 / n as f32;
            [r * a.cos(), r * a.sin()]
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// COLLADA text
// ---------------------------------------------------------------------------------------------

/// A float as exporters print it: at most 6 decimals, no trailing zeros, no "-0".
fn f(x: f32) -> String {
    let s = format!("{:.6}", x);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    match s {
        "-0" | "" => "0".to_string(),
        _ => s.to_string(),
    }
}

fn join<T>(items: impl IntoIterator<Item = T>, fmt: impl Fn(T) -> String) -> String {
    let v: Vec<String> = items.into_iter().map(fmt).collect();
    v.join(" ")
}

fn floats(v: &[f32]) -> String {
    join(v.iter().copied(), f)
}

fn header(out: &mut String, up_axis: &str, title: &str) {
    let _ = write!(
        out,
        r#"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset>
    <contributor>
      <author>shadelab</author>
      <authoring_tool>shadelab make_assets (cooker/examples/make_assets.rs)</authoring_tool>
      <comments>{title}</comments>
    </contributor>
    <created>2024-01-01T00:00:00Z</created>
    <modified>2024-01-01T00:00:00Z</modified>
    <unit name="meter" meter="1"/>
    <up_axis>{up_axis}</up_axis>
  </asset>
"#
    );
}

/// A `<source>` with a float array and an accessor of the given params.
fn source(out: &mut String, id: &str, values: &[f32], params: &[&str]) {
    let stride = params.len();
    let _ = writeln!(out, r#"      <source id="{id}">"#);
    let _ = writeln!(
        out,
        r#"        <float_array id="{id}-array" count="{}">{}</float_array>"#,
        values.len(),
        floats(values)
    );
    let _ = writeln!(out, "        <technique_common>");
    let _ = writeln!(
        out,
        r##"          <accessor source="#{id}-array" count="{}" stride="{stride}">"##,
        values.len() / stride
    );
    for p in params {
        let _ = writeln!(out, r#"            <param name="{p}" type="float"/>"#);
    }
    let _ = writeln!(out, "          </accessor>");
    let _ = writeln!(out, "        </technique_common>");
    let _ = writeln!(out, "      </source>");
}

/// A `<geometry>` with one `<polylist>` of material `symbol`, as OpenCOLLADA and Blender write
/// it: VERTEX, NORMAL and TEXCOORD at offsets 0, 1, 2, each with its own index stream.
fn polylist_geometry(out: &mut String, id: &str, mesh: &Mesh, symbol: &str) {
    let _ = writeln!(out, r#"    <geometry id="{id}" name="{id}">"#);
    let _ = writeln!(out, "      <mesh>");
    let flat = |v: &[V3]| v.iter().flatten().copied().collect::<Vec<f32>>();
    source(
        out,
        &format!("{id}-positions"),
        &flat(&mesh.positions),
        &["X", "Y", "Z"],
    );
    source(
        out,
        &format!("{id}-normals"),
        &flat(&mesh.normals),
        &["X", "Y", "Z"],
    );
    let uvs: Vec<f32> = mesh.uvs.iter().flatten().copied().collect();
    source(out, &format!("{id}-map-0"), &uvs, &["S", "T"]);
    let _ = writeln!(out, r#"      <vertices id="{id}-vertices">"#);
    let _ = writeln!(
        out,
        r##"        <input semantic="POSITION" source="#{id}-positions"/>"##
    );
    let _ = writeln!(out, "      </vertices>");
    {
        let polygons = &mesh.polygons;
        let _ = writeln!(
            out,
            r#"      <polylist material="{symbol}" count="{}">"#,
            polygons.len()
        );
        let _ = writeln!(
            out,
            r##"        <input semantic="VERTEX" source="#{id}-vertices" offset="0"/>"##
        );
        let _ = writeln!(
            out,
            r##"        <input semantic="NORMAL" source="#{id}-normals" offset="1"/>"##
        );
        let _ = writeln!(
            out,
            r##"        <input semantic="TEXCOORD" source="#{id}-map-0" offset="2" set="0"/>"##
        );
        let _ = writeln!(
            out,
            "        <vcount>{}</vcount>",
            join(polygons.iter(), |p| p.len().to_string())
        );
        let p = join(polygons.iter().flatten(), |(a, b, c)| {
            format!("{a} {b} {c}")
        });
        let _ = writeln!(out, "        <p>{p}</p>");
        let _ = writeln!(out, "      </polylist>");
    }
    let _ = writeln!(out, "      </mesh>");
    let _ = writeln!(out, "    </geometry>");
}

/// An image in `library_images`.
fn image(out: &mut String, id: &str, uri: &str) {
    let _ = writeln!(out, r#"    <image id="{id}" name="{id}">"#);
    let _ = writeln!(out, "      <init_from>{uri}</init_from>");
    let _ = writeln!(out, "    </image>");
}

/// The surface/sampler2D pair of `newparam`s for an image, named `<image>-surface` and
/// `<image>-sampler` as FCollada names them.
fn sampler_params(out: &mut String, image: &str) {
    let _ = write!(
        out,
        r#"        <newparam sid="{image}-surface">
          <surface type="2D">
            <init_from>{image}</init_from>
            <format>A8R8G8B8</format>
          </surface>
        </newparam>
        <newparam sid="{image}-sampler">
          <sampler2D>
            <source>{image}-surface</source>
            <wrap_s>WRAP</wrap_s>
            <wrap_t>WRAP</wrap_t>
            <minfilter>LINEAR_MIPMAP_LINEAR</minfilter>
            <magfilter>LINEAR</magfilter>
          </sampler2D>
        </newparam>
"#
    );
}

enum Value<'a> {
    Color([f32; 4]),
    Texture(&'a str),
}

fn value(v: &Value) -> String {
    match v {
        Value::Color(c) => format!("<color>{}</color>", floats(c)),
        Value::Texture(image) => {
            format!(r#"<texture texture="{image}-sampler" texcoord="CHANNEL1"/>"#)
        }
    }
}

/// Where a normal map is declared (both are read by the cooker's extension path).
#[derive(Clone, Copy)]
enum Bump<'a> {
    None,
    /// `<technique profile="FCOLLADA"><bump bumptype="NORMALMAP">` (ColladaMaya, ColladaMax).
    Fcollada(&'a str),
    /// `<technique profile="OpenCOLLADA3dsMax"><bump>` (OpenCOLLADA for 3ds Max).
    OpenCollada(&'a str),
}

struct Effect<'a> {
    id: &'a str,
    /// "lambert", "phong" or "blinn".
    model: &'a str,
    diffuse: Value<'a>,
    specular: Option<Value<'a>>,
    shininess: f32,
    bump: Bump<'a>,
    /// `<transparent opaque="A_ONE">` colour alpha (1 = opaque).
    alpha: f32,
}

fn effect(out: &mut String, e: &Effect) {
    let _ = writeln!(out, r#"    <effect id="{}-fx">"#, e.id);
    let _ = writeln!(out, "      <profile_COMMON>");
    let mut images: Vec<&str> = Vec::new();
    for v in [Some(&e.diffuse), e.specular.as_ref()]
        .into_iter()
        .flatten()
    {
        if let Value::Texture(i) = v {
            images.push(i);
        }
    }
    if let Bump::Fcollada(i) | Bump::OpenCollada(i) = e.bump {
        images.push(i);
    }
    for i in images {
        sampler_params(out, i);
    }
    let _ = writeln!(out, r#"        <technique sid="common">"#);
    let _ = writeln!(out, "          <{}>", e.model);
    let _ = writeln!(
        out,
        "            <emission><color>0 0 0 1</color></emission>"
    );
    let _ = writeln!(out, "            <ambient><color>0 0 0 1</color></ambient>");
    let _ = writeln!(out, "            <diffuse>{}</diffuse>", value(&e.diffuse));
    if e.model != "lambert" {
        if let Some(s) = &e.specular {
            let _ = writeln!(out, "            <specular>{}</specular>", value(s));
        }
        let _ = writeln!(
            out,
            "            <shininess><float>{}</float></shininess>",
            f(e.shininess)
        );
    }
    let _ = writeln!(
        out,
        "            <reflective><color>0 0 0 1</color></reflective>"
    );
    let _ = writeln!(
        out,
        "            <reflectivity><float>0</float></reflectivity>"
    );
    let _ = writeln!(
        out,
        r#"            <transparent opaque="A_ONE"><color>1 1 1 {}</color></transparent>"#,
        f(e.alpha)
    );
    let _ = writeln!(
        out,
        "            <transparency><float>1</float></transparency>"
    );
    let _ = writeln!(out, "          </{}>", e.model);
    match e.bump {
        Bump::None => {}
        Bump::Fcollada(i) => {
            let _ = write!(
                out,
                r#"          <extra>
            <technique profile="FCOLLADA">
              <bump bumptype="NORMALMAP">
                <texture texture="{i}-sampler" texcoord="CHANNEL1"/>
              </bump>
            </technique>
          </extra>
"#
            );
        }
        Bump::OpenCollada(i) => {
            let _ = write!(
                out,
                r#"          <extra>
            <technique profile="OpenCOLLADA3dsMax">
              <bump>
                <texture texture="{i}-sampler" texcoord="CHANNEL1"/>
              </bump>
            </technique>
          </extra>
"#
            );
        }
    }
    let _ = writeln!(out, "        </technique>");
    let _ = writeln!(out, "      </profile_COMMON>");
    let _ = writeln!(out, "    </effect>");
}

fn materials(out: &mut String, ids: &[&str]) {
    let _ = writeln!(out, "  <library_materials>");
    for id in ids {
        let _ = writeln!(out, r#"    <material id="{id}" name="{id}">"#);
        let _ = writeln!(out, r##"      <instance_effect url="#{id}-fx"/>"##);
        let _ = writeln!(out, "    </material>");
    }
    let _ = writeln!(out, "  </library_materials>");
}

/// `<light>` with a point or spot `technique_common`.
struct Light<'a> {
    id: &'a str,
    /// "ambient", "directional", "point" or "spot".
    kind: &'a str,
    color: [f32; 3],
    /// constant, linear, quadratic (point and spot).
    attenuation: [f32; 3],
    /// falloff_angle (full cone, degrees) and falloff_exponent (spot).
    cone: [f32; 2],
}

fn light(out: &mut String, l: &Light) {
    let _ = writeln!(out, r#"    <light id="{}" name="{}">"#, l.id, l.id);
    let _ = writeln!(out, "      <technique_common>");
    let _ = writeln!(out, "        <{}>", l.kind);
    let _ = writeln!(out, "          <color>{}</color>", floats(&l.color));
    if l.kind == "point" || l.kind == "spot" {
        let [c, lin, q] = l.attenuation;
        let _ = writeln!(
            out,
            "          <constant_attenuation>{}</constant_attenuation>",
            f(c)
        );
        let _ = writeln!(
            out,
            "          <linear_attenuation>{}</linear_attenuation>",
            f(lin)
        );
        let _ = writeln!(
            out,
            "          <quadratic_attenuation>{}</quadratic_attenuation>",
            f(q)
        );
    }
    if l.kind == "spot" {
        let _ = writeln!(
            out,
            "          <falloff_angle>{}</falloff_angle>",
            f(l.cone[0])
        );
        let _ = writeln!(
            out,
            "          <falloff_exponent>{}</falloff_exponent>",
            f(l.cone[1])
        );
    }
    let _ = writeln!(out, "        </{}>", l.kind);
    let _ = writeln!(out, "      </technique_common>");
    let _ = writeln!(out, "    </light>");
}

/// A perspective camera with either `yfov` or `xfov` + `aspect_ratio`.
fn camera(out: &mut String, id: &str, fov: &str, aspect: f32, znear: f32, zfar: f32) {
    let _ = write!(
        out,
        r#"    <camera id="{id}" name="{id}">
      <optics>
        <technique_common>
          <perspective>
            {fov}
            <aspect_ratio>{}</aspect_ratio>
            <znear>{}</znear>
            <zfar>{}</zfar>
          </perspective>
        </technique_common>
      </optics>
    </camera>
"#,
        f(aspect),
        f(znear),
        f(zfar)
    );
}

/// An `<animation>` with a LINEAR sampler of one float output, targeting `target`.
fn animation(out: &mut String, id: &str, target: &str, param: &str, times: &[f32], values: &[f32]) {
    let n = times.len();
    let _ = write!(
        out,
        r##"    <animation id="{id}">
      <source id="{id}-input">
        <float_array id="{id}-input-array" count="{n}">{}</float_array>
        <technique_common>
          <accessor source="#{id}-input-array" count="{n}" stride="1">
            <param name="TIME" type="float"/>
          </accessor>
        </technique_common>
      </source>
      <source id="{id}-output">
        <float_array id="{id}-output-array" count="{n}">{}</float_array>
        <technique_common>
          <accessor source="#{id}-output-array" count="{n}" stride="1">
            <param name="{param}" type="float"/>
          </accessor>
        </technique_common>
      </source>
      <source id="{id}-interpolation">
        <Name_array id="{id}-interpolation-array" count="{n}">{}</Name_array>
        <technique_common>
          <accessor source="#{id}-interpolation-array" count="{n}" stride="1">
            <param name="INTERPOLATION" type="name"/>
          </accessor>
        </technique_common>
      </source>
      <sampler id="{id}-sampler">
        <input semantic="INPUT" source="#{id}-input"/>
        <input semantic="OUTPUT" source="#{id}-output"/>
        <input semantic="INTERPOLATION" source="#{id}-interpolation"/>
      </sampler>
      <channel source="#{id}-sampler" target="{target}"/>
    </animation>
"##,
        floats(times),
        floats(values),
        vec!["LINEAR"; n].join(" ")
    );
}

/// `<instance_geometry>` with one `<instance_material>` per (symbol, material); textured
/// materials bind CHANNEL1 to TEXCOORD set 0.
fn instance_geometry(out: &mut String, indent: &str, url: &str, bindings: &[(&str, &str, bool)]) {
    let _ = writeln!(out, r##"{indent}<instance_geometry url="#{url}">"##);
    let _ = writeln!(out, "{indent}  <bind_material>");
    let _ = writeln!(out, "{indent}    <technique_common>");
    for (symbol, target, textured) in bindings {
        if *textured {
            let _ = writeln!(
                out,
                r##"{indent}      <instance_material symbol="{symbol}" target="#{target}">"##
            );
            let _ = writeln!(
                out,
                r#"{indent}        <bind_vertex_input semantic="CHANNEL1" input_semantic="TEXCOORD" input_set="0"/>"#
            );
            let _ = writeln!(out, "{indent}      </instance_material>");
        } else {
            let _ = writeln!(
                out,
                r##"{indent}      <instance_material symbol="{symbol}" target="#{target}"/>"##
            );
        }
    }
    let _ = writeln!(out, "{indent}    </technique_common>");
    let _ = writeln!(out, "{indent}  </bind_material>");
    let _ = writeln!(out, "{indent}</instance_geometry>");
}

// ---------------------------------------------------------------------------------------------
// showroom.dae
// ---------------------------------------------------------------------------------------------

/// The textured, normal-mapped, animated scene. Z_UP, metres: the floor is z = 0.
fn showroom() -> String {
    let mut out = String::new();
    header(
        &mut out,
        "Z_UP",
        "showroom: textures, normal maps, specular maps, all light kinds, two cameras, animation",
    );

    out += "  <library_images>\n";
    image(&mut out, "tiles_diffuse", "textures/tiles_diffuse.png");
    image(&mut out, "tiles_normal", "textures/tiles_normal.png");
    image(&mut out, "tiles_specular", "textures/tiles_specular.png");
    image(&mut out, "bricks_diffuse", "./textures/bricks_diffuse.png");
    image(&mut out, "bricks_normal", "./textures/bricks_normal.png");
    out += "  </library_images>\n";

    out += "  <library_effects>\n";
    let effects = [
        Effect {
            id: "Tiles",
            model: "phong",
            diffuse: Value::Texture("tiles_diffuse"),
            specular: Some(Value::Texture("tiles_specular")),
            shininess: 40.0,
            bump: Bump::Fcollada("tiles_normal"),
            alpha: 1.0,
        },
        Effect {
            id: "Bricks",
            model: "blinn",
            diffuse: Value::Texture("bricks_diffuse"),
            specular: Some(Value::Color([0.08, 0.08, 0.08, 1.0])),
            shininess: 12.0,
            bump: Bump::OpenCollada("bricks_normal"),
            alpha: 1.0,
        },
        Effect {
            id: "Stone",
            model: "lambert",
            diffuse: Value::Color([0.62, 0.6, 0.56, 1.0]),
            specular: None,
            shininess: 0.0,
            bump: Bump::None,
            alpha: 1.0,
        },
        Effect {
            id: "Brass",
            model: "blinn",
            diffuse: Value::Color([0.45, 0.32, 0.1, 1.0]),
            specular: Some(Value::Color([0.9, 0.78, 0.45, 1.0])),
            shininess: 60.0,
            bump: Bump::None,
            alpha: 1.0,
        },
        Effect {
            id: "RedGloss",
            model: "phong",
            diffuse: Value::Color([0.6, 0.05, 0.04, 1.0]),
            specular: Some(Value::Color([0.8, 0.8, 0.8, 1.0])),
            shininess: 80.0,
            bump: Bump::None,
            alpha: 1.0,
        },
        Effect {
            id: "Glass",
            model: "phong",
            diffuse: Value::Color([0.55, 0.7, 0.75, 1.0]),
            specular: Some(Value::Color([1.0, 1.0, 1.0, 1.0])),
            shininess: 120.0,
            bump: Bump::None,
            alpha: 0.3,
        },
    ];
    for e in &effects {
        effect(&mut out, e);
    }
    out += "  </library_effects>\n";
    materials(&mut out, &effects.map(|e| e.id));

    out += "  <library_geometries>\n";
    // Floor: 12 × 12 m in 6 × 6 quads, the tile texture repeating every 2 m.
    let mut floor = Mesh::default();
    floor.grid(
        [-6.0, -6.0, 0.0],
        [12.0, 0.0, 0.0],
        [0.0, 12.0, 0.0],
        6,
        6,
        [6.0, 6.0],
    );
    polylist_geometry(&mut out, "Floor-mesh", &floor, "TilesSG");
    // Walls: back (y = 6, facing −y) and left (x = −6, facing +x), 4 m high.
    let mut walls = Mesh::default();
    walls.grid(
        [-6.0, 6.0, 0.0],
        [12.0, 0.0, 0.0],
        [0.0, 0.0, 4.0],
        6,
        2,
        [6.0, 2.0],
    );
    walls.grid(
        [-6.0, -6.0, 0.0],
        [0.0, 12.0, 0.0],
        [0.0, 0.0, 4.0],
        6,
        2,
        [6.0, 2.0],
    );
    polylist_geometry(&mut out, "Walls-mesh", &walls, "BricksSG");
    // Pedestal: 1.2 × 1.2 × 1 m box, standing on the floor.
    let mut pedestal = Mesh::default();
    pedestal.cuboid([0.0, 0.0, 0.5], [0.6, 0.6, 0.5]);
    polylist_geometry(&mut out, "Pedestal-mesh", &pedestal, "StoneSG");
    // Star: upright five-pointed star (concave 10-gon caps) facing ±y, centred on its node.
    let mut star = Mesh::default();
    star.prism(
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        &star_outline(5, 0.7, 0.3),
        0.2,
    );
    // e1 × e2 = x × z = −y: the front cap faces −y, towards the main camera.
    polylist_geometry(&mut out, "Star-mesh", &star, "BrassSG");
    // Disc: r = 1 m, 0.2 m high, 32-gon caps (convex polygons with many corners).
    let mut disc = Mesh::default();
    disc.prism(
        [0.0, 0.0, 0.1],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        &circle_outline(32, 1.0),
        0.2,
    );
    polylist_geometry(&mut out, "Disc-mesh", &disc, "StoneSG");
    // Glass pane: 1.6 × 0.04 × 1.8 m.
    let mut pane = Mesh::default();
    pane.cuboid([0.0, 0.0, 0.9], [0.8, 0.02, 0.9]);
    polylist_geometry(&mut out, "Pane-mesh", &pane, "GlassSG");
    // Sphere: r = 0.6 m, as <triangles> whose VERTEX and NORMAL inputs share offset 0.
    let s = sphere(0.6, 32, 16);
    out += "    <geometry id=\"Sphere-mesh\" name=\"Sphere-mesh\">\n      <mesh>\n";
    let flat = |v: &[V3]| v.iter().flatten().copied().collect::<Vec<f32>>();
    source(
        &mut out,
        "Sphere-mesh-positions",
        &flat(&s.positions),
        &["X", "Y", "Z"],
    );
    source(
        &mut out,
        "Sphere-mesh-normals",
        &flat(&s.normals),
        &["X", "Y", "Z"],
    );
    let _ = write!(
        out,
        r##"      <vertices id="Sphere-mesh-vertices">
        <input semantic="POSITION" source="#Sphere-mesh-positions"/>
      </vertices>
      <triangles material="RedGlossSG" count="{}">
        <input semantic="VERTEX" source="#Sphere-mesh-vertices" offset="0"/>
        <input semantic="NORMAL" source="#Sphere-mesh-normals" offset="0"/>
        <p>{}</p>
      </triangles>
      </mesh>
    </geometry>
"##,
        s.triangles.len(),
        join(s.triangles.iter().flatten(), |i| i.to_string())
    );
    out += "  </library_geometries>\n";

    out += "  <library_lights>\n";
    let lights = [
        Light {
            id: "Ambient",
            kind: "ambient",
            color: [0.05, 0.05, 0.06],
            attenuation: [1.0, 0.0, 0.0],
            cone: [0.0, 0.0],
        },
        Light {
            id: "Sun",
            kind: "directional",
            color: [0.22, 0.21, 0.19],
            attenuation: [1.0, 0.0, 0.0],
            cone: [0.0, 0.0],
        },
        Light {
            id: "WarmLamp",
            kind: "point",
            color: [2.4, 2.0, 1.5],
            attenuation: [1.0, 0.0, 0.25],
            cone: [0.0, 0.0],
        },
        Light {
            id: "CoolLamp",
            kind: "point",
            color: [0.8, 1.2, 2.0],
            attenuation: [1.0, 0.2, 0.1],
            cone: [0.0, 0.0],
        },
        Light {
            id: "Spot",
            kind: "spot",
            color: [6.0, 6.0, 5.5],
            attenuation: [1.0, 0.0, 0.15],
            cone: [35.0, 2.0],
        },
    ];
    for l in &lights {
        light(&mut out, l);
    }
    out += "  </library_lights>\n";

    out += "  <library_cameras>\n";
    camera(
        &mut out,
        "MainCamera",
        "<yfov>45</yfov>",
        1.777778,
        0.1,
        200.0,
    );
    camera(&mut out, "TopCamera", "<xfov>70</xfov>", 1.5, 0.1, 200.0);
    out += "  </library_cameras>\n";

    out += "  <library_animations>\n";
    // The star turns once every 4 s about the vertical (source Z) axis.
    animation(
        &mut out,
        "Star-rotationZ",
        "Star/rotationZ.ANGLE",
        "ANGLE",
        &[0.0, 1.0, 2.0, 3.0, 4.0],
        &[0.0, 90.0, 180.0, 270.0, 360.0],
    );
    // The sphere bobs 0.3 m every 2 s.
    animation(
        &mut out,
        "Sphere-location.Z",
        "Sphere/location.Z",
        "Z",
        &[0.0, 1.0, 2.0],
        &[0.8, 1.1, 0.8],
    );
    out += "  </library_animations>\n";

    out += r#"  <library_visual_scenes>
    <visual_scene id="Scene" name="Scene">
"#;
    let node_geo = |out: &mut String,
                    id: &str,
                    transforms: &str,
                    url: &str,
                    symbol: &str,
                    target: &str,
                    textured: bool| {
        let _ = writeln!(out, r#"      <node id="{id}" name="{id}" type="NODE">"#);
        out.push_str(transforms);
        instance_geometry(out, "        ", url, &[(symbol, target, textured)]);
        let _ = writeln!(out, "      </node>");
    };
    node_geo(
        &mut out,
        "Floor",
        "",
        "Floor-mesh",
        "TilesSG",
        "Tiles",
        true,
    );
    node_geo(
        &mut out,
        "Walls",
        "",
        "Walls-mesh",
        "BricksSG",
        "Bricks",
        true,
    );
    // The pedestal carries the star as a child node.
    out += r#"      <node id="Pedestal" name="Pedestal" type="NODE">
        <translate sid="location">0 0.5 0</translate>
"#;
    instance_geometry(
        &mut out,
        "        ",
        "Pedestal-mesh",
        &[("StoneSG", "Stone", false)],
    );
    out += r#"        <node id="Star" name="Star" type="NODE">
          <translate sid="location">0 0 1.8</translate>
          <rotate sid="rotationZ">0 0 1 0</rotate>
"#;
    instance_geometry(
        &mut out,
        "          ",
        "Star-mesh",
        &[("BrassSG", "Brass", false)],
    );
    out += "        </node>\n      </node>\n";
    node_geo(
        &mut out,
        "Disc",
        "        <translate sid=\"location\">-2.6 -1.6 0</translate>\n",
        "Disc-mesh",
        "StoneSG",
        "Stone",
        false,
    );
    node_geo(
        &mut out,
        "Sphere",
        "        <translate sid=\"location\">-2.6 -1.6 0.8</translate>\n",
        "Sphere-mesh",
        "RedGlossSG",
        "RedGloss",
        false,
    );
    node_geo(
        &mut out,
        "Pane",
        "        <translate sid=\"location\">2.9 -1.4 0</translate>\n        <rotate sid=\"rotationZ\">0 0 1 30</rotate>\n",
        "Pane-mesh",
        "GlassSG",
        "Glass",
        false,
    );
    out += r##"      <node id="AmbientLight" name="AmbientLight" type="NODE">
        <instance_light url="#Ambient"/>
      </node>
      <node id="SunLight" name="SunLight" type="NODE">
        <rotate sid="rotationZ">0 0 1 20</rotate>
        <rotate sid="rotationX">1 0 0 35</rotate>
        <instance_light url="#Sun"/>
      </node>
      <node id="WarmLampNode" name="WarmLampNode" type="NODE">
        <translate sid="location">-3 -2.5 3</translate>
        <instance_light url="#WarmLamp"/>
      </node>
      <node id="CoolLampNode" name="CoolLampNode" type="NODE">
        <translate sid="location">3.5 2.5 2.5</translate>
        <instance_light url="#CoolLamp"/>
      </node>
      <node id="SpotNode" name="SpotNode" type="NODE">
        <translate sid="location">0 -3 5</translate>
        <rotate sid="rotationX">1 0 0 45</rotate>
        <instance_light url="#Spot"/>
      </node>
      <node id="MainCameraNode" name="MainCameraNode" type="NODE">
        <lookat sid="lookat">7.5 -8.5 4.8  0 0.5 1.2  0 0 1</lookat>
        <instance_camera url="#MainCamera"/>
      </node>
      <node id="TopCameraNode" name="TopCameraNode" type="NODE">
        <translate sid="location">0 -7 11</translate>
        <rotate sid="rotationX">1 0 0 35</rotate>
        <instance_camera url="#TopCamera"/>
      </node>
    </visual_scene>
  </library_visual_scenes>
  <scene>
    <instance_visual_scene url="#Scene"/>
  </scene>
</COLLADA>
"##;
    out
}

// ---------------------------------------------------------------------------------------------
// light_sweep.dae
// ---------------------------------------------------------------------------------------------

/// Many small point lights over a field of boxes. Y_UP, metres: the floor is y = 0.
fn light_sweep() -> String {
    let mut out = String::new();
    header(
        &mut out,
        "Y_UP",
        "light_sweep: 49 box instances, 64 small point lights on a rotating rig",
    );
    out += "  <library_effects>\n";
    let effects = [
        Effect {
            id: "Matte",
            model: "lambert",
            diffuse: Value::Color([0.5, 0.5, 0.5, 1.0]),
            specular: None,
            shininess: 0.0,
            bump: Bump::None,
            alpha: 1.0,
        },
        Effect {
            id: "WhiteBlinn",
            model: "blinn",
            diffuse: Value::Color([0.8, 0.8, 0.78, 1.0]),
            specular: Some(Value::Color([0.5, 0.5, 0.5, 1.0])),
            shininess: 30.0,
            bump: Bump::None,
            alpha: 1.0,
        },
        Effect {
            id: "BlueBlinn",
            model: "blinn",
            diffuse: Value::Color([0.22, 0.32, 0.75, 1.0]),
            specular: Some(Value::Color([0.6, 0.6, 0.6, 1.0])),
            shininess: 50.0,
            bump: Bump::None,
            alpha: 1.0,
        },
    ];
    for e in &effects {
        effect(&mut out, e);
    }
    out += "  </library_effects>\n";
    materials(&mut out, &effects.map(|e| e.id));

    out += "  <library_geometries>\n";
    // Floor: 16 × 16 m, 8 × 8 quads, facing +y: du = +x, dv = −z.
    let mut floor = Mesh::default();
    floor.grid(
        [-8.0, 0.0, 8.0],
        [16.0, 0.0, 0.0],
        [0.0, 0.0, -16.0],
        8,
        8,
        [1.0, 1.0],
    );
    polylist_geometry(&mut out, "Ground-mesh", &floor, "GroundSG");
    // The unit cube as <triangles> with VERTEX at offset 0 and NORMAL at offset 1 (the way
    // OpenCOLLADA writes triangles), 8 positions and 6 normals.
    let corners: Vec<f32> = (0..8)
        .flat_map(|i| {
            [
                if i & 1 != 0 { 0.5 } else { -0.5 },
                if i & 2 != 0 { 0.5 } else { -0.5 },
                if i & 4 != 0 { 0.5 } else { -0.5 },
            ]
        })
        .collect();
    let normals = [
        1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0,
    ];
    // Faces as (normal index, four corner bits counter-clockwise from outside).
    let faces: [(usize, [usize; 4]); 6] = [
        (0, [1, 3, 7, 5]),
        (1, [0, 4, 6, 2]),
        (2, [2, 6, 7, 3]),
        (3, [0, 1, 5, 4]),
        (4, [4, 5, 7, 6]),
        (5, [0, 2, 3, 1]),
    ];
    let mut p = Vec::new();
    for (n, q) in faces {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            for c in t {
                p.push(format!("{c} {n}"));
            }
        }
    }
    out += "    <geometry id=\"Box-mesh\" name=\"Box-mesh\">\n      <mesh>\n";
    source(&mut out, "Box-mesh-positions", &corners, &["X", "Y", "Z"]);
    source(&mut out, "Box-mesh-normals", &normals, &["X", "Y", "Z"]);
    let _ = write!(
        out,
        r##"      <vertices id="Box-mesh-vertices">
        <input semantic="POSITION" source="#Box-mesh-positions"/>
      </vertices>
      <triangles material="BoxSG" count="12">
        <input semantic="VERTEX" source="#Box-mesh-vertices" offset="0"/>
        <input semantic="NORMAL" source="#Box-mesh-normals" offset="1"/>
        <p>{}</p>
      </triangles>
      </mesh>
    </geometry>
"##,
        p.join(" ")
    );
    out += "  </library_geometries>\n";

    // Eight hues, each a light of radius 4 m by the SHADING.md rule read backwards:
    // kc = 1, kl = 0, kq = (256 · max(col) − 1) / r².
    let hues: [[f32; 3]; 8] = [
        [2.0, 0.4, 0.3],
        [2.0, 1.2, 0.3],
        [1.6, 2.0, 0.3],
        [0.3, 2.0, 0.5],
        [0.3, 1.6, 2.0],
        [0.3, 0.6, 2.0],
        [1.2, 0.4, 2.0],
        [2.0, 2.0, 2.0],
    ];
    let radius: f32 = 4.0;
    let names: Vec<String> = (0..hues.len()).map(|i| format!("Hue{i}")).collect();
    out += "  <library_lights>\n";
    light(
        &mut out,
        &Light {
            id: "Ambient",
            kind: "ambient",
            color: [0.03, 0.03, 0.035],
            attenuation: [1.0, 0.0, 0.0],
            cone: [0.0, 0.0],
        },
    );
    for (name, c) in names.iter().zip(hues) {
        let max = c[0].max(c[1]).max(c[2]);
        light(
            &mut out,
            &Light {
                id: name,
                kind: "point",
                color: c,
                attenuation: [1.0, 0.0, (256.0 * max - 1.0) / (radius * radius)],
                cone: [0.0, 0.0],
            },
        );
    }
    out += "  </library_lights>\n";

    out += "  <library_cameras>\n";
    camera(
        &mut out,
        "Overview",
        "<yfov>50</yfov>",
        1.777778,
        0.1,
        100.0,
    );
    camera(&mut out, "Low", "<yfov>60</yfov>", 1.777778, 0.05, 100.0);
    out += "  </library_cameras>\n";

    out += "  <library_animations>\n";
    animation(
        &mut out,
        "LightRig-rotY",
        "LightRig/rotY.ANGLE",
        "ANGLE",
        &[0.0, 3.0, 6.0, 9.0, 12.0],
        &[0.0, 90.0, 180.0, 270.0, 360.0],
    );
    out += "  </library_animations>\n";

    out += "  <library_visual_scenes>\n    <visual_scene id=\"Scene\" name=\"Scene\">\n";
    out += "      <node id=\"Ground\" name=\"Ground\" type=\"NODE\">\n";
    instance_geometry(
        &mut out,
        "        ",
        "Ground-mesh",
        &[("GroundSG", "Matte", false)],
    );
    out += "      </node>\n";
    for j in 0..7 {
        for i in 0..7 {
            let (x, z) = (-6.0 + 2.0 * i as f32, -6.0 + 2.0 * j as f32);
            let h = 0.4 + 1.8 * unit(j * 7 + i + 1000);
            let id = format!("Box_{i}_{j}");
            let target = if (i + j) % 2 == 0 {
                "WhiteBlinn"
            } else {
                "BlueBlinn"
            };
            let _ = writeln!(out, r#"      <node id="{id}" name="{id}" type="NODE">"#);
            let _ = writeln!(
                out,
                r#"        <translate sid="location">{} {} {}</translate>"#,
                f(x),
                f(h / 2.0),
                f(z)
            );
            let _ = writeln!(
                out,
                r#"        <scale sid="scale">0.8 {} 0.8</scale>"#,
                f(h)
            );
            instance_geometry(
                &mut out,
                "        ",
                "Box-mesh",
                &[("BoxSG", target, false)],
            );
            out += "      </node>\n";
        }
    }
    out += "      <node id=\"AmbientLight\" name=\"AmbientLight\" type=\"NODE\">\n        <instance_light url=\"#Ambient\"/>\n      </node>\n";
    out += "      <node id=\"LightRig\" name=\"LightRig\" type=\"NODE\">\n        <rotate sid=\"rotY\">0 1 0 0</rotate>\n";
    for j in 0..8 {
        for i in 0..8 {
            let (x, z) = (-7.0 + 2.0 * i as f32, -7.0 + 2.0 * j as f32);
            let id = format!("Light_{i}_{j}");
            let hue = &names[(i + 3 * j) % names.len()];
            let _ = writeln!(out, r#"        <node id="{id}" name="{id}" type="NODE">"#);
            let _ = writeln!(
                out,
                r#"          <translate sid="location">{} 0.35 {}</translate>"#,
                f(x),
                f(z)
            );
            let _ = writeln!(out, r##"          <instance_light url="#{hue}"/>"##);
            out += "        </node>\n";
        }
    }
    out += "      </node>\n";
    out += r##"      <node id="OverviewCamera" name="OverviewCamera" type="NODE">
        <lookat sid="lookat">0 9 13  0 0 0  0 1 0</lookat>
        <instance_camera url="#Overview"/>
      </node>
      <node id="LowCamera" name="LowCamera" type="NODE">
        <lookat sid="lookat">9.5 1.6 9.5  0 0.6 0  0 1 0</lookat>
        <instance_camera url="#Low"/>
      </node>
    </visual_scene>
  </library_visual_scenes>
  <scene>
    <instance_visual_scene url="#Scene"/>
  </scene>
</COLLADA>
"##;
    out
}
