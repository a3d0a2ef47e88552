//! A test double [`ServoBus`]: records every command and models first-order servo motion,
//! with switches for the faults the output loop must survive (a servo that reports a
//! hardware error, one that stops answering, a port that goes away and comes back, a run
//! of failed transactions).
//!
//! Used by the output loop's tests and by the jitter benchmark (as a bus that costs
//! nothing). The emulated Dynamixel servos of `bus::sim` are the faithful model; this one
//! is deliberately simple so a test can say exactly what the servos did.

use crate::bus::{BusError, FoundServo, ServoBus, ServoHealth};
use crate::clock::Clock;
use std::sync::{Arc, Mutex, MutexGuard};

/// A fault switched on at a given clock time (see [`FakeState::schedule`]).
#[derive(Debug, Clone, PartialEq)]
pub enum FakeEvent {
    /// Servo `.0` starts reporting hardware error status `.1`.
    HardwareError(usize, u8),
    /// Servo `.0` stops answering.
    Kill(usize),
    /// The port goes away.
    Unplug,
    /// The port comes back.
    Replug,
    /// The next `.0` writes fail with a protocol error.
    FailWrites(u32),
}

/// Everything the fake bus knows, shared with its [`FakeBusHandle`].
#[derive(Debug, Clone)]
pub struct FakeState {
    /// Present position per servo, degrees.
    pub pos: Vec<f32>,
    /// Last goal written per servo.
    pub goal: Vec<f32>,
    /// Torque on?
    pub torque: bool,
    /// First-order time constant of the servo response, seconds.
    pub tau_s: f64,
    /// Top speed of the modelled servos, deg/s.
    pub max_speed_deg_s: f32,
    /// Record every write in `writes` (turn off for allocation-free benchmarks).
    pub record: bool,
    /// `(clock time, goals)` of every successful write, when `record`.
    pub writes: Vec<(f64, Vec<f32>)>,
    /// `(clock time, on)` of every successful torque change.
    pub torque_log: Vec<(f64, bool)>,
    /// Hardware error status reported per servo (0 = fine).
    pub hw_error: Vec<u8>,
    /// Servos that no longer answer reads.
    pub dead: Vec<bool>,
    /// The port is gone: every call fails with `Disconnected`, `reconnect` with `Port`.
    pub unplugged: bool,
    /// Clock time of the first successful write after the last replug.
    pub first_write_after_replug_s: Option<f64>,
    /// Clock time of the last replug.
    pub replugged_at_s: Option<f64>,
    /// The next this many writes fail with a protocol error.
    pub fail_writes: u32,
    /// Reconnect attempts seen.
    pub reconnect_attempts: u64,
    /// Faults to switch on at clock times, applied as the clock passes them (in order).
    pub schedule: Vec<(f64, FakeEvent)>,
    /// What the rig's gyro reads (base frame, rad/s); `None`: the bus has no gyro.
    pub gyro: Option<glam::Vec3>,
    last_update_s: f64,
}

impl FakeState {
    fn apply_schedule(&mut self, now: f64) {
        while let Some((t, _)) = self.schedule.first() {
            if *t > now {
                break;
            }
            let (t, ev) = self.schedule.remove(0);
            match ev {
                FakeEvent::HardwareError(i, e) => {
                    if let Some(h) = self.hw_error.get_mut(i) {
                        *h = e;
                    }
                }
                FakeEvent::Kill(i) => {
                    if let Some(d) = self.dead.get_mut(i) {
                        *d = true;
                    }
                }
                FakeEvent::Unplug => self.unplugged = true,
                FakeEvent::Replug => {
                    self.unplugged = false;
                    self.replugged_at_s = Some(t);
                    self.first_write_after_replug_s = None;
                }
                FakeEvent::FailWrites(n) => self.fail_writes = n,
            }
        }
    }

    fn advance(&mut self, now: f64) {
        self.apply_schedule(now);
        let dt = now - self.last_update_s;
        self.last_update_s = now;
        if dt <= 0.0 || !self.torque {
            return;
        }
        let k = (1.0 - (-dt / self.tau_s.max(1e-6)).exp()) as f32;
        let cap = self.max_speed_deg_s * dt as f32;
        for (p, g) in self.pos.iter_mut().zip(&self.goal) {
            let step = ((g - *p) * k).clamp(-cap, cap);
            *p += step;
        }
    }
}

