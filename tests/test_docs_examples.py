"""The documentation's example scripts (``docs/examples/``) run and print what the guides show.

Each runs in its own interpreter: ``use_plugins.py`` registers plug-ins, which must not
leak into this process's registries.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "docs" / "examples"


@pytest.mark.parametrize(
    ("script", "expected"),
    [
        ("control_loop.py", "done after"),
        ("use_plugins.py", "NoValidPathFound (exit code 208)"),
    ],
)
def test_example_script_runs(script, expected):
    run = subprocess.run(
        [sys.executable, str(EXAMPLES / script)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert expected in run.stdout
    if script == "use_plugins.py":
        assert run.stdout.strip().splitlines()[-1].startswith("success")
