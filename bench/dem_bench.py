"""DEM benchmarks (real LIGGGHTS runs; numbers only from here, never from tests).

    python bench/dem_bench.py bare       # LIGGGHTS' own throughput: a bare settling box, same contact model
    python bench/dem_bench.py parallel   # ci DEM cut short, 1 vs 2 MPI processes: wall time and throughput
    python bench/dem_bench.py parallel demo --end-time 0.4   # the same for another scene
    python bench/dem_bench.py scene ci   # a scene's full DEM: wall time, CPU time, atom-steps/s

Results go to results/bench/dem_<what>.json. atom-steps/s = sum over output intervals of
(particles x steps) / wall time. The 1-vs-2 comparison is statistical: insertion by packing depends
on the domain split, so the runs differ particle by particle (docs/method.md §10); the mean throughput per
station is compared with its standard error from per-interval fluctuations (Welch's t).
"""
import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from workflow_scripts.common.config import deep_merge, load_config  # noqa: E402
from workflow_scripts.common.validation import validate_config  # noqa: E402
from workflow_scripts.dem import records as DREC  # noqa: E402
from workflow_scripts.dem import run as DR  # noqa: E402
from workflow_scripts.geometry import machine as G  # noqa: E402

OUT = REPO / "results" / "bench"

BARE = """\
atom_style granular
atom_modify map array
boundary p p f
newton off
communicate single vel yes
units si
soft_particles yes
region box block 0 {L} 0 {L} 0 {H} units box
create_box 1 box
neighbor {skin} bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 8e6
fix m2 all property/global poissonsRatio peratomtype 0.3
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.83
fix m4 all property/global coefficientFriction peratomtypepair 1 0.53
fix m5 all property/global coefficientRollingFriction peratomtypepair 1 0.25
pair_style gran model hertz tangential history rolling_friction epsd2
pair_coeff * *
timestep 2.5e-5
fix gravi all gravity 9.81 vector 0 0 -1
fix floor all wall/gran model hertz tangential history rolling_friction epsd2 primitive type 1 zplane 0.0
fix pts all particletemplate/sphere 15485863 atom_type 1 density constant 1560 radius constant 0.002
fix pdd all particledistribution/discrete 15485867 1 pts 1.0
region ins block 0.002 {Li} 0.002 {Li} 0.002 {Hi} units box
fix ins all insert/pack seed 15485917 distributiontemplate pdd insert_every once overlapcheck yes all_in yes particles_in_region {N} region ins
fix integr all nve/sphere
thermo 1000
run 20000
run 4000
"""


def bare(n_particles: int = 2000) -> dict:
    side = 0.06
    height = 0.2
    with tempfile.TemporaryDirectory() as tmp:
        Path(tmp, "in.bare").write_text(BARE.format(L=side, H=height, Li=side - 0.002, Hi=height - 0.002,
                                                    skin=0.002, N=n_particles))
        t0 = time.time()
        out = subprocess.run(["liggghts", "-in", "in.bare", "-log", "none"], cwd=tmp, capture_output=True,
                             text=True, timeout=600).stdout
        wall = time.time() - t0
    loop = [line for line in out.splitlines() if line.startswith("Loop time")]
    # "Loop time of T on P procs for S steps with N atoms[, finish time ...]"
    words = loop[-1].replace(",", " ").split()
    loop_time = float(words[3])
    atoms = int(words[words.index("atoms") - 1])
    res = {"what": "bare LIGGGHTS: a settled bed in a box (0.5 s of settling first), Hertz + epsd2, "
                   "r = 2 mm, E = 8e6 Pa, dt = 2.5e-5 s, periodic in x and y, no meshes; timed: the last 4000 steps", "particles": atoms,
           "steps": 4000, "loop_time_s": loop_time, "wall_s": wall,
           "atom_steps_per_s": atoms * 4000 / loop_time}
    return res


def _short_scene(end_time: float, name: str = "ci", extra=None):
    cfg = validate_config(deep_merge(load_config(name), extra or {}))
    return cfg, int(round(end_time / float(cfg["dem"]["timestep"])))


