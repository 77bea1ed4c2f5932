//! The physical and lexical checks of a model: reserved names, link
//! masses and inertias, M ≻ 0 at the defaults, weights.

use proc_macro2::Span;

use super::{matrix, vector, Lowerer, Weight};
use crate::error::Error;
use crate::expr::{Ctx, Evaluator, Id, Sym};
use crate::resolve::Scope;
use crate::rng::Rng;
use crate::syntax::{Expr, KinDef, Value};

const RUST_KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub",
    "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true", "type",
    "unsafe", "use", "where", "while", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen",
];

/// Names the generated code uses itself: its arguments, its items (the
/// function list's names, `pack`, `unpack`, `weight_matrices`, the
/// constants), and the prelude's variants, which a `let` would read as a
/// pattern (a test holds this list against `emit::functions::FUNCTIONS`).
pub const RESERVED: &[&str] = &[
    "p",
    "q",
    "dq",
    "x",
    "x_ref",
    "s",
    "ds",
    "u",
    "v",
    "qdd",
    "w",
    "q_weight",
    "r_weight",
    "core",
    "std",
    "DOF",
    "STATE",
    "RICCATI",
    "JOINT_NAMES",
    "Params",
    "libm",
    "fma",
    "pack",
    "unpack",
    "weight_matrices",
    "mass_matrix",
    "coriolis_matrix",
    "gravity",
    "coriolis_times",
    "mass_times",
    "inverse_dynamics",
    "state_matrices",
    "dynamics",
    "riccati_rhs",
    "control",
    "riccati_jacobian_s",
    "riccati_jacobian_s_times",
    "riccati_jacobian_x",
    "dynamics_jacobian",
    "control_jacobian",
    "None",
    "Some",
    "Ok",
    "Err",
    "Option",
    "Result",
    "Default",
    "Clone",
    "Copy",
    "Debug",
];

/// Why `name` cannot be an identifier of the generated module (a Rust
/// keyword of any edition, strict or reserved, a name the module defines or
/// uses, or a pattern of its generated temporaries), or `None`. Every name
/// the generator derives from a user's name (velocities `d<joint>`) goes
/// through this as well.
pub fn reserved_reason(name: &str) -> Option<String> {
    if name == "_" {
        return Some("`_` is a placeholder in Rust, not a name".into());
    }
    if RUST_KEYWORDS.contains(&name) {
        return Some(format!("`{name}` is a Rust keyword"));
    }
    if RESERVED.contains(&name) {
        return Some(format!("`{name}` is used by the generated code"));
    }
    let mut ch = name.chars();
    let first = ch.next();
    if matches!(first, Some('s' | 'S' | 't')) && ch.next().is_some_and(|c| c.is_ascii_digit()) {
        return Some(format!(
            "`{name}` clashes with the generated code's names (s11.., t0..)"
        ));
    }
    if name.starts_with("__") || name.starts_with("r#") {
        return Some(format!("`{name}` is reserved"));
    }
    None
}

/// An evaluation environment with the parameters `p` at `values` and every
/// other symbol NaN (so a value that depends on anything else is NaN).
pub(super) fn defaults_env(ctx: &Ctx, p: &[Id], values: &[f64]) -> Vec<f64> {
    let mut env = vec![f64::NAN; ctx.symbol_count()];
    for (&id, &v) in p.iter().zip(values) {
        if let Some(s) = ctx.as_sym(id) {
            env[s.index()] = v;
        }
    }
    env
}

