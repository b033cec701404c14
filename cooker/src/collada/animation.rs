//! Lowering, animations: `<library_animations>` channels that drive node transforms, as sampled
//! curves the player interpolates linearly (or holds, for step curves).
//!
//! # Channels
//!
//! Every `<channel source target>` of every `<animation>`, nested ones included, in document
//! order. The target is a COLLADA address: an element id, then sids down to a transform
//! element of a node (`node/sid`, `node/child_sid/sid`…), then an optional member:
//!
//! | target | writes |
//! |---|---|
//! | `node/sid` | the whole op (3, 4, 16, 9 or 7 values per key) |
//! | `node/sid.X`, `.Y`, `.Z`, `.ANGLE` | one element (`Rotate` angle = 3) |
//! | `node/sid.AXIS` | the rotation axis: three channels, elements 0–2 |
//! | `node/sid(i)` | element i; on a `<matrix>`, i counts row-major as the file does |
//! | `node/sid(r)(c)` | the `<matrix>` element at row r, column c |
//!
//! Readers disagree on the order of `(r)(c)` (three.js takes the first index as the column);
//! this one reads row first, as the matrix is written. No file of the corpus uses either form.
//!
//! Element indices are the pack's: matrix elements are column-major (`c·4 + r`), and whole
//! matrix values (float4x4, row-major in the file) are transposed. Values stay in the source
//! frame and unit: the player converts whole local matrices (`axis · L · axis⁻¹`).
//!
//! A channel drives every scene node its target node became (a node instantiated twice through
//! `<instance_node>` gets two channels). Channels whose target is not a node transform
//! (material colours, light or camera parameters, morph weights), whose node is not in the
//! visual scene, or whose member does not fit the op are skipped with one warning per reason
//! (counting them and naming the first). The sid searches of a document visit at most
//! [`SID_SEARCH_BUDGET`] elements in all, so that no file can make them quadratic. Broken data
//! (a dangling source, an accessor that reads past its array, a count that disagrees with the
//! data, NaN or infinity) is an error.
//!
//! # Samplers and resampling
//!
//! `INPUT` (times in seconds), `OUTPUT` (values; the accessor's named params pick the values
//! of each key, unnamed ones are skipped as the spec says), `INTERPOLATION` (per key, the
//! segment that starts at it; LINEAR when absent), and for curves `IN_TANGENT`/`OUT_TANGENT`.
//! Keys whose time does not increase are dropped with a warning.
//!
//! - All segments `STEP`: the keys as they are, `step = true`.
//! - `LINEAR`: the keys as they are. `BSPLINE`, `CARDINAL` and unknown names are read as
//!   LINEAR, with a warning.
//! - `BEZIER` and `HERMITE` segments are resampled to linear at [`RESAMPLE_HZ`] between their
//!   keys (keys kept; even spacing, at most 1/30 s give or take float rounding of the times).
//!   Tangents are 2D control points (time, value) per dimension, or 1D values at a third of
//!   the segment when the tangent accessor has one value per dimension. Hermite
//!   tangents T become Bézier control points P ± T/3. Control times are clamped to the segment
//!   and the curve's time is solved for each sample by bisection. A channel never grows past
//!   [`MAX_SAMPLES`] keys: longer curves are sampled more coarsely, and the channels of a
//!   document share a budget ([`ANIMATION_VALUES_BUDGET`]) that bounds both resampling and the
//!   copies made for nodes instantiated more than once; channels past it are skipped.
//! - A `STEP` segment among others becomes a hold: an extra key [`HOLD_EPSILON`] seconds (or a
//!   quarter of the segment, if shorter) before the next key, with the previous value.

use super::dom::{children, tag, Ctx};
use super::floats::parse_number;
use super::nodes::Targets;
use crate::error::Result;
use crate::scene::Scene;
use roxmltree::Node;
use shadelab_format::{AnimationChannel, TransformOp, NONE};

/// Sampling rate of resampled curve segments (at least; short segments keep their two keys).
pub const RESAMPLE_HZ: f64 = 30.0;
/// Most keys one resampled channel may hold.
pub const MAX_SAMPLES: usize = 1 << 20;
/// Numbers (key times and values) that the channels of one document may hold in all, on top
/// of one per byte of the document (more than its own keys can need): resampling and the
/// copies that `<instance_node>` makes are bounded by it, so a small file cannot ask for
/// gigabytes of curves or hours of resampling. Channels past it are skipped with a warning.
pub const ANIMATION_VALUES_BUDGET: usize = 1 << 22;
/// How far before the next key a hold key goes, in seconds.
pub const HOLD_EPSILON: f64 = 1e-4;

/// Lowers every channel of the document into `scene.animations`.
pub fn lower(ctx: &Ctx, scene: &mut Scene, targets: &Targets) -> Result<()> {
    let root = ctx.doc.root_element();
    let mut skipped = Skipped {
        values_left: ANIMATION_VALUES_BUDGET.saturating_add(ctx.doc.input_text().len()),
        ..Skipped::default()
    };
    let channels = children(root, "library_animations")
        .flat_map(|l| l.descendants())
        .filter(|n| {
            tag(n) == "channel" && n.parent_element().is_some_and(|p| tag(&p) == "animation")
        });
    for channel in channels {
        lower_channel(ctx, scene, targets, channel, &mut skipped)?;
    }
    skipped.report(ctx);
    Ok(())
}

/// Elements the sid searches of one document may visit in all: far more than any real file
/// needs, few enough that a file of many channels over a huge hierarchy cannot hang the cook.
pub const SID_SEARCH_BUDGET: usize = 50_000_000;

/// Skipped channels, counted per reason so that a file with many does not flood the log, and
/// what is left of the sid search budget.
struct Skipped<'a, 'i> {
    reasons: Vec<(&'static str, usize, Node<'a, 'i>, String)>,
    search_budget: usize,
    /// What is left of the document's [`ANIMATION_VALUES_BUDGET`].
    values_left: usize,
}

impl Default for Skipped<'_, '_> {
    fn default() -> Self {
        Skipped {
            reasons: Vec::new(),
            search_budget: SID_SEARCH_BUDGET,
            values_left: ANIMATION_VALUES_BUDGET,
        }
    }
}

impl<'a, 'i> Skipped<'a, 'i> {
    fn add(&mut self, reason: &'static str, at: Node<'a, 'i>, target: &str) {
        match self.reasons.iter_mut().find(|r| r.0 == reason) {
            Some(r) => r.1 += 1,
            None => self.reasons.push((reason, 1, at, target.to_string())),
        }
    }

