//! Image URIs as exporters write them.

use std::path::{Path, PathBuf};

/// Resolves an `<init_from>` URI against the `.dae` file's folder: relative paths, absolute
/// paths, `file://` URLs (`file:///C:/x.png`, `file://localhost/x`), percent-encoding and
/// backslashes. Returns None for URIs that cannot name a local file (`http:`, empty).
pub fn resolve(dae: &Path, uri: &str) -> Option<PathBuf> {
    let _ = (dae, uri);
    todo!("owned by the geometry helper")
}
