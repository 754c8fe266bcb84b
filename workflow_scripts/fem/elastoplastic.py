"""The elastoplastic compaction model of the plane-strain FEM (``fem.model: dpc``; docs/method.md §6).

The density-dependent Drucker-Prager Cap of Mazor et al. (2018), Eqs. 1-5, with elasticity E(rho_p),
nu(rho_p) and hardening by the plastic density only, solved Eulerian in local pseudo-time to the
steady state under the period-mean feed and, in ``fem.time.mode: periodic``, on in physical time
(``freefem/fem/plane_strain/elastoplastic.edp``). The stage
contract is the barotropic model's (:mod:`workflow_scripts.fem.plane_strain` runs both); this module
holds what differs: the FreeFEM parameters of ``fem.dpc`` and the inlet face.

The domain (DECISION, docs/decisions.md "Elastoplastic DPC in the roll FEM"): the region between
the rolls, its inlet face spanning the roll surfaces at the roll angle ``fem.dpc.inlet_angle_deg``
from the narrowest gap (Mazor's FEM domain), not the chamber section at z1. The inlet file stays the
workflow's (nodes across the chamber section at z1); :func:`map_inlet_to_face` carries it onto the
face node by node, conserving the volume flux. With ``fem.dpc.inlet: flux`` only the face's total
flux is held: the velocity profile is free and a uniform feed pressure is its Lagrange multiplier.
"""
import math
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from workflow_scripts.common.validation import roll_entry_angle_deg
from workflow_scripts.feed.inlet_field import write_inlet_velocity

SCRIPT_NAME = "elastoplastic.edp"
SCRIPT_3D = Path("three_d") / "elastoplastic3d.edp"   # under freefem/fem
INLET_MODES = ("velocity", "flux")
CONTACT_MODES = ("penalty", "multiplier")


def inlet_face(cfg: Mapping, angle_deg: float) -> dict:
    """The inlet face at roll angle ``angle_deg`` from the narrowest gap: axial position
    ``zInlet`` [m] and half height ``inletHalf`` [m] (the roll surfaces' distance from the axis there).

    Raises ValueError if the face does not lie between the rolls, i.e. upstream of where the rolls
    meet the chamber walls (the chamber section is then the barotropic model's domain)."""
    rolls = cfg["geometry"]["rolls"]
    radius, gap, center_z = 0.5 * float(rolls["diameter"]), float(rolls["gap"]), float(rolls["center_z"])
    entry = roll_entry_angle_deg(radius, gap, center_z, 0.5 * float(cfg["geometry"]["chamber"]["side"]))
    if not 0.0 < float(angle_deg) < entry:
        raise ValueError(f"fem.dpc.inlet_angle_deg = {angle_deg}: must lie in (0, {entry:.4g}) deg, where the "
                         f"rolls are inside the chamber (geometry.rolls, geometry.chamber.side)")
    theta = math.radians(float(angle_deg))
    return {"zInlet": center_z - radius * math.sin(theta), "inletHalf": radius + 0.5 * gap - radius * math.cos(theta)}


def fill_angle_deg(gap_density: float, inlet_density: float, gap: float, diameter: float) -> float:
    """Roll angle [deg] from the narrowest gap upstream of which powder at the feed density, moving
    with the roll surface, would carry more than the gap's flux.

    Johanson's no-slip density between the rolls (Eq. J6 of :mod:`workflow_scripts.johanson.theory`) is
    rho(theta) = rho_gap s / ((1 + s - cos theta) cos theta), s = gap / diameter; the fill angle is
    where it equals ``inlet_density``: with u = cos theta, u (1 + s - u) = s rho_gap / rho_in, the
    root nearest the gap. ``gap_density`` <= ``inlet_density`` gives 0 (the rolls take the feed at
    the gap without compacting it)."""
    if float(gap_density) <= float(inlet_density):
        return 0.0
    s = float(gap) / float(diameter)
    c = s * float(gap_density) / float(inlet_density)
    disc = (1.0 + s) ** 2 - 4.0 * c
    if disc < 0:
        raise ValueError(f"no fill angle: gap density {gap_density} over feed density {inlet_density} at "
                         f"gap / diameter {s:.4g} is more than the rolls' section can hold at any angle")
    return math.degrees(math.acos(0.5 * ((1.0 + s) + math.sqrt(disc))))


