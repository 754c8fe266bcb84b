# Ribbon assembly (docs/method.md §7): gap slices stacked at the roll surface speed -> ribbon maps,
# edge time series, dominant period versus the screw period, the lag of gap pressure and density
# behind the inlet inflow at the screw period, statistics (JSON + ribbon_statistics.csv), plots.


rule ribbon_assemble:
    input:
        gap=f"{RESULTS}/fem/gap.csv",
        inlet=f"{RESULTS}/inlet/inlet_velocity.txt",
    output:
        summary=f"{RESULTS}/ribbon/ribbon_summary.json",
        ribbon_map=f"{RESULTS}/ribbon/ribbon_map.csv",
        edges=f"{RESULTS}/ribbon/edge_series.csv",
        statistics=f"{RESULTS}/ribbon/ribbon_statistics.csv",
        maps_png=report(f"{RESULTS}/ribbon/ribbon_maps.png", caption="../report/ribbon_maps.rst", category="Ribbon"),
        edges_png=report(f"{RESULTS}/ribbon/edge_series.png", caption="../report/edge_series.rst", category="Ribbon"),
    log:
        f"{RESULTS}/logs/ribbon_assemble.log",
    benchmark:
        f"{BENCH}/ribbon_assemble.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    params:
        ribbon=config["ribbon"],
        operation=config["operation"],
    script:
        "../workflow_scripts/ribbon/assemble.py"


STAGE_TARGETS["ribbon"] = [f"{RESULTS}/ribbon/ribbon_summary.json"]
