//! Stability certificates: no gain leaves the tracker unless the closed
//! loop it was designed for is proven stable.
//!
//! Two proofs, the cheap one first:
//! - **Lyapunov.** For a discrete closed loop L = Ad − Bd K and the DARE
//!   solution X: if X ≻ 0 and W = X − LᵀXL ≻ 0, then V(x) = xᵀXx decreases
//!   along every trajectory, so ρ(L) < 1. For a continuous one Ac = A − BK
//!   and the CARE (or flow) matrix S: if S ≻ 0 and W = −(AcᵀS + SAc) ≻ 0,
//!   every eigenvalue of Ac has negative real part. W is formed from the
//!   gain actually returned, not taken from the equation, so the proof holds
//!   for the computed gain whatever the solver's error. Each "≻ 0" is a
//!   factorization (LDLᵀ, every pivot > 0) of the matrix minus a floor that dominates the
//!   rounding of forming it (`Tolerances::lyapunov_margin` · K · ε · the scale of the
//!   products). One or two K × K products and two factorizations; the
//!   first, X ≻ 0, is `definite`, which the solution's own check runs and
//!   hands on, so that a tick factors X once.
//! - **Squaring**, when the first does not apply (X is only semi-definite
//!   when a stable mode has no weight; W is when Q is singular): for any
//!   induced norm, ρ(L)^m ≤ ‖Lᵐ‖, so ‖L^(2^k)‖₁ < ½ for some
//!   k ≤ `Tolerances::squarings` proves ρ(L) < 1. A continuous Ac is first mapped
//!   to L = (γI − Ac)⁻¹(γI + Ac), γ = ‖Ac‖₁, which has ρ(L) < 1 exactly
//!   when Ac is Hurwitz. Squaring can never certify an unstable or marginal
//!   loop (then ‖Lᵐ‖ ≥ ρ(L)ᵐ ≥ 1); in f64 it certifies ρ(L)^(2^40) < ½,
//!   i.e. ρ(L) < 1 − 6.3·10⁻¹³, which rounding of an exactly marginal
//!   eigenvalue (≈ 10⁻¹⁶ relative) cannot reach; in f32, with its 11
//!   squarings, ρ(L) < 1 − 3.4·10⁻⁴ against a rounding of ≈ 10⁻⁷.

use crate::linalg::{exceeds, identity, mul, norm1, tmul, Lu, Mat};
use crate::real::Real;

/// The most squarings of the second certificate in any precision (f64's
/// 40, 2^40 ≈ 1.1·10¹²; see `Tolerances::squarings`), for the flop bound.
pub(crate) const MAX_SQUARINGS: usize = 40;

/// Whether X ≻ 0 is proven with the floor of [`schur_stable`]'s Lyapunov
/// proof (its first factorization, which the DARE's gain check runs in
/// its place, `riccati::dare_gain`).
pub(crate) fn definite<T: Real, const K: usize>(x: &Mat<T, K, K>) -> bool {
    let eps = T::EPSILON * T::of(K as f64) * T::TOL.lyapunov_margin;
    let xs = norm1(x);
    xs.is_finite() && exceeds(x, eps * xs)
}

/// Whether ρ(L) < 1 is proven, given the DARE solution `x` behind the gain,
/// the product `xl` = X L (formed by the gain's check already) and whether
/// X ≻ 0 is proven ([`definite`], run by the gain's check too).
pub(crate) fn schur_stable<T: Real, const K: usize>(
    l: &Mat<T, K, K>,
    x: &Mat<T, K, K>,
    xl: &Mat<T, K, K>,
    x_definite: bool,
) -> bool {
    let eps = T::EPSILON * T::of(K as f64) * T::TOL.lyapunov_margin;
    let xs = norm1(x);
    if x_definite && xs.is_finite() {
        // Lᵀ(XL), the upper triangle mirrored (exactly symmetric)
        let mut ltxl = tmul(l, xl);
        for i in 0..K {
            for j in 0..i {
                ltxl[i][j] = ltxl[j][i];
            }
        }
        let mut w = *x;
        for (wr, pr) in w.iter_mut().zip(&ltxl) {
            for (a, b) in wr.iter_mut().zip(pr) {
                *a -= *b;
            }
        }
        let ln = norm1(l);
        if exceeds(&w, eps * xs * (T::ONE + ln) * (T::ONE + ln)) {
            return true;
        }
    }
    squares_to_zero(*l)
}

