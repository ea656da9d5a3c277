"""The results of the runs (:mod:`workers._run`): a chunk's arrays (:class:`ChunkResult`, and
:class:`ChunkVariables` for a continuation swept both ways) and one point's
(:class:`PointResult`, drawn by :func:`workers.plot_point`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from .parameters import DimensionlessGroups
from .settings import Integration

__all__ = ["ChunkResult", "ChunkVariables", "PointResult"]


@dataclass(frozen=True)
class ChunkResult:
    """Results of a chunk of points; every field's leading dimensions are the chunk shape S.

    Units: DTE quantities in half-backlash units, LLE per unit dimensionless time, fractions of
    the sampled time, line orders in multiples of the mesh frequency.
    """

    regime: np.ndarray  # int8, codes into REGIMES
    period: np.ndarray  # int16, 0 = none found
    lle: np.ndarray
    lle_error: np.ndarray
    dte_mean: np.ndarray
    dte_rms: np.ndarray
    dte_peak_to_peak: np.ndarray
    separation_fraction: np.ndarray
    backside_fraction: np.ndarray
    transient_periods_used: np.ndarray  # int32
    status: np.ndarray  # int8, codes into STATUS
    poincare_dte: np.ndarray  # S + (sample_periods,)
    line_order: np.ndarray  # S + (N_LINES,)
    line_amplitude: np.ndarray  # S + (N_LINES,)
    initial_state: np.ndarray  # S + (state_size,)
    final_state: np.ndarray  # S + (state_size,)

    EXTRA_DIMS: ClassVar[dict[str, str]] = {
        "poincare_dte": "poincare",
        "line_order": "line",
        "line_amplitude": "line",
        "initial_state": "state",
        "final_state": "state",
    }

    @property
    def shape(self) -> tuple[int, ...]:
        return self.regime.shape

    def variables(self) -> dict[str, np.ndarray]:
        """Every result array by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class PointResult:
    """The result of :func:`run_point`: one point, with the trajectory when asked for."""

    model: str
    params: dict[str, Any]
    groups: DimensionlessGroups
    integration: Integration
    regime: str
    regime_code: int
    period: int
    lle: float
    lle_error: float
    dte_mean: float
    dte_rms: float
    dte_peak_to_peak: float
    separation_fraction: float
    backside_fraction: float
    transient_periods_used: int
    status: str
    poincare_dte: np.ndarray
    poincare_state: np.ndarray  # (sample_periods, state_size)
    poincare_dte_velocity: np.ndarray
    line_order: np.ndarray
    line_amplitude: np.ndarray
    initial_state: np.ndarray
    final_state: np.ndarray
    time: np.ndarray | None = None  # tau over the sampled window
    dte: np.ndarray | None = None
    dte_velocity: np.ndarray | None = None
    spectrum_order: np.ndarray | None = None
    spectrum_amplitude: np.ndarray | None = None

    def as_json(self) -> dict[str, Any]:
        """A JSON-ready dict of the scalar results, parameters and dimensionless groups."""

        def clean(v):
            if isinstance(v, float) and not math.isfinite(v):
                return None
            return v

        lines = [
            {"order": clean(float(o)), "amplitude": clean(float(a))}
            for o, a in zip(self.line_order, self.line_amplitude, strict=True)
            if math.isfinite(o)
        ]
        return {
            "model": self.model,
            "regime": self.regime,
            "period": self.period,
            "lle": clean(self.lle),
            "lle_error": clean(self.lle_error),
            "dte_mean": clean(self.dte_mean),
            "dte_rms": clean(self.dte_rms),
            "dte_peak_to_peak": clean(self.dte_peak_to_peak),
            "separation_fraction": clean(self.separation_fraction),
            "backside_fraction": clean(self.backside_fraction),
            "transient_periods_used": self.transient_periods_used,
            "status": self.status,
            "spectral_lines": lines,
            "params": {k: list(v) if isinstance(v, tuple) else v for k, v in self.params.items()},
            "dimensionless": {k: list(v) if isinstance(v, tuple) else v
                              for k, v in self.groups.as_dict().items()},
            "integration": self.integration.as_dict(),
        }

    def summary(self) -> str:
        """A short human-readable report."""
        lines = ", ".join(f"{o:g}x: {a:.3g}" for o, a in
                          zip(self.line_order, self.line_amplitude, strict=True)
                          if math.isfinite(o))
        return "\n".join([
            f"model {self.model}, mesh_frequency {self.params['mesh_frequency']:g} (dimensionless)",
            f"regime         {self.regime} (period {self.period}, status {self.status})",
            f"LLE            {self.lle:.4g} +- {self.lle_error:.2g} per unit dimensionless time",
            f"DTE            mean {self.dte_mean:.4g}, rms {self.dte_rms:.4g}, "
            f"peak-to-peak {self.dte_peak_to_peak:.4g} (half-backlash units)",
            f"contact        separated {self.separation_fraction:.3f}, "
            f"back side {self.backside_fraction:.3f} of the time",
            f"spectral lines {lines} (multiples of the mesh frequency: amplitude)",
            "dimensionless groups:",
            "  " + str(self.groups).replace("\n", "\n  "),
        ])


class ChunkVariables(dict):
    """The results of :func:`run_continuation`: variable name -> array (a plain dict with the
    ``regime`` array as an attribute too, like :class:`ChunkResult`)."""

    @property
    def regime(self) -> np.ndarray:
        return self["regime"]

    def variables(self) -> dict[str, np.ndarray]:
        return dict(self)
