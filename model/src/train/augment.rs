//! Data augmentation for motion training windows.
//!
//! The procedural corpus faces mostly one way, keeps the pelvis upright at one height and
//! uses each joint within its move library; real dancers face anywhere, crouch, lean and
//! reach. The tokenizer must encode both, so its training windows are perturbed:
//!
//! - a turn about the vertical axis by a uniform random angle (root orientation and root
//!   translation together; every other joint's rotation is local and unchanged): the same
//!   motion facing elsewhere;
//! - with probability ½ each, constant offsets for the window: a root height change, a
//!   pelvis lean about a random horizontal axis, and a small rotation of every joint about
//!   a random axis. These are not dance, they widen the poses the codes must cover
//!   (the generator learns from the unperturbed corpus).

use glam::{Mat3, Vec3};
use rand::Rng;
use retarget::motion::{Motion, FRAME_DIMS};
use retarget::rotation::{mat3_from_6d, mat3_to_6d};
use retarget::skeleton::NUM_JOINTS;

/// Turns frames (`n × 147`, row-major) by `angle_rad` about the world's vertical (Y) axis
/// through the origin.
pub fn rotate_about_vertical(frames: &mut [f32], angle_rad: f32) {
    let turn = Mat3::from_rotation_y(angle_rad);
    for f in frames.chunks_exact_mut(FRAME_DIMS) {
        let root = turn * Vec3::new(f[0], f[1], f[2]);
        f[..3].copy_from_slice(&root.to_array());
        let pelvis = turn * mat3_from_6d(&f[3..9]);
        f[3..9].copy_from_slice(&mat3_to_6d(&pelvis));
    }
}

/// Perturbs each window of `len` frames in `batch` independently (see the module docs).
pub fn augment_windows<R: Rng>(batch: &mut [f32], len: usize, rng: &mut R) {
    for w in batch.chunks_exact_mut(len * FRAME_DIMS) {
        if rng.random_bool(0.5) {
            offset_joints(w, &random_offsets(rng));
        }
        if rng.random_bool(0.5) {
            let dy = rng.random_range(-0.4f32..0.15);
            for f in w.chunks_exact_mut(FRAME_DIMS) {
                f[1] += dy;
            }
        }
        let angle = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
        rotate_about_vertical(w, angle);
    }
}

/// Random constant rotations: a lean of the pelvis (up to ~35°) and up to ~20° for
/// every other joint, about random axes.
fn random_offsets<R: Rng>(rng: &mut R) -> [Mat3; NUM_JOINTS] {
    let mut out = [Mat3::IDENTITY; NUM_JOINTS];
    for (j, m) in out.iter_mut().enumerate() {
        let axis = if j == 0 {
            let a = rng.random_range(0.0..std::f32::consts::TAU);
            Vec3::new(a.cos(), 0.0, a.sin())
        } else {
            random_unit(rng)
        };
        let max = if j == 0 { 0.6 } else { 0.35 };
        *m = Mat3::from_axis_angle(axis, rng.random_range(-max..max));
    }
    out
}

fn random_unit<R: Rng>(rng: &mut R) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let l = v.length();
        if l > 0.1 && l <= 1.0 {
            return v / l;
        }
    }
}

/// Applies `offsets`: the pelvis's in the world frame (a lean), the others locally.
fn offset_joints(frames: &mut [f32], offsets: &[Mat3; NUM_JOINTS]) {
    for f in frames.chunks_exact_mut(FRAME_DIMS) {
        for (j, o) in offsets.iter().enumerate() {
            let at = 3 + 6 * j;
            let r = mat3_from_6d(&f[at..at + 6]);
            let turned = if j == 0 { *o * r } else { r * *o };
            f[at..at + 6].copy_from_slice(&mat3_to_6d(&turned));
        }
    }
}

/// Augmented copies of `clips` (each clip in windows of `len` frames, each window
/// perturbed as in training): a sample of the training distribution, for normalisation
/// statistics that match what the network is fed.
pub fn augmented_copies<R: Rng>(clips: &[Motion], len: usize, rng: &mut R) -> Vec<Motion> {
    let len = len.max(1);
    clips
        .iter()
        .filter_map(|m| {
            let whole = m.num_frames() / len * len * FRAME_DIMS;
            let mut data = m.data()[..whole].to_vec();
            augment_windows(&mut data, len, rng);
            Motion::new(m.fps(), data).ok()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use retarget::fk::forward_kinematics_motion;
    use retarget::skeleton::Skeleton;

    #[test]
    fn a_turn_rotates_every_joint_position_about_the_vertical() {
        let m = crate::train::random_smooth_motion(3, 20).unwrap();
        let mut data = m.data().to_vec();
        rotate_about_vertical(&mut data, 1.1);
        let turned = Motion::new(m.fps(), data).unwrap();
        let skel = Skeleton::smpl_neutral();
        let turn = Mat3::from_rotation_y(1.1);
        let a = forward_kinematics_motion(&skel, &m);
        let b = forward_kinematics_motion(&skel, &turned);
        let worst = a
            .iter()
            .zip(&b)
            .flat_map(|(fa, fb)| fa.positions.iter().zip(&fb.positions))
            .map(|(pa, pb)| (turn * *pa - *pb).length())
            .fold(0f32, f32::max);
        assert!(worst < 1e-5, "turned FK off by {worst} m");
    }
}
