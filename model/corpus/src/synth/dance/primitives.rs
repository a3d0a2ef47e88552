//! The library of parametric move primitives.
//!
//! A primitive is a short cycle of key poses, one per count (beat, or two beats when a
//! move is danced half-time). Between counts the pose travels with an eased profile that
//! starts and stops at rest, so the body's speed has its minima — the visible "hits" —
//! on the beats. Some segments add an *arc*: an offset that is zero at both counts and
//! peaks in between (the swing leg lifting while it steps). Key poses are written for the
//! left side leading, as offsets in degrees from the dancer's neutral posture; the
//! choreographer scales them by amplitude × music energy and mirrors them for the right.
//!
//! Root motion is not written here: it follows from the feet (the stance foot stays
//! planted, see `ground.rs`), so steps that move the feet move the body.

use super::angles::Angles;
use retarget::skeleton::Joint;
use Joint::*;

/// Which body part a primitive drives; a phrase layers at most one primitive per part.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Part {
    /// Pelvis, legs and feet.
    Legs,
    /// Spine.
    Torso,
    /// Collars, arms, hands.
    Arms,
    /// Neck and head.
    Head,
}

macro_rules! primitives {
    ($($name:ident = $label:literal, $cycle:literal, $intensity:literal, [$($part:ident),+];)+) => {
        /// A move primitive.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Primitive { $(#[doc = $label] $name,)+ }

        impl Primitive {
            /// Every primitive.
            pub const ALL: &'static [Primitive] = &[$(Primitive::$name,)+];

            /// Short snake_case name.
            pub fn name(self) -> &'static str {
                match self { $(Primitive::$name => $label,)+ }
            }

            /// Key poses per cycle (counts).
            pub fn cycle(self) -> usize {
                match self { $(Primitive::$name => $cycle,)+ }
            }

            /// How energetic the move is, 0..1: loud sections favour high values.
            pub fn intensity(self) -> f32 {
                match self { $(Primitive::$name => $intensity,)+ }
            }

            /// Body parts it drives.
            pub fn parts(self) -> &'static [Part] {
                match self { $(Primitive::$name => &[$(Part::$part),+],)+ }
            }
        }
    };
}

primitives! {
    StepInPlace = "step_in_place", 2, 0.3, [Legs];
    Walk = "walk", 8, 0.45, [Legs];
    StepTouch = "step_touch", 4, 0.45, [Legs];
    Bounce = "bounce", 2, 0.5, [Legs];
    Sway = "sway", 2, 0.2, [Legs, Torso];
    KneeLift = "knee_lift", 4, 0.7, [Legs];
    FrontKick = "front_kick", 4, 0.8, [Legs];
    SideKick = "side_kick", 4, 0.8, [Legs];
    Lunge = "lunge", 2, 0.6, [Legs];
    Squat = "squat", 2, 0.6, [Legs];
    Jump = "jump", 2, 0.9, [Legs];
    Grapevine = "grapevine", 8, 0.6, [Legs];
    Toprock = "toprock", 4, 0.7, [Legs];
    HeelDig = "heel_dig", 4, 0.5, [Legs];
    Turn = "turn", 4, 0.7, [Legs];
    HipCircle = "hip_circle", 4, 0.4, [Legs, Torso];
    Stomp = "stomp", 2, 0.9, [Legs];
    Twist = "twist", 2, 0.55, [Legs];
    ChestPop = "chest_pop", 2, 0.55, [Torso];
    BodyRoll = "body_roll", 4, 0.4, [Torso];
    TorsoTwist = "torso_twist", 2, 0.45, [Torso];
    SideBend = "side_bend", 2, 0.3, [Torso];
    HeadNod = "head_nod", 2, 0.4, [Head];
    HeadTurn = "head_turn", 4, 0.35, [Head];
    HeadTilt = "head_tilt", 2, 0.2, [Head];
    ArmSwing = "arm_swing", 2, 0.45, [Arms];
    ArmPump = "arm_pump", 2, 0.8, [Arms];
    Punch = "punch", 4, 0.8, [Arms];
    Clap = "clap", 2, 0.55, [Arms];
    ArmWave = "arm_wave", 4, 0.45, [Arms];
    ArmRaise = "arm_raise", 2, 0.6, [Arms];
    ShoulderShrug = "shoulder_shrug", 2, 0.35, [Arms];
    Lock = "lock", 2, 0.7, [Arms];
    PopHit = "pop_hit", 2, 0.65, [Arms];
    Point = "point", 2, 0.6, [Arms];
    RaiseRoof = "raise_roof", 2, 0.7, [Arms];
    Windmill = "windmill", 4, 0.7, [Arms];
    HandWave = "hand_wave", 2, 0.4, [Arms];
    Sweep = "sweep", 4, 0.3, [Arms];
    Peacock = "peacock", 2, 0.3, [Arms];
    ShoulderShimmy = "shoulder_shimmy", 2, 0.5, [Arms];
}

