// expect: 5:41: `к` looks like `κ`, another name of this arm (\u{43a} vs \u{3ba}; ru
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { m1: 1.0, l1: 1.0, κ: 2.0, к: 3.0 },
    mass: [[m1*κ*к*l1^2 + 1, 0], [0, 1]],
    gravity: [0, 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
