"""Bad-input campaign: malformed inputs are refused in one line naming the key or the file.

Through the real entry points:

* configuration problems: ``snakemake -n`` (tests/rule_harness.py) with an overlay written as YAML
  text (``.nan``, ``.inf`` spelled as a user would). Validation runs while the workflow is parsed,
  before any job: the run must fail, a ``config error:`` line must name the key (or the file, for
  fem.material and feed.file), stderr holds no Python traceback and nothing exists under results/;
* files a stage reads (LIGGGHTS dumps, run.json, throughput.csv): the stage functions, which must
  raise a ValueError naming the file (and line) in one line, never an IndexError deep inside;
* what only a real run meets (a missing FreeFem++ or LIGGGHTS, an unwritable results folder, a
  corrupted dump under a bridge rule): ``snakemake`` itself, refused before any job by the
  preflight (workflow_scripts/common/preflight.py), or by the failing job in one line.
"""
import json
import math
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml
from rule_harness import REPO, dry_run, run_snakemake

from workflow_scripts.common.config import load_config
from workflow_scripts.dem.dump import CONTRACT_COLUMNS, DumpFormatError, iter_snapshots, read_dump
from workflow_scripts.feed.inlet_field import fem_inlet_nodes, uniform_feed, write_inlet_velocity

FIXTURE = REPO / "tests" / "fixtures" / "dem_ci"
MATERIAL = REPO / "config" / "materials" / "mcc_ph101.yaml"

