//! The controllers, each one type behind [`Controller`]:
//! - [`RiccatiOde`] `paper`: S integrated forward by eq. 21 exactly as printed,
//!   Ṡ = −(Q − SBR⁻¹BᵀS + SA + AᵀS), u by eq. 33;
//! - [`RiccatiOde`] `flow`: the same with time reversed, Ṡ = +(…), which relaxes
//!   S towards the stabilizing algebraic solution for the current A(x), B(x);
//! - [`Sdre`]: the algebraic Riccati equation solved at every evaluation;
//! - [`Pid`]: Kp = 50, Kd = 5, Ki = 0.1 on every joint, as the paper states.
//!   Reading of what the paper leaves open: e = q_d − q, ė = q̇_d − q̇ (the
//!   reference velocity is known), the integral starts at 0, no gravity
//!   compensation, no derivative filter, no saturation.

use generated::arm::Function;
use nalgebra::DMatrix;

use crate::care::{solve_care, CareError};
use crate::{pack, unpack, Plant};

/// Jacobian blocks of a controller at one point, for the implicit solver.
pub struct Jacobians {
    /// ∂u/∂x, DOF × STATE row-major
    pub ux: Vec<f64>,
    /// (∂u/∂z)·v_z, DOF
    pub uz_v: Vec<f64>,
    /// ∂ż/∂x, NZ × STATE row-major
    pub zx: Vec<f64>,
    /// (∂ż/∂z)·v_z, NZ
    pub zz_v: Vec<f64>,
}

/// A tracking controller with an optional state z of its own.
pub trait Controller {
    /// Name (for reports and the command line).
    fn name(&self) -> String;
    /// Whether to integrate with the implicit (stiff) solver and the Jacobians.
    fn stiff(&self) -> bool;
    /// z(0).
    fn initial_state(&mut self, plant: &Plant, x0: &[f64], t0: f64) -> Result<Vec<f64>, String>;
    /// u(t, x, z).
    fn control(
        &mut self,
        plant: &Plant,
        t: f64,
        x: &[f64],
        xd: &[f64],
        z: &[f64],
    ) -> Result<Vec<f64>, String>;
    /// ż(t, x, z).
    fn state_rhs(&mut self, plant: &Plant, t: f64, x: &[f64], xd: &[f64], z: &[f64]) -> Vec<f64>;
    /// Jacobian blocks (only called when [`Controller::stiff`]).
    fn jacobians(
        &mut self,
        plant: &Plant,
        t: f64,
        x: &[f64],
        xd: &[f64],
        z: &[f64],
        vz: &[f64],
    ) -> Jacobians;
    /// The Riccati matrix in use, if any (for eigenvalue traces).
    fn riccati_matrix(&self, plant: &Plant, x: &[f64], z: &[f64]) -> Option<DMatrix<f64>>;
}

fn dense(plant: &Plant) -> (DMatrix<f64>, DMatrix<f64>) {
    let (q, r) = (plant.arm.weights_default)();
    let ns = plant.state();
    let n = plant.dof();
    (
        DMatrix::from_row_slice(ns, ns, &q),
        DMatrix::from_row_slice(n, n, &r),
    )
}

/// The stabilizing CARE solution for A(x), B(x) and the model's Q, R.
pub fn care_at(
    plant: &Plant,
    x: &[f64],
    warm: Option<&DMatrix<f64>>,
) -> Result<DMatrix<f64>, CareError> {
    let (a, b) = plant.state_matrices(x);
    let (q, r) = dense(plant);
    solve_care(&a, &b, &q, &r, warm).map(|s| s.s)
}

/// How S(0) is chosen.
#[derive(Clone, Debug)]
pub enum InitialS {
    /// the stabilizing solution of the algebraic Riccati equation at x0
    Care,
    /// the identity
    Identity,
    /// given, packed
    Given(Vec<f64>),
}

/// Direction of the Riccati ODE.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// Ṡ = −(Q − SNS + SA + AᵀS), eq. 21 as printed
    Paper,
    /// Ṡ = +(Q − SNS + SA + AᵀS)
    Flow,
}

/// How the implicit solver's products (∂Ṡ/∂s)·v are formed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SProduct {
    /// `riccati_jacobian_s_times`, without forming ∂Ṡ/∂s (the default)
    #[default]
    Times,
    /// `riccati_jacobian_s`, the dense RICCATI × RICCATI matrix, times v
    /// (kept to time the two side by side)
    Dense,
}

/// The `paper` and `flow` controllers: S integrated alongside the plant.
pub struct RiccatiOde {
    /// direction of integration
    pub direction: Direction,
    /// S(0)
    pub s0: InitialS,
    /// how (∂Ṡ/∂s)·v is formed
    pub product: SProduct,
}

