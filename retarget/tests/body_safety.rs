//! The body-safety stage: self-collision (capsule distances, the nearest safe pose) and
//! balance (flat soles, COM and ZMP inside the support polygon, safe stand).

use retarget::balance::{Balance, BalanceConfig};
use retarget::collision::{SelfCollision, CLEARANCE_M};
use retarget::rig::Rig;
use retarget::safety::{BodySafety, SafetyConfig};

fn humanoid() -> Rig {
    Rig::open("humanoid20").unwrap()
}

fn servo(rig: &Rig, name: &str) -> usize {
    rig.servo_by_name(name).unwrap().0
}

fn stand(rig: &Rig) -> Vec<f32> {
    rig.pose_deg("stand").unwrap().to_vec()
}

fn in_limits(rig: &Rig, pose: &[f32]) -> bool {
    rig.servos
        .iter()
        .zip(pose)
        .all(|(s, d)| d.is_finite() && *d >= s.min_deg && *d <= s.max_deg)
}

/// A deterministic pseudo-random pose inside the limits.
fn random_pose(rig: &Rig, seed: u64) -> Vec<f32> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    rig.servos
        .iter()
        .map(|s| {
            x ^= x >> 33;
            x = x.wrapping_mul(0xff51afd7ed558ccd);
            x ^= x >> 29;
            let u = (x >> 11) as f64 / (1u64 << 53) as f64;
            s.min_deg + (s.max_deg - s.min_deg) * u as f32
        })
        .collect()
}

#[test]
fn an_arm_folded_through_the_trunk_is_pushed_out_to_the_clearance() {
    let rig = humanoid();
    let mut c = SelfCollision::new(&rig).unwrap();
    let mut pose = stand(&rig);
    // The left arm swung forward and the forearm folded back across the chest.
    pose[servo(&rig, "left_shoulder_roll")] = 0.0;
    pose[servo(&rig, "left_shoulder_pitch")] = 90.0;
    pose[servo(&rig, "left_elbow")] = 140.0;
    let (before, pair) = c.min_distance(&pose);
    assert!(before < -0.01, "the test pose must collide: {before}");
    let forearm = servo(&rig, "left_elbow") + 1;
    assert_eq!(pair, Some((0, forearm)), "the forearm is in the trunk");
    let original = pose.clone();
    let r = c.apply(&mut pose);
    assert!(r.corrected && r.min_distance_before_m < -0.01, "{r:?}");
    let (after, _) = c.min_distance(&pose);
    assert!(after >= CLEARANCE_M, "{after} m after correction ({r:?})");
    assert!((r.min_distance_m - after).abs() < 1e-6);
    assert!(in_limits(&rig, &pose), "{pose:?}");
    // The joints nearest the contacts fix them: the other arm and the legs stay.
    for (i, (a, b)) in pose.iter().zip(&original).enumerate() {
        let name = &rig.servos[i].name;
        if name.starts_with("right_")
            || name.contains("hip")
            || name.contains("knee")
            || name.contains("ankle")
        {
            assert_eq!(a, b, "servo {name} moved");
        }
    }
    // Near the nearest safe pose: the change is a fraction of the fold, not a reset.
    assert!(r.moved_deg > 0.5 && r.moved_deg < 60.0, "{}", r.moved_deg);
}

