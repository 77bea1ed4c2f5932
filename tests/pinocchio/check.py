#!/usr/bin/env python3
"""Pinocchio cross-check of the generated rigid-body dynamics.

For every exported model (JSON written by `verify export`, the same files the
CasADi check reads) that has a `kinematics` block, Pinocchio computes

    M(q)      pinocchio.crba (upper triangle, symmetrised)
    C(q, v)   pinocchio.computeCoriolisMatrix
    G(q)      pinocchio.computeGeneralizedGravity
    tau       pinocchio.rnea(q, v, a) with a = the generated dynamics' q-ddot for u
    tau_u     pinocchio.rnea(q, v, u), the sample's u taken as q-ddot

and compares them with the generated `mass_matrix`, `coriolis_matrix`,
`gravity`, `dynamics` and `inverse_dynamics` at every exported sample state
(240 per model): relative error (entry error / largest entry of that output)
<= 1e-9; rnea(q, v, a) must give back the input torque u, and the generated
inverse_dynamics(q, v, u) must be tau_u, each relative to the largest of
|M||a| + |C||v| + |G| and the torque (the size of the terms it sums: with an
ill-conditioned M, |a| is large and so is the rounding of M a).

Two Pinocchio models per arm, where available:
- `urdf`: the original URDF file (arm-models/urdf/), loaded by Pinocchio's
  own parser, joints off the imported chain locked at zero
  (pinocchio.buildReducedModel). This checks the importer (chain, merged
  fixed links, frames) as well as the derivation.
- `kinematics`: built joint by joint with Pinocchio's API from the exported
  kinematics block (DH or URDF convention), parameters at their defaults.
  This covers the DH models (PUMA 560, SCARA), which have no URDF.

usage: check.py [--report FILE] [--models DIR] [--arm MODEL=ARM_FILE] [--urdf MODEL=URDF] MODEL.json...
"""

import json
import math
import os
import re
import sys

import numpy as np
import pinocchio as pin

TOL = 1e-9


def value(text, env):
    """An arm-language constant expression as a float."""
    src = text.replace("^", "**")
    ns = dict(env)
    ns.update({"pi": math.pi, "sin": math.sin, "cos": math.cos, "tan": math.tan,
               "exp": math.exp, "ln": math.log, "sqrt": math.sqrt})
    return float(eval(src, {"__builtins__": {}}, ns))  # noqa: S307 - our own model text


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def se3(r=None, p=None):
    return pin.SE3(np.eye(3) if r is None else r, np.zeros(3) if p is None else np.array(p, dtype=float))


def model_from_kinematics(model):
    """A Pinocchio model built from the exported kinematics block."""
    env = {name: v for name, v in model["params"]}
    k = model["kinematics"]
    v = lambda t: value(t, env)  # noqa: E731
    pm = pin.Model()
    pm.gravity.linear = np.array([v(t) for t in k["gravity"]])
    pm.gravity.angular = np.zeros(3)
    parent = 0
    post_prev = se3()  # fixed transform after the previous joint's motion
    for i, link in enumerate(k["links"]):
        rev = link["joint"] == "revolute"
        if k["convention"] == "urdf":
            xyz = [v(t) for t in link["xyz"]]
            r, p_, y = [v(t) for t in link["rpy"]]
            placement = se3(rz(y) @ ry(p_) @ rx(r), xyz)
            axis = np.array([v(t) for t in link["axis"]])
            post = se3()
        else:
            a, alpha, d, theta = [v(t) for t in link["dh"]]
            axis = np.array([0.0, 0.0, 1.0])
            if k["convention"] == "dh_standard":
                placement = post_prev * se3(rz(theta))
                post = se3(None, [0, 0, d]) * se3(None, [a, 0, 0]) * se3(rx(alpha))
            else:
                placement = post_prev * se3(rx(alpha)) * se3(None, [a, 0, 0]) * se3(rz(theta))
                post = se3(None, [0, 0, d])
        joint = pin.JointModelRevoluteUnaligned(axis) if rev else pin.JointModelPrismaticUnaligned(axis)
        jid = pm.addJoint(parent, joint, placement, f"j{i + 1}")
        m = v(link["mass"])
        com = np.array([v(t) for t in link["com"]])
        ixx, ixy, ixz, iyy, iyz, izz = [v(t) for t in link["inertia"]]
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        body = pin.Inertia(m, post.rotation @ com + post.translation, post.rotation @ inertia @ post.rotation.T)
        pm.appendBodyToJoint(jid, body, se3())
        parent = jid
        post_prev = post
    return pm


