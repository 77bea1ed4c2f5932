//! `model`: a parsed arm definition validated and lowered onto the
//! expression DAG exactly as written.
//!
//! **Invariant:** nothing here rewrites the model. M is the written matrix
//! (or the one derived from a `kinematics` block), C and G are the written
//! ones or absent, V is the written (or derived) potential; Christoffel
//! symbols, ∂V/∂q and the choice of cheaper forms are [`crate::opt`]'s.
//! Everything a user can get wrong is refused here, at its token: names,
//! sizes, shapes, symmetry, weights, and the physics (positive link masses,
//! rigid-body inertias, M ≻ 0 at the defaults).
//!
//! Symbols are registered in a fixed order: joints `q`, velocities `dq`, then
//! parameters, so that an evaluation environment is `[q.., dq.., params..]`.

mod checks;
pub mod kinematics;

use proc_macro2::Span;

use crate::error::{Error, Errors};
use crate::expr::{Ctx, Id, Sym};
use crate::resolve::{self, ArmNames, Scope};
pub use crate::syntax::Scalar;
use crate::syntax::{ArmDef, Expr, Field, KinDef, Value};
use checks::{
    check_links, mass_not_positive, not_finite_at_samples, numerically_equal, reserved_reason,
    weight,
};
pub use checks::{inertia_problem, reserved_reason as name_problem, RESERVED};
use kinematics::Lower;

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
    /// Where entry (i, j) of the matrix is read from in the weight's field
    /// of `Params`: `[i]` of a diagonal one (`None` off the diagonal, a
    /// structural zero), `[min(i, j)][max(i, j)]` of a full one (its upper
    /// triangle). The one addressing of a weight: the equations' symbols,
    /// the emitted reads and `weight_matrices` all come from it.
    pub fn field_index(&self, i: usize, j: usize) -> Option<Vec<usize>> {
        match self {
            Weight::Diag(_) => (i == j).then(|| vec![i]),
            Weight::Full(_) => Some(vec![i.min(j), i.max(j)]),
        }
    }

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
    /// `armature` (`"0"` when left out)
    pub armature: String,
    /// `damping` (`"0"` when left out)
    pub damping: String,
    /// `friction` (`"0"` when left out)
    pub friction: String,
    /// `friction_width` (the default when left out)
    pub friction_width: String,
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
                    crate::syntax::JointType::Revolute => "revolute".into(),
                    crate::syntax::JointType::Prismatic => "prismatic".into(),
                },
                dh: texts(&l.dh, &[]),
                xyz: texts(&l.xyz, &["0", "0", "0"]),
                rpy: texts(&l.rpy, &["0", "0", "0"]),
                axis: texts(&l.axis, &[]),
                mass: texts(&Some(l.mass.clone()), &[]).concat(),
                com: texts(&l.com, &["0", "0", "0"]),
                inertia: texts(&l.inertia, &["0"; 6]),
                armature: texts(&l.armature, &["0"]).concat(),
                damping: texts(&l.damping, &["0"]).concat(),
                friction: texts(&l.friction, &["0"]).concat(),
                friction_width: texts(
                    &l.friction_width,
                    &[crate::syntax::kinematics::DEFAULT_FRICTION_WIDTH],
                )
                .concat(),
            })
            .collect(),
    }
}

