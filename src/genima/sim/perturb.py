"""Colosseum-style perturbations (paper §3.2), sampled per episode from the seed.

Each perturbation changes the compiled model in place (colours, materials, lights, camera poses, distractor
poses); :meth:`Physics.restore_model_defaults` undoes all of them at the next reset. The returned dict
(JSON-ready) describes what was sampled and is stored in each demo's ``extra["perturbation"]``.

* ``object_color``: every part (body) of the task objects gets a random colour.
* ``distractors``: 2-4 primitives of random shape size and colour on free table spots.
* ``lighting``: random brightness and colour of the lights, random key-light direction.
* ``table_texture``: one of the alternative table materials (checker, grey, dark, gradient).
* ``background``: one of the alternative wall materials and a random floor colour.
* ``camera_pose``: the fixed cameras move by up to 3 cm and turn by up to 3 degrees (the wrist camera stays).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from genima.errors import GenimaError
from genima.sim.config import PERTURBATIONS
from genima.sim.scene import BACKGROUND_MATERIALS, NUM_DISTRACTORS, TABLE_MATERIALS


class PerturbationError(GenimaError, ValueError):
    pass


def _object_color(env, rng) -> dict[str, Any]:
    m = env.physics.model
    geoms = [g for g in env.task.object_geoms(m) if m.geom_rgba[g, 3] > 0]
    bodies = sorted({int(m.geom_bodyid[g]) for g in geoms})
    colors = {b: rng.uniform(0.05, 0.95, 3) for b in bodies}  # one colour per part (drawer, lid, ...)
    for g in geoms:
        m.geom_rgba[g, :3] = colors[int(m.geom_bodyid[g])]
    return {"parts": len(bodies)}


def _distractors(env, rng) -> dict[str, Any]:
    m = env.physics.model
    n = int(rng.integers(2, NUM_DISTRACTORS + 1))
    task_xy = m.body_pos[m.body(env.task.root).id][:2]
    placed = []
    for i in range(n):
        for _ in range(100):
            xy = np.array([rng.uniform(0.3, 0.8), rng.uniform(-0.45, 0.45)])
            if np.linalg.norm(xy - task_xy) > 0.22 and all(np.linalg.norm(xy - p) > 0.1 for p in placed):
                break
        placed.append(xy)
        size = rng.uniform(0.015, 0.035)
        b = m.body(f"distractor{i}").id
        g = m.geom(f"distractor{i}_geom").id
        m.geom_size[g] = [size, size, size]
        m.body_pos[b] = [xy[0], xy[1], size]
        m.geom_rgba[g, :3] = rng.uniform(0.05, 0.95, 3)
    return {"count": n, "xy": np.round(placed, 3).tolist()}


def _lighting(env, rng) -> dict[str, Any]:
    m = env.physics.model
    scale = float(rng.uniform(0.4, 1.4))
    tint = rng.uniform(0.75, 1.0, 3)
    m.light_diffuse[:] = np.clip(m.light_diffuse * scale * tint, 0, 1)
    key = m.light("key").id
    d = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), -1.0])
    m.light_dir[key] = d / np.linalg.norm(d)
    m.vis.headlight.ambient[:] = np.clip(m.vis.headlight.ambient * rng.uniform(0.5, 1.3), 0, 1)
    return {"scale": round(scale, 3), "tint": np.round(tint, 3).tolist()}


def _table_texture(env, rng) -> dict[str, Any]:
    m = env.physics.model
    name = str(rng.choice(TABLE_MATERIALS[1:]))
    m.geom_matid[m.geom("table_top").id] = m.material(name).id
    return {"material": name}


def _background(env, rng) -> dict[str, Any]:
    m = env.physics.model
    name = str(rng.choice(BACKGROUND_MATERIALS[1:]))
    for wall in ("wall_back", "wall_front", "wall_left", "wall_right"):
        m.geom_matid[m.geom(wall).id] = m.material(name).id
    m.geom_rgba[m.geom("floor").id, :3] = rng.uniform(0.15, 0.8, 3)
    return {"material": name}


def _camera_pose(env, rng) -> dict[str, Any]:
    m = env.physics.model
    moved = {}
    for c in range(m.ncam):
        if m.cam_bodyid[c] != 0:  # the wrist camera rides on the hand
            continue
        shift = rng.uniform(-0.03, 0.03, 3)
        axis = rng.normal(size=3)
        angle = np.deg2rad(rng.uniform(-3, 3))
        dq = np.zeros(4)
        mujoco.mju_axisAngle2Quat(dq, axis / np.linalg.norm(axis), angle)
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, dq, m.cam_quat[c])
        m.cam_pos[c] += shift
        m.cam_quat[c] = q
        moved[m.camera(c).name] = {"shift": np.round(shift, 4).tolist(),
                                   "angle_deg": round(float(np.rad2deg(angle)), 2)}
    return moved


_APPLY = {"object_color": _object_color, "distractors": _distractors, "lighting": _lighting,
          "table_texture": _table_texture, "background": _background, "camera_pose": _camera_pose}
assert set(_APPLY) == set(PERTURBATIONS)


def apply_perturbations(env, names: list[str], rng: np.random.Generator) -> dict[str, Any]:
    """Apply the named perturbations (in the canonical order, each with its own stream from ``rng``)."""
    bad = [n for n in names if n not in _APPLY]
    if bad:
        raise PerturbationError(f"unknown perturbations {bad}; valid: {list(PERTURBATIONS)}")
    out: dict[str, Any] = {}
    streams = {name: np.random.default_rng(rng.integers(2**63)) for name in PERTURBATIONS}
    for name in PERTURBATIONS:  # fixed order: the same seed gives the same scene whatever the list order
        if name in names:
            out[name] = _APPLY[name](env, streams[name])
    return out
