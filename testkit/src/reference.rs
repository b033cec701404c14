//! A float64 reference renderer for flat analytic scenes, the ground truth of the image tests.
//!
//! A [`FlatScene`] is a floor rectangle (plane y = const, normal +Y, one material, optionally
//! with a normal map, vertex colours ([`VertexColors`]) or an alpha-tested cutout texture), lights
//! (point, spot, directional, ambient) and one perspective camera. [`FlatScene::render`]
//! evaluates docs/SHADING.md at the centre of every pixel in f64: a ray from the eye through the
//! pixel centre (the same camera maths as [`shadelab_runtime::camera::View`]), its intersection with the
//! floor, then the equation with the same guards as `shaders/lighting.inc.wgsl`. Pixels whose
//! ray misses the floor are black (the renderers clear to black).
//!
//! The same scene is written as a pack ([`FlatScene::to_pack`], for runtime tests that must
//! not wait for the cooker) and as a COLLADA document ([`FlatScene::to_dae`], for end-to-end
//! tests through the cooker). Every technique's image test compares against
//! [`FlatScene::render`] with [`shadelab_runtime::image::compare`] (through
//! `shadelab_testkit::assert_close`).
//!
//! Coordinates that go into the pack or the document are rounded to f32 first
//! ([`FlatScene::rounded`]) so the reference shades exactly the scene the GPU receives.

use glam::DVec3;
use shadelab_format::{
    self as format, Aabb, Blob, IndexFormat, Light, LightKind, Material, Mesh, MeshInstance, Node,
    Pack, Projection, ShadingModel, Slot, Submesh, TransformOp, IDENTITY, NONE,
};

use shadelab_runtime::camera::look_rotation;
use shadelab_runtime::image::Image;

/// Metres per texture repeat of the floor's UVs.
pub const UV_METRES: f64 = 4.0;
/// File name [`FlatScene::to_dae`] refers to for the normal map ([`FlatScene::normal_map_image`]).
pub const NORMAL_MAP_FILE: &str = "flat_normal.png";
/// Side of the normal map image in texels.
const NORMAL_MAP_SIZE: u32 = 4;
/// File name [`FlatScene::to_dae`] refers to for the cutout diffuse texture
/// ([`FlatScene::cutout_image`]).
pub const CUTOUT_FILE: &str = "flat_cutout.png";
/// Side of the cutout texture in texels: columns 0–3 have alpha 0 (holes), 4–7 alpha 255.
const CUTOUT_SIZE: u32 = 8;

/// The floor's vertex colours: linear RGBA, affine in mesh-space x and z (the floor's centre
/// is the origin), so the GPU's interpolation between vertices gives the same function the
/// reference evaluates at every point. Values must stay in [0, 1] over the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VertexColors {
    pub base: [f64; 4],
    pub per_x: [f64; 4],
    pub per_z: [f64; 4],
}

impl VertexColors {
    /// The colour at mesh-space (x, z).
    pub fn at(&self, x: f64, z: f64) -> [f64; 4] {
        std::array::from_fn(|k| self.base[k] + self.per_x[k] * x + self.per_z[k] * z)
    }
}

/// 8-bit sRGB → linear (the exact formula the GPU's sRGB formats decode with).
pub fn srgb_to_linear8(v: u8) -> f64 {
    let c = v as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// A normal-map texel decoded as the shaders do: x, y from R, G; z reconstructed.
pub fn decode_normal_texel(rgb: [u8; 3]) -> DVec3 {
    let x = rgb[0] as f64 / 255.0 * 2.0 - 1.0;
    let y = rgb[1] as f64 / 255.0 * 2.0 - 1.0;
    DVec3::new(x, y, (1.0 - x * x - y * y).max(0.0).sqrt())
}

/// A light of a flat scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefLight {
    pub kind: LightKind,
    /// World position (point, spot).
    pub position: DVec3,
    /// Direction the light shines in (spot, directional).
    pub direction: DVec3,
    pub color: [f64; 3],
    pub kc: f64,
    pub kl: f64,
    pub kq: f64,
    /// Full cone angle, degrees (spot).
    pub falloff_angle: f64,
    pub falloff_exponent: f64,
    /// Radius of the light's volume; `None`: from docs/SHADING.md's rule ([`shading_radius`]).
    pub radius: Option<f64>,
}

impl RefLight {
    pub fn point(position: DVec3, color: [f64; 3], kc: f64, kl: f64, kq: f64) -> RefLight {
        RefLight {
            kind: LightKind::Point,
            position,
            direction: DVec3::NEG_Y,
            color,
            kc,
            kl,
            kq,
            falloff_angle: 180.0,
            falloff_exponent: 0.0,
            radius: None,
        }
    }

    pub fn ambient(color: [f64; 3]) -> RefLight {
        RefLight {
            kind: LightKind::Ambient,
            ..RefLight::point(DVec3::ZERO, color, 1.0, 0.0, 0.0)
        }
    }
}

/// The floor's material (phong terms; a lambert floor has zero specular).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefMaterial {
    pub diffuse: [f64; 3],
    pub specular: [f64; 3],
    pub shininess: f64,
    pub emission: [f64; 3],
}

