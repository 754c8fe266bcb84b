"""Stage `johanson`: the analytical roll-press answer (nip angle, pressure profile, roll force and
torque, ribbon density) from Johanson's rolling theory, and its plots. No DEM, no FEM.

Inputs, all from the validated config (SI units):

* press: geometry.rolls.{diameter, width, gap}; operation.{roll_rpm, screw_rpm};
* powder: δ_E = johanson.effective_friction_angle_deg (source next to the value in config.yaml);
  φ_w = arctan(fem.friction_roll), the same Coulomb μ the FEM uses on the rolls;
* material: the die-compaction curve σ_ax(ρ) of the DPC material file the FEM uses
  (fem.material, through workflow_scripts.materials.dpc). K is the slope of ln σ_ax vs ln ρ over the
  density window the nip region covers (johanson.compressibility_window = nip, iterated with α to a
  fixed point) or the local slope at the gap density (= gap). P_max = σ_ax(ρ_gap) on the curve itself.
* feed: the inflow the FEM would see: the inlet-velocity field of feed.* (workflow_scripts.feed.inlet_field)
  times the inlet area and fem.inlet_relative_density, balanced at the gap by
  workflow_scripts.fem.balance (per metre of width when fem.dimension = 2). The process-speed
  sweep scales the mass rate with the screw speed at a constant screw constant c_s ([R10]).

Outputs (results/<scene>/johanson/): summary.json, profile.csv (angle_deg, pressure [Pa],
relative_density = ρ_gap (σ/P_max)^(1/K), Johanson's pressure-density law, equal to Eq. J6 in the
nip region; region = nip | slip),
process_speeds.csv (screw rpm x roll rpm sweep), nip_sensitivity.csv, and the plots
pressure_profile.png, nip_angle.png, ribbon_density.png.

Standalone::

    python -m workflow_scripts.johanson.operating_point --scene analytical --outdir results/analytical/johanson
"""

import json
import math
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import pandas as pd

from workflow_scripts.common.atomic import (
    savefig_atomic,
    write_csv_atomic,
    write_json_atomic,
)
from workflow_scripts.johanson import theory as J


# ------------------------------------------------------------------------------------- edges: I/O
def die_compaction_law(cfg: Mapping) -> tuple[Callable[[np.ndarray], np.ndarray], dict]:
    """σ_ax(ρ) [Pa] on the closed-die curve of the FEM's DPC material (fem.material), and metadata.

    johanson.die_curve = rigid_plastic (default): the cap state of uniaxial plastic flow with
    elastic strain neglected (dpc.closed_die_rigid_plastic), exact and vectorised.
    DECISION: this is the default because Johanson's theory is itself rigid-plastic and because
    the curve is positive from the feed density on. = elastoplastic: the incremental elastoplastic
    die path from a stress-free powder at the material's rho_min (dpc.closed_die_curve), sampled
    once on johanson.die_curve_points densities and interpolated monotonically (PCHIP) in
    (ln ρ, ln σ); its elastic start (σ from 0 before the cap is reached) is excluded from the
    usable range, so the K window never reaches into it.
    Densities outside the usable range are refused (ValueError naming the range).
    """
    from scipy.interpolate import PchipInterpolator

    from workflow_scripts.common.validation import resolve_repo_path
    from workflow_scripts.materials import dpc

    jo = cfg["johanson"]
    kind = str(jo.get("die_curve", "rigid_plastic"))
    path = resolve_repo_path(cfg["fem"]["material"])
    material = dpc.load_material(path)
    lo, hi = float(material.rho_min), float(material.rho_max)
    if kind == "rigid_plastic":
        usable_min = lo

        def axial_stress(rho):
            return dpc.closed_die_curve(material, rho, elastic=False)["axial_stress"].to_numpy(float)
    elif kind == "elastoplastic":
        grid = np.clip(np.exp(np.linspace(np.log(lo), np.log(hi), int(jo.get("die_curve_points", 120)))), lo, hi)
        curve = dpc.closed_die_curve(material, grid)
        stress = curve["axial_stress"].to_numpy(float)
        on_cap = (stress > 0) & (curve["rho_plastic"].to_numpy(float) > lo * (1 + 1e-3))
        if on_cap.sum() < 4:
            raise ValueError(f"{path}: the elastoplastic closed-die curve reaches the cap at fewer than 4 of "
                             f"{grid.size} densities; raise johanson.die_curve_points")
        first = int(np.argmax(on_cap))
        usable_min = float(grid[first])
        interp = PchipInterpolator(np.log(grid[first:]), np.log(stress[first:]), extrapolate=False)

        def axial_stress(rho):
            return np.exp(interp(np.log(np.atleast_1d(np.asarray(rho, float)))))
    else:
        raise ValueError(f"johanson.die_curve = {kind!r}: must be rigid_plastic or elastoplastic")

    def checked(rho):
        rho = np.atleast_1d(np.asarray(rho, float))
        if np.any(rho < usable_min * (1 - 1e-12)) or np.any(rho > hi * (1 + 1e-12)):
            raise ValueError(f"relative density {rho.min():.4g}..{rho.max():.4g} outside the usable range "
                             f"[{usable_min:.4g}, {hi:.4g}] of the {kind} closed-die curve of {path.name}")
        stress = axial_stress(rho)
        if stress.shape != rho.shape or not np.all(np.isfinite(stress)) or np.any(stress <= 0):
            raise ValueError(f"{path.name}: {kind} closed-die stress is not finite and positive on "
                             f"[{rho.min():.4g}, {rho.max():.4g}]")
        return stress

    meta = {"material_file": str(cfg["fem"]["material"]), "material_name": material.name,
            "material_source": material.source, "true_density": float(material.true_density),
            "die_curve": kind, "rho_usable_min": usable_min, "rho_usable_max": hi}
    return checked, meta


