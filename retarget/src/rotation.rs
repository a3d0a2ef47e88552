//! Rotation representations and conversions: 6D, matrices, axis-angle, quaternions,
//! Euler angles in all 12 axis orders, swing–twist.
//!
//! Matrices are `glam::Mat3` acting on column vectors (v' = R v). The 6D representation
//! (Zhou et al. 2019, "On the Continuity of Rotation Representations in Neural Networks")
//! follows the **PyTorch3D** convention used by FineDance, EDGE and Bailando++ files:
//! the 6 numbers are the first two *rows* of R, `[R00, R01, R02, R10, R11, R12]`.
//!
//! Every decoder here is total: garbage input (NaN, zeros, huge values, parallel
//! vectors) yields a valid rotation (orthonormal, determinant 1), never NaN, because
//! model outputs and foreign files reach these functions directly.

use glam::{Mat3, Quat, Vec3};

/// Element (row `r`, column `c`) of a matrix.
#[inline]
fn el(m: &Mat3, r: usize, c: usize) -> f32 {
    m.col(c)[r]
}

/// The unit vector along `v`; `None` if `v` has a non-finite component or is
/// (numerically) zero. Huge or tiny vectors are first scaled so their largest component
/// is ±1, so squaring cannot overflow or underflow.
#[inline]
fn unit_or_none(v: Vec3) -> Option<Vec3> {
    // Fast path: an ordinary vector (no overflow or underflow when squared).
    let n2 = v.length_squared();
    if n2.is_finite() && n2 > 1e-24 {
        return Some(v * n2.sqrt().recip());
    }
    if !v.is_finite() {
        return None;
    }
    let m = v.abs().max_element();
    if m < 1e-30 {
        return None;
    }
    let v = v / m;
    let len = v.length();
    if len < 1e-6 {
        None
    } else {
        Some(v / len)
    }
}

/// Decode a 6D rotation (PyTorch3D: first two rows of R) by Gram–Schmidt.
///
/// Row 1 is normalised, row 2 is made orthogonal to it and normalised, row 3 is their
/// cross product. Fallbacks keep the result a rotation: a first row that is zero or
/// non-finite gives the identity; a second row that is zero, non-finite or parallel to
/// the first is replaced by a vector orthogonal to the first. Fewer than 6 numbers give
/// the identity; extra numbers are ignored.
pub fn mat3_from_6d(d: &[f32]) -> Mat3 {
    if d.len() < 6 {
        return Mat3::IDENTITY;
    }
    let Some(r0) = unit_or_none(Vec3::new(d[0], d[1], d[2])) else {
        return Mat3::IDENTITY;
    };
    let b = Vec3::new(d[3], d[4], d[5]);
    let r1 = unit_or_none(b)
        .and_then(|b| {
            // Relative test: a residual this small means b is (nearly) parallel to r0.
            let res = b - r0 * r0.dot(b);
            if res.length() < 1e-3 {
                return None;
            }
            // Second Gram–Schmidt pass for accuracy.
            unit_or_none(res - r0 * r0.dot(res))
        })
        .unwrap_or_else(|| r0.any_orthonormal_vector());
    let r2 = r0.cross(r1);
    // Rows r0, r1, r2 → transpose of the matrix with these columns.
    Mat3::from_cols(r0, r1, r2).transpose()
}

/// Encode a rotation matrix as 6D (PyTorch3D: its first two rows).
pub fn mat3_to_6d(m: &Mat3) -> [f32; 6] {
    [
        el(m, 0, 0),
        el(m, 0, 1),
        el(m, 0, 2),
        el(m, 1, 0),
        el(m, 1, 1),
        el(m, 1, 2),
    ]
}

/// Re-orthonormalise a nearly-rotation matrix (through its 6D rows), total like
/// [`mat3_from_6d`].
pub fn orthonormalize(m: &Mat3) -> Mat3 {
    mat3_from_6d(&mat3_to_6d(m))
}

