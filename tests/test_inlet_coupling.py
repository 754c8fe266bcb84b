"""Flux coupling, wall correction and conservative transfer at the DEM -> FEM inlet (docs/inlet_coupling.md).

Synthetic fields with known answers (a uniform plug filling the chamber section, the Lucy plane
marginal, the FEM's face weights) and the committed ci DEM fixture (tests/fixtures/dem_ci).
"""
import json
from pathlib import Path

import numpy as np
import pytest

from workflow_scripts.bridge import coarse_grain as bridge_coarse_grain
from workflow_scripts.bridge import phase_average as bridge_phase_average
from workflow_scripts.bridge import regrid as bridge_regrid
from workflow_scripts.bridge import steady_state as bridge_steady_state
from workflow_scripts.bridge.cg import (
    PlaneGrid,
    coarse_grain,
    kernel_weight_matrix,
    lucy_marginal,
    with_mirror_images,
)
from workflow_scripts.bridge.keys import regrid as keys_regrid
from workflow_scripts.common.config import deep_merge, load_config
from workflow_scripts.common.validation import ConfigError, validate_config
from workflow_scripts.feed.inlet_field import inlet_face_weights

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "dem_ci"
W, Z1, D = 0.06, 0.15, 0.005          # chamber side, inlet plane, CG width [m] (ci values)
SECTION = {"coarse_graining": {"grid": "section", "wall_correction": "mirror"}}
EQ10 = {"coarse_graining": {"grid": "eq10", "side": 0.045, "wall_correction": "none"}}   # the paper's rule
RESOLUTIONS = ((5, 7), (7, 10), (10, 15), (20, 21))


def plug(spacing=0.001, v=(0.001, 0.002, 0.01), radius=4e-4):
    """Point-like particles on a lattice filling |x|, |y| <= W/2 and |z - z1| <= D + 3 spacings,
    half a spacing off the walls (so the mirror images continue the lattice exactly), all moving at
    ``v``. Bulk solid fraction nu0 = V/spacing³, flux nu0 v."""
    half = 0.5 * W
    xs = -half + spacing * (np.arange(round(W / spacing)) + 0.5)
    zs = Z1 - D - 3 * spacing + spacing * (np.arange(round((2 * D + 6 * spacing) / spacing)) + 0.5)
    X, Y, Zz = np.meshgrid(xs, xs, zs, indexing="ij")
    pos = np.column_stack([X.ravel(), Y.ravel(), Zz.ravel()])
    n = len(pos)
    nu0 = 4.0 / 3.0 * np.pi * radius**3 / spacing**3
    return pos, np.tile(v, (n, 1)), np.full(n, 1e-6), np.full(n, radius), nu0


def fields(nodes, pos, vel, mass, radius, mirror):
    if mirror:
        pos, vel, mass, radius = with_mirror_images(pos, vel, mass, radius, 0.5 * W, 0.5 * W, D)
    return coarse_grain(kernel_weight_matrix(nodes, pos, D), mass, vel, radius)


# ------------------------------------------------------------------------------ CG: the flux field
def test_solid_flux_is_the_volume_weighted_velocity_sum():
    rng = np.random.default_rng(3)
    pos = np.column_stack([rng.uniform(-0.02, 0.02, (400, 2)), rng.uniform(Z1 - D, Z1 + D, 400)])
    vel = rng.normal(0, 0.01, (400, 3))
    radius = rng.uniform(1.8e-3, 2.2e-3, 400)
    volume = 4 / 3 * np.pi * radius**3
    rho_s = 1560.0
    nodes = PlaneGrid(9, 9, 0.03, Z1).nodes()
    Wm = kernel_weight_matrix(nodes, pos, D)
    f = coarse_grain(Wm, rho_s * volume, vel, radius)
    np.testing.assert_allclose(f.solid_flux, Wm.toarray() @ (volume[:, None] * vel), rtol=1e-12, atol=1e-18)
    # one material density: q = p/rho_s exactly (the flux the old sidecar derived from p)
    np.testing.assert_allclose(f.solid_flux, f.momentum / rho_s, rtol=1e-12, atol=1e-18)


