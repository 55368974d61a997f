"""Configs of `genima eval` and `genima ablations`."""

from __future__ import annotations

from dataclasses import dataclass, field

from genima.agents import AGENTS
from genima.agents.options import AgentOptions
from genima.config import choice, subset, value
from genima.sim.config import PERTURBATIONS, SimConfig


@dataclass
class EvalConfig(AgentOptions):
    """``genima eval``: closed-loop success of one agent on simulated tasks (paper §3, Table 1).

    Evaluation seeds live in their own space (see :mod:`genima.evaluate.seeds`) and are checked against the
    seeds of the training demos in ``train_demos``. The keys that load and run the agent are
    :class:`~genima.agents.options.AgentOptions`'."""

    agent: str = choice("genima", *AGENTS, help="the agent evaluated (genima.agents.AGENTS)")
    tasks: list[str] = value(["open_drawer", "push_button", "pick_up_cup"], nonempty=True,
                             help="task names (`genima.sim.tasks`); an unknown one is refused, listing the valid ones")
    episodes: int = value(10, ge=1, help="episodes per task (paper: 50)")
    seed: int = value(1_000_000, ge=1_000_000, help="base of the evaluation seeds; training uses seeds < 1,000,000")
    workers: int = value(2, ge=0, help="worker processes running episodes in parallel; 0 = in this process")
    shard: str = value("", help="i/n: run only every n-th episode from the i-th, into the shared out_dir (several "
                                "machines, e.g. a SLURM array); '' = all")
    out_dir: str = "outputs/eval/genima"
    execution_horizon: int = value(20, ge=1, help="actions executed from each chunk before re-querying (paper: 20)")
    sim: SimConfig = field(default_factory=SimConfig)
    perturb: list[str] = subset([], *PERTURBATIONS, help="scene perturbations (paper Fig. 5), added to sim.perturb")
    checkpoints: int = value(1, ge=1, help="average over the newest N checkpoints of each model (paper: 3)")
    train_demos: str = value("outputs/demos/train",
                             help="demos the models were trained on: evaluation refuses seeds they used ('' = skip)")
    videos: int = value(2, ge=0, help="episodes per task saved as mp4 with the drawn targets, and their target PNGs")
    retry_errors: bool = False  # on resume, run episodes recorded as errors again
    via_server: bool = value(False, help="run the agent behind `genima serve` on loopback, the simulator as its "
                                         "client (the real-robot path; the same results as in process)")
    label: str = value("", help="column name in the report; default: the agent name (+ perturbations)")
    ablation: str = value("", help="ablation group this run belongs to in the report (e.g. execution_horizon)")
    ablation_value: str = value("", help="the value of the ablated setting in this run (e.g. 10)")


@dataclass
class AblationsConfig:
    """``genima ablations list|run|queue|collect``: the paper's Fig. 4 as DVC experiments of the results pipeline
    (:mod:`genima.ablations`)."""

    names: list[str] = field(default_factory=list)  # empty: every ablation
    dry_run: bool = False  # queue: check and print the commands, queue nothing
    jobs: int = value(2, ge=1, help="run: stages of one ablation run side by side (genima repro)")
