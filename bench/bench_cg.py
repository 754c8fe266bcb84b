"""Benchmark of the DEM→FEM bridge (coarse graining, dump parsing, whole bridge vs DEM wall time).

1. CG throughput: the vectorised KD-tree → sparse-matrix → mat-vec implementation against a naive
   per-particle × per-node Python loop on the same snapshot (paper grid 39 × 25, D = 2.25 mm);
   both must give the same fields (checked) before the speed-up is reported (target >= 100x).
2. Dump parsing: snapshots/s and atoms/s of the reader on a synthetic slab stream.
3. Bridge share of the DEM: with ``--results results/<scene>`` the Snakemake benchmark TSVs of the
   bridge rules are summed and compared with the DEM rule(s)' (target < 5 %).

    .venv/bin/python bench/bench_cg.py [--particles 2000] [--results results/demo] [--json out.json]
        [--bridge 4000 --workdir /tmp/bridge_bench]   # whole bridge on synthetic paper-scale data
"""
import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from workflow_scripts.bridge.cg import PlaneGrid, coarse_grain, kernel_weight_matrix
from workflow_scripts.dem.dump import iter_snapshots, write_dump

D = 0.00225   # m


def synthetic_slab(n, seed=0):
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(-0.03, 0.03, n), rng.uniform(-0.03, 0.03, n),
                           rng.uniform(0.15 - D - 1e-3, 0.15 + D + 1e-3, n)])
    vel = rng.normal(0, 0.01, (n, 3))
    radius = rng.uniform(8.1e-4, 9.9e-4, n)
    return pos, vel, radius, 1560 * 4 / 3 * math.pi * radius**3


def naive_cg(nodes, pos, vel, mass):
    """Per-node × per-particle Python loop of Eqs. 6-8 (the reference the speed-up is against)."""
    rho = [0.0] * len(nodes)
    mom = [[0.0, 0.0, 0.0] for _ in nodes]
    c = 105.0 / (16.0 * math.pi * D**3)
    for i, (nx_, ny_, nz_) in enumerate(nodes.tolist()):
        for (px, py, pz), (vx, vy, vz), m in zip(pos.tolist(), vel.tolist(), mass.tolist()):
            r = math.sqrt((nx_ - px) ** 2 + (ny_ - py) ** 2 + (nz_ - pz) ** 2)
            if r <= D:
                s = r / D
                w = m * c * (1 + 3 * s) * (1 - s) ** 3
                rho[i] += w
                mom[i][0] += w * vx
                mom[i][1] += w * vy
                mom[i][2] += w * vz
    return np.array(rho), np.array(mom)


def bench_cg(n_particles, repeats=20):
    grid = PlaneGrid(39, 25, 0.05, 0.15)
    nodes = grid.nodes()
    pos, vel, radius, mass = synthetic_slab(n_particles)
    t = time.perf_counter()
    rho_ref, mom_ref = naive_cg(nodes, pos, vel, mass)
    t_naive = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(repeats):
        f = coarse_grain(kernel_weight_matrix(nodes, pos, D), mass, vel, radius)
    t_fast = (time.perf_counter() - t) / repeats
    np.testing.assert_allclose(f.density, rho_ref, rtol=1e-10, atol=1e-12 * rho_ref.max())
    np.testing.assert_allclose(f.momentum, mom_ref, rtol=1e-9, atol=1e-12 * np.abs(mom_ref).max())
    return {"particles": n_particles, "nodes": len(nodes), "naive_s": t_naive, "vectorised_s": t_fast,
            "speedup": t_naive / t_fast}


def bench_dump(n_particles, n_snapshots=50):
    pos, vel, radius, mass = synthetic_slab(n_particles)
    cols = {"id": np.arange(1, n_particles + 1), "type": np.ones(n_particles, int),
            "x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2], "vx": vel[:, 0], "vy": vel[:, 1],
            "vz": vel[:, 2], "radius": radius, "mass": mass}
    box = np.array([[-0.03, 0.03], [-0.03, 0.03], [0.14, 0.16]])
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(n_snapshots):
            write_dump(Path(tmp) / f"slab.{1000 * k}.dump", [(1000 * k, box, cols)])
        size = sum(p.stat().st_size for p in Path(tmp).iterdir())
        t = time.perf_counter()
        n = sum(1 for _ in iter_snapshots(tmp, ("x", "y", "z", "vx", "vy", "vz", "radius", "mass")))
        t_read = time.perf_counter() - t
    return {"snapshots": n, "particles": n_particles, "seconds": t_read, "MB_per_s": size / 1e6 / t_read,
            "atoms_per_s": n * n_particles / t_read}


