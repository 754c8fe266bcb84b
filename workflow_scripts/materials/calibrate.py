"""Calibrating density-dependent DPC functions (beyond Mazor 2018).

Two entry points:

* ``tables``: fit the functional forms of the material file to tabulated DPC data (Abaqus layout
  already converted to CSV, e.g. tests/fixtures/panos2007_ph102) and write a material file with the
  fit residuals next to each function.
* ``die``: fit d(rho), beta(rho), R(rho), p_b(rho) to closed-die compaction data (CSV columns
  ``rho, axial_stress, radial_stress`` [Pa, compression positive]; optional ``diametral_strength``
  and ``uniaxial_strength`` [Pa] for the shear line), write a material file and a plot of data
  against fit.

Die-data method (standard DPC calibration, e.g. Cunningham et al. 2004; Han et al. 2008):
from each die point, p = (s_a + 2 s_r)/3, q = s_a - s_r. The shear line at a density comes from
the diametral (Brazilian) strength s_d and the uniaxial compressive strength s_c of compacts at
that density: diametral test at failure p = 2 s_d / 3, q = sqrt(13) s_d (disc centre, plane
stress), uniaxial compression p = s_c / 3, q = s_c; the line through both points gives d and
tan(beta) (:func:`shear_line_from_strengths`).
Without strengths, d and beta are taken from a reference material (``--shear-from``).
With the shear line known, the die point lies on the cap and flows uniaxially (the closed-die
rigid-plastic state, :func:`workflow_scripts.materials.dpc.closed_die_rigid_plastic`), which gives
R and p_a from the two equations q = 2 (p - p_a) c^2 / (3 R^2) and F_c = 0, solved per point.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd
import yaml
from scipy import optimize

from workflow_scripts.common.atomic import savefig_atomic, write_text_atomic
from workflow_scripts.common.config import REPO_ROOT
from workflow_scripts.materials import dpc

FIXTURES = REPO_ROOT / "tests" / "fixtures" / "panos2007_ph102"


# ---------------------------------------------------------------------------------------------
# Fitting a density function
def fit_density_function(rho, values, form: str, degree: int):
    """Least-squares fit of value(rho) with form 'poly' (sum c_k rho^k) or 'exp_poly'
    (exp(sum c_k rho^k), fitted on ln value). Returns (coefficients list, max relative residual)."""
    rho = np.asarray(rho, dtype=float)
    values = np.asarray(values, dtype=float)
    if form not in dpc.FORMS:
        raise ValueError(f"form = {form!r}: must be one of {dpc.FORMS}")
    if not 0 <= degree <= dpc.MAX_DEGREE:
        raise ValueError(f"degree = {degree}: must lie in [0, {dpc.MAX_DEGREE}]")
    if rho.size < degree + 1:
        raise ValueError(f"need at least {degree + 1} points for degree {degree}, got {rho.size}")
    if np.any(~np.isfinite(values)) or np.any(~np.isfinite(rho)):
        raise ValueError("fit_density_function: NaN/inf in the data")
    if form == "exp_poly":
        if np.any(values <= 0):
            raise ValueError("exp_poly fit needs positive values")
        coeffs = np.polynomial.polynomial.polyfit(rho, np.log(values), degree)
        fitted = np.exp(np.polynomial.polynomial.polyval(rho, coeffs))
    else:
        coeffs = np.polynomial.polynomial.polyfit(rho, values, degree)
        fitted = np.polynomial.polynomial.polyval(rho, coeffs)
    scale = np.where(np.abs(values) > 0, np.abs(values), 1.0)
    return [float(c) for c in coeffs], float(np.max(np.abs(fitted - values) / scale))


def _function_entry(key, form, coeffs, residual, source, unit, note=""):
    stem_form = {"poly": "sum_k c_k rho^k", "exp_poly": "exp(sum_k c_k rho^k)"}[form]
    entry = {"form": form, "expression": f"{key} = {stem_form} [{unit}]", "unit": unit,
             "coefficients": [float(f"{c:.10g}") for c in coeffs],
             "fit_max_relative_residual": round(residual, 4), "source": source}
    if note:
        entry["note"] = note
    return entry


class _BlockDumper(yaml.SafeDumper):
    """Safe YAML dumper writing multi-line strings as literal blocks (readable notes)."""


_BlockDumper.add_representer(str, lambda dumper, value: dumper.represent_scalar(
    "tag:yaml.org,2002:str", value, style="|" if "\n" in value else None))


def write_material_file(path: str | Path, material: dict, header: str = "") -> Path:
    """Write a material mapping as YAML atomically; it is validated by loading it back."""
    dpc.material_from_dict(material, name=Path(path).stem)          # refuse before writing
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    text += yaml.dump(material, Dumper=_BlockDumper, sort_keys=False, width=110)
    return write_text_atomic(path, text)


# ---------------------------------------------------------------------------------------------
# Tabulated (Abaqus-layout) data -> material file
TABLE_FORMS = {   # key: (form, degree)
    "cohesion": ("exp_poly", 3), "friction_angle": ("poly", 2), "cap_eccentricity": ("poly", 2),
    "hydrostatic_yield": ("exp_poly", 3), "youngs_modulus": ("exp_poly", 3), "poisson_ratio": ("poly", 3),
}


PANOS_NOTES = """\
Mazor et al. 2018 (Powder Technol. 337) took their PH101 calibration from their ref. [16]; its
numbers could not be obtained here. Han et al. 2008 (Int. J. Solids Struct. 45, 3088-3106,
"A modified Drucker-Prager Cap model for die compaction simulation of pharmaceutical powders")
calibrated PH101, but their tabulated coefficients were not available either. This file therefore
uses the best complete published MCC calibration found: Avicel PH-102 (same MCC chemistry, coarser
grade), tabulated in Abaqus layout by Panos 2007 as published in the public repository
taha-re/manuscript-data-density-dependent-friction-tableting (files c-dpc-table-P.txt,
c-cap-table.txt, c-elastic-table.txt; copies in tests/fixtures/panos2007_ph102). Treat the numbers
as representative of PH101, not as PH101 measurements.
Functional forms are least-squares fits of those tables over the valid range (residuals per
function below). The cap hardening table is p_b versus volumetric plastic strain with
strain = ln(rho / 0.3), so p_b is a function of the plastic relative density. alpha = 0.01 is Mazor's
value (the source table has alpha = 0). True density 1560 kg/m^3 is Mazor's (Table 2).
Outside the valid range, material functions clamp the density with a warning (out_of_range: clamp);
set out_of_range: refuse to make that an error.
Regenerate: python -m workflow_scripts.materials.calibrate tables --out config/materials/mcc_ph101.yaml
"""


def material_from_tables(dpc_csv, cap_csv, elastic_csv, rho_range=(0.3, 0.93), rho0_cap=0.3,
                         alpha=0.01, true_density=1560.0, source="", name="", notes="") -> dict:
    """Fit the material-file functions to Abaqus-layout DPC tables (MPa, degrees; see fixtures README).

    cap_csv gives p_b against volumetric plastic strain; rho = rho0_cap exp(strain).
    Points within rho_range are fitted; rho_range becomes the valid range of the material.
    """
    lo, hi = rho_range
    tab = pd.read_csv(dpc_csv)
    cap = pd.read_csv(cap_csv)
    el = pd.read_csv(elastic_csv)
    cap["rho"] = rho0_cap * np.exp(cap["volumetric_plastic_strain"])
    sel = lambda df: df[(df["rho"] >= lo - 1e-6) & (df["rho"] <= hi + 1e-6)]
    tab, cap, el = sel(tab), sel(cap), sel(el)
    data = {
        "cohesion": (tab["rho"], tab["cohesion_MPa"] * 1e6, "Pa"),
        "friction_angle": (tab["rho"], np.radians(tab["friction_angle_deg"]), "rad"),
        "cap_eccentricity": (tab["rho"], tab["cap_eccentricity"], "-"),
        "hydrostatic_yield": (cap["rho"], cap["hydrostatic_yield_MPa"] * 1e6, "Pa"),
        "youngs_modulus": (el["rho"], el["youngs_modulus_MPa"] * 1e6, "Pa"),
        "poisson_ratio": (el["rho"], el["poisson_ratio"], "-"),
    }
    functions = {}
    for key, (r, v, unit) in data.items():
        form, degree = TABLE_FORMS[key]
        coeffs, res = fit_density_function(r, v, form, degree)
        functions[key] = _function_entry(key, form, coeffs, res, source, unit,
                                         note=f"least-squares fit of {len(r)} tabulated points, rho in [{lo}, {hi}]")
    folder = Path(dpc_csv).resolve().parent
    try:
        folder = folder.relative_to(REPO_ROOT)
    except ValueError:
        pass
    return {"name": name, "source": source, "notes": notes, "data_tables": str(folder),
            "cap_reference_density": float(rho0_cap), "true_density": float(true_density),
            "alpha": float(alpha), "relative_density_range": [float(lo), float(hi)], "out_of_range": "clamp",
            "functions": functions}


# ---------------------------------------------------------------------------------------------
# Die-compaction data -> cap parameters
def shear_line_from_strengths(diametral_strength, uniaxial_strength):
    """Cohesion d [Pa] and friction angle beta [rad] through the diametral and uniaxial failure points.

    Diametral compression at failure (disc centre, plane stress): sigma = (s_d, -3 s_d) ->
    p = 2 s_d / 3, q = sqrt(13) s_d; simple compression: p = s_c / 3, q = s_c (compression positive p).
    The shear line q = d + p tan(beta) through both points.
    """
    sd = np.asarray(diametral_strength, dtype=float)
    sc = np.asarray(uniaxial_strength, dtype=float)
    p1, q1 = 2.0 * sd / 3.0, math.sqrt(13.0) * sd
    p2, q2 = sc / 3.0, sc
    tb = (q2 - q1) / (p2 - p1)
    d = q1 - p1 * tb
    return d, np.arctan(tb)


def cap_from_die_point(p, q, d, beta, alpha):
    """Cap eccentricity R and origin p_a [Pa] from a die point on the cap with uniaxial flow.

    Solves q = 2 (p - p_a) c^2 / (3 R^2) and (p - p_a)^2 + (R q / c)^2 = R^2 (d + p_a tan beta)^2
    (Eq. 4, c = 1 + alpha - alpha/cos beta) for (R, p_a), one die point at a time.
    """
    c = 1.0 + alpha - alpha / math.cos(beta)
    tb = math.tan(beta)

    def residual(pa):
        x = p - pa
        R = c * math.sqrt(2.0 * x / (3.0 * q))
        return math.hypot(x, R * q / c) - R * (d + pa * tb)

    # p_a in (lo, p): R -> 0 as p_a -> p (residual > 0 near p, < 0 for small p_a when q is large)
    hi = p * (1 - 1e-12)
    lo = -d / tb if tb > 0 else -p
    grid = np.linspace(lo, hi, 400)
    vals = np.array([residual(g) for g in grid])
    sign = np.where(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
    if sign.size == 0:
        raise ValueError(f"die point p = {p:.4g} Pa, q = {q:.4g} Pa has no cap with uniaxial flow for "
                         f"d = {d:.4g} Pa, beta = {math.degrees(beta):.3g} deg (is the point below the shear line?)")
    i = sign[-1]
    pa = optimize.brentq(residual, grid[i], grid[i + 1], xtol=1e-12 * max(p, 1.0))
    R = c * math.sqrt(2.0 * (p - pa) / (3.0 * q))
    return R, pa


def fit_die_data(die: pd.DataFrame, reference: dpc.Material | None = None, alpha=0.01,
                 true_density=1560.0, forms=None, name="", source="") -> tuple[dict, pd.DataFrame]:
    """Fit d, beta, R, p_b (and keep E, nu from ``reference``) to die-compaction data.

    die: columns rho, axial_stress, radial_stress [Pa]; optional diametral_strength,
    uniaxial_strength [Pa]. Without both strength columns, d and beta come from ``reference``.
    Returns (material mapping, per-point table of derived p, q, d, beta, R, p_a, p_b).
    """
    forms = dict(TABLE_FORMS, **(forms or {}))
    for col in ("rho", "axial_stress", "radial_stress"):
        if col not in die:
            raise ValueError(f"die data lacks column '{col}' (need rho, axial_stress, radial_stress)")
    die = die.sort_values("rho").reset_index(drop=True)
    if die[["rho", "axial_stress", "radial_stress"]].isna().any().any():
        raise ValueError("die data contain NaN in rho/axial_stress/radial_stress")
    rho = die["rho"].to_numpy(float)
    sa = die["axial_stress"].to_numpy(float)
    sr = die["radial_stress"].to_numpy(float)
    if np.any(sr >= sa):
        i = int(np.argmax(sr >= sa))
        raise ValueError(f"die point rho = {rho[i]}: radial_stress {sr[i]} >= axial_stress {sa[i]} (need s_a > s_r)")
    p = (sa + 2.0 * sr) / 3.0
    q = sa - sr
    if {"diametral_strength", "uniaxial_strength"} <= set(die.columns):
        d, beta = shear_line_from_strengths(die["diametral_strength"], die["uniaxial_strength"])
        shear_src = "diametral and uniaxial strengths in the die data"
    elif reference is not None:
        d, beta = reference.cohesion(rho), reference.friction_angle(rho)
        shear_src = f"reference material {reference.name}"
    else:
        raise ValueError("die data without diametral_strength/uniaxial_strength need a reference material for d, beta")
    R = np.empty_like(rho)
    pa = np.empty_like(rho)
    for i in range(rho.size):
        R[i], pa[i] = cap_from_die_point(p[i], q[i], float(d[i]), float(beta[i]), alpha)
    pb = pa + R * (d + pa * np.tan(beta))
    points = pd.DataFrame({"rho": rho, "p": p, "q": q, "cohesion": d, "friction_angle": beta,
                           "cap_eccentricity": R, "cap_origin": pa, "hydrostatic_yield": pb})
    functions = {}
    units = {"cohesion": "Pa", "friction_angle": "rad", "cap_eccentricity": "-", "hydrostatic_yield": "Pa"}
    for key, unit in units.items():
        form, degree = forms[key]
        coeffs, res = fit_density_function(rho, points[key], form, degree)
        src = shear_src if key in ("cohesion", "friction_angle") else "closed-die data (rigid-plastic cap point)"
        functions[key] = _function_entry(key, form, coeffs, res, src, unit)
    for key in ("youngs_modulus", "poisson_ratio"):
        if reference is None:
            raise ValueError("elastic functions need a reference material (die loading data do not give E, nu)")
        fn = getattr(reference, key)
        functions[key] = {"form": fn.form, "coefficients": list(fn.coefficients), "unit": dpc.FUNCTION_KEYS[key][1],
                          "source": f"reference material {reference.name}"}
    material = {"name": name, "source": source, "true_density": float(true_density), "alpha": float(alpha),
                "relative_density_range": [float(rho.min()), float(rho.max())], "out_of_range": "clamp",
                "functions": functions}
    return material, points


def synthesise_die_data(mat: dpc.Material, rho, with_strengths=True) -> pd.DataFrame:
    """Die data a material predicts in the rigid-plastic limit (and the strengths on its shear line)."""
    curve = dpc.closed_die_rigid_plastic(mat, rho)
    out = curve[["rho", "axial_stress", "radial_stress"]].copy()
    if with_strengths:
        d = mat.cohesion(rho)
        tb = np.tan(mat.friction_angle(rho))
        # invert shear_line_from_strengths: q = d + p tan(beta) at both failure states
        out["diametral_strength"] = d / (math.sqrt(13.0) - 2.0 * tb / 3.0)
        out["uniaxial_strength"] = d / (1.0 - tb / 3.0)
    return out


def plot_fit(points: pd.DataFrame, material: dpc.Material, die: pd.DataFrame, png: str | Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = np.linspace(material.rho_min, material.rho_max, 200)
    fig, axes = plt.subplots(2, 3, figsize=(12, 7))
    panels = [("cohesion", 1e-6, "d [MPa]"), ("friction_angle", 180 / math.pi, "beta [deg]"),
              ("cap_eccentricity", 1.0, "R [-]"), ("hydrostatic_yield", 1e-6, "p_b [MPa]")]
    for ax, (key, s, label) in zip(axes.flat, panels):
        ax.plot(points["rho"], points[key] * s, "o", label="from data")
        ax.plot(r, getattr(material, key)(r) * s, "-", label="fit")
        ax.set_xlabel("relative density [-]"); ax.set_ylabel(label); ax.legend()
    curve = dpc.closed_die_rigid_plastic(material, r)
    ax = axes.flat[4]
    ax.semilogy(die["rho"], die["axial_stress"] / 1e6, "o", label="axial (data)")
    ax.semilogy(die["rho"], die["radial_stress"] / 1e6, "s", label="radial (data)")
    ax.semilogy(r, curve["axial_stress"] / 1e6, "-", label="axial (fit)")
    ax.semilogy(r, curve["radial_stress"] / 1e6, "--", label="radial (fit)")
    ax.set_xlabel("relative density [-]"); ax.set_ylabel("die stress [MPa]"); ax.legend()
    ax = axes.flat[5]
    ax.plot(die["rho"], die["radial_stress"] / die["axial_stress"], "o", label="data")
    ax.plot(r, curve["radial_stress"] / curve["axial_stress"], "-", label="fit")
    ax.set_xlabel("relative density [-]"); ax.set_ylabel("radial / axial [-]"); ax.legend()
    fig.suptitle(f"DPC calibration from closed-die data: {material.name}")
    fig.tight_layout()
    savefig_atomic(fig, png, dpi=110)
    plt.close(fig)
    return Path(png)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("tables", help="fit material functions to Abaqus-layout tables")
    t.add_argument("--dir", default=str(FIXTURES), help="folder with dpc.csv, cap.csv, elastic.csv")
    t.add_argument("--rho-range", type=float, nargs=2, default=(0.3, 0.93))
    t.add_argument("--out", required=True)
    t.add_argument("--name", default="MCC Avicel PH-102 (Panos 2007 tables), representative for PH101")
    t.add_argument("--source", default="Panos 2007, MCC Avicel PH-102 DPC tables as published in "
                   "github.com/taha-re/manuscript-data-density-dependent-friction-tableting (7610be25)")
    d = sub.add_parser("die", help="fit d, beta, R, p_b to closed-die data CSV")
    d.add_argument("csv", help="columns rho, axial_stress, radial_stress [Pa]; optional diametral_strength, uniaxial_strength")
    d.add_argument("--reference", default="config/materials/mcc_ph101.yaml",
                   help="material for E, nu (and d, beta when the CSV has no strengths)")
    d.add_argument("--alpha", type=float, default=0.01)
    d.add_argument("--out", required=True, help="material file to write")
    d.add_argument("--plot", help="PNG of data against fit")
    d.add_argument("--name", default="calibrated from die data")
    args = ap.parse_args(argv)
    if args.cmd == "tables":
        mat = material_from_tables(Path(args.dir) / "dpc.csv", Path(args.dir) / "cap.csv",
                                   Path(args.dir) / "elastic.csv", rho_range=tuple(args.rho_range),
                                   source=args.source, name=args.name, notes=PANOS_NOTES)
        write_material_file(args.out, mat, header="written by: python -m workflow_scripts.materials.calibrate tables")
    else:
        ref = dpc.load_material(args.reference)
        die = pd.read_csv(args.csv)
        mat, points = fit_die_data(die, reference=ref, alpha=args.alpha, name=args.name, source=f"die data {args.csv}")
        write_material_file(args.out, mat, header=f"written by: python -m workflow_scripts.materials.calibrate die {args.csv}")
        if args.plot:
            plot_fit(points, dpc.material_from_dict(mat), die, args.plot)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
