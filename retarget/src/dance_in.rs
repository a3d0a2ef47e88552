//! The dance-in: how a show gets from the rig's rest pose into the dance's first poses.
//!
//! A dance's first frame can be far from the rest pose the rig stands in when the show
//! starts: a real dancer may begin in a deep crouch (CMU's salsa takes start with the
//! hips bent 45°). Handed straight to the limit filter, that step is taken at the servos'
//! full speed and acceleration, which the servos can do but a standing rig's balance
//! cannot: the centre of mass accelerates so hard that the zero-moment point leaves the
//! feet within four frames and the show falls back to its safe stand before it has
//! danced (every held-out CMU take did, under `--bus physics`). [`DanceIn`] instead
//! blends from the rest pose to the dance over [`DANCE_IN_S`], with a weight whose
//! velocity and acceleration are zero at both ends (the quintic "smootherstep"), so the
//! step into the dance is as gentle as the dance itself.

/// How long the dance-in takes (s).
///
/// One second: the largest excursion of a real dancer's starting pose from the rest
/// pose (about 45° at the hips) then accelerates the joints by at most
/// `5.77 · 45° / 1 s²` ≈ 260°/s², of the order of the dance's own accelerations.
pub const DANCE_IN_S: f32 = 1.0;

/// The weight of the dance against the rest pose during the dance-in: 0 at the first
/// frame, 1 from [`DANCE_IN_S`] on (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DanceIn {
    frames: u64,
    index: u64,
}

impl DanceIn {
    /// A dance-in at `fps` frames per second (a non-finite or non-positive rate: none).
    pub fn new(fps: f32) -> Self {
        Self {
            frames: frames_in(DANCE_IN_S, fps),
            index: 0,
        }
    }

    /// Starts the dance-in again (the next frame is the first).
    pub fn reset(&mut self) {
        self.index = 0;
    }

    /// The weight of the next frame (0..=1), and advances one frame.
    pub fn next_weight(&mut self) -> f32 {
        let w = if self.index >= self.frames {
            1.0
        } else {
            smootherstep(self.index as f32 / self.frames as f32)
        };
        self.index = self.index.saturating_add(1);
        w
    }

    /// Blends `deg` (servo order) toward `rest_deg` by the next frame's weight, in place.
    pub fn apply(&mut self, rest_deg: &[f32], deg: &mut [f32]) {
        let w = self.next_weight();
        if w < 1.0 {
            for (d, r) in deg.iter_mut().zip(rest_deg) {
                *d = r + w * (*d - r);
            }
        }
    }
}

/// How long the dance-out takes (s): as long as the dance-in (2 s made no difference to
/// the one song whose rig still tipped over at the end, rocking before the dance ended).
pub const DANCE_OUT_S: f32 = 1.0;

/// The weights of the dance-out, the mirror of the dance-in: how a standing rig's show
/// gets from its last pose back to rest when the dance ends, [`DANCE_OUT_S`] of frames at
/// `fps` whose weight (of the last pose against rest) falls from 1 to 0 with zero
/// velocity and acceleration at both ends. Fed through the limits and balance like the
/// dance, so the rig walks home on a balanced path; the output loop's soft stop, a
/// straight line in joint space under its guard and outside balance, then has nothing
/// left to do. Ends with 0 (empty for a non-finite or non-positive rate).
pub fn dance_out_weights(fps: f32) -> impl Iterator<Item = f32> {
    let frames = frames_in(DANCE_OUT_S, fps);
    (1..=frames).map(move |k| 1.0 - smootherstep(k as f32 / frames as f32))
}

/// Frames in `seconds` at `fps` (none for a non-finite or non-positive rate).
fn frames_in(seconds: f32, fps: f32) -> u64 {
    if fps.is_finite() && fps > 0.0 {
        (seconds * fps).round() as u64
    } else {
        0
    }
}

/// `6x⁵ − 15x⁴ + 10x³` on `[0, 1]`: rises from 0 to 1 with zero slope and curvature at both ends.
fn smootherstep(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (x * (6.0 * x - 15.0) + 10.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dance_out_falls_from_one_to_zero_over_a_second_smoothly() {
        let w: Vec<f32> = dance_out_weights(30.0).collect();
        assert_eq!(w.len(), 30);
        assert_eq!(*w.last().unwrap(), 0.0);
        assert!(w[0] > 0.99 && w.windows(2).all(|p| p[1] < p[0]), "{w:?}");
        // Gentle at both ends: the first and last steps are the smallest.
        let steps: Vec<f32> = w.windows(2).map(|p| p[0] - p[1]).collect();
        let mid = steps[steps.len() / 2];
        assert!(1.0 - w[0] < 0.1 * mid && w[28] < 0.1 * mid, "{w:?}");
        assert_eq!(dance_out_weights(f32::NAN).count(), 0);
    }

    #[test]
    fn the_weight_rises_from_zero_to_one_over_a_second_and_stays() {
        let mut d = DanceIn::new(30.0);
        let w: Vec<f32> = (0..60).map(|_| d.next_weight()).collect();
        assert_eq!(w[0], 0.0);
        assert!(w.windows(2).all(|p| p[1] >= p[0]));
        assert!(w[15] > 0.4 && w[15] < 0.6, "{}", w[15]);
        assert!(w[30..].iter().all(|&x| x == 1.0));
        // Gentle at both ends: the first and last steps are small.
        assert!(w[1] < 0.001 && 1.0 - w[29] < 0.001);
        d.reset();
        assert_eq!(d.next_weight(), 0.0);
    }

    #[test]
    fn a_far_first_pose_is_reached_without_a_jerk() {
        let rest = [0.0f32, 10.0];
        let mut d = DanceIn::new(30.0);
        let mut out = Vec::new();
        for _ in 0..40 {
            let mut deg = [45.0f32, 10.0];
            d.apply(&rest, &mut deg);
            out.push(deg[0]);
            assert_eq!(deg[1], 10.0);
        }
        assert_eq!(out[0], 0.0);
        assert_eq!(out[39], 45.0);
        // Largest second difference (°/frame²) against 45° in one step.
        let acc = out
            .windows(3)
            .map(|p| (p[2] - 2.0 * p[1] + p[0]).abs())
            .fold(0.0, f32::max);
        assert!(acc < 0.35, "{acc}");
    }

    #[test]
    fn a_bad_rate_means_no_dance_in() {
        for fps in [0.0, -3.0, f32::NAN] {
            assert_eq!(DanceIn::new(fps).next_weight(), 1.0);
        }
    }
}
