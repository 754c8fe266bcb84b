"""Checks run once the job plan is known and before the first job starts (Snakemake ``onstart``).

The config is validated when the workflow is parsed (common/validation.py); what only the plan
decides is checked here: every external tool a planned job starts is on PATH, and the results
folder can be written. A problem is one line naming the tool or the folder; no job has run and
nothing is written under results/. A dry run (``snakemake -n``) skips these checks, so the plan
of a scene can be inspected on a machine without the tools.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterable, Mapping

#: rule -> the executables its job starts (install hints in TOOL_HINTS)
RULE_TOOLS = {
    "dem_run": ("liggghts",),
    "fem_solve": ("FreeFem++",),
    "materials_die_freefem": ("FreeFem++",),
}
TOOL_HINTS = {
    "liggghts": "apt-get install liggghts (or make setup)",
    "FreeFem++": "apt-get install freefem++ libfreefem++ libfreefem++-dev g++ (or make setup)",
    "mpirun": "apt-get install openmpi-bin (or make setup), or set dem.mpi_processes: 1",
}


class PreflightError(RuntimeError):
    """One or more problems found before any job; ``str()`` is one line per problem."""

    def __init__(self, problems: Iterable[str]):
        self.problems = list(problems)
        super().__init__("\n".join(f"preflight error: {p}" for p in self.problems))


def tools_needed(rules: Iterable[str], cfg: Mapping) -> dict[str, list[str]]:
    """{executable: [planned rules that start it]} for the planned ``rules``; under
    ``software.runtime: podman`` the solvers are in the image and podman is what must be on PATH."""
    need: dict[str, list[str]] = {}
    in_image = (cfg.get("software") or {}).get("runtime", "host") == "podman"
    podman = ((cfg.get("software") or {}).get("podman") or {}).get("executable", "podman")
    for rule in sorted(set(rules)):
        tools = list(RULE_TOOLS.get(rule, ()))
        if rule == "dem_run" and int(cfg.get("dem", {}).get("mpi_processes", 1)) > 1:
            tools.append("mpirun")
        if in_image and tools:
            tools = [podman]
        for tool in tools:
            need.setdefault(tool, []).append(rule)
    return need


def missing_tools(rules: Iterable[str], cfg: Mapping, path: str | None = None) -> list[str]:
    out = []
    for tool, users in tools_needed(rules, cfg).items():
        if shutil.which(tool, path=path) is None:
            hint = TOOL_HINTS.get(tool, "apt-get install podman runc, then envs/build-images.sh "
                                        "(software.runtime: podman), or set software.runtime: host")
            out.append(f"{tool} not found on PATH, needed by {', '.join(users)}: {hint}")
    return out


def unwritable_folder(folder: str | Path) -> str | None:
    """Why ``folder`` cannot be created or written (None if it can), without creating it: the
    nearest existing ancestor must be a folder that accepts a new file (a probe, removed again;
    os.access is not enough for root or read-only mounts)."""
    folder = Path(folder).absolute()
    probe_dir = folder
    while not probe_dir.exists() and not probe_dir.is_symlink():
        probe_dir = probe_dir.parent
    if not probe_dir.is_dir():
        what = "a broken link" if probe_dir.is_symlink() and not probe_dir.exists() else "not a folder"
        return f"results folder {folder} cannot be created: {probe_dir} is {what}"
    try:
        fd, name = tempfile.mkstemp(prefix=".rollsim-write-probe-", dir=probe_dir)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        return f"results folder {folder} is not writable: {probe_dir}: {exc.strerror or exc}"
    return None


def check(rules: Iterable[str], cfg: Mapping, results: str | Path) -> None:
    """Raise PreflightError listing every problem of the plan (tools, results folder)."""
    rules = list(rules)
    problems = missing_tools(rules, cfg)
    freefem_rules = sorted(r for r in set(rules) if "FreeFem++" in RULE_TOOLS.get(r, ()))
    if freefem_rules and not problems:
        # the compiled DPC return map (freefem/plugins): built here once, not inside parallel jobs
        from workflow_scripts.common.freefem import FreeFemError, ensure_plugins

        try:
            ensure_plugins()
        except FreeFemError as exc:
            problems.append(f"{exc} (needed by {', '.join(freefem_rules)})".replace("\n", " "))
    if rules:
        why = unwritable_folder(results)
        if why:
            problems.append(why)
    if problems:
        raise PreflightError(problems)