/// A validated arm as written: symbolic M(q), C(q, q̇) or G(q) where given,
/// V(q), and numeric defaults.
pub struct Model {
    /// Module name.
    pub name: String,
    /// Doc comment lines.
    pub docs: Vec<String>,
    /// Joint names, in order.
    pub joints: Vec<String>,
    /// Parameters and their default values, in order.
    pub params: Vec<(String, f64)>,
    /// Where each parameter's default is written (in the order of `params`).
    pub param_spans: Vec<Span>,
    /// Where `q_weight` and `r_weight` are written.
    pub weight_spans: [Span; 2],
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
    /// M(q) as written (or derived from the kinematics block), symmetric.
    pub mass: Vec<Vec<Id>>,
    /// C(q, q̇) as written; `None` when it is to be derived from M.
    pub coriolis: Option<Vec<Vec<Id>>>,
    /// G(q) as written; `None` when it is ∂V/∂q.
    pub gravity: Option<Vec<Id>>,
    /// V(q) as written or derived from the kinematics block, when G is not given.
    pub potential: Option<Id>,
    /// The chain as written when M is derived from a `kinematics` block:
    /// what the recursive forms of M and C are built from.
    pub chain: Option<Vec<kinematics::Link>>,
    /// Per joint: the rotor inertia reflected to the joint (`armature:` of a
    /// kinematics link; zero otherwise), added to M's diagonal by `opt`.
    pub armature: Vec<Id>,
    /// Per joint: viscous damping (`damping:` of a kinematics link; zero
    /// otherwise), added to C's diagonal by `opt`: M q̈ + (C + D) q̇ + G = τ.
    pub damping: Vec<Id>,
    /// Per joint: Coulomb friction f (`friction:`; zero otherwise) and the
    /// width w over which its sign is smoothed (`friction_width:`). `opt`
    /// adds f/√(q̇ᵢ² + w²) to C's diagonal: the friction torque
    /// f q̇ᵢ/√(q̇ᵢ² + w²) written as a (state-dependent) viscous coefficient
    /// times q̇ᵢ, finite and smooth at q̇ᵢ = 0, so it enters A(x) like the
    /// damping and the tracker's feedforward C(q, q̇) q̇_d compensates it.
    pub friction: Vec<(Id, Id)>,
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
    /// The module's floating-point type (`scalar:` field, default f64).
    pub scalar: Scalar,
    /// The arm block (for errors found after validation).
    pub span: Span,
    /// The joints' external names (`joint_names:`), or the joint identifiers.
    pub joint_names: Vec<String>,
    /// The joints' limits, where the model gives them.
    pub limits: Limits,
}

/// The joints' limits (`effort_limit:`, `velocity_limit:`,
/// `position_limit:`): constants, one per joint, `inf` where a joint has
/// none. They do not enter the dynamics or the Riccati design; the module
/// exports them for the tracker and the user.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Limits {
    /// |τᵢ| ≤ effort[i], each > 0
    pub effort: Option<Vec<f64>>,
    /// |q̇ᵢ| ≤ velocity[i], each > 0
    pub velocity: Option<Vec<f64>>,
    /// position[i][0] ≤ qᵢ ≤ position[i][1], lower < upper
    pub position: Option<Vec<[f64; 2]>>,
}

impl Model {
    /// Degrees of freedom.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Refuses, for an `f32` module, a parameter default, a weight or a
    /// limit that `f32` cannot carry (overflow to infinity, or a nonzero
    /// value that underflows to zero), at where it is written.
    pub fn check_scalar(&self) -> Result<(), Errors> {
        if self.scalar != Scalar::F32 {
            return Ok(());
        }
        let fits = |v: f64| {
            let y = v as f32;
            v.is_infinite() || (y.is_finite() && (y != 0.0 || v == 0.0))
        };
        let range = format!(
            "outside f32's range ({:e} to {:e}) of `scalar: f32`",
            f32::MIN_POSITIVE,
            f32::MAX
        );
        let mut errs = Errors::default();
        for ((name, v), span) in self.params.iter().zip(&self.param_spans) {
            if !fits(*v) {
                errs.push(Error::new(
                    *span,
                    format!("the default of `{name}`, {v:e}, is {range}"),
                ));
            }
        }
        for (w, (what, span)) in [&self.q_weight, &self.r_weight].into_iter().zip([
            ("q_weight", self.weight_spans[0]),
            ("r_weight", self.weight_spans[1]),
        ]) {
            let vals: Vec<f64> = match w {
                Weight::Diag(d) => d.clone(),
                Weight::Full(m) => m.iter().flatten().copied().collect(),
            };
            if let Some(v) = vals.iter().find(|v| !fits(**v)) {
                errs.push(Error::new(span, format!("`{what}` holds {v:e}, {range}")));
            }
        }
        let l = &self.limits;
        let limits = l.effort.iter().flatten().chain(l.velocity.iter().flatten());
        let positions = l.position.iter().flatten().flatten();
        if let Some(v) = limits.chain(positions).find(|v| !fits(**v)) {
            errs.push(Error::new(
                self.span,
                format!("`{}`: a joint limit, {v:e}, is {range}", self.name),
            ));
        }
        errs.check()
    }
}

/// Most joints an arm may have.
pub const MAX_DOF: usize = 24;

/// Most joints an arm may have with `jacobians: true` (measured: 12 joints
/// with a diagonal M generate in 3.3 s to a 2.1 MB file, growing as ≈ n^5.8).
pub const MAX_DOF_WITH_JACOBIANS: usize = 12;

