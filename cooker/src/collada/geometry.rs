//! Lowering, geometry: `<library_geometries>` into [`Geometry`]: triangles, Y up, metres.
//!
//! Every `<geometry>` gets an entry, in document order, so that indices are stable and
//! [`super::nodes`] finds geometries by id; only `<mesh>` has content (`<convex_mesh>`,
//! `<spline>` and `<brep>` give an empty geometry and a warning). Geometries are lowered in
//! parallel, and so are the primitives of one geometry; errors and warnings are reported in
//! document order, so the result does not depend on the schedule.
//!
//! For one `<mesh>`:
//!
//! 1. **Inputs**: each primitive's `<input semantic source offset set>`s; the index stride is the
//!    largest offset plus one. `VERTEX` points at `<vertices>`, whose inputs (`POSITION`, and
//!    `NORMAL`/`TEXCOORD` when an exporter puts them there) share the `VERTEX` offset. A
//!    primitive's own `NORMAL`/`TEXCOORD` win over those of `<vertices>`. Of several `TEXCOORD`
//!    sets, the one that the instances' `<bind_vertex_input>` select for the primitive's
//!    `material` symbol is used ([`super::texcoords::uv_sets`]), else the lowest `set` (a selected
//!    set that the primitive lacks is a warning when it has more than one). `COLOR` (the
//!    primitive's own, else that of `<vertices>`; of several sets the lowest) gives vertex
//!    colours: RGB or RGBA, linear floats as COLLADA writes them (alpha 1 for RGB). Other
//!    semantics only count towards the stride.
//! 2. **Sources**, read once per mesh and only when a kept input names them:
//!    `<source><float_array|int_array>` through `<technique_common><accessor count stride offset
//!    source>`. A `<param>` with a name is an output component, one without is skipped; an
//!    accessor without params yields its whole stride. Arrays are parsed by [`super::floats`], in
//!    parallel when large. An array's `count` must equal its number of values; an accessor's
//!    `count` may not need more values than the array has. Counts are checked against the data,
//!    never used to size anything.
//! 3. **Primitives**: `<triangles>`, `<polylist>` (`<vcount>`), `<polygons>` (`<p>`, and `<ph>`
//!    with `<h>` holes), `<tristrips>` and `<trifans>` (one `<p>` per strip or fan; strips
//!    alternate winding). `<lines>` and `<linestrips>` are skipped with a warning. Each `<p>` is
//!    checked before use: its length must be a multiple of the stride, and every index must lie
//!    inside its source. Quads are split along the diagonal whose triangles face the same way;
//!    larger polygons go through [`super::triangulate`], whose work is limited per primitive in
//!    proportion to its corners ([`WORK_PER_CORNER`]).
//! 4. **Vertices**: a corner's vertex is the tuple of its source indices; a map from tuple to
//!    vertex (a table when one offset serves all inputs, else a hash map on the tuple packed
//!    into a `u64`, or a `u128` when it does not fit) makes each distinct tuple one vertex of
//!    the [`Part`]. Welding by value is [`crate::consolidate`]'s job.
//! 5. **Conversion**: positions through [`Ctx::point`] (up axis, unit), normals through
//!    [`Ctx::vector`], texture coordinates V-flipped (`v' = 1 − v`). A NaN or infinite position
//!    is an error naming its source; a NaN normal, texture coordinate or colour becomes 0 with
//!    a warning, and colours are clamped (colour to [0, 65504], alpha to [0, 1]) with a
//!    warning. Triangles that repeat a position index or have no area are dropped, and counted
//!    in a warning per primitive (so are those that consolidation drops later). If the frame
//!    conversion mirrors (negative determinant), winding is flipped so front faces stay
//!    counter-clockwise.
//!
//! One [`Part`] per primitive element that yields at least one triangle, with the primitive's
//! `material` symbol.

use super::dom::{child, children, tag, Ctx};
use super::texcoords::UvSets;
use super::triangulate::{Triangulator, WORK_BUDGET};
use crate::error::Result;
use crate::scene::{Geometry, Part};
use rayon::prelude::*;
use roxmltree::{Node, NodeId};
use std::borrow::Cow;
use std::collections::hash_map::Entry;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// Lowers every `<geometry>` of every `<library_geometries>`, in document order, each part
/// with the `TEXCOORD` set that `uv_sets` selects for its geometry and material symbol.
pub fn lower(ctx: &Ctx, uv_sets: &UvSets) -> Result<Vec<Geometry>> {
    let root = ctx.doc.root_element();
    let nodes: Vec<Node> = children(root, "library_geometries")
        .flat_map(|lib| children(lib, "geometry"))
        .collect();
    let lowered = par_map_in_order(&nodes, |&g| {
        let sets = uv_sets.get(g.attribute("id").unwrap_or_default());
        lower_geometry(ctx, g, sets)
    })?;
    let mut out = Vec::with_capacity(lowered.len());
    let mut shown = 0usize;
    let mut hidden = 0usize;
    for (geometry, warnings) in lowered {
        for (node, message) in warnings {
            if shown < MAX_WARNINGS {
                ctx.warn(node, message);
                shown += 1;
            } else {
                hidden += 1;
            }
        }
        out.push(geometry);
    }
    if hidden > 0 {
        ctx.warn(
            ctx.doc.root_element(),
            format!("{hidden} more geometry warnings not shown"),
        );
    }
    Ok(out)
}

/// Triangulation work a primitive earns per polygon corner, on top of one polygon's
/// [`WORK_BUDGET`]: ear clipping a sane polygon spends a few dozen per corner, so only hostile
/// polygons run out and are fanned, and a file of them still lowers in time linear in its size.
pub const WORK_PER_CORNER: u64 = 64;

/// A `<triangles>` or `<polylist>` with at least this many corners is split into triangles and
/// de-indexed in parallel (a vertex map sharded by position ranges or by key hash, one shard per
/// thread); smaller ones corner by corner. Both give the same part.
pub const PARALLEL_CORNERS: usize = 1 << 16;

/// [`PARALLEL_CORNERS`]; tests set it to 0 or `usize::MAX` to run one path or the other.
#[cfg(test)]
static PARALLEL_CORNERS_NOW: AtomicUsize = AtomicUsize::new(PARALLEL_CORNERS);

fn parallel_corners() -> usize {
    #[cfg(test)]
    return PARALLEL_CORNERS_NOW.load(Ordering::Relaxed);
    #[cfg(not(test))]
    PARALLEL_CORNERS
}

/// Geometry warnings reported one by one; the rest are counted. (Each names its line, which
/// costs a scan of the text up to it.)
pub const MAX_WARNINGS: usize = 32;

/// Warnings collected during parallel work, reported in document order afterwards.
type Warnings<'a, 'i> = Vec<(Node<'a, 'i>, String)>;

/// Maps `f` over `items` in parallel; returns the results in order, or the first error in
/// document order. Items after one already known to fail are skipped, so a file with
/// thousands of broken elements builds one error, not thousands.
fn par_map_in_order<T: Sync, R: Send>(
    items: &[T],
    f: impl Fn(&T) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let first_failure = AtomicUsize::new(usize::MAX);
    let results: Vec<Option<Result<R>>> = items
        .par_iter()
        .enumerate()
        .map(|(i, item)| {
            if i > first_failure.load(Ordering::Relaxed) {
                return None;
            }
            let result = f(item);
            if result.is_err() {
                first_failure.fetch_min(i, Ordering::Relaxed);
            }
            Some(result)
        })
        .collect();
    // Only items after the first failure are skipped, so that failure comes first.
    results.into_iter().flatten().collect()
}

/// Material symbol → selected `TEXCOORD` set, for one geometry.
type SymbolSets = HashMap<String, u64>;

fn lower_geometry<'a, 'i>(
    ctx: &Ctx<'a, 'i>,
    g: Node<'a, 'i>,
    uv_sets: Option<&SymbolSets>,
) -> Result<(Geometry, Warnings<'a, 'i>)> {
    let mut geometry = Geometry {
        id: g.attribute("id").unwrap_or_default().to_string(),
        parts: Vec::new(),
    };
    let mut warnings = Vec::new();
    let body = g
        .children()
        .find(|c| c.is_element() && !matches!(tag(c), "asset" | "extra"));
    match body {
        Some(mesh) if tag(&mesh) == "mesh" => {
            geometry.parts = lower_mesh(ctx, mesh, uv_sets, &mut warnings)?;
        }
        Some(other) => warnings.push((
            other,
            format!(
                "<{}> is not supported (only <mesh> is); the geometry is left empty",
                tag(&other)
            ),
        )),
        None => warnings.push((g, "no <mesh>; the geometry is left empty".into())),
    }
    Ok((geometry, warnings))
}

/// The primitive elements that make triangles.
const PRIMITIVES: [&str; 5] = ["triangles", "polylist", "polygons", "tristrips", "trifans"];

fn lower_mesh<'a, 'i>(
    ctx: &Ctx<'a, 'i>,
    mesh: Node<'a, 'i>,
    uv_sets: Option<&SymbolSets>,
    warnings: &mut Warnings<'a, 'i>,
) -> Result<Vec<Part>> {
    // Sequential: inputs and sources (each array parsed once, itself in parallel when large).
    let mut sources = Sources::new(ctx);
    let mut prims = Vec::new();
    for prim in mesh.children().filter(|c| c.is_element()) {
        match tag(&prim) {
            "source" | "vertices" | "extra" => {}
            t if PRIMITIVES.contains(&t) => {
                let symbol = prim.attribute("material").unwrap_or_default();
                let set = uv_sets.and_then(|s| s.get(symbol)).copied();
                let layout = sources.layout(prim, set)?;
                prims.push((prim, layout));
            }
            "lines" | "linestrips" => warnings.push((
                prim,
                format!("<{}> skipped: lines are not cooked", tag(&prim)),
            )),
            other => warnings.push((
                prim,
                format!("<{other}> skipped: not a primitive the cooker reads"),
            )),
        }
    }
    warnings.append(&mut sources.warnings);
    let sources = sources.list;
    // Parallel: index lists, triangulation, vertices.
    let built = par_map_in_order(&prims, |&(prim, layout)| {
        build_part(ctx, prim, layout, &sources)
    })?;
    let mut parts = Vec::new();
    for (part, mut w) in built {
        warnings.append(&mut w);
        if !part.indices.is_empty() {
            parts.push(part);
        }
    }
    Ok(parts)
}

/// An accessor over a parsed array: element `i`, component `k` is
/// `values[offset + i·stride + comps[k]]`.
struct Source<'a, 'i> {
    /// The `<source>` element (for errors).
    node: Node<'a, 'i>,
    values: Arc<Vec<f32>>,
    /// Elements, checked against the values present.
    count: usize,
    stride: usize,
    offset: usize,
    /// Slots of the named params (the output components), first `ncomps` of them.
    comps: [usize; 4],
    ncomps: usize,
    /// How many of the first components are slots 0, 1, ... in order (all of them for the
    /// usual X Y Z accessors): [`Source::get`] copies those as one slice.
    leading: usize,
}

impl Source<'_, '_> {
    /// Element `i` (its first N components; missing ones are 0).
    #[inline(always)]
    fn get<const N: usize>(&self, i: usize) -> [f32; N] {
        let base = self.offset + i * self.stride;
        let mut out = [0.0; N];
        if N <= self.leading {
            // The common layout, as one bounds check: the same values as the loop below.
            if let Some(values) = self.values.get(base..base + N) {
                out.copy_from_slice(values);
                return out;
            }
        }
        for (k, o) in out.iter_mut().enumerate().take(self.ncomps) {
            *o = self
                .values
                .get(base + self.comps[k])
                .copied()
                .unwrap_or(0.0);
        }
        out
    }

    fn id(&self) -> &str {
        self.node.attribute("id").unwrap_or("")
    }
}

/// Where one kept attribute comes from: an offset in the index tuple and a source.
#[derive(Clone, Copy, Debug)]
struct Channel {
    offset: usize,
    source: usize,
}

/// How to read a primitive's `<p>`.
#[derive(Clone, Copy, Debug)]
struct Layout {
    /// Indices per corner.
    stride: usize,
    position: Channel,
    normal: Option<Channel>,
    uv: Option<Channel>,
    color: Option<Channel>,
}

impl Layout {
    fn channels(&self) -> impl Iterator<Item = (&'static str, Channel)> {
        [
            ("POSITION", Some(self.position)),
            ("NORMAL", self.normal),
            ("TEXCOORD", self.uv),
            ("COLOR", self.color),
        ]
        .into_iter()
        .filter_map(|(s, c)| c.map(|c| (s, c)))
    }
}

/// The sources of one mesh, read on first use.
struct Sources<'c, 'a, 'i> {
    ctx: &'c Ctx<'a, 'i>,
    list: Vec<Source<'a, 'i>>,
    by_node: HashMap<NodeId, usize>,
    arrays: HashMap<NodeId, Arc<Vec<f32>>>,
    warnings: Warnings<'a, 'i>,
}

impl<'c, 'a, 'i> Sources<'c, 'a, 'i> {
    fn new(ctx: &'c Ctx<'a, 'i>) -> Self {
        Sources {
            ctx,
            list: Vec::new(),
            by_node: HashMap::new(),
            arrays: HashMap::new(),
            warnings: Vec::new(),
        }
    }

