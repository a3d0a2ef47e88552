//! The physics-simulated rig: standing still, mounted rigs, the engine's kinematics
//! against the rig's own, determinism, and the bus in front of it.

use driver::bus::physics::{physics_bus, PhysicsOptions, PhysicsRig, TELEMETRY_COLUMNS};
use driver::bus::{ServoBus, SimBusOptions};
use driver::clock::{Clock, SimClock};
use glam::{Mat3, Vec3};
use retarget::mapping::RigKinematics;
use retarget::rig::Rig;
use std::sync::Arc;

fn rig(name: &str) -> Rig {
    Rig::open(name).unwrap()
}

#[test]
fn humanoid20_holds_its_rest_pose_for_30_s() {
    let rig = rig("humanoid20");
    let mut p = PhysicsRig::new(&rig, PhysicsOptions::default()).unwrap();
    p.set_goals_deg(&rig.rest_pose_deg());
    p.set_torque(true);
    p.step_to(30.0);
    let s = p.physics_summary();
    assert!(!s.fell, "{s:?}");
    assert!(s.max_trunk_tilt_deg < 3.0, "{s:?}");
    assert!(s.max_foot_slip_m < 0.005, "{s:?}");
    assert_eq!(s.self_contact_substeps, 0, "{s:?}");
    assert_eq!(s.substeps, 30_000);
    // It stands at its height: base 0.376 m over the floor (ankle 0.352 m under the
    // base, soles 2.4 cm under the ankles), sagging less than a centimetre.
    let st = p.state();
    assert!((st.base_height_m - 0.3765).abs() < 0.01, "{st:?}");
    // Standing still, the measured centre of pressure lies under the COM, well inside
    // the two soles (the polygon's half-length is 45 mm; the rest COM sits near its
    // middle), not on an edge.
    assert!(st.cop_margin_m > 0.015 && st.cop_margin_m < 0.045, "{st:?}");
}

#[test]
fn without_torque_a_standing_rig_collapses_and_is_seen_to_fall() {
    // The check that the fall detector can fire: limp servos cannot hold the body up.
    let rig = rig("humanoid20");
    let mut p = PhysicsRig::new(&rig, PhysicsOptions::default()).unwrap();
    p.step_to(3.0);
    let s = p.physics_summary();
    assert!(s.min_base_height_m < 0.3, "{s:?}");
    assert!(s.fell && s.fell_at_s.is_some_and(|t| t < 3.0), "{s:?}");
}

#[test]
fn the_factory_gain_lets_humanoid20_sag_over() {
    // At the XL430's factory Position P Gain the ankles are softer than gravity's pull
    // on the 0.36 m-high centre of mass: the reason the default is 4 × (see the decision
    // record).
    let rig = rig("humanoid20");
    let opts = PhysicsOptions {
        position_p_gain: driver::bus::physics::motor::FACTORY_POSITION_P_GAIN,
        ..PhysicsOptions::default()
    };
    let mut p = PhysicsRig::new(&rig, opts).unwrap();
    p.set_torque(true);
    p.step_to(4.0);
    assert!(p.physics_summary().fell, "{:?}", p.physics_summary());
}

