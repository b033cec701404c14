//! The COLLADA front end: stages 1–3 of the cooker (read → parse → lower).
//!
//! 1. **read** ([`text`]): bytes to text (UTF-8 with or without BOM, UTF-16 LE/BE).
//! 2. **parse**: [`dtd`] refuses documents whose DOCTYPE entities would expand out of all
//!    proportion to their size, then roxmltree builds a DOM that borrows the text (float
//!    arrays stay unparsed slices until they are needed).
//! 3. **lower**: the DOM becomes a [`Scene`]: `<asset>` ([`Ctx::new`]), geometry ([`geometry`]),
//!    materials and images ([`material`]), the visual scene with lights and cameras
//!    ([`nodes`]), animations ([`animation`]).
//!
//! Every error names the file, the element path and the line ([`Ctx::err`]). No `count`
//! attribute is ever trusted for an allocation: sizes come from the data actually present.

pub mod animation;
pub mod dtd;
pub mod floats;
pub mod geometry;
pub mod material;
pub mod nodes;
pub mod text;
pub mod triangulate;
pub mod uri;

use crate::error::{CookError, Result};
use crate::scene::Scene;
use crate::timings::Timings;
use glam::{Mat3, Mat4, Vec3};
use roxmltree::Node;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The COLLADA namespace-independent element name.
pub fn tag<'a>(n: &Node<'a, '_>) -> &'a str {
    n.tag_name().name()
}

/// Children elements with a given local name.
pub fn children<'a, 'i>(n: Node<'a, 'i>, name: &'a str) -> impl Iterator<Item = Node<'a, 'i>> {
    n.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == name)
}

/// First child element with a given local name.
pub fn child<'a, 'i>(n: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    n.children()
        .find(|c| c.is_element() && c.tag_name().name() == name)
}

/// Shared state of one lowering: the document, its id index, the frame conversion, warnings.
pub struct Ctx<'a, 'i> {
    pub file: &'a Path,
    pub doc: &'a roxmltree::Document<'i>,
    /// `id` attribute → element (first one wins on duplicates, with a warning).
    pub ids: HashMap<&'a str, Node<'a, 'i>>,
    /// `<unit meter>`.
    pub unit: f32,
    /// Rotation of the up-axis conversion (SHADING.md): Z_UP (x,y,z)→(x,z,−y),
    /// X_UP (x,y,z)→(−y,x,z).
    pub rotation: Mat3,
    /// `rotation` times `unit`, as a matrix: source frame → pack frame.
    pub axis: Mat4,
    pub warnings: Mutex<Vec<String>>,
    /// Byte offsets of line starts, built on the first error or warning (roxmltree's own
    /// `text_pos_at` rescans the text from the start on every call).
    line_starts: std::sync::OnceLock<Vec<usize>>,
}

impl<'a, 'i> Ctx<'a, 'i> {
    /// Reads `<asset>` (up axis, unit) and indexes ids.
    pub fn new(file: &'a Path, doc: &'a roxmltree::Document<'i>) -> Result<Ctx<'a, 'i>> {
        let root = doc.root_element();
        let mut ctx = Ctx {
            file,
            doc,
            ids: HashMap::new(),
            unit: 1.0,
            rotation: Mat3::IDENTITY,
            axis: Mat4::IDENTITY,
            warnings: Mutex::new(Vec::new()),
            line_starts: std::sync::OnceLock::new(),
        };
        if tag(&root) != "COLLADA" {
            return Err(ctx.err(
                root,
                format!("root element is <{}>, not <COLLADA>", tag(&root)),
            ));
        }
        let mut dups = 0usize;
        for n in doc.descendants().filter(|n| n.is_element()) {
            if let Some(id) = n.attribute("id") {
                // Keep the first (descendants are in document order).
                match ctx.ids.entry(id) {
                    std::collections::hash_map::Entry::Occupied(_) => dups += 1,
                    std::collections::hash_map::Entry::Vacant(e) => {
                        e.insert(n);
                    }
                }
            }
        }
        if dups > 0 {
            ctx.warn(
                root,
                format!("{dups} duplicate ids; the first element with each id is used"),
            );
        }
        if let Some(asset) = child(root, "asset") {
            if let Some(unit) = child(asset, "unit") {
                if let Some(m) = unit.attribute("meter") {
                    match m.trim().parse::<f32>() {
                        Ok(v) if v.is_finite() && v > 0.0 => ctx.unit = v,
                        _ => match m.trim().replace(',', ".").parse::<f32>() {
                            Ok(v) if v.is_finite() && v > 0.0 => {
                                ctx.warn(
                                    unit,
                                    format!("unit meter \"{m}\" uses a decimal comma; read as {v}"),
                                );
                                ctx.unit = v;
                            }
                            _ => ctx.warn(
                                unit,
                                format!("unit meter \"{m}\" is not a positive number; using 1"),
                            ),
                        },
                    }
                }
            }
            if let Some(up) = child(asset, "up_axis") {
                ctx.rotation = match up.text().unwrap_or("").trim() {
                    "Y_UP" | "" => Mat3::IDENTITY,
                    // (x, y, z) -> (x, z, -y)
                    "Z_UP" => Mat3::from_cols(Vec3::X, -Vec3::Z, Vec3::Y),
                    // (x, y, z) -> (-y, x, z)
                    "X_UP" => Mat3::from_cols(Vec3::Y, -Vec3::X, Vec3::Z),
                    other => {
                        ctx.warn(up, format!("unknown up_axis \"{other}\"; using Y_UP"));
                        Mat3::IDENTITY
                    }
                };
            }
        }
        ctx.axis = Mat4::from_mat3(ctx.rotation * ctx.unit);
        Ok(ctx)
    }

