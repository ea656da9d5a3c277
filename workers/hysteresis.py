"""Jumps of a continued branch and coexisting attractors of an up and a down sweep.

Plain numpy over whole rows: the continued axis is the last axis, in increasing parameter order
(whatever the direction the branch was swept in). A branch is described per point by two
statistics of its steady response, both in half-backlash units: the DTE rms about its mean
(``dte_rms``, the amplitude) and the mean of the Poincare DTE samples.
"""

from __future__ import annotations

import numpy as np

__all__ = ["JUMP_NONE", "JUMP_UP", "JUMP_DOWN", "branch_jumps", "branch_statistics",
           "coexisting", "chunk_flags"]

JUMP_NONE, JUMP_UP, JUMP_DOWN = 0, 1, 2


def branch_jumps(amplitude: np.ndarray, mean: np.ndarray, threshold: float, *,
                 reverse: bool = False, axis: int = -1) -> np.ndarray:
    """Where the continued branch jumps, marked at the first point after the jump.

    Parameters
    ----------
    amplitude, mean : ndarray, (..., n)
        DTE rms and mean Poincare DTE of each point, the continued axis ``axis`` (default
        last), in increasing parameter order. NaN (not computed, unbounded) never jumps.
    threshold : float
        A jump is a change between neighbours of more than ``threshold`` in either statistic
        (half-backlash units).
    reverse : bool
        The branch was swept from the last point to the first (a down sweep): the point after
        a jump is then the one before it in parameter order, and up/down are in travel order.

    Returns
    -------
    ndarray of int8, shaped like ``amplitude``
        :data:`JUMP_UP` where the amplitude (or, if only it jumped, the mean) rose across the
        jump in the direction of travel, :data:`JUMP_DOWN` where it fell, :data:`JUMP_NONE`
        elsewhere (and at the first point of the sweep).
    """
    amp = np.moveaxis(np.asarray(amplitude, dtype=float), axis, -1)
    mu = np.moveaxis(np.asarray(mean, dtype=float), axis, -1)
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
    return np.moveaxis(out[..., ::-1] if reverse else out, -1, axis)


def branch_statistics(regime, period, dte_rms, poincare_dte) -> dict:
    """What :func:`coexisting` compares, from one sweep direction's stored results
    (``poincare_dte`` with the Poincare samples on its last axis)."""
    poincare_dte = np.asarray(poincare_dte)
    return {"regime": np.asarray(regime), "period": np.asarray(period),
            "dte_rms": np.asarray(dte_rms), "poincare_mean": poincare_dte.mean(axis=-1),
            "poincare_std": poincare_dte.std(axis=-1), "samples": poincare_dte.shape[-1]}


def coexisting(up: dict[str, np.ndarray], down: dict[str, np.ndarray],
               tolerance: float) -> np.ndarray:
    """Points where the up and the down sweep ended on different attractors.

    ``up`` and ``down`` map ``regime``, ``period``, ``dte_rms``, ``poincare_mean`` and
    ``poincare_std`` (the spread of the Poincare DTE samples) to arrays of one shape, and
    ``samples`` to the number of Poincare samples. Two responses differ when their periods
    differ, when their regimes differ unless both are aperiodic (period 0: quasiperiodic and
    chaotic labels of one attractor can differ by the noise of the exponent alone), or when
    the DTE rms or the mean Poincare DTE differ by more than ``tolerance`` plus three standard
    errors of the mean of ``samples`` Poincare samples, ``3 sqrt((s_up^2 + s_down^2) / n)``
    (zero for a periodic orbit sampled over whole periods, the sampling noise of a chaotic one).
    Points not computed in either sweep (regime < 0) are False.
    """
    period_u, period_d = np.asarray(up["period"]), np.asarray(down["period"])
    aperiodic = (period_u == 0) & (period_d == 0)
    differ = (period_u != period_d) | ((np.asarray(up["regime"]) != np.asarray(down["regime"]))
                                       & ~aperiodic)
    n = float(up.get("samples", 1))
    noise = 3.0 * np.sqrt((np.asarray(up.get("poincare_std", 0.0)) ** 2
                           + np.asarray(down.get("poincare_std", 0.0)) ** 2) / n)
    for name in ("dte_rms", "poincare_mean"):
        gap = np.abs(np.asarray(up[name]) - np.asarray(down[name]))
        differ |= gap > tolerance + noise
    computed = (np.asarray(up["regime"]) >= 0) & (np.asarray(down["regime"]) >= 0)
    return differ & computed


def chunk_flags(per: dict, continue_along: int, jump_threshold: float,
                coexistence_tolerance: float) -> dict:
    """The derived flags of one continuation chunk, from its results per sweep direction.

    ``per`` maps 'up' and/or 'down' to that sweep's ``regime``, ``period``, ``dte_rms`` and
    ``poincare_dte`` arrays (the chunk's axes first, ``continue_along`` the continued one).
    Returns ``{"jump": {direction: int8 flags}}``, with ``"coexistence"`` (int8, 1 where the up
    and down sweeps differ) when both directions are given. The pipeline's chunk task and
    ``gearatlas reclassify`` both compute the stored ``jump`` and ``coexistence`` here.
    """
    out: dict = {"jump": {
        d: branch_jumps(r["dte_rms"], np.asarray(r["poincare_dte"]).mean(axis=-1),
                        jump_threshold, reverse=d == "down", axis=continue_along)
        for d, r in per.items()}}
    if set(per) == {"up", "down"}:
        up, down = (branch_statistics(per[d]["regime"], per[d]["period"], per[d]["dte_rms"],
                                      per[d]["poincare_dte"]) for d in ("up", "down"))
        out["coexistence"] = coexisting(up, down, coexistence_tolerance).astype(np.int8)
    return out
