"""The compiled integrator: fixed-step classical Runge-Kutta (RK4) over a chunk of points.

Private: arrays and scalars in, preallocated outputs filled in place, an integer status per point.
The step ``h = T / N`` divides the mesh period ``T = 2 pi / Omega`` exactly, and the periodic
coefficients are read from a per-point table at the half-step phases by integer index
(``2 i``, ``2 i + 1``, ``2 i + 2``), never from an accumulated float time, so a coefficient switch
that falls on a step boundary always lands on the same side. The few steps of a period that
contain a switch of the piecewise coefficients (or end at one) are integrated instead as RK4
substeps ending at the switch, with the one-sided rows of :func:`workers._model.tabulate_splits`,
so that RK4 keeps its fourth order across the jumps. A step (or substep) in which the dynamic
transmission error crosses a backlash boundary ``X = +-1``, where the slope of the backlash force
jumps, is redone as RK4 substeps that meet at the crossing (:func:`_crossing_step`), for the same
reason; the perturbed LLE trajectory takes the same steps.

Compile structure (a cold compile is what a new machine waits for): every mesh period of either
trajectory is one call of :func:`_period`, the one IR-inlined copy of the RK4 step in the hot
loop (split-step substeps go through the same site, their rows appended to the point's table);
the rare backlash-crossing redo (:func:`_redo`, :func:`_crossing_step`) is not inlined and shares
one RK4 copy (:func:`_rk4_rare`); the right-hand sides, the state updates (:func:`_axpy10`,
:func:`_axpy2`) and the DTE are compiled once and inlined by LLVM, and the once-per-period
tests (:func:`_check`, :func:`_settled`) are plain calls. One point's transient and window
(:func:`_point`, holding :func:`_period`) and the rare redo (:func:`_redo`) are C callbacks
(``numba.cfunc``, :func:`callbacks`) that the driver receives as its first two arguments
(first-class functions, called through a pointer; ``_point`` hands ``_redo`` on to
``_period``): so the driver, ``_point`` and ``_redo`` are three separate compiles, none
repeating another's machine code (numba links, re-optimises and re-emits a callee's machine
code in every module that calls it directly), which :mod:`workers._compile` runs on two CPUs at
once. numba's IR inlining
(``inline='always'``) is kept for the RK4 step itself (a call to it measured 1.8x slower) and
for the driver's single-site helpers: it re-runs numba's untyped passes on the callee and copies
its IR at each site, where a small callee compiled once costs less. Functions that only
compiled code calls have no CPython or C wrapper (``INNER_FLAGS``). Row indices and flags
passed to non-inlined functions are never literal constants, and the driver passes every
argument with one fixed type, so each dispatcher has one signature.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, types

from ._config import CALLBACK_FLAGS, INLINE_FLAGS, INNER_FLAGS, NJIT_FLAGS
from ._model import MAX_SPLITS, MAX_SUBSTEPS, _dte, _gear_rhs, _sdof_rhs
from .codes import Status

# the blow-up codes the kernel writes (plain ints: numba freezes globals as constants)
STATUS_OK = int(Status.OK)
STATUS_NONFINITE = int(Status.NONFINITE)
STATUS_BOUND = int(Status.BOUND_EXCEEDED)
N_STATS = 6  # sum X, sum X^2, min X, max X, steps separated, steps in back contact
#: rows appended to each point's table: 3 per substep of each split step
SPLIT_ROWS = 3 * MAX_SPLITS * MAX_SUBSTEPS


class PointInputs(NamedTuple):
    """The per-point inputs of a chunk, tabulated once per run (the first axis is the point).

    ``tables[p]`` holds the :func:`workers._model.tabulate` rows of point p (2 N half-step
    phases) followed by the ``SPLIT_ROWS`` rows of :func:`workers._model.tabulate_splits` (its
    split steps' substeps, 3 rows each); ``split_step``, ``split_n_sub`` and
    ``split_fraction`` are that function's other arrays; ``pparams`` the
    :func:`workers._model.point_parameters`; ``periods`` the mesh period ``2 pi / Omega``
    (dimensionless time). ``model_id`` is :data:`workers._model.MODEL_IDS` of the model.
    """

    model_id: int
    tables: np.ndarray
    split_step: np.ndarray
    split_n_sub: np.ndarray
    split_fraction: np.ndarray
    pparams: np.ndarray
    periods: np.ndarray


class KernelSettings(NamedTuple):
    """The scalar settings of one kernel call, by name (numba reads a namedtuple's fields as
    constants of one type each, so this is one argument, not eleven that could be swapped).

    Counts are mesh periods unless stated; see :class:`workers.Integration` and
    :class:`workers.Thresholds` for their meaning.
    """

    n_transient: int  #: transient periods at most
    n_sample: int  #: sampled periods of the window
    stride: int  #: steps between two stored series samples
    with_lle: bool  #: integrate the perturbed trajectory (LLE)
    d0: float  #: LLE separation (dimensionless state units)
    adaptive: bool  #: stop the transient once the section has settled
    settle: int  #: periods the section must repeat for (adaptive transient)
    min_transient: int  #: periods before the adaptive test may stop the transient
    max_period: int  #: largest period the adaptive test looks for
    settle_tol: float  #: relative repeat tolerance of the adaptive test
    bound: float  #: blow-up bound on any state component


class KernelOutputs(NamedTuple):
    """The arrays the kernel fills, for the points it integrates (the first axis is the point;
    ``initial``, ``final`` and ``perturbed`` states, ``poincare`` (point, period, state),
    ``series`` and ``series_velocity`` (point, sample), ``stats`` (point, ``N_STATS``),
    ``lle_log`` (point, period), ``used`` transient periods and ``status`` blow-up code)."""

    initial: np.ndarray
    poincare: np.ndarray
    series: np.ndarray
    series_velocity: np.ndarray
    stats: np.ndarray
    lle_log: np.ndarray
    final: np.ndarray
    perturbed: np.ndarray
    used: np.ndarray
    status: np.ndarray


# The small helpers below are compiled once each and called: LLVM inlines them into the RK4
# step (same machine code, same results), where numba's IR inlining re-ran its untyped passes
# and copied their IR at each of the 12 sites (about 0.4 s of a cold compile).
@njit(**INNER_FLAGS)
def _axpy10(y, a, k):
    return (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3],
            y[4] + a * k[4], y[5] + a * k[5], y[6] + a * k[6], y[7] + a * k[7],
            y[8] + a * k[8], y[9] + a * k[9])


@njit(**INNER_FLAGS)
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


@njit(**INNER_FLAGS)
def _rk4_rare(model_id, y, table, r0, r1, r2, pp, h):
    """:func:`_rk4_rows`, not inlined: the one copy that the rare substeps (at a backlash
    crossing) share."""
    _rk4_rows(model_id, y, table, r0, r1, r2, pp, h)


@njit(**INLINE_FLAGS)
def _crossed(x0, x1, skip):
    """Backlash level (+1 or -1) whose sign ``X - level`` differs between ``x0`` and ``x1``
    (0 if none; ``skip`` is a level that is not tested)."""
    up = skip != 1 and (x0 - 1.0) * (x1 - 1.0) < 0.0
    down = skip != -1 and (x0 + 1.0) * (x1 + 1.0) < 0.0
    if up and down:
        # both flanks in one step: the one reached first along the chord
        return 1 if abs(x0 - 1.0) < abs(x0 + 1.0) else -1
    if up:
        return 1
    if down:
        return -1
    return 0


@njit(**INNER_FLAGS)
def _sub_rows(table, rm, r0, r1, r2, r3, a, b, out, k):
    """Rows ``k .. k + 2`` of ``out``: the coefficients at fractions a, (a + b) / 2, b of a
    step, interpolated through its start, mid and end rows ``r0``, ``r1``, ``r2`` of ``table``
    (phases 0, 1/2, 1): the quartic also through the neighbouring half-step rows ``rm``, ``r3``
    (phases -1/2, 3/2) when ``rm >= 0``, else the quadratic (for rows that end at a coefficient
    switch). One loop over the three fractions: the interpolation is compiled once, in this
    function (a separate function per row measured about 0.25 s more compile)."""
    for j in range(3):
        theta = a if j == 0 else (0.5 * (a + b) if j == 1 else b)
        kj = k + j
        if rm < 0:
            l0 = 2.0 * (theta - 0.5) * (theta - 1.0)
            l1 = -4.0 * theta * (theta - 1.0)
            l2 = 2.0 * theta * (theta - 0.5)
            for c in range(table.shape[1]):
                out[kj, c] = l0 * table[r0, c] + l1 * table[r1, c] + l2 * table[r2, c]
            continue
        u = 2.0 * theta + 1.0  # nodes at u = 0 .. 4
        u0, u1, u2, u3, u4 = u, u - 1.0, u - 2.0, u - 3.0, u - 4.0
        lm = u1 * u2 * u3 * u4 / 24.0
        l0 = -u0 * u2 * u3 * u4 / 6.0
        l1 = u0 * u1 * u3 * u4 / 4.0
        l2 = -u0 * u1 * u2 * u4 / 6.0
        l3 = u0 * u1 * u2 * u3 / 24.0
        for c in range(table.shape[1]):
            out[kj, c] = (lm * table[rm, c] + l0 * table[r0, c] + l1 * table[r1, c]
                          + l2 * table[r2, c] + l3 * table[r3, c])


@njit(**INLINE_FLAGS)
def _hermite_root(level, x0, d0, x1, d1):
    """Root in (0, 1) of the cubic Hermite interpolant of ``X - level`` (values ``x0``, ``x1``
    of opposite sign, derivatives ``d0``, ``d1`` per unit fraction): bisection, then Newton."""
    f0 = x0 - level
    f1 = x1 - level
    # p(u) = f0 h00 + d0 h10 + f1 h01 + d1 h11
    c1 = d0
    c2 = 3.0 * (f1 - f0) - 2.0 * d0 - d1
    c3 = 2.0 * (f0 - f1) + d0 + d1
    lo = 0.0
    hi = 1.0
    u = 0.5
    for _ in range(30):
        u = 0.5 * (lo + hi)
        p = f0 + u * (c1 + u * (c2 + u * c3))
        if (p < 0.0) == (f0 < 0.0):
            lo = u
        else:
            hi = u
    for _ in range(3):
        p = f0 + u * (c1 + u * (c2 + u * c3))
        dp = c1 + u * (2.0 * c2 + 3.0 * u * c3)
        if dp == 0.0:
            break
        un = u - p / dp
        if un <= lo or un >= hi:
            break
        u = un
    return u


@njit(**INNER_FLAGS)
def _crossing_step(model_id, y, ys, table, rm, r0, r1, r2, r3, pp, h, work):
    """Redo a step of length ``h`` from ``ys`` (into ``y``) in which the DTE crossed a backlash
    boundary ``X = +-1``, where the backlash force's slope jumps (a plain RK4 step straddling
    the kink converges erratically, at about second order: tests/test_backlash_crossings.py
    measures a fitted 2.3, 1.5-3.4 per halving, against above 3.9 with this refinement).

    The crossing is located on the cubic Hermite interpolant of X (values and derivatives at
    the ends of the trial step) and the step is taken as an RK4 substep to it and one from it;
    up to two crossings per step. The substeps' coefficients are interpolated from the table
    rows (:func:`_sub_rows`: quartic, error O(h^5), inside a smooth stretch of the
    coefficients; quadratic, O(h^3), next to a switch, where the piecewise-linear exact forms
    are still reproduced exactly except for the cosine STE).

    Rare, so nothing big is inlined here: the RK4 substeps go through :func:`_rk4_rare`, the
    interpolation through :func:`_sub_rows` (row indices as variables, never literal
    constants, so that each of them compiles once).
    """
    dim = y.shape[0]
    a = 0.0
    skip = 0
    k0 = work.shape[0] - 6  # rows k0 .. k0 + 2 (trial substep) and k0 + 3 .. k0 + 5 of work
    k1 = k0 + 1
    k2 = k0 + 2
    k3 = k0 + 3
    for it in range(3):
        # trial substep [a, 1] from ys
        _sub_rows(table, rm, r0, r1, r2, r3, a, 1.0, work, k0)
        for d in range(dim):
            y[d] = ys[d]
        _rk4_rare(model_id, y, work, k0, k1, k2, pp, (1.0 - a) * h)
        if it == 2:
            return
        x0, xd0 = _dte(model_id, ys, work, k0)
        x1, xd1 = _dte(model_id, y, work, k2)
        level = _crossed(x0, x1, skip)
        if level == 0:
            return
        span = (1.0 - a) * h
        u = _hermite_root(float(level), x0, xd0 * span, x1, xd1 * span)
        b = a + u * (1.0 - a)
        if b <= a or b >= 1.0:
            return
        _sub_rows(table, rm, r0, r1, r2, r3, a, b, work, k3)
        _rk4_rare(model_id, ys, work, k3, k3 + 1, k3 + 2, pp, (b - a) * h)
        a = b
        skip = level


@njit(**INLINE_FLAGS)
def _step_rows(model_id, y, ys, table, r0, r1, r2, pp, h):
    """RK4 step of ``y`` (in place) over rows ``r0``, ``r1``, ``r2``, keeping its start state in
    ``ys``; True if the DTE crossed a backlash boundary ``X = +-1`` inside it (then the caller
    redoes it with :func:`_crossing_step`)."""
    for d in range(y.shape[0]):
        ys[d] = y[d]
    _rk4_rows(model_id, y, table, r0, r1, r2, pp, h)
    # X written out rather than read through _dte: the inlined _dte call here measured slower
    # per point with identical results (numba 0.68)
    if model_id == 0:
        x0 = ys[1] - ys[3] + ys[4] - table[r0, 3]
        x1 = y[1] - y[3] + y[4] - table[r2, 3]
    else:
        x0 = ys[0]
        x1 = y[0]
    return (x0 - 1.0) * (x1 - 1.0) < 0.0 or (x0 + 1.0) * (x1 + 1.0) < 0.0


def _redo(model_id, y, ys, table, split, i, n2, r0, r1, r2, pp, h, work, sstep):
    """:func:`_crossing_step` for a step (or the substep of a split step, ``split``) of
    :func:`_period` (rare, so not inlined): the quartic coefficient interpolation through
    the neighbouring half-step rows of a plain step unless a neighbouring step is a split step
    ``sstep``; the quadratic one for a substep of a split step (rows of its own piece)."""
    rm = -1
    r3 = -1
    if not split:
        spp = n2 // 2
        rm = r0 - 1 if r0 > 0 else n2 - 1
        r3 = r0 + 3 if r0 + 3 < n2 else r0 + 3 - n2
        for k in range(sstep.shape[0]):
            s = sstep[k]
            if s < spp and (s == (i + spp - 1) % spp or s == (i + 1) % spp):
                rm = -1
    _crossing_step(model_id, y, ys, table, rm, r0, r1, r2, r3, pp, h, work)


@njit(**INNER_FLAGS)
def _period(redo, model_id, y, ys, table, n2, sstep, snsub, sfrac, pp, h, work, record, series,
            series_velocity, p, m0, stride, acc):
    """One mesh period of ``y`` (in place): the one compiled copy of the step loop.

    Step i takes table rows ``2 i``, ``2 i + 1``, ``2 i + 2`` (wrapping at ``n2``); a step
    ``sstep[k]`` that contains a coefficient switch is taken as ``snsub[k]`` RK4 substeps of
    lengths ``sfrac[k, j] * h``, substep j with the rows ``n2 + 3 (k MAX_SUBSTEPS + j)`` .. + 2
    of its own piece. Any step or substep in which the DTE crossed a backlash boundary is
    redone by :func:`_redo`. With ``record``, the DTE at the start of every step goes into
    ``acc`` (sum X, sum X^2, min X, max X, steps separated, steps in back contact) and every
    ``stride``-th one into ``series[p, m0 + i // stride]`` (and its velocity into
    ``series_velocity`` when that has columns).

    Not inlined: one call per period costs nothing next to the period's steps, and keeps the
    compile to one copy of the RK4 step.
    """
    spp = n2 // 2
    record_velocity = series_velocity.shape[1] > 0
    s_sum = acc[0]
    s_sq = acc[1]
    s_min = acc[2]
    s_max = acc[3]
    n_sep = 0
    n_back = 0
    nxt = 0
    for i in range(spp):
        if record:
            x, xd = _dte(model_id, y, table, 2 * i)
            if i % stride == 0:
                m = m0 + i // stride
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
        split = i == sstep[nxt]
        n_sub = snsub[nxt] if split else 1
        for j in range(n_sub):
            if split:
                r0 = n2 + 3 * (nxt * MAX_SUBSTEPS + j)
                r2 = r0 + 2
                hj = sfrac[nxt, j] * h
            else:
                r0 = 2 * i
                r2 = r0 + 2
                if r2 >= n2:
                    r2 -= n2
                hj = h
            if _step_rows(model_id, y, ys, table, r0, r0 + 1, r2, pp, hj):
                redo(model_id, y, ys, table, split, i, n2, r0, r0 + 1, r2, pp, hj, work, sstep)
        if split:
            nxt += 1
    acc[0] = s_sum
    acc[1] = s_sq
    acc[2] = s_min
    acc[3] = s_max
    acc[4] += n_sep
    acc[5] += n_back


@njit(**INNER_FLAGS)
def _check(y, bound):
    """Status of a state: ok, non-finite, or beyond the blow-up bound (once per period, so
    compiled once and called, not IR-inlined at its three sites)."""
    for d in range(y.shape[0]):
        v = y[d]
        if not math.isfinite(v):
            return STATUS_NONFINITE
        if abs(v) > bound:
            return STATUS_BOUND
    return STATUS_OK


@njit(**INNER_FLAGS)
def _settled(y, n_used, ring, hist, counts, max_period, settle, min_transient, tol):
    """Adaptive transient test after period ``n_used``: has the section settled on a period?

    Period n has settled when the section has repeated n periods apart within ``tol`` (relative,
    max norm) for ``max(settle, 2 n)`` consecutive periods, and for every divisor m < n of n the
    distance m periods apart is not still shrinking (it is >= 90 % of its largest value over the
    last ``settle`` periods). Without the second rule a response still converging to period 1
    through an alternating (multiplier near -1) approach looks settled on period 2 first.

    Once per transient period, so compiled once and called rather than IR-inlined into the
    driver (whose inlining copies every inlined body again).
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
                if n % m:
                    continue
                largest = hist[0, m]  # the column's max, a loop (np.max compiles 3 functions)
                for r in range(1, n_hist):
                    largest = max(largest, hist[r, m])
                if hist[hslot, m] < 0.9 * largest:
                    stationary = False
            if stationary:
                return True
    return False


