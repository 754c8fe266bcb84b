"""One entry point for every stage script: run by Snakemake's ``script:`` directive or standalone.

A rule script ends with::

    if __name__ == "__main__":
        run_stage(globals(), from_snakemake, main)

Under Snakemake the ``snakemake`` object is in the script's globals: ``from_snakemake(smk)`` runs
with stdout and stderr sent to the rule's log file. Standalone, ``main()`` parses the command line
and its return value is the exit code (the PyPSA-Eur pattern of scripts that debug outside the
workflow). Scripts run through ``script:`` are executed as plain files, not package modules: they
use absolute imports and cannot start with ``from __future__ import``.
"""
import sys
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
            yield
        except Exception as exc:  # the log must say why the job failed, then Snakemake reports it
            print(f"rollsim: {type(exc).__name__}: {exc}", file=fh)
            raise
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
        sys.exit(main())
    if redirect_log:
        with logged(smk):
            from_snakemake(smk)
    else:
        from_snakemake(smk)
