"""Text to settings: the ``--set NAME=VALUE`` arguments of the command line and the string values
a spec may give, parsed into the types of the :class:`workers.Integration` and
:class:`workers.Thresholds` fields (those field types are the one source of truth; the
dataclasses then check the values). Standard library only: the command line starts at once."""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any

from workers import InputError, Integration, Thresholds, split_settings
from workers.settings import SETTING_NAMES

__all__ = ["parse_sets", "parse_setting", "settings_from_text"]

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


def parse_sets(items: list[str] | None, *, example: str) -> dict[str, str]:
    """``--set NAME=VALUE`` arguments as ``NAME -> VALUE`` text (``example`` shows the form in
    the message for an argument without ``=``)."""
    out: dict[str, str] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--set {item!r} is not NAME=VALUE; write e.g. --set {example}")
        out[name.strip()] = value.strip()
    return out


def _field_type(cls: type, name: str) -> type:
    """The type of field ``name`` of ``cls`` (``int`` for ``int | None``)."""
    hint = typing.get_type_hints(cls)[name]
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    return hint


def parse_setting(cls: type, name: str, value: Any) -> Any:
    """``value`` of field ``name`` of ``cls`` parsed into the field's type when it is text (a
    bool from 1/0, true/false, yes/no, on/off); other values are returned as they are."""
    if not isinstance(value, str):
        return value
    kind = _field_type(cls, name)
    text = value.strip()
    try:
        if kind is bool:
            low = text.lower()
            if low in _TRUE:
                return True
            if low in _FALSE:
                return False
            raise ValueError
        return kind(text)
    except ValueError:
        shown = {f.name: f.type for f in dataclasses.fields(cls)}[name]
        fix = "; use true or false (also 1/0, yes/no, on/off)" if kind is bool else ""
        raise InputError(f"{name}={value!r} is not a valid {shown}{fix}") from None


def settings_from_text(values: dict[str, Any]) -> tuple[dict[str, Any], Integration,
                                                            Thresholds]:
    """:func:`workers.split_settings` of ``values`` whose settings may be text (parsed first);
    the other names are returned as model parameter overrides, as they are."""
    parsed = {}
    for name, value in values.items():
        if name in SETTING_NAMES["integration"]:
            value = parse_setting(Integration, name, value)
        elif name in SETTING_NAMES["thresholds"]:
            value = parse_setting(Thresholds, name, value)
        parsed[name] = value
    return split_settings(parsed)
