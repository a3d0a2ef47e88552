//! Robot rigs: the servos of a humanoid or puppet, their units, limits, geometry and
//! what part of the dancer drives each of them.
//!
//! A rig is read from a TOML file (see `configs/rigs/humanoid20.toml` for a commented
//! example), optionally taking its geometry and limits from a URDF it references, or
//! from a bare `.urdf` (then it can be checked but not retargeted: nothing says which
//! body part drives which joint).
//!
//! # Conventions
//! - **Zero pose = SMPL rest pose.** Every servo's 0° is the joint angle the robot has
//!   when the dancer stands in SMPL's T-pose (arms along ±X, legs straight down, facing
//!   +Z). Retargeting the rest pose therefore commands every servo to 0°, and 0° must lie
//!   inside every servo's `[min_deg, max_deg]`.
//! - Angles at this level are **joint** degrees. The servo's own wire units (Dynamixel
//!   ticks, PWM microseconds) come from [`Servo::deg_to_raw`]:
//!   `raw = center + (direction · deg + zero_offset_deg) · units_per_deg`.
//! - Geometry follows URDF: each servo is a revolute joint whose frame sits at
//!   `origin_xyz`/`origin_rpy` in its parent servo's frame (or the rig's base link),
//!   rotating about `axis` (its own frame). The base link is the robot's trunk, Y-up,
//!   facing +Z, left = +X, like the SMPL body.

use crate::body::{BodyModel, Support};
use crate::rig_error::RigError;
use crate::skeleton::Joint;
use glam::{Mat3, Vec3};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

/// What the rig does when a servo faults (stops answering, reports a hardware error).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultPolicy {
    /// Keep driving the healthy servos; the faulty one is dropped from the bus writes.
    Drop,
    /// Bring the whole rig to its rest pose and stop.
    StopRig,
}

/// Which PWM servo controller a channel lives on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PwmKind {
    /// Pololu Maestro (compact protocol, targets in ¼ µs).
    Maestro,
    /// Lynxmotion SSC-32 (ASCII `#<ch>P<µs>`).
    Ssc32,
}

impl PwmKind {
    /// The name used in rig files (`maestro`, `ssc32`).
    pub fn name(self) -> &'static str {
        match self {
            PwmKind::Maestro => "maestro",
            PwmKind::Ssc32 => "ssc32",
        }
    }
}

/// How a servo is commanded on the wire, with its unit conversion.
#[derive(Debug, Clone, PartialEq)]
pub enum Controller {
    /// A Dynamixel X-series servo in position mode.
    Dynamixel {
        /// Model name, e.g. `XL430-W250`.
        model: String,
        /// Ticks per full revolution (4096 for the X series).
        ticks_per_rev: u32,
        /// Tick value of the servo's own centre (2048 for the X series).
        center_ticks: i32,
    },
    /// A hobby servo on a PWM controller channel.
    Pwm {
        /// Which controller.
        kind: PwmKind,
        /// Channel number on the controller.
        channel: u8,
        /// Pulse-width change per degree.
        us_per_deg: f32,
        /// Pulse width at the servo's own centre.
        center_us: f32,
    },
}

/// Pulse widths a PWM channel may be commanded to (µs): wider is outside what hobby
/// servos accept.
pub const PWM_RAW_RANGE_US: (f32, f32) = (500.0, 2500.0);

impl Controller {
    /// Wire units per joint degree (ticks/deg or µs/deg).
    pub fn units_per_deg(&self) -> f32 {
        match self {
            Controller::Dynamixel { ticks_per_rev, .. } => *ticks_per_rev as f32 / 360.0,
            Controller::Pwm { us_per_deg, .. } => *us_per_deg,
        }
    }

    /// Raw value at the servo's own centre.
    pub fn center_raw(&self) -> f32 {
        match self {
            Controller::Dynamixel { center_ticks, .. } => *center_ticks as f32,
            Controller::Pwm { center_us, .. } => *center_us,
        }
    }

    /// The range of raw values the controller accepts (position-mode ticks, or µs).
    pub fn raw_range(&self) -> (f32, f32) {
        match self {
            Controller::Dynamixel { ticks_per_rev, .. } => (0.0, (*ticks_per_rev as f32) - 1.0),
            Controller::Pwm { .. } => PWM_RAW_RANGE_US,
        }
    }

