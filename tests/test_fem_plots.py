"""FEM plots (workflow_scripts/fem/plots.py) from synthetic stage tables: 2-D and 3-D layouts.

The figures are checked by what a reader sees: each plotted line carries exactly the numbers of
the table it claims to show (at the time, width position and roll its title and legend name), the
marker lines sit at the summary's angles and densities, and the PNGs are the figures drawn."""
import json

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.fem import plots as fem_plots

ANGLES = np.linspace(0, 60, 13)
ROLL_SCALE = {"top": 1.0, "bottom": 0.9}       # distinct rolls, so a swapped legend is seen


def _pressure(a, roll, t, x):
    return 2e7 * np.exp(-a / 5) * ROLL_SCALE[roll] * (1 + t) * (1 + 10 * x ** 2)


def _shear(a, roll, t, x):
    return 4e6 * np.exp(-a / 5) * np.sign(a - 0.5) * ROLL_SCALE[roll] * (1 + t) * (1 + 10 * x)


def _rho(t, x):
    return 0.57 + 0.1 * t + 0.5 * x ** 2


def _tables(folder, widths, times):
    rows = []
    for t in times:
        for roll in ("top", "bottom"):
            for x in widths:
                for a in ANGLES[::-1]:                 # unsorted on purpose: the plot sorts by angle
                    row = {"time": t, "roll": roll, "angle_deg": a, "pressure": _pressure(a, roll, t, x),
                           "shear": _shear(a, roll, t, x)}
                    if len(widths) > 1:
                        row["x"] = x
                    rows.append(row)
    pd.DataFrame(rows).to_csv(folder / "roll_profile.csv", index=False)
    pd.DataFrame([{"time": t, "x": x, "rho": _rho(t, x), "p_top": 2e7 * (1 + t), "p_bottom": 1.9e7 * (1 + t)}
                  for t in times for x in widths]).to_csv(folder / "gap.csv", index=False)
    pd.DataFrame({"time": times, "mass_in": 0.05, "mass_out": [0.05 * (1 - 0.01 * k) for k in range(len(times))]}
                 ).to_csv(folder / "mass_flux.csv", index=False)
    spin = [{"step": k, "phase": "spinup", "time": 0.25 * k, "iterations": 12 - k // 2, "residual": 5e-5,
             "mass_in": 0.05, "mass_out": 0.05 * (1 - 0.5 ** k), "gap_density": 0.57 * (1 - 0.5 ** k)}
            for k in range(1, 15)]
    rec = [{"step": k, "phase": "record", "time": t, "iterations": 3, "residual": 5e-5, "mass_in": 0.05,
            "mass_out": 0.05, "gap_density": 0.57} for k, t in enumerate(times)]
    pd.DataFrame(spin + rec).to_csv(folder / "solver_history.csv", index=False)
    (folder / "summary.json").write_text(json.dumps({"dimension": 3 if len(widths) > 1 else 2,
                                                     "peak_pressure_Pa": 2e7, "neutral_angle_deg": 0.5,
                                                     "nip_angle_deg": 10.0, "gap_density_mass_balance": 0.573,
                                                     "spinup_steps": 14}))


def _line(ax, label):
    lines = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(lines) == 1, f"one line labelled {label!r} expected, got {[ln.get_label() for ln in ax.get_lines()]}"
    return np.asarray(lines[0].get_xdata(), float), np.asarray(lines[0].get_ydata(), float)


def _vertical_at(ax, label):
    x, _ = _line(ax, label)
    assert np.all(x == x[0])
    return x[0]


CASES = [([0.0], [0.0]), ([-0.019, 0.0, 0.019], [0.0, 0.05, 0.1])]


@pytest.fixture(params=CASES, ids=["2d-steady", "3d-recorded"])
def figures(request, tmp_path):
    widths, times = request.param
    _tables(tmp_path, widths, times)
    figs = fem_plots.fem_figures(tmp_path)
    yield widths, times, figs
    import matplotlib.pyplot as plt
    for fig in figs.values():
        plt.close(fig)


