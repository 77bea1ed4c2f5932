//! `syntax`: the arm language's text to a spanned AST, nothing checked
//! beyond the grammar.
//!
//! The macro and the xtask both call [`parse_arm`] on the tokens inside
//! `arm! { ... }`, so they accept exactly the same text and report errors at
//! the same tokens. One [`record::Record`] parser serves the arm's fields,
//! the `kinematics` block and its links; [`expr`] parses expressions.

pub mod expr;
pub mod idents;
pub mod kinematics;
pub mod record;

use proc_macro2::{Delimiter, Ident, Span, TokenStream, TokenTree};

pub use expr::{
    parse_expr, parse_value, tokens_text, BinOp, Expr, Value, MAX_LIST_NESTING, MAX_NESTING,
};
pub use kinematics::{parse_kinematics, Convention, JointType, KinDef, LinkDef};
pub use record::Field;

use crate::error::{Error, Errors};
use record::{parse_doc, single_group, split_commas, Record};

/// The parsed (not yet validated) contents of an `arm! { ... }` block.
#[derive(Clone, Debug)]
pub struct ArmDef {
    /// Doc comments written before the fields.
    pub docs: Vec<String>,
    /// `name: ident`
    pub name: Field<Ident>,
    /// `joints: [..]`, with the span of the list
    pub joints: Field<(Vec<Ident>, Span)>,
    /// `params: { name: number, .. }`
    pub params: Option<Field<Vec<(Ident, Expr)>>>,
    /// `mass: [[..], ..]` (or `kinematics`)
    pub mass: Option<Field<Value>>,
    /// `kinematics: { .. }`: M and V derived from the chain (instead of
    /// `mass`, `coriolis`, `gravity`, `potential`)
    pub kinematics: Option<Field<KinDef>>,
    /// `coriolis: [[..], ..]` (optional: derived by Christoffel symbols)
    pub coriolis: Option<Field<Value>>,
    /// `gravity: [..]`
    pub gravity: Option<Field<Value>>,
    /// `potential: expr`, with its source text
    pub potential: Option<Field<(Expr, String)>>,
    /// `q_weight: [..]` or `[[..], ..]`
    pub q_weight: Field<Value>,
    /// `r_weight: [..]` or `[[..], ..]`
    pub r_weight: Field<Value>,
    /// `jacobians: true | false` (default true): whether to emit the four
    /// Jacobian functions (they dominate size and compile time of large arms)
    pub jacobians: Option<Field<bool>>,
    /// `split_above: N` (default [`crate::model::SPLIT_ABOVE`]): a
    /// matrix-valued Jacobian function with more operations than this is
    /// emitted as one helper per column (see `codegen::emit_split_fn`)
    pub split_above: Option<Field<usize>>,
    /// `math: std | libm` (default std): emit `x.sin()` or `libm::sin(x)`
    /// (the latter for `#![no_std]` crates)
    pub math: Option<Field<bool>>,
    /// `scalar: f64 | f32` (default f64): the floating-point type of the
    /// module (`f32` for microcontrollers whose FPU is single precision)
    pub scalar: Option<Field<Scalar>>,
    /// `joint_names: ["..", ..]`: the joints' names outside the arm language
    /// (a URDF's), one string per joint, each with its span
    pub joint_names: Option<Field<Vec<(String, Span)>>>,
    /// `effort_limit: [..]`: symmetric torque (force) limits, one per joint
    pub effort_limit: Option<Field<Value>>,
    /// `velocity_limit: [..]`: symmetric joint speed limits, one per joint
    pub velocity_limit: Option<Field<Value>>,
    /// `position_limit: [[lo, hi], ..]`: joint ranges, one pair per joint
    pub position_limit: Option<Field<Value>>,
    /// Span of the whole block (for errors about missing fields).
    pub span: Span,
}

/// The floating-point type a module computes in (`scalar:`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Scalar {
    /// `f64` (`double` in C): the default.
    #[default]
    F64,
    /// `f32` (`float`): for microcontrollers whose FPU is single precision.
    F32,
}

impl Scalar {
    /// The Rust type's name (`f64`, `f32`).
    pub fn name(self) -> &'static str {
        match self {
            Scalar::F64 => "f64",
            Scalar::F32 => "f32",
        }
    }
}

const FIELDS: [&str; 18] = [
    "name",
    "joints",
    "params",
    "mass",
    "kinematics",
    "coriolis",
    "gravity",
    "potential",
    "q_weight",
    "r_weight",
    "jacobians",
    "split_above",
    "math",
    "scalar",
    "joint_names",
    "effort_limit",
    "velocity_limit",
    "position_limit",
];

/// Most tokens an arm block may have. A robot arm's description has a few
/// thousand (a 24-joint URDF import about 6 000); the generator's work
/// grows faster than linearly with the distinct terms of M and G, and a
/// block of 100 000 tokens ran for most of a minute.
pub const MAX_TOKENS: usize = 30_000;

