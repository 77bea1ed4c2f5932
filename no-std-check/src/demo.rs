//! The closed loop that the Cortex-M4F firmware (`firmware/`) runs and the
//! host test repeats: the tracker in one mode controls the cylindrical arm
//! (its `math: libm` module, in f64 or in f32) from the paper's x0 along
//! its x_d(t) at 1 kHz, the plant integrated by one classical Runge–Kutta
//! step of the generated `dynamics` per tick, all in the module's scalar.
//! The same code on both sides, so the two runs are compared value for
//! value.

use riccati_runtime::{Arm, Mode, Options, Real, Reference, Step, Tracker, TrackerError};

riccati_runtime::arm!(
    /// The libm cylindrical arm, f64.
    pub Cylindrical = crate::cylindrical
);

riccati_runtime::arm!(
    /// The libm cylindrical arm, f32.
    pub Cylindrical32 = crate::single::cylindrical
);

/// An arm of the demo: the tracker's view and the plant.
pub trait Plant: Arm<3, 6, 21> + Copy {
    /// The module's default parameters.
    fn params() -> Self::Params;
    /// The module's `dynamics`.
    fn dynamics(p: &Self::Params, x: &[Self::Real; 6], u: &[Self::Real; 3]) -> [Self::Real; 6];
}

impl Plant for Cylindrical {
    fn params() -> Self::Params {
        crate::cylindrical::Params::default()
    }
    fn dynamics(p: &Self::Params, x: &[f64; 6], u: &[f64; 3]) -> [f64; 6] {
        crate::cylindrical::dynamics(p, x, u)
    }
}

impl Plant for Cylindrical32 {
    fn params() -> Self::Params {
        crate::single::cylindrical::Params::default()
    }
    fn dynamics(p: &Self::Params, x: &[f32; 6], u: &[f32; 3]) -> [f32; 6] {
        crate::single::cylindrical::dynamics(p, x, u)
    }
}

/// The paper's x0 (Section 5).
pub const X0: [f64; 6] = [0.5, 2.25, 0.75, 0.0, 0.0, 0.0];

/// The control period, s.
pub const DT: f64 = 1e-3;

/// The paper's x_d(t) and its q̈_d (computed in f64, rounded once).
pub fn reference<T: Real>(t: f64) -> Reference<3, 6, T> {
    let (s, c) = (libm::sin(t), libm::cos(t));
    let x = [s, 1.0 + c, 1.0 + s, c, -s, c];
    let qdd = [-s, -c, -s];
    Reference {
        x: x.map(T::of),
        qdd: qdd.map(T::of),
    }
}

/// One RK4 step of the plant over `dt` with `u` held.
pub fn rk4<A: Plant>(
    p: &A::Params,
    x: &[A::Real; 6],
    u: &[A::Real; 3],
    dt: A::Real,
) -> [A::Real; 6] {
    let at = |x: &[A::Real; 6], k: &[A::Real; 6], h: A::Real| -> [A::Real; 6] {
        core::array::from_fn(|i| x[i] + h * k[i])
    };
    let half = <A::Real as Real>::of(0.5) * dt;
    let two = <A::Real as Real>::of(2.0);
    let k1 = A::dynamics(p, x, u);
    let k2 = A::dynamics(p, &at(x, &k1, half), u);
    let k3 = A::dynamics(p, &at(x, &k2, half), u);
    let k4 = A::dynamics(p, &at(x, &k3, dt), u);
    let sixth = dt / <A::Real as Real>::of(6.0);
    core::array::from_fn(|i| x[i] + sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i]))
}

/// The three modes, in a fixed order (the firmware's and the test's).
pub const MODES: [Mode; 3] = [Mode::Discrete, Mode::Sdre, Mode::Flow];

/// One tracker step, to be timed by the caller.
pub type StepFn<'a, T> = dyn FnMut() -> Result<Step<3, T>, TrackerError> + 'a;

