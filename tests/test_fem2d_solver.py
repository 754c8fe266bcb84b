"""Plane-strain FEM compaction (freefem/plane_strain, workflow_scripts.fem.plane_strain) with the real FreeFEM.

One tiny run (CI resolution, a few steps, ~5 s) serves the structural checks; each assertion is a
geometric identity, a discrete conservation law or a closed-form property with its tolerance
justified next to it. The steady-state verification (mass balance, symmetry) is in
test_fem2d_steady.py.
"""
import math
import shutil

import meshio
import numpy as np
import pandas as pd
import pytest

from workflow_scripts.common.config import load_config
from workflow_scripts.common.freefem import FREEFEM_DIR, run_freefem, write_params_idp
from workflow_scripts.common.validation import roll_meets_wall_z, validate_config
from workflow_scripts.feed.inlet_field import (
    fem_inlet_nodes,
    inlet_flow_rate,
    uniform_feed,
    write_inlet_velocity,
)
from workflow_scripts.fem.plane_strain import fem_parameters, material_parameters
from workflow_scripts.fem.solve import run_fem

pytestmark = [pytest.mark.tool,
              pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")]

FEED = 2e-3   # m/s: rho_gap = 0.573 by the mass balance, inside (rho_in, 1)


def tiny_config(pattern="union_jack", **solver):
    return validate_config(load_config({
        "scene": "femtest",
        "feed": {"source": "uniform", "uniform_velocity": FEED},
        "fem": {"dimension": 2, "mesh": {"inlet_ny": 11, "n_axial": 16, "pattern": pattern},
                "time": {"screw_periods": 0.08, "spinup_max_steps": 3},
                "solver": {"max_iterations": 30, "tolerance": 1e-4, **solver},
                "output": {"vtk_every": 1}}}))


def write_feed(cfg, path):
    nodes = fem_inlet_nodes(cfg)
    times, vz = uniform_feed(nodes, FEED)
    write_inlet_velocity(path, nodes, times, vz, 1.25)
    return nodes, vz


@pytest.fixture(scope="module", params=["union_jack", "criss_cross"])
def mesh_run(tmp_path_factory, request):
    # both triangle patterns of fem.mesh.pattern on the same mapped grid
    cfg = tiny_config(pattern=request.param)
    run = tmp_path_factory.mktemp("mesh")
    write_feed(cfg, run / "inlet_velocity.txt")
    params = fem_parameters(cfg, run / "inlet_velocity.txt")
    params.update(material_parameters(cfg))
    write_params_idp(run / "params.idp", params)
    run_freefem(FREEFEM_DIR / "fem" / "plane_strain" / "mesh_check.edp", run)
    info = dict(line.split() for line in (run / "mesh_info.txt").read_text().splitlines())
    return cfg, params, pd.read_csv(run / "mesh_vertices.csv"), pd.read_csv(run / "mesh_centroids.csv"), \
        {k: float(v) for k, v in info.items()}


@pytest.fixture(scope="module")
def stage_run(tmp_path_factory):
    cfg = tiny_config()
    out = tmp_path_factory.mktemp("fem")
    write_feed(cfg, out / "inlet_velocity.txt")
    summary = run_fem(cfg, out / "inlet_velocity.txt", out / "fem", log=out / "fem.log", require_steady=False)
    return cfg, out / "fem", summary


def test_mesh_inlet_vertices_are_the_contract_nodes(mesh_run):
    cfg, _, verts, _, info = mesh_run
    nodes = fem_inlet_nodes(cfg)
    inlet = verts[verts["inlet_node"] >= 0].sort_values("inlet_node")
    assert list(inlet["inlet_node"]) == list(range(len(nodes)))
    # structured mapping places them exactly: round-off only (16 digits written)
    np.testing.assert_allclose(inlet["y"], nodes[:, 1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(inlet["z"], cfg["geometry"]["stations"]["z1"], rtol=0, atol=1e-15)


def test_mesh_geometry_matches_design(mesh_run):
    cfg, p, verts, _, info = mesh_run
    g = cfg["geometry"]
    R, gap, z4, w2 = 0.5 * g["rolls"]["diameter"], g["rolls"]["gap"], g["rolls"]["center_z"], 0.5 * g["chamber"]["side"]
    z2 = roll_meets_wall_z(R, gap, z4, w2)               # independent Python formula
    assert info["z_roll_meets_wall"] == pytest.approx(z2, abs=1e-14)
    assert abs(z2 - g["stations"]["z2"]) <= g["mesh"]["z2_tolerance"]   # docs/method.md §1 consistency check
    assert info["outlet_length"] == pytest.approx(gap, rel=1e-12)
    # Exact area: chamber part + region between the arcs; the polygonal roll boundary (chords) lies
    # inside the rolls, so the mesh area exceeds it by at most sum R^2 (dth - sin dth)/2 per chord.
    L = z4 - z2
    under_arc = (R + gap / 2) * L - 0.5 * (L * math.sqrt(R * R - L * L) + R * R * math.asin(L / R))
    exact = 2 * w2 * (z2 - g["stations"]["z1"]) + 2 * under_arc
    on_roll = verts[(verts["z"] >= z2 - 1e-12) & (verts["y"] > 0)]
    on_roll = on_roll[np.isclose(np.hypot(on_roll["z"] - z4, on_roll["y"] - (R + gap / 2)), R, rtol=0, atol=1e-12)]
    th = np.sort(np.arcsin(np.clip((z4 - on_roll["z"]) / R, 0, 1)))
    dth = np.diff(th)
    bound = 2 * np.sum(R * R * (dth - np.sin(dth)) / 2)
    assert 0 <= info["area"] - exact <= bound * (1 + 1e-6) + 1e-15
    assert len(th) == p["nRollSeg"] + 1


def test_mesh_is_mirror_symmetric(mesh_run):
    from scipy.spatial import cKDTree
    _, _, verts, cents, _ = mesh_run
    for pts in (verts[["z", "y"]].to_numpy(), cents[["z", "y"]].to_numpy()):
        dist, _ = cKDTree(pts).query(pts * [1, -1])
        assert dist.max() < 1e-14   # union-jack diagonals with an odd inlet_ny: exact mirror


def test_density_transport_conserves_mass_discretely(stage_run):
    # Implicit conservative upwind finite volumes: M_n - M_{n-1} = dt (in - out) exactly up to the
    # linear-solve residual (checked < 1e-6, MUMPS gives ~1e-15). Tolerance 1e-9 of the mass.
    # Checked on the recorded (physical-time, uniform dt) steps; the spin-up uses local pseudo-time
    # steps per cell, whose total mass change is not dt (in - out) with one dt.
    _, out, _ = stage_run
    steps = pd.read_csv(out / "run" / "steps.csv")
    p = {}
    for line in (out / "run" / "params.idp").read_text().splitlines():
        parts = line.rstrip(";").split()
        if len(parts) == 4 and parts[0] in ("real", "int"):
            p[parts[1]] = float(parts[3])
    rec = np.nonzero((steps["phase"] == "record").to_numpy())[0]
    assert rec.size >= 2 and rec[0] >= 1
    mass = steps["mass_total"].to_numpy()
    balance = p["dtRecord"] * (steps["mass_in"].to_numpy()[rec] - steps["mass_out"].to_numpy()[rec])
    np.testing.assert_allclose(mass[rec] - mass[rec - 1], balance, rtol=0, atol=1e-9 * mass.max())


def test_inlet_mass_flux_is_the_contract_flow_rate(stage_run):
    cfg, _, summary = stage_run
    nodes = fem_inlet_nodes(cfg)
    q = inlet_flow_rate(nodes, np.full((1, len(nodes)), FEED), cfg)[0]
    expected = cfg["dem"]["particle"]["density"] * cfg["fem"]["inlet_relative_density"] * q
    # P2 trace of the P1 inlet function integrated exactly: round-off only
    assert summary["mass_in_kg_per_s_per_m"] == pytest.approx(expected, rel=1e-10)


def test_flow_rule_stress_lies_on_the_dpc_cap(stage_run):
    # The barotropic cap puts (p, q) on F_c = 0 through the closed form pCap(rho, q) (flowrule.idp);
    # dpc.idp's F_c is an independent evaluation of Eq. 4. |F_c| / X is then round-off: the terms are
    # O((R X)^2) and cancel to ~1e-16 relative; 1e-9 leaves room, a wrong formula gives O(1).
    _, _, summary = stage_run
    assert summary["max_yield_residual"] < 1e-9


def test_output_tables_and_snapshots(stage_run):
    cfg, out, summary = stage_run
    gap = pd.read_csv(out / "gap.csv")
    assert list(gap.columns) == ["time", "x", "rho", "p_top", "p_bottom"] and (gap["x"] == 0).all()
    prof = pd.read_csv(out / "roll_profile.csv")
    assert list(prof.columns) == ["time", "roll", "angle_deg", "pressure", "shear"]
    assert set(prof["roll"]) == {"top", "bottom"}
    assert prof["angle_deg"].min() == 0.0
    assert prof["angle_deg"].max() == pytest.approx(summary["roll_entry_angle_deg"], rel=1e-9)
    mass = pd.read_csv(out / "mass_flux.csv")
    assert list(mass.columns) == ["time", "mass_in", "mass_out"] and len(mass) == summary["steps"]
    # each table's Parquet twin holds the same rows at full precision: the CSV's 10 significant
    # digits bound the difference by 5e-10 relative (1e-9 with the last-digit rounding)
    for name, table in (("gap", gap), ("roll_profile", prof), ("mass_flux", mass)):
        twin = pd.read_parquet(out / f"{name}.parquet")
        assert list(twin.columns) == list(table.columns) and len(twin) == len(table), name
        num = table.select_dtypes("number").columns
        assert np.allclose(twin[num], table[num], rtol=1e-9, atol=0), name
    vtus = sorted((out / "vtk").glob("*.vtu"))
    assert len(vtus) == summary["steps"]
    m = meshio.read(vtus[-1])
    assert {"relative_density", "pressure", "mises"} <= set(m.cell_data) and "velocity" in m.point_data
    assert len(m.cells_dict["triangle"]) == summary["triangles"]
    rho = np.asarray(m.cell_data["relative_density"][0]).ravel()
    assert np.isfinite(rho).all() and 0 < rho.min() and rho.max() < 1
