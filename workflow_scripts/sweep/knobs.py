"""Run time against error: a sweep whose cases are settings of the fidelity knobs (a knob ladder).

A knob ladder is an ordinary sweep (:mod:`workflow_scripts.sweep.cases`) with one case named as the
reference (config ``sweep.reference``, the finest affordable setting). Every other case changes some
knobs; its *knob* is the list of swept columns where it differs from the reference. For each case
this module gathers

* the **wall time**: the sum of the ``s`` column of every Snakemake ``benchmark:`` file of the jobs
  that made it, including the shared stages (DEM, bridge) it reuses from the case that owns them,
  so a FEM-only rung is charged the DEM it reads (and the same sum of their CPU time, which other
  jobs on the machine inflate less);
* the **outputs users read** (:data:`OUTPUTS`): inlet ⟨v_z⟩ and total inflow, gap density, gap and
  peak pressure, roll force per width, nip angle, ribbon edge amplitude and period;
* their **relative error** against the reference, |x − x_ref| / |x_ref|; the inlet field's error
  is the relative L² norm of the period-mean v_z on the reference's inlet nodes.

and answers, per output and over all outputs at once, which case is the fastest within 2 % and
within 5 % (:func:`recommend`), with a Pareto plot of wall time against error.
"""
import json
import math
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from workflow_scripts.common.atomic import savefig_atomic, write_csv_atomic, write_text_atomic
from workflow_scripts.sweep.cases import flatten, results_dir, stage_dirs

#: Thresholds of the recommendation table (relative error).
THRESHOLDS = (0.02, 0.05)

#: Rules of each shareable stage (rules/geometry.smk, dem.smk, bridge.smk): their benchmark files
#: sit in the folder of the case that owns the stage (rules/sweep.smk).
STAGE_RULES = {
    "dem_geometry": ("geometry_dem",),
    "dem": ("dem_run",),
    "bridge": ("bridge_steady_state", "bridge_coarse_grain", "bridge_phase_average", "bridge_profile",
               "bridge_regrid"),
}


def _number(value: Any) -> float:
    if value is None or isinstance(value, bool):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _edge_amplitude(ribbon: Mapping) -> float:
    amp = ribbon.get("rho_amplitude_left_right")
    return float(np.mean(amp)) if amp else math.nan


def _edge_period(ribbon: Mapping) -> float:
    return _number((ribbon.get("period_rho_left") or {}).get("period"))


#: output -> (unit, {compaction model: reader of the case's JSON summaries}). ``fem`` and
#: ``johanson`` are the summaries of those stages, ``ribbon`` the ribbon stage's.
OUTPUTS: dict[str, tuple[str, dict[str, Callable[[Mapping], float]]]] = {
    "gap_density": ("-", {"fem": lambda s: _number(s["fem"].get("gap_density")),
                          "johanson": lambda s: _number(s["johanson"].get("gap_relative_density"))}),
    "gap_pressure": ("Pa", {"fem": lambda s: _number(s["fem"].get("gap_pressure_Pa"))}),
    "peak_pressure": ("Pa", {"fem": lambda s: _number(s["fem"].get("peak_pressure_Pa")),
                             "johanson": lambda s: _number(s["johanson"].get("peak_pressure_Pa"))}),
    "roll_force": ("N/m", {"fem": lambda s: _number(s["fem"].get("roll_force_per_width_N_per_m")),
                           "johanson": lambda s: _number(s["johanson"].get("roll_force_per_width_N_per_m"))}),
    "nip_angle": ("deg", {"fem": lambda s: _number(s["fem"].get("nip_angle_deg")),
                          "johanson": lambda s: _number(s["johanson"].get("nip_angle_deg"))}),
    "edge_amplitude": ("-", {"fem": lambda s: _edge_amplitude(s["ribbon"])}),
    "edge_period": ("s", {"fem": lambda s: _edge_period(s["ribbon"])}),
}
#: outputs computed from the inlet file rather than a summary
INLET_OUTPUTS = {"inlet_vz": "m/s, relative L2 of the period mean", "inflow": "m^2/s, per metre of roll width"}


