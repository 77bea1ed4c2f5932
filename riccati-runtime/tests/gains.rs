//! Every gain the tracker returns as `Ok`, against an independent dense
//! reference written here with nalgebra: the stabilizing solution of the
//! CARE (and of the DARE of the zero-order hold, by nalgebra's matrix
//! exponential) from the matrix sign function of the Hamiltonian (for the
//! DARE, of the Cayley transform of the symplectic matrix), and the closed
//! loop's eigenvalues by nalgebra's Schur decomposition. None of this is the
//! tracker's own algorithm (doubling, Newton, Lyapunov certificates).
//!
//! Linear mechanical systems M q̈ + D q̇ + K q = u with N = 1..7 are drawn
//! at random: well posed ones (which must give `Ok` and the reference gain),
//! badly scaled ones (a diag(10⁻⁴, 10⁴, …) similarity of a well-posed one,
//! compared in the original coordinates), undetectable ones (an unstable
//! joint without weight in Q) and marginal ones (a free joint weighted only
//! in velocity, which has no stabilizing solution). An `Ok` gain must
//! always stabilize; the marginal ones must be errors.

// Index loops over small matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use nalgebra::DMatrix;
use riccati_runtime::{Arm, Mode, Options, Reference, Tracker, TrackerError};

mod linear;

use linear::{dm, Lin, LinParams};

/// The matrix sign function by Newton's iteration with determinant scaling
/// (Byers); `None` when it does not settle (eigenvalues on or near the
/// imaginary axis).
fn sign(mut z: DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = z.nrows() as f64;
    for _ in 0..100 {
        let inv = z.clone().try_inverse()?;
        let det = z.determinant().abs();
        let c = if det.is_finite() && det > 0.0 {
            det.powf(1.0 / n)
        } else {
            1.0
        };
        let next = (&z / c + inv * c) * 0.5;
        let change = (&next - &z).norm() / next.norm();
        z = next;
        if !change.is_finite() {
            return None;
        }
        if change < 1e-14 {
            return Some(z);
        }
    }
    None
}

/// X with [I; X] spanning the stable invariant subspace of H (from its sign
/// W: (W + I)[I; X] = 0), by least squares; `None` when that subspace is
/// not a graph (σ_min/σ_max of its basis below 1e-10).
fn stable_graph(h: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let k = h.nrows() / 2;
    let mut w = sign(h.clone())?;
    for i in 0..2 * k {
        w[(i, i)] += 1.0;
    }
    // [W12; W22 + I] X = −[W11 + I; W21]
    let lhs = w.columns(k, k).into_owned();
    let rhs = -w.columns(0, k).into_owned();
    let svd = lhs.clone().svd(true, true);
    let sv = &svd.singular_values;
    if sv.min() < 1e-10 * sv.max() {
        return None;
    }
    let x = svd.solve(&rhs, 0.0).ok()?;
    Some((&x + x.transpose()) * 0.5)
}

fn care_reference(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let k = a.nrows();
    let mut h = DMatrix::zeros(2 * k, 2 * k);
    h.view_mut((0, 0), (k, k)).copy_from(a);
    h.view_mut((0, k), (k, k)).copy_from(&(-g));
    h.view_mut((k, 0), (k, k)).copy_from(&(-q));
    h.view_mut((k, k), (k, k)).copy_from(&(-a.transpose()));
    stable_graph(&h)
}

/// (Ad, Bd) of the zero-order hold, from exp([[A, B], [0, 0]] dt).
fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (k, m) = (a.nrows(), b.ncols());
    let mut z = DMatrix::zeros(k + m, k + m);
    z.view_mut((0, 0), (k, k)).copy_from(&(a * dt));
    z.view_mut((0, k), (k, m)).copy_from(&(b * dt));
    let e = z.exp();
    (
        e.view((0, 0), (k, k)).into_owned(),
        e.view((0, k), (k, m)).into_owned(),
    )
}

