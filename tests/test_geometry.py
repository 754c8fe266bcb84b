"""Generated machine geometry: dimensions (Mazor Table 1), topology, orientation, volumes, z2."""
import math
from pathlib import Path

import meshio
import numpy as np
import pytest
from scipy.spatial import cKDTree

from workflow_scripts.common.config import load_config
from workflow_scripts.geometry import machine as G


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module", params=["dem", "fem"])
def gap_set(request, cfg):
    gap = G.gaps(cfg)[request.param]
    return gap, G.build_components(cfg, gap)


def sagitta(radius, segments):
    """Largest distance between a circle and its inscribed N-gon (faceting error), m."""
    return radius * (1 - math.cos(math.pi / segments))


def test_closed_solids_watertight_outward(gap_set):
    _, comps = gap_set
    for name in G.CLOSED_COMPONENTS:
        p, t = comps[name]
        assert G.is_watertight(t), name
        assert G.signed_volume(p, t) > 0, name


def test_open_shells_manifold_and_consistent(gap_set):
    _, comps = gap_set
    for name in set(G.COMPONENTS) - set(G.CLOSED_COMPONENTS):
        _, t = comps[name]
        assert G.is_edge_manifold(t), name
        assert G.is_consistently_oriented(t), name


def test_cylinder_volume_is_inscribed_polygon_prism():
    # The polygon prism's volume is exactly pi r^2 h N sin(2 pi/N)/(2 pi): round-off tolerance.
    for n in (8, 36, 72):
        p, t = G.closed_cylinder(0.0095, 0.01, 0.16, n, 0.005)
        expected = math.pi * 0.0095 ** 2 * 0.15 * G.polygon_area_factor(n)
        assert G.signed_volume(p, t) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("handedness", ["right", "left"])
def test_flight_volume_and_handedness(cfg, handedness):
    s = cfg["geometry"]["screw"]
    ri, ro, t, pitch = s["shaft_diameter"] / 2, s["flight_diameter"] / 2, s["flight_thickness"], s["pitch"]
    n = 36
    pts, tri = G.helical_flight(ri, ro, t, pitch, 0.0, 0.15, n, handedness)
    assert G.is_watertight(tri)
    turns = (0.15 - t) / pitch
    analytic = math.pi * (ro ** 2 - ri ** 2) * t * turns
    # top = bottom + t e_z with vertical sides: volume = t * projected area of the polygonal
    # band, i.e. the analytic value times N_seg sin(dtheta)/(2 pi turns), to round-off.
    n_seg = math.ceil(turns * n - 1e-9)
    dtheta = 2 * math.pi * turns / n_seg
    faceted = analytic * n_seg * math.sin(dtheta) / (2 * math.pi * turns)
    assert G.signed_volume(pts, tri) == pytest.approx(faceted, rel=1e-10)
    assert abs(faceted / analytic - 1) < 1 - G.polygon_area_factor(n) + 1e-6
    # helix sense: along the outer edge, d(theta)/dz > 0 for right-handed, < 0 for left-handed
    outer = pts[np.isclose(np.hypot(pts[:, 0], pts[:, 1]), ro)]
    mid = outer[np.argsort(outer[:, 2])][::2]          # one of the two edges (bottom/top) per angle
    theta = np.unwrap(np.arctan2(mid[:, 1], mid[:, 0]))
    slope = np.polyfit(mid[:, 2], theta, 1)[0]
    assert slope == pytest.approx((2 * math.pi / pitch) * (1 if handedness == "right" else -1), rel=0.02)
    # the tip end lies on +x at the top of the screw (phase convention)
    tip = pts[np.argmax(pts[:, 2])]
    assert tip[2] == pytest.approx(0.15) and abs(math.atan2(tip[1], tip[0])) < 1e-9


