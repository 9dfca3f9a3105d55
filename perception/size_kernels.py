"""Compiled numeric kernels of the default size estimator (see :mod:`perception.size`).

Every function is a pure function over numpy arrays, compiled once by numba (and cached on
disk), so that a crop costs 0.1-0.4 ms rather than the milliseconds that a chain of small
numpy calls cost; loops stand in for numpy's matrix products so that no BLAS or LAPACK is
needed. Units: metres for coordinates and depth, pixels for rows and
columns; the camera frame has x right, y down, z forward.

The parameters below say what they stand for and why they have their value; the priors
about how a region relates to its object (margins, truncation) are not here but in
:class:`perception.size.CropPriors`, because they describe the annotation, not the sensor.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
from numba import njit
from numpy.typing import NDArray

# --- parameters -----------------------------------------------------------------------------
MAX_SAMPLE = 4000  # points estimated from; larger crops are sampled evenly in raster order
MIN_POINTS = 20  # fewer points than this make no estimate worth trusting
NOISE_ROWS = 48  # rows used to measure the depth noise ...
NOISE_VALUES = 1000  # ... and at most about this many second differences (MAD is robust)
SUPPORT_BAND = 0.3  # bottom fraction of the crop in which a support plane is sought
SUPPORT_MAX_TILT_DEG = 35.0  # the camera may pitch; the support plane stays near-horizontal
SUPPORT_MIN_FRACTION = 0.04  # a plane holding fewer points is not a support
SUPPORT_MIN_BAND_SHARE = 0.3  # a support fills much of the band below the object
SUPPORT_MIN_WIDTH_RATIO = 0.08  # its inliers spread across as well as along the view
SUPPORT_TOL_M = 0.015  # inlier distance to a plane, plus three times the depth noise
SUPPORT_MAX_ROW_DEPTH_CORR = -0.2  # a support's depth falls row by row (correlation)
RANSAC_ITERS = 48  # plane hypotheses (three random points each)
SUPPORT_SCORE_POINTS = 250  # points that score each plane hypothesis (the fit refines it)
BACKING_MAX_TILT_DEG = 60.0  # a wall behind the object faces the camera within this angle
BACKING_MIN_SHARE = 0.6  # the wall holds this share of the border band's points
BACKING_MIN_REST = 0.3  # ... and leaves at least this share of the points in front of it
BACKING_MIN_HEIGHT_M = 0.05  # what stands in front of it does so by at least this much
SPAN_MIN = 0.6  # a region is drawn around its object: the object spans this share of it
LAYER_REL_BIN = 0.01  # depth histogram bin, relative to the median depth (>= 1 cm)
LAYER_MIN_BIN_FRACTION = 0.0015  # bins below this share of points are gaps (flying pixels)
LAYER_MIN_FRACTION = 0.05  # layers smaller than this are not the object
CENTRE_RATIO = 1.5  # a farther layer must explain the centre this much better to win
BORDER_BAND = 0.04  # the crop's border band, as a share of its size
BACKGROUND_BORDER_SHARE = 0.5  # a layer holding this share of the band lines the border
NEARER_MIN_SCORE = 0.5  # a nearer layer must explain this share of the centre to be chosen
OUTLINE_RING_PX = 3  # a polygon's outline ring, in pixels (where its margin shows)
FAR_WINDOW_PX = 2  # radius of the neighbourhood a ring pixel is compared with
FAR_MIN_STEP_M = 0.03  # a ring pixel this much farther than its neighbourhood is background
FAR_NOISE_SIGMAS = 3.0  # ... or this many noise sigmas farther, whichever is more
REACH_BAND = 0.02  # a bbox's edge band, as a share of its size, for "the object reaches it"
REACH_SHARE = 0.5  # the object reaches an edge when it holds this share of its band
CUT_SHARE = 0.2  # ... and goes on past the frame's border when it holds this share there
EXTENT_PCT = 0.5  # percentile clipping of extents, each side
ANGLE_STEP_DEG = 6.0  # coarse orientation search step, refined to a sixth of it
ANGLE_SUBSAMPLE = 250  # points used to search the rectangle's orientation
SELECT_HIST_MIN = 512  # order statistics of this many values or more go through a histogram
SELECT_HIST_BINS = 1024  # ... of this many bins (8 KB of counts: they stay in cache)

# Width of the central (100 - 2 EXTENT_PCT)% of a unit Gaussian: noise's share of a span.
GAUSS_SPAN = 2.0 * NormalDist().inv_cdf(1.0 - EXTENT_PCT / 100.0)

# Bits of the ``flags`` word the kernel returns.
FLAG_SUPPORT = 1
FLAG_BACKING = 2
FLAG_BACKGROUND = 4
FLAG_FAR_SIDE = 8
FLAG_REACH_LEFT = 16
FLAG_REACH_RIGHT = 32
FLAG_REACH_TOP = 64
FLAG_REACH_BOTTOM = 128
FLAG_TOO_FEW = 256
FLAG_TOUCH_LEFT = 512  # the object holds CUT_SHARE of the edge (for the frame's border)
FLAG_TOUCH_RIGHT = 1024
FLAG_TOUCH_TOP = 2048
FLAG_TOUCH_BOTTOM = 4096

Edges = tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]

_COS_SUPPORT = math.cos(math.radians(SUPPORT_MAX_TILT_DEG))
_NO_EDGES: Edges = (np.zeros(1, np.int64),) * 4  # a bbox's edges are its sides
_COS_BACKING = math.cos(math.radians(BACKING_MAX_TILT_DEG))
_SCRAMBLE = 7919  # a prime stride: i * stride mod n visits every index once when n % it != 0


# --- small statistics -----------------------------------------------------------------------
@njit(cache=True)
def _select(a: NDArray[np.float64], k: int) -> float:
    """The ``k``-th smallest value of ``a``, found in place (Hoare's quickselect)."""
    lo, hi = 0, a.shape[0] - 1
    while lo < hi:
        mid = (lo + hi) // 2
        x, y, z = a[lo], a[mid], a[hi]
        pivot = max(min(x, y), min(max(x, y), z))  # median of three
        i, j = lo, hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            break
    return a[k]


@njit(cache=True)
def order_stat(x: NDArray[np.float64], k: int) -> float:
    """The ``k``-th smallest value of the 1-D ``x`` (``x`` untouched).

    Quickselect's comparisons are unpredictable branches; on more than a few hundred values
    a histogram finds the bin that holds rank ``k`` first (its bins are monotone in the
    value, so the rank within the bin follows from the counts below it), and quickselect
    runs on that bin's values alone: the same value, in about half the time.
    """
    n = x.shape[0]
    if n < SELECT_HIST_MIN:
        return _select(x.copy(), k)
    lo = hi = x[0]
    nan = False
    for v in x:
        lo = min(lo, v)
        hi = max(hi, v)
        nan |= v != v
    if nan or not math.isfinite(hi - lo):
        return _select(x.copy(), k)  # no bin for a NaN or an infinite value
    if lo == hi:
        return lo
    scale = SELECT_HIST_BINS / (hi - lo)
    counts = np.zeros(SELECT_HIST_BINS + 1, np.int64)  # the top value falls in the extra bin
    for v in x:
        counts[int((v - lo) * scale)] += 1
    below = 0
    b = 0
    while below + counts[b] <= k:
        below += counts[b]
        b += 1
    members = np.empty(counts[b])
    j = 0
    for v in x:
        if int((v - lo) * scale) == b:
            members[j] = v
            j += 1
    return _select(members, k - below)


@njit(cache=True)
def upper_median(x: NDArray[np.float64]) -> float:
    """The (upper) median of the 1-D ``x``."""
    return order_stat(x, x.shape[0] // 2)


@njit(cache=True)
def robust_range(x: NDArray[np.float64]) -> tuple[float, float]:
    """The EXTENT_PCT and 100 - EXTENT_PCT order statistics of the 1-D ``x``.

    ``k`` is small (0.5% of the points), so one pass keeps the ``k + 1`` smallest and
    largest values in two short sorted buffers instead of partitioning twice. The pass visits
    the values in a scrambled order: points in raster order rise or fall steadily along the
    image, and in that order nearly every value would enter a buffer.
    """
    n = x.shape[0]
    k = min(n - 1, int(EXTENT_PCT / 100.0 * n))
    if k > 64:
        return order_stat(x, k), order_stat(x, n - 1 - k)
    small = np.full(k + 1, np.inf)  # ascending
    large = np.full(k + 1, -np.inf)  # descending
    stride = _SCRAMBLE % n if n % _SCRAMBLE else 1
    j = 0
    for _ in range(n):
        v = x[j]
        j += stride
        if j >= n:
            j -= n
        if v < small[k]:
            i = k
            while i > 0 and small[i - 1] > v:
                small[i] = small[i - 1]
                i -= 1
            small[i] = v
        if v > large[k]:
            i = k
            while i > 0 and large[i - 1] < v:
                large[i] = large[i - 1]
                i -= 1
            large[i] = v
    return small[k], large[k]


@njit(cache=True)
def _quantile(x: NDArray[np.float64], q: float) -> float:
    """The order statistic of rank ``floor(q (n - 1))`` of the 1-D ``x``."""
    return order_stat(x, int(q * (x.shape[0] - 1)))


@njit(cache=True)
def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


@njit(cache=True)
def _eigh3(a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Eigenvalues (ascending) and eigenvectors (columns) of a symmetric ``(3, 3)`` matrix.

    Cyclic Jacobi rotations: exact to rounding for 3x3, and free of LAPACK.
    """
    m = a.copy()
    v = np.eye(3)
    for _ in range(50):
        off = m[0, 1] ** 2 + m[0, 2] ** 2 + m[1, 2] ** 2
        if off < 1e-30 * (m[0, 0] ** 2 + m[1, 1] ** 2 + m[2, 2] ** 2 + 1e-300):
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            if abs(m[p, q]) < 1e-300:
                continue
            theta = (m[q, q] - m[p, p]) / (2.0 * m[p, q])
            t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            for k in range(3):  # m <- J^T m J
                mkp, mkq = m[k, p], m[k, q]
                m[k, p] = c * mkp - s * mkq
                m[k, q] = s * mkp + c * mkq
            for k in range(3):
                mpk, mqk = m[p, k], m[q, k]
                m[p, k] = c * mpk - s * mqk
                m[q, k] = s * mpk + c * mqk
            for k in range(3):
                vkp, vkq = v[k, p], v[k, q]
                v[k, p] = c * vkp - s * vkq
                v[k, q] = s * vkp + c * vkq
    w = np.array([m[0, 0], m[1, 1], m[2, 2]])
    order = np.argsort(w)
    return w[order], v[:, order]


@njit(cache=True)
def _centroid(p: NDArray[np.float64]) -> NDArray[np.float64]:
    sx = sy = sz = 0.0
    for i in range(p.shape[0]):
        sx += p[i, 0]
        sy += p[i, 1]
        sz += p[i, 2]
    n = max(p.shape[0], 1)
    return np.array([sx / n, sy / n, sz / n])


@njit(cache=True)
def _covariance(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Sample covariance (``ddof=1``) of ``(N, 3)`` points."""
    mu = _centroid(p)
    cxx = cxy = cxz = cyy = cyz = czz = 0.0
    for i in range(p.shape[0]):
        dx, dy, dz = p[i, 0] - mu[0], p[i, 1] - mu[1], p[i, 2] - mu[2]
        cxx += dx * dx
        cxy += dx * dy
        cxz += dx * dz
        cyy += dy * dy
        cyz += dy * dz
        czz += dz * dz
    c = np.array([[cxx, cxy, cxz], [cxy, cyy, cyz], [cxz, cyz, czz]])
    return c / max(p.shape[0] - 1, 1)


@njit(cache=True)
def _fit_plane(p: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Least-squares plane of ``(N, 3)`` points: its centroid and unit normal."""
    _, vecs = _eigh3(_covariance(p))
    return _centroid(p), vecs[:, 0].copy()


@njit(cache=True)
def _hist_span(counts: NDArray[np.int64], n: int) -> float:
    """The 2-98 percentile span of ``n`` integer coordinates given their histogram."""
    if n == 0:
        return 0.0
    lo_rank, hi_rank = int(0.02 * (n - 1)), int(0.98 * (n - 1))
    seen, lo, hi = 0, -1, 0
    for i in range(counts.shape[0]):
        seen += counts[i]
        if lo < 0 and seen > lo_rank:
            lo = i
        if seen > hi_rank:
            hi = i
            break
    return float(hi - lo)


@njit(cache=True)
def _int_span(v: NDArray[np.int64], size: int) -> float:
    """The 2-98 percentile span of integer pixel coordinates in ``[0, size)``."""
    counts = np.zeros(size, np.int64)
    for x in v:
        counts[x] += 1
    return _hist_span(counts, v.shape[0])


@njit(cache=True)
def _spans(rows: NDArray[np.int64], cols: NDArray[np.int64], h: int, w: int) -> bool:
    """Do the pixels span at least SPAN_MIN of an ``h`` x ``w`` region (2-98 percentiles)?"""
    if rows.shape[0] == 0:
        return False
    return _int_span(rows, h) >= SPAN_MIN * h and _int_span(cols, w) >= SPAN_MIN * w


# --- sampling and noise ---------------------------------------------------------------------
@njit(cache=True)
def read_depth(
    depth: NDArray[np.uint16], scale: float, mask: NDArray[np.bool_], use_mask: bool
) -> tuple[NDArray[np.float64], NDArray[np.bool_], int, int]:
    """Metric depth (``(H, W)`` metres), the valid pixels (a reading, inside ``mask`` when
    ``use_mask``), their number and the largest valid raw reading, in one pass."""
    h, w = depth.shape
    z = np.empty((h, w))
    valid = np.empty((h, w), np.bool_)
    n_valid = 0
    top = 0
    for r in range(h):
        for c in range(w):
            d = depth[r, c]
            z[r, c] = d / scale
            ok = d > 0 and (not use_mask or mask[r, c])
            valid[r, c] = ok
            if ok:
                n_valid += 1
                top = max(top, int(d))
    return z, valid, n_valid, top


@njit(cache=True)
def sample_points(
    z: NDArray[np.float64],
    valid: NDArray[np.bool_],
    x0: int,
    y0: int,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    max_points: int,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], int]:
    """Back-project valid pixels of a crop to camera points with their true pixel coordinates.

    ``z``: ``(H, W)`` metres; ``valid``: ``(H, W)``; ``(x0, y0)``: the crop's corner in the
    frame. At most ``max_points`` pixels, sampled evenly in raster order. Returns the
    ``(N, 3)`` points, their rows and columns in the crop, and the number of valid pixels.
    """
    h, w = z.shape
    n_total = 0
    for r in range(h):
        for c in range(w):
            if valid[r, c]:
                n_total += 1
    n = min(n_total, max_points)
    pts = np.empty((n, 3))
    rows = np.empty(n, np.int64)
    cols = np.empty(n, np.int64)
    if n == 0:
        return pts, rows, cols, 0
    step = (n_total - 1) / (n - 1) if n > 1 else 0.0
    seen = 0  # valid pixels passed so far
    j = 0  # next sample to take
    target = 0
    for r in range(h):
        for c in range(w):
            if not valid[r, c]:
                continue
            if seen == target and j < n:
                zz = z[r, c]
                pts[j, 0] = (c + x0 - cx) * zz / fx
                pts[j, 1] = (r + y0 - cy) * zz / fy
                pts[j, 2] = zz
                rows[j] = r
                cols[j] = c
                j += 1
                # as numpy's linspace: j * step, and the last one exactly the last pixel
                target = (int(j * step) if j < n - 1 else n_total - 1) if j < n else -1
            seen += 1
    return pts, rows, cols, n_total


@njit(cache=True)
def noise_sigma(z: NDArray[np.float64], valid: NDArray[np.bool_]) -> float:
    """Depth noise (m) from second differences along rows, which cancel planar slopes.

    ``z``: ``(H, W)`` metres; only triples of valid neighbours count. Robust (MAD), on at
    most ``NOISE_ROWS`` evenly spaced rows.
    """
    h, w = z.shape
    if w < 3:
        return 0.0
    n_rows = min(h, NOISE_ROWS, max(4, -(-NOISE_VALUES // (w - 2))))
    step = (h - 1) / (n_rows - 1) if n_rows > 1 else 0.0
    d2 = np.empty(n_rows * (w - 2))
    m = 0
    for i in range(n_rows):
        r = int(i * step) if h > n_rows else i
        for c in range(w - 2):
            if valid[r, c] and valid[r, c + 1] and valid[r, c + 2]:
                d2[m] = z[r, c] - 2.0 * z[r, c + 1] + z[r, c + 2]
                m += 1
    if m < 10:
        return 0.0
    d2 = d2[:m]
    med = upper_median(np.abs(d2))
    d2 = d2[np.abs(d2) <= 6.0 * max(med, 1e-4)]  # jumps between surfaces are edges
    centre = upper_median(d2)
    return 1.4826 * upper_median(np.abs(d2 - centre)) / math.sqrt(6.0)


# --- planes ---------------------------------------------------------------------------------
@njit(cache=True)
def _best_plane(
    cand: NDArray[np.float64], score: NDArray[np.float64], tol: float, min_abs: float, axis: int
) -> tuple[bool, NDArray[np.float64], NDArray[np.float64], int]:
    """RANSAC over triples of ``cand``: the plane whose normal has ``|n[axis]| >= min_abs``
    and that holds most of ``score`` within ``tol``. Returns (found, point, normal, count)."""
    n = cand.shape[0]
    best_count = -1
    best_p = np.zeros(3)
    best_n = np.zeros(3)
    for _ in range(RANSAC_ITERS):
        a = cand[np.random.randint(0, n)]
        b = cand[np.random.randint(0, n)]
        c = cand[np.random.randint(0, n)]
        nv = _cross(b - a, c - a)
        norm = math.sqrt(nv[0] ** 2 + nv[1] ** 2 + nv[2] ** 2)
        if norm <= 1e-9:
            continue
        nv = nv / norm
        if abs(nv[axis]) < min_abs:
            continue
        off = nv[0] * a[0] + nv[1] * a[1] + nv[2] * a[2]
        count = 0
        m = score.shape[0]
        for i in range(m):
            d = nv[0] * score[i, 0] + nv[1] * score[i, 1] + nv[2] * score[i, 2] - off
            if abs(d) < tol:
                count += 1
            elif count + (m - 1 - i) <= best_count:
                break  # cannot beat the best any more
        if count > best_count:
            best_count, best_p, best_n = count, a.copy(), nv
    return best_count >= 0, best_p, best_n, best_count


@njit(cache=True)
def _gather(pts: NDArray[np.float64], mask: NDArray[np.bool_]) -> NDArray[np.float64]:
    """``pts[mask]`` for ``(N, 3)`` points, in one pass."""
    n = 0
    for m in mask:
        if m:
            n += 1
    out = np.empty((n, 3))
    j = 0
    for i in range(mask.shape[0]):
        if mask[i]:
            out[j, 0], out[j, 1], out[j, 2] = pts[i, 0], pts[i, 1], pts[i, 2]
            j += 1
    return out


@njit(cache=True)
def _within(
    pts: NDArray[np.float64], p0: NDArray[np.float64], n: NDArray[np.float64], tol: float
) -> NDArray[np.bool_]:
    """Which of ``(N, 3)`` points lie within ``tol`` of the plane through ``p0`` normal to ``n``."""
    off = p0[0] * n[0] + p0[1] * n[1] + p0[2] * n[2]
    out = np.empty(pts.shape[0], np.bool_)
    for i in range(pts.shape[0]):
        out[i] = abs(pts[i, 0] * n[0] + pts[i, 1] * n[1] + pts[i, 2] * n[2] - off) < tol
    return out


@njit(cache=True)
def support_plane(
    pts: NDArray[np.float64], rows: NDArray[np.int64], height: int, sigma: float
) -> tuple[bool, NDArray[np.bool_], NDArray[np.float64]]:
    """Inliers and upward normal of a receding near-horizontal plane (floor, desk top) in the
    crop's bottom band. ``pts``: ``(N, 3)``; ``rows``: their rows; ``height``: crop rows."""
    n_pts = pts.shape[0]
    none = (False, np.zeros(n_pts, np.bool_), np.zeros(3))
    band = rows >= (1.0 - SUPPORT_BAND) * height
    # a floor or desk top below the object comes nearer row by row: without that trend in
    # the band there is no support to find (and no need for RANSAC)
    nb = 0
    sr = sz = 0.0
    for i in range(n_pts):
        if band[i]:
            nb += 1
            sr += rows[i]
            sz += pts[i, 2]
    if nb < max(MIN_POINTS, SUPPORT_MIN_FRACTION * n_pts):
        return none
    mr, mz = sr / nb, sz / nb
    srr = szz = srz = 0.0
    for i in range(n_pts):
        if band[i]:
            dr, dz = rows[i] - mr, pts[i, 2] - mz
            srr += dr * dr
            szz += dz * dz
            srz += dr * dz
    if srr == 0.0 or szz == 0.0:
        return none
    if srz / math.sqrt(srr * szz) > SUPPORT_MAX_ROW_DEPTH_CORR:
        return none
    cand = _gather(pts, band)
    tol = SUPPORT_TOL_M + 3.0 * sigma
    step = max(1, cand.shape[0] // SUPPORT_SCORE_POINTS)
    found, p0, n, _ = _best_plane(cand, cand[::step], tol, _COS_SUPPORT, 1)
    if not found:
        return none
    # refine by least squares on the hypothesis' inliers: triples from a narrow strip tilt
    # the plane, and the noise tolerance lets a tilted plane keep most of the strip
    band_in = _gather(cand, _within(cand, p0, n, tol))
    if band_in.shape[0] >= 3:
        p0, n = _fit_plane(band_in)
        if abs(n[1]) < _COS_SUPPORT:
            return none
    inl = _within(pts, p0, n, tol)
    n_in = 0
    n_in_band = 0
    for i in range(n_pts):
        if inl[i]:
            n_in += 1
            if band[i]:
                n_in_band += 1
    frac = n_in / n_pts
    if frac < SUPPORT_MIN_FRACTION or frac > 0.8:
        return none
    # ... and covers an area, not a line: a plane through one edge of an upright face has
    # inliers only along that edge
    if n_in_band / nb < SUPPORT_MIN_BAND_SHARE:
        return none
    # a floor or desk top recedes from the camera: its inliers span depth, unlike a
    # horizontal slice through an upright object (which only spans noise)
    flat = _gather(pts, inl)
    zin = flat[:, 2].copy()
    if _quantile(zin, 0.9) - _quantile(zin, 0.1) < max(0.15, 6.0 * sigma):
        return none
    for i in range(flat.shape[0]):
        d = (flat[i, 0] - p0[0]) * n[0] + (flat[i, 1] - p0[1]) * n[1] + (flat[i, 2] - p0[2]) * n[2]
        for a in range(3):
            flat[i, a] -= p0[a] + d * n[a]
    vals, _ = _eigh3(_covariance(flat))  # in-plane spreads: the two larger eigenvalues
    if math.sqrt(max(vals[1], 0.0)) < SUPPORT_MIN_WIDTH_RATIO * math.sqrt(max(vals[2], 0.0)):
        return none
    # what stands on the plane is above it (y points down in the camera frame)
    up = -n if n[1] > 0 else n
    return True, inl, up


@njit(cache=True)
def _on_border(
    rows: NDArray[np.int64], cols: NDArray[np.int64], h: int, w: int
) -> NDArray[np.bool_]:
    hb, wb = max(1, round(BORDER_BAND * h)), max(1, round(BORDER_BAND * w))
    return (rows < hb) | (rows >= h - hb) | (cols < wb) | (cols >= w - wb)


@njit(cache=True)
def backing_plane(
    pts: NDArray[np.float64],
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    keep: NDArray[np.bool_],
    h: int,
    w: int,
    sigma: float,
) -> tuple[bool, NDArray[np.bool_]]:
    """Points on or behind a wall that lines the crop's border, when an object stands clearly
    in front of it (a radiator, a box on a shelf) and spans the crop as a bbox's object does.

    Not found when the object is flush with the wall (a sign): removing the wall would
    remove the object.
    """
    n_pts = pts.shape[0]
    none = (False, np.zeros(n_pts, np.bool_))
    cand = _gather(pts, keep & _on_border(rows, cols, h, w))
    if cand.shape[0] < MIN_POINTS:
        return none
    tol = SUPPORT_TOL_M + 3.0 * sigma
    score = cand[:: max(1, cand.shape[0] // SUPPORT_SCORE_POINTS)]
    found, p0, n, count = _best_plane(cand, score, tol, _COS_BACKING, 2)
    if not found or count < BACKING_MIN_SHARE * score.shape[0]:
        return none
    p0, n = _fit_plane(_gather(cand, _within(cand, p0, n, tol)))
    if n[2] > 0:
        n = -n  # towards the camera
    off = p0[0] * n[0] + p0[1] * n[1] + p0[2] * n[2]
    behind = np.zeros(n_pts, np.bool_)
    rest_height = np.empty(n_pts)
    rest_rows = np.empty(n_pts, np.int64)
    rest_cols = np.empty(n_pts, np.int64)
    n_keep = 0
    n_rest = 0
    for i in range(n_pts):
        if not keep[i]:
            continue
        n_keep += 1
        height = pts[i, 0] * n[0] + pts[i, 1] * n[1] + pts[i, 2] * n[2] - off
        if height < tol:
            behind[i] = True
        else:
            rest_height[n_rest], rest_rows[n_rest], rest_cols[n_rest] = height, rows[i], cols[i]
            n_rest += 1
    if n_rest < max(MIN_POINTS, BACKING_MIN_REST * n_keep):
        return none
    if upper_median(rest_height[:n_rest]) < max(BACKING_MIN_HEIGHT_M, 2.0 * tol):
        return none
    if not _spans(rest_rows[:n_rest], rest_cols[:n_rest], h, w):
        return none
    return True, behind


# --- polygon outline ------------------------------------------------------------------------
@njit(cache=True)
def outline(valid: NDArray[np.bool_]) -> Edges:
    """First and last valid column of each row, first and last valid row of each column
    (``(H, W)`` mask; rows or columns without a valid pixel get 0 and the last index)."""
    h, w = valid.shape
    first = np.zeros(h, np.int64)
    last = np.full(h, w - 1, np.int64)
    top = np.zeros(w, np.int64)
    bottom = np.full(w, h - 1, np.int64)
    for r in range(h):
        for c in range(w):
            if valid[r, c]:
                first[r] = c
                break
        for c in range(w - 1, -1, -1):
            if valid[r, c]:
                last[r] = c
                break
    for c in range(w):
        for r in range(h):
            if valid[r, c]:
                top[c] = r
                break
        for r in range(h - 1, -1, -1):
            if valid[r, c]:
                bottom[c] = r
                break
    return first, last, top, bottom


@njit(cache=True)
def far_ring(
    z: NDArray[np.float64],
    valid: NDArray[np.bool_],
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    sigma: float,
    edges: Edges,
) -> NDArray[np.bool_]:
    """Which sample pixels of a polygon's outline ring see what lies behind the object.

    An annotated outline runs a little outside its object, so its ring shows the wall or
    the floor behind, joined to the object by flying pixels; a ring pixel much farther than
    the nearest reading around it is such background.
    """
    h, w = z.shape
    first, last, top, bottom = edges
    thr = max(FAR_MIN_STEP_M, FAR_NOISE_SIGMAS * sigma)
    r_ = FAR_WINDOW_PX
    far = np.zeros(rows.shape[0], np.bool_)
    # the window's minimum is the minimum over its columns of each column's minimum over the
    # window's rows; neighbouring ring pixels share columns, so those are computed once per
    # row (sample pixels come in raster order: ``stamp`` says which row a column's is for)
    col_min = np.empty(w)
    stamp = np.full(w, -1, np.int64)
    for i in range(rows.shape[0]):
        r, c = rows[i], cols[i]
        ring = (
            c - first[r] < OUTLINE_RING_PX
            or last[r] - c < OUTLINE_RING_PX
            or r - top[c] < OUTLINE_RING_PX
            or bottom[c] - r < OUTLINE_RING_PX
        )
        if not ring:
            continue
        r_lo, r_hi = max(0, r - r_), min(h, r + r_ + 1)
        local = np.inf
        for cc in range(max(0, c - r_), min(w, c + r_ + 1)):
            if stamp[cc] == r:
                m = col_min[cc]
            else:
                m = np.inf
                for rr in range(r_lo, r_hi):
                    if valid[rr, cc] and z[rr, cc] < m:
                        m = z[rr, cc]
                col_min[cc], stamp[cc] = m, r
            if m < local:
                local = m
        far[i] = z[r, c] - local > thr
    return far


# --- depth layers ---------------------------------------------------------------------------
@njit(cache=True)
def layers(z: NDArray[np.float64], sigma: float) -> tuple[NDArray[np.int64], int]:
    """Depth layers of the 1-D ``z`` (metres): a layer number per point (1 = nearest; 0 for
    none) and the number of layers.

    Layers are split at empty bins and at valleys of the smoothed depth histogram that fall
    below a quarter of the smaller neighbouring peak (two surfaces blurred by noise).
    """
    n_pts = z.shape[0]
    med = upper_median(z)
    bw = max(0.01, LAYER_REL_BIN * med, sigma)
    lo = z.min()
    bins = np.empty(n_pts, np.int64)
    nb = 0
    for i in range(n_pts):
        bins[i] = math.floor((z[i] - lo) / bw)
        nb = max(nb, bins[i] + 1)
    counts = np.zeros(nb)
    for b in bins:
        counts[b] += 1.0
    smooth = np.empty(nb)
    for i in range(nb):
        left = counts[i - 1] if i > 0 else 0.0
        right = counts[i + 1] if i + 1 < nb else 0.0
        smooth[i] = 0.25 * left + 0.5 * counts[i] + 0.25 * right
    floor_count = max(1.5, LAYER_MIN_BIN_FRACTION * n_pts)
    gap = smooth < floor_count  # bins no layer holds
    cut = gap.copy()
    if nb >= 3:
        # the highest bin from each bin to the next gap (the peak right of a valley)
        suffix = np.zeros(nb + 1)
        for i in range(nb - 1, -1, -1):
            suffix[i] = 0.0 if gap[i] else max(smooth[i], suffix[i + 1])
        left_peak = 0.0  # the highest bin since the last gap or cut (left of a valley)
        for i in range(nb):
            if gap[i]:
                left_peak = 0.0
                continue
            # valleys between peaks: only local minima can be one
            if 0 < i < nb - 1 and smooth[i] <= smooth[i - 1] and smooth[i] < smooth[i + 1]:
                right_peak = suffix[i + 1]
                if smooth[i] < 0.25 * min(left_peak, right_peak):
                    cut[i] = True
                    left_peak = 0.0
                    continue
            left_peak = max(left_peak, smooth[i])
    bin_layer = np.zeros(nb, np.int64)
    label = 0
    for i in range(nb):
        if cut[i]:
            continue
        if i == 0 or cut[i - 1]:
            label += 1
        bin_layer[i] = label
    point_layer = bin_layer[bins]
    # layers made only of smoothed-over empty bins hold no point: renumber without them
    size = np.zeros(label + 1, np.int64)
    for lab in point_layer:
        size[lab] += 1
    new = np.zeros(label + 1, np.int64)
    n_layers = 0
    for lab in range(1, label + 1):
        if size[lab] > 0:
            n_layers += 1
            new[lab] = n_layers
    return new[point_layer], n_layers


@njit(cache=True)
def choose_layer(
    point_layer: NDArray[np.int64],
    n_layers: int,
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    h: int,
    w: int,
    background_aware: bool,
    border_points: int,
) -> int:
    """The layer (number) that is the object. In order:

    1. In a ``bbox`` crop (``background_aware``), a layer that spans the box (SPAN_MIN of
       it both ways) and does not line its border: the box is drawn around its object, and
       what lines the border lies behind it.
    2. If the layer that explains the centre best (nearer layers win unless a farther one
       explains it CENTRE_RATIO times better) reaches across the region neither way, it is
       an occluder: a layer that spans the region wins (the object, even flush with its
       wall).
    3. In a bbox, if that layer lines the border, a nearer one off the border that explains
       a good share of the centre and reaches across one way (a lamp's pole, a chair's
       legs: the wall shows through them).
    4. Else the layer that explains the centre.

    ``border_points`` counts the border band's points before any removal.
    """
    n = point_layer.shape[0]
    size = np.zeros(n_layers + 1, np.int64)
    score = np.zeros(n_layers + 1)
    on_border = np.zeros(n_layers + 1)
    border_here = _on_border(rows, cols, h, w)
    # centrality: the object fills the centre of its crop
    wr = np.exp(-(((np.arange(h) + 0.5) / h - 0.5) ** 2) / (2 * 0.25**2))
    wc = np.exp(-(((np.arange(w) + 0.5) / w - 0.5) ** 2) / (2 * 0.25**2))
    for i in range(n):
        lab = point_layer[i]
        size[lab] += 1
        score[lab] += wr[rows[i]] * wc[cols[i]]
        if border_here[i]:
            on_border[lab] += 1.0
    big = [lab for lab in range(1, n_layers + 1) if size[lab] >= LAYER_MIN_FRACTION * n]
    if len(big) == 0:
        big = [lab for lab in range(1, n_layers + 1)]
    best = 0
    for i in range(1, len(big)):
        if score[big[i]] > CENTRE_RATIO * score[big[best]]:
            best = i
    if len(big) < 2:
        return big[best]
    # each layer's row and column histograms, in one pass, for its 2-98 percentile spans
    row_hist = np.zeros((n_layers + 1, h), np.int64)
    col_hist = np.zeros((n_layers + 1, w), np.int64)
    for i in range(n):
        row_hist[point_layer[i], rows[i]] += 1
        col_hist[point_layer[i], cols[i]] += 1
    spanning = np.zeros(len(big), np.bool_)
    one_way = np.zeros(len(big), np.bool_)  # spans the region in at least one direction
    for i in range(len(big)):
        lab = big[i]
        tall = _hist_span(row_hist[lab], size[lab]) >= SPAN_MIN * h
        wide = _hist_span(col_hist[lab], size[lab]) >= SPAN_MIN * w
        spanning[i] = tall and wide
        one_way[i] = tall or wide
    big_score = np.array([score[lab] for lab in big])
    border_total = max(1.0, float(border_here.sum()), float(border_points))
    off_border = np.array([on_border[lab] / border_total < BACKGROUND_BORDER_SHARE for lab in big])
    if background_aware:
        # a bbox is drawn around its object: a layer that spans it without lining its
        # border (which is what lies behind the object) is the object
        pick = _best_of(spanning & off_border, big_score)
        if pick >= 0:
            return big[pick]
    if not one_way[best]:
        # what explains the centre reaches across the region neither way: an occluder in
        # front of the object, which spans its region (and, flush with its wall, lines a
        # bbox's border)
        pick = _best_of(spanning, big_score)
        if pick >= 0:
            return big[pick]
    if background_aware and best > 0 and not off_border[best]:
        # the wall seen through a lamp or a chair: a nearer layer off the border wins if it
        # reaches across the box one way (a pole, legs); one that does not is an occluder
        # in front of an object flush with its wall
        nearer = np.arange(len(big)) < best
        central = big_score >= NEARER_MIN_SCORE * big_score[best]
        pick = _best_of(nearer & off_border & central & one_way, big_score)
        if pick >= 0:
            return big[pick]
    return big[best]


@njit(cache=True)
def _best_of(ok: NDArray[np.bool_], score: NDArray[np.float64]) -> int:
    """The index of the highest ``score`` where ``ok`` (the first of equals), or -1."""
    pick = -1
    for i in range(ok.shape[0]):
        if ok[i] and (pick < 0 or score[i] > score[pick]):
            pick = i
    return pick


# --- the box --------------------------------------------------------------------------------
@njit(cache=True)
def _deconvolve(span: float, noise: float) -> float:
    """A percentile span with the depth noise's contribution removed."""
    return math.sqrt(max(span**2 - (GAUSS_SPAN * noise) ** 2, 0.0))


@njit(cache=True)
def _min_area_angle(
    s1: NDArray[np.float64], s2: NDArray[np.float64], degrees: NDArray[np.float64]
) -> float:
    """The angle (radians) among ``degrees`` whose rotated rectangle has the least area."""
    best_a, best = 0.0, np.inf
    for d in degrees:
        a = math.radians(d)
        c, s = math.cos(a), math.sin(a)
        u_lo, u_hi, v_lo, v_hi = np.inf, -np.inf, np.inf, -np.inf
        for i in range(s1.shape[0]):
            u = s1[i] * c + s2[i] * s
            v = s2[i] * c - s1[i] * s
            u_lo, u_hi = min(u_lo, u), max(u_hi, u)
            v_lo, v_hi = min(v_lo, v), max(v_hi, v)
        area = (u_hi - u_lo) * (v_hi - v_lo)
        if area < best:
            best, best_a = area, a
    return best_a


@njit(cache=True)
def _hull_candidates(
    s1: NDArray[np.float64], s2: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The points that may lie on the convex hull of ``(s1, s2)`` (Akl-Toussaint).

    A rectangle's extents depend on the hull alone: points strictly inside the octagon of
    the extreme points in eight directions cannot change them, and most points are there.
    """
    n = s1.shape[0]
    if n < 16:
        return s1, s2
    # extremes, counter-clockwise: +x, +x+y, +y, -x+y, -x, -x-y, -y, +x-y (one pass)
    best = np.full(8, -np.inf)
    arg = np.zeros(8, np.int64)
    for i in range(n):
        x, y = s1[i], s2[i]
        v = (x, x + y, y, y - x, -x, -x - y, -y, x - y)
        for d in range(8):
            if v[d] > best[d]:
                best[d] = v[d]
                arg[d] = i
    ex = np.empty(8)
    ey = np.empty(8)
    for d in range(8):
        ex[d], ey[d] = s1[arg[d]], s2[arg[d]]
    keep = np.zeros(n, np.bool_)
    for i in range(n):
        inside = True
        for d in range(8):
            e = (d + 1) % 8
            ax, ay = ex[d], ey[d]
            bx, by = ex[e], ey[e]
            if ax == bx and ay == by:
                continue  # two directions share an extreme point
            if (bx - ax) * (s2[i] - ay) - (by - ay) * (s1[i] - ax) <= 0.0:
                inside = False
                break
        keep[i] = not inside
    return s1[keep], s2[keep]


@njit(cache=True)
def fit_box(
    pts: NDArray[np.float64], up: NDArray[np.float64], sigma: float, pixel_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Height along ``up``; the two sides of the min-area rectangle in the plane below it.

    ``pts``: ``(N, 3)`` metres; ``up``: unit vector; ``sigma``: depth noise (m), removed
    from spans along the view; ``pixel_m``: the footprint of one pixel at the object's depth
    (spans between pixel centres miss half a pixel on each side). Percentiles instead of
    min/max, so that noise and stray points do not inflate the box. Returns the axes
    ``(3, 3)`` (rows: up, u, v), the extents along them and the centre (camera frame).
    """
    # an orthonormal frame (e1, e2, up) with e1 as close to the camera's x axis as possible
    e1 = np.array([1.0, 0.0, 0.0]) - up * up[0]
    e1 /= math.sqrt((e1 * e1).sum())
    e2 = _cross(up, e1)
    n = pts.shape[0]
    ph, p1, p2 = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        x, y, z = pts[i, 0], pts[i, 1], pts[i, 2]
        ph[i] = x * up[0] + y * up[1] + z * up[2]
        p1[i] = x * e1[0] + y * e1[1] + z * e1[2]
        p2[i] = x * e2[0] + y * e2[1] + z * e2[2]
    h_lo, h_hi = robust_range(ph)
    height = _deconvolve(h_hi - h_lo, sigma * abs(up[2])) + pixel_m * (1.0 - abs(up[2]))
    step = max(1, n // ANGLE_SUBSAMPLE)
    s1, s2 = p1[::step].copy(), p2[::step].copy()
    lo1, hi1 = robust_range(s1)
    lo2, hi2 = robust_range(s2)
    trim = (s1 >= lo1) & (s1 <= hi1) & (s2 >= lo2) & (s2 <= hi2)
    s1, s2 = _hull_candidates(s1[trim], s2[trim])
    a = _min_area_angle(s1, s2, np.arange(0.0, 90.0, ANGLE_STEP_DEG))
    fine = math.degrees(a) + np.arange(-ANGLE_STEP_DEG, ANGLE_STEP_DEG + 1e-9, ANGLE_STEP_DEG / 6.0)
    a = _min_area_angle(s1, s2, fine)
    ca, sa = math.cos(a), math.sin(a)
    dir_u = e1 * ca + e2 * sa
    dir_v = -e1 * sa + e2 * ca
    for i in range(n):  # reuse the buffers: u in ph, v in p1
        u, v = p1[i] * ca + p2[i] * sa, p2[i] * ca - p1[i] * sa
        ph[i], p1[i] = u, v
    u_lo, u_hi = robust_range(ph)
    v_lo, v_hi = robust_range(p1)
    su = _deconvolve(u_hi - u_lo, sigma * abs(dir_u[2])) + pixel_m * (1.0 - abs(dir_u[2]))
    sv = _deconvolve(v_hi - v_lo, sigma * abs(dir_v[2])) + pixel_m * (1.0 - abs(dir_v[2]))
    axes = np.empty((3, 3))
    axes[0], axes[1], axes[2] = up, dir_u, dir_v
    mids = np.array([h_lo + h_hi, u_lo + u_hi, v_lo + v_hi]) / 2.0
    centre = mids[0] * up + mids[1] * dir_u + mids[2] * dir_v
    return axes, np.array([height, su, sv]), centre


# --- does the object reach the region's edges? ----------------------------------------------
@njit(cache=True)
def reach(
    valid: NDArray[np.bool_],
    z: NDArray[np.float64],
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    is_obj: NDArray[np.bool_],
    z_lo: float,
    z_hi: float,
    is_bbox: bool,
    edges: Edges,
) -> int:
    """Flags of the region's edges (left, right, top, bottom) that the object reaches.

    Where it does, depth cannot tell where the object ends: the region's edge bounds it. A
    bbox's edges are its sides (the object's share of the sample points in each edge band);
    a polygon's are its outline (the share of outline pixels at the object's depth).
    """
    h, w = valid.shape
    inside = np.zeros(4)  # of the points on each edge, the object's
    total = np.zeros(4)
    if is_bbox:
        bw, bh = max(1, round(REACH_BAND * w)), max(1, round(REACH_BAND * h))
        for i in range(rows.shape[0]):
            r, c = rows[i], cols[i]
            for side, d, b in ((0, c, bw), (1, w - 1 - c, bw), (2, r, bh), (3, h - 1 - r, bh)):
                if d < b:
                    total[side] += 1
                    if is_obj[i]:
                        inside[side] += 1
    else:
        first, last, top, bottom = edges
        for r in range(h):
            for side, c in ((0, first[r]), (1, last[r])):
                if valid[r, c]:
                    total[side] += 1
                    if z_lo <= z[r, c] <= z_hi:
                        inside[side] += 1
        for c in range(w):
            for side, r in ((2, top[c]), (3, bottom[c])):
                if valid[r, c]:
                    total[side] += 1
                    if z_lo <= z[r, c] <= z_hi:
                        inside[side] += 1
    bits = (FLAG_REACH_LEFT, FLAG_REACH_RIGHT, FLAG_REACH_TOP, FLAG_REACH_BOTTOM)
    touch = (FLAG_TOUCH_LEFT, FLAG_TOUCH_RIGHT, FLAG_TOUCH_TOP, FLAG_TOUCH_BOTTOM)
    out = 0
    for side in range(4):
        if total[side] >= 3 and inside[side] >= REACH_SHARE * total[side]:
            out |= bits[side]
        if total[side] >= 3 and inside[side] >= CUT_SHARE * total[side]:
            out |= touch[side]
    return out


# --- the whole estimate ---------------------------------------------------------------------
@njit(cache=True)
def estimate_kernel(
    z: NDArray[np.float64],
    valid: NDArray[np.bool_],
    x0: int,
    y0: int,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    is_bbox: bool,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.int64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    int,
    int,
]:
    """The default estimate of one crop, before the priors about its region.

    ``z``: ``(H, W)`` metres (0 = no reading); ``valid``: ``(H, W)``; ``(x0, y0)``: where
    the crop lies in the frame; intrinsics of the full frame. Returns the sampled points
    ``(N, 3)``, the indices of the object's points among them, the box's axes ``(3, 3)``,
    extents ``(3,)`` and centre ``(3,)``, the flags word and the number of valid pixels.
    """
    np.random.seed(0)  # RANSAC is deterministic: the same crop gives the same estimate
    h, w = z.shape
    pts, rows, cols, n_total = sample_points(z, valid, x0, y0, fx, fy, cx, cy, MAX_SAMPLE)
    n = pts.shape[0]
    sigma = noise_sigma(z, valid)
    keep = np.ones(n, np.bool_)
    up = np.array([0.0, -1.0, 0.0])
    flags = 0
    edges = outline(valid) if not is_bbox else _NO_EDGES
    if not is_bbox:
        # a polygon already excludes what is around the object, but for its margin
        far = far_ring(z, valid, rows, cols, sigma, edges)
        n_far = far.sum()
        if n_far > 0 and n - n_far >= MIN_POINTS:
            keep &= ~far
            flags |= FLAG_FAR_SIDE
    elif n >= MIN_POINTS:
        found, inl, up_s = support_plane(pts, rows, h, sigma)
        if found:
            keep &= ~inl
            up = up_s
            flags |= FLAG_SUPPORT
        found_b, behind = backing_plane(pts, rows, cols, keep, h, w, sigma)
        if found_b:
            keep &= ~behind
            flags |= FLAG_BACKING
    idx = np.flatnonzero(keep)
    if idx.shape[0] >= MIN_POINTS:
        point_layer, n_layers = layers(pts[idx, 2], sigma)
        if n_layers > 0:
            border_points = int(_on_border(rows, cols, h, w).sum()) if is_bbox else 0
            lab = choose_layer(
                point_layer, n_layers, rows[idx], cols[idx], h, w, is_bbox, border_points
            )
            if n_layers > 1:
                flags |= FLAG_BACKGROUND
            idx = idx[point_layer == lab]
    if idx.shape[0] < MIN_POINTS:
        flags |= FLAG_TOO_FEW
    if idx.shape[0] < 3:
        idx = np.arange(n)
    obj = pts[idx]
    # spans between pixel centres miss half a pixel on each side of a silhouette (and its
    # edge pixels often read nothing: edge drop-outs): add one pixel's footprint across
    pixel_m = upper_median(obj[:, 2]) / fx
    axes, extents, centre = fit_box(obj, up, sigma, pixel_m)
    is_obj = np.zeros(n, np.bool_)
    is_obj[idx] = True
    z_lo, z_hi = obj[:, 2].min(), obj[:, 2].max()
    flags |= reach(valid, z, rows, cols, is_obj, z_lo, z_hi, is_bbox, edges)
    return pts, idx, axes, extents, centre, flags, n_total
