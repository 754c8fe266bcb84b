"""Scan what a stage or a whole workflow run wrote for NaN and inf (tables, JSON, NPZ, VTK)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd


def _walk_json(obj, key, bad, name):
    if isinstance(obj, dict):
        for k, v in obj.items():
            _walk_json(v, f"{key}.{k}" if key else k, bad, name)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _walk_json(v, f"{key}[{i}]", bad, name)
    elif isinstance(obj, float) and not math.isfinite(obj):
        bad.append((name, key))


def non_finite(root: Path) -> list[tuple[str, str]]:
    """[(file relative to root, column / key / array)] holding NaN or inf, over every CSV, Parquet,
    JSON, NPZ and VTU file under ``root``."""
    bad: list[tuple[str, str]] = []
    for path in sorted(Path(root).rglob("*")):
        name = str(path.relative_to(root))
        if path.suffix in (".csv", ".parquet"):
            df = pd.read_csv(path) if path.suffix == ".csv" else pd.read_parquet(path)
            num = df.select_dtypes("number")
            bad += [(name, c) for c in num.columns if not np.isfinite(num[c].to_numpy(float)).all()]
        elif path.suffix == ".json":
            try:
                _walk_json(json.loads(path.read_text()), "", bad, name)
            except json.JSONDecodeError:
                bad.append((name, "not JSON"))
        elif path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                bad += [(name, k) for k in data.files
                        if data[k].dtype.kind == "f" and not np.isfinite(data[k]).all()]
        elif path.suffix == ".vtu":
            import meshio
            mesh = meshio.read(path)
            arrays = {**{f"point:{k}": v for k, v in mesh.point_data.items()},
                      **{f"cell:{k}": np.concatenate([np.ravel(a) for a in v]) for k, v in mesh.cell_data.items()}}
            bad += [(name, k) for k, v in arrays.items() if np.asarray(v).dtype.kind == "f" and not np.isfinite(v).all()]
    return bad
