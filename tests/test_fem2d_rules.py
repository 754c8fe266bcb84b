"""The FEM rules through the real Snakemake workflow (tests/rule_harness.py)."""
import json
import shutil

import pytest
from rule_harness import RuleFailed, dry_run, run_rule

pytestmark = [pytest.mark.tool,
              pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")]

OVERRIDES = {"fem": {"dimension": 2, "mesh": {"inlet_ny": 11, "n_axial": 16}}}


def test_mass_balance_rule_accepts_a_feasible_feed(tmp_path):
    ov = {**OVERRIDES, "feed": {"source": "uniform", "uniform_velocity": 2e-3}}
    run_rule(["results/uniform-feed/fem/mass_balance.json"], tmp_path, scene="uniform-feed", overrides=ov)
    out = json.loads((tmp_path / "results/uniform-feed/fem/mass_balance.json").read_text())
    # 0.3 * 2e-3 m/s * 0.06 m / (0.01 pi m/s * 0.002 m), docs/method.md §6
    assert out["gap_density_required"] == pytest.approx(0.5729577951, rel=1e-9)


def test_mass_balance_rule_refuses_before_any_solve(tmp_path):
    ov = {**OVERRIDES, "feed": {"source": "uniform", "uniform_velocity": 1e-2}}
    with pytest.raises(RuleFailed) as err:
        run_rule(["results/uniform-feed/fem/summary.json"], tmp_path, scene="uniform-feed", overrides=ov)
    assert "feed rejected" in str(err.value) and "2.865" in str(err.value)
    assert not (tmp_path / "results/uniform-feed/fem/run").exists()   # FreeFEM never started


def test_fem_solve_needs_the_mass_balance(tmp_path):
    proc = dry_run(tmp_path, ["results/uniform-feed/fem/summary.json"], scene="uniform-feed",
                   overrides={**OVERRIDES, "feed": {"source": "uniform", "uniform_velocity": 2e-3}})
    plan = proc.stdout + proc.stderr
    assert "fem_mass_balance" in plan and "fem_solve" in plan and "feed_inlet" in plan
