//! The Mamba selective scan as one differentiable op.
//!
//! `h_t = a_t ⊙ h_{t−1} + u_t`, `y_t[d] = Σ_n h_t[d, n] c_t[n]`, from `h_{−1} = 0`, with
//! `a`, `u`: B × L × D × N and `c`: B × L × N; returns y: B × L × D. Written with candle
//! ops, the scan slices one time step at a time, and the backward pass of every slice
//! builds and adds a full-size zero-padded gradient: that made the backward pass eight
//! times the forward. Here the forward is one loop and the backward the reverse loop:
//!
//! `g_h_t = g_y_t ⊗ c_t + a_{t+1} ⊙ g_h_{t+1}`, `g_u_t = g_h_t`,
//! `g_a_t = g_h_t ⊙ h_{t−1}`, `g_c_t[n] = Σ_d g_y_t[d] h_t[d, n]`.

use candle_core::{CpuStorage, CustomOp3, Layout, Result, Shape, Tensor};

/// `y` of the selective scan (see the module docs); `a`, `u`, `c` must be f32 on the CPU.
pub fn selective_scan(a: &Tensor, u: &Tensor, c: &Tensor) -> Result<Tensor> {
    let (b, l, d, n) = a.dims4()?;
    if u.dims4()? != (b, l, d, n) || c.dims3()? != (b, l, n) {
        candle_core::bail!(
            "selective_scan: a {:?}, u {:?}, c {:?} do not match",
            a.dims(),
            u.dims(),
            c.dims()
        )
    }
    a.contiguous()?
        .apply_op3(&u.contiguous()?, &c.contiguous()?, Scan { b, l, d, n })
}

#[derive(Debug, Clone, Copy)]
struct Scan {
    b: usize,
    l: usize,
    d: usize,
    n: usize,
}

fn slice<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    match (s, l.contiguous_offsets()) {
        (CpuStorage::F32(v), Some((a, b))) => Ok(&v[a..b]),
        _ => candle_core::bail!("selective_scan: {what} must be a contiguous f32 tensor"),
    }
}

impl Scan {
    /// Every state `h_t` (B × L × D × N) and the outputs (B × L × D).
    fn run(&self, a: &[f32], u: &[f32], c: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let Scan { b, l, d, n } = *self;
        let dn = d * n;
        let mut hs = vec![0f32; b * l * dn];
        let mut ys = vec![0f32; b * l * d];
        for bi in 0..b {
            for t in 0..l {
                let at = (bi * l + t) * dn;
                let ct = &c[(bi * l + t) * n..(bi * l + t + 1) * n];
                for di in 0..d {
                    let mut acc = 0f32;
                    for (ni, &cn) in ct.iter().enumerate() {
                        let i = at + di * n + ni;
                        let prev = if t == 0 { 0.0 } else { hs[i - dn] };
                        let h = a[i] * prev + u[i];
                        hs[i] = h;
                        acc += h * cn;
                    }
                    ys[(bi * l + t) * d + di] = acc;
                }
            }
        }
        (hs, ys)
    }
}

