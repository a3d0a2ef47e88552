//! The show's control channel: e-stop, soft stop, pause/resume, accent, energy and genre,
//! from any thread (an OSC listener, a control page) into a running show, lock-free.
//!
//! A [`ShowControl`] is a cloneable handle on a few atomics shared with the output loop
//! (which it reaches directly: it is given to the loop in
//! [`super::OutputConfig::control`]), the show (`driver::show::run`) and the motion job.
//! The other direction, the same handle publishes what the show is doing ([`Status`]):
//! the loop phase, the beat count, servo faults, how the show ended.
//!
//! **The e-stop rule.** [`ShowControl::estop`] stores one flag and a time stamp and
//! unparks the output loop's thread; it takes no lock, allocates nothing and waits for
//! nothing — not the web server, the model or the audio. The loop sleeps between ticks
//! in `park_timeout` slices, so the unpark wakes it at once; its first act is the torque-off
//! write, before the tick's pose. The run then ends with [`super::EndReason::EStop`] and no
//! soft stop (an e-stop means "stop applying force now", not "ease to rest"). The time from
//! the request to the end of that write is [`super::RunReport::estop_latency_s`].
//!
//! Soft stop, pause and resume are flags the loop reads at every tick (at most one period
//! late); accent and energy are read by the motion job and the feeder at every frame,
//! so they act on frames not yet queued (≈ the output queue's length later).

use super::frames::MAX_SERVOS;
use super::LoopPhase;
use model::beatlock::WarpConfig;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, OnceLock};
use std::thread::Thread;
use std::time::{Duration, Instant};

/// A control value out of range (the message names the value and the range).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// Accent outside 0..=4.
    #[error("accent {0}: must be 0 (no pulse) to 4 (the crispest hit)")]
    Accent(f64),
    /// Energy outside 0..=1, or not a number.
    #[error("energy {0}: must be within 0 (stand at rest) and 1 (the full dance)")]
    Energy(f32),
    /// A genre id past the genre list.
    #[error("genre {0}: must be 0..={max} or none (see music::genres)", max = music::genres::GENRES.len() - 1)]
    Genre(u8),
}

/// How hard the dance hits each beat: 0 only moves the motion's own accents onto the
/// beats, 1 a gentle sway into each beat, up to 4, the crispest stop on the beat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Accent(u8);

impl Accent {
    /// The default, 3 (the edge model's best-scoring setting).
    pub const DEFAULT: Accent = Accent(3);

    /// An accent from a number, rounded to the nearest whole step (0..=4).
    pub fn new(k: f64) -> Result<Self, ControlError> {
        if !k.is_finite() || !(-0.5..4.5).contains(&k) {
            return Err(ControlError::Accent(k));
        }
        Ok(Accent(k.round() as u8))
    }

    /// The step, 0..=4.
    pub fn level(self) -> u8 {
        self.0
    }

    /// The beat warp's pulse depth and sharpness for this accent.
    pub fn pulse(self) -> (f64, u32) {
        match self.0 {
            0 => (0.0, 1),
            k => (1.0, u32::from(k)),
        }
    }

    /// `cfg` with this accent's pulse.
    pub fn apply(self, mut cfg: WarpConfig) -> WarpConfig {
        let (pulse, sharpness) = self.pulse();
        cfg.pulse = pulse;
        cfg.sharpness = sharpness;
        cfg
    }
}

/// How a show ended, as the control channel saw it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum ControlEnd {
    /// Still running.
    Running = 0,
    /// Ended by an e-stop: torque off at once.
    EStop = 1,
    /// Ended by a soft stop from the control surface.
    Stopped = 2,
    /// Ended otherwise (the stream's end, a fault, a signal).
    Other = 3,
}

/// A servo fault as published on the control channel (see [`Status::faults`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PublishedFault {
    /// The servo reported this hardware error status.
    HardwareError(u8),
    /// The servo stopped answering.
    Unresponsive,
}

/// `genre` when the operator asked for no genre.
const NO_GENRE: u8 = u8::MAX;
/// `genre` before the operator asked for any (the command line's genre stands).
const GENRE_UNSET: u8 = u8::MAX - 1;
const FAULT_NONE: u32 = 0;
const FAULT_HW: u32 = 0x100;
const FAULT_UNRESPONSIVE: u32 = 0x200;

#[derive(Debug)]
struct State {
    epoch: Instant,
    estop: AtomicBool,
    /// Nanoseconds after `epoch` of the first e-stop request.
    estop_at_ns: AtomicU64,
    stop: AtomicBool,
    paused: AtomicBool,
    accent: AtomicU8,
    energy_bits: AtomicU32,
    genre: AtomicU8,
    /// The output loop's thread, registered when it starts (unparked by `estop`).
    loop_thread: OnceLock<Thread>,
    phase: AtomicU8,
    end: AtomicU8,
    torque_off: AtomicBool,
    beats: AtomicU64,
    faults: [AtomicU32; MAX_SERVOS],
    fault_count: AtomicU32,
    bus_fault: AtomicBool,
}

