//! A continuous-time algebraic Riccati equation solver on nalgebra:
//! 0 = Q − S G S + S A + Aᵀ S, G = B R⁻¹ Bᵀ, S the stabilizing solution.
//!
//! Method: Newton–Kleinman iterations (each a Lyapunov equation solved by
//! the Kronecker form), warm-started from the previous solution when that
//! still stabilizes A − G S; otherwise initialised robustly by the matrix
//! sign function of the Hamiltonian H = [[A, −G], [−Q, −Aᵀ]] (Roberts'
//! method with determinant scaling) and refined by Newton–Kleinman.

use nalgebra::DMatrix;

/// Why the equation has no stabilizing solution (or it was not found).
#[derive(Debug, Clone, PartialEq)]
pub enum CareError {
    /// The Hamiltonian has eigenvalues on (or numerically at) the imaginary
    /// axis: (A, B) is not stabilizable or (A, Q) not detectable.
    NotStabilizable(String),
    /// R is not symmetric positive definite.
    BadR,
    /// The iterations did not reach the residual tolerance.
    NoConvergence(f64),
}

impl std::fmt::Display for CareError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CareError::NotStabilizable(why) => write!(
                f,
                "no stabilizing solution: (A, B) is not stabilizable or (A, Q) not detectable ({why})"
            ),
            CareError::BadR => write!(f, "R is not symmetric positive definite"),
            CareError::NoConvergence(r) => write!(f, "the CARE iteration did not converge (relative residual {r:e})"),
        }
    }
}

/// A solution and how it was obtained.
#[derive(Debug, Clone)]
pub struct CareSolution {
    /// The stabilizing solution S.
    pub s: DMatrix<f64>,
    /// ‖Q − SGS + SA + AᵀS‖_F / max(‖Q‖_F, ‖SGS‖_F).
    pub residual: f64,
    /// Newton–Kleinman iterations used.
    pub newton_steps: usize,
    /// Whether the warm start was used (no sign-function initialisation).
    pub warm: bool,
}

/// Q − S G S + S A + Aᵀ S.
pub fn residual_matrix(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    s: &DMatrix<f64>,
) -> DMatrix<f64> {
    q - s * g * s + s * a + a.transpose() * s
}

fn relative_residual(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    s: &DMatrix<f64>,
) -> f64 {
    let r = residual_matrix(a, g, q, s).norm();
    r / q.norm().max((s * g * s).norm()).max(f64::MIN_POSITIVE)
}

/// Whether every eigenvalue of `m` has a negative real part.
pub fn is_hurwitz(m: &DMatrix<f64>) -> bool {
    // nalgebra's Schur iteration does not terminate on NaN or infinite entries
    if !m.iter().all(|v| v.is_finite()) {
        return false;
    }
    m.clone().complex_eigenvalues().iter().all(|l| l.re < 0.0)
}

/// Solves Acᵀ X + X Ac = −W (Kronecker form).
fn lyapunov(ac: &DMatrix<f64>, w: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = ac.nrows();
    let act = ac.transpose();
    let mut k = DMatrix::zeros(n * n, n * n);
    // vec(Acᵀ X) = (I ⊗ Acᵀ) vec X,  vec(X Ac) = (Acᵀ ⊗ I) vec X  (column-major vec)
    for j in 0..n {
        for i in 0..n {
            let row = j * n + i;
            for l in 0..n {
                k[(row, j * n + l)] += act[(i, l)];
                k[(row, l * n + i)] += ac[(l, j)];
            }
        }
    }
    let rhs = DMatrix::from_iterator(n * n, 1, (-w).iter().copied());
    let x = k.lu().solve(&rhs)?;
    let x = DMatrix::from_iterator(n, n, x.iter().copied());
    Some((&x + x.transpose()) * 0.5)
}

