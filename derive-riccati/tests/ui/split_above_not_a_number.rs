derive_riccati::arm! {
    name: arm2,
    joints: [q1, q2],
    mass: [[1, 0], [0, 1]],
    gravity: [0, 0],
    q_weight: [10, 10, 1, 1],
    r_weight: [0.01, 0.01],
    split_above: 1.5e3,
}

fn main() {}
