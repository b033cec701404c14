//! The shadelab player: opens cooked packs (memory-mapped, validated once, uploaded to the GPU
//! straight from the map) and renders them with interchangeable shading techniques.
//!
//! The runtime never parses COLLADA; for `.dae` input the `player` binary runs the workspace's
//! `cooker` executable ([`cook`]).
//!
//! | module | role |
//! |---|---|
//! | [`pack`] | map, check, validate, upload |
//! | [`gpu`] | wgpu instance, adapter, device, capabilities |
//! | [`testing`] | small hand-built packs for tests |

pub mod gpu;
pub mod pack;
pub mod testing;

pub use gpu::{Capabilities, GpuContext};
pub use pack::PackFile;
pub mod camera;
pub mod cull;
pub mod renderer;
pub mod scene;
pub mod shaders;
