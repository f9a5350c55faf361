"""Shared fixtures: where the bundled test data and the full shared data set live."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
DATA_DIR = TESTS_DIR / "data"
MOVINGAI_DIR = DATA_DIR / "movingai"
ROSMAPS_DIR = DATA_DIR / "rosmaps"

# The full real data set beside the checkout (slow tests and benchmarks); a
# path can be given with CROWDPLAN_SHARED_DATA.
SHARED_DATA_DIR = Path(
    os.environ.get("CROWDPLAN_SHARED_DATA", TESTS_DIR.parent.parent / "shared" / "data")
)


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA_DIR


@pytest.fixture(scope="session")
def shared_data_dir() -> Path:
    if not SHARED_DATA_DIR.is_dir():
        pytest.skip(f"shared data set not found at {SHARED_DATA_DIR}")
    return SHARED_DATA_DIR
