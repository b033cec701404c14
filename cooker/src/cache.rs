//! The [`Hash`](crate::Stage::Hash) and [`Write`](crate::Stage::Write) stages of the cooker: the
//! cache key and the pack file, through one [`Entry`] per cook (open, decide, commit).
//!
//! # The key
//!
//! [`key`] is a blake3 hash over, in this order and each length-prefixed: a domain string,
//! [`FORMAT_VERSION`](shadelab_format::FORMAT_VERSION), the cooker's `CARGO_PKG_VERSION`, the
//! settings ([`Settings::to_bytes`]; for a document without images, which no texture setting
//! can change, the default texture settings' bytes whatever they are, see
//! [`Settings::without_textures`] and [`collada::may_have_images`]), the `.dae` file name and the blake3 hash of its bytes,
//! then for every file the document references ([`crate::collada::referenced_files`]), sorted
//! by its path relative to the `.dae`'s folder, that path and the blake3 hash of its bytes, or
//! a "missing" marker. (Hashing each file's digest rather than its bytes lets the document be
//! hashed once, in parallel with the scan for references, and gives the manifest its
//! per-input hashes for free.)
//! Anything the pack depends on is in the key; nothing else is (not the folder the project
//! lives in, not the time, not the thread count).
//!
//! # The cache folder
//!
//! A scene cooks to `<out>/<stem>-<first 16 hex digits of the key>.pack`. Packs are written
//! atomically ([`write_atomic`]): a temporary file with a unique name in the same folder, held
//! under an exclusive advisory lock while it is written, fsync, rename; so a crash or a second
//! cooker running at the same time never leaves a partial pack under a pack's name. A writer
//! killed during the write leaves its temporary file behind, unlocked: the next build of that
//! folder removes such orphans before it cooks ([`remove_orphans`]), and keeps those whose
//! writer still holds the lock (process ids are not used: they are reused, and folders shared).
//!
//! Next to the packs, `<stem>.manifest.json` remembers, per source file (by canonical path,
//! since two folders may hold scenes of the same stem) and cache variant
//! ([`Settings::variant`]: BC or RGBA8 textures), the key, pack name and per-input hashes of its
//! last cook, and the stats (size, modification time in ns, inode: [`Stat`]) of every input,
//! taken before it was read, and of the pack, taken from the written handle. The manifest is
//! written atomically after the pack is renamed into place, so a kill leaves either the old
//! record or the new one; a record's pack stat describes the bytes that record's cook wrote, and
//! a pack replaced since (another cooker, an editor) has another inode or mtime.
//!
//! # The no-op build
//!
//! [`Entry::open_with`] keys a source from its record where the stats allow: an input whose
//! stat is the recorded one keeps its recorded hash; one whose stat changed is rehashed (same
//! content: not cooked again, and the new stat recorded; other content: a new key). A stat
//! whose mtime lies within [`RACY_NS`] of the moment it was taken is not trusted (a second write
//! in the same tick of the file system's clock would not show). The document's URIs are
//! resolved again (which file a URI names can depend on which files exist) and must name the
//! recorded files; when the document itself changed, or there is no usable record, the key is
//! computed from scratch as above. [`Entry::decide`] then trusts a pack whose stat is the one
//! recorded when it was written (and whose header is valid), and runs the player's checks on any
//! other ([`verify_pack`]: content hash, structure, references, ranges): an intact one is up to
//! date and its stat recorded, one that fails is cooked again, with a line that says why
//! (`pack s-….pack changed since it was written (mtime), and fails its check: …`). `--verify`
//! rehashes every input and checks every pack whatever the stats say.
//!
//! What the stats cannot see: an edit in place that keeps the size and puts the mtime back
//! (inode and size unchanged) is trusted by a plain build; `--verify` catches it. The ctime,
//! which no user can set back, is not compared: a copy of the cache or a `chmod` would make
//! every pack look changed.
//!
//! Cost: a no-op build of a scene is a read of its manifest and one `stat` per input and pack,
//! instead of a blake3 pass over every input (see docs/BENCHMARKS.md). The manifest also serves
//! the log: it lets [`Entry::decide`] say *which* input changed, and lets the cooker remove the
//! pack that a re-cook replaces (the previous pack of the same source, unless another source's
//! entry names it). Packs of other sources are never touched. A lost or damaged manifest costs a
//! less precise log line, a full hash and a verification of the pack, and one stale pack, never
//! a wrong pack: the key alone decides whether to cook.

use crate::collada;
use crate::settings::Settings;
use serde_json::{json, Map, Value};
use std::fmt;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// Domain separation for the key, so no other blake3 use can collide with it. Its version is
/// the cook's recipe: it goes up whenever the same inputs and settings cook to a different
/// pack within one cooker version (v2: lights without falloff keep radius 0 instead of the
/// scene's diagonal; v3: materials record their features, pack format version 2; v4: vertex colours and alpha
/// test, pack format version 3; v5: the vertex cache optimiser is a setting, FIFO by default,
/// and the table one's linearity guard is per chunk), so packs
/// cooked the old way are re-cooked, not reused.
pub const DOMAIN: &str = "shadelab cooker cache key v5";

/// One input of a cook and the hash of its bytes (`None`: missing or unreadable).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Input {
    /// Path relative to the `.dae`'s folder, `/`-separated (the `.dae` itself: its file name).
    pub name: String,
    pub hash: Option<[u8; 32]>,
}

/// A cache key and what went into it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Key {
    pub hash: [u8; 32],
    /// The `.dae` first, then the referenced files sorted by name.
    pub inputs: Vec<Input>,
    pub settings: Vec<u8>,
}

impl Key {
    /// All 64 hex digits.
    pub fn hex(&self) -> String {
        hex(&self.hash)
    }

    /// The first 16 hex digits, as in pack file names.
    pub fn short(&self) -> String {
        self.hex()[..16].to_string()
    }
}

/// Lower-case hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// `p` with `.` and `a/..` removed lexically (no file system access, so it works for missing
/// files too).
pub fn lexical(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir
                if matches!(out.components().next_back(), Some(Component::Normal(_))) =>
            {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}

/// `file`'s path relative to `dir`, `/`-separated, when it lies below `dir` (compared
/// lexically, however either is spelled); otherwise its full path. This is how the key, the
/// manifest and the warnings name files, so they do not depend on where the project lives.
pub fn name_relative_to(dir: &Path, file: &Path) -> String {
    let (dir, file) = (lexical(dir), lexical(file));
    let rel = file.strip_prefix(&dir).unwrap_or(&file);
    rel.components()
        .map(|c| c.as_os_str().to_string_lossy())
        .collect::<Vec<_>>()
        .join("/")
}

/// What `stat` says of a file: enough to see that it changed without reading it. Recorded for
/// every input and pack in the manifest (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stat {
    pub size: u64,
    /// Modification time, nanoseconds since the Unix epoch.
    pub mtime_ns: i64,
    /// Inode number (0 where the platform has none).
    pub inode: u64,
}

/// An input whose modification time is this close to (or after) the moment its stat was taken
/// is not trusted from its stat: a write in the same tick of the file system's clock (up to 2 s
/// on FAT, a few ms elsewhere) would leave the stat unchanged ("racy git").
pub const RACY_NS: i64 = 2_000_000_000;

impl Stat {
    pub fn of(meta: &std::fs::Metadata) -> Stat {
        let mtime_ns =
            meta.modified()
                .ok()
                .map_or(0, |t| match t.duration_since(std::time::UNIX_EPOCH) {
                    Ok(d) => i64::try_from(d.as_nanos()).unwrap_or(i64::MAX),
                    Err(e) => i64::try_from(e.duration().as_nanos()).map_or(i64::MIN, |n| -n),
                });
        #[cfg(unix)]
        let inode = std::os::unix::fs::MetadataExt::ino(meta);
        #[cfg(not(unix))]
        let inode = 0;
        Stat {
            size: meta.len(),
            mtime_ns,
            inode,
        }
    }

    /// The stat of a regular file at `path`; None when it is missing or not a file.
    pub fn of_path(path: &Path) -> Option<Stat> {
        std::fs::metadata(path)
            .ok()
            .filter(|m| m.is_file())
            .map(|m| Stat::of(&m))
    }

    /// Whether the stat cannot vouch for the content, having been taken at `at_ns` (see
    /// [`RACY_NS`]).
    pub fn racy(&self, at_ns: i64) -> bool {
        self.mtime_ns >= at_ns.saturating_sub(RACY_NS)
    }

    /// The fields that differ from `other`'s, for the log (`mtime, inode`).
    pub fn differences(&self, other: &Stat) -> String {
        let mut out = Vec::new();
        if self.size != other.size {
            out.push("size");
        }
        if self.mtime_ns != other.mtime_ns {
            out.push("mtime");
        }
        if self.inode != other.inode {
            out.push("inode");
        }
        out.join(", ")
    }

    fn to_json(self) -> Value {
        json!({ "size": self.size, "mtime_ns": self.mtime_ns, "inode": self.inode })
    }

    fn from_json(v: &Value) -> Option<Stat> {
        Some(Stat {
            size: v.get("size")?.as_u64()?,
            mtime_ns: v.get("mtime_ns")?.as_i64()?,
            inode: v.get("inode")?.as_u64()?,
        })
    }
}

/// Now, in nanoseconds since the Unix epoch (the clock stats are compared with).
pub fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// The hash of a regular file and its stat, taken before it is read (so a write during the read
/// leaves a stat that no longer matches, never the reverse). None for both when it is missing,
/// unreadable or not a regular file.
fn hash_file(path: &Path) -> (Option<[u8; 32]>, Option<Stat>) {
    // Checked before opening: opening a FIFO blocks until someone writes to it.
    if !std::fs::metadata(path).is_ok_and(|m| m.is_file()) {
        return (None, None);
    }
    let Ok(file) = std::fs::File::open(path) else {
        return (None, None);
    };
    let Ok(meta) = file.metadata() else {
        return (None, None);
    };
    let mut h = blake3::Hasher::new();
    match h.update_reader(file) {
        Ok(_) => (Some(*h.finalize().as_bytes()), Some(Stat::of(&meta))),
        Err(_) => (None, None),
    }
}

/// A key and what the cache records beside it for the next build's stat comparison.
#[derive(Debug, Clone)]
pub struct Scanned {
    pub key: Key,
    /// The document may hold images: the settings are part of the key.
    pub textured: bool,
    /// The document's file URIs ([`collada::referenced_uris`]).
    pub uris: Vec<String>,
    /// Per input, as in `key.inputs`: the path it was read from, and its stat before it was
    /// read (None when missing).
    pub files: Vec<(PathBuf, Option<Stat>)>,
}

/// The cache key of a `.dae` whose bytes are `bytes` (see the module doc).
pub fn key(dae: &Path, bytes: &[u8], settings: &Settings) -> Key {
    scan(dae, bytes, None, settings).key
}

