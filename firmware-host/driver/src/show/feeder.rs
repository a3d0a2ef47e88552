//! SMPL frames → timestamped servo targets: retargeting, limits, body safety and timing.
//!
//! Each 30 fps SMPL frame is mapped onto the rig ([`Retargeter`]), eased in from the rest
//! pose over the show's first second ([`DanceIn`]: a standing rig cannot take a step into
//! a far first pose at full servo speed), passed through the rig's limits
//! ([`LimitFilter`]: soft saturation, velocity/acceleration braking and a two-stage
//! smoothing with exactly one frame of lag), then through the body-safety stage
//! ([`BodySafety`]: self-collision, then balance for a standing rig — the last change to
//! a target before the output loop's guard) and stamped with the audio time it
//! belongs to. The filter's one-frame lag is compensated here: the filter's output for
//! frame `k` is stamped `(k − 1) / fps`, the time of the input it mostly reflects. The
//! rig's actuator latency is compensated downstream, by the output loop, which commands
//! at each tick the pose for `now + actuator_latency`.

use crate::output::{TimedTargets, TooManyServos};
use retarget::dance_in::DanceIn;
use retarget::limits::LimitFilter;
use retarget::mapping::Retargeter;
use retarget::rig::Rig;
use retarget::rig_error::RigError;
use retarget::safety::{BodySafety, FrameSafety, SafetyConfig, SafetyStats};
use retarget::{Pose, Skeleton};

/// Frames of lag the limit filter adds (see `retarget::limits`: `2(1−α)/α` = 1 tick).
pub const FILTER_LAG_FRAMES: f64 = 1.0;

