//! The f32 tracker (the runtime over `f32`, the `scalar: f32` cylindrical
//! module) against the f64 one on the paper's run: x0 = (0.5, 2.25, 0.75,
//! 0, 0, 0) along x_d(t) of Section 5, 2 s at 1 kHz, in every mode. Both
//! must run without an error or a degraded tick, and the f32 run must stay
//! within what a controller on a real arm needs: its joint trajectory
//! within 1e-4 rad (or m) of the f64 run's at every tick (far below any
//! arm's repeatability) and its torques within 1e-3 of the largest f64
//! torque.
//!
//! Then where single precision breaks down: the same run with the input
//! weight R (the paper's 2e-4) divided by 10², 10⁴, 10⁶ and 10⁸, which
//! raises R⁻¹ and with it the gains and the conditioning of every solve.
//! Both tables are in docs/verification.md ("Single precision"; the test
//! rewrites them with `UPDATE_DOCS=1` and fails when they are stale).

use no_std_check::demo::{self, Cylindrical, Cylindrical32, MODES};
use no_std_check::{cylindrical, single};
use riccati_runtime::Mode;

/// One comparison of the f32 and f64 runs.
struct Outcome {
    /// The f64 run's result: `Ok(degraded ticks)` or the error.
    f64_run: Result<usize, String>,
    /// The f32 run's, with the tick it stopped at on an error.
    f32_run: Result<usize, String>,
    /// max |q32 − q64| over the ticks both ran.
    dx: f64,
    /// max |u32 − u64| / max |u64| over them.
    du: f64,
}

fn compare(mode: Mode, r_scale: f64) -> Outcome {
    let mut p64 = cylindrical::Params::default();
    let mut p32 = single::cylindrical::Params::default();
    for i in 0..3 {
        p64.r_weight[i] *= r_scale;
        p32.r_weight[i] = (f64::from(p32.r_weight[i]) * r_scale) as f32;
    }
    let (mut xs, mut us) = (Vec::new(), Vec::new());
    let mut degraded = 0;
    let f64_run = demo::closed_loop_with(
        Cylindrical,
        p64,
        mode,
        2000,
        |s| s(),
        |_, x, st| {
            xs.push(*x);
            us.push(st.u);
            degraded += usize::from(st.degraded.is_some());
        },
    )
    .map(|_| degraded)
    .map_err(|e| e.to_string());
    let u_max = us.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let (mut dx, mut du, mut degraded32, mut ticks) = (0.0f64, 0.0f64, 0, 0);
    let f32_run = demo::closed_loop_with(
        Cylindrical32,
        p32,
        mode,
        2000,
        |s| s(),
        |k, x, st| {
            ticks = k + 1;
            if k < xs.len() {
                for i in 0..3 {
                    dx = dx.max((f64::from(x[i]) - xs[k][i]).abs());
                    du = du.max((f64::from(st.u[i]) - us[k][i]).abs() / u_max);
                }
            }
            degraded32 += usize::from(st.degraded.is_some());
        },
    )
    .map(|_| degraded32)
    .map_err(|e| format!("{e} at tick {ticks}"));
    Outcome {
        f64_run,
        f32_run,
        dx,
        du,
    }
}

fn cell(r: &Result<usize, String>) -> String {
    match r {
        Ok(0) => "ran, no degraded tick".into(),
        Ok(n) => format!("ran, {n} degraded ticks"),
        Err(e) => format!("stopped: {e}"),
    }
}

#[test]
fn the_f32_tracker_follows_the_f64_one() {
    let mut table = String::from(
        "| mode | max \\|q₃₂ − q₆₄\\| (rad, m) | max \\|u₃₂ − u₆₄\\| / max \\|u₆₄\\| | f32 run |\n|---|---|---|---|\n",
    );
    for mode in MODES {
        let o = compare(mode, 1.0);
        assert_eq!(o.f64_run, Ok(0), "{mode:?}: the f64 run");
        assert_eq!(o.f32_run, Ok(0), "{mode:?}: the f32 run");
        assert!(
            o.dx <= 1e-4,
            "{mode:?}: the f32 trajectory is {:e} from the f64 one",
            o.dx
        );
        assert!(
            o.du <= 1e-3,
            "{mode:?}: the f32 torques are {:e} (of max |u|) from the f64 ones",
            o.du
        );
        table.push_str(&format!(
            "| `{}` | {:.1e} | {:.1e} | {} |\n",
            mode.name(),
            o.dx,
            o.du,
            cell(&o.f32_run)
        ));
    }
    println!("{table}");
    tests::docs_block("verification.md", "f32-tracker-table", &table, true);
}

#[test]
fn where_single_precision_breaks_down() {
    let mut table = String::from(
        "| R | R⁻¹ | mode | f64 run | f32 run | max \\|q₃₂ − q₆₄\\| | max \\|u₃₂ − u₆₄\\| / max \\|u₆₄\\| |\n|---|---|---|---|---|---|---|\n",
    );
    for k in [0, 2, 4, 6, 8] {
        let scale = 10f64.powi(-k);
        for mode in MODES {
            let o = compare(mode, scale);
            let diff = if o.f64_run.is_ok() && o.f32_run.is_ok() {
                format!("{:.1e} | {:.1e}", o.dx, o.du)
            } else {
                "– | –".into()
            };
            table.push_str(&format!(
                "| {:.0e} | {:.0e} | `{}` | {} | {} | {diff} |\n",
                2e-4 * scale,
                1.0 / (2e-4 * scale),
                mode.name(),
                cell(&o.f64_run),
                cell(&o.f32_run),
            ));
        }
    }
    println!("{table}");
    tests::docs_block("verification.md", "f32-breakdown-table", &table, true);
}
