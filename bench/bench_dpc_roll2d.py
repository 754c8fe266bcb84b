"""Development bench of the elastoplastic plane-strain FEM (fem.model dpc,
freefem/fem/plane_strain/elastoplastic.edp): one run of the workflow's solver on the uniform-feed
scene with the model's knobs and development options on the command line.

Writes the stage outputs (summary.json, roll_profile.csv, solver_history.csv: one row per
pseudo-time step with the Newton iterations, the last relative update, mass in and out, gap density
and pressure, plastic cells, substepped and floor-faded cells, the plastic-density range, the feed
pressure) to --out, the raw FreeFEM folder to --out/run, and prints the summary's main numbers.
A run that stops (the density leaves (0, 1), no admissible Newton step) is reported, not raised.
docs/development.md has what it measured.

    python bench/bench_dpc_roll2d.py --out results/bench/dpc_roll2d        # the scene's defaults
    python bench/bench_dpc_roll2d.py --steps 3 --prefill 0.573 --jacobian-check-step 3 --jacobian-elastic 0
    python bench/bench_dpc_roll2d.py --inlet-angle 30 --density-floor 0.28 # the starved 30-degree face
    python bench/bench_dpc_roll2d.py --inlet velocity --inlet-angle 20     # the feed's velocity prescribed
    python bench/bench_dpc_roll2d.py --mesh 23 36                          # finer (~4 min)
"""
import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from workflow_scripts.common.config import load_config  # noqa: E402
from workflow_scripts.common.validation import validate_config  # noqa: E402
from workflow_scripts.feed.inlet_field import make_feed, write_inlet_velocity  # noqa: E402
from workflow_scripts.fem.elastoplastic import INLET_MODES  # noqa: E402
from workflow_scripts.fem.plane_strain import FemError, run_fem2d  # noqa: E402

SCENES = ("uniform-feed-dpc",)
REPORTED = ("spinup_converged", "spinup_steps", "gap_density", "gap_density_mass_balance", "gap_pressure_Pa",
            "peak_pressure_Pa", "roll_force_per_width_N_per_m", "roll_torque_per_width_N", "neutral_angle_deg",
            "nip_angle_deg", "mass_relative_difference", "feed_pressure_Pa", "plastic_density_min",
            "substepped_cells", "wall_seconds")


def bench_config(feed_velocity: float = 0.002, mesh: tuple[int, int] = (11, 16), dpc: dict | None = None,
                 fem: dict | None = None) -> dict:
    """The validated uniform-feed-dpc config with a uniform feed of ``feed_velocity`` [m/s], the
    mesh, and overrides of ``fem.dpc`` and ``fem`` (keys absent: the scene's)."""
    fem = {**(fem or {}), "mesh": {"inlet_ny": mesh[0], "n_axial": mesh[1]}, "dpc": dict(dpc or {})}
    return validate_config(load_config(*SCENES, {"scene": "bench-dpc-roll2d",
                                                 "feed": {"uniform_velocity": feed_velocity}, "fem": fem}))


