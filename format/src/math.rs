//! Transform-stack evaluation shared by the cooker (bounds) and the player (animation).

use crate::TransformOp;
use glam::{Mat4, Vec3, Vec4};

pub const IDENTITY: [f32; 16] = [
    1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
];

fn unit(v: Vec3) -> Option<Vec3> {
    let l = v.length();
    (l.is_finite() && l > 1e-20).then(|| v / l)
}

/// The matrix of one transform op, in the source frame. Degenerate input (a zero rotation axis,
/// a look-at with eye = interest) gives the identity rather than NaN.
pub fn op_matrix(op: &TransformOp) -> Mat4 {
    match op {
        TransformOp::Translate(t) => Mat4::from_translation(Vec3::from(*t)),
        TransformOp::Rotate([x, y, z, deg]) => match unit(Vec3::new(*x, *y, *z)) {
            Some(axis) => Mat4::from_axis_angle(axis, deg.to_radians()),
            None => Mat4::IDENTITY,
        },
        TransformOp::Scale(s) => Mat4::from_scale(Vec3::from(*s)),
        TransformOp::Matrix(m) => Mat4::from_cols_array(m),
        TransformOp::Lookat(v) => {
            let eye = Vec3::new(v[0], v[1], v[2]);
            let target = Vec3::new(v[3], v[4], v[5]);
            let up = Vec3::new(v[6], v[7], v[8]);
            let (Some(f), Some(u)) = (unit(target - eye), unit(up)) else {
                return Mat4::from_translation(eye);
            };
            let Some(s) = unit(f.cross(u)) else {
                return Mat4::from_translation(eye);
            };
            let u = s.cross(f);
            // Camera-to-parent: columns are right, up, back (-forward), eye.
            Mat4::from_cols(
                s.extend(0.0),
                u.extend(0.0),
                (-f).extend(0.0),
                eye.extend(1.0),
            )
        }
        TransformOp::Skew(v) => {
            // RenderMan skew: shear along the translation axis proportional to the distance
            // along the (orthogonalised) rotation axis.
            let angle = v[0].to_radians();
            let (Some(a1), Some(raw)) = (
                unit(Vec3::new(v[4], v[5], v[6])),
                unit(Vec3::new(v[1], v[2], v[3])),
            ) else {
                return Mat4::IDENTITY;
            };
            let Some(a2) = unit(raw - raw.dot(a1) * a1) else {
                return Mat4::IDENTITY;
            };
            let an1 = raw.dot(a2);
            let an2 = raw.dot(a1);
            let rx = an1 * angle.cos() - an2 * angle.sin();
            let ry = an1 * angle.sin() + an2 * angle.cos();
            if rx.abs() < 1e-12 || an1.abs() < 1e-12 {
                return Mat4::IDENTITY;
            }
            let alpha = ry / rx - an2 / an1;
            // p' = p + alpha * (a2 · p) * a1
            let m = Mat4::IDENTITY;
            let cols = [
                m.x_axis + (alpha * a2.x * a1).extend(0.0),
                m.y_axis + (alpha * a2.y * a1).extend(0.0),
                m.z_axis + (alpha * a2.z * a1).extend(0.0),
                Vec4::W,
            ];
            Mat4::from_cols(cols[0], cols[1], cols[2], cols[3])
        }
    }
}

/// Product of a transform stack (outermost first), in the source frame.
pub fn stack_matrix(ops: &[TransformOp]) -> Mat4 {
    ops.iter().fold(Mat4::IDENTITY, |m, op| m * op_matrix(op))
}

/// A node's local matrix in the pack frame: `axis · L(ops) · axis⁻¹`.
pub fn local_matrix(axis: &[f32; 16], ops: &[TransformOp]) -> Mat4 {
    let a = Mat4::from_cols_array(axis);
    a * stack_matrix(ops) * a.inverse()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotate_and_translate_compose_outermost_first() {
        let ops = [
            TransformOp::Translate([1.0, 0.0, 0.0]),
            TransformOp::Rotate([0.0, 0.0, 1.0, 90.0]),
        ];
        let p = stack_matrix(&ops).transform_point3(Vec3::X);
        assert!((p - Vec3::new(1.0, 1.0, 0.0)).length() < 1e-6, "{p}");
    }

    #[test]
    fn degenerate_ops_are_finite() {
        for op in [
            TransformOp::Rotate([0.0, 0.0, 0.0, 45.0]),
            TransformOp::Lookat([0.0; 9]),
            TransformOp::Skew([30.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        ] {
            assert!(op_matrix(&op).is_finite(), "{op:?}");
        }
    }

    #[test]
    fn lookat_looks_down_minus_z() {
        let m = op_matrix(&TransformOp::Lookat([
            0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ]));
        let fwd = m.transform_vector3(-Vec3::Z);
        assert!((fwd - -Vec3::Z).length() < 1e-6);
        assert!((m.transform_point3(Vec3::ZERO) - Vec3::new(0.0, 0.0, 5.0)).length() < 1e-6);
    }
}
