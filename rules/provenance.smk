# Provenance of the scene's results folder: resolved config, tool versions, git commit, seeds.
# Reruns whenever the resolved config changes (params are a rerun trigger).


rule provenance_record:
    output:
        config=f"{RESULTS}/provenance/config.yaml",
        versions=f"{RESULTS}/provenance/versions.json",
    params:
        config=config,
    log:
        f"{RESULTS}/logs/provenance_record.log",
    conda:
        "../envs/rollsim.yaml"
    script:
        "../workflow_scripts/provenance/record.py"
