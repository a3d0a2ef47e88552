//! Style-dependent vocabulary: which primitives each genre dances, how often, and the
//! dancer's neutral posture and timing habits in that genre.

use super::angles::Angles;
use super::primitives::Primitive::{self, *};
use retarget::skeleton::Joint;

/// How one genre dances.
#[derive(Clone, Copy, Debug)]
pub struct Vocabulary {
    /// Primitives and their relative weights.
    pub moves: &'static [(Primitive, f32)],
    /// Knee bend of the neutral stance, degrees.
    pub knee_bend_deg: f32,
    /// Stance width (hip abduction), degrees.
    pub stance_deg: f32,
    /// Forward lean of the torso, degrees.
    pub lean_deg: f32,
    /// Elbow bend of the hanging arms, degrees.
    pub elbow_deg: f32,
    /// How far the hanging arms are lifted from the body, degrees.
    pub arm_lift_deg: f32,
    /// Probability that a move is danced half-time (two beats per count).
    pub half_time: f32,
    /// Hold at each count, as a fraction of the count on either side (sharper hits).
    pub hold: f32,
    /// Overall amplitude scale.
    pub amplitude: f32,
}

const fn voc(
    moves: &'static [(Primitive, f32)],
    posture: [f32; 5],
    half_time: f32,
    hold: f32,
    amplitude: f32,
) -> Vocabulary {
    Vocabulary {
        moves,
        knee_bend_deg: posture[0],
        stance_deg: posture[1],
        lean_deg: posture[2],
        elbow_deg: posture[3],
        arm_lift_deg: posture[4],
        half_time,
        hold,
        amplitude,
    }
}

