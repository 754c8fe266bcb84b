"""A-priori mass balance of the compaction region (docs/method.md §6), checked before any FEM solve.

With a prescribed inlet velocity and a fixed gap, steady state (period-averaged) requires

    rho_gap * v_exit * g * w_R = rho_in * ∫ v_z dA                                    (docs/method.md §6)

where v_exit ≈ ω R is the roll surface speed at the narrowest gap. In plane strain (fem.dimension =
2) everything is per metre of roll width: w_R = 1 and ∫ v_z dA becomes ∫ v_z dy over the inlet
height. A feed that needs rho_gap >= 1 cannot be taken by the rolls; one with rho_gap < rho_in
starves them (the powder would have to dilate). Both are refused with the numbers and what to change.

Standalone::

    python -m workflow_scripts.fem.mass_balance --scene uniform-feed --inlet results/uniform-feed/inlet/inlet_velocity.txt
"""
import math
from pathlib import Path
from typing import Mapping

import numpy as np

from workflow_scripts.feed.inlet_field import (
    inlet_area,
    inlet_flow_rate,
    read_inlet_velocity,
    require_config_inlet_nodes,
)


class FeedRejected(ValueError):
    """The feed cannot reach a steady state with this gap and roll speed."""


def roll_surface_speed(roll_rpm: float, roll_diameter: float) -> float:
    """Roll surface speed ω R [m/s] from the roll speed [rpm] and diameter [m] (6 rpm, 10 cm -> 0.0314)."""
    if not (math.isfinite(roll_rpm) and roll_rpm > 0):
        raise ValueError(f"operation.roll_rpm = {roll_rpm}: must be a finite speed > 0 rpm")
    if not (math.isfinite(roll_diameter) and roll_diameter > 0):
        raise ValueError(f"geometry.rolls.diameter = {roll_diameter}: must be > 0 m")
    return 2.0 * math.pi * roll_rpm / 60.0 * 0.5 * roll_diameter


def period_mean(values: np.ndarray, times: np.ndarray, period: float) -> float:
    """Time mean over one period of a periodic sample ``values(times)``, trapezoidal with wrap-around.

    ``times`` in [0, period) [s]; linear interpolation between phases is the same model the FEM
    uses for the inlet, so this is the exact mean of the inflow the FEM sees.
    """
    values = np.asarray(values, float).ravel()
    times = np.asarray(times, float).ravel()
    if values.shape != times.shape or values.size == 0:
        raise ValueError(f"period_mean: {values.size} values for {times.size} phase times")
    if values.size == 1:
        return float(values[0])
    order = np.argsort(times)
    t = np.append(times[order], times[order][0] + period)
    v = np.append(values[order], values[order][0])
    return float(np.trapezoid(v, t) / period)


def sampled_period_mean(values: np.ndarray, times: np.ndarray, period: float, step: float) -> float:
    """Mean of a periodic sample ``values(times)`` as a time loop of step ``step`` [s] sees it.

    The FEM's physical-time steps (backward Euler) apply the inlet at t_k = k step, k = 1 .. n,
    n step = period, interpolated linearly between phases; the mass they feed per period is
    step * sum_k values(t_k). For a noisy DEM feed sampled coarser than its phases this differs from
    :func:`period_mean` (aliasing): ci DEM feed (125 phases in 1.25 s), inflow +1.3 % at 0.025 s,
    +3e-5 at 0.0125 s.
    """
    values = np.asarray(values, float).ravel()
    times = np.asarray(times, float).ravel()
    if values.size == 1:
        return float(values[0])
    n = int(round(period / step))
    if n < 1:
        raise ValueError(f"sampled_period_mean: step {step} s is longer than the period {period} s")
    order = np.argsort(times)
    t = np.append(times[order], times[order][0] + period)
    v = np.append(values[order], values[order][0])
    tk = np.arange(1, n + 1) * step
    tk = t[0] + np.mod(tk - t[0], period)
    return float(np.interp(tk, t, v).mean())


def gap_density_required(rho_in: float, inflow_rate: np.ndarray | float, exit_speed: float,
                         gap: float, width: float = 1.0) -> np.ndarray | float:
    """Relative density at the gap that balances the inflow: rho_in Q / (v_exit g w_R) [-].

    ``inflow_rate`` Q = ∫ v_z dA [m^3/s] (3-D, with ``width`` = w_R [m]) or ∫ v_z dy [m^2/s]
    (plane strain, ``width`` = 1); ``exit_speed`` [m/s]; ``gap`` [m]. Vectorised over Q.
    """
    for name, val in (("fem.inlet_relative_density", rho_in), ("roll surface speed", exit_speed),
                      ("geometry.rolls.gap", gap), ("roll width", width)):
        if not (math.isfinite(val) and val > 0):
            raise ValueError(f"{name} = {val}: must be finite and > 0")
    q = np.asarray(inflow_rate, float)
    if not np.all(np.isfinite(q)):
        raise ValueError("inflow rate contains NaN/inf: the inlet velocity file is corrupt")
    out = rho_in * q / (exit_speed * gap * width)
    return float(out) if np.ndim(out) == 0 else out


