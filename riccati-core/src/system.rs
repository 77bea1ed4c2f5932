//! The controller's equations built symbolically from a [`Model`]:
//! A, B of eq. 7, the plant ẋ of eq. 6, the Riccati right-hand side of eq. 21
//! and the control law of eq. 33.
//!
//! Everything is built on the DAG by products that skip exact zeros, so the
//! zero and identity blocks of A and B never produce a term. M is factored by
//! a symbolic LDLᵀ without pivoting (M is symmetric positive definite; see
//! [`Ldlt`]): for a diagonal M everything folds to `1/Mᵢᵢ`, for a dense M
//! the pivots and multipliers are shared DAG nodes, so the size grows as
//! O(n³) rather than swelling as an expanded adjugate would. M⁻¹ is formed
//! only for B; elsewhere M⁻¹v is a solve with the factors. Ṡ is built in
//! two equivalent forms and the one with fewer operations is kept
//! (`riccati_through_n`, `riccati_through_p`); so is each Jacobian.

use crate::angles::angle_sums;
use crate::emit::functions::Function;
use crate::error::Error;
use crate::expr::{Ctx, Id};
use crate::model::{Model, Weight};
use crate::opt::cost::op_estimate;
use crate::opt::Dynamics;

/// The outputs of one function.
#[derive(Clone, Debug)]
pub enum Shape {
    /// `[f64; N]`
    Vector(Vec<Id>),
    /// `[[f64; C]; R]`
    Matrix(Vec<Vec<Id>>),
    /// `([[f64; C1]; R1], [[f64; C2]; R2])`
    Pair(Vec<Vec<Id>>, Vec<Vec<Id>>),
}

impl Shape {
    /// Every output, in emission order.
    pub fn ids(&self) -> Vec<Id> {
        match self {
            Shape::Vector(v) => v.clone(),
            Shape::Matrix(m) => m.iter().flatten().copied().collect(),
            Shape::Pair(a, b) => a.iter().chain(b).flatten().copied().collect(),
        }
    }
}

/// What a run-time input symbol of the equations stands for (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The model's parameter `i`.
    Param(usize),
    /// Q's entry (i, j), i ≤ j (only i = j for a diagonal Q).
    QWeight(usize, usize),
    /// R's entry (i, j), i ≤ j (only i = j for a diagonal R).
    RWeight(usize, usize),
    /// Joint position i.
    Q(usize),
    /// Joint velocity i.
    Dq(usize),
    /// Entry i of the vector of `mass_times` and `coriolis_times` (of the
    /// accelerations `qdd` in `inverse_dynamics`).
    V(usize),
    /// S's packed entry (i, j), i ≤ j.
    S(usize, usize),
    /// The packed entry (i, j), i ≤ j, of the direction δs of
    /// `riccati_jacobian_s_times`.
    Ds(usize, usize),
    /// Entry i of the reference state.
    XRef(usize),
    /// Entry i of the input.
    U(usize),
}

/// How the model's M, C and G were obtained (for the functions' docs).
#[derive(Clone, Copy, Debug, Default)]
pub struct Derivation {
    /// From a kinematics block.
    pub kinematics: bool,
    /// G as ∂V/∂q of a written potential.
    pub potential: bool,
    /// C by the Christoffel symbols (not written).
    pub coriolis_derived: bool,
    /// Some entries of M by the composite-rigid-body recursion.
    pub mass_recursion: bool,
    /// Some entries of C by the recursion.
    pub coriolis_recursion: bool,
}

/// Symbol names of run-time inputs (the codegen maps them to Rust expressions).
pub mod names {
    /// The packed S entry for the 0-based `(i, j)`, `i ≤ j`.
    pub fn s(i: usize, j: usize, state: usize) -> String {
        if state < 10 {
            format!("S{}{}", i + 1, j + 1)
        } else {
            format!("S{}_{}", i + 1, j + 1)
        }
    }
    /// The packed entry of the direction δs for the 0-based `(i, j)`, `i ≤ j`.
    pub fn ds(i: usize, j: usize, state: usize) -> String {
        format!("d{}", s(i, j, state))
    }
    /// The reference state entry `i`.
    pub fn x_ref(i: usize) -> String {
        format!("x_ref[{i}]")
    }
    /// The input entry `i`.
    pub fn u(i: usize) -> String {
        format!("u[{i}]")
    }
    /// Entry `i` of the vector of `mass_times` and `coriolis_times` (of the
    /// accelerations `qdd` in `inverse_dynamics`).
    pub fn v(i: usize) -> String {
        format!("v[{i}]")
    }
    /// A weight entry read from `field` at `at` (`q_weight[2]`,
    /// `r_weight[0][1]`; see `Weight::field_index`).
    pub fn weight(field: &str, at: &[usize]) -> String {
        let mut s = field.to_string();
        for k in at {
            s.push_str(&format!("[{k}]"));
        }
        s
    }
}

/// Row-major index of `(i, j)` in the packed upper triangle of an `n × n` matrix.
pub fn packed_index(i: usize, j: usize, n: usize) -> usize {
    let (i, j) = (i.min(j), i.max(j));
    i * n - i * (i + 1) / 2 + j
}

