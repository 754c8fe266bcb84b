"""Machine geometry generated from config: triangle meshes of the screw feeder and roll press.

Frame (docs/method.md §1): screw axis = z, powder flows towards +z, roll axes parallel to x, rolls stacked
in y with the gap centred on y = 0, +y is up (gravity along -y). SI units (m).

Every mesh is a pair ``(points, triangles)``: ``points`` a float array (n, 3) in m, ``triangles``
an int array (m, 3) of vertex indices. Two kinds of surfaces are built:

* **closed solids** (screw shaft, screw flight, rolls): watertight (every edge is shared by
  exactly two triangles, used once in each direction) and outward-oriented (signed volume > 0);
* **open wall shells** (casing, hopper, end plate, chamber walls, cheek plates): edge-manifold
  (every edge belongs to one or two triangles), consistently oriented, with normals pointing into
  the powder domain.

Faceting: revolved surfaces use inscribed polygons, so a circle of radius r with N facets per
turn encloses the area pi r^2 * N sin(2 pi / N) / (2 pi) (exactly, for the polygon).

The stage script (``python -m workflow_scripts.geometry.machine --scene ci --out results/ci/geometry``)
writes one binary STL per component and ``geometry.json``; see :func:`write_geometry` for the
layout. Screw phase convention: at screw angle 0 (t* = 0) the downstream end of the flight lies
on the +x axis at the screw tip z1.
"""

import argparse
import math
import sys
from pathlib import Path
from typing import Mapping

import numpy as np

from workflow_scripts.common.atomic import write_atomic, write_json_atomic

Mesh = tuple[np.ndarray, np.ndarray]

# Components written per gap set; their STL file stems.
COMPONENTS = ("screw_shaft", "screw_flight", "casing", "hopper", "end_plate", "chamber",
              "cheek_plates", "roll_upper", "roll_lower")
CLOSED_COMPONENTS = ("screw_shaft", "screw_flight", "roll_upper", "roll_lower")
GAP_SETS = ("dem", "fem")
WELD_TOLERANCE = 1e-10  # m, vertices closer than this are merged (round-off of the generators)


# ------------------------------------------------------------------------------------------------
# generic mesh helpers
def grid_surface(grid: np.ndarray, keep: np.ndarray | None = None) -> Mesh:
    """Triangulate a structured (nu, nv, 3) grid of points; normal = d/du x d/dv.

    ``keep`` (nu-1, nv-1) bool selects the cells to triangulate (holes where False).
    """
    nu, nv, _ = grid.shape
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b = idx[:-1, :-1], idx[1:, :-1]
    c, d = idx[1:, 1:], idx[:-1, 1:]
    if keep is not None:
        a, b, c, d = a[keep], b[keep], c[keep], d[keep]
    tris = np.concatenate([np.stack([a.ravel(), b.ravel(), c.ravel()], 1),
                           np.stack([a.ravel(), c.ravel(), d.ravel()], 1)])
    return grid.reshape(-1, 3).astype(float), tris.astype(np.int64)


def merge(*meshes: Mesh) -> Mesh:
    """Concatenate meshes and weld coincident vertices (within WELD_TOLERANCE)."""
    pts, tris, offset = [], [], 0
    for p, t in meshes:
        pts.append(p)
        tris.append(t + offset)
        offset += len(p)
    return weld(np.concatenate(pts), np.concatenate(tris))


def weld(points: np.ndarray, triangles: np.ndarray, tol: float = WELD_TOLERANCE) -> Mesh:
    """Merge vertices closer than ``tol`` (m), drop unused vertices and degenerate triangles."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    pairs = tree.query_pairs(tol, output_type="ndarray")
    parent = np.arange(len(points))
    for i, j in sorted(map(tuple, pairs)):          # union towards the smallest index
        ri, rj = parent[i], parent[j]
        while parent[ri] != ri:
            ri = parent[ri]
        while parent[rj] != rj:
            rj = parent[rj]
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    for k in range(len(parent)):
        r = k
        while parent[r] != r:
            r = parent[r]
        parent[k] = r
    tris = parent[triangles]
    good = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
    tris = tris[good]
    used, inverse = np.unique(tris.ravel(), return_inverse=True)
    return points[used], inverse.reshape(-1, 3)


def flip(mesh: Mesh) -> Mesh:
    """Reverse the orientation of every triangle."""
    p, t = mesh
    return p, t[:, ::-1].copy()


def transform(mesh: Mesh, matrix: np.ndarray | None = None, shift=(0.0, 0.0, 0.0)) -> Mesh:
    """Apply ``x -> matrix @ x + shift``; orientation is flipped back if det(matrix) < 0."""
    p, t = mesh
    m = np.eye(3) if matrix is None else np.asarray(matrix, float)
    q = p @ m.T + np.asarray(shift, float)
    return (q, t[:, ::-1].copy()) if np.linalg.det(m) < 0 else (q, t.copy())


def edge_use(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges (sorted vertex pairs) with the number of triangles using each."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    edges, counts = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    return edges, counts


def is_watertight(triangles: np.ndarray) -> bool:
    """Every edge shared by exactly two triangles, traversed once in each direction."""
    _, counts = edge_use(triangles)
    return bool(np.all(counts == 2)) and is_consistently_oriented(triangles)


def is_edge_manifold(triangles: np.ndarray) -> bool:
    """Every edge belongs to one (boundary) or two triangles."""
    _, counts = edge_use(triangles)
    return bool(np.all(counts <= 2))


def is_consistently_oriented(triangles: np.ndarray) -> bool:
    """No directed edge is used twice (neighbouring triangles traverse a shared edge oppositely)."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    _, counts = np.unique(e, axis=0, return_counts=True)
    return bool(np.all(counts == 1))


