"""The project's one exception tree.

Every error a user can trigger is a :class:`ReconfigError`; its message says what was
wrong and what is allowed, so the CLI can print it without a traceback.
"""

from __future__ import annotations


class ReconfigError(Exception):
    """Base class of every error raised by reconfig for bad input or a failed step."""


class SceneError(ReconfigError):
    """A scene file is unreadable or invalid.

    ``problems`` holds one message per problem found, each naming the key (a dotted path
    such as ``agents[1].links``) and what is allowed. ``str(error)`` lists them all.
    """

    def __init__(self, problems: list[str] | str, source: str | None = None):
        if isinstance(problems, str):
            problems = [problems]
        self.problems: list[str] = list(problems)
        self.source = source
        head = f"invalid scene {source}" if source else "invalid scene"
        lines = [f"{head}: {len(self.problems)} problem(s)"]
        lines += [f"  - {p}" for p in self.problems]
        super().__init__("\n".join(lines))


class KinematicsError(ReconfigError):
    """An agent cannot be placed: unreachable target or joint limits violated."""
