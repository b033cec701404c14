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
//! The documents are written with the test kit's COLLADA writer (`shadelab_testkit::collada`),
//! the way real exporters write COLLADA 1.4.1 (FCollada, OpenCOLLADA, Blender):
//! `library_images` with relative URIs, effects with `newparam` surface/sampler2D, `polylist`
//! with `vcount` and one index stream per input, inputs sharing an offset, `bind_material` with
//! `bind_vertex_input`, normal maps in FCOLLADA and OpenCOLLADA `<extra>` `<bump>` elements,
//! `<lookat>` and transform stacks on nodes, and LINEAR animation samplers targeting
//! `node/sid.ANGLE` and `node/sid.Z`. Each scene is one function per library, in document
//! order.
//!
//! - `showroom.dae` (Z_UP, so the cooker's axis conversion is exercised): a tiled floor and two
//!   brick walls with diffuse, specular and normal maps; a pedestal with a spinning star (concave
//!   caps); a bobbing glossy sphere on a disc (32-gon caps); a glass pane; ambient, directional,
//!   two point and one spot light; two cameras; two animation channels.
//! - `light_sweep.dae` (Y_UP): 49 instances of one box over a floor, two materials bound per
//!   instance, 64 small coloured point lights on a rig that rotates; two cameras.

use image::{Rgb, RgbImage};
use shadelab_testkit::collada::{
    Asset, Binding, Bump, Camera, Document, Effect, FloatStyle, Fov, Input, LightKind, Value,
};
use std::f32::consts::PI;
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
// COLLADA text, through the test kit's writer
// ---------------------------------------------------------------------------------------------
// ---------------------------------------------------------------------------------------------

/// A new document in the bundled assets' layout: exporter floats, `<mesh>` children at the
/// mesh's level, the contributor and fixed dates (so the bytes do not change).
fn document(up_axis: &'static str, title: &str) -> Document<Vec<u8>> {
    let mut d = Document::in_memory(
        FloatStyle::Exporter,
        &Asset {
            author: Some("shadelab"),
            authoring_tool: Some("shadelab make_assets (cooker/examples/make_assets.rs)"),
            comments: Some(title),
            date: Some("2024-01-01T00:00:00Z"),
            ..Asset::metres(up_axis)
        },
    );
    d.flat_mesh = true;
    d
}

fn flat(v: &[V3]) -> Vec<f32> {
    v.iter().flatten().copied().collect()
}

/// A `<geometry>` with one `<polylist>` of material `symbol`, as OpenCOLLADA and Blender write
/// it: VERTEX, NORMAL and TEXCOORD at offsets 0, 1, 2, each with its own index stream.
fn polylist_geometry(d: &mut Doc, id: &str, mesh: &Mesh, symbol: &str) {
    let (positions, normals, map) = (
        format!("{id}-positions"),
        format!("{id}-normals"),
        format!("{id}-map-0"),
    );
    let vertices = format!("{id}-vertices");
    let uvs: Vec<f32> = mesh.uvs.iter().flatten().copied().collect();
    d.geometry(id, id)
        .source(&positions, &flat(&mesh.positions), XYZ)
        .source(&normals, &flat(&mesh.normals), XYZ)
        .source(&map, &uvs, &["S", "T"])
        .vertices(&vertices, &positions)
        .primitive(
            "polylist",
            symbol,
            mesh.polygons.len(),
            &[
                Input::new("VERTEX", &vertices, 0),
                Input::new("NORMAL", &normals, 1),
                Input::new("TEXCOORD", &map, 2).set(0),
            ],
        )
        .indices("vcount", mesh.polygons.iter().map(Vec::len))
        .indices(
            "p",
            mesh.polygons
                .iter()
                .flatten()
                .flat_map(|&(a, b, c)| [a, b, c]),
        )
        .end()
        .end_geometry();
}

