//! Fixed-size dense linear algebra on row-major arrays: products, an LU
//! solve with partial pivoting, a positive-(semi)definiteness test and the
//! Lyapunov equation Lᵀ X + X L = −W over the packed entries of a symmetric X.
//! Every function is total: a singular system is reported as `None`, never a
//! panic; indices are in range by construction (const sizes). Generic over
//! the scalar ([`Real`]).

use crate::real::Real;

pub(crate) type Mat<T, const R: usize, const C: usize> = [[T; C]; R];

#[cfg(feature = "flops")]
static FLOPS: core::sync::atomic::AtomicU64 = core::sync::atomic::AtomicU64::new(0);

/// Adds `n` floating-point operations to the counter (feature `flops`; a
/// no-op otherwise).
#[inline(always)]
pub(crate) fn count(n: usize) {
    #[cfg(feature = "flops")]
    FLOPS.fetch_add(n as u64, core::sync::atomic::Ordering::Relaxed);
    #[cfg(not(feature = "flops"))]
    let _ = n;
}

/// Floating-point operations counted so far by the tracker's numerics
/// (additions, multiplications, divisions, square roots; comparisons and
/// the generated functions it calls are not counted).
#[cfg(feature = "flops")]
pub fn flops() -> u64 {
    FLOPS.load(core::sync::atomic::Ordering::Relaxed)
}

pub(crate) fn zeros<T: Real, const R: usize, const C: usize>() -> Mat<T, R, C> {
    [[T::ZERO; C]; R]
}

pub(crate) fn identity<T: Real, const K: usize>() -> Mat<T, K, K> {
    let mut m = zeros::<T, K, K>();
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = T::ONE;
    }
    m
}

/// a b. Each output row is accumulated in a local array and stored once
/// (the compiler keeps it in registers; adding into the output in memory
/// costs a load and a store per entry and term, which made this kernel
/// twice as slow at K = 14), over the terms in the order of k, so the
/// result is the same to the bit as the textbook loop's.
#[inline(always)]
pub(crate) fn mul<T: Real, const R: usize, const K: usize, const C: usize>(
    a: &Mat<T, R, K>,
    b: &Mat<T, K, C>,
) -> Mat<T, R, C> {
    let mut out = zeros::<T, R, C>();
    mul_into(a, b, &mut out);
    out
}

/// [`mul`] into `out` (every row written): the product is formed where the
/// caller keeps it, not in a local that is then copied out.
pub(crate) fn mul_into<T: Real, const R: usize, const K: usize, const C: usize>(
    a: &Mat<T, R, K>,
    b: &Mat<T, K, C>,
    out: &mut Mat<T, R, C>,
) {
    let mut n = 0;
    for (o, ar) in out.iter_mut().zip(a) {
        *o = product_row(ar.iter().copied(), b, &mut n);
    }
    count(n);
}

/// aᵀ b, row by row of the output as [`mul`] (terms in the order of k).
#[inline(always)]
pub(crate) fn tmul<T: Real, const K: usize, const R: usize, const C: usize>(
    a: &Mat<T, K, R>,
    b: &Mat<T, K, C>,
) -> Mat<T, R, C> {
    let mut out = zeros::<T, R, C>();
    tmul_into(a, b, &mut out);
    out
}

/// [`tmul`] into `out` (every row written), as [`mul_into`].
pub(crate) fn tmul_into<T: Real, const K: usize, const R: usize, const C: usize>(
    a: &Mat<T, K, R>,
    b: &Mat<T, K, C>,
    out: &mut Mat<T, R, C>,
) {
    let mut n = 0;
    for (i, o) in out.iter_mut().enumerate() {
        *o = product_row(a.iter().map(|ar| ar[i]), b, &mut n);
    }
    count(n);
}

/// One output row of [`mul_into`] and [`tmul_into`]: Σₖ cₖ·b[k] over the
/// coefficients `c` (a row of a, or a column for aᵀ b) in the order of k,
/// accumulated in a local row, the zero ones skipped and the others' flops
/// added to `n`.
#[inline(always)]
fn product_row<T: Real, const K: usize, const C: usize>(
    c: impl Iterator<Item = T>,
    b: &Mat<T, K, C>,
    n: &mut usize,
) -> [T; C] {
    let mut acc = [T::ZERO; C];
    for (ck, br) in c.zip(b) {
        if ck != T::ZERO {
            *n += 2 * C;
            for (oj, &bkj) in acc.iter_mut().zip(br) {
                *oj += ck * bkj;
            }
        }
    }
    acc
}

/// aᵀ x a for a symmetric x: aᵀx, then (aᵀx)a row by row as in [`mul`],
/// with the lower triangle replaced by the upper one (exactly symmetric).
/// The rows of the first half are formed in full, those of the second
/// half only in their right half (H = K/2 columns on, all the upper
/// triangle needs there): 2K²(K − H/2) flops where the full product takes
/// 2K³, a quarter less of the second product. Rows of one fixed length
/// each stay in registers, which a triangle's rows of varying length did
/// not (at K = 14 the full rows took half the time of those); every entry
/// kept is the sum [`mul`] forms, in the same order, so the result is the
/// same to the bit.
pub(crate) fn congruence<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    x: &Mat<T, K, K>,
) -> Mat<T, K, K> {
    let mut out = zeros::<T, K, K>();
    congruence_into(a, x, &mut out);
    out
}

/// [`congruence`] into `out` (every entry written): formed where the
/// caller keeps it, as [`mul_into`] (a matrix returned by value is a copy
/// of the whole of it, a call to `memcpy` on the Panda's 14 × 14).
pub(crate) fn congruence_into<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    x: &Mat<T, K, K>,
    out: &mut Mat<T, K, K>,
) {
    let mut y = zeros::<T, K, K>();
    tmul_into(a, x, &mut y);
    // even, so that the halves' pairs of entries stay aligned
    let h = (K / 2) & !1;
    let mut n = 0;
    for (i, (o, yr)) in out.iter_mut().zip(&y).enumerate() {
        if i < h {
            *o = product_row(yr.iter().copied(), a, &mut n);
        } else {
            // accumulated in a local row as `product_row` does (adding
            // into `out` in memory cost a load and a store a term)
            let mut acc = [T::ZERO; K];
            for (ck, br) in yr.iter().zip(a) {
                if *ck != T::ZERO {
                    n += 2 * (K - h);
                    for (oj, &bkj) in acc[h..].iter_mut().zip(&br[h..]) {
                        *oj += *ck * bkj;
                    }
                }
            }
            *o = acc;
        }
    }
    count(n);
    for i in 0..K {
        for j in 0..i {
            out[i][j] = out[j][i];
        }
    }
}

pub(crate) fn transpose<T: Real, const R: usize, const C: usize>(a: &Mat<T, R, C>) -> Mat<T, C, R> {
    let mut out = zeros::<T, C, R>();
    for (i, row) in a.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            out[j][i] = v;
        }
    }
    out
}

pub(crate) fn add<T: Real, const R: usize, const C: usize>(
    a: &Mat<T, R, C>,
    b: &Mat<T, R, C>,
) -> Mat<T, R, C> {
    count(R * C);
    let mut out = *a;
    for (o, br) in out.iter_mut().zip(b) {
        for (x, &y) in o.iter_mut().zip(br) {
            *x += y;
        }
    }
    out
}

pub(crate) fn scale<T: Real, const R: usize, const C: usize>(
    a: &Mat<T, R, C>,
    k: T,
) -> Mat<T, R, C> {
    count(R * C);
    let mut out = *a;
    for v in out.iter_mut().flatten() {
        *v *= k;
    }
    out
}

pub(crate) fn symmetrize<T: Real, const K: usize>(a: &mut Mat<T, K, K>) {
    for i in 0..K {
        for j in i + 1..K {
            let m = T::of(0.5) * (a[i][j] + a[j][i]);
            a[i][j] = m;
            a[j][i] = m;
        }
    }
}

