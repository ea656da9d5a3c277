"""The window driver (``converge``): labels that a longer run would not change, checked against
the independent scipy reference (Floquet multipliers of the orbit a point was labelled with)."""

import naive
import numpy as np
import pytest

from workers import REGIMES, STATUS, Integration, run_chunk, run_point

GEAR = {"friction": 0.05}


def _naive_orbit_check(params: dict, state: np.ndarray, period: int) -> tuple[float, float]:
    """Return (distance after ``period`` mesh periods, largest |Floquet multiplier|) of the
    scipy model started from ``state``: a stable period-n orbit through it has a small first
    and the second below 1."""
    m = naive.make_model("gear6dof", params)
    mono, end = naive.monodromy(m, state, 0, period)
    return float(np.max(np.abs(end - state))), float(np.max(np.abs(np.linalg.eigvals(mono))))


@pytest.mark.parametrize(("support_stiffness", "mesh_frequency", "old_period"), [
    (1e8, 1.2829787234042553, 6),  # a slow spiral onto period 1 looks like period 6
    (3.727593720314938e8, 0.8148936170212766, 2),  # multiplier near -1: looks like period 2
])
def test_slow_approach_to_period_one_is_labelled_periodic(support_stiffness, mesh_frequency,
                                                         old_period):
    params = {**GEAR, "support_stiffness": support_stiffness, "mesh_frequency": mesh_frequency}
    one_window = run_point("gear6dof", params, integration=Integration(
        steps_per_period=256, transient_periods=500, sample_periods=256, converge=False,
        adaptive_transient=False))
    assert (one_window.regime, one_window.period) == ("subharmonic", old_period)
    r = run_point("gear6dof", params)
    assert (r.regime, r.period, r.status) == ("periodic", 1, "ok")
    # scipy: the labelled state is on a period-1 orbit, and that orbit attracts
    closure, multiplier = _naive_orbit_check(params, r.final_state, 1)
    # observed closures 3.2e-8 and 2.2e-7 (the labelled state still spirals in, multipliers
    # 0.983 and 0.984: a wider margin than the integration error alone needs), 2026-12-16
    assert closure < 2e-6 and multiplier < 1.0


def test_transient_chaos_that_collapses_onto_an_orbit_is_labelled_by_the_orbit():
    params = {**GEAR, "support_stiffness": 1e10, "mesh_frequency": 1.3765957446808512}
    one_window = run_point("gear6dof", params, integration=Integration(
        steps_per_period=256, transient_periods=500, sample_periods=256, converge=False,
        adaptive_transient=False))
    assert one_window.regime == "chaotic" and one_window.lle > 0.05
    r = run_point("gear6dof", params)
    assert (r.regime, r.period, r.status) == ("subharmonic", 3, "ok")
    assert r.lle < 0
    closure, multiplier = _naive_orbit_check(params, r.final_state, 3)
    # the closure is the RK4 error of the run's step over 3 periods (~h^4): observed 2.6e-6 at
    # 96 steps, 1.2e-5 at the default 64 (multiplier 0.81), 2026-12-16
    assert closure < 3e-5 and multiplier < 1.0


def test_pooled_windows_give_the_lle_of_one_long_window():
    """Two windows of 64 periods continue one trajectory and one separation, so their pooled
    LLE equals that of a single 128-period window from the same transient."""
    params = {**GEAR, "support_stiffness": 1e8, "mesh_frequency": 2.2}
    base = dict(steps_per_period=64, transient_periods=300, adaptive_transient=False,
                max_period=8, lle_sample_periods=128, chaos_min_periods=0)
    long = run_point("gear6dof", params, integration=Integration(
        **base, sample_periods=128, converge=False))
    assert long.regime == "chaotic"
    pooled = run_point("gear6dof", params, integration=Integration(
        **base, sample_periods=64, period_budget=300 + 128))
    assert pooled.transient_periods_used == 300 + 64  # the stored window is the second
    assert pooled.lle == pytest.approx(long.lle, rel=1e-9)
    np.testing.assert_allclose(pooled.final_state, long.final_state, rtol=0, atol=1e-12)


def test_budget_spent_without_agreement_says_unconverged():
    params = {**GEAR, "support_stiffness": 1e8, "mesh_frequency": 2.2}
    r = run_point("gear6dof", params, integration=Integration(
        steps_per_period=64, transient_periods=300, sample_periods=64, max_period=8,
        period_budget=364))
    assert r.regime == "chaotic" and r.status == "unconverged"
    assert STATUS[6] == "unconverged"


def test_converged_chunk_is_deterministic_and_independent_of_its_neighbours():
    omega = np.array([1.2829787234042553, 1.3765957446808512, 2.2, 0.9])
    kb = np.array([1e8, 1e10, 1e8, 1e9])
    whole = run_chunk("gear6dof", GEAR, {"support_stiffness": kb, "mesh_frequency": omega})
    again = run_chunk("gear6dof", GEAR, {"support_stiffness": kb, "mesh_frequency": omega})
    for i in range(4):
        one = run_chunk("gear6dof", GEAR, {"support_stiffness": kb[i:i + 1],
                                           "mesh_frequency": omega[i:i + 1]})
        for name, value in whole.variables().items():
            np.testing.assert_array_equal(value[i:i + 1], getattr(one, name), err_msg=name)
    for name, value in whole.variables().items():
        np.testing.assert_array_equal(value, getattr(again, name), err_msg=name)
    assert [REGIMES[c] for c in whole.regime[:3]] == ["periodic", "subharmonic", "chaotic"]


def test_legacy_settings_reproduce_the_results_of_0_1_0_bit_for_bit():
    """tests/data/results_0.1.0.npz was written by gearatlas 0.1.0 (commit 7f0db12, before the
    convergence windows) for these points; at the settings that reproduce its behaviour the
    current code gives the same bytes."""
    import os

    ref = np.load(os.path.join(os.path.dirname(__file__), "data", "results_0.1.0.npz"))
    legacy = dict(steps_per_period=128, transient_periods=200, sample_periods=64,
                  max_period=16, converge=False, adaptive_transient=False)
    from workers import Thresholds

    thr = Thresholds(marginal_sigmas=0.0)
    g = run_chunk("gear6dof", GEAR, {"support_stiffness": np.array([1e8, 1e9, 1e10]),
                                     "mesh_frequency": np.array([0.9, 1.4, 2.2])},
                  integration=Integration(**legacy), thresholds=thr)
    s = run_chunk("sdof", {"load": 0.1}, {"mesh_frequency": np.array([0.6, 1.05])},
                  integration=Integration(**legacy), thresholds=thr, continue_along=0)
    for prefix, res in (("gear6dof", g), ("sdof", s)):
        for name, value in res.variables().items():
            np.testing.assert_array_equal(value, ref[f"{prefix}/{name}"],
                                          err_msg=f"{prefix}/{name}")
