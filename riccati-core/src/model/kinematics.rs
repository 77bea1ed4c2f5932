//! M(q), V(q) of a serial arm from its kinematic description.
//!
//! Each link i has a local transform Xᵢ(qᵢ) = pre · J(qᵢ) · post from frame
//! i−1 to frame i (see [`Convention`] for what pre, J and post are
//! in each convention), and the axis of joint i is known in one frame f(i)
//! (frame i−1 for standard DH, frame i otherwise) through that frame's origin.
//!
//! The mass matrix is assembled link by link **in the link's own frame**:
//! with Pₖ,f = X_{f+1}⋯Xₖ the pose of frame k in frame f, the axis zⱼ and a
//! point oⱼ of joint j are carried into frame k, and
//!
//! ```text
//! M = Σₖ mₖ Jvₖᵀ Jvₖ + Jωₖᵀ Iₖ Jωₖ,   Jvₖ[:, j] = zⱼ × (cₖ − oⱼ) (revolute) or zⱼ (prismatic),
//!                                    Jωₖ[:, j] = zⱼ (revolute) or 0 (prismatic),
//! ```
//!
//! all in frame k, where the centre of mass cₖ and the inertia Iₖ are
//! constant. This is the same M as the world-frame formula (Jωᵀ R I Rᵀ Jω
//! with world Jacobians) because M is a sum of rotation-invariant inner
//! products, but the entries depend only on q_{j+1..k}, not on q₁..qⱼ, so
//! they stay small. V = −Σ mₖ gᵀ p_cₖ uses the world poses P_{k,0}.
//!
//! Every pose entry and every entry of M and V is expanded with
//! `cos² → 1 − sin²` ([`crate::expand`]) when that stays within a term
//! budget; sin qᵢ and cos qᵢ are the only trigonometric functions of joint
//! variables (angle offsets are expanded by the sum formulas, multiples of
//! π/2 are exact), so they are shared by every entry.

use crate::error::{Error, Errors};
use crate::expand::simplify;
use crate::expr::{Ctx, Func, Id, Sym};
use crate::rational::Rational;
use crate::spatial::Algebra;
pub use crate::spatial::{Mat3, Pose, Vec3};
pub use crate::syntax::{Convention, JointType, KinDef, LinkDef};
use crate::syntax::{Expr, Value};

/// Term budget per expanded entry: beyond it the entry stays unexpanded.
/// Measured on the 6- and 7-DOF arms (operation count of `riccati_rhs`):
/// larger budgets expand entries that are cheaper as products of shared
/// subterms (Panda: budget 400 → 111k operations, 60 → 26k, 16 → 22k), while
/// 16 terms still cover every entry of the planar, SCARA and cylindrical arms.
pub const TERM_BUDGET: usize = 16;

/// What the kinematic derivation needs from the model's lowering.
pub trait Lower {
    /// The arena.
    fn ctx(&mut self) -> &mut Ctx;
    /// An expression of parameters and numbers (and `pi`).
    fn lower(&mut self, e: &Expr) -> Result<Id, Error>;
    /// The symbol standing for π while lowering.
    fn pi(&self) -> Sym;
    /// The joint symbols.
    fn joints(&self) -> Vec<Id>;
}

/// The derived quantities.
pub struct Derived {
    /// M(q)
    pub mass: Vec<Vec<Id>>,
    /// V(q)
    pub potential: Id,
    /// The gravity vector as written, lowered (checked for finiteness at
    /// the defaults at its own location).
    pub gravity: Vec3,
    /// The chain as written, lowered: what the recursive forms of M and C
    /// (`crate::opt::recursive`) are built from, in a frame of their choice.
    pub chain: Vec<Link>,
}

struct Deriver<'a, L: Lower> {
    low: &'a mut L,
    errs: Errors,
}

