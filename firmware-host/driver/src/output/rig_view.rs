//! The part of a rig the output loop needs: names, bounds, rest pose, latency, fault policy.

use super::frames::MAX_SERVOS;
use super::guard::ServoLimits;
use super::OutputError;
use retarget::stabilizer::GyroDamping;

/// A standing rig's shortest soft move (s): humanoid20's first crouch (knees 0 → 24°)
/// over 1.5 s keeps its ZMP well inside the soles; done at the soft speed alone (≈ 0.3 s)
/// it rocked onto its toes and fell backwards a second later.
pub const STANDING_SOFT_MOVE_S: f64 = 1.5;

/// What to do when one servo faults.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultAction {
    /// Freeze that servo's command and keep dancing with the others.
    DropServo,
    /// Soft-stop the whole rig.
    StopRig,
}

/// A rig as the output loop sees it, checked once at spawn.
#[derive(Debug, Clone)]
pub struct OutputRig {
    /// Servo names, rig order (telemetry column names).
    pub names: Vec<String>,
    /// Bounds per servo.
    pub limits: Vec<ServoLimits>,
    /// Rest pose, degrees per servo (where soft stops end).
    pub rest_deg: Vec<f32>,
    /// The rig's actuator latency: the loop commands the pose for `now + latency`.
    pub actuator_latency_s: f64,
    /// Fault policy.
    pub on_fault: FaultAction,
    /// Shortest soft move (start, stop, pause) in seconds: every servo moves together
    /// over at least this long. Long for a standing rig (its centre of mass must not be
    /// thrown over its feet), 0 for a mounted one (speed and acceleration decide).
    pub soft_move_min_s: f64,
    /// On a fault that stops the rig, hold every servo where it is with torque on
    /// instead of easing to rest: a standing rig (its weight on a stuck joint would fold
    /// it over if the others moved, and it falls if let go).
    pub hold_on_fault: bool,
    /// The ankles' gyro damping of a standing rig with a gyro on the bus (each tick's
    /// commands get its offsets; see [`retarget::stabilizer`]); `None`: open loop.
    pub damping: Option<GyroDamping>,
}

impl OutputRig {
    /// Checks sizes and bounds; clamps the rest pose into the bounds.
    pub fn validated(mut self) -> Result<Self, OutputError> {
        let n = self.names.len();
        if n == 0 {
            return Err(OutputError::BadRig("the rig has no servos".into()));
        }
        if n > MAX_SERVOS {
            return Err(OutputError::BadRig(format!(
                "the rig has {n} servos, more than the output loop's maximum of {MAX_SERVOS}"
            )));
        }
        if self.limits.len() != n || self.rest_deg.len() != n {
            return Err(OutputError::BadRig(format!(
                "{n} servo names but {} limits and {} rest angles",
                self.limits.len(),
                self.rest_deg.len()
            )));
        }
        for (name, l) in self.names.iter().zip(&self.limits) {
            if !l.is_valid() {
                return Err(OutputError::BadRig(format!(
                    "servo `{name}`: limits min {} max {} max_vel {} max_acc {} must be finite, min <= max, speeds > 0",
                    l.min_deg, l.max_deg, l.max_vel_deg_s, l.max_acc_deg_s2
                )));
            }
        }
        if !self.soft_move_min_s.is_finite() || !(0.0..=10.0).contains(&self.soft_move_min_s) {
            return Err(OutputError::BadRig(format!(
                "shortest soft move {} s must be between 0 and 10 s",
                self.soft_move_min_s
            )));
        }
        if !self.actuator_latency_s.is_finite() || !(0.0..=2.0).contains(&self.actuator_latency_s) {
            return Err(OutputError::BadRig(format!(
                "actuator latency {} s must be between 0 and 2 s",
                self.actuator_latency_s
            )));
        }
        for (r, l) in self.rest_deg.iter_mut().zip(&self.limits) {
            *r = l.clamp(*r, 0.5 * (l.min_deg + l.max_deg));
        }
        Ok(self)
    }
}

impl From<&retarget::rig::Rig> for OutputRig {
    fn from(rig: &retarget::rig::Rig) -> Self {
        Self {
            names: rig.servos.iter().map(|s| s.name.clone()).collect(),
            limits: rig
                .servos
                .iter()
                .map(|s| ServoLimits {
                    min_deg: s.min_deg,
                    max_deg: s.max_deg,
                    max_vel_deg_s: s.max_vel_deg_s,
                    max_acc_deg_s2: s.max_acc_deg_s2,
                })
                .collect(),
            rest_deg: rig.rest_pose_deg(),
            actuator_latency_s: f64::from(rig.actuator_latency_ms) * 1e-3,
            on_fault: match rig.on_fault {
                retarget::rig::FaultPolicy::Drop => FaultAction::DropServo,
                retarget::rig::FaultPolicy::StopRig => FaultAction::StopRig,
            },
            soft_move_min_s: match rig.support {
                retarget::Support::Standing => STANDING_SOFT_MOVE_S,
                retarget::Support::Mounted => 0.0,
            },
            hold_on_fault: rig.support == retarget::Support::Standing,
            damping: GyroDamping::for_rig(rig),
        }
    }
}

impl From<retarget::rig::Rig> for OutputRig {
    fn from(rig: retarget::rig::Rig) -> Self {
        Self::from(&rig)
    }
}
