//! Image URIs as exporters write them, resolved to paths on disk.
//!
//! COLLADA says `<init_from>` holds a URI; exporters write whatever their platform's paths look
//! like. What [`resolve`] accepts, in the order it looks at it:
//!
//! 1. Surrounding whitespace is trimmed; an empty URI names nothing.
//! 2. Percent-encoding is decoded (`With%20Spaces` → `With Spaces`), backslashes become slashes
//!    (`..\textures\a.png`).
//! 3. A scheme other than `file:` (`http:`, `data:`…) names no local file. `file:` URLs come in
//!    every shape: `file:///C:/x`, `file:///home/x`, `file://localhost/x`, `file:/x`, `file:x`,
//!    `file://server/share/x` (a UNC path) and the broken `file://..\x` some exporters write
//!    (read as the relative path it meant).
//! 4. Absolute paths (`/x`, `C:/x`) are kept; relative ones (leading `./` or not) are joined to
//!    the `.dae` file's folder, and `.`/`..` are folded lexically.
//! 5. If that path does not exist but a file of the same name lies beside the `.dae`, that file
//!    is used: artists' absolute paths from another machine are the most common broken
//!    reference, and the texture usually travels with the scene.

use percent_encoding::percent_decode_str;
use std::path::{Component, Path, PathBuf};

/// Resolves an `<init_from>` URI against the `.dae` file's folder: relative paths, absolute
/// paths, `file://` URLs (`file:///C:/x.png`, `file://localhost/x`), percent-encoding and
/// backslashes. Returns None for URIs that cannot name a local file (`http:`, empty).
pub fn resolve(dae: &Path, uri: &str) -> Option<PathBuf> {
    let path = resolve_literally(dae, uri)?;
    if !path.exists() {
        if let Some(name) = path.file_name() {
            let beside = folder(dae).join(name);
            if beside != path && beside.is_file() {
                return Some(beside);
            }
        }
    }
    Some(path)
}

