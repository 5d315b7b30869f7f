"""``python -m reconfig``: the command line."""

from reconfig.cli import run

run()
