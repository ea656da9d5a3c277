"""How many worker processes an embedded cluster starts by default (numpy-free: the command
line's help text shows it)."""

from __future__ import annotations

from workers._compile import usable_cpus

__all__ = ["default_workers"]


def default_workers() -> int:
    """Worker processes of an embedded cluster by default: one per core this process may use."""
    return max(1, usable_cpus())