/// A `<geometry>` with one `<triangles>` of material `symbol` over positions and normals, the
/// NORMAL input at `normal_offset` (0: shared with VERTEX; 1: its own index stream).
fn triangles_geometry(
    d: &mut Doc,
    id: &str,
    (positions, normals): (&[f32], &[f32]),
    symbol: &str,
    normal_offset: u32,
    p: &[usize],
) {
    let (pos_id, nrm_id, vertices) = (
        format!("{id}-positions"),
        format!("{id}-normals"),
        format!("{id}-vertices"),
    );
    let stride = 1 + normal_offset as usize;
    d.geometry(id, id)
        .source(&pos_id, positions, XYZ)
        .source(&nrm_id, normals, XYZ)
        .vertices(&vertices, &pos_id)
        .primitive(
            "triangles",
            symbol,
            p.len() / stride / 3,
            &[
                Input::new("VERTEX", &vertices, 0),
                Input::new("NORMAL", &nrm_id, normal_offset),
            ],
        )
        .indices("p", p)
        .end()
        .end_geometry();
}

const XYZ: &[&str] = &["X", "Y", "Z"];

type Doc = Document<Vec<u8>>;

/// A texture of an image's sampler on UV channel CHANNEL1 (bound to TEXCOORD set 0).
fn tex(image: &str) -> Value<'_> {
    Value::Texture {
        image,
        texcoord: "CHANNEL1",
    }
}

/// Where a normal map is declared (both are read by the cooker's extension path).
#[derive(Clone, Copy)]
enum NormalMap<'a> {
    None,
    /// `<technique profile="FCOLLADA"><bump bumptype="NORMALMAP">` (ColladaMaya, ColladaMax).
    Fcollada(&'a str),
    /// `<technique profile="OpenCOLLADA3dsMax"><bump>` (OpenCOLLADA for 3ds Max).
    OpenCollada(&'a str),
}

/// A material as the scenes declare it; [`write_effect`] writes it the way exporters do.
struct Surface<'a> {
    id: &'a str,
    /// "lambert", "phong" or "blinn".
    model: &'a str,
    diffuse: Value<'a>,
    specular: Option<Value<'a>>,
    shininess: f32,
    normal_map: NormalMap<'a>,
    /// `<transparent opaque="A_ONE">` colour alpha (1 = opaque).
    alpha: f32,
}

/// The effect `{id}-fx` of a surface with every term an exporter writes: black emission,
/// ambient and reflective, A_ONE transparency; lambert without specular and shininess.
fn write_effect(d: &mut Doc, s: &Surface) {
    let id = format!("{}-fx", s.id);
    let mut e = Effect::new(&id, s.model);
    for v in [Some(&s.diffuse), s.specular.as_ref()]
        .into_iter()
        .flatten()
    {
        if let Value::Texture { image, .. } = v {
            e.samplers.push(image);
        }
    }
    let black = Value::Color([0.0, 0.0, 0.0, 1.0]);
    e.emission = Some(black);
    e.ambient = Some(black);
    e.diffuse = Some(s.diffuse);
    if s.model != "lambert" {
        e.specular = s.specular;
        e.shininess = Some(s.shininess);
    }
    e.reflective = Some(black);
    e.reflectivity = Some(0.0);
    e.transparent = Some(("A_ONE", Value::Color([1.0, 1.0, 1.0, s.alpha])));
    e.transparency = Some(1.0);
    e.bump = match s.normal_map {
        NormalMap::None => Bump::None,
        NormalMap::Fcollada(image) => Bump::Fcollada {
            image,
            texcoord: "CHANNEL1",
        },
        NormalMap::OpenCollada(image) => Bump::OpenCollada {
            image,
            texcoord: "CHANNEL1",
        },
    };
    if let Bump::Fcollada { image, .. } | Bump::OpenCollada { image, .. } = e.bump {
        e.samplers.push(image);
    }
    d.effect(&e);
}

/// `library_effects` and `library_materials`: one material `{id}` per surface.
fn surfaces(d: &mut Doc, surfaces: &[Surface]) {
    d.library("library_effects");
    for s in surfaces {
        write_effect(d, s);
    }
    d.end().library("library_materials");
    for s in surfaces {
        d.material(s.id, &format!("{}-fx", s.id));
    }
    d.end();
}

