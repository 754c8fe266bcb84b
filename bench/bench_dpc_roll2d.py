"""Development bench: the elastoplastic DPC in the plane-strain roll FEM (bench/dpc_roll2d.edp).

Runs the pseudo-time case on the uniform-feed scene and writes one row per step (Newton
iterations, last relative update, mass in and out, gap density and pressure, largest plastic
density, plastic cells, largest density rate, seconds, cells whose update needed substeps, cells
whose dilatancy the density floor reduces, smallest plastic density, feed pressure) to ``steps.csv`` and the run's summary to
``summary.json`` in --out. Not a workflow stage; docs/development.md has what it measured.

    python bench/bench_dpc_roll2d.py --out results/bench/dpc_roll2d
    python bench/bench_dpc_roll2d.py --feed-velocity 0.00244 --prefill 0.7 --steps 300
    python bench/bench_dpc_roll2d.py --steps 3 --jacobian-check-step 3    # residual vs its Jacobian
    python bench/bench_dpc_roll2d.py --inlet-angle 30                     # inlet between the rolls
    python bench/bench_dpc_roll2d.py --outlet roll_speed                  # exit at the roll speed
    python bench/bench_dpc_roll2d.py --inlet-angle 30 --density-floor -1  # no dilation below the feed
    python bench/bench_dpc_roll2d.py --inlet-angle 30 --inlet-pressure 2e4 # powder fed at 20 kPa
    python bench/bench_dpc_roll2d.py --inlet-angle 30 --inlet flux        # flux held, feed pressure free
"""
import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from workflow_scripts.common.config import load_config, scene_path  # noqa: E402
from workflow_scripts.common.freefem import run_freefem, write_params_idp  # noqa: E402
from workflow_scripts.feed.inlet_field import make_feed, write_inlet_velocity  # noqa: E402
from workflow_scripts.fem.balance import check_feed  # noqa: E402
from workflow_scripts.fem.plane_strain import (  # noqa: E402
    end_of_gross_slip,
    fem_parameters,
    material_parameters,
    neutral_angle,
    roll_force_torque,
)

SCRIPT = REPO / "bench" / "dpc_roll2d.edp"
INLET_MODES = ("velocity", "flux")
STEP_COLUMNS = ["step", "newton_iterations", "relative_update", "mass_in", "mass_out", "gap_density",
                "gap_pressure", "plastic_density_max", "plastic_cells", "density_rate_max", "seconds",
                "substepped_cells", "faded_cells", "plastic_density_min", "feed_pressure"]


def between_rolls_inlet(cfg, angle_deg: float) -> dict:
    """Axial position [m] and half height [m] of an inlet face at roll angle ``angle_deg`` from the gap."""
    geo = cfg["geometry"]
    radius = 0.5 * float(geo["rolls"]["diameter"])
    theta = math.radians(angle_deg)
    z_inlet = float(geo["rolls"]["center_z"]) - radius * math.sin(theta)
    half = radius + 0.5 * float(geo["rolls"]["gap"]) - radius * math.cos(theta)
    if half >= 0.5 * float(geo["chamber"]["side"]):
        raise ValueError(f"--inlet-angle {angle_deg}: the face lies upstream of where the rolls meet the chamber")
    return {"zInlet": z_inlet, "inletHalf": half}


