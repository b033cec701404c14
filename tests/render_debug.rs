//! Issue 13's debug views (`runtime/src/renderer/debug.rs`), on the analytic floor (a 60 × 60
//! m floor facing +Y, seen from above, three bounded point lights and one unbounded) with a
//! small copy of the floor above it:
//!
//! - every view of every technique that has it ([`debug::views_of`]) renders through
//!   `player render`'s library call and differs from the lit image in at least 5 % of the
//!   pixels (overlays: in at least 0.5 %, the lines they add);
//! - the wireframe adds white edge pixels, in line polygon mode and with the barycentric
//!   shader (what adapters without `POLYGON_MODE_LINE` get); the boxes add green lines;
//! - the normals view and the decoded G-buffer normals show the floor's +Y as n·½ + ½ =
//!   (0.5, 1, 0.5): bytes (128, 255, 128) within 2 at the image's centre;
//! - a view a technique lacks is refused with an error naming the view, the technique and
//!   the views it has (and in the window, said so by its line);
//! - deferred shading's and deferred lighting's light-volume heat maps agree exactly, and show
//!   whole light counts (at least the unbounded light in every pixel);
//! - the vertex views' line names the attribute a mesh lacks (the floor has no tangents);
//! - a renderer showing a debug view and resized ([`Renderer::resize`]) renders at the new
//!   size exactly what a renderer built at that size renders (every view that reads the
//!   technique's targets, for every technique; the others once).
//!
//! GPU tests: lavapipe, 320 × 180 (200 × 120 after the resize). On failure the images are written
//! (`write_failure_images`).

use std::path::{Path, PathBuf};

use shadelab_format as format;
use shadelab_runtime::gpu::GpuContext;
use shadelab_runtime::headless::{
    Headless, HeadlessOptions, Offscreen, PlayerError, OUTPUT_FORMAT,
};
use shadelab_runtime::image::Image;
use shadelab_runtime::pack::PackFile;
use shadelab_runtime::renderer::debug::{self, DebugView, WireMode};
use shadelab_runtime::renderer::settings::GridSettings;
use shadelab_runtime::renderer::{FrameInputs, GBufferSettings, GpuScene, Renderer, Technique};
use shadelab_runtime::scene::Scene;
use shadelab_runtime::shaders::ShaderLibrary;
use shadelab_testkit::{write_failure_images, FlatScene};

/// The analytic floor and a small copy of it (3 × 3 m, 0.5 m above it, under the view's
/// centre) whose box the view holds: the floor's own box edges lie outside the view.
fn floor_pack(dir: &Path) -> PathBuf {
    let path = dir.join("floor.pack");
    let mut pack = FlatScene::analytic().to_pack();
    let node = pack.nodes.len() as u32;
    pack.nodes.push(format::Node {
        name: "small floor".into(),
        parent: format::NONE,
        ops: vec![
            format::TransformOp::Translate([0.0, 0.5, -4.0]),
            format::TransformOp::Scale([0.05, 0.05, 0.05]),
        ],
    });
    let mut small = pack.mesh_instances[0].clone();
    small.node = node;
    small.world_aabb = format::Aabb {
        min: [-1.5, 0.5, -5.8],
        max: [1.5, 0.5, -2.8],
    };
    pack.mesh_instances.push(small);
    let bytes = format::to_bytes(&pack).unwrap();
    std::fs::write(&path, bytes).unwrap();
    path
}

fn settings(view: DebugView) -> GBufferSettings {
    GBufferSettings {
        grid: GridSettings {
            debug_view: view,
            ..GridSettings::DEFAULT
        },
        ..GBufferSettings::default()
    }
}

fn render(session: &Headless, pack: &Path, technique: Technique, view: DebugView) -> Image {
    let options = HeadlessOptions {
        technique,
        camera: Some(0).into(),
        settings: settings(view),
        ..HeadlessOptions::default()
    };
    session
        .render(pack, &options)
        .unwrap_or_else(|e| panic!("{technique} {view}: {e}"))
        .image
}

fn px(img: &Image, x: u32, y: u32) -> [u8; 3] {
    let i = 4 * (y * img.width + x) as usize;
    [img.rgba[i], img.rgba[i + 1], img.rgba[i + 2]]
}

fn pixels(img: &Image) -> impl Iterator<Item = [u8; 3]> + '_ {
    img.rgba.chunks_exact(4).map(|p| [p[0], p[1], p[2]])
}

