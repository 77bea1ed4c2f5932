// expect: 6:5: M(q) is not positive definite at the parameter defaults
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { m1: 1e-320, l1: 1.0 },
    mass: [[m1*l1^2, 0], [0, 1]],
    gravity: [0, 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
