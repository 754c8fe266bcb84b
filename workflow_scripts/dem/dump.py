"""Reader for LIGGGHTS ``dump custom`` text snapshots (the DEM stage's slab/ and profile/ streams).

A snapshot is the standard block::

    ITEM: TIMESTEP
    <step>
    ITEM: NUMBER OF ATOMS
    <n>
    ITEM: BOX BOUNDS <flags>
    <lo> <hi>            (3 lines)
    ITEM: ATOMS <col> <col> ...
    <n lines of numbers>

A file holds one snapshot (``slab.<step>.dump``) or several in sequence; both are read the same way.
Parsing is vectorised: the only Python loop is over snapshots (headers are located with
``bytes.find``), each data block is converted by one ``numpy.fromstring`` call, and only the
requested columns are kept. A truncated or malformed snapshot raises :class:`DumpFormatError`
naming the file and line (the slow line-by-line scan runs only to locate an error).
"""
from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import numpy as np

from workflow_scripts.common.atomic import write_atomic

#: Columns the DEM stage writes (DEM output contract), in order.
CONTRACT_COLUMNS = ("id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass")

_ITEM = b"ITEM: TIMESTEP"
_STEP_IN_NAME = re.compile(r"\.(\d+)\.dump$")


class DumpFormatError(ValueError):
    """A dump file is truncated or malformed; the message names the file and the line (1-based)."""


