"""Start-up cost of a one-query command, against the scientific stack's own import.

What a user feels when they type ``crowdplan plan``: the whole process, from
interpreter start to the JSON on stdout, for a 7-15 ms A* query on the bundled
station. Timed side by side, alternating, against three references so a drift
of the machine's speed cancels out of the ratios:

* ``stack``: ``python -c "import numpy, scipy, matplotlib"`` (the peer floor
  the issue measures against);
* ``numba floor``: importing numba and calling one cached ``@njit`` function,
  the least any numba-backed command pays;
* optionally ``--baseline PATH``: the same ``crowdplan plan`` from another
  checkout (``PYTHONPATH=PATH``), e.g. a ``git worktree`` of an older commit.

The numba cache is warmed before timing (one untimed run of each). Prints
median wall and CPU times over ``--runs`` rounds and the ratios to ``stack``.

Usage::

    python benchmarks/startup.py --runs 15
    python benchmarks/startup.py --baseline /tmp/old-checkout --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

QUERY = ["plan", "--map", "station", "--start", "20", "1.5", "--goal", "27.5", "23.8"]
NUMBA_FLOOR = (
    "import numba, numpy as np\n"
    "@numba.njit(cache=True)\n"
    "def f(a):\n"
    "    return a.sum()\n"
    "f(np.zeros(3))\n"
)


def _run(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU (user + sys of the child) seconds of one run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=11, help="timed rounds (default 11)")
    ap.add_argument("--baseline", type=Path, help="another checkout to time beside this one")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args()

    here = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(here)}
    floor_dir = Path(tempfile.mkdtemp())
    (floor_dir / "floor.py").write_text(NUMBA_FLOOR)
    commands = {
        "crowdplan plan": ([sys.executable, "-m", "crowdplan.cli", *QUERY], env),
        "stack": ([sys.executable, "-c", "import numpy, scipy, matplotlib"], env),
        "numba floor": ([sys.executable, str(floor_dir / "floor.py")], env),
    }
    if args.baseline is not None:
        base_env = {**os.environ, "PYTHONPATH": str(args.baseline.resolve())}
        commands["baseline plan"] = ([sys.executable, "-m", "crowdplan.cli", *QUERY], base_env)
    for cmd, cmd_env in commands.values():  # warm the numba caches and the page cache
        _run(cmd, cmd_env)
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
    for _ in range(args.runs):
        for name, (cmd, cmd_env) in commands.items():
            times[name].append(_run(cmd, cmd_env))

    stack_wall = [w for w, _ in times["stack"]]
    header = f"{'command':<16} {'wall s':>8} {'cpu s':>8} {'wall / stack':>13}"
    print(f"{header}  (medians of {args.runs} rounds)")
    out = {"runs": args.runs, "load": os.getloadavg(), "commands": {}}
    for name, rows in times.items():
        wall = statistics.median(w for w, _ in rows)
        cpu = statistics.median(c for _, c in rows)
        ratio = statistics.median(w / s for (w, _), s in zip(rows, stack_wall, strict=True))
        print(f"{name:<16} {wall:8.3f} {cpu:8.3f} {ratio:13.2f}")
        out["commands"][name] = {"wall_s": wall, "cpu_s": cpu, "wall_ratio_to_stack": ratio}
    print(f"load average {os.getloadavg()[0]:.1f}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
