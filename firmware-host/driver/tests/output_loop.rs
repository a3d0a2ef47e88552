//! The output loop on the fake bus under simulated time: interpolation and latency,
//! soft start/stop, the watchdog, faults, reconnection, telemetry.
#![allow(clippy::needless_range_loop)] // servo indices address several parallel arrays

use crate::output_common;

use driver::clock::Clock;
use driver::output::testing::FakeEvent;
use driver::output::{EndReason, FaultKind, LoopPhase, OutputConfig};
use output_common::*;

#[test]
fn test_rig_parses_with_the_expected_limits() {
    let r = rig("drop", 30.0);
    assert_eq!(r.servos.len(), 3);
    assert_eq!(r.servos[2].max_deg, MAX[2]);
    assert_eq!(r.rest_pose_deg(), REST.to_vec());
}

#[test]
fn commands_the_pose_for_now_plus_latency_interpolated_between_frames() {
    // 100 ms latency, 100 Hz; servo a ramps at 10 °/s, so the shift is worth 1°.
    let mut c = cfg(100.0);
    c.log_path = None;
    let start = [1.0, 10.0, 30.0];
    let (handle, bus, _sim) = spawn_sim(rig("drop", 100.0), &start, c);
    feed(&handle, 4.0, true, |t| {
        vec![(10.0 * t) as f32, dance(t)[1], dance(t)[2]]
    });
    let report = handle.wait().expect("report");
    assert_eq!(report.end, EndReason::StreamEnded);
    let writes = bus.state().writes.clone();
    let mut checked = 0;
    for (t, w) in &writes {
        if *t < 1.0 || *t > 3.5 {
            continue;
        }
        let want_a = (10.0 * (t + 0.1)) as f32;
        assert!(
            (w[0] - want_a).abs() < 0.02,
            "at {t}: a = {} want {want_a} (unshifted would be {})",
            w[0],
            10.0 * t
        );
        // Servo b: a sine sampled at 30 fps and interpolated, shifted by the latency.
        let want_b = dance(t + 0.1)[1];
        assert!(
            (w[1] - want_b).abs() < 0.1,
            "at {t}: b = {} want {want_b}",
            w[1]
        );
        checked += 1;
    }
    assert!(checked >= 240, "only {checked} ticks checked");
    assert_within_limits(&writes, 0.01);
}

#[test]
fn soft_start_ramps_from_the_present_pose_at_reduced_speed() {
    // Servo a starts at 40° and the stream holds it at 0°: 30 % of 100 °/s = 30 °/s.
    let start = [40.0, 10.0, 30.0];
    let (handle, bus, _sim) = spawn_sim(rig("drop", 0.0), &start, cfg(50.0));
    feed(&handle, 4.0, true, |_| REST.to_vec());
    handle.wait().expect("report");
    let writes = bus.state().writes.clone();
    assert_eq!(writes[0].1[0], 40.0, "first command is the present pose");
    let dt = 0.02;
    let mut peak = 0.0f64;
    let mut reached = None;
    for k in 1..writes.len() {
        let v = f64::from(writes[k - 1].1[0] - writes[k].1[0]) / dt;
        assert!(v >= -1e-3, "soft start moved away from the target at {k}");
        assert!(
            v <= 30.0 * 1.0001 + 1e-3,
            "soft start too fast: {v} °/s at tick {k}"
        );
        peak = peak.max(v);
        if reached.is_none() && writes[k].1[0].abs() < 1e-3 {
            reached = Some(writes[k].0 - writes[0].0);
        }
    }
    assert!(
        peak > 29.0,
        "ramp should use the soft speed, peaked at {peak}"
    );
    let reached = reached.expect("reached the first target");
    // A coordinated move (every servo on one smoothstep) peaking at 30 °/s: 40° take
    // 1.5 × 40 / 30 = 2 s.
    assert!((1.95..2.1).contains(&reached), "reached after {reached} s");
}