/// [`key`], and what the record of the cook keeps; `dae_stat` is the document's stat, taken
/// before `bytes` were read.
pub fn scan(dae: &Path, bytes: &[u8], dae_stat: Option<Stat>, settings: &Settings) -> Scanned {
    use rayon::prelude::*;
    let dir = dae.parent().unwrap_or(Path::new(""));
    // The two costs of a full key, side by side: hashing the document, and finding and
    // hashing the files it references.
    let (dae_hash, (mut refs, uris, textured)) = rayon::join(
        || shadelab_format::hash_bytes(bytes),
        || {
            let (uris, textured): (Vec<String>, bool) = match collada::text::decode(dae, bytes) {
                Ok(text) => (
                    collada::referenced_uris(&text),
                    collada::may_have_images(&text),
                ),
                // Not text: the cook fails anyway, and the key covers the bytes.
                Err(_) => (Vec::new(), true),
            };
            let referenced = collada::resolve_references(dae, &uris);
            let refs = referenced
                .par_iter()
                .map(|p| {
                    let (hash, stat) = hash_file(p);
                    (
                        Input {
                            name: name_relative_to(dir, p),
                            hash,
                        },
                        (p.clone(), stat),
                    )
                })
                .collect::<Vec<_>>();
            let textured = textured || !refs.is_empty();
            (refs, uris, textured)
        },
    );
    refs.sort_by(|a, b| a.0.name.cmp(&b.0.name));
    refs.dedup_by(|a, b| a.0.name == b.0.name);
    let (inputs, files): (Vec<Input>, Vec<(PathBuf, Option<Stat>)>) = refs.into_iter().unzip();
    let mut all_files = vec![(dae.to_path_buf(), dae_stat)];
    all_files.extend(files);
    Scanned {
        key: compose(dae, dae_hash, inputs, textured, settings),
        textured,
        uris,
        files: all_files,
    }
}

/// The key from its parts: the document's hash, its references' names and hashes (sorted by
/// name), whether it may hold images.
fn compose(
    dae: &Path,
    dae_hash: [u8; 32],
    refs: Vec<Input>,
    textured: bool,
    settings: &Settings,
) -> Key {
    // The texture settings only change textures: a document without images keys with their
    // defaults whatever they are, so that no texture option re-cooks it (and its key is the
    // one a default cook always gave it).
    let settings = if textured {
        settings.to_bytes()
    } else {
        settings.without_textures().to_bytes()
    };
    let dae_name = dae
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut h = blake3::Hasher::new();
    let field = |h: &mut blake3::Hasher, b: &[u8]| {
        h.update(&(b.len() as u64).to_le_bytes());
        h.update(b);
    };
    field(&mut h, DOMAIN.as_bytes());
    field(&mut h, &shadelab_format::FORMAT_VERSION.to_le_bytes());
    field(&mut h, env!("CARGO_PKG_VERSION").as_bytes());
    field(&mut h, &settings);
    field(&mut h, dae_name.as_bytes());
    field(&mut h, &dae_hash);
    h.update(&(refs.len() as u64).to_le_bytes());
    for r in &refs {
        field(&mut h, r.name.as_bytes());
        match &r.hash {
            Some(x) => {
                h.update(&[1]);
                h.update(x);
            }
            None => {
                h.update(&[0]);
                h.update(b"missing");
            }
        }
    }
    let mut inputs = vec![Input {
        name: dae_name,
        hash: Some(dae_hash),
    }];
    inputs.extend(refs);
    Key {
        hash: *h.finalize().as_bytes(),
        inputs,
        settings,
    }
}

/// Files at least this big are read by several threads at once ([`read_file`]).
const PARALLEL_READ: usize = 8 << 20;

/// Reads a whole file, big ones in parallel 4 MiB pieces: most of a no-op build of a large
/// scene is moving its bytes from the page cache into memory, which one core does at a fraction
/// of the memory bandwidth. The result is the same as [`std::fs::read`]'s.
pub fn read_file(path: &Path) -> std::io::Result<Vec<u8>> {
    #[cfg(unix)]
    {
        use rayon::prelude::*;
        use std::os::unix::fs::FileExt;
        let file = std::fs::File::open(path)?;
        let len = file.metadata()?.len();
        if let Ok(len) = usize::try_from(len) {
            if len >= PARALLEL_READ {
                let mut bytes = vec![0u8; len];
                bytes
                    .par_chunks_mut(4 << 20)
                    .enumerate()
                    .try_for_each(|(i, chunk)| file.read_exact_at(chunk, (i as u64) << 22))?;
                // The file may have grown since its length was taken: read the rest too.
                let mut rest = Vec::new();
                let mut tail = &file;
                std::io::Seek::seek(&mut tail, std::io::SeekFrom::Start(len as u64))?;
                tail.read_to_end(&mut rest)?;
                bytes.extend_from_slice(&rest);
                return Ok(bytes);
            }
        }
    }
    std::fs::read(path)
}

/// Files smaller than this are hashed from a plain read, bigger ones from a memory map.
const MAP_AT: u64 = 1 << 20;

/// The cache key of a `.dae` on disk, without copying its bytes: a no-op build of a large
/// scene costs one pass of blake3 over the page cache, not a read into fresh memory.
///
/// The map is read-only and lives only while the key is computed. A file truncated by another
/// process during those milliseconds would make the reads past its new end fault (SIGBUS), as
/// with any memory-mapped reader (ripgrep maps files the same way); writers that replace files
/// by renaming, as editors and exporters do, are safe. The cook of a large file reads through a
/// map too ([`Entry::input`]), and writes nothing when the file's stat moved meanwhile.
pub fn key_of_file(dae: &Path, settings: &Settings) -> std::io::Result<Key> {
    Ok(scan_file(dae, settings)?.key)
}

/// [`key_of_file`] with the record's parts ([`scan`]).
pub fn scan_file(dae: &Path, settings: &Settings) -> std::io::Result<Scanned> {
    let file = std::fs::File::open(dae)?;
    let meta = file.metadata()?;
    let stat = Some(Stat::of(&meta));
    if meta.len() < MAP_AT {
        drop(file);
        return Ok(scan(dae, &std::fs::read(dae)?, stat, settings));
    }
    // SAFETY: the map is only read, by this function, while `file` is open; mapping a regular
    // file read-only is sound as long as no one truncates it meanwhile (see above: the accepted
    // risk of every mapped reader, limited here to the hashing of one file).
    let map = unsafe { memmap2::Mmap::map(&file)? };
    Ok(scan(dae, &map, stat, settings))
}

/// The blake3 hash of a file, through a memory map for big ones (as [`key_of_file`] reads).
fn hash_mapped(path: &Path) -> std::io::Result<[u8; 32]> {
    let file = std::fs::File::open(path)?;
    if file.metadata()?.len() < MAP_AT {
        return Ok(shadelab_format::hash_bytes(&std::fs::read(path)?));
    }
    // SAFETY: as in `scan_file`: read-only, only while `file` is open, only hashed.
    let map = unsafe { memmap2::Mmap::map(&file)? };
    Ok(shadelab_format::hash_bytes(&map))
}

/// The file stem of a `.dae` (`scene` for `scene.DAE`).
pub fn stem(dae: &Path) -> String {
    dae.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into())
}

/// `<out>/<stem>-<key16>.pack`.
pub fn pack_path(out: &Path, dae: &Path, key: &Key) -> PathBuf {
    out.join(format!("{}-{}.pack", stem(dae), key.short()))
}

/// What is at a pack's path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PackState {
    Missing,
    /// Present, but its header is not a valid header of this format version (magic, version,
    /// reserved bytes), or its length disagrees with the header.
    Damaged,
    Valid,
}

/// Checks a pack's header (magic, version, archive length against the file's) without
/// reading the archive.
pub fn pack_state(path: &Path) -> PackState {
    let Ok(mut f) = std::fs::File::open(path) else {
        return PackState::Missing;
    };
    let Ok(len) = f.metadata().map(|m| m.len()) else {
        return PackState::Damaged;
    };
    let mut header = [0u8; shadelab_format::HEADER_LEN];
    if f.read_exact(&mut header).is_err() {
        return PackState::Damaged;
    }
    let version = u32::from_le_bytes([header[8], header[9], header[10], header[11]]);
    let mut archive_len = [0u8; 8];
    archive_len.copy_from_slice(&header[16..24]);
    let archive_len = u64::from_le_bytes(archive_len);
    let reserved_zero = shadelab_format::RESERVED
        .iter()
        .all(|&(start, end)| header[start..end].iter().all(|&b| b == 0));
    let ok = header[..8] == shadelab_format::MAGIC
        && version == shadelab_format::FORMAT_VERSION
        && reserved_zero
        && archive_len.checked_add(shadelab_format::HEADER_LEN as u64) == Some(len);
    if ok {
        PackState::Valid
    } else {
        PackState::Damaged
    }
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Whether two handles name the same file (device and inode; always true where the platform
/// has neither).
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        a.dev() == b.dev() && a.ino() == b.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (a, b);
        true
    }
}

