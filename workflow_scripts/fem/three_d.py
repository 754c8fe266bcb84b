"""3-D FEM compaction stage (fem.dimension = 3; docs/method.md §6).

Runs ``freefem/compaction3d/compaction3d.edp``: the powder between the inlet plane z1 and the
narrowest gap z4 over the full width (no symmetry plane), bounded by the chamber walls (top/bottom
y = ±w/2 up to z2, side walls tapering from x = ±w/2 at z1 to the cheek plates at z2), the two
roll surfaces and the cheek plates x = ±w_R/2. Same formulation as the plane-strain stage
(``workflow_scripts.fem.plane_strain``, "barotropic cap" flow; headers of freefem/compaction3d/*.idp),
same steps: a-priori mass balance (3-D: ρ_gap·ωR·g·w_R = ρ_in·∫v_z dA), ``params.idp`` from the
validated config and the DPC material, FreeFEM, checked raw tables converted to the stage outputs.
``fem.model: dpc`` runs the elastoplastic model instead (``freefem/fem/three_d/elastoplastic3d.edp``,
its parameters from :mod:`workflow_scripts.fem.elastoplastic`): the region between the rolls from
the inlet face at ``fem.dpc.inlet_angle_deg``, P1 velocity, the same output tables (``roll_profile``
per roll vertex, ``gap.csv`` per vertex column as the hat-weighted mean over the gap), summary keys
of the plane-strain elastoplastic model plus the edge columns' feed pressures and the cheek force.

Outputs (same files and columns as the 2-D stage, plus what 3-D adds):

* ``gap.csv``: time, x, rho, p_top, p_bottom — one row per gap-line vertex column x across the
  width (x = the mesh's vertex columns, inlet_nx of them from −w_R/2 to w_R/2); rho(x) is the
  y-average over the gap of the nodal (lumped-projection) density, p_top/p_bottom the roll contact
  pressure at the gap line;
* ``roll_profile.csv``: time, roll, x, angle_deg, pressure, shear — DECISION: every vertex column x
  (not only the mid-width line), so the pressure along the roll angle is available across the width;
  the 2-D columns are all there, ``x`` is added;
* ``mass_flux.csv``: time, mass_in, mass_out [kg/s, whole width];
* ``summary.json``: the 2-D keys (force/torque per width = total / w_R; mass fluxes "per m" are the
  whole-width fluxes / w_R so the keys keep their units) plus roll_force_N, roll_torque_N_m,
  mass_in_kg_per_s, mass_out_kg_per_s, tetrahedra, velocity_element;
* ``vtk/step_NNNN.vtu`` snapshots for ParaView.

Standalone::

    python -m workflow_scripts.fem.solve --scene uniform-feed-3d --inlet results/uniform-feed-3d/inlet/inlet_velocity.txt \\
        --out results/uniform-feed-3d/fem
"""
import shutil
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from workflow_scripts.common.atomic import write_text_atomic
from workflow_scripts.common.freefem import FREEFEM_DIR, write_params_idp
from workflow_scripts.feed.inlet_field import (
    read_inlet_velocity,
    require_config_inlet_nodes,
)
from workflow_scripts.fem import elastoplastic
from workflow_scripts.fem.balance import check_feed, physical_time_step
from workflow_scripts.fem.plane_strain import (
    FemError,
    _read_info,
    check_material_range,
    check_recorded_run,
    compaction_model,
    dpc_face_config,
    end_of_gross_slip,
    fem_material,
    fem_parameters,
    material_parameters,
    material_range_record,
    neutral_angle,
    recorded_periods,
    roll_force_torque,
    run_fem_script,
    solver_parameters,
    solver_record,
    transient_parameters,
    write_stage_tables,
)

