//! The rig TOML format: parsing into [`Rig`] (validation is [`Rig::validate`]).
//!
//! ```toml
//! name = "humanoid20"
//! actuator_latency_ms = 30
//! on_fault = "stop"                 # or "drop"
//! urdf = "humanoid20.urdf"          # optional: geometry and limits from a URDF
//!
//! [defaults]                        # inherited by every [[servo]] (field by field)
//! controller = { type = "dynamixel", model = "XL430-W250", ticks_per_rev = 4096, center_ticks = 2048 }
//! max_vel_deg_s = 300
//! max_acc_deg_s2 = 3000
//!
//! [poses]                           # degrees per servo, in servo order
//! wave = [0, 0, 90, ...]
//!
//! [[servo]]
//! id = 3
//! name = "left_shoulder_roll"
//! min_deg = -100
//! max_deg = 180
//! drive = { limb = "left_upper_arm" }          # direction matching
//! # drive = { joint = "left_hip", axis = "y" } # twist of a joint's local rotation
//! # without a URDF, the geometry:
//! parent = "..."                    # servo this one is mounted on (default: the trunk)
//! origin_xyz = [0.08, 0.25, 0]      # m, in the parent's frame
//! origin_rpy = [0, 0, 0]            # rad
//! axis = [0, 0, 1]
//! tip_xyz = [0.2, 0, 0]             # end of the limb, in this servo's frame
//! # with a URDF: joint = "l_sho_roll" (default: the servo name)
//! # the body, without a URDF (with one, from its <inertial>/<collision>):
//! mass_kg = 0.12
//! com_xyz = [0.1, 0, 0]             # default: the capsules' centroid
//! capsules = [{ from = [0.02, 0, 0], to = [0.18, 0, 0], radius = 0.02 }]
//! stall_torque_nm = 1.4             # the servo's motor (default: [defaults], or the
//! no_load_rpm = 57                  # datasheet of a known model, e.g. XL430-W250)
//! ```
//!
//! The body (rig-wide):
//! ```toml
//! support = "standing"              # or "mounted" (the default): base fixed to a stand
//! [base]                            # the trunk, without a URDF: mass_kg, com_xyz, capsules
//! mass_kg = 0.5
//! [[sole]]                          # standing rigs: a flat sole under a foot servo's link
//! servo = "left_ankle_roll"
//! heel_m = 0.025                    # behind the ankle axis
//! toe_m = 0.065                     # ahead of it
//! width_m = 0.05
//! below_m = 0.024                   # the sole's bottom under the ankle axis
//! # ankle_xyz = [0, 0, 0]           # a point on the ankle axis in the link frame
//! [imu]                             # optional: a rate gyro on the base, on the servo bus
//! id = 200                          # its Protocol 2.0 id
//! gyro_address = 32                 # three int16 rates (x, y, z), little endian
//! gyro_dps_per_unit = 0.061         # deg/s per unit (here ±2000 deg/s over ±32768)
//! axes = ["x", "y", "z"]            # the base axis each sensor axis points along
//! damping_s = 0.05                  # standing rigs: ankle gyro damping gain (0 = off)
//! ```
//!
//! PWM servos: `controller = { type = "pwm", kind = "maestro", channel = 3, us_per_deg = 10, center_us = 1500 }`.

