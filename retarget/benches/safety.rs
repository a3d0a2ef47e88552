//! Per-frame cost of the body-safety stage on humanoid20 (20 servos, 174 link pairs):
//! self-collision on a safe pose (the common case: measure only) and on a colliding one
//! (measure + correct), balance on a dancing sequence (a bouncing, swaying crouch whose
//! ankles are a few degrees off flat, so every frame runs the leg IK), and the whole
//! stage. Contract: self-collision ≤ 50 µs, balance ≤ 1 ms a frame on one core.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use retarget::balance::{Balance, BalanceConfig};
use retarget::collision::SelfCollision;
use retarget::rig::Rig;
use retarget::safety::{BodySafety, SafetyConfig};

fn rig() -> Rig {
    // Invariant: the shipped rig is valid (pinned by the tests).
    Rig::open("humanoid20").expect("humanoid20 loads")
}

/// A bouncing, swaying crouch at 2 Hz, ankles 3° off flat, arms waving.
fn dance(rig: &Rig, frames: usize) -> Vec<Vec<f32>> {
    let idx = |n: &str| rig.servo_by_name(n).map(|(i, _)| i).expect("servo");
    let stand = rig.pose_deg("stand").expect("stand pose").to_vec();
    (0..frames)
        .map(|t| {
            let ph = t as f32 / 30.0 * 2.0 * std::f32::consts::PI * 2.0;
            let mut p = stand.clone();
            let bounce = 10.0 + 8.0 * ph.sin();
            for side in ["left", "right"] {
                p[idx(&format!("{side}_hip_pitch"))] = bounce;
                p[idx(&format!("{side}_knee"))] = 2.0 * bounce;
                p[idx(&format!("{side}_ankle_pitch"))] = bounce - 3.0;
                p[idx(&format!("{side}_hip_roll"))] = 4.0 * (0.5 * ph).sin();
                p[idx(&format!("{side}_shoulder_roll"))] = -40.0 + 30.0 * ph.cos();
            }
            p
        })
        .collect()
}

fn bench_safety(c: &mut Criterion) {
    let rig = rig();
    let mut col = SelfCollision::new(&rig).expect("body");
    let safe = rig.pose_deg("stand").expect("stand pose").to_vec();
    let mut folded = safe.clone();
    let idx = |n: &str| rig.servo_by_name(n).map(|(i, _)| i).expect("servo");
    folded[idx("left_shoulder_roll")] = 0.0;
    folded[idx("left_shoulder_pitch")] = 90.0;
    folded[idx("left_elbow")] = 140.0;
    let mut buf = safe.clone();
    c.bench_function("self_collision_frame_humanoid20_safe_pose", |b| {
        b.iter(|| {
            buf.copy_from_slice(&safe);
            black_box(col.apply(black_box(&mut buf)))
        })
    });
    c.bench_function("self_collision_frame_humanoid20_arm_through_trunk", |b| {
        b.iter(|| {
            buf.copy_from_slice(&folded);
            black_box(col.apply(black_box(&mut buf)))
        })
    });
    let poses = dance(&rig, 120);
    let mut bal = Balance::new(&rig, BalanceConfig::default()).expect("body");
    let mut t = 0usize;
    c.bench_function("balance_frame_humanoid20_dancing_crouch", |b| {
        b.iter(|| {
            t = (t + 1) % poses.len();
            buf.copy_from_slice(&poses[t]);
            black_box(bal.apply(black_box(&mut buf)))
        })
    });
    // The output loop's per-tick ankle damping (one FK of the commanded pose).
    let mut damping = retarget::stabilizer::GyroDamping::for_rig(&rig).expect("a gyro");
    let mut offsets = vec![0.0f32; rig.servos.len()];
    let w = glam::Vec3::new(0.3, 0.0, -0.2);
    c.bench_function("gyro_damping_tick_humanoid20_dancing_crouch", |b| {
        b.iter(|| {
            t = (t + 1) % poses.len();
            damping.offsets_deg(black_box(&poses[t]), black_box(w), &mut offsets);
            black_box(offsets[0])
        })
    });
    let mut stage = BodySafety::new(&rig, SafetyConfig::default()).expect("body");
    c.bench_function("body_safety_frame_humanoid20_dancing_crouch", |b| {
        b.iter(|| {
            t = (t + 1) % poses.len();
            buf.copy_from_slice(&poses[t]);
            black_box(stage.apply(black_box(&mut buf)))
        })
    });
}

criterion_group!(benches, bench_safety);
criterion_main!(benches);
