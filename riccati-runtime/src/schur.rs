//! The real Schur form L = V T Vᵀ (T upper quasi-triangular, V orthogonal)
//! and the Stein equation X − LᵀXL = W solved through it (Bartels–Stewart:
//! Y = VᵀXV solves Y − TᵀYT = VᵀWV block by block, then X = V Y Vᵀ).
//!
//! The Schur form is the Hessenberg reduction by Householder reflections
//! followed by Francis' double-shift QR iteration with deflation, as in
//! EISPACK's `orthes` and `hqr2` (in the layout of JAMA's
//! `EigenvalueDecomposition`, without its eigenvector back-substitution),
//! with a cap on the iterations: past it the solve reports `None` and the
//! caller takes another method. Its cost does not depend on how close the
//! spectrum is to the unit circle, where Smith doubling needs more steps
//! the closer it is.

use crate::linalg::{all_finite, congruence, count, transpose, Mat};
use crate::real::Real;

/// Most QR iterations per eigenvalue (on average over the matrix) before
/// the Schur form is given up: EISPACK's `hqr` allows 30 for one
/// eigenvalue. About 1.4 are typical on the arms; a companion matrix with
/// double roots needed 30 to 60 (an independent audit against SciPy).
pub(crate) const QR_ITERATIONS_PER_EIGENVALUE: usize = 30;

/// The real Schur form of `a`: (T, Vᵀ) with a = V T Vᵀ (the Schur vectors
/// are kept as the rows of Vᵀ, so that the rotations and reflections
/// update contiguous rows). `None` when the QR iteration does not converge
/// within its cap or meets a non-finite value.
pub(crate) fn schur<T: Real, const K: usize>(
    a: &Mat<T, K, K>,
) -> Option<(Mat<T, K, K>, Mat<T, K, K>)> {
    let (mut h, mut vt) = hessenberg(a);
    francis(&mut h, &mut vt)?;
    // the bulge chase leaves rounding below the subdiagonal
    zero_below_subdiagonal(&mut h);
    (all_finite(&h) && all_finite(&vt)).then_some((h, vt))
}

/// Zeroes the entries of `h` below its subdiagonal.
fn zero_below_subdiagonal<T: Real, const K: usize>(h: &mut Mat<T, K, K>) {
    for (i, row) in h.iter_mut().enumerate() {
        for x in row.iter_mut().take(i.saturating_sub(1)) {
            *x = T::ZERO;
        }
    }
}

/// Householder reduction to upper Hessenberg form: (H, Vᵀ) with
/// a = V H Vᵀ.
fn hessenberg<T: Real, const K: usize>(a: &Mat<T, K, K>) -> (Mat<T, K, K>, Mat<T, K, K>) {
    let mut h = *a;
    let mut vt = [[T::ZERO; K]; K];
    let mut ort = [T::ZERO; K];
    for m in 1..K.saturating_sub(1) {
        let mut scale = T::ZERO;
        for row in h.iter().skip(m) {
            scale += row[m - 1].abs();
        }
        if scale == T::ZERO {
            continue;
        }
        // the reflector (I − u uᵀ/hh) zeroes column m − 1 below row m
        let mut hh = T::ZERO;
        for i in (m..K).rev() {
            ort[i] = h[i][m - 1] / scale;
            hh += ort[i] * ort[i];
        }
        let mut g = hh.sqrt();
        if ort[m] > T::ZERO {
            g = -g;
        }
        hh -= ort[m] * g;
        ort[m] -= g;
        // H ← (I − u uᵀ/hh) H (I − u uᵀ/hh); uᵀH row-wise
        let mut f = [T::ZERO; K];
        for i in m..K {
            let oi = ort[i];
            for j in m..K {
                f[j] += oi * h[i][j];
            }
        }
        for i in m..K {
            let oi = ort[i] / hh;
            for j in m..K {
                h[i][j] -= f[j] * oi;
            }
        }
        for row in h.iter_mut() {
            let mut f = T::ZERO;
            for j in m..K {
                f += ort[j] * row[j];
            }
            f /= hh;
            for j in m..K {
                row[j] -= f * ort[j];
            }
        }
        ort[m] *= scale;
        h[m][m - 1] = scale * g;
        count(4 * (K - m) * (K + K - m) + 3 * (K - m));
    }
    // Vᵀ: the product of the reflectors, transposed
    for (i, row) in vt.iter_mut().enumerate() {
        row[i] = T::ONE;
    }
    for m in (1..K.saturating_sub(1)).rev() {
        if h[m][m - 1] == T::ZERO || ort[m] == T::ZERO {
            continue;
        }
        for i in m + 1..K {
            ort[i] = h[i][m - 1];
        }
        for row in vt.iter_mut().skip(m) {
            let mut g = T::ZERO;
            for i in m..K {
                g += ort[i] * row[i];
            }
            // double division avoids possible underflow
            g = (g / ort[m]) / h[m][m - 1];
            for i in m..K {
                row[i] += g * ort[i];
            }
        }
        count(4 * (K - m) * (K - m));
    }
    // the Householder vectors were kept below the subdiagonal
    zero_below_subdiagonal(&mut h);
    (h, vt)
}