#[test]
fn a_mounted_puppet_never_falls_whatever_it_is_told() {
    let rig = rig("puppet");
    let mut p = PhysicsRig::new(&rig, PhysicsOptions::default()).unwrap();
    p.set_torque(true);
    let n = rig.servos.len();
    for k in 0..40 {
        // Throw every servo to one end of its range and back, every 0.25 s.
        let goals: Vec<f32> = rig
            .servos
            .iter()
            .map(|s| if k % 2 == 0 { s.max_deg } else { s.min_deg })
            .collect();
        p.set_goals_deg(&goals);
        p.step_to(f64::from(k + 1) * 0.25);
    }
    // Then hold the low ends for a second.
    let low: Vec<f32> = rig.servos.iter().map(|s| s.min_deg).collect();
    p.set_goals_deg(&low);
    p.step_to(11.0);
    let s = p.physics_summary();
    assert_eq!(s.support, "mounted");
    assert!(!s.fell && s.fell_at_s.is_none(), "{s:?}");
    // The base is fixed: it has not moved or turned.
    assert!(s.max_trunk_tilt_deg < 1e-3, "{s:?}");
    assert!((p.state().base_height_m - 1.0).abs() < 1e-5);
    // And the servos did move (the motors work on hobby-servo twins too).
    let mut q = vec![0.0; n];
    p.joint_angles_deg(&mut q);
    let moved = q
        .iter()
        .zip(&rig.servos)
        .filter(|(a, s)| (**a - s.min_deg).abs() < 5.0)
        .count();
    assert_eq!(moved, n, "{q:?}");
}

#[test]
fn engine_link_poses_are_the_rigs_forward_kinematics() {
    // Mounted, no gravity: move to a pose, then the engine's link frames must be the rig
    // model's FK of the joint angles it reports (joint frames, axes and signs agree).
    let mut rig = rig("humanoid20");
    rig.support = retarget::Support::Mounted;
    let opts = PhysicsOptions {
        gravity_m_s2: 0.0,
        ..PhysicsOptions::default()
    };
    let mut p = PhysicsRig::new(&rig, opts).unwrap();
    let pose: Vec<f32> = rig
        .servos
        .iter()
        .enumerate()
        .map(|(i, s)| s.clamp_deg(if i % 2 == 0 { 12.0 } else { 6.0 }))
        .collect();
    p.set_goals_deg(&pose);
    p.set_torque(true);
    p.step_to(2.0);
    let n = rig.servos.len();
    let mut q = vec![0.0; n];
    p.joint_angles_deg(&mut q);
    for (a, g) in q.iter().zip(&pose) {
        assert!((a - g).abs() < 3.0, "reached {q:?}, asked {pose:?}");
    }
    let links = n + 1;
    let (mut rot, mut pos) = (vec![Mat3::IDENTITY; links], vec![Vec3::ZERO; links]);
    p.link_poses(&mut rot, &mut pos);
    let (mut r2, mut p2) = (vec![Mat3::IDENTITY; links], vec![Vec3::ZERO; links]);
    let kin = RigKinematics::new(&rig);
    kin.link_poses(rot[0], pos[0], &q, &mut r2, &mut p2);
    for k in 0..links {
        assert!(
            (pos[k] - p2[k]).length() < 1e-4,
            "link {k}: {} vs {}",
            pos[k],
            p2[k]
        );
        let d = (rot[k] * Vec3::Z).dot(r2[k] * Vec3::Z);
        assert!(d > 0.9999, "link {k}");
    }
}

/// A crouch and back, twice: the same goals give the same states, bit for bit.
fn crouch_run() -> Vec<(f32, f32, f32)> {
    let rig = rig("humanoid20");
    let mut p = PhysicsRig::new(&rig, PhysicsOptions::default()).unwrap();
    p.set_torque(true);
    let idx = |n: &str| rig.servo_by_name(n).unwrap().0;
    let mut out = Vec::new();
    for k in 0..100 {
        let t = f64::from(k) * 0.02;
        let a = (30.0 * (1.0 - (t * 3.0).cos())) as f32;
        let mut goals = rig.rest_pose_deg();
        for side in ["left", "right"] {
            goals[idx(&format!("{side}_hip_pitch"))] = a;
            goals[idx(&format!("{side}_knee"))] = 2.0 * a;
            goals[idx(&format!("{side}_ankle_pitch"))] = a;
        }
        p.set_goals_deg(&goals);
        p.step_to(t + 0.02);
        let s = p.state();
        out.push((s.trunk_tilt_deg, s.base_height_m, s.foot_slip_m));
    }
    out
}

