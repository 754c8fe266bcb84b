"""The coarse-graining node grid on the inlet plane z = z1 (Mazor et al. 2018, §3.1, Eq. 10).

NX × NY nodes over a square of side l centred on the screw axis (x = y = 0), spacing
dx = l/(NX + 1), dy = l/(NY + 1): the nodes sit at x_i = −l/2 + (i + 1) dx, i = 0 … NX − 1, so the
square's edges themselves carry no node (paper: NX = 39, NY = 25, l = 5 cm, dx = 0.125 cm,
dy ≈ 0.192 cm). Arrays over the grid are shaped (NY, NX) (row = y, column = x; x fastest when
flattened), the same ordering as the FEM inlet nodes.

Layout ``section`` (``coarse_graining.grid``; used with the mirror wall correction,
:mod:`.walls`): NX × NY cell-centred nodes over the whole chamber section of side w
(``geometry.chamber.side``): dx = w/NX, x_i = −w/2 + (i + ½) dx, so the cells tile the section and
the outermost nodes sit half a cell off the walls; the midpoint sum Σ q_i dx dy is then the
integral over the section. ``coarse_graining.side`` is not used by this layout.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

# One definition of D and r_max for the whole workflow (config checks, DEM slab, CG): validation.py.
from workflow_scripts.common.validation import cg_width, particle_radius_range  # noqa: E402,F401

GRID_LAYOUTS = ("eq10", "section")


@dataclass(frozen=True)
class PlaneGrid:
    """NX × NY node grid of side ``side`` [m] on the plane z = ``z`` [m], centred on x = y = 0.

    ``layout`` "eq10": the paper's nodes, l/(N + 1) apart with no node on the square's edge;
    "section": cell-centred, side/N apart, half a spacing off the edges (``side`` = the chamber's w).
    """

    nx: int
    ny: int
    side: float
    z: float
    layout: str = "eq10"

    def __post_init__(self):
        for name in ("nx", "ny"):
            v = getattr(self, name)
            if int(v) != v or v < 4:
                raise ValueError(f"coarse_graining.{name} = {v}: must be an integer >= 4 "
                                 "(the bicubic regrid needs 4 nodes per direction)")
        if not (np.isfinite(self.side) and self.side > 0):
            raise ValueError(f"coarse_graining.side = {self.side} m: must be > 0")
        if self.layout not in GRID_LAYOUTS:
            raise ValueError(f"coarse_graining.grid = {self.layout!r}: must be one of {GRID_LAYOUTS}")

    @classmethod
    def from_config(cls, cfg: Mapping) -> "PlaneGrid":
        cg = cfg["coarse_graining"]
        layout = cg["grid"]
        side = float(cfg["geometry"]["chamber"]["side"]) if layout == "section" else float(cg["side"])
        return cls(int(cg["nx"]), int(cg["ny"]), side, float(cfg["geometry"]["stations"]["z1"]), layout)

    def _offset(self) -> float:
        return 0.5 if self.layout == "section" else 1.0

    @property
    def dx(self) -> float:
        """Node spacing along x [m]: l/(NX + 1) (eq10) or w/NX (section)."""
        return self.side / (self.nx + (0 if self.layout == "section" else 1))

    @property
    def dy(self) -> float:
        """Node spacing along y [m]: l/(NY + 1) (eq10) or w/NY (section)."""
        return self.side / (self.ny + (0 if self.layout == "section" else 1))

    @property
    def x(self) -> np.ndarray:
        """(NX,) node x coordinates [m]."""
        return -0.5 * self.side + self.dx * (np.arange(self.nx) + self._offset())

    @property
    def y(self) -> np.ndarray:
        """(NY,) node y coordinates [m]."""
        return -0.5 * self.side + self.dy * (np.arange(self.ny) + self._offset())

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ny, self.nx)

    def nodes(self) -> np.ndarray:
        """(NY·NX, 3) node positions [m], x fastest."""
        xx, yy = np.meshgrid(self.x, self.y, indexing="xy")
        return np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, self.z)])

    def metadata(self) -> dict:
        return {"nx": self.nx, "ny": self.ny, "side": self.side, "z": self.z, "layout": self.layout,
                "dx": self.dx, "dy": self.dy, "x0": float(self.x[0]), "y0": float(self.y[0])}
