"""FEM compaction stage: parameters for FreeFEM, the run, and the checked output tables (docs/method.md §6).

Plane strain (fem.dimension = 2) runs ``freefem/plane_strain/compaction2d.edp`` in the (y, z)
section normal to the roll axis; fem.dimension = 3 hands over to the 3-D solver
(workflow_scripts.fem.three_d, freefem/compaction3d, same contract). Steps:

1. the a-priori mass balance (workflow_scripts.fem.balance) refuses a feed the rolls cannot take
   or that starves them, before anything is solved;
2. ``params.idp`` is written into the run directory from the validated config plus the DPC
   material (workflow_scripts.materials.dpc.material_freefem_params), and FreeFEM runs there;
3. the raw tables FreeFEM writes are checked (NaN, shapes, convergence) and converted to
   ``gap.csv``, ``roll_profile.csv``, ``mass_flux.csv`` and ``summary.json`` in the output folder,
   with ``vtk/*.vtu`` snapshots.

Formulation (DECISION, docs/method.md §6 allows either): semi-implicit "barotropic cap" flow. The mean
stress is the DPC cap at the current density and von Mises stress, pCap(rho, q) (Mazor Eq. 4); the
deviatoric stress is non-dilatant viscoplastic with the cap's largest shear strength B' X(rho);
each step adds the implicit volumetric term dt K_t (div u - div u^n), K_t = rho dp_b/drho, which
vanishes at a steady state (so the steady state does not depend on dt). Coulomb friction uses the
penalty contact reaction. Anderson-accelerated Picard per step, implicit conservative upwind
density transport, spin-up in pseudo-time with local steps (half a cell transit each,
fem.time.spinup_cfl: at CFL 1 the high-density nip kept oscillating) to the steady state
of the period-mean feed, then the recorded run in physical time (fem.time.mode periodic). A feed
with more than one distinct phase first runs transient screw periods with the periodic inlet until
the gap density and pressure repeat from period to period (fem.time.periodic_tolerance, at most
fem.time.max_transient_periods; transient_parameters); a one-phase feed settles under the mean feed.
Physical-time behaviour (measured on the uniform feed): near the rolls' capacity
(rho_gap 0.76) the recorded run stays at the spun-up steady state; for under-fed rolls (rho_gap 0.57,
the feed zone dilated below the inlet density) it drifts away, faster with a smaller time step, i.e.
the model's state itself is unstable in physical time there (not a time-step error). Details and the
remaining decisions are in the .idp files' headers (freefem/plane_strain/flowrule.idp, forms.idp).

Standalone::

    python -m workflow_scripts.fem.solve --scene uniform-feed --inlet results/uniform-feed/inlet/inlet_velocity.txt \
        --out results/uniform-feed/fem
"""
import math
import shutil
import sys
import time
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from workflow_scripts.common.atomic import (
    write_csv_atomic,
    write_json_atomic,
    write_parquet_atomic,
)
from workflow_scripts.common.config import REPO_ROOT
from workflow_scripts.common.freefem import FREEFEM_DIR, FreeFemError, run_freefem, write_params_idp
from workflow_scripts.feed.inlet_field import (
    read_inlet_velocity,
    require_config_inlet_nodes,
    screw_period,
)
from workflow_scripts.fem import elastoplastic
from workflow_scripts.fem.balance import check_feed, physical_time_step
from workflow_scripts.materials.dpc import load_material, material_freefem_params

SCRIPT_2D = FREEFEM_DIR / "fem" / "plane_strain" / "compaction2d.edp"


class FemError(RuntimeError):
    """The FEM run finished but its results fail a check."""


# ------------------------------------------------------------------------------- parameters
def cap_flow_rule(fem: Mapping) -> str:
    """fem.cap_flow_rule, or the per-dimension choice when it is absent (associated in 3-D, corner in
    plane strain; config/config.yaml has the measurements behind it)."""
    return fem.get("cap_flow_rule") or ("associated" if int(fem["dimension"]) == 3 else "corner")


def compaction_model(fem: Mapping) -> str:
    """fem.model: barotropic (the default) or dpc (elastoplastic, plane strain, steady)."""
    return fem.get("model") or "barotropic"


