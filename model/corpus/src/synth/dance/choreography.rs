//! The choreographer: phrases of layered primitives on the music's beat grid.
//!
//! The clip is cut into phrases of one or two bars that never straddle a section
//! boundary. Each phrase layers one primitive per body part (legs always, arms usually,
//! torso and head sometimes) drawn from the genre's vocabulary, favouring intense moves
//! in loud sections; a quarter of the phrases repeat an earlier one, as dancers repeat
//! combinations. Every layer has its own amplitude, side, shape variant, starting count
//! and tempo (one or two beats per count). Poses are summed in angle space, scaled by the
//! section energy, clamped to the human ranges of [`super::limits`], and blended into the
//! next phrase over half a beat. The blend interpolates joint angles linearly (not a
//! quaternion slerp): the limit boxes are convex in angle space, so every blended pose
//! stays inside the human ranges, which a slerp would not guarantee.
//!
//! For coverage of joint space beyond the primitives, each dancer gets a slightly
//! different neutral posture (random offsets of a few degrees on spine, head, arms and
//! legs), and each phrase 2–4 upper-body "groove" oscillations of a few degrees whose
//! extremes fall on beats.

use super::angles::Angles;
use super::limits::JOINT_LIMITS;
use super::primitives::{Part, Primitive};
use super::vocabulary::Vocabulary;
use crate::synth::music::truth::BeatTruth;
use glam::{Mat3, Vec2};
use rand::Rng;
use retarget::skeleton::{Joint, NUM_JOINTS};

/// Length of a transition between phrases, beats.
pub const BLEND_BEATS: f32 = 0.5;

/// The parameters one primitive is danced with inside a phrase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveParams {
    /// Size of the move, 0..1, before energy scaling.
    pub amplitude: f32,
    /// Right side leads instead of the left.
    pub mirrored: bool,
    /// Shape variant, 0..1 (primitive-specific: arm height, depth, one or both arms …).
    pub variant: f32,
    /// Beats per count: 1, or 2 for half-time.
    pub beats_per_count: f32,
    /// Count of the cycle the move starts on.
    pub start_count: usize,
}

/// One primitive with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layer {
    /// The move.
    pub primitive: Primitive,
    /// How it is danced.
    pub params: MoveParams,
}

/// A phrase: layers danced from `start_beat` for `beats` beats.
#[derive(Clone, Debug, PartialEq)]
pub struct Phrase {
    /// First beat (counted from the clip's first beat).
    pub start_beat: f32,
    /// Length in beats (4 or 8).
    pub beats: usize,
    /// The layered moves.
    pub layers: Vec<Layer>,
    /// Small secondary motion ("groove") on top of the moves.
    pub groove: Vec<Groove>,
}

/// A small oscillation of one joint, `amp · cos(2π · beats / period)`: its extremes fall on
/// beats, so it adds variety without blurring the hits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Groove {
    /// Joint index.
    pub joint: usize,
    /// Amplitude by axis, radians.
    pub amp_rad: glam::Vec3,
    /// Period, beats (2 or 4).
    pub period_beats: f32,
}

/// Joints that get per-clip posture offsets and per-phrase groove, with the largest
/// offset (degrees) each may get.
const VARIATION_DEG: [(Joint, f32); 17] = [
    (Joint::Spine1, 3.0),
    (Joint::Spine2, 3.0),
    (Joint::Spine3, 3.0),
    (Joint::Neck, 6.0),
    (Joint::Head, 8.0),
    (Joint::LeftCollar, 5.0),
    (Joint::RightCollar, 5.0),
    (Joint::LeftShoulder, 12.0),
    (Joint::RightShoulder, 12.0),
    (Joint::LeftElbow, 12.0),
    (Joint::RightElbow, 12.0),
    (Joint::LeftWrist, 20.0),
    (Joint::RightWrist, 20.0),
    (Joint::LeftHip, 4.0),
    (Joint::RightHip, 4.0),
    (Joint::LeftKnee, 4.0),
    (Joint::RightKnee, 4.0),
];

/// The first entries of [`VARIATION_DEG`] are upper-body joints.
const UPPER_VARIATION: usize = 13;

fn random_offset(rng: &mut impl Rng, max_deg: f32) -> glam::Vec3 {
    let mut r = || rng.random_range(-max_deg..=max_deg).to_radians();
    glam::Vec3::new(r(), r(), r())
}

/// Ease from 0 to 1 over a count, holding still for `hold` of the count at either end:
/// speed is zero at the counts, so the body "hits" them.
fn ease(phi: f32, hold: f32) -> (f32, f32) {
    let u = ((phi - hold) / (1.0 - 2.0 * hold)).clamp(0.0, 1.0);
    (u * u * (3.0 - 2.0 * u), (std::f32::consts::PI * u).sin())
}

