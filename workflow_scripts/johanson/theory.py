r"""Johanson's rolling theory for granular solids, with a mass-balance closure for a fixed-gap press.

Pure, vectorised functions (numpy arrays in, numpy arrays out, SI units, angles in radians); all
file I/O lives in :mod:`workflow_scripts.johanson.operating_point`.

Sources
-------
[J65]  J. R. Johanson, "A rolling theory for granular solids", J. Appl. Mech. 32 (1965) 842-848.
[R10]  G. Reynolds, R. Ingale, R. Roberts, S. Kothari, B. Gururajan, "Practical application of
       roller compaction process modeling", Comput. Chem. Eng. 34 (2010) 1049-1057.
[B05]  G. Bindhumadhavan, J. P. K. Seville, M. J. Adams, R. W. Greenwood, S. Fitzpatrick,
       "Roll compaction of a pharmaceutical excipient: experimental validation of rolling theory
       for granular solids", Chem. Eng. Sci. 60 (2005) 3891-3897.

Frame and symbols
-----------------
θ is the angle on the roll surface measured from the line of roll centres (θ = 0 at the narrowest
gap, growing upstream). x is the coordinate along the flow, increasing towards the gap, so
dx = (D/2) cos θ dθ in magnitude and dσ/dx > 0 means the pressure rises towards the gap.
D roll diameter, W roll width, S gap (full gap between the rolls), s = S/D.
δ_E effective angle of internal friction, φ_w wall (roll) friction angle, K compressibility
(P₁/P₂ = (ρ₁/ρ₂)^K along a die-compaction curve).

Equations [J65]; the numbering (J1)-(J8) is ours, the forms are those restated in [R10] and [B05]:

(J1)  ν = ½ [π − arcsin(sin φ_w / sin δ_E) − φ_w]        requires φ_w < δ_E
(J2)  A = (θ + ν + π/2) / 2,   μ = π/4 − δ_E/2
(J3)  slip region (θ > α):
          (dσ/dx)_slip = 4 σ (π/2 − θ − ν) tan δ_E
                         / { (D/2) (1 + s − cos θ) [cot(A − μ) − cot(A + μ)] }
(J4)  nip (no-slip) region (θ < α):
          (dσ/dx)_nip  = K σ (2 cos θ − 1 − s) tan θ / { (D/2) (1 + s − cos θ) cos θ }
(J5)  nip angle α: the first θ > 0 (from the gap) where (dσ/dx)_slip = (dσ/dx)_nip.
      Both gradients are proportional to σ, so α depends on δ_E, φ_w, K and s only.
(J6)  nip-region pressure (mass conservation, no slip, σ ∝ ρ^K):
          σ(θ) = P_max [ s / ((1 + s − cos θ) cos θ) ]^K,        0 ≤ θ ≤ α
      and the relative density ρ(θ) = ρ_gap s / ((1 + s − cos θ) cos θ).
(J7)  slip-region pressure: integrate (J3) upstream from σ(α) given by (J6):
          ln σ(θ) = ln σ(α) − ∫_α^θ (D/2) cos t (1/σ)(dσ/dx)_slip(t) dt,    α ≤ θ ≤ θ_s
      with θ_s = π/2 − ν = ½ [arcsin(sin φ_w / sin δ_E) + φ_w], where the slip gradient vanishes
      (upper limit of the slip theory; the pressure there is the feed pressure the theory implies).
      The same angle is used as the feed angle θ₀ that starts the slip zone in, e.g., the
      roller-press chapter of the XXXI Int. Mineral Processing Congress 2024 Proceedings
      (SME, p. 1086, Eq. 4).
(J8)  roll separating force and torque per roll:
          F = W (D/2) ∫ σ cos θ dθ,     T = W (D/2)² ∫ σ sin θ dθ
      over the nip region (Johanson's force and torque factors F = P_max W D/2 · F_f, etc.) and,
      for comparison with the FEM, over the whole profile 0 ≤ θ ≤ θ_s.

Closure for a fixed-gap press fed at a known rate (mass balance, the process-speed extension of
[R10]): the mass flow between the rolls at the gap is ṁ = ρ_gap ρ_true S W U_R with the roll
surface speed U_R = π D N_R (no slip at the gap, [J65]); the screw delivers ṁ = c_s N_S
([R10]: a screw constant c_s in kg per revolution). Equating the two gives the ribbon (in-gap)
relative density ρ_gap = c_s N_S / (ρ_true S W π D N_R); the peak pressure is then the
die-compaction stress at ρ_gap, P_max = σ_ax(ρ_gap). [R10] run the same balance the other way
(roll force → P_max → ρ_gap → gap); for the fixed-gap Komarek press the gap is fixed and the
roll force follows.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

_GAUSS_ORDER = 64
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(_GAUSS_ORDER)


# ----------------------------------------------------------------------------------- input checks
def _finite(name: str, value) -> float:
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name} = {value}: must be a finite number")
    return v


def check_press(gap: float, diameter: float, width: float | None = None) -> None:
    """Refuse non-physical press dimensions (gap S > 0, diameter D > S, width W > 0), in m."""
    gap = _finite("gap", gap)
    diameter = _finite("diameter", diameter)
    if gap <= 0:
        raise ValueError(f"gap = {gap} m: must be > 0 (rolls touching leave no ribbon)")
    if diameter <= 0:
        raise ValueError(f"diameter = {diameter} m: must be > 0")
    if gap >= diameter:
        raise ValueError(f"gap = {gap} m: must be smaller than the roll diameter {diameter} m")
    if width is not None and _finite("width", width) <= 0:
        raise ValueError(f"width = {width} m: must be > 0")


def check_powder(delta_e: float, phi_w: float, compressibility: float | None = None) -> None:
    """Refuse powder parameters outside Johanson's theory: 0 < φ_w < δ_E < π/2, K > 0 (radians)."""
    delta_e = _finite("delta_E", delta_e)
    phi_w = _finite("phi_w", phi_w)
    if not 0 < delta_e < np.pi / 2:
        raise ValueError(f"delta_E = {np.degrees(delta_e):.6g} deg: must lie in (0, 90) deg")
    if not 0 < phi_w < np.pi / 2:
        raise ValueError(f"phi_w = {np.degrees(phi_w):.6g} deg: must lie in (0, 90) deg")
    if not phi_w < delta_e:
        raise ValueError(f"phi_w = {np.degrees(phi_w):.6g} deg >= delta_E = {np.degrees(delta_e):.6g} deg: "
                         "Johanson's theory needs the wall friction angle below the effective angle of "
                         "internal friction (arcsin(sin phi_w / sin delta_E) in Eq. J1)")
    if compressibility is not None:
        k = _finite("K", compressibility)
        if k <= 0:
            raise ValueError(f"K = {k}: the compressibility must be > 0")


