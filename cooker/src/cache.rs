//! The [`Hash`](crate::Stage::Hash) and [`Write`](crate::Stage::Write) stages of the cooker: the
//! cache key and the pack file, through one [`Entry`] per cook (open, decide, commit).
//!
//! # The key
//!
//! [`key`] is a blake3 hash over, in this order and each length-prefixed: a domain string,
//! [`FORMAT_VERSION`](shadelab_format::FORMAT_VERSION), the cooker's `CARGO_PKG_VERSION`, the
//! settings ([`Settings::to_bytes`]; for a document without images, which no setting can
//! change, the default settings' bytes whatever the settings are, see
//! [`collada::may_have_images`]), the `.dae` file name and the blake3 hash of its bytes,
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
//! A scene cooks to `<out>/<stem>-<first 16 hex digits of the key>.pack`. When that file exists
//! and its header is valid (magic, version, length), the scene is up to date and nothing is
//! written. Packs are written atomically ([`write_atomic`]): a temporary file with a unique
//! name in the same folder, fsync, rename; so a crash or a second cooker running at the same
//! time never leaves a partial pack under a pack's name.
//!
//! Next to the packs, `<stem>.manifest.json` remembers, per source file (by canonical path,
//! since two folders may hold scenes of the same stem) and cache variant
//! ([`Settings::variant`]: BC or RGBA8 textures), the key, pack name and per-input hashes
//! of its last cook. It serves the log only: it lets [`Entry::decide`] say *which* input changed, and
//! lets the cooker remove the pack that a re-cook replaces (the previous pack of the same
//! source, unless another source's entry names it). Packs of other sources are never touched.
//! A lost or damaged manifest costs a less precise log line and one stale pack, never a wrong
//! pack: the key alone decides whether to cook.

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
/// scene's diagonal; v3: materials record their features, pack format version 2), so packs
/// cooked the old way are re-cooked, not reused.
pub const DOMAIN: &str = "shadelab cooker cache key v3";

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

fn hash_file(path: &Path) -> Option<[u8; 32]> {
    // Checked before opening: opening a FIFO blocks until someone writes to it.
    if !std::fs::metadata(path).ok()?.is_file() {
        return None;
    }
    let file = std::fs::File::open(path).ok()?;
    let mut h = blake3::Hasher::new();
    h.update_reader(file).ok()?;
    Some(*h.finalize().as_bytes())
}

