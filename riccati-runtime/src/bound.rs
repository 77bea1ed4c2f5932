//! The most floating-point work one tick (or `Tracker::new`) can do, from
//! the iteration bounds: every loop of the solvers is capped
//! ([`crate::MAX_DOUBLINGS`], [`crate::MAX_NEWTON`], 40 Smith steps, 64
//! hold halvings, 20 Taylor terms, [`crate::linalg::BALANCE_SWEEPS`] balancing
//! sweeps, 40 certificate squarings, 3 Cayley shifts), so the sum below of
//! each kernel's dense cost along the longest path through the code is an
//! upper bound. It counts what the `flops` feature counts: the K × K
//! kernels (products, factorizations, solves, sums), which are all of the
//! tracker's arithmetic but O(K²) bookkeeping; the generated functions it
//! calls add their fixed operation counts (the op-count snapshot).
//!
//! Each function mirrors one function of `riccati.rs`, `linalg.rs`,
//! `certify.rs` or `tracker.rs`; `tests/flops.rs` holds the bound against
//! the counter on ticks driven down their longest paths.

use crate::certify::MAX_SQUARINGS;
use crate::linalg::{BALANCE_SWEEPS, KEPT_MAX};
use crate::riccati::{
    CHORD_STEPS, DARE_POLISH_STEPS, FLOW_SMITH_FROM, SMITH_FROM, SMITH_STEPS, ZOH_MAX_DEGREE,
    ZOH_MAX_HALVINGS,
};
use crate::schur::QR_ITERATIONS_PER_EIGENVALUE;
use crate::Mode;

const fn mul(r: usize, k: usize, c: usize) -> u64 {
    2 * (r * k * c) as u64
}

const fn sq(k: usize) -> u64 {
    mul(k, k, k)
}

/// `linalg::congruence`: aᵀx in full, (aᵀx)a in full for the rows above
/// h = k/2 (rounded down to even) and right of column h for the others.
const fn congruence(k: usize) -> u64 {
    let h = (k / 2) & !1;
    sq(k) + 2 * (k * (h * k + (k - h) * (k - h))) as u64
}

const fn add(r: usize, c: usize) -> u64 {
    (r * c) as u64
}

const fn lu(k: usize) -> u64 {
    let mut n = 0u64;
    let mut c = 0;
    while c < k {
        let m = (k - c - 1) as u64;
        n += 1 + m * (1 + 2 * m);
        c += 1;
    }
    n
}

const fn solve(k: usize, c: usize) -> u64 {
    2 * (k * k * c) as u64
}

const fn cholesky(k: usize) -> u64 {
    (k * k * k / 3 + k * k) as u64
}

const fn packed(k: usize) -> usize {
    k * (k + 1) / 2
}

const fn balance(k: usize) -> u64 {
    (BALANCE_SWEEPS * k * 4 * k) as u64
}

/// `linalg::balance_hamiltonian`: the start's scaling of A, G and Q, and
/// G's and Q's rows and columns in every sweep.
const fn balance_hamiltonian(k: usize) -> u64 {
    3 * sq(k) + (BALANCE_SWEEPS * k * 10 * k) as u64
}

/// `linalg::stein_smith`, `steps` steps (and the square roots of its
/// estimate of ρ, fewer than `steps`).
const fn stein_smith(k: usize, steps: usize) -> u64 {
    steps as u64 * (congruence(k) + sq(k) + add(k, k) + 1)
}

/// `linalg::lyapunov_smith`.
const fn lyapunov_smith(k: usize, steps: usize) -> u64 {
    2 * (lu(k) + solve(k, k)) + 2 * add(k, k) + congruence(k) + stein_smith(k, steps)
}

