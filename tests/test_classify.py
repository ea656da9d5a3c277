"""The classifier's decision rule, branch by branch, and the analysis functions on synthetic
signals whose period, exponent or spectrum is known exactly."""

import math

import numpy as np
import pytest

from workers import (
    REGIME_CODES,
    REGIMES,
    STATUS,
    STATUS_CODES,
    Thresholds,
    classify,
    dominant_lines,
    find_period,
    lyapunov_estimate,
    spectrum,
)

NAN = math.nan
#: both marginal tests off (as before they existed)
LEGACY_THRESHOLDS = {"marginal_sigmas": 0.0, "marginal_wide_error": False}

# (case, tight period, loose period, LLE, LLE error, blow-up status, thresholds,
#  expected regime, period, status): the rule as workers.classify's docstring states it
RULE_TABLE = [
    ("period 1", 1, 1, -0.02, 0.001, 0, {}, "periodic", 1, "ok"),
    ("period 3", 3, 3, -0.02, 0.001, 0, {}, "subharmonic", 3, "ok"),
    ("period 1 only loosely", 0, 1, -0.02, 0.001, 0, {}, "periodic", 1, "unsettled"),
    ("period 4 only loosely", 0, 4, -0.001, 0.001, 0, {}, "subharmonic", 4, "unsettled"),
    ("a period beats a positive LLE", 2, 2, 0.3, 0.001, 0, {}, "subharmonic", 2, "ok"),
    ("chaotic", 0, 0, 0.05, 0.001, 0, {}, "chaotic", 0, "ok"),
    ("quasiperiodic", 0, 0, 0.001, 0.0001, 0, {}, "quasiperiodic", 0, "ok"),
    ("below lle_zero_tolerance", 0, 0, 0.004, 0.0001, 0, {}, "quasiperiodic", 0, "ok"),
    ("attracting, no period", 0, 0, -0.05, 0.001, 0, {}, "subharmonic", 0, "aperiodic_stable"),
    ("no LLE", 0, 0, NAN, NAN, 0, {}, "quasiperiodic", 0, "aperiodic_no_lle"),
    ("non-finite state", 0, 0, NAN, NAN, 3, {}, "unbounded", 0, "nonfinite"),
    ("bound exceeded", 2, 2, 0.1, 0.01, 4, {}, "unbounded", 0, "bound_exceeded"),
    # lle_sigmas: 0.02 > 0.005 but not > 3 x 0.01; with one sigma it is
    ("inside the lle_sigmas margin", 0, 0, 0.02, 0.01, 0, LEGACY_THRESHOLDS,
     "quasiperiodic", 0, "ok"),
    ("outside one sigma", 0, 0, 0.02, 0.01, 0, {"lle_sigmas": 1.0, "marginal_sigmas": 0.0},
     "chaotic", 0, "ok"),
    ("stable inside the margin", 0, 0, -0.02, 0.01, 0, LEGACY_THRESHOLDS,
     "quasiperiodic", 0, "ok"),
    # lle_marginal: within 2 error bars of the boundary max(0.005, 3 x 0.0019) = 0.0057
    ("chaotic near the boundary", 0, 0, 0.0075, 0.0019, 0, {}, "chaotic", 0, "lle_marginal"),
    ("quasiperiodic near the boundary", 0, 0, 0.0048, 0.0009, 0, {}, "quasiperiodic", 0,
     "lle_marginal"),
    ("stable near the boundary keeps its own flag", 0, 0, -0.0068, 0.0008, 0, {},
     "subharmonic", 0, "aperiodic_stable"),
    ("marginal test off", 0, 0, 0.0075, 0.0019, 0, {"marginal_sigmas": 0.0}, "chaotic", 0,
     "ok"),
    ("clear of the boundary", 0, 0, 0.03, 0.0019, 0, {}, "chaotic", 0, "ok"),
    ("periodic labels are never marginal", 1, 1, 0.005, 0.002, 0, {}, "periodic", 1, "ok"),
    # a quasiperiodic label whose margin 3 x 0.0033 = 0.0099 is its error bar, not 0.005: the
    # LLE -0.0029 is 2.1 error bars from the boundary, yet the exponent cannot tell the labels
    ("quasiperiodic on a wide error bar", 0, 0, -0.0029, 0.0033, 0, {}, "quasiperiodic", 0,
     "lle_marginal"),
    ("the same with marginal_wide_error off", 0, 0, -0.0029, 0.0033, 0,
     {"marginal_wide_error": False}, "quasiperiodic", 0, "ok"),
    ("marginal_sigmas 0 turns the wide-error test off too", 0, 0, -0.0029, 0.0033, 0,
     {"marginal_sigmas": 0.0}, "quasiperiodic", 0, "ok"),
    ("quasiperiodic on an error bar inside lle_zero_tolerance", 0, 0, -0.0005, 0.0016, 0, {},
     "quasiperiodic", 0, "ok"),
    ("chaotic on a wide error bar is decided by it", 0, 0, 0.02, 0.0033, 0, {}, "chaotic", 0,
     "ok"),
]


