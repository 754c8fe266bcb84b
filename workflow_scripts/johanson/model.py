"""Rule johanson_model: Johanson's rolling theory for the scene (no DEM, no FEM; docs/method.md §8).

Writes summary.json (nip angle, compressibility K, peak pressure, gap density, roll force and
torque per width), profile.csv, process_speeds.csv and nip_sensitivity.csv.

Standalone::

    python -m workflow_scripts.johanson.model --scene analytical --outdir results/analytical/johanson
"""
import argparse
import json
import sys
from pathlib import Path

from workflow_scripts.common.entry import run_stage
from workflow_scripts.johanson.operating_point import (
    die_compaction_law,
    make_plots,
    run_model,
    write_model_outputs,
)


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.config import load_config
    from workflow_scripts.common.validation import ConfigError, validate_config

    ap = argparse.ArgumentParser(description="Johanson rolling theory for a rollsim scene (no DEM, no FEM)")
    ap.add_argument("--scene", action="append", default=[], help="scene name or overlay YAML (repeatable)")
    ap.add_argument("--outdir", required=True, help="output folder (summary.json, profile.csv, plots)")
    ap.add_argument("--no-plots", action="store_true")
    args = ap.parse_args(argv)
    try:
        cfg = validate_config(load_config(*args.scene))
        law, meta = die_compaction_law(cfg)
        result = run_model(cfg, law, meta)
    except (ConfigError, ValueError) as exc:
        print(f"johanson: {exc}", file=sys.stderr)
        return 1
    out = Path(args.outdir)
    paths = [out / "summary.json", out / "profile.csv", out / "process_speeds.csv", out / "nip_sensitivity.csv"]
    write_model_outputs(result, *paths)
    if not args.no_plots:
        make_plots(*paths, out / "pressure_profile.png", out / "nip_angle.png", out / "ribbon_density.png")
    s = result["summary"]
    print(f"nip angle {s['nip_angle_deg']:.3f} deg, K {s['compressibility_K']:.3f}, "
          f"P_max {s['peak_pressure_Pa'] / 1e6:.3f} MPa, rho_gap {s['gap_relative_density']:.4f}, "
          f"force {s['roll_force_per_width_N_per_m'] / 1e3:.2f} kN/m, torque {s['roll_torque_per_width_N']:.1f} N m/m")
    return 0


def from_snakemake(smk) -> None:
    law, meta = die_compaction_law(smk.config)
    result = run_model(smk.config, law, meta)
    o = smk.output
    write_model_outputs(result, o.summary, o.profile, o.speeds, o.sensitivity)
    print(json.dumps(result["summary"], indent=2))


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