def signed_volume(points: np.ndarray, triangles: np.ndarray) -> float:
    """Signed volume (m^3) enclosed by a closed surface (divergence theorem); > 0 if outward."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def triangle_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unit normals (right-hand rule on the vertex order)."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def triangle_centroids(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    return points[triangles].mean(axis=1)


def surface_area(points: np.ndarray, triangles: np.ndarray) -> float:
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def subdivide(start: float, stop: float, max_step: float) -> np.ndarray:
    """Nodes from start to stop (inclusive) with spacing <= max_step (at least one interval)."""
    n = max(1, int(math.ceil(abs(stop - start) / max_step - 1e-9)))
    return np.linspace(start, stop, n + 1)


def polygon_area_factor(segments: int) -> float:
    """Area of an inscribed regular N-gon relative to its circle: N sin(2 pi/N) / (2 pi)."""
    return segments * math.sin(2 * math.pi / segments) / (2 * math.pi)


# ------------------------------------------------------------------------------------------------
# primitives
def _disk_fan(radius: float, z: float, thetas: np.ndarray, up: bool) -> Mesh:
    """Fan of a polygonal disk in the plane z, vertices at ``thetas`` (last == first + 2 pi)."""
    ring = np.stack([radius * np.cos(thetas), radius * np.sin(thetas), np.full_like(thetas, z)], 1)
    pts = np.vstack([[0.0, 0.0, z], ring])
    k = np.arange(1, len(thetas))
    tris = np.stack([np.zeros_like(k), k, k + 1], 1)        # counter-clockwise seen from +z
    return (pts, tris) if up else (pts, tris[:, ::-1].copy())


def closed_cylinder(radius: float, z_start: float, z_stop: float, segments: int,
                    axial_step: float, theta_offset: float = 0.0) -> Mesh:
    """Closed polygonal cylinder about the z axis, outward normals (watertight solid).

    Volume = pi r^2 (z_stop - z_start) * N sin(2 pi/N)/(2 pi) exactly (inscribed N-gon).
    """
    thetas = theta_offset + np.linspace(0.0, 2 * math.pi, segments + 1)
    zs = subdivide(z_start, z_stop, axial_step)
    th, zz = np.meshgrid(thetas, zs, indexing="ij")
    grid = np.stack([radius * np.cos(th), radius * np.sin(th), zz], -1)
    side = grid_surface(grid)                                  # d/dtheta x d/dz = outward radial
    return merge(side, _disk_fan(radius, z_start, thetas, up=False),
                 _disk_fan(radius, z_stop, thetas, up=True))


def helical_flight(inner_radius: float, outer_radius: float, thickness: float, pitch: float,
                   z_start: float, z_stop: float, segments_per_turn: int,
                   handedness: str = "right", tip_angle: float = 0.0) -> Mesh:
    """Closed helical flight (a rectangle r in [r_i, r_o], axial thickness t, swept along a helix).

    The flight's mid-surface runs from z_start + t/2 to z_stop - t/2; its downstream end lies at
    the angle ``tip_angle`` (rad). Right-handed: the angle increases with z. The top and bottom
    faces are translates of each other by t e_z and the side faces are vertical, so the enclosed
    volume is exactly t * (projected area) = t * n_seg * sin(dtheta)/2 * (r_o^2 - r_i^2), which
    tends to pi (r_o^2 - r_i^2) t * turns with the factor N sin(2 pi/N)/(2 pi). Outward normals.
    """
    if handedness not in ("right", "left"):
        raise ValueError(f"geometry.screw.handedness = {handedness!r}: must be 'right' or 'left'")
    if thickness >= pitch:
        raise ValueError(f"geometry.screw.flight_thickness = {thickness} must be < pitch = {pitch}")
    zc0, zc1 = z_start + thickness / 2, z_stop - thickness / 2
    total = 2 * math.pi * (zc1 - zc0) / pitch                 # swept angle, rad
    n_seg = max(1, int(math.ceil(total / (2 * math.pi / segments_per_turn) - 1e-9)))
    s = np.linspace(-total, 0.0, n_seg + 1)                    # angle relative to the tip end
    zc = zc1 + pitch * s / (2 * math.pi)
    theta = tip_angle + s                                      # right-handed
    def strip(r0: float, r1: float, z0: float, z1_: float) -> np.ndarray:
        """(n_seg+1, 2, 3) grid from (r0, z0) to (r1, z1_) in the section, swept along the helix."""
        rr = np.array([r0, r1])[None, :]
        zz = zc[:, None] + np.array([z0, z1_])[None, :]
        th = theta[:, None]
        return np.stack([rr * np.cos(th) + 0 * zz, rr * np.sin(th) + 0 * zz, zz + 0 * rr], -1)
    h = thickness / 2
    # bottom and top faces share one triangulation (top = bottom + t e_z), side faces are
    # vertical planar quads: the enclosed volume is then exactly t * projected area.
    bottom = grid_surface(strip(inner_radius, outer_radius, -h, -h))   # e_theta x e_r = -e_z
    top = flip(grid_surface(strip(inner_radius, outer_radius, h, h)))
    outer = grid_surface(strip(outer_radius, outer_radius, -h, h))     # e_theta x e_z = +e_r
    inner = flip(grid_surface(strip(inner_radius, inner_radius, -h, h)))
    tube = merge(bottom, top, outer, inner)
    sec_r = np.array([inner_radius, outer_radius, outer_radius, inner_radius])
    sec_z = np.array([-h, -h, h, h])
    grid = np.stack([sec_r[None, :] * np.cos(theta)[:, None], sec_r[None, :] * np.sin(theta)[:, None],
                     zc[:, None] + sec_z[None, :]], -1)                # section corners per angle
    # end caps: the cross-section quad at each end
    def cap(k: int, outward_sign: float) -> Mesh:
        pts = grid[k, :4]
        tris = np.array([[0, 1, 2], [0, 2, 3]])
        mesh = (pts, tris)
        n = triangle_normals(*mesh)[0]
        helix_dir = grid[min(k + 1, n_seg), 0] - grid[max(k - 1, 0), 0]
        if np.dot(n, helix_dir) * outward_sign < 0:
            mesh = flip(mesh)
        return mesh
    mesh = merge(tube, cap(0, -1.0), cap(n_seg, +1.0))
    if signed_volume(*mesh) < 0:                               # fix the tube's sense once
        mesh = flip(mesh)
    if handedness == "left":                                   # mirror x -> -x about the tip plane
        mirror = np.diag([1.0, -1.0, 1.0])                     # y -> -y keeps the tip on +x
        mesh = transform(mesh, mirror)
    return mesh


def rectangle(origin, edge_u, edge_v, step: float) -> Mesh:
    """Planar parallelogram origin + a edge_u + b edge_v (a, b in [0, 1]); normal = u x v."""
    o, u, v = (np.asarray(x, float) for x in (origin, edge_u, edge_v))
    a = subdivide(0.0, 1.0, step / max(np.linalg.norm(u), 1e-30))
    b = subdivide(0.0, 1.0, step / max(np.linalg.norm(v), 1e-30))
    A, B = np.meshgrid(a, b, indexing="ij")
    grid = o + A[..., None] * u + B[..., None] * v
    return grid_surface(grid)


def quad_surface(corners: np.ndarray, nu: int, nv: int) -> Mesh:
    """Bilinear quad between corners (p00, p10, p11, p01); normal = d/du x d/dv."""
    p00, p10, p11, p01 = (np.asarray(c, float) for c in corners)
    a = np.linspace(0, 1, nu + 1)[:, None, None]
    b = np.linspace(0, 1, nv + 1)[None, :, None]
    grid = (1 - a) * (1 - b) * p00 + a * (1 - b) * p10 + a * b * p11 + (1 - a) * b * p01
    return grid_surface(grid)


def _orient(mesh: Mesh, direction_at) -> Mesh:
    """Flip a connected, consistently oriented planar-ish shell so its first normal agrees with
    ``direction_at(centroid)``; used only on single planar patches."""
    n = triangle_normals(*mesh)[0]
    c = triangle_centroids(*mesh)[0]
    return mesh if np.dot(n, direction_at(c)) > 0 else flip(mesh)


# ------------------------------------------------------------------------------------------------
# machine components
def screw_layout(cfg: Mapping) -> dict:
    """Axial layout (m) of screw, hopper and stations from the config."""
    g = cfg["geometry"]
    z1 = float(g["stations"]["z1"])
    z_rear = z1 - float(g["screw"]["length"])
    z_h0 = z_rear + float(g["hopper"]["z_start"])
    z_h1 = z_h0 + float(g["hopper"]["length"])
    return {"z_rear": z_rear, "z_tip": z1, "hopper_z_start": z_h0, "hopper_z_stop": z_h1}


def casing_angles(cfg: Mapping) -> tuple[np.ndarray, float]:
    """Polygon angles of the barrel, with nodes on the hopper-opening edges x = +-half_width."""
    g = cfg["geometry"]
    radius = float(g["casing"]["radius"])
    half_width = float(g["hopper"]["half_width"])
    n = int(g["mesh"]["segments_per_turn"])
    if not 0 < half_width < radius:
        raise ValueError(f"geometry.hopper.half_width = {half_width} must be in (0, casing.radius = {radius})")
    t0 = math.acos(half_width / radius)                       # opening: theta in [t0, pi - t0]
    step = 2 * math.pi / n
    open_part = subdivide(t0, math.pi - t0, step)
    closed_part = subdivide(math.pi - t0, t0 + 2 * math.pi, step)
    return np.concatenate([open_part, closed_part[1:]]), t0


def casing_mesh(cfg: Mapping) -> Mesh:
    """Barrel of radius R_C from the screw's rear end to z1, hopper opening on top, rear end closed.

    Open shell, normals into the powder (towards the axis; +z on the rear disk).
    """
    g = cfg["geometry"]
    radius = float(g["casing"]["radius"])
    lay = screw_layout(cfg)
    step = float(g["mesh"]["axial_segment"])
    thetas, t0 = casing_angles(cfg)
    zs = np.unique(np.concatenate([subdivide(lay["z_rear"], lay["hopper_z_start"], step),
                                   subdivide(lay["hopper_z_start"], lay["hopper_z_stop"], step),
                                   subdivide(lay["hopper_z_stop"], lay["z_tip"], step)]))
    th, zz = np.meshgrid(thetas, zs, indexing="ij")
    grid = np.stack([radius * np.cos(th), radius * np.sin(th), zz], -1)
    tc = 0.5 * (thetas[:-1] + thetas[1:])[:, None]
    zc = 0.5 * (zs[:-1] + zs[1:])[None, :]
    in_opening = ((tc > t0) & (tc < math.pi - t0)) & ((zc > lay["hopper_z_start"]) & (zc < lay["hopper_z_stop"]))
    barrel = flip(grid_surface(grid, keep=~in_opening))       # inward normals
    rear = _disk_fan(radius, lay["z_rear"], thetas, up=True)  # +z: into the barrel
    return merge(barrel, rear)


def hopper_mesh(cfg: Mapping) -> Mesh:
    """Vertical box walls over the barrel opening, from the barrel surface up to y = height.

    Open shell (open at the top, open at the bottom onto the barrel), normals into the hopper.
    Its bottom edges coincide with the opening's edges in the casing mesh.
    """
    g = cfg["geometry"]
    radius = float(g["casing"]["radius"])
    hw = float(g["hopper"]["half_width"])
    height = float(g["hopper"]["height"])
    step = float(g["mesh"]["axial_segment"])
    if height <= radius:
        raise ValueError(f"geometry.hopper.height = {height} must exceed casing.radius = {radius}")
    lay = screw_layout(cfg)
    thetas, t0 = casing_angles(cfg)
    arc = thetas[thetas <= math.pi - t0 + 1e-12]               # opening arc, theta from t0 to pi - t0
    y_edge = radius * math.sin(t0)
    nv = max(1, int(math.ceil((height - y_edge) / step)))
    b = np.linspace(0.0, 1.0, nv + 1)
    walls = []
    for z, inward in ((lay["hopper_z_start"], +1.0), (lay["hopper_z_stop"], -1.0)):
        xb, yb = radius * np.cos(arc), radius * np.sin(arc)
        X = np.repeat(xb[:, None], nv + 1, 1)
        Y = yb[:, None] + b[None, :] * (height - yb[:, None])
        grid = np.stack([X, Y, np.full_like(X, z)], -1)
        walls.append(_orient(grid_surface(grid), lambda c, s=inward: np.array([0, 0, s])))
    zs = np.unique(np.concatenate([subdivide(lay["hopper_z_start"], lay["hopper_z_stop"], step)]))
    for x, inward in ((hw, -1.0), (-hw, +1.0)):
        Z, Y = np.meshgrid(zs, y_edge + b * (height - y_edge), indexing="ij")
        grid = np.stack([np.full_like(Z, x), Y, Z], -1)
        walls.append(_orient(grid_surface(grid), lambda c, s=inward: np.array([s, 0, 0])))
    return merge(*walls)


def _square_ring(hole_radius: float, half_side: float, thetas: np.ndarray, z: float) -> Mesh:
    """Planar ring between a polygonal hole (vertices at ``thetas``) and a square, normal +z."""
    inner = np.stack([hole_radius * np.cos(thetas[:-1]), hole_radius * np.sin(thetas[:-1])], 1)
    def on_square(t):
        c, s = math.cos(t), math.sin(t)
        k = half_side / max(abs(c), abs(s))
        return np.array([k * c, k * s])
    # outer boundary: ray points at the hole angles plus the four corners, sorted by angle
    corners = [math.pi / 4 + k * math.pi / 2 for k in range(4)]
    base = thetas[0]
    outer_t = sorted(set([((t - base) % (2 * math.pi)) for t in thetas[:-1]] +
                         [((t - base) % (2 * math.pi)) for t in corners]))
    outer_t = [t + base for t in outer_t]
    outer = np.array([on_square(t) for t in outer_t])
    ni, no = len(inner), len(outer)
    inner_t = np.array([(t - base) % (2 * math.pi) for t in thetas[:-1]])
    outer_tn = np.array([(t - base) % (2 * math.pi) for t in outer_t])
    pts2 = np.vstack([inner, outer])
    tris = []
    i = j = 0
    while i < ni or j < no:                                    # merge sweep by angle
        ti_next = inner_t[i + 1] if i + 1 < ni else 2 * math.pi
        to_next = outer_tn[j + 1] if j + 1 < no else 2 * math.pi
        a, b_ = i % ni, ni + (j % no)
        if j < no and (to_next <= ti_next or i >= ni):
            tris.append([a, b_, ni + ((j + 1) % no)])
            j += 1
        else:
            tris.append([a, b_, (i + 1) % ni])
            i += 1
    pts = np.column_stack([pts2, np.full(len(pts2), z)])
    mesh = (pts, np.array(tris, dtype=np.int64))
    normals = triangle_normals(*mesh)
    t = mesh[1].copy()
    t[normals[:, 2] < 0] = t[normals[:, 2] < 0][:, ::-1]       # all normals +z (planar patch)
    return pts, t


def end_plate_mesh(cfg: Mapping) -> Mesh:
    """Square plate of side w at z1 with the barrel's circular hole (radius R_C); normal +z."""
    g = cfg["geometry"]
    radius = float(g["casing"]["radius"])
    w = float(g["chamber"]["side"])
    if radius >= w / 2:
        raise ValueError(f"geometry.casing.radius = {radius} must be < chamber.side/2 = {w / 2}")
    thetas, _ = casing_angles(cfg)
    return _square_ring(radius, w / 2, thetas, float(g["stations"]["z1"]))


