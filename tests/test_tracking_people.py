"""The wheelchair MPC among moving people (``WheelchairParams.people_planes``)."""

from __future__ import annotations

import numpy as np
import pytest

from crowdplan.core import InvalidArgument
from crowdplan.robots.unicycle import unicycle_arc
from crowdplan.sim.contacts import contact_events
from crowdplan.tracking import WheelchairMPC, WheelchairParams
from crowdplan.tracking.people_planes import people_stage_planes

TAU = 0.2
PERSON = 0.3  # m, the person's radius; the navigator grows it by people_margin 0.2


def _head_on(people_planes: bool, speed: float = 1.0, steps: int = 40):
    """The chair starts at rest at the origin, heading +x to a goal 6 m ahead; a person
    who does not see it walks along the same line at it from 4 m at ``speed``. Simple
    closed loop: the chair drives each command for TAU on the exact unicycle arc."""
    mpc = WheelchairMPC(WheelchairParams(people_planes=people_planes))
    mpc.set_path([[0.0, 0.0], [6.0, 0.0]])
    x = y = th = v = w = 0.0
    t_fine, states, people = [], [], []
    statuses = []
    for k in range(steps):
        t = k * TAU
        px = 4.0 - speed * t
        mpc.set_people([[px, 0.0, PERSON + 0.2]], speeds=[speed], velocities=[[-speed, 0.0]])
        cmd = mpc.step((x, y, th, v, w), t)
        statuses.append(cmd.status)
        v, w = cmd.v, cmd.w
        for j in range(10):  # 0.02 s integration steps
            x, y, th = unicycle_arc(x, y, th, v, w, TAU / 10)
            tj = t + (j + 1) * TAU / 10
            t_fine.append(tj)
            states.append([x, y, th, v, w])
            people.append([[4.0 - speed * tj, 0.0]])
    t_fine, states, people = np.array(t_fine), np.array(states), np.array(people)
    contact = np.linalg.norm(people - states[:, None, :2], axis=2) < 0.4 + PERSON
    return contact_events(t_fine, states, people, contact), states, statuses


def test_a_person_walking_at_the_chair_is_met_at_rest_or_backing_away():
    events, states, statuses = _head_on(people_planes=True)
    # The chair never drives into the person: any contact is theirs (the chair at rest).
    assert all(e["at_fault"] == "person" for e in events), events
    # It stops short, then backs away at the emergency limits while the person comes on.
    assert states[:, 3].min() < -0.1
    assert "emergency" in statuses or "braking_emergency" in statuses
    assert states[:, 0].max() < 4.0 - 0.7  # it never reaches the person's start
    # The source's tracker (people as the lasers see them, here not at all) drives on into
    # them: the contact is the chair's. The same test fails without the people's planes.
    old, _, _ = _head_on(people_planes=False)
    assert old and old[0]["at_fault"] == "chair"


def test_the_emergency_braking_beyond_comfort_is_used_only_with_people_close():
    _, states, statuses = _head_on(people_planes=True)
    dv = np.diff(states[::10, 3])  # the speed change per control step
    comfort = 0.2 * TAU * np.sqrt(2) * 1.1  # per axis of P's velocity, some of it turning
    hard = np.flatnonzero(np.abs(dv) > comfort + 1e-6)
    assert hard.size > 0  # it braked harder than the comfort limit ...
    assert np.abs(dv).max() <= 1.0 * TAU * np.sqrt(2) + 1e-6  # ... within the emergency one
    emergency = {i for i, s in enumerate(statuses) if s in ("emergency", "braking_emergency")}
    assert {int(i) + 1 for i in hard} <= emergency  # and only in those steps


def test_people_stage_planes_keep_the_predicted_discs_off_the_body():
    # A person 2 m left of the axle's plan, walking right at 0.5 m/s: every stage's plane
    # passes at the grown radius from the predicted centre, facing the planned axle.
    plan = np.column_stack((np.linspace(0.1, 1.5, 15), np.zeros(15)))
    people = np.array([[0.0, 2.0, 0.5, 0.0, 0.3]])
    H, h = people_stage_planes(
        np.zeros(2), plan, people, tau=TAU, body_radius=0.4, clearance=0.05,
        growth=0.1, max_people=4,
    )  # fmt: skip
    k = np.arange(1, 16)
    centres = np.column_stack((0.5 * k * TAU, np.full(15, 2.0)))
    radius = 0.3 + 0.4 + 0.05 + 0.1 * 0.5 * k * TAU  # growth times the speed, 0.5 m/s
    normal = -H[:, 0, 2:]
    np.testing.assert_allclose(np.linalg.norm(normal, axis=1), 1.0)
    # The plane's boundary is tangent to the grown disc: n.(axle) = n.c + radius.
    boundary = -h[:, 0]  # n . (axle_rel) >= -h, with the axle now at the origin
    np.testing.assert_allclose(boundary, (normal * centres).sum(axis=1) + radius, atol=1e-12)
    # The planned axle positions satisfy their stage's plane (they are outside the discs).
    assert np.all((normal * plan).sum(axis=1) >= boundary - 1e-12)
    # Far people get no plane; only the nearest max_people do.
    far = np.array([[50.0, 0.0, 0.0, 0.0, 0.3]])
    H, _ = people_stage_planes(np.zeros(2), plan, far, tau=TAU, body_radius=0.4,
                               clearance=0.05, growth=0.1, max_people=4, reach=6.0)  # fmt: skip
    assert H.shape == (15, 0, 4)


def test_people_planes_need_velocities_and_a_body():
    mpc = WheelchairMPC(WheelchairParams(people_planes=True))
    with pytest.raises(InvalidArgument, match="velocities"):
        mpc.set_people([[1.0, 0.0, 0.5]], speeds=[1.0])
    with pytest.raises(InvalidArgument, match="body_radius"):
        WheelchairParams(people_planes=True, body_radius=None)
