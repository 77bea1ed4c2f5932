// expect: 4:14: `Some` is used by the generated code
derive_riccati::arm! {
    name: hh,
    joints: [Some, q2],
    params: { m1: 1.0, l1: 1.0 },
    mass: [[m1*l1^2 + 1, 0], [0, 1]],
    gravity: [0, 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
