"""Reproducible reruns, checked through Snakemake itself."""
import hashlib
import shutil

import pytest
from rule_harness import dry_run, place_dem_fixture, planned_jobs, run_rule, run_snakemake

pytestmark = pytest.mark.tool

# Files whose content legitimately differs between runs: wall-clock timings and the creation time.
VOLATILE = ("benchmarks/", "logs/", "provenance/versions.json")


def _digests(root):
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and not any(v in str(p.relative_to(root)) for v in VOLATILE)}


def test_analytical_scene_reruns_bit_for_bit_and_idles_when_unchanged(tmp_path):
    run_snakemake(tmp_path, scene="analytical", cores=2)
    results = tmp_path / "results" / "analytical"
    first = _digests(results)
    assert any(k.endswith(".png") for k in first) and any(k.endswith(".csv") for k in first)
    # same config: nothing to do
    idle = dry_run(tmp_path, scene="analytical")
    assert "Nothing to be done" in idle.stdout + idle.stderr, idle.stdout[-2000:]
    # delete the results folder and rerun: every output identical to the byte
    shutil.rmtree(results)
    run_snakemake(tmp_path, scene="analytical", cores=2)
    assert _digests(results) == first


def test_changed_downstream_parameter_reruns_only_downstream(tmp_path):
    run_snakemake(tmp_path, scene="analytical", cores=2)
    plan = dry_run(tmp_path, scene="analytical", overrides={"johanson": {"profile_points": 150}})
    jobs = set(planned_jobs(plan.stdout))
    # the model and its plots rerun, and the provenance record of the changed config; nothing else
    assert jobs == {"johanson_model", "johanson_plots", "provenance_record", "all"}, jobs


DEM_CHAIN = {"geometry_dem", "dem_run", "bridge_steady_state", "bridge_coarse_grain", "bridge_phase_average",
             "bridge_profile", "bridge_regrid"}


def test_changed_fem_gap_or_friction_reruns_the_fem_and_never_the_dem(tmp_path):
    # the ci DEM chain up to the FEM inlet, with the committed real DEM output standing in for the
    # LIGGGHTS run (copied after the DEM machine was built, so it is up to date for Snakemake)
    place_dem_fixture(tmp_path, "ci")
    target = ["results/ci/fem/mass_balance.json", "results/ci/bridge/fig9_mean_velocity_z.png"]
    run_rule(target, tmp_path, scene="ci", allowed_rules=sorted(DEM_CHAIN - {"dem_run", "geometry_dem"})
             + ["feed_inlet", "fem_mass_balance", "geometry_fem"])
    assert planned_jobs(dry_run(tmp_path, target, scene="ci").stdout) == {}
    for change in ({"geometry": {"rolls": {"gap": 0.008}}}, {"fem": {"friction_roll": 0.3}}):
        jobs = set(planned_jobs(dry_run(tmp_path, scene="ci", overrides=change).stdout))
        assert "fem_solve" in jobs and "ribbon_assemble" in jobs, (change, jobs)
        assert not jobs & DEM_CHAIN, (change, jobs)
