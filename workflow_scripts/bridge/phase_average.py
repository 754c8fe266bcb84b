"""Stage: screw-phase averaging of the CG snapshots (Eq. 11), cylindrical components (Eq. 12), Fig. 8.

Input ``bridge/cg_snapshots.npz``. Outputs:

* ``bridge/cg_phase_average.npz``: ``phase_time`` (n_phases,) [s]; ``density`` (n_phases, ny, nx)
  [kg/m³]; ``velocity`` (n_phases, 3, ny, nx) [m/s]; ``momentum`` (n_phases, 3, ny, nx)
  [kg/(m² s)]; ``v_r``, ``v_theta`` (n_phases, ny, nx) [m/s]
  (Eq. 12, NaN at r = 0); ``solid_fraction`` [-]; ``solid_flux`` (n_phases, 3, ny, nx) [m/s]
  (⟨Σ V_j v_j φ⟩, the solid volume flux density, 0 where no particle; present when the CG file has
  it); ``count`` (n_phases, ny, nx) turns that
  contributed; ``mask`` (n_phases, ny, nx) True where no turn defined the node; ``x``, ``y`` [m];
  ``metadata`` (JSON, incl. ``phase_sampling``: "exact" or "linear-in-time").
* ``bridge/vtk/``: one ``phase_NNNN.vtu`` per phase and ``phase_average.pvd`` (ParaView time series,
  time = t*).
* ``bridge/fig8_vz_phases.png``: ⟨v_z⟩ maps at t* = 0, T_S/3, 2T_S/3 (paper Fig. 8).

Standalone::

    python -m workflow_scripts.bridge.phase_average --cg results/ci/bridge/cg_snapshots.npz --out results/ci/bridge
"""
# No `from __future__` import here: Snakemake's script: directive prepends its preamble to this file.
import argparse
from pathlib import Path

import numpy as np

from workflow_scripts.bridge.screw_average import (
    cylindrical_components,
    phase_average,
    phase_sampling,
)
from workflow_scripts.common.atomic import read_npz, savefig_atomic, write_atomic, write_npz_atomic, write_text_atomic
from workflow_scripts.common.entry import run_stage


def average(cg: dict, meta: dict) -> tuple[dict, dict]:
    period, turns = float(meta["period"]), int(meta["turns"])
    interval = float(meta.get("snapshot_interval", meta["output_interval"]))   # Δt of the slab stream
    sampling = phase_sampling(period, interval, turns, float(meta["t_record_start"]), cg["time"])
    velocity = np.where(cg["mask"][:, None], np.nan, cg["velocity"])
    v_mean, count = phase_average(velocity, sampling)                 # (nph, 3, ny, nx)
    count = count[:, 2]
    # ρ and the solid fraction are defined everywhere (0 where no particle is within D)
    rho, _ = phase_average(cg["density"], sampling)
    solid, _ = phase_average(cg["solid_fraction"], sampling)
    momentum, _ = phase_average(cg["momentum"], sampling)             # (nph, 3, ny, nx), kg/(m² s)
    # the solid volume flux is, like ρ and p, an extensive density: averaged as is (0 counts), so its
    # phase mean keeps ∂⟨ν⟩/∂t + ∇·⟨q⟩ = 0 (flux coupling, regrid.coupling)
    flux = phase_average(cg["solid_flux"], sampling)[0] if "solid_flux" in cg else None
    xx, yy = np.meshgrid(cg["x"], cg["y"], indexing="xy")
    sign = int(meta.get("rotation_sign", -1))
    v_r, v_t = cylindrical_components(v_mean[:, 0], v_mean[:, 1], xx, yy, sign)
    mask = count == 0
    out = dict(phase_time=sampling.phase_times, x=cg["x"], y=cg["y"], density=rho, velocity=v_mean,
               momentum=momentum, v_r=v_r, v_theta=v_t, solid_fraction=solid, count=count, mask=mask)
    if flux is not None:
        out["solid_flux"] = flux
    m = {k: meta[k] for k in ("grid", "cg_width", "wall_correction", "period", "output_interval", "snapshot_interval", "turns",
                              "t_record_start", "t_record_end", "screw_omega", "screw_angle_at_phase_zero")
         if k in meta}
    defined = ~mask
    m.update(n_phases=int(len(sampling.phase_times)),
             phase_sampling="linear-in-time" if sampling.interpolated else "exact",
             phase_sampling_note=("T_S/Δt is not an integer: each phase sample is interpolated linearly "
                                  "in time between the two bracketing snapshots" if sampling.interpolated
                                  else "T_S/Δt is an integer: every phase sample is a snapshot"),
             masked_fraction=float(mask.mean()),
             min_turns_at_defined_nodes=int(count[defined].min()) if defined.any() else 0,
             mean_vz=float(np.nanmean(v_mean[:, 2])),
             mean_solid_fraction=float(solid.mean()),
             rotation_sign=sign,
             v_theta_convention=("positive when concurrent with the screw (Eq. 12); screw turns about "
                                 f"{'+' if sign > 0 else '-'}z"
                                 + ("" if meta.get("screw_omega") is not None else
                                    " (not recorded by the DEM: Eq. 12 as printed)")))
    return out, m


