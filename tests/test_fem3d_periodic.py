"""3-D FEM, periodic (transient) path: a pulsating feed through the transient periods to the record.

The README's tapered chamber on the coarse 3-D mesh of scene uniform-feed-3d (5 x 7 inlet nodes,
P2), fed by the analytic rotating lobe (feed.analytic.amplitude 0.5) whose total flow pulsates by
+-10 % at the screw period T_S = 1.25 s, in fem.time.mode periodic with 2 steps of 0.625 s per period.
Two phases sample the period mean of the lobe and of the pulsation exactly (cos at 0 and pi); the
test is of the path and its conservation, not of the time accuracy (bench/bench_fem3d_timestep.py
measures that). What the path must deliver:

* the spin-up under the period-mean feed converges, the mean-feed settling is skipped (a feed with
  more than one phase), and the transient periods end by the periodic criterion
  (fem.time.periodic_tolerance) before fem.time.max_transient_periods;
* the recorded screw period keeps mass in = mass out within fem.time.record_mass_tolerance (1 %);
* its mean gap density is the 3-D mass balance's within 2 % (the steady acceptance bound);
* the gap density moves within the period by more than the Picard tolerance (1e-4): the periodic
  inlet reaches the gap.

Measured on the 2-core VM: with these 0.625 s steps periodic after 4 periods, recorded period-mean
gap density 0.5715 against the balance's 0.5745, 87 s; with 0.25 s steps after 8 periods (0.5704,
215 s in the suite), with 0.125 s after 9 (0.5702).
"""
import shutil

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config
from workflow_scripts.feed.inlet_field import analytic_feed, fem_inlet_nodes, screw_period, write_inlet_velocity
from workflow_scripts.fem.three_d import run_fem3d

pytestmark = [pytest.mark.tool,
              pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")]

MEAN = 1.27e-3    # m/s: rho_gap 0.574 by the 3-D mass balance in the tapered chamber (test_fem3d_uniform.py)
LOBE = 0.5        # -, feed.analytic.amplitude
PULSE = 0.1       # -, flow pulsation 1 + PULSE cos(2 pi t / T_S)
STEP = 0.625      # s, 2 steps per screw period
MAX_PERIODS = 16


@pytest.fixture(scope="module")
def periodic_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fem3d_periodic")
    cfg = validate_config(load_config("uniform-feed-3d", {
        "scene": "fem3dperiodic", "geometry": {"rolls": {"width": 0.038}},
        "feed": {"source": "analytic", "analytic": {"mean_velocity": MEAN, "amplitude": LOBE}},
        "fem": {"time": {"mode": "periodic", "step": STEP, "screw_periods": 1, "max_transient_periods": MAX_PERIODS},
                "output": {"vtk_every": 0}}}))
    nodes, period = fem_inlet_nodes(cfg), screw_period(cfg)
    times, vz = analytic_feed(nodes, MEAN, LOBE, period, int(round(period / STEP)),
                              float(cfg["geometry"]["casing"]["radius"]))
    vz = vz * (1.0 + PULSE * np.cos(2 * np.pi * times / period))[:, None]
    write_inlet_velocity(out / "inlet_velocity.txt", nodes, times, vz, period)
    # require_steady: the stage itself refuses a run that did not become periodic or whose recorded
    # period loses mass
    summary = run_fem3d(cfg, out / "inlet_velocity.txt", out / "fem", log=out / "fem.log", require_steady=True)
    return cfg, out / "fem", summary


def test_transient_periods_end_periodic(periodic_run):
    cfg, out, s = periodic_run
    assert s["spinup_converged"] and s["settle_steps"] == 0
    assert s["periodic_converged"] and 2 <= s["transient_periods"] < MAX_PERIODS
    tol = cfg["fem"]["time"]["periodic_tolerance"]
    assert 0 <= s["periodic_density_change"] < tol and 0 <= s["periodic_pressure_change"] < tol
    steps = pd.read_csv(out / "run" / "steps.csv")
    n = int(round(screw_period(cfg) / STEP))
    assert (steps["phase"] == "transient").sum() == s["transient_periods"] * n
    assert (steps["phase"] == "record").sum() == n


def test_recorded_period_keeps_mass_and_the_balance(periodic_run):
    cfg, _, s = periodic_run
    assert len(s["period_mass_relative_difference"]) == 1
    assert s["period_mass_relative_difference"][0] <= cfg["fem"]["time"]["record_mass_tolerance"]
    assert s["gap_density"] == pytest.approx(s["gap_density_mass_balance"], rel=0.02)


def test_the_pulsation_reaches_the_gap(periodic_run):
    _, out, s = periodic_run
    steps = pd.read_csv(out / "run" / "steps.csv")
    rho = steps.loc[steps["phase"] == "record", "gap_density"].to_numpy(float)
    assert np.ptp(rho) / rho.mean() > 1e-4