@njit(**INNER_FLAGS)
def _renormalize(y, yp, d0):
    """Put ``yp`` back at distance ``d0`` from ``y`` along their separation (along the
    diagonal when that is zero or not finite); the log of the separation's growth over
    ``d0`` (NaN in the second case)."""
    dim = y.shape[0]
    dist = 0.0
    for d in range(dim):
        diff = yp[d] - y[d]
        dist += diff * diff  # not ** 2: that compiles numba's int_power, with the same result
    dist = math.sqrt(dist)
    if dist > 0.0 and math.isfinite(dist):
        for d in range(dim):
            yp[d] = y[d] + (yp[d] - y[d]) * (d0 / dist)
        return math.log(dist / d0)
    norm = 1.0 / math.sqrt(dim)
    for d in range(dim):
        yp[d] = y[d] + d0 * norm
    return np.nan


@njit(**INLINE_FLAGS)
def _transient(redo, model_id, y, ys, table, n2, sstep, snsub, sfrac, pp, h, work, off,
               series, series_velocity, p, per_window, acc, ring, hist, counts, ks, st):
    """The transient of one point from ``y`` (in place): up to ``ks.n_transient`` periods,
    stopped early when the state blows up or (``ks.adaptive``) the section has settled
    (:func:`_settled`). Returns the blow-up status and the periods used."""
    counts[:] = 0
    n_used = 0
    while st == STATUS_OK and n_used < ks.n_transient:
        _period(redo, model_id, y, ys, table, n2, sstep, snsub, sfrac, pp, h, work, off, series,
                series_velocity, p, n_used * per_window, ks.stride, acc)  # m0 unread
        n_used += 1
        st = _check(y, ks.bound)
        if ks.adaptive and st == STATUS_OK:
            if _settled(y, n_used, ring, hist, counts, ks.max_period, ks.settle,
                        ks.min_transient, ks.settle_tol):
                break
    return st, n_used


