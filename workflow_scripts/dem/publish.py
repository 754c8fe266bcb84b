"""DEM outputs for the downstream stages, from the LIGGGHTS work directory (contract in rules/dem.smk).

Throughput (docs/method.md §3, Mazor Eq. 9 input): for station z_s the net particle volume crossing the
plane towards +z during (t - Δt, t] is

    V(z_s; t) = [M_down(z_s, t) - M_down(z_s, t - Δt) + M_removed(t) - M_removed(t - Δt)] / rho

with M_down the particle mass at z > z_s and M_removed the mass deleted at the outlet plane
(downstream of every station). Nothing is inserted downstream of z0 (the hopper ends upstream,
checked in dem_input), so this is an exact balance, not an estimate; ``count`` is the same balance
in particle numbers. ``mean_vz`` is the number mean of v_z over particles with |z - z_s| <= r_P at
the end of the interval (NaN when there is none).

Pure functions over arrays (:func:`throughput_table`, :func:`counts_table`) and the publishing
step (:func:`publish`) that writes every file atomically.
"""
import os
import shutil
import time
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from workflow_scripts.common.atomic import write_csv_atomic, write_json_atomic
from workflow_scripts.dem import inputs as DI
from workflow_scripts.dem.records import RECORD_COLUMNS, merged_records


