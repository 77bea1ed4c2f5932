//! Every generated function, through both routes (the checked-in file and
//! the `arm!` macro), against the dense nalgebra reference of eqs. 6, 7, 21
//! and 33 at 1000 random states, parameters, weights and S each: normwise
//! relative error ≤ 1e-12. Also: both routes return bit-identical values.

use proptest::prelude::*;
use tests::{
    central_difference, flat, flat_dense, load_model, pack, packed_direction, rel_err, unpack,
    Oracle, Reference,
};

const TOL: f64 = 1e-12;

fn check(what: &str, got: &[f64], want: &[f64]) -> Result<(), TestCaseError> {
    let e = rel_err(got, want);
    prop_assert!(
        e <= TOL,
        "{what}: relative error {e:e}\n  got  {got:?}\n  want {want:?}"
    );
    Ok(())
}

/// Inputs of one random case, sized for a model.
#[derive(Debug, Clone)]
struct Case {
    scale: Vec<f64>,
    q_weight: Vec<f64>,
    r_weight: Vec<f64>,
    x: Vec<f64>,
    x_ref: Vec<f64>,
    u: Vec<f64>,
    s: Vec<f64>,
    ds: Vec<f64>,
}

fn case(n_params: usize, dof: usize) -> impl Strategy<Value = Case> {
    let ns = 2 * dof;
    (
        prop::collection::vec(0.5..1.5f64, n_params),
        prop::collection::vec(0.0..2.0f64, ns),
        prop::collection::vec(1e-4..1.0f64, dof),
        prop::collection::vec(-3.0..3.0f64, ns),
        prop::collection::vec(-3.0..3.0f64, ns),
        prop::collection::vec(-10.0..10.0f64, dof),
        prop::collection::vec(-1.0..1.0f64, ns * (ns + 1) / 2),
        prop::collection::vec(-1.0..1.0f64, ns * (ns + 1) / 2),
    )
        .prop_map(|(scale, q_weight, r_weight, x, x_ref, u, s, ds)| Case {
            scale,
            q_weight,
            r_weight,
            x,
            x_ref,
            u,
            s,
            ds,
        })
}

macro_rules! reference_tests {
    ($test:ident, $m:path, $file:literal, |$v:ident, $qw:ident, $rw:ident| $params:expr) => {
        mod $test {
            use super::*;
            use $m as g;

            proptest! {
                #![proptest_config(ProptestConfig::with_cases(1000))]
                #[test]
                fn every_function_matches_the_dense_reference(c in case(load_model($file).params.len(), g::DOF)) {
                    let mut model = load_model($file);
                    let oracle = Oracle::new(&mut model);
                    let $v: Vec<f64> = model.params.iter().zip(&c.scale).map(|((_, d), k)| d * k).collect();
                    let $qw: [f64; g::STATE] = c.q_weight.clone().try_into().unwrap();
                    let $rw: [f64; g::DOF] = c.r_weight.clone().try_into().unwrap();
                    let p: g::Params = $params;
                    let reference = Reference {
                        oracle: &oracle,
                        params: $v.clone(),
                        q: nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&c.q_weight)),
                        r: nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&c.r_weight)),
                    };
                    let x: [f64; g::STATE] = c.x.clone().try_into().unwrap();
                    let x_ref: [f64; g::STATE] = c.x_ref.clone().try_into().unwrap();
                    let u: [f64; g::DOF] = c.u.clone().try_into().unwrap();
                    let s: [f64; g::RICCATI] = c.s.clone().try_into().unwrap();
                    let n = g::DOF;
                    let q: [f64; g::DOF] = x[..n].try_into().unwrap();
                    let dq: [f64; g::DOF] = x[n..].try_into().unwrap();
                    let (m, cm, gv) = oracle.mcg(&$v, &x);
                    check("mass_matrix", &flat(&g::mass_matrix(&p, &q)), &flat_dense(&m))?;
                    check("coriolis_matrix", &flat(&g::coriolis_matrix(&p, &q, &dq)), &flat_dense(&cm))?;
                    check("gravity", &g::gravity(&p, &q), gv.as_slice())?;
                    let (a, b) = g::state_matrices(&p, &x);
                    let (ra, rb) = reference.state_matrices(&x);
                    check("state_matrices A", &flat(&a), &flat_dense(&ra))?;
                    check("state_matrices B", &flat(&b), &flat_dense(&rb))?;
                    check("dynamics", &g::dynamics(&p, &x, &u), reference.dynamics(&x, &u).as_slice())?;
                    let s_full = unpack(&s, g::STATE);
                    check("riccati_rhs", &g::riccati_rhs(&p, &x, &s), &pack(&reference.riccati_rhs(&x, &s_full)))?;
                    check("control", &g::control(&p, &x, &x_ref, &s), reference.control(&x, &x_ref, &s_full).as_slice())?;
                    // ∂Ṡ/∂s exactly, column by column, against the dense directional derivative.
                    let js = g::riccati_jacobian_s(&p, &x, &s);
                    for l in 0..g::RICCATI {
                        let col: Vec<f64> = js.iter().map(|row| row[l]).collect();
                        let want = pack(&reference.riccati_directional(&x, &s_full, &packed_direction(l, g::STATE)));
                        check(&format!("riccati_jacobian_s column {l}"), &col, &want)?;
                    }
                    // (∂Ṡ/∂s)·ds against the same dense directional derivative, along a random ds.
                    let ds: [f64; g::RICCATI] = c.ds.clone().try_into().unwrap();
                    let want = pack(&reference.riccati_directional(&x, &s_full, &unpack(&ds, g::STATE)));
                    check("riccati_jacobian_s_times", &g::riccati_jacobian_s_times(&p, &x, &s, &ds), &want)?;
                    prop_assert_eq!(g::pack(&g::unpack(&s)), s);
                    prop_assert_eq!(flat(&g::unpack(&s)), flat_dense(&s_full));
                }
            }
        }
    };
}

