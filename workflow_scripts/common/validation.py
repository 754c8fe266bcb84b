"""Configuration checks that run before any job: the JSON Schema, then cross-field rules.

``validate_config(cfg)`` fills schema defaults, then applies every rule the schema cannot express
(one function per stage below). Each refusal is a :class:`ConfigProblem` naming the key, its value
and the rule it breaks; all problems are reported together, one line each, without a traceback.

Standalone: ``python -m workflow_scripts.common.validation [SCENE_OR_YAML ...]`` validates the base
config merged with the given overlays and prints the derived quantities it checked.
"""
from __future__ import annotations

import argparse
import copy
import functools
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import yaml

from workflow_scripts.common.config import REPO_ROOT, SCHEMA, load_config, resolve_repo_path  # noqa: F401
from workflow_scripts.dem.contact import rayleigh_timestep
from workflow_scripts.fem.balance import roll_surface_speed


@dataclass(frozen=True)
class ConfigProblem:
    key: str
    value: Any
    rule: str

    def __str__(self) -> str:
        # one line per problem, even when the rule quotes a multi-line parser message
        return " ".join(f"{self.key} = {self.value!r}: {self.rule}".split())


class ConfigError(ValueError):
    """One or more configuration problems; ``str()`` is one line per problem."""

    def __init__(self, problems: Iterable[ConfigProblem]):
        self.problems = list(problems)
        super().__init__("\n".join(f"config error: {p}" for p in self.problems))


# --------------------------------------------------------------------------- derived quantities
def particle_radius_range(cfg: Mapping) -> tuple[float, float]:
    """(r_min, r_max) [m] of the DEM particles after the size knob."""
    p = cfg["dem"]["particle"]
    r = float(p["radius"]) * float(cfg["dem"]["knobs"]["size_scale"])
    s = float(p["radius_spread"])
    return r * (1.0 - s), r * (1.0 + s)


def roll_meets_wall_z(roll_radius: float, gap: float, center_z: float, half_side: float) -> float:
    """Upstream z where the roll surface y_s(z) = (R + g/2) - sqrt(R² - (z - z4)²) reaches y = w/2 [m]."""
    dy = roll_radius + 0.5 * gap - half_side
    if dy <= 0:
        return math.nan  # the roll never reaches the wall
    if dy >= roll_radius:
        return math.nan
    return center_z - math.sqrt(roll_radius ** 2 - dy ** 2)


def roll_entry_angle_deg(roll_radius: float, gap: float, center_z: float, half_side: float) -> float:
    """Roll angle from the narrowest gap [deg] at which the roll surface meets the wall y = w/2
    (z2 of :func:`roll_meets_wall_z`); NaN if it never does."""
    return math.degrees(math.asin((center_z - roll_meets_wall_z(roll_radius, gap, center_z, half_side)) / roll_radius))


def cg_grid_spacing(cfg: Mapping) -> tuple[float, float]:
    """(dx, dy) [m] of the coarse-graining grid: (l/(NX+1), l/(NY+1)) for the paper's layout
    (docs/method.md §4), (w/NX, w/NY) for the cell-centred full-section layout (coarse_graining.grid)."""
    cg = cfg["coarse_graining"]
    if cg.get("grid", "eq10") == "section":
        w = float(cfg["geometry"]["chamber"]["side"])
        return w / int(cg["nx"]), w / int(cg["ny"])
    side = float(cg["side"])
    return side / (int(cg["nx"]) + 1), side / (int(cg["ny"]) + 1)


def cg_width(cfg: Mapping) -> float:
    """Coarse-graining width D = width_over_radius * r_P (after the size knob) [m]."""
    r = float(cfg["dem"]["particle"]["radius"]) * float(cfg["dem"]["knobs"]["size_scale"])
    return float(cfg["coarse_graining"]["width_over_radius"]) * r


def is_prime(n: int) -> bool:
    if n < 2:
        return False
    if n % 2 == 0:
        return n == 2
    return all(n % k for k in range(3, int(math.isqrt(n)) + 1, 2))


# ------------------------------------------------------------------------------ rules by stage
def check_seed(cfg: Mapping) -> list[ConfigProblem]:
    seed = cfg["seed"]
    if not is_prime(int(seed)):
        return [ConfigProblem("seed", seed, "must be a prime > 10000 (LIGGGHTS random seeds)")]
    return []


