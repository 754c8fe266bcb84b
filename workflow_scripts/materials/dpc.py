"""Density-dependent Drucker-Prager Cap (DPC) material, Abaqus form (Mazor et al. 2018, Eqs. 1-5).

Conventions (docs/method.md §6):

* Stress tensors are continuum-mechanics tensors (tension positive, Pa); the invariants are
  ``p = -tr(sigma)/3`` (compression positive, Eq. 2) and ``q`` = von Mises stress (Eq. 3).
* Strain increments are tension positive; the plastic volumetric *compaction* ``dv`` is positive
  when the powder densifies, so the relative density updates as ``rho_new = rho * exp(dv)``.
* Every material parameter is a function of one relative density ``rho`` (solid fraction).
  DECISION (the method is silent): in an elastoplastic update the yield surface hardens with the
  *plastic* relative density ``rho_p = rho_0 exp(eps_v^p)`` (the Abaqus ``*CAP HARDENING`` law is a
  function of the volumetric plastic strain), and elasticity is secant, ``sigma = C(rho_p) : eps_e``
  (see the note above :func:`return_map_pq` for why not hypoelastic). The total (in-die) density is
  ``rho = rho_p exp(-tr eps_e)`` (mass conservation). In a rigid-plastic (flow) formulation there is
  no elastic strain and ``rho_p = rho``.

Surfaces, with ``q_s = d + p_a tan(beta)`` (shear-line stress at ``p = p_a``) and
``c = 1 + alpha - alpha / cos(beta)``:

* shear line (Eq. 1)       ``F_s = q - p tan(beta) - d``
* cap (Eq. 4)              ``F_c = sqrt((p - p_a)^2 + (R q / c)^2) - R q_s``
* transition (Eq. 5)       ``F_t = sqrt((p - p_a)^2 + (q - (1 - alpha/cos beta) q_s)^2) - alpha q_s``
* cap position             ``p_b = p_a + R q_s``  ->  ``p_a = (p_b - R d) / (1 + R tan beta)``

The cap acts for ``p >= p_a``; the transition arc (tangent to the shear line at
``p_t = p_a - alpha q_s sin(beta)`` and to the cap at ``p_a``) for ``p_t <= p < p_a``; the shear line
below ``p_t``. Flow is associated on the cap; on the shear line and transition the Abaqus elliptical
potential ``G_s = sqrt(((p_a - p) tan beta)^2 + (q / c)^2)`` is used (non-dilatant at ``p_a``).
"""
from __future__ import annotations

import argparse
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd
import yaml

from workflow_scripts.common.config import REPO_ROOT

# ---------------------------------------------------------------------------------------------
# Material description
FORMS = ("poly", "exp_poly")          # value = sum c_k rho^k   |   value = exp(sum c_k rho^k)
MAX_DEGREE = 3                        # FreeFEM side evaluates up to cubic polynomials
FUNCTION_KEYS = {                     # material-file key -> (FreeFEM name stem, unit)
    "cohesion": ("Cohesion", "Pa"),
    "friction_angle": ("Beta", "rad"),
    "cap_eccentricity": ("CapR", "-"),
    "hydrostatic_yield": ("Pb", "Pa"),
    "youngs_modulus": ("Young", "Pa"),
    "poisson_ratio": ("Poisson", "-"),
}
# Refusal limits for degenerate surfaces (checked over the whole valid density range at load).
ALPHA_RANGE = (1.0e-3, 0.2)           # Mazor: 0.01 < alpha < 0.05 typical; alpha -> 0 makes a corner at p_a
BETA_MAX = math.radians(85.0)         # beta -> 90 deg: tan(beta) -> inf and c = 1 + a - a/cos(beta) -> < 0
CAP_R_MIN = 1.0e-3                    # R -> 0 degenerates the cap into a vertical line
OUT_OF_RANGE = ("clamp", "refuse")


_WARNED_OUT_OF_RANGE: set = set()


class MaterialError(ValueError):
    """Material data violate a constraint (the message names parameter, value and rule)."""


@dataclass(frozen=True)
class DensityFunction:
    """A material parameter as a function of relative density rho.

    ``form='poly'``: value = sum_k c_k rho^k; ``form='exp_poly'``: value = exp(sum_k c_k rho^k).
    Densities outside [rho_min, rho_max] are clamped with a warning, or refused
    (``out_of_range='refuse'``). Units are those of the material file (SI).
    """
    name: str
    form: str
    coefficients: tuple
    rho_min: float
    rho_max: float
    out_of_range: str = "clamp"

    def __post_init__(self):
        if self.form not in FORMS:
            raise MaterialError(f"{self.name}.form = {self.form!r}: must be one of {FORMS}")
        if not 1 <= len(self.coefficients) <= MAX_DEGREE + 1:
            raise MaterialError(f"{self.name}.coefficients has {len(self.coefficients)} entries: "
                                f"need 1..{MAX_DEGREE + 1} (polynomial degree <= {MAX_DEGREE})")
        if not all(math.isfinite(float(c)) for c in self.coefficients):
            raise MaterialError(f"{self.name}.coefficients = {self.coefficients}: must be finite")

    def __call__(self, rho):
        rho = np.asarray(rho, dtype=float)
        if np.any(np.isnan(rho)):
            raise MaterialError(f"{self.name}: relative density is NaN")
        outside = (rho < self.rho_min) | (rho > self.rho_max)
        if np.any(outside):
            bad = rho[outside].ravel()
            msg = (f"{self.name}: relative density {bad[0]:.4g} (and {bad.size - 1} more) outside the "
                   f"valid range [{self.rho_min}, {self.rho_max}] of the material data")
            if self.out_of_range == "refuse":
                raise MaterialError(msg)
            if self.name not in _WARNED_OUT_OF_RANGE:      # once per function and process
                _WARNED_OUT_OF_RANGE.add(self.name)
                warnings.warn(msg + "; clamped to the range (warned once)", RuntimeWarning, stacklevel=2)
            rho = np.clip(rho, self.rho_min, self.rho_max)
        value = np.polynomial.polynomial.polyval(rho, np.asarray(self.coefficients, dtype=float))
        return np.exp(value) if self.form == "exp_poly" else value