reference_tests!(
    generated_cylindrical,
    generated::cylindrical,
    "cylindrical.rs",
    |v, qw, rw| g::Params {
        j13: v[0],
        m23: v[1],
        m3: v[2],
        g: v[3],
        q_weight: qw,
        r_weight: rw,
    }
);
reference_tests!(
    macro_cylindrical,
    arm_models::cylindrical,
    "cylindrical.rs",
    |v, qw, rw| g::Params {
        j13: v[0],
        m23: v[1],
        m3: v[2],
        g: v[3],
        q_weight: qw,
        r_weight: rw,
    }
);
reference_tests!(
    generated_planar2,
    generated::planar2,
    "planar2.rs",
    |v, qw, rw| g::Params {
        m1: v[0],
        m2: v[1],
        l1: v[2],
        l2: v[3],
        g: v[4],
        q_weight: qw,
        r_weight: rw,
    }
);
reference_tests!(
    macro_planar2,
    arm_models::planar2,
    "planar2.rs",
    |v, qw, rw| g::Params {
        m1: v[0],
        m2: v[1],
        l1: v[2],
        l2: v[3],
        g: v[4],
        q_weight: qw,
        r_weight: rw,
    }
);

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// The macro route and the checked-in file return bit-identical values.
    #[test]
    fn both_routes_agree_bitwise(
        x in prop::array::uniform6(-3.0..3.0f64),
        x_ref in prop::array::uniform6(-3.0..3.0f64),
        s in prop::collection::vec(-1.0..1.0f64, 21),
        u in prop::array::uniform3(-10.0..10.0f64),
    ) {
        use arm_models::cylindrical as a;
        use generated::cylindrical as b;
        let s: [f64; 21] = s.try_into().unwrap();
        let (pa, pb) = (a::Params::default(), b::Params::default());
        prop_assert_eq!(a::riccati_rhs(&pa, &x, &s), b::riccati_rhs(&pb, &x, &s));
        prop_assert_eq!(a::control(&pa, &x, &x_ref, &s), b::control(&pb, &x, &x_ref, &s));
        prop_assert_eq!(a::dynamics(&pa, &x, &u), b::dynamics(&pb, &x, &u));
        prop_assert_eq!(a::state_matrices(&pa, &x), b::state_matrices(&pb, &x));
    }
}

#[test]
fn defaults_are_the_values_written_in_the_model() {
    let p = generated::cylindrical::Params::default();
    assert_eq!((p.j13, p.m23, p.m3, p.g), (0.10785, 1.7, 0.34, 9.81));
    assert_eq!(p.q_weight, [1.0; 6]);
    assert_eq!(p.r_weight, [0.0002; 3]);
}