/// Francis' double-shift QR on the Hessenberg `h`, its transformations
/// accumulated into the Schur vectors (the rows of `vt`), until `h` is
/// quasi-triangular (1 × 1 blocks for real eigenvalues, 2 × 2 for complex
/// pairs; real pairs are split). `None` past the iteration cap.
fn francis<T: Real, const K: usize>(h: &mut Mat<T, K, K>, vt: &mut Mat<T, K, K>) -> Option<()> {
    if K == 0 {
        return Some(());
    }
    let eps = T::EPSILON;
    let mut norm = T::ZERO;
    for (i, row) in h.iter().enumerate() {
        for x in row.iter().skip(i.saturating_sub(1)) {
            norm += x.abs();
        }
    }
    if !norm.is_finite() {
        return None;
    }
    let mut budget = QR_ITERATIONS_PER_EIGENVALUE * K;
    let mut exshift = T::ZERO;
    let mut n = K as isize - 1;
    let mut iter = 0;
    while n >= 0 {
        let nu = n as usize;
        // a negligible subdiagonal entry splits the matrix at l
        let mut l = nu;
        while l > 0 {
            let mut s = h[l - 1][l - 1].abs() + h[l][l].abs();
            if s == T::ZERO {
                s = norm;
            }
            if h[l][l - 1].abs() <= eps * s {
                break;
            }
            l -= 1;
        }
        if l > 0 && l + 1 >= nu {
            // the negligible entry that splits off what converged
            h[l][l - 1] = T::ZERO;
        }
        if l == nu {
            // one eigenvalue converged
            h[nu][nu] += exshift;
            n -= 1;
            iter = 0;
        } else if l + 1 == nu {
            // a 2 × 2 block converged: split it when its eigenvalues are real
            split_pair(h, vt, nu, exshift);
            n -= 2;
            iter = 0;
        } else {
            if budget == 0 {
                return None;
            }
            budget -= 1;
            double_step(h, vt, (l, nu), &mut exshift, iter);
            iter += 1;
        }
    }
    Some(())
}

/// The converged 2 × 2 block at rows n − 1, n: the shift added back, then
/// put in standard form by one rotation ([`standardize`]: upper triangular
/// when its eigenvalues are real, equal diagonal entries when complex),
/// applied to the rest of H and to the Schur vectors.
fn split_pair<T: Real, const K: usize>(
    h: &mut Mat<T, K, K>,
    vt: &mut Mat<T, K, K>,
    n: usize,
    exshift: T,
) {
    h[n][n] += exshift;
    h[n - 1][n - 1] += exshift;
    let block = [h[n - 1][n - 1], h[n - 1][n], h[n][n - 1], h[n][n]];
    let ([a, b, c, d], cs, sn) = standardize(block);
    h[n - 1][n - 1] = a;
    h[n - 1][n] = b;
    h[n][n - 1] = c;
    h[n][n] = d;
    // the rotation G = [[cs, −sn], [sn, cs]]: rows n − 1, n ← Gᵀ rows to
    // the right of the block, columns n − 1, n ← columns G above it, V ← V G
    for j in n + 1..K {
        let (x, y) = (h[n - 1][j], h[n][j]);
        h[n - 1][j] = cs * x + sn * y;
        h[n][j] = cs * y - sn * x;
    }
    for row in h.iter_mut().take(n - 1) {
        let (x, y) = (row[n - 1], row[n]);
        row[n - 1] = cs * x + sn * y;
        row[n] = cs * y - sn * x;
    }
    let (head, tail) = vt.split_at_mut(n);
    if let (Some(x), Some(y)) = (head.last_mut(), tail.first_mut()) {
        for (x, y) in x.iter_mut().zip(y.iter_mut()) {
            let (u, w) = (*x, *y);
            *x = cs * u + sn * w;
            *y = cs * w - sn * u;
        }
    }
    count(6 * (K - n) + 6 * n + 6 * K + 60);
}

/// The Schur factorization of a real 2 × 2 block [a, b; c, d] in standard
/// form, as LAPACK's `dlanv2` computes it (without its rescaling of
/// extreme entries): the block [aa, bb; cc, dd] and (cs, sn) with
/// [a, b; c, d] = G [aa, bb; cc, dd] Gᵀ, G = [cs, −sn; sn, cs], where
/// cc = 0 for real eigenvalues and aa = dd, bb·cc < 0 for a complex pair.
/// The decision between the two compares the discriminant scaled by the
/// block's entries, so it does not underflow with them.
fn standardize<T: Real>([mut a, mut b, mut c, mut d]: [T; 4]) -> ([T; 4], T, T) {
    let half = T::of(0.5);
    let sign = |x: T| if x < T::ZERO { -T::ONE } else { T::ONE };
    if c == T::ZERO {
        return ([a, b, c, d], T::ONE, T::ZERO);
    }
    if b == T::ZERO {
        // swap rows and columns
        return ([d, -c, T::ZERO, a], T::ZERO, T::ONE);
    }
    if a - d == T::ZERO && sign(b) != sign(c) {
        return ([a, b, c, d], T::ONE, T::ZERO);
    }
    let temp = a - d;
    let mut p = half * temp;
    let bcmax = b.abs().max(c.abs());
    let bcmis = b.abs().min(c.abs()) * sign(b) * sign(c);
    let scale = p.abs().max(bcmax);
    let mut z = (p / scale) * p + (bcmax / scale) * bcmis;
    let (mut cs, mut sn);
    if z >= T::of(4.0) * T::EPSILON * scale {
        // real eigenvalues
        z = p + (scale.sqrt() * z.sqrt()).copysign(p);
        a = d + z;
        d -= (bcmax / z) * bcmis;
        let tau = (c * c + z * z).sqrt();
        cs = z / tau;
        sn = c / tau;
        b -= c;
        c = T::ZERO;
    } else {
        // complex eigenvalues, or real ones (almost) equal: make the
        // diagonal entries equal
        let sigma = b + c;
        let tau = (sigma * sigma + temp * temp).sqrt();
        cs = (half * (T::ONE + sigma.abs() / tau)).sqrt();
        sn = -(p / (tau * cs)) * sign(sigma);
        // [aa bb; cc dd] = [a b; c d] [cs −sn; sn cs]
        let aa = a * cs + b * sn;
        let bb = -a * sn + b * cs;
        let cc = c * cs + d * sn;
        let dd = -c * sn + d * cs;
        // [a b; c d] = [cs sn; −sn cs] [aa bb; cc dd]
        a = aa * cs + cc * sn;
        b = bb * cs + dd * sn;
        c = -aa * sn + cc * cs;
        d = -bb * sn + dd * cs;
        let mid = half * (a + d);
        a = mid;
        d = mid;
        if c != T::ZERO {
            if b != T::ZERO {
                if sign(b) == sign(c) {
                    // real eigenvalues after all: upper triangular
                    let sab = b.abs().sqrt();
                    let sac = c.abs().sqrt();
                    p = (sab * sac).copysign(c);
                    let tau = T::ONE / (b + c).abs().sqrt();
                    a = mid + p;
                    d = mid - p;
                    b -= c;
                    c = T::ZERO;
                    let cs1 = sab * tau;
                    let sn1 = sac * tau;
                    let t = cs * cs1 - sn * sn1;
                    sn = cs * sn1 + sn * cs1;
                    cs = t;
                }
            } else {
                b = -c;
                c = T::ZERO;
                let t = cs;
                cs = -sn;
                sn = t;
            }
        }
    }
    ([a, b, c, d], cs, sn)
}

