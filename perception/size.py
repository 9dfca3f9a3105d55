"""Physical size of the object in a depth crop: the robust, fast default estimator.

Steps (compiled kernels in :mod:`perception.size_kernels`, over at most ``MAX_SAMPLE`` of the
crop's valid pixels, sampled evenly):

1. Back-project with the crop's true pixel coordinates (``crop_xyxy``), so that a crop far
   from the principal point is not sheared (the paper's code applied the full frame's
   principal point to crop coordinates).
2. Separate the object from what is around it. In a ``bbox`` crop: remove the support plane
   (a receding near-horizontal plane in the bottom rows: floor, desk top) and a backing plane
   (a wall lining the crop's border with the object clearly in front of it). In a
   ``polygon`` crop: remove the outline ring's pixels that see past the object (an annotated
   outline runs a little outside its object).
3. Split the remaining depths into layers at density gaps (flying pixels between an object
   and the wall behind are sparse) and valleys, and keep the layer that is the object: in a
   bbox, the one that spans the box without lining its border; otherwise the nearest layer
   unless a farther one explains the crop's centre much better.
4. Extents: height from robust percentiles along the up direction (the support's normal, or
   the camera's vertical); width and depth from the minimum-area rectangle of the points
   seen from above, with the depth noise deconvolved from spans along the view.
5. Priors about the region (:class:`CropPriors`): where the object reaches the region's edge
   (holds half of it), depth cannot tell where it ends, so the region's typical margin is
   taken off (a share of the object's extent and a few pixels); where it touches the frame
   border (holds a fifth of that edge: a see-through desk cut by the border does), it is cut
   off, and its extent there is extended.

The cost is O(N) in the sampled points, so it hardly grows with the crop: about 0.1 ms for a
crop of a few hundred pixels and 0.75 ms for 480x480, on one core
(``benchmarks/size_estimation.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from perception import size_kernels as K
from perception.camera import KMI_ASTRA, Intrinsics
from perception.size_kernels import MAX_SAMPLE, MIN_POINTS, noise_sigma
from reasoner.errors import InvalidInput

__all__ = [
    "DEFAULT_PRIORS",
    "MAX_MARGIN_PX",
    "MAX_SAMPLE",
    "MIN_POINTS",
    "NO_PRIORS",
    "BoxFit",
    "Crop",
    "CropPriors",
    "SizeEstimate",
    "estimate_from_crop",
    "estimate_size",
    "explain_crop",
    "fit_box",
    "noise_sigma",
    "prepare_crop",
    "warm_up",
]


@dataclass(frozen=True)
class CropPriors:
    """What a region says about its object beyond depth.

    ``bbox_margin``, ``polygon_margin``: how far a region runs past its object on each side,
    as a share of the object's extent; ``bbox_margin_px``, ``polygon_margin_px``: a further
    margin in pixels, whatever the object's size. Taken off only where the object reaches the
    region's edge, so that depth cannot tell where the object ends (a sign flush with its
    wall; a tight mask of a box). ``truncation``: how much longer than its visible part an
    object cut by the frame border is, per cut side, in the median; added only on the axis it
    is cut on.

    Sources (``kmi-sim-dev`` ground truth): a bbox is 12% wider and taller than its object in
    the median (6% a side; 3-4 px on boxes under 100 px, 20 px on boxes over 200 px: it grows
    with the object). A polygon is its object's outline dilated by a thin ring of background
    that grows more slowly: where the ring can be seen, 0.6 px on objects 20-35 px across,
    1 px at 50-80 px, 2.5 px over 200 px; so its margin is 1% and 1 px a side (3.5% a side,
    the earlier fraction, took 12 px off a 350 px person). ``truncation`` 0.2 was chosen on
    the split (0.15-0.3 tried; without it the median estimated/true front area of cut
    objects is 0.81). Chosen on the split, these priors score a little better there than on
    data they were not chosen on: ``benchmarks/size_estimation.py --cross-validate`` chooses
    them on each half and scores them on the other. For tight masks and a detector that
    boxes tightly, use :data:`NO_PRIORS`.
    """

    bbox_margin: float = 0.06
    polygon_margin: float = 0.01
    truncation: float = 0.2
    bbox_margin_px: float = 0.0
    polygon_margin_px: float = 1.0

    def __post_init__(self) -> None:
        for name in ("bbox_margin", "polygon_margin", "truncation"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise InvalidInput(f"{name} must lie in [0, 1], got {value}")
        for name in ("bbox_margin_px", "polygon_margin_px"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= MAX_MARGIN_PX):
                raise InvalidInput(f"{name} must lie in [0, {MAX_MARGIN_PX:g}], got {value}")

    def margin(self, region: str) -> tuple[float, float]:
        """The margin a side of a ``region``: (share of the object's extent, pixels)."""
        if region == "bbox":
            return self.bbox_margin, self.bbox_margin_px
        return self.polygon_margin, self.polygon_margin_px

    def object_share(self, region: str, size_px: int, sides: int) -> float:
        """The share of a region's ``size_px`` that its object spans where it reaches
        ``sides`` (0-2) of the region's edges on that axis (never under a half)."""
        share, px = self.margin(region)
        return max(0.5, 1.0 / (1.0 + share * sides) - px * sides / max(size_px, 1))


MAX_MARGIN_PX = 50.0  # a margin prior in pixels beyond this is not a margin
DEFAULT_PRIORS = CropPriors()
NO_PRIORS = CropPriors(0.0, 0.0, 0.0, 0.0, 0.0)
_NO_MASK = np.zeros((1, 1), np.bool_)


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
    if mask is not None and mask.shape != depth.shape:
        raise InvalidInput(f"the mask is {mask.shape}, the depth crop {depth.shape}")
    inside = np.ascontiguousarray(mask, dtype=np.bool_) if mask is not None else _NO_MASK
    z, valid, n_valid, top = K.read_depth(
        np.ascontiguousarray(depth), float(depth_scale), inside, mask is not None
    )
    if n_valid == 0:
        raise InvalidInput("the depth crop holds no reading (all pixels are 0 or masked out)")
    if n_valid < 0.3 * valid.size:
        flags.append("mostly_invalid")
    zmax = top / depth_scale
    if zmax > 100.0:
        raise InvalidInput(
            f"depth reaches {zmax:.0f} m with depth_scale {depth_scale:g}: wrong depth_scale?"
        )
    return Crop(z, valid, x0, y0, intrinsics, region, flags)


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


def fit_box(
    pts: NDArray[np.float64],
    up: NDArray[np.float64] | None = None,
    sigma: float = 0.0,
    pixel_m: float = 0.0,
) -> BoxFit:
    """The box of ``(N, 3)`` points (metres) standing along ``up`` (default: the camera's
    vertical): height along ``up``, the other two sides from the minimum-area rectangle of
    the points seen from above. ``sigma`` is the depth noise (m) to remove from spans along
    the view; ``pixel_m`` the footprint of a pixel, added once to spans across it."""
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
        raise InvalidInput("fit_box needs (N, 3) points, N >= 3")
    if not np.isfinite(pts).all():
        raise InvalidInput("fit_box needs finite points (no NaN or infinity)")
    u = np.array([0.0, -1.0, 0.0]) if up is None else np.asarray(up, dtype=np.float64)
    axes, extents, centre = K.fit_box(pts, u / np.linalg.norm(u), float(sigma), float(pixel_m))
    return BoxFit(axes, (float(extents[0]), float(extents[1]), float(extents[2])), centre)


def estimate_size(
    depth: NDArray[np.generic],
    depth_scale: float = 1000.0,
    intrinsics: Intrinsics = KMI_ASTRA,
    crop_xyxy: tuple[int, int, int, int] | None = None,
    mask: NDArray[np.bool_] | None = None,
    region: str = "polygon",
    priors: CropPriors = DEFAULT_PRIORS,
) -> SizeEstimate:
    """Estimate the size of the object in a depth crop (see the module docstring).

    ``depth``: ``(H, W)`` uint16 depth in sensor units (0 = no reading). Returns extents in
    metres. Raises :class:`~reasoner.errors.InvalidInput` on unusable input.
    """
    crop = prepare_crop(depth, depth_scale, intrinsics, crop_xyxy, mask, region)
    return _estimate(crop, priors)[0]


def estimate_from_crop(crop: Crop, priors: CropPriors = DEFAULT_PRIORS) -> SizeEstimate:
    """:func:`estimate_size` on a checked :class:`Crop`."""
    return _estimate(crop, priors)[0]


_FLAG_NAMES = (
    (K.FLAG_FAR_SIDE, "outline_background_removed"),
    (K.FLAG_SUPPORT, "support_plane_removed"),
    (K.FLAG_BACKING, "backing_plane_removed"),
    (K.FLAG_BACKGROUND, "background_removed"),
    (K.FLAG_TOO_FEW, "too_few_points"),
)
_REACH = (K.FLAG_REACH_LEFT, K.FLAG_REACH_RIGHT, K.FLAG_REACH_TOP, K.FLAG_REACH_BOTTOM)
_TOUCH = (K.FLAG_TOUCH_LEFT, K.FLAG_TOUCH_RIGHT, K.FLAG_TOUCH_TOP, K.FLAG_TOUCH_BOTTOM)


def explain_crop(
    crop: Crop, priors: CropPriors = DEFAULT_PRIORS
) -> tuple[SizeEstimate, NDArray[np.float64], BoxFit]:
    """The estimate, the object's points ``(M, 3)`` and the fitted box (for plots)."""
    est, pts, idx, box = _estimate(crop, priors)
    return est, pts[idx], box


def _estimate(
    crop: Crop, priors: CropPriors
) -> tuple[SizeEstimate, NDArray[np.float64], NDArray[np.int64], BoxFit]:
    h, w = crop.z.shape
    k = crop.intrinsics
    pts, idx, axes, extents, centre, bits, n_total = K.estimate_kernel(
        crop.z, crop.valid, crop.x0, crop.y0, k.fx, k.fy, k.cx, k.cy, crop.region == "bbox"
    )
    flags = list(crop.flags) + [name for bit, name in _FLAG_NAMES if bits & bit]
    # which edges of the region the object reaches: the region's own, where it holds half
    # of the edge (the region's margin shows there), or the frame's border, where a fifth
    # says it goes on beyond (a desk's top and one leg at the border)
    frame = (crop.x0 == 0, crop.x0 + w == k.width, crop.y0 == 0, crop.y0 + h == k.height)
    reached = [bool(bits & b) for b in _REACH]
    touched = [bool(bits & b) for b in _TOUCH]
    margin = [r and not f for r, f in zip(reached, frame, strict=True)]
    cut = [t and f for t, f in zip(touched, frame, strict=True)]
    across = (1.0 + priors.truncation * (cut[0] + cut[1])) * priors.object_share(
        crop.region, w, margin[0] + margin[1]
    )
    along = (1.0 + priors.truncation * (cut[2] + cut[3])) * priors.object_share(
        crop.region, h, margin[2] + margin[3]
    )
    if any(priors.margin(crop.region)) and any(margin):
        flags.append("region_margin_removed")
    if priors.truncation > 0 and any(cut):
        flags.append("extended_past_frame_border")
    # up is along the image's vertical, u and v lie in the ground plane (across the image)
    scaled = (float(extents[0]) * along, float(extents[1]) * across, float(extents[2]) * across)
    box = BoxFit(axes, scaled, centre)
    d0, d1, d2 = sorted((max(e, 0.0) for e in scaled), reverse=True)
    n_sample = len(pts)
    est = SizeEstimate(
        dims_m=(d0, d1, d2),
        front_area_m2=d0 * d1,
        depth_m=d2,
        width_px=w,
        height_px=h,
        points_used=round(len(idx) * n_total / max(n_sample, 1)),
        points_total=int(n_total),
        points_sampled=n_sample,
        method="default",
        flags=flags,
    )
    return est, pts, idx, box


def warm_up() -> None:
    """Load (or, the first time on a machine, compile) the kernels: a process that serves
    requests calls this once so that its first request is not the one that waits."""
    depth = np.full((24, 24), 2000, np.uint16)
    depth[:6] = 3000
    for region in ("bbox", "polygon"):
        estimate_size(depth, 1000.0, KMI_ASTRA, (300, 220, 324, 244), None, region)
