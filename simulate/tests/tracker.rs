//! The fixed-rate tracker in closed loop (zero-order hold, plant integrated
//! between ticks): asymptotic tracking with the feedforward, every arm at
//! 1 kHz, the discrete mode at 100 Hz, and the tracker's SDRE torque against
//! simulate's nalgebra SDRE controller.

// Index loops over small matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use generated::registry::ARMS;
use simulate::controllers::Controller;
use simulate::sampled::*;
use simulate::{Plant, Sdre, PAPER_X0};

fn run(model: &str, mode: &str, ff: bool, rate: f64, t_end: f64) -> simulate::Trajectory {
    let plant = Plant::by_name(model).unwrap();
    let x0: Vec<f64> = if model == "cylindrical" {
        PAPER_X0.to_vec()
    } else {
        vec![0.0; plant.state()]
    };
    let settings = TrackerSettings {
        mode: mode_by_name(mode),
        feedforward: Some(ff),
        torque_limit: None,
        observer: None,
        module_limits: false,
    };
    let mut c = tracker_by_name(model, &x0, &settings).unwrap();
    let s = SampledSettings {
        rate_hz: rate,
        t_end,
        ..Default::default()
    };
    if model == "cylindrical" {
        simulate_sampled(plant, c.as_mut(), &paper_reference_with_accel, &x0, &s)
    } else {
        simulate_sampled(
            plant,
            c.as_mut(),
            &default_reference_with_accel(plant.dof()),
            &x0,
            &s,
        )
    }
}

#[test]
fn every_registered_arm_has_a_tracker() {
    for a in ARMS {
        assert!(
            TRACKER_ARMS.contains(&a.name),
            "{} has no tracker in simulate::sampled",
            a.name
        );
    }
    assert_eq!(TRACKER_ARMS.len(), ARMS.len());
}

/// Measured (1 kHz, feedforward): 4.4e-5 rad max error on link 1 over
/// t ∈ [15, 20] s in each mode; without feedforward it stays at 0.05.
#[test]
fn cylindrical_tracks_asymptotically_at_1_khz_with_feedforward() {
    for mode in ["flow", "sdre", "discrete"] {
        let tr = run("cylindrical", mode, true, 1000.0, 20.0);
        assert!(tr.divergence.is_none(), "{mode}: {:?}", tr.divergence);
        let m = tr.metrics(15.0);
        for (i, e) in m.max_error.iter().enumerate() {
            assert!(
                *e < 1e-4,
                "{mode}: link {} max error {e:e} over [15, 20] s",
                i + 1
            );
        }
        // and the error has decayed: 100× below its value over [1, 2] s
        let early = tr.metrics(1.0).max_error[0];
        assert!(
            m.max_error[0] * 100.0 < early,
            "{mode}: {early:e} -> {:e}",
            m.max_error[0]
        );
    }
    let plateau = run("cylindrical", "discrete", false, 1000.0, 20.0).metrics(15.0);
    assert!(
        plateau.max_error[0] > 0.01,
        "without feedforward: {:?}",
        plateau.max_error
    );
}

#[test]
fn every_arm_tracks_at_1_khz_in_every_mode() {
    for a in ARMS {
        for mode in ["discrete", "flow", "sdre"] {
            // The Z1's wrist (7.6e-4 kg m², damping and friction 1 + 1/0.5
            // N m s/rad at rest) needs closed-loop poles beyond what a
            // continuous-time design held for 1 ms tolerates: `flow` and
            // `sdre` diverge at 1 kHz (|x| > 1e4 at t = 7 ms, measured)
            // and track at 10 kHz; `discrete`, which designs for the hold,
            // tracks at 1 kHz.
            let rate = if a.name == "z1" && mode != "discrete" {
                10_000.0
            } else {
                1000.0
            };
            let tr = run(a.name, mode, true, rate, 4.0);
            assert!(
                tr.divergence.is_none(),
                "{} {mode}: {:?}",
                a.name,
                tr.divergence
            );
            assert!(tr.x.iter().flatten().all(|v| v.is_finite()));
            let m = tr.metrics(2.0);
            // Measured (discrete): ≤ 1.1e-4 for every arm started at rest
            // (planar2 joint 1 the largest); the cylindrical arm starts
            // 0.5–1.25 away from the paper's reference and is still
            // converging (0.029), see the test above.
            let bound = if a.name == "cylindrical" { 0.05 } else { 1e-3 };
            for (i, e) in m.rms_error.iter().enumerate() {
                assert!(
                    *e < bound,
                    "{} {mode}: joint {} RMS error {e:e} over [2, 4] s",
                    a.name,
                    i + 1
                );
            }
        }
    }
}

#[test]
fn discrete_mode_is_stable_at_100_hz_and_the_continuous_modes_are_not() {
    for model in ["cylindrical", "panda"] {
        let t_end = if model == "panda" { 4.0 } else { 20.0 };
        let tr = run(model, "discrete", true, 100.0, t_end);
        assert!(tr.divergence.is_none(), "{model}: {:?}", tr.divergence);
        let m = tr.metrics(t_end / 2.0);
        assert!(
            m.max_error.iter().all(|e| *e < 0.01),
            "{model}: {:?}",
            m.max_error
        );
    }
    // the paper's arm under the continuous-time designs sampled at 100 Hz
    for mode in ["flow", "sdre"] {
        let tr = run("cylindrical", mode, true, 100.0, 20.0);
        assert!(tr.divergence.is_some(), "{mode} at 100 Hz did not diverge");
    }
}

#[test]
fn converged_sdre_torque_equals_simulates_sdre() {
    let plant = Plant::by_name("cylindrical").unwrap();
    let settings = TrackerSettings {
        mode: mode_by_name("sdre"),
        feedforward: Some(false),
        torque_limit: None,
        // the same state ticked again without the plant moving is, to an
        // observer, a disturbance: off here
        observer: Some(None),
        module_limits: false,
    };
    let mut c = tracker_by_name("cylindrical", &PAPER_X0, &settings).unwrap();
    let mut reference = Sdre::default();
    reference.initial_state(&plant, &PAPER_X0, 0.0).unwrap();
    let states = [
        [0.5, 2.25, 0.75, 0.0, 0.0, 0.0],
        [0.45, 2.2, 0.8, 0.1, -0.05, 0.02],
        [0.3, 1.9, 1.0, 0.6, -0.4, 0.3],
    ];
    for (k, x) in states.iter().enumerate() {
        let (xd, qdd) = paper_reference_with_accel(0.1 * k as f64);
        // several ticks at the same state: Newton–Kleinman settles
        let mut u = vec![];
        for _ in 0..3 {
            u = c.tick(x, &xd, &qdd, 1e-3).unwrap().0;
        }
        let want = reference.control(&plant, 0.0, x, &xd, &[]).unwrap();
        for i in 0..3 {
            let rel = (u[i] - want[i]).abs() / want[i].abs().max(1e-3);
            assert!(
                rel < 1e-6,
                "state {k}, joint {i}: {} vs {} ({rel:e})",
                u[i],
                want[i]
            );
        }
    }
}
