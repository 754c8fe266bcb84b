"""Materials stage: DPC plots, closed-die curve, and the FreeFEM-versus-Python die verification.

Steps (rules/materials.smk runs each as one rule):

* ``freefem``: write params.idp (material + die case) and run freefem/die_compaction.edp
  (homogeneous block, frictionless walls, imposed punch displacement) -> die_freefem.csv.
* ``report``: the Python closed-die curve (workflow_scripts.materials.dpc) -> die_curve.csv; the comparison
  with the FreeFEM case -> die_verification.json (fails when the axial stress differs by more than
  materials.die_check.axial_tolerance or the radial/axial ratio by more than ratio_tolerance);
  plots yield_surface.png (p-q plane at materials.plot_densities), die_curve.png,
  material_functions.png.

Standalone::

    python -m workflow_scripts.materials.die_freefem --scene ci --out results/ci/materials
    python -m workflow_scripts.materials.report --scene ci --out results/ci/materials --freefem-csv results/ci/materials/die_freefem.csv
"""

import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from workflow_scripts.common.atomic import (
    savefig_atomic,
    write_csv_atomic,
    write_json_atomic,
)
from workflow_scripts.common.config import REPO_ROOT
from workflow_scripts.common.freefem import FREEFEM_DIR, run_freefem, write_params_idp
from workflow_scripts.materials import dpc

DIE_SCRIPT = FREEFEM_DIR / "materials" / "die_compaction.edp"


def material_path(cfg: Mapping) -> Path:
    p = Path(cfg["fem"]["material"])
    return p if p.is_absolute() else REPO_ROOT / p


def die_settings(cfg: Mapping) -> dict:
    """materials.die_check of a validated config (the schema fills every default)."""
    return dict(cfg["materials"]["die_check"])


# ---------------------------------------------------------------------------------------------
# FreeFEM die case
def die_freefem_params(mat: dpc.Material, die: Mapping, output: str) -> dict:
    """params.idp contents for freefem/die_compaction.edp: material + die-case parameters."""
    params = dpc.material_freefem_params(mat)
    params.update(dieRhoStart=float(die["rho_start"]), dieRhoEnd=float(die["rho_end"]), dieSteps=int(die["steps"]),
                  dieNx=int(die["nx"]), dieNy=int(die["ny"]), dieWidth=float(die["side"]),
                  dieHeight=float(die["side"]), dieNewtonTol=float(die["newton_tolerance"]),
                  dieMaxIter=int(die["max_iterations"]), dieVerbose=0, dieOutput=output)
    return params


def run_die_freefem(mat: dpc.Material, die: Mapping, csv_out: str | Path, log: str | Path | None = None,
                    workdir: str | Path | None = None, cfg: Mapping | None = None) -> pd.DataFrame:
    """Run the FreeFEM closed-die case; returns its table (also written to csv_out)."""
    csv_out = Path(csv_out).resolve()
    workdir = Path(workdir) if workdir else csv_out.parent / "freefem_die"
    workdir.mkdir(parents=True, exist_ok=True)
    raw = "die_raw.csv"
    write_params_idp(workdir / "params.idp", die_freefem_params(mat, die, raw),
                     header=f"closed-die verification of {mat.name}")
    run_freefem(DIE_SCRIPT, workdir, log=log, cfg=cfg)   # cfg: software.runtime (host by default)
    table = pd.read_csv(workdir / raw)
    if table.empty or table.isna().any().any():
        raise RuntimeError(f"FreeFEM die case wrote an empty or NaN table: {workdir / raw}")
    if len(table) != int(die["steps"]):
        raise RuntimeError(f"FreeFEM die case wrote {len(table)} steps, expected {die['steps']}")
    write_csv_atomic(table, csv_out, float_format=None)
    return table


