"""Benchmark: wall time of the Johanson stage (workflow_scripts/johanson_stage.run_model).

Times the model (no plots, no Snakemake) for the analytical scene with both closed-die curves,
and the core functions alone, each as the median of --repeat runs on this machine.

    python bench/johanson_timing.py [--repeat 5] [--out bench/results/johanson_timing.csv]
"""
import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
import pandas as pd

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config
from workflow_scripts.johanson import theory as J
from workflow_scripts.johanson.operating_point import die_compaction_law, run_model


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), float(np.min(times))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", default=None, help="CSV of the timings")
    args = ap.parse_args()
    rows = []
    d, pw = np.radians(40.0), np.arctan(0.4)
    med, best = median_time(lambda: J.nip_angle(d, pw, 5.0, 0.002, 0.1), args.repeat * 20)
    rows.append(("nip_angle", "-", med, best))
    theta = np.linspace(0, J.slip_limit_angle(d, pw), 301)
    med, best = median_time(lambda: J.pressure_profile(theta, 3e7, d, pw, 5.0, 0.002, 0.1), args.repeat * 20)
    rows.append(("pressure_profile 301 angles", "-", med, best))
    for curve in ("rigid_plastic", "elastoplastic"):
        cfg = validate_config(load_config("analytical", {"johanson": {"die_curve": curve}}))
        med, best = median_time(lambda: die_compaction_law(cfg), 1 if curve == "elastoplastic" else args.repeat)
        rows.append(("die_compaction_law (material + curve)", curve, med, best))
        law, meta = die_compaction_law(cfg)
        med, best = median_time(lambda: run_model(cfg, law, meta), args.repeat)
        rows.append(("run_model (operating point + sweep + sensitivity)", curve, med, best))
    frame = pd.DataFrame(rows, columns=["what", "die_curve", "median_s", "min_s"])
    frame["host"] = f"{platform.node()} {platform.machine()}, {os.cpu_count()} cpus"
    print(frame.to_string(index=False))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        frame.to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
