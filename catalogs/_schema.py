"""The zarr layout of a gearatlas store: the one definition, used by every reader and writer.

docs/schema.md is generated from this module (``python docs/generate.py``).

A store is a zarr (v3) directory whose root group carries ``gearatlas_store`` and
``schema_version`` attributes. Each sweep is the child group named after the sweep, so
``xarray.open_zarr(store, group=NAME)`` opens it. A sweep group holds:

- the two grid axes as dimension coordinates named after their parameters (attrs ``units``,
  ``long_name``, ``spacing`` = 'linear' | 'log' | 'list'), first axis = first dimension;
- every :class:`workers.ChunkResult` variable on the grid dims, plus one extra dim for the
  array-valued ones (``poincare`` of size sample_periods, ``line`` of size ``N_LINES``,
  ``state`` of size ``state_size(model)``), each with CF ``units`` (none on the two flag
  variables), a short ``long_name`` and a ``description``; zarr chunk =
  the spec's chunk shape along the grid dims and the full extent along the extra dim, so each
  pipeline chunk is exactly one zarr chunk;
- ``chunk_done`` (int8, dims ``chunk_row, chunk_col``, zarr chunk (1, 1)): 1 once a pipeline
  chunk's data are written, 0 (fill) before;
- attributes: ``schema_version``, ``model``, ``axes``, ``chunk_shape``, every fixed parameter
  as ``param_<name>``, the integration settings as ``integration_<name>``, the thresholds as
  ``threshold_<name>``, ``continuation``, ``spec_text``, ``spec_fingerprint``,
  ``gearatlas_version`` and ``created`` (UTC, ISO 8601).

Fill values (what a point that is not computed yet reads as): NaN for floats, -1
(``catalogs.NOT_COMPUTED``) for the integer variables (``regime``, ``status``, ``period``,
``transient_periods_used``). The fill is the zarr array ``fill_value`` only; no
``_FillValue``/``missing_value`` attribute is written, so xarray's default CF decoding (which for
zarr v3 does not use the zarr ``fill_value`` as a mask) leaves the integer variables as int8 /
int16 / int32 codes with -1 where not computed. ``regime`` and ``status`` carry CF
``flag_values`` / ``flag_meanings`` and a ``not_computed_value`` attribute (= -1).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

import workers
from workers.codes import NOT_COMPUTED  # the integer fill of every integer variable

SCHEMA_VERSION = 1
STORE_MARKER = "gearatlas_store"  # root group attribute that makes a zarr store a gearatlas store
#: the label of NOT_COMPUTED (a point not computed yet) in the regime and status counts
NOT_COMPUTED_LABEL = "not_computed"
CHUNK_DIMS = ("chunk_row", "chunk_col")
DONE_VARIABLE = "chunk_done"
SPACINGS = ("linear", "log", "list")
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")  # any sweep that can be read
_NEW_NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}\Z")  # the name of a new sweep



@dataclass(frozen=True)
class VariableSpec:
    """How one ChunkResult variable is stored.

    ``units`` is a CF (UDUNITS) unit string: "1" for a dimensionless quantity, absent (``None``)
    for the CF flag variables, whose values are codes, not quantities. ``long_name`` is a short
    name; ``description`` says how the quantity is defined (formula, scale, conventions).
    """

    name: str
    dtype: str
    units: str | None
    long_name: str
    description: str
    extra_dim: str | None = None

    @property
    def fill_value(self):
        return np.nan if np.dtype(self.dtype).kind == "f" else NOT_COMPUTED


_X = "X = DTE / b, the dynamic transmission error divided by the half-backlash b"
_V = VariableSpec
VARIABLES: dict[str, VariableSpec] = {
    v.name: v
    for v in [
        _V("regime", "int8", None, "steady response regime",
           "CF flag variable: the classifier's label of the steady response (flag_values, "
           "flag_meanings); -1 = not computed yet"),
        _V("period", "int16", "1", "subharmonic order",
           "smallest n (mesh periods) after which the Poincare section repeats; 0 = none found "
           "up to max_period; -1 = not computed yet"),
        _V("lle", "float64", "1", "largest Lyapunov exponent",
           "per unit dimensionless time tau = omega_n t; two-trajectory (Benettin) estimate "
           "renormalised every mesh period over the sampled periods"),
        _V("lle_error", "float64", "1", "largest Lyapunov exponent standard error",
           "standard error of lle from equal blocks of the sampled periods, per unit "
           "dimensionless time"),
        _V("dte_mean", "float64", "1", "mean dynamic transmission error",
           f"mean of X over the sampled periods; {_X}"),
        _V("dte_rms", "float64", "1", "rms dynamic transmission error",
           f"root mean square of X about its mean over the sampled periods; {_X}"),
        _V("dte_peak_to_peak", "float64", "1", "peak-to-peak dynamic transmission error",
           f"max X - min X over the sampled periods; {_X}"),
        _V("separation_fraction", "float64", "1", "tooth separation fraction",
           "fraction of the sampled time with the teeth separated, |X| < 1 (inside the "
           "backlash)"),
        _V("backside_fraction", "float64", "1", "back-side contact fraction",
           "fraction of the sampled time in back-side contact, X < -1"),
        _V("transient_periods_used", "int32", "1", "transient mesh periods",
           "mesh periods integrated and discarded before sampling (fewer than "
           "transient_periods when the adaptive transient stopped early); -1 = not computed yet"),
        _V("status", "int8", None, "classification status",
           "CF flag variable: how the classifier reached the regime (flag_values, "
           "flag_meanings); -1 = not computed yet"),
        _V("poincare_dte", "float64", "1", "Poincare section dynamic transmission error",
           f"X sampled once per mesh period (stroboscopic section) after the transient; {_X}",
           "poincare"),
        _V("line_order", "float64", "1", "spectral line order",
           "frequencies of the dominant lines of the X spectrum, in multiples of the mesh "
           "frequency, largest line first; NaN where there are fewer lines", "line"),
        _V("line_amplitude", "float64", "1", "spectral line amplitude",
           f"amplitude of each line of line_order (NaN-padded); {_X}", "line"),
        _V("initial_state", "float64", "1", "initial state",
           "dimensionless state at the start of the integration, components along 'state' "
           "(lengths in half-backlash units, velocities per unit tau)", "state"),
        _V("final_state", "float64", "1", "final state",
           "dimensionless state at the end of the integration, components along 'state' "
           "(lengths in half-backlash units, velocities per unit tau)", "state"),
    ]
}

#: Variables of a continuation sweep with a ``direction`` (``workers.run_continuation``): the
#: jump flags of each sweep direction and, with both directions, the coexistence flag.
JUMP_FLAGS = {"flag_values": [0, 1, 2], "flag_meanings": "none jump_up jump_down"}
COEXISTENCE_FLAGS = {"flag_values": [0, 1], "flag_meanings": "single coexisting"}
DERIVED_VARIABLES: dict[str, VariableSpec] = {
    v.name: v
    for v in [
        _V("jump", "int8", None, "jump of the continued branch",
           "CF flag variable: marked at the first point after a jump in the direction of "
           "travel, where the DTE rms or the mean Poincare DTE changed by more than the "
           "threshold jump_threshold from the previous point; -1 = not computed yet"),
        _V("coexistence", "int8", None, "coexisting attractors",
           "CF flag variable: 1 where the up and down sweeps ended on different attractors "
           "(period, regime unless both aperiodic, or DTE rms / mean Poincare DTE apart by "
           "more than coexistence_tolerance plus their sampling noise); -1 = not computed "
           "yet"),
    ]
}
#: The dimension of a sweep run both ways: 'up' then 'down', right after the two grid dims.
DIRECTION_DIM = "direction"
DIRECTION_VALUES = ("up", "down")


def sweep_variables(direction: str | None) -> dict[str, tuple[VariableSpec, bool]]:
    """The stored variables of a sweep with ``direction`` (None: no direction given), each
    with whether it has the ``direction`` dimension (only when ``direction = 'both'``)."""
    both = direction == "both"
    out = {n: (v, both) for n, v in VARIABLES.items()}
    if direction is not None:
        out["jump"] = (DERIVED_VARIABLES["jump"], both)
    if both:
        out["coexistence"] = (DERIVED_VARIABLES["coexistence"], False)
    return out


def sweep_direction(attrs: dict) -> str | None:
    """The ``direction`` of a sweep from its attributes (None for sweeps without one)."""
    value = attrs.get("direction")
    return str(value) if value else None


#: Variables in half-backlash units (X = DTE / b): dimensionless, units "1", scaled by b.
HALF_BACKLASH_SCALED = frozenset(n for n, v in VARIABLES.items() if _X in v.description)

#: The non-grid dimensions: name -> (long_name, what its coordinate holds).
EXTRA_DIMS = {
    "poincare": ("Poincare sample index",
                 "int32 0 .. sample_periods - 1: mesh periods after the transient"),
    "line": ("spectral line rank", "int32 0 .. N_LINES - 1: 0 = the largest line"),
    "state": ("state component",
              "the component names (strings, e.g. 'p', 'dp') as read by open_sweep, with the "
              "integer position as the non-dimension coordinate 'state_index'; stored as int32 "
              "0 .. n - 1 with the names in the attribute 'state_components'"),
}
EXTRA_DIM_LONG_NAMES = {d: v[0] for d, v in EXTRA_DIMS.items()}

#: Short names of the parameters when they are grid axes (the coordinate's ``long_name``); the
#: parameter's full description (symbol, definition) becomes its ``description``.
AXIS_LONG_NAMES = {
    "mesh_frequency": "mesh frequency",
    "mesh_damping": "mesh damping ratio",
    "load": "static mesh force",
    "x0": "initial dynamic transmission error",
    "v0": "initial dynamic transmission error velocity",
    "module": "normal module",
    "teeth_pinion": "pinion teeth",
    "teeth_gear": "gear teeth",
    "pressure_angle_deg": "pressure angle",
    "face_width": "face width",
    "density": "gear density",
    "mesh_stiffness": "mean mesh stiffness",
    "stiffness_ratio": "double to single contact stiffness ratio",
    "half_backlash": "half-backlash",
    "support_stiffness": "bearing support stiffness",
    "support_damping": "bearing damping ratio",
    "friction": "tooth friction coefficient",
    "harmonics": "stiffness harmonics kept",
}

#: workers' unit names that are not UDUNITS strings -> the CF unit (the scale goes to the
#: description). Stores written before this mapping existed hold the left-hand names.
_CF_UNITS = {"dimensionless": "1", "half-backlash": "1", "": "1"}


def cf_units(unit: str) -> str:
    """The CF units string of a workers unit name ('dimensionless' and 'half-backlash' -> '1')."""
    return _CF_UNITS.get(unit, unit)


def axis_attrs(name: str, spacing: str) -> dict:
    """The attributes of the coordinate of grid axis ``name`` (a public parameter)."""
    info = workers.PARAMETERS[name]
    description = info.description
    if info.unit == "half-backlash":
        description += " (in units of the half-backlash b)"
    elif info.unit == "dimensionless":
        description += " (dimensionless)"
    return {"units": cf_units(info.unit),
            "long_name": AXIS_LONG_NAMES.get(name, name.replace("_", " ")),
            "description": description, "spacing": spacing}


#: Attributes of a sweep group (what ``open_sweep(...).attrs`` holds): name -> meaning.
#: ``<name>`` stands for every parameter / setting name. The netCDF-safe encoding that
#: :func:`dataset_attrs` applies on reading is described in docs/schema.md.
SWEEP_ATTRIBUTES = {
    "title": "gearatlas regime atlas sweep 'NAME'",
    "Conventions": "CF-1.10",
    "schema_version": f"layout version of the sweep group ({SCHEMA_VERSION})",
    "sweep": "the sweep name (= the group name)",
    "model": "the model: " + " or ".join(workers.MODELS),
    "axes": "the two axis parameter names in dimension order, space-separated",
    "chunk_shape": "points per pipeline chunk along each axis (two integers)",
    "continuation": "1 if each point started from its predecessor's final state along "
                    "the continued axis, 0 if from the model's x0, v0",
    "continuation_axis": "the continued axis (continuation sweeps; mesh_frequency where absent)",
    "direction": "the spec's direction, 'up', 'down' or 'both' (only when the spec gives one)",
    "param_<name>": "every fixed (not swept) model parameter value, resolved (defaults "
                    "included); list parameters as numeric arrays",
    "integration_<name>": "every workers.Integration field (booleans as 0/1)",
    "threshold_<name>": "every workers.Thresholds field",
    "spec_text": "the TOML text of the spec that made the sweep",
    "spec_fingerprint": "SHA-256 of the spec's canonical content (resume / overwrite check)",
    "gearatlas_version": "version of the gearatlas that created the sweep",
    "created": "creation time, UTC, ISO 8601",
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


REGIME_FLAGS = {
    "flag_values": list(range(len(workers.REGIMES))),
    "flag_meanings": " ".join(workers.REGIMES),
}
STATUS_FLAGS = {
    "flag_values": sorted(workers.STATUS),
    "flag_meanings": " ".join(workers.STATUS[k] for k in sorted(workers.STATUS)),
}
_FLAG_COMMENT = ("-1 marks a point not computed yet; it is the zarr fill_value but not a "
                 "_FillValue, so decoded values stay integer codes")


def variable_attrs(name: str, model: str) -> dict:
    """The attributes of variable ``name`` (as stored, and as :func:`catalogs.open_sweep` shows
    them). CF flag values have the variable's own dtype, as CF asks."""
    spec = VARIABLES.get(name) or DERIVED_VARIABLES[name]
    attrs = {"long_name": spec.long_name, "description": spec.description}
    if spec.units is not None:
        attrs["units"] = spec.units
    if name in ("regime", "status", "jump", "coexistence"):
        flags = {"regime": REGIME_FLAGS, "status": STATUS_FLAGS, "jump": JUMP_FLAGS,
                 "coexistence": COEXISTENCE_FLAGS}[name]
        attrs["flag_values"] = np.array(flags["flag_values"], dtype=spec.dtype)
        attrs["flag_meanings"] = flags["flag_meanings"]
        attrs["comment"] = _FLAG_COMMENT
    if spec.dtype.startswith("int"):
        attrs["not_computed_value"] = NOT_COMPUTED
    if spec.extra_dim == "state":
        attrs["state_components"] = state_components(model)
    return attrs


