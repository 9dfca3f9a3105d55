"""Operations: health and metrics."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response

from app.metrics import CONTENT_TYPE_LATEST
from app.state import KBHolder

router = APIRouter(tags=["operations"])


@router.get("/healthz", summary="Liveness and the state of the served ontology")
def healthz(request: Request) -> dict[str, Any]:
    holder: KBHolder = request.app.state.kb
    kb = holder.kb
    body: dict[str, Any] = {
        "status": "degraded" if holder.last_error else "ok",
        "ontology": kb.source,
        "classes": len(kb.classes),
        "triples": len(kb.store),
        "generation": holder.generation,
        "loaded_at": holder.loaded_at,
    }
    if holder.last_error:
        body["warning"] = (
            f"the last ontology reload failed; serving the previous one: {holder.last_error}"
        )
    return body


@router.get("/metrics", summary="Prometheus metrics", response_class=Response)
def metrics(request: Request) -> Response:
    return Response(request.app.state.metrics.render(), media_type=CONTENT_TYPE_LATEST)
