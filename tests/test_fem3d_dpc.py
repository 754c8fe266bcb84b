"""The 3-D FEM stage with the elastoplastic DPC (fem.dimension 3, fem.model dpc; run through
bench/bench_dpc3d.py): the uniform-feed-dpc nip across the roll width between the cheek plates.

One run of the 3-D FEM stage on a small section (7 x 10, two cells across the width), frictionless
cheek plates, the stage's default inlet (each inlet column's flux held, the profile across the gap
free): the steady state at the mean feed, then three screw periods in physical time under a
rotating lobe of constant total flow (+-30 % across the width and the height).

* Steady state: with frictionless cheeks (the multiplier holds only u_x = 0 there) every section
  deforms in plane strain, so it must be the plane-strain model's on the same section mesh (flux
  inlet too): the same gap density, the same across the whole width, mass out = mass in.
* The lobe: the antisymmetric part of the feed reaches the gap as density, so the two edges of the
  ribbon alternate (the paper's "snake", Mazor Figs. 18-19): in antiphase, at the screw period,
  while the total flow (and so the mean gap density) stays nearly constant.
* A chamber-section feed file (the DEM-fed 3-D inlet) maps onto the face keeping its pattern.
"""
import shutil

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.fem.plane_strain import run_fem2d


def needs_freefem(test):
    test = pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")(test)
    return pytest.mark.tool(test)


MESH = (7, 10)   # the section: inlet_ny x roll-arc segments (union jack in plane strain)
NX = 3           # vertices across the roll width: two cells
LOBE = 0.3       # -, the lobe's amplitude
PERIODS = 3      # screw periods in physical time: one transient (the lobe reaches the gap), two compared


@pytest.fixture(scope="module")
def lobe_run(tmp_path_factory):
    from bench_dpc3d import bench_config, make_inlet, run3d

    tmp = tmp_path_factory.mktemp("dpc3d")
    cfg = bench_config(MESH, nx=NX, mu_cheek=0.0)   # the stage's default inlet: each column's flux
    s3 = run3d(tmp / "3d", cfg, lobe=LOBE, periods=PERIODS, record=1.0)
    cfg2 = bench_config(MESH)
    s2 = run_fem2d(cfg2, make_inlet(tmp / "2d", cfg2), tmp / "2d" / "fem")
    return cfg, s3, s2, pd.read_csv(tmp / "3d" / "edge_series.csv")


@needs_freefem
def test_3d_run_is_steady_and_conserves_mass(lobe_run):
    """Steady by the plane-strain model's criteria (mass out = mass in within
    fem.dpc.steady_tolerance), and every physical-time step's Newton iteration converged (if need
    be cut into substeps, fem.dpc.max_step_cuts)."""
    cfg, s3, _, _ = lobe_run
    assert s3["spinup_converged"]
    assert s3["steps"] == PERIODS * 50 and s3["nonconverged_steps"] == 0


@needs_freefem
def test_frictionless_cheeks_give_the_plane_strain_ribbon(lobe_run):
    """The steady gap density equals the plane-strain model's and is uniform across the width, both
    to 0.2 %: below the plane-strain gap density's own mesh error on this section (0.17 % already on
    the finer 9 x 12: 0.5593 against a Richardson limit of 0.5584, docs/decisions.md), which bounds
    what the tetrahedral and the triangular discretisations of the section may differ by. The gap
    pressure, whose plane-strain mesh error is about 6 % on 9 x 12 (15.6 MPa against a limit of
    14.7 MPa) and larger on this section, agrees within 6 %."""
    _, s3, s2, _ = lobe_run
    assert s3["steady_gap_density"] == pytest.approx(s2["gap_density"], rel=2e-3)
    assert s3["steady_gap_density_range_across_width"] < 2e-3 * s3["steady_gap_density"]
    assert s3["steady_gap_pressure_Pa"] == pytest.approx(s2["gap_pressure_Pa"], rel=0.06)


@needs_freefem
def test_rotating_lobe_makes_the_ribbon_edges_alternate(lobe_run):
    """The snake on a controlled feed, at the paper's stations 5 mm from each cheek plate (the
    ribbon stage's edge series): edge correlation < -0.5 (the two edges in antiphase) and the
    dominant period of the edge difference the screw period (the recorded period's spectrum: its
    first harmonic, not a higher one). The state is periodic: the last period repeats the one before
    to 1 % of the edges' swing. The total flow is constant, so the edges' mean moves far less than
    their difference (under a tenth of the edge difference's amplitude)."""
    cfg, s3, _, edges = lobe_run
    period = s3["screw_period"]
    assert s3["edge_correlation"] < -0.5
    assert s3["edge_difference_period"] == pytest.approx(period, rel=0.02)
    last = edges[edges["time"] > (PERIODS - 1) * period + 1e-9]
    before = edges[(edges["time"] > (PERIODS - 2) * period + 1e-9) & (edges["time"] <= (PERIODS - 1) * period + 1e-9)]
    swing = last["left"].max() - last["left"].min()
    assert np.abs(last["left"].to_numpy() - before["left"].to_numpy()).max() < 0.01 * swing
    assert s3["edge_mean_amplitude"] < 0.1 * s3["edge_difference_amplitude"]


def test_chamber_feed_maps_onto_the_face_keeping_its_pattern():
    """The chamber-section feed mapped onto the 3-D face (the 3-D stage's map): every node's share
    of the inflow and every phase's flux are kept exactly (a node-by-node affine map with the
    velocity scaled by the inverse area ratio); the bench's scaled feed has the scene's mean flux."""
    from bench_dpc3d import bench_config, feed_measures, grid_weights, scaled_feed

    from workflow_scripts.feed.inlet_field import read_inlet_velocity
    from workflow_scripts.fem.elastoplastic import map_inlet_to_face

    src = "tests/fixtures/ci3d_inlet/inlet_velocity.txt"
    nodes, _, vz, _ = read_inlet_velocity(src)
    face_nodes, face_vz = map_inlet_to_face(nodes, vz, chamber_half=0.03, face_half=0.0022, cheek_half=0.019)
    assert np.abs(face_nodes[:, 0]).max() == pytest.approx(0.019) and np.abs(face_nodes[:, 1]).max() == pytest.approx(0.0022)
    w, _ = grid_weights(nodes)
    wf, _ = grid_weights(face_nodes)
    np.testing.assert_allclose(face_vz @ wf, vz @ w, rtol=1e-12)
    np.testing.assert_allclose(face_vz * wf, vz * w, rtol=1e-12, atol=1e-15)
    cfg = bench_config(MESH, nx=5)
    n, _, v, _ = scaled_feed(cfg, src)
    target = float(cfg["feed"]["uniform_velocity"]) * float(cfg["geometry"]["chamber"]["side"]) ** 2
    assert feed_measures(n, v)["flux"] == pytest.approx(target, rel=1e-12)
