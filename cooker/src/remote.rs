//! The remote cache behind the local one (`cooker build --remote-cache URL`): a shared store of
//! packs by cache key, through [`object_store`] (local folders and memory in every build; S3 and
//! S3-compatible stores, Azure, GCS and HTTP/WebDAV with the cargo features `s3`, `azure`, `gcp`,
//! `http`, or `cloud` for all four). docs/REMOTE_CACHE.md is the user's guide.
//!
//! # Layout
//!
//! Under the URL's path, each key has two objects, named by all 64 hex digits of the key
//! ([`crate::cache::Key::hex`]; the key covers everything the pack depends on and nothing of the
//! machine, so two checkouts of a project in different folders share keys):
//!
//! - `KEY.pack`: the pack, byte for byte as the local cache holds it;
//! - `KEY.json`: its record, `{"version": 1, "key": KEY, "pack_bytes": N, "pack_blake3": HEX,
//!   "format_version": V, "cooker_version": "…"}`, written after the pack (a reader that finds a
//!   record without its pack, or a pack without its record, sees a miss).
//!
//! # The build's use of it
//!
//! Before a scene cooks (its local pack is missing or fails its checks, and not `--force`), the
//! record then the pack are fetched ([`Remote::fetch`]). The pack is used only when all of
//! these hold, and the local cache then gets it through the same atomic write as a cooked pack
//! (a locked temporary file, then a rename, then the manifest):
//!
//! 1. the record is one this cooker reads, for this key;
//! 2. the pack has the record's length and the record's blake3 hash;
//! 3. the pack's header hash matches its archive ([`shadelab_format::verify_hash`]), and it
//!    passes the player's checks ([`shadelab_format::check_pack_bytes`]: structure, references,
//!    ranges), the checks the player makes when it opens a pack;
//! 4. the pack says it was cooked from this key (its `source_hash`).
//!
//! Anything else is a miss or a failure: the scene cooks here, and its line says why. After a
//! cook the pack and then its record are uploaded ([`Remote::upload`]), unless the remote is
//! read-only (`--remote-read-only`). On a hit the record is written again (a few hundred bytes),
//! so its last-modified time is the last use of the pack: [`Remote::prune`] evicts by it.
//!
//! # Trust
//!
//! The hash checks prove that the pack is the one its record names, whole and undamaged (a
//! truncated or corrupted transfer, a half-written object, bit rot). They do not prove who wrote
//! it: anyone who can write to the store can put any pack that passes the player's checks under
//! any key, with a matching record. The store is trusted as far as the team that writes it;
//! grant write access as you would commit access.
//!
//! # Failures
//!
//! A missing, slow or failing remote never fails a cook. Every request (and every wait for the
//! next piece of a download) must be answered within the timeout (`--remote-timeout`,
//! [`DEFAULT_TIMEOUT`]); a request that errs or times out makes the scene cook here, and turns
//! the remote off for the rest of the build, so a dead store costs one timeout, not one per
//! scene. A failed upload turns off only the uploads. A pack that fails its verification is not
//! a failure of the store: that scene cooks here and its upload replaces the bad pack.
//!
//! The runtime is a current-thread tokio runtime created with the [`Remote`] (only when a
//! remote is given: a plain cook starts no runtime); the build's worker threads each block on
//! their own request.

use crate::cache::{hex, Key};
use futures_util::StreamExt as _;
use object_store::path::Path as StorePath;
use object_store::{ObjectStore, ObjectStoreExt as _, PutPayload};
use serde_json::{json, Value};
use std::fmt;
use std::future::Future;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The default of `--remote-timeout`: no answer to a request within this long is a failure.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(5);

/// The record's format.
const RECORD_VERSION: u64 = 1;

/// A record bigger than this is not one of ours.
const RECORD_MAX: usize = 64 << 10;

/// Uploads bigger than this go in parts of this size (each part one request, so that the
/// timeout bounds a request, not the whole transfer).
const PART: usize = 8 << 20;