    /// Reads a primitive's inputs into a [`Layout`], loading the sources it needs. `selected`
    /// is the `TEXCOORD` set that `<bind_vertex_input>` chose for the primitive's symbol.
    fn layout(&mut self, prim: Node<'a, 'i>, selected: Option<u64>) -> Result<Layout> {
        let ctx = self.ctx;
        let mut stride = 0usize;
        let mut vertex = None;
        let mut normal = None;
        // The lowest set, and the selected one.
        let mut uv: Option<(u64, Node, &str, usize)> = None;
        let mut chosen: Option<(u64, Node, &str, usize)> = None;
        let mut uv_inputs = 0usize;
        let mut color: Option<(u64, Node, &str, usize)> = None;
        for input in children(prim, "input") {
            let semantic = ctx.attr(input, "semantic")?;
            let url = ctx.attr(input, "source")?;
            let offset = attr_usize(ctx, input, "offset")?.unwrap_or(0);
            stride = stride.max(offset.saturating_add(1));
            match semantic {
                "VERTEX" if vertex.is_none() => vertex = Some((input, url, offset)),
                "NORMAL" if normal.is_none() => normal = Some((input, url, offset)),
                "TEXCOORD" => {
                    let set = match input.attribute("set") {
                        Some(s) => s.trim().parse::<u64>().map_err(|_| {
                            ctx.err(input, format!("set=\"{s}\" is not a whole number"))
                        })?,
                        None => 0,
                    };
                    uv_inputs += 1;
                    if uv.is_none_or(|(best, ..)| set < best) {
                        uv = Some((set, input, url, offset));
                    }
                    if chosen.is_none() && selected == Some(set) {
                        chosen = Some((set, input, url, offset));
                    }
                }
                "COLOR" => {
                    let set = match input.attribute("set") {
                        Some(s) => s.trim().parse::<u64>().map_err(|_| {
                            ctx.err(input, format!("set=\"{s}\" is not a whole number"))
                        })?,
                        None => 0,
                    };
                    if color.is_none_or(|(best, ..)| set < best) {
                        color = Some((set, input, url, offset));
                    }
                }
                _ => {}
            }
        }
        let Some((vertex_input, vertex_url, vertex_offset)) = vertex else {
            return Err(ctx.err(prim, "no <input semantic=\"VERTEX\">"));
        };
        let target = ctx.lookup(vertex_input, vertex_url)?;
        let (mut position, mut v_normal, mut v_uv, mut v_color) = (None, None, None, None);
        match tag(&target) {
            "vertices" => {
                for input in children(target, "input") {
                    let semantic = ctx.attr(input, "semantic")?;
                    let slot = match semantic {
                        "POSITION" => &mut position,
                        "NORMAL" => &mut v_normal,
                        "TEXCOORD" => &mut v_uv,
                        "COLOR" => &mut v_color,
                        _ => continue,
                    };
                    if slot.is_none() {
                        let url = ctx.attr(input, "source")?;
                        *slot = Some(self.source(input, url)?);
                    }
                }
            }
            "source" => {
                self.warnings.push((
                    vertex_input,
                    "VERTEX names a <source>, not <vertices>; read as POSITION".into(),
                ));
                position = Some(self.source(vertex_input, vertex_url)?);
            }
            other => {
                return Err(ctx.err(
                    vertex_input,
                    format!("VERTEX source \"{vertex_url}\" is a <{other}>, not <vertices>"),
                ))
            }
        }
        let Some(position) = position else {
            return Err(ctx.err(target, "no <input semantic=\"POSITION\">"));
        };
        let at_vertex = |source| Channel {
            offset: vertex_offset,
            source,
        };
        let normal = match normal {
            Some((input, url, offset)) => Some(Channel {
                offset,
                source: self.source(input, url)?,
            }),
            None => v_normal.map(at_vertex),
        };
        if let (Some(want), None, Some((lowest, ..))) = (selected, chosen, uv) {
            if uv_inputs > 1 {
                self.warnings.push((
                    prim,
                    format!(
                        "bind_vertex_input selects TEXCOORD set {want}, which the primitive does \
                         not have; using its lowest set, {lowest}"
                    ),
                ));
            }
        }
        let uv = match chosen.or(uv) {
            Some((_, input, url, offset)) => Some(Channel {
                offset,
                source: self.source(input, url)?,
            }),
            None => v_uv.map(at_vertex),
        };
        let color = match color {
            Some((_, input, url, offset)) => Some(Channel {
                offset,
                source: self.source(input, url)?,
            }),
            None => v_color.map(at_vertex),
        };
        Ok(Layout {
            stride,
            position: at_vertex(position),
            normal,
            uv,
            color,
        })
    }

    /// The `<source>` that `url`, written on `from`, names.
    fn source(&mut self, from: Node<'a, 'i>, url: &str) -> Result<usize> {
        let ctx = self.ctx;
        let node = ctx.lookup(from, url)?;
        if tag(&node) != "source" {
            return Err(ctx.err(
                from,
                format!("source \"{url}\" is a <{}>, not a <source>", tag(&node)),
            ));
        }
        if let Some(&i) = self.by_node.get(&node.id()) {
            return Ok(i);
        }
        let accessor = child(node, "technique_common")
            .and_then(|t| child(t, "accessor"))
            .ok_or_else(|| ctx.err(node, "missing <technique_common><accessor>"))?;
        let array = match accessor.attribute("source") {
            Some(url) => ctx.lookup(accessor, url)?,
            None => node
                .children()
                .find(|c| c.is_element() && tag(c).ends_with("_array"))
                .ok_or_else(|| ctx.err(accessor, "missing attribute \"source\""))?,
        };
        let values = self.array(array, accessor)?;
        let stride = attr_usize(ctx, accessor, "stride")?.unwrap_or(1);
        let offset = attr_usize(ctx, accessor, "offset")?.unwrap_or(0);
        let count_attr = attr_usize(ctx, accessor, "count")?;
        let mut source = Source {
            node,
            values,
            count: 0,
            stride,
            offset,
            comps: [0, 1, 2, 3],
            ncomps: 0,
            leading: 0,
        };
        // An empty source (exporters write count="0" stride="0") needs no layout.
        if !(source.values.is_empty() && count_attr.unwrap_or(0) == 0) {
            if stride == 0 {
                return Err(ctx.err(accessor, "stride=\"0\""));
            }
            let params: Vec<Node> = children(accessor, "param").collect();
            if params.len() > stride {
                return Err(ctx.err(
                    accessor,
                    format!(
                        "{} <param>s do not fit in stride=\"{stride}\"",
                        params.len()
                    ),
                ));
            }
            if params.is_empty() {
                source.ncomps = stride.min(4);
            } else {
                for (slot, _) in params
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| p.attribute("name").is_some_and(|n| !n.is_empty()))
                    .take(4)
                {
                    source.comps[source.ncomps] = slot;
                    source.ncomps += 1;
                }
                if source.ncomps == 0 {
                    return Err(ctx.err(
                        accessor,
                        "no <param> has a name, so the accessor yields nothing",
                    ));
                }
            }
            source.leading = (0..source.ncomps)
                .take_while(|&k| source.comps[k] == k)
                .count();
            let last = source.comps[..source.ncomps]
                .iter()
                .copied()
                .max()
                .unwrap_or(0);
            // Elements whose every component lies inside the array.
            let len = source.values.len();
            let available = match offset
                .checked_add(last + 1)
                .and_then(|end| len.checked_sub(end))
            {
                Some(rest) => rest / stride + 1,
                None => 0,
            };
            source.count = match count_attr {
                Some(count) if count > available => {
                    let needed =
                        (count as u128 - 1) * stride as u128 + offset as u128 + last as u128 + 1;
                    return Err(ctx.err(
                        accessor,
                        format!(
                            "count=\"{count}\" with stride {stride} and offset {offset} needs {needed} values, \
                             but <{}> holds {len}",
                            tag(&array)
                        ),
                    ));
                }
                Some(count) => count,
                None => available,
            };
        }
        self.list.push(source);
        self.by_node.insert(node.id(), self.list.len() - 1);
        Ok(self.list.len() - 1)
    }

    /// A parsed `<float_array>` or `<int_array>` (each parsed once per mesh).
    fn array(&mut self, array: Node<'a, 'i>, from: Node<'a, 'i>) -> Result<Arc<Vec<f32>>> {
        let ctx = self.ctx;
        if let Some(values) = self.arrays.get(&array.id()) {
            return Ok(values.clone());
        }
        let text = text_of(array);
        let values: Vec<f32> = match tag(&array) {
            "float_array" => {
                let floats = ctx.f32s(&text).map_err(|e| ctx.err(array, e.to_string()))?;
                if floats.decimal_commas > 0 {
                    self.warnings.push((
                        array,
                        format!(
                            "{} values are written with a decimal comma; read as decimal points",
                            floats.decimal_commas
                        ),
                    ));
                }
                floats.values
            }
            "int_array" => ctx
                .i32s(&text)
                .map_err(|e| ctx.err(array, e.to_string()))?
                .into_iter()
                .map(|v| v as f32)
                .collect(),
            other => return Err(ctx.err(from, format!("<{other}> holds no numbers"))),
        };
        if let Some(count) = attr_usize(ctx, array, "count")? {
            if count != values.len() {
                return Err(ctx.err(
                    array,
                    format!(
                        "count=\"{count}\" but the array holds {} values",
                        values.len()
                    ),
                ));
            }
        }
        // The text is parsed: its pages of a mapped input are given back (`Ctx::release`).
        ctx.release(&text);
        let values = Arc::new(values);
        self.arrays.insert(array.id(), values.clone());
        Ok(values)
    }
}

/// An element's text: its text children joined (a comment inside a list separates values).
fn text_of<'a>(n: Node<'a, '_>) -> Cow<'a, str> {
    let mut texts = n.children().filter(|c| c.is_text());
    match (texts.next(), texts.next()) {
        (None, _) => Cow::Borrowed(""),
        (Some(a), None) => Cow::Borrowed(a.text().unwrap_or("")),
        (Some(a), Some(b)) => {
            let mut s = String::new();
            for t in [a, b].into_iter().chain(texts) {
                s.push_str(t.text().unwrap_or(""));
                s.push(' ');
            }
            Cow::Owned(s)
        }
    }
}

/// An optional non-negative integer attribute.
fn attr_usize(ctx: &Ctx, n: Node, name: &str) -> Result<Option<usize>> {
    match n.attribute(name) {
        None => Ok(None),
        Some(v) => v
            .trim()
            .parse::<usize>()
            .map(Some)
            .map_err(|_| ctx.err(n, format!("{name}=\"{v}\" is not a whole number"))),
    }
}

/// Builds the [`Part`] of one primitive element: its triangles by kind ([`triangles`],
/// [`polylist`], [`polygons`], [`strips_or_fans`]), then `count` against what the element holds.
fn build_part<'a, 'i>(
    ctx: &Ctx<'a, 'i>,
    prim: Node<'a, 'i>,
    layout: Layout,
    sources: &[Source<'a, 'i>],
) -> Result<(Part, Warnings<'a, 'i>)> {
    let mut b = Builder::new(ctx, prim, layout, sources);
    let kind = tag(&prim);
    let count = attr_usize(ctx, prim, "count")?;
    // How many primitives the data holds, to compare with `count`.
    let found = match kind {
        "triangles" => triangles(ctx, prim, layout, &mut b)?,
        "polylist" => polylist(ctx, prim, layout, &mut b)?,
        "polygons" => polygons(prim, layout, &mut b)?,
        _ => strips_or_fans(prim, layout, kind == "tristrips", &mut b)?,
    };
    match count {
        Some(c) if c > found => {
            return Err(ctx.err(prim, format!("count=\"{c}\" but the element holds {found}")));
        }
        Some(c) if c < found => b.warn(format!(
            "count=\"{c}\" but the element holds {found}; all are used"
        )),
        _ => {}
    }
    b.finish()
}

/// `<triangles>`: three corners each; returns how many.
fn triangles<'a, 'i>(
    ctx: &Ctx<'a, 'i>,
    prim: Node<'a, 'i>,
    layout: Layout,
    b: &mut Builder<'_, 'a, 'i>,
) -> Result<usize> {
    let p = b.indices(children(prim, "p"))?;
    let corners = p.len() / layout.stride;
    if !corners.is_multiple_of(3) {
        return Err(ctx.err(
            prim,
            format!("<p> holds {corners} vertices, not a multiple of 3"),
        ));
    }
    b.reserve(corners, corners);
    b.defer(corners);
    b.polygons(&p, corners / 3, |_| 3)?;
    b.resolve(&p)?;
    Ok(corners / 3)
}

/// `<polylist>`: polygons of `<vcount>` corners each; returns how many.
fn polylist<'a, 'i>(
    ctx: &Ctx<'a, 'i>,
    prim: Node<'a, 'i>,
    layout: Layout,
    b: &mut Builder<'_, 'a, 'i>,
) -> Result<usize> {
    let p = b.indices(children(prim, "p"))?;
    let corners = p.len() / layout.stride;
    let vcount_node = child(prim, "vcount");
    let vcount = match vcount_node {
        Some(v) => {
            let text = text_of(v);
            let counts = ctx.u32s(&text).map_err(|e| ctx.err(v, e.to_string()))?;
            ctx.release(&text);
            counts
        }
        None if corners == 0 => Vec::new(),
        None => return Err(ctx.err(prim, "missing <vcount>")),
    };
    b.reserve(corners, corners * 3 / 2 + 16);
    b.defer(corners);
    let used: u64 = vcount.iter().map(|&v| u64::from(v)).sum();
    if used > corners as u64 {
        return Err(ctx.err(
            vcount_node.unwrap_or(prim),
            format!("<vcount> sums to {used} vertices, but <p> holds {corners}"),
        ));
    }
    let first = used as usize;
    b.polygons(&p, vcount.len(), |k| vcount[k] as usize)?;
    b.resolve(&p)?;
    if first < corners {
        b.warn(format!(
            "<p> holds {corners} vertices but <vcount> uses {first}; the rest is ignored"
        ));
    }
    Ok(vcount.len())
}