/// A floor, its material, lights and a camera.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatScene {
    /// Height of the floor plane.
    pub floor_y: f64,
    /// x and z extent of the floor: (min x, min z), (max x, max z).
    pub floor_min: [f64; 2],
    pub floor_max: [f64; 2],
    /// Quads per side of the floor mesh (keeps triangles small for the rasteriser).
    pub floor_cells: u32,
    pub material: RefMaterial,
    /// A constant tangent-space normal map on the floor (its RGB texel), or none. The floor's
    /// UVs run u = x / [`UV_METRES`], v = −z / [`UV_METRES`], so +u is +x and +v (the image's
    /// up, green) is −z.
    pub normal_map: Option<[u8; 3]>,
    /// Vertex colours on the floor (a `COLOR` input), multiplying m_d; or none.
    pub vertex_colors: Option<VertexColors>,
    /// A cutout diffuse texture on the floor (its sRGB texel colour): an 8 × 8 image whose
    /// left half has alpha 0, so the floor is alpha-tested with holes where the fractional part
    /// of u (u = x / [`UV_METRES`], mesh space) is below 0.5. Bilinear filtering of the two
    /// alpha values, at every mip level but the last, crosses the 0.5 cutoff exactly at the
    /// texel boundaries u = k/2. The texture replaces the diffuse colour.
    pub cutout: Option<[u8; 3]>,
    pub lights: Vec<RefLight>,
    pub eye: DVec3,
    pub target: DVec3,
    pub yfov_deg: f64,
    pub znear: f64,
    /// The camera's far plane, in the pack only (the reference clips nothing: every scene lies
    /// well inside it).
    pub zfar: f64,
    /// docs/SHADING.md's headlight is allowed (the player's default; `--no-headlight` is
    /// `false`). It shines only when the scene has no point, spot or directional light.
    pub headlight: bool,
}

/// The specular gate of `shaders/lighting.inc.wgsl`: [N·L > 0] is evaluated as N·L > 10⁻⁴.
pub const SPECULAR_GATE: f64 = 1e-4;

/// The headlight's ambient when the scene's ambient is black (docs/SHADING.md).
pub const HEADLIGHT_AMBIENT: f64 = 0.1;

/// docs/SHADING.md's radius: the positive root of `kq·r² + kl·r + kc = 256·max(col)`; with
/// kl = kq = 0 the light has no falloff and no finite radius: +∞ (window 1 everywhere).
pub fn shading_radius(color: [f64; 3], kc: f64, kl: f64, kq: f64) -> f64 {
    let m = color.iter().cloned().fold(0.0, f64::max);
    let c = kc - 256.0 * m;
    if kq > 0.0 {
        (-kl + (kl * kl - 4.0 * kq * c).max(0.0).sqrt()) / (2.0 * kq)
    } else if kl > 0.0 {
        -c / kl
    } else {
        f64::INFINITY
    }
}

fn f32r(v: f64) -> f64 {
    v as f32 as f64
}

fn f32v(v: DVec3) -> DVec3 {
    v.as_vec3().as_dvec3()
}

fn safe_normalize(v: DVec3, fallback: DVec3) -> DVec3 {
    let l2 = v.length_squared();
    if l2 > 1e-20 {
        v / l2.sqrt()
    } else {
        fallback
    }
}

fn safe_pow(x: f64, e: f64) -> f64 {
    if e <= 0.0 {
        1.0
    } else if x <= 0.0 {
        0.0
    } else {
        x.powf(e)
    }
}

fn window(d: f64, r: f64) -> f64 {
    if r <= 0.0 {
        return 1.0;
    }
    let q = d / r;
    let w = (1.0 - q.powi(4)).clamp(0.0, 1.0);
    w * w
}

fn attenuation(d: f64, kc: f64, kl: f64, kq: f64, r: f64) -> f64 {
    let dp = d.max(0.01);
    window(d, r) / (kc + kl * dp + kq * dp * dp).max(1e-6)
}

/// 1 − dot(−L, D) as |−L − D|²/2, as the shaders compute it.
fn spot_versine(l: DVec3, d: DVec3) -> f64 {
    let w = -l - d;
    0.5 * w.dot(w)
}

/// 1 − cos(a) as 2·sin²(a/2).
fn versine(a: f64) -> f64 {
    2.0 * (0.5 * a).sin().powi(2)
}

/// The shaders' spot term on 1 − cos: u = 1 − dot(−L, D), a_o = 1 − cos_o, a_i = 1 − cos_i;
/// smoothstep on (a_o − u)/(a_o − a_i), a step for a zero-width cone, times (1 − u)^exponent.
fn spot_factor(u: f64, vers_outer: f64, vers_inner: f64, exponent: f64) -> f64 {
    let s = if vers_outer - vers_inner > 0.0 {
        let t = ((vers_outer - u) / (vers_outer - vers_inner)).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    } else if u <= vers_outer {
        1.0
    } else {
        0.0
    };
    s * safe_pow(1.0 - u, exponent)
}

/// Linear [0, 1] → 8-bit sRGB (exact formula, rounded to nearest).
pub fn srgb8(linear: f64) -> u8 {
    let c = if linear.is_finite() {
        linear.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = if c <= 0.0031308 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0).round().clamp(0.0, 255.0) as u8
}

