//! Properties every arm must have, checked on the generated code of every
//! model in arm-models (through the registry, so a new model is covered
//! without editing this file): M symmetric positive definite, Ṁ − 2C
//! skew-symmetric (Ṁ by central differences of the generated M along q̇),
//! G = ∂V/∂q (∂V by central differences of the model's V where the model has
//! one), the inverse of the dynamics (M q̈ + C q̇ + G = u), and that the
//! kinematics derivation of the planar 2R arm gives exactly the M typed into
//! planar2.rs.

use generated::arm::{Function, Inputs};
use generated::registry::ARMS;
use nalgebra::{DMatrix, DVector};
use riccati_core::expr::Evaluator;
use riccati_core::rng::Rng;
use tests::{load_model, model_files};

const STATES: usize = 200;

fn eval(f: Function, arm: &generated::arm::ArmInfo, x: &[f64], u: &[f64]) -> Vec<f64> {
    let inputs = Inputs {
        x,
        x_ref: x,
        u,
        s: &[],
        ds: &[],
    };
    (arm.eval_default)(f, &inputs).expect("sizes")
}

/// The generated M, C and G of `arm` at x (u is the slice view's other input).
fn mcg(
    arm: &generated::arm::ArmInfo,
    x: &[f64],
    u: &[f64],
) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
    let n = arm.dof;
    let m = DMatrix::from_row_slice(n, n, &eval(Function::MassMatrix, arm, x, u));
    let c = DMatrix::from_row_slice(n, n, &eval(Function::CoriolisMatrix, arm, x, u));
    (m, c, DVector::from_vec(eval(Function::Gravity, arm, x, u)))
}

fn states(arm: &generated::arm::ArmInfo) -> Vec<(Vec<f64>, Vec<f64>)> {
    let n = arm.dof;
    let mut rng = Rng::new(0x9e37_79b9_7f4a_7c15 ^ arm.name.len() as u64);
    (0..STATES)
        .map(|_| {
            let mut x: Vec<f64> = (0..2 * n).map(|_| rng.uniform(-3.0, 3.0)).collect();
            if arm.name == "cylindrical" {
                // q2 is a radius there: keep it positive (M is singular at 0).
                x[1] = rng.uniform(0.05, 3.0);
            }
            let u = (0..n).map(|_| rng.uniform(-10.0, 10.0)).collect();
            (x, u)
        })
        .collect()
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    for arm in ARMS {
        let n = arm.dof;
        for (x, u) in states(arm) {
            let m = DMatrix::from_row_slice(n, n, &eval(Function::MassMatrix, arm, &x, &u));
            let asym = (&m - m.transpose()).amax();
            assert!(
                asym <= 1e-12 * m.amax(),
                "{}: M not symmetric at {x:?}",
                arm.name
            );
            let eig = m.clone().symmetric_eigen().eigenvalues;
            assert!(
                eig.min() > 1e-9 * eig.max(),
                "{}: M not positive definite at {x:?}: eigenvalues {eig}",
                arm.name
            );
        }
    }
}

