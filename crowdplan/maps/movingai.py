"""MovingAI grid benchmark files: ``.map`` maps and ``.map.scen`` scenarios.

Format (N. Sturtevant, "Benchmarks for Grid-Based Pathfinding", 2012): a
header ``type octile`` / ``height H`` / ``width W`` / ``map`` followed by H
rows of W characters, row 0 at the *top*. Passable terrain is ``.``, ``G``
and ``S`` (swamp); ``@``, ``O``, ``T`` (trees) and ``W`` (water) are blocked,
as in the benchmark's octile problems. Scenario lines are
``bucket map width height start_x start_y goal_x goal_y optimal_length``
(tab separated, width *before* height), with (x, y) = (column, row from top).

The loaded grid has resolution 1 m and origin (0, 0), and is flipped so that
row 0 is the bottom (crowdplan's convention): MovingAI cell (x, y) becomes
grid cell ``(ix, iy) = (x, H - 1 - y)`` whose centre is
``(x + 0.5, H - 0.5 - y)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdplan.core import MalformedMap, MapNotFound
from crowdplan.maps.grid import FREE, OCCUPIED, OccupancyGrid

__all__ = [
    "MovingAIScenario",
    "load_movingai_map",
    "load_movingai_scenarios",
    "scenarios_by_bucket",
]

PASSABLE = frozenset(".GS")
BLOCKED = frozenset("@OTW")


@dataclass(frozen=True)
class MovingAIScenario:
    """One line of a ``.scen`` file, with the end points in crowdplan's world frame."""

    bucket: int
    map_name: str
    width: int
    height: int
    start_cell_top: tuple[int, int]
    goal_cell_top: tuple[int, int]
    optimal_length: float
    line: int

    @property
    def start_xy(self) -> tuple[float, float]:
        """World coordinates (metres, resolution 1) of the start cell's centre."""
        return _centre(self.start_cell_top, self.height)

    @property
    def goal_xy(self) -> tuple[float, float]:
        """World coordinates (metres, resolution 1) of the goal cell's centre."""
        return _centre(self.goal_cell_top, self.height)


def _centre(cell_top: tuple[int, int], height: int) -> tuple[float, float]:
    x, y = cell_top
    return (x + 0.5, height - 0.5 - y)


def _read_text(path: Path, what: str) -> str:
    try:
        return path.read_text(encoding="ascii")
    except FileNotFoundError:
        raise MapNotFound(f"{what} file not found: {path}") from None
    except IsADirectoryError:
        raise MapNotFound(f"{what} path is a directory, not a file: {path}") from None
    except UnicodeDecodeError as exc:
        raise MalformedMap(f"{path}: not an ASCII {what} file ({exc.reason})") from None


def _header_int(lines: list[str], index: int, key: str, path: Path) -> int:
    if index >= len(lines):
        raise MalformedMap(f"{path}: header ends before the '{key}' line")
    parts = lines[index].split()
    if len(parts) != 2 or parts[0] != key:
        raise MalformedMap(f"{path}: line {index + 1} should be '{key} N', got {lines[index]!r}")
    try:
        value = int(parts[1])
    except ValueError:
        raise MalformedMap(
            f"{path}: line {index + 1}: {key} {parts[1]!r} is not an integer"
        ) from None
    if value <= 0:
        raise MalformedMap(f"{path}: line {index + 1}: {key} must be positive, got {value}")
    return value