/// Pixels whose colour differs by more than 2 in a channel.
fn differing(a: &Image, b: &Image) -> usize {
    pixels(a)
        .zip(pixels(b))
        .filter(|(p, q)| p.iter().zip(q).any(|(x, y)| x.abs_diff(*y) > 2))
        .count()
}

fn count(img: &Image, f: impl Fn([u8; 3]) -> bool) -> usize {
    pixels(img).filter(|p| f(*p)).count()
}

fn close(p: [u8; 3], q: [u8; 3], tolerance: u8) -> bool {
    p.iter().zip(q).all(|(x, y)| x.abs_diff(y) <= tolerance)
}

const WHITE: fn([u8; 3]) -> bool = |p| p == [255, 255, 255];
const FLOOR_UP: [u8; 3] = [128, 255, 128];

/// Every view of `technique` against its lit image.
fn views_differ_from_the_lit_image(technique: Technique) {
    let dir = tempfile::tempdir().unwrap();
    let pack = floor_pack(dir.path());
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    let lit = render(&session, &pack, technique, DebugView::None);
    let all = (lit.width * lit.height) as usize;
    let (cx, cy) = (lit.width / 2, lit.height / 2);
    for &view in debug::views_of(technique) {
        let img = render(&session, &pack, technique, view);
        let name = format!("debug_{technique}_{view}");
        let fail =
            |what: String| -> ! { panic!("{what}; {}", write_failure_images(&name, &img, &lit)) };
        let n = differing(&img, &lit);
        let least = if view.kind() == debug::ViewKind::Overlay {
            all / 200
        } else {
            all / 20
        };
        if n < least {
            fail(format!("{technique} {view}: only {n} of {all} pixels differ from the lit image (at least {least})"));
        }
        match view {
            DebugView::Wireframe => {
                let (w, l) = (count(&img, WHITE), count(&lit, WHITE));
                if w < l + all / 200 {
                    fail(format!(
                        "{technique} wireframe: {w} white pixels, the lit image {l}"
                    ));
                }
            }
            DebugView::Boxes => {
                let green = |p: [u8; 3]| p[1] > 200 && p[0] < 80 && p[2] < 80;
                if count(&img, green) < 50 {
                    fail(format!(
                        "{technique} boxes: {} green pixels",
                        count(&img, green)
                    ));
                }
            }
            DebugView::Normals | DebugView::GbufferNormals => {
                let p = px(&img, cx, cy);
                if !close(p, FLOOR_UP, 2) {
                    fail(format!(
                        "{technique} {view}: the floor at the centre is {p:?}, not {FLOOR_UP:?}"
                    ));
                }
            }
            _ => {}
        }
    }
}

#[test]
fn forward_views() {
    views_differ_from_the_lit_image(Technique::Forward);
}

#[test]
fn deferred_shading_views() {
    views_differ_from_the_lit_image(Technique::DeferredShading);
}

#[test]
fn deferred_lighting_views() {
    views_differ_from_the_lit_image(Technique::DeferredLighting);
}

#[test]
fn inferred_lighting_views() {
    views_differ_from_the_lit_image(Technique::InferredLighting);
}

#[test]
fn clustered_forward_views() {
    views_differ_from_the_lit_image(Technique::ClusteredForward);
}

#[test]
fn tiled_deferred_views() {
    views_differ_from_the_lit_image(Technique::TiledDeferred);
}

