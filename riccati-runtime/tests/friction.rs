//! What modelling the joints' friction buys: the Unitree Z1, whose URDF
//! gives every joint viscous damping and Coulomb friction (1 N m s/rad and
//! 1 N m; 2 and 2 on the fourth joint), tracking a moving reference at
//! 1 kHz. The plant has that friction with a sharp sign (width 0.01 rad/s,
//! close to true Coulomb friction; RK4 at 50 substeps a tick, well inside
//! its stability limit for the stiffest joint). The tracker's model either
//! drops the joint terms (what an importer that ignores `<dynamics>` gives)
//! or has them as imported (the sign smoothed over the default 0.5 rad/s),
//! with and without the disturbance observer. Error: the largest |q − q_d|
//! over t ∈ [4, 5] s, of joints 1–5 and of joint 6 (the light wrist roll)
//! apart.

#![allow(clippy::needless_range_loop)]

use generated::z1;
use riccati_runtime::{Mode, Options, Reference, Tracker};

riccati_runtime::arm!(Z1 = generated::z1);

const HOME: [f64; 6] = [0.0, 1.0, -1.0, 0.0, 0.0, 0.0];
const AMP: [f64; 6] = [0.4, 0.3, 0.3, 0.3, 0.3, 0.3];
const OMEGA: [f64; 6] = [0.7, 0.9, 1.1, 0.6, 1.3, 0.8];

fn reference(t: f64) -> Reference<6, 12> {
    let mut x = [0.0; 12];
    let mut qdd = [0.0; 6];
    for i in 0..6 {
        let ph = OMEGA[i] * t + 0.3 * i as f64;
        x[i] = HOME[i] + AMP[i] * ph.sin();
        x[6 + i] = AMP[i] * OMEGA[i] * ph.cos();
        qdd[i] = -AMP[i] * OMEGA[i] * OMEGA[i] * ph.sin();
    }
    Reference { x, qdd }
}

fn rk4(p: &z1::Params, x: &mut [f64; 12], u: &[f64; 6], h: f64) {
    let add = |x: &[f64; 12], k: &[f64; 12], c: f64| {
        let mut y = *x;
        for i in 0..12 {
            y[i] += c * k[i];
        }
        y
    };
    let k1 = z1::dynamics(p, x, u);
    let k2 = z1::dynamics(p, &add(x, &k1, h / 2.0), u);
    let k3 = z1::dynamics(p, &add(x, &k2, h / 2.0), u);
    let k4 = z1::dynamics(p, &add(x, &k3, h), u);
    for i in 0..12 {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// The model without the URDF's joint terms.
fn frictionless(p: z1::Params) -> z1::Params {
    z1::Params {
        damping1: 0.0,
        damping2: 0.0,
        damping3: 0.0,
        damping4: 0.0,
        damping5: 0.0,
        damping6: 0.0,
        friction1: 0.0,
        friction2: 0.0,
        friction3: 0.0,
        friction4: 0.0,
        friction5: 0.0,
        friction6: 0.0,
        ..p
    }
}

/// (worst error of joints 1–5, worst of joint 6) over t ∈ [4, 5] s.
fn run(model: z1::Params, observer: Option<f64>) -> (f64, f64) {
    let plant = z1::Params {
        fw: 0.01,
        ..z1::Params::default()
    };
    let dt = 1e-3;
    let mut x = reference(0.0).x;
    let options = Options {
        mode: Mode::Discrete,
        observer,
        ..Options::default()
    };
    let mut t = Tracker::new(Z1, model, &x, options).expect("tracker");
    let (mut arm, mut wrist) = (0.0f64, 0.0f64);
    for k in 0..=5_000 {
        let time = k as f64 * dt;
        let r = reference(time);
        if time >= 4.0 {
            for i in 0..5 {
                arm = arm.max((x[i] - r.x[i]).abs());
            }
            wrist = wrist.max((x[5] - r.x[5]).abs());
        }
        let step = t.step(&x, &r, dt).expect("step");
        for _ in 0..50 {
            rk4(&plant, &mut x, &step.u, dt / 50.0);
        }
        assert!(
            x.iter().all(|v| v.is_finite()),
            "the plant diverged at t = {time}"
        );
    }
    (arm, wrist)
}

/// Measured (joints 1–5, joint 6), rad: joint terms dropped (0.029, 0.14),
/// modelled (0.014, 0.032); with the default observer, dropped (1.1e-3,
/// 1.1e-2), modelled (1.0e-3, 3.2e-3). The model alone halves the arm's
/// error and quarters the wrist's (its smoothed sign is not the plant's
/// sharp one); the observer alone does more, as it lags the friction's jump
/// at each reversal by its bandwidth only; together the wrist gains another
/// factor 3 over the observer alone, the other joints 10 %.
#[test]
fn modelled_friction_is_compensated() {
    let model = z1::Params::default();
    assert!(
        model.friction1 > 0.0 && model.damping1 > 0.0,
        "the Z1 import lost its <dynamics>"
    );
    let observer = Options::<6>::default().observer;
    let dropped = run(frictionless(model), None);
    let modelled = run(model, None);
    let dropped_obs = run(frictionless(model), observer);
    let modelled_obs = run(model, observer);
    eprintln!(
        "(joints 1-5, joint 6) joint terms dropped: ({:.2e}, {:.2e}); modelled: ({:.2e}, {:.2e}); with the observer: dropped ({:.2e}, {:.2e}), modelled ({:.2e}, {:.2e})",
        dropped.0, dropped.1, modelled.0, modelled.1, dropped_obs.0, dropped_obs.1, modelled_obs.0, modelled_obs.1
    );
    assert!(
        modelled.0 < dropped.0 / 1.5 && modelled.1 < dropped.1 / 3.0,
        "{modelled:?} vs {dropped:?}"
    );
    assert!(
        modelled_obs.0 <= dropped_obs.0 && modelled_obs.1 < dropped_obs.1 / 2.5,
        "{modelled_obs:?} vs {dropped_obs:?}"
    );
    assert!(
        modelled_obs.0 < 2e-3 && modelled_obs.1 < 5e-3,
        "{modelled_obs:?}"
    );
}