/// The DARE's stabilizing X from the symplectic matrix
/// Z = [[A + G A⁻ᵀ Q, −G A⁻ᵀ], [−A⁻ᵀ Q, A⁻ᵀ]] and its Cayley transform
/// (Z − I)(Z + I)⁻¹, whose left half-plane is Z's unit disc.
fn dare_reference(ad: &DMatrix<f64>, gd: &DMatrix<f64>, qd: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let k = ad.nrows();
    let ait = ad.transpose().try_inverse()?;
    let mut z = DMatrix::zeros(2 * k, 2 * k);
    z.view_mut((0, 0), (k, k)).copy_from(&(ad + gd * &ait * qd));
    z.view_mut((0, k), (k, k)).copy_from(&(-(gd * &ait)));
    z.view_mut((k, 0), (k, k)).copy_from(&(-(&ait * qd)));
    z.view_mut((k, k), (k, k)).copy_from(&ait);
    let eye = DMatrix::identity(2 * k, 2 * k);
    let h = (&z - &eye) * (&z + &eye).try_inverse()?;
    stable_graph(&h)
}

/// Largest real part (continuous) or modulus (discrete) of the spectrum.
fn abscissa(m: &DMatrix<f64>, discrete: bool) -> f64 {
    m.complex_eigenvalues()
        .iter()
        .map(|l| if discrete { l.norm() } else { l.re })
        .fold(f64::NEG_INFINITY, f64::max)
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    WellPosed,
    Scaled,
    Undetectable,
    Marginal,
    /// An arm at rest in the paper's form ẋ = A(x)x + B(u − G): no
    /// stiffness (G is compensated outside A) and a damping M⁻¹C(q, q̇) of
    /// the size q̇ leaves near rest (1e-9 to 5e-324), so A is the identity
    /// block over entries at rounding size: a well-posed double integrator.
    NearRest,
}

/// The deterministic xorshift of the workspace's tests.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn log(&mut self, lo: f64, hi: f64) -> f64 {
        (self.range(lo.ln(), hi.ln())).exp()
    }
}

fn spd(rng: &mut Rng, n: usize, lo: f64, hi: f64) -> DMatrix<f64> {
    let f = DMatrix::from_fn(n, n, |_, _| rng.range(-1.0, 1.0));
    let mut m = &f * f.transpose() * 0.3;
    for i in 0..n {
        m[(i, i)] += rng.log(lo, hi);
    }
    m
}

