"""The `ci` chain end to end with the real LIGGGHTS and FreeFEM, as a two-case screw-speed sweep.

One Snakemake invocation of ``config/scenes/ci.yaml`` + ``ci-screw-sweep.yaml`` (cases 40 and 48
rpm, config/sweeps/ci-screw-speed.tsv): per case the DEM feeder -> steady state -> coarse graining
-> phase average -> Keys regrid -> FEM inlet -> a-priori mass balance -> plane-strain FEM -> ribbon,
then the sweep summary. Asserts the conservation facts every case must keep, the issue's
monotonicity (more feed at a fixed gap -> denser ribbon), the sharing of the geometry between cases
and that a rerun has nothing to do. The two DEMs run side by side on the CI's 2 cores.
"""
import json
import math
import re

import pandas as pd
import pytest
from rule_harness import dry_run, planned_jobs, run_snakemake

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config
from workflow_scripts.feed.inlet_field import inlet_flow_rate, read_inlet_velocity

pytestmark = pytest.mark.tool

SCENES = ("ci", "ci-screw-sweep")
CASES = {"screw40": 40, "screw48": 48}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    work = tmp_path_factory.mktemp("ci_sweep")
    run_snakemake(work, [], scene=SCENES, cores=2, timeout=2400)
    return work, work / "results" / "ci-screw-sweep"


def _case_cfg(rpm):
    return validate_config(load_config("ci", "ci-screw-sweep", {"operation": {"screw_rpm": rpm}}))


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_case_keeps_mass_balance_from_dem_inlet_to_the_gap(sweep, case):
    _, res = sweep
    cfg = _case_cfg(CASES[case])
    out = res / case
    nodes, times, vz, period = read_inlet_velocity(out / "inlet" / "inlet_velocity.txt")
    assert period == pytest.approx(60.0 / CASES[case])
    # a-priori balance (docs/method.md §6) from the period-mean flow of the DEM-derived inlet file
    balance = json.loads((out / "fem" / "mass_balance.json").read_text())
    q = inlet_flow_rate(nodes, vz, cfg).mean()
    v_exit = 2 * math.pi * cfg["operation"]["roll_rpm"] / 60 * cfg["geometry"]["rolls"]["diameter"] / 2
    expected = cfg["fem"]["inlet_relative_density"] * q / (v_exit * cfg["geometry"]["rolls"]["gap"])
    assert balance["gap_density_required"] == pytest.approx(expected, rel=1e-6)
    assert cfg["fem"]["inlet_relative_density"] < balance["gap_density_required"] < 1.0
    # the FEM: mass in = out within 1 % and the gap density within 2 % of the balance
    fem = json.loads((out / "fem" / "summary.json").read_text())
    assert fem["spinup_converged"]
    assert fem["mass_relative_difference"] < 0.01
    assert fem["gap_density"] == pytest.approx(balance["gap_density_required"], rel=0.02)
    ribbon = json.loads((out / "ribbon" / "ribbon_summary.json").read_text())
    assert ribbon["rho"]["mean"] == pytest.approx(fem["gap_density"], rel=1e-6)


def test_more_feed_gives_a_denser_ribbon_and_one_summary_table(sweep):
    _, res = sweep
    table = pd.read_csv(res / "sweep_summary.csv").set_index("case")
    assert set(table.index) == set(CASES)
    # the screw delivers more at 48 rpm than at 40 (DEM throughput), and at a fixed gap and roll
    # speed the mass balance puts that into the ribbon density: strictly monotone
    rho = table["result.rho.mean"]
    assert rho["screw48"] > rho["screw40"]
    inflow = {c: json.loads((res / c / "fem" / "mass_balance.json").read_text())["inflow_rate_mean"]
              for c in CASES}
    assert inflow["screw48"] > inflow["screw40"]
    # the DEM machine (same for both speeds) was built once, in a shared folder named by its config hash
    shared = [p.name for p in (res / "shared").iterdir()]
    assert sum(name.startswith("dem_geometry-") for name in shared) == 1
    assert sum(re.fullmatch(r"dem-[0-9a-f]{10}", name) is not None for name in shared) == 2   # (+ *_work)


def test_rerunning_the_sweep_has_nothing_to_do(sweep):
    work, _ = sweep
    assert planned_jobs(dry_run(work, [], scene=SCENES).stdout) == {}


def test_no_nan_or_inf_passes_any_stage_boundary(sweep):
    # every table, JSON, NPZ and VTU file the whole chain wrote (DEM, bridge, feed, FEM, ribbon,
    # sweep; both cases), except the documented undefined values (tests/output_scan.py): CG nodes
    # without particles, flagged by their mask, and the mean speed of an empty DEM slab
    from output_scan import non_finite

    _, res = sweep
    scanned = [p for p in res.rglob("*") if p.suffix in (".csv", ".parquet", ".json", ".npz", ".vtu")]
    assert len(scanned) > 50
    # stage folders, in a sweep also shared ones named <stage>-<config hash>
    stages = {part.split("-")[0] for p in scanned for part in p.relative_to(res).parts[:-1]}
    assert stages >= {"dem", "bridge", "inlet", "fem", "ribbon"}, stages
    assert non_finite(res) == []
