//! Timestamped servo targets and the interpolation window the loop plays them from.
//!
//! Targets arrive at the motion rate (30 fps), each stamped with the audio-clock time the
//! pose belongs to; the loop ticks faster (50–200 Hz) and commands, at each tick, the pose
//! linearly interpolated between the two frames that bracket the time it needs.

use heapless::Vec as HVec;

/// Most servos one rig may have on the output loop (frames are fixed-size, so sending
/// them never allocates).
pub const MAX_SERVOS: usize = 64;

/// One pose for the rig: degrees per servo in rig order, for audio-clock time `t_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedTargets {
    /// Audio-clock time (seconds) the pose belongs to.
    pub t_s: f64,
    /// Target angle per servo, degrees, rig order.
    pub deg: HVec<f32, MAX_SERVOS>,
}

/// A frame had more servos than [`MAX_SERVOS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a frame of {0} servo targets is more than the output loop's maximum of {MAX_SERVOS}")]
pub struct TooManyServos(pub usize);

impl TimedTargets {
    /// A frame from a slice of degrees.
    pub fn new(t_s: f64, deg: &[f32]) -> Result<Self, TooManyServos> {
        let deg = HVec::from_slice(deg).map_err(|_| TooManyServos(deg.len()))?;
        Ok(Self { t_s, deg })
    }
}

/// The two frames around the play time, plus the newest frame seen (for ordering checks).
#[derive(Debug, Default)]
pub(crate) struct Window {
    /// Latest frame with `t_s <= play time`.
    pub prev: Option<TimedTargets>,
    /// Earliest frame with `t_s > play time`.
    pub next: Option<TimedTargets>,
}

/// What [`Window::sample`] found for the requested time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Sample {
    /// No frame at all yet.
    Empty,
    /// Before the first frame: `out` holds the first frame.
    Early,
    /// Between two frames: `out` holds the interpolation.
    Inside,
    /// Past the newest frame by `by_s` seconds: `out` holds the newest frame.
    Late { by_s: f64 },
}

impl Window {
    /// Time of the newest frame held.
    pub fn newest_t(&self) -> Option<f64> {
        self.next.as_ref().or(self.prev.as_ref()).map(|f| f.t_s)
    }

    /// Whether the window needs another frame to bracket `t_s`.
    pub fn needs_frame(&mut self, t_s: f64) -> bool {
        // Slide: a `next` that is no longer in the future becomes `prev`.
        if self.next.as_ref().is_some_and(|n| n.t_s <= t_s) {
            self.prev = self.next.take();
        }
        self.next.is_none() && self.prev.as_ref().is_none_or(|p| p.t_s <= t_s)
    }

    /// Offers a frame; false (frame dropped) if it is not newer than the newest held.
    pub fn push(&mut self, f: TimedTargets) -> bool {
        if !f.t_s.is_finite() || self.newest_t().is_some_and(|t| f.t_s <= t) {
            return false;
        }
        if self.next.is_some() {
            self.prev = self.next.take();
        }
        self.next = Some(f);
        true
    }

    /// Writes the pose for `t_s` into `out` (rig order) and says how it was found.
    pub fn sample(&self, t_s: f64, out: &mut [f32]) -> Sample {
        match (&self.prev, &self.next) {
            (None, None) => Sample::Empty,
            (None, Some(n)) => {
                copy(&n.deg, out);
                if t_s < n.t_s {
                    Sample::Early
                } else {
                    Sample::Late { by_s: t_s - n.t_s }
                }
            }
            (Some(p), None) => {
                copy(&p.deg, out);
                Sample::Late {
                    by_s: (t_s - p.t_s).max(0.0),
                }
            }
            (Some(p), Some(n)) => {
                if t_s >= n.t_s {
                    copy(&n.deg, out);
                    return Sample::Late { by_s: t_s - n.t_s };
                }
                let span = n.t_s - p.t_s;
                let w = if span > 0.0 {
                    ((t_s - p.t_s) / span).clamp(0.0, 1.0) as f32
                } else {
                    1.0
                };
                for ((o, a), b) in out.iter_mut().zip(&p.deg).zip(&n.deg) {
                    *o = a + (b - a) * w;
                }
                Sample::Inside
            }
        }
    }
}

fn copy(src: &[f32], out: &mut [f32]) {
    for (o, s) in out.iter_mut().zip(src) {
        *o = *s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(t: f64, d: f32) -> TimedTargets {
        TimedTargets::new(t, &[d, -d]).unwrap()
    }

    #[test]
    fn interpolates_between_bracketing_frames() {
        let mut w = Window::default();
        assert!(w.needs_frame(0.05));
        assert!(w.push(f(0.0, 0.0)));
        assert!(w.needs_frame(0.05));
        assert!(w.push(f(0.1, 10.0)));
        assert!(!w.needs_frame(0.05));
        let mut out = [0.0; 2];
        assert_eq!(w.sample(0.025, &mut out), Sample::Inside);
        assert!((out[0] - 2.5).abs() < 1e-5 && (out[1] + 2.5).abs() < 1e-5);
        // Past the newest: hold it and say by how much.
        assert!(w.needs_frame(0.15));
        match w.sample(0.15, &mut out) {
            Sample::Late { by_s } => assert!((by_s - 0.05).abs() < 1e-9),
            s => panic!("{s:?}"),
        }
        assert_eq!(out[0], 10.0);
    }

    #[test]
    fn rejects_frames_that_go_back_in_time() {
        let mut w = Window::default();
        assert!(w.push(f(1.0, 0.0)));
        assert!(!w.push(f(0.5, 1.0)));
        assert!(!w.push(f(1.0, 1.0)));
        assert!(!w.push(f(f64::NAN, 1.0)));
        let mut out = [0.0; 2];
        assert_eq!(w.sample(0.5, &mut out), Sample::Early);
    }

    #[test]
    fn too_many_servos_is_an_error() {
        assert!(TimedTargets::new(0.0, &[0.0; MAX_SERVOS + 1]).is_err());
    }
}
