derive_riccati::arm! {
    name: cyl,
    joints: [q1, q2, q3],
    joint_names: ["base", "lift"],
    params: { j13: 0.10785, m23: 1.7, m3: 0.34, g: 9.81 },
    mass: [[j13 + m23*q2^2, 0, 0], [0, m23, 0], [0, 0, m3]],
    coriolis: [[m23*q2*dq2, m23*q2*dq1, 0], [-m23*q2*dq1, 0, 0], [0, 0, 0]],
    gravity: [0, 0, -m3*g],
    q_weight: [1, 1, 1, 1, 1, 1],
    r_weight: [0.0002, 0.0002, 0.0002],
}

fn main() {}