/// Whether the document part of a URL reference (before its `#`) names the document `dae`
/// itself: resolved per RFC 3986 against the document's own location (an empty reference is
/// the document; `self.dae`, `./self.dae`, `../here/self.dae`, a `file:` URL of its path and
/// percent-encoded spellings all are too). Compared lexically, then, where both exist, as
/// canonical paths (so links and `..` through links agree).
pub fn names_document(dae: &Path, reference: &str) -> bool {
    if reference.trim().is_empty() {
        return true;
    }
    let Some(path) = resolve_literally(dae, reference) else {
        return false;
    };
    let own = normalize(dae);
    if path == own {
        return true;
    }
    match (std::fs::canonicalize(&path), std::fs::canonicalize(dae)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Steps 1–4 of [`resolve`], without looking at the file system.
pub fn resolve_literally(dae: &Path, uri: &str) -> Option<PathBuf> {
    let uri = uri.trim();
    if uri.is_empty() {
        return None;
    }
    let decoded = percent_decode_str(uri)
        .decode_utf8_lossy()
        .replace('\\', "/");
    let path = match split_scheme(&decoded) {
        Some((scheme, rest)) if scheme.eq_ignore_ascii_case("file") => file_url_path(rest),
        Some(_) => return None,
        None => decoded.as_str(),
    };
    if path.is_empty() {
        return None;
    }
    if path.starts_with("//") {
        // UNC: kept as written (lexical folding would merge the leading slashes).
        return Some(PathBuf::from(path));
    }
    if is_absolute(path) {
        return Some(normalize(Path::new(path)));
    }
    let mut relative = path;
    while let Some(rest) = relative.strip_prefix("./") {
        relative = rest;
    }
    Some(normalize(&folder(dae).join(relative)))
}

/// The folder of the `.dae` file ("" for a bare file name).
fn folder(dae: &Path) -> &Path {
    dae.parent().unwrap_or(Path::new(""))
}

/// `scheme:rest` for URI schemes of two letters or more (so `C:/x` is a drive, not a scheme).
fn split_scheme(s: &str) -> Option<(&str, &str)> {
    let colon = s.find(':')?;
    let scheme = &s[..colon];
    let mut chars = scheme.chars();
    let valid = scheme.len() >= 2
        && chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'));
    valid.then(|| (scheme, &s[colon + 1..]))
}

/// The path part of a `file:` URL (after `file:`, slashes already normalised).
fn file_url_path(rest: &str) -> &str {
    let Some(after) = rest.strip_prefix("//") else {
        // file:/x or file:x
        return strip_drive_slash(rest);
    };
    if after.is_empty() {
        return "";
    }
    if after.starts_with('/') {
        // file:///x, file:///C:/x
        return strip_drive_slash(after);
    }
    let (authority, path) = after.split_at(after.find('/').unwrap_or(after.len()));
    if authority.eq_ignore_ascii_case("localhost") {
        return strip_drive_slash(path);
    }
    if authority.starts_with('.') || is_drive(authority) {
        // file://../x and file://C:/x: not an authority, a path that lost its slash.
        return after;
    }
    // file://server/share/x: a UNC path.
    rest
}

/// `/C:/x` → `C:/x`.
fn strip_drive_slash(path: &str) -> &str {
    match path.strip_prefix('/') {
        Some(p) if is_drive(p.split('/').next().unwrap_or("")) => p,
        _ => path,
    }
}

/// `C:` (a Windows drive letter).
fn is_drive(s: &str) -> bool {
    let b = s.as_bytes();
    b.len() == 2 && b[0].is_ascii_alphabetic() && b[1] == b':'
}

/// Absolute on any platform: `/x`, `//server/x`, `C:/x`.
fn is_absolute(path: &str) -> bool {
    path.starts_with('/') || is_drive(path.split('/').next().unwrap_or(""))
}

/// Folds `.` and `..` lexically (`a/./b/../c` → `a/c`); `..` above a root is dropped, above a
/// relative start kept.
fn normalize(path: &Path) -> PathBuf {
    let mut out: Vec<Component> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => match out.last() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                Some(Component::RootDir) | Some(Component::Prefix(_)) => {}
                _ => out.push(c),
            },
            _ => out.push(c),
        }
    }
    if out.is_empty() {
        return PathBuf::from(".");
    }
    out.iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reference_to_the_document_itself_is_the_document() {
        let dae = Path::new("/scenes/conformance/self.dae");
        for same in [
            "",
            "self.dae",
            "./self.dae",
            "../conformance/self.dae",
            "file:///scenes/conformance/self.dae",
            "/scenes/conformance/./self.dae",
            "se%6Cf.dae",
        ] {
            assert!(names_document(dae, same), "{same}");
        }
        for other in ["other.dae", "sub/self.dae", "http://example.com/self.dae"] {
            assert!(!names_document(dae, other), "{other}");
        }
        // A relative document path works the same way.
        assert!(names_document(
            Path::new("conformance/self.dae"),
            "self.dae"
        ));
        assert!(!names_document(
            Path::new("conformance/self.dae"),
            "other.dae"
        ));
    }

    fn r(uri: &str) -> Option<String> {
        resolve_literally(Path::new("/scenes/city/city.dae"), uri)
            .map(|p| p.to_string_lossy().replace('\\', "/"))
    }

    #[test]
    fn relative() {
        assert_eq!(r("tex/a.png").as_deref(), Some("/scenes/city/tex/a.png"));
        assert_eq!(r("a.png").as_deref(), Some("/scenes/city/a.png"));
        assert_eq!(r("  a.png\n").as_deref(), Some("/scenes/city/a.png"));
    }

    #[test]
    fn leading_dot_slash() {
        assert_eq!(r("./tex/a.png").as_deref(), Some("/scenes/city/tex/a.png"));
        assert_eq!(r("././a.png").as_deref(), Some("/scenes/city/a.png"));
        assert_eq!(r("tex/./a.png").as_deref(), Some("/scenes/city/tex/a.png"));
    }

    #[test]
    fn parent_folders() {
        assert_eq!(
            r("../textures/a.png").as_deref(),
            Some("/scenes/textures/a.png")
        );
        assert_eq!(r("../../../../a.png").as_deref(), Some("/a.png"));
        let bare = resolve_literally(Path::new("city.dae"), "../a.png").unwrap();
        assert_eq!(bare, PathBuf::from("../a.png"));
        let bare = resolve_literally(Path::new("city.dae"), "a.png").unwrap();
        assert_eq!(bare, PathBuf::from("a.png"));
    }

    #[test]
    fn backslashes() {
        assert_eq!(
            r("..\\textures\\a.png").as_deref(),
            Some("/scenes/textures/a.png")
        );
        assert_eq!(r(".\\a.png").as_deref(), Some("/scenes/city/a.png"));
        assert_eq!(r("C:\\Art\\a.png").as_deref(), Some("C:/Art/a.png"));
    }

    #[test]
    fn absolute() {
        assert_eq!(r("/abs/a.png").as_deref(), Some("/abs/a.png"));
        assert_eq!(r("C:/Art/a.png").as_deref(), Some("C:/Art/a.png"));
        assert_eq!(r("/abs/../b.png").as_deref(), Some("/b.png"));
    }

    #[test]
    fn file_urls() {
        assert_eq!(r("file:///abs/a.png").as_deref(), Some("/abs/a.png"));
        assert_eq!(r("file:///C:/Art/a.png").as_deref(), Some("C:/Art/a.png"));
        assert_eq!(r("FILE:///C:/Art/a.png").as_deref(), Some("C:/Art/a.png"));
        assert_eq!(
            r("file://localhost/abs/a.png").as_deref(),
            Some("/abs/a.png")
        );
        assert_eq!(
            r("file://localhost/C:/Art/a.png").as_deref(),
            Some("C:/Art/a.png")
        );
        assert_eq!(r("file:/abs/a.png").as_deref(), Some("/abs/a.png"));
        assert_eq!(r("file:a.png").as_deref(), Some("/scenes/city/a.png"));
        assert_eq!(r("file://C:/Art/a.png").as_deref(), Some("C:/Art/a.png"));
        assert_eq!(
            r("file://server/share/a.png").as_deref(),
            Some("//server/share/a.png")
        );
        // teapots.DAE: file://..\LWO\LWO2\MappingModes\earthSpherical.jpg
        assert_eq!(
            r("file://..\\LWO\\LWO2\\earth.jpg").as_deref(),
            Some("/scenes/LWO/LWO2/earth.jpg")
        );
    }

    #[test]
    fn percent_encoding() {
        assert_eq!(
            r("./With%20Spaces/Pass%20Image.png").as_deref(),
            Some("/scenes/city/With Spaces/Pass Image.png")
        );
        assert_eq!(
            r("file:///C:/My%20Art/%C3%A9t%C3%A9.png").as_deref(),
            Some("C:/My Art/été.png")
        );
        assert_eq!(r("100%.png").as_deref(), Some("/scenes/city/100%.png"));
    }

    #[test]
    fn not_local() {
        assert_eq!(r(""), None);
        assert_eq!(r("   "), None);
        assert_eq!(r("http://example.com/a.png"), None);
        assert_eq!(r("https://example.com/a.png"), None);
        assert_eq!(r("data:image/png;base64,AAAA"), None);
        assert_eq!(r("file://"), None);
    }

    #[test]
    fn falls_back_to_the_file_beside_the_dae() {
        let dir = tempfile::tempdir().unwrap();
        let dae = dir.path().join("scene.dae");
        std::fs::write(dir.path().join("brick.png"), b"x").unwrap();
        assert_eq!(
            resolve(&dae, "C:\\Users\\artist\\maps\\brick.png"),
            Some(dir.path().join("brick.png"))
        );
        assert_eq!(
            resolve(&dae, "maps/brick.png"),
            Some(dir.path().join("brick.png"))
        );
        // No such file anywhere: the literal resolution.
        assert_eq!(
            resolve(&dae, "maps/stone.png"),
            Some(dir.path().join("maps/stone.png"))
        );
    }
}
