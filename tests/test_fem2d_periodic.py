"""Periodic time loop of the plane-strain FEM , real FreeFEM, CI mesh.

fem.time.mode periodic with a feed of more than one distinct phase: after the spin-up the stage
runs whole screw periods with the periodic inlet ("transient" rows of steps.csv) until the gap
density and gap pressure series repeat from period to period (fem.time.periodic_tolerance) and the
period's mass in = mass out (fem.time.record_mass_tolerance), then records fem.time.screw_periods.

Feed: the analytic rotating lobe (feed.source analytic, amplitude 0.5, mean 2 mm/s: rho_gap 0.573
by the a-priori mass balance) times a flow pulsation 1 + 0.4 cos(2 pi t / T_S). DECISION: the
pulsation, because in plane strain the analytic feed alone carries a constant flow rate (its
inlet nodes lie on x = 0, theta = +-90 deg, so the lobe is +-A sin(2 pi t / T_S) s(|y|) on the two
halves: an antisymmetric shift of the same inflow), and its state half a period later is the mirror
image, so a symmetric gap quantity has period T_S / 2 and a tiny amplitude. Measured (11 x 16,
dt 0.05 s, lobe 0.5 alone): the record was dominated by the spin-up's decaying drift (0.3 % per period
after 10 periods), no periodic content above it. With the lobe and a +-20 % pulsation, run to a
cycle-to-cycle change of 3e-6: gap density 0.5692 ... 0.5713 (+-0.18 %), period mean 0.57027 against
the balance 0.57296, FFT of two recorded periods peaked at T_S (the T_S / 2 bin 1.8 % of it): the
nip buffers the inflow strongly (feed-zone transit ~30 s against T_S = 1.25 s).

The transient is the spin-up's mismatch (its dilated feed zone holds a few per cent too much mass,
see tests/test_fem2d_steady.py) decaying in physical time: measured period mass imbalance 6 % at
period 3, then a factor ~0.66 per period (time constant ~3 s), with the cycle-to-cycle changes
(pressure ~3 times the density's) decaying at the same rate down to 3e-6 after 27 periods: no
Picard-noise floor on this feed. dt: 0.05 s (the default); at 0.125 s the same run left the mass
balance by 15 % in the first periods, a quarter of the steps missed the Picard tolerance and it was
not periodic after 30 periods.

Measured here (11 x 16, lobe 0.5, pulsation 0.4, default tolerance 5e-3; 115 spin-up steps, 66 s
on the 2-core VM at load average 3, another FEM run alongside): periodic after 13 transient periods (cycle-to-cycle
change: density 1.3e-3, pressure 3.7e-3; period mass imbalance 2.3e-3), recorded periods' mass
imbalance 1.6e-3 and 1.0e-3 (single steps up to 66 %), period-mean gap density 0.5712 and 0.5709
against the balance 0.5730, gap density 0.5686 ... 0.5735 with its dominant period 1.28 +- 0.51 s
(two periods resolve little; T_S = 1.25 s), Fourier amplitude 2.3e-3 at T_S, 3.9e-5 at T_S / 2,
against a record drift of 3e-4 per period.
"""
import copy
import shutil

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.common.config import load_config
from workflow_scripts.common.validation import ConfigError, validate_config
from workflow_scripts.feed.inlet_field import (
    analytic_feed,
    fem_inlet_nodes,
    screw_period,
    write_inlet_velocity,
)
from workflow_scripts.fem.plane_strain import (
    FemError,
    check_recorded_run,
    fem_parameters,
    transient_parameters,
)
from workflow_scripts.fem.solve import run_fem
from workflow_scripts.ribbon.assemble import dominant_period, fourier_coefficient

pytestmark = [pytest.mark.tool,
              pytest.mark.skipif(shutil.which("FreeFem++") is None, reason="FreeFem++ not installed")]

