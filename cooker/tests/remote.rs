//! The remote cache (`cooker build --remote-cache URL`, cooker/src/remote.rs): two cooker
//! processes sharing one `file://` store, `object_store`'s in-memory store, and stores that fail
//! mid-transfer, truncate, corrupt, hang or refuse uploads. No test asserts a time: the slow
//! store never answers, and the test asserts what the cooker did about it.

mod common;

use common::{backdate, build, cooker, cube_dae, packs, png, stdout, temporaries, write, Look};
use futures_util::stream::{BoxStream, StreamExt as _};
use object_store::memory::InMemory;
use object_store::path::Path as StorePath;
use object_store::{
    CopyOptions, GetOptions, GetResult, GetResultPayload, ListResult, MultipartUpload, ObjectMeta,
    ObjectStore, ObjectStoreExt as _, PutMultipartOptions, PutOptions, PutPayload, PutResult,
};
use shadelab_cooker::build::{build_scenes, Options, Report, Status};
use shadelab_cooker::remote::Remote;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// Two scenes: a textured cube and a plain one.
fn scenes(dir: &Path) -> Vec<PathBuf> {
    png(&dir.join("t.png"), 8, 8, [10, 20, 30, 255]);
    let look = Look {
        diffuse: Some("t.png"),
        normal_map: None,
    };
    vec![
        write(&dir.join("a.dae"), &cube_dae(true, true, look)),
        write(&dir.join("b.dae"), &cube_dae(false, false, Look::default())),
    ]
}

fn read_packs(dir: &Path) -> Vec<(String, Vec<u8>)> {
    packs(dir)
        .into_iter()
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

fn store_files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

#[test]
fn two_cooker_processes_share_one_file_store() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    scenes(&src);
    let store = dir.path().join("store");
    let url = url::Url::from_directory_path(&store).unwrap().to_string();
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    let first = build(&[&src], &one, &["--remote-cache", &url], true);
    let log = stdout(&first);
    assert!(
        log.contains("2 scenes: 2 cooked, 0 fetched, 0 up to date, 0 failed"),
        "{log}"
    );
    assert_eq!(
        log.matches("not in the remote cache; uploaded").count(),
        2,
        "{log}"
    );
    // KEY.pack and KEY.json per scene, named by all 64 digits of the key.
    let objects = store_files(&store);
    assert_eq!(objects.len(), 4, "{objects:?}");
    assert!(objects.iter().all(|n| n.len() == 64 + 5), "{objects:?}");

    // The second process, with its own local cache, downloads instead of cooking.
    let second = build(&[&src], &two, &["--remote-cache", &url, "--why"], true);
    let log = stdout(&second);
    assert!(
        log.contains("2 scenes: 0 cooked, 2 fetched, 0 up to date, 0 failed"),
        "{log}"
    );
    assert_eq!(
        log.lines()
            .filter(|l| l.starts_with("fetched ") && l.contains("fetched from remote"))
            .count(),
        2,
        "{log}"
    );
    assert!(
        log.contains("why: not up to date here: no pack for key"),
        "{log}"
    );
    assert!(log.contains("2 fetched"), "{log}");
    assert_eq!(
        read_packs(&one),
        read_packs(&two),
        "the same packs, byte for byte"
    );
    assert!(temporaries(&two).is_empty());
    // The fetched packs are in the local cache's manifest: a build without the remote finds
    // them up to date.
    let third = build(&[&src], &two, &[], true);
    assert!(
        stdout(&third).contains("0 cooked, 2 up to date"),
        "{}",
        stdout(&third)
    );
    // A plain path works as a folder URL too; --force cooks here (and uploads again).
    let forced = build(
        &[&src],
        &two,
        &["--remote-cache", store.to_str().unwrap(), "--force"],
        true,
    );
    assert!(
        stdout(&forced).contains("2 cooked, 0 fetched"),
        "{}",
        stdout(&forced)
    );
}