def wall_friction_angle(friction_coefficient: float) -> float:
    """Wall friction angle φ_w = arctan(μ) [rad] from a Coulomb coefficient μ [-]."""
    mu = _finite("friction coefficient", friction_coefficient)
    if mu <= 0:
        raise ValueError(f"friction coefficient = {mu}: must be > 0 (the rolls could not draw powder in)")
    return float(np.arctan(mu))


# ------------------------------------------------------------------------------ Johanson gradients
def nu_angle(delta_e: float, phi_w: float) -> float:
    """Angle ν of Eq. (J1) [rad]: ν = ½ [π − arcsin(sin φ_w / sin δ_E) − φ_w]."""
    check_powder(delta_e, phi_w)
    return 0.5 * (np.pi - np.arcsin(np.sin(phi_w) / np.sin(delta_e)) - phi_w)


def slip_limit_angle(delta_e: float, phi_w: float) -> float:
    """θ_s = π/2 − ν [rad]: where the slip gradient (J3) vanishes; the slip theory holds below it."""
    return np.pi / 2 - nu_angle(delta_e, phi_w)


def slip_log_gradient(theta, delta_e: float, phi_w: float, gap: float, diameter: float) -> np.ndarray:
    """(1/σ) (dσ/dx) in the slip region, Eq. (J3) [1/m]; θ in rad (array)."""
    check_press(gap, diameter)
    theta = np.asarray(theta, dtype=float)
    nu = nu_angle(delta_e, phi_w)
    mu = np.pi / 4 - delta_e / 2
    a = (theta + nu + np.pi / 2) / 2
    s = gap / diameter
    cot_difference = 1.0 / np.tan(a - mu) - 1.0 / np.tan(a + mu)
    return (4.0 * (np.pi / 2 - theta - nu) * np.tan(delta_e)
            / (0.5 * diameter * (1.0 + s - np.cos(theta)) * cot_difference))


def nip_log_gradient(theta, compressibility: float, gap: float, diameter: float) -> np.ndarray:
    """(1/σ) (dσ/dx) in the nip region, Eq. (J4) [1/m]; θ in rad (array)."""
    check_press(gap, diameter)
    theta = np.asarray(theta, dtype=float)
    s = gap / diameter
    return (compressibility * (2.0 * np.cos(theta) - 1.0 - s) * np.tan(theta)
            / (0.5 * diameter * (1.0 + s - np.cos(theta)) * np.cos(theta)))