/// Rotation of `|v|` radians about `v / |v|` (axis-angle as used by SMPL/AMASS files).
/// Zero or non-finite vectors give the identity.
pub fn mat3_from_axis_angle(v: Vec3) -> Mat3 {
    Mat3::from_quat(quat_from_axis_angle(v))
}

/// Quaternion of the axis-angle vector `v` (identity for zero or non-finite `v`).
pub fn quat_from_axis_angle(v: Vec3) -> Quat {
    let Some(axis) = unit_or_none(v) else {
        return Quat::IDENTITY;
    };
    let angle = v.length();
    if !angle.is_finite() {
        return Quat::IDENTITY;
    }
    Quat::from_axis_angle(axis, angle)
}

/// Axis-angle vector of a rotation matrix, angle in [0, π]. Robust near 0 (small
/// rotations keep their precision) and near π (axis from the quaternion's vector part).
pub fn mat3_to_axis_angle(m: &Mat3) -> Vec3 {
    quat_to_axis_angle(quat_from_mat3(m))
}

/// Axis-angle vector of a unit quaternion, angle in [0, π].
pub fn quat_to_axis_angle(q: Quat) -> Vec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = Vec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        // sin(θ/2) ≈ θ/2 → θ·axis ≈ 2 v.
        return 2.0 * v;
    }
    let angle = 2.0 * s.atan2(q.w);
    v * (angle / s)
}

/// Unit quaternion of a rotation matrix. The matrix is re-orthonormalised first, so any
/// input (even garbage) gives a unit quaternion.
pub fn quat_from_mat3(m: &Mat3) -> Quat {
    let r = orthonormalize(m);
    let q = Quat::from_mat3(&r);
    let n = q.length();
    if n.is_finite() && n > 1e-6 {
        q / n
    } else {
        Quat::IDENTITY
    }
}

/// Rotation matrix of a quaternion (normalised first; zero or non-finite → identity).
pub fn mat3_from_quat(q: Quat) -> Mat3 {
    let n = q.length();
    if !n.is_finite() || n < 1e-12 {
        return Mat3::IDENTITY;
    }
    Mat3::from_quat(q / n)
}

/// Spherical linear interpolation between two unit quaternions along the shorter arc
/// (`t = 0` → `a`, `t = 1` → `b`); exact `acos`, linear fallback for tiny angles.
pub fn slerp(a: Quat, b: Quat, t: f32) -> Quat {
    let mut b = b;
    let mut dot = a.dot(b);
    if dot < 0.0 {
        b = -b;
        dot = -dot;
    }
    if dot > 0.9995 {
        return a.lerp(b, t).normalize();
    }
    let theta = dot.min(1.0).acos();
    let s = theta.sin();
    let wa = ((1.0 - t) * theta).sin() / s;
    let wb = (t * theta).sin() / s;
    (a * wa + b * wb).normalize()
}

/// Order of the three axes of an Euler-angle triple.
///
/// `XYZ` etc. are Tait–Bryan orders, `XYX` etc. proper Euler orders. Angles are
/// *intrinsic*: `[a, b, c]` in order `XYZ` means R = Rx(a)·Ry(b)·Rz(c) — the BVH
/// convention, where channels listed "Zrotation Xrotation Yrotation" mean order ZXY.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[allow(missing_docs)]
pub enum EulerOrder {
    XYZ,
    XZY,
    YXZ,
    YZX,
    ZXY,
    ZYX,
    XYX,
    XZX,
    YXY,
    YZY,
    ZXZ,
    ZYZ,
}

impl EulerOrder {
    /// All 12 orders.
    pub const ALL: [EulerOrder; 12] = [
        EulerOrder::XYZ,
        EulerOrder::XZY,
        EulerOrder::YXZ,
        EulerOrder::YZX,
        EulerOrder::ZXY,
        EulerOrder::ZYX,
        EulerOrder::XYX,
        EulerOrder::XZX,
        EulerOrder::YXY,
        EulerOrder::YZY,
        EulerOrder::ZXZ,
        EulerOrder::ZYZ,
    ];

