"""The ``gearatlas`` command line: a thin layer over the Python API.

Every bad input is an :class:`workers.InputError`; the CLI prints its one-line message to
stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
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
    from workers import resolve_parameters, split_settings

    params, integration, thresholds = split_settings(_parse_sets(args.set))
    resolve_parameters(args.model, params)  # bad input fails here, before numpy and numba
    from workers import run_point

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


def _cmd_warmup(args: argparse.Namespace) -> int:
    from workers import warmup

    done = warmup()
    if done["compiled"]:
        print(f"compiled the kernel in {done['seconds']:.1f} s into {done['cache_dir']}")
    else:
        print(f"the kernel is already compiled in {done['cache_dir']} (loaded in "
              f"{done['seconds']:.1f} s)")
    return 0


def _version() -> str:
    import importlib.metadata

    try:
        return importlib.metadata.version("gearatlas")
    except importlib.metadata.PackageNotFoundError:  # run from a source tree, not installed
        return "unknown (not installed)"


class _VersionAction(argparse.Action):
    """``--version``, reading the installed version only when asked (importlib.metadata costs
    the other commands' start-up)."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"gearatlas {_version()}")
        parser.exit()


def _shown(value) -> str:
    if isinstance(value, tuple):
        return ",".join(_shown(v) for v in value) or '""'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def point_help_epilog() -> str:
    """The parameters and settings that ``point --set`` takes, with units and defaults."""
    from workers import MODELS, PARAMETERS, Integration, Thresholds

    lines = ["model parameters (--set NAME=VALUE; lists comma-separated), default and unit:"]
    settings = [f.name for cls in (Integration, Thresholds) for f in dataclasses.fields(cls)]
    width = max(len(n) for n in [*PARAMETERS, *settings])
    for name, info in PARAMETERS.items():
        models = "" if set(info.models) == set(MODELS) else f"  [{', '.join(info.models)}]"
        unit = info.unit or "-"
        lines.append(f"  {name:<{width}}  {_shown(info.default):<12} {unit:<14}"
                     f"{info.description}{models}")
    for title, cls in (("integration settings", Integration),
                       ("classifier thresholds", Thresholds)):
        lines += ["", f"{title} (--set NAME=VALUE), default and type:"]
        for f in dataclasses.fields(cls):
            lines.append(f"  {f.name:<{width}}  {_shown(f.default):<12} {f.type}")
    lines += ["", "Dimensionless quantities use the half-backlash b as length and 1/omega_n as "
              "time scale; docs/model.md and docs/spec.md describe every entry."]
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gearatlas", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action=_VersionAction, nargs=0,
                        help="show program's version number and exit")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("point", help="integrate and classify one grid point",
                       description="Integrate and classify one point of a model, print its "
                       "dimensionless groups and result.", epilog=point_help_epilog(),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", default="gear6dof", choices=["gear6dof", "sdof"])
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="a model parameter or integration setting (repeatable); "
                   "lists comma-separated")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write time history, phase portrait, Poincare "
                   "map and spectrum to FILE (.png, .svg or .pdf)")
    p.set_defaults(func=_cmd_point)

    p = sub.add_parser("warmup", help="compile the kernel now (once per machine)",
                       description="Compile (or load) everything a sweep needs into numba's "
                       "cache (NUMBA_CACHE_DIR, or __pycache__ beside the sources), so that "
                       "the first sweep on this machine starts at once; processes sharing the "
                       "cache compile once.")
    p.set_defaults(func=_cmd_warmup)

    # submit, status, cluster (pipeline) and list, inspect, plot (catalogs)
    pipeline_commands.register(sub)
    catalogs_commands.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        try:
            status = int(args.func(args) or 0)
        except InputError as exc:
            print(f"gearatlas: error: {exc}", file=sys.stderr)
            status = 2
        sys.stdout.flush()  # here, so that a closed pipe is caught below, not at exit
        return status
    except BrokenPipeError:
        # The reader went away (`gearatlas point | head -1`): not an error of ours. Point
        # stdout at /dev/null so that the interpreter's final flush does not complain.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a command killed by the pipe


if __name__ == "__main__":
    sys.exit(main())
