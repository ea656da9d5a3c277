"""The ``gearatlas`` command line: a thin layer over the Python API.

Every bad input is an :class:`workers.InputError`; the CLI prints its one-line message to
stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys

from catalogs import _commands as catalogs_commands
from pipeline import _commands as pipeline_commands
from workers import InputError

__all__ = ["main", "build_parser"]


def _parse_sets(items: list[str] | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--set {item!r} is not NAME=VALUE; write e.g. --set friction=0.1")
        out[name.strip()] = value.strip()
    return out


def _cmd_point(args: argparse.Namespace) -> int:
    from workers import run_point, split_settings

    params, integration, thresholds = split_settings(_parse_sets(args.set))
    result = run_point(args.model, params, integration=integration, thresholds=thresholds,
                       trajectory=bool(args.plot))
    if args.plot:
        from catalogs import plot_point

        plot_point(result, args.plot)
    if args.json:
        print(json.dumps(result.as_json()))
    else:
        print(result.summary())
        if args.plot:
            print(f"figure written to {args.plot}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gearatlas", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("point", help="integrate and classify one grid point")
    p.add_argument("--model", default="gear6dof", choices=["gear6dof", "sdof"])
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="a model parameter or integration setting (repeatable); "
                   "lists comma-separated")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write time history, phase portrait, Poincare "
                   "map and spectrum to FILE (.png or .svg)")
    p.set_defaults(func=_cmd_point)

    # submit, status, cluster (pipeline) and list, inspect, plot (catalogs)
    pipeline_commands.register(sub)
    catalogs_commands.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"gearatlas: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
