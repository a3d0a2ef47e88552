//! The rig body model: masses, centres of mass, capsules, soles, support, and the checks
//! that reject bad geometry.

use glam::{Mat3, Vec3};
use retarget::mapping::RigKinematics;
use retarget::rig::Rig;
use retarget::{BodyModel, Support};
use std::path::Path;

fn humanoid() -> Rig {
    Rig::open("humanoid20").unwrap()
}

#[test]
fn humanoid20_keeps_its_total_mass_and_link_masses() {
    let rig = humanoid();
    let body = rig.body.as_ref().unwrap();
    assert_eq!(body.links.len(), 21);
    assert!(
        (body.total_mass_kg() - 3.53).abs() < 1e-4,
        "{}",
        body.total_mass_kg()
    );
    assert!((body.links[0].mass_kg - 0.9).abs() < 1e-6);
    // Fixed links merge into the servo link they hang off: head + camera, forearm +
    // hand, foot + toe.
    let mass = |name: &str| {
        body.links[BodyModel::link_of_servo(rig.servo_by_name(name).unwrap().0)].mass_kg
    };
    assert!((mass("head_tilt") - 0.27).abs() < 1e-6);
    assert!((mass("left_elbow") - 0.15).abs() < 1e-6);
    assert!((mass("right_ankle_roll") - 0.15).abs() < 1e-6);
    assert!((mass("left_knee") - 0.12).abs() < 1e-6);
    assert!((mass("head_pan") - 0.08).abs() < 1e-6);
}

#[test]
fn every_centre_of_mass_lies_inside_its_links_capsules_and_off_the_joint() {
    for name in ["humanoid20", "puppet"] {
        let rig = Rig::open(name).unwrap();
        let body = rig.body.as_ref().unwrap();
        let mut off_joint = 0;
        for l in &body.links {
            assert!(!l.capsules.is_empty(), "{name}: {} has no capsule", l.name);
            assert!(
                l.capsules.iter().any(|c| c.contains(l.com)),
                "{name}: com {} of {} outside its capsules",
                l.com,
                l.name
            );
            let e = [l.inertia.x_axis.x, l.inertia.y_axis.y, l.inertia.z_axis.z];
            // Triangle inequality of a physical inertia tensor.
            assert!(e[0] + e[1] >= e[2] && e[1] + e[2] >= e[0] && e[0] + e[2] >= e[1]);
            if l.com.length() > 0.01 {
                off_joint += 1;
            }
        }
        // The trunk, limbs and head carry their mass along the link, not at the joint.
        assert!(off_joint >= body.links.len() / 2, "{name}: {off_joint}");
    }
}

#[test]
fn urdf_inertia_is_the_inertia_of_the_capsules() {
    let rig = humanoid();
    let body = rig.body.as_ref().unwrap();
    // Links that are one URDF link with one capsule: the URDF's inertia is that solid's.
    for name in ["left_knee", "right_hip_pitch", "left_shoulder_pitch"] {
        let l = &body.links[BodyModel::link_of_servo(rig.servo_by_name(name).unwrap().0)];
        let c = l.capsules[0];
        let expect = c.inertia(l.mass_kg);
        let d = (l.inertia - expect).to_cols_array();
        assert!(
            d.iter().all(|v| v.abs() < 1e-7),
            "{name}: {} vs {expect}",
            l.inertia
        );
        assert!((c.center() - l.com).length() < 1e-6);
    }
}

#[test]
fn humanoid20_stands_on_two_soles_as_specified() {
    let rig = humanoid();
    assert_eq!(rig.support, Support::Standing);
    let body = rig.body.as_ref().unwrap();
    assert_eq!(body.soles.len(), 2);
    let kin = RigKinematics::new(&rig);
    let n = body.links.len();
    let (mut rot, mut pos) = (vec![Mat3::IDENTITY; n], vec![Vec3::ZERO; n]);
    kin.link_poses(
        Mat3::IDENTITY,
        Vec3::ZERO,
        &rig.rest_pose_deg(),
        &mut rot,
        &mut pos,
    );
    for (sole, side) in body
        .soles
        .iter()
        .zip(["left_ankle_roll", "right_ankle_roll"])
    {
        assert_eq!(
            sole.link,
            BodyModel::link_of_servo(rig.servo_by_name(side).unwrap().0)
        );
        assert_eq!(
            (sole.heel_m, sole.toe_m, sole.width_m, sole.below_m),
            (0.025, 0.065, 0.05, 0.024)
        );
        let c = sole.corners();
        let ankle = pos[sole.link];
        let world: Vec<Vec3> = c
            .iter()
            .map(|p| pos[sole.link] + rot[sole.link] * *p)
            .collect();
        // 9 cm long, 5 cm wide, flat, 2.4 cm under the ankle axis.
        assert!(((world[3] - world[0]).length() - 0.09).abs() < 1e-6);
        assert!(((world[1] - world[0]).length() - 0.05).abs() < 1e-6);
        for w in &world {
            assert!((w.y - (ankle.y - 0.024)).abs() < 1e-6);
        }
        assert!((world[0].z - (ankle.z - 0.025)).abs() < 1e-6);
        assert!((world[2].z - (ankle.z + 0.065)).abs() < 1e-6);
    }
    // At rest the whole-body COM is above the support (between the feet, over the soles
    // in depth) and about 0.4 m up the 0.38 m-tall legs plus trunk.
    let com = body.com_world(&rot, &pos);
    let sole_y = pos[body.soles[0].link].y - 0.024;
    assert!(com.x.abs() < 1e-4, "{com}");
    let ankle_z = pos[body.soles[0].link].z;
    assert!(com.z > ankle_z - 0.025 && com.z < ankle_z + 0.065, "{com}");
    assert!(com.y - sole_y > 0.3, "{com} {sole_y}");
}

