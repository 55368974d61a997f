"""Geometry helpers shared by the furniture-like task objects (boxes of walls, handle bars)."""

from __future__ import annotations

import numpy as np

from genima.sim.tasks.base import FIXED_OBJECT, G

HANDLE_RGBA = [0.78, 0.78, 0.8, 1]
_QUAT_BAR_ALONG = {"x": [0.7071068, 0, 0.7071068, 0], "y": [0.7071068, 0.7071068, 0, 0], "z": [1, 0, 0, 0]}


def hollow_box(body, prefix: str, size: tuple[float, float, float], rgba, open_side: str = "+x",
               thickness: float = 0.01) -> None:
    """Five walls of a box (``size`` = full x, y, z extents, origin at the bottom centre), ``open_side`` left out."""
    sx, sy, sz = (s / 2 for s in size)
    t = thickness / 2
    walls = {
        "-x": ([t, sy, sz], [-sx + t, 0, sz]), "+x": ([t, sy, sz], [sx - t, 0, sz]),
        "-y": ([sx, t, sz], [0, -sy + t, sz]), "+y": ([sx, t, sz], [0, sy - t, sz]),
        "-z": ([sx, sy, t], [0, 0, t]), "+z": ([sx, sy, t], [0, 0, 2 * sz - t]),
    }
    for side, (half, pos) in walls.items():
        if side != open_side:
            body.add_geom(name=f"{prefix}_wall{side}", type=G.mjGEOM_BOX, size=half, pos=pos, rgba=rgba,
                          **FIXED_OBJECT)


def handle_bar(body, prefix: str, center, along: str, half_length: float, standoff: float,
               out_axis: str = "x", radius: float = 0.009) -> None:
    """A round bar on two posts, ``standoff`` in front (``out_axis``) of ``center``; adds site ``<prefix>_handle``.

    ``center`` is the point on the surface the bar is mounted on.
    """
    c = np.asarray(center, float)
    out = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}[out_axis]
    axis = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}[along]
    bar = c + standoff * out
    for k, side in enumerate((-1, 1)):
        post_c = c + 0.5 * standoff * out + side * 0.8 * half_length * axis
        half = np.full(3, 0.006)
        half[int(np.argmax(out))] = standoff / 2
        body.add_geom(name=f"{prefix}_post{k}", type=G.mjGEOM_BOX, size=half.tolist(), pos=post_c.tolist(),
                      rgba=HANDLE_RGBA, mass=0.01, **FIXED_OBJECT)
    body.add_geom(name=f"{prefix}_bar", type=G.mjGEOM_CAPSULE, size=[radius, half_length, 0], pos=bar.tolist(),
                  quat=_QUAT_BAR_ALONG[along], rgba=HANDLE_RGBA, mass=0.01, friction=[1.5, 0.005, 0.0001],
                  **FIXED_OBJECT)
    body.add_site(name=f"{prefix}_handle", pos=bar.tolist(), size=[0.005, 0, 0], rgba=[0, 0, 0, 0], group=4)
