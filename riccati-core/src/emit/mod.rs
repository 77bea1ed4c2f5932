//! `emit`: the Rust output. Assembly of the generated module (constants,
//! `Params`, every unrolled function, `pack`/`unpack`) and its two
//! renderings, macro expansion tokens and the checked-in file text;
//! [`codegen`] turns DAG outputs into function bodies.

pub mod c;
pub mod codegen;
pub mod functions;
pub mod ir;

use std::collections::HashMap;

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use crate::expr::Sym;
use crate::model::{Model, Weight};
use crate::system::{names, packed_index, Role, Shape, System};
use codegen::{emit_fn, emit_split_fn, EmittedFn, FnSpec, Input, OpCount};
use functions::{ArgKind, Function, FunctionDef, FUNCTIONS};
use ir::Place;
use ir::Rust;

/// A generated module, before rendering.
pub struct Module {
    /// Module name.
    pub name: String,
    /// Module-level doc lines.
    pub docs: Vec<String>,
    /// The items of the module.
    pub items: TokenStream,
    /// Per-function operation counts, in emission order.
    pub stats: Vec<(String, OpCount)>,
    /// STATE·(STATE+1)/2.
    pub riccati_len: usize,
    /// Whether the Jacobian functions are emitted.
    pub jacobians: bool,
}

/// Lints allowed on every generated module: a user who drops the file into a
/// binary and calls only some functions should not be warned about the rest
/// (`dead_code`); a model constant near π is the user's, not a typo
/// (`approx_constant`); the arm's names are the user's, and a parameter
/// `Ω` or a joint `Q1` becomes a field and a local as written
/// (`non_snake_case`); and macro-expanded tokens carry one call-site span,
/// which `possible_missing_comma` misreads.
pub const MODULE_ALLOWS: &str = "dead_code, non_snake_case, clippy::approx_constant, clippy::possible_missing_comma, clippy::too_many_arguments";

/// The inputs a function of this kind binds: every run-time symbol whose
/// role it has an argument for, as the token expression (or the local
/// read from an argument) that holds it.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Binding {
    /// Functions of q (and q̇).
    ByQ,
    /// Functions of q, q̇ and a vector: the symbols of v, bound to the
    /// function's argument of that kind, by its name (`v` of `mass_times`
    /// and `coriolis_times`, `qdd` of `inverse_dynamics`).
    ByQv(&'static str),
    /// Functions of the state x (with S, x_ref and u).
    ByX,
}

impl Binding {
    fn of(def: &FunctionDef) -> Binding {
        if def.takes(ArgKind::X) {
            Binding::ByX
        } else if let Some(v) = def.args.iter().find(|a| a.kind == ArgKind::V) {
            Binding::ByQv(v.name)
        } else {
            Binding::ByQ
        }
    }
}

/// The input of a symbol of `role` in a function of `binding`, or `None`
/// when such a function has no argument holding it.
fn input_of(model: &Model, binding: Binding, role: Role) -> Option<Input> {
    let n = model.dof();
    let inline = |expr: Place, arg: &'static str| Some(Input::Inline { expr, arg });
    let local = |name: String, arg: &'static str, at: usize| {
        Some(Input::Local {
            name,
            init: Place::Index(arg.into(), at),
            arg,
        })
    };
    let weight = |field: &str, w: &Weight, i: usize, j: usize| {
        inline(Place::Param(field.into(), w.field_index(i, j)?), "p")
    };
    let x_state = binding == Binding::ByX;
    match role {
        Role::Param(i) => inline(Place::Param(model.params[i].0.clone(), Vec::new()), "p"),
        Role::QWeight(i, j) => weight("q_weight", &model.q_weight, i, j),
        Role::RWeight(i, j) => weight("r_weight", &model.r_weight, i, j),
        Role::Q(i) => {
            let (arg, at) = if x_state { ("x", i) } else { ("q", i) };
            local(model.joints[i].clone(), arg, at)
        }
        Role::Dq(i) => {
            let (arg, at) = if x_state { ("x", n + i) } else { ("dq", i) };
            local(format!("d{}", model.joints[i]), arg, at)
        }
        Role::V(i) => match binding {
            Binding::ByQv(arg) => inline(Place::Index(arg.into(), i), arg),
            _ => None,
        },
        Role::S(i, j) if x_state => {
            let ns = 2 * n;
            local(
                names::s(i, j, ns).to_lowercase(),
                "s",
                packed_index(i, j, ns),
            )
        }
        Role::Ds(i, j) if x_state => {
            inline(Place::Index("ds".into(), packed_index(i, j, 2 * n)), "ds")
        }
        Role::XRef(i) if x_state => inline(Place::Index("x_ref".into(), i), "x_ref"),
        Role::U(i) if x_state => inline(Place::Index("u".into(), i), "u"),
        Role::S(..) | Role::Ds(..) | Role::XRef(_) | Role::U(_) => None,
    }
}

