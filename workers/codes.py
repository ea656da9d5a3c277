"""The regime and status codes: one definition, used by the kernel, the classifier, the window
driver, the store schema (CF flags) and the CLI.

Stored as int8; -1 (:data:`NOT_COMPUTED`) is the store's fill for a point not computed yet.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["Regime", "Status", "NOT_COMPUTED", "REGIMES", "STATUS", "REGIME_CODES",
           "STATUS_CODES", "REGIME_NOT_COMPUTED", "STATUS_NOT_COMPUTED"]

#: The code of a point not computed yet (the zarr fill of ``regime`` and ``status``).
NOT_COMPUTED = -1


class Regime(IntEnum):
    """The label of a steady response (the decision rule is :func:`workers.classify`)."""

    #: the Poincare section repeats every mesh period
    PERIODIC = 0
    #: it repeats every n > 1 periods (or is attracting without a period <= max_period)
    SUBHARMONIC = 1
    #: aperiodic with a largest Lyapunov exponent indistinguishable from zero
    QUASIPERIODIC = 2
    #: aperiodic with a positive largest Lyapunov exponent
    CHAOTIC = 3
    #: the integration blew up (non-finite state or beyond blowup_bound)
    UNBOUNDED = 4


class Status(IntEnum):
    """How far a label can be trusted, and why not where it cannot."""

    #: the label stands
    OK = 0
    #: the period was found only at loose_period_tolerance
    UNSETTLED = 1
    #: attracting (LLE < 0) but no period <= max_period: a longer subharmonic or still settling
    APERIODIC_STABLE = 2
    #: the state became non-finite (regime unbounded)
    NONFINITE = 3
    #: a state component exceeded blowup_bound (regime unbounded)
    BOUND_EXCEEDED = 4
    #: aperiodic, and no LLE was computed (lle = false)
    APERIODIC_NO_LLE = 5
    #: the point spent its period_budget before two windows agreed (converge)
    UNCONVERGED = 6
    #: the LLE is within marginal_sigmas error bars of the chaotic/quasi-periodic boundary
    LLE_MARGINAL = 7


#: Regime names in code order, and status code -> name (the CF flag meanings of the store).
REGIMES = tuple(r.name.lower() for r in Regime)
STATUS = {int(s): s.name.lower() for s in Status}
#: Code of each regime and status name.
REGIME_CODES = {name: code for code, name in enumerate(REGIMES)}
STATUS_CODES = {name: code for code, name in STATUS.items()}
#: the 0.1.0 names of NOT_COMPUTED, kept for existing scripts (one value, not three)
REGIME_NOT_COMPUTED = NOT_COMPUTED
STATUS_NOT_COMPUTED = NOT_COMPUTED
