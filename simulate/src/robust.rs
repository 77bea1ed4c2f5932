//! Model error on the paper's cylindrical arm, sampled at a fixed rate:
//! the plant's parameters differ from the controller's, and four
//! controllers are compared on the paper's x0 and x_d(t):
//! - `pid`: the paper's PID (Kp = 50, Kd = 5, Ki = 0.1 on every joint),
//!   sampled (the integral summed per tick, ∫e dt by the rectangle rule);
//! - `computed torque`: u = M(q)(q̈_d − Kp e − Kd ė) + C(q, q̇)q̇ + G(q) on the
//!   controller's (nominal) model, e = q − q_d, with gains matched to the
//!   tracker two ways (K = [K_q, K_q̇] the SDRE gain of `Tracker::new` at x0):
//!   - *matched*: Kp = M(q0)⁻¹K_q, Kd = M(q0)⁻¹K_q̇ (3 × 3), so that at x0
//!     the linearized error dynamics ë = −Kp e − Kd ė are exactly the
//!     tracker's (same poles, same stiffness);
//!   - *slowest pole*: Kp = ω², Kd = 2ω (critically damped, every joint),
//!     ω = min |Re λ(A − BK)|, the tracker's slowest decay rate;
//! - `tracker`: the riccati-runtime tracker (discrete mode, feedforward),
//!   with the disturbance observer off, and with it at its default.
//!
//! The plant is integrated by RK4 on the generated `dynamics` (10 substeps
//! a tick) under a zero-order hold of u. Every run is deterministic.

// Index loops over small matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use generated::cylindrical;
use nalgebra::DMatrix;
use riccati_runtime::{Mode, Options, Reference, Tracker};

riccati_runtime::arm!(
    /// The cylindrical arm as the tracker sees it.
    pub Cyl = generated::cylindrical
);

/// A model error: every inertial parameter scaled by `scale` and a point
/// payload `payload` kg at the tip (on the radial, rotary and vertical
/// axes alike: j13 unchanged at r = 0, m23 and m3 each + payload, and its
/// weight on the vertical joint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelError {
    /// factor on j13, m23, m3
    pub scale: f64,
    /// kg at the tip
    pub payload: f64,
}

impl ModelError {
    /// No error.
    pub const NONE: ModelError = ModelError {
        scale: 1.0,
        payload: 0.0,
    };
    /// The case of the report: masses +20 %, 0.2 kg at the tip.
    pub const REPORT: ModelError = ModelError {
        scale: 1.2,
        payload: 0.2,
    };

    /// The plant's parameters.
    pub fn plant(&self) -> cylindrical::Params {
        let p = cylindrical::Params::default();
        cylindrical::Params {
            j13: p.j13 * self.scale,
            m23: p.m23 * self.scale + self.payload,
            m3: p.m3 * self.scale + self.payload,
            ..p
        }
    }
}

/// A controller of the comparison.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Law {
    /// the paper's PID
    Pid,
    /// computed torque with the tracker's linearized closed loop at x0
    ComputedTorque,
    /// computed torque, critically damped at the tracker's slowest pole
    ComputedTorqueSlowest,
    /// the tracker, with (`true`) or without the disturbance observer
    Tracker(bool),
}

impl Law {
    /// Every law, in report order.
    pub const ALL: [Law; 5] = [
        Law::Pid,
        Law::ComputedTorque,
        Law::ComputedTorqueSlowest,
        Law::Tracker(false),
        Law::Tracker(true),
    ];

    /// Name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Law::Pid => "pid",
            Law::ComputedTorque => "computed torque, matched",
            Law::ComputedTorqueSlowest => "computed torque, slowest pole",
            Law::Tracker(false) => "tracker, no observer",
            Law::Tracker(true) => "tracker + observer",
        }
    }
}

/// What one run measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// max |qᵢ − q_d,i| over the last quarter of the run (rad or m)
    pub tail_error: f64,
    /// RMS of ‖q − q_d‖ over the whole run
    pub rms_error: f64,
    /// ∫ ‖u‖² dt over the whole run
    pub effort: f64,
    /// time of divergence (non-finite or |x| > 1e4), if any
    pub diverged: Option<f64>,
}

