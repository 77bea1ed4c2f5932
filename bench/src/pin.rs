//! Pinocchio's algorithms through the C interface of
//! `bench/pinocchio/harness.cpp` (built by build.rs when `cargo xtask
//! bench-prepare` found Pinocchio and Eigen).

use std::ffi::{c_void, CString};

#[cfg(pinocchio)]
extern "C" {
    fn bench_pin_load(path: *const std::ffi::c_char) -> *mut c_void;
    fn bench_pin_nv(arm: *mut c_void) -> i32;
    fn bench_pin_crba(arm: *mut c_void, x: *const f64, out: *mut f64);
    fn bench_pin_coriolis(arm: *mut c_void, x: *const f64, out: *mut f64);
    fn bench_pin_gravity(arm: *mut c_void, x: *const f64, out: *mut f64);
    fn bench_pin_aba(arm: *mut c_void, x: *const f64, u: *const f64, out: *mut f64);
    fn bench_pin_aba_world(arm: *mut c_void, x: *const f64, u: *const f64, out: *mut f64);
    fn bench_pin_riccati_rhs(
        arm: *mut c_void,
        x: *const f64,
        s: *const f64,
        q_diag: *const f64,
        r_diag: *const f64,
        out: *mut f64,
    ) -> i32;
}

/// One Pinocchio model (never freed: the benchmark process is short).
pub struct Arm {
    ptr: *mut c_void,
    /// Degrees of freedom of the loaded model.
    pub nv: usize,
}

#[cfg(pinocchio)]
impl Arm {
    /// The model saved at `path`, or `None`.
    pub fn load(path: &str) -> Option<Arm> {
        let c = CString::new(path).ok()?;
        // SAFETY: a NUL-terminated path; the harness returns null on failure.
        let ptr = unsafe { bench_pin_load(c.as_ptr()) };
        if ptr.is_null() {
            return None;
        }
        // SAFETY: ptr is a loaded model.
        let nv = unsafe { bench_pin_nv(ptr) } as usize;
        Some(Arm { ptr, nv })
    }

    /// M(q), row-major, from `x = [q, v]`.
    pub fn crba(&self, x: &[f64], out: &mut [f64]) {
        assert!(x.len() >= self.nv && out.len() >= self.nv * self.nv);
        // SAFETY: lengths checked; the harness reads nv and writes nv² values.
        unsafe { bench_pin_crba(self.ptr, x.as_ptr(), out.as_mut_ptr()) }
    }

    /// C(q, v), row-major.
    pub fn coriolis(&self, x: &[f64], out: &mut [f64]) {
        assert!(x.len() >= 2 * self.nv && out.len() >= self.nv * self.nv);
        // SAFETY: as above; reads 2 nv, writes nv².
        unsafe { bench_pin_coriolis(self.ptr, x.as_ptr(), out.as_mut_ptr()) }
    }

    /// G(q).
    pub fn gravity(&self, x: &[f64], out: &mut [f64]) {
        assert!(x.len() >= self.nv && out.len() >= self.nv);
        // SAFETY: as above; reads nv, writes nv.
        unsafe { bench_pin_gravity(self.ptr, x.as_ptr(), out.as_mut_ptr()) }
    }

    /// q̈ of the forward dynamics for torque `u`.
    pub fn aba(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        assert!(x.len() >= 2 * self.nv && u.len() >= self.nv && out.len() >= self.nv);
        // SAFETY: as above; reads 2 nv and nv, writes nv.
        unsafe { bench_pin_aba(self.ptr, x.as_ptr(), u.as_ptr(), out.as_mut_ptr()) }
    }

    /// q̈ as [`Arm::aba`], by aba in Pinocchio's WORLD convention (its
    /// spatial quantities in the world frame rather than each joint's).
    pub fn aba_world(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        assert!(x.len() >= 2 * self.nv && u.len() >= self.nv && out.len() >= self.nv);
        // SAFETY: as above; reads 2 nv and nv, writes nv.
        unsafe { bench_pin_aba_world(self.ptr, x.as_ptr(), u.as_ptr(), out.as_mut_ptr()) }
    }

    /// Ṡ packed, through crba and computeCoriolisMatrix in fixed-size Eigen;
    /// false when the harness has no instantiation for this size.
    pub fn riccati_rhs(&self, x: &[f64], s: &[f64], q: &[f64], r: &[f64], out: &mut [f64]) -> bool {
        let ns = 2 * self.nv;
        assert!(x.len() >= ns && q.len() >= ns && r.len() >= self.nv);
        assert!(s.len() >= ns * (ns + 1) / 2 && out.len() >= ns * (ns + 1) / 2);
        // SAFETY: lengths checked.
        unsafe {
            bench_pin_riccati_rhs(
                self.ptr,
                x.as_ptr(),
                s.as_ptr(),
                q.as_ptr(),
                r.as_ptr(),
                out.as_mut_ptr(),
            ) == 1
        }
    }
}

/// Largest |a − b| relative to the largest |b|.
pub fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = b
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}
