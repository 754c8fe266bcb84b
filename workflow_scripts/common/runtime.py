"""Where the external solvers run: on this machine, or inside the rollsim image with podman.

``software.runtime`` (config/schema.yaml) decides it for every LIGGGHTS and FreeFEM launch:

* ``host`` (default): the executables on PATH (Debian's ``liggghts``, ``FreeFem++``, ``mpirun``);
  :func:`wrap` returns the command unchanged.
* ``podman``: the same command inside ``software.image`` (built by ``envs/build-images.sh``)::

      podman --runtime runc run --rm --network none --ulimit nofile=S:H --ulimit nproc=S:H --shm-size 1g \\
          -v <repo>:<repo> -v <workdir>:<workdir> [-v <cwd>:<cwd>] -w <cwd> -e NAME=VALUE ... <image> <cmd>

  ``<repo>`` is the repository (FreeFEM scripts, includes), ``<workdir>`` the Snakemake working
  directory (results/, the inputs of the job), ``<cwd>`` the folder the solver runs in; all are
  mounted at their own path, so absolute paths in input files mean the same thing inside.
  Only the variables the caller names are passed into the container (never SLURM_*: OpenMPI in
  the image then launches its ranks locally, as on the host).

The Python stages themselves always run where Snakemake runs them (host, or an Apptainer image
with ``--software-deployment-method apptainer`` and the rules' ``container:``, docs/cluster.md).
Both launchers (workflow_scripts/dem/run.py, workflow_scripts/common/freefem.py) go through
:func:`executable` and :func:`wrap`; nothing else builds a solver command line.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from workflow_scripts.common.config import REPO_ROOT

RUNTIMES = ("host", "podman")
DEFAULT_IMAGE = "localhost/rollsim:bookworm"
#: defaults of the ``software`` block (the schema fills the same values into a validated config)
DEFAULTS = {
    "runtime": "host",
    "image": DEFAULT_IMAGE,
    "container": None,
    "podman": {
        "executable": "podman",
        "oci_runtime": "runc",
        "ulimits": None,          # None: this process's nofile and nproc limits (see host_ulimits)
        "shm_size": "1g",
        "extra_args": [],
    },
}
#: host variables passed into the container when set (thread counts of BLAS/OpenMP in FreeFEM)
PASS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


#: variables hidden from a solver started without mpirun inside a Slurm job (dem/run.py, the
#: version probes in common/tools.py): Debian's OpenMPI would take the job step for an srun direct
#: launch, find no Slurm PMI and abort in MPI_Init; without them LIGGGHTS starts as a singleton
SLURM_PREFIXES = ("SLURM_", "PMI_", "PMIX_", "OMPI_MCA_ess", "OMPI_MCA_orte_ess")


def without_slurm(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """``environ`` (default os.environ) without the SLURM_PREFIXES variables."""
    environ = os.environ if environ is None else environ
    return {k: v for k, v in environ.items() if not k.startswith(SLURM_PREFIXES)}


class RuntimeConfigError(ValueError):
    """``software`` names an unknown runtime or an unusable image."""


def settings(cfg: Mapping | None = None) -> dict:
    """The ``software`` block of ``cfg`` with every default filled in (``cfg`` may be None, a whole
    config, or a ``software`` block itself)."""
    block: Mapping = {}
    if cfg is not None:
        block = cfg.get("software", cfg if "runtime" in cfg else {}) or {}
    out = {k: v for k, v in DEFAULTS.items() if k != "podman"}
    out.update({k: v for k, v in block.items() if k != "podman"})
    out["podman"] = {**DEFAULTS["podman"], **(block.get("podman") or {})}
    if out["runtime"] not in RUNTIMES:
        raise RuntimeConfigError(f"software.runtime = {out['runtime']!r}: expected one of {', '.join(RUNTIMES)}")
    if out["runtime"] == "podman" and not str(out.get("image") or "").strip():
        raise RuntimeConfigError("software.runtime = podman needs software.image (e.g. localhost/rollsim:bookworm)")
    return out


#: nproc ceiling podman's runc accepts on the reference host (32768 works, 65536 is refused)
NPROC_CAP = 32768


def host_ulimits() -> list[str]:
    """``nofile`` and ``nproc`` limits for podman's ``--ulimit``: this process's own, nproc capped
    at NPROC_CAP. Explicit limits are needed: podman's defaults (nofile 1048576, nproc = the host's)
    are refused by runc on container hosts like the reference one ("error setting rlimit type 7",
    then "type 6"), so every podman call of rollsim names them."""
    import resource

    def fmt(v: int, cap: int | None = None) -> str:
        if cap is not None and (v == resource.RLIM_INFINITY or v > cap):
            return str(cap)
        return "-1" if v == resource.RLIM_INFINITY else str(v)
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    nsoft, nhard = resource.getrlimit(resource.RLIMIT_NPROC)
    return [f"nofile={fmt(soft)}:{fmt(hard)}", f"nproc={fmt(nsoft, NPROC_CAP)}:{fmt(nhard, NPROC_CAP)}"]


def executable(name: str, cfg: Mapping | None, hint: str, error: type[Exception] = FileNotFoundError) -> str:
    """The program to start for tool ``name``: its absolute path on the host (``error`` with
    ``hint`` if it is not on PATH), or the bare name, resolved on the image's PATH, under podman."""
    if settings(cfg)["runtime"] == "podman":
        return name
    exe = shutil.which(name)
    if exe is None:
        raise error(f"{name} not found: {hint}")
    return exe