MEAN = 2e-3       # m/s: rho_gap = 0.573 by the mass balance (as tests/test_fem2d_steady.py)
LOBE = 0.5        # -, feed.analytic.amplitude
PULSE = 0.4       # -, flow pulsation 1 + PULSE cos(2 pi t / T_S)
STEP = 0.05       # s, 25 steps per screw period (T_S = 1.25 s)
MAX_PERIODS = 25
RECORDED = 2      # screw periods recorded


def periodic_config(**time):
    return validate_config(load_config({
        "scene": "femperiodic",
        "feed": {"source": "analytic", "analytic": {"mean_velocity": MEAN, "amplitude": LOBE}},
        "fem": {"dimension": 2, "mesh": {"inlet_ny": 11, "n_axial": 16},
                "time": {"mode": "periodic", "step": STEP, "screw_periods": RECORDED, "spinup_max_steps": 200,
                         "max_transient_periods": MAX_PERIODS, **time},   # default fem.time.periodic_tolerance
                "solver": {"max_iterations": 100, "tolerance": 1e-4, "spinup_tolerance": 1e-4},
                "output": {"vtk_every": 0}}}))


def pulsating_feed(cfg):
    """The analytic lobe at one phase per time step, times the flow pulsation."""
    nodes = fem_inlet_nodes(cfg)
    period = screw_period(cfg)
    times, vz = analytic_feed(nodes, MEAN, LOBE, period, int(round(period / STEP)),
                              float(cfg["geometry"]["casing"]["radius"]))
    return nodes, times, vz * (1.0 + PULSE * np.cos(2 * np.pi * times / period))[:, None], period


@pytest.fixture(scope="module")
def periodic_run(tmp_path_factory):
    # require_steady: the stage itself refuses a run that did not become periodic, a recorded
    # period with mass in != mass out beyond 1 %, and non-converged recorded steps
    out = tmp_path_factory.mktemp("periodic")
    cfg = periodic_config()
    nodes, times, vz, period = pulsating_feed(cfg)
    write_inlet_velocity(out / "inlet_velocity.txt", nodes, times, vz, period)
    summary = run_fem(cfg, out / "inlet_velocity.txt", out / "fem", require_steady=True)
    return cfg, out / "fem", summary, vz


def test_the_flow_pulsates_and_only_its_mean_is_balanced(periodic_run):
    cfg, _, s, vz = periodic_run
    # uniform nodes symmetric about y = 0, antisymmetric lobe: the node mean is the phase's mean velocity
    q = vz.mean(axis=1)
    period = screw_period(cfg)
    t = np.arange(len(q)) * STEP
    np.testing.assert_allclose(q, MEAN * (1 + PULSE * np.cos(2 * np.pi * t / period)), rtol=1e-9)
    assert s["gap_density_mass_balance"] == pytest.approx(0.573, abs=1e-3)


def test_transient_periods_reach_a_periodic_state(periodic_run):
    cfg, out, s, _ = periodic_run
    tol = cfg["fem"]["time"]["periodic_tolerance"]
    assert s["spinup_converged"] and s["settle_steps"] == 0   # a periodic feed skips the mean-feed settling
    assert s["periodic_converged"]
    assert 2 <= s["transient_periods"] < MAX_PERIODS
    assert 0 <= s["periodic_density_change"] < tol and 0 <= s["periodic_pressure_change"] < tol
    assert s["transient_mass_imbalance"] < 0.01
    steps = pd.read_csv(out / "run" / "steps.csv")
    n = int(round(screw_period(periodic_run[0]) / STEP))
    assert (steps["phase"] == "transient").sum() == s["transient_periods"] * n == s["transient_steps"]
    assert (steps["phase"] == "record").sum() == RECORDED * n


def test_mass_in_equals_mass_out_per_recorded_period(periodic_run):
    cfg, out, s, _ = periodic_run
    mass = pd.read_csv(out / "mass_flux.csv")
    n = int(round(screw_period(cfg) / STEP))
    assert len(mass) == RECORDED * n
    per_period = [abs(m["mass_in"].sum() - m["mass_out"].sum()) / m["mass_in"].sum()
                  for m in (mass.iloc[c * n:(c + 1) * n] for c in range(RECORDED))]
    assert max(per_period) < 0.01, per_period
    np.testing.assert_allclose(per_period, s["period_mass_relative_difference"], rtol=1e-6)
    # the steps themselves are not balanced: the inflow pulsates +-40 %, the nip buffers it
    assert s["max_step_mass_relative_difference"] > 0.1


