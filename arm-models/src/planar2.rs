// A planar two-link arm in a vertical plane: point masses m1, m2 at the ends
// of links of lengths l1, l2, joint angles from the horizontal. M is dense and
// configuration-dependent; C is left out, so the generator derives it by the
// Christoffel symbols; gravity comes from the potential V(q).
derive_riccati::arm! {
    /// Planar 2R arm with point masses at the link ends (dense M, derived C and G).
    name: planar2,
    joints: [q1, q2],
    params: { m1: 1.0, m2: 1.0, l1: 1.0, l2: 1.0, g: 9.81 },
    mass: [
        [(m1 + m2)*l1^2 + m2*l2^2 + 2*m2*l1*l2*cos(q2), m2*l2^2 + m2*l1*l2*cos(q2)],
        [m2*l2^2 + m2*l1*l2*cos(q2), m2*l2^2],
    ],
    potential: (m1 + m2)*g*l1*sin(q1) + m2*g*l2*sin(q1 + q2),
    q_weight: [100, 100, 1, 1],
    r_weight: [0.01, 0.01],
}
