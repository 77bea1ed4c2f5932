//! The tracker: validation, the three modes, feedforward and saturation.

use core::fmt;
use core::marker::PhantomData;

use crate::linalg::{
    all_finite, identity, is_positive, mul, pack, scale, symmetrize, tmul, transpose, unpack,
    zeros, Lu, Mat,
};
use crate::riccati::{self, SolveError};
use crate::Arm;

/// How the Riccati matrix S(x) behind the gain is kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// S relaxes towards the stabilizing algebraic solution of the current
    /// A(x), B(x) along Ṡ = Q − SBR⁻¹BᵀS + SA + AᵀS (eq. 21 with time
    /// reversed): one linearly implicit Euler step of length dt per tick,
    /// which is stable for any dt (the relaxation rates reach thousands per
    /// second, beyond any explicit step). Gain K = R⁻¹BᵀS.
    Flow,
    /// The continuous algebraic Riccati equation of A(x), B(x) solved every
    /// tick: Newton–Kleinman from the previous tick's S, or the doubling
    /// algorithm when that fails. Gain K = R⁻¹BᵀS.
    Sdre,
    /// The discrete algebraic Riccati equation of the zero-order-hold
    /// discretization of A(x), B(x) over dt, with weights Q·dt and R·dt,
    /// solved every tick by the doubling algorithm; the discrete LQR gain
    /// K = (R dt + BdᵀXBd)⁻¹BdᵀXAd. Designed for the sampling actually used,
    /// so it stays stable when dt is not small next to the closed loop's
    /// time constants.
    Discrete,
}

/// Tracker settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options<const N: usize> {
    /// How S is kept (default [`Mode::Discrete`]).
    pub mode: Mode,
    /// Add M(q) q̈_d + C(q, q̇) q̇_d to u (default true). Off: u is eq. 33.
    pub feedforward: bool,
    /// Symmetric torque limits |uᵢ| ≤ limitᵢ (each > 0), or none.
    pub torque_limit: Option<[f64; N]>,
    /// Most doubling steps per Riccati solve (default 64). Each squares the
    /// convergence factor; this bounds the work of one tick.
    pub max_doublings: usize,
    /// Most Newton–Kleinman steps per tick in [`Mode::Sdre`] before the
    /// doubling algorithm is used instead (default 6).
    pub max_newton: usize,
}

impl<const N: usize> Default for Options<N> {
    fn default() -> Self {
        Options {
            mode: Mode::Discrete,
            feedforward: true,
            torque_limit: None,
            max_doublings: 64,
            max_newton: 6,
        }
    }
}

/// The reference at this instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<const N: usize, const NS: usize> {
    /// x_d = [q_d, q̇_d].
    pub x: [f64; NS],
    /// q̈_d (read only with [`Options::feedforward`]).
    pub qdd: [f64; N],
}

/// The result of one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step<const N: usize> {
    /// The torque to apply until the next tick (after saturation).
    pub u: [f64; N],
    /// Whether any joint was saturated.
    pub saturated: bool,
    /// Which joints were saturated.
    pub saturated_joints: [bool; N],
}

/// Why the tracker refused an input or could not compute a torque. A
/// [`Tracker::step`] that returns an error leaves the tracker unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TrackerError {
    /// dt is not a finite positive number.
    BadTimeStep(f64),
    /// A state component is NaN or infinite.
    NonFiniteState {
        /// index into x
        index: usize,
    },
    /// A reference component is NaN or infinite.
    NonFiniteReference {
        /// index into x_d, then q̈_d (index STATE + j is q̈_d[j])
        index: usize,
    },
    /// Q is not symmetric positive semi-definite (`"Q"`) or R not symmetric
    /// positive definite (`"R"`), or not finite.
    BadWeight(&'static str),
    /// A torque limit is not a finite positive number.
    BadTorqueLimit {
        /// joint index
        joint: usize,
    },
    /// The model's A(x), B(x), M, C or G is not finite at this state and
    /// these parameters.
    NonFiniteModel,
    /// The Riccati equation has no stabilizing solution here: (A(x), B(x))
    /// is not stabilizable (or (A, Q) not detectable), or a matrix met in
    /// the solve is singular.
    NotStabilizable,
    /// The Riccati solve did not settle within the iteration bounds of
    /// [`Options`] (or, with generous bounds, eigenvalues of the closed
    /// loop lie on or extremely near the stability boundary).
    NoConvergence,
    /// The computed torque is not finite.
    NonFiniteTorque,
}