def check_geometry(cfg: Mapping) -> list[ConfigProblem]:
    g = cfg["geometry"]
    sc, st, rl = g["screw"], g["stations"], g["rolls"]
    out: list[ConfigProblem] = []
    rc = float(g["casing"]["radius"])
    if not float(sc["shaft_diameter"]) < float(sc["flight_diameter"]):
        out.append(ConfigProblem("geometry.screw.shaft_diameter", sc["shaft_diameter"],
                                 f"must be < geometry.screw.flight_diameter = {sc['flight_diameter']}"))
    if not 0.5 * float(sc["flight_diameter"]) < rc:
        out.append(ConfigProblem("geometry.screw.flight_diameter", sc["flight_diameter"],
                                 f"flight radius must be < geometry.casing.radius = {rc} (no clearance left)"))
    if not float(sc["flight_thickness"]) < float(sc["pitch"]):
        out.append(ConfigProblem("geometry.screw.flight_thickness", sc["flight_thickness"],
                                 f"must be < geometry.screw.pitch = {sc['pitch']} (no channel left)"))
    names = ["z0", "z1", "z2", "z3", "z4"]
    zs = [float(st[n]) for n in names]
    for a, b, za, zb in zip(names, names[1:], zs, zs[1:]):
        if not za < zb:
            out.append(ConfigProblem(f"geometry.stations.{b}", zb, f"stations must increase: {a} = {za} < {b}"))
    rear = zs[1] - float(sc["length"])
    if not rear < zs[0]:
        out.append(ConfigProblem("geometry.stations.z0", zs[0],
                                 f"must lie inside the barrel, downstream of the screw's rear end z = {rear:.4g} "
                                 f"(z1 - geometry.screw.length)"))
    if abs(float(rl["center_z"]) - zs[4]) > 1e-9:
        out.append(ConfigProblem("geometry.rolls.center_z", rl["center_z"],
                                 f"must equal geometry.stations.z4 = {zs[4]} (the narrowest gap)"))
    half = 0.5 * float(g["chamber"]["side"])
    if not rc < half:
        out.append(ConfigProblem("geometry.casing.radius", rc,
                                 f"must be < half the chamber side ({half}) so the barrel opens into the chamber"))
    if not float(rl["width"]) <= float(g["chamber"]["side"]):
        out.append(ConfigProblem("geometry.rolls.width", rl["width"],
                                 f"must be <= geometry.chamber.side = {g['chamber']['side']}"))
    if not float(rl["gap"]) < float(rl["diameter"]):
        out.append(ConfigProblem("geometry.rolls.gap", rl["gap"], "must be smaller than the roll diameter"))
    hp = g["hopper"]
    if not float(hp["half_width"]) < rc:
        out.append(ConfigProblem("geometry.hopper.half_width", hp["half_width"],
                                 f"must be < geometry.casing.radius = {rc}"))
    if not float(hp["z_start"]) + float(hp["length"]) <= float(sc["length"]):
        out.append(ConfigProblem("geometry.hopper.length", hp["length"],
                                 f"hopper opening (z_start {hp['z_start']} + length) must end within the "
                                 f"screw length {sc['length']}"))
    if not float(hp["height"]) > rc:
        out.append(ConfigProblem("geometry.hopper.height", hp["height"],
                                 f"must exceed geometry.casing.radius = {rc} (walls start on the barrel)"))
    # Rolls must meet the chamber walls near z2, for the FEM gap and for the DEM gap (docs/method.md §1).
    tol = float(g["mesh"].get("z2_tolerance", 0.002))
    radius = 0.5 * float(rl["diameter"])
    for key, gap in (("geometry.rolls.gap", float(rl["gap"])), ("dem.gap", float(cfg["dem"]["gap"]))):
        z_meet = roll_meets_wall_z(radius, gap, zs[4], half)
        if not math.isfinite(z_meet) or abs(z_meet - zs[2]) > tol:
            out.append(ConfigProblem(key, gap,
                                     f"rolls (R = {radius}) meet the chamber walls y = +-{half} at z = {z_meet:.5g}, "
                                     f"not within geometry.mesh.z2_tolerance = {tol} of stations.z2 = {zs[2]}"))
    return out


def is_whole_multiple(value: float, step: float) -> bool:
    """``value`` is a whole multiple of ``step`` (0 included), to a relative 1e-6."""
    ratio = value / step
    return abs(ratio - round(ratio)) <= 1e-6 * max(1.0, ratio)