/// Physical validity of every link at the parameter defaults: a positive
/// mass (zero only with `allow_zero_mass: true`), an inertia tensor that is
/// positive semi-definite with principal moments meeting the triangle
/// inequality (I₁ + I₂ ≥ I₃), and a unit joint axis (URDF convention).
pub(super) fn check_links(
    low: &mut Lowerer<'_>,
    kin: &KinDef,
    p: &[Id],
    values: &[f64],
    pi: Sym,
) -> Vec<Error> {
    let mut errs = Vec::new();
    let eval = |low: &mut Lowerer<'_>, v: &Value| -> Option<(Vec<f64>, Span)> {
        let exprs: Vec<&Expr> = match v {
            Value::Expr(e, _) => vec![e],
            Value::List(items, _) => items
                .iter()
                .map(|i| match i {
                    Value::Expr(e, _) => Some(e),
                    Value::List(..) => None,
                })
                .collect::<Option<Vec<_>>>()?,
        };
        let ids: Vec<Id> = exprs
            .iter()
            .map(|e| low.lower(e, Scope::Positions).ok())
            .collect::<Option<Vec<_>>>()?;
        let ctx = &*low.ctx;
        let mut env = defaults_env(ctx, p, values);
        if pi.index() < env.len() {
            env[pi.index()] = std::f64::consts::PI;
        }
        Some((Evaluator::new(ctx, &ids).eval(&env), v.span()))
    };
    for (k, link) in kin.links.0.iter().enumerate() {
        let which = format!("link {}", k + 1);
        if let Some((m, span)) = eval(low, &link.mass) {
            let m = m[0];
            if !m.is_finite() {
                // depends on a joint, or not finite: nothing to check at the defaults
                if !m.is_nan() {
                    errs.push(Error::new(
                        span,
                        format!("{which}: the mass is not finite ({m})"),
                    ));
                }
            } else if m < 0.0 {
                errs.push(Error::new(
                    span,
                    format!("{which}: the mass is negative ({m} at the parameter defaults)"),
                ));
            } else if m == 0.0 && link.allow_zero_mass.is_none() {
                errs.push(Error::new(
                    span,
                    format!("{which}: the mass is zero at the parameter defaults; if a massless link is intended, add `allow_zero_mass: true` to it"),
                ));
            }
        }
        if let (Some(v), None) = (&link.inertia, link.allow_inconsistent_inertia) {
            if let Some((i, span)) = eval(low, v) {
                if i.len() == 6 && i.iter().all(|x| x.is_finite()) {
                    let t = [[i[0], i[1], i[2]], [i[1], i[3], i[4]], [i[2], i[4], i[5]]];
                    if let Some(why) = inertia_problem(t) {
                        errs.push(Error::new(span, format!(
                            "{which}: {why} at the parameter defaults; if that is intended, add `allow_inconsistent_inertia: true` to the link"
                        )));
                    }
                } else if i.iter().any(|x| x.is_infinite()) {
                    errs.push(Error::new(
                        span,
                        format!("{which}: the inertia is not finite"),
                    ));
                }
            }
        }
        if let Some(v) = &link.axis {
            if let Some((a, span)) = eval(low, v) {
                if a.len() == 3 && a.iter().all(|x| x.is_finite()) {
                    let norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                    if norm == 0.0 {
                        errs.push(Error::new(span, format!("{which}: the joint axis is zero")));
                    } else if (norm - 1.0).abs() > 1e-9 {
                        errs.push(Error::new(span, format!(
                            "{which}: the joint axis must be a unit vector (its length is {norm}); divide it by its length"
                        )));
                    }
                }
            }
        }
    }
    errs
}

/// Why an inertia tensor (about the centre of mass) is not a rigid body's:
/// not positive semi-definite, or principal moments breaking the triangle
/// inequality I₁ + I₂ ≥ I₃ (both with a 1e-9 relative tolerance).
pub fn inertia_problem(t: [[f64; 3]; 3]) -> Option<String> {
    let mut e = symmetric_eigenvalues_3(t);
    e.sort_by(f64::total_cmp);
    let scale = e[2].abs().max(1e-300);
    if e[0] < -1e-9 * scale {
        Some(format!(
            "the inertia tensor is not positive semi-definite (principal moments {:.4e}, {:.4e}, {:.4e})",
            e[0], e[1], e[2]
        ))
    } else if e[0] + e[1] < e[2] - 1e-9 * scale {
        Some(format!(
            "the inertia tensor breaks the triangle inequality of a rigid body (principal moments {:.4e} + {:.4e} < {:.4e})",
            e[0], e[1], e[2]
        ))
    } else {
        None
    }
}

/// Eigenvalues of a symmetric 3 × 3 matrix by cyclic Jacobi rotations.
fn symmetric_eigenvalues_3(mut a: [[f64; 3]; 3]) -> [f64; 3] {
    for _ in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off <= 1e-300 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() <= 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            let mut b = a;
            for k in 0..3 {
                b[k][p] = c * a[k][p] - s * a[k][q];
                b[k][q] = s * a[k][p] + c * a[k][q];
            }
            let mut d = b;
            for k in 0..3 {
                d[p][k] = c * b[p][k] - s * b[q][k];
                d[q][k] = s * b[p][k] + c * b[q][k];
            }
            a = d;
        }
    }
    [a[0][0], a[1][1], a[2][2]]
}

/// States at which [`mass_not_positive`] evaluates M: q = 0 and 63
/// deterministic states with every joint in [−1.5, 1.5].
const MASS_CHECK_STATES: usize = 64;