/// Largest absolute entry (max norm); NaN propagates as NaN. On x86-64 and
/// aarch64 without a branch per entry and without one chain of dependent
/// `max` through the whole matrix, so that the compiler keeps the running
/// maxima in vector lanes (the scalar loop, a branch and a NaN-aware `max`
/// per entry, was the largest single cost of the Panda's `flow` tick after
/// the products):
/// - below 64 entries, one running maximum per column, by comparison: x
///   replaces the column's maximum when x > m or x is NaN, and a NaN
///   maximum stays (every comparison with it fails);
/// - from 64 entries, four running maxima over the entries in memory
///   order, each a plain comparison (`maxpd`), and beside them four sums of
///   v − v, zero exactly when every entry is finite; only when one is not,
///   a second pass tells NaN from infinity. The per-column form on the
///   Panda's 14 × 14 matrices spilled its 14 lanes (and with a NaN flag per
///   column beside the maximum took 6 % more instructions); this one took
///   91 % fewer instructions in `max_abs` on the `flow` tick, 2.2 % of the
///   tick's (callgrind).
///
/// Elsewhere (the Cortex-M4F's software f64) entry by entry.
/// Either way the same value: a maximum does not round.
pub(crate) fn max_abs<T: Real, const R: usize, const C: usize>(a: &Mat<T, R, C>) -> T {
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    if R * C < 64 {
        let mut acc = [T::ZERO; C];
        for row in a {
            for (m, &v) in acc.iter_mut().zip(row) {
                let x = v.abs();
                // a NaN x is taken (x ≠ x) and then kept: every later
                // comparison with it fails
                #[allow(clippy::eq_op)]
                let take = (x > *m) | (x != x);
                *m = if take { x } else { *m };
            }
        }
        if acc.iter().any(|m| m.is_nan()) {
            return T::NAN;
        }
        acc.iter().fold(T::ZERO, |m, &x| if x > m { x } else { m })
    } else {
        // four lanes over the entries in memory order: a running maximum
        // each, and a sum of v − v (0 while every entry is finite)
        let flat = a.as_flattened();
        let mut acc = [T::ZERO; 4];
        let mut fin = [T::ZERO; 4];
        let chunks = flat.chunks_exact(4);
        let rest = chunks.remainder();
        for c in chunks {
            for k in 0..4 {
                let x = c[k].abs();
                acc[k] = if x > acc[k] { x } else { acc[k] };
                #[allow(clippy::eq_op)]
                {
                    fin[k] += c[k] - c[k];
                }
            }
        }
        for (k, &v) in rest.iter().enumerate() {
            let x = v.abs();
            acc[k] = if x > acc[k] { x } else { acc[k] };
            #[allow(clippy::eq_op)]
            {
                fin[k] += v - v;
            }
        }
        if fin.iter().any(|n| *n != T::ZERO) {
            // an infinite or NaN entry: NaN when one is NaN
            if flat.iter().any(|v| v.is_nan()) {
                return T::NAN;
            }
            return T::ONE / T::ZERO;
        }
        acc.iter().fold(T::ZERO, |m, &x| if x > m { x } else { m })
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    {
        let mut m = T::ZERO;
        for &v in a.iter().flatten() {
            if v.is_nan() {
                return T::NAN;
            }
            m = m.max(v.abs());
        }
        m
    }
}

/// Maximum absolute column sum (the 1-norm).
/// The column sums are accumulated row by row, all columns at once (each
/// in the order of the rows, so the same sums as column by column, without
/// a chain of dependent additions per column).
pub(crate) fn norm1<T: Real, const R: usize, const C: usize>(a: &Mat<T, R, C>) -> T {
    let mut sums = [T::ZERO; C];
    for r in a {
        for (s, &v) in sums.iter_mut().zip(r) {
            *s += v.abs();
        }
    }
    sums.iter().fold(T::ZERO, |best, &s| best.max(s))
}

/// Whether every entry is finite. On x86-64 and aarch64, whose floating
/// point is in hardware: v − v is 0 for a finite v and NaN for an infinite
/// or NaN one, so a sum of them is 0 exactly when every v is finite; one sum
/// per column below 64 entries, four over the entries in memory order from
/// 64, which the compiler keeps in vector lanes (a branch per entry took
/// twice the instructions). Elsewhere (the Cortex-M4F's f64 is in
/// software, where a subtraction and an addition cost more than the
/// exponent test) entry by entry.
pub(crate) fn all_finite<T: Real, const R: usize, const C: usize>(a: &Mat<T, R, C>) -> bool {
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    if R * C < 64 {
        let mut acc = [T::ZERO; C];
        for row in a {
            for (s, &v) in acc.iter_mut().zip(row) {
                #[allow(clippy::eq_op)]
                {
                    *s += v - v;
                }
            }
        }
        acc.iter().all(|s| *s == T::ZERO)
    } else {
        // four sums over the entries in memory order, as in `max_abs` (one
        // per column spilled the Panda's 14)
        let flat = a.as_flattened();
        let mut acc = [T::ZERO; 4];
        let chunks = flat.chunks_exact(4);
        let rest = chunks.remainder();
        for c in chunks {
            for k in 0..4 {
                #[allow(clippy::eq_op)]
                {
                    acc[k] += c[k] - c[k];
                }
            }
        }
        for (s, &v) in acc.iter_mut().zip(rest) {
            #[allow(clippy::eq_op)]
            {
                *s += v - v;
            }
        }
        acc.iter().all(|s| *s == T::ZERO)
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    {
        a.iter().flatten().all(|v| v.is_finite())
    }
}

/// An LU factorization with partial pivoting, P A = L U, in place.
pub(crate) struct Lu<T, const K: usize> {
    lu: Mat<T, K, K>,
    perm: [usize; K],
}

impl<T: Real, const K: usize> Lu<T, K> {
    /// `None` when a pivot is zero or not finite relative to the matrix scale.
    pub(crate) fn new(mut a: Mat<T, K, K>) -> Option<Self> {
        let scale = max_abs(&a);
        if !scale.is_finite() || scale == T::ZERO {
            return None;
        }
        let tiny = scale * T::EPSILON * T::of(K as f64) * T::of(1e-3);
        let mut perm = [0usize; K];
        for (i, p) in perm.iter_mut().enumerate() {
            *p = i;
        }
        for c in 0..K {
            let mut piv = c;
            let mut best = a[c][c].abs();
            for (r, row) in a.iter().enumerate().skip(c + 1) {
                if row[c].abs() > best {
                    best = row[c].abs();
                    piv = r;
                }
            }
            if best.is_nan() || best <= tiny {
                return None;
            }
            // piv < K by construction; the guard lets the compiler see it.
            // Rows are exchanged only when they differ (a swap of a row with
            // itself was three copies of it: `memcpy` calls on the 21
            // unknowns of the cylindrical arm's packed system)
            if piv < K && piv != c {
                a.swap(c, piv);
                perm.swap(c, piv);
            }
            let inv = T::ONE / a[c][c];
            count(1 + (K - c - 1) * (1 + 2 * (K - c - 1)));
            // the pivot row borrowed, not copied, beside the rows below it
            let (top, below) = a.split_at_mut(c + 1);
            let pivot_row = &top[c];
            for row in below.iter_mut() {
                let f = row[c] * inv;
                row[c] = f;
                if f != T::ZERO {
                    for j in c + 1..K {
                        row[j] -= f * pivot_row[j];
                    }
                }
            }
        }
        Some(Lu { lu: a, perm })
    }

    pub(crate) fn solve_vec(&self, b: &[T; K]) -> [T; K] {
        substitute(|i| &self.lu[i][..], |i| self.perm[i], b)
    }

    /// A⁻¹ B for a K × C right-hand side.
    pub(crate) fn solve<const C: usize>(&self, b: &Mat<T, K, C>) -> Mat<T, K, C> {
        count(2 * K * K * C);
        let mut x = zeros::<T, K, C>();
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = b.get(self.perm[i]).copied().unwrap_or([T::ZERO; C]);
        }
        // each row accumulated in a local one, as in `mul` (index loops:
        // k < i < K is what the compiler can see, so no bounds check stays)
        for i in 0..K {
            let mut acc = x[i];
            for k in 0..i {
                let l = self.lu[i][k];
                if l != T::ZERO {
                    for (a, b) in acc.iter_mut().zip(&x[k]) {
                        *a -= l * *b;
                    }
                }
            }
            x[i] = acc;
        }
        for i in (0..K).rev() {
            let mut acc = x[i];
            for k in i + 1..K {
                let u = self.lu[i][k];
                if u != T::ZERO {
                    for (a, b) in acc.iter_mut().zip(&x[k]) {
                        *a -= u * *b;
                    }
                }
            }
            let inv = T::ONE / self.lu[i][i];
            for a in acc.iter_mut() {
                *a *= inv;
            }
            x[i] = acc;
        }
        x
    }
}

/// The most packed unknowns whose factorization a tracker keeps between
/// ticks ([`KeptLu`]): the 21 of a 3-joint arm, the largest that solves its
/// Stein equations in the packed unknowns (below `riccati::SMITH_FROM`).
pub(crate) const KEPT_MAX: usize = 21;

/// An [`Lu`] of at most [`KEPT_MAX`] unknowns in storage of a fixed size,
/// so that a tracker of any arm can hold one (3.7 KiB in f64): the packed
/// Stein or Lyapunov operator of a full Newton step, reused by the chord
/// steps of the next ticks (`riccati::dare_chord`,
/// `riccati::kleinman_chord`). `size` 0: nothing kept. The factors are
/// stored transposed (`lut[j][i]` is the factors' entry (i, j)), so that
/// [`KeptLu::solve_vec`] substitutes by columns: each solved unknown is
/// taken out of all the rows below (above) it at once, along a contiguous
/// row of `lut`, where the row-by-row substitution of [`Lu::solve_vec`]
/// chains every term of a row's sum one after the other (measured on the
/// 21 unknowns of the cylindrical arm: the chord tick's substitutions took
/// a fifth of the tick by rows).
#[derive(Clone, Copy, Debug)]
pub(crate) struct KeptLu<T> {
    lut: [[T; KEPT_MAX]; KEPT_MAX],
    inv_pivot: [T; KEPT_MAX],
    perm: [u8; KEPT_MAX],
    size: usize,
}

impl<T: Real> KeptLu<T> {
    /// Nothing kept.
    pub(crate) fn none() -> Self {
        KeptLu {
            lut: [[T::ZERO; KEPT_MAX]; KEPT_MAX],
            inv_pivot: [T::ZERO; KEPT_MAX],
            perm: [0; KEPT_MAX],
            size: 0,
        }
    }

    /// Keeps a copy of `lu` in place, or nothing when it has more than
    /// [`KEPT_MAX`] unknowns or a pivot's reciprocal is not finite (a
    /// pivot below about 5.6e-309, where [`KeptLu::solve_vec`]'s product
    /// with it would give NaN where [`Lu::solve_vec`]'s division does not;
    /// the chord steps then do not run and the Newton step factors anew).
    pub(crate) fn set<const P: usize>(&mut self, lu: &Lu<T, P>) {
        self.size = 0;
        if P == 0 || P > KEPT_MAX {
            return;
        }
        count(P);
        for i in 0..P {
            for j in 0..P {
                self.lut[j][i] = lu.lu[i][j];
            }
            self.inv_pivot[i] = T::ONE / lu.lu[i][i];
            self.perm[i] = lu.perm[i] as u8;
        }
        if self.inv_pivot[..P].iter().all(|v| v.is_finite()) {
            self.size = P;
        }
    }

    /// Keeps nothing.
    pub(crate) fn clear(&mut self) {
        self.size = 0;
    }

    /// The unknowns of the factorization kept (0: none).
    pub(crate) fn size(&self) -> usize {
        self.size
    }

    /// Whether a factorization of P unknowns is kept.
    pub(crate) fn holds(&self, p: usize) -> bool {
        self.size == p && p > 0
    }

    /// The kept operator's inverse applied to `b` (as [`Lu::solve_vec`],
    /// the same terms subtracted in the same order on the way down, the
    /// back substitution's in the opposite order and each pivot's division
    /// a product with its reciprocal, so the result may differ from
    /// [`Lu::solve_vec`]'s in the last bits); `None` when no factorization
    /// of P unknowns is kept.
    pub(crate) fn solve_vec<const P: usize>(&self, b: &[T; P]) -> Option<[T; P]> {
        if P > KEPT_MAX || !self.holds(P) {
            return None;
        }
        count(2 * P * P);
        let mut y = [T::ZERO; P];
        for i in 0..P {
            y[i] = b.get(usize::from(self.perm[i])).copied().unwrap_or(T::NAN);
        }
        // L y = P b, L unit lower triangular: column k of L is lut[k][k + 1..].
        // Two columns a pass: each y_i below both takes column k's term
        // and then column k + 1's, the subtractions of two passes in their
        // order (the same bits), with y read and written once for both.
        let mut k = 0;
        while k + 1 < P {
            let (c0, c1) = (&self.lut[k], &self.lut[k + 1]);
            let y0 = y[k];
            let y1 = y[k + 1] - c0[k + 1] * y0;
            y[k + 1] = y1;
            for ((yi, &l0), &l1) in y[k + 2..].iter_mut().zip(&c0[k + 2..P]).zip(&c1[k + 2..P]) {
                *yi = (*yi - l0 * y0) - l1 * y1;
            }
            k += 2;
        }
        // (an odd P's last column has nothing below it)
        // U x = y: column k of U is lut[k][..=k], its pivot's reciprocal
        // kept; two columns a pass as above, from the last
        let mut k = P;
        while k >= 2 {
            let (c1, c0) = (&self.lut[k - 1], &self.lut[k - 2]);
            let x1 = y[k - 1] * self.inv_pivot[k - 1];
            y[k - 1] = x1;
            let x0 = (y[k - 2] - c1[k - 2] * x1) * self.inv_pivot[k - 2];
            y[k - 2] = x0;
            for ((yi, &u1), &u0) in y[..k - 2].iter_mut().zip(&c1[..k - 2]).zip(&c0[..k - 2]) {
                *yi = (*yi - u1 * x1) - u0 * x0;
            }
            k -= 2;
        }
        if k == 1 {
            y[0] *= self.inv_pivot[0];
        }
        Some(y)
    }
}

/// The forward and back substitution of an LU factorization with partial
/// pivoting (P A = L U, L unit lower triangular), solving A x = b: `row(i)`
/// is row i of the factors (L's part below the diagonal, U's on and above),
/// `perm(i)` the row of b that went to row i.
fn substitute<'a, T: Real, const P: usize>(
    row: impl Fn(usize) -> &'a [T],
    perm: impl Fn(usize) -> usize,
    b: &[T; P],
) -> [T; P] {
    count(2 * P * P);
    let mut y = [T::ZERO; P];
    for i in 0..P {
        let mut s = b.get(perm(i)).copied().unwrap_or(T::ZERO);
        for (l, yk) in row(i).iter().take(i).zip(&y) {
            s -= *l * *yk;
        }
        y[i] = s;
    }
    for i in (0..P).rev() {
        let r = row(i);
        let mut s = y[i];
        for (u, yk) in r.iter().skip(i + 1).zip(&y[i + 1..]) {
            s -= *u * *yk;
        }
        y[i] = s / r.get(i).copied().unwrap_or(T::NAN);
    }
    y
}

