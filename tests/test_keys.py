"""Keys bicubic regridding (Eqs. 13-14): exactness, convergence order, independent reference, policy."""
import numpy as np
import pytest

from workflow_scripts.bridge import keys


def grid(n_x, n_y, x0=-0.02, x1=0.02, y0=-0.015, y1=0.015):
    return np.linspace(x0, x1, n_x), np.linspace(y0, y1, n_y)


def field_on(f, x, y):
    xx, yy = np.meshgrid(x, y, indexing="xy")   # (ny, nx)
    return f(xx, yy)


def random_targets(x, y, n=400, seed=3):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(x[0], x[-1], n), rng.uniform(y[0], y[-1], n)])


def test_kernel_values_and_partition_of_unity():
    s = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
    # Eq. 14 by hand: u(0)=1, u(.5)=1.5/8-2.5/4+1, u(1)=0, u(1.5)=-.5*3.375+2.5*2.25-6+2, u(2)=0
    want = [1.0, 0.5625, 0.0, -0.0625, 0.0, 0.0]
    np.testing.assert_allclose(keys.keys_kernel(s), want, atol=1e-15)
    t = np.linspace(0, 1, 11)
    w = keys.keys_kernel(np.stack([1 + t, t, 1 - t, 2 - t]))
    np.testing.assert_allclose(w.sum(axis=0), 1.0, atol=1e-14)   # reproduces constants


def test_exact_on_quadratics_up_to_the_boundary():
    x, y = grid(9, 7)
    q = lambda X, Y: 3.0 + 40 * X - 25 * Y + 900 * X**2 - 700 * X * Y + 1200 * Y**2
    pts = np.vstack([random_targets(x, y), [[x[0], y[0]], [x[-1], y[-1]], [x[0], y[-1]]]])
    got = keys.bicubic(field_on(q, x, y), x[0], x[1] - x[0], y[0], y[1] - y[0], pts[:, 0], pts[:, 1])
    # Keys a=-1/2 with the c_-1 = 3c0-3c1+c2 end rule reproduces degree <= 2 exactly: round-off only
    np.testing.assert_allclose(got, q(pts[:, 0], pts[:, 1]), rtol=0, atol=1e-12)


def test_third_order_convergence_on_smooth_field():
    f = lambda X, Y: np.sin(90 * X + 0.3) * np.cos(70 * Y - 0.2) + 0.5 * np.exp(30 * X)
    errors = []
    for n in (11, 21, 41, 81):          # spacing halves each time
        x, y = grid(n, n)
        pts = random_targets(x, y, 2000)
        got = keys.bicubic(field_on(f, x, y), x[0], x[1] - x[0], y[0], y[1] - y[0], pts[:, 0], pts[:, 1])
        errors.append(np.max(np.abs(got - f(pts[:, 0], pts[:, 1]))))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    # Keys (1981): O(h^3) -> ratio 8 per halving in the asymptotic range; allow 6.5..10 for
    # pre-asymptotic wobble of the max-norm estimate on random points
    assert np.all(ratios[1:] > 6.5) and np.all(ratios[1:] < 10.0), ratios


def reference_16_point(c, x, y, px, py):
    """Direct Eq. 13/14 sum over the 16 nearest samples, written independently of keys.py:
    the boundary samples are built by explicit loops from c_-1 = 3c0 - 3c1 + c2."""
    def u(s):
        s = abs(s)
        if s <= 1:
            return 1.5 * s**3 - 2.5 * s**2 + 1
        if s <= 2:
            return -0.5 * s**3 + 2.5 * s**2 - 4 * s + 2
        return 0.0

    ny, nx = c.shape
    def sample(j, i):     # value with extrapolation at the edges, separable (x first, then y)
        def row(jj):
            if i == -1:
                return 3 * c[jj, 0] - 3 * c[jj, 1] + c[jj, 2]
            if i == nx:
                return 3 * c[jj, nx - 1] - 3 * c[jj, nx - 2] + c[jj, nx - 3]
            return c[jj, i]
        if j == -1:
            return 3 * row(0) - 3 * row(1) + row(2)
        if j == ny:
            return 3 * row(ny - 1) - 3 * row(ny - 2) + row(ny - 3)
        return row(j)

    hx, hy = x[1] - x[0], y[1] - y[0]
    out = []
    for qx, qy in zip(px, py):
        sx, sy = (qx - x[0]) / hx, (qy - y[0]) / hy
        kx, ky = min(int(np.floor(sx)), nx - 2), min(int(np.floor(sy)), ny - 2)
        total = 0.0
        for j in range(ky - 1, ky + 3):
            for i in range(kx - 1, kx + 3):
                total += sample(j, i) * u(sx - i) * u(sy - j)
        out.append(total)
    return np.array(out)