def roll_contact_z(radius: float, gap: float, half_height: float, z_centre: float) -> float:
    """z (m) upstream of the nip where the roll surface y_s(z) = (R + g/2) - sqrt(R^2 - (z - z4)^2)
    reaches y = half_height (docs/method.md §1): z = z4 - sqrt(R^2 - (R + g/2 - half_height)^2)."""
    c = radius + gap / 2 - half_height
    if not 0 <= c < radius:
        raise ValueError(f"rolls (R = {radius}, gap = {gap}) do not meet y = {half_height}")
    return z_centre - math.sqrt(radius ** 2 - c ** 2)


def chamber_mesh(cfg: Mapping, gap: float) -> Mesh:
    """Chamber walls from z1 to z2(gap): top/bottom y = +-w/2, side walls tapering linearly from
    x = +-w/2 at z1 to +-w_R/2 at z2 (config DECISION). Normals into the chamber."""
    g = cfg["geometry"]
    w = float(g["chamber"]["side"])
    wr = float(g["rolls"]["width"])
    step = float(g["mesh"]["axial_segment"])
    z1 = float(g["stations"]["z1"])
    z2 = roll_contact_z(float(g["rolls"]["diameter"]) / 2, gap, w / 2, float(g["rolls"]["center_z"]))
    nz = max(1, int(math.ceil((z2 - z1) / step)))
    nt = max(1, int(math.ceil(w / step)))
    h = w / 2
    walls = []
    for sy in (+1.0, -1.0):      # top and bottom: trapezoids
        corners = [(-h, sy * h, z1), (h, sy * h, z1), (wr / 2, sy * h, z2), (-wr / 2, sy * h, z2)]
        walls.append(_orient(quad_surface(np.array(corners), nt, nz), lambda c, s=sy: np.array([0, -s, 0])))
    for sx in (+1.0, -1.0):      # tapering side walls
        corners = [(sx * h, -h, z1), (sx * h, h, z1), (sx * wr / 2, h, z2), (sx * wr / 2, -h, z2)]
        walls.append(_orient(quad_surface(np.array(corners), nt, nz), lambda c, s=sx: np.array([-s, 0, 0])))
    return merge(*walls)