/// A perspective camera with an aspect ratio, the field of view vertical or horizontal.
fn camera(d: &mut Doc, id: &str, fov: Fov, aspect: f32, znear: f32, zfar: f32) {
    d.camera(&Camera {
        id,
        fov,
        aspect: Some(aspect),
        znear,
        zfar,
    });
}

/// A node with one instance of geometry `url`, its material bound to `symbol`; textured
/// materials bind CHANNEL1 to TEXCOORD set 0. The caller adds transforms in `transforms` and
/// children after; [`Document::end`] closes it.
fn geometry_node(
    d: &mut Doc,
    id: &str,
    transforms: impl FnOnce(&mut Doc),
    url: &str,
    (symbol, target, textured): (&str, &str, bool),
) {
    d.node(id);
    transforms(d);
    d.instance_geometry(
        url,
        &[Binding {
            symbol,
            target,
            texcoord: textured.then_some("CHANNEL1"),
        }],
    );
}

/// `translate sid="location"`.
fn at(d: &mut Doc, t: [f32; 3]) {
    d.translate(Some("location"), t);
}

// ---------------------------------------------------------------------------------------------
// showroom.dae
// ---------------------------------------------------------------------------------------------

/// The textured, normal-mapped, animated scene. Z_UP, metres: the floor is z = 0.
fn showroom() -> String {
    let mut d = document(
        "Z_UP",
        "showroom: textures, normal maps, specular maps, all light kinds, two cameras, animation",
    );
    showroom_images(&mut d);
    showroom_surfaces(&mut d);
    showroom_geometries(&mut d);
    showroom_lights(&mut d);
    showroom_cameras(&mut d);
    showroom_animations(&mut d);
    showroom_nodes(&mut d);
    d.scene("Scene");
    d.into_string()
}

fn showroom_images(d: &mut Doc) {
    d.library("library_images")
        .image("tiles_diffuse", "textures/tiles_diffuse.png")
        .image("tiles_normal", "textures/tiles_normal.png")
        .image("tiles_specular", "textures/tiles_specular.png")
        .image("bricks_diffuse", "./textures/bricks_diffuse.png")
        .image("bricks_normal", "./textures/bricks_normal.png")
        .end();
}

fn showroom_surfaces(d: &mut Doc) {
    surfaces(
        d,
        &[
            Surface {
                id: "Tiles",
                model: "phong",
                diffuse: tex("tiles_diffuse"),
                specular: Some(tex("tiles_specular")),
                shininess: 40.0,
                normal_map: NormalMap::Fcollada("tiles_normal"),
                alpha: 1.0,
            },
            Surface {
                id: "Bricks",
                model: "blinn",
                diffuse: tex("bricks_diffuse"),
                specular: Some(Value::Color([0.08, 0.08, 0.08, 1.0])),
                shininess: 12.0,
                normal_map: NormalMap::OpenCollada("bricks_normal"),
                alpha: 1.0,
            },
            Surface {
                id: "Stone",
                model: "lambert",
                diffuse: Value::Color([0.62, 0.6, 0.56, 1.0]),
                specular: None,
                shininess: 0.0,
                normal_map: NormalMap::None,
                alpha: 1.0,
            },
            Surface {
                id: "Brass",
                model: "blinn",
                diffuse: Value::Color([0.45, 0.32, 0.1, 1.0]),
                specular: Some(Value::Color([0.9, 0.78, 0.45, 1.0])),
                shininess: 60.0,
                normal_map: NormalMap::None,
                alpha: 1.0,
            },
            Surface {
                id: "RedGloss",
                model: "phong",
                diffuse: Value::Color([0.6, 0.05, 0.04, 1.0]),
                specular: Some(Value::Color([0.8, 0.8, 0.8, 1.0])),
                shininess: 80.0,
                normal_map: NormalMap::None,
                alpha: 1.0,
            },
            Surface {
                id: "Glass",
                model: "phong",
                diffuse: Value::Color([0.55, 0.7, 0.75, 1.0]),
                specular: Some(Value::Color([1.0, 1.0, 1.0, 1.0])),
                shininess: 120.0,
                normal_map: NormalMap::None,
                alpha: 0.3,
            },
        ],
    );
}

