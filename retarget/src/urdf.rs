//! URDF import: links, joints (revolute, continuous, prismatic, fixed), axes, origins
//! and limits, read with `roxmltree`.
//!
//! A URDF supplies a rig's geometry and limits; it says nothing about which body part of
//! the dancer drives which joint, so a bare URDF becomes a rig that can be checked but
//! not retargeted ([`Urdf::bare_rig`]). A rig TOML with `urdf = "…"` names URDF joints
//! as servos and adds the mapping ([`Urdf::servo_geometry`]).
//!
//! Units: URDF lengths are metres and angles radians; limits are converted to degrees in
//! `f64` before rounding to `f32`, so `lower="-1.5708"` becomes exactly
//! `(-1.5708f64).to_degrees() as f32`.
//!
//! Bodies ([`Urdf::body_model`]): each link's `<inertial>` (origin, mass, inertia) and
//! `<collision>` elements. mathdance's collision convention: a `<cylinder radius length>`
//! is read as a **capsule** whose segment is the cylinder's axis (the local Z of the
//! collision's `<origin>`, `length` long, centred on it), with hemispherical caps of the
//! same radius; a `<sphere radius>` is a capsule of zero length. Boxes and meshes are
//! ignored (logged): the capsule is what the self-collision check and the physics
//! simulation use, and a cylinder is what other URDF tools draw for it.

use crate::body::{capsule_mass_properties, BodyLink, BodyModel, Capsule, MassAccumulator};
use crate::rig::{mat3_from_rpy, Controller, Drive, FaultPolicy, JointGeometry, Rig, Servo};
use crate::rig_error::RigError;
use glam::{Mat3, Vec3};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Acceleration limit given to servos of a bare URDF (which has none): ten times the
/// joint's velocity limit per second, i.e. full speed in 0.1 s.
pub const BARE_URDF_ACC_PER_VEL: f32 = 10.0;

/// URDF joint types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation within `[lower, upper]`.
    Revolute,
    /// Unlimited rotation.
    Continuous,
    /// Translation along the axis.
    Prismatic,
    /// Rigid.
    Fixed,
    /// `floating` or `planar`: parsed, never a servo.
    Other,
}

/// A joint's `<limit>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    /// Lower bound (rad or m).
    pub lower: f64,
    /// Upper bound (rad or m).
    pub upper: f64,
    /// Speed bound (rad/s or m/s); 0 when absent.
    pub velocity: f64,
    /// Effort bound (N·m or N); 0 when absent.
    pub effort: f64,
}

/// One `<joint>`.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfJoint {
    /// Joint name.
    pub name: String,
    /// Type.
    pub kind: JointKind,
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// `<origin xyz>` (m).
    pub origin_xyz: Vec3,
    /// `<origin rpy>` (rad).
    pub origin_rpy: Vec3,
    /// `<axis xyz>`, normalised (default +X).
    pub axis: Vec3,
    /// `<limit>`, when given.
    pub limit: Option<JointLimit>,
    /// The joint this one mimics, when it has a `<mimic>`.
    pub mimic: Option<String>,
    /// 1-based line of the `<joint>` element.
    pub line: usize,
}

/// A link's `<inertial>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UrdfInertial {
    /// Mass (kg).
    pub mass_kg: f32,
    /// Centre of mass in the link frame (`<origin xyz>`).
    pub com: Vec3,
    /// Inertia about the centre of mass in the link frame's axes (the `<inertia>`
    /// rotated by the `<origin rpy>`).
    pub inertia: Mat3,
}

/// What a link carries besides its name: mass and collision geometry.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UrdfLinkBody {
    /// `<inertial>`, when given.
    pub inertial: Option<UrdfInertial>,
    /// `<collision>` cylinders and spheres as capsules (link frame).
    pub capsules: Vec<Capsule>,
}

