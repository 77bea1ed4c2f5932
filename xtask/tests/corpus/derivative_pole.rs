// expect: 3:11: the generated `dynamics_jacobian` is not finite (NaN) in its output .0[2][0]
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { m1: 1.0, l1: 1.0 },
    mass: [[m1*l1^2 + 1, 0], [0, 1]],
    gravity: [sqrt(q1^2), 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