def cheek_plates_mesh(cfg: Mapping, gap: float) -> Mesh:
    """Side seals x = +-w_R/2, y in [-w/2, w/2], z from z2(gap) to z4 + cheek_extent; normals
    towards x = 0 (into the powder between the rolls)."""
    g = cfg["geometry"]
    w = float(g["chamber"]["side"])
    wr = float(g["rolls"]["width"])
    step = float(g["mesh"]["axial_segment"])
    z4 = float(g["rolls"]["center_z"])
    z2 = roll_contact_z(float(g["rolls"]["diameter"]) / 2, gap, w / 2, z4)
    z_end = z4 + float(g["rolls"]["cheek_extent"])
    plates = []
    for sx in (+1.0, -1.0):
        m = rectangle((sx * wr / 2, -w / 2, z2), (0, w, 0), (0, 0, z_end - z2), step)
        plates.append(_orient(m, lambda c, s=sx: np.array([-s, 0, 0])))
    return merge(*plates)


def roll_mesh(cfg: Mapping, gap: float, upper: bool) -> Mesh:
    """Closed roll cylinder, axis parallel to x, width w_R, centre (0, +-(R + g/2), z4); outward.

    A polygon vertex sits exactly at the nip (the point nearest y = 0), so the narrowest gap of
    the faceted rolls equals ``gap``.
    """
    g = cfg["geometry"]
    radius = float(g["rolls"]["diameter"]) / 2
    wr = float(g["rolls"]["width"])
    n = int(g["mesh"]["roll_segments_per_turn"])
    step = float(g["mesh"]["axial_segment"])
    yc = (radius + gap / 2) * (1 if upper else -1)
    # local cylinder about z_l, mapped by the cyclic rotation (x_l, y_l, z_l) -> (y, z, x):
    # global = (z_l, x_l, y_l). The nip direction (0, -+1, 0) global is x_l = -+1 -> theta = pi or 0.
    nip_theta = math.pi if upper else 0.0
    local = closed_cylinder(radius, -wr / 2, wr / 2, n, step, theta_offset=nip_theta)
    rot = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return transform(local, rot, (0.0, yc, float(g["rolls"]["center_z"])))


