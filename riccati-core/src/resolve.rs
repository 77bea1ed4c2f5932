//! `resolve`: arm-language expressions onto the expression DAG.
//!
//! [`lower`] is the one walker from [`Expr`] to [`Id`]; what a name means is
//! the caller's [`Names`]: the arm's joints, velocities and parameters
//! ([`ArmNames`]), a hand derivation's symbols (xtask compare), or the time
//! of a reference trajectory (simulate's `--ref`). Exact faults (a division
//! by an exact zero, ln 0) are errors at the expression that met them.

use proc_macro2::{Ident, Span};

use crate::error::Error;
use crate::expr::{Ctx, Id};
use crate::syntax::{BinOp, Expr};

/// What the names in an expression stand for.
pub trait Names {
    /// The node `name` stands for, or an error at it.
    fn resolve(&mut self, ctx: &mut Ctx, name: &Ident) -> Result<Id, Error>;

    /// What to do about a number with more digits than exact arithmetic
    /// holds, appended to the error.
    fn float_hint(&self, text: &str) -> String {
        let _ = text;
        "round it".into()
    }
}

/// `e` on `ctx`, its names resolved by `names`.
pub fn lower(ctx: &mut Ctx, e: &Expr, names: &mut impl Names) -> Result<Id, Error> {
    let id = lower_rec(ctx, e, names)?;
    let at = ctx.fault_span().unwrap_or(e.span());
    if let Some(f) = ctx.take_fault() {
        return Err(Error::new(at, f));
    }
    Ok(id)
}

fn lower_rec(ctx: &mut Ctx, e: &Expr, names: &mut impl Names) -> Result<Id, Error> {
    // the operands first, each marked with its own origin
    let operands: Vec<Id> = match e {
        Expr::Neg(a, _) | Expr::Pow(a, _, _) | Expr::Call(_, a, _) => {
            vec![lower_rec(ctx, a, names)?]
        }
        Expr::Bin(_, a, b, _) => vec![lower_rec(ctx, a, names)?, lower_rec(ctx, b, names)?],
        _ => Vec::new(),
    };
    // the nodes built for `e` itself come from `e`
    let prev = ctx.set_origin(Some(e.span()));
    let id = combine(ctx, e, &operands, names);
    ctx.restore_origin(prev);
    id
}

/// The node of `e` from its lowered operands.
fn combine(ctx: &mut Ctx, e: &Expr, operands: &[Id], names: &mut impl Names) -> Result<Id, Error> {
    Ok(match e {
        Expr::Num(r, _) => ctx.num(*r),
        Expr::Float(_, text, span) => {
            return Err(Error::new(
                *span,
                format!(
                    "`{text}` has more digits than exact arithmetic holds; {}",
                    names.float_hint(text)
                ),
            ))
        }
        Expr::Ident(id) => names.resolve(ctx, id)?,
        Expr::Neg(..) => ctx.neg(operands[0]),
        Expr::Bin(op, ..) => {
            let (a, b) = (operands[0], operands[1]);
            match op {
                BinOp::Add => ctx.add2(a, b),
                BinOp::Sub => ctx.sub(a, b),
                BinOp::Mul => ctx.mul2(a, b),
                BinOp::Div => {
                    if ctx.is_zero(b) {
                        return Err(Error::new(e.span(), "division by zero"));
                    }
                    ctx.div(a, b)
                }
            }
        }
        Expr::Pow(_, k, _) => {
            let a = operands[0];
            if *k < 0 && ctx.is_zero(a) {
                return Err(Error::new(e.span(), "zero raised to a negative power"));
            }
            ctx.pow(a, *k)
        }
        Expr::Call(f, ..) => ctx.func(*f, operands[0]),
    })
}