@njit(**INLINE_FLAGS)
def _sample(redo, model_id, y, yp, ys, table, n2, sstep, snsub, sfrac, pp, h, work, on, off,
            p, per_window, acc, ks, poincare, series, series_velocity, lle_log, st):
    """The sampled window of one point from ``y`` (in place): ``ks.n_sample`` periods with
    the section, the statistics and the series recorded into ``poincare``, ``acc``,
    ``series`` and ``series_velocity`` (row ``p``), and with ``ks.with_lle`` the perturbed
    trajectory ``yp`` beside it, renormalised every period (its log growth into
    ``lle_log``). Returns the blow-up status.

    The perturbed trajectory's period is a second call of the same compiled :func:`_period`
    (``off``: nothing recorded), not a second copy of the step loop.
    """
    acc[0] = 0.0
    acc[1] = 0.0
    acc[2] = np.inf
    acc[3] = -np.inf
    acc[4] = 0.0
    acc[5] = 0.0
    dim = y.shape[0]
    k = 0
    while st == STATUS_OK and k < ks.n_sample:
        for d in range(dim):
            poincare[p, k, d] = y[d]
        _period(redo, model_id, y, ys, table, n2, sstep, snsub, sfrac, pp, h, work, on, series,
                series_velocity, p, k * per_window, ks.stride, acc)
        if ks.with_lle:
            _period(redo, model_id, yp, ys, table, n2, sstep, snsub, sfrac, pp, h, work, off,
                    series, series_velocity, p, k * per_window, ks.stride, acc)
        st = _check(y, ks.bound)
        if ks.with_lle and st == STATUS_OK:
            lle_log[p, k] = _renormalize(y, yp, ks.d0)
        k += 1
    return st


