//! Frustum culling with world-space boxes, and the frame's counters.
//!
//! The planes come from the view-projection matrix (Gribb & Hartmann), in f64 and in the
//! eye-relative frame of [`crate::camera::View`]. A box is culled only when it lies entirely on
//! the outside of one plane, found with its *p-vertex* (the corner furthest along the plane's
//! normal): that test never rejects a visible box, including one that spans the frustum with
//! none of its corners inside (the original engine's "one of the eight corners inside" test
//! did). It may keep a few boxes near the frustum's edges that are in fact outside, which costs
//! a draw, not a picture.

use glam::{DMat4, DVec3, DVec4};

use crate::camera::View;

/// An axis-aligned box in f64. Empty when `min > max` on an axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: DVec3,
    pub max: DVec3,
}

impl Bounds {
    pub const EMPTY: Bounds = Bounds {
        min: DVec3::splat(f64::INFINITY),
        max: DVec3::splat(f64::NEG_INFINITY),
    };

    pub fn new(min: DVec3, max: DVec3) -> Bounds {
        Bounds { min, max }
    }

    /// From a pack box (f32).
    pub fn from_f32(min: [f32; 3], max: [f32; 3]) -> Bounds {
        Bounds {
            min: glam::Vec3::from(min).as_dvec3(),
            max: glam::Vec3::from(max).as_dvec3(),
        }
    }

    /// Empty, or not finite (a box with NaN is treated as empty: never drawn).
    pub fn is_empty(&self) -> bool {
        !(self.min.cmple(self.max).all() && self.min.is_finite() && self.max.is_finite())
    }

    pub fn center(&self) -> DVec3 {
        (self.min + self.max) * 0.5
    }

    pub fn diagonal(&self) -> f64 {
        if self.is_empty() {
            0.0
        } else {
            (self.max - self.min).length()
        }
    }

    pub fn union(&self, o: &Bounds) -> Bounds {
        if o.is_empty() {
            return *self;
        }
        if self.is_empty() {
            return *o;
        }
        Bounds::new(self.min.min(o.min), self.max.max(o.max))
    }

    /// The box of this box transformed by `m` (Arvo: exact for the transformed box's extent).
    pub fn transformed(&self, m: &DMat4) -> Bounds {
        if self.is_empty() {
            return Bounds::EMPTY;
        }
        let t = m.w_axis.truncate();
        let (mut min, mut max) = (t, t);
        let cols = [
            m.x_axis.truncate(),
            m.y_axis.truncate(),
            m.z_axis.truncate(),
        ];
        for (j, col) in cols.iter().enumerate() {
            let a = *col * self.min[j];
            let b = *col * self.max[j];
            min += a.min(b);
            max += a.max(b);
        }
        Bounds::new(min, max)
    }

    /// Squared distance from `p` to the box (0 inside).
    pub fn distance_squared(&self, p: DVec3) -> f64 {
        let q = p.clamp(self.min, self.max);
        (p - q).length_squared()
    }

    /// True when a sphere touches the box. `radius` ≤ 0 is an unbounded sphere.
    pub fn touches_sphere(&self, centre: DVec3, radius: f64) -> bool {
        if self.is_empty() {
            return false;
        }
        radius <= 0.0 || !radius.is_finite() || self.distance_squared(centre) <= radius * radius
    }
}

/// The planes of a view's frustum, eye-relative, normals pointing inside.
#[derive(Debug, Clone)]
pub struct Frustum {
    /// (n, d): inside where n·p + d ≥ 0, p relative to `eye`. Degenerate planes (the far plane
    /// of an infinite projection) are left out.
    pub planes: Vec<DVec4>,
    pub eye: DVec3,
}

