//! The benchmark's lights: the original engine's automatic test (`../shared/SEED.md`), a grid of
//! point lights filling the scene's bounds.
//!
//! For N lights and bounds with extents (ex, ey, ez):
//!
//! - counts per axis in proportion to the extents, each at least 1, their product at least N
//!   (an axis with no extent, such as a floor's height, gets 1), found by starting from
//!   `floor(e · s)` with `s = (N / Π e)^(1/d)` over the d axes with extent and adding one to the
//!   axis with the largest spacing until the product reaches N;
//! - spacing = extent / count per axis; light (i, j, k) stands at the minimum plus
//!   (index + ½) spacings; the first N are taken in x, then z, then y order (so a partly
//!   filled grid fills the lowest layer first);
//! - radius half the largest spacing, or a radius given; kc = 1, kl = 0 and
//!   kq = (256·max(col) − 1)/r² (docs/SHADING.md, "Generated lights");
//! - colours varied around the hue circle at full value, brightest channel 1;
//! - `--jitter` moves each light within its cell (deterministic, seeded by its index);
//!   `--animate` moves each on a small closed path inside its cell, frame by frame.

use glam::{DVec3, Vec3};

use crate::cull::Bounds;
use crate::scene::{LightKind, SceneLight};

/// The grid of N lights for some bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct LightGrid {
    pub counts: [u32; 3],
    pub spacing: DVec3,
    pub min: DVec3,
    /// Radius every light gets, metres.
    pub radius: f64,
    pub lights: Vec<SceneLight>,
    /// Each light's cell centre, for [`LightGrid::animate`].
    centres: Vec<DVec3>,
}

/// How the lights are placed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridOptions {
    /// Radius instead of [`radius_per_spacing`](Self::radius_per_spacing) × the largest
    /// spacing.
    pub radius: Option<f64>,
    /// The radius without `radius`, in largest spacings: ½ (the original engine's rule).
    pub radius_per_spacing: f64,
    /// Move each light within its cell (up to ±¼ spacing per axis).
    pub jitter: bool,
}

impl Default for GridOptions {
    fn default() -> Self {
        GridOptions {
            radius: None,
            radius_per_spacing: 0.5,
            jitter: false,
        }
    }
}

/// Counts per axis in proportion to `extent`, each ≥ 1, product ≥ `n`.
pub fn counts_for(extent: DVec3, n: u32) -> [u32; 3] {
    let n = n.max(1) as f64;
    let e = extent
        .to_array()
        .map(|v| if v.is_finite() { v.max(0.0) } else { 0.0 });
    let largest = e.iter().copied().fold(0.0, f64::max);
    // Axes shorter than a thousandth of the largest count as flat.
    let has = e.map(|v| largest > 0.0 && v > largest * 1e-3);
    let d = has.iter().filter(|h| **h).count();
    let mut c = [1u32; 3];
    if d == 0 {
        // A point: every light on one axis.
        c[0] = n as u32;
        return c;
    }
    let volume: f64 = (0..3).filter(|a| has[*a]).map(|a| e[a]).product();
    let s = (n / volume).powf(1.0 / d as f64);
    for a in 0..3 {
        if has[a] {
            c[a] = ((e[a] * s).floor() as u32).max(1);
        }
    }
    let product = |c: &[u32; 3]| c.iter().map(|v| *v as u64).product::<u64>();
    while product(&c) < n as u64 {
        let a = (0..3)
            .filter(|a| has[*a])
            .max_by(|x, y| (e[*x] / c[*x] as f64).total_cmp(&(e[*y] / c[*y] as f64)))
            .unwrap_or(0);
        c[a] += 1;
    }
    c
}

