"""A small Python client for robots: ``FitMeasureClient("http://host:8000").detect(...)``."""

from __future__ import annotations

import json
from collections.abc import Sequence
from types import TracebackType
from typing import Any

import httpx


class FitMeasureError(Exception):
    """The service answered with a problem document."""

    def __init__(self, status: int, problem: dict[str, Any]) -> None:
        self.status, self.problem = status, problem
        super().__init__(f"{status} {problem.get('title', '')}: {problem.get('detail', '')}")


class FitMeasureClient:
    """Talks to a Fit to Measure service over HTTP."""

    def __init__(self, base_url: str = "http://127.0.0.1:8000", timeout: float = 30.0) -> None:
        self._http = httpx.Client(base_url=base_url, timeout=timeout)

    def __enter__(self) -> FitMeasureClient:
        return self

    def __exit__(
        self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    @staticmethod
    def _check(resp: httpx.Response) -> Any:
        if resp.status_code >= 400:
            try:
                body = resp.json()
            except ValueError:
                body = {"detail": resp.text}
            raise FitMeasureError(resp.status_code, body)
        return resp.json()

    def health(self) -> dict[str, Any]:
        return self._check(self._http.get("/healthz"))

    def plausible(self, **qualities: str | bool) -> list[str]:
        params = {k: (str(v).lower() if isinstance(v, bool) else v) for k, v in qualities.items()}
        return self._check(self._http.get("/v1/plausible", params=params))["classes"]

    def detect(
        self,
        depth_png: bytes,
        ranking: Sequence[dict[str, Any]],
        mask_png: bytes | None = None,
        **options: Any,
    ) -> dict[str, Any]:
        """POST one detection (multipart). ``options``: score_kind, intrinsics, crop_xyxy, ..."""
        spec = {"ranking": list(ranking), **{k: v for k, v in options.items() if v is not None}}
        files = {"depth": ("depth.png", depth_png, "image/png")}
        if mask_png is not None:
            files["mask"] = ("mask.png", mask_png, "image/png")
        resp = self._http.post("/v1/detections", files=files, data={"detection": json.dumps(spec)})
        return self._check(resp)