#[test]
fn puppet_is_mounted_with_a_body_and_hobby_servo_motors() {
    let rig = Rig::open("puppet").unwrap();
    assert_eq!(rig.support, Support::Mounted);
    let body = rig.body.as_ref().unwrap();
    assert!(body.soles.is_empty());
    assert!((body.total_mass_kg() - 1.04).abs() < 1e-5);
    for l in &body.links[1..] {
        let a = l.actuator.unwrap();
        assert_eq!(a.stall_torque_nm, 0.5);
        assert!((a.no_load_speed_deg_s - 498.0).abs() < 1e-3);
    }
    let h = humanoid();
    let a = h.body.as_ref().unwrap().links[5].actuator.unwrap();
    assert_eq!((a.stall_torque_nm, a.no_load_speed_deg_s), (1.4, 342.0));
}

#[test]
fn collision_pairs_skip_neighbours_and_keep_limbs_apart() {
    let rig = humanoid();
    let body = rig.body.as_ref().unwrap();
    let pairs = body.collision_pairs();
    let link = |n: &str| BodyModel::link_of_servo(rig.servo_by_name(n).unwrap().0);
    let has = |a: usize, b: usize| pairs.contains(&(a.min(b), a.max(b)));
    // Neighbours: the trunk and the thigh (hip yaw/roll/pitch stacked at one joint), the
    // thigh and the shin, the upper arm and the forearm.
    assert!(!has(0, link("left_hip_pitch")));
    assert!(!has(0, link("left_hip_roll")));
    assert!(!has(link("left_hip_pitch"), link("left_knee")));
    assert!(!has(link("left_shoulder_pitch"), link("left_elbow")));
    // Not neighbours: forearm and trunk, the two thighs, the two feet, head and trunk.
    assert!(has(0, link("left_elbow")));
    assert!(has(link("left_hip_pitch"), link("right_hip_pitch")));
    assert!(has(link("left_ankle_roll"), link("right_ankle_roll")));
    assert!(has(0, link("head_tilt")));
    // The rest pose is free of self-contact (≥ 5 mm between every pair).
    let kin = RigKinematics::new(&rig);
    let n = body.links.len();
    let (mut rot, mut pos) = (vec![Mat3::IDENTITY; n], vec![Vec3::ZERO; n]);
    kin.link_poses(
        Mat3::IDENTITY,
        Vec3::ZERO,
        &rig.rest_pose_deg(),
        &mut rot,
        &mut pos,
    );
    for (a, b) in pairs {
        for ca in &body.links[a].capsules {
            for cb in &body.links[b].capsules {
                let d = segment_distance(
                    pos[a] + rot[a] * ca.a,
                    pos[a] + rot[a] * ca.b,
                    pos[b] + rot[b] * cb.a,
                    pos[b] + rot[b] * cb.b,
                ) - ca.radius
                    - cb.radius;
                assert!(
                    d >= 0.005,
                    "{} – {}: {d}",
                    body.links[a].name,
                    body.links[b].name
                );
            }
        }
    }
}