/// The shifts of one double step on rows l..=n: (x, y, w) of the trailing
/// 2 × 2 block (x, y its diagonal, w the product of its off-diagonal
/// entries), or EISPACK's exceptional shifts at iterations 10 and 30 of
/// one window, which also move the diagonal by a shift kept in `exshift`.
fn shifts<T: Real, const K: usize>(
    h: &mut Mat<T, K, K>,
    n: usize,
    exshift: &mut T,
    iter: usize,
) -> (T, T, T) {
    let mut x = h[n][n];
    let mut y = h[n - 1][n - 1];
    let mut w = h[n][n - 1] * h[n - 1][n];
    if iter == 10 {
        count(n + 8);
        *exshift += x;
        for (i, row) in h.iter_mut().enumerate().take(n + 1) {
            row[i] -= x;
        }
        let s = h[n][n - 1].abs() + h[n - 1][n.saturating_sub(2)].abs();
        x = T::of(0.75) * s;
        y = x;
        w = T::of(-0.4375) * s * s;
    }
    if iter == 30 {
        let mut s = (y - x) * T::of(0.5);
        s = s * s + w;
        if s > T::ZERO {
            s = s.sqrt();
            if y < x {
                s = -s;
            }
            s = x - w / ((y - x) * T::of(0.5) + s);
            count(n + 12);
            for (i, row) in h.iter_mut().enumerate().take(n + 1) {
                row[i] -= s;
            }
            *exshift += s;
            x = T::of(0.964);
            y = x;
            w = x;
        }
    }
    (x, y, w)
}

/// Where the double step starts: the last m ≥ l below two consecutive
/// small subdiagonal entries, and the first column (p, q, r) of the
/// shifted product there, normalized.
fn step_start<T: Real, const K: usize>(
    h: &Mat<T, K, K>,
    l: usize,
    n: usize,
    (x, y, w): (T, T, T),
) -> (usize, T, T, T) {
    let eps = T::EPSILON;
    let mut m = n - 2;
    let (mut p, mut q, mut r);
    loop {
        let z = h[m][m];
        let rr = x - z;
        let ss = y - z;
        p = (rr * ss - w) / h[m + 1][m] + h[m][m + 1];
        q = h[m + 1][m + 1] - z - rr - ss;
        r = h[m + 2][m + 1];
        let s = p.abs() + q.abs() + r.abs();
        p /= s;
        q /= s;
        r /= s;
        if m == l {
            break;
        }
        if h[m][m - 1].abs() * (q.abs() + r.abs())
            < eps * (p.abs() * (h[m - 1][m - 1].abs() + z.abs() + h[m + 1][m + 1].abs()))
        {
            break;
        }
        m -= 1;
    }
    (m, p, q, r)
}

/// One double-shift QR step on rows and columns l..=n of `h` (its shifts
/// from [`shifts`], its start from [`step_start`]).
fn double_step<T: Real, const K: usize>(
    h: &mut Mat<T, K, K>,
    vt: &mut Mat<T, K, K>,
    (l, n): (usize, usize),
    exshift: &mut T,
    iter: usize,
) {
    let shift = shifts(h, n, exshift, iter);
    let (m, mut p, mut q, mut r) = step_start(h, l, n, shift);
    for i in m + 2..=n {
        h[i][i - 2] = T::ZERO;
        if i > m + 2 {
            h[i][i - 3] = T::ZERO;
        }
    }
    let mut flops = 20 * (n - m + 1);
    for k in m..n {
        let notlast = k != n - 1;
        let mut xk = T::ONE;
        if k != m {
            p = h[k][k - 1];
            q = h[k + 1][k - 1];
            r = if notlast { h[k + 2][k - 1] } else { T::ZERO };
            xk = p.abs() + q.abs() + r.abs();
            if xk == T::ZERO {
                continue;
            }
            p /= xk;
            q /= xk;
            r /= xk;
        }
        let mut s = (p * p + q * q + r * r).sqrt();
        if p < T::ZERO {
            s = -s;
        }
        if s == T::ZERO {
            continue;
        }
        if k != m {
            h[k][k - 1] = -s * xk;
        } else if l != m {
            h[k][k - 1] = -h[k][k - 1];
        }
        p += s;
        let (xr, yr, zr) = (p / s, q / s, r / s);
        let (qr, rr) = (q / p, r / p);
        // rows k..k+2 from the left
        if notlast {
            for j in k..K {
                let pp = h[k][j] + qr * h[k + 1][j] + rr * h[k + 2][j];
                h[k + 2][j] -= pp * zr;
                h[k][j] -= pp * xr;
                h[k + 1][j] -= pp * yr;
            }
        } else {
            for j in k..K {
                let pp = h[k][j] + qr * h[k + 1][j];
                h[k][j] -= pp * xr;
                h[k + 1][j] -= pp * yr;
            }
        }
        // columns k..k+2 from the right
        let top = n.min(k + 3);
        for row in h.iter_mut().take(top + 1) {
            let mut pp = xr * row[k] + yr * row[k + 1];
            if notlast {
                pp += zr * row[k + 2];
                row[k + 2] -= pp * rr;
            }
            row[k] -= pp;
            row[k + 1] -= pp * qr;
        }
        // the same reflection on columns k..k+2 of V: rows of vt
        reflect_rows(vt, k, notlast, (xr, yr, zr), (qr, rr));
        flops += 10 * (K - k) + 10 * (top + 1) + 10 * K + 20;
    }
    count(flops);
}