/// The cache key of a `.dae` whose bytes are `bytes` (see the module doc).
pub fn key(dae: &Path, bytes: &[u8], settings: &Settings) -> Key {
    use rayon::prelude::*;
    let dir = dae.parent().unwrap_or(Path::new(""));
    // The two costs of a no-op build, side by side: hashing the document, and finding and
    // hashing the files it references.
    let (dae_hash, (mut refs, textured)) = rayon::join(
        || *blake3::hash(bytes).as_bytes(),
        || {
            let (referenced, textured): (Vec<PathBuf>, bool) =
                match collada::text::decode(dae, bytes) {
                    Ok(text) => (
                        collada::referenced_files(dae, &text),
                        collada::may_have_images(&text),
                    ),
                    // Not text: the cook fails anyway, and the key covers the bytes.
                    Err(_) => (Vec::new(), true),
                };
            let refs = referenced
                .par_iter()
                .map(|p| Input {
                    name: name_relative_to(dir, p),
                    hash: hash_file(p),
                })
                .collect::<Vec<Input>>();
            let textured = textured || !refs.is_empty();
            (refs, textured)
        },
    );
    refs.sort_by(|a, b| a.name.cmp(&b.name));
    refs.dedup_by(|a, b| a.name == b.name);

    // The settings only change textures: a document without images keys with the default
    // settings whatever they are, so that no texture option re-cooks it (and its key is the
    // one a default cook always gave it).
    let settings = if textured {
        settings.to_bytes()
    } else {
        Settings::default().to_bytes()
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
/// by renaming, as editors and exporters do, are safe. The cook itself never reads through a
/// map: [`crate::build`] reads the bytes it cooks and checks them against this key's hash.
pub fn key_of_file(dae: &Path, settings: &Settings) -> std::io::Result<Key> {
    let file = std::fs::File::open(dae)?;
    if file.metadata()?.len() < MAP_AT {
        drop(file);
        return Ok(key(dae, &std::fs::read(dae)?, settings));
    }
    // SAFETY: the map is only read, by this function, while `file` is open; mapping a regular
    // file read-only is sound as long as no one truncates it meanwhile (see above: the accepted
    // risk of every mapped reader, limited here to the hashing of one file).
    let map = unsafe { memmap2::Mmap::map(&file)? };
    Ok(key(dae, &map, settings))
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

/// Writes `bytes` to `path` atomically: a temporary file in the same folder (named from the
/// target, the process id, a counter and the clock, so concurrent writers never share one),
/// fsync, rename over `path`. On any error the temporary file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let tmp = dir.join(format!(
        ".{name}.{}-{}-{nanos:08x}.tmp",
        std::process::id(),
        TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    } else {
        // Make the rename itself durable (best effort: not every platform can open a folder).
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    result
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
}

impl Record {
    fn new(key: &Key, pack: &Path) -> Record {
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
        }
    }

    fn to_json(&self) -> Value {
        let inputs: Vec<Value> = self
            .inputs
            .iter()
            .map(|(n, h)| json!({ "path": n, "hash": h }))
            .collect();
        json!({
            "key": self.key,
            "pack": self.pack,
            "format_version": self.format_version,
            "cooker_version": self.cooker_version,
            "settings": self.settings,
            "inputs": inputs,
        })
    }

    fn from_json(v: &Value) -> Option<Record> {
        let s = |k: &str| v.get(k)?.as_str().map(str::to_string);
        let inputs = v
            .get("inputs")?
            .as_array()?
            .iter()
            .map(|i| {
                let name = i.get("path")?.as_str()?.to_string();
                let hash = i.get("hash").and_then(Value::as_str).map(str::to_string);
                Some((name, hash))
            })
            .collect::<Option<Vec<_>>>()?;
        Some(Record {
            key: s("key")?,
            pack: s("pack")?,
            format_version: u32::try_from(v.get("format_version")?.as_u64()?).ok()?,
            cooker_version: s("cooker_version")?,
            settings: s("settings")?,
            inputs,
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

/// Serialises read-modify-write of manifests within this process (scenes of the same stem can
/// cook at the same time). Across processes the last writer wins, which loses at most a log
/// detail.
static MANIFEST_LOCK: Mutex<()> = Mutex::new(());

/// Records a finished cook in the manifest and removes the pack it replaces, the previous pack
/// of the same source and variant (see the module doc). Errors here are returned for the log;
/// the pack itself is already in place.
fn record(
    out: &Path,
    dae: &Path,
    settings: &Settings,
    key: &Key,
    pack: &Path,
) -> std::io::Result<()> {
    let _guard = MANIFEST_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let path = manifest_path(out, dae);
    let mut scenes = read_manifest(&path);
    let id = record_id(dae, settings);
    let new = Record::new(key, pack);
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
    write_atomic(&path, text.as_bytes())
}

/// One cook's way through the cache: [`Entry::open`] keys the source, [`Entry::decide`] says
/// whether to cook and why, [`Entry::read`] reads the bytes to cook, and [`Entry::commit`]
/// writes the pack and records it in the manifest.
#[derive(Debug, Clone)]
pub struct Entry {
    out: PathBuf,
    dae: PathBuf,
    settings: Settings,
    key: Key,
    pack: PathBuf,
}

impl Entry {
    /// Keys `dae` from the file on disk ([`key_of_file`]: big files through a memory map, so an
    /// up-to-date scene is never read into memory); its pack would be in `out`.
    pub fn open(out: &Path, dae: &Path, settings: &Settings) -> std::io::Result<Entry> {
        let key = key_of_file(dae, settings)?;
        Ok(Entry {
            pack: pack_path(out, dae, &key),
            out: out.to_path_buf(),
            dae: dae.to_path_buf(),
            settings: *settings,
            key,
        })
    }

    /// The key (see the module doc).
    pub fn key(&self) -> &Key {
        &self.key
    }

    /// The pack's path, `<out>/<stem>-<key16>.pack`.
    pub fn pack(&self) -> &Path {
        &self.pack
    }

    /// Whether the pack must be cooked, and why: from the pack's header and, when it is
    /// missing, the source's previous manifest record.
    pub fn decide(&self, force: bool) -> Decision {
        if force {
            return Decision::Cook(Reason::Forced);
        }
        let name = || {
            self.pack
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        match pack_state(&self.pack) {
            PackState::Valid => return Decision::UpToDate,
            PackState::Damaged => return Decision::Cook(Reason::Damaged { pack: name() }),
            PackState::Missing => {}
        }
        let key = self.key.short();
        let Some(prev) = previous(&self.out, &self.dae, &self.settings) else {
            return Decision::Cook(Reason::FirstCook { key });
        };
        if prev.key == self.key.hex() {
            return Decision::Cook(Reason::Removed { pack: name() });
        }
        Decision::Cook(Reason::Changed {
            key,
            changes: changes(&prev, &self.key),
            previous: prev.key,
        })
    }

    /// The lines `--why` adds to a decision: the key, and for [`Reason::Changed`] the previous
    /// key and each changed input with its old and new hash.
    pub fn details(&self, decision: &Decision) -> Vec<String> {
        let mut out = vec![format!("key {}", self.key.hex())];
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
        let bytes = read_file(&self.dae)?;
        let hash = self.key.inputs.first().and_then(|i| i.hash);
        if hash != Some(*blake3::hash(&bytes).as_bytes()) {
            self.key = key(&self.dae, &bytes, &self.settings);
            self.pack = pack_path(&self.out, &self.dae, &self.key);
        }
        Ok(bytes)
    }

    /// Writes the cooked pack atomically under its name ([`write_atomic`]) and records the
    /// cook in the manifest, which removes the pack it replaces. Failing to update
    /// the manifest only costs a log detail: it is returned as a warning.
    pub fn commit(&self, pack_bytes: &[u8]) -> crate::Result<Option<String>> {
        write_atomic(&self.pack, pack_bytes).map_err(|e| crate::CookError::Write {
            file: self.pack.clone(),
            message: e.to_string(),
        })?;
        Ok(
            record(&self.out, &self.dae, &self.settings, &self.key, &self.pack)
                .err()
                .map(|e| {
                    format!(
                        "{}: cannot update the cache manifest: {e}",
                        self.out.display()
                    )
                }),
        )
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::{TextureEncoding, TextureQuality};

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
        };
        let a = key(&plain, text, &Settings::default());
        assert_eq!(a, key(&plain, text, &fast_rgba8));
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
    fn decisions_say_what_changed() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("cache");
        let s = Settings::default();
        std::fs::write(dir.path().join("t.png"), b"v1").unwrap();
        let (path, bytes) = dae(dir.path(), "t.png");
        let e1 = Entry::open(&out, &path, &s).unwrap();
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
        let e3 = Entry::open(&out, &path, &rgba8).unwrap();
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
}
