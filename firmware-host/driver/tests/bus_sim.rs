//! The in-process simulated bus over 60 s of simulated time, one fault kind at a time:
//! the run completes, the host counts every injected fault, and no goal ever leaves the
//! rig's limits.

use driver::bus::sim::lock;
use driver::bus::sim::{xl430_rig, DeviceStats, FaultSpec};
use driver::bus::{BusError, ServoBus, SimBus, SimBusOptions};
use driver::clock::{Clock, SimClock};
use std::sync::Arc;

const N: usize = 5;
const TICK_S: f64 = 0.02;

struct Run {
    bus: SimBus,
    clock: SimClock,
    disconnects: u32,
    reconnected_after_s: Vec<f64>,
    /// Device counters once the bus was open (opening retries lost pings itself).
    base: DeviceStats,
}

/// Drives a sine sweep far beyond the limits (±150° against ±90°) for `secs` at 50 Hz.
fn run(faults: &str, secs: f64) -> Run {
    let clock = SimClock::new();
    let opts = SimBusOptions {
        faults: FaultSpec::parse(faults).unwrap(),
        ..SimBusOptions::default()
    };
    let mut bus = SimBus::new(&xl430_rig(N), Arc::new(clock.clone()), opts).unwrap();
    let base = bus.device_stats();
    bus.set_torque(true).unwrap();
    let mut out = [0.0f32; N];
    let mut disconnects = 0;
    let mut reconnected_after_s = Vec::new();
    let mut t = 0.0;
    while t < secs {
        let targets: Vec<f32> = (0..N)
            .map(|i| 150.0 * ((t * 0.5 + i as f64 * 0.3) * std::f64::consts::TAU).sin() as f32)
            .collect();
        let step = bus
            .write_positions_deg(&targets)
            .and_then(|_| bus.read_positions_deg(&mut out));
        match step {
            Ok(()) => {}
            Err(BusError::Disconnected { .. }) => {
                disconnects += 1;
                let lost_at = clock.now_s();
                // Retry every 100 ms, as the output loop does.
                while bus.reconnect().is_err() {
                    clock.advance(0.1);
                }
                reconnected_after_s.push(clock.now_s() - lost_at);
            }
            Err(e) => panic!("unexpected bus error {e}"),
        }
        // Safety: every servo's goal stays inside ±90° = 2048 ± 1024 ticks.
        for s in lock(bus.device()).servos() {
            let g = s.goal_ticks();
            assert!((1024..=3072).contains(&g), "servo {} goal {g}", s.id());
        }
        t += TICK_S;
        clock.sleep_until(t);
    }
    Run {
        bus,
        clock,
        disconnects,
        reconnected_after_s,
        base,
    }
}

#[test]
fn clean_run_tracks_and_never_errs() {
    let r = run("", 60.0);
    assert!(r
        .bus
        .health()
        .iter()
        .all(|h| h.timeouts == 0 && h.crc_errors == 0 && h.responding));
    assert_eq!(r.disconnects, 0);
}

#[test]
fn every_dropped_status_is_a_timeout() {
    let r = run("drop=0.02,seed=7", 60.0);
    let timeouts: u64 = r.bus.health().iter().map(|h| h.timeouts).sum();
    let stats = r.bus.device_stats();
    assert!(stats.dropped > 50, "{stats:?}");
    assert_eq!(timeouts, stats.dropped - r.base.dropped);
}

#[test]
fn every_corrupted_status_is_a_crc_error() {
    let r = run("corrupt=0.02,seed=7", 60.0);
    let crcs: u64 = r.bus.health().iter().map(|h| h.crc_errors).sum();
    let stats = r.bus.device_stats();
    assert!(stats.corrupted > 50, "{stats:?}");
    assert_eq!(crcs, stats.corrupted - r.base.corrupted);
}

#[test]
fn a_servo_that_dies_times_out_every_cycle_after() {
    let r = run("dead=3@10s", 60.0);
    let h = r.bus.health();
    // 50 reads a second for the last 50 s, plus the torque write at start (before death).
    assert!((2495..=2505).contains(&h[2].timeouts), "{}", h[2].timeouts);
    assert!(!h[2].responding);
    assert!(h.iter().enumerate().all(|(i, h)| i == 2 || h.timeouts == 0));
}

#[test]
fn an_unplugged_port_is_reconnected_within_a_second_of_coming_back() {
    let r = run("unplug=10s+2s,unplug=30s+0.5s", 60.0);
    assert_eq!(r.disconnects, 2);
    // Lost at ~10 s, back at 12 s: the 100 ms retry gets it within 0.1 s of that.
    assert!(
        r.reconnected_after_s[0] <= 2.0 + 0.1 + 1e-6,
        "{:?}",
        r.reconnected_after_s
    );
    assert!(
        r.reconnected_after_s[1] <= 0.5 + 0.1 + 1e-6,
        "{:?}",
        r.reconnected_after_s
    );
    assert!(r.clock.now_s() >= 60.0);
}

#[test]
fn latency_spikes_delay_the_transaction_on_the_clock() {
    let r = run("spike=0.05:30ms,seed=2", 60.0);
    let stats = r.bus.device_stats();
    assert!(stats.spikes > 50, "{stats:?}");
    // A spike costs time but no errors.
    assert!(r
        .bus
        .health()
        .iter()
        .all(|h| h.timeouts == 0 && h.crc_errors == 0));

    let clock = SimClock::new();
    let opts = SimBusOptions {
        faults: FaultSpec::parse("spike=1:30ms").unwrap(),
        ..SimBusOptions::default()
    };
    let mut bus = SimBus::new(&xl430_rig(2), Arc::new(clock.clone()), opts).unwrap();
    let t0 = clock.now_s();
    let mut out = [0.0f32; 2];
    bus.read_positions_deg(&mut out).unwrap();
    let dt = clock.now_s() - t0;
    // 30 ms spike + 16-byte instruction (160 µs) + 2 × (500 µs return delay + 15-byte
    // status, 150 µs).
    assert!((dt - (0.030 + 160e-6 + 2.0 * 650e-6)).abs() < 1e-6, "{dt}");
}

#[test]
fn a_stalled_servo_raises_overload_and_a_reboot_clears_it() {
    // Obstacle at +20° on servo 1; the sweep pushes past it.
    let mut r = run("stall=1@2275", 5.0);
    assert_eq!(r.bus.health()[0].hardware_error, 0x20);
    assert!(!lock(r.bus.device()).servo(1).unwrap().torque_enabled());
    r.bus.reboot(0).unwrap();
    assert_eq!(r.bus.health()[0].hardware_error, 0);
}
