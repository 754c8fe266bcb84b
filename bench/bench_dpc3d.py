"""Development bench of the 3-D elastoplastic FEM (fem.dimension 3, fem.model dpc;
freefem/fem/three_d/elastoplastic3d.edp): the uniform-feed-dpc scene's nip, the region between the
rolls from the inlet face (fem.dpc.inlet_face), across the roll width between the two cheek plates.

It runs the 3-D FEM stage (workflow_scripts.fem.three_d.run_fem3d) with the plane-strain model's
config (the same section mesh, carry order 1) plus the width: ``--nx`` vertices across it, the
cheek friction ``--mu-cheek``. With frictionless cheeks every section across the width is a
plane-strain section, so the 3-D gap state must be the plane-strain one (``--compare-2d`` runs that
too). It writes summary.json (the stage summary's key numbers, the gap density at the centre and
5 mm from each cheek plate), the stage outputs under --out/3d and, in physical time, the two edge
series and the snake measures.

    python bench/bench_dpc3d.py --mesh 9 12 --nx 5 --mu-cheek 0 --compare-2d   # plane-strain check
    python bench/bench_dpc3d.py --mesh 9 12 --nx 7 --mu-cheek 0.4              # cheek friction
    python bench/bench_dpc3d.py --mesh 9 12 --nx 5 --mu-cheek 0.4 --lobe 0.3 --periods 4   # the snake
    python bench/bench_dpc3d.py --mesh 7 10 --nx 5 --mu-cheek 0.4 --periods 4 \
        --feed-file tests/fixtures/ci3d_inlet/inlet_velocity.txt                  # a DEM feed

Feeds: the scene's uniform feed; ``--lobe A``, the mean feed speed times a rotating lobe of
constant total flow, 1 + A [(x / H) cos(2 pi t / T_S) + (y / H) sin(2 pi t / T_S)] over the chamber
section (H its half side; the stage maps it onto the face), one phase per step; ``--feed-file``, a
chamber-section inlet file scaled to the scene's mean flux. ``--inlet flux`` (the default) holds each
inlet column's flux, ``velocity`` prescribes the axial velocity on the face. A periodic feed runs
``--periods`` screw periods in physical time (step ``--dt``) straight after the pseudo-time steady
state, and the last ``--record`` of them give the two edge series (5 mm from each cheek plate, Mazor
Fig. 18): their correlation, dominant period and the antisymmetric gain, the amplitude of
(rho_right - rho_left) / mean rho over the feed's left-right flux-difference amplitude (of its halves).
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from workflow_scripts.common.config import load_config  # noqa: E402
from workflow_scripts.common.validation import validate_config  # noqa: E402
from workflow_scripts.feed.inlet_field import make_feed, read_inlet_velocity, screw_period, write_inlet_velocity  # noqa: E402
from workflow_scripts.fem.plane_strain import run_fem2d  # noqa: E402
from workflow_scripts.fem.three_d import run_fem3d  # noqa: E402
from workflow_scripts.ribbon.assemble import edge_series  # noqa: E402

EDGE_OFFSET = 0.005   # m, the edge series' distance from each cheek plate (Mazor Fig. 18)


def bench_config(mesh: tuple[int, int], fem: dict | None = None, feed_velocity: float | None = None,
                 nx: int | None = None, mu_cheek: float = 0.0, inlet: str = "flux", dt: float = 0.025) -> dict:
    """The uniform-feed-dpc config on ``mesh`` (inlet_ny, n_axial), union jack, first-order carry;
    ``feed_velocity`` [m/s] replaces the scene's uniform feed (2 mm/s: the a-priori balance's gap
    density 0.573). With ``nx`` the 3-D form: fem.dimension 3, ``nx`` inlet nodes across the
    width, cheek friction ``mu_cheek``, fem.dpc.inlet ``inlet``, the physical step ``dt`` [s], and
    the feed speed over the chamber section scaled by roll width / chamber side, so the 3-D feed
    carries the plane-strain flux per width over the roll width (the same a-priori gap density)."""
    feed = {"feed": {"uniform_velocity": feed_velocity}} if feed_velocity else {}
    if nx is not None:   # the same gap density: the plane-strain flux per width over the roll width
        base = load_config("uniform-feed-dpc")
        v = float(feed_velocity or base["feed"]["uniform_velocity"])
        feed = {"feed": {"uniform_velocity": v * float(base["geometry"]["rolls"]["width"])
                         / float(base["geometry"]["chamber"]["side"])}}
    fem_cfg = {"mesh": {"inlet_ny": mesh[0], "n_axial": mesh[1], "pattern": "union_jack"},
               "output": {"vtk_every": 0}, **(fem or {})}
    fem_cfg["dpc"] = {"carry_order": 1, **fem_cfg.get("dpc", {})}
    if nx is not None:
        fem_cfg.update({"dimension": 3, "friction_cheek": float(mu_cheek)})
        fem_cfg["mesh"]["inlet_nx"] = int(nx)
        fem_cfg["dpc"]["inlet"] = inlet
        fem_cfg["time"] = {"mode": "periodic", "step": float(dt), "prefill_nip": False}
    return validate_config(load_config("uniform-feed-dpc", {"scene": "bench-dpc3d", **feed, "fem": fem_cfg}))


def lobe_feed(cfg: dict, amplitude: float, dt: float) -> tuple:
    """The rotating lobe over the scene's chamber-section inlet nodes, one phase per step ``dt`` of
    the screw period: nodes, times, vz (phases, nodes), period (see the module doc)."""
    nodes, _, vz, _, _ = make_feed(cfg)
    period = float(screw_period(cfg))
    n = int(round(period / dt))
    times = np.arange(n) * (period / n)
    half = 0.5 * float(cfg["geometry"]["chamber"]["side"])
    angle = 2.0 * np.pi * times[:, None] / period
    lobe = 1.0 + amplitude * (nodes[None, :, 0] / half * np.cos(angle) + nodes[None, :, 1] / half * np.sin(angle))
    return nodes, times, np.asarray(vz, float).mean(axis=0)[None, :] * lobe, period


def grid_weights(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Trapezoid (P1) weights [m^2] of a tensor grid of inlet nodes, and whether each node is in the
    left (-1), middle (0) or right (+1) of the width."""
    xs, ys = np.unique(nodes[:, 0]), np.unique(nodes[:, 1])
    def w1(v, grid):
        i = int(np.argmin(np.abs(grid - v)))
        return 0.5 * ((grid[i + 1] - grid[i]) if i + 1 < len(grid) else 0.0) + 0.5 * ((grid[i] - grid[i - 1]) if i > 0 else 0.0)
    w = np.array([w1(x, xs) * w1(y, ys) for x, y in nodes])
    return w, np.sign(np.round(nodes[:, 0] / (xs[-1] - xs[0]), 9))


