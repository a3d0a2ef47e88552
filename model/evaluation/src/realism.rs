//! How far dance is from real people dancing: FID_k and FID_g of a set of dances against
//! real motion capture, next to the floor two sets of real dancers give.
//!
//! Real dance and the dances being judged rarely share music, so clips are compared as
//! windows of movement: every clip is cut into [`WINDOW_FRAMES`]-frame windows every
//! [`HOP_FRAMES`] frames, each window gives Bailando's kinetic and geometric features
//! ([`crate::metrics::classic`]), and the sets of windows are compared (normalised by the
//! real set, as the classic table normalises by the ground truth). The floor splits the
//! real windows in two — alternate clips, so no clip is on both sides — and compares the
//! halves: a score near the floor is as close to real dance as real dancers are to each
//! other.

use crate::metrics::classic::{classic_scores, clip_features, ClassicFeatures};
use crate::metrics::error::MetricsError;
use crate::metrics::features::FeatureConfig;
use crate::metrics::joints::joint_positions;
use retarget::{Motion, Skeleton, FPS};

/// Window length, frames (2 s): long enough for the kinetic features, short enough that a
/// few minutes of held-out capture give hundreds of windows.
pub const WINDOW_FRAMES: usize = 60;
/// Hop between windows, frames (0.5 s).
pub const HOP_FRAMES: usize = 15;

/// The features of every window of `clips`.
pub fn window_features(clips: &[Motion]) -> Result<Vec<ClassicFeatures>, MetricsError> {
    let skel = Skeleton::smpl_neutral();
    let cfg = FeatureConfig::physical(FPS)?;
    let mut out = Vec::new();
    for clip in clips {
        let clip = if (clip.fps() - FPS).abs() > 1e-3 {
            clip.resample(FPS)
        } else {
            clip.clone()
        };
        let mut start = 0;
        while start + WINDOW_FRAMES <= clip.num_frames() {
            let w = clip.slice(start, start + WINDOW_FRAMES);
            out.push(clip_features(&joint_positions(&skel, &w)?, &cfg)?);
            start += HOP_FRAMES;
        }
    }
    Ok(out)
}

/// FID_k and FID_g of a set of windows against real ones.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Realism {
    /// FID on kinetic features.
    pub fid_k: f64,
    /// FID on geometric features.
    pub fid_g: f64,
    /// Windows judged.
    pub windows: usize,
}

/// The real set's floor: its alternate clips against each other.
pub fn floor(real_clips: &[Motion]) -> Result<Realism, MetricsError> {
    let half = |parity: usize| -> Vec<Motion> {
        real_clips
            .iter()
            .enumerate()
            .filter(|(i, _)| i % 2 == parity)
            .map(|(_, m)| m.clone())
            .collect()
    };
    let (a, b) = (window_features(&half(0))?, window_features(&half(1))?);
    let s = classic_scores(&a, &b)?;
    Ok(Realism {
        fid_k: s.fid_k,
        fid_g: s.fid_g,
        windows: a.len(),
    })
}

/// `dances` against the windows of `real` (from [`window_features`]).
pub fn against(real: &[ClassicFeatures], dances: &[Motion]) -> Result<Realism, MetricsError> {
    let judged = window_features(dances)?;
    let s = classic_scores(&judged, real)?;
    Ok(Realism {
        fid_k: s.fid_k,
        fid_g: s.fid_g,
        windows: judged.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn real_motion_is_nearer_itself_than_a_frozen_pose() {
        let frames = 600;
        let real: Vec<Motion> = (0..16)
            .map(|i| corpus::random_smooth_motion(10 + i, frames).unwrap())
            .collect();
        let floor = floor(&real).unwrap();
        let feats = window_features(&real[..8]).unwrap();
        assert_eq!(feats.len(), 8 * ((frames - WINDOW_FRAMES) / HOP_FRAMES + 1));
        let more = against(&feats, &real[8..]).unwrap();
        let still: Vec<Motion> = (0..8)
            .map(|i| {
                let m = corpus::random_smooth_motion(30 + i, 1).unwrap();
                let f = m.frame(0).to_vec();
                Motion::new(FPS, f.repeat(frames)).unwrap()
            })
            .collect();
        let frozen = against(&feats, &still).unwrap();
        println!("floor {floor:?}, more of the same {more:?}, frozen {frozen:?}");
        assert!(frozen.fid_k > 5.0 * more.fid_k, "{frozen:?} vs {more:?}");
        assert!(more.fid_k < 3.0 * floor.fid_k, "{more:?} vs {floor:?}");
    }
}
