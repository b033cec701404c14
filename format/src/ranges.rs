//! The value checks of a validated pack: the small per-object numbers are finite and in range.
//!
//! bytecheck accepts any bit pattern as an `f32`, so a NaN, an infinity or a 1e38 in a
//! transform, a light or a camera passes [`crate::access`] and [`crate::check_references`]
//! alike; one NaN in the unit / up-axis matrix once turned every frame black. [`check_ranges`]
//! reads every small value the player reads (`Scene::from_pack` in the runtime) and refuses the
//! first one out of range, section by section:
//!
//! 1. **axis**: the 16 elements finite, within ±[`VALUE_LIMIT`], the last row `0 0 0 1` and
//!    the matrix invertible (its inverse finite).
//! 2. **nodes**: every transform op value finite and within ±[`source_limit`] (source units);
//!    each local matrix in the pack frame (`axis · L(ops) · axis⁻¹`) finite, its translation
//!    within ±[`POSITION_LIMIT`] m and its other elements within ±[`VALUE_LIMIT`]; each world
//!    position (parents composed in f64) within ±[`POSITION_LIMIT`] m.
//! 3. **meshes**: the mesh and submesh bounds ([`check_aabb`]).
//! 4. **materials**: colours in [0, [`MATERIAL_COLOR_MAX`]], alphas and opacity in [0, 1],
//!    shininess in [0, [`SHININESS_MAX`]] (the cooker's clamps).
//! 5. **mesh instances** and the pack's world bounds ([`check_aabb`]).
//! 6. **lights**: colour in [0, [`LIGHT_COLOR_MAX`]] (the cooker's clamp); attenuation finite
//!    and ≥ 0, and not all 0 for a point or spot light; falloff angle finite and > 0; falloff
//!    exponent finite and ≥ 0; radius ≥ 0, where 0 and +∞ both mean "no finite radius"
//!    (docs/SHADING.md) and are valid; direction finite and at most unit length.
//! 7. **cameras**: fields of view in (0°, 180°), aspect in (0, [`VALUE_LIMIT`]], orthographic
//!    half-extents in (0, [`POSITION_LIMIT`]] m, znear finite and within [`POSITION_LIMIT`] m
//!    (> 0 for a perspective camera), zfar finite and beyond znear; forward and up finite and at
//!    most unit length.
//! 8. **animations**: key times finite, key values finite and within ±[`source_limit`].
//!
//! An AABB is valid when it is the empty box the cooker writes ([`crate::Aabb::EMPTY`]: every
//! min +∞, every max −∞) or when every corner value is finite, within ±[`POSITION_LIMIT`] m and
//! min ≤ max on each axis.
//!
//! [`POSITION_LIMIT`] is 1e8 m: a scene 10 000 km (1e7 m) from the origin keeps an order of
//! magnitude to spare, and f64 world matrices still hold it to 1e-8 m. The bulk data (vertex
//! streams, texture texels) is not read here: the content hash covers it.
//!
//! Cost: one pass over the objects and one 4 × 4 product per node. The error is one line that
//! names the element by its index and name and the field, as the player prints it after the
//! file: `light 2 "Lamp": color[0] is NaN`.

use glam::{DMat4, DVec4, Mat4};

use crate::{
    local_matrix, ArchivedAabb, ArchivedAnimationChannel, ArchivedCamera, ArchivedLight,
    ArchivedLightKind, ArchivedMaterial, ArchivedPack, ArchivedProjection, ArchivedTransformOp,
    TransformOp,
};

/// Largest coordinate, in metres, of a position, a translation or a bound.
pub const POSITION_LIMIT: f32 = 1e8;
/// Largest magnitude of a value without a unit (a scale, a matrix element, an angle in degrees,
/// an aspect ratio).
pub const VALUE_LIMIT: f32 = 1e8;
/// Largest channel of a light colour (the cooker clamps to this).
pub const LIGHT_COLOR_MAX: f32 = 1e9;
/// Largest channel of a material colour (the cooker clamps to f16's largest value).
pub const MATERIAL_COLOR_MAX: f32 = 65504.0;
/// Largest Blinn–Phong exponent (the cooker clamps to this).
pub const SHININESS_MAX: f32 = 1e4;
/// Slack on "at most unit length" for direction vectors (they are normalised in f32).
const UNIT_SLACK: f32 = 1e-3;