use crate::body::{capsule_mass_properties, Actuator, BodyLink, BodyModel, Capsule, Sole, Support};
use crate::rig::{
    mat3_from_rpy, servo_label, smpl_joint_index, Controller, Drive, FaultPolicy, Imu,
    JointGeometry, Limb, LimbVector, PwmKind, Rig, Servo,
};
use crate::rig_error::{line_col, RigError};
use crate::skeleton::Joint;
use crate::urdf::{JointKind, Urdf};
use glam::Vec3;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigToml {
    name: String,
    actuator_latency_ms: Option<f32>,
    on_fault: Option<String>,
    urdf: Option<String>,
    #[serde(default)]
    defaults: DefaultsToml,
    #[serde(default)]
    poses: BTreeMap<String, Vec<f32>>,
    #[serde(rename = "servo", default)]
    servos: Vec<ServoToml>,
    support: Option<String>,
    base: Option<LinkBodyToml>,
    #[serde(rename = "sole", default)]
    soles: Vec<SoleToml>,
    imu: Option<ImuToml>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ImuToml {
    id: u8,
    gyro_address: u16,
    gyro_dps_per_unit: f32,
    axes: [String; 3],
    damping_s: Option<f32>,
}

fn build_imu(t: ImuToml, path: &Path) -> Result<Imu, RigError> {
    if !(1..=252).contains(&t.id) {
        return Err(RigError::field(
            path,
            "imu.id",
            format!("{} is outside 1..=252", t.id),
        ));
    }
    if !(t.gyro_dps_per_unit.is_finite() && t.gyro_dps_per_unit > 0.0) {
        return Err(RigError::field(
            path,
            "imu.gyro_dps_per_unit",
            format!("{} must be a positive number", t.gyro_dps_per_unit),
        ));
    }
    let mut axes = [Vec3::ZERO; 3];
    for (k, name) in t.axes.iter().enumerate() {
        axes[k] = parse_axis_name(name).ok_or_else(|| {
            RigError::field(
                path,
                "imu.axes",
                format!("`{name}` is not an axis (x, y, z, with an optional sign)"),
            )
        })?;
    }
    if axes[0].cross(axes[1]).dot(axes[2]).abs() < 0.5 {
        return Err(RigError::field(
            path,
            "imu.axes",
            "the three sensor axes must point along three different base axes",
        ));
    }
    let damping_s = t.damping_s.unwrap_or(crate::stabilizer::DEFAULT_GAIN_S);
    if !(damping_s.is_finite() && (0.0..=0.5).contains(&damping_s)) {
        return Err(RigError::field(
            path,
            "imu.damping_s",
            format!("{damping_s} is outside 0..=0.5 (0 turns the damping off)"),
        ));
    }
    Ok(Imu {
        id: t.id,
        gyro_address: t.gyro_address,
        gyro_dps_per_unit: t.gyro_dps_per_unit,
        axes,
        damping_s,
    })
}

#[derive(Debug, Default, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct LinkBodyToml {
    mass_kg: Option<f32>,
    com_xyz: Option<[f32; 3]>,
    capsules: Option<Vec<CapsuleToml>>,
}