#[test]
fn mdot_minus_2c_is_skew_for_every_model() {
    for arm in ARMS {
        let n = arm.dof;
        // C includes the joints' viscous damping D and the smoothed
        // friction's coefficient f/√(q̇² + w²) on its diagonal: the
        // rigid-body part without them has Ṁ − 2C skew
        let model = load_model(&format!("{}.rs", arm.name));
        let params: Vec<f64> = model.params.iter().map(|(_, v)| *v).collect();
        let mut env = vec![f64::NAN; model.ctx.symbol_count()];
        for (&id, &v) in model.p.iter().zip(&params) {
            env[model.ctx.as_sym(id).unwrap().index()] = v;
        }
        let damping = Evaluator::new(&model.ctx, &model.damping).eval(&env);
        let fw: Vec<f64> = {
            let ids: Vec<_> = model.friction.iter().flat_map(|&(f, w)| [f, w]).collect();
            Evaluator::new(&model.ctx, &ids).eval(&env)
        };
        for (x, u) in states(arm) {
            let h = 1e-5;
            let (q, dq) = x.split_at(n);
            let shifted = |sign: f64| -> DMatrix<f64> {
                let mut xs = x.clone();
                for k in 0..n {
                    xs[k] = q[k] + sign * h * dq[k];
                }
                DMatrix::from_row_slice(n, n, &eval(Function::MassMatrix, arm, &xs, &u))
            };
            let mdot = (shifted(1.0) - shifted(-1.0)) / (2.0 * h);
            let mut c = DMatrix::from_row_slice(n, n, &eval(Function::CoriolisMatrix, arm, &x, &u));
            for i in 0..n {
                let (f, w, v) = (fw[2 * i], fw[2 * i + 1], x[n + i]);
                c[(i, i)] -= damping[i] + f / (v * v + w * w).sqrt();
            }
            let w = &mdot - 2.0 * &c;
            let sym = &w + w.transpose();
            let scale = 1.0 + mdot.amax() + c.amax();
            assert!(
                sym.amax() <= 1e-6 * scale,
                "{}: Ṁ − 2C not skew at {x:?}: (Ṁ−2C) + (Ṁ−2C)ᵀ = {sym}",
                arm.name
            );
        }
    }
}

#[test]
fn dynamics_solve_the_equation_of_motion() {
    for arm in ARMS {
        let n = arm.dof;
        for (x, u) in states(arm) {
            let (m, c, g) = mcg(arm, &x, &u);
            let xdot = eval(Function::Dynamics, arm, &x, &u);
            let dq = DVector::from_row_slice(&x[n..]);
            let qdd = DVector::from_row_slice(&xdot[n..]);
            assert_eq!(&xdot[..n], &x[n..], "{}: q̇ part of ẋ", arm.name);
            let tau = &m * &qdd + &c * &dq + &g;
            let u = DVector::from_vec(u);
            let err = (&tau - &u).amax();
            let scale = 1.0 + u.amax() + (&m * &qdd).amax() + (&c * &dq).amax() + g.amax();
            assert!(
                err <= 1e-10 * scale,
                "{}: M q̈ + C q̇ + G − u = {err:e} at {x:?}",
                arm.name
            );
        }
    }
}

#[test]
fn every_model_file_is_generated_and_registered() {
    let names: Vec<&str> = ARMS.iter().map(|a| a.name).collect();
    for file in model_files() {
        let m = load_model(&file);
        assert!(
            names.contains(&m.name.as_str()),
            "{file}: `{}` is not in the registry",
            m.name
        );
    }
    assert_eq!(names.len(), model_files().len());
}

#[test]
fn gravity_is_the_gradient_of_the_potential() {
    let mut checked = 0;
    for file in model_files() {
        let m = load_model(&file);
        let Some(v) = m.potential else { continue };
        let arm = ARMS.iter().find(|a| a.name == m.name).unwrap();
        let n = m.dof();
        let ev = Evaluator::new(&m.ctx, &[v]);
        let params: Vec<f64> = m.params.iter().map(|(_, v)| *v).collect();
        let env = |x: &[f64]| -> Vec<f64> {
            // The kinematics block's `pi` symbol (after the parameters) is left
            // out: it never reaches V, and would evaluate to NaN if it did.
            let mut e = x.to_vec();
            e.extend(&params);
            e
        };
        for (x, u) in states(arm) {
            let g = eval(Function::Gravity, arm, &x, &u);
            let h = 1e-6;
            for k in 0..n {
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[k] += h;
                xm[k] -= h;
                let fd = (ev.eval(&env(&xp))[0] - ev.eval(&env(&xm))[0]) / (2.0 * h);
                let scale = 1.0 + g.iter().fold(0.0f64, |a, b| a.max(b.abs()));
                assert!(
                    (fd - g[k]).abs() <= 1e-6 * scale,
                    "{file}: G[{k}] = {} but ∂V/∂q{} ≈ {fd} at {x:?}",
                    g[k],
                    k + 1
                );
            }
        }
        checked += 1;
    }
    assert!(checked >= 6, "only {checked} models have a potential");
}

