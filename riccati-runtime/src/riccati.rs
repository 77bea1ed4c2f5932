//! The Riccati solvers behind the tracker's modes, on fixed-size arrays:
//! - [`care_bounded`]: the stabilizing solution of the continuous algebraic Riccati
//!   equation 0 = Q − S G S + S A + Aᵀ S (G = B R⁻¹ Bᵀ) by the
//!   structure-preserving doubling algorithm (SDA) after a Cayley transform,
//!   which needs only K × K solves and products (no eigenvalues), and
//!   [`care_polished`], the same with a Newton step after it;
//! - [`newton_kleinman`]: Newton's method on the same equation from a
//!   previous solution (each step a Lyapunov equation);
//! - [`flow_step`]: one linearly implicit Euler step of Ṡ = Q − S G S + S A + Aᵀ S;
//! - [`zoh`] and [`dare_bounded`]: the zero-order-hold discretization of (A, B) and
//!   the stabilizing solution of the discrete algebraic Riccati equation by SDA.

use crate::linalg::{
    add, all_finite, count, exactly_symmetric, identity, is_positive, max_abs, mul, mul_into,
    norm1, pack, scale, symmetrize, tmul, tmul_into, transpose, zeros, KeptLu, Lu, Mat,
};
use crate::real::Real;

/// Why a Riccati solve failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum SolveError {
    /// A matrix met on the way was singular (or not finite).
    Singular,
    /// The doubling iteration did not settle: eigenvalues on or near the
    /// imaginary axis (unit circle) of the Hamiltonian (symplectic) pencil.
    NoConvergence,
    /// The solution is not positive semi-definite: not the stabilizing one.
    NotStabilizing,
    /// The residual of the equation stayed above tolerance.
    Residual(f64),
    /// The equation's own terms are not finite (F(S) of a flow step).
    NonFinite,
}

/// Doubling iteration on (E, G, H) until H settles; returns H (= X),
/// unchecked.
pub(crate) fn sda<T: Real, const K: usize>(
    mut e: Mat<T, K, K>,
    mut g: Mat<T, K, K>,
    mut h: Mat<T, K, K>,
    max_steps: usize,
) -> Result<Mat<T, K, K>, SolveError> {
    let eye = identity::<T, K>();
    for _ in 0..max_steps {
        let w = add(&eye, &mul(&g, &h));
        let lu = Lu::new(w).ok_or(SolveError::Singular)?;
        let v1 = lu.solve(&e); // W⁻¹ E
        let v2 = lu.solve(&mul(&g, &transpose(&e))); // W⁻¹ G Eᵀ
        let h_next = add(&h, &mul(&tmul(&e, &h), &v1));
        let g_next = add(&g, &mul(&e, &v2));
        let e_next = mul(&e, &v1);
        if !all_finite(&h_next) || !all_finite(&g_next) || !all_finite(&e_next) {
            return Err(SolveError::Singular);
        }
        let mut diff = h_next;
        for (d, o) in diff.iter_mut().flatten().zip(h.iter().flatten()) {
            *d -= *o;
        }
        let change = max_abs(&diff) / max_abs(&h_next).max(T::MIN_POSITIVE);
        h = h_next;
        g = g_next;
        e = e_next;
        symmetrize(&mut h);
        symmetrize(&mut g);
        if change < T::TOL.sda_change || max_abs(&e) < T::TOL.sda_tiny * max_abs(&h).max(T::ONE) {
            return Ok(h);
        }
    }
    Err(SolveError::NoConvergence)
}

/// Relative residual ‖Q − SGS + SA + AᵀS‖ / max(‖Q‖, ‖SGS‖) (max norms).
pub(crate) fn care_residual<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    s: &Mat<T, K, K>,
) -> T {
    let (r, sgs) = care_terms(a, g, q, s);
    max_abs(&r) / max_abs(q).max(sgs).max(T::MIN_POSITIVE)
}

/// Q − S G S + S A + Aᵀ S ([`care_terms`]' sum, without its max|S G S|).
pub(crate) fn care_rhs<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    s: &Mat<T, K, K>,
) -> Mat<T, K, K> {
    care_terms_with(a, &mul(g, s), q, s).0
}

/// Q − S G S + S A + Aᵀ S and max|S G S|, for symmetric S and G. Each
/// product has the sparse factor on the left, where [`mul`] and [`tmul`]
/// skip its zero entries: SA as (AᵀS)ᵀ (an arm's A has a zero block and a
/// diagonal one), S G S as (G S)ᵀ S (its G has only the lower right block).
/// These are the terms of SA and (SG)S in the same order, so the result
/// is the same to the bit with fewer flops (the cylindrical arm's `sdre`
/// tick in `examples/tick_bench.rs`: 5 502 → 3 953 on average; on a
/// microcontroller, where f64 is software, a sixth of the instructions).
fn care_terms<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    s: &Mat<T, K, K>,
) -> (Mat<T, K, K>, T) {
    let (r, sgs) = care_terms_with(a, &mul(g, s), q, s);
    (r, max_abs(&sgs))
}

/// [`care_terms`]' sum and S G S, with the product G S given (`gs`: the
/// flow step forms it for its L as well, and needs no max|S G S|).
fn care_terms_with<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    gs: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    s: &Mat<T, K, K>,
) -> (Mat<T, K, K>, Mat<T, K, K>) {
    let (mut r, sgs) = ats_and_sgs(a, gs, s);
    // pair by pair in place of AᵀS: Q + ((AᵀS)ᵀ + AᵀS − SGS), entry (i, j)
    // and (j, i) from one sum (an addition commutes to the bit)
    for i in 0..K {
        for j in i..K {
            let p = r[j][i] + r[i][j];
            r[i][j] = q[i][j] + (p - sgs[i][j]);
            if j != i {
                r[j][i] = q[j][i] + (p - sgs[j][i]);
            }
        }
    }
    (r, sgs)
}

/// AᵀS and (G S)ᵀS, each formed where it is kept (a `tmul` returned by
/// value is a copy of the whole matrix here: a call to `memcpy`, which
/// was 9 % of the Panda's `flow` tick's time with the other copies of its
/// matrices).
#[inline(always)]
fn ats_and_sgs<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    gs: &Mat<T, K, K>,
    s: &Mat<T, K, K>,
) -> (Mat<T, K, K>, Mat<T, K, K>) {
    let mut ats = zeros::<T, K, K>();
    tmul_into(a, s, &mut ats);
    let mut sgs = zeros::<T, K, K>();
    tmul_into(gs, s, &mut sgs);
    (ats, sgs)
}

/// F(S) = Q + AᵀS + SA − SGS by [`care_terms_with`]' sum (with G S given),
/// its upper triangle mirrored (exactly symmetric): the flow step's
/// right-hand side and the residual of a Newton–Kleinman step. Formed in
/// place of AᵀS, the same values as [`care_terms_with`]'s upper triangle.
fn care_residual_of<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    gs: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    s: &Mat<T, K, K>,
) -> Mat<T, K, K> {
    let (mut f, sgs) = ats_and_sgs(a, gs, s);
    for i in 0..K {
        for j in i..K {
            let v = q[i][j] + ((f[j][i] + f[i][j]) - sgs[i][j]);
            f[i][j] = v;
            f[j][i] = v;
        }
    }
    count(3 * K * (K + 1) / 2);
    f
}

/// [`care_bounded`], then one Newton–Kleinman step from its solution (two
/// at most) where that step succeeds: the doubling's error, which grows
/// with the conditioning of the balanced Hamiltonian (5e-7 relative in the
/// gain of a double integrator with Q = 1e6 I, R = 2e-12 I), about squared
/// (2.5e-9 there is the doubling's in the balancing of A alone).
pub(crate) fn care_polished<T: Real, const K: usize, const P: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    max_steps: usize,
) -> Result<Accepted<T, K>, SolveError> {
    let doubled = care_bounded(a, g, q, max_steps)?;
    let mut taken = 0;
    Ok(newton_kleinman::<T, K, P>(a, g, q, doubled.0, (2, &mut taken), None).unwrap_or(doubled))
}

/// The stabilizing CARE solution by SDA. γ is the Cayley shift; the
/// convergence factor is max |(λ + γ)/(λ − γ)| over the closed-loop
/// eigenvalues λ, so γ is taken at the scale of A, and a second shift is
/// tried when the first meets a singular matrix.
pub(crate) fn care_bounded<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    max_steps: usize,
) -> Result<Accepted<T, K>, SolveError> {
    let base = norm1(a).max(norm1(g) * norm1(q)).max(T::ONE);
    let mut last = SolveError::Singular;
    for shift in [1.0, 0.37, 2.9] {
        let gamma = T::of(shift) * base.sqrt();
        match care_with_shift(a, g, q, gamma, max_steps) {
            Ok(s) => return Ok(s),
            Err(SolveError::NoConvergence) => return Err(SolveError::NoConvergence),
            Err(e) => last = e,
        }
    }
    Err(last)
}

