//! What a technique records and compiles for one frame: the passes it records (and those it
//! skips because they have nothing to do), and the shader variants those passes compile.
//!
//! [`plan`] is the one function that decides it. Every renderer calls it at the top of
//! [`Renderer::render`](super::Renderer::render) and records a pass only when the plan has it
//! (and compiles the light pass's program the plan names); `player info` calls it with a frame
//! built on the CPU ([`super::gpu_scene::build_frame`]) for a view that sees the whole scene,
//! and lists [`FramePlan::pass_names`] and [`FramePlan::shader_keys`]. The tests compare
//! those with the passes recorded and the modules the [`ShaderLibrary`] compiled
//! (`tests/features.rs`).
//!
//! # What is skipped (docs/FEATURES.md)
//!
//! | pass | technique | skipped when |
//! |---|---|---|
//! | `lights` | deferred shading, deferred and inferred lighting | no point, spot or directional light reaches the view (deferred and inferred lighting then only clear their light buffers) |
//! | `transparent` | deferred shading, deferred and inferred lighting, tiled deferred | no transparent draw in view |
//! | `cluster assign` | clustered forward | no point or spot light reaches the view (the cluster counts are cleared instead) |
//! | `light count` | clustered forward with its depth pre-pass | no point or spot light reaches the view (the frame's light evaluations are then not counted) |
//!
//! Within the light pass, each light kind's volume pipelines are built and drawn only when the
//! view has a light of that kind, and the light program is compiled for the scene's light
//! kinds only. Only inferred lighting has an id target. With
//! [`FrameData::all_features`] (`--all-features`) nothing is skipped.
//!
//! [`ShaderLibrary`]: crate::shaders::ShaderLibrary

use std::collections::BTreeSet;

use crate::renderer::gpu_scene::{DrawItem, FrameData};
use crate::renderer::passes::SurfacePass;
use crate::renderer::settings::GBufferSettings;
use crate::renderer::targets::ResolvePass;
use crate::renderer::{
    clustered_forward, deferred_lighting, deferred_shading, inferred_lighting, light_prepass,
    light_volumes, tiled_deferred, Technique,
};
use crate::scene::LightKind;
use crate::shaders::{ShaderKey, SurfaceVariant};

/// The program of a pass over the scene's geometry: a file, fixed defines, and the variant
/// bits of a draw it keeps (see [`SurfacePass`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SurfaceSpec {
    pub file: &'static str,
    pub defines: Vec<&'static str>,
    pub mask: u32,
}

impl SurfaceSpec {
    /// The program a draw of `variant` compiles in this pass (what `SurfacePass::prepare`
    /// compiles).
    pub fn shader_key(&self, variant: SurfaceVariant) -> ShaderKey {
        SurfacePass::shader_key_of(
            self.file,
            &self.defines,
            SurfaceVariant(variant.0 & self.mask),
        )
    }

    /// Forward shading's pass (and the transparent pass of every deferred technique).
    pub fn forward() -> SurfaceSpec {
        SurfaceSpec {
            file: "forward.wgsl",
            defines: Vec::new(),
            mask: u32::MAX,
        }
    }
}

/// Which of the frame's draws a surface pass draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Draws {
    Opaque,
    Transparent,
    All,
}

impl Draws {
    pub fn of(self, frame: &FrameData) -> &[DrawItem] {
        match self {
            Draws::Opaque => frame.opaque(),
            Draws::Transparent => frame.transparent(),
            Draws::All => &frame.items,
        }
    }
}

/// What a planned pass does.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Work {
    /// Draws the scene's geometry with one program per draw variant.
    Surface(SurfaceSpec, Draws),
    /// Draws the lights' volumes ([`super::light_volumes`]) with this program.
    Lights(ShaderKey),
    /// One compute dispatch with this program.
    Compute(ShaderKey),
    /// The final resolve into the output.
    Resolve(ShaderKey),
}

/// One pass of the frame, named as the profiler names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PassPlan {
    pub name: &'static str,
    pub work: Work,
}

/// A pass not recorded this frame, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Skipped {
    pub pass: &'static str,
    pub why: &'static str,
}

/// A technique's frame: passes recorded in order, and those skipped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePlan {
    pub technique: Technique,
    pub passes: Vec<PassPlan>,
    pub skipped: Vec<Skipped>,
}

impl FramePlan {
    /// True when pass `name` is recorded.
    pub fn records(&self, name: &str) -> bool {
        self.passes.iter().any(|p| p.name == name)
    }

    /// The recorded passes' names, in order.
    pub fn pass_names(&self) -> Vec<&'static str> {
        self.passes.iter().map(|p| p.name).collect()
    }

    /// The program of the compute pass `name`, when the plan records it.
    pub fn compute_shader(&self, name: &str) -> Option<&ShaderKey> {
        self.passes.iter().find_map(|p| match &p.work {
            Work::Compute(k) if p.name == name => Some(k),
            _ => None,
        })
    }

    /// The light pass's program, when the frame records one.
    pub fn light_shader(&self) -> Option<&ShaderKey> {
        self.passes.iter().find_map(|p| match &p.work {
            Work::Lights(k) => Some(k),
            _ => None,
        })
    }

    /// Every program the recorded passes compile for `frame` (the frame this plan was made
    /// for), sorted, each once.
    pub fn shader_keys(&self, frame: &FrameData) -> Vec<ShaderKey> {
        let mut keys = BTreeSet::new();
        for p in &self.passes {
            match &p.work {
                Work::Surface(spec, draws) => {
                    for item in draws.of(frame) {
                        keys.insert(spec.shader_key(item.variant));
                    }
                }
                Work::Lights(k) | Work::Compute(k) | Work::Resolve(k) => {
                    keys.insert(k.clone());
                }
            }
        }
        keys.into_iter().collect()
    }
}