/// Creates a temporary file for `name` in `dir` and takes an exclusive advisory lock on it,
/// held until the returned file is closed: [`remove_orphans`] removes only temporary files
/// whose lock it can take, that is whose writer is gone. Between the creation and the lock a
/// cleaner may take the lock and remove the file; the writer sees that (its path no longer
/// names its file) and starts again under another name.
fn locked_temp(dir: &Path, name: &str) -> std::io::Result<(PathBuf, std::fs::File)> {
    let mut last = None;
    for _ in 0..8 {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let tmp = dir.join(format!(
            ".{name}.{}-{}-{nanos:08x}.tmp",
            std::process::id(),
            TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        // Readable too: a streamed pack is mapped back for its checks before the rename.
        let f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.lock()?;
        match (f.metadata(), std::fs::metadata(&tmp)) {
            (Ok(a), Ok(b)) if same_file(&a, &b) => return Ok((tmp, f)),
            _ => last = Some(tmp),
        }
    }
    Err(std::io::Error::other(format!(
        "{}: temporary files keep disappearing (another process removes them)",
        last.unwrap_or_default().display()
    )))
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder (named from the
/// target, the process id, a counter and the clock, so concurrent writers never share one, and
/// locked while it is written, so that [`remove_orphans`] leaves it alone), fsync, rename over
/// `path`. On any error the temporary file is removed. Returns the stat of the file written
/// (taken from the written handle, so it describes these bytes even if another writer replaces
/// the file meanwhile).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<Stat> {
    write_atomic_with(path, |f| write_with_writeback(f, bytes), |e| e).map(|(stat, ())| stat)
}

/// [`write_atomic`] of whatever `fill` writes into the temporary file (from its start; it may
/// seek), which it may also refuse: then nothing is renamed, the temporary file is removed, and
/// its error is returned. `io` turns the I/O errors of the steps around it into `E`. Returns the
/// stat of the file written and what `fill` returned.
pub fn write_atomic_with<T, E>(
    path: &Path,
    fill: impl FnOnce(&mut std::fs::File) -> Result<T, E>,
    io: impl Fn(std::io::Error) -> E,
) -> Result<(Stat, T), E> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(&io)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (tmp, mut f) = locked_temp(dir, &name).map_err(&io)?;
    let result = (|| {
        let filled = fill(&mut f)?;
        f.sync_all().map_err(&io)?;
        let stat = Stat::of(&f.metadata().map_err(&io)?);
        // Renamed while still open and locked: the lock goes with the file, which is no longer
        // a temporary one.
        std::fs::rename(&tmp, path).map_err(&io)?;
        Ok((stat, filled))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    } else {
        // Make the rename itself durable (best effort: not every platform can open a folder).
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    drop(f);
    result
}

/// A file written front to back (with seeks allowed), each 8 MiB written starting its
/// writeback to the disk at once (`sync_file_range` on Linux, which does not wait): the fsync
/// after a large write then waits for its last pieces only.
pub struct Writeback<'f> {
    file: &'f mut std::fs::File,
    /// Where the next write goes, and the start of the range not yet sent to the disk.
    at: u64,
    pending: u64,
    /// The kill tests' hook ([`write_stall_ms`]): the first write stops half way, then pauses.
    stall: Option<u64>,
}

impl<'f> Writeback<'f> {
    pub const PIECE: u64 = 8 << 20;

    pub fn new(file: &'f mut std::fs::File) -> Self {
        Writeback {
            file,
            at: 0,
            pending: 0,
            stall: write_stall_ms(),
        }
    }

    /// Starts the writeback of `[pending, at)`.
    fn send(&mut self) {
        #[cfg(target_os = "linux")]
        if self.at > self.pending {
            use std::os::fd::AsRawFd;
            // SAFETY: a plain syscall on an open descriptor, with a range inside the file;
            // its failure only means the fsync after it has more to do.
            unsafe {
                libc::sync_file_range(
                    self.file.as_raw_fd(),
                    self.pending as libc::off64_t,
                    (self.at - self.pending) as libc::off64_t,
                    libc::SYNC_FILE_RANGE_WRITE,
                );
            }
        }
        self.pending = self.at;
    }
}

impl Write for Writeback<'_> {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        // At most up to the end of the current piece, so that its writeback starts before the
        // rest is copied.
        let room = (self.pending + Self::PIECE).saturating_sub(self.at).max(1);
        let mut len = bytes.len().min(room as usize);
        let stall = self.stall.take();
        if stall.is_some() {
            len = len.div_ceil(2);
        }
        let n = self.file.write(&bytes[..len])?;
        self.at += n as u64;
        if self.at >= self.pending + Self::PIECE {
            self.send();
        }
        if let Some(ms) = stall {
            std::thread::sleep(std::time::Duration::from_millis(ms));
        }
        Ok(n)
    }

    /// Flushes, and starts the writeback of what is not yet sent.
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()?;
        self.send();
        Ok(())
    }
}

impl std::io::Seek for Writeback<'_> {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        self.send();
        self.at = self.file.seek(to)?;
        self.pending = self.at;
        Ok(self.at)
    }
}

/// Writes `bytes` to `f` through a [`Writeback`] (pieces sent to the disk as they are
/// written), so that the `fsync` after it waits for the last pieces only, not for a whole
/// pack's worth of writeback that began there.
fn write_with_writeback(f: &mut std::fs::File, bytes: &[u8]) -> std::io::Result<()> {
    let mut w = Writeback::new(f);
    w.write_all(bytes)?;
    w.flush()
}

/// `SHADELAB_COOKER_WRITE_STALL_MS`: a test hook that makes each [`Writeback`] (every
/// [`write_atomic`], and the streamed packs) stop half way through its first write for that
/// long, so that tests can kill a cooker in the middle of one.
fn write_stall_ms() -> Option<u64> {
    std::env::var("SHADELAB_COOKER_WRITE_STALL_MS")
        .ok()?
        .parse()
        .ok()
}

/// Whether `name` is one of [`write_atomic`]'s temporary files: `.TARGET.PID-N-NANOS.tmp`.
pub fn is_temp_name(name: &str) -> bool {
    let Some(inner) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")) else {
        return false;
    };
    let Some((target, tag)) = inner.rsplit_once('.') else {
        return false;
    };
    let parts: Vec<&str> = tag.split('-').collect();
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    !target.is_empty()
        && parts.len() == 3
        && digits(parts[0])
        && digits(parts[1])
        && parts[2].len() == 8
        && parts[2].bytes().all(|b| b.is_ascii_hexdigit())
}

/// What [`remove_orphans`] removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Orphans {
    pub files: u64,
    pub bytes: u64,
}

/// Removes the temporary files of [`write_atomic`] in `dir` whose writer is gone (killed
/// during the write): those whose advisory lock can be taken. A file whose writer is alive is
/// locked and kept, whatever its process id (ids are reused, and other machines share folders).
/// Errors (a folder that cannot be read, a file that cannot be removed) leave files in place.
pub fn remove_orphans(dir: &Path) -> Orphans {
    let mut removed = Orphans::default();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return removed;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        if !name.to_str().is_some_and(is_temp_name) {
            continue;
        }
        let path = e.path();
        // Not a regular file (or a link to one): not ours. Checked before opening (a FIFO).
        if !e.file_type().is_ok_and(|t| t.is_file()) {
            continue;
        }
        let Ok(f) = std::fs::File::open(&path) else {
            continue;
        };
        if f.try_lock().is_err() {
            continue; // a live writer holds it (or locks are not available: keep it)
        }
        // Locked by us now: still the file of that name (not renamed into a pack since)?
        let (Ok(held), Ok(named)) = (f.metadata(), std::fs::symlink_metadata(&path)) else {
            continue;
        };
        if same_file(&held, &named) && std::fs::remove_file(&path).is_ok() {
            removed.files += 1;
            removed.bytes += held.len();
        }
    }
    removed
}

/// What the manifest remembers of a source's last cook.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Record {
    pub key: String,
    pub pack: String,
    pub format_version: u32,
    pub cooker_version: String,
    pub settings: String,
    /// (name, hex hash or `None` for missing), the `.dae` first.
    pub inputs: Vec<(String, Option<String>)>,
    /// What a later build compares instead of hashing (None in manifests of older cookers, or
    /// for paths that are not UTF-8): then it hashes everything, and verifies the pack once.
    pub stats: Option<Stats>,
    /// The texture cache entries (hex keys, [`crate::texcache`]) the pack was cooked from:
    /// `cooker clean` keeps those of current packs, and eviction counts their last use.
    pub textures: Vec<String>,
    /// When a build last needed the pack (ns since the epoch; None in older manifests), to
    /// [`LAST_USE_RESOLUTION_NS`]: least-recently-used eviction orders by it.
    pub last_used_ns: Option<i64>,
}

/// A no-op build records a pack's last use only when the recorded one is older than this (one
/// hour): builds in a row write nothing, and eviction orders packs by the hour they were last
/// needed.
pub const LAST_USE_RESOLUTION_NS: i64 = 3_600_000_000_000;

/// The stat part of a [`Record`] (see the module doc).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stats {
    /// The document may hold images (the settings are in the key).
    pub textured: bool,
    /// The document's file URIs, resolved again by a build that does not read the document.
    pub uris: Vec<String>,
    /// The clock when the stats were taken (ns since the epoch), for [`Stat::racy`].
    pub at_ns: i64,
    /// Per input, in the order of `inputs`: the path it was read from and its stat (None:
    /// missing).
    pub files: Vec<(String, Option<Stat>)>,
    /// The pack's stat as written (or as last verified).
    pub pack: Stat,
}

