"""``crowdplan primitives build``: a motion-primitive library for rrtstar-mp and lattice-astar."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from crowdplan.cli.common import add_command, emit
from crowdplan.core import InvalidArgument


def run_primitives_build(args: argparse.Namespace) -> int:
    from crowdplan.planners.primitives import (
        LatticeSpec,
        LibraryConfig,
        UnicycleModel,
        build_library,
        cache_path,
    )

    model = UnicycleModel(
        v_max=args.v_max, omega_max=args.omega_max, a_max=args.a_max, alpha_max=args.alpha_max
    )
    speeds = tuple(sorted({0.0, *args.speeds}))
    lattice = LatticeSpec(
        spacing=args.spacing, resolution=args.resolution, n_headings=16, speeds=speeds
    )
    config = LibraryConfig(model=model, lattice=lattice)
    out = Path(args.output) if args.output else cache_path(config)
    if out.suffix != ".npz":
        raise InvalidArgument(f"--output must end in .npz, got {out}")
    if not out.parent.exists():
        out.parent.mkdir(parents=True)
    start = time.perf_counter()
    library = build_library(config, progress=not args.quiet, workers=args.workers)
    library.save(out)
    emit(
        {
            "status": "ok",
            "output": str(out),
            "primitives": library.n_primitives,
            "stored": library.n_stored,
            "build_s": time.perf_counter() - start,
            "bytes": out.stat().st_size,
            "use_with": f"crowdplan plan --planner rrtstar-mp --set library={out}",
        }
    )
    return 0


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "primitives",
        help="motion-primitive libraries for rrtstar-mp and lattice-astar",
        description="Build a library of optimal motion primitives (CasADi + IPOPT) for the "
        "wheelchair's unicycle model on a state lattice; the planners take it with "
        "--set library=FILE. A default library for 0.05 m maps ships with crowdplan.",
    )
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    b = add_command(
        actions,
        "build",
        help="solve the primitives and write the library (versioned .npz, no pickle)",
    )
    b.add_argument(
        "--resolution", type=float, default=0.05, help="map resolution, m (default %(default)s)"
    )
    b.add_argument(
        "--spacing",
        type=float,
        default=0.3,
        help="lattice spacing, m: an integer multiple of the resolution (default %(default)s)",
    )
    b.add_argument(
        "--speeds",
        type=float,
        nargs="+",
        default=[0.5],
        metavar="V",
        help="lattice speeds besides 0, m/s (default 0.5)",
    )
    b.add_argument("--v-max", type=float, default=0.55, help="top speed, m/s (default %(default)s)")
    b.add_argument(
        "--omega-max", type=float, default=1.0, help="top turn rate, rad/s (default %(default)s)"
    )
    b.add_argument(
        "--a-max", type=float, default=0.2, help="largest acceleration, m/s^2 (default %(default)s)"
    )
    b.add_argument(
        "--alpha-max",
        type=float,
        default=1.0,
        help="largest turn acceleration, rad/s^2 (default %(default)s)",
    )
    b.add_argument(
        "--workers", type=int, default=2, help="parallel solver processes (default %(default)s)"
    )
    b.add_argument(
        "--output",
        metavar="FILE.npz",
        help="where to write (default: the cache, $CROWDPLAN_CACHE or ~/.cache/crowdplan)",
    )
    b.set_defaults(run=run_primitives_build)
