//! The tracker: validation, the three modes, feedforward and saturation.

use core::fmt;
use core::iter;
use core::marker::PhantomData;

use crate::certify;
use crate::linalg::{
    all_finite, balance_hamiltonian_in_place, identity, is_positive, mul, mul_into, pack, scale,
    symmetrize, tmul_into, transpose, zeros, KeptLu, Lu, Mat,
};
use crate::real::Real;
use crate::riccati::{self, FlowShift, SolveError};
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

impl Mode {
    /// The mode's name on command lines and in reports (`discrete`,
    /// `sdre`, `flow`).
    pub fn name(self) -> &'static str {
        match self {
            Mode::Flow => "flow",
            Mode::Sdre => "sdre",
            Mode::Discrete => "discrete",
        }
    }
}

/// Where a tick's Newton iteration ([`Mode::Sdre`], [`Mode::Discrete`])
/// starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WarmStart {
    /// From the last tick's solution.
    Previous,
    /// From the extrapolation of the last ticks' solutions to this tick:
    /// the parabola 3S_k − 3S_(k−1) + S_(k−2) through the last three, the
    /// line 2S_k − S_(k−1) when only two are at hand, each only over ticks
    /// of this tick's dt and parameters, none degraded; else from the
    /// previous solution. Along a smooth path S(x(t)) is smooth in t, so the
    /// parabola is off by O(dt³) where the previous solution is off by
    /// O(dt): on the Panda at 1 kHz the first Newton step changes S by
    /// about 4e-10 relative instead of 2e-4, and the tick ends after one
    /// step instead of two or three (`examples/tick_bench.rs` counts them).
    /// The stopping rule is the same for both; the error left after the
    /// last step is quadratic in that step's change, so it is smaller too.
    /// When Newton fails from the extrapolation it is run again from the
    /// previous solution before the doubling algorithm is tried.
    Extrapolated,
}

/// Largest [`Options::max_doublings`] a tracker uses: larger values are
/// treated as this, so no tick runs unbounded whatever is passed.
pub const MAX_DOUBLINGS: usize = 64;

/// Largest [`Options::max_newton`] a tracker uses (larger values count as this).
pub const MAX_NEWTON: usize = 16;

/// The default [`Options::observer`] bandwidth, rad/s.
pub const DEFAULT_OBSERVER_BANDWIDTH: f64 = 100.0;

/// Tracker settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options<const N: usize, T = f64> {
    /// How S is kept (default [`Mode::Discrete`]).
    pub mode: Mode,
    /// Add M(q) q̈_d + C(q, q̇) q̇_d to u (default true). Off: u is eq. 33.
    pub feedforward: bool,
    /// Symmetric torque limits |uᵢ| ≤ limitᵢ (each > 0), or none.
    pub torque_limit: Option<[T; N]>,
    /// Most doubling steps per Riccati solve (default and cap
    /// [`MAX_DOUBLINGS`] = 64). Each squares the convergence factor; this
    /// bounds the work of one tick ([`Tracker::flop_bound`]).
    pub max_doublings: usize,
    /// Most Newton steps per tick (Newton–Kleinman in [`Mode::Sdre`],
    /// Hewer in [`Mode::Discrete`]) before the doubling algorithm is used
    /// instead (default 6, cap [`MAX_NEWTON`] = 16; 0 means the doubling
    /// algorithm alone, in `Discrete` and `Sdre`).
    pub max_newton: usize,
    /// The disturbance observer's bandwidth in rad/s, or none (default
    /// `Some(`[`DEFAULT_OBSERVER_BANDWIDTH`]`)`). The observer estimates the
    /// torque the model misses (an unknown payload, friction, a contact;
    /// [`Step::disturbance`]) from the motion and the torque applied over
    /// the previous tick, and u subtracts it. See [`Tracker::step`].
    pub observer: Option<T>,
    /// Where each tick's Newton iteration starts (default
    /// [`WarmStart::Extrapolated`]).
    pub warm_start: WarmStart,
    /// Most consecutive degraded ticks (default 20; see [`Step::degraded`]):
    /// the next one is an error instead.
    pub max_degraded: u32,
    /// Joint ranges `[lower, upper]` (lower < upper; ±∞ for none) that the
    /// reference is checked against ([`Step::reference_beyond`]), or none.
    pub position_limit: Option<[[T; 2]; N]>,
    /// Joint speed limits |q̇_d,i| ≤ limitᵢ (each > 0; +∞ for none) that
    /// the reference is checked against, or none.
    pub velocity_limit: Option<[T; N]>,
}

impl<const N: usize, T: Real> Default for Options<N, T> {
    fn default() -> Self {
        Options {
            mode: Mode::Discrete,
            feedforward: true,
            torque_limit: None,
            max_doublings: MAX_DOUBLINGS,
            max_newton: 6,
            warm_start: WarmStart::Extrapolated,
            observer: Some(T::of(DEFAULT_OBSERVER_BANDWIDTH)),
            max_degraded: 20,
            position_limit: None,
            velocity_limit: None,
        }
    }
}

impl<const N: usize, T: Real> Options<N, T> {
    /// These options with the module's own limits (its `EFFORT_LIMIT`,
    /// `VELOCITY_LIMIT` and `POSITION_LIMIT`, from the arm file's
    /// `effort_limit`, `velocity_limit` and `position_limit`, which the URDF
    /// importer fills from `<limit>`): the effort limits become
    /// [`Options::torque_limit`], the others the reference checks. A limit
    /// the module does not have leaves the option as it was.
    ///
    /// Not the default, deliberately: saturating at the actuator's rating
    /// changes the closed loop that the Riccati gain was designed for, and
    /// the limits in real URDFs are sometimes placeholders (0, 1000, a
    /// simulator's); the caller says when they are the hardware's.
    ///
    /// `Options::default().with_module_limits(Panda)`, `Panda` the type of
    /// [`arm!`](crate::arm).
    pub fn with_module_limits<A, const NS: usize, const NR: usize>(mut self, _arm: A) -> Self
    where
        A: Arm<N, NS, NR, Real = T>,
    {
        if let Some(l) = A::EFFORT_LIMIT {
            self.torque_limit = Some(l);
        }
        if let Some(l) = A::VELOCITY_LIMIT {
            self.velocity_limit = Some(l);
        }
        if let Some(l) = A::POSITION_LIMIT {
            self.position_limit = Some(l);
        }
        self
    }
    /// The doubling bound in use: `max_doublings` capped at [`MAX_DOUBLINGS`].
    pub fn doublings(&self) -> usize {
        self.max_doublings.min(MAX_DOUBLINGS)
    }
    /// The Newton bound in use: `max_newton` capped at [`MAX_NEWTON`].
    pub fn newton(&self) -> usize {
        self.max_newton.min(MAX_NEWTON)
    }
}