/// `riccati::flow_step`'s solve: the doubling with the kept shift (one
/// inverse fewer), when that fails the doubling with a shift estimated
/// anew, then the dense packed solve.
const fn flow_lyapunov(k: usize) -> u64 {
    if k < FLOW_SMITH_FROM {
        return lyapunov_dense(k);
    }
    let kept = lu(k) + solve(k, k) + 2 * add(k, k) + congruence(k) + stein_smith(k, SMITH_STEPS);
    kept + lyapunov_smith(k, SMITH_STEPS) + lyapunov_dense(k)
}

/// `linalg::lyapunov`, the dense packed solve.
const fn lyapunov_dense(k: usize) -> u64 {
    let p = packed(k);
    (p * 2 * k) as u64 + lu(p) + 2 * (p * p) as u64 + kept(p)
}

/// `linalg::stein`, the dense packed solve.
const fn stein_dense(k: usize) -> u64 {
    let p = packed(k);
    (p * 3 * k * k) as u64 + lu(p) + 2 * (p * p) as u64 + kept(p)
}

/// `linalg::KeptLu::set`: the pivots' reciprocals, when P ≤ `KEPT_MAX`.
const fn kept(p: usize) -> u64 {
    if p <= KEPT_MAX {
        p as u64
    } else {
        0
    }
}

/// `riccati::solve_lyapunov`: through the Schur form and by doubling
/// from `SMITH_FROM` states on, then densely.
const fn solve_lyapunov(k: usize) -> u64 {
    let fast = if k >= SMITH_FROM {
        lyapunov_schur(k) + lyapunov_smith(k, SMITH_STEPS)
    } else {
        0
    };
    fast + lyapunov_dense(k)
}

/// `linalg::stein_mobius`.
const fn stein_mobius(k: usize, steps: usize) -> u64 {
    2 * add(k, 1)
        + 3 * (lu(k) + solve(k, k))
        + 2 * add(k, k)
        + sq(k)
        + congruence(k)
        + add(k, k)
        + stein_smith(k, steps)
}

/// `schur::hessenberg`: the reflections and their product.
const fn hessenberg(k: usize) -> u64 {
    let mut n = 0u64;
    let mut m = 1;
    while m + 1 < k {
        let r = (k - m) as u64;
        n += 4 * r * (2 * k - m) as u64 + 3 * r + 4 * r * r;
        m += 1;
    }
    n
}

/// `schur::francis` at its iteration cap: each double step (an
/// exceptional shift, the search for its start, K − 1 reflections of rows,
/// columns and Schur vectors) and each split 2 × 2 block.
const fn francis(k: usize) -> u64 {
    let kk = k as u64;
    let step = 30 * kk * kk + 21 * kk + 12;
    (QR_ITERATIONS_PER_EIGENVALUE * k) as u64 * step + kk * (6 * kk + 30)
}

/// `schur::quasi_triangular_stein`: per column block the partial products
/// (≤ 4K²), per block pair the right-hand side, the ≤ 4 × 4 solve and the
/// update (≤ 8K + 176).
const fn quasi_triangular_stein(k: usize) -> u64 {
    let kk = k as u64;
    kk * 4 * kk * kk + kk * (kk + 1) / 2 * (8 * kk + 176)
}

/// `schur::quasi_triangular_lyapunov`: per block pair ≤ 4 entries of
/// 2(i + j) + 1 flops, the ≤ 4 × 4 solve.
const fn quasi_triangular_lyapunov(k: usize) -> u64 {
    let kk = k as u64;
    kk * (kk + 1) / 2 * (4 * (4 * kk + 1) + 160)
}

/// `schur::balanced` and `schur::unbalanced` around a Schur solve.
const fn schur_balancing(k: usize) -> u64 {
    balance(k) + 7 * (k * k) as u64
}

/// `schur::lyapunov_schur`.
const fn lyapunov_schur(k: usize) -> u64 {
    schur_balancing(k)
        + hessenberg(k)
        + francis(k)
        + 2 * congruence(k)
        + quasi_triangular_lyapunov(k)
}

/// `schur::stein_schur`.
const fn stein_schur(k: usize) -> u64 {
    schur_balancing(k) + hessenberg(k) + francis(k) + 2 * congruence(k) + quasi_triangular_stein(k)
}