fn newton_kleinman(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    rinv: &DMatrix<f64>,
    mut s: DMatrix<f64>,
    max_steps: usize,
) -> Option<(DMatrix<f64>, usize)> {
    for step in 1..=max_steps {
        let k = rinv * b.transpose() * &s;
        let ac = a - b * &k;
        let w = q + k.transpose() * r * &k;
        let next = lyapunov(&ac, &w)?;
        let change = (&next - &s).norm() / next.norm().max(f64::MIN_POSITIVE);
        s = next;
        if change < 1e-13 {
            return Some((s, step));
        }
    }
    Some((s, max_steps))
}

fn sign_function_init(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> Result<DMatrix<f64>, CareError> {
    let n = a.nrows();
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let mut z = h;
    let mut converged = false;
    for _ in 0..200 {
        let det = z.determinant().abs();
        if !det.is_finite() || det == 0.0 {
            return Err(CareError::NotStabilizable(
                "the Hamiltonian is singular".into(),
            ));
        }
        let c = det.powf(-1.0 / (2 * n) as f64);
        let zi = (z.clone() * c).try_inverse().ok_or_else(|| {
            CareError::NotStabilizable("the sign iteration met a singular matrix".into())
        })?;
        let next = (&z * c + zi) * 0.5;
        let change = (&next - &z).norm() / next.norm();
        z = next;
        if !change.is_finite() {
            return Err(CareError::NotStabilizable(
                "the sign iteration diverged".into(),
            ));
        }
        if change < 1e-12 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(CareError::NotStabilizable(
            "the sign iteration did not converge (eigenvalues near the imaginary axis)".into(),
        ));
    }
    // [W12; W22 + I] S = −[W11 + I; W21]
    let w11 = z.view((0, 0), (n, n)).into_owned();
    let w12 = z.view((0, n), (n, n)).into_owned();
    let w21 = z.view((n, 0), (n, n)).into_owned();
    let w22 = z.view((n, n), (n, n)).into_owned();
    let eye = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&w12);
    lhs.view_mut((n, 0), (n, n)).copy_from(&(w22 + &eye));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n)).copy_from(&(-(w11 + &eye)));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-w21));
    let s = lhs
        .svd(true, true)
        .solve(&rhs, 1e-14)
        .map_err(|e| CareError::NotStabilizable(format!("least squares failed: {e}")))?;
    Ok((&s + s.transpose()) * 0.5)
}

/// Solves the CARE; `warm` is a previous solution to start Newton–Kleinman from.
pub fn solve_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    warm: Option<&DMatrix<f64>>,
) -> Result<CareSolution, CareError> {
    if ![a, b, q, r].iter().all(|m| m.iter().all(|v| v.is_finite())) {
        return Err(CareError::NotStabilizable(
            "A, B, Q or R has a non-finite entry".into(),
        ));
    }
    let rinv = r.clone().cholesky().ok_or(CareError::BadR)?.inverse();
    let g = b * &rinv * b.transpose();
    if let Some(w) = warm {
        if is_hurwitz(&(a - &g * w)) {
            if let Some((s, steps)) = newton_kleinman(a, b, q, r, &rinv, w.clone(), 30) {
                let res = relative_residual(a, &g, q, &s);
                if res < 1e-10 && is_hurwitz(&(a - &g * &s)) {
                    return Ok(CareSolution {
                        s,
                        residual: res,
                        newton_steps: steps,
                        warm: true,
                    });
                }
            }
        }
    }
    let s0 = sign_function_init(a, &g, q)?;
    let (s, steps) = if is_hurwitz(&(a - &g * &s0)) {
        newton_kleinman(a, b, q, r, &rinv, s0.clone(), 30).unwrap_or((s0, 0))
    } else {
        (s0, 0)
    };
    let res = relative_residual(a, &g, q, &s);
    if !is_hurwitz(&(a - &g * &s)) {
        return Err(CareError::NotStabilizable(
            "A − BR⁻¹BᵀS is not Hurwitz".into(),
        ));
    }
    if res.is_nan() || res >= 1e-9 {
        return Err(CareError::NoConvergence(res));
    }
    Ok(CareSolution {
        s,
        residual: res,
        newton_steps: steps,
        warm: false,
    })
}
