//! How the tokenizer codes where the dancer is ([`RootCoding`]).
//!
//! A dance is the same dance wherever on the floor it is danced and whichever way the
//! dancer faces; a real dancer also travels metres and turns round during a song. The
//! original coding ([`RootCoding::Absolute`]) puts the root's absolute position and the
//! pelvis's absolute orientation into the codes, so a clip far from where the training
//! clips danced, or facing another way, cannot be represented. [`RootCoding::Velocity`]
//! codes the root the way HumanML3D-style motion models do: the horizontal velocity in
//! the dancer's own heading frame, the turn rate, the height, and the pelvis orientation
//! with its heading removed. The codes are then the same at any place and heading; the
//! trajectory is restored on decode by integrating from a start [`Placement`].
//!
//! The coded frame keeps the standard frame's layout (`retarget::motion`, 147 values) and
//! adds one value:
//!
//! | index | standard frame | velocity-coded frame |
//! |---|---|---|
//! | 0, 2 | root x, z (m) | root velocity along the dancer's right and forward (m/s) |
//! | 1 | root height (m) | root height (m) |
//! | 3..9 | pelvis orientation (6D) | pelvis orientation less its heading (6D) |
//! | 9..147 | joints 1..23 (6D) | the same |
//! | 147 | – | turn rate about +Y (rad/s) |
//!
//! The first frame's velocity and turn rate are zero (nothing came before it), so coding
//! then integrating from the first frame's placement gives the frames back exactly (up
//! to rounding). [`RootIntegrator`] integrates one frame at a time, so the offline decode
//! and the stream share every floating-point step.

use candle_core::{Tensor, D};
use glam::{Mat3, Vec3};
use retarget::motion::{FPS, FRAME_DIMS};
use retarget::rotation::{mat3_from_6d, mat3_to_6d};
use serde::{Deserialize, Serialize};

/// Index of the turn rate in a velocity-coded frame.
pub const TURN_RATE_DIM: usize = FRAME_DIMS;

/// How the tokenizer codes the root (the `root` field of `[tokenizer]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum RootCoding {
    /// Absolute root position and pelvis orientation (the first tokenizers; clips are
    /// only moved to their first frame's placement as a whole).
    #[default]
    Absolute,
    /// Velocity in the dancer's heading frame, turn rate, height, heading-free pelvis:
    /// the codes do not depend on where the dancer is or which way it faces.
    Velocity,
}

impl RootCoding {
    /// Values per coded frame.
    pub fn dims(self) -> usize {
        match self {
            RootCoding::Absolute => FRAME_DIMS,
            RootCoding::Velocity => FRAME_DIMS + 1,
        }
    }

    /// The frames (`n × 147`, row-major) as this coding's frames (`n × dims()`).
    pub fn code(self, frames: &[f32]) -> Vec<f32> {
        match self {
            RootCoding::Absolute => frames.to_vec(),
            RootCoding::Velocity => to_velocity(frames),
        }
    }
}

/// Where a dancer stands on the floor and which way it faces: the root's horizontal
/// position and the pelvis's heading (its forward +Z axis turned about the vertical).
/// Moving a clip into the canonical frame (that frame's root over the origin, facing +Z)
/// and back is exact up to float rounding.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Placement {
    /// Root x, metres.
    pub x_m: f32,
    /// Root z, metres.
    pub z_m: f32,
    /// Heading about +Y, radians (0 facing +Z).
    pub heading_rad: f32,
}

impl Placement {
    /// The placement of `frame` (147 values).
    pub fn of(frame: &[f32]) -> Self {
        Self {
            x_m: frame[0],
            z_m: frame[2],
            heading_rad: heading_of(&frame[3..9]),
        }
    }

    /// Moves frames (`n × 147`) so this placement becomes the canonical one.
    pub fn to_canonical(&self, frames: &mut [f32]) {
        for f in frames.chunks_exact_mut(FRAME_DIMS) {
            f[0] -= self.x_m;
            f[2] -= self.z_m;
        }
        crate::augment::rotate_about_vertical(frames, -self.heading_rad);
    }

    /// Undoes [`Self::to_canonical`].
    pub fn restore(&self, frames: &mut [f32]) {
        crate::augment::rotate_about_vertical(frames, self.heading_rad);
        for f in frames.chunks_exact_mut(FRAME_DIMS) {
            f[0] += self.x_m;
            f[2] += self.z_m;
        }
    }
}

/// The heading (radians about +Y, 0 facing +Z) of a pelvis orientation in 6D.
fn heading_of(rot6d: &[f32]) -> f32 {
    let forward = mat3_from_6d(rot6d) * Vec3::Z;
    if forward.x.abs() + forward.z.abs() > 1e-6 {
        forward.x.atan2(forward.z)
    } else {
        0.0 // facing straight up or down: no heading to undo
    }
}

/// `a − b` wrapped into (−π, π].
fn angle_diff(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(std::f32::consts::TAU);
    if d > std::f32::consts::PI {
        d - std::f32::consts::TAU
    } else {
        d
    }
}

