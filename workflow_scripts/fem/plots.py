"""Plots of the FEM stage's tables (docs/method.md §6 outputs), for people who would rather look than read.

Reads what ``fem_solve`` writes (roll_profile.csv, gap.csv, mass_flux.csv, solver_history.csv,
summary.json) and draws

* ``roll_profile.png``: contact pressure and friction shear stress along the roll angle (0 = the
  narrowest gap) on both rolls at the last recorded time, with the neutral angle and the end of
  gross slip (the nip angle) from the summary (Mazor Figs. 14-15 style);
* ``gap_history.png``: gap relative density and roll pressure at the gap against time, and the
  mass flux in and out (a steady-mode run has one record: points instead of lines). In 3-D,
  where gap.csv has many x, the gap quantities are width means and a third panel shows the last
  slice across the width;
* ``solver_history.png``: the convergence record (solver_history.csv) over all phases: gap density,
  mass imbalance and Picard maps per step, coloured by phase.

Only plotting: every number comes from the stage's tables. Standalone::

    python -m workflow_scripts.fem.plots --fem results/uniform-feed/fem
"""
import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from workflow_scripts.common.atomic import savefig_atomic
from workflow_scripts.common.entry import run_stage


def _profile_at_mid_width(profile: pd.DataFrame) -> pd.DataFrame:
    """The roll profile on the mid-width line (3-D tables carry an x column; 2-D has none)."""
    if "x" not in profile.columns:
        return profile
    xs = np.unique(profile["x"].to_numpy())
    return profile[profile["x"] == xs[np.argmin(np.abs(xs))]]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    savefig_atomic(fig, path, dpi=120)
    _pyplot().close(fig)


def roll_profile_figure(profile: pd.DataFrame, summary: dict):
    """The roll-profile Figure (two panels: pressure, shear [MPa] against roll angle [deg])."""
    plt = _pyplot()
    prof = _profile_at_mid_width(profile)
    last = prof[prof["time"] == prof["time"].max()]
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True, constrained_layout=True)
    for roll, style in (("top", "-"), ("bottom", "--")):
        g = last[last["roll"] == roll].sort_values("angle_deg")
        if g.empty:
            continue
        axes[0].plot(g["angle_deg"], g["pressure"] / 1e6, style, label=f"{roll} roll")
        axes[1].plot(g["angle_deg"], g["shear"] / 1e6, style, label=f"{roll} roll")
    for ax in axes:
        for key, label, colour in (("neutral_angle_deg", "neutral angle", "tab:green"),
                                   ("nip_angle_deg", "end of gross slip", "tab:red")):
            value = summary.get(key)
            if value is not None and np.isfinite(value):
                ax.axvline(value, color=colour, lw=0.8, ls=":", label=label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("contact pressure [MPa]")
    axes[1].set_ylabel("friction shear stress [MPa]")
    axes[1].set_xlabel("roll angle from the narrowest gap [deg]")
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"Roll surface stresses at t = {last['time'].max():.3g} s "
                      f"(peak {summary.get('peak_pressure_Pa', float('nan')) / 1e6:.3g} MPa)")
    return fig


def plot_roll_profile(profile: pd.DataFrame, summary: dict, path: Path) -> None:
    _save(roll_profile_figure(profile, summary), path)


