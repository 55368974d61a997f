"""Our fast sphere renderer: analytic ray–sphere intersection inside each sphere's screen-space footprint.

No GL and no meshes: for each sphere, each image row inside the exact bounding box of its projection (an
ellipse) is limited to the span where rays pass within the radius plus an anti-aliasing margin (a quadratic
solved per row); each pixel of the span shoots its camera ray through the pixel centre, intersects it with
the sphere in closed form, and reads the stripe band from the surface normal in the link frame.

Anti-aliasing without supersampling (a one-sample stand-in for pyrender's 4x MSAA): silhouette coverage from
the signed distance between the ray and the sphere in pixels, and stripe edges from the distance to the
nearest band edge over the analytic screen-space gradient of the normal. Spheres of a view are composited
front to back (premultiplied ``under``; ``over`` where an interpenetrating sphere is nearer at a pixel), so
spheres depth-test against each other only.

The per-pixel loop is compiled with numba (cached on disk after the first call): no temporaries, so it runs
at a few tens of nanoseconds per pixel. Set-up (which spheres, their boxes) is vectorised numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from genima.targets.config import SphereSpec
from genima.targets.renderer import Frame, SphereImages, SphereRenderer, check_same_size
from genima.targets.spheres import Z_NEAR, band_cos_thresholds, sphere_batch

#: Anti-aliasing margin around the silhouette, in pixels.
EDGE_MARGIN_PX = 1.5


def _axis_range(c_a: np.ndarray, c_z: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact range of ``a/z`` over spheres (centre components ``c_a``, ``c_z``, radius ``r``) with ``c_z > r``.

    The extremes are the planes ``a = k z`` through the camera tangent to the sphere:
    ``(c_a - k c_z)^2 = r^2 (1 + k^2)``.
    """
    den = c_z**2 - r**2
    root = r * np.sqrt(np.maximum(c_a**2 + den, 0.0))
    return (c_a * c_z - root) / den, (c_a * c_z + root) / den


def pixel_boxes(center: np.ndarray, radius: np.ndarray, intr: np.ndarray, w: int, h: int) -> np.ndarray:
    """Inclusive pixel boxes (n, 4) ``x0, x1, y0, y1`` of the spheres' projections, one pixel wider for the
    anti-aliased edge and clipped to the image (empty when ``x1 < x0``). Spheres reaching the camera plane
    get the whole image (rare: close-ups of the wrist camera)."""
    fx, fy, cx, cy = intr.T
    c_x, c_y, c_z = center.T
    front = c_z > radius * 1.0001 + Z_NEAR
    cz_safe, r_safe = np.where(front, c_z, 1.0), np.where(front, radius, 0.0)
    kx0, kx1 = _axis_range(c_x, cz_safe, r_safe)
    ky0, ky1 = _axis_range(c_y, cz_safe, r_safe)
    with np.errstate(invalid="ignore", over="ignore"):
        box = np.stack([np.where(front, np.floor(fx * kx0 + cx) - 1, 0),
                        np.where(front, np.ceil(fx * kx1 + cx) + 1, w - 1),
                        np.where(front, np.floor(fy * ky0 + cy) - 1, 0),
                        np.where(front, np.ceil(fy * ky1 + cy) + 1, h - 1)], axis=1)
    box = np.clip(np.nan_to_num(box), -1, max(w, h))
    box[:, 0] = np.clip(box[:, 0], 0, w)
    box[:, 1] = np.clip(box[:, 1], -1, w - 1)
    box[:, 2] = np.clip(box[:, 2], 0, h)
    box[:, 3] = np.clip(box[:, 3], -1, h - 1)
    return box.astype(np.int64)