/// The test's grip on a [`FakeBus`] that the loop owns.
#[derive(Debug, Clone)]
pub struct FakeBusHandle(Arc<Mutex<FakeState>>);

impl FakeBusHandle {
    /// Locks the shared state (a poisoned lock is still read: it only holds numbers).
    pub fn state(&self) -> MutexGuard<'_, FakeState> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Pulls the plug.
    pub fn unplug(&self) {
        self.state().unplugged = true;
    }

    /// Puts the port back at clock time `now_s`.
    pub fn replug(&self, now_s: f64) {
        let mut s = self.state();
        s.unplugged = false;
        s.replugged_at_s = Some(now_s);
        s.first_write_after_replug_s = None;
    }
}

/// The fake bus itself (see the module docs).
pub struct FakeBus {
    state: Arc<Mutex<FakeState>>,
    clock: Arc<dyn Clock>,
    health: Vec<ServoHealth>,
}

impl FakeBus {
    /// `start_deg.len()` servos at `start_deg`, torque off, τ = 50 ms, 600 °/s top speed.
    pub fn new(start_deg: &[f32], clock: Arc<dyn Clock>) -> (Self, FakeBusHandle) {
        let n = start_deg.len();
        let state = Arc::new(Mutex::new(FakeState {
            pos: start_deg.to_vec(),
            goal: start_deg.to_vec(),
            torque: false,
            tau_s: 0.05,
            max_speed_deg_s: 600.0,
            record: true,
            writes: Vec::new(),
            torque_log: Vec::new(),
            hw_error: vec![0; n],
            dead: vec![false; n],
            unplugged: false,
            first_write_after_replug_s: None,
            replugged_at_s: None,
            fail_writes: 0,
            reconnect_attempts: 0,
            schedule: Vec::new(),
            gyro: None,
            last_update_s: clock.now_s(),
        }));
        let bus = Self {
            state: state.clone(),
            clock,
            health: vec![
                ServoHealth {
                    responding: true,
                    ..ServoHealth::default()
                };
                n
            ],
        };
        (bus, FakeBusHandle(state))
    }

    fn lock(&self) -> MutexGuard<'_, FakeState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

fn gone() -> BusError {
    BusError::Disconnected {
        port: "fake".into(),
    }
}

impl ServoBus for FakeBus {
    fn write_positions_deg(&mut self, targets_deg: &[f32]) -> Result<(), BusError> {
        let now = self.clock.now_s();
        let mut s = self.lock();
        s.advance(now);
        if s.unplugged {
            return Err(gone());
        }
        if s.fail_writes > 0 {
            s.fail_writes -= 1;
            return Err(BusError::Protocol("injected write failure".into()));
        }
        for (g, t) in s.goal.iter_mut().zip(targets_deg) {
            *g = *t;
        }
        if s.record {
            s.writes.push((now, targets_deg.to_vec()));
        }
        if s.replugged_at_s.is_some() && s.first_write_after_replug_s.is_none() {
            s.first_write_after_replug_s = Some(now);
        }
        Ok(())
    }

    fn read_gyro_rad_s(&mut self) -> Result<Option<glam::Vec3>, BusError> {
        let s = self.lock();
        if s.unplugged {
            return Err(gone());
        }
        Ok(s.gyro)
    }

    fn read_positions_deg(&mut self, out: &mut [f32]) -> Result<(), BusError> {
        let now = self.clock.now_s();
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.advance(now);
        if s.unplugged {
            return Err(gone());
        }
        for (i, o) in out.iter_mut().enumerate() {
            let dead = s.dead.get(i).copied().unwrap_or(true);
            *o = if dead {
                f32::NAN
            } else {
                s.pos.get(i).copied().unwrap_or(f32::NAN)
            };
            if let Some(h) = self.health.get_mut(i) {
                h.responding = !dead;
                if dead {
                    h.timeouts += 1;
                }
                h.hardware_error = s.hw_error.get(i).copied().unwrap_or(0);
            }
        }
        Ok(())
    }

