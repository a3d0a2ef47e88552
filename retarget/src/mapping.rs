//! SMPL motion → servo angles: direction matching onto the rig's own kinematics.
//!
//! # Method
//! For each frame, the dancer's forward kinematics gives every joint's position and
//! global rotation. Each [`Limb`] (upper arm, forearm, thigh, shin, sole, head, …) is a
//! direction — a bone vector or an axis of a joint's frame — expressed in an anchor
//! frame: the chest (`spine3`) for arms and head, the pelvis for legs — on a standing rig,
//! the pelvis's heading alone (see below). The rig's servos that drive that limb (one or
//! two, chained) are then solved **analytically** so the robot's limb, computed from its
//! own URDF-style geometry, points the same way:
//!
//! - two servos (shoulder roll+pitch, hip roll+pitch after hip yaw, ankle pitch+roll,
//!   head pan+tilt): Paden–Kahan subproblem 2, `R(ω₁,θ₁)·R(ω₂,θ₂)·p = q`, exact when
//!   reachable, the nearest direction otherwise; of the two solutions, the one closest
//!   to the previous frame's angles and inside the limits wins (continuity);
//! - one servo (elbow, knee, waist): subproblem 1, the rotation about the axis that brings
//!   the limb nearest to the target (the bend angle when the bend plane matches).
//!
//! Servos are solved in kinematic order, so a limb is solved in the frame its parent
//! servos have already put it in (the thigh after hip yaw, the forearm after the
//! shoulder). Hip yaw (and a waist) use a rotation decomposition instead ([`Drive::Twist`]):
//! the twist of the SMPL joint's rotation about an axis, which no direction can give.
//!
//! Direction matching is indifferent to the dancer's proportions (only directions are
//! used) and to the rig's axis layout (the URDF axes are used as they are), which is
//! what GMR's body-frame matching aims for, without an iterative IK in the 30 fps path.
//!
//! # Standing rigs: legs in the upright frame
//! A standing rig's trunk is held upright (the balance stage's frame), while a dancer's
//! pelvis tilts: real dancers lean the whole trunk forward over straight legs. Measured
//! against the tilted pelvis, straight legs become legs swung forward under an upright
//! trunk, the feet ahead of the centre of mass, and the rig falls (CMU's salsa takes
//! start so: pelvis tilted ~35°, hips flexed the other way). So on a standing rig the
//! legs (and the torso limb) are measured in the pelvis's *heading* frame — vertical up,
//! facing where the pelvis faces — and the rig's legs take the dancer's legs' directions
//! in the world; the trunk's lean is what an upright rig without a waist cannot show.
//! Mounted rigs keep the pelvis frame.
//!
//! # Rest pose
//! The rig's zero pose is the SMPL rest pose. Where the rig's rest geometry does not
//! point exactly like the SMPL rest skeleton, a constant per-limb alignment rotation
//! (dancer rest direction → rig rest direction) is applied to the target, so the rest
//! pose maps exactly to every servo's zero.

use crate::body::Support;
use crate::fk::{forward_kinematics_into, FkFrame};
use crate::limits::LimitFilter;
use crate::motion::{Motion, Pose};
use crate::rig::{Drive, Limb, LimbVector, Rig};
use crate::rig_error::RigError;
use crate::rotation::{heading_rad, quat_from_mat3, twist_angle};
use crate::skeleton::{Joint, Skeleton, NUM_JOINTS};
use glam::{Mat3, Quat, Vec3};
use std::io::Write;

/// Sine of the cone (10°) around a two-servo limb's outer axis inside which the outer
/// angle is damped (see [`Retargeter::frame_deg`]).
const SINGULAR_CONE_SIN: f32 = 0.173_648_18;

/// Retargeted servo angles of a whole clip.
#[derive(Debug, Clone, PartialEq)]
pub struct Angles {
    /// Frames per second.
    pub fps: f32,
    /// Servo names, in rig order (the CSV columns).
    pub names: Vec<String>,
    /// T × servos, degrees, row-major.
    pub data: Vec<f32>,
}

