//! The control channel into the output loop and the show: e-stop (and its latency on a
//! real clock), soft stop, pause/resume, published faults, and an accent change
//! mid-show reaching the servos.
#![allow(clippy::needless_range_loop)] // servo indices address several parallel arrays

use crate::output_common;

use driver::clock::{Clock, SimClock, SystemClock};
use driver::output::testing::{FakeBus, FakeEvent};
use driver::output::{
    Accent, ControlEnd, EndReason, LoopPhase, OutputConfig, OutputLoop, PublishedFault,
    ShowControl, TimedTargets,
};
use output_common::*;
use std::sync::Arc;
use std::time::Duration;

/// Sends 30 fps frames of `dance` just in time (each `lead_s` before it is due on
/// `clock`), calling `at(t)` before each; ends the stream after `until_s`.
fn feed_paced(
    handle: &driver::output::OutputHandle,
    clock: &dyn Clock,
    lead_s: f64,
    until_s: f64,
    mut at: impl FnMut(f64),
) {
    let tx = handle.sender();
    let mut k = 0u64;
    loop {
        let t = k as f64 / 30.0;
        if t > until_s || tx.is_closed() {
            break;
        }
        while clock.now_s() < t - lead_s && !tx.is_closed() {
            std::thread::sleep(Duration::from_micros(50));
        }
        at(t);
        let d = dance(t);
        let mut frame = TimedTargets::new(t, &d).expect("fits");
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
    tx.finish();
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[i]
}

/// One e-stop on a real clock at `rate_hz`, `offset` into a tick; returns (latency from
/// the request to the torque-off write as the bus saw it, as the loop measured it).
fn one_estop(rate_hz: f64, offset: Duration) -> (f64, f64) {
    let clock: Arc<dyn Clock> = Arc::new(SystemClock::new());
    let (bus, h) = FakeBus::new(&REST, clock.clone());
    let control = ShowControl::new();
    let mut c = cfg(rate_hz);
    c.control = Some(control.clone());
    let handle =
        OutputLoop::spawn(Box::new(bus), rig("drop", 30.0), clock.clone(), c).expect("loop starts");
    // A second of dance queued: the loop is dancing when the e-stop comes.
    let tx = handle.sender();
    for k in 0..30 {
        let t = f64::from(k) / 30.0;
        tx.try_send(TimedTargets::new(t, &dance(t)).expect("fits"))
            .expect("room");
    }
    std::thread::sleep(Duration::from_millis(250) + offset);
    let t_req = clock.now_s();
    control.estop();
    let report = handle.wait().expect("report");
    assert_eq!(report.end, EndReason::EStop, "{report}");
    assert!(report.torque_off, "{report}");
    assert_eq!(control.end(), ControlEnd::EStop);
    assert!(control.status().torque_off);
    let s = h.state();
    let &(_, on) = s.torque_log.last().expect("a torque write");
    assert!(!on, "the last torque write turns it off");
    let t_off = s
        .torque_log
        .iter()
        .find(|(t, on)| !on && *t >= t_req)
        .map(|(t, _)| *t)
        .expect("a torque-off write after the request");
    assert!(
        s.writes.iter().all(|(t, _)| *t <= t_off),
        "no position write after the torque-off"
    );
    (
        t_off - t_req,
        report.estop_latency_s.expect("latency recorded"),
    )
}

#[test]
fn estop_turns_torque_off_within_milliseconds_on_a_real_clock() {
    // 50 Hz (the default rate), the request spread over the tick.
    let mut bus_ms = Vec::new();
    let mut loop_ms = Vec::new();
    for i in 0..30u32 {
        let offset = Duration::from_micros(u64::from(i * 677 % 20_000));
        let (bus, lp) = one_estop(50.0, offset);
        bus_ms.push(bus * 1e3);
        loop_ms.push(lp * 1e3);
    }
    bus_ms.sort_by(f64::total_cmp);
    loop_ms.sort_by(f64::total_cmp);
    eprintln!(
        "e-stop at 50 Hz, request → torque-off write: bus median {:.3} ms, p99 {:.3} ms, max {:.3} ms; \
         loop-measured (to the write's end) median {:.3} ms, p99 {:.3} ms",
        quantile(&bus_ms, 0.5),
        quantile(&bus_ms, 0.99),
        bus_ms[bus_ms.len() - 1],
        quantile(&loop_ms, 0.5),
        quantile(&loop_ms, 0.99),
    );
    // The bound; typical figures are far below it (see the decision record).
    assert!(bus_ms[bus_ms.len() - 1] < 100.0, "{bus_ms:?}");
    assert!(loop_ms[loop_ms.len() - 1] < 100.0, "{loop_ms:?}");
}

#[test]
fn estop_does_not_wait_for_the_next_tick() {
    // At 10 Hz a request waiting for the next tick would take 50 ms on average; the
    // unpark wakes the loop at once.
    let mut ms: Vec<f64> = (0..8u32)
        .map(|i| one_estop(10.0, Duration::from_millis(u64::from(i * 13 % 100))).0 * 1e3)
        .collect();
    ms.sort_by(f64::total_cmp);
    let median = quantile(&ms, 0.5);
    assert!(median < 10.0, "median {median:.3} ms: {ms:?}");
}

#[test]
fn estop_before_the_start_never_turns_torque_on() {
    let (_sim, clock) = sim_clock();
    let (bus, h) = fake_bus(&REST, &clock);
    let control = ShowControl::new();
    control.estop();
    let mut c = cfg(50.0);
    c.control = Some(control.clone());
    let handle = OutputLoop::spawn(bus, rig("drop", 30.0), clock, c).expect("loop starts");
    let report = handle.wait().expect("report");
    assert_eq!(report.end, EndReason::EStop);
    assert!(report.torque_off);
    let log = h.state().torque_log.clone();
    assert!(log.iter().all(|(_, on)| !on), "{log:?}");
}

#[test]
fn a_soft_stop_from_the_control_eases_to_rest_and_ends_as_stopped() {
    let (_sim, clock) = sim_clock();
    let (bus, h) = fake_bus(&REST, &clock);
    let control = ShowControl::new();
    let mut c = cfg(50.0);
    c.control = Some(control.clone());
    let handle = OutputLoop::spawn(bus, rig("drop", 30.0), clock.clone(), c).expect("starts");
    feed_paced(&handle, clock.as_ref(), 0.2, 6.0, |t| {
        if t >= 2.0 {
            control.stop();
        }
    });
    let report = handle.wait().expect("report");
    assert_eq!(report.end, EndReason::Stopped, "{report}");
    assert!(report.torque_off);
    assert_eq!(control.end(), ControlEnd::Stopped);
    let s = h.state();
    let (t_last, last) = s.writes.last().expect("writes");
    assert!(*t_last < 5.0, "the show ended early: {t_last}");
    for i in 0..3 {
        assert!((last[i] - REST[i]).abs() < 0.01, "{last:?}");
    }
    assert_within_limits(&s.writes, 0.02);
}

#[test]
fn pause_rests_the_rig_while_the_music_runs_and_resume_dances_on_in_time() {
    let (_sim, clock) = sim_clock();
    let (bus, h) = fake_bus(&REST, &clock);
    let control = ShowControl::new();
    let mut c = cfg(50.0);
    c.control = Some(control.clone());
    let handle = OutputLoop::spawn(bus, rig("drop", 30.0), clock.clone(), c).expect("starts");
    let mut phase_while_paused = None;
    feed_paced(&handle, clock.as_ref(), 0.2, 8.0, |t| {
        if (1.0..3.0).contains(&t) {
            control.pause();
        }
        if t >= 2.8 && phase_while_paused.is_none() {
            phase_while_paused = Some(control.status().phase);
        }
        if t >= 3.0 {
            control.resume();
        }
    });
    let report = handle.wait().expect("report");
    assert_eq!(report.end, EndReason::StreamEnded, "{report}");
    assert_eq!(phase_while_paused, Some(LoopPhase::Paused));
    let s = h.state();
    let (mut rested, mut danced) = (0, 0);
    for (t, w) in &s.writes {
        // Paused since ≈ 0.8 s (frames go out 0.2 s early): at rest well before 2.5 s.
        if (2.3..2.7).contains(t) {
            for i in 0..3 {
                assert!((w[i] - REST[i]).abs() < 0.01, "at {t}: {w:?}");
            }
            rested += 1;
        }
        // Resumed at ≈ 2.8 s: back on the dance, at the music's time, by 5 s.
        if (5.0..7.5).contains(t) {
            let want = dance(t + 0.03);
            for i in 0..3 {
                assert!((w[i] - want[i]).abs() < 0.5, "at {t}: {w:?} want {want:?}");
            }
            danced += 1;
        }
    }
    assert!(rested >= 15 && danced >= 100, "{rested} {danced}");
    assert_within_limits(&s.writes, 0.02);
}

#[test]
fn servo_faults_are_published_on_the_control() {
    let (_sim, clock) = sim_clock();
    let (bus, h) = fake_bus(&REST, &clock);
    h.state()
        .schedule
        .push((0.5, FakeEvent::HardwareError(1, 0x20)));
    let control = ShowControl::new();
    let mut c = cfg(50.0);
    c.control = Some(control.clone());
    let handle = OutputLoop::spawn(bus, rig("drop", 30.0), clock.clone(), c).expect("starts");
    feed_paced(&handle, clock.as_ref(), 0.2, 2.0, |_| {});
    let report = handle.wait().expect("report");
    assert_eq!(report.faults.len(), 1, "{report}");
    let st = control.status();
    assert_eq!(st.faults, vec![(1, PublishedFault::HardwareError(0x20))]);
    assert!(control.fault_count() >= 1);
    assert_eq!(st.end, ControlEnd::Other);
}

/// A replay-like show (the embedded model dancing the bundled track, beat-locked) on the
/// simulated XL430s in simulated time; `change` is called with the control as the show
/// clock passes `at_s`. Returns the writes and the clock time of the change.
fn controlled_show(
    at_s: f64,
    change: impl Fn(&ShowControl) + Send + 'static,
) -> (Vec<(f64, Vec<f32>)>, f64) {
    use driver::bus::{SimBus, SimBusOptions};
    use driver::output::testing::RecordingBus;
    use driver::show::{self, dance_job, MotionWorker, ShowParams};

    let track = model::track::Track::bundled(Some(10.0)).expect("bundled track");
    let rig =
        retarget::rig::Rig::from_source(retarget::rig_source::RigSource::Shipped("humanoid20"))
            .expect("rig");
    let sim = SimClock::new();
    let clock: Arc<dyn Clock> = Arc::new(sim.clone());
    let bus = SimBus::new(&rig, clock.clone(), SimBusOptions::default()).expect("bus");
    let (bus, log) = RecordingBus::new(bus, clock.clone());
    let control = ShowControl::new();
    let job = dance_job(
        None,
        track.features_flat(),
        track.frames(),
        nets::dance::GenerateOptions::default(),
        Some((
            Accent::DEFAULT.apply(model::beatlock::WarpConfig::default()),
            track.beats_s.clone(),
        )),
        Some(control.clone()),
    );
    let mut worker = MotionWorker::spawn("test-gen", 2, job).expect("worker");
    worker
        .prefetch(16, Duration::from_secs(120))
        .expect("frames");
    let changed_at = Arc::new(std::sync::Mutex::new(f64::NAN));
    let watcher = {
        let (control, sim, changed_at) = (control.clone(), sim.clone(), changed_at.clone());
        std::thread::spawn(move || {
            while sim.now_s() < at_s && control.end() == ControlEnd::Running {
                std::thread::sleep(Duration::from_micros(100));
            }
            if let Ok(mut t) = changed_at.lock() {
                *t = sim.now_s();
            }
            change(&control);
        })
    };
    let outcome = show::run(
        ShowParams {
            rig,
            bus: Box::new(bus),
            clock,
            output: OutputConfig {
                control: Some(control.clone()),
                queue_frames: 30,
                ..OutputConfig::default()
            },
            worker,
            keep_every: 0,
            beats_s: track.beats_s.clone(),
            balance: true,
        },
        &mut |_| {},
    )
    .expect("show");
    watcher.join().expect("watcher");
    assert!(outcome.report.torque_off, "{}", outcome.report);
    assert!(control.status().beats >= 10, "beats published");
    let writes = log
        .lock()
        .map(|l| l.iter().map(|(t, w, _)| (*t, w.clone())).collect())
        .unwrap_or_default();
    let t = changed_at.lock().map(|t| *t).unwrap_or(f64::NAN);
    (writes, t)
}

/// The largest difference (degrees) between two runs' writes at the ticks in `from..to`
/// (simulated seconds), tick by tick.
fn max_diff(a: &[(f64, Vec<f32>)], b: &[(f64, Vec<f32>)], from: f64, to: f64) -> f32 {
    a.iter()
        .zip(b)
        .filter(|((t, _), _)| (from..to).contains(t))
        .map(|((_, x), (_, y))| {
            x.iter()
                .zip(y)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0f32, f32::max)
        })
        .fold(0.0f32, f32::max)
}

