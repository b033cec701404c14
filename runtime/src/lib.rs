//! The shadelab player: opens cooked packs (memory-mapped, validated once, uploaded to the GPU
//! straight from the map) and renders them with interchangeable shading techniques, headless
//! or in a window.
//!
//! The runtime neither parses nor writes COLLADA and does not depend on the cooker crate; for
//! `.dae` input the `player` binary runs the workspace's `cooker` executable ([`cook`]). Test
//! oracles (the float64 reference renderer, hand-built test packs, the COLLADA writer) live in
//! the dev-only `shadelab-testkit` crate, not here.
//!
//! A frame, in order:
//!
//! 1. [`scene::Scene::update`] samples animation and recomputes world transforms (f64);
//! 2. [`renderer::GpuScene::prepare`] culls ([`cull`]), builds per-object light lists and the
//!    sorted draw list, makes every transform eye-relative ([`camera`]) and uploads the frame;
//! 3. a [`renderer::Renderer`] (chosen with [`renderer::Technique`]) records its passes with
//!    the shared shaders ([`shaders`]) and ends with the sRGB resolve.
//!
//! | module | role |
//! |---|---|
//! | [`pack`] | map, check the header, validate, check references, zero-copy upload |
//! | [`gpu`] | wgpu instance, adapter, device, [`Capabilities`] and their report |
//! | [`scene`] | nodes, animation, instances, materials, lights, cameras; GPU material/light data |
//! | [`camera`] | views, reversed-Z projection, COLLADA fov rules, fly camera |
//! | [`cull`] | frustum planes, box and sphere tests, frame counters |
//! | [`shaders`] | WGSL sources, `#include`/`#ifdef`, variants, naga validation, module cache |
//! | [`renderer`] | `Renderer` trait, `Technique` table, GPU scene, shared passes, settings, the techniques |
//! | [`headless`] | the headless session: `player render`, `--measure-load`, the `shadelab` shots |
//! | [`bench`](mod@bench) | `player bench`: light sweeps in steady state, `--accuracy`, CSV, JSON and charts |
//! | [`info`] | `player info`: a scene's features and, per technique, the passes and shader variants a frame would need, without a GPU |
//! | [`load_table`] | `player load`: cold cook and load of each scene in a child process, the per-scene table, `load.csv`, `load.json` |
//! | [`memory`] | resident memory from `/proc/self/status`: the peak and baseline of `--measure-load`, `SHADELAB_MEMTRACE` |
//! | [`image`] | the RGBA8 image the player writes; comparison: mean, p99, PSNR, SSIM, difference |
//! | [`app`] | the winit window |
//! | [`hud`] | the window's heads-up display (egui) |
//! | [`sweep`] | the window's F11: the light sweep of `player bench` on the scene shown, on a thread |
//! | [`cook`] | cook-on-demand through the `cooker` executable |
//! | [`cli`] | what the command lines share: `--camera` by index, name or `frame`, the `--out` check, the settings each technique uses |
//! | [`progress`] | progress of long work on stderr: a bar on a terminal, plain lines otherwise |
//! | [`startup`] | what every binary does first: default `SIGPIPE`, a private `XDG_RUNTIME_DIR` when unset |

pub mod app;
pub mod bench;
pub mod camera;
pub mod cli;
pub mod cook;
pub mod cull;
pub mod gpu;
pub mod headless;
pub mod hud;
pub mod image;
pub mod info;
pub mod load_table;
pub mod memory;
pub mod pack;
pub mod progress;
pub mod renderer;
pub mod scene;
pub mod shaders;
pub mod startup;
pub mod sweep;

// The unit tests use three files of shadelab-testkit compiled into this crate: as a
// dev-dependency the test kit would link a second copy of this crate, whose `image::Image` is
// another type than the one `render` returns. Those files name this crate `shadelab_runtime`.
#[cfg(test)]
extern crate self as shadelab_runtime;
#[cfg(test)]
#[allow(
    dead_code,
    reason = "the test kit's reference; the unit tests use some of it"
)]
#[path = "../../testkit/src/reference.rs"]
mod reference;
#[cfg(test)]
#[path = "../../testkit/src/output.rs"]
mod test_output;
#[cfg(test)]
#[allow(
    dead_code,
    reason = "the test kit's packs; the unit tests use some of them"
)]
#[path = "../../testkit/src/packs.rs"]
mod testing;

pub use gpu::{Capabilities, GpuContext, GpuOptions};
pub use pack::PackFile;
pub use renderer::{Renderer, Technique};