/// Longest arm name: the module is written to `<name>.rs`, and file systems
/// limit a file name to 255 bytes.
const MAX_NAME: usize = 100;

/// The lowering context of one arm: the arena and the arm's names.
pub(crate) struct Lowerer<'a> {
    pub ctx: &'a mut Ctx,
    pub names: ArmNames<'a>,
}

impl Lowerer<'_> {
    /// `e` lowered with `scope`'s names.
    pub fn lower(&mut self, e: &Expr, scope: Scope) -> Result<Id, Error> {
        self.names.scope = scope;
        resolve::lower(self.ctx, e, &mut self.names)
    }

    /// What a per-joint list holds, for shape errors.
    pub fn joint_unit(&self) -> String {
        format!("one per joint of [{}]", self.names.joints.join(", "))
    }

    /// The finite value of a constant expression.
    pub fn constant(&mut self, e: &Expr) -> Result<f64, Error> {
        resolve::constant(self.ctx, e, &mut self.names)
    }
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

/// The arm's names, checked: duplicates, shadowing, reserved words, length.
struct ArmNameLists {
    name: String,
    joints: Vec<String>,
    velocities: Vec<String>,
    params: Vec<String>,
}

fn check_names(def: &ArmDef) -> Result<ArmNameLists, Errors> {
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
    for (id, v) in joint_ids.iter().zip(&velocities) {
        // the derived name must be an identifier too (joint `o` → `do`)
        if reserved_reason(&id.to_string()).is_none() {
            if let Some(r) = reserved_reason(v) {
                errs.push(Error::new(
                    id.span(),
                    format!("invalid joint name: its velocity is named `{v}`, and {r}"),
                ));
            }
        }
    }
    for id in joint_ids {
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
    }
    let mut params: Vec<String> = Vec::new();
    for (id, _) in def.params.iter().flat_map(|p| &p.value) {
        let n = id.to_string();
        let problem = if params.contains(&n) {
            Some(format!("parameter `{n}` is declared twice"))
        } else if joints.contains(&n) {
            Some(format!("parameter `{n}` shadows the joint `{n}`"))
        } else if let Some(k) = velocities.iter().position(|v| *v == n) {
            Some(format!(
                "parameter `{n}` shadows the velocity of joint `{}`",
                joints[k]
            ))
        } else {
            reserved_reason(&n).map(|r| format!("invalid parameter name: {r}"))
        };
        if let Some(p) = problem {
            errs.push(Error::new(id.span(), p));
        }
        params.push(n);
    }
    errs.or_ok(ArmNameLists {
        name,
        joints,
        velocities,
        params,
    })
}

/// Sizes beyond which generation would run for minutes and emit tens of
/// megabytes are refused with the reason and the way out, not started.
/// Returns whether the Jacobians are emitted.
fn check_size(def: &ArmDef, n: usize) -> Result<bool, Errors> {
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
    Ok(jacobians)
}

/// The entries of one matrix field lowered with `scope`, and their source text.
fn lower_matrix(
    low: &mut Lowerer<'_>,
    rows: &[Vec<(&Expr, &str)>],
    scope: Scope,
    errs: &mut Errors,
) -> (Vec<Vec<Id>>, Vec<Vec<String>>, bool) {
    let mut ok = true;
    let mut out = Vec::new();
    for row in rows {
        let mut ids = Vec::new();
        for (e, _) in row {
            match low.lower(e, scope) {
                Ok(id) => ids.push(id),
                Err(er) => {
                    errs.push(er);
                    ok = false;
                }
            }
        }
        out.push(ids);
    }
    let text = rows
        .iter()
        .map(|r| r.iter().map(|(_, t)| t.to_string()).collect())
        .collect();
    (out, text, ok)
}

