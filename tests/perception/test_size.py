"""Size estimation on synthetic depth of boxes of known size, pose and distance."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from perception.camera import KMI_ASTRA, Intrinsics
from perception.size import NO_PRIORS, CropPriors, estimate_size, fit_box, noise_sigma
from reasoner.errors import InvalidInput
from tests.conftest import render_box


def _rel(a: float, b: float) -> float:
    return abs(a - b) / b


@pytest.mark.parametrize(
    ("w", "h", "d", "dist"),
    [(0.6, 1.2, 0.4, 2.5), (0.3, 0.2, 0.15, 1.2), (1.5, 0.8, 0.7, 4.0), (0.2, 0.3, 0.02, 1.5)],
)
def test_fronto_parallel_box_is_recovered(w: float, h: float, d: float, dist: float) -> None:
    depth, xyxy = render_box(w, h, d, dist)  # a tight mask: no margin to take off
    est = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="polygon", priors=NO_PRIORS)
    big, small = max(w, h), min(w, h)
    assert _rel(est.dims_m[0], big) < 0.06
    assert _rel(est.dims_m[1], small) < 0.08
    assert _rel(est.front_area_m2, w * h) < 0.12
    assert est.depth_m < 0.05  # only the front face is visible
    assert est.points_used == est.points_total


def test_yawed_box_shows_its_depth() -> None:
    depth, xyxy = render_box(0.8, 0.9, 0.5, 3.0, yaw_deg=30)
    est = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="polygon", priors=NO_PRIORS)
    assert _rel(est.dims_m[0], 0.9) < 0.08
    assert _rel(est.dims_m[1], 0.8) < 0.08
    assert 0.3 < est.depth_m < 0.55


def test_wall_behind_a_bbox_crop_is_removed() -> None:
    depth, xyxy = render_box(0.5, 0.6, 0.3, 2.0, background=3.5)
    est = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="bbox")
    # the wall lines the crop's border: removed as its plane (or, else, as a farther layer)
    assert {"backing_plane_removed", "background_removed"} & set(est.flags)
    assert _rel(est.front_area_m2, 0.3) < 0.15
    assert est.points_used < est.points_total


def test_crop_offset_avoids_shear() -> None:
    intr = KMI_ASTRA
    depth, xyxy = render_box(0.55, 0.35, 0.05, 2.0, center_px=(560.0, 120.0))
    right = estimate_size(depth, 1000.0, intr, xyxy, priors=NO_PRIORS)
    wrong = estimate_size(depth, 1000.0, intr, None, priors=NO_PRIORS)  # centred on the axis
    assert _rel(right.dims_m[0], 0.55) < 0.06
    assert "crop_position_unknown" in wrong.flags


def test_depth_scale_is_honoured() -> None:
    mm, xyxy = render_box(0.4, 0.5, 0.2, 2.0, scale=1000.0)
    tenth, _ = render_box(0.4, 0.5, 0.2, 2.0, scale=10000.0)
    a = estimate_size(mm, 1000.0, KMI_ASTRA, xyxy)
    b = estimate_size(tenth, 10000.0, KMI_ASTRA, xyxy)
    assert a.front_area_m2 == pytest.approx(b.front_area_m2, rel=0.03)


def _yaw_extents(yaw: float) -> tuple[float, ...]:
    depth, xyxy = render_box(0.7, 1.0, 0.02, 2.5, yaw_deg=yaw)
    return estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, priors=NO_PRIORS).dims_m


@settings(max_examples=15, deadline=None)
@given(st.floats(-40.0, 40.0))
def test_turning_a_panel_does_not_change_its_face(yaw: float) -> None:
    base = _yaw_extents(0.0)
    turned = _yaw_extents(yaw)
    assert turned[0] == pytest.approx(base[0], rel=0.06)
    assert turned[1] == pytest.approx(base[1], rel=0.08)


@settings(max_examples=20, deadline=None)
@given(st.floats(0.0, 360.0), st.integers(0, 2**16))
def test_rotating_the_cloud_in_the_ground_plane_keeps_its_extents(angle: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.uniform([-0.4, -0.3, -0.1], [0.4, 0.3, 0.1], size=(3000, 3)) + np.array([0, 0, 3.0])
    a = np.radians(angle)
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    centre = np.array([0, 0, 3.0])
    rotated = (pts - centre) @ rot.T + centre
    e0 = sorted(fit_box(pts).extents)
    e1 = sorted(fit_box(rotated).extents)
    assert e1 == pytest.approx(e0, rel=0.05, abs=0.01)
    assert e0 == pytest.approx([0.2, 0.6, 0.8], rel=0.03)


def test_box_corners_enclose_the_object() -> None:
    from perception.size import explain_crop, prepare_crop

    depth, xyxy = render_box(0.5, 0.4, 0.3, 2.0, yaw_deg=20)
    est, obj, box = explain_crop(prepare_crop(depth, 1000.0, KMI_ASTRA, xyxy), NO_PRIORS)
    corners = box.corners()
    assert corners.shape == (8, 3)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    inside = np.all((obj >= lo - 0.01) & (obj <= hi + 0.01), axis=1)
    assert inside.mean() > 0.97
    assert est.points_sampled == 4000
    assert len(obj) > 0.95 * 4000  # a few outline pixels of the receding side may go


def test_noise_sigma_measures_sensor_noise() -> None:
    rng = np.random.default_rng(1)
    z = 2.0 + rng.normal(0, 0.01, size=(80, 80))
    assert noise_sigma(z, np.ones_like(z, bool)) == pytest.approx(0.01, rel=0.15)
    plane = np.tile(np.linspace(2, 3, 80), (80, 1))
    assert noise_sigma(plane, np.ones_like(plane, bool)) < 1e-6


def test_bad_inputs_raise_precise_errors() -> None:
    depth, xyxy = render_box(0.4, 0.5, 0.2, 2.0)
    with pytest.raises(InvalidInput, match="no reading"):
        estimate_size(np.zeros((20, 20), np.uint16))
    with pytest.raises(InvalidInput, match="16-bit"):
        estimate_size(depth.astype(np.uint8))
    with pytest.raises(InvalidInput, match="depth_scale"):
        estimate_size(depth, 0.0, KMI_ASTRA, xyxy)
    with pytest.raises(InvalidInput, match="wrong depth_scale"):
        estimate_size(depth, 1.0, KMI_ASTRA, xyxy)
    with pytest.raises(InvalidInput, match="outside"):
        estimate_size(
            depth, 1000.0, KMI_ASTRA, (600, 400, 600 + depth.shape[1], 400 + depth.shape[0])
        )
    with pytest.raises(InvalidInput, match="larger than"):
        estimate_size(np.ones((500, 700), np.uint16))
    with pytest.raises(InvalidInput, match="focal"):
        Intrinsics(0.0, 500.0, 320.0, 240.0, 640, 480)
    with pytest.raises(InvalidInput, match="region"):
        estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="circle")
    with pytest.raises(InvalidInput, match="bbox_margin"):
        CropPriors(bbox_margin=-0.1)
    with pytest.raises(InvalidInput, match=r"\(N, 3\)"):
        fit_box(np.zeros((2, 3)))
    with pytest.raises(InvalidInput, match="finite"):
        fit_box(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, np.nan], [0.0, 1.0, 1.0]]))


def test_a_see_through_object_is_not_mistaken_for_the_wall_behind() -> None:
    depth = np.full((120, 120), 3000, np.uint16)  # a wall 3 m away fills the bbox crop
    depth[8:55, 30:90] = 2000  # a lamp's shade, 2 m away
    depth[55:120, 56:64] = 2000  # and its pole
    est = estimate_size(depth, 1000.0, KMI_ASTRA, (260, 180, 380, 300), region="bbox")
    # the lamp spans 120 x 60 pixels at 2 m: 0.42 x 0.21 m (the wall would give 0.63 x 0.63)
    assert est.dims_m[0] == pytest.approx(120 * 2.0 / KMI_ASTRA.fy, rel=0.1)
    assert est.dims_m[1] == pytest.approx(60 * 2.0 / KMI_ASTRA.fx, rel=0.1)


def _noisy(z_m: np.ndarray, sigma_m: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.round((z_m + rng.normal(0.0, sigma_m, z_m.shape)) * 1000).astype(np.uint16)


def _centred_xyxy(h: int, w: int) -> tuple[int, int, int, int]:
    x0, y0 = round(KMI_ASTRA.cx - w / 2), round(KMI_ASTRA.cy - h / 2)
    return (x0, y0, x0 + w, y0 + h)


def test_a_sign_flush_with_its_wall_loses_the_bbox_margin() -> None:
    # a 0.40 x 0.25 m sign on a wall 3 m away: depth cannot tell sign from wall, so the
    # bbox, 12% wider and taller than the sign, is all the estimator sees
    fx = KMI_ASTRA.fx
    w, h = round(0.40 * fx / 3.0 * 1.12), round(0.25 * fx / 3.0 * 1.12)
    depth = _noisy(np.full((h, w), 3.0), 0.004)
    xyxy = _centred_xyxy(h, w)
    est = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="bbox")
    raw = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="bbox", priors=NO_PRIORS)
    assert "region_margin_removed" in est.flags
    assert est.dims_m[0] == pytest.approx(0.40, rel=0.04)
    assert est.dims_m[1] == pytest.approx(0.25, rel=0.05)
    assert raw.dims_m[0] == pytest.approx(0.40 * 1.12, rel=0.04)
    assert raw.front_area_m2 / est.front_area_m2 == pytest.approx(1.12**2, rel=1e-6)


def test_an_object_separated_from_its_wall_keeps_its_extents() -> None:
    # the same bbox margin, but the wall is 1.5 m behind: the object does not reach the edges
    depth, xyxy = render_box(0.5, 0.6, 0.3, 2.0, background=3.5, pad=8)
    est = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="bbox")
    raw = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="bbox", priors=NO_PRIORS)
    assert "region_margin_removed" not in est.flags
    assert est.dims_m == raw.dims_m


def test_an_object_cut_by_the_frame_border_is_extended() -> None:
    depth, xyxy = render_box(0.8, 0.5, 0.3, 2.0, center_px=(40.0, 240.0))  # cut at x = 0
    assert xyxy[0] == 0
    cut = CropPriors(0.0, 0.0, truncation=0.25, bbox_margin_px=0.0, polygon_margin_px=0.0)
    est = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, priors=cut)
    raw = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, priors=NO_PRIORS)
    assert "touches_frame_border" in est.flags and "extended_past_frame_border" in est.flags
    # the horizontal extent is extended by a quarter; the vertical one (0.5 m) is not cut
    assert raw.dims_m[0] == pytest.approx(0.8 * 0.68, rel=0.06)  # 32 of its 80 cm are cut off
    assert est.dims_m[0] == pytest.approx(raw.dims_m[0] * 1.25, rel=1e-9)
    assert est.dims_m[1] == raw.dims_m[1] == pytest.approx(0.5, rel=0.05)


def test_a_see_through_object_cut_by_the_frame_border_is_extended() -> None:
    # a table 2 m away seen against a wall 3.5 m away, cut by the frame's left border: at the
    # border only its top (18 of 60 rows) reads, too little to say the object reaches a
    # region's edge but enough to say it goes on past the frame
    h, w = 60, 80
    z = np.full((h, w), 3.5)
    z[:18, :] = 2.0  # the top, running on past the frame border
    z[18:, 60:66] = 2.0  # the one leg in view
    depth = _noisy(z, 0.002)
    xyxy = (0, 200, w, 200 + h)
    cut = CropPriors(0.0, 0.0, truncation=0.25, bbox_margin_px=0.0, polygon_margin_px=0.0)
    est = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="bbox", priors=cut)
    raw = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="bbox", priors=NO_PRIORS)
    assert "extended_past_frame_border" in est.flags
    assert raw.dims_m[0] == pytest.approx(w * 2.0 / KMI_ASTRA.fx, rel=0.05)
    assert est.dims_m[0] == pytest.approx(raw.dims_m[0] * 1.25, rel=1e-9)
    assert est.dims_m[1] == raw.dims_m[1]  # not cut vertically


def test_a_polygon_margin_is_a_ring_of_pixels() -> None:
    # a sign flush with its wall 3 m away, its outline dilated by 2 px: the ring reads the
    # sign's depth, and 2 px come off each side whatever the sign's size
    fx = KMI_ASTRA.fx
    for width_m in (0.2, 0.8):
        w, h = round(width_m * fx / 3.0) + 4, round(0.1 * fx / 3.0) + 4
        depth = _noisy(np.full((h, w), 3.0), 0.003)
        xyxy = _centred_xyxy(h, w)
        ring = CropPriors(0.0, 0.0, 0.0, bbox_margin_px=0.0, polygon_margin_px=2.0)
        est = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="polygon", priors=ring)
        raw = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="polygon", priors=NO_PRIORS)
        assert "region_margin_removed" in est.flags
        assert est.dims_m[0] == pytest.approx(width_m, rel=0.05)
        assert est.dims_m[1] == pytest.approx(0.1, rel=0.06)
        assert est.dims_m[0] == pytest.approx(raw.dims_m[0] * (w - 4) / w, rel=1e-9)


def test_margin_priors_are_checked() -> None:
    with pytest.raises(InvalidInput, match="polygon_margin_px"):
        CropPriors(polygon_margin_px=-1.0)
    with pytest.raises(InvalidInput, match="bbox_margin_px"):
        CropPriors(bbox_margin_px=1e3)


@given(st.integers(1, 2000), st.floats(0.0, 0.3), st.floats(0.0, 10.0))
def test_the_object_share_shrinks_with_the_sides_reached(size: int, m: float, px: float) -> None:
    p = CropPriors(polygon_margin=m, polygon_margin_px=px)
    shares = [p.object_share("polygon", size, k) for k in (0, 1, 2)]
    assert shares[0] == 1.0
    assert 1.0 >= shares[1] >= shares[2] >= 0.5


def test_the_wall_in_a_polygon_outline_is_not_the_object() -> None:
    # an annotated outline 3 px outside a box 2 m away shows the wall 3.5 m away, joined to
    # the box by flying pixels
    depth, xyxy = render_box(0.4, 0.5, 0.25, 2.0, background=3.5, pad=3)
    z = depth.astype(float) / 1000
    box = z < 3.0
    near_box = np.zeros_like(box)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            near_box |= np.roll(np.roll(box, dr, 0), dc, 1)
    flying = near_box & ~box
    z[flying] = 2.7  # between the box and the wall
    polygon = _noisy(z, 0.002)
    est = estimate_size(polygon, 1000.0, KMI_ASTRA, xyxy, region="polygon", priors=NO_PRIORS)
    assert "outline_background_removed" in est.flags
    assert est.front_area_m2 == pytest.approx(0.4 * 0.5, rel=0.12)
    assert est.depth_m < 0.1


def test_a_wall_close_behind_an_object_is_removed() -> None:
    # a radiator 15 cm in front of a wall, both turned 30 degrees: wall and radiator cover
    # the same depths, so no depth layer separates them; the plane of the crop's border does
    depth, xyxy = render_box(
        1.0, 0.6, 0.05, 2.0, yaw_deg=30, background=2.2, wall_yaw_deg=30, pad=10
    )
    est = estimate_size(_noisy(depth / 1000, 0.003), 1000.0, KMI_ASTRA, xyxy, region="bbox")
    assert "backing_plane_removed" in est.flags
    assert est.dims_m[0] == pytest.approx(1.0, rel=0.1)
    assert est.dims_m[1] == pytest.approx(0.6, rel=0.1)


def test_an_occluder_in_front_of_a_bbox_object_is_not_the_object() -> None:
    depth, xyxy = render_box(0.8, 1.0, 0.4, 3.0, background=4.5, pad=8)
    h, w = depth.shape
    depth[h // 3 : h // 2, w // 3 : w // 2] = 2200  # something nearer, over the centre
    est = estimate_size(depth, 1000.0, KMI_ASTRA, xyxy, region="bbox")
    assert est.dims_m[0] == pytest.approx(1.0, rel=0.08)
    assert est.dims_m[1] == pytest.approx(0.8, rel=0.08)


def test_an_occluder_in_front_of_a_sign_flush_with_its_wall_is_not_the_sign() -> None:
    fx = KMI_ASTRA.fx
    w, h = round(0.60 * fx / 3.0 * 1.12), round(0.40 * fx / 3.0 * 1.12)
    z = np.full((h, w), 3.0)
    z[h // 3 : h // 2 + 4, w // 3 : w // 2 + 4] = 2.4  # a hand, a cable, a head in front
    est = estimate_size(_noisy(z, 0.004), 1000.0, KMI_ASTRA, _centred_xyxy(h, w), region="bbox")
    assert est.dims_m[0] == pytest.approx(0.60, rel=0.05)
    assert est.dims_m[1] == pytest.approx(0.40, rel=0.05)
