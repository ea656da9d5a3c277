"""Scaling: the same sweep on 1 and 2 workers through the pipeline, against the bare kernel.

Issue 5: "the same sweep on 1 and 2 workers: speed-up >= 1.8x; end-to-end sweep throughput
(dask + zarr included) >= 90% of the workers x single-core kernel throughput". Measured side by
side in one run, interleaved (every configuration once per round, several rounds; the tables
keep the best of each, and the verdict also gives every ratio round by round, from the runs of
one round, as the median and range over the rounds), for two sweeps of the default
``gear6dof`` model: one at the default integration settings, what a user runs (the scaling
sweep proper; it also gives the per-point cost and the store size that the README's
1000 x 1000 arithmetic uses), and one with reduced periods, whose points cost a quarter as
much, so that the per-task work of dask and zarr weighs four times more:

- kernel: ``workers.run_chunk`` on the sweep's own chunks, one after another in one bare
  process (numba warm, no dask, no zarr, the other core idle): the single-core kernel
  throughput. Not in this process, which hosts the benchmark's two warm clusters' schedulers
  and nannies;
- kernel pair: the same chunks split over two bare processes (no dask, no zarr): what this
  machine's two cores give at best;
- N workers: ``pipeline.run_sweep`` into a fresh zarr store in a temporary directory, on a
  loopback ``LocalCluster`` of N single-threaded worker processes started (and warmed) before
  the clock starts, passed by ``scheduler=``. The time is ``run_sweep``'s own wall time: lock,
  store creation, submission, streaming every result into the store;
- cold (reduced sweep only, once): ``run_sweep(workers=N)`` as ``gearatlas submit --workers N``
  does, cluster start-up and worker warm-up included.

Run from the repository root: ``python benchmarks/scaling.py`` (a few minutes).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time

import numpy as np
from _common import (
    ForeignCPU,
    md_table,
    median_range,
    parser,
    wait_quiet,
    warm_worker,
    write_results,
)

import workers
from pipeline import SweepSpec, plan_chunks, run_sweep

#: one fixed window (no convergence windows, no adaptive transient): a quarter of the
#: previous defaults' periods, whatever the defaults are now
REDUCED = dict(steps_per_period=256, transient_periods=100, sample_periods=64, max_period=16,
               converge=False, adaptive_transient=False)
SMOKE = dict(steps_per_period=32, transient_periods=8, sample_periods=16, max_period=4,
             spectrum_samples_per_period=16)


def make_spec(name: str, store: str, shape: tuple[int, int], chunks: tuple[int, int],
              integration: dict | None) -> SweepSpec:
    """A support_stiffness (log 1e8..1e10) x mesh_frequency (0.3..2.5) sweep of gear6dof."""
    return SweepSpec(
        name=name, model="gear6dof", store=store, chunks=chunks, integration=integration or {},
        axes={"support_stiffness": {"start": 1e8, "stop": 1e10, "num": shape[0],
                                    "spacing": "log"},
              "mesh_frequency": {"start": 0.3, "stop": 2.5, "num": shape[1]}})


def kernel_seconds(spec: SweepSpec, pool) -> float:
    """Seconds to compute every chunk of ``spec`` with run_chunk in one bare pool process."""
    chunks = [c.varying() for c in plan_chunks(spec)]
    return pool.submit(_compute_chunks, spec.model, spec.resolved_params, chunks,
                       spec.integration, spec.thresholds).result()


def store_bytes(path: str) -> tuple[int, int, int, int]:
    """(apparent bytes of chunk data, apparent bytes of all files, disk bytes, files)."""
    data = total = disk = files = 0
    for root, _, names in os.walk(path):
        for n in names:
            st = os.stat(os.path.join(root, n))
            files += 1
            total += st.st_size
            disk += st.st_blocks * 512
            if n != "zarr.json":
                data += st.st_size
    return data, total, disk, files


def raw_bytes_per_point(model: str, integration: workers.Integration) -> int:
    """Uncompressed bytes per grid point of every stored variable (from the schema)."""
    from catalogs import VARIABLES
    from catalogs._schema import extra_dim_sizes

    extra = extra_dim_sizes(model, integration)
    return sum(np.dtype(v.dtype).itemsize * (extra[v.extra_dim] if v.extra_dim else 1)
               for v in VARIABLES.values())


class Workers:
    """A started, warmed loopback cluster of ``n`` single-threaded worker processes."""

    def __init__(self, n: int):
        from distributed import Client

        from pipeline.run import local_cluster

        self.cluster = local_cluster(n)
        self.client = Client(self.cluster)
        self.client.wait_for_workers(n)
        self.client.run(warm_worker, "gear6dof")
        self.address = self.cluster.scheduler_address

    def close(self):
        self.client.close()
        self.cluster.close()


def timed_sweep(spec: SweepSpec, cluster: Workers | None = None,
                **kw) -> tuple[float, float, float, str]:
    """Run ``spec`` through run_sweep (on ``cluster`` when given).

    Returns (wall seconds, client CPU seconds, summed in-task compute seconds of the workers,
    summary message head); compute is NaN without ``cluster``.
    """
    from distributed import get_task_stream

    c0 = time.process_time()
    compute = np.nan
    if cluster is None:
        summary = run_sweep(spec, progress=False, report=False, **kw)
    else:
        with get_task_stream(client=cluster.client) as stream:
            summary = run_sweep(spec, scheduler=cluster.address, progress=False, report=False,
                                **kw)
        compute = sum(ss["stop"] - ss["start"] for task in stream.data
                      for ss in task.get("startstops", ()) if ss.get("action") == "compute")
    cpu = time.process_time() - c0
    if not summary.complete:
        raise RuntimeError(f"sweep {spec.name!r} did not complete: {summary.message()}")
    return summary.seconds, cpu, compute, summary.message().splitlines()[0]


def _compute_chunks(model, params, varyings, integration, thresholds) -> float:
    """Pool task: run_chunk on each of ``varyings`` in turn; the seconds it took."""
    t0 = time.perf_counter()
    for v in varyings:
        workers.run_chunk(model, params, v, integration=integration, thresholds=thresholds)
    return time.perf_counter() - t0


def _warm_process(pause: float) -> int:
    warm_worker("gear6dof")
    time.sleep(pause)  # so that the other pool process takes the next warm-up task
    return os.getpid()


def kernel_pair_seconds(spec: SweepSpec, pool) -> float:
    """Wall seconds of the sweep's chunks split over two bare processes (no dask, no zarr)."""
    chunks = [c.varying() for c in plan_chunks(spec)]
    halves = [chunks[0::2], chunks[1::2]]
    t0 = time.perf_counter()
    futures = [pool.submit(_compute_chunks, spec.model, spec.resolved_params, h,
                           spec.integration, spec.thresholds) for h in halves]
    for f in futures:
        f.result()
    return time.perf_counter() - t0


