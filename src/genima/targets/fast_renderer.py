"""Our fast sphere renderer: analytic ray–sphere intersection inside each sphere's screen-space bounding box.

No GL and no meshes: every pixel inside the exact bounding box of a sphere's projection (an ellipse) shoots
its camera ray through the pixel centre, intersects it with the sphere in closed form, and reads the stripe
band from the surface normal in the link frame. The silhouette is anti-aliased analytically: coverage comes
from the signed distance between the ray and the sphere in pixels (a one-sample stand-in for pyrender's 4x
MSAA). All spheres of all views of a batch of frames are flattened into one set of numpy arrays, so the
Python overhead is per batch, not per sphere or view.

Overlaps are resolved per pixel: the nearest sphere wins (a ``np.maximum.at`` inverse-depth buffer) and the
coverage it leaves at its edge shows the sphere behind it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from genima.targets.config import SphereSpec
from genima.targets.renderer import Frame, SphereImages, SphereRenderer, check_same_size
from genima.targets.spheres import Z_NEAR, band_cos_thresholds, sphere_batch

#: Pixels handled in one vectorised pass: small passes keep the temporaries in cache.
PIXELS_PER_PASS = 32_768


def _axis_range(c_a: np.ndarray, c_z: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact range of ``a/z`` over spheres (centre components ``c_a``, ``c_z``, radius ``r``) with ``c_z > r``.

    The extremes are the planes ``a = k z`` through the camera tangent to the sphere:
    ``(c_a - k c_z)^2 = r^2 (1 + k^2)``.
    """
    den = c_z**2 - r**2
    root = r * np.sqrt(np.maximum(c_a**2 + den, 0.0))
    return (c_a * c_z - root) / den, (c_a * c_z + root) / den


class _Spheres:
    """Per-sphere parameters of a batch in the layout the pixel math uses."""

    def __init__(self, frames: Sequence[Frame], spec: SphereSpec):
        cameras = [c for f in frames for c in f.cameras]
        poses = np.concatenate([np.broadcast_to(np.asarray(f.link_poses, dtype=np.float64)[None],
                                                (len(f.cameras), *np.shape(f.link_poses))) for f in frames])
        grip = np.concatenate([np.full(len(f.cameras), bool(f.gripper_open)) for f in frames])
        b = sphere_batch(cameras, poses, grip, spec)
        self.n = len(b)
        self.view_id = b.view_id
        self.center = b.center_cam
        self.x_axis = b.R_cam_from_link[:, :, 0].astype(np.float32)
        self.radius = b.radius
        self.color = b.color.astype(np.float32)
        self.intr = b.intrinsics