/// Whether the symmetric `a` is positive semi-definite (`strict = false`,
/// with a tolerance relative to its scale) or positive definite
/// (`strict = true`), by the pivots of an LDLᵀ factorization.
pub(crate) fn is_positive<T: Real, const K: usize>(a: &Mat<T, K, K>, strict: bool) -> bool {
    let scale = max_abs(a);
    if !scale.is_finite() {
        return false;
    }
    if scale == T::ZERO {
        return !strict;
    }
    for i in 0..K {
        for j in 0..i {
            if (a[i][j] - a[j][i]).abs() > T::TOL.symmetric * scale {
                return false;
            }
        }
    }
    // Semi-definite: factor a + δI, δ a rounding-level shift.
    let shift = if strict {
        T::ZERO
    } else {
        T::TOL.semidefinite * scale
    };
    let floor = if strict {
        T::TOL.definite * scale
    } else {
        T::ZERO
    };
    pivots_exceed::<T, K>(|i, j| if i == j { a[i][i] + shift } else { a[i][j] }, floor)
}

/// Whether `a` is exactly symmetric (as every solver's result is, once
/// symmetrized); false with a NaN off the diagonal.
pub(crate) fn exactly_symmetric<T: Real, const K: usize>(a: &Mat<T, K, K>) -> bool {
    let mut symmetric = true;
    for i in 0..K {
        for j in 0..i {
            symmetric &= a[i][j] == a[j][i];
        }
    }
    symmetric
}

/// Whether every pivot of the LDLᵀ factorization of the symmetric matrix
/// with entries `at(i, j)` (i ≥ j read) exceeds `floor`: the pivots of
/// LDLᵀ are the squares of Cholesky's, so for `floor` = 0 this is
/// Cholesky's test for positive definiteness, without its square roots
/// (a software one, as `libm`'s is on a microcontroller without a
/// double-precision unit, costs more than the factorization at small K).
fn pivots_exceed<T: Real, const K: usize>(at: impl Fn(usize, usize) -> T, floor: T) -> bool {
    count(K * K * K / 3 + K * K);
    // below the diagonal: u[i][k] = L_ik D_k and l[i][k] = L_ik
    let mut u = zeros::<T, K, K>();
    let mut l = zeros::<T, K, K>();
    for j in 0..K {
        let mut dj = at(j, j);
        for k in 0..j {
            dj -= u[j][k] * l[j][k];
        }
        if dj.is_nan() || dj <= floor {
            return false;
        }
        for i in j + 1..K {
            let mut s = at(i, j);
            for k in 0..j {
                s -= u[i][k] * l[j][k];
            }
            u[i][j] = s;
            // a division, not a reciprocal: 1/D overflows for a subnormal D
            l[i][j] = s / dj;
        }
    }
    true
}

/// Whether the symmetric `a` − `floor`·I is positive definite, by a
/// LDLᵀ factorization (every pivot > 0): then every eigenvalue of `a`
/// exceeds `floor` (up to the factorization's own rounding, which `floor`
/// is chosen to dominate).
pub(crate) fn exceeds<T: Real, const K: usize>(a: &Mat<T, K, K>, floor: T) -> bool {
    if !all_finite(a) || floor.is_nan() {
        return false;
    }
    pivots_exceed::<T, K>(
        |i, j| {
            if i == j {
                a[i][i] - floor
            } else {
                T::of(0.5) * (a[i][j] + a[j][i])
            }
        },
        T::ZERO,
    )
}

/// Most sweeps of [`balance`].
pub(crate) const BALANCE_SWEEPS: usize = 16;

/// A diagonal similarity D (powers of two, so applying it is exact) that
/// balances the off-diagonal row and column 1-norms of D⁻¹AD, by the
/// Parlett–Reinsch iteration (LAPACK's `gebal` without permutations), at
/// most [`BALANCE_SWEEPS`] sweeps. Returns the diagonal of D.
pub(crate) fn balance<T: Real, const K: usize>(a: &Mat<T, K, K>) -> [T; K] {
    let mut m = *a;
    balance_with(&mut m, None)
}

/// [`balance_hamiltonian_in_place`] on copies: D alone.
#[cfg(test)]
pub(crate) fn balance_hamiltonian<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    g: &Mat<T, K, K>,
    q: &Mat<T, K, K>,
    start: &[T; K],
) -> [T; K] {
    let (mut a, mut g, mut q) = (*a, *g, *q);
    balance_with(&mut a, Some((&mut g, &mut q, start)))
}

/// The symplectic balancing of the Hamiltonian [[A, −G], [−Q, −Aᵀ]] by
/// diag(D, D⁻¹) (G, Q symmetric; D as in [`balance`]): D⁻¹AD, D⁻¹GD⁻¹ and
/// DQD, the maps the continuous Riccati solves run in. State i's
/// "column" norm is A's column i and Q's column i (they grow with d_i), its
/// "row" norm A's row i and G's row i (they shrink with d_i).
///
/// A alone does not measure an arm near rest: its lower blocks go to zero
/// with q̇ (A₂₂ ∝ C(q, q̇)) and, where the factorization of G vanishes, A₂₁
/// with them, so an A-only balancing scales the velocities by the ratio of
/// rounding-sized entries to the identity block (D down to 1e-18 at
/// q̇ = 1e-9 on the Puma 560) and the balanced G grows by 1/D². G's and
/// Q's entries keep the scaling at the sizes the solve works with.
///
/// It leaves the balanced D⁻¹AD, D⁻¹GD⁻¹ and DQD in `a`, `g` and `q` (the
/// products the balancing formed as it went: by powers of two, so the values
/// of scaling the originals by D, but for entries that pass through the
/// subnormal range), and returns D. The matrices are left as they were when
/// D is the identity for want of finite values.
pub(crate) fn balance_hamiltonian_in_place<T: Real, const K: usize>(
    a: &mut Mat<T, K, K>,
    g: &mut Mat<T, K, K>,
    q: &mut Mat<T, K, K>,
    start: &[T; K],
) -> [T; K] {
    balance_with(a, Some((g, q, start)))
}

