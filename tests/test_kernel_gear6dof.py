"""The compiled ``gear6dof`` kernel against independent truth (tests/naive.py, analytic limits).

The reference integrates docs/model.md's 5-DOF dimensionless equations with scipy ``solve_ivp``
(DOP853, rtol 1e-10, atol 1e-12) piece by piece between the coefficient switches (contact-ratio
change, pitch point) with the backlash boundaries located as events.

Note on accuracy: the kernel splits the steps that contain a contact-ratio or pitch-point switch
at the switch (tests/test_switch_splitting.py), so away from backlash crossings every stiffness
form converges at fourth order in ``steps_per_period`` (DTE error ~2e-9 at 256 steps here).
"""

from __future__ import annotations

import math
from functools import cache

import naive
import numpy as np
import pytest
from workers_settings import KERNEL_ONLY

import workers


def _static_state(m: naive.Model, x0: float) -> np.ndarray:
    """Initial state with DTE x0 and both bearings at their static deflection."""
    return naive.initial_state(m, x0, 0.0, static_bearings=True)


@cache
def _naive_section(transient: int, samples: int, **params) -> tuple[naive.Model, np.ndarray,
                                                                      np.ndarray]:
    m = naive.make_model("gear6dof", params)
    y0 = _static_state(m, 1.0)
    return m, y0, naive.poincare(m, y0, transient, samples)


def _settings(steps: int, transient: int, samples: int = 32, **kw) -> workers.Integration:
    return workers.Integration(**KERNEL_ONLY, steps_per_period=steps, transient_periods=transient,
                               sample_periods=samples, max_period=16, **kw)


def test_default_parameters_period1_matches_naive():
    """Default gear6dof (friction 0.05, rectangular stiffness) at Omega = 0.9: period-1."""
    m, y0, section = _naive_section(300, 32, mesh_frequency=0.9)
    dte = naive.dte(m, section)
    assert naive.find_period(dte, 1e-7, 16) == 1
    r = workers.run_point("gear6dof", {"mesh_frequency": 0.9}, initial_state=y0,
                          integration=_settings(256, 300, lle=False))
    assert r.regime == "periodic" and r.period == 1
    # observed 1.9e-9 (2026-12-16)
    np.testing.assert_allclose(r.poincare_dte, dte, rtol=0, atol=1e-8)


def test_default_parameters_lle_matches_floquet_multiplier():
    """LLE of the default period-1 orbit = log |largest Floquet multiplier| / T (naive)."""
    m, _, section = _naive_section(300, 32, mesh_frequency=0.9)
    mono, _ = naive.monodromy(m, section[0], 300, 1)
    exact = math.log(np.max(np.abs(np.linalg.eigvals(mono)))) / m.period
    assert exact < 0
    r = workers.run_point("gear6dof", {"mesh_frequency": 0.9},
                          integration=_settings(256, 300, samples=256))
    # observed -0.01216 vs exact -0.01181, rel 0.030 (2026-12-16)
    assert r.lle == pytest.approx(exact, rel=0.05)


def test_friction_with_moving_arms_matches_naive():
    """mu = 0.2 on constant stiffness (only the pitch-point switch left): the friction-induced
    change of the DTE and the friction-driven bearing motions u1, u2 agree with naive."""
    base = {"mesh_frequency": 0.8, "stiffness_ratio": 1.0}
    m, y0, section = _naive_section(300, 32, friction=0.2, **base)
    m0, _, section0 = _naive_section(300, 32, friction=0.0, **base)
    effect = naive.dte(m, section) - naive.dte(m0, section0)
    assert np.min(np.abs(effect)) > 5e-4  # the test is sensitive to friction (observed 1.1e-3)
    settings = _settings(1024, 300, lle=False)
    r = workers.run_point("gear6dof", {**base, "friction": 0.2}, initial_state=y0,
                          integration=settings)
    r0 = workers.run_point("gear6dof", {**base, "friction": 0.0}, initial_state=y0,
                           integration=settings)
    # observed 4.0e-12 and 2.6e-9 relative (2026-12-16), near the reference's own accuracy
    np.testing.assert_allclose(r.poincare_dte, naive.dte(m, section), rtol=0, atol=4e-11)
    np.testing.assert_allclose(r.poincare_dte - r0.poincare_dte, effect, rtol=2e-8)
    for k in (0, 2):  # u1, u2: driven by the friction force only
        scale = np.max(np.abs(section[:, k]))
        assert scale > 1e-4
        # observed 1.1e-9 (u1), 5.3e-11 (u2) of the scale (2026-12-16)
        np.testing.assert_allclose(r.poincare_state[:, k], section[:, k], rtol=0,
                                   atol=1e-8 * scale)


def test_stiff_supports_without_friction_reproduce_sdof():
    """friction = 0, harmonic stiffness, support_stiffness -> inf: the Kahraman-Singh sdof
    (naive), with a difference that shrinks like 1 / support_stiffness."""
    common = {"mesh_frequency": 1.3, "mesh_damping": 0.05, "load": 0.1,
              "stiffness_harmonics": (0.2,), "ste_harmonics": (0.1,), "x0": 0.5, "v0": 0.0}
    ms = naive.make_model("sdof", common)
    ref = naive.poincare(ms, naive.initial_state(ms, 0.5, 0.0), 300, 32)[:, 0]
    assert naive.find_period(ref, 1e-7, 16) == 1
    diffs = []
    for kb in (1e11, 1e12):
        r = workers.run_point("gear6dof", {**common, "friction": 0.0, "support_stiffness": kb,
                                           "stiffness_form": "harmonic"},
                              integration=_settings(256, 300, lle=False))
        diffs.append(np.max(np.abs(r.poincare_dte - ref)))
    assert diffs[1] < 3e-4  # observed 9.4e-5 (2026-12-16)
    assert 5 < diffs[0] / diffs[1] < 20  # ~ 1 / k_b (observed 9.7)


