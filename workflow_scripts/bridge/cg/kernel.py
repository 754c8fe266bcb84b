"""The Lucy coarse-graining function in 3-D (Mazor et al. 2018, Eq. 7)."""
from __future__ import annotations

import numpy as np


def lucy_kernel(distance: np.ndarray, width: float) -> np.ndarray:
    """Lucy polynomial φ(r; D) = 105/(16 π D³) (1 + 3 r/D)(1 − r/D)³ for r ≤ D, else 0 (Eq. 7).

    Parameters
    ----------
    distance : array of r = |r − r_j| [m], r ≥ 0.
    width : D, the coarse-graining width [m], > 0.

    Returns
    -------
    φ [1/m³], same shape as ``distance``; ∫ φ dV = 1 over R³.
    """
    if not (np.isfinite(width) and width > 0):
        raise ValueError(f"coarse-graining width D = {width} m: must be finite and > 0")
    s = np.asarray(distance, dtype=float) / width
    inside = s <= 1.0
    s = np.where(inside, s, 1.0)
    return np.where(inside, 105.0 / (16.0 * np.pi * width**3) * (1.0 + 3.0 * s) * (1.0 - s) ** 3, 0.0)