/// A remote cache: a store, the path of the cache in it, and the runtime that drives it.
pub struct Remote {
    store: Arc<dyn ObjectStore>,
    prefix: StorePath,
    /// The URL as the log shows it (no credentials, no query).
    name: String,
    timeout: Duration,
    read_only: bool,
    runtime: tokio::runtime::Runtime,
    /// Why the remote was turned off for the rest of the build.
    off: Mutex<Option<String>>,
    /// Why uploads were turned off for the rest of the build.
    uploads_off: Mutex<Option<String>>,
    counts: Counts,
}

#[derive(Default)]
struct Counts {
    fetched: AtomicU64,
    fetched_bytes: AtomicU64,
    fetch_ns: AtomicU64,
    missed: AtomicU64,
    rejected: AtomicU64,
    failed: AtomicU64,
    uploaded: AtomicU64,
    uploaded_bytes: AtomicU64,
    upload_ns: AtomicU64,
}

// A panic in a cook (caught per scene, `build::guarded`) leaves a `Remote` usable: its state is
// counters and two reasons behind mutexes that no code holds across anything that can panic. So
// `build::Options`, which holds one, can cross `catch_unwind` as it did before (the store behind
// `dyn ObjectStore` is not `RefUnwindSafe` by itself).
impl std::panic::RefUnwindSafe for Remote {}
impl std::panic::UnwindSafe for Remote {}

impl fmt::Debug for Remote {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Remote")
            .field("name", &self.name)
            .field("timeout", &self.timeout)
            .field("read_only", &self.read_only)
            .finish_non_exhaustive()
    }
}

/// A remote that cannot be used at all: the URL is malformed, or names a kind of store this
/// build does not include. (A store that is unreachable is not an error here: it is found out,
/// and fallen back from, by the first request.)
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    #[error("--remote-cache {url}: {message}")]
    Url { url: String, message: String },
    #[error("cannot start the remote cache's runtime: {0}")]
    Runtime(std::io::Error),
}

/// What a lookup found.
#[derive(Debug)]
pub enum Fetch {
    /// A verified pack for the key.
    Hit(Hit),
    /// The store has no pack for the key (or only half of one: a record or a pack alone).
    Miss,
    /// The store has a pack for the key that is not used: it fails the verification (said).
    Rejected(String),
    /// The store did not answer, or answered with an error (said); the remote is now off.
    Failed(String),
    /// The remote was turned off earlier in the build (the reason is in [`Remote::summary`]).
    Off,
}

/// A verified pack from the store.
#[derive(Debug)]
pub struct Hit {
    pub bytes: Vec<u8>,
    /// The pack's warnings (those of its cook).
    pub warnings: Vec<String>,
    /// It has at least one mesh instance.
    pub drawable: bool,
    pub seconds: f64,
}

/// One key's objects in the store, for [`Remote::prune`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stored {
    pub key: String,
    /// Bytes of the pack and the record together.
    pub bytes: u64,
    /// The record's last-modified time (its upload, or the last hit), seconds since the epoch;
    /// the pack's when there is no record.
    pub last_used: i64,
}

/// What [`Remote::prune`] did.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Pruned {
    /// Keys and bytes in the store before.
    pub keys: usize,
    pub bytes: u64,
    /// Keys removed (least recently used first), and their bytes.
    pub removed: Vec<Stored>,
    pub removed_bytes: u64,
}

impl Remote {
    /// Opens the store at `url` ([`object_store::parse_url_opts`], with the process environment
    /// as options: `AWS_ACCESS_KEY_ID`, `AWS_ENDPOINT`, `AZURE_STORAGE_ACCOUNT_NAME`,
    /// `GOOGLE_SERVICE_ACCOUNT`…, see docs/REMOTE_CACHE.md). A URL without a scheme is a local
    /// folder. Nothing is sent to the store yet.
    pub fn open(url: &str, timeout: Duration, read_only: bool) -> Result<Remote, RemoteError> {
        let bad = |message: String| RemoteError::Url {
            url: url.to_string(),
            message,
        };
        let parsed = parse_url(url).map_err(bad)?;
        let (store, prefix) = object_store::parse_url_opts(&parsed, std::env::vars())
            .map_err(|e| bad(store_kind_error(&parsed, e)))?;
        Remote::with_store(
            Arc::from(store),
            prefix,
            &shown(&parsed),
            timeout,
            read_only,
        )
    }

