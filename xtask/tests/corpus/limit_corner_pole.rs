// expect: 3:11: at q1 = -2.000, q2 = -1.000 (a corner of the position limits, at rest)
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { m1: 1.0, l1: 1.0 },
    mass: [[m1*l1^2 + 1, 0], [0, 1]],
    gravity: [sqrt(4 - q1^2), 0],
    position_limit: [[-2, 2], [-1, 1]],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
