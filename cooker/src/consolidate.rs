//! The [`Consolidate`](crate::Stage::Consolidate) stage: each
//! [`scene::Geometry`](crate::scene::Geometry) becomes one [`format::Mesh`], ready for the GPU.
//!
//! Per geometry, in this order (one function per step):
//!
//! 1. **attributes** ([`needs`]): the materials that the scene's instances bind to the
//!    geometry's symbols decide which streams the mesh keeps: UVs only when one of them has a
//!    texture, tangents only when one has a normal map, vertex colours only when an instanced
//!    primitive has a `COLOR` input (its material, bound or the fallback, then uses them:
//!    [`vertex_color_materials`]). Normals and positions are always kept.
//! 2. **normals** ([`part_normals`]): a part without normals gets angle-weighted normals
//!    (each triangle adds its unit face normal times its angle at the corner to the vertices at
//!    that *position*, so the surface is smooth across UV seams; no crease angle). Given
//!    normals are normalised; zero-length or non-finite ones are replaced by the generated
//!    normal of their vertex, so no normal is ever NaN (counted: [`Repairs::normals`]).
//! 3. **weld** ([`weld`]): the parts are merged into one vertex set, one submesh per material
//!    symbol (parts with the same symbol share a submesh, in order of first appearance).
//!    Vertices equal in every attribute the mesh keeps (colours included) become one, compared by bit pattern
//!    with −0.0 equal to 0.0, through a hash table of vertex indices (no per-corner copies;
//!    a single large part is numbered in parallel, each distinct vertex once).
//!    Degenerate triangles (a repeated vertex or zero area, see [`degenerate`]) are dropped,
//!    and only vertices of the remaining triangles are kept (counted:
//!    [`Repairs::degenerate_triangles`]).
//! 4. **tangents** ([`tangents`]): MikkTSpace (the `mikktspace` crate) per corner, for meshes
//!    with a normal map only; corners whose tangents differ split their vertex. A vertex whose
//!    tangent frame is degenerate (no texture coordinates, or none with area) gets a unit
//!    tangent perpendicular to its normal (counted: [`Repairs::tangents`]).
//!
//! Nothing is repaired or dropped silently: each geometry's [`Repairs`] become warnings
//! ([`Consolidated::warnings`]), which the pack keeps and the log counts by kind.
//! 5. **optimise** ([`optimise`]): meshopt vertex-cache (the FIFO optimiser, or the table one:
//!    [`VertexCache`], `--vertex-cache`) then overdraw optimisation per submesh,
//!    in fixed chunks of [`OPTIMISE_CHUNK_TRIANGLES`] (the vertex cache step only where vertex
//!    valences keep it linear, see [`MAX_VERTEX_CACHE_COST_PER_INDEX`]), then vertex-fetch
//!    order over the whole mesh (vertices in order of first use).
//! 6. **pack** ([`pack`]): separate streams as blobs, u16 indices when
//!    `vertex_count <= 65535`, mesh-space bounds per mesh and per submesh.
//!
//! Geometries are consolidated in parallel (rayon); the output does not depend on the
//! schedule.

use crate::error::{CookError, Result};
use crate::scene::{Geometry, Part, Scene};
use crate::settings::VertexCache;
use glam::Vec3;
use rayon::prelude::*;
use shadelab_format::{self as format, Aabb, Blob, IndexFormat};
use std::path::Path;

/// "No vertex yet" in remap tables.
const NONE: u32 = u32::MAX;

/// Which optional streams a mesh keeps, from the materials bound to it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Needs {
    /// A bound material has a texture (any slot or a normal map).
    pub uvs: bool,
    /// A bound material has a normal map.
    pub tangents: bool,
    /// An instanced part has vertex colours (parts without colours weld with white, which
    /// multiplies by 1).
    pub colors: bool,
}

/// Per geometry (same order as `scene.geometries`), the materials (indices into
/// `scene.materials`) that any instance binds to a symbol the geometry uses: sorted, unique.
/// Unbound symbols get the fallback material, which has no textures, so it adds nothing here.
pub fn bound_materials(scene: &Scene) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new(); scene.geometries.len()];
    for inst in &scene.instances {
        let Some(g) = scene.geometries.get(inst.geometry) else {
            continue;
        };
        for (symbol, material) in &inst.bindings {
            if *material < scene.materials.len()
                && g.parts.iter().any(|p| p.material_symbol == *symbol)
            {
                out[inst.geometry].push(*material);
            }
        }
    }
    for m in &mut out {
        m.sort_unstable();
        m.dedup();
    }
    out
}

/// The streams that a set of materials needs.
pub fn needs(scene: &Scene, materials: &[usize]) -> Needs {
    let mut n = Needs::default();
    for m in materials.iter().filter_map(|&i| scene.materials.get(i)) {
        let textured = [m.emission, m.diffuse, m.specular]
            .iter()
            .any(|s| s.texture.is_some());
        n.uvs |= textured || m.normal_map.is_some();
        n.tangents |= m.normal_map.is_some();
    }
    n
}

/// Per geometry, whether it is instanced and has a part with vertex colours (a `COLOR`
/// input): such a mesh keeps its colour stream, which the part's material uses (the bound one,
/// [`vertex_color_materials`], or the fallback for an unbound symbol).
pub fn colored_geometries(scene: &Scene) -> Vec<bool> {
    let mut out = vec![false; scene.geometries.len()];
    for inst in &scene.instances {
        if let Some(g) = scene.geometries.get(inst.geometry) {
            out[inst.geometry] |= g.parts.iter().any(|p| p.colors.is_some());
        }
    }
    out
}

