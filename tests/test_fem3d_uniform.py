"""3-D FEM (freefem/compaction3d): verification on the uniform symmetric feed.

Real FreeFEM runs on the scene uniform-feed-3d's coarse mesh (5 x 7 inlet nodes, 10 layers,
1200 tetrahedra), each once per module:

* ``short_run``: 6 spin-up steps (P1b, corner cap flow) with uniform pseudo-time steps (fem.time.spinup_cfl = 0), enough to
  check what must hold at every step: the discrete mass balance of the conservative density scheme
  (domain mass change = dt (in - out)), the prescribed inflow, fields mirror-symmetric in x and in y
  (mesh, feed and geometry are), the across-width gap tables;
* ``chamber_run`` (straight): the steady state (P2) of the chamber without the side-wall taper (rolls and cheek
  plates as wide as the 6 cm chamber, U = 2 mm/s: the plane-strain uniform-feed case extruded
  between two cheek plates with friction), with the acceptance tests: converged spin-up,
  mass in = mass out (1 %), the gap density of the 3-D mass balance
  rho_gap v_exit g w_R = rho_in ∫ v_z dA (2 %), symmetry in x and y of the steady fields;
* ``chamber_run`` (tapered): the README chamber (side walls tapering from 6 cm at z1 to the 3.8 cm rolls at
  z2, U = 1.27 mm/s, rho_gap 0.574) with frictionless chamber walls z1..z2 (fem.friction_chamber
  default 0; Mazor §2.4 gives friction on the rolls and cheek plates only), the same acceptance tests.
  It needs the associated cap flow of freefem/barotropic_cap.idp: with the
  corner flow rule the taper jams (rho -> 1 at the inlet edge of the tapered walls, with or without
  wall friction). With it, measured on this mesh: mu_chamber = 0 converges in 74 steps, first-layer
  density <= 0.43; 0.2 in 136 steps with a dense near-wall plug (first layer up to 0.81); 0.4 in
  126 steps with the inlet-corner cells at rho 0.996 and 237 MPa (peak roll pressure 65 MPa against
  25, symmetry only 5e-6), a jammed plug rather than a flow, so the friction is part of the case.
Plus cheap checks of the stage's refusals and post-processing.
"""
import os
import shutil

import meshio
import numpy as np
import pandas as pd
import pytest
from scipy.spatial import cKDTree

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config
from workflow_scripts.feed.inlet_field import (
    fem_inlet_nodes,
    uniform_feed,
    write_inlet_velocity,
)
from workflow_scripts.fem.balance import FeedRejected
from workflow_scripts.fem.plane_strain import FemError
from workflow_scripts.fem.three_d import (
    fem3d_parameters,
    gap_profile,
    run_fem3d,
    velocity_element,
    width_integral,
)

tool = pytest.mark.tool
needs_freefem = pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")

FEED = 1.27e-3   # m/s: rho_gap = 0.574 by the 3-D mass balance in the tapered chamber
RHO_TRUE, RHO_IN, SIDE, WIDTH, GAP = 1560.0, 0.30, 0.06, 0.038, 0.002
OMEGA_R = 2 * np.pi * 6 / 60 * 0.05


def config_3d(fem=None, **top):
    # the scene runs the straight chamber (rolls as wide as the chamber); these tests start from the
    # README's tapered chamber (roll width 3.8 cm) at the scene's mesh, and STRAIGHT below overrides it
    overlay = {"fem": fem or {}, "geometry": {"rolls": {"width": WIDTH}}, "feed": {"uniform_velocity": FEED}}
    overlay.update(top)
    return validate_config(load_config("uniform-feed-3d", overlay))


def write_feed(cfg, path, velocity=FEED):
    nodes = fem_inlet_nodes(cfg)
    times, vz = uniform_feed(nodes, velocity)
    return write_inlet_velocity(path, nodes, times, vz, 1.25)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fem3d_short")
    # P1b and the corner cap flow: the every-step facts depend on neither, and P1b costs 2.5 x less
    # per step than P2 (with the associated flow, P1b's Picard iterates broke the mirror symmetry by
    # 0.7 % within 6 steps; the converged P2 runs below carry the symmetry test of that rule)
    cfg = config_3d({"mesh": {"velocity_element_3d": "P1b"}, "cap_flow_rule": "corner",
                     "time": {"spinup_max_steps": 6, "spinup_cfl": 0.0, "spinup_step": 0.25}})
    summary = run_fem3d(cfg, write_feed(cfg, out / "inlet_velocity.txt"), out / "fem", log=out / "fem.log",
                        require_steady=False)
    return out / "fem", summary