/// The value of a numbers-only expression holding a [`Expr::Float`]
/// (evaluated in `f64`; `None` when it has no floats or names anything).
pub fn float_value(e: &Expr) -> Option<f64> {
    fn has_float(e: &Expr) -> bool {
        match e {
            Expr::Float(..) => true,
            Expr::Num(..) | Expr::Ident(_) => false,
            Expr::Neg(a, _) | Expr::Pow(a, _, _) | Expr::Call(_, a, _) => has_float(a),
            Expr::Bin(_, a, b, _) => has_float(a) || has_float(b),
        }
    }
    fn eval(e: &Expr) -> Option<f64> {
        Some(match e {
            Expr::Float(v, ..) => *v,
            Expr::Num(r, _) => r.to_f64(),
            Expr::Ident(_) => return None,
            Expr::Neg(a, _) => -eval(a)?,
            Expr::Pow(a, k, _) => eval(a)?.powi(*k),
            Expr::Call(f, a, _) => f.apply(eval(a)?),
            Expr::Bin(op, a, b, _) => op.apply(eval(a)?, eval(b)?),
        })
    }
    if has_float(e) {
        eval(e)
    } else {
        None
    }
}

/// Which of an arm's names an entry may use.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Scope {
    /// Joints and parameters (M, G, V, the kinematics block).
    Positions,
    /// Joints, velocities and parameters (C).
    States,
    /// Numbers only (parameter values, weights).
    Constants,
}

/// An arm's names: joints `q`, velocities `dq`, parameters, and `pi` inside
/// a kinematics block.
pub struct ArmNames<'a> {
    /// Joint names.
    pub joints: &'a [String],
    /// Velocity names (`d` + joint).
    pub velocities: &'a [String],
    /// Parameter names.
    pub params: &'a [String],
    /// The node `pi` resolves to (kinematics blocks only).
    pub pi: Option<Id>,
    /// What the entry being lowered may use.
    pub scope: Scope,
}

impl ArmNames<'_> {
    fn unknown(&self, name: &str, span: Span) -> Error {
        if self.scope == Scope::Constants {
            return Error::new(span, format!("expected a number, found `{name}`"));
        }
        let vel = if self.scope == Scope::States {
            format!(", a velocity ({})", self.velocities.join(", "))
        } else {
            String::new()
        };
        let params = if self.params.is_empty() {
            "no parameters are declared".to_string()
        } else {
            format!("a parameter ({})", self.params.join(", "))
        };
        Error::new(
            span,
            format!(
                "unknown identifier `{name}`; expected a joint ({}){vel} or {params}",
                self.joints.join(", ")
            ),
        )
    }
}

impl Names for ArmNames<'_> {
    fn resolve(&mut self, ctx: &mut Ctx, id: &Ident) -> Result<Id, Error> {
        let name = id.to_string();
        let is_joint = self.joints.contains(&name);
        let is_vel = self.velocities.contains(&name);
        let is_param = self.params.contains(&name);
        if let (Some(pi), "pi", false) = (self.pi, name.as_str(), is_param || is_joint) {
            return Ok(pi);
        }
        match self.scope {
            Scope::Constants if is_joint || is_vel || is_param => Err(Error::new(
                id.span(),
                format!("expected a number, found `{name}`"),
            )),
            Scope::Positions if is_vel => Err(Error::new(
                id.span(),
                format!(
                    "`{name}` is a velocity; this entry may depend on joints and parameters only"
                ),
            )),
            _ if is_joint || is_vel || is_param => Ok(ctx.named(&name)),
            _ => Err(self.unknown(&name, id.span())),
        }
    }

    fn float_hint(&self, text: &str) -> String {
        format!("write it as a parameter (`params: {{ name: {text} }}`) and use the name here")
    }
}

/// The finite value of a constant expression (a parameter default or a
/// weight entry): exact when it has no floats, in `f64` when it has.
pub fn constant(ctx: &mut Ctx, e: &Expr, names: &mut ArmNames<'_>) -> Result<f64, Error> {
    if let Some(v) = float_value(e) {
        return Ok(v);
    }
    let scope = std::mem::replace(&mut names.scope, Scope::Constants);
    let id = lower(ctx, e, names);
    names.scope = scope;
    let v = ctx.eval(id?, &[]);
    if !v.is_finite() {
        return Err(Error::new(e.span(), "this value is not a finite number"));
    }
    Ok(v)
}
