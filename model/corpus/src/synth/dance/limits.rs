//! Human joint ranges for the procedural dancer, as Euler-angle boxes per SMPL joint.
//!
//! Every pose the choreographer emits is clamped into these boxes, and the corpus tests
//! decode the written motion with the same orders and check it. Angles are stored by
//! axis — `x`, `y`, `z` are the rotations about the joint's local X, Y, Z axes — and
//! composed in the joint's [`EulerOrder`] (intrinsic, R = R_axis1·R_axis2·R_axis3).
//!
//! Sign conventions (SMPL rest frame: Y up, body faces +Z, left is +X):
//! - hips: `x < 0` flexes the thigh forward; left `z > 0` / right `z < 0` abducts.
//! - knees: `x > 0` flexes. Ankles: `x > 0` points the toes down.
//! - spine / neck / head: `x > 0` bends forward, `z` bends sideways, `y` twists.
//! - shoulders (order XZY): `z` raises the arm in the frontal plane (left `+`, right `−`;
//!   about ∓75° hangs it down), then `x < 0` swings it forward, `y` swings the T-pose arm
//!   forward (left `−`, right `+`).
//! - elbows: left `y < 0` / right `y > 0` flexes.
//! - pelvis (order YXZ): `y` yaw relative to the dancer's heading (the heading itself is
//!   free and not limited), `x` pitch, `z` roll.
//!
//! The ranges are conservative versions of the usual clinical ranges of motion (e.g.
//! hip flexion 120°, knee flexion 140°, shoulder flexion 170°), narrowed where the
//! dancer never needs more; the middle angle of each order stays away from ±90° so the
//! decomposition is unique.

use glam::{Mat3, Vec3};
use retarget::rotation::{euler_to_mat3, mat3_to_euler, EulerOrder};
use retarget::skeleton::NUM_JOINTS;

/// The allowed range of one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    /// Composition order of the three angles.
    pub order: EulerOrder,
    /// Lower bounds (degrees) about X, Y, Z.
    pub min_deg: [f32; 3],
    /// Upper bounds (degrees) about X, Y, Z.
    pub max_deg: [f32; 3],
}

const fn lim(order: EulerOrder, min_deg: [f32; 3], max_deg: [f32; 3]) -> JointLimit {
    JointLimit {
        order,
        min_deg,
        max_deg,
    }
}

use EulerOrder::{XZY, YXZ, YZX};

/// Limits per joint, in SMPL joint order.
pub const JOINT_LIMITS: [JointLimit; NUM_JOINTS] = [
    lim(YXZ, [-30.0, -60.0, -20.0], [40.0, 60.0, 20.0]), // pelvis (yaw relative to heading)
    lim(XZY, [-110.0, -40.0, -25.0], [30.0, 40.0, 50.0]), // left hip
    lim(XZY, [-110.0, -40.0, -50.0], [30.0, 40.0, 25.0]), // right hip
    lim(XZY, [-15.0, -20.0, -15.0], [30.0, 20.0, 15.0]), // spine1
    lim(XZY, [0.0, -10.0, -5.0], [140.0, 10.0, 5.0]),    // left knee
    lim(XZY, [0.0, -10.0, -5.0], [140.0, 10.0, 5.0]),    // right knee
    lim(XZY, [-15.0, -20.0, -15.0], [30.0, 20.0, 15.0]), // spine2
    lim(XZY, [-30.0, -20.0, -20.0], [50.0, 20.0, 20.0]), // left ankle
    lim(XZY, [-30.0, -20.0, -20.0], [50.0, 20.0, 20.0]), // right ankle
    lim(XZY, [-15.0, -20.0, -15.0], [30.0, 20.0, 15.0]), // spine3
    lim(XZY, [-45.0, -5.0, -5.0], [20.0, 5.0, 5.0]),     // left foot (toes)
    lim(XZY, [-45.0, -5.0, -5.0], [20.0, 5.0, 5.0]),     // right foot (toes)
    lim(XZY, [-30.0, -30.0, -20.0], [30.0, 30.0, 20.0]), // neck
    lim(XZY, [-10.0, -20.0, -15.0], [10.0, 20.0, 30.0]), // left collar
    lim(XZY, [-10.0, -20.0, -30.0], [10.0, 20.0, 15.0]), // right collar
    lim(XZY, [-30.0, -45.0, -20.0], [30.0, 45.0, 20.0]), // head
    lim(XZY, [-170.0, -90.0, -85.0], [50.0, 30.0, 85.0]), // left shoulder
    lim(XZY, [-170.0, -30.0, -85.0], [50.0, 90.0, 85.0]), // right shoulder
    lim(YZX, [-60.0, -145.0, -10.0], [60.0, 0.0, 10.0]), // left elbow
    lim(YZX, [-60.0, 0.0, -10.0], [60.0, 145.0, 10.0]),  // right elbow
    lim(XZY, [-60.0, -60.0, -30.0], [60.0, 60.0, 30.0]), // left wrist
    lim(XZY, [-60.0, -60.0, -30.0], [60.0, 60.0, 30.0]), // right wrist
    lim(XZY, [-20.0, -20.0, -20.0], [20.0, 20.0, 20.0]), // left hand
    lim(XZY, [-20.0, -20.0, -20.0], [20.0, 20.0, 20.0]), // right hand
];

