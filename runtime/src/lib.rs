//! The shadelab player: opens cooked packs (memory-mapped, validated once, uploaded to the GPU
//! straight from the map) and renders them with interchangeable shading techniques, headless
//! or in a window.
//!
//! The runtime never parses COLLADA and does not depend on the cooker crate; for `.dae` input
//! the `player` binary runs the workspace's `cooker` executable ([`cook`]).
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
//! | [`mod@reference`] | float64 reference renderer of flat analytic scenes; image comparison |
//! | [`app`] | the winit window |
//! | [`cook`] | cook-on-demand through the `cooker` executable |
//! | [`testing`] | small hand-built packs for tests |

pub mod app;
pub mod camera;
pub mod cook;
pub mod cull;
pub mod gpu;
pub mod headless;
pub mod pack;
pub mod reference;
pub mod renderer;
pub mod scene;
pub mod shaders;
pub mod testing;

pub use gpu::{Capabilities, GpuContext};
pub use pack::PackFile;
pub use renderer::{Renderer, Technique};
