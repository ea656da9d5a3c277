"""The lag-distance pass of :func:`workers.analysis.lag_distances`.

Plain numpy, one vectorised pass per lag over all points of a call: it used to be a numba
function, which every cold start compiled beside the kernel (about 0.3 s of CPU), for a pass
whose cost is a few numpy calls per window.
"""

from __future__ import annotations

import numpy as np


def _lag_distances(sections, max_lag, lo, hi):
    """``out[p, n - 1]`` = max over samples k in [lo, hi) and components of
    ``|sections[p, k] - sections[p, k - n]|``, n = 1 .. max_lag (NaN if any term is NaN, as
    numpy's max; -inf for an empty range). ``sections`` (points, samples, dim) float64,
    ``lo >= max_lag``."""
    n_points = sections.shape[0]
    out = np.full((n_points, max_lag), -np.inf)
    if hi <= lo or sections.shape[2] == 0:
        return out
    window = sections[:, lo:hi]
    with np.errstate(invalid="ignore"):  # inf - inf: NaN, as the compiled loop gave
        for n in range(1, max_lag + 1):
            out[:, n - 1] = np.abs(window - sections[:, lo - n:hi - n]).max(axis=(1, 2))
    return out