fn unhex(s: &str) -> Option<[u8; 32]> {
    if s.len() != 64 || !s.is_ascii() {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, b) in out.iter_mut().enumerate() {
        *b = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(out)
}

impl Record {
    fn new(
        scanned: &Scanned,
        pack: &Path,
        pack_stat: Option<Stat>,
        at_ns: i64,
        textures: &[String],
    ) -> Record {
        let key = &scanned.key;
        let files: Option<Vec<(String, Option<Stat>)>> = scanned
            .files
            .iter()
            .map(|(p, st)| p.to_str().map(|p| (p.to_string(), *st)))
            .collect();
        let stats = match (files, pack_stat) {
            (Some(files), Some(pack)) if files.len() == key.inputs.len() => Some(Stats {
                textured: scanned.textured,
                uris: scanned.uris.clone(),
                at_ns,
                files,
                pack,
            }),
            _ => None,
        };
        Record {
            key: key.hex(),
            pack: pack
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            format_version: shadelab_format::FORMAT_VERSION,
            cooker_version: env!("CARGO_PKG_VERSION").into(),
            settings: hex(&key.settings),
            inputs: key
                .inputs
                .iter()
                .map(|i| (i.name.clone(), i.hash.map(|h| hex(&h))))
                .collect(),
            stats,
            textures: textures.to_vec(),
            last_used_ns: Some(at_ns),
        }
    }

    fn to_json(&self) -> Value {
        let inputs: Vec<Value> = self
            .inputs
            .iter()
            .enumerate()
            .map(|(k, (n, h))| {
                let mut v = json!({ "path": n, "hash": h });
                if let Some((file, stat)) = self.stats.as_ref().and_then(|s| s.files.get(k)) {
                    v["file"] = json!(file);
                    v["stat"] = stat.map_or(Value::Null, Stat::to_json);
                }
                v
            })
            .collect();
        let mut v = json!({
            "key": self.key,
            "pack": self.pack,
            "format_version": self.format_version,
            "cooker_version": self.cooker_version,
            "settings": self.settings,
            "inputs": inputs,
        });
        if !self.textures.is_empty() {
            v["textures"] = json!(self.textures);
        }
        if let Some(t) = self.last_used_ns {
            v["last_used_ns"] = json!(t);
        }
        if let Some(s) = &self.stats {
            v["textured"] = json!(s.textured);
            v["uris"] = json!(s.uris);
            v["stats_at_ns"] = json!(s.at_ns);
            v["pack_stat"] = s.pack.to_json();
        }
        v
    }

    fn from_json(v: &Value) -> Option<Record> {
        let s = |k: &str| v.get(k)?.as_str().map(str::to_string);
        let list = v.get("inputs")?.as_array()?;
        let inputs = list
            .iter()
            .map(|i| {
                let name = i.get("path")?.as_str()?.to_string();
                let hash = i.get("hash").and_then(Value::as_str).map(str::to_string);
                Some((name, hash))
            })
            .collect::<Option<Vec<_>>>()?;
        let stats = (|| {
            let files = list
                .iter()
                .map(|i| {
                    let file = i.get("file")?.as_str()?.to_string();
                    let stat = i.get("stat")?;
                    let stat = if stat.is_null() {
                        None
                    } else {
                        Some(Stat::from_json(stat)?)
                    };
                    Some((file, stat))
                })
                .collect::<Option<Vec<_>>>()?;
            let uris = v
                .get("uris")?
                .as_array()?
                .iter()
                .map(|u| u.as_str().map(str::to_string))
                .collect::<Option<Vec<_>>>()?;
            Some(Stats {
                textured: v.get("textured")?.as_bool()?,
                uris,
                at_ns: v.get("stats_at_ns")?.as_i64()?,
                files,
                pack: Stat::from_json(v.get("pack_stat")?)?,
            })
        })();
        Some(Record {
            key: s("key")?,
            pack: s("pack")?,
            format_version: u32::try_from(v.get("format_version")?.as_u64()?).ok()?,
            cooker_version: s("cooker_version")?,
            settings: s("settings")?,
            inputs,
            stats,
            textures: v
                .get("textures")
                .and_then(Value::as_array)
                .map(|a| {
                    a.iter()
                        .filter_map(|t| t.as_str().map(str::to_string))
                        .collect()
                })
                .unwrap_or_default(),
            last_used_ns: v.get("last_used_ns").and_then(Value::as_i64),
        })
    }
}

/// `<out>/<stem>.manifest.json`.
pub fn manifest_path(out: &Path, dae: &Path) -> PathBuf {
    out.join(format!("{}.manifest.json", stem(dae)))
}

/// The manifest's name for a source: its canonical path where it has one.
fn source_id(dae: &Path) -> String {
    std::fs::canonicalize(dae)
        .unwrap_or_else(|_| dae.to_path_buf())
        .to_string_lossy()
        .into_owned()
}

fn read_manifest(path: &Path) -> Map<String, Value> {
    std::fs::read(path)
        .ok()
        .and_then(|b| serde_json::from_slice::<Value>(&b).ok())
        .and_then(|v| v.get("scenes")?.as_object().cloned())
        .unwrap_or_default()
}

/// The manifest's name for a source's variant: [`source_id`], followed by ` [VARIANT]` for a
/// variant other than the default ([`Settings::variant`]).
fn record_id(dae: &Path, settings: &Settings) -> String {
    match settings.variant() {
        None => source_id(dae),
        Some(v) => format!("{} [{v}]", source_id(dae)),
    }
}

/// The last cook of `dae` with the variant of `settings` recorded in `out`, else (to explain a
/// first cook of a variant) the last cook of its default variant.
fn previous(out: &Path, dae: &Path, settings: &Settings) -> Option<Record> {
    let scenes = read_manifest(&manifest_path(out, dae));
    scenes
        .get(&record_id(dae, settings))
        .or_else(|| scenes.get(&source_id(dae)))
        .and_then(Record::from_json)
}

/// The last cook of `dae` with exactly the variant of `settings`.
fn previous_exact(out: &Path, dae: &Path, settings: &Settings) -> Option<Record> {
    read_manifest(&manifest_path(out, dae))
        .get(&record_id(dae, settings))
        .and_then(Record::from_json)
}

/// Serialises read-modify-write of manifests within this process (scenes of the same stem can
/// cook at the same time). Across processes the last writer wins, which loses at most a log
/// detail and the stats of one cook (the next build then hashes and verifies once more).
static MANIFEST_LOCK: Mutex<()> = Mutex::new(());

/// Records a cook (or a verification) in the manifest and removes the pack it replaces, the
/// previous pack of the same source and variant (see the module doc). Errors here are returned
/// for the log; the pack itself is already in place.
fn record(out: &Path, dae: &Path, settings: &Settings, new: Record) -> std::io::Result<()> {
    let _guard = MANIFEST_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let path = manifest_path(out, dae);
    let mut scenes = read_manifest(&path);
    let id = record_id(dae, settings);
    let old = scenes.get(&id).and_then(Record::from_json);
    scenes.insert(id.clone(), new.to_json());
    if let Some(old) = old {
        let still_named = scenes
            .iter()
            .any(|(k, v)| *k != id && v.get("pack").and_then(Value::as_str) == Some(&old.pack));
        let stale = out.join(&old.pack);
        if old.pack != new.pack && !still_named && !old.pack.contains(['/', '\\']) {
            let _ = std::fs::remove_file(stale);
        }
    }
    let text = serde_json::to_string_pretty(&json!({ "version": 1, "scenes": scenes }))
        .map_err(std::io::Error::other)?;
    write_atomic(&path, text.as_bytes()).map(|_| ())
}

/// Everything the player checks on a pack when it opens it: the header, the content hash, the
/// structure, the references and the ranges. The error says what failed.
pub fn verify_pack(path: &Path) -> Result<(), String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    // SAFETY: read-only, only while `file` is open, only read by the checks below (the same
    // accepted risk as `key_of_file`: a truncation meanwhile would fault).
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| e.to_string())?;
    shadelab_format::verify_hash(&map).map_err(|e| e.to_string())?;
    shadelab_format::check_pack_bytes(&map)
}

/// One cook's way through the cache: [`Entry::open_with`] keys the source (from the recorded
/// stats where they still hold), [`Entry::decide`] says whether to cook and why,
/// [`Entry::read`] or [`Entry::input`] gives the bytes to cook, and [`Entry::commit`] writes the pack and records
/// it in the manifest ([`Entry::record_stats`] records a no-op that found new stats).
#[derive(Debug, Clone)]
pub struct Entry {
    out: PathBuf,
    dae: PathBuf,
    settings: Settings,
    verify: bool,
    scanned: Scanned,
    pack: PathBuf,
    /// The clock before any stat was taken.
    at_ns: i64,
    /// The manifest's record of this source and variant.
    prev: Option<Record>,
    /// What was rehashed or verified, and why, for `--why`.
    notes: Vec<String>,
    /// The record no longer describes the files: a no-op rewrites it.
    refresh: bool,
    /// The pack's stat, when [`Entry::decide`] found it valid.
    pack_stat: Option<Stat>,
    /// The texture cache entries of the pack to commit ([`Entry::set_textures`]).
    textures: Vec<String>,
    /// The key's document hash was computed by this entry ([`scan_file`]), not taken from the
    /// record.
    hashed: bool,
    /// The document's stat when [`Entry::input`] mapped it.
    mapped: Option<Stat>,
}

/// The bytes of a document to cook ([`Entry::input`]): read into memory, or memory-mapped.
#[derive(Debug)]
pub enum Bytes {
    Owned(Vec<u8>),
    Mapped(memmap2::Mmap),
}

impl Bytes {
    /// The map, for a mapped document.
    pub fn map(&self) -> Option<&memmap2::Mmap> {
        match self {
            Bytes::Owned(_) => None,
            Bytes::Mapped(m) => Some(m),
        }
    }
}

impl std::ops::Deref for Bytes {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            Bytes::Owned(v) => v,
            Bytes::Mapped(m) => m,
        }
    }
}

impl Entry {
    /// [`Entry::open_with`] without `--verify`.
    pub fn open(out: &Path, dae: &Path, settings: &Settings) -> std::io::Result<Entry> {
        Entry::open_with(out, dae, settings, false)
    }

    /// Keys `dae`. Where the manifest records its last cook with stats, the stats decide: an
    /// input whose size, mtime and inode are as recorded (and not [`Stat::racy`]) keeps its
    /// recorded hash, the others are rehashed; `verify` rehashes every input. Without a usable
    /// record, or when the document's content changed, the key is computed afresh
    /// ([`scan_file`]: big files through a memory map, so an up-to-date scene is never read
    /// into memory). Its pack would be in `out`.
    pub fn open_with(
        out: &Path,
        dae: &Path,
        settings: &Settings,
        verify: bool,
    ) -> std::io::Result<Entry> {
        let at_ns = now_ns();
        let prev = previous_exact(out, dae, settings);
        let mut notes = Vec::new();
        let mut refresh = false;
        let fast = prev
            .as_ref()
            .and_then(|p| fast_scan(dae, settings, p, verify, at_ns, &mut notes, &mut refresh));
        let hashed = fast.is_none();
        let scanned = match fast {
            Some(s) => s,
            None => {
                refresh = true;
                scan_file(dae, settings)?
            }
        };
        Ok(Entry {
            pack: pack_path(out, dae, &scanned.key),
            out: out.to_path_buf(),
            dae: dae.to_path_buf(),
            settings: *settings,
            verify,
            scanned,
            at_ns,
            prev,
            notes,
            hashed,
            refresh,
            pack_stat: None,
            textures: Vec::new(),
            mapped: None,
        })
    }

    /// The key (see the module doc).
    pub fn key(&self) -> &Key {
        &self.scanned.key
    }

    /// The pack's path, `<out>/<stem>-<key16>.pack`.
    pub fn pack(&self) -> &Path {
        &self.pack
    }

    /// Whether the pack must be cooked, and why. A pack whose stat is the one recorded when it
    /// was written is up to date if its header is valid; any other pack (its stat changed, no
    /// record describes it, or `--verify`) is up to date only if it passes every check of the
    /// player's ([`verify_pack`]), and is cooked again otherwise. A missing pack is explained
    /// from the source's previous manifest record.
    pub fn decide(&mut self, force: bool) -> Decision {
        if force {
            return Decision::Cook(Reason::Forced);
        }
        let name = self
            .pack
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        match pack_state(&self.pack) {
            PackState::Valid => return self.check_pack(name),
            PackState::Damaged => return Decision::Cook(Reason::Damaged { pack: name }),
            PackState::Missing => {}
        }
        let key = self.key().short();
        let Some(prev) = previous(&self.out, &self.dae, &self.settings) else {
            return Decision::Cook(Reason::FirstCook { key });
        };
        if prev.key == self.key().hex() {
            return Decision::Cook(Reason::Removed { pack: name });
        }
        Decision::Cook(Reason::Changed {
            key,
            changes: changes(&prev, self.key()),
            previous: prev.key,
        })
    }

    /// [`Entry::decide`] for a pack with a valid header.
    fn check_pack(&mut self, name: String) -> Decision {
        let now = Stat::of_path(&self.pack);
        let written = self
            .prev
            .as_ref()
            .filter(|p| p.key == self.key().hex() && p.pack == name)
            .and_then(|p| p.stats.as_ref())
            .map(|s| s.pack);
        if let (Some(was), Some(now)) = (written, now) {
            if was == now && !self.verify {
                self.pack_stat = Some(now);
                return Decision::UpToDate;
            }
        }
        let how = match (written, now) {
            (Some(was), Some(now)) if was != now => {
                format!("changed since it was written ({})", now.differences(&was))
            }
            (Some(_), Some(_)) => {
                "was checked by --verify (its size, mtime and inode are as written)".to_string()
            }
            _ => "has no record of its writing".to_string(),
        };
        match verify_pack(&self.pack) {
            Ok(()) => {
                self.notes
                    .push(format!("pack {name} {how}: verified, it is intact"));
                if written != now {
                    self.refresh = true;
                }
                self.pack_stat = now;
                Decision::UpToDate
            }
            Err(error) => Decision::Cook(Reason::Corrupt {
                pack: name,
                how,
                error,
            }),
        }
    }