    /// Short description for tables: `dynamixel XL430-W250` or `maestro ch 3`.
    pub fn describe(&self) -> String {
        match self {
            Controller::Dynamixel { model, .. } => format!("dynamixel {model}"),
            Controller::Pwm { kind, channel, .. } => format!("{} ch {channel}", kind.name()),
        }
    }
}

/// SMPL joint index by name (the skeleton's snake_case names).
pub(crate) fn smpl_joint_index(name: &str) -> Option<usize> {
    Joint::from_name(name).map(Joint::index)
}

/// SMPL joint name by index.
pub(crate) fn smpl_joint_name(i: usize) -> &'static str {
    Joint::from_index(i).map_or("?", Joint::name)
}

/// A body direction of the dancer that a group of servos makes the robot reproduce.
///
/// Bone limbs are the vector from one SMPL joint to another; frame limbs are an axis of
/// a joint's global frame (the face's forward direction, the sole's normal). Each is
/// measured in an anchor frame: the chest (`spine3`) for the arms, neck and head, the
/// pelvis for the legs and the torso.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Limb {
    /// left_shoulder → left_elbow.
    LeftUpperArm,
    /// right_shoulder → right_elbow.
    RightUpperArm,
    /// left_elbow → left_wrist.
    LeftForearm,
    /// right_elbow → right_wrist.
    RightForearm,
    /// left_hip → left_knee.
    LeftThigh,
    /// right_hip → right_knee.
    RightThigh,
    /// left_knee → left_ankle.
    LeftShin,
    /// right_knee → right_ankle.
    RightShin,
    /// left_ankle → left_foot (the toes' direction).
    LeftFoot,
    /// right_ankle → right_foot.
    RightFoot,
    /// The left sole's normal: left_ankle frame +Y.
    LeftSole,
    /// The right sole's normal: right_ankle frame +Y.
    RightSole,
    /// neck → head.
    Neck,
    /// The face's forward direction: head frame +Z.
    Head,
    /// The chest's forward direction relative to the pelvis: spine3 frame +Z.
    Torso,
}

/// How a limb's direction is read off the dancer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LimbVector {
    /// From joint `.0` to joint `.1` (SMPL indices).
    Bone(usize, usize),
    /// Axis `.1` of joint `.0`'s global frame.
    FrameAxis(usize, Vec3),
}

impl Limb {
    /// Every limb.
    pub const ALL: [Limb; 15] = [
        Limb::LeftUpperArm,
        Limb::RightUpperArm,
        Limb::LeftForearm,
        Limb::RightForearm,
        Limb::LeftThigh,
        Limb::RightThigh,
        Limb::LeftShin,
        Limb::RightShin,
        Limb::LeftFoot,
        Limb::RightFoot,
        Limb::LeftSole,
        Limb::RightSole,
        Limb::Neck,
        Limb::Head,
        Limb::Torso,
    ];

    /// The name used in rig files (`left_upper_arm`, …).
    pub fn name(self) -> &'static str {
        match self {
            Limb::LeftUpperArm => "left_upper_arm",
            Limb::RightUpperArm => "right_upper_arm",
            Limb::LeftForearm => "left_forearm",
            Limb::RightForearm => "right_forearm",
            Limb::LeftThigh => "left_thigh",
            Limb::RightThigh => "right_thigh",
            Limb::LeftShin => "left_shin",
            Limb::RightShin => "right_shin",
            Limb::LeftFoot => "left_foot",
            Limb::RightFoot => "right_foot",
            Limb::LeftSole => "left_sole",
            Limb::RightSole => "right_sole",
            Limb::Neck => "neck",
            Limb::Head => "head",
            Limb::Torso => "torso",
        }
    }

    /// Parse a rig-file limb name.
    pub fn from_name(name: &str) -> Option<Limb> {
        Limb::ALL.into_iter().find(|l| l.name() == name)
    }

    /// How the dancer's direction for this limb is computed.
    pub fn vector(self) -> LimbVector {
        use LimbVector::{Bone, FrameAxis};
        match self {
            Limb::LeftUpperArm => Bone(16, 18),
            Limb::RightUpperArm => Bone(17, 19),
            Limb::LeftForearm => Bone(18, 20),
            Limb::RightForearm => Bone(19, 21),
            Limb::LeftThigh => Bone(1, 4),
            Limb::RightThigh => Bone(2, 5),
            Limb::LeftShin => Bone(4, 7),
            Limb::RightShin => Bone(5, 8),
            Limb::LeftFoot => Bone(7, 10),
            Limb::RightFoot => Bone(8, 11),
            Limb::LeftSole => FrameAxis(7, Vec3::Y),
            Limb::RightSole => FrameAxis(8, Vec3::Y),
            Limb::Neck => Bone(12, 15),
            Limb::Head => FrameAxis(15, Vec3::Z),
            Limb::Torso => FrameAxis(9, Vec3::Z),
        }
    }

    /// The SMPL joint whose global frame the direction is expressed in.
    pub fn anchor_joint(self) -> usize {
        if self.is_upper_body() {
            9 // spine3: the chest
        } else {
            0 // pelvis
        }
    }

    /// Arms, neck and head: anchored to the chest (and to the rig's trunk servo, if any).
    pub fn is_upper_body(self) -> bool {
        matches!(
            self,
            Limb::LeftUpperArm
                | Limb::RightUpperArm
                | Limb::LeftForearm
                | Limb::RightForearm
                | Limb::Neck
                | Limb::Head
        )
    }
}