impl RiccatiOde {
    fn sign(&self) -> f64 {
        match self.direction {
            Direction::Paper => 1.0,
            Direction::Flow => -1.0,
        }
    }
}

impl Controller for RiccatiOde {
    fn name(&self) -> String {
        let base = match self.direction {
            Direction::Paper => "paper",
            Direction::Flow => "flow",
        };
        match self.s0 {
            InitialS::Care => base.to_string(),
            InitialS::Identity => format!("{base} (S0 = I)"),
            InitialS::Given(_) => format!("{base} (S0 given)"),
        }
    }

    fn stiff(&self) -> bool {
        true
    }

    fn initial_state(&mut self, plant: &Plant, x0: &[f64], _t0: f64) -> Result<Vec<f64>, String> {
        let ns = plant.state();
        match &self.s0 {
            InitialS::Care => care_at(plant, x0, None)
                .map(|s| pack(&s))
                .map_err(|e| e.to_string()),
            InitialS::Identity => Ok(pack(&DMatrix::identity(ns, ns))),
            InitialS::Given(s) if s.len() == plant.riccati() => Ok(s.clone()),
            InitialS::Given(s) => Err(format!(
                "S0 has {} entries, expected {}",
                s.len(),
                plant.riccati()
            )),
        }
    }

    fn control(
        &mut self,
        plant: &Plant,
        _t: f64,
        x: &[f64],
        xd: &[f64],
        z: &[f64],
    ) -> Result<Vec<f64>, String> {
        Ok(plant.eval(Function::Control, x, xd, &[], z))
    }

    fn state_rhs(&mut self, plant: &Plant, _t: f64, x: &[f64], _xd: &[f64], z: &[f64]) -> Vec<f64> {
        let k = self.sign();
        plant
            .eval(Function::RiccatiRhs, x, &[], &[], z)
            .into_iter()
            .map(|v| k * v)
            .collect()
    }

    fn jacobians(
        &mut self,
        plant: &Plant,
        _t: f64,
        x: &[f64],
        xd: &[f64],
        z: &[f64],
        vz: &[f64],
    ) -> Jacobians {
        let k = self.sign();
        let ux = plant.eval(Function::ControlJacobian, x, xd, &[], z);
        // u is affine in s, so (∂u/∂s)·v = u(s + v) − u(s) exactly (up to rounding).
        let shifted: Vec<f64> = z.iter().zip(vz).map(|(a, b)| a + b).collect();
        let u1 = plant.eval(Function::Control, x, xd, &[], &shifted);
        let u0 = plant.eval(Function::Control, x, xd, &[], z);
        let uz_v = u1.iter().zip(&u0).map(|(a, b)| a - b).collect();
        let zx = plant
            .eval(Function::RiccatiJacobianX, x, &[], &[], z)
            .into_iter()
            .map(|v| k * v)
            .collect();
        let zz_v = match self.product {
            SProduct::Times => plant.riccati_jacobian_s_times(x, z, vz),
            SProduct::Dense => {
                let j = plant.eval(Function::RiccatiJacobianS, x, &[], &[], z);
                j.chunks(vz.len())
                    .map(|row| row.iter().zip(vz).map(|(a, b)| a * b).sum())
                    .collect()
            }
        }
        .into_iter()
        .map(|v| k * v)
        .collect();
        Jacobians { ux, uz_v, zx, zz_v }
    }

    fn riccati_matrix(&self, plant: &Plant, _x: &[f64], z: &[f64]) -> Option<DMatrix<f64>> {
        Some(unpack(z, plant.state()))
    }
}

/// The state-dependent Riccati controller: u = G − R⁻¹BᵀP(x)(x − x_d), P(x)
/// the stabilizing CARE solution for A(x), B(x), warm-started from the
/// previous evaluation.
#[derive(Default)]
pub struct Sdre {
    last: Option<DMatrix<f64>>,
}

impl Controller for Sdre {
    fn name(&self) -> String {
        "sdre".into()
    }

    fn stiff(&self) -> bool {
        false
    }

    fn initial_state(&mut self, _plant: &Plant, _x0: &[f64], _t0: f64) -> Result<Vec<f64>, String> {
        self.last = None;
        Ok(vec![])
    }

