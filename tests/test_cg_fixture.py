"""The bridge on the committed real LIGGGHTS output of the ci scene (tests/fixtures/dem_ci).

The fixture keeps every 3rd slab snapshot (0.03 s apart, from the recording start t = 0.40 s) and the complete
throughput record, so T_S/Δt = 41.7 exercises the linear-in-time phase sampling on real data.
"""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.bridge import coarse_grain as bridge_coarse_grain
from workflow_scripts.bridge import phase_average as bridge_phase_average
from workflow_scripts.bridge import regrid as bridge_regrid
from workflow_scripts.bridge import steady_state as bridge_steady_state
from workflow_scripts.common.atomic import write_npz_atomic
from workflow_scripts.common.config import deep_merge, load_config
from workflow_scripts.feed.inlet_field import fem_inlet_nodes, read_inlet_velocity

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "dem_ci"
FIXTURE_FILES = ("run.json", "counts.csv", "throughput.csv", "slab", "profile")


@pytest.fixture(autouse=True, scope="module")
def committed_fixture():
    """The fixture is committed with the repository: missing, every test here fails (never skips)."""
    missing = [name for name in FIXTURE_FILES if not (FIXTURE / name).exists()]
    if missing or not any((FIXTURE / "slab").glob("slab.*.dump")):
        pytest.fail(f"committed DEM fixture {FIXTURE} is incomplete (missing: {', '.join(missing) or 'slab dumps'}); "
                    "regenerate: python tests/regenerate_dem_fixture.py", pytrace=False)


@pytest.fixture(scope="module")
def bridged(tmp_path_factory):
    out = tmp_path_factory.mktemp("bridge")
    # the paper's Eq. 10 grid on real snapshots (the scene's full-section grid: test_inlet_coupling.py)
    cfg = deep_merge(load_config("ci"), {"coarse_graining": {"grid": "eq10", "side": 0.045, "wall_correction": "none"}})
    steady = bridge_steady_state.run(cfg, FIXTURE / "throughput.csv", FIXTURE / "run.json",
                                     out / "steady_state.json", out / "steady_state.csv", out / "steady_state.png")
    # The fixture's thinned slab stream starts at the recording start the steady stage picks
    # (dem_fixture keeps the snapshots aligned with it), so the bridge runs on its own window.
    first = bridge_coarse_grain.snapshot_steps(FIXTURE / "slab").min() * json.loads(
        (FIXTURE / "run.json").read_text())["timestep"]
    assert first == pytest.approx(steady["t_record_start"])
    window = steady
    arrays, meta = bridge_coarse_grain.coarse_grain_stream(cfg, FIXTURE / "slab", FIXTURE / "run.json", window)
    write_npz_atomic(out / "cg.npz", meta, **arrays)
    avg_meta = bridge_phase_average.run(out / "cg.npz", out / "avg.npz", out / "vtk", out / "fig8.png")
    md = bridge_regrid.run(cfg, out / "avg.npz", out / "steady_state.json", out / "inlet.txt", out / "fig13.png")
    return cfg, steady, arrays, meta, avg_meta, md, out


def test_steady_state_of_the_real_run(bridged):
    cfg, steady, *_ = bridged
    # ci rules (config/scenes/ci.yaml): the 1-turn recording from the DEM's recording start fits
    assert steady["t_steady"] <= 0.40 + 1e-9 and steady["t_record_start"] == pytest.approx(0.40)
    assert all(v["V_steady"] > 0 for v in steady["stations"].values())   # net flow at every station
    series = pd.read_csv(bridged[-1] / "steady_state.csv")
    assert set(series["station"]) == {"z0", "z1", "z2", "z3", "z4"}


def test_cg_of_real_snapshots_masks_and_eq10(bridged):
    cfg, steady, arrays, meta, *_ = bridged
    assert meta["snapshot_interval"] == pytest.approx(0.03) and meta["n_snapshots"] >= 42
    assert meta["eq10"]["max_spacing"] < meta["eq10"]["D"] < meta["eq10"]["upper"]
    nan_v = np.isnan(arrays["velocity"]).any(axis=1)
    assert np.array_equal(nan_v, arrays["mask"])                         # NaN exactly where masked
    assert np.all(arrays["density"][arrays["mask"]] == 0)
    # the chamber section at z1 is not full in the ci run (powder settles to -y under gravity):
    # the empty nodes sit high in y, never at the bottom row
    assert arrays["mask"][:, 0, :].mean() < 0.05 and arrays["mask"][:, -1, :].mean() > 0.5


