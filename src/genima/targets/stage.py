"""``genima render demos=DIR out_dir=OUT``: target spheres for every step of every demonstration.

Writes one EpisodeStore per variant under ``OUT`` (``render.variants``), one output episode per demo episode
with the same key:

* ``diffusion`` (kind ``diffusion_pairs``): ``observation`` = tiled views at t, ``target`` = the same with the
  spheres of step ``tk = min(t+K, T-1)`` drawn on top (in the cameras of step t), ``sphere_uv`` (V, L, 2) =
  link positions of step tk projected into each view (pixels of the output size), ``sphere_visible`` (V, L) =
  in front of the camera with the centre inside the image (0 for links not drawn), ``target_gripper_open`` =
  the observed gripper state at tk (it picks the gripper sphere's colour); meta carries the ``prompt``
  (:func:`genima.targets.prompt.make_prompt`).
* ``susie`` (``susie_pairs``): the same, but ``target`` = the tiled observation at ``min(t+K, T-1)``.
* ``controller`` (``controller_samples``): ``views`` = spheres over random backgrounds (paper Fig. 3), joint
  state and actions; ``controller_full_context``: spheres over the real observation; ``controller_rgb``: the
  plain observation (baselines).

With ``calibration=FILE`` (a real rig, :mod:`genima.rig.calibration`) the cameras come from that file and the link
poses, where the demos hold none, from their joints through its kinematic model (a mounted camera's pose too),
so recorded demonstrations (kind ``recorded_demos``: images, joints, gripper, actions) are enough.

Episodes run in parallel worker processes (one BLAS/torch thread each), each output episode is written
atomically, an episode is skipped when every variant already holds it (resume), and results do not depend
on the number of workers (backgrounds come from ``seed`` + episode + step).
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from genima.camera import Camera, step_cameras
from genima.config import save_resolved_config, to_dict
from genima.constants import LINK_NAMES, NUM_JOINTS, VIEW_ORDER
from genima.data.schema import DatasetInfo, EpisodeKey, SchemaError
from genima.data.store import EpisodeStore, remove_leftovers
from genima.errors import GenimaError
from genima.identity import CODE_KEY, check_same_run, code_identity
from genima.log import get_logger
from genima.rig.calibration import Rig, load_calibration
from genima.rig.recording import RECORDED_KIND
from genima.seeding import rng
from genima.targets.backgrounds import BackgroundSource, FramePool
from genima.targets.compose import background_rng, composite, spheres_over_backgrounds
from genima.targets.config import VARIANTS, RenderConfig
from genima.targets.prompt import PROMPT_VERSION, make_prompt
from genima.targets.renderer import Frame, SphereRenderer, make_renderer
from genima.targets.spheres import project_links
from genima.targets.tiling import check_order, resize_views, tile
from genima.workers import run_jobs

log = get_logger("genima.render")

#: Dataset kind of each output variant.
KINDS: dict[str, str] = {"diffusion": "diffusion_pairs", "susie": "susie_pairs",
                         "controller": "controller_samples", "controller_full_context": "controller_samples",
                         "controller_rgb": "controller_samples"}
#: Settings that may differ between a run and its resume without changing the outputs.
_RESUME_FREE = ("workers", "variants", "demos", "out_dir")
#: Frames rendered per batch (the fast renderer vectorises over a batch).
FRAMES_PER_BATCH = 16


class RenderError(GenimaError):
    """Bad input or settings of ``genima render``; names the dataset, episode or key."""


# --- input -------------------------------------------------------------------------------------------------
def open_demos(path: str | Path, rig: Rig | None = None) -> EpisodeStore:
    """Open a ``demos`` dataset (or, with a ``rig``, a ``recorded_demos`` one), refusing another kind, view order,
    link set or camera list."""
    try:
        store = EpisodeStore(path)
    except ValueError as exc:  # view order (constants.check_view_order) or schema
        raise RenderError(str(exc)) from None
    src = str(Path(path) / "dataset.json")
    kinds = ("demos", RECORDED_KIND) if rig is not None else ("demos",)
    if store.info.kind == RECORDED_KIND and rig is None:
        raise RenderError(f"{src}: a recording ({RECORDED_KIND}) has no cameras or link poses; give the rig's "
                          "calibration file: `genima render calibration=FILE`")
    if store.info.kind not in kinds:
        raise RenderError(f"{src}: kind is {store.info.kind!r}; `genima render` needs a 'demos' dataset "
                          f"(written by `genima collect`){' or a recording' if rig is not None else ''}")
    check_order(store.info.view_order, src)
    if tuple(store.info.link_names) != LINK_NAMES:
        raise RenderError(f"{src}: link_names {store.info.link_names} != {list(LINK_NAMES)}")
    if rig is not None:  # the cameras are the calibration's
        return store
    names = [c.get("name") for c in store.info.cameras]
    if names != list(VIEW_ORDER):
        raise RenderError(f"{src}: cameras {names} do not match the view order {list(VIEW_ORDER)}")
    return store


_DEMO_ARRAYS = {"rgb": 5, "joint_positions": 2, "gripper_open": 1, "actions": 2, "link_poses": 4,
                "camera_extrinsics": 4, "camera_intrinsics": 3}


#: What a rig's calibration file stands in for: the demos may leave them out (``link_poses`` follow from the joints).
_RIG_ARRAYS = ("link_poses", "camera_extrinsics", "camera_intrinsics")


def check_demo_episode(store: EpisodeStore, key: EpisodeKey, rig: Rig | None = None) -> int:
    """Cheap structural check of one demo episode (opens it, reads no images); returns its step count."""
    where = f"{store.root}: episode {key} ({store.path(key)})"
    try:
        with store.open(key) as r:
            missing = [n for n in _DEMO_ARRAYS if n not in r and (rig is None or n not in _RIG_ARRAYS)]
            if missing:
                raise RenderError(f"{where}: missing arrays {missing}")
            T, V = r.num_steps, len(VIEW_ORDER)
            height, width = rig.image_size if rig is not None else (None, None)
            expect = {"rgb": (T, V, height, width, 3), "joint_positions": (T, NUM_JOINTS), "gripper_open": (T,),
                      "actions": (T, NUM_JOINTS + 1), "link_poses": (T, len(LINK_NAMES), 4, 4),
                      "camera_extrinsics": (T, V, 4, 4), "camera_intrinsics": (V, 3, 3)}
            if rig is not None:  # the rig's cameras stand in for recorded ones; recorded link poses are used
                expect = {k: v for k, v in expect.items() if k in r and k not in _RIG_ARRAYS[1:]}
            for name, shape in expect.items():
                got = r[name].shape
                if len(got) != len(shape) or any(e is not None and e != g for e, g in zip(shape, got, strict=True)):
                    of = f" (views of {width}x{height} px, as {rig.source} says)" if name == "rgb" and rig else ""
                    raise RenderError(f"{where}: array '{name}' has shape {got}, expected {shape}{of}")
            for k in ("task", "goal"):
                if k not in r.meta:
                    raise RenderError(f"{where}: metadata has no '{k}'")
            if T < 1:
                raise RenderError(f"{where}: no steps")
            return T
    except (OSError, KeyError) as exc:
        raise RenderError(f"{where}: unreadable ({exc})") from None


def build_frame_pool(store: EpisodeStore, keys: list[EpisodeKey], n: int, seed: int) -> FramePool:
    """``n`` frames (episode, step, view) of the demos, drawn from ``seed``, for the ``frames`` backgrounds."""
    pool = FramePool()
    if n <= 0 or len(keys) < 2:
        return pool
    g = rng(seed, "frame_pool")
    for _ in range(n):
        key = keys[int(g.integers(0, len(keys)))]
        with store.open(key) as r:
            t = int(g.integers(0, r.num_steps))
            v = int(g.integers(0, len(VIEW_ORDER)))
            pool.frames.append(np.asarray(r["rgb"][t, v]))
        pool.episodes.append(str(key))
    return pool


# --- output datasets ---------------------------------------------------------------------------------------
def _render_settings(cfg: RenderConfig) -> dict[str, Any]:
    """What identifies a render output (every setting except :data:`_RESUME_FREE`)."""
    d = to_dict(cfg)
    return {k: v for k, v in d.items() if k not in _RESUME_FREE}


def demos_identity(demos: EpisodeStore) -> dict[str, Any]:
    """What identifies a demonstrations store whatever its path: the collection's seeds and settings."""
    return {"collect": demos.info.extra.get("collect") or {k: demos.info.extra.get(k) for k in ("seed", "split")},
            "image_size": demos.info.image_size}


