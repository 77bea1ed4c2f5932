derive_riccati::arm! {
    name: arm2,
    joints: [q1, q2],
    params: { m1: 0.0, m2: 1.0, l1: 1.0, l2: 1.0, g: 9.81 },
    kinematics: {
        gravity: [0, 0, -g],
        convention: urdf,
        links: [
            { joint: revolute, xyz: [0, 0, 0], rpy: [0, 0, 0], axis: [0, 0, 1], mass: m1,
              inertia: [0.1, 0, 0, 0.1, 0, 0.1] },
            { joint: revolute, xyz: [l1, 0, 0], rpy: [0, 0, 0], axis: [0, 0, 1], mass: m2 },
        ],
    },
    q_weight: [10, 10, 1, 1],
    r_weight: [0.01, 0.01],
}

fn main() {}
