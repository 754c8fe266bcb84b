"""Steady-state verification of the plane-strain FEM.

Physical acceptance tests on the steady state the spin-up reaches for a uniform feed: mass in =
mass out within 1 %, gap density within 2 % of the a-priori mass balance, fields symmetric about
y = 0 for a symmetric feed, and a steady state that does not depend on the pseudo-time step.
At a realistic ribbon density (feed 2.65 mm/s, rho_gap 0.76) the spin-up converges too.
The recorded physical-time run: the local pseudo-time spin-up alone is not a converged
steady state of the recorded scheme (its per-cell steps up to 2 s make the volumetric term so stiff
that the Picard map is nearly the identity: residual 3e-5 there, 3e-2 for the same state with
dt 0.0125 s). Measured on this 11 x 16 mesh at rho_gap 0.57: the dilated feed zone still held 3.3 %
too much mass, and a recorded run started there expelled it in a ~10 s excursion (mass out up to
10 % above in, rho_gap up to 0.63; dt-converged: rho_gap at t = 0.25 s 0.57462 with dt 0.0125,
0.57478 with 0.00625; dt 0.05 only damps it, 0.32 % at most in 0.5 s) before settling back to the
mass balance. So a recorded run first settles in physical time with the recorded scheme
(fem.time.settle_max_steps; ~950 steps of 0.0125 s here), and then stays steady.
"""
import shutil

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import validate_config
from workflow_scripts.feed.inlet_field import (
    fem_inlet_nodes,
    uniform_feed,
    write_inlet_velocity,
)
from workflow_scripts.fem.solve import run_fem

