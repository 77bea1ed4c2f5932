// expect: 7:5: gravity[0] is not finite (inf) at the parameter defaults at q1 = 0.000
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { m1: 1.0, l1: 1.0 },
    mass: [[m1*l1^2 + 1, 0], [0, 1]],
    gravity: [1/q1, 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