def axis_names(attrs: dict) -> tuple[str, ...]:
    """The axis names from a sweep's ``axes`` attribute: the stored list or the read string."""
    axes = attrs.get("axes", ())
    return tuple(axes.split()) if isinstance(axes, str) else tuple(axes)


def _netcdf_value(value):
    """One attribute value in a form netCDF (classic or 4) stores: numbers, strings, numeric
    arrays. Booleans become 0/1, lists of strings one space-separated string, ``None``
    nothing (the key is dropped)."""
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, str) for v in value):
            return " ".join(value)
        if all(isinstance(v, (bool, np.bool_)) for v in value) and value:
            return [int(v) for v in value]
        return list(value)
    return value


def dataset_attrs(stored: dict) -> dict:
    """The attributes :func:`catalogs.open_sweep` shows for a sweep with ``stored`` attributes.

    Encoded so that ``Dataset.to_netcdf()`` takes them (see docs/schema.md): booleans as 0/1,
    the ``axes`` list as one space-separated string, ``None`` values left out; numbers, strings
    and numeric lists as stored.
    """
    return {k: _netcdf_value(v) for k, v in stored.items() if v is not None}


def check_new_name(name) -> str:
    """Validate the name of a new sweep (spec and :func:`catalogs.create_sweep`): a letter,
    then letters, digits, '_' or '-', at most 64 characters."""
    if not isinstance(name, str) or not _NEW_NAME_RE.match(name):
        raise workers.InputError(
            f"name={name!r} is not a valid sweep name; use a letter then letters, digits, '_' "
            "or '-' (at most 64 characters), e.g. 'demo'")
    return name