/// The reference at this instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<const N: usize, const NS: usize, T = f64> {
    /// x_d = [q_d, q̇_d].
    pub x: [T; NS],
    /// q̈_d (read only with [`Options::feedforward`]).
    pub qdd: [T; N],
}

/// The result of one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step<const N: usize, T = f64> {
    /// The torque to apply until the next tick (after saturation).
    pub u: [T; N],
    /// Whether any joint was saturated.
    pub saturated: bool,
    /// Which joints were saturated.
    pub saturated_joints: [bool; N],
    /// `Some(why)` when this tick's Riccati solve failed (or its gain could
    /// not be proven stabilizing) and u was computed with the last good
    /// gain, at the current state, instead. After
    /// [`Options::max_degraded`] consecutive degraded ticks the next such
    /// tick returns `why` as the error.
    pub degraded: Option<TrackerError>,
    /// The observer's estimate of the torque the model misses, τ̂ = M q̈ +
    /// C q̇ + G − τ over the last tick (zeros without [`Options::observer`]
    /// and on the first tick). u includes −τ̂. A norm far above its usual
    /// level is the standard collision signal of the momentum observer.
    pub disturbance: [T; N],
    /// `Some((joint, limit))` when this tick's reference leaves a limit of
    /// [`Options::position_limit`] or [`Options::velocity_limit`]: the first
    /// such joint, its position checked before its speed. The tracker still
    /// tracks it; what to do (clamp the reference, slow the trajectory,
    /// stop) is the caller's decision.
    pub reference_beyond: Option<(usize, Limit)>,
    /// The Newton steps this tick's solve took ([`Mode::Sdre`],
    /// [`Mode::Discrete`], counting a failed attempt's; 0 in [`Mode::Flow`]
    /// and with `max_newton` 0).
    pub newton_steps: u32,
    /// The chord steps this tick's [`Mode::Discrete`] or [`Mode::Sdre`]
    /// solve took from the factorization kept from an earlier tick's
    /// Newton step (arms of up to 3 joints, whose Stein and Lyapunov
    /// equations are solved in the packed unknowns; f64 only): a warm tick
    /// that settles by them takes no Newton step.
    pub chord_steps: u32,
    /// [`Mode::Flow`]: whether the flow's step from the last S could not be
    /// proven stabilizing at this state, so S restarted at this tick's
    /// stabilizing CARE solution (the S that [`Tracker::new`] takes at this
    /// state) and the flow goes on from there. A state far from the one S
    /// was solved at (a tracker made at x0 = 0 and first stepped at the
    /// arm's real pose, or a jump of the state) can need it; without it such
    /// a flow kept the S it could not step from and failed for good after
    /// [`Options::max_degraded`] ticks. Always false in the other modes,
    /// whose solves start from their CARE or DARE solution when the warm
    /// start fails.
    pub flow_restarted: bool,
}

/// A joint limit that a reference can leave ([`Step::reference_beyond`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// q_d outside `[lower, upper]`
    Position,
    /// |q̇_d| above the speed limit
    Velocity,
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
        /// index into x_d, then q̈_d (index STATE + j is q̈_d\[j\])
        index: usize,
    },
    /// Q is not symmetric positive semi-definite (`"Q"`) or R not symmetric
    /// positive definite (`"R"`), or not finite.
    BadWeight(&'static str),
    /// A torque limit is not a positive number (NaN or ≤ 0; +∞ is no limit).
    BadTorqueLimit {
        /// joint index
        joint: usize,
    },
    /// A position limit has lower ≥ upper (or a NaN), or a velocity limit is
    /// not a positive number.
    BadJointLimit {
        /// joint index
        joint: usize,
    },
    /// The model's A(x), B(x), M, C or G is not finite at this state and
    /// these parameters.
    NonFiniteModel,
    /// No gain that provably stabilizes A(x), B(x) was found: (A(x), B(x))
    /// is not stabilizable, (A, Q) is not detectable (an unstable or
    /// marginal mode without weight in Q), a matrix met in the solve is
    /// singular, or the solution failed its checks (positive
    /// semi-definite, residual, closed-loop stability certificate).
    NotStabilizable,
    /// The Riccati solve did not settle within the iteration bounds of
    /// [`Options`] (or, with generous bounds, eigenvalues of the closed
    /// loop lie on or extremely near the stability boundary).
    NoConvergence,
    /// The computed torque is not finite.
    NonFiniteTorque,
    /// The observer bandwidth is not a finite positive number.
    BadObserver,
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
            TrackerError::BadTorqueLimit { joint } => write!(f, "torque limit of joint {joint} is not a positive number (+inf for none)"),
            TrackerError::BadJointLimit { joint } => write!(f, "joint {joint}: a position limit has lower >= upper, or a velocity limit is not a positive number"),
            TrackerError::NonFiniteModel => write!(f, "the model is not finite at this state (A(x), B(x), M, C or G)"),
            TrackerError::NotStabilizable => write!(
                f,
                "no stabilizing Riccati solution: (A(x), B(x)) is not stabilizable or (A, Q) not detectable here"
            ),
            TrackerError::NoConvergence => write!(
                f,
                "the Riccati solve did not settle within the iteration bounds (Options::max_doublings, max_newton)"
            ),
            TrackerError::NonFiniteTorque => write!(f, "the computed torque is not finite"),
            TrackerError::BadObserver => write!(f, "the observer bandwidth is not a finite positive number"),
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
            SolveError::NonFinite => TrackerError::NonFiniteModel,
        }
    }
}

