"""Screw-phase averaging and cylindrical components (Mazor et al. 2018, §3.1, Eqs. 11-12).

Eq. 11: ⟨v(r; t*)⟩ = (1/N) Σ_{n=1..N} v(r; t0 + t* + (n − 1) T_S), for t* in [0, T_S).

Phases: t*_q = q T_S / n_phases, q = 0 … n_phases − 1 with n_phases = T_S/Δt when that is an
integer (125 at 48 rpm and Δt = 0.01 s). DECISION (docs/method.md §4): when T_S/Δt is not an integer,
n_phases = floor(T_S/Δt) and each sample is interpolated linearly in time between the two
bracketing snapshots; ``phase_sampling`` in the output metadata says which case applied. A node's
average uses only the turns in which it is defined (a masked sample is skipped, not counted as
zero); the number of contributing turns is kept, and a node defined in no turn stays masked (NaN).

Eq. 12 (cylindrical components about the screw axis):
v_r = (v_x x + v_y y)/r, v_θ = (v_x y − v_y x)/r, r = sqrt(x² + y²). As written, v_θ is positive
for a rotation about −z (clockwise seen from +z, the flow coming towards the viewer: the paper's
Fig. 7 screw). The paper defines v_θ as positive when concurrent with the screw, so for a screw
turning about +z the sign is flipped: v_θ = s (x v_y − y v_x)/r with s the sign of the screw's
angular velocity about +z (s = −1 reproduces Eq. 12 literally). At r = 0 both are NaN.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PhaseSampling:
    """Where each (turn, phase) sample lies in the snapshot sequence: index k and weight a.

    Sample = (1 − a) · snapshot[k] + a · snapshot[k + 1]; ``a`` is 0 when T_S/Δt is an integer.
    """

    phase_times: np.ndarray   # (n_phases,) t* [s]
    index: np.ndarray         # (turns, n_phases) int
    weight: np.ndarray        # (turns, n_phases) float in [0, 1)
    interpolated: bool


def phase_sampling(period: float, interval: float, turns: int, t_start: float,
                   snapshot_times: np.ndarray) -> PhaseSampling:
    """Sample positions for Eq. 11 over ``turns`` periods from ``t_start`` (a multiple of T_S).

    ``snapshot_times`` [s] must be uniformly spaced by ``interval`` and cover
    [t_start, t_start + turns·T_S) (plus one snapshot past the end if interpolating).
    """
    ratio = period / interval
    integer = abs(ratio - round(ratio)) < 1e-6
    n_phases = int(round(ratio)) if integer else int(np.floor(ratio))
    if n_phases < 1:
        raise ValueError(f"screw period {period} s is shorter than the output interval {interval} s")
    phase_times = np.arange(n_phases) * (period / n_phases)
    times = np.asarray(snapshot_times, float)
    if times.size < 2:
        raise ValueError("phase averaging needs at least two snapshots")
    t0 = times[0]
    sample_t = t_start + np.arange(turns)[:, None] * period + phase_times[None, :]
    pos = (sample_t - t0) / interval
    k = np.floor(pos + 1e-6).astype(np.int64)
    a = np.clip(pos - k, 0.0, None)
    a[a < 1e-6] = 0.0
    need_last = k + (a > 0)
    if k.min() < 0 or need_last.max() >= times.size:
        t_lo, t_hi = float(sample_t.min()), float(sample_t.max())
        raise ValueError(f"snapshots cover {times[0]:.6g} … {times[-1]:.6g} s; phase averaging over "
                         f"{turns} turns needs {t_lo:.6g} … {t_hi:.6g} s")
    off = np.abs(times[k] - (sample_t - a * interval))
    if off.max() > 1e-6 * interval:
        raise ValueError("snapshot times are not uniformly spaced by the output interval "
                         f"(largest mismatch {off.max():.3g} s): a snapshot is missing")
    return PhaseSampling(phase_times, k, a, not integer)


def phase_average(values: np.ndarray, sampling: PhaseSampling) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 11 over a snapshot sequence ``values`` (n_snapshots, ...) with NaN = undefined.

    Returns (mean (n_phases, ...), count (n_phases, ...) of contributing turns). A linear-in-time
    sample is defined only if both bracketing snapshots are (unless its weight on one is zero).
    """
    values = np.asarray(values, float)
    k, a = sampling.index, sampling.weight
    extra = (1,) * (values.ndim - 1)
    lo = values[k]
    hi = values[np.minimum(k + 1, len(values) - 1)]
    aw = a.reshape(a.shape + extra)
    sample = np.where(aw > 0, (1.0 - aw) * lo + aw * np.where(aw > 0, hi, 0.0), lo)
    defined = np.isfinite(sample)
    count = defined.sum(axis=0)
    total = np.where(defined, sample, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return mean, count


def cylindrical_components(vx: np.ndarray, vy: np.ndarray, x: np.ndarray, y: np.ndarray,
                           rotation_sign: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """(v_r, v_θ) of Eq. 12 [m/s] from Cartesian v_x, v_y at positions x, y [m] (broadcasting).

    ``rotation_sign`` is the sign of the screw's angular velocity about +z; v_θ is positive when
    concurrent with the screw (−1, the default, is Eq. 12 as printed). NaN where r = 0.
    """
    if rotation_sign not in (-1, 1):
        raise ValueError(f"rotation_sign = {rotation_sign}: must be +1 or -1")
    r = np.hypot(x, y)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv_r = np.where(r > 0, 1.0 / np.where(r > 0, r, 1.0), np.nan)
    return (vx * x + vy * y) * inv_r, rotation_sign * (x * vy - y * vx) * inv_r


def binned_mass_sums(coordinate: np.ndarray, mass: np.ndarray, values: np.ndarray,
                     edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-bin Σ m [kg], Σ m·value (b, c) and particle count (b,) of ``coordinate`` (n,) in ``edges``.

    Particles outside the edges are ignored. Sums add over snapshots; divide with
    :func:`mass_mean` (used for the mean velocity versus z, Fig. 9, and plane means, Fig. 10).
    """
    values = np.asarray(values, float).reshape(len(mass), -1)
    if not np.all(np.isfinite(values)):
        raise ValueError("particle values contain NaN/inf")
    nb = len(edges) - 1
    b = np.searchsorted(edges, coordinate, side="right") - 1
    keep = (b >= 0) & (b < nb)
    b, m, v = b[keep], np.asarray(mass, float)[keep], values[keep]
    msum = np.bincount(b, weights=m, minlength=nb)
    count = np.bincount(b, minlength=nb)
    mv = np.stack([np.bincount(b, weights=m * v[:, c], minlength=nb) for c in range(v.shape[1])], axis=1)
    return msum, mv, count


def mass_mean(msum: np.ndarray, mv: np.ndarray) -> np.ndarray:
    """Mass-weighted mean Σ m v / Σ m per bin; NaN in empty bins."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(msum[:, None] > 0, mv / np.where(msum > 0, msum, 1.0)[:, None], np.nan)
