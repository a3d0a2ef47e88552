//! What the rig does when the music stops: the dance eases into a gentle idle sway within
//! a beat of the silence (as a dancer stops when the music does), and into the rest pose
//! after a longer one; when the music comes back the dance fades in again.

use glam::{Mat3, Vec3};
use retarget::motion::Pose;
use retarget::FRAME_DIMS;

/// Timings of the idle behaviour: the dance-idle fade in beats (a dancer stops within
/// one), the rest in seconds, as each field says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdleConfig {
    /// Silence before the dance starts easing into the idle sway, beats (of the tempo
    /// last danced, [`IdleBlend::set_beat_period`]; 120 BPM before any).
    pub idle_after_beats: f64,
    /// Length of the fade between dance and idle, beats (both ways) ...
    pub fade_beats: f64,
    /// ... and never shorter than this, seconds (a fast tempo must not snap the rig).
    pub min_fade_s: f64,
    /// Silence before the idle sway starts easing into rest, seconds.
    pub rest_after_s: f64,
    /// Length of the fade between idle and rest, seconds.
    pub rest_fade_s: f64,
    /// Sound that ends a silence must last this long (a click is not music).
    pub wake_after_s: f64,
    /// Period of the idle sway.
    pub sway_period_s: f64,
    /// Amplitude of the idle sway (spine roll), radians.
    pub sway_rad: f32,
}

impl Default for IdleConfig {
    fn default() -> Self {
        Self {
            idle_after_beats: 0.25,
            fade_beats: 0.5,
            min_fade_s: 0.3,
            rest_after_s: 8.0,
            rest_fade_s: 1.5,
            wake_after_s: 0.3,
            sway_period_s: 4.0,
            sway_rad: 0.06,
        }
    }
}

/// What the idle blender is doing, for status and telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IdleState {
    /// Dancing to the music.
    Dancing,
    /// Silence: swaying gently.
    Idle,
    /// Long silence: at rest.
    Resting,
}

/// Blends the dance with the idle sway and the rest pose by how long it has been quiet.
#[derive(Debug, Clone)]
pub struct IdleBlend {
    cfg: IdleConfig,
    /// Time the current silence started, or `None` while there is sound.
    quiet_since: Option<f64>,
    /// Time the current sound started while still counted as silence.
    loud_since: Option<f64>,
    /// Dance weight and idle-vs-rest weight, eased towards their targets.
    dance_w: f64,
    rest_w: f64,
    last_t: Option<f64>,
    /// Beat period the dance-idle timings are counted in, seconds.
    period_s: f64,
    root: Vec3,
    pose: Pose,
}

impl IdleBlend {
    /// A blender starting in the dancing state.
    pub fn new(cfg: IdleConfig) -> Self {
        Self {
            cfg,
            quiet_since: None,
            loud_since: None,
            dance_w: 1.0,
            rest_w: 0.0,
            last_t: None,
            period_s: DEFAULT_PERIOD_S,
            root: Vec3::new(0.0, 0.9, 0.0),
            pose: Pose::rest(),
        }
    }

    /// The beat period being danced (`None`: no tempo, the last one or 120 BPM stays):
    /// how long "within a beat" is.
    pub fn set_beat_period(&mut self, period_s: Option<f64>) {
        if let Some(p) = period_s.filter(|p| p.is_finite() && (0.1..3.0).contains(p)) {
            self.period_s = p;
        }
    }

    /// Seconds from the start of a silence until the dance is half faded into the idle
    /// sway (the state turns [`IdleState::Idle`]).
    pub fn stop_reaction_s(&self) -> f64 {
        self.cfg.idle_after_beats * self.period_s + 0.5 * self.fade_s()
    }

    fn fade_s(&self) -> f64 {
        (self.cfg.fade_beats * self.period_s).max(self.cfg.min_fade_s)
    }

    /// Reports whether the music at time `t_s` is silent (call in time order).
    pub fn observe(&mut self, t_s: f64, silent: bool) {
        if silent {
            self.loud_since = None;
            self.quiet_since.get_or_insert(t_s);
        } else if self.quiet_since.is_some() {
            let since = *self.loud_since.get_or_insert(t_s);
            if t_s - since >= self.cfg.wake_after_s {
                self.quiet_since = None;
                self.loud_since = None;
            }
        }
    }

    /// The current state.
    pub fn state(&self) -> IdleState {
        if self.dance_w > 0.5 {
            IdleState::Dancing
        } else if self.rest_w > 0.5 {
            IdleState::Resting
        } else {
            IdleState::Idle
        }
    }