def feed_measures(nodes: np.ndarray, vz: np.ndarray) -> dict:
    """The feed's mean volume flux [m^3/s], its pulsation and the left-right flux-difference
    amplitude of its halves over the mean flux (the antisymmetric gain's denominator)."""
    w, side = grid_weights(nodes)
    flux = vz @ w
    right = vz @ (w * (side > 0)) + 0.5 * vz @ (w * (side == 0))
    left = vz @ (w * (side < 0)) + 0.5 * vz @ (w * (side == 0))
    difference = (right - left) / flux.mean()
    return {"flux": float(flux.mean()), "flux_difference_amplitude": float(0.5 * (difference.max() - difference.min())),
            "flux_pulsation": float(0.5 * (flux.max() - flux.min()) / flux.mean())}


def scaled_feed(cfg: dict, feed_file: Path) -> tuple:
    """A chamber-section feed file scaled so its period-mean flux is the scene's uniform feed's (the
    rolls' mass balance): nodes, times, vz, period."""
    nodes, times, vz, period = read_inlet_velocity(feed_file)
    target = float(cfg["feed"]["uniform_velocity"]) * float(cfg["geometry"]["chamber"]["side"]) ** 2
    return nodes, times, vz * (target / feed_measures(nodes, vz)["flux"]), period


def screw_harmonics(vz: np.ndarray, harmonics: int) -> np.ndarray:
    """Every node's feed series (phases uniform over the period) truncated to its mean and its first
    ``harmonics`` screw harmonics (a Fourier low-pass; 0 keeps all)."""
    vz = np.asarray(vz, float)
    if harmonics <= 0:
        return vz
    spectrum = np.fft.rfft(vz, axis=0)
    spectrum[harmonics + 1:] = 0.0
    return np.fft.irfft(spectrum, n=vz.shape[0], axis=0)


