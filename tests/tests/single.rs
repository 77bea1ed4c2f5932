//! The `scalar: f32` modules (no-std-check/src/single) against the `f64`
//! ones (generated/src) at sample states, function by function, each entry
//! within a bound derived from the equations themselves: the first-order
//! running error bound of evaluating the function's DAG in f32 (unit
//! roundoff 2⁻²⁴), inputs and constants rounded once, plus the same bound
//! in f64 for the reference's own rounding ([`Evaluator::error_bounds`]).
//! The bound grows with each entry's operation count and conditioning; it
//! is not a tolerance chosen to pass.
//!
//! The measured errors are the table of docs/verification.md's section
//! "Single precision" (`UPDATE_DOCS=1` rewrites it; otherwise the test
//! fails when the table is stale).

use std::path::Path;

use riccati_core::expr::Evaluator;
use riccati_core::system::{Role, System};

const U32: f64 = 1.0 / (1u64 << 24) as f64;
const U64: f64 = 1.0 / (1u64 << 53) as f64;

/// Per function: the worst |f32 − f64| over the bound, and the worst
/// |f32 − f64| relative to the largest |entry| of the function's output.
struct Row {
    arm: &'static str,
    function: &'static str,
    entries: usize,
    worst_ratio: f64,
    worst_rel: f64,
    bound_rel: f64,
}

/// Inputs of one sample, as f64.
struct Sample {
    x: Vec<f64>,
    v: Vec<f64>,
    u: Vec<f64>,
    x_ref: Vec<f64>,
    s: Vec<f64>,
    ds: Vec<f64>,
}

fn samples(n: usize, count: usize) -> Vec<Sample> {
    let mut rng = riccati_core::rng::Rng::new(0x05ee_df32);
    // the directions of riccati_jacobian_s_times from their own stream, so
    // the other inputs stay those drawn before it existed
    let mut rng_ds = riccati_core::rng::Rng::new(0x0d5d_5d5d);
    let ns = 2 * n;
    let nr = ns * (ns + 1) / 2;
    (0..count)
        .map(|_| {
            let mut r = |lo: f64, hi: f64, k: usize| -> Vec<f64> {
                (0..k).map(|_| rng.uniform(lo, hi)).collect()
            };
            let x = r(-1.5, 1.5, ns);
            let v = r(-2.0, 2.0, n);
            let u = r(-20.0, 20.0, n);
            let x_ref = r(-1.5, 1.5, ns);
            let mut s = r(-1.0, 1.0, nr);
            // a dominant diagonal, as a Riccati solution's is
            for i in 0..ns {
                s[riccati_core::system::packed_index(i, i, ns)] += 3.0;
            }
            let ds = (0..nr).map(|_| rng_ds.uniform(-1.0, 1.0)).collect();
            Sample {
                x,
                v,
                u,
                x_ref,
                s,
                ds,
            }
        })
        .collect()
}

/// Every function's value and bound per output at `smp`, in the order of
/// `Shape::ids`.
fn bounds(
    model: &riccati_core::Model,
    sys: &System,
    f: riccati_core::emit::functions::Function,
    smp: &Sample,
) -> Vec<(f64, f64, f64)> {
    let ids = sys.equations(f).ids();
    let ev = Evaluator::new(&model.ctx, &ids);
    let n = model.dof();
    let ns = 2 * n;
    let mut env = vec![f64::NAN; model.ctx.symbol_count()];
    let (q, r) = (model.q_weight.dense(), model.r_weight.dense());
    for (id, role) in &sys.inputs {
        let Some(sym) = model.ctx.as_sym(*id) else {
            continue;
        };
        env[sym.index()] = match *role {
            Role::Param(i) => model.params[i].1,
            Role::QWeight(i, j) => q[i][j],
            Role::RWeight(i, j) => r[i][j],
            Role::Q(i) => smp.x[i],
            Role::Dq(i) => smp.x[n + i],
            Role::V(i) => smp.v[i],
            Role::S(i, j) => smp.s[riccati_core::system::packed_index(i, j, ns)],
            Role::Ds(i, j) => smp.ds[riccati_core::system::packed_index(i, j, ns)],
            Role::XRef(i) => smp.x_ref[i],
            Role::U(i) => smp.u[i],
        };
    }
    let b32 = ev.error_bounds(&env, U32);
    let b64 = ev.error_bounds(&env, U64);
    b32.iter()
        .zip(&b64)
        .map(|((v, e32), (_, e64))| (*v, *e32, *e64))
        .collect()
}

