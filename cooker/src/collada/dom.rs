//! The DOM the lowering reads: element helpers ([`tag`], [`child`], [`children`]) and the
//! shared state of one lowering ([`Ctx`]: the document, its id index, the `<asset>` frame
//! conversion, errors and warnings that name the element path and line).

use super::floats::{self, Parsed};
use crate::error::{CookError, Result};
use glam::{Mat3, Mat4, Vec3};
use roxmltree::Node;
use std::collections::HashMap;
use std::path::Path;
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
    /// Rotation of the up-axis conversion (docs/SHADING.md): Z_UP (x,y,z)→(x,z,−y),
    /// X_UP (x,y,z)→(−y,x,z).
    pub rotation: Mat3,
    /// `rotation` times `unit`, as a matrix: source frame → pack frame.
    pub axis: Mat4,
    pub warnings: Mutex<Vec<String>>,
    /// Byte offsets of line starts, built on the first error or warning (roxmltree's own
    /// `text_pos_at` rescans the text from the start on every call).
    line_starts: std::sync::OnceLock<Vec<usize>>,
    /// The memory map the document's text lies in, when it was mapped rather than read
    /// ([`Ctx::release`]).
    pub mapped: Option<&'a memmap2::Mmap>,
    /// Number lists parsed while the DOM was built ([`super::ahead`]); empty when none were.
    pub ahead: super::ahead::Ahead,
}

