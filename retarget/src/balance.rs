//! Balance for standing rigs: every commanded pose keeps the support soles flat on the
//! floor and the centre of mass (COM) and the zero-moment point (ZMP) inside the support
//! polygon with a margin.
//!
//! After Nakaoka et al., "Learning from Observation Paradigm: Leg Task Models for
//! Enabling a Biped Humanoid Robot to Imitate Human Dances" (IJRR 2007): the legs are
//! given tasks (feet flat on the floor, where the dance put them), and a balance
//! compensation moves the waist over the feet. Here, per frame:
//!
//! 0. **Leg amplitude.** The legs dance [`BalanceConfig::leg_amplitude`] of the dance's
//!    leg motion (their departure from the rest pose); the arms and head all of it.
//! 1. **Frame.** The trunk (base link) is held upright: the rig has no waist joint, so
//!    the world is the base frame (Y up) and the floor is horizontal in it. The floor's
//!    height is the lowest sole centre of the commanded pose.
//! 2. **Support.** A sole whose flat height (under its ankle point) is within
//!    [`BalanceConfig::support_enter_m`] of the floor carries weight (within
//!    [`BalanceConfig::support_exit_m`] once it did: hysteresis, so a foot grazing the
//!    band does not flicker). Weight first, then the step: a foot the dance lifts leaves
//!    the floor only once the COM is already [`BalanceConfig::margin_m`] inside the
//!    soles that stay; until then it is held on the floor. Lifted feet keep the dance's
//!    angles.
//! 3. **Leg task.** Each support foot gets a target pose: flat (its yaw kept), its sole
//!    on the floor, its horizontal position the dance's — except that two feet down keep
//!    the stance they stand in (the rest pose's, or the one the last step landed in):
//!    friction forbids them sliding apart, so only their midpoint and mean yaw follow
//!    the dance (the trunk moving over them). A damped least-squares
//!    inverse kinematics on the leg's own joints (hip, knee, ankle; 6-D foot pose) reaches
//!    it within the joint limits. A flat foot already on the floor is left where it is.
//! 4. **COM, ZMP, capture point.** The COM comes from the body model
//!    ([`BodyModel::com_world`]); the ZMP from the cart-table model,
//!    `zmp = c − (c_y − floor) · a / (g + a_y)`, with the COM's acceleration `a` the
//!    backward second difference over this frame and the two commanded before (in a frame
//!    fixed to the support feet); the capture point `ξ = c + ċ/ω`, `ω = √(g/h)`. All
//!    three must lie [`BalanceConfig::margin_m`] inside the support polygon (the convex
//!    hull of the support soles). The earlier frames are commanded already, so the ZMP
//!    and ξ are affine in this frame's COM: the COM target nearest the dance's is a
//!    two-variable quadratic programme over the polygon's half-planes, reached by moving
//!    the trunk over the feet (the support feet's targets move the other way and the leg
//!    IK runs again, up to six rounds, to 0.02 mm: the ZMP moves ~20× any COM error).
//!    When the full margin is infeasible (the dance has to be pulled back), the ZMP may
//!    come nearer the edge first; then the largest common margin is taken. The trunk
//!    shift is at most [`MAX_SHIFT_M`].
//! 5. **Pre-load.** The support legs' joints are commanded past the plan by the sag
//!    their position loops will have under the pose's static load (see
//!    [`BalanceConfig::sag_compensation`]), so the legs end where the plan put them.
//! 6. **Safe stand.** When the soles cannot be made flat (joint limits), the COM ends
//!    outside the polygon, or the ZMP more than [`BalanceConfig::zmp_give_up_m`] outside
//!    it, the report says [`BalanceReport::safe_stand`]: the caller must take the rig to
//!    its stand pose.
//!
//! Mounted rigs: [`Balance::apply`] does nothing and reports `active = false`.
//! Allocation-free after [`Balance::new`].

// The legs, their targets and support flags are parallel fixed-size arrays, and the
// small dense solves index rows and columns: index loops read as the maths does.
#![allow(clippy::needless_range_loop)]

use crate::body::{Actuator, BodyModel, Sole, Support, POSITION_P_GAIN};
use crate::mapping::RigKinematics;
use crate::rig::Rig;
use crate::rig_error::RigError;
use glam::{Mat3, Quat, Vec2, Vec3};

/// Gravity (m/s²).
pub const GRAVITY_M_S2: f32 = 9.81;

/// Previous frames the acceleration estimate uses (a backward second difference over
/// this frame and the two before).
const HISTORY: usize = 2;

/// Most support soles (and so polygon corners: 4 each) the stage handles.
const MAX_SOLES: usize = 2;
/// Most support-polygon corners (4 a sole).
pub const MAX_CORNERS: usize = 4 * MAX_SOLES;

/// Most joints a leg chain may have.
const MAX_LEG_JOINTS: usize = 8;

/// Leg IK iterations per target.
const IK_ITERATIONS: usize = 10;

/// Rounds of trunk shift + leg IK to bring the COM to its target.
const COM_ROUNDS: usize = 6;

/// The largest shift of the trunk over the feet balance makes (m): beyond it the pose is
/// the dance's no longer, and the legs' reach ends.
pub const MAX_SHIFT_M: f32 = 0.05;

/// The COM is at its target within this (m). Tight: the ZMP moves by
/// `h / (g dt²)` ≈ 20 times any COM error.
const COM_TOLERANCE_M: f32 = 2e-5;

/// The COM target aims this much further inside than the required margin, so the
/// residual of the IK does not eat the margin (m).
const PLAN_SLACK_M: f32 = 0.003;