/// The symbolic controller of one model: every equation a generated
/// function computes ([`System::equations`]), and the role of every
/// run-time input symbol ([`System::inputs`]).
pub struct System {
    /// Joints.
    pub dof: usize,
    /// M(q), as optimised.
    pub mass: Vec<Vec<Id>>,
    /// C(q, q̇), as optimised.
    pub coriolis: Vec<Vec<Id>>,
    /// G(q).
    pub gravity: Vec<Id>,
    /// The vector v of `mass_times` and `coriolis_times` (q̈ in
    /// `inverse_dynamics`).
    pub v: Vec<Id>,
    /// M(q)·v.
    pub mass_v: Vec<Id>,
    /// C(q, q̇)·v.
    pub coriolis_v: Vec<Id>,
    /// M(q)·q̈ + C(q, q̇)·q̇ + G(q), q̈ the symbols of `v`.
    pub inverse_dynamics: Vec<Id>,
    /// How M, C and G were obtained.
    pub derivation: Derivation,
    /// Every run-time input symbol with what it stands for.
    pub inputs: Vec<(Id, Role)>,
    /// 2·DOF.
    pub state: usize,
    /// STATE·(STATE+1)/2.
    pub riccati_len: usize,
    /// x = [q, q̇].
    pub x: Vec<Id>,
    /// S, full and symmetric (shared nodes for the two triangles).
    pub s: Vec<Vec<Id>>,
    /// S packed.
    pub s_packed: Vec<Id>,
    /// x_d.
    pub x_ref: Vec<Id>,
    /// u.
    pub u: Vec<Id>,
    /// Q.
    pub q_weight: Vec<Vec<Id>>,
    /// R.
    pub r_weight: Vec<Vec<Id>>,
    /// R⁻¹.
    pub r_inv: Vec<Vec<Id>>,
    /// M⁻¹.
    pub m_inv: Vec<Vec<Id>>,
    /// A of eq. 7.
    pub a: Vec<Vec<Id>>,
    /// B of eq. 7.
    pub b: Vec<Vec<Id>>,
    /// ẋ of eq. 6 (depends on u).
    pub dynamics: Vec<Id>,
    /// Ṡ of eq. 21, packed.
    pub riccati: Vec<Id>,
    /// u of eq. 33.
    pub control: Vec<Id>,
    /// ∂Ṡ/∂s over the packed entries, `[RICCATI][RICCATI]`.
    pub riccati_jacobian_s: Vec<Vec<Id>>,
    /// (∂Ṡ/∂s)·δs, `[RICCATI]`.
    pub riccati_jacobian_s_times: Vec<Id>,
    /// ∂Ṡ/∂x, `[RICCATI][STATE]`.
    pub riccati_jacobian_x: Vec<Vec<Id>>,
    /// ∂ẋ/∂x, `[STATE][STATE]`.
    pub dynamics_jacobian_x: Vec<Vec<Id>>,
    /// ∂ẋ/∂u, `[STATE][DOF]`.
    pub dynamics_jacobian_u: Vec<Vec<Id>>,
    /// ∂u/∂x (x_ref and S held fixed), `[DOF][STATE]`.
    pub control_jacobian: Vec<Vec<Id>>,
}

/// `[∂fᵢ/∂vⱼ]` by symbolic differentiation on the DAG.
pub fn jacobian(ctx: &mut Ctx, f: &[Id], vars: &[Id]) -> Vec<Vec<Id>> {
    let syms: Vec<_> = vars
        .iter()
        .map(|&v| ctx.as_sym(v).expect("variables are symbols"))
        .collect();
    f.iter()
        .map(|&fi| syms.iter().map(|&s| ctx.diff(fi, s)).collect())
        .collect()
}

fn weight_symbols(ctx: &mut Ctx, w: &Weight, field: &str) -> Vec<Vec<Id>> {
    let n = match w {
        Weight::Diag(d) => d.len(),
        Weight::Full(m) => m.len(),
    };
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| match w.field_index(i, j) {
                    Some(at) => ctx.named(&names::weight(field, &at)),
                    None => ctx.int(0),
                })
                .collect()
        })
        .collect()
}

/// `Σₖ a_k b_k`, skipping exact zeros.
pub fn dot(ctx: &mut Ctx, a: &[Id], b: &[Id]) -> Id {
    let mut terms = Vec::new();
    for (&x, &y) in a.iter().zip(b) {
        if ctx.is_zero(x) || ctx.is_zero(y) {
            continue;
        }
        terms.push(ctx.mul2(x, y));
    }
    ctx.add(&terms)
}

/// Matrix product, skipping exact zeros.
pub fn matmul(ctx: &mut Ctx, a: &[Vec<Id>], b: &[Vec<Id>]) -> Vec<Vec<Id>> {
    let cols = b.first().map_or(0, Vec::len);
    a.iter()
        .map(|row| {
            (0..cols)
                .map(|j| {
                    let col: Vec<Id> = b.iter().map(|r| r[j]).collect();
                    dot(ctx, row, &col)
                })
                .collect()
        })
        .collect()
}

/// Matrix–vector product, skipping exact zeros.
pub fn matvec(ctx: &mut Ctx, a: &[Vec<Id>], v: &[Id]) -> Vec<Id> {
    a.iter().map(|row| dot(ctx, row, v)).collect()
}

/// `e` behind a sharing barrier when `dense` (see [`Ldlt`]).
fn share_if(ctx: &mut Ctx, dense: bool, e: Id) -> Id {
    if dense {
        ctx.share(e)
    } else {
        e
    }
}

/// Up to this size an M with no zero entry is inverted explicitly, as adj(M)/det(M)
/// (cofactors, one division), and its solves are products with that
/// inverse: the same n² multiplications as the substitutions, but each
/// entry of M⁻¹v is one dot product deep, where the substitutions chain n
/// steps and the LDLᵀ pivots chain their n divisions one after the other.
/// On a small arm that chain, not the operation count, is the functions'
/// time (a 2-joint M: two divisions in a row and a two-step substitution
/// become one division and one product). Beyond 3 the cofactors cost more
/// than they save.
const ADJUGATE_UP_TO: usize = 3;

