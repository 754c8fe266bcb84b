# DEM -> FEM bridge (docs/method.md §3-5; Mazor Eqs. 6-14): steady state, coarse graining on the z1 plane,
# screw-phase averaging, mean-velocity profiles (Figs. 9-10) and the Keys regrid onto the FEM inlet.
# Inputs are the DEM stage's STAGE_DIR["dem"] (slab/, profile/, throughput.csv, run.json); outputs
# go to STAGE_DIR["bridge"] (results/{scene}/bridge/ outside sweeps); the inlet file is handed to
# rules/feed.smk's feed_inlet. Logs and benchmarks stay per case under RESULTS.

DEM_DIR = STAGE_DIR["dem"]  # results/<scene>/dem, or a shared folder in sweeps
BRIDGE = STAGE_DIR["bridge"]


rule bridge_steady_state:
    input:
        throughput=f"{DEM_DIR}/throughput.csv",
        run_json=f"{DEM_DIR}/run.json",
    output:
        summary=f"{BRIDGE}/steady_state.json",
        series=f"{BRIDGE}/steady_state.csv",
        plot=report(f"{BRIDGE}/steady_state.png", caption="../report/steady_state.rst", category="Bridge"),
    log:
        f"{RESULTS}/logs/bridge_steady_state.log",
    benchmark:
        f"{BENCH}/bridge_steady_state.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        steady_state=config["steady_state"],
        turns=config["coarse_graining"]["turns"],
        screw_rpm=config["operation"]["screw_rpm"],
    script:
        "../workflow_scripts/bridge/steady_state.py"


rule bridge_coarse_grain:
    input:
        slab=f"{DEM_DIR}/slab",
        run_json=f"{DEM_DIR}/run.json",
        steady=f"{BRIDGE}/steady_state.json",
    output:
        cg=f"{BRIDGE}/cg_snapshots.npz",
    log:
        f"{RESULTS}/logs/bridge_coarse_grain.log",
    benchmark:
        f"{BENCH}/bridge_coarse_grain.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        grid={k: config["coarse_graining"][k] for k in ("nx", "ny", "side", "width_over_radius")},
        radius=config["dem"]["particle"]["radius"],
        radius_spread=config["dem"]["particle"]["radius_spread"],
        size_scale=config["dem"]["knobs"]["size_scale"],
        chamber=config["geometry"]["chamber"],
        z1=config["geometry"]["stations"]["z1"],
    script:
        "../workflow_scripts/bridge/coarse_grain.py"


rule bridge_phase_average:
    input:
        cg=f"{BRIDGE}/cg_snapshots.npz",
    output:
        average=f"{BRIDGE}/cg_phase_average.npz",
        vtk=directory(f"{BRIDGE}/vtk"),
        fig8=report(f"{BRIDGE}/fig8_vz_phases.png", caption="../report/fig8.rst", category="Bridge"),
    log:
        f"{RESULTS}/logs/bridge_phase_average.log",
    benchmark:
        f"{BENCH}/bridge_phase_average.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    script:
        "../workflow_scripts/bridge/phase_average.py"


rule bridge_profile:
    input:
        profile=f"{DEM_DIR}/profile",
        run_json=f"{DEM_DIR}/run.json",
        steady=f"{BRIDGE}/steady_state.json",
    output:
        mean_z=f"{BRIDGE}/profile_mean_velocity.csv",
        planes=f"{BRIDGE}/profile_plane_velocity.csv",
        fig9=report(f"{BRIDGE}/fig9_mean_velocity_z.png", caption="../report/fig9.rst", category="Bridge"),
        fig10=report(f"{BRIDGE}/fig10_vx_time.png", caption="../report/fig10.rst", category="Bridge"),
    log:
        f"{RESULTS}/logs/bridge_profile.log",
    benchmark:
        f"{BENCH}/bridge_profile.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        stations=config["geometry"]["stations"],
        bin_over_width=config["coarse_graining"]["profile_bin_over_width"],
        width_over_radius=config["coarse_graining"]["width_over_radius"],
        radius=config["dem"]["particle"]["radius"],
        size_scale=config["dem"]["knobs"]["size_scale"],
    script:
        "../workflow_scripts/bridge/profile.py"


rule bridge_regrid:
    input:
        average=f"{BRIDGE}/cg_phase_average.npz",
        steady=f"{BRIDGE}/steady_state.json",
    output:
        inlet=f"{BRIDGE}/inlet_velocity_dem.txt",
        sidecar=f"{BRIDGE}/inlet_velocity_dem.json",
        fig13=report(f"{BRIDGE}/fig13_inlet_regrid.png", caption="../report/fig13.rst", category="Bridge"),
    log:
        f"{RESULTS}/logs/bridge_regrid.log",
    benchmark:
        f"{BENCH}/bridge_regrid.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        regrid=config["regrid"],
        inlet_mesh=config["fem"]["mesh"],
        dimension=config["fem"]["dimension"],
        chamber=config["geometry"]["chamber"],
        roll_width=config["geometry"]["rolls"]["width"],  # plane strain: flow per roll width
        inlet_relative_density=config["fem"]["inlet_relative_density"],
    script:
        "../workflow_scripts/bridge/regrid.py"


STAGE_TARGETS["bridge"] = [
    f"{BRIDGE}/steady_state.png",
    f"{BRIDGE}/fig8_vz_phases.png",
    f"{BRIDGE}/fig9_mean_velocity_z.png",
    f"{BRIDGE}/fig10_vx_time.png",
    f"{BRIDGE}/inlet_velocity_dem.txt",
]