/// Settings of the balance stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalanceConfig {
    /// Frames per second of the commanded poses (for the accelerations).
    pub fps: f32,
    /// Required distance of the COM and the ZMP inside the support polygon's edge (m).
    /// Default 2 cm, twice the floor: the plan assumes servos that follow it
    /// exactly, and real ones sag and lag (under `--bus physics` humanoid20 fell once in
    /// four 60-s shows at 1 cm, in none at 2 cm; see the decision record
    /// `2026-12-17-standing-under-physics.md`).
    pub margin_m: f32,
    /// A stepping sole whose centre comes this close to the floor starts to carry weight (m).
    pub support_enter_m: f32,
    /// A support sole higher than this above the floor is lifted (stepping) (m).
    pub support_exit_m: f32,
    /// A support sole tilted more than this after correction: balance is lost (degrees).
    pub max_tilt_deg: f32,
    /// The ZMP this far outside the polygon after correction: balance is lost (m).
    pub zmp_give_up_m: f32,
    /// Pre-load the support legs against their servos' sag: each leg joint is commanded
    /// past its planned angle by the deflection its position loop (at
    /// [`crate::body::POSITION_P_GAIN`]) will have under the pose's static load, so the
    /// legs end where the plan put them. Without it humanoid20's knees sit 2–3° deeper
    /// than planned in a crouch, its centre of mass ~1 cm behind, and it tipped over
    /// backwards in 10 of 24 real songs under `--bus physics`.
    pub sag_compensation: bool,
    /// The fraction of the dance's leg motion (each leg joint's departure from the rest
    /// pose) a standing rig dances, before balance: 1 all of it. A plan that rides its
    /// ZMP margin for half a second tips the real rig over the sole's edge (the servos
    /// lag and sag; the plan is a model), and the legs are what carry the COM there. Half
    /// the legs' motion halves their part of the COM's excursions and accelerations; the
    /// arms and head keep the whole dance, and its accents with them. Default 0.5: under
    /// `--bus physics` the lead candidate fell on 3 of 19 real songs at 1 and on 1 at 0.5
    /// (after the music), the servos as often on the beat
    /// (`docs/decisions/2026-12-25-half-the-legs.md`).
    pub leg_amplitude: f32,
}

impl Default for BalanceConfig {
    fn default() -> Self {
        BalanceConfig {
            fps: 30.0,
            margin_m: 0.02,
            support_enter_m: 0.008,
            support_exit_m: 0.015,
            max_tilt_deg: 2.0,
            zmp_give_up_m: 0.03,
            sag_compensation: true,
            leg_amplitude: 0.5,
        }
    }
}

/// What [`Balance::apply`] found and did for one pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BalanceReport {
    /// Whether the rig stands (a mounted rig's report is all defaults).
    pub active: bool,
    /// `min(com_margin_m, zmp_margin_m)` after correction (m; negative = outside).
    pub margin_m: f32,
    /// Signed distance of the COM's floor projection inside the polygon's edges (m).
    pub com_margin_m: f32,
    /// Signed distance of the ZMP inside the polygon's edges (m).
    pub zmp_margin_m: f32,
    /// The margin the dance's own pose had, its soles made flat but the COM not moved.
    pub margin_before_m: f32,
    /// Whether the pose was changed (soles made flat or put on the floor, or the COM moved).
    pub intervened: bool,
    /// Whether the COM had to be moved (beyond flattening the soles).
    pub com_shifted: bool,
    /// Mean absolute change of the leg joints (degrees).
    pub leg_deg_moved: f32,
    /// Largest tilt of a support sole from flat after correction (degrees).
    pub sole_tilt_deg: f32,
    /// Largest height of a support sole's centre above the floor after correction (m).
    pub sole_height_m: f32,
    /// Bit `k` set: sole `k` carries weight.
    pub support_mask: u8,
    /// Balance cannot be kept: the caller must go to the safe stand pose.
    pub safe_stand: bool,
}

/// Two planted feet relative to each other: while both carry weight they cannot move
/// apart, together or round each other (friction holds them), so every double-support
/// pose keeps the stance they landed in; the trunk moves over them. In the pair's own
/// frame (origin midway between the foot links, turned by their mean yaw) the first foot
/// sits at `half`, the second at `−half`, yawed by `±half_yaw` from the mean.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Stance {
    half: Vec2,
    half_yaw: f32,
}

impl Stance {
    /// The stance of two foot targets (foot link origins and yaws).
    fn of(p: [Vec3; 2], yaw: [f32; 2]) -> Stance {
        let (c, m) = pair_frame(p, yaw);
        let d = Mat3::from_rotation_y(m).transpose() * (p[0] - c);
        Stance {
            half: Vec2::new(d.x, d.z),
            half_yaw: wrap_pi(yaw[0] - m),
        }
    }

    /// The two feet placed in this stance nearest to `p`, `yaw` (their midpoint and mean
    /// yaw kept; heights kept).
    fn place(&self, p: [Vec3; 2], yaw: [f32; 2]) -> ([Vec3; 2], [f32; 2]) {
        let (c, m) = pair_frame(p, yaw);
        let d = Mat3::from_rotation_y(m) * Vec3::new(self.half.x, 0.0, self.half.y);
        (
            [
                Vec3::new(c.x + d.x, p[0].y, c.z + d.z),
                Vec3::new(c.x - d.x, p[1].y, c.z - d.z),
            ],
            [m + self.half_yaw, m - self.half_yaw],
        )
    }
}

/// Midpoint and mean yaw of two feet.
fn pair_frame(p: [Vec3; 2], yaw: [f32; 2]) -> (Vec3, f32) {
    let c = 0.5 * (p[0] + p[1]);
    (c, yaw[0] + 0.5 * wrap_pi(yaw[1] - yaw[0]))
}

/// An angle wrapped into (−π, π].
fn wrap_pi(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let mut x = a % t;
    if x > std::f32::consts::PI {
        x -= t;
    } else if x <= -std::f32::consts::PI {
        x += t;
    }
    x
}

/// Yaw of a foot frame: the heading of its +Z axis about the vertical (0 for a foot
/// pointing straight up or down).
fn yaw_of(r: Mat3) -> f32 {
    crate::rotation::heading_rad(&r).unwrap_or(0.0)
}

