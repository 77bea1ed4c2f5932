#!/usr/bin/env python3
"""Self-test of verify.py: it must fail, naming function and entry, when one
generated value is off by 1e-8 relative, and pass on the untouched export.

usage: test_verify.py MODEL.json
"""

import copy
import json
import sys

import verify


def main(path):
    with open(path) as f:
        model = json.load(f)
    model["samples"] = model["samples"][:5]
    _, _, failures = verify.check(model)
    assert not failures, failures
    planted = ["riccati_rhs", "control", "coriolis_times", "inverse_dynamics", "riccati_jacobian_s", "dynamics_jacobian.x"]
    # models generated with `jacobians: false` export no Jacobians
    for name in [n for n in planted if n in model["samples"][0]["values"]]:
        bad = copy.deepcopy(model)
        v = bad["samples"][3]["values"][name]
        i = max(range(len(v)), key=lambda k: abs(v[k]))
        v[i] *= 1 + 1e-8
        _, _, failures = verify.check(bad)
        assert any(f.startswith(f"{name}: entry {i} at sample 3") for f in failures), (name, failures)
    print(f"test_verify: {path}: planted errors detected, clean export passes")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
