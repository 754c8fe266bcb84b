"""Ribbon assembly and its signal analysis (docs/method.md §7; Mazor §5, Figs. 18-19).

The FEM writes, every time step, the relative density and the roll contact pressure across the
width at the narrowest gap. A slice that leaves the gap at time t sits, in the ribbon, at the
distance s = v_exit (t - t_0) from the first recorded slice, v_exit = ω R (roll surface speed), so
stacking slices at a fixed interval gives the ribbon maps of Fig. 19. The analysis functions are
pure numpy: the dominant period of a gap signal by a windowed, zero-padded periodogram with the
peak's half width as uncertainty, the phase lag between two signals at a given period, and the
ribbon statistics.

Standalone: ``python -m workflow_scripts.ribbon.assemble --gap results/ci/fem/gap.csv --scene ci --outdir ...``.
"""
import argparse
import json
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from workflow_scripts.common.atomic import (
    savefig_atomic,
    write_csv_atomic,
    write_json_atomic,
)
from workflow_scripts.common.entry import run_stage


# ------------------------------------------------------------------------------- ribbon maps
def resample_slices(times: np.ndarray, field: np.ndarray, interval: float) -> tuple[np.ndarray, np.ndarray]:
    """Slices of ``field`` (n_times, n_x) linearly interpolated in time every ``interval`` [s].

    The first slice is at times[0]; the last at or before times[-1].
    """
    times = np.asarray(times, float)
    field = np.asarray(field, float)
    if times.ndim != 1 or field.shape[0] != times.size:
        raise ValueError(f"field has {field.shape[0]} slices for {times.size} times")
    if np.any(np.diff(times) <= 0):
        raise ValueError("gap slice times must increase strictly")
    if interval <= 0:
        raise ValueError(f"ribbon.slice_interval = {interval}: must be > 0 s")
    n = int(np.floor((times[-1] - times[0]) / interval + 1e-9)) + 1
    t_new = times[0] + interval * np.arange(n)
    out = np.empty((n, field.shape[1]))
    for j in range(field.shape[1]):
        out[:, j] = np.interp(t_new, times, field[:, j])
    return t_new, out


def ribbon_length(times: np.ndarray, exit_speed: float) -> np.ndarray:
    """Position along the ribbon s = v_exit (t - t_0) [m] of the slice that left the gap at t [s]."""
    return exit_speed * (np.asarray(times, float) - float(times[0]))


def edge_series(x: np.ndarray, field: np.ndarray, half_width: float, offset: float) -> np.ndarray:
    """Field at x = -(w/2 - offset) and +(w/2 - offset) for every slice -> (n_times, 2).

    Linear interpolation across the width; with a single column (plane strain) both edges are
    that column. Units follow ``field``; x, half_width and offset in m (Mazor Fig. 18: 5 mm).
    """
    x = np.asarray(x, float)
    field = np.atleast_2d(np.asarray(field, float))
    if x.size == 1:
        return np.repeat(field[:, :1], 2, axis=1)
    xe = half_width - offset
    if not (x.min() <= -xe and xe <= x.max()):
        raise ValueError(f"edge stations x = +-{xe:.4g} m lie outside the gap samples [{x.min():.4g}, {x.max():.4g}] m")
    order = np.argsort(x)
    left = np.array([np.interp(-xe, x[order], row[order]) for row in field])
    right = np.array([np.interp(xe, x[order], row[order]) for row in field])
    return np.column_stack([left, right])