SCRIPT_3D = FREEFEM_DIR / "fem" / "three_d" / "compaction3d.edp"
VELOCITY_ELEMENTS = ("P1", "P1b", "P2")
# Volume quadrature per velocity element: the momentum integrands are P0 coefficients times products
# of two velocity gradients, polynomials of degree 2 for P2 (qfV2, 4 points, exact) and 0 for P1;
# P1b's bubble gradients make degree 6, which no FreeFEM tetrahedron rule integrates exactly, so it
# keeps the default qfV5 (14 points). Measured (tapered test mesh, 8 spin-up steps): identical
# iterates to all printed digits, matrix assembly 16.3 -> 13.2 s, right-hand side 3.5 -> 1.0 s.
VOLUME_QUADRATURE = {"P1": "qfV1", "P1b": "qfV5", "P2": "qfV2"}


# ------------------------------------------------------------------------------- parameters
def fem3d_parameters(cfg: Mapping, inlet_file: str | Path) -> dict:
    """FreeFEM parameters of the 3-D solver (names as in freefem/compaction3d/*.idp, SI units).

    The plane-strain set (fem_stage.fem_parameters: same formulation, same keys) plus the width
    direction: inletNx inlet nodes across x, cheek plates at x = ±cheekHalf = ±w_R/2.
    """
    p = fem_parameters(cfg, inlet_file)
    mesh = cfg["fem"]["mesh"]
    nx = int(mesh["inlet_nx"])
    if nx < 2:
        raise ValueError(f"fem.mesh.inlet_nx = {nx}: must be >= 2")
    cheek = 0.5 * float(cfg["geometry"]["rolls"]["width"])
    if not 0 < cheek <= p["chamberHalf"]:
        raise ValueError(f"geometry.rolls.width = {2 * cheek} m: must be in (0, geometry.chamber.side = "
                         f"{2 * p['chamberHalf']} m] (the side walls taper from the chamber to the cheek plates)")
    p["inletNx"] = nx
    p["cheekHalf"] = cheek
    # Mazor §2.4: Coulomb friction on the rolls and the cheek plates (muWall in 3-D); the chamber walls
    # (top/bottom y = ±w/2 and the tapered side walls, z1..z2) take fem.friction_chamber (default 0,
    # config/config.yaml has the measurements behind it)
    p["muWall"] = float(cfg["fem"]["friction_cheek"])
    p["muChamber"] = float(cfg["fem"]["friction_chamber"])
    # 3-D solver cost knobs (config/config.yaml has the measurements): the frozen-matrix Picard map,
    # the first spin-up step and the looser Picard tolerance far from the steady state
    solver, tcfg = cfg["fem"]["solver"], cfg["fem"]["time"]
    p["frozenContraction"] = float(solver["frozen_matrix_contraction"])
    p["spinupFarNlTol"] = float(solver["spinup_far_tolerance"])
    p["spinupFarImbalance"] = float(tcfg["spinup_far_imbalance"])
    p["spinupFirstStep"] = float(tcfg["spinup_first_step"])
    p["spinupVtkEvery"] = int(cfg["fem"]["output"]["spinup_vtk_every"])
    return p


def velocity_element(cfg: Mapping) -> str:
    """Velocity finite element of the 3-D solver (fem.mesh.velocity_element_3d, default P2)."""
    el = str(cfg["fem"]["mesh"]["velocity_element_3d"])
    if el not in VELOCITY_ELEMENTS:
        raise ValueError(f"fem.mesh.velocity_element_3d = {el!r}: must be one of {', '.join(VELOCITY_ELEMENTS)}")
    return el


def write_element_idp(path: Path, element: str) -> Path:
    """The velocity element and its volume quadrature as FreeFEM macros (needed at parse time, so
    not params.idp values)."""
    if element not in VELOCITY_ELEMENTS:
        raise ValueError(f"velocity element {element!r}: must be one of {VELOCITY_ELEMENTS}")
    return write_text_atomic(path, "// written by rollsim (workflow_scripts/fem/three_d.py); do not edit\n"
                             f"macro VelocityFE {element} //\nmacro VelocityQuadrature {VOLUME_QUADRATURE[element]} //\n")


