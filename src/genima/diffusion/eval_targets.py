"""``genima eval targets data=RENDER_OUT checkpoint=DIR out_dir=OUT``: target accuracy on held-out frames.

Generates targets for frames spread over the chosen episodes (by default the episodes the checkpoint held out
of training, recorded in it), scores them with :class:`genima.targets.accuracy.TargetAccuracy` and writes
``OUT/target_accuracy.json`` (pooled, per link, per view, per view and link) and ``OUT/samples.png``.

With ``fit=true`` (the default) each frame's drawings are also read back as one arm configuration, as the
geometric agent reads them (:class:`genima.targets.readout.TargetReader`), and its links are scored in
millimetres against the demonstration's target pose K steps ahead (``fit_error_mm``): an error in the world,
where a pixel error depends on the view and the distance. The cameras, joints and target poses come from the
demonstrations the targets were rendered from.
"""

from __future__ import annotations

import io
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image

from genima.config import save_resolved_config, to_dict
from genima.data.schema import EpisodeKey, SchemaError
from genima.data.store import EpisodeStore
from genima.diffusion.agent import DiffusionAgent, find_checkpoint, to_uint8
from genima.diffusion.config import EvalTargetsConfig
from genima.diffusion.data import DiffusionPairs, flatten_views, open_pairs, spread_frames
from genima.diffusion.module import as_views
from genima.fileio import write_bytes, write_json
from genima.log import get_logger, progress
from genima.targets.accuracy import TargetAccuracy
from genima.targets.detect import palette
from genima.targets.tiling import tile

log = get_logger(__name__)


class FitScore:
    """Millimetre errors of the arm configuration fitted to each frame's drawn spheres (see the module docstring)."""

    def __init__(self, demos: EpisodeStore, spheres: dict[str, Any], K: int, view_size: int):
        from genima.config import from_dict
        from genima.targets.config import SphereSpec
        from genima.targets.readout import TargetReader

        self.demos, self.K, self.view_size = demos, K, view_size
        self.reader = TargetReader(from_dict(SphereSpec, spheres, f"{demos.root} (spheres)"))
        self.errors_mm: list[np.ndarray] = []  # (L,) per frame, LINK_NAMES order
        self.residuals_px: list[float] = []

    def add(self, episode: str, step: int, drawn: np.ndarray, observed: np.ndarray) -> None:
        from genima.camera import step_cameras

        key = EpisodeKey.parse(episode)
        with self.demos.open(key) as r:
            q, grip = np.asarray(r["joint_positions"][step]), bool(r["gripper_open"][step])
            cams = step_cameras(np.asarray(r["camera_intrinsics"]), np.asarray(r["camera_extrinsics"][step]),
                                self.demos.info.image_size, self.view_size)
            target = np.asarray(r["link_poses"][min(step + self.K, r.num_steps - 1)])
        readout = self.reader.read(drawn, observed, cams, q, grip)
        fitted = self.reader.kinematics.link_poses(readout.joint_positions)
        self.errors_mm.append(1000.0 * np.linalg.norm(fitted[:, :3, 3] - target[:, :3, 3], axis=-1))
        self.residuals_px.append(float(readout.rms_px))

    def summary(self) -> dict[str, Any]:
        from genima.constants import LINK_NAMES

        err = np.stack(self.errors_mm) if self.errors_mm else np.zeros((0, len(LINK_NAMES)))

        def stats(x: np.ndarray) -> dict[str, float | None]:
            x = x[np.isfinite(x)]
            return ({"median": round(float(np.median(x)), 2), "mean": round(float(np.mean(x)), 2),
                     "p90": round(float(np.percentile(x, 90)), 2)} if len(x) else
                    {"median": None, "mean": None, "p90": None})

        res = np.asarray(self.residuals_px)
        per_link = {n: stats(err[:, i]) for i, n in enumerate(LINK_NAMES)}
        return {"fit_error_mm": {"gripper": per_link[LINK_NAMES[-1]], **per_link}, "fit_rms_px": stats(res)}


