"""The `ci-3d` scene's FEM: the 3-D solver on a real DEM feed, through the real workflow.

The inlet is the ci chain's own regridded DEM feed on the 3-D inlet nodes (5 x 7, 125 phases of
one screw period), committed as tests/fixtures/ci3d_inlet (tests/fixtures/ci3d_inlet/README.md has
the command that remakes it with LIGGGHTS). The rules fem_mass_balance -> fem_solve -> fem_plots ->
ribbon_assemble run through Snakemake on it (tests/rule_harness.py), with the scene's own settings: the
coarsest 3-D mesh (1200 tetrahedra, P2, 6651 velocity DOFs), fem.time.mode steady.

On the 2-core VM (ci rolls 20 rpm, gap 2 mm, flux-coupled feed): 66 spin-up steps, one to four
minutes depending on the load; gap density 0.5836 against the balance's 0.5891 (-0.9 %), gap
pressure 24.5 MPa, roll force 6.08 kN.
"""
import json
import math
import shutil
from pathlib import Path

import meshio
import numpy as np
import pandas as pd
import pytest
from rule_harness import run_rule
from scipy.spatial import cKDTree

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config
from workflow_scripts.feed.inlet_field import (
    fem_inlet_nodes,
    inlet_flow_rate,
    read_inlet_velocity,
)