impl fmt::Display for TrackerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TrackerError::BadTimeStep(dt) => write!(f, "dt = {dt} is not a finite positive time step"),
            TrackerError::NonFiniteState { index } => write!(f, "state component x[{index}] is not finite"),
            TrackerError::NonFiniteReference { index } => write!(f, "reference component {index} is not finite"),
            TrackerError::BadWeight(which) => write!(
                f,
                "{which} is not a valid weight (Q must be symmetric positive semi-definite, R symmetric positive definite, both finite)"
            ),
            TrackerError::BadTorqueLimit { joint } => write!(f, "torque limit of joint {joint} is not a finite positive number"),
            TrackerError::NonFiniteModel => write!(f, "the model is not finite at this state (A(x), B(x), M, C or G)"),
            TrackerError::NotStabilizable => write!(
                f,
                "no stabilizing Riccati solution: (A(x), B(x)) is not stabilizable or (A, Q) not detectable here"
            ),
            TrackerError::NoConvergence => write!(
                f,
                "the Riccati solve did not settle within the iteration bounds (Options::max_doublings)"
            ),
            TrackerError::NonFiniteTorque => write!(f, "the computed torque is not finite"),
        }
    }
}

impl From<SolveError> for TrackerError {
    fn from(e: SolveError) -> Self {
        match e {
            // An iteration that settled on a matrix that does not solve the
            // equation, or is not positive semi-definite, met a pencil whose
            // stable subspace is not the graph of a matrix: no stabilizing
            // solution exists.
            SolveError::Singular | SolveError::NotStabilizing | SolveError::Residual(_) => {
                TrackerError::NotStabilizable
            }
            SolveError::NoConvergence => TrackerError::NoConvergence,
        }
    }
}

/// An optimal tracking controller for the arm `A` (`N` joints, state size
/// `NS = 2N`, `NR = NS(NS+1)/2` packed Riccati entries), run at a fixed or
/// varying rate by calling [`Tracker::step`] once per tick.
#[derive(Clone, Debug)]
pub struct Tracker<A, const N: usize, const NS: usize, const NR: usize>
where
    A: Arm<N, NS, NR>,
{
    params: A::Params,
    options: Options<N>,
    q: Mat<NS, NS>,
    r: Mat<N, N>,
    r_inv: Mat<N, N>,
    /// the current Riccati matrix (for `Discrete`, the last tick's DARE solution)
    s: Mat<NS, NS>,
    ticks: u64,
    arm: PhantomData<A>,
}

fn check_state<const NS: usize>(x: &[f64; NS]) -> Result<(), TrackerError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(TrackerError::NonFiniteState { index }),
        None => Ok(()),
    }
}