# --------------------------------------------------------------------------- signal analysis
def dominant_period(times: np.ndarray, signal: np.ndarray, rel_tol: float = 1e-6,
                    prominence: float = 10.0, pad: int = 16) -> dict:
    """Dominant period of a uniformly sampled signal, or None where there is none.

    Method: remove the mean and the linear trend, apply a Hann window, zero-pad by ``pad`` and take
    the periodogram; the peak frequency is refined by a parabola through the log power of the
    three highest bins. Uncertainty: the half width at half maximum of the peak (the window's
    resolution, ≈ 1/T for a record of length T), carried to the period as δP = P² δf.
    "No dominant period" when the signal is constant to ``rel_tol`` (std / |mean|), or when the
    peak is less than ``prominence`` times the median power (noise, no periodic content), or when
    the record holds less than one period of the peak.
    Returns dict(period, uncertainty, frequency, amplitude, reason).
    """
    t = np.asarray(times, float)
    y = np.asarray(signal, float)
    if t.size != y.size or t.size < 8:
        raise ValueError(f"need >= 8 samples of equal length (got {t.size} times, {y.size} values)")
    if not np.all(np.isfinite(y)):
        raise ValueError("signal has non-finite values")
    dt = np.diff(t)
    if np.ptp(dt) > 1e-6 * dt.mean():
        raise ValueError("signal must be uniformly sampled (resample first)")
    dt = dt.mean()
    scale = max(abs(y.mean()), np.abs(y).max(), 1e-300)
    none = {"period": None, "uncertainty": None, "frequency": None, "amplitude": 0.0}
    if y.std() <= rel_tol * scale:
        return {**none, "reason": "constant signal"}
    detrended = y - np.polyval(np.polyfit(t - t[0], y, 1), t - t[0])
    if detrended.std() <= rel_tol * scale:
        return {**none, "reason": "linear trend only"}
    window = np.hanning(t.size)
    nfft = pad * t.size
    spec = np.fft.rfft(detrended * window, n=nfft)
    power = np.abs(spec) ** 2
    freq = np.fft.rfftfreq(nfft, dt)
    k = int(np.argmax(power[1:])) + 1
    if power[k] < prominence * np.median(power[1:]):
        return {**none, "reason": "no spectral peak above noise"}
    if 0 < k < power.size - 1:
        a, b, c = np.log(power[k - 1:k + 2] + 1e-300)
        shift = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
    else:
        shift = 0.0
    f_peak = freq[k] + shift * (freq[1] - freq[0])
    half = power[k] / 2
    lo = k
    while lo > 0 and power[lo] > half:
        lo -= 1
    hi = k
    while hi < power.size - 1 and power[hi] > half:
        hi += 1
    hwhm = 0.5 * (freq[hi] - freq[lo])
    record = t[-1] - t[0] + dt
    if f_peak * record < 1.0:
        return {**none, "reason": "record shorter than one period of the peak"}
    amplitude = 2 * np.abs(spec[k]) / window.sum()
    period = 1.0 / f_peak
    return {"period": period, "uncertainty": period ** 2 * hwhm, "frequency": f_peak,
            "amplitude": float(amplitude), "reason": "spectral peak"}


def fourier_coefficient(times: np.ndarray, signal: np.ndarray, period: float) -> complex:
    """Complex amplitude of the component at frequency 1/period, over whole periods of the record.

    y(t) ≈ mean + Re[c exp(2πi t / P)]: c = (2/N) Σ (y - mean) exp(-2πi t / P) over the samples
    that span an integer number of periods (the tail beyond the last whole period is dropped).
    """
    t = np.asarray(times, float)
    y = np.asarray(signal, float)
    dt = np.diff(t).mean()
    n_whole = int(np.floor((t[-1] - t[0] + dt) / period + 1e-9))
    if n_whole < 1:
        raise ValueError(f"record of {t[-1] - t[0] + dt:.4g} s is shorter than the period {period:.4g} s")
    keep = t < t[0] + n_whole * period - 0.5 * dt
    t, y = t[keep], y[keep]
    return complex(2.0 / t.size * np.sum((y - y.mean()) * np.exp(-2j * np.pi * t / period)))