def output_units() -> dict[str, str]:
    """output -> its unit (and how its error is measured, for the inlet's)."""
    return {**INLET_OUTPUTS, **{name: unit for name, (unit, _) in OUTPUTS.items()}}


# ------------------------------------------------------------------------------ pure numerics
def relative_error(value: np.ndarray, reference: float) -> np.ndarray:
    """|value − reference| / |reference|; NaN where either is missing or the reference is 0."""
    value = np.asarray(value, float)
    if not np.isfinite(reference) or reference == 0.0:
        return np.full(value.shape, np.nan)
    return np.abs(value - reference) / abs(reference)


def relative_l2(field: np.ndarray, reference: np.ndarray) -> float:
    """‖field − reference‖₂ / ‖reference‖₂ over the same nodes."""
    field, reference = np.asarray(field, float), np.asarray(reference, float)
    norm = float(np.linalg.norm(reference))
    return float(np.linalg.norm(field - reference) / norm) if norm > 0 else math.nan


def resample_inlet(nodes: np.ndarray, values: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Period-mean inlet values on ``nodes`` (n, 2) evaluated at ``target`` nodes (m, 2), linearly.

    The same node set is returned as is. Plane-strain nodes lie on one line (x = const): 1-D linear
    interpolation along y; 3-D nodes: scipy's piecewise-linear interpolation on a Delaunay mesh.
    """
    nodes, target, values = np.asarray(nodes, float), np.asarray(target, float), np.asarray(values, float)
    if nodes.shape == target.shape and np.allclose(nodes, target):
        return values
    if np.ptp(nodes[:, 0]) == 0.0 and np.ptp(target[:, 0]) == 0.0:
        order = np.argsort(nodes[:, 1])
        return np.interp(target[:, 1], nodes[order, 1], values[order])
    from scipy.interpolate import LinearNDInterpolator

    out = LinearNDInterpolator(nodes, values)(target)
    if np.any(~np.isfinite(out)):
        raise ValueError("inlet nodes of a case do not cover the reference's inlet face")
    return out


def pareto_front(seconds: np.ndarray, error: np.ndarray) -> np.ndarray:
    """Mask of the cases no other case beats in both wall time and error (ties kept)."""
    seconds, error = np.asarray(seconds, float), np.asarray(error, float)
    ok = np.isfinite(seconds) & np.isfinite(error)
    front = np.zeros(seconds.shape, bool)
    for i in np.flatnonzero(ok):
        dominated = ok & (seconds <= seconds[i]) & (error <= error[i]) & ((seconds < seconds[i]) | (error < error[i]))
        front[i] = not dominated.any()
    return front


def combined_error(table: pd.DataFrame, outputs: Sequence[str]) -> np.ndarray:
    """Each case's largest error over ``outputs``; NaN where one of them is missing."""
    stacked = np.vstack([table[f"error.{o}"].to_numpy(float) for o in outputs])
    return np.where(np.all(np.isfinite(stacked), axis=0), stacked.max(axis=0), np.nan)


def combined_groups(outputs: Sequence[str]) -> dict[str, list[str]]:
    """The combined rows of the report: ``all`` outputs, and ``all_but_nip_angle``.

    The second exists because the FEM's nip angle (the end of gross slip, ``nip_angle_deg``) moves
    with the mesh and the slip regularisation far more than any other output (docs/knobs.md).
    """
    groups = {"all": list(outputs)} if outputs else {}
    rest = [o for o in outputs if o != "nip_angle"]
    if "nip_angle" in outputs and len(rest) > 0:
        groups["all_but_nip_angle"] = rest
    return groups


def recommend(table: pd.DataFrame, outputs: Sequence[str], thresholds: Sequence[float] = THRESHOLDS,
              reference: str | None = None, groups: Mapping[str, Sequence[str]] | None = None) -> pd.DataFrame:
    """The fastest case within each threshold, per output and per group of outputs.

    ``table`` has ``case``, ``wall_s`` and ``error.<output>`` columns. A group (default: ``all``
    outputs) takes each case's largest error over its outputs; a case missing one of them is not
    eligible. The reference itself (error 0) is always eligible, so every row has an answer.
    """
    rows = []
    errors = {o: table[f"error.{o}"].to_numpy(float) for o in outputs}
    groups = {"all": list(outputs)} if groups is None and outputs else (groups or {})
    for name, members in groups.items():
        errors[name] = combined_error(table, members)
    seconds = table["wall_s"].to_numpy(float)
    for output, err in errors.items():
        for tol in thresholds:
            ok = np.isfinite(err) & (err <= tol) & np.isfinite(seconds)
            if reference is not None:
                ok |= (table["case"].to_numpy() == reference)
            if not ok.any():
                rows.append({"output": output, "threshold": tol, "case": None, "knob": None,
                             "wall_s": math.nan, "error": math.nan})
                continue
            i = np.flatnonzero(ok)[np.argmin(seconds[ok])]
            rows.append({"output": output, "threshold": tol, "case": table["case"].iat[i],
                         "knob": table["knob"].iat[i], "wall_s": seconds[i], "error": err[i]})
    return pd.DataFrame(rows)


def knob_label(overrides: Mapping, reference: Mapping) -> str:
    """The swept keys where a case differs from the reference, ``key=value`` joined by ``; ``."""
    mine, ref = flatten(overrides), flatten(reference)
    keys = sorted(set(mine) | set(ref))
    parts = [f"{k}={mine.get(k, '(scene)')}" for k in keys if mine.get(k) != ref.get(k)]
    return "; ".join(parts) if parts else "reference"


# ---------------------------------------------------------------------------------- gathering
def stage_owners(configs: Mapping[str, Mapping]) -> dict[str, dict[str, str]]:
    """case -> {shareable stage: the case whose folder holds that stage's benchmark files}.

    The first case (table order) that needs a stage folder runs its rules (rules/sweep.smk).
    """
    owner_of_dir: dict[str, str] = {}
    out: dict[str, dict[str, str]] = {}
    for name, cfg in configs.items():
        dirs = stage_dirs(cfg)
        out[name] = {}
        for stage, folder in dirs.items():
            owner_of_dir.setdefault(folder, name)
            out[name][stage] = owner_of_dir[folder]
    return out


def benchmark_means(path: str | Path, columns: Sequence[str] = ("s",)) -> dict[str, float]:
    """Column means of one Snakemake benchmark file (the mean of its repeats): wall seconds (``s``),
    CPU seconds (``cpu_time``, the job's processes' CPU time), ..."""
    df = pd.read_csv(path, sep="\t")
    missing = [c for c in columns if c not in df.columns]
    if missing or df.empty:
        raise ValueError(f"{path}: not a Snakemake benchmark file (no {missing or list(columns)} column)")
    return {c: float(df[c].mean()) for c in columns}


def read_benchmark_seconds(path: str | Path, column: str = "s") -> float:
    """Seconds of one Snakemake benchmark file: wall (``s``) or CPU (``cpu_time``)."""
    return benchmark_means(path, (column,))[column]


def case_benchmark_files(case: str, configs: Mapping[str, Mapping], run_dir: str | Path = ".",
                         owners: Mapping[str, Mapping[str, str]] | None = None) -> dict[str, Path]:
    """{rule: benchmark file} of the jobs a case's result needs: its own and those of the shared
    stages it reads (their files sit with the case that ran them). ``owners``: stage_owners(configs),
    when the caller has it already."""
    run_dir = Path(run_dir)
    owners = (owners or stage_owners(configs))[case]
    shared_rules = {rule for rules in STAGE_RULES.values() for rule in rules}
    own_dir = run_dir / results_dir(configs[case]) / "benchmarks"
    files = {path.stem: path for path in sorted(own_dir.glob("*.tsv")) if path.stem not in shared_rules}
    for stage, rules in STAGE_RULES.items():
        owner_dir = run_dir / results_dir(configs[owners[stage]]) / "benchmarks"
        files.update({rule: owner_dir / f"{rule}.tsv" for rule in rules if (owner_dir / f"{rule}.tsv").exists()})
    if not files:
        raise ValueError(f"case '{case}': no benchmark files under {own_dir}")
    return files


def case_wall_seconds(case: str, configs: Mapping[str, Mapping], run_dir: str | Path = ".",
                      column: str = "s") -> tuple[float, dict]:
    """Wall time of a case [s]: its own benchmark files and those of the shared stages it reads.

    Returns (total, {rule: seconds}). A shared stage's rules are charged to every case that reads
    it. ``column="cpu_time"`` sums CPU time instead, which a job sharing the machine with others
    inflates less than its wall time.
    """
    per_rule = {rule: read_benchmark_seconds(path, column)
                for rule, path in case_benchmark_files(case, configs, run_dir).items()}
    return float(sum(per_rule.values())), per_rule


#: stage -> the rule-name prefixes whose wall time the table reports per stage
STAGE_PREFIXES = {"dem_s": ("geometry_dem", "dem_"), "bridge_s": ("bridge_",),
                  "fem_s": ("fem_", "feed_", "geometry_fem"), "johanson_s": ("johanson_",)}


def stage_seconds(per_rule: Mapping[str, float]) -> dict[str, float]:
    """Wall seconds per stage (DEM, bridge, FEM with its inlet, Johanson) from {rule: seconds}."""
    return {stage: float(sum(v for rule, v in per_rule.items() if rule.startswith(prefixes)))
            for stage, prefixes in STAGE_PREFIXES.items()}


def case_summaries(cfg: Mapping, run_dir: str | Path = ".") -> dict[str, dict]:
    """The JSON summaries of a case's stages that exist (fem, johanson, ribbon)."""
    base = Path(run_dir) / results_dir(cfg)
    out = {}
    for key, rel in (("fem", "fem/summary.json"), ("johanson", "johanson/summary.json"),
                     ("ribbon", "ribbon/ribbon_summary.json")):
        path = base / rel
        out[key] = json.loads(path.read_text()) if path.exists() else {}
    return out


def case_inlet(cfg: Mapping, run_dir: str | Path = ".") -> tuple[np.ndarray, np.ndarray, float] | None:
    """(nodes, period-mean v_z, mean inflow per metre of roll width [m^2/s]) of the case's FEM inlet.

    Per roll width, so plane strain (whose inflow is per width already) and 3-D compare.
    """
    from workflow_scripts.feed.inlet_field import inlet_flow_rate, read_inlet_velocity

    path = Path(run_dir) / results_dir(cfg) / "inlet" / "inlet_velocity.txt"
    if not path.exists():
        return None
    nodes, _, vz, _ = read_inlet_velocity(path)
    inflow = float(np.mean(inlet_flow_rate(nodes, vz, cfg)))
    if int(cfg["fem"]["dimension"]) == 3:
        inflow /= float(cfg["geometry"]["rolls"]["width"])
    return nodes, vz.mean(axis=0), inflow


def case_values(cfg: Mapping, run_dir: str | Path = ".") -> dict[str, float]:
    """The outputs of :data:`OUTPUTS` a case reports (NaN where its stages do not make one)."""
    model = cfg["compaction"]["model"]
    summaries = case_summaries(cfg, run_dir)
    values = {}
    for name, (_, readers) in OUTPUTS.items():
        reader = readers.get(model)
        values[name] = reader(summaries) if reader is not None else math.nan
    return values


def knob_table(cases: Sequence[tuple[str, Mapping]], configs: Mapping[str, Mapping], reference: str,
               run_dir: str | Path = ".") -> pd.DataFrame:
    """One row per case: knob, wall time, time ratio to the reference, outputs and their errors."""
    names = [name for name, _ in cases]
    if reference not in names:
        raise ValueError(f"sweep.reference = {reference!r}: not a case of the sweep table (cases: {names})")
    overrides = dict(cases)
    rows = []
    inlets = {}
    owners = stage_owners(configs)
    for name in names:
        means = {rule: benchmark_means(path, ("s", "cpu_time"))
                 for rule, path in case_benchmark_files(name, configs, run_dir, owners).items()}
        wall = {rule: m["s"] for rule, m in means.items()}
        row = {"case": name, "knob": knob_label(overrides[name], overrides[reference]),
               "wall_s": float(sum(wall.values())), "cpu_s": float(sum(m["cpu_time"] for m in means.values()))}
        row.update(stage_seconds(wall))
        row.update({f"value.{k}": v for k, v in case_values(configs[name], run_dir).items()})
        inlets[name] = case_inlet(configs[name], run_dir)
        row["value.inflow"] = inlets[name][2] if inlets[name] else math.nan
        rows.append(row)
    table = pd.DataFrame(rows)
    ref_row = table.index[table["case"] == reference][0]
    table["time_ratio"] = table["wall_s"] / table.at[ref_row, "wall_s"]
    table["cpu_ratio"] = table["cpu_s"] / table.at[ref_row, "cpu_s"]
    for name in list(OUTPUTS) + ["inflow"]:
        table[f"error.{name}"] = relative_error(table[f"value.{name}"], table.at[ref_row, f"value.{name}"])
    ref_inlet = inlets[reference]
    errors = []
    for name in names:
        same_kind = int(configs[name]["fem"]["dimension"]) == int(configs[reference]["fem"]["dimension"])
        if ref_inlet is None or inlets[name] is None or not same_kind:
            errors.append(math.nan)     # a plane-strain inlet is a line, a 3-D one a face
            continue
        on_ref = resample_inlet(inlets[name][0], inlets[name][1], ref_inlet[0])
        errors.append(relative_l2(on_ref, ref_inlet[1]))
    table["error.inlet_vz"] = errors
    return table


def reported_outputs(table: pd.DataFrame, reference: str) -> list[str]:
    """The outputs the reference has a number for and some case has an error for."""
    ref = table[table["case"] == reference].iloc[0]
    out = []
    for name in ["inlet_vz", "inflow"] + list(OUTPUTS):
        value_col = f"value.{name}" if f"value.{name}" in table else None
        if value_col is not None and not np.isfinite(ref[value_col]):
            continue
        if not np.isfinite(table[f"error.{name}"].to_numpy(float)).any():
            continue
        out.append(name)
    return out


# ------------------------------------------------------------------------------------- output
def plot_pareto(table: pd.DataFrame, outputs: Sequence[str], reference: str, out: str | Path,
                title: str = "") -> None:
    """Wall time against relative error, one panel per output and per combined group (``table``
    has their ``error.<group>`` columns, as write_knob_report adds them); the Pareto front joined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    groups = combined_groups(outputs)
    # outputs no knob changes (every error at round-off, e.g. the inlet of a uniform feed) get no panel
    moving = [o for o in outputs if np.nanmax(np.r_[table[f"error.{o}"].to_numpy(float), 0.0]) > 1e-12]
    panels = moving + list(groups)
    n_c = min(3, max(1, len(panels)))
    n_r = max(1, math.ceil(len(panels) / n_c))
    fig, axes = plt.subplots(n_r, n_c, figsize=(4.2 * n_c, 3.4 * n_r), squeeze=False, constrained_layout=True)
    seconds = table["wall_s"].to_numpy(float)
    for k, ax in enumerate(axes.ravel()):
        if k >= len(panels):
            ax.axis("off")
            continue
        name = panels[k]
        err = table[f"error.{name}"].to_numpy(float)
        floor = 1e-6                      # the reference's 0 drawn on the log axis
        shown = np.where(np.isfinite(err), np.maximum(err, floor), np.nan)
        front = pareto_front(seconds, err)
        ax.scatter(seconds, shown, c=np.where(front, "C3", "C0"), zorder=3, s=22)
        order = np.argsort(seconds[front])
        ax.plot(seconds[front][order], shown[front][order], "-", color="C3", lw=1, zorder=2)
        for tol, style in zip(THRESHOLDS, (":", "--")):
            ax.axhline(tol, color="0.5", ls=style, lw=0.8)
        for i, case in enumerate(table["case"]):
            if np.isfinite(shown[i]):
                ax.annotate(case, (seconds[i], shown[i]), fontsize=6.5, alpha=0.8,
                            xytext=(3, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("wall time of the case [s]")
        ax.set_ylabel(f"relative error, {name}")
    fig.suptitle((title or f"Run time against error (reference: {reference}; lines at 2 % and 5 %)")
                 + "; red: Pareto front; an error of 0 is drawn at 1e-6", fontsize=10)
    savefig_atomic(fig, out, dpi=120)
    plt.close(fig)


def recommendation_markdown(recommended: pd.DataFrame, table: pd.DataFrame, reference: str, scene: str) -> str:
    """The recommendation table as Markdown, with the reference's wall time."""
    ref_s = float(table.loc[table["case"] == reference, "wall_s"].iloc[0])
    lines = [f"# Knob ladder `{scene}`: the fastest case within 2 % and 5 %", "",
             f"Reference case `{reference}` ({ref_s:.3g} s). Error: relative to the reference; `all` is "
             "the largest error over the outputs below, `all_but_nip_angle` the same without the nip angle. Time: the sum of the Snakemake benchmark files "
             "of the case's jobs (shared DEM and bridge jobs included), measured in one run; CPU: the same "
             "sum of their CPU time.", "",
             "Outputs: " + ", ".join(f"{o} [{u}]" for o, u in output_units().items()
                                     if o in set(recommended["output"])) + ".", "",
             "| output | within | case | knob | wall time [s] | time / reference | CPU / reference | error |",
             "|---|---|---|---|---|---|---|---|"]
    for _, r in recommended.iterrows():
        if r["case"] is None:
            lines.append(f"| {r['output']} | {r['threshold']:.0%} | none | | | | | |")
            continue
        cpu_ratio = float(table.loc[table["case"] == r["case"], "cpu_ratio"].iloc[0])
        lines.append(f"| {r['output']} | {r['threshold']:.0%} | `{r['case']}` | {r['knob']} | "
                     f"{r['wall_s']:.3g} | {r['wall_s'] / ref_s:.2f} | {cpu_ratio:.2f} | {r['error']:.2e} |")
    return "\n".join(lines) + "\n"


def write_knob_report(cases, configs, reference: str, scene: str, table_out, recommended_out,
                      markdown_out, plot_out, run_dir: str | Path = ".") -> pd.DataFrame:
    table = knob_table(cases, configs, reference, run_dir)
    outputs = reported_outputs(table, reference)
    bad = [c for c in table.columns if c.startswith("wall_s") and not np.all(np.isfinite(table[c]))]
    if bad:
        raise ValueError(f"non-finite wall time in {bad}")
    groups = combined_groups(outputs)
    for name, members in groups.items():
        table[f"error.{name}"] = combined_error(table, members)
    recommended = recommend(table, outputs, reference=reference, groups=groups)
    write_csv_atomic(table, table_out)
    write_csv_atomic(recommended, recommended_out)
    write_text_atomic(markdown_out, recommendation_markdown(recommended, table, reference, scene))
    plot_pareto(table, outputs, reference, plot_out, title=f"{scene}: run time against error "
                f"(reference {reference}; lines at 2 % and 5 %)")
    return table