/// Distance between segments by dense sampling (a test oracle, not an algorithm).
fn segment_distance(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> f32 {
    let mut best = f32::MAX;
    for i in 0..=100 {
        let p = p0.lerp(p1, i as f32 / 100.0);
        for j in 0..=100 {
            best = best.min((p - q0.lerp(q1, j as f32 / 100.0)).length());
        }
    }
    best
}

const PUPPETISH: &str = r#"
name = "tiny"
[defaults]
controller = { type = "pwm", kind = "maestro", us_per_deg = 5.5, center_us = 1500 }
max_vel_deg_s = 250
max_acc_deg_s2 = 2000
stall_torque_nm = 0.5
no_load_rpm = 83
[base]
mass_kg = 0.3
capsules = [{ from = [0, 0, 0], to = [0, 0.1, 0], radius = 0.04 }]
[[servo]]
id = 1
name = "waist"
controller = { channel = 0 }
min_deg = -60
max_deg = 60
axis = [0, 1, 0]
mass_kg = 0.2
capsules = [{ from = [0, 0, 0], to = [0, 0.1, 0], radius = 0.04 }]
"#;

fn err(text: &str) -> String {
    match Rig::from_toml_str(text, Path::new("."), Path::new("t.toml")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_geometry_is_rejected_with_one_line_naming_the_field() {
    assert!(Rig::from_toml_str(PUPPETISH, Path::new("."), Path::new("t.toml")).is_ok());
    let cases = [
        (
            "radius = 0.04 }]\n[[servo]]",
            "radius = -0.01 }]\n[[servo]]",
            "link \"base\".capsules[0].radius: must be positive",
        ),
        (
            "mass_kg = 0.2",
            "mass_kg = 0",
            "link \"waist\".mass_kg: must be positive, got 0",
        ),
        (
            "mass_kg = 0.2\n",
            "",
            "servo \"waist\" (id 1).mass_kg: missing",
        ),
        (
            "to = [0, 0.1, 0], radius = 0.04 }]\n[[servo]]",
            "to = [0, nan, 0], radius = 0.04 }]\n[[servo]]",
            "link \"base\".capsules[0]: end points must be finite",
        ),
        (
            "stall_torque_nm = 0.5",
            "stall_torque_nm = -1",
            "stall_torque_nm: must be positive",
        ),
        (
            "name = \"tiny\"",
            "name = \"tiny\"\nsupport = \"standing\"",
            "support: a standing rig needs a body",
        ),
        (
            "name = \"tiny\"",
            "name = \"tiny\"\nsupport = \"floating\"",
            "unknown support `floating`",
        ),
    ];
    for (from, to, want) in cases {
        assert!(PUPPETISH.contains(from), "{from}");
        let e = err(&PUPPETISH.replacen(from, to, 1));
        assert!(e.contains(want), "{e}\nwant: {want}");
        assert!(!e.contains('\n'), "{e}");
    }
    let sole = format!("{PUPPETISH}\n[[sole]]\nservo = \"waist\"\nheel_m = 0.02\ntoe_m = 0.05\nwidth_m = 0\nbelow_m = 0.02\n");
    assert!(err(&sole).contains("sole[0].width_m"), "{}", err(&sole));
    let sole = format!("{PUPPETISH}\n[[sole]]\nservo = \"knee\"\nheel_m = 0.02\ntoe_m = 0.05\nwidth_m = 0.05\nbelow_m = 0.02\n");
    assert!(err(&sole).contains("no servo named `knee`"));
}

#[test]
fn urdf_body_errors_and_toml_overrides_are_caught() {
    // A TOML may not give a body the URDF already gives.
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/rigs/humanoid20.toml"),
    )
    .unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/rigs");
    let bad = text.replacen("name = \"head_pan\"", "name = \"head_pan\"\nmass_kg = 1", 1);
    let e = Rig::from_toml_str(&bad, &dir, Path::new("h.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("mass_kg: the body comes from the URDF"), "{e}");
    // A negative radius or a bad mass in the URDF.
    let urdf = std::fs::read_to_string(dir.join("humanoid20.urdf")).unwrap();
    let bad = urdf.replacen("radius=\"0.042\"", "radius=\"-0.042\"", 1);
    let e = Rig::from_urdf_str(&bad, Path::new("h.urdf"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("link \"base\".capsules[0].radius: must be positive"),
        "{e}"
    );
    let bad = urdf.replacen("<mass value=\"0.9\"/>", "<mass value=\"x\"/>", 1);
    let e = Rig::from_urdf_str(&bad, Path::new("h.urdf"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("h.urdf:") && e.contains("<mass value=\"x\"> is not a finite number"),
        "{e}"
    );
}

#[test]
fn at_rest_only_the_soles_reach_the_floor() {
    let rig = humanoid();
    let body = rig.body.as_ref().unwrap();
    let kin = RigKinematics::new(&rig);
    let n = body.links.len();
    let (mut rot, mut pos) = (vec![Mat3::IDENTITY; n], vec![Vec3::ZERO; n]);
    body.link_poses(
        &kin,
        Mat3::IDENTITY,
        Vec3::ZERO,
        &rig.rest_pose_deg(),
        &mut rot,
        &mut pos,
    );
    let sole = body.soles[0];
    let floor = pos[sole.link].y + rot[sole.link].y_axis.y * (sole.ankle.y - sole.below_m);
    for (k, l) in body.links.iter().enumerate() {
        for c in &l.capsules {
            let low = (pos[k] + rot[k] * c.a).y.min((pos[k] + rot[k] * c.b).y) - c.radius;
            assert!(
                low >= floor + 5e-4,
                "{}: a capsule reaches {low}, the sole plane is {floor}",
                l.name
            );
        }
    }
}
