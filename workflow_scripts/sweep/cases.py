"""Batch sweeps: a table of cases, each a set of config overrides, run as one Snakemake invocation.

A sweep table (TSV or CSV, read with pandas) has a ``case`` column and one column per overridden
key, named by its dotted path (``operation.screw_rpm``); cells are parsed as YAML scalars, so
``48``, ``0.01`` and ``true`` keep their types. Each case is the scene's config with those
overrides; its results go to ``results/<scene>/<case>/``.

Stages whose inputs do not change between cases run once: a stage's working folder is named by a
hash of exactly the config it depends on (:data:`STAGE_DEPENDENCIES`), so two cases that differ
only in a FEM parameter share ``results/<scene>/shared/dem-<hash>/`` and its bridge folder. The
Snakefile (rules/sweep.smk) loads the workflow once per case as a Snakemake module and leaves out
the rules of a shared stage in every case after the first that needs it.
"""
import hashlib
import json
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import pandas as pd
import yaml

from workflow_scripts.common.atomic import savefig_atomic, write_csv_atomic
from workflow_scripts.common.config import deep_merge
from workflow_scripts.geometry.machine import DEM_GEOMETRY_KEYS

#: Config keys each shareable stage depends on (dotted paths). A stage's folder hash covers these
#: and the keys of the stages upstream of it.
STAGE_DEPENDENCIES: dict[str, list[str]] = {
    # the DEM machine: not the FEM gap (geometry.DEM_GEOMETRY_KEYS), so a gap sweep reuses the DEM;
    # the FEM set of the geometry is cheap and built per case
    "dem_geometry": list(DEM_GEOMETRY_KEYS),
    "dem": ["operation", "dem", "seed", "coarse_graining.width_over_radius"],
    "bridge": ["steady_state", "coarse_graining", "regrid", "fem.mesh", "fem.dimension",
               "fem.inlet_relative_density"],
}
STAGE_UPSTREAM = {"dem_geometry": [], "dem": ["dem_geometry"], "bridge": ["dem_geometry", "dem"]}
SHAREABLE_STAGES = tuple(STAGE_DEPENDENCIES)
_CASE_NAME = "^[A-Za-z0-9][A-Za-z0-9_.-]*$"


def _get(cfg: Mapping, dotted: str) -> Any:
    node: Any = cfg
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def nested(dotted: Mapping[str, Any]) -> dict:
    """{"a.b": 1, "a.c": 2} -> {"a": {"b": 1, "c": 2}}."""
    out: dict = {}
    for key, value in dotted.items():
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"sweep column '{key}' conflicts with another column at '{part}'")
        node[parts[-1]] = value
    return out


def read_sweep_table(path: str | Path) -> list[tuple[str, dict]]:
    """Cases of a sweep table -> [(case, nested overrides)], in table order."""
    import re

    path = Path(path)
    sep = "\t" if path.suffix.lower() in (".tsv", ".tab") else ","
    df = pd.read_csv(path, sep=sep, dtype=str, keep_default_na=False, comment="#")
    if "case" not in df.columns:
        raise ValueError(f"sweep table {path}: needs a 'case' column (has {list(df.columns)})")
    if df["case"].duplicated().any():
        dup = sorted(set(df["case"][df["case"].duplicated()]))
        raise ValueError(f"sweep table {path}: case names repeat: {dup}")
    if len(df) == 0:
        raise ValueError(f"sweep table {path}: has no cases")
    cases = []
    for _, row in df.iterrows():
        name = row["case"].strip()
        if not re.match(_CASE_NAME, name):
            raise ValueError(f"sweep table {path}: case name {name!r} must match {_CASE_NAME}")
        overrides = {col: yaml.safe_load(cell) for col, cell in row.items() if col != "case" and cell != ""}
        for col in ("scene", "case", "sweep"):
            if any(k == col or k.startswith(col + ".") for k in overrides):
                raise ValueError(f"sweep table {path}: column '{col}' cannot be swept")
        cases.append((name, nested(overrides)))
    return cases