def snake_measures(time_s: np.ndarray, left: np.ndarray, right: np.ndarray, amplitude: float) -> dict:
    """Edge correlation, the dominant period of the edge difference (the FFT peak) and the
    antisymmetric gain of the recorded steps (see the module doc)."""
    mean = 0.5 * (left + right)
    diff = (right - left) / mean.mean()
    dt = float(np.diff(time_s).mean())
    spectrum = np.abs(np.fft.rfft(diff - diff.mean()))
    freq = np.fft.rfftfreq(len(diff), dt)
    k = int(np.argmax(spectrum[1:]) + 1)
    return {"edge_correlation": float(np.corrcoef(left, right)[0, 1]),
            "edge_difference_period": float(1.0 / freq[k]),
            "edge_difference_amplitude": float(0.5 * (diff.max() - diff.min())),
            "antisymmetric_gain": float(0.5 * (diff.max() - diff.min()) / amplitude) if amplitude > 0 else float("nan"),
            "edge_mean_amplitude": float(0.5 * (mean.max() - mean.min()) / mean.mean())}


def run3d(out: Path, cfg: dict, lobe: float = 0.0, periods: float = 0.0, record: float = 2.0,
          feed_file: Path | None = None, harmonics: int = 0) -> dict:
    """One 3-D stage run of ``cfg`` (:func:`bench_config` with ``nx``) under the uniform feed, the
    lobe or the scaled feed file; a periodic feed runs ``periods`` screw periods straight after the
    steady state. Returns the summary's key numbers, the gap density at the centre and 5 mm from each
    cheek plate (steady: the steady state's; periodic: the record's mean) and, periodic, the snake
    measures of the last ``record`` periods (edge_series.csv under ``out``). ``harmonics`` > 0
    low-passes the feed file (:func:`screw_harmonics`)."""
    out.mkdir(parents=True, exist_ok=True)
    dt = float(cfg["fem"]["time"]["step"])
    if lobe > 0:
        nodes, times, vz, period = lobe_feed(cfg, lobe, dt)
    elif feed_file is not None:
        nodes, times, vz, period = scaled_feed(cfg, Path(feed_file))
        vz = screw_harmonics(vz, harmonics)
    else:
        nodes, times, vz, period, _ = make_feed(cfg)
    inlet = write_inlet_velocity(out / "inlet_velocity.txt", nodes, times, vz, period)
    feed = feed_measures(nodes, np.atleast_2d(vz))
    periodic = len(np.atleast_2d(vz)) > 1
    steps_per_period = int(round(float(screw_period(cfg)) / dt))
    # the straight run (no settling, no transient periods judged): periods x T_S from the steady state
    extra = ({"nSettleMax": 0, "nTransientMax": 0, "steadyOnly": 0, "nRecord": int(round(periods * steps_per_period))}
             if periodic else {"steadyOnly": 1, "nRecord": 0, "nSettleMax": 0})
    t0 = time.perf_counter()
    summary = run_fem3d(cfg, inlet, out / "fem", log=out / "fem3d.log", require_steady=False, extra_params=extra)
    wall = time.perf_counter() - t0
    gap = pd.read_csv(out / "fem" / "gap.csv")
    half = 0.5 * float(cfg["geometry"]["rolls"]["width"])
    times_rec = np.sort(gap["time"].unique())
    field = gap.pivot(index="time", columns="x", values="rho").loc[times_rec]
    x = field.columns.to_numpy(float)
    edges = edge_series(x, field.to_numpy(), half, EDGE_OFFSET)
    centre = np.array([np.interp(0.0, x, row) for row in field.to_numpy()])
    keys = ("gap_density", "gap_density_mass_balance", "gap_pressure_Pa", "peak_pressure_Pa", "roll_force_per_width_N_per_m",
            "nip_angle_deg", "neutral_angle_deg", "mass_relative_difference", "spinup_steps", "spinup_converged",
            "nonconverged_steps", "steps", "feed_pressure_Pa", "feed_pressure_left_Pa", "feed_pressure_right_Pa",
            "cheek_force_N", "cut_steps", "cut_substeps", "velocity_dofs", "tetrahedra")
    result = {k: summary.get(k) for k in keys}
    result.update({"wall_seconds": wall, "nx": int(cfg["fem"]["mesh"]["inlet_nx"]),
                   "mu_cheek": float(cfg["fem"]["friction_cheek"]), "inlet": cfg["fem"]["dpc"]["inlet"],
                   "gap_density_centre": float(centre.mean()), "gap_density_edge_left": float(edges[:, 0].mean()),
                   "gap_density_edge_right": float(edges[:, 1].mean()),
                   **{f"feed_{k}": v for k, v in feed.items()}})
    # the pseudo-time steady state at the mean feed (before any physical time): the last spin-up
    # step and its gap faces (gap_face.csv), per x across the width
    steps = pd.read_csv(out / "fem" / "solver_history.csv")
    spin = steps[steps["phase"] == "spinup"].iloc[-1]
    faces = pd.read_csv(out / "fem" / "run" / "gap_face.csv").assign(xr=lambda d: d["x"].round(9))
    per_x = faces.assign(m=faces["rho"] * faces["area"]).groupby("xr")[["m", "area"]].sum()
    profile = per_x["m"] / per_x["area"]
    result.update({"steady_gap_density": float(spin["gap_density"]), "steady_gap_pressure_Pa": float(spin["gap_pressure"]),
                   "steady_gap_density_range_across_width": float(profile.max() - profile.min())})
    hist = summary.get("nonlinear_iterations_per_step") or []
    result["median_newton_iterations_record"] = float(np.median(hist)) if hist else None
    if periodic:
        series = pd.DataFrame({"time": times_rec, "left": edges[:, 0], "right": edges[:, 1], "centre": centre})
        series.to_csv(out / "edge_series.csv", index=False)
        recorded = series[series["time"] > (periods - record) * period + 1e-9]
        result.update(snake_measures(recorded["time"].to_numpy(), recorded["left"].to_numpy(),
                                     recorded["right"].to_numpy(), feed["flux_difference_amplitude"]))
        result["screw_period"] = float(period)
        result["seconds_per_physical_step"] = float(steps.loc[steps["phase"] == "record", "seconds"].mean())
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO / "results" / "bench" / "dpc3d")
    ap.add_argument("--mesh", type=int, nargs=2, default=(9, 12), metavar=("INLET_NY", "N_AXIAL"))
    ap.add_argument("--nx", type=int, default=5, help="vertices across the roll width")
    ap.add_argument("--mu-cheek", type=float, default=0.0, help="cheek-plate Coulomb friction")
    ap.add_argument("--max-steps", type=int, default=3000)
    ap.add_argument("--feed-velocity", type=float, default=None, help="uniform feed [m/s] (default: the scene's)")
    ap.add_argument("--lobe", type=float, default=0.0, help="rotating-lobe amplitude of the feed (0: the uniform feed)")
    ap.add_argument("--periods", type=float, default=4.0, help="screw periods in physical time (a periodic feed)")
    ap.add_argument("--record", type=float, default=2.0, help="the last periods analysed (a periodic feed)")
    ap.add_argument("--dt", type=float, default=0.025, help="physical time step [s]")
    ap.add_argument("--feed-file", type=Path, default=None,
                    help="a 3-D inlet file over the chamber section (e.g. tests/fixtures/ci3d_inlet/inlet_velocity.txt), "
                         "scaled to the scene's mean flux; needs --mesh INLET_NY and --nx its node counts")
    ap.add_argument("--harmonics", type=int, default=0,
                    help="keep the feed file's mean and first K screw harmonics at every node (0: all)")
    ap.add_argument("--inlet", choices=("flux", "velocity"), default="flux",
                    help="flux: each inlet column's flux held (the face velocity free under a feed pressure linear "
                         "across the width); velocity: the feed's axial velocity prescribed on the face")
    ap.add_argument("--compare-2d", action="store_true", help="also run the plane-strain model on the same section")
    a = ap.parse_args(argv)
    cfg = bench_config(tuple(a.mesh), {"dpc": {"max_steps": a.max_steps}}, a.feed_velocity, nx=a.nx,
                       mu_cheek=a.mu_cheek, inlet=a.inlet, dt=a.dt)
    s3 = run3d(a.out / "3d", cfg, a.lobe, a.periods, a.record, a.feed_file, a.harmonics)
    result = {"3d": s3}
    if a.compare_2d:
        cfg2 = bench_config(tuple(a.mesh), {"dpc": {"max_steps": a.max_steps, "inlet": a.inlet}}, a.feed_velocity)
        s2 = run_fem2d(cfg2, make_inlet(a.out / "2d", cfg2), a.out / "2d" / "fem")
        result["2d"] = {k: s2[k] for k in ("gap_density", "gap_pressure_Pa", "roll_force_per_width_N_per_m",
                                           "spinup_steps", "wall_seconds", "feed_pressure_Pa")}
        result["3d_over_2d"] = {k: s3[k] / s2[k] - 1.0 for k in ("gap_density", "gap_pressure_Pa", "roll_force_per_width_N_per_m")}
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
