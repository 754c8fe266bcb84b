"""The elastoplastic plane-strain FEM (fem.model dpc, freefem/fem/plane_strain/elastoplastic.edp).

On the uniform-feed-dpc scene (the CI mesh, 11 x 16, union jack; the inlet face between the rolls
at the feed's fill angle, 12.5 deg, the feed flux held; the nip starts at the feed density, fem.time.prefill_nip off): the stage reaches
a steady state in which mass leaves at the rate it enters, the two rolls carry mirror-image
tractions, the powder leaves the traction-free gap faster than the roll surface (so the gap density
lies below the a-priori balance, which assumes the roll speed), and the neutral point lies between
the gap and the inlet face. In physical time (fem.time.mode periodic) a pulsating feed becomes a
periodic state that keeps the period's mass and the steady ribbon's mean density, and its pulsation
reaches the gap. The Newton iteration's Jacobian is the derivative of its residual. The config
refuses what the model cannot run before any solve.
"""
import shutil

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import ConfigError, validate_config
from workflow_scripts.feed.inlet_field import fem_inlet_nodes, make_feed, screw_period, write_inlet_velocity
from workflow_scripts.fem.elastoplastic import (
    elastic_unloading,
    inlet_face,
    map_inlet_to_face,
    springback_summary,
    with_inlet_angle,
)
from workflow_scripts.fem.solve import run_fem

SCENES = ("uniform-feed-dpc",)


def needs_freefem(test):
    """A test that runs the real FreeFEM (marked tool; skipped where FreeFEM is not installed)."""
    test = pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")(test)
    return pytest.mark.tool(test)


def dpc_config(**fem):
    return validate_config(load_config(*SCENES, {"fem": fem}))


@pytest.fixture(scope="module")
def dpc_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dpc")
    # the scene's grid as union jack (two triangles per cell): the same physics in about a third
    # of the scene's criss-cross time
    cfg = dpc_config(mesh={"pattern": "union_jack"})
    nodes, times, vz, period, meta = make_feed(cfg)
    inlet = write_inlet_velocity(tmp / "inlet_velocity.txt", nodes, times, vz, period, meta)
    summary = run_fem(cfg, inlet, tmp / "fem")    # raises FemError unless steady
    return cfg, summary, tmp / "fem"


PULSE = 0.1          # -, the feed's flow pulsation 1 + PULSE cos(2 pi t / T_S)
PULSE_STEPS = 50     # physical-time steps per screw period (dt 0.025 s)


@pytest.fixture(scope="module")
def periodic_run(tmp_path_factory):
    """The fixture's mesh and feed, its flow pulsating by +-10 % at the screw period (8 phases), in
    physical time (fem.time.mode periodic): transient periods until periodic, one recorded period."""
    tmp = tmp_path_factory.mktemp("dpc_periodic")
    period = screw_period(dpc_config())
    cfg = dpc_config(mesh={"pattern": "union_jack"}, output={"vtk_every": 0},
                     time={"mode": "periodic", "screw_periods": 1, "step": period / PULSE_STEPS})
    nodes = fem_inlet_nodes(cfg)
    times = np.arange(8) * period / 8
    flow = 1.0 + PULSE * np.cos(2 * np.pi * times / period)
    vz = float(cfg["feed"]["uniform_velocity"]) * flow[:, None] * np.ones(len(nodes))[None, :]
    inlet = write_inlet_velocity(tmp / "inlet_velocity.txt", nodes, times, vz, period)
    summary = run_fem(cfg, inlet, tmp / "fem")    # raises FemError unless periodic with the period's mass kept
    return cfg, summary, tmp / "fem"


