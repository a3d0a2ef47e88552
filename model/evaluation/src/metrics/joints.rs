//! Per-frame joint positions, the input of the classic metrics.

use glam::Vec3;
use retarget::fk::forward_kinematics_motion;
use retarget::motion::Motion;
use retarget::skeleton::{Skeleton, NUM_JOINTS};

use crate::metrics::error::MetricsError;

/// World positions (metres, Y-up) of the 24 SMPL joints in one frame.
pub type JointPositions = [Vec3; NUM_JOINTS];

/// Joint positions of every frame of `motion` by forward kinematics on `skel`.
/// Errors on an empty motion or a non-finite value in the motion data (named by frame
/// and column) — FK would otherwise turn NaN into plausible-looking garbage downstream.
pub fn joint_positions(
    skel: &Skeleton,
    motion: &Motion,
) -> Result<Vec<JointPositions>, MetricsError> {
    if motion.num_frames() == 0 {
        return Err(MetricsError::Empty { what: "motion" });
    }
    for t in 0..motion.num_frames() {
        if let Some(c) = motion.frame(t).iter().position(|x| !x.is_finite()) {
            return Err(MetricsError::NonFinite {
                what: "motion",
                row: t,
                column: c,
            });
        }
    }
    let frames = forward_kinematics_motion(skel, motion);
    let positions: Vec<JointPositions> = frames.into_iter().map(|f| f.positions).collect();
    check_positions("motion joint positions", &positions, 1)?;
    Ok(positions)
}

/// Check a position sequence has at least `min_frames` frames and only finite values.
pub fn check_positions(
    what: &'static str,
    positions: &[JointPositions],
    min_frames: usize,
) -> Result<(), MetricsError> {
    if positions.is_empty() {
        return Err(MetricsError::Empty { what });
    }
    if positions.len() < min_frames {
        return Err(MetricsError::TooFew {
            what,
            needed: min_frames,
            got: positions.len(),
        });
    }
    for (t, frame) in positions.iter().enumerate() {
        if let Some(j) = frame.iter().position(|p| !p.is_finite()) {
            return Err(MetricsError::NonFinite {
                what,
                row: t,
                column: j,
            });
        }
    }
    Ok(())
}

/// Check a frame rate is usable (finite, > 0) and return it as f64.
pub fn check_fps(fps: f32) -> Result<f64, MetricsError> {
    if fps.is_finite() && fps > 0.0 {
        Ok(f64::from(fps))
    } else {
        Err(MetricsError::InvalidParameter {
            name: "fps",
            value: f64::from(fps),
            reason: "must be finite and > 0",
        })
    }
}

/// A position as f64 components.
pub(crate) fn p64(v: Vec3) -> [f64; 3] {
    [f64::from(v.x), f64::from(v.y), f64::from(v.z)]
}