/// One system of `kind`: (A, B, Q, R) and the similarity T (x' = T x).
#[allow(clippy::type_complexity)]
fn draw(
    rng: &mut Rng,
    n: usize,
    kind: Kind,
) -> (
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    Vec<f64>,
) {
    let decoupled = matches!(kind, Kind::Undetectable | Kind::Marginal);
    let (m, mut ks, mut d) = if decoupled {
        (
            DMatrix::from_fn(n, n, |i, j| if i == j { rng.log(0.1, 10.0) } else { 0.0 }),
            DMatrix::from_fn(
                n,
                n,
                |i, j| if i == j { rng.range(-20.0, 50.0) } else { 0.0 },
            ),
            DMatrix::from_fn(n, n, |i, j| if i == j { rng.range(0.0, 2.0) } else { 0.0 }),
        )
    } else {
        let mut ks = spd(rng, n, 1.0, 50.0);
        // an indefinite stiffness (gravity above a joint) half of the time
        if rng.next() < 0.5 {
            ks[(0, 0)] -= 60.0;
        }
        (spd(rng, n, 0.1, 10.0), ks, spd(rng, n, 1e-3, 2.0))
    };
    let mut qd: Vec<f64> = (0..2 * n).map(|_| rng.log(1e-2, 1e2)).collect();
    match kind {
        Kind::Undetectable => {
            ks[(0, 0)] = -rng.range(1.0, 20.0); // unstable joint 0
            let tiny = [0.0, 5e-324, 1e-20][(rng.next() * 3.0) as usize % 3];
            qd[0] = tiny;
            qd[n] = tiny;
        }
        Kind::Marginal => {
            ks[(0, 0)] = 0.0;
            d[(0, 0)] = 0.0; // a free, undamped joint: a double integrator
            qd[0] = 0.0; // weighted in velocity only
        }
        Kind::NearRest => {
            ks.fill(0.0);
            let tiny = [1e-9, 1e-13, 1e-20, 5e-324][(rng.next() * 4.0) as usize % 4];
            // not symmetric, as C(q, q̇) is not
            d = DMatrix::from_fn(n, n, |_, _| rng.range(-1.0, 1.0) * tiny);
        }
        _ => {}
    }
    let mi = m.clone().try_inverse().unwrap();
    let mut a = DMatrix::zeros(2 * n, 2 * n);
    let mut b = DMatrix::zeros(2 * n, n);
    for i in 0..n {
        a[(i, n + i)] = 1.0;
    }
    a.view_mut((n, 0), (n, n)).copy_from(&(-(&mi * &ks)));
    a.view_mut((n, n), (n, n)).copy_from(&(-(&mi * &d)));
    b.view_mut((n, 0), (n, n)).copy_from(&mi);
    let q = DMatrix::from_fn(2 * n, 2 * n, |i, j| if i == j { qd[i] } else { 0.0 });
    let r = spd(rng, n, 0.01, 1.0);
    let t: Vec<f64> = (0..2 * n)
        .map(|i| {
            if kind == Kind::Scaled {
                if i % 2 == 0 {
                    1e-4
                } else {
                    1e4
                }
            } else {
                1.0
            }
        })
        .collect();
    (a, b, q, r, t)
}

fn fixed<const R: usize, const C: usize>(m: &DMatrix<f64>) -> [[f64; C]; R] {
    let mut out = [[0.0; C]; R];
    for i in 0..R {
        for j in 0..C {
            out[i][j] = m[(i, j)];
        }
    }
    out
}

#[derive(Default, Debug)]
struct Tally {
    ok: usize,
    err: usize,
    worst: [f64; 3],
}

/// Runs one drawn system through every mode; panics on a wrong `Ok`.
fn case<const N: usize, const NS: usize, const NR: usize>(
    rng: &mut Rng,
    kind: Kind,
    tally: &mut Tally,
) {
    let (a, b, q, r, t) = draw(rng, N, kind);
    let dt = rng.log(1e-4, 0.1);
    let ti = DMatrix::from_fn(NS, NS, |i, j| if i == j { 1.0 / t[i] } else { 0.0 });
    let tm = DMatrix::from_fn(NS, NS, |i, j| if i == j { t[i] } else { 0.0 });
    // the tracker sees x' = T x: A' = T A T⁻¹, B' = T B, Q' = T⁻¹ Q T⁻¹
    let p = LinParams::<N, NS> {
        a: fixed(&(&tm * &a * &ti)),
        b: fixed(&(&tm * &b)),
        q: fixed(&(&ti * &q * &ti)),
        r: fixed(&r),
    };
    for (mi, mode) in [Mode::Flow, Mode::Sdre, Mode::Discrete]
        .into_iter()
        .enumerate()
    {
        let discrete = mode == Mode::Discrete;
        let (ad, bd) = zoh(&a, &b, dt);
        let reference = reference_gain(&a, &b, &q, &r, mode, dt);
        let options = Options {
            mode,
            feedforward: false,
            observer: None,
            ..Options::default()
        };
        let x0 = [0.0; NS];
        let got = Tracker::new(Lin::<N, NS, NR>, p, &x0, options).and_then(|mut tr| {
            let rf = Reference {
                x: [0.0; NS],
                qdd: [0.0; N],
            };
            let st = tr.step(&x0, &rf, dt)?;
            match st.degraded {
                Some(e) => Err(e),
                None => Ok(tr.gain()),
            }
        });
        let what = format!("N = {N}, {kind:?}, {mode:?}, dt = {dt:e}");
        match got {
            Ok(k) => {
                tally.ok += 1;
                // back to the original coordinates: u = −K' T x
                let k = dm(&k) * &tm;
                let closed = if discrete {
                    &ad - &bd * &k
                } else {
                    &a - &b * &k
                };
                let ab = abscissa(&closed, discrete);
                assert!(
                    if discrete { ab < 1.0 } else { ab < 0.0 },
                    "{what}: Ok gain does not stabilize (abscissa {ab:e})"
                );
                assert!(
                    kind != Kind::Marginal,
                    "{what}: Ok without a stabilizing solution"
                );
                if let Some(kr) = &reference {
                    let e = (&k - kr).norm() / kr.norm().max(f64::MIN_POSITIVE);
                    tally.worst[mi] = tally.worst[mi].max(e);
                    let tol = if discrete { 1e-8 } else { 1e-9 };
                    assert!(e <= tol, "{what}: gain off the reference by {e:e}");
                }
            }
            Err(e) => {
                tally.err += 1;
                assert!(
                    matches!(kind, Kind::Undetectable | Kind::Marginal),
                    "{what}: a well-posed system refused: {e}"
                );
                assert!(
                    matches!(
                        e,
                        TrackerError::NotStabilizable | TrackerError::NoConvergence
                    ),
                    "{what}: {e}"
                );
            }
        }
    }
}

