// Imported by `cargo xtask import-urdf tilted2.urdf --tip l2 --armature 0.01,0.02` (do not edit by hand; re-run
// the import instead). URDF robot `tilted2`, chain `base` → `l2`.
// Joints q1..q2 are the URDF joints j1, j2.
// Gravity is -g along the root frame's z. Lengths, masses, centres of mass and
// inertias are parameters with the URDF's values as defaults.
derive_riccati::arm! {
    /// tilted2 (2-DOF), imported from the URDF `tilted2.urdf`.
    name: tilted2,
    joints: [q1, q2],
    joint_names: ["j1", "j2"],
    effort_limit: [10.0, inf],
    velocity_limit: [1.0, inf],
    position_limit: [[-3.0, 3.0], [-inf, inf]],
    params: {
        g: 9.81,
        o1z: 0.3,
        m1: 2.0,
        c1x: 0.0125,
        c1z: 0.175,
        i1xx: 0.04475,
        i1xz: -0.005625,
        i1yy: 0.04760016780745484,
        i1yz: 0.0002823212366975176,
        i1zz: 0.00502483219254516,
        armature1: 0.01,
        o2x: 0.1,
        o2z: 0.4,
        yaw2: 0.2,
        a2y: 0.6,
        a2z: 0.8,
        m2: 1.7,
        c2x: 0.0,
        c2y: 0.0,
        c2z: 0.11764705882352942,
        i2xx: 0.014070588235294116,
        i2xy: 0.0,
        i2xz: 0.0,
        i2yy: 0.014070588235294116,
        i2yz: 0.0,
        i2zz: 0.0021,
        armature2: 0.02,
    },
    kinematics: {
        gravity: [0, 0, -g],
        convention: urdf,
        links: [
            // 1: joint `j1` moves link `l1` (merged: mid)
            { joint: revolute, xyz: [0, 0, o1z], rpy: [0, 0, 0], axis: [0, 0, 1],
              mass: m1, com: [c1x, 0, c1z],
              inertia: [i1xx, 0, i1xz, i1yy, i1yz, i1zz],
              armature: armature1 },
            // 2: joint `j2` moves link `l2` (merged: tool)
            { joint: revolute, xyz: [o2x, 0, o2z], rpy: [pi/2, 0, yaw2], axis: [0, a2y, a2z],
              mass: m2, com: [c2x, c2y, c2z],
              inertia: [i2xx, i2xy, i2xz, i2yy, i2yz, i2zz],
              armature: armature2 },
        ],
    },
    q_weight: [100, 100, 1, 1],
    // R: closed-loop bandwidth ≈ 20 rad/s per joint at q = 0, rᵢ = 100 / (20² Mᵢᵢ(0) + 20 dᵢ)² (dᵢ: damping + friction/width).
    r_weight: [1e-1, 5.1e-1],
    jacobians: true,
}
