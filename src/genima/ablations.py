"""The paper's Fig. 4 ablations as named DVC experiments of the results pipeline (``pipelines/results/``).

Each :class:`Ablation` is a set of overrides of the results profile, made into one named experiment that
targets an evaluation stage (Genima's, ``eval@genima``, unless it names another), so exactly the stages the
overrides reach run again. Every override is checked first: a key the profile does not have, a value it refuses,
or a key that no stage upstream of the ablation's evaluation tracks is refused by name before anything trains.

* ``genima ablations run`` runs them one after another in the workspace, each from the committed base
  (the ``table1`` results: profile and ``dvc.lock`` at HEAD, outputs checked out of DVC's cache): it writes the
  ablation's overrides into the profile (comments kept, as ``dvc exp run -S`` would), runs the stages they reach
  with :mod:`genima.repro` (``jobs`` at a time) and saves the result as the experiment (``dvc exp save``). An
  interrupted run resumes where it stopped: finished ablations (their experiment exists) are skipped, and the one
  whose overrides the workspace holds continues inside the stage it stopped in (every stage resumes). ``dvc exp
  run`` would restart that stage: it first checks out the outputs ``dvc.lock`` records (docs/decisions.md).
* ``genima ablations queue`` queues them instead (``PYTHONPATH=src dvc queue start --jobs 2`` runs two at a
  time, each in a temporary copy checked out from the committed base); an interrupted queued experiment starts
  over. ``PYTHONPATH=src`` makes each stage import genima from its copy's ``src/``: the editable install points
  at the workspace, whose code may have changed since the experiment was queued.

``genima ablations collect`` fetches each finished experiment's evaluation folder with ``dvc get`` into
``outputs/results/ablations/<name>`` for ``genima report`` (the Fig. 4 chart, a panel per group).

The baseline of every group is the results profile itself (the ``table1`` experiment): execution horizon
20, one diffusion step, K = 20, striped spheres, spheres over random backgrounds, ACT trained on the pixel
model's drawings of its training observations (``train_drawn``) beside the wrist camera's raw view, absolute
joint actions, tiled views, 100 demonstrations per task and training seed 0. The ACT-on-RGB groups evaluate
the baseline (``eval@act``) as Table 1 trains it: 3000 steps from seed 0.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from genima.constants import VIEW_ORDER
from genima.errors import GenimaError
from genima.evaluate.config import AblationsConfig
from genima.log import get_logger

log = get_logger("genima.ablations")

PIPELINE = Path("pipelines/results/dvc.yaml")
PROFILE = Path("pipelines/results/params.yaml")
TARGET = "eval@genima"
EVALUATIONS = Path("outputs/results/eval")
COLLECTED = Path("outputs/results/ablations")


class AblationError(GenimaError):
    """An ablation that cannot run; the message names it and the override."""

    exit_code = 2


@dataclass(frozen=True)
class Ablation:
    """One bar of Fig. 4: ``group`` (the panel) at ``value``, made by ``overrides`` of the results profile and
    measured by the evaluation stage ``target``."""

    group: str
    value: str
    overrides: tuple[str, ...]
    target: str = TARGET

    @property
    def evaluation(self) -> Path:
        """The folder ``target`` writes (``eval@<key>`` writes ``outputs/results/eval/<key>``)."""
        return EVALUATIONS / self.target.partition("@")[2]

    @property
    def name(self) -> str:
        """The DVC experiment name."""
        return f"{self.group.replace('_', '-')}-{self.value}"

    def all_overrides(self) -> tuple[str, ...]:
        """The overrides plus the labels the report groups by."""
        return (*self.overrides, f"eval.ablation={self.group}", f"eval.ablation_value={self.value}")


#: The profile's raw view, spelled out where an ablation's name says it.
WRIST = "train_controller.controller.raw_views=[wrist]"
#: Every view, in the order the controller's config requires (``controller.views``).
ALL_VIEWS = "[" + ",".join(VIEW_ORDER) + "]"


def _one(group: str, value: Any, *overrides: str, target: str = TARGET) -> Ablation:
    return Ablation(group, str(value), tuple(overrides), target)


def _over_seeds(group: str, value: Any, section: str, *overrides: str, target: str = TARGET) -> tuple[Ablation, ...]:
    """``overrides`` trained from seeds 0, 1 and 2 of the training ``section``: the bars ``<value>`` (the
    profile's seed, 0) and ``<value>-seed-1``, ``<value>-seed-2``."""
    return tuple(_one(group, value if s == 0 else f"{value}-seed-{s}", *overrides,
                      *((f"{section}.trainer.seed={s}",) if s else ()), target=target) for s in (0, 1, 2))


def _seeds_and_length(prefix: str, section: str, target: str) -> tuple[Ablation, ...]:
    """``<prefix>_seed`` (seeds 1, 2) and ``<prefix>_steps`` (6000 steps from seeds 0, 1, 2) of the training
    ``section``, measured by ``target``."""
    return (*(_one(f"{prefix}_seed", s, f"{section}.trainer.seed={s}", target=target) for s in (1, 2)),
            *_over_seeds(f"{prefix}_steps", 6000, section, f"{section}.trainer.max_steps=6000", target=target))


#: Paper Fig. 4 on our suite. SD vs SDXL is left out: the from-scratch pixel backend has no such choice.
ABLATIONS: tuple[Ablation, ...] = (
    *(_one("execution_horizon", h, f"eval.execution_horizon={h}") for h in (5, 10)),
    *(_one("diffusion_steps", n, f"eval.diffusion_steps={n}") for n in (5, 10)),
    *(_one("chunk_k", k, f"render.K={k}") for k in (10, 30)),
    _one("stripes", "off", "render.spheres.stripes=false"),
    _one("context", "full", "train_controller.controller.inputs=full_context"),
    _one("controller", "diffusion-policy", "train_controller.controller.backend=diffusion-policy"),
    *(_one("action_mode", m, f"train_controller.controller.action_mode={m}") for m in ("delta", "end_effector")),
    _one("tiling", "untiled", "render.tiled=false"),
    # Data efficiency (R&D style): the demonstrations' object placements on an even grid over the workspace, and
    # every demonstration trains (no hold-out), as 5 demos per task leave none to spare.
    *(_one("demos", n, f"collect.episodes_per_task={n}", "collect.pose_sampling=grid",
           "train_diffusion.validation.episodes_per_task=0", "train_controller.val_fraction=0")
      for n in (5, 10, 25, 50)),
    # Beyond the paper: the pixel model trained without the frames where the robot stands still (one image, many
    # targets K steps ahead; docs/decisions.md, "Diffusion agent").
    _one("still_frames", "dropped", "train_diffusion.still_frames.drop=true"),
    # Beyond the paper: Genima's controller and the baseline, ACT on RGB, each trained again from seeds 1 and 2
    # (the spread one training leaves, against which the other bars read), and twice as long (6000 steps, about
    # 31 CPU minutes for the controller: with the pixel model and its drawings about 100 of Genima's 120) from
    # seeds 0, 1 and 2.
    *(a for prefix, section, target in (("controller", "train_controller", TARGET),
                                        ("act", "train_act_baseline", "eval@act"))
      for a in _seeds_and_length(prefix, section, target)),
    # Beyond the paper's Fig. 4: Genima's controller on the drawings of all four views, the wrist's included, as
    # the paper's controller and ACT on RGB see them (the profile's controller sees the three static views'
    # drawings and the wrist's raw view: docs/decisions.md, "Controller"), with no raw view, from seeds 0, 1, 2.
    *_over_seeds("controller_views", "all", "train_controller", f"train_controller.controller.views={ALL_VIEWS}",
                 "train_controller.controller.raw_views=[]"),
    # Beyond the paper: the pixel model trained 6000 steps instead of 4500 (about 90 CPU minutes; with its
    # drawings and the controller about 115 of Genima's 120), then its drawings and a controller on them from
    # seeds 0, 1 and 2, with no raw view (the controller it was measured with). Its learning rate is constant, so
    # the run continues the base's pixel model where that was trained by the same code on the same data.
    *_over_seeds("pixel_steps", 6000, "train_controller", "train_diffusion.trainer.max_steps=6000",
                 "train_controller.controller.raw_views=[]"),
    # Beyond the paper: the wrist camera's raw view beside the static views' drawings (the profile's controller,
    # docs/decisions.md, "Raw views beside the drawings") from seeds 1 and 2; trained 4500 steps instead of
    # 3000, from seeds 0, 1 and 2 (28-31 CPU minutes: with the pixel model and its drawings about 105-109 of
    # Genima's 120); without it, the profile before; and with every camera's raw view beside the static views'
    # drawings (ACT on RGB's input and the drawings; 27-30 CPU minutes, about 107 of Genima's 120), each from
    # seeds 0, 1 and 2.
    *(_one("controller_raw_views", f"wrist-seed-{s}", WRIST, f"train_controller.trainer.seed={s}") for s in (1, 2)),
    *_over_seeds("controller_raw_views", "wrist-4500", "train_controller", WRIST,
                 "train_controller.trainer.max_steps=4500"),
    *_over_seeds("controller_raw_views", "none", "train_controller", "train_controller.controller.raw_views=[]"),
    *_over_seeds("controller_raw_views", "all", "train_controller",
                 f"train_controller.controller.raw_views={ALL_VIEWS}"),
)


#: Each group's setting in the results profile: the base (experiment ``table1``) is that bar of every panel.
#: (The base's 100 demonstrations per task have random object placements, the demos group's grid ones.)
BASE_VALUES: dict[str, str] = {
    "execution_horizon": "20", "diffusion_steps": "1", "chunk_k": "20", "stripes": "on", "context": "targets",
    "controller": "act", "action_mode": "absolute", "tiling": "tiled", "demos": "100",
    "still_frames": "kept", "controller_seed": "0", "controller_steps": "3000", "act_seed": "0",
    "act_steps": "3000", "controller_views": "static", "pixel_steps": "4500",
    "controller_raw_views": "wrist"}


def find(names: list[str]) -> list[Ablation]:
    """The ablations named (all when ``names`` is empty); an unknown name lists the known ones."""
    known = {a.name: a for a in ABLATIONS}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise AblationError(f"unknown ablation(s) {unknown}; known: {sorted(known)}")
    return [known[n] for n in names] if names else list(ABLATIONS)


def _upstream(repo: Any, pipeline: Path, target: str) -> list[Any]:
    """The DVC stages of ``pipeline`` that ``target`` needs, itself included."""
    import networkx as nx

    stages = [s for s in repo.index.stages if s.path_in_repo == str(pipeline)]
    found = next((s for s in stages if s.addressing.endswith(f":{target}")), None)
    if found is None:
        raise AblationError(f"{pipeline}: no stage '{target}'")
    return [found, *nx.descendants(repo.index.graph, found)]


def tracked_by_target(ablations: list[Ablation], root: Path = Path()) -> dict[str, set[str]]:
    """Each evaluation the ``ablations`` target -> the params of the results profile that the stages upstream of
    it (itself included) track, as DVC sees them (one DVC repository opened for all)."""
    from dvc.repo import Repo

    repo = Repo(str(root))
    tracked: dict[str, set[str]] = {}
    for target in sorted({a.target for a in ablations}):
        keys = tracked[target] = set()
        for stage in _upstream(repo, PIPELINE, target):
            for dep in stage.deps:
                if dep.__class__.__name__ == "ParamsDependency" and Path(dep.def_path) == PROFILE:
                    keys.update(dep.params)
    return tracked


def check(ablation: Ablation, tracked: set[str], profile: Path = PROFILE) -> None:
    """Refuse an ablation whose override names a key the profile's config does not have, a value it does not
    accept, or a key no stage upstream of its evaluation tracks (``tracked``: it would change nothing)."""
    from genima.config import ConfigError
    from genima.sections import SECTIONS, load_config

    for override in ablation.all_overrides():
        key = override.partition("=")[0]
        section, _, rest = key.partition(".")
        if section not in SECTIONS or not rest:
            raise AblationError(f"ablation '{ablation.name}': override '{override}' names no config section")
        try:
            load_config(section, [profile], [f"{rest}={override.partition('=')[2]}"])
        except ConfigError as exc:
            raise AblationError(f"ablation '{ablation.name}': override '{override}': {exc}") from None
        if not any(key == t or key.startswith(t + ".") for t in tracked):
            raise AblationError(f"ablation '{ablation.name}': override '{override}' reaches no stage upstream of "
                                f"{ablation.target} in {PIPELINE} (tracked: {sorted(tracked)})")


def queue_command(ablation: Ablation, pipeline: Path = PIPELINE, profile: Path = PROFILE) -> list[str]:
    """The ``dvc exp run --queue`` command that puts one ablation in DVC's run queue. Each override is ``++``
    (Hydra's set-or-add): ``-S key=value`` refuses a key the profile leaves at its default, as
    ``eval.ablation``."""
    sets = [arg for o in ablation.all_overrides() for arg in ("-S", f"{profile}:++{o}")]
    return [sys.executable, "-m", "dvc", "exp", "run", "--queue", "--name", ablation.name,
            f"{pipeline}:{ablation.target}", *sets]


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], capture_output=True, text=True, check=True).stdout