def urdf_source(models_dir, name, arm=None, urdf=None):
    """(URDF path, tip, URDF joint names) from an imported arm file's header.

    `arm` (the arm file) and `urdf` override where they are looked for: by
    default `models_dir/<name>.rs` and, for its header's file name, the
    `urdf/` directory beside `models_dir`."""
    path = arm or os.path.join(models_dir, f"{name}.rs")
    if not os.path.exists(path):
        if urdf is not None:
            raise SystemExit(f"{name}: --urdf given but its arm file {path} does not exist")
        return None
    with open(path) as f:
        head = f.read(4000)
    if "Imported by `cargo xtask import-urdf" not in head:
        if urdf is not None:
            raise SystemExit(f"{path}: --urdf given but the arm file was not made by `cargo xtask import-urdf` "
                             "(its header names the URDF joints of q1..qn)")
        return None
    m = re.search(r"import-urdf (\S+)((?: --\S+ \S+)*)`", head)
    j = re.search(r"Joints q1\.\.q\d+ are the URDF joints ([^\n]+)\.\n", head)
    if not m or not j:
        # an imported arm whose header cannot be read must not skip its check
        raise SystemExit(f"{path}: the import header cannot be parsed")
    flags = m.group(2).split()
    tip = dict(zip(flags[::2], flags[1::2])).get("--tip")
    if urdf is None:
        urdf = os.path.join(os.path.dirname(models_dir.rstrip("/")), "urdf", m.group(1))
    return urdf, tip, [s.strip() for s in j.group(1).split(",")]


def model_from_urdf(urdf, joints):
    full = pin.buildModelFromUrdf(urdf)
    keep = set(joints)
    lock = [jid for jid in range(1, full.njoints) if full.names[jid] not in keep]
    reduced = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    names = list(reduced.names)[1:]
    if names != joints:
        raise SystemExit(f"{urdf}: Pinocchio's joint order {names} differs from the arm's {joints}")
    return reduced, [full.names[j] for j in lock]


