"""One detection end to end: decode, estimate, validate, shape the answer (no HTTP here)."""

from __future__ import annotations

import base64
import binascii
import dataclasses
from dataclasses import dataclass
from typing import Any

from app.schemas import DetectionIn, SelectionIn
from perception.camera import KMI_ASTRA, Intrinsics
from perception.depth import decode_depth_png, decode_mask_png
from perception.size import SizeEstimate, estimate_size
from reasoner.errors import InputTooLarge, InvalidInput
from reasoner.kb import KnowledgeBase
from reasoner.pipeline import Outcome, ReasonerConfig, validate_ranking
from reasoner.ranking import Ranking
from reasoner.selection import SelectionRule
from reasoner.validate import SizeMeasurement


@dataclass(frozen=True)
class Limits:
    max_pixels: int
    max_ranking: int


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
) -> dict[str, Any]:
    """The response body of ``POST /v1/detections`` for one detection."""
    if len(spec.ranking) > limits.max_ranking:
        raise InputTooLarge(
            f"the ranking has {len(spec.ranking)} entries, more than the limit {limits.max_ranking}"
        )
    ranking = Ranking.of(((e.label, e.score) for e in spec.ranking), spec.score_kind)
    ranking.check_labels(kb.classes)  # fail fast, before decoding anything
    intr = Intrinsics(**spec.intrinsics.model_dump()) if spec.intrinsics else KMI_ASTRA
    depth = decode_depth_png(depth_png, limits.max_pixels)
    mask = decode_mask_png(mask_png, depth.shape, limits.max_pixels) if mask_png else None
    est = estimate_size(depth, spec.depth_scale, intr, spec.crop_xyxy, mask, spec.region)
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