fn showroom_geometries(d: &mut Doc) {
    d.library("library_geometries");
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
    polylist_geometry(d, "Floor-mesh", &floor, "TilesSG");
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
    polylist_geometry(d, "Walls-mesh", &walls, "BricksSG");
    // Pedestal: 1.2 × 1.2 × 1 m box, standing on the floor.
    let mut pedestal = Mesh::default();
    pedestal.cuboid([0.0, 0.0, 0.5], [0.6, 0.6, 0.5]);
    polylist_geometry(d, "Pedestal-mesh", &pedestal, "StoneSG");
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
    polylist_geometry(d, "Star-mesh", &star, "BrassSG");
    // Disc: r = 1 m, 0.2 m high, 32-gon caps (convex polygons with many corners).
    let mut disc = Mesh::default();
    disc.prism(
        [0.0, 0.0, 0.1],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        &circle_outline(32, 1.0),
        0.2,
    );
    polylist_geometry(d, "Disc-mesh", &disc, "StoneSG");
    // Glass pane: 1.6 × 0.04 × 1.8 m.
    let mut pane = Mesh::default();
    pane.cuboid([0.0, 0.0, 0.9], [0.8, 0.02, 0.9]);
    polylist_geometry(d, "Pane-mesh", &pane, "GlassSG");
    // Sphere: r = 0.6 m, as <triangles> whose VERTEX and NORMAL inputs share offset 0.
    let s = sphere(0.6, 32, 16);
    let p: Vec<usize> = s.triangles.iter().flatten().copied().collect();
    triangles_geometry(
        d,
        "Sphere-mesh",
        (&flat(&s.positions), &flat(&s.normals)),
        "RedGlossSG",
        0,
        &p,
    );
    d.end();
}

fn showroom_lights(d: &mut Doc) {
    d.library("library_lights")
        .light("Ambient", LightKind::Ambient, [0.05, 0.05, 0.06])
        .light("Sun", LightKind::Directional, [0.22, 0.21, 0.19])
        .light(
            "WarmLamp",
            LightKind::Point([1.0, 0.0, 0.25]),
            [2.4, 2.0, 1.5],
        )
        .light(
            "CoolLamp",
            LightKind::Point([1.0, 0.2, 0.1]),
            [0.8, 1.2, 2.0],
        )
        .light(
            "Spot",
            LightKind::Spot([1.0, 0.0, 0.15], 35.0, 2.0),
            [6.0, 6.0, 5.5],
        )
        .end();
}

fn showroom_cameras(d: &mut Doc) {
    d.library("library_cameras");
    camera(d, "MainCamera", Fov::Y(45.0), 1.777778, 0.1, 200.0);
    camera(d, "TopCamera", Fov::X(70.0), 1.5, 0.1, 200.0);
    d.end();
}

fn showroom_animations(d: &mut Doc) {
    d.library("library_animations");
    // The star turns once every 4 s about the vertical (source Z) axis.
    d.animation(
        "Star-rotationZ",
        "Star/rotationZ.ANGLE",
        "ANGLE",
        &[0.0, 1.0, 2.0, 3.0, 4.0],
        &[0.0, 90.0, 180.0, 270.0, 360.0],
    );
    // The sphere bobs 0.3 m every 2 s.
    d.animation(
        "Sphere-location.Z",
        "Sphere/location.Z",
        "Z",
        &[0.0, 1.0, 2.0],
        &[0.8, 1.1, 0.8],
    );
    d.end();
}