def check_dem(cfg: Mapping) -> list[ConfigProblem]:
    d = cfg["dem"]
    g = cfg["geometry"]
    out: list[ConfigProblem] = []
    r_min, r_max = particle_radius_range(cfg)
    clearance = float(g["casing"]["radius"]) - 0.5 * float(g["screw"]["flight_diameter"])
    if not 2 * r_max < clearance:
        out.append(ConfigProblem("dem.particle.radius", d["particle"]["radius"],
                                 f"largest particle diameter {2 * r_max:.4g} m (radius x size_scale x (1+spread)) "
                                 f"must be < the flight-casing clearance {clearance:.4g} m"))
    if not 2 * r_max < float(d["gap"]):
        out.append(ConfigProblem("dem.gap", d["gap"],
                                 f"must exceed the largest particle diameter {2 * r_max:.4g} m or nothing leaves"))
    if not float(d["gap"]) >= float(g["rolls"]["gap"]):
        out.append(ConfigProblem("dem.gap", d["gap"],
                                 f"must be >= the FEM gap geometry.rolls.gap = {g['rolls']['gap']} (docs/method.md §1)"))
    scale = float(d["knobs"].get("stiffness_scale", 1.0))
    dt_r = rayleigh_timestep(r_min, float(d["particle"]["density"]),
                             float(d["particle"]["youngs_modulus"]) * scale,
                             float(d["particle"]["poisson_ratio"]))
    frac = float(d["guards"]["rayleigh_fraction"])
    if not float(d["timestep"]) <= frac * dt_r:
        out.append(ConfigProblem("dem.timestep", d["timestep"],
                                 f"must be <= dem.guards.rayleigh_fraction x Rayleigh time step = {frac} x "
                                 f"{dt_r:.3g} s = {frac * dt_r:.3g} s (r_min = {r_min:.3g} m, "
                                 f"E = {float(d['particle']['youngs_modulus']) * scale:.3g} Pa)"))
    ratio = float(d["output_interval"]) / float(d["timestep"])
    if not is_whole_multiple(float(d["output_interval"]), float(d["timestep"])) or round(ratio) < 1:
        out.append(ConfigProblem("dem.output_interval", d["output_interval"],
                                 f"must be a whole multiple of dem.timestep = {d['timestep']} (ratio {ratio:.6g})"))
    if not int(d["phases"]["steady_turns"]) >= int(cfg["coarse_graining"]["turns"]):
        out.append(ConfigProblem("coarse_graining.turns", cfg["coarse_graining"]["turns"],
                                 f"must be <= dem.phases.steady_turns = {d['phases']['steady_turns']} "
                                 "(cannot average more turns than are recorded)"))
    ph, kn = d["phases"], d["knobs"]
    relax = float(ph.get("relax_time", 0.0))
    if relax > float(ph["loading_time"]):
        out.append(ConfigProblem("dem.phases.relax_time", relax,
                                 f"must be <= dem.phases.loading_time = {ph['loading_time']} s (it is part of loading)"))
    for key in ("prefill_channel_radius_scale", "prefill_chamber_radius_scale"):
        if float(kn.get(key, 1.0)) < 1.0 and kn.get("prefill") and not relax > 0:
            out.append(ConfigProblem("dem.phases.relax_time", relax,
                                     f"must be > 0 when dem.knobs.{key} = {kn[key]} < 1 "
                                     "(the overlapping pre-fill needs relaxing)"))
    return out


def check_dem_run(cfg: Mapping) -> list[ConfigProblem]:
    """DEM run layout : phases on the output grid, insertion upstream of z0,
    an insertion box that fits the particles."""
    d = cfg["dem"]
    g = cfg["geometry"]
    out: list[ConfigProblem] = []
    dt_out = float(d["output_interval"])
    for key in ("loading_time", "transient_time"):
        if not is_whole_multiple(float(d["phases"][key]), dt_out):
            out.append(ConfigProblem(f"dem.phases.{key}", d["phases"][key],
                                     f"must be a whole multiple of dem.output_interval = {dt_out} s"))
    relax = float(d["phases"].get("relax_time", 0.0))
    if not is_whole_multiple(relax, dt_out) or relax > float(d["phases"]["loading_time"]):
        out.append(ConfigProblem("dem.phases.relax_time", d["phases"].get("relax_time"),
                                 f"must be a whole multiple of dem.output_interval = {dt_out} s and <= "
                                 f"dem.phases.loading_time = {d['phases']['loading_time']} s"))
    hopper_end = float(g["stations"]["z1"]) - float(g["screw"]["length"]) + float(g["hopper"]["z_start"]) \
        + float(g["hopper"]["length"])
    if not hopper_end < float(g["stations"]["z0"]):
        out.append(ConfigProblem("geometry.hopper.length", g["hopper"]["length"],
                                 f"the hopper opening ends at z = {hopper_end:.4g} m; it must end upstream of "
                                 f"stations.z0 = {g['stations']['z0']} (the DEM's station balance needs all "
                                 "insertion upstream of every station)"))
    _, r_max = particle_radius_range(cfg)
    fill = d.get("hopper_fill", {})
    depth = float(fill.get("depth", 0.01))
    box = min(depth - r_max, 2 * float(g["hopper"]["half_width"]) - 2 * r_max, float(g["hopper"]["length"]) - 2 * r_max)
    if box < 4 * r_max:
        out.append(ConfigProblem("dem.hopper_fill.depth", depth,
                                 f"the insertion box (hopper top, less r_max at the walls) is {box:.4g} m in its "
                                 f"smallest direction; it must be >= 4 r_max = {4 * r_max:.4g} m"))
    if not depth < float(g["hopper"]["height"]) - float(g["casing"]["radius"]):
        out.append(ConfigProblem("dem.hopper_fill.depth", depth,
                                 f"must be < geometry.hopper.height - casing.radius = "
                                 f"{float(g['hopper']['height']) - float(g['casing']['radius']):.4g} m"))
    return out


