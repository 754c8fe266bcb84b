"""Batch sweeps: table parsing, stage sharing by config hash, and the DAG Snakemake plans."""
import pytest
from rule_harness import dry_run, planned_jobs

from workflow_scripts.common.config import load_config
from workflow_scripts.sweep.cases import (
    case_config,
    read_sweep_table,
    stage_dirs,
    stage_key,
)


def test_table_cells_keep_their_types_and_nest(tmp_path):
    t = tmp_path / "s.tsv"
    t.write_text("case\toperation.screw_rpm\tfem.friction_roll\tdem.knobs.prefill\n"
                 "a\t48\t0.4\ttrue\nb\t60\t\tfalse\n")
    cases = read_sweep_table(t)
    assert cases[0] == ("a", {"operation": {"screw_rpm": 48}, "fem": {"friction_roll": 0.4},
                              "dem": {"knobs": {"prefill": True}}})
    assert cases[1][1] == {"operation": {"screw_rpm": 60}, "dem": {"knobs": {"prefill": False}}}


@pytest.mark.parametrize("text,message", [
    ("name\tx.y\na\t1\n", "'case' column"),
    ("case\tx.y\na\t1\na\t2\n", "repeat"),
    ("case\tscene\na\tfoo\n", "cannot be swept"),
    ("case\tx.y\nb/c\t1\n", "must match"),
])
def test_bad_tables_are_refused(tmp_path, text, message):
    t = tmp_path / "s.tsv"
    t.write_text(text)
    with pytest.raises(ValueError, match=message):
        read_sweep_table(t)


def test_fem_only_change_shares_the_dem_and_a_screw_change_does_not():
    base = load_config("ci")
    a = case_config(base, "a", {"fem": {"friction_roll": 0.3}})
    b = case_config(base, "b", {"fem": {"friction_roll": 0.5}})
    c = case_config(base, "c", {"operation": {"screw_rpm": 60}})
    assert stage_dirs(a)["dem"] == stage_dirs(b)["dem"] and stage_dirs(a)["bridge"] == stage_dirs(b)["bridge"]
    assert stage_key(a, "dem") != stage_key(c, "dem")
    assert stage_key(a, "dem_geometry") == stage_key(c, "dem_geometry")  # the machine is the same
    # a FEM-gap change is a FEM-only change: same DEM machine, same DEM, same bridge
    e = case_config(base, "e", {"geometry": {"rolls": {"gap": 0.008}}})
    assert stage_dirs(a)["dem"] == stage_dirs(e)["dem"] and stage_dirs(a)["bridge"] == stage_dirs(e)["bridge"]
    f = case_config(base, "f", {"dem": {"gap": 0.010}})
    assert stage_key(a, "dem_geometry") != stage_key(f, "dem_geometry") and stage_key(a, "dem") != stage_key(f, "dem")
    # a CG change keeps the DEM but not the bridge
    d = case_config(base, "d", {"coarse_graining": {"nx": 31}})
    assert stage_key(a, "dem") == stage_key(d, "dem") and stage_key(a, "bridge") != stage_key(d, "bridge")
    assert stage_dirs(base)["dem"] == "results/ci/dem"                  # outside sweeps: plain folders


@pytest.mark.tool
@pytest.mark.parametrize("column,values,n_dem", [("fem.friction_roll", (0.35, 0.45), 1),
                                                  ("geometry.rolls.gap", (0.006, 0.008), 1),
                                                  ("operation.screw_rpm", (40, 56), 2)])
def test_sweep_plans_shared_stages_once(tmp_path, column, values, n_dem):
    table = tmp_path / "sweep.tsv"
    table.write_text(f"case\t{column}\n" + "".join(f"c{i}\t{v}\n" for i, v in enumerate(values)))
    # no target named: the sweep's default target plans every case through to the summary
    proc = dry_run(tmp_path, [], scene="ci", overrides={"scene": "ci-sweep", "sweep": {"table": str(table)}})
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    jobs = planned_jobs(proc.stdout)
    assert sum(n for job, n in jobs.items() if job.endswith("_dem_run")) == n_dem, jobs
    assert sum(n for job, n in jobs.items() if job.endswith("_feed_inlet")) == 2, jobs
    assert sum(n for job, n in jobs.items() if job.endswith("_geometry_dem")) == 1, jobs   # same machine
    assert jobs.get("sweep_summary") == 1 and jobs.get("sweep_all") == 1, jobs


@pytest.mark.tool
def test_a_bad_case_is_refused_before_any_job_naming_the_case(tmp_path):
    table = tmp_path / "sweep.tsv"
    table.write_text("case\toperation.screw_rpm\nok\t48\nbroken\t-1\n")
    proc = dry_run(tmp_path, [], scene="ci", overrides={"scene": "ci-sweep", "sweep": {"table": str(table)}})
    assert proc.returncode != 0
    assert "sweep case 'broken': config error: operation.screw_rpm = -1" in proc.stderr