def test_cg_flux_matches_the_dem_throughput_at_z1(bridged):
    """Mass conservation across the interface: the solid volume flux the CG sees through the z1
    plane, ∫ p_z/ρ_s dA, equals the particle volume the DEM counted crossing z1 per second over the
    same turn. The CG square (l = 4.5 cm) contains the casing opening (R_C = 2.23 cm) through which
    the flow enters, so the CG misses only the flux outside the nodes' span. Tolerance: 3 standard
    errors of the snapshot mean (snapshot-to-snapshot scatter ~35 %, 42 snapshots -> ~6 %) plus 5 %
    for the unresolved edge band; measured agreement 3 %."""
    cfg, steady, arrays, meta, avg_meta, md, out = bridged
    g = meta["grid"]
    flux = arrays["momentum"][:, 2].sum(axis=(1, 2)) * g["dx"] * g["dy"] / cfg["dem"]["particle"]["density"]
    tp = pd.read_csv(FIXTURE / "throughput.csv")
    z1 = tp[(tp["station"] == "z1") & (tp["time"] > meta["t_record_start"] + 1e-9)
            & (tp["time"] <= meta["t_record_end"] + 1e-9)]
    q_dem = z1["volume"].sum() / (len(z1) * 0.01)
    stderr = flux.std(ddof=1) / np.sqrt(len(flux))
    assert abs(flux.mean() - q_dem) <= 3 * stderr + 0.05 * q_dem, (flux.mean(), q_dem, stderr)


def test_phase_average_and_inlet_file_on_real_data(bridged):
    cfg, steady, arrays, meta, avg_meta, md, out = bridged
    assert avg_meta["phase_sampling"] == "linear-in-time" and avg_meta["n_phases"] == 41   # floor(1.25/0.03)
    nodes, times, vz, period = read_inlet_velocity(out / "inlet.txt")
    assert np.allclose(nodes, fem_inlet_nodes(cfg)) and vz.shape == (41, len(nodes))
    assert np.all(np.isfinite(vz)) and period == pytest.approx(1.25)
    # net inflow: the mean axial velocity over the inlet line is positive (powder enters the chamber)
    assert vz.mean() > 0
    assert md["policy"] == "nearest_valid" and md["n_outside"] > 0
    assert md["screw_angle_at_phase_zero"] is not None                  # t* = 0 has a stated screw angle


def test_profiles_on_real_data(bridged, tmp_path):
    from workflow_scripts.bridge import profile as bridge_profile
    cfg, steady, arrays, meta, avg_meta, md, out = bridged
    window = {"t_record_start": meta["t_record_start"], "t_record_end": meta["t_record_end"]}
    fig9, fig10 = bridge_profile.profiles(cfg, FIXTURE / "profile", FIXTURE / "run.json", window)
    st = cfg["geometry"]["stations"]
    barrel = fig9[(fig9["z"] > st["z0"]) & (fig9["z"] < st["z1"])]
    # inside the barrel the screw conveys: net axial transport towards +z and a swirl concurrent
    # with the screw (v_θ > 0 by Eq. 12's convention), as in paper Fig. 9
    assert (barrel["v_z"] > 0).all() and (barrel["v_theta"] > 0).all()
    assert set(fig10["station"]) == {"z0", "z1", "z2"} and len(fig10) == 3 * 5       # 5 profile snapshots


@pytest.mark.tool
def test_steady_state_and_profile_rules_on_the_fixture(tmp_path):
    """bridge_steady_state and bridge_profile through Snakemake on the real ci DEM output (the
    coarse-graining rule needs the unthinned slab stream, see the module docstring)."""
    from rule_harness import run_rule

    run_rule(["results/ci/bridge/steady_state.json", "results/ci/bridge/profile_plane_velocity.csv"],
             tmp_path, scene="ci", fixtures={"results/ci/dem": FIXTURE},
             allowed_rules=["bridge_steady_state", "bridge_profile"])
    steady = json.loads((tmp_path / "results/ci/bridge/steady_state.json").read_text())
    assert steady["t_record_start"] == pytest.approx(0.40) and steady["phase_origin_mode"] == "dem_recording"
    planes = pd.read_csv(tmp_path / "results/ci/bridge/profile_plane_velocity.csv")
    assert len(planes) == 15 and np.isfinite(planes[["vx", "vy", "vz"]].to_numpy()).all()
    assert (tmp_path / "results/ci/bridge/fig9_mean_velocity_z.png").stat().st_size > 1000