# --------------------------------------------------------------------------- wall correction
def test_mirror_gives_the_uniform_plug_up_to_walls_and_corners():
    """A uniform plug: with mirror particles the solid fraction and flux are the bulk values at
    every cell-centred node of the section, including the wall and corner cells; on the bare
    kernel a point on a wall sees half, a corner a quarter (Lucy weight beyond a plane: 1/2).
    Tolerance 1e-4: the lattice sum of the kernel at spacing D/5 (measured 2e-5, uniform)."""
    pos, vel, mass, radius, nu0 = plug()
    grid = PlaneGrid(30, 30, W, Z1, "section")
    corr = fields(grid.nodes(), pos, vel, mass, radius, mirror=True)
    np.testing.assert_allclose(corr.solid_fraction / nu0, 1.0, atol=1e-4)
    np.testing.assert_allclose(corr.solid_flux[:, 2] / (nu0 * 0.01), 1.0, atol=1e-4)
    # the images reverse the normal velocity: q_x is kept along the y walls (tangential) and vanishes
    # on the x walls, where it is normal (a wall takes no flux through it)
    away = np.abs(grid.nodes()[:, 0]) < 0.5 * W - D
    np.testing.assert_allclose(corr.solid_flux[away, 0] / (nu0 * 0.001), 1.0, atol=1e-4)
    assert corr.solid_flux[~away, 0].min() / (nu0 * 0.001) < 0.6
    bare = fields(grid.nodes(), pos, vel, mass, radius, mirror=False)
    assert bare.solid_fraction.min() / nu0 < 0.6                                      # corner cell
    h = 0.5 * W
    pts = np.array([[h, 0.0, Z1], [h, h, Z1], [0.0, 0.0, Z1]])                        # wall, corner, centre
    on_wall = fields(pts, pos, vel, mass, radius, mirror=False).solid_fraction / nu0
    np.testing.assert_allclose(on_wall, [0.5, 0.25, 1.0], atol=1e-3)
    np.testing.assert_allclose(fields(pts, pos, vel, mass, radius, mirror=True).solid_fraction / nu0, 1.0,
                               atol=1e-4)


def test_section_flow_is_the_plane_marginal_sum():
    """Per snapshot, Σ_i A_i q_z,i over the section grid = Σ_j V_j v_z,j ψ(z1 − z_j) with mirror
    particles (every particle's in-section weight is its plane marginal); without them particles
    near the walls lose weight. Tolerance 2e-3: midpoint rule of the Lucy kernel at dx ≈ D/3."""
    rng = np.random.default_rng(5)
    n = 3000
    pos = np.column_stack([rng.uniform(-0.5 * W, 0.5 * W, (n, 2)), rng.uniform(Z1 - 1.2 * D, Z1 + 1.2 * D, n)])
    vel = np.column_stack([rng.normal(0, 0.01, (n, 2)), rng.uniform(0.0, 0.02, n)])
    radius = rng.uniform(1.8e-3, 2.2e-3, n)
    volume = 4 / 3 * np.pi * radius**3
    exact = float(np.sum(volume * vel[:, 2] * lucy_marginal(Z1 - pos[:, 2], D)))
    grid = PlaneGrid(39, 25, W, Z1, "section")
    for mirror, lo, hi in ((True, -2e-3, 2e-3), (False, -0.5, -0.02)):
        q = fields(grid.nodes(), pos, vel, 1560 * volume, radius, mirror).solid_flux[:, 2]
        err = q.sum() * grid.dx * grid.dy / exact - 1.0
        assert lo < err < hi, (mirror, err)
    # the marginal itself integrates to one
    s = np.linspace(-D, D, 20001)
    assert np.trapezoid(lucy_marginal(s, D), s) == pytest.approx(1.0, abs=1e-8)


def test_config_rules_for_the_wall_correction_and_the_flux_mask():
    base = load_config("ci")
    with pytest.raises(ConfigError, match="needs coarse_graining.grid = section"):
        validate_config(deep_merge(base, {"coarse_graining": {"grid": "eq10", "side": 0.045, "wall_correction": "mirror"}}))
    with pytest.raises(ConfigError, match="regrid.coupling = flux"):
        validate_config(deep_merge(base, {"regrid": {"min_solid_fraction": 0.1}}))
    cfg = validate_config(deep_merge(base, SECTION))          # Eq. 10's upper bound does not apply
    assert cfg["regrid"]["coupling"] == "flux" and cfg["regrid"]["transfer"] == "conservative"
    validate_config(deep_merge(base, {"regrid": {"coupling": "velocity", "min_solid_fraction": 0.1}}))


