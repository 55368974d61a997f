"""What to draw: the target spheres of one frame in one camera, independent of how they are rasterised.

Both renderers (:mod:`genima.targets.fast_renderer`, :mod:`genima.targets.pyrender_renderer`) take their
spheres, colours and stripe bands from here, so they cannot disagree on the spec.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from genima.camera import Camera
from genima.constants import LINK_NAMES
from genima.errors import GenimaError
from genima.targets.config import SphereSpec

#: Near clipping distance (m) shared by both renderers.
Z_NEAR = 1e-3
#: Far clipping distance (m) of the pyrender camera (spheres beyond it are not drawn by either renderer).
Z_FAR = 100.0


class SphereSpecError(GenimaError, ValueError):
    """A sphere spec that cannot be drawn (a link without a colour, a view without a radius)."""


@dataclass(frozen=True)
class SphereInstance:
    """One sphere in one camera: centre and rotation in the camera frame (OpenCV), radius, palette index."""

    link: str
    center_cam: np.ndarray  # (3,)
    R_cam_from_link: np.ndarray  # (3, 3)
    radius: float
    color: np.ndarray  # (3,) uint8, the coloured bands


def link_color(spec: SphereSpec, link: str, gripper_open: bool) -> np.ndarray:
    """The colour of a link's coloured bands; the gripper's depends on its open/closed state."""
    if link == "tcp":
        rgb = spec.gripper_open_color if gripper_open else spec.gripper_closed_color
    else:
        if link not in spec.colors:
            raise SphereSpecError(f"spheres.colors has no colour for link '{link}' (has {sorted(spec.colors)})")
        rgb = spec.colors[link]
    arr = np.asarray(rgb)
    if arr.shape != (3,) or arr.min() < 0 or arr.max() > 255:
        raise SphereSpecError(f"sphere colour of '{link}' must be 3 integers in 0..255, got {rgb}")
    return arr.astype(np.uint8)


def band_edges(spec: SphereSpec) -> np.ndarray:
    """Inner band boundaries as fractions of the polar angle from the link's +x pole (0) to its -x pole (1).

    Bands alternate coloured / stripe starting with a coloured band at +x; the last (stripe) band is
    ``last_band_scale`` times wider. Returns ``2*num_bands - 1`` increasing values in (0, 1).
    """
    n = 2 * spec.num_bands
    widths = np.ones(n)
    widths[-1] = spec.last_band_scale
    edges = np.cumsum(widths) / widths.sum()
    return edges[:-1]


def band_cos_thresholds(spec: SphereSpec) -> np.ndarray:
    """``cos(pi * edge)`` of the band edges, decreasing: band index = number of thresholds above ``n_x``."""
    return np.cos(np.pi * band_edges(spec))


def band_index(n_x: np.ndarray, spec: SphereSpec) -> np.ndarray:
    """Band of surface points whose unit normal in the link frame has x component ``n_x`` (even = coloured)."""
    if not spec.stripes:
        return np.zeros(np.shape(n_x), dtype=np.int64)
    thr = band_cos_thresholds(spec)  # decreasing
    return np.searchsorted(-thr, -np.asarray(n_x), side="right")


def view_radius(spec: SphereSpec, view: str) -> float:
    if view not in spec.radius_m:
        raise SphereSpecError(f"spheres.radius_m has no radius for view '{view}' (has {sorted(spec.radius_m)})")
    return float(spec.radius_m[view])


def check_link_poses(link_poses: np.ndarray, where: str = "link_poses") -> np.ndarray:
    poses = np.asarray(link_poses, dtype=np.float64)
    if poses.shape != (len(LINK_NAMES), 4, 4):
        raise SphereSpecError(f"{where}: expected ({len(LINK_NAMES)}, 4, 4) poses of {list(LINK_NAMES)}, "
                              f"got {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise SphereSpecError(f"{where}: non-finite link poses")
    return poses


@dataclass
class SphereBatch:
    """The drawable spheres of many (frame, view) pairs as flat arrays (one row per sphere)."""

    view_id: np.ndarray  # (n,) int64 index of the (frame, view) pair, frames major
    link_index: np.ndarray  # (n,) int64 into LINK_NAMES
    center_cam: np.ndarray  # (n, 3) float64
    R_cam_from_link: np.ndarray  # (n, 3, 3) float64
    radius: np.ndarray  # (n,) float64
    color: np.ndarray  # (n, 3) uint8
    intrinsics: np.ndarray  # (n, 4) float64: fx, fy, cx, cy of the sphere's camera

    def __len__(self) -> int:
        return len(self.view_id)


def sphere_batch(cameras: list[Camera], link_poses: np.ndarray, gripper_open: np.ndarray,
                 spec: SphereSpec) -> SphereBatch:
    """Spheres of (frame, view) pairs: ``cameras[g]`` sees poses ``link_poses[g]`` (L, 4, 4), gripper ``[g]``.

    A sphere entirely behind the camera, beyond the far plane, or one that contains the camera is left out
    (it could not be drawn meaningfully); one partly behind the camera or partly outside the image is kept
    and clipped by the renderer.
    """
    G = len(cameras)
    poses = np.asarray(link_poses, dtype=np.float64).reshape(G, len(LINK_NAMES), 4, 4)
    for g in range(G):
        check_link_poses(poses[g], f"link_poses of view {g} ({cameras[g].name})")
    links = np.array([LINK_NAMES.index(k) for k in spec.links], dtype=np.int64)
    T_cw = np.stack([c.T_camera_from_world for c in cameras]) if G else np.zeros((0, 4, 4))
    radius_v = np.array([view_radius(spec, c.name) for c in cameras])
    K = np.array([(c.K[0, 0], c.K[1, 1], c.K[0, 2], c.K[1, 2]) for c in cameras]).reshape(G, 4)
    T_wl = poses[:, links]  # (G, n_links, 4, 4)
    centers = np.einsum("gij,glj->gli", T_cw[:, :3, :3], T_wl[:, :, :3, 3]) + T_cw[:, None, :3, 3]
    R = np.einsum("gij,gljk->glik", T_cw[:, :3, :3], T_wl[:, :, :3, :3])
    r = np.broadcast_to(radius_v[:, None], centers.shape[:2])
    z = centers[..., 2]
    drawable = (z > -r) & (z - r < Z_FAR) & (np.linalg.norm(centers, axis=-1) > r + Z_NEAR)
    palette = np.stack([link_color(spec, k, True) if k == "tcp" else link_color(spec, k, False)
                        for k in spec.links]) if len(links) else np.zeros((0, 3), np.uint8)
    colors = np.broadcast_to(palette, (*centers.shape[:2], 3)).copy()
    if "tcp" in spec.links:
        closed = ~np.asarray(gripper_open, dtype=bool).reshape(G)
        colors[closed, spec.links.index("tcp")] = link_color(spec, "tcp", False)
    g_idx, l_idx = np.nonzero(drawable)
    return SphereBatch(view_id=g_idx.astype(np.int64), link_index=links[l_idx], center_cam=centers[g_idx, l_idx],
                       R_cam_from_link=R[g_idx, l_idx], radius=r[g_idx, l_idx].astype(np.float64),
                       color=colors[g_idx, l_idx], intrinsics=K[g_idx])


def spheres_in_camera(camera: Camera, link_poses: np.ndarray, gripper_open: bool,
                      spec: SphereSpec) -> list[SphereInstance]:
    """The drawable spheres of one frame in one camera (see :func:`sphere_batch` for which are left out)."""
    b = sphere_batch([camera], check_link_poses(link_poses)[None], np.array([gripper_open]), spec)
    return [SphereInstance(LINK_NAMES[b.link_index[i]], b.center_cam[i], b.R_cam_from_link[i], float(b.radius[i]),
                           b.color[i]) for i in range(len(b))]


def project_links(camera: Camera, link_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel positions (L, 2) float32 of the link origins and whether each is visible (L,) uint8.

    Visible = in front of the camera and the centre inside the image (pixel ``i`` covers ``[i-0.5, i+0.5]``).
    """
    poses = check_link_poses(link_poses)
    uv, z = camera.project(poses[:, :3, 3])
    inside = (z > Z_NEAR) & (uv[:, 0] >= -0.5) & (uv[:, 0] < camera.width - 0.5) \
        & (uv[:, 1] >= -0.5) & (uv[:, 1] < camera.height - 0.5)
    uv = np.where(np.isfinite(uv), uv, 0.0)
    return uv.astype(np.float32), inside.astype(np.uint8)
