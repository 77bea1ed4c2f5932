// An exponent the derivation grows beyond the engine's limit: reported at
// the power it came from, not at the arm's name.
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { m1: 1.0, l1: 1.0 },
    mass: [[m1 + q2^40 + 1, 0], [0, 1]],
    gravity: [0, 0],
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}

fn main() {}