#[test]
fn a_missing_or_broken_store_never_fails_the_cook() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    scenes(&src);
    // A folder that does not exist yet: a miss, and the upload creates it.
    let store = dir.path().join("new/store");
    let o = build(
        &[&src],
        &dir.path().join("one"),
        &["--remote-cache", store.to_str().unwrap()],
        true,
    );
    assert!(stdout(&o).contains("2 cooked"), "{}", stdout(&o));
    assert_eq!(store_files(&store).len(), 4);
    // Read-only: looks up, uploads nothing.
    let ro = dir.path().join("ro");
    let o = build(
        &[&src],
        &dir.path().join("two"),
        &["--remote-cache", ro.to_str().unwrap(), "--remote-read-only"],
        true,
    );
    assert!(
        stdout(&o).contains("(read-only): 0 fetched"),
        "{}",
        stdout(&o)
    );
    assert!(!ro.exists());
    // A store the requests fail on (its root is a file): the scenes cook here, the line says
    // so, and the exit status is success.
    let file = dir.path().join("not-a-folder");
    std::fs::write(&file, b"x").unwrap();
    let o = build(
        &[&src],
        &dir.path().join("three"),
        &["--remote-cache", file.to_str().unwrap(), "-j", "1"],
        true,
    );
    let log = stdout(&o);
    assert!(log.contains("2 cooked, 0 fetched"), "{log}");
    assert!(
        log.contains("cooked here") && log.contains("remote"),
        "the fallback is said: {log}"
    );
    assert_eq!(packs(&dir.path().join("three")).len(), 2);
    // A URL this build cannot serve is refused before anything cooks.
    let o = cooker(&[
        "build",
        src.to_str().unwrap(),
        "--out",
        dir.path().join("four").to_str().unwrap(),
        "--remote-cache",
        "s3://bucket/cache",
    ]);
    if !cfg!(feature = "s3") {
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("--features s3"), "{err}");
    }
}

#[test]
fn remote_clean_evicts_the_least_recently_used() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    let files = scenes(&src);
    let store = dir.path().join("store");
    let url = store.to_str().unwrap();
    build(
        &[&src],
        &dir.path().join("one"),
        &["--remote-cache", url],
        true,
    );
    let objects = store_files(&store);
    assert_eq!(objects.len(), 4);
    // Both uploaded long ago, b after a; then a hit on a renews a's record.
    let key_of = |dae: &Path| {
        shadelab_cooker::cache::key_of_file(dae, &Default::default())
            .unwrap()
            .hex()
    };
    let (a, b) = (key_of(&files[0]), key_of(&files[1]));
    for (key, age) in [(&a, 7200), (&b, 3600)] {
        for ext in ["pack", "json"] {
            backdate(&store.join(format!("{key}.{ext}")), age);
        }
    }
    let o = build(
        &[&files[0]],
        &dir.path().join("two"),
        &["--remote-cache", url],
        true,
    );
    assert!(stdout(&o).contains("1 fetched"), "{}", stdout(&o));
    let size = |key: &str| {
        ["pack", "json"]
            .iter()
            .map(|e| {
                std::fs::metadata(store.join(format!("{key}.{e}")))
                    .unwrap()
                    .len()
            })
            .sum::<u64>()
    };
    let limit = size(&a).to_string();
    let dry = cooker(&["remote-clean", url, "--max-size", &limit, "--dry-run"]);
    assert!(dry.status.success());
    let log = stdout(&dry);
    assert!(log.contains(&format!("would remove {b}")), "{log}");
    assert!(!log.contains(&format!("would remove {a}")), "{log}");
    assert_eq!(store_files(&store).len(), 4, "a dry run removes nothing");
    let real = cooker(&["remote-clean", url, "--max-size", &limit]);
    assert!(real.status.success());
    assert!(
        stdout(&real).contains("removed 1 pack"),
        "{}",
        stdout(&real)
    );
    assert_eq!(
        store_files(&store),
        vec![format!("{a}.json"), format!("{a}.pack")],
        "b, used least recently, is gone"
    );
    // A limit already met removes nothing.
    let none = cooker(&["remote-clean", url, "--max-size", "1G"]);
    assert!(
        stdout(&none).contains("removed 0 packs"),
        "{}",
        stdout(&none)
    );
}

// In-process: the build over object_store's in-memory store and failing wrappers of it.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    /// A pack download sends half its bytes, then an error.
    FailMidPack,
    /// A pack download sends half its bytes and ends as if complete.
    TruncatePack,
    /// No request is ever answered.
    Hang,
    /// Uploads are refused.
    RefusePut,
}

