//! Bailando's hand-crafted motion features on joint positions: 72 kinetic features
//! (Onuma et al. 2008, via fairmotion) and 32 boolean geometric features (Müller et al.
//! 2005, Bailando's `utils/features/manual_new.py`). Written from reading the reference;
//! every deliberate difference is marked "Bailando:".
//!
//! Both take a clip's joint positions (Y-up, metres, SMPL joint order) and return one
//! vector per clip. Both are translation invariant (they use velocities or joint-to-joint
//! vectors only), so Bailando's subtraction of the first frame's root changes nothing
//! and is not repeated here. Bailando also cuts clips to their first 1200 frames before
//! extracting features; the caller chooses the length here.
//!
//! **Frame-time constants.** Bailando hard-codes the frame time: 1/60 s in the kinetic
//! features and 1/120 s (the default of fairmotion's velocity helpers, never overridden)
//! in the geometric velocity features, whatever the real frame rate. [`FeatureConfig::physical`]
//! uses the true 1/fps for both, so kinetic features are in m²/s² and m/s², and the
//! geometric velocity thresholds (multiples of the humerus length per second) mean
//! what Müller et al. meant. [`FeatureConfig::bailando`] reproduces the constants. For
//! the kinetic features the choice cancels in FID_k/Div_k (both sets are divided by the
//! ground truth's per-dimension std, and the constant only scales each dimension); for
//! the geometric ones it changes which thresholds fire.

use retarget::skeleton::{Joint, Skeleton, NUM_JOINTS};

use crate::metrics::error::MetricsError;
use crate::metrics::joints::{check_fps, check_positions, p64, JointPositions};

/// Length of the kinetic feature vector: 3 per joint × 24 joints.
pub const KINETIC_DIM: usize = 3 * NUM_JOINTS;
/// Length of the geometric feature vector.
pub const GEOMETRIC_DIM: usize = 32;
/// Half-width of the sliding window that averages velocities and accelerations.
pub const SLIDING_WINDOW: usize = 2;

/// Body-size constants that scale the geometric thresholds (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyScale {
    /// Humerus length (left shoulder to left elbow), "hl".
    pub humerus_m: f64,
    /// Shoulder width (left to right shoulder joint), "sw".
    pub shoulder_width_m: f64,
    /// Hip width (left to right hip joint), "hw".
    pub hip_width_m: f64,
}

impl BodyScale {
    /// Bailando's constants: distances between the rest-pose SMPL joint positions written
    /// in `manual_new.py` (hl ≈ 0.2568, sw ≈ 0.3909, hw ≈ 0.1193).
    pub fn bailando() -> BodyScale {
        let dist = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let l_shoulder = [0.199_113_488, 0.236_807_942, -0.018_070_224_7];
        let l_elbow = [0.454_445_392, 0.221_158_922, -0.041_016_712_8];
        let r_shoulder = [-0.191_692_337, 0.236_928_746, -0.012_305_510_2];
        let l_hip = [0.056_407_671_4, -0.323_069_185, 0.010_919_712_5];
        let r_hip = [-0.062_483_407_6, -0.331_302_464, 0.015_041_261_9];
        BodyScale {
            humerus_m: dist(l_shoulder, l_elbow),
            shoulder_width_m: dist(l_shoulder, r_shoulder),
            hip_width_m: dist(l_hip, r_hip),
        }
    }

    /// The same three distances measured on a skeleton's rest pose (for bodies far from
    /// the SMPL neutral size; not what Bailando does).
    pub fn from_skeleton(skel: &Skeleton) -> BodyScale {
        let p = skel.rest_positions();
        let d = |a: Joint, b: Joint| f64::from((p[a.index()] - p[b.index()]).length());
        BodyScale {
            humerus_m: d(Joint::LeftShoulder, Joint::LeftElbow),
            shoulder_width_m: d(Joint::LeftShoulder, Joint::RightShoulder),
            hip_width_m: d(Joint::LeftHip, Joint::RightHip),
        }
    }
}

/// Time constants and body scale of the feature extractors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureConfig {
    /// Seconds per frame used to turn kinetic displacements into velocities.
    pub kinetic_frame_time_s: f64,
    /// Seconds per frame used by the geometric velocity features.
    pub geometric_frame_time_s: f64,
    /// Body-size constants of the geometric thresholds.
    pub scale: BodyScale,
}

