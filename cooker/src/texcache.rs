//! The texture cache: a texture is encoded once per content and settings, whichever scenes use
//! it, and an edited scene re-cooks without encoding its unchanged textures again.
//!
//! # The key
//!
//! [`key`] is a blake3 hash over, each length-prefixed: a domain string ([`DOMAIN`]), the
//! texture code's version ([`ENCODER_VERSION`]) and the cooker's `CARGO_PKG_VERSION`, the
//! blake3 hash of the image file's bytes, its extension in lower case (the decoder falls back
//! on it when the content does not say the format), the usage ([`Usage::Color`]: sRGB colour,
//! filtered in linear light; [`Usage::Normal`]: a normal map, linear, renormalised), the mip
//! rule ([`MIPS`]: the full chain, area-weighted), the storage ([`TextureEncoding`]: BC7/BC5
//! or RGBA8) and, for BC7 only (BC colour), the quality
//! ([`TextureQuality`](crate::settings::TextureQuality); BC5 and RGBA8 have none). Not in the key: the image's id and URI (the pack records them beside the
//! cached levels), the scene, its folder, the time, the thread count.
//!
//! # The entries
//!
//! `<out>/textures/<64 hex digits of the key>.tex`, written atomically
//! ([`crate::cache::write_atomic`]: a locked temporary file, then rename), hold the texture's
//! size, format and every mip level, after a header of [`MAGIC`], the key and the blake3 hash
//! of the rest. An entry is verified on every read ([`Encoded::from_entry`]): a wrong magic,
//! another key, a hash that does not match or a structure that does not add up makes it
//! damaged, never used: the texture is encoded again and the entry rewritten, and `--why` says
//! so. A texture that cannot be read or decoded is not cached (its placeholder is cheap, and
//! its warning names the file as its scene does).
//!
//! # One encode per build
//!
//! Scenes cook in parallel, so two scenes that share a texture can ask for it at once. Each
//! key has one slot per build ([`TextureCache::request`]): the first request starts the job
//! (read the entry, or decode, build the chain, compress and store it) on the cache's own
//! thread pool, and every request of that key, the first included, waits for the slot. The
//! waits block the cook's threads outright, and the jobs never wait for anything, so no
//! work-stealing can stack a wait above the job it waits for. The texture pool has as many
//! threads as the build (`--jobs`, else one per core, or `RAYON_NUM_THREADS`): one large texture
//! keeps every core busy ([`crate::textures::compress_chain`]). A slot is dropped when its last
//! waiter has its texture; a later request reads the entry from disk.
//!
//! # Last use
//!
//! Reading an entry sets its modification time to now (explicitly: the access time is not
//! relied on), and the manifest records which entries each pack used and when the pack was
//! last needed ([`crate::cache`]); least-recently-used eviction takes the later of the two.

use crate::cache;
use crate::scene::Image;
use crate::settings::{Settings, TextureEncoding};
use crate::textures::{self, Usage};
use shadelab_format::{self as format, Blob, Mip, TextureFormat};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, OnceLock};

/// Domain separation for the key.
pub const DOMAIN: &str = "shadelab texture cache key v1";

/// The version of the texture code: bump it whenever the same image and settings would encode
/// to other bytes (decode, mips, compression), so that older entries are never used.
pub const ENCODER_VERSION: u32 = 1;

/// The mip rule in the key: the full chain to 1×1, each level the area-weighted average of the
/// texels it covers (see [`crate::textures`]).
pub const MIPS: &str = "full chain, area-weighted";

/// The first bytes of an entry.
pub const MAGIC: &[u8; 8] = b"SLTEXC01";

/// The cache's folder inside the pack folder.
pub const DIR: &str = "textures";

/// The extension of entries.
pub const EXTENSION: &str = "tex";

/// The texture cache's folder for a pack folder: `<out>/textures`.
pub fn dir_of(out: &Path) -> PathBuf {
    out.join(DIR)
}

