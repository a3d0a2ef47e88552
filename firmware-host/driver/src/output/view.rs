//! A look at the running show for a control page: what the output loop commanded and
//! read back at its last tick, and the SMPL frames the show fed it, published so that
//! another thread (the web server) can copy them at its own pace.
//!
//! **Never on the loop's path.** The loop and the show publish with `Mutex::try_lock`:
//! if the reader holds the lock at that moment the sample is skipped (counted), never
//! waited for. Nothing here allocates on the publishing side; all buffers are fixed-size
//! and made when the [`ShowView`] is. The reader ([`ShowView::loop_sample`],
//! [`ShowView::frame_at`]) copies under the lock and does its work (FK, JSON) outside it.

use super::frames::MAX_SERVOS;
use super::LoopPhase;
use crate::bus::ServoHealth;
use retarget::FRAME_DIMS;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// SMPL frames kept for the reader: about 2 s at 30 fps, more than the output queue
/// runs ahead, so the frame at the playhead is still there.
const RING_FRAMES: usize = 64;

/// The output loop at one tick.
#[derive(Debug, Clone, Copy)]
pub struct LoopSample {
    /// Ticks published so far (0: none yet).
    pub seq: u64,
    /// Loop clock time of the tick, seconds.
    pub t_s: f64,
    /// The rig's actuator latency: the loop commands the pose for `t_s + latency`.
    pub actuator_latency_s: f64,
    /// Servos (the first `servos` entries of the arrays are used).
    pub servos: usize,
    /// The command written, degrees.
    pub cmd_deg: [f32; MAX_SERVOS],
    /// The latest present position read, degrees (NaN until known).
    pub pos_deg: [f32; MAX_SERVOS],
    /// The last hardware error status each servo reported (0: none).
    pub hardware_error: [u8; MAX_SERVOS],
    /// Whether each servo answered its last transaction.
    pub responding: [bool; MAX_SERVOS],
    /// Read timeouts so far, per servo.
    pub timeouts: [u64; MAX_SERVOS],
    /// Servos dropped after a fault (their command frozen).
    pub dropped: [bool; MAX_SERVOS],
    /// Torque is on (false before the first tick after an early e-stop and at the end).
    pub torque_on: bool,
    /// What the loop was doing.
    pub phase: LoopPhase,
}

impl LoopSample {
    const EMPTY: LoopSample = LoopSample {
        seq: 0,
        t_s: 0.0,
        actuator_latency_s: 0.0,
        servos: 0,
        cmd_deg: [0.0; MAX_SERVOS],
        pos_deg: [f32::NAN; MAX_SERVOS],
        hardware_error: [0; MAX_SERVOS],
        responding: [true; MAX_SERVOS],
        timeouts: [0; MAX_SERVOS],
        dropped: [false; MAX_SERVOS],
        torque_on: false,
        phase: LoopPhase::SoftStart,
    };
}

/// The SMPL frames most recently fed, with their audio-clock times.
struct FrameRing {
    t_s: [f64; RING_FRAMES],
    frames: Box<[[f32; FRAME_DIMS]; RING_FRAMES]>,
    /// Frames pushed so far (the newest is at `(count - 1) % RING_FRAMES`).
    count: u64,
}

#[derive(Default)]
struct Counts {
    loop_skipped: AtomicU64,
    frames_skipped: AtomicU64,
}

/// The shared view (see the module docs). Cloneable; clones share one view.
#[derive(Clone)]
pub struct ShowView {
    sample: Arc<Mutex<LoopSample>>,
    ring: Arc<Mutex<FrameRing>>,
    counts: Arc<Counts>,
    /// The balance margin of the latest frame fed (f32 bits, metres; NaN: none).
    balance_margin: Arc<AtomicU32>,
}

impl std::fmt::Debug for ShowView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShowView")
            .field("loop_skipped", &self.counts.loop_skipped)
            .field("frames_skipped", &self.counts.frames_skipped)
            .finish_non_exhaustive()
    }
}

impl Default for ShowView {
    fn default() -> Self {
        Self::new()
    }
}

impl ShowView {
    /// An empty view (all buffers made now, none later).
    pub fn new() -> Self {
        Self {
            sample: Arc::new(Mutex::new(LoopSample::EMPTY)),
            ring: Arc::new(Mutex::new(FrameRing {
                t_s: [f64::NEG_INFINITY; RING_FRAMES],
                frames: Box::new([[0.0; FRAME_DIMS]; RING_FRAMES]),
                count: 0,
            })),
            balance_margin: Arc::new(AtomicU32::new(f32::NAN.to_bits())),
            counts: Arc::new(Counts::default()),
        }
    }

    /// A copy of the loop's latest tick (`seq` 0: no tick yet).
    pub fn loop_sample(&self) -> LoopSample {
        match self.sample.lock() {
            Ok(s) => *s,
            Err(poisoned) => *poisoned.into_inner(),
        }
    }

    /// The SMPL frame fed for audio time `t_s` or the newest before it (the oldest kept
    /// if all are later); `None` before any frame. Copied into `out`, its time returned.
    pub fn frame_at(&self, t_s: f64, out: &mut [f32; FRAME_DIMS]) -> Option<f64> {
        let ring = match self.ring.lock() {
            Ok(r) => r,
            Err(poisoned) => poisoned.into_inner(),
        };
        if ring.count == 0 {
            return None;
        }
        let kept = ring.count.min(RING_FRAMES as u64);
        // Newest first: the first frame not after t_s; else the oldest kept.
        let mut pick = None;
        for back in 0..kept {
            let k = ((ring.count - 1 - back) % RING_FRAMES as u64) as usize;
            pick = Some(k);
            if ring.t_s[k] <= t_s {
                break;
            }
        }
        let k = pick?;
        out.copy_from_slice(&ring.frames[k]);
        Some(ring.t_s[k])
    }