def check_name(name: str) -> str:
    """Validate the name of a sweep to read (a zarr group name; sweeps made before the rule of
    :func:`check_new_name` may also hold '.' or start with a digit)."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise workers.InputError(
            f"sweep name={name!r} is not a valid sweep name; use letters, digits, '_', '-' or "
            "'.', not starting with '.' or '-' (e.g. 'demo')")
    return name


#: Axis values shown whole in a message up to this many; beyond, where the order breaks.
_SHOWN_VALUES = 20


def _is_real(value) -> bool:
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def check_axis_values(name: str, values, spacing: str) -> np.ndarray:
    """The rule of a grid axis's values, its one home (``pipeline.Axis`` and
    :func:`catalogs.create_sweep` ask it): ``spacing`` one of :data:`SPACINGS`; the values a
    non-empty, 1-D sequence of finite real numbers, strictly increasing or strictly decreasing
    (so that ``.sel(method='nearest')`` works on the stored coordinate), and positive with
    'log' spacing. Returns them as a float64 array; InputError (one line) naming the axis, the
    value and the fix otherwise."""
    if spacing not in SPACINGS:
        raise workers.InputError(
            f"spacing of axis {name!r} = {spacing!r} is not one of {', '.join(SPACINGS)}; use "
            "'linear' or 'log' for a range, 'list' for values given one by one")
    if isinstance(values, np.ndarray):
        if values.ndim != 1:
            raise workers.InputError(
                f"axis {name!r} values have shape {values.shape}, not one dimension; give one "
                "value per grid line (a 1-D array or a list)")
        given = None
        if values.dtype.kind not in "iuf":
            given = values.tolist()  # checked one by one below, for the message
    elif isinstance(values, (str, bytes, Mapping)) or not hasattr(values, "__iter__"):
        raise workers.InputError(f"axis {name!r} values={values!r} is not a list of numbers; "
                                 "give a list such as [0.5, 1.0, 1.5]")
    else:
        given = list(values)
    if given is not None:
        for v in given:
            if not _is_real(v) or not math.isfinite(v):
                raise workers.InputError(f"axis {name!r}: value {v!r} is not a finite number; "
                                         "give finite real numbers")
    arr = np.asarray(values if given is None else given, dtype=float)
    if arr.size == 0:
        raise workers.InputError(f"axis {name!r} is empty; give at least one value")
    if given is None and not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)][0].item()
        raise workers.InputError(f"axis {name!r}: value {bad!r} is not a finite number; give "
                                 "finite real numbers")
    steps = np.diff(arr)
    if arr.size > 1 and not (np.all(steps > 0) or np.all(steps < 0)):
        if arr.size <= _SHOWN_VALUES:
            shown = f"got {given if given is not None else arr.tolist()!r}"
        else:
            first = np.sign(steps[0])  # the direction the first step sets; 0: a repeat
            k = 0 if first == 0 else int(np.flatnonzero(np.sign(steps) != first)[0])
            shown = (f"got {arr.size} values, value {k + 1} = {arr[k + 1].item()!r} after "
                     f"{arr[k].item()!r}")
        raise workers.InputError(
            f"axis {name!r} values must be strictly increasing or strictly decreasing (no "
            f"repeats) so that .sel(method='nearest') works ({shown}); sort them")
    if spacing == "log" and not np.all(arr > 0):
        raise workers.InputError(
            f"axis {name!r}: spacing='log' needs positive values, got {arr.min().item()!r}; use "
            "positive values or linear spacing")
    return arr


# ---- the chunk geometry: the one definition, used by the planner, the writer and the readers.
# Chunk (i, j) of a grid of shape (n0, n1) in chunks of (c0, c1) covers rows
# i*c0 : min((i+1)*c0, n0) and columns j*c1 : min((j+1)*c1, n1); the last chunk along an axis
# may be shorter. Pipeline chunks are exactly the zarr chunks of every stored variable.
def chunk_grid(shape: tuple[int, int], chunks: tuple[int, int]) -> tuple[int, int]:
    """Number of pipeline chunks along each grid dim."""
    return tuple(-(-n // c) for n, c in zip(shape, chunks, strict=True))


def chunk_slices(shape: tuple[int, int], chunks: tuple[int, int],
                 index: tuple[int, int]) -> tuple[slice, slice]:
    """The grid slices of pipeline chunk ``index``."""
    return tuple(slice(i * c, min((i + 1) * c, n))
                 for i, c, n in zip(index, chunks, shape, strict=True))


def points_in_chunks(shape: tuple[int, int], chunks: tuple[int, int], which) -> int:
    """Grid points in the chunks where the chunk-grid boolean mask ``which`` is true."""
    (n0, n1), (c0, c1) = shape, chunks
    which = np.asarray(which, dtype=np.int64)
    rows = np.minimum(c0, n0 - c0 * np.arange(which.shape[0]))
    cols = np.minimum(c1, n1 - c1 * np.arange(which.shape[1]))
    return int(rows @ which @ cols)
