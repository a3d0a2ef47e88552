//! The output loop's tick path does not allocate in the steady state.
//!
//! A counting global allocator watches the whole process while the loop follows a stream
//! (fake bus that records nothing, no telemetry, simulated time). The producer side here
//! only sends fixed-size frames, which does not allocate either, so any allocation in the
//! window comes from the loop. The loop publishes every tick to a control page's view
//! ([`ShowView`]) that a reader thread copies as fast as it can (the reader copies into
//! fixed-size values, so it allocates nothing either). The ankles' gyro damping of a
//! standing rig (humanoid20's, which has as many servos) is on, fed by the bus's gyro.

use driver::clock::{Clock, SimClock};
use driver::output::testing::FakeBus;
use driver::output::{FaultAction, SendError, TimedTargets};
use driver::output::{LoopPhase, OutputConfig, OutputLoop, OutputRig, ServoLimits, ShowView};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steady_state_ticks_do_not_allocate() {
    let n = 20;
    let rig = OutputRig {
        names: (0..n).map(|i| format!("s{i}")).collect(),
        limits: vec![
            ServoLimits {
                min_deg: -90.0,
                max_deg: 90.0,
                max_vel_deg_s: 300.0,
                max_acc_deg_s2: 3000.0,
            };
            n
        ],
        rest_deg: vec![0.0; n],
        actuator_latency_s: 0.03,
        on_fault: FaultAction::DropServo,
        soft_move_min_s: 0.0,
        hold_on_fault: false,
        damping: retarget::stabilizer::GyroDamping::new(
            &retarget::rig::Rig::open("humanoid20").unwrap(),
            retarget::stabilizer::DEFAULT_GAIN_S,
        ),
    };
    assert!(rig.damping.is_some());
    let sim = SimClock::new();
    let clock: Arc<dyn Clock> = Arc::new(sim.clone());
    let (bus, h) = FakeBus::new(&vec![0.0; n], clock.clone());
    h.state().record = false;
    h.state().gyro = Some(glam::Vec3::new(0.2, 0.0, -0.1));
    let view = ShowView::new();
    let cfg = OutputConfig {
        rate_hz: 100.0,
        view: Some(view.clone()),
        ..OutputConfig::default()
    };
    let reading = Arc::new(std::sync::atomic::AtomicBool::new(true));
    let reader = {
        let (view, reading) = (view.clone(), reading.clone());
        std::thread::spawn(move || {
            let mut last = 0;
            while reading.load(Ordering::Acquire) {
                last = view.loop_sample().seq.max(last);
                std::thread::yield_now();
            }
            last
        })
    };
    let handle = OutputLoop::spawn(Box::new(bus), rig, clock, cfg).unwrap();
    let tx = handle.sender();
    let mut deg = vec![0.0f32; n];
    let mut before = 0;
    let mut k = 0u64;
    while k < 1500 {
        let t = k as f64 / 30.0;
        for (i, d) in deg.iter_mut().enumerate() {
            *d = 30.0 * ((t + i as f64 * 0.1).sin() as f32);
        }
        let f = TimedTargets::new(t, &deg).unwrap();
        match tx.try_send(f) {
            Ok(()) => k += 1,
            Err(SendError::Full(_)) => std::thread::sleep(std::time::Duration::from_micros(100)),
            Err(SendError::Closed(_)) => panic!("loop ended early"),
        }
        if k == 300 {
            assert_eq!(handle.phase(), LoopPhase::Running);
            before = ALLOCS.load(Ordering::SeqCst);
        }
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    reading.store(false, Ordering::Release);
    let seen = reader.join().unwrap();
    // The counter does count: starting the loop allocated its buffers.
    assert!(before > 0);
    let t_window = sim.now_s();
    let report = handle.finish().unwrap();
    assert!(report.ticks > 3000, "{} ticks", report.ticks);
    assert!(t_window > 30.0, "window reached {t_window} s of loop time");
    // The view was published and read throughout.
    assert!(seen > 3000, "the reader saw tick {seen}");
    assert_eq!(
        after - before,
        0,
        "allocations during ~{} ticks",
        (t_window - 10.0) * 100.0
    );
}
