//! The hash-consed expression DAG: canonical construction, differentiation,
//! substitution and the `f64` evaluator that serves as the tests' oracle.
//!
//! Nodes live in one arena ([`Ctx`]) and are named by typed [`Id`]s; a node's
//! children always have smaller ids than the node, so arena order is a
//! topological order. A hash-consing table makes structurally equal nodes one
//! node, which is what shares common subexpressions.
//!
//! Canonical form (established by the builders, never by a later pass):
//! - `Add(c, terms)`: constant `c` plus `Σ wᵢ·tᵢ`, terms sorted by id, unique,
//!   weights non-zero, no term is a constant or an `Add`; a lone `1·t` is `t`.
//! - `Mul(factors)`: `Π bᵢ^eᵢ` with integer exponents, sorted by id, unique,
//!   exponents non-zero, no base is a constant or a `Mul`, and no base is a
//!   single scaled term; numeric coefficients live in the enclosing `Add`.
//! - Constants are exact [`Rational`]s and are folded everywhere.
//!
//! Products are never distributed over sums, so the DAG of, say, a symbolic
//! LDLᵀ factorisation grows polynomially instead of swelling.

use std::collections::{BTreeMap, HashMap};
use std::fmt;

use crate::rational::Rational;

/// Index of a node in a [`Ctx`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Id(u32);

impl Id {
    /// Position in the arena.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Index of a symbol (a free variable) in a [`Ctx`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Sym(u32);

impl Sym {
    /// Position in the symbol table.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Elementary functions of the arm language.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    /// sine
    Sin,
    /// cosine
    Cos,
    /// tangent
    Tan,
    /// exponential
    Exp,
    /// natural logarithm
    Ln,
    /// square root
    Sqrt,
}

impl Func {
    /// All functions, in the order of their names.
    pub const ALL: [Func; 6] = [
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Exp,
        Func::Ln,
        Func::Sqrt,
    ];

    /// The name used in the arm language and as the `f64` method.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sqrt => "sqrt",
        }
    }

    /// Looks a function up by its arm-language name.
    pub fn from_name(name: &str) -> Option<Func> {
        Func::ALL.into_iter().find(|f| f.name() == name)
    }

    /// Applies the function to a number.
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Exp => x.exp(),
            Func::Ln => x.ln(),
            Func::Sqrt => x.sqrt(),
        }
    }
}

/// One node of the DAG (see the module docs for the canonical form).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// An exact constant.
    Const(Rational),
    /// A free variable.
    Sym(Sym),
    /// `c + Σ wᵢ·tᵢ`.
    Add(Rational, Box<[(Id, Rational)]>),
    /// `Π bᵢ^eᵢ`.
    Mul(Box<[(Id, i32)]>),
    /// `f(x)`.
    Func(Func, Id),
    /// A sharing barrier: the value of its child, treated as an atom by the
    /// canonical builders so that products do not flatten through it. The
    /// generator wraps quantities it wants computed once (the entries of
    /// B R⁻¹ Bᵀ, of −M⁻¹C), which codegen then binds as one `let`.
    Share(Id),
}

/// Largest exponent magnitude the engine builds; beyond it the expression is
/// rejected as absurd rather than emitted.
pub const MAX_EXPONENT: i32 = 64;

/// The expression arena.
pub struct Ctx {
    nodes: Vec<Node>,
    memo: HashMap<Node, Id>,
    sym_names: Vec<String>,
    sym_ids: HashMap<String, Sym>,
    diff_memo: HashMap<(Id, Sym), Id>,
    fault: Option<String>,
    /// Per node: the index into `origin_spans` of the written expression it
    /// comes from ([`NO_ORIGIN`] for none): set while a written expression
    /// is lowered ([`Ctx::set_origin`]), inherited from the first child
    /// with one by every node derived later. A fault met while deriving is
    /// then reported at the written expression its operand came from.
    origins: Vec<u32>,
    origin_spans: Vec<proc_macro2::Span>,
    current_origin: u32,
    /// The origin of the operand being combined (the last one with an origin)
    operand_origin: u32,
    /// While a product is built: the largest exponent an operand's factors
    /// brought in, and that operand's origin (a product's origin: where
    /// the powers that could overflow came from)
    product_origin: (i32, u32),
    fault_origin: Option<u32>,
}

/// No written expression (see `Ctx::origins`).
const NO_ORIGIN: u32 = u32::MAX;

impl Default for Ctx {
    fn default() -> Ctx {
        Ctx::new()
    }
}

impl Ctx {
    /// An empty arena.
    pub fn new() -> Ctx {
        Ctx {
            nodes: Vec::new(),
            memo: HashMap::new(),
            sym_names: Vec::new(),
            sym_ids: HashMap::new(),
            diff_memo: HashMap::new(),
            fault: None,
            origins: Vec::new(),
            origin_spans: Vec::new(),
            current_origin: NO_ORIGIN,
            operand_origin: NO_ORIGIN,
            product_origin: (0, NO_ORIGIN),
            fault_origin: None,
        }
    }