STRAIGHT = {"geometry": {"rolls": {"width": SIDE}}, "feed": {"uniform_velocity": 2e-3}}   # rho_gap 0.573
# the acceptance chambers: overrides, feed [m/s], roll width [m], spin-up step bound (measured 26
# straight, 74 tapered; about 2x margin). make test runs the README's tapered machine; the straight
# one (cheek-plate friction denser at the edges) passes the same tests in the suite's long form,
# ROLLSIM_STRESS=full (with tests/stress/), which keeps make test within its 15-minute budget.
CHAMBERS = {"straight": (STRAIGHT, 2e-3, SIDE, 100), "tapered": ({}, FEED, WIDTH, 150)}
CHAMBER_CASES = sorted(CHAMBERS) if os.environ.get("ROLLSIM_STRESS") == "full" else ["tapered"]


@pytest.fixture(scope="module", params=CHAMBER_CASES)
def chamber_run(request, tmp_path_factory):
    overrides, feed, width, max_steps = CHAMBERS[request.param]
    out = tmp_path_factory.mktemp(f"fem3d_{request.param}")
    cfg = config_3d(**overrides)   # frictionless chamber walls by default (fem.friction_chamber)
    # require_steady: the stage itself refuses a run that did not reach a converged steady state
    summary = run_fem3d(cfg, write_feed(cfg, out / "inlet_velocity.txt", velocity=feed), out / "fem",
                        log=out / "fem.log", require_steady=True)
    return request.param, out / "fem", summary, feed, width, max_steps


# ------------------------------------------------------------------ every step (short run)
@tool
@needs_freefem
def test_discrete_mass_balance_every_step(short_run):
    # conservative upwind finite volumes with uniform steps: summing the density equations over
    # all cells leaves M^(n+1) - M^n = dt (mass_in - mass_out) exactly; the density solve is direct
    # (MUMPS), checkedSolve bounds its relative residual by 1e-6, so 1e-6 M is the bound we claim
    out, s = short_run
    steps = pd.read_csv(out / "run" / "steps.csv")
    spin = steps[steps["phase"] == "spinup"].reset_index(drop=True)
    assert len(spin) == 6
    dt = np.diff(spin["time"].to_numpy())
    dm = np.diff(spin["mass_total"].to_numpy())
    flux = (spin["mass_in"] - spin["mass_out"]).to_numpy()[1:]
    assert np.abs(dm - dt * flux).max() < 1e-6 * spin["mass_total"].max()
    assert np.abs(dt * flux).max() > 1e-3 * spin["mass_total"].max()   # the check is not vacuous


@tool
@needs_freefem
def test_inflow_is_the_prescribed_feed(short_run):
    # rho_s rho_in U w^2 over the 6 cm square: the nodal inlet velocity is uniform, so the face
    # quadrature is exact up to round-off
    out, _ = short_run
    mass = pd.read_csv(out / "mass_flux.csv")
    assert mass["mass_in"].iloc[0] == pytest.approx(RHO_TRUE * RHO_IN * FEED * SIDE ** 2, rel=1e-9)


def _mirror_errors(vtu):
    m = meshio.read(vtu)
    pts, tets = m.points, m.cells_dict["tetra"]
    centres = pts[tets].mean(axis=1)
    rho = np.asarray(m.cell_data_dict["relative_density"]["tetra"]).ravel()
    p = np.asarray(m.cell_data_dict["pressure"]["tetra"]).ravel()
    u = np.asarray(m.point_data["velocity"])
    out = {}
    for axis, flip in (("x", np.array([-1.0, 1.0, 1.0])), ("y", np.array([1.0, -1.0, 1.0]))):
        dist, j = cKDTree(centres).query(centres * flip)
        dp, jp = cKDTree(pts).query(pts * flip)
        assert max(dist.max(), dp.max()) < 1e-6 * np.ptp(pts, axis=0).max(), f"mesh not mirror-symmetric in {axis}"
        out[axis] = (np.abs(rho - rho[j]).max(), np.abs(p - p[j]).max() / np.abs(p).max(),
                     np.abs(u - u[jp] * flip).max() / np.abs(u).max())
    return out


