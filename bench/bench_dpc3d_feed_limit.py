"""Feed-limit sweep of the 3-D elastoplastic FEM (fem.dimension 3, fem.model dpc): uniform feeds
whose a-priori mass balance asks a gap relative density ``--densities`` at each roll gap
``--gaps``, on each mesh ``--mesh`` (the uniform-feed-dpc3d scene otherwise: cheek and roll
friction 0.4, column-flux inlet, no prefill of the nip).

The barotropic 3-D model limit-cycles above a feed of about 0.08 of the roll surface speed
(docs/decisions.md, "3-D feed limit"); this bench asks whether the elastoplastic model settles
where that one does not. A case *settles* when the pseudo-time spin-up meets its steady criteria
within fem.dpc.max_steps with mass in = out within 1 %. The gap density is reported against the
balance's, not judged: with the traction-free exit the ribbon leaves about 2 % faster than the roll
surface (forward slip), so the gap density sits about 2 % under the balance with the mass balanced
(docs/decisions.md, "Elastoplastic DPC in the roll FEM").

    python bench/bench_dpc3d_feed_limit.py                        # 0.5 0.7 0.85 x 2 and 3.5 mm, fill rule
    python bench/bench_dpc3d_feed_limit.py --inlet-face fixed     # the fixed 12.5-degree face (fem.dpc.inlet_angle_deg)
    python bench/bench_dpc3d_feed_limit.py --mesh 9 12 5 --mesh 13 18 7     # and the next finer mesh

The feed speed over the 6 cm chamber section for a gap density rho_gap is
rho_gap v_roll g w_R / (rho_in w_chamber^2) (workflow_scripts.fem.balance.gap_density_required
inverted). Writes feed_limit.csv and feed_limit.md under --out, and each run's stage outputs.
"""
import argparse
import json
import sys
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from bench_dpc3d import run3d  # noqa: E402

from workflow_scripts.common.config import load_config  # noqa: E402
from workflow_scripts.common.validation import validate_config  # noqa: E402
from workflow_scripts.fem.balance import roll_surface_speed  # noqa: E402

SCENE = "uniform-feed-dpc3d"
MASS_TOLERANCE = 0.01   # -, mass in = out (the plane-strain test's 1 %)


def feed_velocity(cfg: dict, gap_density: float, gap: float) -> float:
    """Uniform axial feed speed [m/s] over the chamber section whose a-priori balance asks
    ``gap_density`` at roll gap ``gap`` [m]: rho_gap v_roll g w_R / (rho_in w_chamber^2)."""
    rolls = cfg["geometry"]["rolls"]
    v_roll = roll_surface_speed(float(cfg["operation"]["roll_rpm"]), float(rolls["diameter"]))
    side = float(cfg["geometry"]["chamber"]["side"])
    return gap_density * v_roll * gap * float(rolls["width"]) / (float(cfg["fem"]["inlet_relative_density"]) * side ** 2)


def case_config(mesh: tuple[int, int, int], gap_density: float, gap: float, max_steps: int,
                inlet_face: str = "fixed") -> dict:
    """The scene's config with roll gap ``gap`` [m], the feed for ``gap_density``, ``mesh``
    (inlet_ny, n_axial, inlet_nx) and the inlet face's rule ``inlet_face`` (fem.dpc.inlet_face)."""
    ny, na, nx = mesh
    cfg = load_config(SCENE, {
        "scene": "bench-dpc3d-feed-limit", "geometry": {"rolls": {"gap": gap}},
        "fem": {"mesh": {"inlet_ny": ny, "n_axial": na, "inlet_nx": nx}, "output": {"vtk_every": 0},
                "dpc": {"max_steps": max_steps, "inlet_face": inlet_face}}})
    cfg["feed"]["uniform_velocity"] = feed_velocity(cfg, gap_density, gap)
    return validate_config(cfg)


def settles(row: dict) -> bool:
    """The case's verdict (see the module doc)."""
    return bool(row.get("spinup_converged")) and abs(row["mass_relative_difference"]) <= MASS_TOLERANCE