    /// A remote over any store (the tests use [`object_store::memory::InMemory`] and failing
    /// wrappers); `name` is what the log calls it.
    pub fn with_store(
        store: Arc<dyn ObjectStore>,
        prefix: StorePath,
        name: &str,
        timeout: Duration,
        read_only: bool,
    ) -> Result<Remote, RemoteError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(RemoteError::Runtime)?;
        Ok(Remote {
            store,
            prefix,
            name: name.to_string(),
            timeout,
            read_only,
            runtime,
            off: Mutex::new(None),
            uploads_off: Mutex::new(None),
            counts: Counts::default(),
        })
    }

    /// The URL as the log shows it.
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    fn pack_path(&self, key: &str) -> StorePath {
        self.prefix.clone().join(format!("{key}.pack"))
    }

    fn record_path(&self, key: &str) -> StorePath {
        self.prefix.clone().join(format!("{key}.json"))
    }

    /// Why the remote is off for the rest of the build, if it is.
    pub fn off(&self) -> Option<String> {
        self.off.lock().unwrap().clone()
    }

    fn turn_off(&self, why: &str) {
        let mut off = self.off.lock().unwrap();
        if off.is_none() {
            *off = Some(why.to_string());
        }
    }

    /// Runs `f` with the timeout: "timed out after N s" when it does not finish in time.
    async fn timed<T>(
        &self,
        what: &str,
        f: impl Future<Output = object_store::Result<T>>,
    ) -> Result<T, Failure> {
        match tokio::time::timeout(self.timeout, f).await {
            Err(_) => Err(Failure::Store(format!(
                "{what}: no answer within {} (--remote-timeout)",
                seconds(self.timeout)
            ))),
            Ok(Err(object_store::Error::NotFound { .. })) => Err(Failure::NotFound),
            Ok(Err(e)) => Err(Failure::Store(format!("{what}: {e}"))),
            Ok(Ok(v)) => Ok(v),
        }
    }

    /// Reads the object at `path` whole, each piece within the timeout, refusing more than
    /// `limit` bytes.
    async fn read(&self, what: &str, path: &StorePath, limit: u64) -> Result<Vec<u8>, Failure> {
        let got = self.timed(what, self.store.get(path)).await?;
        if got.range.end.saturating_sub(got.range.start) > limit {
            return Err(Failure::Invalid(format!(
                "{what}: longer than the {} its record gives",
                size(limit)
            )));
        }
        let (range, got) = match got.payload {
            // A local file (a `file://` store, a mounted share): read in big pieces, not in
            // the 8 KiB steps of `GetResult::into_stream` (a blocking-pool round trip each).
            object_store::GetResultPayload::File(file, _) => {
                return self.read_file(what, file, got.range).await
            }
            payload => (
                got.range,
                object_store::GetResult {
                    payload,
                    meta: got.meta,
                    range: Default::default(),
                    attributes: got.attributes,
                    extensions: got.extensions,
                },
            ),
        };
        let mut out = Vec::with_capacity(range.end.saturating_sub(range.start) as usize);
        let mut stream = got.into_stream();
        loop {
            let piece = match tokio::time::timeout(self.timeout, stream.next()).await {
                Err(_) => {
                    return Err(Failure::Store(format!(
                        "{what}: no data for {} after {} (--remote-timeout)",
                        seconds(self.timeout),
                        size(out.len() as u64)
                    )))
                }
                Ok(None) => break,
                Ok(Some(Err(e))) => {
                    return Err(Failure::Store(format!(
                        "{what}: failed after {}: {e}",
                        size(out.len() as u64)
                    )))
                }
                Ok(Some(Ok(piece))) => piece,
            };
            if out.len() as u64 + piece.len() as u64 > limit {
                return Err(Failure::Invalid(format!(
                    "{what}: longer than the {} its record gives",
                    size(limit)
                )));
            }
            out.extend_from_slice(&piece);
        }
        Ok(out)
    }

    /// [`Remote::read`] of a local file: 4 MiB a piece on the blocking pool, each piece
    /// within the timeout.
    async fn read_file(
        &self,
        what: &str,
        file: std::fs::File,
        range: std::ops::Range<u64>,
    ) -> Result<Vec<u8>, Failure> {
        use std::io::{Read as _, Seek as _};
        const PIECE: u64 = 4 << 20;
        let total = range.end.saturating_sub(range.start);
        let mut out = Vec::with_capacity(total as usize);
        let mut file = Some(file);
        let mut first = true;
        while (out.len() as u64) < total {
            let want = (total - out.len() as u64).min(PIECE) as usize;
            let Some(mut f) = file.take() else { break };
            let seek = first.then_some(range.start);
            first = false;
            let task = tokio::task::spawn_blocking(move || {
                if let Some(at) = seek {
                    f.seek(std::io::SeekFrom::Start(at))?;
                }
                let mut buf = vec![0u8; want];
                let n = f.read(&mut buf)?;
                buf.truncate(n);
                Ok::<_, std::io::Error>((f, buf))
            });
            let piece = match tokio::time::timeout(self.timeout, task).await {
                Err(_) => {
                    return Err(Failure::Store(format!(
                        "{what}: no data for {} after {} (--remote-timeout)",
                        seconds(self.timeout),
                        size(out.len() as u64)
                    )))
                }
                Ok(Err(e)) => return Err(Failure::Store(format!("{what}: {e}"))),
                Ok(Ok(Err(e))) => {
                    return Err(Failure::Store(format!(
                        "{what}: failed after {}: {e}",
                        size(out.len() as u64)
                    )))
                }
                Ok(Ok(Ok((f, piece)))) => {
                    file = Some(f);
                    piece
                }
            };
            if piece.is_empty() {
                // Shorter than the store said: the length check of the verification says so.
                break;
            }
            out.extend_from_slice(&piece);
        }
        Ok(out)
    }

    /// Looks up the pack of `key` (see the module doc): a verified pack, a miss, a rejected
    /// pack or a failure of the store, each said.
    pub fn fetch(&self, key: &Key) -> Fetch {
        if self.off().is_some() {
            return Fetch::Off;
        }
        let start = Instant::now();
        let k = key.hex();
        let out = self.runtime.block_on(async {
            let record = self
                .read(
                    "reading the record",
                    &self.record_path(&k),
                    RECORD_MAX as u64,
                )
                .await?;
            let record = Record::parse(&record, &k).map_err(Failure::Invalid)?;
            let pack = self
                .read("reading the pack", &self.pack_path(&k), record.pack_bytes)
                .await?;
            let checked = verify(&pack, &record, key).map_err(Failure::Invalid)?;
            if !self.read_only {
                // The record's last-modified time says when the pack was last used (for
                // `prune`). Best effort: a store that refuses it still served the pack.
                let _ = self
                    .timed(
                        "touching the record",
                        self.store
                            .put(&self.record_path(&k), record.to_json().into()),
                    )
                    .await;
            }
            Ok((pack, checked))
        });
        let counts = &self.counts;
        match out {
            Ok((bytes, (warnings, drawable))) => {
                counts.fetched.fetch_add(1, Ordering::Relaxed);
                counts
                    .fetched_bytes
                    .fetch_add(bytes.len() as u64, Ordering::Relaxed);
                counts
                    .fetch_ns
                    .fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
                Fetch::Hit(Hit {
                    bytes,
                    warnings,
                    drawable,
                    seconds: start.elapsed().as_secs_f64(),
                })
            }
            Err(Failure::NotFound) => {
                counts.missed.fetch_add(1, Ordering::Relaxed);
                Fetch::Miss
            }
            Err(Failure::Invalid(why)) => {
                counts.rejected.fetch_add(1, Ordering::Relaxed);
                Fetch::Rejected(why)
            }
            Err(Failure::Store(why)) => {
                counts.failed.fetch_add(1, Ordering::Relaxed);
                self.turn_off(&why);
                Fetch::Failed(why)
            }
        }
    }

    /// Uploads a pack cooked here under `key`: the pack, then its record. `Ok(false)` when
    /// nothing was sent (read-only, or the remote or its uploads are off).
    pub fn upload(&self, key: &Key, pack: &[u8]) -> Result<bool, String> {
        if self.read_only || self.off().is_some() || self.uploads_off.lock().unwrap().is_some() {
            return Ok(false);
        }
        let start = Instant::now();
        let k = key.hex();
        let record = Record::of(&k, pack);
        let out = self.runtime.block_on(async {
            self.put(&self.pack_path(&k), pack).await?;
            self.timed(
                "uploading the record",
                self.store
                    .put(&self.record_path(&k), record.to_json().into()),
            )
            .await
            .map(|_| ())
        });
        match out {
            Ok(()) => {
                let counts = &self.counts;
                counts.uploaded.fetch_add(1, Ordering::Relaxed);
                counts
                    .uploaded_bytes
                    .fetch_add(pack.len() as u64, Ordering::Relaxed);
                counts
                    .upload_ns
                    .fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
                Ok(true)
            }
            Err(f) => {
                let why = match f {
                    Failure::NotFound => "uploading: the store says not found".to_string(),
                    Failure::Store(why) | Failure::Invalid(why) => why,
                };
                let mut off = self.uploads_off.lock().unwrap();
                if off.is_none() {
                    *off = Some(why.clone());
                }
                Err(why)
            }
        }
    }

    /// One object, in one request up to [`PART`] bytes, else in parts of that size.
    async fn put(&self, path: &StorePath, bytes: &[u8]) -> Result<(), Failure> {
        let what = "uploading the pack";
        if bytes.len() <= PART {
            let payload = PutPayload::from(bytes.to_vec());
            return self
                .timed(what, self.store.put(path, payload))
                .await
                .map(|_| ());
        }
        let mut upload = self.timed(what, self.store.put_multipart(path)).await?;
        for part in bytes.chunks(PART) {
            let sent = self
                .timed(what, upload.put_part(PutPayload::from(part.to_vec())))
                .await;
            if let Err(e) = sent {
                let _ = tokio::time::timeout(self.timeout, upload.abort()).await;
                return Err(e);
            }
        }
        self.timed(what, upload.complete()).await.map(|_| ())
    }

    /// Every key in the store, with its bytes and last use.
    pub fn list(&self) -> Result<Vec<Stored>, String> {
        self.runtime.block_on(async {
            let mut stream = self.store.list(Some(&self.prefix));
            // key → (bytes, record's last-modified, pack's last-modified)
            let mut keys: std::collections::BTreeMap<String, (u64, Option<i64>, Option<i64>)> =
                Default::default();
            loop {
                let meta = match tokio::time::timeout(self.timeout, stream.next()).await {
                    Err(_) => {
                        return Err(format!(
                            "listing {}: no answer within {} (--remote-timeout)",
                            self.name,
                            seconds(self.timeout)
                        ))
                    }
                    Ok(None) => break,
                    Ok(Some(Err(e))) => return Err(format!("listing {}: {e}", self.name)),
                    Ok(Some(Ok(meta))) => meta,
                };
                // Only our objects, directly under the prefix: KEY.pack and KEY.json.
                if meta.location.parts_count() != self.prefix.parts_count() + 1 {
                    continue;
                }
                let Some((key, ext)) = meta.location.filename().and_then(|n| n.split_once('.'))
                else {
                    continue;
                };
                if !is_key(key) || !matches!(ext, "pack" | "json") {
                    continue;
                }
                let e = keys.entry(key.to_string()).or_default();
                e.0 += meta.size;
                let t = meta.last_modified.timestamp();
                if ext == "json" {
                    e.1 = Some(t);
                } else {
                    e.2 = Some(t);
                }
            }
            Ok(keys
                .into_iter()
                .map(|(key, (bytes, record, pack))| Stored {
                    key,
                    bytes,
                    last_used: record.or(pack).unwrap_or(0),
                })
                .collect())
        })
    }

    /// Removes the least recently used keys (by their record's last-modified time, see the
    /// module doc) until the store holds at most `max_bytes`; `dry_run` only says which.
    /// Each key's record goes before its pack, so no reader finds a record without its pack
    /// for longer than a request.
    pub fn prune(&self, max_bytes: u64, dry_run: bool) -> Result<Pruned, String> {
        let mut stored = self.list()?;
        let mut out = Pruned {
            keys: stored.len(),
            bytes: stored.iter().map(|s| s.bytes).sum(),
            ..Pruned::default()
        };
        // Oldest first; ties by key, so the choice is deterministic.
        stored.sort_by(|a, b| (a.last_used, &a.key).cmp(&(b.last_used, &b.key)));
        let mut total = out.bytes;
        for s in stored {
            if total <= max_bytes {
                break;
            }
            if !dry_run {
                self.runtime.block_on(async {
                    for path in [self.record_path(&s.key), self.pack_path(&s.key)] {
                        match self.timed("removing", self.store.delete(&path)).await {
                            Ok(()) | Err(Failure::NotFound) => {}
                            Err(Failure::Store(e) | Failure::Invalid(e)) => {
                                return Err(format!("{} {path}: {e}", self.name))
                            }
                        }
                    }
                    Ok(())
                })?;
            }
            total -= s.bytes;
            out.removed_bytes += s.bytes;
            out.removed.push(s);
        }
        Ok(out)
    }

    /// The build's account of the remote, one line: what was fetched and uploaded, and why it
    /// was turned off if it was.
    pub fn summary(&self) -> String {
        let c = &self.counts;
        let n = |a: &AtomicU64| a.load(Ordering::Relaxed);
        let mut parts = vec![format!(
            "{} fetched ({}, {:.2} s)",
            n(&c.fetched),
            size(n(&c.fetched_bytes)),
            n(&c.fetch_ns) as f64 / 1e9
        )];
        if !self.read_only {
            parts.push(format!(
                "{} uploaded ({}, {:.2} s)",
                n(&c.uploaded),
                size(n(&c.uploaded_bytes)),
                n(&c.upload_ns) as f64 / 1e9
            ));
        }
        parts.push(format!("{} not there", n(&c.missed)));
        if n(&c.rejected) > 0 {
            parts.push(format!("{} rejected", n(&c.rejected)));
        }
        let mut line = format!(
            "remote cache {}{}: {}",
            self.name,
            if self.read_only { " (read-only)" } else { "" },
            parts.join(", ")
        );
        if let Some(why) = self.off() {
            line += &format!("; off after a failure, the scenes after it cooked here: {why}");
        } else if let Some(why) = self.uploads_off.lock().unwrap().as_ref() {
            line += &format!("; uploads off after a failure: {why}");
        }
        line
    }
}

