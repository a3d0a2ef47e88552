//! Self-collision: keeps every pair of non-neighbouring links at least
//! [`CLEARANCE_M`] apart, as capsules ([`crate::body::Capsule`]) at the commanded pose.
//!
//! [`SelfCollision::apply`] measures the surface distance of every pair of
//! [`BodyModel::collision_pairs`] (the closest points of the two capsules' segments,
//! minus both radii). A pose with every pair at or beyond the clearance is left exactly
//! as it was (bit-identical). A colliding pose is moved to a nearby safe one:
//!
//! 1. **Projection along the distance gradient.** For each pair closer than the
//!    clearance, the distance's derivative with respect to each joint that moves one of
//!    the two links relative to the other (the joints from their common ancestor down to
//!    each link, analytic: `n · (ω_j × (p − o_j))`) gives a weighted minimum-norm step
//!    that opens the gap to the clearance plus [`TARGET_SLACK_M`]. Joints nearer the
//!    contact weigh more (weight `1 / (1 + hops)`, hops counted from the link up its
//!    chain), so a forearm in the trunk bends the elbow and shoulder, not the hip. A
//!    joint at a limit that the step would push past does not take part. Up to
//!    [`MAX_ITERATIONS`] rounds, each re-measuring every pair.
//! 2. **Blend back.** If that does not separate every pair (joint limits, two contacts
//!    pulling against each other), the pose is blended toward the last safe pose this
//!    filter put out (the rig's rest pose before any), by bisection on the blend
//!    factor: the safe blend closest to the corrected pose.
//!
//! Every result lies inside the servos' `[min_deg, max_deg]`. Allocation-free after
//! [`SelfCollision::new`].

use crate::body::{BodyModel, Capsule};
use crate::mapping::RigKinematics;
use crate::rig::Rig;
use crate::rig_error::RigError;
use glam::{Mat3, Vec3};

/// The smallest surface distance two non-neighbouring links may have (m).
pub const CLEARANCE_M: f32 = 0.005;

/// How far beyond the clearance a correction aims, so the linearised step lands safe.
pub const TARGET_SLACK_M: f32 = 0.001;

/// Rounds of gradient projection before blending back toward the last safe pose.
pub const MAX_ITERATIONS: usize = 12;

/// Bisection steps of the blend back toward the last safe pose.
const BLEND_STEPS: usize = 10;

/// What [`SelfCollision::apply`] did to one pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CollisionReport {
    /// Whether the pose was changed.
    pub corrected: bool,
    /// Whether it had to blend back toward the last safe pose (the projection alone did
    /// not separate every pair).
    pub blended: bool,
    /// Smallest surface distance over all pairs before correction (m; negative =
    /// overlapping).
    pub min_distance_before_m: f32,
    /// Smallest surface distance over all pairs after correction (m).
    pub min_distance_m: f32,
    /// Pairs closer than the clearance before correction.
    pub pairs_violating: usize,
    /// Sum over servos of the absolute change, degrees.
    pub moved_deg: f32,
}

/// A link pair's precomputed data: its capsule pairs and the joints that move one link
/// relative to the other.
#[derive(Debug, Clone)]
struct PairData {
    a: usize,
    b: usize,
    /// Range into `capsule_pairs`.
    caps: (usize, usize),
    /// Range into `joints`.
    joints: (usize, usize),
}

/// A joint that moves one side of a pair: servo index, which side (+1 moves `b`, −1
/// moves `a`), and its weight.
#[derive(Debug, Clone, Copy)]
struct PairJoint {
    servo: usize,
    side: f32,
    weight: f32,
}

/// The closest approach of one link pair at the current pose.
#[derive(Debug, Clone, Copy, Default)]
struct Contact {
    distance: f32,
    /// Witness points on the two segments (world).
    pa: Vec3,
    pb: Vec3,
    /// Unit direction from `a` to `b` at the contact.
    normal: Vec3,
}

