"""Compile the kernel once per machine (per numba cache directory), not once per process, and
on two CPUs at once.

The kernel is three compiles (:mod:`workers._kernel`): the driver ``_integrate_chunk`` (one
signature: the driver passes every argument with one fixed type) and the two C callbacks it is
passed as arguments, one point's integration ``_point`` and the rare backlash-crossing redo
``_redo``, each with its callees linked into it (the window analysis is plain numpy). Each is
compiled with numba's on-disk cache: its machine code is written beside the sources
(``__pycache__``) or under ``NUMBA_CACHE_DIR``, and a later process loads it in a fraction of a
second.

Processes that start together (the workers of an embedded cluster, ``dask worker --nworkers
N``, several containers sharing a cache volume) would all find the cache empty and all compile.
:func:`ensure_compiled`, which :mod:`workers._run` calls before a process integrates its
first points, takes an exclusive file lock in the cache directory around that first compile: the
first process compiles and writes the cache; the others wait and then load it. The process
that compiles compiles the driver and ``_point`` itself while a helper process
(:data:`HELPER_CODE`, the same interpreter and package) compiles ``_redo`` into the same cache
directory, when this process may run on two CPUs or more: the three are independent compiles (a
callback is a function pointer to its caller, not code linked into it), so the first run waits
for the longer of the two shares, not for their sum. Without a second CPU, or should the
helper fail, this process compiles ``_redo`` as well. :func:`warmup` (``gearatlas warmup``)
compiles ahead of time.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
import time

__all__ = ["ensure_compiled", "kernel_cached", "kernel_cache_dir", "warmup", "COMPILE_MESSAGE"]

#: what a run shows while its first process compiles the kernel
COMPILE_MESSAGE = "compiling the kernel, first run on this machine ..."
LOCK_NAME = "gearatlas-compile.lock"
#: the callback the helper process compiles (any other is compiled by the process itself)
HELPER_CALLBACK = "redo"
#: what the helper process runs (``sys.argv[1]``: the callback's name)
HELPER_CODE = "import sys; from workers._kernel import callback; callback(sys.argv[1])"
#: longest wait for the helper, seconds (then this process compiles the callback itself)
HELPER_TIMEOUT = 600.0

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


def _cache_indexes(disp) -> list[dict]:
    """numba's cache index of the driver and of each callback (empty when the source changed);
    a callback's is read from an uncompiled ``CFunc`` of its signature."""
    from numba.core.ccallback import CFunc

    from ._config import CALLBACK_FLAGS
    from ._kernel import CALLBACKS

    indexes = [disp._cache._cache_file._load_index()]
    for pyfunc, sig in CALLBACKS.values():
        cb = CFunc(pyfunc, (sig.args, sig.return_type), locals={}, options=CALLBACK_FLAGS)
        cb.enable_caching()
        indexes.append(cb._cache._cache_file._load_index())
    return indexes


def kernel_cached() -> bool:
    """True when this process needs no compile: the kernel is loaded already, or the cache
    holds the driver and its callbacks for this source and this CPU (so the first call only
    loads them)."""
    if _ready:
        return True
    disp = _dispatcher()
    if not hasattr(disp, "signatures"):  # NUMBA_DISABLE_JIT: nothing to compile
        return True
    try:
        magic = disp.targetctx.codegen().magic_tuple()
        indexes = _cache_indexes(disp)
    except Exception:  # a numba without these internals: assume a compile
        return False
    return all(any(key[1] == magic for key in index) for index in indexes)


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


def _first_call_arguments() -> tuple:
    """The driver's arguments (after its callbacks) for one tiny sdof point, as the chunk
    driver builds them (so with the argument types of every sweep)."""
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
    return _windows._kernel_arguments(inp, buf, integ, Thresholds(), np.zeros(1, np.int64),
                                      np.full(1, -1, np.int64), y0, 1)


def _first_call() -> None:
    """Call the kernel once on one tiny sdof point."""
    from ._kernel import callbacks

    _dispatcher()(*callbacks(), *_first_call_arguments())


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _start_helper(name: str) -> subprocess.Popen | None:
    """A process compiling the callback ``name`` into this process's cache directory (the
    same interpreter, this package first on its path); None if it cannot be started."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    path = os.environ.get("PYTHONPATH")
    env = dict(os.environ, PYTHONPATH=root + (os.pathsep + path if path else ""))
    try:
        return subprocess.Popen([sys.executable, "-c", HELPER_CODE, name], env=env,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
    except OSError:
        return None


def _compile_all() -> None:
    """Compile (or load) the driver and its callbacks, the helper's share on another CPU."""
    import numba

    from ._kernel import CALLBACK_TYPES, CALLBACKS, callback

    helper = _start_helper(HELPER_CALLBACK) if usable_cpus() >= 2 else None
    try:
        disp = _dispatcher()
        if not disp.signatures:
            disp.compile(CALLBACK_TYPES + tuple(numba.typeof(a) for a in _first_call_arguments()))
        for name in CALLBACKS:
            if name == HELPER_CALLBACK and helper is not None:
                try:
                    helper.wait(timeout=HELPER_TIMEOUT)
                except subprocess.TimeoutExpired:
                    helper.kill()
                    helper.wait()
                helper = None
            callback(name)  # loads what the helper wrote, or compiles it here
    finally:
        if helper is not None:  # this process failed first: do not leave the helper behind
            helper.kill()
            helper.wait()


def ensure_compiled(on_compile=None) -> bool:
    """Make the kernel ready in this process; True if this process compiled it.

    The first call in a process takes the cache directory's file lock (unless the cache already
    holds the kernel), then compiles (:func:`_compile_all`) and writes the cache, or loads what
    another process wrote while this one waited, and calls the kernel once. ``on_compile()`` is
    called before a compile starts (to say so).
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
                if not kernel_cached():
                    if on_compile is not None:
                        on_compile()
                    _compile_all()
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
