//! Emission of unrolled Rust from DAG outputs, with common-subexpression
//! elimination and operation counting.
//!
//! CSE: every non-leaf node reachable from a function's outputs that is used
//! more than once (a base raised to a power ≥ 2 counts as two uses) is bound
//! once, in id order (children first), with `let tN = ...;`; everything else
//! is inlined at its single use. Because of hash-consing, equal
//! subexpressions are one node, so this binds each of them exactly once.
//! The operation count is taken while emitting, so it is the number of
//! floating-point operations in the emitted text (add/sub, mul, div, neg,
//! elementary-function calls).

use std::collections::{HashMap, HashSet};

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use super::ir::{Expr, Let, Place, Rust};
use crate::expr::{Ctx, Id, Node, Sym};
use crate::opt::cost::node_cost;
pub use crate::opt::cost::{op_estimate, shared_nodes, OpCount};
use crate::opt::cost::{reachable_until, shared_nodes_until};
use crate::rational::Rational;

/// How a symbol reaches a generated function.
#[derive(Clone, Debug)]
pub enum Input {
    /// Bound once at the top: `let name = init;`.
    Local {
        /// The local's name.
        name: String,
        /// Its initialiser, e.g. `x[1]`.
        init: Place,
        /// The function argument it reads.
        arg: &'static str,
    },
    /// Used in place, e.g. `p.m23`.
    Inline {
        /// The place.
        expr: Place,
        /// The function argument it reads.
        arg: &'static str,
    },
}

impl Input {
    fn arg(&self) -> &'static str {
        match self {
            Input::Local { arg, .. } | Input::Inline { arg, .. } => arg,
        }
    }
}

pub use crate::system::Shape;

/// One generated function: its item tokens and operation count.
pub struct EmittedFn {
    /// Function name.
    pub name: String,
    /// The `pub fn` item.
    pub tokens: TokenStream,
    /// Operations in its body.
    pub ops: OpCount,
}

/// Everything needed to emit one function.
pub struct FnSpec<'a> {
    /// Function name.
    pub name: &'a str,
    /// Doc comment lines.
    pub doc: Vec<String>,
    /// Arguments `(name, type)`, in order.
    pub args: Vec<(&'static str, TokenStream)>,
    /// Return type.
    pub ret: TokenStream,
    /// What it returns.
    pub shape: Shape,
    /// How the Rust text is spelled: its scalar, and elementary functions
    /// as `libm::f(x)` instead of `x.f()` (`math: libm`).
    pub rust: Rust,
    /// Above this many operations the body is emitted as a chain of
    /// helper functions of about this size each ([`segmented_body`]).
    pub segment_above: usize,
}

#[derive(Clone, Copy, PartialEq, PartialOrd)]
enum Prec {
    Sum,
    Prod,
    Atom,
}

struct Emitter<'a> {
    ctx: &'a Ctx,
    /// `None` when only counting: symbols are emitted as a placeholder.
    inputs: Option<&'a HashMap<Sym, Input>>,
    bound: HashMap<Id, Expr>,
    ops: OpCount,
    /// Sums fold their products into the module's `fma(a, b, acc)`
    /// (std modules; see [`fma_helper`]).
    fma: bool,
    /// `let`s that the expression being emitted reads (the first links of
    /// long fused chains), to be placed before its own statement.
    stmts: Vec<Let>,
    /// Fused chains cut into `let`s so far (names `t{k}_f`).
    chains: usize,
}

/// Fused terms nested in one expression at most; a longer chain continues
/// in a `let` (`let tK_f = ..; let tK_f = fma(.., tK_f);`), which keeps the
/// source flat (prettyplease indents every nested call) at no cost.
const FMA_NESTING: usize = 3;

/// Operands of one `+ -` or `* /` chain at most; a longer chain continues
/// in a `let` (the same `tK_f` names): the parsers and printers of the text
/// recurse once per operand (a sum of 20 000 parameters overflowed the
/// generator's stack in prettyplease).
const MAX_CHAIN: usize = 128;

impl Emitter<'_> {
    /// `acc` bound to a fresh `let tK_f` when it has grown to [`MAX_CHAIN`]
    /// operands (`len`, reset), else `acc` itself.
    fn spill(&mut self, acc: Expr, len: &mut usize) -> Expr {
        *len += 1;
        if *len < MAX_CHAIN {
            return acc;
        }
        *len = 0;
        let name = format!("t{}_f", self.chains);
        self.chains += 1;
        self.stmts.push(Let {
            name: name.clone(),
            value: acc,
        });
        Expr::Place(Place::Local(name))
    }
}

