//! The tracker's public behaviour: its initial S against SciPy's CARE
//! solutions (committed in simulate/tests/data by tests/scipy/care_reference.py),
//! and every `TrackerError` path with the tracker left unchanged.

// Index loops over small matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use generated::cylindrical;
use riccati_runtime::{Arm, Mode, Options, Reference, Tracker, TrackerError};

riccati_runtime::arm!(Cylindrical = generated::cylindrical);

/// An "arm" given by constant matrices A, B, Q, R, for solver tests
/// (M = I, C = 0, G = 0; riccati_rhs and control written densely here).
#[derive(Clone, Copy, Debug, Default)]
struct Matrices;

#[derive(Clone, Copy, Debug)]
struct MatParams {
    a: [[f64; 4]; 4],
    b: [[f64; 2]; 4],
    q: [[f64; 4]; 4],
    r: [[f64; 2]; 2],
}

fn unpack4(s: &[f64; 10]) -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    let mut k = 0;
    for i in 0..4 {
        for j in i..4 {
            m[i][j] = s[k];
            m[j][i] = s[k];
            k += 1;
        }
    }
    m
}

fn r_inv(r: &[[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let d = r[0][0] * r[1][1] - r[0][1] * r[1][0];
    [[r[1][1] / d, -r[0][1] / d], [-r[1][0] / d, r[0][0] / d]]
}

impl Arm<2, 4, 10> for Matrices {
    type Real = f64;
    type Params = MatParams;
    const NAME: &'static str = "matrices";
    fn mass_times(_: &MatParams, _: &[f64; 2], v: &[f64; 2]) -> [f64; 2] {
        *v
    }
    fn coriolis_times(_: &MatParams, _: &[f64; 2], _: &[f64; 2], _: &[f64; 2]) -> [f64; 2] {
        [0.0; 2]
    }
    fn gravity(_: &MatParams, _: &[f64; 2]) -> [f64; 2] {
        [0.0; 2]
    }
    fn state_matrices(p: &MatParams, _: &[f64; 4]) -> ([[f64; 4]; 4], [[f64; 2]; 4]) {
        (p.a, p.b)
    }
    fn riccati_rhs(p: &MatParams, _: &[f64; 4], s: &[f64; 10]) -> [f64; 10] {
        let s = unpack4(s);
        let ri = r_inv(&p.r);
        let mut out = [0.0; 10];
        let mut k = 0;
        for i in 0..4 {
            for j in i..4 {
                let mut v = p.q[i][j];
                for l in 0..4 {
                    v += s[i][l] * p.a[l][j] + p.a[l][i] * s[l][j];
                    for m in 0..4 {
                        let g: f64 = (0..2)
                            .flat_map(|a| (0..2).map(move |b| (a, b)))
                            .map(|(a, b)| p.b[l][a] * ri[a][b] * p.b[m][b])
                            .sum();
                        v -= s[i][l] * g * s[m][j];
                    }
                }
                out[k] = -v;
                k += 1;
            }
        }
        out
    }
    fn control(p: &MatParams, x: &[f64; 4], x_ref: &[f64; 4], s: &[f64; 10]) -> [f64; 2] {
        let s = unpack4(s);
        let ri = r_inv(&p.r);
        let mut u = [0.0; 2];
        for i in 0..2 {
            for a in 0..2 {
                for l in 0..4 {
                    for j in 0..4 {
                        u[i] -= ri[i][a] * p.b[l][a] * s[l][j] * (x[j] - x_ref[j]);
                    }
                }
            }
        }
        u
    }
    fn weight_matrices(p: &MatParams) -> ([[f64; 4]; 4], [[f64; 2]; 2]) {
        (p.q, p.r)
    }
}

fn rows<const R: usize, const C: usize>(v: &serde_json::Value) -> [[f64; C]; R] {
    let mut m = [[0.0; C]; R];
    for (i, r) in v.as_array().unwrap().iter().enumerate() {
        for (j, x) in r.as_array().unwrap().iter().enumerate() {
            m[i][j] = x.as_f64().unwrap();
        }
    }
    m
}

fn rel_diff<const K: usize>(a: &[[f64; K]; K], b: &[[f64; K]; K]) -> f64 {
    let (mut d, mut n) = (0.0f64, 0.0f64);
    for i in 0..K {
        for j in 0..K {
            d += (a[i][j] - b[i][j]).powi(2);
            n += b[i][j].powi(2);
        }
    }
    (d / n).sqrt()
}

#[test]
fn initial_s_matches_scipy() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../simulate/tests/data/care_reference.json"
    ))
    .unwrap();
    let data: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut checked = 0;
    for c in data["cases"].as_array().unwrap() {
        let name = c["name"].as_str().unwrap();
        let (na, nb) = (
            c["A"].as_array().unwrap().len(),
            c["B"][0].as_array().unwrap().len(),
        );
        if (na, nb) == (4, 2) {
            let p = MatParams {
                a: rows(&c["A"]),
                b: rows(&c["B"]),
                q: rows(&c["Q"]),
                r: rows(&c["R"]),
            };
            let t = Tracker::new(Matrices, p, &[0.0; 4], Options::default()).unwrap();
            let rel = rel_diff(&t.riccati_matrix(), &rows::<4, 4>(&c["S"]));
            assert!(rel < 1e-9, "{name}: {rel:e}");
            checked += 1;
        } else if name.starts_with("cylindrical") {
            // the case holds A(x), B(x) of the generated module at some x with the default weights;
            // find x by matching A, B at x0 and two other states used by the generator script
            let a: [[f64; 6]; 6] = rows(&c["A"]);
            let b: [[f64; 3]; 6] = rows(&c["B"]);
            let p = cylindrical::Params::default();
            let candidates = [
                [0.5, 2.25, 0.75, 0.0, 0.0, 0.0],
                [0.3, 1.5, 1.2, 1.0, -0.5, 0.8],
                [0.1, 1.0, 2.0, 5.0, 3.0, -4.0],
            ];
            let Some(x) = candidates.iter().find(|x| {
                let (ax, bx) = cylindrical::state_matrices(&p, x);
                rel_diff(&ax, &a) < 1e-12
                    && bx
                        .iter()
                        .flatten()
                        .zip(b.iter().flatten())
                        .all(|(u, v)| (u - v).abs() < 1e-12)
            }) else {
                continue;
            };
            let t = Tracker::new(Cylindrical, p, x, Options::default()).unwrap();
            let rel = rel_diff(&t.riccati_matrix(), &rows::<6, 6>(&c["S"]));
            assert!(rel < 1e-9, "{name}: {rel:e}");
            checked += 1;
        }
    }
    assert!(checked >= 3, "only {checked} SciPy cases matched");
}

