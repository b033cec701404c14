//! This process's resident memory, read from `/proc/self/status` (Linux; `None` elsewhere).
//!
//! `player PACK --measure-load` reports the peak (`VmHWM`) and the resident memory just before
//! the pack is opened, after the GPU context exists, so that the pack's share is visible.
//! Setting `SHADELAB_MEMTRACE=1` makes the headless session print a [`sample`] at each step of
//! a load to stderr ([`trace`]): the figures in `docs/BENCHMARKS.md` ("Load time and memory")
//! were found that way.

/// One reading of `/proc/self/status`, in bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MemorySample {
    /// `VmRSS`: resident now.
    pub rss: u64,
    /// `VmHWM`: the peak of `VmRSS` so far.
    pub peak: u64,
    /// `RssAnon`: resident anonymous memory (heap, the driver's allocations).
    pub anon: u64,
    /// `RssFile`: resident file-backed pages (the executable, libraries, the pack's map).
    pub file: u64,
    /// `RssShmem`: resident shared memory.
    pub shmem: u64,
}

impl MemorySample {
    /// Parses the text of `/proc/PID/status`; `None` without a `VmRSS` line.
    pub fn parse(status: &str) -> Option<MemorySample> {
        let mut s = MemorySample::default();
        let mut seen = false;
        for line in status.lines() {
            let Some((key, value)) = line.split_once(':') else {
                continue;
            };
            let kib = || -> Option<u64> {
                let v = value.trim().strip_suffix("kB")?.trim();
                v.parse::<u64>().ok().map(|k| k * 1024)
            };
            let field = match key {
                "VmRSS" => {
                    seen = true;
                    &mut s.rss
                }
                "VmHWM" => &mut s.peak,
                "RssAnon" => &mut s.anon,
                "RssFile" => &mut s.file,
                "RssShmem" => &mut s.shmem,
                _ => continue,
            };
            *field = kib().unwrap_or(0);
        }
        seen.then_some(s)
    }

    /// "rss 97.1 MiB (anon 60.0, file 37.1, shmem 0.0), peak 98.0 MiB".
    pub fn line(&self) -> String {
        format!(
            "rss {:.1} MiB (anon {:.1}, file {:.1}, shmem {:.1}), peak {:.1} MiB",
            mib(self.rss),
            mib(self.anon),
            mib(self.file),
            mib(self.shmem),
            mib(self.peak)
        )
    }
}

/// Bytes in MiB.
pub fn mib(bytes: u64) -> f64 {
    bytes as f64 / (1u64 << 20) as f64
}

/// This process's memory now; `None` where `/proc/self/status` cannot be read (not Linux).
pub fn sample() -> Option<MemorySample> {
    MemorySample::parse(&std::fs::read_to_string("/proc/self/status").ok()?)
}

/// True when `SHADELAB_MEMTRACE` is set (to anything but `0` or the empty string).
pub fn tracing() -> bool {
    std::env::var_os("SHADELAB_MEMTRACE").is_some_and(|v| !v.is_empty() && v != "0")
}

/// With `SHADELAB_MEMTRACE` set, prints `memtrace <point>: <sample>` to stderr.
pub fn trace(point: &str) {
    if tracing() {
        if let Some(s) = sample() {
            eprintln!("memtrace {point:<28} {}", s.line());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_proc_status() {
        let text = "Name:\tplayer\nVmHWM:\t  100 kB\nVmRSS:\t   90 kB\nRssAnon:\t  60 kB\nRssFile:\t  30 kB\nRssShmem:\t 0 kB\n";
        let s = MemorySample::parse(text).unwrap();
        assert_eq!(s.rss, 90 * 1024);
        assert_eq!(s.peak, 100 * 1024);
        assert_eq!(s.anon, 60 * 1024);
        assert_eq!(s.file, 30 * 1024);
        assert!(MemorySample::parse("Name: x\n").is_none());
        if cfg!(target_os = "linux") {
            let now = sample().unwrap();
            assert!(now.rss > 0 && now.peak >= now.rss);
        }
    }
}
