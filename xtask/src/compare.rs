//! `cargo xtask compare NAME`: holds a hand derivation (a `.hand` file, see
//! `arm-models/hand/cylindrical.hand` for the format) against the generated
//! equations of the model, entry by entry, and, for every mismatch, monomial
//! by monomial in the entries of S.
//!
//! Both sides are built in the model's expression arena: the generated side
//! with its parameters and weights replaced by their exact default values and
//! x_ref by the hand file's `reference`, the hand side from its text. They
//! are compared numerically at random states (q ∈ [0.1, 2.5], q̇ ∈ [-2, 2],
//! S ∈ [-1, 1], t ∈ [0, 20]):
//! - `exact`: |gen − hand| ≤ 1e-12 · (Σ|terms|) at every state,
//! - `rounding`: ≤ 1e-2 · (Σ|terms|), where Σ|terms| is the larger of the two
//!   sides' sums of the magnitudes of their additive terms, so cancellation
//!   cannot inflate the error and the printed constants' precision explains it,
//! - `MISMATCH` otherwise.
//!
//! Ṡ is a polynomial of degree two in S and u one of degree one, so for them
//! the coefficients of 1, S_k and S_k·S_l are compared the same way, one by
//! one, and the entry's verdict is the worst of its coefficients' (a wrong
//! small term cannot hide behind the large R⁻¹ terms); every monomial whose
//! coefficients mismatch is printed with both coefficients.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use proc_macro2::{TokenStream, TokenTree};
use riccati_core::expr::{Ctx, Evaluator, Id, Node, Sym};
use riccati_core::model::Model;
use riccati_core::rational::Rational;
use riccati_core::resolve;
use riccati_core::syntax::{parse_expr, parse_value, Expr, Value};
use riccati_core::system::{names, packed_index, System};
use riccati_core::{Dynamics, Error};

use crate::TaskError;

/// Samples per comparison.
pub const SAMPLES: usize = 200;

/// How a hand-derived entry relates to the generated one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verdict {
    /// equal to 1e-12 of the terms' magnitudes
    Exact,
    /// within 1e-2 of the terms' magnitudes
    Rounding,
    /// anything else
    Mismatch,
}

impl Verdict {
    /// The table's word.
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Exact => "exact",
            Verdict::Rounding => "rounding",
            Verdict::Mismatch => "MISMATCH",
        }
    }

    fn of(err: f64) -> Verdict {
        if err <= 1e-12 {
            Verdict::Exact
        } else if err <= 1e-2 {
            Verdict::Rounding
        } else {
            Verdict::Mismatch
        }
    }
}

/// One differing monomial of a mismatched entry.
#[derive(Clone, Debug)]
pub struct MonomialDiff {
    /// `1`, `S14` or `S14·S45`
    pub monomial: String,
    /// its coefficient in the generated entry
    pub generated: String,
    /// its coefficient in the hand-derived entry
    pub hand: String,
}

/// One row of the comparison table.
#[derive(Clone, Debug)]
pub struct Row {
    /// `A44`, `dS12`, `u1`, …
    pub entry: String,
    /// max |gen − hand| / max(|gen|, |hand|)
    pub rel_error: f64,
    /// max |gen − hand| / Σ|terms|
    pub term_error: f64,
    /// the verdict (from `term_error`)
    pub verdict: Verdict,
    /// both sides, as text (for mismatches)
    pub generated: String,
    /// the hand side as text
    pub hand: String,
    /// differing monomials (mismatches of Ṡ and u)
    pub monomials: Vec<MonomialDiff>,
}

/// The whole comparison.
pub struct Comparison {
    /// model name
    pub model: String,
    /// hand file as given
    pub hand_file: String,
    /// rows in table order
    pub rows: Vec<Row>,
}

fn err_at(file: &str, line: usize, col: usize, msg: impl AsRef<str>) -> String {
    format!("{file}:{line}:{col}: {}", msg.as_ref())
}

fn span_col(span: proc_macro2::Span) -> usize {
    span.start().column + 1
}

struct HandLine {
    line: usize,
    kind: HandKind,
}

enum HandKind {
    Let(String, Expr),
    Matrix(String, Value, proc_macro2::Span),
    Control(usize, Expr),
    Riccati(Expr, Expr),
}

struct Parsed {
    model: Option<(String, usize)>,
    reference: Option<(Vec<Expr>, usize, proc_macro2::Span)>,
    lines: Vec<HandLine>,
}

fn split_eq(tokens: &[TokenTree]) -> Option<(Vec<TokenTree>, Vec<TokenTree>)> {
    let pos = tokens
        .iter()
        .position(|t| matches!(t, TokenTree::Punct(p) if p.as_char() == '='))?;
    Some((tokens[..pos].to_vec(), tokens[pos + 1..].to_vec()))
}

