//! The benchmark behind `cargo xtask bench`: per model and function, ns/call
//! of (a) the generated Rust, (b) a dense nalgebra implementation of the same
//! equations with statically sized matrices (M⁻¹ by Cholesky, M, C, G from
//! the generated model functions), (c) CasADi's generated C (SX, cse) called
//! through FFI. Harness ([`time_set`]): 0.2 s warm-up of each variant, then
//! 31 interleaved rounds of ≈ 5 ms batches; medians per call, and ratios as
//! medians of the per-round ratios; inputs pass through `black_box`.
//!
//! Prints one JSON object per line: `{"model", "function", "ours_ns",
//! "nalgebra_ns", "casadi_ns", "ours_over_casadi", "ours_over_nalgebra"}`,
//! and for the arms with a URDF, when Pinocchio was found, `{"model",
//! "pinocchio_function", "ours_ns", "pinocchio_ns", "ours_over_pinocchio",
//! "max_rel_diff"}` (d): Pinocchio's algorithms (`pin` module) on the same
//! state; xtask turns them into the report.

// With no prepared models (a fresh clone) the benchmark code is unused.
#![allow(unused, missing_docs)]

use std::hint::black_box;
use std::time::{Duration, Instant};

use nalgebra::{SMatrix, SVector};

include!(concat!(env!("OUT_DIR"), "/models.rs"));

mod pin;

/// Collected result lines.
#[derive(Default)]
pub struct Report {
    lines: Vec<String>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    v[v.len() / 2]
}

impl Report {
    /// One result line from interleaved samples: `[ours, nalgebra?, casadi]`
    /// per round. Ratios are medians of the per-round ratios, so a change of
    /// machine load during the run affects both sides of a ratio alike.
    fn push(&mut self, model: &str, function: &str, rounds: &[Vec<f64>], has_nalgebra: bool) {
        let col = |k: usize| rounds.iter().map(|r| r[k]).collect::<Vec<f64>>();
        let last = rounds[0].len() - 1;
        let ours = median(col(0));
        let cas = median(col(last));
        let r_cas = median(rounds.iter().map(|r| r[0] / r[last]).collect());
        let (nal, r_nal) = if has_nalgebra {
            (
                format!("{:.3}", median(col(1))),
                format!(
                    "{:.4}",
                    median(rounds.iter().map(|r| r[0] / r[1]).collect())
                ),
            )
        } else {
            ("null".to_string(), "null".to_string())
        };
        self.lines.push(format!(
            "{{\"model\": \"{model}\", \"function\": \"{function}\", \"ours_ns\": {ours:.3}, \"nalgebra_ns\": {nal}, \"casadi_ns\": {cas:.3}, \"ours_over_casadi\": {r_cas:.4}, \"ours_over_nalgebra\": {r_nal}}}"
        ));
    }
}

impl Report {
    /// The line of `riccati_jacobian_s_times` against the dense Jacobian
    /// CasADi would otherwise form: `[ours, nalgebra, CasADi's jacobian,
    /// CasADi's jtimes]` per round.
    fn push_times(&mut self, model: &str, rounds: &[Vec<f64>]) {
        let col = |k: usize| rounds.iter().map(|r| r[k]).collect::<Vec<f64>>();
        let (ours, jac) = (median(col(0)), median(col(2)));
        let ratio = median(rounds.iter().map(|r| r[0] / r[2]).collect());
        self.lines.push(format!(
            "{{\"model\": \"{model}\", \"times_function\": \"riccati_jacobian_s_times\", \"ours_ns\": {ours:.3}, \"casadi_jacobian_ns\": {jac:.3}, \"ours_over_casadi_jacobian\": {ratio:.4}}}"
        ));
    }

    /// One result line of our C rendering: `[our C, CasADi's C]` per round
    /// (both compiled by the same `cc` with the same flags), and the largest
    /// relative difference between our C's result and the Rust module's.
    fn push_c(&mut self, model: &str, function: &str, rounds: &[Vec<f64>], diff: f64) {
        let col = |k: usize| rounds.iter().map(|r| r[k]).collect::<Vec<f64>>();
        let (ours, cas) = (median(col(0)), median(col(1)));
        let ratio = median(rounds.iter().map(|r| r[0] / r[1]).collect());
        self.lines.push(format!(
            "{{\"model\": \"{model}\", \"c_function\": \"{function}\", \"ours_c_ns\": {ours:.3}, \"casadi_ns\": {cas:.3}, \"ours_c_over_casadi\": {ratio:.4}, \"c_vs_rust_rel_diff\": {diff:.2e}}}"
        ));
    }