@pytest.mark.parametrize(("case", "tight", "loose", "lle", "err", "blow", "thr", "regime",
                          "period", "status"), RULE_TABLE, ids=[r[0] for r in RULE_TABLE])
def test_classify_rule_table(case, tight, loose, lle, err, blow, thr, regime, period, status):
    r, p, s = classify(np.array([tight]), np.array([loose]), np.array([lle]), np.array([err]),
                       np.array([blow], dtype=np.int8), Thresholds(**thr))
    assert (REGIMES[r[0]], int(p[0]), STATUS[int(s[0])]) == (regime, period, status)


def test_rule_table_reaches_every_regime_and_status():
    assert {row[7] for row in RULE_TABLE} == set(REGIMES)
    assert {row[9] for row in RULE_TABLE} == set(STATUS.values()) - {"unconverged"}
    # 'unconverged' is given by the window driver, not by classify (tests/test_windows.py)
    assert STATUS_CODES["unconverged"] in STATUS and REGIME_CODES["chaotic"] == 3


# ----------------------------------------------------------------------------- find_period
def _sections(x: np.ndarray) -> np.ndarray:
    """(1 point, samples, 2 state components) from a scalar sequence."""
    return np.stack([x, 0.5 * x], axis=-1)[None]


@pytest.mark.parametrize("n", [1, 2, 5, 7, 16])
def test_find_period_of_an_exact_period_n_sequence(n):
    k = np.arange(96)
    x = np.cos(2 * np.pi * k / n + 0.3) + 1e-9 * np.sin(1.7 * k)  # jitter below tolerance
    assert find_period(_sections(x), 16, 1e-6)[0] == n


def test_find_period_rejects_quasiperiodic_and_random_sequences():
    k = np.arange(128)
    golden = (math.sqrt(5) - 1) / 2
    quasi = np.cos(2 * np.pi * golden * k)  # an irrational rotation never repeats
    noise = np.random.default_rng(1).normal(size=128)
    assert find_period(_sections(quasi), 32, 1e-3)[0] == 0
    assert find_period(_sections(noise), 32, 1e-3)[0] == 0


def test_find_period_sees_an_alternating_approach_as_period_two():
    """x_k = 1 + e (-0.99)^k: one window alone cannot tell a slow period-1 approach with a
    multiplier near -1 from period 2 (why the window driver checks the lag-1 trend)."""
    k = np.arange(256)
    x = 1.0 + 4e-5 * (-0.99) ** k
    assert find_period(_sections(x), 8, 1e-6)[0] == 2
    assert find_period(_sections(x), 8, 1e-12)[0] == 0