impl Angles {
    /// Number of frames.
    pub fn num_frames(&self) -> usize {
        if self.names.is_empty() {
            0
        } else {
            self.data.len() / self.names.len()
        }
    }

    /// Degrees of every servo at frame `t`.
    pub fn frame(&self, t: usize) -> &[f32] {
        let n = self.names.len();
        &self.data[t * n..(t + 1) * n]
    }

    /// Write as CSV: header `t_s,<servo names>`, one row per frame, degrees.
    pub fn write_csv<W: Write>(&self, mut w: W) -> std::io::Result<()> {
        write!(w, "t_s")?;
        for n in &self.names {
            write!(w, ",{n}")?;
        }
        writeln!(w)?;
        for t in 0..self.num_frames() {
            write!(w, "{:.6}", t as f64 / f64::from(self.fps))?;
            for v in self.frame(t) {
                write!(w, ",{v:.4}")?;
            }
            writeln!(w)?;
        }
        w.flush()
    }
}

/// The rig's own forward kinematics, from its URDF-style joint geometry.
#[derive(Debug, Clone)]
pub struct RigKinematics {
    order: Vec<usize>,
    parent: Vec<Option<usize>>,
    origin_xyz: Vec<Vec3>,
    origin_rot: Vec<Mat3>,
    axis: Vec<Vec3>,
}

impl RigKinematics {
    /// Kinematics of `rig`'s servos.
    pub fn new(rig: &Rig) -> RigKinematics {
        let g = |f: fn(&crate::rig::JointGeometry) -> Vec3| -> Vec<Vec3> {
            rig.servos.iter().map(|s| f(&s.geometry)).collect()
        };
        RigKinematics {
            order: rig.kinematic_order(),
            parent: rig.servos.iter().map(|s| s.geometry.parent).collect(),
            origin_xyz: g(|g| g.origin_xyz),
            origin_rot: rig.servos.iter().map(|s| s.geometry.origin_rot).collect(),
            axis: g(|g| g.axis.normalize_or(Vec3::Z)),
        }
    }

    /// Each servo's link frame (after its own rotation) relative to the base link:
    /// rotation and joint-origin position. Allocation-free.
    pub fn forward(&self, angles_deg: &[f32], rot: &mut [Mat3], pos: &mut [Vec3]) {
        for &i in &self.order {
            let (pr, pp) = match self.parent[i] {
                Some(p) => (rot[p], pos[p]),
                None => (Mat3::IDENTITY, Vec3::ZERO),
            };
            let theta = angles_deg.get(i).copied().unwrap_or(0.0).to_radians();
            pos[i] = pp + pr * self.origin_xyz[i];
            rot[i] = pr * self.origin_rot[i] * Mat3::from_axis_angle(self.axis[i], theta);
        }
    }

    /// Every body link's world rotation and origin (link 0 = the base at
    /// (`base_rot`, `base_pos`), link `i + 1` = servo `i`'s link, as in
    /// [`crate::body::BodyModel`]) for servo angles `angles_deg` (degrees, servo order).
    /// `rot` and `pos` have one slot per link. Allocation-free.
    pub fn link_poses(
        &self,
        base_rot: Mat3,
        base_pos: Vec3,
        angles_deg: &[f32],
        rot: &mut [Mat3],
        pos: &mut [Vec3],
    ) {
        let n = (self.order.len() + 1).min(rot.len()).min(pos.len());
        if n == 0 {
            return;
        }
        rot[0] = base_rot;
        pos[0] = base_pos;
        if n < self.order.len() + 1 {
            return; // too few slots for the servos
        }
        self.forward(angles_deg, &mut rot[1..n], &mut pos[1..n]);
        for i in 1..n {
            pos[i] = base_pos + base_rot * pos[i];
            rot[i] = base_rot * rot[i];
        }
    }