/// A number for a message: plain when moderate, in exponent form when large or tiny.
fn num(v: f32) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-4..1e6).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `field` is finite and within `[lo, hi]`.
fn in_range(field: &str, v: f32, lo: f32, hi: f32) -> Result<(), String> {
    if v.is_nan() {
        return Err(format!("{field} is NaN"));
    }
    if v.is_infinite() {
        let sign = if v > 0.0 { "+" } else { "-" };
        return Err(format!("{field} is {sign}infinite"));
    }
    if v < lo || v > hi {
        return Err(format!(
            "{field} is {}, outside [{}, {}]",
            num(v),
            num(lo),
            num(hi)
        ));
    }
    Ok(())
}

/// Every element of `values` is finite and within `[lo, hi]`; the field is named `field[k]`.
fn all_in_range(field: &str, values: &[f32], lo: f32, hi: f32) -> Result<(), String> {
    for (k, &v) in values.iter().enumerate() {
        in_range(&format!("{field}[{k}]"), v, lo, hi)?;
    }
    Ok(())
}

/// A direction: finite and at most unit length (a zero vector is allowed: the cooker writes
/// one for a degenerate frame).
fn direction(field: &str, v: [f32; 3]) -> Result<(), String> {
    all_in_range(field, &v, -1.0 - UNIT_SLACK, 1.0 + UNIT_SLACK)?;
    let len = v.iter().map(|c| c * c).sum::<f32>().sqrt();
    if len > 1.0 + UNIT_SLACK {
        return Err(format!("{field} has length {}, more than 1", num(len)));
    }
    Ok(())
}

fn f32s<const N: usize>(v: &[rkyv::rend::f32_le; N]) -> [f32; N] {
    v.map(|x| x.to_native())
}

/// Checks every small value of a pack that [`crate::check_references`] accepted, in the order
/// of the module doc; the first failure is the error. Safe to call on any validated pack
/// (indices are looked up, never trusted), so the pack fuzz target runs it too.
pub fn check_ranges(pack: &ArchivedPack) -> Result<(), String> {
    let axis = f32s(&pack.axis);
    check_axis(&axis)?;
    let limit = source_limit(&axis);
    check_nodes(pack, &axis, limit)?;
    for (i, m) in pack.meshes.iter().enumerate() {
        let who = format!("mesh {i} {:?}", m.name.as_str());
        check_aabb(&m.aabb).map_err(|e| format!("{who}: bounds {e}"))?;
        for (s, sub) in m.submeshes.iter().enumerate() {
            check_aabb(&sub.aabb).map_err(|e| format!("{who}: submesh {s} bounds {e}"))?;
        }
    }
    for (i, m) in pack.materials.iter().enumerate() {
        check_material(m).map_err(|e| format!("material {i} {:?}: {e}", m.name.as_str()))?;
    }
    for (i, inst) in pack.mesh_instances.iter().enumerate() {
        check_aabb(&inst.world_aabb).map_err(|e| format!("mesh instance {i}: bounds {e}"))?;
    }
    check_aabb(&pack.world_aabb).map_err(|e| format!("the pack's world bounds {e}"))?;
    for (i, l) in pack.lights.iter().enumerate() {
        check_light(l).map_err(|e| format!("light {i} {:?}: {e}", l.name.as_str()))?;
    }
    for (i, c) in pack.cameras.iter().enumerate() {
        check_camera(c).map_err(|e| format!("camera {i} {:?}: {e}", c.name.as_str()))?;
    }
    for (i, a) in pack.animations.iter().enumerate() {
        check_animation(a, limit).map_err(|e| format!("animation channel {i}: {e}"))?;
    }
    Ok(())
}

