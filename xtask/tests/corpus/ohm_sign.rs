// expect: 5:15: `\u{2126}` is not in Unicode normal form C: rustc reads it a
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { Ω: 1.0, l1: 1.0 },
    mass: [[Ω*l1^2 + 1, 0], [0, 1]],
    gravity: [0, 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
