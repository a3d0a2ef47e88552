//! End-to-end tests of `mathdance rig check` and `mathdance retarget`, running the
//! built binary (here, not in the `tests/` crate, because `CARGO_BIN_EXE_mathdance`
//! only exists for the binary's own package).

use glam::{Mat3, Vec3};
use retarget::{Joint, Motion, Pose};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mathdance"))
}

fn rigs_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/rigs")
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("run mathdance")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn check_json(path: &Path) -> serde_json::Value {
    let o = run(&["rig", "check", path.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&stdout(&o)).expect("valid JSON")
}

#[test]
fn rig_check_prints_the_servo_table() {
    for (file, n) in [("humanoid20.toml", 20), ("puppet.toml", 9)] {
        let o = run(&["rig", "check", rigs_dir().join(file).to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let out = stdout(&o);
        assert!(out.contains(&format!("{n} servos")), "{out}");
        for name in ["head_pan", "head_tilt", "left_shoulder_roll", "right_elbow"] {
            assert!(out.contains(name), "{file}: {name} missing in\n{out}");
        }
    }
}

#[test]
fn rig_check_json_has_the_documented_shape() {
    let v = check_json(&rigs_dir().join("humanoid20.toml"));
    assert_eq!(v["name"], "humanoid20");
    let servos = v["servos"].as_array().unwrap();
    assert_eq!(servos.len(), 20);
    for (k, s) in servos.iter().enumerate() {
        let obj = s.as_object().unwrap();
        let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["id", "max_deg", "max_vel_deg_s", "min_deg", "name"]);
        assert_eq!(s["id"].as_u64(), Some(k as u64 + 1));
        let (lo, hi) = (
            s["min_deg"].as_f64().unwrap(),
            s["max_deg"].as_f64().unwrap(),
        );
        assert!(lo <= 0.0 && 0.0 <= hi && lo < hi);
        assert!(s["max_vel_deg_s"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(servos[2]["name"], "left_shoulder_roll");
    assert!((servos[2]["max_deg"].as_f64().unwrap() - 170.0).abs() < 1e-3);
}

const MIMIC_URDF: &str = r#"<?xml version="1.0"?>
<robot name="gripper_arm">
  <link name="base"/><link name="upper"/><link name="lower"/><link name="wrist"/>
  <link name="finger_a"/><link name="finger_b"/><link name="slider"/><link name="spinner"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0.1 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.2345" upper="2.5" effort="2" velocity="3.3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="lower"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="2.61799" effort="2" velocity="4.71239"/>
  </joint>
  <joint name="wrist_mount" type="fixed">
    <parent link="lower"/><child link="wrist"/><origin xyz="0.15 0 0"/>
  </joint>
  <joint name="finger_a_joint" type="revolute">
    <parent link="wrist"/><child link="finger_a"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.8" effort="1" velocity="2"/>
  </joint>
  <joint name="finger_b_joint" type="revolute">
    <parent link="wrist"/><child link="finger_b"/><axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0" effort="1" velocity="2"/>
    <mimic joint="finger_a_joint" multiplier="-1"/>
  </joint>
  <joint name="rail" type="prismatic">
    <parent link="base"/><child link="slider"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.3" effort="5" velocity="0.2"/>
  </joint>
  <joint name="spin" type="continuous">
    <parent link="slider"/><child link="spinner"/><axis xyz="0 1 0"/>
  </joint>
</robot>
"#;

#[test]
fn rig_check_bare_urdf_lists_independent_revolute_joints_with_exact_limits() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("gripper_arm.urdf");
    std::fs::write(&p, MIMIC_URDF).unwrap();
    let v = check_json(&p);
    assert_eq!(v["name"], "gripper_arm");
    let servos = v["servos"].as_array().unwrap();
    let names: Vec<&str> = servos.iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["shoulder", "elbow", "finger_a_joint"],
        "mimic/prismatic/continuous excluded"
    );
    let expect = [
        (-1.2345f64, 2.5f64, 3.3f64),
        (-0.1, 2.61799, 4.71239),
        (0.0, 0.8, 2.0),
    ];
    for (s, (lo, hi, vel)) in servos.iter().zip(expect) {
        // The JSON carries the f32 degrees in their shortest exact form.
        assert_eq!(
            s["min_deg"].as_f64().unwrap() as f32,
            lo.to_degrees() as f32
        );
        assert_eq!(
            s["max_deg"].as_f64().unwrap() as f32,
            hi.to_degrees() as f32
        );
        assert_eq!(
            s["max_vel_deg_s"].as_f64().unwrap() as f32,
            vel.to_degrees() as f32
        );
    }
    assert_eq!(servos[1]["id"], 2);
    // The shipped humanoid URDF: all 20 joints, same limits as the TOML that uses it.
    let u = check_json(&rigs_dir().join("humanoid20.urdf"));
    let t = check_json(&rigs_dir().join("humanoid20.toml"));
    assert_eq!(u["servos"].as_array().unwrap().len(), 20);
    for (a, b) in u["servos"]
        .as_array()
        .unwrap()
        .iter()
        .zip(t["servos"].as_array().unwrap())
    {
        assert_eq!(a["name"], b["name"]);
        assert_eq!(a["min_deg"], b["min_deg"]);
        assert_eq!(a["max_deg"], b["max_deg"]);
    }
}

/// A small valid rig (TOML only) to corrupt one field at a time.
const GOOD: &str = r#"name = "two"
[defaults]
controller = { type = "dynamixel", model = "XL430-W250" }
max_vel_deg_s = 300
max_acc_deg_s2 = 3000

[poses]
wave = [10, 20]

[[servo]]
id = 1
name = "roll"
min_deg = -90
max_deg = 90
axis = [0, 0, 1]
drive = { limb = "left_upper_arm" }

[[servo]]
id = 2
name = "yaw"
min_deg = -45
max_deg = 45
drive = { joint = "left_hip", axis = "y" }
"#;

fn expect_rig_error(text: &str, file: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(file);
    std::fs::write(&p, text).unwrap();
    let o = run(&["rig", "check", p.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(!o.status.success(), "{file}: accepted:\n{text}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains(file), "error does not name the file: {err}");
    for n in needles {
        assert!(err.contains(n), "error lacks `{n}`: {err}");
    }
}

#[test]
fn rig_check_accepts_the_good_example() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("two.toml");
    std::fs::write(&p, GOOD).unwrap();
    let o = run(&["rig", "check", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn bad_rigs_give_one_line_errors_naming_file_and_field() {
    let cases: Vec<(String, &str, Vec<&str>)> = vec![
        (
            GOOD.replace("id = 2", "id = 1"),
            "dup_id.toml",
            vec!["id", "duplicate id 1"],
        ),
        (
            GOOD.replace("name = \"yaw\"", "name = \"roll\""),
            "dup_name.toml",
            vec!["duplicate name \"roll\""],
        ),
        (
            GOOD.replace("min_deg = -45", "min_deg = 50"),
            "min_max.toml",
            vec!["servo \"yaw\" (id 2).min_deg", "min_deg 50 > max_deg 45"],
        ),
        (
            GOOD.replace("max_vel_deg_s = 300", "max_vel_deg_s = 0"),
            "vel.toml",
            vec!["max_vel_deg_s", "must be positive"],
        ),
        (
            GOOD.replace("joint = \"left_hip\"", "joint = \"left_hipp\""),
            "joint.toml",
            vec!["drive.joint", "unknown SMPL joint `left_hipp`"],
        ),
        (
            GOOD.replace("axis = \"y\"", "axis = \"w\""),
            "axis.toml",
            vec!["drive.axis", "unknown axis `w`"],
        ),
        (
            GOOD.replace("left_upper_arm", "left_wing"),
            "limb.toml",
            vec!["drive.limb", "unknown limb `left_wing`"],
        ),
        (
            GOOD.replace("wave = [10, 20]", "wave = [10, 20, 30]"),
            "pose_len.toml",
            vec!["poses.wave", "3 values", "2 servos"],
        ),
        (
            GOOD.replace("wave = [10, 20]", "wave = [10, 80]"),
            "pose_range.toml",
            vec!["poses.wave", "outside"],
        ),
        (
            GOOD.replace("[[servo]]\nid = 2", "[[servo]\nid = 2"),
            "syntax.toml",
            vec!["syntax.toml:18:"],
        ),
        (
            GOOD.replace("min_deg = -45", "min_degs = -45"),
            "unknown_key.toml",
            vec!["unknown_key.toml:21:", "min_degs"],
        ),
        (
            GOOD.replace("max_deg = 90", "max_deg = 200"),
            "ticks.toml",
            vec!["max_deg", "outside what dynamixel"],
        ),
    ];
    for (text, file, needles) in &cases {
        expect_rig_error(text, file, needles);
    }
}

#[test]
fn bad_urdfs_and_urdf_backed_rigs_are_reported() {
    // Malformed XML: line of the problem.
    expect_rig_error(
        "<robot name=\"x\">\n  <link name=\"a\">\n</robot>\n",
        "broken.urdf",
        &["broken.urdf:3:", "malformed XML"],
    );
    // Unknown link.
    let bad = MIMIC_URDF.replace("<child link=\"lower\"/>", "<child link=\"nowhere\"/>");
    expect_rig_error(
        &bad,
        "links.urdf",
        &["links.urdf:10:", "unknown link `nowhere`"],
    );
    // A TOML asking for more range than its URDF allows.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("arm.urdf"), MIMIC_URDF).unwrap();
    let toml = "name = \"arm\"\nurdf = \"arm.urdf\"\n[defaults]\ncontroller = { type = \"dynamixel\", model = \"XL430-W250\" }\nmax_acc_deg_s2 = 3000\n\n[[servo]]\nid = 1\nname = \"shoulder\"\nmax_deg = 150\ndrive = { limb = \"left_upper_arm\" }\n";
    let p = dir.path().join("arm.toml");
    std::fs::write(&p, toml).unwrap();
    let o = run(&["rig", "check", p.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("arm.toml") && err.contains("max_deg") && err.contains("above the URDF limit"),
        "{err}"
    );
    // …and naming a mimic joint as a servo.
    let p2 = dir.path().join("arm2.toml");
    std::fs::write(
        &p2,
        toml.replace(
            "name = \"shoulder\"\nmax_deg = 150",
            "name = \"finger_b_joint\"",
        ),
    )
    .unwrap();
    let err = stderr(&run(&["rig", "check", p2.to_str().unwrap()]));
    assert!(
        err.contains("arm2.toml") && err.contains("mimics another joint"),
        "{err}"
    );
    // A missing file.
    let err = stderr(&run(&["rig", "check", "/nonexistent/rig.toml"]));
    assert!(
        err.contains("/nonexistent/rig.toml") && err.lines().count() == 1,
        "{err}"
    );
}

fn arm_up_clip(frames: usize) -> Motion {
    let poses: Vec<Pose> = (0..frames)
        .map(|t| {
            let mut p = Pose::rest();
            p.root = Vec3::new(0.0, 0.95, 0.0);
            let a = (t as f32 / frames as f32 * 2.0).min(1.0) * std::f32::consts::FRAC_PI_2;
            p.local[Joint::LeftShoulder.index()] = Mat3::from_rotation_z(a);
            p
        })
        .collect();
    Motion::from_poses(30.0, &poses).unwrap()
}

fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn retarget_writes_a_degree_csv_with_servo_columns() {
    let dir = tempfile::tempdir().unwrap();
    let motion = dir.path().join("arm_up.npy");
    retarget::write_npy(&motion, &arm_up_clip(60)).unwrap();
    let csv = dir.path().join("angles.csv");
    let rig = rigs_dir().join("humanoid20.toml");
    let o = run(&[
        "retarget",
        motion.to_str().unwrap(),
        "--rig",
        rig.to_str().unwrap(),
        "-o",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, rows) = read_csv(&csv);
    assert_eq!(header[0], "t_s");
    assert_eq!(header.len(), 21);
    assert_eq!(header[1], "head_pan");
    assert_eq!(header[3], "left_shoulder_roll");
    assert_eq!(rows.len(), 60);
    assert!(
        (rows[30][0] - 1.0).abs() < 1e-6,
        "t_s at frame 30: {}",
        rows[30][0]
    );
    // Arm raised to vertical and held: the left shoulder roll ends near +90 deg.
    let last = rows.last().unwrap();
    assert!(
        (last[3] - 90.0).abs() < 3.0,
        "left_shoulder_roll {}",
        last[3]
    );
    assert!(last[6].abs() < 1e-3, "right_shoulder_roll {}", last[6]);

    // --fps 60 resamples: twice the rows, 1/60 s apart.
    let csv60 = dir.path().join("angles60.csv");
    let o = run(&[
        "retarget",
        motion.to_str().unwrap(),
        "--rig",
        rig.to_str().unwrap(),
        "-o",
        csv60.to_str().unwrap(),
        "--fps",
        "60",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, rows60) = read_csv(&csv60);
    assert!((115..=121).contains(&rows60.len()), "{} rows", rows60.len());
    assert!((rows60[1][0] - 1.0 / 60.0).abs() < 1e-5);
}

#[test]
fn retarget_refuses_bare_urdf_and_bad_motion_files() {
    let dir = tempfile::tempdir().unwrap();
    let motion = dir.path().join("m.npy");
    retarget::write_npy(&motion, &arm_up_clip(5)).unwrap();
    let csv = dir.path().join("a.csv");
    let urdf = rigs_dir().join("humanoid20.urdf");
    let o = run(&[
        "retarget",
        motion.to_str().unwrap(),
        "--rig",
        urdf.to_str().unwrap(),
        "-o",
        csv.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("humanoid20.urdf")
            && err.contains("cannot retarget")
            && err.contains("no drive"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");

    let garbage = dir.path().join("garbage.npy");
    std::fs::write(&garbage, b"\x93NUMPY this is not an array").unwrap();
    let rig = rigs_dir().join("humanoid20.toml");
    let o = run(&[
        "retarget",
        garbage.to_str().unwrap(),
        "--rig",
        rig.to_str().unwrap(),
        "-o",
        csv.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("garbage.npy") && !err.contains("panicked"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

#[test]
fn retarget_reads_bvh_motion() {
    // A BVH written by the library's own exporter (SMPL skeleton) goes through the CLI.
    let dir = tempfile::tempdir().unwrap();
    let bvh = dir.path().join("clip.bvh");
    retarget::bvh::write_bvh(&bvh, &arm_up_clip(30), &retarget::Skeleton::smpl_neutral()).unwrap();
    let csv = dir.path().join("bvh.csv");
    let rig = rigs_dir().join("puppet.toml");
    let o = run(&[
        "retarget",
        bvh.to_str().unwrap(),
        "--rig",
        rig.to_str().unwrap(),
        "-o",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, rows) = read_csv(&csv);
    assert_eq!(header.len(), 10);
    assert_eq!(header[4], "left_shoulder_roll");
    assert_eq!(rows.len(), 30);
    assert!(rows.last().unwrap()[4] > 60.0, "{:?}", rows.last());
}

#[test]
fn shipped_rigs_are_addressable_by_name_from_any_directory() {
    let elsewhere = tempfile::tempdir().expect("temp dir");
    let in_dir = |args: &[&str]| {
        bin()
            .args(args)
            .current_dir(elsewhere.path())
            .output()
            .expect("run mathdance")
    };
    for (name, n) in [("humanoid20", 20), ("puppet", 9)] {
        let o = in_dir(&["rig", "check", name, "--json"]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("valid JSON");
        assert_eq!(v["servos"].as_array().map(Vec::len), Some(n), "{name}");
    }
    // retarget's default rig is the shipped humanoid20, so it works outside the repo too.
    let o = in_dir(&["retarget", "-o", "angles.csv"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(elsewhere.path().join("angles.csv").exists());
    // An unknown name is one line naming it and the rigs that do exist.
    let o = in_dir(&["rig", "check", "humanoid21"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("humanoid21") && err.contains("humanoid20, puppet"),
        "{err}"
    );
}
