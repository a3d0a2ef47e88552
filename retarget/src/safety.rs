//! The body-safety stage: what a frame's servo targets go through after retargeting and
//! the limit filter, before they reach the output loop — self-collision
//! ([`crate::collision`], every rig with a body) then balance ([`crate::balance`],
//! standing rigs), then self-collision checked again on what balance changed.
//!
//! When balance cannot be kept (an impossible pose, or [`BodySafety::servo_faulted`]),
//! the stage latches **safe stand**: from then on it brings the rig to its `stand` pose
//! (the rig's rest pose if it has none) through a limit filter at 30 % of each servo's
//! speed and holds it there, whatever the dance asks. The caller reports it.
//!
//! [`SafetyStats`] accumulates the figures a show reports (balance margin min and p5,
//! frames intervened, mean leg-degree change, self-collision corrections and the smallest
//! distance), allocation-free. A rig without a body passes through unchanged.

use crate::balance::{Balance, BalanceConfig, BalanceReport};
use crate::collision::{CollisionReport, SelfCollision};
use crate::dance_in::DanceIn;
use crate::limits::LimitFilter;
use crate::mapping::{Angles, Retargeter};
use crate::motion::{Motion, Pose};
use crate::rig::Rig;
use crate::rig_error::RigError;

/// Speed of the move to the safe stand, as a fraction of each servo's limit.
pub const SAFE_STAND_SPEED_FRACTION: f32 = 0.3;

/// Settings of the safety stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConfig {
    /// Run balance (standing rigs). Self-collision is always on.
    pub balance: bool,
    /// Frames per second of the targets.
    pub fps: f32,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            balance: true,
            fps: 30.0,
        }
    }
}

/// What the stage did to one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameSafety {
    /// Self-collision (before balance).
    pub collision: CollisionReport,
    /// Balance (`active == false`: off or a mounted rig).
    pub balance: BalanceReport,
    /// Smallest link distance of the frame's final targets (m; `inf` without pairs).
    pub final_min_distance_m: f32,
    /// The frame is part of the safe stand (the dance is no longer followed).
    pub safe_stand: bool,
}

/// Bins of the margin histogram: 1 mm each from −10 cm to +10 cm.
const HIST_BINS: usize = 200;
const HIST_LO_M: f32 = -0.1;
const HIST_BIN_M: f32 = 0.001;

/// Figures over every frame a [`BodySafety`] has seen (allocation-free).
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyStats {
    /// Frames seen.
    pub frames: u64,
    /// Frames self-collision changed.
    pub collision_frames: u64,
    /// Smallest link distance over the final targets of every frame (m).
    pub collision_min_distance_m: f32,
    /// Frames balance evaluated (standing rig, balance on, not in safe stand).
    pub balance_frames: u64,
    /// Frames balance changed.
    pub balance_intervened: u64,
    /// Frames balance had to move the COM (not only flatten the soles).
    pub balance_com_shifted: u64,
    /// Smallest balance margin (m).
    pub margin_min_m: f32,
    /// Smallest margin of the dance's poses with their soles made flat but the COM not
    /// moved, each after the frames commanded before it (m): how far the dance alone
    /// would have been from the margin.
    pub margin_before_min_m: f32,
    /// Frames whose margin is below the required one.
    pub margin_short_frames: u64,
    /// Largest support-sole tilt (degrees).
    pub max_sole_tilt_deg: f32,
    /// Sum of the per-frame mean leg-joint change (degrees).
    pub leg_deg_sum: f64,
    /// Largest per-frame mean leg-joint change (degrees).
    pub leg_deg_max: f32,
    /// Frames in safe stand.
    pub safe_stand_frames: u64,
    /// The frame (index from 0) that entered safe stand.
    pub safe_stand_from: Option<u64>,
    hist: [u32; HIST_BINS + 2],
}

impl Default for SafetyStats {
    fn default() -> Self {
        SafetyStats {
            frames: 0,
            collision_frames: 0,
            collision_min_distance_m: f32::INFINITY,
            balance_frames: 0,
            balance_intervened: 0,
            balance_com_shifted: 0,
            margin_min_m: f32::INFINITY,
            margin_before_min_m: f32::INFINITY,
            margin_short_frames: 0,
            max_sole_tilt_deg: 0.0,
            leg_deg_sum: 0.0,
            leg_deg_max: 0.0,
            safe_stand_frames: 0,
            safe_stand_from: None,
            hist: [0; HIST_BINS + 2],
        }
    }
}