fn care_with_shift<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    gamma: T,
    max_steps: usize,
) -> Result<Accepted<T, K>, SolveError> {
    let eye = identity::<T, K>();
    // Aγ = A − γI, V = Aγᵀ + Q Aγ⁻¹ G
    let mut ag = *a;
    for (i, row) in ag.iter_mut().enumerate() {
        row[i] -= gamma;
    }
    let ag_lu = Lu::new(ag).ok_or(SolveError::Singular)?;
    let ag_inv = ag_lu.solve(&eye);
    let mut v = transpose(&ag);
    let qaig = mul(&mul(q, &ag_inv), g);
    v = add(&v, &qaig);
    let v_lu = Lu::new(v).ok_or(SolveError::Singular)?;
    let v_inv = v_lu.solve(&eye);
    let two_g = T::of(2.0) * gamma;
    // E0 = I + 2γ(Aγ⁻¹ − Aγ⁻¹ G V⁻¹ Q Aγ⁻¹), G0 = 2γ Aγ⁻¹ G V⁻¹, H0 = 2γ V⁻¹ Q Aγ⁻¹
    let aig = mul(&ag_inv, g);
    let g0 = scale(&mul(&aig, &v_inv), two_g);
    let h0 = scale(&mul(&mul(&v_inv, q), &ag_inv), two_g);
    let inner = mul(&mul(&mul(&aig, &v_inv), q), &ag_inv);
    let mut e0 = eye;
    for i in 0..K {
        for j in 0..K {
            e0[i][j] += two_g * (ag_inv[i][j] - inner[i][j]);
        }
    }
    let mut g0 = g0;
    symmetrize(&mut g0);
    let mut h0 = h0;
    symmetrize(&mut h0);
    let s = sda(e0, g0, h0, max_steps)?;
    accept(a, g, q, s)
}

/// Checks a candidate CARE solution: finite, positive semi-definite (the
/// stabilizing solution is the only such one) and a small residual.
/// Returns it with whether S ≻ 0 is proven with the certificate's floor
/// ([`certify::definite`], the first factorization of `certify::hurwitz`,
/// which then need not run it again; when it holds and S is exactly
/// symmetric, S is positive semi-definite without the factorization of
/// `is_positive`, whose lower triangle is then the factored one).
///
/// [`certify::definite`]: crate::certify::definite
fn accept<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    s: Mat<T, K, K>,
) -> Result<Accepted<T, K>, SolveError> {
    if !all_finite(&s) {
        return Err(SolveError::Singular);
    }
    let definite = semidefinite(&s)?;
    let r = care_residual(a, g, q, &s);
    if r.is_nan() || r > T::TOL.residual {
        return Err(SolveError::Residual(r.to_f64()));
    }
    Ok((s, definite))
}

/// An accepted CARE solution and whether it is proven ≻ 0 ([`accept`]).
pub(crate) type Accepted<T, const K: usize> = (Mat<T, K, K>, bool);

/// The positivity check of a Riccati solution ([`accept`], [`dare_gain`]):
/// X positive semi-definite, else `NotStabilizing`; returns whether X ≻ 0
/// is proven with the certificate's floor ([`certify::definite`]), which
/// for an exactly symmetric X also proves it semi-definite, so that
/// `is_positive` factors X only when that proof fails.
///
/// [`certify::definite`]: crate::certify::definite
fn semidefinite<T: Real, const K: usize>(x: &Mat<T, K, K>) -> Result<bool, SolveError> {
    let definite = crate::certify::definite(x);
    if (definite && exactly_symmetric(x)) || is_positive(x, false) {
        Ok(definite)
    } else {
        Err(SolveError::NotStabilizing)
    }
}

/// Chord steps of Newton–Kleinman from `s`, as [`dare_chord`] for the
/// DARE: each S ← S + E, where E solves the Lyapunov equation of an
/// earlier tick's Newton–Kleinman step, ÃcᵀE + EÃc = −F(S) (F the CARE's
/// residual Q − SGS + SA + AᵀS, which the step's right-hand side
/// −(Q + SGS) becomes when written for the correction), by that step's
/// kept factorization; checked as the Newton iterate is (`accept`).
pub(crate) fn kleinman_chord<T: Real, const K: usize, const P: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    s: Mat<T, K, K>,
    kept: &KeptLu<T>,
    taken: &mut u32,
) -> Result<Accepted<T, K>, SolveError> {
    let s = chord::<T, K, P>(s, kept, taken, |s| {
        let mut rhs = pack::<T, K, P>(&care_rhs(a, g, q, s));
        for v in rhs.iter_mut() {
            *v = -*v;
        }
        Ok(rhs)
    })?;
    accept(a, g, q, s)
}

/// The chord iteration of [`dare_chord`] and [`kleinman_chord`]: X ← X + E
/// with E the kept factorization's solve of `rhs(X)` (the packed
/// right-hand side of the correction's equation), at most [`CHORD_STEPS`]
/// times, until [`chord_state`] says it settled (the iterate, symmetrized)
/// or failed.
fn chord<T: Real, const K: usize, const P: usize>(
    mut x: Mat<T, K, K>,
    kept: &KeptLu<T>,
    taken: &mut u32,
    rhs: impl Fn(&Mat<T, K, K>) -> Result<[T; P], SolveError>,
) -> Result<Mat<T, K, K>, SolveError> {
    let mut last: Option<T> = None;
    for _ in 0..CHORD_STEPS {
        *taken += 1;
        let e = kept
            .solve_vec::<P>(&rhs(&x)?)
            .ok_or(SolveError::NoConvergence)?;
        // X + E in place, E's entries added to both triangles: the values
        // of add(X, unpack(E)), without forming either (max|E| over the
        // packed entries, the same as over both triangles)
        crate::linalg::count(K * K);
        let mut p = 0;
        for i in 0..K {
            for j in i..K {
                let v = e.get(p).copied().unwrap_or(T::NAN);
                p += 1;
                x[i][j] += v;
                if j != i {
                    x[j][i] += v;
                }
            }
        }
        let change = max_abs(&[e]) / max_abs(&x).max(T::MIN_POSITIVE);
        if !change.is_finite() {
            return Err(SolveError::Singular);
        }
        match chord_state(change, last) {
            Chord::Settled => {
                symmetrize(&mut x);
                return Ok(x);
            }
            Chord::Failed => break,
            Chord::Going => last = Some(change),
        }
    }
    Err(SolveError::NoConvergence)
}

/// max |E_ij| / √(X_ii X_jj): the size of a Newton correction E relative
/// to the new iterate X in a measure that a diagonal similarity does not
/// change (S_b = DSD scales E_ij and √(X_ii X_jj) alike), so the
/// balancing's D does not decide when the iteration stops. Against max|X|
/// where a diagonal entry of X is not positive.
fn diagonal_change<T: Real, const K: usize>(e: &Mat<T, K, K>, x: &Mat<T, K, K>) -> T {
    let mut inv = [T::ZERO; K];
    for i in 0..K {
        let v = x[i][i];
        if !(v > T::ZERO && v.is_finite()) {
            return max_abs(e) / max_abs(x).max(T::MIN_POSITIVE);
        }
        inv[i] = T::ONE / v.sqrt();
    }
    crate::linalg::count(K * K + K);
    let mut worst = T::ZERO;
    for i in 0..K {
        for j in 0..K {
            let v = e[i][j].abs() * inv[i] * inv[j];
            // a NaN kept (v > worst is false for it)
            if v > worst || v.is_nan() {
                worst = v;
            }
        }
    }
    worst
}

/// What a chord step of relative size `change` after one of size `last`
/// says about the iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Chord {
    /// The error left is below `Tolerances::chord_change`.
    Settled,
    /// Contracting; another step may settle it.
    Going,
    /// Growing, or not falling above the rounding level.
    Failed,
}

/// With ρ = change / last: settled when ρ ≤ ½ and the geometric estimate
/// of the error left, change·ρ/(1 − ρ), is below `chord_change`; when the
/// change falls by less than half but does not grow and is below 10 ×
/// `chord_change`, it has met the rounding level (about 1e-13 in the
/// discrete mode's X on the cylindrical arm; a slow contraction there
/// leaves at most change/(1 − ρ)), as settled as the equation allows;
/// else failed. The first step, with no contraction measured, settles
/// only at the rounding level of the arithmetic (16ε).
fn chord_state<T: Real>(change: T, last: Option<T>) -> Chord {
    let tol = T::TOL.chord_change;
    let Some(last) = last else {
        return if change < T::EPSILON * T::of(16.0) {
            Chord::Settled
        } else {
            Chord::Going
        };
    };
    let rho = change / last.max(T::MIN_POSITIVE);
    if rho <= T::of(0.5) {
        if change * rho / (T::ONE - rho) < tol {
            Chord::Settled
        } else {
            Chord::Going
        }
    } else if rho <= T::ONE && change < tol * T::of(10.0) {
        Chord::Settled
    } else {
        Chord::Failed
    }
}

/// Newton–Kleinman from `s`: X = S + E with Acᵀ E + E Ac = −F(S), Ac =
/// A − G S, F the CARE residual (the iterate of Acᵀ X + X Ac = −(Q + SGS)),
/// until the relative change ([`diagonal_change`]) is below 1e-7 (convergence is quadratic, so
/// the error is then about its square; the residual is checked after) or
/// `steps` steps; adds the steps taken to `taken`; each step's
/// factorization, when it solved in the packed unknowns, is kept in
/// `kept` (for [`kleinman_chord`]).
pub(crate) fn newton_kleinman<T: Real, const K: usize, const P: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    mut s: Mat<T, K, K>,
    (steps, taken): (usize, &mut u32),
    mut kept: Option<&mut KeptLu<T>>,
) -> Result<Accepted<T, K>, SolveError> {
    for _ in 0..steps {
        *taken += 1;
        let gs = mul(g, &s);
        let mut ac = *a;
        for (r, gr) in ac.iter_mut().zip(&gs) {
            for (x, y) in r.iter_mut().zip(gr) {
                *x -= *y;
            }
        }
        // in correction form: X = S + E, Acᵀ E + E Ac = −F(S) with F(S) =
        // Q + AᵀS + SA − SGS the CARE residual (`care_residual_of`; S G S as
        // (G S)ᵀ S, whose G S has G's zero rows, which `tmul` skips). The same iterate as Acᵀ X + X Ac =
        // −(Q + SGS), but a solve's error enters only the correction: the
        // Bartels–Stewart solve of a stiff Ac, accurate in norm but not in
        // the small entries that set the gain, left z1's gain 9e-8 off at
        // Q × 1e6, R × 1e-8 when it formed X itself (1e-14 so)
        let f = care_residual_of(a, &gs, q, &s);
        let e = solve_lyapunov::<T, K, P>(&ac, &f, kept.as_deref_mut())?;
        let next = add(&s, &e);
        let change = diagonal_change(&e, &next);
        s = next;
        if !change.is_finite() {
            return Err(SolveError::Singular);
        }
        if change < T::TOL.newton_change {
            return accept(a, g, q, s);
        }
    }
    Err(SolveError::NoConvergence)
}

