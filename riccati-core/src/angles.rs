//! Sums of angles through the angle-addition formulas, for the
//! trigonometric functions one generated function computes anyway.
//!
//! A typed-in model writes `cos(q2 + q3)` beside `cos q2`, `cos q3` and
//! their sines (a planar arm's M, its C, their derivatives). Each distinct
//! argument is one `sin`/`cos` evaluation (one `sincos` call when the
//! compiler pairs them, two with `libm`), about 20 ns, where
//! cos(b + t) = cos b cos t − sin b sin t and
//! sin(b + t) = sin b cos t + cos b sin t cost three operations each from
//! the parts' values. [`angle_sums`] rewrites a sum's functions so when
//! both parts' sine and cosine are among the function's own (or are
//! rewritten themselves, for a sum of three or more angles); it never adds
//! a function evaluation.
//!
//! **Invariant:** the rewritten expressions equal the written ones exactly
//! (an identity of real numbers); in floating point the formulas' error is
//! a few units of the last place of 1, not of the value, which is how the
//! generated code's error bounds count it (they are derived from the
//! rewritten DAG).

use std::collections::{BTreeMap, HashMap};

use crate::expr::{Ctx, Func, Id, Node};
use crate::rational::Rational;

/// Sine and cosine of one argument, as the DAG computes them.
#[derive(Clone, Copy)]
struct Pair {
    sin: Id,
    cos: Id,
}

/// The `roots` with every `sin(a)`, `cos(a)` of a sum `a = b ± t` whose
/// parts' sines and cosines are all computed among `roots` (originally or
/// by this rewrite) replaced by the angle-addition formula, the result
/// shared. Roots without such sums are returned unchanged.
pub fn angle_sums(ctx: &mut Ctx, roots: &[Id]) -> Vec<Id> {
    // which of sin, cos each argument has among the roots
    let mut seen: BTreeMap<Id, (Option<Id>, Option<Id>)> = BTreeMap::new();
    for id in ctx.reachable(roots) {
        match *ctx.node(id) {
            Node::Func(Func::Sin, a) => seen.entry(a).or_default().0 = Some(id),
            Node::Func(Func::Cos, a) => seen.entry(a).or_default().1 = Some(id),
            _ => {}
        }
    }
    let mut pairs: HashMap<Id, Pair> = seen
        .iter()
        .filter_map(|(&a, &(s, c))| Some((a, Pair { sin: s?, cos: c? })))
        .collect();
    // sums by their number of terms, so a sum's shorter parts come first
    let mut sums: Vec<(usize, Id)> = seen
        .keys()
        .filter_map(|&a| match ctx.node(a) {
            Node::Add(c, ts) if c.is_zero() && ts.len() >= 2 => Some((ts.len(), a)),
            _ => None,
        })
        .collect();
    sums.sort();
    let mut map: HashMap<Id, Id> = HashMap::new();
    for (_, a) in sums {
        let Some((b, t, sign)) = split(ctx, a, &pairs) else {
            continue;
        };
        let (pb, pt) = (pairs[&b], pairs[&t]);
        // cos(b ± t) = cos b cos t ∓ sin b sin t,
        // sin(b ± t) = sin b cos t ± cos b sin t
        let cc = ctx.mul2(pb.cos, pt.cos);
        let ss = ctx.mul2(pb.sin, pt.sin);
        let sc = ctx.mul2(pb.sin, pt.cos);
        let cs = ctx.mul2(pb.cos, pt.sin);
        let ss = ctx.scale(ss, Rational::int(-sign));
        let cs = ctx.scale(cs, Rational::int(sign));
        let cos = ctx.add2(cc, ss);
        let sin = ctx.add2(sc, cs);
        let pair = Pair {
            sin: ctx.share(sin),
            cos: ctx.share(cos),
        };
        let (s, c) = seen[&a];
        if let Some(s) = s {
            map.insert(s, pair.sin);
        }
        if let Some(c) = c {
            map.insert(c, pair.cos);
        }
        pairs.insert(a, pair);
    }
    if map.is_empty() {
        return roots.to_vec();
    }
    ctx.replace_all(roots, &map)
}

