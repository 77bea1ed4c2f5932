//! The Panda with a payload the model does not know (1 kg on the last link,
//! the other links 20 % heavier, in the plant only), tracking a moving
//! reference at 1 kHz: zero-order hold, the plant integrated by RK4 on the
//! generated `dynamics` (10 substeps a tick). Without the disturbance
//! observer the error settles at a few degrees; with the default observer
//! it must stay below 1e-3 rad over t ∈ [8, 10] s in every mode, and the
//! nominal case (no model error) must not get worse. Then `set_params`:
//! telling a running tracker about the payload.

// Index loops over small matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use generated::panda;
use riccati_runtime::{Mode, Options, Reference, Tracker};

riccati_runtime::arm!(Panda = generated::panda);

const HOME: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
const AMP: [f64; 7] = [0.4, 0.3, 0.4, 0.3, 0.5, 0.3, 0.5];
const OMEGA: [f64; 7] = [0.7, 0.9, 1.1, 0.6, 1.3, 0.8, 1.5];

fn reference(t: f64) -> Reference<7, 14> {
    let mut x = [0.0; 14];
    let mut qdd = [0.0; 7];
    for i in 0..7 {
        let ph = OMEGA[i] * t + 0.3 * i as f64;
        x[i] = HOME[i] + AMP[i] * ph.sin();
        x[7 + i] = AMP[i] * OMEGA[i] * ph.cos();
        qdd[i] = -AMP[i] * OMEGA[i] * OMEGA[i] * ph.sin();
    }
    Reference { x, qdd }
}

/// The plant of the test: every link mass +20 %, and 1 kg more on link 7.
pub fn heavier(p: panda::Params) -> panda::Params {
    panda::Params {
        m1: p.m1 * 1.2,
        m2: p.m2 * 1.2,
        m3: p.m3 * 1.2,
        m4: p.m4 * 1.2,
        m5: p.m5 * 1.2,
        m6: p.m6 * 1.2,
        m7: p.m7 * 1.2 + 1.0,
        ..p
    }
}

fn rk4(p: &panda::Params, x: &mut [f64; 14], u: &[f64; 7], h: f64) {
    let add = |x: &[f64; 14], k: &[f64; 14], c: f64| {
        let mut y = *x;
        for i in 0..14 {
            y[i] += c * k[i];
        }
        y
    };
    let k1 = panda::dynamics(p, x, u);
    let k2 = panda::dynamics(p, &add(x, &k1, h / 2.0), u);
    let k3 = panda::dynamics(p, &add(x, &k2, h / 2.0), u);
    let k4 = panda::dynamics(p, &add(x, &k3, h), u);
    for i in 0..14 {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// Max |q − q_d| over t ∈ [8, 10] s; `switch` hands the plant's parameters
/// to the tracker by `set_params` at that time.
pub fn run(mode: Mode, observer: Option<f64>, plant: panda::Params, switch: Option<f64>) -> f64 {
    run_with(mode, observer, panda::Params::default(), plant, switch)
}

/// [`run`] with the tracker's model `model`.
pub fn run_with(
    mode: Mode,
    observer: Option<f64>,
    model: panda::Params,
    plant: panda::Params,
    switch: Option<f64>,
) -> f64 {
    let dt = 1e-3;
    let mut x = [0.0; 14];
    let r0 = reference(0.0);
    for i in 0..7 {
        x[i] = r0.x[i] + 0.1;
    }
    let options = Options {
        mode,
        observer,
        ..Options::default()
    };
    let mut t = Tracker::new(Panda, model, &x, options).expect("tracker");
    let mut worst = 0.0f64;
    for k in 0..=10_000 {
        let time = k as f64 * dt;
        if switch.is_some_and(|s| (time - s).abs() < dt / 2.0) {
            t.set_params(plant).expect("set_params");
        }
        let r = reference(time);
        if time >= 8.0 {
            for i in 0..7 {
                worst = worst.max((x[i] - r.x[i]).abs());
            }
        }
        let step = t.step(&x, &r, dt).expect("step");
        assert!(step.degraded.is_none(), "degraded at t = {time}");
        for _ in 0..10 {
            rk4(&plant, &mut x, &step.u, dt / 10.0);
        }
    }
    worst
}

/// Measured (1 kHz): max error over [8, 10] s with the payload, without
/// the observer 6.9e-2 (discrete), 6.7e-2 (flow), 6.8e-2 (sdre) rad; with
/// the observer at 25 / 50 / 100 / 200 / 400 rad/s, 2.3e-3 / 1.2e-3 /
/// 6.7e-4 / 4.0e-4 / 2.7e-4 rad (each mode within 2 % of these). Nominal:
/// 7.94e-5 (discrete, flow) and 7.85e-5 (sdre) rad with or without it.
/// The default bandwidth, 100 rad/s, is the lowest of these that meets
/// 1e-3 with margin (a higher one differentiates sensor noise harder).
#[test]
fn the_default_observer_rejects_an_unknown_payload_in_every_mode() {
    let heavy = heavier(panda::Params::default());
    let observer = Options::<7>::default().observer;
    assert_eq!(observer, Some(riccati_runtime::DEFAULT_OBSERVER_BANDWIDTH));
    for mode in [Mode::Discrete, Mode::Flow, Mode::Sdre] {
        let e = run(mode, observer, heavy, None);
        assert!(e <= 1e-3, "{mode:?}: {e:e} rad with the payload");
        let nominal = run(mode, observer, panda::Params::default(), None);
        assert!(nominal <= 8e-5, "{mode:?}: nominal {nominal:e} rad");
    }
    // without it, the payload leaves a steady error of degrees
    let e = run(Mode::Discrete, None, heavy, None);
    assert!(e > 0.05, "{e:e}");
}

/// Measured: with the payload made known at t = 2 s and no observer, the
/// error over [8, 10] s is that of a tracker that knew it from the start
/// (1.06e-4 rad: the heavier arm's own sampling error).
#[test]
fn set_params_tells_a_running_tracker_about_the_payload() {
    let heavy = heavier(panda::Params::default());
    let e = run(Mode::Discrete, None, heavy, Some(2.0));
    let known = run_with(Mode::Discrete, None, heavy, heavy, None);
    assert!(e <= 1.01 * known && known < 2e-4, "{e:e} vs {known:e}");
    // and the tracker refuses invalid parameters without changing
    let model = panda::Params::default();
    let x = [0.0; 14];
    let mut t = Tracker::new(Panda, model, &x, Options::default()).unwrap();
    let mut r_weight = model.r_weight;
    r_weight[3] = -1.0;
    let bad = panda::Params { r_weight, ..model };
    assert!(t.set_params(bad).is_err());
    assert_eq!(t.params().r_weight, model.r_weight);
    assert!(t.set_params(heavy).is_ok());
    assert_eq!(t.params().m7, heavy.m7);
}