def _point(redo, model_id, y, yp, ys, table, n2, sstep, snsub, sfrac, pp, h, work, on, off, p,
           per_window, acc, ring, hist, counts, ks, poincare, series, series_velocity, lle_log,
           perturbed, used):
    """One point from ``y`` (in place): its transient (:func:`_transient`, the periods used
    into ``used[p]``) and its sampled window (:func:`_sample`), with the LLE's perturbed
    trajectory ``yp`` started from ``perturbed[p]`` put back at the distance ``ks.d0``.
    Returns the blow-up status. A C callback (:data:`CALLBACKS`): the one module that holds
    :func:`_period`'s machine code, called once per point."""
    st = _check(y, ks.bound)
    st, n_used = _transient(redo, model_id, y, ys, table, n2, sstep, snsub, sfrac, pp, h, work,
                            off, series, series_velocity, p, per_window, acc, ring, hist,
                            counts, ks, st)
    used[p] = n_used
    if ks.with_lle:
        for d in range(y.shape[0]):
            yp[d] = perturbed[p, d]
        _renormalize(y, yp, ks.d0)
    return _sample(redo, model_id, y, yp, ys, table, n2, sstep, snsub, sfrac, pp, h, work, on,
                   off, p, per_window, acc, ks, poincare, series, series_velocity, lle_log, st)


