//! The COLLADA front end: the [`Parse`](Stage::Parse) and [`Lower`](Stage::Lower) stages of the
//! cooker (numbered in the crate doc).
//!
//! - **parse**: [`text`] turns the bytes into text (UTF-8 with or without BOM, UTF-16 LE/BE);
//!   [`dtd`] refuses documents whose DOCTYPE entities would expand out of all proportion to
//!   their size; then roxmltree builds a DOM that borrows the text (float arrays stay unparsed
//!   slices until they are needed).
//! - **lower**: the DOM becomes a [`Scene`]: `<asset>` ([`Ctx::new`], in [`dom`]), the
//!   texture-coordinate bindings ([`texcoords`]), geometry ([`geometry`]), materials and images
//!   ([`material`]), the visual scene with lights and cameras ([`nodes`]), animations
//!   ([`animation`]). Numbers of the text are read by [`floats`].
//!
//! Every error names the file, the element path and the line ([`Ctx::err`]). No `count`
//! attribute is ever trusted for an allocation: sizes come from the data actually present.

pub mod ahead;
pub mod animation;
pub mod dom;
pub mod dtd;
pub mod floats;
pub mod geometry;
pub mod material;
pub mod nodes;
pub mod texcoords;
pub mod text;
pub mod triangulate;
pub mod uri;

use crate::error::{CookError, Result};
use crate::scene::Scene;
use crate::timings::{Stage, Timings};
use dom::Ctx;
use std::path::{Path, PathBuf};

/// Reads, parses and lowers one `.dae` file. Stages [`Stage::Parse`] and [`Stage::Lower`] are
/// timed.
pub fn load(path: &Path, timings: &Timings) -> Result<Scene> {
    let bytes = std::fs::read(path).map_err(|e| CookError::io(path, e))?;
    load_bytes(path, &bytes, timings)
}

/// As [`load`], from bytes already read (`path` names the file in errors and resolves URIs).
pub fn load_bytes(path: &Path, bytes: &[u8], timings: &Timings) -> Result<Scene> {
    load_mapped(path, bytes, None, timings)
}

/// As [`load_bytes`]; when `map` is the memory map `bytes` are read from, the pages of the big
/// number lists are given back to the system as soon as they are parsed ([`dom::Ctx::release`]),
/// so that the input does not stay resident beside what is made of it.
pub fn load_mapped(
    path: &Path,
    bytes: &[u8],
    map: Option<&memmap2::Mmap>,
    timings: &Timings,
) -> Result<Scene> {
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
    // The DOM on this thread; beside it, on a thread of its own, the large number lists
    // ([`ahead`]), when there is a core for it.
    let (doc, ahead) = timings.time(Stage::Parse, || {
        let stop = std::sync::atomic::AtomicBool::new(false);
        let beside = rayon::current_num_threads() > 1 && text.len() >= 2 * ahead::AHEAD_BYTES;
        std::thread::scope(|s| {
            let lists = beside.then(|| s.spawn(|| ahead::parse_ahead(&text, map, &stop)));
            let doc = roxmltree::Document::parse_with_options(&text, opts);
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
            let ahead = lists.and_then(|h| h.join().ok()).unwrap_or_default();
            (doc, ahead)
        })
    });
    let doc = doc.map_err(|e| CookError::Xml {
        file: path.to_path_buf(),
        line: e.pos().row,
        message: e.to_string(),
    })?;
    timings.time(Stage::Lower, || lower(path, &doc, map, ahead))
}

fn lower(
    path: &Path,
    doc: &roxmltree::Document,
    map: Option<&memmap2::Mmap>,
    ahead: ahead::Ahead,
) -> Result<Scene> {
    let mut ctx = Ctx::new(path, doc)?;
    ctx.mapped = map;
    ctx.ahead = ahead;
    let mut scene = Scene {
        source: path.to_path_buf(),
        axis: ctx.axis.to_cols_array(),
        unit: ctx.unit,
        ..Scene::default()
    };
    let uv_sets = texcoords::uv_sets(&ctx);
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
    resolve_references(dae, &referenced_uris(text))
}

/// The file URIs of a document's `<init_from>` elements (unescaped, in document order), the
/// text half of [`referenced_files`]. The cache records them, so that a build whose document
/// is unchanged resolves them again ([`resolve_references`]: which file a URI names can depend
/// on which files exist) without reading the document.
pub fn referenced_uris(text: &str) -> Vec<String> {
    // memchr's vectorised search: the text is the whole document (100 MB and more), where
    // `str::find`'s two-way search took most of the key's time.
    let open = memchr::memmem::Finder::new("<init_from");
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(start) = open.find(rest.as_bytes()) {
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
            out.push(roxmltree_unescape(inner));
        }
        rest = &body[close..];
    }
    out
}

/// The files that `uris` ([`referenced_uris`]) name, resolved against `dae` ([`uri::resolve`]),
/// sorted, without duplicates.
pub fn resolve_references(dae: &Path, uris: &[String]) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = uris.iter().filter_map(|u| uri::resolve(dae, u)).collect();
    out.sort();
    out.dedup();
    out
}

/// Whether a document may hold an `<image>` (with any namespace prefix), by a cheap text scan
/// for the cache key: only images make the cook settings matter (textures are the only thing
/// they change). Errs on the side of yes: any `<image` or `:image` start tag counts.
pub fn may_have_images(text: &str) -> bool {
    memchr::memmem::find_iter(text.as_bytes(), "image").any(|at| {
        let before = text[..at].chars().next_back();
        let after = text[at + 5..].chars().next();
        matches!(before, Some('<' | ':'))
            && after.is_none_or(|c| c.is_whitespace() || matches!(c, '>' | '/'))
    })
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
    fn images_are_found_by_their_start_tag() {
        assert!(may_have_images("<library_images><image id=\"i\">"));
        assert!(may_have_images("<c:image>"));
        assert!(may_have_images("<image/>"));
        assert!(!may_have_images(
            "<library_images/><!-- no image here --><mesh>"
        ));
        assert!(!may_have_images("<library_images></library_images>"));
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
