"""Analysis of sampled responses: period, largest Lyapunov exponent, spectrum, and the classifier.

Plain numpy over a whole chunk at once (leading axis = points).
"""

from __future__ import annotations

import numpy as np

from .codes import (  # noqa: F401  (re-exported: the codes' names, defined in workers.codes)
    REGIME_CODES,
    REGIME_NOT_COMPUTED,
    REGIMES,
    STATUS,
    STATUS_CODES,
    STATUS_NOT_COMPUTED,
    Regime,
    Status,
)
from .settings import Thresholds

__all__ = [
    "REGIMES",
    "REGIME_NOT_COMPUTED",
    "STATUS",
    "STATUS_NOT_COMPUTED",
    "REGIME_CODES",
    "STATUS_CODES",
    "N_LINES",
    "find_period",
    "lyapunov_estimate",
    "spectrum",
    "dominant_lines",
    "classify",
]

N_LINES = 5


def lag_distances(sections: np.ndarray, max_lag: int, lo: int, hi: int) -> np.ndarray:
    """``out[p, n - 1]`` = max over samples k in [lo, hi) and components of
    ``|sections[p, k] - sections[p, k - n]|``, n = 1 .. max_lag (NaN if any term is NaN, as
    numpy's max; -inf for an empty range); ``sections`` (points, samples, dim),
    ``lo >= max_lag``. One vectorised numpy pass per lag over all points of a call."""
    sections = np.asarray(sections, dtype=np.float64)
    out = np.full((sections.shape[0], max_lag), -np.inf)
    if hi <= lo or sections.shape[2] == 0:
        return out
    window = sections[:, lo:hi]
    with np.errstate(invalid="ignore"):  # inf - inf: NaN, which propagates as in numpy's max
        for n in range(1, max_lag + 1):
            out[:, n - 1] = np.abs(window - sections[:, lo - n:hi - n]).max(axis=(1, 2))
    return out


def period_distances(sections: np.ndarray, max_period: int) -> tuple[np.ndarray, np.ndarray]:
    """Largest max-norm distance between Poincare points n periods apart, n = 1 .. max_period,
    over the last ``samples - max_period`` samples, and each point's scale
    ``max(1, max |state|)``: what :func:`find_period` compares (shapes (points, max_period)
    and (points,))."""
    n_samples = sections.shape[1]
    finite = np.nan_to_num(np.abs(sections), nan=0.0, posinf=0.0)
    scale = np.maximum(1.0, finite.max(axis=(1, 2)))
    return lag_distances(sections, max_period, max_period, n_samples), scale


def period_from_distances(dist: np.ndarray, scale: np.ndarray, tolerance: float) -> np.ndarray:
    """The smallest n whose distance (:func:`period_distances`) is below
    ``tolerance * scale``, or 0 (int16)."""
    below = dist < tolerance * scale[:, None]  # NaN compares False: no period
    return np.where(below.any(axis=1), below.argmax(axis=1) + 1, 0).astype(np.int16)


def find_period(sections: np.ndarray, max_period: int, tolerance: float) -> np.ndarray:
    """Smallest n <= ``max_period`` with the Poincare section repeating every n periods.

    Parameters
    ----------
    sections : ndarray, shape (points, samples, state)
        Stroboscopic states, once per mesh period. ``samples > max_period``.
    max_period : int
    tolerance : float
        Relative: points n apart are equal when their max-norm distance, over every pair in the
        last ``samples - max_period`` samples, is below ``tolerance * max(1, max |state|)``.

    Returns
    -------
    ndarray of int16, shape (points,)
        The period n, or 0 where none was found (or the sections are not finite).
    """
    return period_from_distances(*period_distances(sections, max_period), tolerance)


