"""Physical size of the object in a depth crop: the robust, fast default estimator.

Steps, all vectorised numpy over the crop's valid pixels (``N`` points):

1. Back-project with the crop's true pixel coordinates (``crop_xyxy``), so that a crop far
   from the principal point is not sheared (the paper's code applied the full frame's
   principal point to crop coordinates).
2. Remove the support plane: a RANSAC fit to the points of the crop's bottom rows whose
   normal is close to the camera's vertical (floor, desk top) and that holds enough points.
3. Split the remaining depths into layers at density gaps (flying pixels between an object
   and the wall behind are sparse), and keep the layer that best explains the crop's centre,
   preferring nearer layers: the wall behind, what shows through glass or a frame, and the
   background of a ``bbox`` crop are farther layers.
4. Extents: height from robust percentiles of the vertical coordinate; width and depth from
   the minimum-area rectangle of the points seen from above (a coarse angle search on a
   subsample, refined on all points), percentiles instead of min/max so that noise and
   stray points do not inflate the box.

The cost is O(N) but for the sort in step 3 (O(N log N), fast in practice): about 1-3 ms
for a 200x200 crop on one core.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from statistics import NormalDist

import numpy as np
from numpy.typing import NDArray

from perception.camera import KMI_ASTRA, Intrinsics
from reasoner.errors import InvalidInput

# Parameters of the estimator; each says what it stands for and why it has its value.
SUPPORT_BAND = 0.3  # bottom fraction of the crop in which a support plane is sought
SUPPORT_MAX_TILT_DEG = 35.0  # the camera may pitch; the support plane stays near-horizontal
SUPPORT_MIN_FRACTION = 0.04  # a plane holding fewer points is not a support
SUPPORT_MIN_BAND_SHARE = 0.3  # a support fills much of the band below the object
SUPPORT_MIN_WIDTH_RATIO = 0.25  # its inliers spread in both directions of the plane
SUPPORT_TOL_M = 0.015  # inlier distance to the plane, plus the depth noise term below
SUPPORT_MAX_ROW_DEPTH_CORR = -0.2  # a support's depth falls row by row (correlation)
RANSAC_ITERS = 48
SUPPORT_SCORE_POINTS = 1500  # points that score each plane hypothesis
LAYER_REL_BIN = 0.01  # depth histogram bin, relative to the median depth (>= 1 cm)
LAYER_MIN_BIN_FRACTION = 0.0015  # bins below this share of points are gaps (flying pixels)
LAYER_MIN_FRACTION = 0.05  # layers smaller than this are not the object
CENTRE_RATIO = 1.5  # a farther layer must explain the centre this much better to win
BORDER_BAND = 0.04  # the crop's border band, as a share of its size
BACKGROUND_BORDER_SHARE = 0.5  # a layer holding this share of the band lines the border
NEARER_MIN_SCORE = 0.5  # a nearer layer must explain this share of the centre to be chosen
EXTENT_PCT = 0.5  # percentile clipping of extents, each side
ANGLE_STEP_DEG = 6.0  # coarse orientation search step, refined to a sixth of it
ANGLE_SUBSAMPLE = 500  # points used to search the rectangle's orientation
MAX_SAMPLE = 4000  # points estimated from; larger crops are sampled evenly
NOISE_ROWS = 48  # rows used to measure the depth noise
MIN_POINTS = 20


@dataclass(frozen=True)
class SizeEstimate:
    """Extents of the observed object (metres, largest first) and how they were obtained."""

    dims_m: tuple[float, float, float]
    front_area_m2: float
    depth_m: float
    width_px: int
    height_px: int
    points_used: int
    points_total: int
    method: str
    points_sampled: int = 0
    flags: list[str] = field(default_factory=list)

    @property
    def aspect_ratio_px(self) -> float:
        return self.height_px / self.width_px

    def as_dict(self) -> dict[str, object]:
        return {
            "dims_m": [round(d, 5) for d in self.dims_m],
            "front_area_m2": round(self.front_area_m2, 6),
            "depth_m": round(self.depth_m, 5),
            "width_px": self.width_px,
            "height_px": self.height_px,
            "aspect_ratio_px": round(self.aspect_ratio_px, 4),
            "points_used": self.points_used,
            "points_total": self.points_total,
            "points_sampled": self.points_sampled,
            "method": self.method,
            "flags": list(self.flags),
        }


@dataclass(frozen=True)
class Crop:
    """A checked depth crop: metric depth, where it lies in the frame, and its mask."""

    z: NDArray[np.float64]  # (H, W) metres, 0 = no reading
    valid: NDArray[np.bool_]  # (H, W)
    x0: int
    y0: int
    intrinsics: Intrinsics
    region: str
    flags: list[str]


def prepare_crop(
    depth: NDArray[np.generic],
    depth_scale: float = 1000.0,
    intrinsics: Intrinsics = KMI_ASTRA,
    crop_xyxy: tuple[int, int, int, int] | None = None,
    mask: NDArray[np.bool_] | None = None,
    region: str = "polygon",
) -> Crop:
    """Check the inputs of an estimate and convert depth to metres.

    ``depth`` is ``(H, W)`` uint16 in sensor units (``depth_scale`` units per metre, 1000 for
    millimetres); ``crop_xyxy`` is ``[x0, y0, x1, y1)`` in the full frame; ``mask`` is
    ``(H, W)`` bool. Without ``crop_xyxy`` the crop is assumed centred on the principal point.
    """
    if not isinstance(depth, np.ndarray) or depth.ndim != 2:
        raise InvalidInput("depth must be a (H, W) array")
    if depth.dtype != np.uint16:
        raise InvalidInput(f"depth must be 16-bit (uint16), got {depth.dtype}")
    if not (math.isfinite(depth_scale) and depth_scale > 0):
        raise InvalidInput(
            f"depth_scale must be a positive number of units per metre, got {depth_scale}"
        )
    if region not in ("bbox", "polygon"):
        raise InvalidInput(f"region must be 'bbox' or 'polygon', got {region!r}")
    h, w = depth.shape
    flags: list[str] = []
    if w > intrinsics.width or h > intrinsics.height:
        raise InvalidInput(
            f"the {w}x{h} crop is larger than the {intrinsics.width}x{intrinsics.height} frame"
        )
    if crop_xyxy is None:
        x0 = round(intrinsics.cx - w / 2)
        y0 = round(intrinsics.cy - h / 2)
        flags.append("crop_position_unknown")
    else:
        if len(crop_xyxy) != 4:
            raise InvalidInput("crop_xyxy must be [x0, y0, x1, y1]")
        x0, y0, x1, y1 = (int(v) for v in crop_xyxy)
        if not (0 <= x0 < x1 <= intrinsics.width and 0 <= y0 < y1 <= intrinsics.height):
            raise InvalidInput(
                f"crop_xyxy {list(crop_xyxy)} lies outside the "
                f"{intrinsics.width}x{intrinsics.height} frame"
            )
        if (x1 - x0, y1 - y0) != (w, h):
            raise InvalidInput(
                f"crop_xyxy {list(crop_xyxy)} is {x1 - x0}x{y1 - y0}, the depth crop {w}x{h}"
            )
        if x0 == 0 or y0 == 0 or x1 == intrinsics.width or y1 == intrinsics.height:
            flags.append("touches_frame_border")
    valid = np.asarray(depth, dtype=np.uint16) > 0
    if mask is not None:
        if mask.shape != depth.shape:
            raise InvalidInput(f"the mask is {mask.shape}, the depth crop {depth.shape}")
        valid &= mask.astype(bool)
    n_valid = int(valid.sum())
    if n_valid == 0:
        raise InvalidInput("the depth crop holds no reading (all pixels are 0 or masked out)")
    if n_valid < 0.3 * valid.size:
        flags.append("mostly_invalid")
    z = depth.astype(np.float64) / depth_scale
    zmax = float(z[valid].max())
    if zmax > 100.0:
        raise InvalidInput(
            f"depth reaches {zmax:.0f} m with depth_scale {depth_scale:g}: wrong depth_scale?"
        )
    return Crop(z, valid, x0, y0, intrinsics, region, flags)


def backproject(
    crop: Crop, max_points: int | None = None
) -> tuple[NDArray[np.float64], NDArray[np.intp], NDArray[np.intp]]:
    """Valid pixels to ``(N, 3)`` camera points (metres; x right, y down, z forward).

    With ``max_points``, at most that many pixels, sampled evenly in raster order.
    """
    rows, cols = np.nonzero(crop.valid)
    if max_points is not None and len(rows) > max_points:
        pick = np.linspace(0, len(rows) - 1, max_points).astype(np.intp)
        rows, cols = rows[pick], cols[pick]
    z = crop.z[rows, cols]
    k = crop.intrinsics
    x = (cols + crop.x0 - k.cx) * z / k.fx
    y = (rows + crop.y0 - k.cy) * z / k.fy
    return np.column_stack((x, y, z)), rows, cols


def noise_sigma(z: NDArray[np.float64], valid: NDArray[np.bool_]) -> float:
    """Depth noise (m) from second differences along rows, which cancel planar slopes.

    ``z``: ``(H, W)`` metres; only triples of valid neighbours count. Robust (MAD), on at
    most ``NOISE_ROWS`` evenly spaced rows.
    """
    if z.shape[1] < 3:
        return 0.0
    if z.shape[0] > NOISE_ROWS:
        keep = np.linspace(0, z.shape[0] - 1, NOISE_ROWS).astype(np.intp)
        z, valid = z[keep], valid[keep]
    ok = valid[:, :-2] & valid[:, 1:-1] & valid[:, 2:]
    d2 = (z[:, :-2] - 2.0 * z[:, 1:-1] + z[:, 2:])[ok]
    if len(d2) < 10:
        return 0.0
    # drop jumps between surfaces (edges) before the robust spread
    med = _median(np.abs(d2))
    d2 = d2[np.abs(d2) <= 6.0 * max(med, 1e-4)]
    return 1.4826 * _median(np.abs(d2 - _median(d2))) / math.sqrt(6.0)


def _median(x: NDArray[np.float64]) -> float:
    """The (upper) median by one partition: numpy's median costs more on small arrays."""
    k = len(x) // 2
    return float(np.partition(x, k)[k])