def operating_feed(cfg: Mapping) -> dict:
    """Mean inflow and the gap density it needs, exactly as the FEM's a-priori balance computes it."""
    from workflow_scripts.feed.inlet_field import make_feed
    from workflow_scripts.fem.balance import check_feed

    if cfg["feed"]["source"] == "dem":
        raise ValueError("feed.source = 'dem': the Johanson stage needs a feed known before the DEM runs "
                         "(uniform | analytic | file)")
    nodes, times, vz, period, _ = make_feed(cfg)
    return check_feed(cfg, nodes, times, vz, period)


# ----------------------------------------------------------------------------------- the stage core
def press_and_powder(cfg: Mapping) -> dict:
    rolls = cfg["geometry"]["rolls"]
    jo = cfg["johanson"]
    delta_e = math.radians(float(jo["effective_friction_angle_deg"]))
    phi_w = J.wall_friction_angle(float(cfg["fem"]["friction_roll"]))
    J.check_press(float(rolls["gap"]), float(rolls["diameter"]), float(rolls["width"]))
    J.check_powder(delta_e, phi_w)
    return {"diameter": float(rolls["diameter"]), "width": float(rolls["width"]), "gap": float(rolls["gap"]),
            "delta_e": delta_e, "phi_w": phi_w}


def solve_operating_point(stress_of_density, rho_gap: float, rho_in: float, press: Mapping,
                          window: str, rho_ceiling: float = 1.0) -> dict:
    """Johanson answer at one gap density: K, α, P_max, force and torque (SI, angles in rad).

    ``rho_in``: lowest density of the K window (feed density, or where the die curve starts);
    ``rho_ceiling``: highest density the die curve is defined on.
    """
    d, w, s = press["diameter"], press["width"], press["gap"]
    de, pw = press["delta_e"], press["phi_w"]
    kfit = J.consistent_compressibility(stress_of_density, rho_gap, rho_in, de, pw, s, d, window=window,
                                        rho_ceiling=rho_ceiling)
    k, alpha = kfit["K"], kfit["alpha"]
    p_max = float(stress_of_density(np.array([rho_gap]))[0])
    ft = J.force_and_torque(p_max, de, pw, k, s, d, w)
    theta_s = J.slip_limit_angle(de, pw)
    feed_pressure = float(J.pressure_profile(np.array([theta_s]), p_max, de, pw, k, s, d, alpha=alpha)[0])
    return {"K": k, "alpha": alpha, "theta_s": theta_s, "peak_pressure": p_max, "feed_pressure": feed_pressure,
            "rho_gap": rho_gap, "rho_nip": float(rho_gap * J.nip_density_ratio(alpha, s, d)),
            "compressibility_window": [kfit["rho_low"], kfit["rho_high"]], "K_iterations": kfit["iterations"],
            **ft}