#[test]
fn every_ok_gain_is_the_stabilizing_one() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut tally = Tally::default();
    let kinds = [
        Kind::WellPosed,
        Kind::Scaled,
        Kind::Undetectable,
        Kind::Marginal,
        Kind::NearRest,
    ];
    for round in 0..6 {
        for kind in kinds {
            let _ = round;
            case::<1, 2, 3>(&mut rng, kind, &mut tally);
            case::<2, 4, 10>(&mut rng, kind, &mut tally);
            case::<3, 6, 21>(&mut rng, kind, &mut tally);
            case::<4, 8, 36>(&mut rng, kind, &mut tally);
            case::<5, 10, 55>(&mut rng, kind, &mut tally);
            case::<6, 12, 78>(&mut rng, kind, &mut tally);
            case::<7, 14, 105>(&mut rng, kind, &mut tally);
        }
    }
    eprintln!("{tally:?}");
    // 6 rounds × 5 kinds × 7 sizes × 3 modes
    assert_eq!(tally.ok + tally.err, 630);
    // the well-posed, scaled and near-rest three fifths are always Ok
    // (asserted per case)
    assert!(tally.ok >= 378, "{tally:?}");
}

fn one_dof(q: [[f64; 2]; 2], a: [[f64; 2]; 2]) -> LinParams<1, 2> {
    LinParams {
        a,
        b: [[0.0], [1.0]],
        q,
        r: [[1.0]],
    }
}

/// The gain of `mode` after one tick, or the error.
fn first_gain(p: LinParams<1, 2>, mode: Mode, dt: f64) -> Result<[[f64; 2]; 1], TrackerError> {
    let options = Options {
        mode,
        feedforward: false,
        observer: None,
        ..Options::default()
    };
    let mut t = Tracker::new(Lin::<1, 2, 3>, p, &[0.0; 2], options)?;
    let r = Reference {
        x: [0.0; 2],
        qdd: [0.0],
    };
    let s = t.step(&[0.0; 2], &r, dt)?;
    match s.degraded {
        Some(e) => Err(e),
        None => Ok(t.gain()),
    }
}

