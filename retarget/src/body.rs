//! The rig as a physical body: per link its mass, centre of mass, inertia and collision
//! capsules; the soles a standing rig stands on; each servo's torque and speed.
//!
//! Links are indexed like this everywhere: link 0 is the base link (the trunk), link
//! `i + 1` is what servo `i` moves (its URDF child link, with every link hanging off it
//! by fixed or unlisted joints merged in). A link's frame is its servo's frame after the
//! servo's own rotation (`RigKinematics::forward` in the `mapping` module; its
//! `link_poses` gives every link's world frame), so everything here is
//! in that frame: Y up, facing +Z, left = +X at the zero pose, metres, kilograms.
//!
//! Where the numbers come from: a URDF's `<inertial>` and `<collision>` elements (see
//! [`crate::urdf`] for the capsule convention), or the rig TOML's `[base]` and per-servo
//! `mass_kg` / `com_xyz` / `capsules` when there is no URDF; soles, `support` and the
//! servos' torque from the TOML. Balance, self-collision and the physics-simulated rig all
//! read this one model.

use crate::rig_error::RigError;
use glam::{Mat3, Vec3};
use std::path::Path;

/// Forward kinematics of a rig's servos: what [`BodyModel::link_poses`] needs
/// (implemented by `mapping::RigKinematics`; a trait so this module does not depend on
/// the retargeting one).
pub trait ServoFrames {
    /// Every link's world rotation and origin, link 0 the base at (`base_rot`,
    /// `base_pos`), link `i + 1` servo `i`'s, for `angles_deg`.
    fn link_poses(
        &self,
        base_rot: Mat3,
        base_pos: Vec3,
        angles_deg: &[f32],
        rot: &mut [Mat3],
        pos: &mut [Vec3],
    );
}

/// Whether a rig stands on the floor on its soles or is fixed to a stand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Support {
    /// The rig stands on its soles; its base is free (it can fall).
    Standing,
    /// The rig's base is fixed to the world (a puppet, a torso on a stand).
    #[default]
    Mounted,
}

impl Support {
    /// The name used in rig files (`standing`, `mounted`).
    pub fn name(self) -> &'static str {
        match self {
            Support::Standing => "standing",
            Support::Mounted => "mounted",
        }
    }
}

/// A capsule: every point within `radius` of the segment `a`–`b` (link frame, metres).
/// `a == b` is a sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// One end of the segment.
    pub a: Vec3,
    /// The other end.
    pub b: Vec3,
    /// Radius (> 0).
    pub radius: f32,
}

impl Capsule {
    /// The nearest point of the segment to `p`.
    pub fn closest_on_segment(&self, p: Vec3) -> Vec3 {
        let d = self.b - self.a;
        let len2 = d.length_squared();
        if len2 < 1e-18 {
            return self.a;
        }
        let t = ((p - self.a).dot(d) / len2).clamp(0.0, 1.0);
        self.a + d * t
    }

    /// Whether `p` lies inside the capsule (surface included).
    pub fn contains(&self, p: Vec3) -> bool {
        (p - self.closest_on_segment(p)).length() <= self.radius + 1e-6
    }

    /// The segment's length (the caps not counted).
    pub fn length(&self) -> f32 {
        (self.b - self.a).length()
    }

    /// Volume (m³): the cylinder plus the two hemispheres.
    pub fn volume(&self) -> f32 {
        let r = self.radius;
        std::f32::consts::PI * r * r * (self.length() + 4.0 / 3.0 * r)
    }

    /// The middle of the segment (the capsule's centroid).
    pub fn center(&self) -> Vec3 {
        (self.a + self.b) * 0.5
    }

    /// Inertia tensor (kg·m², link frame) about the centroid of a uniform solid capsule
    /// of mass `mass_kg`.
    pub fn inertia(&self, mass_kg: f32) -> Mat3 {
        let r = self.radius;
        let h = self.length();
        let u = if h > 1e-9 {
            (self.b - self.a) / h
        } else {
            Vec3::Y
        };
        let vc = std::f32::consts::PI * r * r * h;
        let vs = 4.0 / 3.0 * std::f32::consts::PI * r * r * r;
        let mc = mass_kg * vc / (vc + vs);
        let ms = mass_kg * vs / (vc + vs);
        let axial = mc * r * r / 2.0 + ms * 2.0 * r * r / 5.0;
        let perp = mc * (r * r / 4.0 + h * h / 12.0)
            + ms * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0);
        let uu = outer(u, u);
        (Mat3::IDENTITY - uu) * perp + uu * axial
    }
}

