//! Issue 11: the light grid of tiled deferred and clustered forward shading.
//!
//! - A spot light whose cone misses a tile or cluster contributes nothing there: its pixels
//!   are exactly those of the scene without the spot, and cone culling leaves many more tiles
//!   empty than sphere culling of the same light would.
//! - An overflowing cluster budget is counted in the frame's counters and shown in magenta
//!   by the heat map; at the default budget the same scene has no overflow.
//! - Tiled deferred's tile budget overflows exactly where it falls below the fullest tile's
//!   lights: counted, shown in magenta, and the picture changes.
//! - The counters of a frame are consistent; a debug view a technique does not draw is
//!   refused with an error naming both.
//!
//! The image tests against the float64 reference and forward shading are in
//! `render_analytic.rs` and `render_techniques.rs` (every technique of `Technique::ALL`).
//! GPU tests: lavapipe, 320 × 180.

use std::path::{Path, PathBuf};

use glam::DVec3;
use shadelab_format::{self as format, LightKind};
use shadelab_runtime::headless::{Headless, HeadlessOptions, PlayerError, RenderReport};
use shadelab_runtime::image::Image;
use shadelab_runtime::renderer::settings::{DebugView, GridSettings};
use shadelab_runtime::renderer::{GBufferSettings, Technique};
use shadelab_testkit::{write_failure_images, FlatScene, RefLight};

const GRID_TECHNIQUES: [Technique; 2] = [Technique::ClusteredForward, Technique::TiledDeferred];

fn write(dir: &Path, name: &str, scene: &FlatScene) -> PathBuf {
    let path = dir.join(format!("{name}.pack"));
    std::fs::write(&path, format::to_bytes(&scene.to_pack()).unwrap()).unwrap();
    path
}

fn render(pack: &Path, technique: Technique, grid: GridSettings) -> RenderReport {
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    let options = HeadlessOptions {
        technique,
        camera: Some(0).into(),
        settings: GBufferSettings {
            grid,
            ..GBufferSettings::default()
        },
        ..HeadlessOptions::default()
    };
    session
        .render(pack, &options)
        .unwrap_or_else(|e| panic!("{technique}: {e}"))
}

fn heatmap() -> GridSettings {
    GridSettings {
        debug_view: DebugView::LightHeatmap,
        ..GridSettings::DEFAULT
    }
}

fn pixel(img: &Image, i: usize) -> [u8; 3] {
    [img.rgba[4 * i], img.rgba[4 * i + 1], img.rgba[4 * i + 2]]
}

fn black_pixels(img: &Image) -> Vec<usize> {
    (0..(img.width * img.height) as usize)
        .filter(|&i| pixel(img, i) == [0, 0, 0])
        .collect()
}

/// The analytic floor with a dim directional light (global: in every tile) and `light`.
fn floor_with(light: Option<RefLight>) -> FlatScene {
    let mut s = FlatScene::analytic();
    s.lights = vec![
        RefLight::ambient([0.01, 0.012, 0.015]),
        RefLight {
            kind: LightKind::Directional,
            direction: DVec3::new(0.5, -1.0, -0.25),
            ..RefLight::point(DVec3::ZERO, [0.05, 0.06, 0.08], 1.0, 0.0, 0.0)
        },
    ];
    s.lights.extend(light);
    s
}

/// A bright light 3 m above the floor with an 8 m radius (docs/SHADING.md's generated
/// lights), as a point light or as a 20° spot aimed straight down.
fn lamp(spot: bool) -> RefLight {
    let r: f64 = 8.0;
    let point = RefLight {
        radius: Some(r),
        ..RefLight::point(
            DVec3::new(0.0, 3.0, -8.0),
            [2.0, 1.8, 1.5],
            1.0,
            0.0,
            (256.0 * 2.0 - 1.0) / (r * r),
        )
    };
    if spot {
        RefLight {
            kind: LightKind::Spot,
            direction: DVec3::NEG_Y,
            falloff_angle: 20.0,
            ..point
        }
    } else {
        point
    }
}

