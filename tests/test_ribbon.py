"""Ribbon signal analysis on synthetic gap signals with known answers."""
import numpy as np
import pytest

from workflow_scripts.ribbon import assemble as ribbon


def _signal(period=1.25, phase=0.3, n_periods=8, dt=0.05, noise=0.0, seed=1):
    t = np.arange(0, n_periods * period, dt)
    rng = np.random.default_rng(seed)
    y = 0.6 + 0.05 * np.cos(2 * np.pi * (t - phase) / period) + noise * rng.standard_normal(t.size)
    return t, y


def test_period_of_a_noisy_sinusoid_is_recovered_within_its_uncertainty():
    t, y = _signal(noise=0.01)             # SNR 5 in amplitude
    dom = ribbon.dominant_period(t, y)
    assert dom["reason"] == "spectral peak"
    # The peak half width of a Hann window over 8 periods is ~ 1/(T) in frequency: ~ 12 % of P;
    # the interpolated peak of a clean sinusoid is far better than that: 1 % is a loose bound.
    assert dom["period"] == pytest.approx(1.25, rel=0.01)
    assert abs(dom["period"] - 1.25) < dom["uncertainty"]
    assert dom["amplitude"] == pytest.approx(0.05, rel=0.1)


def test_constant_and_pure_noise_signals_report_no_dominant_period():
    t = np.arange(0, 10, 0.05)
    assert ribbon.dominant_period(t, np.full(t.size, 0.61))["period"] is None
    rng = np.random.default_rng(7)
    white = 0.6 + 1e-3 * rng.standard_normal(t.size)
    assert ribbon.dominant_period(t, white)["period"] is None     # no peak 10x above the median
    assert ribbon.dominant_period(t, 0.6 + 0.01 * t)["period"] is None  # a trend is not a period


def test_phase_lag_between_shifted_signals():
    t, a = _signal(phase=0.0)
    _, b = _signal(phase=0.4)
    # b(t) = a(t - 0.4): b lags a by 0.4 s; exact for whole periods of a sampled sinusoid.
    assert ribbon.phase_lag(t, a, b, 1.25) == pytest.approx(0.4, abs=1e-9)
    assert ribbon.phase_lag(t, b, a, 1.25) == pytest.approx(1.25 - 0.4, abs=1e-9)


def test_resampling_stacking_and_edges():
    times = np.linspace(0, 2, 41)                 # FEM every 0.05 s
    x = np.linspace(-0.019, 0.019, 9)
    field = 0.5 + 0.1 * x[None, :] / 0.019 + 0.0 * times[:, None]
    t_s, f_s = ribbon.resample_slices(times, field, 0.1)
    assert t_s.size == 21 and np.allclose(np.diff(t_s), 0.1)
    np.testing.assert_allclose(f_s, field[::2], rtol=1e-12)      # linear in time: exact
    s = ribbon.ribbon_length(t_s, 0.0314)
    assert s[-1] == pytest.approx(2 * 0.0314)
    edges = ribbon.edge_series(x, f_s, 0.019, 0.005)
    # linear across the width: exact at x = -+0.014
    np.testing.assert_allclose(edges[:, 0], 0.5 - 0.1 * 0.014 / 0.019, rtol=1e-12)
    np.testing.assert_allclose(edges[:, 1], 0.5 + 0.1 * 0.014 / 0.019, rtol=1e-12)


def test_statistics_refuse_nan():
    stats = ribbon.ribbon_statistics(np.array([[0.5, 0.7], [0.6, 0.6]]))
    assert stats["mean"] == pytest.approx(0.6) and stats["range_index"] == pytest.approx(0.2 / 0.6)
    with pytest.raises(ValueError, match="non-finite"):
        ribbon.ribbon_statistics(np.array([0.5, np.nan]))


def test_periodic_inlet_series_matches_the_fem_interpolation():
    # 4 phases of a 1 s period: linear between phases and across the wrap (tau = t mod T), as
    # freefem/plane_strain/inlet.idp interpolates; exact for piecewise-linear data.
    pt = np.array([0.0, 0.25, 0.5, 0.75])
    pv = np.array([1.0, 2.0, 3.0, 2.0])
    t = np.array([0.125, 0.875, 1.125, 2.0, 3.9375])
    np.testing.assert_allclose(ribbon.periodic_series(pt, pv, 1.0, t), [1.5, 1.5, 1.5, 1.0, 1.25])
    assert np.all(ribbon.periodic_series([0.0], [4.2], 1.0, t) == 4.2)
    with pytest.raises(ValueError, match="phase times"):
        ribbon.periodic_series([0.0, 1.0], [1.0, 2.0], 1.0, t)


def test_inlet_to_gap_lag_recovers_a_known_delay_and_refuses_a_constant_feed():
    period, delay = 1.25, 0.35
    phases = np.arange(25) * period / 25
    q_phase = 1e-4 * (1 + 0.2 * np.cos(2 * np.pi * phases / period))
    t = np.arange(0, 3 * period, 0.05)
    inflow = ribbon.periodic_series(phases, q_phase, period, t)
    gap = 20e6 * (1 + 0.1 * np.cos(2 * np.pi * (t - delay) / period))
    lag = ribbon.inlet_to_gap_lag(t, inflow, gap, period)
    # the inflow is the piecewise-linear interpolant of a sampled cosine (25 phases): its phase at
    # the fundamental is exact by symmetry, so the lag is exact to round-off; 1e-6 s is generous
    assert lag["lag"] == pytest.approx(delay, abs=1e-6)
    assert lag["lag_fraction"] == pytest.approx(delay / period, abs=1e-6)
    assert lag["gap_relative_amplitude"] == pytest.approx(0.1, rel=1e-9)   # c = (2/N) sum: the cosine amplitude
    steady = ribbon.inlet_to_gap_lag(t, np.full(t.size, 1e-4), gap, period)
    assert steady["lag"] is None and steady["reason"] == "inflow constant at the screw period"
    short = ribbon.inlet_to_gap_lag(t[:10], inflow[:10], gap[:10], period)
    assert short["lag"] is None and "shorter" in short["reason"]
