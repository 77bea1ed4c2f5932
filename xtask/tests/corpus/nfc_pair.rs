// expect: 5:24: `\u{6d}\u{65}\u{301}` is not in Unicode normal form C: rustc
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { mé: 1.0, mé: 2.0, l1: 1.0 },
    mass: [[mé*l1^2 + 1, 0], [0, 1]],
    gravity: [0, 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