def screw_shaft_mesh(cfg: Mapping) -> Mesh:
    g = cfg["geometry"]
    lay = screw_layout(cfg)
    return closed_cylinder(float(g["screw"]["shaft_diameter"]) / 2, lay["z_rear"], lay["z_tip"],
                           int(g["mesh"]["segments_per_turn"]), float(g["mesh"]["axial_segment"]))


def screw_flight_mesh(cfg: Mapping) -> Mesh:
    g = cfg["geometry"]
    s = g["screw"]
    lay = screw_layout(cfg)
    return helical_flight(float(s["shaft_diameter"]) / 2, float(s["flight_diameter"]) / 2,
                          float(s["flight_thickness"]), float(s["pitch"]), lay["z_rear"], lay["z_tip"],
                          int(g["mesh"]["flight_segments_per_turn"]), s["handedness"])


def build_components(cfg: Mapping, gap: float) -> dict[str, Mesh]:
    """All machine components for a given roll gap (m)."""
    return {
        "screw_shaft": screw_shaft_mesh(cfg),
        "screw_flight": screw_flight_mesh(cfg),
        "casing": casing_mesh(cfg),
        "hopper": hopper_mesh(cfg),
        "end_plate": end_plate_mesh(cfg),
        "chamber": chamber_mesh(cfg, gap),
        "cheek_plates": cheek_plates_mesh(cfg, gap),
        "roll_upper": roll_mesh(cfg, gap, upper=True),
        "roll_lower": roll_mesh(cfg, gap, upper=False),
    }


