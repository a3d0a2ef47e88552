//! BVH import of foreign skeletons: limb directions of the SMPL result match the source.

use crate::bvh_support;

use std::collections::HashMap;
use std::path::Path;

use bvh_support::*;
use glam::{DQuat, DVec3};
use retarget::bvh::{import_bvh, BvhFile, BvhImport, LengthUnit, NamingScheme};
use retarget::fk::forward_kinematics_motion;
use retarget::rotation::{angle_between, EulerOrder};
use retarget::{Joint, Skeleton};

fn import(text: &str) -> BvhImport {
    let file = BvhFile::parse(text, Path::new("test.bvh")).expect("authored file parses");
    import_bvh(&file, &Skeleton::smpl_neutral(), Path::new("test.bvh")).expect("imports")
}

/// Largest angle (degrees) between SMPL limbs and the source's over the imported clip;
/// imported frame k is source time k / 30 s = source frame k · src_fps / 30 (only
/// frames landing exactly on a source frame are compared).
fn max_limb_error_deg(
    imp: &BvhImport,
    authored: &Authored,
    skel: &SrcSkeleton,
    name: &dyn Fn(&str) -> &'static str,
    prefix: &str,
) -> f64 {
    let smpl = Skeleton::smpl_neutral();
    let fk = forward_kinematics_motion(&smpl, &imp.motion);
    let ratio = imp.source_fps / 30.0;
    let mut worst = 0.0f64;
    let mut compared = 0;
    for (k, frame) in fk.iter().enumerate() {
        let src_t = k as f64 * ratio;
        if (src_t - src_t.round()).abs() > 1e-6 {
            continue;
        }
        let t = src_t.round() as usize;
        for (a, b, sa, sb) in LIMBS {
            let smpl_dir = (frame.positions[b.index()] - frame.positions[a.index()]).as_dvec3();
            let src_dir = authored.pos(skel, &format!("{prefix}{}", name(sb)), t)
                - authored.pos(skel, &format!("{prefix}{}", name(sa)), t);
            worst = worst.max(angle_deg(smpl_dir, src_dir));
        }
        compared += 1;
    }
    assert!(compared >= 3, "only {compared} frames compared");
    eprintln!("max limb direction error {worst:.3}° over {compared} frames");
    worst
}

fn mixamo_spec(frames: usize, fps: f64) -> MotionSpec {
    MotionSpec {
        targets: dance_targets(&mixamo_name),
        root: Box::new(|s| DVec3::new(50.0 * s, 97.0 - 10.0 * s, 20.0 * s)),
        frames,
        fps,
    }
}

fn prefixed_targets(spec: MotionSpec, prefix: &str) -> MotionSpec {
    MotionSpec {
        targets: spec
            .targets
            .into_iter()
            .map(|(n, q)| (format!("{prefix}{n}"), q))
            .collect(),
        ..spec
    }
}