/// The symbol → input maps of the kinds of function (one per [`Binding`]
/// the function list has), built once per module and shared by every
/// rendering.
struct Bindings(Vec<(Binding, HashMap<Sym, Input>)>);

impl Bindings {
    fn new(model: &Model, sys: &System) -> Bindings {
        let map = |binding| {
            sys.inputs
                .iter()
                .filter_map(|&(id, role)| {
                    let sym = model.ctx.as_sym(id)?;
                    Some((sym, input_of(model, binding, role)?))
                })
                .collect()
        };
        let mut kinds: Vec<Binding> = Vec::new();
        for b in FUNCTIONS.iter().map(Binding::of) {
            if !kinds.contains(&b) {
                kinds.push(b);
            }
        }
        Bindings(kinds.into_iter().map(|b| (b, map(b))).collect())
    }

    /// The map of `def`'s kind of function.
    fn of(&self, def: &FunctionDef) -> &HashMap<Sym, Input> {
        let binding = Binding::of(def);
        &self
            .0
            .iter()
            .find(|(b, _)| *b == binding)
            .expect("every binding")
            .1
    }
}

/// Whether `def` (with `spec`) is emitted as one helper per column: a
/// Jacobian matrix above the model's `split_above` operations. Both
/// renderings cut a function the same way.
fn split_by_columns(model: &Model, def: &FunctionDef, spec: &FnSpec<'_>) -> bool {
    def.jacobian
        && matches!(spec.shape, Shape::Matrix(_))
        && codegen::op_estimate(&model.ctx, &spec.shape.ids()) > model.split_above
}

/// An unsuffixed index literal.
fn idx(i: usize) -> Literal {
    Literal::usize_unsuffixed(i)
}

