"""The compiled ``sdof`` kernel against independent truth (tests/naive.py, analytic limits).

The reference is scipy ``solve_ivp`` (DOP853, rtol 1e-10, atol 1e-12) integrated piece by piece,
with the backlash boundaries located as events (tests/naive.py). Cases are Kahraman-Singh-like:
light mesh damping, load 0.1, stiffness modulation and STE; each case's character (period-1,
period-2, chaotic) is established with the naive code itself, not with workers.
"""

from __future__ import annotations

import math
from functools import cache

import naive
import numpy as np
import pytest
from workers_settings import KERNEL_ONLY

import workers

# Kahraman-Singh-like oscillator: zeta 0.05, load 0.1, kappa_1 0.2, e_1 0.2 (half-backlash units)
KS = {"mesh_damping": 0.05, "load": 0.1, "stiffness_harmonics": (0.2,),
      "ste_harmonics": (0.2,), "x0": 0.5, "v0": 0.0}
TRANSIENT = 300
SAMPLES = 64
SETTINGS = workers.Integration(**KERNEL_ONLY, steps_per_period=256, transient_periods=TRANSIENT,
                               sample_periods=SAMPLES, max_period=16)


@cache
def _naive_section(omega: float, **extra) -> tuple[naive.Model, np.ndarray]:
    """Naive Poincare states of the KS case at ``omega`` (same initial state as workers)."""
    params = {**KS, "mesh_frequency": omega, **extra}
    m = naive.make_model("sdof", params)
    y0 = naive.initial_state(m, params["x0"], params["v0"])
    return m, naive.poincare(m, y0, TRANSIENT, SAMPLES)


def _workers_point(omega: float, integration: workers.Integration = SETTINGS, **extra):
    return workers.run_point("sdof", {**KS, "mesh_frequency": omega, **extra},
                             integration=integration)


# bound: observed 4.0e-8 (no separation; h = T / 256 is 4.4x longer at Omega 0.5) and 1.1e-10
# (separation) at 256 steps per period (2026-12-16)
@pytest.mark.parametrize("omega, separates, bound", [(0.5, False, 2e-7), (2.2, True, 1e-9)],
                         ids=["no-separation", "separation"])
def test_period1_poincare_matches_solve_ivp(omega, separates, bound):
    m, section = _naive_section(omega)
    assert naive.find_period(section[:, 0], 1e-8, 16) == 1  # truly period-1
    # the case does (not) lose tooth contact: check on a dense naive period
    dense = naive.simulate(m, section[-1], 1, dense=512)
    assert (dense["states"][:, 0].min() < 1.0) == separates
    r = _workers_point(omega)
    assert r.period == 1 and r.regime == "periodic"
    np.testing.assert_allclose(r.poincare_dte, section[:, 0], rtol=0, atol=bound)


def test_backside_contact_period1_matches_solve_ivp():
    """Double-sided impacts (load 0.05, e_1 0.5, Omega 0.6): tooth separation and back-side
    contact in every mesh period. Steps that cross a backlash kink are redone in substeps meeting
    at the crossing, so the error keeps falling like h^4 (observed 390x from 256 to 1024 steps)."""
    extra = {"load": 0.05, "stiffness_harmonics": (0.1,), "ste_harmonics": (0.5,)}
    m, section = _naive_section(0.6, **extra)
    assert naive.find_period(section[:, 0], 1e-8, 16) == 1
    x = naive.simulate(m, section[-1], 1, dense=256)["states"][:, 0]  # 256 samples / period
    assert x.min() < -1.0  # really hits the back flank
    errors = []
    for steps in (256, 1024):
        settings = workers.Integration(
            **KERNEL_ONLY, steps_per_period=steps, transient_periods=TRANSIENT,
            sample_periods=SAMPLES, max_period=16)
        r = workers.run_point("sdof", {**KS, "mesh_frequency": 0.6, **extra},
                              integration=settings)
        assert r.regime == "periodic" and r.period == 1
        errors.append(np.max(np.abs(r.poincare_dte - section[:, 0])))
        assert r.backside_fraction == pytest.approx(np.mean(x < -1.0), abs=2 / 256)
        assert r.separation_fraction == pytest.approx(np.mean(np.abs(x) < 1.0), abs=2 / 256)
        # observed 2.2e-8 (256 steps), 1.2e-10 (1024) relative (2026-12-16)
        assert r.dte_rms == pytest.approx(np.std(x), rel=2e-7)
    assert errors[0] < 2e-7  # observed 3.9e-8 at 256 steps per period (2026-12-16)
    assert errors[1] < 1e-9  # observed 1.0e-10 at 1024: fourth order across the kinks


# bound: observed 1.1e-10 (period 1) and 6.4e-9 (period 2) at 256 steps per period (2026-12-16)
@pytest.mark.parametrize("omega, period, regime, bound", [
    (2.2, 1, "periodic", 1e-9), (1.05, 2, "subharmonic", 3e-8), (1.4, 0, "chaotic", None)])
def test_period_agrees_with_solve_ivp(omega, period, regime, bound):
    m, section = _naive_section(omega)
    assert naive.find_period(section[:, 0], 1e-6, 16) == period
    r = _workers_point(omega)
    assert r.period == period
    assert r.regime == regime
    if period:
        np.testing.assert_allclose(r.poincare_dte, section[:, 0], rtol=0, atol=bound)
    else:
        # chaos, established independently: naive Benettin LLE (tangent equation) > 0
        lle, _ = naive.lle(m, section[-1], TRANSIENT + SAMPLES - 1, 150)
        assert lle > 0.03  # observed 0.079
        assert r.lle > 0.0
        # finite-time exponents of two different stretches of a chaotic orbit (64 periods
        # here, 150 for naive): observed 0.100 vs 0.079 (2026-12-16), a thin margin
        assert r.lle == pytest.approx(lle, rel=0.3)


