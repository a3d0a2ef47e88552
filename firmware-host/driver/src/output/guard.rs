//! The hard limiter every command passes through last: position, velocity and
//! acceleration bounds per servo, whatever the caller sent (NaN and infinities included).
//!
//! It is deliberately independent of `retarget::limits` (defence in depth: a bug in one
//! does not defeat both). It works on the discrete command sequence the bus sees, one
//! sample per tick: with `x[k]` the command of tick `k` and `dt` the tick period,
//!
//! - `min_deg <= x[k] <= max_deg`,
//! - `|x[k] - x[k-1]| / dt <= max_vel_deg_s`,
//! - `|v[k] - v[k-1]| / dt <= max_acc_deg_s2` with `v[k] = (x[k] - x[k-1]) / dt`.
//!
//! To honour all three at once it never moves faster than a speed from which it can still
//! stop (decelerating at the bound) before either end of the range, so the position bound
//! holds without ever needing an acceleration-breaking clamp. Within that it follows the
//! target: the target's own velocity is fed forward, and the remaining error is closed
//! with the same braking curve, so a trajectory that is already within bounds comes out
//! unchanged and a jump is reached as fast as the bounds allow.
//!
//! Allocation-free after construction.

/// One servo's bounds, in degrees of the rig's joint space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoLimits {
    /// Lowest allowed command.
    pub min_deg: f32,
    /// Highest allowed command.
    pub max_deg: f32,
    /// Largest allowed speed of the command, deg/s.
    pub max_vel_deg_s: f32,
    /// Largest allowed acceleration of the command, deg/s².
    pub max_acc_deg_s2: f32,
}

impl ServoLimits {
    /// Whether the bounds make sense (finite, `min <= max`, positive speed and acceleration).
    pub fn is_valid(&self) -> bool {
        self.min_deg.is_finite()
            && self.max_deg.is_finite()
            && self.min_deg <= self.max_deg
            && self.max_vel_deg_s.is_finite()
            && self.max_vel_deg_s > 0.0
            && self.max_acc_deg_s2.is_finite()
            && self.max_acc_deg_s2 > 0.0
    }

    /// `deg` clamped into `[min, max]`; NaN becomes `fallback` (itself clamped).
    pub fn clamp(&self, deg: f32, fallback: f32) -> f32 {
        let d = if deg.is_nan() { fallback } else { deg };
        let d = if d.is_nan() { self.min_deg } else { d };
        d.clamp(self.min_deg, self.max_deg)
    }
}

/// Per-servo state of the limiter: the last command, its velocity, the last target.
#[derive(Debug, Clone, Copy)]
struct Track {
    x: f64,
    v: f64,
    /// Last (clamped) target, for the target-velocity feed-forward; NaN after a reset.
    target: f64,
}

/// Shapes raw targets into commands that respect every servo's bounds.
#[derive(Debug, Clone)]
pub struct Guard {
    limits: Vec<ServoLimits>,
    track: Vec<Track>,
    dt: f64,
}

/// Fastest speed from which a discrete deceleration at `a` (one step of `dt` at a time)
/// still stops within `dist`, this step included: n(n+1)/2 · a·dt² ≤ dist − a·dt²/8,
/// v = n·a·dt. The a·dt²/8 margin covers a fractional last braking step. Within one
/// step's reach (dist ≤ a·dt²) landing on the point and stopping next step is allowed too.
fn braking_speed(dist: f64, a: f64, dt: f64) -> f64 {
    let adt2 = a * dt * dt;
    let d_safe = (dist - adt2 / 8.0).max(0.0);
    let n = (-1.0 + (1.0 + 8.0 * d_safe / adt2).sqrt()) / 2.0;
    let v_brake = n * a * dt;
    // Close enough to land exactly on the point this step and stop the next.
    let v_land = if dist / dt <= a * dt { dist / dt } else { 0.0 };
    v_brake.max(v_land)
}