    /// Frame of servo `i`'s joint before its own rotation (parent frame · origin).
    fn joint_frame(&self, i: usize, rot: &[Mat3]) -> Mat3 {
        let pr = self.parent[i].map_or(Mat3::IDENTITY, |p| rot[p]);
        pr * self.origin_rot[i]
    }
}

impl crate::body::ServoFrames for RigKinematics {
    fn link_poses(
        &self,
        base_rot: Mat3,
        base_pos: Vec3,
        angles_deg: &[f32],
        rot: &mut [Mat3],
        pos: &mut [Vec3],
    ) {
        RigKinematics::link_poses(self, base_rot, base_pos, angles_deg, rot, pos);
    }
}

/// One limb's solver data, precomputed.
#[derive(Debug, Clone)]
struct LimbSolve {
    limb: Limb,
    /// Servo indices, outermost first; `servos[1]` unused when `n == 1`.
    servos: [usize; 2],
    n: usize,
    /// The limb's end in the last servo's link frame.
    tip: Vec3,
    /// Whether the tip is a point (bone limb: measured between joint positions) or a
    /// direction (frame limb).
    tip_is_point: bool,
    /// Servo whose link is the rig-side anchor frame (`None` = base link).
    rig_anchor: Option<usize>,
    /// Dancer rest direction → rig rest direction, in anchor frames.
    align: Mat3,
}

#[derive(Debug, Clone)]
enum Step {
    Limb(usize),
    Twist {
        servo: usize,
        joint: usize,
        from: usize,
        axis: Vec3,
        scale: f32,
    },
}

/// Retargets SMPL poses onto a rig (see the module doc). Holds the previous frame's
/// angles for continuity, and buffers so [`Retargeter::frame_deg`] is allocation-free.
#[derive(Debug, Clone)]
pub struct Retargeter {
    rig: Rig,
    skel: Skeleton,
    kin: RigKinematics,
    limbs: Vec<LimbSolve>,
    /// Servo index → step, in kinematic order.
    steps: Vec<Step>,
    fk: FkFrame,
    rot: Vec<Mat3>,
    pos: Vec<Vec3>,
    prev: Vec<f32>,
    legs: LegAnchor,
    /// This frame's [`leg_anchor`].
    leg_frame: Mat3,
}

/// The frame a dancer's leg directions are measured in (module docs, "Standing rigs").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LegAnchor {
    /// The pelvis's own frame, tilt included.
    Pelvis,
    /// The pelvis's heading only (vertical up): for a standing rig, whose trunk is held
    /// upright.
    Heading,
}

/// The frame the dancer's legs are measured in this frame: the pelvis, or on a standing
/// rig its heading alone (vertical up; the pelvis itself if it faces straight up or down).
fn leg_anchor(fk: &FkFrame, legs: LegAnchor) -> Mat3 {
    let pelvis = fk.global[Joint::Pelvis.index()];
    match legs {
        LegAnchor::Pelvis => pelvis,
        LegAnchor::Heading => heading_rad(&pelvis).map_or(pelvis, Mat3::from_rotation_y),
    }
}

/// The dancer's direction for `limb` in its anchor frame (unit; `None` if degenerate):
/// the chest for the upper body, `legs` ([`leg_anchor`]) for the rest.
fn human_direction(limb: Limb, fk: &FkFrame, legs: &Mat3) -> Option<Vec3> {
    let v = match limb.vector() {
        LimbVector::Bone(a, b) => fk.positions[b] - fk.positions[a],
        LimbVector::FrameAxis(j, axis) => fk.global[j] * axis,
    };
    let anchor = if limb.is_upper_body() {
        fk.global[limb.anchor_joint()]
    } else {
        *legs
    };
    let h = anchor.transpose() * v;
    let n = h.length();
    (n.is_finite() && n > 1e-9).then(|| h / n)
}