/// The kinematics block derives, term for term, the M a person types for the
/// planar 2R arm; G agrees numerically (it comes out as s1 c2 + c1 s2 where
/// planar2.rs writes sin(q1 + q2)).
#[test]
fn planar_2r_from_dh_is_the_typed_planar2() {
    let typed = load_model("planar2.rs");
    let text = r#"
        derive_riccati::arm! {
            name: planar2,
            joints: [q1, q2],
            params: { m1: 1.0, m2: 1.0, l1: 1.0, l2: 1.0, g: 9.81 },
            kinematics: {
                gravity: [0, -g, 0],
                convention: dh_standard,
                links: [
                    { joint: revolute, dh: [l1, 0, 0, 0], mass: m1 },
                    { joint: revolute, dh: [l2, 0, 0, 0], mass: m2 },
                ],
            },
            q_weight: [10, 10, 1, 1],
            r_weight: [0.01, 0.01],
        }
    "#;
    let mut dh = riccati_core::models_from_file(text).unwrap().remove(0);
    let mut typed = typed;
    let g_typed = tests::written_coriolis_gravity(&mut typed).1;
    let g_dh = tests::written_coriolis_gravity(&mut dh).1;
    for i in 0..2 {
        for j in 0..2 {
            // Both in one arena: the expanded forms are normal forms, so equal
            // expressions are the same node.
            let a =
                riccati_core::expand::expand_trig(&mut typed.ctx, typed.mass[i][j], 100).unwrap();
            let b = typed.ctx.import(&dh.ctx, dh.mass[i][j]);
            let b = riccati_core::expand::expand_trig(&mut typed.ctx, b, 100).unwrap();
            assert_eq!(
                a,
                b,
                "M[{i}][{j}]: {} vs {}",
                typed.ctx.display(a),
                typed.ctx.display(b)
            );
        }
    }
    let ev_t = Evaluator::new(&typed.ctx, &g_typed);
    let ev_d = Evaluator::new(&dh.ctx, &g_dh);
    let mut rng = Rng::new(5);
    for _ in 0..100 {
        let mut env: Vec<f64> = (0..4).map(|_| rng.uniform(-3.0, 3.0)).collect();
        env.extend(typed.params.iter().map(|(_, v)| *v));
        let (a, b) = (ev_t.eval(&env), ev_d.eval(&env));
        for k in 0..2 {
            assert!(
                (a[k] - b[k]).abs() <= 1e-12 * (1.0 + a[k].abs()),
                "G[{k}]: {} vs {}",
                a[k],
                b[k]
            );
        }
    }
}

/// `coriolis_times` and `mass_times` (the products a tracker's feedforward
/// needs, emitted on their own) equal the generated matrices times the
/// vector, on every arm.
#[test]
fn coriolis_and_mass_products_equal_the_matrices_times_the_vector() {
    for arm in ARMS {
        let n = arm.dof;
        for (x, v) in states(arm) {
            let m = DMatrix::from_row_slice(n, n, &eval(Function::MassMatrix, arm, &x, &v));
            let c = DMatrix::from_row_slice(n, n, &eval(Function::CoriolisMatrix, arm, &x, &v));
            let vv = DVector::from_column_slice(&v);
            for (f, want) in [
                (Function::MassTimes, &m * &vv),
                (Function::CoriolisTimes, &c * &vv),
            ] {
                let got = DVector::from_vec(eval(f, arm, &x, &v));
                let err = (&got - &want).amax();
                let scale = want.amax().max(m.amax() * vv.amax()).max(1.0);
                assert!(
                    err <= 1e-12 * scale,
                    "{} {}: {err:e} at {x:?}",
                    arm.name,
                    f.name()
                );
            }
        }
    }
}

