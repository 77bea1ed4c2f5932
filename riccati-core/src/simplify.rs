//! Expansion into a sum of monomials with the Pythagorean identity applied.
//!
//! The canonical builders never distribute products over sums (that keeps the
//! LDLᵀ DAG polynomial). Kinematic derivations are the opposite case: the
//! entries of M built from rotation products only become small once they are
//! expanded and `cos²u` is rewritten as `1 − sin²u`, which is what turns
//! `m l²(cos²q + sin²q)` into `m l²`. [`expand_trig`] does exactly that, with
//! a term budget: when the expansion would exceed it, it gives up and the
//! caller keeps the unexpanded (but correct) form.
//!
//! After reduction no monomial holds `cos u` to a power above one, so the
//! expanded form is a normal form for polynomials in `sin qᵢ, cos qᵢ` of
//! distinct angles: two such expressions are equal exactly when their
//! expansions are the same node.

use std::collections::{BTreeMap, HashMap};

use crate::expr::{Ctx, Func, Id, Node};
use crate::rational::Rational;

type Monomial = Vec<(Id, i32)>;
type Poly = BTreeMap<Monomial, Rational>;

struct Expander<'a> {
    ctx: &'a mut Ctx,
    limit: usize,
    memo: HashMap<Id, Poly>,
    overflow: bool,
}

fn mono_mul(a: &Monomial, b: &Monomial) -> Monomial {
    let mut m: BTreeMap<Id, i32> = a.iter().copied().collect();
    for &(id, e) in b {
        *m.entry(id).or_insert(0) += e;
    }
    m.into_iter().filter(|(_, e)| *e != 0).collect()
}

impl Expander<'_> {
    /// Adds `w · m` to `p`, rewriting `cos²u` as `1 − sin²u`.
    fn insert(&mut self, p: &mut Poly, m: Monomial, w: Rational) -> Option<()> {
        let cos_sq = m
            .iter()
            .position(|&(id, e)| e >= 2 && matches!(self.ctx.node(id), Node::Func(Func::Cos, _)));
        if let Some(k) = cos_sq {
            let (cid, e) = m[k];
            let Node::Func(_, u) = *self.ctx.node(cid) else {
                unreachable!()
            };
            let sin = self.ctx.func(Func::Sin, u);
            let mut rest = m.clone();
            if e == 2 {
                rest.remove(k);
            } else {
                rest[k].1 = e - 2;
            }
            let with_sin = mono_mul(&rest, &vec![(sin, 2)]);
            self.insert(p, rest, w)?;
            return self.insert(p, with_sin, w.checked_neg()?);
        }
        let entry = p.entry(m).or_insert(Rational::ZERO);
        *entry = entry.checked_add(w)?;
        if entry.is_zero() {
            // Keep the map free of zero terms (found again by the caller's filter).
        }
        if p.len() > self.limit {
            self.overflow = true;
            return None;
        }
        Some(())
    }

    fn product(&mut self, a: &Poly, b: &Poly) -> Option<Poly> {
        let mut out = Poly::new();
        for (ma, wa) in a {
            for (mb, wb) in b {
                let w = wa.checked_mul(*wb)?;
                self.insert(&mut out, mono_mul(ma, mb), w)?;
            }
        }
        out.retain(|_, w| !w.is_zero());
        Some(out)
    }

    fn poly(&mut self, id: Id) -> Option<Poly> {
        if let Some(p) = self.memo.get(&id) {
            return Some(p.clone());
        }
        let mut out = Poly::new();
        match self.ctx.node(id).clone() {
            Node::Const(r) => {
                if !r.is_zero() {
                    out.insert(Vec::new(), r);
                }
            }
            Node::Add(c, ts) => {
                if !c.is_zero() {
                    out.insert(Vec::new(), c);
                }
                for (t, w) in ts.iter() {
                    let pt = self.poly(*t)?;
                    for (m, v) in pt {
                        let v = v.checked_mul(*w)?;
                        self.insert(&mut out, m, v)?;
                    }
                }
                out.retain(|_, w| !w.is_zero());
            }
            Node::Mul(fs) => {
                out.insert(Vec::new(), Rational::ONE);
                for (b, e) in fs.iter() {
                    if *e > 0 && matches!(self.ctx.node(*b), Node::Add(..)) {
                        let pb = self.poly(*b)?;
                        for _ in 0..*e {
                            out = self.product(&out, &pb)?;
                        }
                    } else {
                        let atom: Poly = [(vec![(*b, *e)], Rational::ONE)].into_iter().collect();
                        out = self.product(&out, &atom)?;
                    }
                }
            }
            _ => {
                out.insert(vec![(id, 1)], Rational::ONE);
            }
        }
        self.memo.insert(id, out.clone());
        Some(out)
    }

    fn build(&mut self, p: &Poly) -> Id {
        let mut terms = Vec::with_capacity(p.len());
        for (m, w) in p {
            let factors: Vec<Id> = m.iter().map(|&(b, e)| self.ctx.pow(b, e)).collect();
            let prod = self.ctx.mul(&factors);
            terms.push(self.ctx.scale(prod, *w));
        }
        self.ctx.add(&terms)
    }
}

/// `e` expanded into monomials with `cos²u → 1 − sin²u`, or `None` when the
/// expansion would hold more than `limit` terms (or an exact constant overflows).
pub fn expand_trig(ctx: &mut Ctx, e: Id, limit: usize) -> Option<Id> {
    let mut ex = Expander {
        ctx,
        limit,
        memo: HashMap::new(),
        overflow: false,
    };
    let p = ex.poly(e)?;
    let _ = ex.overflow;
    Some(ex.build(&p))
}

/// [`expand_trig`] when it stays within `limit` terms, else `e` unchanged.
pub fn simplify(ctx: &mut Ctx, e: Id, limit: usize) -> Id {
    expand_trig(ctx, e, limit).unwrap_or(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pythagoras_cancels() {
        let mut ctx = Ctx::new();
        let q = ctx.named("q");
        let l = ctx.named("l");
        let c = ctx.func(Func::Cos, q);
        let s = ctx.func(Func::Sin, q);
        // (l c)² + (l s)² = l²
        let lc = ctx.mul2(l, c);
        let ls = ctx.mul2(l, s);
        let a = ctx.pow(lc, 2);
        let b = ctx.pow(ls, 2);
        let sum = ctx.add2(a, b);
        let e = expand_trig(&mut ctx, sum, 100).unwrap();
        let l2 = ctx.pow(l, 2);
        assert_eq!(e, l2);
        // (c + s)(c − s) = c² − s² = 1 − 2 s²
        let p = ctx.add2(c, s);
        let m = ctx.sub(c, s);
        let prod = ctx.mul2(p, m);
        let e = expand_trig(&mut ctx, prod, 100).unwrap();
        let s2 = ctx.pow(s, 2);
        let two_s2 = ctx.scale(s2, Rational::int(2));
        let one = ctx.int(1);
        let want = ctx.sub(one, two_s2);
        assert_eq!(e, want);
    }

    #[test]
    fn budget_is_respected() {
        let mut ctx = Ctx::new();
        let xs: Vec<Id> = (0..6).map(|i| ctx.named(&format!("x{i}"))).collect();
        let sum = ctx.add(&xs);
        let big = ctx.pow(sum, 4);
        assert!(expand_trig(&mut ctx, big, 50).is_none());
        assert_eq!(simplify(&mut ctx, big, 50), big);
        assert!(expand_trig(&mut ctx, big, 1000).is_some());
    }
}