fn parse_hand(text: &str, file: &str) -> Result<Parsed, Vec<String>> {
    let mut errs = Vec::new();
    let mut out = Parsed {
        model: None,
        reference: None,
        lines: Vec::new(),
    };
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let trimmed = raw.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        match raw.parse::<TokenStream>() {
            Ok(ts) => {
                let tokens: Vec<TokenTree> = ts.into_iter().collect();
                if tokens.is_empty() {
                    // only a `//` or `/* */` comment
                    continue;
                }
                let at =
                    |span: proc_macro2::Span, msg: String| err_at(file, line, span_col(span), msg);
                errs.extend(hand_line(&tokens, line, &mut out, &at));
            }
            Err(e) => errs.push(err_at(
                file,
                line,
                span_col(e.span()),
                format!("cannot read this line: {e}"),
            )),
        }
    }
    if errs.is_empty() {
        Ok(out)
    } else {
        Err(errs)
    }
}

type At<'a> = dyn Fn(proc_macro2::Span, String) -> String + 'a;

/// One non-empty line of a hand file into `out`; its errors, located by `at`.
fn hand_line(tokens: &[TokenTree], line: usize, out: &mut Parsed, at: &At<'_>) -> Vec<String> {
    let eol = tokens
        .last()
        .map(TokenTree::span)
        .unwrap_or_else(proc_macro2::Span::call_site);
    let Some(head) = tokens.first() else {
        return vec![];
    };
    let first = match head {
        TokenTree::Ident(id) => Some(id.to_string()),
        _ => None,
    };
    let colon = matches!(tokens.get(1), Some(TokenTree::Punct(p)) if p.as_char() == ':');
    let expr = |t: &[TokenTree]| parse_expr(t, eol).map_err(|e| at(e.span, e.message));
    let kind = match first.as_deref() {
        Some("model") if colon => {
            return match tokens.get(2..) {
                Some([TokenTree::Ident(id)]) => {
                    out.model = Some((id.to_string(), line));
                    vec![]
                }
                _ => vec![at(tokens[0].span(), "expected `model: NAME`".into())],
            }
        }
        Some("reference") if colon => return reference_line(tokens, line, out, at),
        Some("let") => match (tokens.get(1), tokens.get(2)) {
            (Some(TokenTree::Ident(id)), Some(TokenTree::Punct(p))) if p.as_char() == '=' => {
                expr(&tokens[3..]).map(|e| HandKind::Let(id.to_string(), e))
            }
            _ => Err(at(tokens[0].span(), "expected `let NAME = expr`".into())),
        },
        _ => match split_eq(tokens) {
            None => Err(at(
                tokens[0].span(),
                "expected an equation `lhs = rhs`".into(),
            )),
            Some((lhs, rhs)) => equation_line(&lhs, &rhs, eol, at),
        },
    };
    match kind {
        Ok(kind) => {
            out.lines.push(HandLine { line, kind });
            vec![]
        }
        Err(e) => vec![e],
    }
}

/// `reference: [x_d1(t), ..]`
fn reference_line(tokens: &[TokenTree], line: usize, out: &mut Parsed, at: &At<'_>) -> Vec<String> {
    match parse_value(&tokens[2..], tokens[1].span()) {
        Ok(Value::List(items, span)) => {
            let mut errs = Vec::new();
            let mut exprs = Vec::new();
            for it in items {
                match it {
                    Value::Expr(e, _) => exprs.push(e),
                    Value::List(_, s) => errs.push(at(s, "expected an expression of t".into())),
                }
            }
            out.reference = Some((exprs, line, span));
            errs
        }
        Ok(v) => vec![at(v.span(), "expected `reference: [x_d1(t), ..]`".into())],
        Err(e) => vec![at(e.span, e.message)],
    }
}

/// `M = [..]` (or C, G, A, B), `uK = expr`, or a Riccati equation.
fn equation_line(
    lhs: &[TokenTree],
    rhs: &[TokenTree],
    eol: proc_macro2::Span,
    at: &At<'_>,
) -> Result<HandKind, String> {
    let expr = |t: &[TokenTree]| parse_expr(t, eol).map_err(|e| at(e.span, e.message));
    if let [TokenTree::Ident(id)] = lhs {
        let name = id.to_string();
        if ["M", "C", "G", "A", "B"].contains(&name.as_str()) {
            return parse_value(rhs, id.span())
                .map(|v| HandKind::Matrix(name, v, id.span()))
                .map_err(|e| at(e.span, e.message));
        }
        if let Some(k) = name.strip_prefix('u').and_then(|k| k.parse::<usize>().ok()) {
            return expr(rhs).map(|e| HandKind::Control(k, e));
        }
    }
    let l = expr(lhs)?;
    let r = expr(rhs)?;
    Ok(HandKind::Riccati(l, r))
}

/// `S14` → (0, 3); `S1_10` → (0, 9); 1-based in the text.
fn s_index(name: &str, prefix: &str) -> Option<(usize, usize)> {
    let rest = name.strip_prefix(prefix)?;
    let (i, j) = if let Some((a, b)) = rest.split_once('_') {
        (a.parse().ok()?, b.parse().ok()?)
    } else if rest.len() == 2 && rest.chars().all(|c| c.is_ascii_digit()) {
        (rest[..1].parse().ok()?, rest[1..].parse().ok()?)
    } else {
        return None;
    };
    Some((i, j))
}