fn human_rest_direction(limb: Limb, skel: &Skeleton) -> Vec3 {
    let rest = skel.rest_positions();
    match limb.vector() {
        LimbVector::Bone(a, b) => (rest[b] - rest[a]).normalize_or(Vec3::Y),
        LimbVector::FrameAxis(_, axis) => axis,
    }
}

/// Rotation taking unit `from` onto unit `to` (shortest arc).
fn arc(from: Vec3, to: Vec3) -> Mat3 {
    Mat3::from_quat(Quat::from_rotation_arc(from, to))
}

/// Paden–Kahan subproblem 1: the angle about unit `w` turning `u` nearest to `v`;
/// `fallback` when either is (nearly) parallel to `w`.
fn rotate_onto(w: Vec3, u: Vec3, v: Vec3, fallback: f32) -> f32 {
    let up = u - w * w.dot(u);
    let vp = v - w * w.dot(v);
    if up.length_squared() < 1e-8 || vp.length_squared() < 1e-8 {
        return fallback;
    }
    w.dot(up.cross(vp)).atan2(up.dot(vp))
}

fn wrap_pi(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let r = (a + std::f32::consts::PI).rem_euclid(t) - std::f32::consts::PI;
    if r.is_finite() {
        r
    } else {
        0.0
    }
}

/// How far `deg` lies outside `[lo, hi]`.
fn excess(deg: f32, lo: f32, hi: f32) -> f32 {
    (lo - deg).max(0.0) + (deg - hi).max(0.0)
}

impl Retargeter {
    /// A retargeter for `rig`, with the dancer's rest skeleton `skel` (for the rest
    /// alignment). Servos without a drive hold 0°; use [`Retargeter::try_new`] to refuse
    /// such rigs. A bone limb whose tip the rig does not give is aimed along the dancer's
    /// rest direction.
    pub fn new(rig: &Rig, skel: &Skeleton) -> Retargeter {
        let kin = RigKinematics::new(rig);
        let n = rig.servos.len();
        let mut rot0 = vec![Mat3::IDENTITY; n];
        let mut pos0 = vec![Vec3::ZERO; n];
        kin.forward(&vec![0.0; n], &mut rot0, &mut pos0);
        let is_trunk = |i: usize| match rig.servos[i].drive {
            Drive::Limb { limb } => limb == Limb::Torso,
            Drive::Twist { joint, .. } => {
                matches!(
                    Joint::from_index(joint),
                    Some(Joint::Spine1 | Joint::Spine2 | Joint::Spine3)
                )
            }
            Drive::None => false,
        };
        let mut limbs = Vec::new();
        let mut limb_of_first = vec![None; n];
        for (limb, members) in rig.limb_groups() {
            let (servos, count) = match members[..] {
                [a] => ([a, a], 1),
                [a, b, ..] => ([a, b], 2),
                [] => continue,
            };
            let last = servos[count - 1];
            // Rig-side anchor: nearest trunk servo above the limb (upper body only).
            let mut rig_anchor = None;
            if limb.is_upper_body() {
                let mut p = rig.servos[servos[0]].geometry.parent;
                while let Some(i) = p {
                    if is_trunk(i) {
                        rig_anchor = Some(i);
                        break;
                    }
                    p = rig.servos[i].geometry.parent;
                }
            }
            let anchor0 = rig_anchor.map_or(Mat3::IDENTITY, |a| rot0[a]);
            let h_rest = human_rest_direction(limb, skel);
            let is_bone = matches!(limb.vector(), LimbVector::Bone(..));
            let child_origin = {
                let kids: Vec<usize> = (0..n)
                    .filter(|&k| rig.servos[k].geometry.parent == Some(last))
                    .collect();
                match kids[..] {
                    [k] if rig.servos[k].geometry.origin_xyz.length() > 1e-6 => {
                        Some(rig.servos[k].geometry.origin_xyz)
                    }
                    _ => None,
                }
            };
            let given = rig.servos[last].geometry.tip_xyz;
            let (tip, tip_is_point) = match (given, child_origin) {
                (Some(t), _) if t.length() > 1e-9 => (t, is_bone),
                (_, Some(c)) if is_bone => (c, true),
                // Aim along the dancer's rest direction, as seen from the rig's rest frame.
                _ => (rot0[last].transpose() * anchor0 * h_rest, false),
            };
            let rig_rest = (anchor0.transpose() * rot0[last] * tip).normalize_or(h_rest);
            limb_of_first[servos[0]] = Some(limbs.len());
            limbs.push(LimbSolve {
                limb,
                servos,
                n: count,
                tip,
                tip_is_point,
                rig_anchor,
                align: arc(h_rest, rig_rest),
            });
        }
        let mut steps = Vec::new();
        for i in kin.order.clone() {
            match &rig.servos[i].drive {
                Drive::Limb { .. } => {
                    if let Some(l) = limb_of_first[i] {
                        steps.push(Step::Limb(l));
                    }
                }
                Drive::Twist {
                    joint,
                    from,
                    axis,
                    scale,
                } => steps.push(Step::Twist {
                    servo: i,
                    joint: *joint,
                    from: *from,
                    axis: *axis,
                    scale: *scale,
                }),
                Drive::None => {}
            }
        }
        Retargeter {
            rig: rig.clone(),
            skel: skel.clone(),
            kin,
            limbs,
            steps,
            fk: FkFrame::default(),
            rot: rot0,
            pos: pos0,
            prev: vec![0.0; n],
            legs: if rig.support == Support::Standing {
                LegAnchor::Heading
            } else {
                LegAnchor::Pelvis
            },
            leg_frame: Mat3::IDENTITY,
        }
    }

