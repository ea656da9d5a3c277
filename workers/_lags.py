"""The compiled lag-distance pass of :func:`workers.analysis.lag_distances` (numba, so imported
only when the analysis runs)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._config import NJIT_FLAGS


@njit(**NJIT_FLAGS)
def _lag_distances(sections, max_lag, lo, hi):
    """``out[p, n - 1]`` = max over samples k in [lo, hi) and components of
    ``|sections[p, k] - sections[p, k - n]|``, n = 1 .. max_lag (NaN if any term is NaN, as
    numpy's max). One compiled pass instead of a numpy call per lag: the window driver calls
    this for every window of every point, often for a single point."""
    n_points, _, dim = sections.shape
    out = np.empty((n_points, max_lag))
    for p in range(n_points):
        for n in range(1, max_lag + 1):
            m = -np.inf
            for k in range(lo, hi):
                for d in range(dim):
                    v = abs(sections[p, k, d] - sections[p, k - n, d])
                    if v > m or math.isnan(v):
                        m = v
                        if math.isnan(v):
                            break
                if math.isnan(m):
                    break
            out[p, n - 1] = m
    return out
