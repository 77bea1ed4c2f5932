//! Exact rational constants for the expression engine.
//!
//! Every number written in a model's expression text (`2`, `0.5`, `1e-3`) is
//! kept as an exact fraction of two `i64`, so that the Christoffel symbols'
//! halves, cancellations such as `½·2·x − x` and structural zeros come out
//! exactly. Arithmetic is checked: an operation whose reduced result does not
//! fit in `i64` returns `None`, and the engine reports that instead of
//! rounding silently. Parameter values are run-time `f64` and never enter here.

use std::cmp::Ordering;
use std::fmt;

/// An exact fraction `num / den` in lowest terms with `den > 0`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rational {
    num: i64,
    den: i64,
}

/// The next `f32` above (`up`) or below a finite `y`.
fn f32_neighbour(y: f32, up: bool) -> f32 {
    if y == 0.0 {
        let tiny = f32::from_bits(1);
        return if up { tiny } else { -tiny };
    }
    let b = y.to_bits();
    f32::from_bits(if (y > 0.0) == up { b + 1 } else { b - 1 })
}

/// `x = m · 2^e` exactly, with the integer mantissa `m` (finite `x`).
fn decompose(x: f64) -> (i128, i32) {
    let bits = x.to_bits();
    let sign = if bits >> 63 == 1 { -1 } else { 1 };
    let exp = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    let (m, e) = if exp == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), exp - 1075)
    };
    (sign * i128::from(m), e)
}

fn gcd(mut a: i128, mut b: i128) -> i128 {
    a = a.abs();
    b = b.abs();
    while b != 0 {
        let t = a % b;
        a = b;
        b = t;
    }
    a
}

impl Rational {
    /// Zero.
    pub const ZERO: Rational = Rational { num: 0, den: 1 };
    /// One.
    pub const ONE: Rational = Rational { num: 1, den: 1 };
    /// Minus one.
    pub const MINUS_ONE: Rational = Rational { num: -1, den: 1 };

    /// The integer `n`.
    pub const fn int(n: i64) -> Rational {
        Rational { num: n, den: 1 }
    }

    /// `num / den` reduced; `None` when `den == 0` or the result overflows.
    pub fn new(num: i128, den: i128) -> Option<Rational> {
        if den == 0 {
            return None;
        }
        let g = gcd(num, den).max(1);
        let (mut n, mut d) = (num / g, den / g);
        if d < 0 {
            n = -n;
            d = -d;
        }
        Some(Rational {
            num: i64::try_from(n).ok()?,
            den: i64::try_from(d).ok()?,
        })
    }

    /// Numerator (sign carrier).
    pub fn numer(self) -> i64 {
        self.num
    }

    /// Denominator (always positive).
    pub fn denom(self) -> i64 {
        self.den
    }

    /// Whether this is zero.
    pub fn is_zero(self) -> bool {
        self.num == 0
    }

    /// Whether this is one.
    pub fn is_one(self) -> bool {
        self.num == 1 && self.den == 1
    }

    /// Whether this is negative.
    pub fn is_negative(self) -> bool {
        self.num < 0
    }

    /// Whether this is an integer.
    pub fn is_integer(self) -> bool {
        self.den == 1
    }

    /// Checked sum.
    pub fn checked_add(self, o: Rational) -> Option<Rational> {
        let n = i128::from(self.num) * i128::from(o.den) + i128::from(o.num) * i128::from(self.den);
        Rational::new(n, i128::from(self.den) * i128::from(o.den))
    }

    /// Checked product.
    pub fn checked_mul(self, o: Rational) -> Option<Rational> {
        Rational::new(
            i128::from(self.num) * i128::from(o.num),
            i128::from(self.den) * i128::from(o.den),
        )
    }

    /// Negation (always exact: `num` is never `i64::MIN` after reduction of an `i128`).
    pub fn checked_neg(self) -> Option<Rational> {
        Rational::new(-i128::from(self.num), i128::from(self.den))
    }

