"""Batch work over datasets: size estimation in parallel, evaluation tables, predictions."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from app.detect import measurement_of
from perception.camera import KMI_ASTRA, Intrinsics
from perception.depth import decode_depth_png, decode_mask_png
from perception.size import DEFAULT_PRIORS, CropPriors, SizeEstimate, estimate_size, warm_up
from reasoner.dataset import Detection
from reasoner.errors import FitMeasureError
from reasoner.kb import KnowledgeBase
from reasoner.metrics import Scores, score
from reasoner.pipeline import Outcome, ReasonerConfig, validate_ranking
from reasoner.selection import Scenario

#: Largest crop decoded in batch runs (the frame of the largest supported sensor).
BATCH_MAX_PIXELS = 4096 * 4096


def estimate_detection(
    det: Detection, method: str = "default", priors: CropPriors = DEFAULT_PRIORS
) -> SizeEstimate:
    """Decode a detection's depth crop (and mask) and estimate the object's size."""
    depth = decode_depth_png(det.depth_path.read_bytes(), BATCH_MAX_PIXELS)
    mask = None
    if det.mask_path is not None:
        mask = decode_mask_png(det.mask_path.read_bytes(), depth.shape, BATCH_MAX_PIXELS)
    intr = Intrinsics(**det.intrinsics) if det.intrinsics else KMI_ASTRA  # type: ignore[arg-type]
    if method == "paper":
        from perception.paper import estimate_size_paper

        return estimate_size_paper(depth, det.depth_scale, intr, det.crop_xyxy, mask, det.region)
    return estimate_size(depth, det.depth_scale, intr, det.crop_xyxy, mask, det.region, priors)


def _estimate_one(args: tuple[Detection, str, CropPriors]) -> SizeEstimate | str:
    det, method, priors = args
    try:
        return estimate_detection(det, method, priors)
    except (FitMeasureError, OSError) as exc:
        return f"{type(exc).__name__}: {exc}"


def _init_worker() -> None:
    # one BLAS thread per process: the hot path is small matrix products (see perception)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    warm_up()  # load the compiled kernels before the first detection


def estimate_all(
    dets: Sequence[Detection],
    method: str = "default",
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
    priors: CropPriors = DEFAULT_PRIORS,
) -> list[SizeEstimate | str]:
    """Estimates (or error messages) in dataset order, on ``workers`` processes."""
    workers = workers or min(len(dets), os.cpu_count() or 1, 8) or 1
    jobs = [(d, method, priors) for d in dets]
    if workers == 1 or len(dets) < 8:
        out = []
        for j in jobs:
            out.append(_estimate_one(j))
            if progress:
                progress(1)
        return out
    results: list[SizeEstimate | str] = []
    with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker) as pool:
        for r in pool.map(_estimate_one, jobs, chunksize=8):
            results.append(r)
            if progress:
                progress(1)
    return results


@dataclass(frozen=True)
class Row:
    """One line of an evaluation table."""

    name: str
    features: str | None
    scenario: str | None
    mode: str | None
    scores: Scores

    def as_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "features": self.features,
            "scenario": self.scenario,
            "mode": self.mode,
            **self.scores.as_dict(),
        }


def run_config(
    kb: KnowledgeBase,
    dets: Sequence[Detection],
    estimates: Sequence[SizeEstimate | str],
    config: ReasonerConfig,
    scenario: Scenario,
) -> list[Outcome | None]:
    """Validate every detection under one configuration (None where estimation failed)."""
    out: list[Outcome | None] = []
    for det, est in zip(dets, estimates, strict=True):
        if isinstance(est, str):
            out.append(None)
            continue
        out.append(
            validate_ranking(kb, det.ranking, measurement_of(est), config, scenario, det.label)
        )
    return out


def score_outcomes(dets: Sequence[Detection], outcomes: Sequence[Outcome | None]) -> Scores:
    """Metrics of validated rankings; a detection without an estimate keeps its ML ranking."""
    truths = [d.label or "" for d in dets]
    rankings = [
        (o.ranking if o is not None else d.ranking).labels()
        for d, o in zip(dets, outcomes, strict=True)
    ]
    return score(truths, rankings)


def ml_scores(dets: Sequence[Detection]) -> Scores:
    return score([d.label or "" for d in dets], [d.ranking.labels() for d in dets])