/// `inverse_dynamics` is M q̈ + C q̇ + G of the generated matrices on every
/// arm, and undoes `dynamics`: the torque it gives for the accelerations
/// that `dynamics` computes from u is u again (relative to the size of the
/// terms it sums, |M||q̈| + |C||q̇| + |G|: with an ill-conditioned M, |q̈| is
/// large and so is the rounding of M q̈).
#[test]
fn inverse_dynamics_is_m_qdd_plus_c_dq_plus_g_and_undoes_dynamics() {
    for arm in ARMS {
        let n = arm.dof;
        for (x, u) in states(arm) {
            let (m, c, g) = mcg(arm, &x, &u);
            let dq = DVector::from_column_slice(&x[n..]);
            // u as q̈
            let qdd = DVector::from_column_slice(&u);
            let want = &m * &qdd + &c * &dq + &g;
            let got = DVector::from_vec(eval(Function::InverseDynamics, arm, &x, &u));
            let terms = m.abs() * qdd.abs() + c.abs() * dq.abs() + g.abs();
            let err = (&got - &want).amax();
            assert!(
                err <= 1e-12 * terms.amax().max(1.0),
                "{}: inverse_dynamics off M q̈ + C q̇ + G by {err:e} at {x:?}",
                arm.name
            );
            // the round trip through `dynamics`
            let a = eval(Function::Dynamics, arm, &x, &u)[n..].to_vec();
            let back = DVector::from_vec(eval(Function::InverseDynamics, arm, &x, &a));
            let acc = DVector::from_column_slice(&a);
            let terms = m.abs() * acc.abs() + c.abs() * dq.abs() + g.abs();
            let err = (&back - DVector::from_column_slice(&u)).amax();
            assert!(
                err <= 1e-11 * terms.amax().max(1.0),
                "{}: inverse_dynamics(dynamics(u)) off u by {err:e} at {x:?}",
                arm.name
            );
        }
    }
}

/// A(x)'s lower-right block is −M⁻¹C with the M of `mass_times` and the C
/// of `coriolis_times` on every arm (its friction and damping included):
/// the contract `riccati_runtime::Arm::A22_IS_MINUS_MINV_C`, which `arm!`
/// states for every generated module and the tracker's feedforward
/// M(q̈_d − A₂₂q̇_d) relies on. Checked as M·(A₂₂v) = −C·v.
#[test]
fn the_lower_right_block_of_a_is_minus_m_inverse_c() {
    for arm in ARMS {
        let n = arm.dof;
        for (x, v) in states(arm) {
            let a = eval(Function::StateMatricesA, arm, &x, &v);
            let a22v: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| a[(n + i) * 2 * n + n + j] * v[j]).sum())
                .collect();
            let m_a22v = eval(Function::MassTimes, arm, &x, &a22v);
            let c_v = eval(Function::CoriolisTimes, arm, &x, &v);
            let m = DMatrix::from_row_slice(n, n, &eval(Function::MassMatrix, arm, &x, &v));
            let scale = c_v
                .iter()
                .fold(
                    m.amax() * a22v.iter().fold(0.0f64, |s, w| s.max(w.abs())),
                    |s, w| s.max(w.abs()),
                )
                .max(1.0);
            for i in 0..n {
                let err = (m_a22v[i] + c_v[i]).abs();
                assert!(
                    err <= 1e-11 * scale,
                    "{}: M·A₂₂v + Cv = {err:e} at {x:?}",
                    arm.name
                );
            }
        }
    }
}

/// The generated `weight_matrices` equals the hand-written densification of
/// the `Params` weight fields (`generated::arm::DenseWeight`) on every arm.
#[test]
fn weight_matrices_equal_the_params_weights() {
    for arm in ARMS {
        assert_eq!(
            (arm.weight_matrices)(),
            (arm.weights_default)(),
            "{}",
            arm.name
        );
    }
}

