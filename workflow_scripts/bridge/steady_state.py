"""Stage: steady state of the DEM run from its throughput record (Eq. 9; docs/method.md §3).

Inputs: ``dem/throughput.csv``, ``dem/run.json``. Outputs: ``bridge/steady_state.json`` (steady
time, recording window aligned to whole screw periods, V_steady and S per station),
``bridge/steady_state.csv`` (V, smoothed V and S per station and interval) and the Fig. 6-style
plot ``bridge/steady_state.png``. A run that never settles fails with the S values and what to change.

Standalone::

    python -m workflow_scripts.bridge.steady_state --scene ci --dem results/ci/dem --out results/ci/bridge
"""
# No `from __future__` import here: Snakemake's script: directive prepends its preamble to this file.
import argparse
import sys
from pathlib import Path
from typing import Mapping

import pandas as pd

from workflow_scripts.bridge.run_record import run_info
from workflow_scripts.bridge.throughput import (
    SteadyStateError,
    analyse,
    plot_deviation,
    series,
    throughput_table,
)
from workflow_scripts.common.atomic import write_csv_atomic, write_json_atomic
from workflow_scripts.common.entry import run_stage


def run(cfg: Mapping, throughput_csv, run_json, out_json, out_csv, out_png) -> dict:
    info = run_info(run_json, cfg)
    try:
        frame = pd.read_csv(throughput_csv)
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ValueError(f"{throughput_csv}: not a throughput table ({' '.join(str(exc).split())})") from None
    table = throughput_table(frame, str(throughput_csv))
    if abs(table.interval - info.output_interval) > 1e-6 * info.output_interval:
        raise ValueError(f"{throughput_csv}: time step {table.interval} s differs from run.json "
                         f"output_interval {info.output_interval} s")
    st = cfg["steady_state"]
    origin_mode = st.get("phase_origin", "absolute")
    if origin_mode == "absolute":
        origin = 0.0
    elif origin_mode == "dem_recording":
        if info.t_recording is None:
            raise ValueError(f"steady_state.phase_origin = dem_recording, but {run_json} has no "
                             "phase_start_times.recording")
        origin = info.t_recording
    else:
        raise ValueError(f"steady_state.phase_origin = {origin_mode!r}: must be absolute | dem_recording")
    try:
        summary = analyse(table, info.screw_period, float(st["tolerance"]), float(st["smoothing_turns"]),
                          float(st["reference_window_turns"]), float(st.get("hold_turns", 1.0)),
                          int(cfg["coarse_graining"]["turns"]), phase_origin=origin)
    except SteadyStateError as exc:
        # Snakemake deletes a failed job's outputs: leave the diagnostic plot next to them, undeclared.
        if exc.summary is not None:
            failed = Path(out_png).with_name(Path(out_png).stem + ".failed.png")
            plot_deviation(table, exc.summary, failed, title="NOT steady: " + str(cfg.get("scene", "")))
            raise SteadyStateError(f"{exc}\nDiagnostic plot: {failed}", exc.summary) from None
        raise
    summary["source"] = {"throughput": str(throughput_csv), "run_json": str(run_json)}
    summary["phase_origin_mode"] = origin_mode
    summary["screw_angle_at_record_start"] = info.screw_angle(summary["t_record_start"])
    frame = series(table, summary)
    write_csv_atomic(frame, out_csv, float_format="%.12g")
    plot_deviation(table, summary, out_png, title=f"Steady state, scene {cfg.get('scene', '')}")
    write_json_atomic(out_json, summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.validation import load_validated_or_exit

    ap = argparse.ArgumentParser(description="Steady state of a DEM run (Mazor Eq. 9).")
    ap.add_argument("--scene", action="append", default=[], help="scene name or overlay YAML (repeatable)")
    ap.add_argument("--dem", required=True, help="DEM output directory (throughput.csv, run.json)")
    ap.add_argument("--out", required=True, help="output directory")
    args = ap.parse_args(argv)
    cfg = load_validated_or_exit(*args.scene)
    dem, out = Path(args.dem), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        s = run(cfg, dem / "throughput.csv", dem / "run.json", out / "steady_state.json",
                out / "steady_state.csv", out / "steady_state.png")
    except SteadyStateError as exc:
        print(f"steady state: {exc}", file=sys.stderr)
        return 2
    print(f"steady from t = {s['t_steady']:.4g} s; recording {s['record_turns']} turn(s) from "
          f"{s['t_record_start']:.4g} s to {s['t_record_end']:.4g} s")
    return 0


def from_snakemake(smk) -> None:
    run(smk.config, smk.input.throughput, smk.input.run_json, smk.output.summary,
        smk.output.series, smk.output.plot)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
