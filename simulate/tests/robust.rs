//! Model error on the cylindrical arm (`simulate::robust`): the measured
//! facts the reproduction report's verdict rests on, and the sweep binary.

// Index loops over small matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use std::process::Command;

use simulate::robust::*;

/// Measured (20 s, 1 kHz, paper x0): tail error nominal — tracker 4.4e-5,
/// matched computed torque 1.1e-4, PID 0.34; with masses +20 % and 0.2 kg
/// at the tip — tracker with observer 3.5e-4, without 4.4e-2, matched
/// computed torque 4.0e-2, slowest-pole computed torque 8.1, PID 0.43.
#[test]
fn the_observer_not_the_optimal_gain_is_what_rejects_model_error() {
    let rows = comparison().unwrap();
    let get = |e: ModelError, l: Law| rows.iter().find(|r| r.0 == e && r.1 == l).unwrap().2;
    let err = ModelError::REPORT;
    let obs = get(err, Law::Tracker(true)).tail_error;
    let no_obs = get(err, Law::Tracker(false)).tail_error;
    let ct = get(err, Law::ComputedTorque).tail_error;
    assert!(obs < 1e-3, "{obs:e}");
    assert!(no_obs > 1e-2 && ct > 1e-2, "{no_obs:e} {ct:e}");
    // matched computed torque and the tracker without observer are alike
    assert!((no_obs / ct - 1.0).abs() < 0.3, "{no_obs:e} vs {ct:e}");
    // nominal: both converge, the tracker lower
    let n_tr = get(ModelError::NONE, Law::Tracker(true)).tail_error;
    let n_ct = get(ModelError::NONE, Law::ComputedTorque).tail_error;
    assert!(n_tr < n_ct && n_ct < 1e-3, "{n_tr:e} {n_ct:e}");
    // the observer changes nothing on the nominal model
    let n_tr0 = get(ModelError::NONE, Law::Tracker(false)).tail_error;
    assert!((n_tr / n_tr0 - 1.0).abs() < 1e-3, "{n_tr:e} {n_tr0:e}");
    assert!(rows.iter().all(|r| r.2.diverged.is_none()));
}

#[test]
fn computed_torque_matched_gains_give_the_trackers_linearized_loop() {
    // at x0, M(q0)·Kp and M(q0)·Kd are the tracker's K_q, K_q̇
    let x0 = simulate::PAPER_X0;
    let (kp, kd) = ct_gains(Law::ComputedTorque, &x0).unwrap();
    let p = generated::cylindrical::Params::default();
    let m = generated::cylindrical::mass_matrix(&p, &[x0[0], x0[1], x0[2]]);
    let t = riccati_runtime::Tracker::new(
        simulate::robust::Cyl,
        p,
        &x0,
        riccati_runtime::Options {
            mode: riccati_runtime::Mode::Sdre,
            ..Default::default()
        },
    )
    .unwrap();
    let k = t.gain();
    for i in 0..3 {
        for j in 0..3 {
            let mkp: f64 = (0..3).map(|l| m[i][l] * kp[l][j]).sum();
            let mkd: f64 = (0..3).map(|l| m[i][l] * kd[l][j]).sum();
            assert!((mkp - k[i][j]).abs() < 1e-9 * k[i][j].abs().max(1.0));
            assert!((mkd - k[i][3 + j]).abs() < 1e-9 * k[i][3 + j].abs().max(1.0));
        }
    }
}

#[test]
fn the_sweep_reports_every_controller_and_refuses_bad_arguments() {
    let dir = std::env::temp_dir().join(format!("sweep-test-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_sweep"))
        .args(["--cases", "4", "--t-end", "2", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    // each row against the cases run here one by one: the fraction that
    // converges and the worst tail error
    let cases = simulate::robust::sweep_cases(4, 0x5eed);
    for law in simulate::robust::SWEEP_LAWS {
        let tails: Vec<f64> = cases
            .iter()
            .map(|c| {
                simulate::robust::run(law, c.error, &simulate::robust::sweep_x0(c), 2.0, 1000.0)
                    .map_or(f64::INFINITY, |o| o.tail_error)
            })
            .collect();
        let worst = tails.iter().copied().fold(0.0, f64::max);
        let converged = tails
            .iter()
            .filter(|&&e| e < simulate::robust::CONVERGED)
            .count();
        let row = format!(
            "| {} | {:.1} % | {worst:.2e} |",
            law.name(),
            100.0 * converged as f64 / 4.0
        );
        assert!(md.contains(&row), "{row}\n{md}");
    }
    for plot in ["sweep.svg", "sweep.png"] {
        let len = std::fs::metadata(dir.join(plot)).map_or(0, |m| m.len());
        assert!(len > 1000, "{plot}: {len} bytes");
    }
    let bad_dir = dir.join("bad");
    for args in [&["--cases", "0"][..], &["--t-end", "nan"], &["--bogus"]] {
        let o = Command::new(env!("CARGO_BIN_EXE_sweep"))
            .args(args)
            .arg("--out")
            .arg(&bad_dir)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(!bad_dir.exists(), "{args:?} wrote something");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