/// A colour of full value at hue `i` · golden angle, brightest channel 1.
fn colour(i: u32) -> Vec3 {
    let h = (i as f32 * 0.618_034).fract() * 6.0;
    let x = 1.0 - ((h % 2.0) - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    // Never fully saturated: a white core keeps every surface lit by every light.
    Vec3::new(r, g, b) * 0.7 + Vec3::splat(0.3)
}

/// A hash of `i` and `axis` mapped to [−1, 1] (jitter and animation phases).
fn unit_noise(i: u32, axis: u32) -> f64 {
    let mut x = (i as u64) << 2 | axis as u64;
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^= x >> 31;
    (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

impl LightGrid {
    /// `n` point lights filling `bounds`, as the module doc says.
    pub fn new(bounds: &Bounds, n: u32, options: GridOptions) -> LightGrid {
        let (min, extent) =
            if bounds.is_empty() || !bounds.min.is_finite() || !bounds.max.is_finite() {
                (DVec3::splat(-1.0), DVec3::splat(2.0))
            } else {
                (bounds.min, bounds.max - bounds.min)
            };
        let counts = counts_for(extent, n);
        let spacing = extent / DVec3::new(counts[0] as f64, counts[1] as f64, counts[2] as f64);
        // A flat axis still gets a cell as deep as the largest spacing's tenth, so lights do not
        // sit exactly on a floor.
        let largest = spacing.max_element().max(1e-6);
        let radius = options
            .radius
            .filter(|r| r.is_finite() && *r > 0.0)
            .unwrap_or(options.radius_per_spacing.max(1e-3) * largest);
        let mut lights = Vec::with_capacity(n as usize);
        let mut centres = Vec::with_capacity(n as usize);
        for index in 0..n {
            let i = index % counts[0];
            let k = (index / counts[0]) % counts[2];
            let j = index / (counts[0] * counts[2]);
            let cell = DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5);
            let mut p = min + cell * spacing;
            if spacing.y <= largest * 1e-3 {
                // A flat scene: lift the layer a tenth of the radius above it.
                p.y = min.y + 0.1 * radius;
            }
            centres.push(p);
            if options.jitter {
                let d = DVec3::new(
                    unit_noise(index, 0),
                    unit_noise(index, 1),
                    unit_noise(index, 2),
                );
                p += 0.25 * d * spacing;
            }
            let color = colour(index);
            let kq = (256.0 * color.max_element() - 1.0) / (radius * radius) as f32;
            lights.push(SceneLight {
                name: format!("bench light {index}"),
                node: None,
                kind: LightKind::Point,
                color,
                kc: 1.0,
                kl: 0.0,
                kq,
                falloff_angle: 180.0,
                falloff_exponent: 0.0,
                radius: radius as f32,
                local_direction: Vec3::NEG_Z,
                position: p,
            });
        }
        LightGrid {
            counts,
            spacing,
            min,
            radius,
            lights,
            centres,
        }
    }

    /// Positions at `time` seconds for `--animate`: each light circles its cell centre in a
    /// tilted loop of a quarter spacing, period 4 s, phase from its index.
    pub fn animate(&self, lights: &mut [SceneLight], time: f64) {
        for (index, (l, c)) in lights.iter_mut().zip(&self.centres).enumerate() {
            let phase = std::f64::consts::PI * unit_noise(index as u32, 3);
            let a = time * std::f64::consts::TAU / 4.0 + phase;
            let offset = DVec3::new(a.cos(), 0.5 * (2.0 * a).sin(), a.sin()) * 0.25 * self.spacing;
            l.position = *c + offset;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn product(c: [u32; 3]) -> u64 {
        c.iter().map(|v| *v as u64).product()
    }

    #[test]
    fn counts_follow_the_extents_and_cover_n() {
        // A cube: equal counts.
        assert_eq!(counts_for(DVec3::splat(10.0), 64), [4, 4, 4]);
        assert_eq!(counts_for(DVec3::splat(10.0), 1), [1, 1, 1]);
        // A flat floor 20 × 10: y gets 1, x twice z.
        assert_eq!(counts_for(DVec3::new(20.0, 0.0, 10.0), 8), [4, 1, 2]);
        for n in [1, 2, 3, 5, 7, 16, 100, 1000, 1024] {
            for e in [
                DVec3::new(1.0, 2.0, 3.0),
                DVec3::new(100.0, 1.0, 0.5),
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(5.0, 0.0, 0.0),
            ] {
                let c = counts_for(e, n);
                assert!(product(c) >= n as u64, "{e} {n}: {c:?}");
                assert!(c.iter().all(|v| *v >= 1));
                // Not grossly more than needed: at most one extra slab per axis.
                let slack: u64 = (0..3).map(|a| product(c) / c[a] as u64).max().unwrap_or(1);
                assert!(product(c) < n as u64 + slack.max(1) * 3, "{e} {n}: {c:?}");
            }
        }
    }

    #[test]
    fn the_grid_fills_the_bounds_in_x_then_z_then_y_order() {
        let b = Bounds::new(DVec3::new(-4.0, 0.0, -4.0), DVec3::new(4.0, 8.0, 4.0));
        let g = LightGrid::new(&b, 8, GridOptions::default());
        assert_eq!(g.counts, [2, 2, 2]);
        assert_eq!(g.spacing, DVec3::splat(4.0));
        assert_eq!(g.radius, 2.0);
        let p: Vec<DVec3> = g.lights.iter().map(|l| l.position).collect();
        assert_eq!(p[0], DVec3::new(-2.0, 2.0, -2.0));
        assert_eq!(p[1], DVec3::new(2.0, 2.0, -2.0)); // x first
        assert_eq!(p[2], DVec3::new(-2.0, 2.0, 2.0)); // then z
        assert_eq!(p[4], DVec3::new(-2.0, 6.0, -2.0)); // then y
        for l in &g.lights {
            assert!(b.distance_squared(l.position) == 0.0);
            // The radius rule: unwindowed attenuation of the brightest channel is 1/256 at r.
            let r = l.radius;
            let att = 1.0 / (l.kc + l.kq * r * r);
            assert!((att * l.color.max_element() * 256.0 - 1.0).abs() < 1e-4);
            assert_eq!(l.kind, LightKind::Point);
            assert!(l.node.is_none());
        }
        // Colours vary.
        assert_ne!(g.lights[0].color, g.lights[1].color);
    }

    #[test]
    fn radius_jitter_and_animation() {
        let b = Bounds::new(DVec3::ZERO, DVec3::new(10.0, 10.0, 10.0));
        let plain = LightGrid::new(&b, 27, GridOptions::default());
        let fixed = LightGrid::new(
            &b,
            27,
            GridOptions {
                radius: Some(7.5),
                jitter: true,
                ..GridOptions::default()
            },
        );
        assert!(fixed.lights.iter().all(|l| l.radius == 7.5));
        let mut moved = 0;
        for (a, j) in plain.lights.iter().zip(&fixed.lights) {
            let d = (a.position - j.position).abs();
            assert!(d.max_element() <= 0.25 * plain.spacing.max_element() + 1e-9);
            moved += (d.length() > 1e-6) as u32;
        }
        assert!(moved > 20, "jitter moved {moved} of 27");
        let mut lights = plain.lights.clone();
        plain.animate(&mut lights, 0.0);
        let at0: Vec<DVec3> = lights.iter().map(|l| l.position).collect();
        plain.animate(&mut lights, 1.0);
        assert!(lights.iter().zip(&at0).all(|(l, p)| l.position != *p));
        plain.animate(&mut lights, 4.0);
        for (l, p) in lights.iter().zip(&at0) {
            assert!(
                (l.position - *p).length() < 1e-9,
                "the loop closes after 4 s"
            );
        }
    }

    #[test]
    fn flat_and_empty_bounds_still_give_n_lights() {
        let floor = Bounds::new(DVec3::new(0.0, 0.0, 0.0), DVec3::new(10.0, 0.0, 10.0));
        let g = LightGrid::new(&floor, 16, GridOptions::default());
        assert_eq!(g.lights.len(), 16);
        assert_eq!(g.counts, [4, 1, 4]);
        assert!(g.lights.iter().all(|l| l.position.y > 0.0));
        let empty = LightGrid::new(&Bounds::EMPTY, 5, GridOptions::default());
        assert_eq!(empty.lights.len(), 5);
        assert!(empty
            .lights
            .iter()
            .all(|l| l.position.is_finite() && l.radius > 0.0));
    }
}