# ------------------------------------------------------------------------------------------------
# derived quantities
def mesh_roll_contact_z(roll: Mesh, half_height: float, z_centre: float) -> float:
    """z where the faceted roll's profile (its end-face polygon, projected on the y-z plane)
    crosses y = +-half_height upstream of the nip (the smallest such z)."""
    p, _ = roll
    x_face = p[:, 0].min()
    ring = p[np.isclose(p[:, 0], x_face) & (np.hypot(p[:, 1] - p[:, 1].mean(), p[:, 2] - z_centre) > 1e-6)]
    yc = p[:, 1].mean()
    ang = np.arctan2(ring[:, 2] - z_centre, ring[:, 1] - yc)
    ring = ring[np.argsort(ang)]
    y, z = ring[:, 1], ring[:, 2]
    y2, z2 = np.roll(y, -1), np.roll(z, -1)
    target = math.copysign(half_height, yc)
    cross = (y - target) * (y2 - target) <= 0
    cross &= y != y2
    s = (target - y[cross]) / (y2[cross] - y[cross])
    zs = z[cross] + s * (z2[cross] - z[cross])
    zs = zs[zs < z_centre]
    if zs.size == 0:
        raise ValueError(f"roll mesh does not cross y = {target}")
    return float(zs.min())


def derived_quantities(cfg: Mapping, gap: float, components: Mapping[str, Mesh] | None = None) -> dict:
    """Numbers the DEM, CG and FEM stages need, for roll gap ``gap`` (m). All SI."""
    g = cfg["geometry"]
    s = g["screw"]
    lay = screw_layout(cfg)
    comps = components if components is not None else build_components(cfg, gap)
    w = float(g["chamber"]["side"])
    radius = float(g["rolls"]["diameter"]) / 2
    z4 = float(g["rolls"]["center_z"])
    n = int(g["mesh"]["segments_per_turn"])
    r_c = float(g["casing"]["radius"])
    r_s = float(s["shaft_diameter"]) / 2
    r_f = float(s["flight_diameter"]) / 2
    t, p = float(s["flight_thickness"]), float(s["pitch"])
    channel = math.pi * (r_c ** 2 - r_s ** 2) * p - math.pi * (r_f ** 2 - r_s ** 2) * t
    z2_formula = roll_contact_z(radius, gap, w / 2, z4)
    z2_upper = mesh_roll_contact_z(comps["roll_upper"], w / 2, z4)
    z2_lower = mesh_roll_contact_z(comps["roll_lower"], w / 2, z4)
    bbox = np.array([[np.min(m[0], axis=0), np.max(m[0], axis=0)] for m in comps.values()])
    return {
        "gap": gap,
        "screw_rear_z": lay["z_rear"],
        "screw_tip_z": lay["z_tip"],
        "screw_turns_of_flight": (float(s["length"]) - t) / p,
        "screw_handedness": s["handedness"],
        "screw_phase_convention": "at screw angle 0 the flight's downstream end is on +x at z1",
        # A right-handed flight conveys towards +z when turning clockwise seen from +z
        # (omega_z < 0); left-handed: omega_z > 0.
        "screw_conveying_omega_sign": -1 if s["handedness"] == "right" else 1,
        "hopper_opening": {"z_start": lay["hopper_z_start"], "z_stop": lay["hopper_z_stop"],
                           "x_min": -float(g["hopper"]["half_width"]), "x_max": float(g["hopper"]["half_width"]),
                           "y_top": float(g["hopper"]["height"])},
        "flight_casing_clearance": r_c - r_f,
        "flight_casing_clearance_faceted": r_c * math.cos(math.pi / n) - r_f,
        "channel_volume_per_pitch": channel,
        "z2_formula": z2_formula,
        "z2_mesh_upper": z2_upper,
        "z2_mesh_lower": z2_lower,
        "z2_station": float(g["stations"]["z2"]),
        "inlet_rectangle": {"z": float(g["stations"]["z1"]), "x_min": -w / 2, "x_max": w / 2,
                            "y_min": -w / 2, "y_max": w / 2},
        "inlet_hole_radius": r_c,
        "roll_centres": {"upper": [0.0, radius + gap / 2, z4], "lower": [0.0, -(radius + gap / 2), z4]},
        "cheek_plates_x": float(g["rolls"]["width"]) / 2,
        "cheek_plates_z_stop": z4 + float(g["rolls"]["cheek_extent"]),
        "bounding_box": {"min": bbox[:, 0].min(axis=0).tolist(), "max": bbox[:, 1].max(axis=0).tolist()},
        "triangles": {k: int(len(m[1])) for k, m in comps.items()},
    }