    /// One result line against Pinocchio: `[ours, pinocchio]` per round at
    /// varying states, then `[ours, pinocchio]` at one fixed state, and the
    /// largest relative difference of the two results.
    fn push_pinocchio(&mut self, model: &str, function: &str, rounds: &[Vec<f64>], diff: f64) {
        let col = |k: usize| rounds.iter().map(|r| r[k]).collect::<Vec<f64>>();
        let (ours, pin) = (median(col(0)), median(col(1)));
        let ratio = median(rounds.iter().map(|r| r[0] / r[1]).collect());
        let fixed = median(rounds.iter().map(|r| r[2] / r[3]).collect());
        self.lines.push(format!(
            "{{\"model\": \"{model}\", \"pinocchio_function\": \"{function}\", \"ours_ns\": {ours:.3}, \"pinocchio_ns\": {pin:.3}, \"ours_over_pinocchio\": {ratio:.4}, \"fixed_state_ratio\": {fixed:.4}, \"max_rel_diff\": {diff:.2e}}}"
        ));
    }
}

/// Interleaved timing of variants of one computation: each is warmed up for
/// 0.2 s, then 31 rounds each time a ≈ 5 ms batch of every variant (the
/// order rotating from round to round). Returns ns per call, per round and variant.
pub fn time_set(fs: &mut [&mut dyn FnMut()]) -> Vec<Vec<f64>> {
    let batches: Vec<u64> = fs
        .iter_mut()
        .map(|f| {
            let warm = Instant::now();
            let mut calls = 0u64;
            while warm.elapsed() < Duration::from_millis(200) {
                f();
                calls += 1;
            }
            let per = warm.elapsed().as_secs_f64() / calls as f64;
            ((5e-3 / per) as u64).max(1)
        })
        .collect();
    let k = fs.len();
    (0..31)
        .map(|round| {
            let mut row = vec![0.0; k];
            for j in 0..k {
                let v = (round + j) % k;
                let t = Instant::now();
                for _ in 0..batches[v] {
                    (fs[v])();
                }
                row[v] = t.elapsed().as_secs_f64() * 1e9 / batches[v] as f64;
            }
            row
        })
        .collect()
}

/// A careful user's dense implementation of eqs. 7, 21, 33 and 6.
pub mod dense {
    use nalgebra::{SMatrix, SVector};

    /// A, B of eq. 7 from M, C (M⁻¹ by Cholesky).
    pub fn state_matrices<const N: usize, const S: usize>(
        m: &SMatrix<f64, N, N>,
        c: &SMatrix<f64, N, N>,
    ) -> (SMatrix<f64, S, S>, SMatrix<f64, S, N>) {
        let chol = m.cholesky().expect("M positive definite");
        let minv = chol.inverse();
        let mut a = SMatrix::<f64, S, S>::zeros();
        let mut b = SMatrix::<f64, S, N>::zeros();
        a.fixed_view_mut::<N, N>(0, N).fill_with_identity();
        a.fixed_view_mut::<N, N>(N, N).copy_from(&(-(minv * c)));
        b.fixed_view_mut::<N, N>(N, 0).copy_from(&minv);
        (a, b)
    }

    /// Ṡ = −(Q − S B R⁻¹ Bᵀ S + S A + Aᵀ S), diagonal Q and R.
    pub fn riccati_rhs<const N: usize, const S: usize>(
        a: &SMatrix<f64, S, S>,
        b: &SMatrix<f64, S, N>,
        q: &SVector<f64, S>,
        r: &SVector<f64, N>,
        s: &SMatrix<f64, S, S>,
    ) -> SMatrix<f64, S, S> {
        let rinv = SMatrix::<f64, N, N>::from_diagonal(&r.map(|v| 1.0 / v));
        let sb = s * b;
        let f = SMatrix::<f64, S, S>::from_diagonal(q) - sb * rinv * sb.transpose()
            + s * a
            + a.transpose() * s;
        -f
    }

