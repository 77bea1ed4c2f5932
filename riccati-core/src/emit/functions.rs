//! The one list of the functions every generated module has.
//!
//! Everything else is derived from [`FUNCTIONS`]: the signatures the emitter
//! writes, `generated/src/function.rs` (the `Function` enum and the
//! `impl_arm!` macro of the slice-based view, written by `cargo xtask
//! generate`), the `functions` field of the JSON export
//! ([`crate::export::functions`]) that
//! `tests/casadi/verify.py` and `codegen.py` read, and the benchmark's list.
//! Adding a function is a [`Function`] variant, its entry here (in the
//! enum's order, which a test holds), its equations in
//! `crate::system::System::equations` and its docs in the emitter; both
//! match on [`Function`] exhaustively, so a function without them does not
//! compile.

use std::fmt::Write as _;

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

/// A size of the generated module.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    /// `DOF`, the joints.
    Dof,
    /// `STATE`, 2·DOF.
    State,
    /// `RICCATI`, the packed entries of S.
    Riccati,
}

impl Dim {
    /// The constant's name in the generated module.
    pub fn name(self) -> &'static str {
        match self {
            Dim::Dof => "DOF",
            Dim::State => "STATE",
            Dim::Riccati => "RICCATI",
        }
    }
}

/// What an argument holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArgKind {
    /// The joint positions q.
    Q,
    /// The joint velocities q̇.
    Dq,
    /// A vector multiplied by M or C (`v`), or the accelerations q̈ of
    /// `inverse_dynamics` (`qdd`), multiplied by M.
    V,
    /// The state x = [q, q̇].
    X,
    /// The input u.
    U,
    /// The reference state x_ref.
    XRef,
    /// The packed S.
    S,
    /// A packed direction δs in the space of S.
    Ds,
}

/// One argument: its name, what it holds and its length (`p: &Params` is
/// every function's first).
#[derive(Clone, Copy, Debug)]
pub struct Arg {
    /// The argument's name.
    pub name: &'static str,
    /// What it holds.
    pub kind: ArgKind,
    /// `&[f64; len]`.
    pub len: Dim,
}

/// Every generated function, by identity (the order of [`FUNCTIONS`]). Code
/// that needs a function's equations or docs matches on this, exhaustively:
/// a function added here without them does not compile.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Function {
    /// M(q)
    MassMatrix,
    /// C(q, q̇)
    CoriolisMatrix,
    /// G(q)
    Gravity,
    /// C(q, q̇)·v
    CoriolisTimes,
    /// M(q)·v
    MassTimes,
    /// M(q)·q̈ + C(q, q̇)·q̇ + G(q)
    InverseDynamics,
    /// A(x), B(x)
    StateMatrices,
    /// ẋ
    Dynamics,
    /// Ṡ, packed
    RiccatiRhs,
    /// u
    Control,
    /// ∂Ṡ/∂s
    RiccatiJacobianS,
    /// (∂Ṡ/∂s)·δs
    RiccatiJacobianSTimes,
    /// ∂Ṡ/∂x
    RiccatiJacobianX,
    /// (∂ẋ/∂x, ∂ẋ/∂u)
    DynamicsJacobian,
    /// ∂u/∂x
    ControlJacobian,
}

impl Function {
    /// Its entry of [`FUNCTIONS`].
    pub fn def(self) -> &'static FunctionDef {
        &FUNCTIONS[self as usize]
    }
}

/// One returned array: `[f64; rows]` when `cols` is `None`, else `[[f64; cols]; rows]`.
#[derive(Clone, Copy, Debug)]
pub struct Output {
    /// The part's name in a pair (`A` of `state_matrices`), empty for a single result.
    pub part: &'static str,
    /// Rows (the length of a vector).
    pub rows: Dim,
    /// Columns of a matrix.
    pub cols: Option<Dim>,
}

/// One generated function.
#[derive(Clone, Copy, Debug)]
pub struct FunctionDef {
    /// Which function this is.
    pub id: Function,
    /// The function's name.
    pub name: &'static str,
    /// Its arguments after `p: &Params`.
    pub args: &'static [Arg],
    /// Its result: one array, or a pair of them.
    pub outputs: &'static [Output],
    /// Whether it is a Jacobian (absent with `jacobians: false`).
    pub jacobian: bool,
    /// Whether `cargo xtask bench` times it against CasADi's C.
    pub benchmarked: bool,
    /// What it computes, in a few words (for the docs).
    pub summary: &'static str,
}