def evaluate_targets(agent: DiffusionAgent, dataset: DiffusionPairs, spheres: dict[str, Any], steps: int | None,
                     seed: int = 0, batch_size: int = 8, images: int = 0,
                     fit: FitScore | None = None) -> tuple[dict[str, Any], list[np.ndarray]]:
    """Score ``agent`` on every frame of ``dataset`` (and, with ``fit``, the configuration read off its drawings);
    returns the summary and up to ``images`` sample rows."""
    acc = TargetAccuracy(palette(spheres), spheres["links"])
    rows: list[np.ndarray] = []
    started = time.perf_counter()
    for b, start in enumerate(progress(range(0, len(dataset), batch_size), desc="eval targets", unit="batch")):
        items = [dataset[i] for i in range(start, min(start + batch_size, len(dataset)))]
        flat = flatten_views({"observation": torch.stack([it["observation"] for it in items]),
                              "target": torch.stack([it["target"] for it in items]),
                              "changed": torch.stack([it["changed"] for it in items]),
                              "prompt": [it["prompt"] for it in items]})
        obs, tgt = (to_uint8(flat[name]) for name in ("observation", "target"))
        gen = agent.draw_tiled(obs, flat["prompt"], steps=steps, seed=seed + b)
        gv, tv, ov = (as_views(x, len(items)) for x in (gen, tgt, obs))
        for i, it in enumerate(items):
            acc.add(gv[i], tv[i], ov[i], it["sphere_uv"].numpy(), it["sphere_visible"].numpy(),
                    it["target_gripper_open"])
            if fit is not None:
                fit.add(it["episode"], it["step"], gv[i], ov[i])
            if len(rows) < images:
                rows.append(np.concatenate([tile(ov[i]), tile(gv[i]), tile(tv[i])], axis=1))
    summary = {**acc.summary(), **(fit.summary() if fit is not None else {})}
    summary["seconds_per_frame"] = (time.perf_counter() - started) / max(1, len(dataset))
    return summary, rows


def run(cfg: EvalTargetsConfig) -> int:
    folder = find_checkpoint(cfg.checkpoint)
    agent = DiffusionAgent.load(folder)
    if agent.cfg.target != "spheres":
        raise SchemaError(f"{folder}: a '{agent.cfg.target}' checkpoint draws no spheres; target accuracy needs a "
                          "diffusion.target=spheres checkpoint")
    store = open_pairs(cfg.data, "spheres")
    if int(store.info.extra.get("view_size", 0)) != agent.view_size:
        raise SchemaError(f"{store.root}: view_size {store.info.extra.get('view_size')} but the checkpoint was "
                          f"trained at {agent.view_size}")
    if cfg.episodes == "held-out":
        keys = [EpisodeKey.parse(k) for k in agent.meta.get("held_out_episodes", [])]
        missing = [str(k) for k in keys if k not in store]
        if not keys or missing:
            raise SchemaError(f"{store.root}: the checkpoint's held-out episodes {missing or '(none)'} are not in this "
                              "dataset; use episodes=all for a separately rendered test set")
    else:
        keys = store.keys()
    full = DiffusionPairs(store, keys)
    dataset = DiffusionPairs(store, keys, frames=spread_frames(full, cfg.max_frames))
    spheres = store.info.extra.get("spheres") or agent.meta["spheres"]
    fit = None
    if cfg.fit:
        source = Path(str(store.info.extra.get("source", "")))
        if not (source / "dataset.json").is_file():
            raise SchemaError(f"{store.root}: fit=true needs the demonstrations these targets were rendered from, "
                              f"but its source {str(source) or '(none recorded)'} holds no dataset; fit=false "
                              "scores pixels only")
        fit = FitScore(EpisodeStore(source), spheres, int(store.info.extra["K"]), agent.view_size)
    summary, rows = evaluate_targets(agent, dataset, spheres, cfg.steps, cfg.seed, cfg.batch_size, cfg.images, fit)
    out = Path(cfg.out_dir)
    save_resolved_config(cfg, out)
    result = {"checkpoint": str(folder), "data": str(store.root), "episodes": [str(k) for k in keys],
              "steps": cfg.steps or agent.default_steps, "backend": agent.cfg.backend,
              "view_size": agent.view_size, "config": to_dict(cfg), **summary}
    write_json(out / "target_accuracy.json", result)
    if rows:
        buf = io.BytesIO()
        Image.fromarray(np.concatenate(rows, axis=0)).save(buf, format="PNG")
        write_bytes(out / "samples.png", buf.getvalue())
    c = summary["centre_error_px"]
    fitted = f", gripper {summary['fit_error_mm']['gripper']['median']} mm after the fit" if fit else ""
    log.info(f"eval targets: {summary['frames']} frames, median centre error {c['median']} px{fitted}, detection "
             f"{summary['detection_rate']}, gripper accuracy {summary['gripper_accuracy']} -> "
             f"{out / 'target_accuracy.json'}")
    return 0