/// The self-collision stage for one rig (see the module docs).
#[derive(Debug, Clone)]
pub struct SelfCollision {
    kin: RigKinematics,
    body: BodyModel,
    axes: Vec<Vec3>,
    min_deg: Vec<f32>,
    max_deg: Vec<f32>,
    capsules: Vec<(usize, Capsule)>,
    capsule_pairs: Vec<(usize, usize)>,
    pairs: Vec<PairData>,
    joints: Vec<PairJoint>,
    // Buffers.
    rot: Vec<Mat3>,
    pos: Vec<Vec3>,
    world: Vec<Capsule>,
    contacts: Vec<Contact>,
    input: Vec<f32>,
    last_safe: Vec<f32>,
    trial: Vec<f32>,
    corrected: Vec<f32>,
}

impl SelfCollision {
    /// The stage for `rig`, which must have a body model ([`Rig::require_body`]).
    pub fn new(rig: &Rig) -> Result<SelfCollision, RigError> {
        let body = rig.require_body()?.clone();
        let n_links = body.links.len();
        let n = rig.servos.len();
        let mut capsules = Vec::new();
        let mut first_cap = vec![0usize; n_links + 1];
        for (l, link) in body.links.iter().enumerate() {
            first_cap[l] = capsules.len();
            capsules.extend(link.capsules.iter().map(|c| (l, *c)));
        }
        first_cap[n_links] = capsules.len();
        // Chain of servo links from a link up to the base: (link, hops).
        let chain = |l: usize| -> Vec<usize> {
            let mut v = Vec::new();
            let mut cur = Some(l);
            while let Some(c) = cur {
                if c == 0 || v.len() > n_links {
                    break;
                }
                v.push(c);
                cur = body.links[c].parent;
            }
            v
        };
        let mut pairs = Vec::new();
        let mut capsule_pairs = Vec::new();
        let mut joints = Vec::new();
        for (a, b) in body.collision_pairs() {
            let c0 = capsule_pairs.len();
            for i in first_cap[a]..first_cap[a + 1] {
                for j in first_cap[b]..first_cap[b + 1] {
                    capsule_pairs.push((i, j));
                }
            }
            let (ca, cb) = (chain(a), chain(b));
            let j0 = joints.len();
            for (side, own, other) in [(-1.0f32, &ca, &cb), (1.0, &cb, &ca)] {
                for (hops, &l) in own.iter().enumerate() {
                    if other.contains(&l) {
                        break;
                    }
                    joints.push(PairJoint {
                        servo: l - 1,
                        side,
                        weight: 1.0 / (1.0 + hops as f32),
                    });
                }
            }
            pairs.push(PairData {
                a,
                b,
                caps: (c0, capsule_pairs.len()),
                joints: (j0, joints.len()),
            });
        }
        let rest = rig.rest_pose_deg();
        Ok(SelfCollision {
            kin: RigKinematics::new(rig),
            axes: rig.joint_axes(),
            min_deg: rig.servos.iter().map(|s| s.min_deg).collect(),
            max_deg: rig.servos.iter().map(|s| s.max_deg).collect(),
            rot: vec![Mat3::IDENTITY; n_links],
            pos: vec![Vec3::ZERO; n_links],
            world: capsules.iter().map(|(_, c)| *c).collect(),
            contacts: vec![Contact::default(); pairs.len()],
            capsules,
            capsule_pairs,
            pairs,
            joints,
            body,
            input: vec![0.0; n],
            last_safe: rest.clone(),
            trial: vec![0.0; n],
            corrected: rest,
        })
    }

    /// How many link pairs are checked.
    pub fn num_pairs(&self) -> usize {
        self.pairs.len()
    }

    /// Forget the last safe pose (it becomes `pose_deg`, e.g. the rig's present pose).
    pub fn reset(&mut self, pose_deg: &[f32]) {
        for (s, p) in self.last_safe.iter_mut().zip(pose_deg) {
            *s = *p;
        }
    }

    /// The smallest surface distance (m) over every checked pair at `angles_deg`, and
    /// the link pair it belongs to (`None` when the rig has no pairs).
    pub fn min_distance(&mut self, angles_deg: &[f32]) -> (f32, Option<(usize, usize)>) {
        let (d, k) = self.measure(angles_deg);
        (d, k.map(|k| (self.pairs[k].a, self.pairs[k].b)))
    }

