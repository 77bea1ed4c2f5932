//! M and C of a serial chain by the composite-rigid-body recursion, unrolled.
//!
//! The candidate forms that [`super::optimize`] weighs against the closed
//! forms (M as derived link by link, C by the Christoffel sums of M) by
//! operation count; at high DOF they are much cheaper, because each entry
//! is one or two 6-vector dot products with quantities computed once per
//! link, where the closed forms grow with the length of the chain.
//!
//! Spatial vectors are in the common frame of the bodies (link 1's, see
//! [`Body`]), about its origin: a motion is
//! (ω, v_O), a force (n_O, f), a rigid-body inertia (m, h = m c, Ī) with Ī
//! the rotational inertia about the origin. With Sᵢ the motion of joint i,
//! vₖ the velocity of body k, Ṡᵢ = vᵢ × Sᵢ, and, summed over the bodies
//! i..n of the chain (the composites), Iᶜᵢ the inertia, İᶜᵢ its time
//! derivative and hᶜᵢ the momentum:
//!
//! ```text
//! Gᵢ = Iᶜᵢ Sᵢ,   Fᵢ = Iᶜᵢ Ṡᵢ + ½(İᶜᵢ Sᵢ + Sᵢ ×* hᶜᵢ),   Hᵢ = ½(İᶜᵢ Sᵢ − Sᵢ ×* hᶜᵢ)
//! M_ij = Sᵢ · G_j (i ≤ j),   C_ij = Sᵢ · F_j (i < j),   C_ij = Ṡ_j · Gᵢ + S_j · Hᵢ (i ≥ j)
//! ```
//!
//! This is C = Σₖ Jₖᵀ (Iₖ J̇ₖ + Bₖ Jₖ) with Bₖ = ½(İₖ + (Iₖvₖ)×̄*), the
//! factorisation of Echeandía and Wensing (2021), which Pinocchio's
//! `computeCoriolisMatrix` also computes; its C is the one of the Christoffel
//! symbols of M (the tests compare it with [`super::christoffel`] at random
//! states, on every committed model with a `kinematics` block).
//!
//! Every per-link quantity is put behind a sharing barrier, so that sums of
//! sums stay one node each instead of flattening into ever longer sums.

use crate::expr::{Ctx, Id};
use crate::model::kinematics::Body;
use crate::rational::Rational;
use crate::vec3::{self, Mat3, Vec3};

/// A spatial motion vector (ω, v_O).
#[derive(Clone, Copy)]
struct Motion {
    w: Vec3,
    v: Vec3,
}

/// A spatial force (n_O, f).
#[derive(Clone, Copy)]
struct Force {
    n: Vec3,
    f: Vec3,
}

/// A rigid-body inertia about the origin (or a time derivative of one):
/// mass, first moment h = m c, and the rotational inertia Ī about the origin.
#[derive(Clone, Copy)]
struct Inertia {
    m: Id,
    h: Vec3,
    i: Mat3,
}

struct Alg<'a> {
    ctx: &'a mut Ctx,
}