/// The paper's x_d(t) and q̈_d(t).
fn reference(t: f64) -> Reference<3, 6> {
    let (s, c) = (t.sin(), t.cos());
    Reference {
        x: [s, 1.0 + c, 1.0 + s, c, -s, c],
        qdd: [-s, -c, -s],
    }
}

/// A 3 × 3 gain matrix.
pub type Gain3 = [[f64; 3]; 3];

/// The computed-torque gains (Kp, Kd) of `law` at `x0` (see the module
/// docs); zeros for the other laws.
pub fn ct_gains(law: Law, x0: &[f64; 6]) -> Result<(Gain3, Gain3), String> {
    let p = cylindrical::Params::default();
    let o = Options::<3> {
        mode: Mode::Sdre,
        ..Options::default()
    };
    let t = Tracker::new(Cyl, p, x0, o).map_err(|e| e.to_string())?;
    let k = t.gain();
    let kq = DMatrix::from_fn(3, 3, |i, j| k[i][j]);
    let kv = DMatrix::from_fn(3, 3, |i, j| k[i][3 + j]);
    let fixed = |m: &DMatrix<f64>| -> [[f64; 3]; 3] {
        core::array::from_fn(|i| core::array::from_fn(|j| m[(i, j)]))
    };
    match law {
        Law::ComputedTorque => {
            let m = cylindrical::mass_matrix(&p, &[x0[0], x0[1], x0[2]]);
            let mi = DMatrix::from_fn(3, 3, |i, j| m[i][j])
                .try_inverse()
                .ok_or("M(q0) is singular")?;
            Ok((fixed(&(&mi * kq)), fixed(&(&mi * kv))))
        }
        Law::ComputedTorqueSlowest => {
            let w = slowest_pole(x0, &k)?;
            let diag = |v: f64| -> [[f64; 3]; 3] {
                core::array::from_fn(|i| core::array::from_fn(|j| if i == j { v } else { 0.0 }))
            };
            Ok((diag(w * w), diag(2.0 * w)))
        }
        _ => Ok(([[0.0; 3]; 3], [[0.0; 3]; 3])),
    }
}

/// min |Re λ(A − BK)| at `x0` with the nominal model.
pub fn slowest_pole(x0: &[f64; 6], k: &[[f64; 6]; 3]) -> Result<f64, String> {
    let p = cylindrical::Params::default();
    let (a, b) = cylindrical::state_matrices(&p, x0);
    let a = DMatrix::from_fn(6, 6, |i, j| a[i][j]);
    let b = DMatrix::from_fn(6, 3, |i, j| b[i][j]);
    let k = DMatrix::from_fn(3, 6, |i, j| k[i][j]);
    let closed = a - b * k;
    let w = closed
        .complex_eigenvalues()
        .iter()
        .map(|l| -l.re)
        .fold(f64::INFINITY, f64::min);
    if w > 0.0 {
        Ok(w)
    } else {
        Err(format!(
            "the tracker's closed loop at x0 is not stable (slowest rate {w})"
        ))
    }
}

enum Running {
    Pid([f64; 3]),
    Ct(Gain3, Gain3),
    Tracker(Box<Tracker<Cyl, 3, 6, 21>>),
}