#[test]
fn a_spot_whose_cone_misses_a_tile_or_cluster_contributes_nothing_there() {
    let dir = tempfile::tempdir().unwrap();
    let with_spot = write(dir.path(), "spot", &floor_with(Some(lamp(true))));
    let with_point = write(dir.path(), "point", &floor_with(Some(lamp(false))));
    let without = write(dir.path(), "none", &floor_with(None));
    for t in GRID_TECHNIQUES {
        let spot_heat = render(&with_spot, t, heatmap()).image;
        let point_heat = render(&with_point, t, heatmap()).image;
        let empty_spot = black_pixels(&spot_heat);
        let empty_point = black_pixels(&point_heat);
        let n = (spot_heat.width * spot_heat.height) as usize;
        println!(
            "{t}: pixels in empty cells: spot {}, point {} of {n}",
            empty_spot.len(),
            empty_point.len()
        );
        // Culled as a cone, not as its 8 m sphere.
        assert!(
            empty_spot.len() > empty_point.len() + n / 5,
            "{t}: the spot's cone leaves {} pixels in empty cells, its sphere {}",
            empty_spot.len(),
            empty_point.len()
        );
        let lit = render(&with_spot, t, GridSettings::DEFAULT);
        let unlit = render(&without, t, GridSettings::DEFAULT);
        assert_eq!(lit.grid.expect("grid counters").overflow, 0);
        let differs = empty_spot
            .iter()
            .filter(|&&i| pixel(&lit.image, i) != pixel(&unlit.image, i))
            .count();
        if differs > 0 {
            let where_ = write_failure_images(
                &format!("grid_spot_outside_cone_{t}"),
                &lit.image,
                &unlit.image,
            );
            panic!("{t}: {differs} pixels of cells the cone misses differ from the scene without the spot; {where_}");
        }
        // …and it does light the cells it reaches.
        let lit_somewhere = (0..n)
            .filter(|&i| pixel(&lit.image, i) != pixel(&unlit.image, i))
            .count();
        assert!(
            lit_somewhere > 50,
            "{t}: the spot lights {lit_somewhere} pixels"
        );
    }
}

#[test]
fn an_overflowing_cluster_budget_is_counted_and_shown() {
    let dir = tempfile::tempdir().unwrap();
    let pack = write(dir.path(), "many", &FlatScene::analytic_many_lights(32));
    let small = GridSettings {
        cluster_budget: 4,
        ..GridSettings::DEFAULT
    };
    let over = render(&pack, Technique::ClusteredForward, small);
    let g = over.grid.expect("grid counters");
    println!("budget 4: {}", g.line());
    assert!(g.overflow > 0 && g.max_assigned > 4, "{}", g.line());
    assert!(g.assigned <= g.cells * 4, "{}", g.line());
    let heat = render(
        &pack,
        Technique::ClusteredForward,
        GridSettings {
            debug_view: DebugView::LightHeatmap,
            ..small
        },
    )
    .image;
    let magenta = (0..(heat.width * heat.height) as usize)
        .filter(|&i| pixel(&heat, i) == [255, 0, 255])
        .count();
    assert!(magenta > 0, "the heat map shows no overflowing cluster");
    // At the default budget the same scene has none, and dropping lights changed the picture.
    let fine = render(&pack, Technique::ClusteredForward, GridSettings::DEFAULT);
    let f = fine.grid.expect("grid counters");
    println!("default budget: {}", f.line());
    assert_eq!(f.overflow, 0, "{}", f.line());
    assert!(f.max_assigned <= f.budget);
    assert_ne!(fine.image.rgba, over.image.rgba);
}

#[test]
fn the_tile_budget_overflows_below_the_fullest_tile() {
    let dir = tempfile::tempdir().unwrap();
    let pack = write(dir.path(), "many", &FlatScene::analytic_many_lights(32));
    let tiled = |tile_budget: u32, debug_view: DebugView| {
        render(
            &pack,
            Technique::TiledDeferred,
            GridSettings {
                tile_budget,
                debug_view,
                ..GridSettings::DEFAULT
            },
        )
    };
    let fine = tiled(GridSettings::DEFAULT.tile_budget, DebugView::None);
    let f = fine.grid.expect("grid counters");
    println!("default budget: {}", f.line());
    assert_eq!((f.overflow, f.budget), (0, 1024), "{}", f.line());
    let full = f.max_assigned;
    assert!(full > 2, "{}", f.line());
    // A budget of the fullest tile's lights holds every tile: no overflow, and the same
    // picture (tolerance: none, the lists are the same).
    let at = tiled(full, DebugView::None);
    let a = at.grid.expect("grid counters");
    println!("budget {full}: {}", a.line());
    assert_eq!((a.overflow, a.budget), (0, full), "{}", a.line());
    if at.image.rgba != fine.image.rgba {
        let written = write_failure_images("tile_budget_at_fullest", &at.image, &fine.image);
        panic!("a budget of {full} changed the picture: {written}");
    }
    // One light fewer overflows that tile: at least one light dropped and counted (the
    // dropped light may light none of the tile's pixels: the lists are conservative).
    let below = tiled(full - 1, DebugView::None);
    let b = below.grid.expect("grid counters");
    println!("budget {}: {}", full - 1, b.line());
    assert!(b.overflow >= 1 && b.max_assigned == full, "{}", b.line());
    assert!(b.assigned <= b.cells * (full - 1), "{}", b.line());
    // A budget of one light per tile drops lights that do light pixels.
    let one = tiled(1, DebugView::None);
    let o = one.grid.expect("grid counters");
    println!("budget 1: {}", o.line());
    assert!(o.overflow > b.overflow, "{}", o.line());
    assert!(
        one.image.rgba != fine.image.rgba,
        "a budget of 1 light per tile left the picture as it was"
    );
    let heat = tiled(full - 1, DebugView::LightHeatmap).image;
    let magenta = (0..(heat.width * heat.height) as usize)
        .filter(|&i| pixel(&heat, i) == [255, 0, 255])
        .count();
    assert!(magenta > 0, "the heat map shows no overflowing tile");
    let heat = tiled(full, DebugView::LightHeatmap).image;
    assert!(
        (0..(heat.width * heat.height) as usize).all(|i| pixel(&heat, i) != [255, 0, 255]),
        "the heat map shows an overflow at a budget of {full}"
    );
}