    /// (∂Ṡ/∂s)·δs = −(ΔS F + Fᵀ ΔS), F = A − B R⁻¹ Bᵀ S, diagonal R (the
    /// full symmetric matrices; the caller packs).
    pub fn riccati_times<const N: usize, const S: usize>(
        a: &SMatrix<f64, S, S>,
        b: &SMatrix<f64, S, N>,
        r: &SVector<f64, N>,
        s: &SMatrix<f64, S, S>,
        ds: &SMatrix<f64, S, S>,
    ) -> SMatrix<f64, S, S> {
        let rinv = SMatrix::<f64, N, N>::from_diagonal(&r.map(|v| 1.0 / v));
        let f = a - b * (rinv * (b.transpose() * s));
        let w = ds * f;
        -(w + w.transpose())
    }

    /// u = G − R⁻¹ Bᵀ S (x − x_ref).
    pub fn control<const N: usize, const S: usize>(
        b: &SMatrix<f64, S, N>,
        g: &SVector<f64, N>,
        r: &SVector<f64, N>,
        s: &SMatrix<f64, S, S>,
        e: &SVector<f64, S>,
    ) -> SVector<f64, N> {
        g - (b.transpose() * (s * e)).component_div(r)
    }

    /// q̈ = M⁻¹(u − G − C q̇) (Cholesky solve).
    pub fn acceleration<const N: usize>(
        m: &SMatrix<f64, N, N>,
        c: &SMatrix<f64, N, N>,
        g: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        u: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        m.cholesky()
            .expect("M positive definite")
            .solve(&(u - g - c * dq))
    }
}

