"""The coarse-graining node grid on the inlet plane z = z1 (Mazor et al. 2018, §3.1, Eq. 10).

NX × NY nodes over a square of side l centred on the screw axis (x = y = 0), spacing
dx = l/(NX + 1), dy = l/(NY + 1): the nodes sit at x_i = −l/2 + (i + 1) dx, i = 0 … NX − 1, so the
square's edges themselves carry no node (paper: NX = 39, NY = 25, l = 5 cm, dx = 0.125 cm,
dy ≈ 0.192 cm). Arrays over the grid are shaped (NY, NX) (row = y, column = x; x fastest when
flattened), the same ordering as the FEM inlet nodes.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

# One definition of D and r_max for the whole workflow (config checks, DEM slab, CG): validation.py.
from workflow_scripts.common.validation import cg_width, particle_radius_range  # noqa: E402,F401


@dataclass(frozen=True)
class PlaneGrid:
    """NX × NY node grid of side ``side`` [m] on the plane z = ``z`` [m], centred on x = y = 0."""

    nx: int
    ny: int
    side: float
    z: float

    def __post_init__(self):
        for name in ("nx", "ny"):
            v = getattr(self, name)
            if int(v) != v or v < 4:
                raise ValueError(f"coarse_graining.{name} = {v}: must be an integer >= 4 "
                                 "(the bicubic regrid needs 4 nodes per direction)")
        if not (np.isfinite(self.side) and self.side > 0):
            raise ValueError(f"coarse_graining.side = {self.side} m: must be > 0")

    @classmethod
    def from_config(cls, cfg: Mapping) -> "PlaneGrid":
        cg = cfg["coarse_graining"]
        return cls(int(cg["nx"]), int(cg["ny"]), float(cg["side"]),
                   float(cfg["geometry"]["stations"]["z1"]))

    @property
    def dx(self) -> float:
        """Node spacing along x, l/(NX + 1) [m]."""
        return self.side / (self.nx + 1)

    @property
    def dy(self) -> float:
        """Node spacing along y, l/(NY + 1) [m]."""
        return self.side / (self.ny + 1)

    @property
    def x(self) -> np.ndarray:
        """(NX,) node x coordinates [m]."""
        return -0.5 * self.side + self.dx * np.arange(1, self.nx + 1)

    @property
    def y(self) -> np.ndarray:
        """(NY,) node y coordinates [m]."""
        return -0.5 * self.side + self.dy * np.arange(1, self.ny + 1)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ny, self.nx)

    def nodes(self) -> np.ndarray:
        """(NY·NX, 3) node positions [m], x fastest."""
        xx, yy = np.meshgrid(self.x, self.y, indexing="xy")
        return np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, self.z)])

    def metadata(self) -> dict:
        return {"nx": self.nx, "ny": self.ny, "side": self.side, "z": self.z,
                "dx": self.dx, "dy": self.dy, "x0": float(self.x[0]), "y0": float(self.y[0])}