def _atom_steps(work: Path, p: dict) -> float:
    rows = DREC.merged_records(work)
    return float((rows[:, DREC.RECORD_COLUMNS.index("atoms")] * p["output_every"]).sum())


def parallel(end_time: float = 0.6, name: str = "ci") -> dict:
    res = {"what": f"{name} DEM to t = {end_time} s, 1 vs 2 MPI processes", "runs": {}}
    tables = {}
    with tempfile.TemporaryDirectory() as tmp:
        cfg, end = _short_scene(end_time, name)
        G.write_geometry(cfg, Path(tmp) / "geometry")
        for n in (1, 2):
            work, out = Path(tmp) / f"work{n}", Path(tmp) / f"dem{n}"
            t0 = time.time()
            info = DR.run_dem(cfg, Path(tmp) / "geometry", work, out, processes=n, end_step=end)
            wall = time.time() - t0
            p = json.loads((work / "params.json").read_text())
            tables[n] = pd.read_csv(out / "throughput.csv")
            res["runs"][n] = {"wall_s": wall, "liggghts_wall_s": info["wall_time"],
                              "atom_steps_per_s": _atom_steps(work, p) / info["wall_time"],
                              "final_counts": info["final_counts"]}
    t_from = 0.2
    comp = {}
    for st in ("z0", "z1", "z2", "z3", "z4"):
        a = tables[1][(tables[1].station == st) & (tables[1].time > t_from)].volume.to_numpy()
        b = tables[2][(tables[2].station == st) & (tables[2].time > t_from)].volume.to_numpy()
        se = np.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
        comp[st] = {"mean_np1": a.mean(), "mean_np2": b.mean(), "welch_t": float((a.mean() - b.mean()) / se)}
    res["throughput_after_s"] = t_from
    res["comparison"] = comp
    return res


def scene(name: str, keep: str | None = None) -> dict:
    cfg = validate_config(load_config(name))
    with tempfile.TemporaryDirectory() as tmp:
        if keep:
            tmp = keep
            Path(tmp).mkdir(parents=True, exist_ok=True)
        G.write_geometry(cfg, Path(tmp) / "geometry")
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.time()
        info = DR.run_dem(cfg, Path(tmp) / "geometry", Path(tmp) / "work", Path(tmp) / "dem")
        wall = time.time() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        p = json.loads((Path(tmp) / "work" / "params.json").read_text())
        steps = _atom_steps(Path(tmp) / "work", p)
        out_size = sum(f.stat().st_size for f in (Path(tmp) / "dem").rglob("*") if f.is_file())
    return {"what": f"scene {name}: full DEM", "wall_s": wall, "liggghts_wall_s": info["wall_time"],
            "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "simulated_s": info["end_time"], "atom_steps": steps,
            "atom_steps_per_s": steps / info["wall_time"], "final_counts": info["final_counts"],
            "max_overlap_ratio": info["max_overlap_ratio"], "output_bytes": out_size,
            "load_average_after": list(__import__("os").getloadavg())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["bare", "parallel", "scene"])
    ap.add_argument("scene", nargs="?", default="ci")
    ap.add_argument("--keep", default=None, help="scene: keep geometry/, work/ and dem/ in this folder")
    ap.add_argument("--end-time", type=float, default=0.6, help="parallel: simulated time of each run [s]")
    args = ap.parse_args(argv)
    if shutil.which("liggghts") is None:
        print("liggghts not installed", file=sys.stderr)
        return 1
    res = {"bare": bare, "parallel": lambda: parallel(args.end_time, args.scene)}.get(
        args.what, lambda: scene(args.scene, args.keep))()
    OUT.mkdir(parents=True, exist_ok=True)
    name = f"dem_{args.what}" + (f"_{args.scene}" if args.what == "scene" or args.scene != "ci" else "")
    (OUT / f"{name}.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    print(json.dumps(res, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
