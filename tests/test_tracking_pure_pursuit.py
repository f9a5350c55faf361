"""The pure-pursuit baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from crowdplan.core import InvalidArgument
from crowdplan.tracking import PurePursuit, PurePursuitParams, velocity_to_joystick

DT = 0.1


def run(tracker, start, steps, dt=DT):
    s, log = np.array(start, dtype=float), []
    for k in range(steps):
        cmd = tracker.step(s, k * dt)
        log.append((s.copy(), cmd))
        if abs(cmd.w) < 1e-12:
            s = s + np.array([cmd.v * dt * math.cos(s[2]), cmd.v * dt * math.sin(s[2]), 0.0])
        else:  # exact arc
            th2 = s[2] + cmd.w * dt
            r = cmd.v / cmd.w
            s = np.array([s[0] + r * (math.sin(th2) - math.sin(s[2])),
                          s[1] - r * (math.cos(th2) - math.cos(s[2])), th2])  # fmt: skip
        if tracker.done:
            break
    return s, log


def test_follows_a_curve_and_reaches_goal_and_heading():
    x = np.linspace(0, 6, 31)
    path = np.column_stack((x, np.sin(x / 1.5)))
    pp = PurePursuit()
    pp.set_path(path, yaw=np.r_[np.zeros(30), 1.0])
    final, log = run(pp, (0.0, 0.0, 0.5), 600)
    assert pp.done and log[-1][1].status == "done"
    assert np.hypot(*(final[:2] - path[-1])) <= pp.params.goal_tolerance
    assert abs(math.remainder(final[2] - 1.0, 2 * math.pi)) <= pp.params.yaw_tolerance
    line = LineString(path)
    assert max(line.distance(Point(s[:2])) for s, _ in log) < 0.25


def test_speed_acceleration_and_yaw_rate_limits():
    pp = PurePursuit()
    pp.set_path([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0]])
    _, log = run(pp, (0.0, 0.0, 0.0), 400)
    v = np.array([c.v for _, c in log])
    w = np.array([c.w for _, c in log])
    prm = pp.params
    assert v.max() <= prm.v_max + 1e-12 and v.max() > 0.9 * prm.v_max
    dv = np.abs(np.diff(np.r_[0.0, v]))
    assert dv[0] <= prm.a_max * prm.dt_nominal + 1e-12  # no dt yet on the first step
    assert dv[1:].max() <= prm.a_max * DT + 1e-12  # including the final stop
    assert np.abs(w).max() <= prm.w_max + 1e-12
    for _, c in log:
        assert c.joystick == pytest.approx(velocity_to_joystick(c.v, c.w))


def test_turns_in_place_when_the_path_is_behind():
    pp = PurePursuit()
    pp.set_path([[0.0, 0.0], [-2.0, 0.0]])
    cmd = pp.step((0.0, 0.0, 0.0), 0.0)
    assert cmd.v == 0.0 and abs(cmd.w) == pp.params.w_max


def test_single_point_path_and_no_yaw_means_done_on_arrival():
    pp = PurePursuit()
    pp.set_path([[1.5, 0.5]])
    final, log = run(pp, (0.0, 0.0, 0.0), 300)
    assert pp.done
    assert np.hypot(*(final[:2] - [1.5, 0.5])) <= pp.params.goal_tolerance
    assert "final_heading" not in {c.status for _, c in log}


def test_obstacles_are_accepted_and_ignored():
    pp = PurePursuit()
    pp.set_path([[0.0, 0.0], [2.0, 0.0]])
    a = pp.step((0.0, 0.0, 0.0), 0.0, [np.array([[1.0, 0.0]])])
    pp.reset()
    pp.set_path([[0.0, 0.0], [2.0, 0.0]])
    b = pp.step((0.0, 0.0, 0.0), 0.0)
    assert (a.v, a.w) == (b.v, b.w)


def test_progress_never_jumps_back_on_a_self_crossing_path():
    # A loop: the start is revisited at the end; the tracker must not stop early.
    th = np.linspace(0, 2 * math.pi, 40)
    path = np.column_stack((np.sin(th), 1 - np.cos(th)))
    pp = PurePursuit(PurePursuitParams(lookahead=0.4))
    pp.set_path(np.vstack((path, [[0.5, 0.0]])))
    _, log = run(pp, (0.0, 0.0, 0.0), 600)
    assert pp.done
    assert max(s[1] for s, _ in log) > 1.7  # went round the loop


def test_params_validation():
    with pytest.raises(InvalidArgument):
        PurePursuitParams(lookahead=0.0)
    with pytest.raises(InvalidArgument):
        PurePursuitParams(v_max=math.nan)
