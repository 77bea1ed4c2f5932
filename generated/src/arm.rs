//! A uniform, slice-based view of the generated modules, for tools that
//! handle any arm (verification, simulation, benchmarks). Hand-written; the
//! list of implementations is `registry.rs`, written by `cargo xtask generate`.
//! The generated modules themselves know nothing of this file.

/// A generated function (matrices are flattened row-major).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Function {
    /// `mass_matrix`
    MassMatrix,
    /// `coriolis_matrix`
    CoriolisMatrix,
    /// `gravity`
    Gravity,
    /// `coriolis_times` (v from [`Inputs::u`])
    CoriolisTimes,
    /// `mass_times` (v from [`Inputs::u`])
    MassTimes,
    /// A of `state_matrices`
    StateMatrixA,
    /// B of `state_matrices`
    StateMatrixB,
    /// `dynamics`
    Dynamics,
    /// `riccati_rhs`
    RiccatiRhs,
    /// `control`
    Control,
    /// `riccati_jacobian_s`
    RiccatiJacobianS,
    /// `riccati_jacobian_x`
    RiccatiJacobianX,
    /// ∂ẋ/∂x of `dynamics_jacobian`
    DynamicsJacobianX,
    /// ∂ẋ/∂u of `dynamics_jacobian`
    DynamicsJacobianU,
    /// `control_jacobian`
    ControlJacobian,
}

impl Function {
    /// Every function.
    pub const ALL: [Function; 15] = [
        Function::MassMatrix,
        Function::CoriolisMatrix,
        Function::Gravity,
        Function::CoriolisTimes,
        Function::MassTimes,
        Function::StateMatrixA,
        Function::StateMatrixB,
        Function::Dynamics,
        Function::RiccatiRhs,
        Function::Control,
        Function::RiccatiJacobianS,
        Function::RiccatiJacobianX,
        Function::DynamicsJacobianX,
        Function::DynamicsJacobianU,
        Function::ControlJacobian,
    ];

    /// Whether this is one of the Jacobian functions (absent with `jacobians: false`).
    pub fn is_jacobian(self) -> bool {
        matches!(
            self,
            Function::RiccatiJacobianS
                | Function::RiccatiJacobianX
                | Function::DynamicsJacobianX
                | Function::DynamicsJacobianU
                | Function::ControlJacobian
        )
    }

    /// The name used in reports (`state_matrices.A` for a part of a pair).
    pub fn name(self) -> &'static str {
        match self {
            Function::MassMatrix => "mass_matrix",
            Function::CoriolisMatrix => "coriolis_matrix",
            Function::Gravity => "gravity",
            Function::CoriolisTimes => "coriolis_times",
            Function::MassTimes => "mass_times",
            Function::StateMatrixA => "state_matrices.A",
            Function::StateMatrixB => "state_matrices.B",
            Function::Dynamics => "dynamics",
            Function::RiccatiRhs => "riccati_rhs",
            Function::Control => "control",
            Function::RiccatiJacobianS => "riccati_jacobian_s",
            Function::RiccatiJacobianX => "riccati_jacobian_x",
            Function::DynamicsJacobianX => "dynamics_jacobian.x",
            Function::DynamicsJacobianU => "dynamics_jacobian.u",
            Function::ControlJacobian => "control_jacobian",
        }
    }
}

/// The inputs of a call; each function reads the ones it needs
/// (`q = x[..DOF]`, `dq = x[DOF..]`).
#[derive(Clone, Copy, Debug)]
pub struct Inputs<'a> {
    /// state x = [q, q̇]
    pub x: &'a [f64],
    /// reference state
    pub x_ref: &'a [f64],
    /// input u (also the vector v of `coriolis_times` and `mass_times`)
    pub u: &'a [f64],
    /// packed S
    pub s: &'a [f64],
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

/// Implements [`Arm`] for a generated module: `impl_arm!(Cylindrical, cylindrical);`.
#[macro_export]
macro_rules! impl_arm {
    (@jac true, $e:expr) => {
        $e
    };
    (@jac false, $e:expr) => {
        return None
    };
    ($ty:ident, $m:ident) => {
        $crate::impl_arm!($ty, $m, true);
    };
    ($ty:ident, $m:ident, $jac:tt) => {
        #[doc = concat!("`crate::", stringify!($m), "` as an [`Arm`](crate::arm::Arm).")]
        pub struct $ty;

        impl $crate::arm::Arm for $ty {
            const NAME: &'static str = stringify!($m);
            const DOF: usize = $crate::$m::DOF;
            const STATE: usize = $crate::$m::STATE;
            const RICCATI: usize = $crate::$m::RICCATI;
            type Params = $crate::$m::Params;

            fn eval(
                p: &Self::Params,
                f: $crate::arm::Function,
                i: &$crate::arm::Inputs<'_>,
            ) -> Option<Vec<f64>> {
                use $crate::arm::{flatten, Function};
                use $crate::$m as m;
                let x: &[f64; m::STATE] = i.x.try_into().ok()?;
                let q: &[f64; m::DOF] = i.x.get(..m::DOF)?.try_into().ok()?;
                let dq: &[f64; m::DOF] = i.x.get(m::DOF..)?.try_into().ok()?;
                let x_ref = || -> Option<&[f64; m::STATE]> { i.x_ref.try_into().ok() };
                let u = || -> Option<&[f64; m::DOF]> { i.u.try_into().ok() };
                let s = || -> Option<&[f64; m::RICCATI]> { i.s.try_into().ok() };
                Some(match f {
                    Function::MassMatrix => flatten(&m::mass_matrix(p, q)),
                    Function::CoriolisMatrix => flatten(&m::coriolis_matrix(p, q, dq)),
                    Function::Gravity => m::gravity(p, q).to_vec(),
                    Function::CoriolisTimes => m::coriolis_times(p, q, dq, u()?).to_vec(),
                    Function::MassTimes => m::mass_times(p, q, u()?).to_vec(),
                    Function::StateMatrixA => flatten(&m::state_matrices(p, x).0),
                    Function::StateMatrixB => flatten(&m::state_matrices(p, x).1),
                    Function::Dynamics => m::dynamics(p, x, u()?).to_vec(),
                    Function::RiccatiRhs => m::riccati_rhs(p, x, s()?).to_vec(),
                    Function::Control => m::control(p, x, x_ref()?, s()?).to_vec(),
                    Function::RiccatiJacobianS => $crate::impl_arm!(@jac $jac, flatten(&m::riccati_jacobian_s(p, x, s()?))),
                    Function::RiccatiJacobianX => $crate::impl_arm!(@jac $jac, flatten(&m::riccati_jacobian_x(p, x, s()?))),
                    Function::DynamicsJacobianX => $crate::impl_arm!(@jac $jac, flatten(&m::dynamics_jacobian(p, x, u()?).0)),
                    Function::DynamicsJacobianU => $crate::impl_arm!(@jac $jac, flatten(&m::dynamics_jacobian(p, x, u()?).1)),
                    Function::ControlJacobian => $crate::impl_arm!(@jac $jac, flatten(&m::control_jacobian(p, x, x_ref()?, s()?))),
                })
            }
        }
    };
}
