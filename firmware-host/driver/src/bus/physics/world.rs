//! The rig as a `rapier3d` multibody: one rigid body per link of the rig's
//! [`BodyModel`] (its mass, centre of mass and inertia; capsule colliders; soles as thin
//! boxes), one revolute multibody joint with a motor per servo, the base free (standing)
//! or fixed (mounted), a floor, gravity.

use super::PhysicsOptions;
use glam::{Mat3, Quat, Vec3};
use rapier3d::prelude::{
    ActiveHooks, ColliderBuilder, GenericJointBuilder, JointAxesMask, JointAxis, MassProperties,
    MotorModel, MultibodyJointHandle, PairFilterContext, PhysicsHooks, PhysicsWorld,
    RigidBodyBuilder, RigidBodyHandle, SolverFlags,
};
use retarget::body::{BodyModel, Support};
use retarget::mapping::RigKinematics;
use retarget::rig::Rig;

/// Sole boxes' thickness (m): thin, their bottom face is the sole.
pub(crate) const SOLE_THICKNESS_M: f32 = 0.006;
/// Height of a mounted rig's base above the floor (m).
pub(crate) const MOUNT_HEIGHT_M: f32 = 1.0;
/// Gap left under the lowest sole at the start (m).
const START_CLEARANCE_M: f32 = 0.0005;

/// glam 0.30 (the workspace's) → rapier's vector.
pub(crate) fn rv(v: Vec3) -> rapier3d::math::Vector {
    rapier3d::math::Vector::new(v.x, v.y, v.z)
}

/// rapier's vector → glam 0.30.
pub(crate) fn gv(v: rapier3d::math::Vector) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

/// glam 0.30 rotation → rapier's.
pub(crate) fn rq(q: Quat) -> rapier3d::math::Rotation {
    rapier3d::math::Rotation::from_xyzw(q.x, q.y, q.z, q.w).normalize()
}

/// rapier's rotation → glam 0.30.
pub(crate) fn gq(q: rapier3d::math::Rotation) -> Quat {
    Quat::from_xyzw(q.x, q.y, q.z, q.w)
}

fn rm(m: Mat3) -> rapier3d::math::Matrix {
    let c = m.to_cols_array();
    rapier3d::math::Matrix::from_cols_array(&c)
}

/// Which collider pairs may touch: the floor with anything, two links only when the body
/// model lists them as a collision pair (neighbours always overlap at their joint).
pub(crate) struct PairFilter {
    n: usize,
    allowed: Vec<bool>,
}

impl PairFilter {
    fn new(body: &BodyModel) -> PairFilter {
        let n = body.links.len();
        let mut allowed = vec![false; n * n];
        for (a, b) in body.collision_pairs() {
            allowed[a * n + b] = true;
            allowed[b * n + a] = true;
        }
        PairFilter { n, allowed }
    }

    /// Whether links `a` and `b` (collider user data − 1) may collide.
    fn links_may_touch(&self, a: usize, b: usize) -> bool {
        a < self.n && b < self.n && self.allowed[a * self.n + b]
    }
}

impl PhysicsHooks for PairFilter {
    fn filter_contact_pair(&self, ctx: &PairFilterContext) -> Option<SolverFlags> {
        let tag = |h| ctx.colliders.get(h).map_or(0, |c| c.user_data as usize);
        let (a, b) = (tag(ctx.collider1), tag(ctx.collider2));
        // 0 = the floor; link k has user data k + 1.
        if a == 0 || b == 0 || self.links_may_touch(a - 1, b - 1) {
            Some(SolverFlags::COMPUTE_RIGID_IMPULSES)
        } else {
            None
        }
    }
}

/// The built world and the handles the plant needs.
pub(crate) struct Built {
    pub world: PhysicsWorld,
    pub hooks: PairFilter,
    /// Rigid body of each link.
    pub bodies: Vec<RigidBodyHandle>,
    /// Multibody joint of each servo.
    pub joints: Vec<MultibodyJointHandle>,
}

