"""Task registry: every module in this package defines one task (paper appendix A names).

``TASKS`` maps names to task classes; ``get_task(name)`` returns a fresh instance, and an unknown name is
an error that lists the valid ones. Adding a task is adding one module with a ``@register`` class.
"""

from __future__ import annotations

import importlib
import pkgutil

from genima.errors import GenimaError
from genima.sim.tasks.base import Task

TASKS: dict[str, type[Task]] = {}


class UnknownTaskError(GenimaError, KeyError):
    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


def register(cls: type[Task]) -> type[Task]:
    if cls.name in TASKS and TASKS[cls.name] is not cls:
        raise ValueError(f"task {cls.name!r} registered twice")
    TASKS[cls.name] = cls
    return cls


def _discover() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        if info.name != "base" and not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")


def task_names() -> list[str]:
    return sorted(TASKS)


def get_task(name: str) -> Task:
    if name not in TASKS:
        raise UnknownTaskError(f"unknown task {name!r}; valid tasks: {', '.join(task_names())}")
    return TASKS[name]()


_discover()
