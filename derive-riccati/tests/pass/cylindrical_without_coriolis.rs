// C left out (derived by Christoffel symbols), gravity from a potential, full Q and R.
derive_riccati::arm! {
    /// Cylindrical arm with derived C and G.
    name: cyl,
    joints: [q1, q2, q3],
    params: { j13: 0.10785, m23: 1.7, m3: 0.34, g: 9.81 },
    mass: [[j13 + m23*q2^2, 0, 0], [0, m23, 0], [0, 0, m3]],
    potential: m3*g*q3,
    q_weight: [[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0],
               [0, 0, 0, 1, 0.5, 0], [0, 0, 0, 0.5, 1, 0], [0, 0, 0, 0, 0, 1]],
    r_weight: [[0.0002, 0.0001, 0], [0.0001, 0.0002, 0], [0, 0, 0.0002]],
}

fn main() {
    let p = cyl::Params::default();
    let x = [0.5, 2.25, 0.75, 0.0, 0.0, 0.0];
    let s = cyl::pack(&[[1.0; 6]; 6]);
    let u = cyl::control(&p, &x, &[0.0; 6], &s);
    assert!(u.iter().all(|v| v.is_finite()));
    assert_eq!(cyl::gravity(&p, &[0.0; 3]), [0.0, 0.0, 0.34 * 9.81]);
    // full weights: the upper triangle is read and mirrored
    let mut w = p;
    w.q_weight[3][4] = 0.7;
    w.q_weight[4][3] = 99.0;
    let (q, r) = cyl::weight_matrices(&w);
    assert_eq!((q[3][4], q[4][3], q[5][5]), (0.7, 0.7, 1.0));
    assert_eq!((r[0][1], r[1][0], r[2][2]), (0.0001, 0.0001, 0.0002));
}
