"""The subcommands of a sweep: ``submit``, ``status``, ``cluster`` and ``reclassify``."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from workers import InputError

from ._cores import default_workers
from ._settings_text import parse_sets

__all__ = ["register"]


def _add_run_options(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="worker processes of the embedded local cluster (default: one per "
                       f"core, here {default_workers()})")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="use an existing dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--store", metavar="PATH",
                   help="zarr store to write (overrides the spec's store; relative to here)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing sweep of the same name made from a different spec")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--max-in-flight", type=int, metavar="N",
                   help="chunks submitted but not yet stored (default 2 x worker threads)")
    p.add_argument("--no-verify", action="store_true",
                   help="trust the stored chunks' done markers instead of reading every stored "
                   "chunk back first (a faster resume of a huge store; damaged chunks are then "
                   "not repaired)")


def _run(spec, args: argparse.Namespace) -> int:
    from .run import run_sweep

    try:
        summary = run_sweep(spec, workers=args.workers, scheduler=args.scheduler,
                            overwrite=args.overwrite, progress=not args.no_progress,
                            max_in_flight=args.max_in_flight, verify=not args.no_verify)
    except KeyboardInterrupt:
        print(f"gearatlas: interrupted; the chunks already stored in {spec.store} are kept: "
              "run the same command again to compute the rest", file=sys.stderr)
        return 130
    except RuntimeError as exc:  # a chunk failed on the cluster after its retries
        print(f"gearatlas: error: {exc}", file=sys.stderr)
        return 1
    return 0 if summary.complete else 1


def _cmd_submit(args: argparse.Namespace) -> int:
    from .spec import load_spec

    return _run(load_spec(args.spec, store=args.store), args)


def _cmd_status(args: argparse.Namespace) -> int:
    from catalogs import REPAIR_HINT, counts_robust, list_sweeps  # zarr only: starts at once
    from workers import REGIMES

    sweeps = list_sweeps(args.store)
    rows = [dict(s) for s in sweeps]
    if args.sweep is not None:
        names = [r["name"] for r in rows]
        if args.sweep not in names:
            raise InputError(f"--sweep {args.sweep!r} is not in {args.store!r}; its sweeps are: "
                             f"{', '.join(names) or '(none)'}")
        rows = [r for r in rows if r["name"] == args.sweep]
    if not rows:
        print(f"{args.store}: no sweeps")
        return 0
    damaged = 0
    for row in rows:
        name = row["name"]
        if row["chunks_total"] is None:  # the sweep cannot be read: list_sweeps says why
            damaged += 1
            print(f"{name}: cannot be read: {row['note']}")
            continue
        done, total = int(row["chunks_done"]), int(row["chunks_total"])
        try:
            counts, found = counts_robust(args.store, name, "regime")
        except Exception as exc:  # e.g. its metadata is damaged
            damaged += 1
            print(f"{name}: regime cannot be read ({type(exc).__name__}: "
                  f"{' '.join(str(exc).split())[:160]}); rerun its spec with `gearatlas submit "
                  "SPEC.toml --overwrite`")
            continue
        shown = ", ".join(f"{k} {int(counts.get(k, 0))}" for k in REGIMES)
        missing = int(counts.get("not_computed", 0))
        state = "complete" if done == total else f"{total - done} chunks missing"
        print(f"{name}: {done}/{total} chunks ({state}); regimes: {shown}; "
              f"not computed: {missing} points")
        if found:
            damaged += 1
            print(f"  DAMAGED: {len(found)} regime chunks cannot be read or are incomplete "
                  "(their points count as not computed):")
            for d in found:
                print(f"  {d.describe()}")
    if damaged:
        print(f"repair: {REPAIR_HINT.format(store=args.store)}")
        return 1
    return 0


def _cmd_cluster(args: argparse.Namespace) -> int:
    from distributed import Client

    from .run import local_cluster

    if args.workers < 1:
        raise InputError(f"--workers {args.workers!r} must be a positive integer, e.g. "
                         "--workers 2")
    if not 0 <= args.port < 65536:
        raise InputError(f"--port {args.port!r} is not a port; give 0..65535 (0: any free one)")
    dashboard = args.dashboard_address or f"{args.host}:0"
    cluster = local_cluster(args.workers, host=args.host, scheduler_port=args.port,
                            dashboard_address=dashboard)
    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        with Client(cluster) as client:
            n = len(client.scheduler_info()["workers"])
        print(f"scheduler: {cluster.scheduler_address}", flush=True)
        print(f"dashboard: {cluster.dashboard_link}", flush=True)
        print(f"workers:   {n} processes, 1 thread each", flush=True)
        print(f"use it:    gearatlas submit SPEC.toml --scheduler {cluster.scheduler_address}",
              flush=True)
        print("press Ctrl-C to stop", flush=True)
        try:
            while not stop.wait(0.5):
                pass
        except KeyboardInterrupt:
            pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        cluster.close()
    print("cluster stopped", flush=True)
    return 0


def _cmd_reclassify(args: argparse.Namespace) -> int:
    import catalogs

    from ._reclassify import reclassify

    changes = parse_sets(args.set, example="lle_zero_tolerance=0.01")
    if not changes:
        raise InputError("reclassify needs at least one --set NAME=VALUE, e.g. --set "
                         "lle_zero_tolerance=0.01")
    out = reclassify(args.store, args.sweep, changes, dry_run=args.dry_run)
    what = ", ".join(f"{k} {a!r} -> {b!r}" for k, (a, b) in out["changed"].items())
    if not what:
        print(f"sweep {args.sweep!r}: the thresholds are already {changes}; nothing to do")
        return 0
    verb = "would relabel" if args.dry_run else "relabelled"
    print(f"sweep {args.sweep!r}: {what}; {verb} {out['points_relabelled']} points in "
          f"{out['chunks']} stored chunks")
    if not args.dry_run:
        counts = catalogs.regime_counts(catalogs.open_sweep(args.store, args.sweep))
        print("regimes: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
        print(f"its spec now has these thresholds (fingerprint {out['fingerprint'][:12]}...): "
              "submit a spec with the same values to resume or extend it")
    return 0


def register(subparsers) -> None:
    """Add ``submit``, ``status``, ``cluster`` and ``reclassify`` to the ``gearatlas``
    parser."""
    p = subparsers.add_parser("submit", help="compute a sweep (only the chunks not yet stored)",
                              description="Compute the sweep of a TOML spec into its zarr store: "
                              "resumes an interrupted sweep, refuses a different spec under an "
                              "existing name unless --overwrite. Before computing it reads back "
                              "every stored chunk (as `gearatlas verify` does) and recomputes the "
                              "damaged ones (undecodable, checksum mismatch, marked done but "
                              "incomplete) with the missing ones, so the result equals a clean "
                              "run; --no-verify skips that check.")
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec")
    _add_run_options(p)
    p.set_defaults(func=_cmd_submit)

    p = subparsers.add_parser("status", help="chunks done / total and regime counts of sweeps")
    p.add_argument("store", metavar="STORE", help="the zarr store")
    p.add_argument("--sweep", metavar="NAME", help="only this sweep")
    p.set_defaults(func=_cmd_status)

    p = subparsers.add_parser("cluster", help="run a local dask cluster for other terminals",
                              description="Start a dask scheduler and worker processes (one "
                              "thread each), print the scheduler address and run until Ctrl-C.")
    p.add_argument("--workers", type=int, default=default_workers(), metavar="N",
                   help=f"worker processes (default: one per core, here {default_workers()})")
    p.add_argument("--host", default="127.0.0.1",
                   help="interface to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8786, help="scheduler port (default 8786; 0: any)")
    p.add_argument("--dashboard-address", metavar="HOST:PORT",
                   help="dashboard/HTTP address (default HOST:0, a free port)")
    p.set_defaults(func=_cmd_cluster)

    p = subparsers.add_parser(
        "reclassify", help="re-label a stored sweep with new classifier thresholds",
        description="Re-apply classifier thresholds to a stored sweep from its stored metrics, "
        "without recomputing: lle_zero_tolerance, lle_sigmas, marginal_sigmas, "
        "marginal_wide_error (sweeps with converge = false), jump_threshold, "
        "coexistence_tolerance. Writes the new regime and status, then the new thresholds "
        "and fingerprint, so that the spec with the new values resumes the sweep. "
        "Interrupted, rerun the same command to complete it.")
    p.add_argument("store", metavar="STORE", help="the zarr store")
    p.add_argument("--sweep", required=True, metavar="NAME", help="the sweep")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="a new threshold value (repeatable)")
    p.add_argument("--dry-run", action="store_true", help="only count what would change")
    p.set_defaults(func=_cmd_reclassify)
