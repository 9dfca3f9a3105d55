"""Prometheus metrics of one application instance (its own registry)."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.exposition import CONTENT_TYPE_LATEST

__all__ = ["CONTENT_TYPE_LATEST", "Metrics"]


class Metrics:
    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter(
            "fitmeasure_http_requests_total",
            "HTTP requests by method, route and status.",
            ["method", "route", "status"],
            registry=self.registry,
        )
        self.latency = Histogram(
            "fitmeasure_http_request_duration_seconds",
            "HTTP request latency by route.",
            ["route"],
            buckets=(0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 10),
            registry=self.registry,
        )
        self.detections = Counter(
            "fitmeasure_detections_total",
            "Detections validated, by whether selection corrected them.",
            ["corrected"],
            registry=self.registry,
        )
        self.reloads = Counter(
            "fitmeasure_ontology_reloads_total",
            "Ontology reloads by outcome.",
            ["outcome"],
            registry=self.registry,
        )

    def observe(self, method: str, route: str, status: int, seconds: float) -> None:
        self.requests.labels(method, route, str(status)).inc()
        self.latency.labels(route).observe(seconds)

    def detection(self, corrected: bool) -> None:
        self.detections.labels("true" if corrected else "false").inc()

    def render(self) -> bytes:
        return generate_latest(self.registry)
