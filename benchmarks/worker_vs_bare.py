"""Worker against bare: is the kernel slower inside a dask worker than in a plain process?

``scaling.py`` compares the pipeline's throughput with the bare kernel's and finds the tasks' own
time above the bare kernel's for the same chunks. This script asks where that comes from. The
chunks of the scaling sweep (default ``gear6dof``, support_stiffness log 1e8..1e10 (16) x
mesh_frequency 0.3..2.5 (128), chunks 8 x 16, default integration) are computed one after another
by one call of ``all_chunks`` (``workers.run_chunk`` on each chunk, numba warm), alternately in

- a **bare** process (a ``ProcessPoolExecutor`` of one spawned process: no dask, no zarr), and
- a **worker**: the one worker of ``pipeline.run.local_cluster(1)``, the embedded cluster's own
  configuration, the call submitted as one task,

and each call reports its wall time and its thread's CPU time. Two protocols, interleaved
round by round (bare, worker, bare, worker, ...):

1. **the same two processes** in every round (as ``scaling.py`` does: one pool process, one
   warm worker): their ratio, round by round; each round also runs the same chunks through the
   pipeline's layers in that worker: one task per chunk with the results gathered (no store),
   and ``pipeline.run_sweep`` into a new store (scheduler and store writes in this process);
2. **fresh processes** every round (a new pool process and a restarted worker): the ratio of
   each fresh pair.

If dask cost the kernel time, the worker's time would be above the bare one's in both. A ratio
that holds steady within one pair of processes but changes side from pair to pair is the
process's own speed (this machine shows persistent per-process differences of 5-15 %), not dask.

Usage (from the repository root)::

    python benchmarks/worker_vs_bare.py             # about 15 minutes on 2 cores
    python benchmarks/worker_vs_bare.py --smoke     # tiny grid, seconds

Writes ``benchmarks/results/worker_vs_bare.md`` and ``.json`` (see ``_common.py``).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import shutil
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import _common as C  # noqa: E402
from scaling import make_spec  # noqa: E402

from pipeline import SweepSpec, plan_chunks, run_sweep  # noqa: E402

#: (grid shape, chunk shape, Integration overrides) of the sweep (``scaling.make_spec``)
FULL = ((16, 128), (8, 16), {})
SMOKE = ((2, 8), (2, 4), dict(steps_per_period=32, transient_periods=8, sample_periods=16,
                              max_period=4, spectrum_samples_per_period=16, converge=False))


def all_chunks(spec: SweepSpec) -> tuple[float, float]:
    """Task body: run_chunk on every chunk of ``spec`` (``pipeline.plan_chunks``, the
    pipeline's own chunks) in turn, numba warm; (wall seconds, CPU seconds of this thread)."""
    from workers import run_chunk

    varyings = [c.varying() for c in plan_chunks(spec)]
    first = {k: v[:1, :1] for k, v in varyings[0].items()}
    run_chunk(spec.model, spec.resolved_params, first, integration=spec.integration,
              thresholds=spec.thresholds)
    wall, cpu = time.perf_counter(), time.thread_time()
    for v in varyings:
        run_chunk(spec.model, spec.resolved_params, v, integration=spec.integration,
                  thresholds=spec.thresholds)
    return time.perf_counter() - wall, time.thread_time() - cpu


def one_chunk(spec: SweepSpec, varying: dict):
    """Task body: run_chunk on one chunk of ``spec``; (its result, the wall seconds of the
    call)."""
    from workers import run_chunk

    wall = time.perf_counter()
    result = run_chunk(spec.model, spec.resolved_params, varying, integration=spec.integration,
                       thresholds=spec.thresholds)
    return result, time.perf_counter() - wall


def chunk_tasks(client, spec: SweepSpec) -> tuple[float, float]:
    """One task per chunk, all submitted at once, results gathered as they complete (as the
    pipeline does, without the store); (wall seconds, summed in-task seconds)."""
    from distributed import as_completed

    wall = time.perf_counter()
    futures = [client.submit(one_chunk, spec, c.varying(), pure=False)
               for c in plan_chunks(spec)]
    in_task = sum(f.result()[1] for f in as_completed(futures))
    return time.perf_counter() - wall, in_task


def sweep(client, spec: SweepSpec, store: str) -> tuple[float, float]:
    """``spec`` through ``pipeline.run_sweep`` on the client's cluster into the new store
    ``store``; (run_sweep's wall seconds, its client's CPU seconds)."""
    cpu = time.process_time()
    summary = run_sweep(dataclasses.replace(spec, store=store), scheduler=client.scheduler.address,
                        progress=False, report=False)
    if not summary.complete:
        raise RuntimeError(summary.message())
    return summary.seconds, time.process_time() - cpu


def _pool() -> ProcessPoolExecutor:
    return ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))


def _stat(values: list[float]) -> str:
    med, lo, hi = C.median_range(values)
    return f"{med:.3f} ({lo:.3f}-{hi:.3f})"