/// The slice-based view (`generated/src/function.rs`, written from
/// `riccati_core::emit::functions::FUNCTIONS`), the modules' emitted
/// functions and the JSON export that the CasADi scripts read all list the
/// same functions.
#[test]
fn the_function_list_the_view_and_the_export_agree() {
    use riccati_core::emit::functions::FUNCTIONS;
    let outputs: Vec<String> = FUNCTIONS
        .iter()
        .flat_map(|f| f.outputs.iter().map(|o| f.output_name(o)))
        .collect();
    let view: Vec<&str> = Function::ALL.iter().map(|f| f.name()).collect();
    assert_eq!(view, outputs);
    for f in Function::ALL {
        let def = FUNCTIONS
            .iter()
            .find(|d| f.name().split('.').next() == Some(d.name))
            .unwrap();
        assert_eq!(f.is_jacobian(), def.jacobian, "{}", f.name());
    }
    for file in model_files() {
        let mut m = load_model(&file);
        let fields = riccati_core::export::model_fields(&m, &file);
        let module = riccati_core::generate_model(&mut m).unwrap();
        let emitted: Vec<&str> = module.stats.iter().map(|(n, _)| n.as_str()).collect();
        let listed: Vec<&str> = FUNCTIONS
            .iter()
            .filter(|f| m.jacobians || !f.jacobian)
            .map(|f| f.name)
            .collect();
        assert_eq!(emitted, listed, "{file}");
        let line = fields
            .lines()
            .find(|l| l.starts_with("\"functions\": "))
            .unwrap();
        let exported: Vec<&str> = line
            .split("{\"name\": \"")
            .skip(1)
            .map(|s| s.split('"').next().unwrap())
            .collect();
        assert_eq!(exported, listed, "{file}");
    }
}

/// The signatures the docs list (written from the function list) are the
/// ones every committed module declares.
#[test]
fn the_documented_signatures_are_the_generated_ones() {
    use riccati_core::emit::functions::{signature, FUNCTIONS};
    let squeeze = |t: &str| -> String {
        t.chars()
            .filter(|c| !c.is_whitespace())
            .collect::<String>()
            .replace(",)", ")")
    };
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let docs = std::fs::read_to_string(root.join("docs/generated-api.md")).unwrap();
    for file in model_files() {
        let m = load_model(&file);
        let text =
            std::fs::read_to_string(root.join(format!("generated/src/{}.rs", m.name))).unwrap();
        // an argument a function does not read is written `_name`
        let code = squeeze(&text).replace("(_", "(").replace(",_", ",");
        for f in FUNCTIONS.iter().filter(|f| m.jacobians || !f.jacobian) {
            let sig = signature(f);
            assert!(docs.contains(&sig), "docs/generated-api.md lacks {sig}");
            let head = squeeze(sig.trim_end_matches(';'));
            assert!(code.contains(&format!("{head}{{")), "{}: {sig}", m.name);
        }
    }
}