    /// Checked reciprocal; `None` for zero.
    pub fn recip(self) -> Option<Rational> {
        Rational::new(i128::from(self.den), i128::from(self.num))
    }

    /// Checked integer power; `None` for `0^k` with `k < 0` or on overflow.
    pub fn pow(self, k: i32) -> Option<Rational> {
        let base = if k < 0 { self.recip()? } else { self };
        let mut acc = Rational::ONE;
        for _ in 0..k.unsigned_abs() {
            acc = acc.checked_mul(base)?;
        }
        Some(acc)
    }

    /// Absolute value.
    pub fn abs(self) -> Rational {
        Rational {
            num: self.num.abs(),
            den: self.den,
        }
    }

    /// Nearest `f64` (correctly rounded when both parts are below 2^53).
    pub fn to_f64(self) -> f64 {
        self.num as f64 / self.den as f64
    }

    /// Nearest `f32`: rounded once from the exact fraction when both parts
    /// are below 2^24 (an IEEE division of exact operands); otherwise
    /// through [`Rational::to_f64`], whose 29 extra bits make a second
    /// rounding differ from the first only when the `f64` falls exactly
    /// on the midpoint of two `f32`s, which is then resolved exactly.
    pub fn to_f32(self) -> f32 {
        const EXACT: i64 = 1 << 24;
        if self.num.abs() < EXACT && self.den < EXACT {
            return self.num as f32 / self.den as f32;
        }
        let x = self.to_f64();
        let y = x as f32;
        if !y.is_finite() || f64::from(y) == x {
            return y;
        }
        // the f32 neighbours of x, and whether x is their exact midpoint
        let (lo, hi) = if f64::from(y) < x {
            (y, f32_neighbour(y, true))
        } else {
            (f32_neighbour(y, false), y)
        };
        let mid = (f64::from(lo) + f64::from(hi)) / 2.0;
        if mid != x {
            return y;
        }
        // x = mid exactly: which side of it is num/den? (num - mid·den in
        // i128 when mid·den is an integer that fits; else keep y)
        let (m, e) = decompose(mid);
        let exact_side = if (0..=60).contains(&e) {
            (m << e)
                .checked_mul(i128::from(self.den))
                .map(|md| i128::from(self.num).cmp(&md))
        } else if e > 60 {
            None
        } else if -e < 100 {
            // num·2^-e vs m·den
            i128::from(self.num)
                .checked_mul(1i128 << (-e).min(126))
                .zip(m.checked_mul(i128::from(self.den)))
                .map(|(a, b)| a.cmp(&b))
        } else {
            None
        };
        match exact_side {
            Some(Ordering::Less) => lo,
            Some(Ordering::Greater) => hi,
            _ => y,
        }
    }

    /// Parses a decimal number as written in source text: digits with an
    /// optional fraction and exponent (`12`, `0.10785`, `1e-3`, `2.5E2`), and
    /// an optional `_f64`/`f64` suffix. Returns `None` when the text is not
    /// such a number or the exact value does not fit.
    pub fn parse_decimal(text: &str) -> Option<Rational> {
        let text = text.replace('_', "");
        let text = text.strip_suffix("f64").unwrap_or(&text);
        let (mantissa, exp) = match text.find(['e', 'E']) {
            Some(i) => (&text[..i], text[i + 1..].parse::<i32>().ok()?),
            None => (text, 0),
        };
        let (int_part, frac_part) = match mantissa.find('.') {
            Some(i) => (&mantissa[..i], &mantissa[i + 1..]),
            None => (mantissa, ""),
        };
        if int_part.is_empty() && frac_part.is_empty() {
            return None;
        }
        if !int_part
            .chars()
            .chain(frac_part.chars())
            .all(|c| c.is_ascii_digit())
        {
            return None;
        }
        let digits = format!("{int_part}{frac_part}");
        let digits = digits.trim_start_matches('0');
        if digits.len() > 30 {
            return None;
        }
        let n: i128 = if digits.is_empty() {
            0
        } else {
            digits.parse().ok()?
        };
        let scale = exp - i32::try_from(frac_part.len()).ok()?;
        if scale.unsigned_abs() > 30 {
            return None;
        }
        let ten = 10i128.checked_pow(scale.unsigned_abs())?;
        if scale >= 0 {
            Rational::new(n.checked_mul(ten)?, 1)
        } else {
            Rational::new(n, ten)
        }
    }
}

