//! Defence in depth: whatever the producer sends (NaN, infinities, huge jumps, time going
//! backwards, wrong lengths), no command leaves the rig's bounds.
#![allow(clippy::needless_range_loop)] // servo indices address several parallel arrays

use crate::output_common;

use driver::output::guard::{Guard, ServoLimits};
use driver::output::{OutputLoop, TimedTargets};
use output_common::*;
use proptest::prelude::*;

fn garbage_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => -200.0f32..200.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => prop::num::f32::ANY,
        1 => Just(1e30f32),
    ]
}

fn garbage_frame() -> impl Strategy<Value = (f64, Vec<f32>)> {
    (
        prop_oneof![4 => 0.0f64..0.1, 1 => -0.5f64..0.0, 1 => Just(f64::NAN)],
        prop_oneof![
            8 => prop::collection::vec(garbage_value(), 3),
            1 => prop::collection::vec(garbage_value(), 0..6),
        ],
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn loop_commands_stay_within_limits_whatever_is_sent(
        frames in prop::collection::vec(garbage_frame(), 1..80),
        rate in prop_oneof![Just(50.0), Just(100.0), Just(200.0)],
        start in prop::collection::vec(-300.0f32..300.0, 3),
    ) {
        let (_sim, clock) = sim_clock();
        let (bus, h) = fake_bus(&start, &clock);
        let handle = OutputLoop::spawn(bus, rig("drop", 30.0), clock, cfg(rate)).unwrap();
        let tx = handle.sender();
        // Frame times advance by a random step (sometimes backwards or NaN).
        let mut t = 0.0f64;
        for (dt, deg) in &frames {
            t = if dt.is_nan() { f64::NAN } else { (if t.is_nan() { 0.0 } else { t }) + dt };
            if let Ok(f) = TimedTargets::new(t, deg) {
                while let Err(driver::output::SendError::Full(_)) = tx.try_send(f.clone()) {
                    std::thread::sleep(std::time::Duration::from_micros(100));
                }
            }
        }
        tx.finish();
        let report = handle.wait().unwrap();
        prop_assert!(report.torque_off);
        let writes = h.state().writes.clone();
        assert_within_limits(&writes, 1.0 / rate);
        // It ended at rest.
        let last = &writes.last().unwrap().1;
        for i in 0..3 {
            prop_assert!((last[i] - REST[i]).abs() < 0.01);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn guard_alone_never_exceeds_bounds(
        targets in prop::collection::vec((garbage_value(), 0.0f32..1.5), 1..400),
        start in -300.0f32..300.0,
        min in -180.0f32..0.0,
        span in 0.0f32..300.0,
        vel in 1.0f32..1000.0,
        acc in 10.0f32..20000.0,
        dt in prop_oneof![Just(0.005), Just(0.01), Just(0.02)],
    ) {
        let l = ServoLimits { min_deg: min, max_deg: min + span, max_vel_deg_s: vel, max_acc_deg_s2: acc };
        let mut g = Guard::new(&[l], dt, &[start]);
        let mut x0 = f64::from(g.command(0));
        let mut v0 = 0.0f64;
        for (k, (t, frac)) in targets.iter().enumerate() {
            let x = if k % 17 == 16 { g.hold(0) } else { g.step(0, *t, *frac) };
            prop_assert!(x >= l.min_deg && x <= l.max_deg, "x {x}");
            // Commands are f32: allow their rounding (one ulp at the range's largest
            // magnitude, per difference) on top of the bounds.
            let ulp = f64::from(f32::EPSILON) * f64::from(min.abs().max((min + span).abs()).max(1.0));
            let v = (f64::from(x) - x0) / dt;
            prop_assert!(v.abs() <= f64::from(vel) * (1.0 + 1e-6) + 2.0 * ulp / dt, "v {v} > {vel}");
            let a = (v - v0) / dt;
            prop_assert!(a.abs() <= f64::from(acc) * (1.0 + 1e-6) + 4.0 * ulp / (dt * dt), "a {a} > {acc} at {k}: x {x} x0 {x0} v {v} v0 {v0} t {t} frac {frac}");
            x0 = f64::from(x);
            v0 = v;
        }
    }
}
