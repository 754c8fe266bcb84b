"""LIGGGHTS input for the screw-feeder DEM, rendered from config (docs/method.md §2; Mazor §2.3, Table 2).

Physics in :func:`dem_parameters` (pure: config + geometry.json -> numbers), the lattice pre-fill
in :func:`prefill_particles` (pure numpy), text in :func:`render_input` (a ``string.Template``
with named fields plus phase blocks assembled by code; nothing is patched by line index).

Contact model: Hertz-Mindlin (``model hertz tangential history``) with rolling friction
``epsd2`` (elastic-plastic spring, no viscous rolling damping). DECISION: epsd2 rather than
``cdt`` (a constant directional torque: it cannot hold a static packing, particles jitter under
it, and the loading phase relies on a static heap in the hopper) or ``epsd`` (needs a rolling
viscous damping coefficient that Table 2 does not give). Table 2's rolling coefficients are
used as ``coefficientRollingFriction``.

Particles: uniform radii r_P (1 +- spread) discretised into ``dem.particle.radius_classes``
equally likely classes (LIGGGHTS templates have a constant radius; equal number fractions of
evenly spaced radii are the discrete uniform distribution). The lattice pre-fill uses the same
classes.

Time line (steps are multiples of the output interval): loading [0, t_L) (screw at
loading_screw_fraction x rpm, rolls at rest, a plane wall at z4 closes the gap) -> transient
[t_L, t_L + t_T) (plug removed, operational speeds) -> recording [t_L + t_T, + steady_turns T_S).
Slab and profile dumps are written in transient and recording; the station record every Δt
from t = 0.

Screw sense: a right-handed flight conveys towards +z when it turns clockwise seen from +z
(omega_z < 0); geometry.json records the sign. The shaft and the rolls are static meshes with a
surface velocity (``surface_ang_vel``; a revolved surface turning about its own axis does not
move, docs/method.md §10), the flight is a moving mesh (``move/mesh rotate/variable``).
"""
import hashlib
import json
import math
import string
from pathlib import Path
from typing import Mapping

import numpy as np

from workflow_scripts.common.atomic import write_text_atomic
from workflow_scripts.dem.timestep import rayleigh_timestep  # noqa: F401  (part of this module's API)
from workflow_scripts.geometry import machine as G

GRAVITY = 9.81          # m/s^2, along -y
STATIONS = ("z0", "z1", "z2", "z3", "z4")
WALL_MESHES = ("casing", "hopper", "end_plate", "chamber", "cheek_plates")
ROTATING_STATIC = ("screw_shaft", "roll_upper", "roll_lower")   # surface_ang_vel meshes


def radius_classes(mean_radius: float, spread: float, n_classes: int) -> np.ndarray:
    """Evenly spaced radii covering r (1 - spread) .. r (1 + spread) [m]; equal number weights
    make the discrete uniform distribution with mean ``mean_radius``."""
    if n_classes < 1:
        raise ValueError(f"dem.particle.radius_classes = {n_classes} must be >= 1")
    if n_classes == 1:
        return np.array([mean_radius])
    return mean_radius * (1.0 + spread * np.linspace(-1.0, 1.0, n_classes))


def next_prime(n: int) -> int:
    n = max(int(n), 10007)
    while True:
        if n % 2 and all(n % k for k in range(3, int(math.isqrt(n)) + 1, 2)):
            return n
        n += 1


def derived_seeds(master: int) -> dict[str, int]:
    """Distinct LIGGGHTS seeds (primes > 10000) derived from the master seed, plus the numpy one."""
    seeds, last = {}, int(master) - 1
    for name in ("templates", "distribution", "insertion"):
        last = next_prime(last + 1 + 1000)
        seeds[name] = last
    seeds["prefill_numpy"] = int(master)
    return seeds


class DemConfigError(ValueError):
    """A DEM parameter violates a constraint; the message names key, value and rule."""


