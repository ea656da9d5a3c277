"""Lazy public names of a package: each resolved from its module on first use, so that importing
``workers``, ``catalogs`` or ``pipeline`` (and so starting the command line) costs nothing."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_exports(package: str, table: dict[str, str],
                 namespace: dict) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of ``package``.

    ``table`` maps a public name to the (relative) module that defines it; a name not in it
    resolves to the package's submodule of that name if there is one (``pipeline._submit``).
    A resolved value is stored in ``namespace`` (the package's globals), so later look-ups are
    plain attribute reads.
    """

    def __getattr__(name: str):
        module = table.get(name)
        if module is None:
            try:  # a submodule not imported yet
                return importlib.import_module(f".{name}", package)
            except ModuleNotFoundError as exc:
                if exc.name != f"{package}.{name}":  # a dependency of that submodule is missing
                    raise
                raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module, package), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted([*namespace, *table])

    return __getattr__, __dir__
