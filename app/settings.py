"""All settings of the service and the batch commands, in one place (``FITMEASURE_*``)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from ontology import KMI_ONTOLOGY


class Settings(BaseSettings):
    """Read from the environment (``FITMEASURE_ONTOLOGY=...``) or a ``.env`` file."""

    model_config = SettingsConfigDict(env_prefix="FITMEASURE_", env_file=".env", extra="ignore")

    ontology: Path = Field(KMI_ONTOLOGY, description="The size ontology to serve (Turtle).")
    watch_ontology: bool = Field(True, description="Reload the ontology when its file changes.")

    # prediction selection (the paper's meta-reasoning checkpoint) and validation defaults
    epsilon: float = Field(
        0.04, description="Leave a ranking alone when its top-1 score is better than this."
    )
    min_count: int = Field(3, ge=1, description="... and its top-1 class fills >= this many of top K.")
    top_k: int = Field(5, ge=1, description="K of the selection rule.")
    features: str = Field("area", description="Default feature set.")
    mode: Literal["hard", "soft"] = Field("hard", description="Default validation mode.")

    # limits
    max_upload_bytes: int = Field(8 * 1024 * 1024, description="Largest request body accepted.")
    max_pixels: int = Field(640 * 480, description="Largest depth crop, in pixels.")
    max_ranking: int = Field(5000, description="Longest ranking accepted.")
    max_batch: int = Field(256, description="Most detections in one batch request.")
    request_timeout_s: float = Field(10.0, description="Time budget of one request.")
    workers_threads: int = Field(4, description="Threads for CPU-bound work per process.")

    # SPARQL endpoint and store
    sparql_update: Literal["off", "key", "open"] = "off"
    api_key: str | None = None
    sparql_timeout_s: float = 10.0
    sparql_max_results: int = 100_000
    cors_origins: list[str] = Field(default_factory=list)
    store_query_url: str | None = None
    store_update_url: str | None = None


@lru_cache
def get_settings() -> Settings:
    """The process's settings (cached; tests override the dependency)."""
    return Settings()
