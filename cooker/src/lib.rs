//! The cooker: COLLADA scenes into consolidated, cached, zero-copy packs.
//!
//! The pipeline, in the order it runs. [`timings::Stage`] numbers the stages once: the build
//! ([`build::cook_scene`]) runs them in that order, the `--timings` table prints them in it, and
//! the module docs name them by it. Each takes the previous stage's output and returns what
//! the next ones need:
//!
//! 1. **hash** ([`cache`], [`Stage::Hash`]): the cache key, blake3 over the `.dae` bytes, every
//!    file it references, the cook settings and the format and cooker versions; on a no-op, the
//!    recorded hashes of the inputs whose size, mtime and inode are unchanged. An existing
//!    pack with that key, as written or intact, means there is nothing to do
//!    ([`cache::Entry::decide`]).
//! 2. **parse** ([`collada`], [`Stage::Parse`]): bytes → text ([`collada::text`]), the DOCTYPE
//!    check ([`collada::dtd`]), text → DOM.
//! 3. **lower** ([`collada`], [`Stage::Lower`]): DOM → [`scene::Scene`] (Y up, metres,
//!    triangles).
//! 4. **consolidate** ([`consolidate`], [`Stage::Consolidate`]): per geometry, weld vertices by
//!    hash, drop degenerate triangles, generate normals and tangents where needed, meshopt,
//!    bounds. It consumes the scene's vertex arrays and returns the meshes and the materials
//!    the pack holds.
//! 5. **textures** ([`textures`], [`Stage::Textures`]): decode, mip chains in linear light,
//!    BC7/BC5, for those materials.
//! 6. **encode** ([`encode`], [`Stage::Encode`]): assemble the [`shadelab_format::Pack`].
//! 7. **write** ([`cache`], [`Stage::Write`]): atomically: the pack is serialised straight into
//!    a locked temporary file ([`shadelab_format::write_pack`]: hashed as it is written, its
//!    writeback to the disk started piece by piece), the player's checks run on the bytes
//!    written ([`shadelab_format::check_pack_bytes`]; a pack the player would refuse is an error
//!    and never renamed into place), then fsync, rename, and the manifest with the stats
//!    ([`cache::Entry::commit_with`]).
//!
//! With a remote cache ([`remote`], `--remote-cache`), a scene that would cook is looked up
//! there by its key between the hash and parse stages, and a verified pack from it is written as
//! the write stage writes a cooked one; a scene cooked here is uploaded after the write.
//!
//! Files cook in parallel, and inside a file geometries and textures do too (rayon); so do the
//! big pieces of one geometry: its number lists (parsed in chunks, [`collada::floats`]), the
//! de-indexing of a large `<polylist>` or `<triangles>` and the welding of a large part (maps
//! sharded by key hash, one shard per thread), meshopt's chunks. The output is deterministic:
//! the same inputs give the same bytes, whatever the thread count.
//!
//! [`build`] drives the list for `cooker build` (and for anything else that cooks: tests, the
//! top-level crate), with the cook [`settings`]; [`inspect`] is `cooker inspect`, and
//! [`texture_report`] is `cooker textures` (encode time against PSNR per BC7 quality level).
//! [`remote`] is also `cooker remote-clean`. [`warnings`] counts the warnings of every stage by kind for the log and `cooker inspect`.

pub mod alpha;
pub mod build;
pub mod cache;
pub mod collada;
pub mod consolidate;
pub mod encode;
pub mod error;
pub mod inspect;
pub mod prune;
pub mod remote;
pub mod scene;
pub mod settings;
mod shard;
pub mod texcache;
pub mod texture_report;
pub mod textures;
pub mod timings;
pub mod warnings;

pub use error::{CookError, Result};
pub use timings::Stage;