def fem_parameters(cfg: Mapping, inlet_file: str | Path) -> dict:
    """FreeFEM parameters (names as in freefem/plane_strain/*.idp, SI units) from a validated config."""
    fem = cfg["fem"]
    geo = cfg["geometry"]
    mesh = fem["mesh"]
    tcfg = fem["time"]
    solver = fem["solver"]
    out = fem["output"]
    step = float(tcfg["step"])
    mode = tcfg["mode"]
    if mode not in ("steady", "periodic"):
        raise ValueError(f"fem.time.mode = {mode!r}: must be steady or periodic")
    n_record = int(round(float(tcfg["screw_periods"]) * screw_period(cfg) / step))
    if mode == "steady":
        n_record = 0   # the spin-up's steady state under the period-mean feed is the answer
    elif n_record < 1:
        raise ValueError(f"fem.time.screw_periods = {tcfg['screw_periods']}: fewer than one step of "
                         f"fem.time.step = {step} s")
    outlet = fem["outlet"]
    if outlet not in ("traction_free", "roll_speed"):
        raise ValueError(f"fem.outlet = {outlet!r}: must be traction_free or roll_speed")
    grading = float(mesh["roll_grading"])
    if not grading > 1.0:
        raise ValueError(f"fem.mesh.roll_grading = {grading}: must be > 1 (entry / gap segment length)")
    return {
        "zInlet": float(geo["stations"]["z1"]),
        "zGap": float(geo["rolls"]["center_z"]),
        "rollRadius": 0.5 * float(geo["rolls"]["diameter"]),
        "gapWidth": float(geo["rolls"]["gap"]),
        "chamberHalf": 0.5 * float(geo["chamber"]["side"]),
        "rollOmega": 2.0 * math.pi * float(cfg["operation"]["roll_rpm"]) / 60.0,
        "rhoInlet": float(fem["inlet_relative_density"]),
        "rhoTrue": float(cfg["dem"]["particle"]["density"]),
        "muRoll": float(fem["friction_roll"]),
        "muWall": float(fem["friction_chamber"]),   # plane strain: the chamber walls y = ±w/2
        # cap flow rule (freefem/barotropic_cap.idp): absent, associated in 3-D and corner in plane
        # strain (config/config.yaml has the measurements behind the per-dimension default)
        "capFlowAssociated": int(cap_flow_rule(fem) == "associated"),
        "inletNy": int(mesh["inlet_ny"]),
        "nRollSeg": int(mesh["n_axial"]),
        "rollGrading": grading,
        "meshCrissCross": int(mesh.get("pattern", "union_jack") == "criss_cross"),
        "dtRecord": step,
        "nRecord": n_record,
        "steadyOnly": int(mode == "steady"),
        "dtSpinup": float(tcfg["spinup_step"]),
        "spinupCfl": float(tcfg["spinup_cfl"]),
        "nSpinupMax": int(tcfg["spinup_max_steps"]),
        # steady mode records the spun-up state itself; only a recorded run settles first
        "nSettleMax": 0 if mode == "steady" else int(tcfg["settle_max_steps"]),
        "dtSettle": step,          # a steady feed settles at the recorded step and must settle
        "settleRequired": 1,       # (transient_parameters changes these for a periodic feed)
        "settleHoldSteps": 1,      # consecutive steps that must meet the criteria
        # transient periods (periodic feed, mode periodic): set by transient_parameters from the feed
        "nTransientMax": 0,
        "stepsPerPeriod": 1,
        "periodicTol": float(tcfg["periodic_tolerance"]),
        "recordMassTol": float(tcfg["record_mass_tolerance"]),
        "spinupTol": float(tcfg["spinup_tolerance"]),
        "nlTol": float(solver["tolerance"]),
        "spinupNlTol": float(solver["spinup_tolerance"]),
        "nlMaxIter": int(solver["max_iterations"]),
        "aaDepth": int(solver["anderson_depth"]),
        "aaDamping": float(solver["anderson_damping"]),
        "rateReg": float(solver["rate_regularization"]),
        "slipRegRel": float(solver["slip_regularization"]),
        "penaltyFactor": float(solver["contact_penalty"]),
        "outletPrescribed": int(outlet == "roll_speed"),
        "rhoInitialGap": 0.0,   # run_fem sets the mass-balance gap density when fem.time.prefill_nip
        "vtkEvery": int(out["vtk_every"]),
        "nlVerbose": 0,
        "inletFile": str(Path(inlet_file).resolve()),
    }


def solver_parameters(cfg: Mapping, inlet_file: str | Path, vz: np.ndarray, period: float, material) -> dict:
    """The FreeFEM parameters every plane-strain case takes: the config's (:func:`fem_parameters`),
    the time loops' for this feed (:func:`transient_parameters`) and the material's."""
    params = fem_parameters(cfg, inlet_file)
    params.update(transient_parameters(cfg, vz, period))
    params.update(material_freefem_params(material))
    return params


def steady_feed(vz: np.ndarray) -> bool:
    """One phase, or all phases equal: the inflow does not change in time."""
    vz = np.atleast_2d(np.asarray(vz, float))
    return bool(np.all(vz == vz[0]))