    /// Moves `angles_deg` (servo order, degrees, inside the limits) to a pose with every
    /// pair at least [`CLEARANCE_M`] apart, if it is not one already; see the module
    /// docs. Real-time path: no allocation.
    pub fn apply(&mut self, angles_deg: &mut [f32]) -> CollisionReport {
        let n = self.input.len().min(angles_deg.len());
        let (d0, _) = self.measure(angles_deg);
        let mut report = CollisionReport {
            min_distance_before_m: d0,
            min_distance_m: d0,
            ..CollisionReport::default()
        };
        if d0 >= CLEARANCE_M {
            self.last_safe[..n].copy_from_slice(&angles_deg[..n]);
            return report;
        }
        report.corrected = true;
        report.pairs_violating = self
            .contacts
            .iter()
            .filter(|c| c.distance < CLEARANCE_M)
            .count();
        self.input[..n].copy_from_slice(&angles_deg[..n]);
        let mut d = d0;
        for _ in 0..MAX_ITERATIONS {
            self.project_step(angles_deg);
            d = self.measure(angles_deg).0;
            if d >= CLEARANCE_M {
                break;
            }
        }
        if d < CLEARANCE_M {
            report.blended = true;
            d = self.blend_back(angles_deg);
        }
        report.min_distance_m = d;
        report.moved_deg = (0..n).map(|i| (angles_deg[i] - self.input[i]).abs()).sum();
        if d >= CLEARANCE_M {
            self.last_safe[..n].copy_from_slice(&angles_deg[..n]);
        }
        report
    }

    /// One round of gradient projection over every pair closer than the clearance,
    /// using the link poses of the last [`Self::measure`].
    fn project_step(&mut self, angles_deg: &mut [f32]) {
        let target = CLEARANCE_M + TARGET_SLACK_M;
        for k in 0..self.pairs.len() {
            let c = self.contacts[k];
            if c.distance >= CLEARANCE_M {
                continue;
            }
            let (j0, j1) = self.pairs[k].joints;
            // Gradient of the distance per joint (m/rad), the weighted norm.
            let mut norm = 0.0f32;
            for pj in &self.joints[j0..j1] {
                let g = self.gradient(pj, &c);
                if Self::blocked(pj.servo, g, angles_deg, &self.min_deg, &self.max_deg) {
                    continue;
                }
                norm += pj.weight * g * g;
            }
            if norm < 1e-12 {
                continue;
            }
            let lambda = (target - c.distance) / norm;
            for pj in &self.joints[j0..j1] {
                let g = self.gradient(pj, &c);
                let s = pj.servo;
                if Self::blocked(s, g, angles_deg, &self.min_deg, &self.max_deg) {
                    continue;
                }
                let step = (pj.weight * g * lambda).to_degrees();
                angles_deg[s] = (angles_deg[s] + step).clamp(self.min_deg[s], self.max_deg[s]);
            }
        }
    }

    /// Whether servo `s` sits at a limit the gradient direction `g` would push past.
    fn blocked(s: usize, g: f32, angles: &[f32], min: &[f32], max: &[f32]) -> bool {
        (g > 0.0 && angles[s] >= max[s]) || (g < 0.0 && angles[s] <= min[s])
    }

    /// d(distance)/dθ (m/rad) of joint `pj` at contact `c`.
    fn gradient(&self, pj: &PairJoint, c: &Contact) -> f32 {
        let link = pj.servo + 1;
        let w = self.rot[link] * self.axes[pj.servo];
        let o = self.pos[link];
        let p = if pj.side > 0.0 { c.pb } else { c.pa };
        pj.side * c.normal.dot(w.cross(p - o))
    }

    /// Blend `angles_deg` (the corrected pose) toward the last safe pose: the smallest
    /// blend factor found safe by bisection. Returns the resulting min distance.
    fn blend_back(&mut self, angles_deg: &mut [f32]) -> f32 {
        let n = self.trial.len().min(angles_deg.len());
        self.corrected[..n].copy_from_slice(&angles_deg[..n]);
        let (mut lo, mut hi) = (0.0f32, 1.0f32);
        let mut best_d = {
            self.trial[..n].copy_from_slice(&self.last_safe[..n]);
            let t = std::mem::take(&mut self.trial);
            let d = self.measure(&t).0;
            self.trial = t;
            d
        };
        for _ in 0..BLEND_STEPS {
            let mid = 0.5 * (lo + hi);
            for i in 0..n {
                self.trial[i] = self.corrected[i] + mid * (self.last_safe[i] - self.corrected[i]);
            }
            let t = std::mem::take(&mut self.trial);
            let d = self.measure(&t).0;
            self.trial = t;
            if d >= CLEARANCE_M {
                hi = mid;
                best_d = d;
            } else {
                lo = mid;
            }
        }
        for (i, a) in angles_deg.iter_mut().enumerate().take(n) {
            let v = self.corrected[i] + hi * (self.last_safe[i] - self.corrected[i]);
            *a = v.clamp(self.min_deg[i], self.max_deg[i]);
        }
        if hi < 1.0 {
            best_d
        } else {
            self.measure(angles_deg).0
        }
    }

