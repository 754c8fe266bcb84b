"""A-priori mass balance of the FEM feed (docs/method.md §6) and the FEM post-processing functions.

Pure Python, no tools: every expected value is an analytic result.
"""
import math

import numpy as np
import pytest

from workflow_scripts.common.config import load_config
from workflow_scripts.feed.inlet_field import fem_inlet_nodes, uniform_feed
from workflow_scripts.fem.balance import (
    FeedRejected,
    check_feed,
    gap_density_required,
    period_mean,
    roll_surface_speed,
    sampled_period_mean,
)
from workflow_scripts.fem.plane_strain import (
    end_of_gross_slip,
    neutral_angle,
    roll_force_torque,
)


def cfg2d(**fem_mesh):
    return load_config({"fem": {"dimension": 2, "mesh": {"inlet_ny": 21, **fem_mesh}}})


def test_roll_surface_speed_komarek():
    # 6 rpm, 10 cm rolls: omega R = 2 pi 6 / 60 * 0.05 = 0.0314159 m/s (docs/method.md §1: ≈ 3.14 cm/s)
    assert roll_surface_speed(6.0, 0.10) == pytest.approx(0.01 * math.pi, rel=1e-14)


def test_gap_density_formula_plane_strain():
    # rho_gap = rho_in v w / (omega R g): 0.3 * 2e-3 * 0.06 / (0.01 pi * 0.002) = 0.572958
    cfg = cfg2d()
    nodes = fem_inlet_nodes(cfg)
    times, vz = uniform_feed(nodes, 2e-3)
    out = check_feed(cfg, nodes, times, vz, 1.25)
    assert out["gap_density_required"] == pytest.approx(0.3 * 2e-3 * 0.06 / (0.01 * math.pi * 0.002), rel=1e-12)
    assert out["width"] == 1.0


def test_gap_density_formula_3d_uses_roll_width():
    cfg = load_config({"fem": {"dimension": 3, "mesh": {"inlet_nx": 5, "inlet_ny": 7}}})
    nodes = fem_inlet_nodes(cfg)
    times, vz = uniform_feed(nodes, 1e-3)
    out = check_feed(cfg, nodes, times, vz, 1.25)
    # trapezoid of a constant over the 6 cm square is exact: Q = 1e-3 * 0.06^2
    expected = 0.3 * 1e-3 * 0.06 ** 2 / (0.01 * math.pi * 0.002 * 0.038)
    assert out["gap_density_required"] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("dimension", [2, 3])
def test_feed_to_roll_speed_of_a_uniform_feed_is_its_speed_over_omega_r(dimension):
    # a uniform inlet speed U over the whole inlet: the flow-weighted mean speed is U itself, so the
    # ratio is U / (omega R) = 2e-3 / (0.01 pi) at the base 6 rpm and 10 cm rolls
    mesh = {"inlet_nx": 5, "inlet_ny": 7} if dimension == 3 else {"inlet_ny": 21}
    cfg = load_config({"fem": {"dimension": dimension, "mesh": mesh}})
    nodes = fem_inlet_nodes(cfg)
    times, vz = uniform_feed(nodes, 2e-3)
    out = check_feed(cfg, nodes, times, vz, 1.25)
    assert out["feed_to_roll_speed"] == pytest.approx(2e-3 / (0.01 * math.pi), rel=1e-12)


def test_overfeed_hint_only_for_a_spinup_that_did_not_settle_after_rejections():
    from workflow_scripts.fem.three_d import overfeed_hint

    balance = {"feed_to_roll_speed": 0.0762}
    assert overfeed_hint({"spinup_converged": True, "spinup_rejected_steps": 9}, balance) == ""
    assert overfeed_hint({"spinup_converged": False, "spinup_rejected_steps": 0}, balance) == ""
    hint = overfeed_hint({"spinup_converged": False, "spinup_rejected_steps": 9}, balance)
    assert "9 density steps" in hint and "0.076" in hint and "operation.roll_rpm" in hint