/// M⁻¹ = adj(M)/det(M) of a symmetric `m` with 2 ≤ n ≤ 3 (its lower
/// triangle is read), its entries shared.
fn adjugate_inverse(ctx: &mut Ctx, m: &[Vec<Id>]) -> Vec<Vec<Id>> {
    let n = m.len();
    let e = |i: usize, j: usize| if i >= j { m[i][j] } else { m[j][i] };
    // the 2 × 2 minor of rows r and columns c
    let minor = |ctx: &mut Ctx, r: (usize, usize), c: (usize, usize)| {
        let a = ctx.mul2(e(r.0, c.0), e(r.1, c.1));
        let b = ctx.mul2(e(r.0, c.1), e(r.1, c.0));
        let d = ctx.sub(a, b);
        ctx.share(d)
    };
    let zero = ctx.int(0);
    let mut cof = vec![vec![zero; n]; n];
    if n == 2 {
        cof[0][0] = e(1, 1);
        cof[1][1] = e(0, 0);
        cof[0][1] = ctx.neg(e(1, 0));
    } else {
        cof[0][0] = minor(ctx, (1, 2), (1, 2));
        cof[1][1] = minor(ctx, (0, 2), (0, 2));
        cof[2][2] = minor(ctx, (0, 1), (0, 1));
        // C₀₁ = −(m₁₀m₂₂ − m₁₂m₂₀), C₀₂ = m₁₀m₂₁ − m₁₁m₂₀, C₁₂ = −(m₀₀m₂₁ − m₀₁m₂₀)
        cof[0][1] = minor(ctx, (2, 1), (0, 2));
        cof[0][2] = minor(ctx, (1, 2), (0, 1));
        cof[1][2] = minor(ctx, (2, 0), (0, 1));
    }
    for i in 0..n {
        for j in 0..i {
            cof[i][j] = cof[j][i];
        }
    }
    let terms: Vec<Id> = (0..n).map(|j| ctx.mul2(e(0, j), cof[0][j])).collect();
    let det = ctx.add(&terms);
    let det = ctx.share(det);
    let r = ctx.pow(det, -1);
    let r = ctx.share(r);
    let mut inv = vec![vec![zero; n]; n];
    for i in 0..n {
        for j in i..n {
            let v = ctx.mul2(cof[i][j], r);
            let v = ctx.share(v);
            inv[i][j] = v;
            inv[j][i] = v;
        }
    }
    inv
}

/// A symbolic LDLᵀ factorisation (no pivoting) of a symmetric positive
/// definite matrix, M = L D Lᵀ with L unit lower triangular.
///
/// For a dense M the factors are sharing barriers, so every pivot
/// reciprocal and multiplier is computed once (one `let`) instead of being
/// flattened into every product that uses it: this is the unrolled numeric
/// LDLᵀ of the generated code. A diagonal M keeps exact cancellation
/// (M⁻¹·M folds, solves become `vᵢ/Mᵢᵢ`) and costs nothing.
pub struct Ldlt {
    /// L, unit lower triangular (exact zeros above the diagonal).
    pub l: Vec<Vec<Id>>,
    /// 1/Dᵢ.
    pub d_inv: Vec<Id>,
    /// Whether M has a nonzero off the diagonal (then its factors are
    /// sharing barriers).
    pub dense: bool,
    /// A dense M of at most [`ADJUGATE_UP_TO`] rows: M⁻¹ by cofactors,
    /// which the solves and [`Ldlt::inverse`] use instead of the factors.
    explicit: Option<Vec<Vec<Id>>>,
}

impl Ldlt {
    /// Factors `m` (its lower triangle is read).
    pub fn new(ctx: &mut Ctx, m: &[Vec<Id>]) -> Ldlt {
        let n = m.len();
        let zero = ctx.int(0);
        let one = ctx.int(1);
        let dense = (0..n).any(|i| (0..n).any(|j| i != j && !ctx.is_zero(m[i][j])));
        let share = |ctx: &mut Ctx, e: Id| share_if(ctx, dense, e);
        let mut l = vec![vec![zero; n]; n];
        let mut d = vec![zero; n];
        let mut d_inv = vec![zero; n];
        for j in 0..n {
            let mut sub = Vec::new();
            for k in 0..j {
                if !ctx.is_zero(l[j][k]) {
                    let l2 = ctx.pow(l[j][k], 2);
                    sub.push(ctx.mul2(l2, d[k]));
                }
            }
            let s = ctx.add(&sub);
            let dj = ctx.sub(m[j][j], s);
            d[j] = share(ctx, dj);
            // One division per pivot: the multipliers use the shared reciprocal.
            let inv_dj = ctx.pow(d[j], -1);
            d_inv[j] = share(ctx, inv_dj);
            l[j][j] = one;
            for i in j + 1..n {
                let mut sub = Vec::new();
                for k in 0..j {
                    if !ctx.is_zero(l[i][k]) && !ctx.is_zero(l[j][k]) {
                        sub.push(ctx.mul(&[l[i][k], l[j][k], d[k]]));
                    }
                }
                let s = ctx.add(&sub);
                let num = ctx.sub(m[i][j], s);
                l[i][j] = if ctx.is_zero(num) {
                    zero
                } else {
                    let v = ctx.mul2(num, d_inv[j]);
                    share(ctx, v)
                };
            }
        }
        // (an exact zero off the diagonal keeps the factors: they skip it,
        // the cofactors would carry it as common factors of adj(M) and
        // det(M) that do not cancel)
        let full = (0..n).all(|i| (0..i).all(|j| !ctx.is_zero(m[i][j])));
        let explicit =
            (full && (2..=ADJUGATE_UP_TO).contains(&n)).then(|| adjugate_inverse(ctx, m));
        Ldlt {
            l,
            d_inv,
            dense,
            explicit,
        }
    }

    fn share(&self, ctx: &mut Ctx, e: Id) -> Id {
        share_if(ctx, self.dense, e)
    }

