"""Batching: points per second of ``workers.run_chunk`` by chunk size, in process and via dask.

Issue 5: "points per second for chunk sizes 1, 8, 64, 256 (per-task overhead must be
amortised)". The same 256 points of the default ``gear6dof`` model (a 4 x 64 grid of support
stiffness by mesh frequency, flattened) are computed in chunks of 1, 8, 64 and 256 points:

1. in this process, numba warm (the per-call cost of the typed layer: validation, coefficient
   tables, allocation, analysis);
2. through dask: a loopback ``LocalCluster`` with one single-threaded worker process
   (``pipeline.run.local_cluster(1)``), all chunks submitted at once, results gathered as they
   complete. Each task times its own ``run_chunk`` call, so the dask overhead per task is
   (wall time - summed in-task compute) / tasks; a no-op task gives its floor.

Run from the repository root: ``python benchmarks/batching.py`` (about a minute).
"""

from __future__ import annotations

import time

import numpy as np
from _common import (
    ForeignCPU,
    best_of,
    md_table,
    parser,
    wait_quiet,
    warm_worker,
    write_results,
)

import workers

SIZES = (1, 8, 64, 256)
SMOKE_SIZES = (1, 4, 16)


def _points(n0: int, n1: int) -> dict[str, np.ndarray]:
    k, f = np.meshgrid(np.geomspace(1e8, 1e10, n0), np.linspace(0.3, 2.5, n1), indexing="ij")
    return {"support_stiffness": k.ravel(), "mesh_frequency": f.ravel()}


def _chunks(points: dict[str, np.ndarray], size: int) -> list[dict[str, np.ndarray]]:
    n = len(next(iter(points.values())))
    return [{k: v[i:i + size].copy() for k, v in points.items()} for i in range(0, n, size)]


def _timed_chunk(model, params, varying, integration):
    """Task body: run_chunk and the seconds it took inside the worker."""
    import time as _time

    import workers as _workers

    t0 = _time.perf_counter()
    res = _workers.run_chunk(model, params, varying, integration=integration)
    return res, _time.perf_counter() - t0


def _noop(i):
    return i


def in_process(points, sizes, integration, repeats):
    """Seconds to compute all points in chunks of each size, in this process (best of)."""
    out = {}
    for size in sizes:
        chunks = _chunks(points, size)

        def run(chunks=chunks):
            for c in chunks:
                workers.run_chunk("gear6dof", None, c, integration=integration)

        out[size], _ = best_of(repeats, run)
    return out


def through_dask(points, sizes, integration, repeats):
    """Per size: (wall s, summed in-task compute s, tasks) on a one-worker LocalCluster."""
    from distributed import Client, as_completed

    from pipeline.run import local_cluster

    out = {}
    with local_cluster(1) as cluster, Client(cluster) as client:
        client.run(warm_worker, "gear6dof")
        # warm the task path itself (serialisation of the arguments and of a ChunkResult)
        client.submit(_timed_chunk, "gear6dof", None, _chunks(points, 1)[0], integration,
                      pure=False).result()
        for size in sizes:
            chunks = _chunks(points, size)
            best = None
            for _ in range(max(1, repeats)):
                t0 = time.perf_counter()
                futures = [client.submit(_timed_chunk, "gear6dof", None, c, integration,
                                         pure=False) for c in chunks]
                compute = 0.0
                for fut in as_completed(futures):
                    _, seconds = fut.result()
                    compute += seconds
                    fut.release()
                wall = time.perf_counter() - t0
                if best is None or wall < best[0]:
                    best = (wall, compute, len(chunks))
            out[size] = best
        n_noop = 200
        t0 = time.perf_counter()
        futures = [client.submit(_noop, i, pure=False) for i in range(n_noop)]
        client.gather(futures)
        noop = (time.perf_counter() - t0) / n_noop
    return out, noop


def main(argv=None) -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3, help="passes per chunk size (best kept)")
    args = p.parse_args(argv)
    started = time.time()
    busy = wait_quiet(args.wait_quiet) if args.wait_quiet > 0 else None
    if args.smoke:
        sizes, grid, repeats = SMOKE_SIZES, (2, 8), 1
        integration = workers.Integration(steps_per_period=32, transient_periods=8,
                                          sample_periods=16, max_period=4,
                                          spectrum_samples_per_period=16)
    else:
        sizes, grid, repeats = SIZES, (4, 64), max(1, args.repeats)
        # the reduced periods of the previous defaults (256 steps), in one fixed window
        integration = workers.Integration(steps_per_period=256, transient_periods=100,
                                          sample_periods=64, max_period=16, converge=False,
                                          adaptive_transient=False)
    points = _points(*grid)
    n = grid[0] * grid[1]
    with ForeignCPU() as foreign:
        workers.run_chunk("gear6dof", None, _chunks(points, 1)[0], integration=integration)
        local = in_process(points, sizes, integration, repeats)
        remote, noop = through_dask(points, sizes, integration, repeats)

    rows, figures = [], {"points": n, "sizes": list(sizes), "noop_task_ms": 1e3 * noop}
    for size in sizes:
        wall, compute, tasks = remote[size]
        overhead = max(wall - compute, 0.0) / tasks
        rows.append([size, tasks, n / local[size], 1e3 * local[size] / n, n / wall,
                     1e3 * overhead, 100 * (wall - compute) / wall])
        figures[f"chunk_{size}"] = {
            "in_process_points_per_s": n / local[size],
            "dask_points_per_s": n / wall,
            "dask_overhead_ms_per_task": 1e3 * overhead,
        }
    top = max(sizes)
    amort = (n / remote[top][0]) / (n / remote[1][0])
    table = md_table(["chunk size (points)", "tasks", "in process (points/s)",
                      "in process (ms/point)", "dask, 1 worker (points/s)",
                      "dask overhead (ms/task)", "dask overhead (% of wall)"], rows)
    figures["dask_speedup_largest_vs_1"] = amort
    summary = (f"Through dask, chunks of {top} points run {amort:.1f}x as many points per "
               f"second as chunks of 1 point. A no-op dask task costs {1e3 * noop:.2f} ms "
               f"round trip here (submit, schedule, run, gather, {200} at once).")
    notes = [
        f"model gear6dof, default parameters; {n} points = a {grid[0]} x {grid[1]} grid of "
        "support_stiffness (log 1e8..1e10 N/m) x mesh_frequency (0.3..2.5), flattened and cut "
        "into consecutive chunks of each size",
        f"integration: steps_per_period={integration.steps_per_period}, "
        f"transient_periods={integration.transient_periods}, "
        f"sample_periods={integration.sample_periods}, max_period={integration.max_period}, "
        f"lle={integration.lle} (reduced periods; the default is 500 + 256)",
        f"numba warm (one point run first, in the process and on the worker); best of "
        f"{repeats} passes per size",
        "dask: pipeline.run.local_cluster(1) = one worker process with one thread, on "
        "127.0.0.1; all chunks submitted at once; overhead per task = (wall - summed in-task "
        "run_chunk seconds) / tasks",
    ]
    if busy is not None:
        notes.append(f"CPUs {100 * busy:.0f} % busy just before the start")
    write_results(args.out, "batching", title="Batching: throughput vs chunk size",
                  sections=[("Points per second by chunk size", table + "\n\n" + summary)],
                  notes=notes, figures=figures, started=started, foreign=foreign.as_dict(),
                  smoke=args.smoke)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