impl Layer {
    /// Add this layer's pose at `beat` (scaled by `gain`) to `out`; returns its heading
    /// change since the phrase start, degrees.
    pub fn eval(
        &self,
        beat: f32,
        phrase_start: f32,
        hold: f32,
        gain: f32,
        out: &mut Angles,
    ) -> f32 {
        let p = &self.params;
        let cycle = self.primitive.cycle();
        let local = (beat - phrase_start) / p.beats_per_count + p.start_count as f32;
        let kf = local.floor();
        let phi = local - kf;
        let k = (kf as i64).rem_euclid(cycle as i64) as usize;
        let (e, arc) = ease(phi, hold);
        let mut a = Angles::zero();
        self.primitive.key(k, p.variant, &mut a);
        let mut b = Angles::zero();
        self.primitive.key(k + 1, p.variant, &mut b);
        let mut pose = Angles::lerp(&a, &b, e);
        let mut lift = Angles::zero();
        if self.primitive.has_arc() {
            self.primitive.arc(k, p.variant, &mut lift);
        } else if self.primitive.parts().contains(&Part::Legs) {
            super::primitives::auto_lift(&a, &b, &mut lift);
        }
        pose.add_scaled(&lift, arc);
        if p.mirrored {
            pose = pose.mirrored();
        }
        out.add_scaled(&pose, gain);
        let turns = (kf + e - p.start_count as f32) / cycle as f32;
        let yaw = self.primitive.turn_per_cycle_deg() * turns;
        if p.mirrored {
            -yaw
        } else {
            yaw
        }
    }
}

/// Pick an index by weight (weights ≥ 0, not all zero).
fn pick_weighted(weights: &[f32], rng: &mut impl Rng) -> Option<usize> {
    let total: f32 = weights.iter().sum();
    if total <= 0.0 {
        return None;
    }
    let mut x = rng.random_range(0.0..total);
    for (i, w) in weights.iter().enumerate() {
        if x < *w {
            return Some(i);
        }
        x -= w;
    }
    weights.iter().rposition(|w| *w > 0.0)
}

/// Plans phrases one at a time as the dance unfolds (so travelling moves can head back
/// toward the centre of the floor).
pub struct Choreographer<'a> {
    voc: &'static Vocabulary,
    neutral: Angles,
    truth: &'a BeatTruth,
    history: Vec<Vec<Layer>>,
}

impl<'a> Choreographer<'a> {
    /// A choreographer for the clip described by `truth`, with a dancer whose neutral
    /// posture is the genre's plus small random offsets drawn from `rng` (every dancer
    /// stands a little differently).
    pub fn new(truth: &'a BeatTruth, rng: &mut impl Rng) -> Choreographer<'a> {
        let voc = Vocabulary::of(truth.genre);
        let mut neutral = voc.neutral();
        for (j, max_deg) in VARIATION_DEG {
            neutral.0[j.index()] += random_offset(rng, 0.5 * max_deg);
        }
        Choreographer {
            voc,
            neutral,
            truth,
            history: Vec::new(),
        }
    }

    /// This dancer's neutral posture (unclamped).
    pub fn neutral(&self) -> &Angles {
        &self.neutral
    }

    /// The genre's vocabulary.
    pub fn vocabulary(&self) -> &'static Vocabulary {
        self.voc
    }

    /// Beats until the next section starts after `beat` (the clip's end if none).
    fn beats_to_section_end(&self, beat: f32) -> f32 {
        let t = self.truth.first_beat_s + beat * self.truth.beat_period_s();
        let end = self
            .truth
            .sections
            .iter()
            .map(|s| s.end_s)
            .find(|&e| e > t + 1e-3)
            .unwrap_or(self.truth.duration_s);
        ((end - t) / self.truth.beat_period_s()).round()
    }

    fn pick_move(
        &self,
        part: Part,
        taken: &[Part],
        energy: f32,
        rng: &mut impl Rng,
    ) -> Option<Primitive> {
        let cands: Vec<(Primitive, f32)> = self
            .voc
            .moves
            .iter()
            .filter(|(p, _)| {
                p.parts().contains(&part) && p.parts().iter().all(|q| !taken.contains(q))
            })
            .map(|&(p, w)| (p, w * (3.0 * (energy - 0.5) * (p.intensity() - 0.5)).exp()))
            .collect();
        let weights: Vec<f32> = cands.iter().map(|c| c.1).collect();
        pick_weighted(&weights, rng).map(|i| cands[i].0)
    }

