"""DEM benchmarks (real LIGGGHTS runs; numbers only from here, never from tests).

    python bench/dem_bench.py bare       # LIGGGHTS' own throughput: a bare settling box, same contact model
    python bench/dem_bench.py parallel   # ci DEM cut short, 1 vs 2 MPI processes: wall time and throughput
    python bench/dem_bench.py parallel demo --end-time 0.4   # the same for another scene
    python bench/dem_bench.py parallel demo --end-time 0.3 --particles-x 4   # 4 x the particles (smaller radii)
    python bench/dem_bench.py scene ci   # a scene's full DEM: wall time, CPU time, atom-steps/s
    python bench/dem_bench.py profile demo --end-time 1.5   # where a scene's DEM spends its time

profile: the scene's DEM runs to --end-time on one core; from its last restart the same segment
(PROFILE_STEPS steps) is rerun with one thing changed at a time (walls removed, coarser wall meshes,
no bookkeeping, other neighbour skins), back to back with bare beds of the same particles (deep,
as `bare`; and shallow, on a primitive floor and on a meshed floor, so that about as many particles
touch a wall as in the scene). Each run reports LIGGGHTS' loop-time breakdown and atom-steps/s; the
scene run also the fraction of particles touching a wall.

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


def deep_bed_input(n_particles: int) -> str:
    """The bare bed of `bare`: n_particles settled in a 6 cm periodic box, timed over its last run."""
    return BARE.format(L=0.06, H=0.2, Li=0.058, Hi=0.198, skin=0.002, N=n_particles)


def bare(n_particles: int = 2000) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.time()
        run = _run_liggghts(Path(tmp), deep_bed_input(n_particles))
        wall = time.time() - t0
    return {"what": "bare LIGGGHTS: a settled bed in a box (0.5 s of settling first), Hertz + epsd2, "
                    "r = 2 mm, E = 8e6 Pa, dt = 2.5e-5 s, periodic in x and y, no meshes; timed: the last "
                    f"{run['steps']} steps", "particles": run["atoms"], "steps": run["steps"],
            "loop_time_s": run["loop_time_s"], "wall_s": wall, "atom_steps_per_s": run["atom_steps_per_s"]}


PROFILE_STEPS = 4000
BREAKDOWN = ("Pair", "Neigh", "Comm", "Outpt", "Modfy", "Other")
SHALLOW_SIDE = 0.15          # m: 2000 particles of r = 2 mm settle two to three layers deep
FLOOR_CELLS = 10             # meshed floor: 10 x 10 squares, two triangles each (15 mm facets)


def loop_breakdown(log_text: str) -> dict:
    """The last run's loop time, steps, atoms and the per-section times [s] of a LIGGGHTS log."""
    loops = [line for line in log_text.splitlines() if line.startswith("Loop time")]
    if not loops:
        raise RuntimeError("no 'Loop time' line in the LIGGGHTS output (the run failed?)")
    # "Loop time of T on P procs for S steps with N atoms[, finish time ...]"
    words = loops[-1].replace(",", " ").split()
    res = {"loop_time_s": float(words[3]), "steps": int(words[words.index("steps") - 1]),
           "atoms": int(words[words.index("atoms") - 1])}
    tail = log_text[log_text.rfind("Loop time"):]
    for name in BREAKDOWN:
        for line in tail.splitlines():
            if line.startswith(name) and "time (%)" in line:
                res[f"{name.lower()}_s"] = float(line.split("=")[1].split()[0])
                break
    res["atom_steps_per_s"] = res["atoms"] * res["steps"] / res["loop_time_s"]
    return res


def _run_liggghts(cwd: Path, text: str) -> dict:
    for sub in ("slab", "profile", "restart"):
        (cwd / sub).mkdir(parents=True, exist_ok=True)
    (cwd / "in.bench").write_text(text)
    proc = subprocess.run(["liggghts", "-in", "in.bench", "-log", "log.bench"], cwd=cwd, capture_output=True,
                          text=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"LIGGGHTS failed in {cwd}: {proc.stdout[-800:]}")
    return loop_breakdown((cwd / "log.bench").read_text())