/// Standard frames (`n × 147`) → velocity-coded frames (`n × 148`).
pub fn to_velocity(frames: &[f32]) -> Vec<f32> {
    let n = frames.len() / FRAME_DIMS;
    let mut out = Vec::with_capacity(n * (FRAME_DIMS + 1));
    let mut prev: Option<(f32, f32, f32)> = None;
    for f in frames.chunks_exact(FRAME_DIMS) {
        let heading = heading_of(&f[3..9]);
        let (px, pz, ph) = prev.unwrap_or((f[0], f[2], heading));
        let (dx, dz) = (f[0] - px, f[2] - pz);
        let (s, c) = heading.sin_cos();
        // Into the dancer's frame: turn by −heading about +Y.
        let right = c * dx - s * dz;
        let forward = s * dx + c * dz;
        out.push(right * FPS);
        out.push(f[1]);
        out.push(forward * FPS);
        let pelvis = Mat3::from_rotation_y(-heading) * mat3_from_6d(&f[3..9]);
        out.extend_from_slice(&mat3_to_6d(&pelvis));
        out.extend_from_slice(&f[9..FRAME_DIMS]);
        out.push(angle_diff(heading, ph) * FPS);
        prev = Some((f[0], f[2], heading));
    }
    out
}

/// Integrates velocity-coded frames into standard frames, one frame at a time, from a
/// start placement (the placement *before* the first frame: a first frame with zero
/// velocity and turn rate lands on it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RootIntegrator {
    /// Where the last integrated frame stood.
    pub at: Placement,
}

impl RootIntegrator {
    /// An integrator starting at `at`.
    pub fn new(at: Placement) -> Self {
        Self { at }
    }

    /// Integrates `coded` (`n × 148`) and appends the standard frames (`n × 147`).
    pub fn integrate_into(&mut self, coded: &[f32], out: &mut Vec<f32>) {
        for f in coded.chunks_exact(FRAME_DIMS + 1) {
            self.at.heading_rad += f[TURN_RATE_DIM] / FPS;
            let (s, c) = self.at.heading_rad.sin_cos();
            let (right, forward) = (f[0] / FPS, f[2] / FPS);
            self.at.x_m += c * right + s * forward;
            self.at.z_m += -s * right + c * forward;
            out.push(self.at.x_m);
            out.push(f[1]);
            out.push(self.at.z_m);
            let pelvis = Mat3::from_rotation_y(self.at.heading_rad) * mat3_from_6d(&f[3..9]);
            out.extend_from_slice(&mat3_to_6d(&pelvis));
            out.extend_from_slice(&f[9..FRAME_DIMS]);
        }
    }
}

/// Differentiable integration for the training loss: velocity-coded frames
/// `[b, t, 148]` (raw units), each sequence starting at the canonical placement, →
/// (the sequences' frames with the root over the origin and the pelvis's heading
/// removed `[b, t, 147]`, for FK; heading `[b, t, 1]`; root x, z `[b, t, 1]` each).
///
/// World joints are then `R_y(heading) · FK(local) + (x, 0, z)` ([`place_joints`]): the
/// heading is applied to positions, not to the 6D rows (which hold rows of the matrix,
/// and a turn about +Y mixes a row they do not store).
pub fn integrate_tensor(coded: &Tensor) -> candle_core::Result<(Tensor, Tensor, Tensor, Tensor)> {
    let fps = FPS as f64;
    let heading = (coded.narrow(D::Minus1, TURN_RATE_DIM, 1)? / fps)?.cumsum(1)?;
    let (s, c) = (heading.sin()?, heading.cos()?);
    let right = (coded.narrow(D::Minus1, 0, 1)? / fps)?;
    let forward = (coded.narrow(D::Minus1, 2, 1)? / fps)?;
    let dx = ((&c * &right)? + (&s * &forward)?)?;
    let dz = ((&c * &forward)? - (&s * &right)?)?;
    let x = dx.cumsum(1)?;
    let z = dz.cumsum(1)?;
    let zeros = right.zeros_like()?;
    let local = Tensor::cat(
        &[
            &zeros,
            &coded.narrow(D::Minus1, 1, 1)?,
            &zeros,
            &coded.narrow(D::Minus1, 3, FRAME_DIMS - 3)?,
        ],
        D::Minus1,
    )?;
    Ok((local, heading, x, z))
}