def _round_ratios(rounds: list[dict]) -> dict:
    """Per-round ratios (each from the runs of one round, minutes apart at most): the
    speed-up 1 -> 2 workers and the throughput of N workers over N x the kernel's; the
    median, min and max of each over the rounds."""
    return {"speedup": median_range([r[1] / r[2] for r in rounds]),
            "efficiency_1": median_range([r["kernel"] / r[1] for r in rounds]),
            "efficiency_2": median_range([r["kernel"] / (2 * r[2]) for r in rounds]),
            "pair_efficiency": median_range([r["kernel"] / (2 * r["pair"]) for r in rounds])}


def _case_table(name: str, n_points: int, best: dict, compute: dict, client_cpu: dict,
                cold: dict, rounds: list[dict]) -> tuple[str, dict]:
    kern_rate = n_points / best["kernel"]
    pair_rate = n_points / best["pair"]
    rate = {n: n_points / best[n] for n in (1, 2)}
    speedup = best[1] / best[2]
    eff = {n: rate[n] / (n * kern_rate) for n in (1, 2)}
    rows = [
        ["kernel: run_chunk in 1 bare process", 1, best["kernel"], kern_rate, "", "100 %", "",
         "", ""],
        ["kernel: 2 bare processes side by side", 2, best["pair"], pair_rate,
         f"{best['kernel'] / best['pair']:.2f}x", f"{100 * pair_rate / (2 * kern_rate):.1f} %",
         "", "", ""],
    ]
    for n in (1, 2):
        rows.append([f"pipeline, warm cluster of {n}", n, best[n], rate[n],
                     f"{best[1] / best[n]:.2f}x", f"{100 * eff[n]:.1f} %",
                     f"{compute[n]:.2f}", f"{100 * compute[n] / (n * best[n]):.0f} %",
                     f"{client_cpu[n]:.2f}"])
    for n, sec in cold.items():
        rows.append([f"pipeline, cold (`--workers {n}`)", n, sec, n_points / sec,
                     f"{cold[1] / sec:.2f}x", f"{100 * n_points / sec / (n * kern_rate):.1f} %",
                     "", "", ""])
    table = md_table(["run", "workers", "wall (s)", "points/s", "speed-up vs 1",
                      "of workers x kernel", "worker compute (s)", "worker busy",
                      "client CPU (s)"], rows)
    verdict = (
        f"Speed-up 1 -> 2 workers: **{speedup:.2f}x** (target >= 1.8x). End-to-end "
        f"throughput on 2 workers: **{100 * eff[2]:.1f} %** of 2 x the single-core kernel "
        f"throughput (target >= 90 %); on 1 worker {100 * eff[1]:.1f} %. Two bare kernel "
        f"processes reach {best['kernel'] / best['pair']:.2f}x on this machine; the pipeline "
        f"on 2 workers reaches {100 * rate[2] / pair_rate:.1f} % of that.")
    rr = _round_ratios(rounds)

    def cell(key, pct=True):
        m, lo, hi = rr[key]
        return (f"{100 * m:.1f} % ({100 * lo:.1f}-{100 * hi:.1f})" if pct
                else f"{m:.2f}x ({lo:.2f}-{hi:.2f})")

    verdict += (
        f" Round by round (each ratio from the runs of one round; median and range of "
        f"{len(rounds)} rounds): speed-up {cell('speedup', pct=False)}, throughput on 2 "
        f"workers {cell('efficiency_2')} of 2 x the kernel, on 1 worker "
        f"{cell('efficiency_1')}, two bare processes {cell('pair_efficiency')}.")
    figures = {
        "points": n_points, "kernel_points_per_s": kern_rate,
        "kernel_pair_points_per_s": pair_rate,
        "pipeline_points_per_s_1": rate[1], "pipeline_points_per_s_2": rate[2],
        "speedup_2_vs_1": speedup, "efficiency_1": eff[1], "efficiency_2": eff[2],
        "worker_compute_s_1": compute[1], "worker_compute_s_2": compute[2],
        "client_cpu_s_1": client_cpu[1], "client_cpu_s_2": client_cpu[2],
        "cold_seconds": cold,
        "kernel_ms_per_point": 1e3 / kern_rate,
        "pipeline_core_ms_per_point_2": 2e3 / rate[2],
        "round_ratios": rr, "rounds": [{str(k): v for k, v in r.items()} for r in rounds],
    }
    return table + "\n\n" + verdict, figures


