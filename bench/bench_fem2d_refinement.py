"""Mesh-refinement study of the plane-strain FEM (docs/method.md §9): roll pressure at the gap and gap density
on three meshes, each dividing the element size by --ratio (inlet_ny - 1 and fem.mesh.n_axial scaled),
and the observed order p = log(|f1 - f2| / |f2 - f3|) / log(ratio) with the Richardson limit.

The peak roll pressure is at the narrowest gap; its refinement measure is the gap pressure (the section
mean of -sigma_yy over the gap, summary key gap_pressure_Pa, freefem/plane_strain/output.idp). The
pointwise maximum of the roll profile (peak_pressure_Pa) is recorded too: it is one corner value of
a P0 stress and moves by +-2 % between meshes without an order. The spin-up runs to a tighter mass
balance than the scenes (--spinup-tolerance, default 2e-4 against 1e-3) so that the level-to-level
differences are not at the level of the stopping test.

    python bench/bench_fem2d_refinement.py [--scene uniform-feed] [--levels 3] [--out results/bench/fem2d_refinement.csv]
    python bench/bench_fem2d_refinement.py --inlet-ny 9 --n-axial 12 --ratio 1.5   # 9x12, 13x18, 19x27
    python bench/bench_fem2d_refinement.py --model dpc --ratio 1.5 --levels 4     # 11x16 ... 34x54, elastoplastic

Runs serially (one FreeFEM at a time); wall time, DOFs, iterations and convergence flags are
recorded per level, so a level whose spin-up did not reach mass balance is visible in the table
(its numbers are not a converged solution and the order is then reported as not meaningful).
The quantities are those of the spin-up's steady state (the uniform-feed scene runs fem.time.mode
steady), because the recorded physical-time run leaves it (tests/test_fem2d_steady.py).
The default sequence is 9 x 12, 13 x 18, 19 x 27 (ratio 1.5): 7 x 8 is too coarse (its spin-up
leaves (0, 1)) and 41 x 64 takes more than 8 minutes. Results: docs/verification.md.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import pandas as pd
from convergence import apparent_order, observed_order

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config
from workflow_scripts.feed.inlet_field import make_feed, write_inlet_velocity
from workflow_scripts.fem.solve import run_fem


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="uniform-feed")
    ap.add_argument("--overlay", action="append", default=[], help="extra YAML overlays")
    ap.add_argument("--levels", type=int, default=3)
    ap.add_argument("--ratio", type=float, default=2.0,
                    help="refinement ratio between levels (inlet_ny - 1 and n_axial scale by it; must stay integers)")
    ap.add_argument("--inlet-ny", type=int, default=11, help="coarsest inlet_ny (odd)")
    ap.add_argument("--n-axial", type=int, default=16, help="coarsest roll-arc segments")
    ap.add_argument("--feed-velocity", type=float, default=2e-3, help="m/s uniform feed (rho_gap 0.573)")
    ap.add_argument("--spinup-max-steps", type=int, default=600)
    ap.add_argument("--spinup-tolerance", type=float, default=2e-4,
                    help="fem.time.spinup_tolerance of every level (scenes: 1e-3)")
    ap.add_argument("--model", choices=("barotropic", "dpc"), default="barotropic",
                    help="fem.model; dpc runs fem.time.mode steady from an empty nip (fem.time.prefill_nip off)")
    ap.add_argument("--work", default="results/bench/fem2d_refinement")
    ap.add_argument("--out", default="results/bench/fem2d_refinement.csv")
    args = ap.parse_args(argv)
    rows = []
    for level in range(args.levels):
        fy, fa = (args.inlet_ny - 1) * args.ratio ** level, args.n_axial * args.ratio ** level
        if abs(fy - round(fy)) > 1e-9 or abs(fa - round(fa)) > 1e-9:
            raise SystemExit(f"--ratio {args.ratio}: level {level} needs inlet_ny - 1 = {fy:g} and n_axial = {fa:g}, "
                             "not integers; choose coarsest sizes divisible by the ratio's denominator")
        ny, na = int(round(fy)) + 1, int(round(fa))
        model = ({"model": "dpc", "time": {"mode": "steady", "prefill_nip": False},
                  "dpc": {"max_steps": 10 * args.spinup_max_steps}} if args.model == "dpc" else {})
        cfg = validate_config(load_config(args.scene, *args.overlay, {
            "feed": {"source": "uniform", "uniform_velocity": args.feed_velocity},
            "fem": {"dimension": 2, "mesh": {"inlet_ny": ny, "n_axial": na}, "output": {"vtk_every": 0},
                    "time": {"screw_periods": 0.04, "spinup_max_steps": args.spinup_max_steps,
                             "spinup_tolerance": args.spinup_tolerance}}}, {"fem": model}))
        work = Path(args.work) / f"level{level}"
        nodes, times, vz, period, meta = make_feed(cfg)
        write_inlet_velocity(work / "inlet_velocity.txt", nodes, times, vz, period, meta)
        t0 = time.perf_counter()
        s = run_fem(cfg, work / "inlet_velocity.txt", work / "fem", require_steady=False)
        rows.append({"level": level, "inlet_ny": ny, "n_axial": na, "velocity_dofs": s["velocity_dofs"],
                     "gap_pressure_Pa": s["gap_pressure_Pa"], "peak_pressure_Pa": s["peak_pressure_Pa"],
                     "gap_density": s["gap_density"], "roll_force_per_width_N_per_m": s["roll_force_per_width_N_per_m"],
                     "mass_relative_difference": s["mass_relative_difference"],
                     "spinup_converged": s["spinup_converged"], "nonconverged_steps": s["nonconverged_steps"],
                     "mean_iterations": sum(s["nonlinear_iterations_per_step"]) / max(s["steps"], 1),
                     "spinup_steps": s["spinup_steps"],
                     "mean_spinup_iterations": sum(s["spinup_iterations_per_step"]) / max(s["spinup_steps"], 1),
                     "nip_angle_deg": s["nip_angle_deg"], "neutral_angle_deg": s["neutral_angle_deg"],
                     "seconds_per_linear_solve": s["seconds_per_linear_solve"],
                     "wall_seconds": time.perf_counter() - t0})
        print(json.dumps(rows[-1]), flush=True)
    table = pd.DataFrame(rows)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False)
    if len(rows) >= 3:
        converged = bool(table["spinup_converged"].all() and (table["nonconverged_steps"] == 0).all())
        for key in ("gap_pressure_Pa", "gap_density", "roll_force_per_width_N_per_m", "peak_pressure_Pa",
                    "neutral_angle_deg"):
            f1, f2, f3 = table[key].iloc[-3:]
            p, lim = observed_order(f1, f2, f3, ratio=args.ratio)
            p_app, kind = apparent_order(f1, f2, f3, ratio=args.ratio)
            print(f"{key}: {kind}, apparent order {p_app:.3g}, finest-pair change {(f3 - f2) / f2:+.2%}, "
                  f"Richardson limit {lim:.6g}" + ("" if converged else "  (NOT meaningful: some level did not converge)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
