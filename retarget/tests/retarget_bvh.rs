//! A Mixamo-style BVH (T-pose rest, centimetres) written by the test retargets onto
//! humanoid20 with small limb-direction error — measured both against the imported SMPL
//! motion and, independently of the import, against the BVH's own joint positions.

use crate::bvh_support;

use bvh_support::{author, mixamo_skeleton, Layout, MotionSpec};
use glam::{DQuat, DVec3, Mat3, Vec3};
use retarget::mapping::{limb_direction_error_deg, Retargeter, RigKinematics};
use retarget::rig::Rig;
use retarget::rotation::EulerOrder;
use retarget::Skeleton;
use std::collections::HashMap;
use std::path::PathBuf;

#[test]
fn mixamo_bvh_retargets_onto_humanoid20_with_small_limb_error() {
    let skel = mixamo_skeleton();
    let spec = MotionSpec {
        targets: vec![
            (
                "LeftArm".into(),
                DQuat::from_rotation_x(-0.5) * DQuat::from_rotation_z(-1.0),
            ),
            (
                "LeftForeArm".into(),
                DQuat::from_rotation_x(-0.5)
                    * DQuat::from_rotation_z(-1.0)
                    * DQuat::from_rotation_y(-0.8),
            ),
            ("RightArm".into(), DQuat::from_rotation_z(-1.2)),
            ("LeftUpLeg".into(), DQuat::from_rotation_x(-0.6)),
            ("LeftLeg".into(), DQuat::from_rotation_x(0.4)),
            ("Head".into(), DQuat::from_rotation_y(0.5)),
        ],
        root: Box::new(|s| DVec3::new(10.0 * s, 97.0 - 5.0 * s, 0.0)),
        frames: 61,
        fps: 30.0,
    };
    let authored = author(&skel, &HashMap::new(), &spec, &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mixamo_dance.bvh");
    std::fs::write(&path, authored.text()).unwrap();

    let motion = retarget::bvh::read_bvh(&path).unwrap();
    let rig_path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/rigs/humanoid20.toml");
    let rig = Rig::load(&rig_path).unwrap();
    let mut r = Retargeter::try_new(&rig, &Skeleton::smpl_neutral()).unwrap();
    let angles = r.motion_deg(&motion);
    assert_eq!(angles.num_frames(), motion.num_frames());

    // (a) Against the imported SMPL motion, every limb the rig drives.
    let mean = limb_direction_error_deg(&rig, &motion, &angles);
    let per = r.limb_direction_errors(&motion, &angles);
    eprintln!("mixamo → humanoid20: mean limb-direction error {mean:.2} deg; {per:?}");
    assert!(mean < 10.0, "mean {mean}");

    // (b) Against the BVH's own joint positions (the torso does not turn, so world =
    // body frame), with the rig's FK: upper arms, thighs, shins, over the last 20 frames
    // (the pose is held still there, the filter has settled).
    let kin = RigKinematics::new(&rig);
    let n = rig.servos.len();
    let (mut rot, mut pos) = (vec![Mat3::IDENTITY; n], vec![Vec3::ZERO; n]);
    let idx = |s: &str| rig.servo_by_name(s).unwrap().0;
    let limbs = [
        (
            "LeftArm",
            "LeftForeArm",
            "left_shoulder_pitch",
            "left_elbow",
        ),
        (
            "RightArm",
            "RightForeArm",
            "right_shoulder_pitch",
            "right_elbow",
        ),
        ("LeftUpLeg", "LeftLeg", "left_hip_pitch", "left_knee"),
        ("LeftLeg", "LeftFoot", "left_knee", "left_ankle_pitch"),
        ("RightUpLeg", "RightLeg", "right_hip_pitch", "right_knee"),
    ];
    let frames = angles.num_frames();
    for t in frames - 20..frames {
        // The clip blends to its targets by the last frame; compare at each frame.
        kin.forward(angles.frame(t), &mut rot, &mut pos);
        for (a, b, ra, rb) in limbs {
            let h = (authored.pos(&skel, b, t) - authored.pos(&skel, a, t))
                .normalize()
                .as_vec3();
            let g = (pos[idx(rb)] - pos[idx(ra)]).normalize();
            let err = h.dot(g).clamp(-1.0, 1.0).acos().to_degrees();
            assert!(
                err < 8.0,
                "frame {t}: {a}->{b} vs rig {ra}->{rb}: {err:.2} deg"
            );
        }
    }
}
