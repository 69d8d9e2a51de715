"""The independent reference values of the model, shipped in tests/data/reference_cases.json.

Where they come from and which conventions they use: tests/data/README.md.  Every test
that compares against them reads them through this module, from inside the repository.
"""
from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

CASES_PATH = Path(__file__).resolve().parent / "data" / "reference_cases.json"


@lru_cache(maxsize=1)
def reference_data() -> dict[str, Any]:
    """The whole file: ``about``, ``parameters`` and ``cases`` (read once)."""
    return json.loads(CASES_PATH.read_text())


def reference_cases() -> list[dict[str, Any]]:
    """The list of reference states of the 3PRRR (see tests/data/README.md for the keys)."""
    return reference_data()["cases"]