    /// Whether an up-to-date entry's record should be rewritten: its stats changed (inputs
    /// rehashed to the same content, a pack verified) or it had none.
    pub fn needs_record(&self) -> bool {
        if self.pack_stat.is_none() {
            return false;
        }
        // A record that would say what the manifest already says (no stats to record, as for
        // a path that is not UTF-8) is not written again; nor one whose only news is a last
        // use within the resolution of the recorded one.
        let mut new = self.up_to_date_record();
        let stale_use = self.prev.as_ref().is_some_and(|p| {
            p.last_used_ns
                .is_none_or(|t| self.at_ns.saturating_sub(t) >= LAST_USE_RESOLUTION_NS)
        });
        new.last_used_ns = self.prev.as_ref().and_then(|p| p.last_used_ns);
        (self.refresh && self.prev.as_ref() != Some(&new)) || stale_use
    }

    /// The record of an up-to-date pack: the stats found, the previous record's texture
    /// entries (the pack is the one they were recorded with), used now.
    fn up_to_date_record(&self) -> Record {
        let textures = self
            .prev
            .as_ref()
            .filter(|p| p.key == self.key().hex())
            .map(|p| p.textures.clone())
            .unwrap_or_default();
        Record::new(
            &self.scanned,
            &self.pack,
            self.pack_stat,
            self.at_ns,
            &textures,
        )
    }

    /// Records the stats of an up-to-date entry, so the next build trusts them (and its last
    /// use).
    pub fn record_stats(&self) -> std::io::Result<()> {
        record(
            &self.out,
            &self.dae,
            &self.settings,
            self.up_to_date_record(),
        )
    }

    /// The texture cache entries the pack to [`Entry::commit`] was cooked from (recorded in
    /// the manifest).
    pub fn set_textures(&mut self, keys: &[[u8; 32]]) {
        let mut t: Vec<String> = keys.iter().map(|k| hex(k)).collect();
        t.sort();
        t.dedup();
        self.textures = t;
    }

    /// The lines `--why` adds to a decision: the key, what was rehashed or verified, and for
    /// [`Reason::Changed`] the previous key and each changed input with its old and new hash.
    pub fn details(&self, decision: &Decision) -> Vec<String> {
        let mut out = vec![format!("key {}", self.key().hex())];
        out.extend(self.notes.iter().cloned());
        if let Decision::Cook(Reason::Changed {
            previous, changes, ..
        }) = decision
        {
            out.push(format!("previous key {previous}"));
            out.extend(changes.iter().filter_map(Change::detail));
        }
        out
    }

    /// The bytes to cook, read afresh and checked against the key. When the file changed since
    /// it was keyed, the key and the pack's path follow the bytes read: the pack is named after
    /// what it holds.
    pub fn read(&mut self) -> std::io::Result<Vec<u8>> {
        let stat = Stat::of_path(&self.dae);
        let bytes = read_file(&self.dae)?;
        let hash = self.key().inputs.first().and_then(|i| i.hash);
        if hash != Some(shadelab_format::hash_bytes(&bytes)) {
            self.scanned = scan(&self.dae, &bytes, stat, &self.settings);
            self.pack = pack_path(&self.out, &self.dae, &self.scanned.key);
        }
        Ok(bytes)
    }

    /// The bytes to cook, as [`Entry::read`] gives them, but a document of 1 MiB or more is
    /// memory-mapped instead of copied into memory: its pages are the page cache's, and
    /// the cook gives back those of the big number lists as it parses them
    /// ([`crate::collada::load_mapped`]), so the input costs far less than its size at the
    /// cook's peak. The map is hashed against the key unless this entry hashed the same file (the
    /// same stat) moments ago ([`scan_file`]), so a cold cook reads its input once.
    ///
    /// A mapped file can change under the cook (an editor writing it in place, not by renaming)
    /// and a truncation makes reads past the new end fault (SIGBUS), as with any memory-mapped
    /// reader ([`key_of_file`]); [`Entry::input_changed`] tells, after the cook, whether the
    /// file's stat moved, and the build then writes nothing.
    pub fn input(&mut self) -> std::io::Result<Bytes> {
        let file = std::fs::File::open(&self.dae)?;
        let meta = file.metadata()?;
        if meta.len() < MAP_AT {
            drop(file);
            return self.read().map(Bytes::Owned);
        }
        let stat = Stat::of(&meta);
        // SAFETY: a read-only map of a regular file, read by the cook while `map` lives; a
        // concurrent truncation is the accepted risk described above.
        let map = unsafe { memmap2::Mmap::map(&file)? };
        let keyed = self.scanned.files.first().and_then(|f| f.1);
        let fresh = self.hashed && keyed == Some(stat);
        if !fresh {
            let hash = self.key().inputs.first().and_then(|i| i.hash);
            if hash != Some(shadelab_format::hash_bytes(&map)) {
                self.scanned = scan(&self.dae, &map, Some(stat), &self.settings);
                self.pack = pack_path(&self.out, &self.dae, &self.scanned.key);
            }
        }
        self.mapped = Some(stat);
        Ok(Bytes::Mapped(map))
    }

    /// After a cook of a mapped document ([`Entry::input`]): what changed in its stat since it
    /// was mapped, if anything (the bytes cooked may then not be the bytes keyed).
    pub fn input_changed(&self) -> Option<String> {
        let was = self.mapped?;
        match Stat::of_path(&self.dae) {
            Some(now) if now == was => None,
            Some(now) => Some(now.differences(&was)),
            None => Some("it disappeared".into()),
        }
    }

    /// Writes the cooked pack atomically under its name ([`write_atomic`]) and records the
    /// cook in the manifest, with the stats of the inputs and of the pack written, which removes
    /// the pack it replaces. Failing to update the manifest only costs a log detail (and a
    /// verification of the pack by the next build): it is returned as a warning.
    pub fn commit(&self, pack_bytes: &[u8]) -> crate::Result<Option<String>> {
        let fill =
            |f: &mut std::fs::File| write_with_writeback(f, pack_bytes).map_err(self.write_error());
        self.commit_with(fill).map(|(warning, ())| warning)
    }

    /// [`Entry::commit`] of the pack that `fill` writes into the temporary file
    /// ([`write_atomic_with`]; a pack it refuses is never renamed into place), with what it
    /// returned.
    pub fn commit_with<T>(
        &self,
        fill: impl FnOnce(&mut std::fs::File) -> crate::Result<T>,
    ) -> crate::Result<(Option<String>, T)> {
        let (stat, filled) = write_atomic_with(&self.pack, fill, self.write_error())?;
        let new = Record::new(
            &self.scanned,
            &self.pack,
            Some(stat),
            self.at_ns,
            &self.textures,
        );
        Ok(record(&self.out, &self.dae, &self.settings, new)
            .err()
            .map(|e| {
                format!(
                    "{}: cannot update the cache manifest: {e}",
                    self.out.display()
                )
            }))
        .map(|warning| (warning, filled))
    }

    /// An I/O error writing this entry's pack, as the build reports it.
    fn write_error(&self) -> impl Fn(std::io::Error) -> crate::CookError + '_ {
        |e| crate::CookError::Write {
            file: self.pack.clone(),
            message: e.to_string(),
        }
    }
}

/// Keys `dae` from its record `prev` where the stats allow (see [`Entry::open_with`]); None
/// when a full scan is needed: no stats, other versions, or the document's content changed.
fn fast_scan(
    dae: &Path,
    settings: &Settings,
    prev: &Record,
    verify: bool,
    at_ns: i64,
    notes: &mut Vec<String>,
    refresh: &mut bool,
) -> Option<Scanned> {
    let st = prev.stats.as_ref()?;
    if prev.format_version != shadelab_format::FORMAT_VERSION
        || prev.cooker_version != env!("CARGO_PKG_VERSION")
        || st.files.len() != prev.inputs.len()
    {
        return None;
    }
    // Whether a recorded stat vouches for the file now, and if not why not.
    let doubt = |was: Option<Stat>, now: Option<Stat>| -> Option<String> {
        match (was, now) {
            _ if verify => Some("--verify".to_string()),
            (Some(w), Some(n)) if w != n => Some(format!("{} changed", n.differences(&w))),
            (Some(w), Some(_)) if w.racy(st.at_ns) => {
                Some("modified too close to its last hash to trust its stat".to_string())
            }
            (Some(_), Some(_)) | (None, None) => None,
            (None, Some(_)) => Some("appeared".to_string()),
            (Some(_), None) => Some("disappeared".to_string()),
        }
    };
    // A rehash that found the same content is worth recording when the stats change, or a
    // racy stat would now be trusted: not when the new record would be as racy.
    let worth_recording = |was: Option<Stat>, now: Option<Stat>| {
        (was != now || was.is_some_and(|w| w.racy(st.at_ns))) && now.is_none_or(|n| !n.racy(at_ns))
    };
    let (dae_name, dae_was) = prev.inputs.first()?;
    let dae_was = unhex(dae_was.as_deref()?)?;
    let dae_now = Stat::of_path(dae)?;
    let mut files = vec![(dae.to_path_buf(), Some(dae_now))];
    let dae_hash = match doubt(st.files[0].1, Some(dae_now)) {
        None => dae_was,
        Some(why) => {
            let h = hash_mapped(dae).ok()?;
            if h != dae_was {
                return None; // changed: a full scan finds its references
            }
            notes.push(format!("{dae_name}: rehashed ({why}): content unchanged"));
            *refresh |= worth_recording(st.files[0].1, Some(dae_now));
            h
        }
    };
    // Which files the URIs name can depend on which files exist: resolved again, they must be
    // the recorded ones.
    let dir = dae.parent().unwrap_or(Path::new(""));
    let mut now_files = collada::resolve_references(dae, &st.uris);
    let mut recorded: Vec<PathBuf> = st.files[1..].iter().map(|(f, _)| f.into()).collect();
    now_files.sort();
    recorded.sort();
    if now_files != recorded {
        return None;
    }
    let mut refs = Vec::with_capacity(st.files.len() - 1);
    for ((file, was), (name, hash)) in st.files[1..].iter().zip(&prev.inputs[1..]) {
        let path = PathBuf::from(file);
        if name_relative_to(dir, &path) != *name {
            return None;
        }
        let recorded_hash = match hash {
            Some(h) => Some(unhex(h)?),
            None => None,
        };
        let now = Stat::of_path(&path);
        let (hash, stat) = match doubt(*was, now) {
            None => (recorded_hash, now),
            Some(why) => {
                let (h, stat) = hash_file(&path);
                let verdict = if h == recorded_hash {
                    *refresh |= worth_recording(*was, stat);
                    "content unchanged"
                } else {
                    "content changed"
                };
                notes.push(format!("{name}: rehashed ({why}): {verdict}"));
                (h, stat)
            }
        };
        refs.push(Input {
            name: name.clone(),
            hash,
        });
        files.push((path, stat));
    }
    Some(Scanned {
        key: compose(dae, dae_hash, refs, st.textured, settings),
        textured: st.textured,
        uris: st.uris.clone(),
        files,
    })
}

