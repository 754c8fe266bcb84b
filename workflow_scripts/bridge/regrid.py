"""Stage: Keys bicubic regrid of the phase-averaged inlet field onto the FEM inlet nodes (Eqs. 13-14).

What is regridded is ``regrid.coupling`` (docs/inlet_coupling.md):

* ``flux`` (default): v_FEM = ⟨q_z⟩/ρ_in with ⟨q_z⟩ = ⟨Σ_j V_j v_z,j φ⟩ the phase-averaged solid volume
  flux density, so ρ_in ∫ v_FEM dA = ∫ ⟨q_z⟩ dA: the FEM takes in the solid volume the DEM delivers.
  Defined everywhere (0 where no particle is within D), so nothing is masked or filled.
* ``velocity``: the paper's v_FEM = ⟨v_z⟩ = ⟨p_z⟩/⟨ρ⟩ (mass-weighted CG velocity) at ρ_in, which feeds
  ρ_in/⟨ν⟩ times the DEM flux at every point (overfeeds a loose fringe).

Input ``bridge/cg_phase_average.npz`` (and ``bridge/steady_state.json`` for the DEM throughput).
The FEM inlet node set is :func:`workflow_scripts.feed.inlet_field.fem_inlet_nodes` (the one definition the
FEM mesh also uses); the file is written by :func:`workflow_scripts.feed.inlet_field.write_inlet_velocity`:
``bridge/inlet_velocity_dem.txt`` + ``bridge/inlet_velocity_dem.json``. The sidecar records the
outside/masked policy (see :mod:`workflow_scripts.bridge.keys`), the phase sampling, and the DEM inlet
solid fraction next to the FEM inlet relative density (docs/method.md §6), plus the solid volume flow the
DEM measured at z1 against the one the FEM inlet will impose (ρ_in ∫ v_z dA), so a mismatch is
visible. Plot: ``bridge/fig13_inlet_regrid.png`` (CG field and FEM inlet field at t* = 0).

Standalone::

    python -m workflow_scripts.bridge.regrid --scene ci --average results/ci/bridge/cg_phase_average.npz \
        --steady results/ci/bridge/steady_state.json --out results/ci/bridge/inlet_velocity_dem.txt
"""
# No `from __future__` import here: Snakemake's script: directive prepends its preamble to this file.
import argparse
import json
from pathlib import Path
from typing import Mapping

import numpy as np

from workflow_scripts.bridge.keys import regrid, regrid_metadata
from workflow_scripts.common.atomic import read_npz, savefig_atomic
from workflow_scripts.common.entry import run_stage
from workflow_scripts.feed.inlet_field import (
    fem_inlet_nodes,
    inlet_face_weights,
    inlet_flow_rate,
    plane_strain_inlet_velocity,
    write_inlet_velocity,
)


def source_mask(avg: dict, min_solid_fraction: float) -> np.ndarray:
    """CG nodes the regrid treats as undefined (n_phases, ny, nx): the CG mask (no particle within D)
    and, if ``min_solid_fraction`` > 0, nodes whose CG solid fraction is below it.

    Why the threshold (``regrid.min_solid_fraction``): at a free surface the CG velocity ⟨p_z⟩/⟨ρ⟩
    is the mean of a few loose, fast particles. It carries little solid flux in the DEM, but the FEM
    imposes it on bulk powder at the inlet relative density, so a loose fringe becomes a jet. Masked
    nodes then follow ``regrid.outside_policy`` like the empty ones.
    """
    mask = np.asarray(avg["mask"], bool)
    if min_solid_fraction > 0.0:
        mask = mask | (np.asarray(avg["solid_fraction"], float) < min_solid_fraction)
    return mask