    /// Marks the nodes built from now on as coming from the written
    /// expression at `span` (`None`: derived, inheriting their children's
    /// origin); returns the previous marking, to restore.
    pub fn set_origin(&mut self, span: Option<proc_macro2::Span>) -> u32 {
        let prev = self.current_origin;
        self.current_origin = match span {
            Some(sp) => {
                self.origin_spans.push(sp);
                u32::try_from(self.origin_spans.len() - 1).unwrap_or(NO_ORIGIN)
            }
            None => NO_ORIGIN,
        };
        prev
    }

    /// Restores a marking returned by [`Ctx::set_origin`].
    pub fn restore_origin(&mut self, prev: u32) {
        self.current_origin = prev;
    }

    /// Where the written expression lies that the first fault's operand
    /// came from, when known.
    pub fn fault_span(&self) -> Option<proc_macro2::Span> {
        self.fault_origin
            .and_then(|o| self.origin_spans.get(o as usize).copied())
    }

    fn origin_of(&self, id: Id) -> u32 {
        self.origins.get(id.index()).copied().unwrap_or(NO_ORIGIN)
    }

    /// Notes `id` as the operand being combined (for a fault's location).
    fn operand(&mut self, id: Id) {
        let o = self.origin_of(id);
        if o != NO_ORIGIN {
            self.operand_origin = o;
        }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the arena is empty.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The node behind an id.
    pub fn node(&self, id: Id) -> &Node {
        &self.nodes[id.index()]
    }

    /// The first arithmetic fault met while building (exact-constant overflow,
    /// division by an exact zero, an exponent beyond [`MAX_EXPONENT`]).
    pub fn fault(&self) -> Option<&str> {
        self.fault.as_deref()
    }

    /// Clears the fault flag, returning it.
    pub fn take_fault(&mut self) -> Option<String> {
        self.fault_origin = None;
        self.fault.take()
    }

    fn set_fault(&mut self, msg: &str) {
        if self.fault.is_none() {
            self.fault = Some(msg.to_string());
            let o = if self.current_origin != NO_ORIGIN {
                self.current_origin
            } else {
                self.operand_origin
            };
            self.fault_origin = (o != NO_ORIGIN).then_some(o);
        }
    }

    fn intern(&mut self, node: Node) -> Id {
        if let Some(&id) = self.memo.get(&node) {
            return id;
        }
        let id = Id(u32::try_from(self.nodes.len()).expect("expression arena exceeds u32 nodes"));
        let origin = if matches!(node, Node::Const(_) | Node::Sym(_)) {
            // shared atoms come from nowhere in particular
            NO_ORIGIN
        } else if self.current_origin != NO_ORIGIN {
            self.current_origin
        } else {
            let first = |ids: &mut dyn Iterator<Item = Id>| {
                ids.map(|c| self.origin_of(c))
                    .find(|&o| o != NO_ORIGIN)
                    .unwrap_or(NO_ORIGIN)
            };
            match &node {
                Node::Const(_) | Node::Sym(_) => NO_ORIGIN,
                Node::Add(_, ts) => first(&mut ts.iter().map(|t| t.0)),
                Node::Mul(_) if self.product_origin.1 != NO_ORIGIN => self.product_origin.1,
                Node::Mul(fs) => first(&mut fs.iter().map(|f| f.0)),
                Node::Func(_, a) | Node::Share(a) => self.origin_of(*a),
            }
        };
        self.origins.push(origin);
        self.nodes.push(node.clone());
        self.memo.insert(node, id);
        id
    }

    /// The symbol with this name, created on first use.
    pub fn symbol(&mut self, name: &str) -> Sym {
        if let Some(&s) = self.sym_ids.get(name) {
            return s;
        }
        let s = Sym(u32::try_from(self.sym_names.len()).expect("too many symbols"));
        self.sym_names.push(name.to_string());
        self.sym_ids.insert(name.to_string(), s);
        s
    }

    /// Looks a symbol up without creating it.
    pub fn lookup_symbol(&self, name: &str) -> Option<Sym> {
        self.sym_ids.get(name).copied()
    }

    /// A symbol's name.
    pub fn symbol_name(&self, s: Sym) -> &str {
        &self.sym_names[s.index()]
    }

    /// Number of symbols.
    pub fn symbol_count(&self) -> usize {
        self.sym_names.len()
    }

    /// The node for a symbol.
    pub fn var(&mut self, s: Sym) -> Id {
        self.intern(Node::Sym(s))
    }

    /// The node for the symbol of this name.
    pub fn named(&mut self, name: &str) -> Id {
        let s = self.symbol(name);
        self.var(s)
    }

    /// An exact constant.
    pub fn num(&mut self, r: Rational) -> Id {
        self.intern(Node::Const(r))
    }

    /// An integer constant.
    pub fn int(&mut self, n: i64) -> Id {
        self.num(Rational::int(n))
    }

    /// The constant value of a node, if it is one.
    pub fn as_const(&self, id: Id) -> Option<Rational> {
        match self.node(id) {
            Node::Const(r) => Some(*r),
            _ => None,
        }
    }

    /// The symbol behind a node, if it is a symbol.
    pub fn as_sym(&self, id: Id) -> Option<Sym> {
        match self.node(id) {
            Node::Sym(s) => Some(*s),
            _ => None,
        }
    }

    /// Whether a node is the exact constant zero.
    pub fn is_zero(&self, id: Id) -> bool {
        self.as_const(id).is_some_and(Rational::is_zero)
    }

    fn checked(&mut self, r: Option<Rational>) -> Rational {
        match r {
            Some(r) => r,
            None => {
                self.set_fault("exact constant arithmetic overflowed (or divided by zero)");
                Rational::ZERO
            }
        }
    }

    fn accumulate(
        &mut self,
        c: &mut Rational,
        terms: &mut BTreeMap<Id, Rational>,
        id: Id,
        scale: Rational,
    ) {
        self.operand(id);
        match self.node(id).clone() {
            Node::Const(r) => {
                let v = self.checked(r.checked_mul(scale));
                *c = self.checked(c.checked_add(v));
            }
            Node::Add(k, ts) => {
                let v = self.checked(k.checked_mul(scale));
                *c = self.checked(c.checked_add(v));
                for (t, w) in ts.iter() {
                    let v = self.checked(w.checked_mul(scale));
                    let e = terms.entry(*t).or_insert(Rational::ZERO);
                    match e.checked_add(v) {
                        Some(v) => *e = v,
                        None => {
                            *e = Rational::ZERO;
                            self.set_fault("exact constant arithmetic overflowed");
                        }
                    }
                }
            }
            _ => {
                let e = terms.entry(id).or_insert(Rational::ZERO);
                match e.checked_add(scale) {
                    Some(v) => *e = v,
                    None => self.set_fault("exact constant arithmetic overflowed"),
                }
            }
        }
    }

    fn make_add(&mut self, c: Rational, terms: BTreeMap<Id, Rational>) -> Id {
        let terms: Vec<(Id, Rational)> = terms.into_iter().filter(|(_, w)| !w.is_zero()).collect();
        if terms.is_empty() {
            return self.num(c);
        }
        if c.is_zero() && terms.len() == 1 && terms[0].1.is_one() {
            return terms[0].0;
        }
        self.intern(Node::Add(c, terms.into_boxed_slice()))
    }

    /// The canonical sum of `items`.
    pub fn add(&mut self, items: &[Id]) -> Id {
        let mut c = Rational::ZERO;
        let mut terms = BTreeMap::new();
        for &it in items {
            self.accumulate(&mut c, &mut terms, it, Rational::ONE);
        }
        self.make_add(c, terms)
    }

    /// `a + b`.
    pub fn add2(&mut self, a: Id, b: Id) -> Id {
        self.add(&[a, b])
    }

    /// `a − b`.
    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        let mut c = Rational::ZERO;
        let mut terms = BTreeMap::new();
        self.accumulate(&mut c, &mut terms, a, Rational::ONE);
        self.accumulate(&mut c, &mut terms, b, Rational::MINUS_ONE);
        self.make_add(c, terms)
    }