    /// Blends `frame` (the dance at output time `t_s`, FRAME_DIMS floats) in place.
    pub fn apply(&mut self, t_s: f64, frame: &mut [f32]) {
        let dt = self.last_t.map_or(0.0, |l| (t_s - l).max(0.0));
        self.last_t = Some(t_s);
        let quiet = self.quiet_since.map_or(0.0, |q| (t_s - q).max(0.0));
        let dance_target = if quiet >= self.cfg.idle_after_beats * self.period_s {
            0.0
        } else {
            1.0
        };
        let rest_target = if quiet >= self.cfg.rest_after_s {
            1.0
        } else {
            0.0
        };
        let ease = |w: f64, target: f64, fade_s: f64| {
            let step = dt / fade_s.max(1e-3);
            if w < target {
                (w + step).min(target)
            } else {
                (w - step).max(target)
            }
        };
        self.dance_w = ease(self.dance_w, dance_target, self.fade_s());
        self.rest_w = ease(self.rest_w, rest_target, self.cfg.rest_fade_s);
        if frame.len() < FRAME_DIMS {
            return;
        }
        if self.dance_w >= 1.0 {
            self.root = Vec3::new(frame[0], frame[1], frame[2]);
            return;
        }
        // The still pose: the idle sway (spine roll) faded towards rest.
        let sway = (1.0 - self.rest_w) as f32
            * self.cfg.sway_rad
            * (std::f64::consts::TAU * t_s / self.cfg.sway_period_s).sin() as f32;
        self.pose = Pose::rest();
        self.pose.root = self.root;
        for j in [3usize, 6, 9] {
            self.pose.local[j] = Mat3::from_rotation_z(sway / 3.0);
        }
        let still = self.pose.to_frame();
        let w = smooth(self.dance_w) as f32;
        for (o, s) in frame[3..FRAME_DIMS].iter_mut().zip(&still[3..]) {
            *o = s + w * (*o - s);
        }
        frame[..3].copy_from_slice(&self.root.to_array());
    }
}

/// The beat period before any tempo is known (120 BPM), seconds.
const DEFAULT_PERIOD_S: f64 = 0.5;

/// Smoothstep: fades that start and end gently.
fn smooth(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dance_frame(t: f64) -> Vec<f32> {
        let mut p = Pose::rest();
        p.root = Vec3::new(0.0, 0.9, 0.0);
        p.local[16] = Mat3::from_rotation_x((t * 3.0).sin() as f32);
        p.to_frame().to_vec()
    }

    #[test]
    fn silence_goes_idle_then_rest_and_music_brings_the_dance_back() {
        let mut b = IdleBlend::new(IdleConfig::default());
        let mut states = Vec::new();
        let mut arm = Vec::new();
        for i in 0..(30 * 30) {
            let t = i as f64 / 30.0;
            // Music 0–5 s, silence 5–20 s, music again from 20 s.
            b.observe(t, (5.0..20.0).contains(&t));
            let mut f = dance_frame(t);
            b.apply(t, &mut f);
            states.push(b.state());
            arm.push(Pose::from_frame(&f).local[16]);
        }
        let at = |t: f64| states[(t * 30.0) as usize];
        assert_eq!(at(4.0), IdleState::Dancing);
        assert_eq!(at(9.0), IdleState::Idle);
        assert_eq!(at(18.0), IdleState::Resting);
        assert_eq!(at(25.0), IdleState::Dancing);
        // At rest the arm is still; transitions are continuous (no jumps).
        let still = arm[(18.0 * 30.0) as usize];
        assert!((arm[(19.0 * 30.0) as usize] - still).abs_diff_eq(Mat3::ZERO, 1e-4));
        for w in arm.windows(2) {
            let d = (w[1] - w[0])
                .abs()
                .to_cols_array()
                .iter()
                .cloned()
                .fold(0.0, f32::max);
            assert!(d < 0.2, "jump of {d}");
        }
    }

    #[test]
    fn the_dance_stops_within_a_beat_of_the_music_at_any_tempo() {
        for bpm in [60.0, 90.0, 120.0, 150.0, 200.0] {
            let p = 60.0 / bpm;
            let mut b = IdleBlend::new(IdleConfig::default());
            b.set_beat_period(Some(p));
            assert!(b.stop_reaction_s() <= p, "{bpm}: {} s", b.stop_reaction_s());
            let mut idle_at = None;
            for i in 0..(10 * 300) {
                let t = i as f64 / 300.0;
                b.observe(t, t >= 5.0);
                let mut f = dance_frame(t);
                b.apply(t, &mut f);
                if t < 5.0 {
                    assert_eq!(b.state(), IdleState::Dancing, "{bpm} at {t}");
                } else if b.state() == IdleState::Idle && idle_at.is_none() {
                    idle_at = Some(t);
                }
            }
            let after = idle_at.map(|t| t - 5.0);
            assert!(
                after.is_some_and(|a| a <= p + 1e-2),
                "{bpm}: idle {after:?} s after"
            );
        }
    }

    #[test]
    fn a_click_in_the_silence_does_not_wake_the_dance() {
        let mut b = IdleBlend::new(IdleConfig::default());
        for i in 0..(12 * 30) {
            let t = i as f64 / 30.0;
            let click = (10.0..10.1).contains(&t);
            b.observe(t, !click);
            let mut f = dance_frame(t);
            b.apply(t, &mut f);
        }
        assert_eq!(b.state(), IdleState::Resting);
    }
}