def _floor_stl(path: Path, side: float, cells: int) -> None:
    """A square floor z = 0 of cells x cells squares (two triangles each), normal +z."""
    G.write_stl(path, G.rectangle((0.0, 0.0, 0.0), (side, 0.0, 0.0), (0.0, side, 0.0), side / cells))


def _bare_inputs(tmp: Path, n_particles: int) -> dict:
    """Input texts of the bare beds: deep (as `bare`); shallow on a primitive floor and on a meshed
    floor, static, with curvature_tolerant, with a surface velocity, and turning slowly (move/mesh)."""
    deep = deep_bed_input(n_particles)
    shallow = BARE.format(L=SHALLOW_SIDE, H=0.2, Li=SHALLOW_SIDE - 0.002, Hi=0.05, skin=0.002, N=n_particles)
    _floor_stl(tmp / "floor.stl", SHALLOW_SIDE, FLOOR_CELLS)
    primitive = "fix floor all wall/gran model hertz tangential history rolling_friction epsd2 primitive type 1 zplane 0.0"
    wall = "fix floor all wall/gran model hertz tangential history rolling_friction epsd2 mesh n_meshes 1 meshes floormesh"
    mesh = f"fix floormesh all mesh/surface file {tmp / 'floor.stl'} type 1"
    centre = SHALLOW_SIDE / 2
    floors = {"bare_shallow_mesh": f"{mesh}\n{wall}",
              "bare_shallow_mesh_curvature_tolerant": f"{mesh} curvature_tolerant yes\n{wall}",
              "bare_shallow_mesh_surface_velocity": f"{mesh} surface_vel 0.01 0.0 0.0\n{wall}",
              # one turn in 100 s: the particles barely move with it, the mesh is re-placed every step
              "bare_shallow_mesh_turning": (f"{mesh}\n{wall}\nfix floor_turn all move/mesh mesh floormesh rotate "
                                            f"origin {centre!r} {centre!r} 0.0 axis 0.0 0.0 1.0 period 100.0")}
    return {"bare_deep": deep, "bare_shallow_primitive": shallow,
            **{key: shallow.replace(primitive, text) for key, text in floors.items()}}


def _scene_variants(text: str, coarse_text: str) -> dict:
    """The scene segment with one thing changed at a time (string edits of the rendered input)."""
    lines = text.splitlines()
    walls = next(line for line in lines if line.startswith("fix walls "))
    no_walls = walls.split(" mesh n_meshes")[0] + " primitive type 2 zplane -1.0"   # a wall no particle reaches
    bookkeeping = ("fix record ", "compute pairs", "compute maxdelta", "compute stations", "dump", "fix tscheck")
    lean = [line for line in lines if not line.startswith(bookkeeping)]
    lean = ["thermo_style custom step atoms" if line.startswith("thermo_style") else line for line in lean]

    def skin(factor: float) -> str:
        out = []
        for line in lines:
            if line.startswith("neighbor "):
                line = f"neighbor        {float(line.split()[1]) * factor!r} bin"
            out.append(line)
        return "\n".join(out) + "\n"
    return {"scene": text, "scene_no_walls": text.replace(walls, no_walls),
            "scene_coarse_meshes": coarse_text, "scene_no_bookkeeping": "\n".join(lean) + "\n",
            "scene_skin_x0.5": skin(0.5), "scene_skin_x2.5": skin(2.5)}


