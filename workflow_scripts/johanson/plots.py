"""Rule johanson_plots: figures of the rolling-theory solution (pressure profile, nip angle, density).

Standalone: ``python -m workflow_scripts.johanson.model ... `` draws them too (without --no-plots).
"""
from workflow_scripts.common.entry import run_stage
from workflow_scripts.johanson.operating_point import make_plots


def from_snakemake(smk) -> None:
    i, o = smk.input, smk.output
    make_plots(i.summary, i.profile, i.speeds, i.sensitivity, o.pressure, o.nip, o.density)
    print(f"wrote {o.pressure}, {o.nip}, {o.density}")


if __name__ == "__main__":
    run_stage(globals(), from_snakemake)