#[test]
fn a_view_the_technique_lacks_is_refused_with_what_it_has() {
    let dir = tempfile::tempdir().unwrap();
    let pack = floor_pack(dir.path());
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    for (technique, view) in [
        (Technique::Forward, DebugView::Albedo),
        (Technique::DeferredShading, DebugView::Edges),
        (Technique::TiledDeferred, DebugView::LightDiffuse),
    ] {
        let options = HeadlessOptions {
            technique,
            settings: settings(view),
            ..HeadlessOptions::default()
        };
        let e = session.render(&pack, &options).unwrap_err();
        assert!(matches!(e, PlayerError::NoDebugView { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains(view.name())
                && msg.contains(technique.name())
                && msg.contains("wireframe")
                && msg.contains("light-heatmap"),
            "{msg}"
        );
    }
}

/// The floor pack on the GPU, shared by the library-level tests' renderers.
struct Fixture {
    _dir: tempfile::TempDir,
    ctx: GpuContext,
    scene: Scene,
    gpu: GpuScene,
    shaders: ShaderLibrary,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = tempfile::tempdir().unwrap();
        let pack = floor_pack(dir.path());
        let ctx = GpuContext::headless().expect("a GPU adapter (lavapipe in CI)");
        let file = PackFile::open(&pack).unwrap();
        let mut scene = Scene::from_pack(file.pack());
        scene.update(0.0);
        let gpu = GpuScene::from_file(&ctx, &file, &scene);
        ctx.wait();
        Fixture {
            _dir: dir,
            ctx,
            scene,
            gpu,
            shaders: ShaderLibrary::new(),
        }
    }

    /// Frames of one renderer showing `view` (built at the first size, resized to each),
    /// read back; the wireframe mode can be chosen.
    fn frames(
        &mut self,
        technique: Technique,
        view: DebugView,
        wire: WireMode,
        sizes: &[(u32, u32)],
    ) -> Vec<Image> {
        let ctx = &self.ctx;
        let (w0, h0) = sizes[0];
        // `Technique::build` shows the settings' view (the automatic wireframe mode); the
        // barycentric one is asked of `debug::wrap` directly.
        let mut renderer: Box<dyn Renderer> = match wire {
            WireMode::Auto => technique.build(ctx, &self.gpu, w0, h0, &settings(view)),
            WireMode::Barycentric => {
                let plain = technique.build(ctx, &self.gpu, w0, h0, &settings(DebugView::None));
                debug::wrap(ctx, &self.gpu, plain, view, wire)
            }
        };
        let mut out = Vec::new();
        for &(w, h) in sizes {
            renderer.resize(ctx, w, h);
            let camera = self.scene.view_or_default(0, w as f32 / h as f32);
            let frame = self.gpu.prepare(ctx, &self.scene, &camera, w, h, 0.0);
            let target = Offscreen::new(ctx, w, h);
            renderer
                .render(
                    ctx,
                    &mut self.shaders,
                    &FrameInputs {
                        scene: &self.gpu,
                        frame: &frame,
                        output: &target.view,
                        output_format: OUTPUT_FORMAT,
                        wait_for_timings: true,
                    },
                )
                .unwrap_or_else(|e| panic!("{technique} {view}: {e}"));
            out.push(target.read(ctx).unwrap());
        }
        let errors = ctx.take_errors();
        assert!(errors.is_empty(), "{technique} {view}: {errors:?}");
        out
    }
}

/// [`Fixture::frames`] on a fixture of its own.
fn frames(
    technique: Technique,
    view: DebugView,
    wire: WireMode,
    sizes: &[(u32, u32)],
) -> Vec<Image> {
    Fixture::new().frames(technique, view, wire, sizes)
}

#[test]
fn the_barycentric_wireframe_draws_edges_like_the_line_mode() {
    let size = [(320, 180)];
    for technique in [Technique::Forward, Technique::InferredLighting] {
        let lit = frames(technique, DebugView::None, WireMode::Auto, &size).remove(0);
        let bary = frames(
            technique,
            DebugView::Wireframe,
            WireMode::Barycentric,
            &size,
        )
        .remove(0);
        let lines = frames(technique, DebugView::Wireframe, WireMode::Auto, &size).remove(0);
        let all = (lit.width * lit.height) as usize;
        let (b, l, n) = (
            count(&bary, WHITE),
            count(&lines, WHITE),
            count(&lit, WHITE),
        );
        // Both add edges; the barycentric ones are about a pixel wide on each side of an edge
        // (up to twice the line mode's), and never fill the image.
        assert!(
            b > n + all / 200 && b < all / 3 && l > n + all / 200,
            "{technique}: white pixels: barycentric {b}, line mode {l}, lit {n}; {}",
            write_failure_images(&format!("debug_barycentric_{technique}"), &bary, &lines)
        );
    }
}

#[test]
fn a_resized_renderer_keeps_its_debug_view() {
    // Every view of every technique that reads the technique's targets: built at 320 × 180
    // and resized to 200 × 120 (another aspect), it renders what a renderer built at
    // 200 × 120 renders.
    let mut f = Fixture::new();
    let (big, small) = ((320, 180), (200, 120));
    for technique in Technique::ALL {
        let lit = f
            .frames(technique, DebugView::None, WireMode::Auto, &[small])
            .remove(0);
        // The boxes, light volumes, tangents and UVs read nothing of the technique's (the
        // wireframe reads its depth, and normals stand for the vertex views): once, with
        // forward shading.
        let shared = [
            DebugView::Boxes,
            DebugView::LightVolumes,
            DebugView::Tangents,
            DebugView::Uvs,
        ];
        for &view in debug::views_of(technique) {
            if technique != Technique::Forward && shared.contains(&view) {
                continue;
            }
            let resized = f
                .frames(technique, view, WireMode::Auto, &[big, small])
                .remove(1);
            let fresh = f
                .frames(technique, view, WireMode::Auto, &[small])
                .remove(0);
            assert_eq!((resized.width, resized.height), small);
            let n = differing(&resized, &fresh);
            assert!(
                n == 0,
                "{technique} {view}: {n} pixels differ between the resized and a fresh renderer; {}",
                write_failure_images(&format!("debug_resize_{technique}_{view}"), &resized, &fresh)
            );
            // And the view is shown, not the lit picture.
            assert!(
                differing(&resized, &lit) > 200 * 120 / 200,
                "{technique} {view}: the resized renderer shows the lit picture; {}",
                write_failure_images(
                    &format!("debug_resize_lit_{technique}_{view}"),
                    &resized,
                    &lit
                )
            );
        }
    }
}

#[test]
fn light_volume_heat_maps_count_the_same_lights_per_pixel() {
    // Deferred shading and deferred lighting draw the same volumes against the same depth
    // at the output's size: their counts agree exactly.
    let size = [(320, 180)];
    let shading = frames(
        Technique::DeferredShading,
        DebugView::LightHeatmap,
        WireMode::Auto,
        &size,
    )
    .remove(0);
    let lighting = frames(
        Technique::DeferredLighting,
        DebugView::LightHeatmap,
        WireMode::Auto,
        &size,
    )
    .remove(0);
    let n = differing(&shading, &lighting);
    assert!(
        n == 0,
        "{n} pixels differ; {}",
        write_failure_images("debug_heat_shading_lighting", &shading, &lighting)
    );
    // heat.inc.wgsl: n ≤ 10 lights at x = 3n/32 between blue and green. Every pixel has a
    // surface and at least the unbounded light, so every pixel is the colour of a whole count
    // from 1 to the scene's 4 lights, and more than one count appears.
    let heat = |n: u32| {
        let x = 3.0 * n as f32 / 32.0;
        [
            0,
            (x * 255.0).round() as u8,
            ((1.0 - x) * 255.0).round() as u8,
        ]
    };
    let all = (shading.width * shading.height) as usize;
    let per_count: Vec<usize> = (1..=4)
        .map(|n| count(&shading, |p| close(p, heat(n), 1)))
        .collect();
    assert!(
        per_count.iter().sum::<usize>() == all && per_count.iter().filter(|c| **c > 0).count() > 1,
        "pixels with 1, 2, 3, 4 lights: {per_count:?} of {all}; {}",
        write_failure_images("debug_heat_counts", &shading, &lighting)
    );
}

#[test]
fn the_vertex_views_name_the_attributes_a_mesh_lacks() {
    let dir = tempfile::tempdir().unwrap();
    let pack = floor_pack(dir.path());
    let ctx = GpuContext::headless().expect("a GPU adapter (lavapipe in CI)");
    let file = PackFile::open(&pack).unwrap();
    let scene = Scene::from_pack(file.pack());
    let gpu = GpuScene::from_file(&ctx, &file, &scene);
    let line = |view: DebugView| {
        let plain = Technique::Forward.build(&ctx, &gpu, 32, 18, &GBufferSettings::default());
        debug::wrap(&ctx, &gpu, plain, view, WireMode::Auto)
            .debug_line()
            .unwrap()
    };
    // The floor mesh (both instances) has normals and UVs, and no tangents (no normal map).
    let normals = line(DebugView::Normals);
    assert!(normals.contains("every mesh (1) has them"), "{normals}");
    let tangents = line(DebugView::Tangents);
    assert!(
        tangents.contains("no mesh of the 1 has them") && tangents.contains("striped magenta"),
        "{tangents}"
    );
    let wire = line(DebugView::Wireframe);
    assert!(wire.contains("triangle edges"), "{wire}");
    let forward_albedo = line(DebugView::Albedo);
    assert!(
        forward_albedo.contains("not available for forward")
            && forward_albedo.contains("lit picture"),
        "{forward_albedo}"
    );
}
