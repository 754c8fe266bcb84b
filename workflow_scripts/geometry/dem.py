"""Rule geometry_dem: the machine's DEM geometry set (docs/method.md §1).

The rolls at dem.gap, what LIGGGHTS reads: <dir>/dem/<component>.stl and <dir>/dem/geometry.json.
Standalone (both sets): ``python -m workflow_scripts.geometry.machine --scene ci --out results/ci/geometry``.
"""
from pathlib import Path

from workflow_scripts.common.entry import run_stage
from workflow_scripts.geometry.machine import main, summary_lines, write_geometry


def from_snakemake(smk) -> None:
    info = write_geometry(dict(smk.config), Path(smk.output.json).parent.parent, ("dem",))
    print("\n".join(summary_lines(info)))


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