impl Alg<'_> {
    fn zero(&mut self) -> Id {
        self.ctx.int(0)
    }

    fn share3(&mut self, a: Vec3) -> Vec3 {
        a.map(|x| self.ctx.share(x))
    }

    fn dot(&mut self, a: &Vec3, b: &Vec3) -> Id {
        vec3::dot(self.ctx, a, b)
    }

    fn cross(&mut self, a: &Vec3, b: &Vec3) -> Vec3 {
        vec3::cross(self.ctx, a, b)
    }

    fn add3(&mut self, a: &Vec3, b: &Vec3) -> Vec3 {
        [0, 1, 2].map(|k| self.ctx.add2(a[k], b[k]))
    }

    fn sub3(&mut self, a: &Vec3, b: &Vec3) -> Vec3 {
        [0, 1, 2].map(|k| self.ctx.sub(a[k], b[k]))
    }

    fn scale3(&mut self, s: Id, a: &Vec3) -> Vec3 {
        [0, 1, 2].map(|k| self.ctx.mul2(s, a[k]))
    }

    fn half3(&mut self, a: &Vec3) -> Vec3 {
        let half = Rational::new(1, 2).expect("1/2");
        [0, 1, 2].map(|k| self.ctx.scale(a[k], half))
    }

    fn mat_vec(&mut self, m: &Mat3, a: &Vec3) -> Vec3 {
        vec3::mat_vec(self.ctx, m, a)
    }

    /// a · f for a motion a and a force f.
    fn pair(&mut self, a: &Motion, f: &Force) -> Id {
        let x = self.dot(&a.w, &f.n);
        let y = self.dot(&a.v, &f.f);
        self.ctx.add2(x, y)
    }

    /// The motion cross product a × b.
    fn cross_motion(&mut self, a: &Motion, b: &Motion) -> Motion {
        let w = self.cross(&a.w, &b.w);
        let x = self.cross(&a.w, &b.v);
        let y = self.cross(&a.v, &b.w);
        let v = self.add3(&x, &y);
        Motion { w, v }
    }

    /// The force cross product a ×* f.
    fn cross_force(&mut self, a: &Motion, f: &Force) -> Force {
        let x = self.cross(&a.w, &f.n);
        let y = self.cross(&a.v, &f.f);
        let n = self.add3(&x, &y);
        let f = self.cross(&a.w, &f.f);
        Force { n, f }
    }

    /// I a: n = Ī ω + h × v, f = m v − h × ω.
    fn apply(&mut self, inertia: &Inertia, a: &Motion) -> Force {
        let iw = self.mat_vec(&inertia.i, &a.w);
        let hv = self.cross(&inertia.h, &a.v);
        let n = self.add3(&iw, &hv);
        let mv = self.scale3(inertia.m, &a.v);
        let hw = self.cross(&inertia.h, &a.w);
        let f = self.sub3(&mv, &hw);
        Force { n, f }
    }

    fn add_inertia(&mut self, a: &Inertia, b: &Inertia) -> Inertia {
        let m = self.ctx.add2(a.m, b.m);
        let h = self.add3(&a.h, &b.h);
        let i = [0, 1, 2].map(|r| [0, 1, 2].map(|c| self.ctx.add2(a.i[r][c], b.i[r][c])));
        self.share_inertia(Inertia { m, h, i })
    }

    fn share_inertia(&mut self, a: Inertia) -> Inertia {
        let m = self.ctx.share(a.m);
        let h = self.share3(a.h);
        let mut i = a.i;
        for r in 0..3 {
            for c in r..3 {
                i[r][c] = self.ctx.share(a.i[r][c]);
                i[c][r] = i[r][c];
            }
        }
        Inertia { m, h, i }
    }

    fn share_motion(&mut self, a: Motion) -> Motion {
        Motion {
            w: self.share3(a.w),
            v: self.share3(a.v),
        }
    }

    fn share_force(&mut self, a: Force) -> Force {
        Force {
            n: self.share3(a.n),
            f: self.share3(a.f),
        }
    }

    /// The joint's motion: (z, p × z) about an axis z through p, or (0, z).
    fn joint_motion(&mut self, b: &Body) -> Motion {
        if b.revolute {
            let v = self.cross(&b.axis_point, &b.axis);
            let v = self.share3(v);
            Motion { w: b.axis, v }
        } else {
            let z = self.zero();
            Motion {
                w: [z; 3],
                v: b.axis,
            }
        }
    }

    /// The body's inertia about the origin, and its centre of mass c
    /// and rotational inertia about c in the common frame.
    fn body_inertia(&mut self, b: &Body) -> (Inertia, Vec3, Mat3) {
        let rc = self.mat_vec(&b.rot, &b.com);
        let c = self.add3(&b.pos, &rc);
        let c = self.share3(c);
        // I_c = R I Rᵀ
        let mut ri = b.inertia;
        for r in 0..3 {
            for k in 0..3 {
                let t: Vec<Id> = (0..3)
                    .map(|l| self.ctx.mul2(b.rot[r][l], b.inertia[l][k]))
                    .collect();
                ri[r][k] = self.ctx.add(&t);
            }
        }
        let mut ic = b.inertia;
        for r in 0..3 {
            for k in r..3 {
                let t: Vec<Id> = (0..3)
                    .map(|l| self.ctx.mul2(ri[r][l], b.rot[k][l]))
                    .collect();
                let e = self.ctx.add(&t);
                ic[r][k] = self.ctx.share(e);
                ic[k][r] = ic[r][k];
            }
        }
        // Ī = I_c + m (|c|² 1 − c cᵀ)
        let h = self.scale3(b.mass, &c);
        let h = self.share3(h);
        let cc = self.dot(&c, &c);
        let mut i = ic;
        for r in 0..3 {
            for k in r..3 {
                let hc = self.ctx.mul2(h[r], c[k]);
                let mut e = self.ctx.sub(ic[r][k], hc);
                if r == k {
                    let mcc = self.ctx.mul2(b.mass, cc);
                    e = self.ctx.add2(e, mcc);
                }
                i[r][k] = e;
                i[k][r] = e;
            }
        }
        let inertia = self.share_inertia(Inertia { m: b.mass, h, i });
        (inertia, c, ic)
    }

    /// The time derivative of a body's inertia moving with velocity
    /// `vel`: ṁ = 0, ḣ = m ċ, dĪ/dt = P + Pᵀ − m(c ċᵀ + ċ cᵀ) + 2 m (c·ċ) 1
    /// with P = [ω]× I_c and ċ = v_O + ω × c.
    fn inertia_rate(&mut self, m: Id, c: &Vec3, ic: &Mat3, vel: &Motion) -> Inertia {
        let wc = self.cross(&vel.w, c);
        let cdot = self.add3(&vel.v, &wc);
        let cdot = self.share3(cdot);
        let cols: Vec<Vec3> = (0..3)
            .map(|k| {
                let col = [ic[0][k], ic[1][k], ic[2][k]];
                self.cross(&vel.w, &col)
            })
            .collect();
        let hdot = self.scale3(m, &cdot);
        let hdot = self.share3(hdot);
        let ccd = self.dot(c, &cdot);
        let two_m_ccd = self.ctx.mul(&[m, ccd]);
        let two_m_ccd = self.ctx.scale(two_m_ccd, Rational::int(2));
        let z = self.zero();
        let mut i = [[z; 3]; 3];
        for r in 0..3 {
            for k in r..3 {
                // P[r][k] = cols[k][r]
                let a = self.ctx.mul2(hdot[r], c[k]);
                let b = self.ctx.mul2(c[r], hdot[k]);
                let p = self.ctx.add2(cols[k][r], cols[r][k]);
                let mut e = self.ctx.sub(p, a);
                e = self.ctx.sub(e, b);
                if r == k {
                    e = self.ctx.add2(e, two_m_ccd);
                }
                i[r][k] = e;
                i[k][r] = e;
            }
        }
        self.share_inertia(Inertia { m: z, h: hdot, i })
    }
}

