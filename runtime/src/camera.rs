//! Views and projections: the scene's cameras, the fly camera, reversed-Z projection.
//!
//! # Camera-relative rendering
//!
//! A [`View`] keeps the eye position in f64 and a rotation-only view matrix. Everything drawn is
//! expressed *relative to the eye* on the CPU, in f64, before it is rounded to f32 for the GPU
//! ([`View::relative`]); the GPU never sees a large coordinate, so a scene 100 km from the
//! origin renders with the same precision as one at it.
//!
//! # Depth
//!
//! Reversed Z: the near plane maps to depth 1 and the far plane (or infinity) to 0, the depth
//! buffer is `Depth32Float`, cleared to 0, compared with `GreaterEqual`. With a float depth
//! buffer this spreads precision evenly over distance.
//!
//! # Scene cameras (docs/SHADING.md)
//!
//! `yfov` is the full vertical angle; with only `xfov`, `yfov = 2·atan(tan(xfov/2) / aspect)`,
//! where aspect is the camera's `aspect_ratio` or else the viewport's. Orthographic `xmag`/`ymag`
//! are half-extents, and a missing `ymag` is `xmag / aspect`. The image always has the
//! viewport's aspect (nothing is stretched).

use glam::{DMat3, DMat4, DVec3, Mat4, Vec3};

/// Default vertical field of view for the fly camera and for framing a scene.
pub const DEFAULT_YFOV_DEG: f32 = 60.0;

/// How a view projects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lens {
    /// Full vertical angle in radians.
    Perspective { yfov: f32 },
    /// Half height of the view volume in metres.
    Orthographic { half_height: f32 },
}

/// An eye in the world: position (f64), orientation, lens and depth range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Eye position in world space, metres.
    pub eye: DVec3,
    /// World-to-view rotation (no translation): the view looks down −Z with +Y up.
    pub rotation: DMat3,
    pub lens: Lens,
    /// Near plane distance, metres (> 0).
    pub near: f32,
    /// Far plane distance; `None` is an infinite far plane (perspective only).
    pub far: Option<f32>,
}

/// The rotation that looks from the origin along `forward` with `up` as up (right-handed, the
/// view's −Z is `forward`). Degenerate input (zero forward, up parallel to forward) falls back
/// to a valid rotation.
pub fn look_rotation(forward: DVec3, up: DVec3) -> DMat3 {
    let f = forward.try_normalize().unwrap_or(DVec3::NEG_Z);
    let mut s = f.cross(up);
    if s.length_squared() < 1e-18 {
        // up parallel to forward: pick any perpendicular.
        let alt = if f.y.abs() < 0.9 { DVec3::Y } else { DVec3::X };
        s = f.cross(alt);
    }
    let s = s.normalize();
    let u = s.cross(f);
    // Rows of the world-to-view rotation are the view axes in world space.
    DMat3::from_cols(s, u, -f).transpose()
}

impl View {
    /// A perspective view of `yfov` degrees at `eye` looking along `forward`.
    pub fn looking(eye: DVec3, forward: DVec3, up: DVec3, yfov_deg: f32, near: f32) -> View {
        View {
            eye,
            rotation: look_rotation(forward, up),
            lens: Lens::Perspective {
                yfov: yfov_deg.to_radians(),
            },
            near,
            far: None,
        }
    }

    /// The view direction in world space.
    pub fn forward(&self) -> DVec3 {
        // Third row of the rotation is the view's +Z in world space.
        -self.rotation.transpose().z_axis
    }

    /// The view's up direction in world space.
    pub fn up(&self) -> DVec3 {
        self.rotation.transpose().y_axis
    }

    /// The view's right direction in world space.
    pub fn right(&self) -> DVec3 {
        self.rotation.transpose().x_axis
    }

    /// World-to-view of the eye-relative frame: rotation only (f32, for the GPU).
    pub fn view_matrix(&self) -> Mat4 {
        Mat4::from_mat3(self.rotation.as_mat3())
    }