/// The balancing of `m` (alone, or with G's and Q's measure), scaling `m`
/// (and G and Q) in place as it goes.
fn balance_with<T: Real, const K: usize>(
    m: &mut Mat<T, K, K>,
    gq: Option<(&mut Mat<T, K, K>, &mut Mat<T, K, K>, &[T; K])>,
) -> [T; K] {
    let limit = T::TOL.balance_limit;
    let mut d = [T::ONE; K];
    if !all_finite(m) {
        return d;
    }
    // G's and Q's running scalings, when they take part
    let mut gq = match gq {
        Some((g, q, start)) if all_finite(g) && all_finite(q) => {
            if start
                .iter()
                .all(|v| v.is_finite() && *v > T::ZERO && *v <= limit && *v >= T::ONE / limit)
            {
                d = *start;
                let inv = start.map(|v| T::ONE / v);
                count(3 * K * K);
                for i in 0..K {
                    for j in 0..K {
                        m[i][j] *= inv[i] * d[j];
                        g[i][j] *= inv[i] * inv[j];
                        q[i][j] *= d[i] * d[j];
                    }
                }
            }
            Some((g, q))
        }
        Some(_) => return d,
        None => None,
    };
    for _ in 0..BALANCE_SWEEPS {
        let mut changed = false;
        for i in 0..K {
            // the sum of the entries state i's scaling f moves, as
            // c·f + c2·f² + r/f + r2/f²: A's column i and row i, and with
            // G and Q their rows and columns i (off the diagonal each entry
            // twice, g_ij and g_ji) and their diagonal entries
            let (mut c, mut r) = (T::ZERO, T::ZERO);
            let (mut c2, mut r2) = (T::ZERO, T::ZERO);
            for j in 0..K {
                if j != i {
                    c += m[j][i].abs();
                    r += m[i][j].abs();
                }
            }
            count(4 * K);
            if let Some((g, q)) = &gq {
                for j in 0..K {
                    if j != i {
                        c += T::of(2.0) * q[j][i].abs();
                        r += T::of(2.0) * g[i][j].abs();
                    }
                }
                c2 = q[i][i].abs();
                r2 = g[i][i].abs();
                count(6 * K);
            }
            if c + c2 == T::ZERO || r + r2 == T::ZERO || !(c + c2 + r + r2).is_finite() {
                continue;
            }
            let total = (c + c2) + (r + r2);
            let mut f = T::ONE;
            // doublings while they lower the sum, then halvings while they
            // do not raise it; at most 128 each way (the balance limit).
            // Without G and Q (c2 = r2 = 0) these are Parlett–Reinsch's
            // tests c < r/2 and c ≥ 2r.
            for _ in 0..128 {
                if c + T::of(3.0) * c2 >= r * T::of(0.5) + T::of(0.75) * r2 || d[i] * f >= limit {
                    break;
                }
                c *= T::of(2.0);
                c2 *= T::of(4.0);
                r *= T::of(0.5);
                r2 *= T::of(0.25);
                f *= T::of(2.0);
            }
            for _ in 0..128 {
                if c * T::of(0.5) + T::of(0.75) * c2 < r + T::of(3.0) * r2
                    || d[i] * f <= T::ONE / limit
                {
                    break;
                }
                c *= T::of(0.5);
                c2 *= T::of(0.25);
                r *= T::of(2.0);
                r2 *= T::of(4.0);
                f *= T::of(0.5);
            }
            let (c, r) = (c + c2, r + r2);
            if f != T::ONE && c + r < T::of(0.95) * total {
                changed = true;
                d[i] *= f;
                // f is a power of two: 1/f is exact, and v·(1/f) is v/f
                let inv = T::ONE / f;
                for j in 0..K {
                    m[i][j] *= inv;
                    m[j][i] *= f;
                }
                if let Some((g, q)) = &mut gq {
                    for j in 0..K {
                        g[i][j] *= inv;
                        g[j][i] *= inv;
                        q[i][j] *= f;
                        q[j][i] *= f;
                    }
                }
            }
        }
        if !changed {
            break;
        }
    }
    d
}

/// Position of S_ij (i ≤ j) in the row-major packed upper triangle of an
/// n × n matrix (arguments in the order of `riccati_core::system::packed_index`).
pub const fn packed_index(i: usize, j: usize, n: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    i * n + j - i * (i + 1) / 2
}

/// `row[k] += v` (k < P for every packed index of a K × K matrix, so the
/// check never fails; it keeps the code free of a panic path).
fn add_at<T: Real, const P: usize>(row: &mut [T; P], k: usize, v: T) {
    if let Some(e) = row.get_mut(k) {
        *e += v;
    }
}

/// The packed upper triangle of a symmetric matrix.
pub(crate) fn pack<T: Real, const K: usize, const P: usize>(s: &Mat<T, K, K>) -> [T; P] {
    let mut out = [T::ZERO; P];
    let mut k = 0;
    for i in 0..K {
        for j in i..K {
            if k < P {
                out[k] = s[i][j];
            }
            k += 1;
        }
    }
    out
}

/// The symmetric matrix of a packed upper triangle.
pub(crate) fn unpack<T: Real, const K: usize, const P: usize>(s: &[T; P]) -> Mat<T, K, K> {
    let mut out = zeros::<T, K, K>();
    let mut k = 0;
    for i in 0..K {
        for j in i..K {
            if k < P {
                out[i][j] = s[k];
                out[j][i] = s[k];
            }
            k += 1;
        }
    }
    out
}

/// The symmetric X of a linear matrix equation, as a dense system in the
/// P = K(K+1)/2 packed unknowns: `fill(i, j, row)` writes the coefficients
/// of equation (i, j), i ≤ j, whose right-hand side is `rhs_sign`·W_ij.
/// `None` when the system is singular or the solution not finite.
/// With `keep`, the system's factorization is kept there (in place: a
/// P × P value returned through the callers would take a stack slot in
/// each of their frames).
fn packed_solve<T: Real, const K: usize, const P: usize>(
    w: &Mat<T, K, K>,
    rhs_sign: T,
    mut fill: impl FnMut(usize, usize, &mut [T; P]),
    keep: Option<&mut KeptLu<T>>,
) -> Option<Mat<T, K, K>> {
    let mut sys = zeros::<T, P, P>();
    let mut rhs = [T::ZERO; P];
    let mut row = 0;
    for i in 0..K {
        for j in i..K {
            if row >= P {
                return None;
            }
            fill(i, j, &mut sys[row]);
            rhs[row] = rhs_sign * w[i][j];
            row += 1;
        }
    }
    let lu = Lu::new(sys)?;
    let out = unpack::<T, K, P>(&lu.solve_vec(&rhs));
    if !all_finite(&out) {
        return None;
    }
    if let Some(kept) = keep {
        kept.set(&lu);
    }
    Some(out)
}

/// Solves Lᵀ X + X L = −W for the symmetric X (W symmetric) in the packed
/// unknowns. `None` when the operator is singular (λᵢ + λⱼ = 0 for
/// eigenvalues of L).
#[cfg(test)]
pub(crate) fn lyapunov<T: Real, const K: usize, const P: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
) -> Option<Mat<T, K, K>> {
    lyapunov_keeping::<T, K, P>(l, w, None)
}

/// [`lyapunov`], its packed system's factorization kept in `keep`.
pub(crate) fn lyapunov_keeping<T: Real, const K: usize, const P: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
    keep: Option<&mut KeptLu<T>>,
) -> Option<Mat<T, K, K>> {
    packed_solve::<T, K, P>(
        w,
        -T::ONE,
        |i, j, row| {
            count(2 * K);
            for k in 0..K {
                // (Lᵀ X)_ij = Σ_k L_ki X_kj, (X L)_ij = Σ_k X_ik L_kj
                add_at(row, packed_index(k, j, K), l[k][i]);
                add_at(row, packed_index(i, k, K), l[k][j]);
            }
        },
        keep,
    )
}

/// Solves Lᵀ X + X L = −W for a Hurwitz L by the Cayley transform and the
/// squared Smith iteration, in K × K products only: with U = (L − pI)⁻¹,
/// Ã = U(L + pI) and W̃ = 2p UᵀWU, X − ÃᵀXÃ = W̃, so X = Σ (Ãᵀ)ᵏ W̃ Ãᵏ,
/// summed by doubling (Xₖ₊₁ = Xₖ + AₖᵀXₖAₖ, Aₖ₊₁ = Aₖ²). The shift p is the
/// geometric mean of the estimates ‖L‖₁ and 1/‖L⁻¹‖₁ of the largest and
/// smallest |λ(L)|, which makes ρ(Ã) = max |(λ + p)/(λ − p)| small for a
/// real spectrum between them. `None` when L is singular, when Ã does not
/// contract within `max_steps` doublings (L not Hurwitz, or eigenvalues
/// too near the imaginary axis), or on a non-finite value. The doubling's
/// steps are measured against max(max|X|, `size`) ([`stein_smith`]).
pub(crate) fn lyapunov_smith<T: Real, const K: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
    max_steps: usize,
    size: T,
) -> Option<Mat<T, K, K>> {
    lyapunov_smith_at::<T, 1, K>(l, w, max_steps, size, (None, None)).map(|(x, ..)| x)
}

/// [`lyapunov_smith`] with the shift p given (`Some`) instead of estimated
/// (which costs an inverse of L): X, the shift used, the doubling's steps
/// and its estimate of the transformed L's spectral radius
/// ([`stein_smith`]). Any p > 0 gives the same X up to rounding; p decides how many
/// steps the doubling takes. With `arm` = the diagonal D of an L of an
/// arm's block form [[−σI, D], [R, T]] (N × N blocks, K = 2N: a flow
/// step's Ac − I/2h on an arm), the inverses of L and L − pI are formed
/// by [`arm_inverse`] from the N × N Schur complement instead (at N = 7
/// 1.6 k flops each against 7.3 k).
pub(crate) fn lyapunov_smith_at<T: Real, const N: usize, const K: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
    max_steps: usize,
    size: T,
    (shift, arm): (Option<T>, Option<&[T; N]>),
) -> Option<(Mat<T, K, K>, T, usize, T)> {
    let inverse = |m: &Mat<T, K, K>| inverse_of::<T, N, K>(m, arm);
    let p = match shift {
        Some(p) if p.is_finite() && p > T::ZERO => p,
        Some(_) => return None,
        None => {
            let big = norm1(l);
            let small = T::ONE / norm1(&inverse(l)?);
            if !(big.is_finite() && small.is_finite() && small > T::ZERO) {
                return None;
            }
            (big * small).sqrt()
        }
    };
    let mut lm = *l;
    for i in 0..K {
        lm[i][i] -= p;
    }
    let mut u = inverse(&lm)?;
    let mut w_tilde = zeros::<T, K, K>();
    congruence_into(&u, w, &mut w_tilde);
    // W̃ = 2p UᵀWU and, U done with, Ã = U((L − pI) + 2pI) = I + 2pU in
    // its place (the values of `scale`, in place)
    let two_p = T::of(2.0) * p;
    count(2 * K * K);
    for (wr, ur) in w_tilde.iter_mut().zip(u.iter_mut()) {
        for (v, a) in wr.iter_mut().zip(ur.iter_mut()) {
            *v *= two_p;
            *a *= two_p;
        }
    }
    for (i, r) in u.iter_mut().enumerate() {
        r[i] += T::ONE;
    }
    stein_smith(&u, &w_tilde, max_steps, size).map(|(x, steps, rho)| (x, p, steps, rho))
}