def test_face_mapping_conserves_the_volume_flux_of_every_segment():
    """Node k moves to y_k h / H with its velocity times H / h: the trapezoidal flux of each segment
    between nodes, and of the whole face, is the chamber section's to round-off."""
    cfg = dpc_config()
    half_chamber = 0.5 * float(cfg["geometry"]["chamber"]["side"])
    face = inlet_face(cfg, 12.5)
    y = np.linspace(-half_chamber, half_chamber, 11)
    nodes = np.column_stack([np.zeros_like(y), y])
    vz = np.vstack([0.002 * (1 + 0.5 * np.cos(3 * y / half_chamber)), 0.001 * (1 + y / half_chamber)])
    new_nodes, new_vz = map_inlet_to_face(nodes, vz, half_chamber, face["inletHalf"])
    assert new_nodes[-1, 1] == pytest.approx(face["inletHalf"], rel=1e-15)
    for phase in range(2):
        seg = 0.5 * (vz[phase, 1:] + vz[phase, :-1]) * np.diff(y)
        new_seg = 0.5 * (new_vz[phase, 1:] + new_vz[phase, :-1]) * np.diff(new_nodes[:, 1])
        np.testing.assert_allclose(new_seg, seg, rtol=1e-13)


def test_elastic_unloading_inverts_isotropic_elasticity():
    """Two cells at E = 100 MPa, nu = 0.25: a uniaxial stress -s across the ribbon recovers
    eps_yy = -s/E and eps_zz = eps_xx = nu s/E; a hydrostatic pressure p recovers the volume
    strain -p/K, K = E / (3 (1 - 2 nu)); each relaxed density is rho exp(tr eps_e), and the section's
    relaxed thickness sums the two cells' stretches exp(-eps_yy)."""
    E, nu, s, p = 1.0e8, 0.25, 2.0e6, 3.0e6
    section = pd.DataFrame({"y": [-0.5e-3, 0.5e-3], "length": [1e-3, 1e-3], "rho": [0.6, 0.6],
                            "rho_plastic": [0.59, 0.59], "sigma_zz": [0.0, -p], "sigma_yy": [-s, -p],
                            "sigma_xx": [0.0, -p], "sigma_zy": [0.0, 0.0]})
    out = elastic_unloading(section, lambda r: np.full_like(r, E), lambda r: np.full_like(r, nu))
    uni, hyd = out.iloc[0], out.iloc[1]
    assert uni["eps_yy"] == pytest.approx(-s / E, rel=1e-12)
    assert uni["eps_zz"] == pytest.approx(nu * s / E, rel=1e-12) and uni["eps_xx"] == pytest.approx(nu * s / E, rel=1e-12)
    assert hyd["elastic_volume_strain"] == pytest.approx(-p / (E / (3 * (1 - 2 * nu))), rel=1e-12)
    np.testing.assert_allclose(out["rho_relaxed"], 0.6 * np.exp(out["elastic_volume_strain"]), rtol=1e-14)
    summary = springback_summary(out, 2e-3)
    assert summary["ribbon_relaxed_thickness_m"] == pytest.approx(1e-3 * (np.exp(s / E) + np.exp(-hyd["eps_yy"])), rel=1e-12)
    assert summary["ribbon_relaxed_density"] < 0.6


def test_config_refuses_what_the_elastoplastic_model_cannot_run():
    """Each refusal names the key, before any stage runs: in 3-D the penalty contact and the
    second-order carry (the 3-D case has neither), a face off the rolls, a physical time step whose
    gap Courant number exceeds fem.dpc.max_gap_courant (the scene's 0.05 s: 7.9)."""
    three_d = {"dimension": 3, "mesh": {"inlet_nx": 5}}
    for overlay, key in (({**three_d, "dpc": {"carry_order": 1, "contact": "penalty"}}, "fem.dpc.contact"),
                         ({**three_d, "dpc": {"carry_order": 2}}, "fem.dpc.carry_order"),
                         ({"time": {"mode": "periodic", "step": 0.05}}, "fem.time.step"),
                         ({"dpc": {"inlet_angle_deg": 70.0}}, "fem.dpc.inlet_angle_deg")):
        with pytest.raises(ConfigError) as err:
            dpc_config(**overlay)
        assert any(p.key == key for p in err.value.problems), (overlay, str(err.value))
    with pytest.raises(ConfigError, match="fem.model"):
        dpc_config(model="elastic")


