//! End to end: a Mixamo-style BVH (T-pose rest, cm, 60 fps, `mixamorig:` prefix) written
//! by the test → SMPL (BVH import) → humanoid20 servo angles (with limits) → the rig's
//! own forward kinematics: its limbs point where the dancer's do.

use crate::bvh_support;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use bvh_support::*;
use glam::DVec3;
use retarget::bvh::parse_bvh;
use retarget::fk::forward_kinematics_motion;
use retarget::mapping::{limb_direction_error_deg, Retargeter};
use retarget::rig::Rig;
use retarget::rotation::EulerOrder;
use retarget::Skeleton;

#[test]
fn mixamo_t_pose_bvh_retargets_onto_humanoid20_within_10_deg() {
    let skel = mixamo_skeleton().prefixed("mixamorig:");
    let spec = MotionSpec {
        targets: dance_targets(&mixamo_name)
            .into_iter()
            .map(|(n, q)| (format!("mixamorig:{n}"), q))
            .collect(),
        root: Box::new(|s| DVec3::new(30.0 * s, 97.0 - 8.0 * s, 10.0 * s)),
        frames: 121,
        fps: 60.0,
    };
    let authored = author(&skel, &HashMap::new(), &spec, &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let motion = parse_bvh(&authored.text(), Path::new("mixamo.bvh")).expect("imports");
    assert_eq!(motion.num_frames(), 61);

    // Leg 1: SMPL limbs follow the source (every other source frame is an SMPL frame).
    let smpl = Skeleton::smpl_neutral();
    let fk = forward_kinematics_motion(&smpl, &motion);
    let mut worst_import = 0.0f64;
    for (k, f) in fk.iter().enumerate() {
        for (a, b, sa, sb) in LIMBS {
            let smpl_dir = (f.positions[b.index()] - f.positions[a.index()]).as_dvec3();
            let name = |s: &str| format!("mixamorig:{}", mixamo_name(s));
            let src_dir =
                authored.pos(&skel, &name(sb), 2 * k) - authored.pos(&skel, &name(sa), 2 * k);
            worst_import = worst_import.max(angle_deg(smpl_dir, src_dir));
        }
    }
    assert!(
        worst_import < 5.0,
        "BVH → SMPL limb error {worst_import:.2}°"
    );

    // Leg 2: SMPL → humanoid20 with position/velocity/acceleration limits.
    let rig_path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/rigs/humanoid20.toml");
    let rig = Rig::load(&rig_path).unwrap_or_else(|e| panic!("{e}"));
    let mut r = Retargeter::new(&rig, &smpl);
    let angles = r.motion_deg(&motion);
    assert_eq!(angles.num_frames(), motion.num_frames());
    let per = r.limb_direction_errors(&motion, &angles);
    let mean = limb_direction_error_deg(&rig, &motion, &angles);
    eprintln!(
        "BVH → SMPL max {worst_import:.3}°; SMPL → humanoid20 mean {mean:.2}°, per limb {per:?}"
    );
    assert!(mean < 10.0, "humanoid20 limb-direction error {mean:.2}°");
    for v in &angles.data {
        assert!(v.is_finite());
    }
}