/// The helper every std module defines: `a·b + c` in one rounding where the
/// target has fused multiply-add, else exactly `a * b + c`, the expression
/// the plain emitter writes (so a build without FMA computes the same bits).
pub fn fma_helper(how: Rust) -> TokenStream {
    let t = how.ty();
    let doc = format!(
        " `a·b + c`: one fused multiply-add (`{}::mul_add`) where the target",
        how.scalar.name()
    );
    quote! {
        #[doc = #doc]
        /// has FMA (`-C target-cpu=native` on current x86-64; every aarch64),
        /// else `a * b + c` with its two roundings.
        #[inline(always)]
        #[allow(dead_code)]
        fn fma(a: #t, b: #t, c: #t) -> #t {
            #[cfg(any(target_feature = "fma", target_arch = "aarch64"))]
            {
                a.mul_add(b, c)
            }
            #[cfg(not(any(target_feature = "fma", target_arch = "aarch64")))]
            {
                a * b + c
            }
        }
    }
}

fn paren(e: Expr, prec: Prec, need: Prec) -> Expr {
    if prec < need {
        Expr::Paren(Box::new(e))
    } else {
        e
    }
}

/// `a * b` (or `a / b`) as the text's one flat chain: a product on either
/// side that is not parenthesised continues it.
fn chain(a: Expr, divide: bool, b: Expr) -> Expr {
    match b {
        Expr::Prod(first, rest) => {
            let mut out = a.times(divide, *first);
            for (d, f) in rest {
                out = out.times(d, f);
            }
            out
        }
        b => a.times(divide, b),
    }
}