/// Vocabularies indexed by genre id.
pub const VOCABULARIES: [Vocabulary; 16] = [
    // Popping
    voc(
        &[
            (PopHit, 3.0),
            (ChestPop, 3.0),
            (ArmWave, 3.0),
            (StepInPlace, 2.0),
            (Twist, 2.0),
            (HeadTurn, 2.0),
            (Bounce, 1.0),
            (Walk, 1.0),
            (Punch, 1.0),
            (HeadNod, 2.0),
            (BodyRoll, 1.0),
            (StepTouch, 1.0),
            (Turn, 0.5),
            (Point, 1.0),
        ],
        [12.0, 6.0, 4.0, 25.0, 8.0],
        0.2,
        0.12,
        0.9,
    ),
    // Locking
    voc(
        &[
            (Lock, 4.0),
            (Point, 3.0),
            (StepTouch, 2.0),
            (KneeLift, 2.0),
            (FrontKick, 2.0),
            (Clap, 2.0),
            (ArmPump, 1.0),
            (HeadNod, 2.0),
            (Bounce, 1.0),
            (Walk, 1.0),
            (Jump, 1.0),
            (ShoulderShrug, 1.0),
        ],
        [15.0, 6.0, 6.0, 30.0, 10.0],
        0.15,
        0.1,
        1.0,
    ),
    // Hip-hop
    voc(
        &[
            (Bounce, 4.0),
            (StepTouch, 3.0),
            (ArmSwing, 2.0),
            (HeadNod, 3.0),
            (ArmPump, 2.0),
            (Punch, 1.0),
            (RaiseRoof, 1.0),
            (Twist, 1.0),
            (Toprock, 1.0),
            (ShoulderShrug, 2.0),
            (BodyRoll, 1.0),
            (Walk, 1.0),
            (Squat, 0.5),
            (Turn, 0.5),
        ],
        [20.0, 8.0, 8.0, 25.0, 10.0],
        0.25,
        0.04,
        1.0,
    ),
    // Jazz
    voc(
        &[
            (Grapevine, 2.0),
            (KneeLift, 1.0),
            (FrontKick, 2.0),
            (SideKick, 1.0),
            (Turn, 2.0),
            (Sway, 2.0),
            (Point, 1.0),
            (ArmRaise, 2.0),
            (HandWave, 1.0),
            (Jump, 1.0),
            (Lunge, 1.0),
            (Walk, 1.0),
            (SideBend, 1.0),
            (Windmill, 1.0),
            (HeadTurn, 1.0),
        ],
        [8.0, 4.0, 0.0, 15.0, 15.0],
        0.4,
        0.05,
        1.0,
    ),
    // Breaking
    voc(
        &[
            (Toprock, 5.0),
            (Bounce, 2.0),
            (Punch, 2.0),
            (ArmSwing, 2.0),
            (Squat, 2.0),
            (Stomp, 1.0),
            (Turn, 1.0),
            (Twist, 1.0),
            (HeadNod, 2.0),
            (KneeLift, 1.0),
            (ShoulderShrug, 1.0),
            (SideKick, 1.0),
        ],
        [18.0, 8.0, 10.0, 35.0, 12.0],
        0.2,
        0.05,
        1.0,
    ),
    // House
    voc(
        &[
            (StepTouch, 3.0),
            (HeelDig, 3.0),
            (Bounce, 3.0),
            (Twist, 2.0),
            (Grapevine, 2.0),
            (ArmSwing, 2.0),
            (Windmill, 1.0),
            (ArmWave, 1.0),
            (HeadNod, 2.0),
            (Jump, 1.0),
            (Walk, 1.0),
            (KneeLift, 1.0),
            (ChestPop, 1.0),
        ],
        [15.0, 5.0, 5.0, 30.0, 10.0],
        0.1,
        0.02,
        0.95,
    ),
    // Krump
    voc(
        &[
            (Stomp, 4.0),
            (Punch, 3.0),
            (ChestPop, 3.0),
            (ArmPump, 2.0),
            (Squat, 2.0),
            (Lunge, 2.0),
            (HeadNod, 2.0),
            (Jump, 1.0),
            (RaiseRoof, 1.0),
            (TorsoTwist, 1.0),
        ],
        [25.0, 12.0, 12.0, 40.0, 15.0],
        0.15,
        0.08,
        1.0,
    ),
    // Urban
    voc(
        &[
            (Bounce, 2.0),
            (StepTouch, 2.0),
            (PopHit, 2.0),
            (ArmWave, 2.0),
            (BodyRoll, 2.0),
            (Point, 1.0),
            (Walk, 1.0),
            (Lunge, 1.0),
            (Squat, 1.0),
            (HeadTurn, 2.0),
            (Turn, 1.0),
            (Twist, 1.0),
            (Punch, 1.0),
        ],
        [18.0, 8.0, 6.0, 30.0, 10.0],
        0.3,
        0.07,
        1.0,
    ),
    // Street Jazz
    voc(
        &[
            (Grapevine, 2.0),
            (BodyRoll, 2.0),
            (HipCircle, 2.0),
            (Sway, 2.0),
            (ArmRaise, 2.0),
            (Point, 2.0),
            (Walk, 2.0),
            (Turn, 1.0),
            (SideBend, 1.0),
            (HandWave, 1.0),
            (HeadTilt, 1.0),
            (KneeLift, 1.0),
        ],
        [10.0, 5.0, 2.0, 20.0, 12.0],
        0.3,
        0.05,
        1.0,
    ),
    // Chinese classical
    voc(
        &[
            (Sweep, 5.0),
            (Walk, 2.0),
            (Sway, 3.0),
            (Lunge, 2.0),
            (Turn, 2.0),
            (SideBend, 2.0),
            (HeadTilt, 2.0),
            (ArmRaise, 1.0),
            (HandWave, 1.0),
            (Squat, 1.0),
            (Windmill, 1.0),
            (TorsoTwist, 1.0),
        ],
        [6.0, 2.0, -2.0, 15.0, 20.0],
        0.6,
        0.0,
        0.9,
    ),
    // Dai
    voc(
        &[
            (Peacock, 5.0),
            (Sway, 3.0),
            (StepInPlace, 3.0),
            (HeadTilt, 3.0),
            (HipCircle, 2.0),
            (Sweep, 2.0),
            (SideBend, 2.0),
            (Walk, 1.0),
            (Bounce, 1.0),
        ],
        [20.0, 4.0, 4.0, 40.0, 18.0],
        0.5,
        0.03,
        0.9,
    ),
    // Korean
    voc(
        &[
            (ShoulderShimmy, 4.0),
            (Sway, 3.0),
            (StepInPlace, 2.0),
            (Sweep, 2.0),
            (HandWave, 2.0),
            (Walk, 2.0),
            (Turn, 1.0),
            (Bounce, 2.0),
            (HeadTilt, 1.0),
            (ArmRaise, 1.0),
        ],
        [12.0, 3.0, 2.0, 25.0, 20.0],
        0.5,
        0.02,
        0.85,
    ),
    // Choreography
    voc(
        &[
            (Walk, 2.0),
            (Lunge, 2.0),
            (Turn, 2.0),
            (ArmRaise, 2.0),
            (Windmill, 2.0),
            (BodyRoll, 2.0),
            (Sweep, 1.0),
            (Jump, 1.0),
            (Squat, 1.0),
            (Point, 1.0),
            (Clap, 1.0),
            (StepTouch, 1.0),
            (SideBend, 1.0),
            (HeadTurn, 1.0),
            (Grapevine, 1.0),
        ],
        [10.0, 5.0, 3.0, 20.0, 12.0],
        0.35,
        0.04,
        1.0,
    ),
    // Kpop
    voc(
        &[
            (StepTouch, 3.0),
            (Point, 3.0),
            (Clap, 2.0),
            (ArmWave, 2.0),
            (HipCircle, 1.0),
            (Jump, 2.0),
            (KneeLift, 1.0),
            (HeadNod, 2.0),
            (HeadTilt, 1.0),
            (ShoulderShrug, 2.0),
            (Bounce, 2.0),
            (ArmPump, 1.0),
            (PopHit, 1.0),
            (Twist, 1.0),
            (Turn, 1.0),
            (SideKick, 1.0),
        ],
        [12.0, 5.0, 3.0, 25.0, 10.0],
        0.15,
        0.06,
        1.0,
    ),
    // Uighur
    voc(
        &[
            (ShoulderShimmy, 3.0),
            (Turn, 3.0),
            (HeadTilt, 3.0),
            (HandWave, 2.0),
            (Sweep, 2.0),
            (StepInPlace, 2.0),
            (Walk, 2.0),
            (ArmRaise, 2.0),
            (Peacock, 1.0),
            (Jump, 1.0),
        ],
        [8.0, 3.0, 0.0, 20.0, 25.0],
        0.45,
        0.02,
        0.9,
    ),
    // Miao
    voc(
        &[
            (Bounce, 3.0),
            (StepInPlace, 3.0),
            (Jump, 2.0),
            (Clap, 2.0),
            (KneeLift, 2.0),
            (ArmSwing, 2.0),
            (Walk, 2.0),
            (HeadNod, 1.0),
            (Sweep, 1.0),
            (StepTouch, 1.0),
        ],
        [15.0, 5.0, 4.0, 25.0, 12.0],
        0.3,
        0.03,
        1.0,
    ),
];