/// What drives a servo.
#[derive(Debug, Clone, PartialEq)]
pub enum Drive {
    /// Nothing (a bare URDF joint): the servo holds 0°. Such a rig can be checked, not
    /// retargeted.
    None,
    /// Direction matching: the servo is one of the (one or two) joints that point the
    /// robot's limb where the dancer's limb points.
    Limb {
        /// The limb.
        limb: Limb,
    },
    /// Rotation decomposition: the twist, about `axis`, of joint `joint`'s rotation
    /// relative to joint `from` (its SMPL parent unless given), times `scale`.
    Twist {
        /// SMPL joint index.
        joint: usize,
        /// SMPL joint index of the reference frame.
        from: usize,
        /// Unit axis in the reference joint's frame (SMPL frames are world-aligned at rest).
        axis: Vec3,
        /// Gain applied to the angle.
        scale: f32,
    },
}

impl Drive {
    /// Short description for tables: `limb left_upper_arm`, `twist left_hip +y`.
    pub fn describe(&self) -> String {
        match self {
            Drive::None => "-".to_string(),
            Drive::Limb { limb } => format!("limb {}", limb.name()),
            Drive::Twist {
                joint, axis, scale, ..
            } => {
                let s = if (*scale - 1.0).abs() > 1e-6 {
                    format!(" x{scale}")
                } else {
                    String::new()
                };
                let names = [(Vec3::X, "x"), (Vec3::Y, "y"), (Vec3::Z, "z")];
                let axis_name = names
                    .iter()
                    .find_map(|(v, n)| {
                        if (*axis - *v).length() < 1e-6 {
                            Some(format!("+{n}"))
                        } else if (*axis + *v).length() < 1e-6 {
                            Some(format!("-{n}"))
                        } else {
                            None
                        }
                    })
                    .unwrap_or_else(|| format!("[{:.3},{:.3},{:.3}]", axis.x, axis.y, axis.z));
                format!("twist {} {axis_name}{s}", smpl_joint_name(*joint))
            }
        }
    }
}

/// Where a servo's joint sits in the robot, URDF-style.
#[derive(Debug, Clone, PartialEq)]
pub struct JointGeometry {
    /// Index (into [`Rig::servos`]) of the servo this one is mounted on; `None` = the
    /// rig's base link (the trunk).
    pub parent: Option<usize>,
    /// Joint origin in the parent's frame, metres.
    pub origin_xyz: Vec3,
    /// Joint frame orientation in the parent's frame (from URDF `rpy`).
    pub origin_rot: Mat3,
    /// Unit rotation axis in the joint's own frame; positive angles turn right-handed.
    pub axis: Vec3,
    /// The end of the limb this servo ends, in its own frame (e.g. the hand's position
    /// relative to the elbow). `None`: the single child servo's origin, or for frame
    /// limbs the dancer's own axis.
    pub tip_xyz: Option<Vec3>,
    /// The URDF joint this servo is, when the geometry came from a URDF.
    pub urdf_joint: Option<String>,
}