    fn report(&self, ctx: &Ctx) {
        for (reason, count, at, first) in &self.reasons {
            let s = if *count == 1 { "" } else { "s" };
            ctx.warn(
                *at,
                format!("{count} animation channel{s} skipped: {reason} (first: \"{first}\")"),
            );
        }
    }
}

/// The member part of a target address.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Member<'t> {
    Whole,
    Name(&'t str),
    Index(usize),
    Index2(usize, usize),
}

/// Splits `id/sid/…/sid.MEMBER` into its path and member. None when the syntax is broken.
fn split_target(target: &str) -> Option<(Vec<&str>, Member<'_>)> {
    let (path, last) = match target.rfind('/') {
        Some(i) => (&target[..i], &target[i + 1..]),
        None => return None,
    };
    let (sid, member) = if let Some(p) = last.find('(') {
        let mut idx = Vec::new();
        let mut rest = &last[p..];
        while let Some(r) = rest.strip_prefix('(') {
            let close = r.find(')')?;
            idx.push(r[..close].trim().parse::<usize>().ok()?);
            rest = &r[close + 1..];
        }
        if !rest.is_empty() {
            return None;
        }
        let member = match idx.as_slice() {
            [i] => Member::Index(*i),
            [r, c] => Member::Index2(*r, *c),
            _ => return None,
        };
        (&last[..p], member)
    } else if let Some(d) = last.find('.') {
        (&last[..d], Member::Name(&last[d + 1..]))
    } else {
        (last, Member::Whole)
    };
    let mut parts: Vec<&str> = path.split('/').collect();
    parts.push(sid);
    if parts.iter().any(|p| p.is_empty()) {
        return None;
    }
    Some((parts, member))
}

/// The element a sid path names: the first part is an id, each further part the nearest
/// descendant with that sid (breadth first, as COLLADA scopes sids). `budget` is the number of
/// elements the searches of the whole document may still visit; None when it runs out.
fn resolve_path<'a, 'i>(
    ctx: &Ctx<'a, 'i>,
    parts: &[&str],
    budget: &mut usize,
) -> Option<Node<'a, 'i>> {
    let (first, rest) = parts.split_first()?;
    let mut current = *ctx.ids.get(first)?;
    for sid in rest {
        current = find_sid(current, sid, budget)?;
    }
    Some(current)
}

fn find_sid<'a, 'i>(scope: Node<'a, 'i>, sid: &str, budget: &mut usize) -> Option<Node<'a, 'i>> {
    let mut level: Vec<Node> = scope.children().filter(|c| c.is_element()).collect();
    while !level.is_empty() {
        *budget = budget.checked_sub(level.len())?;
        if let Some(found) = level.iter().find(|n| n.attribute("sid") == Some(sid)) {
            return Some(*found);
        }
        level = level
            .iter()
            .flat_map(|n| n.children().filter(|c| c.is_element()))
            .collect();
    }
    None
}

/// The number of values of a transform op.
fn op_len(op: &TransformOp) -> usize {
    match op {
        TransformOp::Translate(_) | TransformOp::Scale(_) => 3,
        TransformOp::Rotate(_) => 4,
        TransformOp::Matrix(_) => 16,
        TransformOp::Lookat(_) => 9,
        TransformOp::Skew(_) => 7,
    }
}

/// The pack elements a member writes, one per output value of a key; `None` for the whole op.
/// `Err(())` when the member does not exist on the op.
fn elements(op: &TransformOp, member: Member) -> Result<Option<Vec<u32>>, ()> {
    let len = op_len(op);
    let matrix = matches!(op, TransformOp::Matrix(_));
    let index = |i: usize| {
        if i < len {
            Ok(Some(vec![i as u32]))
        } else {
            Err(())
        }
    };
    match member {
        Member::Whole => Ok(None),
        Member::Index(i) if matrix => {
            if i < 16 {
                Ok(Some(vec![((i % 4) * 4 + i / 4) as u32]))
            } else {
                Err(())
            }
        }
        Member::Index(i) => index(i),
        Member::Index2(r, c) if matrix && r < 4 && c < 4 => Ok(Some(vec![(c * 4 + r) as u32])),
        Member::Index2(..) => Err(()),
        Member::Name(name) => {
            let xyz = matches!(
                op,
                TransformOp::Translate(_) | TransformOp::Scale(_) | TransformOp::Rotate(_)
            );
            let upper = name.to_ascii_uppercase();
            match upper.as_str() {
                "X" if xyz => index(0),
                "Y" if xyz => index(1),
                "Z" if xyz => index(2),
                "ANGLE" if matches!(op, TransformOp::Rotate(_)) => index(3),
                "AXIS" if matches!(op, TransformOp::Rotate(_)) => Ok(Some(vec![0, 1, 2])),
                _ => Err(()),
            }
        }
    }
}

/// One channel, in three steps: its target ([`channel_target`]), its curve read from the
/// sampler ([`channel_curve`]), and the channels stored for every node the target became
/// ([`store_channels`], within the document's budget). A channel that cannot be lowered is
/// skipped (see the module doc); broken data is an error.
fn lower_channel<'a, 'i>(
    ctx: &Ctx<'a, 'i>,
    scene: &mut Scene,
    targets: &Targets,
    channel: Node<'a, 'i>,
    skipped: &mut Skipped<'a, 'i>,
) -> Result<()> {
    let target = ctx.attr(channel, "target")?;
    let Some(driven) = channel_target(ctx, scene, targets, channel, target, skipped) else {
        return Ok(());
    };
    let Some(curve) = channel_curve(ctx, channel, driven.want, skipped)? else {
        return Ok(());
    };
    store_channels(scene, &driven, curve, channel, target, skipped);
    Ok(())
}

/// What a channel's target drives.
struct Driven<'t> {
    /// The `(node, op)` pairs of every scene node the target node became.
    drives: &'t [(u32, u32)],
    /// The op elements the channel writes; None for the whole op.
    elements: Option<Vec<u32>>,
    /// Values per key the target takes.
    want: usize,
    is_matrix: bool,
}

