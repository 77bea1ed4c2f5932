// expect: 5:15: `mаss` mixes scripts (rustc's `mixed_script_confusables`: a
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { mаss: 1.0, l1: 1.0 },
    mass: [[mаss*l1^2 + 1, 0], [0, 1]],
    gravity: [0, 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