COUPLINGS = ("flux", "velocity")
COUPLING_TEXT = {
    "flux": "v_FEM = <q_z>/rho_in, <q_z> = phase mean of sum_j V_j v_z,j phi (solid volume flux density); "
            "rho_in * integral of v_FEM dA = integral of <q_z> dA",
    "velocity": "v_FEM = <v_z> = <p_z>/<rho> (mass-weighted CG velocity, Mazor Eq. 8/11) at rho_in",
}


def solid_flux_z(avg: dict, cfg: Mapping) -> tuple[np.ndarray, str]:
    """Phase-averaged axial solid volume flux density ⟨q_z⟩ (n_phases, ny, nx) [m/s] and where it came
    from: the CG's own ``solid_flux`` or, for an average written before it existed, ⟨p_z⟩/ρ_s (the same
    number for one particle density ρ_s = dem.particle.density)."""
    if "solid_flux" in avg:
        return np.asarray(avg["solid_flux"][:, 2], float), "solid_flux"
    return np.asarray(avg["momentum"][:, 2], float) / float(cfg["dem"]["particle"]["density"]), "momentum/rho_s"


def coupling_source(cfg: Mapping, avg: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    """The CG field the regrid interpolates, (n_phases, ny, nx) [m/s], its undefined mask and notes."""
    coupling = cfg["regrid"]["coupling"]
    if coupling == "velocity":
        return (avg["velocity"][:, 2], source_mask(avg, float(cfg["regrid"]["min_solid_fraction"])),
                {})
    if coupling != "flux":
        raise ValueError(f"regrid.coupling = {coupling!r}: must be one of {COUPLINGS}")
    q, origin = solid_flux_z(avg, cfg)
    rho_in = float(cfg["fem"]["inlet_relative_density"])
    return q / rho_in, np.zeros(q.shape, bool), {"flux_source": origin}


TRANSFERS = ("conservative", "point")


def cg_flow_per_phase(values: np.ndarray, meta: Mapping) -> np.ndarray:
    """Σ_i A_i f_i per phase over the CG cells (midpoint rule, A_i = dx dy) of ``values``
    (n_phases, ny, nx): with the section grid the integral over the whole chamber section."""
    g = meta["grid"]
    return np.asarray(values, float).sum(axis=(-2, -1)) * float(g["dx"]) * float(g["dy"])


def conservative_scale(v_nodes: np.ndarray, target: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per-phase factors s_p with Σ_k a_k s_p v_pk = target_p (the scaled-consistent transfer).

    ``v_nodes`` (n_phases, n_nodes) point-interpolated values, ``target`` (n_phases,) the source
    integral, ``weights`` (n_nodes,) the face weights a_k. A phase whose interpolated integral is not
    positive while its target is cannot be scaled and is refused; both zero gives s = 1.
    """
    have = np.asarray(v_nodes, float) @ np.asarray(weights, float)
    target = np.asarray(target, float)
    bad = ~(have > 0) & (target != 0)
    if bad.any():
        p = int(np.flatnonzero(bad)[0])
        raise ValueError(f"conservative transfer: phase {p} has source flow {target[p]:.4g} but the "
                         f"interpolated field integrates to {have[p]:.4g} (no positive scale exists); "
                         "use regrid.transfer = point")
    return np.where(have > 0, target / np.where(have > 0, have, 1.0), 1.0)


def hat_weights(nodes: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(n_nodes, n_points) weights of the 1-D linear hat functions of the sorted, uniform ``nodes``
    at ``points`` inside [nodes[0], nodes[-1]]: each column sums to 1."""
    h = float(nodes[1] - nodes[0])
    cell = np.clip(np.floor((points - nodes[0]) / h).astype(int), 0, len(nodes) - 2)
    frac = (points - nodes[cell]) / h
    w = np.zeros((len(nodes), len(points)))
    cols = np.arange(len(points))
    w[cell, cols] = 1.0 - frac
    w[cell + 1, cols] += frac
    return w


def projected_field(values: np.ndarray, mask: np.ndarray, x: np.ndarray, y: np.ndarray, node_x: np.ndarray,
                    node_y: np.ndarray, policy: str, refine: int = 4) -> tuple[np.ndarray, dict]:
    """The CG field (n_phases, ny, nx) as hat-function averages on the FEM inlet's tensor grid of
    nodes (node_x, node_y), x fastest: v_k = ∫ N_k f dA / ∫ N_k dA, with f the Keys interpolant
    (Eqs. 13-14) and N_k the bilinear hat of node k (a lumped L² projection).

    The integrals take the midpoint rule on a sub-grid ``refine`` times finer than the finer of the
    two grids, so a coarse FEM inlet gets the field's local mean instead of point samples of a noisy
    field (which on a 5 x 7 inlet of a one-turn DEM average can integrate to the wrong sign), and a
    fine one its point values. A uniform field stays uniform.
    """
    mx = refine * max(len(node_x) - 1, len(x))
    my = refine * max(len(node_y) - 1, len(y))
    sx = node_x[0] + (np.arange(mx) + 0.5) * (node_x[-1] - node_x[0]) / mx
    sy = node_y[0] + (np.arange(my) + 0.5) * (node_y[-1] - node_y[0]) / my
    points = np.column_stack([np.tile(sx, my), np.repeat(sy, mx)])
    f, info = regrid(values, mask, x, y, points, policy)
    wx, wy = hat_weights(node_x, sx), hat_weights(node_y, sy)
    num = np.einsum("jb,pba,ia->pji", wy, f.reshape(len(f), my, mx), wx)
    out = num / np.outer(wy.sum(axis=1), wx.sum(axis=1))
    info = dict(info, projection_subgrid=[int(mx), int(my)])
    return out.reshape(len(f), -1), info


def regrid_inlet(cfg: Mapping, avg: dict, meta: dict, steady: Mapping | None = None):
    """(nodes, phase times, v_z (n_phases, n_nodes), period, metadata) for the inlet file."""
    policy = cfg["regrid"]["outside_policy"]
    coupling = cfg["regrid"]["coupling"]
    dim = int(cfg["fem"]["dimension"])
    nodes = fem_inlet_nodes(cfg)
    vz_cg, mask, notes = coupling_source(cfg, avg)
    # plane strain: regrid onto the 3-D inlet grid, then the flow per roll width across x
    # (inlet.plane_strain_inlet_velocity: the 2-D gap then obeys the 3-D mass balance)
    vz, info = regrid(vz_cg, mask, avg["x"], avg["y"], fem_inlet_nodes(cfg, dimension=3), policy)
    # Conservative transfer (flux coupling; docs/inlet_coupling.md): scale each phase so the face
    # integral the FEM computes, Σ a_k v_k with its own nodal weights, is the CG's Σ A_i q_i / ρ_in.
    transfer = cfg["regrid"]["transfer"] if coupling == "flux" else "point"
    if transfer not in TRANSFERS:
        raise ValueError(f"regrid.transfer = {transfer!r}: must be one of {TRANSFERS}")
    transfer_md = {"transfer": transfer}
    if coupling == "flux":
        target = cg_flow_per_phase(vz_cg, meta)                  # m³/s of bulk at ρ_in per phase
        # the FEM that reads the file: 3-D integrates P1 on its face triangles; plane strain takes the
        # trapezoidal x-integral of this 3-D field (plane_strain_inlet_velocity) and P1 along y,
        # i.e. the tensor trapezoidal rule
        rule = "fem" if dim == 3 else "trapezoid"
        weights = inlet_face_weights(cfg, dimension=3, rule=rule)
        point_flow = vz @ weights
        transfer_md.update(transfer_weights=rule,
                           point_over_cg_flow_range=[float((point_flow / target).min()),
                                                     float((point_flow / target).max())])
        if transfer == "conservative":
            nodes3 = fem_inlet_nodes(cfg, dimension=3)
            nx3 = int(cfg["fem"]["mesh"]["inlet_nx"])
            vz, proj_info = projected_field(vz_cg, mask, avg["x"], avg["y"], nodes3[:nx3, 0], nodes3[::nx3, 1],
                                            policy)
            transfer_md["projection_subgrid"] = proj_info["projection_subgrid"]
            scale = conservative_scale(vz, target, weights)
            vz = vz * scale[:, None]
            transfer_md["scale_range"] = [float(scale.min()), float(scale.max())]
    if dim == 2:
        vz = plane_strain_inlet_velocity(vz, cfg)
    period = float(meta["period"])
    solid = avg["solid_fraction"]
    masked = info.pop("masked_source_nodes")
    md = {"source": "dem", "coupling": coupling, "coupling_text": COUPLING_TEXT[coupling], **notes,
          **regrid_metadata(policy), **info, **transfer_md,
          "masked_source_nodes_max": int(max(masked)),
          "min_solid_fraction": float(cfg["regrid"]["min_solid_fraction"]),
          "sparse_source_nodes_max": int((mask & ~np.asarray(avg["mask"], bool)).sum(axis=(1, 2)).max()),
          "phase_sampling": meta.get("phase_sampling"), "turns": meta.get("turns"),
          "t_record_start": meta.get("t_record_start"), "cg_width": meta.get("cg_width"),
          "screw_angle_at_phase_zero": meta.get("screw_angle_at_phase_zero"),
          "dem_inlet_solid_fraction_mean": float(np.mean(solid)),
          "dem_inlet_solid_fraction_range": [float(np.min(solid)), float(np.max(solid))],
          "fem_inlet_relative_density": float(cfg["fem"]["inlet_relative_density"]),
          "dimension": dim}
    if dim == 2:
        md["plane_strain_inlet"] = ("flow per roll width: v(y) = (1/w_R) * integral of the 3-D regridded v_z "
                                    "over x at z1 (inlet.plane_strain_inlet_velocity)")
    # Solid volume flux through the CG square, ∫ ⟨p_z⟩/ρ_s dA (midpoint rule on the nodes): the DEM's
    # own inflow seen by the CG, to compare with the measured throughput at z1 (mass conservation).
    if "momentum" in avg:
        cell = float(meta["grid"]["dx"]) * float(meta["grid"]["dy"])
        rho_s = float(cfg["dem"]["particle"]["density"])
        md["cg_solid_flux_z1"] = float(avg["momentum"][:, 2].sum(axis=(1, 2)).mean() * cell / rho_s)
    if steady is not None and "z1" in steady.get("stations", {}):
        md["dem_solid_flow_z1"] = float(steady["stations"]["z1"]["V_steady"]) / float(steady["interval"])
    if dim == 3:
        flow = inlet_flow_rate(nodes, vz, cfg)                       # m³/s of bulk per phase
        md["fem_solid_inflow"] = float(cfg["fem"]["inlet_relative_density"]) * float(flow.mean())
        # the tensor trapezoidal rule for comparison (the FEM's own P1 face weights are the record)
        md["fem_solid_inflow_trapezoid"] = float(cfg["fem"]["inlet_relative_density"]) * float(
            inlet_flow_rate(nodes, vz, cfg, rule="trapezoid").mean())
        md["fem_bulk_inflow_range"] = [float(flow.min()), float(flow.max())]
        if "dem_solid_flow_z1" in md:
            md["fem_over_dem_solid_flow"] = md["fem_solid_inflow"] / md["dem_solid_flow_z1"]
    return nodes, avg["phase_time"], vz, period, md


def plot_fig13(avg: dict, nodes: np.ndarray, vz: np.ndarray, cfg: Mapping, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    field, mask, _ = coupling_source(cfg, avg)
    flux = cfg["regrid"]["coupling"] == "flux"
    cg = np.ma.masked_array(field[0] * 100, mask=mask[0] | ~np.isfinite(field[0]))
    both = np.concatenate([cg.compressed(), vz[0] * 100])
    lo, hi = float(both.min()), float(both.max())
    if hi - lo < 1e-6 * max(abs(hi), abs(lo), 1e-12):      # a uniform field: show it as one colour
        lo, hi = lo - 0.01 * abs(lo) - 1e-9, hi + 0.01 * abs(hi) + 1e-9
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), dpi=120, layout="constrained")
    im = axes[0].pcolormesh(avg["x"] * 100, avg["y"] * 100, cg, shading="nearest", vmin=lo, vmax=hi)
    axes[0].set_title("a) CG ⟨q_z⟩/ρ_in, t* = 0 (flux coupling)" if flux else
                      "a) CG ⟨v_z⟩, t* = 0 (masked: blank)" if not float(cfg["regrid"]["min_solid_fraction"])
                      else f"a) CG ⟨v_z⟩, t* = 0 (masked or solid fraction < {cfg['regrid']['min_solid_fraction']:g}: blank)",
                      fontsize=10)
    if int(cfg["fem"]["dimension"]) == 3:
        nx, ny = int(cfg["fem"]["mesh"]["inlet_nx"]), int(cfg["fem"]["mesh"]["inlet_ny"])
        axes[1].pcolormesh(nodes[:nx, 0] * 100, nodes[::nx, 1] * 100, vz[0].reshape(ny, nx) * 100,
                           shading="nearest", vmin=lo, vmax=hi)
        axes[1].set_title(f"b) FEM inlet, {nx} x {ny} nodes ({cfg['regrid']['outside_policy']})", fontsize=10)
    else:
        axes[1].plot(nodes[:, 1] * 100, vz[0] * 100, "o-", ms=3)
        axes[1].set_xlabel("y [cm]")
        axes[1].set_ylabel(r"$v_z$ at t* = 0 [cm/s]")
        axes[1].grid(alpha=0.3)
        axes[1].set_title("b) FEM inlet (plane strain: flow per roll width across x)")
    for ax in axes[: 2 if int(cfg["fem"]["dimension"]) == 3 else 1]:
        ax.set_aspect("equal")
        ax.set_xlabel("x [cm]")
        ax.set_ylabel("y [cm]")
    fig.colorbar(im, ax=axes, label=r"$v_z$ [cm/s]", shrink=0.85)
    savefig_atomic(fig, path)
    plt.close(fig)


def run(cfg: Mapping, average_npz, steady_json, out_txt, fig_png) -> dict:
    avg, meta = read_npz(average_npz)
    steady = json.loads(Path(steady_json).read_text()) if steady_json else None
    nodes, times, vz, period, md = regrid_inlet(cfg, avg, meta, steady)
    write_inlet_velocity(out_txt, nodes, times, vz, period, md)
    plot_fig13(avg, nodes, vz, cfg, fig_png)
    return md


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.config import load_config

    ap = argparse.ArgumentParser(description="Keys bicubic regrid of the CG inlet velocity onto the FEM nodes.")
    ap.add_argument("--scene", action="append", default=[], help="scene name or overlay YAML (repeatable)")
    ap.add_argument("--average", required=True, help="cg_phase_average.npz")
    ap.add_argument("--steady", default=None, help="steady_state.json (for the throughput comparison)")
    ap.add_argument("--out", required=True, help="output inlet_velocity_dem.txt")
    args = ap.parse_args(argv)
    cfg = load_config(*args.scene)
    out = Path(args.out)
    md = run(cfg, args.average, args.steady, out, out.with_name("fig13_inlet_regrid.png"))
    print(f"wrote {out}: {md['n_targets']} nodes, {md['n_outside']} outside the CG square, policy {md['policy']}")
    return 0


def from_snakemake(smk) -> None:
    run(smk.config, smk.input.average, smk.input.steady, smk.output.inlet, smk.output.fig13)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