# ------------------------------------------------------------------------ FEM face weights
def test_fem_face_weights_are_freefems_p1_integrals():
    """FreeFEM's int2d(Th, lInlet)(N_k) on cube(4, 6, ., flags = 5), in units of cell area / 6
    (printed by FreeFEM 4 for this mesh): the diagonals alternate with the cell parity."""
    freefem = np.array([[1, 4, 2, 4, 1], [4, 4, 8, 4, 4], [2, 8, 4, 8, 2], [4, 4, 8, 4, 4],
                        [2, 8, 4, 8, 2], [4, 4, 8, 4, 4], [1, 4, 2, 4, 1]], float)
    cfg = deep_merge(load_config("ci"), {"fem": {"dimension": 3, "mesh": {"inlet_nx": 5, "inlet_ny": 7}}})
    cell = (W / 4) * (W / 6)
    np.testing.assert_allclose(inlet_face_weights(cfg, rule="fem").reshape(7, 5), freefem * cell / 6, rtol=1e-12)
    trap = inlet_face_weights(cfg, rule="trapezoid")
    assert trap.sum() == pytest.approx(W * W, rel=1e-12) and trap[0] == pytest.approx(cell / 4)
    for nx, ny in RESOLUTIONS:
        c = deep_merge(cfg, {"fem": {"mesh": {"inlet_nx": nx, "inlet_ny": ny}}})
        assert inlet_face_weights(c, rule="fem").sum() == pytest.approx(W * W, rel=1e-12)


# ------------------------------------------------------- the chain on a synthetic plug, 3-D inlet
def test_uniform_plug_feeds_its_flux_at_every_fem_node():
    """The plug through the chain's regrid: flux coupling at rho_in gives v_FEM = nu0 v0 / rho_in at
    every FEM node (section grid + mirror: the CG field is uniform up to the walls; Keys reproduces
    constants, the conservative scale is then 1), i.e. rho_in ∫ v_FEM dA = nu0 v0 W²."""
    pos, vel, mass, radius, nu0 = plug()
    cfg = validate_config(deep_merge(load_config("ci", "ci-3d"), SECTION))
    grid = PlaneGrid.from_config(cfg)
    f = fields(grid.nodes(), pos, vel, mass, radius, mirror=True)
    ny, nx = grid.shape
    avg = {"solid_flux": f.solid_flux.T.reshape(1, 3, ny, nx), "mask": np.zeros((1, ny, nx), bool),
           "solid_fraction": f.solid_fraction.reshape(1, ny, nx), "x": grid.x, "y": grid.y,
           "phase_time": np.array([0.0])}
    meta = {"grid": grid.metadata(), "period": 1.25}
    nodes, times, vz, period, md = bridge_regrid.regrid_inlet(cfg, avg, meta)
    rho_in = cfg["fem"]["inlet_relative_density"]
    np.testing.assert_allclose(vz * rho_in / (nu0 * 0.01), 1.0, atol=2e-4)
    assert md["coupling"] == "flux" and md["scale_range"][0] == pytest.approx(1.0, abs=2e-4)


# ------------------------------------------------------------------------- the ci DEM fixture
@pytest.fixture(scope="module")
def fixture_averages(tmp_path_factory):
    if not (FIXTURE / "run.json").exists():
        pytest.skip("DEM fixture not present")
    out = tmp_path_factory.mktemp("coupling")
    cfg = load_config("ci", "ci-3d")
    steady = bridge_steady_state.run(cfg, FIXTURE / "throughput.csv", FIXTURE / "run.json",
                                     out / "s.json", out / "s.csv", out / "s.png")
    res = {}
    for name, over in (("eq10", EQ10), ("section", SECTION)):
        c = validate_config(deep_merge(cfg, over))
        arrays, meta = bridge_coarse_grain.coarse_grain_stream(c, FIXTURE / "slab", FIXTURE / "run.json", steady)
        res[name] = (c, *bridge_phase_average.average(arrays, meta), arrays, meta)
    return steady, res


def _regrid(cfg, avg, meta, steady, **over):
    c = validate_config(deep_merge(cfg, over))
    return c, bridge_regrid.regrid_inlet(c, avg, meta, steady)


def test_flux_coupling_feeds_the_dem_flow_at_every_inlet_resolution(fixture_averages):
    """Conservation on real data: with the conservative transfer the FEM's own face integral
    (P1 weights) of rho_in v_FEM equals the CG flow Σ A_i <q_z>_i in every phase to round-off, so the
    period-mean inflow is the same for 5x7 … 20x21 inlets (flat within 0.5 %, measured 1e-15), and it
    is the DEM's plane throughput at z1 within 2 % (measured +0.3 %: both count the same particles
    crossing z1, the CG smoothing them over ±D). The point (Keys) values miss by up to +28 % at 5x7."""
    steady, res = fixture_averages
    cfg, avg, meta, *_ = res["section"]
    rho_in = cfg["fem"]["inlet_relative_density"]
    cg_flow = bridge_regrid.cg_flow_per_phase(avg["solid_flux"][:, 2], meta)
    means, point = [], []
    for nx, ny in RESOLUTIONS:
        c, (nodes, times, vz, period, md) = _regrid(cfg, avg, meta, steady, fem={"mesh": {"inlet_nx": nx, "inlet_ny": ny}})
        fem = rho_in * vz @ inlet_face_weights(c, rule="fem")
        np.testing.assert_allclose(fem, cg_flow, rtol=1e-10)
        means.append(md["fem_over_dem_solid_flow"])
        _, (*_, mdp) = _regrid(c, avg, meta, steady, regrid={"transfer": "point"})
        point.append(mdp["fem_over_dem_solid_flow"])
    assert np.ptp(means) < 0.005 * np.mean(means)
    assert abs(means[0] - 1.0) < 0.02, means
    assert max(abs(p - 1.0) for p in point) > 0.05, point        # what the transfer corrects


