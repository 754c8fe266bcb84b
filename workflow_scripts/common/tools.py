"""Version probes of the external tools, one place for all of them (provenance, run records).

``cfg`` (optional): a config whose ``software.runtime`` says where the tools run; under podman
the probe runs inside ``software.image`` (workflow_scripts/common/runtime.py).
"""
import re
import subprocess
from typing import Mapping

from workflow_scripts.common.runtime import probe_command, without_slurm


def _output(cmd: list[str], timeout: float = 30) -> str:
    """stdout + stderr of ``cmd`` ('' if it cannot run): a probe never fails the stage."""
    try:
        # without SLURM_*: `liggghts -h` in a Slurm job step would abort in MPI_Init (runtime.SLURM_PREFIXES)
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL,
                              env=without_slurm())
        return proc.stdout + proc.stderr
    except (OSError, subprocess.SubprocessError):
        return ""


def liggghts_version(cfg: Mapping | None = None) -> str:
    """The version LIGGGHTS prints for ``-h`` (e.g. '3.8.0'), or 'not installed'."""
    m = re.search(r"LIGGGHTS \(Version ([^,)]+)", _output(probe_command(["liggghts", "-h"], cfg), timeout=120))
    return m.group(1).strip() if m else "not installed"


def freefem_version(cfg: Mapping | None = None) -> str:
    """The version FreeFEM prints when run without a script (the Debian 4.11 package says 4.9)."""
    m = re.search(r"version\s+([0-9.]+)", _output(probe_command(["FreeFem++"], cfg), timeout=120))
    return m.group(1) if m else "not installed"


def debian_package_version(name: str, cfg: Mapping | None = None) -> str:
    """The installed version of Debian package ``name``, or 'not installed'."""
    out = _output(probe_command(["dpkg-query", "-W", "-f=${Version}", name], cfg), timeout=120).strip()
    return out if out and "no packages" not in out else "not installed"


def git_state(repo) -> dict:
    """Commit and dirty flag of the checkout at ``repo`` (tracked files only)."""
    commit = _output(["git", "-C", str(repo), "rev-parse", "HEAD"]).strip()
    status = _output(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"])
    return {"commit": commit if re.fullmatch(r"[0-9a-f]{40}", commit) else "unknown",
            "dirty": bool(status.strip())}
