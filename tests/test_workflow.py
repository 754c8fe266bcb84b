"""The workflow backbone through Snakemake itself: refusal before any job, DAG per scene, rules."""
import json

import numpy as np
import pytest
import yaml
from rule_harness import REPO, dry_run, planned_jobs, run_rule, run_snakemake

from workflow_scripts.feed.inlet_field import read_inlet_velocity

pytestmark = pytest.mark.tool


def test_bad_config_stops_before_any_job(tmp_path):
    proc = run_snakemake(tmp_path, scene="uniform-feed",
                         overrides={"operation": {"roll_rpm": 0}, "dem": {"timestep": 1.0e-3}},
                         check=False)
    assert proc.returncode != 0
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("config error:")]
    assert any(ln.startswith("config error: operation.roll_rpm = 0") for ln in errors), proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "results").exists()          # nothing ran


BRIDGE = {"bridge_steady_state", "bridge_coarse_grain", "bridge_profile", "bridge_phase_average", "bridge_regrid"}
FEM_CHAIN = {"geometry_fem", "feed_inlet", "fem_mass_balance", "fem_solve", "fem_plots", "ribbon_assemble"}
# scene -> (rules the default target must plan, rules it must not plan); docs/method.md §8: the
# feed source decides whether the DEM chain runs, compaction.model whether the FEM runs
# the materials stage verifies the material; no scene's results read it, so none plans it by default
MATERIALS = {"materials_die_freefem", "materials_report"}
PLANS = {
    "ci": ({"provenance_record", "geometry_dem", "dem_run"} | BRIDGE | FEM_CHAIN, {"johanson_crosscheck"} | MATERIALS),
    "demo": ({"provenance_record", "geometry_dem", "dem_run"} | BRIDGE | FEM_CHAIN, {"johanson_crosscheck"} | MATERIALS),
    "uniform-feed": ({"provenance_record", "johanson_model", "johanson_crosscheck"} | FEM_CHAIN,
                     {"dem_run", "geometry_dem"} | BRIDGE | MATERIALS),
    "analytical": ({"provenance_record", "johanson_model", "johanson_plots"},
                   {"dem_run", "geometry_dem", "geometry_fem", "feed_inlet", "fem_mass_balance", "fem_solve",
                    "fem_plots", "ribbon_assemble", "materials_die_freefem"} | BRIDGE),
}


@pytest.mark.parametrize("scene", sorted(PLANS))
def test_dry_run_plans_the_scene(tmp_path, scene):
    # the scene files are committed: a missing one is a failure, not a skip
    assert (REPO / "config" / "scenes" / f"{scene}.yaml").is_file(), f"scene {scene} missing"
    proc = dry_run(tmp_path, scene=scene)
    assert proc.returncode == 0, proc.stderr[-3000:]
    jobs = planned_jobs(proc.stdout + proc.stderr)
    assert jobs, f"no job plan printed:\n{proc.stdout[-2000:]}"
    must, must_not = PLANS[scene]
    assert must <= set(jobs), f"{scene}: not planned: {sorted(must - set(jobs))}"
    assert not must_not & set(jobs), f"{scene}: planned but must not be: {sorted(must_not & set(jobs))}"
    # one scene is one run: every rule once (the default target 'all' included)
    assert all(n == 1 for n in jobs.values()), jobs
    assert not (tmp_path / "results").exists()                     # a dry run writes nothing


def test_the_materials_stage_runs_when_asked(tmp_path):
    proc = dry_run(tmp_path, ["materials"], scene="demo")
    assert proc.returncode == 0, proc.stderr[-3000:]
    jobs = planned_jobs(proc.stdout + proc.stderr)
    assert MATERIALS <= set(jobs) and not {"dem_run", "fem_solve"} & set(jobs), jobs


def test_uniform_feed_rule_writes_the_inlet_contract(tmp_path):
    run_rule(["results/uniform-feed/inlet/inlet_velocity.txt", "results/uniform-feed/provenance/versions.json"],
             tmp_path, scene="uniform-feed", overrides={"feed": {"uniform_velocity": 0.0021}})
    nodes, times, vz, period = read_inlet_velocity(tmp_path / "results/uniform-feed/inlet/inlet_velocity.txt")
    assert period == pytest.approx(1.25)                       # 60 / 48 rpm
    np.testing.assert_allclose(vz, 0.0021)
    cfg = yaml.safe_load((tmp_path / "results/uniform-feed/provenance/config.yaml").read_text())
    assert cfg["feed"]["uniform_velocity"] == 0.0021           # the resolved config, overrides included
    versions = json.loads((tmp_path / "results/uniform-feed/provenance/versions.json").read_text())
    assert versions["seed"] == cfg["seed"] and versions["liggghts"].startswith("LIGGGHTS-PUBLIC 3.8")
    # Rerunning the same config has nothing to do.
    again = dry_run(tmp_path, ["results/uniform-feed/inlet/inlet_velocity.txt"], scene="uniform-feed",
                    overrides={"feed": {"uniform_velocity": 0.0021}})
    assert "Nothing to be done" in again.stdout + again.stderr


def test_snakemake_lint_is_clean(tmp_path):
    proc = run_snakemake(tmp_path, scene="ci", extra=["--lint"], check=False)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]


def test_report_collects_the_figures_with_captions_rendered_from_the_config(tmp_path):
    # the analytical scene runs in seconds and draws the rolling-theory figures; the HTML report
    # must embed each of them with its caption, whose Jinja fields are filled from the config
    run_snakemake(tmp_path, [], scene="analytical", cores=1)
    report = tmp_path / "report.html"
    run_snakemake(tmp_path, [], scene="analytical", extra=["--report", str(report)])
    html = report.read_text(errors="replace")
    for figure in ("pressure_profile.png", "nip_angle.png", "ribbon_density.png"):
        assert figure in html
    assert "Johanson (1965) roll pressure versus roll angle" in html
    # docutils problems show in the report as red system messages (tests/test_report.py renders the
    # captions of every scene, including the FEM ones this scene has no outputs for)
    for marker in ("System Message", "ERROR/3", "WARNING/2", "SEVERE/4"):
        assert marker not in html, marker
