//! shadelab's test kit: what the tests, the benchmarks and the asset generators share, kept out
//! of the shipped crates. A dev-dependency only (`publish = false`).
//!
//! | module | role |
//! |---|---|
//! | [`reference`](mod@reference) | float64 reference renderer of flat analytic scenes, and those scenes as packs |
//! | [`reference_dae`] | the analytic scenes as COLLADA documents ([`FlatScene::to_dae`]) |
//! | [`packs`] | small hand-built packs for tests that must not wait for the cooker |
//! | [`collada`] | the one COLLADA writer of every generator and test |
//! | [`output`] | `target/test-output/` and the image assertion that writes failures there |
//!
//! Image comparison itself (mean, p99, PSNR, SSIM, difference images) is
//! [`shadelab_runtime::image`]: the player reports it too.
//!
//! The runtime's own unit tests compile [`packs`], [`reference`](mod@reference) and [`output`] into the
//! runtime crate (`#[path]` modules under `cfg(test)`, see `runtime/src/lib.rs`): a
//! dev-dependency on this crate would give them a second copy of the runtime, whose
//! [`Image`](shadelab_runtime::image::Image) is another type. These three files therefore name
//! the runtime as `shadelab_runtime::` and nothing else of this crate.

pub mod collada;
pub mod output;
pub mod packs;
pub mod reference;
pub mod reference_dae;

pub use output::{assert_close, test_output_dir, write_failure_images};
pub use reference::{FlatScene, RefLight};