/// An optimal tracking controller for the arm `A` (`N` joints, state size
/// `NS = 2N`, `NR = NS(NS+1)/2` packed Riccati entries), run at a fixed or
/// varying rate by calling [`Tracker::step`] once per tick.
#[derive(Clone)]
pub struct Tracker<A, const N: usize, const NS: usize, const NR: usize>
where
    A: Arm<N, NS, NR>,
{
    params: A::Params,
    options: Options<N, A::Real>,
    q: Mat<A::Real, NS, NS>,
    r: Mat<A::Real, N, N>,
    r_inv: Mat<A::Real, N, N>,
    /// the current Riccati matrix (for `Discrete`, the last tick's DARE solution)
    s: Mat<A::Real, NS, NS>,
    /// the last gain proven stabilizing (u = G − K x̃ + feedforward)
    k: Mat<A::Real, N, NS>,
    /// consecutive degraded ticks up to now
    degraded_run: u32,
    /// whether S is not the last tick's solution for these parameters (at
    /// `new`, after `set_params` or a degraded tick): the warm start is far
    fresh: bool,
    /// the solutions of the two ticks before the last one (the newer at
    /// `history[1]` when `newest_second`, else at `history[0]`), each with the time from it to the next solution, that
    /// [`WarmStart::Extrapolated`] extrapolates from (kept only while no
    /// tick was degraded and the parameters did not change)
    history: [Past<A::Real, NS>; 2],
    /// whether `history[1]` is the newer (a new solution takes the older's
    /// place, so a tick moves one matrix, not two)
    newest_second: bool,
    /// the observer's last state and applied (saturated) torque
    observed: Option<Observed<A::Real, N, NS>>,
    /// the observer's disturbance estimate
    disturbance: [A::Real; N],
    ticks: u64,

    /// the packed Stein (or Lyapunov) operator's factorization of the last
    /// full Newton step, for the chord steps of the next ticks, with the
    /// balancing and dt it was formed in
    kept: KeptLu<A::Real>,
    kept_at: ([A::Real; NS], A::Real),
    /// the last solved tick's balancing D, where the next one's starts
    balanced_d: [A::Real; NS],
    /// where a tick's Newton steps factor (scratch: swapped with `kept`
    /// when the tick succeeds, so that no factorization is copied or
    /// passed by value)
    kept_next: KeptLu<A::Real>,
    /// the flow's Smith shift, kept from tick to tick ([`Mode::Flow`]'s
    /// `riccati::flow_step`)
    flow_shift: Option<FlowShift<A::Real>>,
    arm: PhantomData<A>,
}

/// Every field but the factorization stores: a cache, one of them scratch
/// that a failed tick may have written (so that the output would change
/// where the tracker does not), and 2 × 441 numbers; only the size of the
/// kept one is shown.
impl<A, const N: usize, const NS: usize, const NR: usize> fmt::Debug for Tracker<A, N, NS, NR>
where
    A: Arm<N, NS, NR> + fmt::Debug,
    A::Params: fmt::Debug,
{
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Tracker")
            .field("params", &self.params)
            .field("options", &self.options)
            .field("q", &self.q)
            .field("r", &self.r)
            .field("r_inv", &self.r_inv)
            .field("s", &self.s)
            .field("k", &self.k)
            .field("degraded_run", &self.degraded_run)
            .field("fresh", &self.fresh)
            .field("history", &self.history)
            .field("newest_second", &self.newest_second)
            .field("observed", &self.observed)
            .field("disturbance", &self.disturbance)
            .field("ticks", &self.ticks)
            .field("kept_unknowns", &self.kept.size())
            .field("flow_shift", &self.flow_shift)
            .finish_non_exhaustive()
    }
}

/// A tick's certified Riccati matrix, gain and torque (before feedforward
/// and observer).
type Solved<T, const N: usize, const NS: usize> = (Mat<T, NS, NS>, Mat<T, N, NS>, [T; N]);

/// What a tick's solve did besides its result: the Newton and chord steps
/// it took, and, when its last full Newton step left a factorization in
/// `Tracker::kept_next` (which the tick makes the kept one when it
/// succeeds), the balancing it was formed in.
struct Work<T, const NS: usize> {
    newton: u32,
    chord: u32,
    refactored: Option<[T; NS]>,
    /// The flow's Smith shift after this tick (`Tracker::flow_shift`).
    shift: Option<FlowShift<T>>,
    /// This tick's balancing D (`Tracker::balanced_d` once it succeeds).
    balanced: Option<[T; NS]>,
    /// Whether the flow restarted at this tick's CARE solution
    /// (`Step::flow_restarted`).
    restarted: bool,
}

/// A past tick's Riccati solution and the time from it to the next tick.
type Past<T, const NS: usize> = Option<(Mat<T, NS, NS>, T)>;

/// The observer's last state and applied torque.
type Observed<T, const N: usize, const NS: usize> = ([T; NS], [T; N]);

fn check_state<T: Real, const NS: usize>(x: &[T; NS]) -> Result<(), TrackerError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(TrackerError::NonFiniteState { index }),
        None => Ok(()),
    }
}

/// The weights Q, R (validated) and R⁻¹ of `params`.
type Weights<T, const N: usize, const NS: usize> = (Mat<T, NS, NS>, Mat<T, N, N>, Mat<T, N, N>);

fn weights<A, T: Real, const N: usize, const NS: usize, const NR: usize>(
    params: &A::Params,
) -> Result<Weights<T, N, NS>, TrackerError>
where
    A: Arm<N, NS, NR, Real = T>,
{
    let (q, r) = A::weight_matrices(params);
    if !is_positive(&q, false) {
        return Err(TrackerError::BadWeight("Q"));
    }
    if !is_positive(&r, true)
        || r.iter()
            .flatten()
            .any(|v| v.abs() < T::MIN_POSITIVE && *v != T::ZERO)
    {
        return Err(TrackerError::BadWeight("R"));
    }
    let r_inv = Lu::new(r)
        .ok_or(TrackerError::BadWeight("R"))?
        .solve(&identity::<T, N>());
    if !all_finite(&r_inv) {
        return Err(TrackerError::BadWeight("R"));
    }
    Ok((q, r, r_inv))
}

/// A(x), B(x), Q in the coordinates x_b = D⁻¹x of a balancing similarity
/// D of the Hamiltonian ([`balance_hamiltonian_in_place`], from the last tick's D):
/// A_b = D⁻¹AD, B_b = D⁻¹B, Q_b = DQD, G_b = B_b R⁻¹ B_bᵀ. Every mode
/// balances so; the continuous ones solve with G_b, the discrete one only
/// measures G (it forms its Gd from the held B, and only when it runs the
/// doubling), since A alone does not measure an arm near rest. A Riccati
/// matrix maps as S_b = DSD, a gain as K = K_b D⁻¹. D is a power of two
/// per state, so the maps are exact.
struct Balanced<T, const N: usize, const NS: usize> {
    d: [T; NS],
    a: Mat<T, NS, NS>,
    b: Mat<T, NS, N>,
    g: Mat<T, NS, NS>,
    q: Mat<T, NS, NS>,
}