def run(out: Path, feed_velocity: float, inlet_ny: int, n_axial: int, steps: int, cfl: float,
        prefill: float, newton_tol: float, jacobian_elastic: float, jacobian_check_step: int,
        slip_regularization: float, vtk_every: int, harden_above: bool = False,
        roll_friction: float | None = None, friction_arc_deg: float = 0.0, inlet_angle_deg: float = 0.0,
        outlet: str = "traction_free", density_floor: float = 0.0, inlet_pressure: float = 0.0,
        inlet_mode: str = "velocity", floor_fade: float = 0.05, restart_from: Path | None = None,
        friction_ramp: int = 0) -> dict:
    cfg = load_config(scene_path("uniform-feed"), {
        "feed": {"uniform_velocity": feed_velocity},
        "fem": {"mesh": {"inlet_ny": inlet_ny, "n_axial": n_axial},
                "solver": {"slip_regularization": slip_regularization}, "outlet": outlet,
                **({"friction_roll": roll_friction} if roll_friction is not None else {})}})
    out.mkdir(parents=True, exist_ok=True)
    (out / "vtk").mkdir(exist_ok=True)
    nodes, times, vz, period, _meta = make_feed(cfg)
    balance = check_feed(cfg, nodes, times, vz, period, dimension=2)
    inlet_face = {}
    if inlet_angle_deg > 0:
        # the region between the rolls only: the inlet face at roll angle inlet_angle_deg spans the
        # roll surfaces; the same flow per width enters it (v scaled by the face heights' ratio)
        inlet_face = between_rolls_inlet(cfg, inlet_angle_deg)
        half = inlet_face["inletHalf"]
        nodes = np.column_stack([np.zeros(inlet_ny), np.linspace(-half, half, inlet_ny)])
        vz = vz * (0.5 * float(cfg["geometry"]["chamber"]["side"]) / half)
    inlet = write_inlet_velocity(out / "inlet_velocity.txt", nodes, times, vz, period)
    params = fem_parameters(cfg, inlet)
    if inlet_face:
        params["zInlet"] = inlet_face["zInlet"]
    params.update(material_parameters(cfg))
    # the return's density floor: a number, or negative for the inlet (poured) density
    params["dpcDensityFloor"] = params["rhoInlet"] if density_floor < 0 else density_floor
    params["dpcFloorFade"] = floor_fade
    params.update({"nSpinupMax": steps, "rhoInitialGap": prefill, "vtkEvery": vtk_every,
                   "dpcRollCfl": cfl, "dpcRollNewtonTol": newton_tol,
                   "dpcRollJacobianElastic": jacobian_elastic,
                   "dpcRollJacobianCheckStep": jacobian_check_step, "dpcRollHardenAbove": int(harden_above),
                   "dpcRollFrictionArcDeg": friction_arc_deg, "dpcRollInletPressure": inlet_pressure,
                   "dpcRollInletMode": INLET_MODES.index(inlet_mode), "dpcRollFrictionRamp": friction_ramp,
                   "dpcRollRestartDir": str(Path(restart_from).resolve()) if restart_from else ""})
    write_params_idp(out / "params.idp", params, header="bench/bench_dpc_roll2d.py")
    text = run_freefem(SCRIPT, out, log=out / "freefem.log")
    rows = [line.split()[1:] for line in text.splitlines() if line.startswith("step ")]
    table = pd.DataFrame([[float(v) for v in r] for r in rows], columns=STEP_COLUMNS)
    table.to_csv(out / "steps.csv", index=False)
    check = [tuple(map(float, line.split()[1:3])) for line in text.splitlines() if line.startswith("jacobian_check")]
    stopped = [line for line in text.splitlines() if line.startswith(("stopped", "density_left_range"))]
    summary = {
        "feed_velocity": feed_velocity, "mesh": [inlet_ny, n_axial], "cfl": cfl, "prefill": prefill,
        "harden_above_range": bool(harden_above), "roll_friction": float(cfg["fem"]["friction_roll"]),
        "friction_arc_deg": friction_arc_deg, "inlet_angle_deg": inlet_angle_deg, **inlet_face, "outlet": outlet,
        "density_floor": params["dpcDensityFloor"], "floor_fade": floor_fade, "inlet_pressure": inlet_pressure, "inlet_mode": inlet_mode,
        "restart_from": str(restart_from) if restart_from else None, "friction_ramp": friction_ramp,
        "gap_density_balance": float(balance["gap_density_required"]),
        "steps_run": int(len(table)), "steps_requested": steps,
        "steps_newton_converged": int((table["relative_update"] < newton_tol).sum()),
        "last": table.iloc[-1].to_dict() if len(table) else {},
        "stopped": stopped, "jacobian_check": check,
    }
    summary["roll"] = roll_summary(out / "roll_profile.csv", float(cfg["fem"]["friction_roll"]), params["rollRadius"])
    summary["final_state"] = final_state(out / "vtk" / "final.vtu", float(cfg["geometry"]["rolls"]["center_z"]),
                                         float(cfg["geometry"]["rolls"]["gap"]))
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def roll_summary(profile_csv: Path, mu: float, radius: float) -> dict:
    """Peak roll pressure [Pa], nip and neutral angle [deg], separating force [N/m] and torque [N]
    per unit width of the last state, each the mean over the two rolls, with the workflow's
    definitions (workflow_scripts.fem.plane_strain)."""
    prof = pd.read_csv(profile_csv)
    rows = []
    for _side, g in prof.groupby("roll"):
        g = g.sort_values("angle_deg")
        force, torque = roll_force_torque(g["angle_deg"], g["pressure"], g["shear"], radius)
        rows.append({"peak_pressure_Pa": float(g["pressure"].max()),
                     "nip_angle_deg": end_of_gross_slip(g["angle_deg"], g["shear"], g["pressure"], mu),
                     "neutral_angle_deg": neutral_angle(g["angle_deg"], g["shear"]),
                     "roll_force_per_width_N_per_m": force, "roll_torque_per_width_N": torque})
    return pd.DataFrame(rows).mean().to_dict()