impl Frustum {
    /// From a view-projection matrix of the eye-relative frame, with reversed-Z depth in
    /// [0, 1] (near at 1).
    pub fn from_view_projection(m: &DMat4, eye: DVec3) -> Frustum {
        let r = m.transpose(); // rows of m as columns
        let (r0, r1, r2, r3) = (r.x_axis, r.y_axis, r.z_axis, r.w_axis);
        let candidates = [
            r3 + r0, // left:   x ≥ −w
            r3 - r0, // right:  x ≤ w
            r3 + r1, // bottom: y ≥ −w
            r3 - r1, // top:    y ≤ w
            r3 - r2, // near:   z ≤ w (depth ≤ 1)
            r2,      // far:    z ≥ 0 (depth ≥ 0)
        ];
        let planes = candidates
            .iter()
            .filter_map(|p| {
                let l = p.truncate().length();
                (l > 1e-12 && l.is_finite()).then(|| *p / l)
            })
            .collect();
        Frustum { planes, eye }
    }

    /// The frustum of `view` at `aspect`.
    pub fn of_view(view: &View, aspect: f32) -> Frustum {
        let m = view.projection(aspect).as_dmat4() * DMat4::from_mat3(view.rotation);
        Frustum::from_view_projection(&m, view.eye)
    }

    /// True unless the box lies entirely outside one plane (p-vertex test).
    pub fn intersects_box(&self, b: &Bounds) -> bool {
        if b.is_empty() {
            return false;
        }
        let (min, max) = (b.min - self.eye, b.max - self.eye);
        self.planes.iter().all(|p| {
            let n = p.truncate();
            let pv = DVec3::select(n.cmpge(DVec3::ZERO), max, min);
            n.dot(pv) + p.w >= 0.0
        })
    }

    /// True unless the sphere lies entirely outside one plane. `radius` ≤ 0 is unbounded.
    pub fn intersects_sphere(&self, centre: DVec3, radius: f64) -> bool {
        if radius <= 0.0 || !radius.is_finite() {
            return true;
        }
        let c = centre - self.eye;
        self.planes
            .iter()
            .all(|p| p.truncate().dot(c) + p.w >= -radius)
    }
}

/// A spot light's cone clipped to its radius: the points within `radius` of `apex` whose
/// direction from it lies within the half angle (cosine `cos_half`) of `axis` (unit). The
/// culling tests below are conservative: they never reject a volume the cone reaches. A cone
/// wider than a half-space (`cos_half` ≤ 0) or without a finite radius is tested as its sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cone {
    pub apex: DVec3,
    pub axis: DVec3,
    pub cos_half: f64,
    pub radius: f64,
}

impl Cone {
    /// True when the cone is tested as a cone (a finite radius, half angle below 90°).
    fn is_cone(&self) -> bool {
        self.cos_half > 0.0 && self.radius > 0.0 && self.radius.is_finite()
    }

    fn sin_half(&self) -> f64 {
        (1.0 - self.cos_half * self.cos_half).max(0.0).sqrt()
    }

    /// The smallest sphere holding the clipped cone: for a half angle above 45° the sphere
    /// through its rim centred on the axis, else the one through the apex and the rim.
    pub fn bounding_sphere(&self) -> (DVec3, f64) {
        if !self.is_cone() {
            return (self.apex, self.radius);
        }
        let (c, s) = (self.cos_half.min(1.0), self.sin_half());
        if c < std::f64::consts::FRAC_1_SQRT_2 {
            (self.apex + self.axis * (self.radius * c), self.radius * s)
        } else {
            let r = self.radius / (2.0 * c);
            (self.apex + self.axis * r, r)
        }
    }

    /// The highest value of `n·p + w` over the clipped cone (`n` unit): at `apex + radius·u`
    /// with u the cone direction closest to n (or at the apex when every direction points
    /// away from n).
    fn highest(&self, n: DVec3, w: f64) -> f64 {
        let cos_phi = self.axis.dot(n).clamp(-1.0, 1.0);
        let sin_phi = (1.0 - cos_phi * cos_phi).max(0.0).sqrt();
        let highest = if cos_phi >= self.cos_half {
            1.0
        } else {
            cos_phi * self.cos_half + sin_phi * self.sin_half()
        };
        n.dot(self.apex) + w + (self.radius * highest).max(0.0)
    }