def test_linear_limit_matches_analytic_5dof_frequency_response():
    """No separation (load 3), no friction, constant stiffness (stiffness_ratio 1), STE e_1:
    the steady DTE amplitude at the mesh frequency is the linearised 5-DOF FRF."""
    omegas = np.array([0.3, 0.5, 0.7, 0.85, 1.0, 1.2, 1.4, 1.7, 2.0, 2.5])
    params = {"friction": 0.0, "stiffness_ratio": 1.0, "load": 3.0, "ste_harmonics": (0.05,),
              "x0": 4.0, "v0": 0.0}
    m = naive.make_model("gear6dof", params)
    # the analytic FRF is itself checked against a naive time integration at one frequency
    m12 = naive.make_model("gear6dof", {**params, "mesh_frequency": 1.2})
    out = naive.simulate(m12, _static_state(m12, 4.0), 200, dense=32, dense_from=190)
    x = naive.dte(m12, out["states"], (out["tau"] / m12.period) % 1.0)
    assert naive.line_amplitude(out["tau"], x, 1.2) == pytest.approx(
        naive.frf_5dof(m12, [1.2], 0.05)[0], rel=3e-6)  # observed 3.2e-7 (2026-12-16)
    expected = naive.frf_5dof(m, omegas, 0.05)
    assert expected.max() / expected.min() > 50  # spans resonances and anti-resonances
    chunk = workers.run_chunk("gear6dof", params, {"mesh_frequency": omegas},
                              integration=_settings(128, 400, samples=64, lle=False))
    assert np.all(chunk.separation_fraction == 0.0)
    assert np.all(chunk.period == 1)
    first = chunk.line_order == 1.0
    assert np.all(first.sum(axis=1) == 1)
    amplitude = chunk.line_amplitude[first]
    # observed 1.1e-5 at Omega 0.3 (h = T / 128 longest), <= 2.2e-6 elsewhere (2026-12-16)
    np.testing.assert_allclose(amplitude, expected, rtol=5e-5)


def test_fourier_form_converges_to_rectangular():
    """The period expansion with H harmonics approaches the exact rectangular wave: the
    Poincare DTE difference to the naive rectangular solution decreases with H."""
    base = {"mesh_frequency": 0.4}
    m, y0, rect = _naive_section(100, 32, **base)
    rect_dte = naive.dte(m, rect)
    settings = _settings(512, 100, lle=False)
    errors = []
    for h in (5, 15, 45):
        r = workers.run_point("gear6dof", {**base, "stiffness_form": "fourier", "harmonics": h},
                              initial_state=y0, integration=settings)
        errors.append(np.max(np.abs(r.poincare_dte - rect_dte)))
    # observed 5.2e-4, 2.3e-5, 1.7e-6 (2026-12-16): the truncation of the series
    assert errors[0] > 3 * errors[1] > 9 * errors[2]
    assert errors[2] < 1e-5


def test_fourier_form_matches_naive_fourier():
    """At fixed H the fourier form is smooth: the kernel matches naive's D(s) series (with the
    friction factors expanded to H harmonics too) at RK4 accuracy."""
    params = {"mesh_frequency": 0.8, "stiffness_form": "fourier", "harmonics": 5}
    m, y0, section = _naive_section(30, 32, **params)
    r = workers.run_point("gear6dof", params, initial_state=y0,
                          integration=_settings(256, 30, lle=False))
    np.testing.assert_allclose(r.poincare_dte, naive.dte(m, section), rtol=0,
                               atol=3e-8)  # observed 3.8e-9 (2026-12-16)


@pytest.mark.parametrize("omega, period, regime", [(2.1, 2, "subharmonic"), (1.5, 0, "chaotic")])
def test_default_parameters_known_regimes(omega, period, regime):
    """Default gear6dof with tooth separation: period-2 at Omega 2.1, chaos at Omega 1.5, as
    established with the naive integration (period finder; Benettin LLE > 0)."""
    m, y0, section = _naive_section(500, 64, mesh_frequency=omega)
    dte = naive.dte(m, section)
    assert naive.find_period(dte, 1e-6, 16) == period
    r = workers.run_point("gear6dof", {"mesh_frequency": omega}, initial_state=y0,
                          integration=_settings(256, 500, samples=64))
    assert r.separation_fraction > 0.2
    assert r.regime == regime and r.period == period
    if period:
        # observed 2.8e-10 (2026-12-16)
        np.testing.assert_allclose(r.poincare_dte, dte, rtol=0, atol=3e-9)
    else:
        lle, _ = naive.lle(m, section[-1], 0, 150)
        assert lle > 0.01  # observed 0.030
        # finite-time exponents of two stretches of a chaotic orbit (64 periods here, 150 for
        # naive): observed 0.031 vs 0.030 (2026-12-16), so the wide margin is for the statistics
        assert r.lle == pytest.approx(lle, rel=0.5)