fn reference(t: f64) -> Reference<3, 6> {
    let (s, c) = (t.sin(), t.cos());
    Reference {
        x: [s, 1.0 + c, 1.0 + s, c, -s, c],
        qdd: [-s, -c, -s],
    }
}

const X0: [f64; 6] = [0.5, 2.25, 0.75, 0.0, 0.0, 0.0];

fn tracker(mode: Mode) -> Tracker<Cylindrical, 3, 6, 21> {
    Tracker::new(
        Cylindrical,
        cylindrical::Params::default(),
        &X0,
        Options {
            mode,
            ..Options::default()
        },
    )
    .unwrap()
}

#[test]
fn bad_step_inputs_are_refused_and_change_nothing() {
    for mode in [Mode::Flow, Mode::Sdre, Mode::Discrete] {
        let mut t = tracker(mode);
        t.step(&X0, &reference(0.0), 1e-3).unwrap();
        let before = (t.riccati_packed(), t.ticks());
        for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                t.step(&X0, &reference(0.0), dt),
                Err(TrackerError::BadTimeStep(_))
            ));
        }
        let mut x = X0;
        x[4] = f64::NAN;
        assert_eq!(
            t.step(&x, &reference(0.0), 1e-3),
            Err(TrackerError::NonFiniteState { index: 4 })
        );
        let mut r = reference(0.0);
        r.qdd[1] = f64::INFINITY;
        assert_eq!(
            t.step(&X0, &r, 1e-3),
            Err(TrackerError::NonFiniteReference { index: 7 })
        );
        let mut r = reference(0.0);
        r.x[0] = f64::NAN;
        assert_eq!(
            t.step(&X0, &r, 1e-3),
            Err(TrackerError::NonFiniteReference { index: 0 })
        );
        // a state where the model is not finite: q3 = 0 is fine, a huge velocity overflows
        let mut x = X0;
        x[3] = 1e300;
        x[5] = 1e300;
        let e = t.step(&x, &reference(0.0), 1e-3).unwrap_err();
        assert!(
            matches!(
                e,
                TrackerError::NonFiniteModel
                    | TrackerError::NonFiniteTorque
                    | TrackerError::NotStabilizable
            ),
            "{e:?}"
        );
        assert_eq!(
            (t.riccati_packed(), t.ticks()),
            before,
            "{mode:?}: state changed on error"
        );
        assert!(!e.to_string().is_empty());
    }
}

