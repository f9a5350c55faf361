"""``python -m crowdplan.cli``: the same as the ``crowdplan`` console script."""

from crowdplan.cli.main import entry

if __name__ == "__main__":  # importing the module (documentation tools do) runs nothing
    entry()