fn showroom_nodes(d: &mut Doc) {
    const Z: [f32; 3] = [0.0, 0.0, 1.0];
    const X: [f32; 3] = [1.0, 0.0, 0.0];
    d.visual_scene("Scene");
    geometry_node(d, "Floor", |_| {}, "Floor-mesh", ("TilesSG", "Tiles", true));
    d.end();
    geometry_node(
        d,
        "Walls",
        |_| {},
        "Walls-mesh",
        ("BricksSG", "Bricks", true),
    );
    d.end();
    // The pedestal carries the star as a child node.
    geometry_node(
        d,
        "Pedestal",
        |d| at(d, [0.0, 0.5, 0.0]),
        "Pedestal-mesh",
        ("StoneSG", "Stone", false),
    );
    geometry_node(
        d,
        "Star",
        |d| {
            at(d, [0.0, 0.0, 1.8]);
            d.rotate(Some("rotationZ"), Z, 0.0);
        },
        "Star-mesh",
        ("BrassSG", "Brass", false),
    );
    d.end().end();
    geometry_node(
        d,
        "Disc",
        |d| at(d, [-2.6, -1.6, 0.0]),
        "Disc-mesh",
        ("StoneSG", "Stone", false),
    );
    d.end();
    geometry_node(
        d,
        "Sphere",
        |d| at(d, [-2.6, -1.6, 0.8]),
        "Sphere-mesh",
        ("RedGlossSG", "RedGloss", false),
    );
    d.end();
    geometry_node(
        d,
        "Pane",
        |d| {
            at(d, [2.9, -1.4, 0.0]);
            d.rotate(Some("rotationZ"), Z, 30.0);
        },
        "Pane-mesh",
        ("GlassSG", "Glass", false),
    );
    d.end();
    d.node("AmbientLight").instance_light("Ambient").end();
    d.node("SunLight")
        .rotate(Some("rotationZ"), Z, 20.0)
        .rotate(Some("rotationX"), X, 35.0)
        .instance_light("Sun")
        .end();
    d.node("WarmLampNode");
    at(d, [-3.0, -2.5, 3.0]);
    d.instance_light("WarmLamp").end();
    d.node("CoolLampNode");
    at(d, [3.5, 2.5, 2.5]);
    d.instance_light("CoolLamp").end();
    d.node("SpotNode");
    at(d, [0.0, -3.0, 5.0]);
    d.rotate(Some("rotationX"), X, 45.0)
        .instance_light("Spot")
        .end();
    d.node("MainCameraNode")
        .lookat(Some("lookat"), [7.5, -8.5, 4.8], [0.0, 0.5, 1.2], Z)
        .instance_camera("MainCamera")
        .end();
    d.node("TopCameraNode");
    at(d, [0.0, -7.0, 11.0]);
    d.rotate(Some("rotationX"), X, 35.0)
        .instance_camera("TopCamera")
        .end();
    d.end_visual_scene();
}

// ---------------------------------------------------------------------------------------------
// light_sweep.dae
// ---------------------------------------------------------------------------------------------

/// Eight hues, each a light of radius 4 m by the docs/SHADING.md rule read backwards:
/// kc = 1, kl = 0, kq = (256 · max(col) − 1) / r².
const HUES: [[f32; 3]; 8] = [
    [2.0, 0.4, 0.3],
    [2.0, 1.2, 0.3],
    [1.6, 2.0, 0.3],
    [0.3, 2.0, 0.5],
    [0.3, 1.6, 2.0],
    [0.3, 0.6, 2.0],
    [1.2, 0.4, 2.0],
    [2.0, 2.0, 2.0],
];

/// Many small point lights over a field of boxes. Y_UP, metres: the floor is y = 0.
fn light_sweep() -> String {
    let mut d = document(
        "Y_UP",
        "light_sweep: 49 box instances, 64 small point lights on a rotating rig",
    );
    light_sweep_surfaces(&mut d);
    light_sweep_geometries(&mut d);
    light_sweep_lights(&mut d);
    light_sweep_cameras(&mut d);
    d.library("library_animations")
        .animation(
            "LightRig-rotY",
            "LightRig/rotY.ANGLE",
            "ANGLE",
            &[0.0, 3.0, 6.0, 9.0, 12.0],
            &[0.0, 90.0, 180.0, 270.0, 360.0],
        )
        .end();
    d.visual_scene("Scene");
    geometry_node(
        &mut d,
        "Ground",
        |_| {},
        "Ground-mesh",
        ("GroundSG", "Matte", false),
    );
    d.end();
    light_sweep_boxes(&mut d);
    d.node("AmbientLight").instance_light("Ambient").end();
    light_sweep_rig(&mut d);
    d.node("OverviewCamera")
        .lookat(
            Some("lookat"),
            [0.0, 9.0, 13.0],
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        )
        .instance_camera("Overview")
        .end();
    d.node("LowCamera")
        .lookat(
            Some("lookat"),
            [9.5, 1.6, 9.5],
            [0.0, 0.6, 0.0],
            [0.0, 1.0, 0.0],
        )
        .instance_camera("Low")
        .end();
    d.end_visual_scene().scene("Scene");
    d.into_string()
}