/// Why a request gave no pack.
enum Failure {
    NotFound,
    /// The store answered with something we do not use.
    Invalid(String),
    /// The store failed or did not answer in time.
    Store(String),
}

/// The key's record in the store (see the module doc).
#[derive(Debug, Clone, PartialEq, Eq)]
struct Record {
    key: String,
    pack_bytes: u64,
    pack_blake3: String,
}

impl Record {
    fn of(key: &str, pack: &[u8]) -> Record {
        Record {
            key: key.to_string(),
            pack_bytes: pack.len() as u64,
            pack_blake3: blake3::Hash::from(shadelab_format::hash_bytes(pack))
                .to_hex()
                .to_string(),
        }
    }

    fn to_json(&self) -> Vec<u8> {
        let v = json!({
            "version": RECORD_VERSION,
            "key": self.key,
            "pack_bytes": self.pack_bytes,
            "pack_blake3": self.pack_blake3,
            "format_version": shadelab_format::FORMAT_VERSION,
            "cooker_version": env!("CARGO_PKG_VERSION"),
        });
        let mut text = serde_json::to_vec_pretty(&v).unwrap_or_default();
        text.push(b'\n');
        text
    }

    fn parse(bytes: &[u8], key: &str) -> Result<Record, String> {
        let v: Value =
            serde_json::from_slice(bytes).map_err(|e| format!("its record is not JSON: {e}"))?;
        let version = v.get("version").and_then(Value::as_u64);
        if version != Some(RECORD_VERSION) {
            return Err(format!(
                "its record has version {}, this cooker reads version {RECORD_VERSION}",
                v.get("version")
                    .map_or("none".to_string(), Value::to_string)
            ));
        }
        let field = |name: &str| {
            v.get(name)
                .ok_or_else(|| format!("its record has no \"{name}\""))
        };
        let record = Record {
            key: field("key")?.as_str().unwrap_or_default().to_string(),
            pack_bytes: field("pack_bytes")?
                .as_u64()
                .ok_or("its record's \"pack_bytes\" is not a count")?,
            pack_blake3: field("pack_blake3")?
                .as_str()
                .unwrap_or_default()
                .to_string(),
        };
        if record.key != key {
            return Err(format!(
                "its record is for key {}",
                record.key.get(..16).unwrap_or(&record.key)
            ));
        }
        if !is_key(&record.pack_blake3) {
            return Err("its record's \"pack_blake3\" is not 64 hex digits".into());
        }
        Ok(record)
    }
}