impl FlatScene {
    /// The analytic scene of the image tests: a 60 × 60 m phong floor, a dim ambient light,
    /// four point lights with COLLADA attenuation (linear + quadratic, quadratic twice, and
    /// constant only, which has no finite radius), one camera looking down at the floor so that it
    /// fills the view. Every coordinate is exact in f32 even 100 km from the origin.
    pub fn analytic() -> FlatScene {
        FlatScene {
            floor_y: 0.0,
            floor_min: [-30.0, -36.0],
            floor_max: [30.0, 24.0],
            floor_cells: 12,
            normal_map: None,
            vertex_colors: None,
            cutout: None,
            material: RefMaterial {
                diffuse: [0.6, 0.55, 0.5],
                specular: [0.35, 0.35, 0.35],
                shininess: 24.0,
                emission: [0.0; 3],
            },
            lights: vec![
                RefLight::ambient([0.01, 0.012, 0.015]),
                RefLight::point(DVec3::new(-2.0, 1.5, -5.0), [2.5, 2.0, 1.5], 1.0, 0.25, 0.5),
                RefLight::point(DVec3::new(3.0, 0.75, -9.0), [0.8, 1.2, 2.0], 0.5, 0.0, 0.25),
                // Radius 16 m: its window shows in the dark far field.
                RefLight::point(
                    DVec3::new(-6.0, 0.5, -14.0),
                    [1.0, 0.9, 0.8],
                    0.25,
                    0.0,
                    1.0,
                ),
                // Constant attenuation only: no falloff, no finite radius (window 1).
                RefLight::point(
                    DVec3::new(0.0, 4.0, -20.0),
                    [0.012, 0.012, 0.01],
                    1.0,
                    0.0,
                    0.0,
                ),
            ],
            eye: DVec3::new(0.0, 3.0, 2.0),
            target: DVec3::new(0.0, 0.0, -4.0),
            yfov_deg: 40.0,
            znear: 0.05,
            zfar: 1000.0,
            headlight: true,
        }
    }

    /// The analytic scene with a constant normal map on the floor, tilting its normal towards
    /// +u (+x) and +v (−z): checks tangents, the +Y-green convention and BC5 reconstruction.
    pub fn analytic_normal_mapped() -> FlatScene {
        FlatScene {
            normal_map: Some([172, 153, 244]),
            ..FlatScene::analytic()
        }
    }

    /// The analytic floor lit by the other kinds: a spot light (35° cone, falloff exponent 2)
    /// aimed down and forward, a dim directional light, and the ambient light.
    pub fn analytic_spot_directional() -> FlatScene {
        let mut s = FlatScene::analytic();
        s.lights = vec![
            RefLight::ambient([0.01, 0.012, 0.015]),
            RefLight {
                kind: LightKind::Spot,
                position: DVec3::new(1.0, 3.0, -4.0),
                direction: DVec3::new(-0.25, -1.0, -0.5),
                falloff_angle: 35.0,
                falloff_exponent: 2.0,
                ..RefLight::point(DVec3::ZERO, [3.0, 2.6, 2.0], 1.0, 0.1, 0.05)
            },
            RefLight {
                kind: LightKind::Directional,
                direction: DVec3::new(0.5, -1.0, -0.25),
                ..RefLight::point(DVec3::ZERO, [0.05, 0.06, 0.08], 1.0, 0.0, 0.0)
            },
        ];
        s
    }

    /// The analytic floor lit only by lights far from it, by kind: a point and a spot light
    /// without falloff (no finite radius, so they light it fully 3–6 scene diagonals away), a
    /// directional light, and a light with falloff that far away (radius ≈ 32 m, 300 m off),
    /// which adds nothing.
    pub fn analytic_far_lights() -> FlatScene {
        let mut s = FlatScene::analytic();
        let far_point = DVec3::new(-60.0, 300.0, -6.0);
        let far_spot = DVec3::new(240.0, 360.0, -150.0);
        s.lights = vec![
            RefLight::ambient([0.01, 0.012, 0.015]),
            RefLight::point(far_point, [0.5, 0.45, 0.4], 1.0, 0.0, 0.0),
            RefLight {
                kind: LightKind::Spot,
                direction: DVec3::new(0.0, 0.0, -6.0) - far_spot,
                falloff_angle: 20.0,
                falloff_exponent: 1.0,
                ..RefLight::point(far_spot, [0.3, 0.35, 0.45], 2.0, 0.0, 0.0)
            },
            RefLight {
                kind: LightKind::Directional,
                direction: DVec3::new(0.3, -1.0, 0.2),
                ..RefLight::point(DVec3::ZERO, [0.1, 0.08, 0.06], 1.0, 0.0, 0.0)
            },
            RefLight::point(DVec3::new(60.0, 300.0, 0.0), [4.0, 4.0, 4.0], 1.0, 0.0, 1.0),
        ];
        s
    }

