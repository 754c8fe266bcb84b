"""Rule materials_die_freefem: the closed-die case in FreeFEM (freefem/materials/die_compaction.edp).

Runs the FreeFEM return map (freefem/common/dpc_return.idp) along a closed-die path with the material of
fem.material; the materials_report rule compares it with the Python reference.

Standalone::

    python -m workflow_scripts.materials.die_freefem --scene ci --out results/ci/materials
"""
import argparse
from pathlib import Path

from workflow_scripts.common.entry import run_stage
from workflow_scripts.common.validation import load_validated_or_exit
from workflow_scripts.materials import dpc
from workflow_scripts.materials.die import die_settings, material_path, run_die_freefem


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="FreeFEM closed-die case of the DPC material")
    ap.add_argument("--scene", default=None, help="scene overlay (name or YAML); default: base config")
    ap.add_argument("--out", required=True, help="output folder (results/<scene>/materials)")
    ap.add_argument("--log", default=None)
    args = ap.parse_args(argv)
    cfg = load_validated_or_exit(*([args.scene] if args.scene else []))
    mat = dpc.load_material(material_path(cfg))
    run_die_freefem(mat, die_settings(cfg), Path(args.out) / "die_freefem.csv", log=args.log, cfg=cfg)
    return 0


def from_snakemake(smk) -> None:
    mat = dpc.load_material(material_path(smk.config))
    run_die_freefem(mat, die_settings(smk.config), smk.output.table, log=smk.log[0],
                    workdir=Path(smk.output.table).parent / "freefem_die", cfg=smk.config)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main, redirect_log=False)
