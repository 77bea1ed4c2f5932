//! The CARE solver against reference solutions computed once with SciPy's
//! `solve_continuous_are` (tests/scipy/care_reference.py, committed output in
//! tests/data), by its own residual, and on pairs without a solution.

use nalgebra::DMatrix;
use simulate::care::{is_hurwitz, residual_matrix, solve_care, CareError};

fn matrix(v: &serde_json::Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

#[test]
fn matches_scipy_references_and_has_small_residual() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/care_reference.json"
    ))
    .unwrap();
    let data: serde_json::Value = serde_json::from_str(&text).unwrap();
    let cases = data["cases"].as_array().unwrap();
    assert!(cases.len() >= 7);
    for c in cases {
        let (a, b, q, r, want) = (
            matrix(&c["A"]),
            matrix(&c["B"]),
            matrix(&c["Q"]),
            matrix(&c["R"]),
            matrix(&c["S"]),
        );
        let got = solve_care(&a, &b, &q, &r, None).unwrap_or_else(|e| panic!("{}: {e}", c["name"]));
        let rel = (&got.s - &want).norm() / want.norm();
        assert!(
            rel <= 1e-9,
            "{}: relative difference to SciPy {rel:e}",
            c["name"]
        );
        assert!(
            got.residual <= 1e-10,
            "{}: residual {:e}",
            c["name"],
            got.residual
        );
        let g = &b * r.clone().try_inverse().unwrap() * b.transpose();
        assert!(
            is_hurwitz(&(&a - &g * &got.s)),
            "{}: not stabilizing",
            c["name"]
        );
        let res = residual_matrix(&a, &g, &q, &got.s).norm() / q.norm();
        assert!(res <= 1e-10, "{}: {res:e}", c["name"]);
        // Warm start from a nearby solution converges to the same one.
        let warm = solve_care(&a, &b, &q, &r, Some(&(&want * 1.01))).unwrap();
        assert!(
            (&warm.s - &want).norm() / want.norm() <= 1e-9,
            "{}: warm start",
            c["name"]
        );
    }
}

#[test]
fn unstabilizable_pairs_are_reported() {
    // x1' = x1 (unstable), x2' = u: the unstable mode cannot be reached.
    let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let q = DMatrix::identity(2, 2);
    let r = DMatrix::identity(1, 1);
    match solve_care(&a, &b, &q, &r, None) {
        Err(CareError::NotStabilizable(_)) => {}
        other => panic!("expected NotStabilizable, got {other:?}"),
    }
    let bad_r = DMatrix::from_row_slice(1, 1, &[-1.0]);
    assert_eq!(
        solve_care(&a, &b, &q, &bad_r, None).unwrap_err(),
        CareError::BadR
    );
    let msg = CareError::NotStabilizable("x".into()).to_string();
    assert!(msg.contains("not stabilizable"));
}