    /// A hard case (issue 10): one spot light of full cone angle `angle_deg` without falloff
    /// (radius ∞, so only the cone bounds it) over a floor at least 2 × 2 m, framed so that the cone's
    /// edge covers thousands of pixels at 320 × 180. A narrow cone (< 90°) hangs 10 m up and
    /// shines straight down, the camera as close above its footprint as it must be (0.5 mm
    /// for 0.001°, 1 cm for 0.02°); a wide one hangs 1 m up and shines along +x, so its edge
    /// crosses the floor near x = 0 under the camera.
    pub fn spot_cone(angle_deg: f64) -> FlatScene {
        let mut s = FlatScene::analytic();
        s.floor_min = [-1.0, -1.0];
        s.floor_max = [1.0, 1.0];
        s.lights = vec![RefLight::ambient([0.01, 0.012, 0.015])];
        let spot = |position: DVec3, direction: DVec3| RefLight {
            kind: LightKind::Spot,
            direction,
            falloff_angle: angle_deg,
            falloff_exponent: 1.0,
            ..RefLight::point(position, [0.9, 0.8, 0.7], 1.0, 0.0, 0.0)
        };
        if angle_deg < 90.0 {
            let h = 10.0;
            let footprint = h * (0.5 * angle_deg).to_radians().tan();
            // The footprint's radius is 45 % of the view's half-height (yfov 40°).
            let d = footprint / (0.45 * 20f64.to_radians().tan());
            s.lights.push(spot(DVec3::new(0.0, h, 0.0), DVec3::NEG_Y));
            let half = (4.0 * footprint).max(1.0);
            s.floor_min = [-half, -half];
            s.floor_max = [half, half];
            s.eye = DVec3::new(0.0, 0.95 * d, 0.3 * d);
            s.target = DVec3::ZERO;
            s.znear = 1e-3 * d;
        } else {
            s.lights.push(spot(DVec3::new(0.0, 1.0, 0.0), DVec3::X));
            s.eye = DVec3::new(0.1, 1.5, 0.4);
            s.target = DVec3::new(0.1, 0.0, 0.0);
            s.znear = 0.01;
        }
        s
    }

    /// A hard case (issue 10): a bright point light `height` metres above the analytic floor,
    /// in the middle of the view (kc = 0.05, kq = 1: attenuation up to 20 where it touches the
    /// floor, radius 16 m). At height 0 it lies on the floor and N·L = 0 there: the floor gets
    /// its ambient only.
    pub fn light_on_floor(height: f64) -> FlatScene {
        let mut s = FlatScene::analytic();
        s.lights = vec![
            RefLight::ambient([0.01, 0.012, 0.015]),
            RefLight::point(
                DVec3::new(0.3, height, -4.0),
                [1.0, 0.9, 0.8],
                0.05,
                0.0,
                1.0,
            ),
        ];
        s
    }

    /// The analytic floor with no light but a black ambient: lit by docs/SHADING.md's
    /// headlight (and its ambient of 0.1) unless [`headlight`](Self::headlight) is turned off.
    pub fn analytic_unlit() -> FlatScene {
        let mut s = FlatScene::analytic();
        s.lights = vec![RefLight::ambient([0.0; 3])];
        s
    }

    /// The analytic floor lit by `n × n` small point lights on a grid 0.3 m above it (radius
    /// 1.5 m each, kc = 1, kl = 0, kq from the radius as docs/SHADING.md gives for generated
    /// lights), more than any fixed-size light array would hold for n ≥ 32.
    pub fn analytic_many_lights(n: u32) -> FlatScene {
        let mut s = FlatScene::analytic();
        s.lights = vec![RefLight::ambient([0.01, 0.012, 0.015])];
        let r = 1.5;
        let n = n.max(1);
        for i in 0..n {
            for j in 0..n {
                // Over x ∈ [−12, 12], z ∈ [−24, 0] (what the camera sees), colours cycling.
                let x = -12.0 + 24.0 * (i as f64 + 0.5) / n as f64;
                let z = -24.0 * (j as f64 + 0.5) / n as f64;
                let k = (i * 7 + j * 3) % 3;
                let color = match k {
                    0 => [0.9, 0.5, 0.3],
                    1 => [0.3, 0.8, 0.5],
                    _ => [0.4, 0.5, 1.0],
                };
                let m: f64 = color.iter().cloned().fold(0.0, f64::max);
                let kq = (256.0 * m - 1.0) / (r * r);
                s.lights.push(RefLight {
                    radius: Some(r),
                    ..RefLight::point(DVec3::new(x, 0.3, z), color, 1.0, 0.0, kq)
                });
            }
        }
        s
    }

    /// The analytic scene with vertex colours: red to green across x, blue growing towards −z,
    /// alpha 1 (linear values in [0.2, 1] over the floor).
    pub fn analytic_vertex_colored() -> FlatScene {
        FlatScene {
            vertex_colors: Some(VertexColors {
                base: [0.6, 0.6, 0.6, 1.0],
                per_x: [0.013, -0.013, 0.0, 0.0],
                per_z: [0.0, 0.0, -0.013, 0.0],
            }),
            ..FlatScene::analytic()
        }
    }

    /// The analytic scene with a cutout diffuse texture (warm grey where it is solid).
    pub fn analytic_cutout() -> FlatScene {
        FlatScene {
            cutout: Some([200, 170, 140]),
            ..FlatScene::analytic()
        }
    }

    /// The cutout texture as an RGBA image (what the document's image file holds).
    pub fn cutout_image(&self) -> Option<Image> {
        let c = self.cutout?;
        let mut rgba = Vec::new();
        for _ in 0..CUTOUT_SIZE {
            for x in 0..CUTOUT_SIZE {
                let a = if x < CUTOUT_SIZE / 2 { 0 } else { 255 };
                rgba.extend_from_slice(&[c[0], c[1], c[2], a]);
            }
        }
        Some(Image {
            width: CUTOUT_SIZE,
            height: CUTOUT_SIZE,
            rgba,
        })
    }

    /// The constant normal map as an RGBA image (what the document's image file holds).
    pub fn normal_map_image(&self) -> Option<Image> {
        let t = self.normal_map?;
        let n = (NORMAL_MAP_SIZE * NORMAL_MAP_SIZE) as usize;
        Some(Image {
            width: NORMAL_MAP_SIZE,
            height: NORMAL_MAP_SIZE,
            rgba: [t[0], t[1], t[2], 255].repeat(n),
        })
    }