/// Whether to cook.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Decision {
    /// A valid pack with the key exists: nothing to write.
    UpToDate,
    Cook(Reason),
}

impl Decision {
    pub fn cook(&self) -> bool {
        matches!(self, Decision::Cook(_))
    }
}

/// The log's line: "up to date", or the reason to cook.
impl fmt::Display for Decision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Decision::UpToDate => f.write_str("up to date"),
            Decision::Cook(reason) => reason.fmt(f),
        }
    }
}

/// Why a pack is cooked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reason {
    /// `--force`.
    Forced,
    /// The pack's header is not valid ([`PackState::Damaged`]).
    Damaged { pack: String },
    /// The pack fails the player's checks ([`verify_pack`]), found because its stat changed
    /// since it was written, no record describes it, or `--verify` (`how` says which).
    Corrupt {
        pack: String,
        how: String,
        error: String,
    },
    /// No pack with the key (`key`: its 16 digits), and no record of an earlier cook.
    FirstCook { key: String },
    /// The manifest's last cook had this key, but its pack is gone.
    Removed { pack: String },
    /// The last cook had the key `previous`: what differs since (nothing recorded may differ).
    Changed {
        key: String,
        previous: String,
        changes: Vec<Change>,
    },
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reason::Forced => f.write_str("--force"),
            Reason::Damaged { pack } => write!(f, "pack {pack} is damaged (bad header)"),
            Reason::Corrupt { pack, how, error } => {
                write!(f, "pack {pack} {how}, and fails its check: {error}")
            }
            Reason::FirstCook { key } => write!(f, "no pack for key {key} (first cook)"),
            Reason::Removed { pack } => write!(f, "pack {pack} was removed"),
            Reason::Changed {
                key,
                previous,
                changes,
            } => {
                let was = previous.get(..16).unwrap_or(previous);
                if changes.is_empty() {
                    write!(f, "no pack for key {key} (was key {was})")
                } else {
                    let list: Vec<String> = changes.iter().map(Change::to_string).collect();
                    write!(f, "inputs changed: {} (was key {was})", list.join(", "))
                }
            }
        }
    }
}

/// One difference between a key and the manifest's record of the last cook. Hashes are hex,
/// `None` for a missing file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Change {
    Input {
        name: String,
        was: Option<String>,
        now: Option<String>,
    },
    New {
        name: String,
        now: Option<String>,
    },
    Gone {
        name: String,
    },
    Settings,
    CookerVersion {
        was: String,
    },
    FormatVersion {
        was: u32,
    },
}

impl Change {
    /// The `--why` line of a changed input.
    fn detail(&self) -> Option<String> {
        let show = |h: &Option<String>| {
            h.as_deref()
                .map_or("missing".to_string(), |h| h[..h.len().min(16)].to_string())
        };
        match self {
            Change::Input { name, was, now } => {
                Some(format!("{name}: {} → {}", show(was), show(now)))
            }
            Change::New { name, now } => Some(format!("{name}: new input, {}", show(now))),
            Change::Gone { name } => Some(format!("{name}: no longer referenced")),
            _ => None,
        }
    }
}

/// The change's part of the reason line.
impl fmt::Display for Change {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Change::Input { name, .. } => f.write_str(name),
            Change::New { name, .. } => write!(f, "{name} (new)"),
            Change::Gone { name } => write!(f, "{name} (no longer referenced)"),
            Change::Settings => f.write_str("cook settings"),
            Change::CookerVersion { was } => {
                write!(f, "cooker version ({was} → {})", env!("CARGO_PKG_VERSION"))
            }
            Change::FormatVersion { was } => write!(
                f,
                "format version ({was} → {})",
                shadelab_format::FORMAT_VERSION
            ),
        }
    }
}

/// What differs between `key` and the record `prev`: the inputs in the key's order, those no
/// longer referenced, then settings and versions.
fn changes(prev: &Record, key: &Key) -> Vec<Change> {
    let mut out = Vec::new();
    let now: Vec<(String, Option<String>)> = key
        .inputs
        .iter()
        .map(|i| (i.name.clone(), i.hash.map(|h| hex(&h))))
        .collect();
    for (n, h) in &now {
        match prev.inputs.iter().find(|(pn, _)| pn == n) {
            Some((_, ph)) if ph == h => {}
            Some((_, ph)) => out.push(Change::Input {
                name: n.clone(),
                was: ph.clone(),
                now: h.clone(),
            }),
            None => out.push(Change::New {
                name: n.clone(),
                now: h.clone(),
            }),
        }
    }
    for (pn, _) in &prev.inputs {
        if !now.iter().any(|(n, _)| n == pn) {
            out.push(Change::Gone { name: pn.clone() });
        }
    }
    if prev.settings != hex(&key.settings) {
        out.push(Change::Settings);
    }
    if prev.cooker_version != env!("CARGO_PKG_VERSION") {
        out.push(Change::CookerVersion {
            was: prev.cooker_version.clone(),
        });
    }
    if prev.format_version != shadelab_format::FORMAT_VERSION {
        out.push(Change::FormatVersion {
            was: prev.format_version,
        });
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Bounded caches: the size limit, least-recently-used eviction, and the manifest's view of what
// each pack needs (used by [`crate::prune`] for `cooker clean`, `build --prune` and the limits;
// generic so that any cache of files can use them).

/// The size limit of a cache (`--cache-limit`, `--texture-cache-limit`): a number of bytes, or
/// none. Parsed from `10G`, `512MB`, `1.5GiB`, `300k`, `4096` (bytes) or `none`: `k`, `M`,
/// `G`, `T` are powers of 1000 (with or without a `B`), `KiB`, `MiB`, `GiB`, `TiB` powers of
/// 1024, case-insensitive; `0` keeps nothing beyond what the current build needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CacheLimit(pub Option<u64>);

impl CacheLimit {
    /// No limit.
    pub const UNLIMITED: CacheLimit = CacheLimit(None);

    /// A limit of `n` bytes.
    pub const fn bytes(n: u64) -> CacheLimit {
        CacheLimit(Some(n))
    }

    /// Whether `total` bytes are within the limit.
    pub fn allows(&self, total: u64) -> bool {
        self.0.is_none_or(|l| total <= l)
    }
}

impl std::str::FromStr for CacheLimit {
    type Err = String;

    fn from_str(text: &str) -> Result<CacheLimit, String> {
        let t = text.trim();
        if t.eq_ignore_ascii_case("none") || t.eq_ignore_ascii_case("unlimited") {
            return Ok(CacheLimit::UNLIMITED);
        }
        let bad = || {
            format!(
                "invalid size \"{text}\" (expected a number with an optional unit: 500M, 10G, \
                 1.5GiB, 4096, or none)"
            )
        };
        let split = t
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(t.len());
        let (number, unit) = t.split_at(split);
        let number: f64 = number.parse().map_err(|_| bad())?;
        let scale: f64 = match unit.trim().to_ascii_lowercase().as_str() {
            "" | "b" => 1.0,
            "k" | "kb" => 1e3,
            "m" | "mb" => 1e6,
            "g" | "gb" => 1e9,
            "t" | "tb" => 1e12,
            "kib" => 1024.0,
            "mib" => 1024.0 * 1024.0,
            "gib" => 1024.0 * 1024.0 * 1024.0,
            "tib" => 1024.0 * 1024.0 * 1024.0 * 1024.0,
            _ => return Err(bad()),
        };
        let bytes = number * scale;
        if !bytes.is_finite() || bytes < 0.0 || bytes >= u64::MAX as f64 {
            return Err(bad());
        }
        Ok(CacheLimit::bytes(bytes.round() as u64))
    }
}

impl fmt::Display for CacheLimit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            None => f.write_str("no limit"),
            Some(n) => f.write_str(&size_text(n)),
        }
    }
}

/// A byte count for the log: `512 B`, `12.3 kB`, `132.0 MB`, `1.20 GB` (powers of 1000).
pub fn size_text(n: u64) -> String {
    match n {
        0..1_000 => format!("{n} B"),
        1_000..1_000_000 => format!("{:.1} kB", n as f64 / 1e3),
        1_000_000..1_000_000_000 => format!("{:.1} MB", n as f64 / 1e6),
        _ => format!("{:.2} GB", n as f64 / 1e9),
    }
}

/// One file of a cache, as least-recently-used eviction sees it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CacheFile {
    pub path: PathBuf,
    pub bytes: u64,
    /// The recorded last use, ns since the epoch (0: never recorded, the first to go).
    pub last_used_ns: i64,
    /// Never evicted: the current build produced or used it.
    pub keep: bool,
}

/// Files (and bytes) removed from a cache.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Removed {
    pub files: u64,
    pub bytes: u64,
}

impl Removed {
    pub fn add(&mut self, other: Removed) {
        self.files += other.files;
        self.bytes += other.bytes;
    }
}

/// The files that least-recently-used eviction removes to bring `files` within `limit`: the
/// oldest recorded last use first (ties: the bigger file first, then by path), never one marked
/// `keep`. The kept files may alone exceed the limit: then every other file goes, and the cache
/// stays over its limit until a build needs less.
pub fn lru_victims(files: &[CacheFile], limit: CacheLimit) -> Vec<&CacheFile> {
    let mut total: u64 = files.iter().map(|f| f.bytes).sum();
    let mut order: Vec<&CacheFile> = files.iter().filter(|f| !f.keep).collect();
    order.sort_by(|a, b| {
        a.last_used_ns
            .cmp(&b.last_used_ns)
            .then(b.bytes.cmp(&a.bytes))
            .then(a.path.cmp(&b.path))
    });
    let mut out = Vec::new();
    for f in order {
        if limit.allows(total) {
            break;
        }
        total -= f.bytes;
        out.push(f);
    }
    out
}

/// Removes `files` (as [`lru_victims`] chose them); what could not be removed stays, uncounted.
pub fn remove_files<'a>(files: impl IntoIterator<Item = &'a CacheFile>) -> Removed {
    let mut removed = Removed::default();
    for f in files {
        if std::fs::remove_file(&f.path).is_ok() {
            removed.files += 1;
            removed.bytes += f.bytes;
        }
    }
    removed
}

