"""Compile the kernel once per machine (per numba cache directory), not once per process.

The kernel is compiled with ``cache=True``: its machine code is written beside the sources
(``__pycache__``) or under ``NUMBA_CACHE_DIR``, and a later process loads it in a fraction of
a second. Processes that start together (the workers of an embedded cluster, ``dask worker
--nworkers N``, several containers sharing a cache volume) would all find the cache empty and
all compile. :func:`ensure_compiled`, which the chunk driver calls before its first kernel
call in a process, takes an exclusive file lock in the cache directory around that first
call: the first process compiles and writes the cache; the others wait and then load it.

Everything a sweep needs is one signature of :func:`workers._kernel._integrate_chunk` (the
driver passes every argument with one fixed type) and its callees, which are compiled with
it (the window analysis is plain numpy); :func:`warmup`
(``gearatlas warmup``) compiles them ahead of time.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time

__all__ = ["ensure_compiled", "kernel_cached", "kernel_cache_dir", "warmup", "COMPILE_MESSAGE"]

#: what a run shows while its first process compiles the kernel
COMPILE_MESSAGE = "compiling the kernel, first run on this machine ..."
LOCK_NAME = "gearatlas-compile.lock"

_ready = False
_thread_lock = threading.Lock()


def _dispatcher():
    from ._kernel import _integrate_chunk

    return _integrate_chunk


def kernel_cache_dir() -> str | None:
    """The directory where numba caches the kernel (``NUMBA_CACHE_DIR`` or ``__pycache__``;
    None without a cache, e.g. under ``NUMBA_DISABLE_JIT``)."""
    cache = getattr(_dispatcher(), "_cache", None)
    return getattr(cache, "_cache_path", None)


def kernel_cached() -> bool:
    """True when this process needs no compile: the kernel is loaded already, or the cache
    holds it for this source and this CPU (so the first call only loads it)."""
    if _ready:
        return True
    disp = _dispatcher()
    if not hasattr(disp, "signatures") or disp.signatures:
        return True
    try:
        index = disp._cache._cache_file._load_index()  # {} when the source changed
        magic = disp.targetctx.codegen().magic_tuple()
    except Exception:  # a numba without these internals: assume a compile
        return False
    return any(key[1] == magic for key in index)


@contextlib.contextmanager
def _file_lock(directory: str):
    """Exclusive lock on ``directory/LOCK_NAME`` (no lock where that cannot be had)."""
    try:
        import fcntl

        os.makedirs(directory, exist_ok=True)
        fd = os.open(os.path.join(directory, LOCK_NAME), os.O_RDWR | os.O_CREAT, 0o666)
    except (ImportError, OSError):
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _first_call() -> None:
    """Call the kernel once on one tiny sdof point, through the driver's own call (so with the
    argument types of every sweep)."""
    import numpy as np

    from . import _windows
    from .parameters import dimensionless_groups, resolve_parameters
    from .settings import Integration, Thresholds

    integ = Integration(steps_per_period=8, transient_periods=1, sample_periods=4,
                        max_period=2, spectrum_samples_per_period=8, converge=False)
    g = dimensionless_groups("sdof", resolve_parameters("sdof", {}))
    inp = _windows._tabulate("sdof", [g], integ.steps_per_period)
    buf = _windows._Buffers(1, 2, integ, velocity=False)
    y0 = np.array([[g.x0, g.v0]])
    _windows._call_kernel(inp, buf, integ, Thresholds(), np.zeros(1, np.int64),
                          np.full(1, -1, np.int64), y0, 1)


def ensure_compiled(on_compile=None) -> bool:
    """Make the kernel ready in this process; True if this process compiled it.

    The first call in a process takes the cache directory's file lock (unless the cache already
    holds the kernel) and calls the kernel once: it compiles and writes the cache, or loads
    what another process wrote while this one waited. ``on_compile()`` is called before a
    compile starts (to say so).
    """
    global _ready
    if _ready:
        return False
    with _thread_lock:
        if _ready:
            return False
        disp = _dispatcher()
        if not hasattr(disp, "stats"):  # NUMBA_DISABLE_JIT: plain Python, nothing to compile
            _ready = True
            return False
        misses = sum(disp.stats.cache_misses.values())
        if kernel_cached():
            _first_call()
        else:
            directory = kernel_cache_dir()
            with _file_lock(directory) if directory else contextlib.nullcontext():
                if not kernel_cached() and on_compile is not None:
                    on_compile()
                _first_call()
        _ready = True
        return sum(disp.stats.cache_misses.values()) > misses


def warmup() -> dict:
    """Compile (or load) everything a sweep needs; what ``gearatlas warmup`` runs.

    Returns ``compiled`` (this call compiled, rather than loaded the cache), ``seconds`` and
    ``cache_dir``.
    """
    t0 = time.perf_counter()
    compiled = ensure_compiled()
    return {"compiled": compiled, "seconds": time.perf_counter() - t0,
            "cache_dir": kernel_cache_dir()}