def check_cg_grid(cfg: Mapping, r_max: float | None = None) -> list[ConfigProblem]:
    """Eq. 10 (Mazor): max(dx, dy) < D < w/2 - l/2 - max r_j.

    ``r_max`` defaults to the largest radius the config allows; the CG stage passes the largest
    radius found in the DEM data, so the same rule is applied again to what was actually simulated.
    With the full-section grid (coarse_graining.grid = section) the nodes reach the walls by design,
    so only max(dx, dy) < D applies, and the mirror wall correction needs that grid (with the
    Eq. 10 grid no kernel reaches a wall, and mirrors change nothing).
    """
    dx, dy = cg_grid_spacing(cfg)
    width = cg_width(cfg)
    if r_max is None:
        _, r_max = particle_radius_range(cfg)
    cg = cfg["coarse_graining"]
    section = cg.get("grid", "eq10") == "section"
    out = []
    if not max(dx, dy) < width:
        out.append(ConfigProblem("coarse_graining.width_over_radius", cfg["coarse_graining"]["width_over_radius"],
                                 f"Eq. 10: D = {width:.4g} m must exceed the grid spacing max(dx, dy) = "
                                 f"{max(dx, dy):.4g} m (raise nx/ny or D)"))
    if cg.get("wall_correction", "none") == "mirror" and not section:
        out.append(ConfigProblem("coarse_graining.wall_correction", "mirror",
                                 "needs coarse_graining.grid = section (the Eq. 10 grid keeps every node "
                                 "a width D off the walls, where mirror particles contribute nothing)"))
    if section:
        return out
    side = float(cg["side"])
    upper = 0.5 * float(cfg["geometry"]["chamber"]["side"]) - 0.5 * side - r_max
    if not width < upper:
        out.append(ConfigProblem("coarse_graining.side", side,
                                 f"Eq. 10: D = {width:.4g} m must be < w/2 - l/2 - r_max = {upper:.4g} m "
                                 "(shrink the CG square or D)"))
    return out


def check_bridge_window(cfg: Mapping) -> list[ConfigProblem]:
    """Bridge : the DEM record can hold the averaged turns.

    Recording starts at t_ref + k T_S on or after the steady time (t_ref = 0 for phase_origin
    absolute, the DEM's recording start for dem_recording). Necessary condition, checked before
    the DEM runs: even a run steady at the start of its recording phase must fit
    coarse_graining.turns aligned turns before it ends, and the Eq. 9 windows must fit the run.
    """
    if cfg["feed"]["source"] != "dem":
        return []
    d, st = cfg["dem"], cfg["steady_state"]
    period = 60.0 / float(cfg["operation"]["screw_rpm"])
    dt_out = float(d["output_interval"])
    t_rec0 = float(d["phases"]["loading_time"]) + float(d["phases"]["transient_time"])
    t_end = t_rec0 + math.ceil(int(d["phases"]["steady_turns"]) * period / dt_out - 1e-9) * dt_out
    turns = int(cfg["coarse_graining"]["turns"])
    origin = 0.0 if st.get("phase_origin", "absolute") == "absolute" else t_rec0
    t_start = origin + math.ceil((t_rec0 - origin) / period - 1e-9) * period
    out = []
    # the last phase sample is one output interval before t_start + turns T_S
    if t_start + turns * period - dt_out > t_end + 1e-9 * period:
        out.append(ConfigProblem(
            "steady_state.phase_origin", st.get("phase_origin", "absolute"),
            f"recording {turns} turn(s) (coarse_graining.turns) from the first t = t_ref + k T_S after the "
            f"DEM's recording start {t_rec0:.4g} s runs to {t_start + turns * period:.4g} s, past the DEM's "
            f"end {t_end:.4g} s: make dem.phases.loading_time + transient_time a whole multiple of T_S = "
            f"{period:.4g} s, record more dem.phases.steady_turns, average fewer turns, or set "
            "steady_state.phase_origin: dem_recording"))
    for key in ("reference_window_turns", "smoothing_turns"):
        if float(st[key]) * period > t_end + 1e-9:
            out.append(ConfigProblem(f"steady_state.{key}", st[key],
                                     f"{float(st[key]) * period:.4g} s is longer than the whole DEM run "
                                     f"({t_end:.4g} s)"))
    return out


