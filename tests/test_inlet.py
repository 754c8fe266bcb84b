"""The FEM inlet contract: node set, file round trip, feeds."""
import numpy as np
import pytest

from workflow_scripts.common.config import load_config
from workflow_scripts.feed import inlet_field as inlet


@pytest.fixture
def cfg():
    return load_config()


def test_nodes_cover_the_chamber_square_x_fastest(cfg):
    nodes = inlet.fem_inlet_nodes(cfg, dimension=3)
    nx, ny = cfg["fem"]["mesh"]["inlet_nx"], cfg["fem"]["mesh"]["inlet_ny"]
    half = cfg["geometry"]["chamber"]["side"] / 2
    assert nodes.shape == (nx * ny, 2)
    assert nodes[:, 0].min() == -half and nodes[:, 0].max() == half
    assert nodes[:, 1].min() == -half and nodes[:, 1].max() == half
    assert np.all(nodes[:nx, 1] == nodes[0, 1])          # first row: one y, x increasing
    assert np.all(np.diff(nodes[:nx, 0]) > 0)
    assert inlet.fem_inlet_nodes(cfg, dimension=2).shape == (ny, 2)


def test_file_round_trip_and_refusals(tmp_path, cfg):
    nodes = inlet.fem_inlet_nodes(cfg, dimension=3)
    times, vz = inlet.analytic_feed(nodes, 0.01, 0.5, 1.25, 125, 0.0195)
    path = inlet.write_inlet_velocity(tmp_path / "iv.txt", nodes, times, vz, 1.25)
    n2, t2, v2, period = inlet.read_inlet_velocity(path)
    assert period == 1.25
    np.testing.assert_allclose(n2, nodes, rtol=1e-9)
    np.testing.assert_array_equal(t2, times)
    np.testing.assert_allclose(v2, vz, rtol=1e-9)   # 11 significant digits written
    bad = vz.copy()
    bad[3, 7] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        inlet.write_inlet_velocity(tmp_path / "bad.txt", nodes, times, bad, 1.25)
    text = path.read_text().split("\n")
    (tmp_path / "cut.txt").write_text("\n".join(text[: len(text) // 2]))
    with pytest.raises(ValueError, match="truncated or malformed"):
        inlet.read_inlet_velocity(tmp_path / "cut.txt")


def test_analytic_feed_keeps_flow_rate_constant_while_the_lobe_rotates(cfg):
    # The lobe term integrates to zero over the square (odd in x and y at every phase), so with the
    # symmetric trapezoidal rule the flow rate equals U * w^2 at every phase to round-off; the peak
    # moves with t*. The FEM's own P1 face weights follow the mesh's alternating diagonals, which are
    # not mirror-symmetric cell by cell: there the lobe leaves a residue of O(h^2) curvature terms,
    # 1.1e-6 of the flow on this inlet (bounded here by 1e-5).
    nodes = inlet.fem_inlet_nodes(cfg, dimension=3)
    times, vz = inlet.analytic_feed(nodes, 0.01, 0.5, 1.25, 8, 0.0195)
    w = cfg["geometry"]["chamber"]["side"]
    np.testing.assert_allclose(inlet.inlet_flow_rate(nodes, vz, cfg, dimension=3, rule="trapezoid"), 0.01 * w * w,
                               rtol=1e-9)
    np.testing.assert_allclose(inlet.inlet_flow_rate(nodes, vz, cfg, dimension=3), 0.01 * w * w, rtol=1e-5)
    peaks = np.arctan2(nodes[np.argmax(vz, axis=1), 1], nodes[np.argmax(vz, axis=1), 0])
    assert np.ptp(np.unwrap(peaks)) > np.pi  # the maximum travels around the axis


def test_uniform_feed_flow_rate_2d(cfg):
    nodes = inlet.fem_inlet_nodes(cfg, dimension=2)
    times, vz = inlet.uniform_feed(nodes, 0.012)
    q = inlet.inlet_flow_rate(nodes, vz, cfg, dimension=2)
    assert q[0] == pytest.approx(0.012 * cfg["geometry"]["chamber"]["side"], rel=1e-12)
    with pytest.raises(ValueError, match="uniform_velocity"):
        inlet.uniform_feed(nodes, 0.0)


def test_plane_strain_inlet_carries_the_3d_flow_per_roll_width(cfg):
    # Mass conservation across the dimension change: both integrals use the trapezoidal rule on the
    # same nodes, so  w_R * (flow of the 2-D inlet) = 3-D flow  holds to round-off, for every phase
    # of a feed that varies in x and y (the rotating analytic lobe).
    nodes3 = inlet.fem_inlet_nodes(cfg, dimension=3)
    times, vz = inlet.analytic_feed(nodes3, 0.01, 0.5, 1.25, 8, 0.0195)
    vz[:, nodes3[:, 0] > 0] *= 1.3                         # and not symmetric in x
    v2 = inlet.plane_strain_inlet_velocity(vz, cfg)
    ny = cfg["fem"]["mesh"]["inlet_ny"]
    assert v2.shape == (8, ny)
    q3 = inlet.inlet_flow_rate(nodes3, vz, cfg, dimension=3, rule="trapezoid")
    q2 = inlet.inlet_flow_rate(inlet.fem_inlet_nodes(cfg, dimension=2), v2, cfg, dimension=2)
    np.testing.assert_allclose(q2 * cfg["geometry"]["rolls"]["width"], q3, rtol=1e-12)
    # a uniform 3-D field becomes U W / w_R: the chamber taper concentrates the flow
    uniform = np.full((1, nodes3.shape[0]), 0.002)
    ratio = cfg["geometry"]["chamber"]["side"] / cfg["geometry"]["rolls"]["width"]
    np.testing.assert_allclose(inlet.plane_strain_inlet_velocity(uniform, cfg), 0.002 * ratio, rtol=1e-12)
    with pytest.raises(ValueError, match="inlet_nx"):
        inlet.plane_strain_inlet_velocity(uniform[:, :-1], cfg)
