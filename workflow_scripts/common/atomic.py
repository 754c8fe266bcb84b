"""Atomic output writers (tables, JSON, NPZ, figures): a tmp file next to the target, then a rename.

An interrupted job therefore never leaves a half-written output that a rerun would trust, and a
write that fails (a full disk, a refused value) removes its tmp file. JSON refuses NaN unless asked
(NaN never passes silently).
"""
import json
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np


def _tmp(path: Path) -> Path:
    return path.with_name(path.name + ".tmp")


def write_atomic(path: str | Path, write, tmp: Path | None = None) -> Path:
    """``write(tmp)``, then rename tmp to ``path``; on any failure the tmp file is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = tmp or _tmp(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    return write_atomic(path, lambda tmp: tmp.write_text(text))


def write_json_atomic(path: str | Path, data: Any, allow_nan: bool = False, indent: int = 2, **dumps_kwargs) -> Path:
    """Indented JSON; ``allow_nan=False`` refuses NaN/inf with a ValueError naming the file."""
    try:
        text = json.dumps(data, indent=indent, allow_nan=allow_nan, **dumps_kwargs)
    except ValueError as exc:
        raise ValueError(f"{path}: refusing to write non-finite numbers to JSON ({exc})") from exc
    return write_text_atomic(path, text + "\n")


def write_csv_atomic(df, path: str | Path, float_format: str | None = "%.10g") -> Path:
    """A pandas DataFrame as CSV without the index."""
    return write_atomic(path, lambda tmp: df.to_csv(tmp, index=False, float_format=float_format))


def write_parquet_atomic(df, path: str | Path) -> Path:
    """A pandas DataFrame as Parquet (pyarrow) without the index: the typed, compressed twin of a
    CSV table, read by ``pandas.read_parquet`` with full float precision."""
    return write_atomic(path, lambda tmp: df.to_parquet(tmp, index=False, engine="pyarrow"))


def write_npz_atomic(path: str | Path, metadata: Mapping | None = None, **arrays: np.ndarray) -> Path:
    """Compressed NPZ; ``metadata`` is stored as a JSON string under the key ``metadata``."""
    path = Path(path)
    if metadata is not None:
        arrays = dict(arrays, metadata=np.array(json.dumps(metadata, allow_nan=False)))
    # (numpy appends .npz to a name without it)
    return write_atomic(path, lambda tmp: np.savez_compressed(tmp, **arrays), path.with_name(path.stem + ".tmp.npz"))


def read_npz(path: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """(arrays, metadata) from a file written by :func:`write_npz_atomic`."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != "metadata"}
        meta = json.loads(str(data["metadata"])) if "metadata" in data.files else {}
    return arrays, meta


def savefig_atomic(fig, path: str | Path, **kwargs) -> Path:
    """``fig.savefig`` through a tmp file + os.replace (the format is taken from ``path``)."""
    path = Path(path)
    return write_atomic(path, lambda tmp: fig.savefig(tmp, **kwargs), path.with_name(path.stem + ".tmp" + path.suffix))
