# Screw-feeder DEM with LIGGGHTS (docs/method.md §2; Mazor §2.3). Input rendered from config by
# workflow_scripts/dem/inputs.py, run and guarded by workflow_scripts/dem/run.py, outputs written by
# workflow_scripts/dem/publish.py.
#
# Outputs in {RESULTS}/dem/ (SI units; time = step * timestep):
#   slab/slab.<step>.dump       LIGGGHTS `dump custom` text (ITEM: TIMESTEP / NUMBER OF ATOMS /
#                               BOX BOUNDS / ATOMS id type x y z vx vy vz radius mass), sorted by id,
#                               particles with |z - z1| <= D + r_max, every output interval Δt from
#                               the start of the transient phase; one file per snapshot.
#   profile/profile.<step>.dump same columns, z0 - D - r_max <= z <= z2 + D + r_max, every
#                               dem.profile_every output intervals (transient and recording).
#   throughput.csv              time (end of interval), station, z, volume (m^3, net particle volume
#                               crossing towards +z in the interval), count (net particles), mean_vz
#                               (number mean v_z of particles within |z - z_s| <= r_P at `time`, NaN if none)
#   counts.csv                  time, inserted, in_domain, removed, lost, max_overlap_ratio
#                               (max particle-particle overlap / r_min)
#   run.json                    timestep, output interval, screw period, phase start times, seeds,
#                               radius range, knobs, prefill_count and prefill_solid_fraction
#                               (channel, chamber, machine; -), LIGGGHTS version, wall time, formats
# Restart files and raw records live in {RESULTS}/dem_work/ (not an output: a killed job resumes
# from its latest restart when rerun, e.g. `snakemake --rerun-incomplete`).
# threads = LIGGGHTS MPI processes (mpirun -np; --allow-run-as-root is added when run as root).

DEM_DIR = STAGE_DIR["dem"]  # results/<scene>/dem, or a shared folder in sweeps
DEM_TARGETS = [
    f"{DEM_DIR}/run.json",
    f"{DEM_DIR}/throughput.csv",
    f"{DEM_DIR}/counts.csv",
    f"{DEM_DIR}/slab",
    f"{DEM_DIR}/profile",
]
STAGE_TARGETS["dem"] = DEM_TARGETS


rule dem_run:
    input:
        geometry=f"{DEM_GEOMETRY_DIR}/dem/geometry.json",
        meshes=[GEOMETRY_STLS[f"dem_{c}"] for c in GEOMETRY_COMPONENTS],
    output:
        slab=directory(f"{DEM_DIR}/slab"),
        profile=directory(f"{DEM_DIR}/profile"),
        throughput=f"{DEM_DIR}/throughput.csv",
        counts=f"{DEM_DIR}/counts.csv",
        run_json=f"{DEM_DIR}/run.json",
    log:
        f"{RESULTS}/logs/dem_run.log",
    benchmark:
        f"{BENCH}/dem_run.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: config["dem"]["mpi_processes"]
    params:
        work=f"{DEM_DIR}_work",
        # rerun triggers: everything the DEM reads from config
        dem=config["dem"],
        operation=config["operation"],
        seed=config["seed"],
        stations=config["geometry"]["stations"],
        cg_width=config["coarse_graining"]["width_over_radius"],
    script:
        "../workflow_scripts/dem/run.py"