/// Joint positions `[b, t, J, 3]` of FK on [`integrate_tensor`]'s local frames, turned
/// by `heading` and moved to `(x, z)` (each `[b, t, 1]`).
pub fn place_joints(
    joints: &Tensor,
    heading: &Tensor,
    x: &Tensor,
    z: &Tensor,
) -> candle_core::Result<Tensor> {
    let s = heading.sin()?.unsqueeze(3)?;
    let c = heading.cos()?.unsqueeze(3)?;
    let jx = joints.narrow(3, 0, 1)?;
    let jy = joints.narrow(3, 1, 1)?;
    let jz = joints.narrow(3, 2, 1)?;
    let wx = ((jx.broadcast_mul(&c)? + jz.broadcast_mul(&s)?)?.broadcast_add(&x.unsqueeze(3)?))?;
    let wz = ((jz.broadcast_mul(&c)? - jx.broadcast_mul(&s)?)?.broadcast_add(&z.unsqueeze(3)?))?;
    Tensor::cat(&[&wx, &jy, &wz], 3)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dancer walking a curve while turning and bobbing, far from the origin.
    fn travelling(n: usize) -> Vec<f32> {
        let mut out = Vec::new();
        for t in 0..n {
            let a = t as f32 / 30.0;
            let mut f = vec![0f32; FRAME_DIMS];
            f[0] = 4.0 + 1.5 * (0.7 * a).sin();
            f[1] = 0.9 + 0.05 * (5.0 * a).sin();
            f[2] = -2.0 + 0.8 * a;
            let pelvis =
                Mat3::from_rotation_y(2.0 + 1.3 * a) * Mat3::from_rotation_x(0.2 * a.sin());
            f[3..9].copy_from_slice(&mat3_to_6d(&pelvis));
            for j in 1..24 {
                let r = Mat3::from_rotation_z(0.1 * j as f32 * (a + j as f32).sin());
                f[3 + 6 * j..9 + 6 * j].copy_from_slice(&mat3_to_6d(&r));
            }
            out.extend(f);
        }
        out
    }

    fn max_diff(a: &[f32], b: &[f32]) -> f32 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max)
    }

    #[test]
    fn coding_then_integrating_from_the_first_placement_gives_the_frames_back() {
        let frames = travelling(300);
        let coded = to_velocity(&frames);
        assert_eq!(coded.len(), 300 * (FRAME_DIMS + 1));
        let mut back = Vec::new();
        RootIntegrator::new(Placement::of(&frames[..FRAME_DIMS])).integrate_into(&coded, &mut back);
        assert!(
            max_diff(&frames, &back) < 1e-3,
            "{}",
            max_diff(&frames, &back)
        );
    }

    #[test]
    fn the_code_does_not_depend_on_place_or_heading() {
        let frames = travelling(120);
        let mut moved = frames.clone();
        crate::augment::rotate_about_vertical(&mut moved, 1.1);
        for f in moved.chunks_exact_mut(FRAME_DIMS) {
            f[0] += 5.0;
            f[2] -= 3.0;
        }
        let (a, b) = (to_velocity(&frames), to_velocity(&moved));
        assert!(max_diff(&a, &b) < 1e-3, "{}", max_diff(&a, &b));
        // And it does move: the travelling clip has velocity and turns.
        assert!(a.chunks_exact(FRAME_DIMS + 1).any(|f| f[2].abs() > 0.5));
        assert!(a
            .chunks_exact(FRAME_DIMS + 1)
            .all(|f| (f[TURN_RATE_DIM] - 1.3).abs() < 1e-2 || f[TURN_RATE_DIM] == 0.0));
    }

    #[test]
    fn the_tensor_integration_matches_the_scalar_one() {
        let frames = travelling(64);
        let mut canonical = frames.clone();
        Placement::of(&frames[..FRAME_DIMS]).to_canonical(&mut canonical);
        let coded = to_velocity(&frames);
        let t = Tensor::from_vec(
            coded.clone(),
            (1, 64, FRAME_DIMS + 1),
            &candle_core::Device::Cpu,
        )
        .unwrap();
        let (local, heading, x, z) = integrate_tensor(&t).unwrap();
        let fk = crate::fk_tensor::FkTensor::new(
            &retarget::skeleton::Skeleton::smpl_neutral(),
            &candle_core::Device::Cpu,
        )
        .unwrap();
        let joints = place_joints(&fk.positions(&local).unwrap(), &heading, &x, &z).unwrap();
        let ours: Vec<f32> = joints.flatten_all().unwrap().to_vec1().unwrap();
        let want: Vec<f32> = fk
            .positions(
                &Tensor::from_vec(canonical, (1, 64, FRAME_DIMS), &candle_core::Device::Cpu)
                    .unwrap(),
            )
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        assert!(max_diff(&ours, &want) < 1e-3, "{}", max_diff(&ours, &want));
    }

    #[test]
    fn turning_through_a_half_turn_does_not_jump() {
        // Headings that cross ±π give a small turn rate, not ±2π.
        let mut frames = Vec::new();
        for t in 0..20 {
            let mut f = vec![0f32; FRAME_DIMS];
            let pelvis = Mat3::from_rotation_y(3.0 + 0.05 * t as f32);
            f[3..9].copy_from_slice(&mat3_to_6d(&pelvis));
            f[1] = 0.9;
            frames.extend(f);
        }
        let coded = to_velocity(&frames);
        for f in coded.chunks_exact(FRAME_DIMS + 1).skip(1) {
            assert!(
                (f[TURN_RATE_DIM] - 1.5).abs() < 1e-2,
                "{}",
                f[TURN_RATE_DIM]
            );
        }
    }
}
