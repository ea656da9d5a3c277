"""Driving the kernel over a chunk: one sampled window, or windows until each label converges.

A point is integrated through its transient (adaptive when ``adaptive_transient`` is on) and one
window of ``sample_periods`` mesh periods, then analysed. With ``converge`` on, a point whose
label could still change is integrated further, a window at a time from where it stopped, until
two consecutive windows agree or the point's ``period_budget`` is spent:

* a period-1 response (Poincare section repeating at ``period_tolerance``) is final at once;
* a period-n response (n > 1) is final unless the section's distance m periods apart, for a
  divisor m < n of n, still shrinks over the window (last quarter's largest < ``shrink_ratio``
  times the first quarter's): then it is still converging onto a lower period (a multiplier near
  -1 makes period 1 look like period 2 for hundreds of periods);
* a period found only at ``loose_period_tolerance`` is still settling: another window;
* an aperiodic response (quasiperiodic, chaotic, or attracting without a period) is final when
  the last two windows give the same label, with the LLE pooled over the run of consecutive
  aperiodic windows, unless a non-chaotic one's section is still shrinking towards some period
  n <= ``max_period``; a chaotic label also waits until the pool holds ``lle_sample_periods``
  periods (its exponent has converged as well) and the point has run ``chaos_min_periods`` in
  all (most transient chaos collapses before). The windows between the two run without the
  LLE, only watching for a collapse. A window that finds a period after aperiodic ones
  (transient chaos collapsing onto an orbit) restarts the count; an orbit found in a window
  without the LLE gets one more window with it.

A point still not final when the next window would exceed its budget keeps its last label with
status ``unconverged`` (when the label was otherwise ``ok``). The stored Poincare samples,
statistics and spectrum are those of the point's last window; ``transient_periods_used`` counts
every period before it.

Points are independent (a point's windows never depend on the other points of its chunk), and
under continuation a point starts from its predecessor's final state after the predecessor's
last window, so points are processed in waves along the continuation axis.
"""

from __future__ import annotations

import math

import numpy as np

from . import analysis
from ._kernel import (
    N_STATS,
    SPLIT_ROWS,
    KernelOutputs,
    KernelSettings,
    PointInputs,
    _integrate_chunk,
    callbacks,
)
from ._model import (
    MAX_SPLITS,
    MAX_SUBSTEPS,
    MODEL_IDS,
    N_COEF,
    N_POINT_PARAMS,
    STATE_SIZE,
    _dte,
    point_parameters,
    tabulate,
    tabulate_splits,
)
from .codes import Regime, Status
from .parameters import DimensionlessGroups
from .settings import Integration, Thresholds

__all__ = ["integrate_points"]

_CHAOTIC = int(Regime.CHAOTIC)
_UNCONVERGED = int(Status.UNCONVERGED)

#: Window-level metrics (one value per point) copied into the results.
_SCALARS = ("regime", "period", "status", "lle", "lle_error", "dte_mean", "dte_rms",
            "dte_peak_to_peak", "separation_fraction", "backside_fraction")


def _tabulate(model: str, groups: list[DimensionlessGroups], spp: int) -> PointInputs:
    n = len(groups)
    inp = PointInputs(
        model_id=int(MODEL_IDS[model]),
        # the table rows, then the rows of the split steps' substeps (3 each)
        tables=np.zeros((n, 2 * spp + SPLIT_ROWS, N_COEF)),
        split_step=np.empty((n, MAX_SPLITS + 1), dtype=np.int64),
        split_n_sub=np.empty((n, MAX_SPLITS), dtype=np.int64),
        split_fraction=np.empty((n, MAX_SPLITS, MAX_SUBSTEPS)),
        pparams=np.empty((n, N_POINT_PARAMS)),
        periods=np.empty(n),
    )
    for i, g in enumerate(groups):
        inp.tables[i, :2 * spp] = tabulate(g, spp)
        inp.split_step[i], inp.split_n_sub[i], inp.split_fraction[i], rows = tabulate_splits(g, spp)
        inp.tables[i, 2 * spp:] = rows.reshape(SPLIT_ROWS, N_COEF)
        inp.pparams[i] = point_parameters(g)
        inp.periods[i] = 2.0 * math.pi / g.mesh_frequency
    return inp