fn rk4(p: &cylindrical::Params, x: &mut [f64; 6], u: &[f64; 3], h: f64) {
    let at = |x: &[f64; 6], k: &[f64; 6], c: f64| -> [f64; 6] {
        core::array::from_fn(|i| x[i] + c * k[i])
    };
    let k1 = cylindrical::dynamics(p, x, u);
    let k2 = cylindrical::dynamics(p, &at(x, &k1, h / 2.0), u);
    let k3 = cylindrical::dynamics(p, &at(x, &k2, h / 2.0), u);
    let k4 = cylindrical::dynamics(p, &at(x, &k3, h), u);
    for i in 0..6 {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// One closed-loop run of `law` on the plant with `error`, from `x0`, for
/// `t_end` s at `rate_hz` (computed-torque gains from [`ct_gains`] at the
/// paper's x0, whatever `x0` is).
pub fn run(
    law: Law,
    error: ModelError,
    x0: &[f64; 6],
    t_end: f64,
    rate_hz: f64,
) -> Result<Outcome, String> {
    let model = cylindrical::Params::default();
    let plant = error.plant();
    let dt = 1.0 / rate_hz;
    let mut state = match law {
        Law::Pid => Running::Pid([0.0; 3]),
        Law::ComputedTorque | Law::ComputedTorqueSlowest => {
            let (kp, kd) = ct_gains(law, &crate::PAPER_X0)?;
            Running::Ct(kp, kd)
        }
        Law::Tracker(observer) => {
            let o = Options {
                observer: if observer {
                    Options::<3>::default().observer
                } else {
                    None
                },
                ..Options::default()
            };
            Running::Tracker(Box::new(
                Tracker::new(Cyl, model, x0, o).map_err(|e| e.to_string())?,
            ))
        }
    };
    let mut x = *x0;
    let ticks = (t_end * rate_hz).round() as usize;
    let tail_from = ticks * 3 / 4;
    let (mut tail, mut sq, mut effort) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..ticks {
        let t = k as f64 * dt;
        let r = reference(t);
        if x.iter().any(|v| !v.is_finite() || v.abs() > 1e4) {
            return Ok(Outcome {
                tail_error: f64::INFINITY,
                rms_error: f64::INFINITY,
                effort,
                diverged: Some(t),
            });
        }
        let e: [f64; 3] = core::array::from_fn(|i| x[i] - r.x[i]);
        if k >= tail_from {
            tail = e.iter().fold(tail, |m, v| m.max(v.abs()));
        }
        sq += e.iter().map(|v| v * v).sum::<f64>() * dt;
        let u: [f64; 3] = match &mut state {
            Running::Pid(integral) => {
                let u = core::array::from_fn(|i| {
                    -50.0 * e[i] - 5.0 * (x[3 + i] - r.x[3 + i]) - 0.1 * integral[i]
                });
                for i in 0..3 {
                    integral[i] += e[i] * dt;
                }
                u
            }
            Running::Ct(kp, kd) => {
                let q = [x[0], x[1], x[2]];
                let dq = [x[3], x[4], x[5]];
                let v: [f64; 3] = core::array::from_fn(|i| {
                    let mut v = r.qdd[i];
                    for j in 0..3 {
                        v -= kp[i][j] * e[j] + kd[i][j] * (dq[j] - r.x[3 + j]);
                    }
                    v
                });
                // M(q) v + C(q, q̇) q̇ + G(q)
                cylindrical::inverse_dynamics(&model, &q, &dq, &v)
            }
            Running::Tracker(tr) => tr.step(&x, &r, dt).map_err(|e| e.to_string())?.u,
        };
        effort += u.iter().map(|v| v * v).sum::<f64>() * dt;
        for _ in 0..10 {
            rk4(&plant, &mut x, &u, dt / 10.0);
        }
    }
    Ok(Outcome {
        tail_error: tail,
        rms_error: (sq / t_end).sqrt(),
        effort,
        diverged: None,
    })
}

/// One case of a sweep: a model error and an initial offset from x0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepCase {
    /// the model error
    pub error: ModelError,
    /// x0 = paper x0 + this offset on (q1, q2, q3)
    pub offset: [f64; 3],
}

/// `n` sweep cases drawn by the workspace's xorshift from `seed`: mass
/// scale in [0.7, 1.5], payload in [0, 0.5] kg, offsets in [−0.3, 0.3].
pub fn sweep_cases(n: usize, seed: u64) -> Vec<SweepCase> {
    let mut s = seed.max(1);
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| SweepCase {
            error: ModelError {
                scale: 0.7 + 0.8 * next(),
                payload: 0.5 * next(),
            },
            offset: [0.6 * next() - 0.3, 0.6 * next() - 0.3, 0.6 * next() - 0.3],
        })
        .collect()
}

/// A sweep case's initial state.
pub fn sweep_x0(c: &SweepCase) -> [f64; 6] {
    let mut x = crate::PAPER_X0;
    for i in 0..3 {
        x[i] += c.offset[i];
    }
    x
}