# (id, scene, overlay YAML text, text the refusal must contain: the key, or the file)
CONFIG_CASES = [
    # wrong types
    ("type-timestep-text", "ci", "dem:\n  timestep: fast\n", "dem.timestep"),
    ("type-rpm-list", "ci", "operation:\n  screw_rpm: [48]\n", "operation.screw_rpm"),
    ("type-seed-float", "ci", "seed: 15485863.5\n", "seed"),
    ("type-dimension-text", "uniform-feed", "fem:\n  dimension: '2'\n", "fem.dimension"),
    ("type-prefill-text", "ci", "dem:\n  knobs:\n    prefill: maybe\n", "dem.knobs.prefill"),
    ("type-nx-float", "ci", "coarse_graining:\n  nx: 39.5\n", "coarse_graining.nx"),
    ("type-bool-as-number", "uniform-feed", "feed:\n  uniform_velocity: true\n", "feed.uniform_velocity"),
    ("type-material-number", "uniform-feed", "fem:\n  material: 3\n", "fem.material"),
    ("type-1e10-as-text", "ci", "dem:\n  particle:\n    youngs_modulus: 1.0e10\n", "dem.particle.youngs_modulus"),
    # NaN and inf (YAML .nan / .inf)
    ("nan-timestep", "ci", "dem:\n  timestep: .nan\n", "dem.timestep"),
    ("nan-screw-rpm", "ci", "operation:\n  screw_rpm: .nan\n", "operation.screw_rpm"),
    ("nan-roll-gap", "uniform-feed", "geometry:\n  rolls:\n    gap: .nan\n", "geometry.rolls.gap"),
    ("nan-uniform-velocity", "uniform-feed", "feed:\n  uniform_velocity: .NaN\n", "feed.uniform_velocity"),
    ("nan-station", "ci", "geometry:\n  stations:\n    z2: .nan\n", "geometry.stations.z2"),
    ("nan-fem-step", "uniform-feed", "fem:\n  time:\n    step: .nan\n", "fem.time.step"),
    ("nan-steady-tolerance", "ci", "steady_state:\n  tolerance: .nan\n", "steady_state.tolerance"),
    ("nan-friction", "uniform-feed", "fem:\n  friction_roll: .nan\n", "fem.friction_roll"),
    ("nan-in-list", "uniform-feed", "materials:\n  plot_densities: [0.4, .nan]\n", "materials.plot_densities[1]"),
    ("inf-roll-rpm", "uniform-feed", "operation:\n  roll_rpm: .inf\n", "operation.roll_rpm"),
    ("inf-output-interval", "ci", "dem:\n  output_interval: .inf\n", "dem.output_interval"),
    ("inf-center-z", "ci", "geometry:\n  rolls:\n    center_z: -.inf\n", "geometry.rolls.center_z"),
    ("inf-cg-width", "ci", "coarse_graining:\n  width_over_radius: .inf\n", "coarse_graining.width_over_radius"),
    ("inf-density", "ci", "dem:\n  particle:\n    density: .Inf\n", "dem.particle.density"),
    ("inf-edge-offset", "uniform-feed", "ribbon:\n  edge_offset: .inf\n", "ribbon.edge_offset"),
    # missing and unknown keys
    ("missing-screw-rpm", "ci", "operation:\n  screw_rpm: null\n", "operation.screw_rpm"),
    ("missing-rolls", "uniform-feed", "geometry:\n  rolls: null\n", "geometry.rolls"),
    ("missing-feed-file", "uniform-feed", "feed:\n  source: file\n", "feed.file"),
    ("missing-material-file", "uniform-feed", "fem:\n  material: config/materials/nowhere.yaml\n",
     "config/materials/nowhere.yaml"),
    ("unknown-top-key", "ci", "sead: 15485863\n", "sead"),
    ("unknown-nested-key", "uniform-feed", "fem:\n  mesh:\n    inlet_nz: 11\n", "inlet_nz"),
    ("unknown-feed-source", "ci", "feed:\n  source: hopper\n", "feed.source"),
    ("unknown-compaction-model", "ci", "compaction:\n  model: roller\n", "compaction.model"),
    # zero and negative sizes
    ("zero-chamber", "ci", "geometry:\n  chamber:\n    side: 0\n", "geometry.chamber.side"),
    ("negative-pitch", "ci", "geometry:\n  screw:\n    pitch: -0.0195\n", "geometry.screw.pitch"),
    ("negative-radius", "ci", "dem:\n  particle:\n    radius: -0.0009\n", "dem.particle.radius"),
    ("zero-cg-nodes", "ci", "coarse_graining:\n  nx: 0\n", "coarse_graining.nx"),
    ("zero-inlet-nodes", "uniform-feed", "fem:\n  mesh:\n    inlet_ny: 0\n", "fem.mesh.inlet_ny"),
    ("negative-roll-diameter", "uniform-feed", "geometry:\n  rolls:\n    diameter: -0.1\n", "geometry.rolls.diameter"),
    ("zero-timestep", "ci", "dem:\n  timestep: 0\n", "dem.timestep"),
    # inconsistent geometry
    ("shaft-wider-than-flight", "ci", "geometry:\n  screw:\n    shaft_diameter: 0.04\n", "geometry.screw.shaft_diameter"),
    ("rolls-wider-than-chamber", "uniform-feed", "geometry:\n  rolls:\n    width: 0.07\n", "geometry.rolls.width"),
    ("roll-centre-off-z4", "uniform-feed", "geometry:\n  rolls:\n    center_z: 0.2\n", "geometry.rolls.center_z"),
    ("stations-not-increasing", "ci", "geometry:\n  stations:\n    z1: 0.3\n", "geometry.stations"),
    ("hopper-wider-than-casing", "ci", "geometry:\n  hopper:\n    half_width: 0.03\n", "geometry.hopper.half_width"),
    ("gap-larger-than-roll", "uniform-feed", "geometry:\n  rolls:\n    gap: 0.2\n", "geometry.rolls.gap"),
    ("rolls-miss-the-walls", "uniform-feed", "geometry:\n  rolls:\n    diameter: 0.2\n", "geometry.rolls.gap"),
    # Eq. 10 (Mazor): max(dx, dy) < D < w/2 - l/2 - r_max
    ("eq10-width-below-spacing", "ci", "coarse_graining:\n  width_over_radius: 0.5\n",
     "coarse_graining.width_over_radius"),
    ("eq10-coarse-grid", "ci", "coarse_graining:\n  nx: 4\n  ny: 4\n", "coarse_graining.width_over_radius"),
    ("eq10-square-hits-walls", "ci", "coarse_graining:\n  grid: eq10\n  wall_correction: none\n  side: 0.058\n",
     "coarse_graining.side"),
    # scene names that cannot name a results folder
    ("scene-name-path", "ci", "scene: ../elsewhere\n", "scene"),
    ("scene-name-empty", "ci", "scene: ''\n", "scene"),
    # other cross-field rules
    ("seed-not-prime", "ci", "seed: 15485864\n", "seed"),
    ("plot-density-outside-material", "uniform-feed", "materials:\n  plot_densities: [0.1]\n",
     "materials.plot_densities"),
    ("die-check-reversed", "uniform-feed", "materials:\n  die_check:\n    rho_start: 0.8\n    rho_end: 0.5\n",
     "materials.die_check.rho_start"),
]