    /// Link poses, world capsules and every pair's closest approach at `angles_deg`;
    /// returns the smallest distance and its pair index.
    fn measure(&mut self, angles_deg: &[f32]) -> (f32, Option<usize>) {
        self.body.link_poses(
            &self.kin,
            Mat3::IDENTITY,
            Vec3::ZERO,
            angles_deg,
            &mut self.rot,
            &mut self.pos,
        );
        for ((l, c), w) in self.capsules.iter().zip(self.world.iter_mut()) {
            let (r, p) = (self.rot[*l], self.pos[*l]);
            *w = Capsule {
                a: p + r * c.a,
                b: p + r * c.b,
                radius: c.radius,
            };
        }
        let mut best = (f32::INFINITY, None);
        for (k, pair) in self.pairs.iter().enumerate() {
            let mut contact = Contact {
                distance: f32::INFINITY,
                ..Contact::default()
            };
            for &(i, j) in &self.capsule_pairs[pair.caps.0..pair.caps.1] {
                let (ca, cb) = (self.world[i], self.world[j]);
                let (pa, pb) = closest_points_segments(ca.a, ca.b, cb.a, cb.b);
                let gap = pb - pa;
                let len = gap.length();
                let d = len - ca.radius - cb.radius;
                if d < contact.distance {
                    let normal = if len > 1e-6 {
                        gap / len
                    } else {
                        // The segments cross: push the capsules' centres apart.
                        (cb.center() - ca.center()).normalize_or(Vec3::Y)
                    };
                    contact = Contact {
                        distance: d,
                        pa,
                        pb,
                        normal,
                    };
                }
            }
            self.contacts[k] = contact;
            if contact.distance < best.0 {
                best = (contact.distance, Some(k));
            }
        }
        best
    }
}

/// The closest points of segments `p1`–`q1` and `p2`–`q2` (Ericson, *Real-Time
/// Collision Detection*, 5.1.9), degenerate segments included.
pub fn closest_points_segments(p1: Vec3, q1: Vec3, p2: Vec3, q2: Vec3) -> (Vec3, Vec3) {
    const EPS: f32 = 1e-12;
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.dot(d1);
    let e = d2.dot(d2);
    let f = d2.dot(r);
    let (s, t);
    if a <= EPS && e <= EPS {
        return (p1, p2);
    }
    if a <= EPS {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s0 = if denom > EPS {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    (p1 + d1 * s, p2 + d2 * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_segments_meet() {
        let (a, b) = closest_points_segments(
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, -1.0, 0.5),
            Vec3::new(0.0, 1.0, 0.5),
        );
        assert!((a - Vec3::ZERO).length() < 1e-6);
        assert!((b - Vec3::new(0.0, 0.0, 0.5)).length() < 1e-6);
    }

    #[test]
    fn parallel_and_point_segments() {
        let (a, b) = closest_points_segments(
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(0.5, 1.0, 0.0),
            Vec3::new(2.5, 1.0, 0.0),
        );
        assert!((a - b).length() - 1.0 < 1e-6);
        let (a, b) = closest_points_segments(Vec3::ZERO, Vec3::ZERO, Vec3::X, Vec3::X * 2.0);
        assert_eq!((a, b), (Vec3::ZERO, Vec3::X));
        let (a, b) = closest_points_segments(
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(2.0, 1.0, 0.0),
            Vec3::new(2.0, 1.0, 0.0),
        );
        assert_eq!((a, b), (Vec3::X, Vec3::new(2.0, 1.0, 0.0)));
    }
}