/// A mistake in one line of a hand file: its column and what is wrong.
type LineError = (usize, String);

struct Resolver<'a> {
    lets: &'a HashMap<String, Id>,
    known: &'a HashMap<String, Id>,
    s: &'a [Id],
    state: usize,
    unknown: Option<Sym>,
}

impl<'a> Resolver<'a> {
    fn new(
        lets: &'a HashMap<String, Id>,
        known: &'a HashMap<String, Id>,
        s: &'a [Id],
        state: usize,
    ) -> Resolver<'a> {
        Resolver {
            lets,
            known,
            s,
            state,
            unknown: None,
        }
    }

    /// `e` lowered with this line's names.
    fn lower(&mut self, ctx: &mut Ctx, e: &Expr) -> Result<Id, LineError> {
        resolve::lower(ctx, e, self).map_err(|er| (span_col(er.span), er.message))
    }
}

impl resolve::Names for Resolver<'_> {
    fn resolve(&mut self, ctx: &mut Ctx, id: &proc_macro2::Ident) -> Result<Id, Error> {
        let name = id.to_string();
        let at = |msg: String| Error::new(id.span(), msg);
        if let Some(&v) = self.lets.get(&name).or_else(|| self.known.get(&name)) {
            return Ok(v);
        }
        if name == "t" {
            return Ok(ctx.named("t"));
        }
        for (prefix, is_unknown) in [("dS", true), ("S", false)] {
            let Some((i, j)) = s_index(&name, prefix) else {
                continue;
            };
            if i < 1 || j < 1 || i > self.state || j > self.state {
                return Err(at(format!(
                    "there is no entry `{name}`: S is {n}×{n} for this model (indices 1..={n})",
                    n = self.state
                )));
            }
            let k = packed_index(i - 1, j - 1, self.state);
            if !is_unknown {
                return Ok(self.s[k]);
            }
            let sym = ctx.symbol(&format!("dS{k}"));
            if self.unknown.is_some_and(|u| u != sym) {
                return Err(at("a Riccati equation must contain exactly one dSij".into()));
            }
            self.unknown = Some(sym);
            return Ok(ctx.var(sym));
        }
        Err(at(format!("unknown symbol `{name}`: expected a joint, a velocity, a parameter, Sij, t or a `let` name")))
    }
}

/// The exact rational of a parameter or weight default (its shortest
/// decimal text, sign included), or an error at where it is written.
fn exact_default(
    v: f64,
    what: &str,
    at: proc_macro2::Span,
) -> Result<Rational, riccati_core::Error> {
    let magnitude = Rational::parse_decimal(&format!("{:?}", v.abs()));
    let exact = magnitude.and_then(|r| if v < 0.0 { r.checked_neg() } else { Some(r) });
    exact.ok_or_else(|| {
        riccati_core::Error::new(
            at,
            format!(
                "{what} = {v:?} has no exact rational form for the comparison (too many digits or out of range); round it in the model"
            ),
        )
    })
}

/// Additive terms of an expression (a single term unless it is a sum).
fn terms(ctx: &mut Ctx, e: Id) -> Vec<Id> {
    match ctx.node(e).clone() {
        Node::Add(c, ts) => {
            let mut out = vec![ctx.num(c)];
            for (t, w) in ts.iter() {
                out.push(ctx.scale(*t, *w));
            }
            out
        }
        _ => vec![e],
    }
}

/// Max errors of `a` vs `b` over the samples: (relative, relative to term magnitudes).
fn errors(ctx: &mut Ctx, a: Id, b: Id, envs: &[Vec<f64>]) -> (f64, f64) {
    let ta = terms(ctx, a);
    let tb = terms(ctx, b);
    let mut outs = vec![a, b];
    outs.extend(&ta);
    outs.extend(&tb);
    let ev = Evaluator::new(ctx, &outs);
    let (mut rel, mut term) = (0.0f64, 0.0f64);
    for env in envs {
        let v = ev.eval(env);
        let d = (v[0] - v[1]).abs();
        if d == 0.0 {
            continue;
        }
        let sa: f64 = v[2..2 + ta.len()].iter().map(|x| x.abs()).sum();
        let sb: f64 = v[2 + ta.len()..].iter().map(|x| x.abs()).sum();
        rel = rel.max(d / v[0].abs().max(v[1].abs()).max(f64::MIN_POSITIVE));
        term = term.max(d / sa.max(sb).max(f64::MIN_POSITIVE));
        if !d.is_finite() {
            rel = f64::INFINITY;
            term = f64::INFINITY;
        }
    }
    (rel, term)
}

