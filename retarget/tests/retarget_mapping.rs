//! Retargeting onto the shipped rigs: rest pose, raised/lowered arms, a moving clip's
//! fidelity (limb-direction error from the rig's own FK).

use glam::{Mat3, Vec3};
use retarget::mapping::{limb_direction_error_deg, Retargeter};
use retarget::rig::{Limb, Rig};
use retarget::{Joint, Motion, Pose, Skeleton};
use std::path::PathBuf;

fn rig(name: &str) -> Rig {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../configs/rigs")
        .join(name);
    Rig::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

fn angle_of(rig: &Rig, out: &[f32], servo: &str) -> f32 {
    out[rig.servo_by_name(servo).unwrap().0]
}

fn retarget_pose(rig: &Rig, pose: &Pose) -> Vec<f32> {
    let mut r = Retargeter::try_new(rig, &Skeleton::smpl_neutral()).unwrap();
    let mut out = vec![f32::NAN; rig.servos.len()];
    r.frame_deg(pose, &mut out);
    out
}

#[test]
fn rest_pose_maps_to_servo_zero_on_both_rigs() {
    for name in ["humanoid20.toml", "puppet.toml"] {
        let rig = rig(name);
        let out = retarget_pose(&rig, &Pose::rest());
        for (s, v) in rig.servos.iter().zip(&out) {
            assert!(v.abs() < 1e-3, "{name}: {} = {v}", s.name);
        }
        // And through the limits over a clip.
        let m = Motion::rest(30.0, 10, Vec3::new(0.0, 0.95, 0.0)).unwrap();
        let a = Retargeter::new(&rig, &Skeleton::smpl_neutral()).motion_deg(&m);
        assert!(
            a.data.iter().all(|v| v.abs() < 1e-3),
            "{name}: {:?}",
            &a.data[..9]
        );
    }
}

fn arm_pose(left_deg: f32, right_deg: f32) -> Pose {
    let mut p = Pose::rest();
    // From the T-pose, rotate each upper arm in the frontal plane: +90 = straight up.
    p.local[Joint::LeftShoulder.index()] = Mat3::from_rotation_z(left_deg.to_radians());
    p.local[Joint::RightShoulder.index()] = Mat3::from_rotation_z(-right_deg.to_radians());
    p
}

#[test]
fn arm_raised_sideways_90_gives_shoulder_roll_90() {
    for name in ["humanoid20.toml", "puppet.toml"] {
        let rig = rig(name);
        let out = retarget_pose(&rig, &arm_pose(90.0, 90.0));
        let (l, r) = (
            angle_of(&rig, &out, "left_shoulder_roll"),
            angle_of(&rig, &out, "right_shoulder_roll"),
        );
        assert!((l - 90.0).abs() < 3.0, "{name}: left roll {l}");
        assert!((r - 90.0).abs() < 3.0, "{name}: right roll {r}");
        assert!(angle_of(&rig, &out, "left_shoulder_pitch").abs() < 3.0);
        assert!(angle_of(&rig, &out, "left_elbow").abs() < 3.0);
    }
}

#[test]
fn arm_down_at_the_side_gives_shoulder_roll_minus_90() {
    let rig = rig("humanoid20.toml");
    let out = retarget_pose(&rig, &arm_pose(-90.0, -90.0));
    let l = angle_of(&rig, &out, "left_shoulder_roll");
    let r = angle_of(&rig, &out, "right_shoulder_roll");
    assert!((l + 90.0).abs() < 3.0, "left roll {l}");
    assert!((r + 90.0).abs() < 3.0, "right roll {r}");
    // Held for a second through the limit filter: settles at the same angle.
    let m = Motion::from_poses(30.0, &vec![arm_pose(-90.0, -90.0); 30]).unwrap();
    let a = Retargeter::new(&rig, &Skeleton::smpl_neutral()).motion_deg(&m);
    let last = a.frame(a.num_frames() - 1);
    assert!((angle_of(&rig, last, "left_shoulder_roll") + 90.0).abs() < 3.0);
}

#[test]
fn forward_arm_swing_and_knee_bend_drive_pitch_and_knee() {
    let rig = rig("humanoid20.toml");
    let mut p = arm_pose(-90.0, -90.0);
    // Left arm hanging, then swung 45 deg forward (about the lateral axis).
    p.local[Joint::LeftShoulder.index()] =
        Mat3::from_rotation_x(-45f32.to_radians()) * Mat3::from_rotation_z(-90f32.to_radians());
    // Left knee flexed 60 deg (shin swings back).
    p.local[Joint::LeftKnee.index()] = Mat3::from_rotation_x(60f32.to_radians());
    let out = retarget_pose(&rig, &p);
    let pitch = angle_of(&rig, &out, "left_shoulder_pitch");
    assert!((pitch - 45.0).abs() < 3.0, "pitch {pitch}");
    let knee = angle_of(&rig, &out, "left_knee");
    assert!((knee - 60.0).abs() < 3.0, "knee {knee}");
}

/// A smooth synthetic dance: arms swinging and raising, knees bending, torso twisting.
fn dance_clip(frames: usize) -> Motion {
    let poses: Vec<Pose> = (0..frames)
        .map(|t| {
            let s = t as f32 / 30.0;
            let w = std::f32::consts::TAU * 0.5;
            let mut p = Pose::rest();
            p.root = Vec3::new(0.0, 0.9, 0.0);
            p.local[Joint::LeftShoulder.index()] = Mat3::from_rotation_x(0.6 * (w * s).sin())
                * Mat3::from_rotation_z(-0.8 + 0.9 * (w * s).cos());
            p.local[Joint::RightShoulder.index()] = Mat3::from_rotation_y(0.4 * (w * s).sin())
                * Mat3::from_rotation_z(0.6 - 0.7 * (w * s * 0.7).sin());
            p.local[Joint::LeftElbow.index()] = Mat3::from_rotation_y(-0.8 - 0.5 * (w * s).sin());
            p.local[Joint::RightElbow.index()] = Mat3::from_rotation_y(0.6 + 0.4 * (w * s).cos());
            p.local[Joint::LeftHip.index()] = Mat3::from_rotation_x(-0.4 * (w * s).sin().max(0.0));
            p.local[Joint::LeftKnee.index()] = Mat3::from_rotation_x(0.8 * (w * s).sin().max(0.0));
            p.local[Joint::RightHip.index()] = Mat3::from_rotation_z(-0.2 * (w * s).cos());
            p.local[Joint::Spine1.index()] = Mat3::from_rotation_y(0.3 * (w * s * 0.5).sin());
            p.local[Joint::Neck.index()] = Mat3::from_rotation_x(0.2 * (w * s).sin());
            p
        })
        .collect();
    Motion::from_poses(30.0, &poses).unwrap()
}

#[test]
fn dance_clip_limb_direction_error_is_small_on_humanoid20() {
    let rig = rig("humanoid20.toml");
    let m = dance_clip(150);
    let mut r = Retargeter::new(&rig, &Skeleton::smpl_neutral());
    let a = r.motion_deg(&m);
    let per = r.limb_direction_errors(&m, &a);
    let mean = limb_direction_error_deg(&rig, &m, &a);
    eprintln!("humanoid20 limb-direction error: mean {mean:.2} deg; per limb {per:?}");
    assert!(mean < 10.0, "mean {mean}");
    // Upper arms and thighs have full 2-DoF pointing: they should be close.
    for (limb, e) in &per {
        if matches!(
            limb,
            Limb::LeftUpperArm | Limb::RightUpperArm | Limb::LeftThigh | Limb::RightThigh
        ) {
            assert!(*e < 6.0, "{limb:?}: {e}");
        }
    }
    // Without limits (raw mapping, no lag) the reachable limbs match almost exactly.
    let mut raw = a.clone();
    let mut rr = Retargeter::new(&rig, &Skeleton::smpl_neutral());
    for t in 0..m.num_frames() {
        let n = a.names.len();
        rr.frame_deg(&m.pose(t), &mut raw.data[t * n..(t + 1) * n]);
    }
    let per_raw = r.limb_direction_errors(&m, &raw);
    let mean_raw = limb_direction_error_deg(&rig, &m, &raw);
    eprintln!("raw mapping: mean {mean_raw:.2} deg; per limb {per_raw:?}");
    for (limb, e) in &per_raw {
        if matches!(
            limb,
            Limb::LeftUpperArm
                | Limb::RightUpperArm
                | Limb::LeftThigh
                | Limb::RightThigh
                | Limb::Head
        ) {
            assert!(*e < 1.0, "raw {limb:?}: {e}");
        }
    }
    // Error is not trivially zero: a rig held at zero is far worse.
    let zero = retarget::mapping::Angles {
        fps: 30.0,
        names: a.names.clone(),
        data: vec![0.0; a.data.len()],
    };
    let e0 = limb_direction_error_deg(&rig, &m, &zero);
    assert!(e0 > 3.0 * mean, "zero rig {e0} vs retargeted {mean}");
}

#[test]
fn arm_pointing_forward_does_not_whip_the_shoulder_roll() {
    // Pointing straight forward is the shoulder pair's singularity (along the roll axis):
    // sweeping the arm from 1 deg above to 1 deg below it, passing it 0.05 deg to the
    // side, must not swing the roll servo round.
    let rig = rig("humanoid20.toml");
    let mut r = Retargeter::new(&rig, &Skeleton::smpl_neutral());
    let roll = rig.servo_by_name("left_shoulder_roll").unwrap().0;
    let mut out = vec![0.0; rig.servos.len()];
    let mut prev: Option<f32> = None;
    let mut worst = 0.0f32;
    let mut worst_dir = 0.0f32;
    let kin = retarget::mapping::RigKinematics::new(&rig);
    let (mut rot, mut pos) = (vec![Mat3::IDENTITY; 20], vec![Vec3::ZERO; 20]);
    let elbow = rig.servo_by_name("left_elbow").unwrap().0;
    let pitch = rig.servo_by_name("left_shoulder_pitch").unwrap().0;
    for k in 0..=40 {
        let up = (1.0 - k as f32 * 0.05).to_radians();
        let side = 0.05f32.to_radians();
        // Upper arm exactly along (side, up, 1): turn the rest bone onto it.
        let rest = Vec3::new(0.26, 0.0, -0.01).normalize();
        let dir = Vec3::new(side.tan(), up.tan(), 1.0).normalize();
        let mut p = Pose::rest();
        p.local[Joint::LeftShoulder.index()] =
            Mat3::from_quat(glam::Quat::from_rotation_arc(rest, dir));
        r.frame_deg(&p, &mut out);
        if let Some(q) = prev {
            worst = worst.max((out[roll] - q).abs());
        }
        prev = Some(out[roll]);
        // The arm still points (nearly) where asked, by the rig's own FK.
        kin.forward(&out, &mut rot, &mut pos);
        let arm = (pos[elbow] - pos[pitch]).normalize();
        let err = arm.dot(dir).clamp(-1.0, 1.0).acos().to_degrees();
        worst_dir = worst_dir.max(err);
    }
    assert!(worst < 10.0, "roll jumped {worst} deg in one frame");
    assert!(worst_dir < 2.5, "arm direction off by {worst_dir} deg");
}

#[test]
fn twist_drives_follow_hip_rotation_and_spine_turn() {
    let rig = rig("humanoid20.toml");
    let mut p = Pose::rest();
    // Both feet turned out by 20 deg (left about +Y, right about -Y).
    p.local[Joint::LeftHip.index()] = Mat3::from_rotation_y(20f32.to_radians());
    p.local[Joint::RightHip.index()] = Mat3::from_rotation_y(-20f32.to_radians());
    let out = retarget_pose(&rig, &p);
    assert!((angle_of(&rig, &out, "left_hip_yaw") - 20.0).abs() < 0.1);
    assert!((angle_of(&rig, &out, "right_hip_yaw") - 20.0).abs() < 0.1);
    // Pure twist leaves the thighs pointing down: roll/pitch stay at zero.
    assert!(angle_of(&rig, &out, "left_hip_roll").abs() < 0.1);
    assert!(angle_of(&rig, &out, "left_hip_pitch").abs() < 0.1);

    // Puppet: the chest turned 30 deg left over three spine joints drives the waist; arms
    // held in the T-pose relative to the chest stay at zero (they are anchored to it).
    let puppet = self::rig("puppet.toml");
    let mut p = Pose::rest();
    for j in [Joint::Spine1, Joint::Spine2, Joint::Spine3] {
        p.local[j.index()] = Mat3::from_rotation_y(10f32.to_radians());
    }
    let out = retarget_pose(&puppet, &p);
    assert!((angle_of(&puppet, &out, "waist") - 30.0).abs() < 0.1);
    assert!(angle_of(&puppet, &out, "left_shoulder_roll").abs() < 0.1);
    assert!(angle_of(&puppet, &out, "left_shoulder_pitch").abs() < 0.1);
    assert!(angle_of(&puppet, &out, "head_pan").abs() < 0.1);
}

/// A dancer leaning the whole trunk forward over straight legs: the pelvis tilted 35°,
/// the hips flexed back by as much, so the legs hang straight down in the world.
fn forward_lean_on_straight_legs() -> Pose {
    let lean = 35f32.to_radians();
    let mut p = Pose::rest();
    p.root = Vec3::new(0.0, 0.9, 0.0);
    p.local[Joint::Pelvis.index()] = Mat3::from_rotation_y(0.7) * Mat3::from_rotation_x(lean);
    p.local[Joint::LeftHip.index()] = Mat3::from_rotation_x(-lean);
    p.local[Joint::RightHip.index()] = Mat3::from_rotation_x(-lean);
    p
}

#[test]
fn a_standing_rig_keeps_legs_straight_under_a_leaning_trunk_and_a_mounted_one_follows_the_pelvis() {
    let standing = rig("humanoid20.toml");
    let out = retarget_pose(&standing, &forward_lean_on_straight_legs());
    for s in [
        "left_hip_pitch",
        "right_hip_pitch",
        "left_knee",
        "right_knee",
    ] {
        let a = angle_of(&standing, &out, s);
        assert!(a.abs() < 2.0, "standing {s} = {a}");
    }
    // The same rig hung from a stand measures the legs against the tilted pelvis: the
    // hips flex by the lean.
    let mut mounted = standing.clone();
    mounted.support = retarget::Support::Mounted;
    let out = retarget_pose(&mounted, &forward_lean_on_straight_legs());
    for s in ["left_hip_pitch", "right_hip_pitch"] {
        let a = angle_of(&mounted, &out, s);
        assert!((a.abs() - 35.0).abs() < 3.0, "mounted {s} = {a}");
    }
}