/// Why a feeder could not be built.
#[derive(Debug, thiserror::Error)]
pub enum FeederError {
    /// The rig cannot be retargeted onto (e.g. a bare URDF without drives).
    #[error(transparent)]
    Rig(#[from] RigError),
    /// The rig has more servos than the output loop takes.
    #[error(transparent)]
    TooManyServos(#[from] TooManyServos),
}

/// Turns SMPL frames into [`TimedTargets`] for one rig (see the module docs).
pub struct Feeder {
    retargeter: Retargeter,
    filter: LimitFilter,
    dance_in: DanceIn,
    safety: BodySafety,
    last_safety: FrameSafety,
    pose: Pose,
    rest: Vec<f32>,
    energy: f32,
    raw: Vec<f32>,
    out: Vec<f32>,
    index: u64,
    fps: f64,
    t0_s: f64,
}

impl Feeder {
    /// A feeder for `rig` at `fps` frames per second; frame 0 belongs to audio time
    /// `t0_s`. The filter starts at the rig's rest pose. Balance is on (see
    /// [`Feeder::with_balance`]).
    pub fn new(rig: &Rig, fps: f32, t0_s: f64) -> Result<Self, FeederError> {
        Self::with_balance(rig, fps, t0_s, true)
    }

    /// [`Feeder::new`], with balance on or off (self-collision is always on).
    pub fn with_balance(
        rig: &Rig,
        fps: f32,
        t0_s: f64,
        balance: bool,
    ) -> Result<Self, FeederError> {
        let safety = BodySafety::new(rig, SafetyConfig { balance, fps })?;
        let retargeter = Retargeter::try_new(rig, &Skeleton::smpl_neutral())?;
        let n = rig.servos.len();
        // Checked once here so `push` cannot fail later.
        TimedTargets::new(0.0, &vec![0.0; n])?;
        let mut filter = LimitFilter::new(rig, 1.0 / fps);
        filter.reset(&rig.rest_pose_deg());
        Ok(Self {
            retargeter,
            filter,
            dance_in: DanceIn::new(fps),
            safety,
            last_safety: FrameSafety::default(),
            pose: Pose::rest(),
            rest: rig.rest_pose_deg(),
            energy: 1.0,
            raw: vec![0.0; n],
            out: vec![0.0; n],
            index: 0,
            fps: f64::from(fps),
            t0_s,
        })
    }

    /// Audio time the next frame belongs to, before lag compensation.
    pub fn next_frame_time_s(&self) -> f64 {
        self.t0_s + self.index as f64 / self.fps
    }

    /// Scales the dance toward the rest pose for the frames pushed from now on: 1 the
    /// full motion, 0 standing at rest (clamped to 0..=1; NaN counts as 1). The limit
    /// filter smooths the change.
    pub fn set_energy(&mut self, energy: f32) {
        self.energy = if energy.is_nan() {
            1.0
        } else {
            energy.clamp(0.0, 1.0)
        };
    }

    /// Retargets, limits and makes safe one SMPL frame (147 floats) and stamps it.
    pub fn push(&mut self, frame: &[f32]) -> TimedTargets {
        self.pose.set_from_frame(frame);
        self.push_pose(1.0)
    }

    /// Whether a dance-out ends this rig's shows: a standing rig (balance on) walks home
    /// through balance; a mounted one is left to the output loop's soft stop.
    pub fn needs_dance_out(&self) -> bool {
        self.safety.balances()
    }

    /// The dance-out after the last frame pushed (see
    /// [`retarget::dance_in::dance_out_weights`]): its frames, the last pose blended to
    /// rest, each made safe and stamped as [`Feeder::push`] does, with what the
    /// body-safety stage did to it.
    pub fn dance_out(&mut self) -> Vec<(TimedTargets, FrameSafety)> {
        retarget::dance_in::dance_out_weights(self.fps as f32)
            .map(|w| (self.push_pose(w), self.last_safety))
            .collect()
    }

    /// Retargets the pose last decoded, blends it toward rest by `fade` (and the
    /// operator's energy and the dance-in), limits, makes safe and stamps it.
    fn push_pose(&mut self, fade: f32) -> TimedTargets {
        self.retargeter.frame_deg(&self.pose, &mut self.raw);
        let w = self.energy * self.dance_in.next_weight() * fade;
        if w < 1.0 {
            for (r, rest) in self.raw.iter_mut().zip(&self.rest) {
                *r = rest + w * (*r - rest);
            }
        }
        self.filter.apply(&self.raw, &mut self.out);
        let was_standing_safe = self.safety.in_safe_stand();
        self.last_safety = self.safety.apply(&mut self.out);
        if self.last_safety.safe_stand && !was_standing_safe {
            tracing::warn!(
                frame = self.index,
                margin_m = self.last_safety.balance.margin_m,
                "balance cannot be kept: going to the safe stand pose"
            );
        }
        let t_s = self.t0_s + (self.index as f64 - FILTER_LAG_FRAMES) / self.fps;
        self.index += 1;
        // Invariant: the servo count was checked against MAX_SERVOS in `new`.
        TimedTargets::new(t_s, &self.out).unwrap_or_else(|_| TimedTargets {
            t_s,
            deg: heapless::Vec::new(),
        })
    }

    /// The angles of the last frame pushed (limited and made safe), degrees, rig order.
    pub fn angles(&self) -> &[f32] {
        &self.out
    }

    /// What the body-safety stage did to the last frame pushed.
    pub fn last_safety(&self) -> &FrameSafety {
        &self.last_safety
    }

    /// The body-safety figures over every frame pushed.
    pub fn safety_stats(&self) -> &SafetyStats {
        self.safety.stats()
    }

    /// The servos balance may move (empty for a mounted rig or with balance off).
    pub fn leg_servos(&self) -> Vec<usize> {
        self.safety.leg_servos()
    }

    /// A servo faulted: a standing rig goes to the safe stand (see [`BodySafety`]).
    pub fn servo_faulted(&mut self) {
        self.safety.servo_faulted();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../configs/rigs/humanoid20.toml");
        Rig::load(&path).unwrap()
    }

    #[test]
    fn rest_frames_stay_at_rest_and_are_stamped_one_frame_early() {
        let rig = rig();
        let mut f = Feeder::new(&rig, 30.0, 0.0).unwrap();
        let rest = Pose::rest().to_frame();
        let a = f.push(&rest);
        let b = f.push(&rest);
        assert!((a.t_s + 1.0 / 30.0).abs() < 1e-12);
        assert!(b.t_s.abs() < 1e-12);
        assert_eq!(a.deg.len(), rig.servos.len());
        // The rest pose; a standing rig's legs (servos 8..) carry balance's pre-load
        // against their servos' sag, a fraction of a degree.
        assert!(b.deg[..8].iter().all(|d| d.abs() < 1e-4), "{:?}", b.deg);
        assert!(b.deg[8..].iter().all(|d| d.abs() < 1.0), "{:?}", b.deg);
        assert!(b.deg[8..].iter().any(|d| d.abs() > 0.01), "{:?}", b.deg);
    }

    #[test]
    fn a_standing_rig_walks_home_after_the_dance_and_a_puppet_does_not() {
        let rig = rig();
        let mut f = Feeder::new(&rig, 30.0, 0.0).unwrap();
        assert!(f.needs_dance_out());
        // A deep bow of the SMPL spine and knees, held for two seconds.
        let mut pose = Pose::rest();
        for (joint, deg) in [
            (1usize, -40.0f32),
            (2, -40.0),
            (4, 60.0),
            (5, 60.0),
            (3, 20.0),
        ] {
            pose.local[joint] = glam::Mat3::from_rotation_x(deg.to_radians());
        }
        let frame = pose.to_frame();
        let mut last = None;
        for _ in 0..60 {
            last = Some(f.push(&frame));
        }
        let last = last.unwrap();
        let out = f.dance_out();
        assert_eq!(out.len(), 30);
        // Stamped on, frame by frame, after the dance.
        for (k, (t, s)) in out.iter().enumerate() {
            assert!((t.t_s - last.t_s - (k + 1) as f64 / 30.0).abs() < 1e-9);
            assert!(!s.safe_stand && s.balance.active, "{s:?}");
        }
        // It starts where the dance was and ends at rest (the legs carry their pre-load,
        // the limit filter its one frame of lag).
        let dist = |a: &[f32], b: &[f32]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max)
        };
        let rest = rig.rest_pose_deg();
        assert!(
            dist(&last.deg, &rest) > 10.0,
            "the test pose must be far from rest"
        );
        assert!(dist(&out[0].0.deg, &last.deg) < 2.0);
        assert!(dist(&out[29].0.deg, &rest) < 2.0, "{:?}", out[29].0.deg);
        // The dance resumes at full weight if pushed again (the fade is not kept).
        let again = f.push(&frame);
        assert!(dist(&again.deg, &out[29].0.deg) > 0.0);
        let puppet = Rig::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../configs/rigs/puppet.toml"),
        )
        .unwrap();
        assert!(!Feeder::new(&puppet, 30.0, 0.0).unwrap().needs_dance_out());
    }

    #[test]
    fn targets_stay_inside_the_limits_for_garbage_frames() {
        let rig = rig();
        let mut f = Feeder::new(&rig, 30.0, 0.0).unwrap();
        for k in 0..60 {
            let frame: Vec<f32> = (0..147)
                .map(|i| {
                    if k % 7 == 0 {
                        f32::NAN
                    } else {
                        ((i * k) as f32).sin() * 50.0
                    }
                })
                .collect();
            let t = f.push(&frame);
            for (d, s) in t.deg.iter().zip(&rig.servos) {
                assert!(d.is_finite() && *d >= s.min_deg && *d <= s.max_deg, "{d}");
            }
        }
    }
}
