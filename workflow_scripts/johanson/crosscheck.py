"""Cross-check of the plane-strain / 3-D FEM against Johanson's rolling theory (docs/method.md §9).

Inputs (the FEM contract, results/<scene>/fem/):

* ``roll_profile.csv`` with columns time [s], roll (label), angle_deg [deg], pressure [Pa],
  shear [Pa]: the roll-surface contact traction per time step. The angle is taken as the angle
  from the line of roll centres, growing upstream; its absolute value is used, so either sign
  convention works (the FEM domain ends at the narrowest gap, docs/method.md §6).
* ``summary.json``: the FEM's own numbers. The cross-check reads the gap density from it
  (keys tried in order: ``gap_density``, ``gap_relative_density``, ``rho_gap``) and copies the
  other numbers it finds into the table as reported by the FEM.

The comparison quantities are recomputed from the profile with the same definitions as the
Johanson side (:mod:`workflow_scripts.johanson.theory`), so that both columns mean the same thing:

* profile: the mean over the last screw period of the run and over both rolls;
* peak pressure: maximum of the mean profile;
* nip angle: the end of gross slip, the angle (from the inlet side towards the gap) where the
  traction ratio |τ| / (μ p) first drops below 1 − tol (Johanson's nip region is the no-slip zone);
* roll force per width: R ∫ p cos θ dθ (Johanson Eq. J8, normal traction only);
  roll torque per width: R² ∫ τ dθ from the signed FEM shear (Johanson's R² ∫ p sin θ dθ, which
  equals it when the powder enters and leaves stress-free, alongside);
* profile error: RMS difference of the pressure on the FEM angles within Johanson's range,
  relative to the Johanson peak pressure.

The Johanson side is evaluated twice: with the a-priori feed mass balance (an independent
prediction, results/<scene>/johanson/summary.json), and at the FEM's own gap density (isolates the
pressure model from the mass balance).

Outputs (results/<scene>/crosscheck/): fem_vs_johanson.csv (the table), fem_vs_johanson.md (the
table for the report), fem_vs_johanson.png (profiles, nip angles).
"""

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from workflow_scripts.common.atomic import (
    savefig_atomic,
    write_csv_atomic,
    write_text_atomic,
)
from workflow_scripts.fem.plane_strain import end_of_gross_slip
from workflow_scripts.johanson import theory as J

GAP_DENSITY_KEYS = ("gap_density", "gap_relative_density", "rho_gap")
# FEM summary.json numbers quoted under the table as the FEM reports them (its force includes the
# shear term R ∫ τ sin θ dθ, the table's recomputed force does not, like Johanson's).
FEM_REPORTED_KEYS = ("peak_pressure_Pa", "gap_pressure_Pa", "nip_angle_deg", "neutral_angle_deg", "gap_density",
                     "gap_density_mass_balance", "roll_force_per_width_N_per_m", "roll_torque_per_width_N",
                     "mass_relative_difference", "roll_entry_angle_deg")
PROFILE_COLUMNS = ("time", "roll", "angle_deg", "pressure", "shear")