def holds(ablation: Ablation, profile: Path = PROFILE) -> bool:
    """Whether the workspace's profile is the committed one with exactly ``ablation``'s overrides."""
    from omegaconf import OmegaConf

    committed = OmegaConf.create(_git("show", f"HEAD:{profile}"))
    expected = OmegaConf.merge(committed, OmegaConf.from_dotlist(list(ablation.all_overrides())))
    return OmegaConf.to_container(expected) == OmegaConf.to_container(OmegaConf.load(profile))


def apply_overrides(ablation: Ablation, profile: Path = PROFILE) -> None:
    """Write ``ablation``'s overrides into the workspace's profile, keeping its comments and layout."""
    import yaml
    from dvc.utils.serialize import modify_yaml

    with modify_yaml(str(profile)) as data:
        for override in ablation.all_overrides():
            key, _, raw = override.partition("=")
            *parents, leaf = key.split(".")
            node = data
            for part in parents:
                node = node.setdefault(part, {})
            node[leaf] = yaml.safe_load(raw)


def restore_base(pipeline: Path = PIPELINE, profile: Path = PROFILE,
                 targets: tuple[str, ...] = (TARGET,)) -> None:
    """Put the committed base back: the profile and ``dvc.lock`` of HEAD, and the outputs of ``targets`` and the
    stages upstream of them from DVC's cache. Only those: checking out the whole pipeline would delete the
    persistent outputs of stages that are running or have not been recorded yet (DVC removes an output that
    ``dvc.lock`` has no hash for), and fail on stages never run.

    An output whose recorded version the cache lacks (a new machine, a cleared cache) is left as the workspace
    has it: DVC's checkout would delete it without putting anything back. The ablation's run then brings it up
    to date from its stage, which resumes what is there (or makes it when it is missing)."""
    from dvc.repo import Repo

    lock = pipeline.with_suffix(".lock")
    tracked = [str(p) for p in (profile, lock) if _git("ls-files", str(p)).strip()]
    if str(lock) not in tracked:
        raise AblationError(f"{lock} is not committed: run the base first (`genima repro pipeline={pipeline} "
                            f"name=table1`), then commit {lock} and {profile}")
    _git("checkout", "HEAD", "--", *tracked)
    repo = Repo(".")
    cached = sorted({os.path.relpath(out.fs_path) for target in targets
                     for stage in _upstream(repo, pipeline, target) for out in stage.outs
                     if out.hash_info and out.hash_info.value and repo.cache.local.exists(out.hash_info.value)})
    if cached:
        _drop_links(cached)
        subprocess.run([sys.executable, "-m", "dvc", "checkout", "--force", *cached], check=True,
                       capture_output=True)