/// Runs `ticks` ticks of arm `arm` in `mode`, calling `tick(k, x, step)`
/// after each tick's torque `step.u` is computed and before the plant
/// moves (`x` the state it was computed from); returns the final state. `measure`
/// wraps each tracker step (the firmware counts its instructions there).
pub fn closed_loop<A: Plant>(
    arm: A,
    mode: Mode,
    ticks: usize,
    measure: impl FnMut(&mut StepFn<'_, A::Real>) -> Result<Step<3, A::Real>, TrackerError>,
    tick: impl FnMut(usize, &[A::Real; 6], &Step<3, A::Real>),
) -> Result<[A::Real; 6], TrackerError> {
    closed_loop_with(arm, A::params(), mode, ticks, measure, tick)
}

/// [`closed_loop`] with the parameters `p` (weights included) for the
/// tracker and the plant.
pub fn closed_loop_with<A: Plant>(
    arm: A,
    p: A::Params,
    mode: Mode,
    ticks: usize,
    mut measure: impl FnMut(&mut StepFn<'_, A::Real>) -> Result<Step<3, A::Real>, TrackerError>,
    mut tick: impl FnMut(usize, &[A::Real; 6], &Step<3, A::Real>),
) -> Result<[A::Real; 6], TrackerError> {
    let options = Options {
        mode,
        ..Options::default()
    };
    let mut x = X0.map(<A::Real as Real>::of);
    let dt = <A::Real as Real>::of(DT);
    let mut tracker: Tracker<A, 3, 6, 21> = Tracker::new(arm, p, &x, options)?;
    for k in 0..ticks {
        let r = reference(k as f64 * DT);
        let step = measure(&mut || tracker.step(&x, &r, dt))?;
        tick(k, &x, &step);
        x = rk4::<A>(&p, &x, &step.u, dt);
    }
    Ok(x)
}

/// The generated modules evaluated at one sample state: what the firmware
/// prints beside its closed loops and the host test computes again.
pub struct ModuleValues {
    /// f64 cylindrical `riccati_rhs`.
    pub cylindrical_rhs: [f64; 21],
    /// f32 cylindrical `riccati_rhs` at the same state, rounded.
    pub cylindrical_rhs_f32: [f32; 21],
    /// f32 cylindrical `control`.
    pub cylindrical_control_f32: [f32; 3],
    /// f64 planar `dynamics`.
    pub planar2_dynamics: [f64; 4],
    /// f32 planar `dynamics`.
    pub planar2_dynamics_f32: [f32; 4],
}

/// [`ModuleValues`] at the fixed sample state (opaque to the optimizer, so
/// that a firmware computes them on the target rather than at compile
/// time).
pub fn module_values() -> ModuleValues {
    let x = core::hint::black_box([0.3f64, 1.9, 0.6, 0.2, -0.4, 0.1]);
    let s: [f64; 21] = core::hint::black_box(core::array::from_fn(|i| 1.0 + 0.05 * i as f64));
    let x32 = x.map(|v| v as f32);
    let s32 = s.map(|v| v as f32);
    let xr = core::hint::black_box([0.0f32, 2.0, 1.0, 0.0, 0.0, 0.0]);
    let (q2, u2) = core::hint::black_box(([0.4f64, -0.7, 0.1, 0.3], [1.0f64, -0.5]));
    let p = crate::cylindrical::Params::default();
    let p32 = crate::single::cylindrical::Params::default();
    ModuleValues {
        cylindrical_rhs: crate::cylindrical::riccati_rhs(&p, &x, &s),
        cylindrical_rhs_f32: crate::single::cylindrical::riccati_rhs(&p32, &x32, &s32),
        cylindrical_control_f32: crate::single::cylindrical::control(&p32, &x32, &xr, &s32),
        planar2_dynamics: crate::planar2::dynamics(&crate::planar2::Params::default(), &q2, &u2),
        planar2_dynamics_f32: crate::single::planar2::dynamics(
            &crate::single::planar2::Params::default(),
            &q2.map(|v| v as f32),
            &u2.map(|v| v as f32),
        ),
    }
}