/// Rows k, k + 1 (and k + 2 unless `last`) of `vt` through the reflection
/// of [`double_step`]: p = x v_k + y v_(k+1) + z v_(k+2), v_k −= p,
/// v_(k+1) −= p q, v_(k+2) −= p r.
fn reflect_rows<T: Real, const K: usize>(
    vt: &mut Mat<T, K, K>,
    k: usize,
    notlast: bool,
    (x, y, z): (T, T, T),
    (q, r): (T, T),
) {
    let (head, tail) = vt.split_at_mut(k + 1);
    let Some(a) = head.last_mut() else {
        return;
    };
    let (mid, rest) = tail.split_at_mut(1.min(tail.len()));
    let Some(b) = mid.first_mut() else {
        return;
    };
    match (notlast, rest.first_mut()) {
        (true, Some(c)) => {
            for ((va, vb), vc) in a.iter_mut().zip(b.iter_mut()).zip(c.iter_mut()) {
                let p = x * *va + y * *vb + z * *vc;
                *vc -= p * r;
                *va -= p;
                *vb -= p * q;
            }
        }
        _ => {
            for (va, vb) in a.iter_mut().zip(b.iter_mut()) {
                let p = x * *va + y * *vb;
                *va -= p;
                *vb -= p * q;
            }
        }
    }
}

/// The diagonal blocks of a quasi-triangular `t`: (start, size) in order.
fn blocks<T: Real, const K: usize>(t: &Mat<T, K, K>) -> ([(usize, usize); K], usize) {
    let mut out = [(0, 0); K];
    let mut nb = 0;
    let mut i = 0;
    while i < K {
        let size = if i + 1 < K && t[i + 1][i] != T::ZERO {
            2
        } else {
            1
        };
        out[nb] = (i, size);
        nb += 1;
        i += size;
    }
    (out, nb)
}

/// Which equation a diagonal block pair solves.
#[derive(Clone, Copy, PartialEq)]
enum Equation {
    /// y − Tᵢᵢᵀ y Tⱼⱼ = rhs
    Stein,
    /// Tᵢᵢᵀ y + y Tⱼⱼ = rhs
    Lyapunov,
}

/// Solves the ≤ 4 unknowns y (row-major si × sj) of the block pair's
/// equation; `None` when singular (λᵢλⱼ = 1, or λᵢ + λⱼ = 0).
fn small_solve<T: Real>(
    (tii, tjj): (&[[T; 2]; 2], &[[T; 2]; 2]),
    (si, sj): (usize, usize),
    rhs: &[[T; 2]; 2],
    eq: Equation,
) -> Option<[[T; 2]; 2]> {
    if si == 1 && sj == 1 {
        count(3);
        let (d, scale) = match eq {
            Equation::Stein => (T::ONE - tii[0][0] * tjj[0][0], T::ONE),
            Equation::Lyapunov => (tii[0][0] + tjj[0][0], tii[0][0].abs() + tjj[0][0].abs()),
        };
        // (a NaN is refused too)
        if d.is_nan() || d.abs() <= T::EPSILON * T::of(1e-3) * scale {
            return None;
        }
        let mut out = [[T::ZERO; 2]; 2];
        out[0][0] = rhs[0][0] / d;
        return Some(out);
    }
    match (si, sj) {
        (1, _) => small_system::<T, 1, 2, 2>((tii, tjj), rhs, eq),
        (_, 1) => small_system::<T, 2, 1, 2>((tii, tjj), rhs, eq),
        _ => small_system::<T, 2, 2, 4>((tii, tjj), rhs, eq),
    }
}