/// M⁻¹ by [`arm_inverse`] with `arm` = D, else (or when it declines)
/// densely. Not inlined: its two calls in [`lyapunov_smith_at`] share one
/// copy of both (flash on a microcontroller).
#[inline(never)]
fn inverse_of<T: Real, const N: usize, const K: usize>(
    m: &Mat<T, K, K>,
    arm: Option<&[T; N]>,
) -> Option<Mat<T, K, K>> {
    arm.and_then(|d| arm_inverse::<T, N, K>(m, d))
        .or_else(|| Lu::new(*m).map(|lu| lu.solve(&identity::<T, K>())))
}

/// M⁻¹ for M = [[−σI, D], [R, T]] (N × N blocks, K = 2N, D = diag(`d`),
/// σ = −M₀₀ finite and ≠ 0; the blocks are read from `m`, whose upper
/// left block and D the caller has checked), by the Schur complement
/// Sc = T + R D/σ: M⁻¹ = [[−I/σ + D W/σ, D Sc⁻¹/σ], [W, Sc⁻¹]],
/// W = Sc⁻¹ R/σ. One N × N factorization and inverse and one N × N
/// product, where the dense inverse takes a K × K factorization and K
/// right-hand sides.
///
/// The elimination takes its first N pivots −σ without the row exchanges
/// of partial pivoting, so its error grows with
/// γ = max|R|·max|D|/(σ·max|T|), about 1.5 γ ε relative (an independent
/// audit's measurement against a 60-digit inverse; the dense LU's does not
/// grow so). The inverse enters the Smith doubling's Ã = I + 2pU and
/// W̃ = 2pUᵀWU, so it is formed here only for γ ≤ [`ARM_INVERSE_GROWTH`]
/// (at most about 3e-13 relative): a flow step's σ ≥ 1/2h keeps γ below
/// 730 on every tick of that audit, stiff weights included. `None` beyond
/// that, when Sc is singular or a value is not finite; the caller then
/// forms the dense inverse ([`inverse_of`]).
pub(crate) fn arm_inverse<T: Real, const N: usize, const K: usize>(
    m: &Mat<T, K, K>,
    d: &[T; N],
) -> Option<Mat<T, K, K>> {
    if 2 * N != K {
        return None;
    }
    let inv_s = -T::ONE / m[0][0];
    if !(inv_s.is_finite() && inv_s != T::ZERO) {
        return None;
    }
    // D/σ first (R·D can underflow where R·(D/σ) does not)
    let d_s = d.map(|v| v * inv_s);
    let mut sc = zeros::<T, N, N>();
    let mut r = zeros::<T, N, N>();
    let (mut r_max, mut t_max) = (T::ZERO, T::ZERO);
    for i in 0..N {
        for j in 0..N {
            r[i][j] = m[N + i][j];
            let t = m[N + i][N + j];
            r_max = r_max.max(r[i][j].abs());
            t_max = t_max.max(t.abs());
            sc[i][j] = t + r[i][j] * d_s[j];
        }
    }
    count(2 * N * N + N);
    let d_max = d_s.iter().fold(T::ZERO, |a, v| a.max(v.abs()));
    // (false for a NaN product too: an infinite R with a zero D)
    let within = r_max * d_max <= T::of(ARM_INVERSE_GROWTH) * t_max;
    if !within {
        return None;
    }
    let sc_inv = Lu::new(sc)?.solve(&identity::<T, N>());
    let mut w = mul(&sc_inv, &r);
    for v in w.iter_mut().flatten() {
        *v *= inv_s;
    }
    let mut out = zeros::<T, K, K>();
    for i in 0..N {
        for j in 0..N {
            out[i][j] = d_s[i] * w[i][j];
            out[i][N + j] = d_s[i] * sc_inv[i][j];
            out[N + i][j] = w[i][j];
            out[N + i][N + j] = sc_inv[i][j];
        }
        out[i][i] -= inv_s;
    }
    count(3 * N * N + N);
    all_finite(&out).then_some(out)
}

/// The largest growth γ = max|R|·max|D|/(σ·max|T|) for which
/// [`arm_inverse`] forms its block inverse.
pub(crate) const ARM_INVERSE_GROWTH: f64 = 1e3;

/// Solves X − Lᵀ X L = W (ρ(L) < 1) by one Möbius transform and Smith
/// doubling. Ā = M⁻¹N with M = (1 − p)L − (1 + p)I, N = (1 + p)L − (1 − p)I
/// maps each eigenvalue λ of L to μ = ((1 + p)λ − (1 − p))/((1 − p)λ − (1 + p)),
/// and since M and N commute (both are polynomials in L),
/// MᵀXM − NᵀXN = 4p (X − LᵀXL), so X − ĀᵀXĀ = 4p VᵀWV, V = M⁻¹.
/// The map is the inverse Cayley transform λ̂ = (λ − 1)/(λ + 1) into the
/// continuous-time equation followed by the shifted Cayley transform
/// μ = (λ̂ + p)/(λ̂ − p) of [`lyapunov_smith`], with its shift p from the
/// same norms of Â = (L + I)⁻¹(L − I) and Â⁻¹ = (L − I)⁻¹(L + I), but as
/// one transform: one inverse, one product and one congruence, where the
/// two transforms one after the other took three, two and two. `None` when
/// L ± I or M is singular, on a non-finite value, or when the doubling
/// does not settle within `max_steps` steps.
pub(crate) fn stein_mobius<T: Real, const K: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
    max_steps: usize,
) -> Option<Mat<T, K, K>> {
    let eye = identity::<T, K>();
    let (mut lp, mut lm) = (*l, *l);
    for i in 0..K {
        lp[i][i] += T::ONE;
        lm[i][i] -= T::ONE;
    }
    count(2 * K);
    // L + I and L − I commute, so Â and its inverse are plain solves
    let big = norm1(&Lu::new(lp)?.solve(&lm));
    let small = T::ONE / norm1(&Lu::new(lm)?.solve(&lp));
    if !(big.is_finite() && small.is_finite() && small > T::ZERO) {
        return None;
    }
    let p = (big * small).sqrt();
    let mut m = scale(l, T::ONE - p);
    let mut n = scale(l, T::ONE + p);
    for i in 0..K {
        m[i][i] -= T::ONE + p;
        n[i][i] -= T::ONE - p;
    }
    count(2 * K);
    let v = Lu::new(m)?.solve(&eye);
    let a = mul(&v, &n);
    let w_bar = scale(&congruence(&v, w), T::of(4.0) * p);
    stein_smith(&a, &w_bar, max_steps, T::ZERO).map(|(x, ..)| x)
}

/// Solves X − Aᵀ X A = W for ρ(A) < 1 by the squared Smith iteration
/// (Xₖ₊₁ = Xₖ + AₖᵀXₖAₖ, Aₖ₊₁ = Aₖ², X₀ = W, A₀ = A): 3 K × K products a
/// step, each step squaring the contraction. Each step's size is measured
/// against max(max|X|, `size`): 0 for X alone; the flow step passes max|S|
/// for its increment X = ΔS, which only has to be exact to below the
/// rounding of S + ΔS. X, the steps taken and an estimate of ρ(A),
/// max|A⁴|^(1/4) (from the powers a solve of 3 or 4 steps forms anyway; a
/// shorter or longer one gives that of its own power), which the flow's shift search
/// lowers; `None` when it has not settled after `max_steps` steps or meets
/// a non-finite value.
pub(crate) fn stein_smith<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
    max_steps: usize,
    size: T,
) -> Option<(Mat<T, K, K>, usize, T)> {
    // A and its square in two buffers, each square formed into the other
    // (a square assigned to A was a move of the whole matrix a step)
    let mut powers = [*a, zeros::<T, K, K>()];
    let mut cur = 0;
    let mut x = *w;
    let (mut last, mut before) = (None, None);
    let mut step = zeros::<T, K, K>();
    for steps in 1..=max_steps {
        congruence_into(&powers[cur], &x, &mut step);
        let (step_max, x_max) = (max_abs(&step), max_abs(&x));
        // against X itself for the test of one step (a first step can come
        // before the transient growth of a non-normal A's powers), against
        // max(max|X|, size) for the prediction from the fall of the steps
        let own = step_max / x_max.max(T::MIN_POSITIVE);
        let change = step_max / x_max.max(size).max(T::MIN_POSITIVE);
        // X + step in place (the values of `add`)
        count(K * K);
        for (xr, sr) in x.iter_mut().zip(&step) {
            for (v, &d) in xr.iter_mut().zip(sr) {
                *v += d;
            }
        }
        if !own.is_finite() {
            return None;
        }
        let settles = last.is_some_and(|l| settled(change, l, before.filter(|_| size > T::ZERO)));
        if own < T::TOL.smith_change || settles {
            symmetrize(&mut x);
            // ρ(A) by max|A⁴|^(1/4), from the buffer that holds A⁴ after 3
            // or 4 steps (after more, the other buffer's A^(2^(steps − 2)),
            // after fewer A² or A, each by its own root)
            let (power, roots) = match steps {
                1 => (&powers[cur], 0),
                2 => (&powers[cur], 1),
                3 => (&powers[cur], 2),
                _ => (&powers[1 - cur], steps - 2),
            };
            let mut rho = max_abs(power);
            count(roots);
            for _ in 0..roots {
                rho = rho.sqrt();
            }
            return all_finite(&x).then_some((x, steps, rho));
        }
        before = last;
        last = Some(change);
        let [p0, p1] = &mut powers;
        if cur == 0 {
            mul_into(p0, p0, p1);
        } else {
            mul_into(p1, p1, p0);
        }
        cur = 1 - cur;
    }
    None
}