def test_feed_the_rolls_cannot_take_is_refused_with_numbers():
    cfg = cfg2d()
    nodes = fem_inlet_nodes(cfg)
    times, vz = uniform_feed(nodes, 0.01)   # the base config's 1 cm/s over 6 cm: rho_gap = 2.86
    with pytest.raises(FeedRejected) as err:
        check_feed(cfg, nodes, times, vz, 1.25)
    msg = str(err.value)
    assert "2.865" in msg and ">= 1" in msg and "roll_rpm" in msg


def test_feed_that_starves_the_rolls_is_refused():
    cfg = cfg2d()
    nodes = fem_inlet_nodes(cfg)
    times, vz = uniform_feed(nodes, 5e-4)   # rho_gap = 0.143 < rho_in = 0.3
    with pytest.raises(FeedRejected, match=r"0\.143 < inlet density 0\.3"):
        check_feed(cfg, nodes, times, vz, 1.25)


def test_period_mean_is_exact_for_the_piecewise_linear_feed():
    # Uniform phases of cos(2 pi t / T): the periodic trapezoid mean is exactly 0 (round-off).
    T = 1.25
    t = np.arange(10) * T / 10
    assert abs(period_mean(np.cos(2 * np.pi * t / T), t, T)) < 1e-15
    # Non-uniform phases, values 1 at t=0 and 3 at t=0.25 T: the linear interpolant's mean is 2.
    assert period_mean(np.array([1.0, 3.0]), np.array([0.0, 0.25 * T]), T) == pytest.approx(2.0, rel=1e-14)


def test_sampled_period_mean_aliases_a_coarse_step():
    # Four phases 1, 1, 3, 1 at t = 0, T/4, T/2, 3T/4: the exact (trapezoid) mean is 1.5. A time loop
    # of step T/4 applies t = T/4 .. T: the four phases, mean 1.5; of step T/2 it applies t = T/2
    # and T, the values 3 and 1: mean 2 (the spike is sampled every time, +33 %).
    T = 1.25
    t = np.arange(4) * T / 4
    q = np.array([1.0, 1.0, 3.0, 1.0])
    assert period_mean(q, t, T) == pytest.approx(1.5, rel=1e-14)
    assert sampled_period_mean(q, t, T, T / 4) == pytest.approx(1.5, rel=1e-14)
    assert sampled_period_mean(q, t, T, T / 2) == pytest.approx(2.0, rel=1e-14)
    # between phases: t = T/8, 3T/8, ... hit the interpolant's midpoints 1, 2, 2, 1 -> 1.5 again
    assert sampled_period_mean(q, t, T, T / 8) == pytest.approx(1.5, rel=1e-14)


def test_feed_the_time_step_aliases_is_refused_before_the_fem():
    cfg = load_config({"fem": {"dimension": 3, "mesh": {"inlet_nx": 5, "inlet_ny": 7},
                               "time": {"mode": "periodic", "step": 0.625}}})
    nodes = fem_inlet_nodes(cfg)
    _, vz = uniform_feed(nodes, 1e-3)
    times = np.arange(4) * 1.25 / 4
    vz4 = vz[0] * np.array([1.0, 1.0, 3.0, 1.0])[:, None]
    with pytest.raises(FeedRejected, match=r"fem\.time\.step = 0\.625 s .* 33\.33 % off .*record_mass_tolerance = 0\.01"):
        check_feed(cfg, nodes, times, vz4, 1.25, time_step=0.625)
    out = check_feed(cfg, nodes, times, vz4, 1.25, time_step=0.3125)
    assert out["inflow_sampling_error"] < 1e-14
    assert "inflow_sampling_error" not in check_feed(cfg, nodes, times, vz4, 1.25)   # mode steady: no time loop


def test_gap_density_rejects_nan_inflow():
    with pytest.raises(ValueError, match="NaN"):
        gap_density_required(0.3, np.array([1e-4, np.nan]), 0.0314, 0.002)


