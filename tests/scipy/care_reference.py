#!/usr/bin/env python3
"""Reference solutions of the continuous-time algebraic Riccati equation
0 = Q - S B R^-1 B^T S + S A + A^T S, computed once with SciPy's
solve_continuous_are and committed as simulate/tests/data/care_reference.json
for the Rust CARE solver's tests.

usage (from the workspace root):
  python3 -m venv /tmp/scipy-venv && /tmp/scipy-venv/bin/pip install scipy==1.17.1 numpy==2.4.6
  /tmp/scipy-venv/bin/python tests/scipy/care_reference.py > simulate/tests/data/care_reference.json

The cylindrical arm's A(x), B(x) are formed here from eq. 28 directly (not from
the generated code): M = diag(J13 + m23 q2^2, m23, m3), C as in eq. 28.
"""

import json

import numpy as np
import scipy
from scipy.linalg import solve_continuous_are

J13, M23, M3 = 0.10785, 1.7, 0.34


def cylindrical(x):
    q2, dq1, dq2 = x[1], x[3], x[4]
    M = np.diag([J13 + M23 * q2**2, M23, M3])
    C = np.array([[M23 * q2 * dq2, M23 * q2 * dq1, 0], [-M23 * q2 * dq1, 0, 0], [0, 0, 0]])
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [np.zeros((3, 3)), -Minv @ C]])
    B = np.vstack([np.zeros((3, 3)), Minv])
    return A, B


cases = []


def add(name, A, B, Q, R):
    S = solve_continuous_are(A, B, Q, R)
    cases.append({"name": name, "A": A.tolist(), "B": B.tolist(), "Q": Q.tolist(), "R": R.tolist(), "S": S.tolist()})


for name, x in [
    ("cylindrical at x0", [0.5, 2.25, 0.75, 0, 0, 0]),
    ("cylindrical moving", [0.3, 1.2, 0.5, 0.7, -0.4, 0.2]),
    ("cylindrical fast", [-1.0, 0.3, 1.5, 2.0, 1.5, -1.0]),
]:
    A, B = cylindrical(x)
    add(name, A, B, np.eye(6), 2e-4 * np.eye(3))

rng = np.random.default_rng(20261214)
for k in range(4):
    n, m = 4 + k % 2, 2
    A = rng.normal(size=(n, n))  # generally unstable
    B = rng.normal(size=(n, m))
    Q = np.diag(rng.uniform(0.1, 2.0, size=n))
    L = rng.normal(size=(m, m))
    R = L @ L.T + 0.5 * np.eye(m)  # full, symmetric positive definite
    add(f"random {k} (n={n}, m={m}, full R)", A, B, Q, R)

print(json.dumps({"generator": f"scipy {scipy.__version__} solve_continuous_are", "cases": cases}, indent=1))
