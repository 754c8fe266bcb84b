"""Stage: coarse-grain every slab snapshot of the recording window on the z1 plane grid (Eqs. 6-8, 10).

Inputs: ``dem/slab/`` (dump custom, columns id type x y z vx vy vz radius mass), ``dem/run.json``,
``bridge/steady_state.json`` (recording window). Output ``bridge/cg_snapshots.npz``:

=================  ==========================  ===========================================
array              shape                       meaning [unit]
=================  ==========================  ===========================================
time, step         (nt,)                       snapshot time [s], LIGGGHTS step
x, y               (nx,), (ny,)                node coordinates [m] (z = z1)
density            (nt, ny, nx)                mass density ρ [kg/m³]
momentum           (nt, 3, ny, nx)             momentum density p [kg/(m² s)]
velocity           (nt, 3, ny, nx)             v = p/ρ [m/s], NaN where ``mask``
solid_fraction     (nt, ny, nx)                Σ V_j φ [-]
solid_flux         (nt, 3, ny, nx)             solid volume flux density q = Σ V_j v_j φ [m/s]
mask               (nt, ny, nx) bool           True: no particle within D (undefined)
n_particles        (nt,)                       particles in the snapshot
=================  ==========================  ===========================================

plus ``metadata`` (JSON: grid, D, Eq. 10 numbers, window, sources). NPZ because every consumer is
NumPy, it keeps dtype/shape exactly and compresses; ParaView files come from the phase-average stage.

Eq. 10 is checked before any snapshot is processed (with the config's largest radius) and again
with the largest radius found in the data, through validation.check_cg_grid (one implementation).

Standalone::

    python -m workflow_scripts.bridge.coarse_grain --scene ci --dem results/ci/dem \
        --steady results/ci/bridge/steady_state.json --out results/ci/bridge/cg_snapshots.npz
"""
# No `from __future__` import here: Snakemake's script: directive prepends its preamble to this file.
import argparse
import json
import sys
import time as _time
from pathlib import Path
from typing import Mapping

import numpy as np
from scipy.spatial import cKDTree

from workflow_scripts.bridge.cg import (
    WALL_CORRECTIONS,
    PlaneGrid,
    cg_width,
    coarse_grain,
    kernel_weight_matrix,
    with_mirror_images,
)
from workflow_scripts.bridge.run_record import run_info
from workflow_scripts.common.atomic import write_npz_atomic
from workflow_scripts.common.entry import run_stage
from workflow_scripts.common.validation import ConfigError, check_cg_grid
from workflow_scripts.dem.dump import iter_snapshots, snapshot_steps

COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "radius", "mass")


class Eq10Error(ConfigError):
    """The CG grid and width violate Eq. 10 (for the config or for the simulated particles)."""


def require_eq10(cfg: Mapping, r_max: float | None = None, where: str = "config") -> None:
    problems = check_cg_grid(cfg, r_max=r_max)
    if problems:
        err = Eq10Error(problems)
        err.args = (f"Eq. 10 check failed ({where}):\n{err}",)
        raise err


def snapshot_interval(available: np.ndarray, info) -> float:
    """Spacing [s] of the slab stream: the output interval Δt, or a whole multiple of it when the
    stream was thinned (e.g. a test fixture keeping every 3rd snapshot). Refuses anything else."""
    if available.size < 2:
        return info.output_interval
    spacing = float(np.median(np.diff(available))) * info.timestep
    ratio = spacing / info.output_interval
    if abs(ratio - round(ratio)) > 1e-6 * max(ratio, 1.0) or round(ratio) < 1:
        raise ValueError(f"slab snapshots are {spacing:.6g} s apart, not a whole multiple of the output "
                         f"interval {info.output_interval} s")
    return round(ratio) * info.output_interval