#[test]
fn bad_construction_is_refused() {
    let p = cylindrical::Params::default();
    let mut q = p;
    q.q_weight[2] = -1.0;
    assert_eq!(
        Tracker::new(Cylindrical, q, &X0, Options::default()).unwrap_err(),
        TrackerError::BadWeight("Q")
    );
    let mut r = p;
    r.r_weight[0] = 0.0;
    assert_eq!(
        Tracker::new(Cylindrical, r, &X0, Options::default()).unwrap_err(),
        TrackerError::BadWeight("R")
    );
    let mut r = p;
    r.r_weight[1] = f64::NAN;
    assert_eq!(
        Tracker::new(Cylindrical, r, &X0, Options::default()).unwrap_err(),
        TrackerError::BadWeight("R")
    );
    let mut m = p;
    m.m3 = f64::NAN;
    assert_eq!(
        Tracker::new(Cylindrical, m, &X0, Options::default()).unwrap_err(),
        TrackerError::NonFiniteModel
    );
    let o = Options {
        torque_limit: Some([10.0, 0.0, 10.0]),
        ..Options::default()
    };
    assert_eq!(
        Tracker::new(Cylindrical, p, &X0, o).unwrap_err(),
        TrackerError::BadTorqueLimit { joint: 1 }
    );
    let mut x = X0;
    x[0] = f64::NEG_INFINITY;
    assert_eq!(
        Tracker::new(Cylindrical, p, &x, Options::default()).unwrap_err(),
        TrackerError::NonFiniteState { index: 0 }
    );
}