    /// False when the clipped cone lies entirely outside the half-space `n·p + w ≥ 0`.
    pub fn reaches_half_space(&self, n: DVec3, w: f64) -> bool {
        !self.is_cone() || self.highest(n, w) >= -1e-9 * self.radius.max(1.0)
    }
}

impl Bounds {
    /// True when the spot light's clipped cone may touch the box: its sphere touches the box,
    /// it is not outside one of the box's six faces, and it reaches the box's bounding sphere
    /// (Wronski, "Cull that cone"). A cone without a finite radius touches every box.
    pub fn touches_cone(&self, cone: &Cone) -> bool {
        if !self.touches_sphere(cone.apex, cone.radius) {
            return false;
        }
        if !cone.is_cone() {
            return true;
        }
        let faces = [
            (DVec3::X, -self.min.x),
            (DVec3::NEG_X, self.max.x),
            (DVec3::Y, -self.min.y),
            (DVec3::NEG_Y, self.max.y),
            (DVec3::Z, -self.min.z),
            (DVec3::NEG_Z, self.max.z),
        ];
        if !faces.iter().all(|(n, w)| cone.reaches_half_space(*n, *w)) {
            return false;
        }
        let centre = self.center();
        let radius = (self.max - self.min).length() * 0.5;
        let v = centre - cone.apex;
        let along = v.dot(cone.axis);
        let across = (v.length_squared() - along * along).max(0.0).sqrt();
        let closest = cone.cos_half * across - along * cone.sin_half();
        let slack = 1e-9 * cone.radius.max(1.0);
        !(closest > radius + slack
            || along > radius + cone.radius + slack
            || along < -radius - slack)
    }
}

impl Frustum {
    /// True unless the spot light's clipped cone lies entirely outside one plane (exact per
    /// plane; see [`Cone`]).
    pub fn intersects_cone(&self, cone: &Cone) -> bool {
        if !cone.is_cone() {
            return self.intersects_sphere(cone.apex, cone.radius);
        }
        let apex = cone.apex - self.eye;
        let local = Cone { apex, ..*cone };
        self.planes
            .iter()
            .all(|p| local.reaches_half_space(p.truncate(), p.w))
    }
}

/// The frame's lights that reach the view, binned in a uniform world-space grid, so that each
/// object's light list tests only the lights near its box instead of every light
/// (`GpuScene::prepare`'s step 2). Lights are given as spheres (`radius` ≤ 0: everywhere);
/// [`candidates`](Self::candidates) returns, in ascending index order and without repeats, a
/// superset of the lights whose sphere touches a box.
#[derive(Debug, Clone, Default)]
pub struct LightBins {
    origin: DVec3,
    cell: f64,
    dims: [usize; 3],
    cells: Vec<Vec<u32>>,
    /// Lights without a finite radius, far larger than the median, or spanning too many cells.
    everywhere: Vec<u32>,
    count: u32,
}

impl LightBins {
    /// Most cells of the grid.
    pub const MAX_CELLS: usize = 32 * 32 * 32;
    /// A light spanning more cells than this goes in the list every query returns.
    pub const MAX_LIGHT_CELLS: usize = 64;