const fn arg(name: &'static str, kind: ArgKind, len: Dim) -> Arg {
    Arg { name, kind, len }
}

const fn vector(rows: Dim) -> Output {
    Output {
        part: "",
        rows,
        cols: None,
    }
}

const fn matrix(part: &'static str, rows: Dim, cols: Dim) -> Output {
    Output {
        part,
        rows,
        cols: Some(cols),
    }
}

const fn function(
    id: Function,
    name: &'static str,
    args: &'static [Arg],
    outputs: &'static [Output],
    [jacobian, benchmarked]: [bool; 2],
    summary: &'static str,
) -> FunctionDef {
    FunctionDef {
        id,
        name,
        args,
        outputs,
        jacobian,
        benchmarked,
        summary,
    }
}

const PLAIN: [bool; 2] = [false, false];
const TIMED: [bool; 2] = [false, true];
const JACOBIAN: [bool; 2] = [true, false];
const TIMED_JACOBIAN: [bool; 2] = [true, true];

use Dim::{Dof, Riccati, State};

const Q: Arg = arg("q", ArgKind::Q, Dof);
const DQ: Arg = arg("dq", ArgKind::Dq, Dof);
const V: Arg = arg("v", ArgKind::V, Dof);
const QDD: Arg = arg("qdd", ArgKind::V, Dof);
const X: Arg = arg("x", ArgKind::X, State);
const U: Arg = arg("u", ArgKind::U, Dof);
const X_REF: Arg = arg("x_ref", ArgKind::XRef, State);
const S: Arg = arg("s", ArgKind::S, Riccati);
const DS: Arg = arg("ds", ArgKind::Ds, Riccati);

/// Every generated function, in the order of the module.
pub const FUNCTIONS: &[FunctionDef] = &[
    function(
        Function::MassMatrix,
        "mass_matrix",
        &[Q],
        &[matrix("", Dof, Dof)],
        PLAIN,
        "M(q)",
    ),
    function(
        Function::CoriolisMatrix,
        "coriolis_matrix",
        &[Q, DQ],
        &[matrix("", Dof, Dof)],
        PLAIN,
        "C(q, q̇)",
    ),
    function(
        Function::Gravity,
        "gravity",
        &[Q],
        &[vector(Dof)],
        PLAIN,
        "G(q)",
    ),
    function(
        Function::CoriolisTimes,
        "coriolis_times",
        &[Q, DQ, V],
        &[vector(Dof)],
        PLAIN,
        "C(q, q̇)·v",
    ),
    function(
        Function::MassTimes,
        "mass_times",
        &[Q, V],
        &[vector(Dof)],
        PLAIN,
        "M(q)·v",
    ),
    function(
        Function::InverseDynamics,
        "inverse_dynamics",
        &[Q, DQ, QDD],
        &[vector(Dof)],
        PLAIN,
        "M(q)·q̈ + C(q, q̇)·q̇ + G(q), the torque that gives the accelerations q̈",
    ),
    function(
        Function::StateMatrices,
        "state_matrices",
        &[X],
        &[matrix("A", State, State), matrix("B", State, Dof)],
        PLAIN,
        "A(x), B(x) of eq. 7",
    ),
    function(
        Function::Dynamics,
        "dynamics",
        &[X, U],
        &[vector(State)],
        TIMED,
        "ẋ of eq. 6",
    ),
    function(
        Function::RiccatiRhs,
        "riccati_rhs",
        &[X, S],
        &[vector(Riccati)],
        TIMED,
        "Ṡ of eq. 21, packed",
    ),
    function(
        Function::Control,
        "control",
        &[X, X_REF, S],
        &[vector(Dof)],
        TIMED,
        "u of eq. 33",
    ),
    function(
        Function::RiccatiJacobianS,
        "riccati_jacobian_s",
        &[X, S],
        &[matrix("", Riccati, Riccati)],
        TIMED_JACOBIAN,
        "∂Ṡ/∂s (packed s)",
    ),
    function(
        Function::RiccatiJacobianSTimes,
        "riccati_jacobian_s_times",
        &[X, S, DS],
        &[vector(Riccati)],
        TIMED_JACOBIAN,
        "(∂Ṡ/∂s)·ds without forming ∂Ṡ/∂s (packed s, ds)",
    ),
    function(
        Function::RiccatiJacobianX,
        "riccati_jacobian_x",
        &[X, S],
        &[matrix("", Riccati, State)],
        JACOBIAN,
        "∂Ṡ/∂x",
    ),
    function(
        Function::DynamicsJacobian,
        "dynamics_jacobian",
        &[X, U],
        &[matrix("x", State, State), matrix("u", State, Dof)],
        JACOBIAN,
        "(∂ẋ/∂x, ∂ẋ/∂u)",
    ),
    function(
        Function::ControlJacobian,
        "control_jacobian",
        &[X, X_REF, S],
        &[matrix("", Dof, State)],
        JACOBIAN,
        "∂u/∂x",
    ),
];