def check_regrid(cfg: Mapping) -> list[ConfigProblem]:
    """The masking threshold belongs to the velocity coupling: the flux is defined everywhere (0 where
    no particle is within D), and masking it then filling from neighbours would invent flux."""
    rg = cfg.get("regrid", {})
    out = []
    if rg.get("coupling", "flux") == "flux" and float(rg.get("min_solid_fraction", 0.0)) > 0.0:
        out.append(ConfigProblem("regrid.min_solid_fraction", rg["min_solid_fraction"],
                                 "must be 0 with regrid.coupling = flux (it masks the CG velocity of a "
                                 "loose fringe; the flux there is small and is imposed as is)"))
    return out


def check_feed_and_fem(cfg: Mapping) -> list[ConfigProblem]:
    out = []
    f = cfg["feed"]
    if f["source"] == "file":
        if not f.get("file"):
            out.append(ConfigProblem("feed.file", f.get("file"), "required when feed.source = file"))
        elif not resolve_repo_path(f["file"]).is_file():
            out.append(ConfigProblem("feed.file", f["file"], "file does not exist"))
        else:
            out += check_feed_file(cfg)
    mat = cfg["fem"].get("material")
    if mat is not None and not resolve_repo_path(mat).is_file():
        out.append(ConfigProblem("fem.material", mat, "material file does not exist"))
    half_width = 0.5 * float(cfg["geometry"]["rolls"]["width"])
    edge = float(cfg["ribbon"]["edge_offset"])
    if not edge < half_width:
        out.append(ConfigProblem("ribbon.edge_offset", edge, f"must be < half the roll width ({half_width} m)"))
    return out


def check_feed_file(cfg: Mapping) -> list[ConfigProblem]:
    """feed.source = file: the inlet file must read as an inlet-velocity file (shape, finite
    numbers, phase times) on this config's FEM inlet nodes, before any job reads it."""
    from workflow_scripts.feed.inlet_field import read_inlet_velocity, require_config_inlet_nodes

    name = cfg["feed"]["file"]
    try:
        nodes, _, _, _ = read_inlet_velocity(resolve_repo_path(name))
        require_config_inlet_nodes(cfg, nodes, str(resolve_repo_path(name)))
    except (OSError, ValueError) as exc:
        return [ConfigProblem("feed.file", name, f"inlet file refused: {exc}")]
    return []


def check_fem_plane_strain(cfg: Mapping) -> list[ConfigProblem]:
    """2-D FEM (freefem/plane_strain): the mesh is mirror-symmetric about y = 0 only with an odd
    number of inlet nodes (a node on the axis), which the symmetric-feed verification needs; the
    recorded run needs at least one time step. The feed's mass balance is checked by the
    fem_mass_balance rule on the actual inlet file, before any solve."""
    fem = cfg["fem"]
    if int(fem.get("dimension", 3)) != 2:
        return []
    out = []
    ny = int(fem["mesh"]["inlet_ny"])
    if ny % 2 == 0:
        out.append(ConfigProblem("fem.mesh.inlet_ny", ny, "must be odd for fem.dimension = 2 (a node on "
                                 "y = 0 keeps the plane-strain mesh mirror-symmetric)"))
    t = fem["time"]
    period = 60.0 / float(cfg["operation"]["screw_rpm"])
    if float(t["screw_periods"]) * period < float(t["step"]):
        out.append(ConfigProblem("fem.time.screw_periods", t["screw_periods"],
                                 f"records less than one fem.time.step = {t['step']} s (T_S = {period:g} s)"))
    return out


