"""Johanson rolling theory (workflow_scripts/johanson/theory.py), its stage and the FEM cross-check.

Tolerances: the model is closed-form plus smooth quadratures evaluated to round-off, so
identities hold to ~1e-12; comparisons against an independent scipy integration use the
integrator's requested tolerance times a safety factor of ~100.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import quad, solve_ivp

from workflow_scripts.johanson import theory as J

DIAMETER = 0.10   # m, Komarek B050H (Mazor Table 1)
WIDTH = 0.038     # m
GAP = 0.002       # m
DELTA_E = np.radians(40.0)
PHI_W = np.arctan(0.4)   # mu = 0.4 (Mazor §2.4)

PARAMETER_SETS = [  # (delta_E deg, mu, K, gap m)
    (40.0, 0.40, 5.0, 0.002),
    (35.0, 0.30, 3.0, 0.001),
    (50.0, 0.50, 8.0, 0.004),
    (45.0, 0.20, 4.2, 0.0005),
]


@pytest.mark.parametrize("delta_deg, mu, k, gap", PARAMETER_SETS)
def test_gradients_equal_at_nip_angle(delta_deg, mu, k, gap):
    # Eq. J5 defines alpha by equality of the gradients; the issue asks 1e-8 relative.
    d, pw = np.radians(delta_deg), np.arctan(mu)
    alpha = J.nip_angle(d, pw, k, gap, DIAMETER)
    slip = J.slip_log_gradient(alpha, d, pw, gap, DIAMETER)
    nip = J.nip_log_gradient(alpha, k, gap, DIAMETER)
    assert abs(slip - nip) <= 1e-8 * abs(slip)
    # and it is the crossing from the gap: below alpha the nip gradient is the smaller one
    below = np.linspace(1e-4, alpha * (1 - 1e-6), 200)
    assert np.all(J.nip_log_gradient(below, k, gap, DIAMETER) < J.slip_log_gradient(below, d, pw, gap, DIAMETER))


@pytest.mark.parametrize("delta_deg, mu, k, gap", PARAMETER_SETS)
def test_slip_region_matches_independent_ode_integration(delta_deg, mu, k, gap):
    # Module: quadrature of the log-gradient (Gauss-Legendre). Reference: DOP853 on the ODE
    # dσ/dθ = -(D/2) cos θ (dσ/dx)/σ · σ itself, rtol 1e-12 -> agreement to 1e-9 is ~1000x margin.
    d, pw = np.radians(delta_deg), np.arctan(mu)
    alpha = J.nip_angle(d, pw, k, gap, DIAMETER)
    limit = J.slip_limit_angle(d, pw)
    theta = np.linspace(alpha, limit, 40)
    model = J.slip_pressure_ratio(theta, alpha, d, pw, gap, DIAMETER)

    def rhs(t, y):
        return -0.5 * DIAMETER * np.cos(t) * J.slip_log_gradient(t, d, pw, gap, DIAMETER) * y

    ref = solve_ivp(rhs, (alpha, limit), [1.0], method="DOP853", rtol=1e-12, atol=1e-15, t_eval=theta)
    assert ref.success
    np.testing.assert_allclose(model, ref.y[0], rtol=1e-9)


def test_nip_region_profile_solves_nip_ode():
    # Eq. J6 must integrate Eq. J4: compare d ln σ/dθ by central differences (h = 1e-5 rad,
    # truncation O(h²) ~ 1e-10 relative, round-off ~ eps/h ~ 1e-11) with -(D/2) cos θ (J4).
    k = 5.0
    alpha = J.nip_angle(DELTA_E, PHI_W, k, GAP, DIAMETER)
    theta = np.linspace(0.05 * alpha, 0.95 * alpha, 25)
    h = 1e-5
    ln_p = lambda t: np.log(J.nip_pressure_ratio(t, k, GAP, DIAMETER))
    numeric = (ln_p(theta + h) - ln_p(theta - h)) / (2 * h)
    analytic = -0.5 * DIAMETER * np.cos(theta) * J.nip_log_gradient(theta, k, GAP, DIAMETER)
    np.testing.assert_allclose(numeric, analytic, rtol=1e-7)


def test_nip_region_conserves_mass_flux():
    # No slip in the nip region: ρ(θ) h(θ) cos θ = ρ_gap S with h = S + D(1 - cos θ) (Eq. J6).
    theta = np.linspace(0, np.radians(15), 50)
    rho = 0.6 * J.nip_density_ratio(theta, GAP, DIAMETER)
    flux = rho * (GAP + DIAMETER * (1 - np.cos(theta))) * np.cos(theta)
    np.testing.assert_allclose(flux, 0.6 * GAP, rtol=1e-12)


def test_nip_angle_trends():
    # Johanson's limits: alpha grows with delta_E and with wall friction, shrinks with K.
    base = dict(phi_w=PHI_W, compressibility=5.0, gap=GAP, diameter=DIAMETER)
    by_delta = [J.nip_angle(np.radians(x), **base) for x in (30, 35, 40, 45, 50, 55)]
    assert np.all(np.diff(by_delta) > 0)
    by_mu = [J.nip_angle(DELTA_E, np.arctan(mu), 5.0, GAP, DIAMETER) for mu in (0.1, 0.2, 0.3, 0.4, 0.5)]
    assert np.all(np.diff(by_mu) > 0)
    by_k = [J.nip_angle(DELTA_E, PHI_W, k, GAP, DIAMETER) for k in (2, 3, 4, 5, 6, 8, 12)]
    assert np.all(np.diff(by_k) < 0)


@pytest.mark.parametrize("delta_deg, mu, k, gap", PARAMETER_SETS)
def test_profile_monotone_continuous_and_peaks_at_gap(delta_deg, mu, k, gap):
    d, pw = np.radians(delta_deg), np.arctan(mu)
    p_max = 50e6
    alpha = J.nip_angle(d, pw, k, gap, DIAMETER)
    theta = np.linspace(0, J.slip_limit_angle(d, pw), 801)
    sigma = J.pressure_profile(theta, p_max, d, pw, k, gap, DIAMETER)
    assert sigma[0] == pytest.approx(p_max, rel=1e-12)   # s/(1+s-cos 0) rounds at ~K eps
    assert np.all(np.isfinite(sigma)) and np.all(sigma > 0)
    assert np.all(np.diff(sigma) < 0)            # pressure rises monotonically towards the gap
    # continuity at alpha: both branches give the same value there (to round-off)
    eps = 1e-9
    left = J.pressure_profile(np.array([alpha - eps]), p_max, d, pw, k, gap, DIAMETER, alpha=alpha)[0]
    right = J.pressure_profile(np.array([alpha + eps]), p_max, d, pw, k, gap, DIAMETER, alpha=alpha)[0]
    assert right == pytest.approx(left, rel=1e-6)


def test_invalid_inputs_are_refused_with_the_parameter_named():
    with pytest.raises(ValueError, match="phi_w .* >= delta_E"):
        J.nip_angle(np.radians(20), np.radians(25), 5.0, GAP, DIAMETER)
    with pytest.raises(ValueError, match="phi_w .* >= delta_E"):
        J.nip_angle(np.radians(25), np.radians(25), 5.0, GAP, DIAMETER)
    for k in (0.0, -1.0):
        with pytest.raises(ValueError, match="K = .*must be > 0"):
            J.nip_angle(DELTA_E, PHI_W, k, GAP, DIAMETER)
    for gap in (0.0, -1e-3):
        with pytest.raises(ValueError, match="gap = .*must be > 0"):
            J.nip_angle(DELTA_E, PHI_W, 5.0, gap, DIAMETER)
    with pytest.raises(ValueError, match="must be a finite number"):
        J.nip_angle(float("nan"), PHI_W, 5.0, GAP, DIAMETER)
    with pytest.raises(ValueError, match="friction coefficient"):
        J.wall_friction_angle(0.0)


def test_force_and_torque_match_adaptive_quadrature():
    # Eq. J8 over the full profile, checked against scipy.quad on pressure_profile itself,
    # split at alpha (kink): quad's epsrel 1e-11 -> 1e-8 comparison.
    k, p_max = 5.0, 30e6
    ft = J.force_and_torque(p_max, DELTA_E, PHI_W, k, GAP, DIAMETER, WIDTH)
    alpha = J.nip_angle(DELTA_E, PHI_W, k, GAP, DIAMETER)
    limit = J.slip_limit_angle(DELTA_E, PHI_W)
    sig = lambda t: J.pressure_profile(np.array([t]), p_max, DELTA_E, PHI_W, k, GAP, DIAMETER, alpha=alpha)[0]
    f_ref = sum(quad(lambda t: sig(t) * np.cos(t), a, b, epsrel=1e-11)[0] for a, b in ((0, alpha), (alpha, limit)))
    t_ref = sum(quad(lambda t: sig(t) * np.sin(t), a, b, epsrel=1e-11)[0] for a, b in ((0, alpha), (alpha, limit)))
    assert ft["force_total"] == pytest.approx(WIDTH * DIAMETER / 2 * f_ref, rel=1e-8)
    assert ft["torque_total"] == pytest.approx(WIDTH * (DIAMETER / 2) ** 2 * t_ref, rel=1e-8)
    assert 0 < ft["force_nip"] < ft["force_total"]


def test_feed_pressure_closure_round_trip():
    # Classic Johanson closure inverts the profile: the feed pressure the profile implies at θ0
    # gives back P_max (identity up to quadrature round-off).
    k, p_max = 4.0, 20e6
    theta0 = np.radians(25.0)
    feed = J.pressure_profile(np.array([theta0]), p_max, DELTA_E, PHI_W, k, GAP, DIAMETER)[0]
    assert J.peak_pressure_from_feed(feed, theta0, DELTA_E, PHI_W, k, GAP, DIAMETER) == pytest.approx(p_max, rel=1e-12)


def test_compressibility_from_power_law_curve_is_exact():
    # A die curve σ = c ρ^K has ln σ linear in ln ρ: the fit returns K to round-off, and the
    # self-consistent window ends where the nip angle says (ρ_α = ρ_gap · J6 ratio at α).
    k_true, c = 5.7, 4.0e8
    curve = lambda rho: c * np.asarray(rho) ** k_true
    rho = np.linspace(0.35, 0.8, 30)
    assert J.compressibility_fit(rho, curve(rho)) == pytest.approx(k_true, rel=1e-12)
    out = J.consistent_compressibility(curve, 0.65, 0.1, DELTA_E, PHI_W, GAP, DIAMETER)
    assert out["K"] == pytest.approx(k_true, rel=1e-12)
    assert out["alpha"] == pytest.approx(J.nip_angle(DELTA_E, PHI_W, k_true, GAP, DIAMETER), rel=1e-12)
    assert out["rho_low"] == pytest.approx(0.65 * J.nip_density_ratio(out["alpha"], GAP, DIAMETER), rel=1e-12)


def test_compressibility_window_converges_on_curved_law():
    # A curve whose log-slope changes with density (σ = c (ρ/(1-ρ))^2, slope 2/(1-ρ)): the fixed
    # point must satisfy its own definition (refit over the window it returns reproduces K).
    curve = lambda rho: 1e6 * (np.asarray(rho) / (1 - np.asarray(rho))) ** 2
    out = J.consistent_compressibility(curve, 0.7, 0.3, DELTA_E, PHI_W, GAP, DIAMETER)
    rho = np.exp(np.linspace(np.log(out["rho_low"]), np.log(out["rho_high"]), 200))
    assert J.compressibility_fit(rho, curve(rho)) == pytest.approx(out["K"], rel=1e-9)
    # slope of this curve lies between its end-point values on the window
    assert 2 / (1 - out["rho_low"]) < out["K"] < 2 / (1 - out["rho_high"])


def test_mass_balance_and_screw_constant():
    # ṁ = ρ_gap ρ_true S W π D N_R ([R10]); doubling the roll speed halves the ribbon density.
    rho_true, m_dot = 1560.0, 2.0e-3
    rho1 = J.gap_relative_density(m_dot, rho_true, GAP, WIDTH, 6.0, DIAMETER)
    rho2 = J.gap_relative_density(m_dot, rho_true, GAP, WIDTH, 12.0, DIAMETER)
    assert rho1 * rho_true * GAP * WIDTH * np.pi * DIAMETER * 6.0 / 60 == pytest.approx(m_dot, rel=1e-14)
    assert rho2 == pytest.approx(rho1 / 2, rel=1e-14)
    assert J.screw_constant(m_dot, 48.0) * 48.0 / 60 == pytest.approx(m_dot, rel=1e-14)


# ------------------------------------------------------------------------- stage on the real material
@pytest.fixture(scope="module")
def analytical_result():
    from workflow_scripts.common.config import load_config
    from workflow_scripts.common.validation import validate_config
    from workflow_scripts.johanson.operating_point import die_compaction_law, run_model

    cfg = validate_config(load_config("analytical"))
    law, meta = die_compaction_law(cfg)
    return cfg, law, meta, run_model(cfg, law, meta)


def test_stage_is_consistent_with_material_and_mass_balance(analytical_result):
    cfg, law, meta, result = analytical_result
    s = result["summary"]
    rolls = cfg["geometry"]["rolls"]
    # mass balance (docs/method.md §6): ρ_gap U_R S W = ρ_in v w² for the uniform 3-D feed
    w = cfg["geometry"]["chamber"]["side"]
    u_r = np.pi * rolls["diameter"] * cfg["operation"]["roll_rpm"] / 60
    expected_rho = (cfg["fem"]["inlet_relative_density"] * cfg["feed"]["uniform_velocity"] * w ** 2
                    / (u_r * rolls["gap"] * rolls["width"]))
    assert s["gap_relative_density"] == pytest.approx(expected_rho, rel=1e-12)
    # P_max is the material's closed-die stress at the gap density, not a typed number
    assert s["peak_pressure_Pa"] == pytest.approx(law(np.array([expected_rho]))[0], rel=1e-12)
    # K is the ln-ln slope of the same curve over the window the summary names (fixed point)
    lo, hi = s["compressibility_density_window"]
    rho = np.exp(np.linspace(np.log(lo), np.log(hi), 200))
    assert J.compressibility_fit(rho, law(rho)) == pytest.approx(s["compressibility_K"], rel=1e-9)
    assert s["nip_angle_deg"] == pytest.approx(np.degrees(J.nip_angle(
        np.radians(s["inputs"]["delta_E_deg"]), np.radians(s["inputs"]["phi_w_deg"]), s["compressibility_K"],
        rolls["gap"], rolls["diameter"])), rel=1e-12)
    # φ_w comes from the FEM's roll friction
    assert np.tan(np.radians(s["inputs"]["phi_w_deg"])) == pytest.approx(cfg["fem"]["friction_roll"], rel=1e-12)
    prof = result["profile"]
    assert np.all(np.diff(prof["pressure"].to_numpy()) < 0)
    assert prof["relative_density"].iloc[0] == pytest.approx(expected_rho, rel=1e-12)


def test_process_speed_sweep_scales_with_speed_ratio(analytical_result):
    # ρ_gap = c_s N_S / (ρ_true S W π D N_R): depends on N_S / N_R only; the operating point is on it.
    cfg, _, _, result = analytical_result
    sp = result["speeds"]
    ratio = sp["relative_density"] / sp["speed_ratio"]
    np.testing.assert_allclose(ratio, ratio.iloc[0], rtol=1e-12)
    s = result["summary"]
    op_ratio = s["inputs"]["screw_rpm"] / s["inputs"]["roll_rpm"]
    assert ratio.iloc[0] * op_ratio == pytest.approx(s["gap_relative_density"], rel=1e-12)
    feasible = sp[sp["feasible"]]
    assert len(feasible) > 5 and np.all(np.isfinite(feasible["peak_pressure"]))
    assert sp.loc[~sp["feasible"], "reason"].str.len().min() > 0   # every infeasible point says why
    # more feed per roll turn -> denser ribbon -> higher pressure (die curve is increasing)
    for _, part in feasible.groupby("roll_rpm"):
        assert np.all(np.diff(part.sort_values("screw_rpm")["peak_pressure"].to_numpy()) > 0)


def test_infeasible_feed_is_refused_with_numbers():
    # The base uniform velocity (1 cm/s) over the 6 x 6 cm inlet needs rho_gap >> 1.
    from workflow_scripts.common.config import load_config
    from workflow_scripts.common.validation import validate_config
    from workflow_scripts.fem.balance import FeedRejected
    from workflow_scripts.johanson.operating_point import die_compaction_law, run_model

    cfg = validate_config(load_config("analytical", {"feed": {"uniform_velocity": 0.01}}))
    law, meta = die_compaction_law(cfg)
    with pytest.raises(FeedRejected, match=r"gap relative density \d+\.\d+ >= 1"):
        run_model(cfg, law, meta)


@pytest.mark.tool
def test_analytical_scene_dag_runs_only_johanson(tmp_path):
    # The analytical scene through the real Snakefile: its default plan holds no simulation rule,
    # the Johanson rules build their outputs, and a changed delta_E reruns them (params trigger).
    import json
    import re

    from tests.rule_harness import dry_run, run_snakemake

    plan = dry_run(tmp_path, scene="analytical")
    assert plan.returncode == 0, plan.stderr[-3000:]
    planned = set(re.findall(r"^\s*(\w+)\s+\d+\s*$", plan.stdout, flags=re.M)) - {"total"}
    assert {"johanson_model", "johanson_plots"} <= planned, plan.stdout
    heavy = [r for r in planned if re.match(r"(dem|fem|bridge|regrid|cg|coarse|steady|inlet|ribbon|liggghts)", r)]
    assert heavy == [], f"analytical scene plans simulation rules: {heavy}"

    targets = ["results/analytical/johanson/summary.json", "results/analytical/johanson/pressure_profile.png",
               "results/analytical/johanson/nip_angle.png", "results/analytical/johanson/ribbon_density.png"]
    run_snakemake(tmp_path, targets, scene="analytical")
    out = tmp_path / "results" / "analytical" / "johanson"
    summary = json.loads((out / "summary.json").read_text())
    assert 0 < summary["nip_angle_deg"] < summary["slip_limit_angle_deg"]
    for png in ("pressure_profile.png", "nip_angle.png", "ribbon_density.png"):
        assert (out / png).stat().st_size > 10_000
    changed = dry_run(tmp_path, targets, scene="analytical",
                      overrides={"johanson": {"effective_friction_angle_deg": 45.0}})
    assert "johanson_model" in changed.stdout and "johanson_plots" in changed.stdout


# ----------------------------------------------------------------------- crosscheck pure functions
from workflow_scripts.johanson import crosscheck as C


def test_mean_roll_profile_averages_window_and_rolls():
    # Two rolls, three times; the window keeps the last two times. Linear-in-angle fields survive
    # the interpolation onto the common grid exactly, so the mean is exact.
    rows = []
    for t, scale in ((0.0, 100.0), (1.0, 1.0), (2.0, 3.0)):
        for roll, offset in (("upper", 0.0), ("lower", 2.0)):
            for a in np.linspace(0, 30, 16):
                rows.append((t, roll, -a, scale * (30 - a) + offset, 0.1 * a))
    t, r, a, p, s = map(np.array, zip(*rows))
    mean = C.mean_roll_profile(t, r, a, p, s, window_start=1.0, n_angles=31)
    np.testing.assert_allclose(mean["pressure"], 2.0 * (30 - mean["angle_deg"]) + 1.0, rtol=1e-12)
    np.testing.assert_allclose(mean["pressure_upper"], 2.0 * (30 - mean["angle_deg"]), rtol=1e-12)
    np.testing.assert_allclose(mean["shear"], 0.1 * mean["angle_deg"], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="NaN"):
        C.mean_roll_profile(t, r, a, np.where(p > 50, np.nan, p), s, window_start=1.0)


def test_mean_roll_profile_averages_the_width_in_3d():
    # A 3-D profile: the same angles at three vertex columns across the width, each linear in the
    # angle with its own level; the mean over the columns is exact (mixing them into one snapshot
    # would interpolate between columns at equal angles).
    rows = []
    for x, level in ((-0.01, 1.0), (0.0, 4.0), (0.01, 7.0)):
        for a in np.linspace(0, 12, 13):
            rows.append((0.0, "top", x, a, level * (12 - a), 0.0))
    t, r, x, a, p, s = map(np.array, zip(*rows))
    mean = C.mean_roll_profile(t, r, a, p, s, window_start=0.0, n_angles=25, x=x)
    np.testing.assert_allclose(mean["pressure"], 4.0 * (12 - mean["angle_deg"]), rtol=1e-12, atol=1e-12)


def test_profile_force_torque_against_closed_forms():
    # p = P0 constant on [0, θ1]: F/W = R P0 sin θ1, R² ∫ p sin = R² P0 (1 - cos θ1); trapezoid error
    # O(h²) with h = θ1/2000 -> relative 1e-7.
    angle = np.linspace(0, 20, 2001)
    th1 = np.radians(20)
    out = C.profile_force_torque(angle, np.full_like(angle, 1e6), np.full_like(angle, 2e5), 0.05)
    assert out["force_per_width"] == pytest.approx(0.05 * 1e6 * np.sin(th1), rel=1e-7)
    assert out["torque_per_width_pressure"] == pytest.approx(0.05 ** 2 * 1e6 * (1 - np.cos(th1)), rel=1e-7)
    assert out["torque_per_width_shear"] == pytest.approx(0.05 ** 2 * 2e5 * th1, rel=1e-12)


def test_profile_rms_error_zero_for_identical_and_scales():
    a = np.linspace(0, 25, 50)
    p = 1e7 * np.exp(-a / 4)
    assert C.profile_rms_error(a, p, a, p) == 0.0
    assert C.profile_rms_error(a, 1.1 * p, a, p) == pytest.approx(0.1 * np.sqrt(np.mean(p ** 2)) / p.max(), rel=1e-12)


def test_crosscheck_recovers_johanson_from_a_johanson_profile(analytical_result, tmp_path):
    # Feed the crosscheck a roll profile that *is* Johanson's (full slip τ = μ p above α, none below)
    # at the Johanson gap density: every FEM/Johanson ratio must be 1 to discretisation accuracy.
    # This is a test of the comparison's definitions, not a stand-in for FEM results.
    cfg, law, meta, result = analytical_result
    s, prof = result["summary"], result["profile"]
    mu = cfg["fem"]["friction_roll"]
    angle = np.linspace(0, prof["angle_deg"].max(), 3001)
    p = J.pressure_profile(np.radians(angle), s["peak_pressure_Pa"], np.radians(s["inputs"]["delta_E_deg"]),
                           np.radians(s["inputs"]["phi_w_deg"]), s["compressibility_K"],
                           cfg["geometry"]["rolls"]["gap"], cfg["geometry"]["rolls"]["diameter"])
    tau = np.where(angle >= s["nip_angle_deg"], mu * p, 0.0)
    frame = pd.DataFrame({"time": 0.0, "roll": "upper", "angle_deg": angle, "pressure": p, "shear": tau})
    out = C.crosscheck(cfg, {"gap_density": s["gap_relative_density"]}, frame, s, prof, law, meta)
    tab = out["table"].set_index("quantity")
    for q in ("peak_pressure", "gap_relative_density", "roll_force_per_width"):
        assert tab.loc[q, "fem_over_johanson"] == pytest.approx(1.0, rel=1e-5), q
        assert tab.loc[q, "fem_over_johanson_at_fem_density"] == pytest.approx(1.0, rel=1e-5), q
    # nip angle: the slip step is resolved to one cell of the crosscheck's common angle grid
    spacing = out["fem_mean_profile"]["angle_deg"].diff().max()
    assert tab.loc["nip_angle", "fem"] == pytest.approx(s["nip_angle_deg"], abs=spacing)
    assert tab.loc["profile_rms_error", "johanson"] < 1e-4
    # the report writers run on it too (they run for real only once the FEM stage delivers)
    C.write_markdown(tmp_path / "t.md", out["table"], {"gap_density": s["gap_relative_density"]}, "check",
                     out["window_start"])
    md = (tmp_path / "t.md").read_text()
    assert md.count("\n| ") == len(out["table"]) + 1 and "nan" not in md.split("| nip_angle |")[1].split("\n")[0]
    C.plot_crosscheck(out, prof, s, tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 10_000


def test_config_rules_refuse_bad_johanson_settings():
    from workflow_scripts.common.config import load_config
    from workflow_scripts.common.validation import ConfigError, validate_config

    with pytest.raises(ConfigError, match=r"johanson.effective_friction_angle_deg = 20.0: must exceed .* 21.8"):
        validate_config(load_config("analytical", {"johanson": {"effective_friction_angle_deg": 20.0}}))
    with pytest.raises(ConfigError, match=r"feed.source = 'dem': compaction.model = johanson"):
        validate_config(load_config("analytical", {"feed": {"source": "dem"}}))
    with pytest.raises(ConfigError, match=r"johanson.sweep.screw_rpm_min = 90"):
        validate_config(load_config("analytical", {"johanson": {"sweep": {"screw_rpm_min": 90, "screw_rpm_max": 50}}}))
    with pytest.raises(ConfigError, match=r"johanson.die_curve"):
        validate_config(load_config("analytical", {"johanson": {"die_curve": "linear"}}))