/// Coefficients of 1, S_k and S_k·S_l in `e` (degree ≤ 2 in S).
fn coefficients(ctx: &mut Ctx, e: Id, s: &[Id], names: &[String]) -> Vec<(String, Id)> {
    let syms: Vec<Sym> = s
        .iter()
        .map(|&id| ctx.as_sym(id).expect("S entries are symbols"))
        .collect();
    let zero = ctx.int(0);
    let at_zero: HashMap<Sym, Id> = syms.iter().map(|&x| (x, zero)).collect();
    let mut out = Vec::new();
    let c0 = ctx.substitute(e, &at_zero);
    out.push(("1".to_string(), c0));
    let half = Rational::new(1, 2).expect("1/2");
    for k in 0..syms.len() {
        let dk = ctx.diff(e, syms[k]);
        let ck = ctx.substitute(dk, &at_zero);
        out.push((names[k].clone(), ck));
        for l in k..syms.len() {
            let dkl = ctx.diff(dk, syms[l]);
            let c = if k == l { ctx.scale(dkl, half) } else { dkl };
            let c = ctx.substitute(c, &at_zero);
            out.push((format!("{}·{}", names[k], names[l]), c));
        }
    }
    out
}

/// Runs the comparison of `hand_path` against `model` (validated model text).
pub fn compare(
    mut model: Model,
    model_label: &str,
    hand_text: &str,
    hand_label: &str,
) -> Result<Comparison, TaskError> {
    let parsed =
        parse_hand(hand_text, hand_label).map_err(|e| TaskError::BadInput(e.join("\n")))?;
    match &parsed.model {
        Some((name, line)) if *name != model.name => {
            return Err(TaskError::BadInput(err_at(
                hand_label,
                *line,
                1,
                format!("this file derives `{name}`, not `{}`", model.name),
            )))
        }
        None => {
            return Err(TaskError::BadInput(err_at(
                hand_label,
                1,
                1,
                "missing `model: NAME` line",
            )))
        }
        _ => {}
    }
    let dy: Dynamics = riccati_core::opt::optimize(&mut model)
        .map_err(|e| TaskError::BadInput(e.render(model_label)))?;
    let sys = System::build(&mut model, &dy);
    let (mut subst, known) = exact_defaults(&mut model, &sys)
        .map_err(|e| TaskError::BadInput(riccati_core::Errors::one(e).render(model_label)))?;
    let hand = Hand::read(&mut model, &sys, &parsed, &known, hand_text, hand_label)?;
    // Generated side, numeric; x_ref = reference(t).
    let ctx = &mut model.ctx;
    for (i, &id) in sys.x_ref.iter().enumerate() {
        if let (Some(s), Some(&r)) = (ctx.as_sym(id), hand.reference.get(i)) {
            subst.insert(s, r);
        }
    }
    let entries = paired_entries(ctx, &dy, &sys, &hand, &subst, model.q.len());
    let envs = sample_states(ctx, &model.q, &model.dq, &sys);
    let rows = judge(ctx, entries, &envs, &sys);
    Ok(Comparison {
        model: model.name.clone(),
        hand_file: hand_label.to_string(),
        rows,
    })
}

/// Symbols replaced by constants (or by the reference trajectory).
type Substitution = HashMap<Sym, Id>;

/// The generated side's parameters and weights by their exact defaults
/// (symbol → constant), and the names a hand file may use (joints,
/// velocities, parameters as those constants).
fn exact_defaults(
    model: &mut Model,
    sys: &System,
) -> Result<(Substitution, HashMap<String, Id>), riccati_core::Error> {
    let ctx = &mut model.ctx;
    let mut subst: HashMap<Sym, Id> = HashMap::new();
    for (i, (name, v)) in model.params.iter().enumerate() {
        let at = model.param_spans.get(i).copied().unwrap_or(model.span);
        let c = ctx.num(exact_default(*v, &format!("parameter `{name}`"), at)?);
        if let Some(s) = ctx.as_sym(model.p[i]) {
            subst.insert(s, c);
        }
    }
    for (ids, w, at) in [
        (&sys.q_weight, &model.q_weight, model.weight_spans[0]),
        (&sys.r_weight, &model.r_weight, model.weight_spans[1]),
    ] {
        let dense = w.dense();
        for (i, row) in ids.iter().enumerate() {
            for (j, &id) in row.iter().enumerate() {
                if let Some(s) = ctx.as_sym(id) {
                    let c = ctx.num(exact_default(
                        dense[i][j],
                        &format!("weight entry ({}, {})", i + 1, j + 1),
                        at,
                    )?);
                    subst.insert(s, c);
                }
            }
        }
    }
    let mut known: HashMap<String, Id> = HashMap::new();
    for (i, j) in model.joints.iter().enumerate() {
        known.insert(j.clone(), model.q[i]);
        known.insert(format!("d{j}"), model.dq[i]);
    }
    for (i, (name, _)) in model.params.iter().enumerate() {
        known.insert(
            name.clone(),
            subst[&ctx.as_sym(model.p[i]).expect("param symbol")],
        );
    }
    Ok((subst, known))
}

