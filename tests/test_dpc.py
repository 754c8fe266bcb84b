"""Density-dependent DPC material (workflow_scripts/materials/dpc.py): surfaces, return, die curve, refusals."""
import math
import warnings

import numpy as np
import pandas as pd
import pytest

from workflow_scripts.common.config import REPO_ROOT
from workflow_scripts.common.freefem import format_param
from workflow_scripts.materials import dpc

MATERIAL = REPO_ROOT / "config" / "materials" / "mcc_ph101.yaml"
FIXTURES = REPO_ROOT / "tests" / "fixtures" / "panos2007_ph102"


@pytest.fixture(scope="module")
def mat():
    return dpc.load_material(MATERIAL)


def _raw(path=MATERIAL):
    import yaml
    return yaml.safe_load(open(path))


# ------------------------------------------------------------------------------------ material file
def test_material_file_documents_every_function(mat):
    raw = _raw()
    assert "PH-102" in raw["name"] and "representative" in raw["name"]   # not PH101 data: says so
    for key in dpc.FUNCTION_KEYS:
        f = raw["functions"][key]
        assert f["source"] and f["unit"] and "fit_max_relative_residual" in f
    assert raw["relative_density_range"] == [mat.rho_min, mat.rho_max]
    assert mat.alpha == pytest.approx(0.01)                       # Mazor 2018, §2.4.3


def _table_pairs():
    """(relative density, tabulated value) of each fitted function, in the units of the material."""
    tab = pd.read_csv(FIXTURES / "dpc.csv")
    cap = pd.read_csv(FIXTURES / "cap.csv")
    el = pd.read_csv(FIXTURES / "elastic.csv")
    cap["rho"] = 0.3 * np.exp(cap["volumetric_plastic_strain"])
    return {"cohesion": (tab["rho"], tab["cohesion_MPa"] * 1e6),
            "friction_angle": (tab["rho"], np.radians(tab["friction_angle_deg"])),
            "cap_eccentricity": (tab["rho"], tab["cap_eccentricity"]),
            "hydrostatic_yield": (cap["rho"], cap["hydrostatic_yield_MPa"] * 1e6),
            "youngs_modulus": (el["rho"], el["youngs_modulus_MPa"] * 1e6),
            "poisson_ratio": (el["rho"], el["poisson_ratio"])}