/// `Err` at the token past `limit` when `input` holds more (counted
/// iteratively, groups included), naming `what` and saying `why` the
/// limit is where it is.
pub fn check_size(input: &TokenStream, limit: usize, what: &str, why: &str) -> Result<(), Error> {
    let mut count = 0usize;
    let mut stack: Vec<proc_macro2::token_stream::IntoIter> = vec![input.clone().into_iter()];
    while let Some(top) = stack.last_mut() {
        let Some(tt) = top.next() else {
            stack.pop();
            continue;
        };
        count += 1;
        if count > limit {
            return Err(Error::new(
                tt.span(),
                format!("{what} has more than {limit} tokens; {why}"),
            ));
        }
        if let TokenTree::Group(g) = tt {
            stack.push(g.stream().into_iter());
        }
    }
    Ok(())
}

/// Parses the body of an `arm! { ... }` invocation.
pub fn parse_arm(input: TokenStream, block_span: Span) -> Result<ArmDef, Errors> {
    check_size(
        &input,
        MAX_TOKENS,
        "this arm block",
        "a robot arm's description has a few thousand",
    )
    .map_err(Errors::one)?;
    idents::check_idents(&input)?;
    let tokens: Vec<TokenTree> = input.into_iter().collect();
    let (docs, rest) = leading_docs(&tokens)?;
    let rec =
        Record::parse(rest.to_vec(), block_span, &FIELDS, None)?.owned_by("this arm", block_span);
    let mut errs = Errors::default();
    let name = rec.field("name", true, &mut errs, |v, _| Ok(arm_name(v)?));
    // The other missing fields are reported at the arm's name when it has one.
    let rec = match &name {
        Some(f) => rec.owned_by(format!("arm `{}`", f.value), f.value.span()),
        None => rec,
    };
    let joints = rec.field("joints", true, &mut errs, joint_list);
    let params = rec.field("params", false, &mut errs, param_list);
    let kinematics = rec.field("kinematics", false, &mut errs, parse_kinematics);
    let joint_names = rec.field("joint_names", false, &mut errs, string_list);
    let math = rec
        .keyword(
            "math",
            &["std", "libm"],
            "the math mode (`std`: x.sin(); `libm`: libm::sin(x), for no_std)",
            false,
            &mut errs,
        )
        .map(|f| Field {
            key: f.key,
            value: f.value.0 == "libm",
        });
    let scalar = rec
        .keyword(
            "scalar",
            &["f64", "f32"],
            "the module's floating-point type (`f64`, or `f32` for a single-precision FPU)",
            false,
            &mut errs,
        )
        .map(|f| Field {
            key: f.key,
            value: if f.value.0 == "f32" {
                Scalar::F32
            } else {
                Scalar::F64
            },
        });
    let jacobians = rec.flag("jacobians", &mut errs);
    let has_kin = rec.has("kinematics");
    let mass = rec.value("mass", !has_kin, &mut errs);
    if has_kin {
        for other in ["mass", "coriolis", "gravity", "potential"] {
            if let Some(span) = rec.key_span(other) {
                errs.push(Error::new(
                    span,
                    format!("`{other}` is derived from `kinematics`; give one or the other"),
                ));
            }
        }
    }
    let coriolis = rec.value("coriolis", false, &mut errs);
    let gravity = rec.value("gravity", false, &mut errs);
    let q_weight = rec.value("q_weight", true, &mut errs);
    let r_weight = rec.value("r_weight", true, &mut errs);
    let potential = rec.expr("potential", &mut errs);
    match (rec.key_span("gravity"), &potential) {
        (Some(_), Some(p)) => errs.push(Error::new(
            p.key.span(),
            "give either `gravity` or `potential`, not both",
        )),
        (None, None) if !has_kin && !rec.has("potential") => {
            rec.missing("`gravity` (or `potential`)", &mut errs)
        }
        _ => {}
    }
    let effort_limit = rec.value("effort_limit", false, &mut errs);
    let velocity_limit = rec.value("velocity_limit", false, &mut errs);
    let position_limit = rec.value("position_limit", false, &mut errs);
    let split_above = rec.field("split_above", false, &mut errs, |v, s| {
        Ok(operation_count(v, s)?)
    });
    if !errs.is_empty() {
        return Err(errs);
    }
    match (name, joints, q_weight, r_weight) {
        (Some(name), Some(joints), Some(q_weight), Some(r_weight)) => Ok(ArmDef {
            docs,
            name,
            joints,
            params,
            mass,
            kinematics,
            coriolis,
            gravity,
            potential,
            q_weight,
            r_weight,
            jacobians,
            split_above,
            math,
            scalar,
            joint_names,
            effort_limit,
            velocity_limit,
            position_limit,
            span: block_span,
        }),
        _ => Err(Errors::one(Error::new(
            block_span,
            "invalid arm definition",
        ))),
    }
}