@dataclass
class Snapshot:
    """One dump snapshot: LIGGGHTS step, box bounds [m] and the requested per-atom columns."""

    step: int
    box: np.ndarray                      # (3, 2) lo/hi per axis, m
    columns: dict[str, np.ndarray] = field(default_factory=dict)
    source: str = ""                     # "file:line" of the snapshot's ITEM: TIMESTEP

    @property
    def n_atoms(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def positions(self) -> np.ndarray:
        """(n, 3) positions [m]."""
        return np.column_stack([self.columns[c] for c in ("x", "y", "z")])

    def velocities(self) -> np.ndarray:
        """(n, 3) velocities [m/s]."""
        return np.column_stack([self.columns[c] for c in ("vx", "vy", "vz")])


def _line_of(buf: bytes, offset: int) -> int:
    """1-based line number of byte ``offset`` in ``buf``."""
    return buf.count(b"\n", 0, offset) + 1


def _header_lines(buf: bytes, start: int, path: str) -> tuple[list[bytes], int]:
    """The 9 header lines of the snapshot at ``start`` and the offset where its data begin."""
    lines, pos = [], start
    for _ in range(9):
        end = buf.find(b"\n", pos)
        if end < 0:
            raise DumpFormatError(f"{path}:{_line_of(buf, start)}: snapshot header is truncated "
                                  f"(file ends inside the 9 ITEM header lines)")
        lines.append(buf[pos:end].strip())
        pos = end + 1
    return lines, pos


def _parse_header(lines: list[bytes], path: str, line0: int) -> tuple[int, int, np.ndarray, list[str]]:
    expect = {0: b"ITEM: TIMESTEP", 2: b"ITEM: NUMBER OF ATOMS"}
    for k, tag in expect.items():
        if lines[k] != tag:
            raise DumpFormatError(f"{path}:{line0 + k}: expected '{tag.decode()}', found "
                                  f"'{lines[k][:60].decode(errors='replace')}'")
    if not lines[4].startswith(b"ITEM: BOX BOUNDS"):
        raise DumpFormatError(f"{path}:{line0 + 4}: expected 'ITEM: BOX BOUNDS ...'")
    if not lines[8].startswith(b"ITEM: ATOMS"):
        raise DumpFormatError(f"{path}:{line0 + 8}: expected 'ITEM: ATOMS <columns>'")
    try:
        step = int(lines[1])
    except ValueError:
        raise DumpFormatError(f"{path}:{line0 + 1}: timestep '{lines[1].decode(errors='replace')}' "
                              "is not an integer") from None
    try:
        n_atoms = int(lines[3])
    except ValueError:
        raise DumpFormatError(f"{path}:{line0 + 3}: atom count '{lines[3].decode(errors='replace')}' "
                              "is not an integer") from None
    try:
        box = np.array([[float(v) for v in lines[5 + a].split()[:2]] for a in range(3)])
        if box.shape != (3, 2):
            raise ValueError
    except ValueError:
        raise DumpFormatError(f"{path}:{line0 + 5}: box bounds are not three 'lo hi' lines") from None
    names = lines[8].split()[2:]
    return step, n_atoms, box, [n.decode() for n in names]


def _locate_bad_line(block: bytes, ncols: int, path: str, first_line: int) -> str:
    """Describe the first line of ``block`` that has the wrong token count or a non-number."""
    for k, line in enumerate(block.split(b"\n")):
        toks = line.split()
        if not toks:
            continue
        if len(toks) != ncols:
            return f"{path}:{first_line + k}: {len(toks)} values, expected {ncols}"
        try:
            [float(t) for t in toks]
        except ValueError:
            return f"{path}:{first_line + k}: non-numeric value in '{line[:80].decode(errors='replace')}'"
    return f"{path}:{first_line}: data block could not be parsed"


def parse_dump_bytes(buf: bytes, path: str = "<bytes>", columns: Sequence[str] | None = None,
                     steps: set[int] | None = None) -> list[Snapshot]:
    """All snapshots in ``buf`` (the content of one dump file), keeping only ``columns``.

    ``columns`` defaults to every column in the header; ``steps``, if given, selects the snapshots
    whose numbers are converted (the others are only checked for their line count). Raises
    :class:`DumpFormatError` for a missing column, a truncated snapshot (fewer data lines than
    NUMBER OF ATOMS) or a malformed line.
    """
    starts = []
    pos = buf.find(_ITEM)
    if pos < 0:
        raise DumpFormatError(f"{path}:1: no 'ITEM: TIMESTEP' header: not a LIGGGHTS dump file")
    if buf[:pos].strip():
        raise DumpFormatError(f"{path}:1: unexpected text before the first 'ITEM: TIMESTEP'")
    while pos >= 0:
        starts.append(pos)
        pos = buf.find(b"\n" + _ITEM, pos + 1)
        if pos >= 0:
            pos += 1
    snapshots = []
    line = 1
    prev = 0
    for k, start in enumerate(starts):
        line += buf.count(b"\n", prev, start)
        prev = start
        header, data_start = _header_lines(buf, start, path)
        step, n_atoms, box, names = _parse_header(header, path, line)
        wanted = list(names) if columns is None else list(columns)
        missing = [c for c in wanted if c not in names]
        if missing:
            raise DumpFormatError(f"{path}:{line + 8}: columns {missing} missing from 'ITEM: ATOMS "
                                  f"{' '.join(names)}'")
        end = starts[k + 1] if k + 1 < len(starts) else len(buf)
        block = buf[data_start:end]
        stripped = block.strip()
        n_lines = stripped.count(b"\n") + 1 if stripped else 0
        ncols = len(names)
        if n_lines != n_atoms:
            what = "truncated" if n_lines < n_atoms else "has extra lines"
            raise DumpFormatError(f"{path}:{line + 9}: snapshot at step {step} {what}: "
                                  f"{n_lines} data lines, NUMBER OF ATOMS says {n_atoms}")
        if steps is not None and step not in steps:
            continue
        if n_atoms == 0:
            values = np.empty((0, ncols))
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("error", DeprecationWarning)
                try:
                    flat = np.fromstring(block.decode("ascii", errors="replace"), dtype=float, sep=" ")
                except (DeprecationWarning, ValueError):
                    flat = None
            if flat is None or flat.size != n_atoms * ncols:
                raise DumpFormatError(_locate_bad_line(block, ncols, path, line + 9))
            values = flat.reshape(n_atoms, ncols)
            if not np.all(np.isfinite(values)):
                bad_row = int(np.flatnonzero(~np.all(np.isfinite(values), axis=1))[0])
                raise DumpFormatError(f"{path}:{line + 9 + bad_row}: non-finite value (nan/inf)")
        cols = {}
        for c in wanted:
            v = values[:, names.index(c)]
            cols[c] = v.astype(np.int64) if c in ("id", "type") else v.copy()
        snapshots.append(Snapshot(step=step, box=box, columns=cols, source=f"{path}:{line}"))
    return snapshots


def read_dump(path: str | Path, columns: Sequence[str] | None = None,
              steps: Iterable[int] | None = None) -> list[Snapshot]:
    """Snapshots of one dump file (one or many snapshots per file), optionally only ``steps``."""
    path = Path(path)
    wanted = None if steps is None else {int(s) for s in steps}
    return parse_dump_bytes(path.read_bytes(), str(path), columns, wanted)


def dump_files(location: str | Path) -> list[Path]:
    """Dump files of a stream directory (``*.dump``), ordered by the step in the name if any."""
    location = Path(location)
    if location.is_file():
        return [location]
    files = [p for p in location.iterdir() if p.is_file() and p.name.endswith(".dump")]
    if not files:
        raise FileNotFoundError(f"{location}: no '*.dump' files")

    def key(p: Path):
        m = _STEP_IN_NAME.search(p.name)
        return (int(m.group(1)) if m else -1, p.name)

    return sorted(files, key=key)


def iter_snapshots(location: str | Path, columns: Sequence[str] | None = None,
                   steps: Iterable[int] | None = None) -> Iterator[Snapshot]:
    """Snapshots of a directory of per-snapshot files or of one multi-snapshot file, by step.

    ``steps``: if given, per-snapshot files whose name carries another step are skipped unread.
    Duplicate steps (e.g. a resumed run writing a snapshot twice) keep the first occurrence.
    """
    wanted = None if steps is None else set(int(s) for s in steps)
    seen: set[int] = set()
    for path in dump_files(location):
        m = _STEP_IN_NAME.search(path.name)
        if wanted is not None and m and int(m.group(1)) not in wanted:
            continue
        for snap in read_dump(path, columns, wanted):
            if snap.step in seen:
                continue
            seen.add(snap.step)
            yield snap


def snapshot_steps(location: str | Path) -> np.ndarray:
    """Sorted steps available in a stream (from file names, or by scanning headers)."""
    steps = []
    for path in dump_files(location):
        m = _STEP_IN_NAME.search(path.name)
        if m:
            steps.append(int(m.group(1)))
        else:
            buf = path.read_bytes()
            for mm in re.finditer(rb"ITEM: TIMESTEP\s*\n\s*(\d+)", buf):
                steps.append(int(mm.group(1)))
    return np.unique(np.asarray(steps, dtype=np.int64))


def format_snapshot(step: int, box: np.ndarray, columns: dict[str, np.ndarray]) -> str:
    """One snapshot in LIGGGHTS ``dump custom`` text layout (for fixtures, thinning and tests)."""
    names = list(columns)
    n = len(columns[names[0]]) if names else 0
    box = np.asarray(box, float).reshape(3, 2)
    head = ["ITEM: TIMESTEP", str(int(step)), "ITEM: NUMBER OF ATOMS", str(n),
            "ITEM: BOX BOUNDS ff ff ff"] + [f"{lo:.16e} {hi:.16e}" for lo, hi in box]
    head.append("ITEM: ATOMS " + " ".join(names))
    if n == 0:
        return "\n".join(head) + "\n"
    fmt = ["%d" if names[k] in ("id", "type") else "%.10g" for k in range(len(names))]
    import io
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([np.asarray(columns[c], float) for c in names]), fmt=fmt)
    return "\n".join(head) + "\n" + buf.getvalue()


def write_dump(path: str | Path, snapshots: Sequence[tuple[int, np.ndarray, dict]]) -> Path:
    """Write (step, box, columns) snapshots to one file, atomically."""
    def write(tmp):
        with open(tmp, "w") as fh:
            for step, box, cols in snapshots:
                fh.write(format_snapshot(step, box, cols))

    return write_atomic(path, write)