/// M from the `kinematics` block (with V and its gravity vector) or the
/// `mass` field, symmetric.
#[allow(clippy::type_complexity)]
fn lower_mass(
    low: &mut Lowerer<'_>,
    def: &ArmDef,
    q: &[Id],
    p: &[Id],
    defaults: &[f64],
    source: &mut SourceText,
    errs: &mut Errors,
) -> (
    Vec<Vec<Id>>,
    Option<Id>,
    Option<Vec<kinematics::Link>>,
    Option<Vec<Id>>,
) {
    let n = q.len();
    let mut mass = Vec::new();
    let mut potential = None;
    let mut chain = None;
    let mut kin_gravity = None;
    if let Some(kin) = &def.kinematics {
        let pi_sym = low.ctx.symbol("π");
        low.names.pi = Some(low.ctx.var(pi_sym));
        let mut kl = KinLowerer {
            joints: q.to_vec(),
            low: &mut *low,
            pi: pi_sym,
        };
        match kinematics::derive(&mut kl, &kin.value) {
            Ok(d) => {
                mass = d.mass;
                potential = Some(d.potential);
                kin_gravity = Some(d.gravity.to_vec());
                chain = Some(d.chain);
                source.kinematics = Some(kinematics_source(&kin.value));
                for e in check_links(low, &kin.value, p, defaults, pi_sym) {
                    errs.push(e);
                }
            }
            Err(e) => errs.extend(e),
        }
        low.names.pi = None;
        // the syntax refuses `mass` (and `coriolis`, `gravity`,
        // `potential`) beside `kinematics`: M is the derivation's
        return (mass, potential, chain, kin_gravity);
    }
    let Some(def_mass) = &def.mass else {
        return (mass, potential, None, None);
    };
    let rows = match matrix(&def_mass.value, n, "mass", &low.joint_unit()) {
        Ok(rows) => rows,
        Err(e) => {
            errs.push(e);
            return (mass, potential, None, None);
        }
    };
    let (m, text, ok) = lower_matrix(low, &rows, Scope::Positions, errs);
    source.mass = text;
    mass = m;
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
    (mass, potential, None, None)
}

/// Each kinematics link's `armature`, `damping`, `friction` and
/// `friction_width` (zeros, and the default width, when absent or without a
/// kinematics block): parameter expressions only (no joint may appear: a
/// configuration-dependent armature would need its own Christoffel terms),
/// finite and non-negative at the defaults, the width positive.
#[allow(clippy::type_complexity)]
fn lower_joint_terms(
    low: &mut Lowerer<'_>,
    def: &ArmDef,
    q: &[Id],
    p: &[Id],
    defaults: &[f64],
    errs: &mut Errors,
) -> (Vec<Id>, Vec<Id>, Vec<(Id, Id)>) {
    let n = q.len();
    let zero = low.ctx.int(0);
    let mut armature = vec![zero; n];
    let mut damping = vec![zero; n];
    let mut friction = vec![zero; n];
    // DEFAULT_FRICTION_WIDTH (0.5)
    let width = low
        .ctx
        .num(crate::rational::Rational::new(1, 2).expect("1/2 is a rational"));
    let mut friction_width = vec![width; n];
    let Some(kin) = &def.kinematics else {
        return (
            armature,
            damping,
            friction.into_iter().zip(friction_width).collect(),
        );
    };
    let syms: Vec<_> = q.iter().filter_map(|&j| low.ctx.as_sym(j)).collect();
    for (k, link) in kin.value.links.0.iter().enumerate().take(n) {
        for (what, value, out) in [
            ("armature", &link.armature, &mut armature),
            ("damping", &link.damping, &mut damping),
            ("friction", &link.friction, &mut friction),
            ("friction_width", &link.friction_width, &mut friction_width),
        ] {
            let Some(v) = value else { continue };
            let (e, span) = match v {
                Value::Expr(e, _) => (e, v.span()),
                Value::List(..) => {
                    errs.push(Error::new(
                        v.span(),
                        format!(
                            "link {}: `{what}` is one number or parameter expression, not a list",
                            k + 1
                        ),
                    ));
                    continue;
                }
            };
            let id = match low.lower(e, Scope::Positions) {
                Ok(id) => id,
                Err(e) => {
                    errs.push(e);
                    continue;
                }
            };
            if syms.iter().any(|&s| {
                let d = low.ctx.diff(id, s);
                !low.ctx.is_zero(d)
            }) {
                errs.push(Error::new(
                    span,
                    format!(
                        "link {}: `{what}` may depend on parameters only, not on the joints",
                        k + 1
                    ),
                ));
                continue;
            }
            let ctx = &*low.ctx;
            let env = checks::defaults_env(ctx, p, defaults);
            let at = crate::expr::Evaluator::new(ctx, &[id]).eval(&env)[0];
            if what == "friction_width" && !(at.is_finite() && at > 0.0) {
                errs.push(Error::new(
                    span,
                    format!("link {}: `friction_width` must be finite and positive ({at} at the parameter defaults): the width over which the friction's sign is smoothed", k + 1),
                ));
                continue;
            }
            if !(at.is_finite() && at >= 0.0) {
                errs.push(Error::new(
                    span,
                    format!("link {}: `{what}` must be finite and non-negative ({at} at the parameter defaults)", k + 1),
                ));
                continue;
            }
            out[k] = id;
        }
    }
    (
        armature,
        damping,
        friction.into_iter().zip(friction_width).collect(),
    )
}

