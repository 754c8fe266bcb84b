"""Steady-state detection from the DEM throughput (Mazor et al. 2018, §3, Eq. 9; docs/method.md §3).

V(z; t) is the particle volume crossing station z during the output interval ending at t. The raw
per-interval values pulse once per screw turn, so V is first smoothed by a sliding mean over
``smoothing_turns`` screw periods centred on t. With V_steady(z) the mean raw V over the last
``reference_window_turns`` periods,

    S(z; t) = |V̄(z; t) − V_steady(z)| / V_steady(z)                          (Eq. 9)

DECISION (the method says "steady from the first t after which S < tol on every plane for at least one
screw period"): the run is steady from the first t at which S < ``tolerance`` on every station and
stays so for ``hold_turns`` periods. The window is centred so the detected time is an unbiased
estimate of when the signal enters the tolerance band (a trailing window reports half a window
late, a leading one half a window early).
Recording starts at the first t ≥ t_steady with t = t_ref + k T_S, k integer: screw phase t* = 0 is
a fixed screw angle. t_ref = 0 (``phase_origin: absolute``, docs/method.md §3: whole multiples of T_S) or
the DEM's recording start (``phase_origin: dem_recording``, for short scenes whose recording phase
does not start on a multiple of T_S); the screw angle at t* = 0 is recorded either way.
"""
from dataclasses import dataclass

import numpy as np
import pandas as pd


class SteadyStateError(RuntimeError):
    """The run never became steady, or the steady part is too short to record; says what to change.

    ``summary`` holds what was computed (V_steady, S per station, windows) for a diagnostic plot.
    """

    def __init__(self, message: str, summary: dict | None = None):
        super().__init__(message)
        self.summary = summary


@dataclass
class ThroughputTable:
    """V(z; t) on a regular time axis: ``volume[k, s]`` [m³] for ``times[k]`` [s], station s."""

    times: np.ndarray
    stations: list[str]
    z: np.ndarray
    volume: np.ndarray
    interval: float


def throughput_table(frame: pd.DataFrame, source: str = "throughput.csv") -> ThroughputTable:
    """Pivot the long throughput table (time, station, z, volume, ...) to (time × station).

    Refuses missing columns, NaN volumes, missing (time, station) rows and irregular time steps.
    """
    need = {"time", "station", "z", "volume"}
    missing = need - set(frame.columns)
    if missing:
        raise ValueError(f"{source}: columns {sorted(missing)} missing (have {list(frame.columns)})")
    if frame["volume"].isna().any() or frame["time"].isna().any():
        raise ValueError(f"{source}: NaN in 'time' or 'volume'")
    if frame.duplicated(["time", "station"]).any():
        dup = frame[frame.duplicated(["time", "station"], keep=False)].iloc[0]
        raise ValueError(f"{source}: duplicate row for time {dup['time']} station {dup['station']}")
    wide = frame.pivot(index="time", columns="station", values="volume").sort_index()
    stations = sorted(wide.columns, key=lambda s: float(frame.loc[frame["station"] == s, "z"].iloc[0]))
    wide = wide[stations]
    if wide.isna().any().any():
        t_bad = wide.index[wide.isna().any(axis=1)][0]
        raise ValueError(f"{source}: some stations have no row at time {t_bad} s")
    times = wide.index.to_numpy(float)
    if len(times) < 3:
        raise ValueError(f"{source}: only {len(times)} time rows; need a time series")
    steps = np.diff(times)
    interval = float(np.median(steps))
    if np.max(np.abs(steps - interval)) > 1e-6 * interval + 1e-12:
        k = int(np.argmax(np.abs(steps - interval)))
        raise ValueError(f"{source}: irregular time axis: step {steps[k]:.6g} s after t = {times[k]:.6g} s "
                         f"(median {interval:.6g} s)")
    z = np.array([float(frame.loc[frame["station"] == s, "z"].iloc[0]) for s in stations])
    return ThroughputTable(times, list(stations), z, wide.to_numpy(float), interval)