#[derive(Debug)]
struct Faulty {
    inner: Arc<dyn ObjectStore>,
    fault: Fault,
}

impl std::fmt::Display for Faulty {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Faulty({:?})", self.fault)
    }
}

fn generic(what: &str) -> object_store::Error {
    object_store::Error::Generic {
        store: "faulty",
        source: what.to_string().into(),
    }
}

#[async_trait::async_trait]
impl ObjectStore for Faulty {
    async fn put_opts(
        &self,
        location: &StorePath,
        payload: PutPayload,
        opts: PutOptions,
    ) -> object_store::Result<PutResult> {
        match self.fault {
            Fault::RefusePut => Err(generic("access denied (the test's store)")),
            Fault::Hang => std::future::pending().await,
            _ => self.inner.put_opts(location, payload, opts).await,
        }
    }

    async fn put_multipart_opts(
        &self,
        location: &StorePath,
        opts: PutMultipartOptions,
    ) -> object_store::Result<Box<dyn MultipartUpload>> {
        match self.fault {
            Fault::RefusePut => Err(generic("access denied (the test's store)")),
            Fault::Hang => std::future::pending().await,
            _ => self.inner.put_multipart_opts(location, opts).await,
        }
    }

    async fn get_opts(
        &self,
        location: &StorePath,
        options: GetOptions,
    ) -> object_store::Result<GetResult> {
        if self.fault == Fault::Hang {
            return std::future::pending().await;
        }
        let got = self.inner.get_opts(location, options).await?;
        let fails = matches!(self.fault, Fault::FailMidPack | Fault::TruncatePack);
        if !(fails && location.as_ref().ends_with(".pack")) {
            return Ok(got);
        }
        let (meta, range, attributes) =
            (got.meta.clone(), got.range.clone(), got.attributes.clone());
        let bytes = got.bytes().await?;
        let half = bytes.slice(..bytes.len() / 2);
        let pieces = match self.fault {
            Fault::FailMidPack => vec![Ok(half), Err(generic("connection reset mid-transfer"))],
            _ => vec![Ok(half)],
        };
        Ok(GetResult {
            payload: GetResultPayload::Stream(futures_util::stream::iter(pieces).boxed()),
            meta,
            range,
            attributes,
            extensions: Default::default(),
        })
    }

    fn delete_stream(
        &self,
        locations: BoxStream<'static, object_store::Result<StorePath>>,
    ) -> BoxStream<'static, object_store::Result<StorePath>> {
        self.inner.delete_stream(locations)
    }

    fn list(
        &self,
        prefix: Option<&StorePath>,
    ) -> BoxStream<'static, object_store::Result<ObjectMeta>> {
        self.inner.list(prefix)
    }

    async fn list_with_delimiter(
        &self,
        prefix: Option<&StorePath>,
    ) -> object_store::Result<ListResult> {
        self.inner.list_with_delimiter(prefix).await
    }

    async fn copy_opts(
        &self,
        from: &StorePath,
        to: &StorePath,
        options: CopyOptions,
    ) -> object_store::Result<()> {
        self.inner.copy_opts(from, to, options).await
    }
}

fn remote(store: Arc<dyn ObjectStore>, timeout: Duration) -> Arc<Remote> {
    Arc::new(
        Remote::with_store(
            store,
            StorePath::from("cache"),
            "test store",
            timeout,
            false,
        )
        .unwrap(),
    )
}

fn cook(files: &[PathBuf], out: &Path, remote: &Arc<Remote>) -> Report {
    let options = Options {
        out_dir: out.to_path_buf(),
        jobs: 1,
        remote: Some(remote.clone()),
        ..Options::default()
    };
    build_scenes(files, &options, &|_| {}).unwrap()
}

fn statuses(r: &Report) -> Vec<Status> {
    r.scenes.iter().map(|s| s.status).collect()
}

fn remote_lines(r: &Report) -> Vec<String> {
    r.scenes
        .iter()
        .map(|s| s.remote.clone().unwrap_or_default())
        .collect()
}

