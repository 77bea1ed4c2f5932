//! `opt::cost`: the one operation estimate every choice of form is made by.
//!
//! The emitter binds every node used twice by one `let` (the CSE decision,
//! [`shared_nodes`]) and inlines the rest, so the operations of emitted code
//! are a sum over reachable nodes; [`op_estimate`] computes that sum without
//! emitting, and a test holds it equal to the emitter's own count
//! (`emit::codegen::op_count`).

use std::collections::{HashMap, HashSet};
use std::fmt;

use crate::expr::{Ctx, Id, Node};

/// Floating-point operations in emitted code, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OpCount {
    /// additions and subtractions
    pub add: usize,
    /// multiplications
    pub mul: usize,
    /// divisions
    pub div: usize,
    /// negations
    pub neg: usize,
    /// elementary function calls (sin, cos, …, powi)
    pub call: usize,
}

impl OpCount {
    /// All operations.
    pub fn total(&self) -> usize {
        self.add + self.mul + self.div + self.neg + self.call
    }
}

impl std::ops::AddAssign for OpCount {
    fn add_assign(&mut self, o: OpCount) {
        self.add += o.add;
        self.mul += o.mul;
        self.div += o.div;
        self.neg += o.neg;
        self.call += o.call;
    }
}

impl fmt::Display for OpCount {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ops ({} add, {} mul, {} div, {} neg, {} call)",
            self.total(),
            self.add,
            self.mul,
            self.div,
            self.neg,
            self.call
        )
    }
}

/// The operations that emitting `roots` together (with CSE) would count,
/// computed without emitting: every reachable node is emitted exactly once
/// (bound by a `let` or inlined at its single use), so this is the sum of
/// each node's own cost under the rules of the emitter (checked against the
/// emitter in the tests). Used to choose between equivalent forms.
pub fn op_estimate(ctx: &Ctx, roots: &[Id]) -> usize {
    let roots_cost: usize = roots.iter().map(|&r| negative_constant(ctx, r)).sum();
    roots_cost
        + reachable_until(ctx, roots, &HashSet::new())
            .into_iter()
            .map(|id| node_cost(ctx, id))
            .sum::<usize>()
}

/// A negative constant is never bound: it costs a negation at every use.
fn negative_constant(ctx: &Ctx, id: Id) -> usize {
    usize::from(matches!(ctx.node(id), Node::Const(r) if r.is_negative()))
}

/// The operations the emitter spends on one node (its uses of negative
/// constants included), under the rules [`op_estimate`] sums.
pub fn node_cost(ctx: &Ctx, id: Id) -> usize {
    let power = |k: i32| -> usize {
        match k.unsigned_abs() {
            k if k > 4 => 1,
            k => k as usize - 1,
        }
    };
    let mut ops = 0;
    ctx.for_each_child(id, |c| ops += negative_constant(ctx, c));
    ops + match ctx.node(id) {
        Node::Sym(_) | Node::Share(_) | Node::Const(_) => 0,
        Node::Func(..) => 1,
        Node::Add(c, ts) => {
            let scaled = ts.iter().filter(|(_, w)| !w.abs().is_one()).count();
            let parts = ts.len() + usize::from(!c.is_zero());
            // The emitter leads with a positive part when there is one.
            let leads_negative =
                (c.is_zero() || c.is_negative()) && ts.iter().all(|(_, w)| w.is_negative());
            scaled + parts - 1 + usize::from(leads_negative)
        }
        Node::Mul(fs) => {
            let num = fs.iter().filter(|(_, k)| *k > 0).count();
            let den = fs.len() - num;
            let powers: usize = fs.iter().map(|(_, k)| power(*k)).sum();
            powers + num.saturating_sub(1) + den.saturating_sub(1) + usize::from(den > 0)
        }
    }
}

/// The CSE decision: the non-leaf nodes reachable from `outputs` that are
/// used more than once, in id order (children first); each becomes one `let`.
pub fn shared_nodes(ctx: &Ctx, outputs: &[Id]) -> Vec<Id> {
    shared_nodes_until(ctx, outputs, &HashSet::new())
}

/// The nodes reachable from `roots` without descending into `stop` (whose
/// members are included), in id order.
pub(crate) fn reachable_until(ctx: &Ctx, roots: &[Id], stop: &HashSet<Id>) -> Vec<Id> {
    let mut seen = HashSet::new();
    let mut stack: Vec<Id> = roots.to_vec();
    while let Some(id) = stack.pop() {
        if seen.insert(id) && !stop.contains(&id) {
            ctx.for_each_child(id, |c| stack.push(c));
        }
    }
    let mut order: Vec<Id> = seen.into_iter().collect();
    order.sort();
    order
}

/// [`shared_nodes`] with the nodes of `stop` already computed elsewhere:
/// they are neither bound again nor looked into.
pub(crate) fn shared_nodes_until(ctx: &Ctx, outputs: &[Id], stop: &HashSet<Id>) -> Vec<Id> {
    let order = if stop.is_empty() {
        ctx.reachable(outputs)
    } else {
        reachable_until(ctx, outputs, stop)
    };
    let inner: Vec<Id> = order
        .iter()
        .copied()
        .filter(|id| !stop.contains(id))
        .collect();
    let uses = use_counts(ctx, &inner, outputs);
    inner
        .into_iter()
        .filter(|id| {
            uses.get(id).copied().unwrap_or(0) >= 2
                && !matches!(ctx.node(*id), Node::Const(_) | Node::Sym(_))
        })
        .collect()
}

fn use_counts(ctx: &Ctx, order: &[Id], outputs: &[Id]) -> HashMap<Id, usize> {
    let mut uses: HashMap<Id, usize> = HashMap::new();
    for &id in order {
        match ctx.node(id) {
            Node::Mul(fs) => {
                for (b, k) in fs.iter() {
                    *uses.entry(*b).or_default() += if k.abs() >= 2 { 2 } else { 1 };
                }
            }
            _ => ctx.for_each_child(id, |c| *uses.entry(c).or_default() += 1),
        }
    }
    for &o in outputs {
        *uses.entry(o).or_default() += 1;
    }
    uses
}