    /// `r · a`.
    pub fn scale(&mut self, a: Id, r: Rational) -> Id {
        let mut c = Rational::ZERO;
        let mut terms = BTreeMap::new();
        self.accumulate(&mut c, &mut terms, a, r);
        self.make_add(c, terms)
    }

    /// `−a`.
    pub fn neg(&mut self, a: Id) -> Id {
        self.scale(a, Rational::MINUS_ONE)
    }

    fn mul_accumulate(
        &mut self,
        coef: &mut Rational,
        facs: &mut BTreeMap<Id, i32>,
        id: Id,
        k: i32,
    ) {
        self.operand(id);
        let o = self.origin_of(id);
        if o != NO_ORIGIN {
            let power = match self.node(id) {
                Node::Mul(fs) => fs
                    .iter()
                    .map(|f| f.1.saturating_mul(k).abs())
                    .max()
                    .unwrap_or(0),
                _ => k.abs(),
            };
            if power > self.product_origin.0 || self.product_origin.1 == NO_ORIGIN {
                self.product_origin = (power, o);
            }
        }
        match self.node(id).clone() {
            Node::Const(r) => {
                if r.is_zero() && k < 0 {
                    self.set_fault("division by an exact zero");
                    return;
                }
                let p = self.checked(r.pow(k));
                *coef = self.checked(coef.checked_mul(p));
            }
            Node::Mul(fs) => {
                for (b, e) in fs.iter() {
                    self.push_factor(facs, *b, e.saturating_mul(k));
                }
            }
            Node::Add(c, ts) if c.is_zero() && ts.len() == 1 => {
                let (t, w) = ts[0];
                let p = self.checked(w.pow(k));
                *coef = self.checked(coef.checked_mul(p));
                self.mul_accumulate(coef, facs, t, k);
            }
            _ => self.push_factor(facs, id, k),
        }
    }

    fn push_factor(&mut self, facs: &mut BTreeMap<Id, i32>, base: Id, k: i32) {
        let e = facs.entry(base).or_insert(0);
        *e = e.saturating_add(k);
        if e.abs() > MAX_EXPONENT {
            self.set_fault("an exponent grew beyond the engine's limit of 64");
        }
    }

