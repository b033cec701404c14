//! Warnings summarised by kind, for the log's scene lines, the build's summary and
//! `cooker inspect`: `"3 warnings: 2 skipped <lines>, 1 invalid attenuation"` rather than a bare
//! count.
//!
//! A warning is a line of text (`file:line: element-path: message`, as the pack stores it);
//! its kind is read from the message by one table, [`KINDS`], in this module: the first row
//! whose needle the warning contains names it. The `<TAG> skipped` and `<TAG> is not
//! supported` messages name their element (`skipped <lines>`, `skipped <brep>`). A line that
//! says how many more warnings were left out (`N more … warnings not shown`) counts as N
//! warnings of the kind `not listed`. Anything else is `other`.

use std::collections::BTreeMap;

/// (needle, kind in the singular, in the plural), first match wins: more specific needles
/// before more general ones.
pub const KINDS: &[(&str, &str, &str)] = &[
    (
        "degenerate triangle",
        "geometry with degenerate triangles",
        "geometries with degenerate triangles",
    ),
    (
        "zero-length or non-finite normal",
        "geometry with repaired normals",
        "geometries with repaired normals",
    ),
    (
        "tangent frame",
        "geometry with degenerate tangent frames",
        "geometries with degenerate tangent frames",
    ),
    ("nothing to draw", SKIPPED_INSTANCE.0, SKIPPED_INSTANCE.1),
    (
        "no visual scene",
        "document without a visual scene",
        "documents without a visual scene",
    ),
    (
        "visual scene",
        "visual scene choice",
        "visual scene choices",
    ),
    (
        "fully transparent",
        "material cooked opaque",
        "materials cooked opaque",
    ),
    ("ear-clipped", "fanned polygons", "fanned polygons"),
    (
        "holes could not be bridged",
        "dropped polygon holes",
        "dropped polygon holes",
    ),
    ("no triangles left", SKIPPED_INSTANCE.0, SKIPPED_INSTANCE.1),
    ("no <mesh>", "empty geometry", "empty geometries"),
    ("attenuation", "invalid attenuation", "invalid attenuations"),
    ("falloff_", "invalid spot cone", "invalid spot cones"),
    ("light without", "incomplete light", "incomplete lights"),
    ("light has no", "incomplete light", "incomplete lights"),
    ("camera", "incomplete camera", "incomplete cameras"),
    ("znear", "incomplete camera", "incomplete cameras"),
    ("zfar", "incomplete camera", "incomplete cameras"),
    (
        "another document",
        "external reference",
        "external references",
    ),
    ("NaN or infinite", "non-finite value", "non-finite values"),
    ("clamped to", "clamped value", "clamped values"),
    ("decimal comma", "decimal comma", "decimal commas"),
    (
        "placeholder stands in",
        "missing texture",
        "missing textures",
    ),
    ("texture", "unusable texture", "unusable textures"),
    (
        "bind_vertex_input",
        "texture coordinate binding",
        "texture coordinate bindings",
    ),
    (
        "default material",
        "unsupported material",
        "unsupported materials",
    ),
    (
        "symbol",
        "unbound material symbol",
        "unbound material symbols",
    ),
    (
        "instance_material",
        "unbound material symbol",
        "unbound material symbols",
    ),
    (
        "animation channel",
        "skipped animation channel",
        "skipped animation channels",
    ),
    (
        "interpolation",
        "unsupported interpolation",
        "unsupported interpolations",
    ),
    ("keys", "bad animation keys", "bad animation keys"),
    (
        "controller",
        "unsupported controller",
        "unsupported controllers",
    ),
    ("duplicate ids", "duplicate ids", "duplicate ids"),
    ("up_axis", "asset setting", "asset settings"),
    ("unit meter", "asset setting", "asset settings"),
    ("a cycle", "instance cycle", "instance cycles"),
    ("count=", "wrong count", "wrong counts"),
    ("<vcount>", "wrong count", "wrong counts"),
    (
        "does not exist",
        "dangling reference",
        "dangling references",
    ),
    (
        "before its parent",
        "dangling reference",
        "dangling references",
    ),
    ("cache manifest", "cache manifest", "cache manifest"),
];

/// The kind of the instances skipped because their geometry has nothing to draw: a consequence
/// of the geometry's own warnings, which [`nothing_to_draw`] lists instead.
const SKIPPED_INSTANCE: (&str, &str) = ("skipped instance", "skipped instances");

/// Warnings of no kind in [`KINDS`].
const OTHER: (&str, &str) = ("other", "other");

/// Warnings a `N more … not shown` line stands for.
const NOT_LISTED: (&str, &str) = ("not listed", "not listed");

/// The kind of one warning (see the module doc), singular and plural.
pub fn kind(warning: &str) -> (String, String) {
    // "<lines> skipped: …", "<brep> is not supported (only <mesh> is)…": the element.
    for marker in ["> skipped", "> is not supported"] {
        if let Some(end) = warning.find(marker) {
            if let Some(start) = warning[..end].rfind('<') {
                let tag = &warning[start + 1..end];
                if !tag.is_empty() && !tag.contains(char::is_whitespace) {
                    let k = format!("skipped <{tag}>");
                    return (k.clone(), k);
                }
            }
        }
    }
    let (one, many) = KINDS
        .iter()
        .find(|(needle, _, _)| warning.contains(needle))
        .map_or(OTHER, |&(_, one, many)| (one, many));
    (one.to_string(), many.to_string())
}

