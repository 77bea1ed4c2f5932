//! A `#![no_std]` library crate as a user on a microcontroller would write
//! it: the planar 2R arm generated with `math: libm` (written here by
//! `cargo xtask generate`, checked for staleness like every generated file)
//! and the fixed-rate tracker of `riccati-runtime`. That it builds proves
//! that neither uses an item of std; the test compares the libm module with
//! the std one.

#![no_std]
#![forbid(unsafe_code)]

#[rustfmt::skip]
pub mod cylindrical;
#[rustfmt::skip]
pub mod planar2;

pub mod demo;

/// The same arms generated with `scalar: f32` (and `math: libm`).
pub mod single {
    #[rustfmt::skip]
    pub mod cylindrical;
    #[rustfmt::skip]
    pub mod planar2;
    #[cfg(feature = "panda")]
    #[rustfmt::skip]
    pub mod panda;
}

use riccati_runtime::{Options, Reference, Tracker, TrackerError};

riccati_runtime::arm!(
    /// The libm planar 2R arm.
    pub Planar2 = crate::planar2
);

/// The tracker of the libm planar arm.
pub type Planar2Tracker = Tracker<Planar2, 2, 4, 10>;

/// A tracker at rest at q = 0 with default parameters and options.
pub fn new_tracker() -> Result<Planar2Tracker, TrackerError> {
    Tracker::new(
        Planar2,
        planar2::Params::default(),
        &[0.0; 4],
        Options::default(),
    )
}

/// One 1 kHz tick towards holding q_d with zero velocity.
pub fn hold(
    tracker: &mut Planar2Tracker,
    x: &[f64; 4],
    q_d: [f64; 2],
) -> Result<[f64; 2], TrackerError> {
    let reference = Reference {
        x: [q_d[0], q_d[1], 0.0, 0.0],
        qdd: [0.0; 2],
    };
    tracker.step(x, &reference, 1e-3).map(|s| s.u)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    #[test]
    fn libm_module_equals_the_std_module() {
        let p = planar2::Params::default();
        let ps = generated::planar2::Params::default();
        let mut worst = 0.0f64;
        for k in 0..50 {
            let t = k as f64 * 0.37;
            let x = [
                libm::sin(t) * 2.0,
                libm::cos(1.3 * t),
                0.5 * t - 3.0,
                libm::sin(0.7 * t),
            ];
            let s: [f64; 10] = core::array::from_fn(|i| 1.0 + 0.1 * i as f64 + 0.01 * t);
            let a = planar2::riccati_rhs(&p, &x, &s);
            let b = generated::planar2::riccati_rhs(&ps, &x, &s);
            for (u, v) in a.iter().zip(&b) {
                worst = worst.max((u - v).abs() / v.abs().max(1.0));
            }
            let (ga, gb) = (
                planar2::gravity(&p, &[x[0], x[1]]),
                generated::planar2::gravity(&ps, &[x[0], x[1]]),
            );
            for (u, v) in ga.iter().zip(&gb) {
                worst = worst.max((u - v).abs() / v.abs().max(1.0));
            }
        }
        assert!(worst < 1e-13, "libm vs std: {worst:e}");
    }

    #[test]
    fn the_tracker_holds_a_pose() {
        let mut t = new_tracker().unwrap();
        let mut x = [0.0; 4];
        let p = planar2::Params::default();
        for _ in 0..3000 {
            let u = hold(&mut t, &x, [0.3, -0.2]).unwrap();
            // 10 explicit Euler substeps of the plant per tick
            for _ in 0..10 {
                let xd = planar2::dynamics(&p, &x, &u);
                for i in 0..4 {
                    x[i] += 1e-4 * xd[i];
                }
            }
        }
        assert!(
            (x[0] - 0.3).abs() < 1e-3 && (x[1] + 0.2).abs() < 1e-3,
            "{x:?}"
        );
    }
}
