"""Jumps of a continued branch and coexisting attractors of an up and a down sweep.

Plain numpy over whole rows: the continued axis is the last axis, in increasing parameter order
(whatever the direction the branch was swept in). A branch is described per point by two
statistics of its steady response, both in half-backlash units: the DTE rms about its mean
(``dte_rms``, the amplitude) and the mean of the Poincare DTE samples.
"""

from __future__ import annotations

import numpy as np

__all__ = ["JUMP_NONE", "JUMP_UP", "JUMP_DOWN", "branch_jumps", "coexisting"]

JUMP_NONE, JUMP_UP, JUMP_DOWN = 0, 1, 2


def branch_jumps(amplitude: np.ndarray, mean: np.ndarray, threshold: float, *,
                 reverse: bool = False) -> np.ndarray:
    """Where the continued branch jumps, marked at the first point after the jump.

    Parameters
    ----------
    amplitude, mean : ndarray, (..., n)
        DTE rms and mean Poincare DTE of each point, the continued axis last, in increasing
        parameter order. NaN (not computed, unbounded) never jumps.
    threshold : float
        A jump is a change between neighbours of more than ``threshold`` in either statistic
        (half-backlash units).
    reverse : bool
        The branch was swept from the last point to the first (a down sweep): the point after
        a jump is then the one before it in parameter order, and up/down are in travel order.

    Returns
    -------
    ndarray of int8, (..., n)
        :data:`JUMP_UP` where the amplitude (or, if only it jumped, the mean) rose across the
        jump in the direction of travel, :data:`JUMP_DOWN` where it fell, :data:`JUMP_NONE`
        elsewhere (and at the first point of the sweep).
    """
    amp = np.asarray(amplitude, dtype=float)
    mu = np.asarray(mean, dtype=float)
    if reverse:
        amp, mu = amp[..., ::-1], mu[..., ::-1]
    d_amp = np.diff(amp, axis=-1)
    d_mean = np.diff(mu, axis=-1)
    big_amp = np.abs(d_amp) > threshold
    big_mean = np.abs(d_mean) > threshold
    rise = np.where(big_amp, d_amp > 0, d_mean > 0)
    out = np.zeros(amp.shape, dtype=np.int8)
    jump = big_amp | big_mean  # False where either side is NaN
    out[..., 1:] = np.where(jump, np.where(rise, JUMP_UP, JUMP_DOWN), JUMP_NONE)
    return out[..., ::-1] if reverse else out


def coexisting(up: dict[str, np.ndarray], down: dict[str, np.ndarray],
               tolerance: float) -> np.ndarray:
    """Points where the up and the down sweep ended on different attractors.

    ``up`` and ``down`` map ``regime``, ``period``, ``dte_rms`` and ``poincare_mean`` to arrays
    of one shape. Two responses differ when their regime or period differ, or when either
    statistic differs by more than ``tolerance`` (half-backlash units). Points not computed in
    either sweep (regime < 0) are False.
    """
    differ = (up["regime"] != down["regime"]) | (up["period"] != down["period"])
    for name in ("dte_rms", "poincare_mean"):
        differ |= np.abs(np.asarray(up[name]) - np.asarray(down[name])) > tolerance
    computed = (np.asarray(up["regime"]) >= 0) & (np.asarray(down["regime"]) >= 0)
    return differ & computed
