"""Coarse graining (Eqs. 6-8): kernel normalisation, mass conservation, exact velocity fields, masks."""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial import cKDTree

from workflow_scripts.bridge.cg import (
    PlaneGrid,
    coarse_grain,
    kernel_weight_matrix,
    lucy_kernel,
)

D = 0.00225   # m, Mazor's D = 2.5 r_P


def test_lucy_integrates_to_one():
    # ∫ φ dV = 4π ∫_0^D r² φ(r) dr = 1 analytically (Eq. 7); quad on a polynomial is exact to ~1e-16
    # in s = r/D so the integrand is O(1)
    val, err = quad(lambda s: 4 * np.pi * s * s * D**3 * lucy_kernel(s * D, D), 0.0, 1.0, epsabs=1e-14)
    assert abs(val - 1.0) < 1e-10


def test_lucy_support_and_shape():
    r = np.array([0.0, 0.5 * D, D, 1.0001 * D, 3 * D])
    phi = lucy_kernel(r, D)
    assert phi[0] == pytest.approx(105 / (16 * np.pi * D**3), rel=1e-14)
    assert phi[2] == 0.0 and phi[3] == 0.0 and phi[4] == 0.0       # compact support, continuous at D
    assert phi[1] == pytest.approx(105 / (16 * np.pi * D**3) * 2.5 * 0.125, rel=1e-14)
    with pytest.raises(ValueError, match="width"):
        lucy_kernel(r, 0.0)


def test_total_mass_on_fine_grid_equals_particle_mass():
    rng = np.random.default_rng(0)
    pos = rng.uniform(-0.004, 0.004, (60, 3))
    mass = rng.uniform(1e-6, 2e-6, 60)
    h = D / 8
    ax = np.arange(-0.004 - D - 2 * h, 0.004 + D + 2 * h, h)
    X, Y, Z = np.meshgrid(ax, ax, ax, indexing="ij")
    nodes = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    rho = kernel_weight_matrix(nodes, pos, D) @ mass
    # Riemann sum of a C² compact kernel: measured relative error 2e-5 at h = D/4, 7e-9 at h = D/8;
    # 1e-6 at D/8 leaves margin and still fails for a kernel off by a normalisation factor.
    assert abs(rho.sum() * h**3 / mass.sum() - 1.0) < 1e-6


def lattice_particles(grid, spacing, half_depth_layers, margin):
    """Cubic lattice containing every grid node, symmetric about z1: each interior node sees a
    point-symmetric neighbourhood, so a linear velocity field is recovered exactly (Eq. 8)."""
    ext = 0.5 * grid.side + margin
    k = np.arange(-int(ext / spacing), int(ext / spacing) + 1)
    zk = np.arange(-half_depth_layers, half_depth_layers + 1)
    X, Y, Z = np.meshgrid(k * spacing, k * spacing, grid.z + zk * spacing, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])


@pytest.fixture(scope="module")
def square_grid():
    # nx = ny so dx = dy; nodes at -l/2 + (i+1) dx lie on a lattice of spacing dx/2 centred on 0
    return PlaneGrid(nx=15, ny=15, side=0.016, z=0.15)


def test_uniform_translation_exact_for_any_arrangement(square_grid):
    rng = np.random.default_rng(7)
    n = 3000
    pos = np.column_stack([rng.uniform(-0.01, 0.01, n), rng.uniform(-0.01, 0.01, n),
                           rng.uniform(0.15 - 2 * D, 0.15 + 2 * D, n)])
    v0 = np.array([0.003, -0.002, 0.011])
    f = coarse_grain(kernel_weight_matrix(square_grid.nodes(), pos, D), rng.uniform(1, 2, n) * 1e-6,
                     np.tile(v0, (n, 1)), np.full(n, 9e-4))
    assert not f.mask.any()
    np.testing.assert_allclose(f.velocity, np.tile(v0, (len(f.velocity), 1)), rtol=1e-12, atol=0)  # round-off


def test_rigid_rotation_plus_translation_exact_on_symmetric_lattice(square_grid):
    h = square_grid.dx / 2
    pos = lattice_particles(square_grid, h, half_depth_layers=int(np.ceil(D / h)) + 1, margin=2 * D)
    omega = np.array([0.0, 0.0, 4.0])              # rad/s about the screw axis (48 rpm ~ 5 rad/s)
    omega_tilt = np.array([0.3, -0.2, 4.0])        # a general rigid motion is linear in r as well
    v_trans = np.array([0.001, 0.0, 0.01])
    nodes = square_grid.nodes()
    W = kernel_weight_matrix(nodes, pos, D)
    mass = np.full(len(pos), 5.3e-6)
    for w in (omega, omega_tilt):
        vel = v_trans + np.cross(w, pos)
        f = coarse_grain(W, mass, vel, np.full(len(pos), 9e-4))
        want = v_trans + np.cross(w, nodes)
        # symmetric neighbourhood -> weighted centroid = node exactly; only round-off remains
        # (|v| ~ 0.05 m/s, sums of ~1e2 terms): 1e-13 m/s
        np.testing.assert_allclose(f.velocity, want, rtol=0, atol=1e-13)


