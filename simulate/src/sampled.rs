//! Sampled-data closed loop: a controller runs once per tick at a fixed
//! rate and its torque is held (zero-order hold) while the plant is
//! integrated between ticks by the adaptive Tsit5(4) solver (diffsol). The
//! controllers are the fixed-rate [`riccati_runtime::Tracker`] of every
//! generated arm ([`tracker_by_name`]), behind the object-safe
//! [`TickController`].

use std::cell::RefCell;
use std::time::Instant;

use diffsol::{OdeBuilder, OdeSolverMethod, OdeSolverStopReason};
use generated::arm::Function;
use riccati_runtime::{Arm, Mode, Options, Reference, Tracker};

use crate::{bounds, Plant, Trajectory, U_BOUND};

type Mat = diffsol::NalgebraMat<f64>;

/// Most plant-solver steps between two ticks.
pub const MAX_STEPS_PER_TICK: usize = 10_000;

/// A controller called once per tick.
pub trait TickController {
    /// Name for reports.
    fn name(&self) -> String;
    /// u for the next `dt` seconds, and whether it saturated.
    fn tick(
        &mut self,
        x: &[f64],
        xd: &[f64],
        qdd: &[f64],
        dt: f64,
    ) -> Result<(Vec<f64>, bool), String>;
    /// The Riccati matrix in use, packed.
    fn riccati(&self) -> Vec<f64>;
}

/// A reference with its acceleration: t ↦ (x_d, q̈_d).
pub type ReferenceWithAccel = dyn Fn(f64) -> (Vec<f64>, Vec<f64>);

/// A reference x_d(t) with q̈_d(t) from central differences of its
/// velocity half (step 1e-4 s: error ≈ 1e-9 |q⁽⁴⁾|), for references given
/// only as x_d(t).
pub fn with_accel(
    reference: impl Fn(f64) -> Vec<f64> + 'static,
    dof: usize,
) -> Box<ReferenceWithAccel> {
    Box::new(move |t| {
        let h = 1e-4;
        let (a, b) = (reference(t + h), reference(t - h));
        let qdd = (0..dof)
            .map(|i| (a[dof + i] - b[dof + i]) / (2.0 * h))
            .collect();
        (reference(t), qdd)
    })
}

/// The paper's x_d(t) (see [`crate::paper_reference`]) with its exact q̈_d = (−sin t, −cos t, −sin t).
pub fn paper_reference_with_accel(t: f64) -> (Vec<f64>, Vec<f64>) {
    (
        crate::paper_reference(t),
        vec![-t.sin(), -t.cos(), -t.sin()],
    )
}

/// [`crate::default_reference`] with its exact q̈_d,i = −½ sin(t + i).
pub fn default_reference_with_accel(dof: usize) -> impl Fn(f64) -> (Vec<f64>, Vec<f64>) {
    let r = crate::default_reference(dof);
    move |t| {
        (
            r(t),
            (0..dof).map(|i| -0.5 * (t + i as f64).sin()).collect(),
        )
    }
}

/// A sampled-data run.
#[derive(Clone, Debug)]
pub struct SampledSettings {
    /// end time (s)
    pub t_end: f64,
    /// ticks per second
    pub rate_hz: f64,
    /// spacing of the recorded samples (a multiple of the tick is used)
    pub dt_out: f64,
    /// relative (and absolute) tolerance of the plant integration
    pub rtol: f64,
}

impl Default for SampledSettings {
    fn default() -> Self {
        SampledSettings {
            t_end: 20.0,
            rate_hz: 1000.0,
            dt_out: 0.01,
            rtol: 1e-9,
        }
    }
}

/// One tick's torque, or why there is none (the controller failed, or the
/// torque is not finite or beyond `U_BOUND`).
fn torque(
    ctl: &mut dyn TickController,
    (x, xd, qdd): (&[f64], &[f64], &[f64]),
    dt: f64,
) -> Result<Vec<f64>, String> {
    let (u, _) = ctl
        .tick(x, xd, qdd, dt)
        .map_err(|e| format!("controller failed: {e}"))?;
    match u.iter().find(|v| !v.is_finite() || v.abs() > U_BOUND) {
        Some(v) => Err(format!("|u| = {v:e} exceeds {U_BOUND:e}")),
        None => Ok(u),
    }
}

