"""The CF flag variables of a sweep (``regime``, ``status``): their codes and meanings, and the
count of points per meaning, whether the variable is an xarray DataArray or read straight from
zarr (:class:`_Stored`). Shared by the atlas, the plots and the damage-tolerant reader."""

from __future__ import annotations

import numpy as np

from workers import InputError

from . import _schema as S


def _flags(da) -> tuple[list[int], list[str]]:
    """The flag codes and their meanings of a flag variable (a DataArray or a :class:`_Stored`),
    from its CF ``flag_values`` and ``flag_meanings`` attributes."""
    values = da.attrs.get("flag_values")
    meanings = da.attrs.get("flag_meanings")
    if values is None or meanings is None:
        raise InputError(f"variable {da.name!r} has no CF flag_values/flag_meanings attributes; "
                         "give the 'regime' or 'status' variable of a sweep")
    values = [int(v) for v in np.atleast_1d(values)]
    meanings = str(meanings).split()
    if len(values) != len(meanings):
        raise InputError(f"variable {da.name!r}: {len(values)} flag_values but "
                         f"{len(meanings)} flag_meanings")
    return values, meanings


def _counts(da) -> dict[str, int]:
    """Points per flag meaning, in code order, then ``not_computed`` (the fill code)."""
    values, meanings = _flags(da)
    codes = np.asarray(da.values).ravel()
    out = {m: int((codes == v).sum()) for v, m in zip(values, meanings, strict=True)}
    out[S.NOT_COMPUTED_LABEL] = int(codes.size - sum(out.values()))
    return out


class _Stored:
    """A stored flag variable as :func:`_counts` reads it (``name``, ``attrs``, ``values``),
    straight from zarr: its attributes as :func:`catalogs.open_sweep` shows them."""

    def __init__(self, group, name: str, model: str, values=None):
        array = group[name]
        stored = dict(array.attrs)
        self.name = name
        self.attrs = S.variable_attrs(name, model)
        for key in ("flag_values", "flag_meanings"):  # the store's own codes, as in _user_view
            if key in stored:
                self.attrs[key] = stored[key]
        self.values = np.asarray(array[...] if values is None else values)