@tool
@needs_freefem
def test_fields_mirror_symmetric_in_x_and_y(short_run):
    # Mesh (cube flags = 5 with even cell counts), feed and geometry are mirror-symmetric about
    # x = 0 and y = 0 and so is every operation of the solver: the fields are symmetric up to
    # round-off carried through the steps and amplified by the nonlinear iterations (measured after
    # six steps: 3e-9 with chamber-wall friction, 5e-7 with the frictionless walls of now). 1e-5 is
    # far below the solver tolerances (nonlinear 1e-4), so a lost symmetry (a bug breaks it at
    # O(1e-2)) cannot hide in it.
    out, _ = short_run
    for axis, (drho, dp, du) in _mirror_errors(sorted((out / "vtk").glob("*.vtu"))[-1]).items():
        assert drho < 1e-5 and dp < 1e-5 and du < 1e-5, (axis, drho, dp, du)


@tool
@needs_freefem
def test_gap_tables_across_the_width(short_run):
    out, s = short_run
    gap = pd.read_csv(out / "gap.csv")
    assert list(gap.columns) == ["time", "x", "rho", "p_top", "p_bottom"]
    cfg = config_3d()
    nx = cfg["fem"]["mesh"]["inlet_nx"]
    half = 0.5 * WIDTH
    g = gap.sort_values("x")
    assert np.allclose(g["x"], np.linspace(-half, half, nx), atol=1e-9)   # the vertex columns, cheek to cheek
    # y-symmetry: both rolls carry the same pressure; x-symmetry of the profile (as the fields)
    assert np.allclose(g["p_top"], g["p_bottom"], rtol=1e-7)
    assert np.allclose(g["rho"].to_numpy(), g["rho"].to_numpy()[::-1], atol=1e-7)
    # the width mean of the nodal gap density is the exact face mean up to the projection's smoothing
    mean_rho = width_integral(g["x"].to_numpy(), g["rho"].to_numpy()) / WIDTH
    assert mean_rho == pytest.approx(s["gap_density"], rel=0.1)
    prof = pd.read_csv(out / "roll_profile.csv")
    assert {"time", "roll", "x", "angle_deg", "pressure", "shear"} <= set(prof.columns)
    assert sorted(prof["x"].unique()) == pytest.approx(list(np.linspace(-half, half, nx)), abs=1e-9)
    assert s["roll_force_N"] > 0
    assert s["roll_force_per_width_N_per_m"] == pytest.approx(s["roll_force_N"] / WIDTH)


# ------------------------------------------- steady state, straight and tapered chambers (acceptance)
@tool
@needs_freefem
def test_chamber_reaches_a_converged_steady_state(chamber_run):
    _, _, s, _, _, max_steps = chamber_run
    assert s["spinup_converged"] and s["nonconverged_steps"] == 0 and s["spinup_steps"] < max_steps


@tool
@needs_freefem
def test_chamber_mass_in_equals_mass_out(chamber_run):
    # recorded fluxes [kg/s, whole width]; the spin-up stops at 1e-3, so 1 % is a margin of 10;
    # the inflow is the prescribed feed over the 6 cm square
    _, out, s, feed, _, _ = chamber_run
    mass = pd.read_csv(out / "mass_flux.csv")
    assert (np.abs(mass["mass_in"] - mass["mass_out"]) / mass["mass_in"]).max() < 0.01
    assert mass["mass_in"].iloc[0] == pytest.approx(RHO_TRUE * RHO_IN * feed * SIDE ** 2, rel=1e-9)


@tool
@needs_freefem
def test_chamber_gap_density_matches_3d_mass_balance(chamber_run):
    # rho_gap omega R g w_R = rho_in U w^2 (the powder entering over the 6 cm square leaves over the
    # rolls) if the ribbon leaves at the roll speed; the exit speed differs from omega R by the
    # forward slip past the neutral point (measured: gap density 0.9 % below the balance), so 2 %
    _, _, s, feed, width, _ = chamber_run
    assert s["gap_density_mass_balance"] == pytest.approx(RHO_IN * feed * SIDE ** 2 / (OMEGA_R * GAP * width), rel=1e-9)
    assert s["gap_density"] == pytest.approx(s["gap_density_mass_balance"], rel=0.02)


