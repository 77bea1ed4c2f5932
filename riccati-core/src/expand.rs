//! Expansion into a sum of monomials with the Pythagorean identity applied,
//! and the greedy Horner form of an expansion (engine facilities, like
//! differentiation; which form a model keeps is [`crate::opt`]'s choice).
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

impl<'a> Expander<'a> {
    fn new(ctx: &'a mut Ctx, limit: usize) -> Expander<'a> {
        Expander {
            ctx,
            limit,
            memo: HashMap::new(),
            overflow: false,
        }
    }

    /// Adds `w · m` to `p`, rewriting `cos²u` as `1 − sin²u`.
    fn insert(&mut self, p: &mut Poly, m: Monomial, w: Rational) -> Option<()> {
        let cos_sq = m
            .iter()
            .position(|&(id, e)| e >= 2 && matches!(self.ctx.node(id), Node::Func(Func::Cos, _)));
        if let Some(k) = cos_sq {
            // cos^(2h + r) u = cos^r u (1 − sin² u)^h = Σⱼ C(h, j) (−1)ʲ sin^(2j) u cos^r u,
            // inserted term by term (splitting off one cos² at a time made
            // 2^h insertions: cos(q)^64 ran for minutes)
            let (cid, e) = m[k];
            let Node::Func(_, u) = *self.ctx.node(cid) else {
                unreachable!()
            };
            let sin = self.ctx.func(Func::Sin, u);
            let (h, r) = (e / 2, e % 2);
            let mut rest = m.clone();
            if r == 0 {
                rest.remove(k);
            } else {
                rest[k].1 = r;
            }
            let mut binom: i128 = 1;
            for j in 0..=h {
                let c = Rational::new(if j % 2 == 0 { binom } else { -binom }, 1)?;
                let term = if j == 0 {
                    rest.clone()
                } else {
                    mono_mul(&rest, &vec![(sin, 2 * j)])
                };
                self.insert(p, term, w.checked_mul(c)?)?;
                // C(h, j + 1) = C(h, j) (h − j) / (j + 1), exact
                binom = binom.checked_mul(i128::from(h - j))? / i128::from(j + 1);
            }
            return Some(());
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
        build_poly(self.ctx, p)
    }
}

/// Greedy multivariate Horner form of an expanded polynomial: the factor
/// (a base with the sign of its exponent) found in the most monomials is
/// taken out, `p = a·p₁ + p₀`, and both parts are factored again; the
/// rational content of `p₁` is pulled in front so that `2a(x + y)` costs
/// one multiplication by 2, not two. Ties go to the lowest node id, so the
/// result is deterministic and equal sub-polynomials of different outputs
/// become one node.
fn horner(ctx: &mut Ctx, p: Poly, inner: &[Id]) -> Id {
    if p.len() <= 1 {
        return build_poly(ctx, &p);
    }
    let mut count: BTreeMap<(Id, bool), usize> = BTreeMap::new();
    for m in p.keys() {
        for &(b, e) in m {
            *count.entry((b, e > 0)).or_default() += 1;
        }
    }
    // Atoms outside `inner` are taken out first (among those used twice).
    let outer = |k: &(Id, bool), c: usize| c >= 2 && !inner.contains(&k.0);
    let any_outer = count.iter().any(|(k, &c)| outer(k, c));
    let best = count
        .iter()
        .filter(|(k, &c)| !any_outer || outer(k, c))
        .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
        .map(|(&k, &c)| (k, c));
    let Some(((base, positive), uses)) = best else {
        return build_poly(ctx, &p);
    };
    if uses < 2 {
        return build_poly(ctx, &p);
    }
    let step = if positive { 1 } else { -1 };
    let (mut with, mut without) = (Poly::new(), Poly::new());
    for (m, w) in p {
        match m
            .iter()
            .position(|&(b, e)| b == base && (e > 0) == positive)
        {
            Some(k) => {
                let mut m = m;
                m[k].1 -= step;
                if m[k].1 == 0 {
                    m.remove(k);
                }
                with.insert(m, w);
            }
            None => {
                without.insert(m, w);
            }
        }
    }
    // Divide the content out of every coefficient, or out of none when one
    // quotient would overflow (leaving one unscaled would change the value).
    let mut content = content(&with);
    let scaled: Option<Vec<Rational>> = content
        .recip()
        .and_then(|inv| with.values().map(|w| w.checked_mul(inv)).collect());
    match scaled {
        Some(ws) => {
            for (w, s) in with.values_mut().zip(ws) {
                *w = s;
            }
        }
        None => content = Rational::ONE,
    }
    let factor = horner(ctx, with, inner);
    let a = ctx.pow(base, step);
    let prod = ctx.mul2(a, factor);
    let prod = ctx.scale(prod, content);
    let rest = horner(ctx, without, inner);
    ctx.add2(prod, rest)
}

/// The positive rational whose multiples all coefficients are (gcd of the
/// numerators over lcm of the denominators), or one if that would overflow.
fn content(p: &Poly) -> Rational {
    fn gcd(a: i128, b: i128) -> i128 {
        if b == 0 {
            a.abs()
        } else {
            gcd(b, a % b)
        }
    }
    let (mut num, mut den) = (0i128, 1i128);
    for w in p.values() {
        num = gcd(num, i128::from(w.numer()));
        let d = i128::from(w.denom());
        den = match (den / gcd(den, d)).checked_mul(d) {
            Some(v) if v <= i128::from(i64::MAX) => v,
            _ => return Rational::ONE,
        };
    }
    if num == 0 {
        return Rational::ONE;
    }
    Rational::new(num, den).unwrap_or(Rational::ONE)
}

fn build_poly(ctx: &mut Ctx, p: &Poly) -> Id {
    let mut terms = Vec::with_capacity(p.len());
    for (m, w) in p {
        let factors: Vec<Id> = m.iter().map(|&(b, e)| ctx.pow(b, e)).collect();
        let prod = ctx.mul(&factors);
        terms.push(ctx.scale(prod, *w));
    }
    ctx.add(&terms)
}

/// `e` expanded as by [`expand_trig`] and then put in greedy Horner form, or
/// `None` when the expansion would exceed `limit` terms. Atoms in `inner`
/// are factored out only after all others, so they end up in the innermost
/// coefficients (parameters there become small sums such as
/// `m₃ + m₄ + m₅`, shared by every entry that needs them).
pub fn expand_factored(ctx: &mut Ctx, e: Id, limit: usize, inner: &[Id]) -> Option<Id> {
    let mut ex = Expander::new(ctx, limit);
    let p = ex.poly(e)?;
    Some(horner(ex.ctx, p, inner))
}

/// For each `inner` set, `entries` each expanded and put in greedy Horner
/// form with those atoms innermost ([`expand_factored`]); an entry whose
/// expansion exceeds `limit` terms stays as it is. One expansion serves all
/// entries and all sets (their expansions share sub-expansions).
pub fn horner_forms(ctx: &mut Ctx, entries: &[Id], limit: usize, inners: &[&[Id]]) -> Vec<Vec<Id>> {
    let mut ex = Expander::new(ctx, limit);
    let polys: Vec<Option<Poly>> = entries.iter().map(|&e| ex.poly(e)).collect();
    drop(ex.memo);
    inners
        .iter()
        .map(|inner| {
            entries
                .iter()
                .zip(&polys)
                .map(|(&e, p)| match p {
                    Some(p) => horner(ctx, p.clone(), inner),
                    None => e,
                })
                .collect()
        })
        .collect()
}

/// `e` expanded into monomials with `cos²u → 1 − sin²u`, or `None` when the
/// expansion would hold more than `limit` terms (or an exact constant overflows).
pub fn expand_trig(ctx: &mut Ctx, e: Id, limit: usize) -> Option<Id> {
    let mut ex = Expander::new(ctx, limit);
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

    /// cos^k q by the binomial (1 − sin²)^(k/2): k/2 + 1 terms, the same
    /// value, and no blow-up for the largest power the language allows.
    #[test]
    fn high_powers_of_cos_expand_by_the_binomial() {
        for k in [2, 3, 7, 20, 64] {
            let mut ctx = Ctx::new();
            let q = ctx.named("q");
            let c = ctx.func(Func::Cos, q);
            let e = ctx.pow(c, k);
            let x = expand_trig(&mut ctx, e, 1000).expect("within the budget");
            if let Node::Add(_, ts) = ctx.node(x) {
                assert!(
                    ts.len() <= (k / 2 + 1) as usize,
                    "cos^{k}: {} terms",
                    ts.len()
                );
            }
            let ev = crate::expr::Evaluator::new(&ctx, &[e, x]);
            for v in [0.0, 0.3, 1.1, -2.0] {
                let mut env = vec![0.0; ctx.symbol_count()];
                env[ctx.as_sym(q).unwrap().index()] = v;
                let out = ev.eval(&env);
                // the expansion's terms reach Σ C(k/2, j) = 2^(k/2): rounding
                // is relative to that, not to the (small) value
                let scale = 2f64.powi(k / 2);
                assert!(
                    (out[0] - out[1]).abs() <= 1e-14 * scale,
                    "cos^{k} at {v}: {out:?}"
                );
            }
        }
    }

    #[test]
    fn horner_keeps_the_value_and_saves_operations() {
        use crate::opt::cost::op_estimate;
        let mut ctx = Ctx::new();
        let v: Vec<Id> = ["a", "b", "c", "m1", "m2"]
            .iter()
            .map(|n| ctx.named(n))
            .collect();
        let (a, b, c, m1, m2) = (v[0], v[1], v[2], v[3], v[4]);
        let sa = ctx.func(Func::Sin, a);
        // (m1 + m2)·sin a·(b + c) + 2·m2·b·c, written out expanded
        let terms = [
            ctx.mul(&[m1, sa, b]),
            ctx.mul(&[m1, sa, c]),
            ctx.mul(&[m2, sa, b]),
            ctx.mul(&[m2, sa, c]),
            {
                let t = ctx.mul(&[m2, b, c]);
                ctx.scale(t, Rational::int(2))
            },
        ];
        let e = ctx.add(&terms);
        let params = [m1, m2];
        for inner in [&[][..], &params[..]] {
            let f = expand_factored(&mut ctx, e, 100, inner).unwrap();
            assert!(op_estimate(&ctx, &[f]) < op_estimate(&ctx, &[e]));
            let mut rng = crate::rng::Rng::new(7);
            for _ in 0..50 {
                let env: Vec<f64> = (0..ctx.symbol_count())
                    .map(|_| rng.uniform(-2.0, 2.0))
                    .collect();
                let (x, y) = (ctx.eval(e, &env), ctx.eval(f, &env));
                assert!(
                    (x - y).abs() <= 1e-12 * (1.0 + x.abs()),
                    "{} vs {}",
                    ctx.display(e),
                    ctx.display(f)
                );
            }
        }
        // With the parameters innermost, m1 + m2 is one shared coefficient.
        let f = expand_factored(&mut ctx, e, 100, &params).unwrap();
        let m12 = ctx.add2(m1, m2);
        assert!(ctx.reachable(&[f]).contains(&m12), "{}", ctx.display(f));
        // cheaper_form never returns a more expensive set.
        let set = crate::opt::cheaper_form(&mut ctx, &[e, sa, m12], 100, &params);
        assert!(op_estimate(&ctx, &set) <= op_estimate(&ctx, &[e, sa, m12]));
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