@njit(cache=True, nogil=True)
def _shade(view_id, center, x_axis, radius, color, intr, box, thresholds, stripes, stripe_rgb,
           rgba, depth, mask):  # pragma: no cover - compiled; exercised through FastSphereRenderer
    """Draw spheres (in the given order: views, then front to back) into ``rgba`` (V, H, W, 4) premultiplied
    uint8, ``depth`` (V, H, W) float32 (nearest covering sphere) and ``mask`` (V, H, W)."""
    n_thr = thresholds.shape[0]
    for j in range(view_id.shape[0]):
        g = view_id[j]
        fx, fy, cx, cy = intr[j, 0], intr[j, 1], intr[j, 2], intr[j, 3]
        ccx, ccy, ccz = center[j, 0], center[j, 1], center[j, 2]
        ax0, ax1, ax2 = x_axis[j, 0], x_axis[j, 1], x_axis[j, 2]
        r = radius[j]
        cc = ccx * ccx + ccy * ccy + ccz * ccz
        cax = ccx * ax0 + ccy * ax1 + ccz * ax2
        f = 0.5 * (fx + fy)
        r_out = r + 1.5 * math.sqrt(cc) / f
        c_out = cc - r_out * r_out
        a2 = ccx * ccx - c_out
        for y in range(box[j, 2], box[j, 3] + 1):
            dy = (y - cy) / fy
            A = dy * ccy + ccz
            B = dy * dy + 1.0
            # Span of the row where rays pass within r_out: a2 dx^2 + a1 dx + a0 >= 0.
            xa, xb = box[j, 0], box[j, 1]
            if a2 < 0.0:
                a1 = 2.0 * A * ccx
                a0 = A * A - c_out * B
                q = a1 * a1 - 4.0 * a2 * a0
                if q < 0.0:
                    continue
                root = math.sqrt(q)
                u_lo = cx + fx * (-a1 + root) / (2.0 * a2)
                u_hi = cx + fx * (-a1 - root) / (2.0 * a2)
                xa = max(xa, math.floor(max(u_lo, -1e9)))
                xb = min(xb, math.ceil(min(u_hi, 1e9)))
            ady = dy * ax1 + ax2
            for x in range(xa, xb + 1):
                dx = (x - cx) / fx
                dd = dx * dx + B
                b = dx * ccx + A
                if b <= 0.0:
                    continue
                perp2 = cc - b * b / dd
                disc = r * r - perp2
                hit = disc >= 0.0
                t = (b - math.sqrt(max(disc, 0.0) * dd)) / dd  # camera z of the hit (or closest approach)
                if t <= Z_NEAR:
                    continue
                rho = math.sqrt(max(perp2, 0.0)) - r
                cov = min(max(0.5 - rho * f * dd / b, 0.0), 1.0)
                if cov <= 0.0:
                    continue
                frac = 1.0
                if stripes:
                    ad = dx * ax0 + ady
                    v = -(t * ad - cax) / r  # -(x of the unit normal in the link frame)
                    band = 0
                    while band < n_thr and thresholds[band] <= v:
                        band += 1
                    lo = thresholds[band - 1] if band > 0 else -1e30
                    hi = thresholds[band] if band < n_thr else 1e30
                    dist = min(v - lo, hi - v)
                    # Screen-space gradient of n_x: the hit point p = t d stays on the sphere.
                    nd = (t * dd - b) / r
                    if abs(nd) < 1e-3:
                        nd = -1e-3
                    ratio = ad / nd
                    n0 = (t * dx - ccx) / r
                    n1 = (t * dy - ccy) / r
                    grad = t / r * (abs(ax0 - n0 * ratio) / fx + abs(ax1 - n1 * ratio) / fy)
                    inside = min(max(0.5 + dist / (grad + 1e-6), 0.0), 1.0)
                    frac = inside if band % 2 == 0 else 1.0 - inside
                # Premultiplied colour of this sphere at the pixel.
                c0 = cov * (stripe_rgb[0] + frac * (color[j, 0] - stripe_rgb[0]))
                c1 = cov * (stripe_rgb[1] + frac * (color[j, 1] - stripe_rgb[1]))
                c2 = cov * (stripe_rgb[2] + frac * (color[j, 2] - stripe_rgb[2]))
                ae = rgba[g, y, x, 3] / 255.0
                if ae == 0.0:
                    o0, o1, o2, oa = c0, c1, c2, cov
                    depth[g, y, x] = t
                elif t < depth[g, y, x]:  # nearer than what is there: over
                    k = 1.0 - cov
                    o0, o1, o2 = c0 + k * rgba[g, y, x, 0], c1 + k * rgba[g, y, x, 1], c2 + k * rgba[g, y, x, 2]
                    oa = cov + k * ae
                    depth[g, y, x] = t
                else:  # behind: under
                    k = 1.0 - ae
                    o0, o1, o2 = rgba[g, y, x, 0] + k * c0, rgba[g, y, x, 1] + k * c1, rgba[g, y, x, 2] + k * c2
                    oa = ae + k * cov
                rgba[g, y, x, 0] = min(int(o0 + 0.5), 255)
                rgba[g, y, x, 1] = min(int(o1 + 0.5), 255)
                rgba[g, y, x, 2] = min(int(o2 + 0.5), 255)
                rgba[g, y, x, 3] = max(min(int(oa * 255.0 + 0.5), 255), 1)
                if hit:
                    mask[g, y, x] = True


class FastSphereRenderer(SphereRenderer):
    """Analytic sphere renderer compiled with numba (the default: much faster than pyrender, agrees with it)."""

    name = "fast"

    def __init__(self, spec: SphereSpec):
        super().__init__(spec)
        self._thresholds = -band_cos_thresholds(spec)  # increasing, in -n_x
        self._stripe = np.asarray(spec.stripe_color, dtype=np.float64)

    def render_frames(self, frames: Sequence[Frame]) -> list[SphereImages]:
        if not frames:
            return []
        w, h = check_same_size([c for f in frames for c in f.cameras])
        num_views = [len(f.cameras) for f in frames]
        total = sum(num_views)
        rgba = np.zeros((total, h, w, 4), np.uint8)
        depth = np.zeros((total, h, w), np.float32)
        mask = np.zeros((total, h, w), bool)
        cameras = [c for f in frames for c in f.cameras]
        poses = np.concatenate([np.broadcast_to(np.asarray(f.link_poses, dtype=np.float64)[None],
                                                (len(f.cameras), *np.shape(f.link_poses))) for f in frames])
        grip = np.concatenate([np.full(len(f.cameras), bool(f.gripper_open)) for f in frames])
        b = sphere_batch(cameras, poses, grip, self.spec)
        if len(b):
            box = pixel_boxes(b.center_cam, b.radius, b.intrinsics, w, h)
            # Views in order, and front to back within a view (the compositing assumes it).
            order = np.lexsort((np.linalg.norm(b.center_cam, axis=1), b.view_id))
            _shade(b.view_id[order], b.center_cam[order], np.ascontiguousarray(b.R_cam_from_link[order, :, 0]),
                   b.radius[order], b.color[order].astype(np.float64), b.intrinsics[order], box[order],
                   self._thresholds, bool(self.spec.stripes), self._stripe, rgba, depth, mask)
            depth[~mask] = 0.0  # depth only where a sphere covers the pixel centre
        out, start = [], 0
        for n in num_views:
            sl = slice(start, start + n)
            out.append(SphereImages(rgba=rgba[sl], mask=mask[sl], depth=depth[sl]))
            start += n
        return out