/// Benchmarks one prepared model: `bench_model!(module, casadi_module,
/// c_module, DOF, jacobians)`, one method per group of functions.
#[macro_export]
macro_rules! bench_model {
    (@jac true, $body:block) => {
        $body
    };
    (@jac false, $body:block) => {};
    (@items true, $($i:item)*) => {
        $($i)*
    };
    (@items false, $($i:item)*) => {};
    ($m:ident, $c:ident, $cc:ident, $dof:literal, $jac:tt) => {
        impl $m::Params {
            fn diag_q(&self) -> SVector<f64, { $dof * 2 }> {
                SVector::from_column_slice(&self.q_weight)
            }
            fn diag_r(&self) -> SVector<f64, $dof> {
                SVector::from_column_slice(&self.r_weight)
            }
            /// M and C as nalgebra matrices, each generated function once
            /// (an earlier version called them inside `from_fn`, once per
            /// entry, which inflated the dense baseline unevenly).
            fn dense_inputs(&self, x: &[f64; 2 * $dof]) -> (SMatrix<f64, $dof, $dof>, SMatrix<f64, $dof, $dof>) {
                let q: [f64; $dof] = x[..$dof].try_into().unwrap();
                let dq: [f64; $dof] = x[$dof..].try_into().unwrap();
                let mm = $m::mass_matrix(self, &q);
                let cc = $m::coriolis_matrix(self, &q, &dq);
                (SMatrix::from_fn(|i, j| mm[i][j]), SMatrix::from_fn(|i, j| cc[i][j]))
            }
        }
        impl $m::Params {
            /// Runs this model's benchmark.
            pub fn bench(report: &mut Report) {
                let fx = Fixture::new($m::Params::default(), $m::pack);
                Self::bench_rhs(report, &fx);
                Self::bench_control_dynamics(report, &fx);
                $crate::bench_model!(@jac $jac, { Self::bench_jacobians(report, &fx); });
                #[cfg(pinocchio)]
                Self::bench_pinocchio(report, &fx);
            }
            /// `riccati_rhs` against nalgebra and CasADi, and our C rendering against CasADi's.
            fn bench_rhs(report: &mut Report, fx: &Fixture<Self, { $dof }, { 2 * $dof }, { $m::RICCATI }>) {
                const N: usize = $dof;
                const S: usize = 2 * $dof;
                use $m as g;
                let Fixture { p, x, s, s_mat, .. } = *fx;
                let name = stringify!($m);
                let mut out = vec![0.0; S * S * S * S];
                let params = $c::PARAMS;
                // riccati_rhs
                let mut ours = || {
                    black_box(g::riccati_rhs(black_box(&p), black_box(&x), black_box(&s)));
                };
                let mut nal = || {
                    let p = black_box(&p);
                    let x = black_box(&x);
                    let (m, c) = p.dense_inputs(x);
                    let (a, b) = dense::state_matrices::<N, S>(&m, &c);
                    black_box(dense::riccati_rhs::<N, S>(
                        &a,
                        &b,
                        &p.diag_q(),
                        &p.diag_r(),
                        black_box(&s_mat),
                    ));
                };
                let mut cas = || {
                    let args = [
                        params.as_ptr(),
                        black_box(&x).as_ptr(),
                        black_box(&s).as_ptr(),
                    ];
                    // SAFETY: CasADi's generated function reads its three dense inputs and
                    // writes at most RICCATI entries into `out`, which is larger.
                    unsafe { $c::riccati_rhs(args.as_ptr(), out.as_mut_ptr()) };
                    black_box(&out);
                };
                let rounds = time_set(&mut [&mut ours, &mut nal, &mut cas]);
                report.push(name, "riccati_rhs", &rounds, true);
                // our C rendering of riccati_rhs, against CasADi's C
                if let Some(c_params) = $cc::params() {
                    let mut c_out = vec![0.0; S * (S + 1) / 2];
                    // SAFETY: the C function reads the parameter struct, STATE
                    // and RICCATI doubles and writes RICCATI doubles.
                    unsafe { $cc::riccati_rhs(c_params, x.as_ptr(), s.as_ptr(), c_out.as_mut_ptr()) };
                    let rust = g::riccati_rhs(&p, &x, &s);
                    let scale = rust.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
                    let diff = rust
                        .iter()
                        .zip(&c_out)
                        .map(|(a, b)| (a - b).abs() / scale)
                        .fold(0.0f64, f64::max);
                    let mut ours_c = || {
                        // SAFETY: as above.
                        unsafe {
                            $cc::riccati_rhs(
                                c_params,
                                black_box(&x).as_ptr(),
                                black_box(&s).as_ptr(),
                                c_out.as_mut_ptr(),
                            )
                        };
                        black_box(&c_out);
                    };
                    let rounds = time_set(&mut [&mut ours_c, &mut cas]);
                    report.push_c(name, "riccati_rhs", &rounds, diff);
                }
            }
            /// `control` and `dynamics` against nalgebra and CasADi.
            fn bench_control_dynamics(report: &mut Report, fx: &Fixture<Self, { $dof }, { 2 * $dof }, { $m::RICCATI }>) {
                const N: usize = $dof;
                const S: usize = 2 * $dof;
                use $m as g;
                let Fixture { p, x, x_ref, u, s, s_mat, .. } = *fx;
                let name = stringify!($m);
                let mut out = vec![0.0; S * S * S * S];
                let params = $c::PARAMS;
                // control
                let mut ours = || {
                    black_box(g::control(
                        black_box(&p),
                        black_box(&x),
                        black_box(&x_ref),
                        black_box(&s),
                    ));
                };
                let mut nal = || {
                    let p = black_box(&p);
                    let x = black_box(&x);
                    let q: [f64; N] = x[..N].try_into().unwrap();
                    let (m, c) = p.dense_inputs(x);
                    let (_, b) = dense::state_matrices::<N, S>(&m, &c);
                    let gv = SVector::<f64, N>::from_column_slice(&g::gravity(p, &q));
                    let e = SVector::<f64, S>::from_fn(|i, _| x[i] - x_ref[i]);
                    black_box(dense::control::<N, S>(
                        &b,
                        &gv,
                        &p.diag_r(),
                        black_box(&s_mat),
                        &e,
                    ));
                };
                let mut cas = || {
                    let args = [
                        params.as_ptr(),
                        black_box(&x).as_ptr(),
                        black_box(&x_ref).as_ptr(),
                        black_box(&s).as_ptr(),
                    ];
                    // SAFETY: as above; four dense inputs, DOF outputs.
                    unsafe { $c::control(args.as_ptr(), out.as_mut_ptr()) };
                    black_box(&out);
                };
                let rounds = time_set(&mut [&mut ours, &mut nal, &mut cas]);
                report.push(name, "control", &rounds, true);
                // dynamics
                let mut ours = || {
                    black_box(g::dynamics(black_box(&p), black_box(&x), black_box(&u)));
                };
                let mut nal = || {
                    let p = black_box(&p);
                    let x = black_box(&x);
                    let q: [f64; N] = x[..N].try_into().unwrap();
                    let (m, c) = p.dense_inputs(x);
                    let gv = SVector::<f64, N>::from_column_slice(&g::gravity(p, &q));
                    let dq = SVector::<f64, N>::from_column_slice(&x[N..]);
                    let uu = SVector::<f64, N>::from_column_slice(black_box(&u));
                    black_box(dense::acceleration::<N>(&m, &c, &gv, &dq, &uu));
                };
                let mut cas = || {
                    let args = [
                        params.as_ptr(),
                        black_box(&x).as_ptr(),
                        black_box(&u).as_ptr(),
                    ];
                    // SAFETY: as above; three dense inputs, STATE outputs.
                    unsafe { $c::dynamics(args.as_ptr(), out.as_mut_ptr()) };
                    black_box(&out);
                };
                let rounds = time_set(&mut [&mut ours, &mut nal, &mut cas]);
                report.push(name, "dynamics", &rounds, true);
            }
            /// The generated functions against Pinocchio's algorithms.
            #[cfg(pinocchio)]
            fn bench_pinocchio(report: &mut Report, fx: &Fixture<Self, { $dof }, { 2 * $dof }, { $m::RICCATI }>) {
                const N: usize = $dof;
                const S: usize = 2 * $dof;
                use $m as g;
                let Fixture { p, x, u, s, .. } = *fx;
                let name = stringify!($m);
                let q_arr: [f64; N] = x[..N].try_into().unwrap();
                let dq_arr: [f64; N] = x[N..].try_into().unwrap();
                if let Some(arm) = $c::PINOCCHIO.and_then($crate::pin::Arm::load) {
                    assert_eq!(arm.nv, N, "{name}: Pinocchio's model has {} joints", arm.nv);
                    let flat = |m: &[[f64; N]]| m.iter().flatten().copied().collect::<Vec<f64>>();
                    let states = $crate::states::<S>();
                    let split = |x: &[f64; S]| -> ([f64; N], [f64; N]) {
                        (x[..N].try_into().unwrap(), x[N..].try_into().unwrap())
                    };
                    $crate::against_pinocchio(report, name, "mass_matrix / crba",
                        (&x, &flat(&g::mass_matrix(&p, &q_arr))), &states,
                        |x| { black_box(g::mass_matrix(black_box(&p), &split(x).0)); },
                        |x, out| arm.crba(x, out));
                    $crate::against_pinocchio(report, name, "coriolis_matrix / computeCoriolisMatrix",
                        (&x, &flat(&g::coriolis_matrix(&p, &q_arr, &dq_arr))), &states,
                        |x| { let (q, dq) = split(x); black_box(g::coriolis_matrix(black_box(&p), &q, &dq)); },
                        |x, out| arm.coriolis(x, out));
                    $crate::against_pinocchio(report, name, "gravity / computeGeneralizedGravity",
                        (&x, &g::gravity(&p, &q_arr)), &states,
                        |x| { black_box(g::gravity(black_box(&p), &split(x).0)); },
                        |x, out| arm.gravity(x, out));
                    $crate::against_pinocchio(report, name, "dynamics / aba",
                        (&x, &g::dynamics(&p, &x, &u)[N..]), &states,
                        |x| { black_box(g::dynamics(black_box(&p), x, black_box(&u))); },
                        |x, out| arm.aba(x, black_box(&u), out));
                    $crate::against_pinocchio(report, name, "dynamics / aba (WORLD convention)",
                        (&x, &g::dynamics(&p, &x, &u)[N..]), &states,
                        |x| { black_box(g::dynamics(black_box(&p), x, black_box(&u))); },
                        |x, out| arm.aba_world(x, black_box(&u), out));
                    // Ṡ against the Eigen fixed-size RHS on crba and computeCoriolisMatrix
                    let (qd, rd) = (p.diag_q(), p.diag_r());
                    let mut probe = vec![0.0; S * (S + 1) / 2];
                    if arm.riccati_rhs(&x, &s, qd.as_slice(), rd.as_slice(), &mut probe) {
                        $crate::against_pinocchio(report, name, "riccati_rhs / Eigen on crba + computeCoriolisMatrix",
                        (&x, &g::riccati_rhs(&p, &x, &s)), &states,
                            |x| { black_box(g::riccati_rhs(black_box(&p), x, black_box(&s))); },
                            |x, out| { arm.riccati_rhs(x, black_box(&s), qd.as_slice(), rd.as_slice(), out); });
                    }
                }
            }
        }
        $crate::bench_model!(@items $jac,
            impl $m::Params {
            /// `riccati_jacobian_s` and `riccati_jacobian_s_times` against CasADi (and nalgebra for the product).
            fn bench_jacobians(report: &mut Report, fx: &Fixture<Self, { $dof }, { 2 * $dof }, { $m::RICCATI }>) {
                const N: usize = $dof;
                const S: usize = 2 * $dof;
                use $m as g;
                let Fixture { p, x, s, s_mat, .. } = *fx;
                let name = stringify!($m);
                let mut out = vec![0.0; S * S * S * S];
                let params = $c::PARAMS;
                // riccati_jacobian_s (when the module has it)
                let mut ours = || {
                    black_box(g::riccati_jacobian_s(
                        black_box(&p),
                        black_box(&x),
                        black_box(&s),
                    ));
                };
                let mut cas = || {
                    let args = [
                        params.as_ptr(),
                        black_box(&x).as_ptr(),
                        black_box(&s).as_ptr(),
                    ];
                    // SAFETY: as above; at most RICCATI² outputs.
                    unsafe { $c::riccati_jacobian_s(args.as_ptr(), out.as_mut_ptr()) };
                    black_box(&out);
                };
                let rounds = time_set(&mut [&mut ours, &mut cas]);
                report.push(name, "riccati_jacobian_s", &rounds, false);
                // riccati_jacobian_s_times against nalgebra, CasADi's
                // jacobian (the matrix a solver would otherwise form) and
                // CasADi's jtimes, along a fixed generic direction
                let ds: [f64; S * (S + 1) / 2] = core::array::from_fn(|k| 0.3 - 0.011 * k as f64);
                let ds_full = g::unpack(&ds);
                let ds_mat = SMatrix::<f64, S, S>::from_fn(|i, j| ds_full[i][j]);
                let mut ours = || {
                    black_box(g::riccati_jacobian_s_times(
                        black_box(&p),
                        black_box(&x),
                        black_box(&s),
                        black_box(&ds),
                    ));
                };
                let mut nal = || {
                    let p = black_box(&p);
                    let x = black_box(&x);
                    let (m, c) = p.dense_inputs(x);
                    let (a, b) = dense::state_matrices::<N, S>(&m, &c);
                    let j = dense::riccati_times::<N, S>(&a, &b, &p.diag_r(), black_box(&s_mat), black_box(&ds_mat));
                    black_box(g::pack(&core::array::from_fn(|i| core::array::from_fn(|k| j[(i, k)]))));
                };
                let mut cas_jac = || {
                    let args = [params.as_ptr(), black_box(&x).as_ptr(), black_box(&s).as_ptr()];
                    // SAFETY: as above; at most RICCATI² outputs.
                    unsafe { $c::riccati_jacobian_s(args.as_ptr(), out.as_mut_ptr()) };
                    black_box(&out);
                };
                let mut out_t = vec![0.0; S * S];
                // the two sides compute the same product before either is timed
                {
                    let args = [params.as_ptr(), x.as_ptr(), s.as_ptr(), ds.as_ptr()];
                    // SAFETY: as above.
                    unsafe { $c::riccati_jacobian_s_times(args.as_ptr(), out_t.as_mut_ptr()) };
                    let want = g::riccati_jacobian_s_times(&p, &x, &s, &ds);
                    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    let diff = want.iter().zip(&out_t).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                    assert!(diff <= 1e-9 * scale, "{name}: riccati_jacobian_s_times differs from CasADi's jtimes by {diff:e}");
                }
                let mut cas = || {
                    let args = [
                        params.as_ptr(),
                        black_box(&x).as_ptr(),
                        black_box(&s).as_ptr(),
                        black_box(&ds).as_ptr(),
                    ];
                    // SAFETY: as above; four dense inputs, RICCATI outputs.
                    unsafe { $c::riccati_jacobian_s_times(args.as_ptr(), out_t.as_mut_ptr()) };
                    black_box(&out_t);
                };
                let rounds = time_set(&mut [&mut ours, &mut nal, &mut cas_jac, &mut cas]);
                report.push(name, "riccati_jacobian_s_times", &rounds, true);
                report.push_times(name, &rounds);

            }
            }
        );
    };
}