impl FeatureConfig {
    /// True frame time 1/fps for both feature families, Bailando's body scale. The
    /// project default.
    pub fn physical(fps: f32) -> Result<FeatureConfig, MetricsError> {
        let fps = check_fps(fps)?;
        Ok(FeatureConfig {
            kinetic_frame_time_s: 1.0 / fps,
            geometric_frame_time_s: 1.0 / fps,
            scale: BodyScale::bailando(),
        })
    }

    /// Bailando's hard-coded constants (1/60 s kinetic, 1/120 s geometric), for numbers
    /// comparable with theirs on the same data.
    pub fn bailando() -> FeatureConfig {
        FeatureConfig {
            kinetic_frame_time_s: 1.0 / 60.0,
            geometric_frame_time_s: 1.0 / 120.0,
            scale: BodyScale::bailando(),
        }
    }

    fn check(&self) -> Result<(), MetricsError> {
        for (name, v) in [
            ("kinetic_frame_time_s", self.kinetic_frame_time_s),
            ("geometric_frame_time_s", self.geometric_frame_time_s),
            ("humerus_m", self.scale.humerus_m),
            ("shoulder_width_m", self.scale.shoulder_width_m),
            ("hip_width_m", self.scale.hip_width_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(MetricsError::InvalidParameter {
                    name,
                    value: v,
                    reason: "must be finite and > 0",
                });
            }
        }
        Ok(())
    }
}

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn to_f64(positions: &[JointPositions]) -> Vec<[V3; NUM_JOINTS]> {
    positions.iter().map(|f| f.map(p64)).collect()
}

/// Kinetic features of one clip: for each joint (SMPL order) the mean squared horizontal
/// speed, the mean squared vertical speed and the mean acceleration magnitude, each over
/// frames 1..T with velocities averaged over a ±2-frame window (72 values). Needs ≥ 3
/// frames (the acceleration window is empty otherwise).
///
/// Bailando: "kinetic energy" is v² with unit mass and no factor ½, so a joint moving at
/// a constant horizontal speed v has horizontal feature v² (not v²/2) — kept.
pub fn kinetic_features(
    positions: &[JointPositions],
    cfg: &FeatureConfig,
) -> Result<Vec<f64>, MetricsError> {
    cfg.check()?;
    check_positions("kinetic feature positions", positions, 3)?;
    let p = to_f64(positions);
    let t_len = p.len();
    let dt = cfg.kinetic_frame_time_s;
    let w = SLIDING_WINDOW as isize;
    let mut out = Vec::with_capacity(KINETIC_DIM);
    #[allow(clippy::needless_range_loop)] // j indexes the joint inside every frame
    for j in 0..NUM_JOINTS {
        let (mut e_h, mut e_v, mut expend) = (0.0, 0.0, 0.0);
        for i in 1..t_len as isize {
            // Mean displacement over the window of frame-to-frame steps (k-1 → k),
            // k = i-w ..= i+w, that exist.
            let mut disp = [0.0; 3];
            let mut n_v = 0usize;
            let mut acc = [0.0; 3];
            let mut n_a = 0usize;
            for o in -w..=w {
                let k = i + o;
                if k >= 1 && k < t_len as isize {
                    let k = k as usize;
                    disp = add(disp, sub(p[k][j], p[k - 1][j]));
                    n_v += 1;
                }
                if k >= 1 && k + 1 < t_len as isize {
                    let k = k as usize;
                    // Second difference / dt²: (x[k+1] − 2x[k] + x[k−1]) / dt².
                    let a = sub(sub(p[k + 1][j], p[k][j]), sub(p[k][j], p[k - 1][j]));
                    acc = add(acc, scale(a, 1.0 / (dt * dt)));
                    n_a += 1;
                }
            }
            // n_v ≥ 1 always (k = i is valid); n_a ≥ 1 because T ≥ 3 (checked above).
            let v = scale(disp, 1.0 / (n_v as f64 * dt));
            e_h += v[0] * v[0] + v[2] * v[2];
            e_v += v[1] * v[1];
            expend += norm(scale(acc, 1.0 / n_a.max(1) as f64));
        }
        let n = (t_len - 1) as f64;
        out.extend([e_h / n, e_v / n, expend / n]);
    }
    Ok(out)
}