/// Checks a downloaded pack against its record and `key` (steps 2 to 4 of the module doc);
/// returns its warnings and whether it has something to draw.
fn verify(pack: &[u8], record: &Record, key: &Key) -> Result<(Vec<String>, bool), String> {
    if pack.len() as u64 != record.pack_bytes {
        return Err(format!(
            "the pack is {} bytes, its record says {}",
            pack.len(),
            record.pack_bytes
        ));
    }
    if blake3::Hash::from(shadelab_format::hash_bytes(pack))
        .to_hex()
        .as_str()
        != record.pack_blake3
    {
        return Err("the pack's blake3 hash does not match its record".into());
    }
    let mut aligned = rkyv::util::AlignedVec::<16>::with_capacity(pack.len());
    aligned.extend_from_slice(pack);
    shadelab_format::verify_hash(&aligned).map_err(|e| format!("the pack fails its check: {e}"))?;
    shadelab_format::check_pack_bytes(&aligned)
        .map_err(|e| format!("the pack fails the player's checks: {e}"))?;
    let archived = shadelab_format::access(&aligned).map_err(|e| e.to_string())?;
    if archived.source_hash != key.hash {
        return Err(format!(
            "the pack was cooked from key {}",
            &hex(&archived.source_hash)[..16]
        ));
    }
    let warnings = archived
        .warnings
        .iter()
        .map(|w| w.as_str().to_string())
        .collect();
    Ok((warnings, !archived.mesh_instances.is_empty()))
}

