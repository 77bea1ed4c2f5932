//! The simulation library on the paper's case: the integrator against an
//! analytic solution, tracking thresholds (from a measured run, with margin),
//! divergence detection, determinism and tolerance independence.

use diffsol::{NalgebraLU, OdeBuilder, OdeSolverMethod};
use simulate::controllers::by_name;
use simulate::{paper_reference, simulate, Metrics, Plant, Settings, PAPER_X0};

type M = diffsol::NalgebraMat<f64>;

/// The integrator, configured as the simulation configures it, on the scalar
/// Riccati equation ẏ = k(1 − y²), y(0) = 0, whose solution is tanh(k t); k = 200 is stiff.
#[test]
fn integrator_matches_a_closed_form_riccati_solution() {
    let k = 200.0;
    for stiff in [true, false] {
        let problem = OdeBuilder::<M>::new()
            .rtol(1e-9)
            .atol([1e-9])
            .rhs_implicit(
                move |y, _p, _t, out| out[0] = k * (1.0 - y[0] * y[0]),
                move |y, _p, _t, v, out| out[0] = -2.0 * k * y[0] * v[0],
            )
            .init(|_p, _t, y| y[0] = 0.0, 1)
            .build()
            .unwrap();
        let mut worst = 0.0f64;
        let mut check = |t: f64, y: f64| worst = worst.max((y - (k * t).tanh()).abs());
        if stiff {
            let mut s = problem.bdf::<NalgebraLU<f64>>().unwrap();
            while s.state().t < 0.05 {
                s.step().unwrap();
                check(s.state().t, s.state().y[0]);
            }
        } else {
            let mut s = problem.tsit45().unwrap();
            while s.state().t < 0.05 {
                s.step().unwrap();
                check(s.state().t, s.state().y[0]);
            }
        }
        assert!(worst < 1e-6, "stiff = {stiff}: max error {worst:e}");
    }
}

fn run(name: &str, settings: &Settings) -> (Metrics, simulate::Trajectory) {
    let plant = Plant::by_name("cylindrical").unwrap();
    let mut c = by_name(name, None).unwrap();
    let tr = simulate(
        plant,
        c.as_mut(),
        &paper_reference,
        &PAPER_X0,
        settings,
        |_| {},
    );
    (tr.metrics(5.0), tr)
}

/// Thresholds: 1.5 × the RMS errors of a measured run (rtol 1e-7):
/// flow/sdre 0.0291 / 0.0268 / 0.0025, pid 0.1280 / 0.0799 / 0.0652.
#[test]
fn flow_sdre_and_pid_track_the_paper_reference() {
    let s = Settings::default();
    for (name, measured) in [
        ("flow", [0.0291, 0.0268, 0.0025]),
        ("sdre", [0.0289, 0.0268, 0.0025]),
        ("pid", [0.1280, 0.0799, 0.0652]),
    ] {
        let (m, tr) = run(name, &s);
        assert!(tr.divergence.is_none(), "{name}: {:?}", tr.divergence);
        assert_eq!(tr.t.len(), 2001, "{name}: samples");
        for (i, (&got, &want)) in m.rms_error.iter().zip(&measured).enumerate() {
            assert!(got <= 1.5 * want, "{name} link {}: RMS {got}", i + 1);
            assert!(got >= want / 1.5, "{name} link {}: RMS {got}", i + 1);
        }
    }
}

#[test]
fn the_divergence_detector_fires_on_the_paper_scheme_and_not_on_a_stable_one() {
    let s = Settings::default();
    let (_, paper) = run("paper-identity", &s);
    let (t, why) = paper
        .divergence
        .clone()
        .expect("the forward Riccati equation from S0 = I blows up");
    assert!(t < 1e-3, "{t}");
    assert!(why.contains("exceeds"), "{why}");
    assert!(paper.x.iter().flatten().all(|v| v.is_finite()));
    assert!(paper.u.iter().flatten().all(|v| v.is_finite()));
    let (_, paper_care) = run("paper", &s);
    let (t, _) = paper_care.divergence.expect("also from the stabilizing S0");
    assert!(t > 0.01 && t < 1.0, "{t}");
    assert!(
        paper_care.t.iter().all(|&tk| tk <= t + 1e-9),
        "nothing recorded after divergence"
    );
    let (_, flow) = run("flow", &s);
    assert!(flow.divergence.is_none());
    // S(t) of the flow stays positive definite.
    assert!(flow.s_eig.iter().all(|e| e.0 > 0.0));
}

#[test]
fn runs_are_deterministic() {
    let s = Settings::default();
    for name in ["flow", "pid"] {
        let (a, _) = run(name, &s);
        let (b, _) = run(name, &s);
        for (x, y) in [
            (&a.rms_error, &b.rms_error),
            (&a.max_u, &b.max_u),
            (&a.energy, &b.energy),
        ] {
            for (p, q) in x.iter().zip(y.iter()) {
                assert!(
                    (p - q).abs() <= 1e-6 * (1.0 + q.abs()),
                    "{name}: {p} vs {q}"
                );
            }
        }
    }
}

