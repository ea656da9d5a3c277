"""RK4 keeps its fourth order when the DTE crosses a backlash boundary ``X = +-1`` in a step.

The backlash force ``f(X) = X - clip(X, -1, 1)`` has a kink at ``X = +-1``; a fixed RK4 step
straddling it converges only at second-third order. The kernel redoes such a step as two
substeps that meet at the crossing. Truth is tests/naive.py (DOP853, rtol 1e-10, crossings
located as events), never the kernel itself; the cases are those of tests/test_kernel_sdof.py.
"""

from __future__ import annotations

from functools import cache

import naive
import numpy as np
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
    # before the crossing refinement: slope -1.0, 1.85e-6 at 256 steps
    assert _slope(STEPS, errors) < -3.5  # observed -3.88
    assert errors[2] < 1e-6  # observed 3.3e-9 at 256 steps


def test_backside_case_converges_at_fourth_order():
    section, dense = _naive("backside")
    assert naive.find_period(section, 1e-8, 4) == 1
    assert dense.min() < -1.0 and dense.max() > 1.0  # both flanks: four crossings a period
    errors = _errors(BACKSIDE, section)
    assert np.all(np.diff(errors) < 0)
    # before the crossing refinement: 7.5e-4, 4.9e-4, 3.4e-4, 4.8e-5 (slope -1.2).
    # Now 3.8e-7, 3.6e-7, 3.9e-8, 2.3e-9: at 64 steps (h omega ~ 0.16 in contact) plain RK4 is
    # not yet asymptotic here (the error dips near 72 steps), so the order is fitted from 128.
    assert _slope(STEPS[1:], errors[1:]) < -3.5  # observed -3.63
    assert errors[0] < 1e-5 and errors[-1] < 1e-8
