//! The shading techniques behind one small interface.
//!
//! [`Technique`] is the single place that names a technique, parses its name and builds its
//! [`Renderer`]; tests, the benchmark and the window iterate [`Technique::ALL`]. A technique
//! is one module that opens with its passes, render-target formats and bytes per pixel, costs
//! and limits. They share:
//!
//! - [`gpu_scene`]: meshes, textures, materials, the per-frame buffers and the culled draw list
//!   (one bind-group layout every surface shader uses);
//! - [`targets`]: the HDR colour and reversed-Z depth targets and the final sRGB resolve pass;
//! - [`timing`]: per-pass GPU timings and pipeline statistics;
//! - `shaders/lighting.inc.wgsl` and `shaders/scene.inc.wgsl`: one lighting include, one
//!   material evaluation, so the techniques differ only in where lighting is evaluated.
//!
//! Adding a technique: a module here with a type implementing [`Renderer`], its WGSL under
//! `shaders/` registered with [`crate::shaders::ShaderLibrary::register`], and its arm in
//! [`Technique::build`], [`Technique::shader_keys`], [`Technique::variant_keys`] and
//! [`Technique::shader_files`] (and [`Technique::is_implemented`]).

pub mod deferred_lighting;
pub mod deferred_shading;
pub mod forward;
pub mod gbuffer;
pub mod gpu_scene;
pub mod inferred_lighting;
pub mod light_volumes;
pub mod targets;
pub mod timing;

use std::fmt;
use std::str::FromStr;

use crate::gpu::GpuContext;
use crate::shaders::{ShaderError, ShaderKey, ShaderLibrary};
pub use gbuffer::GBufferSettings;
pub use gpu_scene::{DrawItem, FrameData, GpuScene, PipelineKey};
pub use timing::{PassTiming, PipelineStats};

/// The shading techniques of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Technique {
    Forward,
    DeferredShading,
    DeferredLighting,
    InferredLighting,
}

impl Technique {
    /// Every technique, in the order of the comparison.
    pub const ALL: [Technique; 4] = [
        Technique::Forward,
        Technique::DeferredShading,
        Technique::DeferredLighting,
        Technique::InferredLighting,
    ];

    /// The name on the command line (`--renderer NAME`) and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Technique::Forward => "forward",
            Technique::DeferredShading => "deferred-shading",
            Technique::DeferredLighting => "deferred-lighting",
            Technique::InferredLighting => "inferred-lighting",
        }
    }

    /// True when [`build`](Self::build) can make this technique in this build.
    pub fn is_implemented(self) -> bool {
        matches!(
            self,
            Technique::Forward
                | Technique::DeferredShading
                | Technique::DeferredLighting
                | Technique::InferredLighting
        )
    }

    /// True for techniques that evaluate SHADING.md's sum at every output pixel (forward,
    /// deferred shading, deferred lighting), which the image tests hold to the reference's
    /// strict bounds (mean ≤ 1, p99 ≤ 2 steps). Inferred lighting evaluates lighting at a
    /// fraction of the resolution and is held to the bounds its module doc states.
    pub fn is_exact(self) -> bool {
        !matches!(self, Technique::InferredLighting)
    }

    /// The implemented techniques, in [`ALL`](Self::ALL) order.
    pub fn implemented() -> impl Iterator<Item = Technique> {
        Self::ALL.into_iter().filter(|t| t.is_implemented())
    }

    /// Builds the renderer for an output of `width` × `height`.
    pub fn build(
        self,
        ctx: &GpuContext,
        scene: &GpuScene,
        shaders: &mut ShaderLibrary,
        width: u32,
        height: u32,
    ) -> Result<Box<dyn Renderer>, RenderError> {
        self.build_with(
            ctx,
            scene,
            shaders,
            width,
            height,
            &GBufferSettings::default(),
        )
    }

    /// [`build`](Self::build) with the deferred techniques' precision settings (forward
    /// shading ignores them).
    pub fn build_with(
        self,
        ctx: &GpuContext,
        scene: &GpuScene,
        shaders: &mut ShaderLibrary,
        width: u32,
        height: u32,
        settings: &GBufferSettings,
    ) -> Result<Box<dyn Renderer>, RenderError> {
        match self {
            Technique::Forward => Ok(Box::new(forward::Forward::new(
                ctx, scene, shaders, width, height,
            ))),
            Technique::DeferredShading => Ok(Box::new(deferred_shading::DeferredShading::new(
                ctx, scene, shaders, width, height, settings,
            ))),
            Technique::DeferredLighting => Ok(Box::new(deferred_lighting::DeferredLighting::new(
                ctx, scene, shaders, width, height, settings,
            ))),
            Technique::InferredLighting => Ok(Box::new(inferred_lighting::InferredLighting::new(
                ctx, scene, shaders, width, height, settings,
            ))),
        }
    }

    /// Every shader program this technique can compile (all variants), for validation.
    pub fn shader_keys(self) -> Vec<ShaderKey> {
        match self {
            Technique::Forward => forward::Forward::shader_keys(),
            Technique::DeferredShading => deferred_shading::DeferredShading::shader_keys(),
            Technique::DeferredLighting => deferred_lighting::DeferredLighting::shader_keys(),
            Technique::InferredLighting => inferred_lighting::InferredLighting::shader_keys(),
        }
    }

    /// The programs this technique compiles for draws of one surface variant.
    pub fn variant_keys(self, variant: crate::shaders::SurfaceVariant) -> Vec<ShaderKey> {
        match self {
            Technique::Forward => vec![forward::Forward::shader_key(variant)],
            Technique::DeferredShading => deferred_shading::DeferredShading::variant_keys(variant),
            Technique::DeferredLighting => {
                deferred_lighting::DeferredLighting::variant_keys(variant)
            }
            Technique::InferredLighting => {
                inferred_lighting::InferredLighting::variant_keys(variant)
            }
        }
    }

    /// The embedded shader files this technique registers.
    pub fn shader_files(self) -> &'static [(&'static str, &'static str)] {
        match self {
            Technique::Forward => forward::SHADERS,
            Technique::DeferredShading => deferred_shading::SHADERS,
            Technique::DeferredLighting => deferred_lighting::SHADERS,
            Technique::InferredLighting => inferred_lighting::SHADERS,
        }
    }

    /// The next technique in `ALL` order that is implemented (`step` +1 or −1), wrapping.
    pub fn cycle(self, step: i32) -> Technique {
        let all = Self::ALL;
        let mut i = all.iter().position(|t| *t == self).unwrap_or(0) as i32;
        for _ in 0..all.len() {
            i = (i + step).rem_euclid(all.len() as i32);
            if all[i as usize].is_implemented() {
                return all[i as usize];
            }
        }
        self
    }
}