def transient_parameters(cfg: Mapping, vz: np.ndarray, period: float) -> dict:
    """The time-loop parameters that depend on the feed (both dimensions).

    fem.time.mode periodic with a feed of more than one distinct phase: after the spin-up, whole
    screw periods with the periodic inlet until the gap density and pressure repeat from period to
    period (fem.time.periodic_tolerance) and the period's mass in = mass out
    (fem.time.record_mass_tolerance), at most fem.time.max_transient_periods, then the record;
    the settling under the period-mean feed is skipped (DECISION, freefem/plane_strain/compaction2d.edp
    §1c). A steady feed (or mode steady) keeps the settling (2-D) and runs no transient periods.
    Refuses (ValueError) a time step that does not divide the screw period, or an inlet file whose
    period is not the screw period: the periods are compared at equal phases.
    """
    tcfg = cfg["fem"]["time"]
    if tcfg["mode"] != "periodic" or steady_feed(vz):
        return {"nTransientMax": 0, "stepsPerPeriod": 1}
    t_s = screw_period(cfg)
    step = float(tcfg["step"])
    n = int(round(t_s / step))
    if n < 2 or abs(n * step - t_s) > 1e-9 * t_s:
        raise ValueError(f"fem.time.step = {step} s: must divide the screw period T_S = {t_s:g} s into whole "
                         f"steps (>= 2) for a periodic feed (the transient periods are compared at equal phases)")
    if abs(float(period) - t_s) > 1e-9 * t_s:
        raise ValueError(f"the inlet file's period {period:g} s is not the screw period T_S = {t_s:g} s "
                         f"(operation.screw_rpm): regenerate the inlet file for this config")
    settle_step = float(tcfg["transient_settle_step"])
    return {"nTransientMax": int(tcfg["max_transient_periods"]), "stepsPerPeriod": n,
            # optional long-step pass under the period-mean feed first (freefem/settle_mean_feed.idp)
            "nSettleMax": int(tcfg["transient_settle_max_steps"]) if settle_step > 0 else 0,
            "dtSettle": settle_step if settle_step > 0 else step, "settleRequired": 0,
            "settleHoldSteps": max(1, math.ceil(float(tcfg["transient_settle_hold_periods"]) * t_s
                                                / (settle_step if settle_step > 0 else step) - 1e-9))}


def fem_material(cfg: Mapping):
    """The DPC material of fem.material (a path relative to the repository root, or absolute)."""
    path = Path(cfg["fem"]["material"])
    if not path.is_absolute():
        path = REPO_ROOT / path
    return load_material(path)


def material_parameters(cfg: Mapping) -> dict:
    return dict(material_freefem_params(fem_material(cfg)))


# -------------------------------------------------------------------------- post-processing
def end_of_gross_slip(angle_deg: np.ndarray, shear: np.ndarray, pressure: np.ndarray, mu: float,
                      threshold: float = 0.95) -> float:
    """Nip angle [deg]: the end of the gross (backward) slip nearest to the narrowest gap, i.e. going
    from the gap towards the entry, the first angle where the roll drags the powder with saturated
    friction, tau / (mu p_n) >= threshold (tau > 0: roll faster than the powder; Johanson's nip angle).

    DECISION: searched from the gap outwards. Searching from the entry (the first unsaturated point)
    picked isolated near-stick points in the lightly loaded feed zone (45 deg at CI resolution)
    instead of the stick zone that Johanson's nip angle bounds.
    DECISION: the signed ratio, so the forward slip between the neutral point and the gap (tau < 0,
    powder faster than the roll) is not counted as the gross slip that ends at the nip. With a small
    friction regularisation (fem.solver.slip_regularization) the contact slips forward up to the
    neutral point and backward beyond it, and the nip angle is then the neutral angle plus a sticking
    zone narrower than a roll segment.
    Linear interpolation of the ratio between the two profile points that bracket the threshold; NaN
    if the roll drags the powder with saturated friction at the gap already (no sticking zone), the
    entry angle if it never does.
    """
    order = np.argsort(angle_deg)                              # gap -> entry
    a = np.asarray(angle_deg, float)[order]
    ratio = np.asarray(shear, float)[order] / np.maximum(mu * np.asarray(pressure, float)[order], 1e-300)
    saturated = np.nonzero(ratio >= threshold)[0]
    if saturated.size == 0:
        return float(a[-1])
    k = saturated[0]
    if k == 0:
        return float("nan")
    r0, r1 = ratio[k - 1], ratio[k]
    w = (threshold - r0) / (r1 - r0) if r0 != r1 else 0.0
    return float(a[k - 1] + w * (a[k] - a[k - 1]))


def neutral_angle(angle_deg: np.ndarray, shear: np.ndarray) -> float:
    """Neutral angle [deg]: where the shear traction changes sign nearest to the gap (roll drags the
    powder, tau > 0, upstream; powder faster than the roll, tau < 0, downstream), linearly
    interpolated; 0 if tau does not change sign before the gap.

    DECISION: searched from the gap outwards (the first point where tau turns positive). Searched
    from the entry it picked a sign change in the feed zone: a DEM feed can move faster than the
    roll surface at the entry (ci scene, bottom roll at 59 deg), which is no neutral point of the nip.
    """
    order = np.argsort(angle_deg)                              # gap -> entry
    a = np.asarray(angle_deg, float)[order]
    tau = np.asarray(shear, float)[order]
    change = np.nonzero((tau[:-1] <= 0) & (tau[1:] > 0))[0]
    if change.size == 0 or tau[0] > 0:
        return 0.0
    k = change[0]
    w = tau[k] / (tau[k] - tau[k + 1]) if tau[k] != tau[k + 1] else 0.0
    return float(a[k] + w * (a[k + 1] - a[k]))