/// `a` as `b + sign·t` for the first term t (weight ±1) of the sum such
/// that the sines and cosines of t and of the rest b are both in `pairs`.
fn split(ctx: &mut Ctx, a: Id, pairs: &HashMap<Id, Pair>) -> Option<(Id, Id, i64)> {
    let Node::Add(_, ts) = ctx.node(a).clone() else {
        return None;
    };
    for (k, &(t, w)) in ts.iter().enumerate() {
        let sign = if w == Rational::ONE {
            1
        } else if w == Rational::int(-1) {
            -1
        } else {
            continue;
        };
        if !pairs.contains_key(&t) {
            continue;
        }
        let rest: Vec<Id> = ts
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != k)
            .map(|(_, &(u, v))| ctx.scale(u, v))
            .collect();
        let b = ctx.add(&rest);
        if pairs.contains_key(&b) {
            return Some((b, t, sign));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::opt::cost::op_estimate;

    fn funcs(ctx: &Ctx, roots: &[Id]) -> usize {
        ctx.reachable(roots)
            .into_iter()
            .filter(|&id| matches!(ctx.node(id), Node::Func(..)))
            .count()
    }

    #[test]
    fn sums_of_computed_angles_lose_their_calls_and_keep_their_values() {
        let mut ctx = Ctx::new();
        let q: Vec<Id> = ["q1", "q2", "q3"].iter().map(|n| ctx.named(n)).collect();
        let trig = |ctx: &mut Ctx, a: Id| (ctx.func(Func::Sin, a), ctx.func(Func::Cos, a));
        let (s2, c2) = trig(&mut ctx, q[1]);
        let (s3, c3) = trig(&mut ctx, q[2]);
        let q23 = ctx.add2(q[1], q[2]);
        let (s23, c23) = trig(&mut ctx, q23);
        let d = ctx.sub(q[1], q[2]);
        let cd = ctx.func(Func::Cos, d);
        let (s1, c1) = trig(&mut ctx, q[0]);
        let q123 = ctx.add(&[q[0], q[1], q[2]]);
        let s123 = ctx.func(Func::Sin, q123);
        // cos(q1 + q1): a weight of 2 is not a sum of two computed angles
        let q11 = ctx.add2(q[0], q[0]);
        let c11 = ctx.func(Func::Cos, q11);
        let a = ctx.mul(&[c23, s23, c2]);
        let b = ctx.add(&[s2, c3, s3, cd, s1, c1, s123, c11]);
        let roots = [a, b];
        let out = angle_sums(&mut ctx, &roots);
        // sin q1, cos q1, q2, q3 stay; q2 + q3, q2 − q3 and q1 + q2 + q3 go;
        // cos(2 q1) stays
        assert_eq!(funcs(&ctx, &roots), 11);
        assert_eq!(funcs(&ctx, &out), 7);
        assert!(op_estimate(&ctx, &out) < op_estimate(&ctx, &roots) + 40);
        let mut rng = crate::rng::Rng::new(3);
        for _ in 0..200 {
            let env: Vec<f64> = (0..ctx.symbol_count())
                .map(|_| rng.uniform(-7.0, 7.0))
                .collect();
            for (r, o) in roots.iter().zip(&out) {
                let (x, y) = (ctx.eval(*r, &env), ctx.eval(*o, &env));
                assert!((x - y).abs() <= 1e-14 * (1.0 + x.abs()), "{x} vs {y}");
            }
        }
    }

    #[test]
    fn a_sum_whose_parts_are_not_computed_is_left_alone() {
        let mut ctx = Ctx::new();
        let q1 = ctx.named("q1");
        let q2 = ctx.named("q2");
        let c1 = ctx.func(Func::Cos, q1);
        let q12 = ctx.add2(q1, q2);
        let c12 = ctx.func(Func::Cos, q12);
        // cos q1 alone, no sin q1, no q2: the rewrite would add calls
        let e = ctx.add2(c1, c12);
        assert_eq!(angle_sums(&mut ctx, &[e]), vec![e]);
    }
}