def _wall_contact_fraction(cwd: Path, text: str, wall_fix: str = "walls") -> dict:
    """Particles touching the wall fix ``wall_fix`` and particle contacts per particle, at the start
    of the input's last run (that run replaced by one step)."""
    lines = [line for line in text.splitlines() if not line.startswith(("write_restart", "dump"))]
    last_run = max(i for i, line in enumerate(lines) if line.startswith("run "))
    lines = [line + " store_force yes" if line.startswith(f"fix {wall_fix} ") else line for line in lines[:last_run]]
    force = f"f_force_{wall_fix}"
    lines += ["compute touching all contact/atom",
              f"variable on_wall atom \"({force}[1]^2+{force}[2]^2+{force}[3]^2)>0\"",
              "compute nwall all reduce sum v_on_wall", "compute npair all reduce sum c_touching",
              "thermo_style custom step atoms c_nwall c_npair", "thermo 1", "run 1"]
    _run_liggghts(cwd, "\n".join(lines) + "\n")
    log = (cwd / "log.bench").read_text().splitlines()
    head = max(i for i, line in enumerate(log) if line.split()[:1] == ["Step"] and "nwall" in line)   # thermo cuts names to 8 characters
    _, atoms, on_wall, contacts = (float(w) for w in log[head + 1].split())
    return {"particles": atoms, "fraction_touching_a_wall": on_wall / atoms,
            "particle_contacts_per_particle": contacts / atoms}