impl FramePlan {
    fn pass(&mut self, name: &'static str, work: Work) {
        self.passes.push(PassPlan { name, work });
    }

    /// A pass recorded when `needed` (or `force`), otherwise skipped for `why`.
    fn optional(
        &mut self,
        name: &'static str,
        work: Work,
        needed: bool,
        why: &'static str,
        force: bool,
    ) {
        if needed || force {
            self.pass(name, work);
        } else {
            self.skipped.push(Skipped { pass: name, why });
        }
    }
}

fn has_kind(frame: &FrameData, kinds: &[LightKind]) -> bool {
    frame
        .lights
        .iter()
        .any(|l| kinds.iter().any(|k| l.kind == *k as u32))
}

/// The plan of `technique` with `settings` (as the renderer resolved them) for `frame`, into
/// an output of `output_format`.
pub fn plan(
    technique: Technique,
    settings: &GBufferSettings,
    frame: &FrameData,
    output_format: wgpu::TextureFormat,
) -> FramePlan {
    let normals = settings.normal_encoding;
    let mut b = FramePlan {
        technique,
        passes: Vec::new(),
        skipped: Vec::new(),
    };
    let force = frame.all_features;
    // A light the light pass would draw (`light_volumes::classify` draws every directional,
    // point and spot light; ambient light is not uploaded).
    let lights_in_view = has_kind(
        frame,
        &[LightKind::Directional, LightKind::Point, LightKind::Spot],
    );
    let transparent = !frame.transparent().is_empty();
    const NO_LIGHTS: &str = "no point, spot or directional light in view";
    const NO_TRANSPARENT: &str = "no transparent draw in view";
    let light_key = |full| light_volumes::shader_key(full, normals, frame.light_variant);
    match technique {
        Technique::Forward => {
            b.pass("forward", Work::Surface(SurfaceSpec::forward(), Draws::All));
        }
        Technique::DeferredShading | Technique::TiledDeferred => {
            b.pass(
                "gbuffer",
                Work::Surface(deferred_shading::gbuffer_spec(normals), Draws::Opaque),
            );
            if technique == Technique::DeferredShading {
                b.optional(
                    "lights",
                    Work::Lights(light_key(true)),
                    lights_in_view,
                    NO_LIGHTS,
                    force,
                );
            } else {
                b.pass(
                    "tiled lights",
                    Work::Compute(tiled_deferred::shader_key(
                        normals,
                        tiled_deferred::light_kinds(&frame.lights),
                    )),
                );
            }
            b.optional(
                "transparent",
                Work::Surface(SurfaceSpec::forward(), Draws::Transparent),
                transparent,
                NO_TRANSPARENT,
                force,
            );
        }
        Technique::DeferredLighting | Technique::InferredLighting => {
            let with_id = technique == Technique::InferredLighting;
            b.pass(
                "gbuffer",
                Work::Surface(light_prepass::gbuffer_spec(normals, with_id), Draws::Opaque),
            );
            b.optional(
                "lights",
                Work::Lights(light_key(false)),
                lights_in_view,
                NO_LIGHTS,
                force,
            );
            let file = if with_id {
                inferred_lighting::MATERIAL_FILE
            } else {
                deferred_lighting::MATERIAL_FILE
            };
            b.pass(
                "material",
                Work::Surface(light_prepass::material_spec(file), Draws::Opaque),
            );
            b.optional(
                "transparent",
                Work::Surface(SurfaceSpec::forward(), Draws::Transparent),
                transparent,
                NO_TRANSPARENT,
                force,
            );
        }
        Technique::ClusteredForward => {
            let prepass = settings.grid.depth_prepass;
            b.optional(
                "cluster assign",
                Work::Compute(clustered_forward::assign_key(tiled_deferred::light_kinds(
                    &frame.lights,
                ))),
                has_kind(frame, &[LightKind::Point, LightKind::Spot]),
                "no point or spot light in view",
                force,
            );
            if prepass {
                b.pass(
                    "depth prepass",
                    Work::Surface(clustered_forward::prepass_spec(), Draws::Opaque),
                );
            }
            b.pass(
                "clustered forward",
                Work::Surface(clustered_forward::pass_spec(prepass), Draws::All),
            );
            if prepass {
                // The forward pass counts nothing with the pre-pass: this pass counts from the
                // depth buffer (the assignment's program, its `cs_count`); with no cluster to
                // count, the frame's evaluations are not counted.
                b.optional(
                    "light count",
                    Work::Compute(clustered_forward::assign_key(tiled_deferred::light_kinds(
                        &frame.lights,
                    ))),
                    has_kind(frame, &[LightKind::Point, LightKind::Spot]),
                    "no point or spot light in view",
                    force,
                );
            }
        }
    }
    b.pass(
        "resolve",
        Work::Resolve(ResolvePass::shader_key(output_format)),
    );
    b
}