    /// M⁻¹ v by forward substitution, scaling and back substitution
    /// (n² multiplications for a dense M, as a product with a formed M⁻¹
    /// would cost, without forming it).
    pub fn solve(&self, ctx: &mut Ctx, v: &[Id]) -> Vec<Id> {
        if let Some(inv) = &self.explicit {
            // each vᵢ is used n times: once, as the substitutions' yᵢ were
            let v: Vec<Id> = v.iter().map(|&e| ctx.share(e)).collect();
            return matvec(ctx, inv, &v)
                .into_iter()
                .map(|e| ctx.share(e))
                .collect();
        }
        let n = v.len();
        // L y = v
        let mut y: Vec<Id> = Vec::with_capacity(n);
        for i in 0..n {
            let mut terms = vec![v[i]];
            for (k, &yk) in y.iter().enumerate() {
                if !ctx.is_zero(self.l[i][k]) && !ctx.is_zero(yk) {
                    let t = ctx.mul2(self.l[i][k], yk);
                    terms.push(ctx.neg(t));
                }
            }
            let s = ctx.add(&terms);
            y.push(self.share(ctx, s));
        }
        // z = D⁻¹ y, Lᵀ x = z
        let mut x = vec![ctx.int(0); n];
        for i in (0..n).rev() {
            let mut terms = vec![ctx.mul2(y[i], self.d_inv[i])];
            for k in i + 1..n {
                if !ctx.is_zero(self.l[k][i]) && !ctx.is_zero(x[k]) {
                    let t = ctx.mul2(self.l[k][i], x[k]);
                    terms.push(ctx.neg(t));
                }
            }
            let s = ctx.add(&terms);
            x[i] = self.share(ctx, s);
        }
        x
    }

    /// M⁻¹ Z for an n-row matrix `z`, one [`Ldlt::solve`] per column.
    pub fn solve_columns(&self, ctx: &mut Ctx, z: &[Vec<Id>]) -> Vec<Vec<Id>> {
        let cols = z.first().map_or(0, Vec::len);
        let solved: Vec<Vec<Id>> = (0..cols)
            .map(|j| {
                let col: Vec<Id> = z.iter().map(|row| row[j]).collect();
                self.solve(ctx, &col)
            })
            .collect();
        (0..z.len())
            .map(|i| solved.iter().map(|c| c[i]).collect())
            .collect()
    }

    /// M⁻¹ = L⁻ᵀ D⁻¹ L⁻¹, upper triangle computed and mirrored.
    pub fn inverse(&self, ctx: &mut Ctx) -> Vec<Vec<Id>> {
        if let Some(inv) = &self.explicit {
            return inv.clone();
        }
        let n = self.l.len();
        let zero = ctx.int(0);
        let one = ctx.int(1);
        let l = &self.l;
        // X = L⁻¹ (unit lower triangular) by forward substitution.
        let mut x = vec![vec![zero; n]; n];
        for i in 0..n {
            x[i][i] = one;
            for j in 0..i {
                let mut terms = Vec::new();
                for k in j..i {
                    if !ctx.is_zero(l[i][k]) && !ctx.is_zero(x[k][j]) {
                        terms.push(ctx.mul2(l[i][k], x[k][j]));
                    }
                }
                let s = ctx.add(&terms);
                let v = ctx.neg(s);
                x[i][j] = self.share(ctx, v);
            }
        }
        let mut inv = vec![vec![zero; n]; n];
        for i in 0..n {
            for j in i..n {
                let mut terms = Vec::new();
                for k in j..n {
                    if !ctx.is_zero(x[k][i]) && !ctx.is_zero(x[k][j]) {
                        terms.push(ctx.mul(&[x[k][i], x[k][j], self.d_inv[k]]));
                    }
                }
                let v = ctx.add(&terms);
                let v = self.share(ctx, v);
                inv[i][j] = v;
                inv[j][i] = v;
            }
        }
        inv
    }
}

/// Inverse of a symmetric positive definite matrix by symbolic LDLᵀ
/// (see [`Ldlt`]).
pub fn spd_inverse(ctx: &mut Ctx, m: &[Vec<Id>]) -> Vec<Vec<Id>> {
    let f = Ldlt::new(ctx, m);
    f.inverse(ctx)
}

/// N = B R⁻¹ Bᵀ lives in the velocity block: N_vv = M⁻¹ R⁻¹ M⁻¹ (M
/// symmetric), its entries shared.
fn n_vv(ctx: &mut Ctx, m_inv: &[Vec<Id>], r_inv: &[Vec<Id>]) -> Vec<Vec<Id>> {
    let n = m_inv.len();
    let zero = ctx.int(0);
    let w = matmul(ctx, m_inv, r_inv);
    let mut nvv = vec![vec![zero; n]; n];
    for i in 0..n {
        for j in i..n {
            let v = dot(ctx, &w[i], &m_inv[j]);
            let v = ctx.share(v);
            nvv[i][j] = v;
            nvv[j][i] = v;
        }
    }
    nvv
}

/// Ṡ = −(Q − S N S + S A + Aᵀ S) with N_vv = M⁻¹R⁻¹M⁻¹ formed (its entries
/// shared) and A's velocity block −M⁻¹C as given; packed upper triangle.
fn riccati_through_n(
    ctx: &mut Ctx,
    s: &[Vec<Id>],
    a: &[Vec<Id>],
    m_inv: &[Vec<Id>],
    r_inv: &[Vec<Id>],
    q_weight: &[Vec<Id>],
) -> Vec<Id> {
    let ns = s.len();
    let n = ns / 2;
    let nvv = n_vv(ctx, m_inv, r_inv);
    // Rows of S restricted to the velocity columns, and N_vv times them.
    let sv: Vec<Vec<Id>> = (0..ns)
        .map(|i| (0..n).map(|k| s[i][n + k]).collect())
        .collect();
    let nsv: Vec<Vec<Id>> = sv.iter().map(|row| matvec(ctx, &nvv, row)).collect();
    let sa = matmul(ctx, s, a);
    let mut riccati = Vec::with_capacity(ns * (ns + 1) / 2);
    for i in 0..ns {
        for j in i..ns {
            // F = Q − S N S + S A + Aᵀ S; Ṡ = −F (eq. 21 as printed).
            let sns = dot(ctx, &sv[i], &nsv[j]);
            let neg_sns = ctx.neg(sns);
            let f = ctx.add(&[q_weight[i][j], neg_sns, sa[i][j], sa[j][i]]);
            riccati.push(ctx.neg(f));
        }
    }
    riccati
}