    /// Like [`Retargeter::new`], but refuses a rig with undriven servos (e.g. a bare URDF).
    pub fn try_new(rig: &Rig, skel: &Skeleton) -> Result<Retargeter, RigError> {
        rig.check_retargetable()?;
        Ok(Retargeter::new(rig, skel))
    }

    /// The rig.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// Forget the previous frame (the next frame's solutions are chosen nearest 0°).
    pub fn reset(&mut self) {
        self.prev.iter_mut().for_each(|p| *p = 0.0);
    }

    /// Raw mapped angles (degrees, no limits) of one pose into `out` (one per servo).
    ///
    /// Real-time path: allocation-free.
    pub fn frame_deg(&mut self, pose: &Pose, out: &mut [f32]) {
        forward_kinematics_into(&self.skel, pose.root, &pose.local, &mut self.fk);
        self.leg_frame = leg_anchor(&self.fk, self.legs);
        let n = self.rig.servos.len().min(out.len());
        out[..n].copy_from_slice(&self.prev[..n]);
        for s in out[..n].iter_mut().zip(&self.rig.servos) {
            if s.1.drive == Drive::None {
                *s.0 = 0.0;
            }
        }
        for step in 0..self.steps.len() {
            match self.steps[step] {
                Step::Twist {
                    servo,
                    joint,
                    from,
                    axis,
                    scale,
                } => {
                    let rel = self.fk.global[from].transpose() * self.fk.global[joint];
                    let a = twist_angle(quat_from_mat3(&rel), axis).to_degrees() * scale;
                    if servo < n && a.is_finite() {
                        out[servo] = a;
                    }
                    self.refresh_frame(servo, out);
                }
                Step::Limb(l) => {
                    self.solve_limb(l, out);
                    let ls = &self.limbs[l];
                    let (s0, s1, cnt) = (ls.servos[0], ls.servos[1], ls.n);
                    self.refresh_frame(s0, out);
                    if cnt == 2 {
                        self.refresh_frame(s1, out);
                    }
                }
            }
        }
        self.prev[..n].copy_from_slice(&out[..n]);
    }