/// The key of an image file's bytes (by their blake3 hash) cooked for `usage` with `settings`
/// (see the module doc).
pub fn key(content: &[u8; 32], extension: &str, usage: Usage, settings: &Settings) -> [u8; 32] {
    let mut h = blake3::Hasher::new();
    let field = |h: &mut blake3::Hasher, b: &[u8]| {
        h.update(&(b.len() as u64).to_le_bytes());
        h.update(b);
    };
    field(&mut h, DOMAIN.as_bytes());
    field(&mut h, &ENCODER_VERSION.to_le_bytes());
    field(&mut h, env!("CARGO_PKG_VERSION").as_bytes());
    field(&mut h, content);
    field(&mut h, extension.to_ascii_lowercase().as_bytes());
    field(
        &mut h,
        match usage {
            Usage::Color => b"colour, sRGB",
            Usage::Normal => b"normal map, linear",
        },
    );
    field(&mut h, MIPS.as_bytes());
    field(&mut h, settings.texture_format.name().as_bytes());
    // BC7's effort only: BC5 (normal maps) and RGBA8 have no quality knob.
    if settings.texture_format == TextureEncoding::Bc && usage == Usage::Color {
        field(&mut h, settings.texture_quality.name().as_bytes());
    }
    *h.finalize().as_bytes()
}

/// The entry's path for a key.
pub fn entry_path(dir: &Path, key: &[u8; 32]) -> PathBuf {
    dir.join(format!("{}.{EXTENSION}", cache::hex(key)))
}

/// Whether a file name is an entry's (`<64 hex>.tex`).
pub fn is_entry_name(name: &str) -> bool {
    name.strip_suffix(".tex")
        .is_some_and(|h| h.len() == 64 && h.bytes().all(|b| b.is_ascii_hexdigit()))
}

/// A cooked texture without its name: what an entry holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoded {
    pub width: u32,
    pub height: u32,
    pub format: TextureFormat,
    pub mips: Vec<Mip>,
}

fn format_code(f: TextureFormat) -> u8 {
    match f {
        TextureFormat::Bc7Srgb => 1,
        TextureFormat::Bc5Unorm => 2,
        TextureFormat::Rgba8Srgb => 3,
        TextureFormat::Rgba8Unorm => 4,
    }
}

fn format_of(code: u8) -> Option<TextureFormat> {
    Some(match code {
        1 => TextureFormat::Bc7Srgb,
        2 => TextureFormat::Bc5Unorm,
        3 => TextureFormat::Rgba8Srgb,
        4 => TextureFormat::Rgba8Unorm,
        _ => return None,
    })
}

impl Encoded {
    /// Decodes and cooks an image file's bytes (`path` gives the extension the decoder falls
    /// back on); None when they do not decode (the cook then stands a placeholder in).
    pub fn cook(bytes: &[u8], path: &Path, usage: Usage, settings: &Settings) -> Option<Encoded> {
        let rgba = textures::decode_bytes(bytes, path).ok()?;
        let (width, height) = rgba.dimensions();
        let (format, mips) = textures::build(rgba.as_raw(), width, height, usage, settings);
        Some(Encoded {
            width,
            height,
            format,
            mips,
        })
    }

    /// The pack's texture for an image.
    pub fn texture(&self, image: &Image) -> format::Texture {
        format::Texture {
            name: image.id.clone(),
            uri: image.uri.clone(),
            width: self.width,
            height: self.height,
            format: self.format,
            mips: self.mips.clone(),
            placeholder: false,
        }
    }

    /// The bytes of an entry under `key`: [`MAGIC`], the key, the blake3 hash of the payload,
    /// then the payload (little endian): width, height (u32), format (u8), mip count (u32),
    /// per mip its width, height and byte length (u32) and bytes.
    pub fn to_entry(&self, key: &[u8; 32]) -> Vec<u8> {
        let mut payload = Vec::new();
        payload.extend_from_slice(&self.width.to_le_bytes());
        payload.extend_from_slice(&self.height.to_le_bytes());
        payload.push(format_code(self.format));
        payload.extend_from_slice(&(self.mips.len() as u32).to_le_bytes());
        for m in &self.mips {
            payload.extend_from_slice(&m.width.to_le_bytes());
            payload.extend_from_slice(&m.height.to_le_bytes());
            payload.extend_from_slice(&m.data.len.to_le_bytes());
            payload.extend_from_slice(&m.data.to_bytes()[..m.data.len as usize]);
        }
        let mut out = Vec::with_capacity(72 + payload.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(key);
        out.extend_from_slice(blake3::hash(&payload).as_bytes());
        out.extend_from_slice(&payload);
        out
    }

    /// An entry read back, verified: the magic, the key, the payload's hash and its structure.
    /// The error says what is wrong.
    pub fn from_entry(bytes: &[u8], key: &[u8; 32]) -> Result<Encoded, String> {
        if bytes.len() < 72 || &bytes[..8] != MAGIC {
            return Err("not a texture cache entry (bad magic or too short)".into());
        }
        if &bytes[8..40] != key {
            return Err("its key is another texture's".into());
        }
        let payload = &bytes[72..];
        if blake3::hash(payload).as_bytes() != &bytes[40..72] {
            return Err("its hash does not match its content".into());
        }
        let mut r = Reader {
            bytes: payload,
            at: 0,
        };
        let width = r.u32()?;
        let height = r.u32()?;
        let format = format_of(r.take(1)?[0]).ok_or("its format is unknown")?;
        let count = r.u32()?;
        if count == 0 || count > 32 {
            return Err(format!("{count} mip levels"));
        }
        let mut mips = Vec::with_capacity(count as usize);
        for _ in 0..count {
            let (w, h, len) = (r.u32()?, r.u32()?, r.u32()?);
            mips.push(Mip {
                width: w,
                height: h,
                data: Blob::from_bytes(r.take(len as usize)?),
            });
        }
        let at = r.at;
        if at != payload.len() {
            return Err("it has bytes after its last level".into());
        }
        if mips[0].width != width || mips[0].height != height {
            return Err("its first level is not its size".into());
        }
        Ok(Encoded {
            width,
            height,
            format,
            mips,
        })
    }
}

/// Reads an entry's payload front to back.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let b = self
            .bytes
            .get(self.at..self.at.saturating_add(n))
            .ok_or_else(|| "its levels are cut short".to_string())?;
        self.at += n;
        Ok(b)
    }

    fn u32(&mut self) -> Result<u32, String> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
}

