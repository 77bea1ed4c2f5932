//! Closed-loop simulation of any generated arm under the paper's controller
//! and its alternatives (Section 5, Remark 5): the plant (generated
//! `dynamics`), the controller's own state (S for the Riccati controllers, the
//! integral for PID) and the control law are integrated together by one
//! adaptive ODE solver (diffsol): BDF, an implicit (stiff) method, fed with
//! the generated Jacobians, for the controllers whose Jacobian is known; the
//! explicit adaptive Tsit5(4) for the SDRE controller, whose S(x) comes from
//! an algebraic solve at every evaluation.
//!
//! Tolerances: relative `rtol` (default 1e-7) and absolute `rtol` on every
//! state; results are tolerance-independent (a test halves them and checks
//! the metrics move by < 1 %).
//!
//! Divergence: a run stops cleanly, recording the time, when the state or
//! the input is not finite, when any |S_ij| exceeds [`S_BOUND`], any |u_i|
//! exceeds [`U_BOUND`], any |x_i| exceeds [`X_BOUND`], or the solver fails
//! (step size underflow). Nothing after that time is reported or plotted.

// Index loops over small matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod care;
pub mod controllers;
pub mod report;
pub mod robust;
pub mod sampled;

use std::cell::RefCell;
use std::time::Instant;

use diffsol::{NalgebraLU, OdeBuilder, OdeSolverMethod};
use generated::arm::{ArmInfo, Function, Inputs};
use nalgebra::DMatrix;

pub use controllers::{Controller, Pid, RiccatiOde, Sdre};

/// How a run that ran out of solver steps is labelled: it stopped, it did
/// not (necessarily) diverge.
pub const STEP_LIMIT: &str = "stopped at the solver's step limit (not a divergence)";

/// Divergence bound on |S_ij|.
pub const S_BOUND: f64 = 1e8;
/// Divergence bound on |u_i|.
pub const U_BOUND: f64 = 1e6;
/// Divergence bound on |x_i|.
pub const X_BOUND: f64 = 1e4;

type Mat = diffsol::NalgebraMat<f64>;

/// A generated arm as the plant.
#[derive(Clone, Copy)]
pub struct Plant {
    /// The registry entry (default parameters).
    pub arm: ArmInfo,
}

impl Plant {
    /// The plant of a generated arm, by name.
    pub fn by_name(name: &str) -> Option<Plant> {
        generated::registry::ARMS
            .iter()
            .find(|a| a.name == name)
            .map(|&arm| Plant { arm })
    }

    /// Joints.
    pub fn dof(&self) -> usize {
        self.arm.dof
    }

    /// 2·DOF.
    pub fn state(&self) -> usize {
        2 * self.arm.dof
    }

    /// Packed S length.
    pub fn riccati(&self) -> usize {
        let n = self.state();
        n * (n + 1) / 2
    }

    /// Evaluates a generated function (inputs it does not read may be empty).
    pub fn eval(&self, f: Function, x: &[f64], x_ref: &[f64], u: &[f64], s: &[f64]) -> Vec<f64> {
        self.eval_inputs(f, x, [x_ref, u, s, &[]])
    }

    /// (∂Ṡ/∂s)·ds at (x, s), packed (`riccati_jacobian_s_times`).
    pub fn riccati_jacobian_s_times(&self, x: &[f64], s: &[f64], ds: &[f64]) -> Vec<f64> {
        self.eval_inputs(Function::RiccatiJacobianSTimes, x, [&[], &[], s, ds])
    }

    fn eval_inputs(&self, f: Function, x: &[f64], [x_ref, u, s, ds]: [&[f64]; 4]) -> Vec<f64> {
        let ns = self.state();
        let nr = self.riccati();
        let pad = |v: &[f64], n: usize| {
            if v.len() == n {
                v.to_vec()
            } else {
                vec![0.0; n]
            }
        };
        let (xr, uu, ss, dss) = (pad(x_ref, ns), pad(u, self.dof()), pad(s, nr), pad(ds, nr));
        (self.arm.eval_default)(
            f,
            &Inputs {
                x,
                x_ref: &xr,
                u: &uu,
                s: &ss,
                ds: &dss,
            },
        )
        .expect("inputs sized for the arm")
    }