/// Angles by axis (radians, `v.x` about X …) in the order's argument order.
fn ordered(order: EulerOrder, v: Vec3) -> [f32; 3] {
    let a = order.axes();
    [v[a[0]], v[a[1]], v[a[2]]]
}

impl JointLimit {
    /// Clamp angles-by-axis (radians) into the box.
    pub fn clamp(&self, v: Vec3) -> Vec3 {
        let lo = Vec3::from(self.min_deg.map(f32::to_radians));
        let hi = Vec3::from(self.max_deg.map(f32::to_radians));
        v.clamp(lo, hi)
    }

    /// Rotation matrix of angles-by-axis (radians).
    pub fn to_mat3(&self, v: Vec3) -> Mat3 {
        euler_to_mat3(self.order, ordered(self.order, v))
    }

    /// Angles-by-axis (radians) of a rotation matrix: the inverse of [`Self::to_mat3`]
    /// inside the box.
    pub fn from_mat3(&self, m: &Mat3) -> Vec3 {
        let e = mat3_to_euler(self.order, m);
        let a = self.order.axes();
        let mut v = Vec3::ZERO;
        for k in 0..3 {
            v[a[k]] = e[k];
        }
        v
    }

    /// How far (degrees) angles-by-axis (radians) lie outside the box on the worst axis;
    /// 0 inside.
    pub fn excess_deg(&self, v: Vec3) -> f32 {
        (0..3)
            .map(|k| {
                let d = v[k].to_degrees();
                (self.min_deg[k] - d).max(d - self.max_deg[k]).max(0.0)
            })
            .fold(0.0, f32::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decomposition_inverts_composition_inside_every_box() {
        for l in &JOINT_LIMITS {
            for f in [0.1f32, 0.5, 0.9] {
                let v = Vec3::new(
                    (l.min_deg[0] + f * (l.max_deg[0] - l.min_deg[0])).to_radians(),
                    (l.min_deg[1] + (1.0 - f) * (l.max_deg[1] - l.min_deg[1])).to_radians(),
                    (l.min_deg[2] + f * (l.max_deg[2] - l.min_deg[2])).to_radians(),
                );
                let back = l.from_mat3(&l.to_mat3(v));
                assert!((back - v).abs().max_element() < 1e-4, "{l:?} {v} {back}");
                assert_eq!(l.excess_deg(v), 0.0);
            }
        }
    }

    #[test]
    fn left_shoulder_signs_match_the_documentation() {
        let l = JOINT_LIMITS[16];
        let arm = Vec3::X; // left arm in T-pose
        let down = l.to_mat3(Vec3::new(0.0, 0.0, (-85f32).to_radians())) * arm;
        assert!(down.y < -0.99);
        let fwd = l.to_mat3(Vec3::new((-90f32).to_radians(), 0.0, (-85f32).to_radians())) * arm;
        assert!(fwd.z > 0.95, "{fwd}");
    }
}
