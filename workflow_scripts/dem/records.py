"""The DEM's raw per-interval records (``record.<S>.txt`` of each run segment), merged once per step.

A segment is one LIGGGHTS run, fresh or resumed from a restart at step S; its ``fix print`` rows
carry the columns of :data:`RECORD_COLUMNS`. Merging cuts each segment at the start of the next, so
a resumed run neither loses nor repeats an output step.
"""
import json
import math
import re
from pathlib import Path

import numpy as np

RECORD_COLUMNS = (["step", "time"] + [f"{q}{k}" for k in range(5) for q in ("mdown", "ndown", "svz", "nslab")]
                  + ["atoms", "in_domain", "inserted", "removed", "removed_mass", "max_delta", "rayleigh_fraction"])


def _record_rows(path: Path) -> np.ndarray:
    if not path.exists() or path.stat().st_size == 0:
        return np.zeros((0, len(RECORD_COLUMNS)))
    rows = []
    for line in path.read_text().splitlines():
        parts = line.split()
        if len(parts) == len(RECORD_COLUMNS):
            try:
                rows.append([float(x) for x in parts])
            except ValueError:
                continue                                        # a half-written last line
    return np.array(rows).reshape(-1, len(RECORD_COLUMNS))


def segments(work: Path) -> list[int]:
    """Start steps of the segments that have a record file, ascending."""
    return sorted(int(m.group(1)) for f in Path(work).glob("record.*.txt")
                  if (m := re.match(r"record\.(\d+)\.txt$", f.name)))


REMOVED = RECORD_COLUMNS.index("removed")


def removed_offset(work: Path, start: int) -> float:
    """Particles removed before a segment that starts from a restart at ``start``.

    LIGGGHTS 3.8.0 restores the removed mass of ``fix massflow/mesh`` from a restart file but
    not its particle count (FixMassflowMesh::write_restart stores nparticles_last_, not
    nparticles_), so a resumed segment counts from 0 and the count removed before the restart is
    added back here.
    """
    f = Path(work) / f"segment.{start}.json"
    return float(json.loads(f.read_text())["removed_offset"]) if f.exists() else 0.0


def merged_records(work: Path) -> np.ndarray:
    """All record rows, each output step once: segment k is cut at the start of segment k+1."""
    starts = segments(work)
    parts = []
    for k, s in enumerate(starts):
        rows = _record_rows(Path(work) / f"record.{s}.txt")
        nxt = starts[k + 1] if k + 1 < len(starts) else math.inf
        rows = rows[(rows[:, 0] > s) & (rows[:, 0] <= nxt)].copy()
        rows[:, REMOVED] += removed_offset(work, s)
        parts.append(rows)
    return np.concatenate(parts) if parts else np.zeros((0, len(RECORD_COLUMNS)))
