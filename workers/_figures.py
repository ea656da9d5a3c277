"""The rule for a figure's path and the writing of a figure, shared by every plot (the point's
here in :mod:`workers`, the sweep's in :mod:`catalogs`). No matplotlib is imported here."""

from __future__ import annotations

import os

from ._errors import InputError

__all__ = ["FORMATS", "check_figure_path", "save_figure"]

FORMATS = (".png", ".svg", ".pdf")


def check_figure_path(path) -> str | None:
    """``path`` as a string if a figure can be written there (.png, .svg or .pdf into an existing
    directory); ``None`` for no path; InputError otherwise."""
    if path is None:
        return None
    p = os.fspath(path)
    ext = os.path.splitext(p)[1].lower()
    if ext not in FORMATS:
        raise InputError(f"figure path {p!r} must end in .png, .svg or .pdf; e.g. "
                         "regime-map.png")
    parent = os.path.dirname(os.path.abspath(p))
    if not os.path.isdir(parent):
        raise InputError(f"figure path {p!r}: directory {parent!r} does not exist; create it "
                         "or give another path")
    return p


def save_figure(fig, path):
    """Write ``fig`` to ``path`` (a checked path, or ``None``: nothing) and return it."""
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig
