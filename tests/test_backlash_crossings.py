"""RK4 keeps its fourth order when the DTE crosses a backlash boundary ``X = +-1`` in a step.

The backlash force ``f(X) = X - clip(X, -1, 1)`` has a kink at ``X = +-1``; a fixed RK4 step
straddling it converges only at about second order, erratically (the error constant depends on
where the kink falls in the step: :func:`test_plain_rk4_across_the_kinks_is_not_fourth_order`).
The kernel redoes such a step as two substeps that meet at the crossing.

Two kinds of truth, never the kernel itself: the settled orbits of tests/naive.py (DOP853, rtol
1e-10, crossings located as events; the cases are those of tests/test_kernel_sdof.py), and short
runs from a fixed state against a solve_ivp reference written out here from docs/model.md (rtol
1e-12, each contact region integrated with its own smooth right-hand side between the crossing
events), where the order is read off the errors at 32 .. 256 steps per period.
"""

from __future__ import annotations

import math
from functools import cache

import naive
import numpy as np
from scipy.integrate import solve_ivp
from workers_settings import KERNEL_ONLY

import workers

KS = {"mesh_damping": 0.05, "load": 0.1, "stiffness_harmonics": (0.2,),
      "ste_harmonics": (0.2,), "x0": 0.5, "v0": 0.0}
BACKSIDE = {**KS, "load": 0.05, "stiffness_harmonics": (0.1,), "ste_harmonics": (0.5,),
            "mesh_frequency": 0.6}
SEPARATED = {**KS, "mesh_frequency": 0.8}
TRANSIENT = 300
SAMPLES = 8
STEPS = (64, 128, 256, 512)


@cache
def _naive(case: str) -> tuple[np.ndarray, np.ndarray]:
    """Naive Poincare DTE samples and one dense period of DTE on the settled orbit."""
    params = BACKSIDE if case == "backside" else SEPARATED
    m = naive.make_model("sdof", params)
    section = naive.poincare(m, naive.initial_state(m, params["x0"], params["v0"]),
                             TRANSIENT, SAMPLES)
    dense = naive.simulate(m, section[-1], 1, dense=512)["states"][:, 0]
    return section[:, 0], dense


def _errors(params: dict, reference: np.ndarray) -> np.ndarray:
    errors = []
    for steps in STEPS:
        settings = workers.Integration(
            **KERNEL_ONLY, steps_per_period=steps, transient_periods=TRANSIENT,
            sample_periods=SAMPLES, max_period=4, lle=False, spectrum_samples_per_period=8)
        r = workers.run_point("sdof", params, integration=settings)
        errors.append(np.max(np.abs(r.poincare_dte - reference)))
    return np.array(errors)


def _slope(steps, errors) -> float:
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0])


def test_separated_case_converges_at_fourth_order():
    section, dense = _naive("separated")
    assert naive.find_period(section, 1e-8, 4) == 1  # a period-1 orbit...
    assert dense.min() < 1.0 < dense.max()  # ...that loses and regains contact every period
    errors = _errors(SEPARATED, section)
    assert np.all(np.diff(errors) < 0)
    assert _slope(STEPS, errors) < -3.5  # observed -3.88 (2026-12-16)
    assert errors[2] < 2e-8  # observed 3.3e-9 at 256 steps (2026-12-16)


def test_backside_case_converges_at_fourth_order():
    section, dense = _naive("backside")
    assert naive.find_period(section, 1e-8, 4) == 1
    assert dense.min() < -1.0 and dense.max() > 1.0  # both flanks: four crossings a period
    errors = _errors(BACKSIDE, section)
    assert np.all(np.diff(errors) < 0)
    # observed 3.8e-7, 3.6e-7, 3.9e-8, 2.3e-9 (2026-12-16): at 64 steps (h omega ~ 0.16 in
    # contact) RK4 is not yet asymptotic on this orbit (the error dips near 72 steps), so the
    # order is fitted from 128
    assert _slope(STEPS[1:], errors[1:]) < -3.5  # observed -3.63 (2026-12-16)
    assert errors[0] < 2e-6 and errors[-1] < 1e-8


# ------------------------------------------------------------- short runs, order of the error
SHORT_STEPS = (32, 64, 128, 256)
SHORT_PERIODS = 8
#: contact region (1 tooth contact, 0 separated, -1 back-side contact) -> the boundaries that
#: leave it, as (level, sign of the change of X - level, region entered)
EXITS = {0: ((1.0, 1, 1), (-1.0, -1, -1)), 1: ((1.0, -1, 0),), -1: ((-1.0, 1, 0),)}


