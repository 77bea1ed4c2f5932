//! The f32 tracker (the runtime over `f32`, the `scalar: f32` cylindrical
//! module) against the f64 one on the paper's run: x0 = (0.5, 2.25, 0.75,
//! 0, 0, 0) along x_d(t) of Section 5, 2 s at 1 kHz, in every mode. Both
//! must run without an error or a degraded tick, and the f32 run must stay
//! within what a controller on a real arm needs: its joint trajectory
//! within 1e-4 rad (or m) of the f64 run's at every tick (far below any
//! arm's repeatability) and its torques within 1e-3 of the largest f64
//! torque. The measured differences are printed (and reported in
//! docs/verification.md).

use no_std_check::demo::{self, Cylindrical, Cylindrical32, MODES};

#[test]
fn the_f32_tracker_follows_the_f64_one() {
    for mode in MODES {
        let (mut xs, mut us) = (Vec::new(), Vec::new());
        let mut degraded = 0;
        demo::closed_loop(
            Cylindrical,
            mode,
            2000,
            |s| s(),
            |_, x, st| {
                xs.push(*x);
                us.push(st.u);
                degraded += usize::from(st.degraded.is_some());
            },
        )
        .unwrap_or_else(|e| panic!("{mode:?}, f64: {e}"));
        let u_max = us.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let (mut dx, mut du, mut degraded32) = (0.0f64, 0.0f64, 0);
        demo::closed_loop(
            Cylindrical32,
            mode,
            2000,
            |s| s(),
            |k, x, st| {
                for i in 0..3 {
                    dx = dx.max((f64::from(x[i]) - xs[k][i]).abs());
                    du = du.max((f64::from(st.u[i]) - us[k][i]).abs() / u_max);
                }
                degraded32 += usize::from(st.degraded.is_some());
            },
        )
        .unwrap_or_else(|e| panic!("{mode:?}, f32: {e}"));
        println!("{mode:?}: max |q32 − q64| = {dx:.1e}, max |u32 − u64| / max |u64| = {du:.1e}, degraded ticks f64 {degraded}, f32 {degraded32}");
        assert_eq!((degraded, degraded32), (0, 0), "{mode:?}: degraded ticks");
        assert!(
            dx <= 1e-4,
            "{mode:?}: the f32 trajectory is {dx:e} from the f64 one"
        );
        assert!(
            du <= 1e-3,
            "{mode:?}: the f32 torques are {du:e} (of max |u|) from the f64 ones"
        );
    }
}