/// The hand derivation, lowered: its matrices, Riccati equations
/// (solved for their dSij), controls and reference.
struct Hand {
    matrices: HashMap<String, (Vec<Vec<Id>>, usize)>,
    riccati: HashMap<usize, (Id, usize)>,
    controls: HashMap<usize, (Id, usize)>,
    reference: Vec<Id>,
    errs: Vec<String>,
}

impl Hand {
    /// Lowers every line of `parsed`; all errors of all lines, then the
    /// missing entries, are reported together.
    fn read(
        model: &mut Model,
        sys: &System,
        parsed: &Parsed,
        known: &HashMap<String, Id>,
        hand_text: &str,
        hand_label: &str,
    ) -> Result<Hand, TaskError> {
        let n = model.dof();
        let ns = 2 * n;
        let ctx = &mut model.ctx;
        let mut hand = Hand {
            matrices: HashMap::new(),
            riccati: HashMap::new(),
            controls: HashMap::new(),
            reference: Vec::new(),
            errs: Vec::new(),
        };
        let mut lets: HashMap<String, Id> = HashMap::new();
        if let Some((refs, line, span)) = &parsed.reference {
            if refs.len() != ns {
                hand.errs.push(err_at(
                    hand_label,
                    *line,
                    span_col(*span),
                    format!("reference must have {ns} entries (x_d of the {ns} states)"),
                ));
            }
            for e in refs {
                match Resolver::new(&lets, known, &sys.s_packed, ns).lower(ctx, e) {
                    Ok(id) => hand.reference.push(id),
                    Err((col, msg)) => hand.errs.push(err_at(hand_label, *line, col, msg)),
                }
            }
        }
        for hl in &parsed.lines {
            let mut r = Resolver::new(&lets, known, &sys.s_packed, ns);
            let result = match &hl.kind {
                HandKind::Let(name, e) => match r.lower(ctx, e) {
                    Ok(id) => {
                        lets.insert(name.clone(), id);
                        Ok(())
                    }
                    Err(e) => Err(vec![e]),
                },
                HandKind::Matrix(name, v, span) => {
                    hand.matrix(ctx, &mut r, name, v, n, hl.line, span_col(*span))
                }
                HandKind::Control(k, e) => hand.control(ctx, &mut r, *k, e, n, hl.line),
                HandKind::Riccati(l, rhs) => hand.equation(ctx, &mut r, l, rhs, hl.line),
            };
            for (col, msg) in result.err().into_iter().flatten() {
                hand.errs.push(err_at(hand_label, hl.line, col, msg));
            }
        }
        hand.check_complete(ctx, parsed, ns, hand_text, hand_label);
        if hand.errs.is_empty() {
            Ok(hand)
        } else {
            Err(TaskError::BadInput(hand.errs.join("\n")))
        }
    }

    /// `M`, `C`, `G`, `A` or `B`, checked against the model's shape (a
    /// shape error at `col`, the name's column).
    #[allow(clippy::too_many_arguments)]
    fn matrix(
        &mut self,
        ctx: &mut Ctx,
        r: &mut Resolver<'_>,
        name: &str,
        v: &Value,
        n: usize,
        line: usize,
        col: usize,
    ) -> Result<(), Vec<LineError>> {
        let ns = 2 * n;
        let (rows, cols) = match name {
            "M" | "C" => (n, n),
            "G" => (n, 0),
            "A" => (ns, ns),
            _ => (ns, n),
        };
        let shape_err = || {
            let what = if cols == 0 {
                format!("a list of {rows}")
            } else {
                format!("{rows}×{cols}")
            };
            vec![(col, format!("{name} must be {what} for this model"))]
        };
        let list = match v {
            Value::List(items, _) if items.len() == rows => items,
            _ => return Err(shape_err()),
        };
        let mut m = Vec::new();
        let mut errs = Vec::new();
        for item in list {
            let row: Vec<&Expr> = match (item, cols) {
                (Value::Expr(e, _), 0) => vec![e],
                (Value::List(es, _), c) if c > 0 && es.len() == c => es
                    .iter()
                    .filter_map(|x| match x {
                        Value::Expr(e, _) => Some(e),
                        _ => None,
                    })
                    .collect(),
                _ => return Err(shape_err()),
            };
            if row.len() != cols.max(1) {
                return Err(shape_err());
            }
            let mut ids = Vec::new();
            for e in row {
                match r.lower(ctx, e) {
                    Ok(id) => ids.push(id),
                    Err(e) => errs.push(e),
                }
            }
            m.push(ids);
        }
        if self.matrices.insert(name.to_string(), (m, line)).is_some() {
            errs.push((col, format!("{name} is given twice")));
        }
        if errs.is_empty() {
            Ok(())
        } else {
            Err(errs)
        }
    }

    /// `uK = expr`.
    fn control(
        &mut self,
        ctx: &mut Ctx,
        r: &mut Resolver<'_>,
        k: usize,
        e: &Expr,
        n: usize,
        line: usize,
    ) -> Result<(), Vec<LineError>> {
        if k < 1 || k > n {
            return Err(vec![(
                1,
                format!("there is no input u{k}: this model has u1..u{n}"),
            )]);
        }
        let id = r.lower(ctx, e).map_err(|e| vec![e])?;
        if self.controls.insert(k - 1, (id, line)).is_some() {
            return Err(vec![(1, format!("u{k} is given twice"))]);
        }
        Ok(())
    }