impl PartialOrd for Rational {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Rational {
    fn cmp(&self, other: &Self) -> Ordering {
        (i128::from(self.num) * i128::from(other.den))
            .cmp(&(i128::from(other.num) * i128::from(self.den)))
    }
}

impl fmt::Display for Rational {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.den == 1 {
            write!(f, "{}", self.num)
        } else {
            write!(f, "{}/{}", self.num, self.den)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rounding to f32 is once from the exact value: a fraction just above
    /// (below) the midpoint of 1 and 1 + 2⁻²³ whose f64 is the midpoint
    /// itself goes up (down), where f64-then-f32 would tie to 1.
    #[test]
    fn rounds_to_f32_once() {
        let big = 1i128 << 60;
        let mid = big + (1 << 36);
        let above = Rational::new(mid + 1, big).unwrap();
        let below = Rational::new(mid - 1, big).unwrap();
        assert_eq!(above.to_f64() as f32, 1.0);
        assert_eq!(above.to_f32(), 1.0 + f32::EPSILON);
        assert_eq!(below.to_f32(), 1.0);
        assert_eq!(Rational::new(1, 3).unwrap().to_f32(), 1.0f32 / 3.0);
        assert_eq!(Rational::new(-981, 100).unwrap().to_f32(), -9.81f32);
        // away from midpoints the two roundings agree
        let mut rng = crate::rng::Rng::new(7);
        for _ in 0..10_000 {
            let num = rng.uniform(-1.0, 1.0) * 2f64.powi(61);
            let den = rng.uniform(1.0, 2f64.powi(60));
            let (num, den) = (num as i128, den as i128);
            let r = Rational::new(num, den).unwrap();
            let (x, y) = (r.to_f64(), r.to_f32());
            let half_ulp = f64::from(f32_neighbour(y.abs(), true) - y.abs()) / 2.0;
            assert!((f64::from(y) - x).abs() <= half_ulp, "{num}/{den}");
        }
    }

    #[test]
    fn parses_decimals_exactly() {
        assert_eq!(
            Rational::parse_decimal("0.10785"),
            Rational::new(10785, 100000)
        );
        assert_eq!(Rational::parse_decimal("1e-3"), Rational::new(1, 1000));
        assert_eq!(Rational::parse_decimal("2.5E2"), Some(Rational::int(250)));
        assert_eq!(Rational::parse_decimal("9.81"), Rational::new(981, 100));
        assert_eq!(Rational::parse_decimal("1.0f64"), Some(Rational::ONE));
        assert_eq!(Rational::parse_decimal("abc"), None);
        assert_eq!(Rational::parse_decimal("1e400"), None);
    }

    #[test]
    fn arithmetic_is_exact_and_checked() {
        let half = Rational::new(1, 2).unwrap();
        assert_eq!(half.checked_add(half), Some(Rational::ONE));
        assert_eq!(half.checked_mul(Rational::int(-4)), Some(Rational::int(-2)));
        assert_eq!(Rational::int(2).pow(-3), Rational::new(1, 8));
        assert_eq!(Rational::ZERO.pow(-1), None);
        assert_eq!(Rational::int(i64::MAX).checked_mul(Rational::int(2)), None);
        assert_eq!(Rational::new(3, -6), Rational::new(-1, 2));
    }
}
