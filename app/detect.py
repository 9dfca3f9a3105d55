"""One detection end to end: decode, estimate, validate, shape the answer (no HTTP here)."""

from __future__ import annotations

import base64
import binascii
import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from app.schemas import DetectionIn, DetectionJSON, SelectionIn
from perception.camera import KMI_ASTRA, Intrinsics
from perception.depth import decode_depth_png, decode_mask_png
from perception.size import DEFAULT_PRIORS, CropPriors, SizeEstimate, estimate_size
from reasoner.errors import FitMeasureError, InputTooLarge, InvalidInput
from reasoner.kb import KnowledgeBase
from reasoner.pipeline import Outcome, ReasonerConfig, validate_ranking
from reasoner.ranking import Ranking
from reasoner.selection import SelectionRule
from reasoner.validate import SizeMeasurement


@dataclass(frozen=True)
class Limits:
    max_pixels: int
    max_ranking: int
    matcher_support_dirs: tuple[str, ...] = ()
    matcher_model: str | None = None
    priors: CropPriors = DEFAULT_PRIORS


def rank_rgb(rgb_png: bytes, limits: Limits) -> Ranking:
    """The configured matcher's ranking of an RGB crop (loads the matcher on first use)."""
    if not limits.matcher_support_dirs:
        raise InvalidInput(
            "this service has no image matcher: send a ranking, or configure "
            "FITMEASURE_MATCHER_SUPPORT_DIRS"
        )
    from perception.matcher import cached_matcher, load_rgb

    matcher, support, emb = cached_matcher(limits.matcher_model, limits.matcher_support_dirs)
    ranking = matcher.rank([load_rgb(rgb_png)], support, emb)[0]
    return Ranking.of(((str(e["label"]), float(e["score"])) for e in ranking), "distance")  # type: ignore[arg-type]


def b64decode(text: str, what: str) -> bytes:
    try:
        return base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise InvalidInput(f"{what} is not valid base64: {exc}") from None


def config_for(spec: DetectionIn, defaults: ReasonerConfig) -> ReasonerConfig:
    """The request's overrides of the service's reasoner configuration."""
    rule = defaults.rule
    if spec.selection in ("always", "never"):
        rule = dataclasses.replace(rule, policy=spec.selection)
    elif isinstance(spec.selection, SelectionIn):
        rule = SelectionRule(
            epsilon=spec.selection.epsilon if spec.selection.epsilon is not None else rule.epsilon,
            min_count=spec.selection.min_count or rule.min_count,
            k=spec.selection.k or rule.k,
        )
    return ReasonerConfig(
        features=spec.features or defaults.features,
        mode=spec.mode or defaults.mode,
        rule=rule,
        soft=defaults.soft,
    )


def run_detection(
    kb: KnowledgeBase,
    spec: DetectionIn,
    depth_png: bytes,
    mask_png: bytes | None,
    defaults: ReasonerConfig,
    limits: Limits,
    rgb_png: bytes | None = None,
) -> dict[str, Any]:
    """The response body of ``POST /v1/detections`` for one detection."""
    if spec.ranking is None:
        if rgb_png is None:
            raise InvalidInput("send a ranking, or an rgb crop for the image matcher to rank")
        ranking = rank_rgb(rgb_png, limits)
    elif len(spec.ranking) > limits.max_ranking:
        raise InputTooLarge(
            f"the ranking has {len(spec.ranking)} entries, more than the limit {limits.max_ranking}"
        )
    else:
        ranking = Ranking.of(((e.label, e.score) for e in spec.ranking), spec.score_kind)
    ranking.check_labels(kb.classes)  # fail fast, before decoding anything
    intr = Intrinsics(**spec.intrinsics.model_dump()) if spec.intrinsics else KMI_ASTRA
    depth = decode_depth_png(depth_png, limits.max_pixels)
    mask = decode_mask_png(mask_png, depth.shape, limits.max_pixels) if mask_png else None
    priors = limits.priors
    field = "bbox_margin" if spec.region == "bbox" else "polygon_margin"
    if spec.region_margin is not None:
        priors = dataclasses.replace(priors, **{field: spec.region_margin})
    if spec.region_margin_px is not None:
        priors = dataclasses.replace(priors, **{f"{field}_px": spec.region_margin_px})
    est = estimate_size(depth, spec.depth_scale, intr, spec.crop_xyxy, mask, spec.region, priors)
    config = config_for(spec, defaults)
    outcome = validate_ranking(kb, ranking, measurement_of(est), config)
    return shape_response(est, outcome, config)


