// expect: 5:46: parameter `unused`: its default inf is not a finite number
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { m1: 1.0, l1: 1.0, unused: 1e308*10 },
    mass: [[m1*l1^2 + 1, 0], [0, 1]],
    gravity: [0, 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