def profile(name: str = "demo", end_time: float = 1.5, keep: str | None = None) -> dict:
    """Where a scene's DEM spends its time, against bare LIGGGHTS (see the module doc). With
    ``keep`` the runs stay in that folder and a rerun reuses its scene DEM (it resumes at the end)."""
    from workflow_scripts.dem import inputs as DI
    res = {"what": f"{name} DEM to t = {end_time} s on one core; its last {PROFILE_STEPS} steps rerun "
                   "with one change at a time, back to back with bare beds of the same particles", "runs": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(keep or tmp)
        cfg, end = _short_scene(end_time, name)
        G.write_geometry(cfg, tmp / "geometry")
        coarse_cfg = validate_config(deep_merge(cfg, {"geometry": {"mesh": {
            "segments_per_turn": max(8, int(cfg["geometry"]["mesh"]["segments_per_turn"]) // 2),
            "roll_segments_per_turn": max(8, int(cfg["geometry"]["mesh"]["roll_segments_per_turn"]) // 2),
            "axial_segment": 4 * float(cfg["geometry"]["mesh"]["axial_segment"])}}}))
        G.write_geometry(coarse_cfg, tmp / "geometry_coarse")
        work = tmp / "work"
        DR.run_dem(cfg, tmp / "geometry", work, tmp / "dem", processes=1, end_step=end)
        p = json.loads((work / "params.json").read_text())
        start = max(int(f.name.split(".")[1]) for f in (work / "restart").glob("restart.*.bin"))
        restart = str((work / "restart" / f"restart.{start}.bin").resolve())
        text = DI.render_input(cfg, p, p["paths"], start, restart_file=restart, end_step=start + PROFILE_STEPS,
                               record_file="record.txt")
        coarse_text = text.replace(str((tmp / "geometry").resolve()), str((tmp / "geometry_coarse").resolve()))
        triangles = {}
        for d in ("geometry", "geometry_coarse"):
            triangles[d] = int(sum((f.stat().st_size - 84) // 50 for f in (tmp / d).rglob("dem/*.stl")))
        res["wall_triangles"] = {"scene": triangles["geometry"], "scene_coarse_meshes": triangles["geometry_coarse"]}
        res["contacts"] = _wall_contact_fraction(tmp / "contacts", text)
        n_bare = int(round(res["contacts"]["particles"]))
        runs = {**_scene_variants(text, coarse_text), **_bare_inputs(tmp, n_bare)}
        res["contacts_bare_shallow_mesh"] = _wall_contact_fraction(tmp / "contacts_bare", runs["bare_shallow_mesh"], "floor")
        for key, body in runs.items():
            print(f"dem_bench profile: {key}", file=sys.stderr, flush=True)
            res["runs"][key] = _run_liggghts(tmp / key, body)
    ref = res["runs"]["bare_deep"]["atom_steps_per_s"]
    for r in res["runs"].values():
        r["ratio_to_bare_deep"] = r["atom_steps_per_s"] / ref
    # fix time above the same bed without walls, per particle on a wall and step [microseconds]
    for key, no_wall, contacts in (("scene", "scene_no_walls", "contacts"),
                                   ("bare_shallow_mesh", "bare_deep", "contacts_bare_shallow_mesh")):
        run, on_wall = res["runs"][key], res[contacts]["fraction_touching_a_wall"] * res[contacts]["particles"]
        res[f"wall_us_per_contact_step_{key}"] = 1e6 * (run["other_s"] - res["runs"][no_wall]["other_s"]) / (
            run["steps"] * on_wall)
    res["ratio_to_bare_shallow_mesh"] = (res["runs"]["scene"]["atom_steps_per_s"]
                                         / res["runs"]["bare_shallow_mesh"]["atom_steps_per_s"])
    return res


def _short_scene(end_time: float, name: str = "ci", extra=None):
    cfg = validate_config(deep_merge(load_config(name), extra or {}))
    return cfg, int(round(end_time / float(cfg["dem"]["timestep"])))


def _atom_steps(work: Path, p: dict) -> float:
    rows = DREC.merged_records(work)
    return float((rows[:, DREC.RECORD_COLUMNS.index("atoms")] * p["output_every"]).sum())


def more_particles(name: str, factor: float) -> dict:
    """Config overlay with ``factor`` x the particles of a scene: the radii (dem.knobs.size_scale)
    divided by factor^(1/3), the time step by the next whole number above it (the Rayleigh step
    scales with the radius; a whole divisor keeps the output and phase intervals on the step grid)."""
    if factor == 1.0:
        return {}
    base = validate_config(load_config(name))
    shrink = factor ** (1.0 / 3.0)
    return {"dem": {"knobs": {"size_scale": float(base["dem"]["knobs"]["size_scale"]) / shrink},
                    "timestep": float(base["dem"]["timestep"]) / int(np.ceil(shrink - 1e-9))}}


def parallel(end_time: float = 0.6, name: str = "ci", particles_factor: float = 1.0) -> dict:
    res = {"what": f"{name} DEM to t = {end_time} s, 1 vs 2 MPI processes"
                   + (f", {particles_factor:g} x the particles" if particles_factor != 1.0 else ""), "runs": {}}
    tables = {}
    with tempfile.TemporaryDirectory() as tmp:
        cfg, end = _short_scene(end_time, name, more_particles(name, particles_factor))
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
    ap.add_argument("what", choices=["bare", "parallel", "scene", "profile"])
    ap.add_argument("scene", nargs="?", default="ci")
    ap.add_argument("--keep", default=None, help="scene, profile: keep geometry/, work/ and dem/ in this folder")
    ap.add_argument("--end-time", type=float, default=None,
                    help="parallel: simulated time of each run [s] (0.6); profile: of the scene run (1.5)")
    ap.add_argument("--particles-x", type=float, default=1.0,
                    help="parallel: this many times the scene's particles (radii / x^(1/3), time step with them)")
    args = ap.parse_args(argv)
    if shutil.which("liggghts") is None:
        print("liggghts not installed", file=sys.stderr)
        return 1
    res = {"bare": bare, "parallel": lambda: parallel(args.end_time or 0.6, args.scene, args.particles_x),
           "profile": lambda: profile(args.scene, args.end_time or 1.5, args.keep)}.get(
        args.what, lambda: scene(args.scene, args.keep))()
    OUT.mkdir(parents=True, exist_ok=True)
    name = f"dem_{args.what}" + (f"_{args.scene}" if args.what in ("scene", "profile") or args.scene != "ci" else "")
    name += f"_x{args.particles_x:g}" if args.particles_x != 1.0 else ""
    (OUT / f"{name}.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    print(json.dumps(res, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