    fn make_mul(&mut self, coef: Rational, facs: BTreeMap<Id, i32>) -> Id {
        if coef.is_zero() {
            return self.int(0);
        }
        let facs: Vec<(Id, i32)> = facs.into_iter().filter(|(_, e)| *e != 0).collect();
        let base = match facs.as_slice() {
            [] => return self.num(coef),
            [(b, 1)] => *b,
            _ => self.intern(Node::Mul(facs.into_boxed_slice())),
        };
        if coef.is_one() {
            base
        } else if matches!(self.node(base), Node::Add(..)) {
            // A number times a sum distributes (terms of an Add are never Adds).
            self.scale(base, coef)
        } else {
            self.intern(Node::Add(
                Rational::ZERO,
                vec![(base, coef)].into_boxed_slice(),
            ))
        }
    }

    /// The canonical product of `items`.
    pub fn mul(&mut self, items: &[Id]) -> Id {
        self.product_origin = (0, NO_ORIGIN);
        let mut coef = Rational::ONE;
        let mut facs = BTreeMap::new();
        for &it in items {
            self.mul_accumulate(&mut coef, &mut facs, it, 1);
        }
        self.make_mul(coef, facs)
    }

    /// `a · b`.
    pub fn mul2(&mut self, a: Id, b: Id) -> Id {
        self.mul(&[a, b])
    }

    /// `a^k` for an integer `k`.
    pub fn pow(&mut self, a: Id, k: i32) -> Id {
        self.product_origin = (0, NO_ORIGIN);
        if k.abs() > MAX_EXPONENT {
            self.set_fault("an exponent beyond the engine's limit of 64");
            return self.int(0);
        }
        let mut coef = Rational::ONE;
        let mut facs = BTreeMap::new();
        self.mul_accumulate(&mut coef, &mut facs, a, k);
        self.make_mul(coef, facs)
    }

    /// `a / b`.
    pub fn div(&mut self, a: Id, b: Id) -> Id {
        self.product_origin = (0, NO_ORIGIN);
        let mut coef = Rational::ONE;
        let mut facs = BTreeMap::new();
        self.mul_accumulate(&mut coef, &mut facs, a, 1);
        self.mul_accumulate(&mut coef, &mut facs, b, -1);
        self.make_mul(coef, facs)
    }

    /// `f(a)`, folding the exactly known values (`sin 0 = 0`, `ln 1 = 0`, …).
    pub fn func(&mut self, f: Func, a: Id) -> Id {
        if let Some(r) = self.as_const(a) {
            match f {
                Func::Ln if r.is_negative() || r.is_zero() => {
                    self.set_fault("ln of an exact constant ≤ 0");
                }
                Func::Sqrt if r.is_negative() => {
                    self.set_fault("sqrt of an exact negative constant")
                }
                _ => {}
            }
            let exact = match f {
                Func::Sin | Func::Tan | Func::Sqrt if r.is_zero() => Some(Rational::ZERO),
                Func::Cos | Func::Exp if r.is_zero() => Some(Rational::ONE),
                Func::Ln | Func::Sqrt if r.is_one() => Some(r),
                _ => None,
            };
            if let Some(v) = exact {
                return self.num(v);
            }
        }
        self.intern(Node::Func(f, a))
    }

    /// `e` behind a sharing barrier (atoms are returned as they are).
    pub fn share(&mut self, e: Id) -> Id {
        match self.node(e) {
            Node::Const(_) | Node::Sym(_) | Node::Share(_) => e,
            _ => self.intern(Node::Share(e)),
        }
    }

    /// `∂e/∂s`, memoised over the DAG.
    pub fn diff(&mut self, e: Id, s: Sym) -> Id {
        if let Some(&d) = self.diff_memo.get(&(e, s)) {
            return d;
        }
        let d = match self.node(e).clone() {
            Node::Const(_) => self.int(0),
            Node::Sym(t) => self.int(i64::from(t == s)),
            Node::Add(_, ts) => {
                let mut parts = Vec::with_capacity(ts.len());
                for (t, w) in ts.iter() {
                    let dt = self.diff(*t, s);
                    if !self.is_zero(dt) {
                        parts.push(self.scale(dt, *w));
                    }
                }
                self.add(&parts)
            }
            Node::Mul(fs) => {
                // d Π bᵢ^eᵢ = Σᵢ eᵢ · (Π / bᵢ) · dbᵢ
                let mut parts = Vec::new();
                for (b, k) in fs.iter() {
                    let db = self.diff(*b, s);
                    if self.is_zero(db) {
                        continue;
                    }
                    let inv = self.pow(*b, -1);
                    let term = self.mul(&[e, inv, db]);
                    parts.push(self.scale(term, Rational::int(i64::from(*k))));
                }
                self.add(&parts)
            }
            Node::Func(f, a) => {
                let da = self.diff(a, s);
                if self.is_zero(da) {
                    da
                } else {
                    let outer = self.diff_func(f, a, e);
                    self.mul2(outer, da)
                }
            }
            Node::Share(a) => {
                let da = self.diff(a, s);
                self.share(da)
            }
        };
        self.diff_memo.insert((e, s), d);
        d
    }

