//! Small packs built by hand from the format types, for tests of the runtime that must not wait
//! for (or depend on) the cooker. The analytic scenes of the image tests are
//! `reference::FlatScene`s.

use shadelab_format::{
    Aabb, Blob, IndexFormat, Light, LightKind, Material, Mesh, MeshInstance, Node, Pack,
    ShadingModel, Slot, Submesh, IDENTITY, NONE,
};

/// A grey Lambert material.
pub fn grey_material() -> Material {
    Material {
        name: "grey".into(),
        model: ShadingModel::Lambert,
        emission: Slot {
            color: [0.0, 0.0, 0.0, 1.0],
            texture: NONE,
        },
        diffuse: Slot {
            color: [0.5, 0.5, 0.5, 1.0],
            texture: NONE,
        },
        specular: Slot {
            color: [0.0, 0.0, 0.0, 1.0],
            texture: NONE,
        },
        shininess: 0.0,
        normal_map: NONE,
        opacity: 1.0,
        double_sided: false,
        features: 0,
    }
}

/// One triangle (z = 0, facing +Z), one node, one instance, one grey material, one point light.
pub fn triangle_pack() -> Pack {
    let aabb = Aabb {
        min: [0.0; 3],
        max: [1.0, 1.0, 0.0],
    };
    Pack {
        source_name: "triangle.dae".into(),
        source_hash: [1; 32],
        cooker_version: "test".into(),
        axis: IDENTITY,
        meshes: vec![Mesh {
            name: "triangle".into(),
            vertex_count: 3,
            positions: Blob::from_f32s(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
            normals: Blob::from_f32s(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0]),
            tangents: None,
            uvs: None,
            colors: None,
            index_format: IndexFormat::U16,
            index_count: 3,
            indices: Blob::from_bytes(&[0, 0, 1, 0, 2, 0]),
            submeshes: vec![Submesh {
                first_index: 0,
                index_count: 3,
                material_symbol: "grey".into(),
                aabb,
            }],
            aabb,
        }],
        materials: vec![grey_material()],
        textures: vec![],
        nodes: vec![Node {
            name: "root".into(),
            parent: NONE,
            ops: vec![],
        }],
        mesh_instances: vec![MeshInstance {
            node: 0,
            mesh: 0,
            materials: vec![0],
            world_aabb: aabb,
        }],
        lights: vec![Light {
            name: "lamp".into(),
            node: 0,
            kind: LightKind::Point,
            color: [1.0, 1.0, 1.0],
            constant_attenuation: 1.0,
            linear_attenuation: 0.0,
            quadratic_attenuation: 1.0,
            falloff_angle: 180.0,
            falloff_exponent: 0.0,
            radius: 16.0,
            direction: [0.0, 0.0, -1.0],
        }],
        cameras: vec![],
        animations: vec![],
        world_aabb: aabb,
        features: shadelab_format::features::POINT_LIGHT,
        warnings: vec![],
    }
}