def test_period_mean_gap_density_matches_mass_balance(periodic_run):
    _, _, s, _ = periodic_run
    assert len(s["period_gap_density"]) == RECORDED
    for rho in s["period_gap_density"]:
        assert rho == pytest.approx(s["gap_density_mass_balance"], rel=0.02)


def test_gap_density_repeats_with_the_screw_period(periodic_run):
    cfg, out, s, _ = periodic_run
    period = screw_period(cfg)
    gap = pd.read_csv(out / "gap.csv")
    t, rho = gap["time"].to_numpy(), gap["rho"].to_numpy()
    peak = dominant_period(t, rho)
    assert peak["period"] == pytest.approx(period, rel=0.05), peak
    # the response at T_S stands well above the record's drift (the change of the period mean from
    # one recorded period to the next) and above the T_S / 2 component (the mirror-symmetric lobe's)
    a1 = abs(fourier_coefficient(t, rho, period))
    a2 = abs(fourier_coefficient(t, rho, period / 2))
    drift = abs(s["period_gap_density"][1] - s["period_gap_density"][0])
    assert a1 > 5 * drift, (a1, drift)
    assert a1 > 5 * a2, (a1, a2)


def test_time_step_must_divide_the_screw_period():
    # 1.25 / 0.04 = 31.25 steps: the config check refuses it before any stage (validation.check_fem_time)
    with pytest.raises(ConfigError, match=r"fem\.time\.step = 0\.04: must divide the screw period"):
        periodic_config(step=0.04)
    # and the stage itself, for a config that bypassed the check (a file feed with several phases)
    cfg = copy.deepcopy(periodic_config())
    cfg["fem"]["time"]["step"] = 0.04
    nodes, times, vz, period = pulsating_feed(periodic_config())
    with pytest.raises(ValueError, match="fem.time.step"):
        transient_parameters(cfg, vz, period)
    # a one-phase feed keeps the settling and runs no transient periods
    assert transient_parameters(cfg, vz[:1], period) == {"nTransientMax": 0, "stepsPerPeriod": 1}


def test_the_settling_pass_of_a_periodic_feed_is_opt_in():
    # fem.time.transient_settle_step (freefem/settle_mean_feed.idp): off by default; on, it runs at
    # its own step, need not settle (settleRequired 0), and must meet the criteria on every step of
    # transient_settle_hold_periods (2) screw periods: 2 x 1.25 s / 0.25 s = 10 steps
    _, _, vz, period = pulsating_feed(periodic_config())
    assert transient_parameters(periodic_config(), vz, period)["nSettleMax"] == 0
    p = transient_parameters(periodic_config(transient_settle_step=0.25), vz, period)
    assert (p["nSettleMax"], p["dtSettle"], p["settleRequired"], p["settleHoldSteps"]) == (200, 0.25, 0, 10)
    p = transient_parameters(periodic_config(transient_settle_step=0.3, transient_settle_hold_periods=1), vz, period)
    assert p["settleHoldSteps"] == 5   # ceil(1.25 / 0.3)


def test_a_run_that_did_not_become_periodic_is_refused(periodic_run, tmp_path):
    cfg, out, s, vz = periodic_run
    params = fem_parameters(cfg, tmp_path / "inlet_velocity.txt")
    params.update(transient_parameters(cfg, vz, screw_period(cfg)))
    bad = dict(s, periodic_converged=False)
    with pytest.raises(FemError, match=r"did not become periodic.*max_transient_periods.*periodic_tolerance"):
        check_recorded_run(cfg, bad, params, vz, out / "run")
    check_recorded_run(cfg, s, params, vz, out / "run")   # the run itself passes
