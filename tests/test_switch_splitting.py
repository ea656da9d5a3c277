"""RK4 order across the mesh-stiffness switches, against independent truth (tests/naive.py).

The exact piecewise coefficients (rectangular stiffness, pitch-point friction) jump at the
contact-ratio change (``s = 0`` and ``s = eps - 1``) and at the pitch point (``s = xi_P``, or
``s = xi_P - 1`` for the second pair). A fixed RK4 step that straddles (or ends at) a jump
converges only at first order; the kernel splits such steps at the switch, with one-sided
coefficients on each side, and so converges at fourth order. The reference integrates piece by
piece between the switches (scipy DOP853, rtol 1e-10); every case here is free of tooth
separation, so no backlash crossing limits the order.
"""

from __future__ import annotations

import math

import naive
import numpy as np
from workers_settings import KERNEL_ONLY

import workers
from workers import _model


def _settings(steps: int, transient: int, samples: int = 8) -> workers.Integration:
    return workers.Integration(**KERNEL_ONLY, steps_per_period=steps, transient_periods=transient,
                               sample_periods=samples, max_period=samples // 2, lle=False)


def _errors(params: dict, steps: tuple[int, ...], transient: int, samples: int = 8):
    """Max Poincare DTE error of the kernel vs naive at each steps_per_period."""
    m = naive.make_model("gear6dof", params)
    y0 = naive.initial_state(m, 1.0, 0.0, static_bearings=True)
    reference = naive.dte(m, naive.poincare(m, y0, transient, samples))
    errors, results = [], []
    for n in steps:
        r = workers.run_point("gear6dof", params, initial_state=y0,
                              integration=_settings(n, transient, samples))
        assert r.separation_fraction == 0.0 and r.backside_fraction == 0.0
        errors.append(float(np.max(np.abs(r.poincare_dte - reference))))
        results.append(r)
    return np.array(errors), results, reference


def test_default_rectangular_converges_at_fourth_order():
    """Default gear6dof (friction 0.05, rectangular stiffness) at Omega = 0.9, period 1 without
    separation: the error falls monotonically at fourth order (observed 5.2e-7, 3.1e-8, 1.9e-9,
    1.1e-10, fitted order 4.05, 2026-12-16)."""
    steps = (64, 128, 256, 512)
    errors, results, reference = _errors({"mesh_frequency": 0.9}, steps, 300)
    assert naive.find_period(reference, 1e-7, 4) == 1
    assert all(r.regime == "periodic" and r.period == 1 for r in results)
    assert np.all(np.diff(errors) < 0)
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert slope < -3.6
    assert errors[2] < 1e-8


def test_second_pair_pitch_point_and_two_switches_in_one_step():
    """Pressure angle 14.5 deg: eps ~ 1.995 and xi_P ~ 1.035, so the pitch point is crossed by
    the second pair (s = xi_P - 1 ~ 0.035) and the contact-ratio change s = eps - 1 falls in the
    last step of the period, together with the switch at s = 1 that ends it (observed error ratios
    15.9, 16.1 per halving of the step and 1.5e-9 at 256 steps, 2026-12-16)."""
    params = {"mesh_frequency": 0.9, "pressure_angle_deg": 14.5}
    m = naive.make_model("gear6dof", params)
    assert 0.0 < m.xi_p - 1.0 < m.eps - 1.0 and (m.eps - 1.0) * 64 > 63
    errors, _, _ = _errors(params, (64, 128, 256), 150)
    assert np.all(errors[:-1] / errors[1:] > 10.0)  # 4th order: 16; 1st order: 2
    assert errors[-1] < 1e-8


def test_harmonic_form_with_exact_friction_converges_at_fourth_order():
    """The 'harmonic' form has a smooth stiffness but keeps the exact pitch-point friction and
    the pair sharing of the friction terms, whose switches are split too (observed ratios 15.8,
    16.0 and 1.2e-9 at 256 steps, 2026-12-16)."""
    params = {"mesh_frequency": 0.9, "stiffness_form": "harmonic",
              "stiffness_harmonics": (0.2,)}
    errors, _, _ = _errors(params, (64, 128, 256), 150)
    assert np.all(errors[:-1] / errors[1:] > 10.0)
    assert errors[-1] < 1e-8


def _naive_piece_rows(m: naive.Model, phases: np.ndarray, mid: float) -> np.ndarray:
    """kappa, mu phi, mu psi of naive's piece containing ``mid``, at the given phases."""
    kappa, (w0, w1), (l0, l1) = m.piece(mid)
    out = []
    for s in phases:
        psi = (l0 * w0 * (m.eta_a + m.eta_b * s) + l1 * w1 * (m.eta_a + m.eta_b * (s + 1.0)))
        out.append([kappa, m.mu * (l0 * w0 + l1 * w1), m.mu * psi])
    return np.array(out)


def test_split_steps_sit_on_the_switches_with_one_sided_coefficients():
    """The split steps are those containing naive's coefficient breaks (s = 1 for s = 0); their
    substeps end at the breaks and carry the coefficients of naive's piece on their own side."""
    for params in ({"mesh_frequency": 0.9}, {"mesh_frequency": 0.9, "pressure_angle_deg": 14.5}):
        m = naive.make_model("gear6dof", params)
        g = workers.dimensionless_groups("gear6dof", workers.resolve_parameters("gear6dof",
                                                                                  params))
        breaks = m.breaks()[1:]  # interior breaks and 1 (the switch at s = 0)
        np.testing.assert_allclose(_model.switch_phases(g), breaks, rtol=1e-12)
        for n in (64, 256):
            step, n_sub, fraction, rows = _model.tabulate_splits(g, n)
            used = step < n
            expected_steps = sorted({math.ceil(b * n) - 1 for b in breaks})
            assert list(step[used]) == expected_steps
            assert np.all(step[~used] == n)
            for k, i in enumerate(step[used]):
                inside = [b for b in breaks if i / n < b < (i + 1) / n]
                assert n_sub[k] == len(inside) + 1
                edges = np.concatenate([[0.0], np.cumsum(fraction[k, :n_sub[k]])]) / n + i / n
                np.testing.assert_allclose(edges, [i / n, *inside, (i + 1) / n], rtol=0,
                                           atol=1e-15)
                for j in range(n_sub[k]):
                    a, b = edges[j], edges[j + 1]
                    phases = np.array([a, 0.5 * (a + b), b])
                    np.testing.assert_allclose(rows[k, j, :, :3],
                                               _naive_piece_rows(m, phases, 0.5 * (a + b)),
                                               rtol=1e-12, atol=1e-15)
                    e = [m.ste_value(s % 1.0)[:2] for s in phases]
                    np.testing.assert_allclose(rows[k, j, :, 3:], e, rtol=0, atol=1e-14)


def test_smooth_forms_and_sdof_have_no_split_steps():
    """'fourier' is smooth, 'sdof' has no switches; without friction and with equal single and
    double contact stiffness the rectangular form has none either."""
    cases = [("gear6dof", {"stiffness_form": "fourier"}), ("sdof", {}),
             ("gear6dof", {"friction": 0.0, "stiffness_ratio": 1.0})]
    for model, params in cases:
        g = workers.dimensionless_groups(model, workers.resolve_parameters(model, params))
        step, n_sub, _, _ = _model.tabulate_splits(g, 64)
        assert np.all(step == 64) and np.all(n_sub == 0)
