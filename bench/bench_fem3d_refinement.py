"""Mesh-refinement study and cost benchmark of the 3-D FEM (docs/method.md §9) on the uniform feed.

    python bench/bench_fem3d_refinement.py [--levels 3] [--ratio 1.5] [--element P1b] [--out results/bench/fem3d_refinement.csv]
    python bench/bench_fem3d_refinement.py --mesh 5x7x8 --mesh 6x8x10 --mesh 7x10x12      # explicit meshes
    python bench/bench_fem3d_refinement.py --mesh ... --first-level 2 --previous earlier.csv  # one level per run

Three meshes of the scene uniform-feed-3d, each dividing the cell size in every direction by
--ratio ((inlet_nx - 1), (inlet_ny - 1) and fem.mesh.n_axial multiplied by it and rounded to the
nearest integer; the ratio actually used per direction is recorded), or the meshes given by --mesh
(refinement ratios then from the tetrahedron counts, h ~ N^(-1/3), unequal ratios allowed:
workflow_scripts/convergence.observed_order), run serially (one FreeFEM at a time). With --ratio 1.5
from the scene's 5 x 7 x 8: 5 x 7 x 8, 7 x 10 x 12, 10 x 15 x 18 (inlet_ny - 1 = 13.5 rounded to 14;
even cell counts keep the mesh mirror-symmetric, odd ones do not, which the uniform feed's steady
state does not need). Per level: DOFs, tetrahedra, spin-up steps, nonlinear iterations per step,
seconds per linear solve, wall time, gap density against the 3-D mass balance, mass imbalance, peak
pressure and whether the spin-up converged; with three converged levels the observed order
p = log(|f1 - f2| / |f2 - f3|) / log(ratio) and the Richardson limit. A level that did not converge is recorded
as such (its numbers are no solution; the order is then not reported). --vtk-every N writes
vtk/spinup_NNNN.vtu every N spin-up steps (fem.output.spinup_vtk_every).
``--straight`` runs the chamber without the side-wall taper (the case that converges today).
CI runs only the coarsest level, in tests/test_fem3d_uniform.py. Results (tables for the current
wall-friction model, what converges and what does not): docs/verification.md.
"""
import argparse
import json
import re
import sys
import time
from pathlib import Path

import pandas as pd
from convergence import apparent_order, observed_order

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config
from workflow_scripts.feed.inlet_field import make_feed, write_inlet_velocity
from workflow_scripts.fem.three_d import run_fem3d


def partial_counts(work: Path) -> dict:
    """DOFs, steps and iterations of a run that stopped early (from its log and steps.csv)."""
    out = {}
    log = work / "fem.log"
    if log.exists():
        m = re.search(r"mesh: (\d+) vertices, (\d+) tetrahedra, velocity DOFs (\d+)", log.read_text())
        if m:
            out.update(tetrahedra=int(m.group(2)), velocity_dofs=int(m.group(3)))
    steps = work / "fem" / "run" / "steps.csv"
    if steps.exists() and steps.stat().st_size > 0:
        st = pd.read_csv(steps)
        out.update(spinup_steps=int(len(st)), mean_spinup_iterations=float(st["iterations"].mean()),
                   last_gap_density=float(st["gap_density"].iloc[-1]) if len(st) else float("nan"))
    return out


def level_sizes(level: int, args) -> tuple[int, int, int]:
    """inlet_nx, inlet_ny, n_axial of a level: the coarsest cell counts times ratio^level, rounded,
    or the level-th --mesh NXxNYxNA given."""
    if args.mesh:
        nx, ny, na = (int(v) for v in args.mesh[level].lower().split("x"))
        return nx, ny, na
    f = args.ratio ** level
    return (round((args.inlet_nx - 1) * f) + 1, round((args.inlet_ny - 1) * f) + 1, round(args.n_axial * f))