    /// Reversed-Z projection for `aspect` = width / height.
    pub fn projection(&self, aspect: f32) -> Mat4 {
        let aspect = if aspect.is_finite() && aspect > 0.0 {
            aspect
        } else {
            1.0
        };
        let n = if self.near.is_finite() && self.near > 0.0 {
            self.near
        } else {
            0.01
        };
        match self.lens {
            Lens::Perspective { yfov } => {
                let yfov = if yfov.is_finite() && yfov > 1e-4 && yfov < 3.1 {
                    yfov
                } else {
                    DEFAULT_YFOV_DEG.to_radians()
                };
                match self.far.filter(|f| f.is_finite() && *f > n) {
                    // depth = n / −z
                    None => Mat4::perspective_infinite_reverse_rh(yfov, aspect, n),
                    // depth = (A·z + B) / −z with depth(−n) = 1, depth(−far) = 0: glam's
                    // right-handed projection with the planes swapped
                    Some(far) => Mat4::perspective_rh(yfov, aspect, far, n),
                }
            }
            Lens::Orthographic { half_height } => {
                let h = if half_height.is_finite() && half_height > 0.0 {
                    half_height
                } else {
                    1.0
                };
                let w = h * aspect;
                let far = self
                    .far
                    .filter(|f| f.is_finite() && *f > n)
                    .unwrap_or(n * 1e6);
                // depth = (z + far) / (far − n): 1 at −n, 0 at −far
                let k = 1.0 / (far - n);
                Mat4::from_cols_array(&[
                    1.0 / w,
                    0.0,
                    0.0,
                    0.0, //
                    0.0,
                    1.0 / h,
                    0.0,
                    0.0, //
                    0.0,
                    0.0,
                    k,
                    0.0, //
                    0.0,
                    0.0,
                    far * k,
                    1.0,
                ])
            }
        }
    }

    /// Projection × view of the eye-relative frame.
    pub fn view_projection(&self, aspect: f32) -> Mat4 {
        self.projection(aspect) * self.view_matrix()
    }

    /// A world point relative to the eye, rounded to f32 only after the subtraction.
    pub fn relative(&self, world: DVec3) -> Vec3 {
        (world - self.eye).as_vec3()
    }

    /// A world matrix made relative to the eye (translation minus eye, in f64), then f32.
    pub fn relative_matrix(&self, world: &DMat4) -> Mat4 {
        let mut m = *world;
        m.w_axis -= self.eye.extend(0.0);
        m.as_mat4()
    }

    /// The view that frames a bounding box: looking at its centre from above and in front
    /// (30° down, 35° round from +Z), far enough that its bounding sphere fits the narrower
    /// field of view of `aspect`. An empty box frames the unit sphere at the origin.
    pub fn framing(min: DVec3, max: DVec3, aspect: f32) -> View {
        let (centre, radius) = if min.cmple(max).all() && min.is_finite() && max.is_finite() {
            ((min + max) * 0.5, ((max - min).length() * 0.5).max(1e-3))
        } else {
            (DVec3::ZERO, 1.0)
        };
        let yfov = (DEFAULT_YFOV_DEG as f64).to_radians();
        let aspect = if aspect.is_finite() && aspect > 0.0 {
            aspect as f64
        } else {
            1.0
        };
        let xfov = 2.0 * ((yfov * 0.5).tan() * aspect).atan();
        let half = 0.5 * yfov.min(xfov);
        let distance = radius / half.sin();
        let (pitch, yaw) = (30f64.to_radians(), 35f64.to_radians());
        let back = DVec3::new(
            yaw.sin() * pitch.cos(),
            pitch.sin(),
            yaw.cos() * pitch.cos(),
        );
        let eye = centre + back * distance;
        View::looking(
            eye,
            -back,
            DVec3::Y,
            DEFAULT_YFOV_DEG,
            (distance - radius).max(distance * 1e-4) as f32 * 0.5,
        )
    }
}

