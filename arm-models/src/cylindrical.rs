// The cylindrical arm of the paper (Section 5): Table 1's parameters and the
// M, C, G of eq. 28, with j13 = J13 and m23 = m2 + 4·m3 as substituted in
// eq. 29 (J13 = 0.10785 kg m², m2 + 4·m3 = 1.7 kg, m3 = 0.34 kg, g = 9.81).
// Q = I and R = diag(0.0002) as in Section 5 (R⁻¹ = 5000).
derive_riccati::arm! {
    /// Cylindrical arm of the paper (Table 1, eq. 28).
    name: cylindrical,
    joints: [q1, q2, q3],
    params: { j13: 0.10785, m23: 1.7, m3: 0.34, g: 9.81 },
    mass: [[j13 + m23*q2^2, 0, 0], [0, m23, 0], [0, 0, m3]],
    coriolis: [[m23*q2*dq2, m23*q2*dq1, 0], [-m23*q2*dq1, 0, 0], [0, 0, 0]],
    gravity: [0, 0, -m3*g],
    q_weight: [1, 1, 1, 1, 1, 1],
    r_weight: [0.0002, 0.0002, 0.0002],
}
