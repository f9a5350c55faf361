"""RRTX on a fixed dev set of social-navigation runs, with and without factory overrides.

Runs chosen (scenario, people, seed) keys of ``benchmarks/social_nav.py`` for the
``rrtx`` method only, sequentially in this process, once with the factory's rules
(:data:`crowdplan.navigation.RRTX_CLOSED_LOOP`) and once per ``--variant`` with some
of them overridden, each key's variants back to back (same code, same load). For
before/after comparisons of the code itself, run it from ``git archive`` snapshots
with ``PYTHONPATH`` on each.

Usage::

    python benchmarks/social_nav_dev.py --json dev.json \\
        --keys crossing:20:1 head_on:20:6 --variant "v05={'v_max': 0.5}"
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path
from typing import Any

import crowdplan.navigation as navigation
from crowdplan.bench import social_nav  # the campaign's run settings
from crowdplan.fileio import write_json

#: The dev set of the plan-speed study: the RRTX timeouts of the partial campaign at 4219d0f
#: (plan speed 0.4 m/s) in crossing 20, head_on 20 and crossing 10, and eight of its
#: successes with 5-20 people.
DEV_KEYS = (
    *(f"crossing:20:{s}" for s in (1, 5, 6, 11, 14)),
    *(f"head_on:20:{s}" for s in (0, 3, 6, 8, 9, 13)),
    "crossing:10:4",
    "crossing:5:0",
    "crossing:5:1",
    "crossing:10:0",
    "head_on:5:0",
    "head_on:5:1",
    "head_on:10:0",
    "circle:10:0",
    "circle:20:0",
)


def parse_key(text: str) -> tuple[str, int, int]:
    """``scenario:people:seed`` -> a key; a clear error naming the bad part."""
    parts = text.split(":")
    if len(parts) != 3 or parts[0] not in social_nav.SCENARIOS:
        raise SystemExit(f"--keys: {text!r} is not scenario:people:seed with a known scenario")
    try:
        return parts[0], int(parts[1]), int(parts[2])
    except ValueError:
        raise SystemExit(f"--keys: people and seed of {text!r} must be integers") from None


def parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    """``name={'field': value, ...}`` -> (name, overrides)."""
    name, sep, spec = text.partition("=")
    try:
        over = ast.literal_eval(spec) if sep else None
    except (ValueError, SyntaxError):
        over = None
    if not name or not isinstance(over, dict):
        raise SystemExit(f"--variant: {text!r} is not name={{'field': value, ...}}")
    return name, over


def run_variant(key: tuple[str, int, int], over: dict[str, Any]) -> dict[str, Any]:
    """One run with the factory's rules updated by ``over`` (restored afterwards)."""
    rules = navigation.RRTX_CLOSED_LOOP
    saved = dict(rules)
    rules.update(over)
    try:
        return social_nav.run_one((*key, "rrtx"), 60.0, 3000)
    finally:
        rules.clear()
        rules.update(saved)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", type=Path, required=True, help="rows, written after every run")
    ap.add_argument("--keys", nargs="+", default=list(DEV_KEYS), help="scenario:people:seed")
    ap.add_argument("--variant", action="append", default=[], help="name={'field': value}")
    ap.add_argument("--no-base", action="store_true", help="skip the factory's own rules")
    args = ap.parse_args(argv)
    keys = [parse_key(k) for k in args.keys]
    variants = ([] if args.no_base else [("base", {})]) + [parse_variant(v) for v in args.variant]
    if not variants:
        raise SystemExit("nothing to run: --no-base and no --variant")
    rows: list[dict[str, Any]] = []
    for key in keys:
        for name, over in variants:
            row = {**run_variant(key, over), "variant": name, "overrides": repr(over)}
            rows.append(row)
            write_json(args.json, {"runs": rows})
            print(
                f"{name} {key[0]} {key[1]} {key[2]} {row['outcome']} "
                f"short {row.get('final_distance', float('nan')):.2f} m, "
                f"to goal {row.get('time_to_goal')}, personal space "
                f"{row.get('personal_space_time')}, collisions {row.get('people_collisions')}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