    /// The same scene with everything moved by `offset`.
    pub fn moved(&self, offset: DVec3) -> FlatScene {
        let mut s = self.clone();
        s.floor_y += offset.y;
        s.floor_min = [s.floor_min[0] + offset.x, s.floor_min[1] + offset.z];
        s.floor_max = [s.floor_max[0] + offset.x, s.floor_max[1] + offset.z];
        for l in &mut s.lights {
            l.position += offset;
        }
        s.eye += offset;
        s.target += offset;
        s
    }

    /// The scene with every coordinate and parameter rounded to f32 (what a pack holds).
    pub fn rounded(&self) -> FlatScene {
        let mut s = self.clone();
        s.floor_y = f32r(s.floor_y);
        s.floor_min = s.floor_min.map(f32r);
        s.floor_max = s.floor_max.map(f32r);
        for l in &mut s.lights {
            l.position = f32v(l.position);
            l.direction = f32v(l.direction);
            l.color = l.color.map(f32r);
            l.kc = f32r(l.kc);
            l.kl = f32r(l.kl);
            l.kq = f32r(l.kq);
            l.radius = l.radius.map(f32r);
        }
        s.eye = f32v(s.eye);
        s.target = f32v(s.target);
        s.material.diffuse = s.material.diffuse.map(f32r);
        s.material.specular = s.material.specular.map(f32r);
        s.material.emission = s.material.emission.map(f32r);
        s.material.shininess = f32r(s.material.shininess);
        s
    }

    /// Diagonal of the floor's box (the scene's bounds).
    pub fn diagonal(&self) -> f64 {
        let dx = self.floor_max[0] - self.floor_min[0];
        let dz = self.floor_max[1] - self.floor_min[1];
        (dx * dx + dz * dz).sqrt()
    }

    /// A light's radius: its own, else docs/SHADING.md's rule (+∞ without falloff).
    pub fn radius(&self, l: &RefLight) -> f64 {
        l.radius
            .unwrap_or_else(|| shading_radius(l.color, l.kc, l.kl, l.kq))
    }

    /// True when docs/SHADING.md's headlight shines: it is allowed and the scene has no point,
    /// spot or directional light.
    pub fn has_headlight(&self) -> bool {
        self.headlight && self.lights.iter().all(|l| l.kind == LightKind::Ambient)
    }

    /// The lights the picture is made of: the scene's, plus the headlight when it shines (a
    /// white directional light along the view direction), and the ambient sum (0.1 in every
    /// channel when the headlight shines and the scene's ambient is black).
    pub fn shading_lights(&self) -> (Vec<RefLight>, [f64; 3]) {
        let mut lights = self.lights.clone();
        let mut ambient = lights
            .iter()
            .filter(|l| l.kind == LightKind::Ambient)
            .fold([0.0; 3], |a, l| {
                [a[0] + l.color[0], a[1] + l.color[1], a[2] + l.color[2]]
            });
        if self.has_headlight() {
            lights.push(RefLight {
                kind: LightKind::Directional,
                direction: safe_normalize(self.target - self.eye, DVec3::NEG_Z),
                ..RefLight::point(DVec3::ZERO, [1.0; 3], 1.0, 0.0, 0.0)
            });
            if ambient.iter().all(|&a| a <= 0.0) {
                ambient = [HEADLIGHT_AMBIENT; 3];
            }
        }
        (lights, ambient)
    }

    /// Linear colour at every pixel centre, row-major, top row first.
    pub fn render_linear(&self, width: u32, height: u32) -> Vec<[f64; 3]> {
        let s = self.rounded();
        let aspect = width as f64 / height as f64;
        let to_view = look_rotation(s.target - s.eye, DVec3::Y);
        let to_world = to_view.transpose();
        let t = (0.5 * s.yfov_deg.to_radians()).tan();
        let (lights, ambient) = s.shading_lights();
        let mut out = Vec::with_capacity(width as usize * height as usize);
        for j in 0..height {
            for i in 0..width {
                let x = (2.0 * (i as f64 + 0.5) / width as f64 - 1.0) * t * aspect;
                let y = (1.0 - 2.0 * (j as f64 + 0.5) / height as f64) * t;
                let dir = to_world * DVec3::new(x, y, -1.0);
                out.push(s.shade_ray(s.eye, dir, &lights, ambient));
            }
        }
        out
    }