/// The written C, if given.
fn lower_coriolis(
    low: &mut Lowerer<'_>,
    def: &ArmDef,
    n: usize,
    source: &mut SourceText,
    errs: &mut Errors,
) -> Option<Vec<Vec<Id>>> {
    let c = def.coriolis.as_ref()?;
    match matrix(&c.value, n, "coriolis", &low.joint_unit()) {
        Ok(rows) => {
            let (c, text, _) = lower_matrix(low, &rows, Scope::States, errs);
            source.coriolis = Some(text);
            Some(c)
        }
        Err(e) => {
            errs.push(e);
            None
        }
    }
}

/// The written G, or the written V (into `potential`).
fn lower_gravity(
    low: &mut Lowerer<'_>,
    def: &ArmDef,
    n: usize,
    potential: &mut Option<Id>,
    source: &mut SourceText,
    errs: &mut Errors,
) -> Option<Vec<Id>> {
    if let Some(g) = &def.gravity {
        let mut gravity = Vec::new();
        match vector(&g.value, n, "gravity", &low.joint_unit()) {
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
        return Some(gravity);
    }
    if let Some(v) = &def.potential {
        source.potential = Some(v.value.1.clone());
        match low.lower(&v.value.0, Scope::Positions) {
            Ok(id) => *potential = Some(id),
            Err(er) => errs.push(er),
        }
    }
    None
}

/// `joint_names`, checked, or the joint identifiers.
fn joint_names(def: &ArmDef, joints: &[String]) -> Result<Vec<String>, Errors> {
    let Some(f) = &def.joint_names else {
        return Ok(joints.to_vec());
    };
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
    Ok(f.value.iter().map(|(n, _)| n.clone()).collect())
}

/// Validates a parsed definition and lowers it, as written.
pub fn build_model(def: &ArmDef) -> Result<Model, Errors> {
    let ArmNameLists {
        name,
        joints,
        velocities,
        params,
    } = check_names(def)?;
    let n = joints.len();
    let jacobians = check_size(def, n)?;
    let joint_names = joint_names(def, &joints)?;
    crate::progress::stage(&name, "M, C and G (derivation and simplification)");
    let mut ctx = Ctx::new();
    let q: Vec<Id> = joints.iter().map(|j| ctx.named(j)).collect();
    let dq: Vec<Id> = velocities.iter().map(|v| ctx.named(v)).collect();
    let p: Vec<Id> = params.iter().map(|v| ctx.named(v)).collect();
    let mut low = Lowerer {
        ctx: &mut ctx,
        names: ArmNames {
            joints: &joints,
            velocities: &velocities,
            params: &params,
            pi: None,
            scope: Scope::Positions,
        },
    };
    let mut errs = Errors::default();
    let (param_values, param_spans) = lower_params(&mut low, def, &mut errs);
    // the parameter defaults, in the order of `p`, for the numerical checks
    let defaults: Vec<f64> = param_values.iter().map(|(_, v)| *v).collect();
    let mut source = SourceText::default();
    let (mass, mut potential, chain, kin_gravity) =
        lower_mass(&mut low, def, &q, &p, &defaults, &mut source, &mut errs);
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
    let (armature, damping, friction) =
        lower_joint_terms(&mut low, def, &q, &p, &defaults, &mut errs);
    let limits = lower_limits(&mut low, def, n, &mut errs);
    let coriolis = lower_coriolis(&mut low, def, n, &mut source, &mut errs);
    let gravity = lower_gravity(&mut low, def, n, &mut potential, &mut source, &mut errs);
    if errs.is_empty() {
        let written = Written {
            gravity: &gravity,
            kin_gravity: kin_gravity.as_deref(),
            potential,
            coriolis: &coriolis,
        };
        if let Some(e) = written_not_finite(low.ctx, def, written, &q, &dq, &p, &defaults, &joints)
        {
            errs.push(e);
        }
    }
    let (q_weight, r_weight) = lower_weights(&mut low, def, &velocities);
    let (q_weight, r_weight) = match (q_weight, r_weight) {
        (Ok(a), Ok(b)) if errs.is_empty() => (a, b),
        (a, b) => {
            errs.extend(Errors(a.err().into_iter().chain(b.err()).collect()));
            return Err(errs);
        }
    };
    let model = Model {
        name,
        docs: def.docs.clone(),
        joints,
        params: param_values,
        param_spans,
        weight_spans: [def.q_weight.value.span(), def.r_weight.value.span()],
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
        chain,
        armature,
        damping,
        friction,
        source,
        jacobians,
        split_above: def.split_above.as_ref().map_or(SPLIT_ABOVE, |f| f.value),
        libm: def.math.as_ref().is_some_and(|f| f.value),
        scalar: def.scalar.as_ref().map_or(Scalar::F64, |f| f.value),
        span: def.name.value.span(),
        joint_names,
        limits,
    };
    model.check_scalar()?;
    Ok(model)
}

/// The parameters' defaults (each a finite constant) with where each is
/// written; a bad one is reported in `errs` and left out.
fn lower_params(
    low: &mut Lowerer<'_>,
    def: &ArmDef,
    errs: &mut Errors,
) -> (Vec<(String, f64)>, Vec<Span>) {
    let mut values = Vec::new();
    let mut spans = Vec::new();
    for (id, e) in def.params.iter().flat_map(|p| &p.value) {
        match low.constant(e) {
            // every default, used or not, is rendered into the module
            Ok(v) if !v.is_finite() => errs.push(Error::new(
                e.span(),
                format!("parameter `{id}`: its default {v} is not a finite number"),
            )),
            Ok(v) => {
                values.push((id.to_string(), v));
                spans.push(e.span());
            }
            Err(e) => errs.push(e),
        }
    }
    (values, spans)
}

/// The parts of the model as written that are checked for finiteness at
/// sample states (M is checked on its own).
#[derive(Clone, Copy)]
struct Written<'a> {
    gravity: &'a Option<Vec<Id>>,
    /// the kinematics block's gravity vector (before V, which it enters)
    kin_gravity: Option<&'a [Id]>,
    potential: Option<Id>,
    coriolis: &'a Option<Vec<Vec<Id>>>,
}