def roll_force_torque(angle_deg: np.ndarray, pressure: np.ndarray, shear: np.ndarray,
                      radius: float) -> tuple[float, float]:
    """Separating force [N/m] and drive torque [N m/m] per unit roll width (plane strain).

    F = ∫ (p cos θ + τ sin θ) R dθ,  M = R ∫ τ R dθ over the contact arc (trapezoidal rule),
    with τ the shear traction on the powder in the rolling direction (Johanson-type balance).
    """
    order = np.argsort(angle_deg)
    th = np.radians(np.asarray(angle_deg, float)[order])
    p = np.asarray(pressure, float)[order]
    tau = np.asarray(shear, float)[order]
    force = float(np.trapezoid((p * np.cos(th) + tau * np.sin(th)) * radius, th))
    torque = float(np.trapezoid(tau * radius * radius, th))
    return force, torque


def _read_info(path: Path) -> dict:
    info = {}
    for line in path.read_text().splitlines():
        key, _, val = line.partition(" ")
        try:
            info[key] = int(val)
        except ValueError:
            info[key] = float(val)
    return info


def solver_record(info: Mapping, rec: pd.DataFrame, spin: pd.DataFrame, wall_seconds: float,
                  balance: Mapping) -> dict:
    """Summary keys both FEM stages (2-D, 3-D) report about the solve itself: DOFs, spin-up,
    iterations, residuals, linear solves and their cost, material-range counters, the balance."""
    return {
        "velocity_dofs": int(info["velocity_dofs"]),
        "density_dofs": int(info["density_dofs"]),
        "spinup_steps": int(info["spinup_steps"]),
        "spinup_converged": bool(info["spinup_converged"]),
        "spinup_mass_imbalance": float(info["spinup_imbalance"]),
        "spinup_rejected_steps": int(info.get("spinup_rejected_steps", 0)),   # density steps retried shorter
        "settle_steps": int(info.get("settle_steps", 0)),   # 2-D recorded runs: physical-time settling
        "settle_time_s": float(info.get("settle_time", 0.0)),
        # transient periods (periodic feed, mode periodic): screw periods run before the record, whether
        # the gap series became periodic, and the last period's cycle-to-cycle changes and mass imbalance
        "transient_periods": int(info.get("transient_periods", 0)),
        "transient_steps": int(info.get("transient_steps", 0)),
        "periodic_converged": bool(info.get("periodic_converged", 0)),
        "periodic_density_change": float(info.get("periodic_density_change", -1.0)),
        "periodic_pressure_change": float(info.get("periodic_pressure_change", -1.0)),
        "transient_mass_imbalance": float(info.get("transient_mass_imbalance", -1.0)),
        "transient_nonconverged_steps": int(info.get("transient_nonconverged_steps", 0)),
        "steps": int(len(rec)),
        "nonlinear_iterations_per_step": [int(i) for i in rec["iterations"]],
        "spinup_iterations_per_step": [int(i) for i in spin["iterations"]],
        "nonconverged_steps": int(info["nonconverged_steps"]),
        "max_nonlinear_residual": float(rec["residual"].max()),
        "max_yield_residual": float(rec["yield_residual"].max()),
        "linear_solves": int(info["linear_solves"]),
        "seconds_per_linear_solve": float(info["linear_solve_seconds"]) / max(int(info["linear_solves"]), 1),
        # 3-D: Picard maps that reused the factorised matrix (a back substitution, not in linear_solves)
        "frozen_matrix_maps": int(info.get("frozen_maps", 0)),
        "wall_seconds": wall_seconds,
        "roll_entry_angle_deg": float(info["roll_entry_angle_deg"]),
        "material_out_of_range_evaluations": int(info.get("dpc_clamp_count", 0)),
        "extended_density_evaluations": int(info.get("extended_density_evaluations", 0)),
        "spinup_density_rate_per_s": float(info.get("spinup_density_rate", float("nan"))),
        "mass_balance": dict(balance),
    }


