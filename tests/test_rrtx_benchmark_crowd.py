"""The replanning benchmark's walkers (``benchmarks/rrtx_replanning.py``, a script loaded
from its path): with ``--crowd stay`` every person stays in the hall for the whole run,
and the velocity it reports is the derivative of its position (what RRTX predicts from)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture(scope="module")
def bench():
    path = Path(__file__).parents[1] / "benchmarks" / "rrtx_replanning.py"
    spec = importlib.util.spec_from_file_location("rrtx_replanning_script", path)
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


@pytest.mark.parametrize("turn", [0.0, 0.3])
def test_walkers_stay_in_the_hall_and_report_their_velocity(bench, monkeypatch, turn):
    monkeypatch.setattr(bench, "STAY", True)
    lo = bench.PERSON_RADIUS
    hi = np.array(bench.HALL_SIZE) - bench.PERSON_RADIUS
    h = 1e-6
    for t in np.linspace(0.0, 60.0, 301):
        now, later = bench.crowd(20, 3, t, turn), bench.crowd(20, 3, t + h, turn)
        assert np.all(now.positions >= lo - 1e-12) and np.all(now.positions <= hi + 1e-12)
        moved = (later.positions - now.positions) / h
        # Away from a bounce (where the finite difference straddles the mirror).
        steady = np.all(np.sign(later.velocities) == np.sign(now.velocities), axis=1)
        np.testing.assert_allclose(moved[steady], now.velocities[steady], atol=1e-4)
    assert steady.sum() >= 15


def test_walkers_bounce_off_the_sides_and_leave_without_it(bench, monkeypatch):
    monkeypatch.setattr(bench, "STAY", False)
    gone = bench.crowd(20, 0, 12.0).positions
    inside = np.all((gone > 0) & (gone < np.array(bench.HALL_SIZE)), axis=1)
    assert inside.sum() <= 2  # the v2-v7 figures' walkers: most have left after 12 s
    monkeypatch.setattr(bench, "STAY", True)
    start = bench.crowd(20, 0, 0.0)
    np.testing.assert_array_equal(start.positions, bench.crowd(20, 0, 0.0).positions)
    # A walker heading for the right side comes back with its x velocity reversed.
    right = int(np.argmax(start.velocities[:, 0]))
    x0, vx = start.positions[right, 0], start.velocities[right, 0]
    wall = bench.HALL_SIZE[0] - bench.PERSON_RADIUS
    after = bench.crowd(20, 0, (wall - x0) / vx + 1.0)
    assert after.velocities[right, 0] == pytest.approx(-vx)
    assert after.positions[right, 0] == pytest.approx(wall - vx * 1.0)