/// The first of G, V and C as written that is not finite at a sample state
/// and the parameter defaults, as an error at its field.
#[allow(clippy::too_many_arguments)]
fn written_not_finite(
    ctx: &Ctx,
    def: &ArmDef,
    w: Written<'_>,
    q: &[Id],
    dq: &[Id],
    p: &[Id],
    defaults: &[f64],
    joints: &[String],
) -> Option<Error> {
    let mut parts: Vec<(&str, Vec<Id>, Span)> = Vec::new();
    if let (Some(g), Some(f)) = (w.gravity, &def.gravity) {
        parts.push(("gravity", g.clone(), f.key.span()));
    }
    if let (Some(g), Some(kin)) = (w.kin_gravity, &def.kinematics) {
        // each component at its own entry of the written vector
        let at = |k: usize| match &kin.value.gravity {
            Value::List(items, _) if items.len() == g.len() => items[k].span(),
            v => v.span(),
        };
        for (k, &id) in g.iter().enumerate() {
            parts.push((
                [
                    "the kinematics gravity vector's x",
                    "the kinematics gravity vector's y",
                    "the kinematics gravity vector's z",
                ][k.min(2)],
                vec![id],
                at(k),
            ));
        }
    }
    if let Some(v) = w.potential {
        let span = def
            .potential
            .as_ref()
            .map(|f| f.key.span())
            .or_else(|| def.kinematics.as_ref().map(|f| f.key.span()))
            .unwrap_or(def.span);
        parts.push(("the potential V", vec![v], span));
    }
    if let (Some(c), Some(f)) = (w.coriolis, &def.coriolis) {
        parts.push((
            "coriolis",
            c.iter().flatten().copied().collect(),
            f.key.span(),
        ));
    }
    not_finite_at_samples(ctx, &parts, q, dq, p, defaults, joints)
}

