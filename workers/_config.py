"""Numba compilation flags, in one place.

``fastmath`` stays off: floating-point contraction and reassociation could differ between a
vectorised loop body and its scalar remainder, and a point's results must not depend on which
other points share its chunk. ``cache`` keeps compiled kernels across worker processes.
Functions that only compiled code calls (the kernel's callees) are compiled without the CPython
and C wrappers that a call from Python would need: each wrapper is code to lower, optimise
and turn into machine code at a cold start.
"""

NJIT_FLAGS = {"cache": True, "fastmath": False, "nogil": True, "error_model": "numpy"}
INLINE_FLAGS = {**NJIT_FLAGS, "inline": "always"}
#: functions only ever called from compiled code: no CPython or C wrapper to compile
INNER_FLAGS = {**NJIT_FLAGS, "no_cpython_wrapper": True, "no_cfunc_wrapper": True}
#: the kernel's C callbacks (``numba.cfunc``): no GIL to release, and the cache is asked for by
#: ``cache=True`` (the decorator's own argument)
CALLBACK_FLAGS = {k: v for k, v in NJIT_FLAGS.items() if k not in ("cache", "nogil")}
