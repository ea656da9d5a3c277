"""Integration and classification settings: frozen dataclasses that validate themselves."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from ._errors import InputError

__all__ = ["Integration", "Thresholds", "SETTING_NAMES", "LEGACY_VALUES", "canonical_settings",
           "split_settings"]


def _check_int(name: str, value: Any, lo: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise InputError(f"{name}={value!r} must be an integer >= {lo}")


def _check_bool(name: str, value: Any) -> None:
    if not isinstance(value, bool):
        raise InputError(f"{name}={value!r} must be true or false")


def _check_float(name: str, value: Any, *, positive: bool = True) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (positive and not value > 0) or (not positive and value < 0):
        rule = "positive" if positive else "non-negative"
        raise InputError(f"{name}={value!r} must be a finite {rule} number")


@dataclass(frozen=True)
class Integration:
    """How each grid point is integrated and sampled.

    Parameters
    ----------
    steps_per_period : int
        Fixed RK4 steps per mesh period (the step divides the period exactly). Even, >= 8.
    transient_periods : int
        Mesh periods integrated and discarded before sampling (an upper bound when
        ``adaptive_transient`` is on).
    sample_periods : int
        Mesh periods sampled after the transient: Poincare samples, statistics, spectrum and LLE.
        At least ``2 * max_period``.
    max_period : int
        Largest subharmonic order n searched for in the Poincare section.
    spectrum_samples_per_period : int or None
        DTE samples per mesh period kept for the spectrum and the time history; divides
        ``steps_per_period``. Default (None): the largest divisor of ``steps_per_period`` that is
        at most 64 (``min(64, steps_per_period)`` for the powers of two).
    lle : bool
        Compute the largest Lyapunov exponent (two-trajectory Benettin method).
    lle_perturbation : float
        Norm of the separation of the two trajectories, renormalised every mesh period.
    adaptive_transient : bool
        Stop the transient early once the Poincare section has repeated with some period
        n <= max_period for ``settle_periods`` consecutive periods (at ``period_tolerance``).
    settle_periods : int
        Consecutive repeats the adaptive transient waits for (at least 2 n for period n).
    min_transient_periods : int
        The adaptive transient never stops before this many periods.
    converge : bool
        Integrate a point further, a window of ``sample_periods`` at a time, until its label has
        converged (two consecutive windows agree; see :mod:`workers._windows`) or its
        ``period_budget`` is spent (then status ``unconverged``). Off: one window after the
        transient, as before this option existed.
    period_budget : int or None
        Most mesh periods one point is integrated in all (transient and every window) when
        ``converge`` is on; at least ``transient_periods + sample_periods``. Default (None):
        ``max(4000, transient_periods + 4 * sample_periods)``.
    lle_sample_periods : int
        With ``converge``, a chaotic label is final only once its LLE is pooled over at least
        this many sampled periods (the exponent converges as well as the label).
    chaos_min_periods : int
        With ``converge``, a chaotic label is final only once the point has been integrated
        this many mesh periods in all: chaos that is only transient (a chaotic saddle the
        trajectory leaves for an orbit) mostly collapses before.
    """

    steps_per_period: int = 64
    transient_periods: int = 500
    sample_periods: int = 256
    max_period: int = 32
    spectrum_samples_per_period: int | None = None
    lle: bool = True
    lle_perturbation: float = 1e-8
    adaptive_transient: bool = True
    settle_periods: int = 32
    min_transient_periods: int = 64
    converge: bool = True
    period_budget: int | None = None
    lle_sample_periods: int = 1280
    chaos_min_periods: int = 3000

    def __post_init__(self):
        _check_int("steps_per_period", self.steps_per_period, 8)
        if self.steps_per_period % 2:
            raise InputError(f"steps_per_period={self.steps_per_period!r} must be even")
        _check_int("transient_periods", self.transient_periods, 0)
        _check_int("max_period", self.max_period, 1)
        _check_int("sample_periods", self.sample_periods, 2)
        if self.sample_periods < 2 * self.max_period:
            raise InputError(
                f"sample_periods={self.sample_periods!r} must be at least 2 * max_period = "
                f"{2 * self.max_period}; raise sample_periods or lower max_period")
        if self.spectrum_samples_per_period is None:
            object.__setattr__(self, "spectrum_samples_per_period",
                               max(d for d in range(1, 65) if self.steps_per_period % d == 0))
        _check_int("spectrum_samples_per_period", self.spectrum_samples_per_period, 1)
        if self.steps_per_period % self.spectrum_samples_per_period:
            raise InputError(
                f"spectrum_samples_per_period={self.spectrum_samples_per_period!r} must divide "
                f"steps_per_period={self.steps_per_period!r}")
        for name in ("lle", "adaptive_transient", "converge"):
            _check_bool(name, getattr(self, name))
        _check_float("lle_perturbation", self.lle_perturbation)
        _check_int("settle_periods", self.settle_periods, 1)
        _check_int("min_transient_periods", self.min_transient_periods, 0)
        if self.period_budget is None:
            object.__setattr__(self, "period_budget",
                               max(4000, self.transient_periods + 4 * self.sample_periods))
        _check_int("period_budget", self.period_budget, 1)
        _check_int("lle_sample_periods", self.lle_sample_periods, 1)
        _check_int("chaos_min_periods", self.chaos_min_periods, 0)
        if self.converge and self.period_budget < self.transient_periods + self.sample_periods:
            raise InputError(
                f"period_budget={self.period_budget!r} must be at least transient_periods + "
                f"sample_periods = {self.transient_periods + self.sample_periods}; raise "
                "period_budget or set converge = false")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Thresholds:
    """Decision thresholds of the classifier (see :func:`workers.classify`).

    Parameters
    ----------
    period_tolerance : float
        Poincare points n periods apart count as equal when their state distance (max norm) is
        below ``period_tolerance * max(1, max |state|)``.
    loose_period_tolerance : float
        Second, looser tolerance: a period found only at this one is reported with status
        ``unsettled``.
    lle_zero_tolerance : float
        |LLE| below this (per unit dimensionless time) counts as zero.
    lle_sigmas : float
        An aperiodic response is chaotic when LLE > max(lle_zero_tolerance, lle_sigmas * error).
    blowup_bound : float
        A state component beyond this (dimensionless, half-backlash units) is ``unbounded``.
    marginal_sigmas : float
        An aperiodic label whose LLE is within this many error bars of the classifier's
        decision boundary gets status ``lle_marginal`` (0 turns this test and
        ``marginal_wide_error`` off).
    marginal_wide_error : bool
        A quasiperiodic label whose margin is its error bar (``lle_sigmas * lle_error >
        lle_zero_tolerance``) gets status ``lle_marginal``: the exponent is too uncertain to
        tell a torus from weak chaos or from a response still settling (False: off; it
        takes effect only with ``marginal_sigmas`` above 0).
    jump_threshold : float
        A continuation sweep with a ``direction`` marks a jump where the DTE rms or the mean
        Poincare DTE changes by more than this between neighbours along the continued axis
        (half-backlash units).
    coexistence_tolerance : float
        With ``direction = "both"``, the up and down responses of a point are different
        attractors (coexistence) when their period (or, unless both are aperiodic, their
        regime) differ or their DTE rms or mean Poincare DTE differ by more than this
        (half-backlash units) plus three standard errors of the Poincare mean.
    shrink_ratio : float
        With ``converge``, a period-n label (n > 1) is still converging onto a lower period m
        (a divisor of n) when the section's distance m periods apart over the last quarter of
        the window is below ``shrink_ratio`` times that over the first quarter. In (0, 1].
    """

    period_tolerance: float = 1e-6
    loose_period_tolerance: float = 1e-3
    lle_zero_tolerance: float = 0.005
    lle_sigmas: float = 3.0
    blowup_bound: float = 1e6
    marginal_sigmas: float = 2.0
    marginal_wide_error: bool = True
    jump_threshold: float = 0.1
    coexistence_tolerance: float = 0.02
    shrink_ratio: float = 0.9

    def __post_init__(self):
        for f in fields(self):
            if f.name == "marginal_wide_error":
                _check_bool(f.name, self.marginal_wide_error)
            else:
                _check_float(f.name, getattr(self, f.name), positive=f.name != "marginal_sigmas")
        if self.loose_period_tolerance < self.period_tolerance:
            raise InputError(
                f"loose_period_tolerance={self.loose_period_tolerance!r} must be >= "
                f"period_tolerance={self.period_tolerance!r}")
        if self.shrink_ratio > 1:
            raise InputError(f"shrink_ratio={self.shrink_ratio!r} must be in (0, 1]")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


#: Settings added after the first release, with the values that reproduce the behaviour from
#: before they existed: a stored sweep that lacks them was computed with these values, and a
#: spec at these values has the fingerprint it had then (one window, no ``lle_marginal``).
LEGACY_VALUES = {
    "integration": {"converge": False},
    "thresholds": {"marginal_sigmas": 0.0, "marginal_wide_error": False},
}
#: Thresholds that only take effect in a continuation sweep with a ``direction``.
HYSTERESIS_ONLY = ("jump_threshold", "coexistence_tolerance")
#: Settings that only take effect with ``converge`` on.
CONVERGE_ONLY = {
    "integration": ("period_budget", "lle_sample_periods", "chaos_min_periods"),
    "thresholds": ("shrink_ratio",),
}


def canonical_settings(integration: Integration, thresholds: Thresholds, *,
                       hysteresis: bool = False) -> dict[str, dict]:
    """The settings that determine results, as plain dicts: the later settings are left out
    where they are at their :data:`LEGACY_VALUES` (or only apply with ``converge`` and it is
    off, or to a continuation sweep with a direction and ``hysteresis`` is false), so a sweep
    at the old behaviour keeps the content (and fingerprint) it had."""
    out = {"integration": integration.as_dict(), "thresholds": thresholds.as_dict()}
    if not hysteresis:
        for name in HYSTERESIS_ONLY:
            del out["thresholds"][name]
    for part, legacy in LEGACY_VALUES.items():
        for name, value in legacy.items():
            if out[part][name] == value:
                del out[part][name]
    if not integration.converge:
        for part, names in CONVERGE_ONLY.items():
            for name in names:
                del out[part][name]
    if thresholds.marginal_sigmas == 0:  # both marginal tests are off
        out["thresholds"].pop("marginal_wide_error", None)
    return out


SETTING_NAMES = {
    "integration": tuple(f.name for f in fields(Integration)),
    "thresholds": tuple(f.name for f in fields(Thresholds)),
}


def split_settings(values: dict[str, Any]) -> tuple[dict[str, Any], Integration, Thresholds]:
    """Split ``name -> value`` into (model parameters, Integration, Thresholds).

    Names that are integration or threshold settings build those dataclasses (which check the
    values: text is parsed by the command line and the spec, in ``pipeline``, not here); all
    other names are returned as model parameter overrides, unvalidated.
    """
    params, integ, thr = {}, {}, {}
    for name, value in values.items():
        if name in SETTING_NAMES["integration"]:
            part = integ
        elif name in SETTING_NAMES["thresholds"]:
            part = thr
        else:
            params[name] = value
            continue
        if isinstance(value, str):
            # this function used to parse text; that moved to the command line's side
            raise InputError(f"{name}={value!r} is text: split_settings takes typed values; "
                             "parse text settings with pipeline.settings_from_text (same "
                             "arguments, same result)")
        part[name] = value
    return params, Integration(**integ), Thresholds(**thr)