#[test]
fn watchdog_holds_then_eases_to_rest_without_targets() {
    let mut c = cfg(50.0);
    c.lockstep_timeout = Some(std::time::Duration::from_millis(20));
    let (handle, bus, sim) = spawn_sim(rig("drop", 0.0), &[30.0, REST[1], REST[2]], c);
    // Targets up to t = 1 s (servo a at 30°), then nothing.
    feed(&handle, 1.0, false, |_| vec![30.0, REST[1], REST[2]]);
    wait_until(|| sim.now_s() > 4.0);
    assert_eq!(handle.phase(), LoopPhase::WatchdogRest);
    let report = handle.stop().expect("report");
    assert_eq!(report.watchdog_trips, 1);
    let writes = bus.state().writes.clone();
    let at = |t: f64| {
        writes
            .iter()
            .find(|(wt, _)| *wt >= t - 1e-9)
            .map(|(_, w)| w[0])
            .expect("a write at that time")
    };
    assert!((at(0.9) - 30.0).abs() < 1e-3, "following the stream");
    // Past the last frame: hold it through the 200 ms watchdog and the 0.5 s hold.
    assert!((at(1.15) - 30.0).abs() < 1e-3);
    assert!((at(1.65) - 30.0).abs() < 1e-3, "still holding at 1.65 s");
    // Then ease to rest (0°) at the soft speed: 30° at 30 °/s ≈ 1 s.
    assert!(
        at(2.2) < 29.0 && at(2.2) > 0.0,
        "easing at 2.2 s: {}",
        at(2.2)
    );
    assert!(at(3.5).abs() < 1e-3, "at rest by 3.5 s: {}", at(3.5));
    assert_within_limits(&writes, 0.02);
}

#[test]
fn stop_flag_mid_run_leaves_every_servo_at_rest_with_torque_off() {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let mut c = cfg(100.0);
    c.stop_flag = Some(flag.clone());
    let (handle, bus, sim) = spawn_sim(rig("drop", 30.0), &REST, c);
    let feeder = {
        let tx = handle.sender();
        std::thread::spawn(move || {
            let mut k = 0u64;
            while !tx.is_closed() && k < 3000 {
                let t = k as f64 / 30.0;
                let f = driver::output::TimedTargets::new(t, &dance(t)).unwrap();
                if tx.try_send(f).is_ok() {
                    k += 1;
                } else {
                    std::thread::sleep(std::time::Duration::from_micros(200));
                }
            }
        })
    };
    wait_until(|| sim.now_s() > 2.3);
    flag.store(true, std::sync::atomic::Ordering::Release); // as Ctrl-C would
    let report = handle.wait().expect("report");
    feeder.join().unwrap();
    assert_eq!(report.end, EndReason::Stopped);
    assert!(report.torque_off);
    let s = bus.state();
    assert!(!s.torque, "torque is off");
    assert_eq!(s.torque_log.last().map(|x| x.1), Some(false));
    for i in 0..3 {
        assert!(
            (s.goal[i] - REST[i]).abs() < 0.01,
            "servo {i} goal {}",
            s.goal[i]
        );
        assert!(
            (s.pos[i] - REST[i]).abs() < 1.0,
            "servo {i} at {}",
            s.pos[i]
        );
    }
    // The soft stop did move (the stop came mid-dance), slowly.
    assert!(report.ended_s - 2.3 > 0.1);
    assert_within_limits(&s.writes, 0.01);
}

#[test]
fn end_of_stream_eases_to_rest_then_turns_torque_off() {
    let (handle, bus, _sim) = spawn_sim(rig("stop", 0.0), &REST, cfg(50.0));
    feed(&handle, 2.0, true, |_| vec![60.0, 40.0, 110.0]);
    let report = handle.wait().expect("report");
    assert_eq!(report.end, EndReason::StreamEnded);
    assert!(report.torque_off && report.is_clean(), "{report}");
    let s = bus.state();
    let last = &s.writes.last().unwrap().1;
    for i in 0..3 {
        assert!((last[i] - REST[i]).abs() < 0.01);
    }
    // Torque went off after the last write.
    assert!(s.torque_log.last().unwrap().0 >= s.writes.last().unwrap().0);
}