# ----------------------------------------------------------------------------- pure profile functions
def mean_roll_profile(time, roll, angle_deg, pressure, shear, window_start: float,
                      n_angles: int = 400, x=None) -> pd.DataFrame:
    """Mean roll traction over times >= ``window_start`` [s], over all rolls and, with ``x`` (the 3-D
    profile's position across the width [m]), over the width's vertex columns.

    Each (time, roll[, x]) snapshot is interpolated linearly onto a common grid of ``n_angles`` angles
    spanning the range all snapshots cover (|angle| in deg), then averaged. Returns a DataFrame with
    angle_deg, pressure, shear (Pa) and pressure_<roll> per roll. NaN input is refused.
    """
    frame = pd.DataFrame({"time": np.asarray(time, float), "roll": np.asarray(roll).astype(str),
                          "angle": np.abs(np.asarray(angle_deg, float)),
                          "pressure": np.asarray(pressure, float), "shear": np.asarray(shear, float),
                          "x": np.zeros(len(np.asarray(time))) if x is None else np.asarray(x, float)})
    numeric = frame[["time", "angle", "pressure", "shear"]].to_numpy()
    if not np.all(np.isfinite(numeric)):
        raise ValueError(f"roll profile has {int((~np.isfinite(numeric)).sum())} NaN/inf values")
    frame = frame[frame["time"] >= window_start - 1e-12]
    if frame.empty:
        raise ValueError(f"roll profile has no samples at time >= {window_start} s")
    groups = list(frame.groupby(["time", "roll", "x"], sort=True))
    lo = max(g["angle"].min() for _, g in groups)
    hi = min(g["angle"].max() for _, g in groups)
    if not hi > lo:
        raise ValueError("roll profile snapshots share no common angle range")
    grid = np.linspace(lo, hi, n_angles)
    per_roll: dict[str, list] = {}
    p_all, s_all = [], []
    for (_, r, _), g in groups:
        g = g.sort_values("angle")
        p = np.interp(grid, g["angle"].to_numpy(), g["pressure"].to_numpy())
        s = np.interp(grid, g["angle"].to_numpy(), g["shear"].to_numpy())
        p_all.append(p)
        s_all.append(s)
        per_roll.setdefault(r, []).append(p)
    out = pd.DataFrame({"angle_deg": grid, "pressure": np.mean(p_all, axis=0), "shear": np.mean(s_all, axis=0)})
    for r, ps in per_roll.items():
        out[f"pressure_{r}"] = np.mean(ps, axis=0)
    return out


def profile_force_torque(angle_deg, pressure, shear, radius: float) -> dict:
    """Per unit roll width: force R ∫ p cos θ dθ [N/m], torques R² ∫ τ dθ and R² ∫ p sin θ dθ [N].

    τ is signed (FEM contract: shear on the powder in the rolling direction, positive where the
    roll drags the powder towards the gap), so a reversed traction past the neutral point
    lowers the torque as it does on the real roll.
    """
    theta = np.radians(np.asarray(angle_deg, float))
    order = np.argsort(theta)
    theta = theta[order]
    p = np.asarray(pressure, float)[order]
    tau = np.asarray(shear, float)[order]
    return {"force_per_width": radius * np.trapezoid(p * np.cos(theta), theta),
            "torque_per_width_shear": radius ** 2 * np.trapezoid(tau, theta),
            "torque_per_width_pressure": radius ** 2 * np.trapezoid(p * np.sin(theta), theta)}


def profile_rms_error(angle_fem, pressure_fem, angle_ref, pressure_ref) -> float:
    """RMS of p_fem − p_ref on the FEM angles inside the reference range, over max(p_ref) [-]."""
    a = np.asarray(angle_fem, float)
    ref_a = np.asarray(angle_ref, float)
    ref_p = np.asarray(pressure_ref, float)
    inside = (a >= ref_a.min()) & (a <= ref_a.max())
    if inside.sum() < 2:
        raise ValueError("profile_rms_error: fewer than 2 FEM angles inside the Johanson range")
    diff = np.asarray(pressure_fem, float)[inside] - np.interp(a[inside], ref_a, ref_p)
    return float(np.sqrt(np.mean(diff ** 2)) / np.max(ref_p))


def comparison_table(fem: Mapping[str, float], johanson: Mapping[str, float],
                     johanson_at_fem: Mapping[str, float] | None = None) -> pd.DataFrame:
    """Rows quantity/unit/fem/johanson[/johanson_at_fem_density] with ratios fem / johanson."""
    rows = [("nip_angle", "deg"), ("peak_pressure", "Pa"), ("gap_relative_density", "-"),
            ("roll_force_per_width", "N/m"), ("roll_torque_per_width", "N"), ("compressibility_K", "-")]
    out = []
    for name, unit in rows:
        f = fem.get(name, math.nan)
        j = johanson.get(name, math.nan)
        row = {"quantity": name, "unit": unit, "fem": f, "johanson": j,
               "fem_over_johanson": f / j if (j and math.isfinite(j) and math.isfinite(f)) else math.nan}
        if johanson_at_fem is not None:
            jf = johanson_at_fem.get(name, math.nan)
            row["johanson_at_fem_density"] = jf
            row["fem_over_johanson_at_fem_density"] = (f / jf if (jf and math.isfinite(jf) and math.isfinite(f))
                                                       else math.nan)
        out.append(row)
    return pd.DataFrame(out)