def window_steps(available: np.ndarray, info, t_start: float, t_end: float,
                 interval: float | None = None) -> np.ndarray:
    """Steps of the contiguous snapshots that bracket the recording window [t_start, t_end).

    Every snapshot with t_start − Δt < t < t_end + Δt is taken (Δt = ``interval``, default the
    output interval; the bracketing ones serve linear interpolation in time when T_S/Δt is not an
    integer). A gap in the sequence, or a window the stream does not reach, is refused with the
    missing times.
    """
    dt = info.output_interval if interval is None else interval
    eps = 1e-6 * dt
    times = info.time_of(available)
    sel = (times > t_start - dt + eps) & (times < t_end + dt - eps)
    steps, t = available[sel], times[sel]
    span = (f"the slab stream covers {times.min():.6g} … {times.max():.6g} s" if times.size
            else "the slab stream is empty")
    if steps.size == 0 or t[0] > t_start + eps or t[-1] < t_end - dt - eps:
        raise FileNotFoundError(f"slab snapshots missing: the recording window [{t_start:.6g}, {t_end:.6g}) s "
                                f"is not covered; {span}")
    gaps = np.flatnonzero(np.diff(t) > dt * (1 + 1e-6))
    if gaps.size:
        first = t[gaps[0]] + dt
        n_missing = int(np.sum(np.rint(np.diff(t)[gaps] / dt) - 1))
        raise FileNotFoundError(f"slab snapshots missing in the recording window [{t_start:.6g}, {t_end:.6g}) s: "
                                f"{n_missing} missing, first at t = {first:.6g} s (step {info.step_of(first)}); {span}")
    return steps


def coarse_grain_stream(cfg: Mapping, slab, run_json, steady_json) -> tuple[dict, dict]:
    """CG arrays and metadata for the recording window given by ``steady_json``."""
    require_eq10(cfg)
    info = run_info(run_json, cfg)
    steady = json.loads(Path(steady_json).read_text()) if not isinstance(steady_json, Mapping) else steady_json
    t_start, t_end = float(steady["t_record_start"]), float(steady["t_record_end"])
    available = snapshot_steps(slab)
    interval = snapshot_interval(available, info)
    steps = window_steps(available, info, t_start, t_end, interval)
    grid = PlaneGrid.from_config(cfg)
    width = cg_width(cfg)
    if info.slab_z_range is not None:
        lo, hi = info.slab_z_range
        if lo > grid.z - width * (1 - 1e-9) or hi < grid.z + width * (1 - 1e-9):
            raise ValueError(f"{run_json}: the DEM wrote slab particles for z in [{lo:.6g}, {hi:.6g}] m, but "
                             f"coarse graining at z1 = {grid.z} m with D = {width:.4g} m needs every particle "
                             f"within [{grid.z - width:.6g}, {grid.z + width:.6g}] m: the DEM ran with another "
                             "D or z1 (rerun it with this config)")
    wall = cfg["coarse_graining"]["wall_correction"]
    if wall not in WALL_CORRECTIONS:
        raise ValueError(f"coarse_graining.wall_correction = {wall!r}: must be one of {WALL_CORRECTIONS}")
    half = 0.5 * float(cfg["geometry"]["chamber"]["side"])
    n_images = 0
    nodes = grid.nodes()
    node_tree = cKDTree(nodes)
    nt, (ny, nx) = len(steps), grid.shape
    density = np.empty((nt, ny, nx))
    momentum = np.empty((nt, 3, ny, nx))
    velocity = np.empty((nt, 3, ny, nx))
    solid = np.empty((nt, ny, nx))
    solid_flux = np.empty((nt, 3, ny, nx))
    mask = np.empty((nt, ny, nx), bool)
    n_particles = np.empty(nt, np.int64)
    r_max_seen = 0.0
    t0 = _time.perf_counter()
    order = {int(s): i for i, s in enumerate(steps)}
    done = np.zeros(nt, bool)
    for snap in iter_snapshots(slab, COLUMNS, steps=steps):
        i = order[snap.step]
        radius = snap["radius"]
        if radius.size:
            r_max_seen = max(r_max_seen, float(radius.max()))
        pos, vel, mass = snap.positions(), snap.velocities(), snap["mass"]
        if wall == "mirror":
            n0 = len(mass)
            pos, vel, mass, radius = with_mirror_images(pos, vel, mass, radius, half, half, width)
            n_images += len(mass) - n0
        weights = kernel_weight_matrix(nodes, pos, width, node_tree)
        f = coarse_grain(weights, mass, vel, radius)
        density[i] = f.density.reshape(ny, nx)
        momentum[i] = f.momentum.T.reshape(3, ny, nx)
        velocity[i] = f.velocity.T.reshape(3, ny, nx)
        solid[i] = f.solid_fraction.reshape(ny, nx)
        solid_flux[i] = f.solid_flux.T.reshape(3, ny, nx)
        mask[i] = f.mask.reshape(ny, nx)
        n_particles[i] = snap.n_atoms
        done[i] = True
    if not done.all():
        raise FileNotFoundError(f"{slab}: snapshots for steps {steps[~done][:5].tolist()} … not found")
    require_eq10(cfg, r_max=r_max_seen, where=f"largest particle radius in the slab data, {r_max_seen:.4g} m")
    # NaN never leaves unmasked: every NaN velocity is masked and every masked node is NaN.
    nan_v = np.isnan(velocity).any(axis=1)
    if not np.array_equal(nan_v, mask):
        raise RuntimeError("internal error: the velocity NaN pattern differs from the mask")
    print(f"coarse-grained {nt} snapshots ({int(n_particles.sum())} particle samples) in "
          f"{_time.perf_counter() - t0:.2f} s")
    meta = {
        "grid": grid.metadata(), "cg_width": width, "kernel": "Lucy 3-D (Eq. 7)",
        "wall_correction": wall, "mirror_images_per_snapshot": n_images / max(nt, 1),
        "eq10": {"max_spacing": max(grid.dx, grid.dy), "D": width,
                 "upper": 0.5 * float(cfg["geometry"]["chamber"]["side"]) - 0.5 * grid.side - r_max_seen,
                 "r_max_data": r_max_seen,
                 "upper_applies": grid.layout == "eq10"},   # the section grid reaches the walls by design
        "t_record_start": t_start, "t_record_end": t_end, "period": info.screw_period,
        "rotation_sign": info.rotation_sign, "screw_omega": info.screw_omega,
        "screw_angle_at_phase_zero": info.screw_angle(t_start),   # rad, DEM convention; None if unknown
        "output_interval": info.output_interval, "snapshot_interval": interval,
        "turns": int(cfg["coarse_graining"]["turns"]),
        "n_snapshots": nt, "masked_fraction": float(mask.mean()),
        "source": {"slab": str(slab), "run_json": str(run_json)},
    }
    arrays = dict(time=info.time_of(steps), step=steps, x=grid.x, y=grid.y, density=density,
                  momentum=momentum, velocity=velocity, solid_fraction=solid, mask=mask,
                  solid_flux=solid_flux,
                  n_particles=n_particles)
    return arrays, meta