impl FunctionDef {
    /// Whether it takes an argument of this kind.
    pub fn takes(&self, kind: ArgKind) -> bool {
        self.args.iter().any(|a| a.kind == kind)
    }

    /// The name of one output in reports and exports: the function's name,
    /// or `name.part` for a part of a pair.
    pub fn output_name(&self, o: &Output) -> String {
        if o.part.is_empty() {
            self.name.to_string()
        } else {
            format!("{}.{}", self.name, o.part)
        }
    }
}

fn dim(d: Dim) -> TokenStream {
    let id = format_ident!("{}", d.name());
    quote!(#id)
}

/// The arguments (`p: &Params` first) and the result type of a listed
/// function over the scalar `t`: what the emitter declares, and what
/// [`signature`] writes into the docs.
pub fn signature_tokens(
    f: &FunctionDef,
    t: &TokenStream,
) -> (Vec<(&'static str, TokenStream)>, TokenStream) {
    let mut args = vec![("p", quote!(&Params))];
    for a in f.args {
        let len = dim(a.len);
        args.push((a.name, quote!(&[#t; #len])));
    }
    let ty = |o: &Output| {
        let rows = dim(o.rows);
        match o.cols {
            Some(c) => {
                let cols = dim(c);
                quote!([[#t; #cols]; #rows])
            }
            None => quote!([#t; #rows]),
        }
    };
    let ret = match f.outputs {
        [one] => ty(one),
        many => {
            let tys = many.iter().map(ty);
            quote!((#(#tys),*))
        }
    };
    (args, ret)
}

/// The Rust signature of a listed function, as the module declares it in
/// f64 (rendered from [`signature_tokens`], with rustfmt's spacing).
pub fn signature(f: &FunctionDef) -> String {
    let (args, ret) = signature_tokens(f, &quote!(f64));
    let args: Vec<String> = args
        .iter()
        .map(|(name, ty)| format!("{name}: {}", spaced(ty)))
        .collect();
    format!(
        "pub fn {}({}) -> {};",
        f.name,
        args.join(", "),
        spaced(&ret)
    )
}

/// A type's tokens as rustfmt spaces them: `&[[f64; N]; M]`, `(A, B)`.
fn spaced(ty: &TokenStream) -> String {
    let mut s = ty.to_string();
    for (from, to) in [
        (" ;", ";"),
        (" ,", ","),
        ("& ", "&"),
        ("[ ", "["),
        (" ]", "]"),
        ("( ", "("),
        (" )", ")"),
    ] {
        s = s.replace(from, to);
    }
    s
}

/// The signature block of docs/generated-api.md: every listed function,
/// the Jacobians last, each with its summary.
pub fn signatures_markdown() -> String {
    let mut out = String::from("```rust\n");
    for jac in [false, true] {
        if jac {
            out.push_str("// Jacobians (absent with `jacobians: false`); structural zeros are literal 0.0:\n");
        }
        for f in FUNCTIONS.iter().filter(|f| f.jacobian == jac) {
            let _ = writeln!(out, "{}  // {}", signature(f), f.summary);
        }
    }
    out.push_str("```\n");
    out
}

fn camel(s: &str) -> String {
    s.split(['_', '.'])
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map_or(String::new(), |f| f.to_uppercase().chain(c).collect())
        })
        .collect()
}

/// `generated/src/function.rs`: the `Function` enum of the slice-based view
/// (one variant per output) and the `impl_arm!` macro that dispatches it.
pub fn view_source() -> String {
    let mut variants = String::new();
    let mut all = String::new();
    let mut names = String::new();
    let mut jac = Vec::new();
    let mut arms = String::new();
    let mut count = 0;
    for f in FUNCTIONS {
        let call_args: Vec<String> = f
            .args
            .iter()
            .map(|a| match (a.kind, a.name) {
                (_, "q" | "dq" | "x") => a.name.to_string(),
                // the slice view's u is the vector of either kind
                (ArgKind::V, _) => "u()?".to_string(),
                (_, other) => format!("{other}()?"),
            })
            .collect();
        for (k, o) in f.outputs.iter().enumerate() {
            let v = camel(&f.output_name(o));
            count += 1;
            let _ = writeln!(variants, "    /// `{}`", f.output_name(o));
            let _ = writeln!(variants, "    {v},");
            let _ = writeln!(all, "        Function::{v},");
            let _ = writeln!(
                names,
                "            Function::{v} => \"{}\",",
                f.output_name(o)
            );
            if f.jacobian {
                jac.push(format!("Function::{v}"));
            }
            let call = format!("m::{}(p, {})", f.name, call_args.join(", "));
            let value = match (f.outputs.len() > 1, o.cols.is_some()) {
                (true, _) => format!("flatten(&{call}.{k})"),
                (false, true) => format!("flatten(&{call})"),
                (false, false) => format!("{call}.to_vec()"),
            };
            let value = if f.jacobian {
                format!("$crate::impl_arm!(@jac $jac, {value})")
            } else {
                value
            };
            let _ = writeln!(arms, "                    Function::{v} => {value},");
        }
    }
    format!(
        r#"// @generated by `cargo xtask generate` from riccati_core::emit::functions::FUNCTIONS. Do not edit by hand.
//! The generated functions as seen by the slice-based view: one
//! [`Function`] per output (matrices are flattened row-major), and
//! [`impl_arm!`](crate::impl_arm) which dispatches them to a module.

/// A generated function's output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Function {{
{variants}}}

impl Function {{
    /// Every output of every function, in the order of the module.
    pub const ALL: [Function; {count}] = [
{all}    ];

    /// Whether this is one of the Jacobian functions (absent with `jacobians: false`).
    pub fn is_jacobian(self) -> bool {{
        matches!(
            self,
            {jac}
        )
    }}

    /// The name used in reports (`state_matrices.A` for a part of a pair).
    pub fn name(self) -> &'static str {{
        match self {{
{names}        }}
    }}
}}

{impl_arm}"#,
        jac = jac.join("\n                | "),
        impl_arm = impl_arm_source(&arms),
    )
}

/// The `impl_arm!` macro of `generated/src/function.rs`, with `arms`, the
/// match arms of its `eval`.
fn impl_arm_source(arms: &str) -> String {
    format!(
        r#"/// Implements [`Arm`](crate::arm::Arm) for a generated module:
/// `impl_arm!(Cylindrical, cylindrical, true);` (the last argument: whether
/// it has the Jacobian functions).
#[macro_export]
macro_rules! impl_arm {{
    (@jac true, $e:expr) => {{
        $e
    }};
    (@jac false, $e:expr) => {{
        return None
    }};
    ($ty:ident, $m:ident) => {{
        $crate::impl_arm!($ty, $m, true);
    }};
    ($ty:ident, $m:ident, $jac:tt) => {{
        #[doc = concat!("`crate::", stringify!($m), "` as an [`Arm`](crate::arm::Arm).")]
        pub struct $ty;

        impl $crate::arm::Arm for $ty {{
            const NAME: &'static str = stringify!($m);
            const DOF: usize = $crate::$m::DOF;
            const STATE: usize = $crate::$m::STATE;
            const RICCATI: usize = $crate::$m::RICCATI;
            type Params = $crate::$m::Params;

            fn eval(
                p: &Self::Params,
                f: $crate::arm::Function,
                i: &$crate::arm::Inputs<'_>,
            ) -> Option<Vec<f64>> {{
                use $crate::arm::{{flatten, Function}};
                use $crate::$m as m;
                let x: &[f64; m::STATE] = i.x.try_into().ok()?;
                let q: &[f64; m::DOF] = i.x.get(..m::DOF)?.try_into().ok()?;
                let dq: &[f64; m::DOF] = i.x.get(m::DOF..)?.try_into().ok()?;
                let x_ref = || -> Option<&[f64; m::STATE]> {{ i.x_ref.try_into().ok() }};
                let u = || -> Option<&[f64; m::DOF]> {{ i.u.try_into().ok() }};
                let s = || -> Option<&[f64; m::RICCATI]> {{ i.s.try_into().ok() }};
                let ds = || -> Option<&[f64; m::RICCATI]> {{ i.ds.try_into().ok() }};
                // read only by a Jacobian function (absent with `jacobians: false`)
                let _ = &ds;
                Some(match f {{
{arms}                }})
            }}
        }}
    }};
}}
"#
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_function_is_its_own_entry() {
        for (k, f) in FUNCTIONS.iter().enumerate() {
            assert_eq!(f.id as usize, k, "{}", f.name);
            assert_eq!(f.id.def().name, f.name);
        }
    }
}