/// Step 1 of [`lower_channel`]: the channel's target, resolved to the ops it drives; None (skipped)
/// when it is not a node transform of the visual scene or its member does not fit the op.
fn channel_target<'a, 'i, 't>(
    ctx: &Ctx<'a, 'i>,
    scene: &Scene,
    targets: &'t Targets,
    channel: Node<'a, 'i>,
    target: &str,
    skipped: &mut Skipped<'a, 'i>,
) -> Option<Driven<'t>> {
    let Some((parts, member)) = split_target(target) else {
        skipped.add(
            "the target is not a sid address this cooker reads",
            channel,
            target,
        );
        return None;
    };
    let Some(element) = resolve_path(ctx, &parts, &mut skipped.search_budget) else {
        let reason = if skipped.search_budget == 0 {
            "resolving the document's sid paths took too long (a hostile file?)"
        } else {
            "the target names no element"
        };
        skipped.add(reason, channel, target);
        return None;
    };
    let is_transform = matches!(
        tag(&element),
        "translate" | "rotate" | "scale" | "matrix" | "lookat" | "skew"
    );
    if !is_transform || element.parent_element().is_none_or(|p| tag(&p) != "node") {
        skipped.add("the target is not a node transform (material, light, camera or morph parameters are not animated)", channel, target);
        return None;
    }
    let drives = targets.ops_of(element.id());
    let Some(&(first_node, first_op)) = drives.first() else {
        skipped.add(
            "the target node is not part of the visual scene",
            channel,
            target,
        );
        return None;
    };
    let op = scene
        .nodes
        .get(first_node as usize)
        .and_then(|n| n.ops.get(first_op as usize))?;
    let Ok(elements) = elements(op, member) else {
        skipped.add(
            "the target's member does not exist on that transform",
            channel,
            target,
        );
        return None;
    };
    Some(Driven {
        drives,
        want: elements.as_ref().map_or(op_len(op), |e| e.len()),
        elements,
        is_matrix: matches!(op, TransformOp::Matrix(_)),
    })
}

/// Step 2 of [`lower_channel`]: the curve of the channel's `<sampler>`, within what is left of the
/// budget for `want` values per key; None when the sampler gives no curve.
fn channel_curve<'a, 'i>(
    ctx: &Ctx<'a, 'i>,
    channel: Node<'a, 'i>,
    want: usize,
    skipped: &Skipped<'a, 'i>,
) -> Result<Option<Curve>> {
    let source = ctx.attr(channel, "source")?;
    let sampler = ctx.lookup(channel, source)?;
    if tag(&sampler) != "sampler" {
        return Err(ctx.err(
            channel,
            format!(
                "source \"{source}\" names a <{}>, not a <sampler>",
                tag(&sampler)
            ),
        ));
    }
    let room = skipped.values_left / (want + 1);
    read_sampler(ctx, sampler, room.min(MAX_SAMPLES))
}

/// Step 3 of [`lower_channel`]: the channels of every driven node, when the curve fits the target
/// and the document's budget (skipped otherwise).
fn store_channels<'a, 'i>(
    scene: &mut Scene,
    driven: &Driven,
    curve: Curve,
    channel: Node<'a, 'i>,
    target: &str,
    skipped: &mut Skipped<'a, 'i>,
) {
    let Driven {
        drives,
        ref elements,
        want,
        is_matrix,
    } = *driven;
    let keys = curve.times.len();
    let built = keys.saturating_mul(curve.dims + 1);
    if curve.dims != want {
        skipped.values_left = skipped.values_left.saturating_sub(built);
        skipped.add(
            "the output has a different number of values per key than the target",
            channel,
            target,
        );
        return;
    }
    // What the channels of every node the target became will hold.
    let stored = match elements {
        None => drives.len().saturating_mul(built),
        Some(e) => drives
            .len()
            .saturating_mul(e.len())
            .saturating_mul(keys.saturating_mul(2)),
    };
    if stored > skipped.values_left {
        skipped.values_left = skipped.values_left.saturating_sub(built);
        skipped.add(
            "the document's channels would exceed its animation budget (ANIMATION_VALUES_BUDGET \
             numbers, plus one per byte of the file)",
            channel,
            target,
        );
        return;
    }
    skipped.values_left -= stored;
    let mut values = curve.values;
    if is_matrix && elements.is_none() {
        for key in values.chunks_exact_mut(16) {
            let m: [f32; 16] = std::array::from_fn(|i| key[i]);
            key.copy_from_slice(&super::nodes::transpose(&m));
        }
    }
    for &(node, op) in drives {
        match elements {
            None => scene.animations.push(AnimationChannel {
                node,
                op,
                element: NONE,
                times: curve.times.clone(),
                values: values.clone(),
                stride: want as u32,
                step: curve.step,
            }),
            Some(elements) => {
                for (column, &element) in elements.iter().enumerate() {
                    scene.animations.push(AnimationChannel {
                        node,
                        op,
                        element,
                        times: curve.times.clone(),
                        values: values.iter().skip(column).step_by(want).copied().collect(),
                        stride: 1,
                        step: curve.step,
                    });
                }
            }
        }
    }
}

/// A source read through its accessor: `rows` keys of `cols` values each (only the named
/// params), row-major.
struct Table {
    rows: usize,
    cols: usize,
    values: Vec<f32>,
}

/// The values a param of a given type takes in an accessor's stride.
fn param_size(ty: &str) -> usize {
    match ty {
        "float2" | "int2" | "bool2" => 2,
        "float3" | "int3" | "bool3" => 3,
        "float4" | "int4" | "bool4" | "float2x2" => 4,
        "float3x3" => 9,
        "float4x4" => 16,
        _ => 1,
    }
}

/// The accessor of a `<source>`: its array element, offset, count, stride and the positions of
/// the kept values inside a stride.
struct Accessor<'a, 'i> {
    array: Node<'a, 'i>,
    offset: usize,
    count: usize,
    stride: usize,
    keep: Vec<usize>,
}

fn accessor<'a, 'i>(ctx: &Ctx<'a, 'i>, source: Node<'a, 'i>) -> Result<Accessor<'a, 'i>> {
    let acc = ctx
        .req(source, "technique_common")
        .and_then(|t| ctx.req(t, "accessor"))?;
    let number = |name: &str, default: Option<usize>| -> Result<usize> {
        match acc.attribute(name) {
            Some(v) => v
                .trim()
                .parse()
                .map_err(|_| ctx.err(acc, format!("{name} \"{v}\" is not a non-negative integer"))),
            None => default.ok_or_else(|| ctx.err(acc, format!("missing attribute \"{name}\""))),
        }
    };
    let count = number("count", None)?;
    let stride = number("stride", Some(1))?;
    let offset = number("offset", Some(0))?;
    if stride == 0 {
        return Err(ctx.err(acc, "stride 0"));
    }
    let array_url = ctx.attr(acc, "source")?;
    let array = ctx.lookup(acc, array_url)?;
    let mut keep = Vec::new();
    let mut at = 0usize;
    for p in children(acc, "param") {
        let size = param_size(p.attribute("type").unwrap_or("float"));
        if p.attribute("name").is_some() {
            keep.extend(at..at + size);
        }
        at += size;
    }
    if keep.is_empty() || at > stride {
        keep = (0..stride).collect();
    }
    Ok(Accessor {
        array,
        offset,
        count,
        stride,
        keep,
    })
}