def load_movingai_map(path: str | Path) -> OccupancyGrid:
    """Read a MovingAI ``.map`` file into an :class:`OccupancyGrid` (0 free, 100 blocked).

    Raises
    ------
    MapNotFound
        If the file does not exist.
    MalformedMap
        If the header, the row count, a row's width or a terrain character is wrong.

    Examples
    --------
    >>> import tempfile, os
    >>> text = "type octile\\nheight 2\\nwidth 3\\nmap\\n..@\\n.T.\\n"
    >>> with tempfile.NamedTemporaryFile("w", suffix=".map", delete=False) as f:
    ...     _ = f.write(text)
    >>> grid = load_movingai_map(f.name); os.unlink(f.name)
    >>> grid.data  # row 0 is the bottom (the file's last row)
    array([[  0, 100,   0],
           [  0,   0, 100]], dtype=int8)
    """
    path = Path(path)
    lines = _read_text(path, "MovingAI map").splitlines()
    if not lines or lines[0].split() != ["type", "octile"]:
        first = lines[0] if lines else ""
        raise MalformedMap(f"{path}: line 1 should be 'type octile', got {first!r}")
    height = _header_int(lines, 1, "height", path)
    width = _header_int(lines, 2, "width", path)
    if len(lines) < 4 or lines[3].strip() != "map":
        raise MalformedMap(f"{path}: line 4 should be 'map'")
    rows = [r.rstrip("\r") for r in lines[4:]]
    while rows and rows[-1] == "":
        rows.pop()
    if len(rows) != height:
        raise MalformedMap(f"{path}: header says height {height}, file has {len(rows)} map rows")
    chars = np.zeros((height, width), dtype="U1")
    for i, row in enumerate(rows):
        if len(row) != width:
            raise MalformedMap(
                f"{path}: map row {i} (line {i + 5}) has {len(row)} characters, width is {width}"
            )
        chars[i] = list(row)
    blocked = np.isin(chars, list(BLOCKED))
    bad = ~(blocked | np.isin(chars, list(PASSABLE)))
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise MalformedMap(
            f"{path}: unknown terrain {chars[r, c]!r} at row {r} (line {r + 5}), column {c}"
        )
    data = np.where(blocked, OCCUPIED, FREE).astype(np.int8)[::-1]
    return OccupancyGrid(data, resolution=1.0, name=str(path))


def load_movingai_scenarios(path: str | Path) -> list[MovingAIScenario]:
    """Read a MovingAI ``.scen`` file (``version 1``) into a list of scenarios.

    Raises
    ------
    MapNotFound
        If the file does not exist.
    MalformedMap
        If the version line, a field count or a number is wrong.
    """
    path = Path(path)
    lines = _read_text(path, "MovingAI scenario").splitlines()
    if not lines or lines[0].split() != ["version", "1"]:
        first = lines[0] if lines else ""
        raise MalformedMap(f"{path}: line 1 should be 'version 1', got {first!r}")
    out = []
    for number, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue
        fields = raw.rstrip("\r").split("\t")
        if len(fields) != 9:
            fields = raw.split()
        if len(fields) != 9:
            raise MalformedMap(f"{path}: line {number} has {len(fields)} fields, expected 9")
        try:
            ints = [int(v) for v in (fields[0], *fields[2:8])]
            optimal = float(fields[8])
        except ValueError:
            raise MalformedMap(f"{path}: line {number}: a field is not a number: {raw!r}") from None
        bucket, width, height, sx, sy, gx, gy = ints
        out.append(
            MovingAIScenario(
                bucket=bucket,
                map_name=fields[1],
                width=width,
                height=height,
                start_cell_top=(sx, sy),
                goal_cell_top=(gx, gy),
                optimal_length=optimal,
                line=number,
            )
        )
    return out


def scenarios_by_bucket(scenarios: list[MovingAIScenario]) -> dict[int, list[MovingAIScenario]]:
    """Scenarios grouped by bucket (ascending), each group in file order.

    A bucket gathers queries of similar optimal length (bucket ``b`` holds
    lengths in ``[4 b, 4 b + 4)`` in the published benchmark sets).

    Examples
    --------
    >>> sc = [MovingAIScenario(b, "m.map", 4, 4, (0, 0), (1, 1), 1.4, n)
    ...       for n, b in enumerate([1, 0, 1], start=2)]
    >>> {b: [s.line for s in group] for b, group in scenarios_by_bucket(sc).items()}
    {0: [3], 1: [2, 4]}
    """
    out: dict[int, list[MovingAIScenario]] = {}
    for sc in sorted(scenarios, key=lambda s: s.bucket):
        out.setdefault(sc.bucket, []).append(sc)
    return out