/// A parsed URDF robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Urdf {
    /// `<robot name>`.
    pub name: String,
    /// Link names in document order.
    pub links: Vec<String>,
    /// Each link's inertial and collision geometry, by link name.
    pub link_bodies: BTreeMap<String, UrdfLinkBody>,
    /// Joints in document order.
    pub joints: Vec<UrdfJoint>,
}

fn urdf_err(path: &Path, line: usize, message: impl Into<String>) -> RigError {
    RigError::Urdf {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}

fn parse_vec3(s: &str) -> Option<Vec3> {
    let v: Vec<f32> = s
        .split_whitespace()
        .map(str::parse::<f32>)
        .collect::<Result<_, _>>()
        .ok()?;
    match v[..] {
        [x, y, z] if x.is_finite() && y.is_finite() && z.is_finite() => Some(Vec3::new(x, y, z)),
        _ => None,
    }
}

/// The first child element of `n` called `tag`.
fn child_element<'a, 'i>(n: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

impl Urdf {
    /// Parse URDF text; `origin` names the file in errors.
    pub fn parse(text: &str, origin: &Path) -> Result<Urdf, RigError> {
        let doc = roxmltree::Document::parse(text)
            .map_err(|e| urdf_err(origin, e.pos().row as usize, format!("malformed XML: {e}")))?;
        let line_of = |n: roxmltree::Node| doc.text_pos_at(n.range().start).row as usize;
        let robot = doc.root_element();
        if robot.tag_name().name() != "robot" {
            return Err(urdf_err(
                origin,
                line_of(robot),
                format!(
                    "root element is <{}>, expected <robot>",
                    robot.tag_name().name()
                ),
            ));
        }
        let name = robot.attribute("name").unwrap_or("robot").to_string();
        let mut links = Vec::new();
        let mut link_bodies = BTreeMap::new();
        let mut joints = Vec::new();
        for node in robot.children().filter(|n| n.is_element()) {
            match node.tag_name().name() {
                "link" => {
                    let n = node.attribute("name").ok_or_else(|| {
                        urdf_err(origin, line_of(node), "<link> without a name attribute")
                    })?;
                    if links.iter().any(|l| l == n) {
                        return Err(urdf_err(
                            origin,
                            line_of(node),
                            format!("duplicate link `{n}`"),
                        ));
                    }
                    links.push(n.to_string());
                    link_bodies.insert(
                        n.to_string(),
                        Self::parse_link_body(node, n, &line_of, origin)?,
                    );
                }
                "joint" => joints.push(Self::parse_joint(node, line_of(node), origin)?),
                _ => {}
            }
        }
        let urdf = Urdf {
            name,
            links,
            link_bodies,
            joints,
        };
        urdf.check_tree(origin)?;
        Ok(urdf)
    }

    /// A link's `<inertial>` and `<collision>` children.
    fn parse_link_body(
        node: roxmltree::Node,
        link: &str,
        line_of: &dyn Fn(roxmltree::Node) -> usize,
        origin: &Path,
    ) -> Result<UrdfLinkBody, RigError> {
        let child = child_element;
        let num = |n: roxmltree::Node, attr: &str| -> Result<f32, RigError> {
            let s = n.attribute(attr).ok_or_else(|| {
                urdf_err(
                    origin,
                    line_of(n),
                    format!("link `{link}`: <{}> without `{attr}`", n.tag_name().name()),
                )
            })?;
            s.trim()
                .parse::<f32>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    urdf_err(
                        origin,
                        line_of(n),
                        format!(
                            "link `{link}`: <{} {attr}=\"{s}\"> is not a finite number",
                            n.tag_name().name()
                        ),
                    )
                })
        };
        let pose = |n: roxmltree::Node| -> Result<(Vec3, Mat3), RigError> {
            match child(n, "origin") {
                None => Ok((Vec3::ZERO, Mat3::IDENTITY)),
                Some(o) => {
                    let v = |attr: &str| -> Result<Vec3, RigError> {
                        match o.attribute(attr) {
                            None => Ok(Vec3::ZERO),
                            Some(s) => parse_vec3(s).ok_or_else(|| {
                                urdf_err(
                                    origin,
                                    line_of(o),
                                    format!("link `{link}`: <origin {attr}=\"{s}\"> is not three finite numbers"),
                                )
                            }),
                        }
                    };
                    Ok((v("xyz")?, mat3_from_rpy(v("rpy")?)))
                }
            }
        };
        let mut body = UrdfLinkBody::default();
        if let Some(inertial) = child(node, "inertial") {
            let (com, rot) = pose(inertial)?;
            let mass = child(inertial, "mass").ok_or_else(|| {
                urdf_err(
                    origin,
                    line_of(inertial),
                    format!("link `{link}`: <inertial> without <mass>"),
                )
            })?;
            let mass_kg = num(mass, "value")?;
            let inertia = match child(inertial, "inertia") {
                None => Mat3::ZERO,
                Some(i) => {
                    let g = |a: &str| -> Result<f32, RigError> {
                        if i.attribute(a).is_some() {
                            num(i, a)
                        } else {
                            Ok(0.0)
                        }
                    };
                    let (xx, xy, xz, yy, yz, zz) = (
                        g("ixx")?,
                        g("ixy")?,
                        g("ixz")?,
                        g("iyy")?,
                        g("iyz")?,
                        g("izz")?,
                    );
                    let m = Mat3::from_cols(
                        Vec3::new(xx, xy, xz),
                        Vec3::new(xy, yy, yz),
                        Vec3::new(xz, yz, zz),
                    );
                    rot * m * rot.transpose()
                }
            };
            body.inertial = Some(UrdfInertial {
                mass_kg,
                com,
                inertia,
            });
        }
        for col in node
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == "collision")
        {
            let (xyz, rot) = pose(col)?;
            let Some(shape) =
                child(col, "geometry").and_then(|g| g.children().find(|c| c.is_element()))
            else {
                continue;
            };
            match shape.tag_name().name() {
                "cylinder" => {
                    let half = rot * Vec3::Z * (num(shape, "length")? / 2.0);
                    body.capsules.push(Capsule {
                        a: xyz - half,
                        b: xyz + half,
                        radius: num(shape, "radius")?,
                    });
                }
                "sphere" => body.capsules.push(Capsule {
                    a: xyz,
                    b: xyz,
                    radius: num(shape, "radius")?,
                }),
                other => tracing::warn!(
                    "{}:{}: link `{link}`: <{other}> collision ignored (mathdance reads cylinders as capsules, and spheres)",
                    origin.display(),
                    line_of(shape)
                ),
            }
        }
        Ok(body)
    }

    fn parse_joint(
        node: roxmltree::Node,
        line: usize,
        origin: &Path,
    ) -> Result<UrdfJoint, RigError> {
        let name = node
            .attribute("name")
            .ok_or_else(|| urdf_err(origin, line, "<joint> without a name attribute"))?
            .to_string();
        let ctx = |m: String| urdf_err(origin, line, format!("joint `{name}`: {m}"));
        let kind = match node.attribute("type") {
            Some("revolute") => JointKind::Revolute,
            Some("continuous") => JointKind::Continuous,
            Some("prismatic") => JointKind::Prismatic,
            Some("fixed") => JointKind::Fixed,
            Some("floating") | Some("planar") => JointKind::Other,
            Some(t) => return Err(ctx(format!("unknown joint type `{t}`"))),
            None => return Err(ctx("missing type attribute".into())),
        };
        let child_attr = |tag: &str, attr: &str| -> Option<&str> {
            node.children()
                .find(|c| c.is_element() && c.tag_name().name() == tag)
                .and_then(|c| c.attribute(attr))
        };
        let parent = child_attr("parent", "link")
            .ok_or_else(|| ctx("missing <parent link=\"…\"/>".into()))?
            .to_string();
        let child = child_attr("child", "link")
            .ok_or_else(|| ctx("missing <child link=\"…\"/>".into()))?
            .to_string();
        let vec_attr = |tag: &str, attr: &str, default: Vec3| -> Result<Vec3, RigError> {
            match child_attr(tag, attr) {
                None => Ok(default),
                Some(s) => parse_vec3(s).ok_or_else(|| {
                    urdf_err(
                        origin,
                        line,
                        format!(
                            "joint `{name}`: <{tag} {attr}=\"{s}\"> is not three finite numbers"
                        ),
                    )
                }),
            }
        };
        let origin_xyz = vec_attr("origin", "xyz", Vec3::ZERO)?;
        let origin_rpy = vec_attr("origin", "rpy", Vec3::ZERO)?;
        let axis_raw = vec_attr("axis", "xyz", Vec3::X)?;
        let axis = axis_raw.normalize_or_zero();
        if axis == Vec3::ZERO
            && matches!(
                kind,
                JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic
            )
        {
            return Err(ctx("<axis xyz> is the zero vector".into()));
        }
        let limit = match node
            .children()
            .find(|c| c.is_element() && c.tag_name().name() == "limit")
        {
            None => None,
            Some(l) => {
                let num = |attr: &str| -> Result<f64, RigError> {
                    match l.attribute(attr) {
                        None => Ok(0.0),
                        Some(s) => s
                            .trim()
                            .parse::<f64>()
                            .ok()
                            .filter(|v| v.is_finite())
                            .ok_or_else(|| {
                                ctx(format!("<limit {attr}=\"{s}\"> is not a finite number"))
                            }),
                    }
                };
                Some(JointLimit {
                    lower: num("lower")?,
                    upper: num("upper")?,
                    velocity: num("velocity")?,
                    effort: num("effort")?,
                })
            }
        };
        if kind == JointKind::Revolute {
            match limit {
                None => return Err(ctx("revolute joint without <limit>".into())),
                Some(l) if l.lower > l.upper => {
                    return Err(ctx(format!(
                        "<limit> lower {} > upper {}",
                        l.lower, l.upper
                    )))
                }
                _ => {}
            }
        }
        let mimic = node
            .children()
            .find(|c| c.is_element() && c.tag_name().name() == "mimic")
            .map(|m| {
                m.attribute("joint")
                    .map(str::to_string)
                    .ok_or_else(|| ctx("<mimic> without a joint attribute".into()))
            })
            .transpose()?;
        Ok(UrdfJoint {
            name,
            kind,
            parent,
            child,
            origin_xyz,
            origin_rpy,
            axis,
            limit,
            mimic,
            line,
        })
    }

    /// Links exist, each link has at most one parent joint, no cycles, names unique.
    fn check_tree(&self, origin: &Path) -> Result<(), RigError> {
        let mut parent_joint: HashMap<&str, &UrdfJoint> = HashMap::new();
        let mut names: HashMap<&str, usize> = HashMap::new();
        for j in &self.joints {
            if names.insert(&j.name, j.line).is_some() {
                return Err(urdf_err(
                    origin,
                    j.line,
                    format!("duplicate joint `{}`", j.name),
                ));
            }
            for l in [&j.parent, &j.child] {
                if !self.links.iter().any(|x| x == l) {
                    return Err(urdf_err(
                        origin,
                        j.line,
                        format!("joint `{}` refers to unknown link `{l}`", j.name),
                    ));
                }
            }
            if parent_joint.insert(&j.child, j).is_some() {
                return Err(urdf_err(
                    origin,
                    j.line,
                    format!("link `{}` is the child of two joints", j.child),
                ));
            }
        }
        for j in &self.joints {
            let mut link = j.parent.as_str();
            let mut steps = 0;
            while let Some(p) = parent_joint.get(link) {
                if p.name == j.name || steps > self.joints.len() {
                    return Err(urdf_err(
                        origin,
                        j.line,
                        format!("joint `{}` is part of a kinematic loop", j.name),
                    ));
                }
                link = &p.parent;
                steps += 1;
            }
            if let Some(m) = &j.mimic {
                if !names.contains_key(m.as_str()) {
                    return Err(urdf_err(
                        origin,
                        j.line,
                        format!("joint `{}` mimics unknown joint `{m}`", j.name),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The joint called `name`.
    pub fn joint(&self, name: &str) -> Option<&UrdfJoint> {
        self.joints.iter().find(|j| j.name == name)
    }

    /// Revolute joints without `<mimic>`, in document order: the actuated joints.
    pub fn independent_revolute(&self) -> impl Iterator<Item = &UrdfJoint> {
        self.joints
            .iter()
            .filter(|j| j.kind == JointKind::Revolute && j.mimic.is_none())
    }

    /// Geometry of the given joints as rig servos: for each, its parent servo (nearest
    /// ancestor joint in `servo_joints`), its origin in that servo's frame (fixed and
    /// unlisted joints in between composed at their zero), its axis, and a default limb
    /// tip (the origin of the single joint hanging off its child link, if exactly one).
    /// Unknown names give `None` in their slot.
    pub fn servo_geometry(&self, servo_joints: &[&str]) -> Vec<Option<JointGeometry>> {
        let by_child: HashMap<&str, &UrdfJoint> =
            self.joints.iter().map(|j| (j.child.as_str(), j)).collect();
        servo_joints
            .iter()
            .map(|&name| {
                let j = self.joint(name)?;
                let mut rot = mat3_from_rpy(j.origin_rpy);
                let mut xyz = j.origin_xyz;
                let mut link = j.parent.as_str();
                let mut parent = None;
                while let Some(p) = by_child.get(link) {
                    if let Some(k) = servo_joints.iter().position(|&s| s == p.name) {
                        parent = Some(k);
                        break;
                    }
                    // Compose p's origin in front: T = T_p · T.
                    let prot = mat3_from_rpy(p.origin_rpy);
                    xyz = p.origin_xyz + prot * xyz;
                    rot = prot * rot;
                    link = &p.parent;
                }
                let children: Vec<&UrdfJoint> =
                    self.joints.iter().filter(|c| c.parent == j.child).collect();
                let tip_xyz = match children[..] {
                    [c] if c.origin_xyz.length() > 1e-6 => Some(c.origin_xyz),
                    _ => None,
                };
                Some(JointGeometry {
                    parent,
                    origin_xyz: xyz,
                    origin_rot: rot,
                    axis: j.axis,
                    tip_xyz,
                    urdf_joint: Some(j.name.clone()),
                })
            })
            .collect()
    }

    /// The body of a rig whose servos are `servo_joints` (with their geometry from
    /// [`Urdf::servo_geometry`]): link 0 is the root link, link `k + 1` servo `k`'s child
    /// link, and every other link is merged into the body it hangs off (through fixed or
    /// unlisted joints, composed at their zero), its mass, centre of mass, inertia and
    /// capsules moved into that body's frame. `None` when no link has an `<inertial>`.
    /// A link without an `<inertial>` adds no mass; a link without `<inertia>` gets the
    /// inertia of its capsules (or of a 1 cm sphere) at its mass.
    pub fn body_model(
        &self,
        servo_joints: &[&str],
        geometry: &[JointGeometry],
    ) -> Option<BodyModel> {
        if self.link_bodies.values().all(|b| b.inertial.is_none()) {
            return None;
        }
        let by_child: HashMap<&str, &UrdfJoint> =
            self.joints.iter().map(|j| (j.child.as_str(), j)).collect();
        let n = servo_joints.len() + 1;
        let mut acc = vec![MassAccumulator::default(); n];
        let mut capsules: Vec<Vec<Capsule>> = vec![Vec::new(); n];
        for link in &self.links {
            // Walk up to the nearest servo joint (body k + 1) or the root (body 0),
            // composing the link's pose in that body's frame.
            let mut rot = Mat3::IDENTITY;
            let mut xyz = Vec3::ZERO;
            let mut cur = link.as_str();
            let mut body = 0;
            let mut steps = 0;
            while let Some(j) = by_child.get(cur) {
                if let Some(k) = servo_joints.iter().position(|&s| s == j.name) {
                    body = k + 1;
                    break;
                }
                let prot = mat3_from_rpy(j.origin_rpy);
                xyz = j.origin_xyz + prot * xyz;
                rot = prot * rot;
                cur = &j.parent;
                steps += 1;
                if steps > self.joints.len() {
                    break; // a loop: check_tree rejected it already
                }
            }
            let Some(lb) = self.link_bodies.get(link) else {
                continue;
            };
            let moved: Vec<Capsule> = lb
                .capsules
                .iter()
                .map(|c| Capsule {
                    a: xyz + rot * c.a,
                    b: xyz + rot * c.b,
                    radius: c.radius,
                })
                .collect();
            if let Some(i) = lb.inertial {
                let inertia = if i.inertia == Mat3::ZERO {
                    capsule_mass_properties(i.mass_kg, &lb.capsules, Some(i.com)).1
                } else {
                    i.inertia
                };
                acc[body].add(
                    i.mass_kg,
                    xyz + rot * i.com,
                    rot * inertia * rot.transpose(),
                );
            }
            capsules[body].extend(moved);
        }
        let links = (0..n)
            .map(|b| {
                let (mass_kg, com, inertia) = acc[b].finish();
                let (name, servo, parent, origin_in_parent) = match b {
                    0 => ("base".to_string(), None, None, Vec3::ZERO),
                    _ => {
                        let g = geometry.get(b - 1);
                        (
                            servo_joints[b - 1].to_string(),
                            Some(b - 1),
                            Some(g.and_then(|g| g.parent).map_or(0, |p| p + 1)),
                            g.map_or(Vec3::ZERO, |g| g.origin_xyz),
                        )
                    }
                };
                BodyLink {
                    name,
                    servo,
                    parent,
                    mass_kg,
                    com,
                    inertia,
                    capsules: std::mem::take(&mut capsules[b]),
                    actuator: None,
                    origin_in_parent,
                }
            })
            .collect();
        Some(BodyModel {
            links,
            soles: Vec::new(),
        })
    }

    /// A rig with one servo per independent revolute joint: ids 1, 2, … in document
    /// order, limits from `<limit>` in degrees, velocity from `velocity` (rad/s → deg/s),
    /// acceleration [`BARE_URDF_ACC_PER_VEL`] × velocity, a generic 4096-tick Dynamixel
    /// controller, no drive; the rest pose is 0° clamped into each joint's range.
    pub fn bare_rig(&self, origin: &Path) -> Result<Rig, RigError> {
        let joints: Vec<&UrdfJoint> = self.independent_revolute().collect();
        if joints.is_empty() {
            return Err(urdf_err(
                origin,
                0,
                "no independent revolute joint: nothing to drive",
            ));
        }
        if joints.len() > 253 {
            return Err(urdf_err(
                origin,
                0,
                "more than 253 revolute joints: ids would not fit a bus",
            ));
        }
        let names: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
        let geometry = self.servo_geometry(&names);
        let geoms: Vec<JointGeometry> = geometry
            .iter()
            .map(|g| g.clone().unwrap_or_default())
            .collect();
        let body = self.body_model(&names, &geoms);
        let mut servos = Vec::with_capacity(joints.len());
        for (k, (j, g)) in joints.iter().zip(geometry).enumerate() {
            // Revolute joints always carry a limit (checked while parsing).
            let lim = j.limit.unwrap_or(JointLimit {
                lower: 0.0,
                upper: 0.0,
                velocity: 0.0,
                effort: 0.0,
            });
            let vel = lim.velocity.to_degrees() as f32;
            servos.push(Servo {
                id: (k + 1) as u8,
                name: j.name.clone(),
                controller: Controller::Dynamixel {
                    model: "generic".into(),
                    ticks_per_rev: 4096,
                    center_ticks: 2048,
                },
                zero_offset_deg: 0.0,
                direction: 1.0,
                min_deg: lim.lower.to_degrees() as f32,
                max_deg: lim.upper.to_degrees() as f32,
                max_vel_deg_s: vel,
                max_acc_deg_s2: vel * BARE_URDF_ACC_PER_VEL,
                drive: Drive::None,
                geometry: g.unwrap_or_default(),
            });
        }
        let rest: Vec<f32> = servos.iter().map(|s| s.clamp_deg(0.0)).collect();
        let mut poses = BTreeMap::new();
        poses.insert("rest".to_string(), rest);
        let rig = Rig {
            name: self.name.clone(),
            servos,
            actuator_latency_ms: 0.0,
            on_fault: FaultPolicy::StopRig,
            poses,
            source: origin.to_path_buf(),
            urdf: Some(origin.to_path_buf()),
            support: crate::body::Support::Mounted,
            body,
            imu: None,
        };
        rig.validate(false)?;
        Ok(rig)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ARM: &str = r#"<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0.1 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="0.7854" velocity="5.0" effort="1"/>
  </joint>
  <joint name="mount" type="fixed">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0 0"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.05 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" velocity="4" effort="1"/>
  </joint>
  <joint name="finger" type="revolute">
    <parent link="l3"/><child link="tool"/>
    <origin xyz="0.1 0 0"/>
    <limit lower="-1" upper="1" velocity="4" effort="1"/>
    <mimic joint="j2" multiplier="0.5"/>
  </joint>
</robot>"#;

    #[test]
    fn parses_joints_and_composes_fixed_origins() {
        let u = Urdf::parse(ARM, Path::new("arm.urdf")).unwrap();
        assert_eq!(u.joints.len(), 4);
        let names: Vec<&str> = u.independent_revolute().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["j1", "j2"]);
        let g = u.servo_geometry(&["j1", "j2"]);
        let g2 = g[1].as_ref().unwrap();
        assert_eq!(g2.parent, Some(0));
        assert!((g2.origin_xyz - Vec3::new(0.25, 0.0, 0.0)).length() < 1e-6);
        // j2's child link has one joint (the mimic finger) at 0.1 m: the default tip.
        assert_eq!(g2.tip_xyz, Some(Vec3::new(0.1, 0.0, 0.0)));
    }

    #[test]
    #[allow(clippy::approx_constant)] // the URDF's own 4-decimal radians, on purpose
    fn bare_rig_converts_limits_exactly() {
        let rig = Rig::from_urdf_str(ARM, Path::new("arm.urdf")).unwrap();
        assert_eq!(rig.servos.len(), 2);
        assert_eq!(rig.servos[0].min_deg, (-1.5708f64).to_degrees() as f32);
        assert_eq!(rig.servos[0].max_deg, (0.7854f64).to_degrees() as f32);
        assert_eq!(rig.servos[1].max_vel_deg_s, (4.0f64).to_degrees() as f32);
        assert!(rig.check_retargetable().is_err());
    }

    #[test]
    fn malformed_and_inconsistent_urdf_report_lines() {
        let bad = "<robot name=\"x\">\n<link name=\"a\">\n</robot>";
        match Urdf::parse(bad, Path::new("bad.urdf")) {
            Err(RigError::Urdf { line, .. }) => assert_eq!(line, 3),
            other => panic!("expected a URDF error, got {other:?}"),
        }
        let unknown = ARM.replace("<child link=\"l3\"/>", "<child link=\"nope\"/>");
        let e = Urdf::parse(&unknown, Path::new("u.urdf"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("u.urdf:18:") && e.contains("unknown link `nope`"),
            "{e}"
        );
        let inverted = ARM.replace("lower=\"-2\" upper=\"2\"", "lower=\"2\" upper=\"-2\"");
        let e = Urdf::parse(&inverted, Path::new("i.urdf"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("joint `j2`") && e.contains("lower 2 > upper -2"),
            "{e}"
        );
    }
}
