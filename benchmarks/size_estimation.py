"""Size estimation on kmi-sim-dev: the default estimator against the paper's, side by side.

Prints area-bin accuracy (the paper's T on estimated vs true front area), median relative
front-area error, thickness-bin agreement and per-crop latency (median, p95, points/s) for
both methods on the crops both can run (the paper's pipeline only on crops of at most
--paper-max-points valid points: its outlier removal is quadratic), with the time ratios;
then the default on all crops, with and without its priors about regions, beside the
ceiling that true extents reach under the same definition of front area; then how the
default scales with crop size on one core. Both methods run in this one process, one after
the other, so their times are comparable. ``--cross-validate`` also chooses the priors about
regions (polygon margin, truncation) on each half of the split and scores them on the other,
which tells how much of the default's accuracy comes from having chosen them there.

    .venv/bin/python benchmarks/size_estimation.py [--bench DIR] [--paper-max-points 8000]
        [--paper-large N] [--cross-validate]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from perception.camera import KMI_ASTRA, Intrinsics  # noqa: E402
from perception.depth import decode_depth_png  # noqa: E402
from perception.paper import estimate_size_paper  # noqa: E402
from perception.size import (  # noqa: E402
    DEFAULT_PRIORS,
    NO_PRIORS,
    CropPriors,
    estimate_from_crop,
    estimate_size,
    prepare_crop,
    warm_up,
)
from reasoner.dataset import Detection, read_jsonl  # noqa: E402

T = (0.007, 0.05, 0.35, 0.79)  # the paper's area thresholds (m²), for scoring only
LAMBDA = (0.1, 0.2, 0.4)  # the paper's depth thresholds (m)


def area_bin(a: float) -> int:
    return int(np.searchsorted(T, a, side="right"))


def thick_bin(d: float) -> int:
    return int(np.searchsorted(LAMBDA, d, side="left"))


def _load(det: Detection) -> tuple[np.ndarray, Intrinsics]:
    depth = decode_depth_png(det.depth_path.read_bytes(), 4096 * 4096)
    intr = Intrinsics(**det.intrinsics) if det.intrinsics else KMI_ASTRA  # type: ignore[arg-type]
    return depth, intr


def run_one(
    args: tuple[Detection, str], priors: CropPriors = DEFAULT_PRIORS
) -> tuple[str, float, float, float, int]:
    """(id, front area, depth, seconds, points) for one detection and method."""
    det, method = args
    depth, intr = _load(det)
    t0 = time.perf_counter()
    if method == "paper":
        est = estimate_size_paper(depth, det.depth_scale, intr, det.crop_xyxy, None, det.region)
    else:
        est = estimate_size(depth, det.depth_scale, intr, det.crop_xyxy, None, det.region, priors)
    dt = time.perf_counter() - t0
    return det.id, est.front_area_m2, est.depth_m, dt, est.points_total


def ceiling(name: str, dets: list[Detection]) -> None:
    """Area-bin accuracy of the true extents under the same definition (two largest)."""
    ok = []
    for d in dets:
        t = sorted(d.true_dims_m or (0.0, 0.0, 0.0), reverse=True)
        ok.append(area_bin(t[0] * t[1]) == area_bin(d.true_front_area_m2 or 0))
    print(f"{name:<28} n={len(dets):<4d} area-bin acc {np.mean(ok):.3f}")


def summarise(
    name: str, dets: list[Detection], rows: list[tuple[str, float, float, float, int]]
) -> dict[str, float]:
    truth = {d.id: d for d in dets}
    acc = np.mean(
        [area_bin(a) == area_bin(truth[i].true_front_area_m2 or 0) for i, a, _, _, _ in rows]
    )
    rel = np.median([abs(a / (truth[i].true_front_area_m2 or 1) - 1) for i, a, _, _, _ in rows])
    thick = np.mean(
        [thick_bin(d) == thick_bin(truth[i].true_depth_m or 0) for i, _, d, _, _ in rows]
    )
    times = np.array([t for *_, t, _ in rows])
    pts = np.array([p for *_, p in rows])
    out = {
        "n": len(rows),
        "area_bin_acc": float(acc),
        "median_rel_area_err": float(rel),
        "thickness_bin_acc": float(thick),
        "median_ms": float(np.median(times) * 1e3),
        "p95_ms": float(np.percentile(times, 95) * 1e3),
        "points_per_s": float(pts.sum() / times.sum()),
    }
    print(
        f"{name:<28} n={out['n']:<4d} area-bin acc {out['area_bin_acc']:.3f}  "
        f"median |rel area err| {out['median_rel_area_err']:.3f}  thickness-bin acc "
        f"{out['thickness_bin_acc']:.3f}  latency median {out['median_ms']:.2f} ms  "
        f"p95 {out['p95_ms']:.2f} ms  {out['points_per_s'] / 1e6:.2f} M points/s"
    )
    return out


# the priors tried by --cross-validate (the bbox margin is measured, not chosen)
CV_POLYGON_MARGIN = (0.0, 0.01, 0.02, 0.035)
CV_POLYGON_MARGIN_PX = (0.0, 1.0, 2.0)
CV_TRUNCATION = (0.15, 0.2, 0.25, 0.3)


def cross_validate(dets: list[Detection]) -> None:
    """Choose the polygon margin and truncation on each half (by position) and score the
    choice on the other half: accuracy on data the priors were not chosen on."""
    crops = []
    for d in dets:
        depth, intr = _load(d)
        crops.append(prepare_crop(depth, d.depth_scale, intr, d.crop_xyxy, None, d.region))
    truth = np.array([area_bin(d.true_front_area_m2 or 0) for d in dets])
    grid = list(itertools.product(CV_POLYGON_MARGIN, CV_POLYGON_MARGIN_PX, CV_TRUNCATION))
    ok = {}
    for m, px, tr in grid:
        priors = dataclasses.replace(
            DEFAULT_PRIORS, polygon_margin=m, polygon_margin_px=px, truncation=tr
        )
        bins = [area_bin(estimate_from_crop(c, priors).front_area_m2) for c in crops]
        ok[(m, px, tr)] = np.array(bins) == truth
    half = np.arange(len(dets)) % 2 == 0
    held = []
    for name, train in (("even", half), ("odd", ~half)):
        best = max(grid, key=lambda g: (ok[g][train].mean(), g == _default_grid_point()))
        held.append(ok[best][~train].mean())
        print(
            f"  chosen on the {name} half: polygon margin {best[0]:g} + {best[1]:g} px, "
            f"truncation {best[2]:g}: {ok[best][train].mean():.3f} there, "
            f"{ok[best][~train].mean():.3f} on the other half"
        )
    default = ok[_default_grid_point()]
    print(
        f"  held-out accuracy {np.mean(held):.3f} (mean of the two halves); the defaults "
        f"score {default.mean():.3f} on the whole split"
    )


def _default_grid_point() -> tuple[float, float, float]:
    p = DEFAULT_PRIORS
    return (p.polygon_margin, p.polygon_margin_px, p.truncation)


def points(det: Detection) -> int:
    depth, _ = _load(det)
    return int((depth > 0).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bench", type=Path, default=ROOT.parent / "shared/bench/kmi-sim-dev")
    parser.add_argument("--paper-max-points", type=int, default=8000)
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="Processes for the paper's pipeline (times stay "
        "comparable only with 1: parallel runs share the cores).",
    )
    parser.add_argument("--limit", type=int, default=None, help="Only the first N detections.")
    parser.add_argument(
        "--paper-large",
        type=int,
        default=0,
        help="Also time the paper's pipeline on this many larger crops (10k-60k points; slow).",
    )
    parser.add_argument(
        "--cross-validate",
        action="store_true",
        help="Choose the region priors on each half of the split, score them on the other.",
    )
    args = parser.parse_args()
    dets = list(read_jsonl(args.bench))[: args.limit]
    small = [d for d in dets if points(d) <= args.paper_max_points]
    t0 = time.perf_counter()
    warm_up()
    print(f"(compiled kernels loaded in {time.perf_counter() - t0:.2f} s, once per process)")
    print(f"{len(dets)} detections; {len(small)} with at most {args.paper_max_points} valid points")
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            paper = list(pool.map(run_one, [(d, "paper") for d in small], chunksize=4))
    else:
        paper = [run_one((d, "paper")) for d in small]
    default_small = [run_one((d, "default")) for d in small]
    a = summarise("paper, small crops", small, paper)
    b = summarise("default, same crops", small, default_small)
    tp = np.array([r[3] for r in paper])
    td = np.array([r[3] for r in default_small])
    ratios = tp / td
    print(
        f"-> area-bin accuracy +{(b['area_bin_acc'] - a['area_bin_acc']) * 100:.1f} points; "
        f"per-crop time {tp.mean() / td.mean():.0f}x lower on average (total time), "
        f"{np.median(tp) / np.median(td):.0f}x at the median crop; per-crop ratio median "
        f"{np.median(ratios):.0f}x, {np.mean(ratios >= 100) * 100:.0f}% of crops at least 100x"
    )
    for lo, hi in ((0, 1000), (1000, 3000), (3000, 8001)):
        sel = [i for i, r in enumerate(paper) if lo <= r[4] < hi]
        if sel:
            print(
                f"   crops of {lo}-{hi - 1} points (n={len(sel)}): paper median "
                f"{np.median(tp[sel]) * 1e3:.2f} ms, default {np.median(td[sel]) * 1e3:.3f} ms, "
                f"{tp[sel].sum() / td[sel].sum():.0f}x"
            )
    summarise("default, all crops", dets, [run_one((d, "default")) for d in dets])
    summarise("default without priors", dets, [run_one((d, "default"), NO_PRIORS) for d in dets])
    ceiling("true extents (ceiling)", dets)

    if args.paper_large:
        sized = sorted(((points(d), d) for d in dets), key=lambda t: t[0])
        picks = [d for n, d in sized if 10_000 <= n <= 60_000]
        step = max(1, len(picks) // args.paper_large)
        print("\nthe paper's pipeline on larger crops (one process):")
        for d in picks[::step][: args.paper_large]:
            _, _, _, t_paper, n = run_one((d, "paper"))
            _, _, _, t_ours, _ = run_one((d, "default"))
            ratio = t_paper / t_ours
            ms = t_ours * 1e3
            print(f"  {n} points: paper {t_paper:.2f} s, default {ms:.2f} ms ({ratio:.0f}x)")

    if args.cross_validate:
        print("\nthe region priors chosen on one half of the split, scored on the other:")
        cross_validate(dets)

    print("\nscaling of the default on synthetic noisy crops (one core):")
    rng = np.random.default_rng(0)
    for side in (50, 100, 200, 300, 480):
        z = np.full((side, side), 2500.0) + rng.normal(0, 3, (side, side))
        z[: side // 5] = 4000  # a wall layer above the object
        depth = np.clip(z, 1, 65535).astype(np.uint16)
        reps = 30 if side <= 200 else 10
        t0 = time.perf_counter()
        for _ in range(reps):
            estimate_size(depth, 1000.0, KMI_ASTRA, (0, 0, side, side), None, "bbox")
        dt = (time.perf_counter() - t0) / reps
        rate = side * side / dt / 1e6
        print(f"  {side}x{side} ({side * side} points): {dt * 1e3:.2f} ms, {rate:.2f} M points/s")


if __name__ == "__main__":
    main()
