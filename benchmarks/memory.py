"""Memory: peak RSS of the client and of each worker for grids of 1e3, 1e4 and 1e5 points.

Issue 5: "peak RSS of the client and of each worker for grids of 1e3, 1e4 and 1e5 points:
flat, not growing with the grid (streamed writes, no gather-all)". Each grid runs in a fresh
Python process (so that one grid's allocations cannot hide another's) that:

1. builds the sweep spec (the cheap ``sdof`` model with tiny settings, the same chunk shape
   for every grid, so the grids differ only in their number of chunks);
2. starts a loopback ``LocalCluster`` of 2 single-threaded workers
   (``pipeline.run.local_cluster(2)``), loads the kernel on them and starts a thread in each
   worker that samples its RSS every 10 ms (psutil);
3. runs ``pipeline.run_sweep`` on it while a thread samples the client's RSS every 10 ms;
4. reports the RSS before the sweep, the sampled peak during it, and ``ru_maxrss``
   (``resource.getrusage``, the kernel's own lifetime peak) of the client and of each worker.

With ``--with-1e6`` it also runs a 1000 x 1000 grid, twice: as is, and with dask's debugging
log of recent messages cut from 1000 to 100 entries, which shows how much of the client's
growth is that (bounded) log.

Run from the repository root: ``python benchmarks/memory.py [--with-1e6]`` (about a minute;
four with the 1e6 grid).

``--planning`` measures instead (into ``memory_planning.md``) what issue 13 asks of big grids:
for grids of 1e4, 1e6 and 1e8 points (up to the 1e4 x 1e4 limit), each in a fresh process,
the time from building the spec to the first chunks stored and the client's peak RSS over it
(spec validation, store creation, lazy chunk planning, the first PLANNING_CHUNKS chunks
computed and written). Planning and first chunks only: the sweep is stopped there.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import ForeignCPU, PeakRSS, md_table, parser, wait_quiet, warm_worker, write_results

MiB = 2.0**20
#: Grids (rows x columns) and their common chunk shape.
GRIDS = ((20, 50), (100, 100), (200, 500))
MILLION = (1000, 1000)  # with --with-1e6
CHUNKS = (20, 50)
SMOKE_GRIDS = ((10, 10), (20, 20))
#: --planning: grids up to the 1e8-point limit, default 16 x 16 chunks, stopped after the first
#: PLANNING_CHUNKS chunks are stored.
PLANNING_GRIDS = ((100, 100), (1000, 1000), (10_000, 10_000))
SMOKE_PLANNING_GRIDS = ((32, 32), (64, 64))
PLANNING_CHUNKS = 4
SMOKE_CHUNKS = (10, 10)
#: dask keeps its last ``distributed.admin.low-level-log-length`` (default 1000) batches of
#: client -> scheduler messages, task arguments included, for debugging; the last run sets it to
#: SHORT_LOG to show that this bounded log is the client's only growth.
LOG_ENV = "DASK_DISTRIBUTED__ADMIN__LOW_LEVEL_LOG_LENGTH"
SHORT_LOG = 100
#: The cheap settings that make the 1e5 case affordable.
TINY = dict(steps_per_period=16, transient_periods=4, sample_periods=16, max_period=4,
            spectrum_samples_per_period=16, lle=True)


def _start_sampler(dask_worker, interval: float = 0.01) -> int:
    """On a worker: start a thread that records the process's peak RSS; returns RSS now."""
    import threading

    import psutil

    proc = psutil.Process()
    state = {"peak": proc.memory_info().rss, "stop": threading.Event()}

    def run():
        while not state["stop"].wait(interval):
            state["peak"] = max(state["peak"], proc.memory_info().rss)

    state["thread"] = threading.Thread(target=run, daemon=True, name="rss-sampler")
    state["thread"].start()
    dask_worker._gearatlas_rss = state
    return state["peak"]


def _stop_sampler(dask_worker) -> dict[str, int]:
    """On a worker: stop the sampler; the sampled peak, ru_maxrss and RSS now (bytes)."""
    import resource as _resource

    import psutil

    state = dask_worker._gearatlas_rss
    state["stop"].set()
    state["thread"].join()
    rss = psutil.Process().memory_info().rss
    return {"peak": max(state["peak"], rss),
            "maxrss": _resource.getrusage(_resource.RUSAGE_SELF).ru_maxrss * 1024,
            "rss": rss}


