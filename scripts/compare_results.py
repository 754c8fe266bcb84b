"""Compare two results folders of the same scene file by file: bit-identical, or how many
significant digits the numbers agree to.

    python scripts/compare_results.py A/results/ci B/results/ci [--json out.json]

Files that record when, where or how long (logs, benchmarks, provenance, wall times, solver
timings) are listed as "not compared". For a text or JSON file that is not byte-identical, every
number is paired with the number at the same position in the other file: the report gives the
largest relative difference and the digits that match (-log10 of it; 16 = double precision). Binary
files (e.g. .png, .vtk in binary, .npz) are compared by bytes only. Timings inside compared files
(JSON keys like wall_time or written, text lines naming seconds) are left out of the numbers, so
"same numbers (text differs)" means every result number agrees exactly (paths or timings differ).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import re
import sys
from pathlib import Path

NOT_COMPARED = re.compile(r"(^|/)(logs|benchmarks|provenance)/|\.log$|wall_times\.txt$|(^|/)log\.\d+\.liggghts$"
                          r"|\.png$|\.pdf$|\.svg$|(^|/)\.snakemake")
NUMBER = re.compile(rb"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?|nan|inf", re.IGNORECASE)
TEXT_SUFFIXES = {".csv", ".txt", ".json", ".dump", ".tsv", ".idp", ".yaml", ".liggghts", ".data", ".stl", ".vtu", ".vtk", ".md", ""}
#: JSON keys that hold timings or host facts, skipped in the numeric comparison
VOLATILE_KEYS = re.compile(r"wall|time_s$|seconds|elapsed|created|written|host|cpu|runtime|image|rate|steps_per_s",
                           re.I)
#: lines of text tables that hold timings (FreeFEM's info.txt: linear_solve_seconds ...)
VOLATILE_LINES = re.compile(rb"^.*(seconds|wall).*$", re.I | re.M)


def digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _strip_volatile(obj):
    if isinstance(obj, dict):
        return {k: _strip_volatile(v) for k, v in obj.items() if not VOLATILE_KEYS.search(str(k))}
    if isinstance(obj, list):
        return [_strip_volatile(v) for v in obj]
    return obj


def numbers(p: Path) -> list[float] | None:
    if p.suffix.lower() not in TEXT_SUFFIXES:
        return None
    data = p.read_bytes()
    if b"\0" in data[:4096]:
        return None
    if p.suffix == ".json":
        try:
            data = json.dumps(_strip_volatile(json.loads(data)), sort_keys=True).encode()
        except ValueError:
            pass
    else:
        data = VOLATILE_LINES.sub(b"", data)
    return [float(m.group(0)) for m in NUMBER.finditer(data)]


def digits(rel: float) -> float:
    return 16.0 if rel <= 1e-16 else max(0.0, -math.log10(rel))


def compare_file(a: Path, b: Path) -> dict:
    if a.read_bytes() == b.read_bytes():
        return {"status": "identical"}
    na, nb = numbers(a), numbers(b)
    if na is None or nb is None:
        return {"status": "differs (binary)"}
    if len(na) != len(nb):
        return {"status": f"differs (number count {len(na)} vs {len(nb)})"}
    worst, at = 0.0, None
    for i, (x, y) in enumerate(zip(na, nb)):
        if x == y or (math.isnan(x) and math.isnan(y)):
            continue
        scale = max(abs(x), abs(y))
        rel = abs(x - y) / scale if scale else 0.0
        if rel > worst:
            worst, at = rel, (x, y)
    if worst == 0.0:
        return {"status": "same numbers (text differs)"}
    return {"status": "numbers differ", "max_rel_diff": worst, "digits": round(digits(worst), 2), "example": at}


def compare_trees(a: Path, b: Path) -> dict:
    fa = {str(p.relative_to(a)) for p in a.rglob("*") if p.is_file()}
    fb = {str(p.relative_to(b)) for p in b.rglob("*") if p.is_file()}
    out = {"only_in_a": sorted(fa - fb), "only_in_b": sorted(fb - fa), "not_compared": [], "files": {}}
    for rel in sorted(fa & fb):
        if NOT_COMPARED.search(rel):
            out["not_compared"].append(rel)
            continue
        out["files"][rel] = compare_file(a / rel, b / rel)
    return out


def summary(res: dict) -> str:
    lines = []
    groups: dict[str, list[str]] = {}
    for rel, r in res["files"].items():
        groups.setdefault(r["status"], []).append(rel)
    for status, files in sorted(groups.items()):
        lines.append(f"{len(files):5d} {status}")
    worst = sorted(((r["digits"], rel) for rel, r in res["files"].items() if "digits" in r))
    for d, rel in worst[:25]:
        lines.append(f"      {d:5.2f} digits  {rel}  (max rel diff {res['files'][rel]['max_rel_diff']:.3g})")
    for status in groups:
        if status.startswith("differs"):
            lines += [f"      {status}: {rel}" for rel in groups[status][:25]]
    lines.append(f"{len(res['not_compared']):5d} not compared (logs, benchmarks, provenance, timings, images)")
    if res["only_in_a"] or res["only_in_b"]:
        lines.append(f"only in A: {res['only_in_a'][:10]}  only in B: {res['only_in_b'][:10]}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--json", type=Path, default=None, help="write the per-file result here")
    ap.add_argument("--require-same", nargs="*", default=None,
                    help="glob(s) relative to the folders whose files must be byte-identical or hold the same "
                         "numbers apart from timings and paths (exit 1 otherwise)")
    args = ap.parse_args(argv)
    res = compare_trees(args.a, args.b)
    print(summary(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=1, default=str) + "\n")
    bad = []
    for pattern in args.require_same or []:
        hits = [rel for rel in res["files"] if Path(rel).match(pattern)]
        if not hits:
            bad.append(f"{pattern}: no such file")
        bad += [f"{rel}: {res['files'][rel]['status']}" for rel in hits
                if res["files"][rel]["status"] not in ("identical", "same numbers (text differs)")]
    for line in bad:
        print(f"compare: NOT the same: {line}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