@dataclass(frozen=True)
class Material:
    """Density-dependent DPC material (callables of relative density, SI units).

    ``cohesion`` d [Pa], ``friction_angle`` beta [rad], ``cap_eccentricity`` R [-],
    ``hydrostatic_yield`` p_b [Pa], ``youngs_modulus`` [Pa], ``poisson_ratio`` [-];
    ``alpha`` transition parameter [-], ``true_density`` [kg/m^3].
    """
    name: str
    cohesion: DensityFunction
    friction_angle: DensityFunction
    cap_eccentricity: DensityFunction
    hydrostatic_yield: DensityFunction
    youngs_modulus: DensityFunction
    poisson_ratio: DensityFunction
    alpha: float
    true_density: float
    rho_min: float
    rho_max: float
    source: str = ""
    metadata: dict = field(default_factory=dict, compare=False, hash=False)

    def with_functions(self, **changes) -> "Material":
        """Copy with some fields replaced (validated again)."""
        from dataclasses import replace
        mat = replace(self, **changes)
        validate_material(mat)
        return mat


def _density_function(name: str, spec: dict, rho_min: float, rho_max: float, policy: str) -> DensityFunction:
    if not isinstance(spec, dict):
        raise MaterialError(f"material function '{name}' must be a mapping with 'form' and 'coefficients'")
    for key in ("form", "coefficients"):
        if key not in spec:
            raise MaterialError(f"material function '{name}' lacks '{key}'")
    coefficients = spec["coefficients"]
    if not isinstance(coefficients, (list, tuple)) or not all(
            isinstance(c, (int, float)) and not isinstance(c, bool) for c in coefficients):
        raise MaterialError(f"{name}.coefficients = {coefficients!r}: must be a list of numbers")
    return DensityFunction(name=name, form=spec["form"], coefficients=tuple(float(c) for c in coefficients),
                           rho_min=rho_min, rho_max=rho_max, out_of_range=policy)


def material_from_dict(data: dict, name: str = "material") -> Material:
    """Build and validate a :class:`Material` from the parsed material file."""
    try:
        rho_min, rho_max = (float(v) for v in data["relative_density_range"])
    except (KeyError, TypeError, ValueError) as exc:
        raise MaterialError(f"{name}: 'relative_density_range' must be [rho_min, rho_max] ({exc})") from None
    if not 0.0 < rho_min < rho_max <= 1.0:
        raise MaterialError(f"{name}: relative_density_range = [{rho_min}, {rho_max}]: need 0 < rho_min < rho_max <= 1")
    policy = data.get("out_of_range", "clamp")
    if policy not in OUT_OF_RANGE:
        raise MaterialError(f"{name}: out_of_range = {policy!r}: must be one of {OUT_OF_RANGE}")
    funcs = data.get("functions", {})
    if not isinstance(funcs, dict):
        raise MaterialError(f"{name}: 'functions' must be a mapping of {list(FUNCTION_KEYS)}")
    missing = [k for k in FUNCTION_KEYS if k not in funcs]
    if missing:
        raise MaterialError(f"{name}: functions {missing} missing (need {list(FUNCTION_KEYS)})")
    for key in ("alpha", "true_density"):
        if key not in data:
            raise MaterialError(f"{name}: '{key}' missing")
        if not isinstance(data[key], (int, float)) or isinstance(data[key], bool):
            raise MaterialError(f"{name}: {key} = {data[key]!r}: must be a number")
    mat = Material(
        name=str(data.get("name", name)),
        **{k: _density_function(k, funcs[k], rho_min, rho_max, policy) for k in FUNCTION_KEYS},
        alpha=float(data["alpha"]), true_density=float(data["true_density"]),
        rho_min=rho_min, rho_max=rho_max, source=str(data.get("source", "")),
        metadata={k: v for k, v in data.items() if k not in ("functions",)},
    )
    validate_material(mat)
    return mat


def load_material(path: str | Path) -> Material:
    """Read a material file (config/materials/<name>.yaml; relative paths from the repo root)."""
    path = Path(path)
    if not path.is_absolute() and not path.exists():
        path = REPO_ROOT / path
    if not path.exists():
        raise FileNotFoundError(f"material file {path} not found (config key fem.material)")
    with open(path) as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict):
        raise MaterialError(f"{path}: top level must be a mapping")
    return material_from_dict(data, name=path.stem)


