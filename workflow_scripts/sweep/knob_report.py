"""Rule sweep_knob_report: run time against error over the cases of a knob ladder (config sweep.reference).

Writes ``knob_table.csv`` (per case: knob, wall time, time ratio, outputs, relative errors),
``recommended.csv`` / ``recommended.md`` (the fastest case within 2 % and 5 % per output) and
``pareto.png``. Standalone, from the repository root after the scene's sweep has run::

    python -m workflow_scripts.sweep.knob_report knobs-uniform
"""
import argparse
from pathlib import Path

from workflow_scripts.common.entry import run_stage
from workflow_scripts.sweep.knobs import write_knob_report


def from_snakemake(smk) -> None:
    out = smk.output
    write_knob_report(smk.params.cases, smk.params.configs, smk.params.reference, smk.params.scene,
                      out.table, out.recommended, out.markdown, out.plot)


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.config import load_config, resolve_repo_path
    from workflow_scripts.common.validation import validate_config
    from workflow_scripts.sweep.cases import case_config, read_sweep_table

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="+", help="scene name(s) as given to --configfile, e.g. knobs-uniform")
    ap.add_argument("--run-dir", default=".", help="folder the sweep ran in (holds results/)")
    args = ap.parse_args(argv)
    cfg = load_config(*args.scenes)
    reference = cfg["sweep"].get("reference")
    if not cfg["sweep"].get("table") or not reference:
        raise ValueError(f"scene {args.scenes}: not a knob ladder (needs sweep.table and sweep.reference)")
    cases = read_sweep_table(resolve_repo_path(cfg["sweep"]["table"]))
    configs = {name: validate_config(case_config(cfg, name, over)) for name, over in cases}
    out = Path(args.run_dir) / "results" / cfg["scene"] / "knobs"
    table = write_knob_report(cases, configs, reference, cfg["scene"], out / "knob_table.csv",
                              out / "recommended.csv", out / "recommended.md", out / "pareto.png",
                              run_dir=args.run_dir)
    print(table[["case", "knob", "wall_s", "time_ratio"]].to_string(index=False))
    print(f"written: {out}/")
    return 0


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