def _support_plane(
    pts: NDArray[np.float64],
    rows: NDArray[np.intp],
    height: int,
    sigma: float,
    rng: np.random.Generator,
) -> tuple[NDArray[np.bool_], NDArray[np.float64]] | None:
    """Inliers and upward normal of a receding near-horizontal plane in the bottom band."""
    band = rows >= (1.0 - SUPPORT_BAND) * height
    cand = pts[band]
    if len(cand) < max(MIN_POINTS, SUPPORT_MIN_FRACTION * len(pts)):
        return None
    # a floor or desk top below the object comes nearer row by row: without that trend in
    # the band there is no support to find (and no need for RANSAC)
    band_rows = rows[band].astype(np.float64)
    if np.ptp(band_rows) == 0 or np.ptp(cand[:, 2]) == 0:
        return None
    if float(np.corrcoef(band_rows, cand[:, 2])[0, 1]) > SUPPORT_MAX_ROW_DEPTH_CORR:
        return None
    idx = rng.integers(0, len(cand), size=(RANSAC_ITERS, 3))
    a, b, c = cand[idx[:, 0]], cand[idx[:, 1]], cand[idx[:, 2]]
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1)
    ok = norms > 1e-9
    if not ok.any():
        return None
    normals = normals[ok] / norms[ok, None]
    a = a[ok]
    upright = np.abs(normals[:, 1]) >= math.cos(math.radians(SUPPORT_MAX_TILT_DEG))
    if not upright.any():
        return None
    normals, a = normals[upright], a[upright]
    step = max(1, len(cand) // SUPPORT_SCORE_POINTS)
    score_pts = cand[::step]
    tol = SUPPORT_TOL_M + 3.0 * sigma
    dist = np.abs(normals @ score_pts.T - np.einsum("kj,kj->k", normals, a)[:, None])
    counts = (dist < tol).sum(axis=1)
    best = int(np.argmax(counts))
    n, p0 = normals[best], a[best]
    inl = np.abs((pts - p0) @ n) < tol
    frac = float(inl.mean())
    if frac < SUPPORT_MIN_FRACTION or frac > 0.8:
        return None
    # a floor or desk top recedes from the camera: its inliers span depth, unlike a
    # horizontal slice through an upright object (which only spans noise)
    zin = pts[inl, 2]
    spread = float(np.percentile(zin, 90) - np.percentile(zin, 10))
    if spread < max(0.15, 6.0 * sigma):
        return None
    # ... and covers an area, not a line: a plane through one edge of an upright face has
    # inliers only along that edge
    band_inl = inl[band]
    if band_inl.mean() < SUPPORT_MIN_BAND_SHARE:
        return None
    flat = pts[inl] - pts[inl].mean(axis=0)
    flat -= np.outer(flat @ n, n)
    spreads = np.sqrt(np.linalg.eigvalsh(np.cov(flat.T))[1:])  # in-plane, smaller first
    if spreads[0] < SUPPORT_MIN_WIDTH_RATIO * spreads[1]:
        return None
    # what stands on the plane is above it (y points down in the camera frame)
    up = -n if n[1] > 0 else n
    return inl, up


def _layers(z: NDArray[np.float64], sigma: float) -> list[NDArray[np.intp]]:
    """Indices of the depth layers of ``z`` (1-D metres), nearest first.

    Layers are split at empty bins and at valleys of the smoothed depth histogram that fall
    below a quarter of the smaller neighbouring peak (two surfaces blurred by noise).
    """
    med = _median(z)
    bw = max(0.01, LAYER_REL_BIN * med, 1.0 * sigma)
    lo = float(z.min())
    bins = np.floor((z - lo) / bw).astype(np.intp)
    counts = np.bincount(bins).astype(np.float64)
    smooth = np.convolve(np.pad(counts, 1), np.array([0.25, 0.5, 0.25]), mode="valid")
    floor_count = max(1.5, LAYER_MIN_BIN_FRACTION * len(z))
    cut = np.zeros(len(counts), dtype=bool)  # True where a layer boundary bin lies
    cut |= smooth < floor_count
    # valleys between peaks: only local minima can be one, so visit those alone
    n = len(smooth)
    if n >= 3:
        empty = np.flatnonzero(cut)
        inner = smooth[1:-1]
        minima = np.flatnonzero((inner <= smooth[:-2]) & (inner < smooth[2:]) & ~cut[1:-1]) + 1
        start = 0
        for i in minima.tolist():
            k = int(np.searchsorted(empty, i))
            if k > 0:
                start = max(start, int(empty[k - 1]) + 1)
            right_end = int(empty[k]) if k < len(empty) else n
            left = float(smooth[start:i].max()) if i > start else 0.0
            right = float(smooth[i + 1 : right_end].max()) if right_end > i + 1 else 0.0
            if smooth[i] < 0.25 * min(left, right):
                cut[i] = True
                start = i + 1
    labels = np.cumsum(np.concatenate(([True], cut[1:] != cut[:-1])) & ~cut) * ~cut
    point_layer = labels[bins]
    groups = [np.flatnonzero(point_layer == k) for k in range(1, int(labels.max()) + 1)]
    return [g for g in groups if len(g)]


def _choose_layer(
    layers: list[NDArray[np.intp]],
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    shape: tuple[int, int],
    n_total: int,
    background_aware: bool = False,
) -> NDArray[np.intp]:
    h, w = shape
    # centrality weight: the object fills the centre of its crop
    wr = np.exp(-(((rows + 0.5) / h - 0.5) ** 2) / (2 * 0.25**2))
    wc = np.exp(-(((cols + 0.5) / w - 0.5) ** 2) / (2 * 0.25**2))
    weight = wr * wc
    big = [g for g in layers if len(g) >= LAYER_MIN_FRACTION * n_total] or layers
    scores = np.array([weight[g].sum() for g in big])
    # nearer layers win unless a farther one explains the centre much better
    best = 0
    for i in range(1, len(big)):
        if scores[i] > CENTRE_RATIO * scores[best]:
            best = i
    if background_aware and best > 0:
        # a layer that lines the crop's border is what lies behind the object (the wall seen
        # through a lamp or a chair): prefer a nearer layer that does not
        h_band, w_band = max(1, round(BORDER_BAND * h)), max(1, round(BORDER_BAND * w))
        on_border = (rows < h_band) | (rows >= h - h_band) | (cols < w_band) | (cols >= w - w_band)
        border_total = max(1, int(on_border.sum()))
        share = [float(on_border[g].sum()) / border_total for g in big]
        if share[best] >= BACKGROUND_BORDER_SHARE:
            nearer = [
                i
                for i in range(best)
                if share[i] < BACKGROUND_BORDER_SHARE
                and scores[i] >= NEARER_MIN_SCORE * scores[best]
            ]
            if nearer:
                best = max(nearer, key=lambda i: scores[i])
    return big[best]


def _robust_range(x: NDArray[np.float64]) -> tuple[float, float]:
    """The EXTENT_PCT and 100 - EXTENT_PCT order statistics of ``x`` (one partition)."""
    n = len(x)
    k = min(n - 1, int(EXTENT_PCT / 100.0 * n))
    part = np.partition(x, (k, n - 1 - k))
    return float(part[k]), float(part[n - 1 - k])


@dataclass(frozen=True)
class BoxFit:
    """The fitted box: extents along three orthonormal axes (camera frame) and its centre."""

    axes: NDArray[np.float64]  # (3, 3) rows: up, u, v
    extents: tuple[float, float, float]  # along up (height), u, v
    centre: NDArray[np.float64]  # (3,)

    def corners(self) -> NDArray[np.float64]:
        """``(8, 3)`` corners in camera coordinates (metres)."""
        signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
        half = np.asarray(self.extents) / 2.0
        return np.asarray(self.centre + (signs * half) @ self.axes)


# Width of the central (100 - 2 EXTENT_PCT)% of a unit Gaussian: noise's share of a span.
_GAUSS_SPAN = 2.0 * NormalDist().inv_cdf(1.0 - EXTENT_PCT / 100.0)


def _deconvolve(span: float, noise: float) -> float:
    """A percentile span with the depth noise's contribution removed."""
    return math.sqrt(max(span**2 - (_GAUSS_SPAN * noise) ** 2, 0.0))


def _min_area_angle(
    s1: NDArray[np.float64], s2: NDArray[np.float64], degrees: NDArray[np.float64]
) -> float:
    """The angle (radians) among ``degrees`` whose rotated box has the least area.

    ``s1``, ``s2`` are already trimmed of stray points, so plain min/max spans serve.
    """
    angles = np.radians(degrees)
    c, s = np.cos(angles), np.sin(angles)
    u = s1[None, :] * c[:, None] + s2[None, :] * s[:, None]
    v = -s1[None, :] * s[:, None] + s2[None, :] * c[:, None]
    area = np.ptp(u, axis=1) * np.ptp(v, axis=1)
    return float(angles[int(np.argmin(area))])


def _trim(
    s1: NDArray[np.float64], s2: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Drop the points outside the robust range of either coordinate."""
    lo1, hi1 = _robust_range(s1)
    lo2, hi2 = _robust_range(s2)
    keep = (s1 >= lo1) & (s1 <= hi1) & (s2 >= lo2) & (s2 <= hi2)
    return s1[keep], s2[keep]


def _extents(
    pts: NDArray[np.float64], up: NDArray[np.float64], sigma: float, pixel_m: float
) -> BoxFit:
    """Height along ``up``; the two sides of the min-area rectangle in the plane below it.

    ``pixel_m`` is the footprint of one pixel at the object's depth: spans between pixel
    centres miss half a pixel on each side, which matters for small, far objects.
    """
    # an orthonormal frame (e1, e2, up) with e1 as close to the camera's x axis as possible
    e1 = np.array([1.0, 0.0, 0.0]) - up * up[0]
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    h_lo, h_hi = _robust_range(pts @ up)
    height = _deconvolve(h_hi - h_lo, sigma * abs(float(up[2])))
    height += pixel_m * (1.0 - abs(float(up[2])))
    p1, p2 = pts @ e1, pts @ e2
    step = max(1, len(pts) // ANGLE_SUBSAMPLE)
    s1, s2 = _trim(p1[::step], p2[::step])
    a = _min_area_angle(s1, s2, np.arange(0.0, 90.0, ANGLE_STEP_DEG))
    # refine around the coarse optimum
    fine = math.degrees(a) + np.arange(-ANGLE_STEP_DEG, ANGLE_STEP_DEG + 1e-9, ANGLE_STEP_DEG / 6)
    a = _min_area_angle(s1, s2, fine)
    ca, sa = math.cos(a), math.sin(a)
    dir_u = e1 * ca + e2 * sa
    dir_v = -e1 * sa + e2 * ca
    u_lo, u_hi = _robust_range(p1 * ca + p2 * sa)
    v_lo, v_hi = _robust_range(-p1 * sa + p2 * ca)
    su = _deconvolve(u_hi - u_lo, sigma * abs(float(dir_u[2])))
    sv = _deconvolve(v_hi - v_lo, sigma * abs(float(dir_v[2])))
    su += pixel_m * (1.0 - abs(float(dir_u[2])))
    sv += pixel_m * (1.0 - abs(float(dir_v[2])))
    axes = np.stack([up, dir_u, dir_v])
    mids = np.array([h_lo + h_hi, u_lo + u_hi, v_lo + v_hi]) / 2.0
    centre = axes.T @ mids
    return BoxFit(axes, (height, su, sv), centre)


def estimate_size(
    depth: NDArray[np.generic],
    depth_scale: float = 1000.0,
    intrinsics: Intrinsics = KMI_ASTRA,
    crop_xyxy: tuple[int, int, int, int] | None = None,
    mask: NDArray[np.bool_] | None = None,
    region: str = "polygon",
) -> SizeEstimate:
    """Estimate the size of the object in a depth crop (see the module docstring).

    ``depth``: ``(H, W)`` uint16 depth in sensor units (0 = no reading). Returns extents in
    metres. Raises :class:`~reasoner.errors.InvalidInput` on unusable input.
    """
    crop = prepare_crop(depth, depth_scale, intrinsics, crop_xyxy, mask, region)
    return estimate_from_crop(crop)


def estimate_from_crop(crop: Crop) -> SizeEstimate:
    """:func:`estimate_size` on a checked :class:`Crop`."""
    return explain_crop(crop)[0]


def explain_crop(crop: Crop) -> tuple[SizeEstimate, NDArray[np.float64], BoxFit]:
    """The estimate, the object's points ``(M, 3)`` and the fitted box (for plots)."""
    h, w = crop.z.shape
    flags = list(crop.flags)
    n_total = int(np.count_nonzero(crop.valid))
    # robust statistics need no more than MAX_SAMPLE points: larger crops are sampled
    pts, rows, cols = backproject(crop, MAX_SAMPLE)
    n_sample = len(pts)
    rng = np.random.default_rng(0)
    sigma = noise_sigma(crop.z, crop.valid)
    keep = np.ones(n_sample, dtype=bool)
    up = np.array([0.0, -1.0, 0.0])
    # a polygon region already excludes what the object stands on
    if crop.region == "bbox" and n_sample >= MIN_POINTS:
        support = _support_plane(pts, rows, h, sigma, rng)
        if support is not None:
            keep &= ~support[0]
            up = support[1]
            flags.append("support_plane_removed")
    idx = np.flatnonzero(keep)
    if len(idx) >= MIN_POINTS:
        layers = _layers(pts[idx, 2], sigma)
        if layers:
            chosen = _choose_layer(
                layers, rows[idx], cols[idx], (h, w), len(idx), crop.region == "bbox"
            )
            if len(layers) > 1:
                flags.append("background_removed")
            idx = idx[chosen]
    obj = pts[idx]
    if len(obj) < MIN_POINTS:
        flags.append("too_few_points")
    if len(obj) < 3:
        obj = pts
    # a polygon's edge pixels often read nothing (edge drop-outs): add the half pixel each side
    # that spans between pixel centres miss; a bbox's edges are background, not the object
    pixel_m = _median(obj[:, 2]) / crop.intrinsics.fx if crop.region == "polygon" else 0.0
    box = _extents(obj, up, sigma, pixel_m)
    dims = sorted((max(e, 0.0) for e in box.extents), reverse=True)
    d0, d1, d2 = float(dims[0]), float(dims[1]), float(dims[2])
    est = SizeEstimate(
        dims_m=(d0, d1, d2),
        front_area_m2=d0 * d1,
        depth_m=d2,
        width_px=w,
        height_px=h,
        points_used=round(len(obj) * n_total / n_sample),
        points_total=n_total,
        points_sampled=n_sample,
        method="default",
        flags=flags,
    )
    return est, obj, box