fn dance_with_fault(
    policy: &str,
    event: FakeEvent,
) -> (driver::output::RunReport, Vec<(f64, Vec<f32>)>) {
    let (sim, clock) = sim_clock();
    let (bus, h) = fake_bus(&REST, &clock);
    h.state().schedule.push((1.0, event));
    let handle =
        driver::output::OutputLoop::spawn(bus, rig(policy, 0.0), clock, cfg(50.0)).unwrap();
    feed(&handle, 4.0, true, |t| dance(t).to_vec());
    let report = handle.wait().expect("report");
    drop(sim);
    let writes = h.state().writes.clone();
    (report, writes)
}

#[test]
fn a_faulting_servo_is_dropped_and_the_others_go_on() {
    let (report, writes) = dance_with_fault("drop", FakeEvent::HardwareError(1, 0x20));
    assert_eq!(report.faults.len(), 1);
    let f = &report.faults[0];
    assert_eq!((f.servo, f.name.as_str()), (1, "b"));
    assert_eq!(f.kind, FaultKind::HardwareError(0x20));
    assert!((1.0..1.05).contains(&f.t_s));
    assert!(report.servos[1].dropped && !report.servos[0].dropped);
    // The summary the CLI prints names the fault and the dropped servo.
    let text = report.to_string();
    assert!(
        text.contains("servo `b`: hardware error status 0x20"),
        "{text}"
    );
    assert!(text.contains("dropped"), "{text}");
    assert_eq!(report.end, EndReason::StreamEnded);
    let after: Vec<_> = writes.iter().filter(|(t, _)| *t > f.t_s).collect();
    // b brakes to a stop within its bounds (≤ 0.2 s at 3000 °/s² from ≤ 200 °/s), then
    // stays frozen; a keeps dancing until the end of the stream.
    let settled: Vec<_> = after.iter().filter(|(t, _)| *t > f.t_s + 0.2).collect();
    let frozen = settled[0].1[1];
    assert!(settled.iter().all(|(_, w)| w[1] == frozen));
    let a_range = after
        .iter()
        .filter(|(t, _)| *t < 3.9)
        .map(|(_, w)| w[0])
        .fold((f32::MAX, f32::MIN), |(lo, hi), x| (lo.min(x), hi.max(x)));
    assert!(a_range.1 - a_range.0 > 30.0, "a kept moving: {a_range:?}");
    assert_within_limits(&writes, 0.02);
}

#[test]
fn a_faulting_servo_stops_the_rig_when_the_rig_says_so() {
    let (report, writes) = dance_with_fault("stop", FakeEvent::HardwareError(2, 0x20));
    assert_eq!(report.end, EndReason::ServoFault { servo: "c".into() });
    assert!(report.torque_off);
    // Eased to rest long before the stream's end at 4 s.
    let last = writes.last().unwrap();
    assert!(last.0 < 3.0, "stopped at {}", last.0);
    for i in 0..3 {
        assert!((last.1[i] - REST[i]).abs() < 0.01);
    }
    assert_within_limits(&writes, 0.02);
}

#[test]
fn a_servo_that_stops_answering_is_faulted_after_n_reads() {
    let (report, _) = dance_with_fault("drop", FakeEvent::Kill(0));
    assert_eq!(report.faults.len(), 1);
    assert_eq!(report.faults[0].kind, FaultKind::Unresponsive(10));
    // 10 reads at 50 Hz after t = 1 s.
    assert!(
        (1.17..1.23).contains(&report.faults[0].t_s),
        "{}",
        report.faults[0].t_s
    );
}

#[test]
fn a_run_of_failed_writes_is_a_fatal_bus_fault_that_still_soft_stops() {
    let (sim, clock) = sim_clock();
    let (bus, h) = fake_bus(&REST, &clock);
    h.state().schedule.push((1.0, FakeEvent::FailWrites(30)));
    let handle =
        driver::output::OutputLoop::spawn(bus, rig("drop", 0.0), clock, cfg(50.0)).unwrap();
    feed(&handle, 4.0, false, |t| dance(t).to_vec());
    let report = handle.wait().expect("report");
    drop(sim);
    assert_eq!(report.bus_errors, 30);
    assert!(
        matches!(report.end, EndReason::BusFault(_)),
        "{:?}",
        report.end
    );
    assert!(report.torque_off);
    let s = h.state();
    for i in 0..3 {
        assert!((s.goal[i] - REST[i]).abs() < 0.01);
    }
}

