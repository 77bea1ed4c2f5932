//! The tracker for C and C++ (`include/riccati_tracker.h`, written by
//! cbindgen from this file and checked for staleness by the tests).
//!
//! ```c
//! #include "riccati_tracker.h"
//! drc_tracker *t = NULL;
//! double x[6] = {0.5, 2.25, 0.75, 0, 0, 0};
//! if (drc_tracker_new(DRC_ARM_CYLINDRICAL, DRC_MODE_DISCRETE, x, 6, &t) != DRC_OK) { /* refuse */ }
//! double x_ref[6], qdd[3], u[3];
//! /* every tick: */
//! drc_status s = drc_tracker_step(t, x, 6, x_ref, 6, qdd, 3, 1e-3, u, 3);
//! drc_tracker_free(t);
//! ```
//!
//! Every function checks its pointers (NULL) and lengths against the arm's
//! sizes and returns a status instead of crashing; a failed step leaves
//! the tracker and `u` unchanged. The tracker uses the default
//! [`riccati_runtime::Options`] but for the mode, with the module's
//! parameters and weights.

// The C names (`drc_tracker`, `DRC_OK`) are the API; the raw pointers of
// the extern functions need `unsafe`, each block with its SAFETY reason.
#![allow(non_camel_case_types)]
#![warn(missing_docs, unsafe_op_in_unsafe_fn)]

use riccati_runtime::{Mode, Options, Reference, Tracker, TrackerError};

/// The arms of the `generated` crate a tracker can be made for.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum drc_arm {
    /// The paper's 3-DOF cylindrical arm.
    DRC_ARM_CYLINDRICAL = 0,
    /// Franka Emika Panda, 7 joints.
    DRC_ARM_PANDA = 1,
    /// Planar 2R arm.
    DRC_ARM_PLANAR2 = 2,
    /// PUMA 560, 6 joints.
    DRC_ARM_PUMA560 = 3,
    /// SCARA, 3 joints.
    DRC_ARM_SCARA = 4,
    /// Planar 2R arm on a tilted base.
    DRC_ARM_TILTED2 = 5,
    /// Universal Robots UR5, 6 joints.
    DRC_ARM_UR5 = 6,
    /// Unitree Z1, 6 joints.
    DRC_ARM_Z1 = 7,
}

/// How the tracker keeps its Riccati matrix ([`riccati_runtime::Mode`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum drc_mode {
    /// The discrete algebraic Riccati equation every tick (the default).
    DRC_MODE_DISCRETE = 0,
    /// The continuous algebraic Riccati equation every tick.
    DRC_MODE_SDRE = 1,
    /// One implicit step of the Riccati flow per tick.
    DRC_MODE_FLOW = 2,
}

/// What a call did.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum drc_status {
    /// Done.
    DRC_OK = 0,
    /// A pointer was NULL, or a length is not the arm's size.
    DRC_BAD_ARGUMENT = 1,
    /// The arm or mode value is not one of the enum's.
    DRC_UNKNOWN = 2,
    /// A state, reference or dt is not finite (or dt ≤ 0).
    DRC_NOT_FINITE = 3,
    /// No gain that provably stabilizes the arm here was found (for more
    /// than `max_degraded` consecutive ticks, on a step).
    DRC_NOT_STABILIZABLE = 4,
    /// The Riccati solve did not settle within its bounds.
    DRC_NO_CONVERGENCE = 5,
    /// Any other refusal of the tracker (weights, limits, the model not
    /// finite at this state).
    DRC_REFUSED = 6,
}

impl From<TrackerError> for drc_status {
    fn from(e: TrackerError) -> Self {
        match e {
            TrackerError::BadTimeStep(_)
            | TrackerError::NonFiniteState { .. }
            | TrackerError::NonFiniteReference { .. } => drc_status::DRC_NOT_FINITE,
            TrackerError::NotStabilizable => drc_status::DRC_NOT_STABILIZABLE,
            TrackerError::NoConvergence => drc_status::DRC_NO_CONVERGENCE,
            _ => drc_status::DRC_REFUSED,
        }
    }
}

