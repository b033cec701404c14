//! `--texture-format rgba8` against the default BC: the bundled showroom (BC7 colour textures,
//! BC5 normal maps) cooked both ways by the cooker library and rendered headless with forward
//! shading from both of its cameras. The uncompressed pack holds only RGBA8 textures with the
//! same mip chains, and its image is close to the BC one: what the player sees of BC7/BC5 is
//! their quantisation only, not a different decoding of normals (Z rebuilt from X and Y in both).
//!
//! Tolerance: mean absolute difference ≤ 0.6 steps of 8 bits over R, G and B, 99th percentile of
//! the largest channel difference per pixel ≤ 6 steps, PSNR ≥ 45 dB. Measured on lavapipe
//! (Mesa 22.3, Debian 12) at the default quality, `fast`: mean 0.20 and 0.22 steps, p99 2, max 4,
//! 54.5 and 54.3 dB for cameras 0 and 1 (at `balanced`, the default before issue 14: 0.20 and
//! 0.21 steps, 54.5 and 54.4 dB). (BC at `fast` stores the showroom's textures at 47–58 dB, or
//! exactly; see `cooker textures` in docs/BENCHMARKS.md.)
//!
//! GPU test: runs on lavapipe at 320 × 180.

use std::path::{Path, PathBuf};

use shadelab_cooker::settings::{Settings, TextureEncoding};
use shadelab_format::{self as format, ArchivedTextureFormat};
use shadelab_runtime::headless::{Headless, HeadlessOptions};
use shadelab_runtime::image::{compare, psnr};
use shadelab_runtime::{PackFile, Technique};

fn cook_showroom(dir: &Path, texture_format: TextureEncoding) -> PathBuf {
    let dae = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/showroom.dae");
    let settings = Settings {
        texture_format,
        ..Settings::default()
    };
    let pack = shadelab_cooker::build::cook_file(&dae, &settings)
        .unwrap_or_else(|e| panic!("{}: {e}", dae.display()));
    let path = dir.join(format!("showroom-{texture_format}.pack"));
    std::fs::write(&path, format::to_bytes(&pack).unwrap()).unwrap();
    path
}

#[test]
fn rgba8_textures_render_like_bc() {
    let dir = tempfile::tempdir().unwrap();
    let bc = cook_showroom(dir.path(), TextureEncoding::Bc);
    let rgba8 = cook_showroom(dir.path(), TextureEncoding::Rgba8);
    assert_ne!(std::fs::read(&bc).unwrap(), std::fs::read(&rgba8).unwrap());
    {
        let (a, b) = (
            PackFile::open(&bc).unwrap(),
            PackFile::open(&rgba8).unwrap(),
        );
        let (a, b) = (a.pack(), b.pack());
        assert_eq!(a.textures.len(), b.textures.len());
        assert!(!b.textures.is_empty());
        let mut compressed = 0;
        for (ta, tb) in a.textures.iter().zip(b.textures.iter()) {
            assert_eq!(ta.mips.len(), tb.mips.len(), "{}", ta.name.as_str());
            let expected = match ta.format {
                ArchivedTextureFormat::Bc7Srgb | ArchivedTextureFormat::Rgba8Srgb => {
                    ArchivedTextureFormat::Rgba8Srgb
                }
                ArchivedTextureFormat::Bc5Unorm | ArchivedTextureFormat::Rgba8Unorm => {
                    ArchivedTextureFormat::Rgba8Unorm
                }
            };
            compressed += matches!(
                ta.format,
                ArchivedTextureFormat::Bc7Srgb | ArchivedTextureFormat::Bc5Unorm
            ) as usize;
            assert_eq!(tb.format, expected, "{}", tb.name.as_str());
        }
        assert!(
            compressed >= 2,
            "the bc pack should hold BC7 and BC5 textures"
        );
    }

    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    for camera in 0..2 {
        let options = HeadlessOptions {
            technique: Technique::Forward,
            camera: Some(camera).into(),
            width: 320,
            height: 180,
            ..HeadlessOptions::default()
        };
        let render = |pack: &Path| {
            let r = session
                .render(pack, &options)
                .unwrap_or_else(|e| panic!("{}: {e}", pack.display()));
            assert!(
                r.warnings.is_empty(),
                "{}: {:?}",
                pack.display(),
                r.warnings
            );
            r.image
        };
        let (expected, actual) = (render(&bc), render(&rgba8));
        let name = format!("texture_format_rgba8_vs_bc_camera{camera}");
        let c = compare(&actual, &expected);
        let db = psnr(&actual, &expected);
        eprintln!("camera {camera}: {c}, PSNR {db:.2} dB");
        if db < 45.0 {
            let where_ = shadelab_testkit::write_failure_images(&name, &actual, &expected);
            panic!("{name}: PSNR {db:.2} dB < 45 dB ({c}); {where_}");
        }
        shadelab_testkit::assert_close(&name, &actual, &expected, 0.6, 6);
    }
}
