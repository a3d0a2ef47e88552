//! Data augmentation for motion training windows.
//!
//! The procedural corpus faces mostly one way and stays near the origin; real clips face
//! anywhere. Turning each training window about the vertical axis by a random angle
//! (root orientation and root translation together; every other joint's rotation is
//! local and unchanged) makes the tokenizer's codes cover every facing direction, with
//! no change to the motion itself.

use glam::{Mat3, Vec3};
use rand::Rng;
use retarget::motion::{Motion, FRAME_DIMS};
use retarget::rotation::{mat3_from_6d, mat3_to_6d};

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

/// Turns each of `windows` consecutive windows of `len` frames in `batch` by its own
/// uniformly random angle.
pub fn random_turns<R: Rng>(batch: &mut [f32], len: usize, rng: &mut R) {
    for w in batch.chunks_exact_mut(len * FRAME_DIMS) {
        let angle = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
        rotate_about_vertical(w, angle);
    }
}

/// Copies of `clips`, each turned by a random angle: a sample of the augmented training
/// distribution (for normalisation statistics that match what the network is fed).
pub fn turned_copies<R: Rng>(clips: &[Motion], rng: &mut R) -> Vec<Motion> {
    clips
        .iter()
        .filter_map(|m| {
            let mut data = m.data().to_vec();
            rotate_about_vertical(
                &mut data,
                rng.random_range(-std::f32::consts::PI..std::f32::consts::PI),
            );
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
