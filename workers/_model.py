"""The model equations of ``../shared/MODEL.md``: the one place they are written.

Two parts:

* :func:`tabulate` evaluates the periodic coefficients of one point at the ``2 N`` half-step
  phases ``s_i = i / (2 N)`` of the mesh period (exact phases from the integer index), once per
  run. Columns: ``kappa`` (mesh stiffness / k_m), ``mu*phi`` (friction factor, ``Ff = mu phi F``
  with ``phi = sum_j lambda_j k_j / k``), ``mu*psi`` (friction moment factor,
  ``sum_j eta_j Ff_j = mu psi F``), ``e`` (static transmission error) and ``de/dtau``. For 'sdof'
  column 3 holds the STE forcing ``sum_j e_j (j Omega)^2 cos(j Omega tau)``.
* :func:`_gear_rhs` and :func:`_sdof_rhs`, the dimensionless right-hand sides (numba, inlined).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._config import INLINE_FLAGS
from .parameters import DimensionlessGroups

MODEL_IDS = {"gear6dof": 0, "sdof": 1}
STATE_SIZE = {"gear6dof": 10, "sdof": 2}
N_COEF = 5
N_POINT_PARAMS = 8
STATE_NAMES = {
    "gear6dof": ("u1", "v1", "u2", "v2", "p", "du1", "dv1", "du2", "dv2", "dp"),
    "sdof": ("x", "dx"),
}


def _cos_sin_table(steps_per_period: int, j: int) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of 2 pi j s at the half-step phases, from exact integer phases."""
    n2 = 2 * steps_per_period
    phase = (j * np.arange(n2, dtype=np.int64)) % n2
    angle = 2.0 * math.pi * phase / n2
    return np.cos(angle), np.sin(angle)


def _pair_terms(g: DimensionlessGroups, s: np.ndarray) -> tuple[np.ndarray, ...]:
    """Exact piecewise stiffness, friction factor phi and friction moment factor psi at phases s.

    Pair 0 sits at roll position xi = s (always in contact), pair 1 at xi = s + 1 (in contact while
    s < eps - 1). In double contact the total stiffness k_d is shared equally.
    """
    d = g.contact_ratio - 1.0
    rho = g.stiffness_ratio
    ks = 1.0 / (1.0 + d * (rho - 1.0))  # k_s / k_m, since k_m = k_s + d (k_d - k_s)
    double = s < d
    kappa = np.where(double, rho * ks, ks)
    w0 = np.where(double, 0.5, 1.0)  # k_0 / k
    w1 = np.where(double, 0.5, 0.0)  # k_1 / k
    xi0, xi1 = s, s + 1.0
    lam0 = np.where(xi0 < g.pitch_point, -1.0, 1.0)
    lam1 = np.where(xi1 < g.pitch_point, -1.0, 1.0)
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


def tabulate(g: DimensionlessGroups, steps_per_period: int) -> np.ndarray:
    """Periodic coefficients of one point at the 2 N half-step phases: array (2 N, 5)."""
    n2 = 2 * steps_per_period
    s = np.arange(n2, dtype=np.int64) / n2
    table = np.zeros((n2, N_COEF))
    omega = g.mesh_frequency
    n_trig = max(len(g.stiffness_harmonics), len(g.ste_harmonics),
                 g.harmonics if g.stiffness_form == "fourier" else 0)
    cos_sin = [_cos_sin_table(steps_per_period, j) for j in range(1, n_trig + 1)]
    harmonic_kappa = np.ones(n2)
    for j, kj in enumerate(g.stiffness_harmonics, start=1):
        harmonic_kappa += kj * cos_sin[j - 1][0]
    if g.model == "sdof":
        table[:, 0] = harmonic_kappa
        for j, ej in enumerate(g.ste_harmonics, start=1):
            table[:, 3] += ej * (j * omega) ** 2 * cos_sin[j - 1][0]
        return table
    if g.stiffness_form == "fourier":
        kappa, phi, psi = _fourier_piecewise(g, g.harmonics, s, cos_sin)
    else:
        kappa, phi, psi = _pair_terms(g, s)
        if g.stiffness_form == "harmonic":
            kappa = harmonic_kappa
    table[:, 0] = kappa
    table[:, 1] = g.friction * phi
    table[:, 2] = g.friction * psi
    for j, ej in enumerate(g.ste_harmonics, start=1):
        c, sn = cos_sin[j - 1]
        table[:, 3] += ej * c
        table[:, 4] -= ej * j * omega * sn
    return table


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


@njit(**INLINE_FLAGS)
def _dte(model_id, y, table, row):
    """Dynamic transmission error X (half-backlash units) and its tau-derivative."""
    if model_id == 0:
        return y[1] - y[3] + y[4] - table[row, 3], y[6] - y[8] + y[9] - table[row, 4]
    return y[0], y[1]


@njit(**INLINE_FLAGS)
def _gear_rhs(y, table, row, pp):
    """gear6dof right-hand side (MODEL.md, 'Dimensionless form') as a tuple.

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


@njit(**INLINE_FLAGS)
def _sdof_rhs(y, table, row, pp):
    """sdof (Kahraman-Singh) right-hand side: X'' = FT + forcing - 2 zeta X' - kappa f(X)."""
    x = y[0]
    fx = x - min(1.0, max(-1.0, x))
    return (y[1], pp[7] + table[row, 3] - pp[6] * y[1] - table[row, 0] * fx)
