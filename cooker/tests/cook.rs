//! End to end through the library: small COLLADA documents cooked into packs (no cache).

mod common;

use common::{cube_dae, png, write, Look};
use shadelab_cooker::build::cook_file;
use shadelab_cooker::settings::Settings;
use shadelab_format::{features, Aabb, IndexFormat, Pack, TextureFormat};
use std::path::Path;

fn cook(dir: &Path, text: &str) -> Pack {
    let path = write(&dir.join("scene.dae"), text);
    cook_file(&path, &Settings::default()).unwrap()
}

fn f32s(b: &shadelab_format::Blob) -> Vec<f32> {
    b.to_bytes()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

const UNIT: Aabb = Aabb {
    min: [0.0; 3],
    max: [1.0; 3],
};

#[test]
fn cube_with_face_normals_welds_to_24_vertices() {
    let dir = tempfile::tempdir().unwrap();
    // The file has UVs, but the material has no texture: they are dropped.
    let pack = cook(dir.path(), &cube_dae(true, true, Look::default()));
    assert_eq!(pack.meshes.len(), 1);
    let m = &pack.meshes[0];
    assert_eq!(m.name, "cube");
    assert_eq!((m.vertex_count, m.index_count), (24, 36));
    assert_eq!(m.index_format, IndexFormat::U16);
    assert!(m.uvs.is_none() && m.tangents.is_none());
    assert_eq!(m.aabb, UNIT);
    assert_eq!(m.submeshes.len(), 1);
    assert_eq!(m.submeshes[0].aabb, UNIT);
    // The node's translate(2, 0, 0) moves the instance.
    let world = Aabb {
        min: [2.0, 0.0, 0.0],
        max: [3.0, 1.0, 1.0],
    };
    assert_eq!(pack.mesh_instances[0].world_aabb, world);
    assert_eq!(pack.world_aabb, world);
    assert_eq!(pack.materials.len(), 1);
    assert_eq!(pack.mesh_instances[0].materials, vec![0]);
    assert_eq!(pack.features, features::SPECULAR);
}

#[test]
fn cube_without_normals_welds_to_8_vertices() {
    let dir = tempfile::tempdir().unwrap();
    let pack = cook(dir.path(), &cube_dae(false, false, Look::default()));
    let m = &pack.meshes[0];
    // Generated normals are smooth by position, so the 8 corners stay 8 vertices, and the
    // angle weighting makes each normal the cube's diagonal.
    assert_eq!((m.vertex_count, m.index_count), (8, 36));
    let (p, n) = (f32s(&m.positions), f32s(&m.normals));
    for v in 0..8 {
        let d: Vec<f32> = (0..3)
            .map(|i| (p[3 * v + i] - 0.5) * 2.0 / 3f32.sqrt())
            .collect();
        for i in 0..3 {
            assert!((n[3 * v + i] - d[i]).abs() < 1e-5, "vertex {v}: {n:?}");
        }
    }
}

#[test]
fn textured_cube_keeps_uvs_and_gets_bc7() {
    let dir = tempfile::tempdir().unwrap();
    png(&dir.path().join("tex/wood.png"), 64, 32, [120, 80, 40, 255]);
    let look = Look {
        diffuse: Some("tex/wood.png"),
        normal_map: None,
    };
    let pack = cook(dir.path(), &cube_dae(true, true, look));
    let m = &pack.meshes[0];
    assert_eq!(m.vertex_count, 24);
    assert_eq!(m.uvs.as_ref().unwrap().len, 24 * 8);
    assert!(m.tangents.is_none(), "no normal map, no tangents");
    assert_eq!(pack.textures.len(), 1);
    let t = &pack.textures[0];
    assert_eq!(
        (t.width, t.height, t.format, t.placeholder),
        (64, 32, TextureFormat::Bc7Srgb, false)
    );
    assert_eq!(t.mips.len(), 7);
    assert_eq!(t.mips[0].data.len, 16 * 8 * 16);
    assert_eq!(pack.materials[0].diffuse.texture, 0);
    assert_ne!(pack.features & features::DIFFUSE_TEXTURE, 0);
    assert!(pack.warnings.is_empty(), "{:?}", pack.warnings);
}

#[test]
fn normal_mapped_cube_gets_tangents_and_bc5() {
    let dir = tempfile::tempdir().unwrap();
    png(&dir.path().join("d.png"), 16, 16, [200, 200, 200, 255]);
    png(&dir.path().join("n.png"), 16, 16, [128, 128, 255, 255]);
    let look = Look {
        diffuse: Some("d.png"),
        normal_map: Some("n.png"),
    };
    let pack = cook(dir.path(), &cube_dae(true, true, look));
    let m = &pack.meshes[0];
    assert_eq!(m.vertex_count, 24);
    let t = f32s(m.tangents.as_ref().unwrap());
    let n = f32s(&m.normals);
    assert_eq!(t.len(), 24 * 4);
    for v in 0..24 {
        let dot: f32 = (0..3).map(|i| t[4 * v + i] * n[3 * v + i]).sum();
        let len: f32 = (0..3).map(|i| t[4 * v + i].powi(2)).sum::<f32>().sqrt();
        assert!(dot.abs() < 1e-5 && (len - 1.0).abs() < 1e-5, "vertex {v}");
        assert!(t[4 * v + 3].abs() == 1.0);
    }
    let formats: Vec<TextureFormat> = pack.textures.iter().map(|t| t.format).collect();
    assert_eq!(
        formats,
        vec![TextureFormat::Bc7Srgb, TextureFormat::Bc5Unorm]
    );
    assert_eq!(pack.materials[0].normal_map, 1);
    assert_ne!(pack.features & features::NORMAL_MAP, 0);
}

#[test]
fn a_missing_texture_is_a_placeholder_not_a_failure() {
    let dir = tempfile::tempdir().unwrap();
    let look = Look {
        diffuse: Some("nowhere/missing.png"),
        normal_map: None,
    };
    let pack = cook(dir.path(), &cube_dae(true, true, look));
    let t = &pack.textures[0];
    assert!(t.placeholder);
    assert_eq!(t.format, TextureFormat::Rgba8Srgb);
    assert!(pack.meshes[0].uvs.is_some());
    assert!(
        pack.warnings
            .iter()
            .any(|w| w.contains("missing.png") && w.contains("placeholder")),
        "{:?}",
        pack.warnings
    );
}

#[test]
fn same_input_same_bytes_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    png(&dir.path().join("d.png"), 32, 32, [10, 200, 30, 255]);
    png(&dir.path().join("n.png"), 32, 32, [140, 120, 250, 255]);
    let look = Look {
        diffuse: Some("d.png"),
        normal_map: Some("n.png"),
    };
    let path = write(&dir.path().join("scene.dae"), &cube_dae(true, true, look));
    let bytes = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                shadelab_format::to_bytes(&cook_file(&path, &Settings::default()).unwrap()).unwrap()
            })
    };
    let one = bytes(1);
    assert_eq!(one, bytes(1));
    assert_eq!(one, bytes(3));
}

