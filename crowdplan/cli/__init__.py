"""The ``crowdplan`` command line: one module per command, assembled by :mod:`crowdplan.cli.main`.

=================  ==================================================
module             command
=================  ==================================================
``plan``           ``crowdplan plan``: one query on a map, JSON + plot
``demo``           ``crowdplan demo``: the bundled crowd-aware trip
``predict``        ``crowdplan predict``: ETH/UCY prediction scores
``simulate``       ``crowdplan simulate``: one closed-loop run
``primitives``     ``crowdplan primitives``: the motion-primitive library
``bench``          ``crowdplan bench``: campaigns from experiment files
``common``         options, output checks and exit codes they share
=================  ==================================================

``crowdplan maps`` and ``crowdplan planners`` list the registries
(:mod:`crowdplan.core.plugins`).
"""

from __future__ import annotations

from crowdplan.cli.main import (
    DEFAULT_MAP,
    DEFAULT_ROBOT_RADIUS,
    DEMO_LOOP_PEOPLE,
    DEMO_PEOPLE,
    build_parser,
    entry,
    main,
)

__all__ = [
    "DEFAULT_MAP",
    "DEFAULT_ROBOT_RADIUS",
    "DEMO_LOOP_PEOPLE",
    "DEMO_PEOPLE",
    "build_parser",
    "entry",
    "main",
]
