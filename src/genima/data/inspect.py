"""``genima data validate PATH`` and ``genima data info PATH``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from genima.data.schema import SchemaError, demo_arrays
from genima.data.store import EpisodeStore, leftover_temporaries
from genima.log import progress


@dataclass
class Problem:
    where: str  # file (and episode) the problem is in
    what: str

    def __str__(self) -> str:
        return f"{self.where}: {self.what}"


def validate_dataset(root: str | Path, read_data: bool = True) -> tuple[list[Problem], list[str]]:
    """Check a dataset; return (problems, warnings). ``read_data`` decompresses every chunk, so Fletcher-32
    checksums catch corrupted bytes."""
    root = Path(root)
    try:
        store = EpisodeStore(root)
    except (FileNotFoundError, SchemaError, ValueError) as exc:
        return [Problem(str(root), str(exc))], []
    info = store.info
    expected = demo_arrays(len(info.view_order), info.image_size, len(info.link_names)) if info.kind == "demos" else {}
    problems: list[Problem] = []
    warnings = [f"{p}: leftover temporary file of an interrupted writer (safe to delete)"
                for p in leftover_temporaries(root)]
    keys = store.keys()
    if not keys:
        warnings.append(f"{root}: no episodes")
    for key in progress(keys, desc="validate", unit="episode"):
        where = f"{store.path(key)} (episode {key})"
        try:
            with store.open(key) as r:
                names = r.names()
                for name, spec in expected.items():
                    if name not in names:
                        problems.append(Problem(where, f"missing array '{name}'"))
                        continue
                    ds = r[name]
                    trailing = ds.shape[1:] if spec.per_step else ds.shape
                    if str(ds.dtype) != spec.dtype or tuple(trailing) != spec.shape:
                        problems.append(Problem(where, f"array '{name}' is {ds.dtype}{list(ds.shape)}, expected "
                                                       f"{spec.dtype} {'(T, ' if spec.per_step else '('}"
                                                       f"{', '.join(map(str, spec.shape))})"))
                for name in names:
                    ds = r[name]
                    if ds.attrs.get("per_step", True) and ds.shape[0] != r.num_steps:
                        problems.append(Problem(where, f"array '{name}' has {ds.shape[0]} steps, episode has "
                                                       f"{r.num_steps}"))
                    if read_data:
                        data = ds[()]
                        if data.dtype.kind == "f" and not np.isfinite(data).all():
                            problems.append(Problem(where, f"array '{name}' contains NaN or infinity"))
                if info.kind == "demos":
                    missing = [k for k in ("task", "goal", "seed", "success") if k not in r.meta]
                    if missing:
                        problems.append(Problem(where, f"metadata lacks {missing}"))
                    elif r.meta["task"] != key.task:
                        problems.append(Problem(where, f"metadata task {r.meta['task']!r} != folder {key.task!r}"))
        except SchemaError as exc:
            problems.append(Problem(where, str(exc).split(": ", 1)[-1]))
        except OSError as exc:  # h5py raises OSError for checksum / decompression failures
            problems.append(Problem(where, f"unreadable data, corrupted ({str(exc).splitlines()[0]})"))
    return problems, warnings


def validate_command(path: str) -> int:
    problems, warnings = validate_dataset(path)
    for w in warnings:
        print(f"warning: {w}")
    for p in problems:
        print(f"error: {p}")
    if problems:
        print(f"{path}: INVALID ({len(problems)} problem(s))")
        return 1
    store = EpisodeStore(path)
    print(f"{path}: OK ({len(store)} episodes, kind {store.info.kind}, schema v{store.info.schema_version})")
    return 0


def dataset_summary(root: str | Path) -> dict:
    store = EpisodeStore(root)
    tasks: dict[str, dict] = {}
    for key in store:
        with store.open(key) as r:
            t = tasks.setdefault(key.task, {"episodes": 0, "steps": 0, "successes": 0})
            t["episodes"] += 1
            t["steps"] += r.num_steps
            t["successes"] += int(bool(r.meta.get("success", False)))
    return {"path": str(root), "kind": store.info.kind, "schema_version": store.info.schema_version,
            "fps": store.info.fps, "image_size": store.info.image_size, "view_order": store.info.view_order,
            "cameras": store.info.cameras, "tasks": tasks, "size_bytes": store.size_bytes(), "extra": store.info.extra}


def _human(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024:
            return f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"


def info_command(path: str) -> int:
    s = dataset_summary(path)
    total_eps = sum(t["episodes"] for t in s["tasks"].values())
    total_steps = sum(t["steps"] for t in s["tasks"].values())
    print(f"dataset   {s['path']}")
    print(f"kind      {s['kind']} (schema v{s['schema_version']}), {s['fps']} fps, views {s['view_order']}")
    print(f"size      {_human(s['size_bytes'])} on disk, {_human(s['size_bytes'] / max(total_steps, 1))} per step")
    print(f"{'task':<32} {'episodes':>8} {'steps':>8} {'mean len':>8}")
    for task, t in s["tasks"].items():
        print(f"{task:<32} {t['episodes']:>8} {t['steps']:>8} {t['steps'] / t['episodes']:>8.1f}")
    print(f"{'total':<32} {total_eps:>8} {total_steps:>8}")
    if s["cameras"]:
        print("cameras")
        for cam in s["cameras"]:
            K = np.array(cam["K"])
            fovy = np.rad2deg(2 * np.arctan(cam["height"] / (2 * K[1, 1])))
            pos = np.array(cam["T_world_from_camera"])[:3, 3]
            print(f"  {cam['name']:<16} {cam['width']}x{cam['height']}  fovy {fovy:.1f} deg  "
                  f"position [{pos[0]:.2f} {pos[1]:.2f} {pos[2]:.2f}]")
    return 0
