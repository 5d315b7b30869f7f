"""Shipped examples cut down to one segment for end-to-end tests through the CLI: the goal
replaced by one a segment away, the annealing budget small (8 chains, 40 iterations in
blocks of 20), and the files the scene names copied beside it."""

from __future__ import annotations

from pathlib import Path

from tests.paths import ROOT

EXAMPLES = ROOT / "examples"


def short_scene(example: str, goal: str, folder: Path, name: str, files=()) -> Path:
    """``examples/<example>.toml`` written to ``folder`` as scene ``name`` with the goal
    line ``goal`` (TOML) and the small budget; ``files`` (paths relative to
    ``examples/``) are copied to the same relative paths. Returns the scene's path."""
    for relative in files:
        target = folder / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes((EXAMPLES / relative).read_bytes())
    text = (EXAMPLES / f"{example}.toml").read_text()
    old_goal = next(line for line in text.splitlines() if line.startswith("goal = "))
    text = text.replace(old_goal, goal).replace("chains = 32", "chains = 8")
    text = text.replace("iterations = 200", "iterations = 40")
    text = text.replace("block_iterations = 50", "block_iterations = 20")
    path = folder / f"{name}.toml"
    path.write_text(text.replace(f'name = "{example}"', f'name = "{name}"'))
    return path