impl<L: Lower> Deriver<'_, L> {
    fn ctx(&mut self) -> &mut Ctx {
        self.low.ctx()
    }

    fn zero(&mut self) -> Id {
        self.ctx().int(0)
    }

    fn one(&mut self) -> Id {
        self.ctx().int(1)
    }

    fn simp(&mut self, e: Id) -> Id {
        simplify(self.ctx(), e, TERM_BUDGET)
    }

    /// A constant (parameters and numbers; no joints, no π).
    fn constant(&mut self, e: &Expr, what: &str) -> Option<Id> {
        let id = match self.low.lower(e) {
            Ok(id) => id,
            Err(er) => {
                self.errs.push(er);
                return None;
            }
        };
        let pi = self.low.pi();
        let dpi = self.ctx().diff(id, pi);
        if !self.ctx().is_zero(dpi) {
            self.errs.push(Error::new(
                e.span(),
                format!("`pi` may appear in angles only (here: {what})"),
            ));
            return None;
        }
        self.constant_free_of_joints(e, id, what)
    }

    /// `(cos θ, sin θ)` of `θ = joint + angle`, with multiples of π/2 in `angle` exact.
    fn trig(&mut self, angle: &Expr, joint: Option<Id>) -> Option<(Id, Id)> {
        let id = match self.low.lower(angle) {
            Ok(id) => id,
            Err(er) => {
                self.errs.push(er);
                return None;
            }
        };
        let pi_sym = self.low.pi();
        let pi = self.ctx().var(pi_sym);
        let k = self.ctx().diff(id, pi_sym);
        let Some(k) = self.ctx().as_const(k) else {
            self.errs.push(Error::new(
                angle.span(),
                "`pi` may appear in an angle only as a constant multiple (k*pi/2)",
            ));
            return None;
        };
        let kpi = self.ctx().scale(pi, k);
        let rest = self.ctx().sub(id, kpi);
        let twice = k.checked_mul(Rational::int(2));
        let quarters = match twice {
            Some(t) if t.is_integer() => t.numer().rem_euclid(4),
            _ => {
                self.errs.push(Error::new(
                    angle.span(),
                    format!("an angle with `pi` must use a multiple of pi/2 (found {k}·pi); write other angles as numbers"),
                ));
                return None;
            }
        };
        self.constant_free_of_joints(angle, rest, "an angle offset")?;
        let c1 = self.ctx().func(Func::Cos, rest);
        let s1 = self.ctx().func(Func::Sin, rest);
        let (mut c, mut s) = match joint {
            Some(q) => {
                let cq = self.ctx().func(Func::Cos, q);
                let sq = self.ctx().func(Func::Sin, q);
                // cos(q + r) = cq c1 − sq s1, sin(q + r) = sq c1 + cq s1
                let a = self.ctx().mul2(cq, c1);
                let b = self.ctx().mul2(sq, s1);
                let c = self.ctx().sub(a, b);
                let a = self.ctx().mul2(sq, c1);
                let b = self.ctx().mul2(cq, s1);
                let s = self.ctx().add2(a, b);
                (c, s)
            }
            None => (c1, s1),
        };
        for _ in 0..quarters {
            // +π/2: (c, s) → (−s, c)
            let ns = self.ctx().neg(s);
            (c, s) = (ns, c);
        }
        Some((c, s))
    }

    /// `id` (lowered from `e`) if it depends on no joint, else an error at `e`.
    fn constant_free_of_joints(&mut self, e: &Expr, id: Id, what: &str) -> Option<Id> {
        for q in self.low.joints() {
            let s = self.ctx().as_sym(q).expect("joint symbol");
            let d = self.ctx().diff(id, s);
            if !self.ctx().is_zero(d) {
                let name = self.ctx().symbol_name(s).to_string();
                self.errs.push(Error::new(
                    e.span(),
                    format!("{what} must be a number or a parameter expression, not depend on the joint `{name}`"),
                ));
                return None;
            }
        }
        Some(id)
    }

    fn list<'v>(&mut self, v: &'v Value, n: usize, what: &str) -> Option<Vec<&'v Expr>> {
        match v {
            Value::List(items, span) => {
                if items.len() != n {
                    self.errs.push(Error::new(
                        *span,
                        format!("{what} needs {n} entries, found {}", items.len()),
                    ));
                    return None;
                }
                let mut out = Vec::new();
                for it in items {
                    match it {
                        Value::Expr(e, _) => out.push(e),
                        Value::List(_, s) => {
                            self.errs.push(Error::new(
                                *s,
                                format!("{what}: expected a number or expression, found a list"),
                            ));
                            return None;
                        }
                    }
                }
                Some(out)
            }
            Value::Expr(e, _) => {
                self.errs.push(Error::new(
                    e.span(),
                    format!("{what} must be a list of {n} entries `[..]`"),
                ));
                None
            }
        }
    }

    fn vec3(&mut self, v: &Value, what: &str) -> Option<Vec3> {
        let es = self.list(v, 3, what)?;
        let z = self.zero();
        let mut out = [z; 3];
        for (k, e) in es.iter().enumerate() {
            out[k] = self.constant(e, what)?;
        }
        Some(out)
    }

    fn scalar(&mut self, v: &Value, what: &str) -> Option<Id> {
        match v {
            Value::Expr(e, _) => self.constant(e, what),
            Value::List(_, s) => {
                self.errs.push(Error::new(
                    *s,
                    format!("{what} must be a number or expression, not a list"),
                ));
                None
            }
        }
    }

    /// The spatial algebra on this arena, expanding what it builds.
    fn alg(&mut self) -> Algebra<'_> {
        Algebra::simplifying(self.low.ctx(), TERM_BUDGET)
    }

    fn identity(&mut self) -> Pose {
        self.alg().identity()
    }

    fn rot(&mut self, r: Mat3) -> Pose {
        let z = self.zero();
        Pose { r, p: [z, z, z] }
    }

    fn trans(&mut self, p: Vec3) -> Pose {
        let mut t = self.identity();
        t.p = p;
        t
    }

    /// Rotation about a coordinate axis (0 = x, 1 = y, 2 = z).
    fn axis_rot(&mut self, axis: usize, c: Id, s: Id) -> Mat3 {
        let z = self.zero();
        let o = self.one();
        let ns = self.ctx().neg(s);
        match axis {
            0 => [[o, z, z], [z, c, ns], [z, s, c]],
            1 => [[c, z, s], [z, o, z], [ns, z, c]],
            _ => [[c, ns, z], [s, c, z], [z, z, o]],
        }
    }

    /// Rodrigues: c I + s [a]× + (1 − c) a aᵀ for a unit axis a.
    fn axis_angle(&mut self, a: Vec3, c: Id, s: Id) -> Mat3 {
        let one = self.one();
        let omc = self.ctx().sub(one, c);
        let mut r = [[one; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let aa = self.ctx().mul(&[a[i], a[j], omc]);
                let diag = if i == j { c } else { self.zero() };
                // [a]× = [[0, −a3, a2], [a3, 0, −a1], [−a2, a1, 0]]
                let cross = match (i, j) {
                    (0, 1) => self.ctx().neg(a[2]),
                    (0, 2) => a[1],
                    (1, 0) => a[2],
                    (1, 2) => self.ctx().neg(a[0]),
                    (2, 0) => self.ctx().neg(a[1]),
                    (2, 1) => a[0],
                    _ => self.zero(),
                };
                let sc = self.ctx().mul2(s, cross);
                let e = self.ctx().add(&[diag, sc, aa]);
                r[i][j] = self.simp(e);
            }
        }
        r
    }

    fn compose(&mut self, a: &Pose, b: &Pose) -> Pose {
        self.alg().compose(a, b)
    }

    fn mat_t_vec(&mut self, r: &Mat3, v: &Vec3) -> Vec3 {
        self.alg().mat_t_vec(r, v)
    }

    fn cross(&mut self, a: &Vec3, b: &Vec3) -> Vec3 {
        self.alg().cross(a, b)
    }

    fn dot(&mut self, a: &Vec3, b: &Vec3) -> Id {
        self.alg().dot(a, b)
    }
}