/// Left (primary) or right side of a limb helper.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    L,
    R,
}

impl Side {
    fn sign(self) -> f32 {
        match self {
            Side::L => 1.0,
            Side::R => -1.0,
        }
    }
}

/// Leg offsets: `knee` bends the knee and swings the thigh forward by half as much, which
/// keeps the foot under the hip (equal thigh and shin lengths); `flex` swings the thigh
/// further forward, `abduct` out to the side, `plantar` points the toes (degrees).
/// Keeping bent-knee feet under the hips matters for root motion: a foot that lands
/// behind the hip on every step would walk the dancer backwards.
fn leg(o: &mut Angles, s: Side, flex: f32, abduct: f32, knee: f32, plantar: f32) {
    let (hip, kn, an) = match s {
        Side::L => (LeftHip, LeftKnee, LeftAnkle),
        Side::R => (RightHip, RightKnee, RightAnkle),
    };
    o.add_deg(hip, -(flex + 0.5 * knee), 0.0, abduct * s.sign());
    o.add_deg(kn, knee, 0.0, 0.0);
    o.add_deg(an, plantar, 0.0, 0.0);
}

/// Arm offsets from the hanging neutral: `fwd` swings the arm forward (sagittal),
/// `raise` lifts it sideways, `across` swings a raised arm toward the front, `elbow`
/// bends the elbow (degrees).
fn arm(o: &mut Angles, s: Side, fwd: f32, raise: f32, across: f32, elbow: f32) {
    let (sh, el) = match s {
        Side::L => (LeftShoulder, LeftElbow),
        Side::R => (RightShoulder, RightElbow),
    };
    let k = s.sign();
    o.add_deg(sh, -fwd, -across * k, raise * k);
    o.add_deg(el, 0.0, -elbow * k, 0.0);
}

fn wrist(o: &mut Angles, s: Side, flex: f32, side: f32) {
    let w = match s {
        Side::L => LeftWrist,
        Side::R => RightWrist,
    };
    o.add_deg(w, 0.0, flex * s.sign(), side * s.sign());
}

fn collar(o: &mut Angles, s: Side, up: f32, fwd: f32) {
    let c = match s {
        Side::L => LeftCollar,
        Side::R => RightCollar,
    };
    o.add_deg(c, 0.0, -fwd * s.sign(), up * s.sign());
}

fn spine(o: &mut Angles, bend: f32, twist: f32, side: f32) {
    for j in [Spine1, Spine2, Spine3] {
        o.add_deg(j, bend / 3.0, twist / 3.0, side / 3.0);
    }
}

/// The left and right sides when the left leads at count `k` of a mirrored pair.
fn lead(k: usize) -> (Side, Side) {
    if k % 2 == 0 {
        (Side::L, Side::R)
    } else {
        (Side::R, Side::L)
    }
}

