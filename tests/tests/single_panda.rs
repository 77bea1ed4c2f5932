//! The Panda case of the payload test (riccati-runtime/tests/payload.rs)
//! in single precision: the f32 tracker over the `scalar: f32` Panda module
//! (no-std-check/src/single/panda.rs), the plant the same module with every
//! link 20 % heavier and 1 kg more on link 7, integrated in f32 by RK4 (10
//! substeps a tick), 10 s at 1 kHz along the same moving reference. It
//! must meet what the f64 tracker meets: no degraded tick, and with the
//! default observer a tracking error below 1e-3 rad over t ∈ [8, 10] s in
//! every mode. The measured errors are printed (measured: 6.7e-4 rad in
//! every mode, as the f64 tracker's; without the payload 1.1e-4 rad,
//! against the f64 tracker's 7.9e-5).

#![allow(clippy::needless_range_loop)]

use no_std_check::single::panda;
use riccati_runtime::{Mode, Options, Reference, Tracker};

riccati_runtime::arm!(Panda32 = no_std_check::single::panda);

const HOME: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
const AMP: [f64; 7] = [0.4, 0.3, 0.4, 0.3, 0.5, 0.3, 0.5];
const OMEGA: [f64; 7] = [0.7, 0.9, 1.1, 0.6, 1.3, 0.8, 1.5];

/// The reference of payload.rs, computed in f64 and rounded once.
fn reference(t: f64) -> Reference<7, 14, f32> {
    let mut x = [0.0; 14];
    let mut qdd = [0.0; 7];
    for i in 0..7 {
        let ph = OMEGA[i] * t + 0.3 * i as f64;
        x[i] = (HOME[i] + AMP[i] * ph.sin()) as f32;
        x[7 + i] = (AMP[i] * OMEGA[i] * ph.cos()) as f32;
        qdd[i] = (-AMP[i] * OMEGA[i] * OMEGA[i] * ph.sin()) as f32;
    }
    Reference { x, qdd }
}

fn rk4(p: &panda::Params, x: &mut [f32; 14], u: &[f32; 7], h: f32) {
    let add = |x: &[f32; 14], k: &[f32; 14], c: f32| {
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

fn run(mode: Mode, plant: panda::Params) -> f64 {
    let dt = 1e-3f32;
    let mut x = [0.0f32; 14];
    let r0 = reference(0.0);
    for i in 0..7 {
        x[i] = r0.x[i] + 0.1;
    }
    let options = Options {
        mode,
        ..Options::default()
    };
    let mut t = Tracker::new(Panda32, panda::Params::default(), &x, options).expect("tracker");
    let mut worst = 0.0f64;
    for k in 0..=10_000 {
        let time = k as f64 * 1e-3;
        let r = reference(time);
        if time >= 8.0 {
            for i in 0..7 {
                worst = worst.max(f64::from((x[i] - r.x[i]).abs()));
            }
        }
        let step = t
            .step(&x, &r, dt)
            .unwrap_or_else(|e| panic!("{mode:?} at t = {time}: {e}"));
        assert!(step.degraded.is_none(), "{mode:?}: degraded at t = {time}");
        for _ in 0..10 {
            rk4(&plant, &mut x, &step.u, dt / 10.0);
        }
    }
    worst
}

#[test]
fn the_f32_tracker_rejects_the_panda_payload_in_every_mode() {
    let p = panda::Params::default();
    let heavy = panda::Params {
        m1: p.m1 * 1.2,
        m2: p.m2 * 1.2,
        m3: p.m3 * 1.2,
        m4: p.m4 * 1.2,
        m5: p.m5 * 1.2,
        m6: p.m6 * 1.2,
        m7: p.m7 * 1.2 + 1.0,
        ..p
    };
    for mode in [Mode::Discrete, Mode::Flow, Mode::Sdre] {
        let e = run(mode, heavy);
        println!("{mode:?}: f32, max |q − q_d| over [8, 10] s with the payload: {e:.2e} rad");
        assert!(e <= 1e-3, "{mode:?}: {e:e} rad with the payload");
    }
}

/// A flow restart is reported only when its CARE solution is certified: at
/// this state (an independent audit's case) the f32 CARE solution is found
/// but not proven stabilizing, so every tick degrades and none may say it
/// restarted (each said so while the flag was set before the
/// certification); the 21st fails, as it did before the restart existed.
#[test]
fn an_uncertified_flow_restart_degrades_and_is_not_reported() {
    // the audit's state, printed in f32 (read as f64, rounded once)
    let x: [f32; 14] = [
        0.69995105,
        1.3893573,
        2.2709498,
        2.3709173,
        -2.3692865,
        2.0915508,
        -3.0123222,
        0.74445748,
        1.072094,
        -0.32561183,
        -0.82067394,
        -1.2513486,
        1.661958,
        1.1473426,
    ]
    .map(|v: f64| v as f32);
    let options = Options {
        mode: Mode::Flow,
        ..Options::default()
    };
    let mut t = Tracker::new(Panda32, panda::Params::default(), &[0.0; 14], options).unwrap();
    let held = Reference { x, qdd: [0.0; 7] };
    for tick in 0..20 {
        let step = t.step(&x, &held, 1e-3).unwrap();
        assert!(step.degraded.is_some(), "tick {tick}: {step:?}");
        assert!(!step.flow_restarted, "tick {tick}: {step:?}");
    }
    assert!(t.step(&x, &held, 1e-3).is_err());
}