/// One link of the chain as written, lowered: its joint and its body.
#[derive(Clone, Debug)]
pub struct Link {
    /// The local transform X(q) from frame i−1 to frame i.
    pub x: Pose,
    /// The frame holding the joint axis: `true` for frame i, `false` for i−1.
    pub axis_in_own_frame: bool,
    /// The joint axis (unit) in that frame, through its origin.
    pub axis: Vec3,
    /// Revolute (else prismatic).
    pub revolute: bool,
    /// Mass.
    pub mass: Id,
    /// Centre of mass in frame i.
    pub com: Vec3,
    /// Inertia about the centre of mass, in frame i.
    pub inertia: Mat3,
}

/// Derives M(q) and V(q) from a `kinematics` block.
pub fn derive<L: Lower>(low: &mut L, def: &KinDef) -> Result<Derived, Errors> {
    let joints = low.joints();
    let n = joints.len();
    let mut d = Deriver {
        low,
        errs: Errors::default(),
    };
    let (links_def, links_span) = &def.links;
    if links_def.len() != n {
        return Err(Errors::one(Error::new(
            *links_span,
            format!(
                "`links` needs one link per joint ({n}), found {}",
                links_def.len()
            ),
        )));
    }
    let gravity = d.vec3(&def.gravity, "the gravity vector");
    let conv = def.convention.0;
    let mut links = Vec::new();
    for (i, ld) in links_def.iter().enumerate() {
        if let Some(l) = lower_link(&mut d, ld, conv, joints[i]) {
            links.push(l);
        }
    }
    if !d.errs.is_empty() {
        return Err(d.errs);
    }
    let gravity = gravity.expect("checked");
    if let Some(f) = d.ctx().take_fault() {
        return Err(Errors::one(Error::new(
            def.span,
            format!("{f}; move long decimal numbers into `params` (they stay run-time values)"),
        )));
    }

    let poses = link_poses(&mut d, &links);
    let mass = mass_in_link_frames(&mut d, &links, &poses);
    let potential = world_potential(&mut d, &links, &poses, &gravity);
    if let Some(f) = d.ctx().take_fault() {
        return Err(Errors::one(Error::new(
            def.span,
            format!("{f}; move long decimal numbers into `params` (they stay run-time values)"),
        )));
    }
    Ok(Derived {
        mass,
        potential,
        gravity,
        chain: links,
    })
}