# -------------------------------------------------------------------------- post-processing
def gap_profile(gap_raw: pd.DataFrame) -> pd.DataFrame:
    """Across-width density at the gap: for every (step, x) column the trapezoidal mean over y of
    the nodal density [-]; returns columns step, time, x, rho."""
    rows = []
    for (step, t, x), g in gap_raw.groupby(["step", "time", "x"], sort=True):
        g = g.sort_values("y")
        y, r = g["y"].to_numpy(), g["rho"].to_numpy()
        rows.append({"step": step, "time": t, "x": x,
                     "rho": float(np.trapezoid(r, y) / (y[-1] - y[0])) if len(y) > 1 else float(r[0])})
    return pd.DataFrame(rows)


def width_integral(x: np.ndarray, values: np.ndarray) -> float:
    """∫ values dx across the roll width (trapezoidal rule on the vertex columns) [unit · m]."""
    order = np.argsort(x)
    return float(np.trapezoid(np.asarray(values, float)[order], np.asarray(x, float)[order]))


def convert_outputs(run_dir: Path, out_dir: Path, params: Mapping, balance: Mapping,
                    wall_seconds: float, element: str, threshold: float = 0.95, model: str = "barotropic") -> dict:
    """Check FreeFEM's raw tables and write the stage outputs; returns the summary."""
    steps = pd.read_csv(run_dir / "steps.csv")
    roll = pd.read_csv(run_dir / "roll_raw.csv")
    gap_raw = pd.read_csv(run_dir / "gap_raw.csv")
    info = _read_info(run_dir / "info.txt")
    for name, df in (("steps.csv", steps), ("roll_raw.csv", roll), ("gap_raw.csv", gap_raw)):
        num = df.select_dtypes("number")
        if num.isna().any().any() or not np.isfinite(num.to_numpy()).all():
            raise FemError(f"{run_dir / name}: NaN or inf in the FEM output")
    rec = steps[steps["phase"] == "record"]
    expected = 1 if int(params.get("steadyOnly", 0)) else int(params["nRecord"])
    if len(rec) != expected:
        raise FemError(f"FEM wrote {len(rec)} recorded steps, expected {expected}")
    width = 2.0 * float(params["cheekHalf"])

    rho_x = gap_profile(gap_raw)
    gap_rows, prof_rows = [], []
    nip, neutral, force, torque = [], [], [], []
    for (step, t), grp in roll.groupby(["step", "time"], sort=True):
        per_side = {}
        for side, g in grp.groupby("roll"):
            f_x, m_x, xs = [], [], []
            for x, gx in g.groupby("x", sort=True):
                gx = gx.sort_values("angle_deg")
                per_side.setdefault(side, {})[x] = float(gx["pressure"].iloc[0])
                nip.append(end_of_gross_slip(gx["angle_deg"], gx["shear"], gx["pressure"], params["muRoll"], threshold))
                neutral.append(neutral_angle(gx["angle_deg"], gx["shear"]))
                f, m = roll_force_torque(gx["angle_deg"], gx["pressure"], gx["shear"], params["rollRadius"])
                f_x.append(f); m_x.append(m); xs.append(x)
            force.append(width_integral(np.array(xs), np.array(f_x)))    # N over the width
            torque.append(width_integral(np.array(xs), np.array(m_x)))   # N m
            prof_rows.append(g.assign(time=t)[["time", "roll", "x", "angle_deg", "pressure", "shear"]])
        rx = rho_x[rho_x["step"] == step]
        for _, r in rx.iterrows():
            x = r["x"]
            gap_rows.append({"time": t, "x": x, "rho": r["rho"],
                             "p_top": per_side.get("top", {}).get(x, np.nan),
                             "p_bottom": per_side.get("bottom", {}).get(x, np.nan)})
    gap = pd.DataFrame(gap_rows)
    if gap.isna().any().any():
        raise FemError(f"{run_dir}: gap-line vertices without a roll-pressure vertex (mesh columns do not match)")
    profile = pd.concat(prof_rows, ignore_index=True)
    mass = rec[["time", "mass_in", "mass_out"]].reset_index(drop=True)

    m_in, m_out = float(mass["mass_in"].mean()), float(mass["mass_out"].mean())
    step_imbalance = (mass["mass_in"] - mass["mass_out"]).abs() / mass["mass_in"]
    spin = steps[steps["phase"] == "spinup"]
    rec_gap = rec["gap_density"].to_numpy(float)
    summary = {
        "dimension": 3,
        "model": model,
        "velocity_element": element,
        "peak_pressure_Pa": float(profile["pressure"].max()),
        # section mean of -sigma_yy at the narrowest gap, mean over the recorded steps: the
        # refinement measure of the peak (the pointwise maximum carries element-scale noise, output.idp)
        "gap_pressure_Pa": float(rec["gap_pressure"].mean()),
        "nip_angle_deg": float(np.nanmean(nip)) if np.isfinite(nip).any() else None,
        "neutral_angle_deg": float(np.mean(neutral)),
        "gap_density": float(rec_gap.mean()),   # exact face mean over g x w_R, from FreeFEM
        "gap_density_mass_balance": float(balance["gap_density_required"]),
        "roll_force_N": float(np.mean(force)),
        "roll_torque_N_m": float(np.mean(torque)),
        "roll_force_per_width_N_per_m": float(np.mean(force)) / width,
        "roll_torque_per_width_N": float(np.mean(torque)) / width,
        "mass_in_kg_per_s": m_in,
        "mass_out_kg_per_s": m_out,
        "mass_in_kg_per_s_per_m": m_in / width,
        "mass_out_kg_per_s_per_m": m_out / width,
        "mass_relative_difference": abs(m_in - m_out) / m_in,
        "max_step_mass_relative_difference": float(step_imbalance.max()),
        "gap_density_drift": float(rec_gap.max() - rec_gap.min()),
        "tetrahedra": int(info["tetrahedra"]),
        **recorded_periods(rec, params.get("stepsPerPeriod", 1) if int(params.get("nTransientMax", 0)) > 0 else 1),
        **solver_record(info, rec, spin, wall_seconds, balance),
        **material_range_record(info, gap["rho"], params),
        **(elastoplastic.elastoplastic_summary(info, steps, params) if model == "dpc" else {}),
    }
    if model == "dpc":   # the inlet columns' feed pressure at the two cheek plates, the cheek plates' load
        summary.update({"feed_pressure_left_Pa": float(info["feed_pressure_left"]),
                        "feed_pressure_right_Pa": float(info["feed_pressure_right"]),
                        "cheek_force_N": float(info["cheek_force"]),
                        # physical steps whose Newton iteration converged only cut into substeps
                        "cut_steps": int(info.get("cut_steps", 0)), "cut_substeps": int(info.get("cut_substeps", 0))})
    write_stage_tables(out_dir, gap, profile, mass, summary, steps)
    return summary


