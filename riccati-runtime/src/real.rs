//! The scalar the tracker computes in: `f64`, or `f32` for a
//! microcontroller whose FPU is single precision. Every numeric routine of
//! the crate is generic over [`Real`]; the only things that differ between
//! the two are the constants of the type and the tolerances of
//! [`Tolerances`], each stated for both.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// The few operations the tracker needs of its scalar (`core` only, and
/// `libm`'s correctly rounded `sqrt`).
pub trait Real:
    Copy
    + Debug
    + Default
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// The machine epsilon (2⁻⁵² for f64, 2⁻²³ for f32).
    const EPSILON: Self;
    /// The smallest positive normal value.
    const MIN_POSITIVE: Self;
    /// The largest finite value.
    const MAX: Self;
    /// Not a number.
    const NAN: Self;
    /// The tolerances of the Riccati solvers and certificates in this
    /// precision.
    const TOL: Tolerances<Self>;
    /// `x` rounded to this type (a constant of the algorithms: `0.5`, a
    /// count as a float).
    fn of(x: f64) -> Self;
    /// The value as an `f64` (exact).
    fn to_f64(self) -> f64;
    /// |x|.
    fn abs(self) -> Self;
    /// Whether NaN.
    fn is_nan(self) -> bool;
    /// Whether neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// The larger of the two (the other when one is NaN).
    fn max(self, other: Self) -> Self;
    /// The smaller of the two (the other when one is NaN).
    fn min(self, other: Self) -> Self;
    /// |self| with the sign of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// √x (NaN for x < 0), correctly rounded (`libm::sqrt`: the hardware instruction on
    /// x86-64 and AArch64, else the same value in software).
    fn sqrt(self) -> Self;
}

/// The tolerances of the solvers and certificates, per precision. The f64
/// values are the ones the tracker was designed and verified with; the
/// f32 ones are the same quantities scaled to its epsilon (2⁻²³ ≈
/// 1.2e-7): a relative change of about 45 ε ends a doubling iteration, a
/// residual of about √ε accepts a solution, and so on, as each field says.
#[derive(Clone, Copy, Debug)]
pub struct Tolerances<T> {
    /// Relative change of the doubling iteration's H that ends it
    /// (f64 1e-14 ≈ 45 ε; f32 5e-6).
    pub sda_change: T,
    /// ‖E‖ below this fraction of max(‖H‖, 1) ends it too (f64 1e-17;
    /// f32 1e-8: ε/10).
    pub sda_tiny: T,
    /// Largest accepted relative residual of a CARE or DARE solution
    /// (f64 1e-8 ≈ 0.7 √ε; f32 3e-4 ≈ 0.9 √ε).
    pub residual: T,
    /// Relative change that ends Newton–Kleinman (quadratic: the error is
    /// then about its square; f64 1e-7; f32 2e-3, leaving ≈ 4e-6).
    pub newton_change: T,
    /// Relative change that ends Hewer's DARE iteration from a far start
    /// (the CARE solution, the first tick; f64 1e-9; f32 3e-5).
    pub dare_fresh: T,
    /// The same from the last tick's solution (f64 1e-5, leaving ≈ 1e-10;
    /// f32 1e-3, leaving ≈ 1e-6).
    pub dare_warm: T,
    /// The estimated error that ends the chord steps of a warm tick from
    /// the kept factorization (`riccati::chord_state`: the geometric
    /// estimate from the change and its fall, or a change below 10 times
    /// this at the rounding level; f64 1e-14, which keeps the cylindrical
    /// arm's gains on the bench path within about 1e-11 of the full Newton
    /// steps'; a plain 1e-13 on the estimate change²/change₋₁ left 3e-11
    /// and 8e-11 in `discrete` and `sdre`). 0 turns the chord steps off: f32's,
    /// where the change stalls at the rounding level before the estimate
    /// settles, so that ticks paid for chord and Newton steps both (on the
    /// Cortex-M4F, the f32 `discrete` tick's median went from 81 k to
    /// 126 k instructions with them on).
    pub chord_change: T,
    /// Truncation bound of the zero-order hold's Taylor polynomial (f64
    /// 1e-17; f32 5e-9: both ε/20).
    pub truncation: T,
    /// Relative change that ends a Smith doubling (f64 1e-17; f32 5e-9).
    pub smith_change: T,
    /// Largest asymmetry |aᵢⱼ − aⱼᵢ| / scale of a matrix taken as
    /// symmetric (f64 1e-12 ≈ 4500 ε; f32 5e-4).
    pub symmetric: T,
    /// The shift δ·scale under which a matrix still counts as positive
    /// semi-definite (f64 1e-10; f32 1e-4, ≈ 840 ε).
    pub semidefinite: T,
    /// The pivot floor, relative to scale, of a positive definite one
    /// (f64 1e-14 ≈ 45 ε; f32 5e-6).
    pub definite: T,
    /// Most squarings of the stability certificate by ‖L^(2^k)‖ < ½: it
    /// certifies ρ(L) < 1 − ln 2 / 2^k, which must stay far above the
    /// rounding of a marginal eigenvalue (≈ K ε): f64 40 (ρ < 1 − 6.3e-13),
    /// f32 11 (ρ < 1 − 3.4e-4; a slower closed-loop pole than that is not
    /// certified in single precision).
    pub squarings: usize,
    /// A norm above this in the squaring is taken as divergence (f64
    /// 1e150; f32 1e18: both below √MAX).
    pub overflow: T,
    /// Largest entry of a diagonal scaling that the balancing may choose,
    /// and the reciprocal of its smallest: f64 2⁶⁴, far beyond any arm's
    /// units and far inside f64's range, so weights scaled by two of them
    /// stay finite; f32 1, which turns the balancing off: it balances A
    /// alone, which can inflate A − GS in the balanced coordinates (on the
    /// cylindrical arm once q̇ ≠ 0, ‖A − GS‖₁ from 210 to 10 649), and the
    /// certificates' rounding floors, relative to those norms, then exceed
    /// what single precision can prove.
    pub balance_limit: T,
    /// The multiple of K · ε · scale that a Lyapunov certificate's
    /// matrices must exceed in their smallest eigenvalue. Forming LᵀXL
    /// rounds by at most about 2K ε ‖L‖²‖X‖ (first order), which the floor
    /// K ε ‖X‖ (1 + ‖L‖)² × margin dominates from a margin of 2 on: f64
    /// 64; f32 4, since in single precision a larger margin exceeds the
    /// certificate's own W = Q·dt + KᵀRK·dt on a sampled loop.
    pub lyapunov_margin: T,
}

