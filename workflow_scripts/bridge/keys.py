"""Keys bicubic convolution regridding (Mazor et al. 2018, §4, Eqs. 13-14; Keys 1981).

g(x) = Σ_k c_k u((x − x_k)/h)                                                    (Eq. 13)

u(s) = 3/2 |s|³ − 5/2 |s|² + 1            for |s| ≤ 1
       −1/2 |s|³ + 5/2 |s|² − 4 |s| + 2    for 1 < |s| ≤ 2                        (Eq. 14, a = −1/2)
       0                                   otherwise

Separable in 2-D: 4 samples along x, then 4 along y (16 per output point). At the grid ends the
missing samples come from Keys' boundary extrapolation c₋₁ = 3c₀ − 3c₁ + c₂ (and its mirror
c_N = 3c_{N−1} − 3c_{N−2} + c_{N−3}), which keeps third-order accuracy and reproduces quadratics
exactly up to the boundary.

Policy for target points the CG data do not cover (``regrid.outside_policy``; docs/method.md §5):

* ``nearest_valid`` — masked CG nodes (no particle within D) are first filled with the value of the
  nearest defined CG node (Euclidean distance in metres); target points outside the CG node
  rectangle take the interpolant's value at the nearest point of the rectangle (coordinates
  clamped), i.e. the velocity is continued at constant value across the wall band.
* ``zero`` — masked CG nodes count as 0 m/s and target points outside the rectangle get 0 m/s.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
from scipy.spatial import cKDTree

POLICIES = ("nearest_valid", "zero")


def keys_kernel(s: np.ndarray, a: float = -0.5) -> np.ndarray:
    """Keys cubic convolution kernel u(s) (Eq. 14 for a = −1/2); s in units of the grid spacing."""
    s = np.abs(np.asarray(s, float))
    s2, s3 = s * s, s * s * s
    inner = (a + 2.0) * s3 - (a + 3.0) * s2 + 1.0
    outer = a * s3 - 5.0 * a * s2 + 8.0 * a * s - 4.0 * a
    return np.where(s <= 1.0, inner, np.where(s <= 2.0, outer, 0.0))


def extend_keys_boundary(values: np.ndarray, axis: int) -> np.ndarray:
    """``values`` with one extrapolated sample added at each end of ``axis`` (Keys' boundary rule)."""
    v = np.moveaxis(np.asarray(values, float), axis, -1)
    if v.shape[-1] < 3:
        raise ValueError(f"Keys boundary extrapolation needs >= 3 samples along an axis, got {v.shape[-1]}")
    lo = 3.0 * v[..., 0] - 3.0 * v[..., 1] + v[..., 2]
    hi = 3.0 * v[..., -1] - 3.0 * v[..., -2] + v[..., -3]
    out = np.concatenate([lo[..., None], v, hi[..., None]], axis=-1)
    return np.moveaxis(out, -1, axis)


def stencil(coord: np.ndarray, origin: float, spacing: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices (into the boundary-extended axis) and Keys weights of the 4 samples around ``coord``.

    ``coord`` must lie in [origin, origin + (n − 1) spacing]. Returns (idx, w), each (len(coord), 4).
    """
    s = (np.asarray(coord, float) - origin) / spacing
    span = n - 1
    if np.any(s < -1e-9) or np.any(s > span + 1e-9):
        worst = float(np.max(np.maximum(-s, s - span)))
        raise ValueError(f"regrid target lies {worst * spacing:.3g} m outside the source grid "
                         f"[{origin}, {origin + span * spacing}] m: apply the outside policy first")
    s = np.clip(s, 0.0, span)
    k = np.clip(np.floor(s).astype(np.int64), 0, n - 2)
    t = s - k
    w = keys_kernel(np.stack([1.0 + t, t, 1.0 - t, 2.0 - t], axis=-1))
    idx = k[:, None] + np.arange(4)[None, :]   # extended index k..k+3 = original k-1..k+2
    return idx, w


def bicubic(values: np.ndarray, x0: float, dx: float, y0: float, dy: float,
            qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
    """Keys bicubic interpolation of ``values`` (..., ny, nx) on a uniform grid at points (qx, qy).

    The grid is x_i = x0 + i dx, y_j = y0 + j dy; returns (..., n_points). NaN in ``values`` are
    refused (masking is the caller's policy, see :func:`regrid`).
    """
    values = np.asarray(values, float)
    if not np.all(np.isfinite(values)):
        raise ValueError("bicubic source field contains NaN/inf: fill masked nodes first (outside policy)")
    ny, nx = values.shape[-2:]
    ext = extend_keys_boundary(extend_keys_boundary(values, -1), -2)
    ix, wx = stencil(np.ravel(qx), x0, dx, nx)
    iy, wy = stencil(np.ravel(qy), y0, dy, ny)
    patch = ext[..., iy[:, :, None], ix[:, None, :]]          # (..., n, 4, 4): [point, y, x]
    return np.einsum("...nba,nb,na->...n", patch, wy, wx)


def fill_masked_nearest(values: np.ndarray, mask: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``values`` (ny, nx) with masked nodes replaced by the nearest unmasked node's value."""
    mask = np.asarray(mask, bool)
    if not mask.any():
        return np.asarray(values, float).copy()
    if mask.all():
        raise ValueError("every CG node is masked (no particle within D of any node): nothing to regrid")
    xx, yy = np.meshgrid(x, y, indexing="xy")
    pts = np.column_stack([xx.ravel(), yy.ravel()])
    flat_mask = mask.ravel()
    tree = cKDTree(pts[~flat_mask])
    _, nearest = tree.query(pts[flat_mask])
    out = np.asarray(values, float).ravel().copy()
    out[flat_mask] = out[~flat_mask][nearest]
    return out.reshape(mask.shape)


def regrid(values: np.ndarray, mask: np.ndarray, x: np.ndarray, y: np.ndarray, targets: np.ndarray,
           policy: str = "nearest_valid") -> tuple[np.ndarray, dict]:
    """CG field(s) ``values`` (n_phases, ny, nx) with ``mask`` (same shape, True = undefined) onto
    ``targets`` (n, 2) of (x, y) [m] with Keys bicubic interpolation and the stated outside policy.

    Returns (values at targets (n_phases, n), info) where info counts the outside targets and the
    masked source nodes per phase. The result is finite everywhere or an error is raised.
    """
    if policy not in POLICIES:
        raise ValueError(f"regrid.outside_policy = {policy!r}: must be one of {POLICIES}")
    values = np.asarray(values, float)
    squeeze = values.ndim == 2
    values = values[None] if squeeze else values
    mask = np.broadcast_to(np.asarray(mask, bool), values.shape)
    x, y = np.asarray(x, float), np.asarray(y, float)
    dx, dy = float(x[1] - x[0]), float(y[1] - y[0])
    if not (np.allclose(np.diff(x), dx, rtol=1e-9) and np.allclose(np.diff(y), dy, rtol=1e-9)):
        raise ValueError("CG grid is not uniformly spaced: Keys convolution needs equal spacing")
    nan_unmasked = ~np.isfinite(values) & ~mask
    if nan_unmasked.any():
        raise ValueError(f"{int(nan_unmasked.sum())} CG values are NaN/inf but not masked")
    targets = np.asarray(targets, float)
    tx, ty = targets[:, 0], targets[:, 1]
    tol = 1e-9 * max(abs(dx), abs(dy))
    outside = ((tx < x[0] - tol) | (tx > x[-1] + tol) | (ty < y[0] - tol) | (ty > y[-1] + tol))
    cx, cy = np.clip(tx, x[0], x[-1]), np.clip(ty, y[0], y[-1])
    if policy == "nearest_valid":
        filled = np.stack([fill_masked_nearest(v, m, x, y) for v, m in zip(values, mask)])
    else:
        filled = np.where(mask, 0.0, values)
    out = bicubic(filled, x[0], dx, y[0], dy, cx, cy)
    if policy == "zero":
        out[..., outside] = 0.0
    if not np.all(np.isfinite(out)):
        raise ValueError("regridded field has NaN/inf")
    info = {"policy": policy, "n_targets": int(len(targets)), "n_outside": int(outside.sum()),
            "masked_source_nodes": [int(m.sum()) for m in mask]}
    return (out[0] if squeeze else out), info


def regrid_metadata(policy: str) -> Mapping[str, str]:
    """Human-readable statement of the policy, written next to the data."""
    text = {
        "nearest_valid": "masked CG nodes filled from the nearest defined CG node; targets outside the CG "
                         "node rectangle take the value at the nearest point of the rectangle",
        "zero": "masked CG nodes and targets outside the CG node rectangle are 0 m/s",
    }
    return {"policy": policy, "policy_text": text[policy]}
