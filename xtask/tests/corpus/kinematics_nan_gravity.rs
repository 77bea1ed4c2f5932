// expect: 7:19: the kinematics gravity vector's x is not finite (NaN) at the parameter defaults
derive_riccati::arm! {
    name: hh,
    joints: [q1, q2],
    params: { a1: 0.4, a2: 0.3, g: 9.81, m1: 8.0, m2: 4.0, i1zz: 0.1, i2zz: 0.03 },
    kinematics: {
        gravity: [sqrt(-g), 0, 0],
        convention: dh_standard,
        links: [
            { joint: revolute, dh: [a1, 0, 0, 0], mass: m1, com: [-a1/2, 0, 0],
              inertia: [i1zz/2, 0, 0, i1zz/2, 0, i1zz] },
            { joint: revolute, dh: [a2, 0, 0, 0], mass: m2, com: [-a2/2, 0, 0],
              inertia: [i2zz/2, 0, 0, i2zz/2, 0, i2zz] },
        ],
    },
    q_weight: [1, 1, 1, 1],
    r_weight: [0.1, 0.1],
}