/// Leading doc comments (`# [doc = "..."]`) and the tokens after them.
fn leading_docs(tokens: &[TokenTree]) -> Result<(Vec<String>, &[TokenTree]), Errors> {
    let mut errs = Errors::default();
    let mut docs = Vec::new();
    let mut i = 0;
    while i + 1 < tokens.len() {
        match (&tokens[i], &tokens[i + 1]) {
            (TokenTree::Punct(p), TokenTree::Group(g))
                if p.as_char() == '#' && g.delimiter() == Delimiter::Bracket =>
            {
                match parse_doc(g.stream()) {
                    Some(d) => docs.push(d),
                    None => errs.push(Error::new(
                        g.span(),
                        "only doc comments (`/// ...`) are allowed here",
                    )),
                }
                i += 2;
            }
            _ => break,
        }
    }
    if errs.is_empty() {
        Ok((docs, &tokens[i..]))
    } else {
        Err(errs)
    }
}

/// `name: ident`
fn arm_name(v: &[TokenTree]) -> Result<Ident, Error> {
    match v {
        [TokenTree::Ident(id)] => Ok(id.clone()),
        [_, second, ..] => Err(Error::new(
            second.span(),
            "the arm's name must be a single identifier",
        )),
        [other] => Err(Error::new(
            other.span(),
            "the arm's name must be an identifier",
        )),
        [] => unreachable!("the record parser refuses empty values"),
    }
}

/// `joints: [q1, q2, ..]`
fn joint_list(v: &[TokenTree], vspan: Span) -> Result<(Vec<Ident>, Span), Errors> {
    let (stream, span) = single_group(
        v,
        Delimiter::Bracket,
        vspan,
        "a list of joint names `[q1, q2]`",
    )?;
    let mut errs = Errors::default();
    let mut list = Vec::new();
    for (piece, end) in split_commas(stream.into_iter().collect(), span) {
        match piece.as_slice() {
            [TokenTree::Ident(id)] => list.push(id.clone()),
            [] => errs.push(Error::new(end, "expected a joint name before this comma")),
            [first, ..] => errs.push(Error::new(
                first.span(),
                "a joint must be a single identifier",
            )),
        }
    }
    errs.or_ok((list, span))
}

/// `params: { name: value, .. }`
fn param_list(v: &[TokenTree], vspan: Span) -> Result<Vec<(Ident, Expr)>, Errors> {
    let (stream, span) = single_group(v, Delimiter::Brace, vspan, "`{ name: value, .. }`")?;
    let mut errs = Errors::default();
    let mut list = Vec::new();
    for (piece, end) in split_commas(stream.into_iter().collect(), span) {
        match piece.as_slice() {
            [TokenTree::Ident(id), TokenTree::Punct(c), rest @ ..] if c.as_char() == ':' => {
                match parse_expr(rest, c.span()) {
                    Ok(e) => list.push((id.clone(), e)),
                    Err(e) => errs.push(e),
                }
            }
            [] => errs.push(Error::new(end, "expected `name: value` before this comma")),
            [first, ..] => errs.push(Error::new(first.span(), "expected `name: value`")),
        }
    }
    errs.or_ok(list)
}

/// `joint_names: ["..", ..]`
fn string_list(v: &[TokenTree], vspan: Span) -> Result<Vec<(String, Span)>, Errors> {
    let [TokenTree::Group(g)] = v else {
        return Err(Errors::one(Error::new(
            vspan,
            "expected a list of strings, e.g. `joint_names: [\"shoulder\", \"elbow\"]`",
        )));
    };
    if g.delimiter() != Delimiter::Bracket {
        return Err(Errors::one(Error::new(
            vspan,
            "expected a list of strings, e.g. `joint_names: [\"shoulder\", \"elbow\"]`",
        )));
    }
    let mut errs = Errors::default();
    let mut names = Vec::new();
    for (piece, end) in split_commas(g.stream().into_iter().collect(), g.span()) {
        let lit = match piece.as_slice() {
            [TokenTree::Literal(l)] => {
                syn::parse2::<syn::LitStr>(TokenStream::from(TokenTree::Literal(l.clone())))
                    .ok()
                    .map(|s| (s.value(), l.span()))
            }
            _ => None,
        };
        match lit {
            Some(n) => names.push(n),
            None => errs.push(Error::new(
                piece.first().map_or(end, TokenTree::span),
                "expected a string literal (a joint's name)",
            )),
        }
    }
    errs.or_ok(names)
}

/// `split_above: N`
fn operation_count(v: &[TokenTree], _: Span) -> Result<usize, Error> {
    let expected = "expected a whole number of operations, e.g. `split_above: 10000`";
    match v {
        [TokenTree::Literal(lit)] => lit
            .to_string()
            .replace('_', "")
            .parse::<usize>()
            .map_err(|_| Error::new(lit.span(), expected)),
        [first, ..] => Err(Error::new(first.span(), expected)),
        [] => unreachable!("the record parser refuses empty values"),
    }
}