/// Where a texture of a cook came from, for `--why` and the counts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// Encoded by this request (and stored, unless `stored` says why not).
    Encoded { stored: Option<String> },
    /// Read from the cache folder, verified.
    Cached,
    /// Encoded once in this build for another request of the same key (another scene).
    Shared,
    /// The entry was damaged (`why`): not used, encoded again and rewritten.
    Reencoded { why: String },
}

/// What one texture request of a scene gave.
#[derive(Debug, Clone)]
pub struct Served {
    pub texture: format::Texture,
    pub key: [u8; 32],
    pub origin: Origin,
}

/// The build's texture counts ([`TextureCache::counts`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Encodes that ran (damaged entries encoded again included).
    pub encoded: u64,
    /// Textures read from the cache folder.
    pub cached: u64,
    /// Requests served by an encode or read of another request in the same build.
    pub shared: u64,
    /// Damaged entries found (each encoded again).
    pub damaged: u64,
}

type Outcome = Option<(Arc<Encoded>, Origin)>;

/// A key's slot and how many requests still wait on it.
type Waiting = (Arc<Slot>, usize);

/// One key's work in a build: filled once by its job, read by every waiter.
#[derive(Default)]
struct Slot {
    done: Mutex<Option<Outcome>>,
    ready: Condvar,
}

impl Slot {
    fn fill(&self, outcome: Outcome) {
        let mut done = self.done.lock().unwrap_or_else(|e| e.into_inner());
        *done = Some(outcome);
        self.ready.notify_all();
    }

    fn wait(&self) -> Outcome {
        let mut done = self.done.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(o) = done.as_ref() {
                return o.clone();
            }
            done = self.ready.wait(done).unwrap_or_else(|e| e.into_inner());
        }
    }
}

/// The texture cache of one build (see the module doc).
pub struct TextureCache {
    /// The entries' folder; None: nothing is stored or read, but each key is still encoded
    /// once per build.
    dir: Option<PathBuf>,
    jobs: usize,
    pool: OnceLock<Option<rayon::ThreadPool>>,
    /// Key → its slot and how many requests still wait on it.
    slots: Mutex<HashMap<[u8; 32], Waiting>>,
    /// Every key served in this build (eviction keeps them).
    used: Mutex<Vec<[u8; 32]>>,
    encoded: AtomicU64,
    cached: AtomicU64,
    shared: AtomicU64,
    damaged: AtomicU64,
}

impl TextureCache {
    /// A cache in `dir` (None: in memory only, for this build), whose jobs run on a pool of
    /// `jobs` threads (0: one per core, or `RAYON_NUM_THREADS`), started on the first miss.
    pub fn new(dir: Option<PathBuf>, jobs: usize) -> TextureCache {
        TextureCache {
            dir,
            jobs,
            pool: OnceLock::new(),
            slots: Mutex::new(HashMap::new()),
            used: Mutex::new(Vec::new()),
            encoded: AtomicU64::new(0),
            cached: AtomicU64::new(0),
            shared: AtomicU64::new(0),
            damaged: AtomicU64::new(0),
        }
    }

