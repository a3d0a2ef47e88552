//! Whole-body joint angles by axis: the space the choreographer composes poses in.
//!
//! A pose is 24 `Vec3`s of radians about each joint's local X, Y, Z (see
//! [`super::limits`] for orders and signs). Layers of moves add up here, transitions
//! interpolate here (the limit boxes are convex, so a blend of two in-range poses stays
//! in range), and only the final pose is turned into rotation matrices.

use glam::Vec3;
use retarget::skeleton::{Joint, NUM_JOINTS};

/// Joint angles by axis, radians, in SMPL joint order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Angles(pub [Vec3; NUM_JOINTS]);

impl Default for Angles {
    fn default() -> Self {
        Angles([Vec3::ZERO; NUM_JOINTS])
    }
}

impl Angles {
    /// All zeros (the T-pose).
    pub fn zero() -> Angles {
        Angles::default()
    }

    /// Add `(x, y, z)` degrees to a joint.
    pub fn add_deg(&mut self, j: Joint, x: f32, y: f32, z: f32) {
        self.0[j.index()] += Vec3::new(x, y, z) * std::f32::consts::PI / 180.0;
    }

    /// `self += k · other`.
    pub fn add_scaled(&mut self, other: &Angles, k: f32) {
        for (a, b) in self.0.iter_mut().zip(other.0.iter()) {
            *a += *b * k;
        }
    }

    /// Linear blend `a + (b − a) · t`.
    pub fn lerp(a: &Angles, b: &Angles, t: f32) -> Angles {
        let mut out = *a;
        for (o, (x, y)) in out.0.iter_mut().zip(a.0.iter().zip(b.0.iter())) {
            *o = *x + (*y - *x) * t;
        }
        out
    }

    /// The left–right mirror image: joints swap sides and the Y and Z angles change
    /// sign (reflection through the body's sagittal plane, x → −x).
    pub fn mirrored(&self) -> Angles {
        let mut out = Angles::zero();
        for j in Joint::ALL {
            let v = self.0[j.index()];
            out.0[mirror(j).index()] = Vec3::new(v.x, -v.y, -v.z);
        }
        out
    }
}

/// The joint on the other side (centre joints map to themselves).
pub fn mirror(j: Joint) -> Joint {
    use Joint::*;
    match j {
        LeftHip => RightHip,
        RightHip => LeftHip,
        LeftKnee => RightKnee,
        RightKnee => LeftKnee,
        LeftAnkle => RightAnkle,
        RightAnkle => LeftAnkle,
        LeftFoot => RightFoot,
        RightFoot => LeftFoot,
        LeftCollar => RightCollar,
        RightCollar => LeftCollar,
        LeftShoulder => RightShoulder,
        RightShoulder => LeftShoulder,
        LeftElbow => RightElbow,
        RightElbow => LeftElbow,
        LeftWrist => RightWrist,
        RightWrist => LeftWrist,
        LeftHand => RightHand,
        RightHand => LeftHand,
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirroring_twice_is_identity_and_swaps_sides() {
        let mut a = Angles::zero();
        a.add_deg(Joint::LeftShoulder, 10.0, 20.0, 30.0);
        a.add_deg(Joint::Spine1, 1.0, 2.0, 3.0);
        let m = a.mirrored();
        let r = m.0[Joint::RightShoulder.index()]
            .to_array()
            .map(f32::to_degrees);
        assert!(
            (r[0] - 10.0).abs() < 1e-4 && (r[1] + 20.0).abs() < 1e-4 && (r[2] + 30.0).abs() < 1e-4
        );
        assert_eq!(m.0[Joint::LeftShoulder.index()], Vec3::ZERO);
        assert_eq!(m.mirrored(), a);
    }
}
