# FEM compaction (docs/method.md §6; workflow_scripts/fem/, freefem/fem/).
#
#   {RESULTS}/fem/mass_balance.json   a-priori mass balance: refuses a feed the rolls cannot take
#                                     (rho_gap >= 1) or that starves them (rho_gap < rho_in)
#   {RESULTS}/fem/summary.json        peak pressure, nip and neutral angles, gap density, roll force
#                                     and torque per width, mass in/out, DOFs, iterations, timings
#   {RESULTS}/fem/gap.csv             time, x, rho, p_top, p_bottom (2-D: one x = 0 row per time)
#   {RESULTS}/fem/roll_profile.csv    time, roll, angle_deg (from the narrowest gap), pressure, shear [Pa]
#   {RESULTS}/fem/mass_flux.csv       time, mass_in, mass_out [kg/s per m of width in 2-D]
#   {RESULTS}/fem/solver_history.csv  every step of every phase (spin-up, settle, transient, record)
#   {RESULTS}/fem/*.parquet           the four tables above as Parquet (full precision)
#   {RESULTS}/fem/vtk/                .vtu snapshots (relative density, p, q, velocity)
#   {RESULTS}/fem/gap_section.csv     fem.model dpc: the gap section's cells and their elastic unloading
#                                     (the ribbon's springback; summary keys ribbon_relaxed_*)
# fem.dimension chooses the solver: 2 = plane strain (freefem/fem/plane_strain), 3 = the full-width
# chamber (freefem/fem/three_d); fem.model the compaction model: barotropic (both) or dpc (the
# elastoplastic DPC, plane strain, steady: freefem/fem/plane_strain/elastoplastic.edp).

FEM_DIR = f"{RESULTS}/fem"


rule fem_mass_balance:
    input:
        f"{RESULTS}/inlet/inlet_velocity.txt",
    output:
        f"{FEM_DIR}/mass_balance.json",
    log:
        f"{RESULTS}/logs/fem_mass_balance.log",
    benchmark:
        f"{BENCH}/fem_mass_balance.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    params:
        fem=config["fem"],
        rolls=config["geometry"]["rolls"],
        operation=config["operation"],
    script:
        "../workflow_scripts/fem/mass_balance.py"


rule fem_solve:
    input:
        inlet=f"{RESULTS}/inlet/inlet_velocity.txt",
        balance=f"{FEM_DIR}/mass_balance.json",
        material=fem_material_path(),
        freefem=fem_freefem_sources(),
    output:
        summary=f"{FEM_DIR}/summary.json",
        gap=f"{FEM_DIR}/gap.csv",
        profile=f"{FEM_DIR}/roll_profile.csv",
        mass=f"{FEM_DIR}/mass_flux.csv",
        # the same three tables as Parquet (full precision, typed; pandas.read_parquet)
        gap_parquet=f"{FEM_DIR}/gap.parquet",
        profile_parquet=f"{FEM_DIR}/roll_profile.parquet",
        mass_parquet=f"{FEM_DIR}/mass_flux.parquet",
        # every step of every phase (spinup, settle, transient, record): iterations, residual,
        # mass in/out, gap density and pressure; the convergence record of the run
        history=f"{FEM_DIR}/solver_history.csv",
        history_parquet=f"{FEM_DIR}/solver_history.parquet",
        vtk=directory(f"{FEM_DIR}/vtk"),
    log:
        f"{RESULTS}/logs/fem_solve.log",
    benchmark:
        f"{BENCH}/fem_solve.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        fem=config["fem"],
        geometry=config["geometry"],
        operation=config["operation"],
    script:
        "../workflow_scripts/fem/solve.py"


STAGE_TARGETS["fem"] = [
    f"{FEM_DIR}/summary.json",
    f"{FEM_DIR}/gap.csv",
    f"{FEM_DIR}/roll_profile.csv",
    f"{FEM_DIR}/mass_flux.csv",
]


# Figures of the FEM tables (workflow_scripts/fem/plots.py): roll stresses along the angle, gap
# density/pressure and mass flux against time. A separate rule: replotting never reruns FreeFEM.
rule fem_plots:
    input:
        summary=f"{FEM_DIR}/summary.json",
        gap=f"{FEM_DIR}/gap.csv",
        profile=f"{FEM_DIR}/roll_profile.csv",
        mass=f"{FEM_DIR}/mass_flux.csv",
        history=f"{FEM_DIR}/solver_history.csv",
    output:
        solver_history=report(
            f"{FEM_DIR}/solver_history.png", caption="../report/fem_solver_history.rst", category="FEM"
        ),
        roll_profile=report(f"{FEM_DIR}/roll_profile.png", caption="../report/fem_roll_profile.rst", category="FEM"),
        gap_history=report(f"{FEM_DIR}/gap_history.png", caption="../report/fem_gap_history.rst", category="FEM"),
    log:
        f"{RESULTS}/logs/fem_plots.log",
    benchmark:
        f"{BENCH}/fem_plots.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    script:
        "../workflow_scripts/fem/plots.py"


STAGE_TARGETS["fem"] += [f"{FEM_DIR}/roll_profile.png", f"{FEM_DIR}/gap_history.png", f"{FEM_DIR}/solver_history.png"]