COLUMNS = ("mesh", "gap_mm", "inlet_face_angle_deg", "gap_density_asked", "gap_density", "mass_relative_difference",
           "spinup_steps", "cut_steps", "feed_pressure_kPa", "plastic_density_min", "gap_pressure_MPa",
           "peak_pressure_MPa", "roll_force_kN_per_m", "wall_seconds", "settles")


def case_name(mesh: tuple[int, int, int], gap: float, gap_density: float, inlet_face: str) -> str:
    return f"{inlet_face}_m{mesh[0]}x{mesh[1]}x{mesh[2]}_g{gap * 1e3:g}mm_rho{gap_density:g}"


def case_row(case_dir: Path, mesh: tuple[int, int, int], gap: float, gap_density: float) -> dict:
    """A table row from a finished case's stage summary (``case_dir``/fem/summary.json); a case whose
    stage stopped before writing it gets the verdict False and no numbers."""
    row = {"case": case_dir.name, "mesh": "x".join(map(str, mesh)), "gap_mm": gap * 1e3, "gap_density_asked": gap_density}
    path = case_dir / "fem" / "summary.json"
    if not path.exists():
        return {**row, "settles": False}
    s = json.loads(path.read_text())
    row.update({k: s.get(k) for k in ("inlet_face_angle_deg", "gap_density", "gap_density_mass_balance",
                                      "mass_relative_difference", "spinup_steps", "spinup_converged", "cut_steps",
                                      "plastic_density_min", "wall_seconds")})
    row.update({"feed_pressure_kPa": s["feed_pressure_Pa"] * 1e-3, "gap_pressure_MPa": s["gap_pressure_Pa"] * 1e-6,
                "peak_pressure_MPa": s["peak_pressure_Pa"] * 1e-6,
                "roll_force_kN_per_m": s["roll_force_per_width_N_per_m"] * 1e-3})
    row["settles"] = settles(row)
    return row


def markdown(table: pd.DataFrame) -> str:
    cols = [c for c in COLUMNS if c in table]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in table[cols].iterrows():
        lines.append("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO / "results" / "bench" / "dpc3d_feed_limit")
    ap.add_argument("--mesh", type=int, nargs=3, action="append", metavar=("INLET_NY", "N_AXIAL", "INLET_NX"),
                    help="section nodes across the gap, roll-arc segments, vertices across the width (repeatable; "
                         "default: the scene's 9 12 5)")
    ap.add_argument("--densities", type=float, nargs="+", default=(0.5, 0.7, 0.85), help="gap densities asked")
    ap.add_argument("--gaps", type=float, nargs="+", default=(0.002, 0.0035), help="roll gaps [m]")
    ap.add_argument("--max-steps", type=int, default=3000, help="fem.dpc.max_steps of the spin-up")
    ap.add_argument("--inlet-face", choices=("fixed", "fill"), default="fill",
                    help="fem.dpc.inlet_face: the fixed 12.5-degree face (fem.dpc.inlet_angle_deg), or the face at the feed's fill angle")
    ap.add_argument("--tabulate", action="store_true", help="only rebuild the tables from the finished cases under --out")
    a = ap.parse_args(argv)
    meshes = [tuple(m) for m in (a.mesh or [(9, 12, 5)])]
    rows = []
    a.out.mkdir(parents=True, exist_ok=True)
    for mesh in meshes:
        for gap in a.gaps:
            for rho in a.densities:
                case_dir = a.out / case_name(mesh, gap, rho, a.inlet_face)
                if not a.tabulate:
                    print(f"[feed limit] {case_dir.name}", flush=True)
                    try:
                        run3d(case_dir, case_config(mesh, rho, gap, a.max_steps, a.inlet_face))
                    except Exception as exc:   # a stopped case is a result of the sweep, not its end
                        print(f"[feed limit] {case_dir.name} stopped: {exc}", flush=True)
                rows.append(case_row(case_dir, mesh, gap, rho))
                print(f"[feed limit] {case_dir.name}: {rows[-1]}", flush=True)
                table = pd.DataFrame(rows)   # written after every case: a long sweep keeps what it has
                table.to_csv(a.out / "feed_limit.csv", index=False)
                (a.out / "feed_limit.md").write_text(markdown(table))
    print(markdown(pd.DataFrame(rows)))
    return 0 if all(r["settles"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
