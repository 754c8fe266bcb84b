"""Run the screw-feeder DEM with LIGGGHTS: prepare, run (resuming from restarts), guard, publish.

Work directory (``results/<scene>/dem_work/``, not a Snakemake output, so a killed job keeps it):
  params.json          everything dem_input.dem_parameters derived (SI)
  prefill.data         pre-fill (read_data), if dem.knobs.prefill (dem_input.prefill_particles)
  outlet.stl           outlet plane for massflow/mesh (particles crossing it are deleted)
  in.<S>.liggghts      the input of the segment that started at step S (0 = fresh start)
  record.<S>.txt       one row per output interval written by that segment (fix print)
  segment.<S>.json     removed-particle count carried over into a resumed segment
  wall_times.txt       start, end step and wall time of every segment
  log.<S>.liggghts     LIGGGHTS log of that segment
  restart/restart.<step>.bin, slab/slab.<step>.dump, profile/profile.<step>.dump

Resume: the newest restart at step S is used if the run is known to have passed it (a record
row after S exists) or it is the final one; dumps at steps >= S are deleted (they are rewritten
by the resumed segment), records of older segments are cut at S when merged, so no output is
lost or duplicated (LIGGGHTS does not restore the removed-particle count from a restart; see
removed_offset). Progress (simulated time, phase, steps/s, ETA) goes to stdout/log.

Guards (docs/method.md §2): dt against the Rayleigh limit before the run (dem_input.dem_parameters) and
during it (fix check/timestep/gran); lost particles / inserted > dem.guards.max_lost_fraction or
max overlap / r_min > dem.guards.max_overlap_ratio stop the run with a DemRunError.

MPI: ``processes`` > 1 runs ``mpirun -np N``; as root, ``--allow-run-as-root`` is added (OpenMPI
refuses root otherwise; containers and CI run as root here). In a Snakemake job N follows the
allocation (:func:`mpi_processes`: SLURM_NTASKS, the rule's ``tasks`` resource, else its threads).
Where LIGGGHTS runs (host or the podman image) is ``software.runtime`` (common/runtime.py).

Standalone: ``python -m workflow_scripts.dem.run --scene ci --geometry results/ci/geometry
--work results/ci/dem_work --out results/ci/dem``.
"""
import argparse
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Mapping

import numpy as np

from workflow_scripts.common import runtime
from workflow_scripts.common.atomic import write_text_atomic
from workflow_scripts.common.entry import run_stage
from workflow_scripts.common.tools import liggghts_version
from workflow_scripts.dem import inputs as DI
from workflow_scripts.dem import publish as DP
from workflow_scripts.dem.records import REMOVED, merged_records, segments
from workflow_scripts.geometry import machine as G

THERMO = re.compile(r"^\s*(\d+)\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s*$")


class DemRunError(RuntimeError):
    """The DEM failed or broke a guard; the message says which and what to change."""


def geometry_info(geometry_dir: Path) -> dict:
    """The DEM set's derived geometry: ``<dir>/dem/geometry.json`` (written by the dem_geometry
    rule), else the combined ``<dir>/geometry.json`` of a standalone geometry run."""
    per_set = Path(geometry_dir) / "dem" / "geometry.json"
    return json.loads((per_set if per_set.exists() else Path(geometry_dir) / "geometry.json").read_text())


def prepare(cfg: Mapping, geometry_dir: Path, work: Path) -> dict:
    """Parameters, outlet mesh and pre-fill in ``work``; returns the parameters."""
    geometry_dir, work = Path(geometry_dir).resolve(), Path(work)
    info = geometry_info(geometry_dir)
    p = DI.dem_parameters(cfg, info)
    for sub in ("restart", "slab", "profile"):
        (work / sub).mkdir(parents=True, exist_ok=True)
    G.write_stl(work / "outlet.stl", DI.outlet_mesh(cfg, p["outlet_z"]))
    if p["prefill"]:
        pos, radii = DI.prefill_particles(cfg, p)
    else:
        pos, radii = np.zeros((0, 3)), np.zeros(0)
    DI.write_data_file(work / "prefill.data", pos, radii, p["density"], p["box"])
    p["prefill_count"] = int(len(pos))
    # solid fraction of the pre-fill (channel, chamber, machine): a fidelity knob's setting, recorded
    p["prefill_solid_fraction"] = (DI.prefill_solid_fraction(cfg, p["gap"], pos, radii, cell=p["r_min"] / 4)
                                   if p["prefill"] else None)
    p["paths"] = {c: str(geometry_dir / "dem" / f"{c}.stl") for c in G.COMPONENTS}
    p["paths"].update({"outlet": str((work / "outlet.stl").resolve()), "restart": "restart",
                       "slab": "slab", "profile": "profile"})
    write_text_atomic(work / "params.json", json.dumps(p, indent=1, sort_keys=True) + "\n")
    return p