impl SafetyStats {
    fn add(&mut self, f: &FrameSafety, required_margin_m: f32) {
        let frame = self.frames;
        self.frames += 1;
        if f.collision.corrected {
            self.collision_frames += 1;
        }
        if f.final_min_distance_m.is_finite() {
            self.collision_min_distance_m =
                self.collision_min_distance_m.min(f.final_min_distance_m);
        }
        if f.safe_stand {
            self.safe_stand_frames += 1;
            self.safe_stand_from.get_or_insert(frame);
        }
        let b = &f.balance;
        if !b.active || f.safe_stand {
            return;
        }
        self.balance_frames += 1;
        if b.intervened {
            self.balance_intervened += 1;
        }
        if b.com_shifted {
            self.balance_com_shifted += 1;
        }
        self.margin_min_m = self.margin_min_m.min(b.margin_m);
        self.margin_before_min_m = self.margin_before_min_m.min(b.margin_before_m);
        if b.margin_m < required_margin_m {
            self.margin_short_frames += 1;
        }
        self.max_sole_tilt_deg = self.max_sole_tilt_deg.max(b.sole_tilt_deg);
        self.leg_deg_sum += f64::from(b.leg_deg_moved);
        self.leg_deg_max = self.leg_deg_max.max(b.leg_deg_moved);
        let bin = ((b.margin_m - HIST_LO_M) / HIST_BIN_M).floor();
        let idx = if bin < 0.0 || bin.is_nan() {
            0
        } else if bin >= HIST_BINS as f32 {
            HIST_BINS + 1
        } else {
            bin as usize + 1
        };
        self.hist[idx] += 1;
    }

    /// The `q`-quantile (0..1) of the balance margin, to 1 mm (the lower edge of its
    /// bin); `None` before any balanced frame.
    pub fn margin_quantile_m(&self, q: f64) -> Option<f32> {
        if self.balance_frames == 0 {
            return None;
        }
        let target = (q.clamp(0.0, 1.0) * self.balance_frames as f64)
            .ceil()
            .max(1.0) as u64;
        let mut seen = 0u64;
        for (i, c) in self.hist.iter().enumerate() {
            seen += u64::from(*c);
            if seen >= target {
                return Some(match i {
                    0 => self.margin_min_m,
                    i if i == HIST_BINS + 1 => HIST_LO_M + HIST_BINS as f32 * HIST_BIN_M,
                    i => (HIST_LO_M + (i - 1) as f32 * HIST_BIN_M).max(self.margin_min_m),
                });
            }
        }
        None
    }

    /// Mean over balanced frames of the mean absolute leg-joint change (degrees).
    pub fn leg_deg_mean(&self) -> f64 {
        if self.balance_frames == 0 {
            0.0
        } else {
            self.leg_deg_sum / self.balance_frames as f64
        }
    }
}

/// The safety stage for one rig (see the module docs).
#[derive(Debug, Clone)]
pub struct BodySafety {
    collision: Option<SelfCollision>,
    balance: Option<Balance>,
    required_margin_m: f32,
    safe_pose: Vec<f32>,
    stand_filter: LimitFilter,
    safe_stand: bool,
    last_out: Vec<f32>,
    before_balance: Vec<f32>,
    stats: SafetyStats,
}

impl BodySafety {
    /// The stage for `rig`. A rig without a body model gets a pass-through stage; a
    /// standing rig with a body needs soles.
    pub fn new(rig: &Rig, cfg: SafetyConfig) -> Result<BodySafety, RigError> {
        let has_body = rig.body.is_some();
        let collision = if has_body {
            Some(SelfCollision::new(rig)?)
        } else {
            None
        };
        let bcfg = BalanceConfig {
            fps: cfg.fps,
            ..BalanceConfig::default()
        };
        let balance = if has_body && cfg.balance {
            let b = Balance::new(rig, bcfg)?;
            b.is_active().then_some(b)
        } else {
            None
        };
        let safe_pose = rig
            .pose_deg("stand")
            .filter(|p| p.len() == rig.servos.len())
            .map_or_else(|| rig.rest_pose_deg(), <[f32]>::to_vec);
        let mut slow = rig.clone();
        for s in &mut slow.servos {
            s.max_vel_deg_s *= SAFE_STAND_SPEED_FRACTION;
        }
        let rest = rig.rest_pose_deg();
        Ok(BodySafety {
            collision,
            balance,
            required_margin_m: bcfg.margin_m,
            safe_pose,
            stand_filter: LimitFilter::new(&slow, 1.0 / cfg.fps),
            safe_stand: false,
            last_out: rest.clone(),
            before_balance: rest,
            stats: SafetyStats::default(),
        })
    }