class FastSphereRenderer(SphereRenderer):
    """Analytic, batched numpy sphere renderer (the default: much faster than pyrender, and agrees with it)."""

    name = "fast"

    def __init__(self, spec: SphereSpec):
        super().__init__(spec)
        self._thresholds = -band_cos_thresholds(spec).astype(np.float32)  # increasing
        self._edges = np.concatenate([[-np.inf], self._thresholds, [np.inf]]).astype(np.float32)
        self._stripe = np.asarray(spec.stripe_color, dtype=np.float32)

    def render_frames(self, frames: Sequence[Frame]) -> list[SphereImages]:
        if not frames:
            return []
        w, h = check_same_size([c for f in frames for c in f.cameras])
        num_views = [len(f.cameras) for f in frames]
        total = sum(num_views)
        rgba = np.zeros((total, h, w, 4), np.uint8)
        depth = np.zeros((total, h, w), np.float32)
        mask = np.zeros((total, h, w), bool)
        spheres = _Spheres(frames, self.spec)
        if spheres.n:
            self._draw(spheres, w, h, rgba.reshape(-1, 4), depth.reshape(-1), mask.reshape(-1))
        out, start = [], 0
        for n in num_views:
            sl = slice(start, start + n)
            out.append(SphereImages(rgba=rgba[sl], mask=mask[sl], depth=depth[sl]))
            start += n
        return out

    # ------------------------------------------------------------------------------------------------------
    def _draw(self, sp: _Spheres, w: int, h: int, rgba: np.ndarray, depth: np.ndarray, mask: np.ndarray) -> None:
        """Shade and resolve in passes of whole views (overlaps are resolved within a view) of about
        :data:`PIXELS_PER_PASS` pixels, so temporaries stay in cache."""
        fx, fy, cx, cy = sp.intr.T
        c_x, c_y, c_z = sp.center.T
        r = sp.radius
        # Inclusive pixel boxes, one pixel wider for the anti-aliased edge, clipped to the image. Spheres
        # reaching the camera plane get the whole image (rare: close-ups of the wrist camera).
        front = c_z > r * 1.0001 + Z_NEAR
        cz_safe, r_safe = np.where(front, c_z, 1.0), np.where(front, r, 0.0)
        kx0, kx1 = _axis_range(c_x, cz_safe, r_safe)
        ky0, ky1 = _axis_range(c_y, cz_safe, r_safe)
        with np.errstate(invalid="ignore", over="ignore"):
            x0 = np.where(front, np.floor(fx * kx0 + cx) - 1, 0)
            x1 = np.where(front, np.ceil(fx * kx1 + cx) + 1, w - 1)
            y0 = np.where(front, np.floor(fy * ky0 + cy) - 1, 0)
            y1 = np.where(front, np.ceil(fy * ky1 + cy) + 1, h - 1)
        x0 = np.clip(np.nan_to_num(x0), 0, w).astype(np.int64)
        y0 = np.clip(np.nan_to_num(y0), 0, h).astype(np.int64)
        x1 = np.clip(np.nan_to_num(x1), -1, w - 1).astype(np.int64)
        y1 = np.clip(np.nan_to_num(y1), -1, h - 1).astype(np.int64)
        nx, ny = np.maximum(x1 - x0 + 1, 0), np.maximum(y1 - y0 + 1, 0)
        npix = nx * ny
        order = np.flatnonzero(npix > 0)
        if not len(order):
            return
        # Cut points between passes: only where the view changes.
        view_px = np.bincount(sp.view_id[order], weights=npix[order])
        view_end = np.cumsum(view_px)
        starts = np.searchsorted(sp.view_id[order], np.arange(len(view_px)))  # first sphere of each view
        start, done = 0, 0.0
        while start < len(order):
            last_view = max(int(np.searchsorted(view_end, done + PIXELS_PER_PASS, side="right")) - 1,
                            int(sp.view_id[order[start]]))
            stop = int(starts[last_view + 1]) if last_view + 1 < len(starts) else len(order)
            _resolve(self._draw_pass(sp, order[start:stop], x0, y0, nx, npix, w, h), rgba, depth, mask)
            done = view_end[last_view]
            start = stop

    def _draw_pass(self, sp: _Spheres, idx, x0, y0, nx, npix, w, h) -> tuple[np.ndarray, ...]:
        """Shade spheres ``idx`` row by row: each row covers only the span where rays pass within the
        radius plus an anti-aliasing margin (solved in closed form per row), per-row constants are computed
        once and spread over the row's pixels with one ``np.repeat``."""
        f32 = np.float32
        ny = npix[idx] // nx[idx]
        row_sphere = np.repeat(idx, ny)
        row_in_box = np.arange(len(row_sphere)) - np.repeat(np.cumsum(ny) - ny, ny)
        row_y = y0[row_sphere] + row_in_box
        fx, fy, cx, cy = sp.intr[row_sphere].T
        cen = sp.center[row_sphere]
        ccx, ccy, ccz = cen.T
        r = sp.radius[row_sphere]
        f = 0.5 * (fx + fy)
        dy = (row_y - cy) / fy
        cc = (cen * cen).sum(1)
        A, B = dy * ccy + ccz, dy * dy + 1.0
        xa, xb = self._row_spans(ccx, A, B, cc, r + 1.5 * np.sqrt(cc) / f, fx, cx,
                                 x0[row_sphere], x0[row_sphere] + nx[row_sphere] - 1)
        row_len = np.maximum(xb - xa + 1, 0)
        ax = sp.x_axis[row_sphere].astype(np.float64)
        per_row = np.stack([
            1.0 / fx,                          # 0: d(dx)/d(pixel)
            (xa - cx) / fx,                    # 1: dx at the first pixel of the span
            B,                                 # 2: |d|^2 - dx^2
            ccx,                               # 3
            A,                                 # 4: d.c - dx*ccx
            cc,                                # 5: |c|^2
            r,                                 # 6
            f,                                 # 7: focal length for the pixel footprint
            ax[:, 0],                          # 8
            dy * ax[:, 1] + ax[:, 2],          # 9: d.x_axis - dx*ax0
            (cen * ax).sum(1),                 # 10: c.x_axis
            1.0 / fy,                          # 11
            dy,                                # 12
            ccy,                               # 13
            ax[:, 1],                          # 14
            *sp.color[row_sphere].T,           # 15-17
        ]).astype(f32)
        P = np.repeat(per_row, row_len, axis=1)
        k = (np.arange(int(row_len.sum())) - np.repeat(np.cumsum(row_len) - row_len, row_len)).astype(f32)
        dx = k * P[0] + P[1]
        dd = dx * dx + P[2]
        b = dx * P[3] + P[4]
        perp2 = P[5] - b * b / dd
        r = P[6]
        disc = r * r - perp2
        hit = disc >= 0
        # Camera z of the hit (d_z = 1); for rays that miss, the point closest to the centre (edge pixels).
        t = (b - np.sqrt(np.maximum(disc, 0.0) * dd)) / dd
        # Silhouette coverage from the signed ray-sphere distance in pixels (footprint b / (f * dd)).
        rho = np.sqrt(np.maximum(perp2, 0.0)) - r
        ok = (b > 0) & (t > Z_NEAR)
        cov = np.where(ok, np.clip(0.5 - rho * P[7] * dd / np.maximum(b, 1e-9), 0.0, 1.0), 0.0)
        hit &= ok
        colour = P[15:18]
        if self.spec.stripes:
            frac = self._coloured_fraction(P, dx, dd, b, t, r)
            rgb = self._stripe[:, None] + frac * (colour - self._stripe[:, None])
        else:
            rgb = colour
        keep = cov > 0
        base = sp.view_id[row_sphere] * (h * w) + row_y * w + xa
        pix = (np.repeat(base, row_len) + k.astype(np.int64))[keep]
        cov = cov[keep]
        return pix, t[keep], rgb[:, keep] * cov, cov, hit[keep]

    @staticmethod
    def _row_spans(ccx, A, B, cc, r_outer, fx, cx, box_x0, box_x1) -> tuple[np.ndarray, np.ndarray]:
        """Pixel span of each row whose rays pass within ``r_outer`` of the centre.

        A ray ``d = (dx, dy, 1)`` passes within ``r`` iff ``(d.c)^2 >= (|c|^2 - r^2) |d|^2``: a quadratic
        ``a2 dx^2 + a1 dx + a0 >= 0`` in ``dx`` per row. For ``a2 >= 0`` (the sphere reaches the camera's x
        axis line, or contains the camera) the whole box row is kept.
        """
        C = cc - r_outer * r_outer
        a2 = ccx * ccx - C
        a1 = 2.0 * A * ccx
        a0 = A * A - C * B
        q = a1 * a1 - 4.0 * a2 * a0
        bounded = a2 < 0
        root = np.sqrt(np.maximum(q, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = np.where(bounded, (-a1 + root) / (2.0 * a2), -np.inf)  # a2 < 0 flips the order
            hi = np.where(bounded, (-a1 - root) / (2.0 * a2), np.inf)
            u_lo, u_hi = np.nan_to_num(cx + fx * lo, nan=-1e9), np.nan_to_num(cx + fx * hi, nan=1e9)
        xa = np.maximum(box_x0, np.floor(np.clip(u_lo, -1e9, 1e9))).astype(np.int64)
        xb = np.minimum(box_x1, np.ceil(np.clip(u_hi, -1e9, 1e9))).astype(np.int64)
        empty = bounded & (q < 0)
        return xa, np.where(empty, xa - 1, xb)

    def _coloured_fraction(self, P, dx, dd, b, t, r) -> np.ndarray:
        """Fraction of each pixel in a coloured band: a box filter across the nearest band edge, whose
        distance in pixels is its distance in ``n_x`` (x of the normal in the link frame) over the analytic
        screen-space gradient of ``n_x``: moving the hit point ``p = t d`` by one pixel keeps it on the
        sphere, ``dt/du = -t n_0 / (f_x (n.d))``, so ``dn_x/du = t/(f_x r) (a_0 - n_0 (a.d)/(n.d))``
        (``a`` the link x axis, ``n`` the normal, camera frame; likewise for v)."""
        ad = dx * P[8] + P[9]
        n_x = (t * ad - P[10]) / r
        v = -n_x
        band = np.searchsorted(self._thresholds, v, side="right")
        edges = self._edges
        dist = np.minimum(v - edges[band], edges[band + 1] - v)
        nd = (t * dd - b) / r
        ratio = ad / np.where(np.abs(nd) > 1e-3, nd, -1e-3)
        n0 = (t * dx - P[3]) / r
        n1 = (t * P[12] - P[13]) / r
        grad = t / r * (np.abs(P[8] - n0 * ratio) * P[0] + np.abs(P[14] - n1 * ratio) * P[11])
        inside = np.clip(0.5 + dist / (grad + 1e-6), 0.0, 1.0)  # fraction in this pixel's own band
        return np.where(band % 2 == 0, inside, 1.0 - inside)


def _resolve(entries: tuple[np.ndarray, ...], rgba: np.ndarray, depth_out: np.ndarray, mask: np.ndarray) -> None:
    """Write touched pixels into flat outputs (``rgba`` as (N, 4) uint8): the nearest sphere wins a pixel, and
    the coverage it leaves uncovered shows the spheres behind it (``over`` compositing at anti-aliased edges)."""
    pix, depth, rgb, cov, hit = entries
    inv_d = (1.0 / np.maximum(depth, 1e-9)).astype(np.float32)
    np.maximum.at(depth_out, pix, inv_d)  # depth_out holds 1/depth of the nearest sphere until the end
    win = np.flatnonzero(inv_d >= depth_out[pix])
    pw = pix[win]
    rgb_w, cov_w = rgb[:, win], cov[win]
    lose = np.flatnonzero(inv_d < depth_out[pix])
    if len(lose):  # overlapping spheres (rare): add what shows through the winner's uncovered part
        pl = np.unique(pix[lose])
        pos = np.minimum(np.searchsorted(pl, pw), len(pl) - 1)
        at_loser = np.flatnonzero(pl[pos] == pw)  # winners that have spheres behind them
        order = at_loser[np.argsort(pw[at_loser])]
        pos = np.minimum(np.searchsorted(pw[order], pix[lose]), max(len(order) - 1, 0))
        found = (pw[order[pos]] == pix[lose]) if len(order) else np.zeros(len(lose), bool)
        lose, e = lose[found], order[pos[found]]  # (a loser always has a winner in its pass)
        rest = 1.0 - cov_w[e]
        for ch in range(3):
            np.add.at(rgb_w[ch], e, rgb[ch, lose] * rest)
        np.add.at(cov_w, e, cov[lose] * rest)
        np.clip(cov_w, 0.0, 1.0, out=cov_w)
    # Mask and depth: the nearest sphere that covers the pixel centre.
    depth_out[pw] = 0.0
    hits = np.flatnonzero(hit)
    ph = pix[hits]
    np.maximum.at(depth_out, ph, inv_d[hits])
    mask[ph] = True
    depth_out[ph] = 1.0 / depth_out[ph]
    q = np.clip(np.rint(rgb_w), 0, 255).astype(np.uint32)
    packed = q[0] | (q[1] << 8) | (q[2] << 16) | (np.clip(np.rint(cov_w * 255), 0, 255).astype(np.uint32) << 24)
    rgba.view(np.uint32).reshape(-1)[pw] = packed  # one 4-byte store per pixel (little-endian RGBA)