#[test]
fn halving_the_tolerance_changes_the_metrics_by_less_than_one_percent() {
    let s1 = Settings::default();
    let s2 = Settings {
        rtol: s1.rtol / 2.0,
        ..s1.clone()
    };
    for name in ["flow", "pid", "sdre"] {
        let (a, _) = run(name, &s1);
        let (b, _) = run(name, &s2);
        for (what, x, y) in [
            ("rms", &a.rms_error, &b.rms_error),
            ("max error", &a.max_error, &b.max_error),
            ("max u", &a.max_u, &b.max_u),
            ("energy", &a.energy, &b.energy),
        ] {
            for (p, q) in x.iter().zip(y.iter()) {
                assert!((p - q).abs() <= 0.01 * q.abs(), "{name} {what}: {p} vs {q}");
            }
        }
    }
}

#[test]
fn figures_are_written_without_nan() {
    let s = Settings::default();
    let runs: Vec<_> = ["paper", "flow"].iter().map(|n| run(n, &s).1).collect();
    let dir = std::env::temp_dir().join(format!("simulate-figs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    simulate::report::register_font().unwrap();
    let figs =
        simulate::report::figures(&runs, &dir, 20.0, &["q1".into(), "q2".into(), "q3".into()])
            .unwrap();
    assert_eq!(figs.len(), 10);
    for (stem, _) in figs {
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(!svg.contains("NaN"), "{stem}");
        assert!(
            std::fs::metadata(dir.join(format!("{stem}.png")))
                .unwrap()
                .len()
                > 1000
        );
    }
}

/// Every generated arm: its default Q and R make the SDRE controller track
/// the default smooth reference of `cargo xtask simulate` (½ sin(t + i)) from
/// rest at q = 0, without divergence. Threshold: RMS tracking error over
/// t ∈ [2, 4] s below 0.05 rad (or m) on every joint of the arms without
/// joint damping; the measured values are printed (`--nocapture`). The
/// law is eq. 33, which has no velocity feedforward, so on an arm whose
/// joints have viscous damping and friction (the Z1, from its URDF) it
/// leaves the error that their torque at q̇_d needs. And the Z1's imported
/// R, which aims its light wrist's position gain at the damping, makes that
/// closed loop stiff: the explicit Tsit5 that integrates an arm without
/// Jacobian functions stops at its 5000-step limit (measured: at t = 2.2 s),
/// which the simulator reports as a step-limit stop, not a divergence. For
/// those arms only the absence of divergence is asserted; the fixed-rate
/// tracker, whose feedforward includes the joint terms, is held to its
/// bound on every arm in tests/tracker.rs.
#[test]
fn sdre_tracks_a_smooth_reference_on_every_arm() {
    let settings = Settings {
        t_end: 4.0,
        ..Settings::default()
    };
    for arm in generated::registry::ARMS {
        if arm.name == "cylindrical" {
            continue; // the paper's case, above
        }
        let plant = Plant::by_name(arm.name).unwrap();
        let n = arm.dof;
        let mut c = by_name("sdre", None).unwrap();
        let reference = simulate::default_reference(n);
        let tr = simulate(
            plant,
            c.as_mut(),
            &reference,
            &vec![0.0; 2 * n],
            &settings,
            |_| {},
        );
        let damped = {
            let model = riccati_core::models_from_file(
                &std::fs::read_to_string(
                    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                        .join(format!("../arm-models/src/{}.rs", arm.name)),
                )
                .unwrap(),
            )
            .unwrap()
            .remove(0);
            model.damping.iter().any(|&d| !model.ctx.is_zero(d))
                || model.friction.iter().any(|&(f, _)| !model.ctx.is_zero(f))
        };
        match &tr.divergence {
            None => {}
            Some((_, why)) if damped && why.starts_with(simulate::STEP_LIMIT) => {
                println!("{}: {why}", arm.name);
                continue;
            }
            Some(d) => panic!("{}: {d:?}", arm.name),
        }
        let m = tr.metrics(2.0);
        println!(
            "{}: RMS {:?}, max |u| {:?}",
            arm.name,
            m.rms_error
                .iter()
                .map(|v| format!("{v:.4}"))
                .collect::<Vec<_>>(),
            m.max_u
                .iter()
                .map(|v| format!("{v:.1}"))
                .collect::<Vec<_>>()
        );
        if damped {
            continue;
        }
        for (i, e) in m.rms_error.iter().enumerate() {
            assert!(*e < 0.05, "{} joint {}: RMS {e}", arm.name, i + 1);
        }
    }
}