    /// The order named by three axis letters ("ZXY", case-insensitive).
    pub fn from_axes(s: &str) -> Option<EulerOrder> {
        let up = s.trim().to_ascii_uppercase();
        EulerOrder::ALL.into_iter().find(|o| o.name() == up)
    }

    /// The three axis letters ("ZXY").
    pub fn name(self) -> &'static str {
        match self {
            EulerOrder::XYZ => "XYZ",
            EulerOrder::XZY => "XZY",
            EulerOrder::YXZ => "YXZ",
            EulerOrder::YZX => "YZX",
            EulerOrder::ZXY => "ZXY",
            EulerOrder::ZYX => "ZYX",
            EulerOrder::XYX => "XYX",
            EulerOrder::XZX => "XZX",
            EulerOrder::YXY => "YXY",
            EulerOrder::YZY => "YZY",
            EulerOrder::ZXZ => "ZXZ",
            EulerOrder::ZYZ => "ZYZ",
        }
    }

    /// The axes as indices (0 = X, 1 = Y, 2 = Z), first to last.
    pub fn axes(self) -> [usize; 3] {
        let b = self.name().as_bytes();
        [
            (b[0] - b'X') as usize,
            (b[1] - b'X') as usize,
            (b[2] - b'X') as usize,
        ]
    }

    /// True for proper Euler orders (first axis repeated last).
    pub fn is_proper(self) -> bool {
        let a = self.axes();
        a[0] == a[2]
    }
}

impl std::fmt::Display for EulerOrder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Rotation of `angle` radians about basis axis `axis` (0 = X, 1 = Y, 2 = Z).
#[inline]
fn axis_rotation(axis: usize, angle: f32) -> Mat3 {
    match axis {
        0 => Mat3::from_rotation_x(angle),
        1 => Mat3::from_rotation_y(angle),
        _ => Mat3::from_rotation_z(angle),
    }
}

/// Rotation matrix of intrinsic Euler angles: R = R_axis1(a)·R_axis2(b)·R_axis3(c).
/// Non-finite angles count as 0.
pub fn euler_to_mat3(order: EulerOrder, angles_rad: [f32; 3]) -> Mat3 {
    let [i, j, k] = order.axes();
    let f = |x: f32| if x.is_finite() { x } else { 0.0 };
    axis_rotation(i, f(angles_rad[0]))
        * axis_rotation(j, f(angles_rad[1]))
        * axis_rotation(k, f(angles_rad[2]))
}

/// Intrinsic Euler angles `[a, b, c]` (radians) of a rotation, inverse of
/// [`euler_to_mat3`]. Tait–Bryan orders give b ∈ [-π/2, π/2], proper orders b ∈ [0, π];
/// a and c ∈ (-π, π]. At gimbal lock the last angle is set to 0.
pub fn mat3_to_euler(order: EulerOrder, m: &Mat3) -> [f32; 3] {
    let r = orthonormalize(m);
    let axes = order.axes();
    // Work in the permuted basis (first, second, remaining axis): for an even
    // permutation the matrix there is Rx(a)Ry(b)R?(c); for an odd one (a reflection of
    // the basis) it is the same with all angles negated.
    let first = axes[0];
    let second = axes[1];
    let third = 3 - first - second;
    let perm = [first, second, third];
    let even = (second + 3 - first) % 3 == 1;
    let s = if even { 1.0 } else { -1.0 };
    let p = |u: usize, v: usize| el(&r, perm[u], perm[v]);
    let (a, b, c);
    if order.is_proper() {
        // Template XYX: R = Rx(a) Ry(b) Rx(c).
        let sb = (p(0, 1) * p(0, 1) + p(0, 2) * p(0, 2)).sqrt();
        b = sb.atan2(p(0, 0));
        if sb > 1e-6 {
            c = p(0, 1).atan2(p(0, 2));
            a = p(1, 0).atan2(-p(2, 0));
        } else {
            c = 0.0;
            a = p(2, 1).atan2(p(1, 1));
        }
        // b of the negated-angle form is -b, outside [0, π]: fold it back with
        // (a, b, c) → (a + π, -b, c + π), which is the same rotation for proper orders.
        if even {
            return [a, b, c];
        }
        let wrap = |x: f32| {
            let y = x + std::f32::consts::PI;
            if y > std::f32::consts::PI {
                y - 2.0 * std::f32::consts::PI
            } else {
                y
            }
        };
        return if sb > 1e-6 {
            [wrap(-a), b, wrap(-c)]
        } else {
            [-a, b, 0.0]
        };
    }
    // Template XYZ: R = Rx(a) Ry(b) Rz(c).
    let cb = (p(0, 0) * p(0, 0) + p(0, 1) * p(0, 1)).sqrt();
    b = p(0, 2).atan2(cb);
    if cb > 1e-6 {
        a = (-p(1, 2)).atan2(p(2, 2));
        c = (-p(0, 1)).atan2(p(0, 0));
    } else {
        a = p(2, 1).atan2(p(1, 1));
        c = 0.0;
    }
    [s * a, s * b, s * c]
}