/// A point of the geometric feature definitions: a joint or one of the virtual points
/// `manual_new.py` uses.
#[derive(Clone, Copy)]
enum Pt {
    J(Joint),
    /// The origin.
    Zero,
    /// (0, 1, 0).
    YUnit,
    /// (0, −1, 0).
    MinusYUnit,
    /// (0, lowest joint height of the current frame, 0).
    YMin,
}

/// The threshold of a feature, in body-scale units.
#[derive(Clone, Copy)]
enum Th {
    Hl(f64),
    Sw(f64),
    Hw(f64),
}

/// One of Müller's relational features.
#[derive(Clone, Copy)]
enum Feat {
    /// Velocity of `p` relative to `a`, along the normal of the plane (a, b, c)
    /// (cross(c − a, b − a)), above a threshold. `f_nmove(a, b, c, p)`.
    NMove(Pt, Pt, Pt, Pt, Th),
    /// Velocity of `p` relative to `a` along the direction a → b, above a threshold.
    /// `f_move(a, b, p, _)`: the fourth name in Bailando's call is unused.
    Move(Pt, Pt, Pt, Th),
    /// Signed distance of `p` from the plane through a, b, c (normal cross(c − a, b − a))
    /// above a threshold. `f_plane(a, b, c, p)`.
    Plane(Pt, Pt, Pt, Pt, Th),
    /// Distance of `p` from the plane through `c` with normal a → b, above a threshold.
    /// `f_nplane(a, b, c, p)`.
    NPlane(Pt, Pt, Pt, Pt, Th),
    /// Angle (degrees) between a → b and c → d strictly inside (lo, hi).
    /// `f_angle(a, b, c, d, [lo, hi])`.
    Angle(Pt, Pt, Pt, Pt, f64, f64),
    /// Speed of a joint above a threshold. `f_fast(j)`.
    Fast(Pt, Th),
}

use Joint as Jn;
const fn j(joint: Joint) -> Pt {
    Pt::J(joint)
}