/// Flattens a function's result (arrays, nested arrays, pairs) to f64.
trait Flat {
    fn flat(&self, out: &mut Vec<f64>);
}
impl Flat for f32 {
    fn flat(&self, out: &mut Vec<f64>) {
        out.push(f64::from(*self));
    }
}
impl Flat for f64 {
    fn flat(&self, out: &mut Vec<f64>) {
        out.push(*self);
    }
}
impl<T: Flat, const N: usize> Flat for [T; N] {
    fn flat(&self, out: &mut Vec<f64>) {
        self.iter().for_each(|e| e.flat(out));
    }
}
impl<A: Flat, B: Flat> Flat for (A, B) {
    fn flat(&self, out: &mut Vec<f64>) {
        self.0.flat(out);
        self.1.flat(out);
    }
}
fn flat(v: &impl Flat) -> Vec<f64> {
    let mut out = Vec::new();
    v.flat(&mut out);
    out
}

fn arr32<const N: usize>(v: &[f64]) -> [f32; N] {
    core::array::from_fn(|i| v[i] as f32)
}
fn arr64<const N: usize>(v: &[f64]) -> [f64; N] {
    core::array::from_fn(|i| v[i])
}

/// Runs every function of the `f32` module `$s` and the `f64` module `$d`
/// at the samples and checks them against the bounds.
macro_rules! compare_arm {
    ($arm:literal, $s:path, $d:path, $rows:expr) => {{
        use $s as s32;
        use $d as s64;
        use riccati_core::emit::functions::Function as F;
        let (mut model, dy) = riccati_core::dynamics_from_file(
            &std::fs::read_to_string(
                Path::new(env!("CARGO_MANIFEST_DIR")).join(concat!("../arm-models/src/", $arm, ".rs")),
            )
            .unwrap(),
        )
        .unwrap()
        .remove(0);
        let sys = System::build(&mut model, &dy);
        let (p32, p64) = (s32::Params::default(), s64::Params::default());
        let n = s64::DOF;
        let smps = samples(n, 40);
        let mut run = |f: F, name: &'static str, call: &dyn Fn(&Sample) -> (Vec<f64>, Vec<f64>)| {
            let mut row = Row { arm: $arm, function: name, entries: 0, worst_ratio: 0.0, worst_rel: 0.0, bound_rel: 0.0 };
            for smp in &smps {
                let (a, b) = call(smp);
                let bd = bounds(&model, &sys, f, smp);
                assert_eq!(a.len(), bd.len(), "{} {name}: outputs", $arm);
                row.entries = a.len();
                let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(f64::MIN_POSITIVE);
                for (k, ((x32, x64), (v, e32, e64))) in a.iter().zip(&b).zip(&bd).enumerate() {
                    // the DAG evaluator and the f64 module agree to their own rounding
                    assert!((x64 - v).abs() <= 2.0 * e64 + 1e-300, "{} {name}[{k}]: module {x64} vs DAG {v}", $arm);
                    let err = (x32 - x64).abs();
                    let bound = e32 + e64;
                    assert!(err <= bound, "{} {name}[{k}]: |f32 − f64| = {err:e} above its bound {bound:e} (value {x64})", $arm);
                    if bound > 0.0 {
                        row.worst_ratio = row.worst_ratio.max(err / bound);
                    }
                    row.worst_rel = row.worst_rel.max(err / scale);
                    row.bound_rel = row.bound_rel.max(bound / scale);
                }
            }
            $rows.push(row);
        };
        const NS: usize = s64::STATE;
        const NR: usize = s64::RICCATI;
        const N: usize = s64::DOF;
        run(F::MassMatrix, "mass_matrix", &|m| (flat(&s32::mass_matrix(&p32, &arr32::<N>(&m.x))), flat(&s64::mass_matrix(&p64, &arr64::<N>(&m.x)))));
        run(F::CoriolisMatrix, "coriolis_matrix", &|m| (flat(&s32::coriolis_matrix(&p32, &arr32::<N>(&m.x), &arr32::<N>(&m.x[N..]))), flat(&s64::coriolis_matrix(&p64, &arr64::<N>(&m.x), &arr64::<N>(&m.x[N..])))));
        run(F::Gravity, "gravity", &|m| (flat(&s32::gravity(&p32, &arr32::<N>(&m.x))), flat(&s64::gravity(&p64, &arr64::<N>(&m.x)))));
        run(F::CoriolisTimes, "coriolis_times", &|m| (flat(&s32::coriolis_times(&p32, &arr32::<N>(&m.x), &arr32::<N>(&m.x[N..]), &arr32::<N>(&m.v))), flat(&s64::coriolis_times(&p64, &arr64::<N>(&m.x), &arr64::<N>(&m.x[N..]), &arr64::<N>(&m.v)))));
        run(F::MassTimes, "mass_times", &|m| (flat(&s32::mass_times(&p32, &arr32::<N>(&m.x), &arr32::<N>(&m.v))), flat(&s64::mass_times(&p64, &arr64::<N>(&m.x), &arr64::<N>(&m.v)))));
        run(F::InverseDynamics, "inverse_dynamics", &|m| (flat(&s32::inverse_dynamics(&p32, &arr32::<N>(&m.x), &arr32::<N>(&m.x[N..]), &arr32::<N>(&m.v))), flat(&s64::inverse_dynamics(&p64, &arr64::<N>(&m.x), &arr64::<N>(&m.x[N..]), &arr64::<N>(&m.v)))));
        run(F::StateMatrices, "state_matrices", &|m| (flat(&s32::state_matrices(&p32, &arr32::<NS>(&m.x))), flat(&s64::state_matrices(&p64, &arr64::<NS>(&m.x)))));
        run(F::Dynamics, "dynamics", &|m| (flat(&s32::dynamics(&p32, &arr32::<NS>(&m.x), &arr32::<N>(&m.u))), flat(&s64::dynamics(&p64, &arr64::<NS>(&m.x), &arr64::<N>(&m.u)))));
        run(F::RiccatiRhs, "riccati_rhs", &|m| (flat(&s32::riccati_rhs(&p32, &arr32::<NS>(&m.x), &arr32::<NR>(&m.s))), flat(&s64::riccati_rhs(&p64, &arr64::<NS>(&m.x), &arr64::<NR>(&m.s)))));
        run(F::Control, "control", &|m| (flat(&s32::control(&p32, &arr32::<NS>(&m.x), &arr32::<NS>(&m.x_ref), &arr32::<NR>(&m.s))), flat(&s64::control(&p64, &arr64::<NS>(&m.x), &arr64::<NS>(&m.x_ref), &arr64::<NR>(&m.s)))));
        run(F::RiccatiJacobianS, "riccati_jacobian_s", &|m| (flat(&s32::riccati_jacobian_s(&p32, &arr32::<NS>(&m.x), &arr32::<NR>(&m.s))), flat(&s64::riccati_jacobian_s(&p64, &arr64::<NS>(&m.x), &arr64::<NR>(&m.s)))));
        run(F::RiccatiJacobianSTimes, "riccati_jacobian_s_times", &|m| (flat(&s32::riccati_jacobian_s_times(&p32, &arr32::<NS>(&m.x), &arr32::<NR>(&m.s), &arr32::<NR>(&m.ds))), flat(&s64::riccati_jacobian_s_times(&p64, &arr64::<NS>(&m.x), &arr64::<NR>(&m.s), &arr64::<NR>(&m.ds)))));
        run(F::RiccatiJacobianX, "riccati_jacobian_x", &|m| (flat(&s32::riccati_jacobian_x(&p32, &arr32::<NS>(&m.x), &arr32::<NR>(&m.s))), flat(&s64::riccati_jacobian_x(&p64, &arr64::<NS>(&m.x), &arr64::<NR>(&m.s)))));
        run(F::DynamicsJacobian, "dynamics_jacobian", &|m| (flat(&s32::dynamics_jacobian(&p32, &arr32::<NS>(&m.x), &arr32::<N>(&m.u))), flat(&s64::dynamics_jacobian(&p64, &arr64::<NS>(&m.x), &arr64::<N>(&m.u)))));
        run(F::ControlJacobian, "control_jacobian", &|m| (flat(&s32::control_jacobian(&p32, &arr32::<NS>(&m.x), &arr32::<NS>(&m.x_ref), &arr32::<NR>(&m.s))), flat(&s64::control_jacobian(&p64, &arr64::<NS>(&m.x), &arr64::<NS>(&m.x_ref), &arr64::<NR>(&m.s)))));
        let _ = n;
    }};
}

fn table(rows: &[Row]) -> String {
    let mut t = String::from(
        "| arm | function | entries | worst \\|f32 − f64\\| / bound | worst \\|f32 − f64\\| / max\\|entry\\| | bound / max\\|entry\\| |\n|---|---|---|---|---|---|\n",
    );
    for r in rows {
        t.push_str(&format!(
            "| {} | `{}` | {} | {:.2} | {:.1e} | {:.1e} |\n",
            r.arm, r.function, r.entries, r.worst_ratio, r.worst_rel, r.bound_rel
        ));
    }
    t
}

#[test]
fn f32_modules_are_within_their_derived_bounds() {
    let mut rows = Vec::new();
    compare_arm!(
        "cylindrical",
        no_std_check::single::cylindrical,
        generated::cylindrical,
        rows
    );
    compare_arm!(
        "planar2",
        no_std_check::single::planar2,
        generated::planar2,
        rows
    );
    let table = table(&rows);
    println!("{table}");
    tests::docs_block("verification.md", "f32-table", &table, true);
}
