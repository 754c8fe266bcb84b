# Johanson rolling theory (workflow_scripts/johanson/theory.py; rule scripts model.py, plots.py):
# the analytical answer in seconds (nip angle, pressure profile, roll force and torque, ribbon
# density), and the cross-check of the FEM against it (crosscheck.py).
#
#   {RESULTS}/johanson/summary.json          numbers (SI, angles in deg), inputs and sources
#   {RESULTS}/johanson/profile.csv           angle_deg, pressure [Pa], relative_density, region
#   {RESULTS}/johanson/process_speeds.csv    screw rpm x roll rpm sweep (mass balance)
#   {RESULTS}/johanson/nip_sensitivity.csv   nip angle versus K and delta_E
#   {RESULTS}/johanson/*.png                 pressure_profile, nip_angle, ribbon_density
#   {RESULTS}/crosscheck/fem_vs_johanson.{csv,md,png}   FEM versus Johanson (needs the FEM outputs)
#
# STAGE_TARGETS["johanson"]: what the analytical scene (compaction.model = johanson) builds.
# STAGE_TARGETS["crosscheck"]: the FEM cross-check, meaningful for a steady feed (feed.source =
# uniform) once the FEM stage writes fem/summary.json and fem/roll_profile.csv.

JOHANSON_DIR = f"{RESULTS}/johanson"
CROSSCHECK_DIR = f"{RESULTS}/crosscheck"


# the DPC material file the FEM uses (absolute, so runs in any --directory find it)
JOHANSON_MATERIAL = fem_material_path()


JOHANSON_TARGETS = [
    f"{JOHANSON_DIR}/summary.json",
    f"{JOHANSON_DIR}/profile.csv",
    f"{JOHANSON_DIR}/process_speeds.csv",
    f"{JOHANSON_DIR}/pressure_profile.png",
    f"{JOHANSON_DIR}/nip_angle.png",
    f"{JOHANSON_DIR}/ribbon_density.png",
]
CROSSCHECK_TARGETS = [
    f"{CROSSCHECK_DIR}/fem_vs_johanson.csv",
    f"{CROSSCHECK_DIR}/fem_vs_johanson.md",
    f"{CROSSCHECK_DIR}/fem_vs_johanson.png",
]
STAGE_TARGETS["johanson"] = JOHANSON_TARGETS
STAGE_TARGETS["crosscheck"] = CROSSCHECK_TARGETS


rule johanson_model:
    input:
        material=JOHANSON_MATERIAL,
    output:
        summary=f"{JOHANSON_DIR}/summary.json",
        profile=f"{JOHANSON_DIR}/profile.csv",
        speeds=f"{JOHANSON_DIR}/process_speeds.csv",
        sensitivity=f"{JOHANSON_DIR}/nip_sensitivity.csv",
    log:
        f"{RESULTS}/logs/johanson_model.log",
    benchmark:
        f"{BENCH}/johanson_model.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        # rerun triggers: everything the model reads
        johanson=config["johanson"],
        feed=config["feed"],
        rolls=config["geometry"]["rolls"],
        chamber=config["geometry"]["chamber"],
        operation=config["operation"],
        fem=config["fem"],
    script:
        "../workflow_scripts/johanson/model.py"


rule johanson_plots:
    input:
        summary=f"{JOHANSON_DIR}/summary.json",
        profile=f"{JOHANSON_DIR}/profile.csv",
        speeds=f"{JOHANSON_DIR}/process_speeds.csv",
        sensitivity=f"{JOHANSON_DIR}/nip_sensitivity.csv",
    output:
        pressure=report(
            f"{JOHANSON_DIR}/pressure_profile.png",
            caption="../report/johanson_pressure.rst",
            category="Rolling theory",
        ),
        nip=report(f"{JOHANSON_DIR}/nip_angle.png", caption="../report/johanson_nip.rst", category="Rolling theory"),
        density=report(
            f"{JOHANSON_DIR}/ribbon_density.png", caption="../report/johanson_density.rst", category="Rolling theory"
        ),
    log:
        f"{RESULTS}/logs/johanson_plots.log",
    benchmark:
        f"{BENCH}/johanson_plots.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    script:
        "../workflow_scripts/johanson/plots.py"


rule johanson_crosscheck:
    input:
        fem_summary=f"{RESULTS}/fem/summary.json",
        fem_profile=f"{RESULTS}/fem/roll_profile.csv",
        summary=f"{JOHANSON_DIR}/summary.json",
        profile=f"{JOHANSON_DIR}/profile.csv",
        material=JOHANSON_MATERIAL,
    output:
        table=f"{CROSSCHECK_DIR}/fem_vs_johanson.csv",
        report=f"{CROSSCHECK_DIR}/fem_vs_johanson.md",
        plot=report(
            f"{CROSSCHECK_DIR}/fem_vs_johanson.png", caption="../report/crosscheck.rst", category="Rolling theory"
        ),
    log:
        f"{RESULTS}/logs/johanson_crosscheck.log",
    benchmark:
        f"{BENCH}/johanson_crosscheck.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        johanson=config["johanson"],
        friction_roll=config["fem"]["friction_roll"],
    script:
        "../workflow_scripts/johanson/crosscheck.py"
