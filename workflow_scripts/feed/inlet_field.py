"""The FEM inlet: its node set, the inlet-velocity file, and the feeds that need no DEM.

One definition of the inlet node set serves the regrid stage (DEM feed), the feed stage (uniform,
analytic and file feeds) and the FEM mesh, so their nodes coincide (docs/method.md §5).

Inlet (docs/method.md §1, §6): the plane z = z1 (screw tip), over the chamber section there, the square
|x|, |y| <= w/2 with w = geometry.chamber.side. The nodes are a structured grid of
fem.mesh.inlet_nx x fem.mesh.inlet_ny points, uniformly spaced with the boundary included,
x fastest (node k = j*nx + i). In plane strain (fem.dimension = 2) they are inlet_ny points along y
at x = 0.

File format ``inlet_velocity.txt`` (whitespace-separated numbers, read by FreeFEM's ifstream)::

    n_phases n_nodes period          # period in s (= screw period T_S)
    x_0 y_0                          # n_nodes lines, m
    ...
    t_0                              # phase time in [0, period), s
    vz_0                             # n_nodes lines, axial velocity in m/s, positive into the domain
    ...
    t_1
    ...

Only the axial component is prescribed (docs/method.md §6: fixing the tangential components forces
compaction in the inlet corners). Metadata goes to a JSON sidecar ``inlet_velocity.json``.
"""

import json
import math
from pathlib import Path
from typing import Mapping

import numpy as np

from workflow_scripts.common.atomic import write_atomic, write_text_atomic


def screw_period(cfg: Mapping) -> float:
    """Screw period T_S = 60 / screw_rpm [s] (48 rpm -> 1.25 s)."""
    return 60.0 / float(cfg["operation"]["screw_rpm"])


