#!/usr/bin/env python3
"""Independent CasADi cross-check of derive-riccati's generated code.

For each exported model (written by `cargo xtask verify` / `verify export`),
this script rebuilds the model from its source text alone -- Python's own
parser after `^` -> `**`, over casadi.SX symbols -- forms A, B, S-dot, u and
x-dot with CasADi's own linear algebra, takes the Jacobians with
casadi.jacobian, and compares with the generated functions' values at every
exported sample state.

Error measure, per function and state: |generated - casadi| / max(||casadi||_inf, tiny),
i.e. entry errors relative to the size of that function's output at that state.
Any value above 1e-10 fails (exit 1) naming the function, entry and state.
Also printed: CasADi's instruction count (Function.n_instructions() with cse)
beside the generated code's operation count.

usage: verify.py [--report FILE] MODEL.json...
"""

import json
import math
import sys

import casadi as ca
import numpy as np

TOL = 1e-10


def expr(text, ns):
    """An arm-language expression as CasADi SX, via Python's parser."""
    src = text.replace("^", "**")
    return eval(src, {"__builtins__": {}}, ns)  # noqa: S307 - model text from our own repo


def weight_symbols(name, kind, n):
    if kind == "diag":
        w = ca.SX.sym(name, n)
        return ca.diag(w), w
    w = ca.SX.sym(name, n * (n + 1) // 2)
    return symmetric(w, n), w


def symmetric(packed, n):
    """The symmetric n x n matrix whose row-major upper triangle is `packed`."""
    m = ca.SX(n, n)
    k = 0
    for i in range(n):
        for j in range(i, n):
            m[i, j] = packed[k]
            m[j, i] = packed[k]
            k += 1
    return m


def weight_values(kind, dense):
    d = np.array(dense)
    n = d.shape[0]
    if kind == "diag":
        return np.diag(d)
    return np.array([d[i, j] for i in range(n) for j in range(i, n)])


def rot(axis, c, s):
    """Rotation about coordinate axis 0, 1, 2 (x, y, z) by the angle with cosine c, sine s."""
    if axis == 0:
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == 1:
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def kinematics(k, sx, q):
    """M(q) and V(q) of a `kinematics` block, derived here independently of
    the generator: world-frame forward kinematics as 4x4 products, the linear
    velocity Jacobian of every centre of mass by casadi.jacobian, the angular
    one from the world joint axes, and M = sum m Jv^T Jv + Jw^T R I R^T Jw."""
    n = q.shape[0]
    g = ca.vertcat(*[sx(t) for t in k["gravity"]])
    conv = k["convention"]
    R = ca.SX.eye(3)
    p = ca.SX.zeros(3, 1)
    axes = []  # (world axis, revolute?) per joint
    M = ca.SX(n, n)
    V = ca.SX(0)
    for i, link in enumerate(k["links"]):
        rev = link["joint"] == "revolute"
        if conv in ("dh_standard", "dh_modified"):
            a, alpha, d, theta = [sx(t) for t in link["dh"]]
            if rev:
                theta = theta + q[i]
            else:
                d = d + q[i]
            if conv == "dh_standard":
                axes.append((R[:, 2], rev))
                R_new = R @ rot(2, ca.cos(theta), ca.sin(theta))
                p = p + R_new @ ca.vertcat(0, 0, d) + R_new @ ca.vertcat(a, 0, 0)
                R = R_new @ rot(0, ca.cos(alpha), ca.sin(alpha))
            else:
                R = R @ rot(0, ca.cos(alpha), ca.sin(alpha))
                p = p + R @ ca.vertcat(a, 0, 0)
                R = R @ rot(2, ca.cos(theta), ca.sin(theta))
                p = p + R @ ca.vertcat(0, 0, d)
                axes.append((R[:, 2], rev))
        else:
            xyz = ca.vertcat(*[sx(t) for t in link["xyz"]])
            rr, pp, yy = [sx(t) for t in link["rpy"]]
            ax = ca.vertcat(*[sx(t) for t in link["axis"]])
            p = p + R @ xyz
            R = R @ rot(2, ca.cos(yy), ca.sin(yy)) @ rot(1, ca.cos(pp), ca.sin(pp)) @ rot(0, ca.cos(rr), ca.sin(rr))
            if rev:
                c, s_ = ca.cos(q[i]), ca.sin(q[i])
                K = ca.skew(ax)
                R = R @ (ca.SX.eye(3) + s_ * K + (1 - c) * (K @ K))
            else:
                p = p + R @ ax * q[i]
            axes.append((R @ ax, rev))
        m = sx(link["mass"])
        c_ = ca.vertcat(*[sx(t) for t in link["com"]])
        ixx, ixy, ixz, iyy, iyz, izz = [sx(t) for t in link["inertia"]]
        I = ca.vertcat(ca.horzcat(ixx, ixy, ixz), ca.horzcat(ixy, iyy, iyz), ca.horzcat(ixz, iyz, izz))
        pc = p + R @ c_
        Jv = ca.jacobian(pc, q)
        Jw = ca.SX(3, n)
        for j, (z, r) in enumerate(axes):
            if r:
                Jw[:, j] = z
        M = M + m * (Jv.T @ Jv) + Jw.T @ R @ I @ R.T @ Jw
        V = V - m * ca.dot(g, pc)
    return M, V


def build(model, prefix=""):
    n = len(model["joints"])
    ns, nr = 2 * n, 2 * n * (2 * n + 1) // 2
    q = ca.SX.sym("q", n)
    dq = ca.SX.sym("dq", n)
    p = ca.SX.sym("p", len(model["params"]))
    ns_ = {"sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "exp": ca.exp, "ln": ca.log, "sqrt": ca.sqrt}
    for i, name in enumerate(model["joints"]):
        ns_[name] = q[i]
    for i, name in enumerate(model["velocities"]):
        ns_[name] = dq[i]
    for i, (name, _) in enumerate(model["params"]):
        ns_[name] = p[i]

    def sx(text):
        return ca.SX(expr(text, ns_))

    ns_["pi"] = math.pi
    potential = None
    kin = model.get("kinematics")
    if kin is not None:
        M, potential = kinematics(kin, sx, q)
    else:
        M = ca.vertcat(*[ca.horzcat(*[sx(e) for e in row]) for row in model["mass"]])
    if model["coriolis"] is not None:
        C = ca.vertcat(*[ca.horzcat(*[sx(e) for e in row]) for row in model["coriolis"]])
    else:
        # Christoffel symbols of the first kind, derived here by CasADi.
        dM = [ca.jacobian(M[:, :].reshape((n * n, 1)), q[i]).reshape((n, n)) for i in range(n)]
        C = ca.SX(n, n)
        for k in range(n):
            for j in range(n):
                C[k, j] = sum(0.5 * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * dq[i] for i in range(n))
    if kin is not None:
        # the joints' own terms: armature on M's diagonal (constant, so after
        # the Christoffel symbols), viscous damping on C's, and the Coulomb
        # friction f q̇/√(q̇² + w²) as its coefficient f/√(q̇² + w²) of q̇
        for i, link in enumerate(kin["links"]):
            M[i, i] = M[i, i] + sx(link.get("armature", "0"))
            C[i, i] = C[i, i] + sx(link.get("damping", "0"))
            f = sx(link.get("friction", "0"))
            w = sx(link.get("friction_width", "0.5"))
            C[i, i] = C[i, i] + f / ca.sqrt(dq[i] ** 2 + w ** 2)
    if model["gravity"] is not None:
        G = ca.vertcat(*[sx(e) for e in model["gravity"]])
    elif potential is not None:
        G = ca.gradient(potential, q)
    else:
        G = ca.gradient(sx(model["potential"]), q)

    Q, qw = weight_symbols("qw", model["q_weight_kind"], ns)
    R, rw = weight_symbols("rw", model["r_weight_kind"], n)
    x = ca.vertcat(q, dq)
    x_ref = ca.SX.sym("x_ref", ns)
    u = ca.SX.sym("u", n)
    s = ca.SX.sym("s", nr)
    ds = ca.SX.sym("ds", nr)
    S = symmetric(s, ns)

    Minv = ca.solve(M, ca.SX.eye(n))
    A = ca.vertcat(ca.horzcat(ca.SX(n, n), ca.SX.eye(n)), ca.horzcat(ca.SX(n, n), -ca.solve(M, C)))
    B = ca.vertcat(ca.SX(n, n), Minv)
    Rinv = ca.inv(R)
    F = Q - S @ B @ Rinv @ B.T @ S + S @ A + A.T @ S
    Sdot = -F
    sdot = ca.vertcat(*[Sdot[i, j] for i in range(ns) for j in range(i, ns)])
    ctrl = G - Rinv @ B.T @ S @ (x - x_ref)
    xdot = ca.vertcat(dq, ca.solve(M, u - G - C @ dq))

    params = ca.vertcat(p, qw, rw)
    pval = np.concatenate(
        [
            np.array([v for _, v in model["params"]], dtype=float),
            weight_values(model["q_weight_kind"], model["q_weight"]),
            weight_values(model["r_weight_kind"], model["r_weight"]),
        ]
    )
    opts = {"cse": True}
    funcs = {
        "mass_matrix": ca.Function(prefix + "mass_matrix", [params, x], [M], opts),
        "coriolis_matrix": ca.Function(prefix + "coriolis_matrix", [params, x], [C], opts),
        "gravity": ca.Function(prefix + "gravity", [params, x], [G], opts),
        "coriolis_times": ca.Function(prefix + "coriolis_times", [params, x, u], [C @ u], opts),
        "mass_times": ca.Function(prefix + "mass_times", [params, x, u], [M @ u], opts),
        # u is the accelerations q-ddot here
        "inverse_dynamics": ca.Function(prefix + "inverse_dynamics", [params, x, u], [M @ u + C @ dq + G], opts),
        "state_matrices": ca.Function(prefix + "state_matrices", [params, x], [A, B], opts),
        "dynamics": ca.Function(prefix + "dynamics", [params, x, u], [xdot], opts),
        "riccati_rhs": ca.Function(prefix + "riccati_rhs", [params, x, s], [sdot], opts),
        "control": ca.Function(prefix + "control", [params, x, x_ref, s], [ctrl], opts),
    }
    if model.get("jacobians", True):
        funcs |= {
        "riccati_jacobian_s": ca.Function(prefix + "riccati_jacobian_s", [params, x, s], [ca.jacobian(sdot, s)], opts),
        # CasADi's own Jacobian-times-vector (forward mode) of the same sdot
        "riccati_jacobian_s_times": ca.Function(
            prefix + "riccati_jacobian_s_times", [params, x, s, ds], [ca.jtimes(sdot, s, ds)], opts
        ),
        "riccati_jacobian_x": ca.Function(prefix + "riccati_jacobian_x", [params, x, s], [ca.jacobian(sdot, x)], opts),
        "dynamics_jacobian": ca.Function(prefix + "dynamics_jacobian", [params, x, u], [ca.jacobian(xdot, x), ca.jacobian(xdot, u)], opts
        ),
        "control_jacobian": ca.Function(prefix + "control_jacobian", [params, x, x_ref, s], [ca.jacobian(ctrl, x)], opts),
    }
    # exported value name -> (casadi function, output index, its inputs), from
    # the export's list of generated functions (riccati_core::emit::functions)
    views = function_views(model["functions"])
    missing = sorted({f for f, _, _ in views.values()} - set(funcs))
    if missing:
        raise SystemExit(
            f"{model['model']}: the generated functions {', '.join(missing)} have no CasADi "
            "formula in tests/casadi/verify.py build(); add one"
        )
    return funcs, views, pval


# how a generated argument reaches the CasADi functions, which take
# (params, x, ...): q, dq and x are x; the vector v of coriolis_times and
# mass_times, and the accelerations qdd of inverse_dynamics, are u; the
# direction ds of riccati_jacobian_s_times is d
ARG_KIND = {"q": "", "dq": "", "x": "", "u": "u", "v": "u", "qdd": "u", "x_ref": "r", "s": "s", "ds": "d"}


def function_views(functions):
    """{output name: (function, output index, input kind)} of the exported list."""
    views = {}
    for f in functions:
        kind = "x" + "".join(dict.fromkeys(ARG_KIND[a] for a in f["args"]))
        for k, out in enumerate(f["outputs"]):
            views[out] = (f["name"], k, kind)
    return views


def arithmetic(f):
    """Instructions of `f` other than input/output/constant moves."""
    moves = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_ASSIGN}
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) not in moves)