def final_state(vtu: Path, z_gap: float, gap: float) -> dict:
    """Where the last state is densest and loosest, and its centreline density ahead of the gap."""
    import meshio

    mesh = meshio.read(vtu)
    cells = mesh.cells[0].data
    centre = mesh.points[cells].mean(axis=1)[:, :2]
    rho = np.asarray(mesh.cell_data["relative_density"][0], float).ravel()
    hi, lo = int(np.argmax(rho)), int(np.argmin(rho))
    near_axis = np.abs(centre[:, 1]) < 0.4 * gap      # cells within 0.4 gap widths of the axis
    order = np.argsort(centre[near_axis, 0])
    return {
        "density_max": float(rho[hi]), "density_max_at_mm_before_gap": 1e3 * float(z_gap - centre[hi, 0]),
        "density_max_at_y_mm": 1e3 * float(centre[hi, 1]),
        "density_min": float(rho[lo]), "density_min_at_mm_before_gap": 1e3 * float(z_gap - centre[lo, 0]),
        "density_min_at_y_mm": 1e3 * float(centre[lo, 1]),
        "centreline_mm_before_gap": (1e3 * (z_gap - centre[near_axis, 0][order])).round(2).tolist(),
        "centreline_density": rho[near_axis][order].round(4).tolist(),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO / "results" / "bench" / "dpc_roll2d")
    ap.add_argument("--feed-velocity", type=float, default=0.002, help="uniform inlet velocity [m/s]")
    ap.add_argument("--mesh", type=int, nargs=2, default=(11, 16), metavar=("INLET_NY", "N_AXIAL"))
    ap.add_argument("--steps", type=int, default=200, help="pseudo-time steps")
    ap.add_argument("--cfl", type=float, default=0.1, help="cell transits per local pseudo-time step")
    ap.add_argument("--prefill", type=float, default=0.0,
                    help="start the nip at this gap density (stick-zone mass balance); 0: at the inlet density")
    ap.add_argument("--newton-tol", type=float, default=1e-6, help="relative velocity update that ends Newton")
    ap.add_argument("--jacobian-elastic", type=float, default=1e-3,
                    help="fraction of the elastic stiffness added to the Jacobian (not to the residual)")
    ap.add_argument("--jacobian-check-step", type=int, default=0, help="step whose 3rd Newton iterate is checked")
    ap.add_argument("--slip-regularization", type=float, default=0.01, help="fraction of the roll speed")
    ap.add_argument("--vtk-every", type=int, default=0)
    ap.add_argument("--roll-friction", type=float, default=None, help="Coulomb coefficient on the rolls (scene's by default)")
    ap.add_argument("--friction-arc", type=float, default=0.0,
                    help="roll friction only within this angle of the gap [deg] (0: the whole arc)")
    ap.add_argument("--harden-above", action="store_true",
                    help="p_b and d keep hardening above the calibrated density range (power law of p_b's end slope)")
    ap.add_argument("--inlet-angle", type=float, default=0.0,
                    help="inlet face between the rolls at this roll angle from the gap [deg] (0: the chamber section at z1)")
    ap.add_argument("--outlet", choices=("traction_free", "roll_speed"), default="traction_free",
                    help="outlet at the narrowest gap: traction-free, or the axial velocity at the roll speed")
    ap.add_argument("--density-floor", type=float, default=0.0,
                    help="the density below which shear does not dilate the powder (0: none; negative: the inlet density)")
    ap.add_argument("--floor-fade", type=float, default=0.05,
                    help="the shear side's dilatancy fades in from the floor over this density range")
    ap.add_argument("--inlet-pressure", type=float, default=0.0,
                    help="isotropic feed pressure of the inflowing powder and the initial state [Pa]")
    ap.add_argument("--inlet", choices=INLET_MODES, default="velocity",
                    help="velocity: the feed's axial velocity prescribed; flux: the feed flux held, the "
                         "velocity profile free, a uniform feed pressure its multiplier")
    ap.add_argument("--restart-from", type=Path, default=None,
                    help="start from the last state of another run (its --out); on another mesh it is "
                         "interpolated and returned onto the surface (from 11 x 16 onto 16 x 24 the first "
                         "steps still fail: use it to continue a run on its own mesh)")
    ap.add_argument("--friction-ramp", type=int, default=0,
                    help="ramp the roll friction up linearly over this many first steps (0: full from the start)")
    a = ap.parse_args(argv)
    s = run(a.out, a.feed_velocity, a.mesh[0], a.mesh[1], a.steps, a.cfl, a.prefill, a.newton_tol,
            a.jacobian_elastic, a.jacobian_check_step, a.slip_regularization, a.vtk_every, a.harden_above,
            a.roll_friction, a.friction_arc, a.inlet_angle, a.outlet,
            a.density_floor, a.inlet_pressure, a.inlet, a.floor_fade, a.restart_from, a.friction_ramp)
    print(json.dumps(s, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
