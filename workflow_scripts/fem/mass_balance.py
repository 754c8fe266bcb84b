"""Rule fem_mass_balance: the a-priori mass balance of the FEM feed (docs/method.md §6).

Refuses, before any FEM job, a feed the rolls cannot take or that starves them
(:func:`workflow_scripts.fem.balance.check_feed`); writes the balance as JSON.

Standalone::

    python -m workflow_scripts.fem.mass_balance --scene uniform-feed \
        --inlet results/uniform-feed/inlet/inlet_velocity.txt --out balance.json
"""
import argparse
import json
import sys

from workflow_scripts.common.atomic import write_json_atomic
from workflow_scripts.common.entry import run_stage
from workflow_scripts.fem.balance import FeedRejected, check_inlet_file


def main(argv: list[str] | None = None) -> int:
    from workflow_scripts.common.validation import load_validated_or_exit

    ap = argparse.ArgumentParser(description="A-priori mass balance of the FEM feed")
    ap.add_argument("--scene", action="append", default=[], help="scene name or overlay YAML (repeatable)")
    ap.add_argument("--inlet", required=True, help="inlet_velocity.txt")
    ap.add_argument("--out", help="write the balance as JSON here")
    args = ap.parse_args(argv)
    cfg = load_validated_or_exit(*args.scene)
    try:
        result = check_inlet_file(cfg, args.inlet)
    except FeedRejected as exc:
        print(exc, file=sys.stderr)
        return 2
    if args.out:
        write_json_atomic(args.out, result)
    print(json.dumps(result, indent=2))
    return 0


def from_snakemake(smk) -> None:
    result = check_inlet_file(smk.config, smk.input[0])   # FeedRejected stops the DAG here
    print(json.dumps(result, indent=2))
    write_json_atomic(smk.output[0], result)


if __name__ == "__main__":
    run_stage(globals(), from_snakemake, main)