# ----------------------------------------------------------------------------------- material files
def _material_variant(change):
    data = yaml.safe_load(MATERIAL.read_text())
    change(data)
    return yaml.safe_dump(data)


def _set(dotted, value):
    def change(data):
        node = data
        keys = dotted.split(".")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return change


MATERIAL_FILES = {
    "non-monotone-hydrostatic-yield": lambda: _material_variant(_set("functions.hydrostatic_yield.coefficients",
                                                                     [20.0, -5.0])),
    "density-range-above-one": lambda: _material_variant(_set("relative_density_range", [0.3, 1.2])),
    "density-range-reversed": lambda: _material_variant(_set("relative_density_range", [0.9, 0.3])),
    "poisson-out-of-range": lambda: _material_variant(
        lambda d: d["functions"]["poisson_ratio"].update(form="poly", coefficients=[0.6])),
    "coefficients-as-text": lambda: _material_variant(_set("functions.cohesion.coefficients", ["a", "b"])),
    "coefficients-missing": lambda: _material_variant(lambda d: d["functions"]["cohesion"].pop("coefficients")),
    "functions-as-list": lambda: _material_variant(_set("functions", ["cohesion"])),
    "unknown-form": lambda: _material_variant(_set("functions.cohesion.form", "spline")),
    "alpha-as-text": lambda: _material_variant(_set("alpha", "small")),
    "nan-coefficient": lambda: _material_variant(_set("functions.youngs_modulus.coefficients", [math.nan])),
    "empty": lambda: "",
    "yaml-syntax-error": lambda: "functions: {cohesion: [1, 2\n",
    "binary-garbage": lambda: "\x00\x01\x02garbage",
}


# --------------------------------------------------------------------------------- inlet files
def _inlet_text(cfg, velocity=2e-3, n_nodes=None):
    """A valid uniform-feed inlet file for ``cfg``'s inlet nodes (or n_nodes of them)."""
    import tempfile
    nodes = fem_inlet_nodes(cfg)
    if n_nodes is not None:
        nodes = nodes[:n_nodes]
    times, vz = uniform_feed(nodes, velocity)
    with tempfile.TemporaryDirectory() as d:
        path = write_inlet_velocity(Path(d) / "inlet.txt", nodes, times, vz, 1.25)
        return path.read_text()


def _inlet_variants():
    cfg = load_config("uniform-feed")
    good = _inlet_text(cfg)
    lines = good.splitlines()
    n = len(fem_inlet_nodes(cfg))
    nan = lines[:]
    nan[-1] = "nan"
    return {
        "truncated": "\n".join(lines[:-3]) + "\n",
        "nan-velocity": "\n".join(nan) + "\n",
        "other-mesh": _inlet_text(cfg, n_nodes=n - 2),
        "header-text": "phases nodes period\n" + "\n".join(lines[1:]) + "\n",
        "period-zero": f"1 {n} 0\n" + "\n".join(lines[1:]) + "\n",
        "binary": "\x00\xff\x00\xfe",
        "empty": "",
    }


INLET_FILES = list(_inlet_variants())


def _write_case_files(root: Path):
    """Every config case as (id, scene, overlay path, expected text), files written under root."""
    cases = []
    for cid, scene, text, key in CONFIG_CASES:
        path = root / f"{cid}.yaml"
        path.write_text(text)
        cases.append((cid, scene, path, key))
    for cid, make in MATERIAL_FILES.items():
        mat = root / f"material-{cid}.yaml"
        mat.write_text(make())
        path = root / f"material-{cid}.overlay.yaml"
        path.write_text(yaml.safe_dump({"fem": {"material": str(mat)}}))
        cases.append((f"material-{cid}", "uniform-feed", path, str(mat)))
    for cid, text in _inlet_variants().items():
        inlet = root / f"inlet-{cid}.txt"
        inlet.write_text(text, errors="surrogateescape")
        path = root / f"inlet-{cid}.overlay.yaml"
        path.write_text(yaml.safe_dump({"feed": {"source": "file", "file": str(inlet)}}))
        cases.append((f"inlet-{cid}", "uniform-feed", path, str(inlet)))
    return cases


