"""Wheelchair kinematics: exact arcs, the joystick in the loop, first-order lag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdplan.core import InvalidArgument
from crowdplan.robots import RobotGeometry, unicycle_arc, wrap_angle
from crowdplan.sim.robot import Wheelchair, WheelchairModel
from crowdplan.tracking.base import Command
from crowdplan.tracking.wheelchair import MU_X, MU_Y_BACKWARD, MU_Y_FORWARD


def test_arc_matches_circle_geometry():
    # Constant (v, w) drives a circle of radius v / w about the centre left of the start.
    v, w, th0 = 0.5, 0.4, 0.3
    x, y, th = unicycle_arc(1.0, 2.0, th0, v, w, 2.5)
    centre = np.array([1.0, 2.0]) + v / w * np.array([-math.sin(th0), math.cos(th0)])
    assert math.hypot(x - centre[0], y - centre[1]) == pytest.approx(v / w, abs=1e-12)
    assert th == pytest.approx(th0 + w * 2.5, abs=1e-12)
    # The chord's bearing is the mean of the two headings.
    assert math.atan2(y - 2.0, x - 1.0) == pytest.approx(th0 + w * 2.5 / 2, abs=1e-12)


def test_substeps_do_not_change_the_arc():
    fine = Wheelchair(WheelchairModel(joystick_in_loop=False, dt=0.001), (0.0, 0.0, 0.0))
    coarse = Wheelchair(WheelchairModel(joystick_in_loop=False, dt=0.2), (0.0, 0.0, 0.0))
    a = fine.drive(0.55, -0.7, 0.2)[-1]
    b = coarse.drive(0.55, -0.7, 0.2)[-1]
    assert np.allclose(a, b, atol=1e-12)


def test_joystick_is_what_the_chair_obeys():
    chair = Wheelchair(WheelchairModel(), (0.0, 0.0, 0.0))
    # The command's own (v, w) disagree with its joystick: the joystick wins.
    cmd = Command(v=9.0, w=9.0, joystick=(10.0, -20.0), status="tracking")
    v, w = chair.velocity_reference(cmd)
    assert v == pytest.approx(-20.0 * MU_Y_BACKWARD) and w == pytest.approx(10.0 * MU_X)
    forward = chair.velocity_reference(Command(0.0, 0.0, (0.0, 50.0), "tracking"))
    assert forward[0] == pytest.approx(50.0 * MU_Y_FORWARD)
    no_joystick = chair.velocity_reference(Command(0.3, 0.1, None, "tracking"))
    assert no_joystick.tolist() == [0.3, 0.1]


def test_joystick_can_be_bypassed():
    chair = Wheelchair(WheelchairModel(joystick_in_loop=False), (0.0, 0.0, 0.0))
    assert chair.velocity_reference(Command(0.3, 0.1, (1.0, 1.0), "tracking")).tolist() == [
        0.3,
        0.1,
    ]


def test_first_order_lag_is_exact():
    lag = 0.3
    chair = Wheelchair(WheelchairModel(joystick_in_loop=False, lag=lag, dt=0.02), (0, 0, 0))
    states = chair.drive(0.5, 0.0, 1.0)
    t = 0.02 * np.arange(1, 51)
    assert np.allclose(states[:, 3], 0.5 * (1 - np.exp(-t / lag)), atol=1e-12)
    # Distance is the integral of the speed.
    assert states[-1, 0] == pytest.approx(0.5 * (1.0 - lag * (1 - math.exp(-1.0 / lag))), abs=1e-12)


def test_no_lag_follows_at_once_and_angles_wrap():
    chair = Wheelchair(WheelchairModel(joystick_in_loop=False), (0.0, 0.0, 3.0))
    states = chair.drive(0.0, 1.0, 1.0)
    assert np.all(states[:, 4] == 1.0)
    assert states[-1, 2] == pytest.approx(wrap_angle(4.0))
    assert -math.pi <= states[-1, 2] < math.pi


@pytest.mark.parametrize("kwargs", [{"lag": -1.0}, {"dt": 0.0}])
def test_bad_model(kwargs):
    with pytest.raises(InvalidArgument):
        WheelchairModel(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"body_radius": 0.0}, "body_radius"),
        ({"p_margin": -0.1}, "p_margin"),
        ({"planning_radius": 0.3}, "at least the body_radius"),  # body 0.4
        ({"footprint": [[0, 0], [1, 0]]}, "footprint"),
    ],
)
def test_bad_geometry(kwargs, field):
    """The chair's shape (moved from WheelchairModel to RobotGeometry) is checked as before."""
    with pytest.raises(InvalidArgument, match=field):
        RobotGeometry(**kwargs)


def test_bad_pose_and_command():
    with pytest.raises(InvalidArgument):
        Wheelchair(WheelchairModel(), (0.0, np.nan, 0.0))
    chair = Wheelchair(WheelchairModel(joystick_in_loop=False), (0.0, 0.0, 0.0))
    with pytest.raises(InvalidArgument):
        chair.apply(Command(np.inf, 0.0, None, "tracking"))
