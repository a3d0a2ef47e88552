//! Gyro damping of a standing rig's ankles: the feedback half of balance.
//!
//! The balance plan ([`crate::balance`]) is open loop: it assumes flat soles and servos
//! that follow it. Under physics a standing humanoid rocks on its soles by a few degrees
//! while the plan still reports its margin, and a rocking sole that is not brought back
//! tips over within a second (`docs/decisions/2026-12-25-gyro-ankle-damping.md`). A gyro
//! on the trunk sees the rocking as the trunk's angular velocity. Each output tick every
//! ankle servo is commanded an offset `gain · (ω · a)`, `a` its axis in the trunk's frame
//! at the commanded pose: the ankle turns the trunk against its own rotation, as the
//! gyro feedback of small position-controlled humanoids does (the ROBOTIS OP's walking
//! balance, after Kajita's damping control). The ankles are each leg's two servos nearest
//! its sole. Offsets are bounded; the output guard still bounds every command.

use crate::balance::leg_chain;
use crate::body::{BodyModel, Support};
use crate::mapping::RigKinematics;
use crate::rig::Rig;
use glam::{Mat3, Vec3};

/// Default damping gain (s: degrees of ankle per degree per second of trunk rotation).
/// Chosen under `--bus physics` (decision record above).
pub const DEFAULT_GAIN_S: f32 = 0.05;

/// The largest offset the damping adds to an ankle (degrees).
pub const MAX_OFFSET_DEG: f32 = 6.0;

/// Servos per leg the damping acts on: the two nearest the sole (pitch and roll).
const ANKLE_SERVOS: usize = 2;

/// The ankle damping of one standing rig (see the module docs).
#[derive(Debug, Clone)]
pub struct GyroDamping {
    gain_s: f32,
    kin: RigKinematics,
    body: BodyModel,
    ankles: Vec<usize>,
    axes: Vec<Vec3>,
    rot: Vec<Mat3>,
    pos: Vec<Vec3>,
}

impl GyroDamping {
    /// The damping a rig's file asks for: a standing rig with an [`crate::rig::Imu`]
    /// whose `damping_s` is positive; `None` otherwise.
    pub fn for_rig(rig: &Rig) -> Option<GyroDamping> {
        rig.imu.and_then(|imu| GyroDamping::new(rig, imu.damping_s))
    }

    /// The damping for `rig` at `gain_s`; `None` for a rig that does not stand on soles
    /// (nothing to damp) or a gain that is not a positive number (off).
    pub fn new(rig: &Rig, gain_s: f32) -> Option<GyroDamping> {
        if rig.support != Support::Standing || !(gain_s.is_finite() && gain_s > 0.0) {
            return None;
        }
        let body = rig.body.clone()?;
        let mut ankles = Vec::new();
        for s in &body.soles {
            let chain = leg_chain(&body, s.link, usize::MAX);
            let from = chain.len().saturating_sub(ANKLE_SERVOS);
            ankles.extend_from_slice(&chain[from..]);
        }
        if ankles.is_empty() {
            return None;
        }
        let n_links = body.links.len().max(rig.servos.len() + 1);
        Some(GyroDamping {
            gain_s,
            kin: RigKinematics::new(rig),
            axes: rig.joint_axes(),
            body,
            ankles,
            rot: vec![Mat3::IDENTITY; n_links],
            pos: vec![Vec3::ZERO; n_links],
        })
    }

    /// The servos it acts on, in rig order of the legs.
    pub fn ankles(&self) -> &[usize] {
        &self.ankles
    }

