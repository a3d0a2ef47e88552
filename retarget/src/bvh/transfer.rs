//! Pose transfer from a foreign BVH skeleton onto the SMPL skeleton.
//!
//! Raw local angles mean nothing across skeletons: a T-pose rig and an A-pose rig need
//! different local rotations for the same body pose. The transfer therefore works in
//! world space and never reads the source's rest pose as "zero":
//!
//! 0. **Up axis.** A file whose rest pose stands along +Z (Blender/3ds Max exports) is
//!    turned to Y-up (forward −Y → +Z) before anything else.
//! 1. **Rest alignment.** A constant rotation `A_j` per SMPL joint says how SMPL's rest
//!    frame sits in the source's rest. The pelvis gets the least-squares rotation (Horn's
//!    quaternion method) taking SMPL's rest directions to the hips and spine onto the
//!    source's (so a source facing −Z stays facing −Z). Each limb joint (hips, knees,
//!    shoulders, elbows, wrists) adds the shortest-arc swing from SMPL's rest bone to the
//!    source's rest bone (this is what absorbs a T- vs A-pose rest). Every other joint
//!    (spine, neck, head, collars, ankles, feet) keeps its parent's alignment: there rest
//!    differences are about where a rig puts its joint centres, not about pose, and a
//!    source standing in its rest pose must give SMPL's rest pose.
//! 2. **Per frame.** The source's own forward kinematics gives each joint's global rotation
//!    `G_src(t)` (its rest globals are the identity, so `G_src(t)` *is* the delta from
//!    rest). SMPL's global rotation is `G_j(t) = G_src(t) · A_j`: the SMPL limb points
//!    where the source limb points and carries the source joint's twist. For a limb
//!    joint whose SMPL child is mapped, a final shortest-arc correction aims the bone
//!    exactly at the source child's position (this absorbs in-between source joints such
//!    as twist bones).
//! 3. **Missing joints.** A spine/neck joint the file lacks gets a global rotation
//!    slerped between its mapped neighbours along the spine (the bend is split across
//!    the missing joints); any other missing joint keeps an identity local rotation.
//! 4. **Root.** The pelvis position is scaled by SMPL's leg length over the source's
//!    (units therefore do not matter; the guessed unit is reported). The source floor is
//!    taken to be y = 0 unless the clip's lowest ankle contradicts that, in which case the
//!    lowest ankle is put at SMPL's rest ankle height.

use std::path::Path;

use glam::{DMat3, DQuat, DVec3, Mat3, Vec3};

use super::names::{map_joint_names, JointMap, NamingScheme};
use super::parse::BvhFile;
use crate::error::MotionError;
use crate::motion::{Motion, Pose, FPS};
use crate::skeleton::{Joint, Skeleton, NUM_JOINTS};

/// The length unit a BVH file most likely uses, judged by its leg length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LengthUnit {
    /// Metres.
    Metres,
    /// Centimetres.
    Centimetres,
    /// Inches.
    Inches,
}

impl LengthUnit {
    /// Metres per file unit.
    pub fn metres(self) -> f64 {
        match self {
            LengthUnit::Metres => 1.0,
            LengthUnit::Centimetres => 0.01,
            LengthUnit::Inches => 0.0254,
        }
    }

    /// The nearest unit (in log space) for a file whose body is `ratio` times the size
    /// of the SMPL body in metres.
    fn guess(ratio: f64) -> LengthUnit {
        let candidates = [
            (LengthUnit::Metres, 1.0f64),
            (LengthUnit::Inches, 1.0 / 0.0254),
            (LengthUnit::Centimetres, 100.0),
        ];
        let l = ratio.max(1e-12).ln();
        let mut best = LengthUnit::Metres;
        let mut best_d = f64::INFINITY;
        for (unit, r) in candidates {
            let d = (l - r.ln()).abs();
            if d < best_d {
                best = unit;
                best_d = d;
            }
        }
        best
    }
}

