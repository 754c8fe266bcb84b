"""Run one rule (or any targets) of the real workflow through Snakemake, in a scratch directory.

``run_rule(targets, tmp_path, scene="ci", overrides={...})`` runs the repository's Snakefile with
``--directory tmp_path`` so results land under ``tmp_path/results/<scene>/`` and nothing in the
checkout is touched. ``overrides`` is a nested mapping merged over the scene (written to a YAML
overlay). ``fixtures`` maps destination paths (relative to ``tmp_path``) to files or folders to copy
in first, e.g. a committed DEM fixture placed where the DEM rule would have written it, so a
downstream rule runs on it. Floats in outputs are compared with tolerances by the tests, never
byte by byte.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Iterable, Mapping

import yaml

REPO = Path(__file__).resolve().parent.parent
SNAKEMAKE = [sys.executable, "-m", "snakemake"]


class RuleFailed(AssertionError):
    pass


def snakemake_cmd(tmp_path: Path, scene: str | Iterable[str] | None, overrides: Mapping | None,
                  extra: Iterable[str] = ()) -> list[str]:
    cmd = SNAKEMAKE + ["-s", str(REPO / "Snakefile"), "--directory", str(tmp_path)]
    configfiles = []
    # a scene name, or several layered in order (e.g. ("ci", "ci-screw-sweep")); a Path is an
    # overlay file used as it is (e.g. YAML text a test wrote)
    for name in ([scene] if isinstance(scene, (str, Path)) else list(scene or [])):
        configfiles.append(str(name) if isinstance(name, Path) else str(REPO / "config" / "scenes" / f"{name}.yaml"))
    if overrides:
        ov = tmp_path / "overrides.yaml"
        ov.write_text(yaml.safe_dump(dict(overrides)))
        configfiles.append(str(ov))
    if configfiles:
        cmd += ["--configfile", *configfiles]
    return cmd + list(extra)


def run_snakemake(tmp_path: Path, targets: Iterable[str] = (), scene: str | Path | Iterable | None = "ci",
                  overrides: Mapping | None = None, cores: int = 1, extra: Iterable[str] = (),
                  check: bool = True, timeout: float = 900) -> subprocess.CompletedProcess:
    tmp_path = Path(tmp_path)
    tmp_path.mkdir(parents=True, exist_ok=True)
    cmd = snakemake_cmd(tmp_path, scene, overrides, ["--cores", str(cores), *targets, *extra])
    env = dict(os.environ, FF_LOADPATH="/usr/lib/freefem++")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env,
                          stdin=subprocess.DEVNULL)
    if check and proc.returncode != 0:
        raise RuleFailed(f"snakemake failed (exit {proc.returncode}): {' '.join(cmd)}\n"
                         f"--- stdout ---\n{proc.stdout[-4000:]}\n--- stderr ---\n{proc.stderr[-6000:]}")
    return proc


def run_rule(targets: Iterable[str], tmp_path: Path, scene: str | None = "ci",
             overrides: Mapping | None = None, fixtures: Mapping[str, str | Path] | None = None,
             allowed_rules: Iterable[str] | None = None, cores: int = 1,
             extra: Iterable[str] = ()) -> subprocess.CompletedProcess:
    """Build ``targets`` (paths relative to tmp_path, or rule names) with the real workflow.

    ``allowed_rules`` restricts which rules may run (Snakemake ``--allowed-rules``): with
    ``fixtures`` standing in for upstream outputs, only the rule under test runs.
    """
    tmp_path = Path(tmp_path)
    for dest, src in (fixtures or {}).items():
        d = tmp_path / dest
        d.parent.mkdir(parents=True, exist_ok=True)
        if Path(src).is_dir():
            shutil.copytree(src, d, dirs_exist_ok=True)
        else:
            shutil.copy2(src, d)
    extra = list(extra)
    if allowed_rules:
        extra += ["--allowed-rules", *allowed_rules]
    return run_snakemake(tmp_path, targets, scene=scene, overrides=overrides, cores=cores, extra=extra)


DEM_FIXTURE = REPO / "tests" / "fixtures" / "dem_ci"


def place_dem_fixture(tmp_path: Path, scene: str = "ci") -> Path:
    """The scene's DEM machine (rule geometry_dem), then the committed real ci DEM output copied
    where dem_run would have written it, newer than the machine, so Snakemake takes it as up to
    date and the bridge rules run on it. Returns the DEM output folder."""
    run_rule(["geometry_dem"], tmp_path, scene=scene, allowed_rules=["geometry_dem"])
    dem = Path(tmp_path) / "results" / scene / "dem"
    shutil.copytree(DEM_FIXTURE, dem)
    for path in [dem, *dem.rglob("*")]:
        os.utime(path)
    return dem


def dry_run(tmp_path: Path, targets: Iterable[str] = (), scene: str | None = "ci",
            overrides: Mapping | None = None, timeout: float = 900) -> subprocess.CompletedProcess:
    """``snakemake -n``: the job plan as Snakemake prints it (for DAG and rerun tests)."""
    return run_snakemake(tmp_path, targets, scene=scene, overrides=overrides, extra=["-n", "--quiet", "rules"],
                         check=False, timeout=timeout)


def planned_jobs(output: str) -> dict[str, int]:
    """{rule: count} from the "Job stats" table Snakemake prints for a (dry) run; {} if none."""
    import re

    if "Job stats:" not in output:
        return {}
    stats = output.split("Job stats:")[1].split("total")[0]
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\S+)\s+(\d+)$", stats, re.M)}