def row_major(v):
    return np.array(ca.DM(v)).reshape(-1)


def check(model):
    funcs, views, pval = build(model)
    worst = {name: (0.0, 0.0, None) for name in views}
    failures = []
    for k, smp in enumerate(model["samples"]):
        args = {"x": [smp["x"]], "xu": [smp["x"], smp["u"]], "xs": [smp["x"], smp["s"]],
                "xrs": [smp["x"], smp["x_ref"], smp["s"]], "xsd": [smp["x"], smp["s"], smp.get("ds")]}
        cache = {}
        for name, (fname, out, kind) in views.items():
            if (fname, kind) not in cache:
                cache[(fname, kind)] = funcs[fname](pval, *args[kind])
            res = cache[(fname, kind)]
            want = row_major(res[out] if isinstance(res, (list, tuple)) else res)
            got = np.array(smp["values"][name], dtype=float)
            if got.shape != want.shape:
                failures.append(f"{name}: shape {got.shape} vs CasADi {want.shape}")
                continue
            diff = np.abs(got - want)
            scale = max(np.max(np.abs(want)), 1e-300)
            rel = diff / scale
            i = int(np.argmax(rel))
            a, r, _ = worst[name]
            if rel[i] > r:
                worst[name] = (max(a, float(np.max(diff))), float(rel[i]), (k, i))
            else:
                worst[name] = (max(a, float(np.max(diff))), r, worst[name][2])
            if rel[i] > TOL:
                failures.append(
                    f"{name}: entry {i} at sample {k} (x = {smp['x']}): generated {got[i]!r}, "
                    f"CasADi {want[i]!r}, relative error {rel[i]:.3e} > {TOL:g}"
                )
    return funcs, worst, failures


