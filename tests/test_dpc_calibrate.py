"""Calibration of DPC density functions from closed-die data (workflow_scripts/materials/calibrate.py)."""
import numpy as np
import pytest

from workflow_scripts.common.config import REPO_ROOT
from workflow_scripts.materials import calibrate as dpc_calibrate
from workflow_scripts.materials import dpc

MATERIAL = REPO_ROOT / "config" / "materials" / "mcc_ph101.yaml"
FITTED = ("cohesion", "friction_angle", "cap_eccentricity", "hydrostatic_yield")


@pytest.fixture(scope="module")
def mat():
    return dpc.load_material(MATERIAL)


def test_round_trip_recovers_the_coefficients(mat):
    """Exact die data (rigid-plastic die state + diametral/uniaxial strengths) synthesised from a
    known material, fitted with the same functional forms, give back its coefficients. The data
    are exact and the least-squares problems consistent, so only round-off (amplified by the
    conditioning of the cubic Vandermonde fits, ~1e4) separates them: rtol 1e-6."""
    rho = np.linspace(mat.rho_min, mat.rho_max, 17)
    die = dpc_calibrate.synthesise_die_data(mat, rho)
    fitted, points = dpc_calibrate.fit_die_data(die, reference=mat, alpha=mat.alpha)
    for key in FITTED:
        want = getattr(mat, key).coefficients
        got = fitted["functions"][key]["coefficients"]
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9, err_msg=key)
    np.testing.assert_allclose(points["cap_origin"], dpc.cap_origin(mat, rho), rtol=1e-9)
    again = dpc.material_from_dict(fitted)
    np.testing.assert_allclose(dpc.closed_die_rigid_plastic(again, rho)["axial_stress"], die["axial_stress"], rtol=1e-8)


def test_round_trip_with_noise_stays_close(mat):
    """0.5 % random error on the die stresses (seeded): the least-squares fit over 17 points averages
    it down, so p_b(rho) stays within 1.5 % and R(rho) (which depends on the stress ratio, error
    ~0.7 % per point) within 3 % of the truth (observed over four seeds: 0.11-0.35 % and 0.4-1.2 %)."""
    rng = np.random.default_rng(20240)
    rho = np.linspace(mat.rho_min, mat.rho_max, 17)
    die = dpc_calibrate.synthesise_die_data(mat, rho)
    for col in ("axial_stress", "radial_stress"):
        die[col] *= 1.0 + 0.005 * rng.standard_normal(len(die))
    fitted, _ = dpc_calibrate.fit_die_data(die, reference=mat, alpha=mat.alpha)
    got = dpc.material_from_dict(fitted)
    r = np.linspace(mat.rho_min, mat.rho_max, 50)
    assert np.max(np.abs(got.hydrostatic_yield(r) / mat.hydrostatic_yield(r) - 1)) < 0.015
    assert np.max(np.abs(got.cap_eccentricity(r) / mat.cap_eccentricity(r) - 1)) < 0.03


def test_bad_die_data_are_refused(mat):
    die = dpc_calibrate.synthesise_die_data(mat, np.linspace(0.3, 0.9, 8))
    bad = die.copy()
    bad.loc[3, "radial_stress"] = bad.loc[3, "axial_stress"] * 1.1
    with pytest.raises(ValueError, match="radial_stress"):
        dpc_calibrate.fit_die_data(bad, reference=mat)
    with pytest.raises(ValueError, match="axial_stress"):
        dpc_calibrate.fit_die_data(die.drop(columns="axial_stress"), reference=mat)
    nan = die.copy()
    nan.loc[2, "rho"] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        dpc_calibrate.fit_die_data(nan, reference=mat)


def test_cli_writes_a_loadable_material_and_plot(mat, tmp_path):
    rho = np.linspace(0.3, 0.9, 13)
    csv = tmp_path / "die.csv"
    dpc_calibrate.synthesise_die_data(mat, rho).to_csv(csv, index=False)
    out = tmp_path / "fitted.yaml"
    png = tmp_path / "fit.png"
    assert dpc_calibrate.main(["die", str(csv), "--reference", str(MATERIAL), "--out", str(out),
                               "--plot", str(png)]) == 0
    got = dpc.load_material(out)
    assert (got.rho_min, got.rho_max) == pytest.approx((0.3, 0.9))
    np.testing.assert_allclose(got.hydrostatic_yield(rho), mat.hydrostatic_yield(rho), rtol=1e-6)
    assert png.stat().st_size > 10_000


def test_tables_command_regenerates_the_shipped_material(tmp_path):
    """config/materials/mcc_ph101.yaml is exactly what the tables command writes from the fixtures."""
    out = tmp_path / "m.yaml"
    assert dpc_calibrate.main(["tables", "--out", str(out)]) == 0
    import yaml
    assert yaml.safe_load(out.read_text()) == yaml.safe_load(MATERIAL.read_text())