/// `riccati::solve_stein`: the Schur solve, else the Möbius–Smith one,
/// else the dense one.
const fn solve_stein(k: usize) -> u64 {
    let smith = if k >= SMITH_FROM {
        stein_schur(k) + stein_mobius(k, SMITH_STEPS)
    } else {
        0
    };
    smith + stein_dense(k)
}

/// `riccati::sda`, `steps` doublings.
const fn sda(k: usize, steps: usize) -> u64 {
    steps as u64 * (6 * sq(k) + 3 * add(k, k) + lu(k) + 2 * solve(k, k))
}

/// `riccati::accept` (CARE check).
const fn accept(k: usize) -> u64 {
    // `certify::definite`, then `is_positive` when it does not hold
    2 * cholesky(k) + 3 * sq(k)
}

/// `riccati::care_bounded`: three shifts, each set up, doubled and checked.
const fn care(k: usize, doublings: usize) -> u64 {
    let setup = 2 * (lu(k) + solve(k, k)) + 9 * sq(k) + add(k, k) + 2 * add(k, k);
    3 * (setup + sda(k, doublings) + accept(k))
}

/// `riccati::care_polished`: the doubling, then at most two Newton steps.
const fn care_polished(k: usize, doublings: usize) -> u64 {
    care(k, doublings) + newton_kleinman(k, 2)
}

/// `riccati::newton_kleinman`.
const fn newton_kleinman(k: usize, steps: usize) -> u64 {
    // G S, Ac, the residual's Aᵀ S, (G S)ᵀ S and sum, the solve, S + E
    let step = 3 * sq(k) + add(k, k) + 3 * packed(k) as u64 + solve_lyapunov(k) + add(k, k);
    steps as u64 * (step + change(k)) + accept(k)
}

/// `riccati::diagonal_change`, a Newton step's measure.
const fn change(k: usize) -> u64 {
    (k * k + k) as u64
}

/// `riccati::check_dare`.
const fn check_dare(k: usize) -> u64 {
    cholesky(k) + lu(k) + 3 * sq(k) + solve(k, k) + 3 * add(k, k)
}

/// `riccati::closed_loop`: the gain and Bd K.
const fn closed_loop(k: usize, m: usize) -> u64 {
    mul(m, k, k) + mul(m, k, m) + add(m, m) + lu(m) + mul(m, k, k) + solve(m, k) + mul(k, m, k)
}

/// `riccati::dare_newton` (the iterate unchecked).
const fn dare_newton(k: usize, m: usize, steps: usize) -> u64 {
    let step =
        closed_loop(k, m) + mul(m, m, k) + mul(m, k, k) + add(k, k) + solve_stein(k) + change(k);
    steps as u64 * step
}

/// `riccati::dare_chord` and the check of its iterate (`dare_gain`), when
/// a factorization can be kept (P ≤ `KEPT_MAX`; else the tracker never
/// runs it).
const fn dare_chord(k: usize, m: usize) -> u64 {
    let p = packed(k);
    if p > KEPT_MAX {
        return 0;
    }
    // the residual Qd + Adᵀ(X Ac) − X, the kept solve, X + E
    let step = closed_loop(k, m) + 2 * sq(k) + 2 * add(k, k) + 2 * (p * p) as u64 + add(k, k);
    CHORD_STEPS as u64 * step + dare_gain(k, m)
}

/// `riccati::kleinman_chord` with its check (`accept`) and the tracker's
/// (`continuous`), when a factorization can be kept.
const fn kleinman_chord(k: usize, m: usize) -> u64 {
    let p = packed(k);
    if p > KEPT_MAX {
        return 0;
    }
    let step = 3 * sq(k) + 3 * add(k, k) + 2 * (p * p) as u64 + add(k, k);
    CHORD_STEPS as u64 * step + accept(k) + continuous(k, m)
}