def _settings(spec: SweepSpec) -> str:
    keep = ("steps_per_period", "transient_periods", "sample_periods", "max_period", "lle")
    return ", ".join(f"{k}={v}" for k, v in spec.integration.as_dict().items() if k in keep)


def main(argv=None) -> int:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    p = parser(__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3,
                   help="interleaved rounds (best kept, and per-round ratios)")
    args = p.parse_args(argv)
    started = time.time()
    busy = wait_quiet(args.wait_quiet) if args.wait_quiet > 0 else None
    if args.smoke:
        cases = {"default": ((2, 4), (2, 2), SMOKE), "reduced": ((4, 8), (2, 4), SMOKE),
                 "reduced-large-chunks": ((4, 8), (2, 8), SMOKE)}
        repeats = 1
    else:
        cases = {"default": ((16, 128), (8, 16), None), "reduced": ((16, 128), (8, 16), REDUCED),
                 "reduced-large-chunks": ((16, 128), (8, 32), REDUCED)}
        repeats = max(1, args.repeats)
    tmp = tempfile.mkdtemp(prefix="gearatlas-bench-")
    inf = float("inf")
    best = {c: {"kernel": inf, "pair": inf, 1: inf, 2: inf} for c in cases}
    rounds = {c: [] for c in cases}  # per round: {"kernel": s, "pair": s, 1: s, 2: s}
    client_cpu = {c: {} for c in cases}
    compute = {c: {} for c in cases}
    heads = {}

    def spec_of(case: str, tag: str) -> SweepSpec:
        shape, chunks, integ = cases[case]
        return make_spec(f"{case}-{tag}", os.path.join(tmp, f"{case}-{tag}.zarr"), shape,
                         chunks, integ)

    try:
        with ForeignCPU() as foreign:
            probes = {c: spec_of(c, "probe") for c in cases}
            pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"))
            clusters = {}
            try:
                for _ in range(2):
                    list(pool.map(_warm_process, [0.3, 0.3]))
                clusters = {n: Workers(n) for n in (1, 2)}
                for n, c in clusters.items():  # imports and first-write costs out of the way
                    warm = make_spec(f"warm{n}", os.path.join(tmp, f"warm{n}.zarr"), (4, 8),
                                     (4, 8), SMOKE)
                    timed_sweep(warm, c)
                for r in range(repeats):
                    for case, probe in probes.items():
                        b = best[case]
                        this = {"kernel": kernel_seconds(probe, pool),
                                "pair": kernel_pair_seconds(probe, pool)}
                        b["kernel"] = min(b["kernel"], this["kernel"])
                        b["pair"] = min(b["pair"], this["pair"])
                        for n in (1, 2):
                            sec, cpu, comp, heads[case] = timed_sweep(
                                spec_of(case, f"w{n}r{r}"), clusters[n])
                            this[n] = sec
                            if sec < b[n]:
                                b[n], client_cpu[case][n], compute[case][n] = sec, cpu, comp
                        rounds[case].append(this)
            finally:
                pool.shutdown()
                for n in sorted(clusters, reverse=True):  # LIFO: each restores the log level
                    clusters[n].close()
            cold = {}
            if not args.smoke:  # cluster start-up takes seconds: not in the smoke run
                for n in (1, 2):
                    cold[n] = timed_sweep(spec_of("reduced", f"cold{n}"), workers=n)[0]
        sizes = {}
        for case, probe in probes.items():
            data, total, disk, files = store_bytes(os.path.join(tmp, f"{case}-w2r0.zarr"))
            sizes[case] = dict(points=probe.size, data=data, total=total, disk=disk,
                               files=files, raw=raw_bytes_per_point("gear6dof",
                                                                    probe.integration),
                               chunks=len(plan_chunks(probe)),
                               sample_periods=probe.integration.sample_periods)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    sections, figures = [], {"store": sizes}
    for case, probe in probes.items():
        body, fig = _case_table(case, probe.size, best[case], compute[case], client_cpu[case],
                                cold if case == "reduced" else {}, rounds[case])
        figures[case] = fig
        shape, chunks, _ = cases[case]
        title = {"default": "Default integration settings (the scaling sweep)",
                 "reduced": "Reduced periods (a quarter of the cost per point)",
                 "reduced-large-chunks": "Reduced periods, chunks twice as large"}[case]
        sections.append((f"{title}: {shape[0]} x {shape[1]} points, chunks {chunks[0]} x "
                         f"{chunks[1]} ({len(plan_chunks(probe))} tasks)", body))
    d = figures["default"]
    per_point = (f"At the default settings one point costs {d['kernel_ms_per_point']:.1f} ms "
                 f"of kernel on one core (alone on the machine) and "
                 f"{d['pipeline_core_ms_per_point_2']:.1f} ms of a core end to end on 2 "
                 "workers (wall time x 2 cores / points: dask, zarr and the shared cores "
                 "included).")
    sections.append(("Per-point cost", per_point))
    srows = []
    for case, st in sizes.items():
        srows.append([f"{case} (sample_periods={st['sample_periods']})", st["points"],
                      st["chunks"], st["raw"], st["data"] / st["points"],
                      st["total"] / st["points"], st["disk"] / st["points"], st["files"],
                      st["raw"] * st["points"] / st["data"]])
    sections.append(("Store size", md_table(
        ["sweep", "points", "chunks", "raw bytes/point (schema)", "stored chunk bytes/point",
         "all files bytes/point", "disk bytes/point", "files", "compression ratio"], srows)))
    figures.update({  # the headline figures, for run_all
        "speedup_2_vs_1": figures["default"]["speedup_2_vs_1"],
        "efficiency_2": figures["default"]["efficiency_2"],
        "default_core_ms_per_point": d["pipeline_core_ms_per_point_2"],
    })
    notes = [
        "sweeps: gear6dof default parameters, support_stiffness (log 1e8..1e10 N/m) x "
        "mesh_frequency (0.3..2.5)",
        f"reduced sweep integration: {_settings(probes['reduced'])} (the default is 500 + "
        "256 periods)",
        f"default sweep integration: {_settings(probes['default'])}",
        f"best of {repeats} interleaved rounds (per sweep: kernel, kernel pair, 1 worker, 2 "
        "workers); each pipeline run writes a new store",
        "the machine has 2 cores: with 2 workers the client (which also hosts the scheduler "
        "and writes the store) shares them with the workers; its CPU time is the 'client CPU' "
        "column (process time of the client process, all its threads)",
        "worker compute: the summed in-task time from the dask task stream; above the "
        "kernel's own time it means the tasks ran slower (cores shared with each other and "
        "with the client), not that dask or zarr added time; worker busy = worker compute / "
        "(workers x wall)",
        "warm cluster: pipeline.run.local_cluster(N) (one thread per worker process, "
        "127.0.0.1) started and its workers warmed (numba kernel loaded) before the clock; "
        "cold: run_sweep(workers=N), which starts and stops the cluster inside the timing",
        "store sizes: apparent size of the chunk files, of all files (with zarr.json "
        "metadata), and disk usage (allocated blocks) of the first 2-worker store of each "
        "sweep; zarr v3 default codecs (bytes + zstd level 0)",
        "last summaries: " + "; ".join(heads.values()),
    ]
    if busy is not None:
        notes.append(f"CPUs {100 * busy:.0f} % busy just before the start")
    write_results(args.out, "scaling", title="Scaling: 1 and 2 workers, end to end",
                  sections=sections, notes=notes, figures=figures, started=started,
                  foreign=foreign.as_dict(), smoke=args.smoke)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