/// The 32 features of `manual_new.py`, in its order. Bailando's joint names map onto ours:
/// root = pelvis, belly = spine1, spine = spine2, chest = spine3, *toes = *_foot,
/// *inshoulder = *_collar.
const GEOMETRIC: [Feat; GEOMETRIC_DIM] = {
    use Feat::*;
    use Pt::*;
    use Th::*;
    [
        // Hands moving forward/back relative to the body plane.
        NMove(
            j(Jn::Neck),
            j(Jn::RightHip),
            j(Jn::LeftHip),
            j(Jn::RightWrist),
            Hl(1.8),
        ),
        NMove(
            j(Jn::Neck),
            j(Jn::LeftHip),
            j(Jn::RightHip),
            j(Jn::LeftWrist),
            Hl(1.8),
        ),
        // Hands above the neck (along the chest → neck direction).
        NPlane(
            j(Jn::Spine3),
            j(Jn::Neck),
            j(Jn::Neck),
            j(Jn::RightWrist),
            Hl(0.2),
        ),
        NPlane(
            j(Jn::Spine3),
            j(Jn::Neck),
            j(Jn::Neck),
            j(Jn::LeftWrist),
            Hl(0.2),
        ),
        // Meant as "hand moving upwards", but Bailando calls
        // `f_move("belly", "chest", "chest", "rwrist")` and f_move's moving point is its
        // THIRD name, so it measures the chest's upward speed relative to the belly and
        // ignores the wrist; both features are the same. Kept as written, for FID_g
        // comparable with Bailando's (checked against the reference on test clips).
        Move(j(Jn::Spine1), j(Jn::Spine3), j(Jn::Spine3), Hl(1.8)),
        Move(j(Jn::Spine1), j(Jn::Spine3), j(Jn::Spine3), Hl(1.8)),
        // Elbows bent.
        Angle(
            j(Jn::RightElbow),
            j(Jn::RightShoulder),
            j(Jn::RightElbow),
            j(Jn::RightWrist),
            0.0,
            110.0,
        ),
        Angle(
            j(Jn::LeftElbow),
            j(Jn::LeftShoulder),
            j(Jn::LeftElbow),
            j(Jn::LeftWrist),
            0.0,
            110.0,
        ),
        // Hands far apart sideways.
        NPlane(
            j(Jn::LeftShoulder),
            j(Jn::RightShoulder),
            j(Jn::LeftWrist),
            j(Jn::RightWrist),
            Sw(2.5),
        ),
        // Hands moving apart; hands moving towards / away from the root.
        Move(
            j(Jn::LeftWrist),
            j(Jn::RightWrist),
            j(Jn::RightWrist),
            Hl(1.4),
        ),
        Move(j(Jn::RightWrist), j(Jn::Pelvis), j(Jn::LeftWrist), Hl(1.4)),
        Move(j(Jn::LeftWrist), j(Jn::Pelvis), j(Jn::RightWrist), Hl(1.4)),
        // Fast hands.
        Fast(j(Jn::RightWrist), Hl(2.5)),
        Fast(j(Jn::LeftWrist), Hl(2.5)),
        // Foot in front of / behind the other leg's plane.
        Plane(
            j(Jn::Pelvis),
            j(Jn::LeftHip),
            j(Jn::LeftFoot),
            j(Jn::RightAnkle),
            Hl(0.38),
        ),
        Plane(
            j(Jn::Pelvis),
            j(Jn::RightHip),
            j(Jn::RightFoot),
            j(Jn::LeftAnkle),
            Hl(0.38),
        ),
        // Foot raised high above the lowest joint.
        NPlane(Zero, YUnit, YMin, j(Jn::RightAnkle), Hl(1.2)),
        NPlane(Zero, YUnit, YMin, j(Jn::LeftAnkle), Hl(1.2)),
        // Feet far apart sideways.
        NPlane(
            j(Jn::LeftHip),
            j(Jn::RightHip),
            j(Jn::LeftAnkle),
            j(Jn::RightAnkle),
            Hw(2.1),
        ),
        // Knees bent.
        Angle(
            j(Jn::RightKnee),
            j(Jn::RightHip),
            j(Jn::RightKnee),
            j(Jn::RightAnkle),
            0.0,
            110.0,
        ),
        Angle(
            j(Jn::LeftKnee),
            j(Jn::LeftHip),
            j(Jn::LeftKnee),
            j(Jn::LeftAnkle),
            0.0,
            110.0,
        ),
        // Fast feet.
        Fast(j(Jn::RightAnkle), Hl(2.5)),
        Fast(j(Jn::LeftAnkle), Hl(2.5)),
        // Upper arms / thighs raised away from the spine direction.
        Angle(
            j(Jn::Neck),
            j(Jn::Pelvis),
            j(Jn::RightShoulder),
            j(Jn::RightElbow),
            25.0,
            180.0,
        ),
        Angle(
            j(Jn::Neck),
            j(Jn::Pelvis),
            j(Jn::LeftShoulder),
            j(Jn::LeftElbow),
            25.0,
            180.0,
        ),
        Angle(
            j(Jn::Neck),
            j(Jn::Pelvis),
            j(Jn::RightHip),
            j(Jn::RightKnee),
            50.0,
            180.0,
        ),
        Angle(
            j(Jn::Neck),
            j(Jn::Pelvis),
            j(Jn::LeftHip),
            j(Jn::LeftKnee),
            50.0,
            180.0,
        ),
        // Root behind the plane through the ankles and the neck.
        Plane(
            j(Jn::RightAnkle),
            j(Jn::Neck),
            j(Jn::LeftAnkle),
            j(Jn::Pelvis),
            Hl(0.5),
        ),
        // Spine roughly horizontal (lying down).
        Angle(j(Jn::Neck), j(Jn::Pelvis), Zero, YUnit, 70.0, 110.0),
        // Hands low: within 1.2 hl of the lowest joint.
        NPlane(Zero, MinusYUnit, YMin, j(Jn::RightWrist), Hl(-1.2)),
        NPlane(Zero, MinusYUnit, YMin, j(Jn::LeftWrist), Hl(-1.2)),
        // Fast root.
        Fast(j(Jn::Pelvis), Hl(2.3)),
    ]
};

/// Index of "right wrist above the neck" in the geometric vector (used by tests and by
/// anyone reading single features).
pub const GEOMETRIC_RIGHT_HAND_ABOVE_NECK: usize = 2;
/// Index of "left wrist above the neck".
pub const GEOMETRIC_LEFT_HAND_ABOVE_NECK: usize = 3;

struct FrameView<'a> {
    cur: &'a [V3; NUM_JOINTS],
    prev: &'a [V3; NUM_JOINTS],
    y_min: f64,
}