/// `<polygons>`: one polygon per `<p>`, and per `<ph>` one with holes; returns how many.
fn polygons<'a, 'i>(
    prim: Node<'a, 'i>,
    layout: Layout,
    b: &mut Builder<'_, 'a, 'i>,
) -> Result<usize> {
    let mut n = 0;
    for c in prim.children().filter(|c| c.is_element()) {
        match tag(&c) {
            "p" => {
                let p = b.indices([c])?;
                let corners = p.len() / layout.stride;
                b.polygon(&p, 0, &[corners])?;
                n += 1;
            }
            "ph" => {
                let outer = b.indices(children(c, "p"))?;
                let mut rings = vec![outer.len() / layout.stride];
                let mut all = outer;
                for h in children(c, "h") {
                    let hole = b.indices([h])?;
                    rings.push(hole.len() / layout.stride);
                    all.extend_from_slice(&hole);
                }
                b.polygon(&all, 0, &rings)?;
                n += 1;
            }
            _ => {}
        }
    }
    Ok(n)
}

/// `<tristrips>` (`strips`) or `<trifans>`: one strip or fan per `<p>`; returns how many.
fn strips_or_fans<'a, 'i>(
    prim: Node<'a, 'i>,
    layout: Layout,
    strips: bool,
    b: &mut Builder<'_, 'a, 'i>,
) -> Result<usize> {
    let mut n = 0;
    for c in children(prim, "p") {
        let p = b.indices([c])?;
        let corners = p.len() / layout.stride;
        b.reserve(corners, 3 * corners);
        for i in 0..corners.saturating_sub(2) {
            let t = if !strips {
                [0, i + 1, i + 2]
            } else if i.is_multiple_of(2) {
                [i, i + 1, i + 2]
            } else {
                [i + 1, i, i + 2]
            };
            b.triangle(&p, t)?;
        }
        n += 1;
    }
    Ok(n)
}

/// Polygons per chunk of a large primitive split in parallel ([`Builder::polygons`]): fixed,
/// so that the result does not depend on the thread count.
const POLYGON_CHUNK: usize = 1 << 15;

/// Accumulates one part: the vertex map, the converted attributes, the triangles.
struct Builder<'s, 'a, 'i> {
    ctx: &'s Ctx<'a, 'i>,
    prim: Node<'a, 'i>,
    layout: Layout,
    sources: &'s [Source<'a, 'i>],
    /// Chosen when the first index list is seen.
    map: Option<VertexMap>,
    part: Part,
    flip: bool,
    triangulator: Triangulator,
    points: Vec<[f64; 3]>,
    tris: Vec<[u32; 3]>,
    fell_back: usize,
    holes_dropped: usize,
    /// Triangles dropped by [`Builder::triangle`] (a repeated position, or no area).
    degenerate: usize,
    bad_normals: bool,
    bad_uvs: bool,
    /// Vertex colours that were NaN or infinite (set to 0), and that were clamped.
    bad_colors: bool,
    clamped_colors: bool,
    warnings: Warnings<'a, 'i>,
    /// Deferred de-indexing ([`Builder::defer`]): the corners of the kept triangles, in order,
    /// numbered into vertices afterwards by [`Builder::resolve`].
    deferred: Option<Vec<u32>>,
    /// Primitives of at least this many corners are de-indexed in parallel.
    parallel_corners: usize,
}

impl<'s, 'a, 'i> Builder<'s, 'a, 'i> {
    fn new(
        ctx: &'s Ctx<'a, 'i>,
        prim: Node<'a, 'i>,
        layout: Layout,
        sources: &'s [Source<'a, 'i>],
    ) -> Self {
        Builder {
            ctx,
            prim,
            layout,
            sources,
            map: None,
            part: Part {
                material_symbol: prim.attribute("material").unwrap_or_default().to_string(),
                positions: Vec::new(),
                normals: layout.normal.map(|_| Vec::new()),
                uvs: layout.uv.map(|_| Vec::new()),
                colors: layout.color.map(|_| Vec::new()),
                indices: Vec::new(),
            },
            flip: ctx.axis.determinant() < 0.0,
            triangulator: Triangulator::shared(WORK_BUDGET),
            points: Vec::new(),
            tris: Vec::new(),
            fell_back: 0,
            holes_dropped: 0,
            degenerate: 0,
            bad_normals: false,
            bad_uvs: false,
            bad_colors: false,
            clamped_colors: false,
            warnings: Vec::new(),
            deferred: None,
            parallel_corners: parallel_corners(),
        }
    }

    fn warn(&mut self, message: String) {
        self.warnings.push((self.prim, message));
    }

    /// Reserves for about `corners` more corners and `indices` more indices (sizes from data
    /// already parsed, capped by the sources).
    fn reserve(&mut self, corners: usize, indices: usize) {
        let vertices = corners.min(self.sources[self.layout.position.source].count);
        self.part.positions.reserve(vertices);
        if let Some(n) = &mut self.part.normals {
            n.reserve(vertices);
        }
        if let Some(n) = &mut self.part.uvs {
            n.reserve(vertices);
        }
        if let Some(n) = &mut self.part.colors {
            n.reserve(vertices);
        }
        self.part.indices.reserve(indices);
    }

    /// Parses and checks `<p>`/`<h>` lists (joined): a whole number of corners, every index
    /// inside its source.
    fn indices(&mut self, lists: impl IntoIterator<Item = Node<'a, 'i>>) -> Result<Vec<u32>> {
        let ctx = self.ctx;
        let stride = self.layout.stride;
        let mut out: Vec<u32> = Vec::new();
        for list in lists {
            let text = text_of(list);
            let values = ctx.u32s(&text).map_err(|e| ctx.err(list, e.to_string()))?;
            ctx.release(&text);
            if !values.len().is_multiple_of(stride) {
                return Err(ctx.err(
                    list,
                    format!(
                        "<{}> holds {} indices, not a multiple of the {stride} inputs per vertex",
                        tag(&list),
                        values.len()
                    ),
                ));
            }
            for (semantic, channel) in self.layout.channels() {
                let source = &self.sources[channel.source];
                // The first index out of range, in parallel (a large list holds millions).
                const PIECE: usize = 1 << 16;
                let bad = values
                    .par_chunks(stride * PIECE)
                    .enumerate()
                    .filter_map(|(k, piece)| {
                        let c = piece
                            .chunks_exact(stride)
                            .position(|c| c[channel.offset] as usize >= source.count)?;
                        Some((k * PIECE + c) * stride + channel.offset)
                    })
                    .min()
                    .map(|at| (at, &values[at]));
                if let Some((at, &index)) = bad {
                    return Err(ctx.err(
                        self.prim,
                        format!(
                            "index {index} (value {at} of <{}>, line {}) is out of range for {semantic} source \
                             \"{}\" with {} elements",
                            tag(&list),
                            ctx.line(list),
                            source.id(),
                            source.count
                        ),
                    ));
                }
            }
            if self.map.is_none() {
                self.map = Some(VertexMap::new(
                    &self.layout,
                    self.sources,
                    values.len() / stride,
                ));
            }
            if out.is_empty() {
                out = values;
            } else {
                out.extend_from_slice(&values);
            }
        }
        Ok(out)
    }

    /// The positions of the corners of `p`.
    fn corners<'p>(&'p self, p: &'p [u32]) -> Corners<'p, 'a, 'i> {
        Corners {
            p,
            stride: self.layout.stride,
            offset: self.layout.position.offset,
            source: &self.sources[self.layout.position.source],
        }
    }

    /// Adds triangle (corners of `p`), unless it repeats a position or has no area.
    fn triangle(&mut self, p: &[u32], c: [usize; 3]) -> Result<()> {
        if !self.corners(p).keeps(c) {
            self.degenerate += 1;
            return Ok(());
        }
        self.kept_triangle(p, c)
    }

    /// Adds triangle `c` (corners of `p`) that [`Corners::keeps`].
    fn kept_triangle(&mut self, p: &[u32], c: [usize; 3]) -> Result<()> {
        if let Some(corners) = &mut self.deferred {
            // Each corner is < 2^32 (see `defer`).
            corners.extend_from_slice(&c.map(|k| k as u32));
            return Ok(());
        }
        let v0 = self.vertex(p, c[0])?;
        let v1 = self.vertex(p, c[1])?;
        let v2 = self.vertex(p, c[2])?;
        if self.flip {
            self.part.indices.extend_from_slice(&[v0, v2, v1]);
        } else {
            self.part.indices.extend_from_slice(&[v0, v1, v2]);
        }
        Ok(())
    }

    /// Adds `count` polygons without holes of `p`, in order, polygon `k` having `size(k)`
    /// corners (which together are at most `p`'s). When de-indexing is deferred (a large
    /// primitive), fixed chunks of [`POLYGON_CHUNK`] polygons of at most four corners are split
    /// in parallel ([`Corners`]' tests, as [`Builder::polygon`] applies them); chunks with a larger
    /// polygon go through the triangulator in order, one after the other, as its work budget is
    /// shared. The triangles are those of the serial path, in its order.
    fn polygons(
        &mut self,
        p: &[u32],
        count: usize,
        size: impl Fn(usize) -> usize + Sync,
    ) -> Result<()> {
        if self.deferred.is_none() {
            let mut first = 0;
            for k in 0..count {
                self.polygon(p, first, &[size(k)])?;
                first += size(k);
            }
            return Ok(());
        }
        let chunks: Vec<(usize, usize)> = (0..count)
            .step_by(POLYGON_CHUNK)
            .scan(0, |first, k| {
                let start = *first;
                *first += (k..count.min(k + POLYGON_CHUNK)).map(&size).sum::<usize>();
                Some((k, start))
            })
            .collect();
        let corners = self.corners(p);
        let split: Vec<Option<(Vec<u32>, usize)>> = chunks
            .par_iter()
            .map(|&(k0, mut first)| {
                let polygons = k0..count.min(k0 + POLYGON_CHUNK);
                if polygons.clone().any(|k| size(k) > 4) {
                    return None;
                }
                let mut out = Vec::with_capacity(6 * (polygons.end - k0));
                let mut degenerate = 0;
                for k in polygons {
                    let n = size(k);
                    let tris = match n {
                        3 => {
                            let t = [first, first + 1, first + 2];
                            [(t, corners.keeps(t)), ([0; 3], false)]
                        }
                        4 => corners.quad(first),
                        _ => [([0; 3], false); 2],
                    };
                    for &(t, kept) in &tris[..n.saturating_sub(2).min(2)] {
                        if kept {
                            out.extend(t.map(|c| c as u32));
                        } else {
                            degenerate += 1;
                        }
                    }
                    first += n;
                }
                Some((out, degenerate))
            })
            .collect();
        if split.iter().all(Option::is_some) {
            // Every chunk split here: their triangles join the deferred corners in parallel,
            // each chunk copied to its place.
            if let Some(d) = &mut self.deferred {
                let total: usize = split.iter().flatten().map(|(t, _)| t.len()).sum();
                d.reserve(total);
                // Written in place, not zeroed first: the fresh pages are touched once, by
                // the thread that fills them.
                let mut rest = &mut d.spare_capacity_mut()[..total];
                let mut places = Vec::with_capacity(split.len());
                for (tris, degenerate) in split.iter().flatten() {
                    self.degenerate += degenerate;
                    let (place, after) = std::mem::take(&mut rest).split_at_mut(tris.len());
                    places.push((place, tris));
                    rest = after;
                }
                places.into_par_iter().for_each(|(place, tris)| {
                    for (slot, &c) in place.iter_mut().zip(tris) {
                        slot.write(c);
                    }
                });
                // SAFETY: the places are consecutive, split off the first `total` slots of the
                // spare capacity, and each was given exactly `tris.len()` values above.
                unsafe { d.set_len(d.len() + total) };
            }
            return Ok(());
        }
        for (&(k0, mut first), split) in chunks.iter().zip(split) {
            match split {
                Some((tris, degenerate)) => {
                    self.degenerate += degenerate;
                    if let Some(d) = &mut self.deferred {
                        d.extend_from_slice(&tris);
                    }
                }
                None => {
                    for k in k0..count.min(k0 + POLYGON_CHUNK) {
                        self.polygon(p, first, &[size(k)])?;
                        first += size(k);
                    }
                }
            }
        }
        Ok(())
    }

    /// Adds a polygon: corners `first..` of `p`, split into rings (outer, then holes).
    fn polygon(&mut self, p: &[u32], first: usize, rings: &[usize]) -> Result<()> {
        let total: usize = rings.iter().sum();
        if rings.len() == 1 {
            match total {
                0..=2 => return Ok(()),
                3 => return self.triangle(p, [first, first + 1, first + 2]),
                4 => return self.quad(p, first),
                _ => {}
            }
        }
        let mut points = std::mem::take(&mut self.points);
        let mut tris = std::mem::take(&mut self.tris);
        points.clear();
        tris.clear();
        let corners = self.corners(p);
        points.extend((first..first + total).map(|k| {
            let [x, y, z] = corners.source.get::<3>(corners.index(k) as usize);
            [f64::from(x), f64::from(y), f64::from(z)]
        }));
        self.triangulator.allow(WORK_PER_CORNER * total as u64);
        let outcome = self.triangulator.run(&points, rings, &mut tris);
        self.fell_back += usize::from(outcome.fell_back);
        self.holes_dropped += outcome.holes_dropped;
        let mut result = Ok(());
        for t in &tris {
            result = self.triangle(p, t.map(|k| first + k as usize));
            if result.is_err() {
                break;
            }
        }
        self.points = points;
        self.tris = tris;
        result
    }