impl Guard {
    /// A limiter for `limits.len()` servos at one command every `dt_s` seconds, starting at
    /// rest at `start_deg` (clamped into the bounds; NaN entries start at the bound's middle).
    pub fn new(limits: &[ServoLimits], dt_s: f64, start_deg: &[f32]) -> Self {
        let mut g = Self {
            limits: limits.to_vec(),
            track: vec![
                Track {
                    x: 0.0,
                    v: 0.0,
                    target: f64::NAN
                };
                limits.len()
            ],
            dt: dt_s,
        };
        g.reset(start_deg);
        g
    }

    /// Puts every servo at rest at `start_deg` (clamped; NaN → middle of the range).
    pub fn reset(&mut self, start_deg: &[f32]) {
        for (i, (t, l)) in self.track.iter_mut().zip(&self.limits).enumerate() {
            let mid = 0.5 * (l.min_deg + l.max_deg);
            let s = start_deg.get(i).copied().unwrap_or(mid);
            *t = Track {
                x: f64::from(l.clamp(s, mid)),
                v: 0.0,
                target: f64::NAN,
            };
        }
    }

    /// The last command of every servo.
    pub fn commands(&self, out: &mut [f32]) {
        for (o, t) in out.iter_mut().zip(&self.track) {
            *o = t.x as f32;
        }
    }

    /// The last command of servo `i`.
    pub fn command(&self, i: usize) -> f32 {
        self.track[i].x as f32
    }

    /// Current command velocity of servo `i`, deg/s.
    pub fn velocity(&self, i: usize) -> f32 {
        self.track[i].v as f32
    }

    /// Number of servos.
    pub fn len(&self) -> usize {
        self.track.len()
    }

    /// True when there are no servos.
    pub fn is_empty(&self) -> bool {
        self.track.is_empty()
    }

    /// The bounds of servo `i`.
    pub fn limits(&self, i: usize) -> &ServoLimits {
        &self.limits[i]
    }

    /// Advances servo `i` one tick toward `target_deg` at no more than
    /// `vel_frac × max_vel` (`vel_frac` in (0, 1]); returns the new command.
    ///
    /// A non-finite target holds the last target (NaN) or saturates at the bound (±∞).
    /// A target moving within bounds is followed without lag (its velocity is fed
    /// forward); one that jumps or stops abruptly is reached as fast as the bounds allow.
    pub fn step(&mut self, i: usize, target_deg: f32, vel_frac: f32) -> f32 {
        let l = self.limits[i];
        let t = &mut self.track[i];
        let dt = self.dt;
        let a = f64::from(l.max_acc_deg_s2);
        let v_rig = f64::from(l.max_vel_deg_s);
        let frac = if vel_frac.is_finite() {
            f64::from(vel_frac.clamp(0.01, 1.0))
        } else {
            1.0
        };
        let v_cap = v_rig * frac;
        let (lo, hi) = (f64::from(l.min_deg), f64::from(l.max_deg));
        let fallback = if t.target.is_nan() { t.x } else { t.target };
        let target = f64::from(l.clamp(target_deg, fallback as f32));

        // Target velocity feed-forward, unless the target jumped (then aim at it afresh).
        let mut u = if t.target.is_nan() {
            0.0
        } else {
            (target - t.target) / dt
        };
        if u.abs() > 1.5 * v_rig {
            u = 0.0;
        }
        let u = u.clamp(-v_cap, v_cap);
        t.target = target;

        // Desired speed relative to the target: brake so as to stop on it, or land on it
        // this tick when it is that close.
        // The error left if we simply moved with the target this tick.
        let err = target - t.x - u * dt;
        let dist = err.abs();
        let v_rel = braking_speed(dist, a, dt).min(dist / dt);
        let v_want = (u + v_rel.copysign(err)).clamp(-v_cap, v_cap);

        // Feasible velocities: acceleration bound, rig speed bound, and braking curves to
        // both position bounds. Each pair of these intervals overlaps whenever the previous
        // step was feasible, so their intersection is never empty.
        let v_max = (t.v + a * dt)
            .min(v_rig)
            .min(braking_speed(hi - t.x, a, dt));
        let v_min = (t.v - a * dt)
            .max(-v_rig)
            .max(-braking_speed(t.x - lo, a, dt));
        let mut v_new = if v_min <= v_max {
            v_want.clamp(v_min, v_max)
        } else {
            // Only reachable through floating-point rounding (the gap is ~1e-13): split it,
            // so no bound is missed by more than rounding.
            0.5 * (v_min + v_max)
        };
        let mut x_new = t.x + v_new * dt;
        // Numerical guard only: the braking curves already keep x inside [min, max].
        if x_new < lo || x_new > hi {
            x_new = x_new.clamp(lo, hi);
            v_new = (x_new - t.x) / dt;
        }
        t.x = x_new;
        t.v = v_new;
        x_new as f32
    }

