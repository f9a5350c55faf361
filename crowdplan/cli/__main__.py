"""``python -m crowdplan.cli``: the same as the ``crowdplan`` console script."""

from crowdplan.cli.main import entry

entry()
