"""The metrics of who closed in on whom, each on a hand-computed case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdplan.maps.grid import OccupancyGrid
from crowdplan.sim.contacts import (
    contact_events,
    intrusions,
    min_time_to_collision,
    path_irregularity,
)
from crowdplan.sim.metrics import compute_metrics

DT = 0.02


def _line(n: int, x0: float, vx: float, v_state: float | None = None) -> np.ndarray:
    """Chair states (n, 5) along +x from ``x0`` at ``vx`` m/s (state speed ``v_state``)."""
    t = np.arange(n) * DT
    s = np.zeros((n, 5))
    s[:, 0] = x0 + vx * t
    s[:, 3] = vx if v_state is None else v_state
    return s


def _metrics(states, people, radii=(0.3,), goal=(10.0, 0.0), outcome="collision", **kw):
    n = len(states)
    grid = OccupancyGrid(np.zeros((200, 400), np.int8), 0.1, (-20.0, -10.0, 0.0))
    return compute_metrics(
        grid=grid,
        t=np.arange(n) * DT,
        states=states,
        people=people,
        people_radii=np.asarray(radii),
        robot_radius=0.4,
        start=states[0, :2],
        goal=goal,
        outcome=outcome,
        goal_time=None,
        control_t=np.zeros(1),
        control_states=states[:1],
        executed=np.zeros((1, 2)),
        statuses=["tracking"],
        solve_times=np.full(1, np.nan),
        half_planes=[None],
        replans=0,
        planned_length=None,
        **kw,
    )


def test_a_moving_chair_is_at_fault_and_a_chair_at_rest_is_not():
    n = 60
    # The chair drives at 0.5 m/s into a person standing 1.5 m ahead (contact at 0.7 m).
    m = _metrics(_line(200, 0.0, 0.5), np.full((200, 1, 2), [1.5, 0.0]))
    assert m["people_collisions"] == 1
    assert m["chair_caused_collisions"] == 1 and m["passive_collisions"] == 0
    (event,) = m["collisions"]
    assert event["at_fault"] == "chair" and event["chair_closing"] == pytest.approx(0.5)
    assert event["person_closing"] == pytest.approx(0.0)
    assert event["t"] == pytest.approx(0.8 / 0.5, abs=DT)  # 1.5 - 0.7 m at 0.5 m/s
    # A person walks at 1 m/s into the chair standing at the origin: the person's.
    t = np.arange(n) * DT
    walker = np.zeros((n, 1, 2))
    walker[:, 0, 0] = 1.5 - 1.0 * t
    m = _metrics(np.zeros((n, 5)), walker)
    (event,) = m["collisions"]
    assert event["at_fault"] == "person" and m["passive_collisions"] == 1
    assert m["chair_caused_collisions"] == 0
    assert event["person_closing"] == pytest.approx(1.0) and event["chair_speed"] == 0.0
    # Creeping at 0.04 m/s (under 0.05 m/s) counts as at rest; 0.06 m/s as moving.
    for speed, fault in ((0.04, "person"), (0.06, "chair")):
        (event,) = contact_events(t, _line(n, 0.0, 0.0, speed), walker, _touch(walker, 0.7))
        assert event["at_fault"] == fault


def _touch(people: np.ndarray, reach: float) -> np.ndarray:
    return np.linalg.norm(people, axis=2) < reach


def test_min_time_to_collision_on_a_head_on_approach():
    n = 10
    t = np.arange(n) * DT
    walker = np.zeros((n, 1, 2))
    walker[:, 0, 0] = 3.0 - 1.0 * t  # 1 m/s at a chair at rest: contact when 0.7 m apart
    ttc = min_time_to_collision(t, np.zeros((n, 5)), walker, np.array([0.3]), 0.4)
    assert ttc == pytest.approx(3.0 - 0.7 - 1.0 * t[-1])  # the last step is the closest
    # Both closing: the chair at 0.5 m/s adds to the person's 1 m/s.
    chair = _line(n, 0.0, 0.5)
    ttc = min_time_to_collision(t, chair, walker, np.array([0.3]), 0.4)
    gap = walker[-1, 0, 0] - chair[-1, 0] - 0.7
    assert ttc == pytest.approx(gap / 1.5)
    # Walking away, or passing 1 m to the side: never on a collision course.
    away = walker.copy()
    away[:, 0, 0] = 3.0 + t
    assert min_time_to_collision(t, np.zeros((n, 5)), away, np.array([0.3]), 0.4) is None
    side = walker.copy()
    side[:, 0, 1] = 1.0
    assert min_time_to_collision(t, np.zeros((n, 5)), side, np.array([0.3]), 0.4) is None


def test_intrusions_count_entries_by_who_closed_in():
    n = 100
    t = np.arange(n) * DT
    # The chair (at rest) is approached by a walker from 2 m to 0.2 m: the person enters
    # the personal zone (1.2 m) and the intimate one (0.45 m), each once.
    walker = np.zeros((n, 1, 2))
    walker[:, 0, 0] = np.linspace(2.0 + 0.4, 0.2 + 0.4, n)
    centre_to_fp = np.linalg.norm(walker, axis=2) - 0.4
    rest = np.zeros((n, 5))
    assert intrusions(t, rest, walker, centre_to_fp, 0.45) == {"by_chair": 0, "by_people": 1}
    assert intrusions(t, rest, walker, centre_to_fp, 1.2) == {"by_chair": 0, "by_people": 1}
    # The chair drives at a person who stands: the chair's entries.
    chair = _line(n, 0.0, 0.5)
    standing = np.full((n, 1, 2), [2.0, 0.0])
    d = np.linalg.norm(standing - chair[:, None, :2], axis=2) - 0.4
    assert intrusions(t, chair, standing, d, 1.2) == {"by_chair": 1, "by_people": 0}


def test_discomfort_stalled_irregularity_and_spl_on_hand_made_runs():
    n = 50
    # The chair waits 20 steps, then drives along +x towards the goal; a person stands
    # 0.15 m off its disc for the first 10 steps, then is gone (a replay's NaN rows).
    states = _line(n, 0.0, 0.5)
    states[:20, 0], states[:20, 3] = 0.0, 0.0
    states[20:, 0] = 0.5 * np.arange(1, n - 19) * DT
    people = np.full((n, 1, 2), np.nan)
    people[:10, 0] = [0.4 + 0.3 + 0.15, 0.0]
    m = _metrics(states, people, outcome="success")
    assert m["discomfort_time"] == pytest.approx(10 * DT)
    assert m["time_stalled"] == pytest.approx(20 * DT)
    assert m["min_distance_to_people"] == pytest.approx(0.15)
    assert m["path_irregularity"] == pytest.approx(0.0)
    # SPL: success times the shortest length over the longer of it and the path driven.
    driven = m["path_length"]
    m = _metrics(states, people, outcome="success", shortest_length=driven / 2)
    assert m["spl"] == pytest.approx(0.5)
    m = _metrics(states, people, outcome="timeout", shortest_length=driven / 2)
    assert m["spl"] == 0.0
    # Heading north while the goal lies east: a quarter turn off, on every moving step.
    north = states.copy()
    north[:, 2] = math.pi / 2
    assert path_irregularity(north, np.array([10.0, 0.0])) == pytest.approx(math.pi / 2, rel=1e-3)