/// Lᵀ X + X L = −W (a Newton–Kleinman step): from [`SMITH_FROM`] states
/// on through the real Schur form of L (Bartels–Stewart,
/// [`crate::schur::lyapunov_schur`]: its cost does not grow with the
/// spread of L's spectrum), else, or when that fails, by the Smith
/// doubling iteration (K × K products, ≈ 6K³ flops a step), where it is
/// cheaper than the dense solve in the K(K+1)/2 packed unknowns (≈ K⁶/12
/// flops), falling back to the dense solve when L is not Hurwitz enough
/// for the doubling to settle. (The flow step chooses its own solver,
/// [`flow_step`].) With `kept`, the dense solve's factorization is kept
/// there.
fn solve_lyapunov<T: Real, const K: usize, const P: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
    kept: Option<&mut KeptLu<T>>,
) -> Result<Mat<T, K, K>, SolveError> {
    // (K ≥ SMITH_FROM is a constant test, so that small arms' builds, the
    // firmware's among them, do not contain the Schur or doubling code)
    if K >= SMITH_FROM {
        if let Some(x) = crate::schur::lyapunov_schur(l, w) {
            return Ok(x);
        }
        if let Some(x) = crate::linalg::lyapunov_smith(l, w, SMITH_STEPS, T::ZERO) {
            return Ok(x);
        }
    }
    let kept = kept.filter(|_| T::TOL.chord_change > T::ZERO);
    crate::linalg::lyapunov_keeping::<T, K, P>(l, w, kept).ok_or(SolveError::Singular)
}

/// X − Lᵀ X L = W, as [`solve_lyapunov`]: from [`SMITH_FROM`] states on
/// through the real Schur form of L ([`crate::schur::stein_schur`]), else
/// by Smith doubling after one Möbius transform of L with its own shift
/// ([`crate::linalg::stein_mobius`]: a sampled closed loop has
/// ρ(L) = e^{λ dt} near 1, which plain Smith doubling on L needs ≈ 16 steps
/// to contract); below, and as the last fallback, the dense packed solve.
/// With `kept`, the dense solve's factorization is kept there (for
/// [`dare_chord`]; with `chord_change` 0 nothing is kept).
fn solve_stein<T: Real, const K: usize, const P: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
    kept: Option<&mut KeptLu<T>>,
) -> Result<Mat<T, K, K>, SolveError> {
    if K >= SMITH_FROM {
        if let Some(x) = crate::schur::stein_schur(l, w) {
            return Ok(x);
        }
        if let Some(x) = crate::linalg::stein_mobius(l, w, SMITH_STEPS) {
            return Ok(x);
        }
    }
    let kept = kept.filter(|_| T::TOL.chord_change > T::ZERO);
    crate::linalg::stein_keeping::<T, K, P>(l, w, kept).ok_or(SolveError::Singular)
}

/// State size from which the Newton steps solve their Lyapunov and Stein
/// equations by doubling first (chosen by the flop counts of
/// `examples/tick_bench.rs`: at 3 joints the dense packed solve is cheaper).
pub(crate) const SMITH_FROM: usize = 8;

/// Most Smith doubling steps of one Lyapunov or Stein solve (each squares
/// the contraction) before the dense packed solve is used instead.
pub(crate) const SMITH_STEPS: usize = 40;

/// State size from which [`flow_step`] solves its Lyapunov equation by
/// doubling (below, the dense packed solve is cheaper).
pub(crate) const FLOW_SMITH_FROM: usize = 6;

/// The Smith shift of one [`flow_step`] kept for the next. The shift p
/// that [`crate::linalg::lyapunov_smith_at`] estimates costs an inverse of
/// L (on an arm by its N × N blocks, else densely: on the Panda as many
/// flops as 2.7 of its 3.5 doubling steps' 10 products), and moves little
/// from one tick to the next, as L = Ac − I/2h does. It is kept as
/// `ratio` = p·2h, so that a new h scales it, with the `steps` the
/// doubling took and its estimate `rho` of the transformed L's spectral
/// radius, which p decides.
///
/// The norms' estimate √(‖L‖₁/‖L⁻¹‖₁) of the best p is only a start:
/// ‖L‖₁ overestimates L's largest |λ|, and the spectrum moves along a path
/// while a kept p stays. So each tick moves the ratio on by [`SHIFT_STEP`]
/// in the direction `up` while the doubling's steps fall, or stay with its
/// estimate ρ of the transformed L's spectral radius falling, and turns
/// back otherwise: a search that follows the best p as the spectrum moves
/// (the first step's size, tried first as the measure, is least near
/// p = 1/2h, where W's slow part vanishes, not where the steps are fewest).
/// Along the tick benchmark's path the doubling took 4.00 steps a tick on
/// the Panda (10 000 ticks) and 3.57 on the cylindrical arm (100 000) with
/// the kept estimate, and takes 3.58 and 3.41 with the search; the fewest
/// steps of a grid of p at each tick were 3.41 and 3.04. A step that needs
/// two steps more than the last (or fails) has met a changed spectrum and
/// drops the shift, so that the next one estimates anew. Any p > 0 gives
/// the same ΔS up to rounding: gains moved by at most 5.8e-14 relative to
/// the kept estimate's along that path; an independent audit's 72 paths
/// (8 arms, dt 1e-4 to 1e-2, jumps, weights scaled up to Q × 1e6) found up
/// to 2.4e-9 with the default weights and 1.4e-7 with scaled ones, where
/// both versions drift from a long-double chain of the same implicit steps
/// by as much (worst 2.4e-8 before, 1.3e-7 after, each ahead on some
/// ticks), and 5.56 Smith steps a tick on the Panda against 6.66.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct FlowShift<T> {
    pub(crate) ratio: T,
    pub(crate) steps: usize,
    pub(crate) rho: T,
    pub(crate) up: bool,
}

/// The factor by which [`FlowShift`]'s search moves the shift a tick.
pub(crate) const SHIFT_STEP: f64 = 1.04;

/// The diagonal D of A = [[0, D], [·, ·]] when G's first N rows are zero
/// (N × N blocks, K = 2N): an arm's A and G (eq. 7, balanced), whose
/// flow-step L = A − GS − I/2h is then [[−I/2h, D], [R, T]] exactly, the
/// form [`crate::linalg::arm_inverse`] inverts by its N × N blocks.
fn arm_blocks<T: Real, const N: usize, const K: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
) -> Option<[T; N]> {
    let d = upper_rows_diagonal::<T, N, K>(a)?;
    g[..N]
        .iter()
        .all(|r| r.iter().all(|v| *v == T::ZERO))
        .then_some(d)
}

/// The diagonal D when A's first N rows are [0, D] (N × N blocks, K = 2N,
/// D diagonal), else `None`.
fn upper_rows_diagonal<T: Real, const N: usize, const K: usize>(
    a: &Mat<T, K, K>,
) -> Option<[T; N]> {
    if 2 * N != K {
        return None;
    }
    let mut d = [T::ZERO; N];
    for i in 0..N {
        for (j, v) in a[i].iter().enumerate() {
            if j != N + i && *v != T::ZERO {
                return None;
            }
        }
        d[i] = a[i][N + i];
    }
    Some(d)
}

/// Highest degree of the Taylor polynomial in [`zoh`].
pub(crate) const ZOH_MAX_DEGREE: usize = 20;