def centred_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of the ``window`` rows centred on row k (rows k − ⌊(w−1)/2⌋ … k + ⌈(w−1)/2⌉), along
    axis 0; NaN where the window does not fit in the record."""
    values = np.asarray(values, float)
    if window <= 1:
        return values.copy()
    before = (window - 1) // 2
    csum = np.cumsum(np.vstack([np.zeros((1,) + values.shape[1:]), values]), axis=0)
    out = np.full(values.shape, np.nan)
    means = (csum[window:] - csum[:-window]) / window          # means[j] = mean of rows j … j+w−1
    out[before:before + len(means)] = means
    return out


def relative_deviation(smoothed: np.ndarray, v_steady: np.ndarray) -> np.ndarray:
    """S(z; t) = |V(z; t) − V_steady(z)| / V_steady(z) (Eq. 9), shape of ``smoothed``. V_steady > 0."""
    return np.abs(smoothed - v_steady) / v_steady


def first_steady_index(deviation: np.ndarray, tolerance: float, hold: int) -> int | None:
    """First row k with S < tolerance on every station for rows k … k + hold − 1, else None.

    NaN (no full smoothing window yet) counts as not steady.
    """
    ok = np.all(deviation < tolerance, axis=1)  # NaN < tol is False
    hold = max(int(hold), 1)
    if len(ok) < hold:
        return None
    runs = np.convolve(ok.astype(int), np.ones(hold, int), mode="valid")  # runs[k] = sum ok[k:k+hold]
    hits = np.flatnonzero(runs == hold)
    return int(hits[0]) if hits.size else None


def next_period_start(time: float, period: float, origin: float = 0.0) -> float:
    """Smallest ``origin + k·period`` (k integer) that is ≥ ``time`` (with a 1e-9 relative slack)."""
    return float(origin + np.ceil((time - origin) / period - 1e-9) * period)


def samples_per(duration: float, interval: float) -> int:
    """Number of output intervals in ``duration`` (rounded, at least 1)."""
    return max(1, int(round(duration / interval)))


def analyse(table: ThroughputTable, period: float, tolerance: float, smoothing_turns: float,
            reference_window_turns: float, hold_turns: float, record_turns: int,
            phase_origin: float = 0.0) -> dict:
    """Steady state of a throughput record; returns the summary dict (also what the rule writes).

    ``phase_origin`` t_ref [s]: recording starts at a time t_ref + k T_S (t* = 0).

    Raises :class:`SteadyStateError` if S never stays below ``tolerance`` for ``hold_turns`` periods,
    or if the record ends before ``record_turns`` whole turns fit after the steady time.
    """
    dt = table.interval
    n_smooth = samples_per(smoothing_turns * period, dt) if smoothing_turns > 0 else 1
    n_ref = samples_per(reference_window_turns * period, dt)
    n_hold = samples_per(hold_turns * period, dt)
    if n_ref > len(table.times):
        raise SteadyStateError(f"steady_state.reference_window_turns = {reference_window_turns}: needs "
                               f"{n_ref} intervals, the throughput record has {len(table.times)}")
    v_steady = table.volume[-n_ref:].mean(axis=0)
    bad = [s for s, v in zip(table.stations, v_steady) if not v > 0]
    if bad:
        raise SteadyStateError(
            "no net flow towards +z at stations " + ", ".join(
                f"{s} (V_steady = {v:.3g} m³ per interval)" for s, v in zip(table.stations, v_steady) if s in bad)
            + ": S (Eq. 9) is undefined. Check that the rolls take the screw's delivery (dem.gap, "
              "operation.roll_rpm) and that the run is long enough to fill the chamber.")
    smoothed = centred_mean(table.volume, n_smooth)
    deviation = relative_deviation(smoothed, v_steady)
    k = first_steady_index(deviation, tolerance, n_hold)
    defined = deviation[np.all(np.isfinite(deviation), axis=1)]   # rows where the window fits
    if len(defined) == 0:
        raise SteadyStateError(f"steady_state.smoothing_turns = {smoothing_turns}: the {n_smooth}-interval "
                               f"window is longer than the throughput record ({len(table.times)} intervals)")
    last = defined[-n_hold:]
    per_station = {s: {"z": float(z), "V_steady": float(v), "S_final": float(defined[-1, i]),
                       "S_max_last_hold": float(last[:, i].max())}
                   for i, (s, z, v) in enumerate(zip(table.stations, table.z, v_steady))}
    summary = {
        "period": period, "interval": dt, "tolerance": tolerance,
        "smoothing_turns": smoothing_turns, "smoothing_samples": n_smooth,
        "reference_window_turns": reference_window_turns, "reference_samples": n_ref,
        "hold_turns": hold_turns, "hold_samples": n_hold, "record_turns": int(record_turns),
        "t_first": float(table.times[0]), "t_last": float(table.times[-1]),
        "stations": per_station,
    }
    if k is None:
        lines = "\n".join(f"  {s}: S at the last full window {d['S_final']:.3f}, max over the last "
                          f"{hold_turns:g} turn(s) "
                          f"{d['S_max_last_hold']:.3f} (V_steady {d['V_steady']:.3g} m³/interval)"
                          for s, d in per_station.items())
        raise SteadyStateError(
            f"the DEM run never became steady: S(z;t) (Eq. 9) did not stay below steady_state.tolerance = "
            f"{tolerance} on every station for {hold_turns:g} screw period(s) between t = "
            f"{table.times[0]:.4g} s and {table.times[-1]:.4g} s:\n{lines}\n"
            "What to change: simulate longer (dem.phases.transient_time / steady_turns), check that the "
            "roll outflow can take the screw's delivery (dem.gap, operation.roll_rpm; docs/method.md §10), smooth "
            "more (steady_state.smoothing_turns) or, knowingly, relax steady_state.tolerance.", summary)
    t_steady = float(table.times[k])
    t_start = next_period_start(t_steady, period, phase_origin)
    t_end = t_start + record_turns * period
    summary.update(t_steady=t_steady, t_record_start=t_start, t_record_end=t_end,
                   steady_index=k, phase_origin=phase_origin)
    # The record must reach the last snapshot of the window: t_end - dt (times are interval ends).
    if t_end - dt > table.times[-1] + 1e-9 * period:
        raise SteadyStateError(
            f"steady from t = {t_steady:.4g} s, so recording {record_turns} turns "
            f"(coarse_graining.turns) runs from {t_start:.4g} s to {t_end:.4g} s, but the DEM record ends at "
            f"{table.times[-1]:.4g} s. What to change: record longer (dem.phases.steady_turns), reach "
            "steady state sooner (dem.phases.transient_time, prefill), or average fewer turns. Note the "
            "recording is aligned to whole screw periods (t* = 0 at t = k T_S): a DEM whose recording phase "
            "starts at k T_S and lasts turns + 1 periods always fits.", summary)
    return summary


def series(table: ThroughputTable, summary: dict) -> pd.DataFrame:
    """Long table time, station, z, volume, volume_smoothed, S for the record (CSV output)."""
    smoothed = centred_mean(table.volume, summary["smoothing_samples"])
    v_steady = np.array([summary["stations"][s]["V_steady"] for s in table.stations])
    deviation = relative_deviation(smoothed, v_steady)
    nt, ns = table.volume.shape
    return pd.DataFrame({
        "time": np.repeat(table.times, ns), "station": np.tile(table.stations, nt),
        "z": np.tile(table.z, nt), "volume": table.volume.ravel(),
        "volume_smoothed": smoothed.ravel(), "S": deviation.ravel()})


def plot_deviation(table: ThroughputTable, summary: dict, path, title: str = "") -> None:
    """Fig. 6-style plot: S(z; t) per station, tolerance line, recording window shaded red."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    smoothed = centred_mean(table.volume, summary["smoothing_samples"])
    v_steady = np.array([summary["stations"][s]["V_steady"] for s in table.stations])
    deviation = relative_deviation(smoothed, v_steady)
    fig, ax = plt.subplots(figsize=(7.0, 4.0), dpi=120)
    for i, (s, z) in enumerate(zip(table.stations, table.z)):
        ax.plot(table.times, deviation[:, i], lw=1.2, label=f"{s} (z = {100 * z:.2f} cm)")
    ax.axhline(summary["tolerance"], color="k", ls="--", lw=0.8, label="tolerance")
    if "t_record_start" in summary:
        ax.axvspan(summary["t_record_start"], summary["t_record_end"], color="red", alpha=0.15,
                   label=f"recording ({summary['record_turns']} turn(s))")
        ax.axvline(summary["t_steady"], color="red", lw=0.8, ls=":")
    ax.set_yscale("log")
    finite = deviation[np.isfinite(deviation) & (deviation > 0)]
    if finite.size:
        ax.set_ylim(max(finite.min(), 1e-4), max(2.0, finite.max() * 1.2))
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$S(V(z;t))$  (Eq. 9, centred mean over "
                  f"{summary['smoothing_turns']:g} turn)")
    ax.set_title(title or "Relative deviation of the volumetric throughput")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    from workflow_scripts.common.atomic import savefig_atomic
    savefig_atomic(fig, path)
    plt.close(fig)

