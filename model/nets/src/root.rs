//! How the tokenizer codes where the dancer is ([`RootCoding`]).
//!
//! A dance is the same dance wherever on the floor it is danced; a real dancer also
//! travels metres during a song. The original coding ([`RootCoding::Absolute`]) puts the
//! root's absolute position into the codes, so a dancer far from where the training clips
//! danced cannot be represented. [`RootCoding::Velocity`] codes the root's horizontal
//! velocity instead, in the dancer's own heading frame (so "a step forward" is the same
//! code whichever way the dancer faces); the height and the pelvis orientation are kept
//! as they are. The trajectory is restored on decode by integrating the velocity, turned
//! by each decoded frame's own heading, from a start [`Placement`].
//!
//! Which way the dancer faces is handled per clip, as for the absolute coding: a clip is
//! put in its first frame's canonical placement before it is coded. The heading is *not*
//! coded as a turn rate: integrating a quantized turn rate is a random walk (tried: at
//! 200 training steps the decoded heading drifted so far within a 12-s window that the
//! world MPJPE on real salsa was 710 mm against 193 mm for the pose alone), while the
//! pelvis orientation's heading is decoded per frame and does not drift.
//!
//! The coded frame keeps the standard frame's layout (`retarget::motion`, 147 values):
//!
//! | index | standard frame | velocity-coded frame |
//! |---|---|---|
//! | 0, 2 | root x, z (m) | root velocity along the dancer's right and forward (m/s) |
//! | 1 | root height (m) | root height (m) |
//! | 3.. | pelvis and joints (6D) | the same |
//!
//! The first frame's velocity is zero (nothing came before it), so coding then
//! integrating from the first frame's placement gives the frames back exactly (up to
//! rounding). [`RootIntegrator`] integrates one frame at a time, so the offline decode
//! and the stream share every floating-point step.

use candle_core::{Tensor, D};
use retarget::motion::{FPS, FRAME_DIMS};
use retarget::rotation::{heading_rad, mat3_from_6d};
use serde::{Deserialize, Serialize};

/// How the tokenizer codes the root (the `root` field of `[tokenizer]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum RootCoding {
    /// Absolute root position (the first tokenizers).
    #[default]
    Absolute,
    /// Horizontal velocity in the dancer's heading frame: the codes do not depend on
    /// where the dancer is.
    Velocity,
}

impl RootCoding {
    /// The frames (`n × 147`, row-major) as this coding's frames (`n × 147`).
    pub fn code(self, frames: &[f32]) -> Vec<f32> {
        match self {
            RootCoding::Absolute => frames.to_vec(),
            RootCoding::Velocity => to_velocity(frames),
        }
    }