/// One linearly implicit (Rosenbrock–Euler) step of length h of
/// Ṡ = F(S) = Q − S G S + S A + Aᵀ S: (I − h F'(S)) ΔS = h F(S), with
/// F'(S)Δ = Δ Ac + Acᵀ Δ, Ac = A − G S, i.e. the Lyapunov equation
/// (Ac − I/2h)ᵀ Δ + Δ (Ac − I/2h) = −F(S). F(S) is formed here from the
/// A and G of the step, as [`care_rhs`] does, with the product G S that
/// Ac needs formed once: on an arm, G S has only its lower rows and Aᵀ S
/// skips A's zero block, so F costs fewer flops than a generated
/// `riccati_rhs` (the Panda's: 8 209 operations and the sines and cosines
/// of 6 angles of its own), and needs no map into the balanced coordinates.
/// `Err(NonFinite)` when F(S) is not finite.
///
/// `shift` carries the Smith doubling's shift from one step to the next
/// (see [`FlowShift`]): `None` estimates it, and a reused one that fails
/// or needs more steps than the step that estimated it is dropped.
pub(crate) fn flow_step<T: Real, const N: usize, const K: usize, const P: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    s: &Mat<T, K, K>,
    h: T,
    shift: &mut Option<FlowShift<T>>,
) -> Result<Mat<T, K, K>, SolveError> {
    let gs = mul(g, s);
    // F(S) = Q + AᵀS + (AᵀS)ᵀ − (GS)ᵀS, exactly symmetric
    let f = care_residual_of(a, &gs, q, s);
    if !all_finite(&f) {
        return Err(SolveError::NonFinite);
    }
    let mut l = *a;
    for (i, (r, gr)) in l.iter_mut().zip(&gs).enumerate() {
        for (x, y) in r.iter_mut().zip(gr) {
            *x -= *y;
        }
        r[i] -= T::of(0.5) / h;
    }
    // L = Ac − I/2h has its spectrum shifted far left and clustered, so the
    // doubling settles in a few steps and wins from 3 joints on (measured:
    // 7267 → 4828 flops per tick on the cylindrical arm), and beats the
    // Schur form too (Panda, 10 000 ticks: 3.05 G instructions by doubling,
    // 3.20 G through the Schur form)
    // ΔS only has to be exact to below the rounding of S + ΔS: the Smith
    // steps are measured against max|S|
    let size = max_abs(s);
    let c = T::of(0.5) / h;
    let arm = arm_blocks::<T, N, K>(a, g);
    let arm = arm.as_ref();
    let mut delta = None;
    if K >= FLOW_SMITH_FROM {
        if let Some(kept) = *shift {
            match crate::linalg::lyapunov_smith_at(
                &l,
                &f,
                SMITH_STEPS,
                size,
                (Some(kept.ratio * c), arm),
            ) {
                Some((x, _, steps, rho)) => {
                    // on while the steps fall (or stay, with ρ falling),
                    // back when they rise
                    let better = steps < kept.steps || (steps == kept.steps && rho <= kept.rho);
                    let up = if better { kept.up } else { !kept.up };
                    let factor = if up {
                        T::of(SHIFT_STEP)
                    } else {
                        T::ONE / T::of(SHIFT_STEP)
                    };
                    *shift = (steps <= kept.steps + 1).then_some(FlowShift {
                        ratio: kept.ratio * factor,
                        steps,
                        rho,
                        up,
                    });
                    delta = Some(x);
                }
                None => *shift = None,
            }
        }
        if delta.is_none() {
            if let Some((x, p, steps, rho)) =
                crate::linalg::lyapunov_smith_at(&l, &f, SMITH_STEPS, size, (None, arm))
            {
                // the search starts downwards: the estimate is high
                *shift = Some(FlowShift {
                    ratio: p / c,
                    steps,
                    rho,
                    up: false,
                });
                delta = Some(x);
            }
        }
    }
    let mut next = match delta {
        Some(x) => x,
        None => {
            crate::linalg::lyapunov_keeping::<T, K, P>(&l, &f, None).ok_or(SolveError::Singular)?
        }
    };
    // S + ΔS, in ΔS's place (the values of `add`)
    count(K * K);
    for (nr, sr) in next.iter_mut().zip(s) {
        for (v, &x) in nr.iter_mut().zip(sr) {
            *v = x + *v;
        }
    }
    symmetrize(&mut next);
    if all_finite(&next) {
        Ok(next)
    } else {
        Err(SolveError::Singular)
    }
}

/// The diagonal D of an arm's A = [[0, D], [0, A₂₂]] (N × N blocks,
/// K = 2N: eq. 7 in balanced coordinates), the form [`zoh_arm`] holds by
/// its blocks; `None` for any other A.
pub(crate) fn arm_state_matrix<T: Real, const N: usize, const K: usize>(
    a: &Mat<T, K, K>,
) -> Option<[T; N]> {
    let d = upper_rows_diagonal::<T, N, K>(a)?;
    a[N..]
        .iter()
        .all(|r| r[..N].iter().all(|v| *v == T::ZERO))
        .then_some(d)
}

/// The scaling and the Taylor degree of [`zoh`] and [`zoh_arm`] for a
/// matrix of 1-norm times h `n`: the halvings k of τ = h/2^k that bring
/// θ = nτ/h to ½ or below, and the lowest degree p whose truncation bound
/// θ^(p+1)/(p+1)! is below `Tolerances::truncation`. `None` for a
/// non-finite n or more than [`ZOH_MAX_HALVINGS`] halvings.
fn zoh_plan<T: Real>(n: T, h: T) -> Option<(u32, T, usize)> {
    if !n.is_finite() {
        return None;
    }
    let mut k = 0u32;
    let mut tau = h;
    let mut nt = n;
    while nt > T::of(0.5) {
        nt *= T::of(0.5);
        tau *= T::of(0.5);
        k += 1;
        if k > ZOH_MAX_HALVINGS {
            return None;
        }
    }
    let mut degree = 1usize;
    let mut bound = nt * nt / T::of(2.0);
    while bound > T::TOL.truncation && degree < ZOH_MAX_DEGREE {
        degree += 1;
        bound *= nt / T::of((degree + 1) as f64);
    }
    Some((k, tau, degree))
}

/// Σᵢ Xⁱ·(o − 1)!/(i + o − 1)! for i ≤ `degree` by Horner (o = 2: Γ/τ of
/// [`zoh`]; o = 3: 2Ψ/τ² of [`zoh_arm`]): G ← I + (X G)/(j + o) for j
/// from degree − 1 down to 0, each product formed in `prod`.
fn horner<T: Real, const M: usize>(
    x: &Mat<T, M, M>,
    degree: usize,
    o: usize,
    prod: &mut Mat<T, M, M>,
) -> Mat<T, M, M> {
    let eye = identity::<T, M>();
    let mut g = eye;
    for j in (0..degree).rev() {
        // G ← add(I, scale(mul(X, G), c))
        let c = T::ONE / T::of((j + o) as f64);
        mul_into(x, &g, prod);
        crate::linalg::count(2 * M * M);
        for ((row, er), pr) in g.iter_mut().zip(&eye).zip(prod.iter()) {
            for ((v, e), p) in row.iter_mut().zip(er).zip(pr) {
                *v = *e + *p * c;
            }
        }
    }
    g
}

/// [`zoh`] of an arm's A = [[0, D], [0, A₂₂]] (D = diag(`d`), N × N
/// blocks, K = 2N) by its blocks: with Γ₂₂ = ∫₀ʰ e^{A₂₂s} ds and
/// Ψ = ∫₀ʰ Γ₂₂(s) ds, e^{Ah} = [[I, DΓ₂₂], [0, I + A₂₂Γ₂₂]] and
/// ∫₀ʰ e^{As} ds = [[hI, DΨ], [0, Γ₂₂]]. The same Taylor polynomial and
/// doublings as [`zoh`], on A₂₂ alone: Ψ/τ² = Σ Xⁱ/(i+2)! (X = A₂₂τ, to
/// the degree Γ's bound in `zoh` asks, which bounds Ψ's too), from it
/// Γ₂₂/τ = I + XΨ/τ² and E₂₂ = I + XΓ₂₂/τ (one series of products, as
/// `zoh`'s), then Ψ(2τ) = Ψ + τΓ₂₂ + E₂₂Ψ, Γ₂₂(2τ) = Γ₂₂ + E₂₂Γ₂₂,
/// E₂₂(2τ) = E₂₂²: N × N products, each an eighth of a K × K one's flops,
/// and ‖A₂₂‖₁ ≤ ‖A‖₁ asks no more halvings. `None` as [`zoh`].
pub(crate) fn zoh_arm<T: Real, const N: usize, const K: usize>(
    a: &Mat<T, K, K>,
    d: &[T; N],
    h: T,
) -> Option<(Mat<T, K, K>, Mat<T, K, K>)> {
    if 2 * N != K {
        return None;
    }
    let mut a22 = zeros::<T, N, N>();
    for (i, row) in a22.iter_mut().enumerate() {
        row.copy_from_slice(&a[N + i][N..]);
    }
    let (k, mut tau, degree) = zoh_plan(norm1(&a22) * h, h)?;
    let at = scale(&a22, tau);
    let eye = identity::<T, N>();
    // 2Ψ/τ² = 2 Σ Xⁱ/(i+2)! by Horner, as Γ/τ in `zoh`; then
    // Γ₂₂/τ = I + X Ψ/τ² and E₂₂ = I + X Γ₂₂/τ (each one degree more)
    let mut prod = zeros::<T, N, N>();
    let mut ps = horner(&at, degree, 3, &mut prod);
    mul_into(&at, &ps, &mut prod);
    let mut gm = eye;
    for (row, pr) in gm.iter_mut().zip(&prod) {
        for (v, p) in row.iter_mut().zip(pr) {
            *v += T::of(0.5) * *p;
        }
    }
    mul_into(&at, &gm, &mut prod);
    let mut e = eye;
    for (row, pr) in e.iter_mut().zip(&prod) {
        for (v, p) in row.iter_mut().zip(pr) {
            *v += *p;
        }
    }
    crate::linalg::count(3 * N * N);
    let half_tau2 = T::of(0.5) * tau * tau;
    for (g, p) in gm.iter_mut().flatten().zip(ps.iter_mut().flatten()) {
        *g *= tau;
        *p *= half_tau2;
    }
    crate::linalg::count(3 * N * N);
    let (mut e, mut spare) = (&mut e, &mut prod);
    for _ in 0..k {
        // Ψ ← Ψ + τΓ₂₂ + E₂₂Ψ, then Γ₂₂ ← Γ₂₂ + E₂₂Γ₂₂, then E₂₂ ← E₂₂²
        mul_into(&*e, &ps, spare);
        for ((v, p), g) in ps
            .iter_mut()
            .flatten()
            .zip(spare.iter().flatten())
            .zip(gm.iter().flatten())
        {
            *v += tau * *g + *p;
        }
        mul_into(&*e, &gm, spare);
        for (v, p) in gm.iter_mut().flatten().zip(spare.iter().flatten()) {
            *v += *p;
        }
        crate::linalg::count(4 * N * N);
        mul_into(&*e, &*e, spare);
        core::mem::swap(&mut e, &mut spare);
        tau *= T::of(2.0);
    }
    let mut ad = zeros::<T, K, K>();
    let mut gamma = zeros::<T, K, K>();
    for i in 0..N {
        ad[i][i] = T::ONE;
        gamma[i][i] = h;
        for j in 0..N {
            ad[i][N + j] = d[i] * gm[i][j];
            ad[N + i][N + j] = e[i][j];
            gamma[i][N + j] = d[i] * ps[i][j];
            gamma[N + i][N + j] = gm[i][j];
        }
    }
    crate::linalg::count(2 * N * N);
    (all_finite(&ad) && all_finite(&gamma)).then_some((ad, gamma))
}