    /// `lhs = rhs` holding one dSij linearly: solved for it.
    fn equation(
        &mut self,
        ctx: &mut Ctx,
        r: &mut Resolver<'_>,
        l: &Expr,
        rhs: &Expr,
        line: usize,
    ) -> Result<(), Vec<LineError>> {
        let fail = |msg: &str| Err(vec![(1, msg.to_string())]);
        let lo = r.lower(ctx, l).map_err(|e| vec![e])?;
        let ro = r.lower(ctx, rhs).map_err(|e| vec![e])?;
        let Some(unknown) = r.unknown else {
            return fail("an equation must define u1.., M, C, G, A, B or contain one dSij");
        };
        let eq = ctx.sub(lo, ro);
        let coef = ctx.diff(eq, unknown);
        let Some(c) = ctx.as_const(coef).filter(|c| !c.is_zero()) else {
            return fail("dSij must appear linearly with a constant coefficient");
        };
        let zero = ctx.int(0);
        let rest = ctx.substitute(eq, &HashMap::from([(unknown, zero)]));
        let neg = ctx.neg(rest);
        let sdot = ctx.scale(neg, c.recip().expect("non-zero"));
        let k: usize = ctx.symbol_name(unknown)[2..].parse().expect("dS index");
        if self.riccati.insert(k, (sdot, line)).is_some() {
            return fail("this dSij is given twice");
        }
        Ok(())
    }

    /// Missing entries, reported only when every line was understood (so a
    /// mistake in a line does not also read as its entry missing), and
    /// exact faults.
    fn check_complete(
        &mut self,
        ctx: &mut Ctx,
        parsed: &Parsed,
        ns: usize,
        hand_text: &str,
        hand_label: &str,
    ) {
        let end = hand_text.lines().count().max(1);
        let at_end = |msg: String| err_at(hand_label, end, 1, msg);
        let complete = self.errs.is_empty();
        for i in 0..ns {
            for j in i..ns {
                let k = packed_index(i, j, ns);
                if complete && !self.riccati.contains_key(&k) {
                    self.errs.push(at_end(format!(
                        "missing entry: no equation for dS{}",
                        &names::s(i, j, ns)[1..]
                    )));
                }
            }
        }
        for k in 0..ns / 2 {
            if complete && !self.controls.contains_key(&k) {
                self.errs
                    .push(at_end(format!("missing entry: no equation for u{}", k + 1)));
            }
        }
        if !self.controls.is_empty() && self.reference.is_empty() && parsed.reference.is_none() {
            self.errs.push(at_end(
                "u needs the reference trajectory: add `reference: [..]`".into(),
            ));
        }
        if let Some(f) = ctx.take_fault() {
            self.errs.push(at_end(f));
        }
    }
}

/// (entry, generated, hand, polynomial in S) for every entry the hand file
/// gives, the generated side with the parameters and reference substituted.
fn paired_entries(
    ctx: &mut Ctx,
    dy: &Dynamics,
    sys: &System,
    hand: &Hand,
    subst: &HashMap<Sym, Id>,
    n: usize,
) -> Vec<(String, Id, Id, bool)> {
    let ns = 2 * n;
    let gen = |ctx: &mut Ctx, e: Id| {
        let e = ctx.substitute(e, subst);
        ctx.strip_shares(e)
    };
    let mut entries: Vec<(String, Id, Id, bool)> = Vec::new();
    let gravity: Vec<Vec<Id>> = dy.gravity.iter().map(|&g| vec![g]).collect();
    let order = [
        ("M", &dy.mass),
        ("C", &dy.coriolis),
        ("G", &gravity),
        ("A", &sys.a),
        ("B", &sys.b),
    ];
    for (name, m) in order {
        let Some((h, _)) = hand.matrices.get(name) else {
            continue;
        };
        for (i, row) in m.iter().enumerate() {
            for (j, &e) in row.iter().enumerate() {
                let label = if name == "G" {
                    format!("G{}", i + 1)
                } else {
                    format!("{name}{}{}", i + 1, j + 1)
                };
                entries.push((label, gen(ctx, e), h[i][j], false));
            }
        }
    }
    for i in 0..ns {
        for j in i..ns {
            let k = packed_index(i, j, ns);
            let label = format!("dS{}", &names::s(i, j, ns)[1..]);
            entries.push((label, gen(ctx, sys.riccati[k]), hand.riccati[&k].0, true));
        }
    }
    for k in 0..n {
        entries.push((
            format!("u{}", k + 1),
            gen(ctx, sys.control[k]),
            hand.controls[&k].0,
            true,
        ));
    }
    entries
}