def nip_angle(delta_e: float, phi_w: float, compressibility: float, gap: float, diameter: float,
              scan_points: int = 4000) -> float:
    """Nip angle α [rad], Eq. (J5): first root from the gap of (J3) − (J4).

    The difference is positive at the gap (the nip gradient vanishes like tan θ) and the root is
    bracketed on a scan of ``scan_points`` angles up to min(θ_s, arccos((1+s)/2)), then refined
    with Brent's method to machine precision. Raises ValueError if the gradients never meet.
    """
    from scipy.optimize import brentq

    check_press(gap, diameter)
    check_powder(delta_e, phi_w, compressibility)
    s = gap / diameter
    upper = min(slip_limit_angle(delta_e, phi_w), np.arccos(0.5 * (1.0 + s)))
    theta = np.linspace(upper * 1e-6, upper * (1 - 1e-9), scan_points)

    def difference(t):
        return (slip_log_gradient(t, delta_e, phi_w, gap, diameter)
                - nip_log_gradient(t, compressibility, gap, diameter))

    g = difference(theta)
    change = np.flatnonzero(np.sign(g[:-1]) != np.sign(g[1:]))
    if change.size == 0:
        raise ValueError(f"no nip angle: the slip and nip pressure gradients do not meet below "
                         f"{np.degrees(upper):.4g} deg (delta_E = {np.degrees(delta_e):.4g} deg, "
                         f"phi_w = {np.degrees(phi_w):.4g} deg, K = {compressibility}, S/D = {s:.4g})")
    i = change[0]
    return float(brentq(lambda t: float(difference(t)), theta[i], theta[i + 1],
                        xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200))


# ---------------------------------------------------------------------------- pressure and density
def nip_density_ratio(theta, gap: float, diameter: float) -> np.ndarray:
    """ρ(θ) / ρ_gap = s / ((1 + s − cos θ) cos θ) in the nip region, Eq. (J6) [-]."""
    check_press(gap, diameter)
    theta = np.asarray(theta, dtype=float)
    s = gap / diameter
    return s / ((1.0 + s - np.cos(theta)) * np.cos(theta))


def nip_pressure_ratio(theta, compressibility: float, gap: float, diameter: float) -> np.ndarray:
    """σ(θ) / P_max in the nip region, Eq. (J6) [-]."""
    return nip_density_ratio(theta, gap, diameter) ** compressibility


def _gauss_legendre(func: Callable[[np.ndarray], np.ndarray], lower, upper) -> np.ndarray:
    """∫_lower^upper func dt for arrays of bounds, fixed 64-point Gauss-Legendre (smooth integrands)."""
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    half = 0.5 * (upper - lower)
    mid = 0.5 * (upper + lower)
    t = mid[..., None] + half[..., None] * _GL_NODES
    return half * np.sum(func(t) * _GL_WEIGHTS, axis=-1)


def slip_pressure_ratio(theta, alpha: float, delta_e: float, phi_w: float, gap: float,
                        diameter: float) -> np.ndarray:
    """σ(θ) / σ(α) in the slip region α ≤ θ ≤ θ_s, Eq. (J7) [-].

    The ODE (J3) is linear in σ, so ln σ is a quadrature of the log-gradient over dx = (D/2) cos t dt
    (64-point Gauss-Legendre per angle, exact to round-off for this smooth integrand).
    """
    theta = np.asarray(theta, dtype=float)
    limit = slip_limit_angle(delta_e, phi_w)
    if np.any(theta < alpha - 1e-12) or np.any(theta > limit + 1e-12):
        raise ValueError(f"slip-region angles must lie in [alpha, theta_s] = [{np.degrees(alpha):.4g}, "
                         f"{np.degrees(limit):.4g}] deg")

    def integrand(t):
        return 0.5 * diameter * np.cos(t) * slip_log_gradient(t, delta_e, phi_w, gap, diameter)

    return np.exp(-_gauss_legendre(integrand, np.full_like(theta, alpha), theta))