/// Most halvings of the step in [`zoh`] (‖A‖₁h up to 2⁶³; beyond, the hold
/// is refused as not finite).
pub(crate) const ZOH_MAX_HALVINGS: u32 = 64;

/// Zero-order hold over h: (e^{Ah}, ∫₀ʰ e^{As} ds), by a Taylor polynomial
/// on τ = h/2^k with θ = ‖A‖₁ τ ≤ 1/2, of the lowest degree p whose
/// truncation bound θ^(p+1)/(p+1)! is below 1e-17 (for Γ/τ; e^{Aτ} = I + AΓ
/// gets degree p + 1), then k doublings
/// (E(2τ) = E(τ)², Γ(2τ) = Γ(τ) + E(τ)Γ(τ)).
pub(crate) fn zoh<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    h: T,
) -> Option<(Mat<T, K, K>, Mat<T, K, K>)> {
    let (k, tau, degree) = zoh_plan(norm1(a) * h, h)?;
    let at = scale(a, tau);
    // Γ/τ = Σ X^i / (i+1)!, X = Aτ, i ≤ degree (Horner), and from it
    // E = I + X Γ/τ = Σ X^i / i! to one degree more: one series of
    // products instead of two
    // every product is formed in a second buffer and the sum written from
    // it where it is kept, with the values of the expressions in the
    // comments (no whole matrix moved: at 6 states those moves were a
    // tenth of the hold's instructions)
    let eye = identity::<T, K>();
    let mut prod = zeros::<T, K, K>();
    let gm = horner(&at, degree, 2, &mut prod);
    // E = add(I, mul(X, Γ)), Γ ← scale(Γ, τ)
    mul_into(&at, &gm, &mut prod);
    crate::linalg::count(K * K);
    let mut e = eye;
    for (row, pr) in e.iter_mut().zip(&prod) {
        for (v, p) in row.iter_mut().zip(pr) {
            *v += *p;
        }
    }
    let mut gamma = gm;
    crate::linalg::count(K * K);
    for v in gamma.iter_mut().flatten() {
        *v *= tau;
    }
    // Γ ← add(Γ, mul(E, Γ)), E ← mul(E, E): E's square formed in the other
    // buffer, and the two buffers' roles exchanged (references, not values)
    let (mut e, mut spare) = (&mut e, &mut prod);
    for _ in 0..k {
        mul_into(&*e, &gamma, spare);
        crate::linalg::count(K * K);
        for (row, pr) in gamma.iter_mut().zip(spare.iter()) {
            for (v, p) in row.iter_mut().zip(pr) {
                *v += *p;
            }
        }
        mul_into(&*e, &*e, spare);
        core::mem::swap(&mut e, &mut spare);
    }
    (all_finite(e) && all_finite(&gamma)).then_some((*e, gamma))
}

/// Most chord steps of one [`dare_chord`] run.
pub(crate) const CHORD_STEPS: usize = 3;

/// Chord steps of Hewer's iteration from `x`: each X ← X + E, where E
/// solves the Stein equation of an earlier tick's Newton step, E − L̃ᵀEL̃ =
/// Q + AᵀXL − X (the DARE's residual at X, with K and L = A − BK of X:
/// Q + KᵀRK + LᵀXL − X written as [`dare_gain`] checks it, equal for the
/// gain of X and with the same derivative, the Stein operator of L, one
/// M × K × K product and a K × M × M one fewer), by that step's kept
/// factorization (upper triangle): 2P² flops where the Newton
/// step fills and factors the P × P system anew (≈ 2P³/3 + 3PK²). Its
/// fixed points are the DARE's solutions whatever the kept operator; how
/// fast it gets there is how close the kept operator is to this tick's
/// (along a smooth path at 1 ms the change falls by 10³ or more a step).
/// Ends, or fails for the full Newton step to take over, as
/// [`chord_state`] says, or fails after [`CHORD_STEPS`]. The iterate is returned
/// unchecked, as [`dare_newton`]'s. Adds the steps taken to `taken`.
pub(crate) fn dare_chord<T: Real, const K: usize, const P: usize, const M: usize>(
    ad: &Mat<T, K, K>,
    bd: &Mat<T, K, M>,
    qd: &Mat<T, K, K>,
    rd: &Mat<T, M, M>,
    x: Mat<T, K, K>,
    kept: &KeptLu<T>,
    taken: &mut u32,
) -> Result<Mat<T, K, K>, SolveError> {
    chord::<T, K, P>(x, kept, taken, |x| {
        let (_, ac) = closed_loop(ad, bd, rd, x)?;
        let mut xac = zeros::<T, K, K>();
        mul_into(x, &ac, &mut xac);
        Ok(packed_residual::<T, K, P>(qd, ad, &xac, x))
    })
}

/// The packed upper triangle of Q + AᵀY − X, each entry formed as
/// `tmul`, `add` and the subtraction form it (Aᵀ Y's terms in the order of
/// k, A's zeros skipped; then Q's entry added and X's subtracted): the
/// values of pack(add(Q, tmul(A, Y)) − X), without the lower triangle.
fn packed_residual<T: Real, const K: usize, const P: usize>(
    q: &Mat<T, K, K>,
    a: &Mat<T, K, K>,
    y: &Mat<T, K, K>,
    x: &Mat<T, K, K>,
) -> [T; P] {
    let mut out = [T::ZERO; P];
    let mut n = 0;
    let mut p = 0;
    for i in 0..K {
        let mut acc = [T::ZERO; K];
        for (ar, yr) in a.iter().zip(y) {
            let aki = ar[i];
            if aki != T::ZERO {
                n += 2 * (K - i);
                for (oj, &ykj) in acc[i..].iter_mut().zip(&yr[i..]) {
                    *oj += aki * ykj;
                }
            }
        }
        for j in i..K {
            if let Some(o) = out.get_mut(p) {
                *o = q[i][j] + acc[j] - x[i][j];
            }
            p += 1;
        }
    }
    crate::linalg::count(n + 2 * P);
    out
}