/// [`small_solve`]'s Gaussian elimination for an SI × SJ block pair (N =
/// SI·SJ unknowns, 2 or 4), sized at compile time so that its loops unroll:
/// the same operations in the same order as one loop over a run-time n,
/// 2.9 % fewer instructions a `discrete` tick on the Panda and 3.3 % a
/// `sdre` one (callgrind).
#[inline(always)]
fn small_system<T: Real, const SI: usize, const SJ: usize, const N: usize>(
    (tii, tjj): (&[[T; 2]; 2], &[[T; 2]; 2]),
    rhs: &[[T; 2]; 2],
    eq: Equation,
) -> Option<[[T; 2]; 2]> {
    let (si, sj, n) = (SI, SJ, N);
    let mut a = [[T::ZERO; N]; N];
    let mut b = [T::ZERO; N];
    for ai in 0..si {
        for bj in 0..sj {
            let e = ai * sj + bj;
            b[e] = rhs[ai][bj];
            for c in 0..si {
                for d in 0..sj {
                    let u = c * sj + d;
                    a[e][u] = match eq {
                        Equation::Stein => {
                            let delta = if c == ai && d == bj { T::ONE } else { T::ZERO };
                            delta - tii[c][ai] * tjj[d][bj]
                        }
                        Equation::Lyapunov => {
                            let left = if d == bj { tii[c][ai] } else { T::ZERO };
                            let right = if c == ai { tjj[d][bj] } else { T::ZERO };
                            left + right
                        }
                    };
                }
            }
        }
    }
    count(2 * n * n + 2 * n * n * n);
    // Gaussian elimination with partial pivoting on the n × n system
    let scale = a.iter().flatten().fold(T::ZERO, |m, x| m.max(x.abs()));
    for c in 0..n {
        let mut piv = c;
        for r in c + 1..n {
            if a[r][c].abs() > a[piv][c].abs() {
                piv = r;
            }
        }
        let pivot = a[piv][c].abs();
        // the floor of `Lu::new`: highly non-normal blocks have small but
        // meaningful pivots (an independent audit found 16 ε refusing one)
        if pivot.is_nan() || pivot <= scale * T::EPSILON * T::of(4e-3) {
            return None;
        }
        a.swap(c, piv);
        b.swap(c, piv);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            for k in c..n {
                let v = a[c][k];
                a[r][k] -= f * v;
            }
            let v = b[c];
            b[r] -= f * v;
        }
    }
    let mut y = [T::ZERO; N];
    for r in (0..n).rev() {
        let mut s = b[r];
        for k in r + 1..n {
            s -= a[r][k] * y[k];
        }
        y[r] = s / a[r][r];
    }
    let mut out = [[T::ZERO; 2]; 2];
    for ai in 0..si {
        for bj in 0..sj {
            out[ai][bj] = y[ai * sj + bj];
        }
    }
    Some(out)
}

/// `g[k][b] += Σ_{l < j0} y[k][l] t[l][j0 + b]` for rows k in `rows`;
/// returns the flops.
fn partial_products<T: Real, const K: usize>(
    y: &Mat<T, K, K>,
    t: &Mat<T, K, K>,
    g: &mut [[T; 2]; K],
    (from, to): (usize, usize),
    (j0, sj): (usize, usize),
) -> usize {
    for k in from..to {
        for l in 0..j0 {
            let ykl = y[k][l];
            if ykl != T::ZERO {
                for b in 0..sj {
                    g[k][b] += ykl * t[l][j0 + b];
                }
            }
        }
    }
    2 * (to - from) * j0 * sj
}

/// Y − TᵀYT = C for a quasi-triangular T and symmetric C, the symmetric
/// Y by blocks, column after column: with G = YT, whose block (k, j) is
/// Σ_{l ≤ j} Y_kl T_lj, block (i, j) reads
/// Y_ij − T_iiᵀ Y_ij T_jj = C_ij + T_iiᵀ P_i + Σ_{k < i} T_kiᵀ G_kj with
/// P_k = Σ_{l < j} Y_kl T_lj, all known when the blocks above it in its
/// column and the columns before are.
fn quasi_triangular_stein<T: Real, const K: usize>(
    t: &Mat<T, K, K>,
    c: &Mat<T, K, K>,
) -> Option<Mat<T, K, K>> {
    let (bl, nb) = blocks(t);
    let mut y = [[T::ZERO; K]; K];
    let mut flops = 0;
    for &(j0, sj) in bl.iter().take(nb) {
        // G[k][..sj] starts as P_k = Σ_{l < j0} Y[k][l] T[l][j0..j0+sj]:
        // for the rows above the column's diagonal block now, for the
        // block's own rows once the blocks above it (their Y_lk = Y_kl)
        // are known
        let mut g = [[T::ZERO; 2]; K];
        flops += partial_products(&y, t, &mut g, (0, j0), (j0, sj));
        for &(i0, si) in bl.iter().take(nb) {
            if i0 > j0 {
                break;
            }
            if i0 == j0 {
                flops += partial_products(&y, t, &mut g, (j0, j0 + sj), (j0, sj));
            }
            // the right-hand side: C_ij + Σ_{k < i0} T[k][i]ᵀ G[k] + T_iiᵀ P_i
            let mut rhs = [[T::ZERO; 2]; 2];
            for a in 0..si {
                for b in 0..sj {
                    let mut s = c[i0 + a][j0 + b];
                    for k in 0..i0 + si {
                        s += t[k][i0 + a] * g[k][b];
                    }
                    rhs[a][b] = s;
                }
            }
            flops += 2 * si * sj * (i0 + si);
            let (tii, tjj) = (diagonal_block(t, i0, si), diagonal_block(t, j0, sj));
            let yij = small_solve((&tii, &tjj), (si, sj), &rhs, Equation::Stein)?;
            store_block(&mut y, (i0, si), (j0, sj), &yij);
            // G of these rows now holds Y_ij T_jj too (rows i0..i0+si of
            // the finished G_kj that later blocks of this column read)
            for a in 0..si {
                for b in 0..sj {
                    let mut s = T::ZERO;
                    for d in 0..sj {
                        s += yij[a][d] * tjj[d][b];
                    }
                    g[i0 + a][b] += s;
                }
            }
            flops += 2 * si * sj * sj;
        }
    }
    count(flops);
    Some(y)
}