impl Emitter<'_> {
    fn emit(&mut self, id: Id) -> (Expr, Prec) {
        if let Some(e) = self.bound.get(&id) {
            return (e.clone(), Prec::Atom);
        }
        match self.ctx.node(id).clone() {
            Node::Const(r) => {
                if r.is_negative() {
                    self.ops.neg += 1;
                    (Expr::Neg(Box::new(Expr::Lit(r.abs()))), Prec::Prod)
                } else {
                    (Expr::Lit(r), Prec::Atom)
                }
            }
            Node::Sym(s) => match self.inputs.map(|m| m.get(&s)) {
                None => (Expr::Place(Place::Local("v".into())), Prec::Atom),
                Some(input) => match input {
                    Some(Input::Local { name, .. }) => {
                        (Expr::Place(Place::Local(name.clone())), Prec::Atom)
                    }
                    Some(Input::Inline { expr, .. }) => (Expr::Place(expr.clone()), Prec::Atom),
                    None => panic!(
                        "internal error: symbol `{}` has no input in this function",
                        self.ctx.symbol_name(s)
                    ),
                },
            },
            Node::Add(c, ts) => self.emit_sum(c, &ts),
            Node::Mul(fs) => self.emit_product(&fs),
            Node::Func(f, a) => {
                self.ops.call += 1;
                // the argument, emitted (and its operations counted) once
                let (arg, paren) = match self.ctx.as_const(a) {
                    Some(r) => {
                        let l = Expr::Typed(r.abs());
                        let t = if r.is_negative() {
                            Expr::Paren(Box::new(Expr::Neg(Box::new(l))))
                        } else {
                            l
                        };
                        (t, false)
                    }
                    None => {
                        let (t, p) = self.emit(a);
                        (t, p < Prec::Atom)
                    }
                };
                (
                    Expr::Call {
                        f,
                        arg: Box::new(arg),
                        paren,
                    },
                    Prec::Atom,
                )
            }
            Node::Share(a) => self.emit(a),
        }
    }

    fn emit_sum(&mut self, c: Rational, ts: &[(Id, Rational)]) -> (Expr, Prec) {
        // (negative?, expression) per term; the first positive term leads.
        let mut parts: Vec<(bool, Expr)> = Vec::new();
        for (t, w) in ts {
            let mag = w.abs();
            let body = if mag.is_one() {
                let (e, p) = self.emit(*t);
                paren(e, p, Prec::Prod)
            } else {
                self.ops.mul += 1;
                let (e, p) = self.emit(*t);
                chain(Expr::Lit(mag), false, paren(e, p, Prec::Prod))
            };
            parts.push((w.is_negative(), body));
        }
        if !c.is_zero() {
            let constant = (c.is_negative(), Expr::Lit(c.abs()));
            if c.is_negative() || parts.iter().any(|(neg, _)| !neg) {
                parts.push(constant);
            } else {
                parts.insert(0, constant);
            }
        }
        if let Some(k) = parts.iter().position(|(neg, _)| !neg) {
            let lead = parts.remove(k);
            parts.insert(0, lead);
        }
        if self.fma && parts.len() >= 2 {
            return self.fused_sum(&parts);
        }
        let mut out: Option<Expr> = None;
        let mut len = 0;
        for (neg, body) in parts.iter().cloned() {
            out = Some(match out {
                None if neg => {
                    self.ops.neg += 1;
                    Expr::Neg(Box::new(body))
                }
                None => body,
                Some(acc) => {
                    self.ops.add += 1;
                    let acc = self.spill(acc, &mut len);
                    acc.plus(neg, body)
                }
            });
        }
        // A lone positive part is a product; a lone negated one (`-a * b`)
        // binds like a sum, so it is parenthesised as a factor or after
        // another minus (never `--a`; this arises for a shared negation).
        let prec = if parts.len() == 1 && !parts[0].0 {
            Prec::Prod
        } else {
            Prec::Sum
        };
        (out.unwrap_or(Expr::Lit(Rational::ZERO)), prec)
    }

    /// The sum of `parts` (lead first, as [`Emitter::emit_sum`] orders them)
    /// evaluated in the same order, each product `l * r` after the lead
    /// folded in as `fma(±l, r, acc)` (and a leading product followed by a
    /// plain term as `fma(l, r, ±term)`). Without FMA every call is
    /// `l * r + acc`, bit for bit the plain sum; the operation count is the
    /// plain sum's.
    fn fused_sum(&mut self, parts: &[(bool, Expr)]) -> (Expr, Prec) {
        let mut len = 0;
        let (neg0, b0) = &parts[0];
        let mut rest = &parts[1..];
        let mut depth = 0;
        let mut prec = Prec::Sum;
        let mut acc = match (b0.split_product(), parts[1].1.split_product()) {
            (Some((l, r)), None) if !neg0 => {
                self.ops.add += 1;
                let (neg1, b1) = &parts[1];
                rest = &parts[2..];
                depth = 1;
                prec = Prec::Atom;
                let c = if *neg1 {
                    Expr::Neg(Box::new(b1.clone()))
                } else {
                    b1.clone().unparen()
                };
                Expr::Fma(Box::new(l), Box::new(r), Box::new(c))
            }
            _ if *neg0 => {
                self.ops.neg += 1;
                Expr::Neg(Box::new(b0.clone()))
            }
            _ => b0.clone().unparen(),
        };
        for (neg, b) in rest {
            self.ops.add += 1;
            match b.split_product() {
                Some((l, r)) => {
                    if depth == FMA_NESTING {
                        let name = format!("t{}_f", self.chains);
                        self.chains += 1;
                        self.stmts.push(Let {
                            name: name.clone(),
                            value: acc,
                        });
                        acc = Expr::Place(Place::Local(name));
                        depth = 0;
                    }
                    // `split_product` drops the parentheses around a sum
                    // factor (an argument needs none); a minus before it
                    // needs them back: −(a + b)·r, not −a + b
                    let l = match (*neg, l) {
                        (true, sum @ Expr::Sum(..)) => {
                            Expr::Neg(Box::new(Expr::Paren(Box::new(sum))))
                        }
                        (true, l) => Expr::Neg(Box::new(l)),
                        (false, l) => l,
                    };
                    acc = Expr::Fma(Box::new(l), Box::new(r), Box::new(acc));
                    depth += 1;
                    len = 0;
                    prec = Prec::Atom;
                }
                None => {
                    acc = self.spill(acc, &mut len).plus(*neg, b.clone());
                    prec = Prec::Sum;
                }
            }
        }
        (acc, prec)
    }

    /// `b^k` for `k ≥ 1`, as a product chain (or `powi` beyond 4).
    fn emit_power(&mut self, b: Id, k: i32) -> (Expr, Prec) {
        let (e, p) = self.emit(b);
        let e = paren(e, p, Prec::Atom);
        if k == 1 {
            return (e, Prec::Atom);
        }
        if k > 4 {
            self.ops.call += 1;
            return (Expr::Powi(Box::new(e), k), Prec::Atom);
        }
        self.ops.mul += (k - 1) as usize;
        let mut out = e.clone();
        for _ in 1..k {
            out = out.times(false, e.clone());
        }
        (out, Prec::Prod)
    }

    fn emit_product(&mut self, fs: &[(Id, i32)]) -> (Expr, Prec) {
        let mut num = Vec::new();
        let mut den = Vec::new();
        for (b, k) in fs {
            let part = self.emit_power(*b, k.abs());
            if *k > 0 {
                num.push(part);
            } else {
                den.push(part);
            }
        }
        let join = |this: &mut Self, parts: Vec<(Expr, Prec)>| -> (Expr, Prec) {
            let single = parts.len() == 1;
            let mut out: Option<Expr> = None;
            let mut prec = Prec::Prod;
            let mut len = 0;
            for (e, p) in parts {
                if single {
                    prec = p;
                }
                let e = paren(e, p, Prec::Prod);
                out = Some(match out {
                    None => e,
                    Some(acc) => {
                        this.ops.mul += 1;
                        let acc = this.spill(acc, &mut len);
                        chain(acc, false, e)
                    }
                });
            }
            (out.unwrap_or(Expr::Lit(Rational::ONE)), prec)
        };
        let (n, np) = if num.is_empty() {
            (Expr::Lit(Rational::ONE), Prec::Atom)
        } else {
            join(self, num)
        };
        if den.is_empty() {
            return (n, np);
        }
        let (d, dp) = join(self, den);
        self.ops.div += 1;
        let d = paren(d, dp, Prec::Atom);
        (chain(n, true, d), Prec::Prod)
    }
}

