//! Forward kinematics on the SMPL tree: joint positions and global rotations from a
//! root translation and 24 local rotations.
//!
//! Global rotation of joint j: G_j = G_parent · L_j (G_pelvis = L_pelvis).
//! Position: p_j = p_parent + G_parent · offset_j (p_pelvis = root translation).

use glam::{Mat3, Vec3};

use crate::motion::{Motion, Pose};
use crate::skeleton::{Skeleton, NUM_JOINTS, PARENTS};

/// Joint positions (metres, world frame) and global rotations of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FkFrame {
    /// World position of each joint, SMPL order.
    pub positions: [Vec3; NUM_JOINTS],
    /// World (global) rotation of each joint, SMPL order.
    pub global: [Mat3; NUM_JOINTS],
}

impl Default for FkFrame {
    fn default() -> FkFrame {
        FkFrame {
            positions: [Vec3::ZERO; NUM_JOINTS],
            global: [Mat3::IDENTITY; NUM_JOINTS],
        }
    }
}

/// Forward kinematics of one frame. Allocation-free (real-time path: used per frame by
/// the retargeter and by losses).
pub fn forward_kinematics(skel: &Skeleton, root: Vec3, local: &[Mat3; NUM_JOINTS]) -> FkFrame {
    let mut out = FkFrame::default();
    forward_kinematics_into(skel, root, local, &mut out);
    out
}

/// Forward kinematics of one frame into an existing [`FkFrame`] (allocation-free).
pub fn forward_kinematics_into(
    skel: &Skeleton,
    root: Vec3,
    local: &[Mat3; NUM_JOINTS],
    out: &mut FkFrame,
) {
    let offsets = skel.offsets();
    out.global[0] = local[0];
    out.positions[0] = root;
    for j in 1..NUM_JOINTS {
        // Invariant: every non-root joint has a parent with a smaller index.
        let p = PARENTS[j].unwrap_or_default();
        let gp = out.global[p];
        out.global[j] = gp * local[j];
        out.positions[j] = out.positions[p] + gp * offsets[j];
    }
}

/// Forward kinematics of a [`Pose`].
pub fn forward_kinematics_pose(skel: &Skeleton, pose: &Pose) -> FkFrame {
    forward_kinematics(skel, pose.root, &pose.local)
}

/// Forward kinematics of every frame of a motion (6D rotations decoded robustly).
pub fn forward_kinematics_motion(skel: &Skeleton, m: &Motion) -> Vec<FkFrame> {
    let mut out = Vec::with_capacity(m.num_frames());
    let mut pose = Pose::rest();
    for t in 0..m.num_frames() {
        pose.set_from_frame(m.frame(t));
        out.push(forward_kinematics(skel, pose.root, &pose.local));
    }
    out
}

/// Mean joint displacement per frame step (`len − 1` values, in the positions' units):
/// the "speed" curve whose local minima are the kinematic beats of AIST++ / Bailando's
/// beat-alignment score. Computed in f64 from the f32 positions. Shared by the BAS
/// (`evaluation`) and the kinematic beat finder (`corpus::accompany`).
pub fn mean_joint_speed(positions: &[[Vec3; NUM_JOINTS]]) -> Vec<f64> {
    let p64 = |v: Vec3| [f64::from(v.x), f64::from(v.y), f64::from(v.z)];
    positions
        .windows(2)
        .map(|w| {
            let s: f64 = w[0]
                .iter()
                .zip(&w[1])
                .map(|(&a, &b)| {
                    let (a, b) = (p64(a), p64(b));
                    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt()
                })
                .sum();
            s / NUM_JOINTS as f64
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // joint-indexed parallel arrays
mod tests {
    use super::*;
    use crate::rotation::mat3_from_axis_angle;
    use crate::skeleton::Joint;

    #[test]
    fn rest_pose_fk_is_the_cumulative_offsets() {
        let s = Skeleton::smpl_neutral();
        let root = Vec3::new(0.1, s.pelvis_height_m(), -0.2);
        let f = forward_kinematics(&s, root, &[Mat3::IDENTITY; NUM_JOINTS]);
        let rest = s.rest_positions();
        for j in 0..NUM_JOINTS {
            assert!((f.positions[j] - (rest[j] + root)).length() < 1e-6);
            assert_eq!(f.global[j], Mat3::IDENTITY);
        }
        // Hand-summed chain: pelvis → left hip → knee → ankle → foot.
        let o = s.offsets();
        let foot = root + o[1] + o[4] + o[7] + o[10];
        assert!((f.positions[Joint::LeftFoot.index()] - foot).length() < 1e-6);
    }

    #[test]
    fn raising_the_left_shoulder_moves_the_arm_up() {
        let s = Skeleton::smpl_neutral();
        let mut local = [Mat3::IDENTITY; NUM_JOINTS];
        // Rotate the left shoulder +90° about Z: the arm (+X) turns to +Y.
        local[Joint::LeftShoulder.index()] =
            mat3_from_axis_angle(Vec3::Z * std::f32::consts::FRAC_PI_2);
        let f = forward_kinematics(&s, Vec3::ZERO, &local);
        let sh = f.positions[Joint::LeftShoulder.index()];
        let wr = f.positions[Joint::LeftWrist.index()];
        let dir = (wr - sh).normalize();
        assert!(dir.dot(Vec3::Y) > 0.999, "{dir}");
        let len = (s.offset(Joint::LeftElbow) + s.offset(Joint::LeftWrist)).length();
        assert!(((wr - sh).length() - len).abs() < 1e-5);
        // The right arm did not move.
        let rest = s.rest_positions();
        assert!((f.positions[Joint::RightWrist.index()] - rest[21]).length() < 1e-6);
    }

    #[test]
    fn root_rotation_turns_the_whole_body() {
        let s = Skeleton::smpl_neutral();
        let mut local = [Mat3::IDENTITY; NUM_JOINTS];
        local[0] = Mat3::from_rotation_y(std::f32::consts::PI);
        let f = forward_kinematics(&s, Vec3::ZERO, &local);
        let rest = s.rest_positions();
        for j in 0..NUM_JOINTS {
            let expect = Vec3::new(-rest[j].x, rest[j].y, -rest[j].z);
            assert!((f.positions[j] - expect).length() < 1e-5);
        }
    }
}
