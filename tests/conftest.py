"""Shared test settings: offline tracking, headless GL, one torch thread (2-core machines), the longest tests first."""

from __future__ import annotations

import os

os.environ.setdefault("WANDB_MODE", "offline")
os.environ.setdefault("WANDB_SILENT", "true")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
if os.environ.get("PYTEST_XDIST_WORKER"):  # one of several test processes: one thread each, as under load
    os.environ.setdefault("OMP_NUM_THREADS", "1")


import pytest

#: The longest tests (minutes each, from `--durations`), run before everything else.
LONGEST = ("test_ablations_results_pipeline.py", "test_quickstart_pipeline.py")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The longest tests first, then the other slow ones, then the rest (each in collection order): with two
    workers (scripts/test.sh runs pytest-xdist's work stealing) the other worker takes the short tests while
    the long ones run, instead of one long test starting last, alone."""
    def rank(item: pytest.Item) -> int:
        if item.path.name in LONGEST:
            return LONGEST.index(item.path.name)
        return len(LONGEST) + (item.get_closest_marker("slow") is None)

    items.sort(key=rank)


@pytest.fixture
def one_torch_thread():
    """On a 2-core machine one torch thread is several times faster than two under load (docs/benchmarks.md);
    the setting is restored after the test. Modules use it with ``pytestmark``."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