/// The control handle of one show (see the module docs). Clones share the same show.
#[derive(Debug, Clone)]
pub struct ShowControl {
    state: Arc<State>,
}

impl Default for ShowControl {
    fn default() -> Self {
        Self::new()
    }
}

/// One look at a show through its control handle.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// What the output loop is doing.
    pub phase: LoopPhase,
    /// Paused by the control surface.
    pub paused: bool,
    /// How the show ended (`Running` until it has).
    pub end: ControlEnd,
    /// Torque was turned off at the end.
    pub torque_off: bool,
    /// Beats heard so far (as published by the show).
    pub beats: u64,
    /// The accent in force.
    pub accent: Accent,
    /// The energy in force, 0..=1.
    pub energy: f32,
    /// The genre asked for (`None`: none asked).
    pub genre: Option<u8>,
    /// Faults so far: `(servo index, fault)`, servo order.
    pub faults: Vec<(usize, PublishedFault)>,
    /// The bus failed as a whole.
    pub bus_fault: bool,
}

impl ShowControl {
    /// A fresh handle: running, not paused, accent 3, energy 1, no genre.
    pub fn new() -> Self {
        Self {
            state: Arc::new(State {
                epoch: Instant::now(),
                estop: AtomicBool::new(false),
                estop_at_ns: AtomicU64::new(u64::MAX),
                stop: AtomicBool::new(false),
                paused: AtomicBool::new(false),
                accent: AtomicU8::new(Accent::DEFAULT.0),
                energy_bits: AtomicU32::new(1.0f32.to_bits()),
                genre: AtomicU8::new(GENRE_UNSET),
                loop_thread: OnceLock::new(),
                phase: AtomicU8::new(LoopPhase::SoftStart as u8),
                end: AtomicU8::new(ControlEnd::Running as u8),
                torque_off: AtomicBool::new(false),
                beats: AtomicU64::new(0),
                faults: std::array::from_fn(|_| AtomicU32::new(FAULT_NONE)),
                fault_count: AtomicU32::new(0),
                bus_fault: AtomicBool::new(false),
            }),
        }
    }

    /// EMERGENCY STOP: torque off at once, the show ends. Lock-free, allocation-free,
    /// never blocks; safe to call from any thread, any number of times.
    pub fn estop(&self) {
        let s = &self.state;
        let ns = u64::try_from(s.epoch.elapsed().as_nanos()).unwrap_or(u64::MAX - 1);
        // Keep the first request's time (the latency is measured from it).
        let _ = s
            .estop_at_ns
            .compare_exchange(u64::MAX, ns, Ordering::AcqRel, Ordering::Acquire);
        s.estop.store(true, Ordering::Release);
        if let Some(t) = s.loop_thread.get() {
            t.unpark();
        }
    }

    /// Soft stop: ease to rest, torque off, the show ends.
    pub fn stop(&self) {
        self.state.stop.store(true, Ordering::Release);
    }

    /// Pause: the rig eases to its rest pose and holds it (torque on) while the music
    /// runs on.
    pub fn pause(&self) {
        self.state.paused.store(true, Ordering::Release);
    }

    /// Resume after a pause: soft start back into the dance where the music is now.
    pub fn resume(&self) {
        self.state.paused.store(false, Ordering::Release);
    }

    /// Sets the accent for frames generated from now on.
    pub fn set_accent(&self, accent: Accent) {
        self.state.accent.store(accent.0, Ordering::Release);
    }

    /// Sets the energy, 0 (stand at rest) to 1 (the full dance), for frames fed from
    /// now on.
    pub fn set_energy(&self, energy: f32) -> Result<(), ControlError> {
        if !(energy.is_finite() && (0.0..=1.0).contains(&energy)) {
            return Err(ControlError::Energy(energy));
        }
        self.state
            .energy_bits
            .store(energy.to_bits(), Ordering::Release);
        Ok(())
    }

    /// Asks the dance to change genre (an index into `music::genres::GENRES`; `None` for no
    /// genre), for the tokens generated from now on.
    pub fn set_genre(&self, genre: Option<u8>) -> Result<(), ControlError> {
        match genre {
            Some(g) if usize::from(g) >= music::genres::GENRES.len() => Err(ControlError::Genre(g)),
            g => {
                self.state
                    .genre
                    .store(g.unwrap_or(NO_GENRE), Ordering::Release);
                Ok(())
            }
        }
    }