def _relative_misfit(mat, key):
    """Largest |fit - table| / |table| over the tabulated points inside the valid density range."""
    r, v = _table_pairs()[key]
    m = (r >= mat.rho_min - 1e-6) & (r <= mat.rho_max + 1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return float(np.max(np.abs(getattr(mat, key)(r[m]) - v[m]) / np.abs(v[m])))


def test_stated_residual_is_the_true_misfit(mat):
    """The residual written next to each function is the true max relative misfit of the tables
    (a documentation check: it says nothing about whether the fit is good enough)."""
    raw = _raw()
    for key in dpc.FUNCTION_KEYS:
        # the stated residual is rounded to 4 decimals
        assert _relative_misfit(mat, key) == pytest.approx(raw["functions"][key]["fit_max_relative_residual"],
                                                           abs=6e-5), key


# Stated tolerance for a fitted material function: within 10 % of every tabulated point of its
# table in the valid density range. The tables carry no uncertainty of their own (one published
# calibration; three tables have only 8 points in the range, too few to estimate a scatter beyond
# the fit), so the bound is a physical tolerance fixed independently of the fits: a 10 % change of a
# strength or stiffness is a different material, not a round-off of this one. For the cap hardening
# p_b(rho) it corresponds to a shift of 0.01-0.02 in relative density at a given pressure
# (d ln p_b / d rho = 5.6-19 between the tabulated points of rho 0.3-0.93).
FIT_TOLERANCE = 0.10

POOR_FITS = {
    "cohesion": "the 4-coefficient exp-polynomial cannot follow the table's 27-fold rise of d between "
                "rho 0.3 and 0.4 and its flattening to 0.5: misfit 48 % at rho 0.5 and 44 % at 0.4; needs "
                "another functional form (or piecewise interpolation) in workflow_scripts/materials/calibrate.py",
    "cap_eccentricity": "the quadratic cannot follow the table's jump of R from 0.312 (rho 0.4) to 0.586 (0.5): "
                        "misfit 23 % at rho 0.4 and 15 % at 0.5; needs another functional form",
}


@pytest.mark.parametrize("key", [pytest.param(k, marks=pytest.mark.xfail(strict=True, reason=POOR_FITS[k]))
                                 if k in POOR_FITS else k for k in dpc.FUNCTION_KEYS])
def test_fit_reproduces_its_table_within_the_stated_tolerance(mat, key):
    assert _relative_misfit(mat, key) <= FIT_TOLERANCE, key


def test_cap_origin_satisfies_the_hardening_relation(mat):
    """p_b = p_a + R (d + p_a tan beta) (Abaqus cap hardening), to round-off, with 0 < p_a < p_b."""
    r = np.linspace(mat.rho_min, mat.rho_max, 50)
    pa = dpc.cap_origin(mat, r)
    rhs = pa + mat.cap_eccentricity(r) * (mat.cohesion(r) + pa * np.tan(mat.friction_angle(r)))
    np.testing.assert_allclose(rhs, mat.hydrostatic_yield(r), rtol=1e-13)
    assert np.all((pa > 0) & (pa < mat.hydrostatic_yield(r)))


# ------------------------------------------------------------------------------------ invariants and surfaces
def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q


def test_invariants_of_known_states_and_rotation_invariance():
    s = 7.0e6
    uniaxial_compression = np.diag([0.0, 0.0, -s])
    p, q = dpc.stress_invariants(uniaxial_compression)
    assert p == pytest.approx(s / 3) and q == pytest.approx(s)            # Eqs. 2-3
    p, q = dpc.stress_invariants(-2e6 * np.eye(3))
    assert p == pytest.approx(2e6) and q == pytest.approx(0.0, abs=1e-6)
    pure_shear = np.array([[0, 1e6, 0], [1e6, 0, 0], [0, 0, 0]])
    p, q = dpc.stress_invariants(pure_shear)
    assert p == pytest.approx(0.0, abs=1e-9) and q == pytest.approx(math.sqrt(3) * 1e6)
    rng = np.random.default_rng(3)
    a = rng.normal(size=(3, 3)) * 1e6
    a = a + a.T
    Q = _rotation(4)
    np.testing.assert_allclose(dpc.stress_invariants(Q @ a @ Q.T), dpc.stress_invariants(a), rtol=1e-12)


@pytest.mark.parametrize("rho", [0.3, 0.5, 0.8, 0.93])
def test_surfaces_meet_tangentially(mat, rho):
    """Cap, transition and shear line join with common tangents (Eqs. 1, 4, 5), and the composite
    yield function is continuous across the region boundaries (relative jump O(h))."""
    d, beta, tb, R, pb, pa, qs, c = (float(v) for v in dpc._params(mat, rho))
    top = (pa, c * qs)                                  # cap meets transition at p = p_a
    assert abs(dpc.cap_yield(mat, *top, rho)) < 1e-9 * pb
    assert abs(dpc.transition_yield(mat, *top, rho)) < 1e-9 * pb
    p_t = pa - mat.alpha * qs * math.sin(beta)          # transition touches the shear line
    q_t = d + p_t * tb
    assert abs(dpc.transition_yield(mat, p_t, q_t, rho)) < 1e-9 * pb
    assert abs(dpc.shear_yield(mat, p_t, q_t, rho)) < 1e-9 * pb
    assert dpc.cap_yield(mat, pb, 0.0, rho) == pytest.approx(0.0, abs=1e-9 * pb)   # cap reaches p_b
    h = 1e-7 * pb
    off = 1e-3 * mat.alpha * qs           # small against the transition radius alpha q_s (curvature 1/r)
    for p0, q0 in [(pa, c * qs - off), (pa, c * qs + off), (p_t, q_t - off), (p_t, q_t + off)]:
        jump = abs(float(dpc.yield_function(mat, p0 + h, q0, rho)) - float(dpc.yield_function(mat, p0 - h, q0, rho)))
        assert jump < 1e-5 * pb


@pytest.mark.parametrize("rho", [0.3, 0.6, 0.93])
def test_yield_function_sign_inside_and_outside(mat, rho):
    """Points below the surface (q = 0 for apex < p < p_b, and half the surface height) are inside
    (F < 0), points above it outside (F > 0), in every region."""
    from workflow_scripts.materials.die import yield_surface_curve
    p_s, q_s = yield_surface_curve(mat, rho, n=600)
    inner = (p_s > p_s[0]) & (p_s < p_s[-1])
    assert np.all(dpc.yield_function(mat, p_s[inner], 0.0 * p_s[inner], rho) < 0)
    assert np.all(dpc.yield_function(mat, p_s[inner], 0.5 * q_s[inner], rho) < 0)
    assert np.all(dpc.yield_function(mat, p_s[inner], 1.01 * q_s[inner] + 1.0, rho) > 0)
    assert np.all(np.abs(dpc.yield_function(mat, p_s, q_s, rho)) < 1e-7 * float(mat.hydrostatic_yield(rho)))


def test_flow_direction_is_associated_on_the_cap_and_deviatoric_at_pa(mat):
    rho = 0.6
    d, beta, tb, R, pb, pa, qs, c = (float(v) for v in dpc._params(mat, rho))
    th = 0.7
    p, q = pa + R * qs * math.cos(th), c * qs * math.sin(th)      # a point on the cap
    h = 1e-6 * pb                        # central differences: round-off ~1e-16 pb / h, truncation ~h^2
    g = np.array([(dpc.cap_yield(mat, p + h, q, rho) - dpc.cap_yield(mat, p - h, q, rho)) / (2 * h),
                  (dpc.cap_yield(mat, p, q + h, rho) - dpc.cap_yield(mat, p, q - h, rho)) / (2 * h)])
    n = np.array(dpc.flow_direction(mat, p, q, rho), dtype=float)
    np.testing.assert_allclose(n, g / np.linalg.norm(g), atol=1e-6)
    nv, nq = dpc.flow_direction(mat, pa, 0.5 * qs, rho)
    assert abs(nv) < 1e-12 and nq == pytest.approx(1.0)
    nv, _ = dpc.flow_direction(mat, 0.2 * pa, qs, rho)            # below p_a: dilatant (Abaqus G_s)
    assert nv < 0


# ------------------------------------------------------------------------------------ stress return
def _random_increments(n, seed, scale):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        a = rng.normal(size=(3, 3)) * scale
        yield 0.5 * (a + a.T) - np.eye(3) * (rng.normal() + 0.3) * scale     # mostly compaction, some dilation


def test_every_update_ends_on_or_inside_the_surface(mat):
    """After each stress update F <= tol (tol = 1e-8 p_b, the return tolerance with margin) and the
    plastic increment is parallel to the flow direction of the returned state."""
    stress, rho = np.zeros((3, 3)), 0.45
    regions = set()
    for de in _random_increments(150, seed=11, scale=2e-3):
        stress, rho, region = dpc.stress_update(mat, stress, de, rho)
        p, q = dpc.stress_invariants(stress)
        assert float(dpc.yield_function(mat, p, q, rho)) <= 1e-8 * float(mat.hydrostatic_yield(rho))
        assert np.all(np.isfinite(stress)) and 0 < rho < 1
        regions.add(region)
    assert {0, 3} <= regions and regions & {1, 2}           # elastic, cap and shear/transition all visited


def test_return_flow_parallelism(mat):
    K, G = (float(v) for v in dpc.elastic_moduli(mat, 0.5))
    for ev, eq in [(0.08, 0.01), (0.01, 0.05), (-0.002, 0.02), (0.03, 0.03)]:
        p, q, rho, dv, ds, region = dpc.return_map_pq(mat, ev, eq, 0.5)
        assert region in (1, 2, 3)
        nv, nq = dpc.flow_direction(mat, p, q, rho)
        assert abs(dv * nq - ds * nv) < 1e-9
        assert abs(float(dpc.yield_function(mat, p, q, rho))) < 1e-8 * float(mat.hydrostatic_yield(rho))


@pytest.mark.parametrize("rate_v, rate_q", [(1.0, 0.0), (1.0, 0.6667), (0.2, 1.0), (0.0, 1.0),
                                            (-1e-3, 1.0), (-0.05, 1.0), (-0.5, 1.0), (-1.0, 0.0)])
def test_flow_stress_lies_on_the_surface_with_parallel_flow(mat, rate_v, rate_q):
    """Rigid-plastic flow stress: on the surface (|F| <= 1e-10 p_b) and the flow direction there is
    parallel to the given rate (cross product <= 1e-9); uniaxial flow gives the die state."""
    rho = 0.6
    p, q, region = dpc.flow_stress_pq(mat, rate_v, rate_q, rho)
    pb = float(mat.hydrostatic_yield(rho))
    assert abs(float(dpc.yield_function(mat, p, q, rho))) <= 1e-10 * pb
    nv, nq = (float(v) for v in dpc.flow_direction(mat, p, q, rho))
    n = math.hypot(rate_v, rate_q)
    assert abs(nv * rate_q / n - nq * rate_v / n) < 1e-9 and nv * rate_v + nq * rate_q > 0
    if (rate_v, rate_q) == (1.0, 0.6667):
        die = dpc.closed_die_rigid_plastic(mat, [rho])
        assert p == pytest.approx(float(die["p"].iloc[0]), rel=1e-4)


def test_hydrostatic_loading_moves_the_cap_as_pb_says(mat):
    """Hydrostatic compression: once yielding, p = p_b(rho_p) at every step and q stays 0."""
    stress, rho = np.zeros((3, 3)), 0.4
    de = -np.eye(3) * 1e-3
    plastic = 0
    for _ in range(200):
        stress, rho, region = dpc.stress_update(mat, stress, de, rho)
        p, q = dpc.stress_invariants(stress)
        assert q < 1e-9 * p
        if region == 3:
            plastic += 1
            assert p == pytest.approx(float(mat.hydrostatic_yield(rho)), rel=1e-8)
    assert plastic > 100 and rho > 0.5


def test_pure_shear_at_low_pressure_hits_the_shear_line(mat):
    """Prestress p0 = p_a/4 (elastic), then pure shear strain: the state ends on F_s = 0."""
    rho = 0.6
    pa = float(dpc.cap_origin(mat, rho))
    K, G = (float(v) for v in dpc.elastic_moduli(mat, rho))
    stress, rho, region = dpc.stress_update(mat, np.zeros((3, 3)), -np.eye(3) * (0.25 * pa / (3 * K)), rho)
    assert region == 0
    shear = np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]]) * 2e-4
    for _ in range(100):
        stress, rho, region = dpc.stress_update(mat, stress, shear, rho)
    p, q = dpc.stress_invariants(stress)
    assert region == dpc.REGION_SHEAR and p < pa
    assert abs(float(dpc.shear_yield(mat, p, q, rho))) < 1e-7 * float(mat.hydrostatic_yield(rho))


