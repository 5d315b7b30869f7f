"""``python -m reconfig``: the command line."""

import sys

from reconfig.cli import main

sys.exit(main())