    /// Bins lights given as (centre, radius).
    pub fn new(spheres: &[(DVec3, f64)]) -> LightBins {
        let mut bins = LightBins {
            count: spheres.len() as u32,
            ..Default::default()
        };
        let mut diameters: Vec<f64> = spheres
            .iter()
            .filter(|(c, r)| *r > 0.0 && r.is_finite() && c.is_finite())
            .map(|(_, r)| 2.0 * r)
            .collect();
        if diameters.is_empty() {
            bins.everywhere = (0..bins.count).collect();
            return bins;
        }
        diameters.sort_by(f64::total_cmp);
        let median = diameters[diameters.len() / 2];
        // Lights much larger than the median go in `everywhere`, and do not stretch the grid.
        let binned = |c: &DVec3, r: f64| {
            r > 0.0 && r.is_finite() && c.is_finite() && 2.0 * r <= 8.0 * median
        };
        let mut extent = Bounds::EMPTY;
        for (c, r) in spheres {
            if binned(c, *r) {
                extent = extent.union(&Bounds::new(*c - *r, *c + *r));
            }
        }
        let size = extent.max - extent.min;
        // Cells about a median light across, no more than MAX_CELLS in all.
        let min_cell = (size.x * size.y * size.z / Self::MAX_CELLS as f64).cbrt();
        let cell = median
            .max(min_cell)
            .max(size.max_element() / 32.0)
            .max(1e-6);
        let dims = [size.x, size.y, size.z].map(|s| ((s / cell).ceil() as usize).clamp(1, 32));
        bins.origin = extent.min;
        bins.cell = cell;
        bins.dims = dims;
        bins.cells = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
        for (i, (c, r)) in spheres.iter().enumerate() {
            let i = i as u32;
            if !binned(c, *r) {
                bins.everywhere.push(i);
                continue;
            }
            let (lo, hi) = bins.range(&Bounds::new(*c - *r, *c + *r));
            let n = (0..3).map(|a| hi[a] - lo[a] + 1).product::<usize>();
            if n > Self::MAX_LIGHT_CELLS {
                bins.everywhere.push(i);
                continue;
            }
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        let k = bins.index(x, y, z);
                        bins.cells[k].push(i);
                    }
                }
            }
        }
        bins
    }

    fn index(&self, x: usize, y: usize, z: usize) -> usize {
        (z * self.dims[1] + y) * self.dims[0] + x
    }

    /// The cells a box overlaps (clamped to the grid).
    fn range(&self, b: &Bounds) -> ([usize; 3], [usize; 3]) {
        let cell = |v: f64, a: usize| -> usize {
            let t = ((v - self.origin[a]) / self.cell).floor();
            if t.is_nan() {
                0
            } else {
                (t.max(0.0) as usize).min(self.dims[a] - 1)
            }
        };
        let lo = [0, 1, 2].map(|a| cell(b.min[a], a));
        let hi = [0, 1, 2].map(|a| cell(b.max[a], a));
        (lo, hi)
    }

    /// Lights that may touch `b`, ascending, into `out` (cleared first).
    pub fn candidates(&self, b: &Bounds, out: &mut Vec<u32>) {
        out.clear();
        if self.cells.is_empty() {
            out.extend_from_slice(&self.everywhere);
            return;
        }
        let (lo, hi) = self.range(b);
        let n = (0..3).map(|a| hi[a] - lo[a] + 1).product::<usize>();
        if n > self.cells.len() / 2 {
            // A box over much of the grid: every light is a candidate.
            out.extend(0..self.count);
            return;
        }
        out.extend_from_slice(&self.everywhere);
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    out.extend_from_slice(&self.cells[self.index(x, y, z)]);
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

/// What one frame drew.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    pub instances_total: u32,
    pub instances_visible: u32,
    pub draw_calls: u32,
    pub triangles: u64,
    pub vertices: u64,
    pub lights_total: u32,
    /// Lights whose volume reaches the view (ambient and directional lights always do).
    pub lights_in_view: u32,
}

