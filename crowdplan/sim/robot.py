"""Wheelchair kinematics for the closed loop: unicycle, joystick in the loop, actuator lag.

What is modelled
----------------
* **Kinematic unicycle** (differential drive): ``x' = v cos(th)``,
  ``y' = v sin(th)``, ``th' = w``. Over each integration step the velocities
  are held and the pose moves along the **exact arc**
  (:func:`crowdplan.robots.unicycle.unicycle_arc`), so the integration adds
  no error of its own.
* **The joystick in the loop.** A command's joystick deflection ``(x_J, y_J)``
  is what the chair obeys: it is mapped back to ``(v, w)`` by the static
  joystick model :func:`crowdplan.robots.wheelchair.joystick_to_velocity`, so any
  saturation or asymmetry of that map acts on the robot exactly as on the real
  chair. A command without a joystick is applied as its ``(v, w)``.
* Optional **first-order actuator lag** with time constant ``lag``:
  ``v' = (v_ref - v) / lag`` (same for ``w``), solved exactly; the pose step
  uses the exact mean velocity over the step. ``lag = 0`` makes the chair
  follow the reference at once.

What is not modelled
--------------------
Dynamics (mass, torques, motor saturation), wheel slip, caster effects,
encoder noise or odometry drift (the simulator hands the true pose to the
navigator), and delays other than the lag.

Examples
--------
>>> chair = Wheelchair(WheelchairModel(joystick_in_loop=False), (0.0, 0.0, 0.0))
>>> states = chair.drive(v=0.5, w=0.0, duration=0.2)
>>> states.shape, round(float(states[-1, 0]), 12)
((10, 5), 0.1)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import nonnegative, positive, validate
from crowdplan.robots.unicycle import unicycle_arc, wrap_angle
from crowdplan.robots.wheelchair import joystick_to_velocity

__all__ = ["Wheelchair", "WheelchairModel"]


@dataclass(frozen=True)
class WheelchairModel:
    """How the simulated chair moves (its shape is the run's
    :class:`~crowdplan.robots.RobotGeometry`, ``SimConfig.geometry``).

    Parameters
    ----------
    joystick_in_loop : bool
        Apply the command's joystick through the joystick model (default) or
        its ``(v, w)`` directly.
    lag : float
        First-order time constant of the drives, s; 0 for none.
    dt : float
        Integration step, s.
    """

    joystick_in_loop: bool = True
    lag: float = nonnegative(0.0, unit="s")
    dt: float = positive(0.02, unit="s")

    def __post_init__(self) -> None:
        validate(self)


class Wheelchair:
    """The simulated chair: its state ``(x, y, th, v, w)`` and how commands move it.

    Parameters
    ----------
    model : WheelchairModel
        Joystick, lag and integration step.
    pose : array_like
        Initial ``(x, y, th)``; the chair starts at rest.
    """

    def __init__(self, model: WheelchairModel, pose: ArrayLike) -> None:
        p = np.asarray(pose, dtype=np.float64).reshape(-1)
        if p.shape[0] != 3 or not np.all(np.isfinite(p)):
            raise InvalidArgument(f"initial pose must be (x, y, yaw), got {pose!r}")
        self.model = model
        self.state = np.array([p[0], p[1], wrap_angle(p[2]), 0.0, 0.0])
        self.reference = np.zeros(2)

    def velocity_reference(self, command: Any) -> NDArray[np.float64]:
        """``(v, w)`` the drives are asked for by a command (through the joystick if set)."""
        joystick = getattr(command, "joystick", None)
        if self.model.joystick_in_loop and joystick is not None:
            v, w = joystick_to_velocity(float(joystick[0]), float(joystick[1]))
        else:
            v, w = command.v, command.w
        ref = np.array([float(v), float(w)])
        if not np.all(np.isfinite(ref)):
            raise InvalidArgument(f"command velocities must be finite, got {ref.tolist()}")
        return ref

    def apply(self, command: Any) -> None:
        """Set the drives' reference from a tracker command (held until the next one)."""
        self.reference = self.velocity_reference(command)

    def drive(self, v: float, w: float, duration: float) -> NDArray[np.float64]:
        """Set the reference to ``(v, w)`` and integrate; see :meth:`advance`."""
        self.reference = np.array([float(v), float(w)])
        return self.advance(duration)

    def advance(self, duration: float) -> NDArray[np.float64]:
        """Integrate ``duration`` seconds; return the state after each step (n, 5).

        ``duration`` is cut into ``n = round(duration / dt)`` equal steps.
        """
        n = max(1, round(duration / self.model.dt))
        dt = duration / n
        out = np.empty((n, 5))
        lag = self.model.lag
        decay = math.exp(-dt / lag) if lag > 0 else 0.0
        # Exact mean of a first-order response over one step, as a fraction of the gap.
        mean_gap = lag / dt * (1.0 - decay) if lag > 0 else 0.0
        x, y, th, v, w = self.state
        vr, wr = self.reference
        for k in range(n):
            v_mean = vr + (v - vr) * mean_gap
            w_mean = wr + (w - wr) * mean_gap
            x, y, th = unicycle_arc(x, y, th, v_mean, w_mean, dt)
            v = vr + (v - vr) * decay
            w = wr + (w - wr) * decay
            out[k] = (x, y, wrap_angle(th), v, w)
        self.state = out[-1].copy()
        return out

    @property
    def pose(self) -> NDArray[np.float64]:
        """``(x, y, th)`` now."""
        return self.state[:3].copy()
