"""Who closed in on whom: contacts with their cause, time to collision, intrusions.

Inputs as in :mod:`crowdplan.sim.metrics`: the chair's states ``(x, y, th, v, w)`` and
the people's centres (F, N, 2) at the fine steps, NaN rows for people not in the scene.
The chair's velocity at a step is ``v (cos th, sin th)``; a person's is the finite
difference from the previous step (NaN on the step they enter).

* **Closing speeds** at a step: along the unit vector ``u`` from the chair's centre to
  the person's, the chair closes at ``v_chair . u`` and the person at ``-v_person . u``
  (positive: approaching).
* **A contact's cause** (passive safety, Fraichard 2007): a contact that begins while
  the chair moves faster than :data:`MOVING_SPEED` (0.05 m/s) is the chair's; one that
  begins with the chair at rest is the person's (a robot at rest cannot be blamed).
* **Time to collision** (SocNavBench, Francis et al. 2023): the time until the two discs
  touch if both kept their velocities; 0 in contact; the run's minimum over steps and
  people, None if nobody was ever on a collision course.
* **Intrusions** (SEAN): a person's centre entering a zone (Hall's intimate 0.45 m,
  personal 1.2 m) around the chair's footprint, counted per person and entry; each entry
  is the chair's when the chair's closing speed exceeds the person's at that step,
  else the person's.

Examples
--------
>>> import numpy as np
>>> states = np.array([[0.0, 0, 0, 0.5, 0], [0.01, 0, 0, 0.5, 0]])  # moving at 0.5 m/s
>>> people = np.array([[[1.0, 0.0]], [[0.6, 0.0]]])                  # walking at 40 m/s
>>> contact = np.array([[False], [True]])
>>> (event,) = contact_events(np.array([0.0, 0.01]), states, people, contact)
>>> event["at_fault"], round(event["chair_closing"], 3), round(event["person_closing"], 3)
('chair', 0.5, 40.0)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdplan.tracking.people_planes import time_to_contact

__all__ = [
    "MOVING_SPEED",
    "closing_speeds",
    "contact_events",
    "intrusions",
    "min_time_to_collision",
    "path_irregularity",
    "people_velocities",
]

#: Above this speed (m/s) the chair is moving: a contact it makes is its own.
MOVING_SPEED = 0.05


def people_velocities(t: NDArray, people: NDArray) -> NDArray[np.float64]:
    """People's velocities (F, N, 2) by backward differences (row 0: the forward one)."""
    v = np.zeros_like(people)
    if len(t) > 1:
        dt = np.diff(t)[:, None, None]
        v[1:] = np.diff(people, axis=0) / dt
        v[0] = v[1]
    return v


def _chair_velocity(states: NDArray) -> NDArray[np.float64]:
    return states[:, 3:4] * np.column_stack([np.cos(states[:, 2]), np.sin(states[:, 2])])


Closing = tuple[NDArray[np.float64], NDArray[np.float64]]


def closing_speeds(
    t: NDArray, states: NDArray, people: NDArray, velocities: NDArray | None = None
) -> Closing:
    """The chair's and each person's closing speed (F, N) each (module notes), m/s;
    ``velocities``: the people's, if already computed (:func:`people_velocities`)."""
    rel = people - states[:, None, :2]
    dist = np.linalg.norm(rel, axis=2, keepdims=True)
    u = rel / np.where(dist > 0, dist, np.inf)
    vel = people_velocities(t, people) if velocities is None else velocities
    chair = (_chair_velocity(states)[:, None, :] * u).sum(axis=2)
    person = -(vel * u).sum(axis=2)
    return chair, person


def contact_events(
    t: NDArray,
    states: NDArray,
    people: NDArray,
    contact: NDArray[np.bool_],
    closing: Closing | None = None,
) -> list[dict[str, Any]]:
    """Each contact's start (a person's False -> True step of ``contact`` (F, N)), its
    time, the person's roster index, the chair's speed and both closing speeds, and
    ``at_fault``: ``"chair"`` (moving) or ``"person"`` (the chair at rest).
    ``closing``: :func:`closing_speeds`, if already computed."""
    padded = np.vstack([np.zeros((1, contact.shape[1]), bool), contact])
    ks, ids = np.nonzero(padded[1:] & ~padded[:-1])
    if ks.size == 0:
        return []
    chair, person = closing_speeds(t, states, people) if closing is None else closing
    out = []
    for k, i in zip(ks.tolist(), ids.tolist(), strict=True):
        speed = abs(float(states[k, 3]))
        out.append(
            {
                "t": float(t[k]),
                "person": int(i),
                "chair_speed": speed,
                "chair_closing": float(chair[k, i]),
                "person_closing": float(np.nan_to_num(person[k, i])),
                "at_fault": "chair" if speed > MOVING_SPEED else "person",
            }
        )
    return out


def min_time_to_collision(
    t: NDArray,
    states: NDArray,
    people: NDArray,
    radii: NDArray,
    robot_radius: float,
    velocities: NDArray | None = None,
) -> float | None:
    """The run's smallest time to collision under constant velocities (module notes), s
    (:func:`~crowdplan.tracking.people_planes.time_to_contact` at every step)."""
    if people.shape[1] == 0 or len(t) == 0:
        return None
    vel = people_velocities(t, people) if velocities is None else velocities
    s = time_to_contact(
        people - states[:, None, :2],
        vel - _chair_velocity(states)[:, None, :],
        robot_radius + radii[None, :],
    )
    s = s[np.isfinite(s)]
    return float(s.min()) if s.size else None


def intrusions(
    t: NDArray,
    states: NDArray,
    people: NDArray,
    centre_to_footprint: NDArray,
    zone: float,
    closing: Closing | None = None,
) -> dict[str, int]:
    """Entries of people's centres into ``zone`` m of the footprint, by who closed in;
    ``closing``: :func:`closing_speeds`, if already computed."""
    inside = centre_to_footprint < zone
    padded = np.vstack([np.zeros((1, inside.shape[1]), bool), inside])
    ks, ids = np.nonzero(padded[1:] & ~padded[:-1])
    if ks.size == 0:
        return {"by_chair": 0, "by_people": 0}
    chair, person = closing_speeds(t, states, people) if closing is None else closing
    by_chair = chair[ks, ids] > np.nan_to_num(person[ks, ids])
    return {"by_chair": int(by_chair.sum()), "by_people": int((~by_chair).sum())}


def path_irregularity(states: NDArray, goal: NDArray) -> float | None:
    """Mean absolute heading change against the straight line to the goal, rad
    (SocNavBench's path irregularity), over the steps the chair moves."""
    moving = np.abs(states[:, 3]) > MOVING_SPEED
    if not moving.any():
        return None
    s = states[moving]
    to_goal = np.arctan2(goal[1] - s[:, 1], goal[0] - s[:, 0])
    diff = (s[:, 2] - to_goal + math.pi) % (2 * math.pi) - math.pi
    return float(np.abs(diff).mean())