def run_model(cfg: Mapping, stress_of_density, material_meta: Mapping | None = None) -> dict:
    """The whole stage without I/O: returns summary (dict) and the tables (DataFrames)."""
    jo = cfg["johanson"]
    press = press_and_powder(cfg)
    feed = operating_feed(cfg)
    rho_in = float(cfg["fem"]["inlet_relative_density"])
    rho_gap = float(feed["gap_density_required"])
    window = str(jo.get("compressibility_window", "nip"))
    meta = dict(material_meta or {})
    rho_floor = max(rho_in, float(meta.get("rho_usable_min", rho_in)))
    rho_ceiling = float(meta.get("rho_usable_max", 1.0))
    if not rho_floor < rho_gap <= rho_ceiling:
        raise ValueError(f"gap relative density {rho_gap:.4g} (from the feed mass balance) lies outside the "
                         f"closed-die curve's usable range ({rho_floor:.4g}, {rho_ceiling:.4g}] of "
                         f"{meta.get('material_file', 'the material')}: change feed.*, operation.roll_rpm "
                         f"or geometry.rolls.gap")
    op = solve_operating_point(stress_of_density, rho_gap, rho_floor, press, window, rho_ceiling)
    d, w, s = press["diameter"], press["width"], press["gap"]
    de, pw = press["delta_e"], press["phi_w"]

    # profile 0 .. θ_s with the nip angle itself as a sample
    n = int(jo.get("profile_points", 301))
    theta = np.union1d(np.linspace(0.0, op["theta_s"], n), [op["alpha"]])
    sigma = J.pressure_profile(theta, op["peak_pressure"], de, pw, op["K"], s, d, alpha=op["alpha"])
    profile = pd.DataFrame({
        "angle_deg": np.degrees(theta),
        "pressure": sigma,
        "relative_density": rho_gap * (sigma / op["peak_pressure"]) ** (1.0 / op["K"]),
        "region": np.where(theta <= op["alpha"], "nip", "slip"),
    })

    # process speeds ([R10] mass balance): ṁ = c_s N_S, balanced at the gap at each roll speed
    dim = int(feed["dimension"])
    true_density = float(meta.get("true_density", cfg["dem"]["particle"]["density"]))
    width_fed = w if dim == 3 else 1.0
    mass_rate = rho_in * feed["inflow_rate_mean"] * true_density   # kg/s (per m of width in 2-D)
    screw_rpm = float(cfg["operation"]["screw_rpm"])
    roll_rpm = float(cfg["operation"]["roll_rpm"])
    c_s = J.screw_constant(mass_rate, screw_rpm)
    rho_check = float(J.gap_relative_density(mass_rate, true_density, s, width_fed, roll_rpm, d))
    if not math.isclose(rho_check, rho_gap, rel_tol=1e-9):
        raise RuntimeError(f"mass balance mismatch: Johanson {rho_check} vs FEM a-priori balance {rho_gap}")
    sw = jo.get("sweep", {})
    screw_grid = np.linspace(float(sw.get("screw_rpm_min", 0.25 * screw_rpm)),
                             float(sw.get("screw_rpm_max", 2.0 * screw_rpm)), int(sw.get("points", 29)))
    roll_grid = [float(r) for r in sw.get("roll_rpm", [0.5 * roll_rpm, roll_rpm, 2.0 * roll_rpm])]
    rows = []
    for nr in roll_grid:
        for ns in screw_grid:
            rho = float(J.gap_relative_density(c_s * ns / 60.0, true_density, s, width_fed, nr, d))
            row = {"screw_rpm": ns, "roll_rpm": nr, "speed_ratio": ns / nr, "relative_density": rho,
                   "mass_rate_kg_s": c_s * ns / 60.0 * (1.0 if dim == 3 else w)}   # whole press
            if rho_floor < rho <= rho_ceiling:
                pt = solve_operating_point(stress_of_density, rho, rho_floor, press, window, rho_ceiling)
                row.update(feasible=True, reason="", K=pt["K"], nip_angle_deg=math.degrees(pt["alpha"]),
                           peak_pressure=pt["peak_pressure"], force_per_width=pt["force_total"] / w)
            else:
                row.update(feasible=False,
                           reason=("rho_gap >= 1 (rolls cannot take the feed)" if rho >= 1 else
                                   "rho_gap above the material data range" if rho > rho_ceiling else
                                   "rho_gap <= inlet density (rolls starve)"),
                           K=np.nan, nip_angle_deg=np.nan, peak_pressure=np.nan, force_per_width=np.nan)
            rows.append(row)
    speeds = pd.DataFrame(rows)

    # nip-angle sensitivity: α(K) for several δ_E at the configured wall friction
    k_grid = np.linspace(2.0, 12.0, 51)
    sens = []
    for delta_deg in sorted({30.0, 35.0, 40.0, 45.0, 50.0, round(math.degrees(de), 6)}):
        if math.radians(delta_deg) <= pw:
            continue
        for k in k_grid:
            sens.append({"delta_E_deg": delta_deg, "K": k,
                         "nip_angle_deg": math.degrees(J.nip_angle(math.radians(delta_deg), pw, k, s, d))})
    sensitivity = pd.DataFrame(sens)

    summary = {
        "model": "Johanson (1965) rolling theory, fixed-gap mass-balance closure (Reynolds et al. 2010)",
        "sources": ["J. R. Johanson, J. Appl. Mech. 32 (1965) 842-848 (Eqs. J1-J8 in workflow_scripts/johanson/theory.py)",
                    "G. Reynolds et al., Comput. Chem. Eng. 34 (2010) 1049-1057 (mass balance, screw constant)",
                    f"closed-die curve of {meta.get('material_file', cfg['fem']['material'])} ({window} window)"],
        "scene": cfg["scene"],
        "inputs": {
            "roll_diameter_m": d, "roll_width_m": w, "gap_m": s,
            "delta_E_deg": math.degrees(de), "phi_w_deg": math.degrees(pw),
            "friction_roll": float(cfg["fem"]["friction_roll"]),
            "inlet_relative_density": rho_in, "true_density_kg_m3": true_density,
            "screw_rpm": screw_rpm, "roll_rpm": roll_rpm, "feed_source": cfg["feed"]["source"],
            "dimension": dim, "compressibility_window": window, **meta,
        },
        "nip_angle_deg": math.degrees(op["alpha"]),
        "slip_limit_angle_deg": math.degrees(op["theta_s"]),
        "compressibility_K": op["K"],
        "compressibility_density_window": op["compressibility_window"],
        "K_iterations": op["K_iterations"],
        "peak_pressure_Pa": op["peak_pressure"],
        "feed_pressure_at_slip_limit_Pa": op["feed_pressure"],
        "gap_relative_density": rho_gap,
        "nip_relative_density": op["rho_nip"],
        "roll_force_N": op["force_total"],
        "roll_force_per_width_N_per_m": op["force_total"] / w,
        "roll_force_nip_region_N": op["force_nip"],
        "roll_torque_Nm": op["torque_total"],
        "roll_torque_per_width_N": op["torque_total"] / w,
        "roll_torque_nip_region_Nm": op["torque_nip"],
        "force_factor_nip": op["force_factor_nip"],
        "torque_factor_nip": op["torque_factor_nip"],
        "mass_rate_kg_s": mass_rate if dim == 3 else mass_rate * w,
        "mass_rate_note": "3-D inflow" if dim == 3 else "plane-strain inflow per m of width x roll width",
        "screw_constant_kg_per_rev": c_s if dim == 3 else c_s * w,
        "roll_surface_speed_m_s": float(J.roll_surface_speed(roll_rpm, d)),
        "feed_balance": dict(feed),
    }
    return {"summary": summary, "profile": profile, "speeds": speeds, "sensitivity": sensitivity}