/// An in-memory store that already holds the packs of `files`, and those packs.
fn seeded(files: &[PathBuf], dir: &Path) -> (Arc<InMemory>, Vec<(String, Vec<u8>)>) {
    let mem = Arc::new(InMemory::new());
    let out = dir.join("seed");
    let r = cook(files, &out, &remote(mem.clone(), Duration::from_secs(5)));
    assert_eq!(statuses(&r), vec![Status::Cooked, Status::Cooked]);
    (mem, read_packs(&out))
}

#[test]
fn memory_store_hits_give_the_same_packs_and_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let files = scenes(&dir.path().join("src"));
    let (mem, good) = seeded(&files, dir.path());
    let seed_report = cook(&files, &dir.path().join("seed2"), &{
        // A cold local cache with no remote: the reference warnings.
        let empty: Arc<dyn ObjectStore> = Arc::new(InMemory::new());
        remote(empty, Duration::from_secs(5))
    });
    let r = remote(mem, Duration::from_secs(5));
    let out = dir.path().join("hit");
    let report = cook(&files, &out, &r);
    assert_eq!(statuses(&report), vec![Status::Fetched, Status::Fetched]);
    assert_eq!(read_packs(&out), good);
    for (fetched, cooked) in report.scenes.iter().zip(&seed_report.scenes) {
        assert_eq!(
            fetched.warnings,
            cooked.warnings,
            "{}",
            fetched.source.display()
        );
        assert_eq!(fetched.nothing_to_draw, cooked.nothing_to_draw);
    }
    assert!(r.summary().contains("2 fetched"), "{}", r.summary());
}

#[test]
fn a_store_that_fails_mid_transfer_never_fails_the_cook() {
    let dir = tempfile::tempdir().unwrap();
    let files = scenes(&dir.path().join("src"));
    let (mem, good) = seeded(&files, dir.path());
    let r = remote(
        Arc::new(Faulty {
            inner: mem,
            fault: Fault::FailMidPack,
        }),
        Duration::from_secs(5),
    );
    let out = dir.path().join("out");
    let report = cook(&files, &out, &r);
    assert_eq!(statuses(&report), vec![Status::Cooked, Status::Cooked]);
    let lines = remote_lines(&report);
    assert!(
        lines[0].contains("remote failed (reading the pack: failed after")
            && lines[0].contains("connection reset mid-transfer")
            && lines[0].contains("cooked here"),
        "{lines:?}"
    );
    // The remote is off after the failure: the next scene does not try it.
    assert!(lines[1].starts_with("remote off"), "{lines:?}");
    assert!(r.off().is_some());
    assert!(
        r.summary().contains("off after a failure"),
        "{}",
        r.summary()
    );
    // Nothing half-downloaded in the local cache: the packs are the cooked ones.
    assert!(temporaries(&out).is_empty());
    assert_eq!(read_packs(&out), good);
}