def test_update_is_isotropic(mat):
    """Rotated input (stress and strain increment) gives the rotated output (isotropy)."""
    Q = _rotation(7)
    s0 = np.diag([-1e6, -2e6, -1.5e6]); s0[0, 1] = s0[1, 0] = 3e5
    de = np.array([[-0.01, 0.004, 0.0], [0.004, -0.03, 0.001], [0.0, 0.001, 0.0]])
    s1, r1, _ = dpc.stress_update(mat, s0, de, 0.45)
    s2, r2, _ = dpc.stress_update(mat, Q @ s0 @ Q.T, Q @ de @ Q.T, 0.45)
    np.testing.assert_allclose(s2, Q @ s1 @ Q.T, atol=1e-6 * np.abs(s1).max())
    assert r2 == pytest.approx(r1, rel=1e-10)


# ------------------------------------------------------------------------------------ closed die
def test_closed_die_path_stays_on_the_cap_and_converges_in_step(mat):
    coarse = dpc.integrate_closed_die(mat, 0.3, 0.8, 150)
    fine = dpc.integrate_closed_die(mat, 0.3, 0.8, 300)
    assert (coarse["yield_value"] <= 1e-8 * mat.hydrostatic_yield(coarse["rho_plastic"])).all()
    assert (coarse["region"].iloc[-100:] == dpc.REGION_CAP).all()
    assert (coarse["rho_plastic"] <= coarse["rho"] + 1e-12).all()
    # backward Euler is first order: halving the step changes the end state by O(step)
    end = abs(coarse["axial_stress"].iloc[-1] - fine["axial_stress"].iloc[-1]) / fine["axial_stress"].iloc[-1]
    assert end < 1e-3
    curve = dpc.closed_die_curve(mat, [0.4, 0.6, 0.8])
    assert set(curve.columns) >= {"rho", "axial_stress", "radial_stress", "p", "q"}
    np.testing.assert_allclose(curve["p"], (curve["axial_stress"] + 2 * curve["radial_stress"]) / 3, rtol=1e-9)
    np.testing.assert_allclose(curve["q"], curve["axial_stress"] - curve["radial_stress"], rtol=1e-9)