    /// `f'(a)` where `fa` is the node `f(a)` itself.
    fn diff_func(&mut self, f: Func, a: Id, fa: Id) -> Id {
        match f {
            Func::Sin => self.func(Func::Cos, a),
            Func::Cos => {
                let s = self.func(Func::Sin, a);
                self.neg(s)
            }
            Func::Tan => {
                let t2 = self.pow(fa, 2);
                let one = self.int(1);
                self.add2(one, t2)
            }
            Func::Exp => fa,
            Func::Ln => self.pow(a, -1),
            Func::Sqrt => {
                let inv = self.pow(fa, -1);
                self.scale(inv, Rational::new(1, 2).expect("1/2"))
            }
        }
    }

    /// Replaces symbols by expressions everywhere in `e`.
    pub fn substitute(&mut self, e: Id, map: &HashMap<Sym, Id>) -> Id {
        let nodes: HashMap<Id, Id> = map.iter().map(|(s, v)| (self.var(*s), *v)).collect();
        self.replace(e, &nodes)
    }

    /// Replaces whole nodes (matched by id) everywhere in `e`, rebuilding the
    /// rest through the canonical builders.
    pub fn replace(&mut self, e: Id, map: &HashMap<Id, Id>) -> Id {
        self.replace_all(&[e], map)[0]
    }

    /// [`Ctx::replace`] of several roots, each shared node rebuilt once for
    /// all of them.
    pub fn replace_all(&mut self, roots: &[Id], map: &HashMap<Id, Id>) -> Vec<Id> {
        let mut memo = map.clone();
        roots
            .iter()
            .map(|&e| self.subst_rec(e, &mut memo))
            .collect()
    }

    fn subst_rec(&mut self, e: Id, memo: &mut HashMap<Id, Id>) -> Id {
        if let Some(&r) = memo.get(&e) {
            return r;
        }
        let r = match self.node(e).clone() {
            Node::Const(_) | Node::Sym(_) => e,
            Node::Add(c, ts) => {
                let mut parts = vec![self.num(c)];
                for (t, w) in ts.iter() {
                    let nt = self.subst_rec(*t, memo);
                    parts.push(self.scale(nt, *w));
                }
                self.add(&parts)
            }
            Node::Mul(fs) => {
                let mut parts = Vec::with_capacity(fs.len());
                for (b, k) in fs.iter() {
                    let nb = self.subst_rec(*b, memo);
                    parts.push(self.pow(nb, *k));
                }
                self.mul(&parts)
            }
            Node::Func(f, a) => {
                let na = self.subst_rec(a, memo);
                self.func(f, na)
            }
            Node::Share(a) => {
                let na = self.subst_rec(a, memo);
                self.share(na)
            }
        };
        memo.insert(e, r);
        r
    }

    /// `e` with every sharing barrier removed and rebuilt canonically (for
    /// display and algebraic comparison).
    pub fn strip_shares(&mut self, e: Id) -> Id {
        let mut memo = HashMap::new();
        let shares: Vec<Id> = self
            .reachable(&[e])
            .into_iter()
            .filter(|id| matches!(self.node(*id), Node::Share(_)))
            .collect();
        for id in shares {
            // children first, so the inner node is already stripped
            if let Node::Share(a) = self.node(id).clone() {
                let inner = self.subst_rec(a, &mut memo);
                memo.insert(id, inner);
            }
        }
        self.subst_rec(e, &mut memo)
    }

    /// Copies `e` from another arena into this one, matching symbols by name.
    pub fn import(&mut self, other: &Ctx, e: Id) -> Id {
        let mut memo = HashMap::new();
        self.import_rec(other, e, &mut memo)
    }

    fn import_rec(&mut self, other: &Ctx, e: Id, memo: &mut HashMap<Id, Id>) -> Id {
        if let Some(&r) = memo.get(&e) {
            return r;
        }
        let r = match other.node(e).clone() {
            Node::Const(c) => self.num(c),
            Node::Sym(s) => self.named(other.symbol_name(s)),
            Node::Add(c, ts) => {
                let mut parts = vec![self.num(c)];
                for (t, w) in ts.iter() {
                    let nt = self.import_rec(other, *t, memo);
                    parts.push(self.scale(nt, *w));
                }
                self.add(&parts)
            }
            Node::Mul(fs) => {
                let mut parts = Vec::with_capacity(fs.len());
                for (b, k) in fs.iter() {
                    let nb = self.import_rec(other, *b, memo);
                    parts.push(self.pow(nb, *k));
                }
                self.mul(&parts)
            }
            Node::Func(f, a) => {
                let na = self.import_rec(other, a, memo);
                self.func(f, na)
            }
            Node::Share(a) => {
                let na = self.import_rec(other, a, memo);
                self.share(na)
            }
        };
        memo.insert(e, r);
        r
    }

    /// Rebuilds `e` through the canonical builders (used to test idempotence:
    /// canonical construction of a canonical node returns the node itself).
    pub fn rebuild(&mut self, e: Id) -> Id {
        self.substitute(e, &HashMap::new())
    }