def test_dimensions_match_table1(cfg, gap_set):
    gap, comps = gap_set
    g = cfg["geometry"]
    lay = G.screw_layout(cfg)
    for name, radius in (("screw_shaft", g["screw"]["shaft_diameter"] / 2),
                         ("screw_flight", g["screw"]["flight_diameter"] / 2),
                         ("casing", g["casing"]["radius"])):
        p, _ = comps[name]
        r = np.hypot(p[:, 0], p[:, 1])
        assert r.max() == pytest.approx(radius, abs=1e-12), name          # vertices on the circle
        assert p[:, 2].min() == pytest.approx(lay["z_rear"], abs=1e-12)
        assert p[:, 2].max() == pytest.approx(g["stations"]["z1"], abs=1e-12)
    assert lay["z_tip"] - lay["z_rear"] == pytest.approx(0.15)           # l_s = 15 cm
    p, _ = comps["screw_flight"]
    r = np.hypot(p[:, 0], p[:, 1])
    assert r.min() == pytest.approx(g["screw"]["shaft_diameter"] / 2, abs=1e-12)
    for name, sign in (("roll_upper", 1), ("roll_lower", -1)):
        p, _ = comps[name]
        R = g["rolls"]["diameter"] / 2
        centre = np.array([0.0, sign * (R + gap / 2), g["rolls"]["center_z"]])
        d = np.hypot(p[:, 1] - centre[1], p[:, 2] - centre[2])
        assert d.max() == pytest.approx(R, abs=1e-12)
        assert np.ptp(p[:, 0]) == pytest.approx(g["rolls"]["width"], abs=1e-12)
        # a vertex at the nip: the faceted gap equals the configured gap exactly
        assert np.abs(p[:, 1]).min() == pytest.approx(gap / 2, abs=1e-12)
    p, _ = comps["end_plate"]
    w = g["chamber"]["side"]
    assert np.ptp(p[:, 0]) == pytest.approx(w) and np.ptp(p[:, 1]) == pytest.approx(w)
    assert np.allclose(p[:, 2], g["stations"]["z1"])
    # area = square minus the casing's hole polygon (shoelace of its vertices): exact to round-off
    thetas, _ = G.casing_angles(cfg)
    hole = 0.5 * g["casing"]["radius"] ** 2 * np.sin(np.diff(thetas)).sum()
    assert G.surface_area(*comps["end_plate"]) == pytest.approx(w ** 2 - hole, rel=1e-12)
    p, _ = comps["cheek_plates"]
    assert np.allclose(np.abs(p[:, 0]), g["rolls"]["width"] / 2)
    assert p[:, 2].max() == pytest.approx(g["rolls"]["center_z"] + g["rolls"]["cheek_extent"])


def test_wall_normals_point_into_powder(cfg, gap_set):
    gap, comps = gap_set
    # casing barrel: normals towards the axis, rear disk towards +z
    p, t = comps["casing"]
    n, c = G.triangle_normals(p, t), G.triangle_centroids(p, t)
    barrel = ~np.isclose(n[:, 2], 1.0)
    radial = c[barrel, :2] / np.linalg.norm(c[barrel, :2], axis=1, keepdims=True)
    assert np.all(np.einsum("ij,ij->i", n[barrel, :2], radial) < -0.99)
    # chamber, cheek plates, hopper: normals point towards the axis line x = y = 0 (their domain
    # is convex around it)
    for name in ("chamber", "cheek_plates"):
        p, t = comps[name]
        n, c = G.triangle_normals(p, t), G.triangle_centroids(p, t)
        assert np.all(np.einsum("ij,ij->i", n[:, :2], -c[:, :2]) > 0), name
    p, t = comps["hopper"]
    n, c = G.triangle_normals(p, t), G.triangle_centroids(p, t)
    lay = G.screw_layout(cfg)
    inside = np.array([0.0, 0.0, 0.5 * (lay["hopper_z_start"] + lay["hopper_z_stop"])])
    to_inside = inside - c
    to_inside[:, 1] = 0
    assert np.all(np.einsum("ij,ij->i", n, to_inside) > 0)
    p, t = comps["end_plate"]
    assert np.allclose(G.triangle_normals(p, t)[:, 2], 1.0)


def test_hopper_opening_conforms_to_casing(cfg, gap_set):
    # The hopper's bottom edges coincide with the boundary edges of the casing opening.
    _, comps = gap_set
    both = G.merge(comps["casing"], comps["hopper"])
    edges, counts = G.edge_use(both[1])
    lay = G.screw_layout(cfg)
    mid = both[0][edges].mean(axis=1)
    in_band = (mid[:, 2] > lay["hopper_z_start"] - 1e-9) & (mid[:, 2] < lay["hopper_z_stop"] + 1e-9)
    on_seam = in_band & (mid[:, 1] > 0) & (mid[:, 1] < cfg["geometry"]["casing"]["radius"] + 1e-9)
    assert on_seam.sum() > 0
    assert np.all(counts[on_seam] == 2)
    assert G.is_edge_manifold(both[1])