/// A BVH clip on the SMPL skeleton plus what the import decided.
#[derive(Clone, Debug)]
pub struct BvhImport {
    /// The motion, 30 fps, on the SMPL skeleton.
    pub motion: Motion,
    /// The naming scheme recognised.
    pub scheme: NamingScheme,
    /// Which file joint plays each SMPL joint (SMPL joint, file joint name).
    pub mapped: Vec<(Joint, String)>,
    /// SMPL joints the file lacks (filled as described in the module docs).
    pub missing: Vec<Joint>,
    /// The file's frame rate (snapped to an integer when `Frame Time` is a rounded 1/n).
    pub source_fps: f64,
    /// The guessed length unit of the file.
    pub unit: LengthUnit,
    /// Factor applied to file lengths to reach the SMPL body's size.
    pub scale_to_smpl: f64,
    /// The file's up axis as detected from its rest pose (`(0, 1, 0)` for the usual
    /// Y-up; `(0, 0, 1)` for a Z-up export, which is turned to Y-up, forward −Y → +Z).
    pub source_up: DVec3,
}

/// World positions and global rotations of every file joint in one frame.
struct SourceFrame {
    global: Vec<DMat3>,
    pos: Vec<DVec3>,
}

impl SourceFrame {
    fn new(n: usize) -> SourceFrame {
        SourceFrame {
            global: vec![DMat3::IDENTITY; n],
            pos: vec![DVec3::ZERO; n],
        }
    }
}

/// Forward kinematics of the file's skeleton (`frame = None`: rest pose).
fn source_fk(
    file: &BvhFile,
    frame: Option<&[f64]>,
    zero_positions: &[bool],
    scratch: &mut Vec<(DMat3, DVec3)>,
    out: &mut SourceFrame,
) {
    file.local_transforms_masked(frame, zero_positions, scratch);
    for (i, joint) in file.joints.iter().enumerate() {
        let (rot, trans) = scratch[i];
        match joint.parent {
            // Invariant: the parser only records parents that precede their children.
            Some(p) if p < i => {
                let gp = out.global[p];
                out.global[i] = gp * rot;
                out.pos[i] = out.pos[p] + gp * trans;
            }
            _ => {
                out.global[i] = rot;
                out.pos[i] = trans;
            }
        }
    }
}

/// The file's up axis (the coordinate axis nearest the pelvis → head direction of its
/// rest pose) and the world rotation that turns it to +Y (identity for Y-up files, or
/// when the rest pose does not say clearly).
fn detect_up(map: &JointMap, rest: &SourceFrame) -> (DVec3, DMat3) {
    let pelvis = map.source[Joint::Pelvis.index()];
    let top = [Joint::Head, Joint::Neck, Joint::Spine3, Joint::Spine2]
        .iter()
        .find_map(|j| map.source[j.index()]);
    let (Some(p), Some(h)) = (pelvis, top) else {
        return (DVec3::Y, DMat3::IDENTITY);
    };
    let Some(up) = (rest.pos[h] - rest.pos[p]).try_normalize() else {
        return (DVec3::Y, DMat3::IDENTITY);
    };
    let axes = [
        DVec3::X,
        DVec3::Y,
        DVec3::Z,
        DVec3::NEG_X,
        DVec3::NEG_Y,
        DVec3::NEG_Z,
    ];
    let best = axes
        .into_iter()
        .max_by(|a, b| a.dot(up).total_cmp(&b.dot(up)))
        .unwrap_or(DVec3::Y);
    if best == DVec3::Y || best.dot(up) < 0.8 {
        return (DVec3::Y, DMat3::IDENTITY);
    }
    let turn = if best == DVec3::Z {
        // The usual Z-up convention (Blender, 3ds Max): forward −Y becomes +Z.
        DMat3::from_rotation_x(-std::f64::consts::FRAC_PI_2)
    } else {
        DMat3::from_quat(DQuat::from_rotation_arc(best, DVec3::Y))
    };
    (best, turn)
}

/// The nearest mapped SMPL joints below each child branch of `j`.
fn mapped_frontier(j: Joint, map: &JointMap, out: &mut Vec<Joint>) {
    for c in j.children() {
        if map.source[c.index()].is_some() {
            out.push(c);
        } else {
            mapped_frontier(c, map, out);
        }
    }
}