    /// Line (1-based) of an element.
    pub fn line(&self, n: Node) -> u32 {
        let starts = self.line_starts.get_or_init(|| {
            let text = self.doc.input_text().as_bytes();
            std::iter::once(0).chain(memchr_lines(text)).collect()
        });
        // Number of line starts at or before the offset = 1-based line.
        starts.partition_point(|&s| s <= n.range().start) as u32
    }

    /// Path of an element from the document root, e.g.
    /// `library_geometries/geometry[@id=box]/mesh/polylist`.
    pub fn path(&self, n: Node) -> String {
        let mut parts: Vec<String> = n
            .ancestors()
            .filter(|a| a.is_element() && tag(a) != "COLLADA")
            .map(|a| match a.attribute("id").or_else(|| a.attribute("sid")) {
                Some(id) if a.attribute("id").is_some() => format!("{}[@id={id}]", tag(&a)),
                Some(sid) => format!("{}[@sid={sid}]", tag(&a)),
                None => tag(&a).to_string(),
            })
            .collect();
        parts.reverse();
        if parts.is_empty() {
            "COLLADA".into()
        } else {
            parts.join("/")
        }
    }

    /// An error at an element.
    pub fn err(&self, n: Node, message: impl Into<String>) -> CookError {
        CookError::Element {
            file: self.file.to_path_buf(),
            line: self.line(n),
            element: self.path(n),
            message: message.into(),
        }
    }

    /// A warning at an element (collected into the scene's warnings).
    pub fn warn(&self, n: Node, message: impl Into<String>) {
        let w = format!(
            "{}:{}: {}: {}",
            self.file.display(),
            self.line(n),
            self.path(n),
            message.into()
        );
        self.warnings.lock().unwrap().push(w);
    }

    /// Resolves a local `url="#id"` (or a bare id) written on `from`. A dangling or external
    /// url is an error naming `from`.
    pub fn lookup(&self, from: Node<'a, 'i>, url: &str) -> Result<Node<'a, 'i>> {
        let id = url.strip_prefix('#').unwrap_or(url);
        if id.is_empty() || id.contains(".dae#") {
            return Err(self.err(from, format!("url \"{url}\" is not a local reference (external references are not supported)")));
        }
        self.ids.get(id).copied().ok_or_else(|| {
            self.err(
                from,
                format!("dangling url \"{url}\": no element has id \"{id}\""),
            )
        })
    }

    /// A required attribute.
    pub fn attr(&self, n: Node<'a, 'i>, name: &str) -> Result<&'a str> {
        n.attribute(name)
            .ok_or_else(|| self.err(n, format!("missing attribute \"{name}\"")))
    }

    /// A required child element.
    pub fn req(&self, n: Node<'a, 'i>, name: &str) -> Result<Node<'a, 'i>> {
        child(n, name).ok_or_else(|| self.err(n, format!("missing <{name}>")))
    }

    /// Converts a source-frame position to the pack frame (rotation and unit).
    pub fn point(&self, p: [f32; 3]) -> [f32; 3] {
        (self.rotation * Vec3::from(p) * self.unit).into()
    }

    /// Converts a source-frame direction (normal, axis) to the pack frame (rotation only).
    pub fn vector(&self, v: [f32; 3]) -> [f32; 3] {
        (self.rotation * Vec3::from(v)).into()
    }
}

fn memchr_lines(text: &[u8]) -> impl Iterator<Item = usize> + '_ {
    text.iter()
        .enumerate()
        .filter(|(_, &b)| b == b'\n')
        .map(|(i, _)| i + 1)
}

/// Reads, parses and lowers one `.dae` file. Phases `parse` and `lower` are timed.
pub fn load(path: &Path, timings: &Timings) -> Result<Scene> {
    let bytes = std::fs::read(path).map_err(|e| CookError::io(path, e))?;
    load_bytes(path, &bytes, timings)
}