/// [`SAMPLES`] deterministic evaluation environments: q ∈ [0.1, 2.5],
/// q̇ ∈ [−2, 2], S entries ∈ [−1, 1], t ∈ [0, 20].
fn sample_states(ctx: &mut Ctx, q: &[Id], dq: &[Id], sys: &System) -> Vec<Vec<f64>> {
    let mut rng = riccati_core::rng::Rng::new(0x2545_F491_4F6C_DD1D);
    let mut uniform = |lo: f64, hi: f64| rng.uniform(lo, hi);
    let t_sym = ctx.symbol("t");
    let syms = |ids: &[Id]| -> Vec<Sym> {
        ids.iter()
            .map(|&id| ctx.as_sym(id).expect("a symbol"))
            .collect()
    };
    let (s_syms, q_syms, dq_syms) = (syms(&sys.s_packed), syms(q), syms(dq));
    (0..SAMPLES)
        .map(|_| {
            let mut env = vec![f64::NAN; ctx.symbol_count()];
            for s in &q_syms {
                env[s.index()] = uniform(0.1, 2.5);
            }
            for s in &dq_syms {
                env[s.index()] = uniform(-2.0, 2.0);
            }
            for s in &s_syms {
                env[s.index()] = uniform(-1.0, 1.0);
            }
            env[t_sym.index()] = uniform(0.0, 20.0);
            env
        })
        .collect()
}

/// The verdict of every entry; for Ṡ and u (polynomials in S) the worst of
/// their coefficients', so a wrong small term cannot hide behind large ones.
fn judge(
    ctx: &mut Ctx,
    entries: Vec<(String, Id, Id, bool)>,
    envs: &[Vec<f64>],
    sys: &System,
) -> Vec<Row> {
    let ns = sys.x_ref.len();
    let s_names: Vec<String> = (0..ns)
        .flat_map(|i| (i..ns).map(move |j| names::s(i, j, ns)))
        .collect();
    let mut rows = Vec::new();
    for (entry, g, h, poly) in entries {
        let (rel, term) = errors(ctx, g, h, envs);
        let mut verdict = Verdict::of(term);
        let mut monomials = Vec::new();
        if poly {
            let cg = coefficients(ctx, g, &sys.s_packed, &s_names);
            let ch = coefficients(ctx, h, &sys.s_packed, &s_names);
            for ((mono, a), (_, b)) in cg.into_iter().zip(ch) {
                if a == b {
                    continue;
                }
                let (_, e) = errors(ctx, a, b, envs);
                let v = Verdict::of(e);
                verdict = verdict.max(v);
                if v == Verdict::Mismatch {
                    monomials.push(MonomialDiff {
                        monomial: mono,
                        generated: ctx.display_decimal(a),
                        hand: ctx.display_decimal(b),
                    });
                }
            }
        }
        rows.push(Row {
            entry,
            rel_error: rel,
            term_error: term,
            verdict,
            generated: ctx.display_decimal(g),
            hand: ctx.display_decimal(h),
            monomials,
        });
    }
    rows
}

impl Comparison {
    /// How many entries got each verdict: exact, rounding, mismatch.
    pub fn counts(&self) -> [usize; 3] {
        let count = |v: Verdict| self.rows.iter().filter(|r| r.verdict == v).count();
        [
            count(Verdict::Exact),
            count(Verdict::Rounding),
            count(Verdict::Mismatch),
        ]
    }

    /// The summary other tools read (`target/compare/NAME.json`): the model,
    /// the hand file and the counts of [`Comparison::counts`].
    pub fn summary_json(&self) -> String {
        let [exact, rounding, mismatch] = self.counts();
        let quoted = riccati_core::export::string;
        format!(
            "{{\"model\": {}, \"hand_file\": {}, \"entries\": {}, \"exact\": {exact}, \"rounding\": {rounding}, \"mismatch\": {mismatch}}}\n",
            quoted(&self.model),
            quoted(&self.hand_file),
            self.rows.len()
        )
    }

    /// Writes `target/compare/NAME.md` and `NAME.json`.
    fn write_reports(&self, name: &str) -> Result<(), TaskError> {
        let out = crate::workspace_root().join("target/compare");
        crate::write_atomic(&out.join(format!("{name}.md")), &self.render())?;
        crate::write_atomic(&out.join(format!("{name}.json")), &self.summary_json())
    }

