"""Cost of the DPC material: Python stress update, FreeFEM stress update, closed-die cases.

    python bench/bench_dpc.py [--out bench/results/dpc.json]

Prints (and writes) wall times per elastic and per plastic update in Python and in FreeFEM (the
compiled return of freefem/plugins/dpc_return.cpp, per point over a field of 2000 points), the
Python closed-die path per step, and the FreeFEM closed-die case against its step count with its
error against the step-converged Python curve (run time against error, docs/method.md §9).
"""
import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from workflow_scripts.common.config import REPO_ROOT, load_config
from workflow_scripts.common.freefem import run_freefem, write_params_idp
from workflow_scripts.common.validation import validate_config
from workflow_scripts.materials import die as materials_stage
from workflow_scripts.materials import dpc

N_POINTS = 2000
BENCH_EDP = """
include "params.idp"
include "common/dpc.idp"
mesh Th = square({n}, 1);
fespace dpcSpace(Th, P0);
include "common/dpc_return.idp"
dpcSyz = 0; dpcSzx = 0; dpcEzz = 0; dpcEyz = 0; dpcEzx = 0;
real t0 = clock();
for (int i = 0; i < 20; ++i) {{
  dpcSxx = -1e5; dpcSyy = -2e5; dpcSzz = -1.5e5; dpcSxy = 0; dpcRho = 0.5;
  dpcExx = 0; dpcEyy = -1e-5; dpcExy = 0;
  dpcStressUpdateFields();
}}
cout << "ELASTIC " << (clock() - t0) / (20 * Th.nt) << endl;
t0 = clock();
for (int i = 0; i < 20; ++i) {{
  dpcSxx = -1e6; dpcSyy = -2e6; dpcSzz = -1.5e6; dpcSxy = 3e5; dpcSzx = 1e5; dpcRho = 0.45;
  dpcExx = -0.01; dpcEyy = -0.03; dpcExy = 0.004;
  dpcStressUpdateFields();
}}
cout << "PLASTIC " << (clock() - t0) / (20 * Th.nt) << endl;
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    mat = dpc.load_material(REPO_ROOT / "config" / "materials" / "mcc_ph101.yaml")
    cfg = validate_config(load_config())
    res = {}
    s0 = np.diag([-1e5, -2e5, -1.5e5])
    t = time.perf_counter()
    for _ in range(200):
        dpc.stress_update(mat, s0, np.diag([0, -1e-5, 0]), 0.5)
    res["python_elastic_update_s"] = (time.perf_counter() - t) / 200
    s1 = np.array([[-1e6, 3e5, 1e5], [3e5, -2e6, 0], [1e5, 0, -1.5e6]])
    d1 = np.array([[-0.01, 0.004, 0], [0.004, -0.03, 0], [0, 0, 0]])
    t = time.perf_counter()
    for _ in range(50):
        dpc.stress_update(mat, s1, d1, 0.45)
    res["python_plastic_update_s"] = (time.perf_counter() - t) / 50
    t = time.perf_counter()
    dpc.integrate_closed_die(mat, 0.3, 0.8, 300)
    res["python_die_path_per_step_s"] = (time.perf_counter() - t) / 300
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        write_params_idp(tmp / "params.idp", dpc.material_freefem_params(mat))
        (tmp / "bench.edp").write_text(BENCH_EDP.format(n=N_POINTS // 2))
        out = run_freefem(tmp / "bench.edp", tmp)
        for line in out.splitlines():
            if line.startswith(("ELASTIC", "PLASTIC")):
                key, val = line.split()
                res[f"freefem_{key.lower()}_update_s"] = float(val)
        cases = []
        for steps in (25, 50, 100, 200):
            die = dict(materials_stage.die_settings(cfg), steps=steps)
            t = time.perf_counter()
            ff = materials_stage.run_die_freefem(mat, die, tmp / f"die{steps}.csv", workdir=tmp / f"die{steps}")
            wall = time.perf_counter() - t
            _, stats = materials_stage.compare_die(ff, mat, 0.3, 0.8)
            cases.append({"steps": steps, "wall_s": wall,
                          "axial_vs_same_step_python": stats["axial_max_rel_error"],
                          "axial_vs_converged": stats["axial_max_rel_error_vs_converged"],
                          "axial_vs_converged_above_1.05rho0": stats["axial_max_rel_error_vs_converged_above_1.05_rho_start"]})
            print(cases[-1], flush=True)
        res["freefem_die_cases"] = cases
    print(json.dumps(res, indent=2))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
