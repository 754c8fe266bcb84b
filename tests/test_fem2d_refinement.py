"""The mesh-refinement study's arithmetic (bench/bench_fem2d_refinement.py, docs/method.md §9).

Pure Python, no tools: the observed order and the Richardson limit the benchmark reports are checked
on sequences with a known order and limit. The benchmark itself (three meshes, minutes) is not run
in CI; its coarsest level is the mesh of tests/test_fem2d_steady.py (11 inlet nodes, 16 roll-arc
segments), which CI runs.
"""
import math

import numpy as np
import pytest
from convergence import apparent_order, observed_order


@pytest.mark.parametrize("order", [1.0, 1.5, 2.0])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_observed_order_and_limit_of_a_power_law_sequence(order, sign):
    # f(h) = L + C h^p on h = 1, 1/2, 1/4: the three-level formulas are exact (round-off only)
    limit, c = 19.9e6, sign * 3.1e5
    f = [limit + c * h ** order for h in (1.0, 0.5, 0.25)]
    p, lim = observed_order(*f)
    assert p == pytest.approx(order, rel=1e-9)
    assert lim == pytest.approx(limit, rel=1e-12)


def test_oscillating_or_stalled_sequences_have_no_order():
    # differences of opposite sign (oscillatory convergence) or a zero difference: no order, NaN
    obs = observed_order
    assert all(math.isnan(v) for v in obs(1.0, 2.0, 1.5))
    assert all(math.isnan(v) for v in obs(1.0, 1.0, 1.0))


@pytest.mark.parametrize("order", [0.8, 1.0, 2.0])
@pytest.mark.parametrize("ratios", [(1.5, 1.2), (1.205, 1.245)])
def test_observed_order_with_unequal_refinement_ratios(order, ratios):
    # f(h) = L + C h^p on h = 1, 1/r12, 1/(r12 r23) (the 3-D study's explicit meshes,
    # bench/bench_fem3d_refinement.py --mesh): order and limit recovered to the bisection's precision
    r12, r23 = ratios
    limit, c = 0.5678, -0.02
    f = [limit + c * h ** order for h in (1.0, 1.0 / r12, 1.0 / (r12 * r23))]
    p, lim = observed_order(*f, ratio=r12, ratio23=r23)
    assert p == pytest.approx(order, rel=1e-9)
    assert lim == pytest.approx(limit, rel=1e-9)
    assert observed_order(*f[:2], f[2], ratio=r12, ratio23=r12)[0] != pytest.approx(order, rel=1e-3)


@pytest.mark.parametrize("r12, r23", [(2.0, 2.0), (1.5, 1.507)])
def test_apparent_order_of_an_oscillating_power_law(r12, r23):
    # f_i = L + C (-1)^i h_i^p on h = 1, 1/r12, 1/(r12 r23): Celik's s = -1 formula returns p exactly
    h = np.array([1.0, 1.0 / r12, 1.0 / (r12 * r23)])
    f = 0.57 + 0.01 * np.array([-1.0, 1.0, -1.0]) * h ** 2.0
    p, kind = apparent_order(*f, ratio=r12, ratio23=r23)
    assert kind == "oscillatory" and p == pytest.approx(2.0, rel=1e-9)
    # a monotone power law gives observed_order's p
    g = 0.57 + 0.01 * h ** 1.5
    p, kind = apparent_order(*g, ratio=r12, ratio23=r23)
    assert kind == "monotone" and p == pytest.approx(observed_order(*g, ratio=r12, ratio23=r23)[0], rel=1e-9)
    assert p == pytest.approx(1.5, rel=1e-9)