/// 64 lower-case hex digits.
fn is_key(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

/// `url` as a URL; one without a scheme (or with a Windows drive letter) is a local folder.
fn parse_url(url: &str) -> Result<url::Url, String> {
    match url::Url::parse(url) {
        Ok(u) if u.scheme().len() > 1 => Ok(u),
        _ => {
            let path = std::path::absolute(url).map_err(|e| e.to_string())?;
            url::Url::from_directory_path(&path)
                .map_err(|()| format!("{} cannot be a file:// URL", path.display()))
        }
    }
}

/// What the log calls a store: its URL without credentials or query.
fn shown(url: &url::Url) -> String {
    let mut u = url.clone();
    let _ = u.set_username("");
    let _ = u.set_password(None);
    u.set_query(None);
    u.set_fragment(None);
    u.to_string()
}

/// `parse_url_opts`' error, with what to do when the kind of store is not built in.
fn store_kind_error(url: &url::Url, e: object_store::Error) -> String {
    let text = e.to_string();
    if text.contains("feature for") {
        let feature = match url.scheme() {
            "s3" | "s3a" => "s3",
            "gs" => "gcp",
            "az" | "adl" | "azure" | "abfs" | "abfss" => "azure",
            _ if url.host_str().is_some_and(|h| h.contains("windows.net")) => "azure",
            _ if url.host_str().is_some_and(|h| {
                h.ends_with("amazonaws.com") || h.ends_with("r2.cloudflarestorage.com")
            }) =>
            {
                "s3"
            }
            _ => "http",
        };
        return format!(
            "this cooker was built without this kind of store; build it with \
             `cargo build --release -p shadelab-cooker --features {feature}` (or `cloud`)"
        );
    }
    text
}

/// A byte count for the log: `512 B`, `12.3 kB`, `132.0 MB`.
pub fn size(n: u64) -> String {
    match n {
        0..1_000 => format!("{n} B"),
        1_000..1_000_000 => format!("{:.1} kB", n as f64 / 1e3),
        1_000_000..1_000_000_000 => format!("{:.1} MB", n as f64 / 1e6),
        _ => format!("{:.2} GB", n as f64 / 1e9),
    }
}

/// A duration for the log: `5 s`, `0.25 s`.
fn seconds(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s.fract() == 0.0 {
        format!("{s:.0} s")
    } else {
        format!("{s} s")
    }
}

/// Parses a size for `--max-size`: bytes, or with a unit `k`, `M`, `G`, `T` (powers of 1000),
/// `KiB`, `MiB`, `GiB`, `TiB` (powers of 1024), `B` optional (`500M`, `20GB`, `1.5TiB`).
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let number: f64 = number
        .parse()
        .map_err(|_| format!("{s:?} is not a size (e.g. 500M, 20G, 1.5TiB)"))?;
    let scale: f64 = match unit.trim().to_ascii_lowercase().trim_end_matches('b') {
        "" => 1.0,
        "k" => 1e3,
        "m" => 1e6,
        "g" => 1e9,
        "t" => 1e12,
        "ki" => 1024.0,
        "mi" => 1024.0 * 1024.0,
        "gi" => 1024.0 * 1024.0 * 1024.0,
        "ti" => 1024.0 * 1024.0 * 1024.0 * 1024.0,
        _ => {
            return Err(format!(
                "{s:?}: unknown unit {unit:?} (use k, M, G, T or KiB, MiB, GiB, TiB)"
            ))
        }
    };
    Ok((number * scale).round() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_and_without_units() {
        assert_eq!(parse_size("1234"), Ok(1234));
        assert_eq!(parse_size("500M"), Ok(500_000_000));
        assert_eq!(parse_size("20GB"), Ok(20_000_000_000));
        assert_eq!(parse_size("1.5KiB"), Ok(1536));
        assert_eq!(parse_size("2 MiB"), Ok(2 << 20));
        assert!(parse_size("lots").unwrap_err().contains("not a size"));
        assert!(parse_size("5 parsecs")
            .unwrap_err()
            .contains("unknown unit"));
    }

    #[test]
    fn a_record_is_read_back_and_checked_against_its_key() {
        let key = "ab".repeat(32);
        let record = Record::of(&key, b"pack bytes");
        assert_eq!(Record::parse(&record.to_json(), &key), Ok(record.clone()));
        let other = "cd".repeat(32);
        let e = Record::parse(&record.to_json(), &other).unwrap_err();
        assert!(e.contains("is for key abababab"), "{e}");
        let e = Record::parse(b"{\"version\": 7}", &key).unwrap_err();
        assert!(e.contains("version 7"), "{e}");
        let e = Record::parse(b"not json", &key).unwrap_err();
        assert!(e.contains("not JSON"), "{e}");
    }

    #[test]
    fn urls_without_a_scheme_are_local_folders() {
        let u = parse_url("some/dir").unwrap();
        assert_eq!(u.scheme(), "file");
        assert!(u.path().ends_with("/some/dir/"), "{u}");
        let u = parse_url("s3://bucket/cache").unwrap();
        assert_eq!((u.scheme(), u.host_str()), ("s3", Some("bucket")));
        let shown = shown(&url::Url::parse("https://user:secret@host/x?sig=abc").unwrap());
        assert_eq!(shown, "https://host/x");
    }
}
