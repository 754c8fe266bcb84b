"""FEM plots (workflow_scripts/fem/plots.py) from synthetic stage tables: 2-D and 3-D layouts."""
import json

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.fem import plots as fem_plots


def _tables(folder, widths, times):
    angle = np.linspace(0, 60, 13)
    rows = []
    for t in times:
        for roll in ("top", "bottom"):
            for x in widths:
                for a in angle:
                    row = {"time": t, "roll": roll, "angle_deg": a, "pressure": 2e7 * np.exp(-a / 5),
                           "shear": 4e6 * np.exp(-a / 5) * np.sign(a - 0.5)}
                    if len(widths) > 1:
                        row["x"] = x
                    rows.append(row)
    pd.DataFrame(rows).to_csv(folder / "roll_profile.csv", index=False)
    pd.DataFrame([{"time": t, "x": x, "rho": 0.57, "p_top": 2e7, "p_bottom": 2e7} for t in times for x in widths]
                 ).to_csv(folder / "gap.csv", index=False)
    pd.DataFrame({"time": times, "mass_in": 0.05, "mass_out": 0.05}).to_csv(folder / "mass_flux.csv", index=False)
    spin = [{"step": k, "phase": "spinup", "time": 0.25 * k, "iterations": 12 - k // 2, "residual": 5e-5,
             "mass_in": 0.05, "mass_out": 0.05 * (1 - 0.5 ** k), "gap_density": 0.57 * (1 - 0.5 ** k)}
            for k in range(1, 15)]
    rec = [{"step": k, "phase": "record", "time": t, "iterations": 3, "residual": 5e-5, "mass_in": 0.05,
            "mass_out": 0.05, "gap_density": 0.57} for k, t in enumerate(times)]
    pd.DataFrame(spin + rec).to_csv(folder / "solver_history.csv", index=False)
    (folder / "summary.json").write_text(json.dumps({"dimension": 3 if len(widths) > 1 else 2,
                                                     "peak_pressure_Pa": 2e7, "neutral_angle_deg": 0.5,
                                                     "nip_angle_deg": 10.0, "gap_density_mass_balance": 0.573}))


@pytest.mark.parametrize("widths,times", [([0.0], [0.0]), ([-0.019, 0.0, 0.019], [0.0, 0.05, 0.1])])
def test_both_figures_are_written_for_steady_and_recorded_runs(tmp_path, widths, times):
    _tables(tmp_path, widths, times)
    paths = fem_plots.plot_fem(tmp_path, tmp_path / "png")
    assert [p.name for p in paths] == ["roll_profile.png", "gap_history.png", "solver_history.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)    # a drawn figure, not an empty canvas


def test_an_empty_table_is_refused_by_name(tmp_path):
    _tables(tmp_path, [0.0], [0.0])
    pd.DataFrame(columns=["time", "mass_in", "mass_out"]).to_csv(tmp_path / "mass_flux.csv", index=False)
    with pytest.raises(ValueError, match="mass_flux.csv: no rows"):
        fem_plots.plot_fem(tmp_path)
