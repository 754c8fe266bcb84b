"""The 3-D elastoplastic FEM's development case (freefem/fem/three_d/elastoplastic3d.edp, run by
bench/bench_dpc3d.py): the uniform-feed-dpc nip across the roll width between the cheek plates.

With frictionless cheek plates (the multiplier holds only u_x = 0 there) every section across the
width deforms in plane strain, so the 3-D steady state must be the plane-strain model's on the same
section mesh: the same gap density (the two differ only by the tetrahedral against the triangular
discretisation of the section), the same across the whole width, and mass out = mass in.
"""
import shutil

import pytest

from workflow_scripts.fem.plane_strain import run_fem2d


def needs_freefem(test):
    test = pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")(test)
    return pytest.mark.tool(test)


MESH = (7, 10)   # the section: inlet_ny x roll-arc segments (union jack in plane strain); ~50 s
NX = 3           # vertices across the roll width: two cells


@pytest.fixture(scope="module")
def frictionless_cheeks(tmp_path_factory):
    from bench_dpc3d import bench_config, make_inlet, run3d

    tmp = tmp_path_factory.mktemp("dpc3d")
    cfg = bench_config(MESH)
    s3 = run3d(tmp / "3d", cfg, NX, mu_cheek=0.0)
    s2 = run_fem2d(cfg, make_inlet(tmp / "2d", cfg), tmp / "2d" / "fem")
    return cfg, s3, s2


@needs_freefem
def test_3d_run_is_steady_and_conserves_mass(frictionless_cheeks):
    """Steady by the plane-strain model's criteria: mass out = mass in within fem.dpc.steady_tolerance."""
    cfg, s3, _ = frictionless_cheeks
    assert s3["steady"] == 1
    assert s3["mass_imbalance"] < float(cfg["fem"]["dpc"]["steady_tolerance"])


@needs_freefem
def test_frictionless_cheeks_give_the_plane_strain_ribbon(frictionless_cheeks):
    """The gap density equals the plane-strain model's and is uniform across the width, both to
    0.2 %: below the plane-strain gap density's own mesh error on this section (0.17 % already on the
    finer 9 x 12: 0.5593 against a Richardson limit of 0.5584, docs/decisions.md), which bounds what
    the tetrahedral and the triangular discretisations of the section may differ by. The gap
    pressure, whose plane-strain mesh error is about 6 % on 9 x 12 (15.6 MPa against a limit of
    14.7 MPa) and larger on this section, agrees within 6 %."""
    _, s3, s2 = frictionless_cheeks
    assert s3["gap_density"] == pytest.approx(s2["gap_density"], rel=2e-3)
    assert s3["gap_density_range_across_width"] < 2e-3 * s3["gap_density"]
    assert s3["gap_pressure"] == pytest.approx(s2["gap_pressure_Pa"], rel=0.06)
