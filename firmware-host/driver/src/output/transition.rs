//! Coordinated soft moves: the soft start onto the dance, the soft stop to rest, a pause.
//!
//! Every servo leaves together and arrives together along one smooth curve
//! (`from + w(t) · (goal − from)`, `w` a smoothstep), instead of each servo running to its
//! goal at its own soft speed. Relations between the joints that hold at both ends hold
//! on the way: a standing rig's soles stay flat (its hip, knee and ankle pitches keep
//! summing to what they did), so it is not tipped by joints arriving one by one — which
//! is how humanoid20 fell over in the first second of every show under `--bus physics`.
//! The move takes as long as its slowest servo needs at the soft speed and acceleration,
//! and at least the rig's [`OutputRig::soft_move_min_s`](super::OutputRig) (long for a
//! standing rig, whose centre of mass must not be thrown). The guard still bounds every
//! command after the blend.

use super::guard::ServoLimits;

/// What a soft move is heading for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Goal {
    /// The stream's target (moving) or the fixed pose of a pose move.
    Target,
    /// The rig's rest pose.
    Rest,
}

/// How fast a soft move may go: the servos' bounds, the fraction of them a soft move
/// uses, and its shortest duration (s).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pace<'a> {
    pub limits: &'a [ServoLimits],
    pub vel_frac: f32,
    pub min_s: f64,
}

/// One soft move in progress. Allocation-free after [`Transition::new`].
#[derive(Debug, Clone)]
pub(crate) struct Transition {
    from: Vec<f32>,
    goal: Option<Goal>,
    started_s: f64,
    duration_s: f64,
}

impl Transition {
    /// Room for `n` servos; no move in progress.
    pub fn new(n: usize) -> Self {
        Transition {
            from: vec![0.0; n],
            goal: None,
            started_s: 0.0,
            duration_s: 0.0,
        }
    }

    /// The goal of the move in progress, if any.
    pub fn goal(&self) -> Option<Goal> {
        self.goal
    }

    /// Ends the move (the loop runs on the stream at full speed, or holds).
    pub fn clear(&mut self) {
        self.goal = None;
    }

    /// Starts a move from `from` (this tick's commands) towards `to` at time `now_s`.
    /// Its duration: the slowest servo's at `pace.vel_frac` of its speed and acceleration
    /// bounds, and at least `pace.min_s`. Non-finite entries of `to` do not count.
    pub fn begin(&mut self, goal: Goal, from: &[f32], to: &[f32], pace: Pace<'_>, now_s: f64) {
        let frac = f64::from(pace.vel_frac.clamp(0.01, 1.0));
        let mut duration = pace.min_s.max(0.0);
        for ((f, t), l) in from.iter().zip(to).zip(pace.limits) {
            let d = f64::from((t - f).abs());
            if !d.is_finite() {
                continue;
            }
            // A smoothstep over T peaks at 1.5 d / T in speed and 6 d / T² in acceleration.
            let by_speed = 1.5 * d / (frac * f64::from(l.max_vel_deg_s));
            let by_acc = (6.0 * d / (frac * f64::from(l.max_acc_deg_s2))).sqrt();
            duration = duration.max(by_speed).max(by_acc);
        }
        self.from.copy_from_slice(from);
        self.goal = Some(goal);
        self.started_s = now_s;
        self.duration_s = duration;
    }

    /// How far along the move is at `now_s`, 0 → 1 (smoothstep of the elapsed fraction).
    pub fn weight(&self, now_s: f64) -> f32 {
        if self.duration_s <= 0.0 {
            return 1.0;
        }
        let x = ((now_s - self.started_s) / self.duration_s).clamp(0.0, 1.0);
        (x * x * (3.0 - 2.0 * x)) as f32
    }

    /// Servo `i`'s target this tick for a goal of `goal_deg` (NaN passes through: the
    /// guard holds on it).
    pub fn target(&self, i: usize, goal_deg: f32, w: f32) -> f32 {
        let f = self.from[i];
        if !f.is_finite() {
            return goal_deg;
        }
        f + w * (goal_deg - f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lim() -> ServoLimits {
        ServoLimits {
            min_deg: -150.0,
            max_deg: 150.0,
            max_vel_deg_s: 300.0,
            max_acc_deg_s2: 3000.0,
        }
    }

    /// At 30 % of the bounds, as the output loop's soft moves.
    fn pace(limits: &[ServoLimits], min_s: f64) -> Pace<'_> {
        Pace {
            limits,
            vel_frac: 0.3,
            min_s,
        }
    }

    #[test]
    fn every_servo_arrives_together_and_linear_relations_hold_on_the_way() {
        // Three leg pitches of a flat sole (hip − knee + ankle = 0 at both ends).
        let from = [0.0f32, 0.0, 0.0];
        let to = [15.0f32, 24.0, 9.0];
        let mut t = Transition::new(3);
        t.begin(Goal::Target, &from, &to, pace(&[lim(); 3], 1.5), 10.0);
        assert_eq!(t.goal(), Some(Goal::Target));
        let mut prev = 0.0;
        for k in 0..=40 {
            let now = 10.0 + f64::from(k) * 0.05;
            let w = t.weight(now);
            assert!(w >= prev, "the move goes one way");
            prev = w;
            let q: Vec<f32> = (0..3).map(|i| t.target(i, to[i], w)).collect();
            assert!((q[0] - q[1] + q[2]).abs() < 1e-4, "{q:?}");
        }
        // It lasts the standing rig's minimum, then sits on the goal.
        assert!(t.weight(11.49) < 1.0);
        assert_eq!(t.weight(11.5), 1.0);
        assert_eq!(t.target(1, 24.0, t.weight(12.0)), 24.0);
    }

    #[test]
    fn a_long_move_takes_as_long_as_its_slowest_servo_needs() {
        let mut t = Transition::new(2);
        // 90° at 30 % of 300°/s with a smoothstep's 1.5 × peak: 1.5 s; 6·90/900 → 0.77 s.
        t.begin(
            Goal::Rest,
            &[0.0, 0.0],
            &[90.0, 1.0],
            pace(&[lim(); 2], 0.0),
            0.0,
        );
        assert!(t.weight(1.49) < 1.0 && t.weight(1.5) == 1.0);
        // A NaN goal neither counts nor breaks the blend.
        t.begin(
            Goal::Rest,
            &[0.0, 0.0],
            &[f32::NAN, 1.0],
            pace(&[lim(); 2], 0.0),
            0.0,
        );
        assert!(t.target(0, f32::NAN, 0.5).is_nan());
        assert!(t.weight(1.0) == 1.0);
    }
}