def test_velocity_coupling_is_the_keys_velocity_and_overfeeds(fixture_averages):
    """coupling velocity = the paper's feed, unchanged: Keys of <v_z> with the CG mask and the
    outside policy, no scaling; it overfeeds the FEM (measured 1.44 x the DEM flow on 5x7, Eq. 10
    grid) where the flux coupling gives 1.00."""
    steady, res = fixture_averages
    cfg, avg, meta, *_ = res["eq10"]
    c, (nodes, times, vz, period, md) = _regrid(cfg, avg, meta, steady, regrid={"coupling": "velocity"})
    want, _ = keys_regrid(avg["velocity"][:, 2], avg["mask"], avg["x"], avg["y"], nodes, "nearest_valid")
    assert np.array_equal(vz, want)
    assert md["coupling"] == "velocity" and md["transfer"] == "point" and "scale_range" not in md
    assert md["fem_over_dem_solid_flow"] > 1.3
    _, (*_, mdf) = _regrid(cfg, avg, meta, steady)
    assert abs(mdf["fem_over_dem_solid_flow"] - 1.0) < 0.03        # Eq. 10 grid: the CG square misses 1 %


def test_cg_flux_against_the_dem_throughput_with_the_section_grid(fixture_averages):
    """Snapshot mean of Σ A_i q_z,i against the plane count at z1 over the recording window: the
    section grid sees the whole section (measured 1.004); the Eq. 10 square misses the kernel weight
    outside its nodes (0.990). Tolerance: 3 standard errors of the snapshot mean (3.5 % each)."""
    import pandas as pd
    steady, res = fixture_averages
    tp = pd.read_csv(FIXTURE / "throughput.csv")
    z1 = tp[(tp["station"] == "z1") & (tp["time"] > steady["t_record_start"] + 1e-9)
            & (tp["time"] <= steady["t_record_end"] + 1e-9)]
    q_dem = z1["volume"].sum() / (len(z1) * 0.01)
    flows = {}
    for name in ("eq10", "section"):
        *_, arrays, meta = res[name]
        g = meta["grid"]
        fl = arrays["solid_flux"][:, 2].sum(axis=(1, 2)) * g["dx"] * g["dy"]
        se = fl.std(ddof=1) / np.sqrt(len(fl))
        assert abs(fl.mean() - q_dem) < 3 * se
        flows[name] = fl.mean()
    assert flows["section"] > flows["eq10"]                  # the section grid adds the edge band
    assert res["section"][-1]["mirror_images_per_snapshot"] > 0
    assert json.loads(json.dumps(res["section"][2]["wall_correction"])) == "mirror"


def test_projection_averages_cg_noise_that_point_sampling_keeps():
    # A coarse FEM inlet (5 x 7 nodes, 1.5 x 1 cm apart) under a fine CG grid (39 x 25, 1.5 x 2.4 mm):
    # a node-to-node checkerboard of amplitude A on the unit field survives point sampling where the
    # FEM nodes fall near CG nodes, while the hat-function average over each node's 1-2 cm support
    # (about 60 CG nodes) cancels it to O(A / 60). A uniform field stays uniform to round-off.
    from workflow_scripts.bridge.regrid import projected_field

    x = np.linspace(-0.03, 0.03, 39)
    y = np.linspace(-0.03, 0.03, 25)
    chequer = 0.8 * (-1.0) ** np.add.outer(np.arange(25), np.arange(39))
    values = np.stack([np.ones((25, 39)), 1.0 + chequer])
    mask = np.zeros(values.shape, bool)
    node_x, node_y = np.linspace(-0.03, 0.03, 5), np.linspace(-0.03, 0.03, 7)
    v, _ = projected_field(values, mask, x, y, node_x, node_y, "nearest_valid")
    np.testing.assert_allclose(v[0], 1.0, rtol=1e-12)
    assert np.abs(v[1] - 1.0).max() < 0.08
    point, _ = keys_regrid(values[1], mask[1], x, y, np.column_stack([np.tile(node_x, 7), np.repeat(node_y, 5)]),
                      "nearest_valid")
    assert np.abs(point - 1.0).max() > 0.5