def dem_parameters(cfg: Mapping, geometry_info: Mapping) -> dict:
    """Every number the LIGGGHTS input needs, SI units, from the config and geometry.json.

    Raises DemConfigError if dt exceeds rayleigh_fraction x dt_R (docs/method.md §2), or if the
    output interval or phase durations are not whole multiples of dt.
    """
    d = cfg["dem"]
    g = cfg["geometry"]
    geo = geometry_info["dem"]
    knobs = d["knobs"]
    size = float(knobs["size_scale"])
    stiff = float(knobs["stiffness_scale"])
    r_mean = float(d["particle"]["radius"]) * size
    spread = float(d["particle"]["radius_spread"])
    radii = radius_classes(r_mean, spread, int(d["particle"]["radius_classes"]))
    r_min, r_max = float(radii.min()), float(radii.max())
    rho = float(d["particle"]["density"])
    e_p = float(d["particle"]["youngs_modulus"]) * stiff
    e_w = float(d["wall"]["youngs_modulus"]) * stiff
    nu_p = float(d["particle"]["poisson_ratio"])
    dt = float(d["timestep"])
    dt_r = float(rayleigh_timestep(r_min, rho, e_p, nu_p))
    frac = float(d["guards"]["rayleigh_fraction"])
    if not dt <= frac * dt_r:
        raise DemConfigError(
            f"dem.timestep = {dt} s exceeds dem.guards.rayleigh_fraction x Rayleigh time step = "
            f"{frac} x {dt_r:.4g} s = {frac * dt_r:.4g} s (r_min = {r_min:.4g} m, E = {e_p:.4g} Pa); "
            f"lower dem.timestep or soften with dem.knobs.stiffness_scale")

    def steps(seconds: float, key: str) -> int:
        n = seconds / dt
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise DemConfigError(f"{key} = {seconds} s must be a whole multiple of dem.timestep = {dt} s")
        return int(round(n))

    out_every = steps(float(d["output_interval"]), "dem.output_interval")
    if out_every < 1:
        raise DemConfigError(f"dem.output_interval = {d['output_interval']} must be >= dem.timestep = {dt}")
    screw_period = 60.0 / float(cfg["operation"]["screw_rpm"])
    ph = d["phases"]
    n_load = steps(float(ph["loading_time"]), "dem.phases.loading_time")
    n_relax = steps(float(ph.get("relax_time", 0.0)), "dem.phases.relax_time")
    if n_relax % out_every or n_relax > n_load:
        raise DemConfigError(f"dem.phases.relax_time = {ph.get('relax_time')} s must be a whole multiple of "
                             f"dem.output_interval = {d['output_interval']} s and <= dem.phases.loading_time")
    n_trans = steps(float(ph["transient_time"]), "dem.phases.transient_time")
    n_rec = int(round(int(ph["steady_turns"]) * screw_period / dt))
    for n, key in ((n_load, "dem.phases.loading_time"), (n_trans, "dem.phases.transient_time")):
        if n % out_every:
            raise DemConfigError(f"{key} must be a whole multiple of dem.output_interval = {d['output_interval']} s")
    n_rec = int(math.ceil(n_rec / out_every) * out_every)          # whole output intervals
    restart_every = int(d["restart_every"]) * out_every
    if 0 < restart_every < n_relax:
        raise DemConfigError(f"dem.restart_every = {d['restart_every']} output intervals ({restart_every} steps) must "
                             f"not be shorter than dem.phases.relax_time ({n_relax} steps): a run resumed inside "
                             "the relaxation would skip it")
    cg_width = float(cfg["coarse_graining"]["width_over_radius"]) * r_mean
    st = {k: float(g["stations"][k]) for k in STATIONS}
    half = cg_width + r_max
    omega_screw = geo["screw_conveying_omega_sign"] * 2 * math.pi * float(cfg["operation"]["screw_rpm"]) / 60
    omega_roll = 2 * math.pi * float(cfg["operation"]["roll_rpm"]) / 60
    bb = geo["bounding_box"]
    margin = 4 * r_max
    box = [bb["min"][0] - margin, bb["max"][0] + margin, bb["min"][1] - margin, bb["max"][1] + margin,
           bb["min"][2] - margin, bb["max"][2] + margin]
    hop = geo["hopper_opening"]
    fill = d["hopper_fill"]
    y_top = float(hop["y_top"])
    ins_region = [hop["x_min"] + r_max, hop["x_max"] - r_max,
                  y_top - float(fill["depth"]), y_top - r_max,
                  hop["z_start"] + r_max, hop["z_stop"] - r_max]
    if min(ins_region[1] - ins_region[0], ins_region[3] - ins_region[2], ins_region[5] - ins_region[4]) < 4 * r_max:
        raise DemConfigError(f"dem.hopper_fill.depth = {fill['depth']} m: the insertion box "
                             f"{[round(v, 5) for v in ins_region]} must be at least 4 r_max = {4 * r_max:.4g} m "
                             "in every direction (deepen it, or widen/lengthen the hopper)")
    if hop["z_stop"] >= st["z0"]:
        raise DemConfigError(f"geometry.hopper: the opening ends at z = {hop['z_stop']:.4g} m, which must be "
                             f"upstream of stations.z0 = {st['z0']} (throughput bookkeeping needs all "
                             "insertion upstream of every station)")
    return {
        "dt": dt, "rayleigh_timestep": dt_r, "rayleigh_fraction_used": dt / dt_r,
        "radii": radii.tolist(), "r_min": r_min, "r_max": r_max, "r_mean": r_mean,
        "density": rho, "e_particle": e_p, "e_wall": e_w, "nu_particle": nu_p,
        "nu_wall": float(d["wall"]["poisson_ratio"]),
        "restitution": [float(d["restitution"]["particle_particle"]), float(d["restitution"]["particle_wall"])],
        "friction": [float(d["friction"]["particle_particle"]), float(d["friction"]["particle_wall"])],
        "rolling_friction": [float(d["rolling_friction"]["particle_particle"]),
                             float(d["rolling_friction"]["particle_wall"])],
        "rolling_model": d["rolling_model"],
        "output_every": out_every, "output_interval": out_every * dt,
        "profile_every": int(d["profile_every"]) * out_every,
        "restart_every": restart_every,
        "step_loading_end": n_load, "step_transient_end": n_load + n_trans,
        "step_end": n_load + n_trans + n_rec,
        "screw_period": screw_period,
        "omega_screw": omega_screw,
        "omega_screw_loading": omega_screw * float(ph["loading_screw_fraction"]),
        "omega_roll": omega_roll,
        "stations": st,
        "slab": [st["z1"] - half, st["z1"] + half],
        "profile": [st["z0"] - half, st["z2"] + half],
        "cg_width": cg_width,
        "station_halfwidth": r_mean,       # mean_vz: particles with |z - z_s| <= r_mean
        "outlet_z": float(geo["cheek_plates_z_stop"]),
        "plug_z": st["z4"],
        "roll_centres": geo["roll_centres"],
        "box": box,
        "skin": r_max * float(d.get("neighbor_skin_ratio", 1.0)),
        "insertion_region": ins_region,
        "insertion_fraction": float(fill["volume_fraction"]),
        "insertion_every": max(1, int(round(float(fill["interval"]) / dt))),
        "seeds": derived_seeds(int(cfg["seed"])),
        "prefill": bool(knobs["prefill"]),
        "prefill_channel_radius_scale": float(knobs.get("prefill_channel_radius_scale", 1.0)),
        "prefill_chamber_radius_scale": float(knobs.get("prefill_chamber_radius_scale", 1.0)),
        # relaxation of the pre-fill (first part of loading): displacement cap per step and a
        # viscous damping coefficient giving a velocity decay time of relax_time / 10 for the
        # mean particle (kg/s); DECISION: 0.002 r_min per step resolves 0.2 r_min overlaps in 100 steps
        "step_relax_end": n_relax,
        "relax_max_displacement": 0.002 * r_min,
        "relax_damping": (rho * 4.0 / 3.0 * math.pi * r_mean ** 3) / max(n_relax * dt / 10.0, dt),
        "gap": float(d["gap"]),
        # a changed mesh must not resume from restarts made with the old one
        "geometry_digest": hashlib.sha1(json.dumps(geometry_info, sort_keys=True).encode()).hexdigest(),
    }


