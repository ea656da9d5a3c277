"""One grid axis of a sweep (:class:`Axis`): a parameter name and its values, from a TOML table
``{start, stop, num, spacing}``, ``{values = [...]}`` or a plain list. The table's own rules
(its keys, start/stop/num, the size limit) are checked here; the rule of the values themselves
is the store's (:func:`catalogs.check_axis_values`), asked once per axis."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from catalogs import SPACINGS as STORED_SPACINGS
from catalogs import check_axis_values
from workers import InputError

from ._toml import check_keys

__all__ = ["Axis", "AXIS_KEYS", "SPACINGS", "MAX_AXIS_POINTS"]

#: The spacings of a ``{start, stop, num}`` range: the store's, less 'list' (explicit values).
SPACINGS = tuple(s for s in STORED_SPACINGS if s != "list")
#: The keys of one axis table of ``[sweep.axes]``: key -> (default, rule and meaning).
AXIS_KEYS: dict[str, tuple[str, str]] = {
    "start": ("required with stop, num", "first value, a finite number"),
    "stop": ("required with start, num", "last value (included), a finite number"),
    "num": ("required with start, stop", "number of values, an integer >= 1 (start != stop if "
            "num > 1)"),
    "spacing": ('"linear"', "'linear' (numpy.linspace) or 'log' (numpy.geomspace, positive "
                "bounds); with values = [...] only a label, default 'list'"),
    "values": ("instead of start/stop/num", "an explicit list of finite, strictly increasing "
               "or decreasing values (a plain list `name = [...]` works too)"),
}
_RANGE_KEYS = ("start", "stop", "num", "spacing")
#: The most values of one axis, checked before its array is built. An axis is held in memory as
#: its values (and stored whole as a coordinate that xarray loads as an index), and validated
#: value by value: at most 1e5 values (0.8 MB; ~3 s to validate).
MAX_AXIS_POINTS = 100_000


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class Axis:
    """One grid axis: a public model parameter and its values.

    Parameters
    ----------
    name : str
        A public parameter of the model (``workers.parameter_names(model)``).
    values : tuple of float
        Strictly monotonic, finite values.
    spacing : {'linear', 'log', 'list'}
        How the values were given (stored as a coordinate attribute).
    """

    name: str
    values: tuple[float, ...]
    spacing: str = "list"

    def __post_init__(self):
        if len(self.values) > MAX_AXIS_POINTS:  # before any array is built
            raise InputError(f"axis {self.name!r} has {len(self.values)} values, more than the "
                             f"limit of {MAX_AXIS_POINTS} points per axis; use fewer points or "
                             "split the range into several sweeps")
        arr = check_axis_values(self.name, self.values, self.spacing)  # the store's rule
        object.__setattr__(self, "values", tuple(arr.tolist()))

    @property
    def array(self) -> np.ndarray:
        """The values as a float64 array."""
        return np.asarray(self.values, dtype=float)

    def __len__(self) -> int:
        return len(self.values)

    @classmethod
    def from_table(cls, name: str, table: Any) -> Axis:
        """Build from ``{start, stop, num, spacing}``, ``{values = [...]}`` or a plain list."""
        if not isinstance(name, str) or not name.isidentifier():
            raise InputError(f"[sweep.axes]: {name!r} is not a parameter name; name two "
                             "parameters, e.g. support_stiffness and mesh_frequency")
        where = f"[sweep.axes] {name}"
        if isinstance(table, (list, tuple, np.ndarray)):
            table = {"values": list(table)}
        if not isinstance(table, Mapping):
            raise InputError(f"{where} = {table!r} is not a table; write {name} = "
                             "{ start = ..., stop = ..., num = ... } or { values = [...] }")
        if "values" in table:
            if set(table) - {"values", "spacing"}:
                raise InputError(f"{where}: give either values = [...] or start/stop/num, "
                                 f"not both (got keys {sorted(table)!r})")
            values = table["values"]
            if not isinstance(values, (list, tuple, np.ndarray)):
                raise InputError(f"{where}: values={values!r} is not a list; write values = "
                                 "[0.5, 1.0, 1.5]")
            values = values.tolist() if isinstance(values, np.ndarray) else list(values)
            return cls(name, tuple(values), table.get("spacing", "list"))
        check_keys(where, table, _RANGE_KEYS + ("values",))
        missing = [k for k in ("start", "stop", "num") if k not in table]
        if missing:
            raise InputError(f"{where}: missing {', '.join(missing)}; write {name} = "
                             "{ start = ..., stop = ..., num = ... } or { values = [...] }")
        start, stop, num = table["start"], table["stop"], table["num"]
        spacing = table.get("spacing", "linear")
        for key, v in (("start", start), ("stop", stop)):
            if not _is_number(v) or not math.isfinite(v):
                raise InputError(f"{where}: {key}={v!r} is not a finite number; give a real "
                                 "number")
        if isinstance(num, bool) or not isinstance(num, int):
            raise InputError(f"{where}: num={num!r} is not an integer; give the number of "
                             "points, e.g. num = 16")
        if num == 0:
            raise InputError(f"{where}: num=0 makes an empty axis; give num >= 1")
        if num < 1:
            raise InputError(f"{where}: num={num!r} must be >= 1; give the number of points")
        if num > MAX_AXIS_POINTS:
            raise InputError(f"{where}: num={num!r} is more than the limit of "
                             f"{MAX_AXIS_POINTS} points per axis; use fewer points or split "
                             "the range into several sweeps")
        if spacing not in SPACINGS:
            raise InputError(f"{where}: spacing={spacing!r} is not allowed; use 'linear' or "
                             "'log'")
        if num > 1 and start == stop:
            raise InputError(f"{where}: start = stop = {start!r} with num={num!r} repeats one "
                             "value; use num = 1 or different bounds")
        if spacing == "log":
            if not (start > 0 and stop > 0):
                raise InputError(f"{where}: log spacing needs positive bounds, got start="
                                 f"{start!r}, stop={stop!r}; use positive bounds or spacing = "
                                 "'linear'")
            values = np.geomspace(float(start), float(stop), num)
        else:
            values = np.linspace(float(start), float(stop), num)
        return cls(name, tuple(values.tolist()), spacing)

    def as_table(self) -> dict[str, Any]:
        """A TOML-able table that rebuilds these exact values (and the spacing label)."""
        return {"values": list(self.values), "spacing": self.spacing}
