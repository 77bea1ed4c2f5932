// expect: 5:33: `ӏ1` (\u{4cf}\u{31}) reads as the ASCII name `ll` (its letters look l
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { m1: 1.0, l1: 1.0, ӏ1: 2.0 },
    mass: [[m1*ӏ1*l1^2 + 1, 0], [0, 1]],
    gravity: [0, 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