def gap_history_figure(gap: pd.DataFrame, mass: pd.DataFrame, summary: dict):
    """The gap-history Figure (gap density, gap pressure [MPa], mass flux against time; in 3-D a
    fourth panel with the last slice across the width)."""
    plt = _pyplot()
    per_time = gap.groupby("time", sort=True)[["rho", "p_top", "p_bottom"]].mean().reset_index()
    across = gap["x"].nunique() > 1
    marker = "o" if len(per_time) == 1 else None
    n_panels = 3 + int(across)
    fig, axes = plt.subplots(n_panels, 1, figsize=(7, 2.3 * n_panels), constrained_layout=True)
    axes[0].plot(per_time["time"], per_time["rho"], marker=marker, label="FEM")
    rho_mb = summary.get("gap_density_mass_balance")
    if rho_mb is not None:
        axes[0].axhline(rho_mb, color="k", ls=":", lw=0.8, label="a-priori mass balance")
    axes[0].set_ylabel("gap relative density [-]" + (" (width mean)" if across else ""))
    axes[0].legend(fontsize=8)
    axes[1].plot(per_time["time"], per_time["p_top"] / 1e6, marker=marker, label="top roll")
    axes[1].plot(per_time["time"], per_time["p_bottom"] / 1e6, "--", marker=marker, label="bottom roll")
    axes[1].set_ylabel("gap pressure [MPa]")
    axes[1].legend(fontsize=8)
    axes[2].plot(mass["time"], mass["mass_in"], marker=marker, label="in (z1)")
    axes[2].plot(mass["time"], mass["mass_out"], "--", marker=marker, label="out (gap)")
    unit = "kg/s" if summary.get("dimension") == 3 else "kg/(s m)"
    axes[2].set_ylabel(f"mass flux [{unit}]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(fontsize=8)
    if across:
        last = gap[gap["time"] == gap["time"].max()].sort_values("x")
        axes[3].plot(last["x"] * 100, last["rho"], marker=".")
        axes[3].set_xlabel("x across the width [cm]")
        axes[3].set_ylabel("gap relative density [-]")
        axes[3].set_title(f"last slice, t = {last['time'].max():.3g} s", fontsize=9)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.ticklabel_format(axis="y", useOffset=False)
    if marker:   # a single record: absolute scales, so equal in/out and top/bottom read as equal
        axes[0].set_ylim(0, 1)
        top_p = float(per_time[["p_top", "p_bottom"]].to_numpy().max()) / 1e6
        top_m = float(mass[["mass_in", "mass_out"]].to_numpy().max())
        axes[1].set_ylim(0, 1.15 * top_p if top_p > 0 else 1.0)
        axes[2].set_ylim(0, 1.15 * top_m if top_m > 0 else 1.0)
    return fig


def plot_gap_history(gap: pd.DataFrame, mass: pd.DataFrame, summary: dict, path: Path) -> None:
    _save(gap_history_figure(gap, mass, summary), path)


PHASE_COLOURS = {"spinup": "tab:blue", "settle": "tab:orange", "transient": "tab:green", "record": "tab:red"}


def solver_history_figure(history: pd.DataFrame, summary: dict):
    """Convergence record against the step number, coloured by phase: gap density (with the
    a-priori balance), relative mass imbalance |in - out| / in (log) and Picard maps per step.
    The steady-mode record is the spun-up state again (step 0), so it is drawn at the end."""
    plt = _pyplot()
    h = history.reset_index(drop=True)
    n = np.arange(1, len(h) + 1)   # running step number over all phases
    imbalance = (h["mass_in"] - h["mass_out"]).abs() / h["mass_in"].abs().clip(lower=1e-300)
    fig, axes = plt.subplots(3, 1, figsize=(7, 6.9), sharex=True, constrained_layout=True)
    for phase, colour in PHASE_COLOURS.items():
        sel = (h["phase"] == phase).to_numpy()
        if not sel.any():
            continue
        style = dict(color=colour, marker="." if sel.sum() < 50 else None, lw=1, label=phase)
        axes[0].plot(n[sel], h["gap_density"][sel], **style)
        axes[1].semilogy(n[sel], imbalance[sel].clip(lower=1e-12), **style)
        axes[2].plot(n[sel], h["iterations"][sel], **style)
    rho_mb = summary.get("gap_density_mass_balance")
    if rho_mb is not None:
        axes[0].axhline(rho_mb, color="k", ls=":", lw=0.8, label="a-priori mass balance")
    axes[0].set_ylabel("gap relative density [-]")
    axes[0].legend(fontsize=8, ncol=3)
    axes[1].set_ylabel("|in - out| / in [-]")
    axes[2].set_ylabel("Picard maps per step")
    axes[2].set_xlabel("step (all phases)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title(f"FEM convergence record ({int(summary.get('dimension', 0))}-D, "
                      f"{int(summary.get('spinup_steps', 0))} spin-up steps, "
                      f"{int(summary.get('transient_periods', 0))} transient periods)", fontsize=10)
    return fig


def plot_solver_history(history: pd.DataFrame, summary: dict, path: Path) -> None:
    _save(solver_history_figure(history, summary), path)


FIGURE_NAMES = ("roll_profile", "gap_history", "solver_history")


def fem_figures(fem_dir: str | Path) -> dict:
    """{name: matplotlib Figure} of the three figures drawn from the tables in ``fem_dir`` (the
    caller closes them); a table with no rows is refused by name."""
    fem_dir = Path(fem_dir)
    summary = json.loads((fem_dir / "summary.json").read_text())
    profile = pd.read_csv(fem_dir / "roll_profile.csv")
    gap = pd.read_csv(fem_dir / "gap.csv")
    mass = pd.read_csv(fem_dir / "mass_flux.csv")
    history = pd.read_csv(fem_dir / "solver_history.csv")
    for name, df in (("roll_profile.csv", profile), ("gap.csv", gap), ("mass_flux.csv", mass),
                     ("solver_history.csv", history)):
        if df.empty:
            raise ValueError(f"{fem_dir / name}: no rows to plot")
    return {"roll_profile": roll_profile_figure(profile, summary),
            "gap_history": gap_history_figure(gap, mass, summary),
            "solver_history": solver_history_figure(history, summary)}


def plot_fem(fem_dir: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """The three figures from the tables in ``fem_dir`` -> PNG paths (in ``out_dir``, default fem_dir)."""
    fem_dir = Path(fem_dir)
    out_dir = Path(out_dir) if out_dir else fem_dir
    figures = fem_figures(fem_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in FIGURE_NAMES:
        paths.append(out_dir / f"{name}.png")
        _save(figures[name], paths[-1])
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fem", required=True, help="FEM output folder (summary.json, gap.csv, ...)")
    ap.add_argument("--out", help="folder for the PNGs (default: the FEM folder)")
    args = ap.parse_args(argv)
    for p in plot_fem(args.fem, args.out):
        print(p)
    return 0


def from_snakemake(smk) -> None:
    plot_fem(Path(smk.input.summary).parent, Path(smk.output.roll_profile).parent)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