/// Builds the world for `rig` (whose body is `body`) at the pose `start_deg`.
pub(crate) fn build(
    rig: &Rig,
    body: &BodyModel,
    start_deg: &[f32],
    opts: &PhysicsOptions,
) -> Result<Built, String> {
    let mut world = PhysicsWorld::new();
    world.gravity = rapier3d::math::Vector::new(0.0, -opts.gravity_m_s2, 0.0);
    world.integration_parameters.dt = (1.0 / opts.substep_hz) as f32;
    world.integration_parameters.num_solver_iterations = opts.solver_iterations.max(1);
    world.integration_parameters.num_internal_pgs_iterations = opts.pgs_iterations.max(1);
    // A 0.7 m robot with 2 cm capsules: errors and prediction in tenths of millimetres.
    world.integration_parameters.length_unit = 0.1;

    let kin = RigKinematics::new(rig);
    let n = body.links.len();
    // Links at the zero pose (the multibody starts at zero; the start pose is applied as
    // joint displacements below).
    let zeros = vec![0.0f32; rig.servos.len()];
    let (mut rot, mut pos) = (vec![Mat3::IDENTITY; n], vec![Vec3::ZERO; n]);
    kin.link_poses(Mat3::IDENTITY, Vec3::ZERO, &zeros, &mut rot, &mut pos);
    let base_y = match rig.support {
        Support::Standing => {
            // Stand the start pose on the floor: the lowest sole corner at the floor.
            let (mut r2, mut p2) = (vec![Mat3::IDENTITY; n], vec![Vec3::ZERO; n]);
            kin.link_poses(Mat3::IDENTITY, Vec3::ZERO, start_deg, &mut r2, &mut p2);
            let lowest = body
                .soles
                .iter()
                .flat_map(|s| s.corners().map(|c| p2[s.link] + r2[s.link] * c))
                .map(|c| c.y)
                .fold(f32::INFINITY, f32::min);
            if lowest.is_finite() {
                -lowest + START_CLEARANCE_M
            } else {
                MOUNT_HEIGHT_M
            }
        }
        Support::Mounted => MOUNT_HEIGHT_M,
    };

    // The floor: a fixed slab whose top is y = 0.
    let floor =
        world.insert_body(RigidBodyBuilder::fixed().translation(rv(Vec3::new(0.0, -0.5, 0.0))));
    world.insert_collider(
        ColliderBuilder::cuboid(50.0, 0.5, 50.0)
            .friction(opts.friction)
            .user_data(0),
        Some(floor),
    );

    let mut bodies = Vec::with_capacity(n);
    for (k, l) in body.links.iter().enumerate() {
        let builder = if k == 0 && rig.support == Support::Mounted {
            RigidBodyBuilder::fixed()
        } else {
            RigidBodyBuilder::dynamic()
        };
        let pose = rapier3d::math::Pose::from_parts(
            rv(pos[k] + Vec3::new(0.0, base_y, 0.0)),
            rq(Quat::from_mat3(&rot[k])),
        );
        let mprops = MassProperties::with_inertia_matrix(rv(l.com), l.mass_kg, rm(l.inertia));
        let h = world.insert_body(
            builder
                .pose(pose)
                .additional_mass_properties(mprops)
                .can_sleep(false),
        );
        for c in &l.capsules {
            world.insert_collider(
                ColliderBuilder::capsule_from_endpoints(rv(c.a), rv(c.b), c.radius)
                    .density(0.0)
                    .friction(opts.friction)
                    .active_hooks(ActiveHooks::FILTER_CONTACT_PAIRS)
                    .user_data((k + 1) as u128),
                Some(h),
            );
        }
        for s in body.soles.iter().filter(|s| s.link == k) {
            let (hx, hz) = s.half_extents();
            let hy = SOLE_THICKNESS_M / 2.0;
            world.insert_collider(
                ColliderBuilder::cuboid(hx, hy, hz)
                    .translation(rv(s.center() + Vec3::new(0.0, hy, 0.0)))
                    .density(0.0)
                    .friction(opts.friction)
                    .active_hooks(ActiveHooks::FILTER_CONTACT_PAIRS)
                    .user_data((k + 1) as u128),
                Some(h),
            );
        }
        bodies.push(h);
    }

    let mut joints = Vec::with_capacity(rig.servos.len());
    let mut handles: Vec<Option<MultibodyJointHandle>> = vec![None; rig.servos.len()];
    for i in rig.kinematic_order() {
        let s = &rig.servos[i];
        let g = &s.geometry;
        let axis = g.axis.normalize_or(Vec3::Z);
        // The engine's free axis is the joint frames' X: turn X onto the servo's axis.
        let align = Quat::from_rotation_arc(Vec3::X, axis);
        let origin_rot = Quat::from_mat3(&g.origin_rot);
        let frame1 = rapier3d::math::Pose::from_parts(rv(g.origin_xyz), rq(origin_rot * align));
        let frame2 = rapier3d::math::Pose::from_parts(rv(Vec3::ZERO), rq(align));
        let parent_link = g.parent.map_or(0, |p| p + 1);
        let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .local_frame1(frame1)
            .local_frame2(frame2)
            .limits(
                JointAxis::AngX,
                [s.min_deg.to_radians(), s.max_deg.to_radians()],
            )
            .motor_model(JointAxis::AngX, MotorModel::ForceBased)
            .motor_position(JointAxis::AngX, 0.0, 0.0, 0.0)
            .motor_max_force(JointAxis::AngX, 0.0)
            .build();
        handles[i] = world.multibody_joints.insert(
            bodies[parent_link],
            bodies[BodyModel::link_of_servo(i)],
            joint,
            true,
        );
    }
    for (i, h) in handles.into_iter().enumerate() {
        joints.push(h.ok_or_else(|| {
            format!(
                "servo `{}`: the engine refused its joint (a loop in the mount tree?)",
                rig.servos[i].name
            )
        })?);
    }

    // The start pose as joint displacements, then the link poses from it.
    if start_deg.iter().any(|d| *d != 0.0) {
        apply_start_pose(&mut world, &joints, start_deg);
    }
    let hooks = PairFilter::new(body);
    Ok(Built {
        world,
        hooks,
        bodies,
        joints,
    })
}

/// Sets every joint's coordinate to its start angle and moves the links there.
fn apply_start_pose(world: &mut PhysicsWorld, joints: &[MultibodyJointHandle], start_deg: &[f32]) {
    let Some(&first) = joints.first() else {
        return;
    };
    // Each joint's generalised coordinate sits at its link's assembly id.
    let ids: Vec<(usize, f32)> = joints
        .iter()
        .zip(start_deg)
        .filter_map(|(h, d)| {
            world
                .multibody_joints
                .get(*h)
                .and_then(|(m, link)| m.link(link).map(|l| (l.assembly_id(), d.to_radians())))
        })
        .collect();
    let Some((mb, _)) = world.multibody_joints.get_mut(first) else {
        return;
    };
    let mut disp = vec![0.0f32; mb.ndofs()];
    for (k, a) in ids {
        if let Some(slot) = disp.get_mut(k) {
            *slot = a;
        }
    }
    mb.apply_displacements(&disp);
    mb.forward_kinematics(&world.bodies, false);
    mb.update_rigid_bodies(&mut world.bodies, false);
}
