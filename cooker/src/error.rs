//! Cook errors: every one names the file, and where it can the COLLADA element and its line.

use std::path::PathBuf;

/// Why a scene could not be cooked.
#[derive(Debug, thiserror::Error)]
pub enum CookError {
    #[error("{}: cannot read: {source}", file.display())]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not well-formed XML (or not text at all).
    #[error("{}:{line}: malformed XML: {message}", file.display())]
    Xml {
        file: PathBuf,
        line: u32,
        message: String,
    },
    /// A COLLADA element is invalid: a bad count, an index out of range, a dangling url…
    /// `element` is a path such as `library_geometries/geometry[@id=box]/mesh/polylist`.
    #[error("{}:{line}: {element}: {message}", file.display())]
    Element {
        file: PathBuf,
        line: u32,
        element: String,
        message: String,
    },
    /// The cooked pack fails a check of the player's ([`shadelab_format::check_pack_bytes`]): a
    /// value out of range that no repair of the cooker's caught. Nothing is written.
    #[error("{}: {what}: the player would refuse this pack, so none was written", file.display())]
    Unplayable { file: PathBuf, what: String },
    /// Writing the pack failed.
    #[error("{}: cannot write pack: {message}", file.display())]
    Write { file: PathBuf, message: String },
}

impl CookError {
    pub fn io(file: impl Into<PathBuf>, source: std::io::Error) -> CookError {
        CookError::Io {
            file: file.into(),
            source,
        }
    }
}

pub type Result<T, E = CookError> = std::result::Result<T, E>;