    /// Adds quad `first..first + 4` of `p`, the commonest polygon, as [`Corners::quad`]
    /// splits and keeps it.
    fn quad(&mut self, p: &[u32], first: usize) -> Result<()> {
        for (t, kept) in self.corners(p).quad(first) {
            if kept {
                self.kept_triangle(p, t)?;
            } else {
                self.degenerate += 1;
            }
        }
        Ok(())
    }

    /// Defers de-indexing for a primitive of `corners` corners read from one index list (a
    /// `<triangles>` or `<polylist>`) when it is large: [`Builder::triangle`] then only records
    /// each kept triangle's corners, and [`Builder::resolve`] numbers them into vertices, in
    /// parallel, with the same result as [`Builder::vertex`] one corner at a time.
    fn defer(&mut self, corners: usize) {
        if corners >= self.parallel_corners && corners < u32::MAX as usize && self.map.is_some() {
            // The reserved index list becomes the list of corners, then the indices.
            self.deferred = Some(std::mem::take(&mut self.part.indices));
        }
    }

    /// Numbers the deferred corners of `p` into the part's vertices, in order of first use as
    /// [`Builder::vertex`] does, and converts their attributes ([`Builder::push_vertex`]'s
    /// conversion and checks, in parallel): the part is the one the corner-by-corner path
    /// builds, whatever the thread count.
    ///
    /// The map: when the position source is not much larger than the part, a table indexed
    /// by position whose slots chain that position's tuples ([`first_use_anchored`]; meshes
    /// use nearby positions one after the other, so the lookups stay in cache), sharded by
    /// ranges of positions; otherwise a hash map sharded by key hash ([`first_use`]). Each
    /// shard's thread scans every corner and keeps only its own keys.
    ///
    /// Memory: the corner list becomes the index list in place; besides it, one `u32` per
    /// corner and the shards' maps, whose entries together are those of the one map of the
    /// serial path. No per-chunk vertex arrays.
    fn resolve(&mut self, p: &[u32]) -> Result<()> {
        let Some(mut corners) = self.deferred.take() else {
            return Ok(());
        };
        let stride = self.layout.stride;
        let sources = self.sources;
        // The serial map's capacity hint (`VertexMap::new`), spread over the shards.
        let largest = self
            .layout
            .channels()
            .map(|(_, c)| sources[c.source].count)
            .max()
            .unwrap_or(0);
        let capacity = (p.len() / stride).min(largest);
        let anchor_offset = self.layout.position.offset;
        let anchor_count = sources[self.layout.position.source].count;
        let anchored = anchor_count <= (p.len() / stride).saturating_mul(4).saturating_add(1024);
        let anchor = anchored.then_some((
            |c: u32| p[c as usize * stride + anchor_offset],
            anchor_count,
        ));
        let map = self.map.take();
        let vertex_corners = match map {
            None => Vec::new(),
            Some(VertexMap::Table { offset, mut table }) => {
                let mut firsts = Vec::new();
                for c in corners.iter_mut() {
                    let slot = &mut table[p[*c as usize * stride + offset] as usize];
                    if *slot == u32::MAX {
                        *slot = firsts.len() as u32;
                        firsts.push(*c);
                    }
                    *c = *slot;
                }
                firsts
            }
            // Positions are the anchor when their source is not much larger than the part
            // (as for `VertexMap::Table`): a tuple is looked up among those of its position.
            Some(VertexMap::Narrow { key, map }) => {
                drop(map);
                first_use_either(
                    &mut corners,
                    |c| key.narrow(p, c as usize * stride),
                    fmix64,
                    anchor,
                    capacity,
                )
            }
            Some(VertexMap::Wide { key, map }) => {
                drop(map);
                first_use_either(
                    &mut corners,
                    |c| key.wide(p, c as usize * stride),
                    |k: u128| fmix64(fmix64(k as u64) ^ (k >> 64) as u64),
                    anchor,
                    capacity,
                )
            }
        };
        let ctx = self.ctx;
        let index = |channel: Channel, c: u32| p[c as usize * stride + channel.offset] as usize;
        let channel = self.layout.position;
        let source = &sources[channel.source];
        // One pass per attribute, each noting whether it met a value that is not finite (the
        // first bad position is then looked for, for the error).
        let finite = |v: &[f32]| v.iter().all(|v| v.is_finite());
        let unfinite = AtomicBool::new(false);
        let note = |ok: bool| {
            if !ok {
                unfinite.store(true, Ordering::Relaxed);
            }
        };
        vertex_corners
            .par_iter()
            .map(|&c| {
                let position = source.get::<3>(index(channel, c));
                note(finite(&position));
                ctx.point(position)
            })
            .collect_into_vec(&mut self.part.positions);
        if unfinite.load(Ordering::Relaxed) {
            let bad = vertex_corners
                .par_iter()
                .position_first(|&c| !finite(&source.get::<3>(index(channel, c))))
                .unwrap_or(0);
            let i = index(channel, vertex_corners[bad]);
            let position = source.get::<3>(i);
            return Err(ctx.err(
                source.node,
                format!(
                    "position {i} is ({}, {}, {}): NaN or infinite positions cannot be cooked",
                    position[0], position[1], position[2]
                ),
            ));
        }
        if let (Some(channel), Some(normals)) = (self.layout.normal, &mut self.part.normals) {
            let source = &sources[channel.source];
            vertex_corners
                .par_iter()
                .map(|&c| {
                    let n = source.get::<3>(index(channel, c));
                    let ok = finite(&n);
                    note(ok);
                    ctx.vector(if ok { n } else { [0.0; 3] })
                })
                .collect_into_vec(normals);
            self.bad_normals |= unfinite.swap(false, Ordering::Relaxed);
        }
        if let (Some(channel), Some(uvs)) = (self.layout.uv, &mut self.part.uvs) {
            let source = &sources[channel.source];
            vertex_corners
                .par_iter()
                .map(|&c| {
                    let t = source.get::<2>(index(channel, c));
                    let ok = finite(&t);
                    note(ok);
                    let t = if ok { t } else { [0.0; 2] };
                    [t[0], 1.0 - t[1]]
                })
                .collect_into_vec(uvs);
            self.bad_uvs |= unfinite.swap(false, Ordering::Relaxed);
        }
        if self.flip {
            corners.par_chunks_exact_mut(3).for_each(|t| t.swap(1, 2));
        }
        self.part.indices = corners;
        Ok(())
    }

    /// The part's vertex for corner `corner` of `p`, added on first use.
    #[inline]
    fn vertex(&mut self, p: &[u32], corner: usize) -> Result<u32> {
        let base = corner * self.layout.stride;
        let next = self.part.positions.len() as u32;
        let (layout, sources) = (self.layout, self.sources);
        let map = self
            .map
            .get_or_insert_with(|| VertexMap::new(&layout, sources, 0));
        match map.get_or_insert(p, base, next) {
            Some(existing) => Ok(existing),
            None => {
                self.push_vertex(p, base)?;
                Ok(next)
            }
        }
    }

    fn push_vertex(&mut self, p: &[u32], base: usize) -> Result<()> {
        let ctx = self.ctx;
        let channel = self.layout.position;
        let source = &self.sources[channel.source];
        let i = p[base + channel.offset] as usize;
        let position = source.get::<3>(i);
        if !position.iter().all(|v| v.is_finite()) {
            return Err(ctx.err(
                source.node,
                format!(
                    "position {i} is ({}, {}, {}): NaN or infinite positions cannot be cooked",
                    position[0], position[1], position[2]
                ),
            ));
        }
        self.part.positions.push(ctx.point(position));
        if let (Some(channel), Some(normals)) = (self.layout.normal, &mut self.part.normals) {
            let mut n = self.sources[channel.source].get::<3>(p[base + channel.offset] as usize);
            if !n.iter().all(|v| v.is_finite()) {
                n = [0.0; 3];
                self.bad_normals = true;
            }
            normals.push(ctx.vector(n));
        }
        if let (Some(channel), Some(uvs)) = (self.layout.uv, &mut self.part.uvs) {
            let mut t = self.sources[channel.source].get::<2>(p[base + channel.offset] as usize);
            if !t.iter().all(|v| v.is_finite()) {
                t = [0.0; 2];
                self.bad_uvs = true;
            }
            uvs.push([t[0], 1.0 - t[1]]);
        }
        if let (Some(channel), Some(colors)) = (self.layout.color, &mut self.part.colors) {
            let source = &self.sources[channel.source];
            let mut c = source.get::<4>(p[base + channel.offset] as usize);
            if source.ncomps < 4 {
                c[3] = 1.0;
            }
            for (k, v) in c.iter_mut().enumerate() {
                if !v.is_finite() {
                    *v = 0.0;
                    self.bad_colors = true;
                }
                let max = if k == 3 { 1.0 } else { 65504.0 };
                if *v < 0.0 || *v > max {
                    *v = v.clamp(0.0, max);
                    self.clamped_colors = true;
                }
            }
            colors.push(c);
        }
        Ok(())
    }

    fn finish(mut self) -> Result<(Part, Warnings<'a, 'i>)> {
        let name = |c: Option<Channel>| {
            c.map(|c| self.sources[c.source].id().to_string())
                .unwrap_or_default()
        };
        let (normals, uvs) = (name(self.layout.normal), name(self.layout.uv));
        let colors = name(self.layout.color);
        if self.bad_colors {
            self.warn(format!(
                "NaN or infinite vertex colours in source \"{colors}\" replaced by 0"
            ));
        }
        if self.clamped_colors {
            self.warn(format!(
                "vertex colours out of range in source \"{colors}\" clamped (colour to [0, 65504], alpha to [0, 1])"
            ));
        }
        if self.bad_normals {
            self.warn(format!(
                "NaN or infinite normals in source \"{normals}\" replaced by 0"
            ));
        }
        if self.bad_uvs {
            self.warn(format!(
                "NaN or infinite texture coordinates in source \"{uvs}\" replaced by 0"
            ));
        }
        if self.fell_back > 0 {
            let msg = format!(
                "{} polygons could not be ear-clipped (self-intersecting, or past the work \
                 budget for their size) and were fanned",
                self.fell_back
            );
            self.warn(msg);
        }
        if self.degenerate > 0 {
            let msg = format!(
                "{} dropped (a repeated position or zero area)",
                shadelab_format::count(
                    self.degenerate as u64,
                    "degenerate triangle",
                    "degenerate triangles"
                )
            );
            self.warn(msg);
        }
        if self.holes_dropped > 0 {
            let msg = format!(
                "{} polygon holes could not be bridged (outside their polygon, or without area) \
                 and were dropped",
                self.holes_dropped
            );
            self.warn(msg);
        }
        Ok((self.part, self.warnings))
    }
}

/// The corners of an index list, as their positions: the tests that keep or split the
/// polygons of a primitive, the same on the serial path ([`Builder::triangle`]) and the
/// parallel one ([`Builder::polygons`]).
#[derive(Clone, Copy)]
struct Corners<'p, 'a, 'i> {
    p: &'p [u32],
    stride: usize,
    offset: usize,
    source: &'p Source<'a, 'i>,
}

impl Corners<'_, '_, '_> {
    #[inline]
    fn index(&self, corner: usize) -> u32 {
        self.p[corner * self.stride + self.offset]
    }

    /// Corner `corner`'s position index and position.
    #[inline(always)]
    fn point(&self, corner: usize) -> (u32, [f32; 3]) {
        let i = self.index(corner);
        (i, self.source.get::<3>(i as usize))
    }

    /// Whether triangle `c` is kept: three distinct positions and an area at f32 precision.
    #[inline]
    fn keeps(&self, c: [usize; 3]) -> bool {
        let (i0, a) = self.point(c[0]);
        let (i1, b) = self.point(c[1]);
        let (i2, d) = self.point(c[2]);
        kept([i0, i1, i2], [a, b, d])
    }

    /// Quad `first..first + 4` as two triangles (corners of `p`), each with whether it is
    /// kept ([`Corners::keeps`]); the quad's corners are read once. (Plain indexing, not
    /// closures over arrays, which this hot loop does not inline.)
    #[inline]
    fn quad(&self, first: usize) -> [([usize; 3], bool); 2] {
        let (i0, p0) = self.point(first);
        let (i1, p1) = self.point(first + 1);
        let (i2, p2) = self.point(first + 2);
        let (i3, p3) = self.point(first + 3);
        let (ip, pts) = ([i0, i1, i2, i3], [p0, p1, p2, p3]);
        let keeps = |[a, b, c]: [usize; 3]| kept([ip[a], ip[b], ip[c]], [pts[a], pts[b], pts[c]]);
        let [t1, t2] = quad_split(&pts);
        let corners = |[a, b, c]: [usize; 3]| [first + a, first + b, first + c];
        [(corners(t1), keeps(t1)), (corners(t2), keeps(t2))]
    }
}