impl Primitive {
    /// Add key pose `k` (0..cycle) with shape variant `v` (0..1) to `o`.
    pub fn key(self, k: usize, v: f32, o: &mut Angles) {
        use Primitive::*;
        let k = k % self.cycle();
        match self {
            StepInPlace => {
                // Weight on one leg, the other heel lifted.
                let (a, b) = lead(k);
                leg(o, a, 0.0, 0.0, 30.0 + 10.0 * v, 20.0);
                leg(o, b, 0.0, 0.0, 5.0, 0.0);
                o.add_deg(Pelvis, 0.0, 0.0, 4.0 * a.sign());
            }
            Walk => {
                // Counts 0–3 walk forward, 4–7 walk back: no net travel per cycle.
                let stride = 14.0 + 8.0 * v;
                let dir = if k < 4 { 1.0 } else { -1.0 };
                let (a, b) = lead(k);
                leg(o, a, stride * dir, 0.0, 8.0, 0.0);
                leg(o, b, -0.5 * stride * dir, 0.0, 4.0, 0.0);
            }
            StepTouch => {
                let w = 12.0 + 6.0 * v;
                match k {
                    0 | 2 => {
                        leg(o, Side::L, 0.0, w, 8.0, 0.0);
                        leg(o, Side::R, 0.0, w, 8.0, 0.0);
                    }
                    1 => leg(o, Side::L, 5.0, 0.0, 20.0, 15.0),
                    _ => leg(o, Side::R, 5.0, 0.0, 20.0, 15.0),
                }
            }
            Bounce => {
                let depth = if k == 0 { 25.0 + 10.0 * v } else { 4.0 };
                for s in [Side::L, Side::R] {
                    leg(o, s, 0.0, 0.0, depth, 0.0);
                }
                o.add_deg(Pelvis, 0.2 * depth, 0.0, 0.0);
            }
            Sway => {
                let s = if k == 0 { 1.0 } else { -1.0 };
                let a = 7.0 + 5.0 * v;
                o.add_deg(LeftHip, 0.0, 0.0, -a * s);
                o.add_deg(RightHip, 0.0, 0.0, -a * s);
                o.add_deg(LeftAnkle, 0.0, 0.0, a * s);
                o.add_deg(RightAnkle, 0.0, 0.0, a * s);
                spine(o, 0.0, 0.0, 0.8 * a * s);
                o.add_deg(Neck, 0.0, 0.0, -0.3 * a * s);
            }
            KneeLift => {
                if k % 2 == 0 {
                    let s = if k == 0 { Side::L } else { Side::R };
                    leg(o, s, 35.0 + 15.0 * v, 0.0, 70.0 + 20.0 * v, 15.0);
                    spine(o, -5.0, 0.0, 0.0);
                }
            }
            FrontKick => {
                if k % 2 == 0 {
                    let s = if k == 0 { Side::L } else { Side::R };
                    leg(o, s, 55.0 + 20.0 * v, 0.0, 5.0, 30.0);
                    leg(
                        o,
                        if s == Side::L { Side::R } else { Side::L },
                        0.0,
                        0.0,
                        12.0,
                        0.0,
                    );
                    spine(o, -6.0, 0.0, 0.0);
                }
            }
            SideKick => {
                if k % 2 == 0 {
                    let s = if k == 0 { Side::L } else { Side::R };
                    leg(o, s, 10.0, 35.0 + 12.0 * v, 5.0, 25.0);
                    spine(o, 0.0, 0.0, -12.0 * s.sign());
                    o.add_deg(Pelvis, 0.0, 0.0, -6.0 * s.sign());
                }
            }
            Lunge => {
                if k == 0 {
                    leg(o, Side::L, 25.0 + 15.0 * v, 0.0, 65.0 + 15.0 * v, 0.0);
                    leg(o, Side::R, -27.0, 0.0, 15.0, 0.0);
                    spine(o, 12.0, 0.0, 0.0);
                }
            }
            Squat => {
                if k == 0 {
                    let d = 60.0 + 20.0 * v;
                    for s in [Side::L, Side::R] {
                        leg(o, s, 0.1 * d, 12.0, 1.3 * d, 0.0);
                    }
                    spine(o, 0.3 * d, 0.0, 0.0);
                }
            }
            Jump => {
                // A "relevé pop": crouch, then rise onto the toes. The corpus keeps a
                // foot on the floor on every frame, so there is no flight phase.
                for s in [Side::L, Side::R] {
                    if k == 0 {
                        leg(o, s, 3.0, 0.0, 45.0 + 10.0 * v, 0.0);
                    } else {
                        leg(o, s, 0.0, 0.0, 0.0, 30.0 + 10.0 * v);
                    }
                }
                if k == 0 {
                    spine(o, 10.0, 0.0, 0.0);
                } else {
                    o.add_deg(LeftFoot, -30.0 - 10.0 * v, 0.0, 0.0);
                    o.add_deg(RightFoot, -30.0 - 10.0 * v, 0.0, 0.0);
                }
            }
            Grapevine => {
                // L out, R behind, L out, R together, then the mirror.
                let (a, b) = if k < 4 {
                    (Side::L, Side::R)
                } else {
                    (Side::R, Side::L)
                };
                let w = 12.0 + 5.0 * v;
                match k % 4 {
                    0 | 2 => {
                        leg(o, a, 0.0, w, 8.0, 0.0);
                        leg(o, b, 0.0, w, 8.0, 0.0);
                    }
                    1 => {
                        leg(o, b, -18.0, -12.0, 15.0, 10.0);
                        leg(o, a, 0.0, 0.0, 10.0, 0.0);
                    }
                    _ => leg(o, a, 0.0, 0.0, 8.0, 0.0),
                }
            }
            Toprock => {
                if k % 2 == 0 {
                    // The right foot crosses in front, hips open toward it.
                    let (cross, stand) = if k == 0 {
                        (Side::R, Side::L)
                    } else {
                        (Side::L, Side::R)
                    };
                    leg(o, cross, 15.0, -12.0, 20.0, 0.0);
                    leg(o, stand, 0.0, 0.0, 15.0, 0.0);
                    let yaw = 18.0 + 8.0 * v;
                    o.add_deg(Pelvis, 5.0, yaw * stand.sign(), 0.0);
                    spine(o, 8.0, -0.6 * yaw * stand.sign(), 0.0);
                } else {
                    for s in [Side::L, Side::R] {
                        leg(o, s, 0.0, 8.0, 18.0, 0.0);
                    }
                    spine(o, 8.0, 0.0, 0.0);
                }
            }
            HeelDig => {
                if k % 2 == 0 {
                    let (a, b) = if k == 0 {
                        (Side::L, Side::R)
                    } else {
                        (Side::R, Side::L)
                    };
                    leg(o, a, 22.0 + 6.0 * v, 0.0, 0.0, -22.0);
                    leg(o, b, 0.0, 0.0, 20.0, 0.0);
                } else {
                    for s in [Side::L, Side::R] {
                        leg(o, s, 0.0, 0.0, 12.0, 0.0);
                    }
                }
            }
            Turn => {
                // Stepping turn: the heading itself is in `turn_per_cycle_deg`.
                let (a, b) = lead(k);
                leg(o, a, 0.0, 0.0, 25.0, 15.0);
                leg(o, b, 0.0, 0.0, 8.0, 0.0);
            }
            HipCircle => {
                let a = 8.0 + 5.0 * v;
                match k {
                    0 => {
                        o.add_deg(Pelvis, a, 0.0, 0.0);
                        spine(o, -a, 0.0, 0.0);
                    }
                    1 => {
                        o.add_deg(Pelvis, 0.0, 0.0, a);
                        spine(o, 0.0, 0.0, -a);
                    }
                    2 => {
                        o.add_deg(Pelvis, -a, 0.0, 0.0);
                        spine(o, a, 0.0, 0.0);
                    }
                    _ => {
                        o.add_deg(Pelvis, 0.0, 0.0, -a);
                        spine(o, 0.0, 0.0, a);
                    }
                }
                for s in [Side::L, Side::R] {
                    leg(o, s, 0.0, 0.0, 12.0, 0.0);
                }
            }
            Stomp => {
                if k == 0 {
                    leg(o, Side::L, 15.0 + 10.0 * v, 0.0, 55.0 + 15.0 * v, 0.0);
                    leg(o, Side::R, 0.0, 0.0, 20.0, 0.0);
                    spine(o, 10.0, 0.0, 0.0);
                } else {
                    for s in [Side::L, Side::R] {
                        leg(o, s, 3.0, 10.0, 35.0, 0.0);
                    }
                    spine(o, 20.0, 0.0, 0.0);
                }
            }
            Twist => {
                let s = if k == 0 { 1.0 } else { -1.0 };
                let yaw = 15.0 + 12.0 * v;
                o.add_deg(Pelvis, 0.0, yaw * s, 0.0);
                spine(o, 0.0, -0.8 * yaw * s, 0.0);
                for side in [Side::L, Side::R] {
                    leg(o, side, 0.0, 0.0, 15.0, 10.0);
                }
            }
            ChestPop => {
                if k == 0 {
                    o.add_deg(Spine3, -12.0 - 6.0 * v, 0.0, 0.0);
                    o.add_deg(Spine2, -6.0, 0.0, 0.0);
                    o.add_deg(Neck, 8.0, 0.0, 0.0);
                } else {
                    o.add_deg(Spine3, 6.0, 0.0, 0.0);
                }
            }
            BodyRoll => {
                let a = 14.0 + 6.0 * v;
                match k {
                    0 => {
                        o.add_deg(Spine3, a, 0.0, 0.0);
                        o.add_deg(Neck, -0.6 * a, 0.0, 0.0);
                    }
                    1 => {
                        o.add_deg(Spine2, a, 0.0, 0.0);
                        o.add_deg(Spine3, -0.4 * a, 0.0, 0.0);
                    }
                    2 => {
                        o.add_deg(Spine1, a, 0.0, 0.0);
                        o.add_deg(Pelvis, -0.6 * a, 0.0, 0.0);
                    }
                    _ => spine(o, -0.8 * a, 0.0, 0.0),
                }
            }
            TorsoTwist => {
                let s = if k == 0 { 1.0 } else { -1.0 };
                spine(o, 0.0, (30.0 + 15.0 * v) * s, 0.0);
                o.add_deg(Head, 0.0, -10.0 * s, 0.0);
            }
            SideBend => {
                let s = if k == 0 { 1.0 } else { -1.0 };
                spine(o, 0.0, 0.0, (22.0 + 10.0 * v) * s);
            }
            HeadNod => {
                if k == 0 {
                    o.add_deg(Neck, 14.0 + 6.0 * v, 0.0, 0.0);
                    o.add_deg(Head, 8.0, 0.0, 0.0);
                } else {
                    o.add_deg(Neck, -5.0, 0.0, 0.0);
                }
            }
            HeadTurn => {
                let s = match k {
                    0 => 1.0,
                    2 => -1.0,
                    _ => 0.0,
                };
                o.add_deg(Head, 0.0, (28.0 + 10.0 * v) * s, 0.0);
                o.add_deg(Neck, 0.0, 10.0 * s, 0.0);
            }
            HeadTilt => {
                let s = if k == 0 { 1.0 } else { -1.0 };
                o.add_deg(Neck, 0.0, 0.0, (10.0 + 6.0 * v) * s);
                o.add_deg(Head, 0.0, 0.0, (8.0 + 4.0 * v) * s);
            }
            ArmSwing => {
                let (a, b) = lead(k);
                let amp = 35.0 + 15.0 * v;
                arm(o, a, amp, 5.0, 0.0, 30.0);
                arm(o, b, -0.7 * amp, 5.0, 0.0, 15.0);
            }
            ArmPump => {
                let both = v > 0.5;
                let sides: &[Side] = if both {
                    &[Side::L, Side::R]
                } else {
                    &[Side::L]
                };
                for &s in sides {
                    if k == 0 {
                        arm(o, s, 150.0, 10.0, 0.0, 35.0);
                    } else {
                        arm(o, s, 70.0, 10.0, 0.0, 110.0);
                    }
                }
                if !both {
                    arm(o, Side::R, 20.0, 5.0, 0.0, 60.0);
                }
            }
            Punch => {
                let guard = |o: &mut Angles, s| arm(o, s, 45.0, 10.0, 0.0, 120.0);
                match k {
                    0 => {
                        arm(o, Side::L, 85.0, 10.0, 0.0, 0.0);
                        guard(o, Side::R);
                        spine(o, 0.0, -15.0 - 10.0 * v, 0.0);
                    }
                    2 => {
                        arm(o, Side::R, 85.0, 10.0, 0.0, 0.0);
                        guard(o, Side::L);
                        spine(o, 0.0, 15.0 + 10.0 * v, 0.0);
                    }
                    _ => {
                        guard(o, Side::L);
                        guard(o, Side::R);
                    }
                }
            }
            Clap => {
                for s in [Side::L, Side::R] {
                    if k == 0 {
                        arm(o, s, 70.0 + 15.0 * v, 35.0, 0.0, 70.0);
                    } else {
                        arm(o, s, 20.0, 35.0, 0.0, 25.0);
                    }
                }
            }
            ArmWave => {
                // Arms out to the sides; a crest travels left hand → right hand.
                for s in [Side::L, Side::R] {
                    arm(o, s, 0.0, 70.0, 0.0, 10.0);
                }
                let up = 18.0 + 10.0 * v;
                match k {
                    0 => {
                        arm(o, Side::L, 0.0, -up, 0.0, 40.0);
                        wrist(o, Side::L, 0.0, 30.0);
                    }
                    1 => {
                        arm(o, Side::L, 0.0, up, 0.0, 0.0);
                        collar(o, Side::L, 12.0, 0.0);
                    }
                    2 => {
                        arm(o, Side::R, 0.0, up, 0.0, 0.0);
                        collar(o, Side::R, 12.0, 0.0);
                    }
                    _ => {
                        arm(o, Side::R, 0.0, -up, 0.0, 40.0);
                        wrist(o, Side::R, 0.0, 30.0);
                    }
                }
            }
            ArmRaise => {
                for s in [Side::L, Side::R] {
                    if k == 0 {
                        arm(o, s, 15.0, 135.0 + 15.0 * v, 0.0, 0.0);
                    } else {
                        arm(o, s, 5.0, 15.0, 0.0, 10.0);
                    }
                }
            }
            ShoulderShrug => {
                let alternate = v > 0.5;
                for (i, s) in [Side::L, Side::R].into_iter().enumerate() {
                    let up = if !alternate { k == 0 } else { k == i };
                    if up {
                        collar(o, s, 22.0, 0.0);
                        arm(o, s, 0.0, -15.0, 0.0, 0.0);
                    }
                }
            }
            Lock => {
                if k == 0 {
                    for s in [Side::L, Side::R] {
                        arm(o, s, 50.0, 30.0, 0.0, 120.0);
                        wrist(o, s, 40.0, 0.0);
                        collar(o, s, 10.0, 0.0);
                    }
                } else {
                    arm(o, Side::L, 120.0 + 20.0 * v, 15.0, 0.0, 0.0);
                    arm(o, Side::R, 10.0, 40.0, 0.0, 90.0);
                }
            }
            PopHit => {
                for s in [Side::L, Side::R] {
                    if k == 0 {
                        arm(o, s, 0.0, 75.0, 0.0, 90.0);
                        wrist(o, s, 20.0, 0.0);
                    } else {
                        arm(o, s, 10.0, 40.0 - 20.0 * v, 0.0, 45.0);
                    }
                }
                if k == 0 {
                    o.add_deg(Spine3, -8.0, 0.0, 0.0);
                }
            }
            Point => {
                if k == 0 {
                    arm(o, Side::L, 20.0, 145.0, 0.0, 0.0);
                    arm(o, Side::R, 0.0, 20.0, 0.0, 60.0);
                    o.add_deg(Head, -10.0, 20.0, 0.0);
                } else {
                    arm(o, Side::L, 40.0, 20.0, 0.0, 30.0 + 20.0 * v);
                    arm(o, Side::R, 0.0, 20.0, 0.0, 60.0);
                }
            }
            RaiseRoof => {
                for s in [Side::L, Side::R] {
                    let el = if k == 0 { 100.0 } else { 20.0 + 20.0 * v };
                    arm(o, s, 10.0, 145.0, 0.0, el);
                }
            }
            Windmill => {
                // The left arm circles forward; the right is half a cycle behind.
                let pose = |o: &mut Angles, s: Side, k: usize| match k % 4 {
                    0 => arm(o, s, 0.0, 5.0, 0.0, 10.0),
                    1 => arm(o, s, 90.0, 5.0, 0.0, 5.0),
                    2 => arm(o, s, 160.0, 5.0, 0.0, 5.0),
                    _ => arm(o, s, 0.0, 150.0, 0.0, 5.0),
                };
                pose(o, Side::L, k);
                if v > 0.3 {
                    pose(o, Side::R, k + 2);
                }
            }
            HandWave => {
                arm(
                    o,
                    Side::L,
                    10.0,
                    130.0,
                    0.0,
                    if k == 0 { 60.0 } else { 20.0 },
                );
                wrist(o, Side::L, 0.0, if k == 0 { 20.0 } else { -20.0 });
            }
            Sweep => {
                // Flowing arms (classical / folk): low front → side → high → side low,
                // the right arm two counts behind.
                let pose = |o: &mut Angles, s: Side, k: usize| match k % 4 {
                    0 => {
                        arm(o, s, 30.0, 10.0, 0.0, 20.0);
                        wrist(o, s, 20.0, 0.0);
                    }
                    1 => {
                        arm(o, s, 20.0, 70.0, 0.0, 15.0);
                        wrist(o, s, 30.0, 10.0);
                    }
                    2 => {
                        arm(o, s, 10.0, 135.0, 0.0, 40.0);
                        wrist(o, s, -20.0, 0.0);
                    }
                    _ => {
                        arm(o, s, -10.0, 40.0, 0.0, 10.0);
                        wrist(o, s, 10.0, -10.0);
                    }
                };
                pose(o, Side::L, k);
                pose(o, Side::R, k + 2);
                spine(o, 0.0, if k % 2 == 0 { 8.0 * v } else { -8.0 * v }, 0.0);
            }
            Peacock => {
                let (hi, lo) = lead(k);
                arm(o, hi, 20.0, 110.0, 0.0, 100.0);
                wrist(o, hi, 45.0, 0.0);
                arm(o, lo, 10.0, 30.0, 0.0, 60.0 + 20.0 * v);
                wrist(o, lo, 40.0, 0.0);
            }
            ShoulderShimmy => {
                let (a, b) = lead(k);
                let f = 12.0 + 6.0 * v;
                collar(o, a, 0.0, f);
                collar(o, b, 0.0, -f);
                o.add_deg(Spine3, 0.0, 5.0 * a.sign(), 0.0);
                for s in [Side::L, Side::R] {
                    arm(o, s, 10.0, 25.0, 0.0, 45.0);
                }
            }
        }
    }