/// `poses[f][k]` = P_{k in f} = X_{f+1} ⋯ X_k, for 0 ≤ f ≤ k ≤ n.
fn link_poses<L: Lower>(d: &mut Deriver<'_, L>, links: &[Link]) -> Vec<Vec<Pose>> {
    let n = links.len();
    let ident = d.identity();
    let mut poses: Vec<Vec<Pose>> = vec![vec![ident; n + 1]; n + 1];
    for k in 1..=n {
        for f in (0..k).rev() {
            poses[f][k] = if f + 1 == k {
                links[k - 1].x
            } else {
                let a = links[f].x;
                let b = poses[f + 1][k];
                d.compose(&a, &b)
            };
        }
    }

    poses
}

/// M = Σₖ mₖ Jvₖᵀ Jvₖ + Jωₖᵀ Iₖ Jωₖ, each link's Jacobians in its own frame.
fn mass_in_link_frames<L: Lower>(
    d: &mut Deriver<'_, L>,
    links: &[Link],
    poses: &[Vec<Pose>],
) -> Vec<Vec<Id>> {
    let n = links.len();
    let zero = d.zero();
    let mut mass_terms: Vec<Vec<Vec<Id>>> = vec![vec![Vec::new(); n]; n];
    for k in 1..=n {
        let link = &links[k - 1];
        let (m, com, inertia) = (link.mass, link.com, link.inertia);
        let mut jv = Vec::with_capacity(k);
        let mut jw = Vec::with_capacity(k);
        for j in 1..=k {
            let lj = &links[j - 1];
            let f = if lj.axis_in_own_frame { j } else { j - 1 };
            let pose = poses[f][k];
            let z = d.mat_t_vec(&pose.r, &lj.axis);
            let rp = d.mat_t_vec(&pose.r, &pose.p);
            // o = −Rᵀp, so c − o = c + Rᵀp
            let mut r = com;
            for a in 0..3 {
                let e = d.ctx().add2(com[a], rp[a]);
                r[a] = d.simp(e);
            }
            if lj.revolute {
                jv.push(d.cross(&z, &r));
                jw.push(Some(z));
            } else {
                jv.push(z);
                jw.push(None);
            }
        }
        // Iₖ Jωₖ[:, j], once per column
        let iw: Vec<Option<Vec3>> = jw
            .iter()
            .map(|w| w.map(|w| d.alg().mat_vec(&inertia, &w)))
            .collect();
        for i in 0..k {
            for j in i..k {
                let vv = d.dot(&jv[i], &jv[j]);
                let mut t = vec![d.ctx().mul2(m, vv)];
                if let (Some(wi), Some(iwj)) = (jw[i], iw[j]) {
                    t.push(d.dot(&wi, &iwj));
                }
                mass_terms[i][j].extend(t);
            }
        }
    }
    let mut mass = vec![vec![zero; n]; n];
    for i in 0..n {
        for j in i..n {
            let e = d.ctx().add(&mass_terms[i][j]);
            let e = d.simp(e);
            mass[i][j] = e;
            mass[j][i] = e;
        }
    }

    mass
}

