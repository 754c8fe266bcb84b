"""Development bench of the 3-D elastoplastic FEM (freefem/fem/three_d/elastoplastic3d.edp): the
uniform-feed-dpc scene's nip, the region between the rolls from the 12.5-degree face, across the
roll width between the two cheek plates, steady in local pseudo-time.

It runs the 3-D case with the plane-strain model's parameters (the same config, mesh across the gap
and along the arc, carry order 1) plus the width: ``--nx`` vertices across it, the cheek friction
``--mu-cheek``. With frictionless cheeks every section across the width is a plane-strain section,
so the 3-D gap state must be the plane-strain one (``--compare-2d`` runs that too). It writes
summary.json (gap density and pressure, roll force per width, the gap density across the width at
the centre and 5 mm from each cheek plate), gap_face.csv, contact_vertices.csv, steps.csv and the
last state as VTK under --out.

    python bench/bench_dpc3d.py --mesh 9 12 --nx 5 --mu-cheek 0 --compare-2d   # plane-strain check
    python bench/bench_dpc3d.py --mesh 9 12 --nx 7 --mu-cheek 0.4              # cheek friction
    python bench/bench_dpc3d.py --mesh 9 12 --nx 5 --mu-cheek 0.4 --lobe 0.3 --periods 4   # the snake

With ``--lobe A`` the inlet's axial velocity is prescribed (not the flux): the mean feed speed times
a rotating lobe of constant total flow, 1 + A [(x / b) cos(2 pi t / T_S) + (y / h) sin(2 pi t / T_S)]
(b, h the face's half width and half height, T_S the screw period); after the steady state at the
mean feed the case runs ``--periods`` screw periods in physical time (step ``--dt``) and the last
``--record`` of them give the two edge series (the gap faces within one cell of each cheek plate):
their correlation, dominant period and the antisymmetric gain, the amplitude of (rho_right -
rho_left) / mean rho over the inlet's left-right flux-difference amplitude A (of the two halves).
"""
import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from workflow_scripts.common.config import load_config  # noqa: E402
from workflow_scripts.common.freefem import FREEFEM_DIR, run_freefem, write_params_idp  # noqa: E402
from workflow_scripts.common.validation import validate_config  # noqa: E402
from workflow_scripts.feed.inlet_field import make_feed, read_inlet_velocity, screw_period, write_inlet_velocity  # noqa: E402
from workflow_scripts.fem import elastoplastic  # noqa: E402
from workflow_scripts.fem.plane_strain import fem_material, run_fem2d, solver_parameters  # noqa: E402

SCRIPT = FREEFEM_DIR / "fem" / "three_d" / "elastoplastic3d.edp"
EDGE_OFFSET = 0.005   # m, the edge series' distance from each cheek plate (Mazor Fig. 18)


def bench_config(mesh: tuple[int, int], fem: dict | None = None, feed_velocity: float | None = None) -> dict:
    """The uniform-feed-dpc config on ``mesh`` (inlet_ny, n_axial), union jack, first-order carry;
    ``feed_velocity`` [m/s] replaces the scene's uniform feed (2 mm/s: the a-priori balance's gap
    density 0.573)."""
    feed = {"feed": {"uniform_velocity": feed_velocity}} if feed_velocity else {}
    return validate_config(load_config("uniform-feed-dpc", {"scene": "bench-dpc3d", **feed, "fem": {
        "mesh": {"inlet_ny": mesh[0], "n_axial": mesh[1], "pattern": "union_jack"},
        "dpc": {"carry_order": 1}, "output": {"vtk_every": 0}, **(fem or {})}}))


def feed_flux_3d(cfg: dict) -> float:
    """The uniform feed's volume flux over the roll width [m^3/s]: the plane-strain flux per width
    (feed speed x chamber side, conserved onto the inlet face) times the roll width."""
    return (float(cfg["feed"]["uniform_velocity"]) * float(cfg["geometry"]["chamber"]["side"])
            * float(cfg["geometry"]["rolls"]["width"]))


def width_profile(gap: pd.DataFrame) -> pd.DataFrame:
    """Area-weighted mean density and -sigma_yy of the gap faces per x position [m] across the width."""
    gap = gap.assign(xr=gap["x"].round(9), w_rho=gap["rho"] * gap["area"], w_p=-gap["sigma_yy"] * gap["area"])
    g = gap.groupby("xr")[["area", "w_rho", "w_p"]].sum()
    return pd.DataFrame({"x": g.index.to_numpy(), "density": (g["w_rho"] / g["area"]).to_numpy(),
                         "pressure": (g["w_p"] / g["area"]).to_numpy()})


def edge_series(series: pd.DataFrame, half: float, band: float) -> pd.DataFrame:
    """Per recorded step: the area-weighted gap density of the faces within ``band`` [m] of each
    cheek plate (left x < 0, right x > 0) and of the whole gap."""
    def mean(g):
        return float((g["rho"] * g["area"]).sum() / g["area"].sum())
    rows = []
    for (step, t), g in series.groupby(["step", "time"]):
        rows.append({"step": step, "time": t, "left": mean(g[g["x"] < -(half - band)]),
                     "right": mean(g[g["x"] > half - band]), "mean": mean(g)})
    return pd.DataFrame(rows)