#[test]
fn a_truncated_or_tampered_pack_is_not_used() {
    let dir = tempfile::tempdir().unwrap();
    let files = scenes(&dir.path().join("src"));
    let (mem, good) = seeded(&files, dir.path());
    // Truncated, and the store says it is complete: the length check refuses it.
    let r = remote(
        Arc::new(Faulty {
            inner: mem.clone(),
            fault: Fault::TruncatePack,
        }),
        Duration::from_secs(5),
    );
    let report = cook(&files[1..], &dir.path().join("t"), &r);
    assert_eq!(statuses(&report), vec![Status::Cooked]);
    let line = &remote_lines(&report)[0];
    assert!(line.contains("remote pack not used (the pack is"), "{line}");
    assert!(line.contains("its record says"), "{line}");
    assert!(
        r.off().is_none(),
        "a bad pack is not a failure of the store"
    );

    let key = shadelab_cooker::cache::key_of_file(&files[1], &Default::default()).unwrap();
    let pack_path = StorePath::from(format!("cache/{}.pack", key.hex()));
    let record_path = StorePath::from(format!("cache/{}.json", key.hex()));
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let put = |path: &StorePath, bytes: Vec<u8>| {
        runtime.block_on(mem.put(path, bytes.into())).unwrap();
    };
    let get = |path: &StorePath| -> Vec<u8> {
        runtime
            .block_on(async { mem.get(path).await.unwrap().bytes().await })
            .unwrap()
            .to_vec()
    };
    let good_b = get(&pack_path);
    let record = get(&record_path);
    let check = |name: &str, expect: &str| {
        let r = remote(mem.clone(), Duration::from_secs(5));
        let report = cook(&files[1..], &dir.path().join(name), &r);
        assert_eq!(statuses(&report), vec![Status::Cooked], "{name}");
        let line = &remote_lines(&report)[0];
        assert!(line.contains(expect), "{name}: {line}");
        assert!(
            line.contains("; uploaded"),
            "{name}: the good pack replaces it: {line}"
        );
    };
    // One byte flipped in the stored pack: its blake3 no longer matches the record.
    let mut bad = good_b.clone();
    let last = bad.len() - 1;
    bad[last] ^= 1;
    put(&pack_path, bad.clone());
    check(
        "flipped",
        "the pack's blake3 hash does not match its record",
    );
    assert_eq!(
        get(&pack_path),
        good_b,
        "the cook's upload replaced the damaged pack"
    );
    // The same damage with a record forged to match it: the pack's own header hash refuses it.
    put(&pack_path, bad.clone());
    let forged = String::from_utf8(record.clone()).unwrap().replace(
        &blake3::hash(&good_b).to_hex().to_string(),
        blake3::hash(&bad).to_hex().as_str(),
    );
    put(&record_path, forged.into_bytes());
    check("forged", "the pack fails its check");
    // A whole, valid pack of another scene filed under this key, with a matching record.
    let other = good
        .iter()
        .find(|(n, _)| n.starts_with("a-"))
        .unwrap()
        .1
        .clone();
    put(&pack_path, other.clone());
    let forged = String::from_utf8(record)
        .unwrap()
        .replace(
            &blake3::hash(&good_b).to_hex().to_string(),
            blake3::hash(&other).to_hex().as_str(),
        )
        .replace(
            &format!("\"pack_bytes\": {}", good_b.len()),
            &format!("\"pack_bytes\": {}", other.len()),
        );
    put(&record_path, forged.into_bytes());
    check("other", "the pack was cooked from key");
    // After each repair, a fresh cache fetches the good pack.
    let r = remote(mem.clone(), Duration::from_secs(5));
    let report = cook(&files[1..], &dir.path().join("after"), &r);
    assert_eq!(statuses(&report), vec![Status::Fetched]);
}

#[test]
fn a_store_that_does_not_answer_times_out_once() {
    let dir = tempfile::tempdir().unwrap();
    let files = scenes(&dir.path().join("src"));
    let (mem, good) = seeded(&files, dir.path());
    let r = remote(
        Arc::new(Faulty {
            inner: mem,
            fault: Fault::Hang,
        }),
        Duration::from_millis(200),
    );
    let out = dir.path().join("out");
    let report = cook(&files, &out, &r);
    assert_eq!(statuses(&report), vec![Status::Cooked, Status::Cooked]);
    let lines = remote_lines(&report);
    assert!(
        lines[0].contains("reading the record: no answer within 0.2 s (--remote-timeout)"),
        "{lines:?}"
    );
    assert!(
        lines[1].starts_with("remote off"),
        "one timeout, not one per scene: {lines:?}"
    );
    assert_eq!(read_packs(&out), good);
}

#[test]
fn a_refused_upload_turns_off_uploads_only() {
    let dir = tempfile::tempdir().unwrap();
    let files = scenes(&dir.path().join("src"));
    let mem: Arc<dyn ObjectStore> = Arc::new(InMemory::new());
    let r = remote(
        Arc::new(Faulty {
            inner: mem,
            fault: Fault::RefusePut,
        }),
        Duration::from_secs(5),
    );
    let report = cook(&files, &dir.path().join("out"), &r);
    assert_eq!(statuses(&report), vec![Status::Cooked, Status::Cooked]);
    let lines = remote_lines(&report);
    assert!(
        lines[0].contains("upload failed") && lines[0].contains("access denied"),
        "{lines:?}"
    );
    // Lookups go on (a miss each), uploads are not tried again.
    assert_eq!(lines[1], "not in the remote cache", "{lines:?}");
    assert!(r.off().is_none());
    assert!(
        r.summary().contains("uploads off after a failure"),
        "{}",
        r.summary()
    );
}