    /// A(x), B(x) of eq. 7 as dense matrices.
    pub fn state_matrices(&self, x: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
        let ns = self.state();
        let a = self.eval(Function::StateMatricesA, x, &[], &[], &[]);
        let b = self.eval(Function::StateMatricesB, x, &[], &[], &[]);
        (
            DMatrix::from_row_slice(ns, ns, &a),
            DMatrix::from_row_slice(ns, self.dof(), &b),
        )
    }
}

/// S from its packed upper triangle (the layout of `generated::arm`).
pub fn unpack(packed: &[f64], n: usize) -> DMatrix<f64> {
    DMatrix::from_row_slice(n, n, &generated::arm::unpack_symmetric(packed, n))
}

/// The packed upper triangle of a matrix.
pub fn pack(s: &DMatrix<f64>) -> Vec<f64> {
    let n = s.nrows();
    // nalgebra stores column-major; the layout is of the row-major entries
    generated::arm::pack_symmetric(s.transpose().as_slice(), n)
}

/// A reference trajectory x_d(t).
pub type Reference = dyn Fn(f64) -> Vec<f64>;

/// The paper's reference x_d(t) = (sin t, 1 + cos t, 1 + sin t, cos t, −sin t, cos t).
pub fn paper_reference(t: f64) -> Vec<f64> {
    vec![
        t.sin(),
        1.0 + t.cos(),
        1.0 + t.sin(),
        t.cos(),
        -t.sin(),
        t.cos(),
    ]
}

/// The default reference of `cargo xtask simulate` for an arm of `dof`
/// joints other than the paper's: qᵢ_d = ½ sin(t + i), q̇ᵢ_d = ½ cos(t + i)
/// (i = 0-based joint index), smooth and consistent (q̇_d = d/dt q_d).
pub fn default_reference(dof: usize) -> impl Fn(f64) -> Vec<f64> {
    move |t| {
        (0..2 * dof)
            .map(|i| {
                if i < dof {
                    0.5 * (t + i as f64).sin()
                } else {
                    0.5 * (t + (i - dof) as f64).cos()
                }
            })
            .collect()
    }
}

/// The paper's initial condition x0 = (0.5, 2.25, 0.75, 0, 0, 0).
pub const PAPER_X0: [f64; 6] = [0.5, 2.25, 0.75, 0.0, 0.0, 0.0];

/// Settings of one run.
#[derive(Clone, Debug)]
pub struct Settings {
    /// end time
    pub t_end: f64,
    /// output sample spacing
    pub dt_out: f64,
    /// relative (and absolute) tolerance
    pub rtol: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            t_end: 20.0,
            dt_out: 0.01,
            rtol: 1e-7,
        }
    }
}

/// A simulated trajectory, sampled every `dt_out` until the end or divergence.
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// controller name
    pub controller: String,
    /// sample times
    pub t: Vec<f64>,
    /// states
    pub x: Vec<Vec<f64>>,
    /// references
    pub x_ref: Vec<Vec<f64>>,
    /// inputs
    pub u: Vec<Vec<f64>>,
    /// (min, max) eigenvalue of S(t), for Riccati controllers
    pub s_eig: Vec<(f64, f64)>,
    /// time and reason of divergence, if any
    pub divergence: Option<(f64, String)>,
    /// wall time of the run in seconds
    pub wall_seconds: f64,
    /// solver steps taken
    pub steps: usize,
}

struct ClosedLoop<'a> {
    plant: Plant,
    ctl: RefCell<&'a mut dyn Controller>,
    reference: &'a Reference,
    failure: RefCell<Option<String>>,
}