#[test]
fn an_unweighted_unstable_mode_is_never_an_ok_zero_gain() {
    // A = [[0, 1], [4, −0.2]]: a gravity-unstable joint; Q = 0 or 5e-324·I
    let a = [[0.0, 1.0], [4.0, -0.2]];
    for w in [0.0, 5e-324, 1e-200, 1e-16] {
        let q = [[w, 0.0], [0.0, w]];
        for mode in [Mode::Flow, Mode::Sdre, Mode::Discrete] {
            for dt in [1e-4, 1e-3, 1e-2, 0.1] {
                match first_gain(one_dof(q, a), mode, dt) {
                    Ok(k) => {
                        // then it must stabilize: s² + (0.2 + k₂)s + (k₁ − 4)
                        assert!(
                            k[0][0] > 4.0 && k[0][1] > -0.2,
                            "{w:e} {mode:?} {dt}: {k:?}"
                        );
                    }
                    Err(e) => assert_eq!(e, TrackerError::NotStabilizable, "{w:e} {mode:?}"),
                }
            }
        }
    }
}

#[test]
fn a_double_integrator_weighted_in_velocity_only_has_no_ok_gain() {
    // Q = diag(0, 1): no stabilizing solution; K = [0, 1] keeps a pole at 0
    let p = one_dof([[0.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [0.0, 0.0]]);
    for mode in [Mode::Flow, Mode::Sdre, Mode::Discrete] {
        for dt in [1e-4, 1e-3, 1e-2, 0.1] {
            let e = first_gain(p, mode, dt).unwrap_err();
            assert!(
                matches!(
                    e,
                    TrackerError::NotStabilizable | TrackerError::NoConvergence
                ),
                "{mode:?} {dt}: {e}"
            );
        }
    }
}

riccati_runtime::arm!(Puma560 = generated::puma560);
riccati_runtime::arm!(Ur5 = generated::ur5);

/// A real arm held near its zero pose, every state entry at `tiny`: every
/// tick is Ok and not degraded, and the last gain is the reference's for
/// A(x), B(x) at that state (1e-8 relative). There A's lower blocks are of the size of q̇
/// (the Puma's A₂₁ is zero: G is compensated outside A), which a balancing
/// of A alone scaled the velocities by, down to 1e-18.
fn near_rest<A, const N: usize, const NS: usize, const NR: usize>(arm: A, name: &str)
where
    A: Arm<N, NS, NR, Real = f64> + Copy,
    A::Params: Default,
{
    let p = A::Params::default();
    let (q, r) = A::weight_matrices(&p);
    let (q, r) = (dm(&q), dm(&r));
    let dt = 1e-3;
    for tiny in [1e-6, 1e-9, 1e-12, 5e-324] {
        let x = [tiny; NS];
        // at 5e-324 A is the double integrator to the last bit, where this
        // file's sign-function DARE reference is off by 2e-3 on the Puma
        // (against SciPy's solve_discrete_are, which meets the tracker to
        // 4e-12): the reference there is taken at 1e-12, where it agrees
        // with SciPy and from which the gain moves by about 1e-12
        let at = if tiny < 1e-300 { [1e-12; NS] } else { x };
        let (a, b) = A::state_matrices(&p, &at);
        let (a, b) = (dm(&a), dm(&b));
        for mode in [Mode::Flow, Mode::Sdre, Mode::Discrete] {
            let what = format!("{name}, x = {tiny:e}, {mode:?}");
            let reference = reference_gain(&a, &b, &q, &r, mode, dt).expect(&what);
            // the flow integrates Ṡ from the solution at x = 0, where the
            // tracker starts: it is off the reference by up to the
            // reference's own change from x = 0
            let slack = if mode == Mode::Flow {
                let (a0, b0) = A::state_matrices(&p, &[0.0; NS]);
                let k0 = reference_gain(&dm(&a0), &dm(&b0), &q, &r, mode, dt).expect(&what);
                (&k0 - &reference).norm() / reference.norm()
            } else {
                0.0
            };
            let options = Options {
                mode,
                feedforward: false,
                observer: None,
                ..Options::default()
            };
            let mut tr = Tracker::new(arm, p, &[0.0; NS], options).expect(&what);
            let rf = Reference {
                x: [0.0; NS],
                qdd: [0.0; N],
            };
            for tick in 0..30 {
                let st = tr
                    .step(&x, &rf, dt)
                    .unwrap_or_else(|e| panic!("{what}: tick {tick}: {e}"));
                assert!(
                    st.degraded.is_none(),
                    "{what}: tick {tick} degraded: {:?}",
                    st.degraded
                );
            }
            let k = dm(&tr.gain());
            let e = (&k - &reference).norm() / reference.norm();
            assert!(e <= 1e-8 + slack, "{what}: gain off the reference by {e:e}");
        }
    }
}

/// The reference gain of `mode` for (A, B, Q, R) at `dt` (`None` where
/// the reference finds no stabilizing solution).
fn reference_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    mode: Mode,
    dt: f64,
) -> Option<DMatrix<f64>> {
    if mode == Mode::Discrete {
        let (ad, bd) = zoh(a, b, dt);
        let gd = &bd * (r * dt).try_inverse().unwrap() * bd.transpose();
        dare_reference(&ad, &gd, &(q * dt)).map(|x| {
            let lhs = r * dt + bd.transpose() * &x * &bd;
            lhs.try_inverse().unwrap() * bd.transpose() * &x * &ad
        })
    } else {
        let r_inv = r.clone().try_inverse().unwrap();
        let g = b * &r_inv * b.transpose();
        care_reference(a, &g, q).map(|s| r_inv * b.transpose() * s)
    }
}

