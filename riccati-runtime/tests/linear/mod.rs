//! A linear system ẋ = Ax + Bu with weights Q, R as an [`Arm`], written
//! densely with nalgebra (for the solver tests; M = I, C = 0, G = 0, so the
//! feedforward and the observer see a unit mass).

#![allow(dead_code)]

use nalgebra::DMatrix;
use riccati_runtime::Arm;

/// A linear system as an `Arm` (M = I in mass_times is not used: the
/// feedforward and the observer are off).
#[derive(Clone, Copy, Debug, Default)]
pub struct Lin<const N: usize, const NS: usize, const NR: usize>;

#[derive(Clone, Copy, Debug)]
pub struct LinParams<const N: usize, const NS: usize> {
    pub a: [[f64; NS]; NS],
    pub b: [[f64; N]; NS],
    pub q: [[f64; NS]; NS],
    pub r: [[f64; N]; N],
}

pub fn dm<const R: usize, const C: usize>(m: &[[f64; C]; R]) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |i, j| m[i][j])
}

fn unpack<const NS: usize, const NR: usize>(s: &[f64; NR]) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(NS, NS);
    let mut k = 0;
    for i in 0..NS {
        for j in i..NS {
            m[(i, j)] = s[k];
            m[(j, i)] = s[k];
            k += 1;
        }
    }
    m
}

impl<const N: usize, const NS: usize, const NR: usize> Arm<N, NS, NR> for Lin<N, NS, NR> {
    type Real = f64;
    type Params = LinParams<N, NS>;
    const NAME: &'static str = "linear";
    fn mass_times(_: &Self::Params, _: &[f64; N], v: &[f64; N]) -> [f64; N] {
        *v
    }
    fn coriolis_times(_: &Self::Params, _: &[f64; N], _: &[f64; N], _: &[f64; N]) -> [f64; N] {
        [0.0; N]
    }
    fn gravity(_: &Self::Params, _: &[f64; N]) -> [f64; N] {
        [0.0; N]
    }
    fn state_matrices(p: &Self::Params, _: &[f64; NS]) -> ([[f64; NS]; NS], [[f64; N]; NS]) {
        (p.a, p.b)
    }
    fn riccati_rhs(p: &Self::Params, _: &[f64; NS], s: &[f64; NR]) -> [f64; NR] {
        // eq. 21: Ṡ = −(Q − S G S + S A + Aᵀ S)
        let s = unpack::<NS, NR>(s);
        let (a, b, q, r) = (dm(&p.a), dm(&p.b), dm(&p.q), dm(&p.r));
        let g = &b * r.try_inverse().unwrap() * b.transpose();
        let f = q - &s * g * &s + &s * &a + a.transpose() * &s;
        let mut out = [0.0; NR];
        let mut k = 0;
        for i in 0..NS {
            for j in i..NS {
                out[k] = -f[(i, j)];
                k += 1;
            }
        }
        out
    }
    fn control(p: &Self::Params, x: &[f64; NS], x_ref: &[f64; NS], s: &[f64; NR]) -> [f64; N] {
        let s = unpack::<NS, NR>(s);
        let k = dm(&p.r).try_inverse().unwrap() * dm(&p.b).transpose() * s;
        let mut u = [0.0; N];
        for i in 0..N {
            for j in 0..NS {
                u[i] -= k[(i, j)] * (x[j] - x_ref[j]);
            }
        }
        u
    }
    fn weight_matrices(p: &Self::Params) -> ([[f64; NS]; NS], [[f64; N]; N]) {
        (p.q, p.r)
    }
}