# ------------------------------------------------------------------------------------------------
# lattice pre-fill (docs/method.md §10: pre-filling the channel and chamber shortens the loading phase)
def fcc_lattice(lo, hi, spacing: float) -> np.ndarray:
    """Face-centred cubic points with nearest-neighbour distance ``spacing`` inside the box."""
    a = spacing * math.sqrt(2.0)                                  # cubic cell edge
    axes = [np.arange(l, h + a, a) for l, h in zip(lo, hi)]
    base = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    offsets = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) * a
    pts = (base[:, None, :] + offsets[None, :, :]).reshape(-1, 3)
    keep = np.all((pts >= np.asarray(lo)) & (pts <= np.asarray(hi)), axis=1)
    return pts[keep]


def inside_machine(points: np.ndarray, cfg: Mapping, gap: float, clearance: float) -> np.ndarray:
    """Mask of points at least ``clearance`` (m) inside the powder domain: the screw channel
    (barrel minus shaft and flight at screw angle 0) and the chamber up to the nip z4 (minus the
    rolls). Conservative: the flight is excluded by its axial extent widened by the helix slope."""
    g = cfg["geometry"]
    s = g["screw"]
    x, y, z = points.T
    z1, z4 = float(g["stations"]["z1"]), float(g["rolls"]["center_z"])
    lay = G.screw_layout(cfg)
    rc, rs, rf = float(g["casing"]["radius"]), float(s["shaft_diameter"]) / 2, float(s["flight_diameter"]) / 2
    t, p = float(s["flight_thickness"]), float(s["pitch"])
    rho = np.hypot(x, y)
    # barrel annulus
    barrel = (z > lay["z_rear"] + clearance) & (z < z1 - clearance) & (rho > rs + clearance) & (rho < rc - clearance)
    # flight: mid-surface z_c(theta) = z_tip_c + p (theta - 2 pi k)/(2 pi) (right-handed, tip at +x)
    hand = 1.0 if s["handedness"] == "right" else -1.0
    theta = hand * np.arctan2(y, x)
    zc_tip = z1 - t / 2
    phase = (z - zc_tip) / p - theta / (2 * np.pi)
    axial = np.abs(phase - np.round(phase)) * p                     # axial distance to a mid-surface
    # the flight face is steepest at its inner edge: a sphere at radius rho reaches flight parts
    # down to rho - clearance, so the axial clearance uses the helix angle there (>= the shaft)
    slope = np.cos(np.arctan(p / (2 * np.pi * np.maximum(rs, rho - clearance))))
    near_flight = (rho < rf + clearance) & (axial < t / 2 + clearance / slope)
    channel = barrel & ~near_flight
    # chamber: z1 .. z4, tapered side walls until z2, cheek plates beyond, rolls excluded
    w, wr = float(g["chamber"]["side"]), float(g["rolls"]["width"])
    radius = float(g["rolls"]["diameter"]) / 2
    z2 = G.roll_contact_z(radius, gap, w / 2, z4)
    x_wall = np.where(z < z2, w / 2 + (wr / 2 - w / 2) * (z - z1) / (z2 - z1), wr / 2)
    yc = radius + gap / 2
    in_rolls = (np.hypot(y - yc, z - z4) < radius + clearance) | (np.hypot(y + yc, z - z4) < radius + clearance)
    chamber = ((z > z1 + clearance) & (z < z4 - clearance) & (np.abs(x) < x_wall - clearance)
               & (np.abs(y) < w / 2 - clearance) & ~in_rolls)
    # the end plate's face at z1: chamber particles start one clearance downstream of it
    return channel | chamber