    /// All nodes reachable from `roots`, in increasing id order (children first).
    pub fn reachable(&self, roots: &[Id]) -> Vec<Id> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<Id> = roots.to_vec();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut seen[id.index()], true) {
                continue;
            }
            self.for_each_child(id, |c| stack.push(c));
        }
        (0..self.nodes.len())
            .filter(|&i| seen[i])
            .map(|i| Id(i as u32))
            .collect()
    }

    /// Calls `f` on each child of a node.
    pub fn for_each_child(&self, id: Id, mut f: impl FnMut(Id)) {
        match self.node(id) {
            Node::Const(_) | Node::Sym(_) => {}
            Node::Add(_, ts) => ts.iter().for_each(|(t, _)| f(*t)),
            Node::Mul(fs) => fs.iter().for_each(|(b, _)| f(*b)),
            Node::Func(_, a) | Node::Share(a) => f(*a),
        }
    }

    /// Symbols that `e` depends on, in symbol order.
    pub fn free_symbols(&self, roots: &[Id]) -> Vec<Sym> {
        let mut syms: Vec<Sym> = self
            .reachable(roots)
            .into_iter()
            .filter_map(|id| match self.node(id) {
                Node::Sym(s) => Some(*s),
                _ => None,
            })
            .collect();
        syms.sort();
        syms
    }

    /// Plain-text rendering for reports and error messages (`^` for powers).
    pub fn display(&self, e: Id) -> String {
        let mut out = String::new();
        self.write_text(e, 0, false, &mut out);
        out
    }

    /// Like [`Ctx::display`], with terminating fractions written as decimals
    /// (`0.10785` rather than `2157/20000`), as a hand derivation would.
    pub fn display_decimal(&self, e: Id) -> String {
        let mut out = String::new();
        self.write_text(e, 0, true, &mut out);
        out
    }

    fn write_text(&self, e: Id, prec: u8, decimal: bool, out: &mut String) {
        use fmt::Write;
        let num = |r: Rational| {
            if decimal {
                decimal_text(r).unwrap_or_else(|| r.to_string())
            } else {
                r.to_string()
            }
        };
        match self.node(e) {
            Node::Const(r) => {
                let s = num(*r);
                let needs = (r.is_negative() || !r.is_integer()) && prec > 0;
                if needs {
                    let _ = write!(out, "({s})");
                } else {
                    out.push_str(&s);
                }
            }
            Node::Sym(s) => out.push_str(self.symbol_name(*s)),
            Node::Add(c, ts) => {
                let wrap = prec > 0;
                if wrap {
                    out.push('(');
                }
                for (i, (t, w)) in ts.iter().enumerate() {
                    let mag = w.abs();
                    if w.is_negative() {
                        out.push_str(if i == 0 { "-" } else { " - " });
                    } else if i > 0 {
                        out.push_str(" + ");
                    }
                    if !mag.is_one() {
                        let m = num(mag);
                        let _ = write!(
                            out,
                            "{}*",
                            if m.contains('/') { format!("({m})") } else { m }
                        );
                        self.write_text(*t, 1, decimal, out);
                    } else {
                        self.write_text(*t, 1, decimal, out);
                    }
                }
                if !c.is_zero() {
                    let _ = write!(
                        out,
                        " {} {}",
                        if c.is_negative() { "-" } else { "+" },
                        num(c.abs())
                    );
                }
                if wrap {
                    out.push(')');
                }
            }
            Node::Mul(fs) => {
                let wrap = prec > 1;
                if wrap {
                    out.push('(');
                }
                for (i, (b, k)) in fs.iter().enumerate() {
                    if i > 0 {
                        out.push('*');
                    }
                    self.write_text(*b, 3, decimal, out);
                    if *k != 1 {
                        let _ = write!(
                            out,
                            "^{}",
                            if *k < 0 {
                                format!("({k})")
                            } else {
                                k.to_string()
                            }
                        );
                    }
                }
                if wrap {
                    out.push(')');
                }
            }
            Node::Share(a) => self.write_text(*a, prec, decimal, out),
            Node::Func(f, a) => {
                let _ = write!(out, "{}(", f.name());
                self.write_text(*a, 0, decimal, out);
                out.push(')');
            }
        }
    }
}

/// `r` as a terminating decimal, when its denominator is 2ᵃ5ᵇ.
fn decimal_text(r: Rational) -> Option<String> {
    if r.is_integer() {
        return Some(r.to_string());
    }
    let mut d = r.denom();
    let (mut twos, mut fives) = (0u32, 0u32);
    while d % 2 == 0 {
        d /= 2;
        twos += 1;
    }
    while d % 5 == 0 {
        d /= 5;
        fives += 1;
    }
    if d != 1 {
        return None;
    }
    let digits = twos.max(fives);
    let scale = 10i128.checked_pow(digits)?;
    let n = i128::from(r.numer()) * (scale / i128::from(r.denom()));
    let sign = if n < 0 { "-" } else { "" };
    let n = n.abs();
    let int = n / scale;
    let frac = format!("{:0width$}", n % scale, width = digits as usize);
    Some(format!("{sign}{int}.{}", frac.trim_end_matches('0')))
}