/// Whether a Smith step of relative size `change`, after ones of size
/// `last` and `before`, leaves the rest of the sum below `smith_change`.
/// Step k adds (Aᵏ)ᵀX Aᵏ with A squared at each step, so the steps fall as
/// ρ^(2^k) once the non-normal transients of Aᵏ have passed: each fall the
/// square of the one before, the next step about c·(c/c₋₁)². The fall
/// must have begun (c ≤ c₋₁/1000); the next step is then taken as
/// c·(c/c₋₁), a geometric fall's (which holds however the falls go on), or
/// as 10·c·(c/c₋₁)² when this fall was at least the square of the one
/// before within 10× (the squaring seen, not assumed: a first fall of
/// 1e-6 followed by one of 1e-4, which an audit found on non-normal L,
/// does not count). [`stein_smith`] passes `before` only for a solve
/// measured against a larger `size`, the flow's increment; every other
/// solve keeps the geometric rule alone (on unshifted non-normal L the
/// squaring prediction left up to 1e-7 where that rule left 1.5e-12).
/// Against the size, over an audit's 30 000 random Hurwitz L shifted by
/// −1/2h as the flow's (non-normal ones among them, K = 4 to 14, size
/// 10² to 10⁶ max|X|), the solve stayed within 7.4e-14 of the size, 3 of
/// them above 1e-14. On the Panda's flow path (one tick's solve) the falls
/// are 1.5e-2, 1.9e-4, 3.7e-8.
fn settled<T: Real>(change: T, last: T, before: Option<T>) -> bool {
    let tol = T::TOL.smith_change;
    if change > last * T::of(1e-3) {
        return false;
    }
    let fall = change / last;
    if change * fall < tol {
        return true;
    }
    before.is_some_and(|b| {
        let fall_before = last / b;
        fall_before < T::ONE
            && fall <= T::of(10.0) * fall_before * fall_before
            && T::of(10.0) * change * fall * fall < tol
    })
}

/// Solves X − Lᵀ X L = W (the Stein, or discrete Lyapunov, equation) for
/// the symmetric X in the packed unknowns. `None` when it is singular
/// (λᵢλⱼ = 1 for eigenvalues of L).
#[cfg(test)]
pub(crate) fn stein<T: Real, const K: usize, const P: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
) -> Option<Mat<T, K, K>> {
    stein_keeping::<T, K, P>(l, w, None)
}