#[test]
fn the_same_goals_give_the_same_motion() {
    let a = crouch_run();
    let b = crouch_run();
    assert_eq!(a, b);
    // The crouch did lower the body (the run is not trivially still).
    let low = a.iter().map(|s| s.1).fold(f32::MAX, f32::min);
    assert!(low < 0.36, "{low}");
}

#[test]
fn the_physics_bus_reads_back_physics_and_reports_its_columns() {
    let rig = rig("humanoid20");
    let clock = SimClock::new();
    let c: Arc<dyn Clock> = Arc::new(clock.clone());
    let mut bus =
        physics_bus(&rig, c, PhysicsOptions::default(), SimBusOptions::default()).unwrap();
    assert!(bus.describe().starts_with("physics"), "{}", bus.describe());
    assert_eq!(bus.extra_telemetry_columns(), &TELEMETRY_COLUMNS[..]);
    bus.set_torque(true).unwrap();
    let (i, _) = rig.servo_by_name("left_shoulder_roll").unwrap();
    let mut goals = rig.rest_pose_deg();
    goals[i] = 60.0;
    bus.write_positions_deg(&goals).unwrap();
    clock.sleep_until(clock.now_s() + 1.0);
    let mut pos = vec![0.0; rig.servos.len()];
    bus.read_positions_deg(&mut pos).unwrap();
    // The arm got there (within the loop's droop under the arm's weight and a tick).
    assert!((pos[i] - 60.0).abs() < 4.0, "{pos:?}");
    let mut extra = [0.0f32; 5];
    bus.extra_telemetry(&mut extra);
    assert!(
        extra[0] < 5.0 && (extra[1] - 0.376).abs() < 0.01,
        "{extra:?}"
    );
    let s = bus.physics_summary().unwrap();
    assert!(!s.fell && s.simulated_s > 0.99, "{s:?}");
}

#[test]
fn a_rig_without_a_body_is_refused_with_one_line() {
    let rig = driver::bus::sim::xl430_rig(3);
    let e = PhysicsRig::new(&rig, PhysicsOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("has no body") && !e.contains('\n'), "{e}");
    let bad = PhysicsOptions {
        substep_hz: 10.0,
        ..PhysicsOptions::default()
    };
    let e = PhysicsRig::new(&Rig::open("puppet").unwrap(), bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("substep_hz"), "{e}");
}

/// humanoid20 standing at rest gets a kick (both ankles pitched by `kick_deg` for
/// 80 ms, then back), then stands on for 3 s, its goals set at 50 Hz as the output loop
/// does, with the ankles' gyro damping at `gain_s` (0: open loop) from the plant's
/// gyro. Returns the trunk tilt (degrees) per tick after the kick, and whether it fell.
fn kicked(kick_deg: f32, gain_s: f32) -> (Vec<f32>, bool) {
    use driver::bus::sim::Plant;
    use retarget::stabilizer::GyroDamping;
    let rig = rig("humanoid20");
    let mut p = PhysicsRig::new(&rig, PhysicsOptions::default()).unwrap();
    let rest = rig.rest_pose_deg();
    let mut damping = GyroDamping::new(&rig, gain_s);
    let ankles: Vec<usize> = ["left_ankle_pitch", "right_ankle_pitch"]
        .iter()
        .map(|n| rig.servo_by_name(n).unwrap().0)
        .collect();
    p.set_torque(true);
    p.set_goals_deg(&rest);
    p.step_to(1.0);
    let mut offsets = vec![0.0f32; rest.len()];
    let mut tilt = Vec::new();
    let mut t = 1.0;
    while t < 4.1 {
        let mut goal = rest.clone();
        if t < 1.08 {
            for &a in &ankles {
                goal[a] += kick_deg;
            }
        }
        if let (Some(d), Some(w)) = (damping.as_mut(), p.gyro_rad_s()) {
            d.offsets_deg(&goal, w, &mut offsets);
            for (g, o) in goal.iter_mut().zip(&offsets) {
                *g += o;
            }
        }
        p.set_goals_deg(&goal);
        t += 0.02;
        p.step_to(t);
        if t > 1.08 {
            tilt.push(p.state().trunk_tilt_deg);
        }
    }
    (tilt, p.physics_summary().fell)
}

