#!/usr/bin/env python3
"""CasADi's generated C for the benchmark (`cargo xtask bench`).

For each exported model (JSON with the model as written, see verify.py), builds
the functions the export marks `benchmarked` exactly as verify.py does
(SX, cse=True), generates C with casadi.CodeGenerator, and writes a small
wrapper with a fixed signature per function:

    void bench_<model>_<function>(const double** arg, double* out);

arg holds the function's inputs in verify.py's order: [params, x, ...], where
params = [model parameters, Q weights, R weights]. Work arrays are allocated
once, at the first call. Prints one line per function: name, n_instructions,
arithmetic instructions.

usage: codegen.py OUT_DIR MODEL.json...
"""

import json
import os
import sys

import casadi as ca

import verify

def main(out_dir, files):
    os.makedirs(out_dir, exist_ok=True)
    for path in files:
        with open(path) as f:
            model = json.load(f)
        name = model["model"]
        funcs, _, _ = verify.build(model, prefix=f"{name}_")
        cg = ca.CodeGenerator(f"{name}_casadi.c", {"with_header": False, "casadi_real": "double"})
        wrap = ["#include <stdlib.h>", "typedef long long int casadi_int;", ""]
        # the functions the benchmark times, from the export's list
        benchmarked = [f["name"] for f in model["functions"] if f["benchmarked"]]
        for fn in benchmarked:
            f = funcs[fn]
            cg.add(f)
            full = f"{name}_{fn}"
            wrap += [
                f"int {full}(const double** arg, double** res, casadi_int* iw, double* w, int mem);",
                f"int {full}_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);",
                f"static double* w_{full} = 0;",
                f"static casadi_int* iw_{full} = 0;",
                f"void bench_{full}(const double** arg, double* out) {{",
                f"  if (!w_{full}) {{",
                "    casadi_int a, r, i, w;",
                f"    {full}_work(&a, &r, &i, &w);",
                f"    w_{full} = (double*)malloc(sizeof(double) * (w + 1));",
                f"    iw_{full} = (casadi_int*)malloc(sizeof(casadi_int) * (i + 1));",
                "  }",
                "  double* res[1] = {out};",
                f"  {full}(arg, res, iw_{full}, w_{full}, 0);",
                "}",
                "",
            ]
            print(f"{name} {fn} {f.n_instructions()} {verify.arithmetic(f)}")
        cg.generate(out_dir + os.sep)
        with open(os.path.join(out_dir, f"{name}_wrap.c"), "w") as f:
            f.write("\n".join(wrap))


if __name__ == "__main__":
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    main(sys.argv[1], sys.argv[2:])