    /// Whether balance runs (a standing rig with balance on).
    pub fn balances(&self) -> bool {
        self.balance.is_some()
    }

    /// Whether self-collision runs (the rig has a body).
    pub fn checks_collisions(&self) -> bool {
        self.collision.is_some()
    }

    /// The servos balance may move (empty when it does not run).
    pub fn leg_servos(&self) -> Vec<usize> {
        self.balance
            .as_ref()
            .map(|b| b.leg_servos().collect())
            .unwrap_or_default()
    }

    /// Whether the stage is in safe stand.
    pub fn in_safe_stand(&self) -> bool {
        self.safe_stand
    }

    /// The pose safe stand goes to.
    pub fn safe_pose(&self) -> &[f32] {
        &self.safe_pose
    }

    /// The figures so far.
    pub fn stats(&self) -> &SafetyStats {
        &self.stats
    }

    /// A servo faulted: a standing rig can no longer be balanced, so go to safe stand.
    /// (A mounted rig is unaffected: the output loop's fault policy handles it.)
    pub fn servo_faulted(&mut self) {
        if self.balance.is_some() && !self.safe_stand {
            self.enter_safe_stand();
        }
    }

    fn enter_safe_stand(&mut self) {
        self.safe_stand = true;
        self.stand_filter.reset(&self.last_out);
    }

    /// Makes `deg` (servo order, degrees, inside the limits) safe in place; see the
    /// module docs. Real-time path: no allocation.
    pub fn apply(&mut self, deg: &mut [f32]) -> FrameSafety {
        let mut f = FrameSafety {
            final_min_distance_m: f32::INFINITY,
            ..FrameSafety::default()
        };
        if !self.safe_stand {
            if let Some(c) = &mut self.collision {
                f.collision = c.apply(deg);
            }
            if let Some(b) = &mut self.balance {
                let n = self.before_balance.len().min(deg.len());
                self.before_balance[..n].copy_from_slice(&deg[..n]);
                f.balance = b.apply(deg);
                if f.balance.safe_stand {
                    self.enter_safe_stand();
                } else if f.balance.intervened {
                    if let Some(c) = &mut self.collision {
                        let again = c.apply(deg);
                        if again.corrected {
                            f.collision.corrected = true;
                            f.collision.moved_deg += again.moved_deg;
                        }
                    }
                }
            }
        }
        if self.safe_stand {
            f.safe_stand = true;
            let n = self.last_out.len().min(deg.len());
            self.stand_filter.apply(&self.safe_pose, &mut deg[..n]);
        }
        if let Some(c) = &mut self.collision {
            f.final_min_distance_m = c.min_distance(deg).0;
        }
        let n = self.last_out.len().min(deg.len());
        self.last_out[..n].copy_from_slice(&deg[..n]);
        self.stats.add(&f, self.required_margin_m);
        f
    }
}

/// Retarget a whole clip through the dance-in, the limit filter and the safety stage
/// (what a show commands, frame for frame), starting from the rest pose; with the
/// stage's figures.
pub fn safe_motion_deg(
    retargeter: &mut Retargeter,
    m: &Motion,
    cfg: SafetyConfig,
) -> Result<(Angles, SafetyStats), RigError> {
    let rig = retargeter.rig().clone();
    let n = rig.servos.len();
    let fps = m.fps();
    let rest = rig.rest_pose_deg();
    let mut filter = LimitFilter::new(&rig, 1.0 / fps);
    filter.reset(&rest);
    let mut dance_in = DanceIn::new(fps);
    let mut safety = BodySafety::new(&rig, SafetyConfig { fps, ..cfg })?;
    retargeter.reset();
    let mut raw = vec![0.0; n];
    let mut data = vec![0.0; n * m.num_frames()];
    let mut pose = Pose::rest();
    for t in 0..m.num_frames() {
        pose.set_from_frame(m.frame(t));
        retargeter.frame_deg(&pose, &mut raw);
        dance_in.apply(&rest, &mut raw);
        let out = &mut data[t * n..(t + 1) * n];
        filter.apply(&raw, out);
        safety.apply(out);
    }
    Ok((
        Angles {
            fps,
            names: rig.servos.iter().map(|s| s.name.clone()).collect(),
            data,
        },
        safety.stats().clone(),
    ))
}