def _stiffer(mat, factor):
    E = mat.youngs_modulus
    return mat.with_functions(youngs_modulus=dpc.DensityFunction(
        E.name, E.form, (E.coefficients[0] + math.log(factor),) + E.coefficients[1:], E.rho_min, E.rho_max))


def test_rigid_plastic_limit_is_the_stiff_elastoplastic_path(mat):
    """E -> infinity: the elastoplastic die curve tends to the analytic rigid-plastic cap state
    (uniaxial flow, q = 2 (p - p_a) c^2 / (3 R^2)), at first order in the compliance 1/E:
    E x 3 -> E x 30 divides the difference by ~10 (accepted 5..20; observed 7.8 % -> 0.8 %), and at
    E x 30 it is < 2 %."""
    rho = np.array([0.4, 0.55, 0.7])
    rp = dpc.closed_die_rigid_plastic(mat, rho)
    errs = []
    for factor in (3.0, 30.0):
        ep = dpc.closed_die_curve(_stiffer(mat, factor), rho, steps_per_unit_strain=300)
        errs.append(np.max(np.abs(ep["axial_stress"] - rp["axial_stress"]) / rp["axial_stress"]))
    assert errs[1] < 0.02
    assert 5.0 < errs[0] / errs[1] < 20.0


# ------------------------------------------------------------------------------------ refusals
def _variant(**changes):
    raw = _raw()
    for dotted, value in changes.items():
        node = raw
        keys = dotted.split(".")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return raw