#[test]
fn reconnects_and_soft_starts_within_a_second_of_the_port_returning() {
    let (sim, clock) = sim_clock();
    let (bus, h) = fake_bus(&REST, &clock);
    {
        let mut s = h.state();
        s.schedule.push((1.0, FakeEvent::Unplug));
        s.schedule.push((2.5, FakeEvent::Replug));
    }
    let handle =
        driver::output::OutputLoop::spawn(bus, rig("drop", 0.0), clock, cfg(50.0)).unwrap();
    feed(&handle, 5.0, true, |t| dance(t).to_vec());
    let report = handle.wait().expect("report");
    drop(sim);
    assert_eq!((report.disconnects, report.reconnects), (1, 1));
    assert_eq!(report.end, EndReason::StreamEnded);
    let s = h.state();
    let back = s
        .first_write_after_replug_s
        .expect("wrote after the replug");
    assert!(
        back >= 2.5 && back - 2.5 < 1.0,
        "resumed {} s after the replug",
        back - 2.5
    );
    assert!(report.longest_outage_s >= 1.5 && report.longest_outage_s < 2.5);
    // No writes while the port was gone; soft start (≤ 30 % speed) right after.
    assert!(s.writes.iter().all(|(t, _)| *t < 1.0 || *t >= 2.5));
    let resumed: Vec<_> = s
        .writes
        .iter()
        .filter(|(t, _)| *t >= 2.5)
        .take(10)
        .collect();
    for w in resumed.windows(2) {
        for i in 0..3 {
            let v = (w[1].1[i] - w[0].1[i]).abs() / 0.02;
            assert!(
                v <= 0.3 * VEL[i] + 1e-2,
                "servo {i} at {v} °/s after reconnect"
            );
        }
    }
    assert_within_limits(&s.writes, 0.02);
}

#[test]
fn telemetry_csv_has_a_header_and_one_row_per_tick() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.csv");
    let mut c = cfg(50.0);
    c.log_path = Some(path.clone());
    c.read_every = 2;
    let (handle, bus, _sim) = spawn_sim(rig("drop", 0.0), &REST, c);
    feed(&handle, 1.0, true, |t| dance(t).to_vec());
    let report = handle.wait().expect("report");
    assert!(report.telemetry_error.is_none());
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t_s,cmd:a,pos:a,cmd:b,pos:b,cmd:c,pos:c")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len() as u64, report.ticks);
    let writes = bus.state().writes.clone();
    // writes[0] is the goal set before torque on; then one per tick.
    assert_eq!(writes.len(), rows.len() + 1);
    let mut with_pos = 0;
    for (row, (t, w)) in rows.iter().zip(&writes[1..]) {
        assert_eq!(row.len(), 7);
        assert!((row[0].parse::<f64>().unwrap() - t).abs() < 1e-9);
        for i in 0..3 {
            assert_eq!(row[1 + 2 * i].parse::<f32>().unwrap(), w[i]);
        }
        if !row[2].is_empty() {
            let p: f32 = row[2].parse().unwrap();
            assert!((p - w[0]).abs() < 20.0, "present position near the command");
            with_pos += 1;
        }
    }
    // Reads every 2nd tick, and every tick of the soft stop.
    assert!(
        with_pos * 2 >= rows.len() && with_pos < rows.len(),
        "{with_pos}/{}",
        rows.len()
    );
}

#[test]
fn moves_to_a_named_pose_slowly_and_keeps_torque_on() {
    let (_sim, clock) = sim_clock();
    let (bus, h) = fake_bus(&REST, &clock);
    let r = rig("drop", 0.0);
    let wave = r.pose_deg("wave").unwrap().to_vec();
    let report =
        driver::output::OutputLoop::move_to_pose(bus, r, clock, cfg(50.0), &wave, false).unwrap();
    assert_eq!(report.end, EndReason::PoseReached);
    assert!(!report.torque_off);
    let s = h.state();
    assert!(s.torque);
    for i in 0..3 {
        assert!((s.goal[i] - wave[i]).abs() < 0.01);
        assert!((s.pos[i] - wave[i]).abs() <= 1.0);
    }
    for w in s.writes.windows(2) {
        for i in 0..3 {
            assert!((w[1].1[i] - w[0].1[i]).abs() / 0.02 <= 0.3 * VEL[i] + 1e-2);
        }
    }
}