def run(out: Path, cfg: dict, prefill: float = 0.0, jacobian_check_step: int = 0, harden_above: bool = False,
        restart_from: Path | None = None) -> dict:
    """One run; the summary (or {"stopped": error}) plus the Jacobian check's (eps, ratio) pairs."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    nodes, times, vz, period, meta = make_feed(cfg)
    inlet = write_inlet_velocity(out / "inlet_velocity.txt", nodes, times, vz, period, meta)
    extra = {"rhoInitialGap": prefill, "dpcRollJacobianCheckStep": jacobian_check_step,
             "dpcRollHardenAbove": int(harden_above),
             "dpcRollRestartDir": str(Path(restart_from).resolve() / "run") if restart_from else ""}
    log = out / "freefem.log"
    try:
        summary = run_fem2d(cfg, inlet, out, log=log, require_steady=False, extra_params=extra)
    except FemError as exc:
        summary = {"stopped": str(exc)}
    text = log.read_text() if log.exists() else ""
    summary["jacobian_check"] = [tuple(map(float, line.split()[1:3])) for line in text.splitlines()
                                 if line.startswith("jacobian_check")]
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO / "results" / "bench" / "dpc_roll2d")
    ap.add_argument("--feed-velocity", type=float, default=0.002, help="uniform velocity over the chamber section [m/s]")
    ap.add_argument("--mesh", type=int, nargs=2, default=(11, 16), metavar=("INLET_NY", "N_AXIAL"))
    ap.add_argument("--steps", type=int, default=3000, help="largest number of pseudo-time steps")
    ap.add_argument("--cfl", type=float, default=0.1, help="cell transits per local pseudo-time step")
    ap.add_argument("--prefill", type=float, default=0.0,
                    help="start the nip at this gap density (stick-zone mass balance); 0: at the feed density")
    ap.add_argument("--newton-tol", type=float, default=1e-6, help="relative velocity update that ends Newton")
    ap.add_argument("--jacobian-elastic", type=float, default=1e-3,
                    help="fraction of the elastic stiffness added to the Jacobian (not to the residual)")
    ap.add_argument("--jacobian-check-step", type=int, default=0, help="step whose 3rd Newton iterate is checked")
    ap.add_argument("--slip-regularization", type=float, default=None, help="fraction of the roll speed")
    ap.add_argument("--vtk-every", type=int, default=0, help="pseudo-time steps between vtk/spinup_NNNN.vtu")
    ap.add_argument("--roll-friction", type=float, default=None, help="Coulomb coefficient on the rolls")
    ap.add_argument("--harden-above", action="store_true",
                    help="p_b and d keep hardening above the calibrated density range (power law of p_b's end slope)")
    ap.add_argument("--inlet-angle", type=float, default=None, help="roll angle of the inlet face from the gap [deg] (default: the feed's fill angle, fem.dpc.inlet_face fill)")
    ap.add_argument("--outlet", choices=("traction_free", "roll_speed"), default=None)
    ap.add_argument("--density-floor", type=float, default=None,
                    help="the density below which shear does not dilate the powder (0: none; negative: the feed density)")
    ap.add_argument("--floor-fade", type=float, default=None,
                    help="the shear side's dilatancy fades in from the floor over this density range")
    ap.add_argument("--inlet-pressure", type=float, default=None,
                    help="isotropic pressure of the inflowing powder and the initial state [Pa]")
    ap.add_argument("--inlet", choices=INLET_MODES, default=None,
                    help="flux: the feed flux held, the velocity profile free under a uniform feed pressure; "
                         "velocity: the feed's axial velocity prescribed")
    ap.add_argument("--restart-from", type=Path, default=None,
                    help="start from the last state of another run on the same mesh (its --out)")
    ap.add_argument("--carry-order", type=int, choices=(1, 2), default=None,
                    help="upwind order of carrying the stress and plastic density (2: linear reconstruction)")
    a = ap.parse_args(argv)
    dpc = {"max_steps": a.steps, "cfl": a.cfl, "newton_tolerance": a.newton_tol, "jacobian_elastic": a.jacobian_elastic,
           "inlet_angle_deg": a.inlet_angle, "density_floor": a.density_floor, "floor_fade": a.floor_fade,
           "inlet_pressure": a.inlet_pressure, "inlet": a.inlet, "carry_order": a.carry_order,
           "inlet_face": "fixed" if a.inlet_angle is not None else None}   # an angle given is the face
    fem = {"output": {"spinup_vtk_every": a.vtk_every}, "solver": {"slip_regularization": a.slip_regularization},
           "friction_roll": a.roll_friction, "outlet": a.outlet}
    fem["solver"] = {k: v for k, v in fem["solver"].items() if v is not None}
    cfg = bench_config(a.feed_velocity, tuple(a.mesh), {k: v for k, v in dpc.items() if v is not None},
                       {k: v for k, v in fem.items() if v is not None})
    s = run(a.out, cfg, a.prefill, a.jacobian_check_step, a.harden_above, a.restart_from)
    print(json.dumps({k: s[k] for k in (*REPORTED, "stopped", "jacobian_check") if k in s}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
