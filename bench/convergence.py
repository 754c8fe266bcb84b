"""Observed order of convergence from a refinement sequence (bench/bench_fem*_refinement.py)."""
import math


def observed_order(f1: float, f2: float, f3: float, ratio: float = 2.0,
                   ratio23: float | None = None) -> tuple[float, float]:
    """(order p, Richardson limit) from values on three meshes, each refined by ``ratio``.

    p = ln(|f1 - f2| / |f2 - f3|) / ln(ratio); limit = f3 - (f2 - f3) / (ratio^p - 1). A sequence
    that oscillates or stalls (differences of opposite sign, or zero) has no order: (nan, nan).
    ``ratio23``: the refinement ratio from mesh 2 to mesh 3 when it differs from ``ratio`` (mesh 1 to
    2): p solves (f1 - f2) / (f2 - f3) = r23^p (r12^p - 1) / (r23^p - 1), the model f = f_lim + C h^p
    on the three cell sizes (Celik et al., J. Fluids Eng. 130 (2008) 078001), in -20 < p < 20.
    """
    d12, d23 = f1 - f2, f2 - f3
    if d23 == 0 or d12 == 0 or (d12 / d23) <= 0:
        return float("nan"), float("nan")
    if ratio23 is None or math.isclose(ratio23, ratio, rel_tol=1e-12):
        p = math.log(abs(d12 / d23)) / math.log(ratio)
        return p, f3 - d23 / (ratio ** p - 1.0)
    r12, r23, target = float(ratio), float(ratio23), math.log(d12 / d23)

    def g(p: float) -> float:   # ln of the model's difference ratio minus the measured one
        if abs(p) < 1e-9:
            return math.log(math.log(r12) / math.log(r23)) - target
        return p * math.log(r23) + math.log((r12 ** p - 1.0) / (r23 ** p - 1.0)) - target

    lo, hi = -20.0, 20.0
    if g(lo) * g(hi) > 0:
        return float("nan"), float("nan")
    for _ in range(200):   # bisection (g increases with p)
        mid = 0.5 * (lo + hi)
        if g(lo) * g(mid) <= 0:
            hi = mid
        else:
            lo = mid
    p = 0.5 * (lo + hi)
    return p, f3 - d23 / (r23 ** p - 1.0)


def apparent_order(f1: float, f2: float, f3: float, ratio: float = 2.0,
                   ratio23: float | None = None) -> tuple[float, str]:
    """(apparent order p, "monotone" | "oscillatory" | "stalled") from values on three meshes,
    coarse to fine.

    Celik et al. 2008 (J. Fluids Eng. 130, 078001, Eqs. 3a-3c), s = sign((f1 - f2) / (f2 - f3)):
    p = (ln|(f1 - f2) / (f2 - f3)| + q(p)) / ln r23,  q(p) = ln((r23^p - s) / (r12^p - s)).
    For s = +1 this is :func:`observed_order`'s p. For s = -1 it is the p of the alternating model
    f_i = f_lim + C (-1)^i h_i^p, i.e. how fast the oscillation shrinks (solved by fixed-point
    iteration; q changes slowly with p). Celik reports it with the flag: an oscillating sequence has
    no Richardson limit and its p is not an asymptotic rate. p < 0: the differences grow.
    """
    d12, d23 = f1 - f2, f2 - f3
    if d12 == 0 or d23 == 0:
        return float("nan"), "stalled"
    if d12 / d23 > 0:
        return observed_order(f1, f2, f3, ratio, ratio23)[0], "monotone"
    r12 = float(ratio)
    r23 = float(ratio) if ratio23 is None else float(ratio23)
    base = math.log(abs(d12 / d23))
    p = base / math.log(r23)
    for _ in range(500):
        new = (base + math.log((r23 ** p + 1.0) / (r12 ** p + 1.0))) / math.log(r23)
        if abs(new - p) < 1e-13:
            return new, "oscillatory"
        p = new
    return float("nan"), "oscillatory"
