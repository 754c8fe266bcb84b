"""Mesh-refinement study and cost benchmark of the 3-D FEM (DESIGN §9, issue #6) on the uniform feed.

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
CI runs only the coarsest level, in tests/test_fem3d_uniform.py. Measured (2026-12-13, 2-core VM
shared with two other FreeFEM users, tapered chamber, P2, solve.idp before the 20:58 Anderson change):

  mesh         tetrahedra  velocity DOFs  spin-up steps  wall    gap density  gap pressure  peak      roll force
  5 x 7 x 8     1200        6651           78              47 s  0.56944      22.73 MPa     25.3 MPa  5490 N
  6 x 8 x 10    2100       11115          230             274 s  0.56786      21.85 MPa     40.3 MPa  6201 N
  7 x 10 x 12   4050       20541           42             195 s  0.56779      20.99 MPa     28.8 MPa  5380 N
  8 x 12 x 14   6545       32298          not converged: mass out / in 0.960 -> 0.963 over steps 28-36
  9 x 13 x 16   9120       44253          not converged: mass out / in 0.952 at step 21, 0.913 at 26, falling
  10 x 15 x 18 13860       66069          not converged after 25 min (53 steps: gap density 0.49,
                                          mass out 86 % of in, steps rejected)

Three converged levels (5 x 7 x 8, 6 x 8 x 10, 7 x 10 x 12; ratios 1.205, 1.245 from the tetrahedra):
gap pressure order 0.95, Richardson limit 17.3 MPa; gap density 0.56944 / 0.56786 / 0.56779 (the last
difference, 1.4e-4 relative, is at the spin-up tolerance 1e-3: converged, its "order" 16 means nothing);
peak pressure and roll force are not monotone (6 x 8 x 10 is 40 % / 15 % above its neighbours) and have
no order. These three are not a clean refinement sequence (ratios ~1.2, one level an outlier), and no
finer mesh converges. Why (issue #6): from ~6500 tetrahedra the tapered chamber (z1..z2) keeps
compacting instead of passing the feed on: mass accumulates there (10 x 15 x 18, steps 8 -> 16: chamber
+3.6 g, the dilated roll zone downstream -1.4 g) while the gap density falls. The densest cells sit on the re-entrant
edge where the 37 deg side-wall taper meets the cheek plates (|x| = w_R/2, z = z2, all y), and they
compact more on every finer mesh (spin-up step 16: rho 0.61 / p 13.6 MPa at 7 x 10 x 12, 0.74 / 27 MPa
at 10 x 15 x 18; step 20: 0.72 at 8 x 12 x 14, 0.79 at 9 x 13 x 16). Not the pseudo-time stepping (the
steady state does not depend on it; spinup_far_tolerance 1e-4 follows the same path), not the mesh's
mirror symmetry (9 x 13 x 16, even cell counts, drifts like the others); a C1 fillet of the taper into
the cheek plates (half the taper length) made it worse (8 x 12 x 14: out / in 0.888 at step 33, densest
cells 0.91 on the taper / chamber-wall edge). A softer wall penalty (fem.solver.contact_penalty 100)
halves the edge compaction (step 20: rho 0.62 / 15 MPa) but still stalls (out / in 0.979 from step 46,
12 Picard maps a step instead of 1-2). Frictionless cheek plates (fem.friction_cheek 0) remove it:
8 x 12 x 14 then converges in 50 steps. So the cause is the cheek-plate Coulomb friction where the
cheek plates begin, at that edge. Likely mechanism (not measured directly): the friction's normal
pressure is the penalty reaction (forms.idp DECISION), and the two-sided penalties of both faces pin
u_x = u_z = 0 on the edge, so that reaction concentrates there more on every finer mesh (the softer
penalty's effect fits). With fem.friction_cheek 0 (--overlay):

  mesh         tetrahedra  velocity DOFs  spin-up steps  wall    gap density  gap pressure  peak      roll force
  5 x 7 x 8     1200        6651           35              32 s  0.56917      22.63 MPa     26.4 MPa  5503 N
  7 x 10 x 12   4050       20541           46             145 s  0.56869      21.56 MPa     29.4 MPa  5339 N
  8 x 12 x 14   6545       32298           50             253 s  0.56867      20.04 MPa     29.1 MPa  5256 N
  10 x 15 x 18 13860       66069           56             728 s  0.56876      17.59 MPa     28.6 MPa  5099 N

Ratio 1.5 (5 x 7 x 8, 7 x 10 x 12, 10 x 15 x 18; 1.5, 1.507 from the tetrahedra), all converged: the gap
density converges (0.56917 / 0.56869 / 0.56876, 1.0 % below the balance 0.57447; the differences, 5e-4
and 7e-5, change sign at the spin-up tolerance: no order, converged to ~1e-4); the gap pressure does
not (-1.1, then -4.0 MPa: observed order -3.2; the associated rule's free-outlet section mean keeps
falling, as in 2-D, config/config.yaml fem.cap_flow_rule); the peak pressure is not monotone (+11 %,
-2.8 %; no order); the roll force falls by 3.0 % and then 4.5 % (order -0.9): not converged. (With
8 x 12 x 14, 253 s, 50 steps, as the third level: 0.56867, 20.04 MPa, 29.1 MPa, 5256 N.)
The tables above predate the fix. Since commit 3a42072 the fixed walls' friction normal pressure is
the penalty reaction capped at p + 2/3 q_yield (freefem/compaction3d/forms.idp DECISION), and the
study runs with the scene's cheek friction (0.4). Measured (2-core VM beside one other FreeFEM run,
--ratio 1.5):

  mesh         tetrahedra  velocity DOFs  spin-up steps  wall     gap density  gap pressure  peak      roll force
  5 x 7 x 8     1200        6651           45               43 s  0.56947      22.74 MPa     25.6 MPa  5495 N
  7 x 10 x 12   4050       20541           54              204 s  0.56878      21.63 MPa     28.2 MPa  5306 N
  10 x 15 x 18 13860       66069           90             1071 s  0.56890      17.83 MPa     27.9 MPa  5088 N
  (8 x 12 x 14  6545       32298           71              364 s  0.56884      20.36 MPa     28.2 MPa  5238 N)

All converge (seconds per linear solve 0.083 / 0.58 / 2.7). The gap density converges to ~2e-4, 1.0 %
below the balance 0.57447 (differences 6.9e-4 then -1.1e-4: the sign change is at the spin-up
tolerance, no order). The peak pressure changes by +10 % then -0.8 %. The gap pressure (-1.1, then
-3.8 MPa: observed order -3.0) and the roll force (-3.4 %, then -4.1 %: order -0.35) do not converge
on these meshes, as without cheek friction: the free-outlet section mean of the associated cap flow
keeps falling with refinement (2-D: config/config.yaml fem.cap_flow_rule). Open: that trend.
The oscillating sequences, by Celik et al. 2008's apparent order for s = -1
(convergence.apparent_order, cell-size ratios 1.5 / 1.507): gap density 4.3, peak
pressure 5.3, i.e. the oscillation shrinks by 5.8x (density) and 8.7x (peak) per refinement; the
monotone ones: gap pressure -3.0, roll force -0.32 (growing differences).
Since session 7 the cap is the mean stress p (forms.idp DECISION). Rerun (--ratio 1.5, beside
`make demo` and the CI suite):

  mesh         tetrahedra  velocity DOFs  spin-up steps  wall     gap density  gap pressure  peak      roll force
  5 x 7 x 8     1200        6651           40               44 s  0.56937      22.70 MPa     26.37 MPa 5507 N
  7 x 10 x 12   4050       20541           49              164 s  0.56883      21.45 MPa     29.14 MPa 5338 N
  10 x 15 x 18 13860       66069           60              774 s  0.56878      17.77 MPa     28.49 MPa 5100 N

(0.071 / 0.34 / 2.5 s per linear solve; mass in = out to 0.09 % on all three.) The gap density now
converges monotonically: observed order 5.9, Richardson limit 0.56878, 1.0 % below the balance; its
last difference (5e-5) is at the spin-up tolerance, so the order says "converged", not an asymptotic
rate. The peak pressure oscillates (+10.5 %, -2.2 %): apparent order 3.6 (Celik, s = -1). The gap
pressure (order -2.7) and the roll force (-0.86) still do not converge: the open free-outlet trend.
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
