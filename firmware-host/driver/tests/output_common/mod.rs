//! Shared helpers of the output-loop tests: a small rig, simulated time, a dance.
#![allow(clippy::needless_range_loop)] // servo indices address several parallel arrays
#![allow(dead_code)]

use driver::clock::{Clock, SimClock};
use driver::output::testing::{FakeBus, FakeBusHandle};
use driver::output::{OutputConfig, OutputHandle, OutputLoop, TimedTargets};
use retarget::rig::Rig;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Limits of the test rig (servo order a, b, c).
pub const MIN: [f32; 3] = [-90.0, -45.0, 0.0];
pub const MAX: [f32; 3] = [90.0, 45.0, 120.0];
pub const VEL: [f32; 3] = [100.0, 200.0, 150.0];
pub const ACC: [f32; 3] = [1000.0, 3000.0, 2000.0];
pub const REST: [f32; 3] = [0.0, 10.0, 30.0];

/// A three-servo rig with the limits above.
pub fn rig(on_fault: &str, latency_ms: f32) -> Rig {
    let mut text = format!(
        "name = \"trio\"\nactuator_latency_ms = {latency_ms}\non_fault = \"{on_fault}\"\n\n\
         [defaults]\ncontroller = {{ type = \"dynamixel\", model = \"XL430-W250\", ticks_per_rev = 4096, center_ticks = 2048 }}\n\n\
         [poses]\nrest = [{}, {}, {}]\nwave = [45, -20, 100]\n",
        REST[0], REST[1], REST[2]
    );
    for (i, name) in ["a", "b", "c"].iter().enumerate() {
        text.push_str(&format!(
            "\n[[servo]]\nid = {}\nname = \"{name}\"\nmin_deg = {}\nmax_deg = {}\nmax_vel_deg_s = {}\nmax_acc_deg_s2 = {}\n",
            i + 1,
            MIN[i],
            MAX[i],
            VEL[i],
            ACC[i]
        ));
    }
    Rig::from_toml_str(&text, Path::new("."), Path::new("trio.toml")).expect("test rig parses")
}

/// A simulated clock, as both its concrete type and a trait object.
pub fn sim_clock() -> (SimClock, Arc<dyn Clock>) {
    let c = SimClock::new();
    (c.clone(), Arc::new(c))
}

/// A fake bus whose servos start at `start`.
pub fn fake_bus(start: &[f32], clock: &Arc<dyn Clock>) -> (Box<FakeBus>, FakeBusHandle) {
    let (b, h) = FakeBus::new(start, clock.clone());
    (Box::new(b), h)
}

/// A config at `rate_hz` with the defaults otherwise.
pub fn cfg(rate_hz: f64) -> OutputConfig {
    OutputConfig {
        rate_hz,
        ..OutputConfig::default()
    }
}

/// A dance within limits: each servo sways around its rest pose.
pub fn dance(t: f64) -> [f32; 3] {
    let s = |f: f64, a: f32| a * ((t * f * std::f64::consts::TAU).sin() as f32);
    [
        REST[0] + s(0.5, 20.0),
        REST[1] + s(0.7, 15.0),
        REST[2] + s(0.3, 25.0),
    ]
}

/// Sends `f(t)` at 30 fps for `t` in `[0, until_s]`, retrying while the queue is full
/// (the simulated loop waits for the producer), then marks the end of the stream if
/// `finish`.
pub fn feed(handle: &OutputHandle, until_s: f64, finish: bool, f: impl Fn(f64) -> Vec<f32>) {
    let tx = handle.sender();
    let mut k = 0u64;
    loop {
        let t = k as f64 / 30.0;
        if t > until_s {
            break;
        }
        let mut frame = TimedTargets::new(t, &f(t)).expect("fits");
        loop {
            match tx.try_send(frame) {
                Ok(()) => break,
                Err(driver::output::SendError::Full(back)) => {
                    frame = back;
                    std::thread::sleep(Duration::from_micros(200));
                }
                Err(driver::output::SendError::Closed(_)) => return,
            }
        }
        k += 1;
    }
    if finish {
        tx.finish();
    }
}

/// Waits (real time, bounded) until `cond` holds.
pub fn wait_until(mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(t0.elapsed() < Duration::from_secs(20), "timed out waiting");
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Every recorded write is within the rig's position, velocity and acceleration bounds.
pub fn assert_within_limits(writes: &[(f64, Vec<f32>)], dt: f64) {
    for (k, (t, w)) in writes.iter().enumerate() {
        for i in 0..3 {
            assert!(
                w[i] >= MIN[i] && w[i] <= MAX[i],
                "write {k} at {t}: servo {i} = {} outside [{}, {}]",
                w[i],
                MIN[i],
                MAX[i]
            );
        }
    }
    // Velocity and acceleration over consecutive ticks (writes one period apart).
    for k in 1..writes.len() {
        let gap = writes[k].0 - writes[k - 1].0;
        if (gap - dt).abs() > 1e-6 {
            continue; // a reconnect gap: no continuity to check across it
        }
        for i in 0..3 {
            let v = f64::from(writes[k].1[i] - writes[k - 1].1[i]) / dt;
            assert!(
                v.abs() <= f64::from(VEL[i]) * 1.0001 + 1e-3,
                "write {k}: servo {i} speed {v} > {}",
                VEL[i]
            );
            if k >= 2 && (writes[k - 1].0 - writes[k - 2].0 - dt).abs() <= 1e-6 {
                let v0 = f64::from(writes[k - 1].1[i] - writes[k - 2].1[i]) / dt;
                let a = (v - v0) / dt;
                assert!(
                    a.abs() <= f64::from(ACC[i]) * 1.001 + 1.0,
                    "write {k}: servo {i} acceleration {a} > {}",
                    ACC[i]
                );
            }
        }
    }
}

/// Spawns the loop on a fresh fake bus at `start` under simulated time.
pub fn spawn_sim(
    rig: Rig,
    start: &[f32],
    cfg: OutputConfig,
) -> (OutputHandle, FakeBusHandle, SimClock) {
    let (sim, clock) = sim_clock();
    let (bus, h) = fake_bus(start, &clock);
    let handle = OutputLoop::spawn(bus, rig, clock, cfg).expect("loop starts");
    (handle, h, sim)
}