/// `a bᵀ`.
fn outer(a: Vec3, b: Vec3) -> Mat3 {
    Mat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// The parallel-axis term: the inertia of a point mass `m` at offset `d`.
pub(crate) fn point_inertia(m: f32, d: Vec3) -> Mat3 {
    (Mat3::IDENTITY * d.length_squared() - outer(d, d)) * m
}

/// A flat sole under a foot link: a rectangle in the link's X–Z plane, `below_m` under
/// the ankle axis point `ankle`, from `heel_m` behind it (−Z) to `toe_m` ahead (+Z),
/// `width_m` wide (centred on the ankle in X). The sole's outward normal is the link's −Y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sole {
    /// The foot link (index into [`BodyModel::links`]).
    pub link: usize,
    /// A point on the ankle axis, in the foot link's frame (usually its origin).
    pub ankle: Vec3,
    /// Heel distance behind the ankle axis (m).
    pub heel_m: f32,
    /// Toe distance ahead of the ankle axis (m).
    pub toe_m: f32,
    /// Width (m).
    pub width_m: f32,
    /// Depth of the sole's bottom under the ankle axis (m).
    pub below_m: f32,
}

impl Sole {
    /// The four corners of the sole's bottom face, in the foot link's frame:
    /// heel-right, heel-left, toe-left, toe-right (counter-clockwise seen from above).
    pub fn corners(&self) -> [Vec3; 4] {
        let y = self.ankle.y - self.below_m;
        let (x0, x1) = (
            self.ankle.x - self.width_m / 2.0,
            self.ankle.x + self.width_m / 2.0,
        );
        let (z0, z1) = (self.ankle.z - self.heel_m, self.ankle.z + self.toe_m);
        [
            Vec3::new(x0, y, z0),
            Vec3::new(x1, y, z0),
            Vec3::new(x1, y, z1),
            Vec3::new(x0, y, z1),
        ]
    }

    /// The centre of the sole's bottom face, in the foot link's frame.
    pub fn center(&self) -> Vec3 {
        Vec3::new(
            self.ankle.x,
            self.ankle.y - self.below_m,
            self.ankle.z + (self.toe_m - self.heel_m) / 2.0,
        )
    }

    /// Half extents of the sole rectangle: (half width along X, half length along Z).
    pub fn half_extents(&self) -> (f32, f32) {
        (self.width_m / 2.0, (self.heel_m + self.toe_m) / 2.0)
    }
}

/// What a servo can do against a load: the torque and speed of its motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuator {
    /// Torque at stall (N·m): the most the position loop can push with.
    pub stall_torque_nm: f32,
    /// Speed with no load (°/s): torque falls linearly to zero here.
    pub no_load_speed_deg_s: f32,
}

/// PWM at full duty on the Dynamixel X series (Goal PWM limit 885).
pub const FULL_PWM: f32 = 885.0;
/// The XL430-W250's factory Position P Gain.
pub const FACTORY_POSITION_P_GAIN: f32 = 640.0;
/// The Position P Gain mathdance takes an X-series servo of a standing rig to run at:
/// 4 × factory (full duty at 44 ticks, 3.9°). At the factory gain humanoid20's ankles are
/// softer than gravity's pull on its 0.36 m-high centre of mass and it sags over; the
/// physics rig simulates this gain and balance pre-loads the legs for it.
pub const POSITION_P_GAIN: f32 = 4.0 * FACTORY_POSITION_P_GAIN;

impl Actuator {
    /// Position error (rad) at which an X-series P loop of Position P Gain `p_gain`
    /// reaches full duty (`PWM = gain / 128 · error_ticks`, 4096 ticks a turn).
    pub fn saturation_rad(p_gain: f32) -> f32 {
        let kpp = (p_gain / 128.0).max(1e-3);
        FULL_PWM / kpp * std::f32::consts::TAU / 4096.0
    }

    /// Stiffness of that loop below saturation (N·m/rad): the stall torque reached at
    /// [`Actuator::saturation_rad`].
    pub fn stiffness_nm_per_rad(&self, p_gain: f32) -> f32 {
        self.stall_torque_nm / Self::saturation_rad(p_gain)
    }

