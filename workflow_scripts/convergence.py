"""Observed order of convergence from a refinement sequence (bench/bench_fem*_refinement.py)."""
import math


def observed_order(f1: float, f2: float, f3: float, ratio: float = 2.0) -> tuple[float, float]:
    """(order p, Richardson limit) from values on three meshes, each refined by ``ratio``.

    p = ln(|f1 - f2| / |f2 - f3|) / ln(ratio); limit = f3 - (f2 - f3) / (ratio^p - 1). A sequence
    that oscillates or stalls (differences of opposite sign, or zero) has no order: (nan, nan).
    """
    d12, d23 = f1 - f2, f2 - f3
    if d23 == 0 or d12 == 0 or (d12 / d23) <= 0:
        return float("nan"), float("nan")
    p = math.log(abs(d12 / d23)) / math.log(ratio)
    return p, f3 - d23 / (ratio ** p - 1.0)
