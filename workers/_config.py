"""Numba compilation flags, in one place.

``fastmath`` stays off: floating-point contraction and reassociation could differ between a
vectorised loop body and its scalar remainder, and a point's results must not depend on which
other points share its chunk. ``cache`` keeps compiled kernels across worker processes.
"""

NJIT_FLAGS = {"cache": True, "fastmath": False, "nogil": True, "error_model": "numpy"}
INLINE_FLAGS = {**NJIT_FLAGS, "inline": "always"}
