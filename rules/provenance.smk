# Provenance of the scene's results folder: resolved config, tool versions, git commit, seeds.
# Reruns whenever the resolved config changes (params are a rerun trigger).


rule provenance_record:
    output:
        config=f"{RESULTS}/provenance/config.yaml",
        versions=f"{RESULTS}/provenance/versions.json",
    log:
        f"{RESULTS}/logs/provenance_record.log",
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    params:
        config=config,
    script:
        "../workflow_scripts/provenance/record.py"
