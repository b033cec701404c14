//! The cooker: COLLADA scenes into consolidated, cached, zero-copy packs.
//!
//! The pipeline, in the order it runs (one module per stage; each takes the previous stage's
//! type and returns the next):
//!
//! 1. **hash** ([`cache`]): the cache key, blake3 over the `.dae` bytes, every file it
//!    references, the cook settings and the format and cooker versions. An existing pack with
//!    that key means there is nothing to do.
//! 2. **read, parse, lower** ([`collada`]): bytes → text → DOM → [`scene::Scene`] (Y up,
//!    metres, triangles).
//! 3. **consolidate** ([`consolidate`]): per geometry, weld vertices by hash, drop degenerate
//!    triangles, generate normals and tangents where needed, meshopt, bounds.
//! 4. **textures** ([`textures`]): decode, mip chains in linear light, BC7/BC5.
//! 5. **encode** ([`encode`]): assemble the [`shadelab_format::Pack`] and serialise it.
//! 6. **write** ([`cache`]): atomically, temporary file then rename.
//!
//! Files cook in parallel, and inside a file geometries and textures do too (rayon). The output
//! is deterministic: the same inputs give the same bytes.
//!
//! [`build`] drives the list for `cooker build` (and for anything else that cooks: tests, the
//! top-level crate), with the cook [`settings`]; [`inspect`] is `cooker inspect`.

pub mod build;
pub mod cache;
pub mod collada;
pub mod consolidate;
pub mod encode;
pub mod error;
pub mod inspect;
pub mod scene;
pub mod settings;
pub mod textures;
pub mod timings;

pub use error::{CookError, Result};