/// P = S_v M⁻¹ (S_v: the velocity columns of S), one solve with the LDLᵀ
/// factors per row, its entries shared.
fn p_rows(ctx: &mut Ctx, s: &[Vec<Id>], ldlt: &Ldlt) -> Vec<Vec<Id>> {
    let ns = s.len();
    let n = ns / 2;
    (0..ns)
        .map(|i| {
            let sv: Vec<Id> = (0..n).map(|k| s[i][n + k]).collect();
            let row = ldlt.solve(ctx, &sv);
            row.into_iter().map(|e| ctx.share(e)).collect()
        })
        .collect()
}

/// (∂Ṡ/∂s)·δs of Ṡ = −(Q − S N S + S A + Aᵀ S): with ΔS the symmetric
/// matrix of the packed δs (an off-diagonal entry stands for both of its
/// places, as in `riccati_jacobian_s`), −(ΔS F + Fᵀ ΔS) with the closed
/// loop F = A − N S, packed. F is formed once (its position rows are A's,
/// [0, I]; its velocity rows A_v − (N S)_v), so the product costs about
/// STATE³ multiplications against the RICCATI² entries of ∂Ṡ/∂s; `f_v`
/// is F's velocity rows.
fn riccati_times(ctx: &mut Ctx, f_v: &[Vec<Id>], ds: &[Vec<Id>]) -> Vec<Id> {
    let ns = ds.len();
    let n = ns / 2;
    let (zero, one) = (ctx.int(0), ctx.int(1));
    let mut f = vec![vec![zero; ns]; ns];
    for i in 0..n {
        f[i][n + i] = one;
        for j in 0..ns {
            f[n + i][j] = ctx.share(f_v[i][j]);
        }
    }
    let w = matmul(ctx, ds, &f);
    let mut out = Vec::with_capacity(ns * (ns + 1) / 2);
    for i in 0..ns {
        for j in i..ns {
            let v = ctx.add(&[w[i][j], w[j][i]]);
            out.push(ctx.neg(v));
        }
    }
    out
}

/// F's velocity rows F_v = A_v − (N S)_v in three forms: N_vv S_v· with
/// N_vv formed; M⁻¹ R⁻¹ Pᵀ through the factors; and fused,
/// F_v = −M⁻¹([0, C] + R⁻¹ Pᵀ), one solve per column for A_v and (N S)_v
/// together. The cheapest product of [`riccati_times`] is kept.
fn riccati_times_cheaper(
    ctx: &mut Ctx,
    [s, a, ds, coriolis]: [&[Vec<Id>]; 4],
    ldlt: &Ldlt,
    [m_inv, r_inv]: [&[Vec<Id>]; 2],
) -> Vec<Id> {
    let ns = s.len();
    let n = ns / 2;
    let minus = |ctx: &mut Ctx, ns_v: &[Vec<Id>]| -> Vec<Vec<Id>> {
        (0..n)
            .map(|i| (0..ns).map(|j| ctx.sub(a[n + i][j], ns_v[i][j])).collect())
            .collect()
    };
    let nvv = n_vv(ctx, m_inv, r_inv);
    let s_v: Vec<Vec<Id>> = s[n..].to_vec();
    let by_n = matmul(ctx, &nvv, &s_v);
    let by_n = minus(ctx, &by_n);
    let by_n = riccati_times(ctx, &by_n, ds);
    // (N S)_v = M⁻¹ R⁻¹ (S_v M⁻¹)ᵀ = M⁻¹ R⁻¹ Pᵀ, column by column
    let p = p_rows(ctx, s, ldlt);
    let pt: Vec<Vec<Id>> = (0..n)
        .map(|k| p.iter().map(|row| row[k]).collect())
        .collect();
    let w = matmul(ctx, r_inv, &pt);
    let by_p = ldlt.solve_columns(ctx, &w);
    let by_p = minus(ctx, &by_p);
    let by_p = riccati_times(ctx, &by_p, ds);
    // F_v = −M⁻¹ ([0, C] + R⁻¹ Pᵀ)
    let z: Vec<Vec<Id>> = (0..n)
        .map(|i| {
            (0..ns)
                .map(|j| {
                    let c = if j < n {
                        ctx.int(0)
                    } else {
                        coriolis[i][j - n]
                    };
                    let v = ctx.add(&[c, w[i][j]]);
                    ctx.neg(v)
                })
                .collect()
        })
        .collect();
    let fused = ldlt.solve_columns(ctx, &z);
    let fused = riccati_times(ctx, &fused, ds);
    let best = cheaper(ctx, &by_p, &by_n);
    cheaper(ctx, &fused, &best)
}