/// One tracker behind the C handle, whatever its arm.
trait AnyTracker {
    fn dof(&self) -> usize;
    fn step(&mut self, x: &[f64], x_ref: &[f64], qdd: &[f64], dt: f64, u: &mut [f64])
        -> drc_status;
}

impl<A, const N: usize, const NS: usize, const NR: usize> AnyTracker for Tracker<A, N, NS, NR>
where
    A: riccati_runtime::Arm<N, NS, NR, Real = f64>,
{
    fn dof(&self) -> usize {
        N
    }

    fn step(
        &mut self,
        x: &[f64],
        x_ref: &[f64],
        qdd: &[f64],
        dt: f64,
        u: &mut [f64],
    ) -> drc_status {
        let (Ok(x), Ok(xr), Ok(qdd)) = (
            <&[f64; NS]>::try_from(x),
            <[f64; NS]>::try_from(x_ref),
            <[f64; N]>::try_from(qdd),
        ) else {
            return drc_status::DRC_BAD_ARGUMENT;
        };
        if u.len() != N {
            return drc_status::DRC_BAD_ARGUMENT;
        }
        match Tracker::step(self, x, &Reference { x: xr, qdd }, dt) {
            Ok(s) => {
                u.copy_from_slice(&s.u);
                drc_status::DRC_OK
            }
            Err(e) => e.into(),
        }
    }
}

/// A tracker (opaque to C).
pub struct drc_tracker {
    inner: Box<dyn AnyTracker>,
}

fn make<A, const N: usize, const NS: usize, const NR: usize>(
    arm: A,
    params: A::Params,
    mode: Mode,
    x0: &[f64],
) -> Result<drc_tracker, drc_status>
where
    A: riccati_runtime::Arm<N, NS, NR, Real = f64> + 'static,
{
    let x0: &[f64; NS] = x0.try_into().map_err(|_| drc_status::DRC_BAD_ARGUMENT)?;
    let options = Options {
        mode,
        ..Options::default()
    };
    let t = Tracker::new(arm, params, x0, options)?;
    Ok(drc_tracker { inner: Box::new(t) })
}

macro_rules! trackers {
    ($($variant:ident => $ty:ident = $m:ident),* $(,)?) => {
        $( riccati_runtime::arm!($ty = generated::$m); )*

        fn new_tracker(arm: drc_arm, mode: Mode, x0: &[f64]) -> Result<drc_tracker, drc_status> {
            match arm {
                $( drc_arm::$variant => make($ty, generated::$m::Params::default(), mode, x0), )*
            }
        }

        /// The arm of a raw enum value (C may pass any int).
        fn arm_of(v: u32) -> Option<drc_arm> {
            [$(drc_arm::$variant),*].into_iter().find(|a| *a as u32 == v)
        }

        fn arm_dof(arm: drc_arm) -> usize {
            match arm {
                $( drc_arm::$variant => generated::$m::DOF, )*
            }
        }

        /// The arms' module names, in the order of [`drc_arm`].
        pub const ARM_MODULES: &[&str] = &[$(stringify!($m)),*];
    };
}

trackers!(
    DRC_ARM_CYLINDRICAL => Cylindrical = cylindrical,
    DRC_ARM_PANDA => Panda = panda,
    DRC_ARM_PLANAR2 => Planar2 = planar2,
    DRC_ARM_PUMA560 => Puma560 = puma560,
    DRC_ARM_SCARA => Scara = scara,
    DRC_ARM_TILTED2 => Tilted2 = tilted2,
    DRC_ARM_UR5 => Ur5 = ur5,
    DRC_ARM_Z1 => Z1 = z1,
);

fn mode_of(v: u32) -> Option<Mode> {
    match v {
        0 => Some(Mode::Discrete),
        1 => Some(Mode::Sdre),
        2 => Some(Mode::Flow),
        _ => None,
    }
}

