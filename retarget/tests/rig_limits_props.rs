//! Property tests: whatever goes in (random targets, NaN, ±inf, huge values, garbage
//! rotations), what comes out of the limits stays inside position, velocity and
//! acceleration bounds.

use glam::{Mat3, Vec3};
use proptest::prelude::*;
use retarget::limits::LimitFilter;
use retarget::mapping::Retargeter;
use retarget::rig::Rig;
use retarget::{Motion, Pose, Skeleton, FRAME_DIMS};
use std::path::PathBuf;

fn rig_file(name: &str) -> Rig {
    Rig::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../configs/rigs")
            .join(name),
    )
    .unwrap()
}

/// A rig with the given per-servo (min, max, vel, acc), built from a TOML string.
fn synthetic_rig(specs: &[(f32, f32, f32, f32)]) -> Rig {
    let mut t = String::from("name = \"synthetic\"\n[defaults]\ncontroller = { type = \"dynamixel\", model = \"X\", ticks_per_rev = 4096 }\n");
    for (i, (lo, hi, v, a)) in specs.iter().enumerate() {
        t += &format!(
            "[[servo]]\nid = {}\nname = \"s{i}\"\nmin_deg = {lo}\nmax_deg = {hi}\nmax_vel_deg_s = {v}\nmax_acc_deg_s2 = {a}\n",
            i + 1
        );
    }
    Rig::from_toml_str(
        &t,
        std::path::Path::new("."),
        std::path::Path::new("synthetic.toml"),
    )
    .unwrap()
}

/// Check a trajectory (rows of servo angles, starting at rest from `start`).
fn assert_within_limits(
    rig: &Rig,
    start: &[f32],
    rows: &[Vec<f32>],
    dt: f32,
) -> Result<(), TestCaseError> {
    let dt = f64::from(dt);
    for (k, s) in rig.servos.iter().enumerate() {
        let (vmax, amax) = (f64::from(s.max_vel_deg_s), f64::from(s.max_acc_deg_s2));
        // f32 output rounding: a few ulps of the largest angle, through the differences.
        let ulp = 8.0 * f64::from(f32::EPSILON) * 180.0;
        let vtol = vmax * 1e-5 + ulp / dt;
        let atol = amax * 1e-5 + 2.0 * ulp / (dt * dt);
        let (mut p1, mut p2) = (f64::from(start[k]), f64::from(start[k]));
        for (t, row) in rows.iter().enumerate() {
            let p = f64::from(row[k]);
            prop_assert!(p.is_finite(), "{} frame {t}: {p}", s.name);
            prop_assert!(
                row[k] >= s.min_deg && row[k] <= s.max_deg,
                "{} frame {t}: {p} outside [{}, {}]",
                s.name,
                s.min_deg,
                s.max_deg
            );
            let v = (p - p1) / dt;
            prop_assert!(
                v.abs() <= vmax + vtol,
                "{} frame {t}: velocity {v} > {vmax}",
                s.name
            );
            let a = (p - 2.0 * p1 + p2) / (dt * dt);
            prop_assert!(
                a.abs() <= amax + atol,
                "{} frame {t}: acceleration {a} > {amax}",
                s.name
            );
            p2 = p1;
            p1 = p;
        }
    }
    Ok(())
}