/// Q and R as written, each checked (size, symmetry, definiteness).
fn lower_weights(
    low: &mut Lowerer<'_>,
    def: &ArmDef,
    velocities: &[String],
) -> (Result<Weight, Error>, Result<Weight, Error>) {
    let n = velocities.len();
    let state_unit = format!(
        "one per state of [{}, {}]",
        low.names.joints.join(", "),
        velocities.join(", ")
    );
    let joint_unit = low.joint_unit();
    let q_weight = weight(
        low,
        &def.q_weight.value,
        2 * n,
        "q_weight",
        &state_unit,
        false,
    );
    let r_weight = weight(low, &def.r_weight.value, n, "r_weight", &joint_unit, true);
    (q_weight, r_weight)
}

/// One limit: a constant expression, or `inf` / `-inf` for none.
fn limit_value(low: &mut Lowerer<'_>, v: &Value, what: &str) -> Result<f64, Error> {
    match v {
        Value::Expr(_, text) if text.trim() == "inf" => Ok(f64::INFINITY),
        Value::Expr(_, text) if text.replace(' ', "") == "-inf" => Ok(f64::NEG_INFINITY),
        Value::Expr(e, _) => {
            let x = low.constant(e).map_err(|er| {
                Error::new(
                    er.span,
                    format!("{what}: a limit is a number (or `inf`): {}", er.message),
                )
            })?;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(Error::new(
                    e.span(),
                    format!("{what}: {x} is not a finite number (write `inf` for no limit)"),
                ))
            }
        }
        Value::List(_, span) => Err(Error::new(
            *span,
            format!("{what}: expected a number, not a list"),
        )),
    }
}

/// The `effort_limit`, `velocity_limit` and `position_limit` fields, checked.
fn lower_limits(low: &mut Lowerer<'_>, def: &ArmDef, n: usize, errs: &mut Errors) -> Limits {
    let mut list = |f: &Option<Field<Value>>, name: &str| -> Option<Vec<Value>> {
        let f = f.as_ref()?;
        match &f.value {
            Value::List(items, _) if items.len() == n => Some(items.clone()),
            Value::List(items, span) => {
                errs.push(Error::new(
                    *span,
                    format!("{name} has {} entries for {n} joints", items.len()),
                ));
                None
            }
            other => {
                errs.push(Error::new(
                    other.span(),
                    format!("{name}: expected a list, one entry per joint"),
                ));
                None
            }
        }
    };
    let effort = list(&def.effort_limit, "effort_limit");
    let velocity = list(&def.velocity_limit, "velocity_limit");
    let position = list(&def.position_limit, "position_limit");
    let mut symmetric = |items: Option<Vec<Value>>, name: &str, errs: &mut Errors| {
        let items = items?;
        let mut out = Vec::new();
        for (i, v) in items.iter().enumerate() {
            let what = format!("{name}[{i}]");
            match limit_value(low, v, &what) {
                Ok(x) if x > 0.0 => out.push(x),
                Ok(x) => errs.push(Error::new(
                    v.span(),
                    format!("{what}: {x} is not positive (a limit bounds |value|; write `inf` for none)"),
                )),
                Err(e) => errs.push(e),
            }
        }
        (out.len() == n).then_some(out)
    };
    let effort = symmetric(effort, "effort_limit", errs);
    let velocity = symmetric(velocity, "velocity_limit", errs);
    let position = position.and_then(|items| {
        let mut out = Vec::new();
        for (i, v) in items.iter().enumerate() {
            let what = format!("position_limit[{i}]");
            let Value::List(pair, span) = v else {
                errs.push(Error::new(
                    v.span(),
                    format!("{what}: expected `[lower, upper]`"),
                ));
                continue;
            };
            if pair.len() != 2 {
                errs.push(Error::new(
                    *span,
                    format!("{what}: expected `[lower, upper]`"),
                ));
                continue;
            }
            match (
                limit_value(low, &pair[0], &what),
                limit_value(low, &pair[1], &what),
            ) {
                (Ok(lo), Ok(hi)) if lo < hi => out.push([lo, hi]),
                (Ok(lo), Ok(hi)) => errs.push(Error::new(
                    *span,
                    format!("{what}: the lower limit {lo} is not below the upper {hi}"),
                )),
                (a, b) => errs.extend(Errors(a.err().into_iter().chain(b.err()).collect())),
            }
        }
        (out.len() == n).then_some(out)
    });
    Limits {
        effort,
        velocity,
        position,
    }
}