# ------------------------------------------------------------------------------------------ plots
def plot_pressure_profile(summary: Mapping, profile: pd.DataFrame, path: str | Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for region, style in (("nip", "-"), ("slip", "--")):
        part = profile[profile["region"] == region]
        ax.semilogy(part["angle_deg"], part["pressure"] / 1e6, style, color="C0",
                    label=f"{region} region (Eq. J{'6' if region == 'nip' else '7'})")
    alpha = summary["nip_angle_deg"]
    ax.axvline(alpha, color="C3", lw=1)
    ax.text(alpha, ax.get_ylim()[1], f" nip angle {alpha:.2f}°", color="C3", va="top")
    ax.set_xlabel("roll angle θ from the narrowest gap [deg]")
    ax.set_ylabel("roll pressure [MPa]")
    inp = summary["inputs"]
    ax.set_title(f"Johanson: P_max {summary['peak_pressure_Pa'] / 1e6:.1f} MPa, K {summary['compressibility_K']:.2f}, "
                 f"δ_E {inp['delta_E_deg']:.0f}°, φ_w {inp['phi_w_deg']:.1f}°", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    savefig_atomic(fig, path, dpi=130, bbox_inches="tight")
    plt.close(fig)


def plot_nip_angle(summary: Mapping, sensitivity: pd.DataFrame, path: str | Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for delta, part in sensitivity.groupby("delta_E_deg"):
        ax.plot(part["K"], part["nip_angle_deg"], label=f"δ_E = {delta:g}°")
    ax.plot([summary["compressibility_K"]], [summary["nip_angle_deg"]], "ko",
            label=f"this scene: α = {summary['nip_angle_deg']:.2f}°")
    ax.set_xlabel("compressibility K [-]")
    ax.set_ylabel("nip angle α [deg]")
    ax.set_title(f"Johanson nip angle, φ_w = {summary['inputs']['phi_w_deg']:.1f}° "
                 f"(μ = {summary['inputs']['friction_roll']:g}), S/D = "
                 f"{summary['inputs']['gap_m'] / summary['inputs']['roll_diameter_m']:.3g}", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    savefig_atomic(fig, path, dpi=130, bbox_inches="tight")
    plt.close(fig)


def plot_ribbon_density(summary: Mapping, speeds: pd.DataFrame, path: str | Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4.0))
    for nr, part in speeds.groupby("roll_rpm"):
        ok = part[part["feasible"]]
        line, = ax.plot(ok["screw_rpm"], ok["relative_density"], label=f"rolls {nr:g} rpm")
        bx.plot(ok["screw_rpm"], ok["peak_pressure"] / 1e6, color=line.get_color(), label=f"rolls {nr:g} rpm")
    inp = summary["inputs"]
    ax.plot([inp["screw_rpm"]], [summary["gap_relative_density"]], "ko", label="this scene")
    bx.plot([inp["screw_rpm"]], [summary["peak_pressure_Pa"] / 1e6], "ko", label="this scene")
    ax.axhline(inp["inlet_relative_density"], color="0.5", ls=":", lw=1)
    ax.set_xlabel("screw speed [rpm]")
    ax.set_ylabel("ribbon (in-gap) relative density [-]")
    ax.set_title(f"mass balance ṁ = c_s N_S = ρ_gap ρ_true S W π D N_R, c_s = "
                 f"{summary['screw_constant_kg_per_rev'] * 1e3:.3g} g/rev", fontsize=9)
    bx.set_xlabel("screw speed [rpm]")
    bx.set_ylabel("peak roll pressure [MPa]")
    bx.set_yscale("log")
    bx.set_title("P_max = σ_ax(ρ_gap) on the DPC die-compaction curve", fontsize=9)
    for a in (ax, bx):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    savefig_atomic(fig, path, dpi=130, bbox_inches="tight")
    plt.close(fig)


# ------------------------------------------------------------------------------------- entry points
def write_model_outputs(result: Mapping, summary_path, profile_path, speeds_path, sensitivity_path) -> None:
    write_csv_atomic(result["profile"], profile_path)
    write_csv_atomic(result["speeds"], speeds_path)
    write_csv_atomic(result["sensitivity"], sensitivity_path)
    write_json_atomic(summary_path, result["summary"])


def make_plots(summary_path, profile_path, speeds_path, sensitivity_path, out_profile, out_nip, out_density) -> None:
    summary = json.loads(Path(summary_path).read_text())
    plot_pressure_profile(summary, pd.read_csv(profile_path), out_profile)
    plot_nip_angle(summary, pd.read_csv(sensitivity_path), out_nip)
    plot_ribbon_density(summary, pd.read_csv(speeds_path), out_density)
