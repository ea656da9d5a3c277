"""``dask worker --preload`` of tests/test_soak.py: log the start of every chunk computation.

Each line of ``$GEARATLAS_SOAK_LOG``: ``<time.time()> <pid> load=<v> mesh_frequency=<v>`` (the
chunk's first point), appended before the kernel runs, so a computation cut short by a kill
is counted too. The client pickles ``workers._run.run_chunk`` by reference, so the task runs
this wrapper.
"""

import os
import time

import numpy as np

import workers
import workers._run as _run

# dask imports a preload file once from its path and again from a copy in its scratch space:
# wrap the kernel's own function only
_real = getattr(_run, "_soak_real", _run.run_chunk)
_run._soak_real = _real
_LOG = os.environ["GEARATLAS_SOAK_LOG"]


def run_chunk(model, params, varying, **kw):
    key = " ".join(f"{n}={float(np.ravel(varying[n])[0])!r}" for n in sorted(varying))
    fd = os.open(_LOG, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, f"{time.time()!r} {os.getpid()} {key}\n".encode())
    finally:
        os.close(fd)
    return _real(model, params, varying, **kw)


_run.run_chunk = run_chunk
workers.run_chunk = run_chunk