def _mounts(folders: Iterable[str | Path]) -> list[str]:
    """Absolute, existing, de-duplicated folders; one nested in another listed folder is dropped."""
    paths: list[Path] = []
    for f in folders:
        if f is None:
            continue
        p = Path(f).absolute()
        if p not in paths:
            paths.append(p)
    keep = [p for p in paths if not any(q != p and p.is_relative_to(q) for q in paths)]
    return [str(p) for p in keep]


def wrap(cmd: Sequence[str], cfg: Mapping | None, cwd: str | Path, env: Mapping[str, str] | None = None,
         mounts: Iterable[str | Path] = (), workdir: str | Path | None = None) -> list[str]:
    """``cmd`` as it must be started from ``cwd`` under ``software.runtime``.

    host: ``cmd`` itself (``env`` is the caller's business, as before). podman: the container
    command line; ``env`` (plus PASS_ENV from the host, if set) is passed with ``-e``; the
    repository, ``workdir`` (default: the current directory, Snakemake's working directory),
    ``cwd`` and ``mounts`` are bind-mounted at their own paths.
    """
    s = settings(cfg)
    cmd = [str(c) for c in cmd]
    if s["runtime"] == "host":
        return cmd
    pm = s["podman"]
    cwd = Path(cwd).absolute()
    line = [pm["executable"]]
    if pm.get("oci_runtime"):
        line += ["--runtime", pm["oci_runtime"]]
    line += ["run", "--rm", "--network", "none"]
    for u in host_ulimits() if pm.get("ulimits") is None else pm["ulimits"]:
        line += ["--ulimit", str(u)]
    if pm.get("shm_size"):
        line += ["--shm-size", str(pm["shm_size"])]
    if hasattr(os, "geteuid") and os.geteuid() != 0:
        line += ["--userns", "keep-id"]            # rootless: files in results/ stay the user's
    for m in _mounts([REPO_ROOT, workdir or os.getcwd(), cwd, *mounts]):
        line += ["-v", f"{m}:{m}"]
    line += ["-w", str(cwd)]
    passed = {k: os.environ[k] for k in PASS_ENV if k in os.environ}
    passed.update(env or {})
    for k in sorted(passed):
        line += ["-e", f"{k}={passed[k]}"]
    line += [str(a) for a in pm.get("extra_args") or []]
    return line + [s["image"]] + cmd


def probe_command(cmd: Sequence[str], cfg: Mapping | None) -> list[str]:
    """A short version probe (``liggghts -h``, ``FreeFem++``) under ``software.runtime``."""
    return wrap(cmd, cfg, cwd=os.getcwd(), mounts=())