/// Arms beside the committed ones for the recursion test: the conventions,
/// joint types and inertias the committed kinematics models leave out
/// (modified DH; a prismatic joint in DH and URDF frames; tilted axes and
/// rpy; full inertia tensors).
fn synthetic_kinematics_arms() -> Vec<String> {
    let full_inertia = |t: String| {
        (1..=5).fold(t, |t, i| {
            t.replace(
                &format!("inertia: [i{i}xx, 0, 0, i{i}yy, 0, i{i}zz]"),
                &format!("inertia: [i{i}xx, 0.001, -0.002, i{i}yy, 0.0015, i{i}zz]"),
            )
        })
    };
    let chain = xtask::bench::spatial_chain_model(5);
    let modified = full_inertia(chain.replace("dh_standard", "dh_modified"));
    let prismatic = full_inertia(chain.replace(
        "{ joint: revolute, dh: [a3,",
        "{ joint: prismatic, dh: [a3,",
    ));
    let urdf = "derive_riccati::arm! {
    name: urdf4,
    joints: [q1, q2, q3, q4],
    params: { g: 9.81, m: 1.5 },
    kinematics: {
        gravity: [0, -1, -g],
        convention: urdf,
        links: [
            { joint: revolute, xyz: [0, 0, 0.3], rpy: [0.1, 0, 0.2], axis: [0, 0, 1],
              mass: m, com: [0.01, 0.02, 0.1], inertia: [0.02, 0.001, 0, 0.025, 0.002, 0.015] },
            { joint: prismatic, xyz: [0.1, 0, 0.2], rpy: [0, pi/2, 0], axis: [0.6, 0, 0.8],
              mass: 1.2, com: [0, 0.05, 0.1], inertia: [0.01, 0, 0.001, 0.02, 0, 0.015] },
            { joint: revolute, xyz: [0, 0.2, 0.1], rpy: [0.3, -0.2, 0], axis: [0, 0.6, 0.8],
              mass: 0.8, com: [0.1, 0, 0], inertia: [0.005, 0, 0, 0.01, 0.0005, 0.008] },
            { joint: revolute, xyz: [0.15, 0, 0], rpy: [0, 0, pi/2], axis: [1, 0, 0],
              mass: 0.4, com: [0.02, 0.01, 0], inertia: [0.002, 0, 0, 0.003, 0, 0.002] },
        ],
    },
    q_weight: [1, 1, 1, 1, 1, 1, 1, 1],
    r_weight: [1, 1, 1, 1],
    jacobians: false,
}
"
    .to_string();
    assert!(modified.contains("dh_modified") && modified.contains("i3yy, 0.0015"));
    assert!(prismatic.contains("joint: prismatic"));
    vec![modified, prismatic, urdf]
}

/// The composite-rigid-body forms of M and C (`opt::recursive`) equal the
/// closed forms: M as derived link by link, C by the Christoffel sum of
/// that M ([`tests::Oracle`]), at random states and the parameter defaults,
/// on every committed model with a `kinematics` block and on
/// [`synthetic_kinematics_arms`].
#[test]
fn recursive_mass_and_coriolis_equal_the_closed_forms() {
    let mut models: Vec<(String, riccati_core::model::Model)> = model_files()
        .into_iter()
        .map(|f| {
            let m = load_model(&f);
            (f, m)
        })
        .collect();
    for text in synthetic_kinematics_arms() {
        let mut ms = riccati_core::models_from_file(&text)
            .unwrap_or_else(|e| panic!("{}", e.render("synthetic arm")));
        let m = ms.remove(0);
        models.push((m.name.clone(), m));
    }
    let mut checked = 0;
    for (file, mut model) in models {
        let Some(chain) = model.chain.clone() else {
            continue;
        };
        let n = model.dof();
        let oracle = tests::Oracle::new(&mut model);
        let (mut m, mut c) =
            riccati_core::opt::recursive::mass_and_coriolis(&mut model.ctx, &chain, &model.dq);
        // the joints' own terms, as opt adds them to either form
        for i in 0..n {
            m[i][i] = model.ctx.add2(m[i][i], model.armature[i]);
            c[i][i] = model.ctx.add2(c[i][i], model.damping[i]);
        }
        let outs: Vec<_> = m.iter().chain(&c).flatten().copied().collect();
        let ev = Evaluator::new(&model.ctx, &outs);
        let params: Vec<f64> = model.params.iter().map(|(_, v)| *v).collect();
        let mut rng = Rng::new(0x5eed ^ n as u64);
        for _ in 0..50 {
            let x: Vec<f64> = (0..2 * n).map(|_| rng.uniform(-3.0, 3.0)).collect();
            let (m0, c0, _) = oracle.mcg(&params, &x);
            let env: Vec<f64> = x.iter().chain(&params).copied().collect();
            let v = ev.eval(&env);
            let m1 = DMatrix::from_row_slice(n, n, &v[..n * n]);
            let c1 = DMatrix::from_row_slice(n, n, &v[n * n..]);
            let dm = (&m1 - &m0).amax() / m0.amax();
            let dc = (&c1 - &c0).amax() / c0.amax().max(m0.amax());
            assert!(
                dm <= 1e-12,
                "{file}: recursive M differs by {dm:e} at {x:?}"
            );
            assert!(
                dc <= 1e-12,
                "{file}: recursive C differs by {dc:e} at {x:?}"
            );
        }
        checked += 1;
    }
    assert!(
        checked >= 9,
        "only {checked} models have a kinematics block"
    );
}