def helical_channel_candidates(cfg: Mapping, spacing: float, clearance: float) -> np.ndarray:
    """Candidate centres following the screw channel: rings of radius rho_k (hexagonal rows
    ``spacing`` sqrt(3)/2 apart, from shaft + clearance to casing - clearance), and on each ring
    rows at fixed axial offsets from the flight mid-surface, points ``spacing`` apart in arc
    length along the helix (screw angle 0, right- or left-handed). Positions in m, shape (n, 3).

    A Cartesian lattice cuts the 3-diameter-wide helical channel badly (two rings fit); this
    one follows its walls, so the channel fills to about its random-packing fraction."""
    g = cfg["geometry"]
    s = g["screw"]
    lay = G.screw_layout(cfg)
    z1 = float(g["stations"]["z1"])
    rc, rs = float(g["casing"]["radius"]), float(s["shaft_diameter"]) / 2
    t, p = float(s["flight_thickness"]), float(s["pitch"])
    hand = 1.0 if s["handedness"] == "right" else -1.0
    zc_tip = z1 - t / 2
    band = (rc - clearance) - (rs + clearance)                # ring radii available to centres
    n_rows = int(math.floor(band / (spacing * math.sqrt(3) / 2) * (1 - 1e-9))) + 1 if band > 0 else 0
    rows = np.linspace(rs + 1.001 * clearance, rc - 1.001 * clearance, n_rows) if n_rows > 1 else \
        np.full(n_rows, 0.5 * (rs + rc))                       # rings spread evenly over the annulus
    n_turns = int(math.ceil((z1 - lay["z_rear"]) / p)) + 2
    out = []
    for k, rho in enumerate(rows):
        helix_angle = math.atan(p / (2 * math.pi * rho))
        axial_step = spacing / math.cos(helix_angle)       # rows on one ring: `spacing` apart normal to the helix
        wall = t / 2 + 1.001 * clearance / math.cos(math.atan(p / (2 * math.pi * max(rs, rho - clearance))))
        offsets = np.arange(wall, p - wall + 1e-12, axial_step)
        if len(offsets) and k % 2:                          # hexagonal rows: odd rings centred in the channel
            offsets = offsets + 0.5 * ((p - wall) - offsets[-1])
        dtheta = spacing * math.cos(helix_angle) / rho     # arc length `spacing` along the helix
        theta = np.arange(0.0, 2 * math.pi * n_turns, dtheta)
        for a in offsets:
            z = zc_tip + p * (theta / (2 * math.pi) - n_turns + 1) + a
            ang = hand * theta
            out.append(np.column_stack([rho * np.cos(ang), rho * np.sin(ang), z]))
    pts = np.concatenate(out) if out else np.zeros((0, 3))
    return pts[(pts[:, 2] > lay["z_rear"]) & (pts[:, 2] < z1)]


def greedy_non_overlapping(candidates: np.ndarray, radii: np.ndarray, margin: float = 1.005) -> np.ndarray:
    """Indices of candidates kept, in priority order: a candidate is kept when it lies at least
    ``margin`` (r_i + r_j) from every candidate kept before it (sequential addition over a
    fixed candidate pool; deterministic)."""
    from scipy.spatial import cKDTree

    if len(candidates) == 0:
        return np.zeros(0, dtype=int)
    pairs = cKDTree(candidates).query_pairs(2.0 * margin * float(radii.max()), output_type="ndarray")
    dist = np.linalg.norm(candidates[pairs[:, 0]] - candidates[pairs[:, 1]], axis=1)
    clash = dist < margin * (radii[pairs[:, 0]] + radii[pairs[:, 1]])
    pairs = pairs[clash]
    neighbours = [[] for _ in range(len(candidates))]
    for i, j in pairs:
        neighbours[i].append(j)
        neighbours[j].append(i)
    kept = np.zeros(len(candidates), dtype=bool)
    for i in range(len(candidates)):
        if not any(kept[j] for j in neighbours[i]):
            kept[i] = True
    return np.flatnonzero(kept)


