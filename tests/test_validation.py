"""Config validation: every scene validates; bad configs are refused with key, value and rule."""
import math
import subprocess
import sys
from pathlib import Path

import pytest

from workflow_scripts.common.config import SCENES_DIR, load_config
from workflow_scripts.common.validation import (
    ConfigError,
    rayleigh_timestep,
    roll_meets_wall_z,
    validate_config,
)

SCENES = sorted(p.stem for p in SCENES_DIR.glob("*.yaml"))


@pytest.mark.parametrize("scene", SCENES)
def test_every_scene_validates(scene):
    cfg = validate_config(load_config(scene))
    assert cfg["scene"] == scene


# (overlay, key the message must name, a fragment of the rule)
BAD = [
    ({"dem": {"timestep": -1.0}}, "dem.timestep", "less than or equal to the minimum"),
    ({"dem": {"timestep": 5.0e-6}}, "dem.timestep", "Rayleigh"),             # Table 2's dt
    ({"geometry": {"rolls": {"gap": 0.0}}}, "geometry.rolls.gap", "minimum"),
    ({"operation": {"screw_rpm": 0}}, "operation.screw_rpm", "minimum"),
    ({"operation": {"roll_rpm": -6}}, "operation.roll_rpm", "minimum"),
    ({"dem": {"particle": {"radius": 0.0011}}}, "dem.particle.radius", "clearance"),
    ({"geometry": {"rolls": {"center_z": 0.215}, "stations": {"z4": 0.215}}}, "geometry.rolls.gap",
     "meet the chamber walls"),
    ({"coarse_graining": {"width_over_radius": 1.0}}, "coarse_graining.width_over_radius", "Eq. 10"),
    ({"coarse_graining": {"side": 0.058}}, "coarse_graining.side", "Eq. 10"),
    ({"seed": 15485864}, "seed", "prime"),
    ({"feed": {"source": "pipe"}}, "feed.source", "is not one of"),
    ({"dem": {"particle": {"youngs_modulus": "1.0e10"}}}, "dem.particle.youngs_modulus", "1.0e+10"),
    ({"fem": {"dimension": 4}}, "fem.dimension", "is not one of"),
    ({"dem": {"timestep": 3.0e-7}}, "dem.output_interval", "whole multiple"),
    ({"dem": {"phases": {"relax_time": 0.015}}}, "dem.phases.relax_time", "whole multiple"),
    ({"geometry": {"screw": {"flight_diameter": 0.04}}}, "geometry.screw.flight_diameter", "casing"),
    ({"geometry": {"stations": {"z3": 0.16}}}, "geometry.stations.z3", "increase"),
    ({"coarse_graining": {"turns": 9}}, "coarse_graining.turns", "steady_turns"),
    ({"fem": {"material": "config/materials/unobtainium.yaml"}}, "fem.material", "does not exist"),
    ({"dem": {"gapp": 0.004}}, "dem", "unknown key"),
    ({"feed": {"source": "file", "file": "nowhere.txt"}}, "feed.file", "does not exist"),
]


@pytest.mark.parametrize("overlay,key,rule", BAD, ids=[b[1] + ":" + b[2][:12] for b in BAD])
def test_bad_config_is_refused_naming_key_and_rule(overlay, key, rule):
    with pytest.raises(ConfigError) as info:
        validate_config(load_config(overlay))
    lines = str(info.value).splitlines()
    hit = [ln for ln in lines if ln.startswith(f"config error: {key}")]
    assert hit, f"no line names {key}: {lines}"
    assert any(rule in ln for ln in hit), f"rule '{rule}' not stated: {hit}"


def test_rayleigh_timestep_value():
    # docs/method.md §2 formula for Table 2's smallest particle: 0.81 mm, 1560 kg/m^3, E = 1e10 Pa, nu = 0.3.
    g = 1e10 / 2.6
    expected = math.pi * 0.81e-3 * math.sqrt(1560 / g) / (0.1631 * 0.3 + 0.8766)
    assert rayleigh_timestep(0.81e-3, 1560, 1e10, 0.3) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(1.75e-6, rel=0.01)


def test_roll_wall_meeting_point_matches_table3():
    # docs/method.md §1: with g = 0.2 cm the rolls meet y = +-3 cm at z ~ 16.5 cm (= z2 of Table 3).
    z = roll_meets_wall_z(0.05, 0.002, 0.21, 0.03)
    assert z == pytest.approx(0.165, abs=1e-3)
    # Exact check of the circle: the point lies on the roll surface.
    assert (0.05 + 0.001 - 0.03) ** 2 + (z - 0.21) ** 2 == pytest.approx(0.05 ** 2, rel=1e-12)


def test_validation_cli_reports_one_line_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("operation:\n  screw_rpm: -48\n")
    proc = subprocess.run([sys.executable, "-m", "workflow_scripts.common.validation", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        line for line in proc.stderr.strip().splitlines() if line.startswith("config error: operation.screw_rpm")]


def test_steady_mode_spinup_looser_than_the_record_tolerance_is_refused():
    # fem.time.mode steady records the spun-up state: a spin-up stopping at 2 % imbalance would fail
    # the 1 % record check only after the whole solve (a demo-sized run would)
    with pytest.raises(ConfigError, match=r"fem\.time\.spinup_tolerance.*record_mass_tolerance"):
        validate_config(load_config("uniform-feed", {"fem": {"time": {"spinup_tolerance": 0.02}}}))
    validate_config(load_config("uniform-feed", {"fem": {"time": {"spinup_tolerance": 0.02, "mode": "periodic"}}}))


def test_periodic_dem_feed_needs_a_step_dividing_the_screw_period():
    # the transient periods are compared at equal phases (fem_stage.transient_parameters); for a
    # DEM feed the config check must say so before the DEM runs (ci: T_S = 60 / 48 rpm = 1.25 s)
    with pytest.raises(ConfigError, match=r"fem\.time\.step = 0\.03: must divide the screw period T_S = 1\.25 s"):
        validate_config(load_config("ci", {"fem": {"time": {"mode": "periodic", "step": 0.03}}}))
    validate_config(load_config("ci", {"fem": {"time": {"mode": "periodic", "step": 0.0125}}}))
    # a uniform feed has one phase: no transient periods, any step
    validate_config(load_config("uniform-feed", {"fem": {"time": {"mode": "periodic", "step": 0.03}}}))


def test_schema_defaults_agree_with_the_base_config():
    # a default in config/schema.yaml fills a key an overlay-only config leaves out; where
    # config/config.yaml sets the same key, the two must agree, or a config built without the base
    # file (a test, a stage run standalone) silently runs other numbers
    import yaml

    from workflow_scripts.common.config import BASE_CONFIG
    from workflow_scripts.common.validation import SCHEMA

    schema = yaml.safe_load(Path(SCHEMA).read_text())
    base = yaml.safe_load(Path(BASE_CONFIG).read_text())

    def defaults(node, path=()):
        for key, sub in (node.get("properties") or {}).items():
            if isinstance(sub, dict):
                if "default" in sub and not isinstance(sub["default"], dict):   # {} = the section, filled below
                    yield path + (key,), sub["default"]
                yield from defaults(sub, path + (key,))

    checked, differ = 0, []
    for path, default in defaults(schema):
        node = base
        for key in path:
            node = node.get(key) if isinstance(node, dict) else None
        if node is None:
            continue
        checked += 1
        if node != default:
            differ.append((".".join(path), default, node))
    assert checked > 50          # the walk reaches the nested sections
    assert differ == [], f"schema default != config.yaml: {differ}"