def validate_material(mat: Material, n_samples: int = 201) -> None:
    """Refuse degenerate material data over the whole valid density range.

    Rules: ``ALPHA_RANGE[0] <= alpha <= ALPHA_RANGE[1]``; ``true_density > 0``;
    over ``[rho_min, rho_max]``: ``d >= 0``, ``0 <= beta <= 85 deg``, ``R >= 1e-3``, ``p_b > 0``,
    ``p_a > 0`` (i.e. ``p_b > R d``), p_b non-decreasing in rho, ``E > 0``, ``-1 < nu < 0.5``, all finite.
    """
    if not ALPHA_RANGE[0] <= mat.alpha <= ALPHA_RANGE[1]:
        raise MaterialError(f"alpha = {mat.alpha}: must lie in [{ALPHA_RANGE[0]}, {ALPHA_RANGE[1]}] "
                            "(alpha -> 0 leaves a corner between shear line and cap; Mazor uses 0.01)")
    if not mat.true_density > 0:
        raise MaterialError(f"true_density = {mat.true_density}: must be > 0 kg/m^3")
    rho = np.linspace(mat.rho_min, mat.rho_max, n_samples)
    values = {k: getattr(mat, k)(rho) for k in FUNCTION_KEYS}
    for k, v in values.items():
        if not np.all(np.isfinite(v)):
            raise MaterialError(f"{k}: not finite at rho = {rho[~np.isfinite(v)][0]:.4g}")

    def refuse(key, mask, rule):
        i = int(np.argmax(mask))
        raise MaterialError(f"{key} = {values[key][i]:.6g} at rho = {rho[i]:.4g}: {rule}")

    checks = [
        ("cohesion", values["cohesion"] < 0, "cohesion must be >= 0 Pa"),
        ("friction_angle", (values["friction_angle"] < 0) | (values["friction_angle"] > BETA_MAX),
         f"friction angle must lie in [0, {math.degrees(BETA_MAX):.0f} deg] (beta -> 90 deg makes tan(beta) "
         "infinite and 1 + alpha - alpha/cos(beta) negative)"),
        ("cap_eccentricity", values["cap_eccentricity"] < CAP_R_MIN,
         f"cap eccentricity must be >= {CAP_R_MIN} (R -> 0 degenerates the cap)"),
        ("hydrostatic_yield", values["hydrostatic_yield"] <= 0, "hydrostatic yield stress must be > 0 Pa"),
        ("youngs_modulus", values["youngs_modulus"] <= 0, "Young's modulus must be > 0 Pa"),
        ("poisson_ratio", (values["poisson_ratio"] <= -1) | (values["poisson_ratio"] >= 0.5),
         "Poisson's ratio must lie in (-1, 0.5)"),
    ]
    for key, mask, rule in checks:
        if np.any(mask):
            refuse(key, mask, rule)
    pb = values["hydrostatic_yield"]
    if np.any(np.diff(pb) < 0):
        refuse("hydrostatic_yield", np.r_[np.diff(pb) < 0, False], "p_b(rho) must not decrease with density (cap softening on compaction)")
    if np.any(pb <= values["cap_eccentricity"] * values["cohesion"]):
        refuse("hydrostatic_yield", pb <= values["cap_eccentricity"] * values["cohesion"],
               "need p_b > R d so that the cap origin p_a = (p_b - R d)/(1 + R tan beta) is positive")


# ---------------------------------------------------------------------------------------------
# Invariants and surfaces (pure, vectorised)
def stress_invariants(stress):
    """p = -tr(sigma)/3 [Pa] (Eq. 2) and von Mises q [Pa] (Eq. 3) of stress tensors (..., 3, 3)."""
    stress = np.asarray(stress, dtype=float)
    p = -np.trace(stress, axis1=-2, axis2=-1) / 3.0
    dev = stress + p[..., None, None] * np.eye(3)
    q = np.sqrt(1.5 * np.sum(dev * dev, axis=(-2, -1)))
    return p, q


def _params(mat: Material, rho):
    d = mat.cohesion(rho)
    beta = mat.friction_angle(rho)
    R = mat.cap_eccentricity(rho)
    pb = mat.hydrostatic_yield(rho)
    tb = np.tan(beta)
    pa = (pb - R * d) / (1.0 + R * tb)
    qs = d + pa * tb
    c = 1.0 + mat.alpha - mat.alpha / np.cos(beta)
    return d, beta, tb, R, pb, pa, qs, c


def cap_origin(mat: Material, rho):
    """p_a [Pa] from p_b = p_a + R (d + p_a tan beta) (Abaqus cap hardening; docs/method.md §6)."""
    return _params(mat, rho)[5]


def shear_yield(mat: Material, p, q, rho):
    """F_s = q - p tan(beta) - d [Pa] (Eq. 1)."""
    d, beta, tb, *_ = _params(mat, rho)
    return np.asarray(q) - np.asarray(p) * tb - d


def cap_yield(mat: Material, p, q, rho):
    """F_c = sqrt((p - p_a)^2 + (R q / (1 + alpha - alpha/cos beta))^2) - R (d + p_a tan beta) [Pa] (Eq. 4)."""
    d, beta, tb, R, pb, pa, qs, c = _params(mat, rho)
    return np.hypot(np.asarray(p) - pa, R * np.asarray(q) / c) - R * qs


def transition_yield(mat: Material, p, q, rho):
    """F_t = sqrt((p - p_a)^2 + [q - (1 - alpha/cos beta) q_s]^2) - alpha q_s [Pa] (Eq. 5)."""
    d, beta, tb, R, pb, pa, qs, c = _params(mat, rho)
    return np.hypot(np.asarray(p) - pa, np.asarray(q) - (1.0 - mat.alpha / np.cos(beta)) * qs) - mat.alpha * qs


REGION_SHEAR, REGION_TRANSITION, REGION_CAP = 1, 2, 3


def yield_region(mat: Material, p, rho):
    """Active surface for a stress at pressure p: 1 shear line, 2 transition, 3 cap."""
    d, beta, tb, R, pb, pa, qs, c = _params(mat, rho)
    p = np.asarray(p, dtype=float)
    p_t = pa - mat.alpha * qs * np.sin(beta)
    return np.where(p >= pa, REGION_CAP, np.where(p >= p_t, REGION_TRANSITION, REGION_SHEAR))