/// An error when M(q), at the parameter defaults, is not positive definite
/// (a Cholesky pivot ≤ 1e-12 of the largest diagonal entry, or not finite)
/// at one of [`MASS_CHECK_STATES`] joint states; it names the worst state.
pub(super) fn mass_not_positive(
    ctx: &Ctx,
    mass: &[Vec<Id>],
    q: &[Id],
    p: &[Id],
    values: &[f64],
    joints: &[String],
    span: Span,
) -> Option<Error> {
    let n = q.len();
    let flat: Vec<Id> = mass.iter().flatten().copied().collect();
    let ev = Evaluator::new(ctx, &flat);
    let mut env = defaults_env(ctx, p, values);
    let mut rng = Rng::new(0x005e_ed0f_3a55);
    let mut worst: Option<(f64, Vec<f64>, usize)> = None;
    for k in 0..MASS_CHECK_STATES {
        let qs: Vec<f64> = (0..n)
            .map(|_| if k == 0 { 0.0 } else { rng.uniform(-1.5, 1.5) })
            .collect();
        for (&id, &v) in q.iter().zip(&qs) {
            if let Some(s) = ctx.as_sym(id) {
                env[s.index()] = v;
            }
        }
        let m = ev.eval(&env);
        let scale = (0..n).map(|i| m[i * n + i].abs()).fold(0.0, f64::max);
        // Cholesky; the smallest pivot relative to the scale
        let mut l = vec![0.0; n * n];
        let mut ratio = f64::INFINITY;
        let mut at = 0;
        for j in 0..n {
            let mut d = m[j * n + j];
            for c in 0..j {
                d -= l[j * n + c] * l[j * n + c];
            }
            let r = d / scale;
            if r.is_nan() || r <= 1e-12 || !r.is_finite() {
                ratio = if r.is_nan() { f64::NEG_INFINITY } else { r };
                at = j;
                break;
            }
            if r < ratio {
                ratio = r;
                at = j;
            }
            let d = d.sqrt();
            l[j * n + j] = d;
            for i in j + 1..n {
                let mut v = m[i * n + j];
                for c in 0..j {
                    v -= l[i * n + c] * l[j * n + c];
                }
                l[i * n + j] = v / d;
            }
        }
        // the generated code inverts M: below ~1e-150 its inverse and the
        // products with it overflow (a subnormal mass passes the Cholesky)
        if scale.is_nan() || scale < 1e-150 || !scale.is_finite() {
            ratio = f64::NEG_INFINITY;
        }
        if worst.as_ref().is_none_or(|w| ratio < w.0) {
            worst = Some((ratio, qs, at));
        }
    }
    let (ratio, qs, at) = worst?;
    if ratio > 1e-12 {
        return None;
    }
    let state: Vec<String> = joints
        .iter()
        .zip(&qs)
        .map(|(j, v)| format!("{j} = {v:.3}"))
        .collect();
    let err = Error::new(
        span,
        format!(
            "M(q) is not positive definite at the parameter defaults: at {} {} (a mass matrix must be symmetric positive definite at every state; check the masses, inertias and parameter defaults)",
            state.join(", "),
            if ratio == f64::NEG_INFINITY {
                "it is zero, not finite, or below 1e-150 (too small to invert in f64)".to_string()
            } else {
                format!("its Cholesky pivot {} is {ratio:.3e} times its largest diagonal entry", at + 1)
            }
        ),
    );
    // the failing pivot is a joint's (a body that joint moves, with no mass
    // or inertia about its axis)
    Some(if ratio == f64::NEG_INFINITY {
        err
    } else {
        err.at_joint(at)
    })
}

/// The first of `parts` (a name, its entries, where to point) that is not
/// finite at the parameter defaults at one of as many sampled states as the
/// M check uses (q = 0, q̇ = 0 first, then q and q̇ random in [−1.5, 1.5]): a G with a
/// pole at q = 0 (`1/q1`, `ln(q1)`), a V or kinematics gravity that is NaN at
/// the defaults. Sampling cannot prove an expression finite everywhere
/// (docs/arm-language.md says what the check covers).
pub(super) fn not_finite_at_samples(
    ctx: &Ctx,
    parts: &[(&str, Vec<Id>, Span)],
    q: &[Id],
    dq: &[Id],
    p: &[Id],
    values: &[f64],
    joints: &[String],
) -> Option<Error> {
    let n = q.len();
    let mut env = defaults_env(ctx, p, values);
    let mut rng = Rng::new(0x005e_ed0f_3a55);
    let evs: Vec<Evaluator> = parts
        .iter()
        .map(|(_, ids, _)| Evaluator::new(ctx, ids))
        .collect();
    for k in 0..MASS_CHECK_STATES {
        let qs: Vec<f64> = (0..n)
            .map(|_| if k == 0 { 0.0 } else { rng.uniform(-1.5, 1.5) })
            .collect();
        let vs: Vec<f64> = (0..n)
            .map(|_| if k == 0 { 0.0 } else { rng.uniform(-1.5, 1.5) })
            .collect();
        for ((&id, &v), (&did, &dv)) in q.iter().zip(&qs).zip(dq.iter().zip(&vs)) {
            for (i, x) in [(id, v), (did, dv)] {
                if let Some(s) = ctx.as_sym(i) {
                    env[s.index()] = x;
                }
            }
        }
        for ((name, _, span), ev) in parts.iter().zip(&evs) {
            let vals = ev.eval(&env);
            if let Some(i) = vals.iter().position(|v| !v.is_finite()) {
                let state: Vec<String> = joints
                    .iter()
                    .zip(&qs)
                    .map(|(j, v)| format!("{j} = {v:.3}"))
                    .collect();
                let which = if vals.len() > 1 {
                    format!("{name}[{i}]")
                } else {
                    name.to_string()
                };
                return Some(Error::new(
                    *span,
                    format!(
                        "{which} is not finite ({}) at the parameter defaults at {}{}; the generated code would compute it there",
                        vals[i],
                        state.join(", "),
                        if *name == "coriolis" { " (and the sampled velocities)" } else { "" }
                    ),
                ));
            }
        }
    }
    None
}