/// Whether a triangle with position indices `i` and positions `[a, b, d]` is kept ([`Corners::keeps`]):
/// three distinct position indices and an area at f32 precision.
#[inline(always)]
fn kept(i: [u32; 3], [a, b, d]: [[f32; 3]; 3]) -> bool {
    if i[0] == i[1] || i[1] == i[2] || i[0] == i[2] {
        return false;
    }
    let (u, v) = (
        [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
        [d[0] - a[0], d[1] - a[1], d[2] - a[2]],
    );
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    n != [0.0; 3]
}

/// A quad's two triangles, as corners 0–3 of it: split along the diagonal 0–2 when its two
/// triangles face the same way, else along 1–3 (a simple quad has at most one reflex corner,
/// and only a diagonal from it can be outside), without the general triangulator.
#[inline(always)]
fn quad_split(corners: &[[f32; 3]; 4]) -> [[usize; 3]; 2] {
    let f = |k: usize| {
        let p = corners[k];
        [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]
    };
    let (a, b, c, d) = (f(0), f(1), f(2), f(3));
    let n1 = cross3(sub3(b, a), sub3(c, a));
    let n2 = cross3(sub3(c, a), sub3(d, a));
    if n1[0] * n2[0] + n1[1] * n2[1] + n1[2] * n2[2] > 0.0 {
        [[0, 1, 2], [0, 2, 3]]
    } else {
        [[1, 2, 3], [1, 3, 0]]
    }
}

fn sub3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross3(u: [f64; 3], v: [f64; 3]) -> [f64; 3] {
    [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ]
}

/// From a corner's tuple of source indices to the part's vertex.
enum VertexMap {
    /// One offset serves every input: a table indexed by it (`u32::MAX` = not yet), used when
    /// it is not much larger than the part (many parts may share one large source).
    Table { offset: usize, table: Vec<u32> },
    /// The tuple packed into 64 bits.
    Narrow { key: KeyLayout, map: FastMap<u64> },
    /// The tuple packed into 128 bits (32 per index).
    Wide { key: KeyLayout, map: FastMap<u128> },
}

type FastMap<K> = HashMap<K, u32, BuildHasherDefault<KeyHasher>>;

/// The distinct offsets of the kept inputs and the bits each index needs.
#[derive(Clone, Copy, Debug)]
struct KeyLayout {
    offsets: [usize; 4],
    shifts: [u32; 4],
    n: usize,
}

impl KeyLayout {
    #[inline]
    fn narrow(&self, p: &[u32], base: usize) -> u64 {
        let mut key = 0u64;
        for k in 0..self.n {
            // a shift of 64 only follows fields that fill all 64 bits, and its index is 0
            key |= u64::from(p[base + self.offsets[k]])
                .checked_shl(self.shifts[k])
                .unwrap_or(0);
        }
        key
    }

    #[inline]
    fn wide(&self, p: &[u32], base: usize) -> u128 {
        let mut key = 0u128;
        for k in 0..self.n {
            key |= u128::from(p[base + self.offsets[k]]) << (32 * k);
        }
        key
    }
}

impl VertexMap {
    /// The map for a part of about `corners` corners.
    fn new(layout: &Layout, sources: &[Source], corners: usize) -> VertexMap {
        // Distinct offsets, each with the smallest count among the sources read at it (every
        // index there is below it, as checked).
        let mut offsets: Vec<(usize, usize)> = Vec::new();
        for (_, c) in layout.channels() {
            let count = sources[c.source].count;
            match offsets.iter_mut().find(|(o, _)| *o == c.offset) {
                Some(entry) => entry.1 = entry.1.min(count),
                None => offsets.push((c.offset, count)),
            }
        }
        if let [(offset, count)] = offsets[..] {
            if count <= corners.saturating_mul(4).saturating_add(1024) {
                return VertexMap::Table {
                    offset,
                    table: vec![u32::MAX; count],
                };
            }
        }
        let mut key = KeyLayout {
            offsets: [0; 4],
            shifts: [0; 4],
            n: offsets.len(),
        };
        let mut bits = 0u32;
        for (k, &(offset, count)) in offsets.iter().enumerate() {
            key.offsets[k] = offset;
            key.shifts[k] = bits;
            bits += usize::BITS - count.saturating_sub(1).leading_zeros();
        }
        // Distinct tuples are usually about as many as the largest source has elements; both
        // bounds come from data already parsed.
        let largest = offsets.iter().map(|o| o.1).max().unwrap_or(0);
        let capacity = corners.min(largest);
        if bits <= 64 {
            VertexMap::Narrow {
                key,
                map: FastMap::with_capacity_and_hasher(capacity, Default::default()),
            }
        } else {
            VertexMap::Wide {
                key,
                map: FastMap::with_capacity_and_hasher(capacity, Default::default()),
            }
        }
    }

    /// The vertex of the corner at `p[base..]`, or None after recording `next` for it.
    #[inline]
    fn get_or_insert(&mut self, p: &[u32], base: usize, next: u32) -> Option<u32> {
        match self {
            VertexMap::Table { offset, table } => {
                let slot = &mut table[p[base + *offset] as usize];
                if *slot == u32::MAX {
                    *slot = next;
                    None
                } else {
                    Some(*slot)
                }
            }
            VertexMap::Narrow { key, map } => match map.entry(key.narrow(p, base)) {
                Entry::Occupied(e) => Some(*e.get()),
                Entry::Vacant(e) => {
                    e.insert(next);
                    None
                }
            },
            VertexMap::Wide { key, map } => match map.entry(key.wide(p, base)) {
                Entry::Occupied(e) => Some(*e.get()),
                Entry::Vacant(e) => {
                    e.insert(next);
                    None
                }
            },
        }
    }
}

/// Numbers `items` (indices into some list, whose keys `key` gives) by first use: each item
/// becomes the number of its key's first occurrence among the distinct keys in order, and the
/// returned list holds, per number, the item that first had it, whatever the thread count: one
/// `HashMap` per shard of the keys split by `hash` ([`crate::shard`]). `capacity` is the
/// expected number of distinct keys (spread over the shards).
fn first_use<K: Copy + Eq + std::hash::Hash + Send + Sync>(
    items: &mut [u32],
    key: impl Fn(u32) -> K + Sync,
    hash: impl Fn(K) -> u64 + Sync,
    capacity: usize,
) -> Vec<u32> {
    crate::shard::first_uses(items, |shard, shards, items, first| {
        let shard_capacity = capacity / shards + capacity / (16 * shards) + 16;
        let mut map: HashMap<K, u32, BuildHasherDefault<KeyHasher>> =
            HashMap::with_capacity_and_hasher(shard_capacity, Default::default());
        for (i, &item) in items.iter().enumerate() {
            let k = key(item);
            if crate::shard::owner(hash(k), shards) != shard {
                continue;
            }
            let at = *map.entry(k).or_insert(i as u32);
            first[i].store(at, Ordering::Relaxed);
        }
    })
}

/// [`first_use_anchored`] when `anchor` gives each item's anchor and their count, else
/// [`first_use`] with `hash`.
fn first_use_either<K: Copy + Eq + std::hash::Hash + Send + Sync>(
    items: &mut [u32],
    key: impl Fn(u32) -> K + Sync,
    hash: impl Fn(K) -> u64 + Sync,
    anchor: Option<(impl Fn(u32) -> u32 + Sync, usize)>,
    capacity: usize,
) -> Vec<u32> {
    match anchor {
        Some((anchor, count)) => first_use_anchored(items, anchor, key, count, capacity),
        None => first_use(items, key, hash, capacity),
    }
}

/// [`first_use`] for keys that each have an anchor below `count` (a tuple's position index):
/// a key is looked up among the earlier keys of its anchor, in a table indexed by the anchor,
/// instead of in a hash map. On a mesh whose corners use nearby positions (as exporters write
/// them) the lookups stay in cache, which a hash's scattered slots do not. The shards own
/// ranges of anchors. An anchor's first [`CHAIN`] keys are chained from its slot; later ones
/// (a position with that many distinct tuples) go to a hash map of the shard's, so a lookup
/// costs at most `CHAIN` comparisons and a probe.
fn first_use_anchored<K: Copy + Eq + std::hash::Hash + Send + Sync>(
    items: &mut [u32],
    anchor: impl Fn(u32) -> u32 + Sync,
    key: impl Fn(u32) -> K + Sync,
    count: usize,
    capacity: usize,
) -> Vec<u32> {
    const CHAIN: usize = 8;
    const END: u32 = u32::MAX;
    crate::shard::first_uses(items, |shard, shards, items, first| {
        // Anchors `lo..hi`: those with `anchor * shards / count == shard`.
        let (lo, hi) = (
            (shard * count).div_ceil(shards),
            ((shard + 1) * count).div_ceil(shards),
        );
        let mut head = vec![END; hi - lo];
        // (key, its first position, the next entry of the anchor's chain)
        let mut entries: Vec<(K, u32, u32)> = Vec::with_capacity(capacity / shards + 16);
        let mut overflow: HashMap<K, u32, BuildHasherDefault<KeyHasher>> = HashMap::default();
        for (i, &item) in items.iter().enumerate() {
            let a = anchor(item) as usize;
            if a < lo || a >= hi {
                continue;
            }
            let k = key(item);
            let slot = &mut head[a - lo];
            let mut e = *slot;
            let mut walked = 0;
            let at = loop {
                if e == END {
                    if walked < CHAIN {
                        entries.push((k, i as u32, *slot));
                        *slot = (entries.len() - 1) as u32;
                        break i as u32;
                    }
                    break *overflow.entry(k).or_insert(i as u32);
                }
                let (ek, at, next) = entries[e as usize];
                if ek == k {
                    break at;
                }
                e = next;
                walked += 1;
            };
            first[i].store(at, Ordering::Relaxed);
        }
    })
}

/// A fast hasher for packed index tuples (murmur3's 64-bit finaliser); not DoS-resistant,
/// which a cooker of local files does not need.
#[derive(Default)]
struct KeyHasher(u64);

#[inline]
fn fmix64(mut x: u64) -> u64 {
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^ (x >> 33)
}

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
        self.0 = fmix64(self.0);
    }

    fn write_u64(&mut self, x: u64) {
        self.0 = fmix64(self.0 ^ x);
    }

    fn write_u128(&mut self, x: u128) {
        self.0 = fmix64(fmix64(self.0 ^ x as u64) ^ (x >> 64) as u64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::CookError;
    use glam::Mat3;
    use std::path::Path;

    #[test]
    fn parallel_de_indexing_gives_the_serial_part() {
        // A polylist of triangles to hexagons over scattered positions (repeated tuples,
        // degenerate and self-intersecting polygons), normals at their own offset, a NaN normal
        // and a NaN texture coordinate: the deferred, sharded path must build the very part the
        // corner-by-corner path builds, and say the same warnings.
        de_index_both_ways(4000, |j| 3 + j % 4, 7);
    }

    #[test]
    fn parallel_de_indexing_of_quad_chunks_and_crowded_positions_gives_the_serial_part() {
        // More polygons than one chunk of the parallel split holds: chunks of triangles and
        // quads only (split in parallel) before chunks with pentagons and hexagons (through the
        // triangulator), and 13 tuples for some positions, past the anchored map's chains.
        de_index_both_ways(
            3 * POLYGON_CHUNK / 2,
            |j| {
                if j < POLYGON_CHUNK {
                    3 + j % 2
                } else {
                    3 + j % 4
                }
            },
            13,
        );
    }

    /// Lowers a polylist of `polygons` polygons of `size(j)` corners over scattered positions
    /// (repeated tuples, degenerate and self-intersecting polygons), `normal_count` normals at
    /// their own offset, a NaN normal and a NaN texture coordinate, corner by corner and deferred:
    /// the two parts and their warnings must be the same.
    fn de_index_both_ways(polygons: usize, size: impl Fn(usize) -> usize, normal_count: usize) {
        // A polylist of triangles to hexagons over scattered positions (repeated tuples,
        // degenerate and self-intersecting polygons), normals at their own offset, a NaN normal
        // and a NaN texture coordinate: the deferred, sharded path must build the very part the
        // corner-by-corner path builds, and say the same warnings.
        let side = 40usize;
        let pos: Vec<f32> = (0..side * side)
            .flat_map(|i| {
                [
                    (i % side) as f32,
                    (i / side) as f32,
                    ((i * 7) % 5) as f32 * 0.1,
                ]
            })
            .collect();
        let mut normals: Vec<f32> = (0..normal_count)
            .flat_map(|k| [0.0, k as f32, 1.0])
            .collect();
        normals[4] = f32::NAN;
        let mut uvs: Vec<f32> = (0..side * side)
            .flat_map(|i| [i as f32 * 0.01, 0.5])
            .collect();
        uvs[11] = f32::NAN;
        let (mut vcount, mut p) = (Vec::new(), Vec::new());
        let mut seed = 12345u64;
        for j in 0..polygons {
            let n = size(j);
            vcount.push(n.to_string());
            for _ in 0..n {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let v = (seed >> 33) as usize % (side * side / 8);
                p.extend([v.to_string(), (j % normal_count).to_string(), v.to_string()]);
            }
        }
        let rest = format!(
            "{}{}<polylist material=\"m\" count=\"{}\">\n\
             <input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
             <input semantic=\"NORMAL\" source=\"#n\" offset=\"1\"/>\n\
             <input semantic=\"TEXCOORD\" source=\"#t\" offset=\"2\"/>\n\
             <vcount>{}</vcount><p>{}</p></polylist>\n",
            source("n", &["X", "Y", "Z"], &normals),
            source("t", &["S", "T"], &uvs),
            vcount.len(),
            vcount.join(" "),
            p.join(" ")
        );
        let xml = doc("<up_axis>Z_UP</up_axis>", &geometry(&pos, &rest));
        let run = |at: usize| {
            PARALLEL_CORNERS_NOW.store(at, Ordering::Relaxed);
            let out = lower_str(&xml).unwrap();
            PARALLEL_CORNERS_NOW.store(PARALLEL_CORNERS, Ordering::Relaxed);
            out
        };
        let (serial, serial_warnings) = run(usize::MAX);
        let (parallel, parallel_warnings) = run(0);
        let (a, b) = (&serial[0].parts[0], &parallel[0].parts[0]);
        assert!(
            a.indices.len() > 10_000 && a.positions.len() > 100,
            "{}",
            a.indices.len()
        );
        assert_eq!(a.indices, b.indices);
        let bits = |v: &[[f32; 3]]| v.iter().map(|x| x.map(f32::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(&a.positions), bits(&b.positions));
        assert_eq!(
            bits(a.normals.as_ref().unwrap()),
            bits(b.normals.as_ref().unwrap())
        );
        let uv_bits = |v: &[[f32; 2]]| v.iter().map(|x| x.map(f32::to_bits)).collect::<Vec<_>>();
        assert_eq!(
            uv_bits(a.uvs.as_ref().unwrap()),
            uv_bits(b.uvs.as_ref().unwrap())
        );
        assert_eq!(serial_warnings, parallel_warnings);
        assert!(
            serial_warnings
                .iter()
                .any(|w| w.contains("NaN or infinite normals"))
                && serial_warnings
                    .iter()
                    .any(|w| w.contains("texture coordinates"))
                && serial_warnings.iter().any(|w| w.contains("degenerate")),
            "{serial_warnings:?}"
        );
    }

    /// A COLLADA document with `asset` inside `<asset>` and `geometries` inside
    /// `<library_geometries>`.
    fn doc(asset: &str, geometries: &str) -> String {
        format!(
            "<?xml version=\"1.0\"?>\n\
             <COLLADA xmlns=\"http://www.collada.org/2005/11/COLLADASchema\" version=\"1.4.1\">\n\
             <asset>{asset}</asset>\n\
             <library_geometries>\n{geometries}\n</library_geometries>\n\
             </COLLADA>\n"
        )
    }

    /// `<source id>` with a float_array and an accessor with one named param per component.
    fn source(id: &str, params: &[&str], values: &[f32]) -> String {
        let text: Vec<String> = values.iter().map(|v| v.to_string()).collect();
        let stride = params.len().max(1);
        let params: String = params
            .iter()
            .map(|p| format!("<param name=\"{p}\" type=\"float\"/>"))
            .collect();
        format!(
            "<source id=\"{id}\">\n\
             <float_array id=\"{id}-array\" count=\"{}\">{}</float_array>\n\
             <technique_common><accessor source=\"#{id}-array\" count=\"{}\" stride=\"{}\">{params}</accessor></technique_common>\n\
             </source>\n",
            values.len(),
            text.join(" "),
            values.len() / stride,
            stride
        )
    }

    /// A geometry `g` whose mesh has positions `pos`, `<vertices id="v">`, and `rest`.
    fn geometry(pos: &[f32], rest: &str) -> String {
        format!(
            "<geometry id=\"g\">\n<mesh>\n{}<vertices id=\"v\">\n<input semantic=\"POSITION\" source=\"#pos\"/>\n</vertices>\n{rest}</mesh>\n</geometry>",
            source("pos", &["X", "Y", "Z"], pos)
        )
    }

    /// As [`geometry`], with every id suffixed by `k` (so that many can share a document).
    fn numbered(k: usize, pos: &[f32], rest: &str) -> String {
        geometry(pos, rest)
            .replace("id=\"g\"", &format!("id=\"g{k}\""))
            .replace("id=\"v\"", &format!("id=\"v{k}\""))
            .replace("\"#v\"", &format!("\"#v{k}\""))
            .replace("pos", &format!("pos{k}"))
    }

    fn lower_str(xml: &str) -> Result<(Vec<Geometry>, Vec<String>)> {
        let doc = roxmltree::Document::parse(xml).expect("test XML parses");
        let ctx = Ctx::new(Path::new("test.dae"), &doc)?;
        let g = lower(&ctx, &UvSets::new())?;
        Ok((g, ctx.warnings.into_inner().unwrap()))
    }

    fn one_part(xml: &str) -> Part {
        let (g, _) = lower_str(xml).unwrap();
        assert_eq!(g.len(), 1);
        assert_eq!(g[0].parts.len(), 1, "parts of {:?}", g[0]);
        g[0].parts[0].clone()
    }

    /// (line, element, message) of an element error.
    fn element_error(xml: &str) -> (u32, String, String) {
        match lower_str(xml) {
            Err(CookError::Element {
                line,
                element,
                message,
                file,
            }) => {
                assert_eq!(file, Path::new("test.dae"));
                (line, element, message)
            }
            other => panic!("expected an element error, got {other:?}"),
        }
    }

    /// 1-based line of the first occurrence of `needle`.
    fn line_of(xml: &str, needle: &str) -> u32 {
        let at = xml.find(needle).expect("needle in xml");
        xml[..at].matches('\n').count() as u32 + 1
    }

    fn sub(a: [f32; 3], b: [f32; 3]) -> [f64; 3] {
        [
            (a[0] - b[0]) as f64,
            (a[1] - b[1]) as f64,
            (a[2] - b[2]) as f64,
        ]
    }

    fn cross(u: [f64; 3], v: [f64; 3]) -> [f64; 3] {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    }

    /// Face normals (unnormalised) of a part's triangles.
    fn face_normals(part: &Part) -> Vec<[f64; 3]> {
        part.indices
            .chunks(3)
            .map(|t| {
                let [a, b, c] = [0, 1, 2].map(|k| part.positions[t[k] as usize]);
                cross(sub(b, a), sub(c, a))
            })
            .collect()
    }

    fn area(part: &Part) -> f64 {
        face_normals(part)
            .iter()
            .map(|n| (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() / 2.0)
            .sum()
    }

    const QUAD: [f32; 12] = [0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.];

    #[test]
    fn triangles_with_separate_offsets() {
        let xml = doc(
            "",
            &geometry(
                &QUAD,
                &format!(
                    "{}<triangles material=\"mat\" count=\"2\">\n\
                     <input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                     <input semantic=\"NORMAL\" source=\"#n\" offset=\"1\"/>\n\
                     <p>0 0 1 0 2 0  0 0 2 0 3 0</p>\n</triangles>\n",
                    source("n", &["X", "Y", "Z"], &[0., 0., 1.])
                ),
            ),
        );
        let part = one_part(&xml);
        assert_eq!(part.material_symbol, "mat");
        assert_eq!(part.indices, vec![0, 1, 2, 0, 2, 3]);
        assert_eq!(
            part.positions,
            vec![[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]]
        );
        assert_eq!(part.normals, Some(vec![[0., 0., 1.]; 4]));
        assert_eq!(part.uvs, None);
        for n in face_normals(&part) {
            assert!(n[2] > 0.0, "counter-clockwise about +z");
        }
    }

    #[test]
    fn polylist_convex_and_concave() {
        // A quad, a triangle, a convex pentagon, and a concave L-shaped hexagon.
        let mut pos = QUAD.to_vec();
        pos.extend([5., 0., 0., 6., 0., 0., 5., 1., 0.]); // 4..7 triangle
        pos.extend([
            10., 0., 0., 12., 0., 0., 13., 1., 0., 11., 2., 0., 9., 1., 0.,
        ]); // 7..12
        pos.extend([
            20., 0., 0., 22., 0., 0., 22., 1., 0., 21., 1., 0., 21., 2., 0., 20., 2., 0.,
        ]); // 12..18
        let xml = doc(
            "",
            &geometry(
                &pos,
                "<polylist count=\"4\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                 <vcount>4 3 5 6</vcount>\n<p>0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17</p>\n</polylist>\n",
            ),
        );
        let part = one_part(&xml);
        assert_eq!(part.indices.len() / 3, 2 + 1 + 3 + 4);
        assert_eq!(part.positions.len(), 18);
        // quad 1, triangle 0.5, pentagon 5 (shoelace), L 3
        assert!(
            (area(&part) - (1.0 + 0.5 + 5.0 + 3.0)).abs() < 1e-9,
            "{}",
            area(&part)
        );
        for n in face_normals(&part) {
            assert!(n[2] > 0.0);
        }
    }

    #[test]
    fn concave_polygon_area_is_exact() {
        // An arrow head (4 corners, reflex at the first) and a comb (12 corners, 4 reflex, no
        // three on a line).
        let comb: [[f32; 2]; 12] = [
            [0., 0.],
            [7., 0.],
            [7., 3.],
            [6., 3.],
            [6., 1.],
            [5., 1.5],
            [5., 3.],
            [2., 3.],
            [2., 0.5],
            [1., 1.],
            [1., 3.],
            [0., 3.],
        ];
        let mut pos = vec![1., 1., 0., 0., 3., 0., 0., 0., 0., 3., 0., 0.];
        for p in comb {
            pos.extend([p[0], p[1], 0.0]);
        }
        let xml = doc(
            "",
            &geometry(
                &pos,
                "<polylist count=\"2\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                 <vcount>4 12</vcount>\n<p>0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15</p>\n</polylist>\n",
            ),
        );
        let part = one_part(&xml);
        assert_eq!(part.indices.len() / 3, 2 + 10);
        // arrow: 4.5 − 1.5 = 3 (the triangle (0,0),(3,0),(0,3) less its notch); comb by shoelace.
        let shoelace: f64 = (0..12)
            .map(|i| {
                let (a, b) = (comb[i].map(f64::from), comb[(i + 1) % 12].map(f64::from));
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
            / 2.0;
        assert_eq!(shoelace, 21.0 - 1.75 - 2.25);
        assert!(
            (area(&part) - (3.0 + shoelace)).abs() < 1e-9,
            "{}",
            area(&part)
        );
        for n in face_normals(&part) {
            assert!(n[2] > 0.0);
        }
    }

    #[test]
    fn polygons_with_a_hole() {
        // <polygons>: a plain pentagon <p>, then a 4×4 square with a 2×2 square hole (<ph>).
        let pos = [
            0., 0., 0., 4., 0., 0., 4., 4., 0., 0., 4., 0., // outer 0..4
            1., 1., 0., 3., 1., 0., 3., 3., 0., 1., 3.,
            0., // hole 4..8 (counter-clockwise too)
            10., 0., 0., 12., 0., 0., 13., 1., 0., 11., 2., 0., 9., 1., 0., // pentagon 8..13
        ];
        let xml = doc(
            "",
            &geometry(
                &pos,
                "<polygons count=\"2\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                 <p>8 9 10 11 12</p>\n<ph><p>0 1 2 3</p><h>7 6 5 4</h></ph>\n</polygons>\n",
            ),
        );
        let part = one_part(&xml);
        // pentagon: 3; square with hole: 4 + 4 corners, plus 2 for the bridge, minus 2.
        assert_eq!(part.indices.len() / 3, 3 + 8);
        assert_eq!(part.positions.len(), 13);
        assert!(
            (area(&part) - (5.0 + 16.0 - 4.0)).abs() < 1e-9,
            "{}",
            area(&part)
        );
        for n in face_normals(&part) {
            assert!(n[2] > 0.0);
        }
    }

    #[test]
    fn tristrips_alternate_winding() {
        // Bottom b_k = (k, 0) and top t_k = (k, 1), as b0 t0 b1 t1 b2 t2. A zigzag strip
        // b0 t0 b1 t1 b2 (3 triangles, all clockwise about +z), and t0 b0 t1 b1 (2 triangles, all
        // counter-clockwise).
        let pos = [
            0., 0., 0., 0., 1., 0., 1., 0., 0., 1., 1., 0., 2., 0., 0., 2., 1., 0.,
        ];
        let xml = doc(
            "",
            &geometry(
                &pos,
                "<tristrips count=\"2\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                 <p>0 1 2 3 4</p>\n<p>1 0 3 2</p>\n</tristrips>\n",
            ),
        );
        let part = one_part(&xml);
        assert_eq!(part.indices.len() / 3, 5);
        let normals = face_normals(&part);
        assert!(normals[..3].iter().all(|n| n[2] < 0.0), "{normals:?}");
        assert!(normals[3..].iter().all(|n| n[2] > 0.0), "{normals:?}");
        // every other triangle swaps its first two corners
        assert_eq!(part.indices[..9], [0, 1, 2, 2, 1, 3, 2, 3, 4]);
    }

    #[test]
    fn trifans() {
        // A fan of 6 corners around (0, 0): 4 triangles; and one of 3 corners: 1 triangle.
        let pos = [
            0., 0., 0., 2., 0., 0., 2., 1., 0., 1., 2., 0., -1., 2., 0., -2., 1., 0.,
        ];
        let xml = doc(
            "",
            &geometry(
                &pos,
                "<trifans count=\"2\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                 <p>0 1 2 3 4 5</p>\n<p>0 1 2</p>\n</trifans>\n",
            ),
        );
        let part = one_part(&xml);
        assert_eq!(part.indices.len() / 3, 5);
        assert_eq!(&part.indices[..12], &[0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5]);
        assert!(face_normals(&part).iter().all(|n| n[2] > 0.0));
    }

    #[test]
    fn inputs_sharing_an_offset_and_two_uv_sets() {
        // VERTEX and NORMAL share offset 0; TEXCOORD set 1 at offset 1, set 0 at offset 2.
        let xml = doc(
            "",
            &geometry(
                &QUAD,
                &format!(
                    "{}{}{}<triangles count=\"2\">\n\
                     <input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                     <input semantic=\"NORMAL\" source=\"#n\" offset=\"0\"/>\n\
                     <input semantic=\"TEXCOORD\" source=\"#uv1\" offset=\"1\" set=\"1\"/>\n\
                     <input semantic=\"TEXCOORD\" source=\"#uv0\" offset=\"2\" set=\"0\"/>\n\
                     <p>0 0 0  1 0 1  2 0 1  0 0 0  2 0 1  3 0 0</p>\n</triangles>\n",
                    source(
                        "n",
                        &["X", "Y", "Z"],
                        &[0., 0., 1., 0., 0., 1., 0., 0., 1., 0., 0., 1.]
                    ),
                    source("uv1", &["S", "T"], &[0.5, 0.5]),
                    source("uv0", &["S", "T"], &[0.0, 0.25, 1.0, 0.75])
                ),
            ),
        );
        let part = one_part(&xml);
        // Keys (position/normal, set 0): (0,0) (1,1) (2,1) (3,0): 4 vertices.
        assert_eq!(part.positions.len(), 4);
        assert_eq!(part.indices, vec![0, 1, 2, 0, 2, 3]);
        assert_eq!(
            part.uvs,
            Some(vec![[0.0, 0.75], [1.0, 0.25], [1.0, 0.25], [0.0, 0.75]])
        );
        assert_eq!(part.normals.as_ref().map(|n| n.len()), Some(4));
    }

    #[test]
    fn the_selected_uv_set_is_used() {
        // TEXCOORD set 1 at offset 1, set 0 at offset 2; uv_sets selects set 1 for symbol "m"
        // of geometry "g" and nothing for symbol "n".
        let prim = |symbol: &str| {
            format!(
                "<triangles material=\"{symbol}\" count=\"1\">\n\
                 <input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                 <input semantic=\"TEXCOORD\" source=\"#uv1\" offset=\"1\" set=\"1\"/>\n\
                 <input semantic=\"TEXCOORD\" source=\"#uv0\" offset=\"2\" set=\"0\"/>\n\
                 <p>0 0 0  1 1 0  2 1 1</p>\n</triangles>\n"
            )
        };
        let xml = doc(
            "",
            &geometry(
                &QUAD,
                &format!(
                    "{}{}{}{}",
                    source("uv1", &["S", "T"], &[0.5, 0.25, 0.75, 1.0]),
                    source("uv0", &["S", "T"], &[0.0, 0.0, 1.0, 1.0]),
                    prim("m"),
                    prim("n")
                ),
            ),
        );
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let ctx = Ctx::new(Path::new("test.dae"), &doc).unwrap();
        let sets: UvSets = [("g".to_string(), [("m".to_string(), 1)].into())].into();
        let g = lower(&ctx, &sets).unwrap();
        let [m, n] = &g[0].parts[..] else {
            panic!("two parts expected: {:?}", g[0].parts)
        };
        assert_eq!(m.uvs, Some(vec![[0.5, 0.75], [0.75, 0.0], [0.75, 0.0]]));
        assert_eq!(n.uvs, Some(vec![[0.0, 1.0], [0.0, 1.0], [1.0, 0.0]]));
        assert!(ctx.warnings.lock().unwrap().is_empty());
    }

    #[test]
    fn color_inputs_give_vertex_colours() {
        // RGB at its own offset (alpha 1), two sets (the lowest wins); a NaN and an
        // out-of-range value are repaired with warnings.
        let xml = doc(
            "",
            &format!(
                "<geometry id=\"g\"><mesh>{}{}{}<vertices id=\"v\">\
                 <input semantic=\"POSITION\" source=\"#pos\"/></vertices>\
                 <triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\
                 <input semantic=\"COLOR\" source=\"#c1\" offset=\"1\" set=\"1\"/>\
                 <input semantic=\"COLOR\" source=\"#c0\" offset=\"2\" set=\"0\"/>\
                 <p>0 0 2 1 0 1 2 0 0</p></triangles>\
                 </mesh></geometry>",
                source("pos", &["X", "Y", "Z"], &QUAD[..9]),
                source("c1", &["R", "G", "B"], &[0.5; 3]),
                source(
                    "c0",
                    &["R", "G", "B"],
                    &[0.25, 0.5, 1.0, 2.0, f32::NAN, 0.0, 0.0, 0.0, 1.0]
                )
            ),
        );
        let (g, warnings) = lower_str(&xml).unwrap();
        let part = &g[0].parts[0];
        assert_eq!(
            part.colors,
            Some(vec![
                [0.0, 0.0, 1.0, 1.0],
                [2.0, 0.0, 0.0, 1.0],
                [0.25, 0.5, 1.0, 1.0],
            ])
        );
        assert!(
            warnings
                .iter()
                .any(|w| w.contains("NaN or infinite vertex colours")),
            "{warnings:?}"
        );
        // RGBA in <vertices>, alpha kept and clamped.
        let xml = doc(
            "",
            &format!(
                "<geometry id=\"g\"><mesh>{}{}<vertices id=\"v\">\
                 <input semantic=\"POSITION\" source=\"#pos\"/>\
                 <input semantic=\"COLOR\" source=\"#c\"/></vertices>\
                 <triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2</p></triangles>\
                 </mesh></geometry>",
                source("pos", &["X", "Y", "Z"], &QUAD[..9]),
                source("c", &["R", "G", "B", "A"], &[1., 0., 0., 0.5, 0., 1., 0., 1., 0., 0., 1., 3.])
            ),
        );
        let (g, warnings) = lower_str(&xml).unwrap();
        assert_eq!(
            g[0].parts[0].colors,
            Some(vec![[1., 0., 0., 0.5], [0., 1., 0., 1.], [0., 0., 1., 1.]])
        );
        assert!(
            warnings
                .iter()
                .any(|w| w.contains("out of range") && w.contains("\"c\"")),
            "{warnings:?}"
        );
        // No COLOR, no colours.
        assert_eq!(
            one_part(&doc("", &geometry(&QUAD[..9], "<triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2</p></triangles>\n"))).colors,
            None
        );
    }

    #[test]
    fn vertices_carry_normals_and_uvs() {
        let xml = doc(
            "",
            &format!(
                "<geometry id=\"g\"><mesh>{}{}{}<vertices id=\"v\">\
                 <input semantic=\"POSITION\" source=\"#pos\"/>\
                 <input semantic=\"NORMAL\" source=\"#n\"/>\
                 <input semantic=\"TEXCOORD\" source=\"#uv\"/></vertices>\
                 <triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2</p></triangles>\
                 </mesh></geometry>",
                source("pos", &["X", "Y", "Z"], &QUAD[..9]),
                source("n", &["X", "Y", "Z"], &[0., 0., 1., 0., 1., 0., 1., 0., 0.]),
                source("uv", &["S", "T"], &[0., 0., 1., 0., 1., 1.])
            ),
        );
        let part = one_part(&xml);
        assert_eq!(
            part.normals,
            Some(vec![[0., 0., 1.], [0., 1., 0.], [1., 0., 0.]])
        );
        assert_eq!(part.uvs, Some(vec![[0., 1.], [1., 1.], [1., 0.]]));
    }

    #[test]
    fn accessor_stride_offset_and_unnamed_params() {
        // 2 leading values skipped (offset), then elements of 5 values: X, unnamed, Y, Z, unnamed.
        let values = "9 9  1 0 2 3 0  4 0 5 6 0  7 0 8 10 0";
        let xml = doc(
            "",
            &format!(
                "<geometry id=\"g\"><mesh><source id=\"pos\"><float_array id=\"a\" count=\"17\">{values}</float_array>\
                 <technique_common><accessor source=\"#a\" count=\"3\" stride=\"5\" offset=\"2\">\
                 <param name=\"X\" type=\"float\"/><param type=\"float\"/><param name=\"Y\" type=\"float\"/>\
                 <param name=\"Z\" type=\"float\"/><param type=\"float\"/></accessor></technique_common></source>\
                 <vertices id=\"v\"><input semantic=\"POSITION\" source=\"#pos\"/></vertices>\
                 <triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2</p></triangles>\
                 </mesh></geometry>"
            ),
        );
        let part = one_part(&xml);
        assert_eq!(
            part.positions,
            vec![[1., 2., 3.], [4., 5., 6.], [7., 8., 10.]]
        );
    }

    #[test]
    fn shared_and_integer_arrays() {
        // Positions from an <int_array>; normals read from the same array through another
        // source with an offset.
        let xml = doc(
            "",
            "<geometry id=\"g\"><mesh><source id=\"pos\"><int_array id=\"a\" count=\"12\">0 0 0 1 0 0 0 1 0 0 0 1</int_array>\
             <technique_common><accessor source=\"#a\" count=\"3\" stride=\"3\">\
             <param name=\"X\" type=\"int\"/><param name=\"Y\" type=\"int\"/><param name=\"Z\" type=\"int\"/>\
             </accessor></technique_common></source>\
             <source id=\"n\"><technique_common><accessor source=\"#a\" count=\"1\" stride=\"3\" offset=\"9\">\
             <param name=\"X\" type=\"int\"/><param name=\"Y\" type=\"int\"/><param name=\"Z\" type=\"int\"/>\
             </accessor></technique_common></source>\
             <vertices id=\"v\"><input semantic=\"POSITION\" source=\"#pos\"/></vertices>\
             <triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\
             <input semantic=\"NORMAL\" source=\"#n\" offset=\"1\"/><p>0 0 1 0 2 0</p></triangles>\
             </mesh></geometry>",
        );
        let part = one_part(&xml);
        assert_eq!(
            part.positions,
            vec![[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]]
        );
        assert_eq!(part.normals, Some(vec![[0., 0., 1.]; 3]));
    }

    #[test]
    fn z_up_and_unit_conversion() {
        let xml = doc(
            "<unit meter=\"0.01\"/><up_axis>Z_UP</up_axis>",
            &geometry(
                &[1., 2., 3., 101., 2., 3., 1., 202., 3.],
                &format!(
                    "{}<triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\
                     <input semantic=\"NORMAL\" source=\"#n\" offset=\"0\"/><p>0 1 2</p></triangles>\n",
                    source("n", &["X", "Y", "Z"], &[0., 0., 1., 1., 0., 0., 0., 1., 0.])
                ),
            ),
        );
        let part = one_part(&xml);
        // (x, y, z) → (x, z, −y), times 0.01; normals rotated only.
        let expected = [
            [0.01f32, 0.03, -0.02],
            [1.01, 0.03, -0.02],
            [0.01, 0.03, -2.02],
        ];
        for (p, e) in part.positions.iter().zip(expected) {
            for k in 0..3 {
                assert!(
                    (p[k] - e[k]).abs() <= 1e-6 * e[k].abs().max(1.0),
                    "{p:?} vs {e:?}"
                );
            }
        }
        assert_eq!(
            part.normals,
            Some(vec![[0., 1., 0.], [1., 0., 0.], [0., 0., -1.]])
        );
        // The rotation keeps winding: the triangle faced +z in the file, +y after.
        let n = face_normals(&part)[0];
        assert!(n[1] > 0.0 && n[0] == 0.0 && n[2] == 0.0);
    }

    #[test]
    fn x_up_conversion_is_exact() {
        let xml = doc(
            "<up_axis>X_UP</up_axis>",
            &geometry(
                &[1., 2., 3., 4., 5., 6., 7., 8., 10.],
                "<triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2</p></triangles>\n",
            ),
        );
        let part = one_part(&xml);
        // (x, y, z) → (−y, x, z)
        assert_eq!(
            part.positions,
            vec![[-2., 1., 3.], [-5., 4., 6.], [-8., 7., 10.]]
        );
    }

    #[test]
    fn mirroring_frames_flip_winding() {
        let xml = doc(
            "",
            &geometry(
                &QUAD,
                "<triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2</p></triangles>\n",
            ),
        );
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let mut ctx = Ctx::new(Path::new("test.dae"), &doc).unwrap();
        ctx.rotation = Mat3::from_diagonal(glam::Vec3::new(1.0, 1.0, -1.0));
        ctx.axis = glam::Mat4::from_mat3(ctx.rotation);
        let g = lower(&ctx, &UvSets::new()).unwrap();
        assert_eq!(g[0].parts[0].indices, vec![0, 2, 1]);
    }

    #[test]
    fn degenerate_triangles_are_dropped() {
        // A repeated index, three collinear points, and one real triangle.
        let pos = [0., 0., 0., 1., 0., 0., 2., 0., 0., 0., 1., 0.];
        let xml = doc(
            "",
            &geometry(
                &pos,
                "<triangles count=\"3\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\
                 <p>0 0 1  0 1 2  0 1 3</p></triangles>\n",
            ),
        );
        let part = one_part(&xml);
        assert_eq!(part.indices, vec![0, 1, 2]);
        assert_eq!(part.positions.len(), 3, "no vertices for dropped triangles");
    }

    #[test]
    fn skipped_elements_keep_geometry_indices() {
        let xml = doc(
            "",
            &format!(
                "<geometry id=\"hull\"><convex_mesh convex_hull_of=\"#g\"/></geometry>\n{}\n\
                 <geometry id=\"curve\"><spline/></geometry>",
                geometry(
                    &QUAD,
                    "<lines count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1</p></lines>\n\
                     <triangles count=\"0\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/></triangles>\n\
                     <triangles count=\"1\" material=\"b\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2</p></triangles>\n"
                )
            ),
        );
        let (g, warnings) = lower_str(&xml).unwrap();
        let ids: Vec<&str> = g.iter().map(|g| g.id.as_str()).collect();
        assert_eq!(ids, ["hull", "g", "curve"]);
        assert_eq!(g[0].parts.len(), 0);
        assert_eq!(g[2].parts.len(), 0);
        // the empty <triangles> makes no part; the lines make none either
        assert_eq!(g[1].parts.len(), 1);
        assert_eq!(g[1].parts[0].material_symbol, "b");
        assert_eq!(warnings.len(), 3, "{warnings:?}");
        assert!(
            warnings[0].contains("geometry[@id=hull]/convex_mesh")
                && warnings[0].contains("not supported")
        );
        assert!(
            warnings[1].contains("geometry[@id=g]/mesh/lines") && warnings[1].contains("skipped")
        );
        assert!(warnings[2].contains("spline"));
    }

    #[test]
    fn parts_follow_document_order() {
        let prims: String = (0..20)
            .map(|i| {
                format!(
                    "<triangles material=\"m{i}\" count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2</p></triangles>\n"
                )
            })
            .collect();
        let geometries: String = (0..10).map(|k| numbered(k, &QUAD, &prims)).collect();
        let (g, _) = lower_str(&doc("", &geometries)).unwrap();
        assert_eq!(g.len(), 10);
        for (k, g) in g.iter().enumerate() {
            assert_eq!(g.id, format!("g{k}"));
            let symbols: Vec<String> = g.parts.iter().map(|p| p.material_symbol.clone()).collect();
            assert_eq!(
                symbols,
                (0..20).map(|i| format!("m{i}")).collect::<Vec<_>>()
            );
        }
    }

    #[test]
    fn nan_texture_coordinates_become_zero_with_a_warning() {
        let xml = doc(
            "",
            &geometry(
                &QUAD,
                "<source id=\"uv\"><float_array id=\"uva\" count=\"2\">NaN 0.5</float_array>\
                 <technique_common><accessor source=\"#uva\" count=\"1\" stride=\"2\"><param name=\"S\" type=\"float\"/>\
                 <param name=\"T\" type=\"float\"/></accessor></technique_common></source>\
                 <triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\
                 <input semantic=\"TEXCOORD\" source=\"#uv\" offset=\"1\" set=\"0\"/><p>0 0 1 0 2 0</p></triangles>\n",
            ),
        );
        let (g, warnings) = lower_str(&xml).unwrap();
        assert_eq!(g[0].parts[0].uvs, Some(vec![[0.0, 1.0]; 3]));
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].contains("texture coordinates in source \"uv\""));
    }

    // ---- errors: each names the element path and its line ----

    #[test]
    fn index_out_of_range() {
        let xml = doc(
            "",
            &geometry(
                &QUAD,
                "<triangles count=\"1\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n<p>0 1 4</p>\n</triangles>\n",
            ),
        );
        let (line, element, message) = element_error(&xml);
        assert_eq!(line, line_of(&xml, "<triangles"));
        assert_eq!(element, "library_geometries/geometry[@id=g]/mesh/triangles");
        assert!(
            message.contains("index 4") && message.contains("\"pos\" with 4 elements"),
            "{message}"
        );
    }

    #[test]
    fn float_array_count_mismatch() {
        let tri = "<triangles count=\"1\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n<p>0 1 2</p>\n</triangles>\n";
        let xml = doc("", &geometry(&QUAD, tri)).replace("count=\"12\">", "count=\"13\">");
        let (line, element, message) = element_error(&xml);
        assert_eq!(line, line_of(&xml, "<float_array"));
        assert_eq!(
            element,
            "library_geometries/geometry[@id=g]/mesh/source[@id=pos]/float_array[@id=pos-array]"
        );
        assert!(
            message.contains("count=\"13\"") && message.contains("12 values"),
            "{message}"
        );
    }

    #[test]
    fn accessor_count_beyond_the_data() {
        let tri = "<triangles count=\"1\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n<p>0 1 2</p>\n</triangles>\n";
        let xml = doc("", &geometry(&QUAD, tri))
            .replace("count=\"4\" stride=\"3\"", "count=\"5\" stride=\"3\"");
        let (line, element, message) = element_error(&xml);
        assert_eq!(line, line_of(&xml, "<accessor"));
        assert_eq!(
            element,
            "library_geometries/geometry[@id=g]/mesh/source[@id=pos]/technique_common/accessor"
        );
        assert!(
            message.contains("count=\"5\"")
                && message.contains("needs 15 values")
                && message.contains("holds 12"),
            "{message}"
        );
    }

    #[test]
    fn primitive_count_beyond_the_data() {
        let tri = "<triangles count=\"3\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n<p>0 1 2 0 2 3</p>\n</triangles>\n";
        let xml = doc("", &geometry(&QUAD, tri));
        let (line, element, message) = element_error(&xml);
        assert_eq!(line, line_of(&xml, "<triangles"));
        assert!(element.ends_with("mesh/triangles"));
        assert!(
            message.contains("count=\"3\"") && message.contains("holds 2"),
            "{message}"
        );
    }

    #[test]
    fn missing_source() {
        let tri = "<triangles count=\"1\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                   <input semantic=\"NORMAL\" source=\"#normals\" offset=\"1\"/>\n<p>0 0 1 0 2 0</p>\n</triangles>\n";
        let xml = doc("", &geometry(&QUAD, tri));
        let (line, element, message) = element_error(&xml);
        assert_eq!(line, line_of(&xml, "<input semantic=\"NORMAL\""));
        assert_eq!(
            element,
            "library_geometries/geometry[@id=g]/mesh/triangles/input"
        );
        assert!(message.contains("\"#normals\""), "{message}");
    }

    #[test]
    fn dangling_vertices_url() {
        let tri = "<triangles count=\"1\">\n<input semantic=\"VERTEX\" source=\"#nowhere\" offset=\"0\"/>\n<p>0 1 2</p>\n</triangles>\n";
        let xml = doc("", &geometry(&QUAD, tri));
        let (line, element, message) = element_error(&xml);
        assert_eq!(line, line_of(&xml, "source=\"#nowhere\""));
        assert_eq!(
            element,
            "library_geometries/geometry[@id=g]/mesh/triangles/input"
        );
        assert!(message.contains("dangling url \"#nowhere\""), "{message}");
    }

    #[test]
    fn nan_position() {
        let tri = "<triangles count=\"1\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n<p>0 1 2</p>\n</triangles>\n";
        let xml = doc(
            "",
            &geometry(&[0., 0., 0., f32::NAN, 0., 0., 0., 1., 0.], tri),
        );
        let (line, element, message) = element_error(&xml);
        assert_eq!(line, line_of(&xml, "<source id=\"pos\""));
        assert_eq!(
            element,
            "library_geometries/geometry[@id=g]/mesh/source[@id=pos]"
        );
        assert!(
            message.contains("position 1") && message.contains("NaN"),
            "{message}"
        );
        // Infinity, in the MSVC spelling, too.
        let xml = xml.replace("NaN", "-1.#INF");
        let (_, element, _) = element_error(&xml);
        assert_eq!(
            element,
            "library_geometries/geometry[@id=g]/mesh/source[@id=pos]"
        );
    }

    #[test]
    fn p_not_a_multiple_of_the_stride() {
        let tri = "<triangles count=\"1\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                   <input semantic=\"TEXCOORD\" source=\"#pos\" offset=\"1\"/>\n<p>0 0 1 1 2</p>\n</triangles>\n";
        let xml = doc("", &geometry(&QUAD, tri));
        let (line, element, message) = element_error(&xml);
        assert_eq!(line, line_of(&xml, "<p>"));
        assert_eq!(
            element,
            "library_geometries/geometry[@id=g]/mesh/triangles/p"
        );
        assert!(
            message.contains("5 indices") && message.contains("2 inputs"),
            "{message}"
        );
    }

    #[test]
    fn vcount_past_the_indices_and_bad_numbers() {
        let poly =
            "<polylist count=\"2\">\n<input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/>\n\
                    <vcount>3 4</vcount>\n<p>0 1 2 0 2 3</p>\n</polylist>\n";
        let xml = doc("", &geometry(&QUAD, poly));
        let (line, element, message) = element_error(&xml);
        assert_eq!(line, line_of(&xml, "<vcount>"));
        assert_eq!(
            element,
            "library_geometries/geometry[@id=g]/mesh/polylist/vcount"
        );
        assert!(
            message.contains("sums to 7") && message.contains("holds 6"),
            "{message}"
        );
        let xml = xml.replace("<p>0 1 2 0 2 3</p>", "<p>0 1 2 0 two 3</p>");
        let (line, element, message) = element_error(&xml);
        assert_eq!(line, line_of(&xml, "<p>"));
        assert_eq!(
            element,
            "library_geometries/geometry[@id=g]/mesh/polylist/p"
        );
        assert!(message.contains("value 4 (\"two\")"), "{message}");
    }

    #[test]
    fn hostile_attributes_are_errors_not_panics() {
        let tri = "<triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2</p></triangles>\n";
        for (from, to) in [
            ("stride=\"3\"", "stride=\"0\""),
            (
                "stride=\"3\"",
                "stride=\"3\" offset=\"18446744073709551615\"",
            ),
            (
                "count=\"4\" stride",
                "count=\"18446744073709551615\" stride",
            ),
            ("offset=\"0\"", "offset=\"18446744073709551615\""),
            ("offset=\"0\"", "offset=\"-1\""),
            ("<p>0 1 2</p>", "<p>0 1 99999999999</p>"),
            ("count=\"1\"", "count=\"4294967296\""),
        ] {
            let xml = doc("", &geometry(&QUAD, tri)).replacen(from, to, 1);
            assert!(xml.contains(to));
            assert!(
                matches!(lower_str(&xml), Err(CookError::Element { .. })),
                "{to}"
            );
        }
    }

    #[test]
    fn many_broken_geometries_give_the_first_error() {
        let bad = "<triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 9</p></triangles>\n";
        let geometries: String = (0..200).map(|k| numbered(k, &QUAD, bad)).collect();
        let (_, element, _) = element_error(&doc("", &geometries));
        assert_eq!(
            element,
            "library_geometries/geometry[@id=g0]/mesh/triangles"
        );
    }

    #[test]
    fn warnings_are_capped() {
        let lines = "<lines count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1</p></lines>\n";
        let geometries: String = (0..100).map(|k| numbered(k, &QUAD, lines)).collect();
        let (g, warnings) = lower_str(&doc("", &geometries)).unwrap();
        assert_eq!(g.len(), 100);
        assert_eq!(warnings.len(), MAX_WARNINGS + 1);
        assert!(warnings[0].contains("geometry[@id=g0]"));
        assert!(warnings[MAX_WARNINGS].ends_with(&format!(
            "{} more geometry warnings not shown",
            100 - MAX_WARNINGS
        )));
    }

    /// Lowers the geometry of every file in ../shared/corpus (run with `--ignored`): each must
    /// give geometries or a clear error, never a panic. The permanent corpus test is the
    /// cooker's; this one is for working on this module.
    #[test]
    #[ignore]
    fn corpus_geometry() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/corpus");
        let root = if root.exists() {
            root
        } else {
            Path::new("/work/shared/corpus").to_path_buf()
        };
        let mut files = Vec::new();
        let mut stack = vec![root];
        while let Some(dir) = stack.pop() {
            for e in std::fs::read_dir(&dir).unwrap().flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("dae")) {
                    files.push(p);
                }
            }
        }
        files.sort();
        let (mut ok, mut failed) = (0, 0);
        for f in &files {
            let bytes = std::fs::read(f).unwrap();
            let outcome = std::panic::catch_unwind(|| -> Result<String> {
                let text = super::super::text::decode(f, &bytes)?;
                let opts = roxmltree::ParsingOptions {
                    allow_dtd: true,
                    nodes_limit: u32::MAX,
                    ..Default::default()
                };
                let doc = roxmltree::Document::parse_with_options(&text, opts).map_err(|e| {
                    CookError::Xml {
                        file: f.clone(),
                        line: e.pos().row,
                        message: e.to_string(),
                    }
                })?;
                let ctx = Ctx::new(f, &doc)?;
                let start = std::time::Instant::now();
                let g = lower(&ctx, &UvSets::new())?;
                let tris: usize = g
                    .iter()
                    .flat_map(|g| &g.parts)
                    .map(|p| p.indices.len() / 3)
                    .sum();
                let verts: usize = g
                    .iter()
                    .flat_map(|g| &g.parts)
                    .map(|p| p.positions.len())
                    .sum();
                let warnings = ctx.warnings.lock().unwrap();
                Ok(format!(
                    "{} geometries, {tris} triangles, {verts} vertices, {} warnings, {:?}{}",
                    g.len(),
                    warnings.len(),
                    start.elapsed(),
                    warnings
                        .iter()
                        .take(3)
                        .map(|w| format!("\n     warning: {w}"))
                        .collect::<String>()
                ))
            });
            match outcome {
                Ok(Ok(s)) => {
                    ok += 1;
                    println!("OK   {}: {s}", f.display());
                }
                Ok(Err(e)) => {
                    failed += 1;
                    println!("ERR  {e}");
                }
                Err(_) => panic!("panic on {}", f.display()),
            }
        }
        println!("{ok} lowered, {failed} refused, of {}", files.len());
    }
}
