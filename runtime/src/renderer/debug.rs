//! The debug views, one module for every technique (`shaders/debug.wgsl`): `player render
//! --debug-view NAME`, and the window's F1, F2, F3, F6 and F8.
//!
//! A view is chosen in the settings ([`GridSettings::debug_view`](super::settings::GridSettings));
//! [`Technique::build`](super::Technique::build) wraps the technique in [`Debugged`], which
//! renders the technique's frame as usual and then draws the view into the same output:
//!
//! - **overlays**, on the finished image: [`DebugView::Wireframe`] (every drawn triangle's
//!   edges in white, depth-tested against the technique's depth with a small bias: line
//!   polygon mode where the adapter has `POLYGON_MODE_LINE`, else a barycentric shader that
//!   pulls the triangle's corners from the mesh's position and index buffers and keeps the
//!   fragments within a pixel of an edge, measured with the coordinates' derivatives);
//!   [`DebugView::Boxes`] (every instance's world box, not depth-tested: green when drawn, red
//!   when the frustum culled it — such a box lies outside the view, so red shows only at the
//!   edges where culling is conservative —, grey when its mesh has nothing to draw);
//!   [`DebugView::LightVolumes`] (each point light's sphere as three great circles, each spot
//!   light's cone clipped to its radius, in the light's colour; directional and unbounded
//!   lights have none);
//! - **vertex properties**, drawn instead of the lit picture (the frame's draws again, with a
//!   depth buffer of the module's own): [`DebugView::Normals`] and [`DebugView::Tangents`] in
//!   world axes as `n·½ + ½` (a floor facing +Y is (0.5, 1, 0.5): bytes (128, 255, 128)),
//!   [`DebugView::Uvs`] as (fract u, fract v, 0); a mesh without the attribute is striped
//!   magenta and black, and [`Debugged::debug_line`] counts the meshes that have it;
//! - **the technique's buffers**, drawn instead of the lit picture by a full-screen pass that
//!   reads the technique's targets ([`Renderer::debug_targets`]; nearest texel, so inferred
//!   lighting's scaled targets show their texels): albedo m_d, the G-buffer normal decoded
//!   (`n·½ + ½`, world axes), specular m_s, the exponent s (log-scaled, white at 2048), depth
//!   (view distance: white at the eye, black at the farthest visible box, dark blue where
//!   nothing was drawn), the diffuse and specular light buffers (clamped to 1), inferred
//!   lighting's ids (a colour per draw) and edges (the 2 × 2 texels its filter weighs for each
//!   pixel, tested as the filter tests them against the texel under the pixel: red where
//!   another object's texel is among them, yellow at a crease, cyan at a depth step);
//! - **lights per pixel** ([`DebugView::LightHeatmap`], heat colours of `heat.inc.wgsl`: blue →
//!   green → yellow → red at 32): tiled deferred and clustered forward draw their own (per tile,
//!   per cluster); forward shading shows each object's light-list length; deferred shading,
//!   deferred and inferred lighting draw their light volumes again with the light pass's
//!   depth test and discards (`light_volume.wgsl` with `LIGHT_COUNT`), adding 1 per light into
//!   an `R16Float` target ([`COUNT_FORMAT`], exact to 2 048), so the map counts the lights
//!   each pixel is shaded by.
//!
//! [`views_of`] is the one table of which technique has which view; a view a technique lacks
//! is refused by `player render` (naming the technique and what it has) and, in the window,
//! said so and the lit picture shown. One view is shown at a time. The debug pass is not
//! profiled: a frame's pass timings are the technique's.

use std::collections::HashMap;

use glam::Vec3;

use crate::gpu::GpuContext;
use crate::renderer::gbuffer::{DeferredUniform, GpuDeferredFrame};
use crate::renderer::gpu_scene::{BoxState, DrawItem, FrameData, GpuScene, InstanceBox};
use crate::renderer::light_volumes::LightVolumes;
use crate::renderer::passes::{self, entry};
use crate::renderer::plan::FramePlan;
use crate::renderer::settings::{GBufferSettings, NormalEncoding};
use crate::renderer::targets::{self, RenderTarget};
use crate::renderer::timing::GpuProfiler;
use crate::renderer::{light_grid, FrameInputs, PassTiming, RenderError, Renderer, Technique};
use crate::scene::{GpuLight, LightKind};
use crate::shaders::{ShaderError, ShaderKey, ShaderLibrary, SurfaceVariant};

/// The debug views (`--debug-view`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, clap::ValueEnum)]
pub enum DebugView {
    /// The lit picture.
    #[default]
    None,
    /// The triangles' edges over the picture (F1).
    Wireframe,
    /// Every instance's world box over the picture: green drawn, red culled (F2).
    Boxes,
    /// The lights' volumes over the picture, in their colours (F3).
    LightVolumes,
    /// Vertex normals as colours (F6).
    Normals,
    /// Vertex tangents as colours (F6).
    Tangents,
    /// Texture coordinates as colours (F6).
    Uvs,
    /// The G-buffer's albedo (F8).
    Albedo,
    /// The G-buffer's normal, decoded (F8).
    GbufferNormals,
    /// The G-buffer's specular colour (F8).
    Specular,
    /// The G-buffer's specular exponent, log-scaled (F8).
    Exponent,
    /// View distance from the depth buffer (F8).
    Depth,
    /// The diffuse light buffer (F8).
    LightDiffuse,
    /// The specular light buffer (F8).
    LightSpecular,
    /// Inferred lighting's object ids (F8).
    Ids,
    /// Inferred lighting's discontinuity edges (F8).
    Edges,
    /// Lights per pixel, tile or cluster as a heat map (F8).
    LightHeatmap,
}

/// What kind of view it is (which key reaches it in the window).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewKind {
    None,
    /// Drawn over the lit picture (F1, F2, F3).
    Overlay,
    /// The geometry coloured by a vertex attribute (F6).
    Vertex,
    /// One of the technique's buffers, or lights per pixel (F8).
    Buffer,
}

impl DebugView {
    pub const ALL: [DebugView; 17] = [
        DebugView::None,
        DebugView::Wireframe,
        DebugView::Boxes,
        DebugView::LightVolumes,
        DebugView::Normals,
        DebugView::Tangents,
        DebugView::Uvs,
        DebugView::Albedo,
        DebugView::GbufferNormals,
        DebugView::Specular,
        DebugView::Exponent,
        DebugView::Depth,
        DebugView::LightDiffuse,
        DebugView::LightSpecular,
        DebugView::Ids,
        DebugView::Edges,
        DebugView::LightHeatmap,
    ];

    /// The vertex-property views, in F6's order.
    pub const VERTEX: [DebugView; 3] = [DebugView::Normals, DebugView::Tangents, DebugView::Uvs];