    /// The folder of the entries.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// What the build's requests did so far.
    pub fn counts(&self) -> Counts {
        Counts {
            encoded: self.encoded.load(Ordering::Relaxed),
            cached: self.cached.load(Ordering::Relaxed),
            shared: self.shared.load(Ordering::Relaxed),
            damaged: self.damaged.load(Ordering::Relaxed),
        }
    }

    /// The keys served in this build.
    pub fn used(&self) -> Vec<[u8; 32]> {
        self.used.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn pool(&self) -> Option<&rayon::ThreadPool> {
        self.pool
            .get_or_init(|| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(self.jobs)
                    .thread_name(|i| format!("cooker-textures-{i}"))
                    .build()
                    .ok()
            })
            .as_ref()
    }

    /// Starts (or joins) the work for one texture: `bytes` are the image file's, `path` where
    /// they were read. Call [`Pending::wait`] for the texture; start every request of a scene
    /// before waiting on any, so that they run side by side.
    pub fn request(
        self: &Arc<Self>,
        key: [u8; 32],
        bytes: Arc<Vec<u8>>,
        path: PathBuf,
        usage: Usage,
        settings: Settings,
    ) -> Pending {
        self.used
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(key);
        let mut slots = self.slots.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((slot, waiters)) = slots.get_mut(&key) {
            *waiters += 1;
            return Pending {
                cache: self.clone(),
                key,
                slot: slot.clone(),
                first: false,
            };
        }
        let slot = Arc::new(Slot::default());
        slots.insert(key, (slot.clone(), 1));
        drop(slots);
        let job = {
            let (cache, slot) = (self.clone(), slot.clone());
            move || slot.fill(cache.load_or_encode(&key, &bytes, &path, usage, &settings))
        };
        match self.pool() {
            Some(pool) => pool.spawn(job),
            // No pool (the system refused the threads): in this thread, before anyone waits.
            None => job(),
        }
        Pending {
            cache: self.clone(),
            key,
            slot,
            first: true,
        }
    }

    /// The job of a key: the verified entry, else a fresh encode (stored).
    fn load_or_encode(
        &self,
        key: &[u8; 32],
        bytes: &[u8],
        path: &Path,
        usage: Usage,
        settings: &Settings,
    ) -> Outcome {
        let entry = self.dir.as_ref().map(|d| entry_path(d, key));
        let mut damaged = None;
        if let Some(entry) = &entry {
            if let Ok(stored) = std::fs::read(entry) {
                match Encoded::from_entry(&stored, key) {
                    Ok(e) => {
                        touch(entry);
                        self.cached.fetch_add(1, Ordering::Relaxed);
                        return Some((Arc::new(e), Origin::Cached));
                    }
                    Err(why) => {
                        self.damaged.fetch_add(1, Ordering::Relaxed);
                        damaged = Some(format!(
                            "entry {} is damaged ({why})",
                            cache::hex(&key[..8])
                        ));
                    }
                }
            }
        }
        let encoded = Encoded::cook(bytes, path, usage, settings)?;
        self.encoded.fetch_add(1, Ordering::Relaxed);
        let stored = entry.as_ref().and_then(|entry| {
            cache::write_atomic(entry, &encoded.to_entry(key))
                .err()
                .map(|e| format!("not stored: {}: {e}", entry.display()))
        });
        let origin = match damaged {
            Some(why) => Origin::Reencoded {
                why: match stored {
                    Some(s) => format!("{why}; {s}"),
                    None => why,
                },
            },
            None => Origin::Encoded { stored },
        };
        Some((Arc::new(encoded), origin))
    }
}

/// Sets a file's modification time to now: the entry's recorded last use.
fn touch(path: &Path) {
    if let Ok(f) = std::fs::OpenOptions::new().append(true).open(path) {
        let _ = f.set_modified(std::time::SystemTime::now());
    }
}

/// A request started by [`TextureCache::request`].
pub struct Pending {
    cache: Arc<TextureCache>,
    key: [u8; 32],
    slot: Arc<Slot>,
    /// The request that started the job (the others are [`Origin::Shared`]).
    first: bool,
}

impl Pending {
    /// Blocks until the texture is there; None when the bytes did not decode.
    pub fn wait(self) -> Option<(Arc<Encoded>, Origin)> {
        let outcome = self.slot.wait();
        let mut slots = self.cache.slots.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((slot, waiters)) = slots.get_mut(&self.key) {
            if Arc::ptr_eq(slot, &self.slot) {
                *waiters -= 1;
                if *waiters == 0 {
                    slots.remove(&self.key);
                }
            }
        }
        drop(slots);
        let (encoded, origin) = outcome?;
        if self.first {
            Some((encoded, origin))
        } else {
            self.cache.shared.fetch_add(1, Ordering::Relaxed);
            Some((encoded, Origin::Shared))
        }
    }
}

