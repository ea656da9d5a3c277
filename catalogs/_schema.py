"""The zarr layout of a gearatlas store: the one definition, used by every reader and writer.

A store is a zarr (v3) directory whose root group carries ``gearatlas_store`` and
``schema_version`` attributes. Each sweep is the child group named after the sweep, so
``xarray.open_zarr(store, group=NAME)`` opens it. A sweep group holds:

- the two grid axes as dimension coordinates named after their parameters (attrs ``units``,
  ``long_name``, ``spacing`` = 'linear' | 'log' | 'list'), first axis = first dimension;
- every :class:`workers.ChunkResult` variable on the grid dims, plus one extra dim for the
  array-valued ones (``poincare`` of size sample_periods, ``line`` of size ``N_LINES``,
  ``state`` of size ``state_size(model)``), each with ``units`` and ``long_name``; zarr chunk =
  the spec's chunk shape along the grid dims and the full extent along the extra dim, so each
  pipeline chunk is exactly one zarr chunk;
- ``chunk_done`` (int8, dims ``chunk_row, chunk_col``, zarr chunk (1, 1)): 1 once a pipeline
  chunk's data are written, 0 (fill) before;
- attributes: ``schema_version``, ``model``, ``axes``, ``chunk_shape``, every fixed parameter
  as ``param_<name>``, the integration settings as ``integration_<name>``, the thresholds as
  ``threshold_<name>``, ``continuation``, ``spec_text``, ``spec_fingerprint``,
  ``gearatlas_version`` and ``created`` (UTC, ISO 8601).

Fill values (what a point that is not computed yet reads as): NaN for floats, -1 for the
integer variables (``regime`` = ``REGIME_NOT_COMPUTED``, ``status`` = ``STATUS_NOT_COMPUTED``,
``period``, ``transient_periods_used``). The fill is the zarr array ``fill_value`` only; no
``_FillValue``/``missing_value`` attribute is written, so xarray's default CF decoding (which for
zarr v3 does not use the zarr ``fill_value`` as a mask) leaves the integer variables as int8 /
int16 / int32 codes with -1 where not computed. ``regime`` and ``status`` carry CF
``flag_values`` / ``flag_meanings`` and a ``not_computed_value`` attribute (= -1).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

import workers

SCHEMA_VERSION = 1
STORE_MARKER = "gearatlas_store"  # root group attribute that makes a zarr store a gearatlas store
NOT_COMPUTED = -1  # integer fill of every integer variable (= workers.REGIME_NOT_COMPUTED)
NOT_COMPUTED_LABEL = "not_computed"
CHUNK_DIMS = ("chunk_row", "chunk_col")
DONE_VARIABLE = "chunk_done"
SPACINGS = ("linear", "log", "list")
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")



@dataclass(frozen=True)
class VariableSpec:
    """How one ChunkResult variable is stored."""

    name: str
    dtype: str
    units: str
    long_name: str
    extra_dim: str | None = None

    @property
    def fill_value(self):
        return np.nan if np.dtype(self.dtype).kind == "f" else NOT_COMPUTED


_V = VariableSpec
VARIABLES: dict[str, VariableSpec] = {
    v.name: v
    for v in [
        _V("regime", "int8", "1", "steady response regime"),
        _V("period", "int16", "1",
           "subharmonic order n of the Poincare section, mesh periods (0 = none found)"),
        _V("lle", "float64", "1", "largest Lyapunov exponent per unit dimensionless time tau"),
        _V("lle_error", "float64", "1", "standard error of the largest Lyapunov exponent"),
        _V("dte_mean", "float64", "half-backlash", "mean dynamic transmission error"),
        _V("dte_rms", "float64", "half-backlash",
           "rms of the dynamic transmission error about its mean"),
        _V("dte_peak_to_peak", "float64", "half-backlash",
           "peak-to-peak dynamic transmission error"),
        _V("separation_fraction", "float64", "1",
           "fraction of the sampled time with the teeth separated (|DTE| < 1)"),
        _V("backside_fraction", "float64", "1",
           "fraction of the sampled time in back-side contact (DTE < -1)"),
        _V("transient_periods_used", "int32", "1", "mesh periods of transient discarded"),
        _V("status", "int8", "1", "classification status"),
        _V("poincare_dte", "float64", "half-backlash",
           "stroboscopic (once per mesh period) DTE samples after the transient", "poincare"),
        _V("line_order", "float64", "1",
           "dominant DTE spectral lines, multiples of the mesh frequency", "line"),
        _V("line_amplitude", "float64", "half-backlash",
           "amplitudes of the dominant DTE spectral lines (NaN-padded)", "line"),
        _V("initial_state", "float64", "1",
           "initial state of the integration (dimensionless)", "state"),
        _V("final_state", "float64", "1", "final state of the integration (dimensionless)",
           "state"),
    ]
}

EXTRA_DIM_LONG_NAMES = {
    "poincare": "Poincare sample index (mesh periods after the transient)",
    "line": "rank of the spectral line (0 = largest)",
    "state": "state component index",
}

REGIME_FLAGS = {
    "flag_values": list(range(len(workers.REGIMES))),
    "flag_meanings": " ".join(workers.REGIMES),
}
STATUS_FLAGS = {
    "flag_values": sorted(workers.STATUS),
    "flag_meanings": " ".join(workers.STATUS[k] for k in sorted(workers.STATUS)),
}


def extra_dim_sizes(model: str, integration: workers.Integration) -> dict[str, int]:
    """Sizes of the non-grid dimensions of a sweep of ``model`` run with ``integration``."""
    return {
        "poincare": integration.sample_periods,
        "line": workers.N_LINES,
        "state": workers.state_size(model),
    }


def state_components(model: str) -> str:
    """Space-separated state component names (for the ``state`` dim's attributes)."""
    return " ".join(workers.state_names(model))


def variable_attrs(name: str, model: str) -> dict:
    """The attributes stored with variable ``name``."""
    spec = VARIABLES[name]
    attrs = {"long_name": spec.long_name}
    if name in ("regime", "status"):
        attrs.update(REGIME_FLAGS if name == "regime" else STATUS_FLAGS)
        attrs["not_computed_value"] = NOT_COMPUTED
        attrs["comment"] = ("-1 marks a point not computed yet; it is the zarr fill_value but "
                            "not a _FillValue, so decoded values stay integer codes")
    else:
        attrs["units"] = spec.units
        if spec.dtype.startswith("int"):
            attrs["not_computed_value"] = NOT_COMPUTED
    if spec.extra_dim == "state":
        attrs["state_components"] = state_components(model)
    return attrs


def check_name(name: str) -> str:
    """Validate a sweep name (it becomes a zarr group name)."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise workers.InputError(
            f"sweep name={name!r} is not a valid sweep name; use letters, digits, '_', '-' or "
            "'.', not starting with '.' or '-' (e.g. 'demo')")
    return name


def chunk_grid(shape: tuple[int, int], chunks: tuple[int, int]) -> tuple[int, int]:
    """Number of pipeline chunks along each grid dim."""
    return tuple(-(-n // c) for n, c in zip(shape, chunks, strict=True))


def chunk_slices(shape: tuple[int, int], chunks: tuple[int, int],
                 index: tuple[int, int]) -> tuple[slice, slice]:
    """The grid slices of pipeline chunk ``index``."""
    return tuple(slice(i * c, min((i + 1) * c, n))
                 for i, c, n in zip(index, chunks, shape, strict=True))