@njit(**NJIT_FLAGS, no_cfunc_wrapper=True)
def _integrate_chunk(point, redo, inp, y_start, order, source, ks, out):
    """Integrate every point of a chunk: ``inp`` a :class:`PointInputs`, ``ks`` the
    :class:`KernelSettings`, ``out`` the :class:`KernelOutputs` it fills; see
    :func:`workers._run.run_chunk` for the meaning of the results.

    Points are processed in ``order``; point p starts from ``out.final[source[p]]`` when
    ``source[p] >= 0`` (continuation) and from ``y_start[p]`` otherwise, runs its transient
    (:func:`_transient`) and its sampled window (:func:`_sample`). With the LLE, the perturbed
    trajectory starts from ``out.perturbed[p]`` (put back at the distance ``ks.d0``) where that
    row is finite, else from the state offset by ``d0`` along the diagonal, and
    ``out.perturbed[p]`` is left holding its end state, so that a later call continuing the
    point continues the separation already aligned with the most expanding direction.

    Every period of either trajectory goes through :func:`_period`, called with the same
    argument types everywhere (``record`` a plain bool, not a literal), so that it compiles
    once.
    """
    model_id = inp.model_id
    tables = inp.tables
    n_points = tables.shape[0]
    n2 = tables.shape[1] - SPLIT_ROWS
    spp = n2 // 2
    dim = y_start.shape[1]
    y = np.empty(dim)
    yp = np.empty(dim)
    ys = np.empty(dim)  # start state of the current step (backlash-crossing refinement)
    work = np.empty((6, tables.shape[2]))
    acc = np.empty(N_STATS)
    ring = np.empty((ks.max_period + 1, dim))
    # the repeat counts of _settled are the extra last row of hist (whole numbers in floats,
    # exact; cleared by _transient): no np.zeros or integer np.empty to compile
    hist = np.empty((ks.settle + 2, ks.max_period + 1))
    counts = hist[ks.settle + 1]
    on = n_points >= 0  # True and False as plain bools (literals would compile _period twice)
    off = n_points < 0
    per_window = spp // ks.stride  # m0 of _period always a product: an int64, never a literal
    final = out.final
    perturbed = out.perturbed
    for q in range(order.shape[0]):
        p = order[q]
        src = source[p]
        for d in range(dim):
            y[d] = final[src, d] if src >= 0 else y_start[p, d]
            out.initial[p, d] = y[d]
        table = tables[p]
        sstep = inp.split_step[p]
        snsub = inp.split_n_sub[p]
        sfrac = inp.split_fraction[p]
        pr = inp.pparams[p]
        pp = (pr[0], pr[1], pr[2], pr[3], pr[4], pr[5], pr[6], pr[7])
        h = inp.periods[p] / spp
        st = point(redo, model_id, y, yp, ys, table, n2, sstep, snsub, sfrac, pp, h, work, on,
                   off, p, per_window, acc, ring, hist, counts, ks, out.poincare, out.series,
                   out.series_velocity, out.lle_log, perturbed, out.used)
        for c in range(N_STATS):
            out.stats[p, c] = acc[c]
        out.status[p] = st
        for d in range(dim):
            final[p, d] = y[d]
            if ks.with_lle:
                perturbed[p, d] = yp[d]


