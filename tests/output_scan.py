"""Scan what a stage or a whole workflow run wrote for NaN and inf (tables, JSON, NPZ, VTK).

The documented undefined values are not findings: a CG node with no particle within D is NaN and
flagged (``mask`` in the bridge's NPZ files, ``undefined`` in its VTU files; docs/method.md §3); the
cylindrical components v_r, v_theta are NaN on the screw axis r = 0 (workflow_scripts/bridge/
screw_average.py); the DEM's ``mean_vz`` of a slab without particles is NaN (workflow_scripts/dem/
publish.py); the steady-state series is NaN where its smoothing window does not fit in the record
(workflow_scripts/bridge/throughput.py). A NaN anywhere else, or an unflagged one, is."""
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


DOCUMENTED_NAN_COLUMNS = {("throughput.csv", "mean_vz"), ("steady_state.csv", "volume_smoothed"),
                          ("steady_state.csv", "S")}
CYLINDRICAL = ("v_r", "v_theta")   # undefined on the axis


def _outside_flag(values: np.ndarray, flag: np.ndarray | None) -> bool:
    """True if ``values`` holds inf, or NaN where ``flag`` (broadcast over a component axis 1) is not set."""
    values = np.asarray(values)
    if np.isinf(values).any():
        return True
    nan = np.isnan(values)
    if not nan.any():
        return False
    if flag is None:
        return True
    flag = np.asarray(flag).astype(bool)
    if flag.ndim + 1 == values.ndim:
        flag = np.expand_dims(flag, 1)
    return bool((nan & ~np.broadcast_to(flag, nan.shape)).any())


def non_finite(root: Path) -> list[tuple[str, str]]:
    """[(file relative to root, column / key / array)] holding NaN or inf, over every CSV, Parquet,
    JSON, NPZ and VTU file under ``root``."""
    bad: list[tuple[str, str]] = []
    for path in sorted(Path(root).rglob("*")):
        name = str(path.relative_to(root))
        if path.suffix in (".csv", ".parquet"):
            df = pd.read_csv(path) if path.suffix == ".csv" else pd.read_parquet(path)
            num = df.select_dtypes("number")
            for c in num.columns:
                values = num[c].to_numpy(float)
                documented = (path.with_suffix(".csv").name, c) in DOCUMENTED_NAN_COLUMNS   # CSV and its Parquet twin
                if np.isinf(values).any() or (np.isnan(values).any() and not documented):
                    bad.append((name, c))
        elif path.suffix == ".json":
            try:
                _walk_json(json.loads(path.read_text()), "", bad, name)
            except json.JSONDecodeError:
                bad.append((name, "not JSON"))
        elif path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                flag = data["mask"] if "mask" in data.files else None
                axis = None
                if flag is not None and {"x", "y"} <= set(data.files):
                    axis = np.hypot(*np.meshgrid(data["x"], data["y"])) == 0   # (ny, nx), as the mask's last axes
                for k in data.files:
                    if data[k].dtype.kind != "f":
                        continue
                    f = flag | axis if (k in CYLINDRICAL and axis is not None) else flag
                    if _outside_flag(data[k], f):
                        bad.append((name, k))
        elif path.suffix == ".vtu":
            import meshio
            mesh = meshio.read(path)
            arrays = {**{f"point:{k}": v for k, v in mesh.point_data.items()},
                      **{f"cell:{k}": np.concatenate([np.ravel(a) for a in v]) for k, v in mesh.cell_data.items()}}
            flag = arrays.get("point:undefined")
            axis = np.hypot(mesh.points[:, 0], mesh.points[:, 1]) == 0
            for k, v in arrays.items():
                if np.asarray(v).dtype.kind != "f":
                    continue
                f = flag.astype(bool) if flag is not None and len(flag) == len(v) else None
                if f is not None and k.split(":")[-1] in CYLINDRICAL:
                    f = f | axis
                if _outside_flag(v, f):
                    bad.append((name, k))
    return bad
