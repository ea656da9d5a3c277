"""The model equations of ``docs/model.md``: the one place they are written.

Three parts:

* :func:`tabulate` evaluates the periodic coefficients of one point at the ``2 N`` half-step
  phases ``s_i = i / (2 N)`` of the mesh period (exact phases from the integer index), once per
  run. Columns: ``kappa`` (mesh stiffness / k_m), ``mu*phi`` (friction factor, ``Ff = mu phi F``
  with ``phi = sum_j lambda_j k_j / k``), ``mu*psi`` (friction moment factor,
  ``sum_j eta_j Ff_j = mu psi F``), ``e`` (static transmission error) and ``de/dtau``. For 'sdof'
  column 3 holds the STE forcing ``sum_j e_j (j Omega)^2 cos(j Omega tau)``.
* :func:`tabulate_splits` builds, once per run, the extra rows for the few steps of a period
  that contain a switch of the exact piecewise coefficients (the contact-ratio change at
  ``s = eps - 1`` and at ``s = 0``, the pitch point): such a step is integrated as RK4 substeps
  that end at the switch, each with the coefficients of its own side, so that RK4 keeps its
  order (a step straddling a jump makes an O(h) error that depends on where the switch falls
  in it: erratic, first order at worst; tests/test_switch_splitting.py measures 4 with it).
* :func:`_gear_rhs` and :func:`_sdof_rhs`, the dimensionless right-hand sides (numba; compiled
  once each and inlined by LLVM into the RK4 step, which is cheaper to compile than numba's
  IR inlining and as fast).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._config import INNER_FLAGS
from .parameters import STATE_NAMES, STATE_SIZE, DimensionlessGroups  # noqa: F401

MODEL_IDS = {"gear6dof": 0, "sdof": 1}
N_COEF = 5
N_POINT_PARAMS = 8
MAX_SPLITS = 4  # steps per period that contain a coefficient switch (at most 3 switches)
MAX_SUBSTEPS = 4  # RK4 substeps of one such step


def _cos_sin_table(steps_per_period: int, j: int) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of 2 pi j s at the half-step phases, from exact integer phases."""
    n2 = 2 * steps_per_period
    phase = (j * np.arange(n2, dtype=np.int64)) % n2
    angle = 2.0 * math.pi * phase / n2
    return np.cos(angle), np.sin(angle)