def check_fem_time(cfg: Mapping) -> list[ConfigProblem]:
    """fem.time.mode steady records the spun-up state, which the stage then checks against
    fem.time.record_mass_tolerance: a spin-up allowed to stop at a larger mass imbalance would
    pass its own test and fail the record's after the whole solve."""
    t = cfg["fem"]["time"]
    if t.get("mode") != "steady":
        # a DEM or analytic feed changes over the screw period: its transient periods are compared
        # at equal phases (fem_stage.transient_parameters), so the step must divide T_S; checked
        # here too so that a DEM-fed run is refused before the DEM, not after it
        if cfg["compaction"]["model"] == "fem" and cfg["feed"]["source"] in ("dem", "analytic"):
            period = 60.0 / float(cfg["operation"]["screw_rpm"])
            step = float(t["step"])
            n = round(period / step)
            if n < 2 or abs(n * step - period) > 1e-9 * period:
                return [ConfigProblem("fem.time.step", step,
                                      f"must divide the screw period T_S = {period:g} s into whole steps (>= 2) "
                                      f"for the periodic {cfg['feed']['source']} feed in fem.time.mode periodic")]
        return []
    spin, rec = float(t["spinup_tolerance"]), float(t["record_mass_tolerance"])
    if spin > rec:
        return [ConfigProblem("fem.time.spinup_tolerance", spin,
                              f"must be <= fem.time.record_mass_tolerance = {rec} in fem.time.mode steady "
                              "(the recorded state is the spun-up one)")]
    return []


def dpc_gap_courant(cfg: Mapping) -> float:
    """Roll surface speed x fem.time.step / the gap's cell size, gap / (fem.mesh.inlet_ny - 1): the
    physical-time Courant number of the elastoplastic model's fastest, finest cells."""
    rolls = cfg["geometry"]["rolls"]
    speed = roll_surface_speed(float(cfg["operation"]["roll_rpm"]), float(rolls["diameter"]))
    return speed * float(cfg["fem"]["time"]["step"]) * (int(cfg["fem"]["mesh"]["inlet_ny"]) - 1) / float(rolls["gap"])


def check_fem_model(cfg: Mapping) -> list[ConfigProblem]:
    """fem.model dpc (the elastoplastic model, steady or periodic) on an inlet face between the rolls;
    in 3-D with the roll contact by multipliers and the first-order carry (the 3-D case has no other)."""
    fem = cfg["fem"]
    if cfg["compaction"]["model"] != "fem" or fem.get("model", "barotropic") != "dpc":
        return []
    out = []
    if int(fem["dimension"]) == 3:
        if fem["dpc"]["contact"] != "multiplier":
            out.append(ConfigProblem("fem.dpc.contact", fem["dpc"]["contact"], "must be multiplier with "
                                     "fem.dimension = 3 (the 3-D elastoplastic case has no penalty contact)"))
        if int(fem["dpc"]["carry_order"]) != 1:
            out.append(ConfigProblem("fem.dpc.carry_order", fem["dpc"]["carry_order"], "must be 1 with "
                                     "fem.dimension = 3 (the 3-D elastoplastic case carries to first order)"))
    rolls = cfg["geometry"]["rolls"]
    if fem["time"].get("mode") == "periodic":
        courant = dpc_gap_courant(cfg)
        limit = float(fem["dpc"]["max_gap_courant"])
        if not courant <= limit:
            out.append(ConfigProblem("fem.time.step", fem["time"]["step"],
                                     f"gives a gap Courant number {courant:.3g} (roll speed x step / (gap / "
                                     f"(fem.mesh.inlet_ny - 1))) above fem.dpc.max_gap_courant = {limit:g} with "
                                     f"fem.model = dpc in fem.time.mode periodic: shorten it to at most "
                                     f"{fem['time']['step'] * limit / courant:.3g} s"))
    entry = roll_entry_angle_deg(0.5 * float(rolls["diameter"]), float(rolls["gap"]), float(rolls["center_z"]),
                                 0.5 * float(cfg["geometry"]["chamber"]["side"]))
    angle = float(fem["dpc"]["inlet_angle_deg"])
    if not angle < entry:   # (NaN: the rolls never meet the walls, refused by check_geometry)
        out.append(ConfigProblem("fem.dpc.inlet_angle_deg", fem["dpc"]["inlet_angle_deg"],
                                 f"must lie in (0, {entry:.4g}) deg, where the rolls are inside the chamber "
                                 "(geometry.rolls, geometry.chamber.side)"))
    return out


