"""Inlet coupling measurements on the committed ci DEM fixture (tests/fixtures/dem_ci).

Prints, for the ci scene (3-D FEM inlet of ci-3d unless stated):

1. the CG solid flux through z1, Σ_i A_i q_z,i (snapshot mean, ± standard error) against the DEM's
   plane throughput at z1 over the same window (throughput.csv), for the Eq. 10 grid, the section
   grid and the section grid with mirror particles;
2. FEM inflow / DEM solid flow (period mean) for the velocity and flux couplings, point and
   conservative transfer, with the a-priori balance's trapezoidal rule and with the FEM's own P1
   face weights; phase by phase against the DEM's phase-to-phase scatter;
3. FEM inflow against the FEM inlet resolution;
4. the a-priori balance (fem/balance.py): the gap density each feed asks at the scenes' operating
   points (ci plane strain and ci-3d).

Run: PYTHONPATH=. python bench/bench_inlet_coupling.py   (about 20 s)
"""
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from workflow_scripts.bridge import coarse_grain as cgm  # noqa: E402
from workflow_scripts.bridge import phase_average as pa  # noqa: E402
from workflow_scripts.bridge import regrid as rg  # noqa: E402
from workflow_scripts.bridge import steady_state as ss  # noqa: E402
from workflow_scripts.common.config import deep_merge, load_config  # noqa: E402
from workflow_scripts.common.validation import validate_config  # noqa: E402
from workflow_scripts.feed.inlet_field import inlet_face_weights  # noqa: E402
from workflow_scripts.fem.balance import (  # noqa: E402
    gap_density_required,
    period_mean,
    roll_surface_speed,
)

FIXTURE = ROOT / "tests" / "fixtures" / "dem_ci"
# (Eq. 10's square on the ci chamber must keep D from the walls: side 4.5 cm, as tests/test_cg_fixture.py)
WALLS = {"eq10/none": {"grid": "eq10", "side": 0.045, "wall_correction": "none"},
         "section/none": {"grid": "section", "wall_correction": "none"},
         "section/mirror": {"grid": "section", "wall_correction": "mirror"}}


def config(*over):
    cfg = load_config("ci", str(ROOT / "config/scenes/ci-3d.yaml"))
    for o in over:
        cfg = deep_merge(cfg, o)
    return validate_config(cfg)


def dem_throughput(t0, t1, dt=0.01):
    tp = pd.read_csv(FIXTURE / "throughput.csv")
    z1 = tp[(tp["station"] == "z1") & (tp["time"] > t0 + 1e-9) & (tp["time"] <= t1 + 1e-9)]
    return z1["volume"].to_numpy() / dt                      # m³/s per output interval