    /// The value the light grid's shaders compare (`DEBUG_*` in `light_grid.inc.wgsl`): only
    /// the heat map is theirs.
    pub fn code(self) -> u32 {
        match self {
            DebugView::LightHeatmap => 1,
            _ => 0,
        }
    }

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            DebugView::None => "none",
            DebugView::Wireframe => "wireframe",
            DebugView::Boxes => "boxes",
            DebugView::LightVolumes => "light-volumes",
            DebugView::Normals => "normals",
            DebugView::Tangents => "tangents",
            DebugView::Uvs => "uvs",
            DebugView::Albedo => "albedo",
            DebugView::GbufferNormals => "gbuffer-normals",
            DebugView::Specular => "specular",
            DebugView::Exponent => "exponent",
            DebugView::Depth => "depth",
            DebugView::LightDiffuse => "light-diffuse",
            DebugView::LightSpecular => "light-specular",
            DebugView::Ids => "ids",
            DebugView::Edges => "edges",
            DebugView::LightHeatmap => "light-heatmap",
        }
    }

    pub fn kind(self) -> ViewKind {
        match self {
            DebugView::None => ViewKind::None,
            DebugView::Wireframe | DebugView::Boxes | DebugView::LightVolumes => ViewKind::Overlay,
            DebugView::Normals | DebugView::Tangents | DebugView::Uvs => ViewKind::Vertex,
            _ => ViewKind::Buffer,
        }
    }

    /// What the view shows, in a few words.
    pub fn describe(self) -> &'static str {
        match self {
            DebugView::None => "the lit picture",
            DebugView::Wireframe => "triangle edges over the picture",
            DebugView::Boxes => "instance boxes: green drawn, red culled, grey nothing to draw",
            DebugView::LightVolumes => "light volumes in the lights' colours",
            DebugView::Normals => "vertex normals as n/2 + 1/2 (world axes)",
            DebugView::Tangents => "vertex tangents as t/2 + 1/2 (world axes)",
            DebugView::Uvs => "texture coordinates as (fract u, fract v, 0)",
            DebugView::Albedo => "G-buffer albedo",
            DebugView::GbufferNormals => "G-buffer normals, decoded, as n/2 + 1/2",
            DebugView::Specular => "G-buffer specular colour",
            DebugView::Exponent => "G-buffer specular exponent, log-scaled (white at 2048)",
            DebugView::Depth => "view distance: white near, black far, blue empty",
            DebugView::LightDiffuse => "diffuse light buffer",
            DebugView::LightSpecular => "specular light buffer",
            DebugView::Ids => "object ids, a colour per draw",
            DebugView::Edges => "inferred filter edges: red object, yellow crease, cyan depth step",
            DebugView::LightHeatmap => {
                "lights per pixel: blue, green, yellow, red at 32, magenta overflow"
            }
        }
    }
}

impl std::fmt::Display for DebugView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

use DebugView as V;

/// The views every technique has: the overlays and the vertex properties.
const COMMON: [DebugView; 6] = [
    V::Wireframe,
    V::Boxes,
    V::LightVolumes,
    V::Normals,
    V::Tangents,
    V::Uvs,
];
const FORWARD: [DebugView; 8] = [
    COMMON[0],
    COMMON[1],
    COMMON[2],
    COMMON[3],
    COMMON[4],
    COMMON[5],
    V::Depth,
    V::LightHeatmap,
];
const FULL_GBUFFER: [DebugView; 12] = [
    COMMON[0],
    COMMON[1],
    COMMON[2],
    COMMON[3],
    COMMON[4],
    COMMON[5],
    V::Albedo,
    V::GbufferNormals,
    V::Specular,
    V::Exponent,
    V::Depth,
    V::LightHeatmap,
];
const LIGHT_PREPASS: [DebugView; 12] = [
    COMMON[0],
    COMMON[1],
    COMMON[2],
    COMMON[3],
    COMMON[4],
    COMMON[5],
    V::GbufferNormals,
    V::Exponent,
    V::Depth,
    V::LightDiffuse,
    V::LightSpecular,
    V::LightHeatmap,
];
const INFERRED: [DebugView; 14] = [
    COMMON[0],
    COMMON[1],
    COMMON[2],
    COMMON[3],
    COMMON[4],
    COMMON[5],
    V::GbufferNormals,
    V::Exponent,
    V::Depth,
    V::LightDiffuse,
    V::LightSpecular,
    V::Ids,
    V::Edges,
    V::LightHeatmap,
];

/// The one table of the debug views each technique draws.
pub fn views_of(technique: Technique) -> &'static [DebugView] {
    match technique {
        Technique::Forward | Technique::ClusteredForward => &FORWARD,
        Technique::DeferredShading | Technique::TiledDeferred => &FULL_GBUFFER,
        Technique::DeferredLighting => &LIGHT_PREPASS,
        Technique::InferredLighting => &INFERRED,
    }
}

/// The views `technique` draws itself (the light grid's heat map); [`Debugged`] draws the rest.
pub fn is_native(technique: Technique, view: DebugView) -> bool {
    view == DebugView::LightHeatmap
        && matches!(
            technique,
            Technique::TiledDeferred | Technique::ClusteredForward
        )
}

/// `technique`'s views of `kind`, in [`views_of`] order (F8 cycles the buffer views).
pub fn views_of_kind(technique: Technique, kind: ViewKind) -> Vec<DebugView> {
    views_of(technique)
        .iter()
        .copied()
        .filter(|v| v.kind() == kind)
        .collect()
}

/// The names of `technique`'s views, joined by ", ".
pub fn names_of(technique: Technique) -> String {
    views_of(technique)
        .iter()
        .map(|v| v.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The next view in a window key's cycle: `views` in order, then `None` (the lit picture),
/// then the first again; a current view outside `views` starts the cycle.
pub fn next_in_cycle(current: DebugView, views: &[DebugView], step: i32) -> DebugView {
    if views.is_empty() {
        return DebugView::None;
    }
    // Positions 0..n are the views, n is None.
    let n = views.len() as i32 + 1;
    let at = views.iter().position(|v| *v == current).map(|i| i as i32);
    let next = match at {
        Some(i) => (i + step).rem_euclid(n),
        None if step >= 0 => 0,
        None => n - 2,
    };
    views.get(next as usize).copied().unwrap_or(DebugView::None)
}

/// The window's debug-view keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DebugKey {
    /// F1: the wireframe on / off.
    Wireframe,
    /// F2: the boxes on / off.
    Boxes,
    /// F3: the light volumes on / off.
    LightVolumes,
    /// F6: normals, tangents, UVs, then off.
    VertexProperties,
    /// F8 / Shift+F8: the technique's buffer views (G-buffer, light buffers, ids, edges, heat
    /// map), then off.
    Buffers,
}

/// The view a window key turns to from `current` with `technique` (`step` −1 with Shift).
pub fn view_for_key(
    key: DebugKey,
    current: DebugView,
    technique: Technique,
    step: i32,
) -> DebugView {
    let toggle = |v: DebugView| if current == v { DebugView::None } else { v };
    match key {
        DebugKey::Wireframe => toggle(DebugView::Wireframe),
        DebugKey::Boxes => toggle(DebugView::Boxes),
        DebugKey::LightVolumes => toggle(DebugView::LightVolumes),
        DebugKey::VertexProperties => next_in_cycle(current, &DebugView::VERTEX, step),
        DebugKey::Buffers => {
            next_in_cycle(current, &views_of_kind(technique, ViewKind::Buffer), step)
        }
    }
}

/// The line the window prints for `view` shown by `renderer`.
pub fn line_of(view: DebugView, renderer: &dyn Renderer) -> String {
    renderer
        .debug_line()
        .unwrap_or_else(|| format!("debug view {view}: {}", view.describe()))
}

/// The technique's targets the views read (each `None` where the technique has no such
/// target). Every target is at the output's size unless it says otherwise.
#[derive(Default, Clone, Copy)]
pub struct DebugTargets<'a> {
    /// The depth of the final image (the overlays' depth test).
    pub depth: Option<&'a RenderTarget>,
    /// The G-buffer's depth, at the light pass's size (inferred lighting's is scaled).
    pub gbuffer_depth: Option<&'a RenderTarget>,
    /// m_d (`Rgba16Float`).
    pub albedo: Option<&'a RenderTarget>,
    /// m_s and the exponent in alpha (`Rgba16Float`).
    pub specular: Option<&'a RenderTarget>,
    /// The exponent alone (`R16Float`, deferred and inferred lighting).
    pub exponent: Option<&'a RenderTarget>,
    /// The G-buffer normal and its encoding.
    pub normal: Option<(&'a RenderTarget, NormalEncoding)>,
    pub light_diffuse: Option<&'a RenderTarget>,
    pub light_specular: Option<&'a RenderTarget>,
    /// Inferred lighting's id target (`Rg32Uint`: draw, octahedral vertex normal).
    pub id: Option<&'a RenderTarget>,
    /// Inferred lighting's filter: normal cosine, relative and absolute plane tolerance.
    pub filter: [f32; 3],
}

/// How the wireframe is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireMode {
    /// Line polygon mode where the adapter has it, else barycentric.
    Auto,
    /// The barycentric shader (what adapters without `POLYGON_MODE_LINE` get), for tests.
    Barycentric,
}