def physical_time_step(cfg: Mapping) -> float | None:
    """fem.time.step [s] when the FEM steps through the feed's phases in physical time (compaction
    model fem, mode periodic), else None (mode steady runs only the period-mean feed; the analytical
    model has no time loop)."""
    tcfg = cfg["fem"]["time"]
    if cfg.get("compaction", {}).get("model", "fem") != "fem" or tcfg.get("mode", "periodic") != "periodic":
        return None
    return float(tcfg["step"])


def check_feed(cfg: Mapping, nodes: np.ndarray, times: np.ndarray, vz: np.ndarray, period: float,
               dimension: int | None = None, time_step: float | None = None) -> dict:
    """Refuse a feed the rolls cannot take (rho_gap >= 1) or that starves them (rho_gap < rho_in).

    ``time_step`` [s] (the FEM's physical-time step, for a run that steps through the phases):
    also refuse a feed whose inflow, sampled at that step (:func:`sampled_period_mean`), misses the
    period mean by more than fem.time.record_mass_tolerance -- the FEM would be fed a different mass
    than the DEM delivered. Returns the balance as a dict (SI units); raises :class:`FeedRejected`
    naming the numbers and what to change.
    """
    dim = int(cfg["fem"]["dimension"] if dimension is None else dimension)
    try:
        require_config_inlet_nodes(cfg, nodes, "inlet velocity file", dimension=dim)
    except ValueError as exc:
        raise FeedRejected(str(exc)) from None
    rho_in = float(cfg["fem"]["inlet_relative_density"])
    rolls = cfg["geometry"]["rolls"]
    gap = float(rolls["gap"])
    width = float(rolls["width"]) if dim == 3 else 1.0
    v_exit = roll_surface_speed(float(cfg["operation"]["roll_rpm"]), float(rolls["diameter"]))
    q_phase = np.asarray(inlet_flow_rate(nodes, vz, cfg, dimension=dim), float)
    q_mean = period_mean(q_phase, times, period)
    rho_gap = gap_density_required(rho_in, q_mean, v_exit, gap, width)
    rho_phase = gap_density_required(rho_in, q_phase, v_exit, gap, width)
    per = "per m of roll width " if dim == 2 else ""
    result = {
        "dimension": dim,
        "inlet_relative_density": rho_in,
        "inflow_rate_mean": q_mean,
        "inflow_rate_unit": "m^2/s (per m of width)" if dim == 2 else "m^3/s",
        "exit_speed": v_exit,
        "gap": gap,
        "width": width,
        "gap_density_required": rho_gap,
        "gap_density_required_min_phase": float(np.min(rho_phase)),
        "gap_density_required_max_phase": float(np.max(rho_phase)),
        # mean inlet speed over the roll surface speed: what the rolls must draw by friction
        # (fem3d_stage.FEED_TO_ROLL_SPEED_MEASURED for the 3-D limit measured on it)
        "feed_to_roll_speed": q_mean / (inlet_area(cfg, dim) * v_exit),
    }
    if time_step is not None and len(q_phase) > 1:
        q_sampled = sampled_period_mean(q_phase, times, period, float(time_step))
        error = abs(q_sampled / q_mean - 1.0)
        tol = float(cfg["fem"]["time"]["record_mass_tolerance"])
        result.update({"inflow_rate_sampled_mean": q_sampled, "inflow_sampling_error": error})
        if error > tol:
            raise FeedRejected(
                f"fem.time.step = {time_step} s samples the inlet's {len(q_phase)} phases so that the mean "
                f"inflow per screw period is {q_sampled:.5g} {result['inflow_rate_unit']}, {100 * error:.2f} % "
                f"off its period mean {q_mean:.5g} (constraint: within fem.time.record_mass_tolerance = {tol}); "
                f"choose a step that resolves the phases (the phase spacing is {period / len(q_phase):.4g} s)")
    cap = rho_in * v_exit * gap * width
    if rho_gap >= 1.0:
        raise FeedRejected(
            f"feed rejected: the mean inflow {q_mean:.4g} {result['inflow_rate_unit']} {per}at relative "
            f"density {rho_in} needs a gap relative density {rho_gap:.3f} >= 1 (the rolls take at most "
            f"{cap / rho_in:.4g} at full density, v_exit = {v_exit:.4g} m/s, gap {gap} m). "
            f"Lower the feed velocity (feed.*) by a factor > {rho_gap:.2f}, or raise operation.roll_rpm "
            f"or geometry.rolls.gap.")
    if rho_gap < rho_in:
        raise FeedRejected(
            f"feed rejected: the mean inflow {q_mean:.4g} {result['inflow_rate_unit']} {per}gives a gap "
            f"relative density {rho_gap:.3f} < inlet density {rho_in} (the rolls starve: they would take "
            f"{cap:.4g} at the inlet density). Raise the feed velocity (feed.*) by a factor > "
            f"{rho_in / rho_gap:.2f}, or lower operation.roll_rpm or geometry.rolls.gap.")
    return result


def check_inlet_file(cfg: Mapping, inlet_path: str | Path) -> dict:
    nodes, times, vz, period = read_inlet_velocity(inlet_path)
    return check_feed(cfg, nodes, times, vz, period, time_step=physical_time_step(cfg))
