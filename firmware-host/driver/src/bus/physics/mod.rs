//! The physics-simulated rig (`--bus physics`, `sim-bus --physics`): the rig's body in a
//! rigid-body engine (`rapier3d`), standing on a floor under gravity (or fixed to a
//! stand), each servo a torque-limited position loop ([`motor`]).
//!
//! It sits behind the simulated Dynamixel bus as its [`Plant`]: the bus writes goals and
//! reads present positions through the same Protocol 2.0 bytes, faults and wire timing
//! as `--bus sim`, but the horns are where the physics puts them. The world advances in
//! fixed substeps ([`PhysicsOptions::substep_hz`], 1 kHz by default) up to the bus clock
//! at every transaction, so a `--fast` run on simulated time is deterministic.
//!
//! Beyond positions it reports trunk tilt, base height, foot slip, self-contacts, torque
//! saturation and the margins of the measured centre of pressure and of the body's
//! centre of mass inside the soles per telemetry row, and a [`PhysicsSummary`] (whether
//! and when the rig fell: trunk tilt beyond [`PhysicsOptions::fall_tilt_deg`]).
//!
//! Use from a library or test: [`PhysicsRig::new`] (the world alone: set goals, step,
//! read the state) or [`physics_bus`] (the world behind a [`SimBus`], for the output loop
//! and shows).

pub mod motor;
mod world;

use crate::bus::sim::{lock, PhysicsSummary, Plant, SimServo};
use crate::bus::sim_bus::{sim_rig, SimBus, SimBusOptions};
use crate::bus::BusError;
use crate::clock::Clock;
use glam::{Mat3, Vec2, Vec3};
use motor::{MotorCommand, ServoMotor, LEG_POSITION_P_GAIN};
use rapier3d::prelude::{JointAxis, MultibodyJointHandle};
use retarget::balance::{convex_hull, polygon_margin, MAX_CORNERS};
use retarget::body::{BodyModel, Support};
use retarget::rig::{Rig, Servo};
use std::sync::Arc;
use world::{gq, gv, Built};

/// Height under which a sole corner counts as on the floor (m).
const SOLE_CONTACT_M: f32 = 0.002;

/// Settings of the physics simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct PhysicsOptions {
    /// Physics substeps per simulated second.
    pub substep_hz: f64,
    /// Coulomb friction of every contact (floor and links).
    pub friction: f32,
    /// Gravity (m/s², pointing −Y).
    pub gravity_m_s2: f32,
    /// Trunk tilt from vertical beyond which the rig has fallen (degrees).
    pub fall_tilt_deg: f32,
    /// Constraint solver iterations per substep.
    pub solver_iterations: usize,
    /// Projected Gauss–Seidel passes inside each solver iteration (rapier's
    /// `num_internal_pgs_iterations`). One leaves the contacts' friction unconverged
    /// under a dance's oscillating loads: a standing humanoid turned about the vertical
    /// by 19° in 60 s of a looped groove, its soles sliding 2.3 cm, with nothing in the
    /// dance to turn it. Two hold it (0.3° and 1.6 mm) for 15 % more time, where doubling
    /// the solver iterations costs 140 % (the multibody's mass matrix is rebuilt every
    /// iteration): `docs/decisions/2026-12-25-physics-yaw-creep.md`.
    pub pgs_iterations: usize,
    /// Every servo's Position P Gain (the X series' control-table units). Default
    /// [`motor::LEG_POSITION_P_GAIN`] (4 × the factory 640, which lets a 3.5 kg humanoid's
    /// ankles buckle: see the decision record).
    pub position_p_gain: f32,
    /// The most simulated time one update catches up (s); beyond it time is skipped (a
    /// bus left idle on a real clock).
    pub max_catch_up_s: f64,
}

impl Default for PhysicsOptions {
    fn default() -> Self {
        PhysicsOptions {
            substep_hz: 1000.0,
            friction: 1.0,
            gravity_m_s2: 9.81,
            fall_tilt_deg: 45.0,
            solver_iterations: 4,
            pgs_iterations: 2,
            position_p_gain: LEG_POSITION_P_GAIN,
            max_catch_up_s: 2.0,
        }
    }
}

