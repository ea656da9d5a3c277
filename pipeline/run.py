"""Run a sweep on a dask.distributed cluster: submit missing chunks, stream results to the store.

The client (this process) is the only writer of the store: workers compute chunks with
``workers.run_chunk`` and return plain numpy results, so any cluster works (an embedded
``LocalCluster``, ``gearatlas cluster``, docker compose, dask-jobqueue, dask-kubernetes) without a
shared filesystem.
"""

from __future__ import annotations

import errno
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workers import COMPILE_MESSAGE, REGIMES, InputError

from ._cores import default_workers
from .plan import Chunk, iter_chunks
from .spec import SweepSpec, load_spec

__all__ = ["run_sweep", "SweepSummary", "StoreWriteError", "local_cluster", "CLUSTER_CONFIG",
           "TASK_RETRIES"]

#: Retries of a chunk task whose worker raised (a lost worker is rescheduled by the scheduler).
TASK_RETRIES = 3
#: How long to keep trying to reach a ``--scheduler`` (it may still be starting).
CONNECT_TIMEOUT = "20s"


class StoreWriteError(RuntimeError):
    """Writing a chunk to the store failed (a full disk, a read-only or vanished directory).

    The run stops; the chunk is left pending (its done marker is written only after its data)
    and every chunk stored before it is kept, so rerunning the same command resumes.
    """


