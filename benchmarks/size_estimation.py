"""Size estimation on kmi-sim-dev: the default estimator against the paper's, side by side.

Prints area-bin accuracy (the paper's T on estimated vs true front area), median relative
front-area error, thickness-bin agreement and per-crop latency (median, p95, points/s) for
both methods on the crops both can run (the paper's pipeline only on crops of at most
--paper-max-points valid points: its outlier removal is quadratic), then the default on all
crops, then how the default scales with crop size on one core.

    .venv/bin/python benchmarks/size_estimation.py [--bench DIR] [--paper-max-points 8000]
"""

from __future__ import annotations

import argparse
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
from perception.size import estimate_size  # noqa: E402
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


def run_one(args: tuple[Detection, str]) -> tuple[str, float, float, float, int]:
    """(id, front area, depth, seconds, points) for one detection and method."""
    det, method = args
    depth, intr = _load(det)
    fn = estimate_size_paper if method == "paper" else estimate_size
    t0 = time.perf_counter()
    est = fn(depth, det.depth_scale, intr, det.crop_xyxy, None, det.region)
    dt = time.perf_counter() - t0
    return det.id, est.front_area_m2, est.depth_m, dt, est.points_total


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


def points(det: Detection) -> int:
    depth, _ = _load(det)
    return int((depth > 0).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bench", type=Path, default=ROOT.parent / "shared/bench/kmi-sim-dev")
    parser.add_argument("--paper-max-points", type=int, default=8000)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--limit", type=int, default=None, help="Only the first N detections.")
    parser.add_argument(
        "--paper-large",
        type=int,
        default=0,
        help="Also time the paper's pipeline on this many larger crops (10k-60k points; slow).",
    )
    args = parser.parse_args()
    dets = list(read_jsonl(args.bench))[: args.limit]
    small = [d for d in dets if points(d) <= args.paper_max_points]
    print(f"{len(dets)} detections; {len(small)} with at most {args.paper_max_points} valid points")
    with ProcessPoolExecutor(args.workers) as pool:
        t0 = time.time()
        paper = list(pool.map(run_one, [(d, "paper") for d in small], chunksize=4))
        wall = time.time() - t0
        print(
            f"(paper pipeline: {wall:.1f} s wall on {len(small)} crops, {args.workers} processes)"
        )
    default_small = [run_one((d, "default")) for d in small]
    a = summarise("paper, small crops", small, paper)
    b = summarise("default, same crops", small, default_small)
    print(
        f"-> area-bin accuracy +{(b['area_bin_acc'] - a['area_bin_acc']) * 100:.1f} points, "
        f"median per-crop time {a['median_ms'] / b['median_ms']:.0f}x lower, "
        f"total time {sum(r[3] for r in paper) / sum(r[3] for r in default_small):.0f}x lower"
    )
    summarise("default, all crops", dets, [run_one((d, "default")) for d in dets])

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
