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
    yy = np.mgrid[0:size, 0:size][0]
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

    cams = [Camera(v, size, size, intrinsics_from_fovy(45, size, size), np.eye(4)).to_dict() for v in VIEW_ORDER]
    res: dict = {"source": source, "episodes": len(episodes), "steps": total_steps, "views": len(VIEW_ORDER),
                 "image_size": size, "reads": len(items)}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        # --- baseline: one np.savez_compressed per episode, read whole per access (npz cannot seek)
        t0 = time.perf_counter()
        paths = []
        for i, ep in enumerate(progress(episodes, desc="write npz")):
            p = tmp / "npz" / f"{i:06d}.npz"
            p.parent.mkdir(exist_ok=True)
            np.savez_compressed(p, **ep.arrays())
            paths.append(p)
        base_write = time.perf_counter() - t0
        t0 = time.perf_counter()
        for e, t, v in items:
            with np.load(paths[e]) as z:
                img = z["rgb"][t, v]
        base = {"bytes_per_step": sum(p.stat().st_size for p in paths) / total_steps,
                "write_steps_per_s": total_steps / base_write, "reads_per_s": len(items) / (time.perf_counter() - t0)}
        res["npz_baseline"] = base
        # --- ours, per compression level
        for level in cfg.store_compression_levels:
            info = DatasetInfo(kind="demos", fps=20, image_size=size, cameras=cams, compression_level=level)
            t0 = time.perf_counter()
            store = EpisodeStore.create(tmp / f"store{level}", info)
            for i, ep in enumerate(progress(episodes, desc=f"write store (zstd {level})")):
                store.write_episode(EpisodeKey("bench", i), ep)
            write_s = time.perf_counter() - t0
            readers = {}
            t0 = time.perf_counter()
            for e, t, v in items:
                if e not in readers:
                    readers[e] = store.open(EpisodeKey("bench", e))
                img = readers[e]["rgb"][t, v]
            read_s = time.perf_counter() - t0
            assert np.array_equal(img, episodes[items[-1][0]].rgb[items[-1][1], items[-1][2]])
            for r in readers.values():
                r.close()
            ours = {"bytes_per_step": store.size_bytes() / total_steps, "write_steps_per_s": total_steps / write_s,
                    "reads_per_s": len(items) / read_s}
            ours["ratios_vs_baseline"] = {k: ours[k] / base[k] for k in ("bytes_per_step", "write_steps_per_s",
                                                                          "reads_per_s")}
            res[f"ours_zstd{level}"] = ours
    path = save_results(cfg.out_dir, "store", res)
    rows = [("npz per episode (baseline)", f"{base['bytes_per_step'] / 1024:.1f}", f"{base['write_steps_per_s']:.0f}",
             f"{base['reads_per_s']:.1f}")]
    for level in cfg.store_compression_levels:
        o, r = res[f"ours_zstd{level}"], res[f"ours_zstd{level}"]["ratios_vs_baseline"]
        rows.append((f"genima store, zstd {level}", f"{o['bytes_per_step'] / 1024:.1f} ({r['bytes_per_step']:.2f}x)",
                     f"{o['write_steps_per_s']:.0f} ({r['write_steps_per_s']:.2f}x)",
                     f"{o['reads_per_s']:.0f} ({r['reads_per_s']:.0f}x)"))
    print_table(f"store benchmark ({source}, {len(episodes)} episodes, {total_steps} steps, "
                f"{len(VIEW_ORDER)} views at {size}px)", rows,
                ("format", "KiB per step", "write steps/s", "random (episode, step, view) reads/s"))
    print(f"\nresults: {path}")
    return 0