def recorded_periods(rec: pd.DataFrame, steps_per_period: int) -> dict:
    """Per whole recorded screw period (``steps_per_period`` steps, uniform dt): the relative mass
    imbalance |sum (in - out)| / sum in and the mean gap density; empty lists if no whole period
    was recorded (a one-phase feed, mode steady, or fewer steps than a period)."""
    n = int(steps_per_period)
    m_in, m_out = rec["mass_in"].to_numpy(float), rec["mass_out"].to_numpy(float)
    rho = rec["gap_density"].to_numpy(float)
    imb, dens = [], []
    if n >= 2:
        for c in range(len(rec) // n):
            sl = slice(c * n, (c + 1) * n)
            imb.append(float(abs(m_in[sl].sum() - m_out[sl].sum()) / m_in[sl].sum()))
            dens.append(float(rho[sl].mean()))
    return {"period_mass_relative_difference": imb, "period_gap_density": dens}


def write_stage_tables(out_dir: Path, gap: pd.DataFrame, profile: pd.DataFrame, mass: pd.DataFrame,
                       summary: Mapping, history: pd.DataFrame) -> None:
    """The stage's output tables (atomic writes): gap, roll_profile, mass_flux and solver_history
    (every step of every phase: spinup, settle, transient, record; FreeFEM's steps.csv) as CSV (10
    significant digits) and Parquet (full precision, typed), and summary.json."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, table in (("gap", gap), ("roll_profile", profile), ("mass_flux", mass), ("solver_history", history)):
        write_csv_atomic(table, out_dir / f"{name}.csv")
        write_parquet_atomic(table, out_dir / f"{name}.parquet")
    write_json_atomic(out_dir / "summary.json", summary, allow_nan=True)


def convert_outputs(run_dir: Path, out_dir: Path, params: Mapping, balance: Mapping,
                    wall_seconds: float, threshold: float = 0.95, model: str = "barotropic",
                    material=None) -> dict:
    """Check FreeFEM's raw tables and write the stage outputs; returns the summary. ``material``
    (workflow_scripts.materials.dpc.Material): fem.model dpc's elasticity for the ribbon's springback."""
    steps = pd.read_csv(run_dir / "steps.csv")
    roll = pd.read_csv(run_dir / "roll_raw.csv")
    info = _read_info(run_dir / "info.txt")
    for name, df in (("steps.csv", steps), ("roll_raw.csv", roll)):
        num = df.select_dtypes("number")
        if num.isna().any().any() or not np.isfinite(num.to_numpy()).all():
            raise FemError(f"{run_dir / name}: NaN or inf in the FEM output")
    rec = steps[steps["phase"] == "record"]
    expected = 1 if int(params.get("steadyOnly", 0)) else int(params["nRecord"])
    if len(rec) != expected:
        raise FemError(f"FEM wrote {len(rec)} recorded steps, expected {expected}")

    mass = rec[["time", "mass_in", "mass_out"]].reset_index(drop=True)
    gap_rows, prof_rows = [], []
    nip, neutral, force, torque = [], [], [], []
    for (step, t), grp in roll.groupby(["step", "time"], sort=True):
        rho_gap = float(rec.loc[rec["step"] == step, "gap_density"].iloc[0])
        p_gap = {}
        for side, g in grp.groupby("roll"):
            g = g.sort_values("angle_deg")
            p_gap[side] = float(g["pressure"].iloc[0])
            nip.append(end_of_gross_slip(g["angle_deg"], g["shear"], g["pressure"], params["muRoll"], threshold))
            neutral.append(neutral_angle(g["angle_deg"], g["shear"]))
            f, m = roll_force_torque(g["angle_deg"], g["pressure"], g["shear"], params["rollRadius"])
            force.append(f)
            torque.append(m)
            prof_rows.append(g.assign(time=t)[["time", "roll", "angle_deg", "pressure", "shear"]])
        gap_rows.append({"time": t, "x": 0.0, "rho": rho_gap, "p_top": p_gap.get("top", np.nan),
                         "p_bottom": p_gap.get("bottom", np.nan)})
    gap = pd.DataFrame(gap_rows)
    profile = pd.concat(prof_rows, ignore_index=True)

    m_in, m_out = float(mass["mass_in"].mean()), float(mass["mass_out"].mean())
    step_imbalance = (mass["mass_in"] - mass["mass_out"]).abs() / mass["mass_in"]
    spin = steps[steps["phase"] == "spinup"]
    summary = {
        "dimension": 2,
        "model": model,
        "peak_pressure_Pa": float(profile["pressure"].max()),
        # section mean of -sigma_yy at the narrowest gap, mean over the recorded steps: the
        # refinement measure of the peak (the pointwise maximum carries element-scale noise, output.idp)
        "gap_pressure_Pa": float(rec["gap_pressure"].mean()),
        "nip_angle_deg": float(np.nanmean(nip)) if np.isfinite(nip).any() else None,
        "neutral_angle_deg": float(np.mean(neutral)),
        "gap_density": float(gap["rho"].mean()),
        "gap_density_mass_balance": float(balance["gap_density_required"]),
        "roll_force_per_width_N_per_m": float(np.mean(force)),
        "roll_torque_per_width_N": float(np.mean(torque)),
        "mass_in_kg_per_s_per_m": m_in,
        "mass_out_kg_per_s_per_m": m_out,
        "mass_relative_difference": abs(m_in - m_out) / m_in,
        "max_step_mass_relative_difference": float(step_imbalance.max()),
        "gap_density_drift": float(gap["rho"].max() - gap["rho"].min()),
        "triangles": int(info["triangles"]),
        **recorded_periods(rec, params.get("stepsPerPeriod", 1) if int(params.get("nTransientMax", 0)) > 0 else 1),
        **solver_record(info, rec, spin, wall_seconds, balance),
        **material_range_record(info, gap["rho"], params),
        **(elastoplastic.elastoplastic_summary(info, steps, params) if model == "dpc" else {}),
    }
    if model == "dpc":   # the ribbon's elastic unloading from the gap section (beyond the paper)
        unloaded = elastoplastic.elastic_unloading(pd.read_csv(run_dir / "gap_section.csv"),
                                                   material.youngs_modulus, material.poisson_ratio)
        summary.update(elastoplastic.springback_summary(unloaded, params["gapWidth"]))
        write_csv_atomic(unloaded, out_dir / "gap_section.csv")
    write_stage_tables(out_dir, gap, profile, mass, summary, steps)
    return summary


def material_range_record(info: Mapping, ribbon_density: np.ndarray, params: Mapping) -> dict:
    """Where the run used the material beyond its calibrated density range [dpcRhoMin, dpcRhoMax].

    The flow rule extends the strengths as power laws beyond the range (freefem/common/barotropic_cap.idp);
    the feed zone may dilate below the inlet density (= the range's lower end for MCC) and uses that
    extension. ``ribbon_density``: every recorded gap density (2-D: section means; 3-D: across the width).
    Summary keys: the range, the final domain extremes (FreeFEM's info.txt) and the ribbon extremes;
    the count of cell evaluations beyond the range is in :func:`solver_record`."""
    lo, hi = float(params["dpcRhoMin"]), float(params["dpcRhoMax"])
    rib = np.asarray(ribbon_density, float)
    return {"material_density_range": [lo, hi],
            "domain_density_min": float(info["density_min"]),
            "domain_density_max": float(info["density_max"]),
            "ribbon_density_min": float(rib.min()), "ribbon_density_max": float(rib.max())}


def check_material_range(summary: Mapping, run_dir: Path, label: str = "FEM") -> None:
    """Refuse (FemError) a ribbon whose density leaves the material's calibrated range: its pressure
    and density would rest on the power-law extension, not on data. A domain beyond the range (the
    dilated feed zone) is reported on stderr, not refused: the extension there is a decision
    (docs/decisions.md, "Densities outside the calibrated range")."""
    lo, hi = summary["material_density_range"]
    r_min, r_max = summary["ribbon_density_min"], summary["ribbon_density_max"]
    if not (lo <= r_min and r_max <= hi):
        raise FemError(f"{label} ribbon density {r_min:.4g} ... {r_max:.4g} leaves the material's calibrated range "
                       f"[{lo:g}, {hi:g}] (fem.material relative_density_range): the roll pressure there is "
                       f"extrapolated. Raw tables: {run_dir}. Lower the feed or widen the gap (fem/mass_balance.json "
                       f"gives the density the balance asks), or calibrate the material over the ribbon's range.")
    d_min, d_max = summary["domain_density_min"], summary["domain_density_max"]
    if summary.get("extended_density_evaluations", 0) > 0 or d_min < lo or d_max > hi:
        print(f"rollsim FEM note: {summary.get('extended_density_evaluations', 0)} cell evaluations used the material "
              f"beyond its calibrated range [{lo:g}, {hi:g}] (final domain density {d_min:.4g} ... {d_max:.4g}); "
              f"the ribbon ({r_min:.4g} ... {r_max:.4g}) is inside it.", file=sys.stderr)


# FreeFEM's own refusals (the "Error: ..." line of freefem/**) -> what to change
FREEFEM_FAILURE_HINTS = (
    # the elastoplastic model (elastoplastic.edp)
    ("in the spin-up at step", "lower fem.dpc.cfl (the local pseudo-time step), or move fem.dpc.inlet_angle_deg "
                               "towards the nip angle (a starved face loosens the feed zone)"),
    ("stress returns failed", "lower fem.dpc.cfl; check the material file (fem.material)"),
    ("no admissible Newton step", "lower fem.dpc.cfl, or raise fem.dpc.jacobian_elastic"),
    ("spin-up", "the pseudo-time spin-up diverged: lower fem.time.spinup_cfl or fem.time.spinup_step, refine "
                "fem.mesh, or lower the feed (fem/mass_balance.json gives the gap density it asks)"),
    ("density left (0, 1)", "shorten fem.time.step"),
    ("linear solve", "a singular or ill-conditioned system: check fem.solver.contact_penalty and the mesh (fem.mesh)"),
    ("inlet", "the inlet file does not match the FEM mesh: rerun feed_inlet / bridge_regrid with this fem.mesh"),
    ("rolls meet the chamber walls", "check geometry.rolls and geometry.chamber"),
    ("cheek plates", "check geometry.rolls.width against geometry.chamber.side"),
    ("cap curve", "check the material file (fem.material): p_b(rho) must increase"),
)


def freefem_failure(exc: Exception, run_dir: Path, label: str = "FEM") -> "FemError":
    """One-line FemError for a failed FreeFEM run: FreeFEM's last "Error:" line, the raw folder, what
    to change (FREEFEM_FAILURE_HINTS). The full output stays in the rule's log and ``run_dir``."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    error = next((line for line in reversed(lines) if line.startswith("Error")), lines[0] if lines else str(exc))
    hint = next((h for key, h in FREEFEM_FAILURE_HINTS if key in error),
                "FreeFEM's output is in the rule's log (logs/fem_solve.log)")
    return FemError(f"{label} stopped: {error} (raw tables: {run_dir}); {hint}")


def run_fem_script(script: Path, run_dir: Path, log, echo: bool, cfg: Mapping, label: str = "FEM") -> float:
    """Run a FEM case in ``run_dir``; its wall time [s]. A FreeFEM failure becomes a one-line
    FemError (:func:`freefem_failure`)."""
    t0 = time.perf_counter()
    try:
        run_freefem(script, run_dir, log=log, echo=echo, cfg=cfg)
    except FreeFemError as exc:
        raise freefem_failure(exc, run_dir, label) from None
    return time.perf_counter() - t0


def check_recorded_run(cfg: Mapping, summary: Mapping, params: Mapping, vz: np.ndarray, run_dir: Path,
                       label: str = "FEM") -> None:
    """Refuse (FemError) a run that did not reach, or did not keep, a converged steady state.

    Any feed: over the recorded run the domain mass must not drift, i.e. mass in = mass out; a
    one-phase feed must hold it every step, a periodic feed over every recorded screw period (the
    run mean if not even one whole period was recorded), and a periodic feed in mode periodic must
    have become periodic in its transient periods. In fem.time.mode steady the record is the
    spun-up state itself, so its imbalance is the spin-up's.
    """
    steady = steady_feed(vz)
    record_tol = float(cfg["fem"]["time"]["record_mass_tolerance"])
    periods = summary.get("period_mass_relative_difference") or []
    if steady:
        imbalance, what = summary["max_step_mass_relative_difference"], "largest per-step"
    elif periods:   # mass in = mass out per screw period once periodic
        imbalance, what = max(periods), "largest per-screw-period"
    else:
        imbalance, what = summary["mass_relative_difference"], "run-mean"
    transient = int(params.get("nTransientMax", 0)) > 0
    if transient and summary["spinup_converged"] and not summary.get("periodic_converged", False):
        raise FemError(
            f"{label} periodic run did not become periodic in {summary.get('transient_periods', 0)} transient "
            f"screw periods (fem.time.max_transient_periods = {params['nTransientMax']}): last cycle-to-cycle "
            f"change of the gap density {summary.get('periodic_density_change', -1):.3g}, of the gap pressure "
            f"{summary.get('periodic_pressure_change', -1):.3g} (fem.time.periodic_tolerance = "
            f"{params['periodicTol']}), period mass imbalance {summary.get('transient_mass_imbalance', -1):.3g} "
            f"(fem.time.record_mass_tolerance = {record_tol}). Raw tables (phase 'transient'): "
            f"{run_dir}/steps.csv. Raise fem.time.max_transient_periods, or refine fem.time.step / "
            f"fem.solver.tolerance if the change stalls at the Picard noise.")
    if imbalance > record_tol:
        raise FemError(
            f"{label} recorded run left the steady state: the {what} "
            f"mass imbalance is {imbalance:.3g} > fem.time.record_mass_tolerance "
            f"= {record_tol} (gap density drifted by {summary['gap_density_drift']:.3g}). The spin-up steady "
            f"state (mass imbalance {summary['spinup_mass_imbalance']:.3g}) is in {run_dir}/steps.csv. "
            + (f"In fem.time.mode steady the record is the spun-up state: lower fem.time.spinup_tolerance "
               f"(= {params['spinupTol']}) below the record tolerance."
               if int(params.get("steadyOnly", 0)) else
               f"The run was periodic after {summary.get('transient_periods', 0)} transient periods by "
               f"fem.time.periodic_tolerance = {params['periodicTol']}: lower it (the record still drifts)."
               if transient else
               f"A recorded run that leaves it did not settle (fem.time.settle_max_steps = "
               f"{params.get('nSettleMax')}, {summary.get('settle_steps', 0)} settling steps run); shorten "
               f"fem.time.screw_periods only to inspect, not to hide it."))
    if not summary["spinup_converged"] or summary["nonconverged_steps"] > 0:
        raise FemError(
            f"{label} did not reach a converged steady state: spin-up mass imbalance "
            f"{summary['spinup_mass_imbalance']:.3g} after {summary['spinup_steps']} steps "
            f"(fem.time.spinup_tolerance = {params['spinupTol']}), {summary['nonconverged_steps']} of "
            f"{summary['steps']} recorded steps above fem.solver.tolerance = {params['nlTol']} "
            f"(max residual {summary['max_nonlinear_residual']:.3g}). Raw tables: {run_dir}. "
            f"Try fem.time.spinup_max_steps, fem.solver.max_iterations, fem.solver.anderson_damping.")


# ------------------------------------------------------------------------------------- run
def dpc_face_config(cfg: Mapping, balance: Mapping) -> dict:
    """The elastoplastic model's config with the inlet face it runs on
    (:func:`workflow_scripts.fem.elastoplastic.with_inlet_angle` at the feed's a-priori gap density);
    a face outside the rolls is a FemError."""
    try:
        return elastoplastic.with_inlet_angle(cfg, float(balance["gap_density_required"]))
    except ValueError as exc:
        raise FemError(str(exc)) from None


def run_fem2d(cfg: Mapping, inlet_file: str | Path, out_dir: str | Path, log: str | Path | None = None,
              echo: bool = False, require_steady: bool = True, extra_params: Mapping | None = None) -> dict:
    """The plane-strain solver behind :func:`workflow_scripts.fem.solve.run_fem` (same contract).

    ``fem.model`` chooses the compaction model: ``barotropic`` (compaction2d.edp) or ``dpc``, the
    elastoplastic DPC on the region between the rolls (elastoplastic.edp,
    :mod:`workflow_scripts.fem.elastoplastic`). ``extra_params`` (development benches) overrides
    FreeFEM parameters after the config's."""
    dim = int(cfg["fem"]["dimension"])
    if dim != 2:
        raise FemError(f"fem.dimension = {dim}: run_fem2d is the plane-strain solver (fem.solve.run_fem "
                       "dispatches by dimension)")
    out_dir = Path(out_dir)
    nodes, times, vz, period = read_inlet_velocity(inlet_file)
    try:
        require_config_inlet_nodes(cfg, nodes, str(inlet_file), dimension=dim)
    except ValueError as exc:
        raise FemError(str(exc)) from None
    balance = check_feed(cfg, nodes, times, vz, period, dimension=dim,   # raises FeedRejected
                         time_step=physical_time_step(cfg))
    material = fem_material(cfg)
    params = solver_parameters(cfg, inlet_file, vz, period, material)
    # DECISION (periodic feeds whose single phases the rolls could not take, e.g. a one-turn coarse
    # DEM feed asking rho_gap 0.01 ... 2.6 per phase): only the period mean is a condition (checked
    # above, docs/method.md §6); the powder in the nip buffers the phases. Such a feed is reported here, and
    # the physical-time run stops with an error if the density leaves (0, 1) at any step (no clipping).
    lo, hi = balance["gap_density_required_min_phase"], balance["gap_density_required_max_phase"]
    if params["nRecord"] > 0 and (hi >= 1.0 or lo < balance["inlet_relative_density"]):
        print(f"rollsim FEM warning: single inlet phases ask a gap density {lo:.3g} ... {hi:.3g}, outside "
              f"(fem.inlet_relative_density = {balance['inlet_relative_density']}, 1); only the period mean "
              f"{balance['gap_density_required']:.3g} must lie inside (docs/method.md §6). The recorded run stops "
              f"if the density leaves (0, 1).", file=sys.stderr)
    if cfg["fem"]["time"]["prefill_nip"]:
        params["rhoInitialGap"] = float(balance["gap_density_required"])
    model = compaction_model(cfg["fem"])
    if model == "dpc":   # (a refused face leaves the previous run in place)
        cfg = dpc_face_config(cfg, balance)
    run_dir = out_dir / "run"
    if run_dir.exists():
        shutil.rmtree(run_dir)
    (run_dir / "vtk").mkdir(parents=True)
    script = SCRIPT_2D
    if model == "dpc":
        params.update(elastoplastic.run_parameters(cfg, nodes, times, vz, period, run_dir))
        script = SCRIPT_2D.with_name(elastoplastic.SCRIPT_NAME)
    params.update(extra_params or {})
    write_params_idp(run_dir / "params.idp", params, header=f"rollsim FEM, scene {cfg.get('scene', '?')}")
    wall = run_fem_script(script, run_dir, log, echo, cfg)
    summary = convert_outputs(run_dir, out_dir, params, balance, wall,
                              threshold=float(cfg["fem"]["output"]["slip_threshold"]), model=model,
                              material=material)
    vtk_out = out_dir / "vtk"
    if vtk_out.exists():
        shutil.rmtree(vtk_out)
    shutil.copytree(run_dir / "vtk", vtk_out)
    if require_steady:
        check_recorded_run(cfg, summary, params, vz, run_dir)
    check_material_range(summary, run_dir)
    return summary
