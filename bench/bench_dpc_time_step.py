"""Run time against error of the elastoplastic plane-strain FEM's step (fem.model dpc): the steady
uniform feed of the uniform-feed-dpc scene on one mesh, solved

* in local pseudo-time (fem.time.mode steady) at a ladder of fem.dpc.cfl (cell transits per step), and
* in physical time (fem.time.mode periodic: settling under the feed, then one recorded screw period)
  at a ladder of fem.time.step,

and, for the cost, the barotropic model on the same grid in physical time. For each run: the gap
Courant number (roll speed x step / gap cell), the steps and seconds (per step, per screw period for
physical time), and the steady gap density, gap pressure, peak pressure and roll force with their
change from the finest rung of their ladder. One run each, in sequence (the ratios are of one
machine's one run).

    python bench/bench_dpc_time_step.py                      # ~6 min on 2 cores
    python bench/bench_dpc_time_step.py --steps 0.0125 0.00625 --cfl 0.1 --out results/bench/dpc_time_step
"""
import argparse
import json
import sys
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from workflow_scripts.common.config import load_config  # noqa: E402
from workflow_scripts.common.validation import dpc_gap_courant, validate_config  # noqa: E402
from workflow_scripts.feed.inlet_field import make_feed, screw_period, write_inlet_velocity  # noqa: E402
from workflow_scripts.fem.plane_strain import FemError, run_fem2d  # noqa: E402

QUANTITIES = ("gap_density", "gap_pressure_Pa", "peak_pressure_Pa", "roll_force_per_width_N_per_m")


def config(mesh: tuple[int, int], pattern: str, fem: dict) -> dict:
    """The uniform-feed-dpc config on ``mesh`` (inlet_ny, n_axial) with ``fem`` overrides."""
    return validate_config(load_config("uniform-feed-dpc", {"scene": "bench-dpc-time-step", "fem": {
        **fem, "mesh": {"inlet_ny": mesh[0], "n_axial": mesh[1], "pattern": pattern}, "output": {"vtk_every": 0}}}))


def solve(out: Path, cfg: dict) -> tuple[dict, pd.DataFrame] | str:
    """One run of the scene's feed: (summary, solver history), or FreeFEM's refusal as a string (the
    rung's result; the ladder goes on)."""
    out.mkdir(parents=True, exist_ok=True)
    nodes, times, vz, period, meta = make_feed(cfg)
    inlet = write_inlet_velocity(out / "inlet_velocity.txt", nodes, times, vz, period, meta)
    try:
        s = run_fem2d(cfg, inlet, out / "fem", log=out / "fem.log", require_steady=True)
    except FemError as exc:
        return str(exc).split(" (raw tables")[0]
    return s, pd.read_csv(out / "fem" / "solver_history.csv")


def elastoplastic_row(out: Path, cfg: dict) -> dict:
    """The quantities, the step count and the mean seconds per step of the steps that solved (the
    physical-time ones where there are any; the elastoplastic steps.csv times each step)."""
    result = solve(out, cfg)
    if isinstance(result, str):
        return {"stopped": result}
    s, history = result
    solved = history[history["iterations"] > 0]
    physical = solved[solved["phase"] != "spinup"]
    return {**{q: s[q] for q in QUANTITIES}, "steps": len(history), "wall_seconds": s["wall_seconds"],
            "seconds_per_step": float((physical if len(physical) else solved)["seconds"].mean())}


def ladder_table(rows: list[dict], key: str) -> pd.DataFrame:
    """Rows of one ladder, finest last; each quantity's relative change from the finest rung that solved."""
    table = pd.DataFrame(rows).sort_values(key, ascending=False).reset_index(drop=True)
    if QUANTITIES[0] in table:
        finest = table[table[QUANTITIES[0]].notna()].iloc[-1]
        for q in QUANTITIES:
            table[f"{q}_change"] = table[q] / finest[q] - 1.0
    return table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO / "results" / "bench" / "dpc_time_step")
    ap.add_argument("--mesh", type=int, nargs=2, default=(11, 16), metavar=("INLET_NY", "N_AXIAL"))
    ap.add_argument("--pattern", choices=("union_jack", "criss_cross"), default="union_jack")
    ap.add_argument("--contact", choices=("penalty", "multiplier"), default=None,
                    help="fem.dpc.contact (default: the config's)")
    ap.add_argument("--cfl", type=float, nargs="*", default=[0.1, 0.05, 0.025], help="pseudo-time ladder")
    ap.add_argument("--steps", type=float, nargs="*", default=[0.025, 0.0125, 0.00625, 0.003125],
                    help="physical-time ladder [s] (each must divide the screw period)")
    ap.add_argument("--barotropic-steps", type=float, nargs="*", default=[0.05, 0.0125],
                    help="the barotropic model's physical steps [s], for the cost")
    a = ap.parse_args(argv)
    mesh = tuple(a.mesh)
    contact = {"contact": a.contact} if a.contact else {}
    pseudo, physical, baro = [], [], []
    for cfl in a.cfl:
        cfg = config(mesh, a.pattern, {"dpc": {"cfl": cfl, "max_steps": 40000, **contact}})
        pseudo.append({"cfl": cfl, **elastoplastic_row(a.out / f"pseudo_cfl{cfl:g}", cfg)})
        print("pseudo-time", json.dumps(pseudo[-1]), flush=True)
    for step in a.steps:
        cfg = config(mesh, a.pattern, {"dpc": contact, "time": {"mode": "periodic", "step": step, "screw_periods": 1}})
        row = elastoplastic_row(a.out / f"physical_dt{step:g}", cfg)
        physical.append({"step_s": step, "gap_courant": dpc_gap_courant(cfg),
                         "seconds_per_screw_period": row.get("seconds_per_step", float("nan")) * screw_period(cfg) / step,
                         **row})
        print("physical time", json.dumps(physical[-1]), flush=True)
    for step in a.barotropic_steps:
        cfg = config(mesh, a.pattern, {"model": "barotropic", "time": {"mode": "periodic", "step": step, "screw_periods": 1}})
        result = solve(a.out / f"barotropic_dt{step:g}", cfg)
        if isinstance(result, str):
            baro.append({"step_s": step, "stopped": result})
        else:
            s = result[0]
            baro.append({"step_s": step, "gap_courant": dpc_gap_courant(cfg),
                         "record_steps": int(round(screw_period(cfg) / step)), "settle_steps": s["settle_steps"],
                         "wall_seconds": s["wall_seconds"], **{q: s[q] for q in QUANTITIES}})
        print("barotropic", json.dumps(baro[-1]), flush=True)
    a.out.mkdir(parents=True, exist_ok=True)
    with open(a.out / "time_step.md", "w") as f:
        for title, rows, key in (("dpc, local pseudo-time (fem.time.mode steady)", pseudo, "cfl"),
                                 ("dpc, physical time (fem.time.mode periodic)", physical, "step_s")):
            if rows:
                f.write(f"## {title}, mesh {mesh[0]} x {mesh[1]} {a.pattern}\n\n"
                        + ladder_table(rows, key).to_markdown(index=False, floatfmt=".4g") + "\n\n")
        if baro:
            f.write("## barotropic, physical time, same mesh\n\n"
                    + pd.DataFrame(baro).to_markdown(index=False, floatfmt=".4g") + "\n")
    print((a.out / "time_step.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