/// V = −Σ m gᵀ (R c + p) in the world (frame 0).
fn world_potential<L: Lower>(
    d: &mut Deriver<'_, L>,
    links: &[Link],
    poses: &[Vec<Pose>],
    gravity: &Vec3,
) -> Id {
    let n = links.len();
    let zero = d.zero();
    let mut v_terms = Vec::new();
    for k in 1..=n {
        let pose = poses[0][k];
        let link = &links[k - 1];
        let mut pc = [zero; 3];
        for a in 0..3 {
            let mut terms: Vec<Id> = (0..3)
                .map(|b| d.ctx().mul2(pose.r[a][b], link.com[b]))
                .collect();
            terms.push(pose.p[a]);
            pc[a] = d.ctx().add(&terms);
        }
        let gp = d.dot(gravity, &pc);
        let mgp = d.ctx().mul2(link.mass, gp);
        v_terms.push(d.ctx().neg(mgp));
    }
    let v = d.ctx().add(&v_terms);
    d.simp(v)
}

fn lower_link<L: Lower>(
    d: &mut Deriver<'_, L>,
    ld: &LinkDef,
    conv: Convention,
    q: Id,
) -> Option<Link> {
    let revolute = ld.joint.0 == JointType::Revolute;
    let mass = d.scalar(&ld.mass, "the mass");
    let com = match &ld.com {
        Some(v) => d.vec3(v, "the centre of mass"),
        None => {
            let z = d.zero();
            Some([z; 3])
        }
    };
    let inertia = link_inertia(d, ld);
    let (x, axis, own) = match conv {
        Convention::DhStandard | Convention::DhModified => dh_transform(d, ld, conv, q, revolute)?,
        Convention::Urdf => urdf_transform(d, ld, q, revolute)?,
    };
    Some(Link {
        x,
        axis_in_own_frame: own,
        axis,
        revolute,
        mass: mass?,
        com: com?,
        inertia: inertia?,
    })
}

