# rollsim: DEM + FEM roll-compaction workflow (Mazor et al., Powder Technology 337, 2018).
#   snakemake --configfile config/scenes/<scene>.yaml --cores N
# The scene's feed source and compaction model decide which stages run (docs/method.md §8); a scene
# with sweep.table runs every case of the table in this one invocation (rules/sweep.smk).
from snakemake.utils import min_version

min_version("9.0")


configfile: os.path.join(workflow.basedir, "config", "config.yaml")


report: "report/workflow.rst"


include: "rules/common.smk"


if SWEEP_TABLE:

    include: "rules/sweep.smk"

    # Here, not in rules/sweep.smk: a default target set inside an included file does not count.
    rule sweep_all:
        default_target: True
        input:
            rules.sweep_summary.output,
            rules.sweep_knob_report.output if SWEEP_REFERENCE else [],
            [f"results/{SCENE}/{name}/provenance/versions.json" for name in SWEEP_CONFIGS],

else:

    include: "rules/provenance.smk"
    include: "rules/geometry.smk"
    include: "rules/feed.smk"
    include: "rules/materials.smk"
    include: "rules/dem.smk"
    include: "rules/bridge.smk"
    include: "rules/fem.smk"
    include: "rules/johanson.smk"
    include: "rules/ribbon.smk"

    rule all:
        default_target: True
        input:
            default_targets(),
