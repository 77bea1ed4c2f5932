//! Validation of a parsed arm definition and its lowering to symbolic M, C, G.
//!
//! Symbols are registered in a fixed order: joints `q`, velocities `dq`, then
//! parameters, so that an evaluation environment is `[q.., dq.., params..]`.

use std::collections::HashMap;

use proc_macro2::{Ident, Span};

use crate::error::{Error, Errors};
use crate::expr::{Ctx, Evaluator, Id, Sym};
use crate::kinematics::{self, KinDef, Lower};
use crate::parse::{ArmDef, Expr, Value};
use crate::rational::Rational;
use crate::rng::Rng;
use crate::simplify::{cheaper_form, simplify};

/// Largest expansion (in monomials per entry) that [`cheaper_form`] tries
/// for M, C and G: enough for the Panda's M (its entries need up to ≈ 3000
/// before they collapse), measured against the generation time.
pub const FACTOR_BUDGET: usize = 3000;

/// Default `split_above`: the size (in operations) beyond which a
/// matrix-valued Jacobian is emitted as per-column helpers. One function of
/// that size compiles in about a second at opt-level 3 here; the planar
/// 7-link arm's 57k-operation `riccati_jacobian_x` took 27 s as one function.
pub const SPLIT_ABOVE: usize = 10_000;

/// A diagonal or full weight matrix (Q or R), as numbers.
#[derive(Clone, Debug, PartialEq)]
pub enum Weight {
    /// `diag(w)`
    Diag(Vec<f64>),
    /// a full symmetric matrix, row-major
    Full(Vec<Vec<f64>>),
}

impl Weight {
    /// The weight as a dense matrix.
    pub fn dense(&self) -> Vec<Vec<f64>> {
        match self {
            Weight::Diag(d) => (0..d.len())
                .map(|i| {
                    (0..d.len())
                        .map(|j| if i == j { d[i] } else { 0.0 })
                        .collect()
                })
                .collect(),
            Weight::Full(m) => m.clone(),
        }
    }
}

/// The source text of each model entry, as written (for exports and reports).
#[derive(Clone, Debug, Default)]
pub struct SourceText {
    /// `mass[i][j]` as written.
    pub mass: Vec<Vec<String>>,
    /// `coriolis[i][j]` as written, if given.
    pub coriolis: Option<Vec<Vec<String>>>,
    /// `gravity[i]` as written, if given.
    pub gravity: Option<Vec<String>>,
    /// `potential` as written, if given.
    pub potential: Option<String>,
    /// The `kinematics` block as written, if given.
    pub kinematics: Option<KinSource>,
}

/// A `kinematics` block's entries as written.
#[derive(Clone, Debug, Default)]
pub struct KinSource {
    /// `gravity` entries.
    pub gravity: Vec<String>,
    /// `dh_standard`, `dh_modified` or `urdf`.
    pub convention: String,
    /// One per link.
    pub links: Vec<LinkSource>,
}

/// One link's entries as written (lists are flattened; absent ones empty).
#[derive(Clone, Debug, Default)]
pub struct LinkSource {
    /// `revolute` or `prismatic`.
    pub joint: String,
    /// `[a, alpha, d, theta]`
    pub dh: Vec<String>,
    /// `xyz`
    pub xyz: Vec<String>,
    /// `rpy`
    pub rpy: Vec<String>,
    /// `axis`
    pub axis: Vec<String>,
    /// `mass`
    pub mass: String,
    /// `com` (`["0", "0", "0"]` when left out)
    pub com: Vec<String>,
    /// `[ixx, ixy, ixz, iyy, iyz, izz]` (zeros when left out)
    pub inertia: Vec<String>,
}

fn texts(v: &Option<Value>, default: &[&str]) -> Vec<String> {
    match v {
        Some(Value::List(items, _)) => items
            .iter()
            .map(|it| match it {
                Value::Expr(_, t) => t.clone(),
                Value::List(..) => String::from("?"),
            })
            .collect(),
        Some(Value::Expr(_, t)) => vec![t.clone()],
        None => default.iter().map(|s| s.to_string()).collect(),
    }
}