/// The largest magnitude of a transform op or key value in source units: [`VALUE_LIMIT`], or
/// more in a file whose unit is below a metre, so that a translation of up to
/// [`POSITION_LIMIT`] m still fits (`unit` is the length of the axis matrix's first column).
pub fn source_limit(axis: &[f32; 16]) -> f32 {
    let unit = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    if unit > 0.0 && unit < 1.0 {
        (VALUE_LIMIT / unit).min(f32::MAX)
    } else {
        VALUE_LIMIT
    }
}

/// Step 1 of the module doc: the unit / up-axis matrix.
fn check_axis(axis: &[f32; 16]) -> Result<(), String> {
    all_in_range("axis", axis, -VALUE_LIMIT, VALUE_LIMIT)?;
    if axis[3] != 0.0 || axis[7] != 0.0 || axis[11] != 0.0 || axis[15] != 1.0 {
        return Err(format!(
            "axis has last row {} {} {} {}, expected 0 0 0 1",
            num(axis[3]),
            num(axis[7]),
            num(axis[11]),
            num(axis[15])
        ));
    }
    let m = Mat4::from_cols_array(axis).as_dmat4();
    let det = m.determinant();
    if det == 0.0 || !det.is_finite() || !m.inverse().is_finite() {
        return Err("axis is not invertible".to_string());
    }
    Ok(())
}

/// The archived op as the format's type, for [`local_matrix`].
pub fn op_native(op: &ArchivedTransformOp) -> TransformOp {
    match op {
        ArchivedTransformOp::Translate(v) => TransformOp::Translate(f32s(v)),
        ArchivedTransformOp::Rotate(v) => TransformOp::Rotate(f32s(v)),
        ArchivedTransformOp::Scale(v) => TransformOp::Scale(f32s(v)),
        ArchivedTransformOp::Matrix(v) => TransformOp::Matrix(f32s(v)),
        ArchivedTransformOp::Lookat(v) => TransformOp::Lookat(f32s(v)),
        ArchivedTransformOp::Skew(v) => TransformOp::Skew(f32s(v)),
    }
}

/// The name of an op kind and its values, for messages and checks.
fn op_values(op: &TransformOp) -> (&'static str, &[f32]) {
    match op {
        TransformOp::Translate(v) => ("translate", v),
        TransformOp::Rotate(v) => ("rotate", v),
        TransformOp::Scale(v) => ("scale", v),
        TransformOp::Matrix(v) => ("matrix", v),
        TransformOp::Lookat(v) => ("lookat", v),
        TransformOp::Skew(v) => ("skew", v),
    }
}

/// Step 2 of the module doc: op values, local matrices and world positions of the nodes.
fn check_nodes(pack: &ArchivedPack, axis: &[f32; 16], limit: f32) -> Result<(), String> {
    let mut world: Vec<DMat4> = Vec::with_capacity(pack.nodes.len());
    for (i, node) in pack.nodes.iter().enumerate() {
        let who = format!("node {i} {:?}", node.name.as_str());
        let ops: Vec<TransformOp> = node.ops.iter().map(op_native).collect();
        for (k, op) in ops.iter().enumerate() {
            let (kind, values) = op_values(op);
            all_in_range(&format!("op {k} ({kind})"), values, -limit, limit)
                .map_err(|e| format!("{who}: {e}"))?;
        }
        let local = local_matrix(axis, &ops);
        let cols = local.to_cols_array();
        for (k, &v) in cols.iter().enumerate() {
            let (field, lim) = if (12..15).contains(&k) {
                ("translation", POSITION_LIMIT)
            } else {
                ("matrix", VALUE_LIMIT)
            };
            in_range(&format!("local {field} element {k}"), v, -lim, lim)
                .map_err(|e| format!("{who}: {e}"))?;
        }
        let local = local.as_dmat4();
        let parent = node.parent.to_native() as usize;
        let w = match world.get(parent) {
            Some(p) => *p * local,
            None => local,
        };
        let origin = w * DVec4::W;
        for (k, v) in origin.truncate().to_array().into_iter().enumerate() {
            if v.is_nan() || v.abs() > POSITION_LIMIT as f64 {
                return Err(format!(
                    "{who}: world position[{k}] is {} m, beyond ±{} m",
                    num(v as f32),
                    num(POSITION_LIMIT)
                ));
            }
        }
        if !w.is_finite() {
            return Err(format!("{who}: world transform is not finite"));
        }
        world.push(w);
    }
    Ok(())
}

