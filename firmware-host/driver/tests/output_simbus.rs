//! The output loop on the simulated XL430 rig (real Protocol 2.0 bytes in memory) under
//! simulated time: 60 s runs with each fault kind injected, Ctrl-C mid-run.

use driver::bus::sim::lock;
use driver::bus::sim::SharedDevice;
use driver::bus::sim::{xl430_rig, FaultSpec};
use driver::bus::sim_bus::{SimBus, SimBusOptions};
use driver::clock::{Clock, SimClock};
use driver::output::testing::{RecordingBus, WriteLog};
use driver::output::{EndReason, OutputConfig, OutputLoop, RunReport, SendError, TimedTargets};
use retarget::rig::Rig;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

const N: usize = 6;
const RATE: f64 = 50.0;

fn dance(t: f64, i: usize) -> f32 {
    // ±60° at up to ~190 °/s: inside the rig's 300 °/s, but with real acceleration.
    60.0 * ((t * 0.5 * std::f64::consts::TAU + i as f64).sin() as f32)
}

struct Run {
    report: RunReport,
    writes: Vec<(f64, Vec<f32>, bool)>,
    device: SharedDevice,
    rig: Rig,
}

/// `seconds` of dance on a simulated rig with `faults`; `stop_at` sets the stop flag (as
/// Ctrl-C does) at that simulated time instead of ending the stream.
fn run(faults: &str, seconds: f64, stop_at: Option<f64>) -> Run {
    let sim = SimClock::new();
    let clock: Arc<dyn Clock> = Arc::new(sim.clone());
    let rig = xl430_rig(N);
    let opts = SimBusOptions {
        faults: FaultSpec::parse(faults).expect("fault spec"),
        ..SimBusOptions::default()
    };
    let bus = SimBus::new(&rig, clock.clone(), opts).expect("sim bus");
    let device = bus.device().clone();
    let (bus, log): (_, WriteLog) = RecordingBus::new(bus, clock.clone());
    let flag = Arc::new(AtomicBool::new(false));
    let cfg = OutputConfig {
        rate_hz: RATE,
        stop_flag: Some(flag.clone()),
        ..OutputConfig::default()
    };
    let handle = OutputLoop::spawn(Box::new(bus), rig.clone(), clock, cfg).expect("spawn");
    let tx = handle.sender();
    let mut k = 0u64;
    let mut deg = [0.0f32; N];
    loop {
        let t = k as f64 / 30.0;
        if t > seconds || tx.is_closed() {
            break;
        }
        if stop_at.is_some_and(|s| sim.now_s() >= s) {
            flag.store(true, Ordering::Release);
            break;
        }
        for (i, d) in deg.iter_mut().enumerate() {
            *d = dance(t, i);
        }
        let f = TimedTargets::new(t, &deg).unwrap();
        match tx.try_send(f) {
            Ok(()) => k += 1,
            Err(SendError::Full(_)) => std::thread::sleep(Duration::from_micros(200)),
            Err(SendError::Closed(_)) => break,
        }
    }
    let report = if stop_at.is_some() {
        handle.wait()
    } else {
        handle.finish()
    }
    .expect("report");
    let writes = log.lock().unwrap().clone();
    Run {
        report,
        writes,
        device,
        rig,
    }
}

/// Per-tick bounds of the command sequence (the guard's contract; when a tick runs late
/// the real-time speed is lower still).
fn assert_commands_within_limits(r: &Run) {
    let dt = 1.0 / RATE;
    let cmds: Vec<&Vec<f32>> = r.writes.iter().map(|w| &w.1).collect();
    // After an outage (no writes for > 0.5 s) the loop restarts from the present pose:
    // continuity is checked within each stretch.
    let mut stretch = 0;
    for (k, c) in cmds.iter().enumerate() {
        if k >= 1 && r.writes[k].0 - r.writes[k - 1].0 > 0.5 {
            stretch = k;
        }
        for (i, s) in r.rig.servos.iter().enumerate() {
            assert!(
                c[i] >= s.min_deg && c[i] <= s.max_deg,
                "write {k} servo {i}: {}",
                c[i]
            );
            if k > stretch {
                let v = f64::from(c[i] - cmds[k - 1][i]) / dt;
                assert!(
                    v.abs() <= f64::from(s.max_vel_deg_s) * 1.0001 + 1e-2,
                    "v {v}"
                );
                if k >= stretch + 2 {
                    let v0 = f64::from(cmds[k - 1][i] - cmds[k - 2][i]) / dt;
                    let a = (v - v0) / dt;
                    assert!(
                        a.abs() <= f64::from(s.max_acc_deg_s2) * 1.001 + 5.0,
                        "a {a}"
                    );
                }
            }
        }
    }
}