def yield_function(mat: Material, p, q, rho):
    """Composite yield function of the active surface, scaled to a stress distance [Pa].

    shear: F_s cos(beta); transition: F_t (above the arc centre); cap: F_c c / R. The three
    agree (with their gradients) where the surfaces meet, so the composite is C1 near the
    surface and its zero set is the DPC surface; sign: > 0 outside (inadmissible), < 0 inside.
    """
    d, beta, tb, R, pb, pa, qs, c = _params(mat, rho)
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    f_s = (q - p * tb - d) * np.cos(beta)
    # transition: F_t above the arc centre; below it (deep inside, where F_t would measure the
    # distance to the far side of the circle) the vertical distance to the arc, negative inside
    q_c = (1.0 - mat.alpha / np.cos(beta)) * qs
    r_t = mat.alpha * qs
    q_arc = q_c + np.sqrt(np.maximum(r_t ** 2 - (p - pa) ** 2, 0.0))
    f_t = np.where(q >= q_c, np.hypot(p - pa, q - q_c) - r_t, q - q_arc)
    f_c = np.hypot((p - pa) * c / R, q) - c * qs
    region = yield_region(mat, p, rho)
    return np.where(region == REGION_CAP, f_c, np.where(region == REGION_TRANSITION, f_t, f_s))