def test_fill_rule_puts_the_face_where_the_feed_density_carries_the_feed():
    """fem.dpc.inlet_face fill: at the fill angle Johanson's no-slip density (his nip-region
    relation, workflow_scripts.johanson.theory.nip_density_ratio, written independently) equals the
    feed density; the face is fill_angle_factor times it, grows with the feed and the gap, is the
    configured angle with the fixed rule, and a factor that leaves the rolls is refused by name."""
    from workflow_scripts.fem.elastoplastic import fill_angle_deg
    from workflow_scripts.fem.plane_strain import FemError, dpc_face_config
    from workflow_scripts.johanson.theory import nip_density_ratio

    cfg = dpc_config()
    rolls, rho_in = cfg["geometry"]["rolls"], float(cfg["fem"]["inlet_relative_density"])
    gap, diameter = float(rolls["gap"]), float(rolls["diameter"])
    angles = []
    for rho_gap in (0.5, 0.573, 0.7, 0.85):
        fill = fill_angle_deg(rho_gap, rho_in, gap, diameter)
        assert rho_gap * nip_density_ratio(np.radians(fill), gap, diameter) == pytest.approx(rho_in, rel=1e-12)
        face = with_inlet_angle(cfg, rho_gap)["fem"]["dpc"]["inlet_angle_deg"]
        assert face == pytest.approx(float(cfg["fem"]["dpc"]["fill_angle_factor"]) * fill, rel=1e-12)
        angles.append(face)
    assert np.all(np.diff(angles) > 0)
    assert fill_angle_deg(0.7, rho_in, 1.75 * gap, diameter) > fill_angle_deg(0.7, rho_in, gap, diameter)
    assert fill_angle_deg(rho_in, rho_in, gap, diameter) == 0.0
    fixed = dpc_config(dpc={"inlet_face": "fixed"})
    assert with_inlet_angle(fixed, 0.85)["fem"]["dpc"]["inlet_angle_deg"] == fixed["fem"]["dpc"]["inlet_angle_deg"]
    wide = validate_config(load_config(*SCENES, {"geometry": {"rolls": {"gap": 0.0035}},
                                                 "fem": {"dpc": {"inlet_face": "fill", "fill_angle_factor": 3.0}}}))
    with pytest.raises(FemError, match="fem.dpc.fill_angle_factor"):   # 3 x 24 deg, past the rolls' 65 deg
        dpc_face_config(wide, {"gap_density_required": 0.95})


@needs_freefem
def test_steady_state_conserves_mass(dpc_run):
    """Every recorded quantity is of a converged steady state: mass out = mass in within the steady
    tolerance (1e-4; the conservative upwind density is exact at a steady state)."""
    cfg, summary, out = dpc_run
    assert summary["model"] == "dpc" and summary["spinup_converged"] and summary["nonconverged_steps"] == 0
    mass = pd.read_csv(out / "mass_flux.csv")
    tol = float(cfg["fem"]["dpc"]["steady_tolerance"])
    assert (abs(mass["mass_out"] / mass["mass_in"] - 1.0) < tol).all()
    history = pd.read_csv(out / "solver_history.csv")
    assert (history["phase"] == "spinup").sum() == summary["spinup_steps"]


@needs_freefem
def test_rolls_carry_mirror_image_tractions(dpc_run):
    """Symmetric feed on the mirror-symmetric mesh (odd inlet_ny): top and bottom roll profiles agree
    to 1e-6 of the peak pressure, the Newton iteration's relative stopping tolerance."""
    _, _, out = dpc_run
    prof = pd.read_csv(out / "roll_profile.csv")
    top = prof[prof["roll"] == "top"].sort_values("angle_deg")
    bottom = prof[prof["roll"] == "bottom"].sort_values("angle_deg")
    np.testing.assert_array_equal(top["angle_deg"].to_numpy(), bottom["angle_deg"].to_numpy())
    peak = top["pressure"].max()
    assert np.abs(top["pressure"].to_numpy() - bottom["pressure"].to_numpy()).max() < 1e-6 * peak
    assert np.abs(top["shear"].to_numpy() - bottom["shear"].to_numpy()).max() < 1e-6 * peak