def with_inlet_angle(cfg: Mapping, gap_density: float) -> dict:
    """``cfg`` with ``fem.dpc.inlet_angle_deg`` the face the run uses: the configured angle
    (``fem.dpc.inlet_face: fixed``) or ``fem.dpc.fill_angle_factor`` times the fill angle of the
    feed's a-priori gap density (``fill``, :func:`fill_angle_deg`), so the face moves upstream with
    the feed (docs/decisions.md, "Inlet face at the fill angle"). Raises ValueError naming the rule's
    angle if it leaves the region between the rolls."""
    dpc = cfg["fem"]["dpc"]
    if dpc.get("inlet_face", "fixed") == "fixed":
        return dict(cfg)
    rolls = cfg["geometry"]["rolls"]
    fill = fill_angle_deg(gap_density, float(cfg["fem"]["inlet_relative_density"]), float(rolls["gap"]),
                          float(rolls["diameter"]))
    angle = float(dpc["fill_angle_factor"]) * fill
    try:
        inlet_face(cfg, angle)   # the face must lie between the rolls
    except ValueError as exc:
        raise ValueError(f"fem.dpc.inlet_face = fill: fem.dpc.fill_angle_factor = {dpc['fill_angle_factor']} x the "
                         f"fill angle {fill:.4g} deg of the feed's gap density {gap_density:.4g} gives a face at "
                         f"{angle:.4g} deg, which {str(exc).split(': ', 1)[1]}; lower the factor or the feed, or set "
                         f"fem.dpc.inlet_face = fixed") from None
    out = dict(cfg)
    out["fem"] = {**cfg["fem"], "dpc": {**dpc, "inlet_angle_deg": angle}}
    return out