def initial_downstream(positions: np.ndarray, radii: np.ndarray, density: float,
                       stations: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """(mass, number) of the pre-filled particles downstream of each station at t = 0."""
    mass = density * 4.0 / 3.0 * np.pi * radii ** 3
    z = positions[:, 2] if len(positions) else np.zeros(0)
    zs = np.array([stations[k] for k in DI.STATIONS])
    down = z[None, :] > zs[:, None]
    return (down * mass[None, :]).sum(axis=1), down.sum(axis=1).astype(float)


def throughput_table(records: np.ndarray, density: float, stations: Mapping[str, float],
                     initial_mass: np.ndarray, initial_number: np.ndarray) -> pd.DataFrame:
    """Long table time, station, z, volume (m^3), count, mean_vz (m/s) from the record rows."""
    rec = pd.DataFrame(records, columns=RECORD_COLUMNS)
    out = []
    for k, name in enumerate(DI.STATIONS):
        mdown = np.concatenate([[initial_mass[k]], rec[f"mdown{k}"].to_numpy()])
        ndown = np.concatenate([[initial_number[k]], rec[f"ndown{k}"].to_numpy()])
        mrem = np.concatenate([[0.0], rec["removed_mass"].to_numpy()])
        nrem = np.concatenate([[0.0], rec["removed"].to_numpy()])
        volume = (np.diff(mdown) + np.diff(mrem)) / density
        count = np.diff(ndown) + np.diff(nrem)
        nslab = rec[f"nslab{k}"].to_numpy()
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_vz = np.where(nslab > 0, rec[f"svz{k}"].to_numpy() / np.where(nslab > 0, nslab, 1), np.nan)
        out.append(pd.DataFrame({"time": rec["time"].to_numpy(), "station": name, "z": stations[name],
                                 "volume": volume, "count": np.rint(count).astype(int), "mean_vz": mean_vz}))
    return pd.concat(out, ignore_index=True).sort_values(["time", "z"], kind="stable").reset_index(drop=True)


def counts_table(records: np.ndarray, prefill_count: int, r_min: float) -> pd.DataFrame:
    """time, inserted, in_domain, removed, lost, max_overlap_ratio (max overlap / r_min)."""
    rec = pd.DataFrame(records, columns=RECORD_COLUMNS)
    inserted = prefill_count + rec["inserted"].to_numpy()
    in_domain = rec["in_domain"].to_numpy()     # upstream of the outlet plane
    removed = rec["removed"].to_numpy()
    return pd.DataFrame({
        "time": rec["time"].to_numpy(),
        "inserted": np.rint(inserted).astype(int),
        "in_domain": np.rint(in_domain).astype(int),
        "removed": np.rint(removed).astype(int),
        "lost": np.rint(inserted - in_domain - removed).astype(int),
        # reduce max over no contacts gives a huge negative number: no overlap
        "max_overlap_ratio": np.clip(rec["max_delta"].to_numpy(), 0.0, None) / r_min,
    })


def _publish_dir(src: Path, dst: Path) -> None:
    """Replace ``dst`` by a copy of ``src`` (hard links where possible), atomically by rename."""
    tmp = dst.with_name(dst.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    for f in sorted(src.iterdir()):
        try:
            os.link(f, tmp / f.name)
        except OSError:
            shutil.copy2(f, tmp / f.name)
    if dst.exists():
        shutil.rmtree(dst)
    os.replace(tmp, dst)


def publish(cfg: Mapping, p: Mapping, work: Path, out: Path, wall_time: float, processes: int,
            version: str) -> dict:
    """Write slab/, profile/, throughput.csv, counts.csv and run.json into ``out``."""
    work, out = Path(work), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records = merged_records(work)
    records[:, 1] = records[:, 0] * p["dt"]       # time = step * dt (LIGGGHTS' `time` restarts at 0 on read_restart)
    steps = records[:, 0].astype(int)
    expected = np.arange(p["output_every"], int(steps.max()) + 1, p["output_every"]) if len(steps) else steps
    if len(steps) != len(expected) or np.any(steps != expected):
        raise RuntimeError(f"dem records in {work} are not one row per output interval "
                           f"({len(steps)} rows, expected {len(expected)})")
    if not np.all(np.isfinite(records)):
        raise RuntimeError(f"dem records in {work} contain NaN or inf")
    if p["prefill"]:
        pos, radii = DI.prefill_particles(cfg, p)
    else:
        pos, radii = np.zeros((0, 3)), np.zeros(0)
    m0, n0 = initial_downstream(pos, radii, p["density"], p["stations"])
    write_csv_atomic(throughput_table(records, p["density"], p["stations"], m0, n0), out / "throughput.csv")
    counts = counts_table(records, p["prefill_count"], p["r_min"])
    write_csv_atomic(counts, out / "counts.csv")
    _publish_dir(work / "slab", out / "slab")
    _publish_dir(work / "profile", out / "profile")
    dt = p["dt"]
    info = {
        "timestep": dt,
        "output_interval": p["output_interval"],
        "output_every_steps": p["output_every"],
        "profile_every_steps": p["profile_every"],
        "screw_period": p["screw_period"],
        "phase_start_times": {"loading": 0.0, "transient": p["step_loading_end"] * dt,
                              "recording": p["step_transient_end"] * dt},
        "end_time": p["step_end"] * dt,
        "seeds": {"master": int(cfg["seed"]), **p["seeds"]},
        "particle_radius_range": [p["r_min"], p["r_max"]],
        "particle_radius_classes": p["radii"],
        "particle_density": p["density"],
        "knobs": dict(cfg["dem"]["knobs"]),
        "youngs_modulus": {"particle": p["e_particle"], "wall": p["e_wall"]},
        "rayleigh_timestep": p["rayleigh_timestep"],
        "dt_over_rayleigh": p["rayleigh_fraction_used"],
        "gap": p["gap"],
        "stations": p["stations"],
        "slab_z_range": p["slab"],
        "profile_z_range": p["profile"],
        "cg_width": p["cg_width"],
        "mean_vz_halfwidth": p["station_halfwidth"],
        "omega": {"screw": p["omega_screw"], "screw_loading": p["omega_screw_loading"],
                  "rolls": p["omega_roll"]},
        "screw_phase_convention": "screw angle = omega_screw * (t - t_transient) + "
                                  "omega_screw_loading * t_transient; 0 = flight tip end on +x",
        "prefill_count": p["prefill_count"],
        "prefill_solid_fraction": p.get("prefill_solid_fraction"),
        "final_counts": {k: (int(v) if k != "max_overlap_ratio" and k != "time" else float(v))
                         for k, v in counts.iloc[-1].items()} if len(counts) else {},
        "max_overlap_ratio": float(counts["max_overlap_ratio"].max()) if len(counts) else 0.0,
        "liggghts_version": version,
        "mpi_processes": processes,
        "wall_time": wall_time,
        "written": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "formats": {
            "slab": "slab/slab.<step>.dump: LIGGGHTS dump custom, columns id type x y z vx vy vz radius mass "
                    "(SI), |z - z1| <= D + r_max, every output interval from the transient phase on; time = step * timestep",
            "profile": "profile/profile.<step>.dump: same columns, z0 - D - r_max <= z <= z2 + D + r_max, "
                       "every profile_every_steps",
        },
    }
    write_json_atomic(out / "run.json", info, indent=1, sort_keys=True)
    return info
