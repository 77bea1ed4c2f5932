// expect: 8:15: `r_weight` holds 1e-50, outside f32's range
derive_riccati::arm! {
    name: tiny,
    joints: [q1],
    params: { m: 1.0 },
    mass: [[m]],
    gravity: [0],
    r_weight: [1e-50],
    q_weight: [1, 1],
    scalar: f32,
}