def _harmonics(coefficients, omega: float, t: float, power: int = 0) -> float:
    """sum_j c_j (j omega)^power cos(j omega t)."""
    return sum(c * (j * omega) ** power * math.cos(j * omega * t)
               for j, c in enumerate(coefficients, start=1))


def _reference(rhs, dte, y0: np.ndarray, period: float, n_periods: int):
    """States at tau = 0, T, .., n_periods T and the crossings (time, level), from solve_ivp
    (DOP853, rtol 1e-12) with ``rhs(region)`` smooth in each contact region and the crossings
    of ``dte(t, y) = +-1`` located as terminal events."""
    def leave(level, direction):
        def event(t, y):
            return dte(t, y) - level
        event.terminal, event.direction = True, direction
        return event

    y = np.array(y0, dtype=float)
    x = dte(0.0, y)
    region = 0 if abs(x) < 1.0 else int(np.sign(x))
    t, strobe, crossings = 0.0, [y.copy()], []
    for n in range(n_periods):
        end = (n + 1) * period
        while True:
            exits = EXITS[region]
            sol = solve_ivp(rhs(region), (t, end), y, method="DOP853", rtol=1e-12, atol=1e-14,
                            events=[leave(level, d) for level, d, _ in exits])
            hit = [k for k, te in enumerate(sol.t_events) if te.size]
            if not hit:
                t, y = end, sol.y[:, -1]
                break
            k = hit[0]
            t, y = sol.t_events[k][0], sol.y_events[k][0]
            crossings.append((t, exits[k][0]))
            region = exits[k][2]
        strobe.append(y.copy())
    return np.array(strobe), crossings


def _sdof_rhs(p: dict):
    """docs/model.md: X'' + 2 zeta_h X' + kappa(tau) f(X) = FT + sum_j e_j (j Omega)^2
    cos(j Omega tau), kappa = 1 + sum_j kappa_j cos(j Omega tau), f linear in each region."""
    omega, zeta, load = p["mesh_frequency"], p["mesh_damping"], p["load"]

    def rhs(region):
        def f(t, y):
            kappa = 1.0 + _harmonics(p["stiffness_harmonics"], omega, t)
            force = load + _harmonics(p["ste_harmonics"], omega, t, 2)
            backlash = y[0] - region if region else 0.0
            return [y[1], force - 2.0 * zeta * y[1] - kappa * backlash]
        return f
    return rhs


def _gear_rhs(m: naive.Model):
    """docs/model.md's 5-DOF equations without friction (Ff = 0), 'harmonic' stiffness:
    state [u1, v1, u2, v2, p, u1', v1', u2', v2', p'], X = v1 - v2 + p - e(tau),
    F = kappa(tau) f(X) + 2 zeta_h X'. Only the dimensionless groups come from naive."""
    omega = m.omega

    def dte(t, y):
        return y[1] - y[3] + y[4] - _harmonics(m.ste, omega, t)

    def rhs(region):
        def f(t, y):
            kappa = 1.0 + _harmonics(m.kappa_h, omega, t)
            de = -sum(c * j * omega * math.sin(j * omega * t)
                      for j, c in enumerate(m.ste, start=1))
            x = dte(t, y)
            force = kappa * (x - region if region else 0.0) + 2.0 * m.zeta_h * (
                y[6] - y[8] + y[9] - de)
            c1, c2 = 2.0 * m.zeta_b1 * m.wb1, 2.0 * m.zeta_b2 * m.wb2
            return [y[5], y[6], y[7], y[8], y[9],
                    -c1 * y[5] - m.wb1 ** 2 * y[0],
                    -c1 * y[6] - m.wb1 ** 2 * y[1] - m.r1 * force,
                    -c2 * y[7] - m.wb2 ** 2 * y[2],
                    -c2 * y[8] - m.wb2 ** 2 * y[3] + m.r2 * force,
                    m.load - force]
        return f
    return rhs, dte