/// The fixed inputs of one model's benchmark: the default parameters, a
/// generic state, reference and input, and a symmetric S (packed and as a
/// matrix).
#[derive(Clone, Copy)]
pub struct Fixture<P, const N: usize, const S: usize, const R: usize> {
    p: P,
    x: [f64; S],
    x_ref: [f64; S],
    u: [f64; N],
    s: [f64; R],
    s_mat: SMatrix<f64, S, S>,
}

impl<P, const N: usize, const S: usize, const R: usize> Fixture<P, N, S, R> {
    /// The fixture of a module with parameters `p` and its `pack`.
    pub fn new(p: P, pack: fn(&[[f64; S]; S]) -> [f64; R]) -> Self {
        let x: [f64; S] =
            core::array::from_fn(|i| 0.3 + 0.17 * i as f64 - 0.05 * (i * i) as f64 / S as f64);
        let x_ref: [f64; S] = core::array::from_fn(|i| 0.1 * i as f64);
        let u: [f64; N] = core::array::from_fn(|i| 1.0 - 0.2 * i as f64);
        let s_full: [[f64; S]; S] = core::array::from_fn(|i| {
            core::array::from_fn(|j| {
                if i == j {
                    2.0
                } else {
                    0.1 / (1.0 + (i + j) as f64)
                }
            })
        });
        Fixture {
            p,
            x,
            x_ref,
            u,
            s: pack(&s_full),
            s_mat: SMatrix::from_fn(|i, j| s_full[i][j]),
        }
    }
}