def lyapunov_estimate(log_growth: np.ndarray, mesh_period: np.ndarray,
                      n_blocks: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Largest Lyapunov exponent from per-period log growth of a renormalised separation.

    Benettin et al. (1980): two trajectories a distance ``d0`` apart, renormalised to ``d0``
    after every mesh period; ``log_growth[:, k] = log(d_k / d0)``. The exponent is their mean
    over the sampled time, per unit dimensionless time; the error bar is the standard error of
    the estimates over ``n_blocks`` equal blocks of the window.

    Returns
    -------
    lle, lle_error : ndarray of float64, shape (points,)
        NaN where the log growth is not finite.
    """
    n = log_growth.shape[1]
    lle = log_growth.mean(axis=1) / mesh_period
    blocks = n_blocks if n >= n_blocks else 1
    size = n // blocks
    if blocks > 1:
        est = log_growth[:, : blocks * size].reshape(-1, blocks, size).mean(axis=2)
        err = est.std(axis=1, ddof=1) / np.sqrt(blocks) / mesh_period
    else:
        err = np.full_like(lle, np.nan)
    return lle, err


def spectrum(series: np.ndarray, samples_per_period: int) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of the DTE over a whole number of mesh periods.

    Parameters
    ----------
    series : ndarray, shape (points, samples)
        DTE at ``samples_per_period`` samples per mesh period.

    Returns
    -------
    order : ndarray, shape (bins,)
        Frequencies as multiples of the mesh frequency (resolution 1 / number of periods).
    amplitude : ndarray, shape (points, bins)
        Amplitude of each harmonic line (the mean is removed; rectangular window, exact for
        responses periodic within the window).
    """
    n = series.shape[1]
    centred = series - series.mean(axis=1, keepdims=True)
    amp = np.abs(np.fft.rfft(centred, axis=1)) * (2.0 / n)
    amp[:, 0] = 0.0
    if n % 2 == 0:
        amp[:, -1] /= 2.0
    order = np.arange(amp.shape[1]) * samples_per_period / n
    return order, amp


def dominant_lines(order: np.ndarray, amplitude: np.ndarray,
                   n_lines: int = N_LINES) -> tuple[np.ndarray, np.ndarray]:
    """The ``n_lines`` largest local maxima of each spectrum: (orders, amplitudes), NaN-padded."""
    n_points = amplitude.shape[0]
    out_order = np.full((n_points, n_lines), np.nan)
    out_amp = np.full((n_points, n_lines), np.nan)
    padded = np.pad(amplitude, ((0, 0), (1, 1)), constant_values=-1.0)
    peak = (amplitude > padded[:, :-2]) & (amplitude >= padded[:, 2:]) & (amplitude > 0)
    for i in range(n_points):
        idx = np.flatnonzero(peak[i])
        if idx.size == 0:
            continue
        top = idx[np.argsort(-amplitude[i, idx], kind="stable")[:n_lines]]
        out_order[i, : top.size] = order[top]
        out_amp[i, : top.size] = amplitude[i, top]
    return out_order, out_amp


def classify(period: np.ndarray, loose_period: np.ndarray, lle: np.ndarray,
             lle_error: np.ndarray, blowup_status: np.ndarray,
             thresholds: Thresholds) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Label each point's steady response.

    Decision rule, in this order:

    1. ``unbounded`` where the integration blew up (``blowup_status`` 3: non-finite state,
       4: a state component beyond ``thresholds.blowup_bound``).
    2. ``periodic`` (n = 1) or ``subharmonic`` (1 < n <= max_period) where the Poincare section
       repeats with period n at ``period_tolerance``; status ``ok``.
    3. The same where it repeats only at ``loose_period_tolerance``; status ``unsettled``.
    4. No period: with ``lle_margin = max(lle_zero_tolerance, lle_sigmas * lle_error)``,
       ``chaotic`` if LLE > lle_margin; ``quasiperiodic`` if |LLE| <= lle_margin;
       if LLE < -lle_margin the response is attracting but has no period <= max_period (a longer
       subharmonic, or a transient still settling): ``subharmonic`` with period 0 and status
       ``aperiodic_stable``. Without an LLE (``lle=False``) an aperiodic point is labelled
       ``quasiperiodic`` with status ``aperiodic_no_lle``.
    5. An aperiodic label whose LLE lies within ``marginal_sigmas * lle_error`` of the decision
       boundary ``+-lle_margin`` (the label would change with an exponent a couple of error bars
       away) keeps its label with status ``lle_marginal`` instead of ``ok``. So does, with
       ``marginal_wide_error``, a ``quasiperiodic`` label whose margin is its error bar
       (``lle_sigmas * lle_error > lle_zero_tolerance``): the exponent is too uncertain to
       tell a torus from weak chaos or from a response still settling. ``marginal_sigmas`` 0
       turns both tests off.

    Returns
    -------
    regime : int8 codes into :data:`REGIMES`
    period : int16 (0 = none)
    status : int8 codes into :data:`STATUS`
    """
    n_points = period.shape[0]
    regime = np.full(n_points, Regime.QUASIPERIODIC, dtype=np.int8)
    status = np.zeros(n_points, dtype=np.int8)
    out_period = np.where(period > 0, period, loose_period).astype(np.int16)
    has_period = out_period > 0
    regime[has_period] = np.where(out_period[has_period] == 1, Regime.PERIODIC,
                                  Regime.SUBHARMONIC)
    status[(period == 0) & (loose_period > 0)] = Status.UNSETTLED
    aperiodic = ~has_period
    margin = np.maximum(thresholds.lle_zero_tolerance,
                        thresholds.lle_sigmas * np.nan_to_num(lle_error, nan=0.0))
    no_lle = aperiodic & ~np.isfinite(lle)
    chaotic = aperiodic & np.isfinite(lle) & (lle > margin)
    stable = aperiodic & np.isfinite(lle) & (lle < -margin)
    regime[chaotic] = Regime.CHAOTIC
    regime[stable] = Regime.SUBHARMONIC
    status[stable] = Status.APERIODIC_STABLE
    status[no_lle] = Status.APERIODIC_NO_LLE
    if thresholds.marginal_sigmas > 0:
        unflagged = aperiodic & np.isfinite(lle) & (status == 0)
        band = thresholds.marginal_sigmas * np.nan_to_num(lle_error, nan=0.0)
        near = np.abs(np.abs(lle) - margin) < band
        if thresholds.marginal_wide_error:
            near |= (regime == Regime.QUASIPERIODIC) & (margin > thresholds.lle_zero_tolerance)
        status[unflagged & near] = Status.LLE_MARGINAL
    blown = blowup_status != 0
    regime[blown] = Regime.UNBOUNDED
    status[blown] = blowup_status[blown]
    out_period[blown] = 0
    return regime, out_period, status