@pytest.mark.parametrize("changes, words", [
    ({"alpha": 0.0}, "alpha"),
    ({"alpha": 1e-6}, "alpha"),
    ({"functions.friction_angle.form": "poly", "functions.friction_angle.coefficients": [math.radians(89.5)]}, "friction angle"),
    ({"functions.cap_eccentricity.form": "poly", "functions.cap_eccentricity.coefficients": [1e-5]}, "cap eccentricity"),
    ({"functions.poisson_ratio.form": "poly", "functions.poisson_ratio.coefficients": [0.5]}, "Poisson"),
    ({"functions.hydrostatic_yield.form": "poly", "functions.hydrostatic_yield.coefficients": [1.0]}, "p_b > R d"),
    ({"relative_density_range": [0.3, 1.2]}, "relative_density_range"),
    ({"functions.cohesion.coefficients": [1, 2, 3, 4, 5]}, "coefficients"),
    ({"functions.cohesion.coefficients": [float("nan")]}, "finite"),
])
def test_degenerate_material_is_refused(changes, words):
    with pytest.raises(dpc.MaterialError, match=words):
        dpc.material_from_dict(_variant(**changes))


def test_density_outside_range_clamps_with_warning_or_refuses(mat):
    dpc._WARNED_OUT_OF_RANGE.discard("cohesion")
    with pytest.warns(RuntimeWarning, match="outside the valid range"):
        assert mat.cohesion(0.99) == pytest.approx(float(mat.cohesion(mat.rho_max)))
    strict = dpc.material_from_dict(_variant(out_of_range="refuse"))
    with pytest.raises(dpc.MaterialError, match="outside the valid range"):
        strict.hydrostatic_yield(0.2)
    with pytest.raises(dpc.MaterialError, match="NaN"):
        mat.cohesion(float("nan"))
    with pytest.raises(dpc.ReturnMappingError, match="NaN"):
        dpc.stress_update(mat, np.zeros((3, 3)), np.full((3, 3), np.nan), 0.5)


