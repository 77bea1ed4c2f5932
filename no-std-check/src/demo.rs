//! The closed loop that the Cortex-M4F firmware (`firmware/`) runs and the
//! host test repeats: the tracker in one mode controls the cylindrical arm
//! (its `math: libm` f64 module) from the paper's x0 along its x_d(t) at
//! 1 kHz, the plant integrated by one classical Runge–Kutta step of the
//! generated `dynamics` per tick. The same code on both sides, so the two
//! runs are compared value for value.

use riccati_runtime::{Mode, Options, Reference, Tracker, TrackerError};

use crate::cylindrical as cyl;

riccati_runtime::arm!(
    /// The libm cylindrical arm.
    pub Cylindrical = crate::cylindrical
);

/// The tracker of the libm cylindrical arm.
pub type CylindricalTracker = Tracker<Cylindrical, 3, 6, 21>;

/// The paper's x0 (Section 5).
pub const X0: [f64; 6] = [0.5, 2.25, 0.75, 0.0, 0.0, 0.0];

/// The control period, s.
pub const DT: f64 = 1e-3;

/// The paper's x_d(t) and its q̈_d.
pub fn reference(t: f64) -> Reference<3, 6> {
    let (s, c) = (libm::sin(t), libm::cos(t));
    Reference {
        x: [s, 1.0 + c, 1.0 + s, c, -s, c],
        qdd: [-s, -c, -s],
    }
}

/// One RK4 step of the plant over `dt` with `u` held.
pub fn rk4(p: &cyl::Params, x: &[f64; 6], u: &[f64; 3], dt: f64) -> [f64; 6] {
    let at = |x: &[f64; 6], k: &[f64; 6], h: f64| -> [f64; 6] {
        core::array::from_fn(|i| x[i] + h * k[i])
    };
    let k1 = cyl::dynamics(p, x, u);
    let k2 = cyl::dynamics(p, &at(x, &k1, dt / 2.0), u);
    let k3 = cyl::dynamics(p, &at(x, &k2, dt / 2.0), u);
    let k4 = cyl::dynamics(p, &at(x, &k3, dt), u);
    core::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// The three modes, in a fixed order (the firmware's and the test's).
pub const MODES: [Mode; 3] = [Mode::Discrete, Mode::Sdre, Mode::Flow];

/// Runs `ticks` ticks in `mode`, calling `tick(k, x, u)` after each tick's
/// torque is computed and before the plant moves (`x` the state it was
/// computed from); returns the final state. `measure` wraps each tracker
/// step (the firmware counts its instructions there).
pub fn closed_loop(
    mode: Mode,
    ticks: usize,
    mut measure: impl FnMut(
        &mut dyn FnMut() -> Result<[f64; 3], TrackerError>,
    ) -> Result<[f64; 3], TrackerError>,
    mut tick: impl FnMut(usize, &[f64; 6], &[f64; 3]),
) -> Result<[f64; 6], TrackerError> {
    let p = cyl::Params::default();
    let options = Options {
        mode,
        ..Options::default()
    };
    let mut x = X0;
    let mut tracker = CylindricalTracker::new(Cylindrical, p, &x, options)?;
    for k in 0..ticks {
        let r = reference(k as f64 * DT);
        let u = measure(&mut || tracker.step(&x, &r, DT).map(|s| s.u))?;
        tick(k, &x, &u);
        x = rk4(&p, &x, &u, DT);
    }
    Ok(x)
}