def pressure_profile(theta, peak_pressure: float, delta_e: float, phi_w: float, compressibility: float,
                     gap: float, diameter: float, alpha: float | None = None) -> np.ndarray:
    """Roll pressure σ(θ) [Pa] for 0 ≤ θ ≤ θ_s: (J6) below the nip angle, (J7) above it."""
    peak_pressure = _finite("peak_pressure", peak_pressure)
    if peak_pressure <= 0:
        raise ValueError(f"peak_pressure = {peak_pressure} Pa: must be > 0")
    if alpha is None:
        alpha = nip_angle(delta_e, phi_w, compressibility, gap, diameter)
    theta = np.asarray(theta, dtype=float)
    if np.any(theta < 0):
        raise ValueError("profile angles must be >= 0 rad (theta = 0 is the narrowest gap)")
    sigma = np.empty_like(theta)
    nip = theta <= alpha
    sigma[nip] = peak_pressure * nip_pressure_ratio(theta[nip], compressibility, gap, diameter)
    sigma_alpha = peak_pressure * nip_pressure_ratio(alpha, compressibility, gap, diameter)
    sigma[~nip] = sigma_alpha * slip_pressure_ratio(theta[~nip], alpha, delta_e, phi_w, gap, diameter)
    return sigma


def peak_pressure_from_feed(feed_pressure: float, feed_angle: float, delta_e: float, phi_w: float,
                            compressibility: float, gap: float, diameter: float) -> float:
    """Classic Johanson closure: P_max [Pa] from a feed pressure σ₀ [Pa] at the feed angle θ₀ [rad]."""
    alpha = nip_angle(delta_e, phi_w, compressibility, gap, diameter)
    if not alpha <= feed_angle <= slip_limit_angle(delta_e, phi_w):
        raise ValueError(f"feed_angle = {np.degrees(feed_angle):.4g} deg: must lie between the nip angle "
                         f"{np.degrees(alpha):.4g} deg and theta_s = "
                         f"{np.degrees(slip_limit_angle(delta_e, phi_w)):.4g} deg")
    ratio = (slip_pressure_ratio(np.array([feed_angle]), alpha, delta_e, phi_w, gap, diameter)[0]
             * nip_pressure_ratio(alpha, compressibility, gap, diameter))
    return float(feed_pressure / ratio)


def force_and_torque(peak_pressure: float, delta_e: float, phi_w: float, compressibility: float,
                     gap: float, diameter: float, width: float) -> dict:
    """Roll separating force [N] and torque [N m] per roll, Eq. (J8).

    ``*_nip`` integrate over the nip region only (Johanson's force/torque factors); ``*_total`` over
    the whole profile 0 ≤ θ ≤ θ_s. Each region is integrated separately (the profile has a kink
    at α). Also returns the dimensionless factors F_f = F/(P_max W D/2), T_f = T/(P_max W D²/4).
    """
    check_press(gap, diameter, width)
    alpha = nip_angle(delta_e, phi_w, compressibility, gap, diameter)
    limit = slip_limit_angle(delta_e, phi_w)

    def nip_part(weight):
        return float(_gauss_legendre(lambda t: nip_pressure_ratio(t, compressibility, gap, diameter) * weight(t),
                                     0.0, alpha))

    def slip_part(weight):
        sa = nip_pressure_ratio(alpha, compressibility, gap, diameter)
        return float(_gauss_legendre(
            lambda t: sa * slip_pressure_ratio(t.ravel(), alpha, delta_e, phi_w, gap, diameter).reshape(t.shape)
            * weight(t), alpha, limit))

    force_factor_nip = nip_part(np.cos)
    torque_factor_nip = nip_part(np.sin)
    force_factor = force_factor_nip + slip_part(np.cos)
    torque_factor = torque_factor_nip + slip_part(np.sin)
    f_scale = peak_pressure * width * diameter / 2
    t_scale = peak_pressure * width * diameter ** 2 / 4
    return {
        "force_factor_nip": force_factor_nip, "torque_factor_nip": torque_factor_nip,
        "force_factor_total": force_factor, "torque_factor_total": torque_factor,
        "force_nip": f_scale * force_factor_nip, "torque_nip": t_scale * torque_factor_nip,
        "force_total": f_scale * force_factor, "torque_total": t_scale * torque_factor,
    }


# ------------------------------------------------------------------------ mass balance (process speeds)
def roll_surface_speed(roll_rpm, diameter: float) -> np.ndarray:
    """U_R = π D N_R [m/s] with N_R in rev/min."""
    return np.pi * diameter * np.asarray(roll_rpm, float) / 60.0


def gap_relative_density(mass_rate, true_density: float, gap: float, width: float, roll_rpm,
                         diameter: float) -> np.ndarray:
    """In-gap ribbon relative density ρ_gap = ṁ / (ρ_true S W U_R) [-] ([R10] mass balance).

    ``mass_rate`` [kg/s] is the feed through the rolls; W is the width the feed spreads over
    (the roll width, or 1 m for a per-unit-width rate in plane strain).
    """
    check_press(gap, diameter, width)
    return np.asarray(mass_rate, float) / (true_density * gap * width * roll_surface_speed(roll_rpm, diameter))


