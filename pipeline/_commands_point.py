"""The subcommands of one point and of the kernel: ``point`` and ``warmup`` (what they print,
over :func:`workers.run_point`, :func:`workers.plot_point` and :func:`workers.warmup`)."""

from __future__ import annotations

import argparse
import dataclasses
import json

from ._settings_text import parse_sets, settings_from_text

__all__ = ["register", "point_help_epilog"]


def _cmd_point(args: argparse.Namespace) -> int:
    from workers import resolve_parameters

    params, integration, thresholds = settings_from_text(
        parse_sets(args.set, example="friction=0.1"))
    params = resolve_parameters(args.model, params)  # bad input fails here, before numpy and numba
    from workers import run_point

    result = run_point(args.model, params, integration=integration, thresholds=thresholds,
                       trajectory=bool(args.plot))
    if args.plot:
        from workers import plot_point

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


def register(subparsers) -> None:
    """Add ``point`` and ``warmup`` to the ``gearatlas`` parser."""
    p = subparsers.add_parser("point", help="integrate and classify one grid point",
                              description="Integrate and classify one point of a model, print "
                              "its dimensionless groups and result.", epilog=point_help_epilog(),
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", default="gear6dof", choices=["gear6dof", "sdof"])
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="a model parameter or integration setting (repeatable); "
                   "lists comma-separated")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write time history, phase portrait, Poincare "
                   "map and spectrum to FILE (.png, .svg or .pdf)")
    p.set_defaults(func=_cmd_point)

    p = subparsers.add_parser("warmup", help="compile the kernel now (once per machine)",
                              description="Compile (or load) everything a sweep needs into "
                              "numba's cache (NUMBA_CACHE_DIR, or __pycache__ beside the "
                              "sources), so that the first sweep on this machine starts at once; "
                              "processes sharing the cache compile once.")
    p.set_defaults(func=_cmd_warmup)