/// The heat map's count target: exact integers to 2 048, blendable everywhere.
pub const COUNT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R16Float;

/// The wireframe's colour.
pub const WIRE_COLOR: [f32; 4] = [1.0, 1.0, 1.0, 1.0];

/// `DebugFrame` in `shaders/debug.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuDebugFrame {
    pub inv_view_proj: [f32; 16],
    pub source_size: [f32; 4],
    pub output_size: [f32; 4],
    pub color: [f32; 4],
    pub params: [f32; 4],
}
const _: () = assert!(size_of::<GpuDebugFrame>() == 128);

/// A vertex of the line overlays (eye-relative position, colour).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LineVertex {
    pub position: [f32; 3],
    pub color: [f32; 4],
}

/// A vertex attribute of the vertex-property views.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Attribute {
    Normal,
    Tangent,
    Uv,
}

impl Attribute {
    fn of(view: DebugView) -> Option<Attribute> {
        match view {
            DebugView::Normals => Some(Attribute::Normal),
            DebugView::Tangents => Some(Attribute::Tangent),
            DebugView::Uvs => Some(Attribute::Uv),
            _ => None,
        }
    }

    fn define(self) -> &'static str {
        match self {
            Attribute::Normal => "ATTR_NORMAL",
            Attribute::Tangent => "ATTR_TANGENT",
            Attribute::Uv => "ATTR_UV",
        }
    }

    fn layout(self) -> (u64, wgpu::VertexFormat) {
        match self {
            Attribute::Normal => (12, wgpu::VertexFormat::Float32x3),
            Attribute::Tangent => (16, wgpu::VertexFormat::Float32x4),
            Attribute::Uv => (8, wgpu::VertexFormat::Float32x2),
        }
    }

    fn buffer(self, mesh: &crate::pack::GpuMesh) -> Option<&wgpu::Buffer> {
        match self {
            Attribute::Normal => Some(&mesh.normals),
            Attribute::Tangent => mesh.tangents.as_ref(),
            Attribute::Uv => mesh.uvs.as_ref(),
        }
    }
}

/// What a full-screen buffer view reads and how it shows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum BufferKind {
    Rgb,
    ExponentAlpha,
    ExponentRed,
    Normals(NormalEncoding),
    Depth,
    Ids,
    Edges,
    HeatCount,
}

impl BufferKind {
    fn defines(self) -> Vec<&'static str> {
        let mut d = vec!["VIEW_BUFFER"];
        match self {
            BufferKind::Rgb => d.extend(["VIEW_FLOAT", "VIEW_RGB"]),
            BufferKind::ExponentAlpha => d.extend(["VIEW_FLOAT", "VIEW_EXPONENT_ALPHA"]),
            BufferKind::ExponentRed => d.extend(["VIEW_FLOAT", "VIEW_EXPONENT_RED"]),
            BufferKind::HeatCount => d.extend(["VIEW_FLOAT", "VIEW_HEAT_COUNT"]),
            BufferKind::Normals(n) => d.extend(["VIEW_GBUFFER_NORMALS", n.define()]),
            BufferKind::Depth => d.push("VIEW_DEPTH"),
            BufferKind::Ids => d.push("VIEW_IDS"),
            BufferKind::Edges => d.push("VIEW_EDGES"),
        }
        d
    }

    fn entries(self) -> Vec<wgpu::BindGroupLayoutEntry> {
        let source = match self {
            BufferKind::Normals(n) => entry::texture(1, n.sample_type()),
            BufferKind::Depth => entry::depth(1),
            BufferKind::Ids | BufferKind::Edges => entry::texture(1, wgpu::TextureSampleType::Uint),
            _ => entry::float(1),
        };
        let mut e = vec![entry::uniform(0), source];
        if matches!(self, BufferKind::Edges | BufferKind::Normals(_)) {
            e.push(entry::depth(2));
        }
        e
    }

    const ALL: [BufferKind; 10] = [
        BufferKind::Rgb,
        BufferKind::ExponentAlpha,
        BufferKind::ExponentRed,
        BufferKind::Normals(NormalEncoding::Octahedral16),
        BufferKind::Normals(NormalEncoding::Rgba8),
        BufferKind::Normals(NormalEncoding::Rgba16Float),
        BufferKind::Depth,
        BufferKind::Ids,
        BufferKind::Edges,
        BufferKind::HeatCount,
    ];
}

/// One pipeline of the debug pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Pipe {
    /// Line polygon mode over the draws.
    WireLines,
    /// Vertex pulling, barycentric edges (16-bit indices or not).
    WireBarycentric {
        u16: bool,
    },
    Attribute(Attribute),
    /// A mesh without the attribute shown.
    Missing,
    /// Forward shading's lights per object.
    DrawHeat,
    /// Boxes and light volumes.
    Lines,
    Buffer(BufferKind),
}

impl Pipe {
    fn key(self, srgb: bool) -> ShaderKey {
        let mut d: Vec<&'static str> = Vec::new();
        if srgb {
            d.push("SRGB_OUTPUT");
        }
        match self {
            Pipe::WireBarycentric { u16: true } => d.push("PULL_U16"),
            Pipe::Attribute(a) => d.push(a.define()),
            Pipe::Buffer(b) => d.extend(b.defines()),
            _ => {}
        }
        ShaderKey::new("debug.wgsl", &d)
    }