def _kernel_errors(model: str, params: dict, y0: np.ndarray, reference: np.ndarray):
    """Max error over the period-end states of the kernel at each of SHORT_STEPS: a run from
    ``y0`` without transient, one sampled window of SHORT_PERIODS periods."""
    errors = []
    for steps in SHORT_STEPS:
        settings = workers.Integration(
            **KERNEL_ONLY, steps_per_period=steps, transient_periods=0,
            sample_periods=SHORT_PERIODS, max_period=SHORT_PERIODS // 2, lle=False)
        r = workers.run_point(model, params, integration=settings, initial_state=y0)
        states = np.vstack([r.poincare_state, r.final_state[None]])
        errors.append(np.max(np.abs(states - reference)))
    return np.array(errors)


def _orders(errors: np.ndarray) -> np.ndarray:
    """Observed order of each halving of the step, log2(e(h) / e(h / 2))."""
    return np.log2(errors[:-1] / errors[1:])


@cache
def _backside_short() -> tuple[np.ndarray, np.ndarray, list]:
    y0 = np.array([BACKSIDE["x0"], BACKSIDE["v0"]])
    strobe, crossings = _reference(_sdof_rhs(BACKSIDE), lambda t, y: y[0], y0,
                                   2.0 * math.pi / BACKSIDE["mesh_frequency"], SHORT_PERIODS)
    return y0, strobe, crossings


def test_sdof_short_run_across_both_flanks_has_fourth_order():
    """The back-side case from X = 0.5 at rest: 27 crossings of both boundaries in 8 periods
    (15 of X = 1, 12 of X = -1)."""
    y0, reference, crossings = _backside_short()
    levels = [level for _, level in crossings]
    assert levels.count(1.0) >= 8 and levels.count(-1.0) >= 8
    errors = _kernel_errors("sdof", BACKSIDE, y0, reference)
    # observed 2.6e-3, 1.2e-4, 6.0e-6, 3.4e-7: orders 4.45, 4.28, 4.13 (2026-12-16)
    assert np.all(_orders(errors) > 3.5)
    assert errors[-1] < 2e-6


def test_gear6dof_short_run_across_the_contact_boundary_has_fourth_order():
    """gear6dof without friction, 'harmonic' stiffness (no coefficient switch, so only the
    backlash kinks can lower the order), Omega 1.5 from X = 0.5 with static bearings: 11
    crossings of X = 1 in 8 periods. (The reference agrees with naive's to 3e-15.)"""
    params = {"mesh_frequency": 1.5, "friction": 0.0, "stiffness_form": "harmonic",
              "stiffness_harmonics": (0.2,)}
    m = naive.make_model("gear6dof", params)
    y0 = naive.initial_state(m, 0.5, 0.0, static_bearings=True)
    rhs, dte = _gear_rhs(m)
    reference, crossings = _reference(rhs, dte, y0, m.period, SHORT_PERIODS)
    assert [level for _, level in crossings].count(1.0) >= 8
    errors = _kernel_errors("gear6dof", params, y0, reference)
    # observed 5.9e-6, 3.7e-7, 2.5e-8, 1.6e-9: orders 3.97, 3.93, 3.96 (2026-12-16)
    assert np.all(_orders(errors) > 3.5)
    assert errors[-1] < 1e-8


def _plain_rk4(p: dict, y0: np.ndarray, steps: int, n_periods: int) -> np.ndarray:
    """Fixed-step classical RK4 of the sdof equation with no special step at the kinks."""
    omega, zeta, load = p["mesh_frequency"], p["mesh_damping"], p["load"]

    def f(t, y):
        kappa = 1.0 + _harmonics(p["stiffness_harmonics"], omega, t)
        force = load + _harmonics(p["ste_harmonics"], omega, t, 2)
        backlash = y[0] - min(max(y[0], -1.0), 1.0)
        return np.array([y[1], force - 2.0 * zeta * y[1] - kappa * backlash])

    period = 2.0 * math.pi / omega
    h = period / steps
    y = np.array(y0, dtype=float)
    out = [y.copy()]
    for n in range(n_periods):
        for i in range(steps):
            t = n * period + i * h
            k1 = f(t, y)
            k2 = f(t + 0.5 * h, y + 0.5 * h * k1)
            k3 = f(t + 0.5 * h, y + 0.5 * h * k2)
            k4 = f(t + h, y + h * k3)
            y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out.append(y.copy())
    return np.array(out)


def test_plain_rk4_across_the_kinks_is_not_fourth_order():
    """Why the kernel refines the crossing steps: on the same run, RK4 without the refinement
    converges erratically at about second order, far less accurate than the kernel."""
    y0, reference, _ = _backside_short()
    errors = np.array([np.max(np.abs(_plain_rk4(BACKSIDE, y0, n, SHORT_PERIODS) - reference))
                       for n in SHORT_STEPS])
    slope = _slope(SHORT_STEPS, errors)
    # observed 2.5e-2, 8.8e-3, 8.5e-4, 2.9e-4: orders 1.51, 3.37, 1.54, fitted 2.26; 860x the
    # kernel's error at 256 steps (2026-12-16)
    assert -3.0 < slope < -1.5
    assert errors[-1] > 100 * _kernel_errors("sdof", BACKSIDE, y0, reference)[-1]