#[test]
fn bytes_do_not_depend_on_how_the_path_is_spelled() {
    // Warnings name files; the pack names them relative to the scene, so the same inputs give
    // the same bytes wherever the project lives and however the command line spells the path.
    let dir = tempfile::tempdir().unwrap();
    let look = Look {
        diffuse: Some("missing.png"),
        normal_map: None,
    };
    let path = write(
        &dir.path().join("sub/scene.dae"),
        &cube_dae(true, true, look),
    );
    let spelled = dir.path().join("sub/../sub/./scene.dae");
    let a = cook_file(&path, &Settings::default()).unwrap();
    let b = cook_file(&spelled, &Settings::default()).unwrap();
    assert!(!a.warnings.is_empty());
    assert!(
        a.warnings
            .iter()
            .all(|w| !w.contains(&dir.path().display().to_string())),
        "{:?}",
        a.warnings
    );
    let same = shadelab_format::to_bytes(&a).unwrap() == shadelab_format::to_bytes(&b).unwrap();
    assert!(same, "{:?}\n{:?}", a.warnings, b.warnings);
}

// Issue 10: a URL that names the document itself (`self.dae#floor`, as in the conformance
// suite's `self.dae`) is resolved per RFC 3986 against the document's own location: it is this
// document, not another one whose geometry would be dropped.
#[test]
fn urls_naming_the_document_itself_are_local() {
    let dir = tempfile::tempdir().unwrap();
    let text = cube_dae(true, false, Look::default());
    let mut own = text.clone();
    for (from, to) in [
        ("url=\"#cube\"", "url=\"self.dae#cube\""),
        ("target=\"#mat\"", "target=\"./self.dae#mat\""),
        ("url=\"#fx\"", "url=\"self.dae#fx\""),
    ] {
        assert!(text.contains(from), "the test document has {from}");
        own = own.replace(from, to);
    }
    let path = write(&dir.path().join("self.dae"), &own);
    let pack = cook_file(&path, &Settings::default()).unwrap();
    assert!(pack.warnings.is_empty(), "{:?}", pack.warnings);
    assert_eq!(pack.mesh_instances.len(), 1);
    assert_eq!(pack.materials[0].name, "mat");
    assert_eq!(pack.materials.len(), 1, "bound, not the fallback");
    // The same text under another name refers to another document: skipped, with a warning.
    let path = write(&dir.path().join("renamed.dae"), &own);
    let pack = cook_file(&path, &Settings::default()).unwrap();
    assert!(pack.mesh_instances.is_empty());
    assert!(
        pack.warnings.iter().any(|w| w.contains("another document")),
        "{:?}",
        pack.warnings
    );
}
