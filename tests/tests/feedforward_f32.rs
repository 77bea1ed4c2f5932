//! The tracker's feedforward M q̈_d + C(q, q̇) q̇_d, formed as
//! M (q̈_d − A₂₂ q̇_d) from the A(x) of the tick (`riccati_runtime::Arm::
//! A22_IS_MINUS_MINV_C`), in single precision: the f32 Panda module's
//! M(q̈ − A₂₂v) against the f64 module's M q̈ + C v, beside the f32
//! `mass_times` + `coriolis_times` it replaces. A₂₂ = −M⁻¹C carries M's
//! conditioning, so the product with M could lose what the direct sum does
//! not; over random states it does not lose more than a factor 2. This
//! checks the formula's accuracy in f32, written out as the tracker writes
//! it; the tracker's own use of it is checked against the generated
//! functions in riccati-runtime/tests/tracker.rs.
use generated::panda as p64m;
use no_std_check::single::panda as p32m;
use riccati_core::rng::Rng;

#[test]
fn the_f32_feedforward_from_a22_is_as_accurate_as_the_direct_one() {
    let (p32, p64) = (p32m::Params::default(), p64m::Params::default());
    let mut rng = Rng::new(0x1234_5678);
    let (mut via_a22, mut direct) = (0.0f64, 0.0f64);
    for _ in 0..2000 {
        // f32 inputs, so both precisions see the same numbers
        let mut draw = |r: f64| f64::from(rng.uniform(-r, r) as f32);
        let x: [f64; 14] = core::array::from_fn(|_| draw(2.0));
        let qdd: [f64; 7] = core::array::from_fn(|_| draw(3.0));
        let v: [f64; 7] = core::array::from_fn(|_| draw(2.0));
        let q: [f64; 7] = core::array::from_fn(|i| x[i]);
        let dq: [f64; 7] = core::array::from_fn(|i| x[7 + i]);
        let (m, c) = (
            p64m::mass_times(&p64, &q, &qdd),
            p64m::coriolis_times(&p64, &q, &dq, &v),
        );
        let want: [f64; 7] = core::array::from_fn(|i| m[i] + c[i]);
        let scale = want.iter().fold(1.0f64, |s, w| s.max(w.abs()));
        let x32 = x.map(|v| v as f32);
        let (q32, dq32) = (q.map(|v| v as f32), dq.map(|v| v as f32));
        let (qdd32, v32) = (qdd.map(|v| v as f32), v.map(|v| v as f32));
        let (a, _) = p32m::state_matrices(&p32, &x32);
        let mut acc = qdd32;
        for (i, ai) in acc.iter_mut().enumerate() {
            for (j, vj) in v32.iter().enumerate() {
                *ai -= a[7 + i][7 + j] * vj;
            }
        }
        let from_a22 = p32m::mass_times(&p32, &q32, &acc);
        let (m32, c32) = (
            p32m::mass_times(&p32, &q32, &qdd32),
            p32m::coriolis_times(&p32, &q32, &dq32, &v32),
        );
        for i in 0..7 {
            via_a22 = via_a22.max((f64::from(from_a22[i]) - want[i]).abs() / scale);
            direct = direct.max((f64::from(m32[i] + c32[i]) - want[i]).abs() / scale);
        }
    }
    eprintln!("f32 Panda feedforward against f64: from A22 {via_a22:e}, direct {direct:e}");
    assert!(
        via_a22 <= 2.0 * direct && via_a22 < 1e-5,
        "from A22 {via_a22:e}, direct {direct:e}"
    );
}
