"""Rule geometry_fem: the machine's FEM geometry set (docs/method.md §1).

The rolls at geometry.rolls.gap: <dir>/fem/<component>.stl and <dir>/geometry.json with both sets' numbers.
Standalone (both sets): ``python -m workflow_scripts.geometry.machine --scene ci --out results/ci/geometry``.
"""
from pathlib import Path

from workflow_scripts.common.entry import run_stage
from workflow_scripts.geometry.machine import main, summary_lines, write_geometry


def from_snakemake(smk) -> None:
    info = write_geometry(dict(smk.config), Path(smk.output.json).parent, ("fem",))
    print("\n".join(summary_lines(info)))


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