/// Block (i, j) of the symmetric Y and its mirror (i, j) ↔ (j, i); a
/// diagonal 2 × 2 block, solved as four unknowns, is symmetrized by the
/// mean of its two off-diagonal entries.
fn store_block<T: Real, const K: usize>(
    y: &mut Mat<T, K, K>,
    (i0, si): (usize, usize),
    (j0, sj): (usize, usize),
    yij: &[[T; 2]; 2],
) {
    let mut block = *yij;
    if i0 == j0 && si == 2 {
        let m = T::of(0.5) * (block[0][1] + block[1][0]);
        block[0][1] = m;
        block[1][0] = m;
    }
    for a in 0..si {
        for b in 0..sj {
            y[i0 + a][j0 + b] = block[a][b];
            y[j0 + b][i0 + a] = block[a][b];
        }
    }
}

/// The diagonal block of `t` at (i0, i0), of size `size` ≤ 2.
fn diagonal_block<T: Real, const K: usize>(
    t: &Mat<T, K, K>,
    i0: usize,
    size: usize,
) -> [[T; 2]; 2] {
    let mut out = [[T::ZERO; 2]; 2];
    for a in 0..size {
        for b in 0..size {
            out[a][b] = t[i0 + a][i0 + b];
        }
    }
    out
}

/// TᵀY + YT = −C for a quasi-triangular T and symmetric C, the symmetric Y
/// by blocks, column after column: block (i, j) reads
/// T_iiᵀ Y_ij + Y_ij T_jj = −C_ij − Σ_{k < i} T_kiᵀ Y_kj − Σ_{l < j} Y_il T_lj,
/// all known when the blocks above it in its column and the columns
/// before are (Y_il = Y_liᵀ below the diagonal).
fn quasi_triangular_lyapunov<T: Real, const K: usize>(
    t: &Mat<T, K, K>,
    c: &Mat<T, K, K>,
) -> Option<Mat<T, K, K>> {
    let (bl, nb) = blocks(t);
    let mut y = [[T::ZERO; K]; K];
    let mut flops = 0;
    for &(j0, sj) in bl.iter().take(nb) {
        for &(i0, si) in bl.iter().take(nb) {
            if i0 > j0 {
                break;
            }
            let mut rhs = [[T::ZERO; 2]; 2];
            for a in 0..si {
                for b in 0..sj {
                    let mut s = -c[i0 + a][j0 + b];
                    for k in 0..i0 {
                        s -= t[k][i0 + a] * y[k][j0 + b];
                    }
                    for l in 0..j0 {
                        s -= y[i0 + a][l] * t[l][j0 + b];
                    }
                    rhs[a][b] = s;
                }
            }
            flops += 2 * si * sj * (i0 + j0) + si * sj;
            let (tii, tjj) = (diagonal_block(t, i0, si), diagonal_block(t, j0, sj));
            let yij = small_solve((&tii, &tjj), (si, sj), &rhs, Equation::Lyapunov)?;
            store_block(&mut y, (i0, si), (j0, sj), &yij);
        }
    }
    count(flops);
    Some(y)
}

/// Lᵀ X + X L = −W through the real Schur form of L, as
/// [`stein_schur`]. `None` as there (λᵢ + λⱼ = 0 for the singular blocks).
pub(crate) fn lyapunov_schur<T: Real, const K: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
) -> Option<Mat<T, K, K>> {
    through_schur(l, w, quasi_triangular_lyapunov)
}

/// Either equation through the Schur form L̃ = V T Vᵀ of the balanced L̃:
/// `solve` takes T and C = Vᵀ W̃ V to Y, and X̃ = V Y Vᵀ.
fn through_schur<T: Real, const K: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
    solve: fn(&Mat<T, K, K>, &Mat<T, K, K>) -> Option<Mat<T, K, K>>,
) -> Option<Mat<T, K, K>> {
    let (lb, wb, d) = balanced(l, w);
    let (t, vt) = schur(&lb)?;
    let c = congruence(&transpose(&vt), &wb);
    let y = solve(&t, &c)?;
    unbalanced(congruence(&vt, &y), &d)
}

/// L balanced for the Schur form: D⁻¹LD with D from
/// [`crate::linalg::balance`] (powers of two, so exact), and DWD. Both
/// equations keep their form: X̃ = DXD solves them in D⁻¹LD and DWD
/// (Lᵀ → D Lᵀ D⁻¹). Without it, an L scaled by a diagonal similarity over
/// eight decades lost up to 1e-2 of relative accuracy (an independent
/// audit against SciPy); with it, 1.6e-14.
fn balanced<T: Real, const K: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
) -> (Mat<T, K, K>, Mat<T, K, K>, [T; K]) {
    let d = crate::linalg::balance(l);
    let mut lb = *l;
    let mut wb = *w;
    for i in 0..K {
        for j in 0..K {
            lb[i][j] = l[i][j] * d[j] / d[i];
            wb[i][j] = w[i][j] * d[i] * d[j];
        }
    }
    count(5 * K * K);
    (lb, wb, d)
}

/// X = D⁻¹ X̃ D⁻¹, symmetrized; `None` unless finite.
fn unbalanced<T: Real, const K: usize>(mut x: Mat<T, K, K>, d: &[T; K]) -> Option<Mat<T, K, K>> {
    for i in 0..K {
        for j in 0..K {
            x[i][j] /= d[i] * d[j];
        }
    }
    count(2 * K * K);
    crate::linalg::symmetrize(&mut x);
    all_finite(&x).then_some(x)
}