/// Why the physics rig cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum PhysicsError {
    /// The rig file gives no body.
    #[error("rig `{rig}`: {source}")]
    NoBody {
        /// Rig name.
        rig: String,
        /// What the rig loader says.
        #[source]
        source: retarget::rig_error::RigError,
    },
    /// A servo's motor (stall torque, no-load speed) is unknown.
    #[error("rig `{rig}`: servo `{servo}` has no motor model (give stall_torque_nm and no_load_rpm in the rig file)")]
    NoActuator {
        /// Rig name.
        rig: String,
        /// Servo name.
        servo: String,
    },
    /// A setting is out of range.
    #[error("physics option {name}: {message}")]
    BadOption {
        /// The option.
        name: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The engine refused the model.
    #[error("rig `{rig}`: {message}")]
    Engine {
        /// Rig name.
        rig: String,
        /// What went wrong.
        message: String,
    },
}

/// The rig's physical state after the last substep.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhysicsState {
    /// Simulated seconds since the start.
    pub t_s: f64,
    /// Angle between the trunk's up axis and the vertical (degrees).
    pub trunk_tilt_deg: f32,
    /// Height of the base link's origin above the floor (m).
    pub base_height_m: f32,
    /// How far the sole that slid most has slid since it came down (m).
    pub foot_slip_m: f32,
    /// How far the base has turned about the vertical since the start (degrees, signed):
    /// a standing rig that turns in place without stepping slides its soles round.
    pub base_turn_deg: f32,
    /// Link pairs touching that are not neighbours.
    pub self_contacts: u32,
    /// Servos whose position loop is at full duty.
    pub saturated_servos: u32,
    /// Signed distance of the measured centre of pressure (the floor contacts' normal
    /// impulses weighting their points) inside the hull of the soles on the floor (m;
    /// NaN with no sole down): the rig's own ZMP margin, to hold beside the balance
    /// plan's. At the edge (≈ 0) the soles are about to rock.
    pub cop_margin_m: f32,
    /// Signed distance of the whole body's centre of mass (as the engine has it) inside
    /// the same hull, seen from above (m; NaN with no sole down): beside the plan's COM
    /// margin, whether a tip is the body leaning out (this near 0) or only the centre
    /// of pressure (this well inside).
    pub com_margin_m: f32,
    /// Whether the rig has fallen (now or earlier).
    pub fallen: bool,
}

/// Telemetry columns of the physics rig, in [`Plant::telemetry`] order.
pub const TELEMETRY_COLUMNS: [&str; 8] = [
    "trunk_tilt_deg",
    "base_height_m",
    "foot_slip_m",
    "base_turn_deg",
    "self_contacts",
    "torque_saturated",
    "cop_margin_mm",
    "com_margin_mm",
];

/// One sole's contact bookkeeping.
#[derive(Debug, Clone, Copy, Default)]
struct SoleTrack {
    /// Where its centre came down (x, z), while it is down.
    anchor: Option<Vec2>,
    slip_m: f32,
}

/// The rig in the physics engine.
pub struct PhysicsRig {
    built: Built,
    body: BodyModel,
    support: Support,
    opts: PhysicsOptions,
    dt_s: f64,
    motors: Vec<ServoMotor>,
    twin: Vec<Servo>,
    goals_rad: Vec<f32>,
    torque_on: Vec<bool>,
    commands: Vec<MotorCommand>,
    q_rad: Vec<f32>,
    qd_rad_s: Vec<f32>,
    /// Device slot of each rig servo (resolved on the first update).
    slots: Vec<Option<usize>>,
    /// The device clock time of the plant's t = 0 (set on the first update).
    clock_origin_s: Option<f64>,
    t_s: f64,
    /// Time skipped so far (t = skipped + substeps · dt, without rounding drift).
    t_base_s: f64,
    soles: Vec<SoleTrack>,
    /// The base's heading at the first state update (degrees).
    start_heading_deg: Option<f32>,
    contact_scratch: Vec<(usize, usize)>,
    state: PhysicsState,
    summary: PhysicsSummary,
    saturated_substeps: u64,
}

impl std::fmt::Debug for PhysicsRig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PhysicsRig")
            .field("links", &self.body.links.len())
            .field("t_s", &self.t_s)
            .field("state", &self.state)
            .finish()
    }
}