def _drop_links(paths: list[str]) -> None:
    """Remove the symbolic links inside the outputs at ``paths``, as wandb's ``latest-run``. DVC records none, so
    checking out the base removes the ablation's run they point at and would leave them dangling, which DVC's next
    status cannot hash."""
    for top in map(Path, paths):
        for dirpath, dirnames, filenames in os.walk(top):
            for name in dirnames + filenames:
                if (Path(dirpath) / name).is_symlink():
                    (Path(dirpath) / name).unlink()


def run_all(names: list[str], pipeline: Path = PIPELINE, profile: Path = PROFILE, checked: bool = True,
            jobs: int = 2, logs: Path = Path("outputs/results/logs")) -> list[str]:
    """Run the ablations named one after another in the workspace, each one's stages ``jobs`` at a time (see
    the module docstring); returns the names run now. ``checked=False`` skips the config checks (for pipelines
    that are not genima's)."""
    from genima.repro import ReproError, plan, record_command, run_stages

    chosen = find(names)
    if checked:
        tracked = tracked_by_target(chosen)
        for a in chosen:
            check(a, tracked[a.target])
    # every ablation starts from the base of all the evaluations they touch, so none inherits another's outputs
    targets = tuple(sorted({a.target for a in chosen}))
    edited = _git("status", "--porcelain", "--", str(profile)).strip()
    if edited and not any(holds(a, profile) for a in chosen):
        raise AblationError(f"{profile} has uncommitted changes that are no ablation's: commit them (the ablations "
                            "run from the committed profile) or undo them")
    ran = []
    try:
        for a in chosen:
            if experiment_revision(a.name) is not None:
                log.info(f"ablation '{a.name}': finished earlier, skipped")
                continue
            if holds(a, profile):
                log.info(f"ablation '{a.name}': resuming in the workspace")
            else:
                restore_base(pipeline, profile, targets)
                apply_overrides(a, profile)
            stages = plan(pipeline, [a.target])
            log.info(f"ablation '{a.name}': {len(stages)} stage(s): {[s.name for s in stages]}")
            run_stages(stages, jobs, logs / a.name, a.name)
            subprocess.run(record_command(pipeline, [s.name for s in stages] or [a.target], a.name), check=True)
            ran.append(a.name)
    except ReproError as exc:
        raise AblationError(f"ablation '{a.name}': {exc}") from None
    except subprocess.CalledProcessError as exc:
        raise AblationError(f"ablation '{a.name}': saving the experiment failed ({' '.join(exc.cmd[2:])}); "
                            "rerun to resume it") from None
    restore_base(pipeline, profile, targets)
    return ran