def test_undefined_nodes_masked_nan_never_zero(square_grid):
    rng = np.random.default_rng(3)
    n = 800
    pos = np.column_stack([rng.uniform(-0.01, -0.001, n), rng.uniform(-0.01, 0.01, n),
                           rng.uniform(0.15 - D, 0.15 + D, n)])   # particles only on the x < 0 side
    f = coarse_grain(kernel_weight_matrix(square_grid.nodes(), pos, D), np.full(n, 1e-6),
                     rng.standard_normal((n, 3)) * 0.01, np.full(n, 9e-4))
    dist, _ = cKDTree(pos).query(square_grid.nodes())
    np.testing.assert_array_equal(f.mask, dist >= D)     # independent brute check of "no particle within D"
    assert f.mask.any() and (~f.mask).any()
    assert np.all(np.isnan(f.velocity[f.mask])) and np.all(np.isfinite(f.velocity[~f.mask]))
    assert np.all(f.density[f.mask] == 0.0)              # ρ = 0 is a value; v there is NaN, not 0
    assert np.array_equal(np.isnan(f.velocity).any(axis=1), f.mask)


def test_solid_fraction_of_a_dense_lattice(square_grid):
    # simple cubic packing of touching spheres has solid fraction π/6; the CG estimate at interior
    # nodes is a lattice sum of the kernel, exact up to its sampling error (measured 7e-5 relative
    # at D/h = 4.5); 1e-3 fails for a wrong volume (e.g. diameter for radius) or normalisation
    h = square_grid.dx / 2
    pos = lattice_particles(square_grid, h, half_depth_layers=8, margin=2 * D)
    f = coarse_grain(kernel_weight_matrix(square_grid.nodes(), pos, D), np.full(len(pos), 1e-6),
                     np.zeros((len(pos), 3)), np.full(len(pos), h / 2))
    assert np.all(np.abs(f.solid_fraction / (np.pi / 6) - 1) < 1e-3)


def test_bad_particle_data_refused(square_grid):
    nodes = square_grid.nodes()
    with pytest.raises(ValueError, match="NaN"):
        kernel_weight_matrix(nodes, np.array([[0.0, np.nan, 0.15]]), D)
    W = kernel_weight_matrix(nodes, np.array([[0.0, 0.0, 0.15]]), D)
    with pytest.raises(ValueError, match="velocities"):
        coarse_grain(W, np.array([1e-6]), np.array([[np.nan, 0, 0]]))
    with pytest.raises(ValueError, match="masses"):
        coarse_grain(W, np.array([0.0]), np.zeros((1, 3)))


def test_grid_matches_paper_spacing():
    g = PlaneGrid(39, 25, 0.05, 0.15)
    assert g.dx == pytest.approx(0.00125) and g.dy == pytest.approx(0.05 / 26)   # Mazor §3.1
    assert g.x[0] == pytest.approx(-0.025 + 0.00125) and g.x[-1] == pytest.approx(0.025 - 0.00125)
    nodes = g.nodes()
    assert nodes.shape == (975, 3) and nodes[1, 0] > nodes[0, 0] and nodes[1, 1] == nodes[0, 1]  # x fastest
    with pytest.raises(ValueError, match="nx"):
        PlaneGrid(3, 25, 0.05, 0.15)


def test_quadratic_field_smoothing_bias_is_the_kernel_second_moment(square_grid):
    # For v_z = c x², Eq. 8 on a point-symmetric neighbourhood gives c (x_i² + σ²) with σ² the
    # kernel's second moment per axis: ∫ x² φ dV = (1/3) 4π ∫ r⁴ φ dr = D²/12 for the Lucy kernel
    # (∫_0^1 s⁴ (1 + 3s)(1 − s)³ ds = 1/105). This pins the O(D²) smoothing error of the CG.
    # On a lattice of spacing h = D/4.5 the lattice sum matches the integral to 4e-4 (measured;
    # 1e-4 at D/6.75, 2e-6 at D/9): rtol 2e-3, while a wrong moment (e.g. D²/10) is off by 20 %.
    h = square_grid.dx / 2
    pos = lattice_particles(square_grid, h, half_depth_layers=int(np.ceil(D / h)) + 1, margin=2 * D)
    c = 50.0                                                    # 1/(m s)
    vel = np.column_stack([np.zeros(len(pos)), np.zeros(len(pos)), c * pos[:, 0] ** 2])
    nodes = square_grid.nodes()
    f = coarse_grain(kernel_weight_matrix(nodes, pos, D), np.ones(len(pos)), vel)
    bias = f.velocity[:, 2] - c * nodes[:, 0] ** 2
    np.testing.assert_allclose(bias, c * D**2 / 12, rtol=2e-3)