fn kinematics_source(k: &KinDef) -> KinSource {
    KinSource {
        gravity: texts(&Some(k.gravity.clone()), &[]),
        convention: k.convention.0.name().to_string(),
        links: k
            .links
            .0
            .iter()
            .map(|l| LinkSource {
                joint: match l.joint.0 {
                    kinematics::JointType::Revolute => "revolute".into(),
                    kinematics::JointType::Prismatic => "prismatic".into(),
                },
                dh: texts(&l.dh, &[]),
                xyz: texts(&l.xyz, &["0", "0", "0"]),
                rpy: texts(&l.rpy, &["0", "0", "0"]),
                axis: texts(&l.axis, &[]),
                mass: texts(&Some(l.mass.clone()), &[]).concat(),
                com: texts(&l.com, &["0", "0", "0"]),
                inertia: texts(&l.inertia, &["0"; 6]),
            })
            .collect(),
    }
}

/// A validated arm: symbolic M(q), C(q, q̇), G(q) and numeric defaults.
pub struct Model {
    /// Module name.
    pub name: String,
    /// Doc comment lines.
    pub docs: Vec<String>,
    /// Joint names, in order.
    pub joints: Vec<String>,
    /// Parameters and their default values, in order.
    pub params: Vec<(String, f64)>,
    /// Default Q.
    pub q_weight: Weight,
    /// Default R.
    pub r_weight: Weight,
    /// The expression arena holding everything below.
    pub ctx: Ctx,
    /// Joint symbols.
    pub q: Vec<Id>,
    /// Velocity symbols.
    pub dq: Vec<Id>,
    /// Parameter symbols.
    pub p: Vec<Id>,
    /// M(q), symmetric.
    pub mass: Vec<Vec<Id>>,
    /// C(q, q̇).
    pub coriolis: Vec<Vec<Id>>,
    /// G(q).
    pub gravity: Vec<Id>,
    /// V(q) when given.
    pub potential: Option<Id>,
    /// Whether C was derived by Christoffel symbols.
    pub coriolis_derived: bool,
    /// Entries as written.
    pub source: SourceText,
    /// Whether the Jacobian functions are emitted (`jacobians:` field).
    pub jacobians: bool,
    /// Matrix-valued Jacobians above this many operations are emitted split
    /// by columns (`split_above:` field, default [`SPLIT_ABOVE`]).
    pub split_above: usize,
    /// Elementary functions as `libm::f(x)` calls (`math: libm`) instead of
    /// `x.f()` methods of std.
    pub libm: bool,
    /// The arm block (for errors found after validation).
    pub span: Span,
    /// The joints' external names (`joint_names:`), or the joint identifiers.
    pub joint_names: Vec<String>,
}

impl Model {
    /// Degrees of freedom.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }
}

const RUST_KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub",
    "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true", "type",
    "unsafe", "use", "where", "while", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen",
];

/// Most joints an arm may have.
pub const MAX_DOF: usize = 24;

/// Most joints an arm may have with `jacobians: true` (measured: 12 joints
/// with a diagonal M generate in 3.3 s to a 2.1 MB file, growing as ≈ n^5.8).
pub const MAX_DOF_WITH_JACOBIANS: usize = 12;

/// Longest arm name: the module is written to `<name>.rs`, and file systems
/// limit a file name to 255 bytes.
const MAX_NAME: usize = 100;

/// Names the generated code uses itself.
const RESERVED: &[&str] = &[
    "p", "q", "dq", "x", "x_ref", "s", "u", "v", "w", "q_weight", "r_weight", "core", "std", "DOF",
    "STATE", "RICCATI", "Params", "libm",
];