/// The same Ṡ through P = S_v M⁻¹ (S_v: the velocity columns of S), shared
/// by both terms that need M⁻¹: S A has velocity columns S_q − P C and
/// S N S = P R⁻¹ Pᵀ. Each row of P is one solve with the LDLᵀ factors, so
/// neither M⁻¹, M⁻¹C nor N_vv is formed.
fn riccati_through_p(
    ctx: &mut Ctx,
    s: &[Vec<Id>],
    ldlt: &Ldlt,
    coriolis: &[Vec<Id>],
    r_inv: &[Vec<Id>],
    q_weight: &[Vec<Id>],
) -> Vec<Id> {
    let ns = s.len();
    let n = ns / 2;
    let zero = ctx.int(0);
    let p = p_rows(ctx, s, ldlt);
    // (S A)[i][n + j] = S[i][j] − (P C)[i][j]; its position columns are zero.
    let pc = matmul(ctx, &p, coriolis);
    let mut sa = vec![vec![zero; ns]; ns];
    for i in 0..ns {
        for j in 0..n {
            sa[i][n + j] = ctx.sub(s[i][j], pc[i][j]);
        }
    }
    let pr = matmul(ctx, &p, r_inv);
    let mut riccati = Vec::with_capacity(ns * (ns + 1) / 2);
    for i in 0..ns {
        for j in i..ns {
            let sns = dot(ctx, &pr[i], &p[j]);
            let neg_sns = ctx.neg(sns);
            let f = ctx.add(&[q_weight[i][j], neg_sns, sa[i][j], sa[j][i]]);
            riccati.push(ctx.neg(f));
        }
    }
    riccati
}

/// The set with the lower operation count (the first on a tie).
fn cheaper(ctx: &Ctx, a: &[Id], b: &[Id]) -> Vec<Id> {
    if op_estimate(ctx, a) <= op_estimate(ctx, b) {
        a.to_vec()
    } else {
        b.to_vec()
    }
}

/// The symbols of S (or of δs): packed (row-major upper triangle) and as
/// the full symmetric matrix.
fn packed_s(
    ctx: &mut Ctx,
    ns: usize,
    name: fn(usize, usize, usize) -> String,
) -> (Vec<Id>, Vec<Vec<Id>>) {
    let zero = ctx.int(0);
    let mut s_packed = Vec::new();
    let mut s = vec![vec![zero; ns]; ns];
    for i in 0..ns {
        for j in i..ns {
            let id = ctx.named(&name(i, j, ns));
            s_packed.push(id);
            s[i][j] = id;
            s[j][i] = id;
        }
    }
    (s_packed, s)
}

/// A = [[0, I], [0, −M⁻¹C]] and B = [[0], [M⁻¹]] of eq. 7, M⁻¹C column by
/// column through the factors.
fn state_matrices(
    ctx: &mut Ctx,
    ldlt: &Ldlt,
    m_inv: &[Vec<Id>],
    coriolis: &[Vec<Id>],
) -> (Vec<Vec<Id>>, Vec<Vec<Id>>) {
    let n = m_inv.len();
    let ns = 2 * n;
    let (zero, one) = (ctx.int(0), ctx.int(1));
    let minv_c = ldlt.solve_columns(ctx, coriolis);

    let mut a = vec![vec![zero; ns]; ns];
    let mut b = vec![vec![zero; n]; ns];
    for i in 0..n {
        a[i][n + i] = one;
        for j in 0..n {
            let v = ctx.neg(minv_c[i][j]);
            a[n + i][n + j] = ctx.share(v);
            b[n + i][j] = m_inv[i][j];
        }
    }
    (a, b)
}

impl System {
    /// ∂Ṡ/∂s, (∂Ṡ/∂s)·δs, ∂Ṡ/∂x, ∂ẋ/∂x, ∂ẋ/∂u and ∂u/∂x, from the two
    /// forms of Ṡ (`riccati_by`: through P, through N), M's factors and
    /// the symbols of δs. A packed off-diagonal entry s_l stands for both
    /// S_ij and S_ji, so ∂/∂s_l is the derivative of the packed map s ↦ Ṡ,
    /// which counts both occurrences (what an implicit ODE solver needs).
    fn add_jacobians(
        &mut self,
        ctx: &mut Ctx,
        [riccati_by_p, riccati_by_n]: [&[Id]; 2],
        ldlt: &Ldlt,
        (ds_packed, ds): (&[Id], &[Vec<Id>]),
    ) {
        // Either form of Ṡ differentiates to the same Jacobians; which
        // one gives the cheaper code is measured for each, separately
        // from the choice for Ṡ itself.
        let mut jac = |vars: &[Id]| {
            let by_p = jacobian(ctx, riccati_by_p, vars);
            let by_n = jacobian(ctx, riccati_by_n, vars);
            let flat = |m: &[Vec<Id>]| m.iter().flatten().copied().collect::<Vec<_>>();
            if op_estimate(ctx, &flat(&by_p)) <= op_estimate(ctx, &flat(&by_n)) {
                by_p
            } else {
                by_n
            }
        };
        self.riccati_jacobian_s = jac(&self.s_packed);
        self.riccati_jacobian_x = jac(&self.x);
        self.dynamics_jacobian_x = jacobian(ctx, &self.dynamics, &self.x);
        self.dynamics_jacobian_u = jacobian(ctx, &self.dynamics, &self.u);
        self.control_jacobian = jacobian(ctx, &self.control, &self.x);
        // The closed-loop form, or the product with the formed ∂Ṡ/∂s,
        // whose zeros are skipped (cheaper when M is diagonal and the
        // matrix is mostly zeros).
        let by_f = riccati_times_cheaper(
            ctx,
            [&self.s, &self.a, ds, &self.coriolis],
            ldlt,
            [&self.m_inv, &self.r_inv],
        );
        let by_matrix = matvec(ctx, &self.riccati_jacobian_s, ds_packed);
        self.riccati_jacobian_s_times = cheaper(ctx, &by_f, &by_matrix);
    }
}