/// The rows of the report's comparison: for no model error and for
/// [`ModelError::REPORT`], every law's outcome over 20 s at 1 kHz from the
/// paper's x0.
pub fn comparison() -> Result<Vec<(ModelError, Law, Outcome)>, String> {
    let mut rows = Vec::new();
    for error in [ModelError::NONE, ModelError::REPORT] {
        for law in Law::ALL {
            rows.push((error, law, run(law, error, &crate::PAPER_X0, 20.0, 1000.0)?));
        }
    }
    Ok(rows)
}

fn cell(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        "diverged".into()
    }
}

/// The controllers of a sweep, in the order of its table.
pub const SWEEP_LAWS: [Law; 3] = [Law::Tracker(true), Law::Tracker(false), Law::ComputedTorque];

/// Tail error below which a sweep case counts as converged.
pub const CONVERGED: f64 = 1e-2;

/// Every case of [`sweep_cases`]`(cases, seed)` under each of
/// [`SWEEP_LAWS`], 1 kHz, `t_end` s, in parallel (rayon); a run that fails
/// counts as diverged with an infinite tail error.
pub fn sweep(cases: usize, seed: u64, t_end: f64) -> Vec<(SweepCase, Vec<Outcome>)> {
    use rayon::prelude::*;
    sweep_cases(cases, seed)
        .par_iter()
        .map(|c| {
            let x0 = sweep_x0(c);
            let outs = SWEEP_LAWS
                .iter()
                .map(|&law| {
                    run(law, c.error, &x0, t_end, 1000.0).unwrap_or(Outcome {
                        tail_error: f64::INFINITY,
                        rms_error: f64::INFINITY,
                        effort: f64::NAN,
                        diverged: Some(0.0),
                    })
                })
                .collect();
            (*c, outs)
        })
        .collect()
}

/// A sweep's table: per controller of [`SWEEP_LAWS`] the fraction of
/// cases that converge (tail error below [`CONVERGED`]), the worst and the
/// median tail error, and the cases that diverged.
pub fn sweep_table(results: &[(SweepCase, Vec<Outcome>)]) -> String {
    use std::fmt::Write as _;
    let cases = results.len();
    let mut md = String::from(
        "| controller | converged | worst tail error | median tail error | diverged |\n|---|---|---|---|---|\n",
    );
    if cases == 0 {
        return md;
    }
    for (k, law) in SWEEP_LAWS.iter().enumerate() {
        let mut tails: Vec<f64> = results.iter().map(|r| r.1[k].tail_error).collect();
        tails.sort_by(f64::total_cmp);
        let conv = tails.iter().filter(|&&e| e < CONVERGED).count();
        let div = results.iter().filter(|r| r.1[k].diverged.is_some()).count();
        let _ = writeln!(
            md,
            "| {} | {:.1} % | {:.2e} | {:.2e} | {div} |",
            law.name(),
            100.0 * conv as f64 / cases as f64,
            tails[cases - 1],
            tails[cases / 2],
        );
    }
    md
}

/// What a sweep of `cases` cases is, in words (the reports' lead).
pub fn sweep_lead(cases: usize, seed: u64, t_end: f64) -> String {
    format!(
        "{cases} cases (seed {seed}): every inertial parameter ×[0.7, 1.5], a tip payload of \
         [0, 0.5] kg, the paper's x0 offset by [−0.3, 0.3] on each joint; the paper's x_d, 1 kHz \
         zero-order hold, RK4 plant, {t_end} s. Converged: max |qᵢ − q_d,i| over the last quarter \
         below {CONVERGED:e}."
    )
}