LLE_CASES = [
    ({"mesh_frequency": 0.5}, 1),                       # no separation
    ({"mesh_frequency": 0.8}, 1),                       # separates 56% of the time
    ({"mesh_frequency": 2.2}, 1),                       # separates 39% of the time
    ({"mesh_frequency": 1.05}, 2),                      # period-2
    ({"mesh_frequency": 0.6, "mesh_damping": 0.02, "ste_harmonics": (0.1,)}, 1),
    ({"mesh_frequency": 0.6, "load": 0.05, "stiffness_harmonics": (0.1,),  # back-side contact
      "ste_harmonics": (0.5,)}, 1),
]


@pytest.mark.parametrize("extra, period", LLE_CASES,
                         ids=["no-separation", "separation-56%", "separation-39%", "period-2",
                              "zeta=0.02", "back-side"])
def test_stable_periodic_lle_is_minus_damping(extra, period):
    zeta = extra.get("mesh_damping", KS["mesh_damping"])
    omega = extra["mesh_frequency"]
    rest = {k: v for k, v in extra.items() if k != "mesh_frequency"}
    m, section = _naive_section(omega, **rest)
    assert naive.find_period(section[:, 0], 1e-6, 16) == period
    # Independent truth: the Floquet multipliers of the naive orbit are a complex pair of
    # modulus exp(-zeta n T) (trace of the Jacobian is -2 zeta), so LLE = -zeta exactly.
    mono, _ = naive.monodromy(m, section[0], TRANSIENT, period)
    mu = np.linalg.eigvals(mono)
    assert abs(mu[0].imag) > 1e-3
    exact = math.log(np.max(np.abs(mu))) / (period * m.period)
    assert exact == pytest.approx(-zeta, rel=5e-9)  # observed up to 7.8e-10 (2026-12-16)
    settings = workers.Integration(**KERNEL_ONLY, steps_per_period=256, transient_periods=TRANSIENT,
                                   sample_periods=1024, max_period=16)
    r = workers.run_point("sdof", {**KS, **extra}, integration=settings)
    assert r.period == period
    assert r.lle == pytest.approx(-zeta, rel=0.02)  # observed up to 3.8e-3 (2026-12-16)


def test_rk4_convergence_order():
    """Fixed-step error vs steps_per_period on a smooth case has slope ~ -4 (RK4)."""
    params = {"mesh_frequency": 0.7, "mesh_damping": 0.05, "load": 1.0,
              "stiffness_harmonics": (0.3, 0.1), "ste_harmonics": (0.2, 0.05),
              "x0": 2.5, "v0": 0.3}
    m = naive.make_model("sdof", params)
    out = naive.simulate(m, naive.initial_state(m, 2.5, 0.3), 14, dense=64)
    assert out["states"][:, 0].min() > 1.0  # never separates: smooth right-hand side
    ref = out["strobe"][10:14]
    steps = np.array([12, 16, 24, 32, 48, 64, 96, 128])
    errors = []
    for n in steps:
        settings = workers.Integration(**KERNEL_ONLY, steps_per_period=int(n), transient_periods=10,
                                       sample_periods=4, max_period=2, lle=False,
                                       spectrum_samples_per_period=4)
        r = workers.run_point("sdof", params, integration=settings)
        errors.append(np.max(np.abs(r.poincare_state - ref)))
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert -4.4 < slope < -3.6  # observed -4.09 (2026-12-16)
    assert errors[-1] < 1e-6  # observed 2.3e-7 at 128 steps per period (2026-12-16)


def test_blowup_is_labelled_unbounded_and_neighbours_unaffected():
    """Principal parametric resonance (Omega = 2, kappa_1 = 0.8, zeta = 0.01) from a large
    initial DTE grows without bound; a chunk labels it and its neighbours are untouched."""
    blow = {"mesh_frequency": 2.0, "mesh_damping": 0.01, "load": 0.1,
            "stiffness_harmonics": (0.8,), "ste_harmonics": (0.1,), "x0": 10.0, "v0": 0.0}
    m = naive.make_model("sdof", blow)
    strobe = naive.simulate(m, naive.initial_state(m, 10.0, 0.0), 30)["strobe"][:, 0]
    assert abs(strobe[-1]) > 1e6  # independent: it really diverges (x 1e7 in 30 periods)
    settings = workers.Integration(**KERNEL_ONLY, steps_per_period=64, transient_periods=100,
                                   sample_periods=32, max_period=16)
    r = workers.run_point("sdof", blow, integration=settings)
    assert r.regime == "unbounded"
    assert r.status in ("bound_exceeded", "nonfinite")
    fixed = {k: v for k, v in blow.items() if k not in ("mesh_frequency", "x0")}
    chunk = workers.run_chunk("sdof", fixed, {"mesh_frequency": np.array([0.5, 2.0, 0.6]),
                                              "x0": np.array([0.5, 10.0, 0.5])},
                              integration=settings)
    assert workers.REGIMES[chunk.regime[1]] == "unbounded"
    for i, omega in ((0, 0.5), (2, 0.6)):
        solo = workers.run_point("sdof", {**fixed, "mesh_frequency": omega, "x0": 0.5},
                                 integration=settings)
        assert workers.REGIMES[chunk.regime[i]] == solo.regime != "unbounded"
        np.testing.assert_array_equal(chunk.poincare_dte[i], solo.poincare_dte)