impl Real for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    const EPSILON: f64 = f64::EPSILON;
    const MIN_POSITIVE: f64 = f64::MIN_POSITIVE;
    const MAX: f64 = f64::MAX;
    const NAN: f64 = f64::NAN;
    const TOL: Tolerances<f64> = Tolerances {
        sda_change: 1e-14,
        sda_tiny: 1e-17,
        residual: 1e-8,
        newton_change: 1e-7,
        dare_fresh: 1e-9,
        dare_warm: 1e-5,
        chord_change: 1e-14,
        truncation: 1e-17,
        smith_change: 1e-17,
        symmetric: 1e-12,
        semidefinite: 1e-10,
        definite: 1e-14,
        squarings: 40,
        overflow: 1e150,
        balance_limit: 18_446_744_073_709_551_616.0,
        lyapunov_margin: 64.0,
    };
    #[inline(always)]
    fn of(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn max(self, other: f64) -> f64 {
        f64::max(self, other)
    }
    #[inline(always)]
    fn min(self, other: f64) -> f64 {
        f64::min(self, other)
    }
    #[inline(always)]
    fn copysign(self, sign: f64) -> f64 {
        f64::copysign(self, sign)
    }
    fn sqrt(self) -> f64 {
        libm::sqrt(self)
    }
}

impl Real for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    const EPSILON: f32 = f32::EPSILON;
    const MIN_POSITIVE: f32 = f32::MIN_POSITIVE;
    const MAX: f32 = f32::MAX;
    const NAN: f32 = f32::NAN;
    const TOL: Tolerances<f32> = Tolerances {
        sda_change: 5e-6,
        sda_tiny: 1e-8,
        residual: 3e-4,
        newton_change: 2e-3,
        dare_fresh: 3e-5,
        dare_warm: 1e-3,
        chord_change: 0.0,
        truncation: 5e-9,
        smith_change: 5e-9,
        symmetric: 5e-4,
        semidefinite: 1e-4,
        definite: 5e-6,
        squarings: 11,
        overflow: 1e18,
        balance_limit: 1.0,
        lyapunov_margin: 4.0,
    };
    #[inline(always)]
    fn of(x: f64) -> f32 {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn abs(self) -> f32 {
        f32::abs(self)
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline(always)]
    fn max(self, other: f32) -> f32 {
        f32::max(self, other)
    }
    #[inline(always)]
    fn min(self, other: f32) -> f32 {
        f32::min(self, other)
    }
    #[inline(always)]
    fn copysign(self, sign: f32) -> f32 {
        f32::copysign(self, sign)
    }
    fn sqrt(self) -> f32 {
        libm::sqrtf(self)
    }
}
