# The FEM inlet velocity (DESIGN §5-6). Every FEM run reads {RESULTS}/inlet/inlet_velocity.txt.
# feed.source = dem: the regrid stage's file, checked on the way through;
# uniform | analytic | file: made here from config, no DEM (DESIGN §8).


rule feed_inlet:
    input:
        inlet_feed_input,
    output:
        f"{RESULTS}/inlet/inlet_velocity.txt",
    params:
        feed=config["feed"],
        mesh=config["fem"]["mesh"],
        dimension=config["fem"]["dimension"],
    log:
        f"{RESULTS}/logs/feed_inlet.log",
    benchmark:
        f"{BENCH}/feed_inlet.tsv"
    conda:
        "../envs/rollsim.yaml"
    script:
        "../workflow_scripts/feed/inlet.py"
