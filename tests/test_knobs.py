"""Knob ladders (run time against error): the accounting, the Pareto front, the recommendation, and
the analytical scene's ladder run through the real workflow (the tiny form of `make bench`)."""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rule_harness import dry_run, run_snakemake

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config
from workflow_scripts.sweep.cases import case_config, read_sweep_table
from workflow_scripts.sweep.knobs import (
    THRESHOLDS,
    case_wall_seconds,
    knob_label,
    pareto_front,
    read_benchmark_seconds,
    recommend,
    relative_l2,
    resample_inlet,
    stage_owners,
)

REPO = Path(__file__).resolve().parents[1]


def test_pareto_front_keeps_exactly_the_undominated_cases():
    seconds = np.array([1.0, 2.0, 3.0, 2.0, 5.0, 4.0])
    error = np.array([0.5, 0.1, 0.1, 0.3, 0.0, np.nan])
    # 0: fastest; 1: beats 2 (same error, faster) and 3; 4: the only zero error; 5: no error value
    assert pareto_front(seconds, error).tolist() == [True, True, False, False, True, False]


def test_recommend_takes_the_fastest_case_within_each_threshold():
    table = pd.DataFrame({"case": ["ref", "a", "b", "c"], "knob": ["reference", "x=1", "x=2", "y=1"],
                          "wall_s": [100.0, 10.0, 30.0, 5.0],
                          "error.p": [0.0, 0.04, 0.01, 0.2],
                          "error.q": [0.0, 0.001, 0.03, 0.0]})
    rec = recommend(table, ["p", "q"], reference="ref").set_index(["output", "threshold"])
    assert rec.loc[("p", 0.02), "case"] == "b" and rec.loc[("p", 0.05), "case"] == "a"
    assert rec.loc[("q", 0.02), "case"] == "c"
    # all outputs at once: the largest error of each case (a 0.04, b 0.03, c 0.2)
    assert rec.loc[("all", 0.02), "case"] == "ref" and rec.loc[("all", 0.05), "case"] == "a"
    assert rec.loc[("all", 0.05), "error"] == pytest.approx(0.04)


def test_inlet_resampling_reproduces_a_linear_field_and_the_l2_error_is_relative():
    # 3-D inlet nodes (x, y) on two tensor grids: piecewise-linear interpolation is exact for a
    # linear field, so the resampled field equals the field evaluated at the target nodes
    def grid(nx, ny):
        x, y = np.meshgrid(np.linspace(-0.03, 0.03, nx), np.linspace(-0.03, 0.03, ny))
        return np.column_stack([x.ravel(), y.ravel()])

    field = lambda n: 0.002 + 0.01 * n[:, 0] - 0.03 * n[:, 1]   # noqa: E731  m/s
    coarse, fine = grid(3, 5), grid(5, 7)
    np.testing.assert_allclose(resample_inlet(coarse, field(coarse), fine), field(fine), rtol=0, atol=1e-15)
    # plane strain: nodes on the line x = 0
    line_c = np.column_stack([np.zeros(11), np.linspace(-0.03, 0.03, 11)])
    line_f = np.column_stack([np.zeros(31), np.linspace(-0.03, 0.03, 31)])
    np.testing.assert_allclose(resample_inlet(line_c, field(line_c), line_f), field(line_f), atol=1e-15)
    ref = field(fine)
    assert relative_l2(1.1 * ref, ref) == pytest.approx(0.1, rel=1e-12)


def test_a_rung_that_reuses_the_dem_is_charged_the_dem_it_reads(tmp_path):
    base = load_config("ci")
    configs = {name: validate_config(case_config(base, name, over)) for name, over in
               [("a", {"fem": {"friction_roll": 0.3}}), ("b", {"fem": {"friction_roll": 0.5}})]}
    for cfg in configs.values():
        cfg["scene"] = "ladder"
    owners = stage_owners(configs)
    assert owners["b"]["dem"] == "a" and owners["b"]["bridge"] == "a" and owners["a"]["dem"] == "a"

    def bench(case, rule, seconds):
        path = tmp_path / "results" / "ladder" / case / "benchmarks" / f"{rule}.tsv"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"s\th:m:s\tmax_rss\n{seconds}\t0:00:00\t1.0\n")

    bench("a", "dem_run", 300.0)
    bench("a", "bridge_regrid", 2.0)
    bench("a", "fem_solve", 40.0)
    bench("b", "fem_solve", 50.0)
    total_a, _ = case_wall_seconds("a", configs, tmp_path)
    total_b, rules_b = case_wall_seconds("b", configs, tmp_path)
    assert total_a == pytest.approx(342.0) and total_b == pytest.approx(352.0)
    assert rules_b == {"fem_solve": 50.0, "dem_run": 300.0, "bridge_regrid": 2.0}