/// One leg: its sole and the joints from the trunk down to the foot.
#[derive(Debug, Clone)]
struct Leg {
    sole: Sole,
    joints: Vec<usize>,
}

/// The servos between the trunk and link `link` (a sole's), trunk first: at most `max`
/// of them (a longer chain is cut off at its `max` servos nearest the link).
pub(crate) fn leg_chain(body: &BodyModel, link: usize, max: usize) -> Vec<usize> {
    let mut joints = Vec::new();
    let mut cur = Some(link);
    while let Some(l) = cur {
        if l == 0 || joints.len() >= max {
            break;
        }
        joints.push(l - 1);
        cur = body.links.get(l).and_then(|b| b.parent);
    }
    joints.reverse();
    joints
}

/// A half-plane `n · s ≥ b` over the 2-D COM shift `s` (x, z).
#[derive(Debug, Clone, Copy, Default)]
struct HalfPlane {
    n: Vec2,
    b: f32,
}

/// The balance stage for one rig (see the module docs).
#[derive(Debug, Clone)]
pub struct Balance {
    cfg: BalanceConfig,
    standing: bool,
    kin: RigKinematics,
    body: BodyModel,
    legs: Vec<Leg>,
    leg_joint_count: usize,
    axes: Vec<Vec3>,
    min_deg: Vec<f32>,
    max_deg: Vec<f32>,
    /// Each servo's position-loop stiffness (N·m/rad; 0: unknown, not compensated).
    stiffness: Vec<f32>,
    // State.
    supporting: [bool; MAX_SOLES],
    history: [Vec3; HISTORY],
    history_len: usize,
    /// The last frame's trunk shift over the support feet (x, z), m: the next frame's
    /// first guess.
    shift: Vec2,
    /// Where the feet stand relative to each other while both are down (see [`Stance`]).
    stance: Option<Stance>,
    /// The stance of the rest pose: the rig stands so when the show starts and ends.
    rest_stance: Option<Stance>,
    /// The rest pose (servo order, inside the limits): what the legs' motion is taken
    /// relative to ([`BalanceConfig::leg_amplitude`]).
    rest: Vec<f32>,
    // Buffers.
    rot: Vec<Mat3>,
    pos: Vec<Vec3>,
    input: Vec<f32>,
}

/// What one evaluation of the current pose gives.
#[derive(Debug, Clone, Copy, Default)]
struct Eval {
    /// COM relative to the anchor (x, height above floor, z).
    com_rel: Vec3,
    com_margin: f32,
    zmp_margin: f32,
    hull: [Vec2; MAX_CORNERS],
    hull_len: usize,
    accel: Vec3,
}

impl Balance {
    /// The stage for `rig`. A standing rig needs a body model with soles; a mounted rig
    /// gets a stage that does nothing.
    pub fn new(rig: &Rig, cfg: BalanceConfig) -> Result<Balance, RigError> {
        let n = rig.servos.len();
        let standing = rig.support == Support::Standing;
        let body = if standing {
            rig.require_body()?.clone()
        } else {
            rig.body.clone().unwrap_or_default()
        };
        let mut legs = Vec::new();
        if standing {
            if body.soles.is_empty() || body.soles.len() > MAX_SOLES {
                return Err(RigError::field(
                    &rig.source,
                    "sole",
                    format!(
                        "a standing rig needs 1 to {MAX_SOLES} soles, got {}",
                        body.soles.len()
                    ),
                ));
            }
            for s in &body.soles {
                let joints = leg_chain(&body, s.link, MAX_LEG_JOINTS + 1);
                if joints.len() < 3 || joints.len() > MAX_LEG_JOINTS {
                    return Err(RigError::field(
                        &rig.source,
                        "sole",
                        format!(
                            "the leg of sole on link \"{}\" has {} joints (balance needs 3 to {MAX_LEG_JOINTS})",
                            body.links[s.link].name,
                            joints.len()
                        ),
                    ));
                }
                legs.push(Leg { sole: *s, joints });
            }
        }
        let n_links = body.links.len().max(n + 1);
        let leg_joint_count = legs.iter().map(|l| l.joints.len()).sum();
        let stiffness = (0..n)
            .map(|i| {
                body.links
                    .get(BodyModel::link_of_servo(i))
                    .and_then(|l| l.actuator)
                    .map_or(0.0, |a| a.stiffness_nm_per_rad(POSITION_P_GAIN))
            })
            .collect();
        let mut me = Balance {
            cfg,
            standing,
            kin: RigKinematics::new(rig),
            body,
            legs,
            leg_joint_count,
            axes: rig.joint_axes(),
            min_deg: rig.servos.iter().map(|s| s.min_deg).collect(),
            max_deg: rig.servos.iter().map(|s| s.max_deg).collect(),
            stiffness,
            supporting: [true; MAX_SOLES],
            history: [Vec3::ZERO; HISTORY],
            history_len: 0,
            shift: Vec2::ZERO,
            stance: None,
            rest_stance: None,
            rest: rig.rest_pose_in_limits_deg(),
            rot: vec![Mat3::IDENTITY; n_links],
            pos: vec![Vec3::ZERO; n_links],
            input: vec![0.0; n],
        };
        if me.legs.len() == 2 {
            let rest = me.rest.clone();
            me.fk(&rest);
            let (a, b) = (me.legs[0].sole.link, me.legs[1].sole.link);
            me.rest_stance = Some(Stance::of(
                [me.pos[a], me.pos[b]],
                [yaw_of(me.rot[a]), yaw_of(me.rot[b])],
            ));
            me.stance = me.rest_stance;
        }
        Ok(me)
    }

    /// Whether the stage acts (the rig stands).
    pub fn is_active(&self) -> bool {
        self.standing
    }