/// The report's section on model error and computed torque: the table of
/// [`comparison`] and a verdict computed from it.
pub fn report_section() -> Result<String, String> {
    use std::fmt::Write as _;
    let rows = comparison()?;
    let (kp, kd) = ct_gains(Law::ComputedTorque, &crate::PAPER_X0)?;
    let (kps, _) = ct_gains(Law::ComputedTorqueSlowest, &crate::PAPER_X0)?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## Model error, and computed torque as the baseline\n\n\
         The plant's parameters now differ from the controllers' model: every inertial parameter \
         +{:.0} % and a {} kg point payload at the tip (`simulate::robust::ModelError::REPORT`). \
         Sampled at 1 kHz with zero-order hold, the plant integrated by RK4 on the generated \
         `dynamics`, from the paper's x0 along its x_d for 20 s. Computed torque \
         u = M(q)(q̈_d − Kp e − Kd ė) + C q̇ + G on the nominal model, with gains matched to the \
         tracker's SDRE gain K = [K_q, K_q̇] at x0 two ways: *matched*, Kp = M(q0)⁻¹K_q, \
         Kd = M(q0)⁻¹K_q̇, the tracker's own linearized error dynamics at x0 (diagonal Kp = \
         ({:.1}, {:.1}, {:.1}) s⁻², Kd = ({:.1}, {:.1}, {:.1}) s⁻¹); and *slowest pole*, \
         Kp = ω², Kd = 2ω with ω = {:.3} s⁻¹ the slowest decay rate of the tracker's closed loop. \
         The tracker runs in its default `discrete` mode with feedforward, with and without its \
         disturbance observer (default 100 rad/s). Tail error: max |qᵢ − q_d,i| over [15, 20] s; \
         RMS of ‖q − q_d‖ and ∫‖u‖² dt over [0, 20] s.\n",
        (ModelError::REPORT.scale - 1.0) * 100.0,
        ModelError::REPORT.payload,
        kp[0][0],
        kp[1][1],
        kp[2][2],
        kd[0][0],
        kd[1][1],
        kd[2][2],
        kps[0][0].sqrt(),
    );
    let _ = writeln!(
        s,
        "| model | controller | tail error | RMS error | ∫‖u‖² dt |\n|---|---|---|---|---|"
    );
    for (e, law, o) in &rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.0} |",
            if *e == ModelError::NONE {
                "nominal"
            } else {
                "+20 %, payload"
            },
            law.name(),
            cell(o.tail_error),
            cell(o.rms_error),
            o.effort
        );
    }
    let get = |e: ModelError, l: Law| {
        rows.iter()
            .find(|r| r.0 == e && r.1 == l)
            .map(|r| r.2)
            .expect("row")
    };
    let cmp = |a: f64, b: f64| {
        if a < b {
            format!("{:.1}× lower", b / a)
        } else {
            format!("{:.1}× higher", a / b)
        }
    };
    let n_tr = get(ModelError::NONE, Law::Tracker(true));
    let n_ct = get(ModelError::NONE, Law::ComputedTorque);
    let e_tr = get(ModelError::REPORT, Law::Tracker(true));
    let e_tr0 = get(ModelError::REPORT, Law::Tracker(false));
    let e_ct = get(ModelError::REPORT, Law::ComputedTorque);
    let e_cts = get(ModelError::REPORT, Law::ComputedTorqueSlowest);
    let _ = writeln!(
        s,
        "\n**Verdict.** On the nominal model the tracker's tail error is {} than matched computed \
         torque's ({} vs {}), at {} effort: the two have the same linearized closed loop at x0, and \
         what differs is that the tracker redesigns its gain at every state and for the sampling \
         (the `discrete` mode), while computed torque keeps constant gains in acceleration units. \
         With the model error, the tracker *without* its observer does no better than matched \
         computed torque (tail error {} vs {}: {}); both are proportional controllers around an \
         inexact model and keep a steady error. The tracker's advantage under model error is its \
         disturbance observer ({} with it, {} than matched computed torque). That observer is not \
         specific to the optimal design: computed torque with the same observer was not measured \
         here. Computed torque tuned to the tracker's slowest pole instead is far softer \
         (tail error {}), which is what a bandwidth match by decay rate alone gives.\n",
        cmp(n_tr.tail_error, n_ct.tail_error),
        cell(n_tr.tail_error),
        cell(n_ct.tail_error),
        cmp(n_tr.effort, n_ct.effort).replace("lower", "less").replace("higher", "more"),
        cell(e_tr0.tail_error),
        cell(e_ct.tail_error),
        cmp(e_tr0.tail_error, e_ct.tail_error),
        cell(e_tr.tail_error),
        cmp(e_tr.tail_error, e_ct.tail_error),
        cell(e_cts.tail_error),
    );
    Ok(s)
}