def dilatancy_factor(rho, density_floor: float = 0.0, floor_fade: float = 0.0):
    """Factor [-] on the shear side's dilatancy: 1 without a floor (density_floor <= 0), else the
    smoothstep s^2 (3 - 2 s), s = (rho - density_floor) / floor_fade clipped to [0, 1]: none at
    the floor, full from floor + fade on.

    DECISION (the method is silent; the Abaqus potential dilates on the whole shear side, so the
    loose feed, sheared next to the rolls, thins out far below its poured density, which a loose
    packing does not do: by critical-state soil mechanics it holds its volume or contracts): with a
    floor, the shear side's dilatancy fades out towards it, so shear never loosens the powder below
    the floor; only tension beyond the apex parts it. Smooth (C1 in rho) so the return and the
    Newton iteration over the FE problem stay smooth; a hard floor (held state plus a switch) made
    that iteration cycle.
    """
    if density_floor <= 0.0:
        return 1.0
    s = np.clip((np.asarray(rho, dtype=float) - density_floor) / floor_fade, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def flow_direction(mat: Material, p, q, rho, floor=(0.0, 0.0)):
    """Unit plastic flow direction (n_v, n_q) in the (p, q) plane [-].

    n_v: volumetric compaction rate (> 0 densifies), n_q: equivalent shear strain rate. Cap:
    associated, grad F_c ∝ (p - p_a, (R/c)^2 q). Shear line and transition: Abaqus elliptical
    potential G_s = sqrt(((p_a - p) tan beta)^2 + (q/c)^2), grad ∝ (-(p_a - p) tan^2 beta, q / c^2):
    dilatant below p_a, purely deviatoric at p_a, continuous with the cap there. ``floor``
    (density_floor, floor_fade) scales the shear side's n_v by :func:`dilatancy_factor` at rho
    before normalising.
    """
    d, beta, tb, R, pb, pa, qs, c = _params(mat, rho)
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    cap = p >= pa
    n_v = np.where(cap, p - pa, -(pa - p) * tb * tb * dilatancy_factor(rho, *floor))
    n_q = np.where(cap, (R / c) ** 2 * q, q / c ** 2)
    norm = np.hypot(n_v, n_q)
    # At the hydrostatic points (q = 0, p = p_a) the direction is hydrostatic compaction.
    safe = norm > 0
    n_v = np.where(safe, n_v / np.where(safe, norm, 1.0), 1.0)
    n_q = np.where(safe, n_q / np.where(safe, norm, 1.0), 0.0)
    return n_v, n_q


def elastic_moduli(mat: Material, rho):
    """Bulk and shear moduli K, G [Pa] from E(rho), nu(rho)."""
    E = mat.youngs_modulus(rho)
    nu = mat.poisson_ratio(rho)
    return E / (3.0 * (1.0 - 2.0 * nu)), E / (2.0 * (1.0 + nu))


# ---------------------------------------------------------------------------------------------
# Stress-point return (incremental elastoplastic update, backward Euler)
#
# DECISION (the method is silent): elasticity is *secant* in the elastic strain, sigma = C(rho_p) : eps_e,
# with K(rho_p), G(rho_p) at the current plastic density, evaluated implicitly in the return. A
# hypoelastic rate form with density-dependent moduli locks in the large compliant strain of the
# loose powder (MCC: E(0.3) = 46 MPa) as unrecoverable "elastic" strain: on the closed-die path it
# put 19 % of the volumetric strain into eps_e at rho = 0.8, where unloading recovers only ~2 %.
# With the secant form the elastic strain is sigma / C(rho_p), the unloading recovery.
RETURN_TOL = 1.0e-9          # relative: |F| <= RETURN_TOL * p_b, flow residual <= RETURN_TOL
RETURN_MAX_ITER = 60


class ReturnMappingError(RuntimeError):
    """The stress return did not converge (state and residuals in the message)."""


def _return_state(mat, x, ev_tr, eq_tr, rho_n):
    dv, ds = x
    rho = rho_n * math.exp(dv)
    K, G = (float(v) for v in elastic_moduli(mat, rho))
    return K * (ev_tr - dv), 3.0 * G * (eq_tr - ds), rho


def _return_residual(mat, x, ev_tr, eq_tr, rho_n, scale, floor=(0.0, 0.0)):
    p, q, rho = _return_state(mat, x, ev_tr, eq_tr, rho_n)
    f = float(yield_function(mat, p, q, rho))
    n_v, n_q = flow_direction(mat, p, q, rho, floor)
    # the plastic strain increment (dv, ds) must be parallel to the flow direction
    return np.array([f / scale, float(x[0] * n_q - x[1] * n_v)])


APEX_ITER = 50
APEX_PINNED = 3                 # Newton iterations with q pinned at 0 before the return takes the apex


def _apex_return(mat, ev_tr, eq_tr, rho_n):
    """The return to the shear line's apex (q = 0, p = -d / tan(beta), where the powder parts).

    A trial stress far on the tension side has no return onto the shear line with a non-negative
    q: every plastic increment (dilation dv < 0, shear ds = eq_tr) in the cone between the shear
    potential's normal and the q = 0 bound is admissible, and the state is the apex. Its density
    follows the dilation, so dv solves p_apex(rho) = K(rho) (ev_tr - dv) with rho = rho_n exp(dv)
    (fixed point, starting from the apex at rho_n). DECISION (the method is silent on tension;
    loose powder carries none): taken for a trial pressure below the apex whose Newton return has
    q pinned at zero for APEX_PINNED consecutive iterations or ends unconverged with q pinned.
    Returns (p, q, rho, dv, ds), or None if the fixed point does not settle.
    """
    def apex_dv(rho):
        K, _G = (float(v) for v in elastic_moduli(mat, rho))
        p_apex = -float(mat.cohesion(rho)) / math.tan(float(mat.friction_angle(rho)))
        return ev_tr - p_apex / K, p_apex

    dv, p = apex_dv(rho_n)
    for _ in range(APEX_ITER):
        dv_new, p = apex_dv(rho_n * math.exp(dv))
        if abs(dv_new - dv) <= 1e-14 * max(1.0, abs(dv)):
            return p, 0.0, rho_n * math.exp(dv_new), dv_new, max(eq_tr, 0.0)
        dv = dv_new
    return None


def _return_newton(mat: Material, ev_tr: float, eq_tr: float, rho_n: float, x, floor=(0.0, 0.0)):
    """Newton iteration of the return (:func:`return_map_pq`) from the guess x = (dv, ds): a
    finite-difference Jacobian, backtracking, the bounds q >= 0 and p >= the apex.
    Returns (converged, x, residual, pinned_apex): pinned_apex when it stopped with q pinned at 0
    on a trial below the apex (the apex return takes over)."""
    p_tr, q_tr, _ = _return_state(mat, (0.0, 0.0), ev_tr, eq_tr, rho_n)
    K, G = (float(v) for v in elastic_moduli(mat, rho_n))
    scale = float(mat.hydrostatic_yield(rho_n))
    # bounds: q >= 0 (ds <= eq_tr) and p >= the shear-line apex -d / tan(beta) (dv <= dv_max)
    ds_max = max(eq_tr, 0.0)
    dv_max = ev_tr + float(mat.cohesion(rho_n)) / (math.tan(float(mat.friction_angle(rho_n))) * K)
    n_v, n_q = (float(v) for v in flow_direction(mat, p_tr, q_tr, rho_n, floor))
    stiff = K * n_v * n_v + 3.0 * G * n_q * n_q
    x = np.array(x, dtype=float)
    r = _return_residual(mat, x, ev_tr, eq_tr, rho_n, scale, floor)
    h_min = 1e-7 * scale / max(K, G)
    pinned = 0                      # consecutive iterations with q pinned at 0
    tensile = dv_max < 0.0          # the trial pressure is below the apex -d / tan(beta)
    for _it in range(RETURN_MAX_ITER):
        if abs(r[0]) <= RETURN_TOL and abs(r[1]) <= RETURN_TOL:
            break
        pinned = pinned + 1 if x[1] >= ds_max * (1.0 - 1e-12) else 0
        if pinned >= APEX_PINNED and tensile:   # no return with q > 0 in sight: the apex
            break
        J = np.empty((2, 2))
        for j in range(2):
            h = max(1e-7 * abs(x[j]), h_min, 1e-14)
            xp = x.copy(); xp[j] += h
            J[:, j] = (_return_residual(mat, xp, ev_tr, eq_tr, rho_n, scale, floor) - r) / h
        try:
            dx = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            dx = -r[0] * np.array([n_v, n_q]) * scale / stiff
        step, norm0 = 1.0, float(np.linalg.norm(r))
        while True:
            xt = x + step * dx
            xt[0] = min(xt[0], dv_max)               # p above the apex
            xt[1] = min(max(xt[1], 0.0), ds_max)     # ds >= 0 and q >= 0
            rt = _return_residual(mat, xt, ev_tr, eq_tr, rho_n, scale, floor)
            if np.linalg.norm(rt) < (1.0 - 1e-4 * step) * norm0 or step < 1e-6:
                break
            step *= 0.5
        x, r = xt, rt
    converged = abs(r[0]) <= RETURN_TOL and abs(r[1]) <= RETURN_TOL
    pinned_apex = (not converged) and tensile and x[1] >= ds_max * (1.0 - 1e-12)
    return converged, x, r, pinned_apex


def return_map_pq(mat: Material, ev_tr: float, eq_tr: float, rho_n: float, density_floor: float = 0.0,
                  floor_fade: float = 0.0):
    """Return a trial elastic strain state onto the DPC surface (backward Euler, secant elasticity).

    ev_tr: trial elastic volumetric compaction (-tr eps_e) [-]; eq_tr: trial elastic equivalent shear
    strain sqrt(2/3 e_e:e_e) [-]; rho_n: plastic relative density at the start of the increment.
    Unknowns: plastic compaction dv and equivalent shear strain ds of the increment;
    rho = rho_n exp(dv), p = K(rho) (ev_tr - dv), q = 3 G(rho) (eq_tr - ds); equations
    F(p, q, rho) = 0 and (dv, ds) parallel to the flow direction at the returned state. Newton with
    a finite-difference Jacobian and backtracking (:func:`_return_newton`); a trial beyond the
    tension apex returns to it (:func:`_apex_return`). If the Newton iteration from the linearised
    guess fails (large trials: the moduli and p_b change by e-folds over the increment), the same
    equations are solved by continuation: the trial scaled by lambda from the yield point to 1 in
    4, then 16, then 64 levels, each solve starting from the previous solution. The result is the
    same backward-Euler state, so the update stays one smooth function of the increment (a Newton
    iteration over the FE problem needs that; substepping changes the answer). density_floor > 0:
    the shear side's dilatancy fades out towards it over floor_fade (:func:`dilatancy_factor`).
    Returns (p, q, rho, dv, ds, region) with region 0 when the trial state is elastic.
    """
    floor = (density_floor, floor_fade)
    if density_floor > 0.0 and not floor_fade > 0.0:
        raise ValueError(f"floor_fade = {floor_fade}: must be > 0 with a density floor ({density_floor})")
    p_tr, q_tr, _ = _return_state(mat, (0.0, 0.0), ev_tr, eq_tr, rho_n)
    f0 = float(yield_function(mat, p_tr, q_tr, rho_n))
    if f0 <= 0.0:
        return p_tr, q_tr, rho_n, 0.0, 0.0, 0
    K, G = (float(v) for v in elastic_moduli(mat, rho_n))
    ds_max = max(eq_tr, 0.0)
    dv_max = ev_tr + float(mat.cohesion(rho_n)) / (math.tan(float(mat.friction_angle(rho_n))) * K)
    # Initial guess: linearised consistency along the trial flow direction (no hardening).
    n_v, n_q = (float(v) for v in flow_direction(mat, p_tr, q_tr, rho_n, floor))
    lam = f0 / (K * n_v * n_v + 3.0 * G * n_q * n_q)
    x0 = (min(lam * n_v, 0.5 * dv_max), min(max(lam * n_q, 0.0), ds_max))
    converged, x, r, pinned_apex = _return_newton(mat, ev_tr, eq_tr, rho_n, x0, floor)
    if pinned_apex:                                  # q pinned at 0 on a tensile trial: the apex
        apex = _apex_return(mat, ev_tr, eq_tr, rho_n)
        if apex is not None:
            p, q, rho, dv, ds = apex
            return p, q, rho, dv, ds, int(yield_region(mat, p, rho))
    if not converged and not pinned_apex:
        lo, hi = 0.0, 1.0                            # the yield point along the scaled trial
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            p_m, q_m, _ = _return_state(mat, (0.0, 0.0), mid * ev_tr, mid * eq_tr, rho_n)
            if float(yield_function(mat, p_m, q_m, rho_n)) > 0.0:
                hi = mid
            else:
                lo = mid
        levels = 4
        while levels <= 64 and not converged:
            y, ok = np.zeros(2), True
            for k in range(1, levels + 1):
                lam_k = lo + (1.0 - lo) * k / levels
                ok, y, r, _ = _return_newton(mat, lam_k * ev_tr, lam_k * eq_tr, rho_n, y, floor)
                if not ok:
                    break
            if ok:
                converged, x = True, y
            levels *= 4
    if not converged:
        raise ReturnMappingError(
            f"DPC return did not converge in {RETURN_MAX_ITER} iterations: ev_tr = {ev_tr:.6g}, "
            f"eq_tr = {eq_tr:.6g}, rho = {rho_n:.6g}, residuals F/p_b = {r[0]:.3g}, flow = {r[1]:.3g}")
    p, q, rho = _return_state(mat, x, ev_tr, eq_tr, rho_n)
    if not (math.isfinite(p) and math.isfinite(q) and math.isfinite(rho)):
        raise ReturnMappingError(f"DPC return produced a non-finite state from ev_tr = {ev_tr}, "
                                 f"eq_tr = {eq_tr}, rho = {rho_n}")
    return p, q, rho, float(x[0]), float(x[1]), int(yield_region(mat, p, rho))


MAX_SUBSTEPS = 256


def stress_update(mat: Material, stress_n, strain_increment, rho_n: float, density_floor: float = 0.0,
                  floor_fade: float = 0.0):
    """Incremental elastoplastic DPC update with substepping on failure.

    As :func:`stress_update_single`; if the return does not converge the increment is split into
    2, 4, ... MAX_SUBSTEPS equal substeps (an increment that converges is never split, so the
    result equals the single backward-Euler step). Same rule as freefem/plugins/dpc_return.cpp.
    """
    stress_n = np.asarray(stress_n, dtype=float)
    de = np.asarray(strain_increment, dtype=float)
    nsub, last = 1, None
    while nsub <= MAX_SUBSTEPS:
        try:
            stress, rho, region = stress_n, rho_n, 0
            for _ in range(nsub):
                stress, rho, region = stress_update_single(mat, stress, de / nsub, rho, density_floor, floor_fade)
            return stress, rho, region
        except ReturnMappingError as exc:
            last = exc
            nsub *= 2
    raise ReturnMappingError(f"stress update failed even with {MAX_SUBSTEPS} substeps: {last}")


def stress_update_single(mat: Material, stress_n, strain_increment, rho_n: float,
                         density_floor: float = 0.0, floor_fade: float = 0.0):
    """Incremental elastoplastic DPC update of one material point.

    stress_n: (3, 3) Cauchy stress at the start of the increment [Pa, tension positive];
    strain_increment: (3, 3) total strain increment [-, tension positive]; rho_n: plastic relative
    density at the start. The elastic strain eps_e = C(rho_n)^-1 stress_n is advanced by the
    increment, then :func:`return_map_pq`; the deviatoric direction of the trial is kept
    (isotropic potential in p, q); density_floor, floor_fade as :func:`return_map_pq`. Returns
    (stress [Pa], rho [-], region: 0 elastic / 1 shear / 2 transition / 3 cap).
    """
    stress_n = np.asarray(stress_n, dtype=float)
    de = np.asarray(strain_increment, dtype=float)
    if not (np.all(np.isfinite(stress_n)) and np.all(np.isfinite(de)) and math.isfinite(rho_n)):
        raise ReturnMappingError("stress_update: NaN/inf in stress, strain increment or density")
    K, G = (float(v) for v in elastic_moduli(mat, rho_n))
    eye = np.eye(3)
    p_n = -np.trace(stress_n) / 3.0
    e_dev = (stress_n + p_n * eye) / (2.0 * G) + (de - np.trace(de) / 3.0 * eye)
    ev_tr = p_n / K - np.trace(de)
    eq_tr = math.sqrt(2.0 / 3.0 * float(np.sum(e_dev * e_dev)))
    p, q, rho, dv, ds, region = return_map_pq(mat, ev_tr, eq_tr, rho_n, density_floor, floor_fade)
    dev = e_dev * (q / (1.5 * eq_tr)) if eq_tr > 0 else e_dev * 0.0   # s = 2G e_e, q = 3G eq
    return dev - p * eye, rho, region


# ---------------------------------------------------------------------------------------------
# Flow (rigid-plastic) formulation: the yield stress that flows with a given plastic strain rate
def flow_stress_pq(mat: Material, rate_v: float, rate_q: float, rho: float):
    """(p, q, region) [Pa] on the DPC surface whose flow direction is parallel to the plastic
    strain rate (rate_v volumetric compaction rate > 0 densifies, rate_q >= 0 equivalent shear rate).

    The rigid-plastic counterpart of :func:`return_map_pq` (formulation-independent physics: same
    surfaces, same flow rule). Cap (rate_v > 0, associated): p = p_a + R q_s cos(t),
    q = c q_s sin(t), t = atan2(c rate_q, R rate_v). rate_v = 0: the cap top (p_a, c q_s).
    rate_v < 0 (dilation, Abaqus potential G_s): the point of the transition arc or shear line where
    -(p_a - p) tan^2(beta) c^2 / q = rate_v / rate_q. Pure dilation (rate_q = 0): the apex -d/tan(beta).
    """
    if not (math.isfinite(rate_v) and math.isfinite(rate_q)) or rate_q < 0 or (rate_v == 0 and rate_q == 0):
        raise ValueError(f"flow_stress_pq: rates (rate_v = {rate_v}, rate_q = {rate_q}) need rate_q >= 0, "
                         "finite values, and not both zero")
    d, beta, tb, R, pb, pa, qs, c = (float(v) for v in _params(mat, rho))
    if rate_v >= 0:
        t = math.atan2(c * rate_q, R * rate_v)
        return pa + R * qs * math.cos(t), c * qs * math.sin(t), REGION_CAP
    if rate_q == 0:
        return -d / tb, 0.0, REGION_SHEAR
    ratio = rate_v / rate_q                                  # < 0
    # shear line q = d + p tan(beta): (p_a - p) tan^2 c^2 = -ratio (d + p tan)
    k = tb * tb * c * c
    p = (pa * k + ratio * d) / (k - ratio * tb)
    p_t = pa - mat.alpha * qs * math.sin(beta)
    if p <= p_t:
        return p, d + p * tb, REGION_SHEAR
    # transition arc: p = p_a + r cos(phi), q = q_c + r sin(phi), phi in [pi/2, pi/2 + beta]
    r_t, q_c = mat.alpha * qs, (1.0 - mat.alpha / math.cos(beta)) * qs

    def mismatch(phi):
        pp, qq = pa + r_t * math.cos(phi), q_c + r_t * math.sin(phi)
        return -(pa - pp) * k - ratio * qq

    from scipy.optimize import brentq
    phi = brentq(mismatch, math.pi / 2, math.pi / 2 + beta, xtol=1e-14)
    return pa + r_t * math.cos(phi), q_c + r_t * math.sin(phi), REGION_TRANSITION


# ---------------------------------------------------------------------------------------------
# Closed-die (uniaxial strain) compaction
def closed_die_rigid_plastic(mat: Material, rho):
    """Closed-die state on the cap with elastic strain neglected (rigid-plastic limit).

    Uniaxial plastic strain gives d eps_q / d eps_v = 2/3, and associated flow on the cap gives
    q = 2 (p - p_a) / (3 Rc^2) with Rc = R / c; with F_c = 0 (Eq. 4):
    p - p_a = R q_s / sqrt(1 + 4 / (9 Rc^2)). Axial and radial stresses (compression positive)
    sigma_a = p + 2q/3, sigma_r = p - q/3. Returns a DataFrame (rho, axial_stress, radial_stress, p, q).
    """
    rho = np.atleast_1d(np.asarray(rho, dtype=float))
    d, beta, tb, R, pb, pa, qs, c = _params(mat, rho)
    Rc = R / c
    x = R * qs / np.sqrt(1.0 + 4.0 / (9.0 * Rc ** 2))
    p = pa + x
    q = 2.0 * x / (3.0 * Rc ** 2)
    return pd.DataFrame({"rho": rho, "axial_stress": p + 2.0 * q / 3.0, "radial_stress": p - q / 3.0,
                         "p": p, "q": q, "rho_plastic": rho})


def integrate_closed_die(mat: Material, rho_start: float, rho_end: float, n_steps: int):
    """Incremental elastoplastic closed-die path from a stress-free state at rho_start.

    Axial (z) logarithmic compaction in n_steps equal increments of ln(rho) until the total
    relative density reaches rho_end; lateral strains zero (frictionless rigid walls).
    Returns a DataFrame per step: rho (total, in-die), rho_plastic, axial_stress, radial_stress,
    p, q [Pa, compression positive], region, yield_value (composite F after the update [Pa]).
    """
    if not rho_end > rho_start:
        raise ValueError(f"closed die: rho_end = {rho_end} must exceed rho_start = {rho_start}")
    if n_steps < 1:
        raise ValueError(f"closed die: n_steps = {n_steps} must be >= 1")
    de = math.log(rho_end / rho_start) / n_steps
    inc = np.zeros((3, 3)); inc[2, 2] = -de
    stress = np.zeros((3, 3))
    rho_p = rho_start
    rows = [(rho_start, rho_start, 0.0, 0.0, 0.0, 0.0, 0, float(yield_function(mat, 0.0, 0.0, rho_start)))]
    for k in range(1, n_steps + 1):
        stress, rho_p, region = stress_update(mat, stress, inc, rho_p)
        p, q = (float(v) for v in stress_invariants(stress))
        rows.append((rho_start * math.exp(k * de), rho_p, -stress[2, 2], -stress[0, 0], p, q, region,
                     float(yield_function(mat, p, q, rho_p))))
    return pd.DataFrame(rows, columns=["rho", "rho_plastic", "axial_stress", "radial_stress", "p", "q",
                                       "region", "yield_value"])


def closed_die_curve(mat: Material, rho, elastic: bool = True, steps_per_unit_strain: int = 500,
                     rho_start: float | None = None):
    """Closed-die compaction curve of the material at relative densities ``rho``.

    elastic=True (default): incremental elastoplastic path from a stress-free powder at
    ``rho_start`` (default: rho_min), interpolated at the requested total (in-die) densities.
    elastic=False: rigid-plastic limit (:func:`closed_die_rigid_plastic`), no path.
    Columns rho, axial_stress, radial_stress, p, q [Pa, compression positive], rho_plastic.
    """
    rho = np.atleast_1d(np.asarray(rho, dtype=float))
    if np.any(~np.isfinite(rho)):
        raise ValueError("closed_die_curve: rho contains NaN/inf")
    if not elastic:
        return closed_die_rigid_plastic(mat, rho)
    start = mat.rho_min if rho_start is None else float(rho_start)
    if np.any(rho < start):
        raise ValueError(f"closed_die_curve: requested rho = {rho.min():.4g} below the start density {start}")
    end = float(rho.max())
    if end <= start:
        return pd.DataFrame({"rho": rho, "axial_stress": 0.0 * rho, "radial_stress": 0.0 * rho,
                             "p": 0.0 * rho, "q": 0.0 * rho, "rho_plastic": rho})
    n = max(1, int(math.ceil(math.log(end / start) * steps_per_unit_strain)))
    path = integrate_closed_die(mat, start, end, n)
    ln_path = np.log(path["rho"].to_numpy())
    out = {"rho": rho}
    for col in ("axial_stress", "radial_stress", "p", "q", "rho_plastic"):
        out[col] = np.interp(np.log(rho), ln_path, path[col].to_numpy())
    return pd.DataFrame(out)


# ---------------------------------------------------------------------------------------------
# FreeFEM parameters
def material_freefem_params(mat: Material, density_floor: float = 0.0, floor_fade: float = 0.0) -> dict:
    """FreeFEM parameter names -> numbers for freefem/common/dpc.idp and dpc_return.idp (written with
    write_params_idp).

    dpcRhoMin, dpcRhoMax, dpcAlpha, dpcTrueDensity, dpcDensityFloor, dpcFloorFade (the return's
    density floor, :func:`dilatancy_factor`; 0: none), and for each function X in
    Cohesion, Beta, CapR, Pb, Young, Poisson: dpcXKind (0 poly, 1 exp_poly) and dpcXC0..dpcXC3.
    """
    params = {"dpcRhoMin": float(mat.rho_min), "dpcRhoMax": float(mat.rho_max),
              "dpcAlpha": float(mat.alpha), "dpcTrueDensity": float(mat.true_density),
              "dpcRefuseOutOfRange": int(mat.cohesion.out_of_range == "refuse"),
              "dpcDensityFloor": float(density_floor), "dpcFloorFade": float(floor_fade)}
    for key, (stem, _unit) in FUNCTION_KEYS.items():
        fn: DensityFunction = getattr(mat, key)
        coeffs = list(fn.coefficients) + [0.0] * (MAX_DEGREE + 1 - len(fn.coefficients))
        params[f"dpc{stem}Kind"] = FORMS.index(fn.form)
        for k, ck in enumerate(coeffs):
            params[f"dpc{stem}C{k}"] = float(ck)
    return params


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="DPC material: print parameters and the closed-die curve")
    ap.add_argument("material", help="material file (config/materials/<name>.yaml)")
    ap.add_argument("--rho", type=float, nargs="+", default=[0.3, 0.4, 0.5, 0.6, 0.7, 0.8])
    ap.add_argument("--rigid-plastic", action="store_true", help="rigid-plastic die curve (no elasticity)")
    args = ap.parse_args(argv)
    mat = load_material(args.material)
    r = np.asarray(args.rho)
    print(pd.DataFrame({"rho": r, "d_MPa": mat.cohesion(r) / 1e6, "beta_deg": np.degrees(mat.friction_angle(r)),
                        "R": mat.cap_eccentricity(r), "pb_MPa": mat.hydrostatic_yield(r) / 1e6,
                        "pa_MPa": cap_origin(mat, r) / 1e6, "E_MPa": mat.youngs_modulus(r) / 1e6,
                        "nu": mat.poisson_ratio(r)}).to_string(index=False))
    print(closed_die_curve(mat, r, elastic=not args.rigid_plastic).to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