# ---------------------------------------------------------------------------------------------
# Comparison and plots
def compare_die(ff: pd.DataFrame, mat: dpc.Material, rho_start: float, rho_end: float) -> tuple[pd.DataFrame, dict]:
    """FreeFEM die table against the Python closed-die path with the same increments.

    The FreeFEM case takes the same logarithmic increments as :func:`dpc.integrate_closed_die`
    with ``len(ff)`` steps, so the two agree to the return tolerance when the FE assembly, the
    stress update and the density bookkeeping are right; their difference is the verification.
    The difference to the step-converged Python curve (:func:`dpc.closed_die_curve`) is the
    time-discretisation error of the case, reported as well (largest where the stress path turns
    from the shear line onto the cap within the first steps).
    """
    steps = len(ff)
    twin = dpc.integrate_closed_die(mat, rho_start, rho_end, steps).iloc[1:].reset_index(drop=True)
    conv = dpc.closed_die_curve(mat, ff["rho"].to_numpy(float), rho_start=rho_start)
    cmp = pd.DataFrame({
        "rho": ff["rho"], "rho_python": twin["rho"],
        "axial_freefem": ff["axial_stress"], "axial_python": twin["axial_stress"],
        "radial_freefem": ff["radial_stress"], "radial_python": twin["radial_stress"],
        "rho_plastic_freefem": ff["rho_plastic"], "rho_plastic_python": twin["rho_plastic"],
        "axial_converged": conv["axial_stress"], "radial_converged": conv["radial_stress"]})

    def rel(a, b):
        return (cmp[a] - cmp[b]).abs() / cmp[b].abs()

    cmp["axial_rel_error"] = rel("axial_freefem", "axial_python")
    ratio_ff = cmp["radial_freefem"] / cmp["axial_freefem"]
    ratio_py = cmp["radial_python"] / cmp["axial_python"]
    cmp["ratio_rel_error"] = (ratio_ff - ratio_py).abs() / ratio_py.abs()
    cmp["axial_rel_error_vs_converged"] = rel("axial_freefem", "axial_converged")
    ratio_cv = cmp["radial_converged"] / cmp["axial_converged"]
    cmp["ratio_rel_error_vs_converged"] = (ratio_ff - ratio_cv).abs() / ratio_cv.abs()
    if cmp.isna().any().any():
        raise RuntimeError("die comparison produced NaN (zero stress in the Python curve?)")
    late = cmp["rho"] >= rho_start * 1.05
    stats = {"axial_max_rel_error": float(cmp["axial_rel_error"].max()),
             "ratio_max_rel_error": float(cmp["ratio_rel_error"].max()),
             "density_max_abs_difference": float((cmp["rho"] - cmp["rho_python"]).abs().max()),
             "axial_max_rel_error_vs_converged": float(cmp["axial_rel_error_vs_converged"].max()),
             "ratio_max_rel_error_vs_converged": float(cmp["ratio_rel_error_vs_converged"].max()),
             "axial_max_rel_error_vs_converged_above_1.05_rho_start": float(cmp.loc[late, "axial_rel_error_vs_converged"].max()),
             "yield_max_over_pb": float((ff["yield_max"] / mat.hydrostatic_yield(ff["rho_plastic"])).max()),
             "homogeneity_max": float(ff["homogeneity"].max()),
             "newton_iterations_max": int(ff["newton_iterations"].max()),
             "rho_range": [float(ff["rho"].min()), float(ff["rho"].max())], "steps": int(steps)}
    return cmp, stats


def _save(fig, png: Path) -> None:
    import matplotlib.pyplot as plt

    savefig_atomic(fig, png, dpi=110)
    plt.close(fig)


