"""Time-step study of the 3-D FEM's periodic run, on the uniform-feed scene's mesh.

    python bench/bench_fem3d_timestep.py [--steps-per-period 25 50] [--amplitude 0.5] [--out results/bench/fem3d_timestep.csv]

The uniform-feed-3d scene (tapered chamber, coarsest mesh) fed by the analytic rotating lobe
(feed.source analytic, docs/method.md §8) of the same mean velocity, so the spin-up reaches the uniform
feed's steady state (the lobe's period mean is uniform) and the periodic run then carries the
screw-period variation across the width. One run per time step T_S / n (n from --steps-per-period),
each in fem.time.mode periodic: spin-up, transient screw periods until the gap series repeat
(fem.time.periodic_tolerance), one recorded period. Per run: transient periods needed, steps, Picard
maps per step, wall time, the recorded period's mass imbalance and, from the recorded tables
(gap_period_metrics), the period-mean gap density, the peak gap pressure, the roll force and the
snake's size: max over x of the peak-to-peak over the period of the gap density rho(x, t) (the
static across-width profile, lower at the cheek plates, is reported apart). The relative change
between consecutive time steps is the time-discretisation error estimate of the coarser (the
density step is first-order implicit: the change between T/n and T/2n is about the error of T/n).
Runs serially (one FreeFEM at a time).

Results (transient periods, mass imbalance and the time-step error of each recorded quantity):
docs/verification.md.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config
from workflow_scripts.feed.inlet_field import (
    make_feed,
    screw_period,
    write_inlet_velocity,
)
from workflow_scripts.fem.three_d import run_fem3d


def gap_period_metrics(gap: pd.DataFrame, steps: pd.DataFrame) -> dict:
    """Period means and the snake's size from a recorded period's gap table (time, x, rho, p_top, p_bottom) and steps table.

    The width-mean gap density is the steps table's face mean (gap_density); the snake is the
    screw-driven part of rho(x, t): max over x of the peak-to-peak over the period of rho(x, .), so
    the static across-width profile (lower density at the cheek plates) does not count.
    """
    record = steps[steps["phase"] == "record"]
    pressure = np.maximum(gap["p_top"].to_numpy(), gap["p_bottom"].to_numpy())
    rho_xt = gap.pivot_table(index="time", columns="x", values="rho")
    return {"period_mean_gap_density": float(record["gap_density"].mean()),
            "peak_gap_pressure_Pa": float(pressure.max()),
            "snake_amplitude": float((rho_xt.max() - rho_xt.min()).max()),
            "width_density_range": float((rho_xt.max(axis=1) - rho_xt.min(axis=1)).max()),
            "recorded_steps": int(len(record))}


def run_time_step(n: int, args) -> dict:
    base = load_config(args.scene)
    period = screw_period(base)
    overlay = {"feed": {"source": "analytic",
                        "analytic": {"mean_velocity": float(base["feed"]["uniform_velocity"]),
                                     "amplitude": args.amplitude}},
               "fem": {"time": {"mode": "periodic", "step": period / n, "screw_periods": 1,
                                "max_transient_periods": args.max_transient_periods,
                                "transient_settle_step": args.settle_step},
                       "output": {"vtk_every": 0}}}
    cfg = validate_config(load_config(args.scene, overlay))
    work = Path(args.work) / f"n{n}"
    nodes, times, vz, feed_period, meta = make_feed(cfg)
    write_inlet_velocity(work / "inlet_velocity.txt", nodes, times, vz, feed_period, meta)
    row = {"steps_per_period": n, "time_step_s": period / n, "settle_step_s": args.settle_step}
    t0 = time.perf_counter()
    try:
        s = run_fem3d(cfg, work / "inlet_velocity.txt", work / "fem", log=work / "fem.log", echo=args.echo)
    except Exception as exc:   # a run that fails is a result of the study: record it, go on
        row.update(converged=False, error=str(exc).splitlines()[0][:300], wall_s=time.perf_counter() - t0)
        return row
    row.update(converged=True, wall_s=time.perf_counter() - t0, settle_steps=s["settle_steps"],
               transient_periods=s["transient_periods"], transient_steps=s["transient_steps"],
               iterations_per_step=float(np.mean(s["nonlinear_iterations_per_step"])),
               transient_nonconverged_steps=s["transient_nonconverged_steps"],
               periodic_density_change=s["periodic_density_change"],
               periodic_pressure_change=s["periodic_pressure_change"],
               period_mass_imbalance=float(np.max(s["period_mass_relative_difference"])),
               gap_density_mass_balance=s["gap_density_mass_balance"],
               roll_force_N=s["roll_force_N"])
    row.update(gap_period_metrics(pd.read_csv(work / "fem" / "gap.csv"), pd.read_csv(work / "fem" / "run" / "steps.csv")))
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="uniform-feed-3d")
    ap.add_argument("--steps-per-period", type=int, nargs="+", default=[25, 50])
    ap.add_argument("--amplitude", type=float, default=0.5, help="feed.analytic.amplitude of the lobe")
    ap.add_argument("--max-transient-periods", type=int, default=30)
    ap.add_argument("--settle-step", type=float, default=0.0,
                    help="fem.time.transient_settle_step [s]: settling pass under the mean feed first (0: none)")
    ap.add_argument("--work", default="results/bench/fem3d_timestep")
    ap.add_argument("--out", default="results/bench/fem3d_timestep.csv")
    ap.add_argument("--echo", action="store_true", help="stream FreeFEM's progress")
    args = ap.parse_args(argv)
    rows = []
    for n in args.steps_per_period:
        row = run_time_step(n, args)
        print(json.dumps(row), flush=True)
        rows.append(row)
    table = pd.DataFrame(rows)
    for key in ("period_mean_gap_density", "peak_gap_pressure_Pa", "snake_amplitude", "roll_force_N"):
        if key in table:
            table[f"{key}_change"] = table[key].pct_change().abs()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False)
    print(table.to_string(index=False))
    return 0 if table.get("converged", pd.Series([False])).all() else 1


if __name__ == "__main__":
    sys.exit(main())