    /// Writes each ankle's offset (degrees) into `out` (servo order; other slots are
    /// left as they are) for the trunk's angular velocity `gyro_rad_s` (trunk frame) at
    /// the commanded pose `pose_deg`. Real-time path: no allocation.
    pub fn offsets_deg(&mut self, pose_deg: &[f32], gyro_rad_s: Vec3, out: &mut [f32]) {
        if !gyro_rad_s.is_finite() || pose_deg.iter().any(|d| !d.is_finite()) {
            for &j in &self.ankles {
                if let Some(o) = out.get_mut(j) {
                    *o = 0.0;
                }
            }
            return;
        }
        self.body.link_poses(
            &self.kin,
            Mat3::IDENTITY,
            Vec3::ZERO,
            pose_deg,
            &mut self.rot,
            &mut self.pos,
        );
        for &j in &self.ankles {
            let link = BodyModel::link_of_servo(j);
            let (Some(r), Some(a), Some(o)) =
                (self.rot.get(link), self.axes.get(j), out.get_mut(j))
            else {
                continue;
            };
            // Turning servo j by δ turns its link by δ about `r·a`, so (foot on the floor)
            // the trunk by −δ about it: δ = gain · ω·(r·a) turns the trunk against ω.
            let rate = gyro_rad_s.dot(*r * *a);
            *o = (self.gain_s * rate)
                .to_degrees()
                .clamp(-MAX_OFFSET_DEG, MAX_OFFSET_DEG);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn humanoid() -> Rig {
        match Rig::open("humanoid20") {
            Ok(r) => r,
            Err(e) => panic!("humanoid20: {e}"),
        }
    }

    fn index(rig: &Rig, name: &str) -> usize {
        rig.servos
            .iter()
            .position(|s| s.name == name)
            .unwrap_or_else(|| panic!("no servo {name}"))
    }

    #[test]
    fn it_acts_on_the_ankles_of_a_standing_rig_and_not_on_a_mounted_one() {
        let rig = humanoid();
        let d = GyroDamping::new(&rig, DEFAULT_GAIN_S).unwrap_or_else(|| panic!("no damping"));
        let mut names: Vec<&str> = d
            .ankles()
            .iter()
            .map(|&j| rig.servos[j].name.as_str())
            .collect();
        names.sort_unstable();
        assert_eq!(
            names,
            [
                "left_ankle_pitch",
                "left_ankle_roll",
                "right_ankle_pitch",
                "right_ankle_roll"
            ]
        );
        assert!(GyroDamping::new(&rig, 0.0).is_none());
        let puppet = match Rig::open("puppet") {
            Ok(r) => r,
            Err(e) => panic!("puppet: {e}"),
        };
        assert!(GyroDamping::new(&puppet, DEFAULT_GAIN_S).is_none());
    }

    #[test]
    fn a_pitching_trunk_moves_the_ankle_pitch_against_it_and_a_yawing_one_nothing() {
        let rig = humanoid();
        let mut d = GyroDamping::new(&rig, DEFAULT_GAIN_S).unwrap_or_else(|| panic!("no damping"));
        let rest = rig.rest_pose_in_limits_deg();
        let n = rig.servos.len();
        let lap = index(&rig, "left_ankle_pitch");
        let lar = index(&rig, "left_ankle_roll");
        // Pitching about the lateral axis (X) at 1 rad/s.
        let mut out = vec![0.0; n];
        d.offsets_deg(&rest, Vec3::X, &mut out);
        let a = rig.servos[lap].geometry.axis.normalize_or(Vec3::Z);
        let expected = (DEFAULT_GAIN_S * a.x).to_degrees();
        assert!(
            (out[lap] - expected).abs() < 1e-3,
            "{} vs {expected}",
            out[lap]
        );
        assert!(out[lap].abs() > 2.0, "{}", out[lap]);
        assert!(out[lar].abs() < 1e-3, "roll moved by a pitch: {}", out[lar]);
        // Only the ankles are touched.
        for (j, o) in out.iter().enumerate() {
            if !d.ankles().contains(&j) {
                assert_eq!(*o, 0.0, "{}", rig.servos[j].name);
            }
        }
        // Yaw about the vertical: no ankle axis is vertical at rest.
        d.offsets_deg(&rest, Vec3::Y, &mut out);
        for &j in d.ankles() {
            assert!(out[j].abs() < 1e-3, "{}: {}", rig.servos[j].name, out[j]);
        }
        // Bounded, and nothing for a reading that is not a number.
        d.offsets_deg(&rest, Vec3::X * 100.0, &mut out);
        assert!(out[lap].abs() <= MAX_OFFSET_DEG);
        d.offsets_deg(&rest, Vec3::NAN, &mut out);
        assert_eq!(out[lap], 0.0);
    }
}