def main(argv):
    report_path = None
    files = []
    it = iter(argv)
    for a in it:
        if a == "--report":
            report_path = next(it)
        else:
            files.append(a)
    if not files:
        print(__doc__, file=sys.stderr)
        return 2
    lines = [f"# CasADi cross-check (casadi {ca.__version__})", ""]
    failed = False
    for path in files:
        with open(path) as f:
            model = json.load(f)
        funcs, worst, failures = check(model)
        lines += [
            f"## {model['model']} ({model['source']})",
            "",
            f"{len(model['samples'])} sample states; box: {model['box']}.",
            f"C {'given' if model['coriolis'] is not None else 'derived by CasADi (Christoffel)'}; "
            f"G {'given' if model['gravity'] is not None else 'from the potential (casadi.gradient)'}.",
            "",
            "| function | max abs error | max rel error | verdict |",
            "|---|---|---|---|",
        ]
        for name, (a, r, _) in worst.items():
            lines.append(f"| {name} | {a:.3e} | {r:.3e} | {'ok' if r <= TOL else 'FAIL'} |")
        lines += [
            "",
            "CasADi's `n_instructions()` counts every instruction of its virtual machine, loads of",
            "inputs, constants and stores of outputs included; the last column counts only the",
            "arithmetic and function-call instructions, comparable with the generated code's operations.",
            "",
            "| function | generated ops | CasADi instructions (cse) | CasADi arithmetic instructions |",
            "|---|---|---|---|",
        ]
        for name, f in funcs.items():
            lines.append(
                f"| {name} | {model['op_counts'].get(name, '?')} | {f.n_instructions()} | {arithmetic(f)} |"
            )
        lines.append("")
        if failures:
            failed = True
            lines.append(f"**{len(failures)} failure(s):**")
            lines += [f"- {x}" for x in failures[:50]]
            lines.append("")
    text = "\n".join(lines)
    print(text)
    if report_path:
        with open(report_path, "w") as f:
            f.write(text + "\n")
    if failed:
        print("CasADi verification FAILED", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
