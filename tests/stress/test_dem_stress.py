"""Stability stress suite of the DEM stage: the time step swept up to and past the Rayleigh limit.

The ci scene's particles; dt_R the Rayleigh time step of the smallest radius class (docs/method.md §2).

* Every dt up to the guard (dem.guards.rayleigh_fraction, default 0.2 dt_R) is accepted by the
  validation, every dt above it refused before any run, in one line naming dem.timestep.
* With the guard opened (rayleigh_fraction 1), real LIGGGHTS runs of the ci scene's loading and
  early transient (0.05 s) at 0.2, 0.5 and 0.9 dt_R: each either runs with no particle lost
  beyond dem.guards.max_lost_fraction and finite tables, or stops with the guard's one-line message
  and publishes nothing (no results/<scene>/dem/ folder). The fast form runs 0.2 and 0.9 dt_R.

Full form: ``ROLLSIM_STRESS=full .venv/bin/python -m pytest tests/stress``.
"""
import math
import os
import shutil

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.common import validation
from workflow_scripts.common.config import deep_merge, load_config
from workflow_scripts.common.validation import ConfigError, validate_config
from workflow_scripts.dem import run as DR
from workflow_scripts.geometry import machine as G

FULL = os.environ.get("ROLLSIM_STRESS") == "full"
SHORT = {"dem": {"phases": {"loading_time": 0.02, "transient_time": 0.1}, "restart_every": 5}}
RUN_TIME = 0.05   # s: the loading, its relaxation and the start of the transient


def timestep_near(cfg, fraction: float) -> tuple[float, float]:
    """The largest dt <= fraction x dt_R that divides dem.output_interval (the validation asks it),
    and its actual fraction of dt_R."""
    dt_r, interval = ci_rayleigh(cfg), float(cfg["dem"]["output_interval"])
    dt = interval / math.ceil(interval / (fraction * dt_r) - 1e-9)
    return dt, dt / dt_r


def ci_rayleigh(cfg) -> float:
    """The Rayleigh time step the validation and the DEM stage use (smallest radius class, scaled E)."""
    return float(validation.summary(validate_config(cfg))["Rayleigh time step [s]"])


@pytest.mark.parametrize("fraction", [0.05, 0.1, 0.2, 0.21, 0.3, 0.5, 0.9, 1.0, 1.5, 3.0])
def test_timestep_sweep_is_accepted_up_to_the_guard_and_refused_past_it(fraction):
    cfg = load_config("ci", SHORT)
    guard = float(cfg["dem"]["guards"]["rayleigh_fraction"])
    dt, fraction = timestep_near(cfg, fraction)
    bad = deep_merge(cfg, {"dem": {"timestep": dt}})
    if fraction <= guard * (1 + 1e-12):
        validate_config(bad)
        return
    with pytest.raises(ConfigError) as exc:
        validate_config(bad)
    message = str(exc.value).strip()
    assert "dem.timestep" in message and "Rayleigh" in message and "\n" not in message, message


@pytest.fixture(scope="module")
def ci_geometry(tmp_path_factory):
    d = tmp_path_factory.mktemp("geometry")
    G.write_geometry(validate_config(load_config("ci", SHORT)), d)
    return d


RUN_FRACTIONS = [0.2, 0.5, 0.9] if FULL else [0.2, 0.9]


@pytest.mark.tool
@pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts not installed")
@pytest.mark.parametrize("fraction", RUN_FRACTIONS)
def test_dem_at_a_large_timestep_runs_clean_or_stops_with_the_guard(fraction, ci_geometry, tmp_path):
    cfg = load_config("ci", SHORT)
    dt, fraction = timestep_near(cfg, fraction)
    cfg = validate_config(deep_merge(cfg, {"dem": {"timestep": dt, "guards": {"rayleigh_fraction": 1.0}}}))
    out = tmp_path / "dem"
    try:
        info = DR.run_dem(cfg, ci_geometry, tmp_path / "work", out, end_step=int(round(RUN_TIME / dt)))
    except DR.DemRunError as exc:
        message = str(exc).strip()
        print(f"dt = {fraction} dt_R: stopped: {message}")
        assert "\n" not in message and "dem." in message, message
        assert not out.exists(), "a stopped DEM run must not publish results"
        return
    counts = pd.read_csv(out / "counts.csv")
    throughput = pd.read_csv(out / "throughput.csv")
    for name, table in (("counts.csv", counts), ("throughput.csv", throughput)):
        num = table.select_dtypes("number").drop(columns=["mean_vz"], errors="ignore")   # NaN = empty slab, documented
        assert np.isfinite(num.to_numpy(float)).all(), name
    # the guards stop a run during it; a finished run must show their quantities within bounds
    guards = cfg["dem"]["guards"]
    lost = counts["lost"].to_numpy(float) / counts["inserted"].to_numpy(float)
    print(f"dt = {fraction:.3f} dt_R: ran {len(counts)} intervals, {int(counts['inserted'].iloc[-1])} inserted, "
          f"lost fraction {lost.max():.3g}, max overlap / r_min {counts['max_overlap_ratio'].max():.3g}")
    assert counts["inserted"].iloc[-1] > 0 and info["timestep"] == pytest.approx(dt)
    assert info["dt_over_rayleigh"] == pytest.approx(fraction, rel=1e-6)   # the stage ran the step swept
    assert lost.max() <= float(guards["max_lost_fraction"])
    assert counts["max_overlap_ratio"].max() <= float(guards["max_overlap_ratio"])