def screw_constant(mass_rate: float, screw_rpm: float) -> float:
    """Screw constant c_s = ṁ / N_S [kg per revolution] ([R10]: ṁ_screw = c_s N_S)."""
    if screw_rpm <= 0:
        raise ValueError(f"screw_rpm = {screw_rpm}: must be > 0")
    return float(mass_rate) / (float(screw_rpm) / 60.0)


# ---------------------------------------------------------------------- compressibility from a curve
def compressibility_fit(relative_density, axial_stress) -> float:
    """K = least-squares slope of ln σ_ax versus ln ρ [-] over the given samples (Eq. J6 law)."""
    rho = np.asarray(relative_density, float)
    sig = np.asarray(axial_stress, float)
    if rho.shape != sig.shape or rho.size < 2:
        raise ValueError(f"compressibility fit needs >= 2 (density, stress) pairs of equal length, "
                         f"got {rho.shape} and {sig.shape}")
    if not (np.all(np.isfinite(rho)) and np.all(np.isfinite(sig))):
        raise ValueError("compressibility fit: density or stress contains NaN/inf")
    if np.any(rho <= 0) or np.any(sig <= 0):
        raise ValueError("compressibility fit: densities and stresses must be > 0 (compression positive)")
    x, y = np.log(rho), np.log(sig)
    if np.ptp(x) <= 0:
        raise ValueError("compressibility fit: the density window has zero width")
    slope = np.polyfit(x, y, 1)[0]
    return float(slope)


def consistent_compressibility(stress_of_density: Callable[[np.ndarray], np.ndarray], rho_gap: float,
                               rho_floor: float, delta_e: float, phi_w: float, gap: float, diameter: float,
                               window: str = "nip", samples: int = 200, tol: float = 1e-10,
                               max_iterations: int = 100, rho_ceiling: float = 1.0) -> dict:
    """K from a die-compaction curve σ_ax(ρ) consistent with the nip region it describes.

    ``window = "nip"``: fit ln σ_ax vs ln ρ over [ρ_α, ρ_gap], where ρ_α = ρ_gap · (J6 density ratio
    at α) is the density at the nip angle, floored at ``rho_floor`` (the feed density). α depends
    on K, so K and α are iterated to a fixed point (|ΔK| < tol). ``window = "gap"``: the local
    slope d ln σ_ax / d ln ρ at ρ_gap (difference over ±0.5 % in ρ, cut to
    [rho_floor, rho_ceiling], the range the curve is defined on), no iteration.
    Returns K, α, the window and the iteration count.
    """
    if not 0 < rho_floor < rho_gap <= rho_ceiling:
        raise ValueError(f"need 0 < rho_floor = {rho_floor} < rho_gap = {rho_gap} <= rho_ceiling = {rho_ceiling}")
    rho_local = np.array([max(0.995 * rho_gap, rho_floor), min(1.005 * rho_gap, rho_ceiling)])
    if window == "gap":
        rho = rho_local
        k = compressibility_fit(rho, stress_of_density(rho))
        return {"K": k, "alpha": nip_angle(delta_e, phi_w, k, gap, diameter), "rho_low": float(rho[0]),
                "rho_high": float(rho[1]), "iterations": 0}
    if window != "nip":
        raise ValueError(f"window = {window!r}: must be 'nip' or 'gap'")
    k = compressibility_fit(rho_local, stress_of_density(rho_local))
    for iteration in range(1, max_iterations + 1):
        alpha = nip_angle(delta_e, phi_w, k, gap, diameter)
        rho_low = max(float(rho_gap * nip_density_ratio(alpha, gap, diameter)), rho_floor)
        rho = np.exp(np.linspace(np.log(rho_low), np.log(rho_gap), samples))
        k_new = compressibility_fit(rho, stress_of_density(rho))
        if abs(k_new - k) < tol * max(1.0, abs(k)):
            alpha = nip_angle(delta_e, phi_w, k_new, gap, diameter)
            return {"K": k_new, "alpha": alpha, "rho_low": rho_low, "rho_high": float(rho_gap),
                    "iterations": iteration}
        k = k_new
    raise ValueError(f"compressibility K did not reach a fixed point in {max_iterations} iterations "
                     f"(last K = {k:.6g}); try johanson.compressibility.window = gap")
