//! A uniform, slice-based view of the generated modules, for tools that
//! handle any arm (verification, simulation, benchmarks). Hand-written; the
//! [`Function`] list and the `impl_arm!` macro are `function.rs` and the
//! list of implementations is `registry.rs`, both written by `cargo xtask
//! generate` (from `riccati_core::emit::functions::FUNCTIONS`).
//! The generated modules themselves know nothing of this file.

pub use crate::function::Function;

/// The inputs of a call; each function reads the ones it needs
/// (`q = x[..DOF]`, `dq = x[DOF..]`).
#[derive(Clone, Copy, Debug)]
pub struct Inputs<'a> {
    /// state x = [q, q̇]
    pub x: &'a [f64],
    /// reference state
    pub x_ref: &'a [f64],
    /// input u (also the vector v of `coriolis_times` and `mass_times`, and
    /// the accelerations `qdd` of `inverse_dynamics`)
    pub u: &'a [f64],
    /// packed S
    pub s: &'a [f64],
    /// a packed direction in the space of S (of `riccati_jacobian_s_times`)
    pub ds: &'a [f64],
}

/// One generated arm behind a uniform interface.
pub trait Arm {
    /// Module name.
    const NAME: &'static str;
    /// Joints.
    const DOF: usize;
    /// 2·DOF.
    const STATE: usize;
    /// STATE·(STATE+1)/2.
    const RICCATI: usize;
    /// The module's `Params`.
    type Params: Copy + Default + core::fmt::Debug;
    /// Evaluates `f`, flattened row-major; `None` when an input has the wrong length.
    fn eval(p: &Self::Params, f: Function, inputs: &Inputs<'_>) -> Option<Vec<f64>>;
}

/// A type-erased registry entry (default parameters).
#[derive(Clone, Copy)]
pub struct ArmInfo {
    /// Module name.
    pub name: &'static str,
    /// Joints.
    pub dof: usize,
    /// [`Arm::eval`] with `Params::default()`.
    pub eval_default: fn(Function, &Inputs<'_>) -> Option<Vec<f64>>,
    /// The default Q and R as dense row-major matrices.
    pub weights_default: fn() -> (Vec<f64>, Vec<f64>),
    /// The module's generated `weight_matrices` of the default parameters, row-major.
    pub weight_matrices: fn() -> (Vec<f64>, Vec<f64>),
    /// Whether the module has the Jacobian functions (`jacobians: true`).
    pub jacobians: bool,
}

/// The n² row-major entries of the symmetric n × n matrix whose row-major
/// upper triangle is `packed` (the layout of every module's `s`).
pub fn unpack_symmetric(packed: &[f64], n: usize) -> Vec<f64> {
    let mut s = vec![0.0; n * n];
    let mut k = 0;
    for i in 0..n {
        for j in i..n {
            s[i * n + j] = packed[k];
            s[j * n + i] = packed[k];
            k += 1;
        }
    }
    s
}

/// The row-major upper triangle of the n × n matrix `dense` (row-major).
pub fn pack_symmetric(dense: &[f64], n: usize) -> Vec<f64> {
    (0..n)
        .flat_map(|i| (i..n).map(move |j| dense[i * n + j]))
        .collect()
}

/// A weight field of `Params` (diagonal `[f64; N]` or full `[[f64; N]; N]`) as a dense row-major matrix.
pub trait DenseWeight {
    /// Row-major N×N entries.
    fn dense(&self) -> Vec<f64>;
}

impl<const N: usize> DenseWeight for [f64; N] {
    fn dense(&self) -> Vec<f64> {
        let mut m = vec![0.0; N * N];
        for i in 0..N {
            m[i * N + i] = self[i];
        }
        m
    }
}

impl<const N: usize> DenseWeight for [[f64; N]; N] {
    fn dense(&self) -> Vec<f64> {
        // the upper triangle is what the generated code reads
        let mut m = vec![0.0; N * N];
        for i in 0..N {
            for j in 0..N {
                m[i * N + j] = self[i.min(j)][i.max(j)];
            }
        }
        m
    }
}

/// The default weights of a module's `Params`, dense.
pub fn default_weights<Q: DenseWeight, R: DenseWeight>(q: &Q, r: &R) -> (Vec<f64>, Vec<f64>) {
    (q.dense(), r.dense())
}

/// Flattens a row-major matrix.
pub fn flatten<const C: usize>(m: &[[f64; C]]) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}