/// The exact count of [`op_estimate`]'s quantity, by running the emitter
/// with placeholder symbols (slower; for tests).
pub fn op_count(ctx: &Ctx, roots: &[Id]) -> usize {
    emit_body(ctx, None, "op_count", roots, &HashMap::new(), false)
        .ops
        .total()
}

/// The body of one function in the emission IR: `let`s for its inputs and
/// shared nodes, and the expressions of its outputs.
pub struct Body {
    /// The statements, in order.
    pub lets: Vec<Let>,
    /// The outputs, in emission order.
    pub outs: Vec<Expr>,
    /// The arguments the body reads (`w`: an earlier part's results).
    pub used_args: Vec<&'static str>,
    /// Its operations.
    pub ops: OpCount,
    /// Rust statements before `lets`: the calls of a segmented body's
    /// helpers.
    pub prelude: TokenStream,
    /// The same calls in C.
    pub prelude_c: String,
}

impl Body {
    /// The statements as Rust.
    fn rust_lets(&self, how: Rust) -> TokenStream {
        let mut out = self.prelude.clone();
        out.extend(self.lets.iter().map(|l| l.to_rust(how)));
        out
    }

    /// The outputs as Rust.
    fn rust_outs(&self, how: Rust) -> Vec<TokenStream> {
        self.outs.iter().map(|e| e.to_rust(how)).collect()
    }
}

/// Emits `outputs` with the nodes of `pre` already available as the given
/// expressions (not recomputed, not looked into). Without `inputs` symbols
/// become a placeholder (for counting only).
pub fn emit_body(
    ctx: &Ctx,
    inputs: Option<&HashMap<Sym, Input>>,
    fname: &str,
    outputs: &[Id],
    pre: &HashMap<Id, Expr>,
    libm: bool,
) -> Body {
    let stop: HashSet<Id> = pre.keys().copied().collect();
    let mut em = Emitter {
        ctx,
        inputs,
        bound: pre.clone(),
        ops: OpCount::default(),
        fma: !libm,
        stmts: Vec::new(),
        chains: 0,
    };
    let mut lets: Vec<Let> = Vec::new();
    // Inputs bound as locals, in symbol order.
    let mut used_args: Vec<&'static str> = Vec::new();
    let reached = reachable_until(ctx, outputs, &stop);
    let reads_pre = reached.iter().any(|id| stop.contains(id));
    let mut syms: Vec<Sym> = reached
        .into_iter()
        .filter(|id| !stop.contains(id))
        .filter_map(|id| ctx.as_sym(id))
        .collect();
    syms.sort();
    for s in syms {
        let Some(inputs) = inputs else { break };
        let input = inputs.get(&s).unwrap_or_else(|| {
            panic!(
                "internal error: `{}` is not an input of `{}`",
                ctx.symbol_name(s),
                fname
            )
        });
        if !used_args.contains(&input.arg()) {
            used_args.push(input.arg());
        }
        if let Input::Local { name, init, .. } = input {
            lets.push(Let {
                name: name.clone(),
                value: Expr::Place(init.clone()),
            });
        }
    }
    for (temps, id) in shared_nodes_until(ctx, outputs, &stop)
        .into_iter()
        .enumerate()
    {
        let (e, _) = em.emit(id);
        let name = format!("t{temps}");
        lets.append(&mut em.stmts);
        lets.push(Let {
            name: name.clone(),
            value: e,
        });
        em.bound.insert(id, Expr::Place(Place::Local(name)));
    }
    let outs = outputs.iter().map(|&o| em.emit(o).0).collect();
    lets.append(&mut em.stmts);
    if reads_pre {
        used_args.push("w");
    }
    Body {
        lets,
        outs,
        used_args,
        ops: em.ops,
        prelude: TokenStream::new(),
        prelude_c: String::new(),
    }
}