    fn all() -> Vec<Pipe> {
        let mut v = vec![
            Pipe::WireLines,
            Pipe::WireBarycentric { u16: false },
            Pipe::WireBarycentric { u16: true },
            Pipe::Attribute(Attribute::Normal),
            Pipe::Attribute(Attribute::Tangent),
            Pipe::Attribute(Attribute::Uv),
            Pipe::Missing,
            Pipe::DrawHeat,
            Pipe::Lines,
        ];
        v.extend(BufferKind::ALL.map(Pipe::Buffer));
        v
    }

    /// Programs that differ only in their entry points share a key; these are the distinct
    /// ones.
    fn distinct_keys(srgb: bool) -> Vec<ShaderKey> {
        let mut keys: Vec<ShaderKey> = Vec::new();
        for p in Pipe::all() {
            let k = p.key(srgb);
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
        keys
    }
}

/// The light-volume program of the lights-per-pixel count, for the scene's light kinds.
pub fn count_shader_key(lights: SurfaceVariant) -> ShaderKey {
    let mut defines = vec!["LIGHT_COUNT"];
    defines.extend(lights.lights().defines());
    ShaderKey::new("light_volume.wgsl", &defines)
}

/// Every program the debug views can compile (both output kinds, every light-kind set of the
/// count), for validation.
pub fn shader_keys() -> Vec<ShaderKey> {
    let mut keys = Pipe::distinct_keys(false);
    keys.extend(Pipe::distinct_keys(true));
    let bits = SurfaceVariant::POINT_LIGHTS
        | SurfaceVariant::SPOT_LIGHTS
        | SurfaceVariant::DIRECTIONAL_LIGHTS;
    keys.extend(
        SurfaceVariant::all()
            .filter(|v| v.0 & !bits == 0)
            .map(count_shader_key),
    );
    keys
}

const POSITION_ATTRIBUTE: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x3];
const LINE_ATTRIBUTES: [wgpu::VertexAttribute; 2] =
    wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4];

/// The lines of the boxes view: 12 edges per instance box.
pub fn box_lines(boxes: &[InstanceBox]) -> Vec<LineVertex> {
    let mut v = Vec::with_capacity(boxes.len() * 24);
    for b in boxes {
        let color = match b.state {
            BoxState::Drawn => [0.1, 1.0, 0.1, 1.0],
            BoxState::Culled => [1.0, 0.1, 0.1, 1.0],
            BoxState::NoMesh => [0.5, 0.5, 0.5, 1.0],
        };
        let corner = |i: usize| {
            [
                if i & 1 == 0 { b.min[0] } else { b.max[0] },
                if i & 2 == 0 { b.min[1] } else { b.max[1] },
                if i & 4 == 0 { b.min[2] } else { b.max[2] },
            ]
        };
        for i in 0..8usize {
            for bit in [1usize, 2, 4] {
                if i & bit == 0 {
                    v.push(LineVertex {
                        position: corner(i),
                        color,
                    });
                    v.push(LineVertex {
                        position: corner(i | bit),
                        color,
                    });
                }
            }
        }
    }
    v
}

/// Segments per circle of the light-volume lines.
pub const CIRCLE_SEGMENTS: usize = 32;

/// The lines of the light-volumes view and the number of lights without a volume
/// (directional or unbounded).
pub fn light_lines(lights: &[GpuLight]) -> (Vec<LineVertex>, usize) {
    let mut v = Vec::new();
    let mut unbounded = 0;
    for l in lights {
        let kind = l.kind;
        let bounded =
            l.radius > 0.0 && (kind == LightKind::Point as u32 || kind == LightKind::Spot as u32);
        if !bounded {
            unbounded += 1;
            continue;
        }
        let c = Vec3::from(l.color);
        let c = c / c.max_element().max(1e-6);
        let color = [c.x, c.y, c.z, 1.0];
        let p = Vec3::from(l.position);
        let r = l.radius;
        let mut circle = |centre: Vec3, a: Vec3, b: Vec3, radius: f32| {
            for s in 0..CIRCLE_SEGMENTS {
                let t0 = s as f32 / CIRCLE_SEGMENTS as f32 * std::f32::consts::TAU;
                let t1 = (s + 1) as f32 / CIRCLE_SEGMENTS as f32 * std::f32::consts::TAU;
                for t in [t0, t1] {
                    let q = centre + (a * t.cos() + b * t.sin()) * radius;
                    v.push(LineVertex {
                        position: q.to_array(),
                        color,
                    });
                }
            }
        };
        if kind == LightKind::Point as u32 || l.spot[0] <= 0.0 {
            // A sphere: three great circles (spots of 180° and more reach the whole sphere).
            circle(p, Vec3::X, Vec3::Y, r);
            circle(p, Vec3::Y, Vec3::Z, r);
            circle(p, Vec3::Z, Vec3::X, r);
            continue;
        }
        // The cone clipped to the radius: the circle where the cone meets the sphere and eight
        // lines from the apex to it.
        let d = Vec3::from(l.direction)
            .try_normalize()
            .unwrap_or(Vec3::NEG_Z);
        let (t1, t2) = d.any_orthonormal_pair();
        let cos = l.spot[0].clamp(0.0, 1.0);
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let centre = p + d * (r * cos);
        circle(centre, t1, t2, r * sin);
        for k in 0..8 {
            let t = k as f32 / 8.0 * std::f32::consts::TAU;
            let q = centre + (t1 * t.cos() + t2 * t.sin()) * (r * sin);
            v.push(LineVertex {
                position: p.to_array(),
                color,
            });
            v.push(LineVertex {
                position: q.to_array(),
                color,
            });
        }
    }
    (v, unbounded)
}

/// The pipelines, layouts and targets of the debug views.
pub struct DebugPass {
    line_mode: bool,
    uniform: wgpu::Buffer,
    layouts: HashMap<Pipe, (wgpu::BindGroupLayout, wgpu::PipelineLayout)>,
    pull_layout: wgpu::BindGroupLayout,
    pull_groups: HashMap<u32, wgpu::BindGroup>,
    pipelines: HashMap<(Pipe, wgpu::TextureFormat), wgpu::RenderPipeline>,
    generation: u64,
    lines: Option<wgpu::Buffer>,
    /// The vertex views' depth (output size), made on first use.
    depth: Option<RenderTarget>,
    /// The heat map's count (light-pass size) and its light volumes, made on first use.
    count: Option<RenderTarget>,
    count_layout: Option<wgpu::BindGroupLayout>,
    volumes: Option<LightVolumes>,
    deferred: Option<DeferredUniform>,
}