def check_johanson(cfg: Mapping) -> list[ConfigProblem]:
    """Johanson rolling theory (workflow_scripts/johanson/theory.py): phi_w = atan(fem.friction_roll) < delta_E,
    a feed known before any DEM for compaction.model = johanson, an ordered process-speed sweep."""
    jo = cfg["johanson"]
    out: list[ConfigProblem] = []
    delta = float(jo["effective_friction_angle_deg"])
    mu = float(cfg["fem"]["friction_roll"])
    phi_w = math.degrees(math.atan(mu))
    if mu <= 0:
        out.append(ConfigProblem("fem.friction_roll", mu, "must be > 0: Johanson's rolls draw powder in by "
                                 "wall friction (phi_w = atan(mu))"))
    elif not phi_w < delta:
        out.append(ConfigProblem("johanson.effective_friction_angle_deg", delta,
                                 f"must exceed the wall friction angle phi_w = atan(fem.friction_roll = {mu}) = "
                                 f"{phi_w:.4g} deg (Johanson's theory needs sin(phi_w) < sin(delta_E))"))
    if cfg["compaction"]["model"] == "johanson" and cfg["feed"]["source"] == "dem":
        out.append(ConfigProblem("feed.source", "dem", "compaction.model = johanson needs a feed known without "
                                 "the DEM (uniform | analytic | file): the analytical scene runs no DEM"))
    sweep = jo.get("sweep", {})
    lo, hi = sweep.get("screw_rpm_min"), sweep.get("screw_rpm_max")
    if lo is not None and hi is not None and not float(lo) < float(hi):
        out.append(ConfigProblem("johanson.sweep.screw_rpm_min", lo,
                                 f"must be < johanson.sweep.screw_rpm_max = {hi}"))
    return out


def check_materials(cfg: Mapping) -> list[ConfigProblem]:
    """DPC material (workflow_scripts/materials/dpc.py): fem.material must load and pass the material rules
    (degenerate alpha, beta, R, p_a <= 0, ... refused there); the die check and the plotted
    densities must lie in the material's valid density range, with rho_start < rho_end."""
    from workflow_scripts.materials.dpc import MaterialError, load_material

    mat_path = cfg["fem"].get("material")
    if mat_path is None or not resolve_repo_path(mat_path).is_file():
        return []                                   # reported by check_feed_and_fem
    try:
        mat = load_material(resolve_repo_path(mat_path))
    except (MaterialError, OSError, yaml.YAMLError) as exc:
        return [ConfigProblem("fem.material", mat_path, f"material file refused: {exc}")]
    out: list[ConfigProblem] = []
    m = cfg.get("materials", {})
    die = m.get("die_check", {})
    lo, hi = die.get("rho_start"), die.get("rho_end")
    if lo is not None and float(lo) < mat.rho_min:
        out.append(ConfigProblem("materials.die_check.rho_start", lo,
                                 f"must be >= the material's rho_min = {mat.rho_min} ({mat_path})"))
    if hi is not None and float(hi) > mat.rho_max:
        out.append(ConfigProblem("materials.die_check.rho_end", hi,
                                 f"must be <= the material's rho_max = {mat.rho_max} ({mat_path})"))
    if lo is not None and hi is not None and not float(lo) < float(hi):
        out.append(ConfigProblem("materials.die_check.rho_start", lo, f"must be < materials.die_check.rho_end = {hi}"))
    for rho in m.get("plot_densities", []):
        if not mat.rho_min <= float(rho) <= mat.rho_max:
            out.append(ConfigProblem("materials.plot_densities", rho,
                                     f"must lie in the material's range [{mat.rho_min}, {mat.rho_max}]"))
    return out


#: Every cross-field rule, in the order they are reported. Stages add their function here.
CHECKS: list[Callable[[Mapping], list[ConfigProblem]]] = [
    check_seed,
    check_geometry,
    check_dem,
    check_dem_run,
    check_cg_grid,
    check_bridge_window,
    check_regrid,
    check_feed_and_fem,
    check_fem_plane_strain,
    check_fem_time,
    check_fem_model,
    check_johanson,
    check_materials,
]


# ------------------------------------------------------------------------------------ the driver
def _non_finite_problems(node: Any, key: str = "") -> list[ConfigProblem]:
    """Every NaN or infinite number in the config tree (YAML .nan, .inf): JSON Schema bounds do not
    catch NaN (every comparison with it is false) and later rules would fail inside arithmetic."""
    out: list[ConfigProblem] = []
    if isinstance(node, Mapping):
        for k, v in node.items():
            out += _non_finite_problems(v, f"{key}.{k}" if key else str(k))
    elif isinstance(node, (list, tuple)):
        for i, v in enumerate(node):
            out += _non_finite_problems(v, f"{key}[{i}]")
    elif isinstance(node, float) and not math.isfinite(node):
        out.append(ConfigProblem(key or "<top level>", node, "must be a finite number (YAML .nan and .inf are refused)"))
    return out


@functools.lru_cache(maxsize=8)
def _schema_validator(schema_path: str, mtime_ns: int):
    """The JSON-Schema validator of a schema file (parsed once per file version)."""
    import jsonschema

    return jsonschema.Draft202012Validator(yaml.safe_load(Path(schema_path).read_text()))