    /// The servos of the legs (every joint between the trunk and a sole).
    pub fn leg_servos(&self) -> impl Iterator<Item = usize> + '_ {
        self.legs.iter().flat_map(|l| l.joints.iter().copied())
    }

    /// Forget the motion history (accelerations start from rest) and the support state.
    pub fn reset(&mut self) {
        self.history_len = 0;
        self.supporting = [true; MAX_SOLES];
        self.shift = Vec2::ZERO;
        self.stance = self.rest_stance;
    }

    /// Balances `angles_deg` (servo order, degrees, inside the limits) in place; see the
    /// module docs. Real-time path: no allocation.
    pub fn apply(&mut self, angles_deg: &mut [f32]) -> BalanceReport {
        if !self.standing || angles_deg.len() < self.input.len() {
            return BalanceReport::default();
        }
        let n = self.input.len();
        let keep = self.cfg.leg_amplitude.clamp(0.0, 1.0);
        if keep < 1.0 {
            for leg in &self.legs {
                for &j in &leg.joints {
                    angles_deg[j] = self.rest[j] + keep * (angles_deg[j] - self.rest[j]);
                }
            }
        }
        self.input.copy_from_slice(&angles_deg[..n]);
        self.fk(angles_deg);
        // Floor and support.
        let mut heights = [0.0f32; MAX_SOLES];
        let mut floor = f32::INFINITY;
        for (k, leg) in self.legs.iter().enumerate() {
            let l = leg.sole.link;
            // The sole's height once flat: under the ankle point, whatever the tilt, so
            // flattening turns the foot about the ankle without lengthening the leg.
            heights[k] = (self.pos[l] + self.rot[l] * leg.sole.ankle).y - leg.sole.below_m;
            floor = floor.min(heights[k]);
        }
        let prev_support = self.supporting;
        for k in 0..self.legs.len() {
            let band = if self.supporting[k] {
                self.cfg.support_exit_m
            } else {
                self.cfg.support_enter_m
            };
            self.supporting[k] = heights[k] - floor <= band;
        }
        // Weight first, then the step: a foot may leave the floor only when the COM is
        // already over the feet that stay (else it stays down and carries weight).
        if self.supporting != prev_support
            && (0..self.legs.len()).any(|k| prev_support[k] && !self.supporting[k])
        {
            let c = self.body.com_world(&self.rot, &self.pos);
            let (hull, len) = self.support_hull(&self.supporting);
            if polygon_margin(&hull[..len], Vec2::new(c.x, c.z)) < self.cfg.margin_m {
                for k in 0..self.legs.len() {
                    self.supporting[k] |= prev_support[k];
                }
            }
        }
        // Support feet's targets: the dance's horizontal position and yaw, flat, on the floor.
        let mut targets = [(Vec3::ZERO, Mat3::IDENTITY); MAX_SOLES];
        let mut yaws = [0.0f32; MAX_SOLES];
        for (k, leg) in self.legs.iter().enumerate() {
            let l = leg.sole.link;
            yaws[k] = yaw_of(self.rot[l]);
            let mut p = self.pos[l];
            p.y = floor + leg.sole.below_m - leg.sole.ankle.y;
            targets[k] = (p, Mat3::from_rotation_y(yaws[k]));
        }
        // Both feet down: they keep the stance they stand in (the rest pose's, or the one
        // the last step landed in); the dance's midpoint and mean yaw move the trunk.
        if self.legs.len() == 2 && self.supporting[0] && self.supporting[1] {
            let p = [targets[0].0, targets[1].0];
            let y = [yaws[0], yaws[1]];
            let landed = !(prev_support[0] && prev_support[1]);
            let stance = match self.stance {
                Some(st) if !landed => st,
                _ => Stance::of(p, y),
            };
            self.stance = Some(stance);
            let (p, y) = stance.place(p, y);
            for k in 0..2 {
                targets[k] = (p[k], Mat3::from_rotation_y(y[k]));
            }
        }
        // A support change: re-express the history relative to the new anchor.
        if prev_support != self.supporting && self.history_len > 0 {
            let old = self.anchor_of(&prev_support);
            let new = self.anchor_of(&self.supporting);
            let d = old - new;
            for h in self.history.iter_mut() {
                h.x += d.x;
                h.z += d.y;
            }
        }
        // Round 0: the dance's pose with its soles made flat.
        for k in 0..self.legs.len() {
            if self.supporting[k] {
                let (p, r) = targets[k];
                self.solve_leg(k, p, r, angles_deg);
            }
        }
        self.fk(angles_deg);
        let mut eval = self.evaluate(floor);
        let margin_before = eval.com_margin.min(eval.zmp_margin);
        let dance_com = Vec2::new(eval.com_rel.x, eval.com_rel.z);
        let goal = self.com_target(&eval, self.cfg.margin_m + PLAN_SLACK_M);
        let mut shift = Vec2::ZERO;
        if (goal - dance_com).length() > COM_TOLERANCE_M {
            // Move the trunk over the feet until the COM is at its target.
            shift = (goal - dance_com).clamp_length_max(MAX_SHIFT_M);
            for _ in 0..COM_ROUNDS {
                for k in 0..self.legs.len() {
                    if self.supporting[k] {
                        let (p, r) = targets[k];
                        let p = p - Vec3::new(shift.x, 0.0, shift.y);
                        self.solve_leg(k, p, r, angles_deg);
                    }
                }
                self.fk(angles_deg);
                eval = self.evaluate(floor);
                let err = goal - Vec2::new(eval.com_rel.x, eval.com_rel.z);
                if err.length() < COM_TOLERANCE_M {
                    break;
                }
                shift = (shift + err).clamp_length_max(MAX_SHIFT_M);
            }
        }
        self.shift = shift;
        // Push the history (oldest first).
        if self.history_len == 0 {
            self.history = [eval.com_rel; HISTORY];
            self.history_len = HISTORY;
        } else {
            self.history.rotate_left(1);
            self.history[HISTORY - 1] = eval.com_rel;
        }
        // Report.
        let mut tilt: f32 = 0.0;
        let mut height: f32 = 0.0;
        for (k, leg) in self.legs.iter().enumerate() {
            if !self.supporting[k] {
                continue;
            }
            let l = leg.sole.link;
            let up = (self.rot[l] * Vec3::Y).y.clamp(-1.0, 1.0);
            tilt = tilt.max(up.acos().to_degrees());
            let h = (self.pos[l] + self.rot[l] * leg.sole.center()).y - floor;
            height = height.max(h.abs());
        }
        let mut moved = 0.0;
        let mut intervened = false;
        for leg in &self.legs {
            for &j in &leg.joints {
                let d = (angles_deg[j] - self.input[j]).abs();
                moved += d;
                intervened |= d > 1e-4;
            }
        }
        if self.cfg.sag_compensation {
            self.preload_legs(floor, angles_deg);
        }
        let margin_m = eval.com_margin.min(eval.zmp_margin);
        let safe_stand = tilt > self.cfg.max_tilt_deg
            || eval.com_margin < 0.0
            || eval.zmp_margin < -self.cfg.zmp_give_up_m
            || !margin_m.is_finite();
        let mut mask = 0u8;
        for (k, s) in self.supporting.iter().enumerate().take(self.legs.len()) {
            if *s {
                mask |= 1 << k;
            }
        }
        BalanceReport {
            active: true,
            margin_m,
            com_margin_m: eval.com_margin,
            zmp_margin_m: eval.zmp_margin,
            margin_before_m: margin_before,
            intervened,
            com_shifted: shift != Vec2::ZERO,
            leg_deg_moved: moved / self.leg_joint_count.max(1) as f32,
            sole_tilt_deg: tilt,
            sole_height_m: height,
            support_mask: mask,
            safe_stand,
        }
    }

    /// Commands each support leg's joints past the planned pose by the sag their position
    /// loops will have under its static load (the link buffers hold the planned pose).
    ///
    /// The load: the body's weight on the floor, split between two support feet by
    /// where the COM lies between them, each foot's share pushing up under the COM's
    /// forward position (its centre of pressure) at the foot's own width; less the weight
    /// of the leg's links below the joint. A joint loaded with torque `τ` about its axis
    /// settles at `goal + τ / K`, so the goal is the plan minus `τ / K` (at most the
    /// loop's saturation angle; inside the limits).
    fn preload_legs(&self, floor: f32, angles_deg: &mut [f32]) {
        let c = self.body.com_world(&self.rot, &self.pos);
        let weight = self.body.total_mass_kg() * GRAVITY_M_S2;
        let centre = |k: usize| {
            let s = &self.legs[k].sole;
            self.pos[s.link] + self.rot[s.link] * s.center()
        };
        let mut share = [0.0f32; MAX_SOLES];
        let down: usize = self
            .supporting
            .iter()
            .take(self.legs.len())
            .filter(|s| **s)
            .count();
        if down == 2 && self.legs.len() == 2 {
            let (a, b) = (centre(0), centre(1));
            let ab = Vec2::new(b.x - a.x, b.z - a.z);
            let t = (Vec2::new(c.x - a.x, c.z - a.z).dot(ab) / ab.length_squared().max(1e-9))
                .clamp(0.0, 1.0);
            share = [1.0 - t, t];
        } else if down == 1 {
            for (k, s) in share.iter_mut().enumerate().take(self.legs.len()) {
                *s = if self.supporting[k] { 1.0 } else { 0.0 };
            }
        } else {
            return;
        }
        let sat_deg = Actuator::saturation_rad(POSITION_P_GAIN).to_degrees();
        for (k, leg) in self.legs.iter().enumerate() {
            if share[k] <= 0.0 {
                continue;
            }
            let foot = centre(k);
            let cop = Vec3::new(foot.x, floor, c.z);
            let push = Vec3::new(0.0, share[k] * weight, 0.0);
            for (m, &j) in leg.joints.iter().enumerate() {
                let kj = self.stiffness[j];
                if kj <= 0.0 {
                    continue;
                }
                let link = BodyModel::link_of_servo(j);
                let o = self.pos[link];
                let axis = self.rot[link] * self.axes[j];
                let mut tau = axis.dot((cop - o).cross(push));
                for &below in &leg.joints[m..] {
                    let l = BodyModel::link_of_servo(below);
                    let bl = &self.body.links[l];
                    let cl = self.pos[l] + self.rot[l] * bl.com;
                    let g = Vec3::new(0.0, -bl.mass_kg * GRAVITY_M_S2, 0.0);
                    tau += axis.dot((cl - o).cross(g));
                }
                let sag_deg = (tau / kj).to_degrees().clamp(-sat_deg, sat_deg);
                angles_deg[j] = (angles_deg[j] - sag_deg).clamp(self.min_deg[j], self.max_deg[j]);
            }
        }
    }

    /// Link poses at `angles_deg` into the buffers (base upright at the origin).
    fn fk(&mut self, angles_deg: &[f32]) {
        self.body.link_poses(
            &self.kin,
            Mat3::IDENTITY,
            Vec3::ZERO,
            angles_deg,
            &mut self.rot,
            &mut self.pos,
        );
    }

    /// Mean horizontal position of the centres of the soles in `set` (current poses).
    fn anchor_of(&self, set: &[bool; MAX_SOLES]) -> Vec2 {
        let mut sum = Vec2::ZERO;
        let mut k = 0.0;
        for (i, leg) in self.legs.iter().enumerate() {
            if set[i] {
                let l = leg.sole.link;
                let c = self.pos[l] + self.rot[l] * leg.sole.center();
                sum += Vec2::new(c.x, c.z);
                k += 1.0;
            }
        }
        if k > 0.0 {
            sum / k
        } else {
            Vec2::ZERO
        }
    }

    /// The convex hull (world x, z) of the soles in `set` at the current link poses.
    fn support_hull(&self, set: &[bool; MAX_SOLES]) -> ([Vec2; MAX_CORNERS], usize) {
        let mut pts = [Vec2::ZERO; MAX_CORNERS];
        let mut m = 0;
        for (k, leg) in self.legs.iter().enumerate() {
            if set[k] {
                let l = leg.sole.link;
                for c in leg.sole.corners() {
                    // Flat: the corner under the ankle point, the foot's yaw kept.
                    let w = self.pos[l] + self.rot[l] * c;
                    pts[m] = Vec2::new(w.x, w.z);
                    m += 1;
                }
            }
        }
        convex_hull(&pts[..m])
    }

    /// COM, ZMP, polygon and margins at the current link poses.
    fn evaluate(&self, floor: f32) -> Eval {
        let mut pts = [Vec2::ZERO; MAX_CORNERS];
        let mut m = 0;
        for (k, leg) in self.legs.iter().enumerate() {
            if !self.supporting[k] {
                continue;
            }
            let l = leg.sole.link;
            for c in leg.sole.corners() {
                let w = self.pos[l] + self.rot[l] * c;
                pts[m] = Vec2::new(w.x, w.z);
                m += 1;
            }
        }
        let anchor = self.anchor_of(&self.supporting);
        for p in pts.iter_mut().take(m) {
            *p -= anchor;
        }
        let (hull, hull_len) = convex_hull(&pts[..m]);
        let c = self.body.com_world(&self.rot, &self.pos);
        let com_rel = Vec3::new(c.x - anchor.x, c.y - floor, c.z - anchor.y);
        let accel = self.accel_with(com_rel);
        let zmp = zmp_of(com_rel, accel);
        Eval {
            com_rel,
            com_margin: polygon_margin(&hull[..hull_len], Vec2::new(com_rel.x, com_rel.z)),
            zmp_margin: polygon_margin(&hull[..hull_len], zmp),
            hull,
            hull_len,
            accel,
        }
    }

    /// The COM's acceleration with `c` as the newest sample (m/s²): the backward second
    /// difference over the last three frames.
    fn accel_with(&self, c: Vec3) -> Vec3 {
        if self.history_len == 0 {
            return Vec3::ZERO;
        }
        let dt = 1.0 / self.cfg.fps;
        (c - 2.0 * self.history[HISTORY - 1] + self.history[HISTORY - 2]) / (dt * dt)
    }

    /// The COM position (x, z, relative to the anchor) nearest the dance's `e.com_rel`
    /// with the COM, the ZMP and the capture point (divergent component of motion,
    /// `ξ = c + ċ/ω`, ω = √(g/h)) all `margin` inside the support polygon. The ZMP and
    /// the capture point are affine in this frame's COM (the earlier frames are
    /// commanded already), so this is a two-variable quadratic programme over
    /// half-planes. Keeping the capture point inside keeps the COM stoppable inside: the
    /// ZMP can follow it. When the full margin is infeasible (the COM must be brought
    /// back), the ZMP may use the whole polygon; when that is too, the point nearest the
    /// dance with the largest common margin of the three (a small linear programme).
    /// Before any motion, the COM alone (static balance).
    fn com_target(&self, e: &Eval, margin: f32) -> Vec2 {
        let dt = 1.0 / self.cfg.fps;
        let cd = Vec2::new(e.com_rel.x, e.com_rel.z);
        let hull = &e.hull[..e.hull_len];
        if hull.len() < 3 {
            return cd;
        }
        let h = e.com_rel.y.max(0.01);
        let g = (GRAVITY_M_S2 + e.accel.y).max(0.1 * GRAVITY_M_S2);
        let kappa = h / (g * dt * dt);
        let beta = 1.0 / ((GRAVITY_M_S2 / h).sqrt() * dt);
        let xz = |v: Vec3| Vec2::new(v.x, v.z);
        // Before any frame the rig is taken to be at rest where the dance starts.
        let (c1, c2) = if self.history_len == 0 {
            (cd, cd)
        } else {
            (xz(self.history[HISTORY - 1]), xz(self.history[HISTORY - 2]))
        };
        // Each point is `gain · c + offset` for this frame's COM c = cd + s.
        let points = [
            (1.0, Vec2::ZERO),
            (1.0 - kappa, kappa * (2.0 * c1 - c2)),
            (1.0 + beta, -beta * c1),
        ];
        let mut planes = [HalfPlane::default(); 3 * MAX_CORNERS];
        // `m` for the COM and the capture point, `m_zmp` for the ZMP.
        let build2 =
            |m: f32, m_zmp: f32, which: usize, planes: &mut [HalfPlane; 3 * MAX_CORNERS]| {
                let mut k = 0;
                for i in 0..hull.len() {
                    let (v, w) = (hull[i], hull[(i + 1) % hull.len()]);
                    let d = w - v;
                    let nrm = Vec2::new(-d.y, d.x).normalize_or_zero();
                    for (p, &(gain, off)) in points[..which].iter().enumerate() {
                        let mp = if p == 1 { m_zmp } else { m };
                        // n·(gain (cd + s) + off) ≥ n·v + m
                        planes[k] = HalfPlane {
                            n: nrm * gain,
                            b: nrm.dot(v) + mp - nrm.dot(cd * gain + off),
                        };
                        k += 1;
                    }
                }
                k
            };
        let build = |m: f32, which: usize, planes: &mut [HalfPlane; 3 * MAX_CORNERS]| {
            build2(m, m, which, planes)
        };
        if self.history_len == 0 {
            // No motion yet: static balance (the COM alone).
            let k = build(margin, 1, &mut planes);
            return cd + min_norm_feasible(&planes[..k]).unwrap_or(Vec2::ZERO);
        }
        let k = build(margin, 3, &mut planes);
        if let Some(s) = min_norm_feasible(&planes[..k]) {
            return cd + s;
        }
        // Recovering: the ZMP may come nearer the edge (the whole polygon at the last) to
        // bring the COM back inside.
        for f in [0.9, 0.8, 0.6, 0.4, 0.2, 0.0] {
            let k = build2(margin, f * margin, 3, &mut planes);
            if let Some(s) = min_norm_feasible(&planes[..k]) {
                return cd + s;
            }
        }
        // Infeasible: find the largest common margin of the COM, ZMP and capture point,
        // then the point nearest the dance with (nearly) that margin.
        let k = build(0.0, 3, &mut planes);
        let Some((best, s_best)) = maximin(&planes[..k]) else {
            return cd;
        };
        let k = build(best - 5e-4, 3, &mut planes);
        cd + min_norm_feasible(&planes[..k]).unwrap_or(s_best)
    }

    /// Damped least-squares IK of leg `k` toward the foot link pose (`p`, `r`).
    fn solve_leg(&mut self, k: usize, p: Vec3, r: Mat3, angles_deg: &mut [f32]) {
        const POS_SCALE: f32 = 10.0; // 1 cm of error weighs like 0.1 rad.
        const LAMBDA2: f32 = 1e-4;
        let foot = self.legs[k].sole.link;
        let nj = self.legs[k].joints.len();
        for _ in 0..IK_ITERATIONS {
            self.fk(angles_deg);
            let (fp, fr) = (self.pos[foot], self.rot[foot]);
            let ep = (p - fp) * POS_SCALE;
            let eo = rotation_vector(r * fr.transpose());
            if ep.length() < 1e-5 * POS_SCALE && eo.length() < 5e-5 {
                break;
            }
            let e = [ep.x, ep.y, ep.z, eo.x, eo.y, eo.z];
            let mut jac = [[0.0f32; MAX_LEG_JOINTS]; 6];
            for (c, &j) in self.legs[k].joints.iter().enumerate() {
                let w = self.rot[j + 1] * self.axes[j];
                let lin = w.cross(fp - self.pos[j + 1]) * POS_SCALE;
                for (row, v) in [lin.x, lin.y, lin.z, w.x, w.y, w.z].into_iter().enumerate() {
                    jac[row][c] = v;
                }
            }
            let mut a = [[0.0f32; 6]; 6];
            for (i, ai) in a.iter_mut().enumerate() {
                for (j, aij) in ai.iter_mut().enumerate() {
                    let mut s = 0.0;
                    for c in 0..nj {
                        s += jac[i][c] * jac[j][c];
                    }
                    *aij = s + if i == j { LAMBDA2 } else { 0.0 };
                }
            }
            let Some(y) = solve6(a, e) else { break };
            for (c, &j) in self.legs[k].joints.iter().enumerate() {
                let mut d = 0.0;
                for (row, yr) in y.iter().enumerate() {
                    d += jac[row][c] * yr;
                }
                angles_deg[j] =
                    (angles_deg[j] + d.to_degrees()).clamp(self.min_deg[j], self.max_deg[j]);
            }
        }
    }
}