class _Buffers:
    """The kernel's outputs for ``n`` points, reused window after window (a call writes only
    the rows of the points it integrates, which are cleared first)."""

    def __init__(self, n: int, dim: int, integration: Integration, velocity: bool):
        ns = integration.sample_periods
        m = ns * integration.spectrum_samples_per_period
        self.initial = np.full((n, dim), np.nan)
        self.poincare = np.full((n, ns, dim), np.nan)
        self.series = np.full((n, m), np.nan)
        self.series_velocity = np.full((n, m if velocity else 0), np.nan)
        self.stats = np.full((n, N_STATS), np.nan)
        self.lle_log = np.full((n, ns), np.nan)
        self.final = np.full((n, dim), np.nan)
        self.perturbed = np.full((n, dim), np.nan)
        self.used = np.zeros(n, dtype=np.int32)
        self.blow = np.zeros(n, dtype=np.int8)

    def kernel_outputs(self) -> KernelOutputs:
        """The arrays the kernel fills, by name."""
        return KernelOutputs(initial=self.initial, poincare=self.poincare, series=self.series,
                             series_velocity=self.series_velocity, stats=self.stats,
                             lle_log=self.lle_log, final=self.final, perturbed=self.perturbed,
                             used=self.used, status=self.blow)

    def clear(self, rows: np.ndarray) -> None:
        for a in (self.poincare, self.series, self.series_velocity, self.stats, self.lle_log):
            a[rows] = np.nan


def _run_kernel(inp: PointInputs, buf: _Buffers, integration: Integration, thresholds: Thresholds,
                order: np.ndarray, source: np.ndarray, y_start: np.ndarray,
                n_transient: int, with_lle: bool | None = None) -> None:
    if not order.size:
        return
    buf.clear(order)
    _call_kernel(inp, buf, integration, thresholds, order, source, y_start, n_transient,
                 with_lle)


def _call_kernel(inp: PointInputs, buf: _Buffers, integration: Integration,
                 thresholds: Thresholds, order: np.ndarray, source: np.ndarray,
                 y_start: np.ndarray, n_transient: int, with_lle: bool | None = None) -> None:
    args = _kernel_arguments(inp, buf, integration, thresholds, order, source, y_start,
                             n_transient, with_lle)
    _integrate_chunk(*callbacks(), *args)