    fn set_torque(&mut self, on: bool) -> Result<(), BusError> {
        let now = self.clock.now_s();
        let mut s = self.lock();
        s.advance(now);
        if s.unplugged {
            return Err(gone());
        }
        s.torque = on;
        s.torque_log.push((now, on));
        Ok(())
    }

    fn scan(&mut self) -> Result<Vec<FoundServo>, BusError> {
        let s = self.lock();
        if s.unplugged {
            return Err(gone());
        }
        Ok((0..s.pos.len())
            .filter(|&i| !s.dead[i])
            .map(|i| FoundServo {
                id: i as u8 + 1,
                model_number: 0,
                firmware: None,
            })
            .collect())
    }

    fn health(&self) -> &[ServoHealth] {
        &self.health
    }

    fn reconnect(&mut self) -> Result<(), BusError> {
        let now = self.clock.now_s();
        let mut s = self.lock();
        s.apply_schedule(now);
        s.reconnect_attempts += 1;
        if s.unplugged {
            Err(BusError::Port {
                port: "fake".into(),
                message: "no such device".into(),
            })
        } else {
            Ok(())
        }
    }

    fn describe(&self) -> String {
        "fake".into()
    }
}

/// Every write a [`RecordingBus`] passed on: clock time, commands, whether the bus took it.
pub type WriteLog = Arc<Mutex<Vec<(f64, Vec<f32>, bool)>>>;

/// Wraps any bus and records every command the loop sends through it (for checking
/// limits on the real protocol stack, e.g. the simulated XL430s).
pub struct RecordingBus<B: ServoBus> {
    inner: B,
    clock: Arc<dyn Clock>,
    log: WriteLog,
}

impl<B: ServoBus> RecordingBus<B> {
    /// Wraps `inner`; the returned log fills as the loop writes.
    pub fn new(inner: B, clock: Arc<dyn Clock>) -> (Self, WriteLog) {
        let log: WriteLog = Arc::default();
        (
            Self {
                inner,
                clock,
                log: log.clone(),
            },
            log,
        )
    }
}

impl<B: ServoBus> ServoBus for RecordingBus<B> {
    fn write_positions_deg(&mut self, targets_deg: &[f32]) -> Result<(), BusError> {
        let t = self.clock.now_s();
        let r = self.inner.write_positions_deg(targets_deg);
        self.log.lock().unwrap_or_else(|e| e.into_inner()).push((
            t,
            targets_deg.to_vec(),
            r.is_ok(),
        ));
        r
    }
    fn read_positions_deg(&mut self, out: &mut [f32]) -> Result<(), BusError> {
        self.inner.read_positions_deg(out)
    }
    fn set_torque(&mut self, on: bool) -> Result<(), BusError> {
        self.inner.set_torque(on)
    }
    fn torque_off_now(&mut self) -> Result<(), BusError> {
        self.inner.torque_off_now()
    }
    fn scan(&mut self) -> Result<Vec<FoundServo>, BusError> {
        self.inner.scan()
    }
    fn extra_telemetry_columns(&self) -> &'static [&'static str] {
        self.inner.extra_telemetry_columns()
    }

    fn extra_telemetry(&self, out: &mut [f32]) {
        self.inner.extra_telemetry(out)
    }

    fn physics_summary(&self) -> Option<crate::bus::sim::PhysicsSummary> {
        self.inner.physics_summary()
    }

    fn read_gyro_rad_s(&mut self) -> Result<Option<glam::Vec3>, BusError> {
        self.inner.read_gyro_rad_s()
    }

    fn health(&self) -> &[ServoHealth] {
        self.inner.health()
    }
    fn reconnect(&mut self) -> Result<(), BusError> {
        self.inner.reconnect()
    }
    fn reboot(&mut self, servo_index: usize) -> Result<(), BusError> {
        self.inner.reboot(servo_index)
    }
    fn describe(&self) -> String {
        self.inner.describe()
    }
}
