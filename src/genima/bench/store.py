"""``genima bench store``: our episode store against one compressed ``.npz`` per episode, in the same run.

Measures bytes per step on disk (4 views), write steps/s, and random single (episode, step, view) reads/s.
The baseline reads the way an ``.npz`` must be read: the whole image array of the episode per access.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from genima.bench.common import print_table, save_results
from genima.bench.config import BenchConfig
from genima.camera import Camera, intrinsics_from_fovy
from genima.constants import VIEW_ORDER
from genima.data.schema import DatasetInfo, Episode, EpisodeKey
from genima.data.store import EpisodeStore
from genima.log import get_logger, progress

log = get_logger(__name__)


def synthetic_frames(steps: int, size: int, seed: int) -> np.ndarray:
    """Render-like frames: flat shaded regions, gradients, moving boxes, mild sensor noise."""
    rng = np.random.default_rng(seed)
    V = len(VIEW_ORDER)
    yy, xx = np.mgrid[0:size, 0:size]
    base = np.zeros((V, size, size, 3), np.float32)
    for v in range(V):
        base[v] = rng.uniform(60, 200, 3) * (0.6 + 0.4 * (yy / size))[..., None]
        base[v, size // 2:] = rng.uniform(80, 160, 3)  # table
    frames = np.repeat(base[None], steps, axis=0)
    for t in range(steps):
        for v in range(V):
            x0 = int((t * 3 + v * 17) % (size - size // 4))
            frames[t, v, size // 3: size // 3 + size // 5, x0: x0 + size // 4] = rng.uniform(0, 255, 3)
    frames += rng.normal(0, 1.5, frames.shape)
    return np.clip(frames, 0, 255).astype(np.uint8)


def _frames_from(data: str, episodes: int, steps: int) -> list[np.ndarray]:
    store = EpisodeStore(data)
    out = []
    for key in store.keys()[:episodes]:
        with store.open(key) as r:
            out.append(r["rgb"][: min(steps, r.num_steps)])
    return out


def _episode(rgb: np.ndarray, seed: int) -> Episode:
    T, V, S = rgb.shape[0], rgb.shape[1], rgb.shape[2]
    rng = np.random.default_rng(seed)
    return Episode(task="bench", variation=0, goal="bench", seed=seed, success=True, fps=20, rgb=rgb,
                   joint_positions=rng.normal(size=(T, 7)), gripper_open=np.ones(T, np.uint8),
                   actions=rng.normal(size=(T, 8)), link_poses=np.tile(np.eye(4), (T, 4, 1, 1)),
                   camera_extrinsics=np.tile(np.eye(4), (T, V, 1, 1)),
                   camera_intrinsics=np.stack([intrinsics_from_fovy(45, S, S)] * V))


def run(cfg: BenchConfig) -> int:
    if cfg.store_data:
        frames = _frames_from(cfg.store_data, cfg.store_episodes, cfg.store_steps)
        source = cfg.store_data
    else:
        frames = [synthetic_frames(cfg.store_steps, cfg.store_image_size, s) for s in range(cfg.store_episodes)]
        source = "synthetic"
    episodes = [_episode(f, i) for i, f in enumerate(frames)]
    total_steps = sum(e.num_steps for e in episodes)
    size = episodes[0].rgb.shape[2]
    rng = np.random.default_rng(0)
    items = [(int(rng.integers(len(episodes))), 0, int(rng.integers(len(VIEW_ORDER)))) for _ in range(cfg.store_reads)]
    items = [(e, int(rng.integers(episodes[e].num_steps)), v) for e, _, v in items]

    with tempfile.TemporaryDirectory(dir=cfg.out_dir if Path(cfg.out_dir).exists() else None) as tmp:
        tmp = Path(tmp)
        # --- ours
        cams = [Camera(v, size, size, intrinsics_from_fovy(45, size, size), np.eye(4)).to_dict() for v in VIEW_ORDER]
        t0 = time.perf_counter()
        store = EpisodeStore.create(tmp / "store", DatasetInfo(kind="demos", fps=20, image_size=size, cameras=cams))
        for i, ep in enumerate(progress(episodes, desc="write store")):
            store.write_episode(EpisodeKey("bench", i), ep)
        ours_write = time.perf_counter() - t0
        ours_bytes = store.size_bytes()
        readers = {}
        t0 = time.perf_counter()
        for e, t, v in items:
            if e not in readers:
                readers[e] = store.open(EpisodeKey("bench", e))
            img = readers[e]["rgb"][t, v]
        ours_read = time.perf_counter() - t0
        assert np.array_equal(img, episodes[items[-1][0]].rgb[items[-1][1], items[-1][2]])
        for r in readers.values():
            r.close()
        # --- baseline: one np.savez_compressed per episode
        t0 = time.perf_counter()
        paths = []
        for i, ep in enumerate(progress(episodes, desc="write npz")):
            p = tmp / "npz" / f"{i:06d}.npz"
            p.parent.mkdir(exist_ok=True)
            np.savez_compressed(p, **ep.arrays())
            paths.append(p)
        base_write = time.perf_counter() - t0
        base_bytes = sum(p.stat().st_size for p in paths)
        t0 = time.perf_counter()
        for e, t, v in items:
            with np.load(paths[e]) as z:
                img = z["rgb"][t, v]
        base_read = time.perf_counter() - t0

    res = {
        "source": source, "episodes": len(episodes), "steps": total_steps, "views": len(VIEW_ORDER),
        "image_size": size, "reads": len(items),
        "ours": {"bytes_per_step": ours_bytes / total_steps, "write_steps_per_s": total_steps / ours_write,
                 "reads_per_s": len(items) / ours_read},
        "npz_baseline": {"bytes_per_step": base_bytes / total_steps, "write_steps_per_s": total_steps / base_write,
                         "reads_per_s": len(items) / base_read},
    }
    res["ratios"] = {
        "size_vs_baseline": res["ours"]["bytes_per_step"] / res["npz_baseline"]["bytes_per_step"],
        "write_speed_vs_baseline": res["ours"]["write_steps_per_s"] / res["npz_baseline"]["write_steps_per_s"],
        "read_speed_vs_baseline": res["ours"]["reads_per_s"] / res["npz_baseline"]["reads_per_s"],
    }
    path = save_results(cfg.out_dir, "store", res)
    o, b, r = res["ours"], res["npz_baseline"], res["ratios"]
    print_table(f"store benchmark ({source}, {len(episodes)} episodes x {total_steps // len(episodes)} steps, "
                f"{len(VIEW_ORDER)} views at {size}px)",
                [("KiB per step", f"{o['bytes_per_step'] / 1024:.1f}", f"{b['bytes_per_step'] / 1024:.1f}",
                  f"{r['size_vs_baseline']:.2f}x"),
                 ("write steps/s", f"{o['write_steps_per_s']:.1f}", f"{b['write_steps_per_s']:.1f}",
                  f"{r['write_speed_vs_baseline']:.2f}x"),
                 ("random (ep, step, view) reads/s", f"{o['reads_per_s']:.0f}", f"{b['reads_per_s']:.1f}",
                  f"{r['read_speed_vs_baseline']:.1f}x")],
                ("metric", "genima store (HDF5+Zstd)", "npz per episode", "ratio"))
    print(f"\nresults: {path}")
    return 0
