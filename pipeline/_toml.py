"""The TOML side of a spec: the unknown-key rule of a table, and the values that
:meth:`pipeline.SweepSpec.to_toml` writes (TOML that ``tomllib`` reads back to the same values;
the standard library reads TOML but does not write it)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

from workers import InputError

__all__ = ["check_keys", "emit_toml_value"]


def check_keys(where: str, table: Mapping, allowed: Sequence[str]) -> None:
    for key in table:
        if key not in allowed:
            raise InputError(f"{where}: unknown key {key!r}; allowed keys are: "
                             f"{', '.join(allowed)}")


def emit_toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(emit_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")
