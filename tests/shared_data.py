"""Where the real test data lives: ``../shared/data`` beside the project (or ``$MESHSEQ_DATA``).

Import it as ``from shared_data import data_path`` (``tests/`` is on ``sys.path``: ``pythonpath`` in
pyproject.toml); a test that reads the data carries ``@pytest.mark.realdata`` (tests/markerguard.py checks).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MESHSEQ_DATA", ROOT.parent / "shared" / "data"))


def data_path(*parts: str) -> Path:
    """Path below ``../shared/data``; skips the test with a message where it is absent."""
    p = DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real data not found at {p} (tests read ../shared/data beside the project)")
    return p