    /// The report: a markdown table, then every mismatch in detail.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let count = |v: Verdict| self.rows.iter().filter(|r| r.verdict == v).count();
        let _ = writeln!(
            s,
            "# {}: generated equations vs {}\n",
            self.model, self.hand_file
        );
        let _ = writeln!(
            s,
            "{} entries: {} exact, {} rounding, {} MISMATCH. Errors are maxima over {SAMPLES} random states \
             (q ∈ [0.1, 2.5], q̇ ∈ [-2, 2], S ∈ [-1, 1], t ∈ [0, 20]); the verdict uses the error relative to \
             the sum of the magnitudes of the entry's terms (exact ≤ 1e-12, rounding ≤ 1e-2), for Ṡ and u \
             coefficient by coefficient in the entries of S (the worst coefficient decides).\n",
            self.rows.len(),
            count(Verdict::Exact),
            count(Verdict::Rounding),
            count(Verdict::Mismatch)
        );
        let _ = writeln!(
            s,
            "| entry | max rel error | max error / Σ\\|terms\\| | verdict |"
        );
        let _ = writeln!(s, "|---|---|---|---|");
        for r in &self.rows {
            let _ = writeln!(
                s,
                "| {} | {:.2e} | {:.2e} | {} |",
                r.entry,
                r.rel_error,
                r.term_error,
                r.verdict.word()
            );
        }
        let loose: Vec<&Row> = self
            .rows
            .iter()
            .filter(|r| r.verdict == Verdict::Rounding && r.term_error > 2e-3)
            .collect();
        if !loose.is_empty() {
            let _ = writeln!(
                s,
                "\nNote: printed constants with 3 or more significant digits explain relative errors up to about 2e-3; \
                 these `rounding` entries exceed that and may hide a misprinted constant: {}.",
                loose
                    .iter()
                    .map(|r| format!("{} ({:.1e})", r.entry, r.term_error))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        let mismatches: Vec<&Row> = self
            .rows
            .iter()
            .filter(|r| r.verdict == Verdict::Mismatch)
            .collect();
        if !mismatches.is_empty() {
            let _ = writeln!(s, "\n## Mismatches\n");
        }
        for r in mismatches {
            let _ = writeln!(s, "### {}\n", r.entry);
            if r.monomials.is_empty() {
                let _ = writeln!(
                    s,
                    "- generated: `{}`\n- hand:      `{}`\n",
                    r.generated, r.hand
                );
            } else {
                let _ = writeln!(
                    s,
                    "| monomial | generated coefficient | hand-derived coefficient |"
                );
                let _ = writeln!(s, "|---|---|---|");
                for m in &r.monomials {
                    let _ = writeln!(s, "| {} | `{}` | `{}` |", m.monomial, m.generated, m.hand);
                }
                let _ = writeln!(s);
            }
        }
        s
    }

    /// `entry verdict` lines (the snapshot format).
    pub fn verdicts(&self) -> String {
        self.rows
            .iter()
            .map(|r| format!("{} {}\n", r.entry, r.verdict.word()))
            .collect()
    }
}

/// Loads model `name` from arm-models and compares it with `hand` (default
/// `arm-models/hand/<name>.hand`), writing `target/compare/<name>.md` and
/// its summary `<name>.json`.
pub fn compare_model(name: &str, hand: Option<&Path>) -> Result<Comparison, TaskError> {
    let root = crate::workspace_root();
    let mut found = None;
    for file in crate::model_files(&root)? {
        let text = std::fs::read_to_string(&file)
            .map_err(|e| TaskError::Other(format!("{}: {e}", file.display())))?;
        let label = file
            .strip_prefix(&root)
            .unwrap_or(&file)
            .display()
            .to_string();
        let models = riccati_core::models_from_file(&text)
            .map_err(|e| TaskError::BadInput(e.render(&label)))?;
        if let Some(m) = models.into_iter().find(|m| m.name == name) {
            found = Some((m, label));
            break;
        }
    }
    let (model, model_label) = found
        .ok_or_else(|| TaskError::Other(format!("no model named `{name}` in arm-models/src")))?;
    let default_hand = root.join("arm-models/hand").join(format!("{name}.hand"));
    let hand_path = hand.map(Path::to_path_buf).unwrap_or(default_hand);
    let hand_text = std::fs::read_to_string(&hand_path)
        .map_err(|e| TaskError::Other(format!("{}: {e}", hand_path.display())))?;
    let label = hand_path
        .strip_prefix(&root)
        .unwrap_or(&hand_path)
        .display()
        .to_string();
    let cmp = compare(model, &model_label, &hand_text, &label)?;
    cmp.write_reports(name)?;
    Ok(cmp)
}

/// Compares the arm of a model file anywhere (`compare --model FILE --hand
/// FILE`): the file's one arm, or of several the one the hand file's
/// `model:` line names. The report goes to target/compare/NAME.md (and
/// NAME.json).
pub fn compare_file(model_file: &Path, hand_file: &Path) -> Result<Comparison, TaskError> {
    let label = model_file.display().to_string();
    let text = crate::read_text(model_file, &label)?;
    let mut models =
        riccati_core::models_from_file(&text).map_err(|e| TaskError::BadInput(e.render(&label)))?;
    let hand_label = hand_file.display().to_string();
    let hand_text = crate::read_text(hand_file, &hand_label)?;
    let wanted = hand_text.lines().find_map(|l| {
        l.trim()
            .strip_prefix("model:")
            .map(|n| n.trim().to_string())
    });
    let k = match &wanted {
        Some(w) => models.iter().position(|m| m.name == *w).unwrap_or(0),
        None => 0,
    };
    let model = models.swap_remove(k);
    let name = model.name.clone();
    let cmp = compare(model, &label, &hand_text, &hand_label)?;
    cmp.write_reports(&name)?;
    Ok(cmp)
}