def run_level(level: int, args) -> dict:
    nx, ny, na = level_sizes(level, args)
    straight = ({"geometry": {"rolls": {"width": 0.06}}, "feed": {"uniform_velocity": 2e-3}}
                if args.straight else {})
    cfg = validate_config(load_config(args.scene, *args.overlay, straight, {
        "fem": {"dimension": 3, "mesh": {"inlet_nx": nx, "inlet_ny": ny, "n_axial": na,
                                         **({"velocity_element_3d": args.element} if args.element else {})},
                "output": {"vtk_every": 0, "spinup_vtk_every": args.vtk_every}, "time": {"mode": "steady", "spinup_max_steps": args.spinup_max_steps}}}))
    work = Path(args.work) / f"level{level}"
    nodes, times, vz, period, meta = make_feed(cfg)
    write_inlet_velocity(work / "inlet_velocity.txt", nodes, times, vz, period, meta)
    row = {"level": level, "inlet_nx": nx, "inlet_ny": ny, "n_axial": na,
           "element": cfg["fem"]["mesh"]["velocity_element_3d"]}
    t0 = time.perf_counter()
    try:
        s = run_fem3d(cfg, work / "inlet_velocity.txt", work / "fem", log=work / "fem.log", require_steady=False)
    except Exception as exc:   # a failed level is a result of the benchmark, recorded with its reason
        lines = str(exc).splitlines()
        reason = next((ln for ln in reversed(lines) if "Error:" in ln), lines[0])
        row.update(failed=reason.strip()[:300], wall_seconds=time.perf_counter() - t0)
        row.update(partial_counts(work))
        return row
    row.update({k: s[k] for k in ("velocity_dofs", "density_dofs", "tetrahedra", "spinup_steps", "spinup_converged",
                                  "nonconverged_steps", "gap_density", "gap_density_mass_balance",
                                  "mass_relative_difference", "gap_pressure_Pa", "peak_pressure_Pa", "roll_force_N",
                                  "linear_solves", "seconds_per_linear_solve")})
    info = (work / "fem" / "run" / "info.txt")
    if info.exists():   # frozen-matrix Picard maps (back substitutions), not in linear_solves
        m = re.search(r"^frozen_maps (\d+)", info.read_text(), re.M)
        row["frozen_maps"] = int(m.group(1)) if m else 0
    row["mean_spinup_iterations"] = sum(s["spinup_iterations_per_step"]) / max(s["spinup_steps"], 1)
    row["wall_seconds"] = time.perf_counter() - t0
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="uniform-feed-3d")
    ap.add_argument("--overlay", action="append", default=[], help="extra YAML overlays")
    ap.add_argument("--levels", type=int, default=3)
    ap.add_argument("--first-level", type=int, default=0)
    ap.add_argument("--ratio", type=float, default=2.0, help="refinement ratio between levels (cell counts rounded)")
    ap.add_argument("--inlet-nx", type=int, default=5, help="coarsest inlet_nx (odd)")
    ap.add_argument("--inlet-ny", type=int, default=7, help="coarsest inlet_ny (odd)")
    ap.add_argument("--n-axial", type=int, default=8, help="coarsest roll-arc layers")
    ap.add_argument("--mesh", action="append", default=[], metavar="NXxNYxNA",
                    help="explicit level meshes (inlet_nx x inlet_ny x n_axial), one per level, instead of "
                         "--ratio; the refinement ratios are then measured (tetrahedra^(1/3))")
    ap.add_argument("--element", choices=["P1", "P1b", "P2"], help="velocity element (default: the config's)")
    ap.add_argument("--spinup-max-steps", type=int, default=300)
    ap.add_argument("--vtk-every", type=int, default=0,
                    help="spin-up steps between vtk/spinup_NNNN.vtu snapshots (0: none)")
    ap.add_argument("--straight", action="store_true",
                    help="chamber without the side-wall taper: rolls as wide as the 6 cm chamber, U = 2 mm/s "
                         "(the case that converges, tests/test_fem3d_uniform.py)")
    ap.add_argument("--previous", action="append", default=[], metavar="CSV",
                    help="--out table of an earlier run whose levels come first (one level per run)")
    ap.add_argument("--work", default="results/bench/fem3d_refinement")
    ap.add_argument("--out", default="results/bench/fem3d_refinement.csv")
    args = ap.parse_args(argv)
    if args.mesh and args.levels > len(args.mesh):
        args.levels = len(args.mesh)
    # rows of levels measured by earlier runs of this script (--out tables), e.g. one level per run
    rows = [r for f in args.previous for r in pd.read_csv(f).to_dict("records")]
    for level in range(args.first_level, args.levels):
        rows.append(run_level(level, args))
        print(json.dumps(rows[-1]), flush=True)
    table = pd.DataFrame(rows)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False)
    ok = "spinup_converged" in table and len(rows) >= 3 and bool(table["spinup_converged"].fillna(False).all())
    if ok:
        if args.mesh:
            # explicit meshes: the cell-size ratios h_i / h_(i+1) = (N_(i+1) / N_i)^(1/3) of the
            # tetrahedron counts N (the representative cell size of Celik et al. 2008)
            n = table["tetrahedra"].astype(float).to_numpy()[-3:]
            r12, r23 = (n[1] / n[0]) ** (1 / 3), (n[2] / n[1]) ** (1 / 3)
        else:
            # the cell-size ratio of the axial direction (rounding makes the others differ slightly)
            r12 = r23 = float(table["n_axial"].iloc[-1] / table["n_axial"].iloc[-2])
        print(f"refinement ratios {r12:.4f}, {r23:.4f}")
        for key in ("gap_pressure_Pa", "peak_pressure_Pa", "gap_density", "roll_force_N"):
            p, lim = observed_order(*table[key].iloc[-3:], ratio=r12, ratio23=r23)
            pa, kind = apparent_order(*table[key].iloc[-3:], ratio=r12, ratio23=r23)
            if kind == "monotone":
                print(f"{key}: observed order {p:.2f}, Richardson limit {lim:.6g}")
            else:   # Celik 2008: report the oscillation's apparent order, flagged, with no limit
                print(f"{key}: {kind}, apparent order {pa:.2f} (Celik 2008; no Richardson limit), "
                      f"last change {abs(table[key].iloc[-1] - table[key].iloc[-2]):.3g}")
    else:
        print("observed order not reported: not every level reached a converged steady state")
    print(table.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
