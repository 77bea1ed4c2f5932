// PUMA 560, 6 revolute joints, standard (distal) DH.
//
// Kinematic and link inertial parameters as in P. Corke's Robotics Toolbox
// model `mdl_puma560` (file `puma560.m`), which takes them from
// B. Armstrong, O. Khatib, J. Burdick, "The explicit dynamic model and
// inertial parameters of the PUMA 560 arm", Proc. IEEE ICRA 1986, pp. 510–518,
// as reviewed in P. Corke, B. Armstrong-Hélouvry, "A search for consensus
// among model parameters reported for the PUMA 560 robot", Proc. IEEE ICRA
// 1994. Link 1's mass is not reported (it does not enter M or G: its centre of
// mass is on axis 1); only its inertia about axis 1 matters, so link 1 is
// declared massless and its one-moment inertia intended. The published
// inertias of link 3 break the triangle inequality of a rigid body
// (Ixx + Iyy < Izz), which the generator refuses unless told; they are kept
// as published and marked so. Motor rotor
// inertias, gear ratios and friction are left out: this is the rigid-link
// model M, C, G. Centres of mass and inertias are in the DH link frames.
derive_riccati::arm! {
    /// PUMA 560 (6-DOF, standard DH; Armstrong, Khatib & Burdick 1986 via Corke's toolbox).
    name: puma560,
    joints: [q1, q2, q3, q4, q5, q6],
    params: {
        a2: 0.4318, a3: 0.0203, d3: 0.15005, d4: 0.4318, g: 9.81,
        m2: 17.4, m3: 4.8, m4: 0.82, m5: 0.34, m6: 0.09,
        r2x: -0.3638, r2y: 0.006, r2z: 0.2275,
        r3x: -0.0203, r3y: -0.0141, r3z: 0.070,
        r4y: 0.019, r6z: 0.032,
        i1yy: 0.35,
        i2xx: 0.13, i2yy: 0.524, i2zz: 0.539,
        i3xx: 0.066, i3yy: 0.086, i3zz: 0.0125,
        i4xx: 1.8e-3, i4yy: 1.3e-3, i4zz: 1.8e-3,
        i5xx: 0.3e-3, i5yy: 0.4e-3, i5zz: 0.3e-3,
        i6xx: 0.15e-3, i6yy: 0.15e-3, i6zz: 0.04e-3,
    },
    kinematics: {
        gravity: [0, 0, -g],
        convention: dh_standard,
        links: [
            { joint: revolute, dh: [0, pi/2, 0, 0], mass: 0, allow_zero_mass: true,
              inertia: [0, 0, 0, i1yy, 0, 0], allow_inconsistent_inertia: true },
            { joint: revolute, dh: [a2, 0, 0, 0], mass: m2, com: [r2x, r2y, r2z],
              inertia: [i2xx, 0, 0, i2yy, 0, i2zz] },
            { joint: revolute, dh: [a3, -pi/2, d3, 0], mass: m3, com: [r3x, r3y, r3z],
              inertia: [i3xx, 0, 0, i3yy, 0, i3zz], allow_inconsistent_inertia: true },
            { joint: revolute, dh: [0, pi/2, d4, 0], mass: m4, com: [0, r4y, 0],
              inertia: [i4xx, 0, 0, i4yy, 0, i4zz] },
            { joint: revolute, dh: [0, -pi/2, 0, 0], mass: m5,
              inertia: [i5xx, 0, 0, i5yy, 0, i5zz] },
            { joint: revolute, dh: [0, 0, 0, 0], mass: m6, com: [0, 0, r6z],
              inertia: [i6xx, 0, 0, i6yy, 0, i6zz] },
        ],
    },
    q_weight: [100, 100, 100, 100, 100, 100, 1, 1, 1, 1, 1, 1],
    // R from a closed-loop bandwidth of ≈ 20 rad/s per joint at q = 0,
    // rᵢ ≈ qᵢ / (20⁴ Mᵢᵢ(0)²) with Mᵢᵢ(0) = 3.18, 2.13, 0.362, 1.64e-3, 6.4e-4,
    // 4e-5 kg m² (computed with Pinocchio): the rigid-link wrist is so light
    // (no rotor inertia here) that a uniform R makes the SDRE loop stiff
    // beyond what an explicit integrator can follow.
    r_weight: [1e-4, 1e-4, 5e-3, 200, 1500, 4e5],
    jacobians: false,
}