def _schema_problems(cfg: Mapping, schema_path: Path) -> list[ConfigProblem]:
    """All JSON-Schema violations as one-line problems (key path, value, broken constraint)."""
    validator = _schema_validator(str(schema_path), schema_path.stat().st_mtime_ns)
    problems = []
    for err in sorted(validator.iter_errors(cfg), key=lambda e: list(map(str, e.absolute_path))):
        key = ".".join(str(p) for p in err.absolute_path) or "<top level>"
        value = err.instance if not isinstance(err.instance, (dict, list)) else "..."
        rule = err.message
        if err.validator == "additionalProperties":
            rule = f"{err.message} (unknown key: a typo? see config/schema.yaml)"
        if err.validator == "type" and isinstance(err.instance, str):
            try:
                float(err.instance)
                rule += " (YAML 1.1 reads 1.0e10 as text: write 1.0e+10)"
            except ValueError:
                pass
        if err.validator in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "enum", "type"):
            rule = f"{rule} [schema: {err.validator} {err.validator_value}]" if err.validator != "type" else rule
        problems.append(ConfigProblem(key, value, rule))
    return problems


def validate_config(cfg: Mapping, schema_path: str | Path = SCHEMA, fill_defaults: bool = True) -> dict:
    """Validated copy of ``cfg`` with schema defaults filled; raise ConfigError listing every problem."""
    cfg = copy.deepcopy(dict(cfg))
    schema_path = Path(schema_path)
    problems = _non_finite_problems(cfg)
    problems += [p for p in _schema_problems(cfg, schema_path) if p.key not in {q.key for q in problems}]
    if problems:
        raise ConfigError(problems)
    if fill_defaults:
        from snakemake.utils import validate as snakemake_validate

        snakemake_validate(cfg, str(schema_path), set_default=True)
    problems = []
    for check in CHECKS:
        try:
            problems += check(cfg)
        except KeyError as exc:  # a required key the schema allowed to be absent
            problems.append(ConfigProblem(str(exc.args[0]), None, "missing (needed by a cross-field rule)"))
        except (TypeError, ValueError, ArithmeticError) as exc:  # never a traceback for a config
            problems.append(ConfigProblem(check.__name__.removeprefix("check_"), None,
                                          f"cross-field rule could not be evaluated: {type(exc).__name__}: {exc}"))
    if problems:
        raise ConfigError(problems)
    return cfg


def load_validated_or_exit(*overlays) -> dict:
    """For stage CLIs: the validated config, or the one-line problems on stderr and exit 1."""
    try:
        return validate_config(load_config(*overlays))
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        raise SystemExit(1)
    except (OSError, yaml.YAMLError, ValueError) as exc:
        print(f"config error: {exc}", file=sys.stderr)
        raise SystemExit(1)


def summary(cfg: Mapping) -> dict:
    """Derived quantities the checks used, for humans (printed by the CLI)."""
    r_min, r_max = particle_radius_range(cfg)
    d = cfg["dem"]
    dx, dy = cg_grid_spacing(cfg)
    g = cfg["geometry"]
    return {
        "screw period T_S [s]": 60.0 / float(cfg["operation"]["screw_rpm"]),
        "roll surface speed [m/s]": 2 * math.pi * float(cfg["operation"]["roll_rpm"]) / 60
                                     * 0.5 * float(g["rolls"]["diameter"]),
        "particle radius range [m]": (r_min, r_max),
        "flight-casing clearance [m]": float(g["casing"]["radius"]) - 0.5 * float(g["screw"]["flight_diameter"]),
        "Rayleigh time step [s]": rayleigh_timestep(r_min, float(d["particle"]["density"]),
                                                    float(d["particle"]["youngs_modulus"])
                                                    * float(d["knobs"].get("stiffness_scale", 1.0)),
                                                    float(d["particle"]["poisson_ratio"])),
        "CG spacing dx, dy [m]": (dx, dy),
        "CG width D [m]": cg_width(cfg),
        "z where rolls meet walls (FEM gap) [m]": roll_meets_wall_z(
            0.5 * float(g["rolls"]["diameter"]), float(g["rolls"]["gap"]), float(g["stations"]["z4"]),
            0.5 * float(g["chamber"]["side"])),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Validate a rollsim configuration (base config + overlays).")
    ap.add_argument("overlays", nargs="*", help="scene names (config/scenes/<name>.yaml) or YAML paths")
    args = ap.parse_args(argv)
    try:
        cfg = validate_config(load_config(*args.overlays))
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return 1
    except (OSError, yaml.YAMLError, ValueError) as exc:
        print(f"config error: {exc}", file=sys.stderr)
        return 1
    print(f"config OK: scene '{cfg['scene']}', feed '{cfg['feed']['source']}', "
          f"compaction '{cfg['compaction']['model']}'")
    for k, v in summary(cfg).items():
        print(f"  {k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