@dataclass
class SweepSummary:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    store, name : str
        Where the atlas is.
    shape : (int, int)
        Grid shape.
    chunks_total, chunks_before, chunks_submitted, chunks_written : int
        Chunks of the sweep; already stored (and intact) when the run started; submitted and
        written by this run.
    chunks_repaired : int
        Chunks found damaged by the verification at the start (undecodable, or marked done but
        incomplete), marked pending and so recomputed by this run.
    points_computed : int
        Grid points computed by this run.
    regime_counts : dict
        Regime name -> number of points computed by this run.
    seconds : float
        Wall time of the run.
    scheduler : str or None
        Address of the scheduler used (None when nothing had to be computed).
    """

    store: str
    name: str
    shape: tuple[int, int]
    chunks_total: int
    chunks_before: int
    chunks_submitted: int = 0
    chunks_written: int = 0
    chunks_repaired: int = 0
    points_computed: int = 0
    regime_counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REGIMES, 0))
    seconds: float = 0.0
    scheduler: str | None = None

    @property
    def complete(self) -> bool:
        return self.chunks_before + self.chunks_written == self.chunks_total

    def message(self) -> str:
        """Where the atlas is and how to open it (what ``gearatlas submit`` prints)."""
        n0, n1 = self.shape
        if self.chunks_submitted == 0 and self.complete:
            head = (f"sweep {self.name!r} is already complete in {self.store} "
                    f"({self.chunks_total}/{self.chunks_total} chunks); nothing to compute")
        else:
            counts = ", ".join(f"{k} {v}" for k, v in self.regime_counts.items() if v)
            rate = self.points_computed / self.seconds if self.seconds > 0 else float("nan")
            head = (f"sweep {self.name!r}: computed {self.chunks_written} chunks "
                    f"({self.points_computed} points) in {self.seconds:.1f} s "
                    f"({rate:.0f} points/s); regimes: {counts or 'none'}")
            if self.chunks_repaired:
                head += (f"\nrepaired: {self.chunks_repaired} damaged chunks were found and "
                         "recomputed")
        return "\n".join([
            head,
            f"atlas: {self.store} (group {self.name!r}, {n0} x {n1} points, "
            f"{self.chunks_before + self.chunks_written}/{self.chunks_total} chunks stored)",
            f"open it: xarray.open_zarr({self.store!r}, group={self.name!r})",
            f"     or: gearatlas inspect {self.store} --sweep {self.name}",
        ])


#: dask settings of the embedded cluster (and ``gearatlas cluster``). A chunk is one long call
#: into compiled code, so dask's background sampling only takes CPU from the cores the kernel
#: runs on (with the client on the same cores): no statistical profiler (it samples every
#: worker thread's stack every 10 ms, and sees one compiled frame), and the event-loop tick,
#: memory and system monitors at 0.5-1 s instead of 20 / 100 / 500 ms. The nanny starts
#: workers with glibc's ``MALLOC_TRIM_THRESHOLD_`` set, which also fixes the mmap threshold at
#: 128 KiB, so every chunk's large result arrays would be fresh mmaps that fault in page by
#: page; ``MALLOC_MMAP_THRESHOLD_`` at glibc's 32 MiB maximum takes them from the heap again
#: (memory is still trimmed). The docker compose services get the same settings as
#: environment variables.
CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.worker.memory.monitor-interval": "500ms",
    "distributed.admin.system-monitor.interval": "1s",
    "distributed.nanny.pre-spawn-environ.MALLOC_MMAP_THRESHOLD_": 32 * 1024 * 1024,
}


def local_cluster(n_workers: int = 2, **kwargs: Any):
    """The embedded cluster: worker processes, one thread each, everything on 127.0.0.1.

    Scheduler, workers, nannies and the HTTP/dashboard server all bind to the loopback
    interface (dashboard on a free port), so nothing is reachable from other machines. The
    scheduler and the workers (also those a nanny restarts) run with :data:`CLUSTER_CONFIG`.
    """
    import dask
    from distributed import LocalCluster

    opts = dict(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address="127.0.0.1:0")
    opts.update(kwargs)
    with dask.config.set(CLUSTER_CONFIG):  # read by the scheduler and captured by each nanny
        return LocalCluster(**opts)


def _connect(scheduler: str):
    from distributed import Client

    if not isinstance(scheduler, str) or not scheduler.strip():
        raise InputError(f"--scheduler {scheduler!r} is not an address; give e.g. "
                         "tcp://127.0.0.1:8786")
    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        msg = " ".join(str(exc).split())[:200]
        raise InputError(f"--scheduler {scheduler!r}: cannot connect ({msg}); check the address "
                         "or start one with `gearatlas cluster --workers 2`") from None


def _count_regimes(regime: np.ndarray) -> np.ndarray:
    codes = np.asarray(regime).ravel()
    codes = codes[(codes >= 0) & (codes < len(REGIMES))]
    return np.bincount(codes.astype(np.int64), minlength=len(REGIMES))


def run_sweep(spec: SweepSpec | str | os.PathLike, *, workers: int | None = None,
              scheduler: str | None = None, overwrite: bool = False,
              progress: bool | str = True,
              max_in_flight: int | None = None, report: bool = True, verify: bool = True,
              client: Any = None,
              _after_write: Callable[[Chunk, SweepSummary], None] | None = None) -> SweepSummary:
    """Compute every chunk of ``spec`` not yet in its store, writing each as it arrives.

    Parameters
    ----------
    spec : SweepSpec or path
        The sweep (a path is read with :func:`load_spec`).
    workers : int, optional
        Worker processes of the embedded ``LocalCluster`` (default :func:`default_workers`,
        one per core). Not with ``scheduler``.
    scheduler : str, optional
        Address of an existing dask scheduler (any cluster; the store is written here, by the
        client, so workers need no access to it).
    overwrite : bool
        Replace an existing sweep of the same name whose spec differs (otherwise refused).
    progress : bool or 'auto'
        Show a progress bar on stderr (points, rate, ETA, regime counts so far); 'auto':
        ``tqdm.auto`` (a widget in Jupyter).
    max_in_flight : int, optional
        Chunks submitted but not yet written; default twice the worker threads the scheduler
        knows (read again after every result, so late-joining workers are used). Bounds client
        and worker memory whatever the grid size.
    report : bool
        Print the dask dashboard's link when computing starts, and :meth:`SweepSummary.message`
        (where the atlas is, how to open it) at the end.
    verify : bool
        Before computing, read back every stored chunk (``catalogs.verify_sweep``) and recompute
        the damaged ones (undecodable, checksum mismatch, marked done but incomplete) along
        with the missing ones (default). False trusts the done markers (a faster resume of a
        huge store; ``--no-verify``).
    client : distributed.Client, optional
        Use this client (any cluster) and leave it open afterwards; not with ``workers`` or
        ``scheduler``. :func:`pipeline.submit` passes its session's client here.

    Other Parameters
    ----------------
    _after_write : callable, optional
        Hook for tests: called as ``_after_write(chunk, summary)`` after each chunk is stored
        (an exception raised there interrupts the run like a crash of the client would).

    Returns
    -------
    SweepSummary

    Notes
    -----
    The sweep's lock (``catalogs.sweep_lock``) is held for the whole run, so a second submission
    of the same sweep into the same store is refused. Resume: ``catalogs.done_chunks`` lists
    the chunks already stored (a directory listing, nothing per point); with ``verify`` the
    damaged ones are marked pending (``catalogs.repair_sweep``); only the others are submitted
    (a finished, intact sweep submits nothing and starts no cluster). Chunks are planned lazily
    as they are submitted (``pipeline.iter_chunks``). Each task has an explicit key,
    ``retries=3`` and ``pure=False``; a worker lost mid-task has its task rescheduled by the
    scheduler. Killing the client loses at most the chunks in flight. An ``OSError`` while
    writing (``ENOSPC``: a full disk) raises :class:`StoreWriteError` with a one-line message;
    that chunk stays pending.
    """
    import catalogs

    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    if workers is not None and scheduler is not None:
        raise InputError(f"workers={workers!r} and scheduler={scheduler!r}: give one of them "
                         "(--workers starts a local cluster, --scheduler uses an existing one)")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise InputError(f"--workers {workers!r} must be a positive integer, e.g. --workers 2")
    if max_in_flight is not None and (isinstance(max_in_flight, bool)
                                      or not isinstance(max_in_flight, int) or max_in_flight < 1):
        raise InputError(f"max_in_flight={max_in_flight!r} must be a positive integer "
                         "(--max-in-flight N); give e.g. 4")

    if client is not None and (workers is not None or scheduler is not None):
        raise InputError("client= and workers=/scheduler= were both given; give one of them")
    own_client = client is None
    t0 = time.perf_counter()
    if client is None and scheduler is not None:
        client = _connect(scheduler)
    cluster = None
    try:
        # the store's parent directories are made by catalogs (the path was checked by the spec)
        with catalogs.sweep_lock(spec.store, spec.name, make_parents=True):
            with _store_errors(spec):  # creation, check and repair of the store
                catalogs.create_sweep(
                    spec.store, spec.name, axes={a.name: a.array for a in spec.axes},
                    spacing={a.name: a.spacing for a in spec.axes}, chunks=spec.chunks,
                    model=spec.model, params=spec.resolved_params, integration=spec.integration,
                    thresholds=spec.thresholds, continuation=spec.continuation,
                    spec_text=spec.text, fingerprint=spec.fingerprint, overwrite=overwrite,
                    continuation_axis=spec.continuation_axis, direction=spec.direction,
                    make_parents=True)
                done = catalogs.done_chunks(spec.store, spec.name)  # chunk grid, not points
                repaired = 0
                if verify:
                    found = catalogs.verify_sweep(spec.store, spec.name)
                    if found.unrepairable:
                        raise InputError(f"sweep {spec.name!r} in {spec.store!r}: "
                                         f"{found.unrepairable[0].describe()}")
                    bad = catalogs.repair_sweep(spec.store, spec.name, found,
                                                axes={a.name: a.array for a in spec.axes})
                    repaired = int(sum(bool(done[ij]) for ij in bad))
                    done[:] = False  # the markers that read back as done, less the damaged chunks
                    for ij in found.done - bad:
                        done[ij] = True
                total = done.size
                n_todo = total - int(done.sum())
                summary = SweepSummary(store=spec.store, name=spec.name, shape=spec.shape,
                                       chunks_total=total, chunks_before=total - n_todo,
                                       chunks_repaired=repaired)
            if n_todo:
                if client is None:
                    cluster = local_cluster(workers or default_workers())
                    from distributed import Client

                    client = Client(cluster)
                summary.scheduler = client.scheduler.address
                link = getattr(client, "dashboard_link", None)
                if report and link:
                    print(f"dashboard: {link}", flush=True)
                writer = catalogs.open_writer(spec.store, spec.name)
                _stream(client, spec, iter_chunks(spec, skip=done), _points(spec, ~done),
                        writer, summary, progress=progress, max_in_flight=max_in_flight,
                        after_write=_after_write)
    finally:
        if client is not None and own_client:
            client.close()
        if cluster is not None:
            cluster.close()
    summary.seconds = time.perf_counter() - t0
    if report:
        print(summary.message(), flush=True)
    return summary


def _workers_must_compile(client) -> bool:
    """True if a worker's numba cache lacks the kernel (its first task compiles it, once per
    cache directory: :func:`workers.warmup`)."""
    from workers import kernel_cached

    try:
        return not all(client.run(kernel_cached).values())
    except Exception:  # e.g. workers of another gearatlas version: nothing to say
        return False


class _store_errors:
    """Turn an OSError while creating, checking or repairing the store (not while writing a
    chunk, which has its own message) into a one-line :class:`StoreWriteError`."""

    def __init__(self, spec: SweepSpec):
        self.spec = spec

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None and issubclass(kind, OSError):
            code = errno.errorcode.get(exc.errno, "") if exc.errno else ""
            raise StoreWriteError(
                f"cannot write to the store {self.spec.store} for sweep {self.spec.name!r}: "
                f"{exc.strerror or exc}{f' ({code})' if code else ''}; the chunks already stored "
                "are kept: fix that and rerun the same command") from exc
        return False


def _points(spec: SweepSpec, which: np.ndarray) -> int:
    """Grid points in the chunks where the chunk-grid mask ``which`` is true."""
    from catalogs import points_in_chunks

    return points_in_chunks(spec.shape, spec.chunks, which)


def _write_error(spec: SweepSpec, chunk: Chunk, summary: SweepSummary,
                 exc: OSError) -> StoreWriteError:
    what = exc.strerror or str(exc)
    code = errno.errorcode.get(exc.errno, "") if exc.errno else ""
    hint = {errno.ENOSPC: "free disk space", errno.EDQUOT: "free space within your quota",
            errno.EROFS: "make the store writable", errno.EACCES: "make the store writable"}
    kept = summary.chunks_before + summary.chunks_written
    return StoreWriteError(
        f"cannot write chunk {chunk.index} of sweep {spec.name!r} to {spec.store}: {what}"
        f"{f' ({code})' if code else ''}; the run stopped, that chunk is left pending and the "
        f"{kept} chunks already stored are kept: {hint.get(exc.errno, 'fix the store')} and "
        "rerun the same command")


def _stream(client, spec: SweepSpec, todo, todo_points: int, writer, summary: SweepSummary, *,
            progress: bool, max_in_flight: int | None, after_write) -> None:
    """Submit ``todo`` (an iterator of chunks, consumed as they are submitted) keeping at most
    ``max_in_flight`` chunks pending; write each as it lands.

    Without an explicit bound it is twice the worker threads the scheduler knows about, read
    again after every result, so workers that join later (an autoscaling or batch cluster) are
    used as they arrive.
    """
    from distributed import as_completed

    if progress == "auto":  # a widget in Jupyter, text elsewhere (pipeline.submit)
        from tqdm.auto import tqdm
    else:
        from tqdm import tqdm

    import workers as _workers

    def limit() -> int:
        if max_in_flight is not None:
            return max_in_flight
        return max(2, 2 * sum(client.nthreads().values()))

    in_flight: dict[str, Chunk] = {}
    pending = iter(todo)
    queue = as_completed(loop=client.loop)

    resubmitted: dict[tuple[int, int], int] = {}

    def submit(chunk: Chunk, key: str) -> None:
        in_flight[key] = chunk
        # with a direction, both ways (or one) with the jump flags, still one task per chunk
        run, extra = ((_workers.run_continuation, {"directions": spec.directions})
                      if spec.directions else (_workers.run_chunk, {}))
        queue.add(client.submit(
            run, spec.model, spec.resolved_params, chunk.varying(),
            integration=spec.integration, thresholds=spec.thresholds,
            continue_along=spec.continue_along, key=key, retries=TASK_RETRIES, pure=False,
            **extra))

    def top_up() -> None:
        bound = limit()
        while len(in_flight) < bound:
            chunk = next(pending, None)
            if chunk is None:
                return
            summary.chunks_submitted += 1
            submit(chunk, chunk.key)

    counts = np.zeros(len(REGIMES), dtype=np.int64)
    bar = tqdm(total=spec.size, initial=spec.size - todo_points, unit="pt",
               desc=spec.name, file=sys.stderr, disable=not progress, dynamic_ncols=True,
               smoothing=0.05)
    compiling = False
    try:
        top_up()
        # asked once the first tasks are on their way (the answer takes the workers a moment)
        compiling = progress and _workers_must_compile(client)
        if compiling:  # the first tasks wait for it: say so rather than sit at 0 %
            bar.set_description_str(f"{spec.name}: {COMPILE_MESSAGE}")
        for future in queue:
            chunk = in_flight.pop(future.key)
            try:
                result = future.result()
            except InputError:
                raise
            except Exception as exc:
                n = resubmitted.get(chunk.index, 0)
                if future.status != "error" and n < TASK_RETRIES:
                    # the task did not fail: its result was lost on the way here (the worker
                    # holding it died during the gather); compute the chunk again
                    resubmitted[chunk.index] = n + 1
                    future.release()
                    submit(chunk, f"{chunk.key}-resubmit{n + 1}")
                    continue
                raise RuntimeError(
                    f"chunk {chunk.index} of sweep {spec.name!r} failed after {TASK_RETRIES} "
                    f"retries: {type(exc).__name__}: {exc}; the chunks already stored are "
                    "kept, rerun the same command to resume") from exc
            future.release()
            if compiling:
                compiling = False
                bar.set_description_str(spec.name, refresh=False)
            try:
                writer.write(chunk.index, result)
            except OSError as exc:  # a full disk, a read-only or removed store directory
                raise _write_error(spec, chunk, summary, exc) from exc
            counts += _count_regimes(result.regime)
            del result
            summary.chunks_written += 1
            summary.points_computed += chunk.size
            summary.regime_counts = {r: int(n) for r, n in zip(REGIMES, counts, strict=True)}
            bar.set_postfix({r: int(n) for r, n in zip(REGIMES, counts, strict=True) if n},
                            refresh=False)
            bar.update(chunk.size)
            if after_write is not None:
                after_write(chunk, summary)
            top_up()
    except BaseException:
        client.cancel(list(queue.futures))
        raise
    finally:
        bar.close()
