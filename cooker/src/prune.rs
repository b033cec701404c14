//! Bounded caches: `cooker clean`, `cooker build --prune`, and the size limits of the pack
//! cache and the texture cache.
//!
//! **What a current scene needs.** A record of a manifest ([`crate::cache`]) is current when
//! its source still exists, is one of the current scenes, and keys today (with the record's
//! settings) to the key it was cooked under, and its pack is there. The current scenes are
//! those named on the command line (`cooker clean SCENES...`, or the scenes of the build for
//! `build --prune`), else every recorded source that still exists (`cooker clean` alone). A
//! pack is needed when a current record names it, a texture cache entry when a current
//! record's pack was cooked from it. [`clean`] removes every other pack (files named as the
//! cooker names packs only: `<stem>-<16 hex digits>.pack`), every other entry
//! (`textures/<64 hex digits>.tex`), and the records that are not current; a manifest left
//! without records is removed. Temporary files of killed writers go too.
//!
//! **Limits.** After every build, each cache is brought within its size limit
//! ([`DEFAULT_PACK_LIMIT`], [`DEFAULT_TEXTURE_LIMIT`], `--cache-limit`,
//! `--texture-cache-limit`) by least-recently-used eviction ([`crate::cache::lru_victims`]).
//! A pack's last use is the latest `last_used_ns` of the records that name it (a build records
//! it, to the hour: [`crate::cache::LAST_USE_RESOLUTION_NS`]); a pack no record names has
//! none and goes first. A texture entry's last use is the later of its modification time (set
//! when it is written or read) and the last use of the packs cooked from it. Eviction never
//! removes what the build produced or used (its packs, cooked or up to date, the entries it
//! read or wrote, and those its packs were cooked from), and removes the records of the packs it evicts, so the next build cooks
//! them again as first cooks.
//!
//! Removing is never wrong, only costly: a removed pack or entry is cooked again when a scene
//! needs it. A build of the same folder running beside `cooker clean` (another process) can
//! lose a pack it wrote before its record, and cook it again next time.

use crate::cache::{self, CacheFile, CacheLimit, Entry, Removed};
use crate::texcache;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The default size limit of the pack cache: 10 GB. The bundled scenes cook to 0.76 MB of
/// packs, the whole corpus (109 of its 123 files cook) to 15.9 MB, the 100 MB benchmark grid to
/// 48 MB (docs/BENCHMARKS.md): 10 GB holds about two hundred scenes of the grid's size, or
/// ten packs of the 1 GB inputs the cooker is measured on, and is a small part of a development
/// machine's disk.
pub const DEFAULT_PACK_LIMIT: CacheLimit = CacheLimit::bytes(10_000_000_000);

/// The default size limit of the texture cache: 5 GB. A 2048² BC7 texture with its mips takes
/// 5.6 MB, a 4096² one 22 MB: 5 GB holds about 900 of the first or 230 of the second (the
/// bundled scenes' entries take 0.70 MB, the corpus's 10.4 MB), and encoding 900 2048² textures
/// again at `fast` would take over half an hour of both cores here.
pub const DEFAULT_TEXTURE_LIMIT: CacheLimit = CacheLimit::bytes(5_000_000_000);

/// What [`clean`] removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Cleaned {
    pub packs: Removed,
    pub textures: Removed,
    /// Manifest records dropped.
    pub records: u64,
    /// Temporary files of killed writers.
    pub orphans: Removed,
}

/// What [`evict`] removed, and what is left.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Evicted {
    pub packs: Removed,
    pub textures: Removed,
    /// The packs' bytes left in the folder.
    pub pack_bytes: u64,
    /// The texture cache's bytes left.
    pub texture_bytes: u64,
}

fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The files of `dir` whose names `pick` accepts: (path, bytes, modification time in ns).
fn files(dir: &Path, pick: fn(&str) -> bool) -> Vec<(PathBuf, u64, i64)> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        if !e.file_name().to_str().is_some_and(pick) || !e.file_type().is_ok_and(|t| t.is_file()) {
            continue;
        }
        if let Ok(meta) = e.metadata() {
            out.push((e.path(), meta.len(), cache::Stat::of(&meta).mtime_ns));
        }
    }
    out.sort();
    out
}

/// Whether a record is current (see the module doc).
fn current(out: &Path, r: &cache::Recorded, scenes: Option<&BTreeSet<PathBuf>>) -> bool {
    if !r.source.is_file() || scenes.is_some_and(|s| !s.contains(&r.source)) {
        return false;
    }
    if !out.join(&r.record.pack).is_file() {
        return false;
    }
    Entry::open_with(out, &r.source, &r.settings, false)
        .is_ok_and(|e| e.key().hex() == r.record.key)
}