/// Runs `ctl` at `settings.rate_hz` on `plant` from `x0`. The trajectory is
/// recorded at ticks (every k-th, k = the ticks per `dt_out`), with u the
/// torque held from that tick; it ends at `t_end` or at the first tick where
/// the state, the torque or the controller fails, which is reported as the
/// divergence with its time.
pub fn simulate_sampled(
    plant: Plant,
    ctl: &mut dyn TickController,
    reference: &ReferenceWithAccel,
    x0: &[f64],
    settings: &SampledSettings,
) -> Trajectory {
    let start = Instant::now();
    let ns = plant.state();
    let dt = 1.0 / settings.rate_hz;
    let n_ticks = (settings.t_end * settings.rate_hz).round() as usize;
    let every = ((settings.dt_out * settings.rate_hz).round() as usize).max(1);
    let mut traj = Trajectory::empty(ctl.name());
    let held = RefCell::new(vec![0.0; plant.dof()]);
    let problem = OdeBuilder::<Mat>::new()
        .rtol(settings.rtol)
        .atol(vec![settings.rtol; ns])
        .rhs(|y, _p, _t, out| {
            let yv: Vec<f64> = (0..ns).map(|i| y[i]).collect();
            let xdot = plant.eval(Function::Dynamics, &yv, &[], &held.borrow(), &[]);
            for (i, v) in xdot.into_iter().enumerate() {
                out[i] = v;
            }
        })
        .init(
            |_p, _t, y| {
                for (i, v) in x0.iter().enumerate() {
                    y[i] = *v;
                }
            },
            ns,
        )
        .build();
    let problem = match problem {
        Ok(p) => p,
        Err(e) => {
            traj.divergence = Some((0.0, format!("cannot set up the solver: {e}")));
            return traj;
        }
    };
    let mut solver = match problem.tsit45() {
        Ok(s) => s,
        Err(e) => {
            traj.divergence = Some((0.0, format!("cannot start the solver: {e}")));
            return traj;
        }
    };
    // the step bound is per tick (below), not per run
    solver.config_mut().maximum_number_timesteps = usize::MAX;
    let mut x: Vec<f64> = x0.to_vec();
    for k in 0..=n_ticks {
        let t = k as f64 * dt;
        if let Some(why) = bounds(&x, ns) {
            traj.divergence = Some((t, why));
            break;
        }
        let (xd, qdd) = reference(t);
        let u = match torque(ctl, (&x, &xd, &qdd), dt) {
            Ok(u) => u,
            Err(why) => {
                traj.divergence = Some((t, why));
                break;
            }
        };
        if k % every == 0 {
            let e = crate::unpack(&ctl.riccati(), ns).symmetric_eigenvalues();
            traj.s_eig.push((e.min(), e.max()));
            traj.t.push(t);
            traj.x.push(x.clone());
            traj.x_ref.push(xd);
            traj.u.push(u.clone());
        }
        if k == n_ticks {
            break;
        }
        // hold u over [t, t + dt]
        *held.borrow_mut() = u;
        let t_next = (k + 1) as f64 * dt;
        {
            let dy = plant.eval(Function::Dynamics, &x, &[], &held.borrow(), &[]);
            let st = solver.state_mut();
            for i in 0..ns {
                st.dy[i] = dy[i];
            }
        }
        if let Err(e) = solver.set_stop_time(t_next) {
            traj.divergence = Some((t, format!("solver failed: {e}")));
            break;
        }
        let mut failed = None;
        let mut steps_this_tick = 0usize;
        loop {
            match solver.step() {
                Ok(OdeSolverStopReason::TstopReached) => break,
                Ok(_) => {
                    traj.steps += 1;
                    steps_this_tick += 1;
                }
                Err(e) => {
                    failed = Some(format!("solver failed: {e}"));
                    break;
                }
            }
            if steps_this_tick > MAX_STEPS_PER_TICK {
                failed = Some(format!(
                    "the plant solver took more than {MAX_STEPS_PER_TICK} steps within one tick (step limit, not a divergence)"
                ));
                break;
            }
        }
        if let Some(why) = failed {
            traj.divergence = Some((t, why));
            break;
        }
        x = (0..ns).map(|i| solver.state().y[i]).collect();
    }
    traj.wall_seconds = start.elapsed().as_secs_f64();
    traj
}

/// The fixed-rate tracker of one arm as a [`TickController`].
pub struct RuntimeTracker<
    A: Arm<N, NS, NR, Real = f64>,
    const N: usize,
    const NS: usize,
    const NR: usize,
> {
    tracker: Tracker<A, N, NS, NR>,
    name: String,
}