fn garbage_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => -400.0f32..400.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => prop::num::f32::ANY,
        1 => Just(1e30f32),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// The upper limit stays below 179.912°: a 4096-tick controller centred at 2048 has
    /// no tick for 180°, and the rig file rightly refuses it.
    #[test]
    fn limit_filter_output_respects_all_limits(
        specs in prop::collection::vec((-180.0f32..0.0, 0.0f32..179.9, 5.0f32..1000.0, 50.0f32..20000.0), 1..5),
        dt_pick in 0usize..3,
        targets in prop::collection::vec(prop::collection::vec(garbage_value(), 5), 1..120),
        start in prop::collection::vec(-200.0f32..200.0, 5),
        use_reset in any::<bool>(),
    ) {
        let rig = synthetic_rig(&specs);
        let dt = [1.0 / 30.0, 1.0 / 50.0, 1.0 / 100.0][dt_pick];
        let n = specs.len();
        let mut f = LimitFilter::new(&rig, dt);
        let mut out = vec![0.0f32; n];
        let mut rows = Vec::new();
        let start_pos: Vec<f32>;
        if use_reset {
            f.reset(&start[..n]);
            start_pos = start[..n].iter().zip(&rig.servos).map(|(v, s)| s.clamp_deg(*v)).collect();
        } else {
            // The first call initialises at the first (soft-saturated) target, at rest.
            f.apply(&targets[0][..n], &mut out);
            start_pos = out.clone();
            for (v, s) in out.iter().zip(&rig.servos) {
                prop_assert!(*v >= s.min_deg && *v <= s.max_deg);
            }
        }
        for t in &targets {
            f.apply(&t[..n], &mut out);
            rows.push(out.clone());
        }
        assert_within_limits(&rig, &start_pos, &rows, dt)?;
    }

    #[test]
    fn garbage_motion_retargets_within_humanoid_limits(
        frames in prop::collection::vec(prop::collection::vec(prop_oneof![4 => -2.0f32..2.0, 1 => -1e6f32..1e6, 1 => Just(0.0f32)], FRAME_DIMS), 2..40),
    ) {
        let rig = rig_file("humanoid20.toml");
        let data: Vec<f32> = frames.concat();
        let m = Motion::new(30.0, data).unwrap();
        let a = Retargeter::new(&rig, &Skeleton::smpl_neutral()).motion_deg(&m);
        let rows: Vec<Vec<f32>> = (0..a.num_frames()).map(|t| a.frame(t).to_vec()).collect();
        assert_within_limits(&rig, &rig.rest_pose_deg(), &rows, 1.0 / 30.0)?;
    }

    #[test]
    fn nan_and_huge_rotations_through_frame_deg_stay_within_puppet_limits(
        seq in prop::collection::vec((garbage_value(), garbage_value(), garbage_value(), 0usize..24), 1..60),
    ) {
        let rig = rig_file("puppet.toml");
        let mut r = Retargeter::new(&rig, &Skeleton::smpl_neutral());
        let mut f = LimitFilter::new(&rig, 1.0 / 30.0);
        f.reset(&rig.rest_pose_deg());
        let n = rig.servos.len();
        let (mut raw, mut out) = (vec![0.0; n], vec![0.0; n]);
        let mut rows = Vec::new();
        let mut pose = Pose::rest();
        for (x, y, z, j) in seq {
            // Not even a rotation: arbitrary (possibly NaN/inf) matrix entries.
            pose.local[j] = Mat3::from_cols(Vec3::new(x, y, z), Vec3::new(z, x, y), Vec3::new(y, z, x));
            pose.root = Vec3::new(x, y, z);
            r.frame_deg(&pose, &mut raw);
            f.apply(&raw, &mut out);
            rows.push(out.clone());
        }
        assert_within_limits(&rig, &rig.rest_pose_deg(), &rows, 1.0 / 30.0)?;
    }
}

#[test]
fn step_to_the_limit_brakes_in_time_and_lags_at_most_one_frame_when_slow() {
    let rig = synthetic_rig(&[(-90.0, 90.0, 300.0, 3000.0)]);
    let dt = 1.0 / 30.0;
    let mut f = LimitFilter::new(&rig, dt);
    f.reset(&[0.0]);
    let mut out = [0.0f32];
    let mut peak = f32::MIN;
    for _ in 0..90 {
        f.apply(&[1e9], &mut out);
        peak = peak.max(out[0]);
    }
    assert!(peak <= 90.0, "overshot {peak}");
    assert!(out[0] > 85.0, "soft-saturated end {}", out[0]);
    // A slow ramp (30 deg/s) is followed with one frame of lag.
    let mut f = LimitFilter::new(&rig, dt);
    f.reset(&[0.0]);
    let mut last = 0.0;
    for k in 1..=60 {
        let target = k as f32 * 1.0;
        f.apply(&[target], &mut out);
        last = target - out[0];
    }
    assert!((last - 1.0).abs() < 0.05, "lag {last} deg at 1 deg/frame");
}