    /// Recompute one servo's link frame (its parent's is final).
    fn refresh_frame(&mut self, i: usize, angles: &[f32]) {
        let jf = self.kin.joint_frame(i, &self.rot);
        let pp = self.kin.parent[i].map_or(Vec3::ZERO, |p| self.pos[p]);
        let pr = self.kin.parent[i].map_or(Mat3::IDENTITY, |p| self.rot[p]);
        let theta = angles.get(i).copied().unwrap_or(0.0).to_radians();
        self.pos[i] = pp + pr * self.kin.origin_xyz[i];
        self.rot[i] = jf * Mat3::from_axis_angle(self.kin.axis[i], theta);
    }

    fn solve_limb(&mut self, l: usize, out: &mut [f32]) {
        let ls = &self.limbs[l];
        let Some(h) = human_direction(ls.limb, &self.fk, &self.leg_frame) else {
            return;
        };
        let anchor = ls.rig_anchor.map_or(Mat3::IDENTITY, |a| self.rot[a]);
        let target_base = anchor * (ls.align * h);
        let s0 = ls.servos[0];
        let jf = self.kin.joint_frame(s0, &self.rot);
        let q = (jf.transpose() * target_base).normalize_or_zero();
        let w1 = self.kin.axis[s0];
        let prev0 = self.prev[s0].to_radians();
        let servo = |i: usize| &self.rig.servos[i];
        if ls.n == 1 {
            let theta = rotate_onto(w1, ls.tip.normalize_or_zero(), q, prev0);
            out[s0] = theta.to_degrees();
            return;
        }
        let s1 = ls.servos[1];
        let o2 = self.kin.origin_rot[s1];
        let w2 = o2 * self.kin.axis[s1];
        let p = (o2 * ls.tip).normalize_or_zero();
        let prev1 = self.prev[s1].to_radians();
        // c = R(w2, θ2) p = R(w1, −θ1) q, written as c = α w1 + β w2 + γ (w1 × w2).
        let k = w1.dot(w2);
        let den = (1.0 - k * k).max(1e-6);
        let (a1q, a2p) = (w1.dot(q), w2.dot(p));
        let alpha = (a1q - k * a2p) / den;
        let beta = (a2p - k * a1q) / den;
        let gamma2 = (1.0 - alpha * alpha - beta * beta - 2.0 * alpha * beta * k) / den;
        let gamma = gamma2.max(0.0).sqrt();
        let w12 = w1.cross(w2);
        let (lo0, hi0) = (servo(s0).min_deg, servo(s0).max_deg);
        let (lo1, hi1) = (servo(s1).min_deg, servo(s1).max_deg);
        let mut best = (f32::INFINITY, prev0, prev1);
        for sign in [1.0f32, -1.0] {
            let c = alpha * w1 + beta * w2 + sign * gamma * w12;
            let t2 = rotate_onto(w2, p, c, prev1);
            let t1 = rotate_onto(w1, c, q, prev0);
            let (d1, d2) = (t1.to_degrees(), t2.to_degrees());
            let cost = wrap_pi(t1 - prev0).abs()
                + wrap_pi(t2 - prev1).abs()
                + 0.1 * (excess(d1, lo0, hi0) + excess(d2, lo1, hi1));
            if cost < best.0 {
                best = (cost, t1, t2);
            }
            if gamma == 0.0 {
                break;
            }
        }
        // Near the pair's singularity (target along the outer axis) the outer angle is
        // ill-defined and would whip round; move it only in proportion to how far the
        // target is from the axis, and re-solve the inner angle for that outer angle.
        let off_axis = w1.cross(q).length();
        if off_axis < SINGULAR_CONE_SIN && best.1.is_finite() {
            let t1 = prev0 + wrap_pi(best.1 - prev0) * (off_axis / SINGULAR_CONE_SIN);
            let q1 = Mat3::from_axis_angle(w1, -t1) * q;
            best = (0.0, t1, rotate_onto(w2, p, q1, best.2));
        }
        if best.1.is_finite() && best.2.is_finite() {
            out[s0] = best.1.to_degrees();
            out[s1] = best.2.to_degrees();
        }
    }