impl DebugPass {
    pub fn new(ctx: &GpuContext, wire: WireMode) -> DebugPass {
        let device = &ctx.device;
        DebugPass {
            line_mode: wire == WireMode::Auto && ctx.caps.wireframe(),
            uniform: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("debug view uniform"),
                size: size_of::<GpuDebugFrame>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            layouts: HashMap::new(),
            pull_layout: device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("debug wireframe vertex pulling layout"),
                entries: &[entry::storage(0), entry::storage(1)],
            }),
            pull_groups: HashMap::new(),
            pipelines: HashMap::new(),
            generation: 0,
            lines: None,
            depth: None,
            count: None,
            count_layout: None,
            volumes: None,
            deferred: None,
        }
    }

    /// Whether the wireframe uses line polygon mode (else the barycentric shader).
    pub fn line_mode(&self) -> bool {
        self.line_mode
    }

    /// Bytes of the targets the views allocated.
    pub fn target_bytes(&self) -> u64 {
        [self.depth.as_ref(), self.count.as_ref()]
            .iter()
            .flatten()
            .map(|t| t.bytes())
            .sum()
    }

    fn layout(
        &mut self,
        device: &wgpu::Device,
        scene: &GpuScene,
        pipe: Pipe,
    ) -> &(wgpu::BindGroupLayout, wgpu::PipelineLayout) {
        let pull = &self.pull_layout;
        self.layouts.entry(pipe).or_insert_with(|| {
            let entries = match pipe {
                Pipe::Buffer(b) => b.entries(),
                _ => vec![entry::uniform(0)],
            };
            let group = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("debug view layout"),
                entries: &entries,
            });
            let mut groups = vec![
                Some(&scene.frame_layout),
                Some(&scene.material_layout),
                Some(&group),
            ];
            if matches!(pipe, Pipe::WireBarycentric { .. }) {
                groups.push(Some(pull));
            }
            let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("debug view pipeline layout"),
                bind_group_layouts: &groups,
                immediate_size: 0,
            });
            (group, layout)
        })
    }

    fn pipeline(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        scene: &GpuScene,
        pipe: Pipe,
        format: wgpu::TextureFormat,
    ) -> Result<(), ShaderError> {
        if self.generation != shaders.generation() {
            self.pipelines.clear();
            self.generation = shaders.generation();
        }
        if self.pipelines.contains_key(&(pipe, format)) {
            return Ok(());
        }
        let module = shaders
            .module(&ctx.device, &pipe.key(format.is_srgb()))?
            .clone();
        let layout = self.layout(&ctx.device, scene, pipe).1.clone();
        let position = wgpu::VertexBufferLayout {
            array_stride: 12,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &POSITION_ATTRIBUTE,
        };
        let attribute_attrs;
        let mut buffers: Vec<Option<wgpu::VertexBufferLayout<'_>>> = Vec::new();
        let (vs, fs) = match pipe {
            Pipe::WireLines => {
                buffers.push(Some(position.clone()));
                ("vs_position", "fs_color")
            }
            Pipe::Missing => {
                buffers.push(Some(position.clone()));
                ("vs_position", "fs_missing")
            }
            Pipe::DrawHeat => {
                buffers.push(Some(position.clone()));
                ("vs_position", "fs_draw_heat")
            }
            Pipe::WireBarycentric { .. } => ("vs_pull", "fs_barycentric"),
            Pipe::Attribute(a) => {
                let (stride, f) = a.layout();
                attribute_attrs = [wgpu::VertexAttribute {
                    format: f,
                    offset: 0,
                    shader_location: 1,
                }];
                buffers.push(Some(position.clone()));
                buffers.push(Some(wgpu::VertexBufferLayout {
                    array_stride: stride,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attribute_attrs,
                }));
                ("vs_attribute", "fs_attribute")
            }
            Pipe::Lines => {
                buffers.push(Some(wgpu::VertexBufferLayout {
                    array_stride: size_of::<LineVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &LINE_ATTRIBUTES,
                }));
                ("vs_line", "fs_line")
            }
            Pipe::Buffer(_) => ("vs_fullscreen", "fs_buffer"),
        };
        let primitive = wgpu::PrimitiveState {
            topology: if pipe == Pipe::Lines {
                wgpu::PrimitiveTopology::LineList
            } else {
                wgpu::PrimitiveTopology::TriangleList
            },
            polygon_mode: if pipe == Pipe::WireLines {
                wgpu::PolygonMode::Line
            } else {
                wgpu::PolygonMode::Fill
            },
            cull_mode: None,
            ..wgpu::PrimitiveState::default()
        };
        let depth_stencil = match pipe {
            Pipe::WireLines | Pipe::WireBarycentric { .. } => Some(wgpu::DepthStencilState {
                // Reversed Z: a positive bias moves the edges towards the eye, in front of the
                // surface they lie on.
                bias: wgpu::DepthBiasState {
                    constant: 8,
                    slope_scale: 2.0,
                    clamp: 0.0,
                },
                ..passes::depth_state(false, targets::DEPTH_COMPARE)
            }),
            Pipe::Attribute(_) | Pipe::Missing | Pipe::DrawHeat => {
                Some(passes::depth_state(true, targets::DEPTH_COMPARE))
            }
            Pipe::Lines | Pipe::Buffer(_) => None,
        };
        let p = shaders.timed(|| {
            ctx.device
                .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                    label: Some(&format!("debug view pipeline {pipe:?}")),
                    layout: Some(&layout),
                    vertex: wgpu::VertexState {
                        module: &module,
                        entry_point: Some(vs),
                        compilation_options: Default::default(),
                        buffers: &buffers,
                    },
                    primitive,
                    depth_stencil,
                    multisample: wgpu::MultisampleState::default(),
                    fragment: Some(wgpu::FragmentState {
                        module: &module,
                        entry_point: Some(fs),
                        compilation_options: Default::default(),
                        targets: &[passes::target(format)],
                    }),
                    multiview_mask: None,
                    cache: None,
                })
        });
        self.pipelines.insert((pipe, format), p);
        Ok(())
    }

    fn write_uniform(
        &self,
        ctx: &GpuContext,
        frame: &FrameData,
        source: (u32, u32),
        params: [f32; 4],
    ) {
        let d = GpuDeferredFrame::new(frame, source, [0.0; 4]);
        let u = GpuDebugFrame {
            inv_view_proj: d.inv_view_proj,
            source_size: d.gbuffer_size,
            output_size: d.output_size,
            color: WIRE_COLOR,
            params,
        };
        ctx.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&u));
    }

    fn group(
        &mut self,
        ctx: &GpuContext,
        scene: &GpuScene,
        pipe: Pipe,
        views: &[&wgpu::TextureView],
    ) -> wgpu::BindGroup {
        self.layout(&ctx.device, scene, pipe);
        let layout = &self.layouts[&pipe].0;
        let mut resources = vec![self.uniform.as_entire_binding()];
        resources.extend(views.iter().map(|v| wgpu::BindingResource::TextureView(v)));
        passes::bind_group(&ctx.device, "debug view bind group", layout, &resources)
    }

    fn own_target<'t>(
        slot: &'t mut Option<RenderTarget>,
        ctx: &GpuContext,
        label: &str,
        (w, h): (u32, u32),
        format: wgpu::TextureFormat,
    ) -> &'t RenderTarget {
        let (w, h) = (w.max(1), h.max(1));
        if slot.as_ref().is_none_or(|t| (t.width, t.height) != (w, h)) {
            *slot = Some(RenderTarget::new(&ctx.device, label, w, h, format));
        }
        slot.as_ref().expect("set above")
    }

    /// Draws `view` into `inputs.output` after `technique` has rendered its frame there.
    pub fn record(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        view: DebugView,
        technique: Technique,
        t: &DebugTargets<'_>,
        inputs: &FrameInputs<'_>,
    ) -> Result<(), RenderError> {
        let frame = inputs.frame;
        let out = (frame.width, frame.height);
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("debug view"),
            });
        match view.kind() {
            ViewKind::None => return Ok(()),
            ViewKind::Overlay if view == DebugView::Wireframe => {
                self.write_uniform(ctx, frame, out, [0.0; 4]);
                self.record_wireframe(ctx, shaders, &mut encoder, t, inputs)?;
            }
            ViewKind::Overlay => {
                self.write_uniform(ctx, frame, out, [0.0; 4]);
                let lines = if view == DebugView::Boxes {
                    box_lines(&frame.boxes)
                } else {
                    light_lines(&frame.lights).0
                };
                self.record_lines(ctx, shaders, &mut encoder, &lines, inputs)?;
            }
            ViewKind::Vertex => {
                self.write_uniform(ctx, frame, out, [0.0; 4]);
                self.record_geometry(ctx, shaders, &mut encoder, Attribute::of(view), inputs)?;
            }
            ViewKind::Buffer if is_native(technique, view) => return Ok(()),
            ViewKind::Buffer
                if view == DebugView::LightHeatmap && technique == Technique::Forward =>
            {
                self.write_uniform(ctx, frame, out, [0.0; 4]);
                self.record_geometry(ctx, shaders, &mut encoder, None, inputs)?;
            }
            ViewKind::Buffer => {
                self.record_buffer(ctx, shaders, &mut encoder, view, t, inputs)?;
            }
        }
        ctx.queue.submit([encoder.finish()]);
        Ok(())
    }

    fn record_wireframe(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        encoder: &mut wgpu::CommandEncoder,
        t: &DebugTargets<'_>,
        inputs: &FrameInputs<'_>,
    ) -> Result<(), RenderError> {
        let (scene, frame, format) = (inputs.scene, inputs.frame, inputs.output_format);
        let pipes: Vec<Pipe> = if self.line_mode {
            vec![Pipe::WireLines]
        } else {
            vec![
                Pipe::WireBarycentric { u16: false },
                Pipe::WireBarycentric { u16: true },
            ]
        };
        for p in &pipes {
            self.pipeline(ctx, shaders, scene, *p, format)?;
        }
        let group = self.group(ctx, scene, pipes[0], &[]);
        if !self.line_mode {
            for item in &frame.items {
                if self.pull_groups.contains_key(&item.mesh) {
                    continue;
                }
                if let Some(Some(mesh)) = scene.meshes.get(item.mesh as usize) {
                    let g = passes::bind_group(
                        &ctx.device,
                        "debug wireframe mesh",
                        &self.pull_layout,
                        &[
                            mesh.positions.as_entire_binding(),
                            mesh.indices.as_entire_binding(),
                        ],
                    );
                    self.pull_groups.insert(item.mesh, g);
                }
            }
        }
        let own;
        let depth = match t.depth {
            Some(d) => passes::depth_read_only(&d.view),
            None => {
                own = Self::own_target(
                    &mut self.depth,
                    ctx,
                    "debug depth",
                    (frame.width, frame.height),
                    targets::DEPTH_FORMAT,
                );
                passes::depth_clear(&own.view)
            }
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("debug wireframe"),
            color_attachments: &[passes::color_attachment(inputs.output, None)],
            depth_stencil_attachment: depth,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, scene.frame_bind_group(), &[]);
        pass.set_bind_group(1, &scene.empty_material_bind_group, &[]);
        pass.set_bind_group(2, &group, &[]);
        for item in &frame.items {
            let Some(Some(mesh)) = scene.meshes.get(item.mesh as usize) else {
                continue;
            };
            let range = index_range(item, mesh.index_count);
            let instances = item.draw..item.draw + 1;
            if self.line_mode {
                let Some(p) = self.pipelines.get(&(Pipe::WireLines, format)) else {
                    continue;
                };
                pass.set_pipeline(p);
                pass.set_vertex_buffer(0, mesh.positions.slice(..));
                pass.set_index_buffer(mesh.indices.slice(..), mesh.index_format);
                pass.draw_indexed(range, 0, instances);
            } else {
                let u16 = mesh.index_format == wgpu::IndexFormat::Uint16;
                let (Some(p), Some(g)) = (
                    self.pipelines.get(&(Pipe::WireBarycentric { u16 }, format)),
                    self.pull_groups.get(&item.mesh),
                ) else {
                    continue;
                };
                pass.set_pipeline(p);
                pass.set_bind_group(3, g, &[]);
                pass.draw(range, instances);
            }
        }
        Ok(())
    }

    fn record_lines(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        encoder: &mut wgpu::CommandEncoder,
        lines: &[LineVertex],
        inputs: &FrameInputs<'_>,
    ) -> Result<(), RenderError> {
        let (scene, format) = (inputs.scene, inputs.output_format);
        self.pipeline(ctx, shaders, scene, Pipe::Lines, format)?;
        let group = self.group(ctx, scene, Pipe::Lines, &[]);
        let bytes: &[u8] = bytemuck::cast_slice(lines);
        if self
            .lines
            .as_ref()
            .is_none_or(|b| b.size() < bytes.len() as u64)
        {
            self.lines = Some(ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("debug lines"),
                size: (bytes.len() as u64).next_power_of_two().max(1024),
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        let buffer = self.lines.as_ref().expect("made above");
        if !bytes.is_empty() {
            ctx.queue.write_buffer(buffer, 0, bytes);
        }
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("debug lines"),
            color_attachments: &[passes::color_attachment(inputs.output, None)],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if let Some(p) = self.pipelines.get(&(Pipe::Lines, format)) {
            pass.set_pipeline(p);
            pass.set_bind_group(0, scene.frame_bind_group(), &[]);
            pass.set_bind_group(1, &scene.empty_material_bind_group, &[]);
            pass.set_bind_group(2, &group, &[]);
            pass.set_vertex_buffer(0, buffer.slice(..));
            pass.draw(0..lines.len() as u32, 0..1);
        }
        Ok(())
    }

    /// The frame's draws again, coloured by `attribute` (or by their light count for `None`),
    /// with a depth buffer of their own, over black.
    fn record_geometry(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        encoder: &mut wgpu::CommandEncoder,
        attribute: Option<Attribute>,
        inputs: &FrameInputs<'_>,
    ) -> Result<(), RenderError> {
        let (scene, frame, format) = (inputs.scene, inputs.frame, inputs.output_format);
        let main = match attribute {
            Some(a) => Pipe::Attribute(a),
            None => Pipe::DrawHeat,
        };
        self.pipeline(ctx, shaders, scene, main, format)?;
        self.pipeline(ctx, shaders, scene, Pipe::Missing, format)?;
        let group = self.group(ctx, scene, main, &[]);
        let depth = Self::own_target(
            &mut self.depth,
            ctx,
            "debug depth",
            (frame.width, frame.height),
            targets::DEPTH_FORMAT,
        );
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("debug geometry"),
            color_attachments: &[passes::color_attachment(
                inputs.output,
                Some(wgpu::Color::BLACK),
            )],
            depth_stencil_attachment: passes::depth_clear(&depth.view),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, scene.frame_bind_group(), &[]);
        pass.set_bind_group(1, &scene.empty_material_bind_group, &[]);
        pass.set_bind_group(2, &group, &[]);
        for item in &frame.items {
            let Some(Some(mesh)) = scene.meshes.get(item.mesh as usize) else {
                continue;
            };
            let stream = attribute.map(|a| a.buffer(mesh));
            let pipe = match stream {
                Some(None) => Pipe::Missing,
                _ => main,
            };
            let Some(p) = self.pipelines.get(&(pipe, format)) else {
                continue;
            };
            pass.set_pipeline(p);
            pass.set_vertex_buffer(0, mesh.positions.slice(..));
            if let Some(Some(b)) = stream {
                pass.set_vertex_buffer(1, b.slice(..));
            }
            pass.set_index_buffer(mesh.indices.slice(..), mesh.index_format);
            pass.draw_indexed(
                index_range(item, mesh.index_count),
                0,
                item.draw..item.draw + 1,
            );
        }
        Ok(())
    }

    /// Lights per pixel of the light-volume techniques: their volumes drawn again into the
    /// count target with the light pass's depth test and discards.
    fn record_count(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        encoder: &mut wgpu::CommandEncoder,
        gbuffer_depth: &RenderTarget,
        inputs: &FrameInputs<'_>,
    ) -> Result<(), RenderError> {
        let (scene, frame) = (inputs.scene, inputs.frame);
        let size = (gbuffer_depth.width, gbuffer_depth.height);
        let layout = self.count_layout.get_or_insert_with(|| {
            ctx.device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("debug light count layout"),
                    entries: &[entry::uniform(0), entry::storage(1), entry::depth(2)],
                })
        });
        let volumes = self.volumes.get_or_insert_with(|| {
            LightVolumes::new(ctx, scene, "debug light count", layout, &[COUNT_FORMAT])
        });
        volumes.prepare(ctx, shaders, frame, &count_shader_key(frame.light_variant))?;
        let deferred = self
            .deferred
            .get_or_insert_with(|| DeferredUniform::new(&ctx.device, "debug light count"));
        deferred.write(ctx, &GpuDeferredFrame::new(frame, size, [0.0; 4]));
        let group = passes::bind_group(
            &ctx.device,
            "debug light count bind group",
            layout,
            &[
                deferred.buffer.as_entire_binding(),
                volumes.list().as_entire_binding(),
                wgpu::BindingResource::TextureView(&gbuffer_depth.view),
            ],
        );
        let count = Self::own_target(
            &mut self.count,
            ctx,
            "debug light count",
            size,
            COUNT_FORMAT,
        );
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("debug light count"),
            color_attachments: &[passes::color_attachment(
                &count.view,
                Some(wgpu::Color::TRANSPARENT),
            )],
            depth_stencil_attachment: passes::depth_read_only(&gbuffer_depth.view),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, scene.frame_bind_group(), &[]);
        pass.set_bind_group(1, &scene.empty_material_bind_group, &[]);
        pass.set_bind_group(2, &group, &[]);
        volumes.record(&mut pass);
        Ok(())
    }

    fn record_buffer(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        encoder: &mut wgpu::CommandEncoder,
        view: DebugView,
        t: &DebugTargets<'_>,
        inputs: &FrameInputs<'_>,
    ) -> Result<(), RenderError> {
        let (scene, frame, format) = (inputs.scene, inputs.frame, inputs.output_format);
        let missing = || ShaderError::Missing {
            file: format!("debug view {view}: the renderer has no such target"),
        };
        let depth_of = || t.gbuffer_depth.or(t.depth);
        let mut params = [
            frame.depth_range[1].max(1e-3),
            t.filter[0],
            t.filter[1],
            t.filter[2],
        ];
        if view == DebugView::LightHeatmap {
            let d = t.gbuffer_depth.ok_or_else(missing)?;
            self.record_count(ctx, shaders, encoder, d, inputs)?;
        }
        let count_view;
        let (kind, sources): (BufferKind, Vec<&RenderTarget>) = match view {
            DebugView::Albedo => (BufferKind::Rgb, vec![t.albedo.ok_or_else(missing)?]),
            DebugView::Specular => (BufferKind::Rgb, vec![t.specular.ok_or_else(missing)?]),
            DebugView::Exponent => match (t.exponent, t.specular) {
                (Some(e), _) => (BufferKind::ExponentRed, vec![e]),
                (None, Some(s)) => (BufferKind::ExponentAlpha, vec![s]),
                _ => return Err(missing().into()),
            },
            DebugView::GbufferNormals => {
                let (n, enc) = t.normal.ok_or_else(missing)?;
                (
                    BufferKind::Normals(enc),
                    vec![n, depth_of().ok_or_else(missing)?],
                )
            }
            DebugView::Depth => (BufferKind::Depth, vec![depth_of().ok_or_else(missing)?]),
            DebugView::LightDiffuse => {
                (BufferKind::Rgb, vec![t.light_diffuse.ok_or_else(missing)?])
            }
            DebugView::LightSpecular => {
                (BufferKind::Rgb, vec![t.light_specular.ok_or_else(missing)?])
            }
            DebugView::Ids => (BufferKind::Ids, vec![t.id.ok_or_else(missing)?]),
            DebugView::Edges => (
                BufferKind::Edges,
                vec![
                    t.id.ok_or_else(missing)?,
                    t.gbuffer_depth.ok_or_else(missing)?,
                ],
            ),
            DebugView::LightHeatmap => {
                count_view = self.count.as_ref().ok_or_else(missing)?;
                (BufferKind::HeatCount, vec![count_view])
            }
            _ => return Err(missing().into()),
        };
        if view != DebugView::Depth {
            params[0] = 0.0;
        }
        let pipe = Pipe::Buffer(kind);
        let source = sources[0];
        let size = (source.width, source.height);
        let views: Vec<wgpu::TextureView> = sources.iter().map(|s| s.view.clone()).collect();
        self.write_uniform(ctx, frame, size, params);
        self.pipeline(ctx, shaders, scene, pipe, format)?;
        let refs: Vec<&wgpu::TextureView> = views.iter().collect();
        let group = self.group(ctx, scene, pipe, &refs);
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("debug buffer view"),
            color_attachments: &[passes::color_attachment(
                inputs.output,
                Some(wgpu::Color::BLACK),
            )],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if let Some(p) = self.pipelines.get(&(pipe, format)) {
            pass.set_pipeline(p);
            pass.set_bind_group(0, scene.frame_bind_group(), &[]);
            pass.set_bind_group(1, &scene.empty_material_bind_group, &[]);
            pass.set_bind_group(2, &group, &[]);
            pass.draw(0..3, 0..1);
        }
        Ok(())
    }
}

