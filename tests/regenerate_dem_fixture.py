"""Regenerate the committed DEM fixture tests/fixtures/dem_ci/ from a real ci-scene DEM run.

    python tests/regenerate_dem_fixture.py                       # runs the ci DEM (~1 min CPU)
    python tests/regenerate_dem_fixture.py --from results/ci/dem # thin an existing ci run

Same layout as results/ci/dem/ (slab/, profile/, throughput.csv, counts.csv, run.json). To stay
under 2 MB the snapshots are thinned, and run.json says how under "fixture":
  slab/     recording phase only, every ``slab_stride``-th output interval
  profile/  the last ``profile_count`` profile snapshots
throughput.csv and counts.csv are complete (every output interval of the run).
"""
import argparse
import json
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

from workflow_scripts.common.config import REPO_ROOT, load_config

FIXTURE = REPO_ROOT / "tests" / "fixtures" / "dem_ci"
SIZE_LIMIT = 2_000_000   # bytes


def _step(path: Path) -> int:
    return int(re.search(r"\.(\d+)\.dump$", path.name).group(1))


def thin(src: Path, dst: Path, slab_stride: int, profile_count: int) -> dict:
    """Copy a DEM output folder into ``dst`` keeping a subset of snapshots; returns the fixture note."""
    src, dst = Path(src), Path(dst)
    info = json.loads((src / "run.json").read_text())
    dt = float(info["timestep"])
    every = int(info["output_every_steps"])
    t_rec = float(info["phase_start_times"]["recording"])
    slabs = sorted((src / "slab").glob("slab.*.dump"), key=_step)
    # keep the recording start itself and every slab_stride-th interval after it, so the thinned
    # stream is aligned with the recording start (the bridge's phase origin) on a whole multiple of Δt
    rec_step = int(round(t_rec / dt))
    keep_slab = [f for f in slabs if _step(f) >= rec_step and (_step(f) - rec_step) % (slab_stride * every) == 0]
    profiles = sorted((src / "profile").glob("profile.*.dump"), key=_step)[-profile_count:]
    tmp = Path(tempfile.mkdtemp(dir=dst.parent if dst.parent.exists() else None))
    (tmp / "slab").mkdir()
    (tmp / "profile").mkdir()
    for f in keep_slab:
        shutil.copy2(f, tmp / "slab" / f.name)
    for f in profiles:
        shutil.copy2(f, tmp / "profile" / f.name)
    for name in ("throughput.csv", "counts.csv"):
        shutil.copy2(src / name, tmp / name)
    note = {"source": "ci scene DEM, real LIGGGHTS run",
            "regenerate": "python tests/regenerate_dem_fixture.py",
            "slab_from_time": t_rec, "slab_from_step": rec_step, "slab_stride": slab_stride, "slab_every_steps": slab_stride * every,
            "slab_snapshots": len(keep_slab), "profile_snapshots": len(profiles),
            "throughput_and_counts": "complete, every output interval"}
    info["fixture"] = note
    (tmp / "run.json").write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")
    (tmp / "README.md").write_text(
        "# DEM fixture (ci scene)\n\n"
        "A real LIGGGHTS run of the ci scene, thinned to stay under 2 MB, for the downstream stages' "
        "unit tests. Same layout and formats as `results/ci/dem/` (see `rules/dem.smk`).\n\n"
        f"- `slab/`: recording phase only, from the recording start t = {t_rec:g} s (step {rec_step}) on, every "
        f"{slab_stride}th output interval "
        f"({len(keep_slab)} snapshots)\n"
        f"- `profile/`: the last {len(profiles)} profile snapshots\n"
        "- `throughput.csv`, `counts.csv`: complete\n"
        "- `run.json`: as written by the run, plus a `fixture` entry describing the thinning\n\n"
        "Regenerate: `python tests/regenerate_dem_fixture.py` (runs the ci DEM, about a minute of CPU), "
        "or `python tests/regenerate_dem_fixture.py --from results/ci/dem` to thin an existing run.\n")
    if dst.exists():
        shutil.rmtree(dst)
    os.replace(tmp, dst)
    return note


def folder_size(path: Path) -> int:
    return sum(f.stat().st_size for f in Path(path).rglob("*") if f.is_file())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from", dest="source", default=None, help="existing results/ci/dem folder to thin")
    ap.add_argument("--out", default=str(FIXTURE))
    ap.add_argument("--slab-stride", type=int, default=3)
    ap.add_argument("--profile-count", type=int, default=5)
    args = ap.parse_args(argv)
    if args.source is None:
        from workflow_scripts.common.validation import validate_config
        from workflow_scripts.dem import run as dem_run
        from workflow_scripts.geometry import machine as geometry

        cfg = validate_config(load_config("ci"))
        work = Path(tempfile.mkdtemp(prefix="dem_fixture_"))
        geometry.write_geometry(cfg, work / "geometry")
        dem_run.run_dem(cfg, work / "geometry", work / "dem_work", work / "dem")
        source = work / "dem"
    else:
        source = Path(args.source)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    note = thin(source, out, args.slab_stride, args.profile_count)
    size = folder_size(out)
    print(f"fixture {out}: {note['slab_snapshots']} slab and {note['profile_snapshots']} profile snapshots, "
          f"{size / 1e6:.2f} MB")
    if size > SIZE_LIMIT:
        print(f"fixture is {size} bytes > {SIZE_LIMIT}: raise --slab-stride or lower --profile-count",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
