"""Stage: mean velocity versus z (paper Fig. 9) and plane-mean velocity versus time (Fig. 10).

Input ``dem/profile/`` (dump custom, particles in z0 − D − r_max ≤ z ≤ z2 + D + r_max, every
dem.profile_every output intervals), ``dem/run.json`` and ``bridge/steady_state.json``; only the
snapshots of the recording window are used.

* Fig. 9: mass-weighted means of (v_r, v_θ, v_z) (Eq. 12 about the screw axis) of the particles in
  axial bins of width coarse_graining.profile_bin_over_width × D, pooled over all window snapshots
  -> ``bridge/profile_mean_velocity.csv`` (z_lo, z_hi, z, v_r, v_theta, v_z [m/s], samples) and
  ``bridge/fig9_mean_velocity_z.png``.
* Fig. 10: per snapshot, mass-weighted mean (v_x, v_y, v_z) of the particles within D of the planes
  z0, z1, z2 -> ``bridge/profile_plane_velocity.csv`` (time, station, z, vx, vy, vz, n) and
  ``bridge/fig10_vx_time.png``.

DECISION (the paper does not say how it sampled Figs. 9-10): bins of one D (Fig. 9) and slabs of
±D (Fig. 10), the CG resolution, mass-weighted so they agree with the CG velocity definition (Eq. 8).
"""
# No `from __future__` import here: Snakemake's script: directive prepends its preamble to this file.
import argparse
import json
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from workflow_scripts.bridge.cg import cg_width
from workflow_scripts.bridge.run_record import run_info
from workflow_scripts.bridge.screw_average import (
    binned_mass_sums,
    cylindrical_components,
    mass_mean,
)
from workflow_scripts.common.atomic import savefig_atomic, write_csv_atomic
from workflow_scripts.common.entry import run_stage
from workflow_scripts.dem.dump import iter_snapshots, snapshot_steps

COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "mass")
PLANES = ("z0", "z1", "z2")


def profiles(cfg: Mapping, profile_dir, run_json, steady: Mapping) -> tuple[pd.DataFrame, pd.DataFrame]:
    info = run_info(run_json, cfg)
    width = cg_width(cfg)
    st = cfg["geometry"]["stations"]
    t_start, t_end = float(steady["t_record_start"]), float(steady["t_record_end"])
    steps = snapshot_steps(profile_dir)
    times = info.time_of(steps)
    eps = 1e-6 * info.output_interval
    steps = steps[(times >= t_start - eps) & (times < t_end - eps)]
    if steps.size < 2:
        raise FileNotFoundError(f"{profile_dir}: {steps.size} profile snapshots in the recording window "
                                f"[{t_start:.6g}, {t_end:.6g}) s; need at least 2 (dem.profile_every too large?)")
    bin_width = float(cfg["coarse_graining"].get("profile_bin_over_width", 1.0)) * width
    z_lo, z_hi = float(st["z0"]) - width, float(st["z2"]) + width
    edges = np.arange(z_lo, z_hi + 0.5 * bin_width, bin_width)
    plane_z = np.array([float(st[p]) for p in PLANES])
    msum = np.zeros(len(edges) - 1)
    mv = np.zeros((len(edges) - 1, 3))
    count = np.zeros(len(edges) - 1, np.int64)
    rows = []
    for snap in iter_snapshots(profile_dir, COLUMNS, steps=steps):
        x, y, z = snap["x"], snap["y"], snap["z"]
        v_r, v_t = cylindrical_components(snap["vx"], snap["vy"], x, y, info.rotation_sign)
        ok = np.isfinite(v_r)   # a particle exactly on the axis has no cylindrical components
        a, b, c = binned_mass_sums(z[ok], snap["mass"][ok], np.column_stack([v_r, v_t, snap["vz"]])[ok], edges)
        msum += a
        mv += b
        count += c
        t = float(info.time_of(snap.step))
        for k, name in enumerate(PLANES):
            sel = np.abs(z - plane_z[k]) <= width
            pm, pv, pc = binned_mass_sums(np.zeros(int(sel.sum())), snap["mass"][sel],
                                          snap.velocities()[sel], np.array([-1.0, 1.0]))
            mean = mass_mean(pm, pv)[0]
            rows.append((t, name, plane_z[k], *mean, int(pc[0])))
    mean = mass_mean(msum, mv)
    fig9 = pd.DataFrame({"z_lo": edges[:-1], "z_hi": edges[1:], "z": 0.5 * (edges[:-1] + edges[1:]),
                         "v_r": mean[:, 0], "v_theta": mean[:, 1], "v_z": mean[:, 2], "samples": count})
    fig10 = pd.DataFrame(rows, columns=["time", "station", "z", "vx", "vy", "vz", "n"]).sort_values(
        ["station", "time"], kind="stable")
    return fig9, fig10


