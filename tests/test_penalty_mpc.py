"""The arm report's penalty MPC on the wheelchair: its cost, its constraints, its failures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.sim import SimConfig, simulate
from crowdplan.tracking import Tracker, joystick_to_velocity
from crowdplan.tracking.penalty_mpc import (
    PenaltyMPC,
    PenaltyParams,
    obstacle_segments,
    penalty_cost,
)


def _advance(state, v, w, dt):
    """Exact unicycle arc for a held (v, w): the chair the tracker talks to."""
    x, y, th = state[:3]
    if abs(w) < 1e-12:
        x, y = x + v * dt * math.cos(th), y + v * dt * math.sin(th)
    else:
        x += v / w * (math.sin(th + w * dt) - math.sin(th))
        y -= v / w * (math.cos(th + w * dt) - math.cos(th))
    return np.array([x, y, th + w * dt, v, w])


def test_penalty_is_the_reports_formula():
    # eq. (20): S max(r + r0 - ||P - P0||, 0)^2, here r0 = 0 for a point obstacle.
    S, r = 500.0, 0.4
    assert penalty_cost([[0.0, 0.0]], [[0.3, 0.0, 0.3, 0.0]], r, S) == pytest.approx(S * 0.1**2)
    assert penalty_cost([[0.0, 0.0]], [[0.5, 0.0, 0.5, 0.0]], r, S) == 0.0
    # A segment: the distance is to its nearest point (the end here), not its line.
    d = math.hypot(0.2, 0.1)
    assert penalty_cost([[0.0, 0.0]], [[0.2, 0.1, 0.2, 3.0]], r, S) == pytest.approx(
        S * (r - d) ** 2
    )
    # Summed over points and segments.
    two = penalty_cost([[0, 0], [0, 0]], [[0.3, 0, 0.3, 0], [-0.3, 0, -0.3, 0]], r, S)
    assert two == pytest.approx(4 * S * 0.1**2)


def test_obstacle_segments():
    seg = obstacle_segments([np.array([[1.0, 2.0]]), np.array([[0, 0], [2, 0]]),
                             np.array([[0, 0], [1, 0], [0, 1]])])  # fmt: skip
    assert seg.tolist() == [
        [1, 2, 1, 2], [0, 0, 2, 0], [0, 0, 1, 0], [1, 0, 0, 1], [0, 1, 0, 0]
    ]  # fmt: skip
    assert obstacle_segments([]).shape == (0, 4)


def test_is_a_tracker_and_joystick_inverts():
    tracker = PenaltyMPC()
    assert isinstance(tracker, Tracker)
    assert tracker.step((0.0, 0.0, 0.0), 0.0).status == "idle"
    tracker.set_path([[0.0, 0.0], [2.0, 0.0]])
    cmd = tracker.step((0.0, 0.0, 0.0, 0.0, 0.0), 0.0)
    assert cmd.status == "tracking" and cmd.solve_time_s > 0
    assert joystick_to_velocity(*cmd.joystick) == pytest.approx((cmd.v, cmd.w))


def test_free_space_respects_speed_and_rate_limits_and_arrives():
    prm = PenaltyParams()
    tracker = PenaltyMPC(prm)
    tracker.set_path([[0.0, 0.0], [1.5, 0.0], [3.0, 1.0]], yaw=[0.0, 0.0, math.pi / 2])
    s = np.zeros(5)
    statuses = []
    for k in range(150):
        cmd = tracker.step(s, 0.2 * k)
        statuses.append(cmd.status)
        u = cmd.info["u_p"]
        assert np.hypot(*u) <= prm.v_max + 1e-6
        # The constraint is on P's velocity as the chair has it now (the held (v, w)
        # turned P's velocity since the last command).
        u_now = point_p_velocity(s, prm.epsilon)
        assert np.max(np.abs(u - u_now)) <= prm.du_max + 1e-6
        if tracker.done:
            break
        s = _advance(s, cmd.v, cmd.w, 0.2)
    assert tracker.done, statuses[-5:]
    assert "final_heading" in statuses
    assert np.hypot(*(s[:2] - [3.0, 1.0])) < 0.15
    assert abs(s[2] - math.pi / 2) < 0.06


def point_p_velocity(s, eps):
    v, w, th = s[3], s[4], s[2]
    return np.array(
        [v * math.cos(th) - eps * w * math.sin(th), v * math.sin(th) + eps * w * math.cos(th)]
    )


def _first_plan(S, obstacles):
    tracker = PenaltyMPC(PenaltyParams(S=S, body_radius=None))
    tracker.set_path([[0.0, 0.0], [6.0, 0.0]])
    # Already at cruise speed, so the horizon reaches the obstacle.
    s = (0.0, 0.0, 0.0, 0.5, 0.0)
    return tracker.step(s, 0.0, obstacles)


def test_obstacle_only_in_the_cost():
    wall = [np.array([[1.6, -0.2], [1.6, 2.0]])]  # beside and across the straight line
    free = _first_plan(1e3, []).info["prediction"]
    ignored = _first_plan(0.0, wall).info["prediction"]
    avoided = _first_plan(1e4, wall).info["prediction"]
    # S = 0: the obstacle is not there at all (no constraint behind the penalty).
    assert np.allclose(ignored, free, atol=1e-5)
    # A large S bends the plan away from it: P keeps more distance than without.
    seg = obstacle_segments(wall)

    def clearance(pred):
        return min(np.hypot(*(np.clip(p[1], -0.2, 2.0) - p[1], 1.6 - p[0])) for p in pred)

    assert clearance(avoided) > clearance(free) + 0.05
    assert penalty_cost(free[1:], seg, 0.4, 1.0) > 0


def test_a_small_penalty_lets_the_plan_into_the_clearance():
    # The report's caveat: the distance is "not strictly forbidden"; S = 1 accepts it.
    wall = [np.array([[1.5, -3.0], [1.5, 3.0]])]  # right across the path
    pred = _first_plan(1.0, wall).info["prediction"]
    assert np.min(np.abs(pred[:, 0] - 1.5)) < 0.4 - 0.1


def test_a_sampled_plan_can_step_over_a_thin_wall():
    # A documented weakness of the penalty: it is evaluated at the samples only, and a
    # scan segment has no thickness. From a cold start even S = 1e5 returns a plan whose
    # consecutive samples straddle the wall, equally close on both sides (a local minimum).
    wall = [np.array([[1.5, -3.0], [1.5, 3.0]])]
    pred = _first_plan(1e5, wall).info["prediction"]
    side = np.sign(pred[:, 0] - 1.5)
    assert side[0] < 0 and side[-1] > 0
    assert np.all(np.abs(pred[:, 1]) < 0.05)  # straight through, not round


def test_solver_failure_brakes_within_the_comfort_limit():
    prm = PenaltyParams(max_iter=1)
    tracker = PenaltyMPC(prm)
    tracker.set_path([[0.0, 0.0], [5.0, 0.0]])
    s = (0.0, 0.0, 0.0, 0.5, 0.0)
    cmd = tracker.step(s, 0.0)
    assert cmd.status == "braking_solver_failed" and cmd.is_braking
    assert cmd.info["ipopt_status"] == "Maximum_Iterations_Exceeded"
    u_now = point_p_velocity(np.array(s), prm.epsilon)
    assert np.max(np.abs(cmd.info["u_p"] - u_now)) == pytest.approx(prm.du_max)
    assert 0 < cmd.v < 0.5


def test_bad_input():
    with pytest.raises(InvalidArgument, match="S must be >= 0"):
        PenaltyParams(S=-1.0)
    with pytest.raises(InvalidArgument, match="body_radius"):
        PenaltyParams(body_radius=0.0)
    tracker = PenaltyMPC()
    with pytest.raises(InvalidArgument, match="untimed"):
        tracker.set_path([[0.0, 0.0], [1.0, 0.0]], times=[0.0, 1.0])
    tracker.set_path([[0.0, 0.0], [1.0, 0.0]])
    with pytest.raises(InvalidArgument):
        tracker.step((math.nan, 0.0, 0.0), 0.0)


def test_closed_loop_past_a_box_in_a_room():
    data = np.zeros((60, 120), np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    room = OccupancyGrid(data, 0.1, name="room")
    cfg = SimConfig(
        map=room,
        scenario=None,
        start=(1.5, 3.0, 0.0),
        goal=(10.0, 3.0),
        tracker=PenaltyMPC,
        boxes=((5.0, 3.3, 5.6, 3.9),),  # beside the straight line: the body must swerve
        record_scans=False,
    )
    r = simulate(cfg, progress=False)
    m = r.metrics
    assert r.outcome == "success", m["status_counts"]
    assert not m["wall_collision"] and m["speed_violations"] == 0
    assert m["acceleration_violations"] == 0
    # It did pass the box: the centre went below its lower edge minus the radius.
    near = np.abs(r.states[:, 0] - 5.3) < 0.3
    assert np.max(r.states[near, 1]) < 3.3 - 0.4