impl Default for JointGeometry {
    fn default() -> Self {
        JointGeometry {
            parent: None,
            origin_xyz: Vec3::ZERO,
            origin_rot: Mat3::IDENTITY,
            axis: Vec3::Z,
            tip_xyz: None,
            urdf_joint: None,
        }
    }
}

/// One servo of a rig.
#[derive(Debug, Clone, PartialEq)]
pub struct Servo {
    /// Bus id (Dynamixel id; for PWM servos a unique number naming the servo).
    pub id: u8,
    /// Unique name (`left_knee`), also the CSV column.
    pub name: String,
    /// Wire protocol and unit conversion.
    pub controller: Controller,
    /// Servo-side degrees added at joint zero (horn calibration).
    pub zero_offset_deg: f32,
    /// +1 or −1: whether the servo's positive sense is the joint's.
    pub direction: f32,
    /// Lowest joint angle ever commanded.
    pub min_deg: f32,
    /// Highest joint angle ever commanded.
    pub max_deg: f32,
    /// Speed limit (> 0).
    pub max_vel_deg_s: f32,
    /// Acceleration limit (> 0).
    pub max_acc_deg_s2: f32,
    /// What drives it.
    pub drive: Drive,
    /// Where its joint sits (for direction matching and the rig's own FK).
    pub geometry: JointGeometry,
}

impl Default for Servo {
    /// A building block for rigs made in code (`Servo { id: 3, name: "x".into(),
    /// ..Servo::default() }`): an XL430-W250 on id 1, ±90°, 300 °/s, 3000 °/s², no drive,
    /// mounted on the base link rotating about +Z.
    fn default() -> Self {
        Servo {
            id: 1,
            name: "servo".to_string(),
            controller: Controller::Dynamixel {
                model: "XL430-W250".to_string(),
                ticks_per_rev: 4096,
                center_ticks: 2048,
            },
            zero_offset_deg: 0.0,
            direction: 1.0,
            min_deg: -90.0,
            max_deg: 90.0,
            max_vel_deg_s: 300.0,
            max_acc_deg_s2: 3000.0,
            drive: Drive::None,
            geometry: JointGeometry::default(),
        }
    }
}

impl Servo {
    /// Joint degrees → wire units (ticks or µs), with zero offset and direction.
    pub fn deg_to_raw(&self, deg: f32) -> f32 {
        self.controller.center_raw()
            + (self.direction * deg + self.zero_offset_deg) * self.controller.units_per_deg()
    }

    /// Wire units → joint degrees (inverse of [`Servo::deg_to_raw`]).
    pub fn raw_to_deg(&self, raw: f32) -> f32 {
        ((raw - self.controller.center_raw()) / self.controller.units_per_deg()
            - self.zero_offset_deg)
            * self.direction
    }

    /// Clamp into `[min_deg, max_deg]`; NaN becomes the in-range value nearest 0.
    pub fn clamp_deg(&self, deg: f32) -> f32 {
        let d = if deg.is_nan() { 0.0 } else { deg };
        d.clamp(self.min_deg, self.max_deg)
    }
}

/// A robot or puppet: servos in bus order plus rig-wide settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// Rig name.
    pub name: String,
    /// The servos, in file order (the order of every angle vector).
    pub servos: Vec<Servo>,
    /// Delay from command to motion, compensated by the output loop.
    pub actuator_latency_ms: f32,
    /// What to do when a servo faults.
    pub on_fault: FaultPolicy,
    /// Named poses, degrees per servo in servo order; `"rest"` is always present.
    pub poses: BTreeMap<String, Vec<f32>>,
    /// The file the rig was read from (for messages).
    pub source: PathBuf,
    /// The URDF the geometry came from, if any.
    pub urdf: Option<PathBuf>,
    /// Whether the rig stands on its soles or is fixed to a stand.
    pub support: Support,
    /// The physical body (masses, collision capsules, soles, servo torque), when the rig
    /// file gives one.
    pub body: Option<BodyModel>,
    /// A gyro on the base link read over the servo bus, when the rig has one: what lets
    /// a standing rig's output loop damp the rocking on its soles that an open-loop
    /// balance plan cannot see.
    pub imu: Option<Imu>,
}

