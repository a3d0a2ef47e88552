//! What moves the simulated servos' horns when it is not their own first-order model:
//! a [`Plant`] (the physics-simulated rig, [`crate::bus::physics`]) takes every servo's
//! goal and torque state, advances to the clock's present and writes back where each
//! horn is, so the bus, its faults, its timing and the telemetry stay the same.

use super::servo::SimServo;

/// Extra telemetry a plant reports, at most this many columns.
pub const MAX_PLANT_COLUMNS: usize = 8;

/// A physical model behind the simulated servos.
pub trait Plant: Send {
    /// Advances to `now_s` (the device clock), reading each servo's goal and torque
    /// enable and writing back its present position, velocity and load.
    fn advance(&mut self, now_s: f64, servos: &mut [SimServo]);
    /// Names of the plant's telemetry columns (at most [`MAX_PLANT_COLUMNS`]).
    fn telemetry_columns(&self) -> &'static [&'static str];
    /// The present values of those columns, in order (allocation-free).
    fn telemetry(&self, out: &mut [f32]);
    /// What happened over the run so far.
    fn summary(&self) -> PhysicsSummary;
    /// The base link's angular velocity (rad/s, base frame): what a gyro on it reads.
    fn gyro_rad_s(&self) -> Option<glam::Vec3> {
        None
    }
}

/// The physics-simulated rig's account of a run: whether it fell, how far it tilted,
/// slid and hit itself, how often the servos ran out of torque.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PhysicsSummary {
    /// `standing` or `mounted`.
    pub support: &'static str,
    /// Whether the trunk ever tilted past the fall threshold.
    pub fell: bool,
    /// Simulated seconds from the plant's start to the first such moment.
    pub fell_at_s: Option<f64>,
    /// The fall threshold (degrees of trunk tilt from vertical).
    pub fall_tilt_deg: f32,
    /// Largest trunk tilt from vertical (degrees).
    pub max_trunk_tilt_deg: f32,
    /// Lowest height of the base link's origin above the floor (m).
    pub min_base_height_m: f32,
    /// Largest distance a sole slid along the floor while it was down (m).
    pub max_foot_slip_m: f32,
    /// Largest turn of the base about the vertical from its start heading, before any
    /// fall (degrees).
    pub max_base_turn_deg: f32,
    /// Substeps in which two non-neighbouring links touched.
    pub self_contact_substeps: u64,
    /// Most link pairs touching at once.
    pub max_self_contacts: u32,
    /// Fraction of servo-substeps with the position loop at its torque limit.
    pub torque_saturation: f64,
    /// Most servos saturated at once.
    pub max_saturated_servos: u32,
    /// Simulated time (s) and physics substeps run.
    pub simulated_s: f64,
    /// Physics substeps run.
    pub substeps: u64,
    /// Substep length (s).
    pub substep_s: f64,
    /// Simulated time skipped because the clock jumped further than the plant catches up.
    pub skipped_s: f64,
}