impl Accessor<'_, '_> {
    /// Checks that the accessor's reads stay inside an array of `len` values.
    fn check(&self, ctx: &Ctx, len: usize, source: Node) -> Result<()> {
        let end = self
            .count
            .checked_mul(self.stride)
            .and_then(|n| n.checked_add(self.offset))
            .filter(|&end| end <= len);
        if self.count > 0 && end.is_none() {
            return Err(ctx.err(
                source,
                format!(
                    "accessor reads {} × {} values from offset {}, but the array holds {len}",
                    self.count, self.stride, self.offset
                ),
            ));
        }
        Ok(())
    }
}

fn read_floats(ctx: &Ctx, source: Node) -> Result<Table> {
    let acc = accessor(ctx, source)?;
    if tag(&acc.array) != "float_array" {
        return Err(ctx.err(
            source,
            format!("expected a <float_array>, found <{}>", tag(&acc.array)),
        ));
    }
    let text = acc.array.text().unwrap_or("");
    let mut data = Vec::new();
    for token in text.split_ascii_whitespace() {
        match parse_number(token) {
            Some(v) if v.is_finite() => data.push(v),
            Some(v) => return Err(ctx.err(acc.array, format!("{v} in an animation array"))),
            None => return Err(ctx.err(acc.array, format!("\"{token}\" is not a number"))),
        }
    }
    acc.check(ctx, data.len(), source)?;
    let mut values = Vec::with_capacity(acc.count.min(data.len()) * acc.keep.len());
    for row in 0..acc.count {
        let base = acc.offset + row * acc.stride;
        values.extend(acc.keep.iter().map(|&k| data[base + k]));
    }
    Ok(Table {
        rows: acc.count,
        cols: acc.keep.len(),
        values,
    })
}

fn read_names<'a>(ctx: &Ctx<'a, '_>, source: Node<'a, '_>) -> Result<Vec<&'a str>> {
    let acc = accessor(ctx, source)?;
    if !matches!(
        tag(&acc.array),
        "Name_array" | "IDREF_array" | "SIDREF_array" | "token_array"
    ) {
        return Err(ctx.err(
            source,
            format!("expected a <Name_array>, found <{}>", tag(&acc.array)),
        ));
    }
    let data: Vec<&'a str> = acc
        .array
        .text()
        .unwrap_or("")
        .split_ascii_whitespace()
        .collect();
    acc.check(ctx, data.len(), source)?;
    Ok((0..acc.count)
        .map(|row| data[acc.offset + row * acc.stride])
        .collect())
}

/// Interpolation of the segment that starts at a key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    Linear,
    Step,
    Bezier,
    Hermite,
}

/// A sampled curve: `times.len()` keys of `dims` values.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub times: Vec<f32>,
    pub values: Vec<f32>,
    pub dims: usize,
    pub step: bool,
}

/// Tangents of one side (in or out): per key, `dims` values (1D) or `2·dims` (time, value)
/// pairs (2D).
#[derive(Debug, Clone, Copy)]
pub struct Tangents<'t> {
    pub values: &'t [f32],
    pub two_d: bool,
}

/// The sources of a `<sampler>`'s inputs, by semantic.
#[derive(Default)]
struct SamplerInputs<'a, 'i> {
    input: Option<Node<'a, 'i>>,
    output: Option<Node<'a, 'i>>,
    interpolation: Option<Node<'a, 'i>>,
    tangent_in: Option<Node<'a, 'i>>,
    tangent_out: Option<Node<'a, 'i>>,
}

/// Reads a `<sampler>`: its inputs' sources ([`sampler_inputs`]), the keys (INPUT, OUTPUT),
/// the interpolation per key ([`interpolations`]), the tangents of curved segments
/// ([`curve_tangents`]); then builds the curve, curved segments resampled to at most
/// `max_samples` keys. None (with a warning) when it has no keys.
fn read_sampler(ctx: &Ctx, sampler: Node, max_samples: usize) -> Result<Option<Curve>> {
    let inputs = sampler_inputs(ctx, sampler)?;
    let input = inputs
        .input
        .ok_or_else(|| ctx.err(sampler, "sampler without an INPUT"))?;
    let output = inputs
        .output
        .ok_or_else(|| ctx.err(sampler, "sampler without an OUTPUT"))?;
    let times = read_floats(ctx, input)?;
    let values = read_floats(ctx, output)?;
    if times.cols != 1 {
        return Err(ctx.err(
            input,
            format!("INPUT has {} values per key, expected 1 (time)", times.cols),
        ));
    }
    if values.rows != times.rows {
        return Err(ctx.err(
            output,
            format!("OUTPUT has {} keys, INPUT {}", values.rows, times.rows),
        ));
    }
    if times.rows == 0 || values.cols == 0 {
        ctx.warn(sampler, "sampler without keys: channel skipped");
        return Ok(None);
    }
    let (n, dims) = (times.rows, values.cols);
    let mut interps = interpolations(ctx, inputs.interpolation, n)?;
    let tangents = curve_tangents(ctx, sampler, &inputs, &mut interps, n, dims)?;
    let [tin, tout] = tangents.map(|t| t.map(|t| (t.cols == 2 * dims, t.values)));
    let tin = tin.as_ref().map(|(two_d, v)| Tangents {
        values: v,
        two_d: *two_d,
    });
    let tout = tout.as_ref().map(|(two_d, v)| Tangents {
        values: v,
        two_d: *two_d,
    });
    let (curve, dropped) = build_curve_within(
        &times.values,
        &values.values,
        dims,
        &interps,
        (tin, tout),
        max_samples,
    );
    if dropped > 0 {
        ctx.warn(
            input,
            format!("{dropped} keys whose time does not increase: dropped"),
        );
    }
    Ok(Some(curve))
}

/// The `<source>` each `<input>` of a sampler names, by semantic (others are ignored).
fn sampler_inputs<'a, 'i>(
    ctx: &Ctx<'a, 'i>,
    sampler: Node<'a, 'i>,
) -> Result<SamplerInputs<'a, 'i>> {
    let mut out = SamplerInputs::default();
    for i in children(sampler, "input") {
        let semantic = ctx.attr(i, "semantic")?;
        let slot = match semantic {
            "INPUT" => &mut out.input,
            "OUTPUT" => &mut out.output,
            "INTERPOLATION" => &mut out.interpolation,
            "IN_TANGENT" => &mut out.tangent_in,
            "OUT_TANGENT" => &mut out.tangent_out,
            _ => continue,
        };
        let url = ctx.attr(i, "source")?;
        let source = ctx.lookup(i, url)?;
        if tag(&source) != "source" {
            return Err(ctx.err(
                i,
                format!(
                    "source \"{url}\" names a <{}>, not a <source>",
                    tag(&source)
                ),
            ));
        }
        *slot = Some(source);
    }
    Ok(out)
}

