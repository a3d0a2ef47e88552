//! Batched, differentiable forward kinematics on candle tensors.
//!
//! The tokenizer's spatial loss (paper: `‖FK(D̂) − FK(D)‖₁`) needs joint positions of
//! every frame of a batch, with gradients back to the 147-dim pose. This is
//! [`retarget::fk::forward_kinematics`] written with tensor ops: 6D → rotation by
//! Gram–Schmidt (PyTorch3D rows, as `retarget::rotation::mat3_from_6d`), then the SMPL
//! chain `G_j = G_parent · R_j`, `p_j = p_parent + G_parent · offset_j`.
//!
//! The chain itself is one custom op with a hand-written backward pass: written with
//! candle's slicing ops, each joint's `narrow` costs a full-size zero-padded gradient in
//! the backward pass, which made FK most of a training step. Degenerate 6D input is kept
//! finite by an epsilon in the norms (retarget falls back to the identity instead; the two
//! agree on valid rotations).

use candle_core::{CpuStorage, CustomOp2, Device, Layout, Result, Shape, Tensor, D};
use retarget::motion::FRAME_DIMS;
use retarget::skeleton::{Skeleton, NUM_JOINTS, PARENTS};

const NORM_EPS: f64 = 1e-8;

/// Forward kinematics for one skeleton, ready to run on batches of frames.
#[derive(Debug, Clone)]
pub struct FkTensor {
    chain: Chain,
}

impl FkTensor {
    /// FK for `skel`. Tensors stay on the frames' device (the chain runs on the CPU).
    pub fn new(skel: &Skeleton, _device: &Device) -> Result<Self> {
        Ok(Self {
            chain: Chain {
                offsets: *skel.offsets(),
            },
        })
    }

    /// Joint positions (`[.., 24, 3]`, metres) of frames `[.., 147]` (root + 24 × 6D).
    pub fn positions(&self, frames: &Tensor) -> Result<Tensor> {
        let dims = frames.dims().to_vec();
        let Some((&last, lead)) = dims.split_last() else {
            candle_core::bail!("fk: frames must have at least one dimension")
        };
        if last != FRAME_DIMS {
            candle_core::bail!("fk: frames have {last} values, expected {FRAME_DIMS}")
        }
        let flat = frames.reshape(((), FRAME_DIMS))?;
        let n = flat.dim(0)?;
        let root = flat.narrow(1, 0, 3)?.contiguous()?;
        let rot = rot6d_to_rows(
            &flat
                .narrow(1, 3, 6 * NUM_JOINTS)?
                .reshape((n, NUM_JOINTS, 6))?,
        )?
        .contiguous()?;
        let out = root.apply_op2(&rot, self.chain.clone())?; // [n, 24, 3]
        let mut shape = lead.to_vec();
        shape.extend([NUM_JOINTS, 3]);
        out.reshape(shape)
    }
}

/// The SMPL chain as a custom op: root `[n, 3]` and local rotations `[n, 24, 3, 3]`
/// (rows) → joint positions `[n, 24, 3]`.
#[derive(Debug, Clone)]
struct Chain {
    offsets: [glam::Vec3; NUM_JOINTS],
}

type M3 = [[f32; 3]; 3];

fn mat_at(rot: &[f32], j: usize) -> M3 {
    let r = &rot[j * 9..j * 9 + 9];
    [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]]
}

fn mul(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for k in 0..3 {
            c[i][k] = a[i][0] * b[0][k] + a[i][1] * b[1][k] + a[i][2] * b[2][k];
        }
    }
    c
}