/// A rate gyro on the rig's base link that answers on the servo bus as a Protocol 2.0
/// device (such as the sub-controller board of a Dynamixel humanoid), read each output
/// tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imu {
    /// Bus id (1..=252, not a servo's).
    pub id: u8,
    /// Control-table address of the three rates: signed 16-bit, little endian, sensor
    /// x, y, z in order.
    pub gyro_address: u16,
    /// Degrees per second of one unit of a rate register.
    pub gyro_dps_per_unit: f32,
    /// The base link's unit axis each sensor axis (x, y, z) points along: how the board
    /// is mounted.
    pub axes: [Vec3; 3],
    /// Gain of the ankles' gyro damping on a standing rig (s; see
    /// [`crate::stabilizer`]).
    pub damping_s: f32,
}

impl Imu {
    /// The base link's angular velocity (rad/s, base frame) from the three raw rates.
    pub fn rate_from_raw(&self, raw: [i16; 3]) -> Vec3 {
        let k = self.gyro_dps_per_unit.to_radians();
        self.axes
            .iter()
            .zip(raw)
            .fold(Vec3::ZERO, |w, (a, r)| w + *a * (f32::from(r) * k))
    }

    /// The raw rates a board mounted so would report for the base's angular velocity
    /// `w_rad_s` (base frame), saturating at the registers' range: what a simulated
    /// board answers.
    pub fn raw_from_rate(&self, w_rad_s: Vec3) -> [i16; 3] {
        let k = self.gyro_dps_per_unit.to_radians();
        self.axes.map(|a| {
            let units = w_rad_s.dot(a) / k;
            if units.is_finite() {
                units
                    .round()
                    .clamp(f32::from(i16::MIN), f32::from(i16::MAX)) as i16
            } else {
                0
            }
        })
    }
}

impl Default for Rig {
    /// An empty rig for building in code (`Rig { servos, ..Rig::default() }`): no servos,
    /// no latency, stop on fault, a `rest` pose of no values (fill it to match `servos`).
    fn default() -> Self {
        let mut poses = BTreeMap::new();
        poses.insert("rest".to_string(), Vec::new());
        Rig {
            name: "rig".to_string(),
            servos: Vec::new(),
            actuator_latency_ms: 0.0,
            on_fault: FaultPolicy::StopRig,
            poses,
            source: PathBuf::from("<in-memory>"),
            urdf: None,
            support: Support::Mounted,
            body: None,
            imu: None,
        }
    }
}

impl Rig {
    /// The servo called `name`, with its index.
    pub fn servo_by_name(&self, name: &str) -> Option<(usize, &Servo)> {
        self.servos.iter().enumerate().find(|(_, s)| s.name == name)
    }

    /// The rig's body model, or an error saying the rig file gives none (a physics
    /// simulation, balance or self-collision check needs it).
    pub fn require_body(&self) -> Result<&BodyModel, RigError> {
        self.body.as_ref().ok_or_else(|| {
            RigError::field(
                &self.source,
                "body",
                "the rig has no body (URDF <inertial>/<collision>, or mass_kg and capsules per link)",
            )
        })
    }

    /// Each servo's joint axis as a unit vector in its link's frame (rig order; +Z for a
    /// degenerate one): what every kinematic stage turns a joint about.
    pub fn joint_axes(&self) -> Vec<Vec3> {
        self.servos
            .iter()
            .map(|s| s.geometry.axis.normalize_or(Vec3::Z))
            .collect()
    }

    /// The rest pose (degrees per servo; all zeros unless the file gives one).
    pub fn rest_pose_deg(&self) -> Vec<f32> {
        match self.poses.get("rest") {
            Some(p) if p.len() == self.servos.len() => p.clone(),
            // A rig built in code may not have filled it: the convention is all zeros.
            _ => vec![0.0; self.servos.len()],
        }
    }

    /// The rest pose with every angle inside its servo's limits: the pose a rig can
    /// actually be commanded to and stand in at the start.
    pub fn rest_pose_in_limits_deg(&self) -> Vec<f32> {
        self.rest_pose_deg()
            .iter()
            .zip(&self.servos)
            .map(|(d, s)| s.clamp_deg(*d))
            .collect()
    }

    /// A named pose.
    pub fn pose_deg(&self, name: &str) -> Option<&[f32]> {
        self.poses.get(name).map(Vec::as_slice)
    }

