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

import math
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Mapping

from workflow_scripts.common import runtime
from workflow_scripts.common.atomic import write_text_atomic
from workflow_scripts.common.config import REPO_ROOT

FREEFEM_DIR = REPO_ROOT / "freefem"
FF_LOADPATH = "/usr/lib/freefem++"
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
    ff_env = {"FF_LOADPATH": FF_LOADPATH, "FF_INCLUDEPATH": str(FREEFEM_DIR)}
    env = {**os.environ, **ff_env}
    cmd = [freefem_executable(cfg), "-nw", "-ne", "-v", "0", str(script)] + list(args or [])
    cmd = runtime.wrap(cmd, cfg, cwd=workdir, env=ff_env, mounts=[script.parent])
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
