"""The paper's size estimator (Section 3.2), kept faithful for comparison.

Open3D point cloud of the crop treated as if it were the whole frame (the full frame's
principal point applied to crop pixel coordinates, as the published code does), keep one
point in χ = 5, statistical outlier removal at 2σ over ``n`` neighbours where ``n`` is the
number of points left (quadratic in ``n``: seconds for 10k points), then an oriented
bounding box; the smallest extent is the depth.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from perception.camera import KMI_ASTRA, Intrinsics
from perception.size import SizeEstimate, prepare_crop
from reasoner.errors import InvalidInput

CHI = 5  # keep one point in CHI
STD_RATIO = 2.0  # outlier threshold, in standard deviations


def estimate_size_paper(
    depth: NDArray[np.generic],
    depth_scale: float = 1000.0,
    intrinsics: Intrinsics = KMI_ASTRA,
    crop_xyxy: tuple[int, int, int, int] | None = None,
    mask: NDArray[np.bool_] | None = None,
    region: str = "polygon",
) -> SizeEstimate:
    """The paper's pipeline on a ``(H, W)`` uint16 depth crop. Needs Open3D."""
    import open3d as o3d  # optional heavy dependency, imported on use

    crop = prepare_crop(depth, depth_scale, intrinsics, crop_xyxy, mask, region)
    h, w = crop.z.shape
    z = np.where(crop.valid, crop.z, 0.0).astype(np.float32)
    k = crop.intrinsics
    o3d_k = o3d.camera.PinholeCameraIntrinsic(w, h, k.fx, k.fy, k.cx, k.cy)
    cloud = o3d.geometry.PointCloud.create_from_depth_image(
        o3d.geometry.Image(z),  # type: ignore[call-overload]
        o3d_k,
        depth_scale=1.0,
        depth_trunc=1e6,
    )
    total = len(cloud.points)
    cloud = cloud.uniform_down_sample(CHI)
    n = len(cloud.points)
    flags = list(crop.flags)
    if n >= 3:
        cloud, _ = cloud.remove_statistical_outlier(nb_neighbors=max(1, n - 1), std_ratio=STD_RATIO)
    pts = np.asarray(cloud.points)
    if len(pts) < 4:
        raise InvalidInput(f"too few points ({len(pts)}) left for a bounding box")
    try:
        box = cloud.get_oriented_bounding_box()
        extent = np.asarray(box.extent, dtype=float)
    except RuntimeError:  # degenerate (coplanar) cloud: axis-aligned box instead
        extent = pts.max(axis=0) - pts.min(axis=0)
        flags.append("degenerate_cloud")
    d0, d1, d2 = sorted((float(e) for e in extent), reverse=True)
    return SizeEstimate(
        dims_m=(d0, d1, d2),
        front_area_m2=d0 * d1,
        depth_m=d2,
        width_px=w,
        height_px=h,
        points_used=len(pts),
        points_total=total,
        method="paper",
        flags=flags,
    )