/// [`stein`], its packed system's factorization kept in `keep`.
pub(crate) fn stein_keeping<T: Real, const K: usize, const P: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
    keep: Option<&mut KeptLu<T>>,
) -> Option<Mat<T, K, K>> {
    packed_solve::<T, K, P>(
        w,
        T::ONE,
        |i, j, row| {
            add_at(row, packed_index(i, j, K), T::ONE);
            count(3 * K * K);
            // (Lᵀ X L)_ij = Σ_kl L_ki X_kl L_lj, X_kl = X_lk packed once
            for k in 0..K {
                let (lki, lkj) = (l[k][i], l[k][j]);
                if lki == T::ZERO && lkj == T::ZERO {
                    continue;
                }
                // the packed indices of (k, k..K) are consecutive
                let base = packed_index(k, k, K);
                for m in k..K {
                    let c = if m == k {
                        lki * lkj
                    } else {
                        lki * l[m][j] + l[m][i] * lkj
                    };
                    add_at(row, base + (m - k), -c);
                }
            }
        },
        keep,
    )
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Marsaglia's xorshift64 from `seed`: the tests' reproducible bits
    /// (the crate's unit tests share it).
    pub(crate) fn xorshift(mut seed: u64) -> impl FnMut() -> u64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        }
    }

    /// Uniform in [lo, lo + width) from xorshift64's top 53 bits.
    pub(crate) fn uniform(
        mut bits: impl FnMut() -> u64,
        lo: f64,
        width: f64,
    ) -> impl FnMut() -> f64 {
        move || lo + width * ((bits() >> 11) as f64 / (1u64 << 53) as f64)
    }

    #[test]
    fn the_lane_max_norm_is_the_entrywise_one_with_nan_and_infinity() {
        // the entry-by-entry definition: NaN anywhere is NaN, else the
        // largest |v| (an infinity included)
        fn reference<const R: usize, const C: usize>(a: &Mat<f64, R, C>) -> f64 {
            if a.iter().flatten().any(|x| x.is_nan()) {
                f64::NAN
            } else {
                a.iter().flatten().fold(0.0, |m, v| m.max(v.abs()))
            }
        }
        // random entries: −0, NaN, ±∞ now and then, magnitudes over 2^±150;
        // 5 × 7 takes the per-column lanes, 9 × 9 (a remainder of one
        // entry) and 14 × 14 the four lanes in memory order
        fn random_check<const R: usize, const C: usize>(next: &mut impl FnMut() -> u64, n: usize) {
            for _ in 0..n {
                let mut a = [[0.0f64; C]; R];
                for v in a.iter_mut().flatten() {
                    let r = next();
                    *v = match r % 16 {
                        0 => -0.0,
                        1 if r % 97 == 0 => f64::NAN,
                        2 if r % 89 == 0 => f64::NEG_INFINITY,
                        3 if r % 83 == 0 => f64::INFINITY,
                        _ => {
                            let m = (r >> 11) as f64 * 2f64.powi((r % 200) as i32 - 150);
                            if r & 32 == 0 {
                                m
                            } else {
                                -m
                            }
                        }
                    };
                }
                let (got, want) = (max_abs(&a), reference(&a));
                assert!(
                    got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                    "{a:?}: {got} vs {want}"
                );
            }
        }
        let mut next = xorshift(0x9e37_79b9_7f4a_7c15);
        random_check::<5, 7>(&mut next, 20_000);
        random_check::<9, 9>(&mut next, 10_000);
        random_check::<14, 14>(&mut next, 5_000);
        // other shapes: a row, a column, the Panda's state size
        let m: Mat<f64, 1, 9> = [core::array::from_fn(|j| (j as f64 - 4.0) * 1.5)];
        assert_eq!(max_abs(&m), 6.0);
        let m: Mat<f64, 9, 1> = core::array::from_fn(|i| [-(i as f64)]);
        assert_eq!(max_abs(&m), 8.0);
        let mut m: Mat<f64, 14, 14> =
            core::array::from_fn(|i| core::array::from_fn(|j| ((i * 14 + j) as f64).sin()));
        assert_eq!(max_abs(&m).to_bits(), reference(&m).to_bits());
        m[13][0] = f64::NAN;
        assert!(max_abs(&m).is_nan());
        assert_eq!(max_abs(&[[0.0f64; 3]; 2]), 0.0);
        assert!(max_abs(&[[1.0, f64::NAN, f64::INFINITY]]).is_nan());
        assert_eq!(max_abs(&[[-3.0, f64::NEG_INFINITY]]), f64::INFINITY);
        // a NaN stays when larger entries follow it in its column
        assert!(max_abs(&[[f64::NAN, 1.0], [5.0, 2.0], [f64::INFINITY, 0.0]]).is_nan());
    }

    #[test]
    fn finiteness_by_lane_sums_is_the_entrywise_one() {
        // one entry at a time made NaN, +∞ or −∞ (and the largest finite
        // value, which v − v keeps at 0), at every position of each shape
        fn at_every_entry<const R: usize, const C: usize>() {
            let base: Mat<f64, R, C> = core::array::from_fn(|i| {
                core::array::from_fn(|j| ((i * C + j) as f64 * 0.37).sin() * 1e300)
            });
            assert!(all_finite(&base));
            for k in 0..R * C {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX] {
                    let mut a = base;
                    a[k / C][k % C] = bad;
                    assert_eq!(
                        all_finite(&a),
                        bad.is_finite(),
                        "{R} × {C}, entry {k}: {bad}"
                    );
                }
            }
        }
        at_every_entry::<5, 7>();
        at_every_entry::<9, 9>();
        at_every_entry::<14, 14>();
        at_every_entry::<1, 3>();
    }

    /// The largest |a − b| over the entries.
    fn max_abs_diff<const K: usize>(a: &Mat<f64, K, K>, b: &Mat<f64, K, K>) -> f64 {
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .fold(0.0, |d, (x, y)| d.max((x - y).abs()))
    }

    #[test]
    fn the_kept_solve_matches_the_lu_solve_and_refuses_a_vanishing_pivot() {
        // a pivoting 4 × 4 system: rows in the wrong order, growth below
        let a = [
            [1e-3, 2.0, 0.5, 1.0],
            [3.0, -1.0, 2.0, 0.25],
            [0.5, 4.0, -2.0, 1.5],
            [2.0, 0.1, 1.0, -3.0],
        ];
        let b = [1.0, -2.0, 0.5, 3.0];
        let lu = Lu::new(a).unwrap();
        let mut kept = KeptLu::none();
        kept.set(&lu);
        assert!(kept.holds(4));
        let (x, want) = (kept.solve_vec(&b).unwrap(), lu.solve_vec(&b));
        for (u, v) in x.iter().zip(&want) {
            assert!(
                (u - v).abs() <= 1e-15 * v.abs().max(1.0),
                "{x:?} vs {want:?}"
            );
        }
        assert!(kept.solve_vec(&[1.0; 3]).is_none());
        // a last pivot whose reciprocal overflows: nothing kept
        let tiny = Lu::new([[1e-300, 0.0], [0.0, 1e-309]]).unwrap();
        kept.set(&tiny);
        assert_eq!(kept.size(), 0);
        assert!(kept.solve_vec(&[1e-300, 0.0]).is_none());
    }

    #[test]
    fn the_lane_one_norm_is_the_column_by_column_one() {
        // column by column in the order of the rows, the largest sum by
        // `max` (which passes over a NaN sum, as the lanes' fold does)
        fn reference<const R: usize, const C: usize>(a: &Mat<f64, R, C>) -> f64 {
            let mut best = 0.0f64;
            for j in 0..C {
                let s = a.iter().fold(0.0, |acc, r| acc + r[j].abs());
                best = best.max(s);
            }
            best
        }
        let mut next = xorshift(0x51f1_5e7b_3c6d_a4e9);
        for _ in 0..5_000 {
            let mut a = [[0.0f64; 6]; 9];
            for v in a.iter_mut().flatten() {
                let r = next();
                *v = match r % 64 {
                    0 => f64::NAN,
                    1 => f64::INFINITY,
                    2 => -0.0,
                    _ => (r >> 11) as f64 * 2f64.powi((r % 120) as i32 - 110) - 1.0,
                };
            }
            let (got, want) = (norm1(&a), reference(&a));
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "{a:?}: {got} vs {want}"
            );
        }
        let m: Mat<f64, 14, 14> =
            core::array::from_fn(|i| core::array::from_fn(|j| ((i * 3 + j * 5) as f64).cos()));
        assert_eq!(norm1(&m).to_bits(), reference(&m).to_bits());
    }

    /// The kept solve one column a pass, as it was before the columns were
    /// paired: the pairing must give these bits.
    fn one_column_a_pass<const P: usize>(kept: &KeptLu<f64>, b: &[f64; P]) -> [f64; P] {
        let mut y = [0.0; P];
        for i in 0..P {
            y[i] = b[usize::from(kept.perm[i])];
        }
        for k in 0..P {
            let yk = y[k];
            for i in k + 1..P {
                y[i] -= kept.lut[k][i] * yk;
            }
        }
        for k in (0..P).rev() {
            let xk = y[k] * kept.inv_pivot[k];
            y[k] = xk;
            for i in 0..k {
                y[i] -= kept.lut[k][i] * xk;
            }
        }
        y
    }

    fn paired_equals_one_column<const P: usize>(next: &mut impl FnMut() -> f64) {
        for _ in 0..50 {
            let mut a = [[0.0; P]; P];
            for (i, row) in a.iter_mut().enumerate() {
                for v in row.iter_mut() {
                    *v = next();
                }
                row[i] += 0.5 * next();
            }
            let b: [f64; P] = core::array::from_fn(|_| next());
            let Some(lu) = Lu::new(a) else { continue };
            let mut kept = KeptLu::none();
            kept.set(&lu);
            let got = kept.solve_vec(&b).unwrap();
            let want = one_column_a_pass(&kept, &b);
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "P = {P}");
        }
    }

    #[test]
    fn the_paired_kept_solve_gives_the_bits_of_one_column_a_pass() {
        let mut next = uniform(xorshift(0x2545_f491_4f6c_dd1d), -1.0, 2.0);
        // every size a kept factorization can have, 1 to KEPT_MAX = 21
        macro_rules! sizes {
            ($($p:literal)*) => { $(paired_equals_one_column::<$p>(&mut next);)* };
        }
        sizes!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21);
    }

    #[test]
    fn packed_index_is_row_major_upper_triangle() {
        let mut k = 0;
        for i in 0..5 {
            for j in i..5 {
                assert_eq!(packed_index(i, j, 5), k);
                assert_eq!(packed_index(j, i, 5), k);
                k += 1;
            }
        }
    }

    #[test]
    fn sqrt_is_correctly_rounded() {
        use crate::Real;
        let xs = [
            5e-324,
            1e-310,
            1e-300,
            1e-20,
            0.3,
            2.0,
            3.0,
            1e5,
            1.7e300,
            f64::MAX,
        ];
        for &x in &xs {
            assert_eq!(Real::sqrt(x).to_bits(), x.sqrt().to_bits(), "{x}");
            let y = x as f32;
            assert_eq!(Real::sqrt(y).to_bits(), y.sqrt().to_bits(), "{y}");
        }
        assert!(Real::sqrt(-1.0f64).is_nan() && Real::sqrt(-1.0f32).is_nan());
        assert_eq!(Real::sqrt(f64::INFINITY), f64::INFINITY);
    }

    #[test]
    fn lu_solves_and_refuses_singular() {
        let a = [[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]];
        let b = [[1.0], [2.0], [3.0]];
        let x = Lu::new(a).unwrap().solve(&b);
        let r = mul(&a, &x);
        for i in 0..3 {
            assert!((r[i][0] - b[i][0]).abs() < 1e-14);
        }
        assert!(Lu::new([[1.0, 2.0], [2.0, 4.0]]).is_none());
        assert!(Lu::new([[f64::NAN, 0.0], [0.0, 1.0]]).is_none());
    }

    #[test]
    fn lyapunov_residual_vanishes() {
        let l = [[-1.0, 2.0, 0.0], [0.0, -3.0, 1.0], [0.5, 0.0, -2.0]];
        let w = [[2.0, 0.1, 0.0], [0.1, 1.0, 0.3], [0.0, 0.3, 4.0]];
        let x = lyapunov::<f64, 3, 6>(&l, &w).unwrap();
        let r = add(&add(&tmul(&l, &x), &mul(&x, &l)), &w);
        assert!(max_abs(&r) < 1e-13, "{r:?}");
    }

    #[test]
    fn the_arm_inverse_is_the_dense_inverse() {
        // M = [[−σI, D], [R, T]] with random R, T, D (a zero entry among
        // them) and σ from 1e-2 to 1e4, against the dense LU inverse
        let mut next = uniform(xorshift(0x6a09_e667_f3bc_c908), -1.0, 2.0);
        for trial in 0..400 {
            let sigma = 10f64.powf(-2.0 + 6.0 * (trial % 25) as f64 / 24.0);
            let mut d = [0.0; 4];
            for (i, v) in d.iter_mut().enumerate() {
                *v = if (trial + i) % 7 == 0 {
                    0.0
                } else {
                    2f64.powi(i as i32 - 2)
                };
            }
            let mut m = [[0.0; 8]; 8];
            for i in 0..4 {
                m[i][i] = -sigma;
                m[i][4 + i] = d[i];
                for j in 0..8 {
                    m[4 + i][j] = 30.0 * next();
                }
            }
            let want = Lu::new(m).unwrap().solve(&identity::<f64, 8>());
            let got = arm_inverse::<f64, 4, 8>(&m, &d).unwrap();
            let err = max_abs_diff(&got, &want);
            // both within the rounding of an inverse of this conditioning
            let cond = norm1(&m) * norm1(&want);
            assert!(
                err <= 1e-13 * cond * max_abs(&want),
                "trial {trial}: {err:e} (cond {cond:e})"
            );
            // and M M⁻¹ = I
            let mut r = mul(&m, &got);
            for i in 0..8 {
                r[i][i] -= 1.0;
            }
            assert!(
                max_abs(&r) <= 1e-12 * cond,
                "trial {trial}: {:e}",
                max_abs(&r)
            );
        }
        // a singular Schur complement (M singular): refused
        let mut m = [[0.0; 4]; 4];
        m[0][0] = -1.0;
        m[1][1] = -1.0;
        m[0][2] = 1.0;
        m[1][3] = 1.0;
        m[2][0] = 1.0; // T = 0, R = [[1, 0], [0, 0]]: Sc = R D/σ has a zero row
        assert!(arm_inverse::<f64, 2, 4>(&m, &[1.0, 1.0]).is_none());
        // a size that is not two blocks: refused
        assert!(arm_inverse::<f64, 2, 5>(&[[0.0; 5]; 5], &[1.0, 1.0]).is_none());
        // growth γ = |R||D|/(σ|T|) beyond ARM_INVERSE_GROWTH (an audit's
        // [[−500, 1], [1e12, −500]], 1e-9 off by blocks): declined, and
        // `inverse_of` forms the dense inverse
        let stiff = [[-500.0, 1.0], [1e12, -500.0]];
        assert!(arm_inverse::<f64, 1, 2>(&stiff, &[1.0]).is_none());
        let dense = inverse_of::<f64, 1, 2>(&stiff, Some(&[1.0])).unwrap();
        let want = Lu::new(stiff).unwrap().solve(&identity::<f64, 2>());
        assert_eq!(dense, want);
        // σ not finite: declined
        for sigma in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            let m = [[-sigma, 0.0], [1.0, 1.0]];
            assert!(
                arm_inverse::<f64, 1, 2>(&m, &[0.0]).is_none(),
                "σ = {sigma}"
            );
        }
        // far from 1 in scale: R·(D/σ), not (R·D)/σ, so no underflow
        for scale in [1e-160, 1e160] {
            let m = [[-scale, scale], [scale, scale]];
            let got = arm_inverse::<f64, 1, 2>(&m, &[scale]);
            let want = Lu::new(m).unwrap().solve(&identity::<f64, 2>());
            let got = got.unwrap_or_else(|| panic!("scale {scale:e}: declined"));
            assert!(
                max_abs_diff(&got, &want) <= 4.0 * f64::EPSILON * max_abs(&want),
                "scale {scale:e}"
            );
        }
    }

    #[test]
    fn smith_matches_the_dense_lyapunov_solve() {
        let l = [[-1.0, 2.0, 0.0], [0.0, -30.0, 1.0], [0.5, 0.0, -200.0]];
        let w = [[2.0, 0.1, 0.0], [0.1, 1.0, 0.3], [0.0, 0.3, 4.0]];
        let dense = lyapunov::<f64, 3, 6>(&l, &w).unwrap();
        let smith = lyapunov_smith(&l, &w, 64, 0.0).unwrap();
        let d = max_abs_diff(&dense, &smith);
        assert!(d < 1e-14 * max_abs(&dense), "{d:e}");
        // not Hurwitz: refused
        let unstable = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -2.0]];
        assert!(lyapunov_smith(&unstable, &w, 64, 0.0).is_none());
    }

    #[test]
    fn smith_stopped_early_matches_the_dense_solve_on_a_flow_step() {
        // the flow's L = Ac − I/2h at h = 1 ms: a non-normal Ac (strong
        // upper coupling, eigenvalues −1 … −281 on the diagonal) shifted by
        // −500, where the steps fall as 2e-2, 4e-4, 2e-7, 3e-14, so the
        // iteration stops after the fourth, without the fifth (≈ 1e-27)
        // that `smith_change` alone would take
        let mut next = uniform(xorshift(0x2545_f491_4f6c_dd1d), -0.5, 1.0);
        let mut l = [[0.0; 8]; 8];
        for i in 0..8 {
            for j in i..8 {
                l[i][j] = if i == j {
                    -1.0 - 40.0 * i as f64
                } else {
                    60.0 * next()
                };
            }
            l[i][i] -= 500.0;
        }
        let mut w = [[0.0; 8]; 8];
        for i in 0..8 {
            for j in i..8 {
                w[i][j] = next();
                w[j][i] = w[i][j];
            }
            w[i][i] += 4.0;
        }
        let dense = lyapunov::<f64, 8, 36>(&l, &w).unwrap();
        let smith = lyapunov_smith(&l, &w, 64, 0.0).unwrap();
        let d = max_abs_diff(&dense, &smith);
        assert!(d < 1e-14 * max_abs(&dense), "{d:e}");
        // measured against a larger size (the flow's S for its increment),
        // exact to that size's rounding
        let size = 1e4 * max_abs(&dense);
        let coarse = lyapunov_smith(&l, &w, 64, size).unwrap();
        let d = max_abs_diff(&dense, &coarse);
        assert!(d < 1e-14 * size, "{d:e}");
        // a step that has not fallen from its predecessor does not stop it
        assert!(!settled(1e-9, 1e-9, None));
        assert!(settled(1e-14, 1e-7, None));
        assert!(!settled(1e-5, 1e-2, None));
        // the squaring prediction only once a fall was the square of the
        // one before: the Panda flow's falls 1.5e-2 then 1.9e-4 (at 8e-12
        // of S), and the audit's non-normal 1.7e-6 then 9.9e-5
        assert!(settled(
            8e-12,
            8e-12 / 1.9e-4,
            Some(8e-12 / 1.9e-4 / 1.5e-2)
        ));
        assert!(!settled(8e-12, 8e-12 / 1.9e-4, None));
        assert!(!settled(1.667e-10, 1.686e-6, Some(0.99978)));
    }

    #[test]
    fn smith_is_not_stopped_by_a_first_fall_before_the_squaring() {
        // an audit's non-normal L (a 1e6 coupling): the steps fall by
        // 1.7e-6, then by only 9.9e-5, then by 7.8e-15; extrapolating the
        // first fall's square stopped after two steps, 1.7e-10 off
        let lf = [
            [
                -557.1844532364929,
                -44.313920841297744,
                0.0007907892344238827,
                -0.3766318421598278,
            ],
            [
                205.11635181408917,
                -461.02290258504854,
                0.010770658436224502,
                -36.68126682484417,
            ],
            [
                1153711.8085420919,
                68301.85312050593,
                -484.37135605585314,
                -293840.4246560678,
            ],
            [
                -136.40758208875687,
                -155.29857297464375,
                0.0032336810662396383,
                -519.3554944086192,
            ],
        ];
        let wf = [
            [
                8.00871863310512,
                1.6344950512078482,
                1.055835966753336,
                0.9996120660208407,
            ],
            [
                1.6344950512078482,
                6.152237938075136,
                5.354808696325917,
                5.385012895865328,
            ],
            [
                1.055835966753336,
                5.354808696325917,
                5.978825786111306,
                4.9653177047186565,
            ],
            [
                0.9996120660208407,
                5.385012895865328,
                4.9653177047186565,
                4.936685444886543,
            ],
        ];
        let dense = lyapunov::<f64, 4, 10>(&lf, &wf).unwrap();
        let xm = max_abs(&dense);
        for size in [0.0, 1e2 * xm, 1e4 * xm] {
            let smith = lyapunov_smith(&lf, &wf, 64, size).unwrap();
            let d = max_abs_diff(&dense, &smith);
            assert!(d < 1e-14 * xm.max(size), "size {size:e}: {d:e}");
        }
    }

    #[test]
    fn stein_residual_vanishes() {
        let l = [[0.5, 0.2, 0.0], [0.1, -0.3, 0.4], [0.0, 0.2, 0.8]];
        let w = [[2.0, 0.1, 0.0], [0.1, 1.0, 0.3], [0.0, 0.3, 4.0]];
        let x = stein::<f64, 3, 6>(&l, &w).unwrap();
        let ltxl = mul(&tmul(&l, &x), &l);
        let mut r = x;
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] -= ltxl[i][j] + w[i][j];
            }
        }
        assert!(max_abs(&r) < 1e-13, "{r:?}");
    }

    #[test]
    fn the_mobius_smith_stein_solve_matches_the_dense_one() {
        // a sampled closed loop: eigenvalues near 1 (e^{λ dt}, λ from −0.05
        // to −2000 at dt = 1e-3) in a non-normal basis
        let lam = [-0.05, -1.0, -30.0, -2000.0];
        let mut l = [[0.0; 4]; 4];
        for i in 0..4 {
            l[i][i] = (lam[i] * 1e-3f64).exp();
            for j in i + 1..4 {
                l[i][j] = 0.3 / (1.0 + (i + j) as f64);
            }
        }
        let w = [
            [2.0, 0.1, 0.0, 0.2],
            [0.1, 1.0, 0.3, 0.0],
            [0.0, 0.3, 4.0, 0.1],
            [0.2, 0.0, 0.1, 3.0],
        ];
        let dense = stein::<f64, 4, 10>(&l, &w).unwrap();
        let smith = stein_mobius(&l, &w, 64).unwrap();
        let d = max_abs_diff(&dense, &smith);
        assert!(
            d < 1e-11 * max_abs(&dense),
            "{d:e} of {:e}",
            max_abs(&dense)
        );
        // an eigenvalue outside the unit disk: refused
        let mut unstable = l;
        unstable[0][0] = 1.01;
        assert!(stein_mobius(&unstable, &w, 64).is_none());
    }

    #[test]
    fn definiteness() {
        assert!(is_positive(&[[1.0, 0.0], [0.0, 0.0]], false));
        assert!(!is_positive(&[[1.0, 0.0], [0.0, 0.0]], true));
        assert!(!is_positive(&[[1.0, 2.0], [2.0, 1.0]], false));
        assert!(!is_positive(&[[1.0, 0.5], [0.0, 1.0]], false));
        assert!(is_positive(&[[2.0, 1.0], [1.0, 2.0]], true));
    }
    /// The sum of |entries| that state i's scaling moves in the balanced
    /// Hamiltonian (A off its diagonal, G and Q: `balance_with`'s measure).
    fn hamiltonian_sum<const K: usize>(
        a: &Mat<f64, K, K>,
        g: &Mat<f64, K, K>,
        q: &Mat<f64, K, K>,
        d: &[f64; K],
    ) -> f64 {
        let mut sum = 0.0;
        for i in 0..K {
            for j in 0..K {
                if i != j {
                    sum += (a[i][j] * d[j] / d[i]).abs();
                }
                sum += (g[i][j] / (d[i] * d[j])).abs() + (q[i][j] * d[i] * d[j]).abs();
            }
        }
        sum
    }

    fn random_hamiltonian<const K: usize>(
        mut u: impl FnMut() -> f64,
    ) -> (Mat<f64, K, K>, Mat<f64, K, K>, Mat<f64, K, K>) {
        // entries over 1e±6, a third of them zero, G and Q symmetric
        let mut e = || {
            let v = u();
            if v < -0.33 {
                0.0
            } else {
                v.signum() * 10f64.powf(12.0 * u().abs() - 6.0)
            }
        };
        let a: Mat<f64, K, K> = core::array::from_fn(|_| core::array::from_fn(|_| e()));
        let (mut g, mut q) = ([[0.0; K]; K], [[0.0; K]; K]);
        for i in 0..K {
            for j in i..K {
                g[i][j] = e().abs();
                q[i][j] = e().abs();
                g[j][i] = g[i][j];
                q[j][i] = q[i][j];
            }
        }
        (a, g, q)
    }

    #[test]
    fn the_hamiltonian_balancing_without_g_and_q_is_the_balancing_of_a() {
        let mut u = uniform(xorshift(0x2545_f491_4f6c_dd1d), -1.0, 2.0);
        for _ in 0..300 {
            let (a, _, _) = random_hamiltonian::<6>(&mut u);
            let zero = [[0.0; 6]; 6];
            assert_eq!(
                balance_hamiltonian(&a, &zero, &zero, &[1.0; 6]),
                balance(&a)
            );
        }
    }

    #[test]
    fn the_hamiltonian_balancing_lowers_its_sum_to_a_local_minimum() {
        let mut u = uniform(xorshift(0x9e37_79b9_7f4a_7c15), -1.0, 2.0);
        let limit = f64::TOL.balance_limit;
        for case in 0..300 {
            let (a, g, q) = random_hamiltonian::<7>(&mut u);
            // from the identity and from a random earlier D
            let start: [f64; 7] = if case % 2 == 0 {
                [1.0; 7]
            } else {
                core::array::from_fn(|_| 2f64.powi((u() * 20.0) as i32))
            };
            let d = balance_hamiltonian(&a, &g, &q, &start);
            for v in d {
                assert!(v > 0.0 && v <= limit && v >= 1.0 / limit, "{d:?}");
                assert_eq!(v, 2f64.powi(v.log2() as i32), "{d:?} not powers of two");
            }
            let (before, after) = (
                hamiltonian_sum(&a, &g, &q, &start),
                hamiltonian_sum(&a, &g, &q, &d),
            );
            assert!(
                after <= before * (1.0 + 1e-12),
                "case {case}: {before:e} → {after:e}"
            );
            // no single doubling or halving of one state lowers the sum by
            // 5 % of what that state's entries contribute (the iteration's
            // acceptance), unless a bound stops it
            for i in 0..7 {
                // state i's share of the sum with d_i in place of D's
                let share = |di: f64| {
                    let mut dd = d;
                    dd[i] = di;
                    let mut sum = (g[i][i] / (di * di)).abs() + (q[i][i] * di * di).abs();
                    for j in 0..7 {
                        if j != i {
                            sum += (a[i][j] * dd[j] / di).abs() + (a[j][i] * di / dd[j]).abs();
                            sum += 2.0 * (g[i][j] / (di * dd[j])).abs();
                            sum += 2.0 * (q[i][j] * di * dd[j]).abs();
                        }
                    }
                    sum
                };
                let off = share(d[i]);
                for f in [2.0, 0.5] {
                    let di = d[i] * f;
                    if di > limit || di < 1.0 / limit {
                        continue;
                    }
                    assert!(
                        share(di) >= 0.95 * off * (1.0 - 1e-12),
                        "case {case}, state {i}: ×{f} lowers {off:e} to {:e}",
                        share(di)
                    );
                }
            }
        }
    }
}

#[cfg(all(test, feature = "flops"))]
mod flop_tests {
    use super::*;

    #[test]
    fn an_lu_factorization_counts_two_thirds_k_cubed() {
        let mut a = identity::<f64, 30>();
        for (i, r) in a.iter_mut().enumerate() {
            for (j, v) in r.iter_mut().enumerate() {
                *v += 1.0 / (1.0 + i as f64 + 2.0 * j as f64);
            }
        }
        let before = flops();
        let _ = Lu::new(a).unwrap();
        let n = flops() - before;
        // Σ_m m(1 + 2m) for m < 30, plus one reciprocal per column
        let want: u64 = (0..30u64).map(|m| m * (1 + 2 * m)).sum::<u64>() + 30;
        assert_eq!(n, want);
    }
}