# The callbacks, compiled as C callbacks of these signatures (``numba.cfunc``) and passed to the
# driver as first-class function arguments: a caller's module holds a function pointer instead
# of a linked copy of the callee's machine code, so each is a compile of its own, which can run
# in a process of its own (:mod:`workers._compile`). Called once per point and once per
# backlash crossing: the kernel measured 1.010 (0.989-1.12) of the directly linked one.
_F1 = types.float64[::1]
_F2 = types.float64[:, ::1]
_I1 = types.int64[::1]
#: :func:`_redo`
REDO_SIGNATURE = types.void(types.int64, _F1, _F1, _F2, types.boolean, types.int64, types.int64,
                            types.int64, types.int64, types.int64, types.UniTuple(types.float64, 8),
                            types.float64, _F2, _I1)
_KS = numba.typeof(KernelSettings(n_transient=0, n_sample=0, stride=1, with_lle=True, d0=0.0,
                                   adaptive=True, settle=0, min_transient=0, max_period=0,
                                   settle_tol=0.0, bound=0.0))
#: :func:`_point` (its first argument the compiled :func:`_redo`)
POINT_SIGNATURE = types.int64(
    types.FunctionType(REDO_SIGNATURE), types.int64, _F1, _F1, _F1, _F2, types.int64, _I1, _I1,
    _F2, types.UniTuple(types.float64, 8), types.float64, _F2, types.boolean, types.boolean,
    types.int64, types.int64, _F1, _F2, _F2, _F1, _KS, types.float64[:, :, ::1], _F2, _F2, _F2,
    _F2, types.int32[::1])
#: the callbacks by name: the plain function and its signature
CALLBACKS = {"point": (_point, POINT_SIGNATURE), "redo": (_redo, REDO_SIGNATURE)}
#: the callbacks' numba types: the driver's first arguments, in the order of CALLBACKS
CALLBACK_TYPES = tuple(types.FunctionType(sig) for _, sig in CALLBACKS.values())
_compiled: dict = {}


def callback(name: str):
    """The compiled callback ``name`` (a key of :data:`CALLBACKS`), compiled or loaded from
    numba's cache once per process; under ``NUMBA_DISABLE_JIT`` the plain Python function."""
    cb = _compiled.get(name)
    if cb is None:
        pyfunc, sig = CALLBACKS[name]
        if numba.config.DISABLE_JIT:
            cb = pyfunc
        else:
            cb = numba.cfunc(sig, cache=True, **CALLBACK_FLAGS)(pyfunc)
        _compiled[name] = cb
    return cb


def callbacks() -> tuple:
    """The driver's first arguments: the compiled callbacks (:func:`_point`, :func:`_redo`)."""
    return tuple(callback(name) for name in CALLBACKS)