fn weight_type(w: &Weight, len: TokenStream, t: &TokenStream) -> TokenStream {
    match w {
        Weight::Diag(_) => quote!([#t; #len]),
        Weight::Full(_) => quote!([[#t; #len]; #len]),
    }
}

fn weight_value(w: &Weight, how: Rust) -> TokenStream {
    match w {
        Weight::Diag(d) => {
            let v = d.iter().map(|x| how.signed_value(*x));
            quote!([#(#v),*])
        }
        Weight::Full(m) => {
            let rows = m.iter().map(|r| {
                let v = r.iter().map(|x| how.signed_value(*x));
                quote!([#(#v),*])
            });
            quote!([#(#rows),*])
        }
    }
}

/// What the functions' docs are written from.
struct Docs<'a> {
    model: &'a Model,
    sys: &'a System,
}

/// The packed order of S in words: `S11, S12, …, S44` for the 4 × 4 S.
fn s_order(ns: usize) -> String {
    let name = |i: usize, j: usize| {
        if ns < 10 {
            format!("S{i}{j}")
        } else {
            format!("S{i}_{j}")
        }
    };
    format!(
        "the {ns} × {ns} S as its row-major upper triangle, {} entries: {}, {}, …, {}, {}, …, {}",
        ns * (ns + 1) / 2,
        name(1, 1),
        name(1, 2),
        name(1, ns),
        name(2, 2),
        name(ns, ns)
    )
}

impl Docs<'_> {
    /// The doc lines of `f` (exhaustive: a function without docs does not
    /// compile).
    fn of(&self, f: Function) -> Vec<String> {
        let (model, how) = (self.model, self.sys.derivation);
        let kin = how.kinematics;
        let doc = |lines: &[&str]| docs(lines);
        match f {
            Function::MassMatrix => doc(&with_recursion(
                    if kin {
                        "M(q) of eq. 1 (symmetric positive definite, Property 1), derived from the kinematics: Σₖ mₖ Jvₖᵀ Jvₖ + Jωₖᵀ Iₖ Jωₖ with the Jacobians of link k in its own frame."
                    } else {
                        "M(q) of eq. 1 (symmetric positive definite, Property 1)."
                    },
                    how.mass_recursion.then_some(
                        "Where that needs fewer operations, an entry is computed by the composite-rigid-body recursion instead, M_ij = Sᵢ · Iᶜ_j S_j (joint motions Sᵢ, composite inertias Iᶜ_j), which gives the same M.",
                    ),
                )),
            Function::CoriolisMatrix => doc(&with_recursion(
                    if how.coriolis_derived {
                        "C(q, q̇) of eq. 1, derived from M by the Christoffel symbols of the first kind, C_kj = Σᵢ ½(∂M_kj/∂qᵢ + ∂M_ki/∂q_j − ∂M_ij/∂q_k) q̇ᵢ (Ṁ − 2C skew-symmetric, Property 2)."
                    } else {
                        "C(q, q̇) of eq. 1, as written in the model."
                    },
                    how.coriolis_recursion.then_some(
                        "Where that needs fewer operations, an entry is computed by the composite-rigid-body recursion instead, C = Σₖ Jₖᵀ(Iₖ J̇ₖ + Bₖ Jₖ) (Echeandía and Wensing), which gives the same C.",
                    ),
                )),
            Function::Gravity => doc(&[if kin {
                    "G(q) of eq. 1, derived from the kinematics: G = ∂V/∂q with V = −Σₖ mₖ gᵀ p_cₖ (world-frame centres of mass)."
                } else if how.potential {
                    "G(q) of eq. 1, derived from the model's potential as G = ∂V/∂q."
                } else {
                    "G(q) of eq. 1, as written in the model."
                }]),
            Function::CoriolisTimes => doc(&["C(q, q̇)·v, the product of `coriolis_matrix` with a vector (C q̇_d of a tracker's feedforward), without forming C."]),
            Function::MassTimes => doc(&["M(q)·v, the product of `mass_matrix` with a vector (M q̈_d of a tracker's feedforward), without forming M."]),
            Function::InverseDynamics => doc(&["The inverse dynamics M(q)·q̈ + C(q, q̇)·q̇ + G(q) of eq. 1: the torque that gives the accelerations `qdd` at q, q̇, from the M, C and G of `mass_matrix`, `coriolis_matrix` and `gravity` in one function (their sines, cosines and shared terms computed once; a tracker's disturbance observer, or computed-torque control)."]),
            Function::StateMatrices => doc(&["A(x) and B(x) of eq. 7: A = [[0, I], [0, −M⁻¹C]], B = [[0], [M⁻¹]], x = [q, q̇]."]),
            Function::Dynamics => doc(&["The plant ẋ of eq. 6: q̈ = M⁻¹(q)(u − G(q) − C(q, q̇)q̇), i.e. ẋ = Ax + B(u − G) of eq. 7."]),
            Function::RiccatiRhs => docs(&[
                    "Ṡ of eq. 21 as printed: Ṡ = −(Q − S B R⁻¹ Bᵀ S + S A + Aᵀ S), with A, B of eq. 7 at x.",
                    "",
                    &format!("`s` and the result are packed: {}.", s_order(2 * model.dof())),
                ]),
            Function::Control => doc(&["The control law of eq. 33: u = G(q) − R⁻¹ Bᵀ(x) S (x − x_ref) (eqs. 8 and 17)."]),
            Function::RiccatiJacobianS => doc(&[
                    "∂Ṡ/∂s of `riccati_rhs`, row k = packed Ṡ entry, column l = packed S entry.",
                    "",
                    "A packed off-diagonal entry s_l stands for both S_ij and S_ji, so column l is the",
                    "derivative with respect to the packed variable (both occurrences): the Jacobian of the",
                    "map s ↦ Ṡ that an implicit ODE solver integrates. Structural zeros are literal `0.0`.",
                ]),
            Function::RiccatiJacobianSTimes => doc(&[
                    "(∂Ṡ/∂s)·ds, the product of `riccati_jacobian_s` with a packed direction, without forming the matrix:",
                    "−(ΔS F + Fᵀ ΔS) with F = A − B R⁻¹ Bᵀ S (the closed loop) and ΔS the symmetric matrix of `ds`",
                    "(a packed off-diagonal entry stands for both of its places, as in `riccati_jacobian_s`).",
                    "About STATE³ multiplications against RICCATI² entries for the matrix: what an implicit ODE",
                    "solver's Jacobian-vector products need.",
                ]),
            Function::RiccatiJacobianX => doc(&["∂Ṡ/∂x of `riccati_rhs` (eq. 21), row k = packed Ṡ entry, column j = state x_j."]),
            Function::DynamicsJacobian => doc(&["(∂ẋ/∂x, ∂ẋ/∂u) of `dynamics` (eq. 6)."]),
            Function::ControlJacobian => doc(&["∂u/∂x of `control` (eq. 33), with x_ref and S held fixed."]),
        }
    }
}

/// The emitter's description of a listed function: its signature from the
/// list, its docs from [`Docs::of`], its outputs from
/// [`System::equations`] (both exhaustive over [`Function`]).
fn spec_for(def: &FunctionDef, model: &Model, sys: &System) -> FnSpec<'static> {
    let doc = Docs { model, sys }.of(def.id);
    let shape = sys.equations(def.id);
    let rust = rendering(model);
    let (args, ret) = functions::signature_tokens(def, &rust.ty());
    FnSpec {
        name: def.name,
        doc,
        args,
        ret,
        shape,
        rust,
        // the Jacobians split by columns above split_above instead
        segment_above: if def.jacobian {
            usize::MAX
        } else {
            2 * model.split_above
        },
    }
}

/// A function's doc line, and the line saying the recursion computes some
/// of its entries when it does.
fn with_recursion<'a>(line: &'a str, recursion: Option<&'a str>) -> Vec<&'a str> {
    std::iter::once(line).chain(recursion).collect()
}

/// How a model's Rust is spelled (`math:`, `scalar:`).
fn rendering(model: &Model) -> Rust {
    Rust {
        libm: model.libm,
        scalar: model.scalar,
    }
}

fn docs(lines: &[&str]) -> Vec<String> {
    lines.iter().map(|l| format!(" {l}")).collect()
}

/// Builds the generated module of a model from its controller's
/// equations (`sys`, built from the same model): emission only, no
/// equation is built here.
pub fn generate(model: &Model, sys: &System) -> Module {
    let nr = sys.riccati_len;
    let bindings = Bindings::new(model, sys);
    let ctx = &model.ctx;
    let mut fns: Vec<EmittedFn> = Vec::new();
    for def in FUNCTIONS {
        if !model.jacobians && def.jacobian {
            continue;
        }
        crate::progress::stage(&model.name, &format!("emitting `{}`", def.name));
        let spec = spec_for(def, model, sys);
        let map = bindings.of(def);
        fns.push(if split_by_columns(model, def, &spec) {
            emit_split_fn(ctx, map, spec)
        } else {
            emit_fn(ctx, map, spec)
        });
    }
    crate::progress::stage(&model.name, "assembling the module");
    let stats = fns.iter().map(|f| (f.name.clone(), f.ops)).collect();
    let fn_tokens: Vec<&TokenStream> = fns.iter().map(|f| &f.tokens).collect();
    Module {
        name: model.name.clone(),
        docs: module_docs(model),
        items: module_items(model, nr, &fn_tokens),
        stats,
        riccati_len: nr,
        jacobians: model.jacobians,
    }
}

/// The module's items: its constants, `Params`, the functions, the weight
/// matrices and `pack`/`unpack`.
fn module_items(model: &Model, nr: usize, fn_tokens: &[&TokenStream]) -> TokenStream {
    let n = model.dof();
    let how = rendering(model);
    let t = how.ty();
    let joint_name_lits = model.joint_names.iter().map(|n| Literal::string(n));
    let (dof, ns_lit, nr_lit) = (idx(n), idx(2 * n), idx(nr));
    let limits = limit_items(model, how);
    let params = params_items(model, how);
    let matrices = matrix_items(model, how);
    let fma = (!model.libm).then(|| codegen::fma_helper(how));
    quote! {
        /// The scalar of every value of this module (the arm's `scalar:`).
        pub type Real = #t;
        /// Degrees of freedom (joints).
        pub const DOF: usize = #dof;
        /// State dimension, 2·DOF: x = [q, q̇].
        pub const STATE: usize = #ns_lit;
        /// Unique entries of the symmetric S, STATE·(STATE+1)/2.
        pub const RICCATI: usize = #nr_lit;
        /// The joints' names, in the order of q (the model's `joint_names`, or its joint identifiers).
        pub const JOINT_NAMES: [&str; DOF] = [#(#joint_name_lits),*];
        #limits

        #params

        #(#fn_tokens)*

        #matrices

        #fma
    }
}

/// `EFFORT_LIMIT`, `VELOCITY_LIMIT` and `POSITION_LIMIT`.
fn limit_items(model: &Model, how: Rust) -> TokenStream {
    let t = how.ty();
    let limit = |v: f64| {
        if v == f64::INFINITY {
            quote!(#t::INFINITY)
        } else if v == f64::NEG_INFINITY {
            quote!(#t::NEG_INFINITY)
        } else {
            how.signed_value(v)
        }
    };
    let symmetric_limit = |l: &Option<Vec<f64>>| match l {
        Some(v) => {
            let v = v.iter().map(|x| limit(*x));
            quote!(Some([#(#v),*]))
        }
        None => quote!(None),
    };
    let effort_limit = symmetric_limit(&model.limits.effort);
    let velocity_limit = symmetric_limit(&model.limits.velocity);
    let position_limit = match &model.limits.position {
        Some(v) => {
            let v = v.iter().map(|[lo, hi]| {
                let (lo, hi) = (limit(*lo), limit(*hi));
                quote!([#lo, #hi])
            });
            quote!(Some([#(#v),*]))
        }
        None => quote!(None),
    };
    quote! {
        /// Symmetric torque (force) limits |τᵢ| ≤ EFFORT_LIMIT\[i\] (the model's `effort_limit`; `None` when it gives none).
        pub const EFFORT_LIMIT: Option<[#t; DOF]> = #effort_limit;
        /// Symmetric joint speed limits |q̇ᵢ| ≤ VELOCITY_LIMIT\[i\] (the model's `velocity_limit`).
        pub const VELOCITY_LIMIT: Option<[#t; DOF]> = #velocity_limit;
        /// Joint ranges POSITION_LIMIT\[i\]\[0\] ≤ qᵢ ≤ POSITION_LIMIT\[i\]\[1\] (the model's `position_limit`).
        pub const POSITION_LIMIT: Option<[[#t; 2]; DOF]> = #position_limit;
    }
}

/// `Params` and its `Default` (the model's values).
fn params_items(model: &Model, how: Rust) -> TokenStream {
    let t = how.ty();
    let fields: Vec<Ident> = model
        .params
        .iter()
        .map(|(n, _)| format_ident!("{}", n))
        .collect();
    let values = model.params.iter().map(|(_, v)| how.signed_value(*v));
    let field_docs = model
        .params
        .iter()
        .map(|(n, v)| format!(" `{n}` (model default {v:?})."));
    let qw_ty = weight_type(&model.q_weight, quote!(STATE), &t);
    let rw_ty = weight_type(&model.r_weight, quote!(DOF), &t);
    let qw_val = weight_value(&model.q_weight, how);
    let rw_val = weight_value(&model.r_weight, how);
    let qw_doc = match model.q_weight {
        Weight::Diag(_) => " diag(Q), the state weight of eq. 13.",
        Weight::Full(_) => {
            " Q, the state weight of eq. 13 (symmetric; the upper triangle is read)."
        }
    };
    let rw_doc = match model.r_weight {
        Weight::Diag(_) => " diag(R), the input weight of eq. 13 (entries > 0).",
        Weight::Full(_) => " R, the input weight of eq. 13 (symmetric positive definite; the upper triangle is read).",
    };
    quote! {
        /// Run-time parameters: the model's parameters and the weights Q, R of eq. 13.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct Params {
            #(
                #[doc = #field_docs]
                pub #fields: #t,
            )*
            #[doc = #qw_doc]
            pub q_weight: #qw_ty,
            #[doc = #rw_doc]
            pub r_weight: #rw_ty,
        }

        impl Default for Params {
            /// The values written in the model.
            fn default() -> Self {
                Params {
                    #( #fields: #values, )*
                    q_weight: #qw_val,
                    r_weight: #rw_val,
                }
            }
        }
    }
}

/// `weight_matrices`, `pack` and `unpack`.
fn matrix_items(model: &Model, how: Rust) -> TokenStream {
    let t = how.ty();
    let n = model.dof();
    let ns = 2 * n;
    let pack_items = (0..ns).flat_map(|i| {
        (i..ns).map(move |j| {
            let (i, j) = (idx(i), idx(j));
            quote!(s[#i][#j])
        })
    });
    let unpack_rows = (0..ns).map(|i| {
        let row = (0..ns).map(move |j| {
            let k = idx(packed_index(i, j, ns));
            quote!(s[#k])
        });
        quote!([#(#row),*])
    });
    let weight_rows = |w: &Weight, field: &str, k: usize| {
        let rows = (0..k).map(|i| {
            let row = (0..k).map(|j| match w.field_index(i, j) {
                Some(at) => Place::Param(field.into(), at).to_rust(),
                None => how.value(0.0),
            });
            quote!([#(#row),*])
        });
        quote!([#(#rows),*])
    };
    let q_full = weight_rows(&model.q_weight, "q_weight", ns);
    let r_full = weight_rows(&model.r_weight, "r_weight", n);
    let pack_doc = format!(" Packs a symmetric matrix: {}.", s_order(ns));
    quote! {
        /// Q and R of the parameters as full symmetric matrices (a full weight's upper triangle mirrored).
        pub fn weight_matrices(p: &Params) -> ([[#t; STATE]; STATE], [[#t; DOF]; DOF]) {
            (#q_full, #r_full)
        }

        #[doc = #pack_doc]
        pub fn pack(s: &[[#t; STATE]; STATE]) -> [#t; RICCATI] {
            [#(#pack_items),*]
        }

        /// Unpacks a row-major upper triangle into the full symmetric matrix.
        pub fn unpack(s: &[#t; RICCATI]) -> [[#t; STATE]; STATE] {
            [#(#unpack_rows),*]
        }
    }
}

/// The module's doc lines.
fn module_docs(model: &Model) -> Vec<String> {
    let n = model.dof();
    let mut mdocs: Vec<String> = model.docs.clone();
    if !mdocs.is_empty() {
        mdocs.push(String::new());
    }
    mdocs.push(format!(
        " Optimal tracking controller for `{}` ({n} joints: {}), generated by derive-riccati.",
        model.name,
        model.joints.join(", ")
    ));
    mdocs.push(" State x = [q, q̇]; matrices are row-major `[row][col]`; S is packed as its row-major upper triangle.".into());
    if model.joint_names != model.joints {
        let pairs: Vec<String> = model
            .joints
            .iter()
            .zip(&model.joint_names)
            .map(|(j, n)| format!("{j} = `{n}`"))
            .collect();
        mdocs.push(format!(
            " Joint names (`JOINT_NAMES`): {}.",
            pairs.join(", ")
        ));
    }
    if !model.jacobians {
        mdocs.push(
            " Generated with `jacobians: false`: the four Jacobian functions are left out.".into(),
        );
    }
    if model.libm {
        mdocs.push(
            " Generated with `math: libm`: elementary functions are calls into the `libm` crate, so the module builds in `#![no_std]` crates (add `libm` as a dependency).".into(),
        );
    }
    if model.scalar == crate::model::Scalar::F32 {
        mdocs.push(
            " Generated with `scalar: f32`: every value is an `f32`, constants rounded once from their exact value and parameter defaults from their `f64`. Each operation rounds to a relative 2⁻²⁴ ≈ 6e-8, so a result carries about 6e-8 × its operation count × its conditioning, against 1e-16 × the same in f64 (docs/verification.md gives the error measured per function).".into(),
        );
    }
    // user text (the arm's docs, its joint names) reaches `//!` lines:
    // rustc's deny-by-default lints reject bidi controls and bare `\r` there
    mdocs.iter().map(|l| line_comment_text(l)).collect()
}

impl Module {
    /// A module with no items (placeholder for non-model generated files).
    pub fn empty() -> Module {
        Module {
            name: String::new(),
            docs: Vec::new(),
            items: TokenStream::new(),
            stats: Vec::new(),
            riccati_len: 0,
            jacobians: false,
        }
    }

    /// The macro expansion: `pub mod name { ... }`.
    pub fn to_macro_tokens(&self) -> TokenStream {
        let name = Ident::new(&self.name, Span::call_site());
        let docs = &self.docs;
        let items = &self.items;
        let allow: TokenStream = MODULE_ALLOWS.parse().expect("lint path");
        quote! {
            #(#[doc = #docs])*
            #[allow(#allow)]
            pub mod #name {
                #items
            }
        }
    }

    /// The checked-in file: a `@generated` line naming the command and the
    /// source (through [`line_comment_text`]: a path is user input), then
    /// the module body formatted by prettyplease.
    pub fn to_file_text(&self, source: &str) -> String {
        let source = line_comment_text(source);
        let docs = &self.docs;
        let allow: TokenStream = MODULE_ALLOWS.parse().expect("lint path");
        let header: syn::File = syn::parse2(quote! {
            #(#![doc = #docs])*
            #![allow(#allow)]
        })
        .expect("generated module header parses");
        let mut text = format!(
            "// @generated by `cargo xtask generate` from {source}. Do not edit by hand.\n{}",
            prettyplease::unparse(&header)
        );
        // One item at a time: the syntax tree of a whole large module (a
        // 14-joint arm's is 15 MB of text) would take gigabytes at once.
        let render = |input: syn::parse::ParseStream<'_>| -> syn::Result<()> {
            while !input.is_empty() {
                let item: syn::Item = input.parse()?;
                text.push_str(&prettyplease::unparse(&syn::File {
                    shebang: None,
                    attrs: Vec::new(),
                    items: vec![item],
                }));
            }
            Ok(())
        };
        syn::parse::Parser::parse2(render, self.items.clone()).expect("generated module parses");
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLANAR1: &str = r#"
        derive_riccati::arm! {
            name: point_mass,
            joints: [q1],
            params: { m: 2.0 },
            mass: [[m]],
            gravity: [0],
            q_weight: [1, 1],
            r_weight: [0.5],
        }
    "#;

    /// Every listed function is emitted, in the list's order (a function
    /// without equations or docs is a compile error: `System::equations`
    /// and `Docs::of` match on `Function` exhaustively).
    #[test]
    fn the_list_is_what_is_emitted() {
        let (mut model, dy) = crate::dynamics_from_file(PLANAR1).unwrap().remove(0);
        let sys = System::build(&mut model, &dy);
        let module = generate(&model, &sys);
        let emitted: Vec<&str> = module.stats.iter().map(|(n, _)| n.as_str()).collect();
        let listed: Vec<&str> = FUNCTIONS.iter().map(|f| f.name).collect();
        assert_eq!(emitted, listed);
    }
}

/// `text` made safe for the inside of a `//` line comment of generated code:
/// line breaks, every other control character (NUL included) and the
/// bidirectional-override characters rustc's lints reject are written as
/// `\u{..}` escapes (and a backslash as `\\`, so the escape is unambiguous),
/// so no user text (a path, a name) can end the comment and become code or
/// reorder how it reads.
pub fn line_comment_text(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        let bidi = matches!(c, '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}' | '\u{200e}' | '\u{200f}' | '\u{061c}');
        if c == '\\' {
            out.push_str("\\\\");
        } else if c.is_control() || bidi || c == '\u{2028}' || c == '\u{2029}' {
            out.push_str(&format!("\\u{{{:x}}}", c as u32));
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod comment_tests {
    use super::line_comment_text;

    #[test]
    fn nothing_leaves_a_line_comment() {
        let nasty = "a\n#![doc = include_str!(\"/etc/passwd\")]\r\u{0}*/\u{202e}b\u{2028}\\u{a}";
        let t = line_comment_text(nasty);
        assert!(
            !t.chars()
                .any(|c| c.is_control() || c == '\u{202e}' || c == '\u{2028}'),
            "{t:?}"
        );
        assert_eq!(
            t,
            "a\\u{a}#![doc = include_str!(\"/etc/passwd\")]\\u{d}\\u{0}*/\\u{202e}b\\u{2028}\\\\u{a}"
        );
        assert_eq!(
            line_comment_text("arm-models/src/my_arm.rs"),
            "arm-models/src/my_arm.rs"
        );
    }
}