    /// Holds servo `i` where it is, decelerating within bounds if it was moving.
    pub fn hold(&mut self, i: usize) -> f32 {
        let t = self.track[i];
        // Target the point where a full-rate deceleration would stop.
        let a = f64::from(self.limits[i].max_acc_deg_s2);
        let stop = t.x + t.v.abs() * t.v / (2.0 * a);
        self.track[i].target = f64::NAN;
        self.step(i, stop as f32, 1.0)
    }

    /// Freezes servo `i` at its last command with zero velocity (a dropped servo).
    pub fn freeze(&mut self, i: usize) -> f32 {
        self.track[i].v = 0.0;
        self.track[i].target = f64::NAN;
        self.track[i].x as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lim() -> ServoLimits {
        ServoLimits {
            min_deg: -90.0,
            max_deg: 90.0,
            max_vel_deg_s: 200.0,
            max_acc_deg_s2: 2000.0,
        }
    }

    fn check(seq: &[f32], l: &ServoLimits, dt: f64) {
        let mut prev_v = 0.0f64;
        for w in seq.windows(2) {
            assert!(
                w[1] >= l.min_deg && w[1] <= l.max_deg,
                "{} out of range",
                w[1]
            );
            let v = f64::from(w[1] - w[0]) / dt;
            assert!(
                v.abs() <= f64::from(l.max_vel_deg_s) * 1.0001 + 1e-3,
                "v {v}"
            );
            let acc = (v - prev_v) / dt;
            assert!(
                acc.abs() <= f64::from(l.max_acc_deg_s2) * 1.001 + 0.5,
                "a {acc}"
            );
            prev_v = v;
        }
    }

    #[test]
    fn reaches_a_step_target_without_overshoot_within_bounds() {
        let l = lim();
        let dt = 0.01;
        let mut g = Guard::new(&[l], dt, &[0.0]);
        let mut seq = vec![0.0f32];
        for _ in 0..200 {
            seq.push(g.step(0, 60.0, 1.0));
        }
        check(&seq, &l, dt);
        assert!(seq.iter().all(|&x| x <= 60.0 + 1e-3), "overshoot");
        assert!((seq[seq.len() - 1] - 60.0).abs() < 1e-3);
        // Time-optimal-ish: 60° at 200°/s with 2000°/s² takes 0.4 s; allow 25 % slack.
        let first = seq.iter().position(|&x| (x - 60.0).abs() < 1e-3).unwrap();
        assert!(first <= 50, "took {first} ticks");
    }

    #[test]
    fn nan_holds_and_infinity_saturates() {
        let l = lim();
        let mut g = Guard::new(&[l], 0.01, &[10.0]);
        assert_eq!(g.step(0, f32::NAN, 1.0), 10.0);
        let mut x = 0.0;
        for _ in 0..300 {
            x = g.step(0, f32::INFINITY, 1.0);
        }
        assert!((x - 90.0).abs() < 1e-3);
    }

    #[test]
    fn start_outside_the_range_is_clamped() {
        let g = Guard::new(&[lim()], 0.01, &[500.0]);
        assert_eq!(g.command(0), 90.0);
        let g = Guard::new(&[lim()], 0.01, &[f32::NAN]);
        assert_eq!(g.command(0), 0.0);
    }

    #[test]
    fn reduced_speed_cap_is_respected() {
        let l = lim();
        let dt = 0.02;
        let mut g = Guard::new(&[l], dt, &[-80.0]);
        let mut prev = -80.0f32;
        for _ in 0..200 {
            let x = g.step(0, 80.0, 0.3);
            assert!((x - prev) as f64 / dt <= 60.0 * 1.0001 + 1e-3);
            prev = x;
        }
    }
}