ALL_CONFIG_IDS = ([c[0] for c in CONFIG_CASES] + [f"material-{c}" for c in MATERIAL_FILES]
                  + [f"inlet-{c}" for c in INLET_FILES])
# Every case goes through validate_config, the function the Snakefile calls while it is parsed
# (rules/common.smk): it must raise ConfigError, the one exception the Snakefile turns into
# "config error:" lines and exit 1 (anything else would end in a traceback). These, one or two
# per kind of problem, also go through snakemake -n itself (a Snakemake start-up costs ~3 s of
# CPU, too much for all ~75 cases on a shared machine).
THROUGH_SNAKEMAKE = ["type-timestep-text", "type-1e10-as-text", "nan-timestep", "nan-in-list", "inf-roll-rpm",
                     "missing-feed-file", "unknown-nested-key", "zero-chamber", "shaft-wider-than-flight",
                     "eq10-width-below-spacing", "scene-name-path", "material-non-monotone-hydrostatic-yield",
                     "material-density-range-above-one", "inlet-nan-velocity", "inlet-truncated"]


@pytest.fixture(scope="module")
def case_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad-config")
    return root, {c[0]: c for c in _write_case_files(root)}


@pytest.fixture(scope="module")
def refusals(case_files):
    """{case id: (expected text, CompletedProcess, run directory)} of ``snakemake -n`` for the
    THROUGH_SNAKEMAKE cases, two at a time (each stops while the workflow is parsed)."""
    root, cases = case_files

    def one(cid):
        _, scene, overlay, key = cases[cid]
        run_dir = root / f"run-{cid}"
        return cid, (key, dry_run(run_dir, scene=[scene, overlay], timeout=120), run_dir)

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(pool.map(one, THROUGH_SNAKEMAKE))


def assert_refused_cleanly(proc, key, run_dir, prefix="config error:"):
    err = proc.stderr
    assert proc.returncode != 0, f"accepted:\n{proc.stdout[-1500:]}\n{err[-1500:]}"
    assert "Traceback" not in err + proc.stdout, err[-3000:]
    problems = [ln for ln in err.splitlines() if ln.startswith(prefix)]
    assert problems, f"no '{prefix}' line:\n{err[-2000:]}"
    naming = [ln for ln in problems if key in ln]
    assert naming, f"no line names {key!r}: {problems}"
    assert not (Path(run_dir) / "results").exists(), "something was written under results/"
    return naming


@pytest.mark.parametrize("cid", ALL_CONFIG_IDS)
def test_bad_config_is_refused_naming_the_key(case_files, cid):
    from workflow_scripts.common.validation import ConfigError, validate_config

    _, scene, overlay, key = case_files[1][cid]
    try:
        validate_config(load_config(scene, overlay))
    except ConfigError as exc:
        lines = str(exc).splitlines()
    else:
        pytest.fail(f"{cid}: accepted")
    assert all(ln.startswith("config error: ") for ln in lines), lines
    assert any(key in ln for ln in lines), f"no line names {key!r}: {lines}"
    # reported at the key itself (a problem may also show in rules that use the value)
    if "/" not in key:
        assert any(ln.startswith(f"config error: {key}") or f"'{key}' was unexpected" in ln for ln in lines), lines


@pytest.mark.tool
@pytest.mark.parametrize("cid", THROUGH_SNAKEMAKE)
def test_bad_config_is_refused_by_snakemake_before_any_job(refusals, cid):
    key, proc, run_dir = refusals[cid]
    assert_refused_cleanly(proc, key, run_dir)
    assert "refused before any job ran" in proc.stderr
    # the refusal is the config lines and the closing line, after Snakemake's own notice
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    other = [ln for ln in lines if not ln.startswith(("config error:", "rollsim: configuration"))
             and "is extended by additional config" not in ln]
    assert not other, other


def test_campaign_size():
    assert len(ALL_CONFIG_IDS) == len(set(ALL_CONFIG_IDS))
    assert len(ALL_CONFIG_IDS) + len(DUMP_CASES) + len(RECORD_CASES) >= 40


# ------------------------------------------------------------------------ LIGGGHTS dumps (bridge)
def _fixture_dump():
    return sorted((FIXTURE / "profile").glob("profile.*.dump"))[-1]


def _lines(path):
    return path.read_text().splitlines(keepends=True)