/// The cart-table ZMP of a COM at `c` (x, height above the floor, z) accelerating by `a`.
pub fn zmp_of(c: Vec3, a: Vec3) -> Vec2 {
    let g = (GRAVITY_M_S2 + a.y).max(0.1 * GRAVITY_M_S2);
    Vec2::new(c.x - c.y * a.x / g, c.z - c.y * a.z / g)
}

/// The rotation vector (axis × angle, radians) of rotation matrix `m`.
fn rotation_vector(m: Mat3) -> Vec3 {
    let q = Quat::from_mat3(&m).normalize();
    let q = if q.w < 0.0 { -q } else { q };
    let (axis, angle) = q.to_axis_angle();
    if angle.is_finite() && axis.is_finite() {
        axis * angle
    } else {
        Vec3::ZERO
    }
}

/// Solve the symmetric positive definite 6×6 system `a x = b` (Cholesky).
fn solve6(mut a: [[f32; 6]; 6], b: [f32; 6]) -> Option<[f32; 6]> {
    for j in 0..6 {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d <= 1e-12 || !d.is_finite() {
            return None;
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..6 {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
    }
    let mut y = [0.0f32; 6];
    for i in 0..6 {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i][k] * y[k];
        }
        y[i] = s / a[i][i];
    }
    let mut x = [0.0f32; 6];
    for i in (0..6).rev() {
        let mut s = y[i];
        for k in i + 1..6 {
            s -= a[k][i] * x[k];
        }
        x[i] = s / a[i][i];
    }
    Some(x)
}