/// Hewer's Newton iteration for the DARE X = AᵀXA − AᵀXB(R + BᵀXB)⁻¹BᵀXA + Q
/// from `x` (each step the Stein equation X = AcᵀXAc + Q + KᵀRK, Ac = A − BK),
/// until the relative change ([`diagonal_change`], which the balancing does
/// not move) is below `tol` or `steps` steps (the last
/// argument); the iterate is returned unchecked, for [`dare_gain`] to
/// check while it forms the gain. From a warm start near X (the last tick's solution)
/// the iteration is in its quadratic phase and `tol` = 1e-5 leaves an error
/// of about its square; from a far one (the CARE solution, on the first
/// tick) the first steps are not yet quadratic and the tracker uses 1e-9
/// (measured in tests/gains.rs: 1e-5 there leaves up to 1.1e-7). Adds the
/// steps taken to `taken`; each step's factorization, when it solved in
/// the packed unknowns, is kept in `kept` (for [`dare_chord`]; the last
/// step's stays).
pub(crate) fn dare_newton<T: Real, const K: usize, const P: usize, const M: usize>(
    ad: &Mat<T, K, K>,
    bd: &Mat<T, K, M>,
    qd: &Mat<T, K, K>,
    rd: &Mat<T, M, M>,
    mut x: Mat<T, K, K>,
    (steps, tol, taken): (usize, T, &mut u32),
    mut kept: Option<&mut KeptLu<T>>,
) -> Result<Mat<T, K, K>, SolveError> {
    let mut converged = false;
    for _ in 0..steps {
        *taken += 1;
        let (k, ac) = closed_loop(ad, bd, rd, &x)?;
        let w = add(qd, &tmul(&k, &mul(rd, &k)));
        let next = solve_stein::<T, K, P>(&ac, &w, kept.as_deref_mut())?;
        let mut diff = next;
        for (d, o) in diff.iter_mut().flatten().zip(x.iter().flatten()) {
            *d -= *o;
        }
        let change = diagonal_change(&diff, &next);
        x = next;
        if !change.is_finite() {
            return Err(SolveError::Singular);
        }
        if change < tol {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(SolveError::NoConvergence);
    }
    symmetrize(&mut x);
    Ok(x)
}

/// Most Newton (Hewer) steps that polish the doubling's DARE solution in
/// [`Mode::Discrete`](crate::Mode::Discrete), before its check (3 took the
/// stiff-weight case that asked for it from 2e-5 to the converged
/// solution).
pub(crate) const DARE_POLISH_STEPS: usize = 4;

/// The discrete gain of `x`, K = (Rd + BdᵀXBd)⁻¹BdᵀXAd, and its closed
/// loop Ac = Ad − Bd K (the subtraction uncounted: the Newton step's flop
/// bound has none for it, [`dare_gain`] counts it itself).
#[allow(clippy::type_complexity)]
fn closed_loop<T: Real, const K: usize, const M: usize>(
    ad: &Mat<T, K, K>,
    bd: &Mat<T, K, M>,
    rd: &Mat<T, M, M>,
    x: &Mat<T, K, K>,
) -> Result<(Mat<T, M, K>, Mat<T, K, K>), SolveError> {
    // each product formed where it is kept (a matrix returned by value is
    // a copy of it, a call to `memcpy` at these sizes)
    let mut btx = zeros::<T, M, K>();
    tmul_into(bd, x, &mut btx);
    let lhs = add(rd, &mul(&btx, bd));
    let mut btxa = zeros::<T, M, K>();
    mul_into(&btx, ad, &mut btxa);
    let k = Lu::new(lhs).ok_or(SolveError::Singular)?.solve(&btxa);
    // Ac = Ad − Bd K in place of Bd K
    let mut ac = zeros::<T, K, K>();
    mul_into(bd, &k, &mut ac);
    for (r, ar) in ac.iter_mut().zip(ad) {
        for (v, &a) in r.iter_mut().zip(ar) {
            *v = a - *v;
        }
    }
    Ok((k, ac))
}

/// The discrete gain of a DARE solution `x`, and the check that `x` is
/// one, both at once: X positive semi-definite, K = (Rd + BdᵀXBd)⁻¹BdᵀXAd,
/// Ac = Ad − Bd K, and the residual Qd + AdᵀX Ac − X (the equation's
/// AdᵀX(I + Gd X)⁻¹Ad written through K) below tolerance relative to
/// max|X|, as in [`check_dare`]. Returns K, Ac, X Ac (the certificate's
/// product) and whether X ≻ 0 is proven with the certificate's floor
/// ([`certify::definite`], its first factorization: when it holds and X
/// is exactly symmetric, X is positive semi-definite without the second
/// one of `is_positive`). One
/// K × K LU, the inverse applied to Ad and three K × K products fewer
/// than [`check_dare`] and the gain apart.
///
/// [`certify::definite`]: crate::certify::definite
#[allow(clippy::type_complexity)]
pub(crate) fn dare_gain<T: Real, const K: usize, const M: usize>(
    ad: &Mat<T, K, K>,
    bd: &Mat<T, K, M>,
    qd: &Mat<T, K, K>,
    rd: &Mat<T, M, M>,
    x: &Mat<T, K, K>,
) -> Result<(Mat<T, M, K>, Mat<T, K, K>, Mat<T, K, K>, bool), SolveError> {
    let definite = semidefinite(x)?;
    let (k, ac) = closed_loop(ad, bd, rd, x)?;
    crate::linalg::count(K * K);
    let mut xac = zeros::<T, K, K>();
    mul_into(x, &ac, &mut xac);
    // Qd + Adᵀ(X Ac) − X in place of the product (the sum counted as `add`
    // counts it, the subtraction below)
    let mut diff = zeros::<T, K, K>();
    tmul_into(ad, &xac, &mut diff);
    crate::linalg::count(K * K);
    for ((d, &q), &o) in diff
        .iter_mut()
        .flatten()
        .zip(qd.iter().flatten())
        .zip(x.iter().flatten())
    {
        *d = (q + *d) - o;
    }
    crate::linalg::count(K * K);
    let r = max_abs(&diff) / max_abs(x).max(T::MIN_POSITIVE);
    if r.is_nan() || r > T::TOL.residual {
        return Err(SolveError::Residual(r.to_f64()));
    }
    Ok((k, ac, xac, definite))
}

/// The stabilizing solution of X = Adᵀ X (I + Gd X)⁻¹ Ad + Qd by SDA,
/// checked (the tracker polishes [`sda`]'s iterate before [`check_dare`]).
#[cfg(test)]
pub(crate) fn dare_bounded<T: Real, const K: usize>(
    ad: &Mat<T, K, K>,
    gd: &Mat<T, K, K>,
    qd: &Mat<T, K, K>,
    max_steps: usize,
) -> Result<Mat<T, K, K>, SolveError> {
    let x = sda(*ad, *gd, *qd, max_steps)?;
    check_dare(ad, gd, qd, x)
}

/// Accepts a DARE solution: positive semi-definite, small residual.
pub(crate) fn check_dare<T: Real, const K: usize>(
    ad: &Mat<T, K, K>,
    gd: &Mat<T, K, K>,
    qd: &Mat<T, K, K>,
    x: Mat<T, K, K>,
) -> Result<Mat<T, K, K>, SolveError> {
    if !is_positive(&x, false) {
        return Err(SolveError::NotStabilizing);
    }
    // residual of the discrete equation
    let eye = identity::<T, K>();
    let lu = Lu::new(add(&eye, &mul(gd, &x))).ok_or(SolveError::Singular)?;
    let rhs = add(&tmul(ad, &mul(&x, &lu.solve(ad))), qd);
    let mut diff = rhs;
    for (d, o) in diff.iter_mut().flatten().zip(x.iter().flatten()) {
        *d -= *o;
    }
    let r = max_abs(&diff) / max_abs(&x).max(T::MIN_POSITIVE);
    if r.is_nan() || r > T::TOL.residual {
        return Err(SolveError::Residual(r.to_f64()));
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close<const R: usize, const C: usize>(
        a: &Mat<f64, R, C>,
        b: &Mat<f64, R, C>,
        tol: f64,
    ) -> bool {
        let mut d = 0.0f64;
        for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
            d = d.max((x - y).abs());
        }
        d <= tol * max_abs(b).max(1.0)
    }

    #[test]
    fn the_newton_stop_does_not_see_the_balancing() {
        // E and X = F Fᵀ + I random; D random powers of two: the measure of
        // D E D against D X D is the same, bit for bit (the scalings are
        // exact), where max|E|/max|X| moves with D
        use crate::linalg::tests::{uniform, xorshift};
        let mut u = uniform(xorshift(0x6a09_e667_f3bc_c908), -1.0, 2.0);
        let mut moved = 0;
        for _ in 0..200 {
            let f: Mat<f64, 6, 6> = core::array::from_fn(|_| core::array::from_fn(|_| u()));
            let mut x = tmul(&transpose(&f), &transpose(&f));
            for i in 0..6 {
                x[i][i] += 1.0;
            }
            let e: Mat<f64, 6, 6> = core::array::from_fn(|_| core::array::from_fn(|_| 1e-6 * u()));
            let d: [f64; 6] = core::array::from_fn(|_| 2f64.powi((u() * 30.0) as i32));
            let (mut eb, mut xb) = (e, x);
            for i in 0..6 {
                for j in 0..6 {
                    eb[i][j] *= d[i] * d[j];
                    xb[i][j] *= d[i] * d[j];
                }
            }
            assert_eq!(diagonal_change(&eb, &xb), diagonal_change(&e, &x));
            let plain = |e: &Mat<f64, 6, 6>, x: &Mat<f64, 6, 6>| max_abs(e) / max_abs(x);
            if plain(&eb, &xb) != plain(&e, &x) {
                moved += 1;
            }
        }
        assert!(moved > 150, "{moved}");
        // a non-positive diagonal falls back to max|E|/max|X|
        let mut x = identity::<f64, 3>();
        x[1][1] = 0.0;
        let e = [[0.5; 3]; 3];
        assert_eq!(diagonal_change(&e, &x), 0.5);
    }

    #[test]
    fn the_hold_of_an_arm_by_its_blocks_is_the_dense_hold() {
        // A = [[0, D], [0, A₂₂]] with random A₂₂ (norms 1e-2 to 1e3), D
        // powers of two (a zero among them), h from 1e-4 to 1: against
        // `zoh` of the same A, relative to the largest entry
        use crate::linalg::tests::{uniform, xorshift};
        let mut next = uniform(xorshift(0x3c6e_f372_fe94_f82b), -1.0, 2.0);
        fn check<const N: usize, const K: usize>(next: &mut impl FnMut() -> f64, trials: usize) {
            for trial in 0..trials {
                let scale = 10f64.powf(-2.0 + 5.0 * (trial % 11) as f64 / 10.0);
                // (‖A‖h at most 20: beyond, e^{Ah} is not finite in f64)
                let h = 10f64
                    .powf(-4.0 + 4.0 * (trial % 7) as f64 / 6.0)
                    .min(20.0 / scale);
                let mut a = [[0.0; K]; K];
                let mut d = [0.0; N];
                for i in 0..N {
                    d[i] = if trial % 5 == i {
                        0.0
                    } else {
                        2f64.powi((i % 3) as i32 - 1)
                    };
                    a[i][N + i] = d[i];
                    for j in 0..N {
                        a[N + i][N + j] = scale * next();
                    }
                }
                assert_eq!(arm_state_matrix::<f64, N, K>(&a), Some(d));
                let (e, g) = zoh(&a, h).unwrap();
                let (eb, gb) = zoh_arm::<f64, N, K>(&a, &d, h).unwrap();
                let (de, dg) = (max_abs(&sub(&e, &eb)), max_abs(&sub(&g, &gb)));
                // e^{Ah} grows as e^{‖A‖h}: the rounding of its doublings with it
                let growth = (scale * N as f64 * h).exp();
                assert!(
                    de <= 1e-13 * growth * max_abs(&e),
                    "trial {trial}: E {de:e}"
                );
                assert!(
                    dg <= 1e-13 * growth * max_abs(&g),
                    "trial {trial}: Γ {dg:e}"
                );
            }
        }
        fn sub<const K: usize>(a: &Mat<f64, K, K>, b: &Mat<f64, K, K>) -> Mat<f64, K, K> {
            core::array::from_fn(|i| core::array::from_fn(|j| a[i][j] - b[i][j]))
        }
        check::<3, 6>(&mut next, 300);
        check::<7, 14>(&mut next, 100);
        // any other A is not an arm's: a lower-left or an upper-left entry,
        // or an upper-right one off the diagonal
        let mut a = [[0.0; 4]; 4];
        a[0][2] = 1.0;
        a[1][3] = 1.0;
        assert!(arm_state_matrix::<f64, 2, 4>(&a).is_some());
        for (i, j) in [(2, 0), (0, 1), (0, 3)] {
            let mut b = a;
            b[i][j] = 0.5;
            assert!(arm_state_matrix::<f64, 2, 4>(&b).is_none(), "({i}, {j})");
        }
    }

    #[test]
    fn zoh_of_a_double_integrator_is_exact() {
        // e^{Ah} = [[1, h], [0, 1]], ∫ e^{As} ds = [[h, h²/2], [0, h]]
        let a = [[0.0, 1.0], [0.0, 0.0]];
        for h in [1e-3, 0.1, 3.0] {
            let (e, g) = zoh(&a, h).unwrap();
            assert!(close(&e, &[[1.0, h], [0.0, 1.0]], 1e-15));
            assert!(close(&g, &[[h, h * h / 2.0], [0.0, h]], 1e-15));
        }
    }

    #[test]
    fn zoh_of_a_diagonal_matrix_is_the_exponential() {
        let a = [[-3.0, 0.0], [0.0, 40.0]];
        let h = 0.1;
        let (e, g) = zoh(&a, h).unwrap();
        let want_e = [[(-0.3f64).exp(), 0.0], [0.0, 4.0f64.exp()]];
        let want_g = [
            [(1.0 - (-0.3f64).exp()) / 3.0, 0.0],
            [0.0, (4.0f64.exp() - 1.0) / 40.0],
        ];
        assert!(close(&e, &want_e, 1e-13), "{e:?}");
        assert!(close(&g, &want_g, 1e-13), "{g:?}");
    }

    #[test]
    fn scalar_care_and_dare_match_their_closed_forms() {
        // CARE: q − g s² + 2 a s = 0 → s = (a + √(a² + g q)) / g
        let (a, g, q) = (0.7, 2.0, 3.0);
        let s = care_bounded(&[[a]], &[[g]], &[[q]], 64).unwrap().0;
        let want = (a + (a * a + g * q).sqrt()) / g;
        assert!(
            (s[0][0] - want).abs() < 1e-13 * want,
            "{} vs {want}",
            s[0][0]
        );
        // DARE: x = a² x / (1 + g x) + q → g x² + (1 − a² − g q) x − q = 0
        let (ad, gd, qd) = (1.3, 0.5, 2.0);
        let x = dare_bounded(&[[ad]], &[[gd]], &[[qd]], 64).unwrap();
        let bq = 1.0 - ad * ad - gd * qd;
        let want = (-bq + (bq * bq + 4.0 * gd * qd).sqrt()) / (2.0 * gd);
        assert!(
            (x[0][0] - want).abs() < 1e-13 * want,
            "{} vs {want}",
            x[0][0]
        );
    }

    #[test]
    fn flow_steps_and_newton_converge_to_the_care_solution() {
        let a = [[0.0, 1.0], [2.0, -0.5]];
        let g = [[0.0, 0.0], [0.0, 4.0]];
        let q = [[10.0, 0.0], [0.0, 1.0]];
        let s = care_bounded(&a, &g, &q, 64).unwrap().0;
        assert!(care_residual(&a, &g, &q, &s) < 1e-13);
        // from a perturbed (still stabilizing) start
        let start = add(&s, &[[0.5, 0.1], [0.1, 0.2]]);
        let nk = newton_kleinman::<f64, 2, 3>(&a, &g, &q, start, (20, &mut 0), None)
            .unwrap()
            .0;
        assert!(close(&nk, &s, 1e-12));
        let mut f = start;
        for _ in 0..400 {
            f = flow_step::<f64, 1, 2, 3>(&a, &g, &q, &f, 0.05, &mut None).unwrap();
        }
        assert!(close(&f, &s, 1e-10), "{f:?} vs {s:?}");
    }

    /// An arm-shaped system of 4 joints: A = [[0, I], [0, A₂₂]], G with
    /// only its lower right block, Q = 10 I, and an S off the CARE
    /// solution (so that F(S) ≠ 0), as a flow tick meets them.
    fn arm_shaped() -> [Mat<f64, 8, 8>; 4] {
        let mut a = [[0.0; 8]; 8];
        let mut g = [[0.0; 8]; 8];
        let mut q = [[0.0; 8]; 8];
        for i in 0..4 {
            a[i][4 + i] = 1.0;
            for j in 0..4 {
                a[4 + i][4 + j] = ((8 * i + j) as f64 * 0.7).sin() - if i == j { 2.0 } else { 0.0 };
                g[4 + i][4 + j] = if i == j {
                    40.0
                } else {
                    3.0 * ((i + j) as f64).cos()
                };
            }
        }
        for (i, row) in q.iter_mut().enumerate() {
            row[i] = 10.0;
        }
        let mut s = care_bounded(&a, &g, &q, 64).unwrap().0;
        for i in 0..8 {
            for j in 0..8 {
                s[i][j] *= 1.0 + 0.3 * ((i + j) as f64).sin();
            }
        }
        [a, g, q, s]
    }

    #[test]
    fn a_flow_step_with_its_kept_shift_matches_the_dense_solve() {
        let [a, g, q, s] = arm_shaped();
        let h = 1e-3;
        // the independent value: S + ΔS, ΔS by the dense packed solve of
        // (Ac − I/2h)ᵀ ΔS + ΔS (Ac − I/2h) = −F(S) with F from care_rhs
        let mut l = a;
        let gs = mul(&g, &s);
        for i in 0..8 {
            for j in 0..8 {
                l[i][j] -= gs[i][j];
            }
            l[i][i] -= 0.5 / h;
        }
        let delta = crate::linalg::lyapunov::<f64, 8, 36>(&l, &care_rhs(&a, &g, &q, &s)).unwrap();
        let want = add(&s, &delta);
        let moved = max_abs(&delta) / max_abs(&s);
        assert!(moved > 1e-4, "ΔS ≈ 0: nothing tested ({moved:e})");
        let tol = 1e-14;
        // estimated: the shift is kept
        let mut shift = None;
        let fresh = flow_step::<f64, 4, 8, 36>(&a, &g, &q, &s, h, &mut shift).unwrap();
        assert!(close(&fresh, &want, tol));
        let kept = shift.expect("an estimated shift is kept");
        assert!(kept.ratio > 0.0 && kept.steps > 0, "{kept:?}");
        // reused: the same step, and the search moves the shift by one
        // factor (which way, ρ's rounding at p·2h/2h decides here)
        let mut again = Some(kept);
        let reused = flow_step::<f64, 4, 8, 36>(&a, &g, &q, &s, h, &mut again).unwrap();
        assert!(close(&reused, &want, tol));
        let moved_on = again.expect("a reused shift is kept");
        assert_eq!(moved_on.steps, kept.steps);
        let factor = if moved_on.up {
            SHIFT_STEP
        } else {
            1.0 / SHIFT_STEP
        };
        assert_eq!(moved_on.ratio, kept.ratio * factor);
        // the search on one L stays near the best shift: within a factor
        // of 2 of the estimate, never needing more steps than it did
        let mut searched = Some(kept);
        for tick in 0..60 {
            let x = flow_step::<f64, 4, 8, 36>(&a, &g, &q, &s, h, &mut searched).unwrap();
            assert!(close(&x, &want, tol), "tick {tick}");
            let now = searched.expect("kept along the search");
            assert!(
                now.ratio < 2.0 * kept.ratio && now.ratio > 0.5 * kept.ratio,
                "{now:?}"
            );
            assert!(
                now.steps <= kept.steps,
                "tick {tick}: {now:?} after {kept:?}"
            );
        }
        // a shift 50 times too large needs more steps: dropped, the same step
        let mut far = Some(FlowShift {
            ratio: 50.0 * kept.ratio,
            ..kept
        });
        let from_far = flow_step::<f64, 4, 8, 36>(&a, &g, &q, &s, h, &mut far).unwrap();
        assert_eq!(far, None);
        assert!(close(&from_far, &want, tol));
        // an A that is not of an arm's form (a nonzero upper left entry)
        // takes the dense inverses: the same step to the tolerance
        let mut dense_a = a;
        dense_a[0][1] = 0.25;
        assert!(arm_blocks::<f64, 4, 8>(&dense_a, &g).is_none());
        assert!(arm_blocks::<f64, 4, 8>(&a, &g).is_some());
        let mut l_dense = dense_a;
        for i in 0..8 {
            for j in 0..8 {
                l_dense[i][j] -= gs[i][j];
            }
            l_dense[i][i] -= 0.5 / h;
        }
        let rhs = care_rhs(&dense_a, &g, &q, &s);
        let want_dense = add(
            &s,
            &crate::linalg::lyapunov::<f64, 8, 36>(&l_dense, &rhs).unwrap(),
        );
        let got_dense = flow_step::<f64, 4, 8, 36>(&dense_a, &g, &q, &s, h, &mut None).unwrap();
        assert!(close(&got_dense, &want_dense, tol));
        // no shift at all (not finite, not positive): estimated anew
        for ratio in [f64::NAN, -1.0, 0.0, f64::INFINITY] {
            let mut bad = Some(FlowShift {
                ratio,
                steps: 1,
                rho: 0.0,
                up: true,
            });
            let from_bad = flow_step::<f64, 4, 8, 36>(&a, &g, &q, &s, h, &mut bad).unwrap();
            assert_eq!(bad, Some(kept), "ratio {ratio}");
            assert!(close(&from_bad, &want, tol));
        }
    }

    /// The sampled double integrator with a spring of stiffness `k`
    /// (dt = 1 ms, x = (q, q̇)): Ad, Bd, Qd, Rd.
    #[allow(clippy::type_complexity)]
    fn sampled(
        k: f64,
    ) -> (
        Mat<f64, 2, 2>,
        Mat<f64, 2, 1>,
        Mat<f64, 2, 2>,
        Mat<f64, 1, 1>,
    ) {
        let h = 1e-3;
        let (ad, gamma) = zoh(&[[0.0, 1.0], [-k, -0.1]], h).unwrap();
        let bd = mul(&gamma, &[[0.0], [1.0]]);
        (ad, bd, [[10.0 * h, 0.0], [0.0, h]], [[0.01 * h]])
    }

    #[test]
    fn chord_steps_reach_the_newton_solution_and_refuse_a_stale_operator() {
        // the factorization of the last Newton step at k = 4, converged
        let (ad, bd, qd, rd) = sampled(4.0);
        let mut kept = KeptLu::none();
        let start = [[1.0, 0.1], [0.1, 0.1]];
        let steps = (40, 1e-15, &mut 0);
        let x4 =
            dare_newton::<f64, 2, 3, 1>(&ad, &bd, &qd, &rd, start, steps, Some(&mut kept)).unwrap();
        assert!(
            kept.holds(3),
            "a 2-state Stein equation is solved in the packed unknowns"
        );
        // a nearby tick (k = 4.01): chord steps from the old solution reach
        // the new one as Newton does, in few steps
        let (ad, bd, qd, rd) = sampled(4.01);
        let newton =
            dare_newton::<f64, 2, 3, 1>(&ad, &bd, &qd, &rd, x4, (40, 1e-15, &mut 0), None).unwrap();
        let mut taken = 0;
        let chord = dare_chord::<f64, 2, 3, 1>(&ad, &bd, &qd, &rd, x4, &kept, &mut taken).unwrap();
        assert!(close(&chord, &newton, 1e-13), "{chord:?} vs {newton:?}");
        assert!(!close(&x4, &newton, 1e-9), "the tick moved X");
        assert!((1..=CHORD_STEPS as u32).contains(&taken), "{taken} steps");
        // a far one (k = 400): the old operator contracts too little, and
        // the chord gives up instead of returning an unsettled X
        let (ad, bd, qd, rd) = sampled(400.0);
        let far = dare_chord::<f64, 2, 3, 1>(&ad, &bd, &qd, &rd, x4, &kept, &mut 0);
        assert_eq!(far, Err(SolveError::NoConvergence));
        // nothing kept of this size: no chord
        let none = KeptLu::<f64>::none();
        let r = dare_chord::<f64, 2, 3, 1>(&ad, &bd, &qd, &rd, x4, &none, &mut 0);
        assert_eq!(r, Err(SolveError::NoConvergence));
    }

    #[test]
    fn packed_residual_is_the_packed_dense_one_to_the_bit() {
        // A with zero entries (skipped by both), Y, Q, X without structure
        let f = |i: usize, j: usize, s: f64| ((i * 7 + j * 3) as f64 * s).sin();
        let mut a: Mat<f64, 4, 4> =
            core::array::from_fn(|i| core::array::from_fn(|j| f(i, j, 0.9)));
        a[0][0] = 0.0;
        a[2][1] = 0.0;
        a[3][3] = 0.0;
        let y: Mat<f64, 4, 4> = core::array::from_fn(|i| core::array::from_fn(|j| f(i, j, 1.7)));
        let q: Mat<f64, 4, 4> = core::array::from_fn(|i| core::array::from_fn(|j| f(j, i, 0.4)));
        let x: Mat<f64, 4, 4> = core::array::from_fn(|i| core::array::from_fn(|j| f(i, j, 2.3)));
        let mut dense = add(&q, &tmul(&a, &y));
        for (d, o) in dense.iter_mut().flatten().zip(x.iter().flatten()) {
            *d -= *o;
        }
        let want = pack::<f64, 4, 10>(&dense);
        let got = packed_residual::<f64, 4, 10>(&q, &a, &y, &x);
        for (g, w) in got.iter().zip(&want) {
            assert_eq!(g.to_bits(), w.to_bits());
        }
    }

    #[test]
    fn dare_gain_proves_definiteness_or_falls_back_to_semidefiniteness() {
        let (ad, bd, qd, rd) = sampled(4.0);
        let steps = (40, 1e-15, &mut 0);
        let x =
            dare_newton::<f64, 2, 3, 1>(&ad, &bd, &qd, &rd, [[1.0, 0.1], [0.1, 0.1]], steps, None)
                .unwrap();
        // a definite solution: proven, and the certificate takes it
        let (_, ac, xac, definite) = dare_gain::<f64, 2, 1>(&ad, &bd, &qd, &rd, &x).unwrap();
        assert!(definite && crate::certify::definite(&x));
        assert!(crate::certify::schur_stable(&ac, &x, &xac, definite));
        // an indefinite X is refused before its residual is looked at
        let mut bad = x;
        bad[1][1] = -bad[1][1];
        assert_eq!(
            dare_gain::<f64, 2, 1>(&ad, &bd, &qd, &rd, &bad),
            Err(SolveError::NotStabilizing)
        );
        // a semi-definite X, diag(1, 0), is not proven definite but
        // passes the semi-definite check: its residual then refuses it
        let semi = [[1.0, 0.0], [0.0, 0.0]];
        assert!(!crate::certify::definite(&semi) && is_positive(&semi, false));
        assert!(matches!(
            dare_gain::<f64, 2, 1>(&ad, &bd, &qd, &rd, &semi),
            Err(SolveError::Residual(_))
        ));
        // an audit's f32 X, definite with its symmetric part but not
        // symmetric: the semi-definite check (of its lower triangle, within
        // f32's asymmetry allowance) refuses it, and so does the gain
        let x32: Mat<f32, 2, 2> = [[1.0, 0.9997], [1.0002, 1.0]];
        assert!(crate::certify::definite(&x32) && !is_positive(&x32, false));
        let ad32: Mat<f32, 2, 2> = [[1.0, 1e-3], [0.0, 1.0]];
        let gained = dare_gain::<f32, 2, 1>(&ad32, &[[0.0], [1e-3]], &identity(), &[[1e-3]], &x32);
        assert_eq!(gained, Err(SolveError::NotStabilizing));
    }

    #[test]
    fn chord_stopping_rule() {
        // fast contraction: the geometric estimate decides
        assert_eq!(chord_state(1e-9, Some(1e-6)), Chord::Going);
        assert_eq!(chord_state(1e-12, Some(1e-8)), Chord::Settled);
        // ρ = ½ at 1e-14: estimate 1e-14, not below the tolerance
        assert_eq!(chord_state(1e-14, Some(2e-14)), Chord::Going);
        // slow or stalled: settled only at the rounding level, and only
        // when the change does not grow
        assert_eq!(chord_state(9e-14, Some(1e-13)), Chord::Settled);
        assert_eq!(chord_state(5e-13, Some(6e-13)), Chord::Failed);
        assert_eq!(chord_state(6e-14, Some(4e-14)), Chord::Failed);
        assert_eq!(chord_state(6e-15, Some(4e-15)), Chord::Failed);
        // the first step: only at 16ε
        assert_eq!(chord_state(1e-15, None), Chord::Settled);
        assert_eq!(chord_state(1e-13, None), Chord::Going);
    }

    #[test]
    fn kleinman_chord_steps_reach_the_newton_solution() {
        // G = B R⁻¹ Bᵀ of a damped spring, the Lyapunov factorization kept
        // at stiffness 4, chord steps at 4.01 and at 400
        let setup = |k: f64| ([[0.0, 1.0], [-k, -0.1]], [[0.0, 0.0], [0.0, 100.0]]);
        let q = [[10.0, 0.0], [0.0, 1.0]];
        let (a, g) = setup(4.0);
        let s0 = care_bounded(&a, &g, &q, 64).unwrap().0;
        let mut kept = KeptLu::none();
        let s4 = newton_kleinman::<f64, 2, 3>(&a, &g, &q, s0, (20, &mut 0), Some(&mut kept))
            .unwrap()
            .0;
        assert!(kept.holds(3));
        let (a, g) = setup(4.01);
        let newton = newton_kleinman::<f64, 2, 3>(&a, &g, &q, s4, (20, &mut 0), None)
            .unwrap()
            .0;
        let mut taken = 0;
        let chord = kleinman_chord::<f64, 2, 3>(&a, &g, &q, s4, &kept, &mut taken)
            .unwrap()
            .0;
        assert!(close(&chord, &newton, 1e-13), "{chord:?} vs {newton:?}");
        assert!(!close(&s4, &newton, 1e-9), "the tick moved S");
        assert!((1..=CHORD_STEPS as u32).contains(&taken), "{taken} steps");
        let (a, g) = setup(400.0);
        let far = kleinman_chord::<f64, 2, 3>(&a, &g, &q, s4, &kept, &mut 0);
        assert!(far.is_err(), "{far:?}");
    }

    #[test]
    fn unstabilizable_pairs_fail() {
        // an unstable mode (a = 1) with no input and a weight on it
        let r = care_bounded(
            &[[1.0, 0.0], [0.0, -1.0]],
            &[[0.0, 0.0], [0.0, 1.0]],
            &identity::<f64, 2>(),
            64,
        );
        assert!(r.is_err(), "{r:?}");
        let r = dare_bounded(
            &[[2.0, 0.0], [0.0, 0.5]],
            &[[0.0, 0.0], [0.0, 1.0]],
            &identity::<f64, 2>(),
            64,
        );
        assert!(r.is_err(), "{r:?}");
    }
}