/// The inertia tensor about the centre of mass (zero when left out).
fn link_inertia<L: Lower>(d: &mut Deriver<'_, L>, ld: &LinkDef) -> Option<[[Id; 3]; 3]> {
    match &ld.inertia {
        Some(v) => {
            let es = d.list(v, 6, "the inertia [ixx, ixy, ixz, iyy, iyz, izz]");
            match es {
                Some(es) => {
                    let mut vals = Vec::new();
                    for e in es {
                        vals.push(d.constant(e, "an inertia entry")?);
                    }
                    let [xx, xy, xz, yy, yz, zz] =
                        [vals[0], vals[1], vals[2], vals[3], vals[4], vals[5]];
                    Some([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
                }
                None => None,
            }
        }
        None => {
            let z = d.zero();
            Some([[z; 3]; 3])
        }
    }
}

/// The local transform, joint axis and whether the axis is in the link's own
/// frame, for the DH conventions.
fn dh_transform<L: Lower>(
    d: &mut Deriver<'_, L>,
    ld: &LinkDef,
    conv: Convention,
    q: Id,
    revolute: bool,
) -> Option<(Pose, Vec3, bool)> {
    let z = d.zero();
    let o = d.one();
    let ez = [z, z, o];
    let dh = ld.dh.as_ref().expect("checked by the parser");
    let es = d.list(dh, 4, "`dh: [a, alpha, d, theta]`")?;
    let a = d.constant(es[0], "the DH length a")?;
    let (ca, sa) = d.trig(es[1], None)?;
    let dd = d.constant(es[2], "the DH offset d")?;
    // Joint motion and the fixed parts around it.
    let (joint, theta_fixed, d_total) = if revolute {
        let (c, s) = d.trig(es[3], Some(q))?;
        let r = d.axis_rot(2, c, s);
        (d.rot(r), None, dd)
    } else {
        let (c, s) = d.trig(es[3], None)?;
        let r = d.axis_rot(2, c, s);
        let dq = d.ctx().add2(q, dd);
        (d.identity(), Some(r), dq)
    };
    let tz = d.trans([z, z, d_total]);
    let tx = d.trans([a, z, z]);
    let rx = d.axis_rot(0, ca, sa);
    let rx = d.rot(rx);
    let mut pose = d.identity();
    let mut parts: Vec<Pose> = Vec::new();
    if conv == Convention::DhModified {
        parts.push(rx);
        parts.push(tx);
        if let Some(r) = theta_fixed {
            parts.push(d.rot(r));
        }
        parts.push(joint);
        parts.push(tz);
    } else {
        if let Some(r) = theta_fixed {
            parts.push(d.rot(r));
        }
        parts.push(joint);
        parts.push(tz);
        parts.push(tx);
        parts.push(rx);
    }
    for p in parts {
        pose = d.compose(&pose, &p);
    }
    Some((pose, ez, conv == Convention::DhModified))
}

/// The same for the URDF convention: Trans(xyz) · Rot(rpy) · Joint(axis, q).
fn urdf_transform<L: Lower>(
    d: &mut Deriver<'_, L>,
    ld: &LinkDef,
    q: Id,
    revolute: bool,
) -> Option<(Pose, Vec3, bool)> {
    let z = d.zero();
    let o = d.one();
    let xyz = match &ld.xyz {
        Some(v) => d.vec3(v, "`xyz`")?,
        None => [z; 3],
    };
    let (rc, rs, pc, ps, yc, ys) = match &ld.rpy {
        Some(v) => {
            let es = d.list(v, 3, "`rpy: [roll, pitch, yaw]`")?;
            let (rc, rs) = d.trig(es[0], None)?;
            let (pc, ps) = d.trig(es[1], None)?;
            let (yc, ys) = d.trig(es[2], None)?;
            (rc, rs, pc, ps, yc, ys)
        }
        None => (o, z, o, z, o, z),
    };
    let axis = d.vec3(ld.axis.as_ref().expect("checked by the parser"), "`axis`")?;
    // The axis must be a unit vector (checked at the parameter defaults by the model).
    let t = d.trans(xyz);
    let rzm = d.axis_rot(2, yc, ys);
    let rym = d.axis_rot(1, pc, ps);
    let rxm = d.axis_rot(0, rc, rs);
    let (rz, ry, rx) = (d.rot(rzm), d.rot(rym), d.rot(rxm));
    let joint = if revolute {
        let cq = d.ctx().func(Func::Cos, q);
        let sq = d.ctx().func(Func::Sin, q);
        let r = d.axis_angle(axis, cq, sq);
        d.rot(r)
    } else {
        let mut p = [z; 3];
        for k in 0..3 {
            p[k] = d.ctx().mul2(axis[k], q);
        }
        d.trans(p)
    };
    let mut pose = t;
    for p in [rz, ry, rx, joint] {
        pose = d.compose(&pose, &p);
    }
    Some((pose, axis, true))
}
