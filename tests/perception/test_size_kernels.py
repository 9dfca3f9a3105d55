"""The compiled kernels of the size estimator against plain numpy on the same inputs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from perception import size_kernels as K

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
values = hnp.arrays(np.float64, st.integers(1, 300), elements=finite)


@settings(max_examples=60, deadline=None)
@given(values, st.data())
def test_order_statistics_match_a_sort(x: np.ndarray, data: st.DataObject) -> None:
    k = data.draw(st.integers(0, len(x) - 1))
    before = x.copy()
    assert K.order_stat(x, k) == np.sort(x)[k]
    assert np.array_equal(x, before)  # the input is left alone
    lo, hi = K.robust_range(x)
    j = min(len(x) - 1, int(K.EXTENT_PCT / 100.0 * len(x)))
    assert (lo, hi) == (np.sort(x)[j], np.sort(x)[len(x) - 1 - j])


def test_robust_range_on_many_ties_and_long_inputs() -> None:
    x = np.round(np.random.default_rng(0).normal(size=20_000), 1)  # k > 64: partition path
    j = int(K.EXTENT_PCT / 100.0 * len(x))
    assert K.robust_range(x) == (np.sort(x)[j], np.sort(x)[-1 - j])


@settings(max_examples=40, deadline=None)
@given(
    st.integers(K.SELECT_HIST_MIN, 6000),
    st.integers(0, 2**16),
    st.sampled_from(["normal", "quantised", "sorted", "outliers", "constant", "infinite"]),
    st.floats(0.0, 1.0),
)
def test_long_order_statistics_match_a_sort(n: int, seed: int, kind: str, q: float) -> None:
    # the histogram path: ties (depth is quantised), points in raster order (sorted runs),
    # a few far outliers that crowd the rest into one bin, all values equal
    rng = np.random.default_rng(seed)
    x = rng.normal(3.0, 0.2, n)
    if kind == "quantised":
        x = np.round(x, 3)
    elif kind == "sorted":
        x = np.sort(x)
    elif kind == "outliers":
        x[: max(1, n // 100)] = 1e3
    elif kind == "constant":
        x[:] = 2.5
    elif kind == "infinite":
        x[::50] = np.inf
    k = int(q * (n - 1))
    before = x.copy()
    assert K.order_stat(x, k) == np.sort(x)[k]
    assert np.array_equal(x, before)
    j = min(n - 1, int(K.EXTENT_PCT / 100.0 * n))
    assert K.robust_range(x) == (np.sort(x)[j], np.sort(x)[n - 1 - j])


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(np.float64, (3, 3), elements=st.floats(-10, 10)))
def test_symmetric_eigen_decomposition_matches_lapack(a: np.ndarray) -> None:
    sym = (a + a.T) / 2
    vals, vecs = K._eigh3(sym)
    assert vals == pytest.approx(np.linalg.eigvalsh(sym), abs=1e-7 * (1 + np.abs(sym).max()))
    assert vecs.T @ vecs == pytest.approx(np.eye(3), abs=1e-9)
    assert sym @ vecs == pytest.approx(vecs * vals, abs=1e-6 * (1 + np.abs(sym).max()))


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 2000), st.integers(0, 2**16))
def test_hull_filter_keeps_the_min_area_rectangle(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    s1, s2 = rng.normal(size=n) * rng.uniform(0.1, 2), rng.normal(size=n)
    f1, f2 = K._hull_candidates(s1, s2)
    assert len(f1) <= n
    degrees = np.arange(0.0, 90.0, 1.5)
    assert K._min_area_angle(f1, f2, degrees) == K._min_area_angle(s1, s2, degrees)
    for d in np.radians(degrees):  # every direction's extent survives the filter
        u, fu = s1 * np.cos(d) + s2 * np.sin(d), f1 * np.cos(d) + f2 * np.sin(d)
        assert (fu.min(), fu.max()) == (u.min(), u.max())


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 90), st.integers(1, 90), st.integers(1, 5000), st.integers(0, 2**16))
def test_sampling_takes_pixels_evenly_in_raster_order(h: int, w: int, cap: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    valid = rng.random((h, w)) < 0.7
    z = np.where(valid, rng.uniform(0.5, 5.0, (h, w)), 0.0)
    pts, rows, cols, n_total = K.sample_points(z, valid, 10, 20, 500.0, 510.0, 320.0, 240.0, cap)
    r, c = np.nonzero(valid)
    assert n_total == len(r)
    if len(r) > cap:
        pick = np.linspace(0, len(r) - 1, cap).astype(np.intp)
        r, c = r[pick], c[pick]
    assert np.array_equal(rows, r) and np.array_equal(cols, c)
    zz = z[r, c]
    assert pts[:, 0] == pytest.approx((c + 10 - 320.0) * zz / 500.0)
    assert pts[:, 1] == pytest.approx((r + 20 - 240.0) * zz / 510.0)


def test_depth_layers_split_at_gaps_nearest_first() -> None:
    rng = np.random.default_rng(0)
    z = np.concatenate([rng.normal(2.0, 0.005, 600), rng.normal(3.0, 0.005, 400)])
    labels, n = K.layers(z, 0.005)
    assert n == 2
    assert set(labels[:600]) == {1} and set(labels[600:]) == {2}
    one, n1 = K.layers(rng.normal(2.0, 0.005, 500), 0.005)
    assert n1 == 1 and set(one) == {1}


def test_noise_sigma_ignores_edges_between_surfaces() -> None:
    rng = np.random.default_rng(2)
    z = 2.0 + rng.normal(0, 0.004, size=(60, 80))
    z[:, 40:] += 1.0  # a step: an edge, not noise
    assert K.noise_sigma(z, np.ones_like(z, bool)) == pytest.approx(0.004, rel=0.15)


def test_spans_uses_the_2_to_98_percent_range() -> None:
    rows = np.concatenate([np.arange(100), np.full(3, 0)]).astype(np.int64)
    assert K._int_span(rows, 100) == pytest.approx(96, abs=2)
    assert K._spans(rows, rows, 100, 100)
    assert not K._spans(rows // 2, rows, 100, 100)


@settings(max_examples=30, deadline=None)
@given(st.integers(3, 40), st.integers(3, 40), st.integers(0, 2**16))
def test_far_ring_matches_a_brute_force_window(h: int, w: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    z = rng.choice([2.0, 2.01, 3.5], size=(h, w)) + rng.normal(0, 0.002, (h, w))
    valid = rng.random((h, w)) > 0.2
    rows, cols = np.nonzero(valid)
    edges = K.outline(valid)
    sigma = 0.002
    far = K.far_ring(z, valid, rows.astype(np.int64), cols.astype(np.int64), sigma, edges)
    first, last, top, bottom = edges
    thr = max(K.FAR_MIN_STEP_M, K.FAR_NOISE_SIGMAS * sigma)
    r_ = K.FAR_WINDOW_PX
    near = np.where(valid, z, np.inf)
    for i, (r, c) in enumerate(zip(rows, cols, strict=True)):
        ring = min(c - first[r], last[r] - c, r - top[c], bottom[c] - r) < K.OUTLINE_RING_PX
        window = near[max(0, r - r_) : r + r_ + 1, max(0, c - r_) : c + r_ + 1]
        assert far[i] == (ring and z[r, c] - window.min() > thr)