/// Whether a file name is a pack's as [`pack_path`] names them: `<stem>-<16 hex>.pack`.
pub fn is_pack_name(name: &str) -> bool {
    name.strip_suffix(".pack")
        .and_then(|n| n.rsplit_once('-'))
        .is_some_and(|(stem, key)| {
            !stem.is_empty() && key.len() == 16 && key.bytes().all(|b| b.is_ascii_hexdigit())
        })
}

/// The manifests of a pack folder (`*.manifest.json`), sorted.
pub fn manifests(out: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(out)
        .map(|r| r.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    out.retain(|p| {
        p.file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.ends_with(".manifest.json"))
            && p.is_file()
    });
    out.sort();
    out
}

/// One record of a manifest as `cooker clean` reads it.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// The record's name in the manifest (the source, and its variant).
    pub id: String,
    /// The source's canonical path.
    pub source: PathBuf,
    /// The settings it was cooked with (its variant's format, the quality of its key).
    pub settings: Settings,
    pub record: Record,
}

/// The records of a manifest that parse (those that do not are left to [`rewrite_manifest`],
/// which drops them).
pub fn manifest_records(path: &Path) -> Vec<Recorded> {
    let mut out = Vec::new();
    for (id, v) in read_manifest(path) {
        let Some(record) = Record::from_json(&v) else {
            continue;
        };
        let (source, variant) = match id.rsplit_once(" [") {
            Some((s, v)) if v.strip_suffix(']').is_some_and(|v| v == "rgba8") => {
                (s.to_string(), Some(crate::settings::TextureEncoding::Rgba8))
            }
            _ => (id.clone(), None),
        };
        let Some(mut settings) =
            unhex_bytes(&record.settings).and_then(|b| Settings::from_bytes(&b))
        else {
            continue;
        };
        if let Some(v) = variant {
            settings.texture_format = v;
        }
        out.push(Recorded {
            id: id.clone(),
            source: PathBuf::from(source),
            settings,
            record,
        });
    }
    out
}

fn unhex_bytes(s: &str) -> Option<Vec<u8>> {
    if !s.len().is_multiple_of(2) || !s.is_ascii() {
        return None;
    }
    (0..s.len() / 2)
        .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok())
        .collect()
}