    /// Add the arc of segment `k → k + 1` (peaks mid-segment, scaled by sin π·u there).
    pub fn arc(self, k: usize, v: f32, o: &mut Angles) {
        use Primitive::*;
        let k = k % self.cycle();
        let lift = |o: &mut Angles, s: Side, amount: f32| leg(o, s, 0.0, 0.0, amount, 0.0);
        match self {
            Walk => {
                // The leg that is about to lead swings through with the knee bent.
                let (_, b) = lead(k);
                lift(o, b, 35.0 + 10.0 * v);
            }
            StepTouch => match k {
                0 | 1 => lift(o, Side::R, 25.0),
                _ => lift(o, Side::L, 25.0),
            },
            Grapevine => {
                let (a, b) = if k < 4 {
                    (Side::L, Side::R)
                } else {
                    (Side::R, Side::L)
                };
                match k % 4 {
                    0 | 1 => lift(o, b, 25.0),
                    _ => lift(o, a, 25.0),
                }
            }
            Turn => {
                let (_, b) = lead(k);
                lift(o, b, 30.0);
            }
            Lunge => lift(o, Side::L, 30.0),
            _ => {}
        }
    }

    /// Whether [`Self::arc`] is written by hand for this primitive (otherwise the
    /// choreographer derives one with [`auto_lift`]).
    pub fn has_arc(self) -> bool {
        use Primitive::*;
        matches!(self, Walk | StepTouch | Grapevine | Turn | Lunge)
    }