    /// Whether an e-stop was requested.
    pub fn estop_requested(&self) -> bool {
        self.state.estop.load(Ordering::Acquire)
    }

    /// Whether a soft stop was requested.
    pub fn stop_requested(&self) -> bool {
        self.state.stop.load(Ordering::Acquire)
    }

    /// Whether the show is paused.
    pub fn paused(&self) -> bool {
        self.state.paused.load(Ordering::Acquire)
    }

    /// The accent in force.
    pub fn accent(&self) -> Accent {
        Accent(self.state.accent.load(Ordering::Acquire).min(4))
    }

    /// The energy in force, 0..=1.
    pub fn energy(&self) -> f32 {
        f32::from_bits(self.state.energy_bits.load(Ordering::Acquire))
    }

    /// The genre asked for (`None`: none, or nothing asked).
    pub fn genre(&self) -> Option<u8> {
        self.genre_request().flatten()
    }

    /// The operator's genre request: `None` until one is made, then the genre asked for
    /// (`Some(None)`: dance without a genre).
    pub fn genre_request(&self) -> Option<Option<u8>> {
        match self.state.genre.load(Ordering::Acquire) {
            GENRE_UNSET => None,
            NO_GENRE => Some(None),
            g => Some(Some(g)),
        }
    }

    /// Records that `n` beats have been heard so far (the show's beat clock).
    pub fn publish_beats(&self, n: u64) {
        self.state.beats.store(n, Ordering::Release);
    }

    /// How the show ended (`Running` until it has).
    pub fn end(&self) -> ControlEnd {
        match self.state.end.load(Ordering::Acquire) {
            0 => ControlEnd::Running,
            1 => ControlEnd::EStop,
            2 => ControlEnd::Stopped,
            _ => ControlEnd::Other,
        }
    }

    /// Everything at once.
    pub fn status(&self) -> Status {
        let s = &self.state;
        let faults = s
            .faults
            .iter()
            .enumerate()
            .filter_map(|(i, f)| {
                let code = f.load(Ordering::Acquire);
                match code & 0xF00 {
                    FAULT_HW => Some((i, PublishedFault::HardwareError((code & 0xFF) as u8))),
                    FAULT_UNRESPONSIVE => Some((i, PublishedFault::Unresponsive)),
                    _ => None,
                }
            })
            .collect();
        Status {
            phase: LoopPhase::from_u8(s.phase.load(Ordering::Acquire)),
            paused: self.paused(),
            end: self.end(),
            torque_off: s.torque_off.load(Ordering::Acquire),
            beats: s.beats.load(Ordering::Acquire),
            accent: self.accent(),
            energy: self.energy(),
            genre: self.genre(),
            faults,
            bus_fault: s.bus_fault.load(Ordering::Acquire),
        }
    }

    /// Faults published so far (cheap to poll for a change).
    pub fn fault_count(&self) -> u32 {
        self.state.fault_count.load(Ordering::Acquire)
    }

    // ---- the output loop's side (allocation-free, lock-free) ----

    /// Registers the calling thread as the output loop's (the one `estop` unparks).
    /// Only the first registration counts: one control handle per run.
    pub(crate) fn attach_loop_thread(&self) {
        let _ = self.state.loop_thread.set(std::thread::current());
    }

    /// Time since the e-stop request (`None` without one).
    pub(crate) fn since_estop(&self) -> Option<Duration> {
        let at = self.state.estop_at_ns.load(Ordering::Acquire);
        if at == u64::MAX {
            return None;
        }
        let now = u64::try_from(self.state.epoch.elapsed().as_nanos()).unwrap_or(u64::MAX);
        Some(Duration::from_nanos(now.saturating_sub(at)))
    }

    pub(crate) fn publish_phase(&self, phase: LoopPhase) {
        self.state.phase.store(phase as u8, Ordering::Release);
    }

    pub(crate) fn publish_fault(&self, servo: usize, fault: PublishedFault) {
        let code = match fault {
            PublishedFault::HardwareError(e) => FAULT_HW | u32::from(e),
            PublishedFault::Unresponsive => FAULT_UNRESPONSIVE,
        };
        if let Some(slot) = self.state.faults.get(servo) {
            slot.store(code, Ordering::Release);
            self.state.fault_count.fetch_add(1, Ordering::AcqRel);
        }
    }

    pub(crate) fn publish_bus_fault(&self) {
        self.state.bus_fault.store(true, Ordering::Release);
        self.state.fault_count.fetch_add(1, Ordering::AcqRel);
    }

    pub(crate) fn publish_end(&self, end: ControlEnd, torque_off: bool) {
        self.state.torque_off.store(torque_off, Ordering::Release);
        self.state.end.store(end as u8, Ordering::Release);
    }
}