    fn shade_ray(
        &self,
        eye: DVec3,
        dir: DVec3,
        lights: &[RefLight],
        ambient: [f64; 3],
    ) -> [f64; 3] {
        if dir.y.abs() < 1e-300 {
            return [0.0; 3];
        }
        let t = (self.floor_y - eye.y) / dir.y;
        if t <= 0.0 || !t.is_finite() {
            return [0.0; 3];
        }
        let p = eye + dir * t;
        if p.x < self.floor_min[0]
            || p.x > self.floor_max[0]
            || p.z < self.floor_min[1]
            || p.z > self.floor_max[1]
        {
            return [0.0; 3];
        }
        // Eye-relative, as on the GPU (it changes nothing in f64).
        let prel = p - eye;
        let v = safe_normalize(-prel, DVec3::Z);
        let mut n = safe_normalize(DVec3::Y, v);
        if let Some(texel) = self.normal_map {
            // Tangent frame of the floor: T = +x (+u), B = −z (+v, green), N = +y.
            let t = decode_normal_texel(texel);
            n = safe_normalize(t.x * DVec3::X + t.y * DVec3::NEG_Z + t.z * n, n);
        }
        // Mesh space: the floor's centre is the origin.
        let (xm, zm) = (
            p.x - 0.5 * (self.floor_min[0] + self.floor_max[0]),
            p.z - 0.5 * (self.floor_min[1] + self.floor_max[1]),
        );
        let mut m = self.material;
        if let Some(texel) = self.cutout {
            // The alpha test: a hole where the sampled alpha is below 0.5 (the renderers
            // clear to black).
            if (xm / UV_METRES).rem_euclid(1.0) < 0.5 {
                return [0.0; 3];
            }
            m.diffuse = texel.map(srgb_to_linear8);
        }
        if let Some(vc) = &self.vertex_colors {
            let c = vc.at(xm, zm);
            for (d, c) in m.diffuse.iter_mut().zip(c) {
                *d *= c;
            }
        }
        let m = &m;
        let mut diffuse = [0.0; 3];
        let mut specular = [0.0; 3];
        for l in lights {
            let (ldir, scale) = match l.kind {
                LightKind::Ambient => continue,
                LightKind::Directional => (safe_normalize(-l.direction, n), 1.0),
                LightKind::Point | LightKind::Spot => {
                    let to_light = (l.position - eye) - prel;
                    let d = to_light.length();
                    let ld = safe_normalize(to_light, n);
                    let mut s = attenuation(d, l.kc, l.kl, l.kq, self.radius(l));
                    if l.kind == LightKind::Spot {
                        let half = (0.5 * l.falloff_angle.clamp(0.0, 360.0)).to_radians();
                        let dir = safe_normalize(l.direction, DVec3::NEG_Z);
                        s *= spot_factor(
                            spot_versine(ld, dir),
                            versine(half),
                            versine(0.9 * half),
                            l.falloff_exponent,
                        );
                    }
                    (ld, s)
                }
            };
            let ndl = n.dot(ldir);
            // The shaders' SPECULAR_GATE (docs/SHADING.md, "Finite results").
            let spec = if ndl > SPECULAR_GATE {
                let h = safe_normalize(ldir + v, n);
                safe_pow(n.dot(h).max(0.0), m.shininess)
            } else {
                0.0
            };
            for k in 0..3 {
                let c = l.color[k] * scale;
                diffuse[k] += c * ndl.max(0.0);
                specular[k] += c * spec;
            }
        }
        let mut c = [0.0; 3];
        for k in 0..3 {
            c[k] = m.emission[k]
                + ambient[k] * m.diffuse[k]
                + m.diffuse[k] * diffuse[k]
                + m.specular[k] * specular[k];
        }
        c
    }

    /// The expected 8-bit sRGB image (alpha 255).
    pub fn render(&self, width: u32, height: u32) -> Image {
        let mut rgba = Vec::with_capacity(width as usize * height as usize * 4);
        for c in self.render_linear(width, height) {
            rgba.extend_from_slice(&[srgb8(c[0]), srgb8(c[1]), srgb8(c[2]), 255]);
        }
        Image {
            width,
            height,
            rgba,
        }
    }