/// The vertical field of view (radians) of a COLLADA perspective camera (docs/SHADING.md):
/// `yfov`, or from `xfov` and the camera's aspect ratio, else the viewport's.
pub fn collada_yfov(
    yfov_deg: Option<f32>,
    xfov_deg: Option<f32>,
    aspect: Option<f32>,
    viewport_aspect: f32,
) -> f32 {
    let valid = |v: f32| v.is_finite() && v > 0.0 && v < 180.0;
    if let Some(y) = yfov_deg.filter(|v| valid(*v)) {
        return y.to_radians();
    }
    if let Some(x) = xfov_deg.filter(|v| valid(*v)) {
        let a = aspect
            .filter(|a| a.is_finite() && *a > 0.0)
            .unwrap_or(viewport_aspect);
        let a = if a.is_finite() && a > 0.0 { a } else { 1.0 };
        return 2.0 * ((0.5 * x.to_radians()).tan() / a).atan();
    }
    DEFAULT_YFOV_DEG.to_radians()
}

/// The half height of a COLLADA orthographic camera: `ymag`, or `xmag / aspect`.
pub fn collada_half_height(
    xmag: Option<f32>,
    ymag: Option<f32>,
    aspect: Option<f32>,
    viewport_aspect: f32,
) -> f32 {
    let valid = |v: f32| v.is_finite() && v > 0.0;
    if let Some(y) = ymag.filter(|v| valid(*v)) {
        return y;
    }
    if let Some(x) = xmag.filter(|v| valid(*v)) {
        let a = aspect.filter(|a| valid(*a)).unwrap_or(viewport_aspect);
        return if valid(a) { x / a } else { x };
    }
    1.0
}

/// Keys and mouse state the fly camera reads, set by the window's event handler.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlyInput {
    pub forward: bool,
    pub back: bool,
    pub left: bool,
    pub right: bool,
    /// Shift held: mouse movement rotates the view (rotation is locked otherwise, so the view
    /// does not move while the pointer crosses the window on its way elsewhere).
    pub rotate: bool,
    /// Mouse movement since the last update, pixels.
    pub mouse_dx: f64,
    pub mouse_dy: f64,
    /// Wheel steps since the last update (positive: faster).
    pub wheel: f32,
}

/// The fly camera of the original engine: mouse look, W/A/S/D along the view direction, the
/// wheel changes speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlyCamera {
    pub position: DVec3,
    /// Radians about +Y; 0 looks down −Z.
    pub yaw: f64,
    /// Radians; positive looks up. Kept inside ±89°.
    pub pitch: f64,
    /// Metres per second.
    pub speed: f64,
    /// Radians per pixel of mouse movement.
    pub sensitivity: f64,
    pub yfov_deg: f32,
    pub near: f32,
    /// Orbit mode, as model viewers have it: the view turns about this point and always looks
    /// at it; W / S move towards and away from it, A / D circle it. `None`: free flight.
    pub orbit: Option<Orbit>,
}

/// The point an orbiting camera turns about, and its distance from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orbit {
    pub center: DVec3,
    /// Metres from the centre, at least [`Orbit::MIN_DISTANCE`].
    pub distance: f64,
}

impl Orbit {
    pub const MIN_DISTANCE: f64 = 1e-3;
}

const PITCH_LIMIT: f64 = 89.0 * std::f64::consts::PI / 180.0;

impl FlyCamera {
    /// Starts where `view` is, looking where it looks.
    pub fn from_view(view: &View, speed: f64) -> FlyCamera {
        let f = view.forward();
        let pitch = f.y.clamp(-1.0, 1.0).asin().clamp(-PITCH_LIMIT, PITCH_LIMIT);
        let yaw = (-f.x).atan2(-f.z);
        let yfov_deg = match view.lens {
            Lens::Perspective { yfov } => yfov.to_degrees(),
            Lens::Orthographic { .. } => DEFAULT_YFOV_DEG,
        };
        FlyCamera {
            position: view.eye,
            yaw,
            pitch,
            speed: if speed.is_finite() && speed > 0.0 {
                speed
            } else {
                1.0
            },
            sensitivity: 0.003,
            yfov_deg,
            near: view.near,
            orbit: None,
        }
    }