    /// Samples the loop could not publish (the reader held the lock) and frames the
    /// show could not.
    pub fn skipped(&self) -> (u64, u64) {
        (
            self.counts.loop_skipped.load(Ordering::Relaxed),
            self.counts.frames_skipped.load(Ordering::Relaxed),
        )
    }

    /// The show's side: records the SMPL frame (its first [`FRAME_DIMS`] floats) for
    /// audio time `t_s`. Allocation-free; skipped (counted) if the reader holds the lock.
    pub fn publish_frame(&self, t_s: f64, frame: &[f32]) {
        let Some(src) = frame.get(..FRAME_DIMS) else {
            return;
        };
        match self.ring.try_lock() {
            Ok(mut ring) => {
                let k = (ring.count % RING_FRAMES as u64) as usize;
                ring.frames[k].copy_from_slice(src);
                ring.t_s[k] = t_s;
                ring.count += 1;
            }
            Err(_) => {
                self.counts.frames_skipped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// The show's side: the balance margin of the frame it just fed (metres; `None`
    /// where no balance stage acts). One atomic store.
    pub fn publish_balance_margin(&self, margin_m: Option<f32>) {
        let bits = margin_m
            .filter(|m| m.is_finite())
            .unwrap_or(f32::NAN)
            .to_bits();
        self.balance_margin.store(bits, Ordering::Relaxed);
    }

    /// The balance margin last published (metres), if any.
    pub fn balance_margin_m(&self) -> Option<f32> {
        Some(f32::from_bits(self.balance_margin.load(Ordering::Relaxed))).filter(|m| m.is_finite())
    }

    /// The output loop's side: one tick. Allocation-free; skipped (counted) if the
    /// reader holds the lock.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn publish_tick(
        &self,
        t_s: f64,
        actuator_latency_s: f64,
        cmd_deg: &[f32],
        pos_deg: &[f32],
        health: &[ServoHealth],
        dropped: &[bool],
        torque_on: bool,
        phase: LoopPhase,
    ) {
        let Ok(mut s) = self.sample.try_lock() else {
            self.counts.loop_skipped.fetch_add(1, Ordering::Relaxed);
            return;
        };
        let n = cmd_deg.len().min(MAX_SERVOS);
        s.seq += 1;
        s.t_s = t_s;
        s.actuator_latency_s = actuator_latency_s;
        s.servos = n;
        s.torque_on = torque_on;
        s.phase = phase;
        for (i, &cmd) in cmd_deg.iter().enumerate().take(n) {
            s.cmd_deg[i] = cmd;
            s.pos_deg[i] = pos_deg.get(i).copied().unwrap_or(f32::NAN);
            let h = health.get(i);
            s.hardware_error[i] = h.map_or(0, |h| h.hardware_error);
            s.responding[i] = h.is_none_or(|h| h.responding);
            s.timeouts[i] = h.map_or(0, |h| h.timeouts);
            s.dropped[i] = dropped.get(i).copied().unwrap_or(false);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_balance_margin_is_the_last_one_published_and_none_without_balance() {
        let v = ShowView::new();
        assert_eq!(v.balance_margin_m(), None);
        v.publish_balance_margin(Some(0.021));
        assert_eq!(v.balance_margin_m(), Some(0.021));
        v.publish_balance_margin(Some(f32::NAN));
        assert_eq!(v.balance_margin_m(), None);
        v.publish_balance_margin(Some(-0.004));
        v.publish_balance_margin(None);
        assert_eq!(v.balance_margin_m(), None);
    }

    #[test]
    fn the_frame_at_the_playhead_is_the_newest_not_after_it() {
        let v = ShowView::new();
        let mut out = [0.0; FRAME_DIMS];
        assert_eq!(v.frame_at(0.0, &mut out), None);
        for k in 0..100 {
            let f = [k as f32; FRAME_DIMS];
            v.publish_frame(k as f64 / 30.0, &f);
        }
        // Kept: frames 36..=99.
        assert_eq!(v.frame_at(50.0 / 30.0 + 1e-6, &mut out), Some(50.0 / 30.0));
        assert_eq!(out[0], 50.0);
        assert_eq!(v.frame_at(10.0, &mut out), Some(99.0 / 30.0));
        assert_eq!(v.frame_at(0.0, &mut out), Some(36.0 / 30.0));
        assert_eq!(out[5], 36.0);
    }

    #[test]
    fn a_tick_published_while_the_reader_holds_the_lock_is_skipped_not_waited_for() {
        let v = ShowView::new();
        let health = vec![ServoHealth::default(); 2];
        let guard = v.sample.lock().unwrap();
        v.publish_tick(
            1.0,
            0.0,
            &[1.0, 2.0],
            &[1.0, 2.0],
            &health,
            &[false; 2],
            true,
            LoopPhase::Running,
        );
        drop(guard);
        assert_eq!(v.skipped().0, 1);
        assert_eq!(v.loop_sample().seq, 0);
        v.publish_tick(
            2.0,
            0.02,
            &[1.0, 2.0],
            &[0.5, f32::NAN],
            &health,
            &[false, true],
            true,
            LoopPhase::Running,
        );
        let s = v.loop_sample();
        assert_eq!((s.seq, s.servos, s.t_s), (1, 2, 2.0));
        assert_eq!(s.cmd_deg[1], 2.0);
        assert!(s.pos_deg[1].is_nan());
        assert!(s.dropped[1] && !s.dropped[0]);
    }
}