/// Every emulated servo at the rest pose (0° = 2048 ticks, ±1°) with torque off.
fn assert_at_rest_torque_off(r: &Run) {
    assert!(r.report.torque_off, "{}", r.report);
    let d = lock(&r.device);
    for s in d.servos() {
        assert!(!s.torque_enabled(), "servo {} torque on", s.id());
        let deg = (s.position_ticks() - 2048.0) * 360.0 / 4096.0;
        assert!(deg.abs() <= 1.0, "servo {} at {deg}°", s.id());
    }
}

fn health_sum(r: &RunReport, f: impl Fn(&driver::bus::ServoHealth) -> u64) -> u64 {
    r.servos.iter().map(|s| f(&s.health)).sum()
}

#[test]
fn clean_dance_on_the_simulated_rig_ends_at_rest() {
    let r = run("", 20.0, None);
    assert_eq!(r.report.end, EndReason::StreamEnded);
    assert!(r.report.is_clean(), "{}", r.report);
    assert!(r.writes.iter().all(|w| w.2));
    assert_commands_within_limits(&r);
    assert_at_rest_torque_off(&r);
}

#[test]
fn ctrl_c_mid_run_leaves_every_servo_at_rest_with_torque_off() {
    let r = run("", 60.0, Some(7.0));
    assert_eq!(r.report.end, EndReason::Stopped);
    assert!(r.report.ended_s < 20.0);
    assert_commands_within_limits(&r);
    assert_at_rest_torque_off(&r);
}

#[test]
fn dropped_and_corrupted_statuses_are_counted_and_survived() {
    let r = run("drop=0.01,corrupt=0.002,seed=7", 60.0, None);
    let stats = lock(&r.device).stats().clone();
    assert!(stats.dropped > 0 && stats.corrupted > 0, "{stats:?}");
    assert_eq!(r.report.end, EndReason::StreamEnded, "{}", r.report);
    assert!(r.report.faults.is_empty(), "{}", r.report);
    assert_eq!(health_sum(&r.report, |h| h.timeouts), stats.dropped);
    assert_eq!(health_sum(&r.report, |h| h.crc_errors), stats.corrupted);
    assert_commands_within_limits(&r);
    assert_at_rest_torque_off(&r);
}

#[test]
fn a_dead_servo_is_dropped_and_the_rest_dance_on() {
    let r = run("dead=3@5s", 60.0, None);
    assert_eq!(r.report.faults.len(), 1, "{}", r.report);
    let f = &r.report.faults[0];
    assert_eq!(f.name, "servo_3");
    assert!(f.t_s > 5.0 && f.t_s < 6.5, "{}", f.t_s);
    assert!(r.report.servos[2].dropped);
    assert_eq!(r.report.end, EndReason::StreamEnded);
    // The others kept moving after the drop.
    let late: Vec<f32> = r
        .writes
        .iter()
        .filter(|w| w.0 > 30.0)
        .map(|w| w.1[0])
        .collect();
    let span = late.iter().cloned().fold(f32::MIN, f32::max)
        - late.iter().cloned().fold(f32::MAX, f32::min);
    assert!(span > 90.0, "servo_1 span {span}");
    assert_commands_within_limits(&r);
}

#[test]
fn an_unplugged_port_is_reconnected_within_a_second_of_coming_back() {
    let r = run("unplug=10s+2s", 60.0, None);
    assert_eq!(
        (r.report.disconnects, r.report.reconnects),
        (1, 1),
        "{}",
        r.report
    );
    let back = r
        .writes
        .iter()
        .find(|w| w.0 >= 12.0 && w.2)
        .map(|w| w.0)
        .expect("writes after the port came back");
    assert!(
        back - 12.0 < 1.0,
        "resumed {} s after the port came back",
        back - 12.0
    );
    assert_eq!(r.report.end, EndReason::StreamEnded);
    assert_commands_within_limits(&r);
    assert_at_rest_torque_off(&r);
}

#[test]
fn latency_spikes_make_late_ticks_not_bad_commands() {
    let r = run("spike=0.05:30ms,seed=3", 60.0, None);
    assert!(lock(&r.device).stats().spikes > 0);
    assert!(r.report.timing.overruns > 0, "{}", r.report);
    assert_eq!(r.report.end, EndReason::StreamEnded);
    assert_commands_within_limits(&r);
    assert_at_rest_torque_off(&r);
}
