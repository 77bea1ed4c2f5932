// A SCARA arm (RRP): two revolute joints about vertical axes and a vertical
// prismatic joint, standard DH. The numbers are illustrative (of the size of
// a small industrial SCARA), not a vendor's data sheet: link lengths a1, a2,
// column height d1, link masses with centres of mass halfway along each link
// (in the distal DH frames, hence the −a/2), thin-disk inertias
// (Ixx = Iyy = Izz/2; every axis is vertical, so only Izz enters M).
// alpha2 = pi turns frame 2 upside down, so q3 > 0 lowers the quill and
// gravity (−z in the base frame) pushes it down with a constant force m3 g.
derive_riccati::arm! {
    /// SCARA (RRP), standard DH, point-like quill; M from the kinematics, C by Christoffel, G = ∂V/∂q.
    name: scara,
    joints: [q1, q2, q3],
    params: {
        a1: 0.4, a2: 0.3, d1: 0.5, g: 9.81,
        m1: 8.0, m2: 4.0, m3: 1.5,
        i1zz: 0.107, i2zz: 0.03, i3zz: 0.002,
    },
    kinematics: {
        gravity: [0, 0, -g],
        convention: dh_standard,
        links: [
            { joint: revolute, dh: [a1, 0, d1, 0], mass: m1, com: [-a1/2, 0, 0],
              inertia: [i1zz/2, 0, 0, i1zz/2, 0, i1zz] },
            { joint: revolute, dh: [a2, pi, 0, 0], mass: m2, com: [-a2/2, 0, 0],
              inertia: [i2zz/2, 0, 0, i2zz/2, 0, i2zz] },
            { joint: prismatic, dh: [0, 0, 0, 0], mass: m3,
              inertia: [i3zz/2, 0, 0, i3zz/2, 0, i3zz] },
        ],
    },
    q_weight: [100, 100, 100, 1, 1, 1],
    r_weight: [0.01, 0.01, 0.01],
    // Far below the default (10000), so that this small arm's ∂Ṡ/∂x (399
    // operations) takes the split emission path and every test of the
    // generated code exercises it.
    split_above: 150,
}