/// The interpolation of each of the `n` keys: from the INTERPOLATION source, LINEAR where
/// there is none or the name is unknown (with a warning).
fn interpolations(ctx: &Ctx, source: Option<Node>, n: usize) -> Result<Vec<Interpolation>> {
    let mut interps = vec![Interpolation::Linear; n];
    let Some(source) = source else {
        return Ok(interps);
    };
    let names = read_names(ctx, source)?;
    if names.len() != n {
        return Err(ctx.err(
            source,
            format!("INTERPOLATION has {} keys, INPUT {n}", names.len()),
        ));
    }
    let mut unknown = None;
    for (slot, name) in interps.iter_mut().zip(&names) {
        *slot = match *name {
            "LINEAR" => Interpolation::Linear,
            "STEP" => Interpolation::Step,
            "BEZIER" => Interpolation::Bezier,
            "HERMITE" => Interpolation::Hermite,
            other => {
                unknown.get_or_insert(other);
                Interpolation::Linear
            }
        };
    }
    if let Some(name) = unknown {
        ctx.warn(
            source,
            format!("{name} interpolation is not supported: read as LINEAR"),
        );
    }
    Ok(interps)
}

/// The IN and OUT tangents, read only when a segment is curved; without both, curved segments
/// are read as LINEAR (a warning), which `interps` is changed to.
fn curve_tangents(
    ctx: &Ctx,
    sampler: Node,
    inputs: &SamplerInputs,
    interps: &mut [Interpolation],
    n: usize,
    dims: usize,
) -> Result<[Option<Table>; 2]> {
    let mut tangents = [None, None];
    let curved = interps[..n - 1]
        .iter()
        .any(|i| matches!(i, Interpolation::Bezier | Interpolation::Hermite));
    if !curved {
        return Ok(tangents);
    }
    for (slot, source) in tangents
        .iter_mut()
        .zip([inputs.tangent_in, inputs.tangent_out])
    {
        let Some(source) = source else { continue };
        let t = read_floats(ctx, source)?;
        if t.rows != n || (t.cols != dims && t.cols != 2 * dims) {
            return Err(ctx.err(
                source,
                format!(
                    "tangents have {} keys of {} values; expected {n} keys of {dims} or {}",
                    t.rows,
                    t.cols,
                    2 * dims
                ),
            ));
        }
        *slot = Some(t);
    }
    if tangents.iter().any(Option::is_none) {
        ctx.warn(
            sampler,
            "curve segments without IN_TANGENT and OUT_TANGENT: read as LINEAR",
        );
        for i in interps.iter_mut() {
            if matches!(i, Interpolation::Bezier | Interpolation::Hermite) {
                *i = Interpolation::Linear;
            }
        }
    }
    Ok(tangents)
}

/// Builds the sampled curve of keys `times` (seconds) with `dims` values each, per-key
/// interpolations and optional tangents (see the module doc). Returns the curve and the number
/// of keys dropped because their time did not increase.
pub fn build_curve(
    times: &[f32],
    values: &[f32],
    dims: usize,
    interps: &[Interpolation],
    tin: Option<Tangents>,
    tout: Option<Tangents>,
) -> (Curve, usize) {
    build_curve_within(times, values, dims, interps, (tin, tout), MAX_SAMPLES)
}

/// As [`build_curve`], resampling curved segments to at most `max_samples` keys in all (the
/// keys themselves are always kept).
pub fn build_curve_within(
    times: &[f32],
    values: &[f32],
    dims: usize,
    interps: &[Interpolation],
    (tin, tout): (Option<Tangents>, Option<Tangents>),
    max_samples: usize,
) -> (Curve, usize) {
    // Inconsistent lengths (not from `read_sampler`, which checks them) keep what fits.
    let dims = dims.max(1);
    let n = times.len().min(values.len() / dims);
    let fits = |t: &Tangents| t.values.len() >= n * dims * if t.two_d { 2 } else { 1 };
    let (tin, tout) = (tin.filter(fits), tout.filter(fits));
    // Keys with increasing times.
    let mut keys: Vec<usize> = Vec::with_capacity(n);
    for (i, &t) in times[..n].iter().enumerate() {
        if keys.last().is_none_or(|&last| t > times[last]) {
            keys.push(i);
        }
    }
    let dropped = n - keys.len();
    let key_values = |k: usize| &values[k * dims..(k + 1) * dims];
    let segments: Vec<(usize, usize)> = keys.windows(2).map(|w| (w[0], w[1])).collect();
    let interp = |k: usize| interps.get(k).copied().unwrap_or(Interpolation::Linear);
    let mut out = Curve {
        times: Vec::new(),
        values: Vec::new(),
        dims,
        step: false,
    };
    if !segments.is_empty()
        && segments
            .iter()
            .all(|&(a, _)| interp(a) == Interpolation::Step)
    {
        out.step = true;
    }
    if out.step
        || segments
            .iter()
            .all(|&(a, _)| interp(a) == Interpolation::Linear)
    {
        for &k in &keys {
            out.times.push(times[k]);
            out.values.extend_from_slice(key_values(k));
        }
        return (out, dropped);
    }
    // Samples per curved segment: RESAMPLE_HZ, scaled down if the channel would grow too long.
    let wanted: Vec<usize> = segments
        .iter()
        .map(|&(a, b)| match interp(a) {
            Interpolation::Bezier | Interpolation::Hermite => {
                let dt = (times[b] - times[a]) as f64;
                ((dt * RESAMPLE_HZ - 1e-3).ceil().min(max_samples as f64) as usize).max(1)
            }
            Interpolation::Step => 2,
            Interpolation::Linear => 1,
        })
        .collect();
    let total: usize = wanted.iter().sum::<usize>() + 1;
    let scale = if total > max_samples {
        max_samples as f64 / total as f64
    } else {
        1.0
    };
    for (&(a, b), &n) in segments.iter().zip(&wanted) {
        let (t0, t1) = (times[a] as f64, times[b] as f64);
        let (v0, v1) = (key_values(a), key_values(b));
        out.times.push(t0 as f32);
        out.values.extend_from_slice(v0);
        match interp(a) {
            Interpolation::Linear => {}
            Interpolation::Step => {
                let t = t1 - HOLD_EPSILON.min((t1 - t0) / 4.0);
                if (t as f32) > t0 as f32 && (t as f32) < t1 as f32 {
                    out.times.push(t as f32);
                    out.values.extend_from_slice(v0);
                }
            }
            kind @ (Interpolation::Bezier | Interpolation::Hermite) => {
                let n = ((n as f64 * scale) as usize).max(1);
                let (Some(tin), Some(tout)) = (tin, tout) else {
                    continue;
                };
                let controls: Vec<[f64; 4]> = (0..dims)
                    .map(|d| {
                        let (p0, p1) = ((t0, v0[d] as f64), (t1, v1[d] as f64));
                        bezier_controls(kind, p0, p1, d, dims, (a, b), tin, tout)
                    })
                    .collect();
                for s in 1..n {
                    let t = t0 + (t1 - t0) * s as f64 / n as f64;
                    if (t as f32) <= t0 as f32 || (t as f32) >= t1 as f32 {
                        continue;
                    }
                    out.times.push(t as f32);
                    for (d, c) in controls.iter().enumerate() {
                        out.values
                            .push(eval_bezier(t, t0, t1, v0[d] as f64, v1[d] as f64, c) as f32);
                    }
                }
            }
        }
    }
    if let Some(&last) = keys.last() {
        out.times.push(times[last]);
        out.values.extend_from_slice(key_values(last));
    }
    (out, dropped)
}