/// Whether every eigenvalue of `ac` is proven to have negative real part,
/// given the Riccati matrix `s` behind the gain and whether S ≻ 0 is
/// proven ([`definite`], run by the solution's check, `riccati::accept`).
pub(crate) fn hurwitz<T: Real, const K: usize>(
    ac: &Mat<T, K, K>,
    s: &Mat<T, K, K>,
    s_definite: bool,
) -> bool {
    let eps = T::EPSILON * T::of(K as f64) * T::TOL.lyapunov_margin;
    let ss = norm1(s);
    let an = norm1(ac);
    if !(an.is_finite() && ss.is_finite()) {
        return false;
    }
    if s_definite {
        // S Ac as (Acᵀ S)ᵀ (S symmetric: the same terms in the same order),
        // so that `tmul` skips the zeros of Ac's rows (an arm's top rows)
        // W = −(AcᵀS + (AcᵀS)ᵀ), formed in place pair by pair
        let mut w = tmul(ac, s);
        for i in 0..K {
            for j in i..K {
                let v = -(w[j][i] + w[i][j]);
                w[i][j] = v;
                w[j][i] = v;
            }
        }
        if exceeds(&w, T::of(2.0) * eps * ss * an) {
            return true;
        }
    }
    if an == T::ZERO {
        return false; // Ac = 0: every eigenvalue on the axis
    }
    let gamma = an;
    let mut minus = identity::<T, K>();
    let mut plus = identity::<T, K>();
    for i in 0..K {
        for j in 0..K {
            minus[i][j] = minus[i][j] * gamma - ac[i][j];
            plus[i][j] = plus[i][j] * gamma + ac[i][j];
        }
    }
    match Lu::new(minus) {
        Some(lu) => squares_to_zero(lu.solve(&plus)),
        // γ is an eigenvalue of Ac: unstable
        None => false,
    }
}

/// Whether ‖L^(2^k)‖₁ < ½ for some k ≤ `T::TOL.squarings`.
fn squares_to_zero<T: Real, const K: usize>(mut p: Mat<T, K, K>) -> bool {
    let squarings = T::TOL.squarings;
    for k in 0..=squarings {
        let n = norm1(&p);
        if !n.is_finite() || n > T::TOL.overflow {
            return false;
        }
        if n < T::of(0.5) {
            return true;
        }
        if k < squarings {
            p = mul(&p, &p);
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`schur_stable`] with its product formed here.
    fn stable(l: &Mat<f64, 2, 2>, x: &Mat<f64, 2, 2>) -> bool {
        schur_stable(l, x, &mul(x, l), definite(x))
    }

    #[test]
    fn stable_unstable_and_marginal_loops() {
        // continuous: stable, unstable, marginal (a zero eigenvalue), a
        // lightly damped pair, and a Jordan block at 0
        let s = identity::<f64, 2>();
        assert!(hurwitz(&[[-1.0, 0.0], [0.0, -2.0]], &s, definite(&s)));
        assert!(hurwitz(
            &[[0.0, 1.0], [-4.0, -0.01]],
            &[[0.0; 2]; 2],
            definite(&[[0.0; 2]; 2])
        ));
        assert!(!hurwitz(&[[0.0, 1.0], [4.0, -0.2]], &s, definite(&s)));
        let semi = [[0.0, 0.0], [0.0, 1.0]];
        assert!(!hurwitz(&[[0.0, 1.0], [0.0, -1.0]], &semi, definite(&semi)));
        assert!(!hurwitz(&[[0.0, 1.0], [-4.0, 0.0]], &s, definite(&s)));
        assert!(!hurwitz(&[[0.0, 1.0], [0.0, 0.0]], &s, definite(&s)));
        // discrete
        let x = identity::<f64, 2>();
        assert!(stable(&[[0.5, 0.3], [0.0, 0.9]], &x));
        assert!(stable(&[[0.999_999, 1.0], [0.0, 0.999]], &[[0.0; 2]; 2]));
        assert!(!stable(&[[1.0, 1e-3], [0.0, 0.999]], &x));
        assert!(!stable(&[[1.0 + 1e-9, 0.0], [0.0, 0.5]], &x));
        assert!(!stable(&[[0.0, 1.0], [-1.0, 0.0]], &x));
    }
}