impl ClosedLoop<'_> {
    fn rhs(&self, t: f64, y: &[f64], out: &mut [f64]) {
        let ns = self.plant.state();
        let (x, z) = y.split_at(ns);
        let xd = (self.reference)(t);
        let mut ctl = self.ctl.borrow_mut();
        match ctl.control(&self.plant, t, x, &xd, z) {
            Ok(u) => {
                let xdot = self.plant.eval(Function::Dynamics, x, &[], &u, &[]);
                out[..ns].copy_from_slice(&xdot);
                let zdot = ctl.state_rhs(&self.plant, t, x, &xd, z);
                out[ns..].copy_from_slice(&zdot);
            }
            Err(e) => {
                self.failure.borrow_mut().get_or_insert(e);
                out.fill(f64::NAN);
            }
        }
    }

    /// Why the solver stopped: the controller's failure if it had one,
    /// else the solver's error (`text`), the step limit named.
    fn step_failure(&self, text: &str) -> String {
        self.failure.borrow().clone().unwrap_or_else(|| {
            if text.contains("maximum number of timesteps") {
                format!("{STEP_LIMIT}: {text}")
            } else {
                format!("solver failed: {text}")
            }
        })
    }

    /// J v of the closed loop.
    fn jac_vec(&self, t: f64, y: &[f64], v: &[f64], out: &mut [f64]) {
        let ns = self.plant.state();
        let n = self.plant.dof();
        let (x, z) = y.split_at(ns);
        let (vx, vz) = v.split_at(ns);
        let xd = (self.reference)(t);
        let mut ctl = self.ctl.borrow_mut();
        let Ok(u) = ctl.control(&self.plant, t, x, &xd, z) else {
            out.fill(f64::NAN);
            return;
        };
        let dx = self
            .plant
            .eval(Function::DynamicsJacobianX, x, &[], &u, &[]);
        let du = self
            .plant
            .eval(Function::DynamicsJacobianU, x, &[], &u, &[]);
        let j = ctl.jacobians(&self.plant, t, x, &xd, z, vz);
        // δu = Ux vx + Uz vz
        let mut du_dir = vec![0.0; n];
        for i in 0..n {
            du_dir[i] = (0..ns).map(|k| j.ux[i * ns + k] * vx[k]).sum::<f64>() + j.uz_v[i];
        }
        for r in 0..ns {
            out[r] = (0..ns).map(|k| dx[r * ns + k] * vx[k]).sum::<f64>()
                + (0..n).map(|k| du[r * n + k] * du_dir[k]).sum::<f64>();
        }
        let nz = z.len();
        for r in 0..nz {
            out[ns + r] = (0..ns).map(|k| j.zx[r * ns + k] * vx[k]).sum::<f64>() + j.zz_v[r];
        }
    }
}

