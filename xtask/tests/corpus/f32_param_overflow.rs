// expect: 5:26: the default of `k`, 1e40, is outside f32's range
derive_riccati::arm! {
    name: big,
    joints: [q1],
    params: { m: 1.0, k: 1e40 },
    mass: [[m]],
    gravity: [0],
    q_weight: [1, 1],
    r_weight: [0.1],
    scalar: f32,
}