/// The item's index range, clamped to the mesh (as [`GpuScene::draw`] does).
fn index_range(item: &DrawItem, index_count: u32) -> std::ops::Range<u32> {
    let end = item
        .first_index
        .saturating_add(item.index_count)
        .min(index_count);
    item.first_index.min(end)..end
}

/// A technique with a debug view drawn after its frame ([`wrap`]).
pub struct Debugged {
    inner: Box<dyn Renderer>,
    view: DebugView,
    /// `None` when the technique lacks the view (the lit picture is shown).
    pass: Option<DebugPass>,
    fallbacks: Vec<String>,
    line: String,
}

/// `inner` showing `view`: `inner` itself for the lit picture and for the views it draws
/// itself ([`is_native`]), else a [`Debugged`] (which says so in its
/// [`fallbacks`](Renderer::fallbacks) when the technique lacks the view).
pub fn wrap(
    ctx: &GpuContext,
    scene: &GpuScene,
    inner: Box<dyn Renderer>,
    view: DebugView,
    wire: WireMode,
) -> Box<dyn Renderer> {
    let technique = inner.technique();
    if view == DebugView::None || is_native(technique, view) {
        return inner;
    }
    let mut fallbacks = inner.fallbacks().to_vec();
    let has = views_of(technique).contains(&view);
    let pass = has.then(|| DebugPass::new(ctx, wire));
    let line = if !has {
        let l = format!(
            "debug view {view} is not available for {technique} (it has: {}); the lit picture is shown",
            names_of(technique)
        );
        fallbacks.push(l.clone());
        l
    } else {
        let mut l = format!("debug view {view}: {}", view.describe());
        if let Some(a) = Attribute::of(view) {
            let meshes: Vec<_> = scene.meshes.iter().flatten().collect();
            let with = meshes.iter().filter(|m| a.buffer(m).is_some()).count();
            l += &match (with, meshes.len()) {
                (w, n) if w == n => format!("; every mesh ({n}) has them"),
                (0, n) => format!("; no mesh of the {n} has them (drawn striped magenta)"),
                (w, n) => format!(
                    "; {w} of {n} meshes have them, the {} without are striped magenta",
                    n - w
                ),
            };
        }
        if view == DebugView::Wireframe {
            let line_mode = pass.as_ref().is_some_and(|p| p.line_mode());
            l += if line_mode {
                " (line polygon mode)"
            } else {
                " (barycentric shader)"
            };
        }
        l
    };
    Box::new(Debugged {
        inner,
        view,
        pass,
        fallbacks,
        line,
    })
}