def usable_restart(work: Path, end_step: int) -> int | None:
    """Step of the newest restart the run is known to have completed (see module doc)."""
    rows = merged_records(work)
    last = int(rows[:, 0].max()) if len(rows) else -1
    finished = None
    if (Path(work) / "complete").exists():
        finished = json.loads((Path(work) / "complete").read_text()).get("end_step")
    best = None
    for f in Path(work, "restart").glob("restart.*.bin"):
        m = re.match(r"restart\.(\d+)\.bin$", f.name)
        if not m:
            continue
        s = int(m.group(1))
        done = s == finished or s < last
        if done and f.stat().st_size > 0 and (best is None or s > best):
            best = s
    return best


def _trim_outputs(work: Path, from_step: int) -> None:
    for sub, stem in (("slab", "slab"), ("profile", "profile")):
        for f in Path(work, sub).glob(f"{stem}.*.dump"):
            m = re.match(rf"{stem}\.(\d+)\.dump$", f.name)
            if m and int(m.group(1)) >= from_step:
                f.unlink()
    for s in segments(work):
        if s >= from_step:
            (Path(work) / f"record.{s}.txt").unlink()
            (Path(work) / f"segment.{s}.json").unlink(missing_ok=True)


def _die_with_parent() -> None:
    """Child-side: SIGKILL LIGGGHTS when the runner dies (Linux prctl PR_SET_PDEATHSIG), so a
    killed job never leaves a solver writing into the work directory."""
    try:
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except (OSError, AttributeError):
        pass
    os.setsid()


def liggghts_command(input_file: str, processes: int, cfg: Mapping | None = None,
                     cwd: str | Path = ".", extra: list[str] | None = None) -> list[str]:
    """The LIGGGHTS command line, started from ``cwd`` (the work directory), on the host or in the
    image after ``software.runtime`` (workflow_scripts/common/runtime.py)."""
    exe = runtime.executable("liggghts", cfg, "install it with 'apt-get install liggghts' (or 'make setup')",
                             error=DemRunError)
    cmd = [exe, "-in", input_file] + list(extra or [])
    if processes > 1:
        mpi = ["mpirun"] + (["--allow-run-as-root"] if hasattr(os, "geteuid") and os.geteuid() == 0 else [])
        cmd = mpi + ["-np", str(processes)] + cmd
    in_image = runtime.settings(cfg)["runtime"] != "host"
    stdbuf = "stdbuf" if in_image else shutil.which("stdbuf")   # coreutils is in the image
    cmd = ([stdbuf, "-o0", "-e0"] if stdbuf else []) + cmd   # docs/method.md §10: unbuffered, or errors are lost
    return runtime.wrap(cmd, cfg, cwd=cwd)


def mpi_processes(threads: int, resources=None, environ: Mapping[str, str] | None = None) -> tuple[int, str]:
    """LIGGGHTS MPI ranks and where the number came from, in this order:

    1. ``SLURM_NTASKS`` (a job started by sbatch/salloc with --ntasks): the allocation's tasks;
    2. the rule's ``tasks`` resource (the Slurm profile, profiles/slurm/config.yaml, sets it; the
       executor plugin asks sbatch for that many tasks but removes the SLURM_* variables but the
       job id from the environment it starts an ``mpi`` rule in);
    3. the rule's threads (``dem.mpi_processes``): every local run.
    """
    environ = os.environ if environ is None else environ
    ntasks = environ.get("SLURM_NTASKS")
    if ntasks and ntasks.isdigit() and int(ntasks) >= 1:
        return int(ntasks), "SLURM_NTASKS"
    tasks = None
    if resources is not None:
        tasks = resources.get("tasks") if isinstance(resources, Mapping) else getattr(resources, "tasks", None)
    if isinstance(tasks, (int, float)) and not isinstance(tasks, bool) and int(tasks) >= 1:
        return int(tasks), "resources.tasks"
    return max(int(threads), 1), "threads"