/// Simulates `plant` under `ctl` from `x0`, tracking `reference`.
pub fn simulate(
    plant: Plant,
    ctl: &mut dyn Controller,
    reference: &Reference,
    x0: &[f64],
    settings: &Settings,
    mut progress: impl FnMut(f64),
) -> Trajectory {
    let start = Instant::now();
    let ns = plant.state();
    let name = ctl.name();
    let z0 = match ctl.initial_state(&plant, x0, 0.0) {
        Ok(z) => z,
        Err(e) => {
            let mut traj = Trajectory::empty(name);
            traj.divergence = Some((0.0, format!("initialisation failed: {e}")));
            traj.wall_seconds = start.elapsed().as_secs_f64();
            return traj;
        }
    };
    let y0: Vec<f64> = x0.iter().chain(&z0).copied().collect();
    let dim = y0.len();
    let stiff = ctl.stiff();
    let cl = ClosedLoop {
        plant,
        ctl: RefCell::new(ctl),
        reference,
        failure: RefCell::new(None),
    };
    let mut traj = Trajectory::empty(name);
    let problem = OdeBuilder::<Mat>::new()
        .rtol(settings.rtol)
        .atol(vec![settings.rtol; dim])
        .rhs_implicit(
            |y, _p, t, out| {
                let yv: Vec<f64> = (0..dim).map(|i| y[i]).collect();
                let mut buf = vec![0.0; dim];
                cl.rhs(t, &yv, &mut buf);
                for (i, b) in buf.into_iter().enumerate() {
                    out[i] = b;
                }
            },
            |y, _p, t, v, out| {
                let yv: Vec<f64> = (0..dim).map(|i| y[i]).collect();
                let vv: Vec<f64> = (0..dim).map(|i| v[i]).collect();
                let mut buf = vec![0.0; dim];
                cl.jac_vec(t, &yv, &vv, &mut buf);
                for (i, b) in buf.into_iter().enumerate() {
                    out[i] = b;
                }
            },
        )
        .init(
            |_p, _t, y| {
                for (i, v) in y0.iter().enumerate() {
                    y[i] = *v;
                }
            },
            dim,
        )
        .build();
    let problem = match problem {
        Ok(p) => p,
        Err(e) => {
            traj.divergence = Some((0.0, format!("cannot set up the solver: {e}")));
            return traj;
        }
    };
    let n_out = (settings.t_end / settings.dt_out).round() as usize;
    let mut next_out = 0usize;
    let mut rec = Traj {
        cl: &cl,
        traj: &mut traj,
        ns,
    };
    macro_rules! run {
        ($solver:expr) => {{
            match $solver {
                Ok(mut solver) => loop {
                    let t_now = solver.state().t;
                    rec.sample_until(t_now, (&mut next_out, n_out, settings.dt_out), |t_k| {
                        if t_k == 0.0 {
                            return Ok(y0.clone());
                        }
                        solver
                            .interpolate(t_k)
                            .map(|v| (0..dim).map(|i| v[i]).collect())
                            .map_err(|e| format!("interpolation failed: {e}"))
                    });
                    if rec.traj.divergence.is_some() || next_out > n_out {
                        break;
                    }
                    progress(t_now / settings.t_end);
                    match solver.step() {
                        Ok(_) => rec.traj.steps += 1,
                        Err(e) => {
                            let why = cl.step_failure(&e.to_string());
                            rec.diverge(solver.state().t, why);
                            break;
                        }
                    }
                    let y: Vec<f64> = (0..dim).map(|i| solver.state().y[i]).collect();
                    if let Some(why) = bounds(&y, ns) {
                        rec.diverge(solver.state().t, why);
                        break;
                    }
                },
                Err(e) => rec.diverge(0.0, format!("cannot start the solver: {e}")),
            }
        }};
    }
    if stiff {
        run!(problem.bdf::<NalgebraLU<f64>>());
    } else {
        run!(problem.tsit45());
    }
    progress(1.0);
    traj.wall_seconds = start.elapsed().as_secs_f64();
    traj
}

pub(crate) fn bounds(y: &[f64], ns: usize) -> Option<String> {
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Some(format!("state component {i} is not finite"));
    }
    if let Some(v) = y[..ns].iter().find(|v| v.abs() > X_BOUND) {
        return Some(format!("|x| = {v:e} exceeds {X_BOUND:e}"));
    }
    if let Some(v) = y[ns..].iter().find(|v| v.abs() > S_BOUND) {
        return Some(format!(
            "a controller state (|S_ij| or integral) = {:e} exceeds {S_BOUND:e}",
            v.abs()
        ));
    }
    None
}

struct Traj<'a, 'b> {
    cl: &'a ClosedLoop<'b>,
    traj: &'a mut Trajectory,
    ns: usize,
}

impl Traj<'_, '_> {
    /// Records the samples due by `t_now` (`next` of `n_out`, every `dt`),
    /// each state from `at`; stops at the first divergence.
    fn sample_until(
        &mut self,
        t_now: f64,
        (next, n_out, dt): (&mut usize, usize, f64),
        mut at: impl FnMut(f64) -> Result<Vec<f64>, String>,
    ) {
        while *next <= n_out && (*next as f64) * dt <= t_now + 1e-12 {
            let t_k = (*next as f64) * dt;
            let why = match at(t_k) {
                Ok(y) => self.push(t_k, &y),
                Err(e) => Some(e),
            };
            if let Some(why) = why {
                self.diverge(t_k, why);
                return;
            }
            *next += 1;
        }
    }

