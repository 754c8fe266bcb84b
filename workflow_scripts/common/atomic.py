"""Atomic output writers (tables, JSON, NPZ, figures): a tmp file next to the target, then a rename.

An interrupted job therefore never leaves a half-written output that a rerun would trust.
JSON refuses NaN unless asked (NaN never passes silently).
"""
import json
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np


def _tmp(path: Path) -> Path:
    return path.with_name(path.name + ".tmp")


def write_text_atomic(path: str | Path, text: str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp(path)
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def write_json_atomic(path: str | Path, data: Any, allow_nan: bool = False, indent: int = 2, **dumps_kwargs) -> Path:
    """Indented JSON; ``allow_nan=False`` refuses NaN/inf with a ValueError naming the file."""
    try:
        text = json.dumps(data, indent=indent, allow_nan=allow_nan, **dumps_kwargs)
    except ValueError as exc:
        raise ValueError(f"{path}: refusing to write non-finite numbers to JSON ({exc})") from exc
    return write_text_atomic(path, text + "\n")


def write_csv_atomic(df, path: str | Path, float_format: str | None = "%.10g") -> Path:
    """A pandas DataFrame as CSV without the index."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp(path)
    df.to_csv(tmp, index=False, float_format=float_format)
    os.replace(tmp, path)
    return path


def write_parquet_atomic(df, path: str | Path) -> Path:
    """A pandas DataFrame as Parquet (pyarrow) without the index: the typed, compressed twin of a
    CSV table, read by ``pandas.read_parquet`` with full float precision."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp(path)
    df.to_parquet(tmp, index=False, engine="pyarrow")
    os.replace(tmp, path)
    return path


def write_npz_atomic(path: str | Path, metadata: Mapping | None = None, **arrays: np.ndarray) -> Path:
    """Compressed NPZ; ``metadata`` is stored as a JSON string under the key ``metadata``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    if metadata is not None:
        arrays = dict(arrays, metadata=np.array(json.dumps(metadata, allow_nan=False)))
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)
    return path


def read_npz(path: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """(arrays, metadata) from a file written by :func:`write_npz_atomic`."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != "metadata"}
        meta = json.loads(str(data["metadata"])) if "metadata" in data.files else {}
    return arrays, meta


def savefig_atomic(fig, path: str | Path, **kwargs) -> Path:
    """``fig.savefig`` through a tmp file + os.replace (the format is taken from ``path``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, **kwargs)
    os.replace(tmp, path)
    return path
