"""One entry point for every stage script: run by Snakemake's ``script:`` directive or standalone.

A rule script ends with::

    if __name__ == "__main__":
        run_stage(globals(), from_snakemake, main)

Under Snakemake the ``snakemake`` object is in the script's globals: ``from_snakemake(smk)`` runs
with stdout and stderr sent to the rule's log file; a failure prints one line on stderr (rule,
error, the log to read) and appends the traceback to the log. Standalone, ``main()`` parses the command line
and its return value is the exit code (the PyPSA-Eur pattern of scripts that debug outside the
workflow); a failure there is one line too, or the traceback with ROLLSIM_TRACEBACK=1. Scripts run through ``script:`` are executed as plain files, not package modules: they
use absolute imports and cannot start with ``from __future__ import``.
"""
import sys
import traceback
from contextlib import contextmanager
from typing import Callable


@contextmanager
def logged(smk):
    """Send stdout and stderr of the block to the rule's first log file (line-buffered)."""
    if not getattr(smk, "log", None):
        yield
        return
    with open(smk.log[0], "w", buffering=1) as fh:
        old_out, old_err = sys.stdout, sys.stderr
        sys.stdout = sys.stderr = fh
        try:
            yield               # a failure is written to the log by job_failure (with its traceback)
        finally:
            sys.stdout, sys.stderr = old_out, old_err


def snakemake_object():
    """The ``snakemake`` object when running under Snakemake's ``script:``, else None."""
    import __main__

    return getattr(__main__, "snakemake", None)


def run_stage(namespace: dict, from_snakemake: Callable, main: Callable | None = None,
              redirect_log: bool = True) -> None:
    """Run a stage script: ``from_snakemake(smk)`` under Snakemake, else ``sys.exit(main())``.

    ``redirect_log=False`` for stages that write their rule's log themselves (a tool's output
    streamed line by line while it runs).
    """
    smk = namespace.get("snakemake")
    if smk is None:
        if main is None:
            sys.exit(f"{namespace.get('__file__', 'this script')}: runs only as a Snakemake rule script")
        sys.exit(standalone(main, namespace.get("__file__", "stage")))
    try:
        if redirect_log:
            with logged(smk):
                from_snakemake(smk)
        else:
            from_snakemake(smk)
    except Exception as exc:
        sys.exit(job_failure(smk, exc))


def standalone(main: Callable, script: str) -> int:
    """``main()`` of a stage run from the command line: a failure prints one line (script, error)
    on stderr and exits 1; ROLLSIM_TRACEBACK=1 shows the traceback instead (debugging)."""
    import os

    try:
        return main()
    except Exception as exc:
        if os.environ.get("ROLLSIM_TRACEBACK") == "1":
            raise
        message = " ".join(str(exc).split()) or type(exc).__name__
        sys.stderr.write(f"rollsim: {script} failed: {type(exc).__name__}: {message} "
                         "(ROLLSIM_TRACEBACK=1 shows the traceback)\n")
        return 1


def job_failure(smk, exc: BaseException) -> int:
    """A failed job says why in one line on stderr (rule, error, the log to read); the traceback
    goes to the end of the rule's log, not to the terminal. Returns the exit code (1)."""
    log = smk.log[0] if getattr(smk, "log", None) else None
    message = " ".join(str(exc).split()) or type(exc).__name__
    if log:
        try:
            with open(log, "a") as fh:
                fh.write(f"rollsim: {type(exc).__name__}: {exc}\n")
                fh.write("".join(traceback.format_exception(exc)))
        except OSError:
            log = None
    where = f" (details: {log})" if log else ""
    sys.stderr.write(f"rollsim: rule {getattr(smk, 'rule', '?')} failed: {type(exc).__name__}: {message}{where}\n")
    return 1