def yield_surface_curve(mat: dpc.Material, rho: float, n: int = 400):
    """(p, q) [Pa] points of the composite DPC surface at density rho, from the tension apex to p_b."""
    d, beta, tb, R, pb, pa, qs, c = dpc._params(mat, rho)
    p_apex = -d / tb
    p_t = pa - mat.alpha * qs * np.sin(beta)
    p_shear = np.linspace(p_apex, p_t, n // 3)
    q_shear = d + p_shear * tb
    centre_q = (1 - mat.alpha / np.cos(beta)) * qs
    ang = np.linspace(np.pi / 2 + beta, np.pi / 2, n // 6)          # from the tangent point to the top
    p_tr = pa + mat.alpha * qs * np.cos(ang)
    q_tr = centre_q + mat.alpha * qs * np.sin(ang)
    th = np.linspace(np.pi / 2, 0.0, n // 2)
    p_cap = pa + R * qs * np.cos(th)
    q_cap = c * qs * np.sin(th)
    return np.r_[p_shear, p_tr, p_cap], np.r_[q_shear, q_tr, q_cap]


def plot_yield_surfaces(mat: dpc.Material, densities: Sequence[float], die_path: pd.DataFrame, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 6))
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(densities)))
    for rho, col in zip(densities, colors):
        p, q = yield_surface_curve(mat, rho)
        ax.plot(p / 1e6, q / 1e6, color=col, label=f"rho = {rho:.2f}")
        ax.plot([dpc.cap_origin(mat, rho) / 1e6], [0], "|", color=col, ms=10)
    ax.plot(die_path["p"] / 1e6, die_path["q"] / 1e6, "k--", lw=1.2, label="closed-die path (elastoplastic)")
    ax.set_xlabel("p = -tr(sigma)/3 [MPa]")
    ax.set_ylabel("q (von Mises) [MPa]")
    ax.set_xlim(left=min(-0.05 * ax.get_xlim()[1], ax.get_xlim()[0]))
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"DPC yield surface (shear line, transition, cap; ticks: p_a)\n{mat.name}", fontsize=9)
    fig.tight_layout()
    _save(fig, png)