    /// Heading change over one full cycle (degrees, left turn positive).
    pub fn turn_per_cycle_deg(self) -> f32 {
        match self {
            Primitive::Turn => 360.0,
            _ => 0.0,
        }
    }
}

/// An automatic arc for a leg move from key pose `a` to `b`: when one leg changes much
/// more than the other, that leg is the one stepping, so it lifts (knee bent, thigh
/// forward by half as much) in mid-segment instead of dragging its foot along the floor
/// — a foot that touched down while still extended would also ratchet the dancer across
/// the floor. Returns nothing for symmetric moves (bounces, squats).
pub fn auto_lift(a: &Angles, b: &Angles, out: &mut Angles) {
    let change = |hip: Joint, knee: Joint| {
        (a.0[hip.index()] - b.0[hip.index()]).length()
            + 0.5 * (a.0[knee.index()].x - b.0[knee.index()].x).abs()
    };
    let l = change(LeftHip, LeftKnee).to_degrees();
    let r = change(RightHip, RightKnee).to_degrees();
    let (side, big, small) = if l >= r {
        (Side::L, l, r)
    } else {
        (Side::R, r, l)
    };
    if big > 4.0 && big > 1.5 * small {
        leg(out, side, 0.0, 0.0, (1.2 * big).min(45.0), 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn library_has_at_least_30_distinct_primitives() {
        assert!(Primitive::ALL.len() >= 30);
        let names: HashSet<_> = Primitive::ALL.iter().map(|p| p.name()).collect();
        assert_eq!(names.len(), Primitive::ALL.len());
    }

    #[test]
    fn every_primitive_moves_something() {
        for &p in Primitive::ALL {
            let mut differs = false;
            for k in 0..p.cycle() {
                let (mut a, mut b) = (Angles::zero(), Angles::zero());
                p.key(k, 0.5, &mut a);
                p.key(k + 1, 0.5, &mut b);
                differs |= a != b;
            }
            assert!(differs || p.turn_per_cycle_deg() != 0.0, "{p:?} is static");
        }
    }
}