#[test]
fn a_safe_pose_is_left_bit_identical() {
    let rig = humanoid();
    let mut c = SelfCollision::new(&rig).unwrap();
    for pose in [
        stand(&rig),
        rig.rest_pose_deg(),
        rig.pose_deg("arms_up").unwrap().to_vec(),
    ] {
        let (d, _) = c.min_distance(&pose);
        assert!(d >= CLEARANCE_M, "{d}");
        let mut p = pose.clone();
        let r = c.apply(&mut p);
        assert!(!r.corrected);
        assert_eq!(
            p.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            pose.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
}

#[test]
fn corrections_respect_the_joint_limits_and_reach_the_clearance() {
    for name in ["humanoid20", "puppet"] {
        let rig = Rig::open(name).unwrap();
        let mut c = SelfCollision::new(&rig).unwrap();
        let mut corrected = 0;
        for seed in 0..300 {
            let mut pose = random_pose(&rig, seed);
            let r = c.apply(&mut pose);
            assert!(in_limits(&rig, &pose), "{name} seed {seed}: {pose:?}");
            if r.corrected {
                corrected += 1;
                let (d, _) = c.min_distance(&pose);
                assert!(d >= CLEARANCE_M, "{name} seed {seed}: {d} ({r:?})");
            }
        }
        // Random poses of the humanoid collide often: the correction is exercised.
        if name == "humanoid20" {
            assert!(corrected > 10, "{name}: only {corrected} of 300 collided");
        }
    }
}

/// Runs a fresh balance stage standing (the `stand` pose) for a second, then `frames`
/// copies of `pose`, the dance moving there over one second; the last report. The plan
/// alone: without the legs' pre-load against servo sag and at the dance's full leg
/// amplitude (each has its own test below).
fn hold(rig: &Rig, pose: &[f32], frames: usize) -> (Vec<f32>, retarget::balance::BalanceReport) {
    hold_with(rig, pose, frames, false)
}

fn hold_with(
    rig: &Rig,
    pose: &[f32],
    frames: usize,
    sag_compensation: bool,
) -> (Vec<f32>, retarget::balance::BalanceReport) {
    let cfg = BalanceConfig {
        sag_compensation,
        leg_amplitude: 1.0,
        ..BalanceConfig::default()
    };
    let mut b = Balance::new(rig, cfg).unwrap();
    let start = stand(rig);
    let mut out = pose.to_vec();
    let mut last = Default::default();
    for t in 0..60 + frames {
        let w = ((t as f32 - 30.0) / 30.0).clamp(0.0, 1.0);
        for ((o, a), b) in out.iter_mut().zip(&start).zip(pose) {
            *o = a + w * (b - a);
        }
        last = b.apply(&mut out);
    }
    (out, last)
}

#[test]
fn a_crouch_with_its_ankles_off_flat_gets_flat_soles() {
    let rig = humanoid();
    let mut pose = stand(&rig);
    // The first crouch: hips and knees bent, the ankles ~3° off flat (flat is
    // ankle pitch = knee − hip pitch on this rig).
    for side in ["left", "right"] {
        pose[servo(&rig, &format!("{side}_hip_pitch"))] = 25.0;
        pose[servo(&rig, &format!("{side}_knee"))] = 50.0;
        pose[servo(&rig, &format!("{side}_ankle_pitch"))] = 22.0;
        pose[servo(&rig, &format!("{side}_ankle_roll"))] = 2.0;
    }
    let (out, r) = hold(&rig, &pose, 10);
    assert!(r.active && r.intervened, "{r:?}");
    assert_eq!(r.support_mask, 0b11, "both feet carry weight");
    assert!(r.sole_tilt_deg < 0.5, "{r:?}");
    assert!(r.sole_height_m < 1e-3, "{r:?}");
    assert!(r.margin_m >= 0.01, "{r:?}");
    assert!(!r.safe_stand);
    assert!(in_limits(&rig, &out));
    // Hips and knees keep the crouch: the change is small.
    assert!(r.leg_deg_moved < 3.0, "{r:?}");
    // The arms and head are never touched.
    for i in 0..8 {
        assert_eq!(out[i], pose[i]);
    }
}

#[test]
fn a_lean_with_the_com_outside_is_brought_inside_with_the_margin() {
    let rig = humanoid();
    let mut pose = stand(&rig);
    // Both arms straight forward and the trunk leaning over the toes: the straight legs
    // swung back 8° (the feet behind the trunk), the ankles keeping the soles flat —
    // the COM short of the margin at the toes.
    for side in ["left", "right"] {
        pose[servo(&rig, &format!("{side}_shoulder_roll"))] = 0.0;
        pose[servo(&rig, &format!("{side}_shoulder_pitch"))] = 90.0;
        pose[servo(&rig, &format!("{side}_elbow"))] = 0.0;
        pose[servo(&rig, &format!("{side}_hip_pitch"))] = -8.0;
        pose[servo(&rig, &format!("{side}_knee"))] = 0.0;
        pose[servo(&rig, &format!("{side}_ankle_pitch"))] = 8.0;
    }
    let cfg = BalanceConfig {
        leg_amplitude: 1.0,
        ..BalanceConfig::default()
    };
    let mut b = Balance::new(&rig, cfg).unwrap();
    let mut out = pose.clone();
    let first = b.apply(&mut out);
    assert!(
        first.margin_before_m < 0.01,
        "the test pose must need balance: {first:?}"
    );
    let (out, r) = hold(&rig, &pose, 60);
    assert!(r.margin_m >= 0.01, "{r:?}");
    assert!(r.com_margin_m >= 0.01 && r.zmp_margin_m >= 0.01, "{r:?}");
    assert!(r.sole_tilt_deg < 0.5 && !r.safe_stand, "{r:?}");
    assert!(in_limits(&rig, &out));
}

#[test]
fn a_foot_lifted_before_the_weight_is_over_the_other_stays_down() {
    let rig = humanoid();
    let mut pose = stand(&rig);
    // The left foot lifted 3 cm with the trunk still between the feet: standing on the
    // right foot alone would put the COM outside it, so the left keeps carrying weight.
    pose[servo(&rig, "left_hip_pitch")] = 25.0;
    pose[servo(&rig, "left_knee")] = 45.0;
    pose[servo(&rig, "left_ankle_pitch")] = 20.0;
    let (out, r) = hold(&rig, &pose, 60);
    assert_eq!(r.support_mask, 0b11, "{r:?}");
    assert!(r.sole_tilt_deg < 0.5 && r.sole_height_m < 1e-3, "{r:?}");
    assert!(r.margin_m >= 0.01 && !r.safe_stand, "{r:?}");
    assert!(r.intervened && in_limits(&rig, &out));
}

#[test]
fn an_impossible_pose_asks_for_the_safe_stand() {
    let rig = humanoid();
    let mut pose = stand(&rig);
    // Both legs swung forward nearly horizontal: no ankle can make a sole flat.
    for side in ["left", "right"] {
        pose[servo(&rig, &format!("{side}_hip_pitch"))] = 100.0;
        pose[servo(&rig, &format!("{side}_knee"))] = 0.0;
        pose[servo(&rig, &format!("{side}_ankle_pitch"))] = 0.0;
    }
    let (_, r) = hold(&rig, &pose, 3);
    assert!(r.safe_stand, "{r:?}");
    // The stage then goes to the stand pose and stays there.
    let mut s = BodySafety::new(&rig, SafetyConfig::default()).unwrap();
    let target = stand(&rig);
    let mut out = pose.clone();
    for _ in 0..200 {
        out.copy_from_slice(&pose);
        let f = s.apply(&mut out);
        assert!(in_limits(&rig, &out));
        assert!(f.safe_stand);
    }
    for (o, t) in out.iter().zip(&target) {
        assert!((o - t).abs() < 0.05, "{out:?}");
    }
    assert_eq!(s.stats().safe_stand_from, Some(0));
}

#[test]
fn a_faulted_servo_sends_a_standing_rig_to_the_safe_stand_but_not_a_puppet() {
    let rig = humanoid();
    let mut s = BodySafety::new(&rig, SafetyConfig::default()).unwrap();
    let mut p = stand(&rig);
    assert!(!s.apply(&mut p).safe_stand);
    s.servo_faulted();
    assert!(s.apply(&mut p).safe_stand);
    let puppet = Rig::open("puppet").unwrap();
    let mut s = BodySafety::new(&puppet, SafetyConfig::default()).unwrap();
    s.servo_faulted();
    let mut p = puppet.rest_pose_deg();
    assert!(!s.apply(&mut p).safe_stand);
}

#[test]
fn a_mounted_rig_is_never_balanced() {
    let rig = Rig::open("puppet").unwrap();
    let mut b = Balance::new(&rig, BalanceConfig::default()).unwrap();
    assert!(!b.is_active());
    for seed in 0..50 {
        let pose = random_pose(&rig, seed);
        let mut out = pose.clone();
        let r = b.apply(&mut out);
        assert!(!r.active && !r.intervened);
        assert_eq!(out, pose);
    }
    let s = BodySafety::new(&rig, SafetyConfig::default()).unwrap();
    assert!(!s.balances() && s.checks_collisions());
}

#[test]
fn the_stand_pose_is_balanced_as_it_is() {
    let rig = humanoid();
    let pose = stand(&rig);
    let (out, r) = hold(&rig, &pose, 5);
    assert!(r.margin_m >= 0.01 && r.sole_tilt_deg < 0.5, "{r:?}");
    // Its soles are flat already: balance changes it by hundredths of a degree at most.
    let moved: f32 = out
        .iter()
        .zip(&pose)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(moved < 0.1, "{moved}");
}

/// Horizontal offset of the right foot link from the left (x, z) in the left foot's own
/// heading frame, and their relative yaw (degrees), at `pose`: what friction keeps while
/// both feet are down (the trunk may turn over them).
fn stance_of(rig: &Rig, pose: &[f32]) -> (glam::Vec2, f32) {
    let kin = retarget::mapping::RigKinematics::new(rig);
    let n = rig.servos.len() + 1;
    let (mut rot, mut pos) = (vec![glam::Mat3::IDENTITY; n], vec![glam::Vec3::ZERO; n]);
    kin.link_poses(
        glam::Mat3::IDENTITY,
        glam::Vec3::ZERO,
        pose,
        &mut rot,
        &mut pos,
    );
    let (l, r) = (
        servo(rig, "left_ankle_roll") + 1,
        servo(rig, "right_ankle_roll") + 1,
    );
    let yaw = |m: glam::Mat3| {
        let f = m * glam::Vec3::Z;
        f.x.atan2(f.z)
    };
    let d = glam::Mat3::from_rotation_y(yaw(rot[l])).transpose() * (pos[r] - pos[l]);
    (
        glam::Vec2::new(d.x, d.z),
        (yaw(rot[r]) - yaw(rot[l])).to_degrees(),
    )
}

#[test]
fn two_planted_feet_keep_their_stance_whatever_the_dance_asks() {
    // The dance spreads the legs 6° (hip rolls out, ankle rolls back: soles flat, but
    // 6 cm further apart) and turns one foot in: with both feet on the floor that is a
    // slide friction forbids. Balance keeps the rest pose's stance; the trunk moves.
    let rig = humanoid();
    let (rest_d, rest_yaw) = stance_of(&rig, &rig.rest_pose_deg());
    let mut pose = stand(&rig);
    pose[servo(&rig, "left_hip_roll")] = 6.0;
    pose[servo(&rig, "left_ankle_roll")] = -6.0;
    pose[servo(&rig, "right_hip_roll")] = 6.0;
    pose[servo(&rig, "right_ankle_roll")] = -6.0;
    pose[servo(&rig, "right_hip_yaw")] = 8.0;
    let (asked_d, _) = stance_of(&rig, &pose);
    assert!(
        (asked_d - rest_d).length() > 0.02,
        "the test pose must move the feet apart: {asked_d} vs {rest_d}"
    );
    let (out, r) = hold(&rig, &pose, 10);
    assert_eq!(r.support_mask, 0b11, "{r:?}");
    let (d, yaw) = stance_of(&rig, &out);
    assert!(
        (d - rest_d).length() < 1e-3,
        "stance {d} m, at rest {rest_d} m"
    );
    assert!(
        (yaw - rest_yaw).abs() < 0.2,
        "relative yaw {yaw}°, at rest {rest_yaw}°"
    );
    assert!(r.sole_tilt_deg < 0.5 && !r.safe_stand, "{r:?}");
    assert!(in_limits(&rig, &out));
}

#[test]
fn the_support_legs_are_preloaded_against_sag_and_nothing_else_is() {
    // A crouch: the knees carry the trunk's weight, so their servos would sag deeper; the commands lead the plan by the loop's deflection, at
    // most its saturation angle (3.9° at the assumed gain), on leg joints only.
    let rig = humanoid();
    let mut pose = stand(&rig);
    for side in ["left", "right"] {
        pose[servo(&rig, &format!("{side}_hip_pitch"))] = 15.0;
        pose[servo(&rig, &format!("{side}_knee"))] = 30.0;
        pose[servo(&rig, &format!("{side}_ankle_pitch"))] = 15.0;
    }
    let (plan, _) = hold_with(&rig, &pose, 10, false);
    let (cmd, r) = hold_with(&rig, &pose, 10, true);
    assert!(!r.safe_stand, "{r:?}");
    let sat = retarget::Actuator::saturation_rad(retarget::body::POSITION_P_GAIN).to_degrees();
    for i in 0..8 {
        assert_eq!(cmd[i], plan[i], "servo {i} is not a leg joint");
    }
    let mut largest = 0.0f32;
    for i in 8..rig.servos.len() {
        let d = (cmd[i] - plan[i]).abs();
        assert!(
            d <= sat + 1e-3,
            "servo {i}: {d}° beyond the saturation {sat}°"
        );
        largest = largest.max(d);
    }
    assert!(
        largest > 0.3,
        "a crouch loads the legs: largest pre-load {largest}°"
    );
    // The knees are loaded to bend deeper: their command is shallower than the plan.
    let knee = servo(&rig, "left_knee");
    assert!(
        cmd[knee] < plan[knee],
        "knee {} vs plan {}",
        cmd[knee],
        plan[knee]
    );
    assert!(in_limits(&rig, &cmd));
}

#[test]
fn a_standing_rig_dances_half_its_legs_motion_and_all_of_its_arms() {
    // Balance of a pose at the default leg amplitude is balance of the pose with its legs
    // half-way to rest (all zeros: straight legs, as the retargeted dance's legs are
    // measured) at full amplitude; the arms and head keep the dance's angles.
    let rig = humanoid();
    let rest = rig.rest_pose_in_limits_deg();
    let cfg = BalanceConfig::default();
    assert_eq!(cfg.leg_amplitude, 0.5);
    let full = BalanceConfig {
        leg_amplitude: 1.0,
        ..cfg
    };
    let (mut half_b, mut full_b) = (
        Balance::new(&rig, cfg).unwrap(),
        Balance::new(&rig, full).unwrap(),
    );
    let legs: Vec<usize> = half_b.leg_servos().collect();
    assert_eq!(legs.len(), 12);
    let mut moved_legs = 0.0f32;
    for k in 0..90 {
        // A slow crouch-and-sway with the arms swinging.
        let w = (k as f32 / 30.0).min(1.0);
        let mut pose = stand(&rig);
        for side in ["left", "right"] {
            pose[servo(&rig, &format!("{side}_hip_pitch"))] += 20.0 * w;
            pose[servo(&rig, &format!("{side}_knee"))] += 40.0 * w;
            pose[servo(&rig, &format!("{side}_ankle_pitch"))] += 20.0 * w;
            pose[servo(&rig, &format!("{side}_hip_roll"))] += 4.0 * w * (k as f32 / 9.0).sin();
            pose[servo(&rig, &format!("{side}_shoulder_pitch"))] =
                60.0 * w * (k as f32 / 7.0).sin();
        }
        let mut halved = pose.clone();
        for &j in &legs {
            halved[j] = rest[j] + 0.5 * (pose[j] - rest[j]);
        }
        let (mut a, mut b) = (pose.clone(), halved.clone());
        let ra = half_b.apply(&mut a);
        let rb = full_b.apply(&mut b);
        assert_eq!(ra, rb, "frame {k}");
        assert!(!ra.safe_stand && ra.margin_m >= 0.01, "frame {k}: {ra:?}");
        for (j, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!(
                (x - y).abs() < 1e-4,
                "frame {k}, servo {j}: {x} against {y}"
            );
        }
        for j in (0..rig.servos.len()).filter(|j| !legs.contains(j)) {
            assert_eq!(a[j], pose[j], "servo {j} is not a leg's");
        }
        moved_legs = moved_legs.max((a[legs[3]] - pose[legs[3]]).abs());
    }
    // The legs really were halved (the knee's crouch is 40° in the dance).
    assert!(moved_legs > 15.0, "{moved_legs}");
}