#[test]
fn unstabilizable_and_unconverged_solves_are_errors() {
    // joint 2 is an unstable mode (ẍ₂ = 4 x₂ + u₂·0) that no input reaches
    let mut a = [[0.0; 4]; 4];
    a[0][2] = 1.0;
    a[1][3] = 1.0;
    a[3][1] = 4.0;
    let b = [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 0.0]];
    let q = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let p = MatParams {
        a,
        b,
        q,
        r: [[1.0, 0.0], [0.0, 1.0]],
    };
    let e = Tracker::new(Matrices, p, &[0.0; 4], Options::default()).unwrap_err();
    assert_eq!(e, TrackerError::NotStabilizable);
    // a stabilizable pair, but one doubling step is not enough
    let mut b2 = b;
    b2[3][1] = 1.0;
    let p2 = MatParams { b: b2, ..p };
    assert!(Tracker::new(Matrices, p2, &[0.0; 4], Options::default()).is_ok());
    let one = Options {
        max_doublings: 1,
        ..Options::default()
    };
    assert!(matches!(
        Tracker::new(Matrices, p2, &[0.0; 4], one).unwrap_err(),
        TrackerError::NoConvergence
    ));
    // and the same at a tick: the discrete solve gets one doubling
    let mut t = Tracker::new(
        Matrices,
        p2,
        &[0.0; 4],
        Options {
            mode: Mode::Discrete,
            ..Options::default()
        },
    )
    .unwrap();
    let r = Reference {
        x: [0.0; 4],
        qdd: [0.0; 2],
    };
    assert!(t.step(&[0.1, 0.0, 0.0, 0.0], &r, 1e-2).is_ok());
    let mut t1 = Tracker::new(
        Matrices,
        p2,
        &[0.0; 4],
        // no Newton steps: the discrete solve is the doubling algorithm alone
        Options {
            mode: Mode::Discrete,
            max_doublings: 12,
            max_newton: 0,
            ..Options::default()
        },
    )
    .unwrap();
    let x = [0.1, 0.0, 0.0, 0.0];
    assert!(t1.step(&x, &r, 1e-2).is_ok());
    // the discrete equation converges in fewer doublings at dt = 10 ms than
    // at dt = 1 µs (factor e^{λ dt} nearer 1), where 12 are not enough: the
    // tick degrades to the last good gain, and says so
    let good = t1.gain();
    let s_before = t1.riccati_matrix();
    let degraded = t1.step(&x, &r, 1e-6).unwrap();
    assert_eq!(degraded.degraded, Some(TrackerError::NoConvergence));
    assert_eq!(t1.gain(), good);
    assert_eq!(t1.riccati_matrix(), s_before);
    // u = −K x̃ (G = 0, no feedforward reference, the observer's first
    // estimate from a state at rest under the held torque)
    let want: Vec<f64> = (0..2)
        .map(|i| -(0..4).map(|j| good[i][j] * x[j]).sum::<f64>() - degraded.disturbance[i])
        .collect();
    for i in 0..2 {
        assert!((degraded.u[i] - want[i]).abs() <= 1e-12 * want[i].abs().max(1.0));
    }
    // with no degraded ticks allowed it is the error
    let mut t0 = Tracker::new(
        Matrices,
        p2,
        &[0.0; 4],
        Options {
            mode: Mode::Discrete,
            max_doublings: 12,
            max_newton: 0,
            max_degraded: 0,
            ..Options::default()
        },
    )
    .unwrap();
    assert!(t0.step(&x, &r, 1e-2).is_ok());
    assert_eq!(t0.step(&x, &r, 1e-6), Err(TrackerError::NoConvergence));
    // and after max_degraded consecutive degraded ticks, too
    for k in 1..20 {
        assert!(
            t1.step(&x, &r, 1e-6).unwrap().degraded.is_some(),
            "tick {k}"
        );
    }
    assert_eq!(t1.step(&x, &r, 1e-6), Err(TrackerError::NoConvergence));
    // a good tick resets the count
    assert!(t1.step(&x, &r, 1e-2).unwrap().degraded.is_none());
    assert!(t1.step(&x, &r, 1e-6).unwrap().degraded.is_some());
}

#[test]
fn torque_limits_saturate_and_are_reported() {
    let lim = [5.0, 40.0, 5.0];
    let mut t = Tracker::new(
        Cylindrical,
        cylindrical::Params::default(),
        &X0,
        Options {
            torque_limit: Some(lim),
            ..Options::default()
        },
    )
    .unwrap();
    let mut free = tracker(Mode::Discrete);
    let s = t.step(&X0, &reference(0.0), 1e-3).unwrap();
    let f = free.step(&X0, &reference(0.0), 1e-3).unwrap();
    assert!(s.saturated);
    for i in 0..3 {
        assert!(s.u[i].abs() <= lim[i]);
        assert_eq!(s.saturated_joints[i], f.u[i].abs() > lim[i]);
        if !s.saturated_joints[i] {
            assert_eq!(s.u[i], f.u[i]);
        } else {
            assert_eq!(s.u[i], lim[i].copysign(f.u[i]));
        }
    }
    assert!(!f.saturated);
}