/// M(q) and C(q, q̇) of the chain `bodies` with joint velocities `dq`, by
/// the recursion of the module docs.
pub fn mass_and_coriolis(
    ctx: &mut Ctx,
    bodies: &[Body],
    dq: &[Id],
) -> (Vec<Vec<Id>>, Vec<Vec<Id>>) {
    let n = bodies.len();
    let mut alg = Alg { ctx };
    let z = alg.zero();
    // Forward: joint motions, body velocities, inertias and their rates.
    let mut s = Vec::with_capacity(n);
    let mut sdot = Vec::with_capacity(n);
    let mut inertia = Vec::with_capacity(n);
    let mut rate = Vec::with_capacity(n);
    let mut momentum = Vec::with_capacity(n);
    let mut vel = Motion {
        w: [z; 3],
        v: [z; 3],
    };
    for (k, b) in bodies.iter().enumerate() {
        let sk = alg.joint_motion(b);
        let w = alg.scale3(dq[k], &sk.w);
        let v = alg.scale3(dq[k], &sk.v);
        let w = alg.add3(&vel.w, &w);
        let v = alg.add3(&vel.v, &v);
        vel = alg.share_motion(Motion { w, v });
        let sd = alg.cross_motion(&vel, &sk);
        sdot.push(alg.share_motion(sd));
        let (ik, c, ic) = alg.body_inertia(b);
        rate.push(alg.inertia_rate(b.mass, &c, &ic, &vel));
        let hk = alg.apply(&ik, &vel);
        momentum.push(alg.share_force(hk));
        inertia.push(ik);
        s.push(sk);
    }
    // Backward: composites and the per-joint forces G, F, H.
    let mut g: Vec<Option<Force>> = vec![None; n];
    let mut f: Vec<Option<Force>> = vec![None; n];
    let mut hh: Vec<Option<Force>> = vec![None; n];
    let mut comp: Option<(Inertia, Inertia, Force)> = None;
    for k in (0..n).rev() {
        let (ic, dic, hc) = match comp {
            None => (inertia[k], rate[k], momentum[k]),
            Some((ic, dic, hc)) => {
                let ic = alg.add_inertia(&ic, &inertia[k]);
                let dic = alg.add_inertia(&dic, &rate[k]);
                let n3 = alg.add3(&hc.n, &momentum[k].n);
                let f3 = alg.add3(&hc.f, &momentum[k].f);
                let hc = alg.share_force(Force { n: n3, f: f3 });
                (ic, dic, hc)
            }
        };
        comp = Some((ic, dic, hc));
        let gk = alg.apply(&ic, &s[k]);
        g[k] = Some(alg.share_force(gk));
        let a = alg.apply(&ic, &sdot[k]);
        // İᶜ S and S ×* hᶜ once each: F and H both read them.
        let b = alg.apply(&dic, &s[k]);
        let b = alg.share_force(b);
        let x = alg.cross_force(&s[k], &hc);
        let x = alg.share_force(x);
        let bx_n = alg.add3(&b.n, &x.n);
        let bx_f = alg.add3(&b.f, &x.f);
        let bx_n = alg.half3(&bx_n);
        let bx_f = alg.half3(&bx_f);
        let fk_n = alg.add3(&a.n, &bx_n);
        let fk_f = alg.add3(&a.f, &bx_f);
        f[k] = Some(alg.share_force(Force { n: fk_n, f: fk_f }));
        let hn = alg.sub3(&b.n, &x.n);
        let hf = alg.sub3(&b.f, &x.f);
        let hn = alg.half3(&hn);
        let hf = alg.half3(&hf);
        hh[k] = Some(alg.share_force(Force { n: hn, f: hf }));
    }
    let g: Vec<Force> = g.into_iter().map(|x| x.expect("every joint")).collect();
    let f: Vec<Force> = f.into_iter().map(|x| x.expect("every joint")).collect();
    let hh: Vec<Force> = hh.into_iter().map(|x| x.expect("every joint")).collect();
    let mut mass = vec![vec![z; n]; n];
    let mut coriolis = vec![vec![z; n]; n];
    for i in 0..n {
        for j in 0..n {
            if i <= j {
                mass[i][j] = alg.pair(&s[i], &g[j]);
                mass[j][i] = mass[i][j];
            }
            coriolis[i][j] = if i < j {
                alg.pair(&s[i], &f[j])
            } else {
                let a = alg.pair(&sdot[j], &g[i]);
                let b = alg.pair(&s[j], &hh[i]);
                alg.ctx.add2(a, b)
            };
        }
    }
    (mass, coriolis)
}