impl FrameView<'_> {
    fn at(&self, p: Pt) -> V3 {
        match p {
            Pt::J(jn) => self.cur[jn.index()],
            Pt::Zero => [0.0; 3],
            Pt::YUnit => [0.0, 1.0, 0.0],
            Pt::MinusYUnit => [0.0, -1.0, 0.0],
            Pt::YMin => [0.0, self.y_min, 0.0],
        }
    }

    /// Previous-frame position. Velocity features only use real joints; the virtual
    /// points are constant (YMin would move, but no velocity feature uses it).
    fn prev_at(&self, p: Pt) -> V3 {
        match p {
            Pt::J(jn) => self.prev[jn.index()],
            other => self.at(other),
        }
    }
}

fn threshold(th: Th, s: &BodyScale) -> f64 {
    match th {
        Th::Hl(k) => k * s.humerus_m,
        Th::Sw(k) => k * s.shoulder_width_m,
        Th::Hw(k) => k * s.hip_width_m,
    }
}

/// Unit vector, or `None` for a (near) zero vector. Bailando: NumPy divides by zero and
/// the NaN comparison comes out False; here a degenerate direction makes the feature
/// false explicitly.
fn unit(v: V3) -> Option<V3> {
    let n = norm(v);
    (n > 1e-12).then(|| scale(v, 1.0 / n))
}

fn eval_feature(f: Feat, v: &FrameView, s: &BodyScale, dt: f64) -> bool {
    match f {
        Feat::NMove(a, b, c, p, th) => {
            let vel = sub(sub(v.at(p), v.at(a)), sub(v.prev_at(p), v.prev_at(a)));
            let normal = cross(sub(v.at(c), v.at(a)), sub(v.at(b), v.at(a)));
            unit(normal).is_some_and(|n| dot(vel, n) / dt > threshold(th, s))
        }
        Feat::Move(a, b, p, th) => {
            let vel = sub(sub(v.at(p), v.at(a)), sub(v.prev_at(p), v.prev_at(a)));
            unit(sub(v.at(b), v.at(a))).is_some_and(|d| dot(vel, d) / dt > threshold(th, s))
        }
        Feat::Plane(a, b, c, p, th) => {
            let normal = cross(sub(v.at(c), v.at(a)), sub(v.at(b), v.at(a)));
            unit(normal).is_some_and(|n| dot(n, sub(v.at(p), v.at(a))) > threshold(th, s))
        }
        Feat::NPlane(a, b, c, p, th) => unit(sub(v.at(b), v.at(a)))
            .is_some_and(|n| dot(n, sub(v.at(p), v.at(c))) > threshold(th, s)),
        Feat::Angle(a, b, c, d, lo, hi) => {
            match (unit(sub(v.at(b), v.at(a))), unit(sub(v.at(d), v.at(c)))) {
                (Some(x), Some(y)) => {
                    // Bailando: arccos without clamping (rounding past ±1 gives NaN →
                    // false); clamped here.
                    let deg = dot(x, y).clamp(-1.0, 1.0).acos().to_degrees();
                    deg > lo && deg < hi
                }
                _ => false,
            }
        }
        Feat::Fast(p, th) => norm(sub(v.at(p), v.prev_at(p))) / dt > threshold(th, s),
    }
}

/// Geometric features of one clip: the share of frames 1..T in which each of the 32
/// boolean relational features holds (a vector of values in [0, 1]). Needs ≥ 2 frames.
pub fn geometric_features(
    positions: &[JointPositions],
    cfg: &FeatureConfig,
) -> Result<Vec<f64>, MetricsError> {
    cfg.check()?;
    check_positions("geometric feature positions", positions, 2)?;
    let p = to_f64(positions);
    let mut counts = [0usize; GEOMETRIC_DIM];
    for t in 1..p.len() {
        let y_min = p[t].iter().map(|q| q[1]).fold(f64::INFINITY, f64::min);
        let view = FrameView {
            cur: &p[t],
            prev: &p[t - 1],
            y_min,
        };
        for (c, f) in counts.iter_mut().zip(GEOMETRIC) {
            if eval_feature(f, &view, &cfg.scale, cfg.geometric_frame_time_s) {
                *c += 1;
            }
        }
    }
    let n = (p.len() - 1) as f64;
    Ok(counts.iter().map(|&c| c as f64 / n).collect())
}