#[test]
fn without_feedforward_the_torque_is_eq_33() {
    // flow and sdre without feedforward: exactly the generated control law at the tracker's S
    for mode in [Mode::Flow, Mode::Sdre] {
        let p = cylindrical::Params::default();
        let mut t = Tracker::new(
            Cylindrical,
            p,
            &X0,
            Options {
                mode,
                feedforward: false,
                ..Options::default()
            },
        )
        .unwrap();
        let x = [0.4, 2.0, 0.9, 0.3, -0.2, 0.1];
        let r = reference(0.3);
        let st = t.step(&x, &r, 1e-3).unwrap();
        // the tracker forms it as G − K(x − x_d) with its K = R⁻¹BᵀS: the
        // same torque up to the rounding of the two forms
        let want = cylindrical::control(&p, &x, &r.x, &t.riccati_packed());
        let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for (u, w) in st.u.iter().zip(&want) {
            assert!(
                (u - w).abs() <= 1e-14 * scale,
                "{mode:?}: {:?} vs {want:?}",
                st.u
            );
        }
    }
}

/// Per mode, the largest |u_on − u_off − (M q̈_d + C q̇_d)| of the arm's
/// generated `mass_times` and `coriolis_times`, relative to the
/// feedforward's largest entry, over states and references along a path:
/// the tracker with feedforward against the same tracker without it, both
/// without the observer (their S and K are then the same; only the
/// feedforward term differs).
fn feedforward_error<A, const N: usize, const NS: usize, const NR: usize>(
    arm: A,
    p: A::Params,
    x0: [f64; NS],
) -> f64
where
    A: Arm<N, NS, NR, Real = f64> + Copy,
{
    let mut worst = 0.0f64;
    for mode in [Mode::Discrete, Mode::Flow, Mode::Sdre] {
        let make = |feedforward| {
            // no observer: it would see the two torques' difference as a
            // disturbance, the path here not being driven by them
            let options = Options {
                mode,
                feedforward,
                observer: None,
                ..Options::default()
            };
            Tracker::new(arm, p, &x0, options).unwrap()
        };
        let (mut on, mut off) = (make(true), make(false));
        for k in 0..50 {
            let t = k as f64 * 1e-3;
            let x: [f64; NS] =
                core::array::from_fn(|i| x0[i] + 0.3 * (t * (i + 1) as f64 * 7.0).sin());
            let r = Reference {
                x: core::array::from_fn(|i| x0[i] + 0.5 * (t * 3.0 + i as f64).cos()),
                qdd: core::array::from_fn(|i| 2.0 * (t * 5.0 + i as f64).sin() - 1.0),
            };
            let (u_on, u_off) = (
                on.step(&x, &r, 1e-3).unwrap().u,
                off.step(&x, &r, 1e-3).unwrap().u,
            );
            let q: [f64; N] = core::array::from_fn(|i| x[i]);
            let dq: [f64; N] = core::array::from_fn(|i| x[N + i]);
            let dq_d: [f64; N] = core::array::from_fn(|i| r.x[N + i]);
            let m_a = A::mass_times(&p, &q, &r.qdd);
            let c_v = A::coriolis_times(&p, &q, &dq, &dq_d);
            let ff: [f64; N] = core::array::from_fn(|i| m_a[i] + c_v[i]);
            let scale = ff.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for i in 0..N {
                worst = worst.max((u_on[i] - u_off[i] - ff[i]).abs() / scale);
            }
        }
    }
    worst
}

riccati_runtime::arm!(Panda = generated::panda);
riccati_runtime::arm!(Z1 = generated::z1);

