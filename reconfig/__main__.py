"""``python -m reconfig``: the command line."""

from reconfig.app.cli import run

run()
