"""The ``gearatlas`` command line: a thin layer over the Python API.

This module puts the parser together; the subcommands are those of one point and the kernel
(``point``, ``warmup``: :mod:`pipeline._commands_point`), of a sweep (``submit``, ``status``,
``cluster``, ``reclassify``: :mod:`pipeline._commands_sweep`) and of a store (``list``,
``inspect``, ``verify``, ``plot``: :mod:`pipeline._commands_store`).

Every bad input is an :class:`workers.InputError`; the CLI prints its one-line message to
stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import os
import sys

from pipeline import _commands_point, _commands_store, _commands_sweep
from workers import InputError

__all__ = ["main", "build_parser"]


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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gearatlas", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action=_VersionAction, nargs=0,
                        help="show program's version number and exit")
    sub = parser.add_subparsers(dest="command", required=True)

    for commands in (_commands_point, _commands_sweep, _commands_store):
        commands.register(sub)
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