/// The varying inputs of the comparison with Pinocchio: 64 states, q in
/// [−π, π] and q̇ in [−1, 1] from a fixed sequence, cycled through call by
/// call (a control loop never calls twice at one state; at a fixed state
/// every data-dependent branch, of the trigonometric functions for one, is
/// perfectly predicted).
pub fn states<const S: usize>() -> Vec<[f64; S]> {
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..64)
        .map(|_| {
            let mut x = [0.0; S];
            for (i, v) in x.iter_mut().enumerate() {
                *v = next() * if i < S / 2 { std::f64::consts::PI } else { 1.0 };
            }
            x
        })
        .collect()
}

/// Times `ours` against `pin` (which writes its result into a buffer, as
/// a C++ user's call does) in interleaved rounds, at states cycled through
/// `states` and at the fixed state `x0`, and records them with the largest
/// relative difference between `ours_value` (at `x0`) and Pinocchio's
/// result. Both sides are called through `&mut dyn FnMut` (no inlining into
/// the timing loop) with their outputs consumed by `black_box`.
#[cfg(pinocchio)]
fn against_pinocchio<const S: usize>(
    report: &mut Report,
    model: &str,
    function: &str,
    (x0, ours_value): (&[f64; S], &[f64]),
    states: &[[f64; S]],
    mut ours: impl FnMut(&[f64; S]),
    mut pin: impl FnMut(&[f64; S], &mut [f64]),
) {
    let mut buf = vec![0.0; ours_value.len()];
    pin(x0, &mut buf);
    let diff = pin::max_rel_diff(ours_value, &buf);
    let mut pin_buf = buf.clone();
    let (mut k_ours, mut k_pin) = (0usize, 0usize);
    let pin = std::cell::RefCell::new(pin);
    let ours = std::cell::RefCell::new(&mut ours);
    let mut ours_varying = || {
        k_ours = (k_ours + 1) % states.len();
        (ours.borrow_mut())(black_box(&states[k_ours]));
    };
    let mut pin_varying = || {
        k_pin = (k_pin + 1) % states.len();
        (pin.borrow_mut())(black_box(&states[k_pin]), black_box(&mut buf));
        black_box(&buf);
    };
    let mut ours_fixed = || (ours.borrow_mut())(black_box(x0));
    let mut pin_fixed = || {
        (pin.borrow_mut())(black_box(x0), black_box(&mut pin_buf));
        black_box(&pin_buf);
    };
    report.push_pinocchio(
        model,
        function,
        &time_set(&mut [
            &mut ours_varying,
            &mut pin_varying,
            &mut ours_fixed,
            &mut pin_fixed,
        ]),
        diff,
    );
}

fn main() {
    let mut report = Report::default();
    for run in MODELS {
        run(&mut report);
    }
    for l in report.lines {
        println!("{l}");
    }
    if MODELS.is_empty() {
        eprintln!("no models prepared: run `cargo xtask bench`, which prepares target/bench first");
        std::process::exit(2);
    }
}
