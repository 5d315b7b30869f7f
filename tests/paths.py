"""Where the repository's files are, for tests in any folder of ``tests/``."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
"""The repository root."""
EXAMPLES = ROOT / "examples"
"""The shipped scenes."""


def example_scenes(dimension: int) -> list[Path]:
    """The shipped scene files (not sweep files) of one ``dimension``, sorted."""
    import tomllib

    scenes = []
    for path in sorted(EXAMPLES.glob("*.toml")):
        top = tomllib.loads(path.read_text())
        if top.get("dimension") == dimension and "agents" in top:
            scenes.append(path)
    return scenes