/// `riccati::dare_gain`: the check of a DARE solution through its gain.
const fn dare_gain(k: usize, m: usize) -> u64 {
    // `certify::definite`, then `is_positive` when it does not hold
    2 * cholesky(k) + closed_loop(k, m) + add(k, k) + 2 * sq(k) + 2 * add(k, k)
}

/// `riccati::zoh`.
const fn zoh(k: usize) -> u64 {
    add(k, k)
        + ZOH_MAX_DEGREE as u64 * (sq(k) + 2 * add(k, k))
        + sq(k)
        + 2 * add(k, k)
        + ZOH_MAX_HALVINGS as u64 * (2 * sq(k) + add(k, k))
}

/// `certify::hurwitz` (both certificates; S ≻ 0 proven or refuted by the
/// solution's check, `accept`, or by the flow step's `certify::definite`,
/// charged here).
const fn hurwitz(k: usize) -> u64 {
    2 * cholesky(k) + sq(k) + lu(k) + solve(k, k) + MAX_SQUARINGS as u64 * sq(k)
}

/// `certify::schur_stable` (both certificates; X L given, X ≻ 0 proven or
/// refuted by `dare_gain`).
const fn schur_stable(k: usize) -> u64 {
    cholesky(k) + sq(k) + MAX_SQUARINGS as u64 * sq(k)
}

/// `tracker::Balanced::new`.
const fn balanced(k: usize, m: usize) -> u64 {
    balance_hamiltonian(k) + mul(k, m, m) + mul(k, m, k)
}

/// `tracker::Balanced::continuous`.
const fn continuous(k: usize, m: usize) -> u64 {
    sq(k) + hurwitz(k) + mul(m, k, k) + mul(m, m, k)
}

/// The most flops of `Tracker::new` for N joints (K = 2N states).
pub(crate) const fn new(n: usize, doublings: usize) -> u64 {
    let k = 2 * n;
    cholesky(k)
        + cholesky(n)
        + lu(n)
        + solve(n, n)
        + balanced(k, n)
        + care_polished(k, doublings)
        + continuous(k, n)
}

/// The most flops of one `Tracker::step` for N joints in `mode`, with up to
/// `attempts` Newton runs (two from an extrapolated start: the
/// extrapolation, then the previous solution).
pub(crate) const fn tick(
    n: usize,
    mode: Mode,
    doublings: usize,
    newton: usize,
    attempts: u64,
) -> u64 {
    let k = 2 * n;
    let m = n;
    let common = balanced(k, m);
    let solve = match mode {
        Mode::Flow => {
            // G S, then F(S): Aᵀ S, (G S)ᵀ S and the sum's upper triangle
            // (a step that cannot be certified restarts at the CARE
            // solution, certified again)
            let f = sq(k) + 2 * sq(k) + 3 * packed(k) as u64;
            f + flow_lyapunov(k)
                + add(k, k)
                + continuous(k, m)
                + care_polished(k, doublings)
                + continuous(k, m)
        }
        Mode::Sdre => {
            kleinman_chord(k, m)
                + attempts * (newton_kleinman(k, newton) + continuous(k, m))
                + care_polished(k, doublings)
                + continuous(k, m)
        }
        Mode::Discrete => {
            let discretize = zoh(k) + mul(k, k, m) + add(k, k) + add(m, m);
            // the chord steps and their check, then the Newton runs
            let newton = if newton > 0 {
                dare_chord(k, m) + attempts * (dare_newton(k, m, newton) + dare_gain(k, m))
            } else {
                0
            };
            let gd = add(m, m) + mul(k, m, m) + mul(k, m, k) + add(k, k);
            // the doubling, its polish and the checks of both
            let doubling = gd
                + sda(k, doublings)
                + check_dare(k)
                + dare_newton(k, m, DARE_POLISH_STEPS)
                + 2 * dare_gain(k, m);
            discretize + newton + doubling + schur_stable(k)
        }
    };
    common + solve
}