def case_config(base: Mapping, case: str, overrides: Mapping) -> dict:
    """The config of one case: the scene's config with the overrides, ``case`` set, no sweep."""
    cfg = deep_merge({k: v for k, v in base.items() if k != "sweep"}, overrides)
    cfg["case"] = case
    cfg["sweep"] = {"table": None, "reference": None}
    return cfg


def stage_key(cfg: Mapping, stage: str) -> str:
    """Short hash of the config a stage (and its upstream stages) depends on."""
    keys = []
    for s in STAGE_UPSTREAM[stage] + [stage]:
        keys += STAGE_DEPENDENCIES[s]
    payload = {k: _get(cfg, k) for k in sorted(set(keys))}
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:10]


def stage_dirs(cfg: Mapping) -> dict[str, str]:
    """Working folders of the shareable stages for this config (relative to the run directory).

    Outside a sweep: ``results/<scene>/<stage>``; in a sweep case: the shared, hashed folders.
    """
    scene = cfg["scene"]
    if not cfg.get("case"):
        plain = {s: f"results/{scene}/{s}" for s in SHAREABLE_STAGES}
        plain["dem_geometry"] = f"results/{scene}/geometry"   # next to the FEM set, in dem/
        return plain
    return {s: f"results/{scene}/shared/{s}-{stage_key(cfg, s)}" for s in SHAREABLE_STAGES}


def results_dir(cfg: Mapping) -> str:
    return f"results/{cfg['scene']}/{cfg['case']}" if cfg.get("case") else f"results/{cfg['scene']}"


# ------------------------------------------------------------------------------- the summary
def case_summary_path(cfg: Mapping) -> str:
    """The JSON whose numbers describe a case in the sweep table."""
    base = results_dir(cfg)
    if cfg["compaction"]["model"] == "johanson":
        return f"{base}/johanson/summary.json"
    return f"{base}/ribbon/ribbon_summary.json"


def flatten(d: Mapping, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def summarise_cases(cases: Iterable[tuple[str, Mapping]], summaries: Iterable[str | Path]) -> pd.DataFrame:
    """One row per case: the swept values and the case's summary numbers (flattened JSON)."""
    rows = []
    for (name, overrides), path in zip(cases, summaries):
        data = json.loads(Path(path).read_text())
        row = {"case": name}
        row.update(flatten(overrides))
        row.update({f"result.{k}": v for k, v in flatten(data).items()
                    if isinstance(v, (int, float)) and not isinstance(v, bool)})
        rows.append(row)
    return pd.DataFrame(rows)


def write_sweep_summary(cases, summaries, table_out: str | Path, plot_out: str | Path,
                        metrics: Iterable[str]) -> pd.DataFrame:
    df = summarise_cases(cases, summaries)
    write_csv_atomic(df, table_out)
    plot_sweep(df, [c for c in df.columns if not c.startswith("result.") and c != "case"],
               [m for m in metrics if m in df.columns], plot_out)
    return df


def plot_sweep(df: pd.DataFrame, swept: list[str], metrics: list[str], out: str | Path) -> None:
    """Each metric against each swept parameter (one panel per pair), PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = metrics or [c for c in df.columns if c.startswith("result.")][:2]
    n_r, n_c = max(1, len(metrics)), max(1, len(swept))
    fig, axes = plt.subplots(n_r, n_c, figsize=(4 * n_c, 3 * n_r), squeeze=False, constrained_layout=True)
    for i, m in enumerate(metrics):
        for j, p in enumerate(swept):
            ax = axes[i][j]
            order = np.argsort(pd.to_numeric(df[p], errors="coerce").to_numpy())
            ax.plot(df[p].to_numpy()[order], df[m].to_numpy()[order], "o-")
            for _, r in df.iterrows():
                ax.annotate(str(r["case"]), (r[p], r[m]), fontsize=7, alpha=0.7)
            ax.set_xlabel(p)
            ax.set_ylabel(m.removeprefix("result."))
    fig.suptitle("Sweep summary")
    savefig_atomic(fig, out, dpi=120)
    plt.close(fig)