#[test]
fn the_feedforward_from_a22_is_m_qdd_plus_c_dq() {
    // M(q̈_d − A₂₂ q̇_d) against the generated M q̈_d + C(q, q̇) q̇_d; the Z1
    // has viscous damping and smoothed Coulomb friction in its C
    let cyl = feedforward_error(Cylindrical, cylindrical::Params::default(), X0);
    let mut panda_x0 = [0.0; 14];
    panda_x0[..7].copy_from_slice(&[0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8]);
    let panda = feedforward_error(Panda, generated::panda::Params::default(), panda_x0);
    let mut z1_x0 = [0.0; 12];
    z1_x0[..6].copy_from_slice(&[0.2, 1.0, -1.0, 0.3, 0.1, -0.2]);
    let z1 = feedforward_error(Z1, generated::z1::Params::default(), z1_x0);
    eprintln!("feedforward error: cylindrical {cyl:e}, panda {panda:e}, z1 {z1:e}");
    assert!(
        cyl < 1e-13 && panda < 1e-13 && z1 < 1e-13,
        "cylindrical {cyl:e}, panda {panda:e}, z1 {z1:e}"
    );
}

/// An error leaves nothing behind that a later tick sees: a tracker that
/// met one ticks on bit for bit as a clone taken before it. The erring
/// tick solves first (its torque overflows only after, from x_d = 1e308) at
/// a state near rest (another balancing), so whatever a solve keeps for the
/// next tick (the balancing, the Smith shift, the factorization) must not
/// be kept from it.
fn error_changes_no_later_tick<A, const N: usize, const NS: usize, const NR: usize>(
    arm: A,
    x0: [f64; NS],
) where
    A: Arm<N, NS, NR, Real = f64> + Copy,
    A::Params: Default,
{
    for mode in [Mode::Flow, Mode::Sdre, Mode::Discrete] {
        let options = Options {
            mode,
            feedforward: false,
            observer: None,
            ..Options::default()
        };
        let rf = Reference {
            x: [0.0; NS],
            qdd: [0.0; N],
        };
        let mut t = Tracker::new(arm, A::Params::default(), &x0, options).unwrap();
        for _ in 0..5 {
            t.step(&x0, &rf, 1e-3).unwrap();
        }
        let mut twin = t.clone();
        let rest: [f64; NS] = core::array::from_fn(|i| if i < N { 3.0 } else { 1e-300 });
        let far = Reference {
            x: [1e308; NS],
            qdd: [0.0; N],
        };
        assert_eq!(
            t.step(&rest, &far, 1e-3),
            Err(TrackerError::NonFiniteTorque)
        );
        for k in 0..20 {
            let x = if k < 10 { x0 } else { rest };
            let (a, b) = (t.step(&x, &rf, 1e-3), twin.step(&x, &rf, 1e-3));
            assert_eq!(a, b, "{mode:?}, tick {k}");
            assert_eq!(t.gain(), twin.gain(), "{mode:?}, tick {k}");
        }
    }
}

#[test]
fn an_error_after_the_solve_changes_no_later_tick() {
    error_changes_no_later_tick(Cylindrical, [0.5, 2.25, 0.75, 0.3, -0.2, 0.1]);
    // a random state (positions in ±π, velocities in ±2 rad/s)
    error_changes_no_later_tick(
        Panda,
        [
            -2.4097215500048064,
            -0.5506591988118825,
            3.09377786049739,
            -2.5300093159222996,
            1.6336771030139898,
            -1.2138303050374961,
            3.1043057509880523,
            0.20745888289365721,
            1.8557603301419157,
            -1.6158771705791404,
            -1.43060759626513,
            -1.5978719766448148,
            1.6383922860421256,
            1.5328685943318763,
        ],
    );
}