fn arg_list(args: &[(&'static str, TokenStream)], used: &[&'static str]) -> Vec<TokenStream> {
    args.iter()
        .map(|(n, ty)| {
            let name = if used.contains(n) {
                format_ident!("{}", n)
            } else {
                format_ident!("_{}", n)
            };
            quote!(#name: #ty)
        })
        .collect()
}

/// Whether a function with these outputs is emitted as a chain of helpers
/// ([`segment_parts`]): above `spec.segment_above` operations.
pub fn segmented(ctx: &Ctx, spec: &FnSpec<'_>, outputs: &[Id]) -> bool {
    op_estimate(ctx, outputs) > spec.segment_above
}

/// Emits one unrolled function.
pub fn emit_fn(ctx: &Ctx, inputs: &HashMap<Sym, Input>, spec: FnSpec<'_>) -> EmittedFn {
    let outputs = spec.shape.ids();
    let (helpers, body) = if segmented(ctx, &spec, &outputs) {
        segmented_body(ctx, inputs, &spec, &outputs)
    } else {
        let body = emit_body(
            ctx,
            Some(inputs),
            spec.name,
            &outputs,
            &HashMap::new(),
            spec.rust.libm,
        );
        (TokenStream::new(), body)
    };
    let mut outs = body.rust_outs(spec.rust).into_iter();
    let mut take = |k: usize| -> TokenStream {
        let items: Vec<TokenStream> = outs.by_ref().take(k).collect();
        quote!([#(#items),*])
    };
    let ret_expr = match &spec.shape {
        Shape::Vector(v) => take(v.len()),
        Shape::Matrix(m) => {
            let rows: Vec<TokenStream> = m.iter().map(|r| take(r.len())).collect();
            quote!([#(#rows),*])
        }
        Shape::Pair(a, b) => {
            let ra: Vec<TokenStream> = a.iter().map(|r| take(r.len())).collect();
            let rb: Vec<TokenStream> = b.iter().map(|r| take(r.len())).collect();
            quote!(([#(#ra),*], [#(#rb),*]))
        }
    };
    let args = arg_list(&spec.args, &body.used_args);
    let fname = Ident::new(spec.name, Span::call_site());
    let ret = spec.ret;
    let docs = spec.doc.iter().map(|d| quote!(#[doc = #d]));
    let lets = body.rust_lets(spec.rust);
    let note = (!helpers.is_empty()).then(|| {
        format!(
            " Emitted as a chain of helpers `{}_partK` of about {} operations each (its size is above the model's `2 × split_above`).",
            spec.name, spec.segment_above
        )
    });
    let note = note.iter().map(|n| quote!(#[doc = ""] #[doc = #n]));
    let tokens = quote! {
        #(#docs)*
        #(#note)*
        pub fn #fname(#(#args),*) -> #ret {
            #lets
            #ret_expr
        }
        #helpers
    };
    EmittedFn {
        name: spec.name.to_string(),
        tokens,
        ops: body.ops,
    }
}

/// A helper of a function emitted in parts: its name, its body, the
/// results of earlier parts it reads (`(variable, length)`), and the
/// variable its result is bound to in the caller.
pub struct Part {
    /// The helper's name (`NAME_part0`, `NAME_shared`, `NAME_col3`).
    pub name: String,
    /// What it computes; its outputs are the helper's result array.
    pub body: Body,
    /// Earlier results it reads, in order: `(variable, length)`.
    pub reads: Vec<(String, usize)>,
    /// The caller's variable holding its result (`p0`, `w`, `c3`).
    pub var: String,
}

/// A function emitted as parts: the helpers, in call order, and the final
/// body computing the outputs from their results.
pub struct Parts {
    /// The helpers, in call order.
    pub parts: Vec<Part>,
    /// The outputs, read from the parts' results.
    pub fin: Body,
    /// Whether the helpers are the columns of a matrix (`emit_split_fn`)
    /// rather than segments of one body.
    pub columns: bool,
}

/// A large function body as a chain of helpers: the nodes the outputs need,
/// in id order (children first), are cut into segments of about
/// `spec.segment_above` operations; segment k is `NAME_partK`, which takes
/// the function's arguments and the results of the earlier segments it
/// reads (by reference), and returns the values later segments or the
/// outputs read.
/// Every node is computed once, as in one body, so the operation count is
/// the same; rustc's time, superlinear in a function's size, becomes about
/// linear in the number of segments.
pub fn segment_parts(
    ctx: &Ctx,
    inputs: &HashMap<Sym, Input>,
    spec: &FnSpec<'_>,
    outputs: &[Id],
) -> Parts {
    let leaf = |id: Id| matches!(ctx.node(id), Node::Const(_) | Node::Sym(_));
    let order: Vec<Id> = reachable_until(ctx, outputs, &HashSet::new())
        .into_iter()
        .filter(|&id| !leaf(id))
        .collect();
    // segment of every node, cut at about segment_above operations
    let mut seg: HashMap<Id, usize> = HashMap::new();
    let (mut k, mut acc) = (0, 0);
    for &id in &order {
        if acc >= spec.segment_above {
            k += 1;
            acc = 0;
        }
        acc += node_cost(ctx, id);
        seg.insert(id, k);
    }
    let segments = k + 1;
    // what each segment exports (read later) and reads from earlier ones
    let mut exports: Vec<Vec<Id>> = vec![Vec::new(); segments];
    let mut live_in: Vec<Vec<Id>> = vec![Vec::new(); segments];
    for &id in &order {
        let s = seg[&id];
        ctx.for_each_child(id, |c| {
            if let Some(&sc) = seg.get(&c) {
                if sc < s {
                    exports[sc].push(c);
                    live_in[s].push(c);
                }
            }
        });
    }
    for &o in outputs {
        if let Some(&so) = seg.get(&o) {
            exports[so].push(o);
        }
    }
    for v in exports.iter_mut().chain(live_in.iter_mut()) {
        v.sort();
        v.dedup();
    }
    // where each exported value lives: `pK[i]`, segment K's result
    let mut at: HashMap<Id, Expr> = HashMap::new();
    let mut parts = Vec::new();
    for k in 0..segments {
        let pre: HashMap<Id, Expr> = live_in[k].iter().map(|id| (*id, at[id].clone())).collect();
        let body = emit_body(
            ctx,
            Some(inputs),
            spec.name,
            &exports[k],
            &pre,
            spec.rust.libm,
        );
        // the earlier results this segment reads
        let mut reads: Vec<usize> = live_in[k].iter().map(|id| seg[id]).collect();
        reads.sort();
        reads.dedup();
        let var = format!("p{k}");
        for (i, &id) in exports[k].iter().enumerate() {
            at.insert(id, Expr::Place(Place::Index(var.clone(), i)));
        }
        parts.push(Part {
            name: format!("{}_part{k}", spec.name),
            body,
            reads: reads
                .iter()
                .map(|j| (format!("p{j}"), exports[*j].len()))
                .collect(),
            var,
        });
    }
    // the outputs: read from the segments (leaves emitted in place)
    let fin = emit_body(ctx, Some(inputs), spec.name, outputs, &at, spec.rust.libm);
    Parts {
        parts,
        fin,
        columns: false,
    }
}

/// The Rust of [`segment_parts`]: the helper items and the body that
/// calls them.
fn segmented_body(
    ctx: &Ctx,
    inputs: &HashMap<Sym, Input>,
    spec: &FnSpec<'_>,
    outputs: &[Id],
) -> (TokenStream, Body) {
    let parts = segment_parts(ctx, inputs, spec, outputs);
    let arg_names: Vec<Ident> = spec
        .args
        .iter()
        .map(|(n, _)| format_ident!("{}", n))
        .collect();
    let (mut items, mut calls) = (TokenStream::new(), TokenStream::new());
    let mut ops = OpCount::default();
    for part in &parts.parts {
        let b = &part.body;
        ops += b.ops;
        let mut args = arg_list(&spec.args, &b.used_args);
        let read_vars: Vec<Ident> = part
            .reads
            .iter()
            .map(|(v, _)| format_ident!("{}", v))
            .collect();
        for ((_, len), v) in part.reads.iter().zip(&read_vars) {
            let len = Literal::usize_unsuffixed(*len);
            let t = spec.rust.ty();
            args.push(quote!(#v: &[#t; #len]));
        }
        let ne = Literal::usize_unsuffixed(b.outs.len());
        let name = format_ident!("{}", part.name);
        let (lets, outs) = (b.rust_lets(spec.rust), b.rust_outs(spec.rust));
        let t = spec.rust.ty();
        items.extend(quote! {
            #[inline(never)]
            fn #name(#(#args),*) -> [#t; #ne] {
                #lets
                [#(#outs),*]
            }
        });
        let var = format_ident!("{}", part.var);
        calls.extend(quote!(let #var = #name(#(#arg_names,)* #(&#read_vars),*);));
    }
    let fin = parts.fin;
    ops += fin.ops;
    let all: Vec<&'static str> = spec.args.iter().map(|(n, _)| *n).collect();
    let body = Body {
        prelude: calls,
        lets: fin.lets,
        outs: fin.outs,
        used_args: all,
        ops,
        prelude_c: String::new(),
    };
    (items, body)
}

/// A matrix-valued function as one helper per column plus a helper for
/// what the columns share (see [`emit_split_fn`]); `None` for a function
/// that is not a matrix.
pub fn split_parts(ctx: &Ctx, inputs: &HashMap<Sym, Input>, spec: &FnSpec<'_>) -> Option<Parts> {
    let Shape::Matrix(rows) = &spec.shape else {
        return None;
    };
    let ncols = rows.first().map_or(0, Vec::len);
    let cols: Vec<Vec<Id>> = (0..ncols)
        .map(|k| rows.iter().map(|r| r[k]).collect())
        .collect();
    let reach: Vec<Vec<Id>> = cols.iter().map(|c| ctx.reachable(c)).collect();
    let mut count: HashMap<Id, usize> = HashMap::new();
    for r in &reach {
        for &id in r {
            *count.entry(id).or_default() += 1;
        }
    }
    let leaf = |id: Id| matches!(ctx.node(id), Node::Const(_) | Node::Sym(_));
    let common = |id: Id| count.get(&id).copied().unwrap_or(0) >= 2 && !leaf(id);
    let mut frontier: Vec<Id> = Vec::new();
    for (r, col) in reach.iter().zip(&cols) {
        for &id in r {
            if !common(id) {
                ctx.for_each_child(id, |c| {
                    if common(c) {
                        frontier.push(c);
                    }
                });
            }
        }
        frontier.extend(col.iter().copied().filter(|&o| common(o)));
    }
    frontier.sort();
    frontier.dedup();
    let shared = emit_body(
        ctx,
        Some(inputs),
        spec.name,
        &frontier,
        &HashMap::new(),
        spec.rust.libm,
    );
    let pre: HashMap<Id, Expr> = frontier
        .iter()
        .enumerate()
        .map(|(i, &id)| (id, Expr::Place(Place::Index("w".into(), i))))
        .collect();
    let mut parts = vec![Part {
        name: format!("{}_shared", spec.name),
        body: shared,
        reads: Vec::new(),
        var: "w".into(),
    }];
    for (k, col) in cols.iter().enumerate() {
        let body = emit_body(ctx, Some(inputs), spec.name, col, &pre, spec.rust.libm);
        parts.push(Part {
            name: format!("{}_col{k}", spec.name),
            body,
            reads: vec![("w".into(), frontier.len())],
            var: format!("c{k}"),
        });
    }
    // the outputs, row-major: entry (i, k) is column k's i-th result
    let outs = (0..rows.len())
        .flat_map(|i| (0..ncols).map(move |k| Expr::Place(Place::Index(format!("c{k}"), i))))
        .collect();
    let fin = Body {
        lets: Vec::new(),
        outs,
        used_args: spec.args.iter().map(|(n, _)| *n).collect(),
        ops: OpCount::default(),
        prelude: TokenStream::new(),
        prelude_c: String::new(),
    };
    Some(Parts {
        parts,
        fin,
        columns: true,
    })
}

/// Emits a matrix-valued function as one helper per column plus a helper
/// for what the columns share, behind the public function that calls them.
///
/// The shared helper computes the frontier of the nodes reached by two or
/// more columns (those a column-private node or a column output uses) and
/// returns them as an array `w`; each column helper reads them from `w`
/// instead of recomputing them. The arithmetic is the same as the single
/// function's up to the cross-column CSE that the split gives up (counted in
/// the reported operations), and rustc compiles each helper as its own
/// function — in parallel codegen units and without the superlinear cost of
/// one huge function.
pub fn emit_split_fn(ctx: &Ctx, inputs: &HashMap<Sym, Input>, spec: FnSpec<'_>) -> EmittedFn {
    let Some(parts) = split_parts(ctx, inputs, &spec) else {
        return emit_fn(ctx, inputs, spec);
    };
    let Shape::Matrix(rows) = &spec.shape else {
        unreachable!("split_parts splits matrices only")
    };
    let (shared, cols) = parts.parts.split_first().expect("the shared part");
    let nw = Literal::usize_unsuffixed(shared.body.outs.len());
    let shared_name = format_ident!("{}", shared.name);
    let mut ops = shared.body.ops;
    let mut items = TokenStream::new();
    let t = spec.rust.ty();
    {
        let args = arg_list(&spec.args, &shared.body.used_args);
        let (lets, outs) = (
            shared.body.rust_lets(spec.rust),
            shared.body.rust_outs(spec.rust),
        );
        items.extend(quote! {
            #[inline(never)]
            fn #shared_name(#(#args),*) -> [#t; #nw] {
                #lets
                [#(#outs),*]
            }
        });
    }
    let nrows = Literal::usize_unsuffixed(rows.len());
    let arg_names: Vec<Ident> = spec
        .args
        .iter()
        .map(|(n, _)| format_ident!("{}", n))
        .collect();
    let mut calls = TokenStream::new();
    let mut col_vars = Vec::new();
    for part in cols {
        let b = &part.body;
        ops += b.ops;
        let mut args = arg_list(&spec.args, &b.used_args);
        let w_name = if b.used_args.contains(&"w") {
            format_ident!("w")
        } else {
            format_ident!("_w")
        };
        args.push(quote!(#w_name: &[#t; #nw]));
        let name = format_ident!("{}", part.name);
        let (lets, outs) = (b.rust_lets(spec.rust), b.rust_outs(spec.rust));
        items.extend(quote! {
            #[inline(never)]
            fn #name(#(#args),*) -> [#t; #nrows] {
                #lets
                [#(#outs),*]
            }
        });
        let var = format_ident!("{}", part.var);
        calls.extend(quote!(let #var = #name(#(#arg_names,)* &w);));
        col_vars.push(var);
    }
    let out_rows = (0..rows.len()).map(|i| {
        let i = Literal::usize_unsuffixed(i);
        let entries = col_vars.iter().map(|v| quote!(#v[#i]));
        quote!([#(#entries),*])
    });
    let all_used: Vec<&'static str> = spec.args.iter().map(|(n, _)| *n).collect();
    let args = arg_list(&spec.args, &all_used);
    let fname = Ident::new(spec.name, Span::call_site());
    let ret = spec.ret;
    let docs = spec.doc.iter().map(|d| quote!(#[doc = #d]));
    let note = format!(
        " Emitted as `{0}_shared` and one `{0}_colK` helper per column (its size is above the model's `split_above`).",
        spec.name
    );
    let tokens = quote! {
        #(#docs)*
        #[doc = ""]
        #[doc = #note]
        pub fn #fname(#(#args),*) -> #ret {
            let w = #shared_name(#(#arg_names),*);
            #calls
            [#(#out_rows),*]
        }
        #items
    };
    EmittedFn {
        name: spec.name.to_string(),
        tokens,
        ops,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x − (y + z)·w, the sum a shared factor: the fused sum negates the
    /// product's left side, a sum whose parentheses `split_product` drops;
    /// the minus must take them back.
    #[test]
    fn a_negated_sum_factor_keeps_its_parentheses_in_a_fused_sum() {
        let mut ctx = Ctx::new();
        let [x, y, z] = ["x", "y", "z"].map(|n| ctx.named(n));
        let yz = ctx.add2(y, z);
        let yz = ctx.share(yz);
        // after the sum: the product's factors go in id order
        let w = ctx.named("w");
        let p = ctx.mul2(yz, w);
        let e = ctx.sub(x, p);
        let body = emit_body(&ctx, None, "test", &[e], &HashMap::new(), false);
        let how = Rust {
            libm: false,
            scalar: crate::model::Scalar::F64,
        };
        let text = body.outs[0].to_rust(how).to_string().replace(' ', "");
        assert!(text.contains("-(v+v)") && !text.contains("-v+v"), "{text}");
    }
}
