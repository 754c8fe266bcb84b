"""Rule materials_report: plots of the DPC material and the FreeFEM-versus-Python die verification.

Writes die_curve.csv, die_comparison.csv, die_verification.json and the yield-surface, die-curve
and material-function figures; fails when FreeFEM and Python disagree beyond
materials.die_check's tolerances.

Standalone::

    python -m workflow_scripts.materials.report --scene ci --out results/ci/materials \
        --freefem-csv results/ci/materials/die_freefem.csv
"""
import argparse
import json
import warnings
from pathlib import Path

from workflow_scripts.common.entry import run_stage
from workflow_scripts.common.validation import load_validated_or_exit
from workflow_scripts.materials.die import report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="DPC material report and die verification")
    ap.add_argument("--scene", default=None, help="scene overlay (name or YAML); default: base config")
    ap.add_argument("--out", required=True, help="output folder (results/<scene>/materials)")
    ap.add_argument("--freefem-csv", default=None, help="the FreeFEM die table to compare with")
    args = ap.parse_args(argv)
    cfg = load_validated_or_exit(*([args.scene] if args.scene else []))
    verdict = report(cfg, Path(args.out), Path(args.freefem_csv) if args.freefem_csv else None)
    print(json.dumps({k: v for k, v in verdict.items() if k != "die_check"}, indent=2))
    return 0


def from_snakemake(smk) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        verdict = report(dict(smk.config), Path(smk.output.verification).parent, Path(smk.input.freefem))
    for w in caught:
        print(f"warning: {w.message}")
    print(json.dumps(verdict, indent=2))


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