impl<T: Real, const N: usize, const NS: usize> Balanced<T, N, NS> {
    fn new(
        a: &Mat<T, NS, NS>,
        b: &Mat<T, NS, N>,
        q: &Mat<T, NS, NS>,
        r_inv: &Mat<T, N, N>,
        start: &[T; NS],
    ) -> Self {
        // G = B R⁻¹ Bᵀ before the balancing, which measures it; D's entries
        // are powers of two, so G_b = D⁻¹GD⁻¹ is what B_b R⁻¹ B_bᵀ would give.
        // The balancing leaves A_b, G_b and Q_b formed, in the fields of
        // the value returned (locals moved into it were copies a tick)
        let mut bal = Balanced {
            d: [T::ONE; NS],
            a: *a,
            b: *b,
            g: mul(&mul(b, r_inv), &transpose(b)),
            q: *q,
        };
        symmetrize(&mut bal.g);
        bal.d = balance_hamiltonian_in_place(&mut bal.a, &mut bal.g, &mut bal.q, start);
        // D's reciprocals are exact, and a product with one is the quotient
        // (no division per entry)
        for (r, di) in bal.b.iter_mut().zip(&bal.d) {
            let inv = T::ONE / *di;
            for v in r.iter_mut() {
                *v *= inv;
            }
        }
        bal
    }

    /// S_b = D S D.
    fn to_balanced(&self, s: &Mat<T, NS, NS>) -> Mat<T, NS, NS> {
        let mut out = *s;
        for i in 0..NS {
            for j in 0..NS {
                out[i][j] *= self.d[i] * self.d[j];
            }
        }
        out
    }

    /// S = D⁻¹ S_b D⁻¹ (by the exact reciprocals of D's powers of two).
    fn to_original(&self, s: &Mat<T, NS, NS>) -> Mat<T, NS, NS> {
        let mut out = *s;
        self.to_original_in_place(&mut out);
        out
    }

    /// [`Balanced::to_original`] in place of S_b.
    fn to_original_in_place(&self, s: &mut Mat<T, NS, NS>) {
        let d_inv = self.d.map(|v| T::ONE / v);
        for i in 0..NS {
            for j in 0..NS {
                s[i][j] *= d_inv[i] * d_inv[j];
            }
        }
    }

    /// The CARE solution from scratch (the doubling, then Newton steps:
    /// [`riccati::care_polished`]), certified and mapped back as
    /// [`Balanced::continuous`]: `Tracker::new`'s S(0), the fallback of
    /// `Sdre` and the restart of `Flow`.
    fn care_from_scratch<const NR: usize>(
        &self,
        b: &Mat<T, NS, N>,
        r_inv: &Mat<T, N, N>,
        doublings: usize,
    ) -> Result<(Mat<T, NS, NS>, Mat<T, N, NS>), TrackerError> {
        let sb = riccati::care_polished::<T, NS, NR>(&self.a, &self.g, &self.q, doublings)?;
        self.continuous(sb, b, r_inv)
    }

    /// The continuous solution S_b: certified (A_b − G_b S_b Hurwitz) and
    /// mapped back, with its gain K = R⁻¹BᵀS. `s_definite`: S_b ≻ 0 is
    /// proven already ([`certify::definite`]).
    fn continuous(
        &self,
        (mut sb, s_definite): (Mat<T, NS, NS>, bool),
        b: &Mat<T, NS, N>,
        r_inv: &Mat<T, N, N>,
    ) -> Result<(Mat<T, NS, NS>, Mat<T, N, NS>), TrackerError> {
        // Ac = A − G S in place of G S, S mapped back in place of S_b, each
        // product formed where it is kept: every matrix returned by value
        // or copied here was a call to `memcpy` (the Panda's 14 × 14)
        let mut ac = zeros::<T, NS, NS>();
        mul_into(&self.g, &sb, &mut ac);
        for (r, ar) in ac.iter_mut().zip(&self.a) {
            for (x, &a) in r.iter_mut().zip(ar) {
                *x = a - *x;
            }
        }
        if !certify::hurwitz(&ac, &sb, s_definite) {
            return Err(TrackerError::NotStabilizable);
        }
        self.to_original_in_place(&mut sb);
        let mut bts = zeros::<T, N, NS>();
        tmul_into(b, &sb, &mut bts);
        let mut k = zeros::<T, N, NS>();
        mul_into(r_inv, &bts, &mut k);
        Ok((sb, k))
    }
}