def check_z2(cfg: Mapping, derived: Mapping) -> None:
    """Refuse a geometry whose rolls do not meet the chamber walls at stations.z2 (docs/method.md §1)."""
    tol = float(cfg["geometry"]["mesh"]["z2_tolerance"])
    for key in ("z2_formula", "z2_mesh_upper", "z2_mesh_lower"):
        if abs(derived[key] - derived["z2_station"]) > tol:
            raise ValueError(
                f"geometry: {key} = {derived[key]:.6g} m differs from geometry.stations.z2 = "
                f"{derived['z2_station']:.6g} m by more than geometry.mesh.z2_tolerance = {tol} m "
                f"(gap {derived['gap']} m); change the roll gap, diameter or stations.z2")


# ------------------------------------------------------------------------------------------------
# I/O
def write_stl(path: str | Path, mesh: Mesh) -> Path:
    """Binary STL via meshio, atomically (tmp file + os.replace)."""
    import meshio

    path = Path(path)
    return write_atomic(path, lambda tmp: meshio.write_points_cells(str(tmp), mesh[0], [("triangle", mesh[1])],
                                                                   file_format="stl", binary=True),
                        path.with_name(path.stem + ".tmp.stl"))


def gaps(cfg: Mapping) -> dict[str, float]:
    """Roll gap per set: 'dem' uses dem.gap, 'fem' geometry.rolls.gap."""
    return {"dem": float(cfg["dem"]["gap"]), "fem": float(cfg["geometry"]["rolls"]["gap"])}


