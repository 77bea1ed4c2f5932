//! 3-vectors and 3 × 3 matrices of expressions: the products the kinematics
//! derivation and the recursion (`opt::recursive`) both build.

use crate::expr::{Ctx, Id};

/// A 3-vector of expressions.
pub type Vec3 = [Id; 3];
/// A 3 × 3 matrix of expressions.
pub type Mat3 = [[Id; 3]; 3];

/// a · b.
pub fn dot(ctx: &mut Ctx, a: &Vec3, b: &Vec3) -> Id {
    let terms: Vec<Id> = (0..3).map(|k| ctx.mul2(a[k], b[k])).collect();
    ctx.add(&terms)
}

/// a × b, each entry passed through `finish` as it is built (the
/// kinematics derivation simplifies there; the recursion keeps it).
pub fn cross_with(
    ctx: &mut Ctx,
    a: &Vec3,
    b: &Vec3,
    mut finish: impl FnMut(&mut Ctx, Id) -> Id,
) -> Vec3 {
    let mut out = *a;
    for (i, o) in out.iter_mut().enumerate() {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        let x = ctx.mul2(a[j], b[k]);
        let y = ctx.mul2(a[k], b[j]);
        let e = ctx.sub(x, y);
        *o = finish(ctx, e);
    }
    out
}

/// a × b.
pub fn cross(ctx: &mut Ctx, a: &Vec3, b: &Vec3) -> Vec3 {
    cross_with(ctx, a, b, |_, e| e)
}

/// m a.
pub fn mat_vec(ctx: &mut Ctx, m: &Mat3, a: &Vec3) -> Vec3 {
    [0, 1, 2].map(|r| {
        let terms: Vec<Id> = (0..3).map(|k| ctx.mul2(m[r][k], a[k])).collect();
        ctx.add(&terms)
    })
}
