"""The README's promises: its Python examples run, its commands and CLI reference are current."""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

import pytest

from crowdplan.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def _text() -> str:
    return README.read_text()


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", _text(), flags=re.S)


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    """Every command as typed, e.g. ``"plan"`` and ``"primitives build"``, with its parser."""
    out: dict[str, argparse.ArgumentParser] = {}

    def walk(parser: argparse.ArgumentParser, prefix: str) -> None:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    full = f"{prefix} {name}".strip()
                    nested = any(isinstance(a, argparse._SubParsersAction) for a in sub._actions)
                    if nested:
                        walk(sub, full)
                    else:
                        out[full] = sub

    walk(build_parser(), "")
    return out


def test_readme_python_blocks_run(capsys):
    blocks = _python_blocks()
    assert len(blocks) >= 2, "the README has a planning and a navigation example"
    for block in blocks:
        exec(compile(block, str(README), "exec"), {})
    assert capsys.readouterr().out.strip()


def test_navigation_example_plans_then_tracks_to_the_goal():
    (block,) = [b for b in _python_blocks() if "Navigator(" in b]
    assert len(block.strip().splitlines()) <= 25, "keep the navigation example short"
    ns: dict = {}
    exec(compile(block, str(README), "exec"), ns)
    nav, out = ns["nav"], ns["out"]
    assert nav.done and out.command.status == "done"
    assert math.hypot(ns["x"] - 20.0, ns["y"] - 5.0) < 0.3
    assert nav.replans == 1 and out.command.joystick is not None


def test_readme_starts_with_the_two_fresh_machine_commands():
    bash = re.findall(r"```bash\n(.*?)```", _text(), flags=re.S)
    assert len(bash) >= 2
    setup_run, setup_test = (b.strip() for b in bash[:2])
    for cmd in (setup_run, setup_test):
        assert cmd.startswith("python3 -m venv .venv && .venv/bin/pip install -e ")
    assert "crowdplan demo" in setup_run
    assert "'.[test]'" in setup_test and setup_test.endswith("-m pytest")
    # Nothing but the title and a paragraph before them.
    assert _text().index("```bash") < _text().index("\n## ")


def test_cli_reference_lists_every_command_with_real_options():
    section = _text().split("## Command line reference", 1)[1].split("\n## ", 1)[0]
    rows = {
        m.group(1): m.group(2)
        for m in re.finditer(r"^\| `crowdplan ([a-z ]+)` \|(.*)$", section, flags=re.M)
    }
    commands = _subcommands()
    assert set(rows) == set(commands), "README CLI table and the parser disagree"
    for name, row in rows.items():
        options = {o for a in commands[name]._actions for o in a.option_strings}
        listed = set(re.findall(r"`(--[a-z-]+)`", row))
        unknown = listed - options
        assert not unknown, f"crowdplan {name}: README lists options it lacks: {unknown}"


@pytest.mark.parametrize("name", ["planners.png", "closed_loop.png", "prediction.png"])
def test_readme_figures_exist_and_are_small(name):
    path = ROOT / "docs" / "figures" / name
    assert f"docs/figures/{name}" in _text()
    assert path.is_file(), "run python docs/make_figures.py"
    assert 10_000 < path.stat().st_size < 300 * 1024
