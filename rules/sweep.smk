# Batch sweep: every case of config["sweep"]["table"] is this
# same workflow loaded as a Snakemake module with the case's config (results/<scene>/<case>/).
# Shareable stages (DEM geometry, DEM, bridge) work in folders named by the hash of the config they
# depend on; the first case that needs such a folder owns its rules, later cases leave them out,
# so a FEM-only change reuses the DEM (workflow_scripts/sweep/cases.py).
from workflow_scripts.sweep.cases import case_config, case_summary_path, read_sweep_table, stage_dirs
from workflow_scripts.common.validation import resolve_repo_path

SWEEP_CASES = read_sweep_table(resolve_repo_path(SWEEP_TABLE))
SWEEP_CONFIGS = {}
_problems = []
for _name, _over in SWEEP_CASES:
    try:
        SWEEP_CONFIGS[_name] = validate_config(case_config(config, _name, _over))
    except ConfigError as _exc:
        _problems += [f"sweep case '{_name}': {line}" for line in str(_exc).splitlines()]
SWEEP_REFERENCE = config["sweep"].get("reference")
if SWEEP_REFERENCE and SWEEP_REFERENCE not in SWEEP_CONFIGS:
    _problems.append(
        f"config error: sweep.reference = {SWEEP_REFERENCE!r}: not a case of the sweep table "
        f"(cases: {', '.join(SWEEP_CONFIGS)})"
    )
if _problems:
    sys.stderr.write("\n".join(_problems) + "\nrollsim: sweep refused before any job ran.\n")
    sys.exit(1)

# A case whose stage folder an earlier case owns leaves out that stage's rules (and upstream):
# geometry_dem; dem_run; bridge_* (rule names of rules/geometry.smk, dem.smk, bridge.smk). Every case
# leaves out its `all` rule: the sweep's own sweep_all is the one default target.
_owned = set()
for _name, _cfg in SWEEP_CONFIGS.items():
    _dirs = stage_dirs(_cfg)
    _module = f"case_{_name}"
    _prefix = f"{_name}_"

    module:
        name: _module
        snakefile:
            "../Snakefile"
        config:
            _cfg

    _share_geometry = _dirs["dem_geometry"] in _owned
    _share_dem = _dirs["dem"] in _owned
    _share_bridge = _dirs["bridge"] in _owned
    if _share_bridge:

        use rule * from _module exclude all, geometry_dem, dem_run, bridge_steady_state, bridge_coarse_grain, bridge_phase_average, bridge_profile, bridge_regrid as _prefix*

    elif _share_dem:

        use rule * from _module exclude all, geometry_dem, dem_run as _prefix*

    elif _share_geometry:

        use rule * from _module exclude all, geometry_dem as _prefix*

    else:

        use rule * from _module exclude all as _prefix*

    _owned.update(_dirs.values())


rule sweep_summary:
    input:
        summaries=[case_summary_path(c) for c in SWEEP_CONFIGS.values()],
    output:
        table=f"results/{SCENE}/sweep_summary.csv",
        cases=f"results/{SCENE}/sweep_cases.tsv",
        plot=report(f"results/{SCENE}/sweep_summary.png", caption="../report/sweep_summary.rst", category="Sweep"),
    log:
        f"results/{SCENE}/logs/sweep_summary.log",
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    params:
        cases=SWEEP_CASES,
        table=str(resolve_repo_path(SWEEP_TABLE)),
        metrics=["result.rho.mean", "result.rho.heterogeneity"],
    script:
        "../workflow_scripts/sweep/summary.py"


# A knob ladder (sweep.reference set): wall time against error of every case (docs/knobs.md).
rule sweep_knob_report:
    input:
        summaries=[case_summary_path(c) for c in SWEEP_CONFIGS.values()],
    output:
        table=f"results/{SCENE}/knobs/knob_table.csv",
        recommended=f"results/{SCENE}/knobs/recommended.csv",
        markdown=f"results/{SCENE}/knobs/recommended.md",
        plot=report(f"results/{SCENE}/knobs/pareto.png", caption="../report/knobs.rst", category="Sweep"),
    log:
        f"results/{SCENE}/logs/sweep_knob_report.log",
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    params:
        cases=SWEEP_CASES,
        configs=SWEEP_CONFIGS,
        reference=SWEEP_REFERENCE,
        scene=SCENE,
    script:
        "../workflow_scripts/sweep/knob_report.py"
