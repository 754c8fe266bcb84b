"""Stability stress suite of the FEM stage: every case converges or stops with a named cause.

Each case runs the real plane-strain stage (FreeFEM) on a uniform feed at the edges of its inputs:
roll and cheek friction 0 and 1, feeds from a tenth to ten times the band the mass balance accepts,
a nip at ribbon density 0.9, coarse and fine meshes, long pseudo-time and physical time steps, the
inlet density at and below the lower end of the material's calibrated range. A case passes if

* the stage returns a converged steady state with mass in = mass out within 1 % and no NaN or inf
  in any table it wrote (CSV, Parquet, JSON), or
* it raises the stage's own error (FeedRejected, FemError, a refused config) in one line that names
  the configuration key (or the file) to change.

Anything else (a traceback from inside, a silent non-converged result, a NaN in a table) fails.

Fast form (CI): the cases marked ``FAST``. Full form, one command::

    ROLLSIM_STRESS=full .venv/bin/python -m pytest tests/stress -v
"""
import os
import re
import shutil

import pytest
from output_scan import non_finite

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import ConfigError, validate_config
from workflow_scripts.feed.inlet_field import fem_inlet_nodes, uniform_feed, write_inlet_velocity
from workflow_scripts.fem.balance import FeedRejected
from workflow_scripts.fem.plane_strain import FemError
from workflow_scripts.fem.solve import run_fem

pytestmark = [pytest.mark.tool,
              pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")]

FULL = os.environ.get("ROLLSIM_STRESS") == "full"
FEED = 2e-3   # m/s on the 6 cm inlet: rho_gap 0.573 by the plane-strain mass balance (uniform-feed scene)
# the balance accepts rho_in < rho_gap < 1: feeds between FEED * 0.30/0.573 and FEED * 1/0.573
BAND_LOW, BAND_HIGH = FEED * 0.30 / 0.573, FEED * 1.0 / 0.573
# a refusal must name what to change: a configuration key of these sections, or a file
NAMES_A_KEY = re.compile(r"\b(fem|feed|operation|geometry|johanson|config)\.[a-z_.*]+|\.yaml|\.txt|\.csv")

# (id, overlay, feed velocity [m/s], fast form)
CASES = [
    ("friction-0", {"fem": {"friction_roll": 0.0, "friction_cheek": 0.0}}, FEED, True),
    ("friction-1", {"fem": {"friction_roll": 1.0, "friction_cheek": 1.0},
                    "johanson": {"effective_friction_angle_deg": 50.0}}, FEED, True),
    ("feed-x0.1-of-band", {}, 0.1 * BAND_LOW, True),
    ("feed-x10-of-band", {}, 10.0 * BAND_HIGH, True),
    ("ribbon-0.9", {}, FEED * 0.9 / 0.573, True),
    ("coarse-mesh", {"fem": {"mesh": {"inlet_ny": 5, "n_axial": 8}}}, FEED, True),
    ("friction-0.05", {"fem": {"friction_roll": 0.05, "friction_cheek": 0.05}}, FEED, False),
    ("friction-0.2", {"fem": {"friction_roll": 0.2}}, FEED, False),
    ("friction-0.7", {"fem": {"friction_roll": 0.7}}, FEED, False),
    ("feed-band-low-edge", {}, 1.05 * BAND_LOW, False),
    ("feed-band-high-edge", {}, 0.97 * BAND_HIGH, False),
    ("fine-mesh", {"fem": {"mesh": {"inlet_ny": 31, "n_axial": 40}}}, FEED, False),
    ("long-pseudo-steps", {"fem": {"time": {"spinup_step": 50.0, "spinup_cfl": 4.0}}}, FEED, False),
    ("uniform-pseudo-steps", {"fem": {"time": {"spinup_cfl": 0.0, "spinup_step": 0.5}}}, FEED, False),
    ("recorded-long-physical-step", {"fem": {"time": {"mode": "periodic", "step": 0.25, "screw_periods": 1}}},
     FEED, False),
    ("inlet-density-below-material-range", {"fem": {"inlet_relative_density": 0.25}}, FEED, False),
    ("inlet-density-0.45", {"fem": {"inlet_relative_density": 0.45}}, FEED * 0.3 / 0.45, False),
]
SELECTED = [pytest.param(*c[:3], id=c[0]) for c in CASES if FULL or c[3]]


def stress_config(overlay):
    base = {"scene": "fem-stress", "feed": {"source": "uniform"},
            "fem": {"dimension": 2, "mesh": {"inlet_ny": 11, "n_axial": 16},
                    "time": {"mode": "steady", "screw_periods": 1, "spinup_max_steps": 300},
                    "solver": {"tolerance": 1e-4, "max_iterations": 60}, "output": {"vtk_every": 0}}}
    return validate_config(load_config(base, overlay))


@pytest.mark.parametrize("case, overlay, feed", SELECTED)
def test_fem_case_converges_or_stops_with_a_named_cause(case, overlay, feed, tmp_path):
    try:
        cfg = stress_config(overlay)
        nodes = fem_inlet_nodes(cfg)
        times, vz = uniform_feed(nodes, feed)
        write_inlet_velocity(tmp_path / "inlet_velocity.txt", nodes, times, vz, 1.25)
        summary = run_fem(cfg, tmp_path / "inlet_velocity.txt", tmp_path / "fem", log=tmp_path / "fem.log")
    except (ConfigError, FeedRejected, FemError) as exc:
        message = str(exc)
        print(f"{case}: stopped: {message}")
        assert "\n" not in message.strip(), f"{case}: a refusal is one line, got:\n{message}"
        assert NAMES_A_KEY.search(message), f"{case}: the refusal names no key or file: {message}"
        assert "Traceback" not in message
        return
    print(f"{case}: converged: {summary['spinup_steps']} spin-up steps, gap density {summary['gap_density']:.4f}"
          f" (balance {summary['gap_density_mass_balance']:.4f}), mass in/out {summary['mass_relative_difference']:.2e}")
    assert summary["spinup_converged"] and summary["nonconverged_steps"] == 0, case
    assert summary["mass_relative_difference"] <= 0.01, case
    assert non_finite(tmp_path / "fem") == [], case