    /// The datasheet figures of servo models mathdance knows (at their usual supply):
    /// `XL430-W250` at 11.1 V: 1.4 N·m stall, 57 rpm no-load.
    pub fn for_model(model: &str) -> Option<Actuator> {
        match model {
            "XL430-W250" => Some(Actuator {
                stall_torque_nm: 1.4,
                no_load_speed_deg_s: 57.0 * 6.0,
            }),
            _ => None,
        }
    }
}

/// One rigid link of the body.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyLink {
    /// `base` for link 0, else the servo's name.
    pub name: String,
    /// The servo whose rotation moves this link (`None` for the base).
    pub servo: Option<usize>,
    /// The link this one is mounted on (`None` for the base).
    pub parent: Option<usize>,
    /// Mass (kg, > 0).
    pub mass_kg: f32,
    /// Centre of mass in the link frame (m).
    pub com: Vec3,
    /// Inertia tensor about the centre of mass, link-frame axes (kg·m²).
    pub inertia: Mat3,
    /// Collision geometry in the link frame.
    pub capsules: Vec<Capsule>,
    /// The servo's motor (for servo links; `None` when unknown).
    pub actuator: Option<Actuator>,
    /// Where this link's joint sits in its parent link's frame (the servo's
    /// `origin_xyz`; zero for the base).
    pub origin_in_parent: Vec3,
}

/// The rig's physical body: links (base first, then one per servo in servo order) and
/// soles.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BodyModel {
    /// Link 0 = base, link `i + 1` = servo `i`'s link.
    pub links: Vec<BodyLink>,
    /// The soles (empty for a mounted rig).
    pub soles: Vec<Sole>,
}

/// Two links closer than this at the zero pose, as joint origins, are one segment for
/// [`BodyModel::collision_pairs`] (servos stacked at one joint: hip yaw/roll/pitch).
const SAME_JOINT_M: f32 = 1e-3;

impl BodyModel {
    /// The link servo `i` moves.
    pub fn link_of_servo(servo: usize) -> usize {
        servo + 1
    }

    /// Total mass (kg).
    pub fn total_mass_kg(&self) -> f32 {
        self.links.iter().map(|l| l.mass_kg).sum()
    }

    /// Every link's rotation and origin in the world, for the base at
    /// (`base_rot`, `base_pos`) and servo angles `angles_deg` (servo order, degrees):
    /// `kin` is the rig's `mapping::RigKinematics` (the same as its `link_poses`).
    /// `rot` and `pos` have one slot per link. Allocation-free.
    pub fn link_poses(
        &self,
        kin: &impl ServoFrames,
        base_rot: Mat3,
        base_pos: Vec3,
        angles_deg: &[f32],
        rot: &mut [Mat3],
        pos: &mut [Vec3],
    ) {
        let n = self.links.len().min(rot.len()).min(pos.len());
        kin.link_poses(base_rot, base_pos, angles_deg, &mut rot[..n], &mut pos[..n]);
    }

    /// The whole body's centre of mass in the world, from link poses of
    /// `RigKinematics::link_poses`.
    pub fn com_world(&self, rot: &[Mat3], pos: &[Vec3]) -> Vec3 {
        let mut sum = Vec3::ZERO;
        let mut m = 0.0;
        for ((l, r), p) in self.links.iter().zip(rot).zip(pos) {
            sum += (*p + *r * l.com) * l.mass_kg;
            m += l.mass_kg;
        }
        if m > 0.0 {
            sum / m
        } else {
            Vec3::ZERO
        }
    }

