"""The DEM run record as the bridge stages read it: time step, output interval, screw phase.

The DEM stage's ``run.json`` gives the LIGGGHTS timestep and output interval; a snapshot's time is
``step × timestep + time_offset`` (``time_offset`` 0 unless run.json says otherwise). The screw
period T_S comes from the config (60 / operation.screw_rpm) and must agree with run.json's when it
records one.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

_PERIOD_KEYS = ("screw_period", "screw_period_s", "T_S")
_OFFSET_KEYS = ("time_offset", "time")


@dataclass(frozen=True)
class RunInfo:
    """What the bridge needs from run.json: timestep [s], output interval Δt [s], T_S [s], offset [s]."""

    timestep: float
    output_interval: float
    screw_period: float
    time_offset: float = 0.0
    screw_omega: float | None = None          # rad/s about +z during operation (sign = sense), if recorded
    screw_omega_loading: float | None = None  # rad/s about +z during loading, if recorded
    t_transient: float | None = None          # s, start of the transient (operational speeds), if recorded
    t_recording: float | None = None          # s, start of the DEM's recording phase, if recorded
    slab_z_range: tuple[float, float] | None = None  # m, z range the DEM wrote to slab/, if recorded

    def screw_angle(self, t: float) -> float | None:
        """Screw angle [rad, in [0, 2π)] at time t ≥ t_transient, by the DEM's convention
        (run.json screw_phase_convention): ω (t − t_tr) + ω_load t_tr; None if not recorded."""
        if None in (self.screw_omega, self.screw_omega_loading, self.t_transient):
            return None
        angle = self.screw_omega * (t - self.t_transient) + self.screw_omega_loading * self.t_transient
        return float(np.mod(angle, 2 * np.pi))

    @property
    def screw_angle_at_phase_zero(self) -> float | None:
        """Screw angle at t = k T_S (the absolute phase origin), the same for every k ≥ t_tr/T_S."""
        if self.t_transient is None:
            return None
        return self.screw_angle(np.ceil(self.t_transient / self.screw_period) * self.screw_period)

    @property
    def rotation_sign(self) -> int:
        """Sign of the screw's angular velocity about +z; -1 (Eq. 12 as written) if not recorded."""
        return -1 if self.screw_omega is None or self.screw_omega < 0 else 1

    def time_of(self, step) -> np.ndarray:
        """Simulated time [s] of LIGGGHTS step number(s) ``step``."""
        return np.asarray(step, dtype=float) * self.timestep + self.time_offset

    def step_of(self, time) -> np.ndarray:
        """Nearest LIGGGHTS step number(s) of time(s) ``time`` [s]."""
        return np.rint((np.asarray(time, float) - self.time_offset) / self.timestep).astype(np.int64)


def _first_number(record: Mapping[str, Any], keys) -> float | None:
    for k in keys:
        v = record.get(k)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return float(v)
    return None


def run_info(run_json: str | Path | Mapping, cfg: Mapping) -> RunInfo:
    """RunInfo from the DEM's run.json (path or dict), cross-checked with the config."""
    if isinstance(run_json, Mapping):
        record, where = dict(run_json), "run.json"
    else:
        where = str(run_json)
        try:
            record = json.loads(Path(run_json).read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{where}: not a JSON run record ({exc}): truncated or corrupted, rerun the DEM") from None
        if not isinstance(record, Mapping):
            raise ValueError(f"{where}: top level must be a JSON object, found {type(record).__name__}")
    timestep = _first_number(record, ("timestep", "dt"))
    interval = _first_number(record, ("output_interval",))
    if timestep is None or not timestep > 0:
        raise ValueError(f"{where}: 'timestep' missing or not > 0 (got {record.get('timestep')!r})")
    if interval is None:
        interval = float(cfg["dem"]["output_interval"])
    if not interval > 0:
        raise ValueError(f"{where}: output_interval = {interval}: must be > 0 s")
    period_cfg = 60.0 / float(cfg["operation"]["screw_rpm"])
    period = _first_number(record, _PERIOD_KEYS)
    if period is not None and abs(period - period_cfg) > 1e-9 * period_cfg:
        raise ValueError(f"{where}: screw period {period} s differs from the config's 60/operation.screw_rpm "
                         f"= {period_cfg} s: the DEM ran with another screw speed")
    offset = _first_number(record, _OFFSET_KEYS) or 0.0
    omega = record.get("omega") if isinstance(record.get("omega"), Mapping) else {}
    starts = record.get("phase_start_times") if isinstance(record.get("phase_start_times"), Mapping) else {}
    slab = record.get("slab_z_range")
    slab = (float(slab[0]), float(slab[1])) if isinstance(slab, (list, tuple)) and len(slab) == 2 else None
    return RunInfo(timestep, interval, period_cfg, offset,
                   screw_omega=_number_or_none(omega.get("screw")),
                   screw_omega_loading=_number_or_none(omega.get("screw_loading")),
                   t_transient=_number_or_none(starts.get("transient")),
                   t_recording=_number_or_none(starts.get("recording")),
                   slab_z_range=slab)


def _number_or_none(value) -> float | None:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None