fn reserved_reason(name: &str) -> Option<String> {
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
fn defaults_env(ctx: &Ctx, p: &[Id], values: &[f64]) -> Vec<f64> {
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
fn check_links(
    low: &mut Lowerer<'_>,
    kin: &kinematics::parse::KinDef,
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
fn mass_not_positive(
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
        if scale.is_nan() || scale <= 0.0 || !scale.is_finite() {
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
    Some(Error::new(
        span,
        format!(
            "M(q) is not positive definite at the parameter defaults: at {} {} (a mass matrix must be symmetric positive definite at every state; check the masses, inertias and parameter defaults)",
            state.join(", "),
            if ratio == f64::NEG_INFINITY {
                "it is zero or not finite".to_string()
            } else {
                format!("its Cholesky pivot {} is {ratio:.3e} times its largest diagonal entry", at + 1)
            }
        ),
    ))
}

/// Whether two expressions agree at a few deterministic points (relative 1e-12).
fn numerically_equal(ctx: &Ctx, a: Id, b: Id) -> bool {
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

/// The value of a numbers-only expression holding a [`Expr::Float`]
/// (evaluated in `f64`; `None` when it has no floats or names anything).
fn float_value(e: &Expr) -> Option<f64> {
    fn has_float(e: &Expr) -> bool {
        match e {
            Expr::Float(..) => true,
            Expr::Num(..) | Expr::Ident(_) => false,
            Expr::Neg(a, _) | Expr::Pow(a, _, _) | Expr::Call(_, a, _) => has_float(a),
            Expr::Bin(_, a, b, _) => has_float(a) || has_float(b),
        }
    }
    fn eval(e: &Expr) -> Option<f64> {
        Some(match e {
            Expr::Float(v, ..) => *v,
            Expr::Num(r, _) => r.to_f64(),
            Expr::Ident(_) => return None,
            Expr::Neg(a, _) => -eval(a)?,
            Expr::Pow(a, k, _) => eval(a)?.powi(*k),
            Expr::Call(f, a, _) => f.apply(eval(a)?),
            Expr::Bin(op, a, b, _) => {
                let (a, b) = (eval(a)?, eval(b)?);
                match op {
                    '+' => a + b,
                    '-' => a - b,
                    '*' => a * b,
                    _ => a / b,
                }
            }
        })
    }
    if has_float(e) {
        eval(e)
    } else {
        None
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Scope {
    /// Joints and parameters (M, G, V).
    Positions,
    /// Joints, velocities and parameters (C).
    States,
    /// Numbers only (parameter values, weights).
    Constants,
}

struct Lowerer<'a> {
    ctx: &'a mut Ctx,
    joints: &'a [String],
    velocities: &'a [String],
    params: &'a [String],
    /// The symbol `pi` resolves to (kinematics blocks only).
    pi: Option<Id>,
}

struct KinLowerer<'a, 'b> {
    low: &'b mut Lowerer<'a>,
    pi: Sym,
    joints: Vec<Id>,
}

impl Lower for KinLowerer<'_, '_> {
    fn ctx(&mut self) -> &mut Ctx {
        self.low.ctx
    }
    fn lower(&mut self, e: &Expr) -> Result<Id, Error> {
        self.low.lower(e, Scope::Positions)
    }
    fn pi(&self) -> Sym {
        self.pi
    }
    fn joints(&self) -> Vec<Id> {
        self.joints.clone()
    }
}

impl Lowerer<'_> {
    fn lower(&mut self, e: &Expr, scope: Scope) -> Result<Id, Error> {
        let id = self.lower_rec(e, scope)?;
        if let Some(f) = self.ctx.take_fault() {
            return Err(Error::new(e.span(), f));
        }
        Ok(id)
    }

    fn lower_rec(&mut self, e: &Expr, scope: Scope) -> Result<Id, Error> {
        Ok(match e {
            Expr::Num(r, _) => self.ctx.num(*r),
            Expr::Float(_, text, span) => {
                return Err(Error::new(
                    *span,
                    format!("`{text}` has more digits than exact arithmetic holds; write it as a parameter (`params: {{ name: {text} }}`) and use the name here"),
                ))
            }
            Expr::Ident(id) => {
                let name = id.to_string();
                let is_joint = self.joints.contains(&name);
                let is_vel = self.velocities.contains(&name);
                let is_param = self.params.contains(&name);
                if let (Some(pi), "pi", false) = (self.pi, name.as_str(), is_param || is_joint) {
                    return Ok(pi);
                }
                match scope {
                    Scope::Constants if is_joint || is_vel || is_param => {
                        return Err(Error::new(
                            id.span(),
                            format!("expected a number, found `{name}`"),
                        ));
                    }
                    Scope::Positions if is_vel => {
                        return Err(Error::new(
                            id.span(),
                            format!("`{name}` is a velocity; this entry may depend on joints and parameters only"),
                        ));
                    }
                    _ if is_joint || is_vel || is_param => self.ctx.named(&name),
                    Scope::Constants => {
                        return Err(Error::new(
                            id.span(),
                            format!("expected a number, found `{name}`"),
                        ));
                    }
                    _ => {
                        let vel = if scope == Scope::States {
                            format!(", a velocity ({})", self.velocities.join(", "))
                        } else {
                            String::new()
                        };
                        let params = if self.params.is_empty() {
                            "no parameters are declared".to_string()
                        } else {
                            format!("a parameter ({})", self.params.join(", "))
                        };
                        return Err(Error::new(
                            id.span(),
                            format!(
                                "unknown identifier `{name}`; expected a joint ({}){vel} or {params}",
                                self.joints.join(", ")
                            ),
                        ));
                    }
                }
            }
            Expr::Neg(a, _) => {
                let a = self.lower_rec(a, scope)?;
                self.ctx.neg(a)
            }
            Expr::Bin(op, a, b, _) => {
                let a = self.lower_rec(a, scope)?;
                let b = self.lower_rec(b, scope)?;
                match op {
                    '+' => self.ctx.add2(a, b),
                    '-' => self.ctx.sub(a, b),
                    '*' => self.ctx.mul2(a, b),
                    _ => {
                        if self.ctx.is_zero(b) {
                            return Err(Error::new(e.span(), "division by zero"));
                        }
                        self.ctx.div(a, b)
                    }
                }
            }
            Expr::Pow(a, k, _) => {
                let a = self.lower_rec(a, scope)?;
                if *k < 0 && self.ctx.is_zero(a) {
                    return Err(Error::new(e.span(), "zero raised to a negative power"));
                }
                self.ctx.pow(a, *k)
            }
            Expr::Call(f, a, _) => {
                let a = self.lower_rec(a, scope)?;
                self.ctx.func(*f, a)
            }
        })
    }

    fn constant(&mut self, e: &Expr) -> Result<f64, Error> {
        if let Some(v) = float_value(e) {
            return Ok(v);
        }
        let id = self.lower(e, Scope::Constants)?;
        let v = self.ctx.eval(id, &[]);
        if !v.is_finite() {
            return Err(Error::new(e.span(), "this value is not a finite number"));
        }
        Ok(v)
    }
}

/// A list of expressions of a given length, or an error at the list.
fn vector<'a>(
    v: &'a Value,
    len: usize,
    what: &str,
    unit: &str,
) -> Result<Vec<(&'a Expr, &'a str)>, Error> {
    match v {
        Value::List(items, span) => {
            if items.len() != len {
                return Err(Error::new(
                    *span,
                    format!(
                        "{what} must have {len} entries ({unit}), found {}",
                        items.len()
                    ),
                ));
            }
            items
                .iter()
                .map(|it| match it {
                    Value::Expr(e, text) => Ok((e, text.as_str())),
                    Value::List(_, s) => Err(Error::new(
                        *s,
                        format!("expected a scalar entry of {what}, found a list"),
                    )),
                })
                .collect()
        }
        Value::Expr(e, _) => Err(Error::new(
            e.span(),
            format!("{what} must be a list `[..]` of {len} entries"),
        )),
    }
}

/// A `len × len` matrix of expressions, or an error at the offending row.
fn matrix<'a>(
    v: &'a Value,
    len: usize,
    what: &str,
    unit: &str,
) -> Result<Vec<Vec<(&'a Expr, &'a str)>>, Error> {
    match v {
        Value::List(rows, span) => {
            if rows.len() != len {
                return Err(Error::new(
                    *span,
                    format!(
                        "{what} must be {len}×{len} ({unit}), found {} rows",
                        rows.len()
                    ),
                ));
            }
            rows.iter()
                .enumerate()
                .map(|(i, r)| match r {
                    Value::List(items, rspan) if items.len() != len => Err(Error::new(
                        *rspan,
                        format!(
                            "row {i} of {what} must have {len} entries ({unit}), found {}",
                            items.len()
                        ),
                    )),
                    Value::List(..) => vector(r, len, what, unit),
                    Value::Expr(e, _) => Err(Error::new(
                        e.span(),
                        format!("{what} must be a nested list `[[..], ..]` of {len} rows"),
                    )),
                })
                .collect()
        }
        Value::Expr(e, _) => Err(Error::new(
            e.span(),
            format!("{what} must be a nested list `[[..], ..]`"),
        )),
    }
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

fn weight(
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

/// Validates a parsed definition and builds its symbolic model.
pub fn build_model(def: &ArmDef) -> Result<Model, Errors> {
    let mut errs = Errors::default();
    let name = def.name.value.to_string();
    if let Some(r) = reserved_reason(&name) {
        errs.push(Error::new(
            def.name.value.span(),
            format!("invalid arm name: {r}"),
        ));
    } else if name.len() > MAX_NAME {
        errs.push(Error::new(
            def.name.value.span(),
            format!(
                "invalid arm name: {} characters, at most {MAX_NAME} (it is also the generated file's name)",
                name.len()
            ),
        ));
    }
    let (joint_ids, joints_span) = &def.joints.value;
    if joint_ids.is_empty() {
        errs.push(Error::new(
            *joints_span,
            "the joint list is empty; an arm needs at least one joint",
        ));
    }
    let mut joints: Vec<String> = Vec::new();
    for j in joint_ids {
        let n = j.to_string();
        if joints.contains(&n) {
            errs.push(Error::new(j.span(), format!("joint `{n}` is named twice")));
        } else if let Some(r) = reserved_reason(&n) {
            errs.push(Error::new(j.span(), format!("invalid joint name: {r}")));
        }
        joints.push(n);
    }
    let velocities: Vec<String> = joints.iter().map(|j| format!("d{j}")).collect();
    for (j, id) in joint_ids.iter().enumerate() {
        let n = id.to_string();
        if let Some(k) = velocities.iter().position(|v| *v == n) {
            errs.push(Error::new(
                id.span(),
                format!(
                    "joint `{n}` clashes with the velocity of joint `{}`",
                    joints[k]
                ),
            ));
        }
        let _ = j;
    }
    let param_defs: Vec<(Ident, Expr)> = def
        .params
        .as_ref()
        .map(|p| p.value.clone())
        .unwrap_or_default();
    let mut params: Vec<String> = Vec::new();
    for (id, _) in &param_defs {
        let n = id.to_string();
        if params.contains(&n) {
            errs.push(Error::new(
                id.span(),
                format!("parameter `{n}` is declared twice"),
            ));
        } else if joints.contains(&n) {
            errs.push(Error::new(
                id.span(),
                format!("parameter `{n}` shadows the joint `{n}`"),
            ));
        } else if let Some(k) = velocities.iter().position(|v| *v == n) {
            errs.push(Error::new(
                id.span(),
                format!(
                    "parameter `{n}` shadows the velocity of joint `{}`",
                    joints[k]
                ),
            ));
        } else if let Some(r) = reserved_reason(&n) {
            errs.push(Error::new(
                id.span(),
                format!("invalid parameter name: {r}"),
            ));
        }
        params.push(n);
    }
    if !errs.is_empty() {
        return Err(errs);
    }
    let n = joints.len();
    // Sizes beyond which generation would run for minutes and emit tens of
    // megabytes: refused with the stage and the way out, not started.
    let nr = 2 * n * (2 * n + 1) / 2;
    if n > MAX_DOF {
        return Err(Errors::one(Error::new(
            def.joints.value.1,
            format!(
                "{n} joints: at most {MAX_DOF} are supported (the Riccati equation of {n} joints has {nr} entries)"
            ),
        )));
    }
    let jacobians = def.jacobians.as_ref().is_none_or(|f| f.value);
    if jacobians && n > MAX_DOF_WITH_JACOBIANS {
        let span = def
            .jacobians
            .as_ref()
            .map_or(def.name.value.span(), |f| f.key.span());
        return Err(Errors::one(Error::new(
            span,
            format!(
                "{n} joints with the Jacobian functions: ∂Ṡ/∂s alone would be a {nr} × {nr} matrix; above {MAX_DOF_WITH_JACOBIANS} joints set `jacobians: false` (the tracker and the sdre and pid controllers need no Jacobians)"
            ),
        )));
    }
    crate::progress::stage(&name, "M, C and G (derivation and simplification)");
    let mut ctx = Ctx::new();
    let q: Vec<Id> = joints.iter().map(|j| ctx.named(j)).collect();
    let dq: Vec<Id> = velocities.iter().map(|v| ctx.named(v)).collect();
    let p: Vec<Id> = params.iter().map(|v| ctx.named(v)).collect();
    let mut low = Lowerer {
        ctx: &mut ctx,
        joints: &joints,
        velocities: &velocities,
        params: &params,
        pi: None,
    };

    let mut param_values = Vec::new();
    for (id, e) in &param_defs {
        match low.constant(e) {
            Ok(v) => param_values.push((id.to_string(), v)),
            Err(e) => errs.push(e),
        }
    }
    // the parameter defaults, in the order of `p`, for the numerical checks
    let defaults: Vec<f64> = param_values.iter().map(|(_, v)| *v).collect();

    let joint_unit = format!("one per joint of [{}]", joints.join(", "));
    let state_unit = format!(
        "one per state of [{}, {}]",
        joints.join(", "),
        velocities.join(", ")
    );
    let mut source = SourceText::default();

    // M(q)
    let mut mass = Vec::new();
    let mut potential = None;
    if let Some(kin) = &def.kinematics {
        let pi_sym = low.ctx.symbol("π");
        low.pi = Some(low.ctx.var(pi_sym));
        let mut kl = KinLowerer {
            joints: q.clone(),
            low: &mut low,
            pi: pi_sym,
        };
        match kinematics::derive(&mut kl, &kin.value) {
            Ok(d) => {
                mass = d.mass;
                potential = Some(d.potential);
                source.kinematics = Some(kinematics_source(&kin.value));
                for e in check_links(&mut low, &kin.value, &p, &defaults, pi_sym) {
                    errs.push(e);
                }
            }
            Err(e) => errs.extend(e),
        }
        low.pi = None;
    }
    if let Some(def_mass) = &def.mass {
        match matrix(&def_mass.value, n, "mass", &joint_unit) {
            Ok(rows) => {
                source.mass = rows
                    .iter()
                    .map(|r| r.iter().map(|(_, t)| t.to_string()).collect())
                    .collect();
                let mut ok = true;
                for row in &rows {
                    let mut out = Vec::new();
                    for (e, _) in row {
                        match low.lower(e, Scope::Positions) {
                            Ok(id) => out.push(id),
                            Err(er) => {
                                errs.push(er);
                                ok = false;
                            }
                        }
                    }
                    mass.push(out);
                }
                if ok {
                    for i in 0..n {
                        for j in 0..i {
                            let (a, b) = (mass[i][j], mass[j][i]);
                            if a != b && !numerically_equal(low.ctx, a, b) {
                                errs.push(Error::new(
                                rows[i][j].0.span(),
                                format!(
                                    "mass is not symmetric: mass[{i}][{j}] = {} but mass[{j}][{i}] = {}",
                                    low.ctx.display(a),
                                    low.ctx.display(b)
                                ),
                            ));
                            }
                            mass[i][j] = b;
                        }
                    }
                }
            }
            Err(e) => errs.push(e),
        }
    }

    // M must be symmetric positive definite where the controller will run:
    // checked numerically at the parameter defaults over a deterministic
    // sample of joint states (a singular or indefinite M would be inverted
    // by the generated code as if it were not).
    if errs.is_empty() && mass.len() == n && mass.iter().all(|r| r.len() == n) {
        let span = def
            .mass
            .as_ref()
            .map(|f| f.key.span())
            .or_else(|| def.kinematics.as_ref().map(|f| f.key.span()))
            .unwrap_or(def.span);
        if let Some(e) = mass_not_positive(low.ctx, &mass, &q, &p, &defaults, &joints, span) {
            errs.push(e);
        }
    }

    // C(q, dq)
    let mut coriolis = Vec::new();
    if let Some(c) = &def.coriolis {
        match matrix(&c.value, n, "coriolis", &joint_unit) {
            Ok(rows) => {
                source.coriolis = Some(
                    rows.iter()
                        .map(|r| r.iter().map(|(_, t)| t.to_string()).collect())
                        .collect(),
                );
                for row in &rows {
                    let mut out = Vec::new();
                    for (e, _) in row {
                        match low.lower(e, Scope::States) {
                            Ok(id) => out.push(id),
                            Err(er) => errs.push(er),
                        }
                    }
                    coriolis.push(out);
                }
            }
            Err(e) => errs.push(e),
        }
    }

    // G(q) or V(q)
    let mut gravity = Vec::new();
    if let Some(g) = &def.gravity {
        match vector(&g.value, n, "gravity", &joint_unit) {
            Ok(items) => {
                source.gravity = Some(items.iter().map(|(_, t)| t.to_string()).collect());
                for (e, _) in items {
                    match low.lower(e, Scope::Positions) {
                        Ok(id) => gravity.push(id),
                        Err(er) => errs.push(er),
                    }
                }
            }
            Err(e) => errs.push(e),
        }
    } else if let Some(v) = &def.potential {
        source.potential = Some(v.value.1.clone());
        match low.lower(&v.value.0, Scope::Positions) {
            Ok(id) => potential = Some(id),
            Err(er) => errs.push(er),
        }
    }

    let q_weight = weight(
        &mut low,
        &def.q_weight.value,
        2 * n,
        "q_weight",
        &state_unit,
        false,
    );
    let r_weight = weight(
        &mut low,
        &def.r_weight.value,
        n,
        "r_weight",
        &joint_unit,
        true,
    );
    let (q_weight, r_weight) = match (q_weight, r_weight) {
        (Ok(a), Ok(b)) => (a, b),
        (a, b) => {
            errs.extend(Errors(a.err().into_iter().chain(b.err()).collect()));
            return Err(errs);
        }
    };
    if !errs.is_empty() {
        return Err(errs);
    }

    // M (and below C and G) in the cheapest of their written, expanded-and-
    // factored forms (by operation count; see `simplify::cheaper_form`).
    cheaper_matrix(&mut ctx, &mut mass, &p);
    let coriolis_derived = def.coriolis.is_none();
    if coriolis_derived {
        coriolis = christoffel(&mut ctx, &mass, &q, &dq, &p);
    }
    if let Some(v) = potential {
        let syms: Vec<_> = joints
            .iter()
            .map(|j| ctx.lookup_symbol(j).expect("joint symbol"))
            .collect();
        gravity = syms.iter().map(|s| ctx.diff(v, *s)).collect();
    }
    if def.kinematics.is_some() {
        // G is expanded (cos² → 1 − sin²) where that stays small. C is left as
        // the Christoffel sums of the (already expanded) ∂M/∂q: expanding it
        // as well multiplies its size (Panda: 14k → 90k operations).
        for g in gravity.iter_mut() {
            *g = simplify(&mut ctx, *g, kinematics::TERM_BUDGET);
        }
    }
    gravity = cheaper_form(&mut ctx, &gravity, FACTOR_BUDGET, &p);
    if let Some(f) = ctx.take_fault() {
        return Err(Errors::one(Error::new(def.span, f)));
    }
    let joint_names: Vec<String> = match &def.joint_names {
        Some(f) => {
            if f.value.len() != joints.len() {
                return Err(Errors::one(Error::new(
                    f.key.span(),
                    format!(
                        "joint_names has {} names for {} joints",
                        f.value.len(),
                        joints.len()
                    ),
                )));
            }
            for (n, span) in &f.value {
                if n.is_empty() || n.len() > 128 || n.chars().any(char::is_control) {
                    return Err(Errors::one(Error::new(
                        *span,
                        "a joint name must be 1 to 128 characters without control characters",
                    )));
                }
            }
            f.value.iter().map(|(n, _)| n.clone()).collect()
        }
        None => joints.clone(),
    };
    Ok(Model {
        name,
        docs: def.docs.clone(),
        joints,
        params: param_values,
        q_weight,
        r_weight,
        ctx,
        q,
        dq,
        p,
        mass,
        coriolis,
        gravity,
        potential,
        coriolis_derived,
        source,
        jacobians,
        split_above: def.split_above.as_ref().map_or(SPLIT_ABOVE, |f| f.value),
        libm: def.math.as_ref().is_some_and(|f| f.value),
        span: def.name.value.span(),
        joint_names,
    })
}

/// `m` entry by entry replaced by [`cheaper_form`] of all its entries.
fn cheaper_matrix(ctx: &mut Ctx, m: &mut [Vec<Id>], params: &[Id]) {
    let flat: Vec<Id> = m.iter().flatten().copied().collect();
    let mut best = cheaper_form(ctx, &flat, FACTOR_BUDGET, params).into_iter();
    for e in m.iter_mut().flatten() {
        *e = best.next().expect("one form per entry");
    }
}

/// C from M by the Christoffel symbols of the first kind:
/// C_kj = Σᵢ ½(∂M_kj/∂qᵢ + ∂M_ki/∂q_j − ∂M_ij/∂q_k) q̇ᵢ, for which Ṁ − 2C is skew.
pub fn christoffel(
    ctx: &mut Ctx,
    mass: &[Vec<Id>],
    q: &[Id],
    dq: &[Id],
    params: &[Id],
) -> Vec<Vec<Id>> {
    let n = q.len();
    let syms: Vec<_> = q
        .iter()
        .map(|&id| ctx.as_sym(id).expect("joints are symbols"))
        .collect();
    // dm[i][j][k] = ∂M_ij/∂q_k
    let mut dm: HashMap<(usize, usize, usize), Id> = HashMap::new();
    for i in 0..n {
        for j in 0..n {
            for (k, s) in syms.iter().enumerate() {
                let d = ctx.diff(mass[i][j], *s);
                dm.insert((i, j, k), d);
            }
        }
    }
    let half = Rational::new(1, 2).expect("1/2");
    let mut c = vec![vec![ctx.int(0); n]; n];
    for k in 0..n {
        for j in 0..n {
            let mut terms = Vec::new();
            for i in 0..n {
                let sum = ctx.add(&[dm[&(k, j, i)], dm[&(k, i, j)]]);
                let gamma = ctx.sub(sum, dm[&(i, j, k)]);
                if ctx.is_zero(gamma) {
                    continue;
                }
                let g = ctx.scale(gamma, half);
                terms.push(ctx.mul2(g, dq[i]));
            }
            c[k][j] = ctx.add(&terms);
        }
    }
    cheaper_matrix(ctx, &mut c, params);
    let _ = Span::call_site();
    c
}
