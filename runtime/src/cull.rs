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
    /// One line, `name=value` pairs, for logs.
    pub fn line(&self) -> String {
        format!(
            "instances {}/{} visible, {} draw calls, {} triangles, {} vertices, lights {}/{} in view",
            self.instances_visible,
            self.instances_total,
            self.draw_calls,
            self.triangles,
            self.vertices,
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