/// The `--why` line of a served texture: `texture maps/t.png (colour): …`.
pub fn why_line(name: &str, usage: Usage, key: &[u8; 32], origin: &Origin) -> String {
    let kind = match usage {
        Usage::Color => "colour",
        Usage::Normal => "normal map",
    };
    let short = cache::hex(&key[..8]);
    let what = match origin {
        Origin::Encoded { stored: None } => {
            format!("encoded, stored in the texture cache as {short}")
        }
        Origin::Encoded { stored: Some(s) } => format!("encoded ({s})"),
        Origin::Cached => format!("from the texture cache ({short}), not encoded"),
        Origin::Shared => {
            format!(
                "from the texture cache ({short}): encoded once in this build for another scene"
            )
        }
        Origin::Reencoded { why } => {
            format!("texture cache {why}: not used, encoded again")
        }
    };
    format!("texture {name} ({kind}): {what}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::TextureQuality;

    fn settings(q: TextureQuality, f: TextureEncoding) -> Settings {
        Settings {
            texture_quality: q,
            texture_format: f,
            ..Settings::default()
        }
    }

    #[test]
    fn key_covers_content_usage_and_settings() {
        let a = [1u8; 32];
        let b = [2u8; 32];
        let s = settings(TextureQuality::Balanced, TextureEncoding::Bc);
        let k = key(&a, "png", Usage::Color, &s);
        assert_eq!(k, key(&a, "PNG", Usage::Color, &s));
        assert_ne!(k, key(&b, "png", Usage::Color, &s));
        assert_ne!(k, key(&a, "jpg", Usage::Color, &s));
        assert_ne!(k, key(&a, "png", Usage::Normal, &s));
        let fast = settings(TextureQuality::Fast, TextureEncoding::Bc);
        assert_ne!(k, key(&a, "png", Usage::Color, &fast));
        // Uncompressed storage does not depend on the BC7 quality.
        let r1 = settings(TextureQuality::Fast, TextureEncoding::Rgba8);
        let r2 = settings(TextureQuality::Best, TextureEncoding::Rgba8);
        assert_eq!(
            key(&a, "png", Usage::Color, &r1),
            key(&a, "png", Usage::Color, &r2)
        );
        assert_ne!(k, key(&a, "png", Usage::Color, &r1));
        // Nor does BC5.
        assert_eq!(
            key(&a, "png", Usage::Normal, &s),
            key(&a, "png", Usage::Normal, &fast)
        );
    }

    fn sample() -> Encoded {
        let mut rgba = Vec::new();
        for i in 0..(8 * 8u32) {
            rgba.extend_from_slice(&[(i * 3) as u8, (i * 7) as u8, 40, 255]);
        }
        let s = settings(TextureQuality::Fast, TextureEncoding::Bc);
        let (format, mips) = textures::build(&rgba, 8, 8, Usage::Color, &s);
        Encoded {
            width: 8,
            height: 8,
            format,
            mips,
        }
    }

    #[test]
    fn entries_round_trip_and_damage_is_found() {
        let e = sample();
        let k = [7u8; 32];
        let bytes = e.to_entry(&k);
        assert_eq!(Encoded::from_entry(&bytes, &k).unwrap(), e);
        assert!(Encoded::from_entry(&bytes, &[8u8; 32])
            .unwrap_err()
            .contains("key"));
        // Any flipped byte of the payload is caught by the hash.
        for at in [72, 80, bytes.len() - 1] {
            let mut bad = bytes.clone();
            bad[at] ^= 1;
            let err = Encoded::from_entry(&bad, &k).unwrap_err();
            assert!(err.contains("hash"), "{at}: {err}");
        }
        assert!(Encoded::from_entry(&bytes[..bytes.len() - 3], &k).is_err());
        assert!(Encoded::from_entry(b"SLTEXC01", &k).is_err());
    }

    #[test]
    fn is_entry_name_only_for_entries() {
        let k = [0xabu8; 32];
        let name = entry_path(Path::new("x"), &k);
        assert!(is_entry_name(name.file_name().unwrap().to_str().unwrap()));
        assert!(!is_entry_name("abc.tex"));
        assert!(!is_entry_name(&format!("{}.pack", cache::hex(&k))));
    }
}