    /// The pairs of links `(a, b)`, `a < b`, that must not touch: both have capsules and
    /// they are not neighbours. Neighbours are links of one segment (servos stacked at one
    /// joint, e.g. hip yaw, roll and pitch) or of a segment and its parent segment (the
    /// thigh and the trunk), which touch by construction.
    pub fn collision_pairs(&self) -> Vec<(usize, usize)> {
        let n = self.links.len();
        // Segment of each link: a servo link whose joint sits at its parent servo's joint
        // joins the parent's segment. Links are in servo order, not necessarily parents
        // first, so resolve through the parent chain.
        let segment: Vec<usize> = (0..n)
            .map(|i| {
                let mut s = i;
                for _ in 0..n {
                    match self.links[s].parent {
                        Some(p) if self.links[s].origin_in_parent.length() < SAME_JOINT_M => s = p,
                        _ => break,
                    }
                }
                s
            })
            .collect();
        let seg_parent = |s: usize| -> Option<usize> { self.links[s].parent.map(|p| segment[p]) };
        let mut pairs = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                if self.links[a].capsules.is_empty() || self.links[b].capsules.is_empty() {
                    continue;
                }
                let (sa, sb) = (segment[a], segment[b]);
                if sa == sb || seg_parent(sa) == Some(sb) || seg_parent(sb) == Some(sa) {
                    continue;
                }
                pairs.push((a, b));
            }
        }
        pairs
    }

    /// Check the model: one link per servo plus the base, parents matching the servos'
    /// mounts, finite numbers, positive masses, radii and sole sizes, a symmetric
    /// positive inertia. `path` names the file in errors.
    pub fn validate(&self, servo_parents: &[Option<usize>], path: &Path) -> Result<(), RigError> {
        if self.links.len() != servo_parents.len() + 1 {
            return Err(RigError::field(
                path,
                "links",
                format!(
                    "{} body links for {} servos (expected the base plus one per servo)",
                    self.links.len(),
                    servo_parents.len()
                ),
            ));
        }
        for (i, l) in self.links.iter().enumerate() {
            let f = |name: &str| format!("link \"{}\".{name}", l.name);
            let expect_parent = match i {
                0 => None,
                _ => Some(servo_parents[i - 1].map_or(0, |p| p + 1)),
            };
            if l.parent != expect_parent {
                return Err(RigError::field(
                    path,
                    f("parent"),
                    "does not match the servo's mount",
                ));
            }
            for (k, c) in l.capsules.iter().enumerate() {
                if !(c.a.is_finite() && c.b.is_finite()) {
                    return Err(RigError::field(
                        path,
                        f(&format!("capsules[{k}]")),
                        "end points must be finite",
                    ));
                }
                if !(c.radius.is_finite() && c.radius > 0.0) {
                    return Err(RigError::field(
                        path,
                        f(&format!("capsules[{k}].radius")),
                        format!("must be positive, got {}", c.radius),
                    ));
                }
            }
            if !(l.mass_kg.is_finite() && l.mass_kg > 0.0) {
                return Err(RigError::field(
                    path,
                    f("mass_kg"),
                    format!("must be positive, got {}", l.mass_kg),
                ));
            }
            if !l.com.is_finite() {
                return Err(RigError::field(path, f("com_xyz"), "must be finite"));
            }
            let m = l.inertia;
            let diag = [m.x_axis.x, m.y_axis.y, m.z_axis.z];
            let sym = (m - m.transpose())
                .to_cols_array()
                .iter()
                .all(|v| v.abs() < 1e-9);
            if !(m.is_finite() && sym && diag.iter().all(|d| *d > 0.0)) {
                return Err(RigError::field(
                    path,
                    f("inertia"),
                    "must be finite, symmetric, with a positive diagonal",
                ));
            }
            if let Some(a) = l.actuator {
                if !(a.stall_torque_nm.is_finite() && a.stall_torque_nm > 0.0) {
                    return Err(RigError::field(
                        path,
                        f("stall_torque_nm"),
                        format!("must be positive, got {}", a.stall_torque_nm),
                    ));
                }
                if !(a.no_load_speed_deg_s.is_finite() && a.no_load_speed_deg_s > 0.0) {
                    return Err(RigError::field(
                        path,
                        f("no_load_rpm"),
                        format!("must be positive, got {} °/s", a.no_load_speed_deg_s),
                    ));
                }
            }
        }
        for (k, s) in self.soles.iter().enumerate() {
            let f = |name: &str| format!("sole[{k}].{name}");
            if s.link == 0 || s.link >= self.links.len() {
                return Err(RigError::field(path, f("servo"), "names no servo link"));
            }
            if !s.ankle.is_finite() {
                return Err(RigError::field(path, f("ankle_xyz"), "must be finite"));
            }
            for (v, name) in [
                (s.heel_m, "heel_m"),
                (s.toe_m, "toe_m"),
                (s.below_m, "below_m"),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(RigError::field(
                        path,
                        f(name),
                        format!("must be ≥ 0, got {v}"),
                    ));
                }
            }
            if !(s.width_m.is_finite() && s.width_m > 0.0 && s.heel_m + s.toe_m > 0.0) {
                return Err(RigError::field(
                    path,
                    f("width_m"),
                    "the sole must have a positive width and length",
                ));
            }
        }
        Ok(())
    }
}

/// A link's mass properties accumulated from parts (URDF links merged into one body):
/// the inertia is summed about the link origin and moved to the centre of mass at the end
/// (parallel-axis theorem, exact).
#[derive(Debug, Clone, Copy)]
pub(crate) struct MassAccumulator {
    mass: f32,
    moment: Vec3,
    inertia_origin: Mat3,
}