def test_freefem_parameters_are_valid_declarations(mat):
    params = dpc.material_freefem_params(mat)
    for name, value in params.items():
        format_param(name, value)                     # raises on bad names / non-finite values
    for stem in ("Cohesion", "Beta", "CapR", "Pb", "Young", "Poisson"):
        assert params[f"dpc{stem}Kind"] in (0, 1)
        assert all(f"dpc{stem}C{k}" in params for k in range(4))
    assert params["dpcAlpha"] == mat.alpha


def test_config_rules_for_the_materials_stage(tmp_path):
    """Cross-field rules (validation.check_materials) name key, value and rule."""
    import yaml

    from workflow_scripts.common.config import load_config
    from workflow_scripts.common.validation import ConfigError, validate_config
    cfg = load_config({"materials": {"die_check": {"rho_end": 0.99}, "plot_densities": [0.2]}})
    with pytest.raises(ConfigError) as err:
        validate_config(cfg)
    text = str(err.value)
    assert "materials.die_check.rho_end = 0.99" in text and "rho_max" in text
    assert "materials.plot_densities = 0.2" in text
    bad = _raw()
    bad["alpha"] = 0.0
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(bad))
    with pytest.raises(ConfigError, match="fem.material .* alpha"):
        validate_config(load_config({"fem": {"material": str(path)}}))


def test_large_trial_returns_in_one_backward_euler_step(mat):
    """A trial far outside the surface (ev_tr 0.25, eq_tr 0.22 at rho 0.3: the moduli and p_b change
    by e-folds over the return) that the Newton iteration from the linearised guess does not solve:
    the continuation finds the single backward-Euler state, the same root a solver started near it
    finds (so the update does not fall back to substeps, which change the answer)."""
    from scipy.optimize import root

    ev_tr, eq_tr, rho_n = 0.251219, 0.216155, 0.3
    p, q, rho, dv, ds, region = dpc.return_map_pq(mat, ev_tr, eq_tr, rho_n)
    scale = float(mat.hydrostatic_yield(rho_n))
    sol = root(lambda x: dpc._return_residual(mat, x, ev_tr, eq_tr, rho_n, scale), [0.15, 0.2], method="hybr")
    assert sol.success
    np.testing.assert_allclose([dv, ds], sol.x, rtol=1e-7)
    assert abs(float(dpc.yield_function(mat, p, q, rho))) <= 1e-8 * scale and region == 3



def _dilating_shear_trial(mat, rho_n):
    """A trial on the shear side at rho_n whose unfloored return dilates (dv < 0)."""
    K, G = (float(v) for v in dpc.elastic_moduli(mat, rho_n))
    p0 = 0.2 * float(dpc.cap_origin(mat, rho_n))
    q_line = float(mat.cohesion(rho_n)) + p0 * math.tan(float(mat.friction_angle(rho_n)))
    return p0 / K, 3.0 * q_line / (3.0 * G)   # ev_tr, eq_tr: trial q three times the shear line's


FLOOR, FADE = 0.3, 0.05


def test_dilatancy_factor_is_a_c1_step_from_the_floor():
    """0 at and below the floor, 1 from floor + fade on, 1/2 half way, and no kink at either end: the
    central difference there is 1.5 h / fade^2 (6e-5 at h = 1e-7), 2e-6 of the peak slope 1.5 / fade,
    where a kink would give half the one-sided slope."""
    rho = np.array([0.2, FLOOR, FLOOR + 0.5 * FADE, FLOOR + FADE, 0.9])
    np.testing.assert_allclose(dpc.dilatancy_factor(rho, FLOOR, FADE), [0, 0, 0.5, 1, 1], atol=1e-15)
    h = 1e-7
    for end in (FLOOR, FLOOR + FADE):
        slope = (dpc.dilatancy_factor(end + h, FLOOR, FADE) - dpc.dilatancy_factor(end - h, FLOOR, FADE)) / (2 * h)
        assert abs(float(slope)) < 1e-4 * 1.5 / FADE
    assert dpc.dilatancy_factor(0.1) == 1.0                      # no floor: the Abaqus potential