def phase_lag(times: np.ndarray, leading: np.ndarray, lagging: np.ndarray, period: float) -> float:
    """Time by which ``lagging`` follows ``leading`` at the given period, in [0, period) [s]."""
    ca = fourier_coefficient(times, leading, period)
    cb = fourier_coefficient(times, lagging, period)
    if abs(ca) == 0 or abs(cb) == 0:
        return float("nan")
    lag = (np.angle(ca) - np.angle(cb)) / (2 * np.pi) * period
    return float(lag % period)


def periodic_series(phase_times: np.ndarray, phase_values: np.ndarray, period: float,
                    times: np.ndarray) -> np.ndarray:
    """Values of a T-periodic signal given at phase times in [0, T), at ``times`` [s].

    Linear between phases and across the wrap from the last phase to the first, as the FEM
    interpolates its inlet (freefem/plane_strain/inlet.idp): phase tau = t mod T. One phase ->
    constant.
    """
    pt = np.asarray(phase_times, float)
    pv = np.asarray(phase_values, float)
    t = np.asarray(times, float)
    if pt.size == 1:
        return np.full(t.shape, float(pv[0]))
    if not np.all(np.diff(pt) > 0) or pt[0] < 0 or pt[-1] >= period:
        raise ValueError(f"phase times must increase within [0, {period}) s")
    tau = np.mod(t, period)
    return np.interp(tau, np.concatenate([pt, [pt[0] + period]]), np.concatenate([pv, [pv[0]]]),
                     period=period)


def inlet_to_gap_lag(times: np.ndarray, inflow: np.ndarray, gap_signal: np.ndarray, period: float,
                     rel_tol: float = 1e-6) -> dict:
    """Phase lag [s] of a gap signal behind the inlet inflow at the screw period (docs/method.md §7).

    Both signals are sampled at ``times`` (uniform, at least one whole period). The lag is the time
    by which the gap signal's component at 1/period follows the inflow's, in [0, period); with the
    relative amplitudes (|c| / mean). A constant inflow or gap signal (relative amplitude below
    ``rel_tol``) has no lag: returns lag None and the reason.
    """
    t = np.asarray(times, float)
    record = t[-1] - t[0] + np.diff(t).mean() if t.size > 1 else 0.0
    out = {"period": float(period), "lag": None, "lag_fraction": None,
           "inflow_relative_amplitude": None, "gap_relative_amplitude": None}
    if t.size < 4 or record < period * (1 - 1e-9):
        return {**out, "reason": "record shorter than one screw period"}
    ca = fourier_coefficient(t, inflow, period)
    cb = fourier_coefficient(t, gap_signal, period)
    ra = abs(ca) / max(abs(np.mean(inflow)), 1e-300)
    rb = abs(cb) / max(abs(np.mean(gap_signal)), 1e-300)
    out.update(inflow_relative_amplitude=float(ra), gap_relative_amplitude=float(rb))
    if ra <= rel_tol:
        return {**out, "reason": "inflow constant at the screw period"}
    if rb <= rel_tol:
        return {**out, "reason": "gap signal constant at the screw period"}
    lag = phase_lag(t, inflow, gap_signal, period)
    return {**out, "lag": lag, "lag_fraction": lag / period, "reason": "fourier phase at the screw period"}


def ribbon_statistics(values: np.ndarray) -> dict:
    """Mean, std, min, max and heterogeneity indices of a ribbon map (NaN refused).

    heterogeneity = std / mean (coefficient of variation); range_index = (max - min) / mean.
    """
    v = np.asarray(values, float)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"ribbon map has {int(np.count_nonzero(~np.isfinite(v)))} non-finite values")
    mean = float(v.mean())
    return {"mean": mean, "std": float(v.std()), "min": float(v.min()), "max": float(v.max()),
            "heterogeneity": float(v.std() / mean) if mean else float("nan"),
            "range_index": float((v.max() - v.min()) / mean) if mean else float("nan")}