def slurm_mpi_environment(processes: int, environ: Mapping[str, str] | None = None,
                          query=None) -> dict[str, str]:
    """Variables OpenMPI's Slurm support needs, when a Slurm job's environment lacks them.

    snakemake-executor-plugin-slurm starts a job's rule with every SLURM_* variable removed but the
    job id; Debian's OpenMPI then sees a Slurm job (SLURM_JOBID) without SLURM_NODELIST /
    SLURM_TASKS_PER_NODE and mpirun aborts ("the SLURM resource allocator expects to find ...").
    They are rebuilt from ``scontrol show job -o <id>`` (``query``: a function returning that line,
    for tests), or, if scontrol cannot be asked, for one node: this host with ``processes`` tasks.
    Outside Slurm, or with the variables present, nothing is changed ({}).
    """
    environ = os.environ if environ is None else environ
    job = environ.get("SLURM_JOB_ID") or environ.get("SLURM_JOBID")
    if not job or processes <= 1 or environ.get("SLURM_NODELIST"):
        return {}
    line = ""
    try:
        line = query(job) if query else subprocess.run(["scontrol", "show", "job", "-o", job], capture_output=True,
                                                      text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        line = ""
    fields = dict(f.split("=", 1) for f in line.split() if "=" in f)
    nodes = fields.get("NodeList") if fields.get("NodeList") not in (None, "", "(null)") else None
    nnodes = int(fields["NumNodes"]) if fields.get("NumNodes", "").isdigit() else 1
    ntasks = int(fields["NumTasks"]) if fields.get("NumTasks", "").isdigit() else processes
    if nodes is None:                       # no scontrol (e.g. no slurm.conf in the job's view): one node
        nodes, nnodes, ntasks = socket.gethostname().split(".")[0], 1, processes
    if nnodes == 1:
        per_node = str(ntasks)
    elif ntasks % nnodes == 0:
        per_node = f"{ntasks // nnodes}(x{nnodes})"
    else:                                   # uneven: let OpenMPI count the slots from the node list
        per_node = ",".join(["1"] * nnodes)
    return {"SLURM_NODELIST": nodes, "SLURM_JOB_NODELIST": nodes, "SLURM_TASKS_PER_NODE": per_node,
            "SLURM_NNODES": str(nnodes), "SLURM_NTASKS": str(ntasks)}


def run_liggghts(cfg: Mapping, p: Mapping, work: Path, processes: int = 1, echo=print,
                 end_step: int | None = None) -> float:
    """Run (or resume) LIGGGHTS to ``end_step`` in ``work``; returns the wall time in s."""
    work = Path(work)
    end = p["step_end"] if end_step is None else int(end_step)
    if end % p["output_every"]:
        raise DemRunError(f"end step {end} must be a multiple of the output interval ({p['output_every']} steps)")
    if (work / "complete").exists() and json.loads((work / "complete").read_text()).get("end_step") == end:
        return 0.0
    start = usable_restart(work, end) or 0
    if start >= end:
        return 0.0
    offset = 0.0
    if start:
        before = merged_records(work)
        offset = float(before[before[:, 0] == start, REMOVED][0])
    _trim_outputs(work, start)
    if start:
        write_text_atomic(work / f"segment.{start}.json", json.dumps({"removed_offset": offset}) + "\n")
    (work / "complete").unlink(missing_ok=True)
    restart = f"restart/restart.{start}.bin" if start else None
    text = DI.render_input(cfg, p, p["paths"], start, restart_file=restart, data_file="prefill.data",
                           record_file=f"record.{start}.txt", end_step=end)
    write_text_atomic(work / f"in.{start}.liggghts", text)
    cmd = liggghts_command(f"in.{start}.liggghts", processes, cfg, cwd=work, extra=["-log", f"log.{start}.liggghts"])
    echo(f"dem: {'resuming from step ' + str(start) if start else 'starting'}; {' '.join(cmd)}")
    guards = cfg["dem"]["guards"]
    t0 = time.time()
    env = None
    if processes > 1 and runtime.settings(cfg)["runtime"] == "host":
        extra_env = slurm_mpi_environment(processes)
        if extra_env:
            echo(f"dem: Slurm job without its allocation variables; for mpirun: {extra_env}")
            env = {**os.environ, **extra_env}
    elif processes == 1 and any(k.startswith("SLURM_") for k in os.environ):
        # one rank, no mpirun: LIGGGHTS' MPI_Init would take a Slurm job step for an srun direct
        # launch and fail (Debian's OpenMPI has no Slurm PMI); without SLURM_* it starts as a singleton
        env = runtime.without_slurm()
    proc = subprocess.Popen(cmd, cwd=work, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            bufsize=1, preexec_fn=_die_with_parent, env=env)

    def _terminate(signum, frame):                  # Snakemake or the user cancels: stop LIGGGHTS too
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
        raise DemRunError(f"dem: interrupted by signal {signum}; rerun to resume from the latest restart")
    previous = {sig: signal.signal(sig, _terminate) for sig in (signal.SIGTERM, signal.SIGINT)}
    tail: list[str] = []
    failure = None
    last_report = 0.0
    assert proc.stdout is not None
    try:
        for line in proc.stdout:
            tail = (tail + [line.rstrip()])[-40:]
            m = THERMO.match(line)
            if not m:
                if "ERROR" in line:
                    failure = line.strip()
                continue
            step, _, atoms, ins, removed, frr, maxd = (float(x) for x in m.groups())
            removed += offset
            t_sim = step * p["dt"]                       # LIGGGHTS' `time` restarts at 0 after read_restart
            if step <= start:                            # set-up line: fixes not yet restored/evaluated
                continue
            relaxing = step <= p.get("step_relax_end", 0)   # overlapping pre-fill still relaxing
            inserted = p["prefill_count"] + ins
            lost = inserted - atoms - removed
            if inserted > 0 and lost / inserted > float(guards["max_lost_fraction"]):
                failure = (f"{int(lost)} particles lost of {int(inserted)} inserted "
                           f"(> dem.guards.max_lost_fraction = {guards['max_lost_fraction']}) at t = {t_sim:.4g} s: "
                           "particles escape the machine; check the geometry (leaks) or lower dem.timestep")
            elif not relaxing and maxd / p["r_min"] > float(guards["max_overlap_ratio"]):
                failure = (f"max overlap / r_min = {maxd / p['r_min']:.4g} > dem.guards.max_overlap_ratio = "
                           f"{guards['max_overlap_ratio']} at t = {t_sim:.4g} s: stiffen the particles "
                           "(dem.knobs.stiffness_scale), widen dem.gap or slow the screw")
            elif frr > float(cfg["dem"]["guards"]["rayleigh_fraction"]) * (1 + 1e-9):
                failure = (f"check/timestep/gran: dt = {frr:.4g} x Rayleigh time step > "
                           f"dem.guards.rayleigh_fraction = {cfg['dem']['guards']['rayleigh_fraction']}")
            if failure:
                os.killpg(proc.pid, signal.SIGTERM)
                break
            now = time.time()
            if now - last_report > 5 or step >= end:
                done = max(step - start, 1)
                rate = done / max(now - t0, 1e-9)
                eta = (end - step) / rate
                echo(f"dem: t = {t_sim:.4f} s ({DI.phase_of(int(step), p)}), step {int(step)}/{end}, "
                     f"{rate:.0f} steps/s, {rate * atoms:.3g} atom-steps/s, {int(atoms)} particles, "
                     f"removed {int(removed)}, ETA {eta:.0f} s")
                last_report = now
        rc = proc.wait()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    wall = time.time() - t0
    if failure or rc != 0:
        raise DemRunError(f"LIGGGHTS failed in {work} ({failure or f'exit status {rc}'}):\n" + "\n".join(tail[-25:]))
    with open(work / "wall_times.txt", "a") as fh:          # one line per segment: start end wall[s]
        fh.write(f"{start} {end} {wall:.3f}\n")
    write_text_atomic(work / "complete", json.dumps({"end_step": end}) + "\n")
    _keep_latest_restarts(work, keep=2)
    return wall


def _keep_latest_restarts(work: Path, keep: int) -> None:
    files = sorted(Path(work, "restart").glob("restart.*.bin"),
                   key=lambda f: int(re.match(r"restart\.(\d+)\.bin$", f.name).group(1)))
    for f in files[:-keep]:
        f.unlink()


def run_dem(cfg: Mapping, geometry_dir: Path, work: Path, out: Path, processes: int | None = None,
            echo=print, end_step: int | None = None) -> dict:
    """Prepare (if needed), run or resume, then publish the outputs into ``out``."""
    work = Path(work)
    params_file = work / "params.json"
    if params_file.exists() and segments(work):
        p = json.loads(params_file.read_text())
        fresh = DI.dem_parameters(cfg, geometry_info(geometry_dir))
        stale = [k for k in fresh if k in p and fresh[k] != p[k]]
        if stale:                                   # another config: start over, never mix runs
            shutil.rmtree(work)
            p = prepare(cfg, geometry_dir, work)
    else:
        if work.exists():
            shutil.rmtree(work)
        p = prepare(cfg, geometry_dir, work)
    nproc = int(processes if processes is not None else cfg["dem"]["mpi_processes"])
    run_liggghts(cfg, p, work, nproc, echo=echo, end_step=end_step)
    walls = [float(line.split()[2]) for line in (work / "wall_times.txt").read_text().splitlines() if line.strip()]
    return DP.publish(cfg, p, work, out, wall_time=sum(walls), processes=nproc, version=liggghts_version(cfg))


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.validation import load_validated_or_exit

    ap = argparse.ArgumentParser(description="Run the screw-feeder DEM (LIGGGHTS).")
    ap.add_argument("--scene", default=None)
    ap.add_argument("--override", action="append", default=[], help="extra YAML overlay(s)")
    ap.add_argument("--geometry", required=True, help="geometry directory (geometry.json, dem/*.stl)")
    ap.add_argument("--work", required=True, help="work directory (restarts, raw records)")
    ap.add_argument("--out", required=True, help="output directory results/<scene>/dem")
    ap.add_argument("--np", type=int, default=None, help="MPI processes (default dem.mpi_processes)")
    ap.add_argument("--end-time", type=float, default=None,
                    help="stop at this simulated time (s, a multiple of the output interval; default: the full run)")
    args = ap.parse_args(argv)
    overlays = ([args.scene] if args.scene else []) + args.override
    cfg = load_validated_or_exit(*overlays)
    try:
        end_step = None
        if args.end_time is not None:
            end_step = int(round(args.end_time / float(cfg["dem"]["timestep"])))
        info = run_dem(cfg, Path(args.geometry), Path(args.work), Path(args.out), processes=args.np,
                       end_step=end_step)
    except (DemRunError, DI.DemConfigError) as exc:
        print(f"dem: {exc}", file=sys.stderr)
        return 1
    print(f"dem: done, wall time {info['wall_time']:.1f} s")
    return 0


def from_snakemake(smk) -> None:
    # Progress goes to the rule's log as it happens (a DEM runs for minutes to hours).
    with open(smk.log[0], "a") as log:
        def echo(msg):
            log.write(msg + "\n")
            log.flush()
            print(msg, flush=True)

        nproc, source = mpi_processes(smk.threads, smk.resources)
        echo(f"dem: {nproc} MPI process(es) (from {source}); runtime {runtime.settings(smk.config)['runtime']}")
        run_dem(dict(smk.config), Path(smk.input.geometry).parent.parent, Path(smk.params.work),
                Path(smk.output.run_json).parent, processes=nproc, echo=echo)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main, redirect_log=False)