def plot_die_curve(curve: pd.DataFrame, cmp: pd.DataFrame | None, png: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    a1.semilogy(curve["rho"], curve["axial_stress"] / 1e6, "C0-", label="axial, elastoplastic (Python)")
    a1.semilogy(curve["rho"], curve["radial_stress"] / 1e6, "C1-", label="radial, elastoplastic (Python)")
    a1.semilogy(curve["rho"], curve["axial_rigid_plastic"] / 1e6, "C0:", label="axial, rigid-plastic limit")
    a1.semilogy(curve["rho"], curve["radial_rigid_plastic"] / 1e6, "C1:", label="radial, rigid-plastic limit")
    a2.plot(curve["rho"], curve["radial_stress"] / curve["axial_stress"], "C2-", label="elastoplastic (Python)")
    a2.plot(curve["rho"], curve["radial_rigid_plastic"] / curve["axial_rigid_plastic"], "C2:", label="rigid-plastic limit")
    if cmp is not None:
        every = max(1, len(cmp) // 25)
        c = cmp.iloc[::every]
        a1.semilogy(c["rho"], c["axial_freefem"] / 1e6, "ko", ms=4, mfc="none", label="axial, FreeFEM die case")
        a1.semilogy(c["rho"], c["radial_freefem"] / 1e6, "ks", ms=4, mfc="none", label="radial, FreeFEM die case")
        a2.plot(c["rho"], c["radial_freefem"] / c["axial_freefem"], "ko", ms=4, mfc="none", label="FreeFEM die case")
    a1.set_xlabel("relative density (in die, under load) [-]"); a1.set_ylabel("stress [MPa]")
    a2.set_xlabel("relative density [-]"); a2.set_ylabel("radial / axial stress [-]")
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both"); a.legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    _save(fig, png)


def plot_material_functions(mat: dpc.Material, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = np.linspace(mat.rho_min, mat.rho_max, 300)
    tables = mat.metadata.get("data_tables")
    data = {}
    if tables:
        folder = Path(tables) if Path(tables).is_absolute() else REPO_ROOT / tables
        t = pd.read_csv(folder / "dpc.csv"); cap = pd.read_csv(folder / "cap.csv"); el = pd.read_csv(folder / "elastic.csv")
        cap["rho"] = float(mat.metadata.get("cap_reference_density", mat.rho_min)) * np.exp(cap["volumetric_plastic_strain"])
        data = {"cohesion": (t["rho"], t["cohesion_MPa"] * 1e6), "friction_angle": (t["rho"], np.radians(t["friction_angle_deg"])),
                "cap_eccentricity": (t["rho"], t["cap_eccentricity"]),
                "hydrostatic_yield": (cap["rho"], cap["hydrostatic_yield_MPa"] * 1e6),
                "youngs_modulus": (el["rho"], el["youngs_modulus_MPa"] * 1e6), "poisson_ratio": (el["rho"], el["poisson_ratio"])}
    panels = [("cohesion", 1e-6, "d [MPa]", True), ("friction_angle", 180 / math.pi, "beta [deg]", False),
              ("cap_eccentricity", 1.0, "R [-]", False), ("hydrostatic_yield", 1e-6, "p_b [MPa]", True),
              ("youngs_modulus", 1e-6, "E [MPa]", True), ("poisson_ratio", 1.0, "nu [-]", False)]
    fig, axes = plt.subplots(2, 3, figsize=(12, 7))
    for ax, (key, s, label, log) in zip(axes.flat, panels):
        ax.plot(r, getattr(mat, key)(r) * s, "C0-", label="material file (fit)")
        if key in data:
            x, y = data[key]
            m = (x >= mat.rho_min - 1e-6) & (x <= mat.rho_max + 1e-6)
            ax.plot(x[m], y[m] * s, "ko", ms=4, mfc="none", label="tabulated data")
        if key == "hydrostatic_yield":
            ax.plot(r, dpc.cap_origin(mat, r) * s, "C1--", label="p_a (cap origin)")
        if log:
            ax.set_yscale("log")
        ax.set_xlabel("relative density [-]"); ax.set_ylabel(label); ax.grid(alpha=0.3); ax.legend(fontsize=7)
    fig.suptitle(f"DPC density functions: {mat.name}", fontsize=9)
    fig.tight_layout()
    _save(fig, png)


def report(cfg: Mapping, out: Path, freefem_csv: Path | None) -> dict:
    """Python die curve, comparison with the FreeFEM case, plots. Raises when the check fails."""
    out.mkdir(parents=True, exist_ok=True)
    mat = dpc.load_material(material_path(cfg))
    die = die_settings(cfg)
    rho = np.linspace(float(die["rho_start"]), float(die["rho_end"]), 201)
    curve = dpc.closed_die_curve(mat, rho, rho_start=float(die["rho_start"]))
    rigid = dpc.closed_die_rigid_plastic(mat, rho)
    curve["axial_rigid_plastic"] = rigid["axial_stress"].to_numpy()
    curve["radial_rigid_plastic"] = rigid["radial_stress"].to_numpy()
    write_csv_atomic(curve, out / "die_curve.csv", float_format=None)
    path = dpc.integrate_closed_die(mat, float(die["rho_start"]), float(die["rho_end"]), 300)
    densities = cfg["materials"]["plot_densities"]
    plot_yield_surfaces(mat, densities, path, out / "yield_surface.png")
    plot_material_functions(mat, out / "material_functions.png")
    verdict = {"material": str(material_path(cfg)), "material_name": mat.name, "die_check": die}
    cmp = None
    if freefem_csv is not None:
        ff = pd.read_csv(freefem_csv)
        cmp, stats = compare_die(ff, mat, float(die["rho_start"]), float(die["rho_end"]))
        write_csv_atomic(cmp, out / "die_comparison.csv", float_format=None)
        verdict.update(stats)
        verdict["passed"] = bool(stats["axial_max_rel_error"] <= float(die["axial_tolerance"])
                                 and stats["ratio_max_rel_error"] <= float(die["ratio_tolerance"])
                                 and stats["density_max_abs_difference"] <= 1e-9)
    plot_die_curve(curve, cmp, out / "die_curve.png",
                   f"Closed-die compaction, {mat.name}" + (
                       f"\nFreeFEM vs Python: axial max rel. diff {verdict['axial_max_rel_error']:.2e}, "
                       f"radial/axial {verdict['ratio_max_rel_error']:.2e}" if cmp is not None else ""))
    write_json_atomic(out / "die_verification.json", verdict, sort_keys=True)
    if cmp is not None and not verdict["passed"]:
        raise RuntimeError(f"closed-die verification failed: axial max rel. error {verdict['axial_max_rel_error']:.3g} "
                           f"(tolerance {die['axial_tolerance']}), ratio {verdict['ratio_max_rel_error']:.3g} "
                           f"(tolerance {die['ratio_tolerance']}); see {out / 'die_comparison.csv'}")
    return verdict