/// An AABB: the empty box, or finite corners within ±[`POSITION_LIMIT`] m with min ≤ max.
pub fn check_aabb(b: &ArchivedAabb) -> Result<(), String> {
    let (min, max) = (f32s(&b.min), f32s(&b.max));
    let empty =
        min.iter().all(|&v| v == f32::INFINITY) && max.iter().all(|&v| v == f32::NEG_INFINITY);
    if empty {
        return Ok(());
    }
    all_in_range("min", &min, -POSITION_LIMIT, POSITION_LIMIT)?;
    all_in_range("max", &max, -POSITION_LIMIT, POSITION_LIMIT)?;
    for k in 0..3 {
        if min[k] > max[k] {
            return Err(format!(
                "min[{k}] {} is above max[{k}] {}",
                num(min[k]),
                num(max[k])
            ));
        }
    }
    Ok(())
}

/// Step 4 of the module doc: a material's factors.
fn check_material(m: &ArchivedMaterial) -> Result<(), String> {
    for (slot, s) in [
        ("emission", &m.emission),
        ("diffuse", &m.diffuse),
        ("specular", &m.specular),
    ] {
        let c = f32s(&s.color);
        all_in_range(&format!("{slot} color"), &c[..3], 0.0, MATERIAL_COLOR_MAX)?;
        in_range(&format!("{slot} alpha"), c[3], 0.0, 1.0)?;
    }
    in_range("shininess", m.shininess.to_native(), 0.0, SHININESS_MAX)?;
    in_range("opacity", m.opacity.to_native(), 0.0, 1.0)
}

/// Step 6 of the module doc: a light's colour, attenuation, cone, radius and direction.
fn check_light(l: &ArchivedLight) -> Result<(), String> {
    all_in_range("color", &f32s(&l.color), 0.0, LIGHT_COLOR_MAX)?;
    let (kc, kl, kq) = (
        l.constant_attenuation.to_native(),
        l.linear_attenuation.to_native(),
        l.quadratic_attenuation.to_native(),
    );
    in_range("constant_attenuation", kc, 0.0, f32::MAX)?;
    in_range("linear_attenuation", kl, 0.0, f32::MAX)?;
    in_range("quadratic_attenuation", kq, 0.0, f32::MAX)?;
    let positional = matches!(l.kind, ArchivedLightKind::Point | ArchivedLightKind::Spot);
    if positional && kc == 0.0 && kl == 0.0 && kq == 0.0 {
        return Err("every attenuation coefficient is 0".to_string());
    }
    let angle = l.falloff_angle.to_native();
    in_range("falloff_angle", angle, 0.0, f32::MAX)?;
    if angle == 0.0 {
        return Err("falloff_angle is 0".to_string());
    }
    in_range(
        "falloff_exponent",
        l.falloff_exponent.to_native(),
        0.0,
        f32::MAX,
    )?;
    // docs/SHADING.md: 0 and +∞ both mean "no finite radius".
    let radius = l.radius.to_native();
    if radius != f32::INFINITY {
        in_range("radius", radius, 0.0, f32::MAX)?;
    }
    direction("direction", f32s(&l.direction))
}

