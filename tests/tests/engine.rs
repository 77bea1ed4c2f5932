//! The symbolic engine against independent arithmetic: random expression
//! trees are evaluated directly in `f64` (a naive recursive evaluator written
//! here) and through the canonical DAG; derivatives against central finite
//! differences; canonical construction and CSE are idempotent and keep values.

use std::collections::HashMap;

use proptest::prelude::*;
use riccati_core::expr::{Ctx, Evaluator, Func, Id};
use riccati_core::opt::cost::shared_nodes;
use riccati_core::rational::Rational;

/// An expression tree independent of the engine.
#[derive(Clone, Debug)]
enum Tree {
    Var(usize),
    Num(i64, i64),
    Add(Box<Tree>, Box<Tree>),
    Sub(Box<Tree>, Box<Tree>),
    Mul(Box<Tree>, Box<Tree>),
    Div(Box<Tree>, Box<Tree>),
    Pow(Box<Tree>, i32),
    Neg(Box<Tree>),
    Call(Func, Box<Tree>),
}

const VARS: usize = 3;

fn tree() -> impl Strategy<Value = Tree> {
    let leaf = prop_oneof![
        (0..VARS).prop_map(Tree::Var),
        (-5i64..6, 1i64..4).prop_map(|(n, d)| Tree::Num(n, d)),
    ];
    leaf.prop_recursive(5, 40, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Tree::Add(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Tree::Sub(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Tree::Mul(Box::new(a), Box::new(b))),
            // Denominators kept away from zero: 2 + b².
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Tree::Div(
                Box::new(a),
                Box::new(Tree::Add(
                    Box::new(Tree::Num(2, 1)),
                    Box::new(Tree::Pow(Box::new(b), 2))
                ))
            )),
            (inner.clone(), -3i32..4).prop_map(|(a, k)| if k < 0 {
                Tree::Pow(
                    Box::new(Tree::Add(
                        Box::new(Tree::Num(3, 1)),
                        Box::new(Tree::Pow(Box::new(a), 2)),
                    )),
                    k,
                )
            } else {
                Tree::Pow(Box::new(a), k)
            }),
            inner.clone().prop_map(|a| Tree::Neg(Box::new(a))),
            inner
                .clone()
                .prop_map(|a| Tree::Call(Func::Sin, Box::new(a))),
            inner
                .clone()
                .prop_map(|a| Tree::Call(Func::Cos, Box::new(a))),
            // Arguments kept in the functions' domains.
            inner.clone().prop_map(|a| Tree::Call(
                Func::Sqrt,
                Box::new(Tree::Add(
                    Box::new(Tree::Num(1, 1)),
                    Box::new(Tree::Pow(Box::new(a), 2))
                ))
            )),
            inner
                .clone()
                .prop_map(|a| Tree::Call(Func::Exp, Box::new(Tree::Call(Func::Sin, Box::new(a))))),
            inner.prop_map(|a| Tree::Call(
                Func::Ln,
                Box::new(Tree::Add(
                    Box::new(Tree::Num(2, 1)),
                    Box::new(Tree::Call(Func::Cos, Box::new(a)))
                ))
            )),
        ]
    })
}

fn naive(t: &Tree, x: &[f64]) -> f64 {
    match t {
        Tree::Var(i) => x[*i],
        Tree::Num(n, d) => *n as f64 / *d as f64,
        Tree::Add(a, b) => naive(a, x) + naive(b, x),
        Tree::Sub(a, b) => naive(a, x) - naive(b, x),
        Tree::Mul(a, b) => naive(a, x) * naive(b, x),
        Tree::Div(a, b) => naive(a, x) / naive(b, x),
        Tree::Pow(a, k) => naive(a, x).powi(*k),
        Tree::Neg(a) => -naive(a, x),
        Tree::Call(f, a) => f.apply(naive(a, x)),
    }
}

fn build(c: &mut Ctx, t: &Tree) -> Id {
    match t {
        Tree::Var(i) => c.named(&format!("x{i}")),
        Tree::Num(n, d) => c.num(Rational::new(i128::from(*n), i128::from(*d)).unwrap()),
        Tree::Add(a, b) => {
            let (a, b) = (build(c, a), build(c, b));
            c.add2(a, b)
        }
        Tree::Sub(a, b) => {
            let (a, b) = (build(c, a), build(c, b));
            c.sub(a, b)
        }
        Tree::Mul(a, b) => {
            let (a, b) = (build(c, a), build(c, b));
            c.mul2(a, b)
        }
        Tree::Div(a, b) => {
            let (a, b) = (build(c, a), build(c, b));
            c.div(a, b)
        }
        Tree::Pow(a, k) => {
            let a = build(c, a);
            c.pow(a, *k)
        }
        Tree::Neg(a) => {
            let a = build(c, a);
            c.neg(a)
        }
        Tree::Call(f, a) => {
            let a = build(c, a);
            c.func(*f, a)
        }
    }
}