@needs_freefem
def test_forward_slip_at_the_free_gap(dpc_run):
    """Rolling with friction: past the neutral point the powder moves faster than the roll, so at
    the traction-free gap it leaves above the roll speed and, by mass conservation, below the density
    the a-priori balance (powder at roll speed) asks; the neutral point lies between the gap and the
    inlet face, and the gap density above the feed's."""
    cfg, summary, _ = dpc_run
    rho_in = float(cfg["fem"]["inlet_relative_density"])
    assert rho_in < summary["gap_density"] < summary["gap_density_mass_balance"]
    assert 0.0 < summary["neutral_angle_deg"] < summary["roll_entry_angle_deg"]
    face = with_inlet_angle(cfg, summary["gap_density_mass_balance"])["fem"]["dpc"]["inlet_angle_deg"]
    assert summary["roll_entry_angle_deg"] == pytest.approx(face, rel=1e-9)   # the face rule's
    assert summary["gap_pressure_Pa"] > 0 and summary["roll_force_per_width_N_per_m"] > 0


@needs_freefem
def test_ribbon_springs_back_when_it_leaves_the_rolls(dpc_run):
    """Unloaded from the compressed gap section, the ribbon grows thicker than the gap and less dense
    than in the gap (it recovers compressive elastic strain only), but stays denser than the feed
    (the plastic compaction is irreversible); the stage writes the per-cell unloading."""
    cfg, summary, out = dpc_run
    rho_in = float(cfg["fem"]["inlet_relative_density"])
    assert rho_in < summary["ribbon_relaxed_density"] < summary["gap_density"]
    assert summary["ribbon_thickness_springback"] > 0
    section = pd.read_csv(out / "gap_section.csv")
    assert (section["elastic_volume_strain"] < 0).all()
    assert section["length"].sum() == pytest.approx(float(cfg["geometry"]["rolls"]["gap"]), rel=1e-9)


@pytest.fixture(scope="module")
def dpc_double_step_run(tmp_path_factory):
    """The fixture's case at twice its pseudo-time step (fem.dpc.cfl 0.2 against 0.1: a third of
    the time of half the step, 0.05)."""
    tmp = tmp_path_factory.mktemp("dpc_double_step")
    cfg = dpc_config(mesh={"pattern": "union_jack"}, dpc={"cfl": 0.2}, output={"vtk_every": 0})
    nodes, times, vz, period, meta = make_feed(cfg)
    inlet = write_inlet_velocity(tmp / "inlet_velocity.txt", nodes, times, vz, period, meta)
    return cfg, run_fem(cfg, inlet, tmp / "fem"), tmp / "fem"


@needs_freefem
def test_relaxed_ribbon_density_approaches_the_plastic_density(dpc_run, dpc_double_step_run):
    """The model's kinematics, rho = rho_p exp(-tr eps_e): unloaded to zero stress, the ribbon's
    density is its plastic density. The stage computes the two from different fields: rho from the
    conservative density transport (no step error at a steady state) and the elastic strain of the
    stress, rho_p from the carried plastic density, which carries the return map's first-order error
    in the strain increment (the step) besides the transports' mesh error. So the two agree only in
    the limit of step and mesh: halving the pseudo-time step must bring them closer. (On this mesh
    they are 1.27 % apart at twice the fixture's step, 0.85 % at its step, 0.63 % at half of it; on
    the 9 x 12 / 13 x 18 / 19 x 27 criss-cross meshes 0.69 / 0.62 / 0.51 %: docs/decisions.md.) Each
    is a density of the unloaded ribbon: above the feed's and below the compressed in-gap density."""
    gaps = []
    for cfg, summary, _ in (dpc_double_step_run, dpc_run):
        rho_in = float(cfg["fem"]["inlet_relative_density"])
        for key in ("ribbon_relaxed_density", "gap_section_plastic_density"):
            assert rho_in < summary[key] < summary["gap_density"]
        gaps.append(summary["ribbon_relaxed_density"] / summary["gap_section_plastic_density"] - 1.0)
    assert abs(gaps[1]) < abs(gaps[0])