/// Step 7 of the module doc: a camera's lens, planes and frame.
fn check_camera(c: &ArchivedCamera) -> Result<(), String> {
    let opt = |field: &str, v: Option<f32>, lo: f32, hi: f32, open_lo: bool| {
        let Some(v) = v else { return Ok(()) };
        in_range(field, v, lo, hi)?;
        if open_lo && v == lo {
            return Err(format!("{field} is {}", num(v)));
        }
        Ok(())
    };
    let native =
        |v: &rkyv::option::ArchivedOption<rkyv::rend::f32_le>| v.as_ref().map(|x| x.to_native());
    let perspective = match &c.projection {
        ArchivedProjection::Perspective { yfov, xfov, aspect } => {
            for (field, v) in [("yfov", native(yfov)), ("xfov", native(xfov))] {
                opt(field, v, 0.0, 180.0, true)?;
                if v == Some(180.0) {
                    return Err(format!("{field} is 180"));
                }
            }
            opt("aspect", native(aspect), 0.0, VALUE_LIMIT, true)?;
            true
        }
        ArchivedProjection::Orthographic { xmag, ymag, aspect } => {
            opt("xmag", native(xmag), 0.0, POSITION_LIMIT, true)?;
            opt("ymag", native(ymag), 0.0, POSITION_LIMIT, true)?;
            opt("aspect", native(aspect), 0.0, VALUE_LIMIT, true)?;
            false
        }
    };
    let (znear, zfar) = (c.znear.to_native(), c.zfar.to_native());
    in_range("znear", znear, -POSITION_LIMIT, POSITION_LIMIT)?;
    if perspective && znear <= 0.0 {
        return Err(format!("znear is {}, not positive", num(znear)));
    }
    in_range("zfar", zfar, -f32::MAX, f32::MAX)?;
    if zfar <= znear {
        return Err(format!(
            "zfar {} is not beyond znear {}",
            num(zfar),
            num(znear)
        ));
    }
    direction("forward", f32s(&c.forward))?;
    direction("up", f32s(&c.up))
}

/// Step 8 of the module doc: an animation channel's keys.
fn check_animation(a: &ArchivedAnimationChannel, limit: f32) -> Result<(), String> {
    for (k, t) in a.times.iter().enumerate() {
        in_range(&format!("key time {k}"), t.to_native(), -f32::MAX, f32::MAX)?;
    }
    for (k, v) in a.values.iter().enumerate() {
        in_range(&format!("key value {k}"), v.to_native(), -limit, limit)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_field_and_the_value() {
        assert_eq!(
            in_range("color", f32::NAN, 0.0, 1.0).unwrap_err(),
            "color is NaN"
        );
        assert_eq!(
            in_range("x", f32::NEG_INFINITY, 0.0, 1.0).unwrap_err(),
            "x is -infinite"
        );
        assert_eq!(
            in_range("x", 1e38, 0.0, 1e9).unwrap_err(),
            "x is 1e38, outside [0, 1e9]"
        );
        assert_eq!(
            all_in_range("color", &[0.0, f32::NAN], 0.0, 1.0).unwrap_err(),
            "color[1] is NaN"
        );
        assert!(in_range("x", 0.5, 0.0, 1.0).is_ok());
    }

    #[test]
    fn axis_must_be_an_invertible_linear_map() {
        assert!(check_axis(&crate::IDENTITY).is_ok());
        let mut a = crate::IDENTITY;
        a[5] = 0.0;
        assert_eq!(check_axis(&a).unwrap_err(), "axis is not invertible");
        let mut a = crate::IDENTITY;
        a[12] = 1.0;
        assert!(
            check_axis(&a).is_ok(),
            "a translation is allowed in the last column"
        );
        a[3] = 1.0;
        assert!(check_axis(&a).unwrap_err().contains("last row"));
    }

    #[test]
    fn source_limit_grows_below_a_metre() {
        assert_eq!(source_limit(&crate::IDENTITY), VALUE_LIMIT);
        let mut cm = crate::IDENTITY;
        for k in [0, 5, 10] {
            cm[k] = 0.01;
        }
        assert_eq!(source_limit(&cm), VALUE_LIMIT / 0.01);
    }
}