impl Counters {
    /// One line for logs and reports, with singular and plural nouns as the counts need them:
    /// `instances 1/1 visible, 1 draw call, 12 triangles, 24 vertices, lights 1/1 in view`.
    pub fn line(&self) -> String {
        use shadelab_format::count;
        format!(
            "instances {}/{} visible, {}, {}, {}, lights {}/{} in view",
            self.instances_visible,
            self.instances_total,
            count(self.draw_calls, "draw call", "draw calls"),
            count(self.triangles, "triangle", "triangles"),
            count(self.vertices, "vertex", "vertices"),
            self.lights_in_view,
            self.lights_total
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Looking down −Z from `eye`, 90° vertical field of view, square, near 1, infinite far.
    fn frustum(eye: DVec3) -> Frustum {
        let v = View::looking(eye, DVec3::NEG_Z, DVec3::Y, 90.0, 1.0);
        Frustum::of_view(&v, 1.0)
    }

    fn b(min: [f64; 3], max: [f64; 3]) -> Bounds {
        Bounds::new(DVec3::from(min), DVec3::from(max))
    }

    #[test]
    fn counters_line_uses_singular_and_plural_nouns() {
        let one = Counters {
            instances_total: 1,
            instances_visible: 1,
            draw_calls: 1,
            triangles: 1,
            vertices: 1,
            lights_total: 1,
            lights_in_view: 1,
        };
        assert_eq!(
            one.line(),
            "instances 1/1 visible, 1 draw call, 1 triangle, 1 vertex, lights 1/1 in view"
        );
        let many = Counters {
            instances_total: 3,
            instances_visible: 2,
            draw_calls: 2,
            triangles: 12,
            vertices: 0,
            lights_total: 5,
            lights_in_view: 4,
        };
        assert_eq!(
            many.line(),
            "instances 2/3 visible, 2 draw calls, 12 triangles, 0 vertices, lights 4/5 in view"
        );
    }

    #[test]
    fn infinite_far_plane_is_dropped() {
        assert_eq!(frustum(DVec3::ZERO).planes.len(), 5);
        let mut v = View::looking(DVec3::ZERO, DVec3::NEG_Z, DVec3::Y, 90.0, 1.0);
        v.far = Some(50.0);
        let f = Frustum::of_view(&v, 1.0);
        assert_eq!(f.planes.len(), 6);
        assert!(!f.intersects_box(&b([-1.0, -1.0, -60.0], [1.0, 1.0, -55.0])));
        assert!(f.intersects_box(&b([-1.0, -1.0, -60.0], [1.0, 1.0, -45.0])));
    }

    #[test]
    fn box_inside() {
        assert!(frustum(DVec3::ZERO).intersects_box(&b([-1.0, -1.0, -6.0], [1.0, 1.0, -4.0])));
    }

    #[test]
    fn box_outside() {
        let f = frustum(DVec3::ZERO);
        // Right of the right plane (x > −z at z = −5).
        assert!(!f.intersects_box(&b([7.0, -1.0, -6.0], [9.0, 1.0, -4.0])));
        // Above the top plane.
        assert!(!f.intersects_box(&b([-1.0, 20.0, -6.0], [1.0, 22.0, -4.0])));
    }

    #[test]
    fn box_straddling_a_plane() {
        let f = frustum(DVec3::ZERO);
        assert!(f.intersects_box(&b([4.0, -1.0, -6.0], [8.0, 1.0, -4.0])));
        // Straddling the near plane.
        assert!(f.intersects_box(&b([-0.1, -0.1, -1.5], [0.1, 0.1, -0.5])));
    }

    #[test]
    fn box_spanning_the_frustum_without_a_corner_inside() {
        let f = frustum(DVec3::ZERO);
        // A long thin bar across the view at z = −5: all eight corners are outside the left
        // or right plane, yet the bar is in plain view.
        let bar = b([-100.0, -0.1, -5.1], [100.0, 0.1, -4.9]);
        let corners_inside = (0..8).any(|i| {
            let c = DVec3::new(
                if i & 1 == 0 { bar.min.x } else { bar.max.x },
                if i & 2 == 0 { bar.min.y } else { bar.max.y },
                if i & 4 == 0 { bar.min.z } else { bar.max.z },
            );
            f.intersects_box(&Bounds::new(c, c))
        });
        assert!(!corners_inside);
        assert!(f.intersects_box(&bar));
    }

    #[test]
    fn huge_box_containing_the_frustum() {
        assert!(frustum(DVec3::ZERO).intersects_box(&b([-1e6; 3], [1e6; 3])));
    }

    #[test]
    fn box_behind_the_camera() {
        let f = frustum(DVec3::ZERO);
        assert!(!f.intersects_box(&b([-1.0, -1.0, 2.0], [1.0, 1.0, 4.0])));
        // Behind but wide: still outside the near plane.
        assert!(!f.intersects_box(&b([-50.0, -50.0, 0.5], [50.0, 50.0, 4.0])));
    }

    #[test]
    fn works_far_from_the_origin() {
        let eye = DVec3::new(1e5, 0.0, -1e5);
        let f = frustum(eye);
        let near = |x: f64, z: f64| {
            b(
                [eye.x + x - 1.0, -1.0, eye.z + z - 1.0],
                [eye.x + x + 1.0, 1.0, eye.z + z + 1.0],
            )
        };
        assert!(f.intersects_box(&near(0.0, -5.0)));
        assert!(!f.intersects_box(&near(0.0, 5.0)));
    }

    #[test]
    fn empty_and_nan_boxes_are_never_visible() {
        let f = frustum(DVec3::ZERO);
        assert!(!f.intersects_box(&Bounds::EMPTY));
        assert!(!f.intersects_box(&b([f64::NAN; 3], [1.0; 3])));
    }

    #[test]
    fn spheres() {
        let f = frustum(DVec3::ZERO);
        assert!(f.intersects_sphere(DVec3::new(0.0, 0.0, -5.0), 0.5));
        assert!(f.intersects_sphere(DVec3::new(0.0, 0.0, -0.5), 1.0));
        assert!(!f.intersects_sphere(DVec3::new(0.0, 0.0, 1.5), 1.0));
        assert!(!f.intersects_sphere(DVec3::new(0.0, 0.0, 5.0), 1.0));
        assert!(f.intersects_sphere(DVec3::new(0.0, 0.0, 5.0), 0.0)); // unbounded
        let box_ = b([0.0; 3], [1.0; 3]);
        assert!(box_.touches_sphere(DVec3::new(2.0, 0.5, 0.5), 1.0));
        assert!(!box_.touches_sphere(DVec3::new(2.0, 2.0, 0.5), 1.0));
    }

    #[test]
    fn spot_cones_are_culled_as_cones_not_spheres() {
        let f = frustum(DVec3::ZERO);
        // A narrow spot 5 m right of the view, pointing away from it: its sphere (radius 10)
        // reaches into the frustum, its cone does not.
        let away = Cone {
            apex: DVec3::new(12.0, 0.0, -5.0),
            axis: DVec3::X,
            cos_half: (10f64.to_radians()).cos(),
            radius: 10.0,
        };
        assert!(f.intersects_sphere(away.apex, away.radius));
        assert!(!f.intersects_cone(&away));
        // Pointing into the view, it is kept.
        assert!(f.intersects_cone(&Cone {
            axis: DVec3::NEG_X,
            ..away
        }));
        // A box behind the apex of a narrow cone: its sphere touches, the cone misses.
        let bx = b([-3.0, -1.0, -1.0], [-1.0, 1.0, 1.0]);
        let spot = Cone {
            apex: DVec3::ZERO,
            axis: DVec3::X,
            cos_half: (20f64.to_radians()).cos(),
            radius: 5.0,
        };
        assert!(bx.touches_sphere(spot.apex, spot.radius));
        assert!(!bx.touches_cone(&spot));
        assert!(bx.touches_cone(&Cone {
            axis: DVec3::NEG_X,
            ..spot
        }));
        // A 179° cone is nearly a half ball, wider than any bounding sphere of a narrow cone:
        // a box beside the apex is touched, one behind it is not.
        let wide = Cone {
            cos_half: (89.5f64.to_radians()).cos(),
            ..spot
        };
        assert!(b([-1.0, 3.0, -1.0], [1.0, 4.0, 1.0]).touches_cone(&wide));
        assert!(!b([-4.0, -1.0, -1.0], [-2.0, 1.0, 1.0]).touches_cone(&wide));
        let (c, r) = wide.bounding_sphere();
        assert!(r <= wide.radius + 1e-12 && c.distance(wide.apex) < 0.1);
    }

    #[test]
    fn cone_tests_never_reject_a_lit_point() {
        // Random cones and boxes around points inside the cone: always kept.
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            let axis = DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
            let half = rnd() * 89.9f64.to_radians();
            let cone = Cone {
                apex: DVec3::new(rnd(), rnd(), rnd()) * 4.0 - 2.0,
                axis,
                cos_half: half.cos(),
                radius: 0.5 + rnd() * 4.0,
            };
            // A point inside the clipped cone.
            let ortho = axis.any_orthonormal_vector();
            let a = half * rnd();
            let dir = axis * a.cos() + ortho * a.sin();
            let p = cone.apex + dir * (cone.radius * rnd() * 0.999);
            let h = rnd() * 0.5;
            let bx = Bounds::new(p - h, p + h);
            assert!(bx.touches_cone(&cone), "{cone:?} {bx:?}");
            let eye = p - DVec3::NEG_Z * 2.0;
            let f = frustum(eye);
            assert!(f.intersects_cone(&cone), "{cone:?} {p}");
        }
    }

    #[test]
    fn light_bins_return_every_light_touching_a_box_in_order() {
        let mut spheres = Vec::new();
        for i in 0..400 {
            let x = (i % 20) as f64 * 3.0;
            let z = (i / 20) as f64 * 3.0;
            spheres.push((DVec3::new(x, 0.5, z), 1.0 + (i % 3) as f64));
        }
        spheres.push((DVec3::new(1e4, 0.0, 0.0), 0.0)); // unbounded
        spheres.push((DVec3::new(30.0, 0.0, 30.0), 500.0)); // huge
        let bins = LightBins::new(&spheres);
        let mut out = Vec::new();
        for bx in [
            b([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
            b([20.0, -1.0, 20.0], [26.0, 1.0, 22.0]),
            b([-100.0, -100.0, -100.0], [100.0, 100.0, 100.0]),
            b([500.0, 0.0, 0.0], [501.0, 1.0, 1.0]),
        ] {
            bins.candidates(&bx, &mut out);
            assert!(out.windows(2).all(|w| w[0] < w[1]), "ascending, no repeats");
            let touching: Vec<u32> = (0..spheres.len() as u32)
                .filter(|&i| bx.touches_sphere(spheres[i as usize].0, spheres[i as usize].1))
                .collect();
            assert!(touching.iter().all(|i| out.contains(i)), "{bx:?}");
            if bx.max.x < 30.0 {
                assert!(
                    out.len() < spheres.len() / 4,
                    "{bx:?}: {} candidates",
                    out.len()
                );
            }
        }
    }

    #[test]
    fn transformed_box_contains_the_transformed_corners() {
        let m = DMat4::from_rotation_y(0.7) * DMat4::from_scale(DVec3::new(2.0, -1.0, 0.5));
        let m = DMat4::from_translation(DVec3::new(3.0, 4.0, 5.0)) * m;
        let bx = b([-1.0, 0.0, 2.0], [1.0, 3.0, 4.0]);
        let t = bx.transformed(&m);
        for i in 0..8 {
            let c = DVec3::new(
                if i & 1 == 0 { bx.min.x } else { bx.max.x },
                if i & 2 == 0 { bx.min.y } else { bx.max.y },
                if i & 4 == 0 { bx.min.z } else { bx.max.z },
            );
            let p = m.transform_point3(c);
            assert!(p.cmpge(t.min - 1e-9).all() && p.cmple(t.max + 1e-9).all());
        }
    }
}
