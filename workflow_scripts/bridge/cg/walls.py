"""Wall correction of the coarse-grained fields on the z1 plane: mirror particles.

The Lucy kernel of a particle within D of a wall extends across it, so the CG density, solid fraction
and flux measured near a wall lack the weight that falls beyond it: half of the bulk value on the
wall, a quarter in a corner, 25 % at 0.2 D, 1.6 % at 0.6 D (3-D Lucy, the fraction of φ beyond a
plane). Mirror particles put that weight back (the image method, equivalent for a symmetric kernel
to folding the ghost nodes beyond a face onto their mirror nodes, as MercuryDPM's fstatistics
``-mirrorAtDomainBoundary`` does):

* every particle within D of a wall plane gets an image reflected across it, with the same mass,
  volume and tangential velocity and the normal velocity reversed;
* a particle within D of two perpendicular walls (a corner) also gets the double image reflected
  across both.

Because D < w/2, a particle is near at most one wall per direction, and the kernel weight of a
particle and its images inside the section integrates to the 1-D marginal ψ(z1 − z_j) exactly:
Σ_i q_i A_i over the cell-centred section grid is Σ_j V_j v_z,j ψ(z1 − z_j) up to the midpoint rule.

The walls are the chamber's section at z1: |x| = |y| = w/2 (``geometry.chamber.side``). DECISION:
the mirror planes are vertical, the walls' trace on z1. The side walls (x) taper towards the rolls
(geometry.machine: slope (w − w_R)/(2 (z2 − z1)), 0.73 for the Komarek chamber), so the particles a
D above z1 see a side wall up to 0.73 D further in; the vertical mirror keeps the plane integral
exact (it is what conservation through z1 needs) and corrects the near-wall profile to first order.
"""
from __future__ import annotations

import numpy as np

WALL_CORRECTIONS = ("none", "mirror")


def mirror_images(positions: np.ndarray, velocities: np.ndarray, half_x: float, half_y: float,
                  width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Images of the particles within ``width`` of the walls x = ±half_x, y = ±half_y [m].

    Returns (image positions (k, 3), image velocities (k, 3), source index (k,) into the particles)
    so any per-particle quantity q_j is extended as ``q[index]``. Particles outside the section
    (|x| > half_x or |y| > half_y) get no image.
    """
    p = np.asarray(positions, float)
    v = np.asarray(velocities, float)
    if not (width < half_x and width < half_y):
        raise ValueError(f"mirror wall correction: D = {width} m must be < the section's half sides "
                         f"({half_x}, {half_y}) m")
    inside = (np.abs(p[:, 0]) <= half_x) & (np.abs(p[:, 1]) <= half_y)
    near_x = inside & (np.abs(p[:, 0]) > half_x - width)
    near_y = inside & (np.abs(p[:, 1]) > half_y - width)
    sx = np.sign(p[:, 0])
    sy = np.sign(p[:, 1])
    out_p, out_v, out_i = [], [], []
    for sel, fx, fy in ((near_x, True, False), (near_y, False, True), (near_x & near_y, True, True)):
        idx = np.flatnonzero(sel)
        q, w = p[idx].copy(), v[idx].copy()
        if fx:
            q[:, 0] = 2.0 * half_x * sx[idx] - q[:, 0]
            w[:, 0] = -w[:, 0]
        if fy:
            q[:, 1] = 2.0 * half_y * sy[idx] - q[:, 1]
            w[:, 1] = -w[:, 1]
        out_p.append(q)
        out_v.append(w)
        out_i.append(idx)
    return np.concatenate(out_p), np.concatenate(out_v), np.concatenate(out_i)


def with_mirror_images(positions: np.ndarray, velocities: np.ndarray, mass: np.ndarray, radius: np.ndarray,
                       half_x: float, half_y: float, width: float):
    """(positions, velocities, mass, radius) of the particles followed by their mirror images."""
    ip, iv, idx = mirror_images(positions, velocities, half_x, half_y, width)
    return (np.concatenate([np.asarray(positions, float), ip]), np.concatenate([np.asarray(velocities, float), iv]),
            np.concatenate([np.asarray(mass, float), np.asarray(mass, float)[idx]]),
            np.concatenate([np.asarray(radius, float), np.asarray(radius, float)[idx]]))


def lucy_marginal(s: np.ndarray, width: float) -> np.ndarray:
    """ψ(s) = ∫∫ φ(√(s² + ρ²); D) dA over a plane at distance s [1/m]: the 1-D marginal of the 3-D
    Lucy kernel, (105/(8D)) [1/10 − F(|s|/D)] with F(u) = u²/2 − 3u⁴/2 + 8u⁵/5 − u⁶/2; ∫ψ ds = 1."""
    u = np.minimum(np.abs(np.asarray(s, float)) / width, 1.0)
    f = u**2 / 2 - 1.5 * u**4 + 1.6 * u**5 - 0.5 * u**6
    return 105.0 / (8.0 * width) * (0.1 - f)