/// The convex hull of `pts` (Andrew's monotone chain, at most [`MAX_CORNERS`] of them),
/// counter-clockwise in (x, z): a support polygon, here and in the physics rig's
/// measured one.
pub fn convex_hull(pts: &[Vec2]) -> ([Vec2; MAX_CORNERS], usize) {
    let mut p = [Vec2::ZERO; MAX_CORNERS];
    let n = pts.len().min(MAX_CORNERS);
    p[..n].copy_from_slice(&pts[..n]);
    let p = &mut p[..n];
    p.sort_unstable_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp_dot(b - o);
    let mut h = [Vec2::ZERO; 2 * MAX_CORNERS];
    let mut k = 0;
    for &q in p.iter() {
        while k >= 2 && cross(h[k - 2], h[k - 1], q) <= 0.0 {
            k -= 1;
        }
        h[k] = q;
        k += 1;
    }
    let lower = k + 1;
    for &q in p.iter().rev().skip(1) {
        while k >= lower && cross(h[k - 2], h[k - 1], q) <= 0.0 {
            k -= 1;
        }
        h[k] = q;
        k += 1;
    }
    let len = k.saturating_sub(1).min(MAX_CORNERS);
    let mut out = [Vec2::ZERO; MAX_CORNERS];
    out[..len].copy_from_slice(&h[..len]);
    (out, len)
}

