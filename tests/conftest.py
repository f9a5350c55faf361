"""Shared fixtures: where the bundled test data and the full shared data set live."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest
from hypothesis import settings

# CI runs the property tests with a fixed seed: a landing must not depend on the
# draw (a random draw once found a 1.6e-14 summation-order difference in CI's
# place). Local runs keep drawing new examples, which is where they find bugs;
# found cases are pinned with @example.
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI") == "true":
    settings.load_profile("ci")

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


# ------------------------------------------------------- experiment files (bench tests)
def octile_room(width: int, height: int, wall_rows: int) -> str:
    """A MovingAI octile map: a room, a wall in column ``width // 2``, rows < ``wall_rows``."""
    rows = (
        "".join("@" if (x == width // 2 and y < wall_rows) else "." for x in range(width))
        for y in range(height)
    )
    return f"type octile\nheight {height}\nwidth {width}\nmap\n" + "\n".join(rows)


def write_experiment(
    directory: Path, text: str, name: str = "c.toml", files: dict[str, str] | None = None
) -> Path:
    """Write the dedented experiment ``text`` as ``directory / name``, beside ``files``.

    ``files`` maps names (e.g. ``"room.map"``) to the text of the files the
    experiment refers to. Module-scoped fixtures call this with a
    ``tmp_path_factory`` directory; tests use the :func:`experiment_file` fixture.
    """
    for file_name, content in (files or {}).items():
        (directory / file_name).write_text(content)
    path = directory / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture
def experiment_file(tmp_path: Path):
    """``experiment_file(text, name="c.toml", files=None)``: :func:`write_experiment`, tmp_path."""

    def write(text: str, name: str = "c.toml", files: dict[str, str] | None = None) -> Path:
        return write_experiment(tmp_path, text, name, files)

    return write