def test_roll_profile_shows_the_last_recorded_mid_width_profile_of_each_roll(figures):
    widths, times, figs = figures
    pressure_ax, shear_ax = figs["roll_profile"].axes
    t_last = max(times)
    for roll in ("top", "bottom"):
        a, p = _line(pressure_ax, f"{roll} roll")
        np.testing.assert_allclose(a, ANGLES)                                   # sorted by angle
        np.testing.assert_allclose(p, _pressure(ANGLES, roll, t_last, 0.0) / 1e6, rtol=1e-12)   # MPa
        a, s = _line(shear_ax, f"{roll} roll")
        np.testing.assert_allclose(s, _shear(ANGLES, roll, t_last, 0.0) / 1e6, rtol=1e-12)
    for ax in (pressure_ax, shear_ax):
        assert _vertical_at(ax, "neutral angle") == 0.5 and _vertical_at(ax, "end of gross slip") == 10.0
    assert "MPa" in pressure_ax.get_ylabel() and "deg" in shear_ax.get_xlabel()
    assert f"t = {t_last:.3g} s" in pressure_ax.get_title() and "peak 20 MPa" in pressure_ax.get_title()


def test_gap_history_shows_the_width_means_the_flux_and_the_last_slice(figures):
    widths, times, figs = figures
    axes = figs["gap_history"].axes
    assert len(axes) == (4 if len(widths) > 1 else 3)
    t = np.array(sorted(times))
    x = np.array(widths)
    mean_rho = np.array([_rho(tk, x).mean() for tk in t])
    tt, rho = _line(axes[0], "FEM")
    np.testing.assert_allclose(tt, t)
    np.testing.assert_allclose(rho, mean_rho, rtol=1e-12)
    _, level = _line(axes[0], "a-priori mass balance")
    assert np.all(level == 0.573)
    np.testing.assert_allclose(_line(axes[1], "top roll")[1], 20 * (1 + t), rtol=1e-12)     # MPa
    np.testing.assert_allclose(_line(axes[1], "bottom roll")[1], 19 * (1 + t), rtol=1e-12)
    np.testing.assert_allclose(_line(axes[2], "in (z1)")[1], 0.05)
    np.testing.assert_allclose(_line(axes[2], "out (gap)")[1], [0.05 * (1 - 0.01 * k) for k in range(len(t))])
    assert ("kg/s" if len(widths) > 1 else "kg/(s m)") in axes[2].get_ylabel()
    if len(widths) > 1:
        (line,) = axes[3].get_lines()
        np.testing.assert_allclose(line.get_xdata(), x * 100)                    # cm
        np.testing.assert_allclose(line.get_ydata(), _rho(t[-1], x), rtol=1e-12)
    else:   # one record: drawn as points on absolute scales (equal in and out read as equal)
        assert _line(axes[0], "FEM") and axes[0].get_lines()[0].get_marker() == "o"
        assert axes[0].get_ylim() == (0, 1)


def test_solver_history_shows_every_step_by_phase(figures):
    widths, times, figs = figures
    density_ax, imbalance_ax, maps_ax = figs["solver_history"].axes
    k = np.arange(1, 15)
    n, rho = _line(density_ax, "spinup")
    np.testing.assert_allclose(n, k)
    np.testing.assert_allclose(rho, 0.57 * (1 - 0.5 ** k), rtol=1e-12)
    np.testing.assert_allclose(_line(imbalance_ax, "spinup")[1], 0.5 ** k, rtol=1e-9)
    np.testing.assert_allclose(_line(maps_ax, "spinup")[1], 12 - k // 2)
    n, rho = _line(density_ax, "record")
    np.testing.assert_allclose(n, 14 + np.arange(1, len(times) + 1))         # after the spin-up
    np.testing.assert_allclose(rho, 0.57)
    assert imbalance_ax.get_yscale() == "log"
    assert "14 spin-up steps" in density_ax.get_title()


@pytest.mark.parametrize("widths,times", CASES)
def test_the_rule_writes_the_three_figures(tmp_path, widths, times):
    import matplotlib.image as mpimg
    _tables(tmp_path, widths, times)
    paths = fem_plots.plot_fem(tmp_path, tmp_path / "png")
    assert [p.name for p in paths] == ["roll_profile.png", "gap_history.png", "solver_history.png"]
    # the figures at 120 dpi: 7 x 6 in, 7 x (2.3 x panels) in, 7 x 6.9 in
    panels = 4 if len(widths) > 1 else 3
    shapes = [mpimg.imread(p).shape[:2] for p in paths]
    assert shapes == [(720, 840), (round(2.3 * panels * 120), 840), (828, 840)]
    roll = mpimg.imread(paths[0])
    assert roll[..., :3].std() > 0.05                  # drawn, not a blank canvas


def test_an_empty_table_is_refused_by_name(tmp_path):
    _tables(tmp_path, [0.0], [0.0])
    pd.DataFrame(columns=["time", "mass_in", "mass_out"]).to_csv(tmp_path / "mass_flux.csv", index=False)
    with pytest.raises(ValueError, match="mass_flux.csv: no rows"):
        fem_plots.plot_fem(tmp_path)