impl fmt::Display for Technique {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown technique name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown renderer {0:?}; known: forward, deferred-shading, deferred-lighting, inferred-lighting")]
pub struct UnknownTechnique(pub String);

impl FromStr for Technique {
    type Err = UnknownTechnique;
    fn from_str(s: &str) -> Result<Technique, UnknownTechnique> {
        Technique::ALL
            .into_iter()
            .find(|t| t.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownTechnique(s.to_string()))
    }
}

/// Why a frame could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("renderer {0} is not implemented in this build")]
    NotImplemented(Technique),
    #[error(transparent)]
    Shader(#[from] ShaderError),
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
}

/// What a renderer needs for one frame.
pub struct FrameInputs<'a> {
    pub scene: &'a GpuScene,
    /// The frame prepared by [`GpuScene::prepare`].
    pub frame: &'a FrameData,
    /// Where the final image goes, and its format.
    pub output: &'a wgpu::TextureView,
    pub output_format: wgpu::TextureFormat,
    /// Wait for this frame's GPU timings (headless); otherwise the newest finished frame's
    /// are returned and the CPU never stalls.
    pub wait_for_timings: bool,
}

/// A shading technique.
pub trait Renderer {
    fn technique(&self) -> Technique;

    fn name(&self) -> &'static str {
        self.technique().name()
    }

    /// Reallocates the render targets for a new output size.
    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32);

    /// Records and submits the frame's passes, ending with the final image in
    /// `inputs.output`. Returns per-pass GPU timings (see [`FrameInputs::wait_for_timings`]).
    fn render(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        inputs: &FrameInputs<'_>,
    ) -> Result<Vec<PassTiming>, RenderError>;

    /// Bytes of the render targets this renderer holds (not counting the output).
    fn target_bytes(&self) -> u64;

    /// The `Rgba16Float` target holding the lit image before the resolve pass, for checks
    /// (finite values) and debug views.
    fn hdr_color(&self) -> Option<&wgpu::Texture> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shaders;

    #[test]
    fn names_round_trip_and_unknown_names_are_refused() {
        for t in Technique::ALL {
            assert_eq!(t.name().parse::<Technique>().unwrap(), t);
        }
        let e = "forward-plus".parse::<Technique>().unwrap_err().to_string();
        assert!(
            e.contains("forward-plus") && e.contains("deferred-shading"),
            "{e}"
        );
    }

    #[test]
    fn cycling_skips_unimplemented_techniques() {
        let all_implemented: Vec<_> = Technique::implemented().collect();
        let mut t = all_implemented[0];
        for _ in 0..all_implemented.len() {
            t = t.cycle(1);
            assert!(t.is_implemented());
        }
        assert_eq!(t, all_implemented[0]);
        assert!(Technique::Forward.cycle(-1).is_implemented());
    }

    /// Every variant of every program of every implemented technique, and the resolve pass,
    /// expands and validates with naga (CPU only, embedded sources).
    #[test]
    fn every_shader_variant_validates_with_naga() {
        let mut lib = ShaderLibrary::with_dir(None);
        let mut keys = vec![
            targets::ResolvePass::shader_key(wgpu::TextureFormat::Rgba8Unorm),
            targets::ResolvePass::shader_key(wgpu::TextureFormat::Bgra8UnormSrgb),
        ];
        for t in Technique::implemented() {
            for (name, src) in t.shader_files() {
                lib.register(name, src);
            }
            let k = t.shader_keys();
            assert!(!k.is_empty(), "{t} lists no shaders");
            keys.extend(k);
        }
        let mut validated = 0;
        for key in &keys {
            let src = lib.expand(key).unwrap_or_else(|e| panic!("{key}: {e}"));
            if let Err(e) = shaders::validate(&key.to_string(), &src) {
                panic!("{e}");
            }
            validated += 1;
        }
        // forward: 256 variants; resolve: 2; deferred shading: 3 normal encodings × (16
        // G-buffer variants + 1 light pass); deferred and inferred lighting: 3 × (2 G-buffer
        // variants + 1 light pass) + 8 material variants each.
        assert_eq!(validated, 256 + 2 + 51 + 17 + 17);
    }
}
