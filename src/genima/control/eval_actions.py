"""``genima eval actions checkpoint=DIR out_dir=OUT``: how far a controller's action chunks are from the
demonstrations', open loop, on the episodes its training held out.

For frames spread evenly over those episodes, the controller predicts a chunk from the recorded observation and
is scored against the recorded actions that follow: the mean absolute joint error (radians) of the first action
and over the chunk, and the share of gripper commands it gets right. No simulator runs, so this separates a
controller that has not learned its data from one that fails closed loop (compounding error, a drawing it was
not trained on). The held-out episodes are those of the training's own split (``val_fraction`` and the seed of
its ``config.yaml``).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from genima.config import save_resolved_config
from genima.constants import NUM_JOINTS
from genima.control.config import EvalActionsConfig
from genima.control.dataset import open_controller_store
from genima.control.policy import Controller, locate
from genima.control.train import controller_store_path, split_episodes
from genima.data.schema import EpisodeKey, SchemaError
from genima.data.spread import spread
from genima.fileio import write_json
from genima.log import get_logger, progress

log = get_logger(__name__)


def training_config(checkpoint: Path) -> dict:
    """The resolved config the checkpoint's training wrote beside it (``<out_dir>/config.yaml``)."""
    for folder in (checkpoint, *checkpoint.parents[:3]):
        if (folder / "config.yaml").is_file() and (folder / "checkpoints").is_dir():
            return OmegaConf.to_container(OmegaConf.load(folder / "config.yaml"))
    raise SchemaError(f"{checkpoint}: no training config.yaml beside it (written by `genima train controller`)")


def run(cfg: EvalActionsConfig) -> int:
    checkpoint = locate(cfg.checkpoint)
    controller = Controller.load(checkpoint)
    trained = training_config(Path(cfg.checkpoint))
    store = open_controller_store(controller_store_path(cfg.data or trained["data"], controller.inputs))
    raw_store = (open_controller_store(controller_store_path(trained.get("raw_data") or cfg.data or trained["data"],
                                                             "rgb")) if controller.raw_view_order else None)
    _, held_out = split_episodes(store.keys(), float(trained["val_fraction"]), int(trained["trainer"]["seed"]))
    if not held_out:
        raise SchemaError(f"{store.root}: the training held out no episodes (val_fraction "
                          f"{trained['val_fraction']}): nothing to score open loop")
    frames = []
    for key in held_out:
        with store.open(key) as r:
            frames += [(key, t) for t in range(len(r["actions"]))]
    frames = spread(frames, cfg.max_frames)
    first, chunk, gripper, per_task = [], [], [], {}
    K = controller.chunk_size
    shown = progress(total=len(frames), desc="eval actions", unit="frame")
    chosen: dict[EpisodeKey, list[int]] = {}
    for key, t in frames:
        chosen.setdefault(key, []).append(t)
    for key, steps in chosen.items():  # each episode's file opened once, for all its chosen frames
        with store.open(key) as r, (raw_store.open(key) if raw_store else contextlib.nullcontext()) as raw:
            views, joints, grip = r["views"], np.asarray(r["joint_positions"][()]), np.asarray(r["gripper_open"][()])
            recorded, goal = np.asarray(r["actions"][()], np.float64), str(r.meta["goal"])
            for t in steps:
                actions = recorded[t:t + K]
                observation = np.asarray(raw["views"][t]) if raw is not None else None
                predicted = controller.predict(np.asarray(views[t]), joints[t], float(grip[t]), goal,
                                               observation=observation)[:len(actions)]
                err = np.abs(predicted[:, :NUM_JOINTS] - actions[:, :NUM_JOINTS]).mean(axis=1)
                first.append(err[0])
                chunk.append(err.mean())
                gripper.append(float((predicted[:, NUM_JOINTS] == (actions[:, NUM_JOINTS] >= 0.5)).mean()))
                per_task.setdefault(key.task, []).append(err.mean())
                shown.update(1)
    shown.close()
    summary = {
        "checkpoint": str(checkpoint), "backend": controller.backend, "inputs": controller.inputs,
        "chunk_size": K, "episodes": len(held_out), "frames": len(frames),
        "joint_error_rad": {"first_action_mean": float(np.mean(first)), "first_action_median": float(np.median(first)),
                            "chunk_mean": float(np.mean(chunk))},
        "gripper_accuracy": float(np.mean(gripper)),
        "per_task_chunk_error_rad": {task: float(np.mean(v)) for task, v in sorted(per_task.items())},
    }
    out = Path(cfg.out_dir)
    save_resolved_config(cfg, out)
    write_json(out / "action_error.json", summary)
    log.info(f"eval actions: {controller.backend} ({controller.inputs}), {len(frames)} frames of {len(held_out)} "
             f"held-out episodes: joint error {summary['joint_error_rad']['chunk_mean']:.3f} rad over the chunk "
             f"({summary['joint_error_rad']['first_action_mean']:.3f} at the first action), gripper "
             f"{100 * summary['gripper_accuracy']:.1f} % -> {out / 'action_error.json'}")
    return 0