def open_outputs(cfg: RenderConfig, demos: EpisodeStore, rig: Rig | None = None) -> dict[str, EpisodeStore]:
    """Create (or reopen for resuming) the output dataset of each variant; refuse other settings."""
    s = cfg.view_size
    nominal = rig.nominal_cameras() if rig is not None else [Camera.from_dict(c) for c in demos.info.cameras]
    cameras = [c.resized(s, s).to_dict() for c in nominal]
    stores = {}
    settings = {**_render_settings(cfg), "demos": demos_identity(demos), CODE_KEY: code_identity("render")}
    for variant in cfg.variants:
        root = Path(cfg.out_dir) / variant
        extra = {"variant": variant, "K": cfg.K, "view_size": s, "tiled": cfg.tiled,
                 "spheres": to_dict(cfg.spheres), "view_order": list(VIEW_ORDER), "source": str(demos.root),
                 "render": to_dict(cfg), "settings": settings, "prompt_version": PROMPT_VERSION}
        info = DatasetInfo(kind=KINDS[variant], fps=demos.info.fps, image_size=s, cameras=cameras, extra=extra)
        if (root / "dataset.json").is_file():
            store = EpisodeStore.create(root, info)
            if not check_same_run(root, store.info.extra.get("settings", {}), extra["settings"], "renderings"):
                store = EpisodeStore.create(root, info)
            remove_leftovers(root)
        else:
            store = EpisodeStore.create(root, info)
        stores[variant] = store
    return stores


# --- one episode -------------------------------------------------------------------------------------------
def episode_geometry(arrays: dict[str, np.ndarray], view_size: int,
                     rig: Rig | None) -> tuple[np.ndarray, Callable[[int], list[Camera]]]:
    """Link poses (T, L, 4, 4) of an episode and its cameras at step t (at ``view_size``): as recorded, or from
    the rig (its cameras, the recorded link poses or else the joints' through its kinematic model)."""
    if rig is None:
        intr, extr, size = arrays["camera_intrinsics"], arrays["camera_extrinsics"], arrays["rgb"].shape[2]
        return arrays["link_poses"], lambda t: step_cameras(intr, extr[t], size, view_size)
    joints = arrays["joint_positions"]
    poses = arrays["link_poses"] if "link_poses" in arrays else rig.link_poses(joints)
    extr = rig.extrinsics(joints)
    return poses, lambda t: rig.step_cameras(extr[t], view_size)


@functools.lru_cache(maxsize=4)
def _rig(path: str) -> Rig:
    return load_calibration(path)


def render_episode(key: EpisodeKey, cfg: RenderConfig, pool: FramePool, renderer: SphereRenderer) -> int:
    """Render every variant of one episode; all or nothing (an error discards this episode's outputs)."""
    demos = EpisodeStore(cfg.demos)
    where = f"{demos.root}: episode {key} ({demos.path(key)})"
    try:
        meta, arrays = demos.read(key)
    except (OSError, KeyError, SchemaError) as exc:
        raise RenderError(f"{where}: cannot be read ({exc})") from None
    rgb = arrays["rgb"]
    T, s, K = rgb.shape[0], cfg.view_size, cfg.K
    obs = resize_views(rgb, s)  # (T, V, s, s, 3)
    target_step = np.minimum(np.arange(T) + K, T - 1)
    link_poses, cameras = episode_geometry(arrays, s, _rig(cfg.calibration) if cfg.calibration else None)
    grip = arrays["gripper_open"].astype(np.uint8)
    prompt = make_prompt(meta["task"], meta["goal"])
    out_meta = {k: meta[k] for k in ("task", "variation", "goal", "seed", "success", "fps") if k in meta}
    out_meta.update(source_episode=str(key), K=K)
    source = BackgroundSource(cfg.backgrounds, pool)
    stores = {v: EpisodeStore(Path(cfg.out_dir) / v) for v in cfg.variants}
    layout = tile if cfg.tiled else (lambda views: views)
    drawn_links = np.array([link in cfg.spheres.links for link in LINK_NAMES], dtype=np.uint8)
    writers = {v: st.writer(key, {**out_meta, "prompt": prompt} if v in ("diffusion", "susie") else out_meta)
               for v, st in stores.items()}
    try:
        for start in range(0, T, FRAMES_PER_BATCH):
            steps = range(start, min(T, start + FRAMES_PER_BATCH))
            cams = {t: cameras(t) for t in steps}
            frames = [Frame(cams[t], link_poses[target_step[t]], bool(grip[target_step[t]])) for t in steps]
            images = renderer.render_frames(frames)
            for t, img in zip(steps, images, strict=True):
                tk = int(target_step[t])
                with_spheres = composite(img.rgba, obs[t])
                uv, vis = zip(*(project_links(c, link_poses[tk]) for c in cams[t]), strict=True)
                pairs = {"sphere_uv": np.stack(uv), "sphere_visible": np.stack(vis) * drawn_links,
                         "target_gripper_open": grip[tk]}
                state = {"joint_positions": arrays["joint_positions"][t], "gripper_open": grip[t],
                         "actions": arrays["actions"][t]}
                for v, w in writers.items():
                    if v == "diffusion":
                        w.append(observation=layout(obs[t]), target=layout(with_spheres), **pairs)
                    elif v == "susie":
                        w.append(observation=layout(obs[t]), target=layout(obs[tk]), **pairs)
                    elif v == "controller":
                        views = spheres_over_backgrounds(img.rgba, background_rng(cfg.seed, str(key), t), source,
                                                         exclude=str(key))
                        w.append(views=views, **state)
                    elif v == "controller_full_context":
                        w.append(views=with_spheres, **state)
                    else:
                        w.append(views=obs[t], **state)
    except BaseException:
        for w in writers.values():
            w.abort()
        raise
    for w in writers.values():
        w.commit()
    return T