def measurement_of(est: SizeEstimate) -> SizeMeasurement:
    return SizeMeasurement(est.front_area_m2, est.depth_m, est.width_px, est.height_px)


def shape_response(est: SizeEstimate, outcome: Outcome, config: ReasonerConfig) -> dict[str, Any]:
    warnings = list(outcome.warnings)
    if "too_few_points" in est.flags:
        warnings.append("few depth points: the size estimate is unreliable")
    if "touches_frame_border" in est.flags:
        warnings.append("the crop touches the frame border: the object may be truncated")
    return {
        "estimate": est.as_dict(),
        "qualities": outcome.qualities.as_dict(),
        "corrected": outcome.corrected,
        "selection_reason": outcome.selection_reason,
        "features": config.features.value,
        "mode": config.mode.value,
        "plausible_classes": outcome.plausible_classes,
        "ranking": outcome.ranking.as_dicts(),
        "ruled_out": [
            {
                "label": r.label,
                "feature": r.feature.value,
                "observed": r.observed,
                "admits": list(r.admits),
                "reason": r.reason,
            }
            for r in outcome.ruled_out
        ],
        "warnings": warnings,
    }


@dataclass(frozen=True)
class Answer:
    """A finished HTTP answer: status, JSON body and whether selection corrected."""

    status: int
    body: bytes
    corrected: bool | None = None

    @property
    def media_type(self) -> str:
        return "application/json" if self.status < 400 else "application/problem+json"


def _answer(fn: Callable[[], dict[str, Any]]) -> Answer:
    from pydantic import ValidationError

    from app.problems import problem_doc, validation_doc

    try:
        result = fn()
    except FitMeasureError as exc:
        doc = problem_doc(exc)
        return Answer(doc["status"], json.dumps(doc).encode())
    except ValidationError as exc:
        doc = validation_doc(exc)
        return Answer(doc["status"], json.dumps(doc).encode())
    return Answer(200, json.dumps(result).encode(), result.get("corrected"))


def answer_multipart(
    kb: KnowledgeBase,
    spec_text: str,
    depth_png: bytes,
    mask_png: bytes | None,
    defaults: ReasonerConfig,
    limits: Limits,
    rgb: bytes | None = None,
) -> Answer:
    """``POST /v1/detections`` (multipart): the ``detection`` JSON text and the image parts."""
    return _answer(
        lambda: run_detection(
            kb,
            DetectionIn.model_validate_json(spec_text),
            depth_png,
            mask_png,
            defaults,
            limits,
            rgb,
        )
    )


def answer_json(kb: KnowledgeBase, body: bytes, defaults: ReasonerConfig, limits: Limits) -> Answer:
    """``POST /v1/detections`` (JSON): the PNGs base64-encoded in the body."""

    def run() -> dict[str, Any]:
        full = DetectionJSON.model_validate_json(body)
        depth = b64decode(full.depth_png_base64, "depth_png_base64")
        mask = b64decode(full.mask_png_base64, "mask_png_base64") if full.mask_png_base64 else None
        rgb = b64decode(full.rgb_png_base64, "rgb_png_base64") if full.rgb_png_base64 else None
        return run_detection(kb, full, depth, mask, defaults, limits, rgb)

    return _answer(run)


def answer_batch(
    kb: KnowledgeBase, body: bytes, defaults: ReasonerConfig, limits: Limits, max_batch: int
) -> Answer:
    """``POST /v1/detections/batch``: each detection's result or its problem, in order."""
    from app.problems import problem_doc
    from app.schemas import BatchIn

    def run() -> dict[str, Any]:
        batch = BatchIn.model_validate_json(body)
        if len(batch.detections) > max_batch:
            raise InputTooLarge(
                f"the batch has {len(batch.detections)} detections, more than the limit {max_batch}"
            )
        results: list[dict[str, Any]] = []
        for i, det in enumerate(batch.detections):
            try:
                depth = b64decode(det.depth_png_base64, "depth_png_base64")
                mask = (
                    b64decode(det.mask_png_base64, "mask_png_base64")
                    if det.mask_png_base64
                    else None
                )
                results.append(
                    {"index": i, "result": run_detection(kb, det, depth, mask, defaults, limits)}
                )
            except FitMeasureError as exc:
                results.append({"index": i, "problem": problem_doc(exc)})
        return {"results": results}

    answer = _answer(run)
    return Answer(answer.status, answer.body)