/// Least-squares rotation `R` with `R · u_i ≈ v_i` for unit vectors (Horn 1987: the
/// quaternion is the top eigenvector of a symmetric 4×4 matrix).
fn best_rotation(pairs: &[(DVec3, DVec3)]) -> DQuat {
    let mut s = [[0.0f64; 3]; 3];
    for (u, v) in pairs {
        let (u, v) = (u.to_array(), v.to_array());
        for a in 0..3 {
            for b in 0..3 {
                s[a][b] += u[a] * v[b];
            }
        }
    }
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = s;
    let n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let (values, vectors) = jacobi_eigen4(n);
    let mut best = 0;
    for k in 1..4 {
        if values[k] > values[best] {
            best = k;
        }
    }
    let q = DQuat::from_xyzw(
        vectors[1][best],
        vectors[2][best],
        vectors[3][best],
        vectors[0][best],
    );
    if q.is_finite() && q.length() > 1e-9 {
        q.normalize()
    } else {
        DQuat::IDENTITY
    }
}

/// Eigen-decomposition of a symmetric 4×4 matrix by cyclic Jacobi rotations: the
/// eigenvalues and the eigenvectors as columns.
#[allow(clippy::needless_range_loop)] // index maths on a 4×4 matrix reads best as such
fn jacobi_eigen4(mut a: [[f64; 4]; 4]) -> ([f64; 4], [[f64; 4]; 4]) {
    let mut v = [[0.0; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..50 {
        let off: f64 = (0..4)
            .flat_map(|p| (0..4).filter(move |&q| q != p).map(move |q| (p, q)))
            .map(|(p, q)| a[p][q] * a[p][q])
            .sum();
        if off.is_nan() || off <= 1e-30 {
            break;
        }
        for p in 0..3 {
            for q in p + 1..4 {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..4 {
                    let akp = a[k][p];
                    let akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..4 {
                    let apk = a[p][k];
                    let aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in &mut v {
                    let vkp = row[p];
                    let vkq = row[q];
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ([a[0][0], a[1][1], a[2][2], a[3][3]], v)
}

/// The rotation taking SMPL's rest bone directions at each pair onto the source's.
fn rest_alignment(pairs: &[(DVec3, DVec3)]) -> Option<DQuat> {
    let unit: Vec<(DVec3, DVec3)> = pairs
        .iter()
        .filter_map(|(u, v)| Some((u.try_normalize()?, v.try_normalize()?)))
        .collect();
    let first = unit.first()?;
    let spread = unit.iter().any(|(u, _)| u.cross(first.0).length() > 0.05);
    if spread {
        Some(best_rotation(&unit))
    } else {
        Some(DQuat::from_rotation_arc(first.0, first.1))
    }
}

/// Shortest-arc rotation from direction `from` to direction `to` (identity if either is
/// degenerate).
fn arc(from: DVec3, to: DVec3) -> DQuat {
    match (from.try_normalize(), to.try_normalize()) {
        (Some(a), Some(b)) => DQuat::from_rotation_arc(a, b),
        _ => DQuat::IDENTITY,
    }
}

/// Joints whose bone direction is matched to the source's (rest swing and per-frame
/// aim): the long limb bones, where a T- vs A-pose rest or a different rig really
/// differ in pose rather than in where the rig puts its joint centres.
const LIMB_JOINTS: [Joint; 10] = [
    Joint::LeftHip,
    Joint::RightHip,
    Joint::LeftKnee,
    Joint::RightKnee,
    Joint::LeftShoulder,
    Joint::RightShoulder,
    Joint::LeftElbow,
    Joint::RightElbow,
    Joint::LeftWrist,
    Joint::RightWrist,
];

/// The T-pose direction of a limb bone in SMPL's frame (arms along ±X, legs down).
fn canonical_direction(j: Joint) -> Option<DVec3> {
    use Joint::*;
    match j {
        LeftShoulder | LeftElbow | LeftWrist => Some(DVec3::X),
        RightShoulder | RightElbow | RightWrist => Some(DVec3::NEG_X),
        LeftHip | RightHip | LeftKnee | RightKnee => Some(DVec3::NEG_Y),
        _ => None,
    }
}

/// The spine chain, root to head, along which missing joints are interpolated.
const SPINE_CHAIN: [Joint; 6] = [
    Joint::Pelvis,
    Joint::Spine1,
    Joint::Spine2,
    Joint::Spine3,
    Joint::Neck,
    Joint::Head,
];

/// Leg length (hip → knee → ankle) of one side, if the three joints are known.
fn leg_length(
    pos: impl Fn(Joint) -> Option<DVec3>,
    hip: Joint,
    knee: Joint,
    ankle: Joint,
) -> Option<f64> {
    let (h, k, a) = (pos(hip)?, pos(knee)?, pos(ankle)?);
    Some((k - h).length() + (a - k).length())
}

/// Snaps a frame rate read from a rounded `Frame Time` (0.0333333 s) to the integer rate
/// it stands for.
fn snap_fps(fps: f64) -> f64 {
    let r = fps.round();
    if r > 0.0 && (fps - r).abs() < 1e-4 * fps {
        r
    } else {
        fps
    }
}

fn to_mat3(m: DMat3) -> Mat3 {
    let q = DQuat::from_mat3(&m);
    let q = if q.is_finite() && q.length() > 1e-12 {
        q.normalize()
    } else {
        DQuat::IDENTITY
    };
    Mat3::from_quat(q.as_quat())
}

/// Retargets a parsed BVH file onto `skel` (see the module docs for the method).
/// Errors name `origin`.
pub fn import_bvh(
    file: &BvhFile,
    skel: &Skeleton,
    origin: &Path,
) -> Result<BvhImport, MotionError> {
    let names: Vec<&str> = file.joints.iter().map(|j| j.name.as_str()).collect();
    let mut map = map_joint_names(&names);
    if map.num_mapped() == 0 || (map.num_mapped() == 1 && map.source[0].is_some()) {
        return Err(MotionError::invalid(
            origin,
            format!(
                "no joint name is recognised as an SMPL, Mixamo, CMU or Reallusion CC joint (joints: {})",
                names.iter().take(8).cloned().collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    if map.source[Joint::Pelvis.index()].is_none() {
        // The file's first root plays the pelvis.
        map.source[Joint::Pelvis.index()] = Some(0);
    }
    let src = |j: Joint| map.source[j.index()];
    let n = file.joints.len();
    let mut scratch = Vec::with_capacity(n);
    let mut rest = SourceFrame::new(n);
    let zero_positions = file.zero_position_channels();
    source_fk(file, None, &zero_positions, &mut scratch, &mut rest);
    let (source_up, world) = detect_up(&map, &rest);
    let world_t = world.transpose();
    let to_y_up = |f: &mut SourceFrame| {
        if world != DMat3::IDENTITY {
            for (g, p) in f.global.iter_mut().zip(f.pos.iter_mut()) {
                *g = world * *g * world_t;
                *p = world * *p;
            }
        }
    };
    to_y_up(&mut rest);
    let smpl_rest: Vec<DVec3> = skel.rest_positions().iter().map(|p| p.as_dvec3()).collect();
    let q = |j: Joint| smpl_rest[j.index()];

    // 1. Rest alignments, parents first: the pelvis turns SMPL's rest to the source's
    // facing; limb joints add the swing from SMPL's rest bone to the source's (T- vs
    // A-pose); every other joint keeps its parent's alignment, so SMPL's own rest geometry
    // of spine, collars, head and feet is kept.
    let mut align = [DQuat::IDENTITY; NUM_JOINTS];
    let mut frontier = Vec::new();
    for j in Joint::ALL {
        let inherited = j.parent().map_or(DQuat::IDENTITY, |p| align[p.index()]);
        align[j.index()] = inherited;
        let Some(sj) = src(j) else { continue };
        if j != Joint::Pelvis && !LIMB_JOINTS.contains(&j) {
            continue;
        }
        frontier.clear();
        mapped_frontier(j, &map, &mut frontier);
        let pairs: Vec<(DVec3, DVec3)> = frontier
            .iter()
            .filter_map(|&d| {
                let sd = src(d)?;
                Some((inherited * (q(d) - q(j)), rest.pos[sd] - rest.pos[sj]))
            })
            .collect();
        let residual = match (canonical_direction(j), pairs.as_slice()) {
            // One limb bone: swing through the canonical T-pose direction, so sources whose
            // rests differ by a rotation (T vs A) get alignments differing by exactly it.
            (Some(c), [(u, v)]) => {
                let c = inherited * c;
                Some(arc(c, *v) * arc(*u, c))
            }
            _ => rest_alignment(&pairs),
        };
        if let Some(residual) = residual {
            align[j.index()] = (residual * inherited).normalize();
        }
    }

    // Scale: SMPL leg length over the file's.
    let src_pos = |j: Joint| src(j).map(|s| rest.pos[s]);
    let smpl_pos = |j: Joint| Some(q(j));
    let sides = [
        (Joint::LeftHip, Joint::LeftKnee, Joint::LeftAnkle),
        (Joint::RightHip, Joint::RightKnee, Joint::RightAnkle),
    ];
    let mut src_len = 0.0;
    let mut smpl_len = 0.0;
    for (h, k, a) in sides {
        if let (Some(s), Some(m)) = (leg_length(src_pos, h, k, a), leg_length(smpl_pos, h, k, a)) {
            src_len += s;
            smpl_len += m;
        }
    }
    if src_len.is_nan() || src_len <= 1e-9 {
        if let (Some(p), Some(h)) = (src_pos(Joint::Pelvis), src_pos(Joint::Head)) {
            src_len = (h - p).length();
            smpl_len = (q(Joint::Head) - q(Joint::Pelvis)).length();
        }
    }
    if src_len.is_nan() || src_len <= 1e-9 {
        let span = |ys: &mut dyn Iterator<Item = f64>| {
            let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
                (lo.min(y), hi.max(y))
            });
            hi - lo
        };
        src_len = span(&mut rest.pos.iter().map(|p| p.y));
        smpl_len = span(&mut smpl_rest.iter().map(|p| p.y));
    }
    let scale = if src_len > 1e-9 && smpl_len > 1e-9 && (smpl_len / src_len).is_finite() {
        smpl_len / src_len
    } else {
        1.0
    };
    let unit = LengthUnit::guess(1.0 / scale);

    // 2.–3. Per frame.
    let mut frame = SourceFrame::new(n);
    let mut poses = Vec::with_capacity(file.num_frames);
    let mut roots = Vec::with_capacity(file.num_frames);
    let mut ankle_min = f64::INFINITY;
    let ankles: Vec<usize> = [Joint::LeftAnkle, Joint::RightAnkle]
        .into_iter()
        .filter_map(src)
        .collect();
    for t in 0..file.num_frames {
        source_fk(
            file,
            Some(file.frame(t)),
            &zero_positions,
            &mut scratch,
            &mut frame,
        );
        to_y_up(&mut frame);
        let mut global: [Option<DMat3>; NUM_JOINTS] = [None; NUM_JOINTS];
        for j in Joint::ALL {
            let Some(sj) = src(j) else { continue };
            let mut g = frame.global[sj] * DMat3::from_quat(align[j.index()]);
            let mut children = j.children();
            if let (Some(c), None, true) =
                (children.next(), children.next(), LIMB_JOINTS.contains(&j))
            {
                if let Some(sc) = src(c) {
                    let now = g * (q(c) - q(j));
                    let want = frame.pos[sc] - frame.pos[sj];
                    g = DMat3::from_quat(arc(now, want)) * g;
                }
            }
            global[j.index()] = Some(g);
        }
        let mut g_final = [DMat3::IDENTITY; NUM_JOINTS];
        for j in Joint::ALL {
            let parent_g = j.parent().map_or(DMat3::IDENTITY, |p| g_final[p.index()]);
            g_final[j.index()] = match global[j.index()] {
                Some(g) => g,
                None => spine_fill(j, &global).unwrap_or(parent_g),
            };
        }
        let mut local = [Mat3::IDENTITY; NUM_JOINTS];
        for j in Joint::ALL {
            let parent_g = j.parent().map_or(DMat3::IDENTITY, |p| g_final[p.index()]);
            local[j.index()] = to_mat3(parent_g.transpose() * g_final[j.index()]);
        }
        for &a in &ankles {
            ankle_min = ankle_min.min(frame.pos[a].y);
        }
        // Invariant: the pelvis is mapped (forced above).
        let pelvis = src(Joint::Pelvis).unwrap_or(0);
        roots.push(frame.pos[pelvis] * scale);
        poses.push(Pose {
            root: Vec3::ZERO,
            local,
        });
    }

    // 4. Floor.
    let ankle_rest_h =
        f64::from(skel.pelvis_height_m()) + 0.5 * (q(Joint::LeftAnkle).y + q(Joint::RightAnkle).y);
    // SMPL's leg (hip → knee → ankle), the yardstick for "clearly not on the floor".
    let leg = |h: Joint, k: Joint, a: Joint| leg_length(smpl_pos, h, k, a).unwrap_or(0.8);
    let smpl_leg_m = 0.5
        * (leg(Joint::LeftHip, Joint::LeftKnee, Joint::LeftAnkle)
            + leg(Joint::RightHip, Joint::RightKnee, Joint::RightAnkle));
    let mut lift = 0.0;
    if ankle_min.is_finite() {
        let lowest = ankle_min * scale;
        // The file's floor is y = 0 unless its lowest ankle is clearly below the floor or
        // above it for the whole clip.
        if lowest < ankle_rest_h - 0.3 * smpl_leg_m || lowest > ankle_rest_h + smpl_leg_m {
            lift = ankle_rest_h - lowest;
        }
    }
    for (pose, r) in poses.iter_mut().zip(&roots) {
        pose.root = Vec3::new(r.x as f32, (r.y + lift) as f32, r.z as f32);
    }

    let fps = snap_fps(file.fps());
    let motion = Motion::from_poses(fps as f32, &poses).map_err(|e| e.with_path(origin))?;
    let motion = if (fps - f64::from(FPS)).abs() > 1e-6 {
        motion.resample(FPS)
    } else {
        motion
    };
    let mapped = Joint::ALL
        .iter()
        .filter_map(|&j| Some((j, file.joints[src(j)?].name.clone())))
        .collect();
    let missing = Joint::ALL
        .iter()
        .copied()
        .filter(|&j| src(j).is_none())
        .collect();
    Ok(BvhImport {
        motion,
        scheme: map.scheme,
        mapped,
        missing,
        source_fps: fps,
        unit,
        scale_to_smpl: scale,
        source_up,
    })
}

/// Global rotation of a missing spine/neck joint: slerped between the nearest mapped
/// joints above and below it on [`SPINE_CHAIN`] (`None` if it is not on the chain or has
/// no mapped joint below).
fn spine_fill(j: Joint, global: &[Option<DMat3>; NUM_JOINTS]) -> Option<DMat3> {
    let i = SPINE_CHAIN.iter().position(|&c| c == j)?;
    let below = (0..i)
        .rev()
        .find(|&k| global[SPINE_CHAIN[k].index()].is_some())?;
    let above = (i + 1..SPINE_CHAIN.len()).find(|&k| global[SPINE_CHAIN[k].index()].is_some())?;
    let ga = DQuat::from_mat3(&global[SPINE_CHAIN[below].index()]?);
    let gb = DQuat::from_mat3(&global[SPINE_CHAIN[above].index()]?);
    let w = (i - below) as f64 / (above - below) as f64;
    Some(DMat3::from_quat(ga.normalize().slerp(gb.normalize(), w)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horn_recovers_a_known_rotation() {
        let r = DQuat::from_euler(glam::EulerRot::YXZ, 0.7, -0.4, 1.9);
        let us = [DVec3::X, DVec3::Y, DVec3::new(0.3, -0.5, 0.8).normalize()];
        let pairs: Vec<_> = us.iter().map(|&u| (u, r * u)).collect();
        let got = best_rotation(&pairs);
        assert!(got.angle_between(r) < 1e-9, "{got:?} vs {r:?}");
    }

    #[test]
    fn unit_guess_picks_nearest_in_log_space() {
        assert_eq!(LengthUnit::guess(1.1), LengthUnit::Metres);
        assert_eq!(LengthUnit::guess(95.0), LengthUnit::Centimetres);
        assert_eq!(LengthUnit::guess(37.0), LengthUnit::Inches);
    }

    #[test]
    fn snap_fps_only_snaps_rounding_noise() {
        assert_eq!(snap_fps(1.0 / 0.0333333), 30.0);
        assert_eq!(snap_fps(1.0 / 0.008333), 120.0);
        assert!((snap_fps(29.97) - 29.97).abs() < 1e-12);
    }
}
