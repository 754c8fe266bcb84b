"""Rule feed_inlet: the FEM inlet velocity file every FEM run reads (docs/method.md §5, §8).

``feed.source = dem``: the regrid stage's file, re-validated on the way through (shape, NaN);
``uniform | analytic | file``: made here from the config, no DEM.

Standalone::

    python -m workflow_scripts.feed.inlet --scene uniform-feed --out inlet_velocity.txt
"""
import argparse
import json
from pathlib import Path

from workflow_scripts.common.entry import run_stage
from workflow_scripts.feed.inlet_field import (
    make_feed,
    read_inlet_velocity,
    write_inlet_velocity,
)


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.validation import load_validated_or_exit

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", action="append", default=[], help="scene name or overlay YAML (repeatable)")
    ap.add_argument("--out", required=True, help="output inlet_velocity.txt")
    args = ap.parse_args(argv)
    cfg = load_validated_or_exit(*args.scene)
    nodes, times, vz, period, meta = make_feed(cfg)
    write_inlet_velocity(args.out, nodes, times, vz, period, meta)
    print(f"wrote {args.out}: {len(times)} phases x {len(nodes)} nodes, period {period:g} s")
    return 0


def from_snakemake(smk) -> None:
    if smk.config["feed"]["source"] == "dem":
        nodes, times, vz, period = read_inlet_velocity(smk.input[0])
        meta_path = Path(smk.input[0]).with_suffix(".json")
        meta = json.loads(meta_path.read_text()) if meta_path.exists() else {"source": "dem"}
    else:
        nodes, times, vz, period, meta = make_feed(smk.config)
    write_inlet_velocity(smk.output[0], nodes, times, vz, period, meta)
    print(f"wrote {smk.output[0]}: {len(times)} phases x {len(nodes)} nodes")


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