    /// This coding's frames back to standard frames, appended to `out`: a velocity-coded
    /// root is integrated by `integ`, which carries the path on across calls (a stream
    /// decodes token by token with the same steps as a whole clip).
    pub fn decode_into(self, coded: &[f32], integ: &mut RootIntegrator, out: &mut Vec<f32>) {
        match self {
            RootCoding::Absolute => out.extend_from_slice(coded),
            RootCoding::Velocity => integ.integrate_into(coded, out),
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
/// Facing straight up or down: no heading to undo (0).
fn heading_of(rot6d: &[f32]) -> f32 {
    heading_rad(&mat3_from_6d(rot6d)).unwrap_or(0.0)
}

/// Standard frames (`n × 147`) → velocity-coded frames (`n × 147`).
pub fn to_velocity(frames: &[f32]) -> Vec<f32> {
    let mut out = frames.to_vec();
    let mut prev: Option<(f32, f32)> = None;
    for (f, o) in frames
        .chunks_exact(FRAME_DIMS)
        .zip(out.chunks_exact_mut(FRAME_DIMS))
    {
        let (px, pz) = prev.unwrap_or((f[0], f[2]));
        let (dx, dz) = (f[0] - px, f[2] - pz);
        let (s, c) = heading_of(&f[3..9]).sin_cos();
        // Into the dancer's frame: turn by −heading about +Y.
        o[0] = (c * dx - s * dz) * FPS;
        o[2] = (s * dx + c * dz) * FPS;
        prev = Some((f[0], f[2]));
    }
    out
}

/// Integrates velocity-coded frames into standard frames, one frame at a time, from a
/// start position (the position *before* the first frame: a first frame with zero
/// velocity lands on it). Each frame's velocity is turned by that frame's own heading.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RootIntegrator {
    /// Where the last integrated frame stood (its heading is the last frame's pelvis's).
    pub at: Placement,
}

impl RootIntegrator {
    /// An integrator starting at `at` (its heading is not used).
    pub fn new(at: Placement) -> Self {
        Self { at }
    }

    /// Integrates `coded` (`n × 147`) and appends the standard frames (`n × 147`).
    pub fn integrate_into(&mut self, coded: &[f32], out: &mut Vec<f32>) {
        for f in coded.chunks_exact(FRAME_DIMS) {
            self.at.heading_rad = heading_of(&f[3..9]);
            let (s, c) = self.at.heading_rad.sin_cos();
            let (right, forward) = (f[0] / FPS, f[2] / FPS);
            self.at.x_m += c * right + s * forward;
            self.at.z_m += -s * right + c * forward;
            out.push(self.at.x_m);
            out.push(f[1]);
            out.push(self.at.z_m);
            out.extend_from_slice(&f[3..FRAME_DIMS]);
        }
    }
}

/// The path for the training loss: root x, z (`[b, t, 1]` each) of velocity-coded frames
/// `[b, t, 147]` (raw units) integrated from the origin, each frame's velocity turned by
/// the heading of `heading_from`'s frame (`[b, t, 147]`: the target's, so the path
/// measures the velocities alone; the pelvis has its own loss terms). Differentiable in
/// `coded`.
pub fn integrate_path(
    coded: &Tensor,
    heading_from: &Tensor,
) -> candle_core::Result<(Tensor, Tensor)> {
    let (b, t, _) = heading_from.dims3()?;
    let frames: Vec<f32> = heading_from.flatten_all()?.to_vec1()?;
    let (mut sin, mut cos) = (Vec::with_capacity(b * t), Vec::with_capacity(b * t));
    for f in frames.chunks_exact(FRAME_DIMS) {
        let (s, c) = heading_of(&f[3..9]).sin_cos();
        sin.push(s);
        cos.push(c);
    }
    let s = Tensor::from_vec(sin, (b, t, 1), coded.device())?;
    let c = Tensor::from_vec(cos, (b, t, 1), coded.device())?;
    let fps = FPS as f64;
    let right = (coded.narrow(D::Minus1, 0, 1)? / fps)?;
    let forward = (coded.narrow(D::Minus1, 2, 1)? / fps)?;
    let dx = ((&c * &right)? + (&s * &forward)?)?;
    let dz = ((&c * &forward)? - (&s * &right)?)?;
    Ok((dx.cumsum(1)?, dz.cumsum(1)?))
}

/// The frames `[b, t, 147]` with the root's x, z set to 0: the pose where it stands.
pub fn without_position(frames: &Tensor) -> candle_core::Result<Tensor> {
    let zeros = frames.narrow(D::Minus1, 0, 1)?.zeros_like()?;
    Tensor::cat(
        &[
            &zeros,
            &frames.narrow(D::Minus1, 1, 1)?,
            &zeros,
            &frames.narrow(D::Minus1, 3, FRAME_DIMS - 3)?,
        ],
        D::Minus1,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use retarget::rotation::mat3_to_6d;

    /// A dancer walking a curve while turning and bobbing, far from the origin.
    fn travelling(n: usize) -> Vec<f32> {
        let mut out = Vec::new();
        for t in 0..n {
            let a = t as f32 / 30.0;
            let mut f = vec![0f32; FRAME_DIMS];
            f[0] = 4.0 + 1.5 * (0.7 * a).sin();
            f[1] = 0.9 + 0.05 * (5.0 * a).sin();
            f[2] = -2.0 + 0.8 * a;
            let pelvis = glam::Mat3::from_rotation_y(2.0 + 1.3 * a)
                * glam::Mat3::from_rotation_x(0.2 * a.sin());
            f[3..9].copy_from_slice(&mat3_to_6d(&pelvis));
            for j in 1..24 {
                let r = glam::Mat3::from_rotation_z(0.1 * j as f32 * (a + j as f32).sin());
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
        assert_eq!(coded.len(), frames.len());
        let mut back = Vec::new();
        RootIntegrator::new(Placement::of(&frames[..FRAME_DIMS])).integrate_into(&coded, &mut back);
        assert!(
            max_diff(&frames, &back) < 1e-3,
            "{}",
            max_diff(&frames, &back)
        );
    }

    #[test]
    fn the_code_does_not_depend_on_place_and_a_turned_clip_moves_the_same_way() {
        let frames = travelling(120);
        let mut moved = frames.clone();
        crate::augment::rotate_about_vertical(&mut moved, 1.1);
        for f in moved.chunks_exact_mut(FRAME_DIMS) {
            f[0] += 5.0;
            f[2] -= 3.0;
        }
        let (a, b) = (to_velocity(&frames), to_velocity(&moved));
        // The velocities in the dancer's frame are the same; only the pelvis turned.
        for (fa, fb) in a.chunks_exact(FRAME_DIMS).zip(b.chunks_exact(FRAME_DIMS)) {
            assert!(max_diff(&fa[..3], &fb[..3]) < 1e-3);
            assert!(max_diff(&fa[9..], &fb[9..]) < 1e-6);
        }
        // And it does move: the travelling clip has a velocity.
        assert!(a.chunks_exact(FRAME_DIMS).any(|f| f[2].abs() > 0.5));
        // Translated only, the code is the same value for value.
        let mut shifted = frames.clone();
        for f in shifted.chunks_exact_mut(FRAME_DIMS) {
            f[0] -= 7.0;
        }
        assert!(max_diff(&a, &to_velocity(&shifted)) < 1e-3);
    }

    #[test]
    fn the_tensor_path_matches_the_scalar_integration() {
        let frames = travelling(64);
        let mut canonical = frames.clone();
        Placement::of(&frames[..FRAME_DIMS]).to_canonical(&mut canonical);
        let coded = to_velocity(&canonical);
        let dev = candle_core::Device::Cpu;
        let t = Tensor::from_vec(coded, (1, 64, FRAME_DIMS), &dev).unwrap();
        let std = Tensor::from_vec(canonical.clone(), (1, 64, FRAME_DIMS), &dev).unwrap();
        let (x, z) = integrate_path(&t, &std).unwrap();
        let flat = |t: &Tensor| -> Vec<f32> { t.flatten_all().unwrap().to_vec1().unwrap() };
        let (x, z) = (flat(&x), flat(&z));
        for (i, want) in canonical.chunks_exact(FRAME_DIMS).enumerate() {
            assert!(
                (x[i] - want[0]).abs() < 1e-3 && (z[i] - want[2]).abs() < 1e-3,
                "frame {i}"
            );
        }
        let local = flat(&without_position(&std).unwrap());
        assert_eq!((local[0], local[2]), (0.0, 0.0));
        assert!(max_diff(&local[3..FRAME_DIMS], &canonical[3..FRAME_DIMS]) < 1e-6);
    }
}