def _kernel_arguments(inp: PointInputs, buf: _Buffers, integration: Integration,
                      thresholds: Thresholds, order: np.ndarray, source: np.ndarray,
                      y_start: np.ndarray, n_transient: int, with_lle: bool | None = None,
                      ) -> tuple:
    """The driver's arguments after its two callbacks (:func:`workers._kernel.callbacks`)."""
    with_lle = integration.lle if with_lle is None else with_lle
    spp = integration.steps_per_period
    # every argument with one fixed type (Python int, float and bool; C-contiguous int64 and
    # float64 arrays), so that the kernel is compiled for one signature only
    settings = KernelSettings(
        n_transient=int(n_transient), n_sample=int(integration.sample_periods),
        stride=int(spp // integration.spectrum_samples_per_period), with_lle=bool(with_lle),
        d0=float(integration.lle_perturbation), adaptive=bool(integration.adaptive_transient),
        settle=int(integration.settle_periods),
        min_transient=int(integration.min_transient_periods),
        max_period=int(integration.max_period), settle_tol=float(thresholds.period_tolerance),
        bound=float(thresholds.blowup_bound))
    return (inp, np.ascontiguousarray(y_start, dtype=np.float64),
            np.ascontiguousarray(order, dtype=np.int64),
            np.ascontiguousarray(source, dtype=np.int64), settings, buf.kernel_outputs())


def _pooled_lle(pool: np.ndarray, count: np.ndarray, periods: np.ndarray, window: int,
                ) -> tuple[np.ndarray, np.ndarray]:
    """LLE and error bar of each point from its first ``count`` pooled log growths (a whole
    number of windows of ``window`` periods), in 4 blocks per window, as for a single window."""
    lle = np.full(count.shape, np.nan)
    err = np.full(count.shape, np.nan)
    for c in sorted(set(count.tolist())):
        sel = count == c
        lle[sel], err[sel] = analysis.lyapunov_estimate(pool[sel, :c], periods[sel],
                                                        n_blocks=4 * (c // window))
    return lle, err


def _metrics(buf: _Buffers, rows: np.ndarray, integration: Integration,
             thresholds: Thresholds, periods: tuple[np.ndarray, np.ndarray], lle: np.ndarray,
             lle_err: np.ndarray) -> dict:
    """Label and statistics of the last window of points ``rows``, given its periods at the
    tight and loose tolerance and the LLE."""
    tight, loose = periods
    regime, period, status = analysis.classify(tight, loose, lle, lle_err, buf.blow[rows],
                                               thresholds)
    stats = buf.stats[rows]
    n_steps = integration.sample_periods * integration.steps_per_period
    mean = stats[:, 0] / n_steps
    var = np.maximum(stats[:, 1] / n_steps - mean**2, 0.0)
    return dict(regime=regime, period=period, status=status, lle=lle, lle_error=lle_err,
                dte_mean=mean, dte_rms=np.sqrt(var), dte_peak_to_peak=stats[:, 3] - stats[:, 2],
                separation_fraction=stats[:, 4] / n_steps,
                backside_fraction=stats[:, 5] / n_steps)


def _shrinking_lags(poincare: np.ndarray, max_lag: int, ratio: float) -> np.ndarray:
    """(points, max_lag) bools: the section's distance n periods apart (n = 1 .. max_lag) is
    still shrinking over the window: its largest value over the last quarter of the window
    (after the first ``max_lag`` samples) is below ``ratio`` times that over the first."""
    ns = poincare.shape[1]
    q = max((ns - max_lag) // 4, 1)
    first = analysis.lag_distances(poincare, max_lag, max_lag, max_lag + q)
    last = analysis.lag_distances(poincare, max_lag, ns - q, ns)
    return last < ratio * first


def _still_shrinking(shrinking: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Points of period n > 1 whose distance m periods apart, for a divisor m < n of n, is
    still shrinking (``shrinking`` from :func:`_shrinking_lags`): converging onto period m."""
    out = np.zeros(period.shape, dtype=bool)
    for n in np.unique(period[period > 1]).tolist():
        sel = period == n
        for m in range(1, n):
            if n % m == 0:
                out[sel] |= shrinking[sel, m - 1]
    return out


def integrate_points(model: str, groups: list[DimensionlessGroups], integration: Integration,
                     thresholds: Thresholds, order: np.ndarray, source: np.ndarray,
                     y_start: np.ndarray, velocity: bool) -> tuple[dict, dict]:
    """Integrate and classify flat points; returns (results by name, extras for one point).

    ``order`` and ``source`` as in the kernel: points in ``order``, point p continuing from
    its predecessor ``source[p]`` (>= 0) or starting from ``y_start[p]``.
    """
    n = len(groups)
    dim = STATE_SIZE[model]
    ns = integration.sample_periods
    inp = _tabulate(model, groups, integration.steps_per_period)
    buf = _Buffers(n, dim, integration, velocity)
    out = {name: None for name in _SCALARS}
    out["regime"] = np.zeros(n, dtype=np.int8)
    out["period"] = np.zeros(n, dtype=np.int16)
    out["status"] = np.zeros(n, dtype=np.int8)
    for name in _SCALARS[3:]:
        out[name] = np.full(n, np.nan)
    initial = np.full((n, dim), np.nan)
    before_last = np.zeros(n, dtype=np.int32)  # periods integrated before the last window
    # LLE pool of the current run of aperiodic windows
    max_windows = 1
    if integration.converge:
        max_windows = integration.period_budget // ns + 1
    pool = np.full((n, ns * max_windows if integration.lle else 0), np.nan)
    pool_count = np.zeros(n, dtype=np.int64)  # a whole number of windows
    prev_regime = np.full(n, -1, dtype=np.int16)
    prev_aperiodic = np.zeros(n, dtype=bool)
    total = np.zeros(n, dtype=np.int64)  # periods integrated so far
    scouted = np.zeros(n, dtype=bool)  # the point's last window ran without the LLE

    depth = np.zeros(n, dtype=np.int64)
    for p in order.tolist():
        if source[p] >= 0:
            depth[p] = depth[source[p]] + 1
    waves = [order[depth[order] == j] for j in range(int(depth.max()) + 1)] if n else []
    itself = np.full(n, -1, dtype=np.int64)  # a later window continues the point itself
    for wave in waves:
        active = wave
        _run_kernel(inp, buf, integration, thresholds, active, source, y_start,
                    integration.transient_periods)
        initial[active] = buf.initial[active]
        before_last[active] = buf.used[active]
        total[active] = buf.used[active] + ns
        while active.size:
            poincare = buf.poincare[active]
            dist, scale = analysis.period_distances(poincare, integration.max_period)
            tight = analysis.period_from_distances(dist, scale, thresholds.period_tolerance)
            loose = analysis.period_from_distances(dist, scale,
                                                   thresholds.loose_period_tolerance)
            blown = buf.blow[active] != 0
            aperiodic = (tight == 0) & (loose == 0) & ~blown
            carry = aperiodic & prev_aperiodic[active]
            scout = scouted[active]
            if integration.lle:
                # a run of aperiodic windows pools its log growths; any other window stands
                # alone; a window run without the LLE adds nothing to the pool
                add = ~(scout & carry)
                a = active[add]
                c = np.where(carry[add], pool_count[a], 0)
                pool[a[:, None], c[:, None] + np.arange(ns)] = buf.lle_log[a]
                pool_count[a] = c + ns
                lle, err = _pooled_lle(pool[active], pool_count[active], inp.periods[active], ns)
            else:
                lle = err = np.full(active.size, np.nan)
            met = _metrics(buf, active, integration, thresholds, (tight, loose), lle, err)
            for k in _SCALARS:
                out[k][active] = met[k]
            if not integration.converge:
                break
            final = blown | (tight == 1)
            multi = (tight > 1) & ~blown
            chaotic = met["regime"] == _CHAOTIC
            calm = aperiodic & ~chaotic
            check = multi | calm
            shrinking = np.zeros((active.size, integration.max_period), dtype=bool)
            if check.any():
                shrinking[check] = _shrinking_lags(poincare[check], integration.max_period,
                                                   thresholds.shrink_ratio)
            # period n is final unless still converging onto a divisor of n
            final |= multi & ~_still_shrinking(shrinking, np.where(multi, tight, 0))
            enough = ~chaotic | ((pool_count[active] >= integration.lle_sample_periods)
                                 & (total[active] >= integration.chaos_min_periods))
            # an aperiodic, non-chaotic response still settling onto some period
            enough &= ~(calm & shrinking.any(axis=1))
            final |= carry & (met["regime"] == prev_regime[active]) & enough
            final &= blown | ~(scout & ~carry)  # an orbit found without the LLE needs one
            prev_regime[active] = met["regime"]
            prev_aperiodic[active] = aperiodic
            over = ~final & (total[active] + ns > integration.period_budget)
            if over.any():
                o = active[over]
                out["status"][o] = np.where(out["status"][o] == 0, _UNCONVERGED,
                                            out["status"][o])
            active = active[~final & ~over]
            if not active.size:
                break
            before_last[active] = total[active]
            total[active] += ns
            itself[active] = active
            # a chaotic point whose exponent is already pooled long enough only waits out
            # chaos_min_periods: those windows look for a collapse onto an orbit, without the LLE
            keep = np.flatnonzero(~final & ~over)
            wait = (integration.lle & chaotic[keep] & carry[keep]
                    & (pool_count[active] >= integration.lle_sample_periods))
            scouted[active] = wait
            buf.perturbed[active[wait]] = np.nan
            _run_kernel(inp, buf, integration, thresholds, active[~wait], itself, y_start, 0)
            _run_kernel(inp, buf, integration, thresholds, active[wait], itself, y_start, 0,
                        with_lle=False)

    # X and X' at the Poincare samples (phase 0, table row 0) with the model's own formula,
    # run as numpy: components first, and a table whose [0, column] is one value per point
    states = np.moveaxis(buf.poincare, -1, 0)
    row0 = inp.tables[:, :1, :].transpose(1, 2, 0)[..., None]
    dte = getattr(_dte, "py_func", _dte)  # the plain function (also under NUMBA_DISABLE_JIT)
    poincare_dte, poincare_vel = dte(inp.model_id, states, row0, 0)
    spsp = integration.spectrum_samples_per_period
    order_axis, amp = analysis.spectrum(np.nan_to_num(buf.series), spsp)
    line_order, line_amp = analysis.dominant_lines(order_axis, amp)
    out.update(transient_periods_used=before_last, poincare_dte=poincare_dte,
               line_order=line_order, line_amplitude=line_amp, initial_state=initial,
               final_state=buf.final.copy())
    bad = buf.blow != 0
    if bad.any():  # a blown-up point has no meaningful statistics
        for name in ("lle", "lle_error", "dte_mean", "dte_rms", "dte_peak_to_peak",
                     "separation_fraction", "backside_fraction", "line_order",
                     "line_amplitude"):
            out[name][bad] = np.nan
    extras = dict(poincare_state=buf.poincare, poincare_velocity=poincare_vel,
                  series=buf.series, series_velocity=buf.series_velocity,
                  spectrum=(order_axis, amp), periods=inp.periods)
    return out, extras