#[test]
fn bad_settings_are_typed_errors() {
    let (_sim, clock) = sim_clock();
    let (bus, _h) = fake_bus(&REST, &clock);
    let c = OutputConfig {
        rate_hz: 500.0,
        ..OutputConfig::default()
    };
    let err =
        driver::output::OutputLoop::spawn(bus, rig("drop", 0.0), clock.clone(), c).unwrap_err();
    assert!(err.to_string().contains("rate_hz"), "{err}");
    let (bus, h) = fake_bus(&REST, &clock);
    h.unplug();
    let err =
        driver::output::OutputLoop::spawn(bus, rig("drop", 0.0), clock, cfg(50.0)).unwrap_err();
    assert!(
        matches!(
            err,
            driver::output::OutputError::Bus(driver::bus::BusError::Disconnected { .. })
        ),
        "{err:?}"
    );
}

#[test]
fn realtime_priority_is_not_applied_on_a_simulated_clock() {
    let mut c = cfg(50.0);
    c.realtime_priority = Some(50);
    let (handle, _bus, _sim) = spawn_sim(rig("drop", 0.0), &REST, c);
    feed(&handle, 0.5, true, |t| dance(t).to_vec());
    let report = handle.wait().unwrap();
    assert!(!report.realtime);
    assert_eq!(report.end, EndReason::StreamEnded);
}

#[test]
fn a_standing_rigs_ankles_get_the_gyros_damping_while_it_dances() {
    use glam::Vec3;
    use retarget::stabilizer::{GyroDamping, DEFAULT_GAIN_S};
    let rig = retarget::rig::Rig::open("humanoid20").expect("humanoid20");
    let rest = rig.rest_pose_deg();
    // The trunk pitching forward and rolling, as a rocking sole turns it.
    let w = Vec3::new(0.3, 0.0, -0.2);
    let run = |gyro: Option<Vec3>| {
        let (handle, bus, _sim) = spawn_sim(rig.clone(), &rest, cfg(50.0));
        bus.state().gyro = gyro;
        let r = rest.clone();
        feed(&handle, 5.0, true, move |_| r.clone());
        let report = handle.wait().expect("report");
        assert_eq!(report.end, EndReason::StreamEnded);
        assert_eq!(report.gyro_errors, 0);
        let w = bus.state().writes.clone();
        w
    };
    let mut want = vec![0.0f32; rest.len()];
    let mut d = GyroDamping::new(&rig, DEFAULT_GAIN_S).expect("a standing rig");
    d.offsets_deg(&rest, w, &mut want);
    let ankles = d.ankles().to_vec();
    assert!(ankles.iter().all(|&a| want[a].abs() > 0.3), "{want:?}");
    let mut checked = 0;
    for gyro in [Some(w), None] {
        let writes = run(gyro);
        // The soft stop fades the damping out: the last command is the rest pose, though
        // the gyro still reads the same rotation.
        let (_, last) = writes.last().expect("writes");
        for i in 0..rest.len() {
            assert!(
                (last[i] - rest[i]).abs() < 0.02,
                "{}: {}",
                rig.servos[i].name,
                last[i]
            );
        }
        for (t, cmd) in writes {
            // Dancing (after the 1.5-s soft start), before the stream ends.
            if !(2.0..4.5).contains(&t) {
                continue;
            }
            for i in 0..rest.len() {
                let expect = match gyro {
                    Some(_) if ankles.contains(&i) => rest[i] + want[i],
                    _ => rest[i],
                };
                assert!(
                    (cmd[i] - expect).abs() < 0.05,
                    "t {t:.2} {}: {} vs {expect} (gyro {gyro:?})",
                    rig.servos[i].name,
                    cmd[i]
                );
            }
            checked += 1;
        }
    }
    assert!(checked > 200, "{checked} ticks checked");
}