impl System {
    /// Builds every equation of the controller in the model's arena.
    pub fn build(model: &mut Model, dy: &Dynamics) -> System {
        let n = model.dof();
        let ns = 2 * n;
        let ctx = &mut model.ctx;
        let x: Vec<Id> = model.q.iter().chain(&model.dq).copied().collect();
        let (s_packed, s) = packed_s(ctx, ns, names::s);
        let (ds_packed, ds) = packed_s(ctx, ns, names::ds);
        let x_ref: Vec<Id> = (0..ns).map(|i| ctx.named(&names::x_ref(i))).collect();
        let u: Vec<Id> = (0..n).map(|i| ctx.named(&names::u(i))).collect();
        let q_weight = weight_symbols(ctx, &model.q_weight, "q_weight");
        let r_weight = weight_symbols(ctx, &model.r_weight, "r_weight");
        let mut r_inv = spd_inverse(ctx, &r_weight);
        let ldlt = Ldlt::new(ctx, &dy.mass);
        let m_inv = ldlt.inverse(ctx);
        // With a dense M every entry of N_vv = M⁻¹R⁻¹M⁻¹ is a sum over k of
        // terms ·/r_k: share 1/r_k so that is one division per input, not
        // one per term (UR5: 126 divisions fewer per Riccati evaluation). A
        // diagonal M keeps the exact folding N_ii = 1/(M_ii² r_i).
        if ldlt.dense {
            for row in r_inv.iter_mut() {
                for e in row.iter_mut() {
                    *e = ctx.share(*e);
                }
            }
        }
        let (a, b) = state_matrices(ctx, &ldlt, &m_inv, &dy.coriolis);

        // ẋ = [q̇; M⁻¹(u − G − C q̇)]
        let c_dq = matvec(ctx, &dy.coriolis, &model.dq);
        let rhs: Vec<Id> = (0..n)
            .map(|i| {
                let g = ctx.neg(dy.gravity[i]);
                let c = ctx.neg(c_dq[i]);
                ctx.add(&[u[i], g, c])
            })
            .collect();
        let ddq = ldlt.solve(ctx, &rhs);
        let dynamics: Vec<Id> = model.dq.iter().copied().chain(ddq).collect();

        let riccati_by_n = riccati_through_n(ctx, &s, &a, &m_inv, &r_inv, &q_weight);
        let riccati_by_p = riccati_through_p(ctx, &s, &ldlt, &dy.coriolis, &r_inv, &q_weight);
        let riccati = cheaper(ctx, &riccati_by_p, &riccati_by_n);

        // u = G − R⁻¹ Bᵀ S (x − x_ref) = G − R⁻¹ M⁻¹ (S (x − x_ref))_v
        let e: Vec<Id> = x.iter().zip(&x_ref).map(|(&a, &b)| ctx.sub(a, b)).collect();
        let se_v: Vec<Id> = (0..n).map(|l| dot(ctx, &s[n + l], &e)).collect();
        let bse = ldlt.solve(ctx, &se_v);
        let rbse = matvec(ctx, &r_inv, &bse);
        let control: Vec<Id> = (0..n).map(|k| ctx.sub(dy.gravity[k], rbse[k])).collect();

        // C(q, q̇)·v and M(q)·v for an input vector v (the feedforward of a
        // tracker: C q̇_d and M q̈_d), from the same M and C as the rest
        let v: Vec<Id> = (0..n).map(|i| ctx.named(&names::v(i))).collect();
        let coriolis_v = matvec(ctx, &dy.coriolis, &v);
        let mass_v = matvec(ctx, &dy.mass, &v);
        // M(q)·q̈ + C(q, q̇)·q̇ + G(q), q̈ the symbols of v (bound to `qdd`)
        let c_dq = matvec(ctx, &dy.coriolis, &model.dq);
        let inverse_dynamics: Vec<Id> = (0..n)
            .map(|i| ctx.add(&[mass_v[i], c_dq[i], dy.gravity[i]]))
            .collect();
        let inputs = input_roles(
            model,
            [&q_weight, &r_weight],
            [&s_packed, &ds_packed],
            &x_ref,
            &u,
            &v,
        );
        let mut sys = System {
            dof: n,
            mass: dy.mass.clone(),
            coriolis: dy.coriolis.clone(),
            gravity: dy.gravity.clone(),
            v,
            mass_v,
            coriolis_v,
            inverse_dynamics,
            derivation: Derivation {
                kinematics: model.source.kinematics.is_some(),
                potential: model.potential.is_some(),
                coriolis_derived: dy.coriolis_derived,
                mass_recursion: dy.recursion.mass,
                coriolis_recursion: dy.recursion.coriolis,
            },
            inputs,
            state: ns,
            riccati_len: ns * (ns + 1) / 2,
            x,
            s,
            s_packed,
            x_ref,
            u,
            q_weight,
            r_weight,
            r_inv,
            m_inv,
            a,
            b,
            dynamics,
            riccati,
            control,
            riccati_jacobian_s: Vec::new(),
            riccati_jacobian_s_times: Vec::new(),
            riccati_jacobian_x: Vec::new(),
            dynamics_jacobian_x: Vec::new(),
            dynamics_jacobian_u: Vec::new(),
            control_jacobian: Vec::new(),
        };
        if model.jacobians {
            sys.add_jacobians(
                &mut model.ctx,
                [&riccati_by_p, &riccati_by_n],
                &ldlt,
                (&ds_packed, &ds),
            );
        }
        sys.angle_sums(&mut model.ctx);
        sys
    }