def test_agrees_with_direct_16_point_reference():
    x, y = grid(12, 8)
    c = np.random.default_rng(5).standard_normal((8, 12))    # rough data: no smoothness to hide behind
    pts = np.vstack([random_targets(x, y, 300), [[x[0], y[0]], [x[-1], y[-1]]]])
    got = keys.bicubic(c, x[0], x[1] - x[0], y[0], y[1] - y[0], pts[:, 0], pts[:, 1])
    np.testing.assert_allclose(got, reference_16_point(c, x, y, pts[:, 0], pts[:, 1]), rtol=0, atol=1e-12)


def test_interpolates_the_samples():
    x, y = grid(6, 5)
    c = np.random.default_rng(2).standard_normal((5, 6))
    xx, yy = np.meshgrid(x, y)
    got = keys.bicubic(c, x[0], x[1] - x[0], y[0], y[1] - y[0], xx.ravel(), yy.ravel())
    np.testing.assert_allclose(got, c.ravel(), atol=1e-13)   # u(0)=1, u(+-1)=u(+-2)=0


def test_outside_and_masked_policies():
    x, y = grid(8, 6)
    q = lambda X, Y: 0.01 + 0.2 * X - 0.1 * Y
    c = field_on(q, x, y)
    mask = np.zeros_like(c, bool)
    mask[2, 3] = True
    c_masked = np.where(mask, np.nan, c)
    inside = np.array([[0.001, 0.002], [x[3], y[2]]])
    outside = np.array([[x[-1] + 0.005, 0.0], [x[0] - 0.01, y[-1] + 0.01]])
    tgt = np.vstack([inside, outside])
    v, info = keys.regrid(c_masked[None], mask[None], x, y, tgt, "nearest_valid")
    assert info["n_outside"] == 2 and info["masked_source_nodes"] == [1]
    assert np.all(np.isfinite(v))
    # outside targets take the value at the clamped point (the field is linear -> exact there)
    np.testing.assert_allclose(v[0, 2:], q(np.clip(outside[:, 0], x[0], x[-1]),
                                           np.clip(outside[:, 1], y[0], y[-1])), atol=1e-14)
    # the masked node takes a neighbour's value: off by at most one spacing times the gradient
    assert abs(v[0, 1] - q(x[3], y[2])) <= 0.2 * (x[1] - x[0]) + 0.1 * (y[1] - y[0]) + 1e-15
    vz, _ = keys.regrid(c_masked[None], mask[None], x, y, tgt, "zero")
    assert np.all(vz[0, 2:] == 0.0)
    assert abs(vz[0, 1]) < 1e-15     # the masked node itself is a zero sample, u(0) = 1 (round-off)


def test_nan_refusals():
    x, y = grid(6, 6)
    c = np.ones((6, 6))
    c[1, 1] = np.nan
    with pytest.raises(ValueError, match="not masked"):
        keys.regrid(c[None], np.zeros((1, 6, 6), bool), x, y, np.zeros((1, 2)))
    with pytest.raises(ValueError, match="every CG node is masked"):
        keys.regrid(c[None], np.ones((1, 6, 6), bool), x, y, np.zeros((1, 2)))
    with pytest.raises(ValueError, match="NaN"):
        keys.bicubic(c, x[0], x[1] - x[0], y[0], y[1] - y[0], np.zeros(1), np.zeros(1))