@tool
@needs_freefem
def test_chamber_steady_fields_mirror_symmetric(chamber_run):
    # as for the short run (measured: density 1e-11, relative pressure 1e-9, velocity 1e-11 at the
    # steady state); 1e-7 is far below the solver tolerances (nonlinear 1e-4)
    case, out, _, _, _, _ = chamber_run
    for axis, (drho, dp, du) in _mirror_errors(sorted((out / "vtk").glob("*.vtu"))[-1]).items():
        assert drho < 1e-7 and dp < 1e-7 and du < 1e-7, (axis, drho, dp, du)
    gap = pd.read_csv(out / "gap.csv").sort_values("x")
    assert np.allclose(gap["p_top"], gap["p_bottom"], rtol=1e-7)
    assert np.allclose(gap["rho"].to_numpy(), gap["rho"].to_numpy()[::-1], atol=1e-7)
    if case == "straight":
        # cheek-plate friction holds the powder back at the edges: the cheek columns are denser than
        # the middle (the plane-strain case cannot show this; in the taper the middle is denser)
        assert gap["rho"].iloc[0] > gap["rho"].iloc[len(gap) // 2]


def test_inlet_file_of_another_mesh_is_refused(tmp_path):
    # the inlet contract's nodes must be the mesh's inlet vertices (FreeFEM checks it again, per
    # vertex): a file written for 7 x 7 nodes fed to the 5 x 7 mesh is refused before FreeFEM
    cfg = config_3d()
    inlet = write_feed(config_3d({"mesh": {"inlet_nx": 7}}), tmp_path / "inlet_velocity.txt")
    with pytest.raises(FemError, match="inlet_nx x inlet_ny = 35"):
        run_fem3d(cfg, inlet, tmp_path / "fem")
    assert not (tmp_path / "fem" / "run").exists()


# ----------------------------------------------------------------------- cheap checks
def test_parameters_carry_the_width_direction():
    cfg = config_3d()
    p = fem3d_parameters(cfg, "inlet_velocity.txt")
    assert p["inletNx"] == cfg["fem"]["mesh"]["inlet_nx"] and p["inletNy"] == cfg["fem"]["mesh"]["inlet_ny"]
    assert p["cheekHalf"] == pytest.approx(0.5 * WIDTH)
    assert velocity_element(cfg) == "P2"
    # Mazor §2.4: friction on the cheek plates (muWall in 3-D), none on the chamber walls by default
    assert p["muWall"] == cfg["fem"]["friction_cheek"] and p["muChamber"] == 0.0


def test_rolls_wider_than_the_chamber_are_refused():
    cfg = config_3d()
    cfg["geometry"]["rolls"]["width"] = 0.07
    with pytest.raises(ValueError, match="geometry.rolls.width"):
        fem3d_parameters(cfg, "inlet_velocity.txt")


def test_feed_the_rolls_cannot_take_is_refused_before_freefem(tmp_path):
    cfg = config_3d()
    inlet = write_feed(cfg, tmp_path / "inlet_velocity.txt", velocity=5e-3)   # needs rho_gap 2.3
    with pytest.raises(FeedRejected, match="gap relative density"):
        run_fem3d(cfg, inlet, tmp_path / "fem")
    assert not (tmp_path / "fem" / "run").exists()


def test_plane_strain_config_is_refused():
    with pytest.raises(FemError, match="fem.dimension = 2"):
        run_fem3d(config_3d({"dimension": 2}), "unused", "unused")


def test_gap_profile_is_the_trapezoidal_mean_over_y():
    # rho linear in y on 5 points of [-1, 1]: the trapezoidal mean is exact (the mid value)
    y = np.linspace(-1, 1, 5)
    raw = pd.DataFrame({"step": 0, "time": 0.0, "x": 0.0, "y": y, "rho": 0.5 + 0.1 * y})
    assert gap_profile(raw)["rho"].iloc[0] == pytest.approx(0.5, abs=1e-15)
    assert width_integral(np.array([1.0, -1.0]), np.array([2.0, 2.0])) == pytest.approx(4.0)