/// Split `q` into a swing and a twist about `twist_axis` with `q = swing · twist`.
///
/// The twist is the rotation of `q` about the axis (in the frame `q` acts on); the swing
/// turns the axis to where `q` points it (`swing * axis == q * axis`). A zero or
/// non-finite axis, or a 180° swing (no defined twist), gives twist = identity.
pub fn swing_twist(q: Quat, twist_axis: Vec3) -> (Quat, Quat) {
    let q = {
        let n = q.length();
        if n.is_finite() && n > 1e-12 {
            q / n
        } else {
            Quat::IDENTITY
        }
    };
    let Some(axis) = unit_or_none(twist_axis) else {
        return (q, Quat::IDENTITY);
    };
    let v = Vec3::new(q.x, q.y, q.z);
    let p = axis * v.dot(axis);
    let t = Quat::from_xyzw(p.x, p.y, p.z, q.w);
    let n = t.length();
    let twist = if n > 1e-6 { t / n } else { Quat::IDENTITY };
    let swing = (q * twist.conjugate()).normalize();
    (swing, twist)
}

/// Signed twist angle (radians, in (-π, π]) of `q` about `twist_axis`.
pub fn twist_angle(q: Quat, twist_axis: Vec3) -> f32 {
    let (_, twist) = swing_twist(q, twist_axis);
    let Some(axis) = unit_or_none(twist_axis) else {
        return 0.0;
    };
    let v = Vec3::new(twist.x, twist.y, twist.z);
    let angle = 2.0 * v.dot(axis).atan2(twist.w);
    // Wrap to (-π, π].
    if angle > std::f32::consts::PI {
        angle - 2.0 * std::f32::consts::PI
    } else if angle <= -std::f32::consts::PI {
        angle + 2.0 * std::f32::consts::PI
    } else {
        angle
    }
}

/// True if `m` is a rotation within `tol`: orthonormal columns and determinant 1.
pub fn is_rotation(m: &Mat3, tol: f32) -> bool {
    if !m.is_finite() {
        return false;
    }
    let e = m.transpose() * *m - Mat3::IDENTITY;
    let max_err = e
        .to_cols_array()
        .iter()
        .fold(0.0f32, |acc, x| acc.max(x.abs()));
    max_err <= tol && (m.determinant() - 1.0).abs() <= tol
}

/// The heading of a frame (radians about +Y, 0 facing +Z): where its +Z axis points,
/// seen from above. `None` when that axis is vertical (no heading).
pub fn heading_rad(m: &Mat3) -> Option<f32> {
    let forward = *m * Vec3::Z;
    (forward.x.abs() + forward.z.abs() > 1e-6).then(|| forward.x.atan2(forward.z))
}

