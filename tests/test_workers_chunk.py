"""Chunk-level behaviour of workers.run_chunk: determinism, continuation, adaptive transient,
and the error paths of the typed layer."""

import numpy as np
import pytest

from pipeline._settings_text import settings_from_text as split_settings
from workers import REGIMES, InputError, Integration, Thresholds, run_chunk

FAST = Integration(steps_per_period=64, transient_periods=200, sample_periods=64, max_period=8)


def test_point_results_do_not_depend_on_chunk_composition():
    omega = np.linspace(0.4, 2.4, 11)
    whole = run_chunk("gear6dof", None, {"mesh_frequency": omega}, integration=FAST)
    parts = [run_chunk("gear6dof", None, {"mesh_frequency": omega[i:i + 4]}, integration=FAST)
             for i in range(0, 11, 4)]
    for name, value in whole.variables().items():
        joined = np.concatenate([getattr(p, name) for p in parts])
        np.testing.assert_array_equal(value, joined, err_msg=name)


def test_two_dimensional_chunk_matches_its_rows():
    load = np.array([0.05, 0.2])
    omega = np.linspace(0.5, 1.5, 5)
    grid_load, grid_omega = np.meshgrid(load, omega, indexing="ij")
    res = run_chunk("sdof", None, {"load": grid_load, "mesh_frequency": grid_omega},
                    integration=FAST)
    assert res.shape == (2, 5) and res.poincare_dte.shape == (2, 5, 64)
    row = run_chunk("sdof", {"load": 0.2}, {"mesh_frequency": omega}, integration=FAST)
    np.testing.assert_array_equal(res.lle[1], row.lle)
    open_grid = run_chunk("sdof", None, dict(zip(("load", "mesh_frequency"),
                                                 np.ix_(load, omega), strict=True)),
                          integration=FAST)
    np.testing.assert_array_equal(open_grid.lle, res.lle)


def test_continuation_starts_each_point_from_its_predecessor():
    omega = np.linspace(0.6, 1.2, 7)
    res = run_chunk("sdof", None, {"mesh_frequency": omega[None, :].repeat(2, 0)},
                    integration=FAST, continue_along=1)
    np.testing.assert_array_equal(res.initial_state[:, 1:], res.final_state[:, :-1])
    np.testing.assert_array_equal(res.initial_state[:, 0], [[1.0, 0.0], [1.0, 0.0]])


def test_continuation_shows_the_backlash_jump_hysteresis():
    """Kahraman & Singh (1990): the lightly loaded backlash oscillator has a softening primary
    resonance with coexisting no-impact and impacting responses, so sweeping the mesh
    frequency up and down gives different branches in an overlap band."""
    params = {"load": 0.1, "mesh_damping": 0.02, "stiffness_harmonics": (0.0,),
              "ste_harmonics": (0.05,)}
    omega = np.linspace(0.4, 1.2, 17)
    integ = Integration(steps_per_period=64, transient_periods=300, sample_periods=64,
                        max_period=8)
    up = run_chunk("sdof", params, {"mesh_frequency": omega}, integration=integ,
                   continue_along=0)
    down = run_chunk("sdof", params, {"mesh_frequency": omega[::-1]}, integration=integ,
                     continue_along=0)
    diff = down.dte_rms[::-1] - up.dte_rms
    assert diff.max() > 0.1  # the down sweep stays on the impacting branch below the up jump
    assert diff.min() > -1e-6  # and never lies below the up sweep's non-impacting branch
    assert abs(diff[0]) < 1e-6 and abs(diff[-1]) < 1e-6  # far from resonance the response is unique


def test_adaptive_transient_gives_the_same_labels_on_a_test_grid():
    omega = np.linspace(0.3, 2.5, 23)
    stiff = np.array([3e8, 3e9])
    g_k, g_w = np.meshgrid(stiff, omega, indexing="ij")
    varying = {"support_stiffness": g_k, "mesh_frequency": g_w}
    integ = Integration(steps_per_period=128, transient_periods=400, sample_periods=128,
                        max_period=16)
    full = run_chunk("gear6dof", None, varying, integration=integ)
    fast = run_chunk("gear6dof", None, varying,
                     integration=Integration(**{**integ.as_dict(), "adaptive_transient": True}))
    assert (fast.transient_periods_used < 400).sum() >= 5  # it did stop early somewhere
    np.testing.assert_array_equal(full.regime, fast.regime)
    np.testing.assert_array_equal(full.period, fast.period)


def test_unbounded_point_is_labelled_and_neighbours_unaffected():
    omega = np.array([1.0, 2.0, 3.0])
    params = {"mesh_damping": 0.01, "stiffness_harmonics": (0.4,), "x0": 50.0}
    res = run_chunk("sdof", params, {"mesh_frequency": omega}, integration=FAST)
    assert REGIMES[res.regime[1]] == "unbounded"
    alone = run_chunk("sdof", params, {"mesh_frequency": omega[[0, 2]]}, integration=FAST)
    np.testing.assert_array_equal(res.lle[[0, 2]], alone.lle)
    assert np.all(np.isfinite(res.lle[[0, 2]]))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(varying={}), "varying is empty"),
        (dict(varying={"mesh_frequency": np.ones(3), "load": np.ones(2)}), "do not broadcast"),
        (dict(varying={"support_stiffness": np.ones(2)}), "unknown varying parameter"),
        (dict(varying={"mesh_frequency": np.array([1.0, -1.0])}), "mesh_frequency=-1.0 must be"),
        (dict(varying={"mesh_frequency": np.ones(2)}, continue_along=1), "continue_along=1"),
        (dict(varying={"mesh_frequency": np.ones(2)}, params={"frequency": 1}), "unknown param"),
    ],
)
def test_run_chunk_rejects_bad_input(kwargs, match):
    kwargs = {"params": None, **kwargs}
    with pytest.raises(InputError, match=match):
        run_chunk("sdof", kwargs.pop("params"), kwargs.pop("varying"), integration=FAST, **kwargs)


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"steps_per_period": "7"}, "steps_per_period=7 must be an integer >= 8"),
        ({"steps_per_period": "130", "spectrum_samples_per_period": "64"},
         "must divide steps_per_period=130"),
        ({"sample_periods": "10"}, "at least 2 \\* max_period"),
        ({"lle": "maybe"}, "lle='maybe' is not a valid bool"),
        ({"period_tolerance": "-1"}, "period_tolerance=-1.0 must be a finite positive"),
        ({"loose_period_tolerance": "1e-9"}, "must be >= period_tolerance"),
        ({"transient_periods": "1.5"}, "transient_periods='1.5' is not a valid int"),
    ],
)
def test_settings_reject_bad_values(values, match):
    with pytest.raises(InputError, match=match):
        split_settings(values)


def test_split_settings_names_the_text_parser():
    """workers.split_settings used to parse text; it now says where that went, and that
    function gives the typed split."""
    import pipeline
    import workers

    with pytest.raises(InputError, match="pipeline.settings_from_text"):
        workers.split_settings({"steps_per_period": "64"})
    params, integ, thr = pipeline.settings_from_text(
        {"steps_per_period": "64", "lle": "off", "lle_sigmas": "2.5", "friction": "0.1"})
    assert params == {"friction": "0.1"}
    assert integ.steps_per_period == 64 and integ.lle is False and thr.lle_sigmas == 2.5
    assert workers.split_settings({"steps_per_period": 64})[1].steps_per_period == 64


def test_thresholds_are_frozen():
    with pytest.raises(AttributeError):
        Thresholds().lle_sigmas = 1.0