/// The materials (indices into `scene.materials`, sorted, unique) that use vertex colours: those
/// an instance binds to a symbol whose primitives have a `COLOR` input (docs/FEATURES.md's
/// rule). A material bound both to coloured and uncoloured primitives uses them where the
/// mesh has them (a mesh without the stream draws it white).
pub fn vertex_color_materials(scene: &Scene) -> Vec<usize> {
    let mut out = Vec::new();
    for inst in &scene.instances {
        let Some(g) = scene.geometries.get(inst.geometry) else {
            continue;
        };
        for (symbol, material) in &inst.bindings {
            if *material < scene.materials.len()
                && g.parts
                    .iter()
                    .any(|p| p.material_symbol == *symbol && p.colors.is_some())
            {
                out.push(*material);
            }
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// The scene materials a pack holds (indices into `scene.materials`, ascending): those that
/// [`bound_materials`] finds for any geometry.
pub fn used_materials(bound: &[Vec<usize>]) -> Vec<usize> {
    let mut used: Vec<usize> = bound.iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    used
}

/// What consolidation hands on to the later stages.
#[derive(Debug, Clone, PartialEq)]
pub struct Consolidated {
    /// `meshes[i]` is the consolidated geometry `i` (in the order of `scene.geometries`).
    pub meshes: Vec<format::Mesh>,
    /// The materials the pack holds ([`used_materials`]): the textures stage cooks theirs, the
    /// encoder copies them.
    pub materials: Vec<usize>,
    /// The materials that use vertex colours ([`vertex_color_materials`]).
    pub vertex_color_materials: Vec<usize>,
    /// What was repaired or dropped, per geometry in document order ([`Repairs::warnings`]):
    /// `library_geometries/geometry[@id=…]: message`, without the file (the encoder adds it).
    pub warnings: Vec<String>,
}

/// What consolidation repaired or dropped in one geometry: never silently, each count becomes
/// a warning ([`Repairs::warnings`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Repairs {
    /// Triangles dropped as degenerate ([`degenerate`]: zero area or a repeated corner).
    pub degenerate_triangles: usize,
    /// Given normals of zero length or not finite, replaced by the generated normal.
    pub normals: usize,
    /// Vertices whose MikkTSpace tangent was unusable (texture coordinates without area, or none
    /// at all), given a unit tangent perpendicular to the normal instead.
    pub tangents: usize,
}

impl Repairs {
    /// One warning per non-zero count, naming the geometry.
    pub fn warnings(&self, geometry: &str) -> Vec<String> {
        let at = format!("library_geometries/geometry[@id={geometry}]");
        let mut out = Vec::new();
        if self.degenerate_triangles > 0 {
            out.push(format!(
                "{at}: {} dropped (zero area or a repeated corner)",
                format::count(
                    self.degenerate_triangles as u64,
                    "degenerate triangle",
                    "degenerate triangles"
                )
            ));
        }
        if self.normals > 0 {
            out.push(format!(
                "{at}: {} replaced by the generated normal",
                format::count(
                    self.normals as u64,
                    "zero-length or non-finite normal",
                    "zero-length or non-finite normals"
                )
            ));
        }
        if self.tangents > 0 {
            out.push(format!(
                "{at}: {} with a degenerate tangent frame (texture coordinates missing or without area): \
                 a tangent perpendicular to the normal is used",
                format::count(self.tangents as u64, "vertex", "vertices")
            ));
        }
        out
    }
}

/// Consolidates every geometry of the scene, in parallel, and takes them: `scene.geometries`
/// is empty afterwards (each geometry's vertex arrays are freed as soon as its mesh is made;
/// the later stages read only the meshes and [`Consolidated::materials`]). A geometry whose
/// triangles are all degenerate gives a mesh with no vertices and no submeshes (the encoder
/// skips its instances).
pub fn consolidate(scene: &mut Scene, vertex_cache: VertexCache) -> Result<Consolidated> {
    let bound = bound_materials(scene);
    let materials = used_materials(&bound);
    let colored = colored_geometries(scene);
    let vertex_color_materials = vertex_color_materials(scene);
    let geometries = std::mem::take(&mut scene.geometries);
    let scene = &*scene;
    let results: Vec<Result<(format::Mesh, Repairs)>> = geometries
        .into_par_iter()
        .zip(bound.par_iter().zip(colored.par_iter()))
        .map(|(g, (m, &colors))| {
            let needs = Needs {
                colors,
                ..needs(scene, m)
            };
            consolidate_geometry(&scene.source, &g, needs, vertex_cache)
        })
        .collect();
    // The first error in document order, whatever the schedule.
    let results = results.into_iter().collect::<Result<Vec<_>>>()?;
    let mut meshes = Vec::with_capacity(results.len());
    let mut warnings = Vec::new();
    for (mesh, repairs) in results {
        warnings.extend(repairs.warnings(&mesh.name));
        meshes.push(mesh);
    }
    Ok(Consolidated {
        meshes,
        materials,
        vertex_color_materials,
        warnings,
    })
}

/// Consolidates one geometry (steps 2–6 of the module doc), and says what it repaired.
pub fn consolidate_geometry(
    file: &Path,
    g: &Geometry,
    needs: Needs,
    vertex_cache: VertexCache,
) -> Result<(format::Mesh, Repairs)> {
    for part in &g.parts {
        check_part(file, g, part)?;
    }
    let mut welded = weld(g, needs);
    if needs.tangents {
        welded = tangents(welded);
    }
    optimise(&mut welded, vertex_cache);
    let repairs = welded.repairs;
    Ok((pack(&g.id, welded), repairs))
}

/// The front end promises consistent parts; a broken promise is an error, not a panic.
fn check_part(file: &Path, g: &Geometry, part: &Part) -> Result<()> {
    let fail = |message: String| CookError::Element {
        file: file.to_path_buf(),
        line: 0,
        element: format!("library_geometries/geometry[@id={}]", g.id),
        message,
    };
    let n = part.positions.len();
    if !part.indices.len().is_multiple_of(3) {
        return Err(fail(format!(
            "part with material \"{}\" has {} indices, not a whole number of triangles",
            part.material_symbol,
            part.indices.len()
        )));
    }
    if let Some(&i) = part.indices.iter().find(|&&i| i as usize >= n) {
        return Err(fail(format!(
            "index {i} out of range of {n} vertices (material \"{}\")",
            part.material_symbol
        )));
    }
    if part.normals.as_ref().is_some_and(|v| v.len() != n)
        || part.uvs.as_ref().is_some_and(|v| v.len() != n)
        || part.colors.as_ref().is_some_and(|v| v.len() != n)
    {
        return Err(fail(format!(
            "part with material \"{}\" has streams of different lengths",
            part.material_symbol
        )));
    }
    Ok(())
}

/// True when a triangle has zero area at f32 precision: the sine of its angle at `a` is below
/// 1e-7 (this includes repeated positions, where an edge has zero length). Computed in f64.
pub fn degenerate(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> bool {
    let d = |p: [f32; 3]| {
        [
            p[0] as f64 - a[0] as f64,
            p[1] as f64 - a[1] as f64,
            p[2] as f64 - a[2] as f64,
        ]
    };
    let (e1, e2) = (d(b), d(c));
    let cross = [
        e1[1] * e2[2] - e1[2] * e2[1],
        e1[2] * e2[0] - e1[0] * e2[2],
        e1[0] * e2[1] - e1[1] * e2[0],
    ];
    let len2 = |v: [f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    // Written so that a NaN (which never reaches here) would count as degenerate too.
    let area_ok = len2(cross) > 1e-14 * len2(e1) * len2(e2);
    !area_ok
}

/// -0.0 → 0.0, so both weld together (and the pack holds one spelling of zero).
#[inline]
fn canon(v: f32) -> f32 {
    if v == 0.0 {
        0.0
    } else {
        v
    }
}

#[inline]
fn hash_words(words: &[u32]) -> u64 {
    // FxHash-style word mixing, then a murmur3 finaliser so low bits are usable as a slot.
    let mut h: u64 = 0;
    for &w in words {
        h = (h.rotate_left(5) ^ w as u64).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^ (h >> 33)
}

/// An open-addressing hash set of vertex indices. The keys live in the caller's vertex
/// arrays; each slot also keeps 32 bits of the key's hash, so a probe compares keys only when
/// those match (a comparison reads the caller's arrays at a scattered index, the cost of a
/// probe). 16 bytes per vertex at most. Sized once for an upper bound of the entries, so its
/// load factor stays at or below one half (or grown, [`Table::grown`]).
struct Table {
    /// `tag << 32 | id`, or [`EMPTY`].
    slots: Vec<u64>,
    mask: usize,
}

/// An empty [`Table`] slot.
const EMPTY: u64 = u64::MAX;

impl Table {
    fn new(max_entries: usize) -> Table {
        let size = (max_entries.max(8) * 2).next_power_of_two();
        Table {
            slots: vec![EMPTY; size],
            mask: size - 1,
        }
    }

    /// The index equal to the key (`eq`), or the empty slot where the key belongs.
    #[inline]
    fn find(&self, hash: u64, eq: impl Fn(u32) -> bool) -> Result<u32, usize> {
        let tag = hash >> 32;
        let mut slot = hash as usize & self.mask;
        loop {
            let e = self.slots[slot];
            if e == EMPTY {
                return Err(slot);
            }
            if e >> 32 == tag && eq(e as u32) {
                return Ok(e as u32);
            }
            slot = (slot + 1) & self.mask;
        }
    }

    /// Fills an empty slot that [`Table::find`] returned for `hash`.
    #[inline]
    fn set(&mut self, slot: usize, id: u32, hash: u64) {
        self.slots[slot] = (hash >> 32) << 32 | u64::from(id);
    }

    /// The same entries in a table twice the size (`hash` gives an entry's hash).
    fn grown(self, hash: impl Fn(u32) -> u64) -> Table {
        let mut bigger = Table::new(self.slots.len());
        for id in self
            .slots
            .into_iter()
            .filter(|&e| e != EMPTY)
            .map(|e| e as u32)
        {
            let h = hash(id);
            if let Err(slot) = bigger.find(h, |_| false) {
                bigger.set(slot, id, h);
            }
        }
        bigger
    }
}

/// Unit normals for a part's vertices: given ones normalised, missing or broken ones
/// generated (angle-weighted, by position), and how many given ones were broken (zero length
/// or not finite). Never NaN.
pub fn part_normals(part: &Part) -> (Vec<[f32; 3]>, usize) {
    let unit = |n: [f32; 3]| {
        let v = Vec3::from(n);
        let l = v.length();
        (l.is_finite() && l > 1e-20).then(|| (v / l).to_array())
    };
    match &part.normals {
        Some(given) => {
            let mut generated: Option<Vec<[f32; 3]>> = None;
            let mut broken = 0;
            let normals = given
                .iter()
                .enumerate()
                .map(|(i, &n)| {
                    unit(n).unwrap_or_else(|| {
                        broken += 1;
                        generated.get_or_insert_with(|| generate_normals(part))[i]
                    })
                })
                .collect();
            (normals, broken)
        }
        None => (generate_normals(part), 0),
    }
}

/// Angle-weighted normals: every non-degenerate triangle adds its unit face normal times its
/// interior angle at a corner to that corner's position (vertices at equal positions share the
/// sum). A position whose sum cancels (two opposite faces) takes the normal of its first face;
/// one in no triangle gets +Y.
fn generate_normals(part: &Part) -> Vec<[f32; 3]> {
    let p = &part.positions;
    // Weld by position bits within the part.
    let mut table = Table::new(p.len());
    let mut rep: Vec<u32> = Vec::new(); // representative vertex per unique position
    let key = |v: [f32; 3]| {
        [
            canon(v[0]).to_bits(),
            canon(v[1]).to_bits(),
            canon(v[2]).to_bits(),
        ]
    };
    let pos_id: Vec<u32> = (0..p.len())
        .map(|i| {
            let k = key(p[i]);
            let h = hash_words(&k);
            match table.find(h, |id| key(p[rep[id as usize] as usize]) == k) {
                Ok(id) => id,
                Err(slot) => {
                    let id = rep.len() as u32;
                    rep.push(i as u32);
                    table.set(slot, id, h);
                    id
                }
            }
        })
        .collect();
    drop(table);
    let mut sum = vec![Vec3::ZERO; rep.len()];
    let mut first = vec![Vec3::ZERO; rep.len()];
    for t in part.indices.chunks_exact(3) {
        let [a, b, c] = [t[0] as usize, t[1] as usize, t[2] as usize];
        if degenerate(p[a], p[b], p[c]) {
            continue;
        }
        let (pa, pb, pc) = (Vec3::from(p[a]), Vec3::from(p[b]), Vec3::from(p[c]));
        let face = (pb - pa).cross(pc - pa).normalize_or_zero();
        let angle = |o: Vec3, u: Vec3, v: Vec3| {
            (u - o)
                .normalize_or_zero()
                .dot((v - o).normalize_or_zero())
                .clamp(-1.0, 1.0)
                .acos()
        };
        for (i, w) in [
            (a, angle(pa, pb, pc)),
            (b, angle(pb, pc, pa)),
            (c, angle(pc, pa, pb)),
        ] {
            let id = pos_id[i] as usize;
            sum[id] += face * w;
            if first[id] == Vec3::ZERO {
                first[id] = face;
            }
        }
    }
    let unit: Vec<[f32; 3]> = sum
        .iter()
        .zip(&first)
        .map(|(s, f)| {
            let n = s.normalize_or_zero();
            if n != Vec3::ZERO {
                n.to_array()
            } else if *f != Vec3::ZERO {
                f.to_array()
            } else {
                [0.0, 1.0, 0.0]
            }
        })
        .collect();
    pos_id.iter().map(|&id| unit[id as usize]).collect()
}

/// A welded, indexed mesh between the steps of this stage.
#[derive(Debug, Clone, Default)]
pub struct Welded {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    /// Present when the mesh keeps UVs.
    pub uvs: Option<Vec<[f32; 2]>>,
    /// Present after [`tangents`].
    pub tangents: Option<Vec<[f32; 4]>>,
    /// Present when the mesh keeps vertex colours (linear RGBA).
    pub colors: Option<Vec<[f32; 4]>>,
    pub indices: Vec<u32>,
    /// (symbol, first index, index count), in order of first appearance of the symbol.
    pub submeshes: Vec<(String, usize, usize)>,
    /// What the steps so far repaired or dropped.
    pub repairs: Repairs,
}

impl Welded {
    fn vertex_count(&self) -> usize {
        self.positions.len()
    }
}

/// Merges the parts of a geometry into one welded vertex set (step 3). The parts' indices must
/// be in range, as [`consolidate_geometry`] checks first.
pub fn weld(g: &Geometry, needs: Needs) -> Welded {
    weld_with(g, needs, PARALLEL_WELD_CORNERS)
}

/// [`weld`], with a single part of at least `parallel` corners welded in parallel.
fn weld_with(g: &Geometry, needs: Needs, parallel: usize) -> Welded {
    let upper: usize = g.parts.iter().map(|p| p.positions.len()).sum();
    let mut out = Welded {
        uvs: needs.uvs.then(Vec::new),
        colors: needs.colors.then(Vec::new),
        ..Welded::default()
    };
    // A single large part is welded in parallel, with tables of its own (`weld_part_with`).
    let single = g.parts.len() == 1 && g.parts[0].indices.len() >= parallel;
    let mut table = Table::new(if single { 0 } else { upper });
    // Symbols in order of first appearance.
    let mut symbols: Vec<&str> = Vec::new();
    for p in &g.parts {
        if !symbols.contains(&p.material_symbol.as_str()) {
            symbols.push(&p.material_symbol);
        }
    }
    for symbol in symbols {
        let first = out.indices.len();
        for part in g.parts.iter().filter(|p| p.material_symbol == symbol) {
            weld_part_with(part, &mut out, &mut table, single);
        }
        let count = out.indices.len() - first;
        if count > 0 {
            out.submeshes.push((symbol.to_string(), first, count));
        }
    }
    out
}

/// A geometry of one part with at least this many corners is welded in parallel (a table of
/// first uses per thread, sharded by the vertices' weld hash); the result is the serial one.
pub const PARALLEL_WELD_CORNERS: usize = 1 << 16;

/// Welds a part into `out` through `table`, or, when it is the geometry's only part and
/// `parallel`, in parallel with tables of its own ([`first_use_by`]).
fn weld_part_with(part: &Part, out: &mut Welded, table: &mut Table, parallel: bool) {
    let (normals, broken) = part_normals(part);
    // Only vertices that a kept triangle uses reach the mesh; the count is of those.
    let mut repaired = vec![false; part.positions.len()];
    let mut remap = vec![NONE; part.positions.len()];
    let p = &part.positions;
    // In parallel: which triangles are kept, and each vertex's weld hash (the same values as
    // computed one by one, so the weld itself is unchanged).
    let keep: Vec<bool> = part
        .indices
        .par_chunks_exact(3)
        .map(|t| !degenerate(p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]))
        .collect();
    let keep_uv = out.uvs.is_some();
    let keep_color = out.colors.is_some();
    let color_of = |i: usize| part.colors.as_ref().map_or(WHITE, |c| c[i]);
    let hashes: Vec<u64> = (0..p.len())
        .into_par_iter()
        .map(|i| {
            let uv = part.uvs.as_ref().map_or([0.0; 2], |u| u[i]);
            let (key, len) = weld_key(p[i], normals[i], uv, keep_uv);
            if keep_color {
                let mut words = [0u32; 12];
                words[..len].copy_from_slice(&key[..len]);
                for (k, c) in color_of(i).into_iter().enumerate() {
                    words[len + k] = canon(c).to_bits();
                }
                return hash_words(&words[..len + 4]);
            }
            hash_words(&key[..len])
        })
        .collect();
    let mut dropped = 0;
    if parallel && out.positions.is_empty() && part.indices.len() < NONE as usize {
        // The part's vertices in order of first use by a kept triangle (`remap` holds each
        // one's place in that order). Numbering them by first use of their welded value gives
        // the vertex ids the serial loop below gives the corners, in the same order: a value's
        // first corner is the first corner of the first of its vertices in this order. So the
        // parallel numbering sees each vertex once, not each corner (six times as many on a
        // typical mesh).
        let mut order: Vec<u32> = Vec::with_capacity(p.len());
        for (t, _) in part.indices.chunks_exact(3).zip(&keep).filter(|(_, &k)| k) {
            for &i in t {
                let slot = &mut remap[i as usize];
                if *slot == NONE {
                    *slot = order.len() as u32;
                    order.push(i);
                }
            }
        }
        let uv_of = |i: usize| part.uvs.as_ref().map_or([0.0; 2], |u| u[i]);
        // The welded value: the weld key's words, then the colour's when the mesh keeps
        // colours (as `insert_vertex` compares them).
        let value = |i: u32| {
            let i = i as usize;
            let (key, len) = weld_key(p[i], normals[i], uv_of(i), keep_uv);
            let color = if keep_color {
                color_of(i).map(|c| canon(c).to_bits())
            } else {
                [0; 4]
            };
            (key, len, color)
        };
        // `order` becomes each of its vertices' welded number, in place.
        let capacity = order.len();
        let mut numbers = order;
        let firsts = first_use_by(
            &mut numbers,
            |i| hashes[i as usize],
            |a, b| a == b || value(a) == value(b),
            capacity,
        );
        let canonical_of = |i: u32| {
            let i = i as usize;
            canonical(p[i], normals[i], uv_of(i))
        };
        out.positions = firsts.par_iter().map(|&i| canonical_of(i).0).collect();
        out.normals = firsts.par_iter().map(|&i| canonical_of(i).1).collect();
        if let Some(u) = out.uvs.as_mut() {
            *u = firsts.par_iter().map(|&i| canonical_of(i).2).collect();
        }
        if let Some(c) = out.colors.as_mut() {
            *c = firsts
                .par_iter()
                .map(|&i| color_of(i as usize).map(canon))
                .collect();
        }
        // A source vertex's welded id, for the vertices that a kept triangle uses. A welded
        // triangle with a repeated vertex is dropped.
        let welded = |i: u32| numbers[remap[i as usize] as usize];
        let distinct = |t: &[u32; 3]| t[0] != t[1] && t[1] != t[2] && t[0] != t[2];
        let mut tris: Vec<[u32; 3]> = Vec::new();
        part.indices
            .par_chunks_exact(3)
            .zip(keep.par_iter())
            .map(|(t, &k)| {
                if !k {
                    return [NONE; 3];
                }
                let t = [welded(t[0]), welded(t[1]), welded(t[2])];
                if distinct(&t) {
                    t
                } else {
                    [NONE; 3]
                }
            })
            .collect_into_vec(&mut tris);
        if broken > 0 {
            for (source, t) in part.indices.chunks_exact(3).zip(&tris) {
                if t[0] != NONE {
                    for &i in source {
                        repaired[i as usize] = true;
                    }
                }
            }
        }
        tris.retain(|t| t[0] != NONE);
        dropped = keep.len() - tris.len();
        out.indices = tris.into_flattened();
    } else {
        for (t, &kept) in part.indices.chunks_exact(3).zip(&keep) {
            let [a, b, c] = [t[0] as usize, t[1] as usize, t[2] as usize];
            if !kept {
                dropped += 1;
                continue;
            }
            let mut tri = [0u32; 3];
            for (k, &i) in [a, b, c].iter().enumerate() {
                if remap[i] == NONE {
                    let uv = part.uvs.as_ref().map_or([0.0; 2], |u| u[i]);
                    let attrs = (normals[i], uv, color_of(i));
                    remap[i] = insert_vertex(out, table, p[i], attrs, hashes[i]);
                }
                tri[k] = remap[i];
            }
            // Equal welded vertices mean equal positions, which `degenerate` has already dropped;
            // the check stays so that the invariant does not rest on that reasoning alone.
            if tri[0] != tri[1] && tri[1] != tri[2] && tri[0] != tri[2] {
                out.indices.extend_from_slice(&tri);
                if broken > 0 {
                    for i in [a, b, c] {
                        repaired[i] = true;
                    }
                }
            } else {
                dropped += 1;
            }
        }
    }
    if broken > 0 {
        let given = part.normals.as_deref().unwrap_or(&[]);
        out.repairs.normals += repaired
            .iter()
            .zip(given)
            .filter(|&(&used, &n)| {
                let l = Vec3::from(n).length();
                used && !(l.is_finite() && l > 1e-20)
            })
            .count();
    }
    out.repairs.degenerate_triangles += dropped;
}

/// Numbers `items` by first use of their value, as [`crate::collada::geometry`]'s de-indexing
/// does for index tuples, for values compared through `eq` (true when two items' values are
/// equal) and hashed by `hash`: each item becomes the number of its value among the distinct
/// values in order of first occurrence, and the returned list holds, per number, the item that
/// first had it, whatever the thread count: one open-addressing [`Table`] of first positions
/// per shard of the values ([`crate::shard`]; the slots use the hash's low bits), for about
/// `capacity / shards` values each.
fn first_use_by(
    items: &mut [u32],
    hash: impl Fn(u32) -> u64 + Sync,
    eq: impl Fn(u32, u32) -> bool + Sync,
    capacity: usize,
) -> Vec<u32> {
    use std::sync::atomic::Ordering;
    let n = items.len();
    crate::shard::first_uses(items, |shard, shards, items, first| {
        let shard_capacity = (capacity / shards + 16).min(n);
        let mut table = Table::new(shard_capacity);
        let mut entries = 0usize;
        for (i, &item) in items.iter().enumerate() {
            let h = hash(item);
            if crate::shard::owner(h, shards) != shard {
                continue;
            }
            let at = match table.find(h, |pos| eq(items[pos as usize], item)) {
                Ok(pos) => pos,
                Err(slot) => {
                    table.set(slot, i as u32, h);
                    entries += 1;
                    if entries * 2 > table.slots.len() {
                        table = table.grown(|pos| hash(items[pos as usize]));
                    }
                    i as u32
                }
            };
            first[i].store(at, Ordering::Relaxed);
        }
    })
}

/// The welded vertex's attributes (canonical zeros, non-finite UVs as 0), as bits: the
/// words hashed (`len` of them: 8 with UVs, 6 without), and the attributes themselves.
#[inline]
fn weld_key(p: [f32; 3], n: [f32; 3], uv: [f32; 2], keep_uv: bool) -> ([u32; 8], usize) {
    let (p, n, uv) = canonical(p, n, uv);
    let mut key = [0u32; 8];
    for i in 0..3 {
        key[i] = p[i].to_bits();
        key[3 + i] = n[i].to_bits();
    }
    if keep_uv {
        key[6] = uv[0].to_bits();
        key[7] = uv[1].to_bits();
        (key, 8)
    } else {
        (key, 6)
    }
}

#[inline]
fn canonical(p: [f32; 3], n: [f32; 3], uv: [f32; 2]) -> ([f32; 3], [f32; 3], [f32; 2]) {
    // Non-finite UVs would weld by bits but sample garbage; they become 0.
    (
        p.map(canon),
        n.map(canon),
        uv.map(|v| if v.is_finite() { canon(v) } else { 0.0 }),
    )
}

/// Colour of a vertex of a part without colours, in a mesh that keeps them.
const WHITE: [f32; 4] = [1.0; 4];

/// Welds one vertex (position, then normal, UV and colour) whose [`weld_key`], followed by
/// its colour when the mesh keeps colours, hashes to `hash`.
fn insert_vertex(
    out: &mut Welded,
    table: &mut Table,
    p: [f32; 3],
    (n, uv, color): ([f32; 3], [f32; 2], [f32; 4]),
    hash: u64,
) -> u32 {
    let (p, n, uv) = canonical(p, n, uv);
    let color = color.map(canon);
    let bits3 = |v: [f32; 3]| v.map(f32::to_bits);
    let bits2 = |v: [f32; 2]| v.map(f32::to_bits);
    let bits4 = |v: [f32; 4]| v.map(f32::to_bits);
    let found = table.find(hash, |id| {
        let id = id as usize;
        bits3(out.positions[id]) == bits3(p)
            && bits3(out.normals[id]) == bits3(n)
            && out.uvs.as_ref().is_none_or(|u| bits2(u[id]) == bits2(uv))
            && out
                .colors
                .as_ref()
                .is_none_or(|c| bits4(c[id]) == bits4(color))
    });
    match found {
        Ok(id) => id,
        Err(slot) => {
            let id = out.positions.len() as u32;
            out.positions.push(p);
            out.normals.push(n);
            if let Some(u) = out.uvs.as_mut() {
                u.push(uv);
            }
            if let Some(c) = out.colors.as_mut() {
                c.push(color);
            }
            table.set(slot, id, hash);
            id
        }
    }
}

/// MikkTSpace input: the welded mesh as a triangle list, tangents written per corner.
struct Mikk<'a> {
    w: &'a Welded,
    uvs: &'a [[f32; 2]],
    corner_tangents: Vec<[f32; 4]>,
}

impl Mikk<'_> {
    fn vertex(&self, face: usize, vert: usize) -> usize {
        self.w.indices[face * 3 + vert] as usize
    }
}

impl mikktspace::Geometry for Mikk<'_> {
    fn num_faces(&self) -> usize {
        self.w.indices.len() / 3
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.w.positions[self.vertex(face, vert)]
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.w.normals[self.vertex(face, vert)]
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.uvs
            .get(self.vertex(face, vert))
            .copied()
            .unwrap_or([0.0; 2])
    }
    fn set_tangent_encoded(&mut self, tangent: [f32; 4], face: usize, vert: usize) {
        if let Some(t) = self.corner_tangents.get_mut(face * 3 + vert) {
            *t = tangent;
        }
    }
}

/// A unit tangent with a ±1 sign: MikkTSpace's where it is usable, otherwise any unit vector
/// perpendicular to the normal (degenerate UVs), so the shader never sees NaN; and whether it
/// had to be replaced.
fn sane_tangent(t: [f32; 4], n: [f32; 3]) -> ([f32; 4], bool) {
    let sign = if t[3] < 0.0 { -1.0 } else { 1.0 };
    let v = Vec3::new(t[0], t[1], t[2]);
    let l = v.length();
    let usable = l.is_finite() && l > 1e-12;
    let v = if usable {
        v / l
    } else {
        Vec3::from(n).any_orthonormal_vector()
    };
    ([canon(v.x), canon(v.y), canon(v.z), sign], !usable)
}

/// Step 4: MikkTSpace tangents per corner; a vertex whose corners disagree is split, then
/// the mesh is welded again on (vertex, tangent).
pub fn tangents(w: Welded) -> Welded {
    let corners = w.indices.len();
    let uvs: &[[f32; 2]] = w.uvs.as_deref().unwrap_or(&[]);
    let mut mikk = Mikk {
        w: &w,
        uvs,
        corner_tangents: vec![[0.0; 4]; corners],
    };
    if corners == 0 || !mikktspace::generate_tangents(&mut mikk) {
        // Nothing usable: fall back per corner below (all zero → perpendicular to the normal).
        mikk.corner_tangents.iter_mut().for_each(|t| *t = [0.0; 4]);
    }
    let corner_tangents = mikk.corner_tangents;
    // A vertex none of whose triangles has texture-coordinate area has no tangent frame to
    // speak of: MikkTSpace (or the fallback below) picks a unit tangent perpendicular to the
    // normal. Such vertices are counted.
    let mut framed = vec![false; w.positions.len()];
    for t in w.indices.chunks_exact(3) {
        let uv = |i: u32| uvs.get(i as usize).copied().unwrap_or([0.0; 2]);
        let (a, b, c) = (uv(t[0]), uv(t[1]), uv(t[2]));
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
        if area.is_finite() && area.abs() > 1e-12 {
            for &i in t {
                framed[i as usize] = true;
            }
        }
    }

    let mut out = Welded {
        uvs: w.uvs.as_ref().map(|_| Vec::new()),
        colors: w.colors.as_ref().map(|_| Vec::new()),
        tangents: Some(Vec::new()),
        submeshes: w.submeshes.clone(),
        repairs: w.repairs,
        ..Welded::default()
    };
    let mut source: Vec<u32> = Vec::new(); // old vertex of each new vertex
    let mut new_tangents: Vec<[f32; 4]> = Vec::new();
    let mut table = Table::new(corners);
    let mut indices = Vec::with_capacity(corners);
    for (corner, &v) in w.indices.iter().enumerate() {
        let (t, replaced) = sane_tangent(corner_tangents[corner], w.normals[v as usize]);
        let tb = t.map(f32::to_bits);
        let key = [v, tb[0], tb[1], tb[2], tb[3]];
        let h = hash_words(&key);
        let found = table.find(h, |id| {
            source[id as usize] == v && new_tangents[id as usize].map(f32::to_bits) == tb
        });
        let id = match found {
            Ok(id) => id,
            Err(slot) => {
                let id = source.len() as u32;
                source.push(v);
                new_tangents.push(t);
                table.set(slot, id, h);
                out.repairs.tangents += usize::from(replaced || !framed[v as usize]);
                id
            }
        };
        indices.push(id);
    }
    drop(table);
    out.indices = indices;
    out.positions = source.iter().map(|&v| w.positions[v as usize]).collect();
    out.normals = source.iter().map(|&v| w.normals[v as usize]).collect();
    if let Some(u) = &w.uvs {
        out.uvs = Some(source.iter().map(|&v| u[v as usize]).collect());
    }
    if let Some(c) = &w.colors {
        out.colors = Some(source.iter().map(|&v| c[v as usize]).collect());
    }
    out.tangents = Some(new_tangents);
    out
}

/// Work meshopt's vertex-cache optimisation may spend per index, in units of
/// [`vertex_cache_cost`]. Each triangle it emits rescores the live triangles of the vertices in
/// its cache, so its time grows with the sum of squared vertex valences: linear for real meshes
/// (valence about 6), quadratic for a fan of a million triangles or a million copies of one
/// triangle, which would take hours. Such chunks of triangles keep their order.
pub const MAX_VERTEX_CACHE_COST_PER_INDEX: u64 = 256;

/// The sum of squared vertex valences of a triangle list (`valence` is scratch, one slot per
/// vertex, left zeroed).
pub fn vertex_cache_cost(indices: &[u32], valence: &mut [u64]) -> u64 {
    for &i in indices {
        valence[i as usize] += 1;
    }
    let mut cost = 0u64;
    for &i in indices {
        let v = std::mem::take(&mut valence[i as usize]);
        cost = cost.saturating_add(v * v);
    }
    cost
}

/// Triangles per chunk of a submesh that meshopt's vertex cache and overdraw optimisers see at
/// once. Chunks are optimised independently (in parallel) and stay in order; both optimisers
/// are local (a 16-entry cache, clusters of a few triangles), so cutting a big submesh into
/// chunks this large barely changes the result. The size is fixed, so the output does not
/// depend on the thread count.
pub const OPTIMISE_CHUNK_TRIANGLES: usize = 1 << 18;

/// The FIFO size [`VertexCache::Fifo`] orders for: 16 entries, the size meshoptimizer's
/// documentation suggests and its analysis models as a plain FIFO.
pub const FIFO_SIZE: u32 = 16;

/// Vertex cache (where its cost is linear, [`MAX_VERTEX_CACHE_COST_PER_INDEX`]) and overdraw
/// optimisation of one chunk of triangles, on a compact local numbering of its vertices.
/// `local` is scratch, one slot per mesh vertex, all [`NONE`]; it is left so.
fn optimise_chunk(
    chunk: &mut [u32],
    positions: &[[f32; 3]],
    local: &mut [u32],
    vertex_cache: VertexCache,
) {
    let mut global: Vec<u32> = Vec::new();
    for i in chunk.iter_mut() {
        let slot = &mut local[*i as usize];
        if *slot == NONE {
            *slot = global.len() as u32;
            global.push(*i);
        }
        *i = *slot;
    }
    for &g in &global {
        local[g as usize] = NONE;
    }
    let mut valence = vec![0u64; global.len()];
    if vertex_cache_cost(chunk, &mut valence)
        <= MAX_VERTEX_CACHE_COST_PER_INDEX * chunk.len() as u64
    {
        match vertex_cache {
            VertexCache::Fifo => {
                meshopt::optimize_vertex_cache_fifo_in_place(chunk, global.len(), FIFO_SIZE)
            }
            VertexCache::Table => meshopt::optimize_vertex_cache_in_place(chunk, global.len()),
        }
    }
    drop(valence);
    let local_positions: Vec<[f32; 3]> = global.iter().map(|&g| positions[g as usize]).collect();
    if let Ok(adapter) =
        meshopt::VertexDataAdapter::new(meshopt::typed_to_bytes(&local_positions), 12, 0)
    {
        meshopt::optimize_overdraw_in_place(chunk, &adapter, 1.05);
    }
    for i in chunk.iter_mut() {
        *i = global[*i as usize];
    }
}

/// Step 5: meshopt vertex cache and overdraw (threshold 1.05) per submesh, then vertex fetch
/// order: vertices renumbered in order of first use, which is what meshopt's
/// `optimizeVertexFetchRemap` computes, applied here to each of the separate streams.
pub fn optimise(w: &mut Welded, vertex_cache: VertexCache) {
    let n = w.vertex_count();
    if n == 0 {
        return;
    }
    let positions = &w.positions;
    for &(_, first, count) in &w.submeshes {
        w.indices[first..first + count]
            .par_chunks_mut(3 * OPTIMISE_CHUNK_TRIANGLES)
            .for_each_init(
                || vec![NONE; n],
                |local, chunk| optimise_chunk(chunk, positions, local, vertex_cache),
            );
    }
    // Vertex fetch: number vertices in order of first use (every vertex is used); `old[new]`
    // is the vertex that becomes `new`.
    let mut remap = vec![NONE; n];
    let mut old: Vec<u32> = Vec::with_capacity(n);
    for i in w.indices.iter_mut() {
        let r = &mut remap[*i as usize];
        if *r == NONE {
            *r = old.len() as u32;
            old.push(*i);
        }
        *i = *r;
    }
    drop(remap);
    fn permute<T: Copy + Send + Sync>(v: &mut Vec<T>, old: &[u32]) {
        *v = old.par_iter().map(|&o| v[o as usize]).collect();
    }
    permute(&mut w.positions, &old);
    permute(&mut w.normals, &old);
    if let Some(u) = w.uvs.as_mut() {
        permute(u, &old);
    }
    if let Some(t) = w.tangents.as_mut() {
        permute(t, &old);
    }
    if let Some(c) = w.colors.as_mut() {
        permute(c, &old);
    }
}

/// Step 6: the pack's mesh. Each stream is dropped as soon as its blob is made, so the copy
/// costs one stream of memory at a time, not the whole mesh.
pub fn pack(name: &str, w: Welded) -> format::Mesh {
    let Welded {
        positions,
        normals,
        uvs,
        tangents,
        colors,
        indices,
        submeshes,
        repairs: _,
    } = w;
    // Bounds in parallel: min and max are exact, so the reduction's order does not matter.
    fn bounds(points: impl Iterator<Item = [f32; 3]>) -> Aabb {
        let mut b = Aabb::EMPTY;
        for p in points {
            b.extend(p);
        }
        b
    }
    const PIECE: usize = 1 << 15;
    let union = |a: Aabb, b: Aabb| a.union(&b);
    let aabb_of = |indices: &[u32]| {
        indices
            .par_chunks(PIECE)
            .map(|c| bounds(c.iter().map(|&i| positions[i as usize])))
            .reduce(|| Aabb::EMPTY, union)
    };
    let aabb = positions
        .par_chunks(PIECE)
        .map(|c| bounds(c.iter().copied()))
        .reduce(|| Aabb::EMPTY, union);
    let submeshes = submeshes
        .iter()
        .map(|(symbol, first, count)| format::Submesh {
            first_index: *first as u32,
            index_count: *count as u32,
            material_symbol: symbol.clone(),
            aabb: aabb_of(&indices[*first..first + count]),
        })
        .collect();
    let vertex_count = positions.len();
    let index_count = indices.len();
    let positions = Blob::from_f32_vec(positions);
    let normals = Blob::from_f32_vec(normals);
    let tangents = tangents.map(Blob::from_f32_vec);
    let uvs = uvs.map(Blob::from_f32_vec);
    let colors = colors.map(Blob::from_f32_vec);
    let (index_format, indices) = if vertex_count <= 65535 {
        (IndexFormat::U16, u16_blob(&indices))
    } else {
        (
            IndexFormat::U32,
            Blob {
                len: (index_count * 4) as u32,
                words: indices,
            },
        )
    };
    format::Mesh {
        name: name.to_string(),
        vertex_count: vertex_count as u32,
        positions,
        normals,
        tangents,
        uvs,
        colors,
        index_format,
        index_count: index_count as u32,
        indices,
        submeshes,
        aabb,
    }
}

/// Indices below 65536 as little-endian u16s, two per word.
fn u16_blob(indices: &[u32]) -> Blob {
    Blob {
        words: indices
            .chunks(2)
            .map(|c| (c[0] & 0xffff) | (c.get(1).map_or(0, |&i| i & 0xffff) << 16))
            .collect(),
        len: (indices.len() * 2) as u32,
    }
}

/// Reads a mesh's indices back as u32 (for tests and tools).
pub fn indices_of(mesh: &format::Mesh) -> Vec<u32> {
    let bytes = mesh.indices.to_bytes();
    match mesh.index_format {
        IndexFormat::U16 => bytes
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]) as u32)
            .collect(),
        IndexFormat::U32 => bytes
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Instance, Material, Slot, TextureRef};

    fn part(symbol: &str, positions: Vec<[f32; 3]>, indices: Vec<u32>) -> Part {
        Part {
            material_symbol: symbol.into(),
            positions,
            normals: None,
            uvs: None,
            colors: None,
            indices,
        }
    }

    fn geometry(parts: Vec<Part>) -> Geometry {
        Geometry {
            id: "g".into(),
            parts,
        }
    }

    fn consolidated(parts: Vec<Part>, needs: Needs) -> (format::Mesh, Repairs) {
        consolidate_geometry(
            Path::new("t.dae"),
            &geometry(parts),
            needs,
            VertexCache::default(),
        )
        .unwrap()
    }

    fn mesh(parts: Vec<Part>, needs: Needs) -> format::Mesh {
        consolidated(parts, needs).0
    }

    fn repairs(parts: Vec<Part>, needs: Needs) -> Repairs {
        consolidated(parts, needs).1
    }

    fn f32s(b: &Blob) -> Vec<f32> {
        b.to_bytes()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    }

    const CORNERS: [[f32; 3]; 8] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 1.0],
    ];
    /// Counter-clockwise from outside, with the face normal.
    const FACES: [([usize; 4], [f32; 3]); 6] = [
        ([0, 3, 2, 1], [0.0, 0.0, -1.0]),
        ([4, 5, 6, 7], [0.0, 0.0, 1.0]),
        ([0, 1, 5, 4], [0.0, -1.0, 0.0]),
        ([3, 7, 6, 2], [0.0, 1.0, 0.0]),
        ([0, 4, 7, 3], [-1.0, 0.0, 0.0]),
        ([1, 2, 6, 5], [1.0, 0.0, 0.0]),
    ];

    /// A unit cube as a triangle soup: 36 vertices, one per corner of each triangle (the worst
    /// a front end could hand over), with per-face normals and per-face UVs when asked.
    fn soup_cube(normals: bool, uvs: bool) -> Part {
        let quad_uv = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let mut p = part("m", vec![], vec![]);
        let (mut ns, mut ts) = (vec![], vec![]);
        for (face, n) in FACES {
            for k in [0, 1, 2, 0, 2, 3] {
                p.indices.push(p.positions.len() as u32);
                p.positions.push(CORNERS[face[k]]);
                ns.push(n);
                ts.push(quad_uv[k]);
            }
        }
        p.normals = normals.then_some(ns);
        p.uvs = uvs.then_some(ts);
        p
    }

    #[test]
    fn parallel_weld_gives_the_serial_mesh() {
        // Many soup cubes, shifted so that some coincide, with a degenerate triangle, a -0.0
        // and a broken normal among them: welded in parallel or one corner at a time, the same
        // vertices in the same order, the same triangles and the same repairs.
        let mut big = part("m", vec![], vec![]);
        let (mut ns, mut ts) = (vec![], vec![]);
        for k in 0..300usize {
            let c = soup_cube(true, true);
            let base = big.positions.len() as u32;
            let shift = (k % 97) as f32;
            big.positions
                .extend(c.positions.iter().map(|p| [p[0] + shift, p[1], p[2]]));
            ns.extend(c.normals.unwrap());
            ts.extend(c.uvs.unwrap());
            big.indices.extend(c.indices.iter().map(|i| i + base));
        }
        big.positions[5] = [-0.0, 0.0, 0.0];
        ns[7] = [0.0; 3];
        big.indices.extend([0, 0, 1]);
        big.normals = Some(ns);
        big.uvs = Some(ts);
        // Colours that split some welds (every third vertex red) and keep others.
        big.colors = Some(
            (0..big.positions.len())
                .map(|i| {
                    if i % 3 == 0 {
                        [1.0, 0.0, 0.0, 1.0]
                    } else {
                        [1.0; 4]
                    }
                })
                .collect(),
        );
        let g = geometry(vec![big]);
        let needs = Needs {
            uvs: true,
            tangents: false,
            colors: true,
        };
        let serial = weld_with(&g, needs, usize::MAX);
        let parallel = weld_with(&g, needs, 0);
        assert!(serial.positions.len() < g.parts[0].positions.len() / 2);
        assert_eq!(serial.indices, parallel.indices);
        assert_eq!(serial.submeshes, parallel.submeshes);
        assert_eq!(serial.repairs, parallel.repairs);
        assert!(serial.repairs.degenerate_triangles > 0 && serial.repairs.normals > 0);
        let bits = |v: &[[f32; 3]]| v.iter().map(|x| x.map(f32::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(&serial.positions), bits(&parallel.positions));
        assert_eq!(bits(&serial.normals), bits(&parallel.normals));
        assert_eq!(serial.colors, parallel.colors);
        assert_eq!(
            serial.uvs.as_ref().map(|u| u.len()),
            parallel.uvs.as_ref().map(|u| u.len())
        );
        assert_eq!(
            serial
                .uvs
                .unwrap()
                .iter()
                .map(|x| x.map(f32::to_bits))
                .collect::<Vec<_>>(),
            parallel
                .uvs
                .unwrap()
                .iter()
                .map(|x| x.map(f32::to_bits))
                .collect::<Vec<_>>()
        );
    }

    #[test]
    fn cube_with_face_normals_welds_to_24_vertices() {
        let m = mesh(vec![soup_cube(true, false)], Needs::default());
        assert_eq!(m.vertex_count, 24);
        assert_eq!(m.index_count, 36);
        assert_eq!(m.index_format, IndexFormat::U16);
        assert!(m.uvs.is_none() && m.tangents.is_none());
        assert_eq!(
            m.aabb,
            Aabb {
                min: [0.0; 3],
                max: [1.0; 3]
            }
        );
    }

    #[test]
    fn cube_without_normals_welds_to_8_vertices_with_diagonal_normals() {
        // Generated normals are smooth by position, so the 8 corners stay 8 vertices; the
        // angle weighting (90° per face at every corner, however the quads are split) makes
        // each normal the exact diagonal.
        let m = mesh(vec![soup_cube(false, false)], Needs::default());
        assert_eq!(m.vertex_count, 8);
        let p = f32s(&m.positions);
        let n = f32s(&m.normals);
        for v in 0..8 {
            let dir = Vec3::new(p[3 * v] - 0.5, p[3 * v + 1] - 0.5, p[3 * v + 2] - 0.5).normalize();
            let got = Vec3::new(n[3 * v], n[3 * v + 1], n[3 * v + 2]);
            assert!((got - dir).length() < 1e-5, "vertex {v}: {got} vs {dir}");
        }
    }

    #[test]
    fn colours_weld_with_the_other_attributes_and_only_when_needed() {
        // Two triangles sharing an edge whose shared corners differ in colour: 6 vertices with
        // colours kept, 4 without (and no stream).
        let mut p = part(
            "m",
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            vec![0, 1, 2, 3, 4, 5],
        );
        let red = [1.0, 0.0, 0.0, 1.0];
        let blue = [0.0, 0.0, 1.0, 0.5];
        p.colors = Some(vec![red, red, red, blue, blue, blue]);
        let needs = Needs {
            colors: true,
            ..Needs::default()
        };
        let with = mesh(vec![p.clone()], needs);
        assert_eq!(with.vertex_count, 6);
        let c = f32s(with.colors.as_ref().unwrap());
        assert_eq!(c.len(), 6 * 4);
        // Every colour is one of the two, whatever order meshopt chose.
        assert!(c.chunks_exact(4).all(|v| v == red || v == blue), "{c:?}");
        let without = mesh(vec![p.clone()], Needs::default());
        assert_eq!(without.vertex_count, 4);
        assert!(without.colors.is_none());
        // A part without colours in a mesh that keeps them is white.
        let mut plain = p.clone();
        plain.colors = None;
        plain.material_symbol = "n".into();
        let mixed = mesh(vec![p, plain], needs);
        let c = f32s(mixed.colors.as_ref().unwrap());
        assert!(c.chunks_exact(4).any(|v| v == [1.0; 4]), "{c:?}");
        // Tangent generation keeps them.
        let t = mesh(
            vec![soup_cube(true, true)],
            Needs {
                uvs: true,
                tangents: true,
                colors: true,
            },
        );
        assert_eq!(t.colors.as_ref().unwrap().len, t.vertex_count * 16);
    }

    #[test]
    fn uvs_kept_only_when_needed() {
        // Per-face UVs on a cube with face normals: 24 vertices either way (the UVs do not
        // split more), but the stream is only there when a material has a texture.
        let with = mesh(
            vec![soup_cube(true, true)],
            Needs {
                uvs: true,
                tangents: false,
                colors: false,
            },
        );
        assert_eq!(with.vertex_count, 24);
        assert_eq!(with.uvs.as_ref().unwrap().len, 24 * 8);
        let without = mesh(vec![soup_cube(true, true)], Needs::default());
        assert!(without.uvs.is_none());
        // Without normals (generated smooth by position), UVs are what splits the 8 positions:
        // with UVs kept, one vertex per distinct (position, UV) pair (20 of them: some corners
        // have the same UV on two faces), with UVs dropped they weld back to 8.
        let soup = soup_cube(false, true);
        let pairs: std::collections::BTreeSet<_> = soup
            .positions
            .iter()
            .zip(soup.uvs.as_ref().unwrap())
            .map(|(p, t)| (p.map(f32::to_bits), t.map(f32::to_bits)))
            .collect();
        assert_eq!(pairs.len(), 20);
        let gen_uv = mesh(
            vec![soup_cube(false, true)],
            Needs {
                uvs: true,
                tangents: false,
                colors: false,
            },
        );
        assert_eq!(gen_uv.vertex_count, 20);
        let gen = mesh(vec![soup_cube(false, true)], Needs::default());
        assert_eq!(gen.vertex_count, 8);
    }

    #[test]
    fn negative_zero_welds_with_zero() {
        let mut a = part(
            "m",
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [-0.0, 0.0, -0.0],
            ],
            vec![0, 1, 2, 3, 1, 2],
        );
        a.normals = Some(vec![
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 1.0],
            [-0.0, 0.0, 1.0],
            [0.0, -0.0, 1.0],
        ]);
        let m = mesh(vec![a], Needs::default());
        assert_eq!(m.vertex_count, 3);
        assert!(f32s(&m.positions)
            .iter()
            .all(|v| v.to_bits() != (-0.0f32).to_bits()));
    }

    #[test]
    fn degenerate_triangles_and_unreferenced_vertices_are_dropped() {
        let p = part(
            "m",
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [2.0, 0.0, 0.0], // collinear with 0 and 1
                [0.0, 0.0, 0.0], // same position as 0
                [9.0, 9.0, 9.0], // unreferenced
            ],
            vec![
                0, 1, 2, // kept
                0, 0, 1, // repeated index
                0, 1, 3, // zero area (collinear)
                4, 0, 2, // repeated position
            ],
        );
        let m = mesh(vec![p.clone()], Needs::default());
        assert_eq!(m.index_count, 3);
        assert_eq!(m.vertex_count, 3);
        // Dropped, but never silently (issues 9 and 10): counted, and a warning says so.
        let r = repairs(vec![p], Needs::default());
        assert_eq!(
            r,
            Repairs {
                degenerate_triangles: 3,
                ..Repairs::default()
            }
        );
        assert_eq!(
            r.warnings("g"),
            ["library_geometries/geometry[@id=g]: 3 degenerate triangles dropped (zero area or a repeated corner)"]
        );
        assert_eq!(
            m.aabb,
            Aabb {
                min: [0.0; 3],
                max: [1.0, 1.0, 0.0]
            }
        );
        assert!(degenerate([0.0; 3], [1.0, 0.0, 0.0], [0.5, 1e-9, 0.0]));
        assert!(!degenerate([0.0; 3], [1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0]));
    }

    #[test]
    fn parts_merge_by_symbol_and_share_vertices() {
        let quad = |s: &str, z: f32, flip: bool| {
            let mut p = part(
                s,
                vec![[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]],
                if flip {
                    vec![0, 2, 1, 0, 3, 2]
                } else {
                    vec![0, 1, 2, 0, 2, 3]
                },
            );
            p.normals = Some(vec![[0.0, 0.0, 1.0]; 4]);
            p
        };
        // Two parts with symbol "a" (one triangle each, sharing an edge), one with "b".
        let mut a1 = quad("a", 0.0, false);
        a1.indices.truncate(3);
        let mut a2 = quad("a", 0.0, false);
        a2.indices.drain(..3);
        let b = quad("b", 1.0, false);
        let m = mesh(vec![a1, b, a2], Needs::default());
        assert_eq!(m.submeshes.len(), 2);
        assert_eq!(m.submeshes[0].material_symbol, "a");
        assert_eq!(m.submeshes[0].index_count, 6);
        assert_eq!(m.submeshes[1].material_symbol, "b");
        assert_eq!(m.submeshes[1].first_index, 6);
        assert_eq!(m.vertex_count, 8); // the shared edge of "a" welded
        assert_eq!(
            m.submeshes[0].aabb,
            Aabb {
                min: [0.0; 3],
                max: [1.0, 1.0, 0.0]
            }
        );
        assert_eq!(
            m.submeshes[1].aabb,
            Aabb {
                min: [0.0, 0.0, 1.0],
                max: [1.0; 3]
            }
        );
    }

    #[test]
    fn broken_normals_are_repaired_never_nan() {
        let mut p = part(
            "m",
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            vec![0, 1, 2],
        );
        p.normals = Some(vec![[0.0, 0.0, 2.0], [0.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0]]);
        let m = mesh(vec![p.clone()], Needs::default());
        assert_eq!(
            f32s(&m.normals),
            vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0]
        );
        let r = repairs(vec![p], Needs::default());
        assert_eq!((r.normals, r.degenerate_triangles, r.tangents), (2, 0, 0));
        let w = r.warnings("g");
        assert_eq!(w.len(), 1);
        assert!(
            w[0].contains("2 zero-length or non-finite normals replaced"),
            "{w:?}"
        );
    }

    #[test]
    fn out_of_range_index_is_an_error() {
        let p = part("m", vec![[0.0; 3]; 3], vec![0, 1, 3]);
        let err = consolidate_geometry(
            Path::new("t.dae"),
            &geometry(vec![p]),
            Needs::default(),
            VertexCache::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("geometry[@id=g]") && err.contains("index 3"),
            "{err}"
        );
    }

    /// A rows × cols grid of vertices (quads between them).
    fn grid(rows: u32, cols: u32) -> Part {
        let mut p = part("m", vec![], vec![]);
        for r in 0..rows {
            for c in 0..cols {
                p.positions.push([c as f32, r as f32, 0.0]);
            }
        }
        for r in 0..rows - 1 {
            for c in 0..cols - 1 {
                let i = r * cols + c;
                p.indices
                    .extend_from_slice(&[i, i + 1, i + cols + 1, i, i + cols + 1, i + cols]);
            }
        }
        p
    }

    #[test]
    fn index_width_follows_vertex_count() {
        let small = mesh(vec![grid(3, 21845)], Needs::default());
        assert_eq!(small.vertex_count, 65535);
        assert_eq!(small.index_format, IndexFormat::U16);
        assert_eq!(small.indices.len, small.index_count * 2);
        let big = mesh(vec![grid(2, 32768)], Needs::default());
        assert_eq!(big.vertex_count, 65536);
        assert_eq!(big.index_format, IndexFormat::U32);
        assert_eq!(big.indices.len, big.index_count * 4);
        assert_eq!(indices_of(&big).into_iter().max(), Some(65535));
    }

    /// Triangles as sets of positions, rotation-normalised, for order-independent comparison.
    fn triangles(m: &format::Mesh) -> Vec<[[u32; 3]; 3]> {
        let p = f32s(&m.positions);
        let idx = indices_of(m);
        let mut out: Vec<[[u32; 3]; 3]> = idx
            .chunks_exact(3)
            .map(|t| {
                let v = |i: u32| {
                    let i = i as usize * 3;
                    [p[i].to_bits(), p[i + 1].to_bits(), p[i + 2].to_bits()]
                };
                let tri = [v(t[0]), v(t[1]), v(t[2])];
                let k = (0..3).min_by_key(|&k| tri[k]).unwrap();
                [tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]]
            })
            .collect();
        out.sort();
        out
    }

    #[test]
    fn optimisation_keeps_every_triangle_and_its_winding() {
        let g = grid(20, 30);
        let m = mesh(vec![g.clone()], Needs::default());
        let identity = pack("g", {
            let mut w = weld(&geometry(vec![g]), Needs::default());
            w.tangents = None;
            w
        });
        assert_eq!(m.index_count, 19 * 29 * 6);
        assert_eq!(triangles(&m), triangles(&identity));
        // Vertex fetch order: vertices appear in order of first use.
        let mut seen = 0;
        for i in indices_of(&m) {
            assert!(i <= seen);
            if i == seen {
                seen += 1;
            }
        }
    }

    #[test]
    fn both_vertex_cache_optimisers_keep_every_triangle_and_improve_a_scrambled_order() {
        // A 60 × 60 grid with its triangles in a scrambled order: each optimiser keeps the
        // same set of triangles (with their winding) and brings the transformed vertices per
        // triangle of a 16-entry FIFO well below the scrambled order's.
        let mut g = grid(60, 60);
        let mut tris: Vec<[u32; 3]> = g
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        let n = tris.len();
        for k in 0..n {
            tris.swap(k, (k * 7919 + 13) % n);
        }
        g.indices = tris.into_flattened();
        let welded = weld(&geometry(vec![g]), Needs::default());
        let atvr = |w: &Welded| {
            meshopt::analyze_vertex_cache(&w.indices, w.vertex_count(), FIFO_SIZE, 0, 0).atvr
        };
        let before = atvr(&welded);
        let sorted = |w: &Welded| {
            let mut t: Vec<[[u32; 3]; 3]> = w
                .indices
                .chunks_exact(3)
                .map(|t| {
                    // A triangle by its positions, rotated to start at its least corner.
                    let c = [0, 1, 2].map(|k| w.positions[t[k] as usize].map(f32::to_bits));
                    let r = (0..3).min_by_key(|&k| c[k]).unwrap();
                    [c[r], c[(r + 1) % 3], c[(r + 2) % 3]]
                })
                .collect();
            t.sort();
            t
        };
        for vc in VertexCache::ALL {
            let mut w = welded.clone();
            optimise(&mut w, vc);
            assert_eq!(sorted(&w), sorted(&welded), "{vc}");
            let after = atvr(&w);
            assert!(after < 0.75 * before, "{vc}: ATVR {before} -> {after}");
        }
    }

    #[test]
    fn tangents_follow_u_and_are_unit() {
        let mut p = part(
            "m",
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            vec![0, 1, 2, 0, 2, 3],
        );
        p.normals = Some(vec![[0.0, 0.0, 1.0]; 4]);
        p.uvs = Some(vec![[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]]);
        let m = mesh(
            vec![p.clone()],
            Needs {
                uvs: true,
                tangents: true,
                colors: false,
            },
        );
        assert_eq!(m.vertex_count, 4);
        let t = f32s(m.tangents.as_ref().unwrap());
        assert_eq!(t.len(), 16);
        for v in t.chunks_exact(4) {
            assert!(
                (Vec3::new(v[0], v[1], v[2]) - Vec3::X).length() < 1e-5,
                "{v:?}"
            );
            assert!(v[3] == 1.0 || v[3] == -1.0);
        }
        // No normal map, no tangents.
        assert!(mesh(
            vec![p],
            Needs {
                uvs: true,
                tangents: false,
                colors: false,
            }
        )
        .tangents
        .is_none());
    }

    #[test]
    fn tangents_without_uvs_are_finite() {
        let m = mesh(
            vec![soup_cube(true, false)],
            Needs {
                uvs: true,
                tangents: true,
                colors: false,
            },
        );
        let t = f32s(m.tangents.as_ref().unwrap());
        assert!(t.iter().all(|v| v.is_finite()));
        assert!(t
            .chunks_exact(4)
            .all(|v| (Vec3::new(v[0], v[1], v[2]).length() - 1.0).abs() < 1e-5));
        // Every tangent frame is degenerate without UVs: repaired, and counted.
        let needs = Needs {
            uvs: true,
            tangents: true,
            colors: false,
        };
        let r = repairs(vec![soup_cube(true, false)], needs);
        assert_eq!(r.tangents, m.vertex_count as usize);
        assert!(r.warnings("cube")[0].contains("degenerate tangent frame"));
        // With UVs of area, none is.
        assert_eq!(repairs(vec![soup_cube(true, true)], needs).tangents, 0);
    }

    fn textured(id: &str, diffuse: Option<usize>, normal: Option<usize>) -> Material {
        Material {
            id: id.into(),
            diffuse: Slot {
                color: [1.0; 4],
                texture: diffuse.map(|image| TextureRef { image }),
            },
            normal_map: normal.map(|image| TextureRef { image }),
            ..Material::fallback()
        }
    }

    #[test]
    fn needs_come_from_instance_bindings() {
        let mut scene = Scene {
            geometries: vec![
                geometry(vec![soup_cube(true, true)]),
                geometry(vec![soup_cube(true, true)]),
                geometry(vec![soup_cube(true, true)]),
            ],
            materials: vec![
                textured("plain", None, None),
                textured("tex", Some(0), None),
                textured("bumpy", Some(0), Some(1)),
            ],
            instances: vec![
                Instance {
                    node: 0,
                    geometry: 0,
                    bindings: vec![("m".into(), 0)],
                },
                Instance {
                    node: 0,
                    geometry: 1,
                    bindings: vec![("m".into(), 1)],
                },
                // A binding for a symbol the geometry does not use counts for nothing.
                Instance {
                    node: 0,
                    geometry: 1,
                    bindings: vec![("other".into(), 2)],
                },
                Instance {
                    node: 0,
                    geometry: 2,
                    bindings: vec![("m".into(), 0)],
                },
                Instance {
                    node: 0,
                    geometry: 2,
                    bindings: vec![("m".into(), 2)],
                },
            ],
            ..Scene::default()
        };
        assert_eq!(bound_materials(&scene), vec![vec![0], vec![1], vec![0, 2]]);
        let Consolidated {
            meshes, materials, ..
        } = consolidate(&mut scene, VertexCache::default()).unwrap();
        assert_eq!(materials, [0, 1, 2]);
        assert!(scene.geometries.is_empty());
        assert!(meshes[0].uvs.is_none() && meshes[0].tangents.is_none());
        assert!(meshes[1].uvs.is_some() && meshes[1].tangents.is_none());
        assert!(meshes[2].uvs.is_some() && meshes[2].tangents.is_some());
    }

    #[test]
    fn deterministic_across_thread_counts() {
        let scene = Scene {
            geometries: (0..8)
                .map(|i| geometry(vec![grid(10 + i, 12), soup_cube(false, true)]))
                .collect(),
            ..Scene::default()
        };
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| consolidate(&mut scene.clone(), VertexCache::default()).unwrap())
        };
        assert_eq!(run(1), run(4));
    }
}
