"""Seed spaces: evaluation episodes never reuse the scenes of training demonstrations.

* Training demos (``genima collect``) hash (base seed, split, task, episode, attempt) into an env seed in
  [0, 2^31) (:func:`genima.sim.collect.attempt_seed`, base ``collect.seed``, 0 by default) and record the
  seed of every kept demo in its episode meta (``seed``).
* Evaluation episode ``i`` of a task runs env seed ``eval.seed + i`` with ``eval.seed >= EVAL_SEED_MIN``
  (default 1,000,000): readable, consecutive, the same for every agent and checkpoint, so agents are compared
  on the same scenes (paper §3: a fixed set of evaluation episodes).

A hashed demo seed can land on an evaluation seed by chance (about 1 in 20 million per pair of 10 demos and
10 episodes), so the rule is checked, not assumed: before any episode runs, :func:`check_disjoint` reads the
seeds of the training demos (``eval.train_demos``) and refuses an evaluation whose seeds overlap them for a
task.
"""

from __future__ import annotations

from pathlib import Path

from genima.errors import GenimaError

#: Smallest evaluation base seed (collection base seeds are small numbers, 0 by default).
EVAL_SEED_MIN = 1_000_000


class SeedOverlap(GenimaError):
    """Evaluation seeds that were used for training demos."""


def episode_seed(base: int, index: int) -> int:
    """The env seed of evaluation episode ``index`` (identical across tasks, agents and checkpoints)."""
    return int(base) + int(index)


def training_seeds(demos: str | Path) -> dict[str, set[int]]:
    """Env seeds per task of the demos in a dataset folder (read from each episode's meta)."""
    from genima.data.store import EpisodeStore

    store = EpisodeStore(demos)
    seeds: dict[str, set[int]] = {}
    for key in store:
        with store.open(key) as r:
            seeds.setdefault(key.task, set()).add(int(r.meta["seed"]))
    return seeds


def check_disjoint(demos: str | Path, tasks: list[str], base: int, episodes: int) -> dict[str, int]:
    """Refuse evaluation seeds that training demos used; returns the number of training seeds checked per task.

    A missing demos folder is not an error (models may come from elsewhere): nothing is checked and the
    result is empty.
    """
    if not demos or not (Path(demos) / "dataset.json").is_file():
        return {}
    used = training_seeds(demos)
    wanted = {episode_seed(base, i) for i in range(episodes)}
    for task in tasks:
        clash = sorted(wanted & used.get(task, set()))
        if clash:
            raise SeedOverlap(f"eval seeds {clash[:5]}{' ...' if len(clash) > 5 else ''} of task '{task}' were used "
                              f"by training demos in {demos}; choose eval.seed >= {EVAL_SEED_MIN} beyond them "
                              f"(training seeds of this task span {min(used[task])}..{max(used[task])})")
    return {t: len(used.get(t, ())) for t in tasks}