/// Angle (radians, in [0, π]) of the rotation taking `a` to `b`.
pub fn angle_between(a: &Mat3, b: &Mat3) -> f32 {
    let d = a.transpose() * *b;
    let tr = d.x_axis.x + d.y_axis.y + d.z_axis.z;
    ((tr - 1.0) * 0.5).clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::{FRAC_PI_2, PI};

    fn max_diff(a: &Mat3, b: &Mat3) -> f32 {
        (*a - *b)
            .to_cols_array()
            .iter()
            .fold(0.0f32, |m, x| m.max(x.abs()))
    }

    fn sample_rotations() -> Vec<Mat3> {
        let mut v = vec![Mat3::IDENTITY];
        for i in 0..40 {
            let f = i as f32;
            let axis = Vec3::new((f * 1.3).sin(), (f * 0.7).cos(), (f * 2.1).sin() + 0.1);
            v.push(mat3_from_axis_angle(axis.normalize() * (0.1 + f * 0.075)));
        }
        v
    }

    #[test]
    fn six_d_is_the_first_two_rows() {
        let m = Mat3::from_rotation_z(0.3);
        let d = mat3_to_6d(&m);
        // Row 0 of Rz(θ) is (cos θ, -sin θ, 0); row 1 is (sin θ, cos θ, 0).
        assert!((d[0] - 0.3f32.cos()).abs() < 1e-6);
        assert!((d[1] + 0.3f32.sin()).abs() < 1e-6);
        assert!((d[3] - 0.3f32.sin()).abs() < 1e-6);
        assert_eq!(d[2], 0.0);
        assert_eq!(d[5], 0.0);
    }

    #[test]
    fn six_d_round_trips() {
        for m in sample_rotations() {
            let back = mat3_from_6d(&mat3_to_6d(&m));
            assert!(max_diff(&m, &back) < 1e-5);
        }
        // Scaled, non-orthogonal rows decode to the Gram–Schmidt rotation.
        let d = [2.0, 0.0, 0.0, 1.0, 3.0, 0.0];
        assert!(max_diff(&mat3_from_6d(&d), &Mat3::IDENTITY) < 1e-6);
    }

    #[test]
    fn six_d_garbage_is_still_a_rotation() {
        let cases: [[f32; 6]; 6] = [
            [0.0; 6],
            [f32::NAN; 6],
            [1.0, 2.0, 3.0, 2.0, 4.0, 6.0],
            [1e30, -1e30, 1e30, 1e-30, 0.0, 0.0],
            [f32::INFINITY, 0.0, 0.0, 0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0, f32::NAN, 0.0, 0.0],
        ];
        for c in cases {
            assert!(is_rotation(&mat3_from_6d(&c), 1e-5), "{c:?}");
        }
        assert_eq!(mat3_from_6d(&[1.0, 0.0]), Mat3::IDENTITY);
    }

    #[test]
    fn axis_angle_round_trips_including_near_zero_and_pi() {
        for m in sample_rotations() {
            let back = mat3_from_axis_angle(mat3_to_axis_angle(&m));
            assert!(max_diff(&m, &back) < 1e-5);
        }
        let tiny = Vec3::new(1e-7, -2e-7, 3e-7);
        let back = mat3_to_axis_angle(&mat3_from_axis_angle(tiny));
        assert!((back - tiny).length() < 1e-8, "{back}");
        for axis in [Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0).normalize()] {
            let v = axis * (PI - 1e-4);
            let back = mat3_to_axis_angle(&mat3_from_axis_angle(v));
            assert!((back.length() - (PI - 1e-4)).abs() < 1e-3);
            assert!(back.normalize().dot(axis).abs() > 0.9999);
        }
        assert_eq!(mat3_from_axis_angle(Vec3::NAN), Mat3::IDENTITY);
    }

    #[test]
    fn quaternion_round_trips() {
        for m in sample_rotations() {
            let q = quat_from_mat3(&m);
            assert!((q.length() - 1.0).abs() < 1e-5);
            assert!(max_diff(&m, &mat3_from_quat(q)) < 1e-5);
        }
        assert_eq!(
            mat3_from_quat(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
            Mat3::IDENTITY
        );
    }

    #[test]
    fn euler_round_trips_in_all_twelve_orders() {
        let triples: [[f32; 3]; 4] = [
            [0.3, -0.4, 0.5],
            [-1.2, 0.7, 2.5],
            [2.9, -1.3, -0.2],
            [0.01, 0.2, -3.0],
        ];
        for order in EulerOrder::ALL {
            assert_eq!(
                EulerOrder::from_axes(&order.name().to_lowercase()),
                Some(order)
            );
            for t in triples {
                let mut t = t;
                if order.is_proper() {
                    t[1] = t[1].abs() + 0.1; // b ∈ (0, π) away from lock
                }
                let m = euler_to_mat3(order, t);
                let e = mat3_to_euler(order, &m);
                for k in 0..3 {
                    assert!((e[k] - t[k]).abs() < 1e-4, "{order}: {t:?} → {e:?}");
                }
            }
        }
    }

    #[test]
    fn euler_order_means_intrinsic_product() {
        let m = euler_to_mat3(EulerOrder::ZXY, [0.1, 0.2, 0.3]);
        let expect =
            Mat3::from_rotation_z(0.1) * Mat3::from_rotation_x(0.2) * Mat3::from_rotation_y(0.3);
        assert!(max_diff(&m, &expect) < 1e-6);
    }

    #[test]
    fn euler_at_gimbal_lock_reconstructs_the_rotation() {
        for order in EulerOrder::ALL {
            let bs: &[f32] = if order.is_proper() {
                &[0.0, PI]
            } else {
                &[FRAC_PI_2, -FRAC_PI_2]
            };
            for &b in bs {
                let m = euler_to_mat3(order, [0.4, b, -0.3]);
                let e = mat3_to_euler(order, &m);
                let back = euler_to_mat3(order, e);
                assert!(max_diff(&m, &back) < 1e-3, "{order} b={b}: {e:?}");
            }
        }
    }

    #[test]
    fn swing_twist_recomposes_and_twist_keeps_the_axis() {
        for m in sample_rotations() {
            let q = quat_from_mat3(&m);
            for axis in [Vec3::X, Vec3::Y, Vec3::new(0.3, -0.5, 0.8).normalize()] {
                let (swing, twist) = swing_twist(q, axis);
                let recomposed = swing * twist;
                assert!(recomposed.dot(q).abs() > 1.0 - 1e-5);
                // The twist rotates about the axis only; the swing moves the axis like q.
                assert!((twist * axis - axis).length() < 1e-4);
                assert!((swing * axis - q * axis).length() < 1e-4);
                // The swing has no component about the axis.
                assert!(Vec3::new(swing.x, swing.y, swing.z).dot(axis).abs() < 1e-4);
            }
        }
        let q = Quat::from_rotation_y(0.7) * Quat::from_rotation_x(-0.4);
        assert!((twist_angle(q, Vec3::X) + 0.4).abs() < 1e-5);
    }

    #[test]
    fn slerp_hits_endpoints_and_midpoint() {
        let a = Quat::from_rotation_y(0.2);
        let b = Quat::from_rotation_y(1.0);
        assert!(slerp(a, b, 0.0).dot(a).abs() > 1.0 - 1e-6);
        assert!(slerp(a, b, 1.0).dot(b).abs() > 1.0 - 1e-6);
        assert!(slerp(a, -b, 0.5).dot(Quat::from_rotation_y(0.6)).abs() > 1.0 - 1e-6);
    }

    #[test]
    fn the_heading_is_the_turn_about_the_vertical_and_none_facing_up() {
        let m = Mat3::from_rotation_y(0.7) * Mat3::from_rotation_x(0.4);
        assert!((heading_rad(&m).unwrap() - 0.7).abs() < 1e-5);
        assert_eq!(heading_rad(&Mat3::from_rotation_x(FRAC_PI_2)), None);
    }
}