fn light_sweep_surfaces(d: &mut Doc) {
    surfaces(
        d,
        &[
            Surface {
                id: "Matte",
                model: "lambert",
                diffuse: Value::Color([0.5, 0.5, 0.5, 1.0]),
                specular: None,
                shininess: 0.0,
                normal_map: NormalMap::None,
                alpha: 1.0,
            },
            Surface {
                id: "WhiteBlinn",
                model: "blinn",
                diffuse: Value::Color([0.8, 0.8, 0.78, 1.0]),
                specular: Some(Value::Color([0.5, 0.5, 0.5, 1.0])),
                shininess: 30.0,
                normal_map: NormalMap::None,
                alpha: 1.0,
            },
            Surface {
                id: "BlueBlinn",
                model: "blinn",
                diffuse: Value::Color([0.22, 0.32, 0.75, 1.0]),
                specular: Some(Value::Color([0.6, 0.6, 0.6, 1.0])),
                shininess: 50.0,
                normal_map: NormalMap::None,
                alpha: 1.0,
            },
        ],
    );
}

fn light_sweep_geometries(d: &mut Doc) {
    d.library("library_geometries");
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
    polylist_geometry(d, "Ground-mesh", &floor, "GroundSG");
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
                p.extend([c, n]);
            }
        }
    }
    triangles_geometry(d, "Box-mesh", (&corners, &normals), "BoxSG", 1, &p);
    d.end();
}

/// The hues' light names.
fn hue_names() -> Vec<String> {
    (0..HUES.len()).map(|i| format!("Hue{i}")).collect()
}

fn light_sweep_lights(d: &mut Doc) {
    let radius: f32 = 4.0;
    d.library("library_lights")
        .light("Ambient", LightKind::Ambient, [0.03, 0.03, 0.035]);
    for (name, c) in hue_names().iter().zip(HUES) {
        let max = c[0].max(c[1]).max(c[2]);
        let kq = (256.0 * max - 1.0) / (radius * radius);
        d.light(name, LightKind::Point([1.0, 0.0, kq]), c);
    }
    d.end();
}

fn light_sweep_cameras(d: &mut Doc) {
    d.library("library_cameras");
    camera(d, "Overview", Fov::Y(50.0), 1.777778, 0.1, 100.0);
    camera(d, "Low", Fov::Y(60.0), 1.777778, 0.05, 100.0);
    d.end();
}

/// 7 × 7 boxes of hashed heights, alternating two materials.
fn light_sweep_boxes(d: &mut Doc) {
    for j in 0..7 {
        for i in 0..7 {
            let (x, z) = (-6.0 + 2.0 * i as f32, -6.0 + 2.0 * j as f32);
            let h = 0.4 + 1.8 * unit(j * 7 + i + 1000);
            let target = if (i + j) % 2 == 0 {
                "WhiteBlinn"
            } else {
                "BlueBlinn"
            };
            geometry_node(
                d,
                &format!("Box_{i}_{j}"),
                |d| {
                    at(d, [x, h / 2.0, z]);
                    d.scale(Some("scale"), [0.8, h, 0.8]);
                },
                "Box-mesh",
                ("BoxSG", target, false),
            );
            d.end();
        }
    }
}

/// The rotating rig: 8 × 8 point lights 0.35 m above the floor, hues cycling.
fn light_sweep_rig(d: &mut Doc) {
    let names = hue_names();
    d.node("LightRig")
        .rotate(Some("rotY"), [0.0, 1.0, 0.0], 0.0);
    for j in 0..8 {
        for i in 0..8 {
            let (x, z) = (-7.0 + 2.0 * i as f32, -7.0 + 2.0 * j as f32);
            d.node(&format!("Light_{i}_{j}"));
            at(d, [x, 0.35, z]);
            d.instance_light(&names[(i + 3 * j) % names.len()]).end();
        }
    }
    d.end();
}