impl<A, const N: usize, const NS: usize, const NR: usize> Tracker<A, N, NS, NR>
where
    A: Arm<N, NS, NR>,
{
    /// A tracker starting at `x0`, with S(0) the stabilizing solution of the
    /// continuous algebraic Riccati equation of A(x0), B(x0).
    pub fn new(
        _arm: A,
        params: A::Params,
        x0: &[f64; NS],
        options: Options<N>,
    ) -> Result<Self, TrackerError> {
        if N * 2 != NS || NS * (NS + 1) / 2 != NR {
            // sizes that no generated module has; the trait's impls come from `arm!`
            return Err(TrackerError::NonFiniteModel);
        }
        if let Some(lim) = options.torque_limit {
            if let Some(joint) = lim.iter().position(|l| !(l.is_finite() && *l > 0.0)) {
                return Err(TrackerError::BadTorqueLimit { joint });
            }
        }
        check_state(x0)?;
        let (q, r) = A::weight_matrices(&params);
        if !is_positive(&q, false) {
            return Err(TrackerError::BadWeight("Q"));
        }
        if !is_positive(&r, true)
            || r.iter()
                .flatten()
                .any(|v| v.abs() < f64::MIN_POSITIVE && *v != 0.0)
        {
            return Err(TrackerError::BadWeight("R"));
        }
        let r_inv = Lu::new(r)
            .ok_or(TrackerError::BadWeight("R"))?
            .solve(&identity::<N>());
        if !all_finite(&r_inv) {
            return Err(TrackerError::BadWeight("R"));
        }
        let mut t = Tracker {
            params,
            options,
            q,
            r,
            r_inv,
            s: zeros(),
            ticks: 0,
            arm: PhantomData,
        };
        let (a, b) = t.model(x0)?;
        let g = t.input_weight(&b);
        t.s = riccati::care_bounded(&a, &g, &q, options.max_doublings)?;
        Ok(t)
    }

    /// One control tick at state `x` and reference `reference`, `dt` seconds
    /// after the previous tick (the hold time of the returned torque, for
    /// [`Mode::Discrete`] and [`Mode::Flow`]). On error nothing changes.
    pub fn step(
        &mut self,
        x: &[f64; NS],
        reference: &Reference<N, NS>,
        dt: f64,
    ) -> Result<Step<N>, TrackerError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(TrackerError::BadTimeStep(dt));
        }
        check_state(x)?;
        if let Some(index) = reference
            .x
            .iter()
            .chain(&reference.qdd)
            .position(|v| !v.is_finite())
        {
            return Err(TrackerError::NonFiniteReference { index });
        }
        let (a, b) = self.model(x)?;
        let g = self.input_weight(&b);
        let p = &self.params;
        let (s_next, mut u) = match self.options.mode {
            Mode::Flow => {
                let sd = A::riccati_rhs(p, x, &pack::<NS, NR>(&self.s));
                // riccati_rhs is eq. 21, Ṡ = −F(S); the flow is Ṡ = +F(S)
                let f = scale(&unpack::<NS, NR>(&sd), -1.0);
                if !all_finite(&f) {
                    return Err(TrackerError::NonFiniteModel);
                }
                let s = riccati::flow_step::<NS, NR>(&a, &g, &self.s, &f, dt)?;
                let u = A::control(p, x, &reference.x, &pack::<NS, NR>(&s));
                (s, u)
            }
            Mode::Sdre => {
                let warm = riccati::newton_kleinman::<NS, NR>(
                    &a,
                    &g,
                    &self.q,
                    self.s,
                    self.options.max_newton,
                );
                let s = match warm {
                    Ok(s) => s,
                    Err(_) => riccati::care_bounded(&a, &g, &self.q, self.options.max_doublings)?,
                };
                let u = A::control(p, x, &reference.x, &pack::<NS, NR>(&s));
                (s, u)
            }
            Mode::Discrete => {
                let (ad, gamma) = riccati::zoh(&a, dt).ok_or(TrackerError::NonFiniteModel)?;
                let bd = mul(&gamma, &b);
                let rd_inv = scale(&self.r_inv, 1.0 / dt);
                let mut gd = mul(&mul(&bd, &rd_inv), &transpose(&bd));
                symmetrize(&mut gd);
                let qd = scale(&self.q, dt);
                let rd = scale(&self.r, dt);
                let xd = if self.options.max_newton > 0 {
                    // warm start from the last tick's X (or the CARE solution at x0)
                    match riccati::dare_newton::<NS, NR, N>(
                        &ad,
                        &bd,
                        &qd,
                        &rd,
                        &gd,
                        self.s,
                        self.options.max_newton,
                    ) {
                        Ok(x) => x,
                        Err(_) => riccati::dare_bounded(&ad, &gd, &qd, self.options.max_doublings)?,
                    }
                } else {
                    riccati::dare_bounded(&ad, &gd, &qd, self.options.max_doublings)?
                };
                // K = (R dt + BdᵀXBd)⁻¹ BdᵀXAd
                let btx = tmul(&bd, &xd);
                let mut lhs = rd;
                let btxb = mul(&btx, &bd);
                for i in 0..N {
                    for j in 0..N {
                        lhs[i][j] += btxb[i][j];
                    }
                }
                let k = Lu::new(lhs)
                    .ok_or(TrackerError::NotStabilizable)?
                    .solve(&mul(&btx, &ad));
                let gq = A::gravity(p, &split::<N, NS>(x).0);
                let mut u = gq;
                for i in 0..N {
                    for j in 0..NS {
                        u[i] -= k[i][j] * (x[j] - reference.x[j]);
                    }
                }
                (xd, u)
            }
        };
        if self.options.feedforward {
            let (q, dq) = split::<N, NS>(x);
            let (_, dq_d) = split::<N, NS>(&reference.x);
            let m_a = A::mass_times(p, &q, &reference.qdd);
            let c_v = A::coriolis_times(p, &q, &dq, &dq_d);
            for i in 0..N {
                u[i] += m_a[i] + c_v[i];
            }
        }
        if u.iter().any(|v| !v.is_finite()) || !all_finite(&s_next) {
            return Err(TrackerError::NonFiniteTorque);
        }
        let mut saturated_joints = [false; N];
        if let Some(lim) = self.options.torque_limit {
            for i in 0..N {
                if u[i].abs() > lim[i] {
                    u[i] = lim[i].copysign(u[i]);
                    saturated_joints[i] = true;
                }
            }
        }
        self.s = s_next;
        self.ticks += 1;
        Ok(Step {
            u,
            saturated: saturated_joints.iter().any(|&s| s),
            saturated_joints,
        })
    }

    /// The current Riccati matrix, packed as the generated code packs it
    /// (for [`Mode::Discrete`]: the last tick's DARE solution X, which with
    /// the weights Q·dt, R·dt tends to the continuous S as dt → 0).
    pub fn riccati_packed(&self) -> [f64; NR] {
        pack::<NS, NR>(&self.s)
    }

    /// The current Riccati matrix, full.
    pub fn riccati_matrix(&self) -> [[f64; NS]; NS] {
        self.s
    }

    /// The parameters in use.
    pub fn params(&self) -> &A::Params {
        &self.params
    }

    /// The options in use.
    pub fn options(&self) -> &Options<N> {
        &self.options
    }

    /// Ticks taken so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    fn model(&self, x: &[f64; NS]) -> Result<(Mat<NS, NS>, Mat<NS, N>), TrackerError> {
        let (a, b) = A::state_matrices(&self.params, x);
        if all_finite(&a) && all_finite(&b) {
            Ok((a, b))
        } else {
            Err(TrackerError::NonFiniteModel)
        }
    }

    /// B R⁻¹ Bᵀ.
    fn input_weight(&self, b: &Mat<NS, N>) -> Mat<NS, NS> {
        let mut g = mul(&mul(b, &self.r_inv), &transpose(b));
        symmetrize(&mut g);
        g
    }
}

fn split<const N: usize, const NS: usize>(x: &[f64; NS]) -> ([f64; N], [f64; N]) {
    let mut q = [0.0; N];
    let mut dq = [0.0; N];
    for i in 0..N {
        q[i] = x[i];
        dq[i] = x.get(N + i).copied().unwrap_or(0.0);
    }
    (q, dq)
}