#[test]
fn real_arms_near_rest_get_the_reference_gain() {
    near_rest(Puma560, "puma560");
    near_rest(Ur5, "ur5");
}

riccati_runtime::arm!(Cylindrical = generated::cylindrical);

/// Newton–Kleinman steps on the CARE from `s`, each Lyapunov equation
/// Acᵀ X + X Ac = −(Q + S G S) solved densely in its Kronecker form.
fn polished(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    mut s: DMatrix<f64>,
) -> DMatrix<f64> {
    let k = a.nrows();
    let eye = DMatrix::<f64>::identity(k, k);
    for _ in 0..4 {
        let ac = a - g * &s;
        let w = q + &s * g * &s;
        // vec(AcᵀX + XAc) = (I ⊗ Acᵀ + Acᵀ ⊗ I) vec X, column-major vec
        let op = eye.kronecker(&ac.transpose()) + ac.transpose().kronecker(&eye);
        let rhs = -DMatrix::from_column_slice(k * k, 1, w.as_slice());
        let x = op.lu().solve(&rhs).expect("a regular Lyapunov operator");
        let x = DMatrix::from_column_slice(k, k, x.as_slice());
        s = (&x + x.transpose()) * 0.5;
    }
    s
}

/// `Tracker::new`'s gain with stiff weights (Q × 1e6, R × 1e-8 on the
/// cylindrical arm at rest: a double integrator with a closed loop near
/// 1e4 rad/s), against the reference: the doubling alone was 5e-7 off in
/// the balancing of the Hamiltonian, the Newton step after it is not.
#[test]
fn stiff_weights_get_the_reference_gain_from_new() {
    for (qs, rs) in [(1e6, 1e-8), (1.0, 1e-8), (1e6, 1.0), (1e-6, 1e4)] {
        let mut p = generated::cylindrical::Params::default();
        p.q_weight.iter_mut().for_each(|v| *v *= qs);
        p.r_weight.iter_mut().for_each(|v| *v *= rs);
        let (q, r) = Cylindrical::weight_matrices(&p);
        for x0 in [[0.0; 6], [0.3, 1.2, 0.8, 0.5, -0.4, 0.2]] {
            let (a, b) = Cylindrical::state_matrices(&p, &x0);
            let (a, b, q, r) = (dm(&a), dm(&b), dm(&q), dm(&r));
            // the sign function's S is itself 3e-7 off here: polished by
            // dense Newton–Kleinman steps (Kronecker-form Lyapunov solves)
            let g = &b * r.clone().try_inverse().unwrap() * b.transpose();
            let s = polished(&a, &g, &q, care_reference(&a, &g, &q).unwrap());
            let reference = r.clone().try_inverse().unwrap() * b.transpose() * s;
            let options = Options {
                mode: Mode::Sdre,
                feedforward: false,
                observer: None,
                ..Options::default()
            };
            let t = Tracker::new(Cylindrical, p, &x0, options).unwrap();
            let e = (dm(&t.gain()) - &reference).norm() / reference.norm();
            assert!(e <= 1e-9, "Q × {qs:e}, R × {rs:e}, x0 = {x0:?}: {e:e}");
        }
    }
}

