"""All settings of the service and the batch commands, in one place (``FITMEASURE_*``)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from ontology import KMI_ONTOLOGY
from perception.size import DEFAULT_PRIORS, MAX_MARGIN_PX, CropPriors
from reasoner.pipeline import Mode, ReasonerConfig
from reasoner.qualities import FeatureSet
from reasoner.selection import SelectionRule
from reasoner.validate import SoftParams

# The defaults of the reasoner are defined once, on its own types.
_CONFIG = ReasonerConfig()
_RULE = _CONFIG.rule
_SOFT = _CONFIG.soft


class Settings(BaseSettings):
    """Read from the environment (``FITMEASURE_ONTOLOGY=...``) or a ``.env`` file."""

    model_config = SettingsConfigDict(env_prefix="FITMEASURE_", env_file=".env", extra="ignore")

    ontology: Path = Field(KMI_ONTOLOGY, description="The size ontology to serve (Turtle).")
    watch_ontology: bool = Field(True, description="Reload the ontology when its file changes.")

    # prediction selection (the paper's meta-reasoning checkpoint) and validation defaults
    # ε suits L2 distances between L2-normalised EfficientNet-Lite0 embeddings (the rankings
    # of shared/bench); the paper's 0.04 suited its fine-tuned K-net. `fitmeasure tune` finds
    # the values for other matchers.
    epsilon: float = Field(
        _RULE.epsilon, description="Leave a ranking alone when its top-1 score is better than this."
    )
    min_count: int = Field(
        _RULE.min_count, ge=1, description="... and its top-1 class fills >= this many of top K."
    )
    top_k: int = Field(_RULE.k, ge=1, description="K of the selection rule.")
    features: FeatureSet = Field(_CONFIG.features, description="Default feature set.")
    mode: Mode = Field(_CONFIG.mode, description="Default validation mode.")
    soft_area_sigma: float = Field(
        _SOFT.area_sigma, gt=0, description="Soft: log-space σ of front area."
    )
    soft_depth_sigma: float = Field(
        _SOFT.depth_sigma, gt=0, description="Soft: log-space σ of depth."
    )
    soft_ratio_sigma: float = Field(
        _SOFT.ratio_sigma, gt=0, description="Soft: log-space σ of h/w."
    )
    soft_floor: float = Field(_SOFT.floor, gt=0, le=1, description="Soft: least plausibility.")
    soft_tau: float = Field(
        _SOFT.tau, ge=0, description="Soft: score units per nat of implausibility."
    )

    # size estimation: what a region says about its object (perception.size.CropPriors)
    size_bbox_margin: float = Field(
        DEFAULT_PRIORS.bbox_margin, ge=0, le=1, description="How far a bbox runs past its object."
    )
    size_polygon_margin: float = Field(
        DEFAULT_PRIORS.polygon_margin, ge=0, le=1, description="How far a polygon runs past it."
    )
    size_bbox_margin_px: float = Field(
        DEFAULT_PRIORS.bbox_margin_px, ge=0, le=MAX_MARGIN_PX, description="... and in pixels."
    )
    size_polygon_margin_px: float = Field(
        DEFAULT_PRIORS.polygon_margin_px, ge=0, le=MAX_MARGIN_PX, description="... and in pixels."
    )
    size_truncation: float = Field(
        DEFAULT_PRIORS.truncation, ge=0, le=1, description="How much longer a cut object is."
    )

    # limits
    max_upload_bytes: int = Field(8 * 1024 * 1024, description="Largest request body accepted.")
    max_pixels: int = Field(640 * 480, description="Largest depth crop, in pixels.")
    max_ranking: int = Field(5000, description="Longest ranking accepted.")
    max_batch: int = Field(256, description="Most detections in one batch request.")
    request_timeout_s: float = Field(10.0, description="Time budget of one request.")
    workers_threads: int = Field(2, description="Threads for CPU-bound work (SPARQL, batches).")
    compute_processes: int = Field(
        1, ge=0, description="Worker processes for detections (0: threads of this process)."
    )
    gil_switch_interval_s: float = Field(
        0.0005,
        gt=0,
        description="Python's thread switch interval: the default 5 ms makes the event loop "
        "wait behind a worker thread's numpy work.",
    )

    # the optional image matcher (rankings for `rgb` crops)
    matcher_support_dirs: list[Path] = Field(
        default_factory=list, description="Support images, one folder per class."
    )
    matcher_model: Path | None = Field(
        None, description="N-net/K-net checkpoint (default: baseline)."
    )

    # SPARQL endpoint and store
    sparql_update: Literal["off", "key", "open"] = "off"
    api_key: str | None = None
    sparql_timeout_s: float = 10.0
    sparql_max_results: int = 100_000
    cors_origins: list[str] = Field(default_factory=list)
    store_query_url: str | None = None
    store_update_url: str | None = None
    store_refresh_s: float = Field(5.0, gt=0, description="How often replicas re-read the store.")
    bind_host: str = Field("127.0.0.1", description="Where the server listens (set by serve).")

    def crop_priors(self) -> CropPriors:
        """The size estimator's priors these settings describe."""
        return CropPriors(
            self.size_bbox_margin,
            self.size_polygon_margin,
            self.size_truncation,
            self.size_bbox_margin_px,
            self.size_polygon_margin_px,
        )

    def reasoner_config(self) -> ReasonerConfig:
        """The reasoner configuration these settings describe."""
        return ReasonerConfig(
            features=self.features,
            mode=self.mode,
            rule=SelectionRule(self.epsilon, self.min_count, self.top_k),
            soft=SoftParams(
                self.soft_area_sigma,
                self.soft_depth_sigma,
                self.soft_ratio_sigma,
                self.soft_floor,
                self.soft_tau,
            ),
        )


@lru_cache
def get_settings() -> Settings:
    """The process's settings (cached; tests override the dependency)."""
    return Settings()