    fn control(
        &mut self,
        plant: &Plant,
        _t: f64,
        x: &[f64],
        xd: &[f64],
        _z: &[f64],
    ) -> Result<Vec<f64>, String> {
        let (a, b) = plant.state_matrices(x);
        let (q, r) = dense(plant);
        let sol = solve_care(&a, &b, &q, &r, self.last.as_ref())
            .map_err(|e| format!("SDRE at x = {x:?}: {e}"))?;
        let n = plant.dof();
        let g = plant.eval(Function::Gravity, x, &[], &[], &[]);
        let e = DMatrix::from_iterator(x.len(), 1, x.iter().zip(xd).map(|(a, b)| a - b));
        let rinv = r.cholesky().ok_or("R is not positive definite")?.inverse();
        let v = rinv * b.transpose() * &sol.s * e;
        self.last = Some(sol.s);
        Ok((0..n).map(|i| g[i] - v[i]).collect())
    }

    fn state_rhs(
        &mut self,
        _plant: &Plant,
        _t: f64,
        _x: &[f64],
        _xd: &[f64],
        _z: &[f64],
    ) -> Vec<f64> {
        vec![]
    }

    fn jacobians(
        &mut self,
        plant: &Plant,
        _t: f64,
        _x: &[f64],
        _xd: &[f64],
        _z: &[f64],
        _vz: &[f64],
    ) -> Jacobians {
        // Not used: the SDRE loop is integrated with the explicit solver.
        Jacobians {
            ux: vec![0.0; plant.dof() * plant.state()],
            uz_v: vec![0.0; plant.dof()],
            zx: vec![],
            zz_v: vec![],
        }
    }

    fn riccati_matrix(&self, _plant: &Plant, _x: &[f64], _z: &[f64]) -> Option<DMatrix<f64>> {
        self.last.clone()
    }
}

/// PID on every joint with the paper's gains.
pub struct Pid {
    /// proportional gain
    pub kp: f64,
    /// derivative gain
    pub kd: f64,
    /// integral gain
    pub ki: f64,
}

impl Default for Pid {
    fn default() -> Self {
        Pid {
            kp: 50.0,
            kd: 5.0,
            ki: 0.1,
        }
    }
}

impl Controller for Pid {
    fn name(&self) -> String {
        "pid".into()
    }

    fn stiff(&self) -> bool {
        true
    }

    fn initial_state(&mut self, plant: &Plant, _x0: &[f64], _t0: f64) -> Result<Vec<f64>, String> {
        Ok(vec![0.0; plant.dof()])
    }

    fn control(
        &mut self,
        plant: &Plant,
        _t: f64,
        x: &[f64],
        xd: &[f64],
        z: &[f64],
    ) -> Result<Vec<f64>, String> {
        let n = plant.dof();
        Ok((0..n)
            .map(|i| self.kp * (xd[i] - x[i]) + self.kd * (xd[n + i] - x[n + i]) + self.ki * z[i])
            .collect())
    }

    fn state_rhs(&mut self, plant: &Plant, _t: f64, x: &[f64], xd: &[f64], _z: &[f64]) -> Vec<f64> {
        (0..plant.dof()).map(|i| xd[i] - x[i]).collect()
    }

    fn jacobians(
        &mut self,
        plant: &Plant,
        _t: f64,
        _x: &[f64],
        _xd: &[f64],
        _z: &[f64],
        vz: &[f64],
    ) -> Jacobians {
        let n = plant.dof();
        let ns = plant.state();
        let mut ux = vec![0.0; n * ns];
        let mut zx = vec![0.0; n * ns];
        for i in 0..n {
            ux[i * ns + i] = -self.kp;
            ux[i * ns + n + i] = -self.kd;
            zx[i * ns + i] = -1.0;
        }
        Jacobians {
            ux,
            uz_v: vz.iter().map(|v| self.ki * v).collect(),
            zx,
            zz_v: vec![0.0; n],
        }
    }

    fn riccati_matrix(&self, _plant: &Plant, _x: &[f64], _z: &[f64]) -> Option<DMatrix<f64>> {
        None
    }
}

/// A controller by name: `paper`, `paper-identity`, `flow`, `sdre`, `pid`.
pub fn by_name(name: &str, s0: Option<InitialS>) -> Option<Box<dyn Controller>> {
    Some(match name {
        "paper" => Box::new(RiccatiOde {
            direction: Direction::Paper,
            s0: s0.unwrap_or(InitialS::Care),
            product: SProduct::Times,
        }),
        "paper-identity" => Box::new(RiccatiOde {
            direction: Direction::Paper,
            s0: InitialS::Identity,
            product: SProduct::Times,
        }),
        "flow" => Box::new(RiccatiOde {
            direction: Direction::Flow,
            s0: s0.unwrap_or(InitialS::Care),
            product: SProduct::Times,
        }),
        "sdre" => Box::new(Sdre::default()),
        "pid" => Box::new(Pid::default()),
        _ => return None,
    })
}