riccati_runtime::arm!(Z1 = generated::z1);

/// Hewer steps on the DARE from `x`, each Stein equation
/// X = AcᵀXAc + Q + KᵀRK solved densely in its Kronecker form.
fn polished_dare(
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    qd: &DMatrix<f64>,
    rd: &DMatrix<f64>,
    mut x: DMatrix<f64>,
) -> DMatrix<f64> {
    let k = ad.nrows();
    let eye = DMatrix::<f64>::identity(k * k, k * k);
    for _ in 0..6 {
        let gain =
            (rd + bd.transpose() * &x * bd).try_inverse().unwrap() * bd.transpose() * &x * ad;
        let ac = ad - bd * &gain;
        let w = qd + gain.transpose() * rd * &gain;
        // vec(AcᵀXAc) = (Acᵀ ⊗ Acᵀ) vec X, column-major vec
        let op = &eye - ac.transpose().kronecker(&ac.transpose());
        let rhs = DMatrix::from_column_slice(k * k, 1, w.as_slice());
        let v = op.lu().solve(&rhs).expect("a regular Stein operator");
        let v = DMatrix::from_column_slice(k, k, v.as_slice());
        x = (&v + v.transpose()) * 0.5;
    }
    x
}

/// The reference gain of `Discrete` for the arm `A` at `x` and `dt`: the
/// symplectic reference's X polished by [`polished_dare`], then
/// (R dt + BdᵀXBd)⁻¹BdᵀXAd.
fn discrete_reference_gain<A, const N: usize, const NS: usize, const NR: usize>(
    p: &A::Params,
    x: &[f64; NS],
    dt: f64,
) -> DMatrix<f64>
where
    A: Arm<N, NS, NR, Real = f64>,
{
    let (a, b) = A::state_matrices(p, x);
    let (q, r) = A::weight_matrices(p);
    let (a, b, q, r) = (dm(&a), dm(&b), dm(&q), dm(&r));
    let (ad, bd) = zoh(&a, &b, dt);
    let (qd, rd) = (&q * dt, &r * dt);
    let gd = &bd * rd.clone().try_inverse().unwrap() * bd.transpose();
    let xd = polished_dare(&ad, &bd, &qd, &rd, dare_reference(&ad, &gd, &qd).unwrap());
    (&rd + bd.transpose() * &xd * &bd).try_inverse().unwrap() * bd.transpose() * &xd * &ad
}

