"""Provenance of a results folder: the resolved config, tool versions, git commit and seeds.

Every ``results/<scene>/`` gets ``provenance/config.yaml`` (the validated config that made it)
and ``provenance/versions.json`` (LIGGGHTS, FreeFEM, Python and package versions, the git commit
and whether the tree was dirty, the seeds, host facts). Standalone:
``python -m workflow_scripts.provenance.record --scene ci --outdir results/ci/provenance``.
"""

import argparse
import datetime as _dt
import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Mapping

import yaml

from workflow_scripts.common.atomic import write_json_atomic, write_text_atomic
from workflow_scripts.common.config import REPO_ROOT
from workflow_scripts.common.entry import run_stage
from workflow_scripts.common.runtime import settings as runtime_settings
from workflow_scripts.common.tools import (
    debian_package_version,
    freefem_version,
    git_state,
    liggghts_version,
)

PACKAGES = ("snakemake", "numpy", "scipy", "pandas", "meshio", "matplotlib", "PyYAML", "jsonschema", "pytest")


def collect_versions(cfg: Mapping) -> dict:
    """Everything needed to say which software and seeds produced a results folder."""
    pkgs = {}
    for name in PACKAGES:
        try:
            pkgs[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pkgs[name] = "not installed"
    return {
        "scene": cfg["scene"],
        "seed": int(cfg["seed"]),
        "liggghts": liggghts_version(cfg),
        "freefem": freefem_version(cfg),
        "debian_packages": {n: debian_package_version(n, cfg) for n in ("liggghts", "freefem++", "libfreefem++")},
        # where the solvers ran (software.runtime: host, or the podman image)
        "software_runtime": {k: v for k, v in runtime_settings(cfg).items() if k in ("runtime", "image", "container")},
        "python": platform.python_version(),
        "python_packages": pkgs,
        "git": git_state(REPO_ROOT),
        "host": {"machine": platform.machine(), "system": platform.platform(), "cpus": os.cpu_count()},
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


def write_provenance(cfg: Mapping, config_out: str | Path, versions_out: str | Path) -> None:
    """Write the resolved config (YAML) and versions (JSON) atomically."""
    write_text_atomic(config_out, yaml.safe_dump(dict(cfg), sort_keys=False))
    write_json_atomic(versions_out, collect_versions(cfg))


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.validation import load_validated_or_exit

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", action="append", default=[], help="scene name or overlay YAML (repeatable)")
    ap.add_argument("--outdir", required=True)
    args = ap.parse_args(argv)
    cfg = load_validated_or_exit(*args.scene)
    out = Path(args.outdir)
    write_provenance(cfg, out / "config.yaml", out / "versions.json")
    print(f"wrote {out}/config.yaml and versions.json")
    return 0


def from_snakemake(smk) -> None:
    write_provenance(smk.config, smk.output.config, smk.output.versions)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