def compare(pm, model):
    n = len(model["joints"])
    if pm.nv != n:
        raise SystemExit(f"{model['model']}: Pinocchio model has nv={pm.nv}, expected {n}")

    def config(q):
        """Pinocchio's configuration vector: a continuous joint is (cos q, sin q)."""
        out = np.zeros(pm.nq)
        for j in pm.joints[1:]:
            if j.nq == 2 and j.nv == 1:
                out[j.idx_q:j.idx_q + 2] = [math.cos(q[j.idx_v]), math.sin(q[j.idx_v])]
            elif j.nq == j.nv:
                out[j.idx_q:j.idx_q + j.nq] = q[j.idx_v:j.idx_v + j.nv]
            else:
                raise SystemExit(f"{model['model']}: unsupported Pinocchio joint {j.shortname()}")
        return out
    # The joints' own terms. Armature: Pinocchio's `armature` (crba and rnea
    # add it to the diagonal). Viscous damping: not in Pinocchio's rigid-body
    # algorithms (its `damping` field is descriptive), so D v is added here to
    # C v and to rnea's torque.
    env = {name: val for name, val in model["params"]}
    links = model["kinematics"]["links"]
    armature = np.array([value(l.get("armature", "0"), env) for l in links])
    damping = np.array([value(l.get("damping", "0"), env) for l in links])
    # Coulomb friction, smoothed: f v/√(v² + w²) (Pinocchio's `friction`
    # field is not used by its algorithms either): added to C v and to rnea
    friction = np.array([value(l.get("friction", "0"), env) for l in links])
    width = np.array([value(l.get("friction_width", "0.01"), env) for l in links])
    pm.armature = armature
    data = pm.createData()
    worst = {"mass_matrix": 0.0, "coriolis_matrix": 0.0, "gravity": 0.0, "rnea(q, v, a) = u": 0.0,
             "inverse_dynamics = rnea": 0.0}
    failures = []
    for k, smp in enumerate(model["samples"]):
        x = np.array(smp["x"])
        q, v = config(x[:n]), x[n:]
        u = np.array(smp["u"])
        vals = smp["values"]
        M = pin.crba(pm, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        smooth = friction / np.sqrt(v ** 2 + width ** 2)
        C = pin.computeCoriolisMatrix(pm, data, q, v).copy() + np.diag(damping) + np.diag(smooth)
        G = pin.computeGeneralizedGravity(pm, data, q).copy()
        a = np.array(vals["dynamics"])[n:]
        tau = pin.rnea(pm, data, q, v, a).copy() + damping * v + smooth * v
        # the generated inverse_dynamics at the sample's u as q-ddot
        tau_u = pin.rnea(pm, data, q, v, u).copy() + damping * v + smooth * v
        # each torque with the accelerations it was formed from (None: an
        # output compared entry by entry)
        pairs = {
            "mass_matrix": (np.array(vals["mass_matrix"]), M.reshape(-1), None),
            "coriolis_matrix": (np.array(vals["coriolis_matrix"]), C.reshape(-1), None),
            "gravity": (np.array(vals["gravity"]), G, None),
            "rnea(q, v, a) = u": (u, tau, a),
            "inverse_dynamics = rnea": (np.array(vals["inverse_dynamics"]), tau_u, u),
        }
        for name, (got, want, acc) in pairs.items():
            scale = max(np.max(np.abs(want)), 1e-300)
            if acc is not None:
                # u = M a + C v + G sums terms much larger than u when M is
                # ill-conditioned (a light wrist after a heavy torso: |a| is
                # large): a 1e-13 difference in M is then a 1e-9 one in u.
                # The residual is measured against the size of those terms
                # (a backward error), which is what the derivation controls.
                terms = np.abs(M) @ np.abs(acc) + np.abs(C) @ np.abs(v) + np.abs(G)
                scale = max(scale, float(np.max(terms)))
            rel = np.abs(got - want) / scale
            i = int(np.argmax(rel))
            worst[name] = max(worst[name], float(rel[i]))
            if rel[i] > TOL:
                failures.append(f"{name}: entry {i} at sample {k}: generated {got[i]!r}, Pinocchio {want[i]!r}, "
                                f"relative error {rel[i]:.3e} > {TOL:g}")
    return worst, failures


def main(argv):
    report_path, models_dir, files = None, "arm-models/src", []
    arms, urdfs = {}, {}
    it = iter(argv)
    for a in it:
        if a == "--report":
            report_path = next(it)
        elif a == "--models":
            models_dir = next(it)
        elif a in ("--arm", "--urdf"):
            name, sep, path = next(it, "").partition("=")
            if not sep or not name or not path:
                raise SystemExit(f"{a} takes MODEL=PATH")
            (arms if a == "--arm" else urdfs)[name] = path
        else:
            files.append(a)
    if not files:
        print(__doc__, file=sys.stderr)
        return 2
    lines = [f"# Pinocchio cross-check (pinocchio {pin.__version__})", "",
             f"Relative error per output and state: |generated - Pinocchio| / max |Pinocchio|; limit {TOL:g}.", "",
             "| model | Pinocchio model | states | M | C | G | rnea(q, v, a) = u | inverse_dynamics = rnea | verdict |",
             "|---|---|---|---|---|---|---|---|---|"]
    failed = False
    checked = 0
    notes = []
    for path in files:
        with open(path) as f:
            model = json.load(f)
        if model.get("kinematics") is None:
            notes.append(f"- {model['model']}: M, C, G typed in (no kinematic description): not checked here.")
            continue
        variants = [("kinematics", model_from_kinematics(model))]
        src = urdf_source(models_dir, model["model"], arms.get(model["model"]), urdfs.get(model["model"]))
        if src is not None:
            urdf, tip, joints = src
            pm, locked = model_from_urdf(urdf, joints)
            payload_note = ""
            # a URDF has no gravity: the arm's (--gravity of the import) is Pinocchio's
            env = {name: v for name, v in model["params"]}
            pm.gravity.linear = np.array([value(t, env) for t in model["kinematics"]["gravity"]])
            if "payload" in model:
                # the payload attached by Pinocchio itself: a point mass at
                # `offset` in the URDF frame `frame`, on that frame's joint
                pl = model["payload"]
                fid = pm.getFrameId(pl["frame"])
                if fid >= len(pm.frames):
                    raise SystemExit(f"{model['model']}: no frame `{pl['frame']}` in {urdf}")
                f = pm.frames[fid]
                at = f.placement * se3(None, pl["offset"])
                pm.appendBodyToJoint(f.parentJoint, pin.Inertia(pl["mass"], at.translation, np.zeros((3, 3))), se3())
                payload_note = f" + {pl['mass']} kg at {pl['offset']} of `{pl['frame']}`"
            label = f"urdf `{os.path.basename(urdf)}`" + payload_note
            if len(locked) > 4:
                label += f" ({len(locked)} joints off the chain locked: {', '.join(locked[:3])}, …)"
            elif locked:
                label += f" (locked: {', '.join(locked)})"
            variants.insert(0, (label, pm))
        for label, pm in variants:
            worst, failures = compare(pm, model)
            checked += 1
            ok = not failures
            failed |= not ok
            lines.append(f"| {model['model']} | {label} | {len(model['samples'])} | "
                         + " | ".join(f"{worst[k]:.1e}" for k in worst) + f" | {'ok' if ok else 'FAIL'} |")
            if failures:
                notes.append(f"- **{model['model']} vs {label}: {len(failures)} failure(s)**")
                notes += [f"  - {x}" for x in failures[:10]]
    lines += [""] + notes
    text = "\n".join(lines)
    print(text)
    if report_path:
        with open(report_path, "w") as f:
            f.write(text + "\n")
    if checked == 0:
        # typed-in M, C, G only: nothing for Pinocchio to check, which the
        # report says; the CasADi check covers them
        print("no model with a kinematics block was given: nothing to check against Pinocchio",
              file=sys.stderr)
        return 0
    if failed:
        print("Pinocchio verification FAILED", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