DUMP_CASES = {
    # name: (corruption of the fixture's text, text the message must contain besides the file)
    "truncated-atoms": (lambda t: "".join(t[:-7]), "truncated"),
    "cut-mid-line": (lambda t: "".join(t)[:-15], "values, expected"),
    "truncated-header": (lambda t: "".join(t[:5]), "header is truncated"),
    "empty": (lambda t: "", "not a LIGGGHTS dump"),
    "garbage-before-header": (lambda t: "LIGGGHTS crashed\n" + "".join(t), "unexpected text"),
    "non-numeric-value": (lambda t: "".join(t[:12] + ["1 1 abc 0 0 0 0 0 0.002 1e-5\n"] + t[13:]), "non-numeric"),
    "nan-position": (lambda t: "".join(t[:12] + [" ".join(t[12].split()[:2] + ["nan"] + t[12].split()[3:]) + "\n"]
                                       + t[13:]), "non-finite"),
    "atom-count-text": (lambda t: "".join(t[:3] + ["many\n"] + t[4:]), "atom count"),
    "missing-column": (lambda t: "".join(t[:8] + [t[8].replace(" mass", "")]
                                         + [" ".join(ln.split()[:-1]) + "\n" for ln in t[9:]]), "columns ['mass'] missing"),
    "extra-lines": (lambda t: "".join(t + t[-2:]), "extra lines"),
    "binary": (lambda t: "\x00\x01" * 50, "not a LIGGGHTS dump"),
}


@pytest.mark.parametrize("case", sorted(DUMP_CASES))
def test_corrupted_dump_is_refused_by_the_bridge_naming_file_and_line(tmp_path, case):
    """The bridge's profile stage reads every profile snapshot of the window: a corrupted one is
    a DumpFormatError naming the file and line, in one line."""
    from workflow_scripts.bridge import profile as bridge_profile

    corrupt, words = DUMP_CASES[case]
    folder = tmp_path / "profile"
    shutil.copytree(FIXTURE / "profile", folder)
    bad = folder / _fixture_dump().name
    bad.write_text(corrupt(_lines(_fixture_dump())))
    window = {"t_record_start": 0.0, "t_record_end": 1.0e9}
    with pytest.raises(DumpFormatError) as info:
        bridge_profile.profiles(load_config("ci"), folder, FIXTURE / "run.json", window)
    message = str(info.value)
    assert str(bad) in message and words in message, message
    assert "\n" not in message
    with pytest.raises(DumpFormatError):        # the reader alone says the same
        list(iter_snapshots(bad, CONTRACT_COLUMNS))


def test_a_good_dump_reads(tmp_path):
    # the corruptions above start from a snapshot the reader accepts
    (snap,) = read_dump(_fixture_dump())
    assert snap.n_atoms > 0 and "mass" in snap.columns