#[test]
fn cylindrical_matches_eq_28_typed_in_by_hand() {
    // eq. 28/29, typed here independently of the model file and the engine.
    use generated::cylindrical::*;
    let p = Params::default();
    let (q, dq) = ([0.3, 1.2, -0.4], [0.7, -1.1, 0.5]);
    let m = mass_matrix(&p, &q);
    assert!((m[0][0] - (0.10785 + 1.7 * 1.2 * 1.2)).abs() < 1e-15);
    assert_eq!((m[1][1], m[2][2], m[0][1], m[1][2]), (1.7, 0.34, 0.0, 0.0));
    let c = coriolis_matrix(&p, &q, &dq);
    assert!((c[0][0] - 1.7 * 1.2 * -1.1).abs() < 1e-15);
    assert!((c[0][1] - 1.7 * 1.2 * 0.7).abs() < 1e-15);
    assert!((c[1][0] + 1.7 * 1.2 * 0.7).abs() < 1e-15);
    assert_eq!(gravity(&p, &q), [0.0, 0.0, -0.34 * 9.81]);
}

/// The Jacobians that need derivatives of A(x), B(x), against central finite
/// differences of the generated functions themselves (relative 1e-6).
macro_rules! jacobian_fd_tests {
    ($test:ident, $m:path) => {
        mod $test {
            use super::*;
            use $m as g;

            fn fd_check(what: &str, exact: &[Vec<f64>], f: impl Fn(&[f64]) -> Vec<f64>, at: &[f64]) -> Result<(), TestCaseError> {
                // Tolerance: truncation O(h²) relative to the derivative, plus the
                // rounding of the difference quotient, ~ε·|f|/h (Ṡ reaches 1e4 here).
                let h = 1e-6;
                let fmax = f(at).iter().map(|v| v.abs()).fold(0.0, f64::max);
                for j in 0..at.len() {
                    let fd = central_difference(&f, at, j, h);
                    let col: Vec<f64> = exact.iter().map(|row| row[j]).collect();
                    let scale = fd.iter().chain(&col).map(|v| v.abs()).fold(1.0, f64::max);
                    let tol = 1e-6 * scale + 1e-14 * fmax / (h * (1.0 + at[j].abs()));
                    let err = col.iter().zip(&fd).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                    prop_assert!(err <= tol, "{what} column {j}: |exact - fd| = {err:e} > {tol:e}\n exact {col:?}\n fd {fd:?}");
                }
                Ok(())
            }

            proptest! {
                #![proptest_config(ProptestConfig::with_cases(200))]
                #[test]
                fn jacobians_match_finite_differences(
                    x in prop::collection::vec(-2.0..2.0f64, g::STATE),
                    x_ref in prop::collection::vec(-2.0..2.0f64, g::STATE),
                    u in prop::collection::vec(-5.0..5.0f64, g::DOF),
                    s in prop::collection::vec(-1.0..1.0f64, g::RICCATI),
                ) {
                    let p = g::Params::default();
                    let arr = |v: &[f64]| -> [f64; g::STATE] { v.try_into().unwrap() };
                    let x_a = arr(&x);
                    let x_ref: [f64; g::STATE] = arr(&x_ref);
                    let u_a: [f64; g::DOF] = u.clone().try_into().unwrap();
                    let s_a: [f64; g::RICCATI] = s.clone().try_into().unwrap();
                    let rows = |m: &[[f64; g::STATE]]| m.iter().map(|r| r.to_vec()).collect::<Vec<_>>();
                    fd_check("riccati_jacobian_x", &rows(&g::riccati_jacobian_x(&p, &x_a, &s_a)), |xx| g::riccati_rhs(&p, &arr(xx), &s_a).to_vec(), &x)?;
                    let js: Vec<Vec<f64>> = g::riccati_jacobian_s(&p, &x_a, &s_a).iter().map(|r| r.to_vec()).collect();
                    fd_check("riccati_jacobian_s", &js, |ss| g::riccati_rhs(&p, &x_a, &ss.try_into().unwrap()).to_vec(), &s)?;
                    let (jx, ju) = g::dynamics_jacobian(&p, &x_a, &u_a);
                    fd_check("dynamics_jacobian x", &rows(&jx), |xx| g::dynamics(&p, &arr(xx), &u_a).to_vec(), &x)?;
                    let ju: Vec<Vec<f64>> = ju.iter().map(|r| r.to_vec()).collect();
                    fd_check("dynamics_jacobian u", &ju, |uu| g::dynamics(&p, &x_a, &uu.try_into().unwrap()).to_vec(), &u)?;
                    fd_check("control_jacobian", &rows(&g::control_jacobian(&p, &x_a, &x_ref, &s_a)), |xx| g::control(&p, &arr(xx), &x_ref, &s_a).to_vec(), &x)?;
                }
            }
        }
    };
}

jacobian_fd_tests!(fd_generated_cylindrical, generated::cylindrical);
jacobian_fd_tests!(fd_macro_cylindrical, arm_models::cylindrical);
jacobian_fd_tests!(fd_generated_planar2, generated::planar2);
