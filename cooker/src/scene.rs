//! The scene IR between the COLLADA front end and the back end: Y up, metres, triangles only,
//! ids resolved to indices. Produced by [`crate::collada::load`] (parse + lower), consumed by
//! [`crate::consolidate`], [`crate::textures`] and [`crate::encode`].
//!
//! Node, light, camera and animation records are already the pack's own types
//! (`shadelab_format`), because lowering fully determines them; geometry, materials and images
//! still have work ahead of them.

use shadelab_format as format;
use std::path::PathBuf;

/// A lowered COLLADA document.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// The `.dae` file.
    pub source: PathBuf,
    /// Source-to-pack frame conversion (rotation for `up_axis`, times `unit meter`),
    /// column-major. Already applied to geometry, lights and cameras; node transform stacks stay
    /// in the source frame (see `shadelab_format::local_matrix`).
    pub axis: [f32; 16],
    /// `<unit meter>` of the file (1.0 when absent).
    pub unit: f32,
    pub geometries: Vec<Geometry>,
    pub materials: Vec<Material>,
    pub images: Vec<Image>,
    /// Nodes in document order, parents before children (instance_node copies included).
    pub nodes: Vec<format::Node>,
    pub instances: Vec<Instance>,
    /// Instantiated lights. `radius` is 0 where the light has no finite radius
    /// (kl = kq = 0), as in the pack.
    pub lights: Vec<format::Light>,
    /// Instantiated cameras in document order.
    pub cameras: Vec<format::Camera>,
    pub animations: Vec<format::AnimationChannel>,
    /// Things skipped or approximated (lines, skins cooked in bind pose…), for the log and pack.
    pub warnings: Vec<String>,
}

/// A `<geometry>` after triangulation: one part per primitive element.
#[derive(Debug, Clone, Default)]
pub struct Geometry {
    /// The `<geometry>` id.
    pub id: String,
    pub parts: Vec<Part>,
}

/// One primitive element (`<triangles>`, `<polylist>`…), triangulated and de-indexed into its
/// own vertex arrays. Vertices are unique per index tuple of the source (so a 100 MB file does
/// not expand to a vertex per corner); welding by value happens in `consolidate`.
#[derive(Debug, Clone, Default)]
pub struct Part {
    /// The primitive's `material` symbol ("" when absent).
    pub material_symbol: String,
    /// Metres, Y up (converted).
    pub positions: Vec<[f32; 3]>,
    /// Converted, not necessarily normalised; None when the file has none.
    pub normals: Option<Vec<[f32; 3]>>,
    /// First TEXCOORD set (or the one `bind_vertex_input` chose), V flipped so that (0, 0) is
    /// the top-left of the image as wgpu samples it: `v' = 1 − v`.
    pub uvs: Option<Vec<[f32; 2]>>,
    /// Linear RGBA of the primitive's `COLOR` input (lowest set; alpha 1 for an RGB source),
    /// None when it has none.
    pub colors: Option<Vec<[f32; 4]>>,
    /// Triangle list into the arrays above, counter-clockwise front faces in the pack frame.
    pub indices: Vec<u32>,
}

/// A reference from a material slot to an image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TextureRef {
    /// Index into `Scene::images`.
    pub image: usize,
}

/// A material slot: colour, or texture standing for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slot {
    /// Linear RGBA.
    pub color: [f32; 4],
    pub texture: Option<TextureRef>,
}

impl Slot {
    pub const BLACK: Slot = Slot {
        color: [0.0, 0.0, 0.0, 1.0],
        texture: None,
    };
}

/// A `<material>` with its profile_COMMON effect resolved (docs/SHADING.md table).
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// The `<material>` id.
    pub id: String,
    pub model: format::ShadingModel,
    pub emission: Slot,
    pub diffuse: Slot,
    pub specular: Slot,
    pub shininess: f32,
    /// A tangent-space normal map (FCOLLADA/MAX3D/OpenCOLLADA `<bump>`).
    pub normal_map: Option<TextureRef>,
    /// 1 = opaque (COLLADA `<transparent>`/`<transparency>` rules applied).
    pub opacity: f32,
    pub double_sided: bool,
}

impl Material {
    /// The fallback for unbound material symbols: grey Lambert.
    pub fn fallback() -> Material {
        Material {
            id: "default".into(),
            model: format::ShadingModel::Lambert,
            emission: Slot::BLACK,
            diffuse: Slot {
                color: [0.6, 0.6, 0.6, 1.0],
                texture: None,
            },
            specular: Slot::BLACK,
            shininess: 0.0,
            normal_map: None,
            opacity: 1.0,
            double_sided: false,
        }
    }
}

/// An `<image>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// The `<image>` id.
    pub id: String,
    /// The URI as written.
    pub uri: String,
    /// Where the URI resolves to on disk (it may not exist).
    pub path: Option<PathBuf>,
}

/// An `<instance_geometry>` (a skinned mesh's `<instance_controller>` lowers to one too).
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    /// Index into `Scene::nodes`.
    pub node: u32,
    /// Index into `Scene::geometries`.
    pub geometry: usize,
    /// `<instance_material symbol target>` pairs: symbol → index into `Scene::materials`.
    pub bindings: Vec<(String, usize)>,
}
