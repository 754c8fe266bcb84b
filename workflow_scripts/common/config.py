"""Loading and merging rollsim configurations.

The base configuration is ``config/config.yaml``; a scene is an overlay merged on top of it
(the same deep merge Snakemake applies to ``--configfile``). Standalone scripts use
:func:`load_config` so they see exactly the configuration a Snakemake run would.
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Mapping

import yaml

REPO_ROOT = Path(__file__).resolve().parents[2]
BASE_CONFIG = REPO_ROOT / "config" / "config.yaml"
SCHEMA = REPO_ROOT / "config" / "schema.yaml"
SCENES_DIR = REPO_ROOT / "config" / "scenes"


def deep_merge(base: Mapping[str, Any], overlay: Mapping[str, Any]) -> dict:
    """Return ``base`` updated recursively by ``overlay`` (mappings merge, other values replace)."""
    merged = copy.deepcopy(dict(base))
    for key, value in overlay.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def read_yaml(path: str | Path) -> dict:
    with open(path) as fh:
        data = yaml.safe_load(fh) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: top level must be a mapping, got {type(data).__name__}")
    return data


def resolve_repo_path(path: str | Path) -> Path:
    """A config path: absolute, or relative to the repository root."""
    p = Path(path)
    return p if p.is_absolute() else REPO_ROOT / p


def scene_path(scene: str) -> Path:
    """Path of a scene overlay given its name or a path."""
    p = Path(scene)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    path = SCENES_DIR / f"{scene}.yaml"
    if not path.is_file():
        if p.suffix in (".yaml", ".yml"):
            raise FileNotFoundError(f"config overlay {p} not found")
        known = ", ".join(sorted(q.stem for q in SCENES_DIR.glob("*.yaml")))
        raise FileNotFoundError(f"unknown scene '{scene}': no {path} (scenes: {known})")
    return path


def load_config(*overlays: str | Path | Mapping[str, Any], base: str | Path = BASE_CONFIG) -> dict:
    """Base config merged with each overlay in turn (a scene name, a YAML path or a mapping)."""
    cfg = read_yaml(base)
    for ov in overlays:
        if isinstance(ov, Mapping):
            cfg = deep_merge(cfg, ov)
        else:
            cfg = deep_merge(cfg, read_yaml(scene_path(str(ov))))
    return cfg


def get(cfg: Mapping[str, Any], dotted: str) -> Any:
    """``get(cfg, "dem.particle.radius")`` -> value; KeyError names the missing key."""
    node: Any = cfg
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise KeyError(f"config key '{dotted}' is missing (at '{part}')")
        node = node[part]
    return node
