//! Motion accents found as they stream in: local minima of the Gaussian-smoothed joint
//! speed (the moments a dancer "hits" a pose), the same events the beat alignment score
//! (evaluation::metrics::bas) counts.

use glam::Vec3;
use retarget::fk::forward_kinematics_into;
use retarget::{FkFrame, Pose, Skeleton, FRAME_DIMS, NUM_JOINTS};
use std::collections::VecDeque;

/// Streaming detector of speed minima over SMPL frames.
///
/// The speed of frame `i` is the mean distance its 24 joints moved from frame `i − 1`
/// (forward kinematics on the neutral SMPL skeleton, root translation included), as BAS
/// measures it: an accent is when the whole body, hands and feet most, comes to rest,
/// which the 6D rotation channels alone weigh wrongly (a wrist counts as much as a hip).
/// The speeds are smoothed with a Gaussian of `sigma` frames truncated at 2σ, so a minimum at
/// frame `i` is final once frame `i + 2σ + 1` has arrived.
#[derive(Debug, Clone)]
pub struct MinimaDetector {
    kernel: Vec<f64>,
    radius: usize,
    /// Raw speeds of frames `first_speed ..`.
    speeds: VecDeque<f64>,
    first_speed: usize,
    /// Smoothed speeds of the last two finished frames, and the index of the newer one.
    last_two: Option<(f64, f64, usize)>,
    skeleton: Skeleton,
    pose: Pose,
    fk: FkFrame,
    prev_positions: Option<[Vec3; NUM_JOINTS]>,
    frames: usize,
    minima: VecDeque<usize>,
}

impl MinimaDetector {
    /// A detector smoothing with a Gaussian of `sigma` frames (clamped to 0.5..=20).
    pub fn new(sigma: f64) -> Self {
        let sigma = sigma.clamp(0.5, 20.0);
        let radius = (2.0 * sigma).ceil() as usize;
        let mut kernel: Vec<f64> = (0..=2 * radius)
            .map(|i| {
                let x = i as f64 - radius as f64;
                (-0.5 * (x / sigma).powi(2)).exp()
            })
            .collect();
        let sum: f64 = kernel.iter().sum();
        kernel.iter_mut().for_each(|k| *k /= sum);
        Self {
            kernel,
            radius,
            speeds: VecDeque::new(),
            first_speed: 1,
            last_two: None,
            skeleton: Skeleton::smpl_neutral(),
            pose: Pose::rest(),
            fk: FkFrame::default(),
            prev_positions: None,
            frames: 0,
            minima: VecDeque::new(),
        }
    }

    /// Frames pushed so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Frames up to which every minimum has been found (exclusive).
    pub fn final_until(&self) -> usize {
        self.frames.saturating_sub(self.radius + 1)
    }

    /// Pushes one frame ([`FRAME_DIMS`] floats).
    pub fn push(&mut self, frame: &[f32]) {
        let mut cur = [0f32; FRAME_DIMS];
        let n = frame.len().min(FRAME_DIMS);
        cur[..n].copy_from_slice(&frame[..n]);
        self.pose.set_from_frame(&cur);
        forward_kinematics_into(
            &self.skeleton,
            self.pose.root,
            &self.pose.local,
            &mut self.fk,
        );
        if let Some(prev) = &self.prev_positions {
            let s: f64 = self
                .fk
                .positions
                .iter()
                .zip(prev)
                .map(|(a, b)| f64::from(a.distance(*b)))
                .sum::<f64>()
                / NUM_JOINTS as f64;
            self.speeds.push_back(if s.is_finite() { s } else { 0.0 });
        }
        self.prev_positions = Some(self.fk.positions);
        self.frames += 1;
        // Smooth the speed of frame `c` once frames up to c + radius exist (edges clamp).
        while let Some(c) = self.next_centre() {
            let v = self.smoothed(c);
            match self.last_two {
                Some((a, b, i)) => {
                    if b < a && b <= v {
                        self.minima.push_back(i);
                    }
                    self.last_two = Some((b, v, c));
                }
                None => self.last_two = Some((v, v, c)),
            }
            // Keep only what future windows reach.
            while self.first_speed + self.radius < c + 1 && self.speeds.len() > 2 * self.radius + 1
            {
                self.speeds.pop_front();
                self.first_speed += 1;
            }
        }
    }

    /// The next frame whose smoothed speed can be computed, if any.
    fn next_centre(&self) -> Option<usize> {
        let c = self.last_two.map_or(1, |(_, _, i)| i + 1);
        (!self.speeds.is_empty() && c + self.radius < self.first_speed + self.speeds.len())
            .then_some(c)
    }

    fn smoothed(&self, c: usize) -> f64 {
        let last = self.first_speed + self.speeds.len() - 1;
        let r = self.radius as isize;
        (-r..=r)
            .zip(&self.kernel)
            .map(|(d, k)| {
                let i = (c as isize + d).clamp(self.first_speed as isize, last as isize) as usize;
                k * self.speeds[i - self.first_speed]
            })
            .sum()
    }

    /// The minima found (frame indices), oldest first.
    pub fn minima(&self) -> impl Iterator<Item = usize> + '_ {
        self.minima.iter().copied()
    }

    /// Forgets minima before frame `frame`.
    pub fn forget_before(&mut self, frame: usize) {
        while self.minima.front().is_some_and(|&m| m < frame) {
            self.minima.pop_front();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rest pose moved to `x` along X (every joint's speed is |Δx|).
    fn frame(x: f32) -> Vec<f32> {
        let mut f = Pose::rest().to_frame().to_vec();
        f[0] = x;
        f
    }

    #[test]
    fn finds_the_stops_of_a_back_and_forth_motion() {
        // Position sin(2π t / 20): speed minima at the turning points, every 10 frames
        // from frame 5.
        let mut d = MinimaDetector::new(2.0);
        for i in 0..100 {
            d.push(&frame((std::f32::consts::TAU * i as f32 / 20.0).sin()));
        }
        let m: Vec<usize> = d.minima().collect();
        assert!(m.len() >= 8, "{m:?}");
        for w in m.windows(2) {
            assert!((w[1] - w[0]).abs_diff(10) <= 1, "{m:?}");
        }
        assert!(
            m.iter().all(|&i| (i + 5) % 10 <= 1 || (i + 5) % 10 == 9),
            "{m:?}"
        );
        assert!(m.iter().all(|&i| i < d.final_until()));
    }

    #[test]
    fn a_still_pose_has_no_minima_and_memory_stays_bounded() {
        let mut d = MinimaDetector::new(5.0);
        for _ in 0..10_000 {
            d.push(&frame(0.3));
        }
        assert_eq!(d.minima().count(), 0);
        assert!(d.speeds.len() <= 2 * d.radius + 2);
    }
}