impl<A, T, const N: usize, const NS: usize, const NR: usize> Tracker<A, N, NS, NR>
where
    A: Arm<N, NS, NR, Real = T>,
    T: Real,
{
    /// A tracker starting at `x0`, with S(0) the stabilizing solution of the
    /// continuous algebraic Riccati equation of A(x0), B(x0), proven
    /// stabilizing (see [`Tracker::step`]); its gain is the first "last good
    /// gain". Fails, with nothing to fall back on, when no such solution is
    /// found.
    pub fn new(
        _arm: A,
        params: A::Params,
        x0: &[T; NS],
        options: Options<N, T>,
    ) -> Result<Self, TrackerError> {
        if N * 2 != NS || NS * (NS + 1) / 2 != NR {
            // sizes that no generated module has; the trait's impls come from `arm!`
            return Err(TrackerError::NonFiniteModel);
        }
        if let Some(lim) = options.torque_limit {
            if let Some(joint) = lim.iter().position(|l| l.is_nan() || *l <= T::ZERO) {
                return Err(TrackerError::BadTorqueLimit { joint });
            }
        }
        if let Some(lim) = options.position_limit {
            if let Some(joint) = lim
                .iter()
                .position(|[lo, hi]| lo.is_nan() || hi.is_nan() || lo >= hi)
            {
                return Err(TrackerError::BadJointLimit { joint });
            }
        }
        if let Some(lim) = options.velocity_limit {
            if let Some(joint) = lim.iter().position(|l| l.is_nan() || *l <= T::ZERO) {
                return Err(TrackerError::BadJointLimit { joint });
            }
        }
        if let Some(bw) = options.observer {
            if !(bw.is_finite() && bw > T::ZERO) {
                return Err(TrackerError::BadObserver);
            }
        }
        check_state(x0)?;
        let (q, r, r_inv) = weights::<A, T, N, NS, NR>(&params)?;
        let (a, b) = model::<A, T, N, NS, NR>(&params, x0)?;
        let bal = Balanced::new(&a, &b, &q, &r_inv, &[T::ONE; NS]);
        let (s, k) = bal.care_from_scratch::<NR>(&b, &r_inv, options.doublings())?;
        // the tracker built last, in place (a local moved into the result
        // took one more stack slot of its size)
        Ok(Tracker {
            params,
            options,
            q,
            r,
            r_inv,
            s,
            k,
            degraded_run: 0,
            fresh: true,
            history: [None, None],
            newest_second: false,
            observed: None,
            disturbance: [T::ZERO; N],
            ticks: 0,
            kept: KeptLu::none(),
            balanced_d: bal.d,
            kept_at: ([T::ZERO; NS], T::ZERO),
            kept_next: KeptLu::none(),
            flow_shift: None,
            arm: PhantomData,
        })
    }

    /// One control tick at state `x` and reference `reference`, `dt` seconds
    /// after the previous tick (the hold time of the returned torque, for
    /// [`Mode::Discrete`] and [`Mode::Flow`]). On error nothing changes.
    ///
    /// **No unproven gain.** Every gain is checked before use against the
    /// model it was designed for: A − BK Hurwitz (`Flow`, `Sdre`) or
    /// ρ(Ad − Bd K) < 1 (`Discrete`), by a Lyapunov certificate formed from
    /// the Riccati solution and the gain itself, else by repeated squaring
    /// (the module docs of `certify` in the source give the proofs). The
    /// solves run in the coordinates of a diagonal balancing of A(x), so
    /// badly scaled states get the accuracy of well-scaled ones.
    ///
    /// **Degraded ticks.** When the solve fails or is not certified, u is
    /// computed with the last good gain at the current state and
    /// [`Step::degraded`] says why; S keeps its last good value as the next
    /// warm start. [`Options::max_degraded`] consecutive such ticks, and
    /// then the error is returned.
    ///
    /// **Observer.** With [`Options::observer`] (bandwidth ω_o), the
    /// generalized-momentum observer of De Luca and Mattone in its sampled
    /// form: over the tick from (q₀, q̇₀) to (q₁, q̇₁) under the held torque
    /// τ, the model's missing torque is d = M(q̄)(q̇₁ − q̇₀)/dt + C(q̄, v̄)v̄ +
    /// G(q̄) − τ at the midpoint q̄, v̄ (exact to O(dt²); one
    /// [`Arm::inverse_dynamics`], which an `Arm` written by hand gets from
    /// M·v, C·v and G), filtered as τ̂ ← τ̂ + α(d − τ̂),
    /// α = ω_o dt/(1 + ω_o dt), and u = … − τ̂. It assumes the torque of
    /// the previous `Step` (after saturation) was applied. A constant
    /// disturbance is then rejected without steady error, which the
    /// Riccati gain alone cannot do.
    pub fn step(
        &mut self,
        x: &[T; NS],
        reference: &Reference<N, NS, T>,
        dt: T,
    ) -> Result<Step<N, T>, TrackerError> {
        if !(dt.is_finite() && dt > T::ZERO) {
            return Err(TrackerError::BadTimeStep(dt.to_f64()));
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
        // A(x), B(x) where the tick holds them (not moved out of a Result)
        let (a, b) = A::state_matrices(&self.params, x);
        if !(all_finite(&a) && all_finite(&b)) {
            return Err(TrackerError::NonFiniteModel);
        }
        let (q, dq) = split::<T, N, NS>(x);
        let mut work = Work {
            newton: 0,
            chord: 0,
            refactored: None,
            shift: self.flow_shift,
            balanced: None,
            restarted: false,
        };
        let (s_next, k, mut u, degraded) = match self.solve(&a, &b, x, reference, dt, &mut work) {
            Ok((s, k, u)) => (s, k, u, None),
            Err(e @ (TrackerError::NotStabilizable | TrackerError::NoConvergence))
                if self.degraded_run < self.options.max_degraded =>
            {
                (self.s, self.k, self.law(&self.k, x, reference), Some(e))
            }
            Err(e) => return Err(e),
        };
        if self.options.feedforward {
            let ff = self.feedforward(&a, &q, &dq, reference);
            for i in 0..N {
                u[i] += ff[i];
            }
        }
        let disturbance = self.observe(&q, &dq, dt);
        for i in 0..N {
            u[i] -= disturbance[i];
        }
        if u.iter().any(|v| !v.is_finite())
            || !all_finite(&s_next)
            || disturbance.iter().any(|v| !v.is_finite())
        {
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
        if degraded.is_none() && !self.fresh {
            let [first, second] = &mut self.history;
            let older = if self.newest_second { first } else { second };
            *older = Some((self.s, dt));
            self.newest_second = !self.newest_second;
        } else {
            self.history = [None, None];
        }
        self.s = s_next;
        self.k = k;
        if let (None, Some(d)) = (&degraded, work.refactored) {
            core::mem::swap(&mut self.kept, &mut self.kept_next);
            self.kept_at = (d, dt);
        } else if self.fresh || degraded.is_some() || work.chord as usize >= riccati::CHORD_STEPS {
            // a fresh or degraded tick that did not factor anew leaves a
            // factorization from before it; and one whose chord needed all
            // its steps says the kept operator has aged: the next tick
            // factors anew rather than failing its chord steps first
            self.kept.clear();
        }
        // the balancing of a solved tick starts the next one's (a failed or
        // degraded tick's D is not kept: `step` changes nothing on an error)
        if let (None, Some(d)) = (&degraded, work.balanced) {
            self.balanced_d = d;
        }
        self.fresh = degraded.is_some();
        self.flow_shift = work.shift;
        self.degraded_run = if degraded.is_some() {
            self.degraded_run + 1
        } else {
            0
        };
        if self.options.observer.is_some() {
            self.observed = Some((*x, u));
            self.disturbance = disturbance;
        }
        self.ticks += 1;
        let reference_beyond = self.reference_beyond(reference);
        Ok(Step {
            u,
            saturated: saturated_joints.iter().any(|&s| s),
            saturated_joints,
            degraded,
            disturbance,
            reference_beyond,
            newton_steps: work.newton,
            chord_steps: work.chord,
            flow_restarted: work.restarted,
        })
    }

    /// M(q) q̈_d + C(q, q̇) q̇_d, the feedforward: with
    /// [`Arm::A22_IS_MINUS_MINV_C`] as M (q̈_d − A₂₂ q̇_d), A₂₂ = −M⁻¹C the
    /// lower-right block of this tick's A(x), one product with M instead of
    /// it and `coriolis_times` (on the Panda C·v is 3009 operations of the
    /// generated code; A₂₂ q̇_d is N² of ours); else both products.
    fn feedforward(
        &self,
        a: &Mat<T, NS, NS>,
        q: &[T; N],
        dq: &[T; N],
        reference: &Reference<N, NS, T>,
    ) -> [T; N] {
        let p = &self.params;
        let (_, dq_d) = split::<T, N, NS>(&reference.x);
        if A::A22_IS_MINUS_MINV_C {
            let mut acc = reference.qdd;
            for (i, ai) in acc.iter_mut().enumerate() {
                for (j, v) in dq_d.iter().enumerate() {
                    *ai -= a[N + i][N + j] * *v;
                }
            }
            A::mass_times(p, q, &acc)
        } else {
            let m_a = A::mass_times(p, q, &reference.qdd);
            let c_v = A::coriolis_times(p, q, dq, &dq_d);
            core::array::from_fn(|i| m_a[i] + c_v[i])
        }
    }

    /// The observer's new estimate τ̂ at q, q̇ after a tick of dt (zeros
    /// without the observer and on the first tick; see [`Tracker::step`]).
    fn observe(&self, q: &[T; N], dq: &[T; N], dt: T) -> [T; N] {
        let (Some(bw), Some((x0, tau))) = (self.options.observer, &self.observed) else {
            return [T::ZERO; N];
        };
        let p = &self.params;
        let (q0, dq0) = split::<T, N, NS>(x0);
        let mut qm = [T::ZERO; N];
        let mut vm = [T::ZERO; N];
        let mut acc = [T::ZERO; N];
        for i in 0..N {
            qm[i] = T::of(0.5) * (q0[i] + q[i]);
            vm[i] = T::of(0.5) * (dq0[i] + dq[i]);
            acc[i] = (dq[i] - dq0[i]) / dt;
        }
        // M a + C v v + G at the midpoint, in one call (`Arm::inverse_dynamics`)
        let model = A::inverse_dynamics(p, &qm, &vm, &acc);
        let alpha = bw * dt / (T::ONE + bw * dt);
        let mut est = self.disturbance;
        for i in 0..N {
            let d = model[i] - tau[i];
            est[i] += alpha * (d - est[i]);
        }
        est
    }

    /// The first joint whose reference leaves a limit of the options, its
    /// position checked before its speed.
    fn reference_beyond(&self, reference: &Reference<N, NS, T>) -> Option<(usize, Limit)> {
        for i in 0..N {
            let qd = reference.x.get(i).copied().unwrap_or(T::ZERO);
            let vd = reference.x.get(N + i).copied().unwrap_or(T::ZERO);
            let position = self.options.position_limit.map(|l| l[i]);
            let velocity = self.options.velocity_limit.map(|l| l[i]);
            if position.is_some_and(|[lo, hi]| !(lo <= qd && qd <= hi)) {
                return Some((i, Limit::Position));
            } else if velocity.is_some_and(|l| vd.abs() > l) {
                return Some((i, Limit::Velocity));
            }
        }
        None
    }

    /// The first of the Newton iteration's starting points in balanced
    /// coordinates: the extrapolation of [`WarmStart::Extrapolated`] when it
    /// applies. The second is the previous solution (formed only when a
    /// tick needs it).
    fn extrapolated(&self, bal: &Balanced<T, N, NS>, dt: T) -> Option<Mat<T, NS, NS>> {
        let [first, second] = &self.history;
        let ordered = if self.newest_second {
            [second, first]
        } else {
            [first, second]
        };
        let [s1, s2] = ordered.map(|h| match h {
            Some((s, h)) if *h == dt => Some(s),
            _ => None,
        });
        let mut guess = self.s;
        match (self.options.warm_start, s1, s2) {
            (WarmStart::Previous, ..) | (_, None, _) => None,
            (WarmStart::Extrapolated, Some(s1), Some(s2)) => {
                // the parabola through the last three: 3S_k − 3S_(k−1) + S_(k−2)
                for ((g, a), b) in guess
                    .iter_mut()
                    .flatten()
                    .zip(s1.iter().flatten())
                    .zip(s2.iter().flatten())
                {
                    *g = T::of(3.0) * (*g - *a) + *b;
                }
                Some(bal.to_balanced(&guess))
            }
            (WarmStart::Extrapolated, Some(s1), None) => {
                // the line through the last two: 2S_k − S_(k−1)
                for (g, a) in guess.iter_mut().flatten().zip(s1.iter().flatten()) {
                    *g += *g - *a;
                }
                Some(bal.to_balanced(&guess))
            }
        }
    }

    /// This tick's certified S, K and u without feedforward and observer;
    /// adds what it did to `work`.
    fn solve(
        &mut self,
        a: &Mat<T, NS, NS>,
        b: &Mat<T, NS, N>,
        x: &[T; NS],
        reference: &Reference<N, NS, T>,
        dt: T,
        work: &mut Work<T, NS>,
    ) -> Result<Solved<T, N, NS>, TrackerError> {
        let bal = Balanced::new(a, b, &self.q, &self.r_inv, &self.balanced_d);
        work.balanced = Some(bal.d);
        match self.options.mode {
            Mode::Flow => {
                // F(S) from this tick's balanced A, G and Q (not the
                // module's riccati_rhs: see `riccati::flow_step`)
                let warm = bal.to_balanced(&self.s);
                let flowed = riccati::flow_step::<T, N, NS, NR>(
                    &bal.a,
                    &bal.g,
                    &bal.q,
                    &warm,
                    dt,
                    &mut work.shift,
                )
                .map_err(TrackerError::from)
                .and_then(|sb| bal.continuous((sb, certify::definite(&sb)), b, &self.r_inv));
                let (s, k) = match flowed {
                    Ok(sk) => sk,
                    // a step the flow cannot take from S (a state far from
                    // the one S was solved at) restarts it at this tick's
                    // CARE solution, as `Tracker::new` at this state would
                    Err(TrackerError::NotStabilizable | TrackerError::NoConvergence) => {
                        work.shift = None;
                        // reported only once certified (a restart that is
                        // not degrades the tick as any failed solve does)
                        let sk =
                            bal.care_from_scratch::<NR>(b, &self.r_inv, self.options.doublings())?;
                        work.restarted = true;
                        sk
                    }
                    Err(e) => return Err(e),
                };
                // eq. 33's u = G − R⁻¹BᵀS(x − x_d) with this K = R⁻¹BᵀS
                Ok((s, k, self.law(&k, x, reference)))
            }
            Mode::Sdre => {
                let mut certified = Err(TrackerError::NoConvergence);
                let extrapolated = self.extrapolated(&bal, dt);
                // chord steps first, as in `solve_discrete`
                if self.chord_applies(&bal, dt) {
                    let start = extrapolated.unwrap_or_else(|| bal.to_balanced(&self.s));
                    certified = riccati::kleinman_chord::<T, NS, NR>(
                        &bal.a,
                        &bal.g,
                        &bal.q,
                        start,
                        &self.kept,
                        &mut work.chord,
                    )
                    .map_err(TrackerError::from)
                    .and_then(|sb| bal.continuous(sb, b, &self.r_inv));
                }
                if certified.is_err() {
                    self.kept_next.clear();
                    // the extrapolation, then the previous solution
                    let previous = iter::once_with(|| bal.to_balanced(&self.s));
                    for start in extrapolated.into_iter().chain(previous) {
                        let steps = (self.options.newton(), &mut work.newton);
                        certified = riccati::newton_kleinman::<T, NS, NR>(
                            &bal.a,
                            &bal.g,
                            &bal.q,
                            start,
                            steps,
                            Some(&mut self.kept_next),
                        )
                        .map_err(TrackerError::from)
                        .and_then(|sb| bal.continuous(sb, b, &self.r_inv));
                        if certified.is_ok() {
                            work.refactored = self.kept_next.holds(NR).then_some(bal.d);
                            break;
                        }
                    }
                }
                let (s, k) = match certified {
                    Ok(sk) => sk,
                    Err(_) => {
                        bal.care_from_scratch::<NR>(b, &self.r_inv, self.options.doublings())?
                    }
                };
                Ok((s, k, self.law(&k, x, reference)))
            }
            Mode::Discrete => self.solve_discrete(&bal, x, reference, dt, work),
        }
    }

    /// [`Mode::Discrete`]'s solve: the zero-order hold of the balanced
    /// A, B over dt, the DARE by Newton (else doubling), the discrete gain,
    /// certified. Not inlined: its frame (the packed system, the hold,
    /// the gain's products) would otherwise be part of every mode's.
    #[inline(never)]
    fn solve_discrete(
        &mut self,
        bal: &Balanced<T, N, NS>,
        x: &[T; NS],
        reference: &Reference<N, NS, T>,
        dt: T,
        work: &mut Work<T, NS>,
    ) -> Result<Solved<T, N, NS>, TrackerError> {
        // an arm's A by its blocks (`riccati::zoh_arm`), any other densely
        let held = match riccati::arm_state_matrix::<T, N, NS>(&bal.a) {
            Some(d) => riccati::zoh_arm::<T, N, NS>(&bal.a, &d, dt),
            None => riccati::zoh(&bal.a, dt),
        };
        let (ad, gamma) = held.ok_or(TrackerError::NonFiniteModel)?;
        let bd = mul(&gamma, &bal.b);
        let qd = scale(&bal.q, dt);
        let rd = scale(&self.r, dt);
        // the doubling's Gd = Bd (R dt)⁻¹ Bdᵀ, formed only when it runs;
        // its iterate unchecked, and Gd for the check
        let doubling = || {
            let rd_inv = scale(&self.r_inv, T::ONE / dt);
            let mut gd = mul(&mul(&bd, &rd_inv), &transpose(&bd));
            symmetrize(&mut gd);
            riccati::sda(ad, gd, qd, self.options.doublings()).map(|x| (x, gd))
        };
        let tol = if self.fresh {
            T::TOL.dare_fresh
        } else {
            T::TOL.dare_warm
        };
        let steps = self.options.newton();
        // the gain of a checked solution: X, then (K, Ac, X Ac)
        let gain = |xb: Mat<T, NS, NS>| {
            riccati::dare_gain::<T, NS, N>(&ad, &bd, &qd, &rd, &xb).map(|g| (xb, g))
        };
        let mut newton = Err(SolveError::NoConvergence);
        let extrapolated = self.extrapolated(bal, dt);
        // a warm tick in the coordinates and dt of the kept factorization:
        // chord steps from the first start (the extrapolation, else the
        // previous solution), before any Newton step
        if self.chord_applies(bal, dt) {
            let start = extrapolated.unwrap_or_else(|| bal.to_balanced(&self.s));
            newton = riccati::dare_chord::<T, NS, NR, N>(
                &ad,
                &bd,
                &qd,
                &rd,
                start,
                &self.kept,
                &mut work.chord,
            )
            .and_then(gain);
        }
        if newton.is_err() && steps > 0 {
            // warm start from the last ticks' X (or the CARE solution at x0)
            self.kept_next.clear();
            // the extrapolation, then the previous solution
            let previous = iter::once_with(|| bal.to_balanced(&self.s));
            for start in extrapolated.into_iter().chain(previous) {
                newton = riccati::dare_newton::<T, NS, NR, N>(
                    &ad,
                    &bd,
                    &qd,
                    &rd,
                    start,
                    (steps, tol, &mut work.newton),
                    Some(&mut self.kept_next),
                )
                .and_then(gain);
                if newton.is_ok() {
                    work.refactored = self.kept_next.holds(NR).then_some(bal.d);
                    break;
                }
            }
        }
        // K_b = (R dt + BdᵀXBd)⁻¹ BdᵀXAd, in balanced coordinates
        let (xb, (kb, closed, x_closed, x_definite)) = match newton {
            Ok(solved) => solved,
            // the doubling's iterate polished by Newton (Hewer) steps where
            // they settle and pass the check, as `care_polished` does for the
            // CARE, else the doubling's checked alone: with stiff weights the
            // doubling alone was 2e-5 off (cylindrical at rest, Q × 1e6,
            // R × 1e-8, on the first tick, whose Newton steps from the CARE
            // solution did not settle in `max_newton`; its polish took 3
            // steps), and on the Panda its residual failed the check, so
            // that every tick degraded
            Err(_) => {
                let (doubled, gd) = doubling()?;
                let polished = riccati::dare_newton::<T, NS, NR, N>(
                    &ad,
                    &bd,
                    &qd,
                    &rd,
                    doubled,
                    (
                        riccati::DARE_POLISH_STEPS,
                        T::TOL.dare_fresh,
                        &mut work.newton,
                    ),
                    None,
                );
                match polished.and_then(gain) {
                    Ok(solved) => solved,
                    Err(_) => gain(riccati::check_dare(&ad, &gd, &qd, doubled)?)?,
                }
            }
        };
        if !certify::schur_stable(&closed, &xb, &x_closed, x_definite) {
            return Err(TrackerError::NotStabilizable);
        }
        let mut k = kb;
        let d_inv = bal.d.map(|v| T::ONE / v);
        for row in k.iter_mut() {
            for (v, d) in row.iter_mut().zip(&d_inv) {
                *v *= *d;
            }
        }
        let u = self.law(&k, x, reference);
        Ok((bal.to_original(&xb), k, u))
    }

    /// Whether a warm tick starts with chord steps: Newton steps allowed,
    /// chord steps on in this precision, not fresh, and a factorization
    /// kept in this tick's balancing and dt.
    fn chord_applies(&self, bal: &Balanced<T, N, NS>, dt: T) -> bool {
        self.options.newton() > 0
            && T::TOL.chord_change > T::ZERO
            && !self.fresh
            && self.kept.holds(NR)
            && self.kept_at == (bal.d, dt)
    }

    /// u = G(q) − K(x − x_d): the law with the gain `k`, every mode's and a
    /// degraded tick's (in `Flow` and `Sdre`, K = R⁻¹BᵀS makes it eq. 33,
    /// the emitted `control`, up to rounding: one `gravity` and N·2N
    /// products where `control` forms R⁻¹BᵀS(x − x_d) from x again).
    fn law(&self, k: &Mat<T, N, NS>, x: &[T; NS], reference: &Reference<N, NS, T>) -> [T; N] {
        let mut u = A::gravity(&self.params, &split::<T, N, NS>(x).0);
        for i in 0..N {
            for j in 0..NS {
                u[i] -= k[i][j] * (x[j] - reference.x[j]);
            }
        }
        u
    }

    /// Changes the model's parameters (a payload picked up or put down, a
    /// re-identified link) on a running tracker. Q and R are re-read from
    /// the new parameters and checked as in [`Tracker::new`]; the Riccati
    /// matrix and the last good gain are kept as the next tick's warm start
    /// and fallback, and the observer keeps its estimate (which then
    /// settles to what the new model still misses). The next [`step`] solves
    /// for the new model. On error nothing changes.
    ///
    /// [`step`]: Tracker::step
    pub fn set_params(&mut self, params: A::Params) -> Result<(), TrackerError> {
        let (q, r, r_inv) = weights::<A, T, N, NS, NR>(&params)?;
        self.params = params;
        self.q = q;
        self.r = r;
        self.r_inv = r_inv;
        self.fresh = true;
        // the kept factorization is of the old model's equation
        self.kept.clear();
        Ok(())
    }

    /// The most floating-point operations one [`step`](Tracker::step) of
    /// this tracker can take in its own numerics (what the `flops` feature
    /// counts), from the iteration bounds of its [`Options`] (capped) and its
    /// mode: every loop is bounded, and this is the sum of the dense cost of
    /// each kernel along the longest path. The generated functions a tick
    /// calls add their fixed operation counts. For the bound of
    /// [`Tracker::new`] see [`Tracker::new_flop_bound`].
    pub fn flop_bound(&self) -> u64 {
        Self::tick_flop_bound(&self.options)
    }

    /// [`Tracker::flop_bound`] of a tracker with `options`.
    pub fn tick_flop_bound(options: &Options<N, T>) -> u64 {
        let attempts = match options.warm_start {
            WarmStart::Previous => 1,
            WarmStart::Extrapolated => 2,
        };
        crate::bound::tick(
            N,
            options.mode,
            options.doublings(),
            options.newton(),
            attempts,
        )
    }

    /// The most floating-point operations of [`Tracker::new`] with `options`.
    pub fn new_flop_bound(options: &Options<N, T>) -> u64 {
        crate::bound::new(N, options.doublings())
    }

    /// The current Riccati matrix, packed as the generated code packs it
    /// (for [`Mode::Discrete`]: the last tick's DARE solution X, which with
    /// the weights Q·dt, R·dt tends to the continuous S as dt → 0).
    pub fn riccati_packed(&self) -> [T; NR] {
        pack::<T, NS, NR>(&self.s)
    }

    /// The current Riccati matrix, full.
    pub fn riccati_matrix(&self) -> [[T; NS]; NS] {
        self.s
    }

    /// The last gain proven stabilizing: u = G − K(x − x_d) (+ feedforward
    /// − observer). For [`Mode::Flow`] and [`Mode::Sdre`] K = R⁻¹BᵀS, for
    /// [`Mode::Discrete`] the discrete LQR gain.
    pub fn gain(&self) -> [[T; NS]; N] {
        self.k
    }

    /// The parameters in use.
    pub fn params(&self) -> &A::Params {
        &self.params
    }

    /// The options in use.
    pub fn options(&self) -> &Options<N, T> {
        &self.options
    }

    /// Ticks taken so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }
}

/// A(x), B(x) of the arm with `params`, refused when not finite.
#[allow(clippy::type_complexity)]
fn model<A, T: Real, const N: usize, const NS: usize, const NR: usize>(
    params: &A::Params,
    x: &[T; NS],
) -> Result<(Mat<T, NS, NS>, Mat<T, NS, N>), TrackerError>
where
    A: Arm<N, NS, NR, Real = T>,
{
    let (a, b) = A::state_matrices(params, x);
    if all_finite(&a) && all_finite(&b) {
        Ok((a, b))
    } else {
        Err(TrackerError::NonFiniteModel)
    }
}

fn split<T: Real, const N: usize, const NS: usize>(x: &[T; NS]) -> ([T; N], [T; N]) {
    let mut q = [T::ZERO; N];
    let mut dq = [T::ZERO; N];
    for i in 0..N {
        q[i] = x.get(i).copied().unwrap_or(T::ZERO);
        dq[i] = x.get(N + i).copied().unwrap_or(T::ZERO);
    }
    (q, dq)
}