impl<A: Arm<N, NS, NR, Real = f64>, const N: usize, const NS: usize, const NR: usize> TickController
    for RuntimeTracker<A, N, NS, NR>
{
    fn name(&self) -> String {
        self.name.clone()
    }

    fn tick(
        &mut self,
        x: &[f64],
        xd: &[f64],
        qdd: &[f64],
        dt: f64,
    ) -> Result<(Vec<f64>, bool), String> {
        let x: [f64; NS] = x.try_into().map_err(|_| format!("x needs {NS} entries"))?;
        let r = Reference {
            x: xd
                .try_into()
                .map_err(|_| format!("x_d needs {NS} entries"))?,
            qdd: qdd
                .try_into()
                .map_err(|_| format!("q̈_d needs {N} entries"))?,
        };
        let step = self.tracker.step(&x, &r, dt).map_err(|e| e.to_string())?;
        Ok((step.u.to_vec(), step.saturated))
    }

    fn riccati(&self) -> Vec<f64> {
        self.tracker.riccati_packed().to_vec()
    }
}

fn make<A, const N: usize, const NS: usize, const NR: usize>(
    arm: A,
    params: A::Params,
    x0: &[f64],
    options: Options<N>,
    label: &str,
) -> Result<Box<dyn TickController>, String>
where
    A: Arm<N, NS, NR, Real = f64> + 'static,
{
    let x0: [f64; NS] = x0
        .try_into()
        .map_err(|_| format!("x0 needs {NS} entries"))?;
    let tracker = Tracker::new(arm, params, &x0, options).map_err(|e| e.to_string())?;
    Ok(Box::new(RuntimeTracker {
        tracker,
        name: label.to_string(),
    }))
}

/// The name of a mode on the command line and in reports
/// ([`Mode::name`]).
pub fn mode_name(m: Mode) -> &'static str {
    m.name()
}

/// A mode by its name.
pub fn mode_by_name(name: &str) -> Option<Mode> {
    Some(match name {
        "flow" => Mode::Flow,
        "sdre" => Mode::Sdre,
        "discrete" => Mode::Discrete,
        _ => return None,
    })
}

/// Torque limits, when given, have one entry per joint.
#[derive(Clone, Debug, Default)]
pub struct TrackerSettings {
    /// mode
    pub mode: Option<Mode>,
    /// reference feedforward (default on)
    pub feedforward: Option<bool>,
    /// symmetric torque limits
    pub torque_limit: Option<Vec<f64>>,
    /// the disturbance observer: `None` the runtime's default, `Some(None)`
    /// off, `Some(Some(ω))` at bandwidth ω rad/s
    pub observer: Option<Option<f64>>,
    /// the module's own limits ([`Options::with_module_limits`]): its
    /// effort limits as the torque limits (`--torque-limit module`)
    pub module_limits: bool,
}

macro_rules! trackers {
    ($($ty:ident = $m:ident),* $(,)?) => {
        $( riccati_runtime::arm!(
            /// The tracker's view of a generated module.
            pub $ty = generated::$m
        ); )*

        /// Names of the arms [`tracker_by_name`] knows.
        pub const TRACKER_ARMS: &[&str] = &[$(stringify!($m)),*];

        /// The fixed-rate tracker of the generated arm `name` (default
        /// parameters) starting at `x0`.
        pub fn tracker_by_name(
            name: &str,
            x0: &[f64],
            settings: &TrackerSettings,
        ) -> Result<Box<dyn TickController>, String> {
            match name {
                $( stringify!($m) => {
                    const N: usize = generated::$m::DOF;
                    let mut options = Options::<N>::default();
                    if let Some(m) = settings.mode { options.mode = m; }
                    if let Some(f) = settings.feedforward { options.feedforward = f; }
                    if let Some(o) = settings.observer { options.observer = o; }
                    if settings.module_limits {
                        if generated::$m::EFFORT_LIMIT.is_none() {
                            return Err(format!("--torque-limit module: `{}` has no effort_limit", stringify!($m)));
                        }
                        options = options.with_module_limits($ty);
                    }
                    if let Some(l) = &settings.torque_limit {
                        options.torque_limit = Some(l.as_slice().try_into()
                            .map_err(|_| format!("torque limits need {N} entries, one per joint"))?);
                    }
                    let label = format!(
                        "tracker {}{}",
                        mode_name(options.mode),
                        if options.feedforward { "" } else { ", no ff" }
                    );
                    make::<$ty, N, { generated::$m::STATE }, { generated::$m::RICCATI }>(
                        $ty, generated::$m::Params::default(), x0, options, &label)
                } )*
                _ => Err(format!("no generated arm named `{name}`")),
            }
        }
    };
}

generated::for_each_arm!(trackers);