    /// Each generated function's equations with the sines and cosines of
    /// sums of angles by the addition formulas where the function computes
    /// the parts' anyway ([`crate::angles`]), function by function.
    fn angle_sums(&mut self, ctx: &mut Ctx) {
        fn vector(ctx: &mut Ctx, v: &mut Vec<Id>) {
            *v = angle_sums(ctx, v);
        }
        fn matrices(ctx: &mut Ctx, ms: &mut [&mut Vec<Vec<Id>>]) {
            let flat: Vec<Id> = ms
                .iter()
                .flat_map(|m| m.iter().flatten().copied())
                .collect();
            let mut out = angle_sums(ctx, &flat).into_iter();
            for m in ms.iter_mut() {
                for row in m.iter_mut() {
                    for e in row.iter_mut() {
                        *e = out.next().expect("as many entries as went in");
                    }
                }
            }
        }
        matrices(ctx, &mut [&mut self.mass]);
        matrices(ctx, &mut [&mut self.coriolis]);
        vector(ctx, &mut self.gravity);
        vector(ctx, &mut self.coriolis_v);
        vector(ctx, &mut self.mass_v);
        vector(ctx, &mut self.inverse_dynamics);
        matrices(ctx, &mut [&mut self.a, &mut self.b]);
        vector(ctx, &mut self.dynamics);
        vector(ctx, &mut self.riccati);
        vector(ctx, &mut self.control);
        matrices(ctx, &mut [&mut self.riccati_jacobian_s]);
        vector(ctx, &mut self.riccati_jacobian_s_times);
        matrices(ctx, &mut [&mut self.riccati_jacobian_x]);
        matrices(
            ctx,
            &mut [&mut self.dynamics_jacobian_x, &mut self.dynamics_jacobian_u],
        );
        matrices(ctx, &mut [&mut self.control_jacobian]);
    }
}

mod finite;

impl System {
    /// The first emitted function that is not finite at the parameter
    /// defaults on a sampled state, as a located error (`finite.rs`).
    pub fn not_finite(&self, model: &Model) -> Option<Error> {
        finite::not_finite(model, self)
    }

    /// The outputs of `f`. Exhaustive: every listed function has its
    /// equations here (the Jacobians are empty with `jacobians: false`,
    /// when they are not emitted).
    pub fn equations(&self, f: Function) -> Shape {
        match f {
            Function::MassMatrix => Shape::Matrix(self.mass.clone()),
            Function::CoriolisMatrix => Shape::Matrix(self.coriolis.clone()),
            Function::Gravity => Shape::Vector(self.gravity.clone()),
            Function::CoriolisTimes => Shape::Vector(self.coriolis_v.clone()),
            Function::MassTimes => Shape::Vector(self.mass_v.clone()),
            Function::InverseDynamics => Shape::Vector(self.inverse_dynamics.clone()),
            Function::StateMatrices => Shape::Pair(self.a.clone(), self.b.clone()),
            Function::Dynamics => Shape::Vector(self.dynamics.clone()),
            Function::RiccatiRhs => Shape::Vector(self.riccati.clone()),
            Function::Control => Shape::Vector(self.control.clone()),
            Function::RiccatiJacobianS => Shape::Matrix(self.riccati_jacobian_s.clone()),
            Function::RiccatiJacobianSTimes => Shape::Vector(self.riccati_jacobian_s_times.clone()),
            Function::RiccatiJacobianX => Shape::Matrix(self.riccati_jacobian_x.clone()),
            Function::DynamicsJacobian => Shape::Pair(
                self.dynamics_jacobian_x.clone(),
                self.dynamics_jacobian_u.clone(),
            ),
            Function::ControlJacobian => Shape::Matrix(self.control_jacobian.clone()),
        }
    }
}

/// Every run-time input symbol of the equations with its role: the
/// parameters, the weights' symbols (a diagonal weight's diagonal, a full
/// one's upper triangle), joints, velocities, S's and δs's packed entries,
/// x_ref, u and v.
fn input_roles(
    model: &Model,
    [q_weight, r_weight]: [&[Vec<Id>]; 2],
    [s_packed, ds_packed]: [&[Id]; 2],
    x_ref: &[Id],
    u: &[Id],
    v: &[Id],
) -> Vec<(Id, Role)> {
    let mut out: Vec<(Id, Role)> = Vec::new();
    out.extend(
        model
            .p
            .iter()
            .enumerate()
            .map(|(i, &id)| (id, Role::Param(i))),
    );
    for (ids, w, role) in [
        (
            q_weight,
            &model.q_weight,
            Role::QWeight as fn(usize, usize) -> Role,
        ),
        (r_weight, &model.r_weight, Role::RWeight),
    ] {
        for (i, row) in ids.iter().enumerate() {
            for (j, &id) in row.iter().enumerate() {
                // one role per field entry: its upper-triangle position
                if i <= j && w.field_index(i, j).is_some() {
                    out.push((id, role(i, j)));
                }
            }
        }
    }
    out.extend(model.q.iter().enumerate().map(|(i, &id)| (id, Role::Q(i))));
    out.extend(
        model
            .dq
            .iter()
            .enumerate()
            .map(|(i, &id)| (id, Role::Dq(i))),
    );
    let ns = 2 * model.dof();
    for i in 0..ns {
        for j in i..ns {
            out.push((s_packed[packed_index(i, j, ns)], Role::S(i, j)));
            out.push((ds_packed[packed_index(i, j, ns)], Role::Ds(i, j)));
        }
    }
    out.extend(x_ref.iter().enumerate().map(|(i, &id)| (id, Role::XRef(i))));
    out.extend(u.iter().enumerate().map(|(i, &id)| (id, Role::U(i))));
    out.extend(v.iter().enumerate().map(|(i, &id)| (id, Role::V(i))));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packed_index_is_row_major_upper_triangle() {
        let mut k = 0;
        for i in 0..6 {
            for j in i..6 {
                assert_eq!(packed_index(i, j, 6), k);
                assert_eq!(packed_index(j, i, 6), k);
                k += 1;
            }
        }
        assert_eq!(k, 21);
    }
}