# ------------------------------------------------------------------------------------- run
def run_fem3d(cfg: Mapping, inlet_file: str | Path, out_dir: str | Path, log: str | Path | None = None,
              echo: bool = False, require_steady: bool = True, extra_params: Mapping | None = None) -> dict:
    """Mass-balance check, FreeFEM 3-D run and output conversion; returns the summary.

    Same contract as :func:`workflow_scripts.fem.plane_strain.run_fem2d` (signature, outputs,
    refusals). ``fem.model`` chooses the compaction model: ``barotropic`` (compaction3d.edp, the
    chamber from z1) or ``dpc``, the elastoplastic DPC on the region between the rolls
    (elastoplastic3d.edp). ``extra_params`` (development benches) overrides FreeFEM parameters.
    """
    dim = int(cfg["fem"]["dimension"])
    if dim != 3:
        raise FemError(f"fem.dimension = {dim}: run_fem3d is the 3-D solver (fem.solve.run_fem dispatches by dimension)")
    out_dir = Path(out_dir)
    nodes, times, vz, period = read_inlet_velocity(inlet_file)
    try:
        require_config_inlet_nodes(cfg, nodes, str(inlet_file), dimension=3)
    except ValueError as exc:
        raise FemError(str(exc)) from None
    balance = check_feed(cfg, nodes, times, vz, period, dimension=3,   # raises FeedRejected
                         time_step=physical_time_step(cfg))
    model = compaction_model(cfg["fem"])
    if model == "dpc":   # (a refused face leaves the previous run in place)
        cfg = dpc_face_config(cfg, balance)
    run_dir = out_dir / "run"
    if run_dir.exists():
        shutil.rmtree(run_dir)
    (run_dir / "vtk").mkdir(parents=True)
    if model == "dpc":   # the elastoplastic model on the region between the rolls (velocity P1)
        params = solver_parameters(cfg, inlet_file, vz, period, fem_material(cfg))
        params.update(elastoplastic.elastoplastic_parameters(cfg))
        params.update(elastoplastic.three_d_parameters(cfg, nodes, times, vz, period, run_dir))
        script, element = FREEFEM_DIR / "fem" / elastoplastic.SCRIPT_3D, "P1"
    else:
        params = fem3d_parameters(cfg, inlet_file)
        params.update(transient_parameters(cfg, vz, period))
        params.update(material_parameters(cfg))
        script, element = SCRIPT_3D, velocity_element(cfg)
        write_element_idp(run_dir / "velocity_element.idp", element)
    if cfg["fem"]["time"]["prefill_nip"]:
        params["rhoInitialGap"] = float(balance["gap_density_required"])
    params.update(extra_params or {})
    write_params_idp(run_dir / "params.idp", params, header=f"rollsim 3-D FEM, scene {cfg.get('scene', '?')}")
    wall = run_fem_script(script, run_dir, log, echo, cfg, label="3-D FEM")
    threshold = float(cfg["fem"]["output"]["slip_threshold"])
    summary = convert_outputs(run_dir, out_dir, params, balance, wall, element, threshold, model)
    vtk_out = out_dir / "vtk"
    if vtk_out.exists():
        shutil.rmtree(vtk_out)
    shutil.copytree(run_dir / "vtk", vtk_out)
    if require_steady:
        try:
            check_recorded_run(cfg, summary, params, vz, run_dir, label="3-D FEM")
        except FemError as exc:
            raise FemError(f"{exc}{overfeed_hint(summary, balance)}") from None
    check_material_range(summary, run_dir, label="3-D FEM")
    return summary


