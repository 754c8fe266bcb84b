# Materials stage: the density-dependent DPC material of fem.material (workflow_scripts/materials/dpc.py,
# freefem/common/dpc.idp, dpc_return.idp) -- plots, closed-die curve and the FreeFEM-versus-Python die verification.
#
#   {RESULTS}/materials/die_freefem.csv        FreeFEM closed-die case (freefem/materials/die_compaction.edp)
#   {RESULTS}/materials/die_curve.csv          Python closed-die curve: rho, axial/radial stress, p, q [Pa],
#                                              rho_plastic, and the rigid-plastic limit
#   {RESULTS}/materials/die_comparison.csv     FreeFEM vs Python per step
#   {RESULTS}/materials/die_verification.json  max differences, tolerances, passed (the rule fails if not)
#   {RESULTS}/materials/{yield_surface,die_curve,material_functions}.png

MATERIALS_DIR = f"{RESULTS}/materials"
MATERIAL_FILE = fem_material_path()

STAGE_TARGETS["materials"] = [
    f"{MATERIALS_DIR}/die_verification.json",
    f"{MATERIALS_DIR}/die_curve.csv",
    f"{MATERIALS_DIR}/yield_surface.png",
    f"{MATERIALS_DIR}/die_curve.png",
    f"{MATERIALS_DIR}/material_functions.png",
]


rule materials:
    input:
        STAGE_TARGETS["materials"],


rule materials_die_freefem:
    input:
        material=MATERIAL_FILE,
        edp=str(REPO / "freefem" / "materials" / "die_compaction.edp"),
        idp=str(REPO / "freefem" / "common" / "dpc.idp"),
        return_map=str(REPO / "freefem" / "common" / "dpc_return.idp"),
    output:
        table=f"{MATERIALS_DIR}/die_freefem.csv",
    log:
        f"{RESULTS}/logs/materials_die_freefem.log",
    benchmark:
        f"{BENCH}/materials_die_freefem.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        die_check=config["materials"]["die_check"],
    script:
        "../workflow_scripts/materials/die_freefem.py"


rule materials_report:
    input:
        material=MATERIAL_FILE,
        freefem=f"{MATERIALS_DIR}/die_freefem.csv",
    output:
        verification=f"{MATERIALS_DIR}/die_verification.json",
        comparison=f"{MATERIALS_DIR}/die_comparison.csv",
        curve=f"{MATERIALS_DIR}/die_curve.csv",
        yield_surface=report(
            f"{MATERIALS_DIR}/yield_surface.png", caption="../report/materials.rst", category="Material"
        ),
        die_plot=report(f"{MATERIALS_DIR}/die_curve.png", caption="../report/materials.rst", category="Material"),
        functions=report(
            f"{MATERIALS_DIR}/material_functions.png", caption="../report/materials.rst", category="Material"
        ),
    log:
        f"{RESULTS}/logs/materials_report.log",
    benchmark:
        f"{BENCH}/materials_report.tsv"
    conda:
        "../envs/rollsim.yaml"
    container:
        CONTAINER
    threads: 1
    params:
        materials=config["materials"],
    script:
        "../workflow_scripts/materials/report.py"