# ------------------------------------------------------------------------------------------ edges
def read_roll_profile(path: str | Path) -> pd.DataFrame:
    frame = pd.read_csv(path)
    missing = [c for c in PROFILE_COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(f"{path}: columns {missing} missing (FEM contract: {', '.join(PROFILE_COLUMNS)})")
    return frame


def fem_gap_density(fem_summary: Mapping) -> float:
    for key in GAP_DENSITY_KEYS:
        if key in fem_summary and fem_summary[key] is not None:
            value = float(fem_summary[key])
            if not (math.isfinite(value) and 0 < value < 1):
                raise ValueError(f"FEM summary {key} = {value}: not a relative density in (0, 1)")
            return value
    raise ValueError(f"FEM summary has no gap density (tried {GAP_DENSITY_KEYS}); keys present: "
                     f"{sorted(fem_summary)}")


def crosscheck(cfg: Mapping, fem_summary: Mapping, fem_profile: pd.DataFrame, johanson_summary: Mapping,
               johanson_profile: pd.DataFrame, stress_of_density, material_meta: Mapping) -> dict:
    """Build the comparison (no I/O). Returns the table, the profiles and the numbers used."""
    from workflow_scripts.johanson.operating_point import (
        press_and_powder,
        solve_operating_point,
    )

    period = 60.0 / float(cfg["operation"]["screw_rpm"])
    t_end = float(fem_profile["time"].max())
    window_start = max(float(fem_profile["time"].min()), t_end - period)
    mean = mean_roll_profile(fem_profile["time"], fem_profile["roll"], fem_profile["angle_deg"],
                             fem_profile["pressure"], fem_profile["shear"], window_start,
                             x=fem_profile["x"] if "x" in fem_profile else None)
    radius = 0.5 * float(cfg["geometry"]["rolls"]["diameter"])
    mu = float(cfg["fem"]["friction_roll"])
    ft = profile_force_torque(mean["angle_deg"], mean["pressure"], mean["shear"], radius)
    rho_fem = fem_gap_density(fem_summary)
    # one nip-angle definition for summary, cross-check and docs: the end of gross slip searched
    # from the gap (workflow_scripts.fem.plane_strain.end_of_gross_slip, fem.output.slip_threshold)
    threshold = float(cfg["fem"]["output"]["slip_threshold"])
    fem = {"nip_angle": end_of_gross_slip(mean["angle_deg"], mean["shear"], mean["pressure"], mu, threshold),
           "peak_pressure": float(mean["pressure"].max()),
           "gap_relative_density": rho_fem,
           "roll_force_per_width": ft["force_per_width"],
           "roll_torque_per_width": ft["torque_per_width_shear"]}

    jo = {"nip_angle": johanson_summary["nip_angle_deg"], "peak_pressure": johanson_summary["peak_pressure_Pa"],
          "gap_relative_density": johanson_summary["gap_relative_density"],
          "roll_force_per_width": johanson_summary["roll_force_per_width_N_per_m"],
          "roll_torque_per_width": johanson_summary["roll_torque_per_width_N"],
          "compressibility_K": johanson_summary["compressibility_K"]}
    rms_feed = profile_rms_error(mean["angle_deg"], mean["pressure"],
                                 johanson_profile["angle_deg"], johanson_profile["pressure"])

    # Johanson at the FEM's gap density
    press = press_and_powder(cfg)
    rho_floor = max(float(cfg["fem"]["inlet_relative_density"]), float(material_meta.get("rho_usable_min", 0.0)))
    window = str(cfg["johanson"]["compressibility_window"])
    at = solve_operating_point(stress_of_density, rho_fem, rho_floor, press, window,
                               float(material_meta.get("rho_usable_max", 1.0)))
    theta = np.union1d(np.linspace(0.0, at["theta_s"], 301), [at["alpha"]])
    p_at = J.pressure_profile(theta, at["peak_pressure"], press["delta_e"], press["phi_w"], at["K"],
                              press["gap"], press["diameter"], alpha=at["alpha"])
    jo_at = {"nip_angle": math.degrees(at["alpha"]), "peak_pressure": at["peak_pressure"],
             "gap_relative_density": rho_fem, "roll_force_per_width": at["force_total"] / press["width"],
             "roll_torque_per_width": at["torque_total"] / press["width"], "compressibility_K": at["K"]}
    rms_at = profile_rms_error(mean["angle_deg"], mean["pressure"], np.degrees(theta), p_at)
    table = comparison_table(fem, jo, jo_at)
    table["note"] = ""
    entry = float(fem_summary.get("roll_entry_angle_deg", math.nan))
    table.loc[table["quantity"] == "nip_angle", "note"] = (
        f"FEM: end of gross slip, from the gap the first tau >= {threshold:g} mu p, mu = {mu}"
        + (f"; no gross slip on the FEM's arc: the nip angle is at or beyond its entry ({entry:.4g} deg)"
           if math.isclose(fem["nip_angle"], entry, rel_tol=1e-9) else ""))
    table.loc[table["quantity"] == "roll_torque_per_width", "note"] = (
        f"FEM: R^2 int tau dtheta (signed); FEM R^2 int p sin(theta) dtheta = {ft['torque_per_width_pressure']:.4g}")
    table.loc[table["quantity"] == "compressibility_K", "note"] = "Johanson only (die-curve fit)"
    rms_row = {"quantity": "profile_rms_error", "unit": "-", "fem": math.nan, "johanson": rms_feed,
               "fem_over_johanson": math.nan, "johanson_at_fem_density": rms_at,
               "fem_over_johanson_at_fem_density": math.nan,
               "note": "RMS(p_FEM - p_J) / max p_J on the FEM angles within the Johanson range"}
    table = pd.concat([table, pd.DataFrame([rms_row])], ignore_index=True)
    scalars = {k: v for k, v in fem_summary.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    reported = {k: scalars[k] for k in FEM_REPORTED_KEYS if k in scalars} or scalars
    return {"table": table, "fem_mean_profile": mean, "johanson_at_fem": pd.DataFrame(
        {"angle_deg": np.degrees(theta), "pressure": p_at}), "fem_reported": reported,
        "window_start": window_start}


def write_markdown(path: str | Path, table: pd.DataFrame, fem_reported: Mapping, scene: str,
                   window_start: float) -> None:
    lines = [f"# FEM versus Johanson, scene `{scene}`", "",
             f"FEM profile: mean over t >= {window_start:.4g} s and both rolls. "
             "Johanson: a-priori feed mass balance, and at the FEM's gap density.", "",
             "| quantity | unit | FEM | Johanson | FEM/J | Johanson at FEM rho | FEM/J(rho_FEM) | note |",
             "|---|---|---|---|---|---|---|---|"]
    for _, r in table.iterrows():
        lines.append(f"| {r['quantity']} | {r['unit']} | {r['fem']:.4g} | {r['johanson']:.4g} | "
                     f"{r['fem_over_johanson']:.3g} | {r['johanson_at_fem_density']:.4g} | "
                     f"{r['fem_over_johanson_at_fem_density']:.3g} | {r['note']} |")
    nip = table.set_index("quantity").loc["nip_angle"]
    lines += ["", "Expected agreement: a published comparison of plane-strain FEM with Johanson's model "
              "(\"Modeling the powder roll compaction process: comparison of 2-D finite element method and "
              "the rolling theory for granular solids\", Powder Technol. 221 (2012) 90-100) found the nip "
              "angles within 25 % and Johanson's gap stresses generally larger than the FEM's. "
              f"Here the FEM nip angle is {100 * (nip['fem_over_johanson'] - 1):+.1f} % off Johanson's "
              f"({100 * (nip['fem_over_johanson_at_fem_density'] - 1):+.1f} % at the FEM's gap density)."]
    if fem_reported:
        lines += ["", "FEM summary.json as reported: " + ", ".join(f"{k} = {v:.4g}" for k, v in fem_reported.items())]
    write_text_atomic(path, "\n".join(lines) + "\n")


def plot_crosscheck(result: Mapping, johanson_profile: pd.DataFrame, johanson_summary: Mapping,
                    path: str | Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    mean = result["fem_mean_profile"]
    tab = result["table"].set_index("quantity")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.semilogy(mean["angle_deg"], mean["pressure"] / 1e6, "k-", lw=2, label="FEM, mean")
    roll_cols = [c for c in mean.columns if c.startswith("pressure_")]
    for col, grey in zip(roll_cols, np.linspace(0.35, 0.7, max(len(roll_cols), 1))):
        ax.semilogy(mean["angle_deg"], mean[col] / 1e6, lw=0.8, color=str(grey), label=f"FEM, roll {col[9:]}")
    ax.semilogy(johanson_profile["angle_deg"], johanson_profile["pressure"] / 1e6, "C0--",
                label=f"Johanson, feed balance (ρ_gap {johanson_summary['gap_relative_density']:.3f})")
    at = result["johanson_at_fem"]
    ax.semilogy(at["angle_deg"], at["pressure"] / 1e6, "C1:",
                label=f"Johanson at FEM ρ_gap {tab.loc['gap_relative_density', 'fem']:.3f}")
    ax.axvline(tab.loc["nip_angle", "fem"], color="k", lw=0.8)
    ax.axvline(tab.loc["nip_angle", "johanson"], color="C0", lw=0.8, ls="--")
    ax.axvline(tab.loc["nip_angle", "johanson_at_fem_density"], color="C1", lw=0.8, ls=":")
    ax.set_xlabel("roll angle θ from the narrowest gap [deg]")
    ax.set_ylabel("roll pressure [MPa]")
    ax.set_title("FEM vs Johanson (vertical lines: end of gross slip / nip angle)", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    savefig_atomic(fig, path, dpi=130, bbox_inches="tight")
    plt.close(fig)


def run_files(cfg: Mapping, fem_summary_path, fem_profile_path, johanson_summary_path, johanson_profile_path,
              out_csv, out_md, out_png) -> dict:
    from workflow_scripts.johanson.operating_point import die_compaction_law

    fem_summary = json.loads(Path(fem_summary_path).read_text())
    fem_profile = read_roll_profile(fem_profile_path)
    j_summary = json.loads(Path(johanson_summary_path).read_text())
    j_profile = pd.read_csv(johanson_profile_path)
    law, meta = die_compaction_law(cfg)
    result = crosscheck(cfg, fem_summary, fem_profile, j_summary, j_profile, law, meta)
    write_csv_atomic(result["table"], out_csv)
    write_markdown(out_md, result["table"], result["fem_reported"], cfg["scene"], result["window_start"])
    plot_crosscheck(result, j_profile, j_summary, out_png)
    return result


def main(argv: Sequence[str] | None = None) -> int:
    from workflow_scripts.common.config import load_config
    from workflow_scripts.common.validation import validate_config

    ap = argparse.ArgumentParser(description="FEM versus Johanson cross-check for a scene")
    ap.add_argument("--scene", action="append", default=[], help="scene name or overlay YAML (repeatable)")
    ap.add_argument("--results", required=True, help="results/<scene> folder (reads fem/ and johanson/)")
    args = ap.parse_args(argv)
    cfg = validate_config(load_config(*args.scene))
    res = Path(args.results)
    out = res / "crosscheck"
    try:
        result = run_files(cfg, res / "fem" / "summary.json", res / "fem" / "roll_profile.csv",
                           res / "johanson" / "summary.json", res / "johanson" / "profile.csv",
                           out / "fem_vs_johanson.csv", out / "fem_vs_johanson.md", out / "fem_vs_johanson.png")
    except (OSError, ValueError) as exc:
        print(f"crosscheck: {exc}", file=sys.stderr)
        return 1
    print(result["table"].to_string(index=False))
    return 0


def from_snakemake(smk) -> None:
    i, o = smk.input, smk.output
    res = run_files(smk.config, i.fem_summary, i.fem_profile, i.summary, i.profile, o.table, o.report, o.plot)
    print(res["table"].to_string(index=False))


if __name__ == "__main__":
    from workflow_scripts.common.entry import run_stage

    run_stage(globals(), from_snakemake, main)