/// As [`load`], from bytes already read (`path` names the file in errors and resolves URIs).
pub fn load_bytes(path: &Path, bytes: &[u8], timings: &Timings) -> Result<Scene> {
    let text = text::decode(path, bytes)?;
    if let Some((at, added)) = dtd::expansion(&text) {
        if added > dtd::MAX_EXPANSION.saturating_add(text.len() as u64) {
            return Err(CookError::Xml {
                file: path.to_path_buf(),
                line: text[..at].matches('\n').count() as u32 + 1,
                message: format!(
                    "the DOCTYPE's entities would expand to {added} bytes, far more than the \
                     {}-byte document (an entity expansion bomb); not parsed",
                    text.len()
                ),
            });
        }
    }
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        nodes_limit: u32::MAX,
        ..Default::default()
    };
    let doc = timings
        .time("parse", || {
            roxmltree::Document::parse_with_options(&text, opts)
        })
        .map_err(|e| CookError::Xml {
            file: path.to_path_buf(),
            line: e.pos().row,
            message: e.to_string(),
        })?;
    timings.time("lower", || lower(path, &doc))
}

fn lower(path: &Path, doc: &roxmltree::Document) -> Result<Scene> {
    let ctx = Ctx::new(path, doc)?;
    let mut scene = Scene {
        source: path.to_path_buf(),
        axis: ctx.axis.to_cols_array(),
        unit: ctx.unit,
        ..Scene::default()
    };
    let uv_sets = nodes::uv_sets(&ctx);
    scene.geometries = geometry::lower(&ctx, &uv_sets)?;
    let (images, materials) = material::lower(&ctx)?;
    scene.images = images;
    scene.materials = materials;
    let targets = nodes::lower(&ctx, &mut scene)?;
    animation::lower(&ctx, &mut scene, &targets)?;
    scene.warnings.extend(ctx.warnings.into_inner().unwrap());
    Ok(scene)
}

/// Files a document references (images), found by a cheap text scan rather than a parse, for
/// the cache key. Missing files are included (their absence is part of the key).
pub fn referenced_files(dae: &Path, text: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(start) = rest.find("<init_from") {
        rest = &rest[start..];
        let Some(open_end) = rest.find('>') else {
            break;
        };
        let body = &rest[open_end + 1..];
        let Some(close) = body.find("</init_from>") else {
            break;
        };
        let mut inner = body[..close].trim();
        // COLLADA 1.5: <init_from><ref>uri</ref></init_from>
        if let Some(r) = inner.strip_prefix("<ref>") {
            inner = r.split("</ref>").next().unwrap_or("").trim();
        }
        // A 1.4 `<surface>`'s `<init_from>` names an image id, not a file: ids have no
        // extension or path separator, file URIs practically always do.
        let looks_like_file = inner.contains(['.', '/', '\\', ':']);
        if !inner.is_empty() && !inner.starts_with('<') && looks_like_file {
            if let Some(p) = uri::resolve(dae, &roxmltree_unescape(inner)) {
                out.push(p);
            }
        }
        rest = &body[close..];
    }
    out.sort();
    out.dedup();
    out
}

fn roxmltree_unescape(s: &str) -> String {
    s.replace("&amp;", "&")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_match_roxmltree_positions() {
        let text = "<?xml version=\"1.0\"?>\n<COLLADA>\n  <asset/>\n\n  <library_geometries>\n    <geometry id=\"g\"/>\n  </library_geometries>\n</COLLADA>\n";
        let doc = roxmltree::Document::parse(text).unwrap();
        let ctx = Ctx::new(Path::new("t.dae"), &doc).unwrap();
        for n in doc.descendants().filter(|n| n.is_element()) {
            assert_eq!(
                ctx.line(n),
                doc.text_pos_at(n.range().start).row,
                "{}",
                tag(&n)
            );
        }
        let g = ctx.ids["g"];
        assert_eq!(ctx.line(g), 6);
        let e = ctx.err(g, "boom").to_string();
        assert_eq!(e, "t.dae:6: library_geometries/geometry[@id=g]: boom");
    }

    #[test]
    fn referenced_files_are_images_not_surface_ids() {
        let text = r#"<library_images><image id="i"><init_from>tex/a%20b.png</init_from></image></library_images>
            <newparam sid="s"><surface type="2D"><init_from>i</init_from></surface></newparam>
            <image id="j"><init_from><ref>./c.jpg</ref></init_from></image>"#;
        let files = referenced_files(Path::new("/scenes/x.dae"), text);
        let names: Vec<_> = files
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["c.jpg", "a b.png"], "{files:?}"); // sorted by path
    }
}