fn mul_vec(a: &M3, v: [f32; 3]) -> [f32; 3] {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

impl Chain {
    /// Global rotations of one frame's joints.
    fn globals(rot: &[f32]) -> [M3; NUM_JOINTS] {
        let mut g = [[[0.0; 3]; 3]; NUM_JOINTS];
        for (j, parent) in PARENTS.iter().enumerate() {
            let local = mat_at(rot, j);
            g[j] = match *parent {
                None => local,
                Some(p) => mul(&g[p], &local),
            };
        }
        g
    }

    fn forward(&self, root: &[f32], rot: &[f32], out: &mut [f32]) {
        let g = Self::globals(rot);
        for (j, parent) in PARENTS.iter().enumerate() {
            let p = match *parent {
                None => [root[0], root[1], root[2]],
                Some(p) => {
                    let m = mul_vec(&g[p], self.offsets[j].to_array());
                    let q = &out[p * 3..p * 3 + 3];
                    [q[0] + m[0], q[1] + m[1], q[2] + m[2]]
                }
            };
            out[j * 3..j * 3 + 3].copy_from_slice(&p);
        }
    }

    /// Reverse mode through one frame: `gpos` (`24 × 3`) → gradients of root and locals.
    fn backward(&self, rot: &[f32], gpos: &[f32], groot: &mut [f32], grot: &mut [f32]) {
        let g = Self::globals(rot);
        let mut gp = [[0.0f32; 3]; NUM_JOINTS];
        for (j, v) in gp.iter_mut().enumerate() {
            v.copy_from_slice(&gpos[j * 3..j * 3 + 3]);
        }
        let mut gg = [[[0.0f32; 3]; 3]; NUM_JOINTS];
        for j in (0..NUM_JOINTS).rev() {
            let Some(p) = PARENTS[j] else {
                groot.copy_from_slice(&gp[j]);
                for (a, row) in gg[j].iter().enumerate() {
                    grot[j * 9 + a * 3..j * 9 + a * 3 + 3].copy_from_slice(row);
                }
                continue;
            };
            let o = self.offsets[j].to_array();
            let r = mat_at(rot, j);
            let (gpj, ggj) = (gp[j], gg[j]);
            for a in 0..3 {
                gp[p][a] += gpj[a];
                for b in 0..3 {
                    // p_j = p_p + G_p o_j and G_j = G_p R_j.
                    gg[p][a][b] += gpj[a] * o[b]
                        + ggj[a][0] * r[b][0]
                        + ggj[a][1] * r[b][1]
                        + ggj[a][2] * r[b][2];
                }
            }
            // ∂L/∂R_j = G_pᵀ · ∂L/∂G_j.
            let gpm = &g[p];
            for a in 0..3 {
                for b in 0..3 {
                    grot[j * 9 + a * 3 + b] =
                        gpm[0][a] * ggj[0][b] + gpm[1][a] * ggj[1][b] + gpm[2][a] * ggj[2][b];
                }
            }
        }
    }
}

fn contiguous_f32<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    let Some((a, b)) = l.contiguous_offsets() else {
        candle_core::bail!("fk: {what} must be contiguous")
    };
    match s {
        CpuStorage::F32(v) => Ok(&v[a..b]),
        _ => candle_core::bail!("fk: {what} must be f32"),
    }
}

impl CustomOp2 for Chain {
    fn name(&self) -> &'static str {
        "smpl-fk-chain"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let root = contiguous_f32(s1, l1, "root")?;
        let rot = contiguous_f32(s2, l2, "rotations")?;
        let n = root.len() / 3;
        if rot.len() != n * NUM_JOINTS * 9 {
            candle_core::bail!("fk: {n} roots but {} rotation values", rot.len())
        }
        let mut out = vec![0.0f32; n * NUM_JOINTS * 3];
        for ((r, m), o) in root
            .chunks_exact(3)
            .zip(rot.chunks_exact(NUM_JOINTS * 9))
            .zip(out.chunks_exact_mut(NUM_JOINTS * 3))
        {
            self.forward(r, m, o);
        }
        Ok((CpuStorage::F32(out), Shape::from((n, NUM_JOINTS, 3))))
    }

    fn bwd(
        &self,
        root: &Tensor,
        rot: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let n = root.dim(0)?;
        let rotv: Vec<f32> = rot.flatten_all()?.to_vec1()?;
        let gv: Vec<f32> = grad.flatten_all()?.to_vec1()?;
        let mut groot = vec![0.0f32; n * 3];
        let mut grot = vec![0.0f32; n * NUM_JOINTS * 9];
        for (((m, g), gr), gm) in rotv
            .chunks_exact(NUM_JOINTS * 9)
            .zip(gv.chunks_exact(NUM_JOINTS * 3))
            .zip(groot.chunks_exact_mut(3))
            .zip(grot.chunks_exact_mut(NUM_JOINTS * 9))
        {
            self.backward(m, g, gr, gm);
        }
        let dev = root.device();
        Ok((
            Some(Tensor::from_vec(groot, (n, 3), dev)?),
            Some(Tensor::from_vec(grot, (n, NUM_JOINTS, 3, 3), dev)?),
        ))
    }
}

fn normalize(v: &Tensor) -> Result<Tensor> {
    let norm = (v.sqr()?.sum_keepdim(D::Minus1)? + NORM_EPS)?.sqrt()?;
    v.broadcast_div(&norm)
}

fn cross(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    let c = |t: &Tensor, i: usize| t.narrow(D::Minus1, i, 1);
    let (ax, ay, az) = (c(a, 0)?, c(a, 1)?, c(a, 2)?);
    let (bx, by, bz) = (c(b, 0)?, c(b, 1)?, c(b, 2)?);
    Tensor::cat(
        &[
            ((&ay * &bz)? - (&az * &by)?)?,
            ((&az * &bx)? - (&ax * &bz)?)?,
            ((&ax * &by)? - (&ay * &bx)?)?,
        ],
        D::Minus1,
    )
}

/// Rotation matrices (`[.., 3, 3]`, rows) from 6D (`[.., 6]`, the first two rows).
pub fn rot6d_to_rows(d: &Tensor) -> Result<Tensor> {
    let r0 = normalize(&d.narrow(D::Minus1, 0, 3)?)?;
    let a1 = d.narrow(D::Minus1, 3, 3)?;
    let dot = (&r0 * &a1)?.sum_keepdim(D::Minus1)?;
    let r1 = normalize(&(a1 - r0.broadcast_mul(&dot)?)?)?;
    let r2 = cross(&r0, &r1)?;
    Tensor::stack(&[r0, r1, r2], D::Minus2)
}
