"""Rule fem_solve: the FEM compaction of one scene (docs/method.md §6).

``fem.dimension`` chooses the solver: 2 runs the plane-strain section
(:mod:`workflow_scripts.fem.plane_strain`), 3 the full-width chamber
(:mod:`workflow_scripts.fem.three_d`); both keep the same contract (a-priori mass balance, params.idp,
FreeFEM, checked tables ``gap.csv``, ``roll_profile.csv``, ``mass_flux.csv``, ``summary.json``).

Standalone::

    python -m workflow_scripts.fem.solve --scene uniform-feed \\
        --inlet results/uniform-feed/inlet/inlet_velocity.txt --out results/uniform-feed/fem
"""
import argparse
import json
from pathlib import Path
from typing import Mapping

from workflow_scripts.common.entry import run_stage
from workflow_scripts.common.validation import load_validated_or_exit
from workflow_scripts.fem.plane_strain import FemError, run_fem2d
from workflow_scripts.fem.three_d import run_fem3d


def run_fem(cfg: Mapping, inlet_file: str | Path, out_dir: str | Path, log: str | Path | None = None,
            echo: bool = False, require_steady: bool = True) -> dict:
    """Mass-balance check, FreeFEM run and output conversion in the scene's dimension; the summary.

    With ``require_steady`` (the workflow's setting) a run whose spin-up never reached mass in =
    mass out, or with recorded steps whose nonlinear solve missed the tolerance, raises
    :class:`FemError` after writing the tables (the raw ones stay in ``<out>/run`` either way).
    """
    dim = int(cfg["fem"]["dimension"])
    solvers = {2: run_fem2d, 3: run_fem3d}
    if dim not in solvers:
        raise FemError(f"fem.dimension = {dim}: must be 2 (plane strain) or 3")
    return solvers[dim](cfg, inlet_file, out_dir, log=log, echo=echo, require_steady=require_steady)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="FEM compaction stage (fem.dimension 2: plane strain, 3: 3-D)")
    ap.add_argument("--scene", action="append", default=[], help="scene name or overlay YAML (repeatable)")
    ap.add_argument("--inlet", required=True, help="inlet_velocity.txt")
    ap.add_argument("--out", required=True, help="output folder (results/<scene>/fem)")
    ap.add_argument("--log", help="FreeFEM log file")
    ap.add_argument("--echo", action="store_true", help="stream FreeFEM's output")
    args = ap.parse_args(argv)
    cfg = load_validated_or_exit(*args.scene)
    summary = run_fem(cfg, args.inlet, args.out, log=args.log, echo=args.echo)
    print(json.dumps({k: v for k, v in summary.items() if not isinstance(v, (list, dict))}, indent=2))
    return 0


def from_snakemake(smk) -> None:
    # The FreeFEM runner streams the tool's output into the rule's log itself.
    run_fem(smk.config, smk.input.inlet, Path(smk.output.summary).parent, log=smk.log[0])
    print(f"rollsim FEM: wrote {smk.output.summary}")


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main, redirect_log=False)