# ----------------------------------------------------------------------------- LLE estimate
def _logistic_log_growth(n: int, r: float = 4.0, x0: float = 0.1234) -> np.ndarray:
    """log |f'(x_k)| along a logistic-map orbit: the one-step log growth of an infinitesimal
    separation, renormalised every step (Benettin with d0 -> 0)."""
    out = np.empty(n)
    x = x0
    for k in range(n):
        out[k] = math.log(abs(r * (1.0 - 2.0 * x)))
        x = r * x * (1.0 - x)
    return out


def test_lyapunov_estimate_of_the_logistic_map_is_log_two():
    """The fully chaotic logistic map r = 4 has exponent ln 2 exactly (Ulam - von Neumann).
    It is conjugate to the tent map, so the sum of log |f'| telescopes to n ln 2 plus two end
    terms: the estimate's error falls like 1 / n, not 1 / sqrt(n)."""
    growth = _logistic_log_growth(200_000)[None]
    lle, err = lyapunov_estimate(growth, np.array([1.0]))
    # observed 1.8e-6 and 7.8e-6 (2026-12-16); up to 9.6e-6 and 1.1e-5 for other x0 in
    # (0.1, 0.9)
    assert abs(lle[0] - math.log(2)) < 1e-4
    assert 0 < err[0] < 1e-4


def test_lyapunov_estimate_of_a_linear_contraction_and_its_time_unit():
    """x -> a x has exponent ln a per step; per unit time, ln a / T for a step of length T."""
    a, period = 0.8, 2.5
    growth = np.full((1, 64), math.log(a))
    lle, err = lyapunov_estimate(growth, np.array([period]))
    assert lle[0] == pytest.approx(math.log(a) / period, rel=1e-12)
    assert err[0] == pytest.approx(0.0, abs=1e-15)


def test_lyapunov_error_bar_matches_the_scatter_of_independent_estimates():
    """For independent per-period log growths (mean lam, std s) the estimate's standard error
    is s / sqrt(n) / T; the block error bar estimates it (within the scatter of a 4..16-block
    estimate, so the median over many windows is checked)."""
    rng = np.random.default_rng(7)
    lam, s, n, period = 0.05, 0.4, 1024, 2.0
    growth = rng.normal(lam * period, s, size=(400, n))
    lle, err = lyapunov_estimate(growth, np.full(400, period), n_blocks=16)
    truth = s / math.sqrt(n) / period
    assert abs(np.mean(lle) - lam) < 4 * truth / math.sqrt(400)
    assert np.std(lle, ddof=1) == pytest.approx(truth, rel=0.1)
    assert np.median(err) == pytest.approx(truth, rel=0.1)


# ----------------------------------------------------------------------------- spectrum
def test_spectrum_recovers_known_lines_and_orders():
    spp, periods = 64, 16
    t = np.arange(spp * periods) / spp  # in mesh periods
    x = 2.0 + 0.3 * np.cos(2 * np.pi * t + 0.4) + 0.1 * np.sin(2 * np.pi * 2.5 * t)
    order, amp = spectrum(x[None], spp)
    np.testing.assert_allclose(np.diff(order), 1 / periods)
    lines, amps = dominant_lines(order, amp, n_lines=3)
    np.testing.assert_allclose(lines[0, :2], [1.0, 2.5])
    np.testing.assert_allclose(amps[0, :2], [0.3, 0.1], rtol=1e-12)
    assert not amps[0, 2] > 1e-12  # no third line but rounding (the mean is removed)


def test_spectrum_of_a_quasiperiodic_signal_has_an_incommensurate_line():
    spp, periods = 32, 256
    t = np.arange(spp * periods) / spp
    ratio = (math.sqrt(5) - 1) / 2
    x = np.cos(2 * np.pi * t) + 0.5 * np.cos(2 * np.pi * ratio * t)
    order, amp = spectrum(x[None], spp)
    lines, amps = dominant_lines(order, amp, n_lines=2)
    assert lines[0, 0] == 1.0
    assert abs(lines[0, 1] - ratio) <= 0.5 / periods  # nearest bin to the irrational order
    assert 0.3 < amps[0, 1] <= 0.5  # rectangular-window scalloping loss at most 36 %