#[test]
fn the_counters_of_a_frame_are_consistent() {
    let dir = tempfile::tempdir().unwrap();
    let pack = write(dir.path(), "many", &FlatScene::analytic_many_lights(32));
    for t in GRID_TECHNIQUES {
        let r = render(&pack, t, GridSettings::DEFAULT);
        let g = r.grid.expect("grid counters");
        println!("{t}: {}", g.line());
        assert_eq!(g.overflow, 0, "{t}: {}", g.line());
        assert!(g.occupied > 0 && g.occupied <= g.cells, "{t}: {}", g.line());
        assert!(g.assigned >= g.occupied, "{t}: {}", g.line());
        assert!(g.max_assigned as f64 >= g.mean_assigned());
        assert!(g.fragments > 0 && g.evaluations > 0, "{t}: {}", g.line());
        // 1 024 lights of 1.5 m: a pixel evaluates a few of them, not all.
        assert!(g.evaluations_per_fragment() < 64.0, "{t}: {}", g.line());
        assert_eq!(g.global, 0, "{t}: no directional or unbounded light here");
        if t == Technique::TiledDeferred {
            // One per pixel with a surface.
            assert!(g.fragments <= 320 * 180, "{t}: {}", g.line());
        }
        if t == Technique::ClusteredForward {
            // With the depth pre-pass (the default) the light count pass counts one fragment
            // per pixel with a surface, from the depth buffer; without it the forward pass
            // counts every fragment it shades, the occluded ones included. Both count the lights
            // of the fragment's cluster, so the means agree (within a quarter: the occluded
            // fragments lie in other clusters).
            assert!(
                r.passes_recorded.contains(&"light count"),
                "{:?}",
                r.passes_recorded
            );
            assert!(g.fragments <= 320 * 180, "{t}: {}", g.line());
            let off = render(
                &pack,
                t,
                GridSettings {
                    depth_prepass: false,
                    ..GridSettings::DEFAULT
                },
            );
            let o = off.grid.expect("grid counters");
            println!("{t} without the pre-pass: {}", o.line());
            assert!(o.fragments >= g.fragments, "{}", o.line());
            let (a, b) = (g.evaluations_per_fragment(), o.evaluations_per_fragment());
            assert!((a - b).abs() <= 0.25 * b.max(a), "{a} against {b}");
            assert_eq!(o.assigned, g.assigned, "the same clusters either way");
        }
        assert!(r.text(false).contains("light grid:"), "{}", r.text(false));
    }
}

#[test]
fn a_debug_view_the_technique_does_not_draw_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let pack = write(dir.path(), "floor", &floor_with(None));
    let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
    let options = HeadlessOptions {
        technique: Technique::Forward,
        settings: GBufferSettings {
            grid: GridSettings {
                debug_view: DebugView::Albedo,
                ..GridSettings::DEFAULT
            },
            ..GBufferSettings::default()
        },
        ..HeadlessOptions::default()
    };
    let e = session.render(&pack, &options).unwrap_err();
    assert!(matches!(e, PlayerError::NoDebugView { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("albedo") && msg.contains("forward") && msg.contains("light-heatmap"),
        "{msg}"
    );
}