def map_inlet_to_face(nodes: np.ndarray, vz: np.ndarray, chamber_half: float, face_half: float,
                      cheek_half: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Inlet nodes and axial velocities on the face from those across the chamber section.

    Node k at y_k moves to y_k h / H (h the face's, H the chamber's half height) and its velocity
    scales by H / h, so every segment between two nodes, and the whole face, carries the same volume
    flux per width [m^2/s] as in the chamber section (the piecewise-linear profile's integral scales
    exactly). In 3-D (``cheek_half`` b given) x moves to x b / H too and the velocity scales by
    (H / b)(H / h): every cell of the node grid, and the face, keeps its volume flux [m^3/s].
    ``nodes`` (n, 2): x, y [m]; ``vz`` (phases, n) [m/s]."""
    nodes = np.asarray(nodes, float)
    sx = 1.0 if cheek_half is None else float(cheek_half) / float(chamber_half)
    sy = float(face_half) / float(chamber_half)
    return nodes * np.array([sx, sy]), np.asarray(vz, float) / (sx * sy)


def write_face_inlet(cfg: Mapping, nodes: np.ndarray, times: np.ndarray, vz: np.ndarray, period: float,
                     path: str | Path) -> Path:
    """The inlet file on the face at ``fem.dpc.inlet_angle_deg`` (:func:`map_inlet_to_face` of the
    workflow's inlet across the chamber section; in 3-D across the roll width too), written
    atomically to ``path``; its resolved path."""
    face = inlet_face(cfg, float(cfg["fem"]["dpc"]["inlet_angle_deg"]))
    cheek = 0.5 * float(cfg["geometry"]["rolls"]["width"]) if int(cfg["fem"]["dimension"]) == 3 else None
    face_nodes, face_vz = map_inlet_to_face(nodes, vz, 0.5 * float(cfg["geometry"]["chamber"]["side"]),
                                            face["inletHalf"], cheek)
    return write_inlet_velocity(path, face_nodes, times, face_vz, period).resolve()


def three_d_parameters(cfg: Mapping, nodes: np.ndarray, times: np.ndarray, vz: np.ndarray, period: float,
                       run_dir: str | Path) -> dict:
    """The 3-D case's parameters (freefem/fem/three_d/elastoplastic3d.edp) beyond
    :func:`elastoplastic_parameters`: the width (``fem.mesh.inlet_nx`` vertices, cheek plates at
    +-w_R/2 with ``fem.friction_cheek``), the inlet (``fem.dpc.inlet`` flux: each inlet column's flux
    held, velocity: prescribed), the feed on the face (:func:`write_face_inlet`) in ``run_dir`` and
    the cutback of a physical step."""
    face = write_face_inlet(cfg, nodes, times, vz, period, Path(run_dir) / "inlet_face_3d.txt")
    return {"cheekHalf": 0.5 * float(cfg["geometry"]["rolls"]["width"]),
            "inletNx": int(cfg["fem"]["mesh"]["inlet_nx"]),
            "muCheek": float(cfg["fem"]["friction_cheek"]),
            "inletColumnFlux": int(cfg["fem"]["dpc"]["inlet"] == "flux"),
            "face3dFile": str(face),
            "maxStepCuts": int(cfg["fem"]["dpc"]["max_step_cuts"]),
            "cutAfterIterations": int(cfg["fem"]["dpc"]["cut_after_iterations"])}


def elastoplastic_parameters(cfg: Mapping) -> dict:
    """FreeFEM parameters of the elastoplastic model (names as in freefem/fem/plane_strain/
    elastoplastic*.idp), added to :func:`workflow_scripts.fem.plane_strain.fem_parameters`' from
    ``fem.dpc``; ``zInlet`` moves to the inlet face."""
    dpc = cfg["fem"]["dpc"]
    rho_in = float(cfg["fem"]["inlet_relative_density"])
    floor = float(dpc["density_floor"])
    face = inlet_face(cfg, float(dpc["inlet_angle_deg"]))
    return {
        "zInlet": face["zInlet"],
        "dtSpinup": float(dpc["max_local_step"]),
        "nSpinupMax": int(dpc["max_steps"]),
        "spinupTol": float(dpc["steady_tolerance"]),
        "nlMaxIter": int(dpc["max_newton_iterations"]),
        "spinupVtkEvery": int(cfg["fem"]["output"]["spinup_vtk_every"]),   # snapshots of the pseudo-time steps
        "dpcRollCfl": float(dpc["cfl"]),
        # Newton's relative update |du|/|u| (the shared time loops compare lastResidual with nlTol)
        "nlTol": float(dpc["newton_tolerance"]),
        "dpcRollJacobianElastic": float(dpc["jacobian_elastic"]),
        "dpcRollInletMode": INLET_MODES.index(dpc["inlet"]),   # (fem.dpc.inlet: the schema's enum)
        "dpcRollInletPressure": float(dpc["inlet_pressure"]),
        # the return's density floor (materials.dpc.dilatancy_factor): a number, negative = the feed density
        "dpcDensityFloor": rho_in if floor < 0 else floor,
        "dpcFloorFade": float(dpc["floor_fade"]),
        "dpcRollCarryOrder": int(dpc["carry_order"]),
        "dpcRollContact": CONTACT_MODES.index(dpc["contact"]),   # (fem.dpc.contact: the schema's enum)
        # development options (bench/bench_dpc_roll2d.py sets them)
        "dpcRollJacobianCheckStep": 0,
        "dpcRollHardenAbove": 0,
        "dpcRollRestartDir": "",
    }


def run_parameters(cfg: Mapping, nodes: np.ndarray, times: np.ndarray, vz: np.ndarray, period: float,
                   run_dir: str | Path) -> dict:
    """:func:`elastoplastic_parameters` plus ``inletFile``, the feed mapped onto the inlet face
    (:func:`write_face_inlet`) in ``run_dir``."""
    face = write_face_inlet(cfg, nodes, times, vz, period, Path(run_dir) / "inlet_face.txt")
    return {**elastoplastic_parameters(cfg), "inletFile": str(face)}


def elastic_unloading(section: pd.DataFrame, youngs_modulus, poisson_ratio) -> pd.DataFrame:
    """The ribbon's springback: every cell of the gap section unloaded to zero stress (beyond the paper).

    Elasticity is secant, sigma = C(rho_p) : eps_e (workflow_scripts.materials.dpc), and rho =
    rho_p exp(-tr eps_e); zero stress lies inside the DPC surface (the shear line's cohesion d > 0 at
    p = 0), so the unloading is elastic and recovers eps_e = C(rho_p)^-1 sigma in full:
    eps_ii = ((1 + nu) sigma_ii - nu tr sigma) / E (tension positive). Per cell: the relaxed density
    rho exp(tr eps_e) and the thickness stretch exp(-eps_yy) across the ribbon.

    ``section``: columns length [m], rho, rho_plastic, sigma_zz, sigma_yy, sigma_xx, sigma_zy [Pa]
    (freefem/fem/plane_strain/elastoplastic_output.idp, gap_section.csv); ``youngs_modulus``,
    ``poisson_ratio``: functions of the relative density. Returns the section with eps_zz, eps_yy,
    eps_xx, elastic_volume_strain, rho_relaxed and thickness_stretch added.
    """
    out = section.copy()
    rho_p = out["rho_plastic"].to_numpy(float)
    E, nu = np.asarray(youngs_modulus(rho_p), float), np.asarray(poisson_ratio(rho_p), float)
    normal = out[["sigma_zz", "sigma_yy", "sigma_xx"]].to_numpy(float)
    trace = normal.sum(axis=1)
    eps = ((1.0 + nu)[:, None] * normal - (nu * trace)[:, None]) / E[:, None]
    out["eps_zz"], out["eps_yy"], out["eps_xx"] = eps[:, 0], eps[:, 1], eps[:, 2]
    out["elastic_volume_strain"] = eps.sum(axis=1)
    out["rho_relaxed"] = out["rho"] * np.exp(out["elastic_volume_strain"])
    out["thickness_stretch"] = np.exp(-out["eps_yy"])
    return out


def springback_summary(unloaded: pd.DataFrame, gap_width: float) -> dict:
    """Section values of :func:`elastic_unloading`: the relaxed ribbon density (the section's mass
    over its relaxed volume), the relaxed thickness (the integral of the thickness stretch across
    the gap) and its springback over the gap width."""
    length = unloaded["length"].to_numpy(float)
    mass = float(np.sum(unloaded["rho"] * length))
    relaxed_volume = float(np.sum(length * np.exp(-unloaded["elastic_volume_strain"])))
    thickness = float(np.sum(length * unloaded["thickness_stretch"]))
    return {"ribbon_relaxed_density": mass / relaxed_volume,
            "ribbon_relaxed_thickness_m": thickness,
            "ribbon_thickness_springback": thickness / float(gap_width) - 1.0,
            "gap_section_plastic_density": float(np.sum(unloaded["rho_plastic"] * length) / np.sum(length))}


def elastoplastic_summary(info: Mapping, steps, params: Mapping) -> dict:
    """Summary keys of the elastoplastic model beyond the shared ones: the inlet face, the feed
    pressure the flux inlet needed (negative: the face has to pull the powder in, the nip is starved
    at that face), the plastic-density range and the cells whose return needed substeps."""
    rec = steps[steps["phase"] == "record"].iloc[-1]
    return {
        "inlet_face_angle_deg": float(info["roll_entry_angle_deg"]),
        "inlet_face_half_height_m": float(info["inlet_half_height"]),
        "inlet_mode": INLET_MODES[int(params["dpcRollInletMode"])],
        "feed_pressure_Pa": float(info["feed_pressure"]),
        "plastic_density_min": float(rec["plastic_density_min"]),
        "plastic_density_max": float(rec["plastic_density_max"]),
        "plastic_cells": int(rec["plastic_cells"]),
        "substepped_cells": int(rec["substepped_cells"]),
        "density_floor": float(params["dpcDensityFloor"]),
    }
