//! The number lists parsed beside the DOM (`collada::ahead`) change nothing: a document with
//! lists past the parse-ahead size cooks to the same pack with a second core (the lists parsed
//! ahead, in whole or in part) as on one (no thread beside the DOM).

#[path = "../examples/gen_grid.rs"]
#[allow(
    dead_code,
    reason = "the example's main and command-line parsing are not used here"
)]
mod gen_grid;

use shadelab_cooker::build::cook_pack;
use shadelab_cooker::settings::Settings;
use shadelab_cooker::timings::Timings;

#[test]
fn lists_parsed_beside_the_dom_give_the_pack_of_one_thread() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grid.dae");
    // 250 × 250 quads: a 6 MB document whose <float_array>s and <p> are over 1 MiB each.
    gen_grid::write_grid(&path, 250).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let cook = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let pack = pool.install(|| {
            cook_pack(
                &path,
                bytes.clone(),
                [7; 32],
                &Settings::default(),
                &Timings::new(),
            )
            .unwrap()
        });
        shadelab_format::to_bytes(&pack).unwrap()
    };
    let one = cook(1);
    assert!(one.len() > 1 << 20, "{} bytes", one.len());
    for _ in 0..3 {
        assert!(cook(2) == one, "the pack cooked on two threads differs");
    }
}