impl PhysicsRig {
    /// The rig `rig` in the engine, at its rest pose, torque off (as a powered-up servo).
    pub fn new(rig: &Rig, opts: PhysicsOptions) -> Result<PhysicsRig, PhysicsError> {
        if !(opts.substep_hz.is_finite() && (100.0..=20_000.0).contains(&opts.substep_hz)) {
            return Err(PhysicsError::BadOption {
                name: "substep_hz",
                message: format!("{} is outside 100..=20000", opts.substep_hz),
            });
        }
        if !(opts.friction.is_finite() && opts.friction >= 0.0) {
            return Err(PhysicsError::BadOption {
                name: "friction",
                message: format!("{} must be ≥ 0", opts.friction),
            });
        }
        let body = rig
            .require_body()
            .map_err(|source| PhysicsError::NoBody {
                rig: rig.name.clone(),
                source,
            })?
            .clone();
        let motors = rig
            .servos
            .iter()
            .enumerate()
            .map(|(i, s)| {
                body.links
                    .get(BodyModel::link_of_servo(i))
                    .and_then(|l| l.actuator)
                    .map(|a| ServoMotor::new(a, opts.position_p_gain))
                    .ok_or_else(|| PhysicsError::NoActuator {
                        rig: rig.name.clone(),
                        servo: s.name.clone(),
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let rest = rig.rest_pose_in_limits_deg();
        let built =
            world::build(rig, &body, &rest, &opts).map_err(|message| PhysicsError::Engine {
                rig: rig.name.clone(),
                message,
            })?;
        let n = rig.servos.len();
        let q_rad: Vec<f32> = rest.iter().map(|d| d.to_radians()).collect();
        let mut me = PhysicsRig {
            dt_s: 1.0 / opts.substep_hz,
            support: rig.support,
            summary: PhysicsSummary {
                support: rig.support.name(),
                fall_tilt_deg: opts.fall_tilt_deg,
                min_base_height_m: f32::INFINITY,
                substep_s: 1.0 / opts.substep_hz,
                ..PhysicsSummary::default()
            },
            soles: vec![SoleTrack::default(); body.soles.len()],
            start_heading_deg: None,
            contact_scratch: Vec::with_capacity(64),
            body,
            built,
            opts,
            motors,
            twin: sim_rig(rig).servos,
            goals_rad: q_rad.clone(),
            torque_on: vec![false; n],
            commands: vec![
                MotorCommand {
                    target_rad: 0.0,
                    stiffness: 0.0,
                    damping: 0.0,
                    max_torque_nm: 0.0,
                    saturated: false,
                };
                n
            ],
            qd_rad_s: vec![0.0; n],
            q_rad,
            slots: vec![None; n],
            clock_origin_s: None,
            t_s: 0.0,
            t_base_s: 0.0,
            state: PhysicsState::default(),
            saturated_substeps: 0,
        };
        me.read_joints();
        me.measure();
        Ok(me)
    }

    /// Sets every servo's goal (degrees, rig order; clamped into its limits).
    pub fn set_goals_deg(&mut self, goals_deg: &[f32]) {
        for (i, g) in goals_deg.iter().enumerate().take(self.goals_rad.len()) {
            self.goals_rad[i] = self.twin[i].clamp_deg(*g).to_radians();
        }
    }

    /// Torque on or off for every servo.
    pub fn set_torque(&mut self, on: bool) {
        self.torque_on.iter_mut().for_each(|t| *t = on);
    }

    /// Runs `n` substeps.
    pub fn step(&mut self, n: u64) {
        for _ in 0..n {
            self.substep();
        }
    }

    /// Runs substeps until simulated time reaches `t_s` (never backwards).
    pub fn step_to(&mut self, t_s: f64) {
        let n = ((t_s - self.t_s) / self.dt_s + 1e-9).floor();
        if n >= 1.0 {
            self.step(n as u64);
        }
    }

    /// Simulated time (s).
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// The state after the last substep.
    pub fn state(&self) -> PhysicsState {
        self.state
    }

    /// What happened so far.
    pub fn physics_summary(&self) -> PhysicsSummary {
        let mut s = self.summary.clone();
        let servo_steps = s.substeps * self.motors.len() as u64;
        s.torque_saturation = if servo_steps > 0 {
            self.saturated_substeps as f64 / servo_steps as f64
        } else {
            0.0
        };
        if !s.min_base_height_m.is_finite() {
            s.min_base_height_m = self.state.base_height_m;
        }
        s
    }

    /// Present joint angles (degrees, rig order).
    pub fn joint_angles_deg(&self, out: &mut [f32]) {
        for (o, q) in out.iter_mut().zip(&self.q_rad) {
            *o = q.to_degrees();
        }
    }

    /// Every link's world rotation and origin (one slot per body link).
    pub fn link_poses(&self, rot: &mut [Mat3], pos: &mut [Vec3]) {
        for (k, h) in self.built.bodies.iter().enumerate() {
            if let (Some(b), Some(r), Some(p)) = (
                self.built.world.bodies.get(*h),
                rot.get_mut(k),
                pos.get_mut(k),
            ) {
                *r = Mat3::from_quat(gq(*b.rotation()));
                *p = gv(b.translation());
            }
        }
    }

    /// Whole-body centre of mass as the engine sees it (world frame): the same as the
    /// body model's for the same pose, once the engine has run a substep.
    pub fn engine_com(&self) -> Vec3 {
        let (mut s, mut m) = (Vec3::ZERO, 0.0);
        for h in &self.built.bodies {
            if let Some(b) = self.built.world.bodies.get(*h) {
                s += gv(b.center_of_mass()) * b.mass();
                m += b.mass();
            }
        }
        if m > 0.0 {
            s / m
        } else {
            Vec3::ZERO
        }
    }

    /// The body model the world was built from.
    pub fn body(&self) -> &BodyModel {
        &self.body
    }

    fn substep(&mut self) {
        let mut saturated = 0u32;
        for i in 0..self.motors.len() {
            let cmd = self.motors[i].command(self.goals_rad[i], self.q_rad[i], self.torque_on[i]);
            saturated += u32::from(cmd.saturated);
            self.commands[i] = cmd;
            let h = self.built.joints[i];
            set_motor(&mut self.built, h, &cmd);
        }
        let hooks = &self.built.hooks;
        self.built.world.step_with_events(hooks, &());
        self.summary.substeps += 1;
        self.t_s = self.t_base_s + self.summary.substeps as f64 * self.dt_s;
        self.summary.simulated_s = self.t_s;
        self.saturated_substeps += u64::from(saturated);
        self.read_joints();
        self.state.saturated_servos = saturated;
        self.summary.max_saturated_servos = self.summary.max_saturated_servos.max(saturated);
        self.measure();
    }

    fn read_joints(&mut self) {
        for (i, h) in self.built.joints.iter().enumerate() {
            if let Some((mb, id)) = self.built.world.multibody_joints.get(*h) {
                if let Some(link) = mb.link(id) {
                    self.q_rad[i] = link.joint().coords()[3];
                    self.qd_rad_s[i] = mb.joint_velocity(link).get(0).copied().unwrap_or(0.0);
                }
            }
        }
    }

    /// Tilt, height, slip, self-contacts, fall: the state and the summary.
    fn measure(&mut self) {
        let bodies = &self.built.world.bodies;
        let Some(base) = self.built.bodies.first().and_then(|h| bodies.get(*h)) else {
            return;
        };
        let up = gv(base.rotation() * rapier3d::math::Vector::Y);
        let tilt = up.y.clamp(-1.0, 1.0).acos().to_degrees();
        let height = base.translation().y;
        // Heading about the vertical: the base's forward axis seen from above.
        let fwd = gv(base.rotation() * rapier3d::math::Vector::Z);
        let heading = fwd.x.atan2(fwd.z).to_degrees();
        let start = *self.start_heading_deg.get_or_insert(heading);
        let turn = (heading - start + 540.0).rem_euclid(360.0) - 180.0;
        let mut slip_now = 0.0f32;
        let mut corners = [Vec2::ZERO; MAX_CORNERS];
        let mut n_corners = 0;
        for (k, sole) in self.body.soles.iter().enumerate() {
            let Some(b) = self
                .built
                .bodies
                .get(sole.link)
                .and_then(|h| bodies.get(*h))
            else {
                continue;
            };
            let r = Mat3::from_quat(gq(*b.rotation()));
            let p = gv(b.translation());
            let lowest = sole
                .corners()
                .iter()
                .map(|c| (p + r * *c).y)
                .fold(f32::INFINITY, f32::min);
            let c = p + r * sole.center();
            let xz = Vec2::new(c.x, c.z);
            let track = &mut self.soles[k];
            if lowest < SOLE_CONTACT_M {
                for c in sole.corners() {
                    if n_corners < MAX_CORNERS {
                        let w = p + r * c;
                        corners[n_corners] = Vec2::new(w.x, w.z);
                        n_corners += 1;
                    }
                }
                let anchor = *track.anchor.get_or_insert(xz);
                track.slip_m = (xz - anchor).length();
            } else {
                track.anchor = None;
                track.slip_m = 0.0;
            }
            slip_now = slip_now.max(track.slip_m);
        }
        // One pass over the contacts: the centre of pressure from the links' contacts
        // with the floor (tag 0), and self-contacts — colliders of two links touching
        // (the filter lets only non-neighbours through), counted once per link pair.
        self.contact_scratch.clear();
        let colliders = &self.built.world.colliders;
        let (mut weight, mut moment) = (0.0f32, Vec2::ZERO);
        for pair in self.built.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let tag = |h| colliders.get(h).map_or(0, |c| c.user_data as usize);
            let (a, b) = (tag(pair.collider1), tag(pair.collider2));
            if (a == 0) != (b == 0) {
                let (link, first) = if a == 0 {
                    (pair.collider2, false)
                } else {
                    (pair.collider1, true)
                };
                if let Some(col) = colliders.get(link) {
                    for m in pair.manifolds() {
                        for pt in &m.points {
                            let w = pt.data.impulse.abs();
                            if w > 0.0 {
                                let local = if first { pt.local_p1 } else { pt.local_p2 };
                                let at = gv(col.position().transform_point(local));
                                weight += w;
                                moment += w * Vec2::new(at.x, at.z);
                            }
                        }
                    }
                }
            }
            if a > 0
                && b > 0
                && a != b
                && self.contact_scratch.len() < self.contact_scratch.capacity()
            {
                self.contact_scratch.push((a.min(b), a.max(b)));
            }
        }
        self.contact_scratch.sort_unstable();
        self.contact_scratch.dedup();
        let contacts = self.contact_scratch.len() as u32;

        let (hull, hull_len) = convex_hull(&corners[..n_corners]);
        let cop_margin = if weight > 0.0 && hull_len >= 3 {
            polygon_margin(&hull[..hull_len], moment / weight)
        } else {
            f32::NAN
        };
        let com_margin = if hull_len >= 3 {
            let c = self.engine_com();
            polygon_margin(&hull[..hull_len], Vec2::new(c.x, c.z))
        } else {
            f32::NAN
        };
        let st = &mut self.state;
        st.t_s = self.t_s;
        st.cop_margin_m = cop_margin;
        st.com_margin_m = com_margin;
        st.trunk_tilt_deg = tilt;
        st.base_height_m = height;
        st.foot_slip_m = slip_now;
        st.base_turn_deg = turn;
        st.self_contacts = contacts;
        let s = &mut self.summary;
        s.max_trunk_tilt_deg = s.max_trunk_tilt_deg.max(tilt);
        s.min_base_height_m = s.min_base_height_m.min(height);
        s.max_foot_slip_m = s.max_foot_slip_m.max(slip_now);
        // A toppled body's heading is no turn in place.
        if !s.fell {
            s.max_base_turn_deg = s.max_base_turn_deg.max(turn.abs());
        }
        if contacts > 0 {
            s.self_contact_substeps += 1;
        }
        s.max_self_contacts = s.max_self_contacts.max(contacts);
        if self.support == Support::Standing && tilt > self.opts.fall_tilt_deg && !s.fell {
            s.fell = true;
            s.fell_at_s = Some(self.t_s);
        }
        st.fallen = s.fell;
    }
}

/// Puts one substep's command on a servo's joint motor.
fn set_motor(built: &mut Built, h: MultibodyJointHandle, cmd: &MotorCommand) {
    if let Some((mb, id)) = built.world.multibody_joints.get_mut(h) {
        if let Some(link) = mb.link_mut(id) {
            let data = &mut link.joint.data;
            data.set_motor(
                JointAxis::AngX,
                cmd.target_rad,
                0.0,
                cmd.stiffness,
                cmd.damping,
            );
            data.set_motor_max_force(JointAxis::AngX, cmd.max_torque_nm);
        }
    }
}

impl Plant for PhysicsRig {
    fn advance(&mut self, now_s: f64, servos: &mut [SimServo]) {
        let origin = *self.clock_origin_s.get_or_insert(now_s);
        // Goals and torque from the servos' control tables.
        for i in 0..self.twin.len() {
            let slot = match self.slots[i] {
                Some(k) => Some(k),
                None => {
                    let found = servos.iter().position(|s| s.id() == self.twin[i].id);
                    self.slots[i] = found;
                    found
                }
            };
            if let Some(s) = slot.and_then(|k| servos.get(k)) {
                self.goals_rad[i] = self.twin[i].raw_to_deg(s.goal_ticks() as f32).to_radians();
                self.torque_on[i] = s.torque_enabled();
            }
        }
        let target = now_s - origin;
        let behind = target - self.t_s;
        if behind > self.opts.max_catch_up_s {
            let skip = behind - self.opts.max_catch_up_s;
            self.summary.skipped_s += skip;
            tracing::debug!(skip_s = skip, "physics: clock jumped ahead; time skipped");
            self.t_base_s += skip;
            self.t_s += skip;
        }
        self.step_to(target);
        for i in 0..self.twin.len() {
            let Some(s) = self.slots[i].and_then(|k| servos.get_mut(k)) else {
                continue;
            };
            let tw = &self.twin[i];
            let q_deg = self.q_rad[i].to_degrees();
            let pos_ticks = f64::from(tw.deg_to_raw(q_deg));
            let vel_ticks_s = f64::from(
                self.qd_rad_s[i].to_degrees() * tw.direction * tw.controller.units_per_deg(),
            );
            let m = &self.motors[i];
            let tau = m.torque(&self.commands[i], self.q_rad[i], self.qd_rad_s[i]);
            let load = (tau / m.stall_torque_nm * 1000.0 * tw.direction).round() as i64;
            s.set_state_from_plant(pos_ticks, vel_ticks_s, load, now_s);
        }
    }

    fn telemetry_columns(&self) -> &'static [&'static str] {
        &TELEMETRY_COLUMNS
    }

    fn telemetry(&self, out: &mut [f32]) {
        let s = &self.state;
        let v = [
            s.trunk_tilt_deg,
            s.base_height_m,
            s.foot_slip_m,
            s.base_turn_deg,
            s.self_contacts as f32,
            s.saturated_servos as f32,
            s.cop_margin_m * 1e3,
            s.com_margin_m * 1e3,
        ];
        for (o, x) in out.iter_mut().zip(v) {
            *o = x;
        }
    }

    fn summary(&self) -> PhysicsSummary {
        self.physics_summary()
    }

    fn gyro_rad_s(&self) -> Option<Vec3> {
        let base = self.built.bodies.first()?;
        let b = self.built.world.bodies.get(*base)?;
        let world = gv(b.angvel());
        Some(Mat3::from_quat(gq(*b.rotation())).transpose() * world)
    }
}

/// The simulated Dynamixel bus of `rig` with the physics rig behind it: what
/// `--bus physics` opens. `bus` sets the wire (baud, faults, timing) as for `--bus sim`.
pub fn physics_bus(
    rig: &Rig,
    clock: Arc<dyn Clock>,
    physics: PhysicsOptions,
    bus: SimBusOptions,
) -> Result<SimBus, BusError> {
    let plant = PhysicsRig::new(rig, physics).map_err(|e| BusError::BadSpec {
        spec: "physics".into(),
        reason: e.to_string(),
    })?;
    let sim = SimBus::new_named(rig, clock, bus, "physics")?;
    lock(sim.device()).set_plant(Box::new(plant));
    Ok(sim)
}
