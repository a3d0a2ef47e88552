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
//!   (the generator learns from the unperturbed corpus);
//! - with pose perturbations on (`pose_augment`), with probability ½ each: a crouch (both
//!   hips flexed 20–100°, knees bent 30–130°, the pelvis lowered to match), arms raised
//!   (each shoulder 0–160° about the forward axis, up to ±45° about the others) and a
//!   spine bent forward or back (up to 25° at each of its three joints) — the poses of
//!   real dance the move library lacks.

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

/// Perturbs each window of `len` frames in `batch` independently (see the module docs);
/// `poses` adds the pose perturbations.
pub fn augment_windows<R: Rng>(batch: &mut [f32], len: usize, poses: bool, rng: &mut R) {
    for w in batch.chunks_exact_mut(len * FRAME_DIMS) {
        if rng.random_bool(0.5) {
            offset_joints(w, &random_offsets(rng));
        }
        if poses {
            let (offsets, drop_m) = random_pose(rng);
            offset_joints(w, &offsets);
            for f in w.chunks_exact_mut(FRAME_DIMS) {
                f[1] -= drop_m;
            }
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

/// SMPL joint indices the pose perturbations move.
const HIPS: [usize; 2] = [1, 2];
const KNEES: [usize; 2] = [4, 5];
const ANKLES: [usize; 2] = [7, 8];
const SPINE: [usize; 3] = [3, 6, 9];
const SHOULDERS: [(usize, f32); 2] = [(16, 1.0), (17, -1.0)];

/// Local rotations for a crouch, raised arms and a bent spine (each with probability ½),
/// and how far the crouch lowers the pelvis (m).
fn random_pose<R: Rng>(rng: &mut R) -> ([Mat3; NUM_JOINTS], f32) {
    let mut out = [Mat3::IDENTITY; NUM_JOINTS];
    let mut drop_m = 0.0;
    if rng.random_bool(0.5) {
        // The thigh flexes forward (−X), the shin folds back (+X), the foot levels.
        let hip = rng.random_range(20f32..100.0).to_radians();
        let knee = rng.random_range(30f32..130.0).to_radians();
        for (&h, (&k, &a)) in HIPS.iter().zip(KNEES.iter().zip(&ANKLES)) {
            out[h] = Mat3::from_rotation_x(-hip);
            out[k] = Mat3::from_rotation_x(knee);
            out[a] = Mat3::from_rotation_x(-(knee - hip).clamp(-0.6, 0.6));
        }
        // Thigh and shin ≈ 0.4 m each: the hip's height over the ankle.
        drop_m = 0.8 - 0.4 * (hip.cos() + (knee - hip).cos());
    }
    if rng.random_bool(0.5) {
        for &(j, side) in &SHOULDERS {
            let raise = rng.random_range(0f32..160.0).to_radians();
            let other = Mat3::from_axis_angle(
                random_unit(rng),
                rng.random_range(-45f32..45.0).to_radians(),
            );
            out[j] = Mat3::from_rotation_z(side * raise) * other;
        }
    }
    if rng.random_bool(0.5) {
        let bend = rng.random_range(-25f32..25.0).to_radians();
        for &j in &SPINE {
            out[j] = Mat3::from_rotation_x(bend);
        }
    }
    (out, drop_m)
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
pub fn augmented_copies<R: Rng>(
    clips: &[Motion],
    len: usize,
    poses: bool,
    rng: &mut R,
) -> Vec<Motion> {
    let len = len.max(1);
    clips
        .iter()
        .filter_map(|m| {
            let whole = m.num_frames() / len * len * FRAME_DIMS;
            let mut data = m.data()[..whole].to_vec();
            augment_windows(&mut data, len, poses, rng);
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
        let m = corpus::random_smooth_motion(3, 20).unwrap();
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

    #[test]
    fn pose_perturbations_crouch_raise_arms_and_keep_rotations_valid() {
        use rand::SeedableRng;
        let len = 10;
        let rest = Motion::rest(30.0, 200 * len, Vec3::new(0.0, 0.9, 0.0)).unwrap();
        let skel = Skeleton::smpl_neutral();
        let run = |poses: bool| {
            let mut data = rest.data().to_vec();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
            augment_windows(&mut data, len, poses, &mut rng);
            let m = Motion::new(30.0, data).unwrap();
            let fk = forward_kinematics_motion(&skel, &m);
            // Per window: pelvis height, and whether a hand is above the head.
            let windows: Vec<(f32, bool)> = fk
                .iter()
                .step_by(len)
                .map(|f| {
                    let hand = f.positions[22].y.max(f.positions[23].y);
                    (f.positions[0].y, hand > f.positions[15].y)
                })
                .collect();
            for f in m.data().chunks_exact(FRAME_DIMS) {
                for j in 0..NUM_JOINTS {
                    let r = mat3_from_6d(&f[3 + 6 * j..9 + 6 * j]);
                    assert!((r.determinant() - 1.0).abs() < 1e-4);
                }
            }
            windows
        };
        let plain = run(false);
        let posed = run(true);
        let mean = |w: &[(f32, bool)]| w.iter().map(|x| x.0).sum::<f32>() / w.len() as f32;
        let overhead = |w: &[(f32, bool)]| w.iter().filter(|x| x.1).count();
        assert!(
            mean(&posed) < mean(&plain) - 0.05,
            "{} {}",
            mean(&posed),
            mean(&plain)
        );
        // A lean can tip one T-pose hand over the head; raised arms do it far more often.
        assert!(
            overhead(&posed) >= overhead(&plain) + 30,
            "{} vs {}",
            overhead(&posed),
            overhead(&plain)
        );
    }
}
