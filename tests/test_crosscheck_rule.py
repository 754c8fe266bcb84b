"""The johanson_crosscheck rule through the real workflow, on a small real FEM run.

The uniform-feed scene on the CI mesh (11 inlet nodes, 16 roll-arc segments, as
tests/test_fem2d_*.py): fem.time.mode steady, so fem_solve is one spin-up (~20 s). The rule then
compares the FEM with Johanson's rolling theory; the table must state physical facts: nip angles
between the gap and a quarter turn, both gap densities equal to what each side computed (the FEM's
from its summary, Johanson's from the feed mass balance), and both close to the same mass balance.
"""
import json
import math
import shutil

import pandas as pd
import pytest
from rule_harness import run_rule

pytestmark = [pytest.mark.tool,
              pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")]

SCENE = "uniform-feed"
CI_MESH = {"fem": {"mesh": {"inlet_ny": 11, "n_axial": 16}, "output": {"vtk_every": 0}}}


@pytest.fixture(scope="module")
def crosscheck(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("crosscheck")
    res = tmp / "results" / SCENE
    run_rule([f"results/{SCENE}/crosscheck/fem_vs_johanson.csv"], tmp, scene=SCENE, overrides=CI_MESH)
    table = pd.read_csv(res / "crosscheck" / "fem_vs_johanson.csv").set_index("quantity")
    return (res, table, json.loads((res / "fem" / "summary.json").read_text()),
            json.loads((res / "johanson" / "summary.json").read_text()))


def test_the_rule_writes_table_report_and_figure(crosscheck):
    res, table, _, _ = crosscheck
    out = res / "crosscheck"
    assert (out / "fem_vs_johanson.png").stat().st_size > 0
    md = (out / "fem_vs_johanson.md").read_text()
    assert f"scene `{SCENE}`" in md and "| nip_angle | deg |" in md
    assert {"nip_angle", "peak_pressure", "gap_relative_density", "roll_force_per_width",
            "roll_torque_per_width", "profile_rms_error"} <= set(table.index)


def test_nip_angles_lie_between_the_gap_and_a_quarter_turn(crosscheck):
    _, table, fem, _ = crosscheck
    nip = table.loc["nip_angle"]
    for column in ("fem", "johanson", "johanson_at_fem_density"):
        assert 0 < nip[column] < 90, (column, nip[column])
    # one definition: the cross-check applies the summary's end_of_gross_slip to the mean roll
    # profile, the profile the FEM summarised itself (one snapshot in steady mode), resampled onto
    # the cross-check's angle grid (pressure and shear interpolated apart, so the crossing of their
    # ratio moves within a roll segment)
    assert nip["fem"] == pytest.approx(fem["nip_angle_deg"], abs=1.0)


def test_gap_densities_are_each_sides_own_and_satisfy_the_mass_balance(crosscheck):
    _, table, fem, jo = crosscheck
    rho = table.loc["gap_relative_density"]
    csv = 1e-9          # the table is written with 10 significant digits (common/atomic.write_csv_atomic)
    assert rho["fem"] == pytest.approx(fem["gap_density"], rel=csv)          # copied, not recomputed
    assert rho["johanson"] == pytest.approx(jo["gap_relative_density"], rel=csv)
    assert rho["johanson_at_fem_density"] == pytest.approx(fem["gap_density"], rel=csv)
    # mass conservation: the FEM's steady gap density is the feed's a-priori mass balance
    # (rho_in U H / (omega R g) = 0.573), which is also Johanson's feed (tests/test_fem2d_steady.py: 2 %)
    assert rho["fem"] == pytest.approx(fem["gap_density_mass_balance"], rel=0.02)
    assert rho["johanson"] == pytest.approx(fem["gap_density_mass_balance"], rel=0.02)


def test_pressures_and_forces_are_compressive_and_finite(crosscheck):
    _, table, _, _ = crosscheck
    for quantity in ("peak_pressure", "roll_force_per_width"):
        for column in ("fem", "johanson", "johanson_at_fem_density"):
            value = table.loc[quantity, column]
            assert math.isfinite(value) and value > 0, (quantity, column, value)
    assert 0 <= table.loc["profile_rms_error", "johanson"] < math.inf