/// The Bézier control points (c0 time, c0 value, c1 time, c1 value) of dimension `d` of the
/// segment from key `a` (time t0, value v0) to key `b` (t1, v1).
#[allow(
    clippy::too_many_arguments,
    reason = "a segment's two keys, their tangents and the curve kind are the inputs of the formula"
)]
fn bezier_controls(
    kind: Interpolation,
    (t0, v0): (f64, f64),
    (t1, v1): (f64, f64),
    d: usize,
    dims: usize,
    (a, b): (usize, usize),
    tin: Tangents,
    tout: Tangents,
) -> [f64; 4] {
    // The tangent of key `k` as written: a (time, value) pair, or a value alone.
    let pair = |t: Tangents, k: usize| {
        let i = (k * dims + d) * 2;
        (t.values[i] as f64, t.values[i + 1] as f64)
    };
    let value = |t: Tangents, k: usize| t.values[k * dims + d] as f64;
    let (c0, c1) = match kind {
        Interpolation::Hermite => {
            // Derivatives over the segment's parameter, (dt, dv) or dv with dt = t1 − t0:
            // the Bézier control points are p ± T/3.
            let (odt, odv) = if tout.two_d {
                pair(tout, a)
            } else {
                (t1 - t0, value(tout, a))
            };
            let (idt, idv) = if tin.two_d {
                pair(tin, b)
            } else {
                (t1 - t0, value(tin, b))
            };
            (
                (t0 + odt / 3.0, v0 + odv / 3.0),
                (t1 - idt / 3.0, v1 - idv / 3.0),
            )
        }
        _ => {
            // Control points, (time, value) or a value at a third of the segment.
            let third = (t1 - t0) / 3.0;
            let c0 = if tout.two_d {
                pair(tout, a)
            } else {
                (t0 + third, value(tout, a))
            };
            let c1 = if tin.two_d {
                pair(tin, b)
            } else {
                (t1 - third, value(tin, b))
            };
            (c0, c1)
        }
    };
    [c0.0.clamp(t0, t1), c0.1, c1.0.clamp(t0, t1), c1.1]
}