impl Default for MassAccumulator {
    /// Nothing yet (glam's `Mat3::default()` is the identity, so spelled out).
    fn default() -> Self {
        MassAccumulator {
            mass: 0.0,
            moment: Vec3::ZERO,
            inertia_origin: Mat3::ZERO,
        }
    }
}

impl MassAccumulator {
    /// Add a part of mass `m` at `com` with inertia `inertia` about its own com.
    pub(crate) fn add(&mut self, m: f32, com: Vec3, inertia: Mat3) {
        self.mass += m;
        self.moment += com * m;
        self.inertia_origin += inertia + point_inertia(m, com);
    }

    /// Total mass, centre of mass, inertia about the centre of mass.
    pub(crate) fn finish(&self) -> (f32, Vec3, Mat3) {
        if self.mass <= 0.0 {
            return (0.0, Vec3::ZERO, Mat3::ZERO);
        }
        let com = self.moment / self.mass;
        (
            self.mass,
            com,
            self.inertia_origin - point_inertia(self.mass, com),
        )
    }
}

/// Mass properties of `mass_kg` spread uniformly over `capsules` (by volume): the
/// capsules' centroid and the inertia about `com` (the centroid when `None`).
pub fn capsule_mass_properties(
    mass_kg: f32,
    capsules: &[Capsule],
    com: Option<Vec3>,
) -> (Vec3, Mat3) {
    let total: f32 = capsules.iter().map(Capsule::volume).sum();
    if capsules.is_empty() || total <= 0.0 {
        // No geometry: a small sphere of 1 cm radius at the com.
        let c = com.unwrap_or(Vec3::ZERO);
        return (c, Mat3::IDENTITY * (0.4 * mass_kg * 1e-4));
    }
    let centroid = capsules
        .iter()
        .fold(Vec3::ZERO, |s, c| s + c.center() * c.volume())
        / total;
    let com = com.unwrap_or(centroid);
    let mut i = Mat3::ZERO;
    for c in capsules {
        let m = mass_kg * c.volume() / total;
        i += c.inertia(m) + point_inertia(m, c.center() - com);
    }
    (com, i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_capsule_inertia_is_two_fifths_m_r_squared() {
        let c = Capsule {
            a: Vec3::ZERO,
            b: Vec3::ZERO,
            radius: 0.1,
        };
        let i = c.inertia(2.0);
        assert!((i.x_axis.x - 0.4 * 2.0 * 0.01).abs() < 1e-7);
        assert!((i.y_axis.y - i.z_axis.z).abs() < 1e-9);
    }

    #[test]
    fn long_capsule_inertia_approaches_a_rod() {
        let c = Capsule {
            a: Vec3::new(-1.0, 0.0, 0.0),
            b: Vec3::new(1.0, 0.0, 0.0),
            radius: 1e-3,
        };
        let i = c.inertia(1.0);
        // A thin rod of length 2 about its middle: m L² / 12.
        assert!((i.y_axis.y - 4.0 / 12.0).abs() < 1e-3, "{i}");
        assert!(i.x_axis.x < 1e-5);
    }

    #[test]
    fn accumulator_matches_the_parallel_axis_theorem() {
        let mut acc = MassAccumulator::default();
        acc.add(1.0, Vec3::new(1.0, 0.0, 0.0), Mat3::ZERO);
        acc.add(1.0, Vec3::new(-1.0, 0.0, 0.0), Mat3::ZERO);
        let (m, c, i) = acc.finish();
        assert_eq!(m, 2.0);
        assert!(c.length() < 1e-7);
        assert!((i.y_axis.y - 2.0).abs() < 1e-6 && i.x_axis.x.abs() < 1e-7);
    }

    #[test]
    fn sole_corners_span_heel_to_toe() {
        let s = Sole {
            link: 1,
            ankle: Vec3::ZERO,
            heel_m: 0.025,
            toe_m: 0.065,
            width_m: 0.05,
            below_m: 0.024,
        };
        let c = s.corners();
        assert_eq!(c[0], Vec3::new(-0.025, -0.024, -0.025));
        assert_eq!(c[2], Vec3::new(0.025, -0.024, 0.065));
        assert!((s.center() - Vec3::new(0.0, -0.024, 0.02)).length() < 1e-7);
    }
}
