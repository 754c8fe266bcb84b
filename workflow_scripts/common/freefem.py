"""Running FreeFEM from the workflow: parameter files and a checked launcher.

Contract shared by every FreeFEM stage:

* The rule writes ``params.idp`` into the job's run directory with :func:`write_params_idp`
  (one ``real/int/string name = value;`` line per parameter); ``.edp`` scripts hold no magic
  numbers and ``include "params.idp"``.
* :func:`run_freefem` starts ``FreeFem++`` with the run directory as working directory,
  ``FF_LOADPATH=/usr/lib/freefem++`` (plugins load only from there on Debian, docs/method.md §10) and
  ``FF_INCLUDEPATH=<repo>/freefem`` (shared ``.idp`` includes). FreeFEM may exit 0 after a
  compile or runtime error, so the log is scanned as well as the exit status.
* ``software.runtime`` (``cfg`` argument) decides whether FreeFEM runs on the host or in the
  rollsim image (workflow_scripts/common/runtime.py, the one place that builds the command line).
"""
from __future__ import annotations

import fcntl
import hashlib
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Mapping

from workflow_scripts.common import runtime
from workflow_scripts.common.atomic import write_text_atomic
from workflow_scripts.common.config import REPO_ROOT

FREEFEM_DIR = REPO_ROOT / "freefem"
FF_LOADPATH = "/usr/lib/freefem++"
# compiled FreeFEM plugins (freefem/plugins/*.cpp): built on first use, never committed
PLUGIN_SOURCES = FREEFEM_DIR / "plugins"
PLUGIN_BUILD_DIR = REPO_ROOT / ".build" / "freefem"
FF_HEADER = Path("/usr/include/freefem++/ff++.hpp")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9]*$")
# FreeFEM prints these on failures it does not always turn into a non-zero exit status.
_ERROR_PATTERNS = re.compile(
    r"(Compile error|Error line number|Exec error|ExecError|Assertion fail|"
    r"lex: Error|MUMPS.*error|Error: |UMFPACK.*(failed|error)|Sorry)", re.IGNORECASE)


class FreeFemError(RuntimeError):
    """FreeFEM failed; the message carries the log tail."""


def format_param(name: str, value) -> str:
    """One FreeFEM declaration for ``value`` (bool/int -> int, float -> real, str -> string)."""
    if not _NAME.match(name):
        raise ValueError(f"FreeFEM parameter name {name!r} must be alphanumeric (FreeFEM has no '_' in names)")
    if isinstance(value, bool):
        return f"int {name} = {int(value)};"
    if isinstance(value, int):
        return f"int {name} = {value};"
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"FreeFEM parameter {name} = {value} is not finite")
        return f"real {name} = {value!r};"
    if isinstance(value, str):
        if '"' in value or "\n" in value:
            raise ValueError(f"FreeFEM string parameter {name} must not contain quotes or newlines")
        return f'string {name} = "{value}";'
    raise TypeError(f"FreeFEM parameter {name}: unsupported type {type(value).__name__}")


def write_params_idp(path: str | Path, params: Mapping[str, object], header: str = "") -> Path:
    """Write ``params`` as a FreeFEM include file, atomically (tmp file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"// {line}" for line in header.splitlines()] if header else []
    lines.append("// written by rollsim (workflow_scripts/common/freefem.py); do not edit")
    lines += [format_param(k, v) for k, v in params.items()]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def freefem_executable(cfg: Mapping | None = None) -> str:
    return runtime.executable("FreeFem++", cfg, "install it with 'apt-get install freefem++ libfreefem++' "
                              "(or run 'make setup')", error=FreeFemError)


def _plugin_digest(source: Path) -> str:
    """Source and FreeFEM's plugin header: a new FreeFEM package rebuilds the plugins."""
    header = FF_HEADER.read_bytes() if FF_HEADER.exists() else b""
    return hashlib.sha256(source.read_bytes() + hashlib.sha256(header).digest()).hexdigest()


