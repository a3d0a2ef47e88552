//! Reconstruction metrics of a tokenizer (paper Table "dance reconstruction").
//!
//! Each clip is encoded and decoded whole (any length; the last token's frames are padded
//! and trimmed; `Tokenizer::reconstruct_with_codes`: a velocity-coded root is integrated
//! from the clip's placement at the start of each tokenizer window) and compared frame by
//! frame:
//!
//! - `smpl_mse`, `smpl_mae`: over the 147 raw frame values (root metres + 6D);
//! - `joints_mse`, `joints_mae`: over the 24 × 3 FK joint coordinates (metres), the
//!   reference skeleton being `Skeleton::smpl_neutral()`;
//! - `mpjpe_mm`: mean per-joint Euclidean position error in millimetres, in the world
//!   frame (root trajectory errors included);
//! - `mpjpe_pelvis_mm`: the same after moving both poses' pelvis to the origin each frame
//!   (the Human3.6M protocol's MPJPE: the pose alone, whatever the trajectory);
//! - `cur_t{1,5,10}_{upper,lower}`: codebook utilisation, the share (0–1) of a branch's
//!   codes used more than 1, 5 and 10 times over all clips (the paper's "usage exceeds
//!   thresholds of 1, 5, and 10 times"; T@1 = 100 % therefore means every code appeared at
//!   least twice).

use retarget::fk::forward_kinematics_motion;
use retarget::motion::Motion;
use retarget::skeleton::Skeleton;
use serde::Serialize;

use nets::tokenizer::{Tokenizer, TokenizerError};

/// The metrics JSON of `mathdance eval tokenizer`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TokenizerMetrics {
    /// Clips evaluated.
    pub clips: usize,
    /// Frames evaluated.
    pub frames: usize,
    /// Mean squared joint-coordinate error (m²).
    pub joints_mse: f64,
    /// Mean absolute joint-coordinate error (m).
    pub joints_mae: f64,
    /// Mean squared error of the 147 frame values.
    pub smpl_mse: f64,
    /// Mean absolute error of the 147 frame values.
    pub smpl_mae: f64,
    /// Mean per-joint position error (mm).
    pub mpjpe_mm: f64,
    /// Mean per-joint position error with the pelvis aligned each frame (mm).
    pub mpjpe_pelvis_mm: f64,
    /// Share of upper-body codes used ≥ 1 time.
    pub cur_t1_upper: f64,
    /// Share of upper-body codes used ≥ 5 times.
    pub cur_t5_upper: f64,
    /// Share of upper-body codes used ≥ 10 times.
    pub cur_t10_upper: f64,
    /// Share of lower-body codes used ≥ 1 time.
    pub cur_t1_lower: f64,
    /// Share of lower-body codes used ≥ 5 times.
    pub cur_t5_lower: f64,
    /// Share of lower-body codes used ≥ 10 times.
    pub cur_t10_lower: f64,
    /// Tokens per branch over all clips.
    pub tokens: usize,
}

fn utilisation(counts: &[u32], more_than: u32) -> f64 {
    if counts.is_empty() {
        return 0.0;
    }
    counts.iter().filter(|&&c| c > more_than).count() as f64 / counts.len() as f64
}

/// Per-frame-averaged errors between a reference motion and its reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MotionErrors {
    /// Mean squared error of the 147 frame values.
    pub smpl_mse: f64,
    /// Mean absolute error of the 147 frame values.
    pub smpl_mae: f64,
    /// Mean squared joint-coordinate error (m²).
    pub joints_mse: f64,
    /// Mean absolute joint-coordinate error (m).
    pub joints_mae: f64,
    /// Mean per-joint position error (mm).
    pub mpjpe_mm: f64,
    /// Mean per-joint position error with the pelvis aligned each frame (mm).
    pub mpjpe_pelvis_mm: f64,
}

/// Errors of `reconstruction` against `reference` over their common frames.
pub fn motion_errors(reference: &Motion, reconstruction: &Motion) -> MotionErrors {
    let skel = Skeleton::smpl_neutral();
    let t = reference.num_frames().min(reconstruction.num_frames());
    let (a, b) = (reference.slice(0, t), reconstruction.slice(0, t));
    let (mut se, mut ae, mut jse, mut jae, mut pje) = (0f64, 0f64, 0f64, 0f64, 0f64);
    let mut pel = 0f64;
    for (x, y) in a.data().iter().zip(b.data()) {
        let d = (*x - *y) as f64;
        se += d * d;
        ae += d.abs();
    }
    let fa = forward_kinematics_motion(&skel, &a);
    let fb = forward_kinematics_motion(&skel, &b);
    for (x, y) in fa.iter().zip(&fb) {
        let offset = y.positions[0] - x.positions[0];
        for (p, q) in x.positions.iter().zip(&y.positions) {
            let d = *p - *q;
            pel += (d + offset).length() as f64;
            for c in d.to_array() {
                jse += (c as f64) * (c as f64);
                jae += (c as f64).abs();
            }
            pje += d.length() as f64;
        }
    }
    let nv = (t * retarget::motion::FRAME_DIMS).max(1) as f64;
    let nj = (t * retarget::skeleton::NUM_JOINTS).max(1) as f64;
    MotionErrors {
        smpl_mse: se / nv,
        smpl_mae: ae / nv,
        joints_mse: jse / (3.0 * nj),
        joints_mae: jae / (3.0 * nj),
        mpjpe_mm: 1000.0 * pje / nj,
        mpjpe_pelvis_mm: 1000.0 * pel / nj,
    }
}

/// Reconstruction metrics of `tok` over `clips`.
pub fn evaluate(tok: &Tokenizer, clips: &[Motion]) -> Result<TokenizerMetrics, TokenizerError> {
    let k = tok.config().codebook_size();
    let mut upper_counts = vec![0u32; k];
    let mut lower_counts = vec![0u32; k];
    let (mut se, mut ae, mut jse, mut jae, mut pje) = (0f64, 0f64, 0f64, 0f64, 0f64);
    let mut pel = 0f64;
    let (mut frames, mut tokens) = (0usize, 0usize);
    for clip in clips {
        let t = clip.num_frames();
        if t == 0 {
            continue;
        }
        let (rec, u, l) = tok.reconstruct_with_codes(clip)?;
        for &c in &u {
            if let Some(n) = upper_counts.get_mut(c as usize) {
                *n += 1;
            }
        }
        for &c in &l {
            if let Some(n) = lower_counts.get_mut(c as usize) {
                *n += 1;
            }
        }
        tokens += u.len();
        let e = motion_errors(clip, &rec);
        let w = t as f64;
        se += e.smpl_mse * w;
        ae += e.smpl_mae * w;
        jse += e.joints_mse * w;
        jae += e.joints_mae * w;
        pje += e.mpjpe_mm * w;
        pel += e.mpjpe_pelvis_mm * w;
        frames += t;
    }
    let n = frames.max(1) as f64;
    Ok(TokenizerMetrics {
        clips: clips.len(),
        frames,
        joints_mse: jse / n,
        joints_mae: jae / n,
        smpl_mse: se / n,
        smpl_mae: ae / n,
        mpjpe_mm: pje / n,
        mpjpe_pelvis_mm: pel / n,
        cur_t1_upper: utilisation(&upper_counts, 1),
        cur_t5_upper: utilisation(&upper_counts, 5),
        cur_t10_upper: utilisation(&upper_counts, 10),
        cur_t1_lower: utilisation(&lower_counts, 1),
        cur_t5_lower: utilisation(&lower_counts, 5),
        cur_t10_lower: utilisation(&lower_counts, 10),
        tokens,
    })
}