# ------------------------------------------------------------------ run.json and throughput.csv
RECORD_CASES = {
    "run-json-truncated": ("run.json", lambda t: t[: len(t) // 2], "not a JSON run record"),
    "run-json-list": ("run.json", lambda t: "[1, 2]", "must be a JSON object"),
    "run-json-nan-timestep": ("run.json", lambda t: json.dumps({**json.loads(t), "timestep": math.nan}), "timestep"),
    "run-json-other-screw-speed": ("run.json", lambda t: json.dumps({**json.loads(t), "screw_period": 2.0}),
                                   "screw period"),
    "throughput-missing-column": ("throughput.csv", lambda t: t.replace("volume", "vol", 1), "missing"),
    "throughput-nan-volume": ("throughput.csv",
                              lambda t: "\n".join(ln if k != 3 else ",".join(ln.split(",")[:3] + ["nan"]
                                                                              + ln.split(",")[4:])
                                                  for k, ln in enumerate(t.splitlines())) + "\n", "NaN"),
    "throughput-empty": ("throughput.csv", lambda t: "", "throughput.csv"),
}


@pytest.mark.parametrize("case", sorted(RECORD_CASES))
def test_corrupted_dem_record_is_refused_by_the_steady_state_stage(tmp_path, case):
    from workflow_scripts.bridge import steady_state as bridge_steady_state

    name, corrupt, words = RECORD_CASES[case]
    dem = tmp_path / "dem"
    dem.mkdir()
    for f in ("run.json", "throughput.csv"):
        shutil.copy2(FIXTURE / f, dem / f)
    (dem / name).write_text(corrupt((FIXTURE / name).read_text()))
    out = tmp_path / "out"
    with pytest.raises(ValueError) as info:
        bridge_steady_state.run(load_config("ci"), dem / "throughput.csv", dem / "run.json",
                                out / "steady.json", out / "steady.csv", out / "steady.png")
    message = str(info.value)
    assert str(dem / name) in message and words in message, message
    assert "\n" not in message
    assert not out.exists() or not any(out.iterdir())


# ---------------------------------------------------------------------------- real runs (tools)
def _path_without(tmp_path, *tools):
    """A PATH with every executable of the current PATH except ``tools`` (as symlinks)."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for folder in os.environ.get("PATH", "").split(os.pathsep):
        if not folder or not Path(folder).is_dir():
            continue
        for exe in Path(folder).iterdir():
            if exe.name in tools or (bin_dir / exe.name).exists() or not os.access(exe, os.X_OK):
                continue
            (bin_dir / exe.name).symlink_to(exe)
    for tool in tools:
        assert shutil.which(tool, path=str(bin_dir)) is None
    return str(bin_dir)


@pytest.mark.tool
@pytest.mark.parametrize("tool, scene, target, overrides", [
    ("FreeFem++", "uniform-feed", "materials_die_freefem", None),
    ("liggghts", "ci", "all", None),
    ("mpirun", "ci", "dem_run", {"dem": {"mpi_processes": 2}}),
], ids=["freefem", "liggghts", "mpirun"])
def test_missing_tool_is_refused_before_any_job(tmp_path, monkeypatch, tool, scene, target, overrides):
    monkeypatch.setenv("PATH", _path_without(tmp_path, tool))
    run_dir = tmp_path / "run"
    proc = run_snakemake(run_dir, [target], scene=scene, overrides=overrides, check=False, timeout=120)
    naming = assert_refused_cleanly(proc, tool, run_dir, prefix="preflight error:")
    assert "not found on PATH" in naming[0]
    assert "refused before any job ran" in proc.stderr


@pytest.mark.tool
@pytest.mark.parametrize("blocker", ["results", "results/uniform-feed"])
def test_unwritable_results_folder_is_refused_before_any_job(tmp_path, blocker):
    """A results folder that cannot be created (a file in its place: root ignores permission bits,
    so a read-only folder would not stop a root run)."""
    run_dir = tmp_path / "run"
    (run_dir / blocker).parent.mkdir(parents=True, exist_ok=True)
    (run_dir / blocker).write_text("not a folder\n")
    proc = run_snakemake(run_dir, ["results/uniform-feed/inlet/inlet_velocity.txt"], scene="uniform-feed",
                         check=False, timeout=120)
    err = proc.stderr
    assert proc.returncode != 0 and "Traceback" not in err + proc.stdout, err[-3000:]
    problems = [ln for ln in err.splitlines() if ln.startswith("preflight error:")]
    assert problems and str(run_dir / blocker) in problems[0], err[-2000:]
    assert (run_dir / blocker).read_text() == "not a folder\n"


@pytest.mark.tool
@pytest.mark.parametrize("size", ["16k", "64k"])
def test_full_disk_fails_the_job_in_one_line_and_leaves_no_partial_output(tmp_path, size):
    """results/ on a tmpfs of ``size`` (the FEM chain of uniform-feed writes ~0.3 MB): the job that
    meets the full disk fails with one line naming its rule and the cause (Snakemake removes its
    declared outputs), and no tmp file of an atomic write is left behind."""
    run_dir = tmp_path / "run"
    results = run_dir / "results"
    results.mkdir(parents=True)
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(results)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN): {mounted.stderr.strip()}")
    try:
        proc = run_snakemake(run_dir, ["results/uniform-feed/fem/summary.json"], scene="uniform-feed",
                             overrides={"fem": {"mesh": {"inlet_ny": 11, "n_axial": 16}}}, check=False, timeout=600)
        left = sorted(str(p.relative_to(results)) for p in results.rglob("*"))
    finally:
        subprocess.run(["umount", str(results)], check=True)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0
    failed = [ln for ln in out.splitlines() if ln.startswith("rollsim: rule ")]
    assert failed and "No space left on device" in failed[0], out[-3000:]
    rule = failed[0].split()[2]
    assert f"Error in rule {rule}" in out
    assert not [p for p in left if ".tmp" in p], left
    assert "Traceback" not in proc.stderr.split("Error in rule")[0]


def test_a_stage_run_standalone_refuses_a_bad_inlet_file_in_one_line(tmp_path):
    # the PyPSA-Eur-style command line of a stage: the same one-line refusal as under Snakemake
    bad = tmp_path / "inlet_velocity.txt"
    bad.write_text("3 35\n0.0 0.0\n")
    cmd = [sys.executable, "-m", "workflow_scripts.fem.solve", "--scene", "uniform-feed", "--inlet", str(bad),
           "--out", str(tmp_path / "fem")]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=120)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 1 and len(lines) == 1, proc.stderr
    assert str(bad) in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "fem").exists()


@pytest.mark.tool
def test_unwritable_results_folder_without_root_permission(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders; the file-in-the-way cases above cover root runs")
    run_dir = tmp_path / "run"
    (run_dir / "results").mkdir(parents=True)
    (run_dir / "results").chmod(0o500)
    try:
        proc = run_snakemake(run_dir, ["results/uniform-feed/inlet/inlet_velocity.txt"], scene="uniform-feed",
                             check=False, timeout=120)
    finally:
        (run_dir / "results").chmod(0o700)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert any(ln.startswith("preflight error:") and "not writable" in ln for ln in proc.stderr.splitlines())


@pytest.mark.tool
def test_corrupted_dump_under_a_bridge_rule_fails_the_job_in_one_line(tmp_path):
    """The committed DEM output with one profile snapshot cut short, then bridge_profile through
    Snakemake: the job fails, stderr says why in one line naming the file (the traceback is in
    the rule's log), and the rule leaves no output."""
    dem = tmp_path / "results" / "ci" / "dem"
    shutil.copytree(FIXTURE, dem)
    bad = sorted((dem / "profile").glob("profile.*.dump"))[-1]
    bad.write_text("".join(_lines(bad)[:-7]))
    proc = run_snakemake(tmp_path, ["results/ci/bridge/profile_plane_velocity.csv"], scene="ci", check=False,
                         extra=["--allowed-rules", "bridge_steady_state", "bridge_profile"], timeout=170)
    err = proc.stderr
    assert proc.returncode != 0
    assert "Traceback" not in err, err[-3000:]
    lines = [ln for ln in err.splitlines() if ln.startswith("rollsim: rule bridge_profile failed:")]
    assert len(lines) == 1 and "DumpFormatError" in lines[0] and bad.name in lines[0], err[-3000:]
    log = tmp_path / "results" / "ci" / "logs" / "bridge_profile.log"
    assert "Traceback" in log.read_text()                       # the details are kept for a developer
    assert not (tmp_path / "results" / "ci" / "bridge" / "profile_plane_velocity.csv").exists()


# ------------------------------------------------------------------------------- unknown scene
def test_unknown_scene_is_refused_by_the_validation_cli():
    proc = subprocess.run([sys.executable, "-m", "workflow_scripts.common.validation", "no-such-scene"],
                          capture_output=True, text=True, cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "unknown scene 'no-such-scene'" in line and "config/scenes/no-such-scene.yaml" in line and "ci" in line


def test_unknown_scene_is_refused_by_make():
    if shutil.which("make") is None:
        pytest.fail("make is needed for the Makefile entry points")
    proc = subprocess.run(["make", "-s", "scene-file", "SCENE=no-such-scene"], capture_output=True, text=True,
                          cwd=REPO)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "unknown scene 'no-such-scene': no config/scenes/no-such-scene.yaml" in proc.stderr
    ok = subprocess.run(["make", "-s", "scene-file", "SCENE=ci"], capture_output=True, text=True, cwd=REPO)
    assert ok.returncode == 0


def test_the_base_material_and_inlet_are_accepted(tmp_path):
    # the variants above start from inputs the workflow accepts
    from workflow_scripts.common.validation import validate_config
    inlet = tmp_path / "inlet.txt"
    inlet.write_text(_inlet_text(load_config("uniform-feed")))
    validate_config(load_config("uniform-feed", {"feed": {"source": "file", "file": str(inlet)}}))
    good = tmp_path / "material.yaml"
    good.write_text(_material_variant(lambda d: None))
    validate_config(load_config("uniform-feed", {"fem": {"material": str(good)}}))
