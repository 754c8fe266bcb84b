"""Rule sweep_summary: one table and one figure over the cases of a sweep (config sweep.table).

Copies the sweep table that made the cases next to the summary, so the folder says what it holds.
"""
import shutil

from workflow_scripts.common.entry import run_stage
from workflow_scripts.sweep.cases import write_sweep_summary


def from_snakemake(smk) -> None:
    shutil.copyfile(smk.params.table, smk.output.cases)
    write_sweep_summary(smk.params.cases, smk.input.summaries, smk.output.table, smk.output.plot,
                        smk.params.metrics)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake)