    fn push(&mut self, t: f64, y: &[f64]) -> Option<String> {
        if let Some(why) = bounds(y, self.ns) {
            return Some(why);
        }
        let (x, z) = y.split_at(self.ns);
        let xd = (self.cl.reference)(t);
        let mut ctl = self.cl.ctl.borrow_mut();
        let u = match ctl.control(&self.cl.plant, t, x, &xd, z) {
            Ok(u) => u,
            Err(e) => return Some(e),
        };
        if let Some(v) = u.iter().find(|v| !v.is_finite() || v.abs() > U_BOUND) {
            return Some(format!("|u| = {v:e} exceeds {U_BOUND:e}"));
        }
        if let Some(s) = ctl.riccati_matrix(&self.cl.plant, x, z) {
            let e = s.symmetric_eigenvalues();
            self.traj.s_eig.push((e.min(), e.max()));
        }
        self.traj.t.push(t);
        self.traj.x.push(x.to_vec());
        self.traj.x_ref.push(xd);
        self.traj.u.push(u);
        None
    }

    fn diverge(&mut self, t: f64, why: String) {
        if self.traj.divergence.is_none() {
            self.traj.divergence = Some((t, why));
        }
    }
}

/// Metrics of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Metrics {
    /// controller name
    pub controller: String,
    /// per link: RMS of q − q_d over t ∈ [5, 20] (or until divergence)
    pub rms_error: Vec<f64>,
    /// per link: max |q − q_d| over t ∈ [5, 20]
    pub max_error: Vec<f64>,
    /// per link: max |u_i| over the run
    pub max_u: Vec<f64>,
    /// per link: ∫ u_i² dt over the run
    pub energy: Vec<f64>,
    /// divergence time, if any
    pub divergence_time: Option<f64>,
    /// wall time (s)
    pub wall_seconds: f64,
}

impl Trajectory {
    /// A run of `controller` with no samples yet.
    pub fn empty(controller: String) -> Trajectory {
        Trajectory {
            controller,
            t: vec![],
            x: vec![],
            x_ref: vec![],
            u: vec![],
            s_eig: vec![],
            divergence: None,
            wall_seconds: 0.0,
            steps: 0,
        }
    }

    /// The run's metrics; the error window is t ∈ [`t_from`, end].
    pub fn metrics(&self, t_from: f64) -> Metrics {
        let n = self.u.first().map_or(0, Vec::len);
        let mut rms = vec![0.0; n];
        let mut maxe = vec![0.0f64; n];
        let mut count = 0usize;
        let mut maxu = vec![0.0f64; n];
        let mut energy = vec![0.0; n];
        for k in 0..self.t.len() {
            for i in 0..n {
                maxu[i] = maxu[i].max(self.u[k][i].abs());
                if k > 0 {
                    let dt = self.t[k] - self.t[k - 1];
                    energy[i] += 0.5 * dt * (self.u[k][i].powi(2) + self.u[k - 1][i].powi(2));
                }
            }
            if self.t[k] >= t_from - 1e-9 {
                count += 1;
                for i in 0..n {
                    let e = self.x[k][i] - self.x_ref[k][i];
                    rms[i] += e * e;
                    maxe[i] = maxe[i].max(e.abs());
                }
            }
        }
        let rms = rms
            .iter()
            .map(|s| {
                if count > 0 {
                    (s / count as f64).sqrt()
                } else {
                    f64::NAN
                }
            })
            .collect();
        let maxe = maxe
            .iter()
            .map(|&m| if count > 0 { m } else { f64::NAN })
            .collect();
        Metrics {
            controller: self.controller.clone(),
            rms_error: rms,
            max_error: maxe,
            max_u: maxu,
            energy,
            divergence_time: self.divergence.as_ref().map(|d| d.0),
            wall_seconds: self.wall_seconds,
        }
    }
}
