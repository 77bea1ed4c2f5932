// expect: 9:13: expected the module's floating-point type
derive_riccati::arm! {
    name: half,
    joints: [q1],
    params: { m: 1.0 },
    mass: [[m]],
    gravity: [0],
    q_weight: [1, 1],
    scalar: f16,
    r_weight: [0.1],
}
