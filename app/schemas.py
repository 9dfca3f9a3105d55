"""Request and response bodies of the HTTP API."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from perception.size import MAX_MARGIN_PX
from reasoner.pipeline import Mode
from reasoner.qualities import Area, AspectRatio, FeatureSet, Thickness
from reasoner.ranking import ScoreKind


class RankingEntry(BaseModel):
    model_config = ConfigDict(extra="forbid")
    label: str = Field(min_length=1, max_length=200, examples=["fire_extinguisher"])
    score: float = Field(examples=[0.71])

    @field_validator("score")
    @classmethod
    def _finite(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError("score must be a finite number")
        return v


class IntrinsicsIn(BaseModel):
    """Pinhole intrinsics of the full frame (pixels)."""

    model_config = ConfigDict(extra="forbid")
    fx: float
    fy: float
    cx: float
    cy: float
    width: int = Field(ge=1, le=100_000)
    height: int = Field(ge=1, le=100_000)


class SelectionIn(BaseModel):
    """Override the selection rule: leave the ranking alone when the top-1 score is better
    than ``epsilon`` and its class fills at least ``min_count`` of the top ``k``."""

    model_config = ConfigDict(extra="forbid")
    epsilon: float | None = None
    min_count: int | None = Field(None, ge=1, le=1000)
    k: int | None = Field(None, ge=1, le=1000)


class DetectionIn(BaseModel):
    """One detection: the ML ranking and how to read its depth crop."""

    model_config = ConfigDict(extra="forbid")
    ranking: list[RankingEntry] | None = Field(
        None,
        min_length=1,
        description="Best first; labels may repeat. Leave it out and send an `rgb` crop to have "
        "the configured image matcher rank it.",
    )
    score_kind: ScoreKind = ScoreKind.DISTANCE
    intrinsics: IntrinsicsIn | None = Field(None, description="Default: the KMi Astra.")
    depth_scale: float = Field(1000.0, gt=0, le=1e7, description="Depth units per metre.")
    crop_xyxy: tuple[int, int, int, int] | None = Field(
        None, description="Where the crop lies in the frame: [x0, y0, x1, y1), x1/y1 exclusive."
    )
    region: Literal["bbox", "polygon"] = "polygon"
    region_margin: float | None = Field(
        None,
        ge=0,
        le=1,
        description="How far the region runs past the object on each side, as a share of the "
        "object's extent; taken off where depth cannot tell where the object ends. Default: the "
        "service's (FITMEASURE_SIZE_BBOX_MARGIN / FITMEASURE_SIZE_POLYGON_MARGIN); 0 for a tight "
        "mask.",
    )
    region_margin_px: float | None = Field(
        None,
        ge=0,
        le=MAX_MARGIN_PX,
        description="A further margin in pixels on each side, whatever the object's size. "
        "Default: the service's (FITMEASURE_SIZE_BBOX_MARGIN_PX / "
        "FITMEASURE_SIZE_POLYGON_MARGIN_PX); 0 for a tight mask.",
    )
    features: FeatureSet | None = None
    mode: Mode | None = None
    selection: SelectionIn | Literal["always", "never"] | None = None


class DetectionJSON(DetectionIn):
    """The ``application/json`` form: the PNGs travel base64-encoded."""

    depth_png_base64: str = Field(min_length=1, description="16-bit PNG depth crop, base64.")
    mask_png_base64: str | None = Field(None, description="8-bit PNG mask, base64.")
    rgb_png_base64: str | None = Field(None, description="RGB crop for the matcher, base64.")


class BatchIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    detections: list[DetectionJSON] = Field(min_length=1)


class EstimateOut(BaseModel):
    dims_m: list[float]
    front_area_m2: float
    depth_m: float
    width_px: int
    height_px: int
    aspect_ratio_px: float
    points_used: int
    points_total: int
    method: str
    flags: list[str]


class QualitiesOut(BaseModel):
    area: Area
    thickness: Thickness
    flat: bool
    aspect_ratio: AspectRatio


class RuledOutOut(BaseModel):
    label: str
    feature: str
    observed: str
    admits: list[str]
    reason: str


class DetectionOut(BaseModel):
    estimate: EstimateOut
    qualities: QualitiesOut
    corrected: bool
    selection_reason: str
    features: FeatureSet
    mode: Mode
    plausible_classes: list[str]
    ranking: list[RankingEntry]
    ruled_out: list[RuledOutOut]
    warnings: list[str]


class BatchItemOut(BaseModel):
    """One result of a batch: the result, or the problem that detection had."""

    index: int
    result: DetectionOut | None = None
    problem: dict[str, object] | None = None


class BatchOut(BaseModel):
    results: list[BatchItemOut]


class PlausibleOut(BaseModel):
    classes: list[str]


class ClassOut(BaseModel):
    label: str
    name: str
    iri: str
    index: int | None
    admissible: dict[str, list[str]]
    measured_min_extent_m: list[float] | None
    measured_max_extent_m: list[float] | None


class ClassesOut(BaseModel):
    classes: list[ClassOut]
