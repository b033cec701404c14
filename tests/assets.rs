//! The bundled scenes in `assets/`: they are what `cooker/examples/make_assets.rs` writes (byte
//! for byte), and they cook into packs that hold exactly what `assets/README.md` promises.

#[path = "../cooker/examples/make_assets.rs"]
#[allow(
    dead_code,
    reason = "the example's main and command-line parsing are not used by the test"
)]
mod make_assets;

use shadelab_cooker::build::cook_file;
use shadelab_cooker::settings::Settings;
use shadelab_format::{features, LightKind, Pack, TextureFormat, NONE};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets")
}

fn files(dir: &Path, base: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, base, out);
        } else if p.extension().is_some_and(|x| x == "dae" || x == "png") {
            let rel = p
                .strip_prefix(base)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            out.insert(rel, std::fs::read(&p).unwrap());
        }
    }
}

#[test]
fn committed_assets_are_what_the_generator_writes() {
    let tmp = tempfile::tempdir().unwrap();
    make_assets::run(tmp.path()).unwrap();
    let mut generated = BTreeMap::new();
    files(tmp.path(), tmp.path(), &mut generated);
    let mut committed = BTreeMap::new();
    files(&assets(), &assets(), &mut committed);
    assert_eq!(
        generated.keys().collect::<Vec<_>>(),
        committed.keys().collect::<Vec<_>>(),
        "assets/ and the generator's output list different files"
    );
    for (name, bytes) in &generated {
        assert!(
            committed[name] == *bytes,
            "assets/{name} differs from what make_assets writes; run \
             `cargo run --release -p shadelab-cooker --example make_assets`"
        );
    }
    let total: usize = committed.values().map(Vec::len).sum();
    assert!(total < 2_000_000, "assets/ holds {total} bytes");
}

fn cook(name: &str) -> Pack {
    cook_file(&assets().join(name), &Settings::default())
        .unwrap_or_else(|e| panic!("{name} does not cook: {e}"))
}

/// (name, vertices, triangles) of each mesh.
fn meshes(pack: &Pack) -> Vec<(&str, u32, u32)> {
    pack.meshes
        .iter()
        .map(|m| (m.name.as_str(), m.vertex_count, m.index_count / 3))
        .collect()
}

fn lights(pack: &Pack) -> [usize; 4] {
    let n = |k: LightKind| pack.lights.iter().filter(|l| l.kind == k).count();
    [
        n(LightKind::Ambient),
        n(LightKind::Directional),
        n(LightKind::Point),
        n(LightKind::Spot),
    ]
}

fn assert_bounds(pack: &Pack, min: [f32; 3], max: [f32; 3]) {
    let b = pack.world_aabb;
    for i in 0..3 {
        assert!(
            (b.min[i] - min[i]).abs() < 1e-4 && (b.max[i] - max[i]).abs() < 1e-4,
            "world bounds {b:?}, expected {min:?}..{max:?}"
        );
    }
}

#[test]
fn showroom_cooks_with_every_feature_it_is_bundled_for() {
    let pack = cook("showroom.dae");
    assert_eq!(pack.warnings, Vec::<String>::new());
    // Welded counts: shared corners of a grid weld, faces with their own normals do not.
    assert_eq!(
        meshes(&pack),
        vec![
            ("Floor-mesh", 49, 72),
            ("Walls-mesh", 42, 48),
            ("Pedestal-mesh", 24, 12),
            // Concave 10-gon caps: 8 triangles each, plus 10 side quads.
            ("Star-mesh", 60, 36),
            // 32-gon caps: 30 triangles each, plus 32 side quads.
            ("Disc-mesh", 192, 124),
            ("Pane-mesh", 24, 12),
            ("Sphere-mesh", 482, 960),
        ]
    );
    // Tangents and UVs only where a material needs them.
    for m in &pack.meshes {
        let textured = m.name == "Floor-mesh" || m.name == "Walls-mesh";
        assert_eq!(m.uvs.is_some(), textured, "{}: uvs", m.name);
        assert_eq!(m.tangents.is_some(), textured, "{}: tangents", m.name);
    }
    // Z_UP converted to Y up: the floor is y = 0, the walls 4 m high, at z = -6 and x = -6.
    assert_bounds(&pack, [-6.0, 0.0, -6.0], [6.0, 4.0, 6.0]);
    assert_eq!(lights(&pack), [1, 1, 2, 1]);
    assert_eq!(pack.cameras.len(), 2);
    assert_eq!(pack.animations.len(), 2);
    assert_eq!(pack.mesh_instances.len(), 7);

    assert_eq!(pack.textures.len(), 5);
    let normal_maps: Vec<&str> = pack
        .textures
        .iter()
        .filter(|t| t.format == TextureFormat::Bc5Unorm)
        .map(|t| t.name.as_str())
        .collect();
    assert_eq!(normal_maps.len(), 2, "{normal_maps:?}");
    assert!(pack.textures.iter().all(|t| !t.placeholder));
    let material = |name: &str| {
        pack.materials
            .iter()
            .find(|m| m.name == name)
            .unwrap_or_else(|| panic!("no material {name}"))
    };
    let tiles = material("Tiles");
    assert_ne!(tiles.normal_map, NONE, "FCOLLADA bump");
    assert_ne!(tiles.diffuse.texture, NONE);
    assert_ne!(tiles.specular.texture, NONE);
    assert_ne!(material("Bricks").normal_map, NONE, "OpenCOLLADA bump");
    assert!((material("Glass").opacity - 0.3).abs() < 1e-6);
    assert_eq!(material("Brass").opacity, 1.0);
    for bit in [
        features::DIFFUSE_TEXTURE,
        features::SPECULAR_TEXTURE,
        features::NORMAL_MAP,
        features::TRANSPARENCY,
        features::AMBIENT_LIGHT,
        features::DIRECTIONAL_LIGHT,
        features::POINT_LIGHT,
        features::SPOT_LIGHT,
        features::ANIMATION,
    ] {
        assert_ne!(pack.features & bit, 0, "feature bit {bit:#x} missing");
    }
}

#[test]
fn light_sweep_cooks_with_its_many_lights_and_instances() {
    let pack = cook("light_sweep.dae");
    assert_eq!(pack.warnings, Vec::<String>::new());
    assert_eq!(
        meshes(&pack),
        vec![("Ground-mesh", 81, 128), ("Box-mesh", 24, 12)]
    );
    assert_eq!(pack.mesh_instances.len(), 50);
    assert_eq!(lights(&pack), [1, 0, 64, 0]);
    assert_eq!(pack.cameras.len(), 2);
    assert_eq!(pack.animations.len(), 1);
    assert_eq!(pack.materials.len(), 3);
    assert!(pack.textures.is_empty());
    // Radius 4 m by construction (docs/SHADING.md read backwards).
    for l in pack.lights.iter().filter(|l| l.kind == LightKind::Point) {
        assert!(
            (l.radius - 4.0).abs() < 1e-3,
            "{}: radius {}",
            l.name,
            l.radius
        );
    }
    // The tallest box sets the top; the ground spans ±8 m.
    let top = pack.world_aabb.max[1];
    assert!(top > 0.4 && top <= 2.2 + 1e-4, "top {top}");
    assert_bounds(&pack, [-8.0, 0.0, -8.0], [8.0, top, 8.0]);
}