/// [`Ctx::release`] on a map, for the lists parsed ahead ([`super::ahead`]) before a `Ctx`
/// exists.
pub fn release(mapped: Option<&memmap2::Mmap>, text: &str) {
    #[cfg(unix)]
    if let Some(map) = mapped {
        let (base, start) = (map.as_ptr() as usize, text.as_ptr() as usize);
        if text.len() >= 1 << 16 && start >= base && start + text.len() <= base + map.len() {
            // SAFETY: MADV_DONTNEED on a private, read-only file mapping only drops pages
            // from this process: no byte of the map changes (the next access reads the same
            // file data back from the page cache), so no reference into it is invalidated.
            let _ = unsafe {
                map.unchecked_advise_range(
                    memmap2::UncheckedAdvice::DontNeed,
                    start - base,
                    text.len(),
                )
            };
        }
    }
    #[cfg(not(unix))]
    let _ = (mapped, text);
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
            mapped: None,
            ahead: Default::default(),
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
                        _ => match floats::decimal_comma(m.trim().as_bytes()) {
                            Some(v) if v.is_finite() && v > 0.0 => {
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

    /// Gives back the resident pages of `text` when it lies in the mapped input
    /// ([`Ctx::mapped`]): called on the big number lists once they are parsed, so that the
    /// input's pages do not add to the peak memory of the rest of the cook. Nothing changes for
    /// the reader: the mapping is a private, read-only map of the file, whose pages a later read
    /// (an error message, the line table) faults in again from the file. Text elsewhere (a
    /// document read into memory, UTF-16 decoded, or text roxmltree unescaped) is left alone.
    pub fn release(&self, text: &str) {
        release(self.mapped, text);
    }

    /// The number list of `text` (an element's text) from what was parsed of it ahead
    /// ([`super::ahead`]) and the rest, when it was parsed ahead as `kind`.
    fn ahead(&self, text: &str, kind: floats::Kind) -> Option<Result<Parsed, floats::ParseError>> {
        let (head, done) = self.ahead.take(self.doc.input_text(), text)?;
        (head.kind() == kind).then(|| floats::finish(text, head, done))
    }

    /// [`floats::parse_f32s`] of an element's text, from the part parsed ahead when there is
    /// one: the same values and errors either way.
    pub fn f32s(&self, text: &str) -> Result<floats::Floats, floats::ParseError> {
        match self.ahead(text, floats::Kind::F32) {
            Some(Ok(Parsed::F32(f))) => Ok(f),
            Some(Err(e)) => Err(e),
            _ => floats::parse_f32s(text),
        }
    }

    /// [`floats::parse_u32s`], as [`Ctx::f32s`].
    pub fn u32s(&self, text: &str) -> Result<Vec<u32>, floats::ParseError> {
        match self.ahead(text, floats::Kind::U32) {
            Some(Ok(Parsed::U32(v))) => Ok(v),
            Some(Err(e)) => Err(e),
            _ => floats::parse_u32s(text),
        }
    }

    /// [`floats::parse_i32s`], as [`Ctx::f32s`].
    pub fn i32s(&self, text: &str) -> Result<Vec<i32>, floats::ParseError> {
        match self.ahead(text, floats::Kind::I32) {
            Some(Ok(Parsed::I32(v))) => Ok(v),
            Some(Err(e)) => Err(e),
            _ => floats::parse_i32s(text),
        }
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

    /// Repairs colour channels in place: a NaN or infinite channel becomes 0, one outside
    /// `[0, max]` is clamped; one warning at `n` counts what was repaired (nothing is repaired
    /// silently). `what` names the values (`colour`, `alpha`).
    pub fn clean_channels(&self, n: Node, what: &str, values: &mut [f32], max: f32) {
        let (mut bad, mut clamped) = (0, 0);
        let before: Vec<f32> = values.to_vec();
        for v in values.iter_mut() {
            if !v.is_finite() {
                *v = 0.0;
                bad += 1;
            } else if *v < 0.0 || *v > max {
                *v = v.clamp(0.0, max);
                clamped += 1;
            }
        }
        if bad + clamped == 0 {
            return;
        }
        let shown: Vec<String> = before.iter().map(|v| v.to_string()).collect();
        let mut parts = Vec::new();
        if bad > 0 {
            parts.push(format!("{bad} NaN or infinite set to 0"));
        }
        if clamped > 0 {
            parts.push(format!("{clamped} clamped to [0, {max}]"));
        }
        self.warn(
            n,
            format!("{what} {}: {}", shown.join(" "), parts.join(", ")),
        );
    }

    /// The id that `url` names in this document: `#id`, a bare `id`, or `doc#id` where `doc`
    /// resolves, per RFC 3986 against the document's own location, to this very file
    /// (`self.dae#floor` in `self.dae`, see [`super::uri::names_document`]). None when the url is
    /// in another document.
    pub fn local_id<'u>(&self, url: &'u str) -> Option<&'u str> {
        match url.split_once('#') {
            None => Some(url),
            Some((doc, id)) if super::uri::names_document(self.file, doc) => Some(id),
            Some(_) => None,
        }
    }

    /// The element `url` names in this document ([`Ctx::local_id`]), if any.
    pub fn element(&self, url: &str) -> Option<Node<'a, 'i>> {
        self.ids.get(self.local_id(url.trim())?).copied()
    }

    /// Whether `url` names an element of another document (not supported).
    pub fn external(&self, url: &str) -> bool {
        self.local_id(url).is_none()
    }

    /// Resolves a local `url="#id"` (or a bare id) written on `from`. A dangling or external
    /// url is an error naming `from`.
    pub fn lookup(&self, from: Node<'a, 'i>, url: &str) -> Result<Node<'a, 'i>> {
        let id = self.local_id(url).unwrap_or("");
        if id.is_empty() {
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

    /// All numbers in an element's text ([`floats::parse_number`]; NaN and infinities
    /// included, see [`Ctx::exact`]).
    pub fn floats(&self, n: Node) -> Result<Vec<f32>> {
        let text = n.text().unwrap_or("");
        let mut out = Vec::new();
        for token in text.split_ascii_whitespace() {
            match floats::parse_number(token) {
                Some(v) => out.push(v),
                None => return Err(self.err(n, format!("\"{token}\" is not a number"))),
            }
        }
        Ok(out)
    }

    /// Exactly `N` finite numbers in an element's text; anything else is an error.
    pub fn exact<const N: usize>(&self, n: Node) -> Result<[f32; N]> {
        let v = self.floats(n)?;
        let out: [f32; N] = v.as_slice().try_into().map_err(|_| {
            self.err(
                n,
                format!(
                    "expected {N} number{}, found {}",
                    if N == 1 { "" } else { "s" },
                    v.len()
                ),
            )
        })?;
        if let Some(bad) = out.iter().find(|v| !v.is_finite()) {
            return Err(self.err(n, format!("{bad} is not a finite number")));
        }
        Ok(out)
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
}