def snake_measures(edges: pd.DataFrame, amplitude: float) -> dict:
    """Edge correlation, the dominant period of the edge difference (the FFT peak) and the
    antisymmetric gain of the recorded steps (see the module doc)."""
    left, right, mean = (edges[c].to_numpy() for c in ("left", "right", "mean"))
    diff = (right - left) / mean.mean()
    dt = float(np.diff(edges["time"]).mean())
    spectrum = np.abs(np.fft.rfft(diff - diff.mean()))
    freq = np.fft.rfftfreq(len(diff), dt)
    k = int(np.argmax(spectrum[1:]) + 1)
    return {"edge_correlation": float(np.corrcoef(left, right)[0, 1]),
            "edge_difference_period": float(1.0 / freq[k]),
            "edge_difference_amplitude": float(0.5 * (diff.max() - diff.min())),
            "antisymmetric_gain": float(0.5 * (diff.max() - diff.min()) / amplitude) if amplitude > 0 else float("nan"),
            "mean_density_amplitude": float(0.5 * (mean.max() - mean.min()) / mean.mean())}


def grid_weights(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Trapezoid (P1) weights [m^2] of a tensor grid of inlet nodes, and whether each node is in the
    left (-1), middle (0) or right (+1) of the width."""
    xs, ys = np.unique(nodes[:, 0]), np.unique(nodes[:, 1])
    def w1(v, grid):
        i = int(np.argmin(np.abs(grid - v)))
        return 0.5 * ((grid[i + 1] - grid[i]) if i + 1 < len(grid) else 0.0) + 0.5 * ((grid[i] - grid[i - 1]) if i > 0 else 0.0)
    w = np.array([w1(x, xs) * w1(y, ys) for x, y in nodes])
    return w, np.sign(np.round(nodes[:, 0] / (xs[-1] - xs[0]), 9))


def map_feed_to_face(cfg: dict, feed_file: Path, out_file: Path) -> dict:
    """A chamber-section feed file (nodes over the chamber's side x side, the 3-D inlet contract)
    mapped node by node onto the 3-D face (x scaled to the roll width, y to the face's height, the
    velocity by the inverse, so every segment keeps its flux) and scaled so its period-mean flux is
    the scene's uniform feed's (the rolls' mass balance). Writes ``out_file``; returns the feed's
    period, its mean flux [m^3/s] and the left-right flux-difference amplitude of its halves."""
    nodes, times, vz, period = read_inlet_velocity(feed_file)
    side_half = 0.5 * float(cfg["geometry"]["chamber"]["side"])
    half = 0.5 * float(cfg["geometry"]["rolls"]["width"])
    face_half = elastoplastic.inlet_face(cfg, float(cfg["fem"]["dpc"]["inlet_angle_deg"]))["inletHalf"]
    sx, sy = half / side_half, face_half / side_half
    face_nodes = nodes * np.array([sx, sy])
    w, side = grid_weights(face_nodes)
    face_vz = vz / (sx * sy)
    scale = feed_flux_3d(cfg) / (face_vz @ w).mean()
    face_vz, flux = face_vz * scale, (face_vz @ w) * scale   # flux per phase [m^3/s]
    right, left = face_vz @ (w * (side > 0)) + 0.5 * face_vz @ (w * (side == 0)), face_vz @ (w * (side < 0)) + 0.5 * face_vz @ (w * (side == 0))
    difference = (right - left) / flux.mean()
    write_inlet_velocity(out_file, face_nodes, times, face_vz, period)
    return {"period": float(period), "flux": float(flux.mean()),
            "flux_difference_amplitude": float(0.5 * (difference.max() - difference.min())),
            "flux_pulsation": float(0.5 * (flux.max() - flux.min()) / flux.mean())}


def run3d(out: Path, cfg: dict, nx: int, mu_cheek: float, lobe: float = 0.0, periods: float = 0.0,
          dt: float = 0.025, record: float = 2.0, feed_file: Path | None = None) -> dict:
    """One 3-D run; its summary (the FreeFEM summary lines, the width profile's centre and edges,
    with a lobe the snake measures of the last ``record`` periods)."""
    run_dir = out / "run"
    if run_dir.exists():
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True)
    nodes, times, vz, period, meta = make_feed(cfg)
    inlet = write_inlet_velocity(out / "inlet_velocity.txt", nodes, times, vz, period, meta)
    params = solver_parameters(cfg, inlet, vz, period, fem_material(cfg))
    params.update(elastoplastic.run_parameters(cfg, nodes, times, vz, period, run_dir))
    half = 0.5 * float(cfg["geometry"]["rolls"]["width"])
    period = float(screw_period(cfg))
    mode, feed = (0 if lobe > 0 else 1), {}
    if feed_file is not None:
        feed = map_feed_to_face(cfg, Path(feed_file), run_dir / "face3d.txt")
        mode, period, lobe = 2, feed["period"], feed["flux_difference_amplitude"]
    params.update({"cheekHalf": half, "inletNx": int(nx), "muCheek": float(mu_cheek), "feedFlux3d": feed_flux_3d(cfg),
                   "inletMode3d": mode, "lobeAmplitude": float(lobe), "lobePeriod": period,
                   "nLobePeriods": float(periods), "dtRecord": float(dt), "face3dFile": str(run_dir / "face3d.txt")})
    write_params_idp(run_dir / "params.idp", params, header="rollsim 3-D elastoplastic development case")
    t0 = time.perf_counter()
    run_freefem(SCRIPT, run_dir, log=out / "fem3d.log", cfg=cfg)
    wall = time.perf_counter() - t0
    info = {}
    for line in (run_dir / "summary.txt").read_text().split("\n"):
        if line.strip():
            k, v = line.split()
            info[k] = float(v)
    gap = pd.read_csv(run_dir / "gap_face.csv")
    prof = width_profile(gap)
    prof.to_csv(out / "gap_width_profile.csv", index=False)
    x = prof["x"].to_numpy()
    centre = float(np.interp(0.0, x, prof["density"]))
    edges = [float(np.interp(s * (half - EDGE_OFFSET), x, prof["density"])) for s in (-1, 1)]
    steps = pd.read_csv(run_dir / "steps.csv")
    snake = {}
    if periods > 0:
        series = edge_series(pd.read_csv(run_dir / "gap_series.csv"), half, 2.0 * half / (nx - 1))
        series.to_csv(out / "edge_series.csv", index=False)
        recorded = series[series["time"] > (periods - record) * period + 1e-9]
        snake = {**snake_measures(recorded, lobe), "screw_period": period,
                 **{f"feed_{k}": v for k, v in feed.items()}}
    return {**info, **snake, "wall_seconds": wall, "seconds_per_step": float(steps["seconds"].mean()),
            "median_newton_iterations": float(steps["iterations"].median()),
            "gap_density_centre": centre, "gap_density_edge_left": edges[0], "gap_density_edge_right": edges[1],
            "gap_density_range_across_width": float(prof["density"].max() - prof["density"].min()),
            "nx": nx, "mu_cheek": mu_cheek}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO / "results" / "bench" / "dpc3d")
    ap.add_argument("--mesh", type=int, nargs=2, default=(9, 12), metavar=("INLET_NY", "N_AXIAL"))
    ap.add_argument("--nx", type=int, default=5, help="vertices across the roll width")
    ap.add_argument("--mu-cheek", type=float, default=0.0, help="cheek-plate Coulomb friction")
    ap.add_argument("--max-steps", type=int, default=3000)
    ap.add_argument("--feed-velocity", type=float, default=None, help="uniform feed [m/s] (default: the scene's)")
    ap.add_argument("--lobe", type=float, default=0.0, help="rotating-lobe amplitude of the prescribed inlet (0: flux inlet)")
    ap.add_argument("--periods", type=float, default=4.0, help="screw periods in physical time (with --lobe)")
    ap.add_argument("--record", type=float, default=2.0, help="the last periods analysed (with --lobe)")
    ap.add_argument("--dt", type=float, default=0.025, help="physical time step [s]")
    ap.add_argument("--feed-file", type=Path, default=None,
                    help="a 3-D inlet file over the chamber section (e.g. tests/fixtures/ci3d_inlet/inlet_velocity.txt), "
                         "mapped onto the face and prescribed; needs --mesh INLET_NY and --nx its node counts")
    ap.add_argument("--compare-2d", action="store_true", help="also run the plane-strain model on the same section")
    a = ap.parse_args(argv)
    cfg = bench_config(tuple(a.mesh), {"dpc": {"carry_order": 1, "max_steps": a.max_steps}}, a.feed_velocity)
    physical = a.periods if (a.lobe > 0 or a.feed_file) else 0.0
    s3 = run3d(a.out / "3d", cfg, a.nx, a.mu_cheek, a.lobe, physical, a.dt, a.record, a.feed_file)
    result = {"3d": s3}
    if a.compare_2d:
        s2 = run_fem2d(cfg, make_inlet(a.out / "2d", cfg), a.out / "2d" / "fem")
        result["2d"] = {k: s2[k] for k in ("gap_density", "gap_pressure_Pa", "roll_force_per_width_N_per_m",
                                           "spinup_steps", "wall_seconds", "feed_pressure_Pa")}
        result["3d_over_2d"] = {"gap_density": s3["gap_density"] / s2["gap_density"] - 1.0,
                                "gap_pressure": s3["gap_pressure"] / s2["gap_pressure_Pa"] - 1.0,
                                "roll_force": s3["roll_force_per_width"] / s2["roll_force_per_width_N_per_m"] - 1.0}
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "summary.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    return 0


def make_inlet(out: Path, cfg: dict) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    nodes, times, vz, period, meta = make_feed(cfg)
    return write_inlet_velocity(out / "inlet_velocity.txt", nodes, times, vz, period, meta)


if __name__ == "__main__":
    raise SystemExit(main())