#[test]
fn mixamo_t_pose_zxy_60fps_cm_limbs_match_within_5_deg() {
    let skel = mixamo_skeleton().prefixed("mixamorig:");
    let spec = prefixed_targets(mixamo_spec(61, 60.0), "mixamorig:");
    let authored = author(&skel, &HashMap::new(), &spec, &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let imp = import(&authored.text());
    assert_eq!(imp.scheme, NamingScheme::Mixamo);
    assert_eq!(imp.unit, LengthUnit::Centimetres);
    assert_eq!(imp.motion.fps(), 30.0);
    assert_eq!(imp.motion.num_frames(), 31);
    assert!(imp.missing.contains(&Joint::LeftHand));
    let err = max_limb_error_deg(&imp, &authored, &skel, &mixamo_name, "mixamorig:");
    assert!(err < 5.0, "limb direction error {err:.2}°");
    // Orientation, not only direction: the SMPL wrist turns from rest exactly as the
    // source hand does (elbow bend plane and twist carried through the chain).
    let fk = forward_kinematics_motion(&Skeleton::smpl_neutral(), &imp.motion);
    let w = Joint::LeftWrist.index();
    let turned = fk[30].global[w] * fk[0].global[w].transpose();
    let want =
        DQuat::from_rotation_z(90f64.to_radians()) * DQuat::from_rotation_y(-90f64.to_radians());
    let want = glam::Mat3::from_quat(want.as_quat());
    let d = angle_between(&turned, &want).to_degrees();
    assert!(d < 2.0, "wrist orientation off by {d:.2}°");
}

#[test]
fn mixamo_other_channel_orders_give_the_same_motion() {
    let skel = mixamo_skeleton().prefixed("mixamorig:");
    let spec = prefixed_targets(mixamo_spec(61, 60.0), "mixamorig:");
    let zxy = author(&skel, &HashMap::new(), &spec, &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    // Arms in XYZ, everything else YXZ, root rotations before positions.
    let mixed = author(&skel, &HashMap::new(), &spec, &|name| {
        let order = if name.contains("Arm") || name.contains("Hand") {
            EulerOrder::XYZ
        } else {
            EulerOrder::YXZ
        };
        Layout {
            root_position_first: false,
            ..Layout::new(order)
        }
    });
    assert!(mixed.text().contains("Xrotation Yrotation Zrotation"));
    assert!(mixed
        .text()
        .contains("Yrotation Xrotation Zrotation Xposition"));
    let a = import(&zxy.text());
    let b = import(&mixed.text());
    let err = max_limb_error_deg(&b, &mixed, &skel, &mixamo_name, "mixamorig:");
    assert!(err < 5.0, "limb direction error {err:.2}°");
    for t in 0..a.motion.num_frames() {
        let (pa, pb) = (a.motion.pose(t), b.motion.pose(t));
        assert!((pa.root - pb.root).length() < 1e-4);
        for j in 0..24 {
            let d = angle_between(&pa.local[j], &pb.local[j]);
            assert!(d < 1e-3, "frame {t} joint {j}: {d} rad");
        }
    }
}

#[test]
fn a_pose_rest_gives_the_same_result_as_t_pose_rest() {
    let skel = mixamo_skeleton();
    let spec = mixamo_spec(61, 60.0);
    let t_pose = author(&skel, &HashMap::new(), &spec, &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let rest = a_pose_rest(
        &["LeftArm", "LeftForeArm", "LeftHand"],
        &["RightArm", "RightForeArm", "RightHand"],
    );
    let a_pose = author(&skel, &rest, &spec, &|_| Layout::new(EulerOrder::ZXY));
    // The A-pose file really has a different rest and different local angles.
    assert!(a_pose.file.joints[skel.index("LeftForeArm")].offset.y < -15.0);
    assert_ne!(t_pose.file.values, a_pose.file.values);
    for t in [0, 30, 60] {
        for (p, q) in t_pose.positions[t].iter().zip(&a_pose.positions[t]) {
            assert!((*p - *q).length() < 1e-9, "same world motion");
        }
    }
    let a = import(&t_pose.text());
    let b = import(&a_pose.text());
    let err = max_limb_error_deg(&b, &a_pose, &skel, &mixamo_name, "");
    assert!(err < 5.0, "A-pose limb direction error {err:.2}°");
    let mut worst = 0.0f32;
    for t in 0..a.motion.num_frames() {
        let (pa, pb) = (a.motion.pose(t), b.motion.pose(t));
        for j in 0..24 {
            worst = worst.max(angle_between(&pa.local[j], &pb.local[j]));
        }
    }
    eprintln!(
        "T- vs A-pose: max local rotation difference {:.3}°",
        worst.to_degrees()
    );
    assert!(
        worst.to_degrees() < 0.5,
        "T- vs A-pose local rotations differ by {:.2}°",
        worst.to_degrees()
    );
}

#[test]
fn rest_pose_source_gives_smpl_rest_pose_standing_on_the_floor() {
    let skel = mixamo_skeleton();
    let spec = MotionSpec {
        targets: vec![],
        root: Box::new(|_| DVec3::new(0.0, 97.0, 0.0)),
        frames: 3,
        fps: 30.0,
    };
    let authored = author(&skel, &HashMap::new(), &spec, &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let imp = import(&authored.text());
    let smpl = Skeleton::smpl_neutral();
    let pose = imp.motion.pose(1);
    // Every SMPL bone direction is within a few degrees of the rest (the two rests have
    // slightly different proportions, so rotations are small but not zero).
    for j in 0..24 {
        let d = angle_between(&pose.local[j], &glam::Mat3::IDENTITY).to_degrees();
        assert!(d < 8.0, "joint {j}: {d:.1}° from rest");
    }
    let h = pose.root.y;
    assert!(
        (h - smpl.pelvis_height_m()).abs() < 0.06,
        "pelvis height {h} vs SMPL {}",
        smpl.pelvis_height_m()
    );
}

#[test]
fn floor_below_zero_is_moved_to_the_ground_and_translation_scales() {
    let skel = mixamo_skeleton();
    let on_floor = author(&skel, &HashMap::new(), &mixamo_spec(31, 30.0), &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let sunk_spec = MotionSpec {
        root: Box::new(|s| DVec3::new(50.0 * s, -10.0 * s, 20.0 * s)),
        ..mixamo_spec(31, 30.0)
    };
    let sunk = author(&skel, &HashMap::new(), &sunk_spec, &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let a = import(&on_floor.text());
    let b = import(&sunk.text());
    let k = a.scale_to_smpl;
    assert!((k - 0.8 / 84.0).abs() < 1e-3, "scale {k}");
    // Same motion, shifted by a constant height; x and z untouched.
    let lift = b.motion.pose(0).root.y - a.motion.pose(0).root.y;
    assert!(
        lift.abs() < 0.1,
        "both clips stand near the floor: lift {lift}"
    );
    for t in 0..a.motion.num_frames() {
        let (ra, rb) = (a.motion.pose(t).root, b.motion.pose(t).root);
        assert!((ra.x - rb.x).abs() < 1e-5 && (ra.z - rb.z).abs() < 1e-5);
        assert!((rb.y - ra.y - lift).abs() < 1e-4, "frame {t}");
    }
    // The sunk clip's lowest SMPL ankle is put at SMPL's rest ankle height.
    let smpl = Skeleton::smpl_neutral();
    let rest_ankle = smpl.pelvis_height_m() + smpl.rest_positions()[Joint::LeftAnkle.index()].y;
    let lowest = forward_kinematics_motion(&smpl, &b.motion)
        .iter()
        .flat_map(|f| {
            [
                f.positions[Joint::LeftAnkle.index()].y,
                f.positions[Joint::RightAnkle.index()].y,
            ]
        })
        .fold(f32::INFINITY, f32::min);
    assert!(
        (lowest - rest_ankle).abs() < 0.03,
        "lowest ankle {lowest} vs {rest_ankle}"
    );
    let last = a.motion.pose(a.motion.num_frames() - 1).root;
    assert!((f64::from(last.x) - 50.0 * k).abs() < 1e-4, "x {}", last.x);
}

#[test]
fn cmu_daz_file_in_inches_at_120fps_imports() {
    let skel = cmu_daz_skeleton();
    let spec = MotionSpec {
        targets: dance_targets(&cmu_daz_name),
        root: Box::new(|s| DVec3::new(10.0 * s, 38.0, -5.0 * s)),
        frames: 121,
        fps: 120.0,
    };
    let authored = author(&skel, &HashMap::new(), &spec, &|_| {
        Layout::new(EulerOrder::ZYX)
    });
    let imp = import(&authored.text());
    assert_eq!(imp.scheme, NamingScheme::CmuDaz);
    assert_eq!(imp.unit, LengthUnit::Inches);
    assert_eq!(imp.motion.num_frames(), 31);
    for j in [Joint::Spine2, Joint::LeftFoot, Joint::LeftHand] {
        assert!(imp.missing.contains(&j), "{j} should be missing");
    }
    assert!(imp.mapped.contains(&(Joint::LeftHip, "lThigh".to_string())));
    let err = max_limb_error_deg(&imp, &authored, &skel, &cmu_daz_name, "");
    assert!(err < 5.0, "limb direction error {err:.2}°");
    // The missing spine2 splits the bend between abdomen and chest.
    let p = imp.motion.pose(30);
    let bend = angle_between(&p.local[Joint::Spine2.index()], &glam::Mat3::IDENTITY).to_degrees();
    assert!(
        bend > 3.0 && bend < 15.0,
        "spine2 carries part of the bend: {bend:.1}°"
    );
}

#[test]
fn cmu_conversion_file_with_six_channel_joints_at_24fps_imports() {
    let skel = cmu_conversion_skeleton();
    let spec = MotionSpec {
        targets: dance_targets(&cmu_conversion_name),
        root: Box::new(|s| DVec3::new(0.3 * s, 0.95, 0.0)),
        frames: 49,
        fps: 24.0,
    };
    let authored = author(&skel, &HashMap::new(), &spec, &|_| Layout {
        positions_on_all_joints: true,
        ..Layout::new(EulerOrder::ZYX)
    });
    assert!(authored.text().contains("JOINT LeftUpLeg"));
    let imp = import(&authored.text());
    assert_eq!(imp.scheme, NamingScheme::CmuConversion);
    assert_eq!(imp.unit, LengthUnit::Metres);
    assert_eq!(imp.motion.num_frames(), 61);
    assert!(imp
        .mapped
        .contains(&(Joint::Spine1, "LowerBack".to_string())));
    let err = max_limb_error_deg(&imp, &authored, &skel, &cmu_conversion_name, "");
    assert!(err < 5.0, "limb direction error {err:.2}°");
}

#[test]
fn twist_of_the_upper_arm_is_transferred() {
    // Rotate the left arm 60° about its own bone axis: directions stay, twist must follow.
    let skel = mixamo_skeleton();
    let twist = DQuat::from_rotation_x(60f64.to_radians());
    let spec = MotionSpec {
        targets: vec![("LeftArm".into(), twist)],
        root: Box::new(|_| DVec3::new(0.0, 97.0, 0.0)),
        frames: 2,
        fps: 30.0,
    };
    let authored = author(&skel, &HashMap::new(), &spec, &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let imp = import(&authored.text());
    let rest = imp.motion.pose(0);
    let twisted = imp.motion.pose(1);
    let i = Joint::LeftShoulder.index();
    let d = angle_between(&rest.local[i], &twisted.local[i]).to_degrees();
    assert!((d - 60.0).abs() < 2.0, "upper-arm twist {d:.1}° (want 60°)");
}

#[test]
fn source_facing_minus_z_keeps_its_facing_and_limbs() {
    // The Mixamo rig turned 180° about Y: it faces −Z and its left side is −X.
    let turn = DQuat::from_rotation_y(std::f64::consts::PI);
    let skel = mixamo_skeleton().rotated(turn);
    let base = mixamo_spec(31, 30.0);
    let spec = MotionSpec {
        targets: base
            .targets
            .into_iter()
            .map(|(n, q)| (n, turn * q * turn.inverse()))
            .collect(),
        root: Box::new(move |s| turn * DVec3::new(50.0 * s, 97.0 - 10.0 * s, 20.0 * s)),
        ..base
    };
    let authored = author(&skel, &HashMap::new(), &spec, &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let imp = import(&authored.text());
    let err = max_limb_error_deg(&imp, &authored, &skel, &mixamo_name, "");
    assert!(err < 5.0, "limb direction error {err:.2}°");
    let facing = imp.motion.pose(0).local[Joint::Pelvis.index()] * glam::Vec3::Z;
    assert!(facing.z < -0.99, "SMPL faces the source's way: {facing}");
}

#[test]
fn z_up_source_is_turned_to_y_up() {
    // The same clip in a Z-up world (Blender/3ds Max convention: Y-up rotated +90° about X).
    let turn = DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
    let y_up_skel = mixamo_skeleton();
    let y_up = author(&y_up_skel, &HashMap::new(), &mixamo_spec(31, 30.0), &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let skel = mixamo_skeleton().rotated(turn);
    let base = mixamo_spec(31, 30.0);
    let spec = MotionSpec {
        targets: base
            .targets
            .into_iter()
            .map(|(n, q)| (n, turn * q * turn.inverse()))
            .collect(),
        root: Box::new(move |s| turn * DVec3::new(50.0 * s, 97.0 - 10.0 * s, 20.0 * s)),
        ..base
    };
    let z_up = author(&skel, &HashMap::new(), &spec, &|_| {
        Layout::new(EulerOrder::XYZ)
    });
    assert!(
        z_up.file.joints[skel.index("Head")].offset.z > 5.0,
        "really Z-up"
    );
    let a = import(&y_up.text());
    let b = import(&z_up.text());
    assert_eq!(a.source_up, DVec3::Y);
    assert_eq!(b.source_up, DVec3::Z);
    for t in 0..a.motion.num_frames() {
        let (pa, pb) = (a.motion.pose(t), b.motion.pose(t));
        assert!(
            (pa.root - pb.root).length() < 1e-4,
            "frame {t}: {} vs {}",
            pa.root,
            pb.root
        );
        for j in 0..24 {
            let d = angle_between(&pa.local[j], &pb.local[j]).to_degrees();
            assert!(d < 0.1, "frame {t} joint {j}: {d}°");
        }
    }
}

/// The same file with a static `Reference` root above `Hips` (MotionBuilder style): the
/// hips' own position channels then carry the translation.
fn with_reference_root(file: &BvhFile) -> BvhFile {
    use retarget::bvh::{BvhJoint, Channel};
    let mut joints = vec![BvhJoint {
        name: "Reference".into(),
        parent: None,
        offset: DVec3::ZERO,
        channels: vec![
            Channel::Xposition,
            Channel::Yposition,
            Channel::Zposition,
            Channel::Zrotation,
            Channel::Xrotation,
            Channel::Yrotation,
        ],
        end_site: None,
        line: 0,
    }];
    for j in &file.joints {
        let mut j = j.clone();
        j.parent = Some(j.parent.map_or(0, |p| p + 1));
        joints.push(j);
    }
    let n = file.num_channels();
    let mut values = Vec::new();
    for t in 0..file.num_frames {
        values.extend([0.0; 6]);
        values.extend_from_slice(&file.values[t * n..(t + 1) * n]);
    }
    BvhFile {
        joints,
        values,
        ..file.clone()
    }
}

fn assert_same_motion(a: &BvhImport, b: &BvhImport, what: &str) {
    assert_eq!(a.motion.num_frames(), b.motion.num_frames(), "{what}");
    for t in 0..a.motion.num_frames() {
        let (pa, pb) = (a.motion.pose(t), b.motion.pose(t));
        assert!(
            (pa.root - pb.root).length() < 1e-4,
            "{what}: frame {t} root {} vs {}",
            pa.root,
            pb.root
        );
        for j in 0..24 {
            let d = angle_between(&pa.local[j], &pb.local[j]).to_degrees();
            assert!(d < 0.1, "{what}: frame {t} joint {j}: {d}°");
        }
    }
}

#[test]
fn translation_on_a_hips_joint_below_a_static_reference_root_is_used() {
    let skel = mixamo_skeleton();
    let plain = author(&skel, &HashMap::new(), &mixamo_spec(31, 30.0), &|_| {
        Layout::new(EulerOrder::ZXY)
    });
    let referenced = with_reference_root(&plain.file);
    let text = referenced.to_bvh_string();
    assert!(text.starts_with("HIERARCHY\nROOT Reference"));
    let a = import(&plain.text());
    let b = import(&text);
    assert!(b.mapped.contains(&(Joint::Pelvis, "Hips".to_string())));
    assert_same_motion(&a, &b, "reference root");
    let moved = b.motion.pose(30).root - b.motion.pose(0).root;
    assert!(moved.x > 0.4, "the hips' translation is kept: {moved}");
}

#[test]
fn zero_position_channels_on_joints_mean_no_translation() {
    let skel = cmu_conversion_skeleton();
    let spec = MotionSpec {
        targets: dance_targets(&cmu_conversion_name),
        root: Box::new(|s| DVec3::new(0.3 * s, 0.95, 0.0)),
        frames: 13,
        fps: 24.0,
    };
    let with_offsets = author(&skel, &HashMap::new(), &spec, &|_| Layout {
        positions_on_all_joints: true,
        ..Layout::new(EulerOrder::ZYX)
    });
    let mut zeroed = with_offsets.file.clone();
    let n = zeroed.num_channels();
    let mut k = 0;
    for j in &zeroed.joints.clone() {
        for ch in &j.channels {
            if j.parent.is_some() && !ch.is_rotation() {
                for t in 0..zeroed.num_frames {
                    zeroed.values[t * n + k] = 0.0;
                }
            }
            k += 1;
        }
    }
    let a = import(&with_offsets.text());
    let b = import(&zeroed.to_bvh_string());
    assert_same_motion(&a, &b, "zeroed joint positions");
}