/// How many warnings a `N more … warnings not shown` line stands for (None for other lines).
fn hidden(warning: &str) -> Option<u64> {
    let rest = warning.strip_suffix("warnings not shown")?;
    let message = rest.rsplit(": ").next().unwrap_or(rest);
    message.split_whitespace().next()?.parse().ok()
}

/// Warnings counted by kind.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Tally {
    /// Kind (singular, plural) → count.
    pub kinds: BTreeMap<(String, String), u64>,
}

impl Tally {
    /// Counts `warnings` by [`kind`].
    pub fn of<'a>(warnings: impl IntoIterator<Item = &'a str>) -> Tally {
        let mut t = Tally::default();
        t.add(warnings);
        t
    }

    /// Adds `warnings` to the counts.
    pub fn add<'a>(&mut self, warnings: impl IntoIterator<Item = &'a str>) {
        for w in warnings {
            let (kind, n) = match hidden(w) {
                Some(n) => ((NOT_LISTED.0.into(), NOT_LISTED.1.into()), n),
                None => (kind(w), 1),
            };
            *self.kinds.entry(kind).or_default() += n;
        }
    }

    /// All warnings counted.
    pub fn total(&self) -> u64 {
        self.kinds.values().sum()
    }

    /// `"2 skipped <lines>, 1 invalid attenuation"`: most frequent first, then by name; empty
    /// when there are none.
    pub fn by_kind(&self) -> String {
        let mut kinds: Vec<(&(String, String), &u64)> = self.kinds.iter().collect();
        kinds.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
        kinds
            .iter()
            .map(|((one, many), &n)| shadelab_format::count(n, one, many))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Kind (plural) → count, for JSON.
    pub fn to_json(&self) -> serde_json::Value {
        self.kinds
            .iter()
            .map(|((_, many), &n)| (many.clone(), serde_json::Value::from(n)))
            .collect::<serde_json::Map<_, _>>()
            .into()
    }

    /// `"3 warnings: 2 skipped <lines>, 1 invalid attenuation"`, "1 warning: …", or "no warnings".
    pub fn summary(&self) -> String {
        match self.total() {
            0 => "no warnings".into(),
            n => format!(
                "{}: {}",
                shadelab_format::count(n, "warning", "warnings"),
                self.by_kind()
            ),
        }
    }
}

/// What a pack with no mesh instance says: `"nothing to draw: 1 skipped <lines>, 1 skipped
/// <brep>"`, the kinds of its warnings, or `"nothing to draw: no geometry is instantiated"`
/// when it has none.
/// The skipped instances, a consequence of the other warnings, are left out of the list when
/// there are others.
pub fn nothing_to_draw(tally: &Tally) -> String {
    let mut causes = tally.clone();
    let skipped = (
        SKIPPED_INSTANCE.0.to_string(),
        SKIPPED_INSTANCE.1.to_string(),
    );
    if causes.kinds.len() > 1 {
        causes.kinds.remove(&skipped);
    }
    if causes.total() == 0 {
        "nothing to draw: no geometry is instantiated".into()
    } else {
        format!("nothing to draw: {}", causes.by_kind())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_name_the_element_or_the_problem() {
        let w = [
            "a.dae:12: library_geometries/geometry[@id=g]/mesh/lines: <lines> skipped: lines are not cooked",
            "a.dae:14: library_geometries/geometry[@id=g]/mesh/linestrips: <linestrips> skipped: lines are not cooked",
            "a.dae:20: library_geometries/geometry[@id=h]/brep: <brep> is not supported (only <mesh> is); the geometry is left empty",
            "a.dae:30: library_lights/light[@id=l]/technique_common/point: quadratic_attenuation -1 is not a non-negative number: using 0",
            "a.dae: library_geometries/geometry[@id=t]: 32 degenerate triangles dropped (zero area or a repeated corner)",
            "a.dae:40: library_geometries/geometry[@id=z]: 90 more geometry warnings not shown",
            "a.dae:41: COLLADA: something nobody foresaw",
            "b.dae:2: COLLADA: the document has no visual scene: nothing is instantiated",
        ];
        let kinds: Vec<String> = w.iter().map(|w| kind(w).1).collect();
        assert_eq!(
            kinds,
            [
                "skipped <lines>",
                "skipped <linestrips>",
                "skipped <brep>",
                "invalid attenuations",
                "geometries with degenerate triangles",
                "other",
                "other",
                "documents without a visual scene"
            ]
        );
        let t = Tally::of(w);
        assert_eq!(t.total(), 97);
        assert_eq!(
            t.summary(),
            "97 warnings: 90 not listed, 1 document without a visual scene, \
             1 geometry with degenerate triangles, 1 invalid attenuation, 1 other, \
             1 skipped <brep>, 1 skipped <lines>, 1 skipped <linestrips>"
        );
        assert_eq!(Tally::default().summary(), "no warnings");
        let instance = "a.dae:50: library_visual_scenes/visual_scene/node/instance_geometry: \
                        geometry \"g\" has nothing to draw (see its own warnings): instance skipped";
        assert_eq!(
            nothing_to_draw(&Tally::of([w[0], w[2], instance])),
            "nothing to draw: 1 skipped <brep>, 1 skipped <lines>"
        );
        assert_eq!(
            nothing_to_draw(&Tally::of([instance, instance])),
            "nothing to draw: 2 skipped instances"
        );
        assert_eq!(
            nothing_to_draw(&Tally::default()),
            "nothing to draw: no geometry is instantiated"
        );
        assert_eq!(Tally::of([w[0]]).summary(), "1 warning: 1 skipped <lines>");
    }
}