/// Evaluates a fixed set of outputs of a [`Ctx`] at many points.
pub struct Evaluator {
    order: Vec<Id>,
    slot: HashMap<Id, usize>,
    outputs: Vec<Id>,
    nodes: Vec<Node>,
}

impl Evaluator {
    /// Prepares the evaluation of `outputs`.
    pub fn new(ctx: &Ctx, outputs: &[Id]) -> Evaluator {
        let order = ctx.reachable(outputs);
        let slot = order.iter().enumerate().map(|(i, id)| (*id, i)).collect();
        let nodes = order.iter().map(|id| ctx.node(*id).clone()).collect();
        Evaluator {
            order,
            slot,
            outputs: outputs.to_vec(),
            nodes,
        }
    }

    /// Values of the outputs when symbol `s` has value `env[s.index()]`
    /// (symbols beyond `env` are NaN).
    pub fn eval(&self, env: &[f64]) -> Vec<f64> {
        let mut val = vec![0.0; self.order.len()];
        for (i, node) in self.nodes.iter().enumerate() {
            val[i] = match node {
                Node::Const(r) => r.to_f64(),
                Node::Sym(s) => env.get(s.index()).copied().unwrap_or(f64::NAN),
                Node::Add(c, ts) => ts.iter().fold(c.to_f64(), |acc, (t, w)| {
                    acc + w.to_f64() * val[self.slot[t]]
                }),
                Node::Mul(fs) => fs
                    .iter()
                    .fold(1.0, |acc, (b, k)| acc * val[self.slot[b]].powi(*k)),
                Node::Func(f, a) => f.apply(val[self.slot[a]]),
                Node::Share(a) => val[self.slot[a]],
            };
        }
        self.outputs.iter().map(|o| val[self.slot[o]]).collect()
    }
}

impl Evaluator {
    /// The outputs' values and, per output, a first-order bound on how far
    /// a floating-point evaluation with unit roundoff `u` (2⁻²⁴ for `f32`)
    /// can be from them, whatever the order of its sums and whether its
    /// products fuse (running error analysis over the DAG): every input
    /// rounded once (relative `u`), every constant too, a sum of k operands
    /// adding (k − 1)·u·Σ|operand|, a product of factor powers with
    /// N = Σ|exponent| multiplications or divisions adding N·u of its
    /// magnitude, an elementary function adding 2u of its value (an error
    /// below one ulp, as libm's are) beside the propagated |f′(a)|·e(a).
    /// Second-order terms (u²) are not bounded.
    pub fn error_bounds(&self, env: &[f64], u: f64) -> Vec<(f64, f64)> {
        let n = self.order.len();
        let (mut val, mut err) = (vec![0.0; n], vec![0.0; n]);
        for (i, node) in self.nodes.iter().enumerate() {
            let at = |id: &Id| self.slot[id];
            let (v, e) = match node {
                Node::Const(r) => {
                    let v = r.to_f64();
                    (v, u * v.abs())
                }
                Node::Sym(s) => {
                    let v = env.get(s.index()).copied().unwrap_or(f64::NAN);
                    (v, u * v.abs())
                }
                Node::Add(c, ts) => {
                    let c = c.to_f64();
                    let (mut v, mut e, mut mag) = (c, u * c.abs(), c.abs());
                    let mut k = usize::from(c != 0.0);
                    for (t, w) in ts.iter() {
                        let (w, tv, te) = (w.to_f64(), val[at(t)], err[at(t)]);
                        let term = w * tv;
                        v += term;
                        // a weight other than ±1 is a rounded constant and one product
                        let own = if w.abs() == 1.0 {
                            0.0
                        } else {
                            2.0 * u * term.abs()
                        };
                        e += w.abs() * te + own;
                        mag += term.abs();
                        k += 1;
                    }
                    (v, e + (k.saturating_sub(1)) as f64 * u * mag)
                }
                Node::Mul(fs) => {
                    let base: Vec<(f64, f64, i32)> = fs
                        .iter()
                        .map(|(b, k)| (val[at(b)], err[at(b)], *k))
                        .collect();
                    let v = base.iter().fold(1.0, |acc, (b, _, k)| acc * b.powi(*k));
                    let ops: i32 = base.iter().map(|(_, _, k)| k.abs()).sum();
                    // |∂v/∂bᵢ|·e(bᵢ), the partial formed without dividing by bᵢ
                    let mut e = f64::from(ops) * u * v.abs();
                    for (i, (b, eb, k)) in base.iter().enumerate() {
                        let others = base
                            .iter()
                            .enumerate()
                            .filter(|(j, _)| *j != i)
                            .fold(1.0, |acc, (_, (c, _, kc))| acc * c.abs().powi(*kc));
                        e += f64::from(k.abs()) * b.abs().powi(k - 1) * others * eb;
                    }
                    (v, e)
                }
                Node::Func(f, a) => {
                    let (x, ex) = (val[at(a)], err[at(a)]);
                    let v = f.apply(x);
                    let slope = match f {
                        Func::Sin => x.cos(),
                        Func::Cos => x.sin(),
                        Func::Tan => 1.0 + v * v,
                        Func::Exp => v,
                        Func::Ln => 1.0 / x,
                        Func::Sqrt => 0.5 / v,
                    };
                    (v, slope.abs() * ex + 2.0 * u * v.abs())
                }
                Node::Share(a) => (val[at(a)], err[at(a)]),
            };
            val[i] = v;
            err[i] = e;
        }
        self.outputs
            .iter()
            .map(|o| (val[self.slot[o]], err[self.slot[o]]))
            .collect()
    }
}