def run(cfg: Mapping, slab, run_json, steady_json, out_npz) -> dict:
    arrays, meta = coarse_grain_stream(cfg, slab, run_json, steady_json)
    write_npz_atomic(out_npz, meta, **arrays)
    return meta


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.validation import load_validated_or_exit

    ap = argparse.ArgumentParser(description="Coarse-grain the slab snapshots on the z1 plane (Eqs. 6-8).")
    ap.add_argument("--scene", action="append", default=[], help="scene name or overlay YAML (repeatable)")
    ap.add_argument("--dem", required=True, help="DEM output directory (slab/, run.json)")
    ap.add_argument("--steady", required=True, help="steady_state.json from the steady-state stage")
    ap.add_argument("--out", required=True, help="output .npz")
    args = ap.parse_args(argv)
    cfg = load_validated_or_exit(*args.scene)
    dem = Path(args.dem)
    try:
        meta = run(cfg, dem / "slab", dem / "run.json", args.steady, args.out)
    except (ConfigError, FileNotFoundError, ValueError) as exc:
        print(f"coarse graining: {exc}", file=sys.stderr)
        return 2
    print(f"{100 * meta['masked_fraction']:.1f} % of node samples masked -> {args.out}")
    return 0


def from_snakemake(smk) -> None:
    run(smk.config, smk.input.slab, smk.input.run_json, smk.input.steady, smk.output.cg)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