def main() -> None:
    from distributed import Client

    from pipeline.run import local_cluster

    p = C.parser(__doc__.split("\n")[0])
    p.add_argument("--rounds", type=int, default=4, help="rounds of each protocol (default 4)")
    args = p.parse_args()
    started = time.time()
    if args.wait_quiet:
        C.wait_quiet(args.wait_quiet)
    shape, chunks, integ = SMOKE if args.smoke else FULL
    rounds = 1 if args.smoke else max(1, args.rounds)
    rows: dict[str, list] = {"same": [], "fresh": []}
    steps: list[dict] = []  # per round of the first protocol: the pipeline's layers
    tmp = tempfile.mkdtemp(prefix="gearatlas-wvb-")
    spec = make_spec("worker-vs-bare", os.path.join(tmp, "warm.zarr"), shape, chunks, integ)
    with C.ForeignCPU() as foreign:
        cluster = local_cluster(1)
        client = Client(cluster)
        try:
            pool = _pool()
            try:
                pool.submit(all_chunks, spec).result()  # warm both: imports, numba load
                client.submit(all_chunks, spec, pure=False).result()
                sweep(client, spec, spec.store)
                for r in range(rounds):
                    bare = pool.submit(all_chunks, spec).result()
                    worker = client.submit(all_chunks, spec, pure=False).result()
                    rows["same"].append((bare, worker))
                    tasks = chunk_tasks(client, spec)
                    run = sweep(client, spec, os.path.join(tmp, f"r{r}.zarr"))
                    steps.append({"bare": bare[0], "one_task": worker[0], "tasks": tasks[0],
                                  "tasks_in_task": tasks[1], "sweep": run[0],
                                  "sweep_client_cpu": run[1]})
            finally:
                pool.shutdown()
                shutil.rmtree(tmp, ignore_errors=True)
            for _ in range(rounds):
                client.restart()
                with _pool() as fresh:
                    fresh.submit(all_chunks, spec).result()  # warm, then time
                    bare = fresh.submit(all_chunks, spec).result()
                client.submit(all_chunks, spec, pure=False).result()
                worker = client.submit(all_chunks, spec, pure=False).result()
                rows["fresh"].append((bare, worker))
        finally:
            client.close()
            cluster.close()

    n_points = spec.size
    n_chunks = len(plan_chunks(spec))
    sections, figures = [], {"points": n_points, "chunks": n_chunks, "rounds": rounds}
    titles = {"same": "The same two processes in every round (as scaling.py)",
              "fresh": "Fresh processes every round"}
    for key, pairs in rows.items():
        table = C.md_table(
            ["round", "bare wall (s)", "bare CPU (s)", "worker wall (s)", "worker CPU (s)",
             "worker / bare, wall"],
            [[r + 1, f"{b[0]:.2f}", f"{b[1]:.2f}", f"{w[0]:.2f}", f"{w[1]:.2f}",
              f"{w[0] / b[0]:.3f}"] for r, (b, w) in enumerate(pairs)])
        ratios = [w[0] / b[0] for b, w in pairs]
        cpu_ratios = [w[1] / b[1] for b, w in pairs]
        above = sum(r > 1 for r in ratios)
        verdict = (f"Worker / bare, wall: **{_stat(ratios)}** (median and range of "
                   f"{len(ratios)} rounds; CPU of the computing thread {_stat(cpu_ratios)}); "
                   f"the worker was the slower in {above} of {len(ratios)} rounds.")
        sections.append((titles[key], table + "\n\n" + verdict))
        figures[key] = {"ratios": ratios, "cpu_ratios": cpu_ratios,
                        "median_ratio": C.median_range(ratios)[0],
                        "pairs": [{"bare": list(b), "worker": list(w)} for b, w in pairs]}
    layer_rows = [[r + 1, f"{st['bare']:.2f}", f"{st['one_task']:.2f}",
                   f"{st['tasks']:.2f} ({st['tasks_in_task']:.2f})",
                   f"{st['sweep']:.2f} ({st['sweep_client_cpu']:.2f})",
                   f"{st['one_task'] / st['bare']:.3f}", f"{st['tasks'] / st['one_task']:.3f}",
                   f"{st['sweep'] / st['tasks']:.3f}", f"{st['bare'] / st['sweep']:.3f}"]
                  for r, st in enumerate(steps)]
    layer_table = C.md_table(
        ["round", "bare (s)", "worker, one task (s)", "one task per chunk (in-task)",
         "run_sweep (client CPU)", "one task / bare", "tasks / one task", "sweep / tasks",
         "bare / sweep"], layer_rows)

    def ratio(a: str, b: str) -> str:
        return _stat([st[a] / st[b] for st in steps])

    layer_verdict = (
        f"Median and range of {len(steps)} rounds: the worker's one task / bare "
        f"{ratio('one_task', 'bare')}; one task per chunk / one task {ratio('tasks', 'one_task')}"
        f"; run_sweep (store, scheduler, client) / tasks {ratio('sweep', 'tasks')}; the "
        f"sweep's throughput, bare / run_sweep, **{ratio('bare', 'sweep')}** (scaling.py's "
        "1-worker figure).")
    sections.insert(1, ("The same chunks through each layer of the pipeline, one worker "
                        "(same processes, each round)", layer_table + "\n\n" + layer_verdict))
    figures["layers"] = steps
    notes = [
        f"grid: gear6dof defaults, {shape[0]} x {shape[1]} points in {n_chunks} chunks of "
        f"{chunks[0]} x {chunks[1]}" + (", reduced integration (smoke)" if args.smoke else
                                    ", default integration"),
        "bare: one spawned ProcessPoolExecutor process; worker: pipeline.run.local_cluster(1) "
        "(one single-threaded worker process with CLUSTER_CONFIG); each call warms numba "
        "first, then times its chunks",
        "the two protocols run one after the other, bare and worker alternating within each",
    ]
    C.write_results(args.out, "worker_vs_bare", title="Worker against bare: the kernel in a "
                    "dask worker and in a plain process", sections=sections, notes=notes,
                    figures=figures, started=started, foreign=foreign.as_dict(),
                    smoke=args.smoke)


if __name__ == "__main__":
    main()