#[test]
fn an_accent_change_mid_show_changes_what_is_sent_within_seconds() {
    let (same, _) = controlled_show(3.0, |_| {});
    let (changed, t_change) = controlled_show(3.0, |c| c.set_accent(Accent::new(0.0).unwrap()));
    assert!(t_change.is_finite() && t_change < 4.0, "{t_change}");
    let max_diff = |from: f64, to: f64| max_diff(&same, &changed, from, to);
    // Simulated time: the runs are identical until the change …
    assert_eq!(max_diff(0.0, t_change), 0.0);
    // … and dance differently within ≈ 2 s of it (the short queues of a controlled show).
    let after = max_diff(t_change + 2.5, 10.0);
    assert!(
        after > 1.0,
        "accent 0 vs 3 differ by only {after}° after the change"
    );
}

#[test]
fn a_genre_change_mid_show_changes_the_dance_from_the_next_tokens() {
    let (same, _) = controlled_show(3.0, |_| {});
    let (changed, t_change) = controlled_show(3.0, |c| {
        c.set_genre(Some(5)).expect("a genre in range");
    });
    assert!(t_change.is_finite() && t_change < 4.0, "{t_change}");
    let max_diff = |from: f64, to: f64| max_diff(&same, &changed, from, to);
    assert_eq!(max_diff(0.0, t_change), 0.0);
    let after = max_diff(t_change + 2.5, 10.0);
    assert!(
        after > 1.0,
        "genre 5 vs none differ by only {after}° after the change"
    );
}