    /// Starts orbiting `center`: the camera stays where it is and turns to look at the centre
    /// (a camera on the centre backs off by `fallback_distance` first).
    pub fn start_orbit(&mut self, center: DVec3, fallback_distance: f64) {
        let mut to = center - self.position;
        let length = to.length();
        if length.is_nan() || length < Orbit::MIN_DISTANCE {
            let d = fallback_distance.max(Orbit::MIN_DISTANCE);
            self.position = center - self.forward() * d;
            to = center - self.position;
        }
        let distance = to.length();
        let f = to / distance;
        self.pitch = f.y.clamp(-1.0, 1.0).asin().clamp(-PITCH_LIMIT, PITCH_LIMIT);
        self.yaw = (-f.x).atan2(-f.z);
        self.orbit = Some(Orbit { center, distance });
        self.place_on_orbit();
    }

    /// Back to free flight, from where the orbit left the camera.
    pub fn stop_orbit(&mut self) {
        self.orbit = None;
    }

    fn place_on_orbit(&mut self) {
        if let Some(o) = self.orbit {
            self.position = o.center - self.forward() * o.distance;
        }
    }

    /// Unit view direction.
    pub fn forward(&self) -> DVec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        DVec3::new(-sy * cp, sp, -cy * cp)
    }

    /// Applies one frame of input over `dt` seconds.
    pub fn update(&mut self, input: &FlyInput, dt: f64) {
        if input.rotate {
            self.yaw -= input.mouse_dx * self.sensitivity;
            self.pitch =
                (self.pitch - input.mouse_dy * self.sensitivity).clamp(-PITCH_LIMIT, PITCH_LIMIT);
        }
        if input.wheel != 0.0 && input.wheel.is_finite() {
            self.speed = (self.speed * 1.25f64.powf(input.wheel as f64)).clamp(1e-3, 1e7);
        }
        if let Some(mut o) = self.orbit {
            let dt = if dt.is_finite() && dt > 0.0 {
                dt.min(0.25)
            } else {
                0.0
            };
            // A / D circle the centre at a quarter turn a second; W / S change the distance
            // at the flight speed, never through the centre.
            let turn = std::f64::consts::FRAC_PI_2 * dt;
            if input.left {
                self.yaw += turn;
            }
            if input.right {
                self.yaw -= turn;
            }
            let step = self.speed * dt;
            if input.forward {
                o.distance -= step;
            }
            if input.back {
                o.distance += step;
            }
            o.distance = o.distance.max(Orbit::MIN_DISTANCE);
            self.orbit = Some(o);
            self.place_on_orbit();
            return;
        }
        let f = self.forward();
        let right = f.cross(DVec3::Y).try_normalize().unwrap_or(DVec3::X);
        let mut dir = DVec3::ZERO;
        if input.forward {
            dir += f;
        }
        if input.back {
            dir -= f;
        }
        if input.right {
            dir += right;
        }
        if input.left {
            dir -= right;
        }
        if let Some(d) = dir.try_normalize() {
            if dt.is_finite() && dt > 0.0 {
                self.position += d * self.speed * dt.min(0.25);
            }
        }
    }

    pub fn view(&self) -> View {
        View::looking(
            self.position,
            self.forward(),
            DVec3::Y,
            self.yfov_deg,
            self.near,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec4;

    fn ndc(m: Mat4, p: Vec3) -> Vec3 {
        let c = m * p.extend(1.0);
        c.truncate() / c.w
    }

    #[test]
    fn orbit_looks_at_the_centre_keeps_the_distance_and_never_passes_it() {
        let view = View::looking(DVec3::new(0.0, 0.0, 10.0), DVec3::X, DVec3::Y, 60.0, 0.1);
        let mut cam = FlyCamera::from_view(&view, 4.0);
        cam.start_orbit(DVec3::new(0.0, 0.0, 0.0), 5.0);
        assert!((cam.position - DVec3::new(0.0, 0.0, 10.0)).length() < 1e-9);
        assert!(
            (cam.forward() - DVec3::NEG_Z).length() < 1e-9,
            "{:?}",
            cam.forward()
        );
        // Turning: the distance stays, the view still looks at the centre.
        let turn = FlyInput {
            rotate: true,
            mouse_dx: 300.0,
            mouse_dy: -100.0,
            ..FlyInput::default()
        };
        cam.update(&turn, 0.016);
        assert!((cam.position.length() - 10.0).abs() < 1e-9);
        assert!((cam.forward() + cam.position / 10.0).length() < 1e-9);
        let circle = FlyInput {
            left: true,
            ..FlyInput::default()
        };
        let before = cam.position;
        cam.update(&circle, 0.1);
        assert!((cam.position - before).length() > 0.1);
        assert!((cam.position.length() - 10.0).abs() < 1e-9);
        // W at 4 m/s for 10 s would pass the centre: it stops short of it.
        let closer = FlyInput {
            forward: true,
            ..FlyInput::default()
        };
        for _ in 0..40 {
            cam.update(&closer, 0.25);
        }
        assert!(cam.position.length() >= Orbit::MIN_DISTANCE * 0.999);
        assert!(cam.position.is_finite());
        // A camera on the centre backs off along its view first.
        let mut on = FlyCamera::from_view(&view, 1.0);
        on.start_orbit(view.eye, 2.0);
        assert!(((on.position - view.eye).length() - 2.0).abs() < 1e-9);
        on.stop_orbit();
        on.update(&closer, 0.1);
        assert!(on.orbit.is_none());
    }

    #[test]
    fn reversed_z_maps_near_to_one_and_far_to_zero() {
        let mut v = View::looking(DVec3::ZERO, DVec3::NEG_Z, DVec3::Y, 60.0, 0.5);
        let p = v.projection(16.0 / 9.0);
        assert!((ndc(p, Vec3::new(0.0, 0.0, -0.5)).z - 1.0).abs() < 1e-6);
        assert!(ndc(p, Vec3::new(0.0, 0.0, -1e9)).z.abs() < 1e-6);
        v.far = Some(100.0);
        let p = v.projection(16.0 / 9.0);
        assert!((ndc(p, Vec3::new(0.0, 0.0, -0.5)).z - 1.0).abs() < 1e-6);
        assert!(ndc(p, Vec3::new(0.0, 0.0, -100.0)).z.abs() < 1e-6);
        // Top edge of a 60° view at distance 1 is at y = tan 30°.
        let top = ndc(p, Vec3::new(0.0, (30f32).to_radians().tan(), -1.0));
        assert!((top.y - 1.0).abs() < 1e-5, "{top}");
    }

    #[test]
    fn orthographic_reversed_z() {
        let v = View {
            eye: DVec3::ZERO,
            rotation: DMat3::IDENTITY,
            lens: Lens::Orthographic { half_height: 2.0 },
            near: 1.0,
            far: Some(11.0),
        };
        let p = v.projection(2.0);
        let a = ndc(p, Vec3::new(4.0, 2.0, -1.0));
        assert!((a - Vec3::new(1.0, 1.0, 1.0)).length() < 1e-6, "{a}");
        assert!(ndc(p, Vec3::new(0.0, 0.0, -11.0)).z.abs() < 1e-6);
    }

    #[test]
    fn collada_fov_rules() {
        let r = |d: f32| d.to_radians();
        assert!((collada_yfov(Some(45.0), Some(90.0), None, 2.0) - r(45.0)).abs() < 1e-6);
        // xfov 90 with aspect 2: yfov = 2·atan(1/2)
        let y = collada_yfov(None, Some(90.0), Some(2.0), 1.0);
        assert!((y - 2.0 * 0.5f32.atan()).abs() < 1e-6);
        // without aspect_ratio the viewport's is used
        let y = collada_yfov(None, Some(90.0), None, 2.0);
        assert!((y - 2.0 * 0.5f32.atan()).abs() < 1e-6);
        assert!((collada_yfov(None, None, None, 1.0) - r(DEFAULT_YFOV_DEG)).abs() < 1e-6);
        assert_eq!(collada_half_height(Some(4.0), None, None, 2.0), 2.0);
        assert_eq!(collada_half_height(Some(4.0), Some(3.0), None, 2.0), 3.0);
    }

    #[test]
    fn look_rotation_looks_down_forward() {
        let f = DVec3::new(1.0, -1.0, 0.5).normalize();
        let v = View::looking(DVec3::new(1.0, 2.0, 3.0), f, DVec3::Y, 60.0, 0.1);
        assert!((v.forward() - f).length() < 1e-12);
        // The forward direction maps to the view's −Z.
        let vf = v.view_matrix() * f.as_vec3().extend(0.0);
        assert!(
            (vf - Vec4::new(0.0, 0.0, -1.0, 0.0)).length() < 1e-6,
            "{vf}"
        );
        // Degenerate up does not give NaN.
        let d = look_rotation(DVec3::Y, DVec3::Y);
        assert!(d.is_finite());
        let d = look_rotation(DVec3::ZERO, DVec3::Y);
        assert!(d.is_finite());
    }

    #[test]
    fn eye_relative_matrices_keep_precision_far_from_the_origin() {
        let eye = DVec3::new(100_000.0, 2.0, 100_000.0);
        let v = View::looking(eye, DVec3::NEG_Z, DVec3::Y, 60.0, 0.1);
        let world = DMat4::from_translation(DVec3::new(100_000.001, 0.0, 99_999.5));
        let rel = v.relative_matrix(&world);
        let t = rel.w_axis.truncate();
        assert!((t - Vec3::new(0.001, -2.0, -0.5)).length() < 1e-6, "{t}");
    }

    #[test]
    fn fly_camera_moves_along_the_view_and_rotates_only_when_unlocked() {
        let v = View::looking(DVec3::ZERO, DVec3::NEG_Z, DVec3::Y, 60.0, 0.1);
        let mut c = FlyCamera::from_view(&v, 2.0);
        assert!((c.forward() - DVec3::NEG_Z).length() < 1e-12);
        let locked = FlyInput {
            mouse_dx: 100.0,
            ..Default::default()
        };
        c.update(&locked, 0.1);
        assert!((c.forward() - DVec3::NEG_Z).length() < 1e-12);
        c.update(
            &FlyInput {
                forward: true,
                ..Default::default()
            },
            0.1,
        );
        assert!((c.position - DVec3::new(0.0, 0.0, -0.2)).length() < 1e-12);
        c.update(
            &FlyInput {
                right: true,
                ..Default::default()
            },
            0.1,
        );
        assert!((c.position - DVec3::new(0.2, 0.0, -0.2)).length() < 1e-12);
        c.update(
            &FlyInput {
                wheel: 1.0,
                ..Default::default()
            },
            0.0,
        );
        assert!((c.speed - 2.5).abs() < 1e-12);
        c.update(
            &FlyInput {
                rotate: true,
                mouse_dx: 100.0,
                ..Default::default()
            },
            0.0,
        );
        assert!((c.forward() - DVec3::NEG_Z).length() > 0.1);
        // The view it produces looks where the camera looks.
        assert!((c.view().forward() - c.forward()).length() < 1e-12);
    }

    #[test]
    fn framing_sees_the_whole_box() {
        let (min, max) = (DVec3::new(-10.0, 0.0, -5.0), DVec3::new(10.0, 4.0, 5.0));
        let v = View::framing(min, max, 16.0 / 9.0);
        let m = v.view_projection(16.0 / 9.0);
        for i in 0..8 {
            let c = DVec3::new(
                if i & 1 == 0 { min.x } else { max.x },
                if i & 2 == 0 { min.y } else { max.y },
                if i & 4 == 0 { min.z } else { max.z },
            );
            let p = ndc(m, v.relative(c));
            assert!(
                p.x.abs() <= 1.0 && p.y.abs() <= 1.0 && p.z > 0.0 && p.z <= 1.0,
                "{p}"
            );
        }
    }
}