impl Vocabulary {
    /// The vocabulary of a genre id (out-of-range ids wrap, so any id gets one).
    pub fn of(genre: u8) -> &'static Vocabulary {
        &VOCABULARIES[usize::from(genre) % VOCABULARIES.len()]
    }

    /// The neutral posture: arms hanging, knees soft, stance and lean of the style.
    pub fn neutral(&self) -> Angles {
        use Joint::*;
        let mut a = Angles::zero();
        let k = self.knee_bend_deg;
        a.add_deg(LeftHip, -0.5 * k, 0.0, self.stance_deg);
        a.add_deg(RightHip, -0.5 * k, 0.0, -self.stance_deg);
        a.add_deg(LeftKnee, k, 0.0, 0.0);
        a.add_deg(RightKnee, k, 0.0, 0.0);
        // Feet stay under the hips: undo the stance abduction at the ankle.
        a.add_deg(LeftAnkle, 0.0, 0.0, -self.stance_deg);
        a.add_deg(RightAnkle, 0.0, 0.0, self.stance_deg);
        a.add_deg(Spine2, self.lean_deg, 0.0, 0.0);
        let hang = -78.0 + self.arm_lift_deg;
        a.add_deg(LeftShoulder, 0.0, 0.0, hang);
        a.add_deg(RightShoulder, 0.0, 0.0, -hang);
        a.add_deg(LeftElbow, 0.0, -self.elbow_deg, 0.0);
        a.add_deg(RightElbow, 0.0, self.elbow_deg, 0.0);
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn all_primitives_are_in_some_vocabulary() {
        let used: HashSet<Primitive> = VOCABULARIES
            .iter()
            .flat_map(|v| v.moves.iter().map(|m| m.0))
            .collect();
        for p in Primitive::ALL {
            assert!(used.contains(p), "{p:?} unused");
        }
    }

    #[test]
    fn every_vocabulary_has_legs_and_arms_moves() {
        use super::super::primitives::Part;
        for (g, v) in VOCABULARIES.iter().enumerate() {
            assert!(
                v.moves.iter().any(|m| m.0.parts().contains(&Part::Legs)),
                "genre {g}"
            );
            assert!(
                v.moves.iter().any(|m| m.0.parts().contains(&Part::Arms)),
                "genre {g}"
            );
        }
    }
}
