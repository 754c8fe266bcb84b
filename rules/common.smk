# Shared definitions: validated config, result paths, the scene's default targets.
import os
import sys
from pathlib import Path

from workflow_scripts.sweep.cases import results_dir, stage_dirs
from workflow_scripts.common.validation import ConfigError, validate_config

REPO = Path(workflow.basedir)

# Validate before any job: schema (with defaults) + cross-field rules; one line per problem.
try:
    _validated = validate_config(config)
except ConfigError as _exc:
    _where = f" (sweep case '{config.get('case')}')" if config.get("case") else ""
    sys.stderr.write(f"{_exc}\nrollsim: configuration{_where} refused before any job ran.\n")
    sys.exit(1)
config.clear()
config.update(_validated)

SCENE = config["scene"]
# Every rule's `container:` (software.container): a .sif path or docker:// URL, used only with
# `snakemake --software-deployment-method apptainer` (docs/cluster.md); None = no container.
CONTAINER = config["software"]["container"]
SWEEP_TABLE = config["sweep"]["table"]
# results/<scene>/ (or results/<scene>/<case>/ in a sweep); shareable stages (geometry, dem,
# bridge) work in STAGE_DIR[...], which in a sweep is a folder named by the hash of the config
# they depend on, so cases that differ only downstream reuse them (workflow_scripts/sweep/cases.py).
RESULTS = results_dir(config)
STAGE_DIR = stage_dirs(config)
BENCH = f"{RESULTS}/benchmarks"
FEED = config["feed"]["source"]
MODEL = config["compaction"]["model"]


# Each stage file registers the outputs a scene-level run of it should produce, e.g.
#   STAGE_TARGETS["dem"] = [...]
STAGE_TARGETS = {}


def stage_targets(name):
    return list(STAGE_TARGETS.get(name, []))


def default_targets():
    """What `snakemake` builds for this scene when no target is named (docs/method.md §8).

    compaction.model = johanson answers analytically: provenance and the rolling-theory outputs
    only (no geometry, no FreeFEM). Otherwise: geometry, the DEM chain when the feed is a DEM,
    the FEM and what follows it; a steady uniform feed adds the cross-check of the FEM against
    Johanson's theory. The materials stage (material plots, the FreeFEM-against-Python closed-die
    verification) is no result of a scene: it runs when asked, `snakemake ... materials`, and in
    the test suite.
    """
    targets = [f"{RESULTS}/provenance/versions.json"]
    if MODEL == "johanson":
        return targets + stage_targets("johanson")
    targets += stage_targets("geometry")  # (the DEM set comes with the DEM)
    if FEED == "dem":
        targets += stage_targets("dem") + stage_targets("bridge")
    targets.append(f"{RESULTS}/inlet/inlet_velocity.txt")
    targets += stage_targets("fem") + stage_targets("ribbon")
    if FEED == "uniform":
        targets += stage_targets("crosscheck")
    return targets


def inlet_feed_input(wildcards):
    if FEED == "dem":
        return [f"{STAGE_DIR['bridge']}/inlet_velocity_dem.txt"]
    if FEED == "file":
        return [str(REPO / config["feed"]["file"])]
    return []


def fem_freefem_sources():
    """The FreeFEM files the FEM of this scene's dimension reads (rerun trigger of fem_solve):
    every shared include and the dimension's own folder; the elastoplastic model (fem.model dpc) also
    the compiled return map's source."""
    root = REPO / "freefem"
    folder = root / "fem" / ("plane_strain" if int(config["fem"]["dimension"]) == 2 else "three_d")
    dpc = config["fem"].get("model") == "dpc"
    plugins = sorted(str(p) for p in (root / "plugins").glob("*.cpp")) if dpc else []
    # the 3-D elastoplastic case reads the plane-strain model's parameters (the section's geometry)
    shared_2d = [str(root / "fem" / "plane_strain" / "parameters.idp")] if dpc and folder.name == "three_d" else []
    return (
        sorted(str(p) for p in (root / "common").glob("*.idp"))
        + sorted(str(p) for p in folder.glob("*.[ie]dp"))
        + shared_2d
        + plugins
    )


def fem_material_path():
    """The material file named by fem.material (absolute, or relative to the repository)."""
    path = Path(config["fem"]["material"])
    return str(path if path.is_absolute() else REPO / path)


onstart:
    # after the plan, before the first job (never in a dry run): tools and results folder
    from workflow_scripts.common.preflight import PreflightError, check as preflight_check

    try:
        preflight_check([job.rule.name for job in workflow.dag.needrun_jobs()], config, RESULTS)
    except PreflightError as _exc:
        sys.stderr.write(f"{_exc}\nrollsim: refused before any job ran.\n")
        sys.exit(1)