/// The Jacobians differentiate whichever forms the optimiser chose; for a
/// kinematics arm those are (mostly) the recursive ones, which the
/// committed models with Jacobians do not use. The UR5 with
/// `jacobians: true`: ∂ẋ/∂x and ∂Ṡ/∂x against central differences of ẋ
/// and Ṡ, evaluated by the engine at random states.
#[test]
fn jacobians_through_the_recursive_forms_match_finite_differences() {
    use riccati_core::expr::Node;
    let text = std::fs::read_to_string(xtask::workspace_root().join("arm-models/src/ur5.rs"))
        .unwrap()
        .replace("jacobians: false", "jacobians: true");
    let (mut model, dy) = riccati_core::dynamics_from_file(&text).unwrap().remove(0);
    let shared = model
        .ctx
        .reachable(&dy.coriolis.iter().flatten().copied().collect::<Vec<_>>())
        .into_iter()
        .filter(|&id| matches!(model.ctx.node(id), Node::Share(_)))
        .count();
    assert!(shared > 0, "C of the UR5 is no longer the recursive form");
    let sys = riccati_core::system::System::build(&mut model, &dy);
    let n = sys.state;
    let flat = |m: &[Vec<riccati_core::expr::Id>]| m.iter().flatten().copied().collect::<Vec<_>>();
    let mut outs = sys.dynamics.clone();
    outs.extend(&sys.riccati);
    outs.extend(flat(&sys.dynamics_jacobian_x));
    outs.extend(flat(&sys.riccati_jacobian_x));
    let ev = Evaluator::new(&model.ctx, &outs);
    let sym = |id| model.ctx.as_sym(id).unwrap().index();
    let mut rng = Rng::new(0x0fd5);
    for _ in 0..20 {
        // every symbol (weights, S, u, x) random, the parameters at their defaults
        let mut env: Vec<f64> = (0..model.ctx.symbol_count())
            .map(|_| rng.uniform(0.5, 1.5))
            .collect();
        for (&p, (_, v)) in model.p.iter().zip(&model.params) {
            env[sym(p)] = *v;
        }
        for &x in &sys.x {
            env[sym(x)] = rng.uniform(-2.0, 2.0);
        }
        let v = ev.eval(&env);
        let (nd, nr) = (sys.dynamics.len(), sys.riccati.len());
        let f = |e: &[f64]| {
            let v = ev.eval(e);
            v[..nd + nr].to_vec()
        };
        let jd = &v[nd + nr..nd + nr + nd * n];
        let jr = &v[nd + nr + nd * n..];
        for (k, &xk) in sys.x.iter().enumerate() {
            let h = 1e-6;
            let (mut ep, mut em) = (env.clone(), env.clone());
            ep[sym(xk)] += h;
            em[sym(xk)] -= h;
            let (fp, fm) = (f(&ep), f(&em));
            let scale = v[..nd + nr].iter().fold(1.0f64, |m, x| m.max(x.abs()));
            for i in 0..nd + nr {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                let exact = if i < nd {
                    jd[i * n + k]
                } else {
                    jr[(i - nd) * n + k]
                };
                assert!(
                    (fd - exact).abs() <= 1e-7 * scale.max(exact.abs()),
                    "output {i}, d/dx{k}: exact {exact}, finite difference {fd}"
                );
            }
        }
    }
}