def queue(names: list[str], dry_run: bool = False) -> list[list[str]]:
    """Check every ablation named, then queue them (``dry_run``: only print the commands)."""
    chosen = find(names)
    tracked = tracked_by_target(chosen)
    for a in chosen:
        check(a, tracked[a.target])
    commands = [queue_command(a) for a in chosen]
    for cmd in commands:
        print(" ".join(cmd[2:] if cmd[:3] == [sys.executable, "-m", "dvc"] else cmd))
        if not dry_run:
            subprocess.run(cmd, check=True)
    return commands


def experiment_revision(name: str) -> str | None:
    """The git commit of the newest DVC experiment called ``name`` (experiments live under ``refs/exps``)."""
    out = subprocess.run(["git", "for-each-ref", "--sort=-committerdate", "--format=%(refname) %(objectname)",
                          "refs/exps"], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        ref, sha = line.split()
        if ref.rsplit("/", 1)[-1] == name:
            return sha
    return None


def _fetch(rev: str, evaluation: Path, out: Path) -> str:
    """``dvc get`` the ``evaluation`` folder of revision ``rev`` as ``out``, replacing what a collection before
    left there; the error text, or "" when it worked. It is fetched beside ``out`` and renamed into place: ``dvc
    get -o`` into an existing folder puts the fetched one inside it, and an interrupted fetch leaves only the
    partial copy."""
    import shutil

    part = out.with_name(out.name + ".part")
    shutil.rmtree(part, ignore_errors=True)
    proc = subprocess.run([sys.executable, "-m", "dvc", "get", ".", str(evaluation), "--rev", rev,
                           "-o", str(part)], capture_output=True, text=True)
    if proc.returncode != 0:
        shutil.rmtree(part, ignore_errors=True)
        return proc.stderr.strip()[-200:]
    shutil.rmtree(out, ignore_errors=True)
    part.rename(out)
    return ""


def collect(names: list[str]) -> list[Path]:
    """Fetch each finished ablation experiment's evaluation into ``outputs/results/ablations/<name>``, and the
    base's (HEAD, the ``table1`` results) once per group, labelled with the group's base value."""
    from genima.fileio import read_json, write_json

    fetched = []
    chosen = find(names)
    for a in chosen:
        rev = experiment_revision(a.name)
        if rev is None:
            log.warning(f"ablation '{a.name}': no experiment of that name yet (`genima ablations run`)")
            continue
        error = _fetch(rev, a.evaluation, COLLECTED / a.name)
        if error:
            log.warning(f"ablation '{a.name}': experiment {rev[:7]} has no evaluation {a.evaluation} to fetch "
                        f"({error})")
            continue
        fetched.append(COLLECTED / a.name)
    for group in sorted({a.group for a in chosen if COLLECTED / a.name in fetched}):
        evaluation = next(a.evaluation for a in chosen if a.group == group)
        base = Ablation(group, BASE_VALUES[group], ())
        error = _fetch("HEAD", evaluation, COLLECTED / base.name)
        if error:
            raise AblationError(f"the base's evaluation {evaluation} (HEAD) cannot be fetched: {error}")
        info_path = COLLECTED / base.name / "eval_info.json"
        info = read_json(info_path)
        write_json(info_path, {**info, "ablation": group, "ablation_value": base.value})
        fetched.append(COLLECTED / base.name)
    log.info(f"{len(fetched)} ablation evaluations in {COLLECTED}; `genima report --config {PROFILE} "
             f"results=[outputs/results/eval,{COLLECTED}]` draws Fig. 4")
    return fetched


def run_list(cfg: AblationsConfig) -> int:
    for a in find(cfg.names):
        print(f"{a.name:<28} {a.target:<12} {' '.join(a.overrides)}")
    return 0


def run_run(cfg: AblationsConfig) -> int:
    run_all(cfg.names, jobs=cfg.jobs)
    print("done; `genima ablations collect`, then `genima report` draws Fig. 4")
    return 0


def run_queue(cfg: AblationsConfig) -> int:
    queue(cfg.names, cfg.dry_run)
    if not cfg.dry_run:
        print("queued; run them with `PYTHONPATH=src dvc queue start --jobs 2`, follow with `dvc queue status`, then "
              "`genima ablations collect`")
    return 0


def run_collect(cfg: AblationsConfig) -> int:
    return 0 if collect(cfg.names) else 1