# ---------------------------------------------------------------------------------- the stage
def read_gap_table(path: str | Path) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """gap.csv (time, x, rho, p_top, p_bottom) -> times, x, {name: (n_times, n_x)}."""
    df = pd.read_csv(path)
    need = {"time", "x", "rho", "p_top", "p_bottom"}
    if not need <= set(df.columns):
        raise ValueError(f"{path}: columns {sorted(df.columns)} lack {sorted(need - set(df.columns))}")
    if df[list(need)].isna().any().any():
        raise ValueError(f"{path}: has missing values")
    df = df.sort_values(["time", "x"])
    times = np.unique(df["time"].to_numpy())
    x = np.unique(df["x"].to_numpy())
    if len(df) != times.size * x.size:
        raise ValueError(f"{path}: {len(df)} rows is not {times.size} times x {x.size} width stations")
    fields = {c: df[c].to_numpy().reshape(times.size, x.size) for c in ("rho", "p_top", "p_bottom")}
    return times, x, fields


def assemble_ribbon(cfg: Mapping, gap_csv: str | Path, outdir: str | Path,
                    inlet_file: str | Path | None = None) -> dict:
    """Ribbon maps, edge series, dominant period vs T_S, inlet-to-gap lag, statistics -> ``outdir``.

    ``inlet_file`` (the FEM's inlet_velocity.txt) gives the inflow per phase for the phase lag
    between inlet velocity and gap pressure/density; without it the lag is not computed.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    times, x, fields = read_gap_table(gap_csv)
    interval = float(cfg["ribbon"]["slice_interval"])
    radius = 0.5 * float(cfg["geometry"]["rolls"]["diameter"])
    exit_speed = 2 * np.pi * float(cfg["operation"]["roll_rpm"]) / 60 * radius
    period_screw = 60.0 / float(cfg["operation"]["screw_rpm"])
    pressure = 0.5 * (fields["p_top"] + fields["p_bottom"])
    t_s, rho_s = resample_slices(times, fields["rho"], interval)
    _, p_s = resample_slices(times, pressure, interval)
    s = ribbon_length(t_s, exit_speed)
    half = 0.5 * float(cfg["geometry"]["rolls"]["width"])
    offset = float(cfg["ribbon"]["edge_offset"])
    edges_rho = edge_series(x, rho_s, half, offset)
    edges_p = edge_series(x, p_s, half, offset)

    long = pd.DataFrame({"time": np.repeat(t_s, x.size), "s": np.repeat(s, x.size),
                         "x": np.tile(x, t_s.size), "rho": rho_s.ravel(), "pressure": p_s.ravel()})
    edges = pd.DataFrame({"time": t_s, "s": s, "rho_left": edges_rho[:, 0], "rho_right": edges_rho[:, 1],
                          "p_left": edges_p[:, 0], "p_right": edges_p[:, 1]})
    summary = {"screw_period": period_screw, "exit_speed": exit_speed, "slice_interval": interval,
               "n_slices": int(t_s.size), "n_width": int(x.size),
               "rho": ribbon_statistics(rho_s), "pressure": ribbon_statistics(p_s)}
    if t_s.size >= 8:
        for name, series in (("rho_left", edges_rho[:, 0]), ("rho_right", edges_rho[:, 1]),
                             ("p_left", edges_p[:, 0]), ("p_right", edges_p[:, 1])):
            dom = dominant_period(t_s, series)
            dom["ratio_to_screw_period"] = dom["period"] / period_screw if dom["period"] else None
            summary[f"period_{name}"] = dom
        if t_s[-1] - t_s[0] + interval >= period_screw:
            amp = [abs(fourier_coefficient(t_s, edges_rho[:, k], period_screw)) for k in (0, 1)]
            summary["rho_amplitude_left_right"] = amp
    if inlet_file is not None:
        from workflow_scripts.feed.inlet_field import (
            inlet_flow_rate,
            read_inlet_velocity,
        )

        nodes, phase_t, vz, inlet_period = read_inlet_velocity(inlet_file)
        inflow = periodic_series(phase_t, inlet_flow_rate(nodes, vz, cfg), inlet_period, t_s)
        gap_p = p_s.mean(axis=1)
        gap_rho = rho_s.mean(axis=1)
        summary["lag_inlet_to_gap_pressure"] = inlet_to_gap_lag(t_s, inflow, gap_p, inlet_period)
        summary["lag_inlet_to_gap_density"] = inlet_to_gap_lag(t_s, inflow, gap_rho, inlet_period)
    stats = pd.DataFrame([{"field": "rho", "unit": "-", **summary["rho"]},
                          {"field": "pressure", "unit": "Pa", **summary["pressure"]}])
    write_csv_atomic(stats, outdir / "ribbon_statistics.csv")
    write_csv_atomic(long, outdir / "ribbon_map.csv")
    write_csv_atomic(edges, outdir / "edge_series.csv")
    write_json_atomic(outdir / "ribbon_summary.json", summary, default=float)
    plot_ribbon(s, x, rho_s, p_s, edges, outdir)
    return summary


def plot_ribbon(s, x, rho, pressure, edges: pd.DataFrame, outdir: Path) -> None:
    """Fig. 19-style ribbon maps (density, pressure) and Fig. 18-style edge time series (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, data, label, cmap in ((axes[0], rho, "relative density [-]", "viridis"),
                                  (axes[1], pressure / 1e6, "roll pressure [MPa]", "magma")):
        if s.size == 1:   # one slice (a steady state): the ribbon is this profile along its length
            ax.plot(x * 100, data[0], "o-" if x.size > 1 else "o")
            ax.set_xlabel("x across the width [cm]")
            ax.set_ylabel(label)
            ax.set_title("one slice (steady state): uniform along the ribbon", fontsize=9)
            ax.grid(alpha=0.3)
            continue
        if x.size > 1:
            im = ax.pcolormesh(x * 100, s * 100, data, shading="nearest", cmap=cmap)
            ax.set_xlabel("x across the width [cm]")
        else:
            im = ax.pcolormesh([-0.5, 0.5], s * 100, np.repeat(data, 2, axis=1), shading="nearest", cmap=cmap)
            ax.set_xlabel("width (plane strain: uniform)")
        ax.set_ylabel("position along the ribbon s [cm]")
        fig.colorbar(im, ax=ax, label=label)
    fig.suptitle("Ribbon maps at the narrowest gap")
    savefig_atomic(fig, outdir / "ribbon_maps.png", dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True, constrained_layout=True)
    axes[0].plot(edges["time"], edges["rho_left"], label="left (5 mm from cheek plate)")
    axes[0].plot(edges["time"], edges["rho_right"], "--", label="right")
    axes[0].set_ylabel("relative density [-]")
    axes[0].legend()
    axes[1].plot(edges["time"], edges["p_left"] / 1e6)
    axes[1].plot(edges["time"], edges["p_right"] / 1e6, "--")
    axes[1].set_ylabel("roll pressure [MPa]")
    axes[1].set_xlabel("time [s]")
    savefig_atomic(fig, outdir / "edge_series.png", dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    from workflow_scripts.common.validation import load_validated_or_exit

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gap", required=True, help="gap.csv written by the FEM stage")
    ap.add_argument("--inlet", help="inlet_velocity.txt the FEM ran with (for the inlet-to-gap lag)")
    ap.add_argument("--scene", action="append", default=[])
    ap.add_argument("--outdir", required=True)
    args = ap.parse_args(argv)
    summary = assemble_ribbon(load_validated_or_exit(*args.scene), args.gap, args.outdir, args.inlet)
    print(json.dumps({k: summary[k] for k in ("n_slices", "rho")}, indent=2))
    return 0


def from_snakemake(smk) -> None:
    assemble_ribbon(smk.config, smk.input.gap, Path(smk.output.summary).parent, smk.input.inlet)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