/// Signed distance of `p` inside a counter-clockwise convex polygon: the smallest
/// distance to an edge's line, positive inside (equal to the distance to the boundary
/// there), negative outside. `-inf` for a degenerate polygon.
pub fn polygon_margin(hull: &[Vec2], p: Vec2) -> f32 {
    if hull.len() < 3 {
        return f32::NEG_INFINITY;
    }
    let mut m = f32::INFINITY;
    for i in 0..hull.len() {
        let (v, w) = (hull[i], hull[(i + 1) % hull.len()]);
        let e = w - v;
        let nrm = Vec2::new(-e.y, e.x).normalize_or_zero();
        m = m.min(nrm.dot(p - v));
    }
    m
}

/// The smallest-norm `s` with `n · s ≥ b` for every half-plane, or `None` if there is
/// none (2-D: the optimum is 0, on one boundary, or at two boundaries' crossing).
fn min_norm_feasible(planes: &[HalfPlane]) -> Option<Vec2> {
    let ok = |s: Vec2| planes.iter().all(|p| p.n.dot(s) >= p.b - 1e-6);
    if ok(Vec2::ZERO) {
        return Some(Vec2::ZERO);
    }
    let mut best: Option<Vec2> = None;
    let mut consider = |s: Vec2| {
        if s.is_finite() && ok(s) && best.is_none_or(|b| s.length_squared() < b.length_squared()) {
            best = Some(s);
        }
    };
    for p in planes {
        let l2 = p.n.length_squared();
        if l2 > 1e-12 && p.b > 0.0 {
            consider(p.n * (p.b / l2));
        }
    }
    for i in 0..planes.len() {
        for j in i + 1..planes.len() {
            let (a, b) = (planes[i], planes[j]);
            let det = a.n.perp_dot(b.n);
            if det.abs() < 1e-9 {
                continue;
            }
            // Solve a.n · s = a.b, b.n · s = b.b.
            let s = Vec2::new(
                (a.b * b.n.y - b.b * a.n.y) / det,
                (a.n.x * b.b - b.n.x * a.b) / det,
            );
            consider(s);
        }
    }
    best
}

