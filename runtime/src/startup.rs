//! Process setup every binary (`player`, `shadelab`) does first, in `main`, while it is still
//! single-threaded: [`init`].
//!
//! - [`restore_default_sigpipe`]: a closed pipe (`player render … | head -1`) ends the process
//!   quietly, as it does other Unix tools, instead of a panic in `print!`.
//! - [`ensure_runtime_dir`]: Mesa's Vulkan WSI complains ("XDG_RUNTIME_DIR is invalid or not
//!   set in the environment.") when `XDG_RUNTIME_DIR` is unset or not a directory; the player
//!   then points it to a private folder of its own before any wgpu instance exists.

use std::path::{Path, PathBuf};

/// Both setup steps, in order. Call it at the very start of `main`, before any thread is
/// spawned and before any wgpu instance is created.
pub fn init() {
    restore_default_sigpipe();
    ensure_runtime_dir();
}

/// Restores the default disposition of `SIGPIPE` (Rust ignores it, so a write to a closed pipe
/// is an error, and `print!` panics on it). No-op off Unix.
#[cfg(unix)]
pub fn restore_default_sigpipe() {
    // SAFETY: `signal` with `SIG_DFL` installs no handler of ours; it is called at the start of
    // `main`, before other threads exist, and nothing in the process relies on SIGPIPE being
    // ignored (child processes are waited for, and their pipes are read, not written).
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Restores the default disposition of `SIGPIPE`. No-op off Unix.
#[cfg(not(unix))]
pub fn restore_default_sigpipe() {}

/// When `XDG_RUNTIME_DIR` is unset or not an existing directory, creates a private folder
/// (mode 0700) under the temporary directory, `shadelab-runtime-<uid>` (or, when that exists but
/// is not ours alone, `shadelab-runtime-<uid>-<pid>`), and sets `XDG_RUNTIME_DIR` to it for
/// this process and its children. Returns the folder it set, if any; when none can be made the
/// variable is left as it was (the warning is noise, not a failure). No-op off Unix.
pub fn ensure_runtime_dir() -> Option<PathBuf> {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| Path::new(&d).is_dir()) {
        return None;
    }
    let dir = private_dir()?;
    // Edition 2021: `set_var` is safe to call, but racy against other threads reading the
    // environment. `init` runs at the start of `main`, before any thread is spawned.
    std::env::set_var("XDG_RUNTIME_DIR", &dir);
    Some(dir)
}

#[cfg(unix)]
fn private_dir() -> Option<PathBuf> {
    use std::os::unix::fs::{DirBuilderExt as _, MetadataExt as _};

    // SAFETY: `getuid` has no preconditions and cannot fail.
    let uid = unsafe { libc::getuid() };
    let tmp = std::env::temp_dir();
    let names = [
        format!("shadelab-runtime-{uid}"),
        format!("shadelab-runtime-{uid}-{}", std::process::id()),
    ];
    names.into_iter().map(|n| tmp.join(n)).find(|dir| {
        // An existing folder is used only when it is a real directory (not a link), ours, and
        // closed to others; otherwise the next name is tried.
        let _ = std::fs::DirBuilder::new().mode(0o700).create(dir);
        std::fs::symlink_metadata(dir)
            .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.mode() & 0o077 == 0)
    })
}

#[cfg(not(unix))]
fn private_dir() -> Option<PathBuf> {
    None
}
