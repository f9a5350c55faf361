"""crowdplan: motion planning and MPC tracking through crowds, for a robotic wheelchair."""

from __future__ import annotations

__version__ = "0.1.0"