    /// Whether every servo has a drive; if not, an error saying which do not and why.
    pub fn check_retargetable(&self) -> Result<(), RigError> {
        let undriven: Vec<&str> = self
            .servos
            .iter()
            .filter(|s| s.drive == Drive::None)
            .map(|s| s.name.as_str())
            .collect();
        if undriven.is_empty() {
            return Ok(());
        }
        let hint = if self.source.extension().and_then(|e| e.to_str()) == Some("urdf") {
            " (a bare URDF has joints but no mapping from the dancer: write a rig TOML with \
             `urdf = \"...\"` and a `drive` per servo)"
        } else {
            " (give each `[[servo]]` a `drive = { limb = ... }` or `drive = { joint = ..., axis = ... }`)"
        };
        Err(RigError::NotRetargetable {
            path: self.source.clone(),
            message: format!(
                "{} servo(s) have no drive: {}{hint}",
                undriven.len(),
                undriven.join(", ")
            ),
        })
    }

    /// Servo indices ordered so that every servo comes after its parent.
    pub fn kinematic_order(&self) -> Vec<usize> {
        let n = self.servos.len();
        let mut order = Vec::with_capacity(n);
        let mut placed = vec![false; n];
        // Validation guarantees the parent graph is a forest; bound the passes anyway.
        for _ in 0..=n {
            for i in 0..n {
                if placed[i] {
                    continue;
                }
                let ready = match self.servos[i].geometry.parent {
                    None => true,
                    Some(p) => p < n && placed[p],
                };
                if ready {
                    placed[i] = true;
                    order.push(i);
                }
            }
            if order.len() == n {
                break;
            }
        }
        order
    }
}

/// Field label for a servo: `servo "left_knee" (id 11)`.
pub(crate) fn servo_label(s: &Servo) -> String {
    format!("servo \"{}\" (id {})", s.name, s.id)
}