pytestmark = [pytest.mark.tool,
              pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")]

FEED = 2e-3   # m/s: rho_gap = 0.573 by the mass balance
FEED_DENSE = 2.65e-3   # m/s: rho_gap = 0.759, a realistic ribbon density


def steady_config(screw_periods=0.08, feed=FEED, nl_tolerance=1e-4, **time):
    # coarse mesh (11 inlet nodes, 16 roll-arc segments); 0.08 screw periods = 2 recorded steps
    return validate_config(load_config({
        "scene": "femsteady",
        "feed": {"source": "uniform", "uniform_velocity": feed},
        "fem": {"dimension": 2, "mesh": {"inlet_ny": 11, "n_axial": 16},
                "time": {"screw_periods": screw_periods, "spinup_max_steps": 200, **time},
                "solver": {"max_iterations": 100, "tolerance": nl_tolerance, "spinup_tolerance": nl_tolerance},
                "output": {"vtk_every": 0}}}))


def roll_asymmetry(out):
    """max |p_top - p_bottom| and max |tau_top - tau_bottom| over the last roll profile, relative to the peak."""
    prof = pd.read_csv(out / "roll_profile.csv")
    last = prof[prof["time"] == prof["time"].max()]
    top = last[last["roll"] == "top"].sort_values("angle_deg")
    bot = last[last["roll"] == "bottom"].sort_values("angle_deg")
    np.testing.assert_allclose(top["angle_deg"], bot["angle_deg"], rtol=0, atol=1e-9)
    scale = top["pressure"].abs().max()
    return (np.abs(top["pressure"].to_numpy() - bot["pressure"].to_numpy()).max() / scale,
            np.abs(top["shear"].to_numpy() - bot["shear"].to_numpy()).max() / scale)


def run_steady(cfg, out, require_steady=True, feed=FEED):
    nodes = fem_inlet_nodes(cfg)
    times, vz = uniform_feed(nodes, feed)
    write_inlet_velocity(out / "inlet_velocity.txt", nodes, times, vz, 1.25)
    return run_fem(cfg, out / "inlet_velocity.txt", out / "fem", require_steady=require_steady)


@pytest.fixture(scope="module")
def steady_run(tmp_path_factory):
    # fem.time.mode steady: the spun-up state is the result (the recorded physical-time run of this
    # under-fed state drifts, see the xfail below); require_steady: the stage refuses a spin-up that
    # did not converge
    out = tmp_path_factory.mktemp("steady")
    summary = run_steady(steady_config(mode="steady"), out, require_steady=True)
    return out / "fem", summary


def test_spinup_reaches_a_converged_steady_state(steady_run):
    _, s = steady_run
    assert s["spinup_converged"] and s["nonconverged_steps"] == 0
    assert s["spinup_steps"] < 200


def test_mass_in_equals_mass_out_at_steady_state(steady_run):
    # the recorded outflow (mass_flux.csv), not the spin-up's own stopping criterion (1e-3)
    out, s = steady_run
    mass = pd.read_csv(out / "mass_flux.csv")
    assert (np.abs(mass["mass_in"] - mass["mass_out"]) / mass["mass_in"]).max() < 0.01
    assert s["mass_relative_difference"] < 0.01


def test_gap_density_matches_mass_balance(steady_run):
    # rho_gap omega R g = rho_in U H holds if the ribbon leaves at the roll speed; the FEM's exit
    # speed differs from omega R by the forward slip past the neutral point (a fraction of a percent)
    _, s = steady_run
    assert s["gap_density"] == pytest.approx(s["gap_density_mass_balance"], rel=0.02)


def test_peak_pressure_close_to_cap_pressure_of_gap_density(steady_run):
    # docs/method.md §6 prototype: peak roll pressure close to p_b(rho_gap) (21 MPa at rho_gap 0.59). In this
    # model the roll's normal stress is p_cap + the deviatoric part (at most ~q/sqrt(3) <= 0.6 B'X),
    # so it lies between p_a(rho_gap) and p_b + 0.6 B'X: a factor-2 band around p_b is the claim.
    from workflow_scripts.common.config import REPO_ROOT
    from workflow_scripts.materials.dpc import load_material
    _, s = steady_run
    mat = load_material(REPO_ROOT / "config/materials/mcc_ph101.yaml")
    pb = float(mat.hydrostatic_yield(np.asarray(s["gap_density"])))
    assert 0.5 * pb < s["peak_pressure_Pa"] < 2.0 * pb
    # the gap pressure (section mean of -sigma_yy over the gap, the refinement measure of the peak)
    # is the same physical quantity averaged across the gap: inside the same band
    assert 0.5 * pb < s["gap_pressure_Pa"] < 2.0 * pb


def test_symmetric_feed_gives_symmetric_roll_profiles(steady_run):
    # mirror-symmetric mesh and feed, full domain without a symmetry condition: top and bottom
    # differ by round-off amplified by the nonlinear iterations only (corner cap flow, the plane-strain
    # default: measured ~1e-11); 1e-6 of the peak pressure would still flag any asymmetric term (a
    # macro bug once gave 30 %). (With fem.cap_flow_rule associated the iteration does not keep the
    # round-off symmetric: 3e-3 of the peak at nonlinear tolerance 1e-4, 7e-6 at 1e-6.)
    out, _ = steady_run
    dp, dtau = roll_asymmetry(out)
    assert dp < 1e-6 and dtau < 1e-6, (dp, dtau)


def test_steady_state_does_not_depend_on_the_pseudo_time_step(steady_run, tmp_path):
    # The volumetric term dt K_t (div u - div u^n) vanishes at a steady state, so another spin-up
    # step (spinup_step 0.5 s instead of 2 s: a different path and step count) must land
    # on the same state up to the spin-up tolerance: mass imbalance <= 1e-3 moves the gap density
    # by about that, so 3e-3 relative on rho_gap and 1 % on the peak pressure (p_b rises ~6 %
    # per 1 % of density near 0.57).
    _, s1 = steady_run
    s2 = run_steady(steady_config(spinup_step=0.5, mode="steady"), tmp_path)
    assert s2["spinup_steps"] != s1["spinup_steps"]
    assert s2["gap_density"] == pytest.approx(s1["gap_density"], rel=3e-3)
    assert s2["peak_pressure_Pa"] == pytest.approx(s1["peak_pressure_Pa"], rel=0.01)
    assert s2["gap_pressure_Pa"] == pytest.approx(s1["gap_pressure_Pa"], rel=0.01)


def test_underfed_recorded_run_stays_steady(tmp_path):
    # 0.4 screw periods = 40 steps of 0.0125 s after the physical-time settling. DECISION:
    # dt 0.0125, not the default 0.05: the dt K_t term damps a departure at 0.05 (the unsettled state
    # stayed within 0.32 % for 0.5 s there, but not at dt <= 0.0125). require_steady: the stage
    # refuses a per-step mass imbalance above 1 % and any non-converged step.
    s = run_steady(steady_config(screw_periods=0.4, step=0.0125), tmp_path, require_steady=True)
    assert s["settle_steps"] > 0 and s["spinup_converged"]
    assert s["max_step_mass_relative_difference"] < 0.01
    assert s["gap_density_drift"] < 1e-3
    assert s["gap_density"] == pytest.approx(s["gap_density_mass_balance"], rel=0.02)


@pytest.fixture(scope="module")
def dense_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("dense")
    cfg = steady_config(feed=FEED_DENSE, mode="steady")
    summary = run_steady(cfg, out, require_steady=True, feed=FEED_DENSE)
    return out / "fem", summary


def test_spinup_converges_at_a_realistic_ribbon_density(dense_run):
    # rho_gap 0.76 did not converge with spinup_cfl 1 (a centre-line density oscillation
    # just upstream of the gap, 200 steps); with 0.5 it takes ~90 steps here
    out, s = dense_run
    assert s["gap_density_mass_balance"] == pytest.approx(0.759, abs=1e-3)
    assert s["spinup_converged"] and s["spinup_steps"] < 200
    # the same 1 % and 2 % as at rho_gap 0.57 (forward slip past the neutral point: a fraction of a percent)
    assert s["mass_relative_difference"] < 0.01
    assert s["gap_density"] == pytest.approx(s["gap_density_mass_balance"], rel=0.02)
    # symmetric feed, mirror-symmetric mesh: the dense nip stays symmetric (as at 0.57, 1e-6 of the peak)
    dp, dtau = roll_asymmetry(out)
    assert dp < 1e-6 and dtau < 1e-6, (dp, dtau)


def test_steady_mode_writes_the_spun_up_state_once(steady_run):
    """fem.time.mode = steady: the steady state under the period-mean feed is the result, written
    as one record at t = 0 (the other tests check its mass balance)."""
    out, s = steady_run
    gap = pd.read_csv(out / "gap.csv")
    assert len(gap) == 1 and gap["time"].iloc[0] == 0.0 and s["steps"] == 1


def test_gap_density_without_a_prefilled_nip(steady_run, tmp_path):
    # fem.time.prefill_nip false: the spin-up starts from the inlet density everywhere, so the nip
    # must fill itself from the feed. The steady state does not depend on the start: the same 2 %
    # of the mass balance as the prefilled run, and the same state as it to the spin-up tolerance
    # (3e-3 on rho_gap, as for another pseudo-time step above).
    _, s1 = steady_run
    s2 = run_steady(steady_config(mode="steady", prefill_nip=False), tmp_path)
    assert s2["spinup_converged"] and s2["nonconverged_steps"] == 0
    assert s2["gap_density"] == pytest.approx(s2["gap_density_mass_balance"], rel=0.02)
    assert s2["gap_density"] == pytest.approx(s1["gap_density"], rel=3e-3)


def test_material_range_is_recorded_and_consistent(steady_run):
    # the stage reports where the material was used beyond its calibrated range: the ribbon (here
    # the one steady gap density) inside it, and FreeFEM's counter of extended evaluations agrees
    # with the final field (a final density below the range implies counted evaluations there)
    from workflow_scripts.common.config import REPO_ROOT
    from workflow_scripts.materials.dpc import load_material
    _, s = steady_run
    mat = load_material(REPO_ROOT / "config/materials/mcc_ph101.yaml")
    assert s["material_density_range"] == pytest.approx([mat.rho_min, mat.rho_max])
    assert s["ribbon_density_min"] == pytest.approx(s["gap_density"]) == pytest.approx(s["ribbon_density_max"])
    assert mat.rho_min <= s["ribbon_density_min"] <= mat.rho_max
    assert 0 < s["domain_density_min"] <= s["gap_density"] <= s["domain_density_max"] < 1
    if s["domain_density_min"] < mat.rho_min or s["domain_density_max"] > mat.rho_max:
        assert s["extended_density_evaluations"] > 0


def test_a_ribbon_outside_the_material_range_is_refused(tmp_path, capsys):
    from workflow_scripts.fem.plane_strain import FemError, check_material_range
    base = {"material_density_range": [0.30, 0.93], "domain_density_min": 0.31, "domain_density_max": 0.80,
            "ribbon_density_min": 0.62, "ribbon_density_max": 0.80, "extended_density_evaluations": 0}
    check_material_range(base, tmp_path)   # inside: silent
    assert capsys.readouterr().err == ""
    check_material_range({**base, "domain_density_min": 0.28, "extended_density_evaluations": 12}, tmp_path)
    assert "12 cell evaluations" in capsys.readouterr().err   # feed zone beyond the range: reported
    for lo, hi in ((0.62, 0.95), (0.29, 0.80)):
        with pytest.raises(FemError, match=r"ribbon density .* leaves the material's calibrated range \[0.3, 0.93\]"):
            check_material_range({**base, "ribbon_density_min": lo, "ribbon_density_max": hi}, tmp_path)
