# Machine geometry generated from config (docs/method.md §1): one binary STL per component and gap set,
# plus geometry.json with the derived quantities (z2 from formula and mesh, clearances, screw rear
# end, inlet rectangle, channel volume per pitch, bounding box).
#
# Layout (two sets; they differ only in the roll gap and in the parts that end where the rolls
# meet the chamber walls, z2(gap)):
#   {RESULTS}/geometry/dem/<component>.stl   rolls at dem.gap            (for LIGGGHTS)
#   {RESULTS}/geometry/dem/geometry.json     {"dem": {...}, ...}: what the DEM reads
#   {RESULTS}/geometry/fem/<component>.stl   rolls at geometry.rolls.gap (FEM machine, ParaView)
#   {RESULTS}/geometry/geometry.json         {"dem": {...}, "fem": {...}, ...}, SI units
# Components: screw_shaft, screw_flight, roll_upper, roll_lower (closed, outward normals);
# casing, hopper, end_plate, chamber, cheek_plates (open shells, normals into the powder).
from workflow_scripts.geometry.machine import COMPONENTS as GEOMETRY_COMPONENTS, dem_geometry_config

# Two rules, so that a change of the FEM's roll gap never reruns the DEM:
#   geometry_dem  the DEM set (rolls at dem.gap) + dem/geometry.json; in sweeps a shared folder
#                 named by the hash of workflow_scripts.geometry.machine.DEM_GEOMETRY_KEYS
#   geometry_fem  the FEM set (rolls at geometry.rolls.gap) + geometry.json (both sets' numbers)
GEOMETRY_DIR = f"{RESULTS}/geometry"
DEM_GEOMETRY_DIR = STAGE_DIR["dem_geometry"]  # = GEOMETRY_DIR outside sweeps
GEOMETRY_STLS = {f"fem_{c}": f"{GEOMETRY_DIR}/fem/{c}.stl" for c in GEOMETRY_COMPONENTS}
GEOMETRY_STLS.update({f"dem_{c}": f"{DEM_GEOMETRY_DIR}/dem/{c}.stl" for c in GEOMETRY_COMPONENTS})
GEOMETRY_TARGETS = [f"{GEOMETRY_DIR}/geometry.json"] + [GEOMETRY_STLS[f"fem_{c}"] for c in GEOMETRY_COMPONENTS]
STAGE_TARGETS["geometry"] = GEOMETRY_TARGETS
STAGE_TARGETS["dem_geometry"] = [f"{DEM_GEOMETRY_DIR}/dem/geometry.json"] + [
    GEOMETRY_STLS[f"dem_{c}"] for c in GEOMETRY_COMPONENTS
]


rule geometry_dem:
    output:
        **{f"dem_{c}": GEOMETRY_STLS[f"dem_{c}"] for c in GEOMETRY_COMPONENTS},
        json=f"{DEM_GEOMETRY_DIR}/dem/geometry.json",
    log:
        f"{RESULTS}/logs/geometry_dem.log",
    benchmark:
        f"{BENCH}/geometry_dem.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        sets=["dem"],
        # rerun triggers: everything the DEM set depends on (not the FEM gap)
        machine=dem_geometry_config(config),
    script:
        "../workflow_scripts/geometry/dem.py"


rule geometry_fem:
    output:
        **{f"fem_{c}": GEOMETRY_STLS[f"fem_{c}"] for c in GEOMETRY_COMPONENTS},
        json=f"{GEOMETRY_DIR}/geometry.json",
    log:
        f"{RESULTS}/logs/geometry_fem.log",
    benchmark:
        f"{BENCH}/geometry_fem.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        sets=["fem"],
        # rerun triggers: everything the meshes depend on
        geometry=config["geometry"],
        dem_gap=config["dem"]["gap"],
    script:
        "../workflow_scripts/geometry/fem.py"