impl Debugged {
    /// The view shown.
    pub fn view(&self) -> DebugView {
        self.view
    }
}

impl Renderer for Debugged {
    fn technique(&self) -> Technique {
        self.inner.technique()
    }

    fn resize(&mut self, ctx: &GpuContext, width: u32, height: u32) {
        // The view's own targets follow the frame's size in `record`.
        self.inner.resize(ctx, width, height);
    }

    fn render(
        &mut self,
        ctx: &GpuContext,
        shaders: &mut ShaderLibrary,
        inputs: &FrameInputs<'_>,
    ) -> Result<Vec<PassTiming>, RenderError> {
        let timings = self.inner.render(ctx, shaders, inputs)?;
        if let Some(pass) = &mut self.pass {
            let technique = self.inner.technique();
            pass.record(
                ctx,
                shaders,
                self.view,
                technique,
                &self.inner.debug_targets(),
                inputs,
            )?;
        }
        Ok(timings)
    }

    fn target_bytes(&self) -> u64 {
        self.inner.target_bytes() + self.pass.as_ref().map_or(0, |p| p.target_bytes())
    }

    fn profiler(&self) -> &GpuProfiler {
        self.inner.profiler()
    }

    fn settings_used(&self) -> Option<&GBufferSettings> {
        self.inner.settings_used()
    }