def _pair_terms(g: DimensionlessGroups, s: np.ndarray,
                side: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """Exact piecewise stiffness, friction factor phi and friction moment factor psi at phases s.

    Pair 0 sits at roll position xi = s (always in contact), pair 1 at xi = s + 1 (in contact while
    s < eps - 1). In double contact the total stiffness k_d is shared equally.

    ``side`` (default ``s``) are the phases that select the piece: the contact state and the
    friction directions are those at ``side``, the arms are evaluated at ``s``. A phase ``side``
    inside the piece that ends (or starts) at a switch ``s`` gives the one-sided value there; by
    default a switch phase gets the value of the piece that starts at it.
    """
    side = s if side is None else side
    d = g.contact_ratio - 1.0
    rho = g.stiffness_ratio
    ks = 1.0 / (1.0 + d * (rho - 1.0))  # k_s / k_m, since k_m = k_s + d (k_d - k_s)
    double = side < d
    kappa = np.where(double, rho * ks, ks)
    w0 = np.where(double, 0.5, 1.0)  # k_0 / k
    w1 = np.where(double, 0.5, 0.0)  # k_1 / k
    xi0, xi1 = s, s + 1.0
    lam0 = np.where(side < g.pitch_point, -1.0, 1.0)
    lam1 = np.where(side + 1.0 < g.pitch_point, -1.0, 1.0)
    phi = lam0 * w0 + lam1 * w1
    psi = g.eta(xi0) * lam0 * w0 + g.eta(xi1) * lam1 * w1
    return kappa, phi, psi


def _fourier_piecewise(g: DimensionlessGroups, harmonics: int, s: np.ndarray,
                       cos_sin: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...]:
    """The exact pair terms truncated to ``harmonics`` Fourier harmonics (period expansion).

    The exact terms are piecewise linear in s between the switch phases (contact ratio and pitch
    point), so their Fourier coefficients are integrated exactly segment by segment.
    """
    d = g.contact_ratio - 1.0
    breaks = {0.0, 1.0, d}
    for xp in (g.pitch_point, g.pitch_point - 1.0):
        if 0.0 < xp < 1.0:
            breaks.add(xp)
    edges = np.array(sorted(breaks))
    out = []
    for which in range(3):
        coef = np.zeros(harmonics + 1, dtype=complex)
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            # value and slope of the linear piece, from two interior points
            sa, sb = a + (b - a) / 3, a + 2 * (b - a) / 3
            fa = _pair_terms(g, np.array([sa]))[which][0]
            fb = _pair_terms(g, np.array([sb]))[which][0]
            beta = (fb - fa) / (sb - sa)
            alpha = fa - beta * sa
            coef[0] += alpha * (b - a) + beta * (b * b - a * a) / 2
            j = np.arange(1, harmonics + 1)
            w = 2 * math.pi * j

            def anti(x, w=w, alpha=alpha, beta=beta):
                return np.exp(-1j * w * x) * ((alpha + beta * x) / (-1j * w) + beta / w**2)

            coef[1:] += anti(b) - anti(a)
        series = np.full_like(s, coef[0].real)
        for jj in range(1, harmonics + 1):
            c, sn = cos_sin[jj - 1]
            series += 2 * (coef[jj].real * c - coef[jj].imag * sn)
        out.append(series)
    return tuple(out)


def _trig_at(s: np.ndarray, n_trig: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """cos and sin of 2 pi j s, j = 1 .. n_trig, at arbitrary phases s (taken modulo 1)."""
    s = np.mod(s, 1.0)
    return [(np.cos(2.0 * math.pi * j * s), np.sin(2.0 * math.pi * j * s))
            for j in range(1, n_trig + 1)]


def _n_trig(g: DimensionlessGroups) -> int:
    return max(len(g.stiffness_harmonics), len(g.ste_harmonics),
               g.harmonics if g.stiffness_form == "fourier" else 0)


def _harmonic_kappa(g: DimensionlessGroups, cos_sin: list[tuple[np.ndarray, np.ndarray]],
                    n: int) -> np.ndarray:
    """kappa = 1 + sum_j kappa_j cos(2 pi j s) at the n phases of ``cos_sin``."""
    kappa = np.ones(n)
    for j, kj in enumerate(g.stiffness_harmonics, start=1):
        kappa = kappa + kj * cos_sin[j - 1][0]
    return kappa


def _exact_rows(g: DimensionlessGroups, s: np.ndarray, side: np.ndarray | None,
                cos_sin: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """gear6dof coefficient rows (kappa, mu phi, mu psi, e, de/dtau) of the exact piecewise forms
    ('rectangular', 'harmonic') at phases ``s``, on the pieces selected by ``side``
    (:func:`_pair_terms`); ``cos_sin`` from :func:`_cos_sin_table` or :func:`_trig_at`."""
    rows = np.zeros((len(s), N_COEF))
    kappa, phi, psi = _pair_terms(g, s, side)
    if g.stiffness_form == "harmonic":
        kappa = _harmonic_kappa(g, cos_sin, len(s))
    rows[:, 0] = kappa
    rows[:, 1] = g.friction * phi
    rows[:, 2] = g.friction * psi
    _ste_columns(g, cos_sin, rows)
    return rows


def _ste_columns(g: DimensionlessGroups, cos_sin: list[tuple[np.ndarray, np.ndarray]],
                 rows: np.ndarray) -> None:
    """Add the static transmission error e and de/dtau (columns 3, 4) to gear6dof rows."""
    for j, ej in enumerate(g.ste_harmonics, start=1):
        c, sn = cos_sin[j - 1]
        rows[:, 3] += ej * c
        rows[:, 4] -= ej * j * g.mesh_frequency * sn


def tabulate(g: DimensionlessGroups, steps_per_period: int) -> np.ndarray:
    """Periodic coefficients of one point at the 2 N half-step phases: array (2 N, 5)."""
    n2 = 2 * steps_per_period
    s = np.arange(n2, dtype=np.int64) / n2
    cos_sin = [_cos_sin_table(steps_per_period, j) for j in range(1, _n_trig(g) + 1)]
    if g.model == "sdof":
        table = np.zeros((n2, N_COEF))
        table[:, 0] = _harmonic_kappa(g, cos_sin, n2)
        for j, ej in enumerate(g.ste_harmonics, start=1):
            table[:, 3] += ej * (j * g.mesh_frequency) ** 2 * cos_sin[j - 1][0]
        return table
    if g.stiffness_form != "fourier":
        return _exact_rows(g, s, None, cos_sin)
    table = np.zeros((n2, N_COEF))
    kappa, phi, psi = _fourier_piecewise(g, g.harmonics, s, cos_sin)
    table[:, 0] = kappa
    table[:, 1] = g.friction * phi
    table[:, 2] = g.friction * psi
    _ste_columns(g, cos_sin, table)
    return table


def switch_phases(g: DimensionlessGroups) -> list[float]:
    """Phases in (0, 1] where the tabulated coefficients jump (1 stands for the switch at 0).

    Only the exact piecewise forms of 'gear6dof' have switches: the contact-ratio change at
    ``s = 0`` (a pair enters) and ``s = eps - 1`` (a pair leaves), and the pitch point of pair 0
    (``s = xi_P``) or of pair 1 (``s = xi_P - 1``). A candidate is kept only if the coefficients
    of the pieces on its two sides differ there (no friction: no pitch-point switch).
    """
    if g.model != "gear6dof" or g.stiffness_form == "fourier":
        return []
    d = g.contact_ratio - 1.0
    cands = {1.0, d}
    for xp in (g.pitch_point, g.pitch_point - 1.0):
        if 0.0 < xp < 1.0:
            cands.add(xp)
    edges = [0.0, *sorted(c for c in cands if 0.0 < c <= 1.0)]
    mids = [0.5 * (a + b) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    left_phase = np.array(edges[1:])
    left = _exact_rows(g, left_phase, np.array(mids), _trig_at(left_phase, _n_trig(g)))
    # the piece after the last switch (s = 1) is the first piece of the next period, at s = 0
    right_phase = np.array([*edges[1:-1], 0.0])
    right = _exact_rows(g, right_phase, np.array([*mids[1:], mids[0]]),
                        _trig_at(right_phase, _n_trig(g)))
    return [sigma for sigma, lo, hi in zip(edges[1:], left, right, strict=True)
            if not np.array_equal(lo, hi)]


def tabulate_splits(g: DimensionlessGroups, steps_per_period: int) -> tuple[np.ndarray, ...]:
    """Extra coefficient rows of the steps of one period that contain a switch.

    Step i covers the phases ``[i / N, (i + 1) / N]``. A step with switches ``sigma`` in
    ``(i / N, (i + 1) / N]`` is integrated as RK4 substeps between its ends and the switches
    strictly inside it; each substep takes its start, mid and end coefficients from the formula
    of its own piece (:func:`_pair_terms` with ``side`` = the substep's mid phase). A switch on
    the end of a step (e.g. ``s = 1``, a pair entering) thus gives that step its left-sided end
    value, where the table holds the right-sided value for the step that starts there.

    Returns
    -------
    step : int64 (MAX_SPLITS + 1,)
        Indices of the split steps, increasing, padded with N (never reached).
    n_sub : int64 (MAX_SPLITS,)
        Number of substeps of each split step.
    fraction : float (MAX_SPLITS, MAX_SUBSTEPS)
        Substep lengths as fractions of the step.
    rows : float (MAX_SPLITS, MAX_SUBSTEPS, 3, N_COEF)
        Coefficient rows (start, mid, end) of each substep, columns as :func:`tabulate`.
    """
    n = steps_per_period
    n2 = 2 * n
    step = np.full(MAX_SPLITS + 1, n, dtype=np.int64)
    n_sub = np.zeros(MAX_SPLITS, dtype=np.int64)
    fraction = np.zeros((MAX_SPLITS, MAX_SUBSTEPS))
    rows = np.zeros((MAX_SPLITS, MAX_SUBSTEPS, 3, N_COEF))
    by_step: dict[int, list[float]] = {}
    for sigma in switch_phases(g):
        i = min(n - 1, max(0, math.ceil(sigma * n) - 1))
        while i > 0 and (2 * i) / n2 >= sigma:  # the same float phases as the table rows
            i -= 1
        while (2 * i + 2) / n2 < sigma:
            i += 1
        by_step.setdefault(i, []).append(sigma)
    for k, i in enumerate(sorted(by_step)):
        start, end = (2 * i) / n2, (2 * i + 2) / n2
        edges = [start, *sorted(x for x in by_step[i] if x < end), end]
        for j, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
            mid = 0.5 * (a + b)
            phase = np.array([a, mid, b])
            rows[k, j] = _exact_rows(g, phase, np.full(3, mid), _trig_at(phase, _n_trig(g)))
            fraction[k, j] = (b - a) * n
        n_sub[k] = len(edges) - 1
        step[k] = i
    return step, n_sub, fraction, rows


def point_parameters(g: DimensionlessGroups) -> np.ndarray:
    """The constant coefficients of one point, in the order the kernel reads them."""
    wb1, wb2, zb = g.support_frequency_1, g.support_frequency_2, g.support_damping
    return np.array([2 * zb * wb1, wb1**2, 2 * zb * wb2, wb2**2, g.mass_ratio_1,
                     g.mass_ratio_2, 2 * g.mesh_damping, g.load])


def initial_state(g: DimensionlessGroups) -> np.ndarray:
    """State with DTE ``x0`` and DTE velocity ``v0``; bearings at their static deflection."""
    if g.model == "sdof":
        return np.array([g.x0, g.v0])
    y = np.zeros(10)
    y[1] = -g.mass_ratio_1 * g.load / g.support_frequency_1**2
    y[3] = g.mass_ratio_2 * g.load / g.support_frequency_2**2
    e0 = sum(g.ste_harmonics)
    y[4] = g.x0 + e0 - (y[1] - y[3])
    y[9] = g.v0  # de/dtau = 0 at tau = 0 for a cosine STE
    return y


@njit(**INNER_FLAGS)
def _dte(model_id, y, table, row):
    """Dynamic transmission error X (half-backlash units) and its tau-derivative (compiled
    once and inlined by LLVM where the kernel calls it)."""
    if model_id == 0:
        return y[1] - y[3] + y[4] - table[row, 3], y[6] - y[8] + y[9] - table[row, 4]
    return y[0], y[1]


@njit(**INNER_FLAGS)
def _gear_rhs(y, table, row, pp):
    """gear6dof right-hand side (docs/model.md, 'Dimensionless form') as a tuple.

    ``y`` = (u1, v1, u2, v2, p) and their tau-derivatives; ``pp`` = (2 zeta_b1 wb1, wb1^2,
    2 zeta_b2 wb2, wb2^2, m_e/m1, m_e/m2, 2 zeta_h, FT); the periodic coefficients are row ``row``
    of the :func:`tabulate` table (kappa, mu phi, mu psi, e, de/dtau).
    """
    x = y[1] - y[3] + y[4] - table[row, 3]
    xd = y[6] - y[8] + y[9] - table[row, 4]
    fx = x - min(1.0, max(-1.0, x))  # backlash, both flanks
    force = table[row, 0] * fx + pp[6] * xd  # F = kappa f(X) + 2 zeta_h X'
    friction = table[row, 1] * force  # sum_j Ff_j = mu phi F
    return (
        y[5],
        y[6],
        y[7],
        y[8],
        y[9],
        -pp[0] * y[5] - pp[1] * y[0] + pp[4] * friction,
        -pp[0] * y[6] - pp[1] * y[1] - pp[4] * force,
        -pp[2] * y[7] - pp[3] * y[2] - pp[5] * friction,
        -pp[2] * y[8] - pp[3] * y[3] + pp[5] * force,
        pp[7] - force - table[row, 2] * force,  # p'' = FT - F - mu psi F
    )


@njit(**INNER_FLAGS)
def _sdof_rhs(y, table, row, pp):
    """sdof (Kahraman-Singh) right-hand side: X'' = FT + forcing - 2 zeta X' - kappa f(X)."""
    x = y[0]
    fx = x - min(1.0, max(-1.0, x))
    return (y[1], pp[7] + table[row, 3] - pp[6] * y[1] - table[row, 0] * fx)