fn ctx_with_vars() -> Ctx {
    let mut c = Ctx::new();
    for i in 0..VARS {
        c.symbol(&format!("x{i}"));
    }
    c
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

fn point() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-1.5..1.5f64, VARS)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// Canonical construction keeps the value of the naive tree.
    #[test]
    fn simplification_keeps_values(t in tree(), x in point()) {
        let mut c = ctx_with_vars();
        let e = build(&mut c, &t);
        // Exact constants beyond i64 are reported as a fault, never rounded;
        // such (rare, nested-power) trees are outside this property.
        prop_assume!(c.fault().is_none());
        let want = naive(&t, &x);
        let got = c.eval(e, &x);
        prop_assume!(want.is_finite() && want.abs() < 1e8);
        prop_assert!(close(got, want, 1e-9), "{} : got {got}, want {want}", c.display(e));
    }

    /// Building a canonical node again through the builders returns it unchanged.
    #[test]
    fn simplification_is_idempotent(t in tree()) {
        let mut c = ctx_with_vars();
        let e = build(&mut c, &t);
        let again = c.rebuild(e);
        prop_assert_eq!(again, e, "{} vs {}", c.display(e), c.display(again));
    }

    /// ∂e/∂xᵢ against a central finite difference.
    #[test]
    fn derivatives_match_finite_differences(t in tree(), x in point(), i in 0..VARS) {
        let mut c = ctx_with_vars();
        let e = build(&mut c, &t);
        let s = c.lookup_symbol(&format!("x{i}")).unwrap();
        let d = c.diff(e, s);
        // As above: an exact constant beyond i64 is a reported fault (the
        // tree is rejected), not a value to differentiate.
        prop_assume!(c.fault().is_none());
        let h = 1e-6;
        let mut xp = x.clone();
        xp[i] += h;
        let mut xm = x.clone();
        xm[i] -= h;
        let fd = (naive(&t, &xp) - naive(&t, &xm)) / (2.0 * h);
        let exact = c.eval(d, &x);
        prop_assume!(fd.is_finite() && fd.abs() < 1e4 && naive(&t, &x).abs() < 1e4);
        // second-order differences: error ~ h² f''' + ε f / h
        prop_assert!(close(exact, fd, 1e-4), "d/dx{i} {} = {}: {exact} vs fd {fd}", c.display(e), c.display(d));
    }

    /// CSE keeps values and is idempotent: replacing every shared node by a
    /// fresh symbol defined by a `let` leaves nothing shared for a second pass.
    #[test]
    fn cse_keeps_values_and_is_idempotent(ts in prop::collection::vec(tree(), 1..5), x in point()) {
        let mut c = ctx_with_vars();
        let outs: Vec<Id> = ts.iter().map(|t| build(&mut c, t)).collect();
        let shared = shared_nodes(&c, &outs);
        // The let-program: tK = def_K(previous t's), outputs in terms of the t's.
        let mut to_sym: HashMap<Id, Id> = HashMap::new();
        let mut defs = Vec::new();
        for (k, &n) in shared.iter().enumerate() {
            let def = c.replace(n, &to_sym);
            defs.push(def);
            let t = c.named(&format!("t{k}"));
            to_sym.insert(n, t);
        }
        let program_outs: Vec<Id> = outs.iter().map(|&o| c.replace(o, &to_sym)).collect();
        // Evaluate the program: lets in order, then outputs.
        let mut env = x.clone();
        env.resize(c.symbol_count(), f64::NAN);
        for (k, &def) in defs.iter().enumerate() {
            let v = c.eval(def, &env);
            let s = c.lookup_symbol(&format!("t{k}")).unwrap();
            env[s.index()] = v;
        }
        let direct = Evaluator::new(&c, &outs).eval(&env);
        let via_program = Evaluator::new(&c, &program_outs).eval(&env);
        for (a, b) in via_program.iter().zip(&direct) {
            prop_assume!(b.is_finite() && b.abs() < 1e8);
            prop_assert!(close(*a, *b, 1e-9), "program {a} vs direct {b}");
        }
        let mut all = defs.clone();
        all.extend(&program_outs);
        // Every let definition is its own root; nothing inside is shared any more.
        let again = shared_nodes(&c, &all);
        let roots: Vec<Id> = all.clone();
        prop_assert!(again.iter().all(|n| roots.contains(n)), "second CSE pass found new shared nodes");
    }
}

#[test]
fn caret_precedence_is_mathematical() {
    // a + b*c^2 is a + b·c², -x^2 is −(x²); checked by value.
    let src = "derive_riccati::arm! { name: t, joints: [a, b, c], \
               mass: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], \
               gravity: [a + b*c^2, -a^2, 2^-1*a], q_weight: [1, 1, 1, 1, 1, 1], r_weight: [1, 1, 1] }";
    let models = riccati_core::models_from_file(src).unwrap();
    let m = &models[0];
    let env = [2.0, 3.0, 5.0, 0.0, 0.0, 0.0];
    assert_eq!(
        m.ctx.eval(m.gravity.as_ref().unwrap()[0], &env),
        2.0 + 3.0 * 25.0
    );
    assert_eq!(m.ctx.eval(m.gravity.as_ref().unwrap()[1], &env), -4.0);
    assert_eq!(m.ctx.eval(m.gravity.as_ref().unwrap()[2], &env), 1.0);
}

#[test]
fn evaluation_matches_hand_computed_values() {
    let mut c = ctx_with_vars();
    let x0 = c.named("x0");
    let x1 = c.named("x1");
    // sqrt(x0^2 + x1^2) at (3, 4) = 5; cos(x0)^2 + sin(x0)^2 = 1 at any x0
    let a = c.pow(x0, 2);
    let b = c.pow(x1, 2);
    let s = c.add2(a, b);
    let r = c.func(Func::Sqrt, s);
    assert_eq!(c.eval(r, &[3.0, 4.0, 0.0]), 5.0);
    let co = c.func(Func::Cos, x0);
    let si = c.func(Func::Sin, x0);
    let co2 = c.pow(co, 2);
    let si2 = c.pow(si, 2);
    let one = c.add2(co2, si2);
    assert!((c.eval(one, &[0.7, 0.0, 0.0]) - 1.0).abs() < 1e-15);
    // ½·(2·x0) − x0 cancels exactly to the constant 0
    let two_x = c.scale(x0, Rational::int(2));
    let half = c.scale(two_x, Rational::new(1, 2).unwrap());
    let zero = c.sub(half, x0);
    assert!(c.is_zero(zero));
}
