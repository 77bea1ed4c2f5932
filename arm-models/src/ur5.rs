// Imported by `cargo xtask import-urdf ur5_robot.urdf --tip wrist_3_link` (do not edit by hand; re-run
// the import instead). URDF robot `ur5`, chain `world` → `wrist_3_link`.
// Joints q1..q6 are the URDF joints shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint.
// Gravity is -g along the root frame's z. Lengths, masses, centres of mass and
// inertias are parameters with the URDF's values as defaults.
derive_riccati::arm! {
    /// ur5 (6-DOF), imported from the URDF `ur5_robot.urdf`.
    name: ur5,
    joints: [q1, q2, q3, q4, q5, q6],
    joint_names: ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"],
    effort_limit: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0],
    velocity_limit: [3.15, 3.15, 3.15, 3.2, 3.2, 3.2],
    position_limit: [[-6.28318530718, 6.28318530718], [-6.28318530718, 6.28318530718], [-3.14159265359, 3.14159265359], [-6.28318530718, 6.28318530718], [-6.28318530718, 6.28318530718], [-6.28318530718, 6.28318530718]],
    params: {
        g: 9.81,
        o1z: 0.089159,
        m1: 3.7,
        i1xx: 0.010267495893,
        i1yy: 0.010267495893,
        i1zz: 0.00666,
        o2y: 0.13585,
        m2: 8.393,
        c2z: 0.28,
        i2xx: 0.22689067591,
        i2yy: 0.22689067591,
        i2zz: 0.0151074,
        o3y: -0.1197,
        o3z: 0.425,
        m3: 2.275,
        c3z: 0.25,
        i3xx: 0.049443313556,
        i3yy: 0.049443313556,
        i3zz: 0.004095,
        o4z: 0.39225,
        m4: 1.219,
        i4xx: 0.111172755531,
        i4yy: 0.111172755531,
        i4zz: 0.21942,
        o5y: 0.093,
        m5: 1.219,
        i5xx: 0.111172755531,
        i5yy: 0.111172755531,
        i5zz: 0.21942,
        o6z: 0.09465,
        m6: 0.1879,
        c6x: 0.0,
        c6y: 0.0,
        c6z: 0.0,
        i6xx: 0.0171364731454,
        i6xy: 0.0,
        i6xz: 0.0,
        i6yy: 0.0171364731454,
        i6yz: 0.0,
        i6zz: 0.033822,
    },
    kinematics: {
        gravity: [0, 0, -g],
        convention: urdf,
        links: [
            // 1: joint `shoulder_pan_joint` moves link `shoulder_link`
            { joint: revolute, xyz: [0, 0, o1z], rpy: [0, 0, 0], axis: [0, 0, 1],
              mass: m1, com: [0, 0, 0],
              inertia: [i1xx, 0, 0, i1yy, 0, i1zz] },
            // 2: joint `shoulder_lift_joint` moves link `upper_arm_link`
            { joint: revolute, xyz: [0, o2y, 0], rpy: [0, pi/2, 0], axis: [0, 1, 0],
              mass: m2, com: [0, 0, c2z],
              inertia: [i2xx, 0, 0, i2yy, 0, i2zz] },
            // 3: joint `elbow_joint` moves link `forearm_link`
            { joint: revolute, xyz: [0, o3y, o3z], rpy: [0, 0, 0], axis: [0, 1, 0],
              mass: m3, com: [0, 0, c3z],
              inertia: [i3xx, 0, 0, i3yy, 0, i3zz] },
            // 4: joint `wrist_1_joint` moves link `wrist_1_link`
            { joint: revolute, xyz: [0, 0, o4z], rpy: [0, pi/2, 0], axis: [0, 1, 0],
              mass: m4, com: [0, 0, 0],
              inertia: [i4xx, 0, 0, i4yy, 0, i4zz] },
            // 5: joint `wrist_2_joint` moves link `wrist_2_link`
            { joint: revolute, xyz: [0, o5y, 0], rpy: [0, 0, 0], axis: [0, 0, 1],
              mass: m5, com: [0, 0, 0],
              inertia: [i5xx, 0, 0, i5yy, 0, i5zz] },
            // 6: joint `wrist_3_joint` moves link `wrist_3_link` (merged: tool0, ee_link)
            { joint: revolute, xyz: [0, 0, o6z], rpy: [0, 0, 0], axis: [0, 1, 0],
              mass: m6, com: [c6x, c6y, c6z],
              inertia: [i6xx, i6xy, i6xz, i6yy, i6yz, i6zz] },
        ],
    },
    q_weight: [100, 100, 100, 100, 100, 100, 1, 1, 1, 1, 1, 1],
    // R: closed-loop bandwidth ≈ 20 rad/s per joint at q = 0, rᵢ = 100 / (20² Mᵢᵢ(0) + 20 dᵢ)² (dᵢ: damping + friction/width).
    r_weight: [3.3e-5, 4e-5, 8.9e-4, 1.1e-2, 9.7e-3, 2.1e0],
    jacobians: false,
}