def inlet_rectangle(cfg: Mapping) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the FEM inlet at z1 [m]: the chamber square of side w."""
    half = 0.5 * float(cfg["geometry"]["chamber"]["side"])
    return (-half, half, -half, half)


def fem_inlet_nodes(cfg: Mapping, dimension: int | None = None) -> np.ndarray:
    """FEM inlet nodes (n, 2) as (x, y) [m]; x fastest. ``dimension`` defaults to fem.dimension."""
    dim = int(cfg["fem"]["dimension"] if dimension is None else dimension)
    x0, x1, y0, y1 = inlet_rectangle(cfg)
    ny = int(cfg["fem"]["mesh"]["inlet_ny"])
    y = np.linspace(y0, y1, ny)
    if dim == 2:
        return np.column_stack([np.zeros(ny), y])
    if dim != 3:
        raise ValueError(f"fem.dimension = {dim}: must be 2 or 3")
    nx = int(cfg["fem"]["mesh"]["inlet_nx"])
    xx, yy = np.meshgrid(np.linspace(x0, x1, nx), y, indexing="xy")  # rows = y, columns = x
    return np.column_stack([xx.ravel(), yy.ravel()])


def inlet_area(cfg: Mapping, dimension: int | None = None) -> float:
    """Inlet area [m^2] in 3-D, or inlet height [m] (area per metre of width) in plane strain."""
    dim = int(cfg["fem"]["dimension"] if dimension is None else dimension)
    x0, x1, y0, y1 = inlet_rectangle(cfg)
    return (y1 - y0) * ((x1 - x0) if dim == 3 else 1.0)


def _trapezoid_weights(n: int, length: float) -> np.ndarray:
    h = length / (n - 1)
    w = np.full(n, h)
    w[[0, -1]] = 0.5 * h
    return w


def inlet_face_weights(cfg: Mapping, dimension: int | None = None, rule: str = "trapezoid") -> np.ndarray:
    """Nodal weights a_k [m²] (3-D) or [m] (2-D) of the inlet face, Σ_k a_k v_k = ∫ v dA, on
    :func:`fem_inlet_nodes` (x fastest).

    ``rule`` "trapezoid": the tensor trapezoidal rule of :func:`inlet_flow_rate` (the a-priori mass
    balance's quadrature). "fem": ∫_Γ N_k dA for the P1 hat functions of the FEM's own inlet face
    (3-D: freefem/fem/three_d/mesh.idp, cube(..., flags = 5), whose face cells are split along
    diagonals alternating with the cell parity (i + j): even cells from (i+1, j) to (i, j+1), odd
    ones from (i, j) to (i+1, j+1); each triangle gives a third of its area to each vertex, checked
    against FreeFEM's int2d in tests/test_inlet_coupling.py). In plane strain both rules are the
    trapezoidal rule along y (P1 on a line).
    """
    if rule not in ("trapezoid", "fem"):
        raise ValueError(f"inlet face weights: rule {rule!r} must be trapezoid or fem")
    dim = int(cfg["fem"]["dimension"] if dimension is None else dimension)
    x0, x1, y0, y1 = inlet_rectangle(cfg)
    ny = int(cfg["fem"]["mesh"]["inlet_ny"])
    wy = _trapezoid_weights(ny, y1 - y0)
    if dim == 2:
        return wy
    nx = int(cfg["fem"]["mesh"]["inlet_nx"])
    if rule == "trapezoid":
        return np.outer(wy, _trapezoid_weights(nx, x1 - x0)).ravel()
    third = (x1 - x0) / (nx - 1) * (y1 - y0) / (ny - 1) / 6.0     # (cell area / 2) / 3
    a = np.zeros((ny, nx))
    for j in range(ny - 1):
        for i in range(nx - 1):
            a[j:j + 2, i:i + 2] += third                          # every vertex is in one triangle
            if (i + j) % 2 == 0:                                  # diagonal (i+1, j)-(i, j+1)
                a[j, i + 1] += third
                a[j + 1, i] += third
            else:                                                 # diagonal (i, j)-(i+1, j+1)
                a[j, i] += third
                a[j + 1, i + 1] += third
    return a.ravel()


def inlet_flow_rate(nodes: np.ndarray, vz: np.ndarray, cfg: Mapping, dimension: int | None = None,
                    rule: str = "fem") -> np.ndarray:
    """Volumetric inflow ∫ v_z dA per phase [m^3/s] (3-D) or [m^2/s] per width (2-D).

    ``vz`` is (n_phases, n_nodes) on ``nodes`` (:func:`fem_inlet_nodes`, checked against the config).
    ``rule`` "fem" (default) is the integral the FEM itself computes of its nodal inlet field (P1 on
    its inlet face: :func:`inlet_face_weights`), so the a-priori mass balance and the bridge's
    records state the inflow FreeFEM receives; "trapezoid" is the tensor trapezoidal rule. In plane
    strain both are the trapezoidal rule along y.
    """
    dim = int(cfg["fem"]["dimension"] if dimension is None else dimension)
    vz = np.atleast_2d(np.asarray(vz, float))
    require_config_inlet_nodes(cfg, nodes, "inlet_flow_rate", dimension=dim)
    return vz @ inlet_face_weights(cfg, dimension=dim, rule=rule)


def plane_strain_inlet_velocity(vz3d: np.ndarray, cfg: Mapping) -> np.ndarray:
    """Plane-strain inlet velocity from a 3-D inlet field: the flow per metre of roll width.

    ``vz3d`` is (n_phases, inlet_ny * inlet_nx) on :func:`fem_inlet_nodes` (dimension 3, x fastest)
    [m/s]; returns (n_phases, inlet_ny): v_2D(y) = (1 / w_R) ∫ v_z(x, y) dx over the chamber width W
    at z1 (trapezoidal rule).

    DECISION (plane strain has no x): the chamber's side walls taper from W at z1 to the roll width
    w_R at z2, so the powder that enters over W leaves over w_R. Feeding the section with the
    mid-plane profile v_z(0, y) would give the plane-strain gap a mass flow W / w_R (1.58 for the
    Komarek chamber) times too small, i.e. a gap density 37 % below the machine's mass balance
    (docs/method.md §6: ρ_gap v_exit g w_R = ρ_in ∫ v_z dA). With this definition ∫ v_2D dy = ∫∫ v_z dA / w_R
    and the plane-strain mass balance is the 3-D one exactly; the velocity is the x-average scaled
    by W / w_R.
    """
    nx = int(cfg["fem"]["mesh"]["inlet_nx"])
    ny = int(cfg["fem"]["mesh"]["inlet_ny"])
    vz3d = np.atleast_2d(np.asarray(vz3d, float))
    if vz3d.shape[1] != nx * ny:
        raise ValueError(f"3-D inlet field has {vz3d.shape[1]} nodes, expected inlet_nx x inlet_ny = {nx * ny}")
    x0, x1, _, _ = inlet_rectangle(cfg)
    xs = np.linspace(x0, x1, nx)
    width = float(cfg["geometry"]["rolls"]["width"])
    return np.trapezoid(vz3d.reshape(vz3d.shape[0], ny, nx), xs, axis=2) / width


# ------------------------------------------------------------------------------------------ feeds
def uniform_feed(nodes: np.ndarray, velocity: float) -> tuple[np.ndarray, np.ndarray]:
    """Steady uniform axial feed: one phase at t* = 0 with v_z = ``velocity`` [m/s] everywhere."""
    if not np.isfinite(velocity) or velocity <= 0:
        raise ValueError(f"feed.uniform_velocity = {velocity}: must be a finite velocity > 0 m/s")
    return np.array([0.0]), np.full((1, len(nodes)), float(velocity))


def analytic_feed(nodes: np.ndarray, mean_velocity: float, amplitude: float, period: float,
                  n_phases: int, casing_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Screw-like rotating feed: a lobe of extra axial velocity turning once per screw period.

    v_z(x, y, t*) = U [1 + A cos(θ - 2π t*/T_S) s(r)] with θ = atan2(y, x) measured from +x
    towards +y and s(r) = min(r / R_C, 1), so the lobe sits under the flight tip and the
    centre (shaft) carries the mean only. The spatial mean over any circle is U, so the flow rate
    through a disc is constant in time while its distribution rotates, as the paper's Fig. 8 shows.
    ``amplitude`` < 1 keeps v_z > 0. Units: m/s, s, m.
    """
    if not 0 <= amplitude < 1:
        raise ValueError(f"feed.analytic.amplitude = {amplitude}: must be in [0, 1) so v_z stays > 0")
    if mean_velocity <= 0:
        raise ValueError(f"feed.analytic.mean_velocity = {mean_velocity}: must be > 0 m/s")
    times = np.arange(n_phases) * (period / n_phases)
    x, y = nodes[:, 0], nodes[:, 1]
    theta = np.arctan2(y, x)
    shape = np.minimum(np.hypot(x, y) / casing_radius, 1.0)
    phase = 2 * np.pi * times[:, None] / period
    vz = mean_velocity * (1.0 + amplitude * np.cos(theta[None, :] - phase) * shape[None, :])
    return times, vz


# ------------------------------------------------------------------------------------------- I/O
def write_inlet_velocity(path: str | Path, nodes: np.ndarray, times: np.ndarray, vz: np.ndarray,
                         period: float, metadata: Mapping | None = None) -> Path:
    """Write the inlet-velocity file (format in the module docstring) atomically, plus JSON sidecar."""
    path = Path(path)
    nodes = np.asarray(nodes, float)
    times = np.asarray(times, float).ravel()
    vz = np.atleast_2d(np.asarray(vz, float))
    if vz.shape != (len(times), len(nodes)):
        raise ValueError(f"inlet velocity has shape {vz.shape}, expected (n_phases, n_nodes) = "
                         f"({len(times)}, {len(nodes)})")
    if not np.all(np.isfinite(vz)):
        bad = int(np.count_nonzero(~np.isfinite(vz)))
        raise ValueError(f"inlet velocity has {bad} non-finite values: refusing to write {path}")
    if period <= 0 or np.any(times < 0) or np.any(times >= period):
        raise ValueError(f"phase times must lie in [0, period={period}) s")

    def write(tmp):
        with open(tmp, "w") as fh:
            fh.write(f"{len(times)} {len(nodes)} {float(period)!r}\n")
            np.savetxt(fh, nodes, fmt="%.10e")
            for t, row in zip(times, vz):
                fh.write(f"{float(t)!r}\n")
                np.savetxt(fh, row, fmt="%.10e")

    write_atomic(path, write)
    meta = dict(metadata or {})
    meta.update(n_phases=len(times), n_nodes=len(nodes), period=float(period),
                vz_min=float(vz.min()), vz_max=float(vz.max()), vz_mean=float(vz.mean()))
    write_text_atomic(path.with_suffix(".json"), json.dumps(meta, indent=2) + "\n")
    return path


def read_inlet_velocity(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Read an inlet-velocity file -> (nodes (n,2), times (m,), vz (m,n), period).

    Refused with a ValueError naming the file: a header that is not ``n_phases n_nodes period``
    (counts >= 1, period > 0), a number count that does not match the header (truncated or
    malformed), a NaN or infinite value, phase times outside [0, period) or not increasing.
    """
    try:
        tokens = Path(path).read_text().split()
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not an inlet-velocity file (not text)") from None
    try:
        n_phases, n_nodes, period = int(tokens[0]), int(tokens[1]), float(tokens[2])
        if n_phases < 1 or n_nodes < 1 or not (math.isfinite(period) and period > 0):
            raise ValueError(f"header '{' '.join(tokens[:3])}': need n_phases >= 1, n_nodes >= 1, period > 0 s")
        expected = 3 + 2 * n_nodes + n_phases * (1 + n_nodes)
        if len(tokens) != expected:
            raise ValueError(f"{len(tokens)} numbers, expected {expected} for "
                             f"{n_phases} phases x {n_nodes} nodes (truncated or malformed)")
        data = np.asarray(tokens[3:], float)
    except (IndexError, ValueError) as exc:
        raise ValueError(f"{path}: not an inlet-velocity file ({exc})") from None
    if not np.all(np.isfinite(data)):
        k = int(np.flatnonzero(~np.isfinite(data))[0])
        where = (f"node {k // 2} coordinates" if k < 2 * n_nodes else
                 f"phase {(k - 2 * n_nodes) // (1 + n_nodes)}")
        raise ValueError(f"{path}: {int(np.count_nonzero(~np.isfinite(data)))} NaN/inf values (first in {where})")
    nodes = data[:2 * n_nodes].reshape(n_nodes, 2)
    blocks = data[2 * n_nodes:].reshape(n_phases, 1 + n_nodes)
    times = blocks[:, 0].copy()
    if np.any(times < 0) or np.any(times >= period) or np.any(np.diff(times) <= 0):
        raise ValueError(f"{path}: phase times {times[:6].tolist()} must increase within [0, period = {period}) s")
    return nodes, times, blocks[:, 1:].copy(), period


# ------------------------------------------------------------------------------------ stage entry
def require_config_inlet_nodes(cfg: Mapping, nodes: np.ndarray, source: str, dimension: int | None = None) -> None:
    """Raise ValueError unless ``nodes`` (read from ``source``) are this config's FEM inlet nodes.

    An inlet file written for another mesh (fem.mesh.inlet_ny, and inlet_nx in 3-D) cannot be
    interpolated onto this one; the message names the knobs instead of failing inside the arithmetic.
    """
    dim = int(cfg["fem"]["dimension"] if dimension is None else dimension)
    expected = fem_inlet_nodes(cfg, dimension=dim)
    if nodes.shape != expected.shape or not np.allclose(nodes, expected, atol=1e-9):
        knobs = "fem.mesh.inlet_nx x inlet_ny" if dim == 3 else "fem.mesh.inlet_ny"
        raise ValueError(f"{source}: its {len(nodes)} inlet nodes are not this config's FEM inlet nodes "
                         f"({knobs} = {len(expected)}, workflow_scripts.feed.inlet_field): regenerate the inlet "
                         f"file for this config")


def make_feed(cfg: Mapping) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, dict]:
    """Inlet velocity for the feeds that need no DEM (feed.source = uniform | analytic | file)."""
    source = cfg["feed"]["source"]
    nodes = fem_inlet_nodes(cfg)
    period = screw_period(cfg)
    if source == "uniform":
        times, vz = uniform_feed(nodes, float(cfg["feed"]["uniform_velocity"]))
    elif source == "analytic":
        a = cfg["feed"]["analytic"]
        n_phases = max(1, int(round(period / float(cfg["dem"]["output_interval"]))))
        times, vz = analytic_feed(nodes, float(a["mean_velocity"]), float(a["amplitude"]), period,
                                  n_phases, float(cfg["geometry"]["casing"]["radius"]))
    elif source == "file":
        from workflow_scripts.common.config import resolve_repo_path

        fnodes, times, vz, fperiod = read_inlet_velocity(resolve_repo_path(cfg["feed"]["file"]))
        require_config_inlet_nodes(cfg, fnodes, f"feed.file = {cfg['feed']['file']}")
        period = fperiod
    else:
        raise ValueError(f"feed.source = {source!r}: the feed stage handles uniform | analytic | file "
                         "(dem feeds come from the regrid stage)")
    meta = {"source": source, "dimension": int(cfg["fem"]["dimension"])}
    return nodes, times, vz, period, meta