/// `step`'s gains with stiff weights (Q × 1e6, R × 1e-8), against the
/// references polished by dense Newton steps:
/// - z1 held in `Sdre` at a random state: its Newton–Kleinman steps solve
///   by the Schur form (12 states), accurate in norm but not in the small
///   entries of S that set the gain; while each step formed S itself the
///   gain was 9e-8 off, in correction form (the CARE residual's solve) it
///   is not;
/// - the cylindrical arm at rest in `Discrete`, first tick: its Newton
///   steps from the CARE solution do not settle in `max_newton`, and the
///   doubling alone was 2e-5 off; its polish by Newton steps is not;
/// - the Panda held in `Discrete`: the doubling's residual failed its check
///   there, so that every tick degraded; polished before the check, it
///   passes.
#[test]
fn stiff_weights_get_the_reference_gain_from_step() {
    fn options<const N: usize>(mode: Mode) -> Options<N> {
        Options {
            mode,
            feedforward: false,
            observer: None,
            ..Options::default()
        }
    }
    // z1, Sdre: a random state (positions in ±π, velocities in ±2 rad/s)
    let mut p = generated::z1::Params::default();
    p.q_weight.iter_mut().for_each(|v| *v *= 1e6);
    p.r_weight.iter_mut().for_each(|v| *v *= 1e-8);
    let x = [
        -1.685770075821652,
        2.9147341740213566,
        2.114057019752509,
        1.937253703301736,
        0.3691379122614955,
        -2.800470826815843,
        -0.3078755139698748,
        0.5132082741463182,
        0.08943719528183047,
        -0.8510410245514413,
        1.780041891304712,
        -0.12682085390122433,
    ];
    let (a, b) = Z1::state_matrices(&p, &x);
    let (q, r) = Z1::weight_matrices(&p);
    let (a, b, q, r) = (dm(&a), dm(&b), dm(&q), dm(&r));
    let r_inv = r.clone().try_inverse().unwrap();
    let g = &b * &r_inv * b.transpose();
    let s = polished(&a, &g, &q, care_reference(&a, &g, &q).unwrap());
    let reference = &r_inv * b.transpose() * s;
    let mut t = Tracker::new(Z1, p, &x, options(Mode::Sdre)).unwrap();
    let held = Reference { x, qdd: [0.0; 6] };
    for tick in 0..3 {
        t.step(&x, &held, 1e-3).unwrap();
        let e = (dm(&t.gain()) - &reference).norm() / reference.norm();
        assert!(e <= 1e-10, "z1 sdre tick {tick}: {e:e}");
    }
    // the cylindrical arm at rest, Discrete, the first tick
    let mut p = generated::cylindrical::Params::default();
    p.q_weight.iter_mut().for_each(|v| *v *= 1e6);
    p.r_weight.iter_mut().for_each(|v| *v *= 1e-8);
    let x = [0.0; 6];
    let dt = 1e-3;
    let reference = discrete_reference_gain::<Cylindrical, 3, 6, 21>(&p, &x, dt);
    let mut t = Tracker::new(Cylindrical, p, &x, options(Mode::Discrete)).unwrap();
    t.step(&x, &Reference { x, qdd: [0.0; 3] }, dt).unwrap();
    let e = (dm(&t.gain()) - &reference).norm() / reference.norm();
    assert!(e <= 1e-9, "cylindrical discrete, first tick: {e:e}");
    // the Panda held in Discrete at a random state (the last audit's): the
    // doubling's own residual failed its check, and every tick degraded,
    // until its iterate was polished before the check
    let mut p = generated::panda::Params::default();
    p.q_weight.iter_mut().for_each(|v| *v *= 1e6);
    p.r_weight.iter_mut().for_each(|v| *v *= 1e-8);
    let x = [
        0.051290235109316296,
        2.087494795773332,
        1.0585231022505805,
        -1.7319689282163484,
        1.421332335093389,
        -3.1303795162137815,
        2.916485548367567,
        1.6061620271538617,
        -1.943265216473253,
        -0.690413154588212,
        -0.7709335855647037,
        -1.459571067513397,
        1.816610758019558,
        1.019538300673934,
    ];
    let reference = discrete_reference_gain::<PandaArm, 7, 14, 105>(&p, &x, dt);
    let mut t = Tracker::new(PandaArm, p, &x, options(Mode::Discrete)).unwrap();
    for tick in 0..2 {
        let step = t.step(&x, &Reference { x, qdd: [0.0; 7] }, dt).unwrap();
        assert_eq!(step.degraded, None, "panda discrete tick {tick}");
        let e = (dm(&t.gain()) - &reference).norm() / reference.norm();
        assert!(e <= 1e-9, "panda discrete tick {tick}: {e:e}");
    }
}

riccati_runtime::arm!(PandaArm = generated::panda);