/// Whether two expressions agree at a few deterministic points (relative 1e-12).
pub(super) fn numerically_equal(ctx: &Ctx, a: Id, b: Id) -> bool {
    let ev = Evaluator::new(ctx, &[a, b]);
    let mut rng = Rng::new(7);
    (0..8).all(|_| {
        let env: Vec<f64> = (0..ctx.symbol_count())
            .map(|_| rng.uniform(0.3, 1.7))
            .collect();
        let v = ev.eval(&env);
        (v[0] - v[1]).abs() <= 1e-12 * (1.0 + v[0].abs().max(v[1].abs()))
    })
}

/// Why a weight entry is unusable: not finite, or subnormal (below
/// 2.2e-308, where precision is lost and R⁻¹ overflows), or beyond 1e150
/// (where the Riccati products overflow).
fn abnormal(x: f64) -> Option<&'static str> {
    if !x.is_finite() {
        Some("not finite")
    } else if x != 0.0 && x.abs() < f64::MIN_POSITIVE {
        Some("subnormal (below 2.2e-308); weights must be normal numbers")
    } else if x.abs() > 1e150 {
        Some("beyond 1e150, where the Riccati products overflow")
    } else {
        None
    }
}

pub(super) fn weight(
    low: &mut Lowerer<'_>,
    v: &Value,
    len: usize,
    what: &str,
    unit: &str,
    strict: bool,
) -> Result<Weight, Error> {
    let full = matches!(v, Value::List(items, _) if items.first().is_some_and(|i| matches!(i, Value::List(..))));
    if !full {
        let items = vector(v, len, what, unit)?;
        let mut out = Vec::with_capacity(len);
        for (e, _) in items {
            let x = low.constant(e)?;
            if let Some(why) = abnormal(x) {
                return Err(Error::new(e.span(), format!("{what} entry {x:e} is {why}")));
            }
            if strict && x <= 0.0 {
                return Err(Error::new(
                    e.span(),
                    format!("{what} entries must be > 0 (R must be positive definite), found {x}"),
                ));
            }
            if !strict && x < 0.0 {
                return Err(Error::new(
                    e.span(),
                    format!(
                        "{what} entries must be ≥ 0 (Q must be positive semidefinite), found {x}"
                    ),
                ));
            }
            out.push(x);
        }
        return Ok(Weight::Diag(out));
    }
    let rows = matrix(v, len, what, unit)?;
    let mut m = vec![vec![0.0; len]; len];
    for (i, row) in rows.iter().enumerate() {
        for (j, (e, _)) in row.iter().enumerate() {
            m[i][j] = low.constant(e)?;
            if let Some(why) = abnormal(m[i][j]) {
                return Err(Error::new(
                    e.span(),
                    format!("{what} entry {:e} is {why}", m[i][j]),
                ));
            }
        }
    }
    for i in 0..len {
        for j in 0..i {
            if m[i][j] != m[j][i] {
                return Err(Error::new(
                    rows[i][j].0.span(),
                    format!(
                        "{what} must be symmetric: [{i}][{j}] = {} but [{j}][{i}] = {}",
                        m[i][j], m[j][i]
                    ),
                ));
            }
        }
    }
    // Cholesky: R must be positive definite, Q positive semidefinite (with a
    // relative jitter that accepts exact zeros and exact singular blocks).
    let scale = (0..len)
        .map(|i| m[i][i].abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    let jitter = if strict { 0.0 } else { 1e-12 * scale };
    let mut l = vec![vec![0.0; len]; len];
    for j in 0..len {
        let d = m[j][j] + jitter - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        if d <= 0.0 || !d.is_finite() {
            let kind = if strict {
                "positive definite"
            } else {
                "positive semidefinite"
            };
            return Err(Error::new(
                rows[j][j].0.span(),
                format!("{what} must be {kind}; it fails at row {j}"),
            ));
        }
        l[j][j] = d.sqrt();
        for i in j + 1..len {
            l[i][j] = (m[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>()) / l[j][j];
        }
    }
    Ok(Weight::Full(m))
}