/// A flow made at x0 = 0 and stepped at a distant state, held there: its
/// first step from S(x0) cannot be proven stabilizing there, so S restarts
/// at that state's CARE solution (the gain `Tracker::new` at that state
/// takes) and the flow goes on from it, certified, tick after tick. Before
/// the restart such a flow kept S(x0), degraded every tick and returned
/// `NotStabilizable` after `max_degraded` ticks (both states below did).
fn far_flow_restarts<A, const N: usize, const NS: usize, const NR: usize>(arm: A, x: [f64; NS])
where
    A: Arm<N, NS, NR, Real = f64> + Copy,
    A::Params: Default,
{
    let options = Options {
        mode: Mode::Flow,
        ..Options::default()
    };
    let rf = Reference { x, qdd: [0.0; N] };
    let mut t = Tracker::new(arm, A::Params::default(), &[0.0; NS], options).unwrap();
    let there = Tracker::new(arm, A::Params::default(), &x, options).unwrap();
    let first = t.step(&x, &rf, 1e-3).unwrap();
    assert!(first.flow_restarted, "{}", A::NAME);
    assert_eq!(first.degraded, None, "{}", A::NAME);
    let (k, k_there) = (t.gain(), there.gain());
    let scale = k_there.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = k
        .iter()
        .flatten()
        .zip(k_there.iter().flatten())
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(diff <= 1e-10 * scale, "{}: {diff:e} of {scale:e}", A::NAME);
    for tick in 1..200 {
        let step = t.step(&x, &rf, 1e-3).unwrap();
        assert!(!step.flow_restarted, "{} tick {tick}", A::NAME);
        assert_eq!(step.degraded, None, "{} tick {tick}", A::NAME);
    }
    // the other modes never report a restart
    for mode in [Mode::Sdre, Mode::Discrete] {
        let options = Options { mode, ..options };
        let mut t = Tracker::new(arm, A::Params::default(), &[0.0; NS], options).unwrap();
        for _ in 0..3 {
            assert!(!t.step(&x, &rf, 1e-3).unwrap().flow_restarted);
        }
    }
}

#[test]
fn a_flow_far_from_its_start_restarts_at_the_care_solution() {
    // random states (positions in ±π, velocities in ±2 rad/s) of an audit's
    // sweep, the ones whose flow from x0 = 0 failed
    far_flow_restarts(
        Cylindrical,
        [
            0.03202991648387776,
            2.628024235931492,
            -2.3900495658683214,
            -1.1027853763801558,
            -1.4852128298173688,
            -0.17325672200202824,
        ],
    );
    far_flow_restarts(
        Panda,
        [
            1.5685875138773282,
            2.697733671396337,
            -2.6465637885205364,
            -1.9120000443034966,
            1.7497623650355623,
            1.1580641839956645,
            -0.07982260897132187,
            1.6502521491415392,
            1.72554940364375,
            0.3336494120686928,
            -1.3755747474232551,
            1.367829754705146,
            -1.1007775497151595,
            -0.3259144253967019,
        ],
    );
}

#[test]
fn an_overflowing_torque_is_an_error() {
    let mut t = tracker(Mode::Discrete);
    let mut r = reference(0.0);
    r.qdd = [1e308; 3];
    let before = t.riccati_packed();
    assert_eq!(t.step(&X0, &r, 1e-3), Err(TrackerError::NonFiniteTorque));
    assert_eq!(t.riccati_packed(), before);
}

#[test]
fn discrete_solution_tends_to_the_continuous_one_as_dt_shrinks() {
    let x = [0.4, 2.0, 0.9, 0.3, -0.2, 0.1];
    let continuous = {
        let mut t = tracker(Mode::Sdre);
        t.step(&x, &reference(0.0), 1e-3).unwrap();
        t.riccati_matrix()
    };
    let mut last = f64::INFINITY;
    for dt in [1e-2, 1e-3, 1e-4] {
        let mut t = tracker(Mode::Discrete);
        t.step(&x, &reference(0.0), dt).unwrap();
        let d = rel_diff(&t.riccati_matrix(), &continuous);
        assert!(d < last * 0.5, "dt = {dt}: {d:e} (previous {last:e})");
        last = d;
    }
    assert!(last < 1e-2, "{last:e}");
}

#[test]
fn modules_name_their_joints() {
    assert_eq!(generated::cylindrical::JOINT_NAMES, ["q1", "q2", "q3"]);
    // imported arms carry the URDF's names
    assert_eq!(generated::panda::JOINT_NAMES[0], "panda_joint1");
    assert_eq!(generated::ur5::JOINT_NAMES[5], "wrist_3_joint");
}