def prefill_particles(cfg: Mapping, params: Mapping) -> tuple[np.ndarray, np.ndarray]:
    """Pre-fill of screw channel and chamber: (positions (n, 3) m, radii (n,) m), radii drawn
    from the classes with a numpy generator seeded by the master seed (same config + seed ->
    same particles). With dem.knobs.prefill_channel_radius_scale = 1 no particle overlaps another
    or a wall (screw angle 0, plug at z4); with s < 1 the channel (z < z1) is packed as if the
    radii were s r, so overlaps reach (1 - s)(r_i + r_j) there, and the loading phase relaxes
    them (dem.phases.relax_time); the chamber (z1..z4) likewise with
    dem.knobs.prefill_chamber_radius_scale.

    Candidates in priority order, each kept if it clears every earlier kept one
    (:func:`greedy_non_overlapping`) and the walls by 1.01 r_i (:func:`inside_machine`):
    a helical lattice along the screw channel (:func:`helical_channel_candidates`), then an fcc
    lattice (nearest neighbours 2.04 r_max) over barrel and chamber, then that lattice shifted by
    half cells to fill the holes left along walls, flight and rolls.

    DECISION (running-packing pre-fill): the earlier fcc-only fill reached solid fraction ~0.17
    in the channel against ~0.41 in a running screw (demo, z0..z1), and the machine then took
    seconds to fill. Measured for demo: non-overlapping, channel 0.30 and chamber 0.36; with
    s = 0.9, channel 0.38 (recorded as ``prefill_solid_fraction`` in run.json, see
    :func:`prefill_solid_fraction`). A demo run from that state was steady by 1.63 s but still
    creeping: the running counts (4 s) were z0..z1 440, z1..z2 494, z2..z3 442, z3..z4 154 against
    377, 501, 357, 87 pre-filled, so demo packs the channel at 0.85 and the chamber at 0.96. The pre-fill is
    a fidelity knob (dem.knobs.prefill; its error against literal loading is measurable)."""
    z1 = float(cfg["geometry"]["stations"]["z1"])
    rng = np.random.default_rng(params["seeds"]["prefill_numpy"])
    scale = float(params.get("prefill_channel_radius_scale", 1.0))
    ch_pos, ch_r = _packed(cfg, params, rng, scale, with_helix=True)
    keep = ch_pos[:, 2] < z1
    cb_pos, cb_r = _packed(cfg, params, rng, float(params.get("prefill_chamber_radius_scale", 1.0)),
                           with_helix=False)
    keep_cb = cb_pos[:, 2] >= z1
    return (np.concatenate([ch_pos[keep], cb_pos[keep_cb]]), np.concatenate([ch_r[keep], cb_r[keep_cb]]))


def _packed(cfg: Mapping, params: Mapping, rng: np.random.Generator, scale: float,
            with_helix: bool) -> tuple[np.ndarray, np.ndarray]:
    """Sequential addition over the candidate pools (see :func:`prefill_particles`) for particles
    packed as if their radii were ``scale`` x the true ones; returns true radii."""
    r_max = params["r_max"] * scale
    spacing = 2.0 * r_max * 1.02
    g = cfg["geometry"]
    lay = G.screw_layout(cfg)
    w = float(g["chamber"]["side"])
    lo = [-w / 2, -w / 2, lay["z_rear"]]
    hi = [w / 2, w / 2, float(g["rolls"]["center_z"])]
    base = fcc_lattice(lo, hi, spacing)
    a = spacing * math.sqrt(2.0)
    shifts = [np.array(v) * a for v in ((0.25, 0.25, 0.25), (0.5, 0, 0), (0, 0.5, 0), (0, 0, 0.5),
                                         (0.25, -0.25, 0.25), (-0.25, 0.25, 0.25))]
    pools = ([helical_channel_candidates(cfg, spacing, 1.01 * r_max)] if with_helix else []) + [base]
    pool = np.concatenate(pools + [base + s for s in shifts])
    radii = rng.choice(np.asarray(params["radii"]), size=len(pool))
    inside = inside_machine(pool, cfg, params["gap"], clearance=1.01 * scale * radii)
    pool, radii = pool[inside], radii[inside]
    keep = greedy_non_overlapping(pool, scale * radii)
    return pool[keep], radii[keep]


