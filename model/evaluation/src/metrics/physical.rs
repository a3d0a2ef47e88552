//! Physical plausibility of a motion: foot skating and ground penetration, on joint
//! positions with the floor at y = `ground_y_m` (the project's motions stand on y = 0:
//! a rest-pose body has its root at the skeleton's pelvis height).
//!
//! Joint centres are not the sole of the foot: the SMPL ankle joint sits ≈ 8 cm and the
//! toe ("foot") joint ≈ 2–5 cm above the floor when standing, so the contact heights
//! below are per joint, and "penetration" of joint centres below the floor understates
//! how far a mesh would sink.
//!
//! - **Foot skating**: for each frame step t → t+1 and each foot joint, the joint is in
//!   contact when its height above the floor is below its contact height at both frames
//!   and its vertical speed is below `max_vertical_speed_m_s`; the metric is the mean
//!   horizontal (XZ) speed in m/s over all contact (joint, step) pairs, 0 when there is no
//!   contact. A planted foot scores 0; a foot sliding on the floor at v scores v.
//! - **Ground penetration**: per frame, depth = max(0, floor − lowest foot joint height);
//!   reported as the mean depth over all frames (m), the maximum depth, and the share of
//!   frames deeper than `penetration_tolerance_m`.

use retarget::skeleton::Joint;

use crate::metrics::error::MetricsError;
use crate::metrics::joints::{check_fps, check_positions, p64, JointPositions};

/// A foot joint and the height above the floor (m) below which it may be in contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactJoint {
    /// The joint.
    pub joint: Joint,
    /// Contact height threshold above the floor, metres.
    pub contact_height_m: f64,
}

/// Thresholds of the contact model.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactConfig {
    /// Height of the floor (m).
    pub ground_y_m: f64,
    /// The foot joints and their contact heights.
    pub joints: Vec<ContactJoint>,
    /// A joint moving vertically faster than this (m/s) is not in contact.
    pub max_vertical_speed_m_s: f64,
    /// Depth (m) beyond which a frame counts as penetrating (ignores float noise).
    pub penetration_tolerance_m: f64,
}

impl Default for ContactConfig {
    /// Floor at y = 0; ankles in contact below 10 cm, toe joints below 5 cm; vertical
    /// speed below 0.3 m/s; penetration counted beyond 5 mm.
    fn default() -> ContactConfig {
        let cj = |joint, contact_height_m| ContactJoint {
            joint,
            contact_height_m,
        };
        ContactConfig {
            ground_y_m: 0.0,
            joints: vec![
                cj(Joint::LeftAnkle, 0.10),
                cj(Joint::RightAnkle, 0.10),
                cj(Joint::LeftFoot, 0.05),
                cj(Joint::RightFoot, 0.05),
            ],
            max_vertical_speed_m_s: 0.3,
            penetration_tolerance_m: 0.005,
        }
    }
}

impl ContactConfig {
    fn check(&self) -> Result<(), MetricsError> {
        if self.joints.is_empty() {
            return Err(MetricsError::Empty {
                what: "contact joints",
            });
        }
        let params = [
            ("ground_y_m", self.ground_y_m),
            ("max_vertical_speed_m_s", self.max_vertical_speed_m_s),
            ("penetration_tolerance_m", self.penetration_tolerance_m),
        ];
        for (name, value) in params {
            if !value.is_finite() || (name != "ground_y_m" && value < 0.0) {
                return Err(MetricsError::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite (and ≥ 0 except the floor height)",
                });
            }
        }
        for c in &self.joints {
            if !(c.contact_height_m.is_finite() && c.contact_height_m > 0.0) {
                return Err(MetricsError::InvalidParameter {
                    name: "contact_height_m",
                    value: c.contact_height_m,
                    reason: "must be finite and > 0",
                });
            }
        }
        Ok(())
    }
}

/// Foot-skating result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootSkate {
    /// Mean horizontal speed of foot joints while in contact (m/s); 0 with no contact.
    pub mean_speed_m_s: f64,
    /// Share of (joint, frame step) pairs in contact, in [0, 1].
    pub contact_share: f64,
}

/// Foot skating of a joint-position sequence at `fps` (needs ≥ 2 frames).
pub fn foot_skating(
    positions: &[JointPositions],
    fps: f32,
    cfg: &ContactConfig,
) -> Result<FootSkate, MetricsError> {
    let fps = check_fps(fps)?;
    cfg.check()?;
    check_positions("foot-skating positions", positions, 2)?;
    let (mut speed_sum, mut contacts, mut pairs) = (0.0, 0usize, 0usize);
    for w in positions.windows(2) {
        for c in &cfg.joints {
            let a = p64(w[0][c.joint.index()]);
            let b = p64(w[1][c.joint.index()]);
            pairs += 1;
            let low = a[1] - cfg.ground_y_m < c.contact_height_m
                && b[1] - cfg.ground_y_m < c.contact_height_m;
            let still = (b[1] - a[1]).abs() * fps < cfg.max_vertical_speed_m_s;
            if low && still {
                contacts += 1;
                speed_sum += ((b[0] - a[0]).powi(2) + (b[2] - a[2]).powi(2)).sqrt() * fps;
            }
        }
    }
    Ok(FootSkate {
        mean_speed_m_s: if contacts > 0 {
            speed_sum / contacts as f64
        } else {
            0.0
        },
        contact_share: contacts as f64 / pairs as f64,
    })
}

/// Ground-penetration result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Penetration {
    /// Mean over frames of the depth of the lowest foot joint below the floor (m; 0 for
    /// frames above it).
    pub mean_depth_m: f64,
    /// Largest depth (m).
    pub max_depth_m: f64,
    /// Share of frames deeper than the tolerance, in [0, 1].
    pub frame_share: f64,
}

/// Ground penetration of the lowest foot joint (the joints of `cfg`) per frame.
pub fn ground_penetration(
    positions: &[JointPositions],
    cfg: &ContactConfig,
) -> Result<Penetration, MetricsError> {
    cfg.check()?;
    check_positions("ground-penetration positions", positions, 1)?;
    let (mut sum, mut max, mut deep) = (0.0f64, 0.0f64, 0usize);
    for f in positions {
        let lowest = cfg
            .joints
            .iter()
            .map(|c| f64::from(f[c.joint.index()].y))
            .fold(f64::INFINITY, f64::min);
        let depth = (cfg.ground_y_m - lowest).max(0.0);
        sum += depth;
        max = max.max(depth);
        if depth > cfg.penetration_tolerance_m {
            deep += 1;
        }
    }
    let n = positions.len() as f64;
    Ok(Penetration {
        mean_depth_m: sum / n,
        max_depth_m: max,
        frame_share: deep as f64 / n,
    })
}
