"""A* against the optimal lengths published with the MovingAI benchmark scenarios.

MovingAI's octile maps use exactly A*'s model (8-connected, diagonal cost
sqrt(2), no corner cutting), so every scenario line's optimal length must be
reproduced. The default run checks a deterministic sample of each ``.scen``
file (evenly spaced lines, so every bucket, including the longest paths, is
represented); the ``slow`` test checks every line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdplan.maps.movingai import load_movingai_map, load_movingai_scenarios
from crowdplan.planners.astar import AStar
from crowdplan.planners.base import Problem

MOVINGAI_DIR = Path(__file__).parent / "data" / "movingai"
MAPS = sorted(MOVINGAI_DIR.glob("*.map"))
TOLERANCE = 1e-5
SAMPLE = 50  # lines per map in the default run

_SUMMARY: dict[str, dict[str, float]] = {}


@pytest.fixture(scope="module", autouse=True)
def report_summary(request):
    """Write the number of lines checked and the largest error at the end of the module."""
    yield
    plugins = request.config.pluginmanager
    reporter = plugins.get_plugin("terminalreporter")
    capture = plugins.get_plugin("capturemanager")
    for mode, stats in sorted(_SUMMARY.items()):
        line = (
            f"MovingAI oracle ({mode}): {int(stats['lines'])} scenario lines on "
            f"{int(stats['maps'])} maps, largest |A* length - optimal| = {stats['max_error']:.3g}"
        )
        if reporter is None or capture is None:  # pragma: no cover - plugins disabled
            print(line)
            continue
        with capture.global_and_fixture_disabled():  # past pytest's output capture
            reporter.write_line("")
            reporter.write_line(line)


def _check(map_path: Path, mode: str, sample: int | None) -> None:
    grid = load_movingai_map(map_path)
    scenarios = load_movingai_scenarios(map_path.with_name(map_path.name + ".scen"))
    assert scenarios, f"{map_path.name}: empty scenario file"
    n_lines = len(scenarios)
    if sample is not None and len(scenarios) > sample:
        picks = np.unique(np.linspace(0, len(scenarios) - 1, sample).round().astype(int))
        scenarios = [scenarios[i] for i in picks]
    planner = AStar()
    errors = []
    for sc in scenarios:
        assert sc.map_name == map_path.name
        result = planner.plan(Problem(grid, start=sc.start_xy, goal=sc.goal_xy))
        # start and goal are cell centres, so the returned polyline is the cell path
        assert result.length == pytest.approx(result.cost.length, abs=1e-9)
        error = abs(result.cost.length - sc.optimal_length)
        errors.append(error)
        assert error <= TOLERANCE, (
            f"{map_path.name} line {sc.line} (bucket {sc.bucket}): A* {result.cost.length!r}, "
            f"optimal {sc.optimal_length!r}"
        )
    assert len(errors) == (n_lines if sample is None else min(sample, n_lines))
    stats = _SUMMARY.setdefault(mode, {"lines": 0, "maps": 0, "max_error": 0.0})
    stats["lines"] += len(errors)
    stats["maps"] += 1
    stats["max_error"] = max(stats["max_error"], max(errors))


def test_data_present():
    assert len(MAPS) >= 10, f"MovingAI maps missing from {MOVINGAI_DIR}"


@pytest.mark.parametrize("map_path", MAPS, ids=[p.stem for p in MAPS])
def test_sampled_scenarios_match_optimal_length(map_path):
    _check(map_path, f"sample of {SAMPLE} lines per map", SAMPLE)


@pytest.mark.slow
@pytest.mark.parametrize("map_path", MAPS, ids=[p.stem for p in MAPS])
def test_all_scenarios_match_optimal_length(map_path):
    _check(map_path, "every line", None)
