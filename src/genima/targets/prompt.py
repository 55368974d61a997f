"""The text prompt of the diffusion agent: one function, called at training AND at test time.

The official implementation trained with a constant prompt by accident and evaluated with the goal in it
(official-implementation-notes.md); here both sides call :func:`make_prompt`, and it always carries the goal.
"""

from __future__ import annotations

from genima.errors import GenimaError

#: Bumped whenever the template changes; stored with rendered data so a checkpoint can tell.
PROMPT_VERSION = 1


def make_prompt(task: str, goal: str) -> str:
    """``"tiled views of a robot arm, <task words>: <goal>"``; refuses an empty goal."""
    goal = " ".join(str(goal).split())
    if not goal:
        raise GenimaError(f"task {task!r}: empty goal text; the prompt must contain the goal")
    task_words = str(task).replace("_", " ").strip()
    return f"tiled views of a robot arm, {task_words}: {goal}"