pytestmark = [pytest.mark.tool,
              pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")]

FIXTURE = Path(__file__).parent / "fixtures" / "ci3d_inlet"
SCENES = ("ci", "ci-3d")
RES = Path("results") / "ci-3d"


@pytest.fixture(scope="module")
def cfg():
    return validate_config(load_config(*SCENES))


@pytest.fixture(scope="module")
def ci3d(tmp_path_factory):
    work = tmp_path_factory.mktemp("ci3d")
    run_rule([str(RES / "fem" / "summary.json"), str(RES / "fem" / "solver_history.png"),
              str(RES / "ribbon" / "ribbon_summary.json")], work, scene=SCENES,
             fixtures={str(RES / "inlet" / name): FIXTURE / name
                       for name in ("inlet_velocity.txt", "inlet_velocity.json")},
             allowed_rules=["fem_mass_balance", "fem_solve", "fem_plots", "ribbon_assemble"])
    out = work / RES
    return out, json.loads((out / "fem" / "summary.json").read_text())


def test_fixture_is_the_scene_inlet(cfg):
    # the fixture must be on this scene's inlet nodes (else the stage refuses it by name)
    nodes, times, vz, period = read_inlet_velocity(FIXTURE / "inlet_velocity.txt")
    assert np.allclose(nodes, fem_inlet_nodes(cfg), atol=1e-12)
    assert period == pytest.approx(60.0 / cfg["operation"]["screw_rpm"])
    assert vz.shape == (len(times), len(nodes)) and np.isfinite(vz).all()
    # a DEM feed: it varies over the screw period (one phase would not exercise the periodic inlet)
    q = inlet_flow_rate(nodes, vz, cfg)
    assert q.max() > 1.2 * q.min()


def test_spinup_converges_on_the_dem_feed(ci3d):
    # fem_solve refuses (FemError) a run that did not converge; the summary must say the same
    _, s = ci3d
    assert s["dimension"] == 3 and s["velocity_dofs"] == 6651
    assert s["spinup_converged"] and s["nonconverged_steps"] == 0
    # the frozen-matrix Picard maps ran (fem.solver.frozen_matrix_contraction), each step started
    # with a factorised map: linear solves >= 2 per step (momentum + density)
    assert s["frozen_matrix_maps"] > 0 and s["linear_solves"] >= 2 * s["spinup_steps"]


def test_mass_in_equals_mass_out(ci3d):
    # steady state: the domain mass is constant, so in = out; the spin-up stops at 1e-3 (fem.time.
    # spinup_tolerance), 1 % is the bound
    out, s = ci3d
    mass = pd.read_parquet(out / "fem" / "mass_flux.parquet")
    assert (np.abs(mass["mass_in"] - mass["mass_out"]) / mass["mass_in"]).max() < 0.01
    assert s["mass_relative_difference"] < 0.01


def inlet_face_triangles(vtu: Path, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face triangles of the inlet (z = min z) of the FEM mesh in ``vtu`` (the triangulation FreeFEM
    integrates on): inlet-node indices (n, 3), areas [m^2] and the relative density of the
    tetrahedron each belongs to."""
    m = meshio.read(vtu)
    pts, tets = m.points, m.cells_dict["tetra"]
    rho = np.asarray(m.cell_data_dict["relative_density"]["tetra"]).ravel()
    on_face = np.abs(pts[:, 2] - pts[:, 2].min()) < 1e-12
    owner = [k for k, t in enumerate(tets) if on_face[t].sum() == 3]
    tris = np.array([t[on_face[t]] for t in tets[owner]])
    dist, node = cKDTree(nodes).query(pts[:, :2])
    assert dist[on_face].max() < 1e-9   # the inlet face vertices are the inlet nodes
    a, b, c = (pts[tris[:, k], :2] for k in range(3))
    area = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    return node[tris], area, rho[owner]


def test_inflow_is_the_period_mean_dem_feed(ci3d, cfg):
    # The spin-up's inflow is rho_s times the inlet-face integral of rho_in v_z where the powder
    # enters and of rho_K v_z where it leaves (v_z < 0; rho_K the cell's density), v_z the P1
    # interpolant of the period-mean nodal velocity on the face triangles (held exactly by the P2
    # velocity). That is rho_in times the exact P1 integral minus (rho_K - rho_in) v_z^- on the
    # triangles with backflow (the DEM mean has a few nodes down to -2.5e-4 m/s against 2e-2): its
    # integral and FreeFEM's quadrature of it both lie within |rho_K - rho_in| area max v_z^-, the
    # bound below. (The mass balance integrates the bilinear interpolant on the grid cells,
    # inlet_flow_rate: 0.4 % apart, which is why the triangles are taken from the mesh.)
    out, s = ci3d
    nodes, _, vz, _ = read_inlet_velocity(out / "inlet" / "inlet_velocity.txt")
    balance = json.loads((out / "fem" / "mass_balance.json").read_text())
    assert balance["inflow_rate_mean"] == pytest.approx(float(inlet_flow_rate(nodes, vz, cfg).mean()), rel=1e-9)
    tris, area, rho_cell = inlet_face_triangles(sorted((out / "fem" / "vtk").glob("*.vtu"))[-1], nodes)
    assert area.sum() == pytest.approx(cfg["geometry"]["chamber"]["side"] ** 2, rel=1e-6)
    v = vz.mean(axis=0)[tris]
    q = float(np.sum(area * v.mean(axis=1)))
    rho_s, rho_in = cfg["dem"]["particle"]["density"], cfg["fem"]["inlet_relative_density"]
    bound = float(np.sum(np.abs(rho_cell - rho_in) * area * np.maximum(-v, 0).max(axis=1)))
    assert abs(s["mass_in_kg_per_s"] / rho_s - rho_in * q) <= bound + 1e-9 * rho_in * q
    assert bound < 0.01 * rho_in * q   # the bound is tight enough to mean something


def test_gap_density_matches_the_3d_mass_balance(ci3d, cfg):
    # rho_gap omega R g w_R = rho_in Q if the ribbon leaves at the roll speed everywhere; in 3-D the
    # exit speed varies across the width (cheek-plate friction) and with it the density, so the
    # face-mean density differs from the balance by the covariance (measured -0.9 % on the
    # flux-coupled feed); bound 2 %, the project's gap-density bound
    _, s = ci3d
    rolls = cfg["geometry"]["rolls"]
    omega_r = 2 * math.pi * cfg["operation"]["roll_rpm"] / 60 * rolls["diameter"] / 2
    assert s["gap_density_mass_balance"] == pytest.approx(
        s["mass_balance"]["inflow_rate_mean"] * cfg["fem"]["inlet_relative_density"]
        / (omega_r * rolls["gap"] * rolls["width"]), rel=1e-9)
    assert s["gap_density"] == pytest.approx(s["gap_density_mass_balance"], rel=0.02)
    assert cfg["fem"]["inlet_relative_density"] < s["gap_density"] < 1.0


def test_gap_tables_and_ribbon_across_the_width(ci3d, cfg):
    out, s = ci3d
    gap = pd.read_csv(out / "fem" / "gap.csv")
    nx = cfg["fem"]["mesh"]["inlet_nx"]
    half = cfg["geometry"]["rolls"]["width"] / 2
    assert np.allclose(np.sort(gap["x"].unique()), np.linspace(-half, half, nx), atol=1e-9)
    assert (gap["p_top"] > 0).all() and (gap["p_bottom"] > 0).all()
    assert ((gap["rho"] > cfg["fem"]["inlet_relative_density"]) & (gap["rho"] < 1)).all()
    assert (out / "fem" / "gap_history.png").stat().st_size > 0
    # the convergence record: every spin-up step, then the steady state as the one record row
    history = pd.read_parquet(out / "fem" / "solver_history.parquet")
    assert (history["phase"] == "spinup").sum() == s["spinup_steps"] and (history["phase"] == "record").sum() == 1
    assert (out / "fem" / "solver_history.png").stat().st_size > 10_000
    ribbon = json.loads((out / "ribbon" / "ribbon_summary.json").read_text())
    # the ribbon map of a steady record is the gap row itself: its statistics are those of the
    # inlet_nx equally spaced samples across the width (workflow_scripts/ribbon/assemble.py)
    assert ribbon["rho"]["mean"] == pytest.approx(gap["rho"].mean(), rel=1e-6)
    assert ribbon["rho"]["max"] == pytest.approx(gap["rho"].max(), rel=1e-6)