/// Keeps the records of a manifest for which `keep(source, record)` holds and drops the others
/// (and those that do not parse); removes the manifest when none is left. Returns how many
/// records were dropped.
pub fn rewrite_manifest(path: &Path, keep: &dyn Fn(&Recorded) -> bool) -> std::io::Result<u64> {
    let _guard = MANIFEST_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let scenes = read_manifest(path);
    let kept_ids: std::collections::BTreeSet<String> = manifest_records(path)
        .into_iter()
        .filter(|r| keep(r))
        .map(|r| r.id)
        .collect();
    let dropped = (scenes.len() - kept_ids.len()) as u64;
    if dropped == 0 {
        return Ok(0);
    }
    let kept: Map<String, Value> = scenes
        .into_iter()
        .filter(|(id, _)| kept_ids.contains(id))
        .collect();
    if kept.is_empty() {
        std::fs::remove_file(path)?;
    } else {
        let text = serde_json::to_string_pretty(&json!({ "version": 1, "scenes": kept }))
            .map_err(std::io::Error::other)?;
        write_atomic(path, text.as_bytes())?;
    }
    Ok(dropped)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::{TextureEncoding, TextureQuality, VertexCache};

    fn dae(dir: &Path, texture: &str) -> (PathBuf, Vec<u8>) {
        let path = dir.join("s.dae");
        let text = format!("<COLLADA><library_images><image id=\"i\"><init_from>{texture}</init_from></image></library_images></COLLADA>");
        std::fs::write(&path, &text).unwrap();
        (path, text.into_bytes())
    }

    // Issue 9: a setting that cannot change a scene's output does not change its key.
    #[test]
    fn texture_settings_key_only_scenes_with_images() {
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain.dae");
        let text = b"<COLLADA><library_geometries/></COLLADA>";
        let fast_rgba8 = Settings {
            texture_quality: TextureQuality::Fast,
            texture_format: TextureEncoding::Rgba8,
            ..Settings::default()
        };
        let a = key(&plain, text, &Settings::default());
        assert_eq!(a, key(&plain, text, &fast_rgba8));
        // The vertex cache optimiser orders every mesh: it keys every scene.
        let table = Settings {
            vertex_cache: VertexCache::Table,
            ..fast_rgba8
        };
        assert_ne!(a.hash, key(&plain, text, &table).hash);
        let (textured, bytes) = dae(dir.path(), "t.png");
        assert_ne!(
            key(&textured, &bytes, &Settings::default()).hash,
            key(&textured, &bytes, &fast_rgba8).hash
        );
        // An image that names no file still counts (the scan errs on the side of yes).
        let embedded = b"<COLLADA><library_images><image id=\"i\"/></library_images></COLLADA>";
        assert_ne!(
            key(&plain, embedded, &Settings::default()).hash,
            key(&plain, embedded, &fast_rgba8).hash
        );
    }

    #[test]
    fn key_covers_every_input() {
        let dir = tempfile::tempdir().unwrap();
        let (path, bytes) = dae(dir.path(), "tex/a.png");
        let missing = key(&path, &bytes, &Settings::default());
        assert_eq!(missing.inputs.len(), 2);
        assert_eq!(
            missing.inputs[1],
            Input {
                name: "tex/a.png".into(),
                hash: None
            }
        );
        std::fs::create_dir(dir.path().join("tex")).unwrap();
        std::fs::write(dir.path().join("tex/a.png"), b"one").unwrap();
        let one = key(&path, &bytes, &Settings::default());
        assert_ne!(one.hash, missing.hash);
        assert_eq!(one, key(&path, &bytes, &Settings::default()), "stable");
        std::fs::write(dir.path().join("tex/a.png"), b"two").unwrap();
        let two = key(&path, &bytes, &Settings::default());
        assert_ne!(one.hash, two.hash);
        let best = key(
            &path,
            &bytes,
            &Settings {
                texture_quality: TextureQuality::Best,
                ..Settings::default()
            },
        );
        assert_ne!(best.hash, two.hash);
        let rgba8 = key(
            &path,
            &bytes,
            &Settings {
                texture_format: TextureEncoding::Rgba8,
                ..Settings::default()
            },
        );
        assert_ne!(rgba8.hash, two.hash);
        assert_ne!(rgba8.hash, best.hash);
        let mut other = bytes.clone();
        other.push(b' ');
        assert_ne!(key(&path, &other, &Settings::default()).hash, two.hash);
        assert_eq!(
            pack_path(Path::new("cache"), &path, &two),
            Path::new("cache").join(format!("s-{}.pack", &two.hex()[..16]))
        );
    }

    #[test]
    fn key_does_not_depend_on_the_folder() {
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        for d in [&a, &b] {
            std::fs::write(d.path().join("t.png"), b"texels").unwrap();
        }
        let (pa, ba) = dae(a.path(), "t.png");
        let (pb, bb) = dae(b.path(), "t.png");
        assert_eq!(
            key(&pa, &ba, &Settings::default()).hash,
            key(&pb, &bb, &Settings::default()).hash
        );
    }

    #[test]
    fn mapped_and_parallel_reads_agree_with_plain_ones() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("t.png"), b"texels").unwrap();
        let path = dir.path().join("big.dae");
        // Over both thresholds, and not a whole number of 4 MiB pieces.
        let mut text = String::from("<COLLADA><image><init_from>t.png</init_from></image><!--");
        while text.len() < PARALLEL_READ + 12345 {
            text.push_str("0123456789abcdef");
        }
        text.push_str("--></COLLADA>");
        std::fs::write(&path, &text).unwrap();
        let read = read_file(&path).unwrap();
        assert_eq!(read, text.as_bytes());
        let s = Settings::default();
        let mapped = key_of_file(&path, &s).unwrap();
        assert_eq!(mapped, key(&path, text.as_bytes(), &s));
        assert_eq!(mapped.inputs.len(), 2);
        assert!(mapped.inputs[1].hash.is_some());
    }

    #[test]
    fn atomic_write_replaces_and_leaves_no_temporary_files() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out").join("x.pack");
        write_atomic(&target, b"first").unwrap();
        write_atomic(&target, b"second").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"second");
        let names: Vec<_> = std::fs::read_dir(dir.path().join("out"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("x.pack")]);
        // A failing rename (the target is a folder) removes the temporary file.
        let blocked = dir.path().join("out").join("blocked.pack");
        std::fs::create_dir(&blocked).unwrap();
        std::fs::write(blocked.join("keep"), b"").unwrap();
        assert!(write_atomic(&blocked, b"data").is_err());
        let mut names: Vec<_> = std::fs::read_dir(dir.path().join("out"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        names.sort();
        assert_eq!(
            names,
            vec![std::ffi::OsString::from("blocked.pack"), "x.pack".into()]
        );
    }

    fn backdate(path: &Path, seconds: u64) {
        let f = std::fs::OpenOptions::new().write(true).open(path).unwrap();
        f.set_modified(std::time::SystemTime::now() - std::time::Duration::from_secs(seconds))
            .unwrap();
    }

    // Issue 10: the key of a no-op built from the recorded stats is the key computed from
    // scratch, whatever changed: nothing, a file that appears and changes which file a URI
    // names, a document rewritten with the same bytes.
    #[test]
    fn keys_from_recorded_stats_agree_with_full_keys() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("cache");
        let s = Settings::default();
        // `maps/t.png` is missing, so the URI resolves to the `t.png` beside the document.
        std::fs::write(dir.path().join("t.png"), b"beside").unwrap();
        let (path, bytes) = dae(dir.path(), "maps/t.png");
        backdate(&path, 7200);
        backdate(&dir.path().join("t.png"), 7200);
        let full = || key(&path, &bytes, &s);
        let e = Entry::open(&out, &path, &s).unwrap();
        assert_eq!(e.key(), &full());
        assert_eq!(e.key().inputs[1].name, "t.png");
        e.commit(b"a pack").unwrap();
        let stats = previous_exact(&out, &path, &s).unwrap().stats.unwrap();
        assert_eq!(stats.uris, vec!["maps/t.png".to_string()]);
        assert_eq!(stats.files.len(), 2);

        // Nothing changed: the recorded hashes, nothing rehashed.
        let e = Entry::open(&out, &path, &s).unwrap();
        assert_eq!(e.key(), &full());
        assert!(e.notes.is_empty(), "{:?}", e.notes);

        // The document rewritten with the same bytes: rehashed, same key.
        std::fs::write(&path, &bytes).unwrap();
        backdate(&path, 3600);
        let e = Entry::open(&out, &path, &s).unwrap();
        assert_eq!(e.key(), &full());
        assert_eq!(e.notes.len(), 1, "{:?}", e.notes);
        assert!(e.notes[0].starts_with("s.dae: rehashed (mtime changed)"));

        // The literal path appears: the URI now names it, and the key follows.
        let before = full();
        std::fs::create_dir(dir.path().join("maps")).unwrap();
        std::fs::write(dir.path().join("maps/t.png"), b"in maps").unwrap();
        backdate(&dir.path().join("maps/t.png"), 3600);
        let e = Entry::open(&out, &path, &s).unwrap();
        assert_eq!(e.key(), &full());
        assert_ne!(e.key().hash, before.hash);
        assert_eq!(e.key().inputs[1].name, "maps/t.png");

        // --verify rehashes every input and still agrees.
        let e = Entry::open_with(&out, &path, &s, true).unwrap();
        assert_eq!(e.key(), &full());
    }

    // Issue 10: a temporary file whose writer is gone (its lock can be taken) is removed; one
    // whose writer holds its lock (another open file description) is kept, whatever its pid.
    #[test]
    fn orphaned_temporary_files_are_removed_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let orphan = d.join(".s-0123456789abcdef.pack.4242-0-0badcafe.tmp");
        let live = d.join(".s-0123456789abcdef.pack.4242-1-0badcafe.tmp");
        std::fs::write(&orphan, vec![7u8; 1000]).unwrap();
        std::fs::write(&live, vec![7u8; 10]).unwrap();
        // Not ours: other hidden temporary files, a folder of the pattern's name.
        std::fs::write(d.join(".notes.tmp"), b"keep").unwrap();
        std::fs::write(d.join(".x.pack.12-3-nothex!!.tmp"), b"keep").unwrap();
        std::fs::create_dir(d.join(".y.pack.1-2-00000000.tmp")).unwrap();
        let writer = std::fs::OpenOptions::new().write(true).open(&live).unwrap();
        writer.lock().unwrap();
        assert_eq!(
            remove_orphans(d),
            Orphans {
                files: 1,
                bytes: 1000
            }
        );
        assert!(!orphan.exists() && live.exists());
        assert!(d.join(".notes.tmp").exists() && d.join(".x.pack.12-3-nothex!!.tmp").exists());
        assert!(d.join(".y.pack.1-2-00000000.tmp").is_dir());
        // The writer is gone (its handle closed without a rename): now an orphan.
        drop(writer);
        assert_eq!(
            remove_orphans(d),
            Orphans {
                files: 1,
                bytes: 10
            }
        );
        assert_eq!(remove_orphans(d), Orphans::default());
        assert!(is_temp_name(".a.manifest.json.1-0-0000abcd.tmp"));
        assert!(!is_temp_name("a.pack.1-0-0000abcd.tmp"));
        assert!(!is_temp_name(".a.pack.1-0-0000abcd"));
    }

    #[test]
    fn header_check() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.pack");
        assert_eq!(pack_state(&p), PackState::Missing);
        let pack = shadelab_format::Pack {
            source_name: "a.dae".into(),
            source_hash: [0; 32],
            cooker_version: "0".into(),
            axis: shadelab_format::IDENTITY,
            meshes: vec![],
            materials: vec![],
            textures: vec![],
            nodes: vec![],
            mesh_instances: vec![],
            lights: vec![],
            cameras: vec![],
            animations: vec![],
            world_aabb: shadelab_format::Aabb::EMPTY,
            features: 0,
            warnings: vec![],
        };
        let bytes = shadelab_format::to_bytes(&pack).unwrap();
        std::fs::write(&p, &bytes).unwrap();
        assert_eq!(pack_state(&p), PackState::Valid);
        std::fs::write(&p, &bytes[..bytes.len() - 1]).unwrap();
        assert_eq!(pack_state(&p), PackState::Damaged);
        std::fs::write(&p, b"SHDL").unwrap();
        assert_eq!(pack_state(&p), PackState::Damaged);
    }

    #[test]
    fn a_large_input_is_mapped_and_a_change_during_the_cook_is_seen() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("cache");
        let s = Settings::default();
        let path = dir.path().join("big.dae");
        // Over the 1 MiB at which documents are mapped; backdated, so its stat is trusted.
        let bytes: Vec<u8> = b"<COLLADA>"
            .iter()
            .copied()
            .chain(std::iter::repeat_n(b' ', 2 << 20))
            .chain(b"</COLLADA>".iter().copied())
            .collect();
        std::fs::write(&path, &bytes).unwrap();
        backdate(&path, 10);
        let mut e = Entry::open(&out, &path, &s).unwrap();
        let keyed = e.key().clone();
        let input = e.input().unwrap();
        assert!(input.map().is_some(), "a 2 MiB document is mapped");
        assert!(*input == bytes[..]);
        assert_eq!(e.key(), &keyed, "the bytes mapped are those keyed");
        assert_eq!(e.input_changed(), None);
        // Written in place while the map is live (an editor saving over it): the cook must not
        // be committed under the old key.
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        Write::write_all(&mut f, b"<!-- more -->").unwrap();
        drop(f);
        let changed = e.input_changed().expect("the change is seen");
        assert!(changed.contains("size"), "{changed}");
        drop(input);
        // A small document is read into memory, and never reported as changed by a map.
        let small = dir.path().join("small.dae");
        std::fs::write(&small, b"<COLLADA/>").unwrap();
        let mut e = Entry::open(&out, &small, &s).unwrap();
        assert!(e.input().unwrap().map().is_none());
        std::fs::write(&small, b"<COLLADA></COLLADA>").unwrap();
        assert_eq!(e.input_changed(), None);
    }

    #[test]
    fn decisions_say_what_changed() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("cache");
        let s = Settings::default();
        std::fs::write(dir.path().join("t.png"), b"v1").unwrap();
        let (path, bytes) = dae(dir.path(), "t.png");
        let mut e1 = Entry::open(&out, &path, &s).unwrap();
        let (k1, p1) = (e1.key().clone(), e1.pack().to_path_buf());
        assert_eq!(k1, key(&path, &bytes, &s));
        let d = e1.decide(false);
        assert!(d.cook() && d.to_string().contains("first cook"), "{d:?}");
        e1.commit(b"not really a pack").unwrap();
        assert!(e1.decide(false).to_string().contains("damaged"));
        assert_eq!(e1.decide(true).to_string(), "--force");

        std::fs::write(dir.path().join("t.png"), b"v2").unwrap();
        let mut e2 = Entry::open(&out, &path, &s).unwrap();
        let (k2, p2) = (e2.key().clone(), e2.pack().to_path_buf());
        let d = e2.decide(false);
        assert!(d.cook());
        assert_eq!(
            d.to_string(),
            format!("inputs changed: t.png (was key {})", k1.short())
        );
        let details = e2.details(&d);
        assert!(details.iter().any(|l| l.starts_with("t.png: ")), "{d:?}");
        // The bytes read are those keyed: the entry keeps its key and pack.
        assert_eq!(e2.read().unwrap(), bytes);
        assert_eq!((e2.key(), e2.pack()), (&k2, p2.as_path()));
        // Recording the new cook removes the pack it replaces.
        e2.commit(b"x").unwrap();
        assert!(!p1.exists() && p2.exists());
        assert_eq!(previous(&out, &path, &s).unwrap().key, k2.hex());

        // Another variant (RGBA8 textures): its first cook is explained by the settings, and its
        // pack lives beside the BC one instead of replacing it.
        let rgba8 = Settings {
            texture_format: TextureEncoding::Rgba8,
            ..s
        };
        let mut e3 = Entry::open(&out, &path, &rgba8).unwrap();
        let d = e3.decide(false);
        assert_eq!(
            d.to_string(),
            format!("inputs changed: cook settings (was key {})", k2.short())
        );
        e3.commit(b"y").unwrap();
        assert!(p2.exists() && e3.pack().exists() && e3.pack() != p2);
        assert_eq!(previous(&out, &path, &s).unwrap().key, k2.hex());
        assert_eq!(previous(&out, &path, &rgba8).unwrap().key, e3.key().hex());
        // A changed input re-cooks each variant, each replacing only its own pack.
        std::fs::write(dir.path().join("t.png"), b"v3").unwrap();
        let e4 = Entry::open(&out, &path, &rgba8).unwrap();
        e4.commit(b"z").unwrap();
        assert!(p2.exists() && !e3.pack().exists() && e4.pack().exists());
    }

    #[test]
    fn cache_limits_parse_and_print() {
        let p = |t: &str| t.parse::<CacheLimit>();
        assert_eq!(p("10G"), Ok(CacheLimit::bytes(10_000_000_000)));
        assert_eq!(p("512MB"), Ok(CacheLimit::bytes(512_000_000)));
        assert_eq!(p("1.5GiB"), Ok(CacheLimit::bytes(1_610_612_736)));
        assert_eq!(p("300k"), Ok(CacheLimit::bytes(300_000)));
        assert_eq!(p("4096"), Ok(CacheLimit::bytes(4096)));
        assert_eq!(p("0"), Ok(CacheLimit::bytes(0)));
        assert_eq!(p("none"), Ok(CacheLimit::UNLIMITED));
        for bad in ["", "G", "ten", "-1G", "5 parsecs", "1e999"] {
            let e = p(bad).unwrap_err();
            assert!(e.contains(&format!("\"{bad}\"")), "{e}");
        }
        assert_eq!(CacheLimit::bytes(10_000_000_000).to_string(), "10.00 GB");
        assert_eq!(CacheLimit::UNLIMITED.to_string(), "no limit");
        assert!(CacheLimit::UNLIMITED.allows(u64::MAX));
        assert!(!CacheLimit::bytes(1).allows(2));
    }

    #[test]
    fn lru_takes_the_oldest_first_and_never_a_kept_file() {
        let f = |name: &str, bytes, last_used_ns, keep| CacheFile {
            path: PathBuf::from(name),
            bytes,
            last_used_ns,
            keep,
        };
        let files = vec![
            f("new", 10, 300, false),
            f("old", 10, 100, false),
            f("older-but-kept", 10, 50, true),
            f("mid", 10, 200, false),
        ];
        let names = |limit| -> Vec<String> {
            lru_victims(&files, CacheLimit::bytes(limit))
                .iter()
                .map(|f| f.path.display().to_string())
                .collect()
        };
        assert!(names(40).is_empty());
        assert_eq!(names(30), ["old"]);
        assert_eq!(names(20), ["old", "mid"]);
        // Below what the kept files need: every other file goes, the kept one stays.
        assert_eq!(names(0), ["old", "mid", "new"]);
        assert!(lru_victims(&files, CacheLimit::UNLIMITED).is_empty());
        assert!(is_pack_name("scene-0123456789abcdef.pack"));
        assert!(is_pack_name("a-b-0123456789ABCDEF.pack"));
        assert!(!is_pack_name("-0123456789abcdef.pack"));
        assert!(!is_pack_name("scene-0123.pack"));
        assert!(!is_pack_name("scene-0123456789abcdef.pack.bak"));
    }
}