impl Rig {
    /// Check the rig's invariants: unique ids/names/PWM channels, `min_deg ≤ 0 ≤ max_deg`
    /// (0 = the SMPL rest pose; only when `zero_in_range`), positive finite velocity and
    /// acceleration limits, direction ±1, limits inside what the controller can command,
    /// poses of the right length within the limits, an acyclic mount tree, and limb
    /// groups of one or two chained servos with non-parallel axes.
    pub fn validate(&self, zero_in_range: bool) -> Result<(), RigError> {
        let path = self.source.as_path();
        let mut ids: HashMap<u8, &str> = HashMap::new();
        let mut names: HashMap<&str, u8> = HashMap::new();
        let mut channels: HashMap<(PwmKind, u8), &str> = HashMap::new();
        for s in &self.servos {
            let label = servo_label(s);
            let f = |name: &str| format!("{label}.{name}");
            if let Some(other) = ids.insert(s.id, &s.name) {
                return Err(RigError::field(
                    path,
                    f("id"),
                    format!("duplicate id {} (also servo \"{other}\")", s.id),
                ));
            }
            if self.imu.is_some_and(|m| m.id == s.id) {
                return Err(RigError::field(
                    path,
                    f("id"),
                    format!("id {} is the imu's too", s.id),
                ));
            }
            if names.insert(&s.name, s.id).is_some() {
                return Err(RigError::field(
                    path,
                    f("name"),
                    format!("duplicate name \"{}\"", s.name),
                ));
            }
            if s.name.is_empty() || s.name.contains(',') || s.name.contains('"') {
                return Err(RigError::field(
                    path,
                    f("name"),
                    "must be non-empty without commas or quotes (it is a CSV column)",
                ));
            }
            if let Controller::Pwm { kind, channel, .. } = s.controller {
                if let Some(other) = channels.insert((kind, channel), &s.name) {
                    return Err(RigError::field(
                        path,
                        f("controller.channel"),
                        format!(
                            "{} channel {channel} is also used by servo \"{other}\"",
                            kind.name()
                        ),
                    ));
                }
            }
            for (v, name) in [
                (s.min_deg, "min_deg"),
                (s.max_deg, "max_deg"),
                (s.zero_offset_deg, "zero_offset_deg"),
            ] {
                if !v.is_finite() {
                    return Err(RigError::field(path, f(name), "must be finite"));
                }
            }
            if s.min_deg > s.max_deg {
                return Err(RigError::field(
                    path,
                    f("min_deg"),
                    format!("min_deg {} > max_deg {}", s.min_deg, s.max_deg),
                ));
            }
            if zero_in_range && !(s.min_deg <= 0.0 && 0.0 <= s.max_deg) {
                return Err(RigError::field(
                    path,
                    f("min_deg"),
                    format!(
                        "[{}, {}] must contain 0 (the SMPL rest pose is every servo's zero)",
                        s.min_deg, s.max_deg
                    ),
                ));
            }
            if !(s.max_vel_deg_s.is_finite() && s.max_vel_deg_s > 0.0) {
                return Err(RigError::field(
                    path,
                    f("max_vel_deg_s"),
                    format!("must be positive, got {}", s.max_vel_deg_s),
                ));
            }
            if !(s.max_acc_deg_s2.is_finite() && s.max_acc_deg_s2 > 0.0) {
                return Err(RigError::field(
                    path,
                    f("max_acc_deg_s2"),
                    format!("must be positive, got {}", s.max_acc_deg_s2),
                ));
            }
            if s.direction != 1.0 && s.direction != -1.0 {
                return Err(RigError::field(
                    path,
                    f("direction"),
                    format!("must be 1 or -1, got {}", s.direction),
                ));
            }
            let (lo, hi) = s.controller.raw_range();
            for (deg, name) in [(s.min_deg, "min_deg"), (s.max_deg, "max_deg")] {
                let raw = s.deg_to_raw(deg);
                if !(lo..=hi).contains(&raw) {
                    return Err(RigError::field(path, f(name), format!("{deg}° is {raw:.0} in controller units, outside what {} accepts ({lo}..={hi})", s.controller.describe())));
                }
            }
        }
        for (pose, values) in &self.poses {
            let field = format!("poses.{pose}");
            if values.len() != self.servos.len() {
                return Err(RigError::field(
                    path,
                    field,
                    format!(
                        "has {} values, the rig has {} servos",
                        values.len(),
                        self.servos.len()
                    ),
                ));
            }
            for (v, s) in values.iter().zip(&self.servos) {
                if !(v.is_finite() && *v >= s.min_deg && *v <= s.max_deg) {
                    return Err(RigError::field(
                        path,
                        field,
                        format!(
                            "{v}° for servo \"{}\" is outside [{}, {}]",
                            s.name, s.min_deg, s.max_deg
                        ),
                    ));
                }
            }
        }
        if self.kinematic_order().len() != self.servos.len() {
            return Err(RigError::field(
                path,
                "servo.parent",
                "the servos' parents form a loop",
            ));
        }
        self.validate_limb_groups()?;
        self.validate_body()
    }

    /// The body model's own checks, and that a standing rig has a body with soles.
    fn validate_body(&self) -> Result<(), RigError> {
        let path = self.urdf.as_deref().unwrap_or(self.source.as_path());
        if let Some(b) = &self.body {
            let parents: Vec<Option<usize>> =
                self.servos.iter().map(|s| s.geometry.parent).collect();
            b.validate(&parents, path)?;
        }
        if self.support == Support::Standing
            && self.body.as_ref().is_none_or(|b| b.soles.is_empty())
        {
            return Err(RigError::field(
                &self.source,
                "support",
                "a standing rig needs a body (masses, geometry) and at least one [[sole]]",
            ));
        }
        Ok(())
    }

    /// Servo indices driving each limb, outermost first.
    pub fn limb_groups(&self) -> BTreeMap<Limb, Vec<usize>> {
        let mut groups: BTreeMap<Limb, Vec<usize>> = BTreeMap::new();
        for i in self.kinematic_order() {
            if let Drive::Limb { limb } = self.servos[i].drive {
                groups.entry(limb).or_default().push(i);
            }
        }
        groups
    }