/// The arm's number of joints (the length of q, q̈_d and u; the state has
/// twice as many entries), or 0 for an unknown arm.
#[no_mangle]
pub extern "C" fn drc_arm_dof(arm: u32) -> usize {
    arm_of(arm).map_or(0, arm_dof)
}

/// Creates a tracker of `arm` at state `x0` (`x0_len` = 2·DOF entries, x
/// = [q, q̇]) in `mode`, with the module's default parameters and
/// weights, and stores it in `*out` (which is left untouched on failure).
/// Free it with [`drc_tracker_free`].
///
/// # Safety
/// `x0` points to `x0_len` readable doubles and `out` to a writable
/// pointer, or either is NULL (refused).
#[no_mangle]
pub unsafe extern "C" fn drc_tracker_new(
    arm: u32,
    mode: u32,
    x0: *const f64,
    x0_len: usize,
    out: *mut *mut drc_tracker,
) -> drc_status {
    if x0.is_null() || out.is_null() {
        return drc_status::DRC_BAD_ARGUMENT;
    }
    let (Some(arm), Some(mode)) = (arm_of(arm), mode_of(mode)) else {
        return drc_status::DRC_UNKNOWN;
    };
    // SAFETY: the caller guarantees x0_len readable doubles at x0 (non-NULL, checked)
    let x0 = unsafe { core::slice::from_raw_parts(x0, x0_len) };
    match new_tracker(arm, mode, x0) {
        Ok(t) => {
            // SAFETY: out is non-NULL (checked) and writable by the contract
            unsafe { *out = Box::into_raw(Box::new(t)) };
            drc_status::DRC_OK
        }
        Err(e) => e,
    }
}

/// One control tick: the torque `u` (`u_len` = DOF) for state `x`
/// (2·DOF), reference `x_ref` (2·DOF) and `qdd` (q̈_d, DOF), `dt` seconds
/// after the previous tick. On any status but `DRC_OK` the tracker and
/// `u` are unchanged.
///
/// # Safety
/// `t` comes from [`drc_tracker_new`] and was not freed; each array
/// pointer points to its length's readable (for `u`, writable) doubles.
/// NULL pointers are refused.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn drc_tracker_step(
    t: *mut drc_tracker,
    x: *const f64,
    x_len: usize,
    x_ref: *const f64,
    x_ref_len: usize,
    qdd: *const f64,
    qdd_len: usize,
    dt: f64,
    u: *mut f64,
    u_len: usize,
) -> drc_status {
    if t.is_null() || x.is_null() || x_ref.is_null() || qdd.is_null() || u.is_null() {
        return drc_status::DRC_BAD_ARGUMENT;
    }
    // SAFETY: non-NULL (checked); the caller guarantees the lengths and
    // that t is a live tracker not used elsewhere during the call
    let (t, x, x_ref, qdd, u) = unsafe {
        (
            &mut *t,
            core::slice::from_raw_parts(x, x_len),
            core::slice::from_raw_parts(x_ref, x_ref_len),
            core::slice::from_raw_parts(qdd, qdd_len),
            core::slice::from_raw_parts_mut(u, u_len),
        )
    };
    t.inner.step(x, x_ref, qdd, dt, u)
}

/// The number of joints of a tracker (0 for NULL).
///
/// # Safety
/// `t` is NULL or comes from [`drc_tracker_new`] and was not freed.
#[no_mangle]
pub unsafe extern "C" fn drc_tracker_dof(t: *const drc_tracker) -> usize {
    if t.is_null() {
        return 0;
    }
    // SAFETY: non-NULL and live by the contract
    unsafe { (*t).inner.dof() }
}

/// Frees a tracker (NULL is ignored).
///
/// # Safety
/// `t` is NULL or comes from [`drc_tracker_new`] and was not freed before.
#[no_mangle]
pub unsafe extern "C" fn drc_tracker_free(t: *mut drc_tracker) {
    if !t.is_null() {
        // SAFETY: t came from Box::into_raw in drc_tracker_new and is freed once
        drop(unsafe { Box::from_raw(t) });
    }
}