def run_case(shape: tuple[int, int], chunks: tuple[int, int], result: Path) -> None:
    """One grid, in this (fresh) process; writes its measurements to ``result`` (JSON)."""
    import psutil
    from distributed import Client

    import catalogs  # noqa: F401  (imported by run_sweep; here so that 'before' includes it)
    from pipeline import SweepSpec, run_sweep
    from pipeline.run import local_cluster

    tmp = tempfile.mkdtemp(prefix="gearatlas-mem-")
    try:
        spec = SweepSpec(
            name="memory", model="sdof", store=os.path.join(tmp, "atlas.zarr"), chunks=chunks,
            integration=TINY,
            axes={"load": {"start": 0.02, "stop": 0.5, "num": shape[0]},
                  "mesh_frequency": {"start": 0.3, "stop": 2.5, "num": shape[1]}})
        warm_worker("sdof")
        with local_cluster(2) as cluster, Client(cluster) as client:
            client.wait_for_workers(2)
            client.run(warm_worker, "sdof")
            before_w = client.run(_start_sampler)
            with PeakRSS() as client_rss:
                summary = run_sweep(spec, scheduler=cluster.scheduler_address,
                                    progress=False, report=False)
            after_w = client.run(_stop_sampler)
        if not summary.complete:
            raise RuntimeError(summary.message())
        doc = {
            "shape": list(shape), "points": spec.size, "chunks": summary.chunks_total,
            "seconds": summary.seconds,
            "client": {"before": client_rss.baseline, "peak": client_rss.peak,
                       "maxrss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                       "after": psutil.Process().memory_info().rss},
            "workers": [{"before": before_w[a], **after_w[a]} for a in sorted(after_w)],
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    result.write_text(json.dumps(doc), encoding="utf-8")


def run_planning_case(shape: tuple[int, int], result: Path) -> None:
    """``--planning``: one grid, in this fresh process, until its first chunks are stored."""
    import psutil
    from distributed import Client

    import catalogs  # noqa: F401
    from pipeline import SweepSpec, run_sweep
    from pipeline.run import local_cluster

    tmp = tempfile.mkdtemp(prefix="gearatlas-plan-")
    try:
        warm_worker("sdof")
        with local_cluster(2) as cluster, Client(cluster) as client:
            client.wait_for_workers(2)
            client.run(warm_worker, "sdof")
            marks = {}

            class Stop(Exception):
                pass

            def stop(chunk, summary):
                marks.setdefault("first", time.perf_counter() - t0)
                if summary.chunks_written >= PLANNING_CHUNKS:
                    marks.update(last=time.perf_counter() - t0, total=summary.chunks_total,
                                 submitted=summary.chunks_submitted)
                    raise Stop

            with PeakRSS() as client_rss:
                t0 = time.perf_counter()
                spec = SweepSpec(
                    name="planning", model="sdof", store=os.path.join(tmp, "atlas.zarr"),
                    integration=TINY,
                    axes={"load": {"start": 0.02, "stop": 0.5, "num": shape[0]},
                          "mesh_frequency": {"start": 0.3, "stop": 2.5, "num": shape[1]}})
                marks["spec"] = time.perf_counter() - t0
                try:
                    s = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False,
                                  report=False, _after_write=stop)
                    marks.update(last=time.perf_counter() - t0, total=s.chunks_total,
                                 submitted=s.chunks_submitted)  # fewer chunks than that
                except Stop:
                    pass
        doc = {"shape": list(shape), "points": shape[0] * shape[1], **marks,
               "client": {"before": client_rss.baseline, "peak": client_rss.peak,
                          "after": psutil.Process().memory_info().rss}}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    result.write_text(json.dumps(doc), encoding="utf-8")


def planning(args, started: float) -> int:
    """``--planning``: the table of time to first chunks and client RSS vs grid size."""
    busy = wait_quiet(args.wait_quiet) if args.wait_quiet > 0 else None
    cases = []
    tmp = Path(tempfile.mkdtemp(prefix="gearatlas-plan-"))
    try:
        with ForeignCPU() as foreign:
            for shape in SMOKE_PLANNING_GRIDS if args.smoke else PLANNING_GRIDS:
                out = tmp / f"{shape[0]}x{shape[1]}.json"
                subprocess.run([sys.executable, os.path.abspath(__file__), "--planning-case",
                                f"{shape[0]}x{shape[1]}", "--result", str(out)], check=True,
                               stdout=subprocess.DEVNULL)
                cases.append(json.loads(out.read_text(encoding="utf-8")))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rows = [[f"{c['shape'][0]} x {c['shape'][1]}", c["points"], c["total"], c["spec"],
             c["first"], c["last"], c["client"]["before"] / MiB, c["client"]["peak"] / MiB,
             (c["client"]["peak"] - c["client"]["before"]) / MiB] for c in cases]
    table = md_table(["grid", "points", "chunks", "spec built (s)", "first chunk stored (s)",
                      f"{PLANNING_CHUNKS} chunks stored (s)", "client RSS before (MiB)",
                      "client peak (MiB)", "client growth (MiB)"], rows)
    grow = (cases[-1]["client"]["peak"] - cases[0]["client"]["peak"]) / MiB
    verdict = (f"From {cases[0]['points']} to {cases[-1]['points']} points the client's peak RSS "
               f"over planning and the first {PLANNING_CHUNKS} chunks changes by {grow:+.1f} "
               f"MiB, and the first chunk is stored {cases[-1]['first']:.1f} s after the spec "
               "starts being built: chunks are planned lazily as they are submitted, completion "
               "is a listing of the done markers, nothing of the grid's size is built.")
    notes = ["planning and first chunks only: each sweep is stopped (by run_sweep's test hook) "
             f"once {PLANNING_CHUNKS} chunks are stored; nothing is said here about a whole "
             "1e8-point sweep (~1e8 x 12 ms of kernel at the default settings)",
             "model sdof, settings " + ", ".join(f"{k}={v}" for k, v in TINY.items()) +
             ", default 16 x 16 chunks",
             "each grid in a fresh process with its own 2-worker loopback cluster (the client "
             "process hosts the scheduler); times from the start of building the SweepSpec "
             "(cluster already up); 'before' = RSS just before, 'peak' = max of 10 ms samples"]
    if busy is not None:
        notes.append(f"CPUs {100 * busy:.0f} % busy just before the start")
    write_results(args.out, "memory_planning",
                  title="Memory: planning and first chunks of big grids",
                  sections=[("Time to first chunks and client RSS", table + "\n\n" + verdict)],
                  notes=notes, figures={"cases": cases, "client_peak_growth_mib": grow},
                  started=started, foreign=foreign.as_dict(), smoke=args.smoke)
    return 0


def raw_bytes_per_point() -> int:
    """Uncompressed bytes per stored sdof point at the TINY settings (from the schema)."""
    import numpy as np

    import workers
    from catalogs import VARIABLES
    from catalogs._schema import extra_dim_sizes

    extra = extra_dim_sizes("sdof", workers.Integration(**TINY))
    return sum(np.dtype(v.dtype).itemsize * (extra[v.extra_dim] if v.extra_dim else 1)
               for v in VARIABLES.values())


def dask_log_length() -> int:
    import dask
    import distributed  # noqa: F401  (loads its config defaults)

    return int(dask.config.get("distributed.admin.low-level-log-length"))


def _pair(text: str) -> tuple[int, int]:
    a, b = text.lower().split("x")
    return int(a), int(b)


def main(argv=None) -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--case", type=_pair, metavar="ROWSxCOLS", help=argparse_hidden())
    p.add_argument("--chunks", type=_pair, metavar="ROWSxCOLS", help=argparse_hidden())
    p.add_argument("--result", type=Path, help=argparse_hidden())
    p.add_argument("--planning-case", type=_pair, help=argparse_hidden())
    p.add_argument("--planning", action="store_true",
                   help="instead: time to the first chunks and client RSS of grids up to 1e8 "
                   "points (planning and first chunks only; into memory_planning.md)")
    p.add_argument("--with-1e6", dest="million", action="store_true",
                   help="also a 1000 x 1000 grid, with and without dask's message log cut "
                        f"to {SHORT_LOG} (about 3 more minutes)")
    args = p.parse_args(argv)
    if args.case is not None:  # the child process of one grid
        run_case(args.case, args.chunks, args.result)
        return 0
    if args.planning_case is not None:
        run_planning_case(args.planning_case, args.result)
        return 0
    started = time.time()
    if args.planning:
        return planning(args, started)
    busy = wait_quiet(args.wait_quiet) if args.wait_quiet > 0 else None
    grids, chunks = (SMOKE_GRIDS, SMOKE_CHUNKS) if args.smoke else (GRIDS, CHUNKS)
    cases = []
    tmp = Path(tempfile.mkdtemp(prefix="gearatlas-mem-"))
    try:
        with ForeignCPU() as foreign:
            if args.million and not args.smoke:
                grids = (*grids, MILLION)
            runs = [(shape, None) for shape in grids]
            if args.million and not args.smoke:
                runs.append((MILLION, SHORT_LOG))
            for shape, log_length in runs:
                out = tmp / f"{shape[0]}x{shape[1]}-{log_length}.json"
                cmd = [sys.executable, os.path.abspath(__file__), "--case",
                       f"{shape[0]}x{shape[1]}", "--chunks", f"{chunks[0]}x{chunks[1]}",
                       "--result", str(out)]
                env = dict(os.environ)
                if log_length is not None:
                    env[LOG_ENV] = str(log_length)
                subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
                case = json.loads(out.read_text(encoding="utf-8"))
                case["log_length"] = log_length
                cases.append(case)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    def each(case, key):
        return " / ".join(f"{w[key] / MiB:.0f}" for w in case["workers"])

    rows = []
    for c in cases:
        cl = c["client"]
        label = f"{c['shape'][0]} x {c['shape'][1]}"
        if c["log_length"] is not None:
            label += f" (dask message log {c['log_length']})"
        rows.append([label, c["points"], c["chunks"], c["seconds"], c["points"] / c["seconds"],
                     cl["before"] / MiB, cl["peak"] / MiB, (cl["peak"] - cl["before"]) / MiB,
                     cl["maxrss"] / MiB, each(c, "before"), each(c, "peak")])
    table = md_table(["grid", "points", "chunks", "sweep (s)", "points/s",
                      "client RSS before (MiB)", "client peak in sweep (MiB)",
                      "client growth (MiB)", "client ru_maxrss (MiB)",
                      "worker RSS before (MiB)", "worker peak (MiB)"], rows)
    default_cases = [c for c in cases if c["log_length"] is None]
    first = default_cases[0]
    upto = [c for c in default_cases if c["points"] <= 100_000][-1]

    def growth(c):
        return (c["client"]["peak"] - c["client"]["before"]) / MiB

    def worker_peak(c):
        return max(w["peak"] for w in c["workers"]) / MiB

    grow_client = (upto["client"]["peak"] - first["client"]["peak"]) / MiB
    grow_worker = worker_peak(upto) - worker_peak(first)
    verdict = (
        f"From {first['points']} to {upto['points']} points "
        f"({upto['points'] / first['points']:.0f}x the grid) the client's peak RSS changes by "
        f"{grow_client:+.1f} MiB and the largest worker peak by {grow_worker:+.1f} MiB. "
        "Results are streamed: each chunk is written when it arrives and at most "
        "max_in_flight chunks are held, so memory does not scale with the grid's data "
        f"({upto['points'] * raw_bytes_per_point() / MiB:.1f} MiB raw for {upto['points']} "
        "points at these settings).")
    figures = {"cases": cases, "client_peak_growth_mib": grow_client,
               "worker_peak_growth_mib": grow_worker}
    shorts = [c for c in cases if c["log_length"] is not None]
    if shorts:
        short = shorts[-1]
        full = [c for c in default_cases if c["points"] == short["points"]][-1]
        verdict += (
            f" At {full['points']} points ({full['chunks']} tasks) the client grows by "
            f"{growth(full):+.1f} MiB during the sweep; "
            f"{growth(full) - growth(short):.0f} MiB of it is dask's own debugging log of the "
            f"last {dask_log_length()} client -> scheduler message batches (task arguments "
            "included, `distributed.admin.low-level-log-length`; bounded, it stops growing "
            f"after that many tasks): with the log cut to {SHORT_LOG} "
            f"({LOG_ENV}={SHORT_LOG}, last row) the growth is "
            f"{growth(short):+.1f} MiB. The workers' peaks stay within "
            f"{min(worker_peak(c) for c in cases):.0f}..{max(worker_peak(c) for c in cases):.0f}"
            " MiB throughout.")
        figures["client_growth_mib"] = growth(full)
        figures["client_growth_short_log_mib"] = growth(short)
    notes = [
        "model sdof (the single-DOF gear oscillator) with tiny settings to make 1e5 points "
        "affordable: " + ", ".join(f"{k}={v}" for k, v in TINY.items()),
        "axes load (0.02..0.5) x mesh_frequency (0.3..2.5); every grid has the same chunk "
        f"shape {chunks[0]} x {chunks[1]} ({chunks[0] * chunks[1]} points per task), so it "
        "differs only in its number of chunks",
        "each grid in a fresh process with its own 2-worker loopback cluster; run_sweep with "
        "its default max_in_flight (2 x worker threads = 4 chunks)",
        "'before' = RSS after start-up, imports (catalogs, zarr, xarray) and kernel warm-up, "
        "just before run_sweep; 'peak' = "
        "maximum of 10 ms psutil samples during the sweep; client ru_maxrss = lifetime peak "
        "from getrusage; worker figures are 'worker 1 / worker 2'",
        "a worker's own ru_maxrss is not shown: on Linux a process started by fork/vfork + "
        "exec (multiprocessing spawn) inherits its parent's high-water mark, so it reports "
        "the client's RSS at spawn time, not the worker's",
        "the client process also hosts the dask scheduler (LocalCluster)",
    ]
    if busy is not None:
        notes.append(f"CPUs {100 * busy:.0f} % busy just before the start")
    write_results(args.out, "memory", title="Memory: peak RSS vs grid size",
                  sections=[("Peak RSS", table + "\n\n" + verdict)], notes=notes,
                  figures=figures, started=started, foreign=foreign.as_dict(),
                  smoke=args.smoke)
    return 0


def argparse_hidden():
    import argparse

    return argparse.SUPPRESS


if __name__ == "__main__":
    raise SystemExit(main())
