"""The committed DEM fixture is what the current ci configuration makes: a fixture from another
configuration would let the bridge tests pass on data the workflow can no longer produce.
Regenerate it with ``python tests/regenerate_dem_fixture.py`` after changing the ci scene's DEM."""
import json
import math
from pathlib import Path

import pytest

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "dem_ci"


@pytest.fixture(scope="module")
def run_and_config():
    return json.loads((FIXTURE / "run.json").read_text()), validate_config(load_config("ci"))


def test_fixture_ran_at_the_ci_scene_speeds(run_and_config):
    run, cfg = run_and_config
    op = cfg["operation"]
    assert run["omega"]["rolls"] == pytest.approx(2 * math.pi * op["roll_rpm"] / 60, rel=1e-12)
    assert abs(run["omega"]["screw"]) == pytest.approx(2 * math.pi * op["screw_rpm"] / 60, rel=1e-12)
    assert run["screw_period"] == pytest.approx(60 / op["screw_rpm"], rel=1e-12)


def test_fixture_ran_with_the_ci_scene_particles_and_seed(run_and_config):
    run, cfg = run_and_config
    d = cfg["dem"]
    assert run["timestep"] == pytest.approx(d["timestep"], rel=1e-12)
    assert run["seeds"]["master"] == cfg["seed"]
    for key in ("size_scale", "stiffness_scale", "prefill"):
        assert run["knobs"][key] == pytest.approx(d["knobs"][key], rel=1e-12), key