/// The value at time `t` of the cubic Bézier (t0, v0), c0, c1, (t1, v1): the parameter is
/// found by bisection on the time polynomial (which starts at t0 and ends at t1, so a root
/// exists).
fn eval_bezier(t: f64, t0: f64, t1: f64, v0: f64, v1: f64, c: &[f64; 4]) -> f64 {
    let cubic = |p0: f64, p1: f64, p2: f64, p3: f64, s: f64| {
        let u = 1.0 - s;
        u * u * u * p0 + 3.0 * u * u * s * p1 + 3.0 * u * s * s * p2 + s * s * s * p3
    };
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if cubic(t0, c[0], c[2], t1, mid) < t {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let v = cubic(v0, c[1], c[3], v1, 0.5 * (lo + hi));
    if v.is_finite() {
        v
    } else {
        v0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// A `<source>` of floats with the given params (name, type) per key.
    fn source(id: &str, values: &[f32], params: &[(&str, &str)]) -> String {
        let stride: usize = params.iter().map(|(_, t)| param_size(t)).sum();
        let text: Vec<String> = values.iter().map(|v| v.to_string()).collect();
        let params: String = params
            .iter()
            .map(|(n, t)| format!(r#"<param name="{n}" type="{t}"/>"#))
            .collect();
        format!(
            r##"<source id="{id}"><float_array id="{id}-a" count="{}">{}</float_array><technique_common>
            <accessor source="#{id}-a" count="{}" stride="{stride}">{params}</accessor></technique_common></source>"##,
            values.len(),
            text.join(" "),
            values.len() / stride.max(1)
        )
    }

    fn names(id: &str, names: &[&str]) -> String {
        format!(
            r##"<source id="{id}"><Name_array id="{id}-a" count="{n}">{}</Name_array><technique_common>
            <accessor source="#{id}-a" count="{n}"><param name="INTERPOLATION" type="Name"/></accessor></technique_common></source>"##,
            names.join(" "),
            n = names.len()
        )
    }

    /// A linear animation `id` of `target` with keys at `times` and `values`.
    fn linear(
        id: &str,
        target: &str,
        times: &[f32],
        values: &[f32],
        params: &[(&str, &str)],
    ) -> String {
        format!(
            r##"<animation id="{id}">{}{}<sampler id="{id}-s"><input semantic="INPUT" source="#{id}-in"/>
            <input semantic="OUTPUT" source="#{id}-out"/></sampler><channel source="#{id}-s" target="{target}"/></animation>"##,
            source(&format!("{id}-in"), times, &[("TIME", "float")]),
            source(&format!("{id}-out"), values, params)
        )
    }

    const NODES: &str = r##"<library_nodes><node id="lib"><rotate sid="spin">0 1 0 0</rotate></node></library_nodes>
        <library_visual_scenes><visual_scene id="vs">
        <node id="box"><translate sid="location">0 0 0</translate><rotate sid="rotateZ">0 0 1 0</rotate>
          <scale sid="scale">1 1 1</scale><matrix sid="transform">1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1</matrix>
          <node id="arm" sid="arm"><translate sid="t">0 0 0</translate></node>
          <instance_node url="#lib"/><instance_node url="#lib"/>
        </node></visual_scene></library_visual_scenes>
        <scene><instance_visual_scene url="#vs"/></scene>"##;

    fn lower_doc(animations: &str) -> Result<(Scene, Vec<String>)> {
        let xml = format!(
            r##"<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1"><asset/>
            {NODES}<library_animations>{animations}</library_animations></COLLADA>"##
        );
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let ctx = Ctx::new(Path::new("t.dae"), &doc)?;
        let mut scene = Scene::default();
        let targets = super::super::nodes::lower(&ctx, &mut scene)?;
        lower(&ctx, &mut scene, &targets)?;
        Ok((scene, ctx.warnings.into_inner().unwrap()))
    }

    fn channel(c: &AnimationChannel) -> (u32, u32, u32, u32, bool) {
        (c.node, c.op, c.element, c.stride, c.step)
    }

    #[test]
    fn targets_of_each_form() {
        let x = [("X", "float")];
        let xyz = [("X", "float"), ("Y", "float"), ("Z", "float")];
        let identity_plus = |tx: f32| {
            [
                1.0, 0.0, 0.0, tx, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0, 1.0, 3.0, 0.0, 0.0, 0.0, 1.0,
            ]
        };
        let mut matrix_values = identity_plus(1.0).to_vec();
        matrix_values.extend(identity_plus(5.0));
        let animations = [
            linear(
                "a",
                "box/location",
                &[0.0, 1.0],
                &[0.0, 0.0, 0.0, 1.0, 2.0, 3.0],
                &xyz,
            ),
            linear("b", "box/location.Y", &[0.0, 1.0], &[0.0, 4.0], &x),
            linear(
                "c",
                "box/rotateZ.ANGLE",
                &[0.0, 2.0],
                &[0.0, 90.0],
                &[("ANGLE", "float")],
            ),
            linear(
                "d",
                "box/rotateZ(3)",
                &[0.0, 2.0],
                &[0.0, 45.0],
                &[("ANGLE", "float")],
            ),
            linear("e", "box/scale.Z", &[0.0, 1.0], &[1.0, 2.0], &x),
            linear(
                "f",
                "box/transform",
                &[0.0, 1.0],
                &matrix_values,
                &[("TRANSFORM", "float4x4")],
            ),
            linear("g", "box/transform(0)(3)", &[0.0, 1.0], &[1.0, 5.0], &x),
            linear("h", "box/transform(7)", &[0.0, 1.0], &[2.0, 6.0], &x),
            linear(
                "i",
                "box/rotateZ.AXIS",
                &[0.0, 1.0],
                &[0.0, 0.0, 1.0, 0.0, 1.0, 0.0],
                &xyz,
            ),
            linear("j", "box/arm/t.X", &[0.0, 1.0], &[0.0, 1.0], &x),
            linear("k", "lib/spin.ANGLE", &[0.0, 1.0], &[0.0, 360.0], &x),
        ]
        .concat();
        let (scene, warnings) = lower_doc(&animations).unwrap();
        assert!(warnings.is_empty(), "{warnings:?}");
        let got: Vec<_> = scene.animations.iter().map(channel).collect();
        assert_eq!(
            got,
            [
                (0, 0, NONE, 3, false),
                (0, 0, 1, 1, false),
                (0, 1, 3, 1, false),
                (0, 1, 3, 1, false),
                (0, 2, 2, 1, false),
                (0, 3, NONE, 16, false),
                // Row 0, column 3 of the file's matrix: column-major element 12.
                (0, 3, 12, 1, false),
                // Row-major element 7 = row 1, column 3: column-major element 13.
                (0, 3, 13, 1, false),
                (0, 1, 0, 1, false),
                (0, 1, 1, 1, false),
                (0, 1, 2, 1, false),
                (1, 0, 0, 1, false),
                // The library node instantiated twice: two channels.
                (2, 0, 3, 1, false),
                (3, 0, 3, 1, false),
            ]
        );
        let a = &scene.animations;
        assert_eq!(
            (a[0].times.as_slice(), a[0].values.as_slice()),
            ([0.0, 1.0].as_slice(), [0., 0., 0., 1., 2., 3.].as_slice())
        );
        assert_eq!(a[1].values, [0.0, 4.0]);
        // Whole matrices are transposed to column-major: the translation is elements 12–14.
        assert_eq!(&a[5].values[12..16], &[1.0, 2.0, 3.0, 1.0]);
        assert_eq!(&a[5].values[16 + 12..32], &[5.0, 2.0, 3.0, 1.0]);
        assert_eq!(a[5].values[3], 0.0);
        // AXIS splits into its three columns.
        assert_eq!(
            (
                a[8].values.as_slice(),
                a[9].values.as_slice(),
                a[10].values.as_slice()
            ),
            (
                [0.0, 0.0].as_slice(),
                [0.0, 1.0].as_slice(),
                [1.0, 0.0].as_slice()
            )
        );
        assert_eq!(a[12].values, [0.0, 360.0]);
    }

    #[test]
    fn nested_animations_and_skipped_targets() {
        let x = [("X", "float")];
        let animations = format!(
            r##"<animation id="outer"><animation id="inner">{}</animation>{}</animation>{}{}{}"##,
            linear("a", "box/location.X", &[0.0, 1.0], &[0.0, 1.0], &x),
            linear("b", "box/scale.Y", &[0.0, 1.0], &[1.0, 3.0], &x),
            linear("c", "box/nothing.X", &[0.0, 1.0], &[0.0, 1.0], &x),
            linear("d", "box/location.W", &[0.0, 1.0], &[0.0, 1.0], &x),
            linear("e", "box/location", &[0.0, 1.0], &[0.0, 1.0], &x),
        );
        let (scene, warnings) = lower_doc(&animations).unwrap();
        let got: Vec<_> = scene.animations.iter().map(channel).collect();
        assert_eq!(got, [(0, 0, 0, 1, false), (0, 2, 1, 1, false)]);
        assert_eq!(warnings.len(), 3, "{warnings:?}");
        assert!(
            warnings[0].contains("1 animation channel skipped: the target names no element"),
            "{}",
            warnings[0]
        );
        assert!(
            warnings[1].contains("member does not exist"),
            "{}",
            warnings[1]
        );
        assert!(
            warnings[2].contains("different number of values"),
            "{}",
            warnings[2]
        );
    }

    #[test]
    fn bezier_curve_resampled_at_30_hz() {
        // One Bézier segment over 1 s whose control times are at thirds: time is linear in the
        // parameter and the value is 3s² − 2s³ (smoothstep).
        let animation = format!(
            r##"<animation id="z">{}{}{}{}{}<sampler id="z-s"><input semantic="INPUT" source="#z-in"/>
            <input semantic="OUTPUT" source="#z-out"/><input semantic="INTERPOLATION" source="#z-int"/>
            <input semantic="IN_TANGENT" source="#z-ti"/><input semantic="OUT_TANGENT" source="#z-to"/></sampler>
            <channel source="#z-s" target="box/location.Z"/></animation>"##,
            source("z-in", &[0.0, 1.0], &[("TIME", "float")]),
            source("z-out", &[0.0, 1.0], &[("Z", "float")]),
            names("z-int", &["BEZIER", "BEZIER"]),
            source(
                "z-ti",
                &[-1.0 / 3.0, 0.0, 2.0 / 3.0, 1.0],
                &[("X", "float"), ("Y", "float")]
            ),
            source(
                "z-to",
                &[1.0 / 3.0, 0.0, 4.0 / 3.0, 1.0],
                &[("X", "float"), ("Y", "float")]
            ),
        );
        let (scene, warnings) = lower_doc(&animation).unwrap();
        assert!(warnings.is_empty(), "{warnings:?}");
        let c = &scene.animations[0];
        assert_eq!(channel(c), (0, 0, 2, 1, false));
        assert_eq!(c.times.len(), 31);
        assert_eq!(c.values.len(), 31);
        for (i, (&t, &v)) in c.times.iter().zip(&c.values).enumerate() {
            let expected_t = i as f32 / 30.0;
            assert!((t - expected_t).abs() < 1e-6, "{t} vs {expected_t}");
            let s = t as f64;
            let expected = 3.0 * s * s - 2.0 * s * s * s;
            assert!(
                (v as f64 - expected).abs() < 1e-5,
                "at {t}: {v} vs {expected}"
            );
        }
    }

    #[test]
    fn step_hermite_and_mixed_curves() {
        let linear_tangents = None;
        // All STEP: kept as keys, step = true.
        let (c, dropped) = build_curve(
            &[0.0, 1.0, 2.0],
            &[1.0, 2.0, 3.0],
            1,
            &[Interpolation::Step; 3],
            linear_tangents,
            None,
        );
        assert_eq!(
            (c.times.as_slice(), c.values.as_slice(), c.step, dropped),
            (
                [0.0, 1.0, 2.0].as_slice(),
                [1.0, 2.0, 3.0].as_slice(),
                true,
                0
            )
        );
        // STEP then LINEAR: a hold key just before the second key.
        let (c, _) = build_curve(
            &[0.0, 1.0, 2.0],
            &[1.0, 2.0, 3.0],
            1,
            &[
                Interpolation::Step,
                Interpolation::Linear,
                Interpolation::Linear,
            ],
            None,
            None,
        );
        assert!(!c.step);
        assert_eq!(c.times, [0.0, 1.0 - HOLD_EPSILON as f32, 1.0, 2.0]);
        assert_eq!(c.values, [1.0, 1.0, 2.0, 3.0]);
        // Keys whose time does not increase are dropped.
        let (c, dropped) = build_curve(
            &[0.0, 1.0, 1.0, 0.5, 2.0],
            &[0.0, 1.0, 9.0, 9.0, 2.0],
            1,
            &[Interpolation::Linear; 5],
            None,
            None,
        );
        assert_eq!(
            (c.times.as_slice(), c.values.as_slice(), dropped),
            ([0.0, 1.0, 2.0].as_slice(), [0.0, 1.0, 2.0].as_slice(), 2)
        );
        // Hermite with 1D tangents (slopes over the segment): v(s) = h00·0 + h10·T0 + h01·1 + h11·T1
        // with T0 = T1 = 0 is smoothstep again, over a 2 s segment sampled at 30 Hz.
        let zero = [0.0, 0.0];
        let t = Tangents {
            values: &zero,
            two_d: false,
        };
        let (c, _) = build_curve(
            &[0.0, 2.0],
            &[0.0, 1.0],
            1,
            &[Interpolation::Hermite; 2],
            Some(t),
            Some(t),
        );
        assert_eq!(c.times.len(), 61);
        let mid = c
            .times
            .iter()
            .position(|&t| (t - 1.0).abs() < 1e-6)
            .unwrap();
        assert!((c.values[mid] - 0.5).abs() < 1e-6, "{}", c.values[mid]);
        let quarter = c
            .times
            .iter()
            .position(|&t| (t - 0.5).abs() < 1e-6)
            .unwrap();
        assert!(
            (c.values[quarter] - 0.15625).abs() < 1e-5,
            "{}",
            c.values[quarter]
        );
        // Inconsistent input never panics.
        let (c, _) = build_curve(&[0.0, 1.0, 2.0], &[1.0], 2, &[], Some(t), None);
        assert!(c.times.is_empty());
    }

    #[test]
    fn resampling_is_bounded() {
        // A one-key-per-year Bézier segment would be 10⁹ samples at 30 Hz.
        let tangents = [0.0, 0.0, 1.0, 1.0];
        let t = Tangents {
            values: &tangents,
            two_d: true,
        };
        let (c, _) = build_curve(
            &[0.0, 3.0e7],
            &[0.0, 1.0],
            1,
            &[Interpolation::Bezier; 2],
            Some(t),
            Some(t),
        );
        assert!(c.times.len() <= MAX_SAMPLES + 1, "{}", c.times.len());
        assert!(c.times.windows(2).all(|w| w[0] < w[1]));
        assert!(c.values.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn broken_samplers_are_errors() {
        // OUTPUT with fewer keys than INPUT.
        let bad = linear(
            "a",
            "box/location.X",
            &[0.0, 1.0, 2.0],
            &[0.0, 1.0],
            &[("X", "float")],
        );
        let err = lower_doc(&bad).unwrap_err().to_string();
        assert!(err.contains("OUTPUT has 2 keys, INPUT 3"), "{err}");
        // An accessor count larger than its array.
        let bad = linear(
            "a",
            "box/location.X",
            &[0.0, 1.0],
            &[0.0, 1.0],
            &[("X", "float")],
        )
        .replacen("count=\"2\" stride", "count=\"2000000000\" stride", 1);
        let err = lower_doc(&bad).unwrap_err().to_string();
        assert!(
            err.contains(
                "accessor reads 2000000000 × 1 values from offset 0, but the array holds 2"
            ),
            "{err}"
        );
        // NaN in an array.
        let bad = linear(
            "a",
            "box/location.X",
            &[0.0, 1.0],
            &[0.0, f32::NAN],
            &[("X", "float")],
        );
        let err = lower_doc(&bad).unwrap_err().to_string();
        assert!(err.contains("NaN in an animation array"), "{err}");
        // A dangling sampler.
        let bad = r##"<animation><channel source="#none" target="box/location.X"/></animation>"##;
        let err = lower_doc(bad).unwrap_err().to_string();
        assert!(err.contains("dangling url \"#none\""), "{err}");
    }

    #[test]
    fn target_syntax() {
        assert_eq!(split_target("n/s"), Some((vec!["n", "s"], Member::Whole)));
        assert_eq!(
            split_target("n/a/s.ANGLE"),
            Some((vec!["n", "a", "s"], Member::Name("ANGLE")))
        );
        assert_eq!(
            split_target("n/s(3)"),
            Some((vec!["n", "s"], Member::Index(3)))
        );
        assert_eq!(
            split_target("n/s(0)(3)"),
            Some((vec!["n", "s"], Member::Index2(0, 3)))
        );
        for bad in [
            "n",
            "/s",
            "n/",
            "n/s(",
            "n/s(x)",
            "n/s(1)(2)(3)",
            "n/s(1)x",
            "n//s",
        ] {
            assert_eq!(split_target(bad), None, "{bad}");
        }
    }
}