/// X − Lᵀ X L = W through the real Schur form of L (module docs). `None`
/// when the QR iteration does not converge within its cap, a diagonal
/// block equation is singular (λᵢλⱼ = 1), or a value is not finite.
pub(crate) fn stein_schur<T: Real, const K: usize>(
    l: &Mat<T, K, K>,
    w: &Mat<T, K, K>,
) -> Option<Mat<T, K, K>> {
    through_schur(l, w, quasi_triangular_stein)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{max_abs, mul, stein, tmul};

    /// A deterministic pseudo-random matrix with entries in (−1, 1).
    fn random<const K: usize>(seed: u64) -> Mat<f64, K, K> {
        let mut x = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut m = [[0.0; K]; K];
        for v in m.iter_mut().flatten() {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            *v = (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
        }
        m
    }

    fn check_schur<const K: usize>(a: &Mat<f64, K, K>) {
        let (t, vt) = schur(a).expect("converges");
        let v = crate::linalg::transpose(&vt);
        // a = V T Vᵀ, V orthogonal, T quasi-triangular
        let back = mul(&mul(&v, &t), &crate::linalg::transpose(&v));
        let vtv = tmul(&v, &v);
        for i in 0..K {
            for j in 0..K {
                assert!((back[i][j] - a[i][j]).abs() < 1e-12 * (1.0 + max_abs(a)));
                let id = if i == j { 1.0 } else { 0.0 };
                assert!((vtv[i][j] - id).abs() < 1e-13);
                if i > j + 1 {
                    assert_eq!(t[i][j], 0.0);
                }
            }
        }
        // no two consecutive subdiagonal entries
        for i in 1..K.saturating_sub(1) {
            assert!(t[i][i - 1] == 0.0 || t[i + 1][i] == 0.0);
        }
    }

    #[test]
    fn schur_forms_are_similar_orthogonal_and_quasi_triangular() {
        for seed in 0..20 {
            check_schur::<4>(&random::<4>(seed));
            check_schur::<8>(&random::<8>(seed));
            check_schur::<14>(&random::<14>(seed));
        }
        // already triangular, diagonal, zero
        let mut tri = random::<6>(3);
        for i in 0..6 {
            for j in 0..i {
                tri[i][j] = 0.0;
            }
        }
        check_schur::<6>(&tri);
        check_schur::<5>(&[[0.0; 5]; 5]);
    }

    fn check_stein<const K: usize, const P: usize>(seed: u64, radius: f64) {
        // L = radius · A / ρ-bound, so its spectrum is inside the unit disk
        let a = random::<K>(seed);
        let bound = crate::linalg::norm1(&a).max(1e-300);
        let mut l = a;
        for v in l.iter_mut().flatten() {
            *v *= radius / bound;
        }
        let mut w = tmul(&random::<K>(seed + 99), &random::<K>(seed + 99));
        for (i, row) in w.iter_mut().enumerate() {
            row[i] += 1.0;
        }
        let dense = stein::<f64, K, P>(&l, &w).unwrap();
        let schur = stein_schur(&l, &w).unwrap();
        let mut d = 0.0f64;
        for i in 0..K {
            for j in 0..K {
                d = d.max((dense[i][j] - schur[i][j]).abs());
            }
        }
        assert!(
            d < 1e-10 * max_abs(&dense),
            "K = {K}, seed {seed}: {d:e} of {:e}",
            max_abs(&dense)
        );
    }

    #[test]
    fn the_schur_stein_solve_matches_the_dense_one() {
        for seed in 0..10 {
            check_stein::<4, 10>(seed, 0.9);
            check_stein::<8, 36>(seed, 0.99);
            check_stein::<14, 105>(seed, 0.999);
        }
    }

    fn check_lyapunov<const K: usize, const P: usize>(seed: u64) {
        // L = A − (‖A‖₁ + 0.1) I is Hurwitz
        let mut l = random::<K>(seed);
        let shift = crate::linalg::norm1(&l) + 0.1;
        for (i, row) in l.iter_mut().enumerate() {
            row[i] -= shift;
        }
        let mut w = tmul(&random::<K>(seed + 7), &random::<K>(seed + 7));
        for (i, row) in w.iter_mut().enumerate() {
            row[i] += 1.0;
        }
        let dense = crate::linalg::lyapunov::<f64, K, P>(&l, &w).unwrap();
        let schur = lyapunov_schur(&l, &w).unwrap();
        let mut d = 0.0f64;
        for i in 0..K {
            for j in 0..K {
                d = d.max((dense[i][j] - schur[i][j]).abs());
            }
        }
        assert!(d < 1e-11 * max_abs(&dense), "K = {K}, seed {seed}: {d:e}");
    }

    #[test]
    fn the_schur_lyapunov_solve_matches_the_dense_one() {
        for seed in 0..10 {
            check_lyapunov::<4, 10>(seed);
            check_lyapunov::<8, 36>(seed);
            check_lyapunov::<14, 105>(seed);
        }
        // not stable (an eigenvalue pair λ, −λ): refused, not solved
        let l = [[1.0, 0.0], [0.0, -1.0]];
        assert!(lyapunov_schur(&l, &[[1.0, 0.0], [0.0, 1.0]]).is_none());
    }

    /// max |a − b| / max |b|
    fn rel<const K: usize>(a: &Mat<f64, K, K>, b: &Mat<f64, K, K>) -> f64 {
        let mut d = 0.0f64;
        for i in 0..K {
            for j in 0..K {
                d = d.max((a[i][j] - b[i][j]).abs());
            }
        }
        d / max_abs(b)
    }

    /// Cases an independent audit against SciPy found (each failed before
    /// the fix named).
    #[test]
    fn the_audit_cases_are_solved() {
        let eye2 = [[1.0, 0.0], [0.0, 1.0]];
        // a complex pair at 1e-170: the pair test underflowed and split it
        // (standard form by the scaled discriminant); X = 5e169 I
        let tiny = [[-1e-170, 1e-170], [-1e-170, -1e-170]];
        let x = lyapunov_schur(&tiny, &eye2).unwrap();
        assert!(rel(&x, &[[5e169, 0.0], [0.0, 5e169]]) < 1e-14, "{x:?}");
        // a complex pair with unequal diagonal entries (standard form; the
        // diagonal block's off-diagonal entries averaged)
        let pair = [[-20648.66, 11641.51], [-36624.77, 20648.56]];
        // the exact solution, by Gaussian elimination of the three packed
        // equations in rational arithmetic (Python's fractions); the dense
        // packed solve in f64 is 4.4e-6 off here
        let exact = [
            [3491798.926989743, -1968639.4981122345],
            [-1968639.4981122345, 1109904.8264464233],
        ];
        let xs = lyapunov_schur(&pair, &eye2).unwrap();
        assert!(rel(&xs, &exact) < 1e-9, "{xs:?} {:e}", rel(&xs, &exact));
        // the companion matrix of (x² − 0.5)²: 30 to 60 QR iterations per
        // eigenvalue (the cap was 10)
        let companion = [
            [0.0, 0.0, 0.0, -0.25],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 1.0],
            [0.0, 0.0, 1.0, 0.0],
        ];
        let mut w4 = [[0.0; 4]; 4];
        for (i, row) in w4.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        let dense = stein::<f64, 4, 10>(&companion, &w4).unwrap();
        assert!(rel(&stein_schur(&companion, &w4).unwrap(), &dense) < 1e-9);
        // a highly non-normal block: small but meaningful pivots (the
        // floor was 16 ε)
        let skewed = [
            [
                0.012121418713203,
                1.4872244315845248e-08,
                -11.97364231327755,
            ],
            [
                -7.125381039452549e-07,
                0.005736999502594821,
                23170.564972905864,
            ],
            [
                -1.1590244305117139e-10,
                -3.4958146352398265e-05,
                -9.607256466846782e-11,
            ],
        ];
        let mut w3 = [[0.0; 3]; 3];
        for (i, row) in w3.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        // exact solutions of both equations (rational arithmetic, as above)
        let packed = |v: [f64; 6]| [[v[0], v[1], v[2]], [v[1], v[3], v[4]], [v[2], v[4], v[5]]];
        let stein_exact = packed([
            1.0001469504057783,
            6.4006292883606375e-06,
            -0.1919430653583751,
            2.9078517744384755,
            213.5576043058181,
            1561153298.2502234,
        ]);
        let lyapunov_exact = packed([
            -41.24929831203358,
            -0.021600127158411773,
            -9.275586501335987,
            -87.15360287961467,
            -0.005054356616812377,
            -57766162404.184425,
        ]);
        let xs = stein_schur(&skewed, &w3).unwrap();
        assert!(
            rel(&xs, &stein_exact) < 1e-9,
            "{:e}",
            rel(&xs, &stein_exact)
        );
        let xl = lyapunov_schur(&skewed, &w3).unwrap();
        assert!(
            rel(&xl, &lyapunov_exact) < 1e-9,
            "{:e}",
            rel(&xl, &lyapunov_exact)
        );
        // scaled by a diagonal similarity over eight decades (balanced first)
        let m = random::<8>(5);
        let mut l = m;
        for i in 0..8 {
            for j in 0..8 {
                let di = 10f64.powi(i as i32 - 4);
                let dj = 10f64.powi(j as i32 - 4);
                l[i][j] = 0.1 * m[i][j] * di / dj;
            }
        }
        let mut w8 = [[0.0; 8]; 8];
        for (i, row) in w8.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        let dense = stein::<f64, 8, 36>(&l, &w8).unwrap();
        let x = stein_schur(&l, &w8).unwrap();
        assert!(rel(&x, &dense) < 1e-9, "{:e}", rel(&x, &dense));
    }

    #[test]
    fn a_sampled_closed_loop_is_solved_like_the_dense_solve() {
        // eigenvalues near 1 in a non-normal basis, as a tracker tick's
        let lam = [-0.05, -1.0, -30.0, -2000.0];
        let mut l = [[0.0; 4]; 4];
        for i in 0..4 {
            l[i][i] = (lam[i] * 1e-3f64).exp();
            for j in i + 1..4 {
                l[i][j] = 0.3 / (1.0 + (i + j) as f64);
            }
        }
        // rotate it so that the Schur form has work to do
        let q = crate::linalg::transpose(&schur(&random::<4>(7)).unwrap().1);
        let l = mul(&mul(&crate::linalg::transpose(&q), &l), &q);
        let w = [
            [2.0, 0.1, 0.0, 0.2],
            [0.1, 1.0, 0.3, 0.0],
            [0.0, 0.3, 4.0, 0.1],
            [0.2, 0.0, 0.1, 3.0],
        ];
        let dense = stein::<f64, 4, 10>(&l, &w).unwrap();
        let schur = stein_schur(&l, &w).unwrap();
        let res = |x: &Mat<f64, 4, 4>| {
            let ltxl = mul(&tmul(&l, x), &l);
            let mut r = 0.0f64;
            for i in 0..4 {
                for j in 0..4 {
                    r = r.max((x[i][j] - ltxl[i][j] - w[i][j]).abs());
                }
            }
            r
        };
        let mut d = 0.0f64;
        for i in 0..4 {
            for j in 0..4 {
                d = d.max((dense[i][j] - schur[i][j]).abs());
            }
        }
        // X is large (5e9: the slow pole and the non-normal basis), so
        // both solves are held by their residuals, at rounding level, and
        // agree to what the equation's conditioning allows
        assert!(
            res(&schur) < 1e-14 * max_abs(&schur) && d < 1e-7 * max_abs(&dense),
            "{d:e} of {:e}; residuals dense {:e}, schur {:e}",
            max_abs(&dense),
            res(&dense),
            res(&schur)
        );
    }
}
