"""RFC 9457 problem details: every error of the service, translated in one place."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException

from reasoner.errors import (
    FitMeasureError,
    InputTooLarge,
    InvalidInput,
    OntologyError,
    UnknownLabels,
)

log = logging.getLogger("fitmeasure")

PROBLEM_JSON = "application/problem+json"
_TYPE = "https://w3id.org/fit-to-measure/problems/"


def problem_body(status: int, title: str, detail: str, **extra: Any) -> dict[str, Any]:
    return {
        "type": _TYPE + title.lower().replace(" ", "-"),
        "title": title,
        "status": status,
        "detail": detail,
        **extra,
    }


def problem(status: int, title: str, detail: str, **extra: Any) -> JSONResponse:
    body = problem_body(status, title, detail, **extra)
    return JSONResponse(body, status_code=status, media_type=PROBLEM_JSON)


class ServiceProblem(Exception):
    """An HTTP-level problem raised by a route (wrong media type, missing part, ...)."""

    def __init__(
        self,
        status: int,
        title: str,
        detail: str,
        headers: dict[str, str] | None = None,
        **extra: Any,
    ) -> None:
        super().__init__(detail)
        self.status, self.title, self.detail, self.extra = status, title, detail, extra
        self.headers = headers or {}


def problem_doc(exc: FitMeasureError) -> dict[str, Any]:
    """The problem document for a domain error (its ``status`` is the HTTP status)."""
    from reasoner.sparql_results import QueryRefused, QuerySyntaxError, QueryTooExpensive

    if isinstance(exc, QuerySyntaxError):
        return problem_body(400, "Malformed query", str(exc))
    if isinstance(exc, QueryRefused):
        return problem_body(403, "Query refused", str(exc))
    if isinstance(exc, QueryTooExpensive):
        return problem_body(503, "Query too expensive", str(exc))
    if isinstance(exc, InputTooLarge):
        return problem_body(413, "Payload too large", str(exc))
    if isinstance(exc, UnknownLabels):
        return problem_body(422, "Unknown labels", str(exc), labels=exc.labels)
    if isinstance(exc, InvalidInput):
        return problem_body(422, "Invalid input", str(exc))
    if isinstance(exc, OntologyError):
        return problem_body(422, "Invalid ontology", str(exc), problems=exc.problems)
    return problem_body(400, "Bad request", str(exc))


def _errors(raw: Sequence[Any]) -> tuple[list[dict[str, Any]], str]:
    """Pydantic-style errors as ``{loc, msg}`` items and a one-line detail."""
    errors = [{"loc": [str(p) for p in e.get("loc", ())], "msg": e.get("msg", "")} for e in raw]
    detail = "; ".join(f"{'.'.join(e['loc']) or 'body'}: {e['msg']}" for e in errors)
    return errors, detail


def validation_doc(exc: ValidationError, what: str = "detection") -> dict[str, Any]:
    """A pydantic error as a problem: 400 for malformed JSON, 422 for invalid content."""
    errors, detail = _errors(exc.errors(include_url=False))
    if any(str(e["msg"]).startswith("Invalid JSON") for e in errors):
        return problem_body(400, "Malformed JSON", detail, errors=errors)
    return problem_body(422, f"Invalid {what}", detail, errors=errors)


def problem_for(exc: FitMeasureError) -> JSONResponse:
    doc = problem_doc(exc)
    return JSONResponse(doc, status_code=doc["status"], media_type=PROBLEM_JSON)


def install(app: FastAPI) -> None:
    """Register the handlers that turn every error into a problem document."""

    @app.exception_handler(FitMeasureError)
    async def _fm(_: Request, exc: FitMeasureError) -> JSONResponse:
        return problem_for(exc)

    @app.exception_handler(ServiceProblem)
    async def _svc(_: Request, exc: ServiceProblem) -> JSONResponse:
        resp = problem(exc.status, exc.title, exc.detail, **exc.extra)
        resp.headers.update(exc.headers)
        return resp

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors, detail = _errors(exc.errors())
        return problem(422, "Invalid request", detail or "invalid request", errors=errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        titles = {404: "Not found", 405: "Method not allowed", 413: "Payload too large"}
        resp = problem(exc.status_code, titles.get(exc.status_code, "HTTP error"), str(exc.detail))
        if exc.headers:
            resp.headers.update(exc.headers)
        return resp

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return problem(500, "Internal error", "an unexpected error occurred; it has been logged")