/// The margin `t` and point `s` maximising `t` with `n · s − b ≥ t |n|` for every half-plane (the largest
/// common margin, each plane's margin in its own point's metres), `|s|` bounded by
/// [`MAX_SHIFT_M`]:
/// the best vertex of three active constraints. `None` without planes.
fn maximin(planes: &[HalfPlane]) -> Option<(f32, Vec2)> {
    let scaled = |p: &HalfPlane| {
        let l = p.n.length().max(1e-9);
        (p.n / l, p.b / l)
    };
    let margin_of = |s: Vec2| {
        planes
            .iter()
            .map(|p| {
                let (n, b) = scaled(p);
                n.dot(s) - b
            })
            .fold(f32::INFINITY, f32::min)
    };
    let mut best: Option<(f32, Vec2)> = None;
    let mut consider = |s: Vec2| {
        if s.is_finite() && s.length() <= MAX_SHIFT_M {
            let m = margin_of(s);
            if best
                .is_none_or(|(bm, bs)| m > bm + 1e-7 || (m > bm - 1e-7 && s.length() < bs.length()))
            {
                best = Some((m, s));
            }
        }
    };
    consider(Vec2::ZERO);
    let n = planes.len();
    for i in 0..n {
        for j in i + 1..n {
            // Two planes equally tight: n_i·s − b_i = n_j·s − b_j, with a third.
            for k in j + 1..n {
                let (ni, bi) = scaled(&planes[i]);
                let (nj, bj) = scaled(&planes[j]);
                let (nk, bk) = scaled(&planes[k]);
                // (ni − nj)·s = bi − bj ; (ni − nk)·s = bi − bk
                let (a1, c1) = (ni - nj, bi - bj);
                let (a2, c2) = (ni - nk, bi - bk);
                let det = a1.perp_dot(a2);
                if det.abs() < 1e-9 {
                    continue;
                }
                consider(Vec2::new(
                    (c1 * a2.y - c2 * a1.y) / det,
                    (a1.x * c2 - a2.x * c1) / det,
                ));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_two_feet_is_their_outline() {
        let pts = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(2.0, 0.0),
            Vec2::new(3.0, 0.0),
            Vec2::new(3.0, 1.0),
            Vec2::new(2.0, 1.0),
        ];
        let (h, n) = convex_hull(&pts);
        assert_eq!(n, 4, "{:?}", &h[..n]);
        assert!((polygon_margin(&h[..n], Vec2::new(1.5, 0.5)) - 0.5).abs() < 1e-6);
        assert!((polygon_margin(&h[..n], Vec2::new(-0.25, 0.5)) + 0.25).abs() < 1e-6);
    }

    #[test]
    fn min_norm_shift_lands_on_the_nearest_boundary() {
        // x ≥ 1 and z ≥ 2: the corner (1, 2).
        let planes = [
            HalfPlane { n: Vec2::X, b: 1.0 },
            HalfPlane { n: Vec2::Y, b: 2.0 },
        ];
        let s = min_norm_feasible(&planes).unwrap();
        assert!((s - Vec2::new(1.0, 2.0)).length() < 1e-5);
        // Contradictory: x ≥ 1 and x ≤ 0.
        let bad = [
            HalfPlane { n: Vec2::X, b: 1.0 },
            HalfPlane {
                n: -Vec2::X,
                b: 0.0,
            },
        ];
        assert!(min_norm_feasible(&bad).is_none());
    }

    #[test]
    fn cholesky_solves_a_spd_system() {
        let mut a = [[0.0f32; 6]; 6];
        for (i, row) in a.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = if i == j {
                    4.0
                } else {
                    1.0 / (1.0 + (i + j) as f32)
                };
            }
        }
        let b = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let x = solve6(a, b).unwrap();
        for i in 0..6 {
            let s: f32 = (0..6).map(|j| a[i][j] * x[j]).sum();
            assert!((s - b[i]).abs() < 1e-4);
        }
    }
}
