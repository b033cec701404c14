//! Where failing image tests leave their images: `<name>.actual.png`, `<name>.expected.png`
//! and `<name>.difference.png` under `target/test-output/`, and the assertion that writes them.

use std::path::{Path, PathBuf};

use shadelab_runtime::image::{compare, difference, Image};

/// `target/test-output/` of the workspace the running test was built in (the directory
/// holding cargo's `CACHEDIR.TAG`, else `CARGO_TARGET_DIR`, else `./target`).
pub fn test_output_dir() -> PathBuf {
    let target = std::env::current_exe()
        .ok()
        .and_then(|exe| {
            exe.ancestors()
                .find(|a| a.join("CACHEDIR.TAG").is_file())
                .map(Path::to_path_buf)
        })
        .or_else(|| std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("target"));
    target.join("test-output")
}

/// Writes `<name>.actual.png`, `<name>.expected.png` and `<name>.difference.png` under
/// [`test_output_dir`] and returns a sentence saying where they are.
pub fn write_failure_images(name: &str, actual: &Image, expected: &Image) -> String {
    let dir = test_output_dir();
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return format!("(could not create {}: {e})", dir.display());
    }
    let mut written = Vec::new();
    for (suffix, img) in [
        ("actual", actual.clone()),
        ("expected", expected.clone()),
        ("difference", difference(actual, expected)),
    ] {
        let p = dir.join(format!("{name}.{suffix}.png"));
        match img.save_png(&p) {
            Ok(()) => written.push(p.display().to_string()),
            Err(e) => written.push(format!("({}: {e})", p.display())),
        }
    }
    format!("images written: {}", written.join(", "))
}

/// Asserts `actual` is within `mean_max` mean and `p99_max` 99th-percentile steps of
/// `expected`; on failure writes the three images and says where in the panic message.
pub fn assert_close(name: &str, actual: &Image, expected: &Image, mean_max: f64, p99_max: u8) {
    let c = compare(actual, expected);
    if c.mean > mean_max || c.p99 > p99_max {
        let where_ = write_failure_images(name, actual, expected);
        panic!("{name}: {c} (allowed: mean {mean_max}, p99 {p99_max}); {where_}");
    }
}