    /// Floor grid: positions (mesh space, centred), normals, UVs as in the document (v up),
    /// indices, mesh bounds.
    #[allow(
        clippy::type_complexity,
        reason = "five parallel arrays of one mesh, used in two places"
    )]
    pub(crate) fn floor_mesh(&self) -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<u32>, Aabb) {
        let s = self.rounded();
        let n = self.floor_cells.max(1);
        let (x0, z0) = (s.floor_min[0], s.floor_min[1]);
        let (x1, z1) = (s.floor_max[0], s.floor_max[1]);
        // Mesh space is centred on the floor's middle; the node translates it.
        let (cx, cz) = (0.5 * (x0 + x1), 0.5 * (z0 + z1));
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        let mut uvs = Vec::new();
        for r in 0..=n {
            for c in 0..=n {
                let x = x0 + (x1 - x0) * c as f64 / n as f64 - cx;
                let z = z0 + (z1 - z0) * r as f64 / n as f64 - cz;
                positions.extend_from_slice(&[x as f32, 0.0, z as f32]);
                normals.extend_from_slice(&[0.0, 1.0, 0.0]);
                uvs.extend_from_slice(&[(x / UV_METRES) as f32, (-z / UV_METRES) as f32]);
            }
        }
        let mut indices = Vec::new();
        let at = |r: u32, c: u32| r * (n + 1) + c;
        for r in 0..n {
            for c in 0..n {
                // (x0,z0) (x0,z1) (x1,z1) and (x0,z0) (x1,z1) (x1,z0): counter-clockwise
                // seen from +Y.
                let (a, b, cc, d) = (at(r, c), at(r + 1, c), at(r + 1, c + 1), at(r, c + 1));
                indices.extend_from_slice(&[a, b, cc, a, cc, d]);
            }
        }
        let hx = (0.5 * (x1 - x0)) as f32;
        let hz = (0.5 * (z1 - z0)) as f32;
        (
            positions,
            normals,
            uvs,
            indices,
            Aabb {
                min: [-hx, 0.0, -hz],
                max: [hx, 0.0, hz],
            },
        )
    }

    /// The floor grid's vertex colours (RGBA per vertex of [`floor_mesh`](Self::floor_mesh)),
    /// when the scene has them.
    pub(crate) fn floor_colors(&self) -> Option<Vec<f32>> {
        let vc = self.vertex_colors?;
        let (positions, ..) = self.floor_mesh();
        Some(
            positions
                .chunks_exact(3)
                .flat_map(|p| vc.at(p[0] as f64, p[2] as f64).map(|c| c as f32))
                .collect(),
        )
    }

    pub(crate) fn floor_translation(&self) -> [f64; 3] {
        let s = self.rounded();
        [
            0.5 * (s.floor_min[0] + s.floor_max[0]),
            s.floor_y,
            0.5 * (s.floor_min[1] + s.floor_max[1]),
        ]
    }

    /// The scene as a pack, built by hand (what the cooker makes of [`to_dae`](Self::to_dae)).
    ///
    /// # Panics
    /// For a scene with a [`cutout`](Self::cutout) texture (only [`to_dae`](Self::to_dae)
    /// writes one; the tests cook it).
    pub fn to_pack(&self) -> Pack {
        assert!(
            self.cutout.is_none(),
            "FlatScene::to_pack: cutout textures are cooked from to_dae"
        );
        let s = self.rounded();
        let (positions, normals, uvs, indices, aabb) = self.floor_mesh();
        let t = self.floor_translation();
        let vertex_count = positions.len() / 3;
        // The pack's UVs have v flipped (v' = 1 − v, the cooker's convention), and MikkTSpace
        // tangents of this grid are +u = +x with bitangent +v' = +z = −(N × T): sign −1.
        let (pack_uvs, tangents, textures) = match self.normal_map_image() {
            Some(img) => {
                let flipped: Vec<f32> = uvs
                    .chunks_exact(2)
                    .flat_map(|uv| [uv[0], 1.0 - uv[1]])
                    .collect();
                let tangents: Vec<f32> = [1.0, 0.0, 0.0, -1.0].repeat(vertex_count);
                let mut mips = Vec::new();
                let mut size = img.width;
                loop {
                    let texel = [img.rgba[0], img.rgba[1], img.rgba[2], 255];
                    mips.push(format::Mip {
                        width: size,
                        height: size,
                        data: Blob::from_bytes(&texel.repeat((size * size) as usize)),
                    });
                    if size == 1 {
                        break;
                    }
                    size /= 2;
                }
                let texture = format::Texture {
                    name: "flat_normal".into(),
                    uri: NORMAL_MAP_FILE.into(),
                    width: img.width,
                    height: img.height,
                    format: format::TextureFormat::Rgba8Unorm,
                    mips,
                    placeholder: false,
                };
                (
                    Some(Blob::from_f32s(&flipped)),
                    Some(Blob::from_f32s(&tangents)),
                    vec![texture],
                )
            }
            None => (None, None, vec![]),
        };
        let world = Aabb {
            min: [
                s.floor_min[0] as f32,
                s.floor_y as f32,
                s.floor_min[1] as f32,
            ],
            max: [
                s.floor_max[0] as f32,
                s.floor_y as f32,
                s.floor_max[1] as f32,
            ],
        };
        let mut nodes = vec![Node {
            name: "Floor".into(),
            parent: NONE,
            ops: vec![TransformOp::Translate([
                t[0] as f32,
                t[1] as f32,
                t[2] as f32,
            ])],
        }];
        let mut lights = Vec::new();
        let mut features = format::features::SPECULAR;
        if self.normal_map.is_some() {
            features |= format::features::NORMAL_MAP;
        }
        let colors = self.floor_colors();
        if colors.is_some() {
            features |= format::features::VERTEX_COLOR;
        }
        for (i, l) in s.lights.iter().enumerate() {
            let node = nodes.len() as u32;
            let p = l.position.as_vec3();
            let target = (l.position + l.direction).as_vec3();
            let up = if l.direction.normalize_or_zero().y.abs() > 0.9 {
                [0.0, 0.0, -1.0]
            } else {
                [0.0, 1.0, 0.0]
            };
            nodes.push(Node {
                name: format!("Light{i}"),
                parent: NONE,
                ops: vec![TransformOp::Lookat([
                    p.x, p.y, p.z, target.x, target.y, target.z, up[0], up[1], up[2],
                ])],
            });
            features |= match l.kind {
                LightKind::Ambient => format::features::AMBIENT_LIGHT,
                LightKind::Directional => format::features::DIRECTIONAL_LIGHT,
                LightKind::Point => format::features::POINT_LIGHT,
                LightKind::Spot => format::features::SPOT_LIGHT,
            };
            lights.push(Light {
                name: format!("light{i}"),
                node,
                kind: l.kind,
                color: l.color.map(|c| c as f32),
                constant_attenuation: l.kc as f32,
                linear_attenuation: l.kl as f32,
                quadratic_attenuation: l.kq as f32,
                falloff_angle: l.falloff_angle as f32,
                falloff_exponent: l.falloff_exponent as f32,
                // The pack's word for "no finite radius" is 0.
                radius: Some(s.radius(l)).filter(|r| r.is_finite()).unwrap_or(0.0) as f32,
                direction: [0.0, 0.0, -1.0],
            });
        }
        let cam_node = nodes.len() as u32;
        let (e, g) = (s.eye.as_vec3(), s.target.as_vec3());
        nodes.push(Node {
            name: "Camera".into(),
            parent: NONE,
            ops: vec![TransformOp::Lookat([
                e.x, e.y, e.z, g.x, g.y, g.z, 0.0, 1.0, 0.0,
            ])],
        });
        let m = &s.material;
        let slot = |c: [f64; 3]| Slot {
            color: [c[0] as f32, c[1] as f32, c[2] as f32, 1.0],
            texture: NONE,
        };
        Pack {
            source_name: "analytic.dae".into(),
            source_hash: [0; 32],
            cooker_version: "hand-built".into(),
            axis: IDENTITY,
            meshes: vec![Mesh {
                name: "floor".into(),
                vertex_count: vertex_count as u32,
                positions: Blob::from_f32s(&positions),
                normals: Blob::from_f32s(&normals),
                tangents,
                uvs: pack_uvs,
                colors: colors.as_deref().map(Blob::from_f32s),
                index_format: IndexFormat::U32,
                index_count: indices.len() as u32,
                indices: Blob::from_bytes(bytemuck::cast_slice(&indices)),
                submeshes: vec![Submesh {
                    first_index: 0,
                    index_count: indices.len() as u32,
                    material_symbol: "floor".into(),
                    aabb,
                }],
                aabb,
            }],
            materials: vec![Material {
                name: "floor".into(),
                model: ShadingModel::Phong,
                emission: slot(m.emission),
                diffuse: slot(m.diffuse),
                specular: slot(m.specular),
                shininess: m.shininess as f32,
                normal_map: if textures.is_empty() { NONE } else { 0 },
                opacity: 1.0,
                double_sided: false,
                features: 0,
            }
            .with_slot_features()]
            .into_iter()
            .map(|mut m| {
                if self.vertex_colors.is_some() {
                    m.features |= format::material_features::VERTEX_COLOR;
                }
                m
            })
            .collect(),
            textures,
            nodes,
            mesh_instances: vec![MeshInstance {
                node: 0,
                mesh: 0,
                materials: vec![0],
                world_aabb: world,
            }],
            lights,
            cameras: vec![format::Camera {
                name: "camera".into(),
                node: cam_node,
                projection: Projection::Perspective {
                    yfov: Some(s.yfov_deg as f32),
                    xfov: None,
                    aspect: None,
                },
                znear: s.znear as f32,
                zfar: s.zfar as f32,
                forward: [0.0, 0.0, -1.0],
                up: [0.0, 1.0, 0.0],
            }],
            animations: vec![],
            world_aabb: world,
            features,
            warnings: vec![],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_rule() {
        // kq r² + kl r + kc = 256 max(col): 1·r² + 0 + 1 = 256 → r = √255
        let r = shading_radius([1.0, 0.5, 0.2], 1.0, 0.0, 1.0);
        assert!((r - 255f64.sqrt()).abs() < 1e-12);
        let r = shading_radius([1.0; 3], 1.0, 0.5, 0.0);
        assert!((r - 510.0).abs() < 1e-12);
        assert_eq!(shading_radius([1.0; 3], 1.0, 0.0, 0.0), f64::INFINITY);
        // The generated-light rule read backwards gives r back.
        let r0 = 7.5;
        let kq = (256.0 * 0.8 - 1.0) / (r0 * r0);
        assert!((shading_radius([0.8, 0.1, 0.1], 1.0, 0.0, kq) - r0).abs() < 1e-9);
    }

    #[test]
    fn srgb_encoding() {
        assert_eq!(srgb8(0.0), 0);
        assert_eq!(srgb8(1.0), 255);
        assert_eq!(srgb8(0.5), 188);
        assert_eq!(srgb8(f64::NAN), 0);
    }

    #[test]
    fn guards_are_finite() {
        assert_eq!(safe_pow(0.0, 0.0), 1.0);
        assert!(attenuation(0.0, 0.0, 0.0, 0.0, 1.0).is_finite());
        assert_eq!(window(2.0, 1.0), 0.0);
        assert_eq!(window(5.0, 0.0), 1.0);
        // A zero-width cone is a step at its edge.
        assert_eq!(spot_factor(0.5, 0.3, 0.3, 0.0), 0.0);
        assert_eq!(spot_factor(0.2, 0.3, 0.3, 0.0), 1.0);
        let mut s = FlatScene::analytic();
        s.lights = vec![RefLight::point(
            DVec3::new(0.0, 0.0, -4.0),
            [1.0; 3],
            1.0,
            0.0,
            1.0,
        )];
        // A light exactly on the floor, right where the camera looks.
        for c in s.render_linear(32, 18) {
            assert!(c.iter().all(|v| v.is_finite()), "{c:?}");
        }
    }

    #[test]
    fn the_analytic_floor_fills_the_view() {
        let s = FlatScene::analytic();
        let img = s.render_linear(64, 36);
        // Every pixel sees the floor: at least its ambient term.
        let floor_min = 0.01 * 0.6 * 0.99;
        assert!(
            img.iter().all(|c| c[0] >= floor_min),
            "a pixel misses the floor"
        );
    }

    #[test]
    fn moving_the_scene_changes_nothing_in_f64() {
        let s = FlatScene::analytic();
        let far = s.moved(DVec3::new(100_000.0, 0.0, -100_000.0));
        let (a, b) = (s.render(64, 36), far.render(64, 36));
        assert!(shadelab_runtime::image::compare(&a, &b).max <= 1);
    }
}
