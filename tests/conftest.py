"""Shared pytest configuration (keep it small: several helpers add to it)."""

from __future__ import annotations

import sys
from pathlib import Path

# The independent reference implementations live in tests/naive.py; make ``import naive``
# work whichever way pytest imports the test modules.
_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)