def ensure_plugins(build_dir: Path = PLUGIN_BUILD_DIR) -> Path:
    """Compile every freefem/plugins/*.cpp with ff-c++ into ``build_dir`` unless its .so is current.

    A stamp next to each .so holds the hash of its source (and the FreeFEM version); a build runs
    in a temporary folder and is moved in atomically, under a lock, so parallel jobs build once.
    Returns ``build_dir`` (for FF_LOADPATH). Raises FreeFemError naming the missing tool.
    """
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    with open(build_dir / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        for source in sorted(PLUGIN_SOURCES.glob("*.cpp")):
            digest = _plugin_digest(source)
            library, stamp = build_dir / f"{source.stem}.so", build_dir / f"{source.stem}.sha256"
            if library.exists() and stamp.exists() and stamp.read_text().strip() == digest:
                continue
            ffcxx = shutil.which("ff-c++")
            if ffcxx is None or not FF_HEADER.exists() or shutil.which("g++") is None:
                raise FreeFemError(f"cannot build the FreeFEM plugin {source.name}: it needs ff-c++, the FreeFEM "
                                   f"headers ({FF_HEADER}) and g++; install them with 'apt-get install "
                                   f"libfreefem++-dev g++' (or run 'make setup')")
            with tempfile.TemporaryDirectory(dir=build_dir) as tmp:
                shutil.copy2(source, tmp)
                proc = subprocess.run([ffcxx, source.name], cwd=tmp, capture_output=True, text=True)
                built = Path(tmp) / library.name
                if proc.returncode != 0 or not built.exists():
                    tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-15:])
                    raise FreeFemError(f"ff-c++ failed to build {source.name} (exit {proc.returncode}):\n{tail}")
                os.replace(built, library)
            write_text_atomic(stamp, digest + "\n")
    return build_dir


# thread counts of the BLAS libraries FreeFEM's MUMPS_seq may load (Debian: OpenBLAS)
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def run_freefem(script: str | Path, workdir: str | Path, log: str | Path | None = None,
                args: list[str] | None = None, timeout: float | None = None,
                echo: bool = False, cfg: Mapping | None = None) -> str:
    """Run ``FreeFem++ script`` in ``workdir``; return its output, raise FreeFemError on failure.

    ``echo`` streams FreeFEM's output to stdout while it runs (progress on long solves); ``cfg``
    (a config or its ``software`` block) says where FreeFEM runs (host by default).
    """
    script = Path(script).resolve()
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    plugins = ensure_plugins()
    # FreeFEM separates FF_LOADPATH entries with ';'. One BLAS thread: MUMPS_seq's dense kernels
    # round differently with another thread count, and the spin-up then ends on another step
    # (uniform-feed, 21 x 24: ribbon density 0.569966 with one OpenBLAS thread, 0.569771 with two),
    # so a standalone run must use the one thread a Snakemake job gets (rules: threads 1).
    ff_env = {"FF_LOADPATH": f"{plugins};{FF_LOADPATH}", "FF_INCLUDEPATH": str(FREEFEM_DIR),
              **{name: "1" for name in BLAS_THREAD_VARIABLES}}
    env = {**os.environ, **ff_env}
    cmd = [freefem_executable(cfg), "-nw", "-ne", "-v", "0", str(script)] + list(args or [])
    cmd = runtime.wrap(cmd, cfg, cwd=workdir, env=ff_env, mounts=[script.parent, plugins])
    proc = subprocess.Popen(cmd, cwd=workdir, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, bufsize=1)
    chunks = []
    assert proc.stdout is not None
    # the log is written line by line, so a long 3-D run shows its progress in the rule's log file
    # (and an interrupted run leaves its steps there); a log is not a result, so not atomic
    log_file = None
    if log is not None:
        Path(log).parent.mkdir(parents=True, exist_ok=True)
        log_file = open(log, "w")
    try:
        for line in proc.stdout:
            chunks.append(line)
            if log_file is not None:
                log_file.write(line)
                log_file.flush()
            if echo:
                sys.stdout.write(line)
                sys.stdout.flush()
        rc = proc.wait(timeout=timeout)
    finally:
        if log_file is not None:
            log_file.close()
    output = "".join(chunks)
    bad = _ERROR_PATTERNS.search(output)
    if rc != 0 or bad:
        tail = "\n".join(output.splitlines()[-25:])
        why = f"exit status {rc}" if rc != 0 else f"log reports '{bad.group(0)}'"
        raise FreeFemError(f"FreeFEM {script.name} failed in {workdir} ({why}):\n{tail}")
    return output