    /// Retarget a whole clip with limits applied ([`LimitFilter`] at the clip's rate),
    /// starting from the rest pose.
    pub fn motion_deg(&mut self, m: &Motion) -> Angles {
        let n = self.rig.servos.len();
        let fps = m.fps();
        let mut filter = LimitFilter::new(&self.rig, 1.0 / fps);
        filter.reset(&self.rig.rest_pose_deg());
        self.reset();
        let mut raw = vec![0.0; n];
        let mut data = vec![0.0; n * m.num_frames()];
        let mut pose = Pose::rest();
        for t in 0..m.num_frames() {
            pose.set_from_frame(m.frame(t));
            self.frame_deg(&pose, &mut raw);
            filter.apply(&raw, &mut data[t * n..(t + 1) * n]);
        }
        Angles {
            fps,
            names: self.rig.servos.iter().map(|s| s.name.clone()).collect(),
            data,
        }
    }

    /// Per-limb mean angle (degrees) between the dancer's limb direction and the rig's,
    /// computed with the rig's own forward kinematics from `angles` (same frames as `m`;
    /// `m` is resampled to `angles.fps` if the rates differ).
    pub fn limb_direction_errors(&mut self, m: &Motion, angles: &Angles) -> Vec<(Limb, f32)> {
        let m = if (m.fps() - angles.fps).abs() > 1e-3 {
            m.resample(angles.fps)
        } else {
            m.clone()
        };
        let frames = m.num_frames().min(angles.num_frames());
        let n = self.rig.servos.len();
        let mut sums = vec![0.0f64; self.limbs.len()];
        let mut rot = vec![Mat3::IDENTITY; n];
        let mut pos = vec![Vec3::ZERO; n];
        let mut pose = Pose::rest();
        let mut fk = FkFrame::default();
        for t in 0..frames {
            pose.set_from_frame(m.frame(t));
            forward_kinematics_into(&self.skel, pose.root, &pose.local, &mut fk);
            self.kin.forward(angles.frame(t), &mut rot, &mut pos);
            let legs = leg_anchor(&fk, self.legs);
            for (k, ls) in self.limbs.iter().enumerate() {
                let Some(h) = human_direction(ls.limb, &fk, &legs) else {
                    continue;
                };
                let last = ls.servos[ls.n - 1];
                let v = if ls.tip_is_point {
                    (pos[last] + rot[last] * ls.tip) - pos[last]
                } else {
                    rot[last] * ls.tip
                };
                let anchor = ls.rig_anchor.map_or(Mat3::IDENTITY, |a| rot[a]);
                let r = (anchor.transpose() * v).normalize_or_zero();
                sums[k] += f64::from(h.dot(r).clamp(-1.0, 1.0).acos().to_degrees());
            }
        }
        self.limbs
            .iter()
            .zip(sums)
            .map(|(ls, s)| (ls.limb, (s / frames.max(1) as f64) as f32))
            .collect()
    }
}

/// Fidelity figure: mean angle (degrees) between the dancer's and the rig's limb
/// directions over a clip, over every limb the rig drives, with the rig's pose computed
/// by its own forward kinematics from `angles` (and the dancer's on the neutral SMPL
/// skeleton). 0 for a rig that drives no limb.
pub fn limb_direction_error_deg(rig: &Rig, m: &Motion, angles: &Angles) -> f32 {
    let mut r = Retargeter::new(rig, &Skeleton::smpl_neutral());
    let per = r.limb_direction_errors(m, angles);
    if per.is_empty() {
        return 0.0;
    }
    per.iter().map(|(_, e)| e).sum::<f32>() / per.len() as f32
}

// Joint count sanity: the limb tables index SMPL joints directly.
const _: () = assert!(NUM_JOINTS == 24);
