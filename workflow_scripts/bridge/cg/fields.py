"""Coarse-grained fields from particles (Mazor et al. 2018, Eqs. 6 and 8).

For nodes r_i and particles j the Lucy weights W_ij = φ(|r_i − r_j|; D) form a sparse
(nodes × particles) matrix built from a KD-tree (only pairs closer than D are stored); each field
is then one sparse mat-vec:

* mass density      ρ(r_i) = Σ_j m_j W_ij                 [kg/m³]   (Eq. 6 with q_j = m_j)
* momentum density  p(r_i) = Σ_j m_j v_j W_ij             [kg/(m² s)]
* velocity          v(r_i) = p(r_i) / ρ(r_i)              [m/s]     (Eq. 8)
* solid fraction    ν(r_i) = Σ_j (4/3 π a_j³) W_ij        [-]       (Eq. 6 with q_j = particle volume)
* solid volume flux q(r_i) = Σ_j V_j v_j W_ij             [m/s]     (V_j = 4/3 π a_j³; = p/ρ_s for one
                                                                     material density ρ_s)

q obeys ∂ν/∂t + ∇·q = 0 snapshot by snapshot, as p does for ρ, so its integral over a plane is the
kernel-smoothed rate at which particle volume crosses it; the velocity v = p/ρ is a ratio and
carries no such balance (docs/inlet_coupling.md).

A node with no particle within D has ρ = 0: its velocity is undefined, stored as NaN and flagged
in ``mask`` (never as a silent zero).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from workflow_scripts.bridge.cg.kernel import lucy_kernel


@dataclass
class CGFields:
    """Coarse-grained fields at n nodes. ``velocity`` is NaN exactly where ``mask`` is True."""

    density: np.ndarray         # (n,) kg/m³
    momentum: np.ndarray        # (n, 3) kg/(m² s)
    velocity: np.ndarray        # (n, 3) m/s, NaN where masked
    solid_fraction: np.ndarray  # (n,) -
    mask: np.ndarray            # (n,) bool, True = undefined (no particle within D)
    solid_flux: np.ndarray | None = None   # (n, 3) m/s, Σ V_j v_j W_ij; NaN without radii


def kernel_weight_matrix(nodes: np.ndarray, positions: np.ndarray, width: float,
                         node_tree: cKDTree | None = None) -> sp.csr_matrix:
    """Sparse (n_nodes × n_particles) matrix W_ij = φ(|r_i − r_j|; D) [1/m³] (Eq. 7).

    ``nodes`` (n, 3) and ``positions`` (m, 3) in m; ``node_tree`` may pass a prebuilt tree of the
    nodes (the grid is fixed while particles change every snapshot).
    """
    nodes = np.asarray(nodes, float)
    positions = np.asarray(positions, float)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"particle positions have shape {positions.shape}, expected (m, 3)")
    if not np.all(np.isfinite(positions)):
        raise ValueError("particle positions contain NaN/inf")
    n, m = len(nodes), len(positions)
    if m == 0:
        return sp.csr_matrix((n, 0))
    tree_nodes = node_tree if node_tree is not None else cKDTree(nodes)
    pairs = tree_nodes.sparse_distance_matrix(cKDTree(positions), width, output_type="ndarray")
    weights = lucy_kernel(pairs["v"], width)
    return sp.csr_matrix((weights, (pairs["i"], pairs["j"])), shape=(n, m))


def coarse_grain(weights: sp.spmatrix, mass: np.ndarray, velocity: np.ndarray,
                 radius: np.ndarray | None = None) -> CGFields:
    """Mass density, momentum density, velocity and solid fraction at the nodes (Eqs. 6, 8).

    ``weights`` from :func:`kernel_weight_matrix`; ``mass`` (m,) kg, ``velocity`` (m, 3) m/s,
    ``radius`` (m,) m gives the solid fraction; without it the solid fraction is NaN (unknown).
    """
    mass = np.asarray(mass, float)
    velocity = np.asarray(velocity, float).reshape(len(mass), 3)
    if np.any(~np.isfinite(mass)) or np.any(mass <= 0):
        raise ValueError("particle masses must be finite and > 0 kg")
    if not np.all(np.isfinite(velocity)):
        raise ValueError("particle velocities contain NaN/inf")
    density = weights @ mass
    momentum = weights @ (mass[:, None] * velocity)
    mask = ~(density > 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        vel = momentum / density[:, None]
    vel[mask] = np.nan
    if radius is not None:
        volume = 4.0 / 3.0 * np.pi * np.asarray(radius, float) ** 3
        solid = weights @ volume
        flux = weights @ (volume[:, None] * velocity)
    else:
        solid = np.full(len(density), np.nan)
        flux = np.full((len(density), 3), np.nan)
    return CGFields(density=density, momentum=momentum, velocity=vel, solid_fraction=solid, mask=mask,
                    solid_flux=flux)
