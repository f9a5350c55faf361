"""A directive that prints a ``crowdplan`` command's ``--help`` text, taken from the parser.

``.. crowdplan-help:: plan`` (MyST: a ``{crowdplan-help}`` fence) renders what
``crowdplan plan --help`` prints; no argument gives ``crowdplan --help``, and
``primitives build`` a nested command. The text comes from
:func:`crowdplan.cli.build_parser` at build time, so the guide cannot drift from
the command line.
"""

from __future__ import annotations

import argparse
import os

from docutils import nodes
from docutils.parsers.rst import Directive
from sphinx.util import logging

logger = logging.getLogger(__name__)

WIDTH = 90  # columns argparse wraps to (it reads $COLUMNS)


def command_parser(words: list[str]) -> argparse.ArgumentParser:
    """The parser of ``crowdplan WORDS...`` (the top-level parser for no words)."""
    from crowdplan.cli import build_parser

    parser = build_parser()
    for word in words:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or word not in subs[0].choices:
            raise KeyError(f"crowdplan has no command {' '.join(words)!r}")
        parser = subs[0].choices[word]
    return parser


def help_text(words: list[str]) -> str:
    """What ``crowdplan WORDS... --help`` prints, wrapped at :data:`WIDTH` columns."""
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(WIDTH)
    try:
        return command_parser(words).format_help().rstrip()
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


class CrowdplanHelp(Directive):
    """``.. crowdplan-help:: [COMMAND [SUBCOMMAND]]``."""

    has_content = False
    optional_arguments = 2
    required_arguments = 0

    def run(self) -> list[nodes.Node]:
        words = list(self.arguments)
        try:
            text = help_text(words)
        except KeyError as exc:
            logger.warning(str(exc), location=self.state_machine.get_source_and_line(self.lineno))
            return []
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        return [block]


def setup(app):
    app.add_directive("crowdplan-help", CrowdplanHelp)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