# Measured (5 x 7 x 8 mesh, cheek friction 0.4, wall-friction cap at the mean stress,
# README "3-D feed limit"): the spin-up settles at a mean inlet speed / roll surface speed of 0.076
# (uniform feed, 86 steps); at 0.080 (the demo DEM feed at 30 rpm) a feed-zone cell at the taper /
# cheek-plate junction keeps reaching rho = 1, density steps are rejected and the gap state
# limit-cycles. Frictionless cheek plates settle at 0.076 in 38 steps.
FEED_TO_ROLL_SPEED_MEASURED = {"settles": 0.076, "limit_cycles": 0.080}


def overfeed_hint(summary: Mapping, balance: Mapping) -> str:
    """Extra text for a 3-D spin-up that did not settle after rejected density steps: the feed may
    be more than the rolls draw through the tapered chamber against the cheek-plate friction."""
    ratio = balance.get("feed_to_roll_speed")
    if summary.get("spinup_converged", True) or not summary.get("spinup_rejected_steps") or ratio is None:
        return ""
    lim = FEED_TO_ROLL_SPEED_MEASURED
    return (f" The spin-up rejected {summary['spinup_rejected_steps']} density steps (a cell would leave "
            f"(0, 1)) at a mean inlet speed / roll surface speed of {ratio:.3f}; on the 5 x 7 x 8 tapered "
            f"chamber with fem.friction_cheek 0.4 the spin-up settled up to {lim['settles']} and "
            f"limit-cycled from {lim['limit_cycles']} (README, 3-D feed limit): raise operation.roll_rpm "
            f"(and lower geometry.rolls.gap to keep the gap density) or lower the feed.")