/// Removes from the pack folder `out` what no current scene needs (see the module doc):
/// `scenes` are the current scenes (None: every recorded source that still exists);
/// `keep_packs` and `keep_textures` are kept whatever the records say (the build's own).
pub fn clean(
    out: &Path,
    scenes: Option<&[PathBuf]>,
    keep_packs: &[PathBuf],
    keep_textures: &[[u8; 32]],
) -> Cleaned {
    let scenes: Option<BTreeSet<PathBuf>> =
        scenes.map(|s| s.iter().map(|p| canonical(p)).collect());
    let mut done = Cleaned {
        orphans: orphans(out),
        ..Cleaned::default()
    };
    let mut packs: BTreeSet<String> = keep_packs.iter().map(|p| file_name(p)).collect();
    let mut textures: BTreeSet<String> = keep_textures.iter().map(|k| cache::hex(k)).collect();
    for manifest in cache::manifests(out) {
        let records = cache::manifest_records(&manifest);
        let mut kept = BTreeSet::new();
        for r in &records {
            if current(out, r, scenes.as_ref()) {
                kept.insert(r.id.clone());
                packs.insert(r.record.pack.clone());
                textures.extend(r.record.textures.iter().cloned());
            }
        }
        if let Ok(n) = cache::rewrite_manifest(&manifest, &|r| kept.contains(&r.id)) {
            done.records += n;
        }
    }
    let stale: Vec<CacheFile> = files(out, cache::is_pack_name)
        .into_iter()
        .filter(|(p, _, _)| !packs.contains(&file_name(p)))
        .map(|(path, bytes, _)| CacheFile {
            path,
            bytes,
            last_used_ns: 0,
            keep: false,
        })
        .collect();
    done.packs = cache::remove_files(&stale);
    let dir = texcache::dir_of(out);
    let stale: Vec<CacheFile> = files(&dir, texcache::is_entry_name)
        .into_iter()
        .filter(|(p, _, _)| !textures.contains(file_name(p).trim_end_matches(".tex")))
        .map(|(path, bytes, _)| CacheFile {
            path,
            bytes,
            last_used_ns: 0,
            keep: false,
        })
        .collect();
    done.textures = cache::remove_files(&stale);
    done
}

/// The temporary files of killed writers in the pack folder and the texture cache.
fn orphans(out: &Path) -> Removed {
    let mut r = Removed::default();
    for dir in [out.to_path_buf(), texcache::dir_of(out)] {
        let o = cache::remove_orphans(&dir);
        r.add(Removed {
            files: o.files,
            bytes: o.bytes,
        });
    }
    r
}

/// Brings the pack cache of `out` within `pack_limit` and its texture cache within
/// `texture_limit`, least recently used first, never removing `keep_packs` or `keep_textures`
/// (see the module doc).
pub fn evict(
    out: &Path,
    pack_limit: CacheLimit,
    texture_limit: CacheLimit,
    keep_packs: &[PathBuf],
    keep_textures: &[[u8; 32]],
) -> Evicted {
    let keep: BTreeSet<String> = keep_packs.iter().map(|p| file_name(p)).collect();
    let keep_packs_names = keep.clone();
    let last_use = |records: &[cache::Recorded]| {
        let mut packs: BTreeMap<String, i64> = BTreeMap::new();
        let mut textures: BTreeMap<String, i64> = BTreeMap::new();
        for r in records {
            let t = r.record.last_used_ns.unwrap_or(0);
            let p = packs.entry(r.record.pack.clone()).or_insert(0);
            *p = (*p).max(t);
            for k in &r.record.textures {
                let e = textures.entry(k.clone()).or_insert(0);
                *e = (*e).max(t);
            }
        }
        (packs, textures)
    };
    let records = |out: &Path| -> Vec<cache::Recorded> {
        cache::manifests(out)
            .iter()
            .flat_map(|m| cache::manifest_records(m))
            .collect()
    };
    let mut done = Evicted::default();
    // Within both limits (the usual case), a build pays one listing of each folder: the
    // manifests are read only when something must go.
    let pack_files = files(out, cache::is_pack_name);
    let entry_files = files(&texcache::dir_of(out), texcache::is_entry_name);
    let total = |f: &[(PathBuf, u64, i64)]| f.iter().map(|(_, b, _)| *b).sum::<u64>();
    done.pack_bytes = total(&pack_files);
    done.texture_bytes = total(&entry_files);
    if !pack_limit.allows(done.pack_bytes) {
        let (pack_use, _) = last_use(&records(out));
        let packs: Vec<CacheFile> = pack_files
            .into_iter()
            .map(|(path, bytes, _)| {
                let name = file_name(&path);
                CacheFile {
                    last_used_ns: pack_use.get(&name).copied().unwrap_or(0),
                    keep: keep.contains(&name),
                    path,
                    bytes,
                }
            })
            .collect();
        let victims = cache::lru_victims(&packs, pack_limit);
        done.packs = cache::remove_files(victims.iter().copied());
        let gone: BTreeSet<String> = victims
            .iter()
            .filter(|f| !f.path.exists())
            .map(|f| file_name(&f.path))
            .collect();
        if !gone.is_empty() {
            for m in cache::manifests(out) {
                let _ = cache::rewrite_manifest(&m, &|r| !gone.contains(&r.record.pack));
            }
        }
        done.pack_bytes -= done.packs.bytes;
    }
    if texture_limit.allows(done.texture_bytes) {
        return done;
    }
    let left = records(out);
    let (_, texture_use) = last_use(&left);
    // The entries the build used, and those its packs were cooked from.
    let mut keep: BTreeSet<String> = keep_textures.iter().map(|k| cache::hex(k)).collect();
    for r in left
        .iter()
        .filter(|r| keep_packs_names.contains(&r.record.pack))
    {
        keep.extend(r.record.textures.iter().cloned());
    }
    let entries: Vec<CacheFile> = entry_files
        .into_iter()
        .map(|(path, bytes, mtime)| {
            let key = file_name(&path).trim_end_matches(".tex").to_string();
            CacheFile {
                last_used_ns: mtime.max(texture_use.get(&key).copied().unwrap_or(0)),
                keep: keep.contains(&key),
                path,
                bytes,
            }
        })
        .collect();
    done.textures = cache::remove_files(cache::lru_victims(&entries, texture_limit));
    done.texture_bytes -= done.textures.bytes;
    done
}
