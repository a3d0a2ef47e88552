//! Procedural dance: SMPL motion choreographed to a synthesised clip's beat grid.
//!
//! [`choreograph`] walks the clip at 30 fps. At every phrase boundary (a downbeat) the
//! [`Choreographer`] plans the next one or two bars from the genre's vocabulary; each
//! frame's pose is the phrase's layered primitives at the current beat position, blended
//! with the previous phrase for half a beat after a boundary, eased back to the neutral
//! posture after the music ends, turned into local rotations, and given a root by the
//! [`GroundSolver`] (lowest foot on the floor, stance foot planted).

pub mod angles;
pub mod choreography;
pub mod ground;
pub mod limits;
pub mod primitives;
pub mod vocabulary;

pub use choreography::{Choreographer, Groove, Layer, MoveParams, Phrase};
pub use ground::GroundSolver;
pub use limits::{JointLimit, JOINT_LIMITS};
pub use primitives::{Part, Primitive};
pub use vocabulary::{Vocabulary, VOCABULARIES};

use crate::synth::music::truth::BeatTruth;
use angles::Angles;
use choreography::{finish, to_local, BLEND_BEATS};
use glam::Vec2;
use rand::Rng;
use retarget::error::MotionError;
use retarget::motion::{Motion, Pose, FPS};
use retarget::skeleton::Skeleton;

/// A choreographed clip: the motion and the phrases it was built from.
#[derive(Clone, Debug)]
pub struct Dance {
    /// 30 fps SMPL motion, as long as the music.
    pub motion: Motion,
    /// The phrases in order.
    pub phrases: Vec<Phrase>,
}

fn smoothstep(x: f32) -> f32 {
    let u = x.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Wrap degrees into (−180, 180].
fn wrap_deg(a: f32) -> f32 {
    let w = (a + 180.0).rem_euclid(360.0) - 180.0;
    if w <= -180.0 {
        w + 360.0
    } else {
        w
    }
}

/// Blend two headings along the shorter arc.
fn lerp_heading(a: f32, b: f32, t: f32) -> f32 {
    a + wrap_deg(b - a) * t
}

/// Choreograph a dance to the clip described by `truth` on skeleton `skel`.
pub fn choreograph(
    truth: &BeatTruth,
    skel: &Skeleton,
    rng: &mut impl Rng,
) -> Result<Dance, MotionError> {
    let frames = (truth.duration_s * FPS).floor() as usize;
    let end_beat = (truth.bar_starts_s.len().saturating_sub(1) * 4) as f32;
    let mut ch = Choreographer::new(truth, rng);
    let neutral = finish(*ch.neutral());
    let mut solver = GroundSolver::new();
    let mut root_xz = Vec2::ZERO;
    let mut cur = ch.plan(0.0, root_xz, rng);
    let mut cur_heading = 0.0f32;
    let mut prev: Option<(Phrase, f32)> = None;
    let mut phrases = Vec::new();
    let mut poses = Vec::with_capacity(frames);
    for i in 0..frames {
        let t = i as f32 / FPS;
        let beat = truth.beat_position(t);
        loop {
            let next_start = cur.start_beat + cur.beats as f32;
            if beat < next_start || next_start >= end_beat {
                break;
            }
            let (_, yaw_end) = ch.pose(&cur, next_start);
            let heading = wrap_deg(cur_heading + yaw_end);
            let next = ch.plan(next_start, root_xz, rng);
            let done = std::mem::replace(&mut cur, next);
            phrases.push(done.clone());
            prev = Some((done, cur_heading));
            cur_heading = heading;
        }
        let (mut a, yaw) = ch.pose(&cur, beat);
        let mut heading = cur_heading + yaw;
        if let Some((p, p_heading)) = &prev {
            let w = (beat - cur.start_beat) / BLEND_BEATS;
            if (0.0..1.0).contains(&w) {
                let (pa, p_yaw) = ch.pose(p, beat);
                let e = smoothstep(w);
                a = Angles::lerp(&pa, &a, e);
                heading = lerp_heading(p_heading + p_yaw, heading, e);
            }
        }
        if beat > end_beat {
            let e = smoothstep(beat - end_beat);
            a = Angles::lerp(&a, &neutral, e);
            heading = lerp_heading(heading, 0.0, e);
        }
        let local = to_local(&a, heading.to_radians());
        let root = solver.solve(skel, &local);
        root_xz = Vec2::new(root.x, root.z);
        poses.push(Pose { root, local });
    }
    phrases.push(cur);
    Ok(Dance {
        motion: Motion::from_poses(FPS, &poses)?,
        phrases,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headings_wrap_and_blend_the_short_way() {
        assert!((wrap_deg(370.0) - 10.0).abs() < 1e-4);
        assert!((wrap_deg(-190.0) - 170.0).abs() < 1e-4);
        assert!((lerp_heading(170.0, -170.0, 0.5) - 180.0).abs() < 1e-4);
    }
}