#: Config keys the DEM machine (the "dem" set) depends on: all of ``geometry`` except the FEM's
#: roll gap, plus ``dem.gap``. A FEM-gap change then reuses the DEM (rules/geometry.smk, sweeps).
DEM_GEOMETRY_KEYS = ("geometry.screw", "geometry.casing", "geometry.hopper", "geometry.chamber",
                     "geometry.rolls.diameter", "geometry.rolls.width", "geometry.rolls.center_z",
                     "geometry.rolls.cheek_extent", "geometry.stations", "geometry.mesh", "dem.gap")


def dem_geometry_config(cfg: Mapping) -> dict:
    """The part of the config the DEM set is built from (rerun trigger of the dem_geometry rule)."""
    geo = dict(cfg["geometry"])
    geo["rolls"] = {k: v for k, v in cfg["geometry"]["rolls"].items() if k != "gap"}
    return {"geometry": geo, "dem_gap": cfg["dem"]["gap"]}


def output_files(out_dir: str | Path, sets: tuple[str, ...] = GAP_SETS) -> list[str]:
    """Files the geometry rules write into ``out_dir``: per set its STLs and, for the DEM set,
    ``dem/geometry.json``; for the FEM set (and standalone runs) the combined ``geometry.json``."""
    out = Path(out_dir)
    files = [str(out / s / f"{c}.stl") for s in sets for c in COMPONENTS]
    if "dem" in sets:
        files.append(str(out / "dem" / "geometry.json"))
    if "fem" in sets:
        files.append(str(out / "geometry.json"))
    return files


def _header() -> dict:
    return {"units": "SI (m, m^3)", "components": list(COMPONENTS), "closed_components": list(CLOSED_COMPONENTS),
            "frame": "screw axis z (flow +z), roll axes parallel to x, +y up, gravity -y"}


def write_geometry(cfg: Mapping, out_dir: str | Path, sets: tuple[str, ...] = GAP_SETS) -> dict:
    """Write the STLs of ``sets`` (``<out>/dem/<component>.stl``, ``<out>/fem/<component>.stl``; the
    sets differ only in the roll gap and the parts ending at z2) and their geometry files:
    ``<out>/dem/geometry.json`` ({"dem": derived, ...}: all the DEM reads) for the DEM set, and
    ``<out>/geometry.json`` ({"dem": derived, "fem": derived, "components": [...], "units": "SI"},
    the derived quantities of both sets) for the FEM set."""
    out = Path(out_dir)
    info: dict = _header()
    for name, gap in gaps(cfg).items():
        if name not in sets and not (name == "dem" and "fem" in sets):
            continue
        comps = build_components(cfg, gap)
        derived = derived_quantities(cfg, gap, comps)
        check_z2(cfg, derived)
        info[name] = derived
        if name in sets:
            for cname, mesh in comps.items():
                write_stl(out / name / f"{cname}.stl", mesh)
    if "dem" in sets:
        write_json_atomic(out / "dem" / "geometry.json", {**_header(), "dem": info["dem"]}, sort_keys=True)
    if "fem" in sets:
        write_json_atomic(out / "geometry.json", info, sort_keys=True)
    return info


def summary_lines(info: Mapping) -> list[str]:
    return [f"{name}: gap {info[name]['gap']} m, z2 formula {info[name]['z2_formula']:.5f} m, "
            f"mesh {info[name]['z2_mesh_upper']:.5f} m, triangles {sum(info[name]['triangles'].values())}"
            for name in GAP_SETS if name in info]


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.validation import load_validated_or_exit

    ap = argparse.ArgumentParser(description="Generate the machine geometry (STL + geometry.json).")
    ap.add_argument("--scene", default=None, help="scene name or overlay YAML (default: base config)")
    ap.add_argument("--out", required=True, help="output directory, e.g. results/<scene>/geometry")
    args = ap.parse_args(argv)
    cfg = load_validated_or_exit(*([args.scene] if args.scene else []))
    info = write_geometry(cfg, args.out)
    print("\n".join(summary_lines(info)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