impl LinkBodyToml {
    fn is_given(&self) -> bool {
        self.mass_kg.is_some() || self.com_xyz.is_some() || self.capsules.is_some()
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CapsuleToml {
    from: [f32; 3],
    to: [f32; 3],
    radius: f32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SoleToml {
    servo: String,
    heel_m: f32,
    toe_m: f32,
    width_m: f32,
    below_m: f32,
    ankle_xyz: Option<[f32; 3]>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct DefaultsToml {
    controller: Option<ControllerToml>,
    max_vel_deg_s: Option<f32>,
    max_acc_deg_s2: Option<f32>,
    stall_torque_nm: Option<f32>,
    no_load_rpm: Option<f32>,
}

#[derive(Debug, Default, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerToml {
    #[serde(rename = "type")]
    kind: Option<String>,
    model: Option<String>,
    ticks_per_rev: Option<u32>,
    center_ticks: Option<i32>,
    #[serde(rename = "kind")]
    pwm_kind: Option<String>,
    channel: Option<u8>,
    us_per_deg: Option<f32>,
    center_us: Option<f32>,
}

impl ControllerToml {
    /// `self` over `base`, field by field.
    fn over(self, base: &ControllerToml) -> ControllerToml {
        ControllerToml {
            kind: self.kind.or_else(|| base.kind.clone()),
            model: self.model.or_else(|| base.model.clone()),
            ticks_per_rev: self.ticks_per_rev.or(base.ticks_per_rev),
            center_ticks: self.center_ticks.or(base.center_ticks),
            pwm_kind: self.pwm_kind.or_else(|| base.pwm_kind.clone()),
            channel: self.channel.or(base.channel),
            us_per_deg: self.us_per_deg.or(base.us_per_deg),
            center_us: self.center_us.or(base.center_us),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DriveToml {
    limb: Option<String>,
    joint: Option<String>,
    axis: Option<String>,
    from: Option<String>,
    scale: Option<f32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ServoToml {
    id: u8,
    name: String,
    controller: Option<ControllerToml>,
    zero_offset_deg: Option<f32>,
    direction: Option<f32>,
    min_deg: Option<f32>,
    max_deg: Option<f32>,
    max_vel_deg_s: Option<f32>,
    max_acc_deg_s2: Option<f32>,
    drive: Option<DriveToml>,
    parent: Option<String>,
    origin_xyz: Option<[f32; 3]>,
    origin_rpy: Option<[f32; 3]>,
    axis: Option<[f32; 3]>,
    tip_xyz: Option<[f32; 3]>,
    joint: Option<String>,
    mass_kg: Option<f32>,
    com_xyz: Option<[f32; 3]>,
    capsules: Option<Vec<CapsuleToml>>,
    stall_torque_nm: Option<f32>,
    no_load_rpm: Option<f32>,
}

fn parse_axis_name(s: &str) -> Option<Vec3> {
    let (sign, rest) = match s.strip_prefix('-') {
        Some(r) => (-1.0, r),
        None => (1.0, s.strip_prefix('+').unwrap_or(s)),
    };
    let v = match rest {
        "x" | "X" => Vec3::X,
        "y" | "Y" => Vec3::Y,
        "z" | "Z" => Vec3::Z,
        _ => return None,
    };
    Some(v * sign)
}

fn build_controller(c: ControllerToml, path: &Path, label: &str) -> Result<Controller, RigError> {
    let f = |name: &str| format!("{label}.controller.{name}");
    let missing = |name: &str| RigError::field(path, f(name), "missing (and no [defaults] value)");
    match c.kind.as_deref() {
        Some("dynamixel") => {
            let ticks = c.ticks_per_rev.unwrap_or(4096);
            if ticks < 2 {
                return Err(RigError::field(
                    path,
                    f("ticks_per_rev"),
                    "must be at least 2",
                ));
            }
            Ok(Controller::Dynamixel {
                model: c.model.ok_or_else(|| missing("model"))?,
                ticks_per_rev: ticks,
                center_ticks: c.center_ticks.unwrap_or((ticks / 2) as i32),
            })
        }
        Some("pwm") => {
            let kind = match c.pwm_kind.as_deref() {
                Some("maestro") => PwmKind::Maestro,
                Some("ssc32") => PwmKind::Ssc32,
                Some(k) => {
                    return Err(RigError::field(
                        path,
                        f("kind"),
                        format!("unknown PWM controller `{k}` (expected maestro or ssc32)"),
                    ))
                }
                None => return Err(missing("kind")),
            };
            let us_per_deg = c.us_per_deg.ok_or_else(|| missing("us_per_deg"))?;
            if !(us_per_deg.is_finite() && us_per_deg > 0.0) {
                return Err(RigError::field(
                    path,
                    f("us_per_deg"),
                    format!("must be positive, got {us_per_deg}"),
                ));
            }
            let center_us = c.center_us.unwrap_or(1500.0);
            if !center_us.is_finite() {
                return Err(RigError::field(path, f("center_us"), "must be finite"));
            }
            Ok(Controller::Pwm {
                kind,
                channel: c.channel.ok_or_else(|| missing("channel"))?,
                us_per_deg,
                center_us,
            })
        }
        Some(t) => Err(RigError::field(
            path,
            f("type"),
            format!("unknown controller type `{t}` (expected dynamixel or pwm)"),
        )),
        None => Err(missing("type")),
    }
}

fn build_drive(d: Option<DriveToml>, path: &Path, label: &str) -> Result<Drive, RigError> {
    let Some(d) = d else {
        return Ok(Drive::None);
    };
    let f = |name: &str| format!("{label}.drive.{name}");
    match (d.limb, d.joint) {
        (Some(_), Some(_)) => Err(RigError::field(
            path,
            format!("{label}.drive"),
            "give either `limb` or `joint`, not both",
        )),
        (None, None) => Err(RigError::field(
            path,
            format!("{label}.drive"),
            "needs `limb = \"…\"` or `joint = \"…\", axis = \"…\"`",
        )),
        (Some(limb), None) => {
            if d.axis.is_some() || d.from.is_some() || d.scale.is_some() {
                return Err(RigError::field(path, format!("{label}.drive"), "a limb drive takes no axis/from/scale (the servo's geometry says how it moves the limb)"));
            }
            let limb = Limb::from_name(&limb).ok_or_else(|| {
                let known: Vec<&str> = Limb::ALL.iter().map(|l| l.name()).collect();
                RigError::field(
                    path,
                    f("limb"),
                    format!("unknown limb `{limb}` (known: {})", known.join(", ")),
                )
            })?;
            Ok(Drive::Limb { limb })
        }
        (None, Some(joint)) => {
            let j = smpl_joint_index(&joint).ok_or_else(|| {
                RigError::field(
                    path,
                    f("joint"),
                    format!(
                        "unknown SMPL joint `{joint}` (known: {})",
                        Joint::ALL.map(Joint::name).join(", ")
                    ),
                )
            })?;
            let axis_s = d.axis.ok_or_else(|| {
                RigError::field(path, f("axis"), "missing (x, y, z, -x, -y or -z)")
            })?;
            let axis = parse_axis_name(&axis_s).ok_or_else(|| {
                RigError::field(
                    path,
                    f("axis"),
                    format!("unknown axis `{axis_s}` (expected x, y, z, -x, -y or -z)"),
                )
            })?;
            let from = match d.from {
                None => crate::skeleton::PARENTS[j].unwrap_or(j),
                Some(name) => smpl_joint_index(&name).ok_or_else(|| {
                    RigError::field(path, f("from"), format!("unknown SMPL joint `{name}`"))
                })?,
            };
            let scale = d.scale.unwrap_or(1.0);
            if !scale.is_finite() {
                return Err(RigError::field(path, f("scale"), "must be finite"));
            }
            Ok(Drive::Twist {
                joint: j,
                from,
                axis,
                scale,
            })
        }
    }
}

/// The body of a rig without a URDF: `[base]` and each servo's `mass_kg`, `com_xyz`,
/// `capsules`; `None` when none is given, an error when only some links have a mass.
fn toml_body(
    base: &LinkBodyToml,
    servos: &[Servo],
    bodies: &[LinkBodyToml],
    path: &Path,
) -> Result<Option<BodyModel>, RigError> {
    if !base.is_given() && !bodies.iter().any(LinkBodyToml::is_given) {
        return Ok(None);
    }
    let parts = std::iter::once(("base".to_string(), None, base)).chain(
        servos
            .iter()
            .enumerate()
            .zip(bodies)
            .map(|((i, s), b)| (servo_label(s), Some(i), b)),
    );
    let mut links = Vec::with_capacity(servos.len() + 1);
    for (label, servo, b) in parts {
        let f = |name: &str| format!("{label}.{name}");
        let mass_kg = b.mass_kg.ok_or_else(|| {
            RigError::field(
                path,
                f("mass_kg"),
                "missing (the rig gives a body, so every link, [base] included, needs a mass)",
            )
        })?;
        let capsules: Vec<Capsule> = b
            .capsules
            .iter()
            .flatten()
            .map(|c| Capsule {
                a: Vec3::from(c.from),
                b: Vec3::from(c.to),
                radius: c.radius,
            })
            .collect();
        let (com, inertia) = capsule_mass_properties(mass_kg, &capsules, b.com_xyz.map(Vec3::from));
        let (name, parent, origin_in_parent) = match servo {
            None => ("base".to_string(), None, Vec3::ZERO),
            Some(i) => (
                servos[i].name.clone(),
                Some(servos[i].geometry.parent.map_or(0, |p| p + 1)),
                servos[i].geometry.origin_xyz,
            ),
        };
        links.push(BodyLink {
            name,
            servo,
            parent,
            mass_kg,
            com,
            inertia,
            capsules,
            actuator: None,
            origin_in_parent,
        });
    }
    Ok(Some(BodyModel {
        links,
        soles: Vec::new(),
    }))
}

/// Reads the URDF a rig TOML names (`urdf = "…"`, as written): its text and the path it
/// is known by in messages.
pub(crate) type UrdfReader<'a> = &'a dyn Fn(&str) -> Result<(String, PathBuf), RigError>;

/// Parse a rig TOML (see the module doc); `read_urdf` fetches a referenced URDF, `origin`
/// names the file.
pub(crate) fn parse_rig_toml(
    text: &str,
    read_urdf: UrdfReader,
    origin: &Path,
) -> Result<Rig, RigError> {
    let raw: RigToml = toml::from_str(text).map_err(|e| {
        let (line, column) = e.span().map_or((0, 0), |s| line_col(text, s.start));
        RigError::Toml {
            path: origin.to_path_buf(),
            line,
            column,
            message: e.message().replace('\n', " ").trim().to_string(),
        }
    })?;
    let path = origin;
    let on_fault = match raw.on_fault.as_deref() {
        None | Some("stop") => FaultPolicy::StopRig,
        Some("drop") => FaultPolicy::Drop,
        Some(o) => {
            return Err(RigError::field(
                path,
                "on_fault",
                format!("unknown policy `{o}` (expected drop or stop)"),
            ))
        }
    };
    let latency = raw.actuator_latency_ms.unwrap_or(0.0);
    if !(latency.is_finite() && (0.0..=1000.0).contains(&latency)) {
        return Err(RigError::field(
            path,
            "actuator_latency_ms",
            format!("must be within 0..=1000 ms, got {latency}"),
        ));
    }
    if raw.servos.is_empty() {
        return Err(RigError::field(path, "servo", "the rig has no [[servo]]"));
    }

    let urdf = match &raw.urdf {
        None => None,
        Some(rel) => {
            let (text, upath) = read_urdf(rel)?;
            Some((Urdf::parse(&text, &upath)?, upath))
        }
    };
    let urdf_names: Vec<String> = raw
        .servos
        .iter()
        .map(|s| s.joint.clone().unwrap_or_else(|| s.name.clone()))
        .collect();
    let urdf_geometry = urdf.as_ref().map(|(u, _)| {
        let names: Vec<&str> = urdf_names.iter().map(String::as_str).collect();
        u.servo_geometry(&names)
    });

    let defaults_ctrl = raw.defaults.controller.clone().unwrap_or_default();
    let names: Vec<String> = raw.servos.iter().map(|s| s.name.clone()).collect();
    let mut servo_bodies = Vec::with_capacity(raw.servos.len());
    let mut actuators = Vec::with_capacity(raw.servos.len());
    let mut servos = Vec::with_capacity(raw.servos.len());
    for (k, mut s) in raw.servos.into_iter().enumerate() {
        servo_bodies.push(LinkBodyToml {
            mass_kg: s.mass_kg,
            com_xyz: s.com_xyz,
            capsules: s.capsules.take(),
        });
        actuators.push((s.stall_torque_nm, s.no_load_rpm));
        let label = format!("servo \"{}\" (id {})", s.name, s.id);
        let f = |name: &str| format!("{label}.{name}");
        let controller = build_controller(
            s.controller.unwrap_or_default().over(&defaults_ctrl),
            path,
            &label,
        )?;
        let drive = build_drive(s.drive, path, &label)?;
        let (mut min_deg, mut max_deg, mut max_vel) = (s.min_deg, s.max_deg, s.max_vel_deg_s);
        let geometry = match (&urdf, &urdf_geometry) {
            (Some((u, upath)), Some(geoms)) => {
                for (given, name) in [
                    (s.parent.is_some(), "parent"),
                    (s.origin_xyz.is_some(), "origin_xyz"),
                    (s.origin_rpy.is_some(), "origin_rpy"),
                    (s.axis.is_some(), "axis"),
                ] {
                    if given {
                        return Err(RigError::field(
                            path,
                            f(name),
                            format!("comes from the URDF {}; remove it here", upath.display()),
                        ));
                    }
                }
                let jname = &urdf_names[k];
                let j = u.joint(jname).ok_or_else(|| {
                    RigError::field(
                        path,
                        f("joint"),
                        format!("no joint `{jname}` in {}", upath.display()),
                    )
                })?;
                if !matches!(j.kind, JointKind::Revolute | JointKind::Continuous) {
                    return Err(RigError::field(
                        path,
                        f("joint"),
                        format!(
                            "URDF joint `{jname}` is {:?}, not revolute/continuous",
                            j.kind
                        ),
                    ));
                }
                if j.mimic.is_some() {
                    return Err(RigError::field(path, f("joint"), format!("URDF joint `{jname}` mimics another joint; it is not independently driven")));
                }
                if let Some(lim) = j.limit.filter(|_| j.kind == JointKind::Revolute) {
                    let (lo, hi) = (lim.lower.to_degrees() as f32, lim.upper.to_degrees() as f32);
                    let lo = min_deg.map_or(Ok(lo), |m| {
                        if m < lo - 1e-3 {
                            Err(RigError::field(
                                path,
                                f("min_deg"),
                                format!(
                                    "{m} is below the URDF limit {lo} of joint `{jname}` ({})",
                                    upath.display()
                                ),
                            ))
                        } else {
                            Ok(m)
                        }
                    })?;
                    let hi = max_deg.map_or(Ok(hi), |m| {
                        if m > hi + 1e-3 {
                            Err(RigError::field(
                                path,
                                f("max_deg"),
                                format!(
                                    "{m} is above the URDF limit {hi} of joint `{jname}` ({})",
                                    upath.display()
                                ),
                            ))
                        } else {
                            Ok(m)
                        }
                    })?;
                    min_deg = Some(lo);
                    max_deg = Some(hi);
                    let uvel = lim.velocity.to_degrees() as f32;
                    if uvel > 0.0 {
                        max_vel = Some(match max_vel {
                            Some(v) if v > uvel + 1e-3 => {
                                return Err(RigError::field(path, f("max_vel_deg_s"), format!("{v} is above the URDF velocity limit {uvel} of joint `{jname}`")))
                            }
                            Some(v) => v,
                            None => uvel,
                        });
                    }
                }
                let mut g = geoms[k].clone().unwrap_or_default();
                // The URDF's default tip is a point (the next joint's origin): right for
                // bone limbs, meaningless for frame limbs (a facing direction).
                if let Drive::Limb { limb } = drive {
                    if matches!(limb.vector(), LimbVector::FrameAxis(..)) {
                        g.tip_xyz = None;
                    }
                }
                if let Some(t) = s.tip_xyz {
                    g.tip_xyz = Some(Vec3::from(t));
                }
                g
            }
            _ => {
                if s.joint.is_some() {
                    return Err(RigError::field(
                        path,
                        f("joint"),
                        "names a URDF joint, but the rig has no `urdf = \"…\"`",
                    ));
                }
                let parent = match &s.parent {
                    None => None,
                    Some(p) => Some(names.iter().position(|n| n == p).ok_or_else(|| {
                        RigError::field(path, f("parent"), format!("no servo named `{p}`"))
                    })?),
                };
                let axis = match (s.axis, &drive) {
                    (Some(a), _) => Vec3::from(a),
                    (None, Drive::Twist { axis, .. }) => *axis,
                    (None, Drive::Limb { .. }) => {
                        return Err(RigError::field(
                            path,
                            f("axis"),
                            "required for a limb drive (or take the geometry from a URDF)",
                        ))
                    }
                    (None, Drive::None) => Vec3::Z,
                };
                let finite = |v: [f32; 3]| v.iter().all(|x| x.is_finite());
                for (v, name) in [
                    (s.origin_xyz, "origin_xyz"),
                    (s.origin_rpy, "origin_rpy"),
                    (s.tip_xyz, "tip_xyz"),
                ] {
                    if v.is_some_and(|v| !finite(v)) {
                        return Err(RigError::field(
                            path,
                            f(name),
                            "must be three finite numbers",
                        ));
                    }
                }
                if !(axis.is_finite() && axis.length() > 1e-6) {
                    return Err(RigError::field(
                        path,
                        f("axis"),
                        "must be a non-zero finite vector",
                    ));
                }
                JointGeometry {
                    parent,
                    origin_xyz: s.origin_xyz.map_or(Vec3::ZERO, Vec3::from),
                    origin_rot: mat3_from_rpy(s.origin_rpy.map_or(Vec3::ZERO, Vec3::from)),
                    axis: axis.normalize(),
                    tip_xyz: s.tip_xyz.map(Vec3::from),
                    urdf_joint: None,
                }
            }
        };
        let min_deg = min_deg.ok_or_else(|| RigError::field(path, f("min_deg"), "missing"))?;
        let max_deg = max_deg.ok_or_else(|| RigError::field(path, f("max_deg"), "missing"))?;
        let max_vel_deg_s = max_vel.or(raw.defaults.max_vel_deg_s).ok_or_else(|| {
            RigError::field(
                path,
                f("max_vel_deg_s"),
                "missing (and no [defaults] value)",
            )
        })?;
        let max_acc_deg_s2 = s
            .max_acc_deg_s2
            .or(raw.defaults.max_acc_deg_s2)
            .ok_or_else(|| {
                RigError::field(
                    path,
                    f("max_acc_deg_s2"),
                    "missing (and no [defaults] value)",
                )
            })?;
        servos.push(Servo {
            id: s.id,
            name: s.name,
            controller,
            zero_offset_deg: s.zero_offset_deg.unwrap_or(0.0),
            direction: s.direction.unwrap_or(1.0),
            min_deg,
            max_deg,
            max_vel_deg_s,
            max_acc_deg_s2,
            drive,
            geometry,
        });
    }

    let support = match raw.support.as_deref() {
        None | Some("mounted") => Support::Mounted,
        Some("standing") => Support::Standing,
        Some(o) => {
            return Err(RigError::field(
                path,
                "support",
                format!("unknown support `{o}` (expected standing or mounted)"),
            ))
        }
    };
    let imu = raw.imu.map(|t| build_imu(t, path)).transpose()?;
    let base_body = raw.base.unwrap_or_default();
    let mut body = match &urdf {
        Some((u, upath)) => {
            let given = std::iter::once(("base".to_string(), &base_body))
                .chain(
                    servos
                        .iter()
                        .zip(&servo_bodies)
                        .map(|(s, b)| (servo_label(s), b)),
                )
                .find(|(_, b)| b.is_given());
            if let Some((label, _)) = given {
                return Err(RigError::field(
                    path,
                    format!("{label}.mass_kg"),
                    format!(
                        "the body comes from the URDF {} (<inertial>, <collision>); remove it here",
                        upath.display()
                    ),
                ));
            }
            let names: Vec<&str> = urdf_names.iter().map(String::as_str).collect();
            let geoms: Vec<JointGeometry> = servos.iter().map(|s| s.geometry.clone()).collect();
            u.body_model(&names, &geoms)
        }
        None => toml_body(&base_body, &servos, &servo_bodies, path)?,
    };
    if let Some(b) = body.as_mut() {
        for (k, s) in servos.iter().enumerate() {
            let (torque, rpm) = actuators[k];
            let model_default = match &s.controller {
                Controller::Dynamixel { model, .. } => Actuator::for_model(model),
                Controller::Pwm { .. } => None,
            };
            let torque = torque.or(raw.defaults.stall_torque_nm);
            let rpm = rpm.or(raw.defaults.no_load_rpm);
            let actuator = match (torque, rpm) {
                (Some(t), Some(r)) => Some(Actuator {
                    stall_torque_nm: t,
                    no_load_speed_deg_s: r * 6.0,
                }),
                (None, None) => model_default,
                (Some(t), None) => model_default.map(|a| Actuator {
                    stall_torque_nm: t,
                    ..a
                }),
                (None, Some(r)) => model_default.map(|a| Actuator {
                    no_load_speed_deg_s: r * 6.0,
                    ..a
                }),
            };
            if let Some(l) = b.links.get_mut(BodyModel::link_of_servo(k)) {
                l.actuator = actuator;
                l.name = s.name.clone();
            }
        }
    }
    for (k, sole) in raw.soles.into_iter().enumerate() {
        let f = |name: &str| format!("sole[{k}].{name}");
        let Some(b) = body.as_mut() else {
            return Err(RigError::field(
                path,
                f("servo"),
                "a sole needs the rig's body (URDF <inertial>s, or mass_kg per link)",
            ));
        };
        let i = names.iter().position(|n| *n == sole.servo).ok_or_else(|| {
            RigError::field(path, f("servo"), format!("no servo named `{}`", sole.servo))
        })?;
        b.soles.push(Sole {
            link: BodyModel::link_of_servo(i),
            ankle: sole.ankle_xyz.map_or(Vec3::ZERO, Vec3::from),
            heel_m: sole.heel_m,
            toe_m: sole.toe_m,
            width_m: sole.width_m,
            below_m: sole.below_m,
        });
    }

    let n = servos.len();
    let mut poses = raw.poses;
    poses
        .entry("rest".to_string())
        .or_insert_with(|| vec![0.0; n]);
    let rig = Rig {
        name: raw.name,
        servos,
        actuator_latency_ms: latency,
        on_fault,
        poses,
        source: origin.to_path_buf(),
        urdf: urdf.map(|(_, p)| p),
        support,
        body,
        imu,
    };
    rig.validate(true)?;
    Ok(rig)
}
