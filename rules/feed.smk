# The FEM inlet velocity (docs/method.md §5-6). Every FEM run reads {RESULTS}/inlet/inlet_velocity.txt.
# feed.source = dem: the regrid stage's file, checked on the way through;
# uniform | analytic | file: made here from config, no DEM (docs/method.md §8).


rule feed_inlet:
    input:
        inlet_feed_input,
    output:
        f"{RESULTS}/inlet/inlet_velocity.txt",
    log:
        f"{RESULTS}/logs/feed_inlet.log",
    benchmark:
        f"{BENCH}/feed_inlet.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    params:
        feed=config["feed"],
        mesh=config["fem"]["mesh"],
        dimension=config["fem"]["dimension"],
    script:
        "../workflow_scripts/feed/inlet.py"