def main():
    tmp = Path(tempfile.mkdtemp())
    cfg0 = config()
    steady = ss.run(cfg0, FIXTURE / "throughput.csv", FIXTURE / "run.json", tmp / "s.json", tmp / "s.csv",
                    tmp / "s.png")
    q_int = dem_throughput(steady["t_record_start"], steady["t_record_end"])
    q_dem = q_int.mean()
    print(f"DEM plane throughput at z1, {steady['t_record_start']:.2f}-{steady['t_record_end']:.2f} s "
          f"({len(q_int)} intervals): {q_dem:.4e} m³/s")
    print("\n1. CG solid flux through z1 (snapshot mean ± standard error)")
    print(f"{'grid/wall':16s} {'CG flux m³/s':>13s} {'± s.e.':>9s} {'CG/DEM':>7s} {'images/snap':>11s}")
    cache = {}
    for name, cg in WALLS.items():
        cfg = config({"coarse_graining": cg})
        arrays, meta = cgm.coarse_grain_stream(cfg, FIXTURE / "slab", FIXTURE / "run.json", steady)
        g = meta["grid"]
        fl = arrays["solid_flux"][:, 2].sum(axis=(1, 2)) * g["dx"] * g["dy"]
        se = fl.std(ddof=1) / np.sqrt(len(fl))
        print(f"{name:16s} {fl.mean():13.4e} {se:9.2e} {fl.mean() / q_dem:7.4f} "
              f"{meta['mirror_images_per_snapshot']:11.1f}")
        cache[name] = pa.average(arrays, meta)
    print("\n2. FEM inflow / DEM solid flow at z1, period mean (ci-3d inlet 5 x 7)")
    print(f"{'grid/wall':16s} {'coupling':9s} {'transfer':13s} {'trapezoid':>9s} {'FEM P1':>7s} "
          f"{'phase rms':>9s}")
    rows = {}
    for name in WALLS:
        avg, m = cache[name]
        for coupling, transfer in (("velocity", "point"), ("flux", "point"), ("flux", "conservative")):
            cfg = config({"coarse_graining": WALLS[name], "regrid": {"coupling": coupling, "transfer": transfer}})
            nodes, times, vz, period, md = rg.regrid_inlet(cfg, avg, m, steady)
            rho_in = float(cfg["fem"]["inlet_relative_density"])
            p1 = rho_in * vz @ inlet_face_weights(cfg, rule="fem")
            ratio_phase = p1 / q_dem
            rows[(name, coupling, transfer)] = (times, vz, period, p1)
            print(f"{name:16s} {coupling:9s} {transfer:13s} {md['fem_over_dem_solid_flow']:9.4f} "
                  f"{period_mean(p1, times, period) / q_dem:7.4f} {ratio_phase.std() / ratio_phase.mean():9.3f}")
    times, vz, period, p1 = rows[("section/mirror", "flux", "conservative")]
    n_ph = len(times)
    # DEM scatter at the phase spacing: blocks of the 0.01 s record as long as one phase step
    blk = max(1, int(round(period / n_ph / 0.01)))
    blocks = q_int[: len(q_int) // blk * blk].reshape(-1, blk).mean(axis=1)
    print(f"\n   phase by phase (section/mirror, flux, conservative; {n_ph} phases): FEM inflow rms "
          f"{p1.std() / p1.mean():.3f} of its mean, range {p1.min() / q_dem:.3f}-{p1.max() / q_dem:.3f} x DEM mean;"
          f"\n   DEM throughput over {blk * 0.01:.2f} s blocks: rms {blocks.std() / blocks.mean():.3f} of its mean, "
          f"range {blocks.min() / q_dem:.3f}-{blocks.max() / q_dem:.3f}; over 0.01 s: rms "
          f"{q_int.std() / q_dem:.3f}")
    print("\n3. FEM inflow / DEM against the FEM inlet resolution (section/mirror, flux), period mean")
    print(f"{'inlet':7s} {'point trap':>10s} {'point P1':>9s} {'cons. trap':>10s} {'cons. P1':>9s}")
    avg, m = cache["section/mirror"]
    for nx, ny in ((5, 7), (7, 10), (10, 15), (20, 21)):
        vals = []
        for transfer in ("point", "conservative"):
            cfg = config({"coarse_graining": WALLS["section/mirror"], "regrid": {"transfer": transfer},
                          "fem": {"mesh": {"inlet_nx": nx, "inlet_ny": ny}}})
            nodes, times, vz, period, md = rg.regrid_inlet(cfg, avg, m, steady)
            rho_in = float(cfg["fem"]["inlet_relative_density"])
            for rule in ("trapezoid", "fem"):
                vals.append(period_mean(rho_in * vz @ inlet_face_weights(cfg, rule=rule), times, period) / q_dem)
        print(f"{nx:2d} x {ny:<2d} {vals[0]:10.4f} {vals[1]:9.4f} {vals[2]:10.4f} {vals[3]:9.4f}")
    print("\n4. A-priori balance: gap relative density the feed asks (operating points unchanged)")
    for scene, over, dim in (("ci (plane strain)", {"fem": {"dimension": 2}}, 2), ("ci-3d", {}, 3)):
        for label, cg, coupling in (("velocity, eq10", WALLS["eq10/none"], "velocity"),
                                    ("flux, section+mirror", WALLS["section/mirror"], "flux")):
            cfg = config(over, {"coarse_graining": cg, "regrid": {"coupling": coupling}})
            avg, m = cache["eq10/none" if cg["grid"] == "eq10" else "section/mirror"]
            nodes, times, vz, period, md = rg.regrid_inlet(cfg, avg, m, steady)
            rolls = cfg["geometry"]["rolls"]
            v_exit = roll_surface_speed(float(cfg["operation"]["roll_rpm"]), float(rolls["diameter"]))
            width = float(rolls["width"]) if dim == 3 else 1.0
            rho_in = float(cfg["fem"]["inlet_relative_density"])
            out = []
            for rule in ("trapezoid", "fem") if dim == 3 else ("trapezoid",):
                w = inlet_face_weights(cfg, dimension=dim, rule=rule)
                q = period_mean(vz @ w, times, period)
                out.append(f"{rule} {gap_density_required(rho_in, q, v_exit, float(rolls['gap']), width):.3f}")
            print(f"   {scene:18s} {label:22s} rho_gap = {', '.join(out)} (rho_in {rho_in}, "
                  f"{cfg['operation']['roll_rpm']} rpm, gap {float(rolls['gap']) * 1e3:.2f} mm)")


if __name__ == "__main__":
    import argparse

    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    main()