    fn validate_limb_groups(&self) -> Result<(), RigError> {
        let path = self.source.as_path();
        for (limb, members) in self.limb_groups() {
            let first = &self.servos[members[0]];
            let field = format!("{}.drive", servo_label(first));
            if members.len() > 2 {
                return Err(RigError::field(path, field, format!("limb `{}` is driven by {} servos; at most 2 point a limb (drive a twist servo with `joint`/`axis`)", limb.name(), members.len())));
            }
            if let [a, b] = members[..] {
                let sb = &self.servos[b];
                if sb.geometry.parent != Some(a) {
                    return Err(RigError::field(path, format!("{}.parent", servo_label(sb)), format!("the two servos of limb `{}` must be chained (this one mounted on \"{}\")", limb.name(), first.name)));
                }
                let w1 = first.geometry.origin_rot * first.geometry.axis;
                let w2 = first.geometry.origin_rot * sb.geometry.origin_rot * sb.geometry.axis;
                if w1.cross(w2).length() < 0.1 {
                    return Err(RigError::field(path, format!("{}.axis", servo_label(sb)), format!("is (nearly) parallel to \"{}\"'s axis: the pair cannot point limb `{}`", first.name, limb.name())));
                }
            }
        }
        Ok(())
    }
}

/// Rotation matrix from URDF roll-pitch-yaw (fixed axes X, then Y, then Z:
/// `R = Rz(yaw) · Ry(pitch) · Rx(roll)`).
pub fn mat3_from_rpy(rpy: Vec3) -> Mat3 {
    Mat3::from_rotation_z(rpy.z) * Mat3::from_rotation_y(rpy.y) * Mat3::from_rotation_x(rpy.x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn servo(controller: Controller, direction: f32, offset: f32) -> Servo {
        Servo {
            id: 1,
            name: "s".into(),
            controller,
            zero_offset_deg: offset,
            direction,
            min_deg: -90.0,
            max_deg: 45.0,
            max_vel_deg_s: 300.0,
            max_acc_deg_s2: 3000.0,
            drive: Drive::None,
            geometry: JointGeometry::default(),
        }
    }

    #[test]
    fn dynamixel_conversion_round_trips_with_offset_and_direction() {
        let s = servo(
            Controller::Dynamixel {
                model: "XL430-W250".into(),
                ticks_per_rev: 4096,
                center_ticks: 2048,
            },
            -1.0,
            5.0,
        );
        // 90 deg reversed, +5 deg offset: 2048 + (-90 + 5) * 4096/360.
        let raw = s.deg_to_raw(90.0);
        assert!((raw - (2048.0 - 85.0 * 4096.0 / 360.0)).abs() < 1e-3);
        assert!((s.raw_to_deg(raw) - 90.0).abs() < 1e-4);
    }

    #[test]
    fn pwm_conversion_and_clamp() {
        let s = servo(
            Controller::Pwm {
                kind: PwmKind::Maestro,
                channel: 2,
                us_per_deg: 10.0,
                center_us: 1500.0,
            },
            1.0,
            0.0,
        );
        assert_eq!(s.deg_to_raw(-30.0), 1200.0);
        assert_eq!(s.raw_to_deg(1800.0), 30.0);
        assert_eq!(s.clamp_deg(100.0), 45.0);
        assert_eq!(s.clamp_deg(f32::NAN), 0.0);
        assert_eq!(s.clamp_deg(f32::NEG_INFINITY), -90.0);
    }

    #[test]
    fn defaults_build_a_valid_rig_in_code() {
        let servos = vec![
            Servo::default(),
            Servo {
                id: 2,
                name: "b".into(),
                ..Servo::default()
            },
        ];
        let rig = Rig {
            servos,
            ..Rig::default()
        };
        assert_eq!(rig.rest_pose_deg(), vec![0.0, 0.0]);
        let mut rig = rig;
        rig.poses.insert("rest".into(), vec![0.0, 0.0]);
        assert!(rig.validate(true).is_ok());
    }

    #[test]
    fn limb_names_round_trip() {
        for l in Limb::ALL {
            assert_eq!(Limb::from_name(l.name()), Some(l));
        }
        assert_eq!(Limb::from_name("left_wing"), None);
    }

    #[test]
    fn rpy_matches_urdf_fixed_axis_order() {
        // Roll 90° then yaw 90° (fixed axes): +Y goes to +Z under roll, stays +Z under yaw.
        let r = mat3_from_rpy(Vec3::new(
            std::f32::consts::FRAC_PI_2,
            0.0,
            std::f32::consts::FRAC_PI_2,
        ));
        let v = r * Vec3::Y;
        assert!((v - Vec3::Z).length() < 1e-6);
        // +X: roll keeps it, yaw 90° sends it to +Y.
        assert!((r * Vec3::X - Vec3::Y).length() < 1e-6);
    }
}