def test_density_floor_leaves_returns_above_the_fade_unchanged(mat):
    """A dilating shear-side return from rho 0.5 ends far above floor + fade: with the floor it is the
    unfloored return exactly (factor 1 along the whole iteration). From rho 0.32 the unfloored
    return dilates; with the floor it dilates less, stays above the floor and still satisfies
    F = 0 and the faded flow rule (the return's own residual) to its tolerance."""
    ev_tr, eq_tr = _dilating_shear_trial(mat, 0.5)
    free = dpc.return_map_pq(mat, ev_tr, eq_tr, 0.5)
    assert free[3] < 0 and free[2] > FLOOR + FADE
    assert dpc.return_map_pq(mat, ev_tr, eq_tr, 0.5, FLOOR, FADE) == free
    ev_tr, eq_tr = _dilating_shear_trial(mat, 0.32)
    free = dpc.return_map_pq(mat, ev_tr, eq_tr, 0.32)
    held = dpc.return_map_pq(mat, ev_tr, eq_tr, 0.32, FLOOR, FADE)
    assert free[3] < held[3] < 0 and held[2] > FLOOR
    scale = float(mat.hydrostatic_yield(0.32))
    r = dpc._return_residual(mat, held[3:5], ev_tr, eq_tr, 0.32, scale, (FLOOR, FADE))
    assert np.abs(r).max() <= 1e-9
    with pytest.raises(ValueError, match="floor_fade"):
        dpc.return_map_pq(mat, ev_tr, eq_tr, 0.32, FLOOR, 0.0)


def test_density_floor_stops_shear_dilation_and_lets_tension_part(mat):
    """Poured powder (rho 0.3) compacted isotropically onto the cap (0.3027), unloaded, sheared at
    constant volume to the cap's top, then extended isotropically. Unfloored, the extension returns
    on the shear side with dilation below the poured density while the powder still carries shear
    (rho < 0.3 at q > 0, p above the apex). With the floor 0.3 (fade 0.05) every shear-side state
    with q > 0 stays at or above 0.3 on the surface, and the density falls below 0.3 only at the
    apex (q = 0, p = -d / tan(beta)): the powder parts in tension instead of thinning under shear."""
    inc = [(-0.0025, 0.0)] * 20 + [(0.002, 0.0)] * 5 + [(0.0, 0.004)] * 40 + [(0.003, 0.0)] * 20
    apex = -float(mat.cohesion(0.3)) / math.tan(float(mat.friction_angle(0.3)))
    scale = float(mat.hydrostatic_yield(0.3))
    for floor in (0.0, FLOOR):
        stress, rho, states = np.zeros((3, 3)), 0.3, []
        for ev, exy in inc:
            de = np.diag([ev / 3.0] * 3)
            de[0, 1] = de[1, 0] = exy
            stress, rho, region = dpc.stress_update(mat, stress, de, rho, floor, FADE)
            p, q = dpc.stress_invariants(stress)
            states.append((rho, region, float(p), float(q)))
        loose = [s for s in states if s[0] < 0.3 * (1 - 1e-12)]
        if floor == 0.0:
            assert any(q > 1e-3 * scale and p > apex + 1e-3 * scale for _, _, p, q in loose)
        else:
            assert loose, "the extension ends in tension: the powder parts"
            for _, _, p, q in loose:
                assert q <= 1e-9 * scale and p == pytest.approx(apex, rel=1e-9)
            sheared = [s for s in states if s[1] in (dpc.REGION_SHEAR, dpc.REGION_TRANSITION) and s[3] > 1e-3 * scale]
            assert sheared
            for r, _, p, q in sheared:
                assert abs(float(dpc.yield_function(mat, p, q, r))) <= 1e-8 * scale