impl CustomOp3 for Scan {
    fn name(&self) -> &'static str {
        "mamba-selective-scan"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (a, u, c) = (
            slice(s1, l1, "a")?,
            slice(s2, l2, "u")?,
            slice(s3, l3, "c")?,
        );
        let (_, ys) = self.run(a, u, c);
        Ok((CpuStorage::F32(ys), Shape::from((self.b, self.l, self.d))))
    }

    fn bwd(
        &self,
        a: &Tensor,
        u: &Tensor,
        c: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let Scan { b, l, d, n } = *self;
        let av: Vec<f32> = a.flatten_all()?.to_vec1()?;
        let uv: Vec<f32> = u.flatten_all()?.to_vec1()?;
        let cv: Vec<f32> = c.flatten_all()?.to_vec1()?;
        let gy: Vec<f32> = grad.flatten_all()?.to_vec1()?;
        let (hs, _) = self.run(&av, &uv, &cv);
        let dn = d * n;
        let mut ga = vec![0f32; b * l * dn];
        let mut gu = vec![0f32; b * l * dn];
        let mut gc = vec![0f32; b * l * n];
        let mut gh = vec![0f32; dn];
        for bi in 0..b {
            gh.iter_mut().for_each(|v| *v = 0.0);
            for t in (0..l).rev() {
                let at = (bi * l + t) * dn;
                let ct = &cv[(bi * l + t) * n..(bi * l + t + 1) * n];
                let gyt = &gy[(bi * l + t) * d..(bi * l + t + 1) * d];
                let gct = &mut gc[(bi * l + t) * n..(bi * l + t + 1) * n];
                for (di, &gyd) in gyt.iter().enumerate() {
                    for (ni, &cn) in ct.iter().enumerate() {
                        let k = di * n + ni;
                        let i = at + k;
                        // gh holds a_{t+1} ⊙ g_h_{t+1} from the step after.
                        let g = gh[k] + gyd * cn;
                        gu[i] = g;
                        ga[i] = if t == 0 { 0.0 } else { g * hs[i - dn] };
                        gct[ni] += gyd * hs[i];
                        gh[k] = g * av[i];
                    }
                }
            }
        }
        let dev = a.device();
        Ok((
            Some(Tensor::from_vec(ga, (b, l, d, n), dev)?),
            Some(Tensor::from_vec(gu, (b, l, d, n), dev)?),
            Some(Tensor::from_vec(gc, (b, l, n), dev)?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, IndexOp, Var};

    /// The scan written with candle ops, as the Mamba block had it.
    fn reference(a: &Tensor, u: &Tensor, c: &Tensor) -> Tensor {
        let (b, l, d, n) = a.dims4().unwrap();
        let mut h = Tensor::zeros((b, d, n), a.dtype(), a.device()).unwrap();
        let mut ys = Vec::new();
        for t in 0..l {
            h = ((a.i((.., t)).unwrap() * &h).unwrap() + u.i((.., t)).unwrap()).unwrap();
            let ct = c.i((.., t)).unwrap().unsqueeze(1).unwrap();
            ys.push(h.broadcast_mul(&ct).unwrap().sum(2).unwrap());
        }
        Tensor::stack(&ys, 1).unwrap()
    }

    #[test]
    fn scan_and_its_gradients_match_the_op_by_op_scan() {
        let dev = Device::Cpu;
        let (b, l, d, n) = (2, 7, 3, 4);
        let vals = |len: usize, k: u32| -> Vec<f32> {
            (0..len as u32)
                .map(|i| (((i * 2654435761u32.wrapping_add(k)) >> 8) % 1000) as f32 / 1000.0)
                .collect()
        };
        let a = Var::from_vec(vals(b * l * d * n, 1), (b, l, d, n), &dev).unwrap();
        let u = Var::from_vec(vals(b * l * d * n, 2), (b, l, d, n), &dev).unwrap();
        let c = Var::from_vec(vals(b * l * n, 3), (b, l, n), &dev).unwrap();
        let w = Tensor::from_vec(vals(b * l * d, 4), (b, l, d), &dev).unwrap();
        let ours = selective_scan(&a, &u, &c).unwrap();
        let theirs = reference(&a, &u, &c);
        let close = |x: &Tensor, y: &Tensor, what: &str| {
            let x: Vec<f32> = x.flatten_all().unwrap().to_vec1().unwrap();
            let y: Vec<f32> = y.flatten_all().unwrap().to_vec1().unwrap();
            let worst = x
                .iter()
                .zip(&y)
                .map(|(p, q)| (p - q).abs())
                .fold(0f32, f32::max);
            assert!(worst < 1e-5, "{what} differs by {worst}");
        };
        close(&ours, &theirs, "y");
        let g1 = (&ours * &w).unwrap().sum_all().unwrap().backward().unwrap();
        let g2 = (&theirs * &w)
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
        for (v, what) in [(&a, "grad a"), (&u, "grad u"), (&c, "grad c")] {
            close(g1.get(v).unwrap(), g2.get(v).unwrap(), what);
        }
    }
}