def machine_volumes(cfg: Mapping, gap: float, cell: float) -> dict:
    """Powder-domain volumes (m^3) of the screw channel (z < z1) and chamber (z1 .. z4) at screw
    angle 0, counted on a cubic grid of cell size ``cell`` (m) with :func:`inside_machine`."""
    g = cfg["geometry"]
    lay = G.screw_layout(cfg)
    w = float(g["chamber"]["side"])
    z1, z4 = float(g["stations"]["z1"]), float(g["rolls"]["center_z"])
    xs = np.arange(-w / 2, w / 2, cell) + cell / 2
    zs = np.arange(lay["z_rear"], z4, cell) + cell / 2
    vol = {"channel": 0.0, "chamber": 0.0}
    for chunk in np.array_split(zs, max(1, len(zs) // 64)):         # bounded memory
        pts = np.stack(np.meshgrid(xs, xs, chunk, indexing="ij"), -1).reshape(-1, 3)
        inside = inside_machine(pts, cfg, gap, 0.0)
        vol["channel"] += float(np.count_nonzero(inside & (pts[:, 2] < z1))) * cell ** 3
        vol["chamber"] += float(np.count_nonzero(inside & (pts[:, 2] >= z1))) * cell ** 3
    return vol


def prefill_solid_fraction(cfg: Mapping, gap: float, positions: np.ndarray, radii: np.ndarray,
                           cell: float) -> dict:
    """Solid fraction (particle volume / domain volume, -) of the pre-fill in the screw channel,
    the chamber and both, domain volumes from :func:`machine_volumes` (grid error O(cell/size))."""
    vol = machine_volumes(cfg, gap, cell)
    z1 = float(cfg["geometry"]["stations"]["z1"])
    v = 4.0 / 3.0 * np.pi * np.asarray(radii) ** 3
    z = np.asarray(positions).reshape(-1, 3)[:, 2]
    solid = {"channel": float(v[z < z1].sum()), "chamber": float(v[z >= z1].sum())}
    out = {k: solid[k] / vol[k] if vol[k] > 0 else 0.0 for k in vol}
    total = vol["channel"] + vol["chamber"]
    out["machine"] = (solid["channel"] + solid["chamber"]) / total if total > 0 else 0.0
    return out


def write_data_file(path: str | Path, positions: np.ndarray, radii: np.ndarray, density: float,
                    box) -> Path:
    """LIGGGHTS ``read_data`` file (atom_style granular: id type diameter density x y z)."""
    path = Path(path)
    lines = ["LIGGGHTS data file written by rollsim (workflow_scripts/dem/inputs.py)", "",
             f"{len(positions)} atoms", "2 atom types", "",
             f"{float(box[0])!r} {float(box[1])!r} xlo xhi", f"{float(box[2])!r} {float(box[3])!r} ylo yhi",
             f"{float(box[4])!r} {float(box[5])!r} zlo zhi", ""]
    if len(positions):
        lines += ["Atoms", ""]
        lines += [f"{i + 1} 1 {float(2 * r)!r} {float(density)!r} {float(x)!r} {float(y)!r} {float(z)!r}"
                  for i, (r, (x, y, z)) in enumerate(zip(radii, positions))]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def outlet_mesh(cfg: Mapping, z_out: float) -> G.Mesh:
    """Planar outlet x in +-w_R/2, y in +-w/2 at z_out (for massflow/mesh, deletes particles)."""
    g = cfg["geometry"]
    w, wr = float(g["chamber"]["side"]), float(g["rolls"]["width"])
    return G.rectangle((-wr / 2, -w / 2, z_out), (wr, 0, 0), (0, w, 0), max(w, wr))


# ------------------------------------------------------------------------------------------------
# rendering
HEADER = string.Template("""\
# LIGGGHTS input rendered by rollsim (workflow_scripts/dem/inputs.py); do not edit.
# scene $scene, segment starting at step $start_step
atom_style      granular
atom_modify     map array
boundary        f f f
newton          off
communicate     single vel yes
units           si
soft_particles  yes
processors      * * *
$read_command
neighbor        $skin bin
neigh_modify    delay 0
timestep        $dt

# materials (type 1 = MCC particles, type 2 = steel walls; Mazor Table 2 with the knobs applied)
fix m1 all property/global youngsModulus peratomtype $e_particle $e_wall
fix m2 all property/global poissonsRatio peratomtype $nu_particle $nu_wall
fix m3 all property/global coefficientRestitution peratomtypepair 2 $e_pp $e_pw $e_pw $e_pw
fix m4 all property/global coefficientFriction peratomtypepair 2 $mu_pp $mu_pw $mu_pw $mu_pw
fix m5 all property/global coefficientRollingFriction peratomtypepair 2 $mur_pp $mur_pw $mur_pw $mur_pw
pair_style      gran model hertz tangential history rolling_friction $rolling_model
pair_coeff      * *
fix gravity all gravity $gravity vector 0.0 -1.0 0.0

# static walls (normals into the powder) and the outlet plane
$static_meshes
fix outlet all mesh/surface/planar file $outlet_stl type 2
fix flight all mesh/surface file $flight_stl type 2 curvature_tolerant yes
variable omega_screw equal $omega_screw_now
fix flight_move all move/mesh mesh flight rotate/variable origin 0.0 0.0 0.0 axis 0.0 0.0 1.0 omega v_omega_screw

# particle classes: uniform radii, equal number fractions
$templates
fix pdd all particledistribution/discrete/numberbased $seed_distribution $n_classes $template_weights
region hopper_fill block $ins_region units box
fix integrate all nve/sphere
fix outflow all massflow/mesh mesh outlet vec_side 0.0 0.0 1.0 count once delete_atoms yes
fix tscheck all check/timestep/gran $output_every $rayleigh_fraction 0.5 warn no
""")

BOOKKEEPING = string.Template("""
# station bookkeeping (docs/method.md §3): mass and number downstream of each station, and the slab
# sums for mean v_z (|z - z_s| <= $station_halfwidth m); the runner differences them per interval
$station_variables
compute stations all reduce sum $station_reduce
compute pairs all pair/gran/local delta
compute maxdelta all reduce max c_pairs[1]
variable t equal time
fix record all print $output_every "$record_format" append $record_file screen no title none
thermo_style    custom step time v_ndomain f_ins[1] f_outflow[2] f_tscheck[1] c_maxdelta
thermo_modify   lost ignore norm no
thermo          $output_every
restart         $restart_every $restart_pattern
""")


def _num(x: float) -> str:
    return repr(float(x))


def phase_of(step: int, p: Mapping) -> str:
    if step < p["step_loading_end"]:
        return "loading"
    if step < p["step_transient_end"]:
        return "transient"
    return "recording"


def _rotating_meshes(p: Mapping, paths: Mapping, moving: bool) -> list[str]:
    """Shaft and rolls as static meshes with a surface angular velocity (0 when not moving)."""
    w_s = p["omega_screw"] if moving else p["omega_screw_loading"]
    w_r = p["omega_roll"] if moving else 0.0
    (_, yu, zu), (_, yl, zl) = p["roll_centres"]["upper"], p["roll_centres"]["lower"]
    return [
        f"fix screw_shaft all mesh/surface file {paths['screw_shaft']} type 2 "
        f"surface_ang_vel origin 0.0 0.0 0.0 axis 0.0 0.0 1.0 omega {_num(w_s)}",
        # upper roll turns about -x, lower about +x: both surfaces move towards +z at the nip
        f"fix roll_upper all mesh/surface file {paths['roll_upper']} type 2 "
        f"surface_ang_vel origin 0.0 {_num(yu)} {_num(zu)} axis 1.0 0.0 0.0 omega {_num(-w_r)}",
        f"fix roll_lower all mesh/surface file {paths['roll_lower']} type 2 "
        f"surface_ang_vel origin 0.0 {_num(yl)} {_num(zl)} axis 1.0 0.0 0.0 omega {_num(w_r)}",
    ]


def _wall_fix(p: Mapping) -> str:
    meshes = list(WALL_MESHES) + ["flight"] + list(ROTATING_STATIC)
    return (f"fix walls all wall/gran model hertz tangential history rolling_friction {p['rolling_model']} "
            f"mesh n_meshes {len(meshes)} meshes {' '.join(meshes)}")


def _dumps(p: Mapping, dirs: Mapping) -> list[str]:
    cols = "id type x y z vx vy vz radius mass"
    lo, hi = p["slab"]
    plo, phi = p["profile"]
    b = p["box"]
    return [
        f"region slab_region block {_num(b[0])} {_num(b[1])} {_num(b[2])} {_num(b[3])} {_num(lo)} {_num(hi)} units box",
        f"region profile_region block {_num(b[0])} {_num(b[1])} {_num(b[2])} {_num(b[3])} {_num(plo)} {_num(phi)} units box",
        f"dump slab all custom {p['output_every']} {dirs['slab']}/slab.*.dump {cols}",
        "dump_modify slab region slab_region sort id pad 10",
        f"dump profile all custom {p['profile_every']} {dirs['profile']}/profile.*.dump {cols}",
        "dump_modify profile region profile_region sort id pad 10",
    ]


def _insertion(p: Mapping) -> str:
    return (f"fix ins all insert/pack seed {p['seeds']['insertion']} distributiontemplate pdd "
            f"insert_every {p['insertion_every']} overlapcheck yes all_in yes vel constant 0.0 -0.1 0.0 "
            f"region hopper_fill volumefraction_region {_num(p['insertion_fraction'])}")


def render_input(cfg: Mapping, p: Mapping, paths: Mapping, start_step: int,
                 restart_file: str | None = None, data_file: str | None = None,
                 record_file: str = "record.txt", end_step: int | None = None) -> str:
    """The LIGGGHTS input for a segment that starts at ``start_step`` (0: from the data file;
    > 0: from ``restart_file``) and runs to ``end_step`` (default: the end of recording).

    ``paths`` maps mesh names (geometry components, 'outlet') to STL paths and 'slab',
    'profile', 'restart' to directories. Phase changes are explicit command blocks; a segment
    that starts inside a phase sets up that phase's state directly.
    """
    end = p["step_end"] if end_step is None else int(end_step)
    if restart_file is None and start_step != 0:
        raise ValueError("a segment that does not start at step 0 needs a restart file")
    read = f"read_restart    {restart_file}" if restart_file else f"read_data       {data_file}"
    n = len(p["radii"])
    template_seeds = [p["seeds"]["templates"]]
    for _ in range(n - 1):
        template_seeds.append(next_prime(template_seeds[-1] + 1))
    templates = "\n".join(
        f"fix pts{k + 1} all particletemplate/sphere {template_seeds[k]} "
        f"atom_type 1 density constant {_num(p['density'])} radius constant {_num(r)}"
        for k, r in enumerate(p["radii"]))
    weights = " ".join(f"pts{k + 1} {_num(1.0 / n)}" for k in range(n))
    st = p["stations"]
    h = p["station_halfwidth"]
    var_lines, reduce_terms, fmt = [], [], ["${t}"]
    zout = _num(p["outlet_z"])
    # particles past the outlet plane are counted as removed at once but deleted only at the next
    # re-neighbouring: they are excluded from the downstream sums and from the in-domain count
    for k, name in enumerate(STATIONS):
        zs = _num(st[name])
        var_lines += [f"variable md{k} atom \"mass*(z>{zs})*(z<{zout})\"", f"variable nd{k} atom \"(z>{zs})*(z<{zout})\"",
                      f"variable vs{k} atom \"vz*(abs(z-{zs})<={_num(h)})\"",
                      f"variable ns{k} atom \"abs(z-{zs})<={_num(h)}\""]
        reduce_terms += [f"v_md{k}", f"v_nd{k}", f"v_vs{k}", f"v_ns{k}"]
    var_lines.append(f"variable indomain atom \"z<{zout}\"")
    reduce_terms.append("v_indomain")
    for k in range(len(STATIONS)):
        for j in range(4):
            var_lines.append(f"variable st{k}_{j} equal c_stations[{4 * k + j + 1}]")
            fmt.append(f"${{st{k}_{j}}}")
    var_lines.append(f"variable ndomain equal c_stations[{4 * len(STATIONS) + 1}]")
    var_lines += ["variable nin equal f_ins[1]", "variable nout equal f_outflow[2]",
                  "variable mout equal f_outflow[1]", "variable natoms equal atoms",
                  "variable maxd equal c_maxdelta", "variable frr equal f_tscheck[1]",
                  "variable stp equal step"]
    fmt = ["${stp}"] + fmt + ["${natoms}", "${ndomain}", "${nin}", "${nout}", "${mout}", "${maxd}", "${frr}"]
    static = "\n".join(f"fix {m} all mesh/surface file {paths[m]} type 2 curvature_tolerant yes" for m in WALL_MESHES)
    phase = phase_of(start_step, p)
    fields = {
        "scene": cfg["scene"], "start_step": start_step, "read_command": read,
        "skin": _num(p["skin"]), "dt": _num(p["dt"]),
        "e_particle": _num(p["e_particle"]), "e_wall": _num(p["e_wall"]),
        "nu_particle": _num(p["nu_particle"]), "nu_wall": _num(p["nu_wall"]),
        "e_pp": _num(p["restitution"][0]), "e_pw": _num(p["restitution"][1]),
        "mu_pp": _num(p["friction"][0]), "mu_pw": _num(p["friction"][1]),
        "mur_pp": _num(p["rolling_friction"][0]), "mur_pw": _num(p["rolling_friction"][1]),
        "rolling_model": p["rolling_model"], "gravity": _num(GRAVITY),
        "static_meshes": static, "outlet_stl": paths["outlet"], "flight_stl": paths["screw_flight"],
        "omega_screw_now": _num(p["omega_screw_loading"] if phase == "loading" else p["omega_screw"]),
        "templates": templates, "seed_distribution": p["seeds"]["distribution"], "n_classes": n,
        "template_weights": weights,
        "ins_region": " ".join(_num(v) for v in p["insertion_region"]),
        "output_every": p["output_every"], "rayleigh_fraction": _num(cfg["dem"]["guards"]["rayleigh_fraction"]),
        "station_halfwidth": _num(h), "station_variables": "\n".join(var_lines),
        "station_reduce": " ".join(reduce_terms), "record_format": " ".join(fmt),
        "record_file": record_file, "restart_every": p["restart_every"],
        "restart_pattern": f"{paths['restart']}/restart.*.bin",
    }
    lines = [HEADER.substitute(fields)]
    moving = phase != "loading"
    lines += _rotating_meshes(p, paths, moving) + [_wall_fix(p), _insertion(p), BOOKKEEPING.substitute(fields)]
    if phase == "loading" and start_step < p.get("step_relax_end", 0):
        # relax the overlapping pre-fill: displacement-capped integration with viscous damping
        lines += ["# ---- relaxation of the pre-fill (dem.phases.relax_time)", "unfix integrate",
                  f"fix integrate all nve/limit absolute {_num(p['relax_max_displacement'])}",
                  f"fix relax_damping all viscous {_num(p['relax_damping'])}"]
    if phase == "loading":
        lines.append(f"fix plug all wall/gran model hertz tangential history rolling_friction "
                     f"{p['rolling_model']} primitive type 2 zplane {_num(p['plug_z'])}")
        if start_step < p.get("step_relax_end", 0):
            lines += [f"run {min(p['step_relax_end'], end)} upto", "unfix relax_damping", "unfix integrate",
                      "fix integrate all nve/sphere"]
        lines.append(f"run {min(p['step_loading_end'], end)} upto")
        if end > p["step_loading_end"]:
            lines += ["# ---- transient: plug removed, operational speeds",
                      "unfix plug", "unfix walls", "unfix screw_shaft", "unfix roll_upper", "unfix roll_lower",
                      f"variable omega_screw equal {_num(p['omega_screw'])}"]
            lines += _rotating_meshes(p, paths, True) + [_wall_fix(p)]
    if end > p["step_loading_end"]:
        lines += _dumps(p, paths)
        if end > p["step_transient_end"] and phase != "recording":
            lines.append(f"run {p['step_transient_end']} upto")
            lines.append("# ---- recording")
        lines.append(f"run {end} upto")
    lines.append(f"write_restart {paths['restart']}/restart.{end}.bin")
    return "\n".join(lines) + "\n"