    fn fallbacks(&self) -> &[String] {
        &self.fallbacks
    }

    fn hdr_color(&self) -> Option<&wgpu::Texture> {
        self.inner.hdr_color()
    }

    fn grid_counters(&self) -> Option<light_grid::GridCounters> {
        self.inner.grid_counters()
    }

    fn debug_views(&self) -> &'static [DebugView] {
        self.inner.debug_views()
    }

    fn debug_targets(&self) -> DebugTargets<'_> {
        self.inner.debug_targets()
    }

    fn debug_line(&self) -> Option<String> {
        Some(self.line.clone())
    }

    fn last_plan(&self) -> Option<&FramePlan> {
        self.inner.last_plan()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_technique_lists_its_views_and_the_names_parse() {
        use clap::ValueEnum;
        for t in Technique::ALL {
            let views = views_of(t);
            assert!(views.contains(&DebugView::Wireframe), "{t}");
            assert!(views.contains(&DebugView::LightHeatmap), "{t}");
            assert!(!views.contains(&DebugView::None), "{t}");
        }
        assert!(views_of(Technique::InferredLighting).contains(&DebugView::Edges));
        assert!(!views_of(Technique::Forward).contains(&DebugView::Albedo));
        for v in DebugView::ALL {
            assert_eq!(DebugView::from_str(v.name(), true).unwrap(), v);
        }
    }

    #[test]
    fn key_cycles_visit_each_view_then_the_lit_picture() {
        let views = DebugView::VERTEX;
        let mut v = DebugView::None;
        let mut seen = Vec::new();
        for _ in 0..4 {
            v = next_in_cycle(v, &views, 1);
            seen.push(v);
        }
        assert_eq!(
            seen,
            [
                DebugView::Normals,
                DebugView::Tangents,
                DebugView::Uvs,
                DebugView::None
            ]
        );
        // From a view of another key, the cycle starts over; backwards from it, the last.
        assert_eq!(
            next_in_cycle(DebugView::Boxes, &views, 1),
            DebugView::Normals
        );
        assert_eq!(next_in_cycle(DebugView::Boxes, &views, -1), DebugView::Uvs);
        assert_eq!(
            next_in_cycle(DebugView::Normals, &views, -1),
            DebugView::None
        );
    }

    #[test]
    fn box_lines_draw_twelve_edges_per_box_coloured_by_culling() {
        let boxes = [
            InstanceBox {
                min: [0.0; 3],
                max: [1.0; 3],
                state: BoxState::Drawn,
            },
            InstanceBox {
                min: [0.0; 3],
                max: [2.0; 3],
                state: BoxState::Culled,
            },
        ];
        let lines = box_lines(&boxes);
        assert_eq!(lines.len(), 2 * 24);
        assert_eq!(lines[0].color, [0.1, 1.0, 0.1, 1.0]);
        assert_eq!(lines[24].color, [1.0, 0.1, 0.1, 1.0]);
        // Every edge is axis-aligned and of the box's size.
        for pair in lines[..24].chunks(2) {
            let d = Vec3::from(pair[1].position) - Vec3::from(pair[0].position);
            assert!((d.length() - 1.0).abs() < 1e-6, "{d}");
        }
    }
}