/// What a motion job has applied of the operator's accent and genre, so it acts only on
/// a change: the job asks [`ControlFollower::changes`] before each token and applies what
/// it returns to its generator and warp.
#[derive(Debug, Clone, Copy)]
pub struct ControlFollower {
    accent: Option<Accent>,
    genre: Option<u8>,
}

/// The changes a job must apply now (see [`ControlFollower`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlChanges {
    /// The beat pulse (depth, sharpness) of a new accent.
    pub pulse: Option<(f64, u32)>,
    /// A new genre (`Some(None)`: dance without one).
    pub genre: Option<Option<u8>>,
}

impl ControlFollower {
    /// A job that started in `genre` (the command line's) with no accent applied yet.
    pub fn new(genre: Option<u8>) -> Self {
        Self {
            accent: None,
            genre,
        }
    }

    /// The accent and genre of `control` that differ from what was applied, now
    /// counted as applied. The genre follows the operator only once one is asked for.
    pub fn changes(&mut self, control: &ShowControl) -> ControlChanges {
        let a = control.accent();
        let pulse = (self.accent != Some(a)).then(|| {
            self.accent = Some(a);
            a.pulse()
        });
        let genre = control
            .genre_request()
            .filter(|&g| g != self.genre)
            .inspect(|&g| self.genre = g);
        ControlChanges { pulse, genre }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accent_levels_map_to_the_warp_pulse() {
        assert_eq!(Accent::new(0.0).map(Accent::pulse), Ok((0.0, 1)));
        assert_eq!(Accent::new(2.4).map(Accent::pulse), Ok((1.0, 2)));
        assert_eq!(Accent::new(4.0).map(Accent::level), Ok(4));
        assert!(Accent::new(4.6).is_err());
        assert!(Accent::new(-1.0).is_err());
        assert!(Accent::new(f64::NAN).is_err());
    }

    #[test]
    fn energy_outside_zero_to_one_is_refused_and_kept_unchanged() {
        let c = ShowControl::new();
        assert!(c.set_energy(1.5).is_err());
        assert!(c.set_energy(f32::NAN).is_err());
        assert_eq!(c.energy(), 1.0);
        c.set_energy(0.25).unwrap();
        assert_eq!(c.energy(), 0.25);
    }

    #[test]
    fn a_genre_request_is_unset_until_made_and_out_of_range_genres_are_refused() {
        let c = ShowControl::new();
        assert_eq!(c.genre_request(), None);
        assert!(c.set_genre(Some(16)).is_err());
        assert_eq!(c.genre_request(), None);
        c.set_genre(Some(15)).unwrap();
        assert_eq!((c.genre_request(), c.genre()), (Some(Some(15)), Some(15)));
        c.set_genre(None).unwrap();
        assert_eq!((c.genre_request(), c.genre()), (Some(None), None));
    }

    #[test]
    fn a_follower_reports_each_accent_and_genre_change_once() {
        let c = ShowControl::new();
        let mut f = ControlFollower::new(Some(2));
        let first = f.changes(&c);
        assert_eq!(first.pulse, Some(Accent::DEFAULT.pulse()));
        assert_eq!(
            first.genre, None,
            "no genre asked: the command line's stands"
        );
        assert_eq!(
            f.changes(&c),
            ControlChanges {
                pulse: None,
                genre: None
            }
        );
        c.set_genre(Some(2)).unwrap();
        assert_eq!(f.changes(&c).genre, None, "the genre already danced");
        c.set_genre(None).unwrap();
        c.set_accent(Accent::new(0.0).unwrap());
        let next = f.changes(&c);
        assert_eq!((next.pulse, next.genre), (Some((0.0, 1)), Some(None)));
        assert_eq!(
            f.changes(&c),
            ControlChanges {
                pulse: None,
                genre: None
            }
        );
    }

    #[test]
    fn the_first_estop_time_is_kept() {
        let c = ShowControl::new();
        assert!(c.since_estop().is_none());
        c.estop();
        std::thread::sleep(Duration::from_millis(5));
        c.estop();
        let d = c.since_estop().unwrap();
        assert!(d >= Duration::from_millis(5), "{d:?}");
        assert!(c.estop_requested());
    }

    #[test]
    fn faults_are_published_per_servo() {
        let c = ShowControl::new();
        c.publish_fault(3, PublishedFault::HardwareError(0x20));
        c.publish_fault(1, PublishedFault::Unresponsive);
        let s = c.status();
        assert_eq!(
            s.faults,
            vec![
                (1, PublishedFault::Unresponsive),
                (3, PublishedFault::HardwareError(0x20))
            ]
        );
        assert_eq!(c.fault_count(), 2);
    }
}
