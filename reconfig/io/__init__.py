"""Files: the plan file (FORMATS.md), atomic writes, a plan's output folder."""