def write_vtk(out: dict, z: float, directory: Path) -> Path:
    """Phase-averaged fields as VTU quads per phase plus a PVD time collection (ParaView)."""
    import meshio

    directory.mkdir(parents=True, exist_ok=True)
    x, y = out["x"], out["y"]
    nx, ny = len(x), len(y)
    xx, yy = np.meshgrid(x, y, indexing="xy")
    points = np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, z)])
    j, i = np.meshgrid(np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
    n0 = (j * nx + i).ravel()
    quads = np.column_stack([n0, n0 + 1, n0 + nx + 1, n0 + nx])
    entries = []
    for q, t in enumerate(out["phase_time"]):
        name = f"phase_{q:04d}.vtu"
        data = {"velocity": out["velocity"][q].reshape(3, -1).T, "vz": out["velocity"][q, 2].ravel(),
                "v_r": out["v_r"][q].ravel(), "v_theta": out["v_theta"][q].ravel(),
                "density": out["density"][q].ravel(), "solid_fraction": out["solid_fraction"][q].ravel(),
                "undefined": out["mask"][q].ravel().astype(np.int32), "turns": out["count"][q].ravel()}
        if "solid_flux" in out:
            data["solid_flux_z"] = out["solid_flux"][q, 2].ravel()
        write_atomic(directory / name, lambda tmp: meshio.write(tmp, meshio.Mesh(points, [("quad", quads)],
                                                                               point_data=data), binary=True),
                     directory / (name + ".tmp.vtu"))
        entries.append(f'    <DataSet timestep="{float(t)!r}" part="0" file="{name}"/>')
    pvd = directory / "phase_average.pvd"
    text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
            + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
    return write_text_atomic(pvd, text)


def plot_fig8(out: dict, meta: dict, path) -> None:
    """⟨v_z⟩ at three screw phases t* = 0, T_S/3, 2T_S/3 on a common colour scale (paper Fig. 8)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    period = float(meta["period"])
    t_ph = out["phase_time"]
    picks = [int(np.argmin(np.abs(t_ph - f * period))) for f in (0.0, 1 / 3, 2 / 3)]
    vz = out["velocity"][:, 2] * 100.0            # cm/s
    finite = vz[np.isfinite(vz)]
    vmin, vmax = (np.percentile(finite, [1, 99]) if finite.size else (0, 1))
    x, y = out["x"] * 100, out["y"] * 100
    if vmax - vmin < 1e-6 * max(abs(vmax), abs(vmin), 1e-12):   # uniform field: one colour
        vmin, vmax = vmin - 0.01 * abs(vmin) - 1e-9, vmax + 0.01 * abs(vmax) + 1e-9
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.8), dpi=120, sharey=True, layout="constrained")
    for ax, q, lab in zip(axes, picks, ("0", "T_S/3", "2T_S/3")):
        field = np.ma.masked_invalid(vz[q])
        im = ax.pcolormesh(x, y, field, shading="nearest", vmin=vmin, vmax=vmax, cmap="viridis")
        ax.set_aspect("equal")
        ax.set_title(f"t* = {lab} ({t_ph[q]:.3f} s)")
        ax.set_xlabel("x [cm]")
    axes[0].set_ylabel("y [cm]")
    fig.colorbar(im, ax=axes, label=r"$\langle v_z \rangle$ [cm/s]", shrink=0.9)
    fig.suptitle(f"Phase-averaged axial velocity at z1 over {meta['turns']} turn(s) ({meta['phase_sampling']} "
                 "phase sampling; masked nodes blank)", fontsize=9)
    savefig_atomic(fig, path)
    plt.close(fig)


def run(cg_npz, out_npz, vtk_dir, fig8_png) -> dict:
    cg, meta = read_npz(cg_npz)
    out, m = average(cg, meta)
    write_npz_atomic(out_npz, m, **out)
    write_vtk(out, float(meta["grid"]["z"]), Path(vtk_dir))
    plot_fig8(out, m, fig8_png)
    return m


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Screw-phase averaging of CG snapshots (Mazor Eq. 11).")
    ap.add_argument("--cg", required=True, help="cg_snapshots.npz")
    ap.add_argument("--out", required=True, help="output directory")
    args = ap.parse_args(argv)
    out = Path(args.out)
    m = run(args.cg, out / "cg_phase_average.npz", out / "vtk", out / "fig8_vz_phases.png")
    print(f"{m['n_phases']} phases over {m['turns']} turns ({m['phase_sampling']}); mean v_z "
          f"{100 * m['mean_vz']:.3f} cm/s; {100 * m['masked_fraction']:.1f} % nodes undefined")
    return 0


def from_snakemake(smk) -> None:
    run(smk.input.cg, smk.output.average, smk.output.vtk, smk.output.fig8)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