#[test]
fn gyro_damping_at_the_ankles_calms_a_kicked_rig() {
    // Open loop, a kicked humanoid20 rocks on its soles for seconds; with the damping
    // the rocking dies out. The last second of the three after the kick, the trunk
    // tilt's swing (max − min; a slid foot may leave a static lean):
    let last_s = |tilt: &[f32]| {
        let w = &tilt[tilt.len() - 50..];
        let (lo, hi) = w.iter().fold((f32::INFINITY, 0.0f32), |(lo, hi), t| {
            (lo.min(*t), hi.max(*t))
        });
        hi - lo
    };
    for kick in [4.0, 8.0] {
        let (open, fell_open) = kicked(kick, 0.0);
        let (damped, fell_damped) = kicked(kick, retarget::stabilizer::DEFAULT_GAIN_S);
        let (o, d) = (last_s(&open), last_s(&damped));
        eprintln!("kick {kick}°: last-second tilt swing open loop {o:.2}°, damped {d:.2}°");
        assert!(!fell_open && !fell_damped);
        assert!(o > 0.3, "open loop does not rock: {o}");
        assert!(d < 0.25 * o, "damped {d} vs open loop {o}");
    }
}

#[test]
fn the_gyro_board_on_the_bus_reads_the_trunks_rotation() {
    // humanoid20 limp: it falls, and the gyro read over the bus (id 200, int16 rates)
    // follows the engine's base rotation within a register unit.
    let rig = rig("humanoid20");
    let clock = SimClock::new();
    let c: Arc<dyn Clock> = Arc::new(clock.clone());
    let mut bus =
        physics_bus(&rig, c, PhysicsOptions::default(), SimBusOptions::default()).unwrap();
    let at_rest = bus.read_gyro_rad_s().unwrap().unwrap();
    assert!(at_rest.length() < 0.01, "{at_rest}");
    let unit = rig.imu.unwrap().gyro_dps_per_unit.to_radians();
    let mut fastest = 0.0f32;
    for k in 1..=60 {
        clock.sleep_until(f64::from(k) * 0.025);
        let read = bus.read_gyro_rad_s().unwrap().unwrap();
        let truth = {
            let d = driver::bus::sim::lock(bus.device());
            d.plant().and_then(|p| p.gyro_rad_s()).unwrap()
        };
        assert!(
            (read - truth).abs().max_element() <= unit,
            "{read} vs {truth}"
        );
        fastest = fastest.max(read.length());
    }
    assert!(
        fastest > 1.0,
        "the falling trunk turned at most {fastest} rad/s"
    );
    assert!(bus.physics_summary().unwrap().fell);
}

#[test]
fn a_gyro_board_that_does_not_answer_leaves_the_rig_open_loop() {
    use driver::bus::sim::FaultSpec;
    let rig = rig("humanoid20");
    let c: Arc<dyn Clock> = Arc::new(SimClock::new());
    let opts = SimBusOptions {
        faults: FaultSpec::parse("dead=200@0").unwrap(),
        ..SimBusOptions::default()
    };
    let mut bus = physics_bus(&rig, c, PhysicsOptions::default(), opts).unwrap();
    // The bus opened (the servos answer); the gyro is not read.
    assert_eq!(bus.read_gyro_rad_s().unwrap(), None);
    // A rig without the board in its file: nothing is read either.
    let mut open_loop = rig.clone();
    open_loop.imu = None;
    let c: Arc<dyn Clock> = Arc::new(SimClock::new());
    let mut bus = physics_bus(
        &open_loop,
        c,
        PhysicsOptions::default(),
        SimBusOptions::default(),
    )
    .unwrap();
    assert_eq!(bus.read_gyro_rad_s().unwrap(), None);
}