def plot(fig9: pd.DataFrame, fig10: pd.DataFrame, cfg: Mapping, path9, path10) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    st = cfg["geometry"]["stations"]
    colours = {"z0": "tab:blue", "z1": "tab:red", "z2": "gold"}
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    for col, lab, ls in (("v_r", r"$\langle v_r \rangle$", "-"), ("v_theta", r"$\langle v_\theta \rangle$", "--"),
                         ("v_z", r"$\langle v_z \rangle$", "-.")):
        ax.plot(100 * fig9["z"], 100 * fig9[col], ls, lw=1.5, label=lab, color="k" if col == "v_z" else None)
    for p in PLANES:
        ax.axvline(100 * float(st[p]), color=colours[p], lw=2, alpha=0.6, label=p)
    ax.axhline(0, color="grey", lw=0.5)
    ax.set_xlabel("z [cm]")
    ax.set_ylabel("mean velocity [cm/s]")
    ax.set_title("Mean cylindrical velocity components versus z (recording window)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    savefig_atomic(fig, path9)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=120)
    for p in PLANES:
        d = fig10[fig10["station"] == p]
        ax.plot(d["time"], 100 * d["vx"], "o-", ms=2.5, lw=1, color=colours[p], label=f"{p}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"mean $v_x$ [cm/s]")
    ax.set_title("Plane-mean $v_x$ at z0, z1, z2 versus time")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    savefig_atomic(fig, path10)
    plt.close(fig)


def run(cfg: Mapping, profile_dir, run_json, steady_json, out9_csv, out10_csv, png9, png10) -> None:
    steady = json.loads(Path(steady_json).read_text())
    fig9, fig10 = profiles(cfg, profile_dir, run_json, steady)
    write_csv_atomic(fig9, out9_csv, float_format="%.12g")
    write_csv_atomic(fig10, out10_csv, float_format="%.12g")
    plot(fig9, fig10, cfg, png9, png10)


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.validation import load_validated_or_exit

    ap = argparse.ArgumentParser(description="Mean velocity profiles for paper Figs. 9-10.")
    ap.add_argument("--scene", action="append", default=[], help="scene name or overlay YAML (repeatable)")
    ap.add_argument("--dem", required=True, help="DEM output directory (profile/, run.json)")
    ap.add_argument("--steady", required=True, help="steady_state.json")
    ap.add_argument("--out", required=True, help="output directory")
    args = ap.parse_args(argv)
    cfg = load_validated_or_exit(*args.scene)
    dem, out = Path(args.dem), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    run(cfg, dem / "profile", dem / "run.json", args.steady, out / "profile_mean_velocity.csv",
        out / "profile_plane_velocity.csv", out / "fig9_mean_velocity_z.png", out / "fig10_vx_time.png")
    print(f"wrote Fig. 9/10 data and plots to {out}")
    return 0


def from_snakemake(smk) -> None:
    run(smk.config, smk.input.profile, smk.input.run_json, smk.input.steady, smk.output.mean_z,
        smk.output.planes, smk.output.fig9, smk.output.fig10)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
