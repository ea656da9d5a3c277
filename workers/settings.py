"""Integration and classification settings: frozen dataclasses that validate themselves."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from ._errors import InputError

__all__ = ["Integration", "Thresholds", "SETTING_NAMES", "split_settings"]


def _check_int(name: str, value: Any, lo: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise InputError(f"{name}={value!r} must be an integer >= {lo}")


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
        ``steps_per_period``. Default (None): ``min(64, steps_per_period)``.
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
    """

    steps_per_period: int = 256
    transient_periods: int = 500
    sample_periods: int = 256
    max_period: int = 32
    spectrum_samples_per_period: int | None = None
    lle: bool = True
    lle_perturbation: float = 1e-8
    adaptive_transient: bool = False
    settle_periods: int = 32
    min_transient_periods: int = 64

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
                               min(64, self.steps_per_period))
        _check_int("spectrum_samples_per_period", self.spectrum_samples_per_period, 1)
        if self.steps_per_period % self.spectrum_samples_per_period:
            raise InputError(
                f"spectrum_samples_per_period={self.spectrum_samples_per_period!r} must divide "
                f"steps_per_period={self.steps_per_period!r}")
        for name in ("lle", "adaptive_transient"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name}={getattr(self, name)!r} must be true or false")
        _check_float("lle_perturbation", self.lle_perturbation)
        _check_int("settle_periods", self.settle_periods, 1)
        _check_int("min_transient_periods", self.min_transient_periods, 0)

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
    """

    period_tolerance: float = 1e-6
    loose_period_tolerance: float = 1e-3
    lle_zero_tolerance: float = 0.005
    lle_sigmas: float = 3.0
    blowup_bound: float = 1e6

    def __post_init__(self):
        for f in fields(self):
            _check_float(f.name, getattr(self, f.name))
        if self.loose_period_tolerance < self.period_tolerance:
            raise InputError(
                f"loose_period_tolerance={self.loose_period_tolerance!r} must be >= "
                f"period_tolerance={self.period_tolerance!r}")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


SETTING_NAMES = {
    "integration": tuple(f.name for f in fields(Integration)),
    "thresholds": tuple(f.name for f in fields(Thresholds)),
}


def _parse_setting(cls, name: str, value: Any) -> Any:
    ftype = {f.name: f.type for f in fields(cls)}[name]
    if not isinstance(value, str):
        return value
    text = value.strip()
    try:
        if ftype == "bool":
            low = text.lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if ftype.startswith("int"):
            return int(text)
        return float(text)
    except ValueError:
        raise InputError(f"{name}={value!r} is not a valid {ftype}") from None


def split_settings(values: dict[str, Any]) -> tuple[dict[str, Any], Integration, Thresholds]:
    """Split ``name -> value`` into (model parameters, Integration, Thresholds).

    Names that are integration or threshold settings build those dataclasses (strings parsed);
    all other names are returned as model parameter overrides, unvalidated.
    """
    params, integ, thr = {}, {}, {}
    for name, value in values.items():
        if name in SETTING_NAMES["integration"]:
            integ[name] = _parse_setting(Integration, name, value)
        elif name in SETTING_NAMES["thresholds"]:
            thr[name] = _parse_setting(Thresholds, name, value)
        else:
            params[name] = value
    return params, Integration(**integ), Thresholds(**thr)