    /// Plan the phrase starting at `start_beat` (a downbeat) with the root at `root_xz`.
    pub fn plan(&mut self, start_beat: f32, root_xz: Vec2, rng: &mut impl Rng) -> Phrase {
        let t = self.truth.first_beat_s + start_beat * self.truth.beat_period_s();
        let energy = self.truth.energy_at(t + 0.01);
        let room = self.beats_to_section_end(start_beat).max(4.0);
        let beats = if room >= 8.0 && rng.random_bool(0.7) {
            8
        } else {
            4
        };
        if !self.history.is_empty() && rng.random_bool(0.25) {
            let recent = self.history.len().saturating_sub(4);
            let i = rng.random_range(recent..self.history.len());
            let layers = self.history[i].clone();
            // A repeated combination still has to fit the phrase length.
            if layers.iter().all(|l| fits(l, beats)) {
                self.history.push(layers.clone());
                let groove = self.groove(energy, rng);
                return Phrase {
                    start_beat,
                    beats,
                    layers,
                    groove,
                };
            }
        }
        let mut taken: Vec<Part> = Vec::new();
        let mut layers = Vec::new();
        for (part, prob) in [
            (Part::Legs, 1.0),
            (Part::Arms, 0.9),
            (Part::Torso, 0.35),
            (Part::Head, 0.5),
        ] {
            if taken.contains(&part) || !rng.random_bool(prob) {
                continue;
            }
            let Some(primitive) = self.pick_move(part, &taken, energy, rng) else {
                continue;
            };
            taken.extend_from_slice(primitive.parts());
            let mut half = self.voc.half_time;
            if self.truth.bpm > 140.0 {
                half += 0.3;
            } else if self.truth.bpm < 90.0 {
                half -= 0.2;
            }
            let mut params = MoveParams {
                amplitude: rng.random_range(0.55..1.0),
                mirrored: rng.random_bool(0.5),
                variant: rng.random_range(0.0..1.0),
                beats_per_count: if rng.random_bool(f64::from(half.clamp(0.0, 1.0))) {
                    2.0
                } else {
                    1.0
                },
                start_count: rng.random_range(0..primitive.cycle()),
            };
            match primitive {
                // Whole turns end facing front: the cycle must fit the phrase.
                Primitive::Turn => {
                    params.start_count = 0;
                    if !fits(&Layer { primitive, params }, beats) {
                        params.beats_per_count = 1.0;
                    }
                }
                // Walk forward first when behind the centre, backward first when ahead.
                Primitive::Walk => params.start_count = if root_xz.y > 0.3 { 4 } else { 0 },
                _ => {}
            }
            layers.push(Layer { primitive, params });
        }
        self.history.push(layers.clone());
        let groove = self.groove(energy, rng);
        Phrase {
            start_beat,
            beats,
            layers,
            groove,
        }
    }

    /// Two to four small joint oscillations for a phrase, larger when the music is loud.
    fn groove(&self, energy: f32, rng: &mut impl Rng) -> Vec<Groove> {
        let n = rng.random_range(2..=4);
        (0..n)
            .map(|_| {
                // Upper body only: leg groove would make planted feet slide.
                let (j, max_deg) = VARIATION_DEG[rng.random_range(0..UPPER_VARIATION)];
                Groove {
                    joint: j.index(),
                    amp_rad: random_offset(rng, max_deg * (0.3 + 0.4 * energy)),
                    period_beats: if rng.random_bool(0.5) { 2.0 } else { 4.0 },
                }
            })
            .collect()
    }

    /// The clamped pose of `phrase` at `beat` and its heading change (degrees).
    pub fn pose(&self, phrase: &Phrase, beat: f32) -> (Angles, f32) {
        let t = self.truth.first_beat_s + beat * self.truth.beat_period_s();
        let energy = self.truth.energy_at(t);
        let gain = self.voc.amplitude * (0.45 + 0.55 * energy);
        let mut a = self.neutral;
        let mut yaw = 0.0;
        let since = beat - phrase.start_beat;
        for g in &phrase.groove {
            let c = (std::f32::consts::TAU * since / g.period_beats).cos();
            a.0[g.joint] += g.amp_rad * c;
        }
        for layer in &phrase.layers {
            let g = gain * layer.params.amplitude;
            yaw += layer.eval(beat, phrase.start_beat, self.voc.hold, g, &mut a);
        }
        (finish(a), yaw)
    }
}

/// Whether a layer completes whole cycles within `beats` (needed for turns).
fn fits(layer: &Layer, beats: usize) -> bool {
    let span = layer.primitive.cycle() as f32 * layer.params.beats_per_count;
    layer.primitive.turn_per_cycle_deg() == 0.0 || (beats as f32 / span).fract() == 0.0
}

/// Level the feet (ankles undo the pitch of pelvis, hip and knee) and clamp every joint.
pub fn finish(mut a: Angles) -> Angles {
    let pelvis_x = a.0[Joint::Pelvis.index()].x;
    for (hip, knee, ankle) in [
        (Joint::LeftHip, Joint::LeftKnee, Joint::LeftAnkle),
        (Joint::RightHip, Joint::RightKnee, Joint::RightAnkle),
    ] {
        let pitch = pelvis_x + a.0[hip.index()].x + a.0[knee.index()].x;
        a.0[ankle.index()].x -= pitch;
    }
    for (v, lim) in a.0.iter_mut().zip(JOINT_LIMITS.iter()) {
        *v = lim.clamp(*v);
    }
    a
}

/// Rotation matrices of a finished pose, with `heading_rad` added to the pelvis yaw.
pub fn to_local(a: &Angles, heading_rad: f32) -> [Mat3; NUM_JOINTS] {
    let mut out = [Mat3::IDENTITY; NUM_JOINTS];
    for (j, (m, lim)) in out.iter_mut().zip(JOINT_LIMITS.iter()).enumerate() {
        let mut v = a.0[j];
        if j == Joint::Pelvis.index() {
            v.y += heading_rad;
        }
        *m = lim.to_mat3(v);
    }
    out
}
