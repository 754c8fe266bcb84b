"""Coarse graining of DEM particle data (Mazor et al. 2018, §2.5 and §3.1, Eqs. 6-8, 10).

Split as in MercuryCG: :mod:`.kernel` (the Lucy smoothing function), :mod:`.grid` (the plane
node grid at z1 and its Eq. 10 admissibility), :mod:`.walls` (mirror-particle wall correction) and
:mod:`.fields` (mass density, momentum density
and velocity from a sparse kernel-weight matrix).
"""
from workflow_scripts.bridge.cg.fields import (
    CGFields,
    coarse_grain,
    kernel_weight_matrix,
)
from workflow_scripts.bridge.cg.grid import PlaneGrid, cg_width
from workflow_scripts.bridge.cg.kernel import lucy_kernel
from workflow_scripts.bridge.cg.walls import WALL_CORRECTIONS, lucy_marginal, with_mirror_images

__all__ = ["lucy_kernel", "PlaneGrid", "cg_width", "CGFields", "kernel_weight_matrix", "coarse_grain",
           "WALL_CORRECTIONS", "lucy_marginal", "with_mirror_images"]
