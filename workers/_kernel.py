"""The compiled integrator: fixed-step classical Runge-Kutta (RK4) over a chunk of points.

Private: arrays and scalars in, preallocated outputs filled in place, an integer status per point.
The step ``h = T / N`` divides the mesh period ``T = 2 pi / Omega`` exactly, and the periodic
coefficients are read from a per-point table at the half-step phases by integer index
(``2 i``, ``2 i + 1``, ``2 i + 2``), never from an accumulated float time, so a coefficient switch
that falls on a step boundary always lands on the same side. The few steps of a period that
contain a switch of the piecewise coefficients (or end at one) are integrated instead as RK4
substeps ending at the switch, with the one-sided rows of :func:`workers._model.tabulate_splits`,
so that RK4 keeps its fourth order across the jumps.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._config import INLINE_FLAGS, NJIT_FLAGS
from ._model import _dte, _gear_rhs, _sdof_rhs

STATUS_OK = 0
STATUS_NONFINITE = 3
STATUS_BOUND = 4
N_STATS = 6  # sum X, sum X^2, min X, max X, steps separated, steps in back contact


@njit(**INLINE_FLAGS)
def _axpy10(y, a, k):
    return (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3],
            y[4] + a * k[4], y[5] + a * k[5], y[6] + a * k[6], y[7] + a * k[7],
            y[8] + a * k[8], y[9] + a * k[9])


@njit(**INLINE_FLAGS)
def _axpy2(y, a, k):
    return (y[0] + a * k[0], y[1] + a * k[1])


@njit(**INLINE_FLAGS)
def _rk4_rows(model_id, y, table, r0, r1, r2, pp, h):
    """One classical RK4 step of length ``h`` of ``y`` (in place), coefficients at the start,
    mid and end rows ``r0``, ``r1``, ``r2`` of ``table``."""
    w = h / 6.0
    if model_id == 0:
        s = (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9])
        k1 = _gear_rhs(s, table, r0, pp)
        k2 = _gear_rhs(_axpy10(s, 0.5 * h, k1), table, r1, pp)
        k3 = _gear_rhs(_axpy10(s, 0.5 * h, k2), table, r1, pp)
        k4 = _gear_rhs(_axpy10(s, h, k3), table, r2, pp)
        for d in range(10):
            y[d] = s[d] + w * (k1[d] + 2.0 * k2[d] + 2.0 * k3[d] + k4[d])
    else:
        s2 = (y[0], y[1])
        q1 = _sdof_rhs(s2, table, r0, pp)
        q2 = _sdof_rhs(_axpy2(s2, 0.5 * h, q1), table, r1, pp)
        q3 = _sdof_rhs(_axpy2(s2, 0.5 * h, q2), table, r1, pp)
        q4 = _sdof_rhs(_axpy2(s2, h, q3), table, r2, pp)
        for d in range(2):
            y[d] = s2[d] + w * (q1[d] + 2.0 * q2[d] + 2.0 * q3[d] + q4[d])


@njit(**INLINE_FLAGS)
def _rk4_step(model_id, y, table, i2, n2, pp, h):
    """One classical RK4 step of ``y`` (in place), coefficients at half-step phase rows."""
    i_end = i2 + 2
    if i_end >= n2:
        i_end -= n2
    _rk4_rows(model_id, y, table, i2, i2 + 1, i_end, pp, h)


@njit(**NJIT_FLAGS)
def _split_step(model_id, y, n_sub, fraction, rows, pp, h):
    """A step that contains a coefficient switch (a few per period, so not inlined): its RK4
    substeps, of lengths ``fraction * h``, each with its own one-sided rows (start, mid, end)."""
    for j in range(n_sub):
        _rk4_rows(model_id, y, rows[j], 0, 1, 2, pp, fraction[j] * h)


@njit(**INLINE_FLAGS)
def _check(y, bound):
    """Status of a state: ok, non-finite, or beyond the blow-up bound."""
    for d in range(y.shape[0]):
        v = y[d]
        if not math.isfinite(v):
            return STATUS_NONFINITE
        if abs(v) > bound:
            return STATUS_BOUND
    return STATUS_OK


@njit(**INLINE_FLAGS)
def _settled(y, n_used, ring, hist, counts, max_period, settle, min_transient, tol):
    """Adaptive transient test after period ``n_used``: has the section settled on a period?

    Period n has settled when the section has repeated n periods apart within ``tol`` (relative,
    max norm) for ``max(settle, 2 n)`` consecutive periods, and for every divisor m < n of n the
    distance m periods apart is not still shrinking (it is >= 90 % of its largest value over the
    last ``settle`` periods). Without the second rule a response still converging to period 1
    through an alternating (multiplier near -1) approach looks settled on period 2 first.
    """
    dim = y.shape[0]
    n_ring = max_period + 1
    n_hist = settle + 1
    slot = n_used % n_ring
    hslot = n_used % n_hist
    scale = 1.0
    for d in range(dim):
        scale = max(scale, abs(y[d]))
    for n in range(1, max_period + 1):
        dist = np.inf
        if n_used - n >= 1:
            other = (n_used - n) % n_ring
            dist = 0.0
            for d in range(dim):
                dist = max(dist, abs(y[d] - ring[other, d]))
        hist[hslot, n] = dist
        if dist < tol * scale:
            counts[n] += 1
        else:
            counts[n] = 0
    for d in range(dim):
        ring[slot, d] = y[d]
    if n_used < min_transient or n_used <= settle:
        return False
    for n in range(1, max_period + 1):
        if counts[n] >= max(settle, 2 * n):
            stationary = True
            for m in range(1, n):
                if n % m == 0 and hist[hslot, m] < 0.9 * hist[:, m].max():
                    stationary = False
            if stationary:
                return True
    return False


@njit(**NJIT_FLAGS)
def _integrate_chunk(model_id, tables, split_step, split_n_sub, split_fraction, split_rows,
                     pparams, periods, y_start, order, source, n_transient,
                     n_sample, stride, with_lle, d0,
                     adaptive, settle, min_transient, max_period, settle_tol, bound,
                     initial, poincare, series, series_velocity, stats, lle_log,
                     final, used, status):
    """Integrate every point of a chunk; see :func:`workers._run.run_chunk` for the meaning.

    Points are processed in ``order``; point p starts from ``final[source[p]]`` when
    ``source[p] >= 0`` (continuation) and from ``y_start[p]`` otherwise. ``split_*[p]`` are the
    arrays of :func:`workers._model.tabulate_splits` of point p.
    """
    n_points, n2, _ = tables.shape
    spp = n2 // 2
    dim = y_start.shape[1]
    y = np.empty(dim)
    yp = np.empty(dim)
    ring = np.empty((max_period + 1, dim))
    hist = np.empty((settle + 1, max_period + 1))
    counts = np.zeros(max_period + 1, dtype=np.int64)
    record_velocity = series_velocity.shape[1] > 0
    for q in range(order.shape[0]):
        p = order[q]
        src = source[p]
        for d in range(dim):
            y[d] = final[src, d] if src >= 0 else y_start[p, d]
            initial[p, d] = y[d]
        table = tables[p]
        sstep = split_step[p]
        snsub = split_n_sub[p]
        sfrac = split_fraction[p]
        srows = split_rows[p]
        pr = pparams[p]
        pp = (pr[0], pr[1], pr[2], pr[3], pr[4], pr[5], pr[6], pr[7])
        h = periods[p] / spp
        st = _check(y, bound)
        # --- transient ---------------------------------------------------------------------
        counts[:] = 0
        n_used = 0
        while st == STATUS_OK and n_used < n_transient:
            nxt = 0
            for i in range(spp):
                if i == sstep[nxt]:
                    _split_step(model_id, y, snsub[nxt], sfrac[nxt], srows[nxt], pp, h)
                    nxt += 1
                else:
                    _rk4_step(model_id, y, table, 2 * i, n2, pp, h)
            n_used += 1
            st = _check(y, bound)
            if adaptive and st == STATUS_OK:
                if _settled(y, n_used, ring, hist, counts, max_period, settle, min_transient,
                            settle_tol):
                    break
        used[p] = n_used
        # --- sampled window ----------------------------------------------------------------
        s_sum = 0.0
        s_sq = 0.0
        s_min = np.inf
        s_max = -np.inf
        n_sep = 0
        n_back = 0
        if with_lle:
            norm = 1.0 / math.sqrt(dim)
            for d in range(dim):
                yp[d] = y[d] + d0 * norm
        k = 0
        while st == STATUS_OK and k < n_sample:
            for d in range(dim):
                poincare[p, k, d] = y[d]
            nxt = 0
            for i in range(spp):
                x, xd = _dte(model_id, y, table, 2 * i)
                if i % stride == 0:
                    m = k * (spp // stride) + i // stride
                    series[p, m] = x
                    if record_velocity:
                        series_velocity[p, m] = xd
                s_sum += x
                s_sq += x * x
                s_min = min(s_min, x)
                s_max = max(s_max, x)
                if abs(x) < 1.0:
                    n_sep += 1
                if x < -1.0:
                    n_back += 1
                if i == sstep[nxt]:
                    _split_step(model_id, y, snsub[nxt], sfrac[nxt], srows[nxt], pp, h)
                    if with_lle:
                        _split_step(model_id, yp, snsub[nxt], sfrac[nxt], srows[nxt], pp, h)
                    nxt += 1
                else:
                    _rk4_step(model_id, y, table, 2 * i, n2, pp, h)
                    if with_lle:
                        _rk4_step(model_id, yp, table, 2 * i, n2, pp, h)
            st = _check(y, bound)
            if with_lle and st == STATUS_OK:
                dist = 0.0
                for d in range(dim):
                    dist += (yp[d] - y[d]) ** 2
                dist = math.sqrt(dist)
                if dist > 0.0 and math.isfinite(dist):
                    lle_log[p, k] = math.log(dist / d0)
                    for d in range(dim):
                        yp[d] = y[d] + (yp[d] - y[d]) * (d0 / dist)
                else:
                    lle_log[p, k] = np.nan
                    norm = 1.0 / math.sqrt(dim)
                    for d in range(dim):
                        yp[d] = y[d] + d0 * norm
            k += 1
        stats[p, 0] = s_sum
        stats[p, 1] = s_sq
        stats[p, 2] = s_min
        stats[p, 3] = s_max
        stats[p, 4] = n_sep
        stats[p, 5] = n_back
        status[p] = st
        for d in range(dim):
            final[p, d] = y[d]