def test_z2_formula_and_mesh_agree(cfg, gap_set):
    gap, comps = gap_set
    g = cfg["geometry"]
    R = g["rolls"]["diameter"] / 2
    z4 = g["rolls"]["center_z"]
    d = G.derived_quantities(cfg, gap, comps)
    w2 = g["chamber"]["side"] / 2
    # formula against an independent evaluation of y_s(z2) = w/2 (docs/method.md §1)
    ys = (R + gap / 2) - math.sqrt(R ** 2 - (d["z2_formula"] - z4) ** 2)
    assert ys == pytest.approx(w2, abs=1e-12)
    # mesh: the polygon lies between R cos(pi/N) and R from the centre; dz/dR at the crossing is
    # R / (z4 - z2), so |z2_mesh - z2| <= R/(z4 - z2) * sagitta
    n = g["mesh"]["roll_segments_per_turn"]
    bound = R / (z4 - d["z2_formula"]) * sagitta(R, n)
    for key in ("z2_mesh_upper", "z2_mesh_lower"):
        assert abs(d[key] - d["z2_formula"]) <= bound, key
    # docs/method.md §1: with g = 0.2 cm the rolls meet y = +-3 cm at z ~ 16.5 cm
    assert abs(d["z2_formula"] - g["stations"]["z2"]) < g["mesh"]["z2_tolerance"]
    # the chamber walls end where the rolls meet them
    assert comps["chamber"][0][:, 2].max() == pytest.approx(d["z2_formula"], abs=1e-12)


def test_z2_refusal(cfg):
    bad = load_config({"geometry": {"stations": {"z2": 0.17}}})
    d = G.derived_quantities(bad, 0.002)
    with pytest.raises(ValueError, match="stations.z2"):
        G.check_z2(bad, d)


def test_derived_quantities(cfg):
    d = G.derived_quantities(cfg, 0.0036)
    g = cfg["geometry"]
    assert d["flight_casing_clearance"] == pytest.approx(0.002)        # Mazor §3.1
    assert d["screw_rear_z"] == pytest.approx(0.0)
    rc, rs, rf = 0.0195, 0.0095, 0.0175
    channel = math.pi * (rc ** 2 - rs ** 2) * 0.0195 - math.pi * (rf ** 2 - rs ** 2) * 0.005
    assert d["channel_volume_per_pitch"] == pytest.approx(channel, rel=1e-12)
    assert 0 < d["flight_casing_clearance_faceted"] < d["flight_casing_clearance"]
    assert d["inlet_rectangle"]["x_max"] == pytest.approx(g["chamber"]["side"] / 2)


def test_short_screw_shifts_rear_end_not_tip():
    cfg = load_config({"geometry": {"screw": {"length": 0.06}, "hopper": {"z_start": 0.004, "length": 0.02}}})
    d = G.derived_quantities(cfg, 0.0036)
    assert d["screw_tip_z"] == pytest.approx(0.15) and d["screw_rear_z"] == pytest.approx(0.09)
    assert d["hopper_opening"]["z_start"] == pytest.approx(0.094)


def test_write_geometry_roundtrip(cfg, tmp_path):
    info = G.write_geometry(cfg, tmp_path)
    for path in G.output_files(tmp_path):
        assert Path(path).exists(), path
    for s in G.GAP_SETS:
        comps = G.build_components(cfg, info[s]["gap"])
        for name, (p, t) in comps.items():
            m = meshio.read(tmp_path / s / f"{name}.stl")
            tri = m.cells_dict["triangle"]
            assert len(tri) == len(t)
            # binary STL stores float32 (relative 6e-8, i.e. < 2e-8 m here): every written
            # triangle (9 coordinates) must have a generated twin within 1e-7 m
            a = p[t].reshape(len(t), -1)
            b = m.points[tri].reshape(len(tri), -1).astype(float)
            dist, _ = cKDTree(a).query(b)
            assert dist.max() < 1e-7, name
            # meshio keeps the vertex order, so orientation survives: same signed volume
            if name in G.CLOSED_COMPONENTS:
                assert G.signed_volume(m.points.astype(float), tri) == pytest.approx(G.signed_volume(p, t), rel=1e-5)
    assert not list(tmp_path.rglob("*.tmp*"))


@pytest.mark.tool
def test_geometry_rule_via_snakemake(tmp_path):
    # The real workflow builds the rule's declared outputs and they are valid meshes.
    from tests.rule_harness import run_rule

    run_rule(["geometry_fem", "geometry_dem"], tmp_path, scene="ci", allowed_rules=["geometry_fem", "geometry_dem"])
    out = tmp_path / "results" / "ci" / "geometry"
    for path in G.output_files(out):
        assert Path(path).stat().st_size > 0, path
    m = meshio.read(out / "dem" / "screw_flight.stl")
    assert G.is_watertight(m.cells_dict["triangle"])