def test_knob_label_names_the_keys_that_differ_from_the_reference():
    ref = {"fem": {"mesh": {"inlet_ny": 31, "n_axial": 36}}, "seed": 5}
    assert knob_label(ref, ref) == "reference"
    assert knob_label({"fem": {"mesh": {"inlet_ny": 11, "n_axial": 36}}, "seed": 5}, ref) == "fem.mesh.inlet_ny=11"


@pytest.mark.tool
def test_a_reference_that_is_not_a_case_is_refused_before_any_job(tmp_path):
    proc = dry_run(tmp_path, [], scene=("analytical", "knobs-analytical"),
                   overrides={"sweep": {"reference": "finest"}})
    assert proc.returncode != 0
    assert "sweep.reference = 'finest': not a case of the sweep table" in proc.stderr


@pytest.fixture(scope="module")
def analytical_ladder(tmp_path_factory):
    work = tmp_path_factory.mktemp("knobs_analytical")
    run_snakemake(work, [], scene=("analytical", "knobs-analytical"), cores=2, timeout=600)
    return work, work / "results" / "knobs-analytical"


@pytest.mark.tool
def test_analytical_ladder_errors_and_times_are_those_of_its_cases(analytical_ladder):
    work, out = analytical_ladder
    table = pd.read_csv(out / "knobs" / "knob_table.csv")
    cfg = load_config("analytical", "knobs-analytical")
    cases = [name for name, _ in read_sweep_table(REPO / cfg["sweep"]["table"])]
    assert table["case"].tolist() == cases
    ref = table.set_index("case").loc["ref"]
    assert ref["time_ratio"] == 1.0 and ref["knob"] == "reference"
    assert ref[[c for c in table if c.startswith("error.")]].fillna(0.0).eq(0.0).all()
    p_ref = json.loads((out / "ref" / "johanson" / "summary.json").read_text())["peak_pressure_Pa"]
    for _, row in table.iterrows():
        summary = json.loads((out / row["case"] / "johanson" / "summary.json").read_text())
        # the error is the case's own summary against the reference's, read independently here
        assert row["error.peak_pressure"] == pytest.approx(abs(summary["peak_pressure_Pa"] - p_ref) / p_ref,
                                                           rel=1e-9, abs=1e-15)
        # no DEM or bridge in this scene: the wall time is the sum of the case's own benchmark files
        files = sorted((out / row["case"] / "benchmarks").glob("*.tsv"))
        assert files and row["wall_s"] == pytest.approx(sum(read_benchmark_seconds(f) for f in files), rel=1e-9)
        assert np.isfinite(row["wall_s"]) and row["wall_s"] > 0


@pytest.mark.tool
def test_analytical_ladder_recommends_the_fastest_case_within_each_threshold(analytical_ladder):
    _, out = analytical_ladder
    table = pd.read_csv(out / "knobs" / "knob_table.csv")
    rec = pd.read_csv(out / "knobs" / "recommended.csv")
    assert set(rec["threshold"]) == set(THRESHOLDS)
    outputs = set(rec["output"]) - {"all", "all_but_nip_angle"}
    assert {"peak_pressure", "roll_force", "nip_angle"} <= outputs
    # the combined errors: the largest over the outputs (without the nip angle for the second)
    np.testing.assert_array_equal(table["error.all"], table[[f"error.{o}" for o in outputs]].max(axis=1))
    np.testing.assert_array_equal(table["error.all_but_nip_angle"],
                                  table[[f"error.{o}" for o in outputs - {"nip_angle"}]].max(axis=1))
    for _, r in rec.iterrows():
        err = table[f"error.{r['output']}"]
        eligible = table[(err <= r["threshold"]) | (table["case"] == "ref")]
        assert r["case"] == eligible.loc[eligible["wall_s"].idxmin(), "case"]
        assert r["error"] <= r["threshold"]
    assert (out / "knobs" / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| all | 5% |" in (out / "knobs" / "recommended.md").read_text()
