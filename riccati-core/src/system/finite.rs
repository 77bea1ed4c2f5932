//! The last validity check of an arm: every emitted function evaluated at
//! the parameter defaults on sampled states, before anything is written.
//! The model pass evaluates M, G, V and a written C; a function derived
//! from them can still fail where they do not: `sqrt(q1^2)` is finite
//! everywhere, its derivative q1/√(q1²) is 0/0 at q1 = 0, so
//! `dynamics_jacobian` would return NaN at the home position.

use super::{Role, Shape, System};
use crate::emit::functions::FUNCTIONS;
use crate::error::Error;
use crate::expr::{Evaluator, Id};
use crate::model::Model;
use crate::rng::Rng;

/// The states sampled: q = q̇ = 0 first, then uniform in [−1.5, 1.5] as
/// the model pass samples M; then the corners of the position limits
/// ([`limit_corners`]), at rest.
const STATES: usize = 8;

/// The outputs of a function's shape, flattened row by row, each with its
/// index as the generated code writes it (`[i]`, `[i][j]`, `.0[i][j]`).
fn flatten(shape: Shape) -> Vec<(Id, String)> {
    let rows = |m: Vec<Vec<Id>>, pre: &str| -> Vec<(Id, String)> {
        let mut out = Vec::new();
        for (i, row) in m.into_iter().enumerate() {
            for (j, id) in row.into_iter().enumerate() {
                out.push((id, format!("{pre}[{i}][{j}]")));
            }
        }
        out
    };
    match shape {
        Shape::Vector(v) => v
            .into_iter()
            .enumerate()
            .map(|(i, id)| (id, format!("[{i}]")))
            .collect(),
        Shape::Matrix(m) => rows(m, ""),
        Shape::Pair(a, b) => {
            let mut out = rows(a, ".0");
            out.extend(rows(b, ".1"));
            out
        }
    }
}

/// The first emitted function that is not finite at the defaults on a
/// sampled state (with S = I, x_ref = u = 0 and v = δs = 1), named with
/// its output's index and the state, at the arm's name.
pub(super) fn not_finite(model: &Model, sys: &System) -> Option<Error> {
    let ctx = &model.ctx;
    let (q_w, r_w) = (model.q_weight.dense(), model.r_weight.dense());
    let mut env = vec![0.0; ctx.symbol_count()];
    let mut joints = vec![None; sys.dof];
    let mut velocities = vec![None; sys.dof];
    for &(id, role) in &sys.inputs {
        let Some(s) = ctx.as_sym(id) else { continue };
        env[s.index()] = match role {
            Role::Param(i) => model.params[i].1,
            Role::QWeight(i, j) => q_w[i][j],
            Role::RWeight(i, j) => r_w[i][j],
            Role::S(i, j) => f64::from(u8::from(i == j)),
            Role::V(_) | Role::Ds(..) => 1.0,
            Role::Q(i) => {
                joints[i] = Some(s.index());
                0.0
            }
            Role::Dq(i) => {
                velocities[i] = Some(s.index());
                0.0
            }
            Role::XRef(_) | Role::U(_) => 0.0,
        };
    }
    let outputs: Vec<(&str, (Id, String))> = FUNCTIONS
        .iter()
        .flat_map(|f| {
            flatten(sys.equations(f.id))
                .into_iter()
                .map(|o| (f.name, o))
        })
        .collect();
    let roots: Vec<Id> = outputs.iter().map(|(_, (id, _))| *id).collect();
    let ev = Evaluator::new(ctx, &roots);
    let mut rng = Rng::new(0x00f1_7e5e_ed5a);
    let corners = limit_corners(model);
    for k in 0..STATES + corners.len() {
        let mut qs = Vec::with_capacity(joints.len());
        for (i, (jq, jv)) in joints.iter().zip(&velocities).enumerate() {
            let (q, v) = if k == 0 {
                (0.0, 0.0)
            } else if k >= STATES {
                (corners[k - STATES][i], 0.0)
            } else {
                (rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5))
            };
            for (slot, x) in [(jq, q), (jv, v)] {
                if let Some(s) = slot {
                    env[*s] = x;
                }
            }
            qs.push(q);
        }
        let vals = ev.eval(&env);
        if let Some(at) = vals.iter().position(|v| !v.is_finite()) {
            let (name, (_, index)) = &outputs[at];
            let state: Vec<String> = (model.joints.iter().zip(&qs))
                .map(|(j, q)| format!("{j} = {q:.3}"))
                .collect();
            return Some(Error::new(
                model.span,
                format!(
                    "`{}`: the generated `{name}` is not finite ({}) in its output {index} at the parameter defaults at {}{}; a square root, logarithm or division reaches zero there in M, C, G or one of their derivatives",
                    model.name,
                    vals[at],
                    state.join(", "),
                    match k {
                        0 => " (at rest)",
                        k if k >= STATES => " (a corner of the position limits, at rest)",
                        _ => " (and sampled velocities)",
                    },
                ),
            ));
        }
    }
    None
}

/// The corners of the joints' position limits (a joint without a finite
/// bound on one side takes 0 there): all 2ⁿ of them up to 4 joints, else
/// the four where every joint, or every other one, is at its lower or its
/// upper bound. None without `position_limit`.
fn limit_corners(model: &Model) -> Vec<Vec<f64>> {
    let Some(limits) = &model.limits.position else {
        return Vec::new();
    };
    let n = limits.len();
    let at = |i: usize, upper: bool| {
        let v = limits[i][usize::from(upper)];
        if v.is_finite() {
            v
        } else {
            0.0
        }
    };
    let patterns: Vec<Vec<bool>> = if n <= 4 {
        (0..1usize << n)
            .map(|c| (0..n).map(|i| c >> i & 1 == 1).collect())
            .collect()
    } else {
        [(false, false), (true, true), (false, true), (true, false)]
            .iter()
            .map(|&(even, odd)| {
                (0..n)
                    .map(|i| if i % 2 == 0 { even } else { odd })
                    .collect()
            })
            .collect()
    };
    patterns
        .iter()
        .map(|p| p.iter().enumerate().map(|(i, &u)| at(i, u)).collect())
        .collect()
}
