//! Root motion from the feet: keep the lowest foot on the floor and the stance foot still.
//!
//! Each frame the body is posed by forward kinematics with its root at the origin. The
//! root height is then set so the lowest foot joint (ankle or toe base) touches y = 0,
//! and the root slides horizontally so the stance foot's toe-base stays where it was on
//! the previous frame. The stance foot is the lower one, switched with 1 cm of
//! hysteresis so it does not flicker when both feet are down. Travel therefore comes
//! from the legs themselves: a leg that pushes back under a planted foot moves the body
//! forward. A weak pull toward the origin beyond [`CENTRE_RADIUS_M`] keeps a long clip
//! on its dance floor (it is the only source of stance-foot sliding).

use glam::{Mat3, Vec2, Vec3};
use retarget::fk::forward_kinematics;
use retarget::skeleton::{Joint, Skeleton, NUM_JOINTS};

/// Beyond this distance from the origin the root is pulled gently back.
pub const CENTRE_RADIUS_M: f32 = 1.5;
/// Fraction of the excess distance removed per frame by the pull.
const PULL_PER_FRAME: f32 = 0.01;
/// A foot must be this much lower than the stance foot to take over.
const STANCE_HYSTERESIS_M: f32 = 0.01;

/// The joints that may touch the floor.
pub const FOOT_JOINTS: [Joint; 4] = [
    Joint::LeftAnkle,
    Joint::RightAnkle,
    Joint::LeftFoot,
    Joint::RightFoot,
];

/// Per-clip state of the root solver.
#[derive(Clone, Debug, Default)]
pub struct GroundSolver {
    /// `false` = left foot is the stance foot.
    right_stance: bool,
    /// World (x, z) of the stance toe-base on the previous frame.
    anchor: Option<Vec2>,
    /// Root (x, z).
    root_xz: Vec2,
}

impl GroundSolver {
    /// A solver with the root at the origin.
    pub fn new() -> GroundSolver {
        GroundSolver::default()
    }

    /// The root translation for this frame's local rotations.
    pub fn solve(&mut self, skel: &Skeleton, local: &[Mat3; NUM_JOINTS]) -> Vec3 {
        let fk = forward_kinematics(skel, Vec3::ZERO, local);
        let p = &fk.positions;
        let min_y = FOOT_JOINTS
            .iter()
            .map(|j| p[j.index()].y)
            .fold(f32::INFINITY, f32::min);
        let left_h = p[Joint::LeftAnkle.index()]
            .y
            .min(p[Joint::LeftFoot.index()].y);
        let right_h = p[Joint::RightAnkle.index()]
            .y
            .min(p[Joint::RightFoot.index()].y);
        let was_right = self.right_stance;
        if self.right_stance && left_h < right_h - STANCE_HYSTERESIS_M {
            self.right_stance = false;
        } else if !self.right_stance && right_h < left_h - STANCE_HYSTERESIS_M {
            self.right_stance = true;
        }
        let toe = if self.right_stance {
            Joint::RightFoot
        } else {
            Joint::LeftFoot
        };
        let rel = Vec2::new(p[toe.index()].x, p[toe.index()].z);
        match self.anchor {
            Some(a) if was_right == self.right_stance => self.root_xz = a - rel,
            _ => {}
        }
        let r = self.root_xz.length();
        if r > CENTRE_RADIUS_M {
            self.root_xz *= 1.0 - PULL_PER_FRAME * (r - CENTRE_RADIUS_M) / r;
        }
        self.anchor = Some(self.root_xz + rel);
        Vec3::new(self.root_xz.x, -min_y, self.root_xz.y)
    }
}