impl Ctx {
    /// Evaluates one expression (convenience over [`Evaluator`]).
    pub fn eval(&self, e: Id, env: &[f64]) -> f64 {
        Evaluator::new(self, &[e]).eval(env)[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (Ctx, Id, Id, Sym, Sym) {
        let mut c = Ctx::new();
        let xs = c.symbol("x");
        let ys = c.symbol("y");
        let x = c.var(xs);
        let y = c.var(ys);
        (c, x, y, xs, ys)
    }

    #[test]
    fn like_terms_and_powers_collect() {
        let (mut c, x, y, ..) = setup();
        let xx = c.add(&[x, x]);
        let two_x = c.scale(x, Rational::int(2));
        assert_eq!(xx, two_x);
        let x2 = c.mul(&[x, x]);
        assert_eq!(x2, c.pow(x, 2));
        let xy = c.mul(&[x, y]);
        let yx = c.mul(&[y, x]);
        assert_eq!(xy, yx);
        let zero = c.sub(xy, yx);
        assert!(c.is_zero(zero));
        let one = c.div(x2, x2);
        assert_eq!(c.as_const(one), Some(Rational::ONE));
        let e = c.mul(&[two_x, y, x]);
        assert_eq!(c.display(e), "2*x^2*y");
    }

    #[test]
    fn identities_zero_and_one() {
        let (mut c, x, ..) = setup();
        let zero = c.int(0);
        let one = c.int(1);
        assert_eq!(c.add2(x, zero), x);
        assert_eq!(c.mul2(x, one), x);
        let e = c.mul2(x, zero);
        assert!(c.is_zero(e));
        assert_eq!(c.pow(x, 1), x);
        let e = c.pow(x, 0);
        assert_eq!(c.as_const(e), Some(Rational::ONE));
        let s0 = c.func(Func::Sin, zero);
        assert!(c.is_zero(s0));
    }

    #[test]
    fn scaled_term_powers_fold_coefficient() {
        let (mut c, x, ..) = setup();
        let two_x = c.scale(x, Rational::int(2));
        let sq = c.pow(two_x, 2);
        let four_x2 = {
            let x2 = c.pow(x, 2);
            c.scale(x2, Rational::int(4))
        };
        assert_eq!(sq, four_x2);
        let inv = c.pow(two_x, -1);
        assert_eq!(c.display(inv), "(1/2)*x^(-1)");
    }

    #[test]
    fn division_by_exact_zero_is_a_fault() {
        let (mut c, x, ..) = setup();
        let zero = c.int(0);
        c.div(x, zero);
        assert!(c.fault().is_some());
    }

    #[test]
    fn rules_of_differentiation() {
        let (mut c, x, y, xs, _) = setup();
        let xy = c.mul2(x, y);
        assert_eq!(c.diff(xy, xs), y); // d/dx (x*y) = y
        let x3 = c.pow(x, 3);
        let d = c.diff(x3, xs);
        let x2 = c.pow(x, 2);
        assert_eq!(d, c.scale(x2, Rational::int(3))); // d/dx x^3 = 3x^2
        let sx = c.func(Func::Sin, x);
        assert_eq!(c.diff(sx, xs), c.func(Func::Cos, x)); // d/dx sin x = cos x
        let lx = c.func(Func::Ln, x);
        assert_eq!(c.diff(lx, xs), c.pow(x, -1)); // d/dx ln x = 1/x
        let ex = c.func(Func::Exp, x);
        assert_eq!(c.diff(ex, xs), ex); // d/dx exp x = exp x
        let e = c.diff(y, xs);
        assert!(c.is_zero(e));
    }

    #[test]
    fn substitution_replaces_symbols() {
        let (mut c, x, y, xs, _) = setup();
        let e = c.mul2(x, y);
        let two = c.int(2);
        let map = HashMap::from([(xs, two)]);
        let r = c.substitute(e, &map);
        assert_eq!(r, c.scale(y, Rational::int(2)));
    }

    #[test]
    fn evaluates_hand_computed_values() {
        let (mut c, x, y, ..) = setup();
        // (x + 2y)^2 / x - sqrt(y) at x = 3, y = 4: 11^2/3 - 2 = 115/3
        let two_y = c.scale(y, Rational::int(2));
        let s = c.add2(x, two_y);
        let s2 = c.pow(s, 2);
        let q = c.div(s2, x);
        let r = c.func(Func::Sqrt, y);
        let e = c.sub(q, r);
        let v = c.eval(e, &[3.0, 4.0]);
        assert!((v - 115.0 / 3.0).abs() < 1e-13);
    }
}