def _warm_up_frame() -> tuple[list[Camera], np.ndarray, bool]:
    from genima.targets.synthetic import arm_poses, rig_cameras

    poses = arm_poses(0.0)
    return rig_cameras(16, poses[-1]), poses, True


class RenderWorker:
    """Renders episodes in one process (a worker of :func:`genima.workers.run_jobs`); one renderer."""

    def __init__(self, cfg: RenderConfig, pool: FramePool):
        self.cfg, self.pool = cfg, pool
        self.renderer: SphereRenderer | None = None

    def __call__(self, key: EpisodeKey) -> int:
        if self.renderer is None:
            self.renderer = make_renderer(self.cfg.renderer, self.cfg.spheres)
        return render_episode(key, self.cfg, self.pool, self.renderer)

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


# --- the stage ---------------------------------------------------------------------------------------------
def run(cfg: RenderConfig) -> int:
    bad = [v for v in cfg.variants if v not in VARIANTS]
    if bad or not cfg.variants:
        raise RenderError(f"render.variants: {cfg.variants} must be a non-empty subset of {list(VARIANTS)}")
    rig = _rig(cfg.calibration) if cfg.calibration else None
    demos = open_demos(cfg.demos, rig)
    keys = demos.keys()
    if not keys:
        raise RenderError(f"{demos.root}: no episodes to render")
    steps = {k: check_demo_episode(demos, k, rig) for k in keys}
    BackgroundSource(cfg.backgrounds)  # validates the folder before any output is written
    stores = open_outputs(cfg, demos, rig)
    save_resolved_config(cfg, cfg.out_dir)
    todo = [k for k in keys if not all(k in st for st in stores.values())]
    if len(todo) < len(keys):
        log.info("resuming: %d of %d episodes already rendered", len(keys) - len(todo), len(keys))
    if not todo:
        return 0
    needs_pool = "controller" in cfg.variants and "frames" in cfg.backgrounds.kinds and not cfg.backgrounds.folder
    pool = build_frame_pool(demos, keys, cfg.backgrounds.frame_pool, cfg.seed) if needs_pool else FramePool()
    t0 = time.perf_counter()
    total = sum(steps[k] for k in todo)
    workers = min(cfg.workers, len(todo))
    # fast renderer: fork, workers start in milliseconds instead of re-importing the package (seconds); safe as
    # the workers run no GL/OpenMP/torch ops. pyrender: spawn, a forked GL context deadlocks.
    fork = workers > 1 and cfg.renderer == "fast" and "fork" in mp.get_all_start_methods()
    if fork:  # compile (or load) the numba kernel once here, so the forked workers inherit it
        make_renderer("fast", cfg.spheres).render(*_warm_up_frame())
    try:
        run_jobs(todo, functools.partial(RenderWorker, cfg, pool), workers if workers > 1 else 0,
                 lambda key, n, attempts: None, desc="render", unit="step", weight=lambda key, n: n, total=total,
                 start_method="fork" if fork else "spawn")
    except BaseException:
        for st in stores.values():  # temporaries of workers stopped mid-episode
            remove_leftovers(st.root)
        raise
    dt = time.perf_counter() - t0
    log.info("rendered %d episodes, %d steps in %.1f s (%.1f steps/s) into %s", len(todo), total, dt,
             total / max(dt, 1e-9), cfg.out_dir)
    return 0