@needs_freefem
def test_newton_jacobian_is_the_derivative_of_the_residual(tmp_path):
    """Finite differences of the FE residual along the Newton direction (the first step's third
    iterate, nip prefilled, no elastic share in the Jacobian) approach J d linearly in the step
    (first-order differences of a smooth residual), to 1e-3 of |J d| at eps = 1e-3. This holds only
    if the stress update is one smooth function of the velocity (no substep change between
    evaluations) and the Jacobian is its derivative; with substep changes the error grew as 1/eps.
    With the penalty contact: with the multiplier contact (linear in the velocity) the residual along
    this iterate's direction was linear to round-off (3e-11 at every eps), which checks nothing of
    the material tangent; the tangent is the same code either way."""
    from bench_dpc_roll2d import bench_config, run

    cfg = bench_config(0.002, (11, 16), {"max_steps": 1, "cfl": 0.1, "newton_tolerance": 1e-6, "jacobian_elastic": 0.0,
                                         "contact": "penalty"},
                       {"output": {"spinup_vtk_every": 0}})
    summary = run(tmp_path, cfg, prefill=0.573, jacobian_check_step=1)
    check = dict(summary["jacobian_check"])
    assert "stopped" not in summary and summary["spinup_steps"] == 1
    assert check[1e-3] < 1e-3
    assert check[1e-3] < 0.1 * check[1e-1] and check[1e-2] < 0.3 * check[1e-1]   # falls with eps


@needs_freefem
def test_physical_time_becomes_periodic_and_keeps_the_periods_mass(periodic_run):
    """The pulsating feed in physical time: the spun-up state continues directly into whole screw
    periods (no settling under the mean feed), which repeat to fem.time.periodic_tolerance before
    fem.time.max_transient_periods; every step's Newton converged, and the recorded period's mass in =
    mass out within fem.time.record_mass_tolerance (the domain's mass is periodic)."""
    cfg, s, out = periodic_run
    tcfg = cfg["fem"]["time"]
    assert s["spinup_converged"] and s["settle_steps"] == 0 and s["nonconverged_steps"] == 0
    assert s["periodic_converged"] and 2 <= s["transient_periods"] < int(tcfg["max_transient_periods"])
    assert s["transient_nonconverged_steps"] == 0
    history = pd.read_csv(out / "solver_history.csv")
    assert (history["phase"] == "transient").sum() == s["transient_periods"] * PULSE_STEPS
    assert (history["phase"] == "record").sum() == PULSE_STEPS
    assert len(s["period_mass_relative_difference"]) == 1
    assert s["period_mass_relative_difference"][0] <= float(tcfg["record_mass_tolerance"])


@needs_freefem
def test_period_mean_ribbon_is_the_steady_ribbon(periodic_run, dpc_run):
    """A +-10 % pulsation about the steady feed: the recorded period's mean gap density is the steady
    state's (pseudo-time, the same mesh) within 1 %, the physical time step's own error bound at this
    step (the steady feed's gap density moves 0.4 % from dt 0.025 s to the pseudo-time state,
    docs/decisions.md)."""
    _, s, _ = periodic_run
    _, steady, _ = dpc_run
    assert s["gap_density"] == pytest.approx(steady["gap_density"], rel=0.01)


@needs_freefem
def test_the_pulsation_reaches_the_gap(periodic_run):
    """The powder stays in the nip for about a quarter of a screw period, so the gap density follows
    the flow nearly quasi-statically (the a-priori balance: rho_gap proportional to the flow, a peak-
    to-peak swing of 2 PULSE): at least half of that swing reaches the gap."""
    _, _, out = periodic_run
    steps = pd.read_csv(out / "solver_history.csv")
    rho = steps.loc[steps["phase"] == "record", "gap_density"].to_numpy(float)
    assert np.ptp(rho) / rho.mean() > 0.5 * 2 * PULSE