# ------------------------------------------------------------------ roll-profile post-processing
def test_force_and_torque_per_width_analytic():
    # p = p0 and tau = t0 constant on [0, theta_e]: F = R (p0 sin th + t0 (1 - cos th)), M = t0 R^2 th.
    # Trapezoid error for the smooth integrand with 2001 points is < 1e-7 relative.
    R, p0, t0, th = 0.05, 2e7, 3e6, math.radians(30.0)
    ang = np.linspace(0.0, 30.0, 2001)
    force, torque = roll_force_torque(ang, np.full_like(ang, p0), np.full_like(ang, t0), R)
    assert force == pytest.approx(R * (p0 * math.sin(th) + t0 * (1 - math.cos(th))), rel=1e-7)
    assert torque == pytest.approx(t0 * R * R * th, rel=1e-12)   # constant integrand: exact


def test_neutral_angle_found_by_linear_interpolation():
    # tau linear in angle, zero at 4.3 deg: linear interpolation is exact
    ang = np.linspace(0.0, 60.0, 41)
    assert neutral_angle(ang, 1e5 * (ang - 4.3)) == pytest.approx(4.3, abs=1e-12)
    assert neutral_angle(ang, np.full_like(ang, 1e5)) == 0.0   # no sign change -> the gap
    # powder faster than the roll at the entry as well (a DEM feed can do that): not the neutral point
    tau = 1e5 * (ang - 4.3)
    tau[ang > 50.0] = -1e5
    assert neutral_angle(ang, tau) == pytest.approx(4.3, abs=1e-12)


def test_end_of_gross_slip_linear_ratio():
    # |tau|/(mu p) falls linearly from 1 at 20 deg to 0 at 0 deg, saturated above 20 deg:
    # the threshold 0.95 is crossed at 19 deg exactly.
    ang = np.linspace(0.0, 60.0, 61)
    ratio = np.minimum(ang / 20.0, 1.0)
    p = np.full_like(ang, 1e7)
    assert end_of_gross_slip(ang, 0.4 * p * ratio, p, 0.4, 0.95) == pytest.approx(19.0, abs=1e-12)
    assert math.isnan(end_of_gross_slip(ang, 0.4 * p, p, 0.4, 0.95))   # slips everywhere


def test_forward_slip_at_the_gap_is_not_the_gross_slip_of_the_nip():
    # powder faster than the roll (tau = -mu p) up to 2 deg, then tau/(mu p) rises linearly to
    # saturated backward slip (1) at 12 deg: the nip is where the backward slip saturates (0.95 at
    # 11.75 deg), not the saturated forward slip at the gap (|tau| = mu p there)
    ang = np.linspace(0.0, 60.0, 121)
    ratio = np.clip((ang - 2.0) / 5.0 - 1.0, -1.0, 1.0)
    p = np.full_like(ang, 1e7)
    assert end_of_gross_slip(ang, 0.4 * p * ratio, p, 0.4, 0.95) == pytest.approx(11.75, abs=1e-12)


def test_inlet_file_of_another_mesh_is_refused_by_name(tmp_path):
    # the mass-balance check (fem_mass_balance rule) and the stage name the mesh knob instead of
    # failing inside the flow-rate arithmetic (a 21-node file fed to an 11-node mesh would)
    from workflow_scripts.common.validation import validate_config
    from workflow_scripts.feed.inlet_field import (
        fem_inlet_nodes,
        read_inlet_velocity,
        uniform_feed,
        write_inlet_velocity,
    )
    from workflow_scripts.fem.balance import FeedRejected, check_feed
    from workflow_scripts.fem.plane_strain import FemError
    from workflow_scripts.fem.solve import run_fem
    fine, coarse = validate_config(cfg2d()), validate_config(cfg2d(inlet_ny=11))
    nodes = fem_inlet_nodes(fine)
    times, vz = uniform_feed(nodes, 2e-3)
    path = write_inlet_velocity(tmp_path / "inlet_velocity.txt", nodes, times, vz, 1.25)
    with pytest.raises(FeedRejected, match=r"21 inlet nodes .*fem\.mesh\.inlet_ny = 11"):
        check_feed(coarse, *read_inlet_velocity(path))
    with pytest.raises(FemError, match=r"fem\.mesh\.inlet_ny = 11"):
        run_fem(coarse, path, tmp_path / "fem")
    assert not (tmp_path / "fem" / "run").exists()   # refused before FreeFEM