def read_benchmarks(results: Path):
    """Total wall seconds of the bridge rules and of the DEM rules from Snakemake benchmark TSVs."""
    import pandas as pd
    bridge = dem = 0.0
    rows = {}
    for tsv in sorted((results / "benchmarks").glob("*.tsv")):
        s = float(pd.read_csv(tsv, sep="\t")["s"].mean())
        rows[tsv.stem] = s
        if tsv.stem.startswith("bridge_"):
            bridge += s
        elif tsv.stem.startswith("dem"):
            dem += s
    return {"rules": rows, "bridge_s": bridge, "dem_s": dem,
            "bridge_share": bridge / dem if dem > 0 else None}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=2000, help="particles in the CG snapshot")
    ap.add_argument("--results", type=Path, default=None, help="results/<scene> with benchmarks/*.tsv")
    ap.add_argument("--json", type=Path, default=None, help="write the numbers here")
    ap.add_argument("--bridge", type=int, default=0, metavar="N",
                    help="also time the whole bridge on a synthetic paper-scale DEM output, N particles per slab snapshot")
    ap.add_argument("--workdir", type=Path, default=None, help="where --bridge writes its data (default: a temp dir)")
    ap.add_argument("--dem-seconds", type=float, default=None,
                    help="DEM wall time to compare with, when its benchmark TSV covers only a resumed part")
    args = ap.parse_args(argv)
    out = {"cg": bench_cg(args.particles), "dump": bench_dump(args.particles)}
    if args.bridge:
        b = bench_bridge_synthetic(args.bridge, workdir=args.workdir)
        out["bridge_synthetic"] = b
        print(f"bridge on synthetic data ({b['snapshots']} snapshots x {b['particles_per_slab_snapshot']} particles): "
              + ", ".join(f"{k} {v:.2f} s" for k, v in b["stages_s"].items()) + f"; total {b['total_s']:.1f} s "
              f"(outputs in {b['dir']})")
    c = out["cg"]
    print(f"CG {c['particles']} particles x {c['nodes']} nodes: naive loop {c['naive_s']:.3f} s, "
          f"vectorised {1e3 * c['vectorised_s']:.2f} ms -> speed-up {c['speedup']:.0f}x (target >= 100x)")
    d = out["dump"]
    print(f"dump reader: {d['snapshots']} snapshots x {d['particles']} atoms in {d['seconds']:.3f} s "
          f"({d['MB_per_s']:.0f} MB/s, {d['atoms_per_s']:.3g} atoms/s)")
    if args.results is not None:
        b = read_benchmarks(args.results)
        if args.dem_seconds:
            b["dem_s"] = args.dem_seconds
            b["bridge_share"] = b["bridge_s"] / args.dem_seconds
        out["share"] = b
        for k, v in b["rules"].items():
            print(f"  {k}: {v:.2f} s")
        if b["bridge_share"] is None:
            print(f"bridge {b['bridge_s']:.2f} s; no DEM benchmark found in {args.results}/benchmarks")
        else:
            print(f"bridge {b['bridge_s']:.2f} s vs DEM {b['dem_s']:.1f} s: share {100 * b['bridge_share']:.2f} % "
                  "(target < 5 %)")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0



def bench_bridge_synthetic(n_particles, turns=5, screw_rpm=48, workdir=None):
    """Wall time of every bridge stage on a synthetic DEM output at paper scale (39 x 25 grid,
    T_S/Δt = 125, ``turns`` recorded turns) with a screw-like rotating axial-velocity lobe."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    import test_cg_bridge as synth

    from workflow_scripts import (
        bridge_coarse_grain,
        bridge_phase_average,
        bridge_profile,
        bridge_regrid,
        bridge_steady_state,
    )

    cfg = synth.synthetic_cfg(screw_rpm=screw_rpm, turns=turns, dimension=3,
                              fem={"mesh": {"inlet_nx": 20, "inlet_ny": 61}})
    period = 60.0 / screw_rpm
    rc = float(cfg["geometry"]["casing"]["radius"])

    def lobe(t, x, y):
        """v_z = U (1 + 0.6 cos(θ + 2πt/T_S) min(r/R_C, 1)), a lobe turning clockwise seen from +z,
        plus the matching swirl ω × r about -z inside the casing radius."""
        r = np.hypot(x, y)
        theta = np.arctan2(y, x)
        vz = 0.01 * (1 + 0.6 * np.cos(theta + 2 * np.pi * t / period) * np.minimum(r / rc, 1.0))
        w = -2 * np.pi / period * (r < rc) * 0.2
        return -w * y, w * x, vz

    root = Path(workdir or tempfile.mkdtemp(prefix="bench_bridge_"))
    t_rec = 4 * period
    t_gen = time.perf_counter()
    synth.make_dem_output(root / "dem", cfg, t_end=t_rec + (turns + 1) * period, ramp_end=2 * period,
                          slab_from=t_rec - 2 * period, slab_to=t_rec + turns * period + 0.02,
                          profile_every=5, n=n_particles, field=lobe)
    t_gen = time.perf_counter() - t_gen
    dem, out = root / "dem", root / "bridge"
    out.mkdir(parents=True, exist_ok=True)
    times = {}
    t = time.perf_counter()
    bridge_steady_state.run(cfg, dem / "throughput.csv", dem / "run.json", out / "steady_state.json",
                            out / "steady_state.csv", out / "steady_state.png")
    times["steady_state"] = time.perf_counter() - t
    t = time.perf_counter()
    meta = bridge_coarse_grain.run(cfg, dem / "slab", dem / "run.json", out / "steady_state.json", out / "cg.npz")
    times["coarse_grain"] = time.perf_counter() - t
    t = time.perf_counter()
    bridge_phase_average.run(out / "cg.npz", out / "avg.npz", out / "vtk", out / "fig8_vz_phases.png")
    times["phase_average"] = time.perf_counter() - t
    t = time.perf_counter()
    bridge_profile.run(cfg, dem / "profile", dem / "run.json", out / "steady_state.json", out / "fig9.csv",
                       out / "fig10.csv", out / "fig9_mean_velocity_z.png", out / "fig10_vx_time.png")
    times["profile"] = time.perf_counter() - t
    t = time.perf_counter()
    bridge_regrid.run(cfg, out / "avg.npz", out / "steady_state.json", out / "inlet_velocity_dem.txt",
                      out / "fig13_inlet_regrid.png")
    times["regrid"] = time.perf_counter() - t
    return {"particles_per_slab_snapshot": n_particles, "snapshots": meta["n_snapshots"],
            "generate_s": t_gen, "stages_s": times, "total_s": sum(times.values()), "dir": str(root)}


if __name__ == "__main__":
    sys.exit(main())
