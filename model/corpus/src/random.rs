//! Smooth random motion through valid joint rotations, for tests, benchmarks and smoke
//! runs before a real corpus is available. It is not a dance corpus and no shipped model
//! is trained on it.

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use retarget::error::MotionError;
use retarget::motion::{Motion, Pose, FPS};
use retarget::rotation::mat3_from_axis_angle;
use retarget::skeleton::NUM_JOINTS;

/// Per-joint amplitude (radians) of the random rotation curves: large for hips,
/// shoulders and spine, small for hands and feet, so poses stay human-like.
fn joint_amplitude(j: usize) -> f32 {
    match j {
        0 => 0.35,               // pelvis (global orientation)
        1 | 2 => 0.6,            // hips
        4 | 5 => 0.7,            // knees
        7 | 8 | 10 | 11 => 0.25, // ankles, feet
        3 | 6 | 9 => 0.2,        // spine
        12 | 15 => 0.3,          // neck, head
        13 | 14 => 0.15,         // collars
        16 | 17 => 0.9,          // shoulders
        18 | 19 => 0.8,          // elbows
        20 | 21 => 0.4,          // wrists
        _ => 0.1,                // hands
    }
}

/// A `frames`-long 30 fps motion driven by a few shared rhythms: each joint rotation
/// (axis-angle components) and the root translation is a random mix of four sinusoids
/// (0.2–2 Hz), so the body moves in a coordinated, smooth, FK-valid way, as a dancer's
/// limbs follow a beat, yet every seed gives a different clip.
pub fn random_smooth_motion(seed: u64, frames: usize) -> Result<Motion, MotionError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    const RHYTHMS: usize = 4;
    let rhythms: Vec<(f32, f32)> = (0..RHYTHMS)
        .map(|_| {
            (
                0.2 + 1.8 * rng.random::<f32>(),
                std::f32::consts::TAU * rng.random::<f32>(),
            )
        })
        .collect();
    // Mixing weights per joint (the root translation last), axis component and rhythm.
    let mut mix = vec![[[0f32; RHYTHMS]; 3]; NUM_JOINTS + 1];
    for (j, joint) in mix.iter_mut().enumerate() {
        let amp = if j == NUM_JOINTS {
            0.3 // root translation, metres
        } else {
            joint_amplitude(j)
        };
        for axis in joint.iter_mut() {
            for w in axis.iter_mut() {
                *w = amp * (2.0 * rng.random::<f32>() - 1.0) * 1.5 / RHYTHMS as f32;
            }
        }
    }
    let height = 0.9 + 0.05 * rng.random::<f32>();
    let eval = |m: &[[f32; RHYTHMS]; 3], t: f32| {
        let s: Vec<f32> = rhythms
            .iter()
            .map(|(f, p)| (std::f32::consts::TAU * f * t + p).sin())
            .collect();
        let mut v = [0f32; 3];
        for (k, axis) in m.iter().enumerate() {
            v[k] = axis.iter().zip(&s).map(|(w, s)| w * s).sum();
        }
        Vec3::from_array(v)
    };
    let poses: Vec<Pose> = (0..frames)
        .map(|i| {
            let t = i as f32 / FPS;
            let mut pose = Pose::rest();
            for (local, m) in pose.local.iter_mut().zip(&mix) {
                *local = mat3_from_axis_angle(eval(m, t));
            }
            let r = eval(&mix[NUM_JOINTS], t);
            pose.root = Vec3::new(r.x, height + 0.1 * r.y, r.z);
            pose
        })
        .collect();
    Motion::from_poses(FPS, &poses)
}
